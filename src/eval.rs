//! Evaluation of a policy (section VI-F): test-domain episodes without noise,
//! and the fixed-goal case (section VI-E).

use crate::config::Preset;
use crate::policy::Policy;
use crate::task::{self, Episode, SceneError};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    pub episodes: usize,
    pub l_ar_mean: f64,
    pub l_ar_std: f64,
    /// R_c = N_c / N_t.
    pub collision_rate: f64,
    pub final_error_mean: f64,
    /// Per test episode.
    pub l_ar: Vec<f64>,
    pub collided: Vec<bool>,
    /// The fixed-goal test case.
    pub fixed: Episode,
}

/// Population mean and standard deviation.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (
        m,
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt(),
    )
}

/// Runs `episodes` test-domain episodes (scenes drawn from `seed`) and the fixed-goal case.
pub fn evaluate(
    policy: &Policy,
    preset: &Preset,
    episodes: usize,
    seed: u64,
) -> Result<EvalReport, SceneError> {
    evaluate_with_progress(policy, preset, episodes, seed, &mut |_| {})
}

/// `evaluate`, telling `progress` how many test episodes are done after each one.
pub fn evaluate_with_progress(
    policy: &Policy,
    preset: &Preset,
    episodes: usize,
    seed: u64,
    progress: &mut dyn FnMut(usize),
) -> Result<EvalReport, SceneError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(7);
    let mut l_ar = Vec::with_capacity(episodes);
    let mut collided = Vec::with_capacity(episodes);
    let mut errors = Vec::with_capacity(episodes);
    for _ in 0..episodes {
        let scene = task::sample_scene(&preset.task, &preset.task.test, &mut rng)?;
        let ep = task::rollout(preset, scene, policy.controller());
        l_ar.push(ep.l_ar);
        collided.push(ep.collided);
        errors.push(ep.final_error);
        progress(l_ar.len());
    }
    let (l_ar_mean, l_ar_std) = mean_std(&l_ar);
    Ok(EvalReport {
        episodes,
        l_ar_mean,
        l_ar_std,
        collision_rate: collided.iter().filter(|&&c| c).count() as f64 / episodes.max(1) as f64,
        final_error_mean: mean_std(&errors).0,
        l_ar,
        collided,
        fixed: task::rollout(preset, task::fixed_scene(&preset.task), policy.controller()),
    })
}
