//! Node colours of the manifold view: by a recorded joint (a hue wheel, since an angle
//! wraps) or by recording time (a sequential colour map, early dark blue to late yellow).
//!
//! ```
//! use vrm_rerun::color::ColorBy;
//! assert_eq!("joint:elbow".parse::<ColorBy>(), Ok(ColorBy::Joint("elbow".into())));
//! assert_eq!("time".parse::<ColorBy>(), Ok(ColorBy::Time));
//! assert!("size".parse::<ColorBy>().is_err());
//! ```

use vrm_core::roadmap::Roadmap;

/// What the nodes of `roadmap/nodes` are coloured by.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum ColorBy {
    /// The first joint when the recording has joint states, the recording time otherwise.
    #[default]
    Auto,
    /// A joint, by name or by 0-based index (`joint:elbow`, `joint:1`).
    Joint(String),
    /// The node's recording time.
    Time,
}

impl std::str::FromStr for ColorBy {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "auto" => Ok(Self::Auto),
            "time" => Ok(Self::Time),
            "joint" => Ok(Self::Joint("0".into())),
            _ => match s.strip_prefix("joint:") {
                Some(j) if !j.is_empty() => Ok(Self::Joint(j.to_owned())),
                _ => Err(format!("unknown colouring {s:?} (auto, time, joint, joint:NAME or joint:INDEX)")),
            },
        }
    }
}

/// Every node's colour and what it shows.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeColors {
    /// One RGB colour per node.
    pub colors: Vec<[u8; 3]>,
    /// In words, for `roadmap/info` (e.g. `joint elbow (hue wheel, -180° to 180°)`).
    pub legend: String,
}

/// The colours `by` asks for; a joint the roadmap does not record is an error naming the
/// joints it has.
pub fn node_colors(roadmap: &Roadmap, by: &ColorBy) -> Result<NodeColors, String> {
    let names = roadmap.joint_names();
    let has_joints = !names.is_empty() && roadmap.nodes().iter().any(|n| n.joints.is_some());
    let joint = match by {
        ColorBy::Time => None,
        ColorBy::Auto => has_joints.then_some(0),
        ColorBy::Joint(j) => {
            if !has_joints {
                return Err(format!("colouring by joint {j}: the roadmap has no joint states"));
            }
            let index =
                names.iter().position(|n| n == j).or_else(|| j.parse::<usize>().ok().filter(|&i| i < names.len()));
            Some(
                index
                    .ok_or_else(|| format!("colouring by joint {j}: the roadmap's joints are {}", names.join(", ")))?,
            )
        }
    };
    if let Some(j) = joint {
        let colors = roadmap
            .nodes()
            .iter()
            .map(|n| n.joints.as_ref().and_then(|q| q.get(j)).map_or([128, 128, 128], |&a| hue_wheel(a)))
            .collect();
        let name = names.get(j).map_or_else(|| j.to_string(), Clone::clone);
        return Ok(NodeColors {
            colors,
            legend: format!("joint {name} (hue wheel: red at 0°, green at 120°, blue at -120°)"),
        });
    }
    let times: Vec<i64> = roadmap.nodes().iter().map(|n| n.time_ns).collect();
    let (lo, hi) = times.iter().fold((i64::MAX, i64::MIN), |(lo, hi), &t| (lo.min(t), hi.max(t)));
    let span = (hi.saturating_sub(lo)).max(1) as f64;
    let colors = times.iter().map(|&t| sequential((t.saturating_sub(lo)) as f64 / span)).collect();
    Ok(NodeColors {
        colors,
        legend: format!(
            "recording time (dark blue at the start, yellow at the end, {:.1} s)",
            (hi.saturating_sub(lo)).max(0) as f64 * 1e-9
        ),
    })
}

/// An angle (radians) on a hue wheel: red at 0, green at 2π/3, blue at -2π/3; full
/// saturation, so the wrap at ±π is seamless.
#[must_use]
pub fn hue_wheel(angle: f64) -> [u8; 3] {
    let h = angle.rem_euclid(std::f64::consts::TAU) / std::f64::consts::TAU * 6.0;
    let x = 1.0 - ((h % 2.0) - 1.0).abs();
    let (r, g, b) = match h as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    [(r * 230.0) as u8 + 20, (g * 230.0) as u8 + 20, (b * 230.0) as u8 + 20]
}

/// `t` in `[0, 1]` on a sequential map close to viridis (dark blue, teal, green, yellow),
/// linear between five stops.
#[must_use]
pub fn sequential(t: f64) -> [u8; 3] {
    const STOPS: [[f64; 3]; 5] =
        [[68.0, 1.0, 84.0], [59.0, 82.0, 139.0], [33.0, 145.0, 140.0], [94.0, 201.0, 98.0], [253.0, 231.0, 37.0]];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let x = t * (STOPS.len() - 1) as f64;
    let i = (x as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let c = |k: usize| (STOPS[i][k] + f * (STOPS[i + 1][k] - STOPS[i][k])).round() as u8;
    [c(0), c(1), c(2)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hue_wheel_wraps_and_has_its_primaries() {
        assert_eq!(hue_wheel(0.0), [250, 20, 20]);
        assert_eq!(hue_wheel(std::f64::consts::TAU), hue_wheel(0.0));
        let green = hue_wheel(std::f64::consts::TAU / 3.0);
        assert!(green[1] == 250 && green[0] < 30 && green[2] < 30, "{green:?}");
        // Just either side of ±π: nearly the same colour.
        let (a, b) = (hue_wheel(std::f64::consts::PI - 1e-3), hue_wheel(-std::f64::consts::PI + 1e-3));
        assert!(a.iter().zip(&b).all(|(x, y)| x.abs_diff(*y) <= 2), "{a:?} {b:?}");
    }

    #[test]
    fn the_sequential_map_runs_dark_to_light() {
        assert_eq!(sequential(0.0), [68, 1, 84]);
        assert_eq!(sequential(1.0), [253, 231, 37]);
        assert_eq!(sequential(f64::NAN), sequential(0.0));
        let luma = |c: [u8; 3]| 0.3 * f64::from(c[0]) + 0.59 * f64::from(c[1]) + 0.11 * f64::from(c[2]);
        let l: Vec<f64> = (0..=10).map(|i| luma(sequential(f64::from(i) / 10.0))).collect();
        assert!(l.windows(2).all(|w| w[1] > w[0]), "{l:?}");
    }
}
