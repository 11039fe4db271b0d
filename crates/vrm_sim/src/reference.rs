//! A reference planner on the true geometry, for judging plans made from images.
//!
//! [`JointGrid`] lays a regular grid over the joint space (wrapping for continuous
//! joints), marks each cell free when the robot at its centre is collision free (and,
//! for the CRS A465, above the floor, where no recorded pose ever is), joins
//! neighbouring free cells when the pose half-way between their centres is free too,
//! and labels the connected components. Two configurations can be joined by a
//! collision-free motion (at the grid's resolution) when they enter the same component:
//! each is joined to a free cell centre around it by the gold-standard edge check.
//! This is resolution-complete: it answers "is there a path?" for the evaluation's
//! denominator, not a path to follow.

use rayon::prelude::*;

use crate::robot::JointKind;
use crate::{SimError, Simulator};

/// Most cells a grid may have.
pub const MAX_CELLS: usize = 50_000_000;

const BLOCKED: u32 = u32::MAX;

/// A joint-space grid with its free cells labelled by connected component.
#[derive(Debug)]
pub struct JointGrid<'a> {
    sim: &'a Simulator,
    dims: Vec<usize>,
    lo: Vec<f64>,
    step: Vec<f64>,
    wrap: Vec<bool>,
    /// Component of each cell, [`BLOCKED`] for colliding cells.
    label: Vec<u32>,
    resolution: f64,
    components: usize,
}

impl<'a> JointGrid<'a> {
    /// A grid over `sim`'s joints with cells at most `resolution` wide (radians; metres
    /// for prismatic joints). Fails when `resolution` is not positive or the grid would
    /// have more than [`MAX_CELLS`] cells.
    pub fn new(sim: &'a Simulator, resolution: f64) -> Result<Self, SimError> {
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(SimError::Invalid {
                origin: sim.scenario().name.clone(),
                field: "reference grid resolution".into(),
                message: format!("{resolution} is not a positive number"),
            });
        }
        let (mut dims, mut lo, mut step, mut wrap) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for j in sim.joints() {
            let (a, b) = j.kind.range();
            let cells = if b > a { ((b - a) / resolution).ceil().max(1.0) as usize } else { 1 };
            dims.push(cells);
            lo.push(a);
            step.push(if b > a { (b - a) / cells as f64 } else { 0.0 });
            wrap.push(matches!(j.kind, JointKind::Continuous));
        }
        let total = dims.iter().try_fold(1usize, |acc, &d| acc.checked_mul(d));
        let total = match total {
            Some(t) if t <= MAX_CELLS => t,
            _ => {
                return Err(SimError::Invalid {
                    origin: sim.scenario().name.clone(),
                    field: "reference grid resolution".into(),
                    message: format!(
                        "{:.2} degrees gives more than {MAX_CELLS} cells over {} joints",
                        resolution.to_degrees(),
                        dims.len()
                    ),
                })
            }
        };
        let mut grid = Self { sim, dims, lo, step, wrap, label: Vec::new(), resolution, components: 0 };
        let free: Vec<bool> = (0..total).into_par_iter().map(|i| grid.pose_is_valid(&grid.centre(i))).collect();
        // For each free cell, which of its "+1" neighbours it joins (bit d).
        let joins: Vec<u32> = (0..total)
            .into_par_iter()
            .map(|i| {
                if !free[i] {
                    return 0;
                }
                let c = grid.centre(i);
                (0..grid.dims.len()).fold(0u32, |bits, d| match grid.step_up(i, d) {
                    Some(j) if free[j] && grid.pose_is_valid(&sim.interpolate(&c, &grid.centre(j), 0.5)) => {
                        bits | (1 << d)
                    }
                    _ => bits,
                })
            })
            .collect();
        let mut sets = vrm_core::union_find::UnionFind::new(total);
        for (i, &bits) in joins.iter().enumerate() {
            for d in 0..grid.dims.len() {
                if bits & (1 << d) != 0 {
                    if let Some(j) = grid.step_up(i, d) {
                        sets.union(i, j);
                    }
                }
            }
        }
        let mut label = vec![BLOCKED; total];
        let mut root_label = vec![BLOCKED; total];
        for i in 0..total {
            if free[i] {
                let r = sets.find(i);
                if root_label[r] == BLOCKED {
                    root_label[r] = grid.components as u32;
                    grid.components += 1;
                }
                label[i] = root_label[r];
            }
        }
        grid.label = label;
        Ok(grid)
    }

    /// Cells of the grid.
    #[must_use]
    pub fn cells(&self) -> usize {
        self.label.len()
    }

    /// Cells whose centre is a valid free pose.
    #[must_use]
    pub fn free_cells(&self) -> usize {
        self.label.iter().filter(|&&l| l != BLOCKED).count()
    }

    /// Connected components of the free cells.
    #[must_use]
    pub fn components(&self) -> usize {
        self.components
    }

    /// Cells per joint.
    #[must_use]
    pub fn dims(&self) -> &[usize] {
        &self.dims
    }

    /// True when a collision-free motion joins `a` and `b` at the grid's resolution:
    /// both free, each joined by a safe gold-standard edge to a free cell centre around
    /// it, and those cells in one component.
    #[must_use]
    pub fn connected(&self, a: &[f64], b: &[f64]) -> bool {
        match (self.component_of(a), self.component_of(b)) {
            (Some(x), Some(y)) => x == y,
            _ => false,
        }
    }

    /// The component `q` enters: the nearest free cell centre among the cell holding
    /// `q` and its neighbours whose edge from `q` is safe; `None` when `q` collides or
    /// no such cell exists.
    #[must_use]
    pub fn component_of(&self, q: &[f64]) -> Option<u32> {
        if q.len() != self.dims.len() || !self.pose_is_valid(q) {
            return None;
        }
        let home: Vec<i64> = (0..self.dims.len())
            .map(|d| if self.step[d] > 0.0 { ((q[d] - self.lo[d]) / self.step[d]).floor() as i64 } else { 0 })
            .collect();
        let mut candidates: Vec<(f64, usize)> = Vec::new();
        let around = 3usize.pow(self.dims.len() as u32);
        for code in 0..around {
            let mut rest = code;
            let mut coords = Vec::with_capacity(self.dims.len());
            for (d, &h) in home.iter().enumerate() {
                let offset = (rest % 3) as i64 - 1;
                rest /= 3;
                match self.wrap_coord(d, h + offset) {
                    Some(c) => coords.push(c),
                    None => break,
                }
            }
            if coords.len() != self.dims.len() {
                continue;
            }
            let i = self.index(&coords);
            if self.label[i] == BLOCKED {
                continue;
            }
            let c = self.centre(i);
            let travel: f64 =
                self.sim.joints().iter().zip(q.iter().zip(&c)).map(|(j, (&x, &y))| j.kind.travel(x, y).powi(2)).sum();
            candidates.push((travel, i));
        }
        candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        candidates
            .into_iter()
            .find(|&(_, i)| self.sim.edge_is_safe(q, &self.centre(i), self.resolution / 4.0))
            .map(|(_, i)| self.label[i])
    }

    fn pose_is_valid(&self, q: &[f64]) -> bool {
        !self.sim.collides(q) && self.sim.robot().above_floor(q)
    }

    fn wrap_coord(&self, d: usize, c: i64) -> Option<usize> {
        let n = self.dims[d] as i64;
        if self.wrap[d] {
            Some(c.rem_euclid(n) as usize)
        } else if (0..n).contains(&c) {
            Some(c as usize)
        } else {
            None
        }
    }

    fn index(&self, coords: &[usize]) -> usize {
        coords.iter().zip(&self.dims).rev().fold(0, |acc, (&c, &n)| acc * n + c)
    }

    fn coords(&self, mut i: usize) -> Vec<usize> {
        self.dims
            .iter()
            .map(|&n| {
                let c = i % n;
                i /= n;
                c
            })
            .collect()
    }

    fn centre(&self, i: usize) -> Vec<f64> {
        self.coords(i).iter().enumerate().map(|(d, &c)| self.lo[d] + (c as f64 + 0.5) * self.step[d]).collect()
    }

    /// The neighbour one cell up along joint `d` (wrapping for continuous joints).
    fn step_up(&self, i: usize, d: usize) -> Option<usize> {
        if self.dims[d] < 2 {
            return None;
        }
        let mut coords = self.coords(i);
        let next = self.wrap_coord(d, coords[d] as i64 + 1)?;
        coords[d] = next;
        Some(self.index(&coords))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scenario;

    /// planar2 with one wall that cuts the elbow's circle: hand-checkable connectivity.
    fn walled() -> Simulator {
        let mut text = Scenario::builtin("planar2").unwrap().toml_text().to_string();
        // Drop the built-in obstacles and add a thin wall across the +x axis far out.
        if let Some(at) = text.find("[[obstacles]]") {
            text.truncate(at);
        }
        text.push_str(
            "\n[[obstacles]]\nkind = \"polygon\"\nvertices = [[0.30, -0.02], [2.0, -0.02], [2.0, 0.02], [0.30, 0.02]]\ncolor = [240, 200, 20]\n",
        );
        Simulator::new(Scenario::from_toml_str(&text, "walled").unwrap()).unwrap()
    }

    #[test]
    fn empty_scene_is_one_component_and_everything_connects() {
        let mut text = Scenario::builtin("planar2").unwrap().toml_text().to_string();
        if let Some(at) = text.find("[[obstacles]]") {
            text.truncate(at);
        }
        let sim = Simulator::new(Scenario::from_toml_str(&text, "empty").unwrap()).unwrap();
        let grid = JointGrid::new(&sim, 6f64.to_radians()).unwrap();
        assert_eq!(grid.dims(), [60, 60]);
        assert_eq!(grid.free_cells(), grid.cells());
        assert_eq!(grid.components(), 1);
        assert!(grid.connected(&[0.1, 0.2], &[-3.0, 2.9]));
    }

    #[test]
    fn one_wall_leaves_the_long_way_round() {
        // The wall covers x in [0.30, 2.0] at y = 0. planar2's upper arm has some
        // length l1 and the whole arm reaches past 0.30 when stretched: the shoulder
        // cannot sweep through angle 0 with the elbow straight, but it can fold the
        // forearm back when l1 < 0.30. Ground truth: check with the simulator directly.
        let sim = walled();
        let grid = JointGrid::new(&sim, 2f64.to_radians()).unwrap();
        assert!(grid.free_cells() < grid.cells());
        // Straight arm just above and just below the wall: both free.
        let above = [0.3, 0.0];
        let below = [-0.3, 0.0];
        assert!(!sim.collides(&above) && !sim.collides(&below));
        // Going the short way through the wall collides; the long way round is free
        // for the straight arm only if nothing else blocks: the grid must agree with a
        // direct sweep of the shoulder the long way round.
        assert!(!sim.edge_is_safe(&above, &below, 1f64.to_radians()));
        let long_way_free = (0..=360)
            .map(|s| 0.3 + (2.0 * std::f64::consts::PI - 0.6) * f64::from(s) / 360.0)
            .all(|a| !sim.collides(&[a, 0.0]));
        assert!(long_way_free, "the straight arm can turn the long way round");
        assert!(grid.connected(&above, &below));
        // A pose inside the wall is in no component.
        assert!(grid.component_of(&[0.0, 0.0]).is_none());
    }

    #[test]
    fn two_walls_split_the_torus_into_upper_and_lower_halves() {
        // Walls along +x and -x beyond 0.30 m: the upper arm (0.45 m) meets one of them
        // whenever the shoulder is at 0 or pi, whatever the elbow, so the shoulder stays
        // in (0, pi) or in (pi, 2 pi): two components.
        let mut text = Scenario::builtin("planar2").unwrap().toml_text().to_string();
        if let Some(at) = text.find("[[obstacles]]") {
            text.truncate(at);
        }
        for x in [[0.30, 2.0], [-2.0, -0.30]] {
            text.push_str(&format!(
                "\n[[obstacles]]\nkind = \"polygon\"\nvertices = [[{a}, -0.02], [{b}, -0.02], [{b}, 0.02], [{a}, 0.02]]\ncolor = [240, 200, 20]\n",
                a = x[0],
                b = x[1]
            ));
        }
        let sim = Simulator::new(Scenario::from_toml_str(&text, "two walls").unwrap()).unwrap();
        for j2 in [-3.0, -1.0, 0.0, 1.0, 3.0] {
            assert!(sim.collides(&[0.0, j2]) && sim.collides(&[std::f64::consts::PI, j2]));
        }
        let grid = JointGrid::new(&sim, 2f64.to_radians()).unwrap();
        let up = [std::f64::consts::FRAC_PI_2, 0.0];
        let down = [-std::f64::consts::FRAC_PI_2, 0.0];
        let up_folded = [std::f64::consts::FRAC_PI_2 + 0.4, 2.0];
        assert!(!sim.collides(&up) && !sim.collides(&down) && !sim.collides(&up_folded));
        assert!(!grid.connected(&up, &down));
        assert!(grid.connected(&up, &up_folded));
        assert_eq!(grid.components(), 2);
    }

    #[test]
    fn too_fine_a_grid_is_an_error() {
        let sim = Simulator::builtin("planar3").unwrap();
        assert!(JointGrid::new(&sim, 0.01f64.to_radians()).is_err());
        assert!(JointGrid::new(&sim, 0.0).is_err());
    }
}
