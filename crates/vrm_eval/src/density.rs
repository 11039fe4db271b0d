//! `vrm eval density`: the paper's Fig. "Empirical analysis of metrics and local
//! planners": the fraction of unsafe edges left against the number of samples, per
//! metric without a local planner (its panel a) and per local planner under each metric
//! (its panel b is ST-H), averaged over seeds: every run ([`runs_csv`]) and the means that
//! are plotted ([`means_csv`], [`points`]).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::time::Instant;

use vrm_core::features::Metric;
use vrm_pipeline::{elapsed_ms, SweepSettings};
use vrm_sim::{Scenario, Simulator};

use crate::edges::{check_planners, tally, GraphTally};
use crate::error::ensure;
use crate::{EvalError, Progress};

/// What [`run`] measures.
#[derive(Clone, Debug)]
pub struct Options {
    /// The scenario.
    pub scenario: Scenario,
    /// Roadmap sizes (simulated frame sets).
    pub samples: Vec<usize>,
    /// Seeds per size: `seed`, `seed + 1`, ...; the plotted value is their mean.
    pub seeds: u64,
    /// The first seed.
    pub seed: u64,
    /// Neighbours per node.
    pub k: usize,
    /// The metrics.
    pub metrics: Vec<Metric>,
    /// The local planners, of [`planner_names`](crate::edges::planner_names).
    pub local_planners: Vec<String>,
    /// The local planners' sweep.
    pub sweep: SweepSettings,
}

/// The mean over seeds of one (metric, local planner, samples).
#[derive(Debug, serde::Serialize)]
pub struct Mean {
    /// The metric.
    pub metric: String,
    /// The local planner.
    pub local_planner: String,
    /// Roadmap nodes.
    pub samples: usize,
    /// Seeds averaged.
    pub seeds: u64,
    /// Mean over seeds of the percentage of passed edges that are unsafe.
    pub unsafe_pct: f64,
    /// Smallest over seeds.
    pub min_pct: f64,
    /// Largest over seeds.
    pub max_pct: f64,
}

/// Every run and the means over seeds.
#[derive(Debug, serde::Serialize)]
pub struct Report {
    /// The scenario's name.
    pub scenario: String,
    /// Neighbours per node.
    pub k: usize,
    /// Per metric, local planner and size, the mean over seeds.
    pub means: Vec<Mean>,
    /// Every roadmap.
    pub runs: Vec<GraphTally>,
    /// Time of every run, milliseconds.
    pub total_ms: f64,
}

/// Measures every size, seed and metric (see the [module docs](self)).
pub fn run(args: &Options, progress: &dyn Progress) -> Result<Report, EvalError> {
    ensure(args.k > 0, "k", "must be at least 1")?;
    ensure(args.seeds > 0, "seeds", "must be at least 1")?;
    ensure(args.samples.iter().all(|&n| n >= 2), "samples", "every size must be at least 2")?;
    ensure(!args.samples.is_empty() && !args.metrics.is_empty(), "samples", "sizes and metrics must not be empty")?;
    check_planners(&args.local_planners)?;
    let started = Instant::now();
    let sim = Simulator::new(args.scenario.clone())?;
    if sim.obstacles().is_empty() {
        return Err(EvalError::NoObstacles { scenario: sim.scenario().name.clone() });
    }
    let mut sizes = args.samples.clone();
    sizes.sort_unstable();
    sizes.dedup();
    let mut runs = Vec::new();
    for &n in &sizes {
        for s in 0..args.seeds {
            for &metric in &args.metrics {
                let seed = args.seed + s;
                runs.push(tally(progress, &sim, n, seed, metric, args.k, &args.local_planners, args.sweep)?);
            }
        }
    }
    let means = means(&runs, args.seeds);
    Ok(Report { scenario: sim.scenario().name.clone(), k: args.k, means, runs, total_ms: elapsed_ms(started) })
}

fn means(runs: &[GraphTally], seeds: u64) -> Vec<Mean> {
    let mut groups: BTreeMap<(String, String, usize), Vec<f64>> = BTreeMap::new();
    for g in runs {
        for p in &g.planners {
            groups
                .entry((g.metric.clone(), p.local_planner.clone(), g.nodes))
                .or_default()
                .push(100.0 * p.unsafe_fraction);
        }
    }
    groups
        .into_iter()
        .map(|((metric, local_planner, samples), v)| Mean {
            metric,
            local_planner,
            samples,
            seeds,
            unsafe_pct: v.iter().sum::<f64>() / v.len() as f64,
            min_pct: v.iter().copied().fold(f64::INFINITY, f64::min),
            max_pct: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        })
        .collect()
}

/// The curve of `metric` and `planner`: `(samples, unsafe %)`, by size.
pub fn points(means: &[Mean], metric: &str, planner: &str) -> Vec<(f64, f64)> {
    means
        .iter()
        .filter(|m| m.metric == metric && m.local_planner == planner)
        .map(|m| (m.samples as f64, m.unsafe_pct))
        .collect()
}

/// Every run as CSV (no timings: the same seed gives the same file).
pub fn runs_csv(runs: &[GraphTally]) -> String {
    let mut s = String::from(
        "metric,local_planner,samples,seed,unsafe_pct,passed,unsafe_passed,candidate_edges,unsafe_candidates\n",
    );
    for g in runs {
        for p in &g.planners {
            let _ = writeln!(
                s,
                "{},{},{},{},{:.4},{},{},{},{}",
                g.metric,
                p.local_planner,
                g.nodes,
                g.seed,
                100.0 * p.unsafe_fraction,
                p.passed,
                p.unsafe_passed,
                g.candidate_edges,
                g.unsafe_candidates
            );
        }
    }
    s
}

/// The means as CSV.
pub fn means_csv(means: &[Mean]) -> String {
    let mut s = String::from("metric,local_planner,samples,seeds,unsafe_pct,min_pct,max_pct\n");
    for m in means {
        let _ = writeln!(
            s,
            "{},{},{},{},{:.4},{:.4},{:.4}",
            m.metric, m.local_planner, m.samples, m.seeds, m.unsafe_pct, m.min_pct, m.max_pct
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::edges::PlannerTally;

    fn run(metric: &str, nodes: usize, seed: u64, unsafe_fraction: f64) -> GraphTally {
        GraphTally {
            metric: metric.into(),
            nodes,
            seed,
            edges: 100,
            colliding_nodes: 0,
            missed_collisions: 0,
            candidate_edges: 100,
            unsafe_candidates: 10,
            planners: vec![PlannerTally {
                local_planner: "none".into(),
                passed: 100,
                unsafe_passed: (unsafe_fraction * 100.0) as usize,
                safe_rejected: 0,
                unsafe_fraction,
                unsafe_of_candidates: unsafe_fraction,
                judge_ms: 0.0,
            }],
            timings_ms: BTreeMap::new(),
        }
    }

    #[test]
    fn means_average_the_seeds_of_each_metric_and_size() {
        let runs = [
            run("img-l2", 1000, 1, 0.10),
            run("img-l2", 1000, 2, 0.20),
            run("img-l2", 2000, 1, 0.05),
            run("joint", 1000, 1, 0.01),
        ];
        let means = means(&runs, 2);
        assert_eq!(means.len(), 3);
        let m = &means[0];
        assert_eq!((m.metric.as_str(), m.local_planner.as_str(), m.samples, m.seeds), ("img-l2", "none", 1000, 2));
        assert!(
            (m.unsafe_pct - 15.0).abs() < 1e-9 && (m.min_pct - 10.0).abs() < 1e-9 && (m.max_pct - 20.0).abs() < 1e-9
        );
        assert_eq!(points(&means, "img-l2", "none"), [(1000.0, m.unsafe_pct), (2000.0, means[1].unsafe_pct)]);
        assert!(points(&means, "img-l2", "lts").is_empty());
        let csv = means_csv(&means);
        assert_eq!(csv.lines().nth(1), Some("img-l2,none,1000,2,15.0000,10.0000,20.0000"));
        assert_eq!(runs_csv(&runs).lines().nth(2), Some("img-l2,none,1000,2,20.0000,100,20,100,10"));
    }
}
