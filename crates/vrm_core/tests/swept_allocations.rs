//! Validating an edge allocates nothing: the image validators (`none`, `lts`, `itp`,
//! `jnst` with precomputed features, and `vitp` with precomputed link shapes) write their swept images into the caller's buffers
//! or this thread's reused ones, and keep their scratch per thread. A counting global
//! allocator counts this thread's allocations while thousands of roadmap edges and
//! attachment edges are validated after a warm-up: the count is zero, whatever the
//! number of edges.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use vrm_core::features::Metric;
use vrm_core::plan::local::with_swept_buffers;
use vrm_core::plan::{
    draw_segment, swept_buffers, validator_by_name, Jnst, MotionValidator, ObstacleSet, PoseImage, SweepOptions,
    VisualItp,
};
use vrm_core::preprocess::{LinkColor, PreprocessConfig, ProcessedFrameSet, ProcessedView};
use vrm_core::roadmap::{BuildOptions, Roadmap, RoadmapBuilder};
use vrm_core::{BitMask, JointState, RgbImage, TrackedPoint};

thread_local! {
    /// Whether this thread's allocations are being counted.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    /// This thread's allocations since counting started.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

/// The system allocator, counting the allocations (and reallocations) of the threads
/// that ask for it.
struct CountingAllocator;

fn count_one() {
    // `try_with`: a thread's locals may be gone while it exits.
    let _ = COUNTING.try_with(|counting| {
        if counting.get() {
            let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        }
    });
}

// SAFETY: every call is passed on to the system allocator unchanged; the counting
// touches only const-initialised thread-locals without destructors (no allocation).
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_one();
        // SAFETY: the caller's contract, passed on.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count_one();
        // SAFETY: the caller's contract, passed on.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_one();
        // SAFETY: the caller's contract, passed on.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller's contract, passed on.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

/// The allocations this thread makes while running `f`.
fn allocations_in(f: impl FnOnce()) -> usize {
    ALLOCATIONS.with(|n| n.set(0));
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    ALLOCATIONS.with(Cell::get)
}

const SIDE: u32 = 64;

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

/// The arm's link colours, when it is painted by link.
const LINK_RGB: [[u8; 3]; 2] = [[220, 50, 50], [40, 90, 220]];

/// A planar 2-link arm at joint angles `q`, seen by two cameras (the second mirrored):
/// its links 2 px thick, 5 tracked points per link on their axes; painted with a
/// texture, or (`by_link`) each link in its colour of [`LINK_RGB`], with the link masks.
fn arm(time_ns: i64, q: [f64; 2], by_link: bool) -> ProcessedFrameSet {
    let views = [("front", 1.0f32), ("side", -1.0)]
        .iter()
        .map(|&(camera, mirror)| {
            let base = [32.0f32, 34.0];
            let elbow = [base[0] + mirror * 15.0 * q[0].cos() as f32, base[1] + 15.0 * q[0].sin() as f32];
            let a = q[0] + q[1];
            let tip = [elbow[0] + mirror * 12.0 * a.cos() as f32, elbow[1] + 12.0 * a.sin() as f32];
            let mut mask = BitMask::new(SIDE, SIDE);
            draw_segment(&mut mask, base, elbow, 2.0);
            let mut forearm = BitMask::new(SIDE, SIDE);
            draw_segment(&mut forearm, elbow, tip, 2.0);
            let upper = mask.clone();
            mask.union_with(&forearm);
            let mut foreground = RgbImage::new(SIDE, SIDE);
            for y in 0..SIDE {
                for x in 0..SIDE {
                    if by_link && mask.get(x, y) {
                        foreground.put(x, y, LINK_RGB[usize::from(!upper.get(x, y))]);
                    } else if mask.get(x, y) {
                        // A texture, so that Shi-Tomasi finds corners for JNST.
                        foreground.put(x, y, if (x / 2 + y / 2) % 2 == 0 { [250, 200, 10] } else { [40, 60, 200] });
                    }
                }
            }
            let links = if by_link {
                let forearm_only = BitMask::from_fn(SIDE, SIDE, |x, y| forearm.get(x, y) && !upper.get(x, y));
                vec![upper, forearm_only]
            } else {
                Vec::new()
            };
            let mut points = Vec::new();
            for (link, (p, r)) in [(base, elbow), (elbow, tip)].into_iter().enumerate() {
                for s in 0..5 {
                    let t = s as f32 / 4.0;
                    let (u, v) = (p[0] + t * (r[0] - p[0]), p[1] + t * (r[1] - p[1]));
                    points.push(TrackedPoint { link: link as u16, u, v, visible: s % 4 != 3 });
                }
            }
            ProcessedView {
                camera: camera.into(),
                stamp_ns: time_ns,
                foreground,
                mask,
                links,
                tracked_points: Some(points),
            }
        })
        .collect();
    ProcessedFrameSet {
        time_ns,
        views,
        joints: Some(JointState { names: vec!["q1".into(), "q2".into()], positions: q.to_vec() }),
    }
}

/// 400 random poses of the arm, k = 8 joint-space graph (`by_link`: as [`arm`], with the
/// link colours in the preprocessing).
fn arm_roadmap(by_link: bool) -> Roadmap {
    let mut rng = Rng(0x5eed);
    let options = BuildOptions { metric: Metric::Joint, k: 8, ..BuildOptions::default() };
    let links = if by_link {
        LINK_RGB.iter().enumerate().map(|(i, &rgb)| LinkColor { name: format!("link{i}"), rgb }).collect()
    } else {
        Vec::new()
    };
    let mut builder = RoadmapBuilder::new(options, PreprocessConfig { links, ..PreprocessConfig::default() }).unwrap();
    let frames: Vec<ProcessedFrameSet> = (0..400)
        .map(|i| {
            let q = [f64::from(rng.below(6283)) * 1e-3, f64::from(rng.below(6283)) * 1e-3 - std::f64::consts::PI];
            arm(i, q, by_link)
        })
        .collect();
    builder.push(&frames).unwrap();
    builder.finish("alloc", "alloc", Default::default()).unwrap().0
}

#[test]
fn validating_edges_allocates_nothing_after_a_warm_up() {
    let sweep = SweepOptions { radius: 2.0, ..SweepOptions::default() };
    let textured = arm_roadmap(false);
    let mut validators: Vec<(&str, Box<dyn MotionValidator + Send>)> =
        ["none", "lts", "itp", "jseg"].iter().map(|&n| (n, validator_by_name(n, sweep).unwrap())).collect();
    validators.push(("jnst (precomputed)", Box::new(Jnst::precompute(&textured, 1.0).unwrap())));
    for (name, v) in &validators {
        validate_without_allocating(&textured, false, name, &**v);
    }
    let by_link = arm_roadmap(true);
    let vitp = VisualItp::default().precompute(&by_link).unwrap();
    validate_without_allocating(&by_link, true, "vitp (precomputed)", &vitp);
}

/// Validates every edge of `r` and a start pose's attachment edges with `v`, once to warm
/// up, then counting this thread's allocations: none.
fn validate_without_allocating(r: &Roadmap, by_link: bool, name: &str, v: &dyn MotionValidator) {
    let rect =
        |x0: u32, y0: u32| BitMask::from_fn(SIDE, SIDE, |x, y| (x0..x0 + 9).contains(&x) && (y0..y0 + 9).contains(&y));
    let o = ObstacleSet::for_roadmap(r, vec![rect(40, 40), rect(15, 38)]).unwrap();
    let edges: Vec<(usize, usize)> = r.graph().edges().map(|(a, b, _)| (a as usize, b as usize)).collect();
    assert!(edges.len() > 1000, "{} edges", edges.len());
    // A start pose attached to node 0 and its neighbours.
    let near: Vec<(usize, f32)> =
        std::iter::once(0).chain(r.graph().neighbors(0).iter().map(|&q| q as usize)).map(|q| (q, 0.1)).collect();
    let q0 = r.nodes()[0].joints.clone().unwrap();
    let pose = PoseImage::new(r, &arm(-1, [q0[0] + 0.05, q0[1] - 0.05], by_link)).unwrap().attach_to(near.clone());
    assert_eq!(pose.link_shapes.is_some(), by_link, "the pose's link shapes are read with it");
    let mut out = swept_buffers(r);
    // Everything a plan query asks of a validator, over `edges`; the numbers of safe
    // edges and of edges refused cheaply.
    let mut validate = |edges: &[(usize, usize)]| {
        let (mut safe, mut screened) = (0, 0);
        for &(a, b) in edges {
            safe += usize::from(v.is_safe(r, &o, a, b).unwrap());
            screened += usize::from(v.refuses_cheaply(r, &o, a, b));
            // The caller's buffers, and this thread's.
            v.swept(r, a, b, &mut out).unwrap();
            with_swept_buffers(r, |bufs| v.swept(r, b, a, bufs)).unwrap();
        }
        for &(q, _) in &near {
            safe += usize::from(v.pose_edge_is_safe(r, &o, &pose, q).unwrap());
            v.swept_to_pose(r, &pose, q, &mut out).unwrap();
        }
        (safe, screened)
    };
    let warm = validate(&edges);
    // Both answers, and the unbounded sweeps of ITP and visual ITP (the whole image,
    // refused cheaply), are exercised.
    assert!(warm.0 > 0 && warm.0 < edges.len() + near.len(), "{name}: {warm:?}");
    assert_eq!(warm.1 > 0, name == "itp" || name.starts_with("vitp"), "{name}: {warm:?}");
    let few = allocations_in(|| {
        std::hint::black_box(validate(&edges[..10]));
    });
    let mut again = (0, 0);
    let all = allocations_in(|| again = validate(&edges));
    assert_eq!(again, warm, "{name}: the same answers after the warm-up");
    assert_eq!((few, all), (0, 0), "{name}: allocations validating 10 edges, then {} edges", edges.len());
}
