//! `ibcdmp bench --stack`: planning a stacking scene on one core, refinement
//! included (issue 20's budget: median under 1 s, 95th percentile under 3 s),
//! with the shipped stacking policy, on generated scenes no trial uses.

use super::emit;
use anyhow::Result;
use ibc_dmp::geom::scene::StackScene;
use ibc_dmp::rl::policy::Shipped;
use ibc_dmp::stack::{self, trials::NOISE, Planner, Settings};
use ibc_dmp::util::stats::percentile;
use serde::Serialize;
use std::time::Instant;

#[derive(Serialize)]
struct StackReport {
    policy: &'static str,
    planner: &'static str,
    scenes: usize,
    /// Scenes of `StackScene::generate(SEED + k)`.
    seed: u64,
    /// Wall time of `stack::prepare` (plan, checks, refinement, retiming), s.
    plan_s: f64,
    plan_s_p10: f64,
    plan_s_p90: f64,
    plan_s_p95: f64,
    plan_s_max: f64,
    /// Trajectories the refinement replaced, and scenes still refused.
    refined: usize,
    refused: usize,
}

/// Scenes planned, from a seed that neither the trials (5000...) nor the
/// stacking policy's validation (7000...) use.
const SCENES: usize = 50;
const SEED: u64 = 9000;

pub fn run(json: bool) -> Result<()> {
    let shipped = Shipped::STACKING;
    let policy = shipped.load();
    let settings = Settings {
        planner: Planner::Refine,
        ..Settings::default()
    };
    let mut times = Vec::with_capacity(SCENES);
    let (mut refined, mut refused) = (0, 0);
    for k in 0..SCENES as u64 {
        let scene = StackScene::generate(SEED + k, NOISE);
        let t = Instant::now();
        let checked = std::hint::black_box(stack::prepare(&scene, &policy, &settings));
        times.push(t.elapsed().as_secs_f64());
        refined += checked
            .plan
            .trajectories
            .iter()
            .filter(|t| t.refined.is_some())
            .count();
        refused += (checked.refused().count() > 0) as usize;
    }
    times.sort_by(f64::total_cmp);
    let report = StackReport {
        policy: shipped.name(),
        planner: settings.planner.name(),
        scenes: SCENES,
        seed: SEED,
        plan_s: percentile(&times, 0.5),
        plan_s_p10: percentile(&times, 0.1),
        plan_s_p90: percentile(&times, 0.9),
        plan_s_p95: percentile(&times, 0.95),
        plan_s_max: percentile(&times, 1.0),
        refined,
        refused,
    };
    if json {
        emit(&serde_json::to_string(&report)?);
    } else {
        emit(&format!(
            "planning a stacking scene ({} policy, planner {}, {} scenes, one core): median {:.3} s, p90 {:.3}, p95 {:.3}, max {:.3}; {} trajectories refined, {} scenes refused",
            report.policy, report.planner, report.scenes, report.plan_s, report.plan_s_p90,
            report.plan_s_p95, report.plan_s_max, report.refined, report.refused
        ));
    }
    Ok(())
}
