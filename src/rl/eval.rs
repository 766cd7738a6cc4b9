//! Evaluation of a policy (section VI-F): test-domain episodes without noise,
//! and the fixed-goal case (section VI-E).

use crate::rl::config::Preset;
use crate::rl::optimise::{self, OptimiseConfig};
use crate::rl::paths::{self, PathMetrics};
use crate::rl::policy::Policy;
use crate::rl::task::{self, Episode, Scene, SceneError};
use crate::util::stats::mean_std;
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
    /// Path metrics per test episode, their means, and the fixed-goal path's
    /// (absent in reports written before they existed).
    #[serde(default)]
    pub paths: Vec<PathMetrics>,
    /// How far each test goal itself lies outside the region (m): the test domain
    /// reaches y = 0.59 m, past the region's 0.5 m.
    #[serde(default)]
    pub goal_outside: Vec<f64>,
    #[serde(default)]
    pub paths_mean: Option<PathMetrics>,
    #[serde(default)]
    pub fixed_path: Option<PathMetrics>,
    /// The optimiser's L-AR minus the policy's, on the first test scenes
    /// (`gap_scenes` of them), and on the fixed-goal case.
    #[serde(default)]
    pub optimality_gap: Option<Gap>,
}

/// How far a policy is from the optimiser's paths on the same scenes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Gap {
    pub scenes: usize,
    /// Mean of (optimiser's L-AR - policy's L-AR) over those scenes.
    pub mean: f64,
    pub optimal_l_ar: Vec<f64>,
    pub fixed: f64,
    pub fixed_optimal_l_ar: f64,
    /// The optimiser's own paths on those scenes, for the shape the reward asks for.
    #[serde(default)]
    pub optimal_paths_mean: Option<PathMetrics>,
}

/// Test scenes on which `evaluate_with_gap` runs the optimiser by default.
pub const GAP_SCENES: usize = 20;

/// Tells how many steps of an evaluation are done, from any thread.
pub type Progress<'a> = &'a (dyn Fn(usize) + Sync);

/// The steps of `evaluate_with_gap`: its test episodes, then the optimiser's
/// searches (the gap scenes and the fixed goal).
pub fn steps(episodes: usize, gap_scenes: usize) -> usize {
    episodes + gap_searches(episodes, gap_scenes)
}

fn gap_searches(episodes: usize, gap_scenes: usize) -> usize {
    match gap_scenes.min(episodes) {
        0 => 0,
        n => n + 1,
    }
}

/// `evaluate`, and the optimality gap on the first `gap_scenes` test scenes and
/// the fixed goal (none if 0); `progress` counts its `steps`.
pub fn evaluate_with_gap(
    policy: &Policy,
    preset: &Preset,
    episodes: usize,
    seed: u64,
    gap_scenes: usize,
    progress: Progress,
) -> Result<EvalReport, SceneError> {
    let report = evaluate_with_progress(policy, preset, episodes, seed, progress)?;
    add_gap(report, preset, seed, gap_scenes, &|k| {
        progress(episodes + k)
    })
}

/// A report of `evaluate(.., seed)` with the optimality gap on its first
/// `gap_scenes` test scenes and the fixed goal (unchanged if 0); `progress`
/// counts the optimiser's searches done.
pub fn add_gap(
    report: EvalReport,
    preset: &Preset,
    seed: u64,
    gap_scenes: usize,
    progress: Progress,
) -> Result<EvalReport, SceneError> {
    if gap_searches(report.episodes, gap_scenes) == 0 {
        return Ok(report);
    }
    let mut scenes = task::test_scenes(preset, gap_scenes.min(report.episodes), seed)?;
    scenes.push(task::fixed_scene(&preset.task));
    let mut optimal = optimal_episodes(preset, &scenes, progress);
    let fixed = optimal.pop().expect("the fixed scene is in");
    Ok(report.with_gap(&optimal, fixed.l_ar, preset.dmp.dt))
}

/// The optimiser's best episode on each scene, on all cores; `progress`
/// counts the scenes done.
pub fn optimal_episodes(preset: &Preset, scenes: &[Scene], progress: Progress) -> Vec<Episode> {
    let cfg = OptimiseConfig::default();
    let done = std::sync::atomic::AtomicUsize::new(0);
    on_all_cores(scenes, |scene| {
        let episode = optimise::optimise(preset, *scene, &cfg).episode;
        progress(done.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1);
        episode
    })
}

/// `f` of each item, in order, the items split evenly over the cores (each
/// result depends only on its item, so the order of work does not matter).
pub fn on_all_cores<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(items.len().max(1));
    let per_worker = items.len().div_ceil(workers).max(1);
    let f = &f;
    std::thread::scope(|s| {
        let handles: Vec<_> = items
            .chunks(per_worker)
            .map(|chunk| s.spawn(move || chunk.iter().map(f).collect::<Vec<R>>()))
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a worker finishes"))
            .collect()
    })
}

/// Runs `episodes` test-domain episodes (scenes drawn from `seed`) and the fixed-goal case.
pub fn evaluate(
    policy: &Policy,
    preset: &Preset,
    episodes: usize,
    seed: u64,
) -> Result<EvalReport, SceneError> {
    evaluate_with_progress(policy, preset, episodes, seed, &|_| {})
}

/// `evaluate`, telling `progress` how many test episodes are done after each one.
pub fn evaluate_with_progress(
    policy: &Policy,
    preset: &Preset,
    episodes: usize,
    seed: u64,
    progress: Progress,
) -> Result<EvalReport, SceneError> {
    let mut l_ar = Vec::with_capacity(episodes);
    let mut collided = Vec::with_capacity(episodes);
    let mut errors = Vec::with_capacity(episodes);
    let mut path_metrics = Vec::with_capacity(episodes);
    let mut goal_outside = Vec::with_capacity(episodes);
    for scene in task::test_scenes(preset, episodes, seed)? {
        goal_outside.push(paths::outside(scene.goal));
        let ep = task::rollout(preset, scene, policy.controller());
        l_ar.push(ep.l_ar);
        collided.push(ep.collided);
        errors.push(ep.final_error);
        path_metrics.push(PathMetrics::of_episode(&ep, preset.dmp.dt));
        progress(l_ar.len());
    }
    let fixed = task::rollout(preset, task::fixed_scene(&preset.task), policy.controller());
    let (l_ar_mean, l_ar_std) = mean_std(&l_ar);
    Ok(EvalReport {
        episodes,
        l_ar_mean,
        l_ar_std,
        collision_rate: collided.iter().filter(|&&c| c).count() as f64 / episodes.max(1) as f64,
        final_error_mean: mean_std(&errors).0,
        paths_mean: paths::mean(&path_metrics),
        fixed_path: Some(PathMetrics::of_episode(&fixed, preset.dmp.dt)),
        paths: path_metrics,
        goal_outside,
        l_ar,
        collided,
        fixed,
        optimality_gap: None,
    })
}

impl EvalReport {
    /// Adds the optimality gap on the first `optimal.len()` test scenes, given the
    /// optimiser's episodes there and its L-AR on the fixed-goal case.
    pub fn with_gap(mut self, optimal: &[Episode], fixed_optimal: f64, dt: f64) -> EvalReport {
        let n = optimal.len().min(self.l_ar.len());
        let gaps: Vec<f64> = (0..n).map(|i| optimal[i].l_ar - self.l_ar[i]).collect();
        let shapes: Vec<PathMetrics> = optimal
            .iter()
            .map(|e| PathMetrics::of_episode(e, dt))
            .collect();
        self.optimality_gap = Some(Gap {
            scenes: n,
            mean: mean_std(&gaps).0,
            optimal_l_ar: optimal.iter().map(|e| e.l_ar).collect(),
            optimal_paths_mean: paths::mean(&shapes),
            fixed: fixed_optimal - self.fixed.l_ar,
            fixed_optimal_l_ar: fixed_optimal,
        });
        self
    }
}
