//! Message decoders: images of every supported schema to [`RgbImage`], joint states, tracked
//! points.
//!
//! Pixel encodings of raw images: `rgb8`, `bgr8`, `rgba8`, `bgra8`, `mono8`, `mono16`, and the
//! OpenCV aliases `8UC1` (= mono8), `8UC3` (= bgr8, OpenCV's channel order), `8UC4`
//! (= bgra8), `16UC1` (= mono16). `step` (bytes per row, row padding) is honoured (0 means
//! tightly packed); `mono16` honours `is_bigendian` and is reduced to 8 bits by `>> 8` (the
//! high byte), then replicated to grey RGB. Alpha is dropped. Compressed images (`png`,
//! `jpeg`) are recognised by their magic bytes (the `format` string is only a fallback) and
//! decoded with the png / image crates; 16-bit PNGs are stripped to 8 bits, grey and palette
//! PNGs are expanded to RGB.

use std::io::Cursor;

use prost::Message as _;
use vrm_core::preprocess::WorkingSize;
use vrm_core::{JointState, RgbImage, TrackedPoint};

use crate::cdr;
use crate::json::{base64_decode, JsonCompressedImage, JsonJointState, JsonRawImage, TrackedPointsMessage};
use crate::schema::protobuf as pb;
use crate::schema::MessageKind;

/// A message that could not be decoded: the field and the reason.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("field `{field}`: {reason}")]
pub struct DecodeError {
    /// Field (or `message`).
    pub field: String,
    /// Why.
    pub reason: String,
}

fn err(field: impl Into<String>, reason: impl Into<String>) -> DecodeError {
    DecodeError { field: field.into(), reason: reason.into() }
}

impl From<cdr::CdrError> for DecodeError {
    fn from(e: cdr::CdrError) -> Self {
        err(e.field, format!("{} (byte {})", e.reason, e.offset))
    }
}

/// Where an image's pixels are, before (expensive) pixel decoding.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ImagePayload<'a> {
    /// Uncompressed pixels.
    Raw {
        /// Columns.
        width: u32,
        /// Rows.
        height: u32,
        /// Pixel encoding.
        encoding: String,
        /// Bytes per row (0 = packed).
        step: u32,
        /// Multi-byte pixels big-endian.
        big_endian: bool,
        /// Pixels.
        data: std::borrow::Cow<'a, [u8]>,
    },
    /// Compressed (png / jpeg).
    Compressed {
        /// The `format` field.
        format: String,
        /// The bytes.
        data: std::borrow::Cow<'a, [u8]>,
    },
}

/// An image message with its header parsed and its pixels not yet decoded.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ImageMessage<'a> {
    /// Header / timestamp stamp, ns (0 when absent).
    pub stamp_ns: i64,
    /// Frame id.
    pub frame_id: String,
    /// Pixels.
    pub payload: ImagePayload<'a>,
}

fn time_field(t: Option<pb::Timestamp>) -> Result<i64, DecodeError> {
    match t {
        None => Ok(0),
        Some(t) => t.to_ns().ok_or_else(|| err("timestamp", "out of range")),
    }
}

/// Parses an image message of `kind` (no pixel decoding).
pub fn parse_image(kind: MessageKind, data: &[u8]) -> Result<ImageMessage<'_>, DecodeError> {
    use std::borrow::Cow;
    match kind {
        MessageKind::FoxgloveRawImageProtobuf => {
            let m = pb::RawImage::decode(data).map_err(|e| err("message", format!("protobuf: {e}")))?;
            Ok(ImageMessage {
                stamp_ns: time_field(m.timestamp)?,
                frame_id: m.frame_id,
                payload: ImagePayload::Raw {
                    width: m.width,
                    height: m.height,
                    encoding: m.encoding,
                    step: m.step,
                    big_endian: false,
                    data: Cow::Owned(m.data),
                },
            })
        }
        MessageKind::FoxgloveCompressedImageProtobuf => {
            let m = pb::CompressedImage::decode(data).map_err(|e| err("message", format!("protobuf: {e}")))?;
            Ok(ImageMessage {
                stamp_ns: time_field(m.timestamp)?,
                frame_id: m.frame_id,
                payload: ImagePayload::Compressed { format: m.format, data: Cow::Owned(m.data) },
            })
        }
        MessageKind::FoxgloveRawImageJson => {
            let m: JsonRawImage = serde_json::from_slice(data).map_err(|e| err("message", format!("JSON: {e}")))?;
            let pixels = base64_decode(&m.data).map_err(|e| err("data", format!("invalid base64: {e}")))?;
            Ok(ImageMessage {
                stamp_ns: m.timestamp.map_or(Some(0), |t| t.to_ns()).ok_or_else(|| err("timestamp", "out of range"))?,
                frame_id: m.frame_id,
                payload: ImagePayload::Raw {
                    width: m.width,
                    height: m.height,
                    encoding: m.encoding,
                    step: m.step,
                    big_endian: false,
                    data: Cow::Owned(pixels),
                },
            })
        }
        MessageKind::FoxgloveCompressedImageJson => {
            let m: JsonCompressedImage =
                serde_json::from_slice(data).map_err(|e| err("message", format!("JSON: {e}")))?;
            let bytes = base64_decode(&m.data).map_err(|e| err("data", format!("invalid base64: {e}")))?;
            Ok(ImageMessage {
                stamp_ns: m.timestamp.map_or(Some(0), |t| t.to_ns()).ok_or_else(|| err("timestamp", "out of range"))?,
                frame_id: m.frame_id,
                payload: ImagePayload::Compressed { format: m.format, data: Cow::Owned(bytes) },
            })
        }
        MessageKind::Ros2Image => {
            let m = cdr::Image::decode(data)?;
            Ok(ImageMessage {
                stamp_ns: m.header.stamp.to_ns(),
                frame_id: m.header.frame_id.to_owned(),
                payload: ImagePayload::Raw {
                    width: m.width,
                    height: m.height,
                    encoding: m.encoding.to_owned(),
                    step: m.step,
                    big_endian: m.is_bigendian != 0,
                    data: Cow::Borrowed(m.data),
                },
            })
        }
        MessageKind::Ros2CompressedImage => {
            let m = cdr::CompressedImage::decode(data)?;
            Ok(ImageMessage {
                stamp_ns: m.header.stamp.to_ns(),
                frame_id: m.header.frame_id.to_owned(),
                payload: ImagePayload::Compressed { format: m.format.to_owned(), data: Cow::Borrowed(m.data) },
            })
        }
        _ => Err(err("message", format!("{kind:?} is not an image schema"))),
    }
}

/// Canonical pixel encodings of raw images.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PixelEncoding {
    /// R, G, B bytes.
    Rgb8,
    /// B, G, R bytes.
    Bgr8,
    /// R, G, B, A bytes.
    Rgba8,
    /// B, G, R, A bytes.
    Bgra8,
    /// One grey byte.
    Mono8,
    /// One 16-bit grey value.
    Mono16,
}

impl PixelEncoding {
    /// Parses an encoding name (with the OpenCV aliases).
    #[must_use]
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s.trim().to_ascii_lowercase().as_str() {
            "rgb8" => Self::Rgb8,
            "bgr8" | "8uc3" => Self::Bgr8,
            "rgba8" => Self::Rgba8,
            "bgra8" | "8uc4" => Self::Bgra8,
            "mono8" | "8uc1" => Self::Mono8,
            "mono16" | "16uc1" => Self::Mono16,
            _ => return None,
        })
    }

    /// Bytes per pixel.
    #[must_use]
    pub fn bytes_per_pixel(self) -> usize {
        match self {
            Self::Rgb8 | Self::Bgr8 => 3,
            Self::Rgba8 | Self::Bgra8 => 4,
            Self::Mono8 => 1,
            Self::Mono16 => 2,
        }
    }
}

/// The most pixels an image may have (33,554,432: an 8K UHD camera's 7680 × 4320 fits). A
/// message's header is checked against it before anything is decoded or allocated, so that a
/// kilobyte that claims a gigapixel image is refused at once instead of decoded for seconds.
pub const MAX_IMAGE_PIXELS: u64 = 1 << 25;

/// `Err` naming `field` when `width × height` passes [`MAX_IMAGE_PIXELS`].
fn check_pixels(field: &str, width: u32, height: u32) -> Result<(), DecodeError> {
    let pixels = u64::from(width) * u64::from(height);
    if pixels > MAX_IMAGE_PIXELS {
        return Err(err(field, format!("{width}x{height} image: more than the {MAX_IMAGE_PIXELS} pixels vrm decodes")));
    }
    Ok(())
}

/// Converts raw pixels to RGB (see the module docs for the rules).
pub fn raw_to_rgb(
    width: u32,
    height: u32,
    encoding: &str,
    step: u32,
    big_endian: bool,
    data: &[u8],
) -> Result<RgbImage, DecodeError> {
    let enc = PixelEncoding::parse(encoding)
        .ok_or_else(|| err("encoding", format!("unsupported pixel encoding {encoding:?}")))?;
    let (w, h) = (width as usize, height as usize);
    if w == 0 || h == 0 {
        return Err(err("width", format!("empty image {width}x{height}")));
    }
    check_pixels("width", width, height)?;
    let row = w.checked_mul(enc.bytes_per_pixel()).ok_or_else(|| err("width", "too large"))?;
    let step = if step == 0 { row } else { step as usize };
    if step < row {
        return Err(err("step", format!("{step} is less than width*bytes_per_pixel = {row}")));
    }
    let needed = step.checked_mul(h - 1).and_then(|x| x.checked_add(row)).ok_or_else(|| err("height", "too large"))?;
    if data.len() < needed {
        return Err(err(
            "data",
            format!("{} bytes, {width}x{height} {encoding} with step {step} needs {needed}", data.len()),
        ));
    }
    let mut out = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        let r = &data[y * step..y * step + row];
        match enc {
            PixelEncoding::Rgb8 => out.extend_from_slice(r),
            PixelEncoding::Bgr8 => r.chunks_exact(3).for_each(|p| out.extend_from_slice(&[p[2], p[1], p[0]])),
            PixelEncoding::Rgba8 => r.chunks_exact(4).for_each(|p| out.extend_from_slice(&p[..3])),
            PixelEncoding::Bgra8 => r.chunks_exact(4).for_each(|p| out.extend_from_slice(&[p[2], p[1], p[0]])),
            PixelEncoding::Mono8 => r.iter().for_each(|&g| out.extend_from_slice(&[g, g, g])),
            PixelEncoding::Mono16 => r.chunks_exact(2).for_each(|p| {
                let g = if big_endian { p[0] } else { p[1] };
                out.extend_from_slice(&[g, g, g]);
            }),
        }
    }
    RgbImage::from_raw(width, height, out).map_err(|e| err("data", e.to_string()))
}

/// Compressed image container, from magic bytes (falling back to the format string).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CompressedFormat {
    /// PNG.
    Png,
    /// JPEG.
    Jpeg,
}

fn sniff(format: &str, data: &[u8]) -> Result<CompressedFormat, DecodeError> {
    if data.starts_with(b"\x89PNG\r\n\x1a\n") {
        return Ok(CompressedFormat::Png);
    }
    if data.starts_with(&[0xFF, 0xD8]) {
        return Ok(CompressedFormat::Jpeg);
    }
    let f = format.to_ascii_lowercase();
    if f.contains("png") {
        Ok(CompressedFormat::Png)
    } else if f.contains("jpeg") || f.contains("jpg") {
        Ok(CompressedFormat::Jpeg)
    } else {
        Err(err("format", format!("unsupported compressed format {format:?}")))
    }
}

/// Width and height of a compressed image from its header only.
pub fn compressed_dimensions(format: &str, data: &[u8]) -> Result<(u32, u32), DecodeError> {
    match sniff(format, data)? {
        CompressedFormat::Png => {
            let mut dec = png::Decoder::new(Cursor::new(data));
            let info = dec.read_header_info().map_err(|e| err("data", format!("PNG: {e}")))?;
            Ok((info.width, info.height))
        }
        CompressedFormat::Jpeg => image::ImageReader::with_format(Cursor::new(data), image::ImageFormat::Jpeg)
            .into_dimensions()
            .map_err(|e| err("data", format!("JPEG: {e}"))),
    }
}

/// What a JPEG is decoded for: the size it is used at, and how much larger than that the
/// decoded image must be when the DCT scales do not hit that size exactly.
///
/// With a [`WorkingSize::Native`] working size (each camera at its own size, capped by the
/// factor `f`), the size follows from the image's own header; the DCT scale is the largest of
/// 1/8, 1/4, 1/2 that divides `f` (1280×720 → 128×72 with `f` = 10 decodes at 1/2, 1024×768
/// → 128×96 at 1/8, 640×480 → 128×96 with `f` = 5 in full: a 1/4 decode would have to be
/// averaged by 1.25, which blurs the masks, IoU 0.854 against 0.886 in `tests/rigs.rs`), and
/// the decoded image is brought to exactly the working size by the exact area average (what
/// the preprocessing would do), so that the frame sets carry each camera at its working size
/// and everything downstream (background estimation, preprocessing) sees one size per camera.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct JpegTarget {
    /// The working size the image is used at.
    pub working_size: WorkingSize,
    /// The decoded image is at least this many times the working size (in both dimensions)
    /// unless a DCT scale gives exactly the working size; 0 counts as 1.
    pub oversampling: u32,
}

/// The JPEG DCT scale denominator (1, 2, 4 or 8) for a `width × height` image decoded for
/// `target`: for a fixed working size, the `d` whose size ([`jpeg_scaled_size`]) is exactly the
/// working size, else the largest `d` whose size is at least `oversampling ×` the working size in
/// both dimensions, else 1 (also when `target` is `None`); for a native one, the largest `d`
/// dividing the camera's downscaling factor (see [`JpegTarget`]).
#[must_use]
pub fn jpeg_scale_denominator(width: u32, height: u32, target: Option<JpegTarget>) -> u32 {
    let Some(t) = target else {
        return 1;
    };
    if let WorkingSize::Native { max_side } = t.working_size {
        // Integer-friendly: the largest scale that divides the camera's downscaling factor,
        // so the DCT-scaled image is averaged to the working size by whole pixel blocks.
        let f = width.max(height).div_ceil(max_side.max(1)).max(1);
        return [8u32, 4, 2].into_iter().find(|&d| f.is_multiple_of(d)).unwrap_or(1);
    }
    let (ww, wh) = t.working_size.for_source(width, height);
    if let Some(d) = [8u32, 4, 2].into_iter().find(|&d| jpeg_scaled_size(width, height, d) == (ww, wh)) {
        return d;
    }
    let k = t.oversampling.max(1);
    let (mw, mh) = (ww.saturating_mul(k), wh.saturating_mul(k));
    [8u32, 4, 2].into_iter().find(|&d| width.div_ceil(d) >= mw && height.div_ceil(d) >= mh).unwrap_or(1)
}

/// The size a `width × height` JPEG decodes to at denominator `d`: `ceil(width / d) ×
/// ceil(height / d)` (what the DCT scaling of libjpeg and `jpeg-decoder` produces).
#[must_use]
pub fn jpeg_scaled_size(width: u32, height: u32, d: u32) -> (u32, u32) {
    let d = d.max(1);
    (width.div_ceil(d), height.div_ceil(d))
}

/// A decoded image and the size of the image it was decoded from (they differ when a JPEG
/// was decoded at a reduced DCT scale).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ScaledImage {
    /// The pixels.
    pub image: RgbImage,
    /// Width and height of the encoded image.
    pub source_size: (u32, u32),
    /// The JPEG quality the image was encoded at, as estimated from its quantisation
    /// tables ([`crate::jpeg::quality`]); `None` for PNG and raw pixels.
    pub jpeg_quality: Option<u8>,
}

/// Decodes a compressed image for `target` (see [`ImagePayload::to_rgb_scaled`]).
pub fn decode_compressed_scaled(
    format: &str,
    data: &[u8],
    target: Option<JpegTarget>,
) -> Result<ScaledImage, DecodeError> {
    let is_jpeg = sniff(format, data)? == CompressedFormat::Jpeg;
    if let Some((w, h, ..)) = if is_jpeg { crate::jpeg::frame_header(data) } else { None } {
        check_pixels("data", w, h)?;
    }
    let jpeg_quality = if is_jpeg { crate::jpeg::quality(data) } else { None };
    if target.is_none() || !is_jpeg {
        let image = decode_compressed(format, data)?;
        let source_size = (image.width(), image.height());
        return Ok(ScaledImage { image, source_size, jpeg_quality });
    }
    let Some((w, h, components, precision)) = crate::jpeg::frame_header(data) else {
        // Not a DCT JPEG we can scale (lossless, arithmetic, odd header): decode in full.
        let image = decode_compressed(format, data)?;
        let source_size = (image.width(), image.height());
        let d = jpeg_scale_denominator(source_size.0, source_size.1, target);
        let (tw, th) = jpeg_scaled_size(source_size.0, source_size.1, d);
        let image = if d == 1 { image } else { vrm_core::preprocess::resize_area(&image, tw, th) };
        let image = to_native_working_size(image, source_size, target);
        return Ok(ScaledImage { image, source_size, jpeg_quality });
    };
    let d = jpeg_scale_denominator(w, h, target);
    let scaled = jpeg_scaled_size(w, h, d);
    if d > 1 && precision == 8 && (components == 1 || components == 3) {
        if let Some(image) = jpeg_decode_dct_scaled(data, scaled, components) {
            let image = to_native_working_size(image, (w, h), target);
            return Ok(ScaledImage { image, source_size: (w, h), jpeg_quality });
        }
    }
    // Full decode, then the exact area average to the same size the DCT scaling gives, so a
    // camera's frames always have one size.
    let image = decode_compressed(format, data)?;
    if (image.width(), image.height()) != (w, h) {
        return Err(err("data", format!("JPEG: header says {w}x{h}, decoded {}x{}", image.width(), image.height())));
    }
    let image = if d == 1 { image } else { vrm_core::preprocess::resize_area(&image, scaled.0, scaled.1) };
    let image = to_native_working_size(image, (w, h), target);
    Ok(ScaledImage { image, source_size: (w, h), jpeg_quality })
}

/// With a native working size, `image` (decoded from a `source` image) averaged to exactly
/// the camera's working size; else `image` as it is.
fn to_native_working_size(image: RgbImage, source: (u32, u32), target: Option<JpegTarget>) -> RgbImage {
    let Some(JpegTarget { working_size: working @ WorkingSize::Native { .. }, .. }) = target else {
        return image;
    };
    let (ww, wh) = working.for_source(source.0, source.1);
    if (image.width(), image.height()) == (ww, wh) {
        image
    } else {
        vrm_core::preprocess::resize_area(&image, ww, wh)
    }
}

/// `jpeg-decoder` with DCT scaling to exactly `target`; `None` when it fails or gives
/// another size (the caller falls back to a full decode). Panics inside the decoder on
/// malformed data are caught and treated as failures.
fn jpeg_decode_dct_scaled(data: &[u8], target: (u32, u32), components: u8) -> Option<RgbImage> {
    let (tw, th) = (u16::try_from(target.0).ok()?, u16::try_from(target.1).ok()?);
    let run = || -> Option<RgbImage> {
        let mut dec = jpeg_decoder::Decoder::new(data);
        let (ow, oh) = dec.scale(tw, th).ok()?;
        if (ow, oh) != (tw, th) {
            return None;
        }
        let pixels = dec.decode().ok()?;
        let n = usize::from(ow) * usize::from(oh);
        let rgb = match components {
            3 if pixels.len() == 3 * n => pixels,
            1 if pixels.len() == n => pixels.iter().flat_map(|&g| [g, g, g]).collect(),
            _ => return None,
        };
        RgbImage::from_raw(u32::from(ow), u32::from(oh), rgb).ok()
    };
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(run)).ok().flatten()
}

/// Decodes a compressed image to RGB.
pub fn decode_compressed(format: &str, data: &[u8]) -> Result<RgbImage, DecodeError> {
    match sniff(format, data)? {
        CompressedFormat::Png => decode_png(data),
        CompressedFormat::Jpeg => {
            if let Some((w, h, ..)) = crate::jpeg::frame_header(data) {
                check_pixels("data", w, h)?;
            }
            let img = image::load_from_memory_with_format(data, image::ImageFormat::Jpeg)
                .map_err(|e| err("data", format!("JPEG: {e}")))?;
            let rgb = img.to_rgb8();
            let (w, h) = rgb.dimensions();
            RgbImage::from_raw(w, h, rgb.into_raw()).map_err(|e| err("data", e.to_string()))
        }
    }
}

fn decode_png(data: &[u8]) -> Result<RgbImage, DecodeError> {
    let perr = |e: png::DecodingError| err("data", format!("PNG: {e}"));
    let mut dec = png::Decoder::new(Cursor::new(data));
    dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = dec.read_info().map_err(perr)?;
    check_pixels("data", reader.info().width, reader.info().height)?;
    let size = reader.output_buffer_size().ok_or_else(|| err("data", "PNG: image too large"))?;
    let mut buf = vec![0; size];
    let info = reader.next_frame(&mut buf).map_err(perr)?;
    buf.truncate(info.buffer_size());
    let (w, h) = (info.width, info.height);
    let n = w as usize * h as usize;
    let rgb = match info.color_type {
        png::ColorType::Rgb => buf,
        png::ColorType::Rgba => buf.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect(),
        png::ColorType::Grayscale => buf.iter().flat_map(|&g| [g, g, g]).collect(),
        png::ColorType::GrayscaleAlpha => buf.chunks_exact(2).flat_map(|p| [p[0], p[0], p[0]]).collect(),
        png::ColorType::Indexed => return Err(err("data", "PNG: palette not expanded")),
    };
    if rgb.len() != n * 3 {
        return Err(err("data", format!("PNG: {} bytes for {w}x{h}", rgb.len())));
    }
    RgbImage::from_raw(w, h, rgb).map_err(|e| err("data", e.to_string()))
}

impl ImagePayload<'_> {
    /// Decodes the pixels.
    pub fn to_rgb(&self) -> Result<RgbImage, DecodeError> {
        match self {
            ImagePayload::Raw { width, height, encoding, step, big_endian, data } => {
                raw_to_rgb(*width, *height, encoding, *step, *big_endian, data)
            }
            ImagePayload::Compressed { format, data } => decode_compressed(format, data),
        }
    }

    /// Decodes the pixels for `target`: a JPEG is decoded at the DCT scale (1, 1/2, 1/4 or 1/8;
    /// sizes rounded up) [`jpeg_scale_denominator`] chooses; PNG and raw pixels are decoded in
    /// full, as is everything when `target` is `None`.
    pub fn to_rgb_scaled(&self, target: Option<JpegTarget>) -> Result<ScaledImage, DecodeError> {
        match self {
            ImagePayload::Compressed { format, data } => decode_compressed_scaled(format, data, target),
            ImagePayload::Raw { .. } => {
                let image = self.to_rgb()?;
                let source_size = (image.width(), image.height());
                Ok(ScaledImage { image, source_size, jpeg_quality: None })
            }
        }
    }

    /// Width and height without decoding compressed pixels.
    pub fn dimensions(&self) -> Result<(u32, u32), DecodeError> {
        match self {
            ImagePayload::Raw { width, height, .. } => Ok((*width, *height)),
            ImagePayload::Compressed { format, data } => compressed_dimensions(format, data),
        }
    }

    /// The JPEG quality of a JPEG payload, as estimated from its quantisation tables
    /// ([`crate::jpeg::quality`]); `None` for PNG and raw pixels.
    #[must_use]
    pub fn jpeg_quality(&self) -> Option<u8> {
        match self {
            ImagePayload::Compressed { format, data } if sniff(format, data) == Ok(CompressedFormat::Jpeg) => {
                crate::jpeg::quality(data)
            }
            _ => None,
        }
    }

    /// The pixel encoding (raw) or compressed format (`png` / `jpeg`), for display.
    #[must_use]
    pub fn encoding_name(&self) -> String {
        match self {
            ImagePayload::Raw { encoding, .. } => encoding.clone(),
            ImagePayload::Compressed { format, data } => match sniff(format, data) {
                Ok(CompressedFormat::Png) => "png".into(),
                Ok(CompressedFormat::Jpeg) => "jpeg".into(),
                Err(_) => format.clone(),
            },
        }
    }
}

/// Decodes a joint state (ROS 2 CDR or JSON); returns its stamp (ns, 0 when absent).
pub fn decode_joint_state(kind: MessageKind, data: &[u8]) -> Result<(i64, JointState), DecodeError> {
    let (stamp, names, positions) = match kind {
        MessageKind::Ros2JointState => {
            let m = cdr::JointState::decode(data)?;
            (m.header.stamp.to_ns(), m.name.into_iter().map(str::to_owned).collect::<Vec<_>>(), m.position)
        }
        MessageKind::JointStateJson => {
            let m: JsonJointState = serde_json::from_slice(data).map_err(|e| err("message", format!("JSON: {e}")))?;
            (m.stamp_ns(), m.name, m.position)
        }
        _ => return Err(err("message", format!("{kind:?} is not a joint state schema"))),
    };
    if names.len() != positions.len() {
        return Err(err("position", format!("{} names but {} positions", names.len(), positions.len())));
    }
    Ok((stamp, JointState { names, positions }))
}

/// Decodes a `vrm.TrackedPoints` message: (stamp ns, camera, points).
pub fn decode_tracked_points(data: &[u8]) -> Result<(i64, String, Vec<TrackedPoint>), DecodeError> {
    let m: TrackedPointsMessage = serde_json::from_slice(data).map_err(|e| err("message", format!("JSON: {e}")))?;
    let stamp = m.timestamp.to_ns().ok_or_else(|| err("timestamp", "out of range"))?;
    let points = m.to_points();
    Ok((stamp, m.camera, points))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encodings_to_rgb() {
        // 2x1 images, pixel 0 = (10, 20, 30), pixel 1 = (40, 50, 60)
        let cases: &[(&str, Vec<u8>, [u8; 6])] = &[
            ("rgb8", vec![10, 20, 30, 40, 50, 60], [10, 20, 30, 40, 50, 60]),
            ("bgr8", vec![30, 20, 10, 60, 50, 40], [10, 20, 30, 40, 50, 60]),
            ("8UC3", vec![30, 20, 10, 60, 50, 40], [10, 20, 30, 40, 50, 60]),
            ("rgba8", vec![10, 20, 30, 255, 40, 50, 60, 0], [10, 20, 30, 40, 50, 60]),
            ("bgra8", vec![30, 20, 10, 255, 60, 50, 40, 0], [10, 20, 30, 40, 50, 60]),
            ("8UC4", vec![30, 20, 10, 255, 60, 50, 40, 0], [10, 20, 30, 40, 50, 60]),
            ("mono8", vec![7, 9], [7, 7, 7, 9, 9, 9]),
            ("8UC1", vec![7, 9], [7, 7, 7, 9, 9, 9]),
            ("mono16", vec![0x34, 0x12, 0xFF, 0xAB], [0x12, 0x12, 0x12, 0xAB, 0xAB, 0xAB]),
            ("16UC1", vec![0x34, 0x12, 0xFF, 0xAB], [0x12, 0x12, 0x12, 0xAB, 0xAB, 0xAB]),
        ];
        for (enc, data, want) in cases {
            let img = raw_to_rgb(2, 1, enc, 0, false, data).unwrap();
            assert_eq!(img.as_raw(), want, "{enc}");
        }
        let be = raw_to_rgb(2, 1, "mono16", 4, true, &[0x12, 0x34, 0xAB, 0xFF]).unwrap();
        assert_eq!(be.as_raw(), &[0x12, 0x12, 0x12, 0xAB, 0xAB, 0xAB]);
    }

    /// A kilobyte JPEG whose frame header claims 65407 × 65535 pixels (what the fuzz target
    /// found taking 20 s to decode at 1/8 scale): refused before decoding, on every path.
    #[test]
    fn images_past_the_pixel_limit_are_refused_from_their_headers() {
        let img = RgbImage::filled(16, 8, [90, 120, 200]);
        let mut jpeg = crate::writer::encode_jpeg(&img, 80).unwrap();
        let sof = jpeg.windows(2).position(|w| w == [0xFF, 0xC0]).unwrap();
        // SOF0: marker, length (2), precision (1), height (2), width (2).
        jpeg[sof + 5..sof + 9].copy_from_slice(&[0xFF, 0xFF, 0xFF, 0x7F]);
        let target = JpegTarget {
            working_size: vrm_core::preprocess::PreprocessConfig::default().working_size(),
            oversampling: 1,
        };
        for result in [
            decode_compressed("jpeg", &jpeg).map(|_| ()),
            decode_compressed_scaled("jpeg", &jpeg, Some(target)).map(|_| ()),
        ] {
            let e = result.unwrap_err().to_string();
            assert!(e.contains("65407x65535") && e.contains("pixels"), "{e}");
        }
        let e = raw_to_rgb(1 << 16, 1 << 10, "mono8", 0, false, &[0; 16]).unwrap_err().to_string();
        assert!(e.contains("pixels"), "{e}");
        // At the limit's side: a real image decodes.
        assert!(raw_to_rgb(4096, 1, "mono8", 0, false, &[7; 4096]).is_ok());
    }

    #[test]
    fn step_padding_is_honoured() {
        // 1x2 rgb8 with 2 bytes of padding per row
        let data = [1, 2, 3, 0xEE, 0xEE, 4, 5, 6, 0xEE, 0xEE];
        let img = raw_to_rgb(1, 2, "rgb8", 5, false, &data).unwrap();
        assert_eq!(img.as_raw(), &[1, 2, 3, 4, 5, 6]);
        assert!(raw_to_rgb(1, 2, "rgb8", 2, false, &data).is_err());
        assert!(raw_to_rgb(1, 3, "rgb8", 5, false, &data).is_err());
        assert!(raw_to_rgb(1, 1, "yuv422", 0, false, &data).is_err());
    }

    #[test]
    fn png_and_jpeg() {
        let mut img = RgbImage::new(4, 3);
        img.put(1, 2, [200, 10, 30]);
        let png = crate::writer::encode_png(&img).unwrap();
        assert_eq!(decode_compressed("", &png).unwrap(), img);
        assert_eq!(compressed_dimensions("png", &png).unwrap(), (4, 3));
        let mut jpg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpg, 100)
            .encode(&RgbImage::filled(8, 8, [100, 150, 200]).into_raw(), 8, 8, image::ExtendedColorType::Rgb8)
            .unwrap();
        let back = decode_compressed("jpeg", &jpg).unwrap();
        assert_eq!((back.width(), back.height()), (8, 8));
        let p = back.get(3, 3).unwrap();
        assert!(p.iter().zip([100u8, 150, 200]).all(|(a, b)| a.abs_diff(b) <= 3), "{p:?}");
        assert!(decode_compressed("png", &png[..png.len() / 2]).is_err());
        assert!(decode_compressed("webp", b"RIFF....").is_err());
    }
}
