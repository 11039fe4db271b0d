//! JSON Schemas (schema encoding `jsonschema`) of the JSON messages vrm writes.
//!
//! The tracked-points message ([`TRACKED_POINTS_SCHEMA_NAME`], message encoding `json`),
//! one per camera and image on `/<camera>/tracked_points`:
//!
//! ```json
//! {
//!   "timestamp": {"sec": 1700000000, "nsec": 123456789},
//!   "camera": "front",
//!   "points": [{"link": 0, "u": 41.5, "v": 12.25, "visible": true}]
//! }
//! ```
//!
//! `timestamp` is the stamp of the image the points belong to (foxglove's JSON time form,
//! `nsec` in `0..1e9`); `link` is the index of the link the point is fixed to (0 = first moving
//! link); `u` is the image column and `v` the row in pixels (pixel centres at `x + 0.5`);
//! `visible` is false when the point is occluded or outside the image.

/// Schema name of vrm's tracked points.
pub const TRACKED_POINTS_SCHEMA_NAME: &str = "vrm.TrackedPoints";

/// The JSON Schema of [`TRACKED_POINTS_SCHEMA_NAME`].
pub const TRACKED_POINTS_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "vrm.TrackedPoints",
  "description": "Points fixed on robot links, projected into one camera image",
  "type": "object",
  "properties": {
    "timestamp": {
      "type": "object",
      "description": "Stamp of the image the points belong to",
      "properties": {
        "sec": {"type": "integer"},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}
      },
      "required": ["sec", "nsec"]
    },
    "camera": {"type": "string", "description": "Camera name (topic /<camera>/tracked_points)"},
    "points": {
      "type": "array",
      "items": {
        "type": "object",
        "properties": {
          "link": {"type": "integer", "minimum": 0, "maximum": 65535, "description": "Link index, 0 = first moving link"},
          "u": {"type": "number", "description": "Image column in pixels, pixel centres at x + 0.5"},
          "v": {"type": "number", "description": "Image row in pixels, pixel centres at y + 0.5"},
          "visible": {"type": "boolean", "description": "False when occluded or outside the image"}
        },
        "required": ["link", "u", "v", "visible"]
      }
    }
  },
  "required": ["timestamp", "camera", "points"]
}
"#;

#[cfg(test)]
mod tests {
    #[test]
    fn schema_is_json() {
        let v: serde_json::Value = serde_json::from_str(super::TRACKED_POINTS_SCHEMA).unwrap();
        assert_eq!(v["title"], "vrm.TrackedPoints");
    }
}
