//! Section VII's trials, on the simulated arm: `n` generated scenes, each planned
//! and checked with every policy and, when no check refuses it, confirmed and run
//! on a fresh arm; the L-AR and reaching error of every executed path, the cup
//! contacts and the refusals, summarised beside the paper's 22 trials and drawn
//! as its Figs. 9 (L-AR per trial) and 10 (reaching errors per trial).

use super::proposal::Board;
use super::refine;
use super::{execute, prepare, PlanStatus, Planner, Settings};
use crate::arm::sim::SimArm;
use crate::geom::scene::StackScene;
use crate::rl::policy::Policy;
use crate::study::plot::{
    self, BoxGroup, BoxPanel, BoxPlot, Figure, PlotError, Reference, PAPER_BASELINE,
};
use crate::util::fsutil::write_atomic;
use crate::util::stats::{median, percentile};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Section VII-A's detection noise on every generated position (m).
pub const NOISE: f64 = 0.002;
/// "All red bars are higher than -7" and "higher than the performance standard -6".
pub const MEDIAN_FLOOR: f64 = -7.0;
pub const STANDARD: f64 = -6.0;

/// What the paper reports of its 22 trials on the Gen3 (section VII-B).
pub mod paper {
    pub const TRIALS: usize = 22;
    pub const MEDIANS_ABOVE_FLOOR: usize = 22;
    pub const MEDIANS_ABOVE_STANDARD: usize = 16;
    /// epsilon_N: "all reaching errors are limited within" it (m).
    pub const REACH: f64 = 0.01;
    pub const COLLISION_RATE: f64 = 0.1364;
}

pub const TRIALS_FILE: &str = "trials.json";
pub const LAR_FIGURE: &str = "fig9_lar";
pub const REACHING_FIGURE: &str = "fig10_reaching";

/// One of the six trajectories of a trial: as planned and checked, and as run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialPath {
    pub label: String,
    /// The DMP's own L-AR in the policy's frame and its end's distance from
    /// `to` (m), before anything runs.
    pub planned_l_ar: f64,
    pub planned_reaching_error: f64,
    /// Why the checks refused it, if they did.
    pub refused: Option<String>,
    /// Of the executed (measured) path; null when nothing ran.
    pub l_ar: Option<f64>,
    pub reaching_error: Option<f64>,
    /// It touched the cup (or went below the table).
    pub collided: Option<bool>,
    /// Planned in another of the policy's views: which one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub view: Option<String>,
    /// The refinement replaced the policy's path: the largest change (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refined: Option<f64>,
    /// Seconds the arm takes for it as checked.
    #[serde(default)]
    pub duration: f64,
}

/// One scene with one policy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    /// 1-based.
    pub trial: usize,
    /// `ibcdmp stack --generate SEED` plans the same scene.
    pub scene_seed: u64,
    pub status: PlanStatus,
    /// "label: reason" of the first refused trajectory.
    pub first_refusal: Option<String>,
    /// The median L-AR of the executed paths (the red bar of Fig. 9).
    pub median_l_ar: Option<f64>,
    /// Of a refused trial: what the optimiser alone (the refinement from no
    /// forcing term) makes of its first refused trajectory.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub optimiser_alone: Option<String>,
    pub trajectories: Vec<TrialPath>,
    /// Seconds the planning (refinement included) took: measured, so kept
    /// out of trials.json, which a seed repeats exactly.
    #[serde(skip)]
    pub planning_seconds: f64,
}

impl Trial {
    fn executed(&self) -> impl Iterator<Item = &TrialPath> {
        self.trajectories.iter().filter(|p| p.l_ar.is_some())
    }
}

/// How often a kind of refusal came first in a trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReasonCount {
    /// The checks' message with its numbers replaced by `#`.
    pub reason: String,
    pub trials: usize,
}

/// One policy's trials in the paper's terms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub policy: String,
    #[serde(default)]
    pub planner: Planner,
    pub trials: usize,
    pub refused: usize,
    pub refused_rate: f64,
    /// Most common first.
    pub reasons: Vec<ReasonCount>,
    /// Ran to the end (all six trajectories).
    pub executed: usize,
    /// The arm faulted part-way (none on the simulated arm without faults).
    pub failed: usize,
    /// Of the executed trials: median L-AR above -7 and above -6.
    pub medians_above_floor: usize,
    pub medians_above_standard: usize,
    /// Over every executed path (m); null when none ran.
    pub largest_reaching_error: Option<f64>,
    pub reaching_errors_within_epsilon: usize,
    pub trajectories: usize,
    pub cup_contacts: usize,
    pub cup_contact_rate: f64,
    pub trials_with_contact: usize,
    /// Trajectories the refinement replaced, and the trials with one.
    #[serde(default)]
    pub refined: usize,
    #[serde(default)]
    pub trials_refined: usize,
    /// Of every trajectory planned: those the policy's own path passed, with
    /// no refinement (issue 36), and of them those it planned in another
    /// view (D20).
    #[serde(default)]
    pub passed_alone: usize,
    #[serde(default)]
    pub passed_in_another_view: usize,
    #[serde(default)]
    pub planned: usize,
    /// How far the refinement moved the paths it replaced (m): median, largest.
    #[serde(default)]
    pub refined_change_median: Option<f64>,
    #[serde(default)]
    pub refined_change_max: Option<f64>,
    /// Refused trials whose first refused trajectory the optimiser alone passes.
    #[serde(default)]
    pub refusals_the_optimiser_solves: usize,
    /// The arm's time for the six moves of an executed trial and its seven
    /// gripper commands (`arm::GRIPPER_SECONDS` each) (s): median and largest.
    #[serde(default)]
    pub arm_seconds_median: Option<f64>,
    #[serde(default)]
    pub arm_seconds_max: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyTrials {
    /// "shipped" or the file it came from.
    pub policy: String,
    #[serde(default)]
    pub planner: Planner,
    pub agent: String,
    pub episodes: usize,
    pub summary: Summary,
    pub trials: Vec<Trial>,
}

/// Everything `ibcdmp stack trials` found: what `trials.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trials {
    pub n: usize,
    /// Trial k's scene is `StackScene::generate(seed + k - 1, noise)`.
    pub seed: u64,
    pub noise: f64,
    pub arm: String,
    pub settings: Settings,
    pub policies: Vec<PolicyTrials>,
    pub scenes: Vec<StackScene>,
}

/// Runs the trials: every scene with every named policy and every planner.
pub fn run(
    policies: &[(String, Policy)],
    planners: &[Planner],
    n: usize,
    seed: u64,
    settings: &Settings,
    stop: &std::sync::atomic::AtomicBool,
    on_trial: &mut dyn FnMut(&str, Planner, usize),
) -> Trials {
    let scenes: Vec<StackScene> = (0..n as u64)
        .map(|i| StackScene::generate(seed + i, NOISE))
        .collect();
    let policies = policies
        .iter()
        .flat_map(|(name, policy)| planners.iter().map(move |&p| (name, policy, p)))
        .map(|(name, policy, planner)| {
            let settings = Settings {
                planner,
                ..*settings
            };
            // Once stopped (Ctrl-C), no further trial: those done are kept.
            let trials: Vec<Trial> = scenes
                .iter()
                .enumerate()
                .take_while(|_| !stop.load(std::sync::atomic::Ordering::SeqCst))
                .map(|(i, scene)| {
                    let t = trial(i + 1, seed + i as u64, scene, policy, &settings);
                    on_trial(name, planner, i + 1);
                    t
                })
                .collect();
            PolicyTrials {
                policy: name.clone(),
                planner,
                agent: policy.agent.label().to_string(),
                episodes: policy.episode,
                summary: summarise(name, planner, &trials),
                trials,
            }
        })
        .filter(|p| !p.trials.is_empty())
        .collect();
    Trials {
        n,
        seed,
        noise: NOISE,
        arm: "sim".into(),
        settings: *settings,
        policies,
        scenes,
    }
}

/// One trial as `ibcdmp stack --confirm` runs it: planned and checked; the
/// operator's confirmation only for a plan no check refused; then dispatched
/// once to a fresh simulated arm.
pub fn trial(
    number: usize,
    scene_seed: u64,
    scene: &StackScene,
    policy: &Policy,
    settings: &Settings,
) -> Trial {
    let mut board = Board::new(scene.clone(), &format!("generated, seed {scene_seed}"));
    let started = std::time::Instant::now();
    let checked = prepare(board.scene(), policy, settings);
    let planning_seconds = started.elapsed().as_secs_f64();
    let mut trajectories: Vec<TrialPath> = checked
        .plan
        .trajectories
        .iter()
        .zip(&checked.verdicts)
        .map(|(t, v)| TrialPath {
            label: t.label.clone(),
            planned_l_ar: t.l_ar,
            planned_reaching_error: t.final_error,
            refused: v.refused.clone(),
            l_ar: None,
            reaching_error: None,
            collided: None,
            view: t.view.clone(),
            refined: t.refined.as_ref().map(|r| r.change),
            duration: v.duration,
        })
        .collect();
    let refused = checked.refused().next();
    if let Some((t, why)) = refused {
        let alone = refine::refine(
            t,
            why,
            &[],
            &policy.preset,
            scene,
            &settings.limits,
            &settings.refine,
        );
        return Trial {
            trial: number,
            scene_seed,
            status: PlanStatus::Refused,
            first_refusal: Some(format!("{}: {why}", t.label)),
            median_l_ar: None,
            optimiser_alone: Some(match alone {
                Ok(_) => format!("{}: the optimiser alone passes every check", t.label),
                Err(closest) => format!("{}: the optimiser alone fails too: {closest}", t.label),
            }),
            trajectories,
            planning_seconds,
        };
    }
    board
        .confirm(board.revision())
        .expect("a new board's plan is pending at its own revision");
    let confirmed = board.dispatch().expect("confirmed just now");
    let mut arm = SimArm::new(None);
    let report = execute(
        &confirmed,
        &checked,
        &mut arm,
        board.revision(),
        &mut |_, _| {},
    );
    for (path, outcome) in trajectories.iter_mut().zip(&report.trajectories) {
        path.l_ar = outcome.l_ar;
        path.reaching_error = outcome.reaching_error;
        path.collided = outcome.collided;
    }
    let l_ars: Vec<f64> = trajectories.iter().filter_map(|p| p.l_ar).collect();
    Trial {
        trial: number,
        scene_seed,
        status: report.status,
        first_refusal: None,
        median_l_ar: (report.status == PlanStatus::Done).then(|| median(&l_ars)),
        optimiser_alone: None,
        trajectories,
        planning_seconds,
    }
}

/// Median and 95th percentile of the planning times (s), measured.
pub fn planning_seconds(trials: &[Trial]) -> (f64, f64) {
    let mut t: Vec<f64> = trials.iter().map(|t| t.planning_seconds).collect();
    t.sort_by(f64::total_cmp);
    let p95 = if t.is_empty() {
        0.0
    } else {
        percentile(&t, 0.95)
    };
    (median(&t), p95)
}

/// A refusal's kind: its message without the label and with every number a `#`.
pub fn reason_kind(first_refusal: &str) -> String {
    let message = first_refusal
        .split_once(": ")
        .map_or(first_refusal, |(_, m)| m);
    let mut kind = String::with_capacity(message.len());
    let mut chars = message.chars().peekable();
    let mut previous = ' ';
    while let Some(c) = chars.next() {
        // A number starts at a digit (or a minus before one) not inside a word or exponent.
        let starts =
            c.is_ascii_digit() || (c == '-' && chars.peek().is_some_and(|d| d.is_ascii_digit()));
        if starts && !(previous.is_alphanumeric() || previous == '_' || previous == '^') {
            while chars
                .peek()
                .is_some_and(|d| d.is_ascii_digit() || *d == '.')
            {
                chars.next();
            }
            kind.push('#');
            previous = '#';
        } else {
            kind.push(c);
            previous = c;
        }
    }
    kind
}

pub fn summarise(policy: &str, planner: Planner, trials: &[Trial]) -> Summary {
    let count = |status: PlanStatus| trials.iter().filter(|t| t.status == status).count();
    let refused = count(PlanStatus::Refused);
    let mut reasons: Vec<ReasonCount> = Vec::new();
    for why in trials.iter().filter_map(|t| t.first_refusal.as_deref()) {
        let reason = reason_kind(why);
        match reasons.iter_mut().find(|r| r.reason == reason) {
            Some(r) => r.trials += 1,
            None => reasons.push(ReasonCount { reason, trials: 1 }),
        }
    }
    reasons.sort_by(|a, b| b.trials.cmp(&a.trials).then(a.reason.cmp(&b.reason)));
    let done: Vec<&Trial> = trials
        .iter()
        .filter(|t| t.status == PlanStatus::Done)
        .collect();
    let medians = |above: f64| {
        done.iter()
            .filter(|t| t.median_l_ar.is_some_and(|m| m > above))
            .count()
    };
    let paths: Vec<&TrialPath> = done.iter().flat_map(|t| t.executed()).collect();
    let errors: Vec<f64> = paths.iter().filter_map(|p| p.reaching_error).collect();
    let contacts = paths.iter().filter(|p| p.collided == Some(true)).count();
    let arm: Vec<f64> = done
        .iter()
        .map(|t| {
            // The plan's time on the arm: its moves and the gripper's commands.
            let moves: f64 = t.trajectories.iter().map(|p| p.duration).sum();
            moves + super::GRIPPER_COMMANDS as f64 * crate::arm::GRIPPER_SECONDS
        })
        .collect();
    let planned: Vec<&TrialPath> = trials.iter().flat_map(|t| &t.trajectories).collect();
    let changes: Vec<f64> = planned.iter().filter_map(|p| p.refined).collect();
    Summary {
        policy: policy.to_string(),
        planner,
        trials: trials.len(),
        refused,
        refused_rate: share(refused, trials.len()),
        reasons,
        executed: done.len(),
        failed: count(PlanStatus::Failed),
        medians_above_floor: medians(MEDIAN_FLOOR),
        medians_above_standard: medians(STANDARD),
        largest_reaching_error: errors.iter().copied().reduce(f64::max),
        reaching_errors_within_epsilon: errors.iter().filter(|e| **e < paper::REACH).count(),
        trajectories: paths.len(),
        cup_contacts: contacts,
        cup_contact_rate: share(contacts, paths.len()),
        trials_with_contact: done
            .iter()
            .filter(|t| t.executed().any(|p| p.collided == Some(true)))
            .count(),
        refined: changes.len(),
        passed_alone: planned
            .iter()
            .filter(|p| p.refused.is_none() && p.refined.is_none())
            .count(),
        passed_in_another_view: planned
            .iter()
            .filter(|p| p.refused.is_none() && p.refined.is_none() && p.view.is_some())
            .count(),
        planned: planned.len(),
        refined_change_median: (!changes.is_empty()).then(|| median(&changes)),
        refined_change_max: changes.iter().copied().reduce(f64::max),
        trials_refined: trials
            .iter()
            .filter(|t| t.trajectories.iter().any(|p| p.refined.is_some()))
            .count(),
        refusals_the_optimiser_solves: trials
            .iter()
            .filter(|t| {
                t.optimiser_alone
                    .as_deref()
                    .is_some_and(|o| o.ends_with("passes every check"))
            })
            .count(),
        arm_seconds_median: (!arm.is_empty()).then(|| median(&arm)),
        arm_seconds_max: arm.iter().copied().reduce(f64::max),
    }
}

fn share(part: usize, whole: usize) -> f64 {
    if whole == 0 {
        0.0
    } else {
        part as f64 / whole as f64
    }
}

/// Fig. 9 (L-AR of the executed paths per trial) and Fig. 10 (their reaching
/// errors, mm): one panel per policy. A refused trial shows its planned paths,
/// muted, so that it is seen without being taken for a run.
pub fn figures(trials: &Trials) -> (BoxPlot, BoxPlot) {
    type Value = dyn Fn(&TrialPath) -> Option<f64>;
    let panels = |measured: &Value, planned: &Value| -> Vec<BoxPanel> {
        trials
            .policies
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let s = &p.summary;
                BoxPanel {
                    heading: format!(
                        "({}) {} ({}, {} episodes, planner {}): {} of {} trials run, {} refused by the checks",
                        (b'a' + (k % 26) as u8) as char,
                        p.policy,
                        p.agent,
                        p.episodes,
                        p.planner.name(),
                        s.executed,
                        s.trials,
                        s.refused
                    ),
                    groups: p
                        .trials
                        .iter()
                        .map(|t| match t.status {
                            PlanStatus::Refused => BoxGroup {
                                values: t.trajectories.iter().filter_map(planned).collect(),
                                muted: true,
                            },
                            _ => BoxGroup {
                                values: t.executed().filter_map(measured).collect(),
                                muted: false,
                            },
                        })
                        .collect(),
                }
            })
            .collect()
    };
    let title = |what: &str, figure: u32| {
        format!(
            "{what} per trial (the paper's Fig. {figure}): {} generated scenes, simulated arm",
            trials.n
        )
    };
    let muted = "refused by the checks: the planned paths (nothing run)".to_string();
    let lar = BoxPlot {
        title: title("L-AR of the six executed paths", 9),
        x_desc: "trial".into(),
        y_desc: "L-AR".into(),
        panels: panels(&|p| p.l_ar, &|p| Some(p.planned_l_ar)),
        references: vec![
            Reference {
                value: STANDARD,
                label: "standard −6".into(),
                baseline: false,
            },
            Reference {
                value: MEDIAN_FLOOR,
                label: "paper: medians > −7".into(),
                baseline: false,
            },
            Reference {
                value: PAPER_BASELINE,
                label: "baseline −8".into(),
                baseline: true,
            },
        ],
        y_floor: None,
        muted: muted.clone(),
    };
    let reaching = BoxPlot {
        title: title("Reaching error of the six executed paths", 10),
        x_desc: "trial".into(),
        y_desc: "reaching error (mm)".into(),
        panels: panels(&|p| p.reaching_error.map(|e| e * 1e3), &|p| {
            Some(p.planned_reaching_error * 1e3)
        }),
        references: vec![Reference {
            value: paper::REACH * 1e3,
            label: "ε_N = 10 mm".into(),
            baseline: false,
        }],
        y_floor: Some(0.0),
        muted,
    };
    (lar, reaching)
}

#[derive(Debug, thiserror::Error)]
pub enum TrialsError {
    #[error("cannot write {path}: {cause}")]
    Io { path: String, cause: std::io::Error },
    #[error(transparent)]
    Plot(#[from] PlotError),
}

/// Writes `trials.json` and both figures (SVG, then PNG) into `dir`; returns the file names.
pub fn write(trials: &Trials, dir: &Path) -> Result<Vec<String>, TrialsError> {
    let io = |path: &Path| {
        let path = path.display().to_string();
        move |cause| TrialsError::Io { path, cause }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let json = serde_json::to_string_pretty(trials).expect("plain data serialises");
    let path = dir.join(TRIALS_FILE);
    write_atomic(&path, json.as_bytes()).map_err(io(&path))?;
    let mut files = vec![TRIALS_FILE.to_string()];
    let (lar, reaching) = figures(trials);
    for (name, figure) in [
        (LAR_FIGURE, Figure::Boxes(&lar)),
        (REACHING_FIGURE, Figure::Boxes(&reaching)),
    ] {
        let svg = format!("{name}.svg");
        plot::write_svg(&figure, &dir.join(&svg))?;
        let png = format!("{name}.png");
        plot::write_png(&figure, &dir.join(&png))?;
        files.extend([svg, png]);
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_add_up_and_the_same_arguments_give_the_same_trials() {
        let policies = [("shipped".to_string(), Policy::shipped())];
        let settings = Settings::default();
        let go = std::sync::atomic::AtomicBool::new(false);
        let a = run(
            &policies,
            &[Planner::Policy],
            4,
            1,
            &settings,
            &go,
            &mut |_, _, _| {},
        );
        // Everything but the measured planning times, which trials.json leaves out.
        assert_eq!(
            serde_json::to_string(&a).unwrap(),
            serde_json::to_string(&run(
                &policies,
                &[Planner::Policy],
                4,
                1,
                &settings,
                &go,
                &mut |_, _, _| {}
            ))
            .unwrap()
        );
        // Stopped before the first trial: no trial, and no policy without one.
        let stop = std::sync::atomic::AtomicBool::new(true);
        assert!(run(
            &policies,
            &[Planner::Policy],
            4,
            1,
            &settings,
            &stop,
            &mut |_, _, _| {}
        )
        .policies
        .is_empty());
        let p = &a.policies[0];
        let s = &p.summary;
        assert_eq!(p.trials.len(), 4);
        assert_eq!(a.scenes[1], StackScene::generate(2, NOISE));
        assert_eq!(s.refused + s.executed + s.failed, s.trials);
        assert_eq!(s.reasons.iter().map(|r| r.trials).sum::<usize>(), s.refused);
        assert_eq!(s.trajectories, 6 * s.executed);
        assert!(s.cup_contacts <= s.trajectories);
        assert!(s.medians_above_standard <= s.medians_above_floor);
        assert!(s.medians_above_floor <= s.executed);
        for t in &p.trials {
            assert_eq!(t.trajectories.len(), 6);
            let ran = t.trajectories.iter().filter(|p| p.l_ar.is_some()).count();
            match t.status {
                PlanStatus::Refused => {
                    assert_eq!(ran, 0);
                    assert!(t.first_refusal.is_some() && t.median_l_ar.is_none());
                }
                PlanStatus::Done => {
                    assert_eq!(ran, 6);
                    assert!(t.median_l_ar.unwrap().is_finite());
                }
                other => panic!("trial {}: {other:?}", t.trial),
            }
        }
        // Seeds 1 and 2 are the stack tests' refused and clear scenes.
        assert_eq!(p.trials[0].status, PlanStatus::Refused);
        assert_eq!(p.trials[1].status, PlanStatus::Done);
    }

    #[test]
    fn refusals_of_one_kind_count_together() {
        let a = "HOME -> via red: at 1.20 s it passes 0.041 m from the cup's axis below its rim (at least 0.065 needed)";
        let b = "via red -> stack red: at 0.85 s it passes 0.050 m from the cup's axis below its rim (at least 0.065 needed)";
        assert_eq!(reason_kind(a), reason_kind(b));
        assert_eq!(
            reason_kind(a),
            "at # s it passes # m from the cup's axis below its rim (at least # needed)"
        );
        assert_eq!(
            reason_kind(
                "x: peak speed 0.700 m/s or acceleration 1.2 m/s^2 over the limits (0.5, 0.4)"
            ),
            "peak speed # m/s or acceleration # m/s^2 over the limits (#, #)"
        );
        assert_eq!(
            reason_kind("x: ends 12.5 mm from its goal (epsilon_N is 10 mm)"),
            "ends # mm from its goal (epsilon_N is # mm)"
        );
        assert_eq!(
            reason_kind(
                "x: leaves the workspace at 2.00 s: (0.712, -0.050) outside x [0.15, 0.70]"
            ),
            "leaves the workspace at # s: (#, #) outside x [#, #]"
        );
    }

    #[test]
    fn the_figures_mark_refused_trials_and_draw_the_paper_lines() {
        let policies = [("shipped".to_string(), Policy::shipped())];
        let go = std::sync::atomic::AtomicBool::new(false);
        let trials = run(
            &policies,
            &[Planner::Policy],
            3,
            1,
            &Settings::default(),
            &go,
            &mut |_, _, _| {},
        );
        let (lar, reaching) = figures(&trials);
        assert_eq!(lar.panels[0].groups.len(), 3);
        let groups = &lar.panels[0].groups;
        assert!(
            groups[0].muted,
            "trial 1 is refused: its planned paths, muted"
        );
        assert_eq!(groups[0].values.len(), 6);
        assert!(!groups[1].muted);
        assert_eq!(groups[1].values.len(), 6);
        let lines: Vec<f64> = lar.references.iter().map(|r| r.value).collect();
        assert_eq!(lines, [-6.0, -7.0, -8.0]);
        assert_eq!(reaching.references[0].value, 10.0);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.svg");
        plot::write_svg(&Figure::Boxes(&lar), &path).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        for text in [
            "trial",
            "L-AR",
            "baseline −8",
            "refused by the checks",
            "#D62728",
        ] {
            assert!(svg.contains(text), "{text} missing");
        }
    }
}
