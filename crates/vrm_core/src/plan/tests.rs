use super::*;
use crate::features::{FeatureMatrix, Metric, StFeatures};
use crate::knn::{exact_l2, ExactOptions};
use crate::preprocess::{PreprocessConfig, ProcessedFrameSet, ProcessedView};
use crate::roadmap::{BuildOptions, Node, Roadmap, RoadmapBuilder, TrackedStore, ViewStore};
use crate::{BitMask, JointState, RgbImage, TrackedPoint};

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: u32) -> u32 {
        (self.next() % u64::from(n.max(1))) as u32
    }
}

/// A 2-node roadmap from the builder (so that fields added to `Roadmap` get their
/// builder defaults); the tests then replace its views, nodes and graph.
fn base_roadmap(views: &[(u32, u32)]) -> Roadmap {
    let frame = |t: i64| ProcessedFrameSet {
        time_ns: t,
        views: views
            .iter()
            .enumerate()
            .map(|(v, &(w, h))| ProcessedView {
                camera: format!("cam{v}"),
                stamp_ns: t,
                foreground: RgbImage::new(w, h),
                mask: BitMask::new(w, h),
                links: Vec::new(),
                tracked_points: None,
            })
            .collect(),
        joints: Some(JointState { names: vec!["j".into()], positions: vec![t as f64 * 0.1] }),
    };
    let options = BuildOptions { metric: Metric::Joint, k: 1, ..BuildOptions::default() };
    let mut b = RoadmapBuilder::new(options, PreprocessConfig::default()).unwrap();
    b.push(&[frame(0), frame(1)]).unwrap();
    b.finish("test", "test", Default::default()).unwrap().0
}

/// A roadmap of `masks[i][v]` (node-major) whose graph is the exact k-NN graph of `x`.
fn roadmap(masks: &[Vec<BitMask>], x: FeatureMatrix, k: usize) -> Roadmap {
    // A texture, so that Shi-Tomasi finds corners.
    painted_roadmap(masks, x, k, |_, _, x, y| if (x / 2 + y / 2) % 2 == 0 { [250, 200, 10] } else { [40, 60, 200] })
}

/// [`roadmap`] with each foreground pixel painted `paint(node, view, x, y)`.
fn painted_roadmap(
    masks: &[Vec<BitMask>],
    x: FeatureMatrix,
    k: usize,
    paint: impl Fn(usize, usize, u32, u32) -> [u8; 3],
) -> Roadmap {
    let views = masks[0].len();
    let sizes: Vec<(u32, u32)> = masks[0].iter().map(|m| (m.width(), m.height())).collect();
    let mut stores: Vec<ViewStore> = sizes.iter().map(|&(w, h)| ViewStore::new(w, h)).collect();
    for (i, node) in masks.iter().enumerate() {
        for (v, (s, m)) in stores.iter_mut().zip(node).enumerate() {
            let mut fg = RgbImage::new(m.width(), m.height());
            for y in 0..m.height() {
                for x in 0..m.width() {
                    if m.get(x, y) {
                        fg.put(x, y, paint(i, v, x, y));
                    }
                }
            }
            s.push(&fg, m).unwrap();
        }
    }
    assert_eq!(stores.len(), views);
    let mut r = base_roadmap(&sizes).into_parts();
    assert_eq!(r.params.cameras.len(), views);
    r.graph = exact_l2(&x, k, &ExactOptions::default()).unwrap();
    r.nodes = (0..masks.len() as i64).map(|t| Node { time_ns: t, joints: None }).collect();
    r.joint_names = Vec::new();
    r.views = stores;
    r.tracked = None;
    r.features = x;
    r.st = None;
    r.params.k = k;
    Roadmap::from_parts(r).unwrap()
}

fn line(n: usize) -> FeatureMatrix {
    FeatureMatrix::new(n, 1, (0..n).map(|i| i as f32).collect()).unwrap()
}

fn pixel(w: u32, h: u32, px: u32, py: u32) -> BitMask {
    BitMask::from_fn(w, h, |x, y| x == px && y == py)
}

fn rect(w: u32, h: u32, x0: u32, y0: u32, x1: u32, y1: u32) -> BitMask {
    BitMask::from_fn(w, h, |x, y| (x0..=x1).contains(&x) && (y0..=y1).contains(&y))
}

#[test]
fn collision_needs_overlap_in_every_view() {
    // View 0 obstacle: column 4; view 1 obstacle: row 4.
    let obstacles = vec![BitMask::from_fn(8, 8, |x, _| x == 4), BitMask::from_fn(8, 8, |_, y| y == 4)];
    let masks = vec![
        vec![pixel(8, 8, 4, 0), pixel(8, 8, 0, 0)], // overlaps view 0 only: free
        vec![pixel(8, 8, 4, 0), pixel(8, 8, 0, 4)], // overlaps both: collides
        vec![pixel(8, 8, 0, 0), pixel(8, 8, 0, 4)], // overlaps view 1 only: free
        vec![pixel(8, 8, 0, 0), pixel(8, 8, 0, 0)], // neither: free
    ];
    let r = roadmap(&masks, line(4), 1);
    let o = ObstacleSet::for_roadmap(&r, obstacles.clone()).unwrap();
    let s = check_nodes(&r, &o).unwrap();
    use NodeStatus::{Collides, Free};
    assert_eq!(s, vec![Free, Collides, Free, Free]);
    let c = ValidityChecker::new(&r, o).unwrap();
    assert_eq!(c.statuses(), &s[..]);
    assert_eq!(c.free_count(), 3);

    // A single-view roadmap: overlap in its only view is a collision.
    let single: Vec<Vec<BitMask>> = masks.iter().map(|m| vec![m[0].clone()]).collect();
    let r1 = roadmap(&single, line(4), 1);
    let o1 = ObstacleSet::for_roadmap(&r1, vec![obstacles[0].clone()]).unwrap();
    assert_eq!(check_nodes(&r1, &o1).unwrap(), vec![Collides, Collides, Free, Free]);
}

#[test]
fn empty_obstacle_view_means_nothing_collides() {
    let masks = vec![vec![rect(8, 8, 0, 0, 7, 7), rect(8, 8, 0, 0, 7, 7)]; 3];
    let r = roadmap(&masks, line(3), 1);
    let o = ObstacleSet::for_roadmap(&r, vec![rect(8, 8, 2, 2, 3, 3), BitMask::new(8, 8)]).unwrap();
    assert!(o.is_clear());
    assert_eq!(o.bounding_box(0), Some(PixelBox { x0: 2, y0: 2, x1: 3, y1: 3 }));
    assert_eq!(o.bounding_box(1), None);
    assert!(check_nodes(&r, &o).unwrap().iter().all(|s| s.is_free()));
    // With both views seeing it, every node collides.
    let o = ObstacleSet::for_roadmap(&r, vec![rect(8, 8, 2, 2, 3, 3), rect(8, 8, 5, 5, 5, 5)]).unwrap();
    assert!(check_nodes(&r, &o).unwrap().iter().all(|s| !s.is_free()));
}

#[test]
fn obstacle_of_wrong_size_names_the_camera() {
    let masks = vec![vec![pixel(8, 8, 0, 0), pixel(9, 8, 0, 0)]; 2];
    let r = roadmap(&masks, line(2), 1);
    let e = ObstacleSet::for_roadmap(&r, vec![BitMask::new(8, 8), BitMask::new(8, 8)]).unwrap_err();
    assert!(e.to_string().contains("cam1"), "{e}");
    let e = ObstacleSet::for_roadmap(&r, vec![BitMask::new(8, 8)]).unwrap_err();
    assert!(matches!(e, PlanError::ViewCount { expected: 2, actual: 1, .. }));
}

fn random_rect(rng: &mut Rng, w: u32, h: u32, max: u32) -> BitMask {
    let x0 = rng.below(w);
    let y0 = rng.below(h);
    let x1 = (x0 + rng.below(max)).min(w - 1);
    let y1 = (y0 + rng.below(max)).min(h - 1);
    let mut m = rect(w, h, x0, y0, x1, y1);
    // Speckle, so masks are not just rectangles.
    for _ in 0..3 {
        m.set(rng.below(w), rng.below(h), true);
    }
    m
}

#[test]
fn incremental_update_equals_full_recheck_on_random_masks() {
    let (w, h) = (130, 23); // three words per row, the last partial
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let n = 300;
    let masks: Vec<Vec<BitMask>> = (0..n)
        .map(|i| {
            (0..2).map(|_| if i % 17 == 0 { BitMask::new(w, h) } else { random_rect(&mut rng, w, h, 20) }).collect()
        })
        .collect();
    let r = roadmap(&masks, line(n), 2);
    let mut obstacles = vec![random_rect(&mut rng, w, h, 30), random_rect(&mut rng, w, h, 30)];
    let mut checker = ValidityChecker::new(&r, ObstacleSet::for_roadmap(&r, obstacles.clone()).unwrap()).unwrap();
    let mut partial = 0;
    for round in 0..60 {
        // Change one or both views: add, remove, move a blob, or clear the view.
        #[allow(clippy::needless_range_loop)]
        for v in 0..2 {
            if round % 3 == v {
                continue;
            }
            match rng.below(4) {
                0 => obstacles[v].union_with(&random_rect(&mut rng, w, h, 8)),
                1 => {
                    let hole = random_rect(&mut rng, w, h, 12);
                    obstacles[v] = BitMask::from_fn(w, h, |x, y| obstacles[v].get(x, y) && !hole.get(x, y));
                }
                2 => obstacles[v] = random_rect(&mut rng, w, h, 25),
                _ => obstacles[v] = if round % 5 == 0 { BitMask::new(w, h) } else { random_rect(&mut rng, w, h, 6) },
            }
        }
        let new = ObstacleSet::for_roadmap(&r, obstacles.clone()).unwrap();
        let full = check_nodes(&r, &new).unwrap();
        let report = checker.update(&r, new).unwrap();
        assert_eq!(checker.statuses(), &full[..], "round {round}");
        assert!(report.rechecked <= n && report.changed <= report.rechecked);
        if report.rechecked < n {
            partial += 1;
        }
        // Brute force by pixels, independent of the word code.
        for (i, node) in masks.iter().enumerate() {
            let collides = node.iter().zip(&obstacles).all(|(m, o)| m.overlaps(o));
            assert_eq!(full[i].is_free(), !collides, "round {round} node {i}");
        }
    }
    assert!(partial > 10, "updates should usually recheck a subset ({partial})");
}

/// Five nodes on a line, k = 2; node i's mask is column 2i (10x3 image).
fn five_line() -> Roadmap {
    let masks: Vec<Vec<BitMask>> = (0..5).map(|i| vec![BitMask::from_fn(10, 3, |x, _| x == 2 * i)]).collect();
    roadmap(&masks, line(5), 2)
}

#[test]
fn lts_swept_mask_is_the_union_of_common_neighbours() {
    let r = five_line();
    // k = 2 lists: 0:{1,2} 1:{0,2} 2:{1,3} 3:{2,4} 4:{3,2}; symmetric:
    assert_eq!(r.graph().neighbors(0), &[1, 2]);
    assert_eq!(r.graph().neighbors(1), &[0, 2]);
    assert_eq!(r.graph().neighbors(2), &[0, 1, 3, 4]);
    assert_eq!(r.graph().neighbors(3), &[2, 4]);
    assert_eq!(r.graph().neighbors(4), &[2, 3]);
    // X^(1,2) = {1, 2} ∪ {0}; X^(2,3) = {2, 3} ∪ {4}; X^(0,1) = {0, 1} ∪ {2}.
    assert_eq!(Lts::support(&r, 1, 2), vec![1, 2, 0]);
    assert_eq!(Lts::support(&r, 2, 3), vec![2, 3, 4]);
    assert_eq!(Lts::support(&r, 0, 1), vec![0, 1, 2]);
    let mut out = swept_buffers(&r);
    Lts.swept(&r, 1, 2, &mut out).unwrap();
    assert_eq!(out[0], BitMask::from_fn(10, 3, |x, _| x == 0 || x == 2 || x == 4));
    Lts.swept(&r, 2, 3, &mut out).unwrap();
    assert_eq!(out[0], BitMask::from_fn(10, 3, |x, _| x == 4 || x == 6 || x == 8));
    // None's swept image is the endpoints only.
    NoneValidator.swept(&r, 2, 3, &mut out).unwrap();
    assert_eq!(out[0], BitMask::from_fn(10, 3, |x, _| x == 4 || x == 6));
    // An obstacle on column 8 (node 4 collides) makes LTS reject (2, 3), not None.
    let o = ObstacleSet::for_roadmap(&r, vec![BitMask::from_fn(10, 3, |x, y| x == 8 && y == 1)]).unwrap();
    assert!(!Lts.is_safe(&r, &o, 2, 3).unwrap());
    assert!(Lts.is_safe(&r, &o, 0, 1).unwrap());
    assert!(NoneValidator.is_safe(&r, &o, 2, 3).unwrap());
    assert!(Lts.swept(&r, 2, 9, &mut out).is_err());
    // Buffers of the wrong size are an error; swept images that do not fit are unsafe.
    assert!(Lts.swept(&r, 2, 3, &mut [BitMask::new(9, 3)]).is_err());
    assert!(!edge_is_safe(&[BitMask::new(9, 3)], &ObstacleSet::empty(&r)));
    assert!(edge_is_safe(&[BitMask::new(10, 3)], &ObstacleSet::empty(&r)));
}

#[test]
fn the_registry_makes_each_validator_under_its_own_name() {
    let names: Vec<String> = VALIDATOR_NAMES
        .iter()
        .filter_map(|n| validator_by_name(n, SweepOptions::default()).map(|v| v.name().to_string()))
        .collect();
    assert_eq!(names, ["none", "lts", "itp", "jnst", "vitp", "jseg"]);
    assert_eq!(validator_names(), "none, lts, itp, jnst, vitp, jseg");
    for entry in &LOCAL_PLANNERS {
        assert_eq!(entry.validator(&SweepOptions::default()).name(), entry.name);
        assert!(!entry.summary.is_empty());
    }
    assert!(validator_by_name("gold", SweepOptions::default()).is_none());
    assert!(validator_by_name(AUTO_VALIDATOR, SweepOptions::default()).is_none());
}

#[test]
fn none_never_rejects_free_endpoints_but_the_union_can_collide() {
    // u is freed by view 1, v by view 0; their union overlaps the obstacle in both views.
    let obstacle = vec![pixel(8, 8, 3, 3), pixel(8, 8, 3, 3)];
    let masks = vec![vec![pixel(8, 8, 3, 3), pixel(8, 8, 0, 0)], vec![pixel(8, 8, 0, 0), pixel(8, 8, 3, 3)]];
    let r = roadmap(&masks, line(2), 1);
    let o = ObstacleSet::for_roadmap(&r, obstacle).unwrap();
    assert!(check_nodes(&r, &o).unwrap().iter().all(|s| s.is_free()));
    assert!(NoneValidator.is_safe(&r, &o, 0, 1).unwrap());
    let mut out = swept_buffers(&r);
    NoneValidator.swept(&r, 0, 1, &mut out).unwrap();
    assert!(!edge_is_safe(&out, &o));
    assert!(!Lts.is_safe(&r, &o, 0, 1).unwrap());
}

#[test]
fn none_checks_each_endpoint_in_place_on_masks_of_several_words() {
    // 130 px wide: three words per row (the last partial), so the row offset and the
    // obstacle box's word range decide which words are read.
    let (w, h) = (130, 23);
    let mut rng = Rng(0x6e6f_6e65_2d77_6964);
    let n = 60;
    let masks: Vec<Vec<BitMask>> = (0..n).map(|_| (0..2).map(|_| random_rect(&mut rng, w, h, 30)).collect()).collect();
    let r = roadmap(&masks, line(n), 2);
    let collides = |obstacles: &[BitMask], i: usize| masks[i].iter().zip(obstacles).all(|(m, o)| m.overlaps(o));
    let (mut safe, mut unsafe_) = (0, 0);
    for round in 0..20 {
        let obstacles = vec![random_rect(&mut rng, w, h, 50), random_rect(&mut rng, w, h, 50)];
        let o = ObstacleSet::for_roadmap(&r, obstacles.clone()).unwrap();
        for u in 0..n {
            let v = (u * 7 + round) % n;
            let expected = !collides(&obstacles, u) && !collides(&obstacles, v);
            assert_eq!(NoneValidator.is_safe(&r, &o, u, v).unwrap(), expected, "round {round} edge {u}-{v}");
            if expected {
                safe += 1;
            } else {
                unsafe_ += 1;
            }
        }
    }
    assert!(safe > 100 && unsafe_ > 100, "{safe} safe, {unsafe_} unsafe");
    // Obstacles that do not fit the views collide (the conservative answer): one view
    // too few (its one mask of the right size), or a view of another size.
    let short = ObstacleSet::from_masks(vec![BitMask::from_fn(w, h, |_, _| true)]);
    let other_size = ObstacleSet::from_masks(vec![BitMask::new(w, h), BitMask::new(w, h + 1)]);
    for (name, o) in [("short", &short), ("other size", &other_size)] {
        assert!((0..n).all(|u| !NoneValidator.is_safe(&r, o, u, (u + 1) % n).unwrap()), "{name}");
    }
}

#[test]
fn itp_sweeps_the_hull_of_each_links_points() {
    // A link of two points translated 10 px to the right: its sweep is the rectangle
    // between its two positions.
    let masks = vec![vec![pixel(20, 20, 2, 2)], vec![pixel(20, 20, 12, 8)]];
    let mut r = roadmap(&masks, line(2), 1);
    let mut out = swept_buffers(&r);
    assert!(matches!(Itp::default().swept(&r, 0, 1, &mut out), Err(PlanError::Missing { .. })));
    let tp = |link: u16, u: f32, v: f32| TrackedPoint { link, u, v, visible: true };
    let mut store = TrackedStore::new();
    store.push(&[tp(0, 2.5, 2.5), tp(0, 2.5, 8.5)]);
    store.push(&[tp(0, 12.5, 2.5), tp(0, 12.5, 8.5)]);
    r.with_parts_unchecked(|p| p.tracked = Some(vec![store]));
    Itp::new(0.5).swept(&r, 0, 1, &mut out).unwrap();
    // Pixel centres x + 0.5 in [2.5, 12.5], y + 0.5 in [2.5, 8.5]: 11 x 7 pixels.
    assert_eq!(out[0], BitMask::from_fn(20, 20, |x, y| (2..=12).contains(&x) && (2..=8).contains(&y)));
    // Radius 1 grows it by one pixel on each side (corners stay round).
    Itp::new(1.0).swept(&r, 0, 1, &mut out).unwrap();
    assert!(out[0].get(1, 5) && out[0].get(13, 5) && out[0].get(7, 1) && out[0].get(7, 9));
    assert!(!out[0].get(0, 5) && !out[0].get(1, 1) && !out[0].get(14, 5));
    // The obstacle at (7, 5) is hit by ITP but by neither endpoint.
    let o = ObstacleSet::for_roadmap(&r, vec![pixel(20, 20, 7, 5)]).unwrap();
    assert!(!Itp::default().is_safe(&r, &o, 0, 1).unwrap());
    assert!(NoneValidator.is_safe(&r, &o, 0, 1).unwrap());
    // Two links are two hulls, not one: the gap between them stays free.
    let mut store = TrackedStore::new();
    store.push(&[tp(0, 2.5, 2.5), tp(0, 2.5, 4.5), tp(1, 2.5, 14.5), tp(1, 2.5, 16.5)]);
    store.push(&[tp(0, 6.5, 2.5), tp(0, 6.5, 4.5), tp(1, 6.5, 14.5), tp(1, 6.5, 16.5)]);
    r.with_parts_unchecked(|p| p.tracked = Some(vec![store]));
    Itp::new(0.5).swept(&r, 0, 1, &mut out).unwrap();
    assert!(out[0].get(4, 3) && out[0].get(4, 15) && !out[0].get(4, 9));
}

#[test]
fn itp_trusts_a_links_turn_up_to_max_turn_whatever_its_place_and_length() {
    // One link of two points, off the origin, 12 px long in u and foreshortened to 9 px in
    // v, translated and turned by θ: bounded (not refused) exactly when θ ≤ max_turn (40°),
    // at any starting direction; a link shorter than `min_link_px` in either pose is not
    // judged by its turn.
    let masks = vec![vec![pixel(64, 48, 30, 20)], vec![pixel(64, 48, 33, 18)]];
    let mut r = roadmap(&masks, line(2), 1);
    let o = ObstacleSet::for_roadmap(&r, vec![pixel(64, 48, 63, 47)]).unwrap();
    let itp = Itp { max_turn: 40f32.to_radians(), ..Itp::new(0.5) };
    let tp = |u: f32, v: f32| TrackedPoint { link: 0, u, v, visible: true };
    let mut set = |alpha_deg: f32, theta_deg: f32, lu: f32, lv: f32| {
        let (a, t) = (alpha_deg.to_radians(), (alpha_deg + theta_deg).to_radians());
        let (pa, qa) = ([30.5f32, 20.5], [33.5f32, 18.5]);
        let mut store = TrackedStore::new();
        store.push(&[tp(pa[0], pa[1]), tp(pa[0] + lu * a.cos(), pa[1] + lu * a.sin())]);
        store.push(&[tp(qa[0], qa[1]), tp(qa[0] + lv * t.cos(), qa[1] + lv * t.sin())]);
        r.with_parts_unchecked(|p| p.tracked = Some(vec![store]));
        itp.refuses_cheaply(&r, &o, 0, 1)
    };
    let mut judged = 0;
    for alpha in [0.0f32, 37.0, 95.0, 200.0, 300.0] {
        for (theta, refused) in [(0.0, false), (20.0, false), (35.0, false), (45.0, true), (60.0, true), (-45.0, true)]
        {
            assert_eq!(set(alpha, theta, 12.0, 9.0), refused, "α {alpha}° θ {theta}°");
            judged += 1;
        }
        // Too short in v (2 px) or in u: the turn is not judged.
        assert!(!set(alpha, 90.0, 12.0, 2.0), "α {alpha}°: short in v");
        assert!(!set(alpha, 90.0, 2.0, 12.0), "α {alpha}°: short in u");
    }
    assert_eq!(judged, 30);
}

#[test]
fn itp_counts_visibility_flips_against_the_links_points_and_refuses_only_what_it_can_judge() {
    // A link of 4 collinear points that only translates; `k` of them change visibility.
    let masks = vec![vec![pixel(40, 20, 5, 5)], vec![pixel(40, 20, 25, 5)]];
    let mut r = roadmap(&masks, line(2), 1);
    let o = ObstacleSet::for_roadmap(&r, vec![pixel(40, 20, 39, 19)]).unwrap();
    let tp = |u: f32, visible: bool| TrackedPoint { link: 0, u, v: 5.5, visible };
    let mut with_flips = |k: usize| {
        let mut store = TrackedStore::new();
        store.push(&[tp(5.5, true), tp(8.5, true), tp(11.5, true), tp(14.5, true)]);
        store.push(&[tp(25.5, k < 1), tp(28.5, k < 2), tp(31.5, k < 3), tp(34.5, true)]);
        r.with_parts_unchecked(|p| p.tracked = Some(vec![store]));
        r.clone()
    };
    // Half of the points may flip (2 of 4 is not more than half), 3 may not.
    let half = Itp { max_visibility_flips: 0.5, ..Itp::new(0.5) };
    for (k, refused) in [(0, false), (1, false), (2, false), (3, true)] {
        assert_eq!(half.refuses_cheaply(&with_flips(k), &o, 0, 1), refused, "{k} of 4 flipped");
    }
    // The default (30 %): one of four (25 %) is fine, two are not; at 1.0 nothing counts.
    let (itp, blind) = (Itp::new(0.5), Itp { max_visibility_flips: 1.0, ..Itp::new(0.5) });
    assert!(!itp.refuses_cheaply(&with_flips(1), &o, 0, 1));
    assert!(itp.refuses_cheaply(&with_flips(2), &o, 0, 1));
    assert!(!blind.refuses_cheaply(&with_flips(3), &o, 0, 1));
    // What it cannot judge it does not refuse: no obstacle view, nodes without tracked
    // points; and `swept` says what is missing.
    let turned = with_flips(3);
    assert!(!itp.refuses_cheaply(&turned, &ObstacleSet::from_masks(Vec::new()), 0, 1));
    assert!(!itp.refuses_cheaply(&turned, &o, 0, 7));
    let mut short = turned.clone();
    short.with_parts_unchecked(|p| {
        let mut store = TrackedStore::new();
        store.push(&[tp(5.5, true), tp(8.5, true), tp(11.5, true), tp(14.5, true)]);
        p.tracked = Some(vec![store]);
    });
    assert!(!itp.refuses_cheaply(&short, &o, 0, 1), "node 1 has no tracked points");
    let mut out = swept_buffers(&short);
    let err = itp.swept(&short, 0, 1, &mut out).unwrap_err();
    assert!(err.to_string().contains("tracked points for every view and node"), "{err}");
    let mut no_view = turned.clone();
    no_view.with_parts_unchecked(|p| p.tracked = Some(Vec::new()));
    assert!(!itp.refuses_cheaply(&no_view, &o, 0, 1));
    let err = itp.swept(&no_view, 0, 1, &mut out).unwrap_err();
    assert!(err.to_string().contains("tracked points for every view and node"), "{err}");
    let two = vec![vec![pixel(40, 20, 5, 5), pixel(40, 20, 5, 5)], vec![pixel(40, 20, 25, 5), pixel(40, 20, 25, 5)]];
    let mut r2 = roadmap(&two, line(2), 1);
    let store = turned.tracked().unwrap()[0].clone();
    r2.with_parts_unchecked(|p| p.tracked = Some(vec![store]));
    let o2 = ObstacleSet::for_roadmap(&r2, vec![pixel(40, 20, 39, 19); 2]).unwrap();
    assert!(!itp.refuses_cheaply(&r2, &o2, 0, 1), "tracked points for one of two views");
    assert!(itp.swept(&r2, 0, 1, &mut swept_buffers(&r2)).is_err());
    assert!(!itp.refuses_cheaply(&turned, &o2, 0, 1), "two obstacle views for one");
}

#[test]
fn itp_cannot_bound_a_link_that_turns_or_shows_its_other_side() {
    let masks = vec![vec![pixel(20, 20, 2, 2)], vec![pixel(20, 20, 12, 2)]];
    let mut r = roadmap(&masks, line(2), 1);
    let tp = |u: f32, v: f32, visible: bool| TrackedPoint { link: 0, u, v, visible };
    // The link turns 90 degrees: (0, 6) becomes (6, 0).
    let mut store = TrackedStore::new();
    store.push(&[tp(2.5, 2.5, true), tp(2.5, 8.5, true)]);
    store.push(&[tp(12.5, 2.5, true), tp(18.5, 2.5, true)]);
    r.with_parts_unchecked(|p| p.tracked = Some(vec![store]));
    let mut out = swept_buffers(&r);
    Itp::new(0.5).swept(&r, 0, 1, &mut out).unwrap();
    assert_eq!(out[0].count(), 400, "the view cannot bound the sweep");
    let o = ObstacleSet::for_roadmap(&r, vec![pixel(20, 20, 19, 19)]).unwrap();
    assert!(!Itp::new(0.5).is_safe(&r, &o, 0, 1).unwrap());
    // Trusting turns up to 100 degrees, the hull is drawn instead.
    let lenient = Itp { max_turn: 100f32.to_radians(), ..Itp::new(0.5) };
    lenient.swept(&r, 0, 1, &mut out).unwrap();
    assert!(out[0].count() < 200 && lenient.is_safe(&r, &o, 0, 1).unwrap());
    // Both points go out of sight while the link only translates: it turned its back.
    let mut store = TrackedStore::new();
    store.push(&[tp(2.5, 2.5, true), tp(2.5, 8.5, true)]);
    store.push(&[tp(12.5, 2.5, false), tp(12.5, 8.5, false)]);
    r.with_parts_unchecked(|p| p.tracked = Some(vec![store]));
    Itp::new(0.5).swept(&r, 0, 1, &mut out).unwrap();
    assert_eq!(out[0].count(), 400);
    let blind = Itp { max_visibility_flips: 1.0, ..Itp::new(0.5) };
    blind.swept(&r, 0, 1, &mut out).unwrap();
    assert_eq!(out[0].count(), 11 * 7);
    // A second view that sees the edge clear of the obstacle proves it safe anyway.
    let two = vec![vec![pixel(20, 20, 2, 2), pixel(20, 20, 0, 0)], vec![pixel(20, 20, 12, 2), pixel(20, 20, 1, 0)]];
    let mut r2 = roadmap(&two, line(2), 1);
    let mut front = TrackedStore::new();
    front.push(&[tp(2.5, 2.5, true), tp(2.5, 8.5, true)]);
    front.push(&[tp(12.5, 2.5, true), tp(18.5, 2.5, true)]);
    let mut side = TrackedStore::new();
    side.push(&[tp(0.5, 0.5, true), tp(0.5, 6.5, true)]);
    side.push(&[tp(1.5, 0.5, true), tp(1.5, 6.5, true)]);
    r2.with_parts_unchecked(|p| p.tracked = Some(vec![front, side]));
    let o2 = ObstacleSet::for_roadmap(&r2, vec![pixel(20, 20, 19, 19), pixel(20, 20, 19, 19)]).unwrap();
    assert!(Itp::new(0.5).is_safe(&r2, &o2, 0, 1).unwrap());
}

#[test]
fn robot_half_width_of_a_band_is_its_half_height() {
    // Every node is a horizontal band 5 px tall (half-width 2.5) across a 40 px image.
    let masks: Vec<Vec<BitMask>> =
        (0..4).map(|i| vec![BitMask::from_fn(40, 20, |_, y| (2 + 3 * i..7 + 3 * i).contains(&y))]).collect();
    let r = roadmap(&masks, line(4), 1);
    let w = robot_half_width(&r, 10);
    assert!((2.2..=2.7).contains(&w), "half-width {w}");
    // Nothing to measure: the minimum.
    let empty: Vec<Vec<BitMask>> = (0..2).map(|_| vec![BitMask::new(8, 8)]).collect();
    assert!((robot_half_width(&roadmap(&empty, line(2), 1), 10) - 0.5).abs() < 1e-6);
    // Samples spread over the roadmap: of six bands 3, 9, 5, 9, 7, 9 px tall, 3 samples
    // are nodes 0, 2 and 4 (3, 5 and 7 px); the same as a roadmap of just those three.
    let heights = [3u32, 9, 5, 9, 7, 9];
    let band = |h: u32| vec![BitMask::from_fn(40, 20, move |_, y| (2..2 + h).contains(&y))];
    let six: Vec<Vec<BitMask>> = heights.iter().map(|&h| band(h)).collect();
    let three: Vec<Vec<BitMask>> = [3, 5, 7].iter().map(|&h| band(h)).collect();
    let (w6, w3) = (robot_half_width(&roadmap(&six, line(6), 1), 3), robot_half_width(&roadmap(&three, line(3), 1), 3));
    assert_eq!(w6, w3);
    let all = robot_half_width(&roadmap(&six, line(6), 1), 6);
    assert!(all > w6 + 0.3, "all six {all} against the three thin ones {w6}");
    // No samples asked for: the minimum, not a division by zero.
    assert!((robot_half_width(&roadmap(&six, line(6), 1), 0) - 0.5).abs() < 1e-6);
}

fn processed(camera: &str, mask: BitMask, points: Option<Vec<TrackedPoint>>) -> ProcessedFrameSet {
    let (w, h) = (mask.width(), mask.height());
    let mut foreground = RgbImage::new(w, h);
    for y in 0..h {
        for x in 0..w {
            if mask.get(x, y) {
                foreground.put(x, y, [200, 40, 40]);
            }
        }
    }
    ProcessedFrameSet {
        time_ns: 5,
        views: vec![ProcessedView {
            camera: camera.into(),
            stamp_ns: 5,
            foreground,
            mask,
            links: Vec::new(),
            tracked_points: points,
        }],
        joints: Some(JointState { names: vec!["j".into()], positions: vec![0.25] }),
    }
}

#[test]
fn pose_images_check_cameras_and_plan_through_their_attachments() {
    // Five nodes on row 0 of a 5x2 image; the obstacle is node 2's pixel.
    let masks: Vec<Vec<BitMask>> = (0..5).map(|i| vec![pixel(5, 2, i, 0)]).collect();
    let mut r = roadmap(&masks, line(5), 1);
    r.with_parts_unchecked(|p| p.joint_names = vec!["j".into()]);
    let camera = r.params().cameras[0].name.clone();
    assert!(matches!(
        PoseImage::new(&r, &processed("elsewhere", pixel(5, 2, 0, 1), None)),
        Err(PlanError::MissingView { ref camera, time_ns: 5 }) if camera == "cam0"
    ));
    let err = PoseImage::new(&r, &processed(&camera, pixel(6, 2, 0, 1), None)).unwrap_err();
    assert!(err.to_string().contains("cam0") && err.to_string().contains("6x2"), "{err}");

    let o = ObstacleSet::for_roadmap(&r, vec![pixel(5, 2, 2, 0)]).unwrap();
    let statuses = check_nodes(&r, &o).unwrap();
    let planner = Planner::lazy(&r, &statuses, &o, &Lts);
    let start = PoseImage::new(&r, &processed(&camera, pixel(5, 2, 0, 1), None)).unwrap().attach_to(vec![(0, 1.0)]);
    assert_eq!(start.joints.as_deref(), Some(&[0.25][..]));
    // Joints are kept in the roadmap's order, and only when they name the roadmap's joints.
    let mut two = processed(&camera, pixel(5, 2, 0, 1), None);
    two.joints = Some(JointState { names: vec!["b".into(), "a".into()], positions: vec![2.0, 1.0] });
    let mut r2 = roadmap(&masks, line(5), 1);
    r2.with_parts_unchecked(|p| p.joint_names = vec!["a".into(), "b".into()]);
    assert_eq!(PoseImage::new(&r2, &two).unwrap().joints.as_deref(), Some(&[1.0, 2.0][..]));
    assert_eq!(PoseImage::new(&r, &two).unwrap().joints, None, "joints the roadmap does not have");
    assert!(!start.collides(&o));
    let goal = PoseImage::new(&r, &processed(&camera, pixel(5, 2, 1, 1), None)).unwrap().attach_to(vec![(1, 0.5)]);
    let p = planner.plan_poses(&start, &goal, &mut EdgeCache::new()).unwrap();
    assert_eq!((p.status, p.path.clone()), (PlanStatus::Found, vec![0, 1]));
    // A start on the obstacle, or attached only through the obstacle.
    let on = PoseImage::new(&r, &processed(&camera, pixel(5, 2, 2, 0), None)).unwrap().attach_to(vec![(0, 1.0)]);
    assert_eq!(planner.plan_poses(&on, &goal, &mut EdgeCache::new()).unwrap().status, PlanStatus::StartInCollision);
    let across = PoseImage::new(&r, &processed(&camera, BitMask::from_fn(5, 2, |x, y| y == 1 && x <= 3), None))
        .unwrap()
        .attach_to(vec![(3, 1.0)]);
    let o_row1 = ObstacleSet::for_roadmap(&r, vec![pixel(5, 2, 3, 1)]).unwrap();
    assert!(!Lts.pose_edge_is_safe(&r, &o_row1, &across, 3).unwrap());
    assert!(NoneValidator.pose_edge_is_safe(&r, &o_row1, &across, 3).unwrap());
    // An attachment edge the validator cannot check is an error, not a rejected edge.
    struct CannotAttach;
    impl MotionValidator for CannotAttach {
        fn name(&self) -> &str {
            "cannot-attach"
        }
        fn swept(&self, roadmap: &Roadmap, u: usize, v: usize, out: &mut [BitMask]) -> Result<(), PlanError> {
            NoneValidator.swept(roadmap, u, v, out)
        }
        fn pose_edge_is_safe(&self, _: &Roadmap, _: &ObstacleSet, _: &PoseImage, _: usize) -> Result<bool, PlanError> {
            Err(PlanError::NoSweptImage { validator: "cannot-attach".into() })
        }
    }
    let failing = Planner { validator: &CannotAttach, ..planner };
    let err = failing.plan_poses(&start, &goal, &mut EdgeCache::new()).unwrap_err();
    assert!(err.to_string().contains("cannot-attach"), "{err}");
}

#[test]
fn lts_attachment_support_is_the_attached_neighbours_of_the_node() {
    let r = five_line();
    let camera = r.params().cameras[0].name.clone();
    // A pose attached to nodes 1 and 3 (both neighbours of node 2) and 4 (also one).
    let pose = PoseImage::new(&r, &processed(&camera, BitMask::from_fn(10, 3, |x, y| x == 5 && y == 0), None))
        .unwrap()
        .attach_to(vec![(1, 1.0), (3, 1.0), (0, 2.0)]);
    let mut out = swept_buffers(&r);
    Lts.swept_to_pose(&r, &pose, 2, &mut out).unwrap();
    // pose (column 5, row 0) + node 2 (column 4) + common: 1 (column 2) and 3 (column 6),
    // and 0 (column 0), a neighbour of 2 as well.
    let want = BitMask::from_fn(10, 3, |x, y| matches!(x, 0 | 2 | 4 | 6) || (x == 5 && y == 0));
    assert_eq!(out[0], want);
    // Node 4's neighbours are 2 and 3: only 3 is attached.
    Lts.swept_to_pose(&r, &pose, 4, &mut out).unwrap();
    assert_eq!(out[0], BitMask::from_fn(10, 3, |x, y| matches!(x, 6 | 8) || (x == 5 && y == 0)));
}

#[test]
fn itp_attachment_uses_the_poses_tracked_points_when_it_has_them() {
    let masks = vec![vec![pixel(20, 20, 2, 2)], vec![pixel(20, 20, 12, 8)]];
    let mut r = roadmap(&masks, line(2), 1);
    let tp = |u: f32, v: f32| TrackedPoint { link: 0, u, v, visible: true };
    let mut store = TrackedStore::new();
    store.push(&[tp(2.5, 2.5), tp(2.5, 8.5)]);
    store.push(&[tp(12.5, 2.5), tp(12.5, 8.5)]);
    r.with_parts_unchecked(|p| p.tracked = Some(vec![store]));
    let camera = r.params().cameras[0].name.clone();
    let o = ObstacleSet::for_roadmap(&r, vec![pixel(20, 20, 7, 5)]).unwrap();
    let with =
        PoseImage::new(&r, &processed(&camera, pixel(20, 20, 2, 2), Some(vec![tp(2.5, 2.5), tp(2.5, 8.5)]))).unwrap();
    assert!(!Itp::new(0.5).pose_edge_is_safe(&r, &o, &with, 1).unwrap());
    // Without tracked points: the superimposition only.
    let without = PoseImage::new(&r, &processed(&camera, pixel(20, 20, 2, 2), None)).unwrap();
    assert!(Itp::new(0.5).pose_edge_is_safe(&r, &o, &without, 1).unwrap());
}

#[test]
fn jnst_joins_each_feature_to_the_nearest_of_the_other_node() {
    let masks = vec![vec![BitMask::new(20, 20)], vec![BitMask::new(20, 20)]];
    let mut r = roadmap(&masks, line(2), 1);
    r.with_parts_unchecked(|p| {
        p.st = Some(vec![
            StFeatures { sets: vec![vec![[2.5, 2.5]]], penalties: vec![28.0] },
            StFeatures { sets: vec![vec![[2.5, 12.5], [15.5, 2.5]]], penalties: vec![28.0] },
        ]);
    });
    let mut out = swept_buffers(&r);
    let jnst = Jnst::new(0.5);
    jnst.swept(&r, 0, 1, &mut out).unwrap();
    let m = &out[0];
    // (2.5,2.5) -> nearest (2.5,12.5): column 2, rows 2..=12.
    for y in 2..=12 {
        assert!(m.get(2, y), "vertical {y}");
    }
    // (15.5,2.5) -> nearest (2.5,2.5): row 2, columns 2..=15.
    for x in 2..=15 {
        assert!(m.get(x, 2), "horizontal {x}");
    }
    // (2.5,12.5) and (15.5,2.5) are not joined to each other.
    assert!(!m.get(9, 7) && !m.get(16, 2) && !m.get(2, 13));
    assert_eq!(m.count(), 11 + 14 - 1);

    // Without `st`, features come from the foregrounds; the swept image holds both masks.
    let (r, out, _) = jnst_from_foregrounds(rect(24, 24, 3, 3, 10, 10), rect(24, 24, 8, 8, 16, 16));
    let pre = Jnst::precompute(&r, 1.0).unwrap();
    let mut again = swept_buffers(&r);
    pre.swept(&r, 0, 1, &mut again).unwrap();
    assert_eq!(again, out);
}

/// A two-node, one-view roadmap of masks `u` and `v` without stored features, JNST's swept
/// image of its edge (features computed from the foregrounds), and `u ∪ v`, which the
/// swept image is checked to hold.
fn jnst_from_foregrounds(u: BitMask, v: BitMask) -> (Roadmap, Vec<BitMask>, BitMask) {
    let mut both = u.clone();
    both.union_with(&v);
    let r = roadmap(&[vec![u], vec![v]], line(2), 1);
    let mut out = swept_buffers(&r);
    Jnst::default().swept(&r, 0, 1, &mut out).unwrap();
    assert_eq!(out[0].intersection_count(&both), both.count(), "the swept image holds u ∪ v");
    (r, out, both)
}

#[test]
fn jnst_joins_equal_a_brute_force_nearest_feature_drawing() {
    // Two views of two links each (point sets view-major), random sub-pixel features: each
    // feature of u is joined to the nearest feature of the same view and link of v and the
    // other way round, drawn with the public `draw_segment`, on top of u ∪ v.
    let (w, h) = (40, 30);
    let mut rng = Rng(0x4a4e_5354_2d62_7275);
    let point = |rng: &mut Rng| [rng.below(w * 16) as f32 / 16.0, rng.below(h * 16) as f32 / 16.0];
    let sets = |rng: &mut Rng| -> StFeatures {
        let sets: Vec<Vec<[f32; 2]>> =
            (0..4).map(|s| (0..3 + (s + rng.below(4) as usize) % 5).map(|_| point(rng)).collect()).collect();
        StFeatures { penalties: vec![28.0; sets.len()], sets }
    };
    let masks = vec![vec![rect(w, h, 1, 1, 3, 3), rect(w, h, 30, 20, 33, 22)]; 2];
    let mut r = roadmap(&masks, line(2), 1);
    let (fu, fv) = (sets(&mut rng), sets(&mut rng));
    r.with_parts_unchecked(|p| p.st = Some(vec![fu.clone(), fv.clone()]));
    let brute_nearest = |p: [f32; 2], set: &[[f32; 2]]| {
        let d = |q: &[f32; 2]| f64::from(q[0] - p[0]).powi(2) + f64::from(q[1] - p[1]).powi(2);
        let mut best = set[0];
        for q in set {
            if d(q) < d(&best) {
                best = *q;
            }
        }
        best
    };
    for radius in [0.5f32, 2.0] {
        let mut expected: Vec<BitMask> = masks[0]
            .iter()
            .zip(&masks[1])
            .map(|(a, b)| {
                let mut m = a.clone();
                m.union_with(b);
                m
            })
            .collect();
        for (view, m) in expected.iter_mut().enumerate() {
            for link in 0..2 {
                let (a, b) = (&fu.sets[view * 2 + link], &fv.sets[view * 2 + link]);
                for (from, to) in [(a, b), (b, a)] {
                    for &p in from {
                        draw_segment(m, p, brute_nearest(p, to), radius);
                    }
                }
            }
        }
        let mut out = swept_buffers(&r);
        Jnst::new(radius).swept(&r, 0, 1, &mut out).unwrap();
        assert_eq!(out, expected, "radius {radius}");
        // Precomputed features, the same radius: the same image.
        let mut again = swept_buffers(&r);
        Jnst::precompute(&r, radius).unwrap().swept(&r, 0, 1, &mut again).unwrap();
        assert_eq!(again, expected, "precomputed, radius {radius}");
    }
    // The attachment sweep of a pose: the pose's features joined to the node's alike, on
    // top of pose ∪ node (one view of two links).
    let single: Vec<Vec<BitMask>> = masks.iter().map(|m| vec![m[0].clone()]).collect();
    let mut r1 = roadmap(&single, line(2), 1);
    let node_st = StFeatures { sets: fv.sets[..2].to_vec(), penalties: vec![28.0; 2] };
    r1.with_parts_unchecked(|p| p.st = Some(vec![node_st.clone(), node_st.clone()]));
    let camera = r1.params().cameras[0].name.clone();
    let mut pose = PoseImage::new(&r1, &processed(&camera, rect(w, h, 10, 10, 12, 14), None)).unwrap();
    pose.st = StFeatures { sets: fu.sets[..2].to_vec(), penalties: vec![28.0; 2] };
    let mut expected = pose.masks[0].clone();
    expected.union_with(&single[1][0]);
    for link in 0..2 {
        let (a, b) = (&pose.st.sets[link], &node_st.sets[link]);
        for (from, to) in [(a, b), (b, a)] {
            for &p in from {
                draw_segment(&mut expected, p, brute_nearest(p, to), 1.0);
            }
        }
    }
    let mut out = swept_buffers(&r1);
    Jnst::new(1.0).swept_to_pose(&r1, &pose, 1, &mut out).unwrap();
    assert_eq!(out, [expected], "attachment sweep");
    // Features computed from two far-apart squares (no `st`): the joins cross the gap
    // between them, outside u ∪ v.
    let (_, out, both) = jnst_from_foregrounds(rect(w, h, 2, 2, 8, 8), rect(w, h, 28, 18, 35, 25));
    assert!(out[0].count() > both.count() + 20, "joins drawn across the gap: {} vs {}", out[0].count(), both.count());
}

/// The 3x3 unit grid under k = 2: exactly the 12 grid edges (see `search` tests).
fn grid() -> Roadmap {
    let pts: Vec<f32> = (0..9).flat_map(|i| [(i % 3) as f32, (i / 3) as f32]).collect();
    let masks: Vec<Vec<BitMask>> = (0..9).map(|i| vec![pixel(3, 3, i % 3, i / 3)]).collect();
    let r = roadmap(&masks, FeatureMatrix::new(9, 2, pts).unwrap(), 2);
    assert_eq!(r.graph().edge_count(), 12);
    r
}

fn yes(_: Endpoint, _: usize) -> bool {
    true
}

#[test]
fn lazy_search_goes_around_an_invalid_edge_and_equals_eager() {
    let r = grid();
    let o = ObstacleSet::empty(&r);
    let statuses = check_nodes(&r, &o).unwrap();
    let v = FnValidator::new("gold", |u, v| (u.min(v), u.max(v)) != (1, 2));
    let q = Query { start: Terminal::Node(0), goal: Terminal::Node(2) };
    let planner = Planner::lazy(&r, &statuses, &o, &v);
    let lazy = planner.plan(&q, &yes).unwrap();
    assert_eq!(lazy.status, PlanStatus::Found);
    assert!((lazy.cost - 4.0).abs() < 1e-6, "{}", lazy.cost);
    assert!(lazy.path.windows(2).all(|e| (e[0].min(e[1]), e[0].max(e[1])) != (1, 2)));
    assert_eq!((lazy.path[0], *lazy.path.last().unwrap(), lazy.path.len()), (0, 2, 5));
    assert_eq!(lazy.edges_rejected, 1);
    assert!(lazy.searches >= 2);
    assert_eq!(lazy.edges_validated, lazy.edges_rejected + lazy.path.len() - 1 + extra_valid(&lazy));
    let eager = Planner { mode: Validation::Eager, ..planner }.plan(&q, &yes).unwrap();
    assert_eq!(eager.status, PlanStatus::Found);
    assert_eq!(eager.path, lazy.path);
    assert!((eager.cost - lazy.cost).abs() < 1e-9);
    assert_eq!((eager.edges_validated, eager.edges_rejected), (12, 1));
    assert_eq!(eager.searches, 1);
}

/// Valid edges validated on rejected candidate paths (before their first invalid edge).
fn extra_valid(p: &Plan) -> usize {
    p.edges_validated - p.edges_rejected - (p.path.len() - 1)
}

#[test]
fn lazy_equals_eager_on_random_graphs_with_attachments() {
    let mut rng = Rng(12345);
    let (mut found, mut detours) = (0, 0);
    for trial in 0..20 {
        let n = 40;
        let pts: Vec<f32> = (0..2 * n).map(|_| (rng.below(10_000) as f32) / 100.0).collect();
        let masks: Vec<Vec<BitMask>> = (0..n).map(|i| vec![pixel(8, 8, (i % 8) as u32, (i / 8) as u32 % 8)]).collect();
        let r = roadmap(&masks, FeatureMatrix::new(n, 2, pts).unwrap(), 4);
        // A few colliding nodes, and a deterministic "gold standard" rejecting ~25 % of edges.
        let o = ObstacleSet::for_roadmap(&r, vec![BitMask::from_fn(8, 8, |x, y| x == 3 && y < 2)]).unwrap();
        let statuses = check_nodes(&r, &o).unwrap();
        let seed = rng.next();
        let v = FnValidator::new("hash", move |a, b| {
            let (a, b) = (a.min(b) as u64, a.max(b) as u64);
            !(a.wrapping_mul(0x9e37_79b9).wrapping_add(b.wrapping_mul(0x85eb_ca6b)) ^ seed).is_multiple_of(4)
        });
        let q = Query {
            start: Terminal::attached(vec![(rng.below(n as u32) as usize, 0.5), (rng.below(n as u32) as usize, 0.25)]),
            goal: Terminal::attached(vec![(rng.below(n as u32) as usize, 0.75)]),
        };
        let planner = Planner::lazy(&r, &statuses, &o, &v);
        let lazy = planner.plan(&q, &yes).unwrap();
        let eager = Planner { mode: Validation::Eager, ..planner }.plan(&q, &yes).unwrap();
        assert_eq!(lazy.status, eager.status, "trial {trial}");
        if lazy.status == PlanStatus::Found {
            assert!((lazy.cost - eager.cost).abs() < 1e-6, "trial {trial}: {} vs {}", lazy.cost, eager.cost);
            for p in [&lazy, &eager] {
                assert!(p.path.iter().all(|&i| statuses[i].is_free()));
                let mut cost = 0.0;
                for e in p.path.windows(2) {
                    let w = r.graph().edges_of(e[0]).find(|&(j, _)| j as usize == e[1]).map(|(_, w)| f64::from(w));
                    cost += w.unwrap();
                    assert!(v.is_safe(&r, &o, e[0], e[1]).unwrap());
                }
                let first = match &q.start {
                    Terminal::Attached { attach, .. } => {
                        attach.iter().filter(|a| a.0 == p.path[0]).map(|a| f64::from(a.1)).fold(f64::INFINITY, f64::min)
                    }
                    Terminal::Node(_) => 0.0,
                };
                let last = match &q.goal {
                    Terminal::Attached { attach, .. } => attach
                        .iter()
                        .filter(|a| a.0 == *p.path.last().unwrap())
                        .map(|a| f64::from(a.1))
                        .fold(f64::INFINITY, f64::min),
                    Terminal::Node(_) => 0.0,
                };
                assert!((first + cost + last - p.cost).abs() < 1e-6, "trial {trial}");
            }
            assert!(lazy.edges_validated <= eager.edges_validated);
            found += 1;
            detours += usize::from(lazy.edges_rejected > 0);
        }
    }
    assert!(found >= 5 && detours >= 2, "found {found}, with rejected edges {detours}");
}

#[test]
fn no_path_when_the_only_way_collides() {
    // A chain 0-1-2-3-4 (k = 1); node 2 collides.
    let masks: Vec<Vec<BitMask>> = (0..5).map(|i| vec![pixel(5, 1, i, 0)]).collect();
    let r = roadmap(&masks, line(5), 1);
    let o = ObstacleSet::for_roadmap(&r, vec![pixel(5, 1, 2, 0)]).unwrap();
    let statuses = check_nodes(&r, &o).unwrap();
    let planner = Planner::lazy(&r, &statuses, &o, &Lts);
    let q = Query { start: Terminal::Node(0), goal: Terminal::Node(4) };
    let p = planner.plan(&q, &yes).unwrap();
    assert_eq!(p.status, PlanStatus::NoPath);
    assert!(p.path.is_empty());
    assert_eq!(p.status.as_str(), "no_path");
    assert_eq!(serde_json::to_string(&p.status).unwrap(), "\"no_path\"");
    // 0 to 1 is fine, with the attachment weights in the cost.
    let q = Query { start: Terminal::attached(vec![(0, 0.5)]), goal: Terminal::attached(vec![(1, 0.25), (2, 0.0)]) };
    let p = planner.plan(&q, &yes).unwrap();
    assert_eq!((p.status, p.path.clone()), (PlanStatus::Found, vec![0, 1]));
    assert!((p.cost - 1.75).abs() < 1e-9);
    // An invalid edge (0, 1) under a validator leaves no path either.
    let v = FnValidator::new("never", |_, _| false);
    let p = Planner { validator: &v, ..planner }.plan(&q, &yes).unwrap();
    assert_eq!((p.status, p.edges_validated, p.edges_rejected), (PlanStatus::NoPath, 1, 1));
}

#[test]
fn start_and_goal_in_collision_or_not_attached() {
    let masks: Vec<Vec<BitMask>> = (0..5).map(|i| vec![pixel(5, 2, i, 0)]).collect();
    let r = roadmap(&masks, line(5), 1);
    let o = ObstacleSet::for_roadmap(&r, vec![pixel(5, 2, 2, 0)]).unwrap();
    let statuses = check_nodes(&r, &o).unwrap();
    let planner = Planner::lazy(&r, &statuses, &o, &NoneValidator);
    let run = |start: Terminal, goal: Terminal| planner.plan(&Query { start, goal }, &yes).unwrap().status;
    assert_eq!(run(Terminal::Node(2), Terminal::Node(0)), PlanStatus::StartInCollision);
    assert_eq!(run(Terminal::Node(0), Terminal::Node(2)), PlanStatus::GoalInCollision);
    // An external start image on the obstacle.
    let hit = Terminal::Attached { attach: vec![(0, 1.0)], masks: Some(vec![pixel(5, 2, 2, 0)]) };
    assert_eq!(run(hit, Terminal::Node(1)), PlanStatus::StartInCollision);
    let ok = Terminal::Attached { attach: vec![(0, 1.0)], masks: Some(vec![pixel(5, 2, 2, 1)]) };
    assert_eq!(run(ok, Terminal::Node(1)), PlanStatus::Found);
    // Attached only to a colliding node, or every attachment rejected.
    assert_eq!(run(Terminal::attached(vec![(2, 1.0)]), Terminal::Node(1)), PlanStatus::StartNotAttached);
    let q = Query { start: Terminal::Node(0), goal: Terminal::attached(vec![(1, 1.0), (3, 1.0)]) };
    let p = planner.plan(&q, &|end, _| end == Endpoint::Start).unwrap();
    assert_eq!((p.status, p.attachments_checked, p.attachments_rejected), (PlanStatus::GoalNotAttached, 2, 2));
    // Bad input is an error, not a status.
    assert!(planner.plan(&Query { start: Terminal::Node(9), goal: Terminal::Node(0) }, &yes).is_err());
    assert!(planner
        .plan(&Query { start: Terminal::attached(vec![(0, -1.0)]), goal: Terminal::Node(0) }, &yes)
        .is_err());
}

#[test]
fn itp_cannot_bound_a_link_that_turns_over() {
    // Three points of a link, the third 1.2 px off the line through the others; between
    // u and v the link moves down and is mirrored (it turned over out of the image
    // plane): the turn of any point pair stays below 30 degrees, the orientation flips.
    let masks = vec![vec![pixel(20, 20, 2, 2)], vec![pixel(20, 20, 2, 8)]];
    let mut r = roadmap(&masks, line(2), 1);
    let tp = |u: f32, v: f32| TrackedPoint { link: 0, u, v, visible: true };
    let mut store = TrackedStore::new();
    store.push(&[tp(2.5, 2.5), tp(14.5, 2.5), tp(8.5, 3.7)]);
    store.push(&[tp(2.5, 8.5), tp(14.5, 8.5), tp(8.5, 7.3)]);
    r.with_parts_unchecked(|p| p.tracked = Some(vec![store]));
    let mut out = swept_buffers(&r);
    Itp::new(0.5).swept(&r, 0, 1, &mut out).unwrap();
    assert_eq!(out[0].count(), 400);
    // Below the area threshold the flip is not trusted as a signal: the hull is drawn.
    let lax = Itp { min_flip_area_px: 100.0, ..Itp::new(0.5) };
    lax.swept(&r, 0, 1, &mut out).unwrap();
    assert!(out[0].count() < 150 && out[0].get(8, 5));
    // The same motion without the mirror (a translation) keeps the hull.
    let mut store = TrackedStore::new();
    store.push(&[tp(2.5, 2.5), tp(14.5, 2.5), tp(8.5, 3.7)]);
    store.push(&[tp(2.5, 8.5), tp(14.5, 8.5), tp(8.5, 9.7)]);
    r.with_parts_unchecked(|p| p.tracked = Some(vec![store]));
    Itp::new(0.5).swept(&r, 0, 1, &mut out).unwrap();
    assert!(out[0].count() < 150);
}

#[test]
fn joint_limit_guard_rejects_edges_that_go_the_long_way_round() {
    let masks: Vec<Vec<BitMask>> = (0..3).map(|i| vec![pixel(5, 2, i, 0)]).collect();
    let mut r = roadmap(&masks, line(3), 1);
    r.with_parts_unchecked(|p| p.nodes[0].joints = Some(vec![3.0]));
    r.with_parts_unchecked(|p| p.nodes[1].joints = Some(vec![-3.0]));
    r.with_parts_unchecked(|p| p.nodes[2].joints = Some(vec![2.0]));
    let o = ObstacleSet::empty(&r);
    let limited = JointLimitGuard::new(&NoneValidator, vec![true]);
    let free = JointLimitGuard::new(&NoneValidator, vec![false]);
    // 3.0 -> -3.0: the images show 0.28 rad across pi; inside limits it is 6 rad.
    assert!(!limited.is_safe(&r, &o, 0, 1).unwrap());
    assert!(free.is_safe(&r, &o, 0, 1).unwrap());
    assert!(limited.is_safe(&r, &o, 0, 2).unwrap());
    assert_eq!(limited.name(), "none");
    // Attachment edges use the pose's recorded joints.
    let camera = r.params().cameras[0].name.clone();
    let mut pose = PoseImage::new(&r, &processed(&camera, pixel(5, 2, 4, 1), None)).unwrap();
    pose.joints = Some(vec![-2.9]);
    assert!(!limited.pose_edge_is_safe(&r, &o, &pose, 0).unwrap());
    assert!(limited.pose_edge_is_safe(&r, &o, &pose, 1).unwrap());
    pose.joints = None;
    assert!(limited.pose_edge_is_safe(&r, &o, &pose, 0).unwrap());
    // Its swept images are the inner planner's, for roadmap and attachment edges.
    let (mut got, mut want) = (swept_buffers(&r), swept_buffers(&r));
    limited.swept(&r, 0, 1, &mut got).unwrap();
    NoneValidator.swept(&r, 0, 1, &mut want).unwrap();
    assert_eq!(got, want);
    assert_eq!(got[0].count(), 2, "u ∪ v");
    limited.swept_to_pose(&r, &pose, 1, &mut got).unwrap();
    NoneValidator.swept_to_pose(&r, &pose, 1, &mut want).unwrap();
    assert_eq!(got, want);
    assert_eq!(got[0].count(), 2, "node ∪ pose");
    // The cheap refusal: the long way round, or whatever the inner planner refuses
    // cheaply; never for a node outside the roadmap (left to is_safe's error).
    assert!(limited.refuses_cheaply(&r, &o, 0, 1));
    assert!(!limited.refuses_cheaply(&r, &o, 0, 2));
    assert!(!free.refuses_cheaply(&r, &o, 0, 1));
    assert!(!limited.refuses_cheaply(&r, &o, 0, r.len()));
    assert!(!limited.refuses_cheaply(&r, &o, r.len(), 0));
    let refusing = FnRefusing;
    let guarded = JointLimitGuard::new(&refusing, vec![true]);
    assert!(guarded.refuses_cheaply(&r, &o, 0, 2), "the inner planner's cheap refusal");
    assert!(guarded.refuses_cheaply(&r, &o, 0, 1));
}

/// A planner that refuses every edge cheaply (and so by `is_safe`).
struct FnRefusing;

impl MotionValidator for FnRefusing {
    fn name(&self) -> &str {
        "refusing"
    }

    fn swept(&self, _roadmap: &Roadmap, _u: usize, _v: usize, _out: &mut [BitMask]) -> Result<(), PlanError> {
        Err(PlanError::NoSweptImage { validator: "refusing".into() })
    }

    fn is_safe(&self, _roadmap: &Roadmap, _obstacles: &ObstacleSet, _u: usize, _v: usize) -> Result<bool, PlanError> {
        Ok(false)
    }

    fn refuses_cheaply(&self, _roadmap: &Roadmap, _obstacles: &ObstacleSet, _u: usize, _v: usize) -> bool {
        true
    }
}

/// The bounding box of `m`'s set pixels, pixel by pixel.
fn brute_box(m: &BitMask) -> Option<PixelBox> {
    let mut b: Option<PixelBox> = None;
    for y in 0..m.height() {
        for x in 0..m.width() {
            if m.get(x, y) {
                b = Some(match b {
                    None => PixelBox { x0: x, y0: y, x1: x, y1: y },
                    Some(p) => PixelBox { x0: p.x0.min(x), y0: p.y0.min(y), x1: p.x1.max(x), y1: p.y1.max(y) },
                });
            }
        }
    }
    b
}

/// True when the two rectangles share a pixel, pixel by pixel.
fn brute_intersects(a: &PixelBox, b: &PixelBox) -> bool {
    (a.y0..=a.y1).any(|y| (a.x0..=a.x1).any(|x| (b.x0..=b.x1).contains(&x) && (b.y0..=b.y1).contains(&y)))
}

#[test]
fn pixel_boxes_intersect_and_join_by_hand_and_by_brute_force() {
    let b = |x0, y0, x1, y1| PixelBox { x0, y0, x1, y1 };
    // Sharing one corner pixel, one column, nothing (apart by a pixel in x, then in y).
    assert!(b(0, 0, 2, 2).intersects(&b(2, 2, 5, 5)));
    assert!(b(3, 0, 3, 9).intersects(&b(0, 4, 9, 4)));
    assert!(!b(0, 0, 2, 2).intersects(&b(3, 0, 5, 2)));
    assert!(!b(0, 0, 2, 2).intersects(&b(0, 3, 2, 5)));
    assert!(!b(3, 0, 5, 2).intersects(&b(0, 0, 2, 2)));
    assert!(!b(0, 3, 2, 5).intersects(&b(0, 0, 2, 2)));
    assert_eq!(b(1, 5, 2, 6).union(&b(4, 0, 7, 3)), b(1, 0, 7, 6));
    assert_eq!(b(4, 0, 7, 3).union(&b(1, 5, 2, 6)), b(1, 0, 7, 6));
    let mut rng = Rng(0x51ed_2701_aa17_0b3c);
    let random_box = |rng: &mut Rng| {
        let (x0, y0) = (rng.below(10), rng.below(10));
        b(x0, y0, x0 + rng.below(4), y0 + rng.below(4))
    };
    let (mut hits, mut misses) = (0, 0);
    for _ in 0..2000 {
        let (p, q) = (random_box(&mut rng), random_box(&mut rng));
        let want = brute_intersects(&p, &q);
        assert_eq!(p.intersects(&q), want, "{p:?} {q:?}");
        if want {
            hits += 1;
        } else {
            misses += 1;
        }
        // The intersection is exactly the pixels both hold.
        match p.intersection(&q) {
            None => assert!(!want, "{p:?} {q:?}"),
            Some(i) => {
                for y in 0..16 {
                    for x in 0..16 {
                        let inside = |r: &PixelBox| (r.x0..=r.x1).contains(&x) && (r.y0..=r.y1).contains(&y);
                        assert_eq!(inside(&i), inside(&p) && inside(&q), "{p:?} {q:?} at ({x}, {y})");
                    }
                }
            }
        }
        let u = p.union(&q);
        // The union contains both and is the smallest box that does.
        assert_eq!(u, b(p.x0.min(q.x0), p.y0.min(q.y0), p.x1.max(q.x1), p.y1.max(q.y1)));
    }
    assert!(hits > 100 && misses > 100, "both outcomes drawn: {hits} {misses}");
    // Boxes of masks, word by word, against the pixels; rows with several set words.
    for (w, h) in [(130u32, 23u32), (64, 5), (7, 9)] {
        for _ in 0..50 {
            let m = random_rect(&mut rng, w, h, 40);
            assert_eq!(PixelBox::of_mask(&m), brute_box(&m), "{w}x{h}");
        }
        assert_eq!(PixelBox::of_mask(&BitMask::new(w, h)), None);
        let last = BitMask::from_fn(w, h, |x, y| (x, y) == (w - 1, h - 1) || (x, y) == (w / 2, 1));
        assert_eq!(PixelBox::of_mask(&last), Some(b(w / 2, 1, w - 1, h - 1)));
    }
    assert_eq!(PixelBox::of_words(&[u64::MAX], 0), None);
}

#[test]
fn validity_checker_agrees_with_brute_force_on_random_masks() {
    let (w, h) = (130, 23);
    let mut rng = Rng(0x0dd5_eed5_1234_5678);
    let n = 120;
    let masks: Vec<Vec<BitMask>> = (0..n)
        .map(|i| {
            (0..2).map(|_| if i % 11 == 0 { BitMask::new(w, h) } else { random_rect(&mut rng, w, h, 20) }).collect()
        })
        .collect();
    let r = roadmap(&masks, line(n), 2);
    let boxes = NodeBoxes::new(&r);
    assert_eq!(boxes.len(), n);
    assert!(!boxes.is_empty());
    for (i, node) in masks.iter().enumerate() {
        for (v, m) in node.iter().enumerate() {
            assert_eq!(boxes.get(i, v), brute_box(m), "node {i} view {v}");
        }
        assert_eq!(boxes.get(i, 2), None, "no third view");
    }
    assert_eq!(boxes.get(n, 0), None);
    let mut no_nodes = roadmap(&masks[..2], line(2), 1);
    no_nodes.with_parts_unchecked(|p| p.nodes.clear());
    assert!(NodeBoxes::new(&no_nodes).is_empty());
    assert_eq!(NodeBoxes::new(&no_nodes).len(), 0);
    let brute_collides = |obstacles: &[BitMask], i: usize| masks[i].iter().zip(obstacles).all(|(m, o)| m.overlaps(o));
    let mut obstacles = vec![random_rect(&mut rng, w, h, 40), random_rect(&mut rng, w, h, 40)];
    let set = ObstacleSet::for_roadmap(&r, obstacles.clone()).unwrap();
    assert_eq!((set.len(), set.is_empty(), set.masks()), (2, false, &obstacles[..]));
    let mut checker = ValidityChecker::new(&r, set.clone()).unwrap();
    assert_eq!(checker.boxes(), &boxes);
    assert!(!checker.is_free(n), "out of range is not free");
    let (mut changed_total, mut free_seen, mut colliding_seen) = (0, 0, 0);
    for round in 0..40 {
        let before: Vec<NodeStatus> = checker.statuses().to_vec();
        let old = ObstacleSet::from_masks(obstacles.clone());
        let v = round % 2;
        obstacles[v] = if round % 7 == 3 {
            BitMask::new(w, h)
        } else {
            let mut m = obstacles[v].clone();
            m.union_with(&random_rect(&mut rng, w, h, 12));
            let hole = random_rect(&mut rng, w, h, 15);
            BitMask::from_fn(w, h, |x, y| m.get(x, y) && !hole.get(x, y))
        };
        let new = ObstacleSet::for_roadmap(&r, obstacles.clone()).unwrap();
        // The changed region is the box of the pixels that differ, per view.
        let region = old.changed_region(&new).unwrap();
        for (u, reg) in region.iter().enumerate() {
            let diff = BitMask::from_fn(w, h, |x, y| old.masks()[u].get(x, y) != obstacles[u].get(x, y));
            assert_eq!(*reg, brute_box(&diff), "round {round} view {u}");
        }
        let report = checker.update(&r, new.clone()).unwrap();
        assert_eq!(checker.obstacles(), &new);
        // Rechecked: exactly the nodes whose box touches the changed region in some view.
        let touched = (0..n)
            .filter(|&i| {
                region.iter().enumerate().any(|(u, reg)| {
                    reg.is_some_and(|c| brute_box(&masks[i][u]).is_some_and(|b| brute_intersects(&b, &c)))
                })
            })
            .count();
        assert_eq!(report.rechecked, touched, "round {round}");
        let changed = (0..n).filter(|&i| before[i] != checker.statuses()[i]).count();
        assert_eq!(report.changed, changed, "round {round}");
        changed_total += changed;
        #[allow(clippy::needless_range_loop)] // node i of masks, the checker and the set
        for i in 0..n {
            let collides = brute_collides(&obstacles, i);
            assert_eq!(checker.is_free(i), !collides, "round {round} node {i}");
            assert_eq!(checker.statuses()[i].is_free(), !collides);
            assert_eq!(masks_collide(&masks[i], &new), collides, "round {round} node {i}");
            if collides {
                colliding_seen += 1;
            } else {
                free_seen += 1;
            }
        }
        assert_eq!(checker.free_count(), (0..n).filter(|&i| !brute_collides(&obstacles, i)).count());
        assert_eq!(new.is_clear(), obstacles.iter().any(BitMask::is_empty));
        for (u, o) in obstacles.iter().enumerate() {
            assert_eq!(new.bounding_box(u), brute_box(o));
        }
    }
    assert_eq!(ObstacleSet::from_masks(obstacles.clone()).bounding_box(2), None);
    assert!(
        changed_total > 10 && free_seen > 100 && colliding_seen > 100,
        "{changed_total} {free_seen} {colliding_seen}"
    );
    // No view: nothing to test, nothing collides.
    let none = ObstacleSet::from_masks(Vec::new());
    assert!(none.is_empty() && none.is_clear());
    assert_eq!(none.len(), 0);
    // Updates that do not fit: another view count, another size, another roadmap.
    let one = ObstacleSet::from_masks(vec![BitMask::new(w, h)]);
    assert!(matches!(
        checker.obstacles().changed_region(&one),
        Err(PlanError::ViewCount { expected: 2, actual: 1, .. })
    ));
    let sizes = ObstacleSet::from_masks(vec![BitMask::new(w, h), BitMask::new(w, h + 1)]);
    let err = checker.obstacles().changed_region(&sizes).unwrap_err();
    assert!(
        matches!(err, PlanError::MaskSize { ref camera, expected: (130, 23), actual: (130, 24) } if camera == "view 1"),
        "{err}"
    );
    let other = roadmap(&masks[..n - 1], line(n - 1), 2);
    let err = checker.update(&other, ObstacleSet::empty(&other)).unwrap_err();
    assert!(matches!(err, PlanError::Length { expected, actual, .. } if expected == n - 1 && actual == n), "{err}");
    let err = ValidityChecker::new(&r, sizes).unwrap_err();
    assert!(err.to_string().contains("cam1"), "{err}");
    let err = check_nodes(&r, &one).unwrap_err();
    assert!(matches!(err, PlanError::ViewCount { expected: 2, actual: 1, .. }), "{err}");
}

#[test]
fn validators_check_their_nodes_and_endpoints() {
    // Node i's mask is column 2i of a 10x3 image; the obstacle is node 4's column, row 1.
    let mut r = five_line();
    let o = ObstacleSet::for_roadmap(&r, vec![BitMask::from_fn(10, 3, |x, y| x == 8 && y == 1)]).unwrap();
    // None rejects an edge with a colliding end, whichever end it is.
    assert!(!NoneValidator.is_safe(&r, &o, 3, 4).unwrap());
    assert!(!NoneValidator.is_safe(&r, &o, 4, 3).unwrap());
    assert!(NoneValidator.is_safe(&r, &o, 2, 3).unwrap());
    for bad in [(0, 5), (5, 0)] {
        assert!(matches!(NoneValidator.is_safe(&r, &o, bad.0, bad.1), Err(PlanError::NodeOutOfRange { node: 5, .. })));
        assert!(Lts.is_safe(&r, &o, bad.0, bad.1).is_err());
    }
    // The default attachment sweep is the pose's mask and the node's (None keeps it).
    let camera = r.params().cameras[0].name.clone();
    let pose = PoseImage::new(&r, &processed(&camera, BitMask::from_fn(10, 3, |x, y| x == 1 && y == 2), None)).unwrap();
    let mut out = swept_buffers(&r);
    NoneValidator.swept_to_pose(&r, &pose, 3, &mut out).unwrap();
    assert_eq!(out[0], BitMask::from_fn(10, 3, |x, y| x == 6 || (x == 1 && y == 2)));
    assert!(NoneValidator.pose_edge_is_safe(&r, &o, &pose, 4).unwrap(), "None does not check attachments");
    assert!(NoneValidator.pose_edge_is_safe(&r, &o, &pose, 5).is_err());
    // Support of a node pair outside the graph: just the pair.
    assert_eq!(Lts::support(&r, 0, 7), vec![0, 7]);
    assert_eq!(Lts::support(&r, 7, 0), vec![7, 0]);
    // A node is checked against the node list, the graph and every view.
    assert!(check_node(&r, 4).is_ok() && check_node(&r, 5).is_err());
    r.with_parts_unchecked(|p| p.nodes.push(Node { time_ns: 9, joints: None }));
    assert!(matches!(check_node(&r, 5), Err(PlanError::NodeOutOfRange { node: 5, len: 6 })), "not in the graph");
    let mut r = five_line();
    r.with_parts_unchecked(|p| {
        p.views[0] = {
            let mut s = ViewStore::new(10, 3);
            for i in 0..4 {
                s.push(&RgbImage::new(10, 3), &BitMask::from_fn(10, 3, |x, _| x == 2 * i)).unwrap();
            }
            s
        };
    });
    assert!(check_node(&r, 3).is_ok());
    assert!(check_node(&r, 4).is_err(), "not in the view");
    // Only the graph short: the node list and the view have node 5, the graph does not.
    let mut r = five_line();
    r.with_parts_unchecked(|p| {
        p.nodes.push(Node { time_ns: 9, joints: None });
        p.views[0].push(&RgbImage::new(10, 3), &BitMask::new(10, 3)).unwrap();
    });
    assert!(matches!(check_node(&r, 5), Err(PlanError::NodeOutOfRange { node: 5, len: 6 })), "only the graph");
}

#[test]
fn itp_by_name_takes_the_turn_limit() {
    // The link turns 90 degrees between the two nodes (as in the test above).
    let masks = vec![vec![pixel(20, 20, 2, 2)], vec![pixel(20, 20, 12, 2)]];
    let mut r = roadmap(&masks, line(2), 1);
    let tp = |u: f32, v: f32| TrackedPoint { link: 0, u, v, visible: true };
    let mut store = TrackedStore::new();
    store.push(&[tp(2.5, 2.5), tp(2.5, 8.5)]);
    store.push(&[tp(12.5, 2.5), tp(18.5, 2.5)]);
    r.with_parts_unchecked(|p| p.tracked = Some(vec![store]));
    let o = ObstacleSet::for_roadmap(&r, vec![pixel(20, 20, 19, 19)]).unwrap();
    let strict = validator_by_name("itp", SweepOptions::default()).unwrap();
    let lenient =
        validator_by_name("itp", SweepOptions { max_turn: 100f32.to_radians(), ..SweepOptions::default() }).unwrap();
    assert!(!strict.is_safe(&r, &o, 0, 1).unwrap());
    assert!(lenient.is_safe(&r, &o, 0, 1).unwrap());
    // The screen sees the turn without drawing: refused by the strict limit, not by the
    // lenient one, and never against an empty obstacle view (nothing to hit there).
    assert!(strict.refuses_cheaply(&r, &o, 0, 1) && strict.refuses_cheaply(&r, &o, 1, 0));
    assert!(!lenient.refuses_cheaply(&r, &o, 0, 1));
    let nothing = ObstacleSet::for_roadmap(&r, vec![BitMask::new(20, 20)]).unwrap();
    assert!(!strict.refuses_cheaply(&r, &nothing, 0, 1) && strict.is_safe(&r, &nothing, 0, 1).unwrap());
    assert!(!strict.refuses_cheaply(&r, &o, 0, 7), "a node out of range is is_safe's error to report");
    // And the stroke radius: a thicker stroke reaches an obstacle pixel a thin one misses.
    let mut store = TrackedStore::new();
    store.push(&[tp(2.5, 2.5), tp(2.5, 8.5)]);
    store.push(&[tp(12.5, 2.5), tp(12.5, 8.5)]);
    r.with_parts_unchecked(|p| p.tracked = Some(vec![store]));
    let o = ObstacleSet::for_roadmap(&r, vec![pixel(20, 20, 7, 11)]).unwrap();
    let thin = validator_by_name("itp", SweepOptions { radius: 0.5, ..SweepOptions::default() }).unwrap();
    let thick = validator_by_name("itp", SweepOptions { radius: 3.0, ..SweepOptions::default() }).unwrap();
    assert!(thin.is_safe(&r, &o, 0, 1).unwrap() && !thick.is_safe(&r, &o, 0, 1).unwrap());
}

/// Remembering which views bound each edge's sweep changes no answer of the screen, on
/// every edge of a roadmap whose link turns by a different angle at every node, in two
/// views (one of them turning half as much): before and after warming, and on a roadmap
/// it was not made for.
#[test]
fn itp_remembering_its_bounds_screens_every_edge_as_computing_them() {
    let n = 12;
    let masks: Vec<Vec<BitMask>> = (0..n).map(|i| vec![pixel(40, 40, 5 + i as u32, 5); 2]).collect();
    let mut r = roadmap(&masks, line(n), 3);
    let tp = |u: f32, v: f32| TrackedPoint { link: 0, u, v, visible: true };
    // Node i's link points 14° more turned than node i − 1's in the front view, 11° more in
    // the side view: an edge between nodes three apart turns 42° and 33° (past the 30° that
    // ITP trusts in both views), one between nodes two apart 28° and 22°.
    let store = |step: f32| {
        let mut s = TrackedStore::new();
        for i in 0..n {
            let a = (step * i as f32).to_radians();
            s.push(&[tp(20.0, 20.0), tp(20.0 + 10.0 * a.cos(), 20.0 + 10.0 * a.sin())]);
        }
        s
    };
    r.with_parts_unchecked(|p| p.tracked = Some(vec![store(14.0), store(11.0)]));
    let o = ObstacleSet::for_roadmap(&r, vec![pixel(40, 40, 39, 39); 2]).unwrap();
    let plain = Itp::new(1.0);
    let edges: Vec<(usize, usize)> =
        (0..n).flat_map(|u| r.graph().neighbors(u).iter().map(move |&v| (u, v as usize))).collect();
    let truth: Vec<bool> = edges.iter().map(|&(u, v)| plain.refuses_cheaply(&r, &o, u, v)).collect();
    for (&(u, v), &t) in edges.iter().zip(&truth) {
        assert_eq!(t, u.abs_diff(v) >= 3, "edge {u}-{v}");
    }
    let refused = truth.iter().filter(|&&t| t).count();
    assert!(refused > 0 && refused < edges.len(), "{refused} of {} edges refused", edges.len());
    let lazy = Itp::new(1.0).remembering();
    for round in 0..2 {
        let got: Vec<bool> = edges.iter().map(|&(u, v)| lazy.refuses_cheaply(&r, &o, u, v)).collect();
        assert_eq!(got, truth, "round {round}");
    }
    let warmed = Itp::new(1.0).remembering();
    warmed.warm(&r);
    let got: Vec<bool> = edges.iter().map(|&(u, v)| warmed.refuses_cheaply(&r, &o, u, v)).collect();
    assert_eq!(got, truth);
    // An obstacle-free view proves every edge safe, remembered or not.
    let one = ObstacleSet::for_roadmap(&r, vec![pixel(40, 40, 39, 39), BitMask::new(40, 40)]).unwrap();
    assert!(edges.iter().all(|&(u, v)| !warmed.refuses_cheaply(&r, &one, u, v)));
    // A roadmap of another size: computed, not read from the memo of the first.
    let mut small = roadmap(&masks[..6], line(6), 2);
    let mut turned = TrackedStore::new();
    for i in 0..6 {
        let a = (40.0 * i as f32).to_radians();
        turned.push(&[tp(20.0, 20.0), tp(20.0 + 10.0 * a.cos(), 20.0 + 10.0 * a.sin())]);
    }
    small.with_parts_unchecked(|p| p.tracked = Some(vec![turned.clone(), turned]));
    let os = ObstacleSet::for_roadmap(&small, vec![pixel(40, 40, 39, 39); 2]).unwrap();
    for u in 0..6 {
        for &v in small.graph().neighbors(u) {
            let v = v as usize;
            assert_eq!(warmed.refuses_cheaply(&small, &os, u, v), plain.refuses_cheaply(&small, &os, u, v), "{u}-{v}");
            assert!(plain.refuses_cheaply(&small, &os, u, v), "40° a node: every edge turns too far");
        }
    }
    // Grown, the memo is dropped and made again for the grown roadmap.
    let mut grown = warmed.clone();
    assert!(grown.roadmap_grew(&r));
    let got: Vec<bool> = edges.iter().map(|&(u, v)| grown.refuses_cheaply(&r, &o, u, v)).collect();
    assert_eq!(got, truth);
}

#[test]
fn fn_validator_is_named_has_no_swept_image_and_asks_its_closure() {
    let r = grid();
    let o = ObstacleSet::empty(&r);
    let v = FnValidator::new("gold", |u, v| (u.min(v), u.max(v)) != (1, 2));
    assert_eq!(v.name(), "gold");
    assert_eq!(format!("{v:?}"), "FnValidator { name: \"gold\", .. }");
    let mut out = swept_buffers(&r);
    match v.swept(&r, 0, 1, &mut out) {
        Err(PlanError::NoSweptImage { validator }) => assert_eq!(validator, "gold"),
        other => panic!("a closure has no swept image, got {other:?}"),
    }
    assert!(v.is_safe(&r, &o, 0, 1).unwrap());
    assert!(!v.is_safe(&r, &o, 2, 1).unwrap(), "the closure's answer, either order");
    assert!(v.is_safe(&r, &o, 0, r.len()).is_err(), "a node outside the roadmap is an error");
    assert!(v.is_safe(&r, &o, r.len(), 0).is_err(), "either end");
}

const LINK_RGB: [[u8; 3]; 3] = [[220, 50, 50], [40, 90, 220], [40, 190, 70]];

/// A roadmap of the link masks `nodes[i][v][l]` (node, view, link), each link painted
/// in its colour of [`LINK_RGB`], with those link colours; graph: the exact k-NN graph
/// of nodes on a line.
fn link_roadmap(nodes: &[Vec<Vec<BitMask>>], k: usize) -> Roadmap {
    let masks: Vec<Vec<BitMask>> = nodes
        .iter()
        .map(|views| {
            views
                .iter()
                .map(|links| {
                    let mut all = links[0].clone();
                    links[1..].iter().for_each(|l| all.union_with(l));
                    all
                })
                .collect()
        })
        .collect();
    let r = painted_roadmap(&masks, line(nodes.len()), k, |i, v, x, y| {
        nodes[i][v].iter().position(|l| l.get(x, y)).map_or([0, 0, 0], |l| LINK_RGB[l])
    });
    let mut parts = r.into_parts();
    let links = nodes[0][0].len();
    parts.params.preprocess.links = LINK_RGB[..links]
        .iter()
        .enumerate()
        .map(|(i, &rgb)| crate::preprocess::LinkColor { name: format!("link{i}"), rgb })
        .collect();
    Roadmap::from_parts(parts).unwrap()
}

#[test]
fn link_shapes_read_pixels_hulls_centroids_and_junctions_by_hand() {
    // Link 0: a bar x 2..=9, y 4..=5; link 1: a post x 10..=11, y 0..=5 touching its right
    // end; link 2: a square x 12..=13, y 0..=1 touching the post's top only; link 3 unseen.
    let (w, h) = (16, 8);
    let masks = [rect(w, h, 2, 4, 9, 5), rect(w, h, 10, 0, 11, 5), rect(w, h, 12, 0, 13, 1), BitMask::new(w, h)];
    let s = link_shapes(&masks);
    assert_eq!(s.iter().map(|l| l.pixels).collect::<Vec<_>>(), [16, 12, 4, 0]);
    assert_eq!(s[0].hull, [[2.5, 4.5], [9.5, 4.5], [9.5, 5.5], [2.5, 5.5]]);
    assert_eq!((s[0].centroid, s[1].centroid, s[2].centroid), ([6.0, 5.0], [11.0, 3.0], [13.0, 1.0]));
    // Links 0-1 touch at (9, 4), (9, 5) of link 0 and (10, 3..=5) of link 1 (one pixel
    // apart, diagonals included): centre ((9.5 * 2 + 10.5 * 3) / 5, (4.5 + 5.5 + 3.5 +
    // 4.5 + 5.5) / 5).
    let j01 = [10.1, 4.7];
    // Links 1-2 at (11, 0..=2) of link 1 and (12, 0..=1) of link 2: ((11.5 * 3 + 12.5 *
    // 2) / 5, (0.5 + 1.5 + 2.5 + 0.5 + 1.5) / 5).
    let j12 = [11.9, 1.3];
    let close = |a: [f32; 2], b: [f32; 2]| (a[0] - b[0]).abs() < 1e-5 && (a[1] - b[1]).abs() < 1e-5;
    assert!(s[0].junctions.len() == 1 && s[0].junctions[0].0 == 1 && close(s[0].junctions[0].1, j01), "{:?}", s[0]);
    // Link 1 lists its neighbours 0 and 2 (both one index away: by index).
    assert_eq!(s[1].junctions.iter().map(|j| j.0).collect::<Vec<_>>(), [0, 2]);
    assert!(close(s[1].junctions[0].1, j01) && close(s[1].junctions[1].1, j12), "{:?}", s[1]);
    assert!(s[3].hull.is_empty() && s[3].junctions.is_empty(), "an unseen link has no shape");
    // A link touching its neighbour and a link two places away lists the neighbour first.
    let crossed = [rect(w, h, 0, 0, 3, 0), rect(w, h, 4, 0, 7, 0), rect(w, h, 4, 1, 7, 1)];
    let c = link_shapes(&crossed);
    assert_eq!(c[2].junctions.iter().map(|j| j.0).collect::<Vec<_>>(), [1, 0], "{:?}", c[2]);
    assert_eq!(c[0].junctions.iter().map(|j| j.0).collect::<Vec<_>>(), [1, 2]);
}

/// A two-link arm in one 40x20 view: link 0 a bar x `x0..=x0+9`, y 9..=10, link 1 a post
/// on its right end, x `x0+10..=x0+11`, y 3..=10.
fn arm_at(x0: u32) -> Vec<BitMask> {
    vec![rect(40, 20, x0, 9, x0 + 9, 10), rect(40, 20, x0 + 10, 3, x0 + 11, 10)]
}

#[test]
fn vitp_sweeps_each_links_hull_between_its_two_places() {
    // The arm moves 4 px right: each link sweeps the hull of its two places.
    let r = link_roadmap(&[vec![arm_at(5)], vec![arm_at(9)]], 1);
    let mut out = swept_buffers(&r);
    for v in [VisualItp::default(), VisualItp::default().precompute(&r).unwrap()] {
        v.swept(&r, 0, 1, &mut out).unwrap();
        // Between the post's two places (x 15..=16 and 19..=20), not in u ∪ v.
        assert!(out[0].get(17, 5) && out[0].get(18, 3), "the post's sweep");
        assert!(!r.views()[0].mask(0).unwrap().get(17, 5) && !r.views()[0].mask(1).unwrap().get(17, 5));
        // Above the bar and left of the post: in neither hull (grown by 1 px).
        assert!(!out[0].get(10, 3) && !out[0].get(3, 9) && !out[0].get(30, 5), "only the hulls");
        let o = ObstacleSet::for_roadmap(&r, vec![pixel(40, 20, 17, 5)]).unwrap();
        assert!(!v.is_safe(&r, &o, 0, 1).unwrap(), "the obstacle between the places is hit");
        assert!(NoneValidator.is_safe(&r, &o, 0, 1).unwrap(), "u ∪ v alone misses it");
        let far = ObstacleSet::for_roadmap(&r, vec![pixel(40, 20, 30, 5)]).unwrap();
        assert!(v.is_safe(&r, &far, 0, 1).unwrap());
    }
    assert_eq!(validator_by_name("vitp", SweepOptions::default()).unwrap().name(), "vitp");
}

#[test]
fn vitp_cannot_bound_a_link_whose_junction_moves_to_its_other_end() {
    // Link 1 is the same bar in both poses, but link 0 holds it at its left end in u and
    // at its right end in v: the bar turned by half a turn about its middle, which its
    // outline cannot show; the vector from its junction to its centroid does.
    let (w, h) = (30, 10);
    let bar = rect(w, h, 10, 4, 19, 5);
    let u = vec![rect(w, h, 7, 4, 9, 5), bar.clone()];
    let v = vec![rect(w, h, 20, 4, 22, 5), bar.clone()];
    let r = link_roadmap(&[vec![u.clone()], vec![v.clone()]], 1);
    let mut out = swept_buffers(&r);
    VisualItp::default().swept(&r, 0, 1, &mut out).unwrap();
    assert_eq!(out[0].count(), (w * h) as usize, "the view cannot prove the edge safe");
    let o = ObstacleSet::for_roadmap(&r, vec![pixel(w, h, 0, 9)]).unwrap();
    assert!(!VisualItp::default().is_safe(&r, &o, 0, 1).unwrap());
    assert!(VisualItp::default().precompute(&r).unwrap().refuses_cheaply(&r, &o, 0, 1));
    // A roadmap grown by a node keeps the shapes read: the screen still refuses the edge
    // without reading them again, and knows the new node once an edge of it was checked.
    let mut read = VisualItp::default().precompute(&r).unwrap();
    let grown = link_roadmap(&[vec![u.clone()], vec![v], vec![u.clone()]], 1);
    assert!(read.roadmap_grew(&grown));
    assert!(read.refuses_cheaply(&grown, &o, 0, 1), "nodes 0 and 1 are the same: their shapes were kept");
    assert!(!read.refuses_cheaply(&grown, &o, 2, 1), "the new node is not read until asked for");
    assert!(!read.is_safe(&grown, &o, 2, 1).unwrap());
    assert!(read.refuses_cheaply(&grown, &o, 2, 1));
    // A link seen in one pose only, or half hidden in one, cannot be bounded either; a
    // link turning by 20° can (the limit is 30°), by 40° cannot.
    let post = |x: u32, y0: u32| rect(w, h, x, y0, x + 1, 5);
    let cases: [(Vec<BitMask>, bool); 4] = [
        (vec![u[0].clone(), BitMask::new(w, h)], false),
        (vec![u[0].clone(), rect(w, h, 10, 4, 14, 5)], false),
        (vec![u[0].clone(), bar.clone()], true),
        (vec![u[0].clone(), post(10, 0).clone()], false),
    ];
    for (i, (links, bounded)) in cases.into_iter().enumerate() {
        let r = link_roadmap(&[vec![u.clone()], vec![links]], 1);
        VisualItp::default().swept(&r, 0, 1, &mut out).unwrap();
        assert_eq!(out[0].count() < (w * h) as usize, bounded, "case {i}");
    }
    let turned = |deg: f32| {
        // Link 1 a thick segment from the junction (10, 5) at `deg` below the horizontal.
        let (c, s) = (deg.to_radians().cos(), deg.to_radians().sin());
        let mut m = BitMask::new(40, 30);
        draw_segment(&mut m, [10.5, 5.0], [10.5 + 16.0 * c, 5.0 + 16.0 * s], 1.0);
        let base = BitMask::from_fn(40, 30, |x, y| x < 10 && (4..=5).contains(&y));
        let mut link1 = m;
        for y in 4..=5 {
            for x in 0..10 {
                link1.set(x, y, false);
            }
        }
        vec![base, link1]
    };
    for (deg, bounded) in [(20.0, true), (40.0, false)] {
        let r = link_roadmap(&[vec![turned(0.0)], vec![turned(deg)]], 1);
        let mut out = swept_buffers(&r);
        VisualItp::default().swept(&r, 0, 1, &mut out).unwrap();
        assert_eq!(out[0].count() < 40 * 30, bounded, "a turn of {deg}°");
    }
}

#[test]
fn vitp_a_link_seen_once_in_one_view_vetoes_the_hulls_of_every_view() {
    // View 0 sees the arm move 4 px right (bounded). View 1 sees, in `hidden`, the post
    // in u and not in v (the marker a mirror pose hides); in `turned`, a bar held at its
    // left end in u and at its right end in v (turned by half a turn).
    let (w, h) = (40, 20);
    let full = (w * h) as usize;
    let bar = rect(w, h, 10, 4, 19, 5);
    let hidden = (arm_at(5), vec![arm_at(9)[0].clone(), BitMask::new(w, h)]);
    let turned = (vec![rect(w, h, 7, 4, 9, 5), bar.clone()], vec![rect(w, h, 20, 4, 22, 5), bar]);
    // The obstacle lies off view 0's hulls and anywhere in view 1.
    let obstacle = || vec![pixel(w, h, 30, 5), pixel(w, h, 0, 19)];
    let mut out = swept_buffers(&link_roadmap(&[vec![arm_at(5), arm_at(5)]], 1));
    for (case, (u1, v1), vetoes) in [("hidden", hidden, [false, true, true]), ("turned", turned, [false, false, true])]
    {
        let r = link_roadmap(&[vec![arm_at(5), u1], vec![arm_at(9), v1]], 1);
        let o = ObstacleSet::for_roadmap(&r, obstacle()).unwrap();
        for (veto, vetoed) in [ViewVeto::Off, ViewVeto::SeenOnce, ViewVeto::Unbounded].into_iter().zip(vetoes) {
            for v in
                [VisualItp::default().with_veto(veto), VisualItp::default().with_veto(veto).precompute(&r).unwrap()]
            {
                v.swept(&r, 0, 1, &mut out).unwrap();
                assert_eq!(out[1].count(), full, "{case} {veto:?}: view 1 cannot bound its link");
                assert_eq!(out[0].count() == full, vetoed, "{case} {veto:?}: view 0's hulls");
                assert_eq!(
                    v.is_safe(&r, &o, 0, 1).unwrap(),
                    !vetoed,
                    "{case} {veto:?}: view 0 clears it unless vetoed"
                );
            }
            let cached = VisualItp::default().with_veto(veto).precompute(&r).unwrap();
            assert_eq!(cached.refuses_cheaply(&r, &o, 0, 1), vetoed, "{case} {veto:?}");
        }
        // The post (16 px) is seen once; below the veto's floor that is no evidence.
        let mut floor = VisualItp::default();
        floor.veto_min_pixels = 17;
        assert!(floor.is_safe(&r, &o, 0, 1).unwrap(), "{case}: a link seen once with fewer pixels than the floor");
        assert_eq!(VisualItp::default().veto_min_pixels, 16);
        // A view without an obstacle still clears every edge (the every-view rule).
        let clear = ObstacleSet::for_roadmap(&r, vec![BitMask::new(w, h), pixel(w, h, 0, 19)]).unwrap();
        assert!(VisualItp::default().with_veto(ViewVeto::Unbounded).is_safe(&r, &clear, 0, 1).unwrap());
    }
    assert_eq!(VisualItp::default().veto, ViewVeto::SeenOnce);
    // Both views bounded: each view's hulls, whatever the veto.
    let r = link_roadmap(&[vec![arm_at(5), arm_at(5)], vec![arm_at(9), arm_at(9)]], 1);
    VisualItp::default().with_veto(ViewVeto::Unbounded).swept(&r, 0, 1, &mut out).unwrap();
    assert!(out.iter().all(|m| m.get(17, 5) && !m.get(30, 5)), "the hulls in both views");
}

#[test]
fn vitp_needs_two_link_colours_and_attaches_poses_by_their_own_links() {
    let masks: Vec<Vec<BitMask>> = (0..2).map(|i| vec![pixel(5, 2, i, 0)]).collect();
    let r = roadmap(&masks, line(2), 1);
    let err = VisualItp::default().swept(&r, 0, 1, &mut swept_buffers(&r)).unwrap_err();
    assert!(matches!(err, PlanError::Missing { validator: "vitp", .. }), "{err}");
    assert!(err.to_string().contains("link"), "{err}");

    // The pose is the arm 4 px right of node 0: its attachment sweeps like an edge.
    let r = link_roadmap(&[vec![arm_at(5)], vec![arm_at(25)]], 1);
    let camera = r.params().cameras[0].name.clone();
    let arm = arm_at(9);
    let mut frame = processed(&camera, BitMask::new(40, 20), None);
    let view = &mut frame.views[0];
    for (l, m) in arm.iter().enumerate() {
        view.mask.union_with(m);
        for y in 0..20 {
            for x in 0..40 {
                if m.get(x, y) {
                    view.foreground.put(x, y, LINK_RGB[l]);
                }
            }
        }
    }
    let pose = PoseImage::new(&r, &frame).unwrap().attach_to(vec![(0, 1.0)]);
    let mut out = swept_buffers(&r);
    VisualItp::default().swept_to_pose(&r, &pose, 0, &mut out).unwrap();
    assert!(out[0].get(17, 5) && !out[0].get(10, 3) && out[0].count() < 800, "the pose's sweep");
    let o = ObstacleSet::for_roadmap(&r, vec![pixel(40, 20, 17, 5)]).unwrap();
    assert!(!VisualItp::default().pose_edge_is_safe(&r, &o, &pose, 0).unwrap());
    assert!(NoneValidator.pose_edge_is_safe(&r, &o, &pose, 0).unwrap());
}

#[test]
fn the_safest_local_planner_is_jseg_with_joints_else_itp_with_tracked_points_else_vitp_with_link_colours_else_lts() {
    let masks = vec![vec![pixel(20, 20, 2, 2)], vec![pixel(20, 20, 12, 8)]];
    let plain = roadmap(&masks, line(2), 1);
    assert_eq!(safest_validator_name(&plain), "lts");
    let mut linked = link_roadmap(&[vec![arm_at(5)], vec![arm_at(9)]], 1);
    assert_eq!(safest_validator_name(&linked), "vitp");
    let tp = |u: f32| TrackedPoint { link: 0, u, v: 2.5, visible: true };
    let mut store = TrackedStore::new();
    store.push(&[tp(2.5)]);
    store.push(&[tp(12.5)]);
    linked.with_parts_unchecked(|p| p.tracked = Some(vec![store]));
    assert_eq!(safest_validator_name(&linked), "itp");
    let jointed = joint_roadmap(&[0.0, 0.1]);
    assert_eq!(safest_validator_name(&jointed), "jseg");
    // One node without joints: jseg cannot judge its edges.
    let mut partly = joint_roadmap(&[0.0, 0.1]);
    partly.with_parts_unchecked(|p| p.nodes[1].joints = None);
    assert_ne!(safest_validator_name(&partly), "jseg");
    // Each is a validator by that name.
    for r in [&plain, &linked] {
        assert!(validator_by_name(safest_validator_name(r), SweepOptions::default()).is_some());
    }
    assert!(validator_by_name(AUTO_VALIDATOR, SweepOptions::default()).is_none(), "auto is resolved, not a validator");
}

/// A one-joint roadmap whose node `i` is at joint position `qs[i]` and whose robot is one
/// pixel at column `round(q / 0.1) + 10` of a 40×1 image (q in radians; 0.1 rad a pixel).
pub(super) fn joint_roadmap(qs: &[f64]) -> Roadmap {
    let masks: Vec<Vec<BitMask>> = qs.iter().map(|&q| vec![pixel(40, 1, joint_column(q), 0)]).collect();
    let x = FeatureMatrix::new(qs.len(), 1, qs.iter().map(|&q| q as f32).collect()).unwrap();
    let mut r = roadmap(&masks, x, 1);
    r.with_parts_unchecked(|p| {
        p.joint_names = vec!["j".into()];
        for (node, &q) in p.nodes.iter_mut().zip(qs) {
            node.joints = Some(vec![q]);
        }
    });
    r
}

fn joint_column(q: f64) -> u32 {
    ((q / 0.1).round() as i64 + 10).clamp(0, 39) as u32
}

fn columns(m: &BitMask) -> Vec<u32> {
    (0..m.width()).filter(|&x| m.get(x, 0)).collect()
}

#[test]
fn jseg_sweeps_the_nodes_along_the_joint_segment() {
    // Nodes every 0.1 rad from -0.5 to 1.5, stored in a shuffled order so that node ids say
    // nothing of the joint order.
    let mut qs: Vec<f64> = (-5..=15).map(|i| f64::from(i) * 0.1).collect();
    qs.reverse();
    qs.swap(3, 17);
    let r = joint_roadmap(&qs);
    let v = JointSegment::new(JointSegment::RADIUS_FACTOR, JointSegment::STEP);
    let radius = v.radius(&r).unwrap();
    // The 2nd-nearest other node of an inner node is 0.1 away.
    assert!((radius - 0.1).abs() < 1e-9, "radius {radius}");
    let node_at = |q: f64| qs.iter().position(|&x| (x - q).abs() < 1e-9).unwrap();
    let mut out = swept_buffers(&r);
    v.swept(&r, node_at(0.0), node_at(0.4), &mut out).unwrap();
    // Every pose from 0.0 to 0.4: near the ends, whose images are known, the neighbourhood
    // shrinks to the distance from the end, so no node beyond them is taken.
    assert_eq!(columns(&out[0]), (10..=14).collect::<Vec<_>>());
    // With the full radius everywhere, the nodes one radius beyond each end too.
    let full = JointSegment::new(JointSegment::RADIUS_FACTOR, JointSegment::STEP).with_end_factor(0.0);
    full.swept(&r, node_at(0.0), node_at(0.4), &mut out).unwrap();
    assert_eq!(columns(&out[0]), (9..=15).collect::<Vec<_>>());
    // An obstacle at 0.7 is not crossed by that motion, one at 0.3 is.
    let far = ObstacleSet::for_roadmap(&r, vec![pixel(40, 1, joint_column(0.7), 0)]).unwrap();
    let near = ObstacleSet::for_roadmap(&r, vec![pixel(40, 1, joint_column(0.3), 0)]).unwrap();
    assert!(v.is_safe(&r, &far, node_at(0.0), node_at(0.4)).unwrap());
    assert!(!v.is_safe(&r, &near, node_at(0.0), node_at(0.4)).unwrap());
    // LTS judges the same edge by the image neighbourhoods of its ends only (k = 1) and
    // misses the obstacle in the middle: the case jseg is for.
    assert!(Lts.is_safe(&r, &near, node_at(0.0), node_at(0.4)).unwrap());
}

#[test]
fn jseg_refuses_a_segment_through_poses_never_seen() {
    // A gap from 0.3 to 1.5: nothing is known of the robot there (the radius is 0.2, its
    // largest fallback 0.4, and the gap's middle 0.6 from either side).
    let qs: Vec<f64> = [0.0, 0.1, 0.2, 0.3, 1.5, 1.6, 1.7, 1.8].to_vec();
    let r = joint_roadmap(&qs);
    let v = JointSegment::new(JointSegment::RADIUS_FACTOR, JointSegment::STEP);
    assert!((v.radius(&r).unwrap() - 0.2).abs() < 1e-9);
    let mut out = swept_buffers(&r);
    v.swept(&r, 0, 5, &mut out).unwrap();
    assert_eq!(out[0].count(), 40, "the whole image is the sweep");
    let anywhere = ObstacleSet::for_roadmap(&r, vec![pixel(40, 1, 39, 0)]).unwrap();
    assert!(!v.is_safe(&r, &anywhere, 0, 5).unwrap());
    // Either side of the gap is judged from its nodes.
    assert!(v.is_safe(&r, &anywhere, 0, 3).unwrap());
    assert!(v.is_safe(&r, &anywhere, 4, 7).unwrap());
}

#[test]
fn jseg_judges_a_sparse_spot_from_the_poses_around_it() {
    // Nodes every 0.1 but for a gap from 0.3 to 0.6: the radius is 0.1, and the points in
    // the gap are within 1.5 radii of a node on either side.
    let qs: Vec<f64> = [-0.2, -0.1, 0.0, 0.1, 0.2, 0.3, 0.6, 0.7, 0.8, 0.9, 1.0].to_vec();
    let r = joint_roadmap(&qs);
    let v = JointSegment::new(JointSegment::RADIUS_FACTOR, JointSegment::STEP);
    assert!((v.radius(&r).unwrap() - 0.1).abs() < 1e-9);
    let mut out = swept_buffers(&r);
    v.swept(&r, 4, 7, &mut out).unwrap();
    // From 0.2 to 0.7: the ends and the nodes beside the gap, judged from the larger radius.
    assert_eq!(columns(&out[0]), [12, 13, 16, 17]);
}

#[test]
fn jseg_attaches_a_start_beside_an_obstacle_when_it_moves_away() {
    // Nodes every 0.1 from -0.5 to 1.0; the obstacle is the robot's pixel at -0.1.
    let qs: Vec<f64> = (-5..=10).map(|i| f64::from(i) * 0.1).collect();
    let r = joint_roadmap(&qs);
    let o = ObstacleSet::for_roadmap(&r, vec![pixel(40, 1, joint_column(-0.1), 0)]).unwrap();
    let node_at = |q: f64| qs.iter().position(|&x| (x - q).abs() < 1e-9).unwrap();
    let camera = r.params().cameras[0].name.clone();
    let mut frame = processed(&camera, pixel(40, 1, joint_column(0.0), 0), None);
    frame.joints = Some(JointState { names: vec!["j".into()], positions: vec![0.0] });
    let pose = PoseImage::new(&r, &frame).unwrap();
    assert!(!pose.collides(&o));
    let v = JointSegment::new(JointSegment::RADIUS_FACTOR, JointSegment::STEP);
    // The robot at 0.0 moving to 0.3 never reaches -0.1: attached, although a node one
    // radius from the start collides.
    assert!(v.pose_edge_is_safe(&r, &o, &pose, node_at(0.3)).unwrap());
    let full = JointSegment::new(JointSegment::RADIUS_FACTOR, JointSegment::STEP).with_end_factor(0.0);
    assert!(!full.pose_edge_is_safe(&r, &o, &pose, node_at(0.3)).unwrap());
    // Moving to -0.3 passes -0.1: refused.
    assert!(!v.pose_edge_is_safe(&r, &o, &pose, node_at(-0.3)).unwrap());
    // Without recorded joints the start is placed at its nearest node, not known exactly:
    // the full neighbourhood there.
    let unknown = PoseImage { joints: None, ..pose }.attach_to(vec![(node_at(0.0), 0.0)]);
    assert!(!v.pose_edge_is_safe(&r, &o, &unknown, node_at(0.3)).unwrap());
}

#[test]
fn jseg_goes_the_short_way_round_a_joint() {
    // Nodes near +π and -π: the motion from 3.0 to -3.0 passes π (0.28 rad), not 0.
    let qs = [2.9, 3.0, 3.1, -3.1, -3.0, -2.9, -0.1, 0.0, 0.1];
    let mut r = joint_roadmap(&qs);
    // Paint each node at a column of its own, so the sweep says which nodes it took.
    let masks: Vec<Vec<BitMask>> = (0..qs.len()).map(|i| vec![pixel(40, 1, i as u32 * 4, 0)]).collect();
    let x = FeatureMatrix::new(qs.len(), 1, qs.iter().map(|&q| q as f32).collect()).unwrap();
    let painted = roadmap(&masks, x, 1);
    r.with_parts_unchecked(|p| p.views = painted.views().to_vec());
    let v = JointSegment::new(JointSegment::RADIUS_FACTOR, JointSegment::STEP);
    let mut out = swept_buffers(&r);
    v.swept(&r, 1, 4, &mut out).unwrap();
    let taken: Vec<u32> = columns(&out[0]).iter().map(|c| c / 4).collect();
    assert_eq!(taken, [1, 2, 3, 4], "the nodes on the way through ±π, none near 0");
}

#[test]
fn jseg_needs_joints_on_every_node() {
    let mut r = joint_roadmap(&[0.0, 0.1, 0.2]);
    r.with_parts_unchecked(|p| p.nodes[2].joints = None);
    let v = JointSegment::new(JointSegment::RADIUS_FACTOR, JointSegment::STEP);
    let mut out = swept_buffers(&r);
    let err = v.swept(&r, 0, 1, &mut out).unwrap_err().to_string();
    assert!(err.contains("jseg") && err.contains("joint"), "{err}");
    assert!(v.radius(&r).is_none());
}

#[test]
fn nearest_by_joints_goes_the_short_way_and_skips_what_is_not_allowed() {
    let qs = [3.1, -3.1, 0.0, 0.2, 1.0];
    let r = joint_roadmap(&qs);
    // From 3.0: 3.1 (0.1 away), then -3.1 (0.18 the short way round), never 0.0.
    assert_eq!(r.nearest_by_joints(&[3.0], 2, |_| true), [0, 1]);
    assert_eq!(r.nearest_by_joints(&[0.09], 3, |i| i != 2), [3, 4, 0]);
    assert!(r.nearest_by_joints(&[0.0, 1.0], 2, |_| true).is_empty(), "not the roadmap's joints");
    assert!(r.nearest_by_joints(&[f64::NAN], 2, |_| true).is_empty());
}
