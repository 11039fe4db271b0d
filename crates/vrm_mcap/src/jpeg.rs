//! What a JPEG's headers say before its pixels are decoded: the frame header (size,
//! components, precision) and the luminance quantisation table, from which the encoder's
//! quality is estimated ([`quality`]) — the preprocessing raises a JPEG camera's foreground
//! threshold above the codec's error at that quality
//! ([`vrm_core::preprocess::jpeg_foreground_threshold`]).

use vrm_core::preprocess::ijg_luminance_steps;

/// The natural (row-major) index of each zigzag position of an 8×8 block (ITU-T T.81,
/// Figure A.6): DQT tables are stored in zigzag order.
const ZIGZAG: [usize; 64] = [
    0, 1, 8, 16, 9, 2, 3, 10, 17, 24, 32, 25, 18, 11, 4, 5, 12, 19, 26, 33, 40, 48, 41, 34, 27, 20, 13, 6, 7, 14, 21,
    28, 35, 42, 49, 56, 57, 50, 43, 36, 29, 22, 15, 23, 30, 37, 44, 51, 58, 59, 52, 45, 38, 31, 39, 46, 53, 60, 61, 54,
    47, 55, 62, 63,
];

/// The headers of a JPEG up to its first scan.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
struct Headers {
    /// (width, height, components, precision) of a DCT frame (baseline, extended or
    /// progressive Huffman); `None` for lossless or arithmetic-coded frames.
    frame: Option<(u32, u32, u8, u8)>,
    /// Whether a frame header (of any kind) was seen.
    has_frame: bool,
    /// Quantisation tables by destination (0–3), in natural order.
    tables: [Option<[u16; 64]>; 4],
    /// The table the first component (luminance) uses.
    luma_table: usize,
}

/// Walks the marker segments of `data` up to the first scan (or the end): `None` unless it
/// starts like a JPEG and every segment read is well formed.
fn headers(data: &[u8]) -> Option<Headers> {
    if !data.starts_with(&[0xFF, 0xD8]) {
        return None;
    }
    let mut out = Headers::default();
    let mut i = 2usize;
    loop {
        // Skip fill bytes, then read the marker.
        while *data.get(i)? != 0xFF {
            i += 1;
        }
        while *data.get(i)? == 0xFF {
            i += 1;
        }
        let marker = *data.get(i)?;
        i += 1;
        match marker {
            0xD8 | 0x01 | 0xD0..=0xD7 => continue,
            0xD9 | 0xDA => return Some(out),
            _ => {}
        }
        let len = usize::from(u16::from_be_bytes([*data.get(i)?, *data.get(i + 1)?]));
        let segment = data.get(i + 2..i.checked_add(len)?)?;
        let is_sof = matches!(marker, 0xC0..=0xCF) && !matches!(marker, 0xC4 | 0xC8 | 0xCC);
        if is_sof && !out.has_frame {
            out.has_frame = true;
            let precision = *segment.first()?;
            let height = u16::from_be_bytes([*segment.get(1)?, *segment.get(2)?]);
            let width = u16::from_be_bytes([*segment.get(3)?, *segment.get(4)?]);
            let components = *segment.get(5)?;
            // The first component's quantisation table selector.
            out.luma_table = usize::from(segment.get(8).copied().unwrap_or(0) & 3);
            // Baseline, extended or progressive Huffman DCT only (not lossless or arithmetic).
            let dct = matches!(marker, 0xC0..=0xC2);
            out.frame = dct.then_some((u32::from(width), u32::from(height), components, precision));
        } else if marker == 0xDB {
            let mut j = 0usize;
            while j < segment.len() {
                let pq_tq = segment[j];
                let wide = pq_tq >> 4 == 1;
                let dest = usize::from(pq_tq & 0x0F);
                let size = if wide { 128 } else { 64 };
                let body = segment.get(j + 1..j + 1 + size)?;
                let mut table = [0u16; 64];
                for (k, &n) in ZIGZAG.iter().enumerate() {
                    table[n] =
                        if wide { u16::from_be_bytes([body[2 * k], body[2 * k + 1]]) } else { u16::from(body[k]) };
                }
                *out.tables.get_mut(dest)? = Some(table);
                j += 1 + size;
            }
        }
        i = i.checked_add(len)?;
    }
}

/// Frame header of a JPEG: (width, height, components, precision), from its SOF marker;
/// `None` when there is none before the first scan or it is not a Huffman DCT frame.
pub(crate) fn frame_header(data: &[u8]) -> Option<(u32, u32, u8, u8)> {
    headers(data)?.frame
}

/// The IJG (libjpeg) quality, 1–100, whose standard luminance table is nearest to this
/// JPEG's own (the table its first component uses): nearest in the sum of squared steps,
/// which is what the codec's error depends on. Exact for libjpeg-made images (libjpeg-turbo,
/// OpenCV, `image`, ROS image_transport, most cameras); for custom tables it is the
/// equivalent quality. `None` when `data` is not a JPEG or has no luminance table.
#[must_use]
pub fn quality(data: &[u8]) -> Option<u8> {
    let h = headers(data)?;
    let table = h.tables.get(h.luma_table).copied().flatten()?;
    let energy = |t: &[u16; 64]| t.iter().map(|&s| u64::from(s) * u64::from(s)).sum::<u64>();
    let own = energy(&table);
    // Exact match first (the tables libjpeg writes), then the nearest energy.
    (1..=100u8)
        .find(|&q| ijg_luminance_steps(q) == table)
        .or_else(|| (1..=100u8).min_by_key(|&q| energy(&ijg_luminance_steps(q)).abs_diff(own)))
}

/// Keeps the lowest JPEG quality seen per camera: `quality` of an image of `camera` into
/// `lowest` (what a source reports as its cameras' quality; the lowest frame decides the
/// threshold).
pub fn keep_lowest_quality(lowest: &mut std::collections::BTreeMap<String, u8>, camera: &str, quality: u8) {
    match lowest.get_mut(camera) {
        Some(q) => *q = (*q).min(quality),
        None => {
            lowest.insert(camera.to_owned(), quality);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn encode(quality: u8) -> Vec<u8> {
        let image = image::RgbImage::from_fn(40, 24, |x, y| image::Rgb([(x * 6) as u8, (y * 10) as u8, 90]));
        let mut out = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, quality).encode_image(&image).unwrap();
        out
    }

    #[test]
    fn quality_of_an_encoders_output_is_the_quality_it_was_given() {
        for q in [10u8, 35, 50, 75, 80, 90, 95] {
            let data = encode(q);
            assert_eq!(quality(&data), Some(q), "quality {q}");
            assert_eq!(frame_header(&data), Some((40, 24, 3, 8)));
        }
    }

    #[test]
    fn tables_are_read_in_zigzag_order_and_16_bit() {
        // A hand-made header: SOI, DQT (16-bit table 1 = the quality-75 steps), SOF0 whose
        // first component uses table 1, SOS.
        let steps = ijg_luminance_steps(75);
        let mut data = vec![0xFF, 0xD8, 0xFF, 0xDB];
        data.extend_from_slice(&(2u16 + 1 + 128).to_be_bytes());
        data.push(0x11);
        for &n in &ZIGZAG {
            data.extend_from_slice(&steps[n].to_be_bytes());
        }
        data.extend_from_slice(&[0xFF, 0xC0, 0, 11, 8, 0, 24, 0, 40, 1, 1, 0x11, 1]);
        data.extend_from_slice(&[0xFF, 0xDA, 0, 2]);
        assert_eq!(quality(&data), Some(75));
        assert_eq!(frame_header(&data), Some((40, 24, 1, 8)));
        // The table in natural order instead is another table (not libjpeg's at any quality).
        let h = headers(&data).unwrap();
        assert_eq!(h.tables[1], Some(steps));
        assert_eq!(h.luma_table, 1);
        // A custom table gets the quality of equal energy: all steps 8 is between 90 and 95.
        let mut flat = vec![0xFF, 0xD8, 0xFF, 0xDB, 0, 67, 0x00];
        flat.extend_from_slice(&[8u8; 64]);
        flat.extend_from_slice(&[0xFF, 0xDA, 0, 2]);
        let q = quality(&flat).unwrap();
        let energy = |q: u8| ijg_luminance_steps(q).iter().map(|&s| u64::from(s).pow(2)).sum::<u64>();
        assert!(energy(q).abs_diff(64 * 64) <= energy(q + 1).abs_diff(64 * 64), "{q}");
        assert!(energy(q).abs_diff(64 * 64) <= energy(q - 1).abs_diff(64 * 64), "{q}");
        assert!((90..=95).contains(&q), "{q}");
    }

    #[test]
    fn the_lowest_quality_per_camera_is_kept() {
        let mut lowest = std::collections::BTreeMap::new();
        for (camera, q) in [("a", 80), ("b", 90), ("a", 70), ("a", 75), ("b", 95)] {
            keep_lowest_quality(&mut lowest, camera, q);
        }
        assert_eq!(lowest.into_iter().collect::<Vec<_>>(), [("a".to_string(), 70), ("b".to_string(), 90)]);
    }

    #[test]
    fn not_a_jpeg_or_cut_short() {
        assert_eq!(quality(b"\x89PNG\r\n\x1a\n"), None);
        let data = encode(75);
        // Cut inside the DQT segment: not well formed.
        let dqt = data.windows(2).position(|w| w == [0xFF, 0xDB]).unwrap();
        assert_eq!(quality(&data[..dqt + 20]), None);
        // No tables at all.
        assert_eq!(quality(&[0xFF, 0xD8, 0xFF, 0xDA, 0, 2]), None);
    }
}
