//! [`FnValidator`]: a local planner that lives outside `vrm_core`, as a closure.

use super::{check_node, MotionValidator};
use crate::plan::validity::ObstacleSet;
use crate::plan::PlanError;
use crate::roadmap::Roadmap;
use crate::BitMask;

/// A validator decided by a closure `(u, v) -> safe`, for local planners that live
/// outside `vrm_core` (e.g. the simulator's gold standard, which interpolates joint
/// angles and renders). It has no swept image.
pub struct FnValidator {
    name: String,
    f: Box<dyn Fn(usize, usize) -> bool + Send + Sync>,
}

impl std::fmt::Debug for FnValidator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FnValidator").field("name", &self.name).finish_non_exhaustive()
    }
}

impl FnValidator {
    /// A validator named `name` that calls `f(u, v)`: true = safe.
    pub fn new(name: impl Into<String>, f: impl Fn(usize, usize) -> bool + Send + Sync + 'static) -> Self {
        Self { name: name.into(), f: Box::new(f) }
    }
}

impl MotionValidator for FnValidator {
    fn name(&self) -> &str {
        &self.name
    }

    fn swept(&self, _roadmap: &Roadmap, _u: usize, _v: usize, _out: &mut [BitMask]) -> Result<(), PlanError> {
        Err(PlanError::NoSweptImage { validator: self.name.clone() })
    }

    fn is_safe(&self, roadmap: &Roadmap, _obstacles: &ObstacleSet, u: usize, v: usize) -> Result<bool, PlanError> {
        check_node(roadmap, u)?;
        check_node(roadmap, v)?;
        Ok((self.f)(u, v))
    }
}
