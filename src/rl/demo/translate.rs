//! Section IV-C: translating normalised hand trajectories into DMP demonstrations.
//!
//! Each trial is resampled at the DMP's dt and tracked by the training DMP itself
//! (`task::Env`, so clipping, rewards and done flags are exactly the training
//! code's) under the PID force f = K_P (x^H - x) + K_D (xd^H - xd). A demonstration
//! is a full DMP episode: T steps, or fewer where the preset's termination rule
//! ends it; once the hand trajectory is over, its reference holds the last sample
//! with zero velocity (the hand has stopped), and the DMP's goal is the trial's
//! goal marker, which the wrist ends near but not exactly on.

use super::format::{distance, SkippedTrial, Trial, TrialSet, MIN_GOAL_DISTANCE};
use super::normalise::{normalise, Normalised};
use crate::rl::config::Preset;
use crate::rl::dmp::Vec3;
use crate::rl::task::{Env, Scene};
use crate::rl::transition::Transition;
use serde::{Deserialize, Serialize};

/// Which point is the DMP's goal x_g for a demonstration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DemoGoal {
    /// The goal marker of the trial (the third tracker, section IV-A).
    #[default]
    Marker,
    /// The hand trajectory's last sample.
    HandEnd,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct BuildOptions {
    pub goal: DemoGoal,
}

/// Mean and maximum of a tracking error ||x_t - x^H_t|| (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct ErrorSummary {
    pub mean: f64,
    pub max: f64,
}

/// One trial's translation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialReport {
    pub trial: u32,
    /// Transitions (DMP steps) of this demonstration.
    pub steps: usize,
    /// Steps whose PID force exceeded the action bounds in some component.
    pub clipped: usize,
    /// Of those, the steps while the hand moves.
    pub clipped_motion: usize,
    /// Over the whole demonstration.
    pub tracking: ErrorSummary,
    /// While the hand moves (t <= the normalised duration).
    pub tracking_motion: ErrorSummary,
    /// At the last step.
    pub final_error: f64,
    /// Duration of the normalised hand trajectory (s).
    pub hand_duration: f64,
    /// The hand trajectory outlasts the episode (T dt) and was cut.
    pub truncated: bool,
    /// Some state of the demonstration is inside the obstacle or below the ground.
    pub collided: bool,
    /// Sum of the rewards.
    pub total_reward: f64,
}

/// The report of a build: what `ibcdmp demos build` prints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BuildReport {
    pub source: String,
    pub synthetic: bool,
    pub preset: String,
    pub formulation: String,
    pub goal: DemoGoal,
    /// Trials translated.
    pub trials: usize,
    pub transitions: usize,
    /// Transitions whose PID force was clipped to the action bounds.
    pub clipped: usize,
    /// Of those, the steps while the hand moves (the rest follow the hand's stop).
    pub clipped_motion: usize,
    /// Over all steps of all demonstrations.
    pub tracking_error: ErrorSummary,
    /// Over the steps during which the hand moves.
    pub tracking_error_motion: ErrorSummary,
    /// Trials whose normalised hand motion outlasts the episode.
    pub truncated: usize,
    /// Demonstrations with a state inside the obstacle or below the ground.
    pub collided: usize,
    pub per_trial: Vec<TrialReport>,
    /// Trials skipped by the loader or here, with their reasons.
    pub skipped: Vec<SkippedTrial>,
}

/// Plain data for a 3-D view of one demonstration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialPaths {
    pub trial: u32,
    pub scene: Scene,
    /// The normalised hand reference x^H_t at the DMP's steps (t = 0..=steps).
    pub hand: Vec<[f64; 3]>,
    /// The regenerated DMP positions x_t (t = 0..=steps).
    pub dmp: Vec<[f64; 3]>,
}

/// The demo buffer's transitions, the report and the per-trial paths.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DemoBuild {
    pub transitions: Vec<Transition>,
    pub report: BuildReport,
    pub paths: Vec<TrialPaths>,
}

/// The normalised hand trajectory resampled at `dt` for t = 0..=steps: positions by
/// linear interpolation, velocities those of the piecewise-linear path (the
/// backward differences of section IV-B); after its end it holds the last sample
/// with zero velocity.
pub fn hand_reference(norm: &Normalised, dt: f64, steps: usize) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let n = norm.t.len().min(norm.x.len()).min(norm.v.len());
    let mut xs = Vec::with_capacity(steps + 1);
    let mut vs = Vec::with_capacity(steps + 1);
    if n == 0 {
        return (vec![[0.0; 3]; steps + 1], vec![[0.0; 3]; steps + 1]);
    }
    let end = norm.t[n - 1];
    let mut i = 1;
    for k in 0..=steps {
        let tau = k as f64 * dt;
        if n == 1 || tau > end {
            xs.push(norm.x[n - 1]);
            vs.push([0.0; 3]);
            continue;
        }
        if tau <= 0.0 {
            xs.push(norm.x[0]);
            vs.push(norm.v[0]);
            continue;
        }
        while i < n - 1 && norm.t[i] < tau {
            i += 1;
        }
        let (t0, t1) = (norm.t[i - 1], norm.t[i]);
        let w = if t1 > t0 {
            ((tau - t0) / (t1 - t0)).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let (a, b) = (norm.x[i - 1], norm.x[i]);
        xs.push(std::array::from_fn(|d| a[d] + w * (b[d] - a[d])));
        vs.push(norm.v[i]);
    }
    (xs, vs)
}

/// Builds the demo buffer with the default options (goal = the goal marker).
pub fn build(trials: &TrialSet, preset: &Preset) -> DemoBuild {
    build_with(trials, preset, &BuildOptions::default())
}

pub fn build_with(trials: &TrialSet, preset: &Preset, options: &BuildOptions) -> DemoBuild {
    let mut transitions = Vec::with_capacity(trials.trials.len() * preset.dmp.steps.min(10_000));
    let mut paths = Vec::with_capacity(trials.trials.len());
    let mut per_trial = Vec::with_capacity(trials.trials.len());
    let mut skipped = trials.skipped.clone();
    let (mut sum, mut count, mut max) = (0.0, 0usize, 0.0f64);
    let (mut motion_sum, mut motion_count, mut motion_max) = (0.0, 0usize, 0.0f64);
    for trial in &trials.trials {
        match translate_trial(trial, preset, options) {
            Ok(one) => {
                sum += one.errors.iter().sum::<f64>();
                count += one.errors.len();
                max = max.max(one.report.tracking.max);
                let moving = &one.errors[..one.motion_steps.min(one.errors.len())];
                motion_sum += moving.iter().sum::<f64>();
                motion_count += moving.len();
                motion_max = motion_max.max(one.report.tracking_motion.max);
                transitions.extend(one.transitions);
                paths.push(one.paths);
                per_trial.push(one.report);
            }
            Err(reason) => skipped.push(SkippedTrial {
                trial: trial.id,
                reason,
            }),
        }
    }
    let mean = |s: f64, n: usize| if n > 0 { s / n as f64 } else { 0.0 };
    let report = BuildReport {
        source: trials.source.clone(),
        synthetic: trials.synthetic,
        preset: preset.name.clone(),
        formulation: format!("{:?}", preset.dmp.formulation).to_lowercase(),
        goal: options.goal,
        trials: per_trial.len(),
        transitions: transitions.len(),
        clipped: per_trial.iter().map(|r| r.clipped).sum(),
        clipped_motion: per_trial.iter().map(|r| r.clipped_motion).sum(),
        tracking_error: ErrorSummary {
            mean: mean(sum, count),
            max,
        },
        tracking_error_motion: ErrorSummary {
            mean: mean(motion_sum, motion_count),
            max: motion_max,
        },
        truncated: per_trial.iter().filter(|r| r.truncated).count(),
        collided: per_trial.iter().filter(|r| r.collided).count(),
        per_trial,
        skipped,
    };
    DemoBuild {
        transitions,
        report,
        paths,
    }
}

struct Translated {
    transitions: Vec<Transition>,
    paths: TrialPaths,
    report: TrialReport,
    /// ||x_t - x^H_t|| for t = 1..=steps.
    errors: Vec<f64>,
    /// How many of `errors` fall while the hand moves.
    motion_steps: usize,
}

fn translate_trial(
    trial: &Trial,
    preset: &Preset,
    options: &BuildOptions,
) -> Result<Translated, String> {
    trial.validate()?;
    let norm = normalise(trial, preset.demo.normalised_speed);
    let (dt, steps) = (preset.dmp.dt, preset.dmp.steps);
    let (hand_x, hand_v) = hand_reference(&norm, dt, steps);
    let goal = match options.goal {
        DemoGoal::Marker => trial.goal,
        DemoGoal::HandEnd => *trial.x.last().unwrap_or(&trial.goal),
    };
    let span = distance(&goal, &trial.start());
    if span < MIN_GOAL_DISTANCE {
        return Err(format!(
            "goal {span:.4} m from the start, expected at least {MIN_GOAL_DISTANCE} m"
        ));
    }
    let mut obstacle = trial.obstacle;
    if let Some(top) = preset.demo.obstacle_top {
        obstacle[2] = top;
    }
    let scene = Scene {
        start: trial.start(),
        goal,
        obstacle,
    };
    let (k_p, k_d, limit) = (preset.demo.k_p, preset.demo.k_d, preset.dmp.action_limit);
    let mut env = Env::new(preset, scene);
    let mut transitions = Vec::with_capacity(steps);
    let mut errors = Vec::with_capacity(steps);
    let mut dmp = Vec::with_capacity(steps + 1);
    dmp.push(scene.start);
    let hand_duration = norm.duration();
    let motion_steps = ((hand_duration / dt).ceil() as usize).min(steps);
    let (mut clipped, mut clipped_motion, mut collided, mut total_reward) = (0, 0, false, 0.0);
    while !env.is_done() && env.t() < steps {
        let k = env.t();
        let s = *env.state();
        let (xh, vh) = (Vec3::from(hand_x[k]), Vec3::from(hand_v[k]));
        // The PID law of section IV-C.
        let f = k_p * (xh - s.x) + k_d * (vh - s.xd);
        if f.iter().any(|c| !c.is_finite() || c.abs() > limit) {
            clipped += 1;
            clipped_motion += usize::from(k < motion_steps);
        }
        let obs = env.observation();
        let step = env.step([f[0], f[1], f[2]]);
        if step.obs.iter().any(|v| !v.is_finite()) || !step.reward.is_finite() {
            return Err(format!("the DMP state is not finite at step {}", k + 1));
        }
        transitions.push(Transition::from_step(&obs, &step));
        let x = env.state().x;
        dmp.push([x[0], x[1], x[2]]);
        errors.push((x - Vec3::from(hand_x[k + 1])).norm());
        collided |= step.collided;
        total_reward += step.reward;
    }
    let motion_steps = motion_steps.min(errors.len());
    let summary = |e: &[f64]| ErrorSummary {
        mean: if e.is_empty() {
            0.0
        } else {
            e.iter().sum::<f64>() / e.len() as f64
        },
        max: e.iter().copied().fold(0.0, f64::max),
    };
    let report = TrialReport {
        trial: trial.id,
        steps: transitions.len(),
        clipped,
        clipped_motion,
        tracking: summary(&errors),
        tracking_motion: summary(&errors[..motion_steps]),
        final_error: errors.last().copied().unwrap_or(0.0),
        hand_duration,
        truncated: hand_duration > steps as f64 * dt,
        collided,
        total_reward,
    };
    let hand = hand_x[..dmp.len()].to_vec();
    Ok(Translated {
        transitions,
        paths: TrialPaths {
            trial: trial.id,
            scene,
            hand,
            dmp,
        },
        report,
        errors,
        motion_steps,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::config::Formulation;

    fn preset() -> Preset {
        Preset::shipped("paper").unwrap()
    }

    /// A smooth reach around an obstacle: minimum-jerk along a sideways arc, 100 Hz.
    fn smooth_trial(duration: f64) -> Trial {
        let n = (duration * 100.0).round() as usize;
        let t: Vec<f64> = (0..=n).map(|i| i as f64 / 100.0).collect();
        let (a, b) = ([0.0, 0.0, 0.05], [0.3, 0.35, 0.08]);
        let x = t
            .iter()
            .map(|&t| {
                let s = t / duration;
                let p = 10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5);
                let bulge = 0.08 * (std::f64::consts::PI * p).sin();
                [
                    a[0] + p * (b[0] - a[0]) + bulge * 0.76,
                    a[1] + p * (b[1] - a[1]) - bulge * 0.65,
                    a[2] + p * (b[2] - a[2]),
                ]
            })
            .collect();
        Trial {
            id: 3,
            goal: b,
            obstacle: [0.15, 0.175, 0.07],
            t,
            x,
        }
    }

    fn set(trials: Vec<Trial>) -> TrialSet {
        TrialSet {
            source: "test".into(),
            synthetic: true,
            comments: vec![],
            trials,
            skipped: vec![],
        }
    }

    #[test]
    fn the_reference_interpolates_and_then_holds() {
        let norm = normalise(&smooth_trial(0.8), 0.2);
        let (x, v) = hand_reference(&norm, 0.02, 250);
        assert_eq!(x.len(), 251);
        assert_eq!(x[0], norm.x[0]);
        let end = *norm.x.last().unwrap();
        assert_eq!(x[250], end);
        assert_eq!(v[250], [0.0; 3]);
        // Mid-way the reference lies on the piecewise-linear path.
        let k = 60;
        let tau = k as f64 * 0.02;
        let i = norm.t.iter().position(|&t| t >= tau).unwrap();
        let w = (tau - norm.t[i - 1]) / (norm.t[i] - norm.t[i - 1]);
        for d in 0..3 {
            let want = norm.x[i - 1][d] + w * (norm.x[i][d] - norm.x[i - 1][d]);
            assert!((x[k][d] - want).abs() < 1e-12);
            assert_eq!(v[k][d], norm.v[i][d]);
        }
    }

    #[test]
    fn pid_regeneration_of_a_smooth_trajectory_tracks_it_closely_early_on() {
        // Reference DMP: zeta = exp(-1.5 t) fades the forcing authority, so the error is
        // small while zeta is large and grows late (reported, not hidden).
        let p = preset();
        let out = build(&set(vec![smooth_trial(0.8)]), &p);
        assert_eq!(out.report.trials, 1);
        assert_eq!(out.transitions.len(), 250);
        let path = &out.paths[0];
        let early = (1..=25)
            .map(|k| distance(&path.dmp[k], &path.hand[k]))
            .fold(0.0, f64::max);
        assert!(early < 0.01, "tracking error in the first 0.5 s: {early} m");
        let r = &out.report.per_trial[0];
        assert!(r.tracking_motion.mean < 0.02, "{:?}", r.tracking_motion);
        // It ends at the goal marker, here the hand's end.
        assert!(r.final_error < 0.01, "{}", r.final_error);
        // Stored data are the environment's: clipped actions, last step terminal.
        assert!(out
            .transitions
            .iter()
            .all(|t| t.action.iter().all(|a| a.abs() <= 5.0)));
        assert!(out.transitions.last().unwrap().done);
        for w in out.transitions.windows(2) {
            assert_eq!(w[0].next_obs, w[1].obs);
        }
        assert_eq!(out.transitions[0].obs[..3], [0.0, 0.0, 0.05]);
    }

    #[test]
    fn literal_formulation_tracks_far_worse() {
        let mut p = preset();
        let trial = set(vec![smooth_trial(0.8)]);
        let reference = build(&trial, &p).report.tracking_error_motion.mean;
        p.dmp.formulation = Formulation::Paper;
        let literal = build(&trial, &p).report.tracking_error_motion.mean;
        assert!(literal > 2.0 * reference, "{literal} vs {reference}");
    }

    #[test]
    fn invalid_trials_are_skipped_not_panicking() {
        let mut bad = smooth_trial(0.8);
        bad.t[5] = f64::NAN;
        let mut empty = smooth_trial(0.8);
        empty.t.clear();
        empty.x.clear();
        let mut ragged = smooth_trial(0.8);
        ragged.x.pop();
        let out = build(&set(vec![bad, empty, ragged, smooth_trial(1.0)]), &preset());
        assert_eq!(out.report.trials, 1);
        assert_eq!(out.report.skipped.len(), 3, "{:?}", out.report.skipped);
        let mut p = preset();
        p.dmp.steps = 1;
        assert_eq!(
            build(&set(vec![smooth_trial(1.0)]), &p).transitions.len(),
            1
        );
    }

    #[test]
    fn early_termination_follows_the_preset() {
        let p = Preset::shipped("reference-code").unwrap();
        let out = build(&set(vec![smooth_trial(0.8)]), &p);
        let n = out.transitions.len();
        assert!(n < 250, "{n}");
        assert!(out.transitions[n - 1].done);
        assert_eq!(out.transitions[n - 1].reward, 0.0);
    }

    #[test]
    fn the_demonstrations_obstacle_top_is_a_preset_setting() {
        let trials = crate::rl::demo::shipped_trials().unwrap();
        let some = TrialSet {
            trials: trials.trials[..3].to_vec(),
            ..trials.clone()
        };
        let mut p = Preset::shipped("quick").unwrap();
        let recorded = build(&some, &p);
        p.demo.obstacle_top = Some(0.16);
        let raised = build(&some, &p);
        assert_eq!(recorded.transitions.len(), raised.transitions.len());
        assert_ne!(recorded.transitions, raised.transitions);
        // The observation holds x - x_b: its z part falls by the raise.
        let dz = raised.transitions[0].obs[8] - recorded.transitions[0].obs[8];
        assert!(
            (dz as f64 + (0.16 - trials.trials[0].obstacle[2])).abs() < 1e-5,
            "{dz}"
        );
        p.demo.obstacle_top = Some(0.0);
        assert!(p
            .validate("t")
            .unwrap_err()
            .to_string()
            .contains("demo.obstacle_top"));
    }
}
