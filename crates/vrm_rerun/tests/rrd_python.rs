//! The `.rrd` files vrm_rerun writes, read back by Rerun's own tools from the pinned
//! `rerun-sdk==0.36.3` (python/rrd_check.py): `rerun rrd verify` passes (footer included), and
//! every entity we logged is there with its archetype, timelines and instance counts — each
//! compared with what the roadmap, the obstacles and the path independently say.
//!
//! The interpreter is `$VRM_PYTHON`, else `<repo>/.venv/bin/python` (scripts/python-env.sh
//! makes it). Without either the test fails and says how to create it.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;
use vrm_core::plan::{check_nodes, NodeStatus, ObstacleSet};
use vrm_core::preprocess::ProcessedFrameSet;
use vrm_core::preprocess::{BackgroundModel, BackgroundSet, LinkColor, PreprocessConfig, Preprocessor};
use vrm_core::roadmap::{BuildOptions, Roadmap, RoadmapBuilder};
use vrm_core::search::{dijkstra, path_to};
use vrm_core::{BitMask, FrameSet};
use vrm_rerun::logger::node_class;
use vrm_rerun::{LogOptions, RoadmapLogger};
use vrm_sim::Simulator;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn python() -> PathBuf {
    let hint = format!("create the venv with\n  {}/scripts/python-env.sh", repo().display());
    if let Some(p) = std::env::var_os("VRM_PYTHON") {
        let p = PathBuf::from(p);
        assert!(p.exists(), "VRM_PYTHON={} does not exist; {hint}", p.display());
        return p;
    }
    let p = repo().join(".venv/bin/python");
    assert!(p.exists(), "no Python for the rrd test (VRM_PYTHON unset, {} missing): {hint}", p.display());
    p
}

fn rrd_check(path: &Path) -> Value {
    let out =
        Command::new(python()).arg(repo().join("python/rrd_check.py")).arg(path).output().expect("running python");
    assert!(out.status.success(), "rrd_check.py failed:\n{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("rrd_check.py prints JSON")
}

struct Scene {
    roadmap: Roadmap,
    frames: Vec<(FrameSet, ProcessedFrameSet)>,
    obstacles: Vec<BitMask>,
    statuses: Vec<NodeStatus>,
    path: Vec<usize>,
}

/// A simulated CRS A465 roadmap (two cameras), its obstacles and a path between free nodes.
fn scene(samples: usize) -> Scene {
    scene_of(&Simulator::builtin("crs_a465").unwrap(), samples)
}

fn scene_of(sim: &Simulator, samples: usize) -> Scene {
    let links = sim
        .robot_colors()
        .into_iter()
        .enumerate()
        .map(|(i, rgb)| LinkColor { name: format!("link{i}"), rgb })
        .collect();
    let config = PreprocessConfig { links, ..PreprocessConfig::default() };
    let mut backgrounds = BackgroundSet::new();
    for view in sim.render_background() {
        backgrounds.insert(view.camera, BackgroundModel::from_image(view.image));
    }
    let pre = Preprocessor::new(config.clone(), backgrounds.clone()).unwrap();
    let options = BuildOptions { rp: vrm_core::features::RpConfig::with_dim(200), ..BuildOptions::default() };
    let mut builder = RoadmapBuilder::new(options, config).unwrap();
    let names = sim.joint_names();
    let mut frames = Vec::new();
    for f in sim.frames(samples, 7) {
        let fs = f.to_frame_set(sim.frame_time_ns(1_700_000_000_000_000_000, f.index), &names);
        let p = pre.process(&fs).unwrap();
        builder.push(std::slice::from_ref(&p)).unwrap();
        frames.push((fs, p));
    }
    let (roadmap, _) = builder.finish("simulated", "simulated empty scene", backgrounds).unwrap();
    let obstacles: Vec<BitMask> = roadmap
        .params()
        .cameras
        .iter()
        .map(|c| {
            let view = sim.render_obstacles().into_iter().find(|v| v.camera == c.name).unwrap();
            pre.obstacle_mask(&c.name, &view.image).unwrap()
        })
        .collect();
    let statuses = check_nodes(&roadmap, &ObstacleSet::for_roadmap(&roadmap, obstacles.clone()).unwrap()).unwrap();
    let free = |i: usize| statuses[i].is_free();
    let start = (0..roadmap.len()).find(|&i| free(i)).unwrap();
    let tree = dijkstra(roadmap.graph(), start, free);
    // The free node farthest (in hops) that the start reaches.
    let path = (0..roadmap.len())
        .filter_map(|t| path_to(&tree, t))
        .max_by_key(|p| (p.len(), std::cmp::Reverse(p.last().copied())))
        .unwrap();
    assert!(path.len() >= 3, "test scene needs a path of at least 3 nodes, got {path:?}");
    Scene { roadmap, frames, obstacles, statuses, path }
}

fn entity<'a>(v: &'a Value, path: &str) -> &'a Value {
    let e = &v["entities"][path];
    assert!(
        !e.is_null(),
        "entity {path} missing from the .rrd; entities: {:?}",
        v["entities"].as_object().map(|o| o.keys().collect::<Vec<_>>())
    );
    e
}

fn archetypes(e: &Value) -> Vec<&str> {
    e["archetypes"].as_array().unwrap().iter().map(|a| a.as_str().unwrap()).collect()
}

fn count(e: &Value, component: &str) -> u64 {
    e["last"][component].as_u64().unwrap_or_else(|| panic!("{component} not in {e}"))
}

#[test]
fn rrd_reads_back_with_rerun_sdk() {
    let s = scene(150);
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("scene.rrd");
    let frames_logged = 12;
    let node_images = vrm_rerun::sample_indices(s.roadmap.len(), 20);
    {
        let rec = rerun::RecordingStreamBuilder::new(vrm_rerun::APPLICATION_ID).save(&file).unwrap();
        let logger = RoadmapLogger::new(rec, LogOptions::default());
        let cameras: Vec<String> = s.roadmap.params().cameras.iter().map(|c| c.name.clone()).collect();
        logger.log_cameras(&cameras).unwrap();
        logger.send_blueprint(vrm_rerun::blueprint::LayoutOptions { with_path: true, ..Default::default() }).unwrap();
        for (i, (raw, p)) in s.frames.iter().take(frames_logged).enumerate() {
            logger.log_frame_set(i as u64, Some(raw), p).unwrap();
        }
        let drawn = logger.log_roadmap(&s.roadmap).unwrap();
        assert!(!drawn.thinned && drawn.graph);
        logger.log_obstacles(&s.obstacles).unwrap();
        logger.log_statuses(&s.statuses).unwrap();
        logger.log_path(&s.roadmap, &s.path).unwrap();
        logger.log_node_images(&s.roadmap, &node_images).unwrap();
        logger
            .log_table(vrm_rerun::paths::STATS_BUILD, "Build", &[("nodes".into(), s.roadmap.len().to_string())])
            .unwrap();
        logger.finish().unwrap();
    }
    let v = rrd_check(&file);
    assert!(v["verify"]["ok"].as_bool().unwrap(), "rerun rrd verify failed: {}", v["verify"]["output"]);
    assert_eq!(v["recordings"], 1);
    assert_eq!(v["blueprints"], 1, "the blueprint is in the file");
    assert_eq!(v["application_ids"][0], "vrm");

    let n = s.roadmap.len() as u64;
    let edges = s.roadmap.graph().edge_count() as u64;
    let colliding = s.statuses.iter().filter(|st| !st.is_free()).count() as u64;
    assert!(colliding > 0 && colliding < n, "the obstacles must remove some nodes, not all: {colliding}/{n}");

    // Cameras: images and foreground masks on frame + time, obstacle masks static.
    for cam in ["front", "side"] {
        let img = entity(&v, &format!("/cameras/{cam}/image"));
        assert_eq!(archetypes(img), ["Image"]);
        assert_eq!(img["rows"], (frames_logged + node_images.len() + s.path.len()) as u64);
        assert_eq!(img["timelines"], serde_json::json!(["frame", "log_time", "node", "path_step", "time"]));
        assert_eq!(img["time_range"]["frame"], serde_json::json!([0, node_images.last().copied().unwrap()]));
        let fg = entity(&v, &format!("/cameras/{cam}/foreground"));
        assert_eq!(archetypes(fg), ["SegmentationImage"]);
        assert_eq!(fg["rows"], img["rows"]);
        let (w, h) = s.roadmap.params().cameras.iter().find(|c| c.name == cam).map(|c| (c.width, c.height)).unwrap();
        assert_eq!(fg["values"]["SegmentationImage:format"], serde_json::json!({"width": w, "height": h}));
        for e in [format!("/cameras/{cam}/obstacle"), format!("/path/{cam}/obstacle")] {
            let ob = entity(&v, &e);
            assert_eq!(archetypes(ob), ["SegmentationImage"]);
            assert_eq!(ob["static"], true);
        }
        let pi = entity(&v, &format!("/path/{cam}/image"));
        assert_eq!(archetypes(pi), ["Image"]);
        assert_eq!(pi["rows"], s.path.len() as u64);
        assert_eq!(pi["time_range"]["path_step"], serde_json::json!([0, s.path.len() - 1]));
    }
    for ctx in ["/cameras", "/roadmap", "/path"] {
        assert_eq!(archetypes(entity(&v, ctx)), ["AnnotationContext"]);
    }

    // The roadmap: every node, classes from the statuses and the path.
    let nodes = entity(&v, "/roadmap/nodes");
    assert_eq!(archetypes(nodes), ["Points3D"]);
    assert_eq!(nodes["static"], true);
    assert_eq!(count(nodes, "Points3D:positions"), n);
    let hist = &nodes["values"]["Points3D:class_ids"];
    let path_len = s.path.len() as u64;
    assert_eq!(hist[node_class::COLLIDING.to_string()], colliding, "{hist}");
    assert_eq!(hist[node_class::START.to_string()], 1, "{hist}");
    assert_eq!(hist[node_class::GOAL.to_string()], 1, "{hist}");
    assert_eq!(hist[node_class::PATH.to_string()], path_len - 2, "{hist}");
    assert_eq!(hist[node_class::FREE.to_string()], n - colliding - path_len, "{hist}");
    let edges_e = entity(&v, "/roadmap/edges");
    assert_eq!(archetypes(edges_e), ["LineStrips3D"]);
    assert_eq!(count(edges_e, "LineStrips3D:strips"), edges);
    // The recorded trajectory: one strip a run of consecutive frame sets that are graph
    // neighbours (either one in the other's k-NN list).
    let (_, runs) = trajectory_runs(&s.roadmap);
    let trajectory = entity(&v, "/roadmap/trajectory");
    assert_eq!(archetypes(trajectory), ["LineStrips3D"]);
    assert_eq!(trajectory["last"]["LineStrips3D:strips"].as_u64().unwrap_or(0), runs);
    let path_e = entity(&v, "/roadmap/path");
    assert_eq!(path_e["values"]["LineStrips3D:strips"], serde_json::json!([path_len]));
    let cursor = entity(&v, "/roadmap/path_cursor");
    assert_eq!(cursor["rows"], path_len);
    let graph = entity(&v, "/roadmap/graph");
    assert_eq!(archetypes(graph), ["GraphEdges", "GraphNodes"]);
    assert_eq!(count(graph, "GraphNodes:node_ids"), n);
    assert_eq!(count(graph, "GraphEdges:edges"), edges);
    let info = entity(&v, "/roadmap/info");
    assert_eq!(archetypes(info), ["TextDocument"]);
    let text = info["values"]["TextDocument:text"].as_str().unwrap();
    assert!(text.contains(&format!("| nodes | {n} |")) && text.contains("(all)"), "{text}");

    // The scree plot and the estimated DOF.
    let dim = s.roadmap.dimension().unwrap();
    let scree = entity(&v, "/dimension/scree");
    assert_eq!(archetypes(scree), ["BarChart"]);
    assert_eq!(scree["values"]["BarChart:values"]["len"], dim.residual.len() as u64);
    assert_eq!(archetypes(entity(&v, "/dimension/estimated_dof")), ["BarChart"]);
    assert_eq!(archetypes(entity(&v, "/stats/build")), ["TextDocument"]);

    // The blueprint: cameras side by side, path views, the manifold, the scree.
    let views: Vec<(String, String)> = v["views"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| (x["class"].as_str().unwrap_or("").to_owned(), x["origin"].as_str().unwrap_or("").to_owned()))
        .collect();
    for want in [
        ("2D", "/cameras/front"),
        ("2D", "/cameras/side"),
        ("2D", "/path/front"),
        ("2D", "/path/side"),
        ("3D", "/roadmap"),
        ("BarChart", "/dimension"),
        ("Graph", "/roadmap/graph"),
    ] {
        assert!(views.iter().any(|(c, o)| c == want.0 && o == want.1), "view {want:?} missing: {views:?}");
    }
}

/// Steps and runs of the recorded motion, from the directed k-NN lists.
fn trajectory_runs(roadmap: &Roadmap) -> (u64, u64) {
    let g = roadmap.graph();
    let (mut steps, mut runs, mut in_run) = (0u64, 0u64, false);
    for i in 0..roadmap.len().saturating_sub(1) {
        let step = g.knn_ids(i).contains(&(i as u32 + 1)) || g.knn_ids(i + 1).contains(&(i as u32));
        steps += u64::from(step);
        runs += u64::from(step && !in_run);
        in_run = step;
    }
    (steps, runs)
}

#[test]
fn a_video_s_recorded_motion_is_drawn_on_the_manifold() {
    let mut scenario = Simulator::builtin("crs_a465").unwrap().scenario().clone();
    scenario.motion = vrm_sim::MotionSpec::video(4.0);
    let s = scene_of(&Simulator::new(scenario).unwrap(), 150);
    let random = scene(150);
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("video.rrd");
    let drawn = {
        let rec = rerun::RecordingStreamBuilder::new(vrm_rerun::APPLICATION_ID).save(&file).unwrap();
        let logger = RoadmapLogger::new(rec, LogOptions::default());
        let drawn = logger.log_roadmap(&s.roadmap).unwrap();
        logger.finish().unwrap();
        drawn
    };
    let (steps, runs) = trajectory_runs(&s.roadmap);
    assert_eq!((drawn.trajectory_steps as u64, drawn.trajectory_runs as u64), (steps, runs));
    // At 4° a frame nearly every frame is its successor's neighbour; independent poses
    // are by chance, about 2k / n of them (0.13: some 20 of 149 steps).
    assert!(steps >= 140, "video: {steps} of 149 steps");
    let chance = trajectory_runs(&random.roadmap).0;
    assert!(chance <= 37, "random poses: {chance} of 149 steps");
    let v = rrd_check(&file);
    assert!(v["verify"]["ok"].as_bool().unwrap(), "rerun rrd verify failed: {}", v["verify"]["output"]);
    let trajectory = entity(&v, "/roadmap/trajectory");
    assert_eq!(count(trajectory, "LineStrips3D:strips"), runs);
    let text = entity(&v, "/roadmap/info")["values"]["TextDocument:text"].as_str().unwrap().to_owned();
    assert!(text.contains(&format!("{steps} of 149 consecutive frame sets are neighbours")), "{text}");
}

#[test]
fn large_roadmaps_thin_edges_and_say_so() {
    let s = scene(80);
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("thin.rrd");
    let options = LogOptions { max_edges: 100, max_graph_nodes: 10, max_images: 5, ..LogOptions::default() };
    let n = s.roadmap.len();
    // Independent count: distinct undirected pairs among each node's first m k-NN entries.
    let m = (100 / n).max(1);
    let mut want = std::collections::BTreeSet::new();
    for i in 0..n {
        for &j in s.roadmap.graph().knn_ids(i).iter().filter(|&&j| (j as usize) < n).take(m) {
            want.insert((i.min(j as usize), i.max(j as usize)));
        }
    }
    {
        let rec = rerun::RecordingStreamBuilder::new(vrm_rerun::APPLICATION_ID).save(&file).unwrap();
        let logger = RoadmapLogger::new(rec, options.clone());
        let drawn = logger.log_roadmap(&s.roadmap).unwrap();
        assert!(drawn.thinned && !drawn.graph);
        assert_eq!(drawn.edges_shown, want.len());
        logger.log_node_images(&s.roadmap, &vrm_rerun::sample_indices(n, options.max_images)).unwrap();
        logger.finish().unwrap();
    }
    let v = rrd_check(&file);
    assert!(v["verify"]["ok"].as_bool().unwrap(), "rerun rrd verify failed: {}", v["verify"]["output"]);
    assert_eq!(count(entity(&v, "/roadmap/edges"), "LineStrips3D:strips"), want.len() as u64);
    let text = entity(&v, "/roadmap/info")["values"]["TextDocument:text"].as_str().unwrap().to_owned();
    assert!(text.contains("thinned for display"), "{text}");
    assert!(v["entities"]["/roadmap/graph"].is_null(), "no graph view above max_graph_nodes");
    assert_eq!(entity(&v, "/cameras/front/image")["rows"], 5);
}
