//! Validity-checker benchmarks (divan): the obstacle check of every node of a roadmap of
//! `VRM_BENCH_N` nodes (default 20000, the paper's setting) × two 100×100 views whose
//! masks are thick random "arms" from near a base, as in a robot's images.
//!
//! Benches:
//! - `check_nodes_full`: every node against two obstacle masks (O(n), bounding rows and
//!   word columns only);
//! - `checker_new`: `ValidityChecker::new` (node bounding boxes + the full check);
//! - `update_after_1px_move`: `ValidityChecker::update` after both obstacles move one
//!   pixel (only nodes whose boxes touch the changed region are rechecked).
//!
//! - `load`: `Roadmap::load` / `Roadmap::open` of that roadmap saved with 2,000-dimension
//!   features (the size of an rp-l2 roadmap: about 400 MB), from the page cache;
//! - `lazy_search`: a lazy plan query on a 20,000-node 3-D k-NN graph whose validator
//!   refuses a third of the edges (many rounds): the incremental search against
//!   Dijkstra from scratch every round (the planner before it);
//! - `validate_edges` (`none`, `lts`, `itp`, `vitp`): 4,000 edges of a 3,000-node roadmap
//!   of a planar 2-link arm (two 100×100 views, tracked points on the links, each link in
//!   its colour) validated one after the other against one obstacle per view (visual
//!   ITP's link shapes read on first use, then cached);
//! - `plan_query` (`none`, `lts`, `itp`, `vitp`): a lazy plan query on that roadmap;
//! - `dijkstra_ours` / `dijkstra_petgraph`, `components_ours` / `components_petgraph`:
//!   the graph code against `petgraph` on the same graph.
//!
//! `cargo bench -p vrm_core --bench plan`; `vrm bench plan` measures the same on a
//! simulated CRS A465 roadmap, with plan queries.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::sync::OnceLock;

use divan::Bencher;
use vrm_core::features::Metric;
use vrm_core::knn::{exact_l2, ExactOptions, KnnGraph};
use vrm_core::plan::{
    check_nodes, draw_segment, validator_by_name, ObstacleSet, Planner, Query, SweepOptions, Terminal, ValidityChecker,
};
use vrm_core::preprocess::{LinkColor, PreprocessConfig, ProcessedFrameSet, ProcessedView};
use vrm_core::roadmap::{BuildOptions, Roadmap, RoadmapBuilder};
use vrm_core::search::{dijkstra, shortest_to_goal, IncrementalSearch};
use vrm_core::{BitMask, JointState, RgbImage, TrackedPoint};

const SIDE: u32 = 100;

fn n() -> usize {
    std::env::var("VRM_BENCH_N").ok().and_then(|v| v.parse().ok()).unwrap_or(20_000)
}

/// xorshift, deterministic.
struct Rng(u64);

impl Rng {
    fn below(&mut self, n: u32) -> u32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 % u64::from(n.max(1))) as u32
    }
}

fn roadmap() -> &'static Roadmap {
    static ROADMAP: OnceLock<Roadmap> = OnceLock::new();
    ROADMAP.get_or_init(|| {
        let mut rng = Rng(7);
        let options = BuildOptions { metric: Metric::Joint, k: 10, ..BuildOptions::default() };
        let mut builder = RoadmapBuilder::new(options, PreprocessConfig::default()).unwrap();
        let frames: Vec<ProcessedFrameSet> = (0..n())
            .map(|i| {
                let views = ["front", "side"]
                    .iter()
                    .map(|camera| {
                        let mut mask = BitMask::new(SIDE, SIDE);
                        let (bx, by) = (45.0 + rng.below(10) as f32, 80.0 + rng.below(10) as f32);
                        let (ex, ey) = (rng.below(SIDE) as f32 + 0.5, rng.below(SIDE) as f32 + 0.5);
                        draw_segment(&mut mask, [bx, by], [ex, ey], 3.0);
                        let mut foreground = RgbImage::new(SIDE, SIDE);
                        for y in 0..SIDE {
                            for x in 0..SIDE {
                                if mask.get(x, y) {
                                    foreground.put(x, y, [200, 40, 40]);
                                }
                            }
                        }
                        ProcessedView {
                            camera: (*camera).into(),
                            stamp_ns: i as i64,
                            foreground,
                            mask,
                            links: Vec::new(),
                            tracked_points: None,
                        }
                    })
                    .collect();
                ProcessedFrameSet {
                    time_ns: i as i64,
                    views,
                    joints: Some(JointState { names: vec!["j".into()], positions: vec![i as f64 * 1e-3] }),
                }
            })
            .collect();
        for chunk in frames.chunks(1024) {
            builder.push(chunk).unwrap();
        }
        builder.finish("bench", "bench", Default::default()).unwrap().0
    })
}

fn obstacles(dx: u32) -> ObstacleSet {
    let rect = |x0: u32, y0: u32, s: u32| {
        BitMask::from_fn(SIDE, SIDE, |x, y| (x0..x0 + s).contains(&x) && (y0..y0 + s).contains(&y))
    };
    ObstacleSet::for_roadmap(roadmap(), vec![rect(20 + dx, 20, 12), rect(60, 30 + dx, 12)]).unwrap()
}

#[divan::bench(sample_count = 20)]
fn check_nodes_full(bencher: Bencher) {
    let (r, o) = (roadmap(), obstacles(0));
    bencher.bench(|| check_nodes(r, &o).unwrap());
}

#[divan::bench(sample_count = 20)]
fn checker_new(bencher: Bencher) {
    let (r, o) = (roadmap(), obstacles(0));
    bencher.bench(|| ValidityChecker::new(r, o.clone()).unwrap());
}

#[divan::bench(sample_count = 20)]
fn update_after_1px_move(bencher: Bencher) {
    let r = roadmap();
    let (a, b) = (obstacles(0), obstacles(1));
    bencher.with_inputs(|| ValidityChecker::new(r, a.clone()).unwrap()).bench_local_values(|mut checker| {
        checker.update(r, b.clone()).unwrap();
        checker
    });
}

/// The bench roadmap with 2,000-dimension features, saved once to a temporary file.
fn saved() -> &'static std::path::Path {
    static FILE: OnceLock<(tempfile::TempDir, std::path::PathBuf)> = OnceLock::new();
    &FILE
        .get_or_init(|| {
            let mut r = roadmap().clone().into_parts();
            let mut rng = Rng(11);
            let dim = 2000;
            let n = r.nodes.len();
            let data = (0..n * dim).map(|_| rng.below(1000) as f32 * 1e-3).collect();
            r.features = vrm_core::features::FeatureMatrix::new(n, dim, data).unwrap();
            let r = vrm_core::roadmap::Roadmap::from_parts(r).unwrap();
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("bench.vrm");
            r.save(&path).unwrap();
            (dir, path)
        })
        .1
}

#[divan::bench(sample_count = 10)]
fn load(bencher: Bencher) {
    let path = saved();
    bencher.bench(|| Roadmap::load(path).unwrap());
}

#[divan::bench(sample_count = 10)]
fn open(bencher: Bencher) {
    let path = saved();
    bencher.bench(|| Roadmap::open(path).unwrap());
}

/// 20,000 random points in the unit cube, k = 10.
fn cube_graph() -> &'static KnnGraph {
    static G: OnceLock<KnnGraph> = OnceLock::new();
    G.get_or_init(|| {
        let mut rng = Rng(3);
        let data = (0..n() * 3).map(|_| rng.below(1 << 20) as f32 / (1 << 20) as f32).collect();
        let x = vrm_core::features::FeatureMatrix::new(n(), 3, data).unwrap();
        exact_l2(&x, 10, &ExactOptions::default()).unwrap()
    })
}

/// Edges refused by the lazy bench's validator: a third, by a hash of the pair.
fn refused(a: usize, b: usize) -> bool {
    let (a, b) = (a.min(b) as u64, a.max(b) as u64);
    (a.wrapping_mul(0x9e37_79b9).wrapping_add(b.wrapping_mul(0x85eb_ca6b)) ^ 0x5bd1).is_multiple_of(3)
}

/// The lazy loop of the planner, with `search` answering each round.
fn lazy_rounds(g: &KnnGraph, mut search: impl FnMut(&[(usize, usize)]) -> Option<(Vec<usize>, f64)>) -> usize {
    let mut rounds = 0;
    let mut new = Vec::new();
    while let Some((path, _)) = search(&new) {
        rounds += 1;
        new = path.windows(2).map(|e| (e[0], e[1])).filter(|&(a, b)| refused(a, b)).collect();
        if new.is_empty() {
            break;
        }
    }
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| eprintln!("lazy bench query: {rounds} rounds on {} nodes", g.len()));
    rounds
}

fn lazy_query(g: &KnnGraph) -> (Vec<(usize, f64)>, Vec<f64>) {
    let mut goal = vec![f64::INFINITY; g.len()];
    goal[g.len() - 1] = 0.0;
    (vec![(0, 0.0)], goal)
}

#[divan::bench(sample_count = 10)]
fn lazy_search_incremental(bencher: Bencher) {
    let g = cube_graph();
    let (start, goal) = lazy_query(g);
    bencher.bench(|| {
        let mut s = IncrementalSearch::new(g, &start, goal.clone());
        lazy_rounds(g, |new| {
            for &(a, b) in new {
                s.refuse(g, a, b);
            }
            s.search(g, |_| true)
        })
    });
}

#[divan::bench(sample_count = 10)]
fn lazy_search_from_scratch(bencher: Bencher) {
    let g = cube_graph();
    let (start, goal) = lazy_query(g);
    bencher.bench(|| {
        let mut known = std::collections::HashSet::new();
        lazy_rounds(g, |new| {
            known.extend(new.iter().map(|&(a, b)| (a.min(b), a.max(b))));
            shortest_to_goal(g, &start, &goal, |_| true, |u, _, v| !known.contains(&(u.min(v), u.max(v))))
        })
    });
}

#[divan::bench(sample_count = 20)]
fn dijkstra_ours(bencher: Bencher) {
    let g = cube_graph();
    bencher.bench(|| dijkstra(g, 0, |_| true).dist[g.len() - 1]);
}

#[divan::bench(sample_count = 20)]
fn dijkstra_petgraph(bencher: Bencher) {
    let g = cube_graph();
    let pg = petgraph::graph::UnGraph::<(), f64, u32>::from_edges(g.edges().map(|(a, b, w)| (a, b, f64::from(w))));
    bencher.bench(|| {
        let d = petgraph::algo::dijkstra(&pg, petgraph::graph::NodeIndex::new(0), None, |e| *e.weight());
        d.get(&petgraph::graph::NodeIndex::new(g.len() - 1)).copied()
    });
}

#[divan::bench(sample_count = 20)]
fn components_ours(bencher: Bencher) {
    let g = cube_graph();
    bencher.bench(|| g.connected_components().count);
}

#[divan::bench(sample_count = 20)]
fn components_petgraph(bencher: Bencher) {
    let g = cube_graph();
    let pg = petgraph::graph::UnGraph::<(), f32, u32>::from_edges(g.edges());
    bencher.bench(|| petgraph::algo::connected_components(&pg));
}

/// Nodes of the arm roadmap of the validator benches (`VRM_BENCH_ARM_N`, default 3000).
/// The arm's link colours: upper arm, forearm.
const ARM_RGB: [[u8; 3]; 2] = [[200, 40, 40], [40, 90, 220]];

fn arm_n() -> usize {
    std::env::var("VRM_BENCH_ARM_N").ok().and_then(|v| v.parse().ok()).unwrap_or(3000)
}

/// A planar 2-link arm at random joint angles, seen by two 100×100 cameras (the second
/// mirrored and shifted), its links drawn 3 px thick in two colours (the preprocessing's
/// link colours, for visual ITP) with 6 tracked points per link on their axes; k = 10
/// joint-space graph.
fn arm_roadmap() -> &'static Roadmap {
    static ROADMAP: OnceLock<Roadmap> = OnceLock::new();
    ROADMAP.get_or_init(|| {
        let mut rng = Rng(5);
        let options = BuildOptions { metric: Metric::Joint, k: 10, ..BuildOptions::default() };
        let links = ARM_RGB.iter().enumerate().map(|(i, &rgb)| LinkColor { name: format!("link{i}"), rgb }).collect();
        let mut builder =
            RoadmapBuilder::new(options, PreprocessConfig { links, ..PreprocessConfig::default() }).unwrap();
        let frames: Vec<ProcessedFrameSet> = (0..arm_n())
            .map(|i| {
                let q = [rng.below(6283) as f64 * 1e-3, rng.below(6283) as f64 * 1e-3 - std::f64::consts::PI];
                let views = [("front", 1.0f32, 0.0f32), ("side", -1.0, 6.0)]
                    .iter()
                    .map(|&(camera, mirror, shift)| {
                        let base = [50.0 + shift, 55.0f32];
                        let elbow = [base[0] + mirror * 24.0 * q[0].cos() as f32, base[1] + 24.0 * q[0].sin() as f32];
                        let a = q[0] + q[1];
                        let tip = [elbow[0] + mirror * 20.0 * a.cos() as f32, elbow[1] + 20.0 * a.sin() as f32];
                        let mut upper = BitMask::new(SIDE, SIDE);
                        draw_segment(&mut upper, base, elbow, 3.0);
                        let mut mask = upper.clone();
                        draw_segment(&mut mask, elbow, tip, 3.0);
                        let mut foreground = RgbImage::new(SIDE, SIDE);
                        for y in 0..SIDE {
                            for x in 0..SIDE {
                                if mask.get(x, y) {
                                    foreground.put(x, y, ARM_RGB[usize::from(!upper.get(x, y))]);
                                }
                            }
                        }
                        let forearm = BitMask::from_fn(SIDE, SIDE, |x, y| mask.get(x, y) && !upper.get(x, y));
                        let mut points = Vec::new();
                        for (link, (p, r)) in [(base, elbow), (elbow, tip)].into_iter().enumerate() {
                            for s in 0..6 {
                                let t = s as f32 / 5.0;
                                let (u, v) = (p[0] + t * (r[0] - p[0]), p[1] + t * (r[1] - p[1]));
                                points.push(TrackedPoint { link: link as u16, u, v, visible: true });
                            }
                        }
                        ProcessedView {
                            camera: camera.into(),
                            stamp_ns: i as i64,
                            foreground,
                            mask,
                            links: vec![upper, forearm],
                            tracked_points: Some(points),
                        }
                    })
                    .collect();
                ProcessedFrameSet {
                    time_ns: i as i64,
                    views,
                    joints: Some(JointState { names: vec!["q1".into(), "q2".into()], positions: q.to_vec() }),
                }
            })
            .collect();
        for chunk in frames.chunks(1024) {
            builder.push(chunk).unwrap();
        }
        builder.finish("bench", "bench", Default::default()).unwrap().0
    })
}

/// One 14×14 obstacle per view of the arm roadmap, inside the arm's reach.
fn arm_obstacles() -> ObstacleSet {
    let rect = |x0: u32, y0: u32| {
        BitMask::from_fn(SIDE, SIDE, |x, y| (x0..x0 + 14).contains(&x) && (y0..y0 + 14).contains(&y))
    };
    ObstacleSet::for_roadmap(arm_roadmap(), vec![rect(62, 62), rect(24, 60)]).unwrap()
}

const VALIDATORS: [&str; 4] = ["none", "lts", "itp", "vitp"];

/// The first 4,000 edges of the arm roadmap validated one after the other on this
/// thread (`is_safe`), per validator.
#[divan::bench(args = VALIDATORS, sample_count = 10)]
fn validate_edges(bencher: Bencher, name: &str) {
    let r = arm_roadmap();
    let o = arm_obstacles();
    let validator = validator_by_name(name, SweepOptions { radius: 3.0, ..SweepOptions::default() }).unwrap();
    let edges: Vec<(usize, usize)> = r.graph().edges().take(4000).map(|(a, b, _)| (a as usize, b as usize)).collect();
    bencher.bench(|| edges.iter().filter(|&&(a, b)| validator.is_safe(r, &o, a, b).unwrap()).count());
}

/// A lazy plan query between two far nodes of the arm roadmap, per validator.
#[divan::bench(args = VALIDATORS, sample_count = 10)]
fn plan_query(bencher: Bencher, name: &str) {
    let r = arm_roadmap();
    let o = arm_obstacles();
    let statuses = check_nodes(r, &o).unwrap();
    let validator = validator_by_name(name, SweepOptions { radius: 3.0, ..SweepOptions::default() }).unwrap();
    // The free nodes nearest to two far poses: the elbow straight, the shoulder at 0.5
    // and at 3.6 rad.
    let nearest_free = |q: [f64; 2]| {
        let d = |i: usize| r.nodes()[i].joints.as_deref().map_or(f64::INFINITY, |j| (j[0] - q[0]).hypot(j[1] - q[1]));
        (0..r.len()).filter(|&i| statuses[i].is_free()).min_by(|&a, &b| d(a).total_cmp(&d(b))).unwrap()
    };
    let (start, goal) = (nearest_free([0.5, 0.0]), nearest_free([3.6, 0.0]));
    let planner = Planner::lazy(r, &statuses, &o, &*validator);
    let query = Query { start: Terminal::Node(start), goal: Terminal::Node(goal) };
    let p = planner.plan(&query, &|_, _| true).unwrap();
    eprintln!(
        "plan bench query ({name}): {:?}, {} nodes, {} edges validated",
        p.status,
        p.path.len(),
        p.edges_validated
    );
    bencher.bench(|| planner.plan(&query, &|_, _| true).unwrap().path.len());
}

fn main() {
    divan::main();
}
