//! The Visual Roadmap measured against the simulator's ground truth: the paper's
//! experiments, and the ones that judge this implementation, as a library that `vrm eval`
//! and `vrm bench` print and that a notebook, a test or a service can call.
//!
//! - [`source`]: the simulator as a pipeline source ([`SimSource`]) and roadmaps, backgrounds
//!   and obstacle scenes made in memory by the same flow as `vrm simulate` + `vrm build`,
//!   each camera's images through the codec a recording would have ([`Codec`]).
//! - [`gold`]: the gold standard (joint-space interpolation at 1° on the true geometry) as a
//!   local planner ([`Gold`]), and free poses drawn for queries.
//! - [`plan`]: plans between random start and goal images, judged by a joint-space
//!   reference planner and the gold standard ([`plan::evaluate`], [`plan::Report`]).
//! - [`edges`]: every edge between free nodes judged by each local planner and the gold
//!   standard ([`edges::tally`]); [`table3`] (the paper's Table III) and [`density`] (its
//!   samples figure) are made of it.
//! - [`torus`]: the 2-link arm's torus (the paper's Fig. 1): graph against torus geodesics.
//! - [`masks`]: the preprocessing's masks against the true ones; [`ompl`]: OMPL's benchmark
//!   log.
//!
//! Reports are plain structs that serialize with serde; nothing here prints or writes
//! files (the CLI does). Progress goes to a [`Progress`] ([`Silent`] shows none).
//!
//! ```
//! use vrm_core::features::Metric;
//! use vrm_eval::{edges, Silent};
//! use vrm_pipeline::SweepSettings;
//! use vrm_sim::{Scenario, Simulator};
//!
//! # fn main() -> Result<(), vrm_eval::EvalError> {
//! // Every edge of a small planar 3-link roadmap between free nodes, judged by LTS and by
//! // the gold standard itself, which leaves no unsafe edge by definition.
//! let sim = Simulator::new(Scenario::builtin("planar3")?)?;
//! let planners = ["lts".to_string(), "gold".to_string()];
//! let tally = edges::tally(&Silent, &sim, 150, 1, Metric::RpL2, 6, &planners, SweepSettings::default())?;
//! assert_eq!(tally.nodes, 150);
//! let gold = tally.planner("gold").unwrap();
//! assert_eq!(gold.unsafe_passed, 0);
//! assert_eq!(gold.passed + gold.safe_rejected, tally.candidate_edges - tally.unsafe_candidates);
//! # Ok(())
//! # }
//! ```

pub mod density;
pub mod edges;
mod error;
pub mod gold;
pub mod masks;
pub mod ompl;
pub mod plan;
mod progress;
pub mod source;
pub mod table3;
pub mod torus;

pub use error::EvalError;
pub use gold::{Gold, GOLD_STEP};
pub use progress::{Progress, Silent, Task};
pub use source::{Codec, SimSource};
