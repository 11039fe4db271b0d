//! Test only: `rp-l1`, L1 on the random projections of `rp-l2`. The template of a new
//! metric: this file, its `mod` line and one registry line; its test builds a roadmap end
//! to end (frame sets → features → graph) and checks the graph against a brute-force L1
//! k-NN.

use super::VectorDistance;
use super::{extract_projections, start_projection, FeatureForm, FeatureSetup, FrameFeatures, RoadmapMetric};
use crate::preprocess::ProcessedFrameSet;
use crate::roadmap::BuildError;

/// `rp-l1`: the projections of `rp-l2` under the L1 distance.
#[derive(Clone, Copy, Debug)]
pub struct RpL1;

/// The L1 distance of two rows.
fn l1(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum()
}

impl RoadmapMetric for RpL1 {
    fn form(&self) -> FeatureForm {
        FeatureForm::Vectors(VectorDistance::Other(l1))
    }

    fn uses_projection(&self) -> bool {
        true
    }

    fn is_image_metric(&self) -> bool {
        true
    }

    fn start(
        &self,
        _: &ProcessedFrameSet,
        setup: &FeatureSetup<'_>,
        features: &mut FrameFeatures,
    ) -> Result<(), BuildError> {
        start_projection(setup, features)
    }

    fn extract(
        &self,
        frames: &[ProcessedFrameSet],
        setup: &FeatureSetup<'_>,
        features: &mut FrameFeatures,
    ) -> Result<(), BuildError> {
        extract_projections(frames, setup, features)
    }
}

#[cfg(test)]
mod tests {
    use super::l1;
    use crate::features::{Metric, RandomProjection, RpConfig};
    use crate::preprocess::{PreprocessConfig, ProcessedFrameSet, ProcessedView};
    use crate::roadmap::{BuildOptions, Roadmap, RoadmapBuilder};
    use crate::{BitMask, RgbImage};

    const SIZE: (u32, u32) = (24, 16);

    /// Frame set `i`: one view, a 6×4 block that moves along a loop, coloured by `i`.
    fn frame(i: usize) -> ProcessedFrameSet {
        let t = i as f64 * 0.21;
        let (x0, y0) = ((9.0 + 8.0 * t.cos()) as u32, (6.0 + 5.0 * (2.0 * t).sin()) as u32);
        let mask = BitMask::from_fn(SIZE.0, SIZE.1, |x, y| (x0..x0 + 6).contains(&x) && (y0..y0 + 4).contains(&y));
        let mut foreground = RgbImage::new(SIZE.0, SIZE.1);
        for y in 0..SIZE.1 {
            for x in 0..SIZE.0 {
                if mask.get(x, y) {
                    foreground.put(x, y, [(40 + 3 * i % 200) as u8, (x * 10) as u8 + 1, (y * 15) as u8 + 1]);
                }
            }
        }
        let view = ProcessedView {
            camera: "cam".into(),
            stamp_ns: i as i64,
            foreground,
            mask,
            links: Vec::new(),
            tracked_points: None,
        };
        ProcessedFrameSet { time_ns: i as i64, views: vec![view], joints: None }
    }

    /// The brute-force L1 k-NN list of row `i`: nearest first, ties by index.
    fn brute_force_l1(rows: &[Vec<f32>], i: usize, k: usize) -> Vec<(u32, f32)> {
        let mut all: Vec<(u32, f32)> =
            (0..rows.len()).filter(|&j| j != i).map(|j| (j as u32, l1(&rows[i], &rows[j]))).collect();
        all.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        all.truncate(k);
        all
    }

    fn build(frames: &[ProcessedFrameSet], options: &BuildOptions) -> Roadmap {
        let mut builder = RoadmapBuilder::new(options.clone(), PreprocessConfig::default()).unwrap();
        let (a, b) = frames.split_at(frames.len() / 2);
        builder.push(a).unwrap();
        builder.push(b).unwrap();
        builder.finish("synthetic", "none", Default::default()).unwrap().0
    }

    #[test]
    fn rp_l1_builds_the_brute_force_l1_graph_end_to_end() {
        let k = 5;
        let options = BuildOptions { metric: Metric::RpL1, k, rp: RpConfig::with_dim(32), ..BuildOptions::default() };
        let frames: Vec<_> = (0..60).map(frame).collect();
        let roadmap = build(&frames, &options);

        // The features, made independently: every foreground through the same projection.
        let rp = RandomProjection::new((SIZE.0 * SIZE.1 * 3) as usize, &options.rp).unwrap();
        let rows: Vec<Vec<f32>> = frames
            .iter()
            .map(|f| {
                let mut row = vec![0.0; options.rp.dim];
                rp.project_views(&[&f.views[0].foreground], &[1.0], &mut row).unwrap();
                row
            })
            .collect();
        assert_eq!((roadmap.len(), roadmap.features().n, roadmap.features().dim), (60, 60, 32));
        for (i, row) in rows.iter().enumerate() {
            assert_eq!(roadmap.features().row(i), &row[..]);
            let got: Vec<(u32, f32)> = roadmap.graph().knn(i).map(|nb| (nb.id, nb.dist)).collect();
            assert_eq!(got, brute_force_l1(&rows, i, k), "node {i}");
        }

        // Queries, the file and insertion use the metric through the same trait.
        let query = roadmap.query_features(&frame(7)).unwrap();
        let nearest = roadmap.nearest(&query, 3, |_| true);
        assert_eq!((nearest[0].id, nearest[0].dist), (7, 0.0));
        assert_eq!(
            nearest[1..],
            brute_force_l1(&rows, 7, 2).iter().map(|&(id, dist)| crate::knn::Neighbor { id, dist }).collect::<Vec<_>>()
                [..]
        );
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rp-l1.vrm");
        roadmap.save(&path).unwrap();
        let mut loaded = Roadmap::load(&path).unwrap();
        assert_eq!(loaded, roadmap);
        let more: Vec<_> = (60..75).map(frame).collect();
        loaded.insert(&more).unwrap();
        let all: Vec<_> = frames.iter().chain(&more).cloned().collect();
        assert_eq!(loaded.graph(), build(&all, &options).graph(), "insertion equals a rebuild");
    }
}
