//! `vrm build`: the roadmap is the configuration space (judged by the simulator's joint
//! ground truth), its estimated DOF, its file, and its errors.

use std::path::Path;

use vrm_core::features::circular_distance;
use vrm_core::roadmap::Roadmap;
use vrm_core::search::{dijkstra, spearman};

use crate::common::{arg, vrm_err, vrm_ok};

fn build(recording: &str, background: &str, metric: &str, out: &Path) -> serde_json::Value {
    let text = vrm_ok(&[
        "-q",
        "build",
        recording,
        "--metric",
        metric,
        "--k",
        "10",
        "--background",
        background,
        "--out",
        arg(out),
        "--json",
    ]);
    serde_json::from_str(text.trim()).expect("build --json prints one JSON object")
}

/// Spearman correlation between graph shortest-path distances and the true geodesic
/// distances on the flat torus of fully rotating joints, over every pair from 40 sources.
fn torus_correlation(roadmap: &Roadmap) -> f64 {
    let joints: Vec<&Vec<f64>> = roadmap.nodes().iter().map(|n| n.joints.as_ref().unwrap()).collect();
    let (mut graph_d, mut true_d) = (Vec::new(), Vec::new());
    for source in (0..roadmap.len()).step_by(roadmap.len() / 40) {
        let tree = dijkstra(roadmap.graph(), source, |_| true);
        for (target, d) in tree.dist.iter().enumerate() {
            if target == source {
                continue;
            }
            assert!(d.is_finite(), "node {target} unreachable from {source}");
            let geodesic: f64 = joints[source]
                .iter()
                .zip(joints[target])
                .map(|(a, b)| circular_distance(*a, *b).powi(2))
                .sum::<f64>()
                .sqrt();
            graph_d.push(*d);
            true_d.push(geodesic);
        }
    }
    spearman(&graph_d, &true_d).unwrap()
}

/// Geodesic distances on the torus of the planar 2-link arm under the metric the images
/// see: the root-mean-square workspace displacement of points spread along the links
/// (what tracked points measure), computed by Dijkstra on a `g × g` grid of the torus
/// with 16 neighbours per cell. The flat torus (unit weight per joint) ignores that
/// turning the shoulder moves the whole arm while the elbow moves only the forearm.
struct TorusGeodesics {
    /// Cells per joint.
    g: usize,
    /// The arm whose forward kinematics place the link points.
    sim: vrm_sim::Simulator,
}

impl TorusGeodesics {
    fn planar2(g: usize) -> Self {
        Self { g, sim: vrm_sim::Simulator::builtin("planar2").unwrap() }
    }

    fn angle(&self, i: usize) -> f64 {
        -std::f64::consts::PI + (i as f64 + 0.5) * std::f64::consts::TAU / self.g as f64
    }

    fn cell(&self, q: &[f64]) -> (usize, usize) {
        let c = |a: f64| {
            let t = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) / std::f64::consts::TAU;
            ((t * self.g as f64) as usize).min(self.g - 1)
        };
        (c(q[0]), c(q[1]))
    }

    /// Points along the links (metres): 8 per link between consecutive joints.
    fn points(&self, q: &[f64]) -> Vec<[f64; 3]> {
        let fk = self.sim.forward_kinematics(q);
        fk.windows(2)
            .flat_map(|w| {
                (1..=8).map(move |s| {
                    let t = f64::from(s) / 8.0;
                    [w[0][0] + t * (w[1][0] - w[0][0]), w[0][1] + t * (w[1][1] - w[0][1]), 0.0]
                })
            })
            .collect()
    }

    fn step_cost(&self, a: (usize, usize), b: (usize, usize)) -> f64 {
        let pa = self.points(&[self.angle(a.0), self.angle(a.1)]);
        let pb = self.points(&[self.angle(b.0), self.angle(b.1)]);
        let ms: f64 = pa.iter().zip(&pb).map(|(p, q)| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sum::<f64>()
            / pa.len() as f64;
        ms.sqrt()
    }

    fn from(&self, source: (usize, usize)) -> Vec<f64> {
        let g = self.g;
        let moves: Vec<(i64, i64)> = [(1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2)]
            .iter()
            .flat_map(|&(a, b)| [(a, b), (-a, -b)])
            .collect();
        let id = |c: (usize, usize)| c.0 * g + c.1;
        let mut dist = vec![f64::INFINITY; g * g];
        let mut heap = std::collections::BinaryHeap::new();
        dist[id(source)] = 0.0;
        heap.push((std::cmp::Reverse(0u64), source));
        while let Some((std::cmp::Reverse(dk), c)) = heap.pop() {
            let d = f64::from_bits(dk);
            if d > dist[id(c)] {
                continue;
            }
            for &(di, dj) in &moves {
                let n =
                    ((c.0 as i64 + di).rem_euclid(g as i64) as usize, (c.1 as i64 + dj).rem_euclid(g as i64) as usize);
                let nd = d + self.step_cost(c, n);
                if nd < dist[id(n)] {
                    dist[id(n)] = nd;
                    heap.push((std::cmp::Reverse(nd.to_bits()), n));
                }
            }
        }
        dist
    }
}

/// Like [`torus_correlation`], against the workspace-induced geodesics.
fn induced_torus_correlation(roadmap: &Roadmap, geo: &TorusGeodesics) -> f64 {
    let joints: Vec<&Vec<f64>> = roadmap.nodes().iter().map(|n| n.joints.as_ref().unwrap()).collect();
    let (mut graph_d, mut true_d) = (Vec::new(), Vec::new());
    for source in (0..roadmap.len()).step_by(roadmap.len() / 40) {
        let tree = dijkstra(roadmap.graph(), source, |_| true);
        let field = geo.from(geo.cell(joints[source]));
        for (target, d) in tree.dist.iter().enumerate() {
            if target != source {
                let c = geo.cell(joints[target]);
                graph_d.push(*d);
                true_d.push(field[c.0 * geo.g + c.1]);
            }
        }
    }
    spearman(&graph_d, &true_d).unwrap()
}

#[test]
fn the_planar2_roadmap_has_the_structure_of_the_torus() {
    let dir = tempfile::tempdir().unwrap();
    let geodesics = TorusGeodesics::planar2(96);
    for metric in ["joint", "itp-l2", "st-hausdorff", "img-l2", "rp-l2"] {
        let out = dir.path().join(format!("{metric}.vrm"));
        let summary = build("recordings/planar2/roadmap.mcap", "recordings/planar2/background.mcap", metric, &out);
        assert_eq!(summary["nodes"], 2000);
        assert_eq!(summary["components"], 1, "{metric}: {summary}");
        assert_eq!(summary["estimated_dof"], 2, "{metric}: {summary}");
        for key in ["edges", "timings_ms"] {
            assert!(!summary[key].is_null(), "{key} missing: {summary}");
        }
        let roadmap = Roadmap::load(&out).unwrap();
        assert_eq!(roadmap.graph().edge_count() as u64, summary["edges"].as_u64().unwrap());
        let rho = induced_torus_correlation(&roadmap, &geodesics);
        let (induced, flat) = (rho, torus_correlation(&roadmap));
        eprintln!(
            "planar2 {metric}: Spearman of graph distances vs torus geodesics: {induced:.4} \
             (workspace-induced metric), {flat:.4} (flat, unit weight per joint)"
        );
        if metric == "joint" {
            // The joint metric is the flat torus itself.
            assert!(flat >= 0.95, "{metric}: Spearman {flat:.4} against the flat torus");
        } else {
            assert!(induced >= 0.9, "{metric}: Spearman {induced:.4} < 0.9");
        }
    }
}

#[test]
fn estimated_dof_of_planar3_and_crs_a465_is_three() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("planar3.mcap");
    let bg = dir.path().join("planar3-bg.mcap");
    vrm_ok(&[
        "-q",
        "simulate",
        "planar3",
        "--samples",
        "2000",
        "--seed",
        "1",
        "--out",
        arg(&rec),
        "--background",
        arg(&bg),
    ]);
    let p3 = build(arg(&rec), arg(&bg), "rp-l2", &dir.path().join("p3.vrm"));
    assert_eq!(p3["estimated_dof"], 3, "{p3}");
    let crs = build("recordings/crs_a465/roadmap.mcap", "median", "rp-l2", &dir.path().join("crs.vrm"));
    assert_eq!(crs["estimated_dof"], 3, "{crs}");
    assert_eq!(crs["cameras"], serde_json::json!(["front", "side"]));
}

#[test]
fn save_and_load_give_the_same_roadmap_and_damage_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    for metric in ["rp-l2", "joint", "itp-l2", "st-hausdorff", "img-l2"] {
        let out = dir.path().join(format!("{metric}.vrm"));
        build("recordings/crs_a465/roadmap.mcap", "recordings/crs_a465/background.mcap", metric, &out);
        let first = Roadmap::load(&out).unwrap();
        let again = dir.path().join(format!("{metric}-again.vrm"));
        first.save(&again).unwrap();
        assert_eq!(Roadmap::load(&again).unwrap(), first, "{metric}");
        let (a, b) = (std::fs::read(&out).unwrap(), std::fs::read(&again).unwrap());
        assert!(a == b, "{metric}: saving the loaded roadmap gives other bytes");
        let in_memory =
            vrm_core::roadmap::file::encode(vrm_core::roadmap::FORMAT_VERSION, &first.to_sections().unwrap());
        assert!(in_memory == a, "{metric}: save() streams other bytes than to_sections() encodes");
    }
    let good = std::fs::read(dir.path().join("rp-l2.vrm")).unwrap();
    let cut = dir.path().join("cut.vrm");
    std::fs::write(&cut, &good[..good.len() * 2 / 3]).unwrap();
    let err = Roadmap::load(&cut).unwrap_err().to_string();
    assert!(err.contains("cut.vrm") && err.contains("truncated"), "{err}");
    let mut flipped = good.clone();
    flipped[good.len() / 2] ^= 0x01;
    let bad = dir.path().join("flipped.vrm");
    std::fs::write(&bad, &flipped).unwrap();
    let err = Roadmap::load(&bad).unwrap_err().to_string();
    assert!(err.contains("flipped.vrm") && err.contains("corrupted"), "{err}");
}

/// Entries of the exact graph's k-NN lists that the other graph's lists have, and how many
/// there are.
fn shared_neighbours(exact: &Roadmap, other: &Roadmap) -> (usize, usize) {
    assert_eq!(exact.len(), other.len());
    let (mut kept, mut total) = (0, 0);
    for i in 0..exact.len() {
        let theirs = other.graph().knn_ids(i);
        total += exact.graph().knn_ids(i).len();
        kept += exact.graph().knn_ids(i).iter().filter(|j| theirs.contains(j)).count();
    }
    (kept, total)
}

#[test]
fn approximate_and_reranked_graphs_report_their_recall() {
    let dir = tempfile::tempdir().unwrap();
    let exact = build(
        "recordings/planar2/roadmap.mcap",
        "recordings/planar2/background.mcap",
        "rp-l2",
        &dir.path().join("e.vrm"),
    );
    assert!(exact["recall"].is_null(), "{exact}");
    let out = vrm_ok(&[
        "-q",
        "build",
        "recordings/planar2/roadmap.mcap",
        "--background",
        "recordings/planar2/background.mcap",
        "--approximate",
        "--out",
        arg(&dir.path().join("a.vrm")),
        "--json",
    ]);
    let approx: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let recall = approx["recall"].as_f64().unwrap();
    eprintln!("planar2 rp-l2 NN-descent recall {recall:.4}");
    assert!(recall > 0.95 && recall <= 1.0, "{approx}");
    // Independently of the binary's sampled estimate: the share of the exact graph's
    // edges that the approximate graph has, read from the two roadmap files.
    let e = Roadmap::load(&dir.path().join("e.vrm")).unwrap();
    let a = Roadmap::load(&dir.path().join("a.vrm")).unwrap();
    assert_eq!(e.len(), a.len());
    let (mut kept, mut total) = (0usize, 0usize);
    for i in 0..e.len() {
        let approx_neighbours = a.graph().neighbors(i);
        total += e.graph().neighbors(i).len();
        kept += e.graph().neighbors(i).iter().filter(|j| approx_neighbours.contains(j)).count();
    }
    assert!(total >= e.len() * 10, "the exact graph has at least k edges per node");
    let edge_recall = kept as f64 / total as f64;
    eprintln!("planar2 rp-l2 NN-descent: {kept} of {total} exact edge ends kept ({edge_recall:.4})");
    assert!(edge_recall > 0.95, "{edge_recall}");
    assert!((edge_recall - recall).abs() < 0.05, "estimate {recall} against {edge_recall}");
    let st = build(
        "recordings/planar2/roadmap.mcap",
        "recordings/planar2/background.mcap",
        "st-hausdorff",
        &dir.path().join("s.vrm"),
    );
    let recall = st["recall"].as_f64().unwrap();
    eprintln!("planar2 st-hausdorff re-ranking recall {recall:.4}");
    assert!(recall > 0.9 && recall <= 1.0, "{st}");
    // Independently: against the exact graph (every pair's Hausdorff sum, `--st-candidates 0`).
    let out = vrm_ok(&[
        "-q",
        "build",
        "recordings/planar2/roadmap.mcap",
        "--background",
        "recordings/planar2/background.mcap",
        "--metric",
        "st-hausdorff",
        "--st-candidates",
        "0",
        "--out",
        arg(&dir.path().join("s-exact.vrm")),
        "--json",
    ]);
    let st_exact: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert!(st_exact["recall"].is_null(), "the exact graph reports no estimate: {st_exact}");
    let e = Roadmap::load(&dir.path().join("s-exact.vrm")).unwrap();
    let a = Roadmap::load(&dir.path().join("s.vrm")).unwrap();
    let (kept, total) = shared_neighbours(&e, &a);
    let list_recall = kept as f64 / total as f64;
    eprintln!("planar2 st-hausdorff re-ranked: {kept} of {total} exact k-NN list entries kept ({list_recall:.4})");
    // 80 candidates = 8 k: the re-ranking's documented recall of at least 0.99 (measured:
    // 19,997 of 20,000, three nodes with one tenth neighbour missed).
    assert!(list_recall > 0.99, "st-hausdorff re-ranking recall {list_recall} against the exact graph");
    assert!((list_recall - recall).abs() < 0.05, "estimate {recall} against {list_recall}");
}

#[test]
fn bad_build_input_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.vrm");
    let err = vrm_err(&["build", "recordings/planar2/roadmap.mcap", "--metric", "l7", "--out", arg(&out)]);
    assert!(err.contains("l7"), "{err}");
    let err = vrm_err(&["build", "recordings/planar2/roadmap.mcap", "--k", "0", "--out", arg(&out)]);
    assert!(err.contains("k must be at least 1"), "{err}");
    // The obstacle scene is a single frame set without joints: no roadmap.
    let err = vrm_err(&[
        "build",
        "recordings/planar2/obstacles.mcap",
        "--background",
        "recordings/planar2/background.mcap",
        "--out",
        arg(&out),
    ]);
    assert!(err.contains("at least 2 frame sets"), "{err}");
    let err = vrm_err(&[
        "build",
        "recordings/planar2/obstacles.mcap",
        "--metric",
        "joint",
        "--background",
        "recordings/planar2/background.mcap",
        "--out",
        arg(&out),
    ]);
    assert!(err.contains("joint states"), "{err}");
    assert!(!out.exists(), "no roadmap is written on error");
}

#[test]
fn inserting_frame_sets_equals_rebuilding() {
    use vrm_core::preprocess::{BackgroundModel, BackgroundSet, PreprocessConfig, Preprocessor};
    use vrm_core::roadmap::{BuildOptions, RoadmapBuilder};
    use vrm_mcap::{FrameSetReader, IngestOptions};

    let read = |path: &str| -> Vec<vrm_core::FrameSet> {
        FrameSetReader::open(crate::common::repo().join(path), IngestOptions::default())
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap()
    };
    let mut backgrounds = BackgroundSet::new();
    for view in &read("recordings/crs_a465/background.mcap")[0].views {
        backgrounds.insert(view.camera.clone(), BackgroundModel::from_image(view.image.clone()));
    }
    let config = PreprocessConfig::default();
    let pre = Preprocessor::new(config.clone(), backgrounds).unwrap();
    let frames = pre.process_all(&read("recordings/crs_a465/roadmap.mcap")[..600]).unwrap();
    for metric in ["rp-l2", "img-l2", "itp-l2", "joint"] {
        let options = BuildOptions { metric: metric.parse().unwrap(), k: 8, ..BuildOptions::default() };
        let mut all = RoadmapBuilder::new(options.clone(), config.clone()).unwrap();
        all.push(&frames).unwrap();
        let (rebuilt, _) = all.finish("rec", "bg", Default::default()).unwrap();
        let mut part = RoadmapBuilder::new(options, config.clone()).unwrap();
        part.push(&frames[..450]).unwrap();
        let (mut grown, _) = part.finish("rec", "bg", Default::default()).unwrap();
        grown.insert(&frames[450..451]).unwrap();
        grown.insert(&frames[451..]).unwrap();
        assert_eq!(grown.len(), 600);
        assert!(grown.graph() == rebuilt.graph(), "{metric}: inserted graph differs from the rebuilt one");
        assert!(grown.features() == rebuilt.features(), "{metric}: features differ");
        assert!(grown.views() == rebuilt.views() && grown.nodes() == rebuilt.nodes(), "{metric}: nodes differ");
        assert!(grown.tracked() == rebuilt.tracked(), "{metric}: tracked points differ");
    }
}

#[test]
fn inspect_describes_a_roadmap_file_and_rejects_other_versions() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("crs.vrm");
    build("recordings/crs_a465/roadmap.mcap", "recordings/crs_a465/background.mcap", "rp-l2", &out);
    let text = vrm_ok(&["-q", "inspect", arg(&out), "--json"]);
    let info: serde_json::Value = serde_json::from_str(text.trim()).unwrap();
    assert_eq!(info["nodes"], 2000);
    assert_eq!(info["estimated_dof"], 3);
    assert_eq!(info["params"]["metric"], "RpL2");
    assert_eq!(info["joint_names"], serde_json::json!(["waist", "shoulder", "elbow"]));
    let mut bytes = std::fs::read(&out).unwrap();
    bytes[8] = 99; // format version 99
    let other = dir.path().join("future.vrm");
    std::fs::write(&other, &bytes).unwrap();
    let err = vrm_err(&["-q", "inspect", arg(&other)]);
    assert!(err.contains("future.vrm") && err.contains("version 99"), "{err}");
}

#[test]
fn a_video_recording_s_graph_is_reported_as_following_the_recording() {
    let dir = tempfile::tempdir().unwrap();
    let summary = |motion: &str, step: &str| {
        let name = format!("{motion}{step}");
        let rec = dir.path().join(format!("{name}.mcap"));
        let bg = dir.path().join(format!("{name}_bg.mcap"));
        let mut args =
            vec!["-q", "simulate", "planar2", "--motion", motion, "--samples", "400", "--image-format", "raw"];
        if motion == "video" {
            args.extend(["--joint-step-deg", step]);
        }
        args.extend(["--out", arg(&rec), "--background", arg(&bg)]);
        vrm_ok(&args);
        let out = dir.path().join(format!("{name}.vrm"));
        let summary = build(arg(&rec), arg(&bg), "rp-l2", &out);
        // `vrm inspect` reads the same report back from the roadmap file.
        let info: serde_json::Value =
            serde_json::from_str(vrm_ok(&["-q", "inspect", arg(&out), "--json"]).trim()).unwrap();
        assert_eq!(info["coverage"], summary["coverage"], "{name}");
        assert_eq!(info["temporal_neighbours"], summary["temporal_neighbours"], "{name}");
        let text = vrm_ok(&["-q", "inspect", arg(&out)]);
        assert!(text.contains("coverage: neighbourhood radius median"), "{name}: {text}");
        summary
    };
    let (video, slow, random) = (summary("video", "4"), summary("video", "1"), summary("random", ""));
    let share = |s: &serde_json::Value| s["temporal_neighbours"].as_f64().unwrap();
    let chains = |s: &serde_json::Value| s["coverage"]["chain_share"].as_f64().unwrap();
    // Independent poses: about 2k / n of the entries are near in time by chance (0.05),
    // and no node is near only its own frames.
    assert!(share(&random) < 0.12, "random poses: {random}");
    assert!(chains(&random) < 0.01, "random poses: {random}");
    // A video at 4° a frame: most of each node's neighbours are the frames beside it. At 1°
    // the 400 frames are a few passes that seldom meet: most nodes see only their own.
    assert!(share(&video) > 0.5, "video: {video}");
    assert!(chains(&slow) > 0.5 && chains(&slow) > 2.0 * chains(&video), "1° {slow} against 4° {video}");
}
