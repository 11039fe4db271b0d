//! How far a lossy codec moves a camera's pixels, and the foreground threshold that stays
//! above it.
//!
//! A JPEG camera's frames differ from its background model not only where the robot is:
//! around every edge the robot makes, the quantised DCT coefficients ring, and at low
//! quality that ringing passes the default foreground threshold (a max-channel difference
//! of 20). The masks then grow by a halo, obstacles grow the same way, and free poses are
//! called colliding (how many: docs/performance.md, "Foreground halo of JPEG cameras").
//! The threshold of such a camera is raised above the codec's own error instead:
//!
//! - the error is modelled as a uniform quantisation error on each of the 64 luminance
//!   coefficients of a block (variance `step² / 12`, the steps of the IJG tables at the
//!   camera's estimated quality; `vrm_mcap` estimates the quality from the image's own
//!   tables);
//! - the working image is an area average of `f × f` source pixels (`f` = source long side /
//!   working long side), which averages each basis function over `f` pixels per axis, so the
//!   error left at the working resolution is the quantisation error seen through that box
//!   filter: [`jpeg_working_error`], a root-mean-square in grey levels;
//! - the camera's threshold is the larger of the configured one and
//!   [`JPEG_ERROR_MARGIN`] times that error: [`jpeg_foreground_threshold`].
//!
//! At `f = 1` the threshold is 39 at quality 75 (measured best: 40), 31 at 80, 24 at 85 and
//! the default 20 from quality 90 up; a 640×480 camera worked at 128×96 (`f = 5`) averages
//! the ringing away and keeps 20 from quality 45 up.
//!
//! ```
//! use vrm_core::preprocess::jpeg_foreground_threshold;
//! assert_eq!(jpeg_foreground_threshold(75, 1.0, 20), 39);
//! assert_eq!(jpeg_foreground_threshold(95, 1.0, 20), 20);
//! assert_eq!(jpeg_foreground_threshold(75, 5.0, 20), 20);
//! ```

/// The IJG (libjpeg) standard luminance quantisation table at quality 50, in natural
/// (row-major) order: ITU-T T.81 Annex K, Table K.1.
pub const IJG_LUMINANCE: [u16; 64] = [
    16, 11, 10, 16, 24, 40, 51, 61, //
    12, 12, 14, 19, 26, 58, 60, 55, //
    14, 13, 16, 24, 40, 57, 69, 56, //
    14, 17, 22, 29, 51, 87, 80, 62, //
    18, 22, 37, 56, 68, 109, 103, 77, //
    24, 35, 55, 64, 81, 104, 113, 92, //
    49, 64, 78, 87, 103, 121, 120, 101, //
    72, 92, 95, 98, 112, 100, 103, 99,
];

/// How many root-mean-square codec errors a pixel must differ from the background by to be
/// foreground: 4 (calibrated on the planar arm at quality 75, 128×96, where a threshold of
/// 40 removes the halo and 30 removes most of it).
pub const JPEG_ERROR_MARGIN: f64 = 4.0;

/// The luminance quantisation steps libjpeg uses at `quality` (1–100, clamped; baseline
/// steps, at most 255), in natural order: `(base · s + 50) / 100` with `s = 5000 / q` below
/// 50 and `200 − 2q` from 50.
#[must_use]
pub fn ijg_luminance_steps(quality: u8) -> [u16; 64] {
    let q = u32::from(quality.clamp(1, 100));
    let scale = if q < 50 { 5000 / q } else { 200 - 2 * q };
    IJG_LUMINANCE.map(|b| ((u32::from(b) * scale + 50) / 100).clamp(1, 255) as u16)
}

/// The root-mean-square error, in grey levels, that JPEG quantisation at `quality` leaves in
/// a pixel of an image area-averaged by `factor` per axis (1: the decoded image itself): see
/// the [module docs](self). `factor` below 1 counts as 1; averaging is over whole pixels
/// (`factor` rounded), at most a block.
#[must_use]
pub fn jpeg_working_error(quality: u8, factor: f64) -> f64 {
    let f = if factor.is_finite() { factor.round().clamp(1.0, 8.0) as usize } else { 1 };
    let steps = ijg_luminance_steps(quality);
    // Mean square, over a block's pixel positions, of the 1-D DCT basis function `u`
    // averaged over `f` consecutive pixels (periodically extended).
    let basis = |u: usize, x: usize| {
        let c = if u == 0 { (1.0f64 / 8.0).sqrt() } else { (2.0f64 / 8.0).sqrt() };
        c * (((2 * x + 1) * u) as f64 * std::f64::consts::PI / 16.0).cos()
    };
    let gain: Vec<f64> = (0..8)
        .map(|u| {
            (0..8)
                .map(|x| {
                    let avg = (0..f).map(|j| basis(u, (x + j) % 8)).sum::<f64>() / f as f64;
                    avg * avg
                })
                .sum::<f64>()
                / 8.0
        })
        .collect();
    let variance: f64 = (0..64)
        .map(|k| {
            let (v, u) = (k / 8, k % 8);
            let step = f64::from(steps[k]);
            step * step / 12.0 * gain[u] * gain[v]
        })
        .sum();
    variance.sqrt()
}

/// The foreground threshold of a camera whose images are JPEG at `quality`, worked at
/// `factor` (source long side / working long side): the larger of `configured` and
/// [`JPEG_ERROR_MARGIN`] · [`jpeg_working_error`], rounded up.
#[must_use]
pub fn jpeg_foreground_threshold(quality: u8, factor: f64, configured: u16) -> u16 {
    let raised = (JPEG_ERROR_MARGIN * jpeg_working_error(quality, factor)).ceil();
    configured.max(raised.min(f64::from(u16::MAX)) as u16)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_are_libjpegs() {
        // libjpeg's jpeg_set_quality at 75 halves the table (rounded), at 50 keeps it, at
        // 100 gives all ones; at 10 it scales by 5 and clamps to 255.
        assert_eq!(ijg_luminance_steps(50), IJG_LUMINANCE);
        assert_eq!(&ijg_luminance_steps(75)[..8], &[8, 6, 5, 8, 12, 20, 26, 31]);
        assert!(ijg_luminance_steps(100).iter().all(|&s| s == 1));
        assert_eq!(ijg_luminance_steps(10)[0], 80);
        assert_eq!(ijg_luminance_steps(10)[63], 255);
        assert_eq!(ijg_luminance_steps(0), ijg_luminance_steps(1));
    }

    #[test]
    fn unaveraged_error_is_the_rms_step_over_root_twelve() {
        // At factor 1 every basis function keeps its mean square 1/8 per axis, so the error
        // is sqrt(mean(step²) / 12): by hand for the quality-50 table.
        let mean_sq: f64 = IJG_LUMINANCE.iter().map(|&s| f64::from(s) * f64::from(s)).sum::<f64>() / 64.0;
        let expected = (mean_sq / 12.0).sqrt();
        assert!((jpeg_working_error(50, 1.0) - expected).abs() < 1e-9, "{}", jpeg_working_error(50, 1.0));
        // Averaging over a whole block leaves the DC error only: step 16 / sqrt(12) / 8.
        assert!((jpeg_working_error(50, 8.0) - 16.0 / 12f64.sqrt() / 8.0).abs() < 1e-9);
        // Averaging only lowers the error, quality only lowers it too.
        for q in [20, 50, 75, 90] {
            let e: Vec<f64> = (1..=8).map(|f| jpeg_working_error(q, f64::from(f))).collect();
            assert!(e.windows(2).all(|w| w[1] <= w[0] + 1e-12), "q{q}: {e:?}");
            assert!(jpeg_working_error(q + 5, 1.0) < jpeg_working_error(q, 1.0));
        }
        assert_eq!(jpeg_working_error(75, 0.2), jpeg_working_error(75, 1.0));
        assert_eq!(jpeg_working_error(75, f64::NAN), jpeg_working_error(75, 1.0));
    }

    #[test]
    fn threshold_is_raised_only_above_the_configured_one() {
        assert_eq!(jpeg_foreground_threshold(75, 1.0, 20), 39);
        assert_eq!(jpeg_foreground_threshold(80, 1.0, 20), 31);
        assert_eq!(jpeg_foreground_threshold(90, 1.0, 20), 20);
        assert_eq!(jpeg_foreground_threshold(90, 1.0, 50), 50);
        assert_eq!(jpeg_foreground_threshold(50, 1.0, 20), 78);
        assert_eq!(jpeg_foreground_threshold(75, 5.0, 20), 20);
    }
}
