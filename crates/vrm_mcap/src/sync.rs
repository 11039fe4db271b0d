//! Frame sync: groups camera images into frame sets by header stamp, attaches the nearest
//! joint state and tracked points, drops incomplete sets and counts them by reason.
//!
//! [`Syncer`] is the streaming core, fed in (roughly) time order, with a bounded buffer per
//! stream. A set is decided for the earliest buffered image stamp `t0` once every camera has
//! delivered a stamp past `t0 + 2·tolerance + reorder_window` (or a camera buffer is full, or
//! the input ended; joint states and tracked points are not waited for, so a stream on another
//! clock cannot stall or rush the sync):
//! each camera contributes its earliest image with stamp ≤ `t0 + tolerance`; a camera with
//! none makes the set incomplete (`missing camera <name>`). The set's time is the first
//! camera's stamp; the nearest joint state within the tolerance is attached (else
//! `no joint state`), and per camera the nearest tracked points within the tolerance (else
//! `no tracked points for camera <name>`), when the recording has them. Images that arrive
//! after their instant was decided are counted as late and dropped. A camera at a higher
//! rate than the others produces sets missing the other cameras, counted as such.

use std::collections::{BTreeMap, VecDeque};

use serde::Serialize;
use vrm_core::{FrameSet, JointState, RgbImage, TrackedPoint, View};

/// Options of frame sync.
#[derive(Clone, Debug)]
pub struct SyncOptions {
    /// Camera image topics, in view order; `None` = every image topic, in topic-name order.
    pub cameras: Option<Vec<String>>,
    /// Grouping tolerance, ns; `None` = half the median frame interval of the first camera.
    pub tolerance_ns: Option<i64>,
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
            joint_topic: None,
            require_joints: true,
            require_tracked_points: true,
            max_buffer: 64,
            reorder_window_ns: 100_000_000,
            decode_batch: 64,
        }
    }
}

/// Counts of the sync.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct SyncStats {
    /// Camera names, in view order.
    pub cameras: Vec<String>,
    /// Tolerance used, ns.
    pub tolerance_ns: i64,
    /// Frame sets emitted.
    pub complete_sets: u64,
    /// Incomplete sets dropped.
    pub dropped_sets: u64,
    /// Dropped sets by reason (a set missing two cameras counts under both).
    pub dropped_by_reason: BTreeMap<String, u64>,
    /// Images received per camera.
    pub images: BTreeMap<String, u64>,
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
    let mut s = stamps.to_vec();
    s.sort_unstable();
    let mut d: Vec<i64> = s.windows(2).map(|w| w[1].saturating_sub(w[0])).filter(|&d| d > 0).collect();
    if d.is_empty() {
        return 0;
    }
    let mid = d.len() / 2;
    let (_, m, _) = d.select_nth_unstable(mid);
    *m / 2
}

struct Img {
    stamp: i64,
    image: RgbImage,
}

/// The streaming sync core. See the [module docs](self).
pub struct Syncer {
    cameras: Vec<String>,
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
    /// A syncer for `cameras` (view order). `has_joints` / `has_points[c]` say whether the
    /// recording has those streams (then they are attached, and required per the options).
    #[must_use]
    pub fn new(
        cameras: Vec<String>,
        tolerance_ns: i64,
        has_joints: bool,
        has_points: Vec<bool>,
        options: &SyncOptions,
    ) -> Self {
        let n = cameras.len();
        let mut has_points = has_points;
        has_points.resize(n, false);
        Self {
            stats: SyncStats { cameras: cameras.clone(), tolerance_ns, ..SyncStats::default() },
            cameras,
            tol: tolerance_ns.max(0),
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
    }

    fn run(&mut self, ended: bool, out: &mut VecDeque<FrameSet>) {
        loop {
            let Some(t0) = self.queues.iter().filter_map(|q| q.front().map(|i| i.stamp)).min() else {
                return;
            };
            let full = self.queues.iter().any(|q| q.len() >= self.max_buffer);
            let horizon = t0.saturating_add(self.tol.saturating_mul(2)).saturating_add(self.window);
            let passed = self.latest.iter().all(|&l| l >= horizon);
            if !(ended || full || passed) {
                return;
            }
            self.decide(t0, out);
        }
    }

    fn drop_set(&mut self, reasons: Vec<String>) {
        self.stats.dropped_sets += 1;
        for r in reasons {
            *self.stats.dropped_by_reason.entry(r).or_insert(0) += 1;
        }
    }

    fn decide(&mut self, t0: i64, out: &mut VecDeque<FrameSet>) {
        self.decided = Some(t0);
        let limit = t0.saturating_add(self.tol);
        let picked: Vec<Option<Img>> = self
            .queues
            .iter_mut()
            .map(|q| if q.front().is_some_and(|i| i.stamp <= limit) { q.pop_front() } else { None })
            .collect();
        let prune = t0.saturating_sub(self.tol);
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
        let time_ns = views.first().map_or(t0, |v| v.stamp);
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
}
