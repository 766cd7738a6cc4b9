//! The safety-constrained refinement (issue 20): when the checks refuse a
//! trajectory of the plan, the cross-entropy method searches forces near the
//! policy's own (its forcing term plus a smooth residual of radial basis
//! functions in time), scoring each candidate by the planning preset's reward
//! with every safety check as a constraint: a candidate that fails any check
//! ranks below every one that passes, failing ones by how far they fail.

use super::safety::{self, Verdict};
use super::trajectory::{Refined, Trajectory};
use crate::geom::retime::Limits;
use crate::geom::scene::StackScene;
use crate::rl::config::Preset;
use crate::rl::optimise::{self, OptimiseConfig};
use crate::rl::task;
use serde::{Deserialize, Serialize};
use std::cell::Cell;

/// The search's size: a budget of rollouts, not of seconds, so that a plan
/// repeats itself exactly.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RefineConfig {
    /// Basis functions per axis of the residual.
    pub basis: usize,
    pub population: usize,
    pub elites: usize,
    /// Most iterations.
    pub iterations: usize,
    /// Iterations on after the first candidate that passes every check.
    pub polish: usize,
    /// The residual's first standard deviation, as a share of the action limit.
    pub spread: f64,
    pub seed: u64,
}

impl Default for RefineConfig {
    fn default() -> RefineConfig {
        RefineConfig {
            basis: 8,
            population: 32,
            elites: 6,
            iterations: 40,
            polish: 4,
            spread: 0.4,
            seed: 0,
        }
    }
}

/// Every passing candidate scores above this; failing ones below, by their violation.
const PASS_FLOOR: f64 = -1e3;

/// Refines `t` (which the checks refused, for `refusal`) from the forces
/// `seed` (the policy's own; zeros: the optimiser alone). Returns the best
/// candidate that passes every check as it will be executed, with its verdict,
/// or the closest candidate's refusal.
pub fn refine(
    t: &Trajectory,
    refusal: &str,
    seed: &[[f64; 3]],
    preset: &Preset,
    scene: &StackScene,
    limits: &Limits,
    cfg: &RefineConfig,
) -> Result<(Trajectory, Verdict), String> {
    // After a via point the gripper holds the cube on the way to the column.
    let carried = t.to_stack.then(|| scene.cube(t.cube).edge);
    let canonical = t.canonical(preset);
    let basis = optimise::Basis::new(cfg.basis, preset.dmp.steps);
    let forces = |w: &[f64], k: usize| -> [f64; 3] {
        let residual = basis.force(w, k);
        let base = seed.get(k).copied().unwrap_or([0.0; 3]);
        std::array::from_fn(|i| base[i] + residual[i])
    };
    let follow = |w: &[f64]| -> Trajectory {
        let mut k = 0;
        let episode = task::rollout(preset, canonical, |_| {
            k += 1;
            forces(w, k - 1)
        });
        t.along(&episode)
    };
    let score = |w: &[f64]| {
        let candidate = follow(w);
        let v = safety::check(&candidate, scene, carried, limits);
        match v.refused {
            None => candidate.l_ar,
            Some(_) => PASS_FLOOR - v.violation.min(1e6),
        }
    };
    let passed = Cell::new(0);
    let search = optimise::cem(
        3 * cfg.basis,
        cfg.spread * preset.dmp.action_limit,
        &OptimiseConfig {
            basis: cfg.basis,
            population: cfg.population,
            elites: cfg.elites,
            iterations: cfg.iterations,
            seed: cfg.seed,
        },
        score,
        |best| {
            if best > PASS_FLOOR {
                passed.set(passed.get() + 1);
            }
            passed.get() > cfg.polish
        },
    );
    let mut best = follow(&search.best);
    let verdict = safety::check(&best, scene, carried, limits);
    if let Some(why) = verdict.refused {
        return Err(why);
    }
    let change = (0..best.positions.len().max(t.positions.len()))
        .map(|k| {
            let at = |p: &[[f64; 3]]| p[k.min(p.len() - 1)];
            crate::geom::distance(at(&best.positions), at(&t.positions))
        })
        .fold(0.0, f64::max);
    best.refined = Some(Refined {
        policy_positions: t.positions.clone(),
        policy_refusal: refusal.to_string(),
        change,
        rollouts: search.rollouts,
        forces: (0..preset.dmp.steps)
            .map(|k| forces(&search.best, k))
            .collect(),
    });
    Ok((best, verdict))
}
