//! Frame sync: groups camera images into frame sets by header stamp, attaches the nearest
//! joint state and tracked points, drops incomplete sets and counts them by reason.
//!
//! # The tolerance
//! [`SyncOptions::tolerance_ns`] when given; else half the median frame interval of the
//! anchor camera (below), measured on the first images ([`plan_sync`]); else — when no camera
//! has two images to measure an interval from, as in a one-shot capture (one obstacle image,
//! one start or goal image per camera) — [`SyncOptions::fallback_tolerance_ns`], by default
//! [`DEFAULT_FALLBACK_TOLERANCE_NS`] (50 ms; a caller that knows a better value, such as the
//! tolerance a roadmap was built with, passes it there). [`SyncStats::tolerance_ns`] and
//! [`SyncStats::tolerance_source`] say which was used.
//!
//! # Anchoring and pairing
//! Every frame set is anchored on one camera, the slowest ([`SyncStats::anchor`]): the one
//! with the longest median frame interval; cameras within 15 % of it count as equally slow (frame
//! jitter moves medians by a few per cent, real rate differences such as 30 vs 25 Hz are more) and
//! the first of them in view order is taken, so a rig whose cameras share a rate anchors on
//! its first camera; without measured intervals, the first camera. Each anchor image at `t`
//! makes one set at time `t`: every other camera contributes its image nearest to `t` within
//! `±tolerance` (on a tie the earlier one), unless that image is strictly nearer to the next
//! anchor image — it is left for that one. An image is used in at most one set; images of
//! other cameras that no set uses (a faster camera's extra frames, or those around a missing
//! anchor image) are counted in [`SyncStats::unpaired`]. A set without an image of some
//! camera is dropped and counted as `missing camera <name>`.
//!
//! [`Syncer`] is the streaming core, fed in (roughly) time order, with a bounded buffer per
//! stream. The set of the earliest buffered anchor image `t` is decided once every camera has
//! delivered a stamp past `t + 2·tolerance + reorder_window` (or a camera buffer is full, or
//! the input ended; joint states and tracked points are not waited for, so a stream on another
//! clock cannot stall or rush the sync). The nearest joint state within the tolerance of `t`
//! is attached (else `no joint state`), and per camera the nearest tracked points within the
//! tolerance of its image (else `no tracked points for camera <name>`), when the recording has
//! them. Images that arrive after their instant was decided are counted as late and dropped.

use std::collections::{BTreeMap, VecDeque};

use serde::Serialize;
use vrm_core::{FrameSet, JointState, RgbImage, TrackedPoint, View};

/// Tolerance used when none is given and no frame interval can be measured (one image per
/// camera): 50 ms.
pub const DEFAULT_FALLBACK_TOLERANCE_NS: i64 = 50_000_000;

/// Cameras whose median frame interval is at least this fraction of the longest count as
/// equally slow when choosing the anchor.
const SAME_RATE: f64 = 0.85;

/// Options of frame sync.
#[derive(Clone, Debug)]
pub struct SyncOptions {
    /// Camera image topics, in view order; `None` = every image topic, in topic-name order.
    pub cameras: Option<Vec<String>>,
    /// Grouping tolerance, ns; `None` = half the anchor camera's median frame interval, or
    /// [`fallback_tolerance_ns`](Self::fallback_tolerance_ns) when none can be measured.
    pub tolerance_ns: Option<i64>,
    /// Tolerance when [`tolerance_ns`](Self::tolerance_ns) is `None` and no camera has two
    /// images to measure a frame interval from (a one-shot capture); default
    /// [`DEFAULT_FALLBACK_TOLERANCE_NS`] (50 ms). Pass a roadmap's own tolerance here when
    /// one is known.
    pub fallback_tolerance_ns: i64,
    /// Joint-state topic; `None` = the first joint-state topic by name, if any.
    pub joint_topic: Option<String>,
    /// Drop sets without a joint state when the recording has joint states.
    pub require_joints: bool,
    /// Drop sets missing tracked points of a camera that has a tracked-points topic.
    pub require_tracked_points: bool,
    /// Messages buffered per stream before a decision is forced.
    pub max_buffer: usize,
    /// How far stamps may arrive out of order across streams, ns.
    pub reorder_window_ns: i64,
    /// Images decoded in parallel per batch.
    pub decode_batch: usize,
}

impl Default for SyncOptions {
    fn default() -> Self {
        Self {
            cameras: None,
            tolerance_ns: None,
            fallback_tolerance_ns: DEFAULT_FALLBACK_TOLERANCE_NS,
            joint_topic: None,
            require_joints: true,
            require_tracked_points: true,
            max_buffer: 64,
            reorder_window_ns: 100_000_000,
            decode_batch: 64,
        }
    }
}

/// Where the tolerance came from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ToleranceSource {
    /// [`SyncOptions::tolerance_ns`].
    #[default]
    Option,
    /// Half the anchor camera's median frame interval.
    Measured,
    /// [`SyncOptions::fallback_tolerance_ns`]: no interval could be measured.
    Fallback,
}

impl std::fmt::Display for ToleranceSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Option => "given",
            Self::Measured => "half the anchor camera's median frame interval",
            Self::Fallback => "default for recordings without a measurable frame interval",
        })
    }
}

/// Counts of the sync.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct SyncStats {
    /// Camera names, in view order.
    pub cameras: Vec<String>,
    /// The camera every set is anchored on (the slowest; see the [module docs](self)).
    pub anchor: String,
    /// Tolerance used, ns.
    pub tolerance_ns: i64,
    /// Where the tolerance came from.
    pub tolerance_source: ToleranceSource,
    /// Median frame interval per camera measured on the first images, ns (cameras with fewer
    /// than two images are absent).
    pub frame_interval_ns: BTreeMap<String, i64>,
    /// Frame sets emitted.
    pub complete_sets: u64,
    /// Incomplete sets dropped.
    pub dropped_sets: u64,
    /// Dropped sets by reason (a set missing two cameras counts under both).
    pub dropped_by_reason: BTreeMap<String, u64>,
    /// Images received per camera.
    pub images: BTreeMap<String, u64>,
    /// Images of non-anchor cameras that no set used, per camera.
    pub unpaired: BTreeMap<String, u64>,
    /// Messages that arrived after their instant was decided, per stream.
    pub late: BTreeMap<String, u64>,
    /// Joint states received.
    pub joint_states: u64,
    /// Tracked-point messages received.
    pub tracked_points: u64,
}

/// Half the median positive interval of sorted-or-not stamps (0 with fewer than two).
#[must_use]
pub fn default_tolerance(stamps: &[i64]) -> i64 {
    median_interval(stamps).map_or(0, |m| m / 2)
}

/// The median positive interval of sorted-or-not stamps (`None` with fewer than two distinct
/// stamps).
#[must_use]
pub fn median_interval(stamps: &[i64]) -> Option<i64> {
    let mut s = stamps.to_vec();
    s.sort_unstable();
    let mut d: Vec<i64> = s.windows(2).map(|w| w[1].saturating_sub(w[0])).filter(|&d| d > 0).collect();
    if d.is_empty() {
        return None;
    }
    let mid = d.len() / 2;
    let (_, m, _) = d.select_nth_unstable(mid);
    Some(*m)
}

/// How a recording is synced: the anchor camera and the tolerance.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SyncPlan {
    /// Index of the anchor camera (view order).
    pub anchor: usize,
    /// Tolerance, ns.
    pub tolerance_ns: i64,
    /// Where it came from.
    pub tolerance_source: ToleranceSource,
    /// Median frame interval per camera (view order), when measurable.
    pub frame_interval_ns: Vec<Option<i64>>,
}

/// Chooses the anchor and the tolerance from each camera's first stamps (view order) and the
/// options (see the [module docs](self)). A negative tolerance in the options is used as 0;
/// callers reject it first.
#[must_use]
pub fn plan_sync(stamps: &[Vec<i64>], options: &SyncOptions) -> SyncPlan {
    let intervals: Vec<Option<i64>> = stamps.iter().map(|s| median_interval(s)).collect();
    let slowest = intervals.iter().flatten().copied().max();
    let anchor = slowest
        .and_then(|max| intervals.iter().position(|i| i.is_some_and(|i| i as f64 >= SAME_RATE * max as f64)))
        .unwrap_or(0);
    let (tolerance_ns, tolerance_source) = match (options.tolerance_ns, slowest) {
        (Some(t), _) => (t.max(0), ToleranceSource::Option),
        (None, Some(_)) => (intervals[anchor].unwrap_or(0) / 2, ToleranceSource::Measured),
        (None, None) => (options.fallback_tolerance_ns.max(0), ToleranceSource::Fallback),
    };
    SyncPlan { anchor, tolerance_ns, tolerance_source, frame_interval_ns: intervals }
}

struct Img {
    stamp: i64,
    image: RgbImage,
}

/// The streaming sync core. See the [module docs](self).
pub struct Syncer {
    cameras: Vec<String>,
    anchor: usize,
    tol: i64,
    window: i64,
    max_buffer: usize,
    has_joints: bool,
    require_joints: bool,
    has_points: Vec<bool>,
    require_points: bool,
    queues: Vec<VecDeque<Img>>,
    points: Vec<VecDeque<(i64, Vec<TrackedPoint>)>>,
    joints: VecDeque<(i64, JointState)>,
    latest: Vec<i64>,
    decided: Option<i64>,
    stats: SyncStats,
}

impl std::fmt::Debug for Syncer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Syncer").field("stats", &self.stats).finish_non_exhaustive()
    }
}

fn insert_sorted<T>(q: &mut VecDeque<T>, item: T, key: impl Fn(&T) -> i64) {
    let k = key(&item);
    let pos = q.partition_point(|x| key(x) <= k);
    q.insert(pos, item);
}

fn nearest<T>(q: &VecDeque<(i64, T)>, t: i64, tol: i64) -> Option<usize> {
    q.iter()
        .enumerate()
        .map(|(i, (s, _))| (i, s.saturating_sub(t).saturating_abs()))
        .filter(|&(_, d)| d <= tol)
        .min_by_key(|&(_, d)| d)
        .map(|(i, _)| i)
}

impl Syncer {
    /// A syncer for `cameras` (view order) anchored on the first camera with the given
    /// tolerance. `has_joints` / `has_points[c]` say whether the recording has those streams
    /// (then they are attached, and required per the options).
    #[must_use]
    pub fn new(
        cameras: Vec<String>,
        tolerance_ns: i64,
        has_joints: bool,
        has_points: Vec<bool>,
        options: &SyncOptions,
    ) -> Self {
        let n = cameras.len();
        let plan = SyncPlan {
            anchor: 0,
            tolerance_ns,
            tolerance_source: ToleranceSource::Option,
            frame_interval_ns: vec![None; n],
        };
        Self::with_plan(cameras, &plan, has_joints, has_points, options)
    }

    /// A syncer for `cameras` (view order) with the anchor and tolerance of `plan`
    /// ([`plan_sync`]).
    #[must_use]
    pub fn with_plan(
        cameras: Vec<String>,
        plan: &SyncPlan,
        has_joints: bool,
        has_points: Vec<bool>,
        options: &SyncOptions,
    ) -> Self {
        let n = cameras.len();
        let mut has_points = has_points;
        has_points.resize(n, false);
        let anchor = if plan.anchor < n { plan.anchor } else { 0 };
        let frame_interval_ns =
            cameras.iter().zip(&plan.frame_interval_ns).filter_map(|(c, i)| i.map(|i| (c.clone(), i))).collect();
        Self {
            stats: SyncStats {
                cameras: cameras.clone(),
                anchor: cameras.get(anchor).cloned().unwrap_or_default(),
                tolerance_ns: plan.tolerance_ns,
                tolerance_source: plan.tolerance_source,
                frame_interval_ns,
                ..SyncStats::default()
            },
            cameras,
            anchor,
            tol: plan.tolerance_ns.max(0),
            window: options.reorder_window_ns.max(0),
            max_buffer: options.max_buffer.max(1),
            has_joints,
            require_joints: options.require_joints,
            has_points,
            require_points: options.require_tracked_points,
            queues: (0..n).map(|_| VecDeque::new()).collect(),
            points: (0..n).map(|_| VecDeque::new()).collect(),
            joints: VecDeque::new(),
            latest: vec![i64::MIN; n],
            decided: None,
        }
    }

    /// Counts so far.
    #[must_use]
    pub fn stats(&self) -> &SyncStats {
        &self.stats
    }

    fn late(&mut self, stream: &str, stamp: i64) -> bool {
        if self.decided.is_some_and(|d| stamp < d) {
            *self.stats.late.entry(stream.to_owned()).or_insert(0) += 1;
            return true;
        }
        false
    }

    /// Adds an image of camera `camera` (index in view order).
    pub fn push_image(&mut self, camera: usize, stamp: i64, image: RgbImage) {
        let Some(name) = self.cameras.get(camera).cloned() else {
            return;
        };
        *self.stats.images.entry(name.clone()).or_insert(0) += 1;
        self.latest[camera] = self.latest[camera].max(stamp);
        if self.late(&name, stamp) {
            return;
        }
        insert_sorted(&mut self.queues[camera], Img { stamp, image }, |i| i.stamp);
    }

    /// Adds a joint state.
    pub fn push_joints(&mut self, stamp: i64, joints: JointState) {
        self.stats.joint_states += 1;
        insert_sorted(&mut self.joints, (stamp, joints), |j| j.0);
        if self.joints.len() > self.max_buffer * 8 {
            self.joints.pop_front();
        }
    }

    /// Adds tracked points of camera `camera`.
    pub fn push_points(&mut self, camera: usize, stamp: i64, points: Vec<TrackedPoint>) {
        if camera >= self.cameras.len() {
            return;
        }
        self.stats.tracked_points += 1;
        insert_sorted(&mut self.points[camera], (stamp, points), |p| p.0);
        if self.points[camera].len() > self.max_buffer * 8 {
            self.points[camera].pop_front();
        }
    }

    /// Emits every set that can be decided now.
    pub fn poll(&mut self, out: &mut VecDeque<FrameSet>) {
        self.run(false, out);
    }

    /// The input ended: decides everything buffered.
    pub fn finish(&mut self, out: &mut VecDeque<FrameSet>) {
        self.run(true, out);
        for c in 0..self.queues.len() {
            while self.queues[c].pop_front().is_some() {
                self.unpaired(c);
            }
        }
    }

    fn unpaired(&mut self, camera: usize) {
        *self.stats.unpaired.entry(self.cameras[camera].clone()).or_insert(0) += 1;
    }

    fn run(&mut self, ended: bool, out: &mut VecDeque<FrameSet>) {
        loop {
            let Some(ta) = self.queues[self.anchor].front().map(|i| i.stamp) else {
                // No anchor image to pair with: keep the other buffers bounded.
                for c in 0..self.queues.len() {
                    while self.queues[c].len() >= self.max_buffer {
                        self.queues[c].pop_front();
                        self.unpaired(c);
                    }
                }
                return;
            };
            let full = self.queues.iter().any(|q| q.len() >= self.max_buffer);
            let horizon = ta.saturating_add(self.tol.saturating_mul(2)).saturating_add(self.window);
            let passed = self.latest.iter().all(|&l| l >= horizon);
            if !(ended || full || passed) {
                return;
            }
            self.decide(out);
        }
    }

    fn drop_set(&mut self, reasons: Vec<String>) {
        self.stats.dropped_sets += 1;
        for r in reasons {
            *self.stats.dropped_by_reason.entry(r).or_insert(0) += 1;
        }
    }

    /// The image of camera `c` for the anchor image at `ta` (the next anchor image at `next`).
    fn pick(&mut self, c: usize, ta: i64, next: Option<i64>) -> Option<Img> {
        let lo = ta.saturating_sub(self.tol);
        let hi = ta.saturating_add(self.tol);
        while self.queues[c].front().is_some_and(|i| i.stamp < lo) {
            self.queues[c].pop_front();
            self.unpaired(c);
        }
        let mut best: Option<(usize, i64)> = None;
        for (i, img) in self.queues[c].iter().enumerate() {
            if img.stamp > hi {
                break;
            }
            let d = img.stamp.saturating_sub(ta).saturating_abs();
            if next.is_some_and(|n| n.saturating_sub(img.stamp).saturating_abs() < d) {
                continue;
            }
            if best.is_none_or(|(_, bd)| d < bd) {
                best = Some((i, d));
            }
        }
        let (i, _) = best?;
        for _ in 0..i {
            self.queues[c].pop_front();
            self.unpaired(c);
        }
        self.queues[c].pop_front()
    }

    fn decide(&mut self, out: &mut VecDeque<FrameSet>) {
        let Some(anchor_img) = self.queues[self.anchor].pop_front() else {
            return;
        };
        let ta = anchor_img.stamp;
        self.decided = Some(ta);
        let next = self.queues[self.anchor].front().map(|i| i.stamp);
        let mut anchor_img = Some(anchor_img);
        let picked: Vec<Option<Img>> = (0..self.queues.len())
            .map(|c| if c == self.anchor { anchor_img.take() } else { self.pick(c, ta, next) })
            .collect();
        let prune = ta.saturating_sub(self.tol);
        while self.joints.len() > 1 && self.joints.get(1).is_some_and(|j| j.0 < prune) {
            self.joints.pop_front();
        }
        for q in &mut self.points {
            while q.front().is_some_and(|p| p.0 < prune) {
                q.pop_front();
            }
        }
        let missing: Vec<String> = picked
            .iter()
            .zip(&self.cameras)
            .filter(|(p, _)| p.is_none())
            .map(|(_, c)| format!("missing camera {c}"))
            .collect();
        if !missing.is_empty() {
            self.drop_set(missing);
            return;
        }
        let views: Vec<Img> = picked.into_iter().flatten().collect();
        let time_ns = ta;
        let mut reasons = Vec::new();
        let joints = if self.has_joints {
            match nearest(&self.joints, time_ns, self.tol) {
                Some(i) => Some(self.joints[i].1.clone()),
                None => {
                    if self.require_joints {
                        reasons.push("no joint state".to_owned());
                    }
                    None
                }
            }
        } else {
            None
        };
        let mut out_views = Vec::with_capacity(views.len());
        for (c, img) in views.into_iter().enumerate() {
            let tracked_points = if self.has_points[c] {
                match nearest(&self.points[c], img.stamp, self.tol) {
                    Some(i) => Some(self.points[c][i].1.clone()),
                    None => {
                        if self.require_points {
                            reasons.push(format!("no tracked points for camera {}", self.cameras[c]));
                        }
                        None
                    }
                }
            } else {
                None
            };
            out_views.push(View {
                camera: self.cameras[c].clone(),
                stamp_ns: img.stamp,
                image: img.image,
                tracked_points,
            });
        }
        if !reasons.is_empty() {
            self.drop_set(reasons);
            return;
        }
        self.stats.complete_sets += 1;
        out.push_back(FrameSet { time_ns, views: out_views, joints });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn js(x: f64) -> JointState {
        JointState { names: vec!["j".into()], positions: vec![x] }
    }

    #[test]
    fn tolerance_is_half_median_interval() {
        assert_eq!(default_tolerance(&[0, 100, 210, 300, 400]), 50);
        assert_eq!(default_tolerance(&[5]), 0);
    }

    #[test]
    fn jitter_and_missing_camera() {
        let opts = SyncOptions { reorder_window_ns: 0, ..SyncOptions::default() };
        let mut s = Syncer::new(vec!["a".into(), "b".into()], 50, true, vec![], &opts);
        let mut out = VecDeque::new();
        for k in 0..10i64 {
            let t = k * 100;
            s.push_image(0, t + (k % 3) * 7, RgbImage::new(1, 1));
            if k != 4 {
                s.push_image(1, t - (k % 2) * 9, RgbImage::new(1, 1));
            }
            if k != 7 {
                s.push_joints(t + 3, js(k as f64));
            }
            s.poll(&mut out);
        }
        s.finish(&mut out);
        let st = s.stats();
        assert_eq!(st.complete_sets, 8);
        assert_eq!(st.dropped_by_reason.get("missing camera b"), Some(&1));
        assert_eq!(st.dropped_by_reason.get("no joint state"), Some(&1));
        assert_eq!(out.len(), 8);
        for fs in &out {
            let k = (fs.time_ns + 50) / 100;
            assert_eq!(fs.joints.as_ref().unwrap().positions[0], k as f64);
            assert_eq!(fs.views.len(), 2);
            assert!(fs.time_ns >= k * 100);
        }
    }

    fn run_all(s: &mut Syncer, images: &[(usize, i64)]) -> Vec<FrameSet> {
        let mut sorted = images.to_vec();
        sorted.sort_by_key(|&(c, t)| (t, c));
        let mut out = VecDeque::new();
        for (c, t) in sorted {
            s.push_image(c, t, RgbImage::new(1, 1));
            s.poll(&mut out);
        }
        s.finish(&mut out);
        out.into()
    }

    #[test]
    fn one_shot_capture_uses_the_fallback_tolerance() {
        // One image per camera, stamps 1..8 ms apart: nothing to measure an interval from.
        let t = 1_700_000_000_000_000_000i64;
        let stamps = vec![vec![t], vec![t + 8_000_000], vec![t - 1_000_000]];
        let opts = SyncOptions::default();
        let plan = plan_sync(&stamps, &opts);
        assert_eq!(plan.tolerance_ns, 50_000_000);
        assert_eq!(plan.tolerance_source, ToleranceSource::Fallback);
        assert_eq!(plan.anchor, 0);
        let mut s = Syncer::with_plan(vec!["a".into(), "b".into(), "c".into()], &plan, false, vec![], &opts);
        let out = run_all(&mut s, &[(0, t), (1, t + 8_000_000), (2, t - 1_000_000)]);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].time_ns, t);
        let got: Vec<i64> = out[0].views.iter().map(|v| v.stamp_ns).collect();
        assert_eq!(got, vec![t, t + 8_000_000, t - 1_000_000]);
        // A caller-given fallback (e.g. a roadmap's tolerance) is used instead; 5 ms splits them.
        let opts = SyncOptions { fallback_tolerance_ns: 5_000_000, ..SyncOptions::default() };
        let plan = plan_sync(&stamps, &opts);
        assert_eq!(plan.tolerance_ns, 5_000_000);
        let mut s = Syncer::with_plan(vec!["a".into(), "b".into(), "c".into()], &plan, false, vec![], &opts);
        assert!(run_all(&mut s, &[(0, t), (1, t + 8_000_000), (2, t - 1_000_000)]).is_empty());
        assert_eq!(s.stats().dropped_by_reason.get("missing camera b"), Some(&1));
        // An explicit tolerance wins over both.
        let opts = SyncOptions { tolerance_ns: Some(9_000_000), ..SyncOptions::default() };
        let plan = plan_sync(&stamps, &opts);
        assert_eq!((plan.tolerance_ns, plan.tolerance_source), (9_000_000, ToleranceSource::Option));
    }

    /// 20 Hz camera `slow` at k·50 ms, 30 Hz camera `fast` at 2 ms + j·33.333 ms, one second.
    fn thirty_and_twenty() -> Vec<(usize, i64)> {
        let mut images: Vec<(usize, i64)> = (0..20i64).map(|k| (1, k * 50_000_000)).collect();
        images.extend((0..30i64).map(|j| (0, 2_000_000 + j * 100_000_000 / 3)));
        images
    }

    #[test]
    fn different_rates_anchor_on_the_slowest_and_pair_nearest() {
        let images = thirty_and_twenty();
        let cams = vec!["fast".to_string(), "slow".to_string()];
        let stamps: Vec<Vec<i64>> = (0..2).map(|c| images.iter().filter(|i| i.0 == c).map(|i| i.1).collect()).collect();
        let opts = SyncOptions::default();
        let plan = plan_sync(&stamps, &opts);
        // slow is the anchor; the tolerance is half its 50 ms interval.
        assert_eq!((plan.anchor, plan.tolerance_ns, plan.tolerance_source), (1, 25_000_000, ToleranceSource::Measured));
        assert_eq!(plan.frame_interval_ns, vec![Some(33_333_333), Some(50_000_000)]);
        let mut s = Syncer::with_plan(cams.clone(), &plan, false, vec![], &opts);
        let out = run_all(&mut s, &images);
        // Hand-computed, per 100 ms: slow 0 ms pairs fast 2 ms (2 ms away); slow 50 ms pairs
        // fast 35.33 ms (14.67 ms; 68.67 ms is 18.67 ms away); fast 68.67 ms is left unpaired
        // (more than 25 ms from slow 100 ms, which takes fast 102 ms). So 20 sets: slow k=2m
        // with fast j=3m, slow k=2m+1 with fast j=3m+1; 10 fast images unpaired.
        assert_eq!(out.len(), 20);
        for (k, fs) in out.iter().enumerate() {
            let k = k as i64;
            let j = 3 * (k / 2) + k % 2;
            assert_eq!(fs.time_ns, k * 50_000_000);
            assert_eq!(fs.views[0].camera, "fast");
            assert_eq!(fs.views[0].stamp_ns, 2_000_000 + j * 100_000_000 / 3, "set {k}");
            assert_eq!(fs.views[1].stamp_ns, k * 50_000_000);
        }
        let st = s.stats();
        assert_eq!(st.anchor, "slow");
        assert_eq!(st.complete_sets, 20);
        assert_eq!(st.dropped_sets, 0);
        assert_eq!(st.unpaired, BTreeMap::from([("fast".to_string(), 10)]));
        // With a 10 ms tolerance every odd slow frame (14.67 ms from its nearest fast frame)
        // misses the fast camera.
        let opts = SyncOptions { tolerance_ns: Some(10_000_000), ..SyncOptions::default() };
        let plan = plan_sync(&stamps, &opts);
        let mut s = Syncer::with_plan(cams, &plan, false, vec![], &opts);
        let out = run_all(&mut s, &images);
        assert_eq!(out.len(), 10);
        assert_eq!(s.stats().dropped_by_reason, BTreeMap::from([("missing camera fast".to_string(), 10)]));
        assert_eq!(s.stats().unpaired.get("fast"), Some(&20));
    }

    #[test]
    fn an_image_goes_to_the_anchor_it_is_nearest_to() {
        // Anchors at 0 and 40, tolerance 25; b's only image at 22 is nearer to 40.
        let plan = SyncPlan {
            anchor: 0,
            tolerance_ns: 25,
            tolerance_source: ToleranceSource::Option,
            frame_interval_ns: vec![None, None],
        };
        let opts = SyncOptions { reorder_window_ns: 0, ..SyncOptions::default() };
        let mut s = Syncer::with_plan(vec!["a".into(), "b".into()], &plan, false, vec![], &opts);
        let out = run_all(&mut s, &[(0, 0), (0, 40), (1, 22)]);
        assert_eq!(out.len(), 1);
        assert_eq!((out[0].time_ns, out[0].views[1].stamp_ns), (40, 22));
        assert_eq!(s.stats().dropped_by_reason.get("missing camera b"), Some(&1));
    }

    #[test]
    fn equal_rates_with_jitter_anchor_on_the_first_camera() {
        // b's median interval is 2 % longer than a's: the same rate, so a (first) anchors.
        let a: Vec<i64> = (0..10).map(|k| k * 100).collect();
        let b: Vec<i64> = (0..10).map(|k| k * 102).collect();
        let plan = plan_sync(&[a, b], &SyncOptions::default());
        assert_eq!((plan.anchor, plan.tolerance_ns), (0, 50));
        let plan = plan_sync(&[vec![0, 100, 200], vec![0, 150, 300]], &SyncOptions::default());
        assert_eq!((plan.anchor, plan.tolerance_ns), (1, 75));
    }
}
