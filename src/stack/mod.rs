//! The cube-stacking task: proposals, the planner (Algorithm 2), trajectories, refinement, safety checks, execution and trials.
//! May import `arm`, `geom`, `rl`, `study` and `util`; never the detector, the host or a view.
//!
//! The cube-stacking task of section VII: a scene (file, generator or
//! detector) as proposals the operator confirms, Algorithm 2's six
//! trajectories, the safety checks, and their execution on an `Arm`.

pub mod plan;
pub mod proposal;
pub mod refine;
pub mod safety;
pub mod trajectory;
pub mod trials;

use crate::arm::{Arm, Dispatch, Pose};
use crate::geom::distance;
use crate::geom::retime::Limits;
use crate::geom::scene::StackScene;
use crate::rl::config::Preset;
use crate::rl::task::{self, Reward, Scene};
use plan::Plan;
use safety::Verdict;
use serde::{Deserialize, Serialize};
use trajectory::Trajectory;

/// A plan with each trajectory's verdict: what the operator is asked to confirm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checked {
    pub plan: Plan,
    pub verdicts: Vec<Verdict>,
}

impl Checked {
    pub fn refused(&self) -> impl Iterator<Item = (&Trajectory, &str)> {
        self.plan
            .trajectories
            .iter()
            .zip(&self.verdicts)
            .filter_map(|(t, v)| v.refused.as_deref().map(|r| (t, r)))
    }
}

/// Who plans each trajectory.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Planner {
    /// The policy alone: a trajectory a check refuses refuses the plan.
    Policy,
    /// The policy, and the refinement for each trajectory a check refuses.
    #[default]
    Refine,
}

impl Planner {
    pub const ALL: [Planner; 2] = [Planner::Policy, Planner::Refine];

    pub fn name(self) -> &'static str {
        match self {
            Planner::Policy => "policy",
            Planner::Refine => "refine",
        }
    }

    pub fn parse(text: &str) -> Option<Planner> {
        Planner::ALL.into_iter().find(|p| p.name() == text)
    }
}

/// How the stacking task is planned and checked.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    pub limits: Limits,
    /// The gripper lets a cube go this far above its place on the column (m):
    /// the policy's paths dip below their goal (docs/deviations.md, D12).
    pub release_height: f64,
    #[serde(default)]
    pub planner: Planner,
    #[serde(default)]
    pub refine: refine::RefineConfig,
    /// Run each path as fast as the limits allow along it (`retime`, D15);
    /// false: the DMP's timing stretched evenly until it fits them.
    #[serde(default = "yes")]
    pub retime: bool,
    /// Which of the policy's views of each move is kept (D20).
    #[serde(default)]
    pub views: Views,
}

/// How many other views of a move `plan::views` gives.
pub const VIEWS: usize = 13;

/// Which of the policy's plans of a move the planner keeps (D20): each view
/// (`plan::views`) is the same move, seen mirrored or turned.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Views {
    /// Its own frame only (the paper's).
    Own,
    /// Its own frame, or where the checks refuse that, the first other view they pass.
    First,
    /// Of its own frame and every other view, the one the checks pass that the
    /// arm runs quickest.
    #[default]
    Quickest,
}

impl Views {
    pub const ALL: [Views; 3] = [Views::Own, Views::First, Views::Quickest];

    pub fn name(self) -> &'static str {
        match self {
            Views::Own => "own",
            Views::First => "first",
            Views::Quickest => "quickest",
        }
    }

    pub fn parse(text: &str) -> Option<Views> {
        Views::ALL.into_iter().find(|v| v.name() == text)
    }
}

fn yes() -> bool {
    true
}

impl Default for Settings {
    fn default() -> Settings {
        Settings {
            limits: Limits::default(),
            release_height: RELEASE_HEIGHT,
            planner: Planner::default(),
            refine: refine::RefineConfig::default(),
            retime: true,
            views: Views::default(),
        }
    }
}

/// D12: at 0 (Algorithm 2 as printed) 93 of 100 generated scenes are refused,
/// mostly for a cube pushed into the table; at 0.02, 29.
pub const RELEASE_HEIGHT: f64 = 0.02;

/// Plans a scene with a policy and checks every trajectory; under
/// `Planner::Refine` a refused trajectory is refined, and stays refused (with
/// both reasons) only when the refinement finds nothing that passes either.
pub fn prepare(
    scene: &StackScene,
    policy: &crate::rl::policy::Policy,
    settings: &Settings,
) -> Checked {
    let limits = &settings.limits;
    let mut plan = plan::plan(scene, policy, settings.release_height);
    let mut verdicts = Vec::with_capacity(plan.trajectories.len());
    for t in plan.trajectories.iter_mut() {
        // After a via point the gripper holds the cube on the way to the column.
        let carried = t.to_stack.then(|| scene.cube(t.cube).edge);
        let mut verdict = safety::check(t, scene, carried, limits);
        if let Some((view, checked)) = other_view(t, &verdict, scene, carried, policy, settings) {
            (*t, verdict) = (view, checked);
        }
        if let (Some(why), Planner::Refine) = (verdict.refused.clone(), settings.planner) {
            let preset = &policy.preset;
            let own = task::rollout(preset, t.canonical(preset), policy.controller());
            let cfg = &settings.refine;
            match refine::refine(t, &why, &own.actions, preset, scene, limits, cfg) {
                Ok((refined, passed)) => {
                    *t = refined;
                    verdict = passed;
                }
                Err(closest) => {
                    verdict.refused = Some(format!(
                        "{why}; refinement found no path that passes every check (the closest: {closest})"
                    ));
                }
            }
        }
        if verdict.refused.is_none() {
            if let Some((run, checked)) = sent(t, scene, carried, settings) {
                (*t, verdict) = (run, checked);
            }
        }
        verdicts.push(verdict);
    }
    Checked { plan, verdicts }
}

/// The move of `t` as the policy plans it in another view (D20), when the
/// settings would rather have it than `t` (checked: `verdict`): under
/// `Views::First` the first that passes if `t` does not; under
/// `Views::Quickest` the one that passes that the arm runs quickest, if that
/// is not `t`.
fn other_view(
    t: &Trajectory,
    verdict: &Verdict,
    scene: &StackScene,
    carried: Option<f64>,
    policy: &crate::rl::policy::Policy,
    settings: &Settings,
) -> Option<(Trajectory, Verdict)> {
    let quickest = match settings.views {
        Views::Own => return None,
        Views::First if verdict.refused.is_none() => return None,
        Views::First => false,
        Views::Quickest => true,
    };
    let mut passing = plan::views(&policy.preset, t)
        .into_iter()
        .map(|(frame, view)| Trajectory {
            view: Some(view),
            ..plan::in_view(t, policy, frame)
        })
        .map(|other| {
            let checked = safety::check(&other, scene, carried, &settings.limits);
            (other, checked)
        })
        .filter(|(_, checked)| checked.refused.is_none());
    if !quickest {
        return passing.next();
    }
    // The arm's time as it will be sent.
    let time = |x: &Trajectory, v: &Verdict| {
        sent(x, scene, carried, settings).map_or(v.duration, |(_, run)| run.duration)
    };
    let own = verdict.refused.is_none().then(|| time(t, verdict));
    let (best, fastest) = passing
        .map(|c| (time(&c.0, &c.1), c))
        .min_by(|a, b| a.0.total_cmp(&b.0))?;
    own.is_none_or(|o| best < o).then_some(fastest)
}

/// A passing `t` as the arm will get it: retimed to run as fast as the limits
/// allow along it (D15), if that passes every check too.
fn sent(
    t: &Trajectory,
    scene: &StackScene,
    carried: Option<f64>,
    settings: &Settings,
) -> Option<(Trajectory, Verdict)> {
    if !settings.retime {
        return None;
    }
    let run = trajectory::retimed(t, &settings.limits);
    let checked = safety::check(&run, scene, carried, &settings.limits);
    checked.refused.is_none().then_some((run, checked))
}

/// What happened to one trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    pub label: String,
    pub from: [f64; 3],
    pub to: [f64; 3],
    /// Null unless the checks refused it.
    pub refused: Option<String>,
    /// Sent to the arm.
    pub dispatched: bool,
    /// The arm's fault on it, if any.
    pub error: Option<String>,
    /// Of the executed (measured) path: its end's distance from `to` (m), its
    /// L-AR under the preset's reward in the policy's frame, and whether it
    /// touched the cup or went below the table.
    pub reaching_error: Option<f64>,
    pub l_ar: Option<f64>,
    pub collided: Option<bool>,
    pub measured: Vec<Pose>,
    pub time_scale: f64,
    pub duration: f64,
    pub outside_training: Vec<String>,
    /// Planned in another of the policy's views (`plan::views`): which one.
    #[serde(default)]
    pub view: Option<String>,
    /// The refinement replaced the policy's path: the largest distance between
    /// the two (m).
    #[serde(default)]
    pub refined: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanStatus {
    /// Planned and checked, waiting for a confirmation.
    Planned,
    /// A check refused a trajectory: nothing was sent.
    Refused,
    /// Every trajectory ran to its end.
    Done,
    /// The arm faulted: the plan stopped there.
    Failed,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    pub status: PlanStatus,
    pub arm: String,
    pub revision: u64,
    pub trajectories: Vec<Outcome>,
    /// One line for the operator.
    pub summary: String,
    /// The arm's time on what ran (s): the trajectories as measured and the
    /// gripper's commands, of which `gripper_seconds`.
    #[serde(default)]
    pub arm_seconds: f64,
    #[serde(default)]
    pub gripper_seconds: f64,
}

impl Report {
    /// The report of `checked` when nothing of it was sent.
    pub fn unsent(
        status: PlanStatus,
        arm: String,
        revision: u64,
        checked: &Checked,
        summary: String,
    ) -> Report {
        Report {
            status,
            arm,
            revision,
            trajectories: outcomes(checked),
            summary,
            arm_seconds: 0.0,
            gripper_seconds: 0.0,
        }
    }
}

/// The outcomes before anything runs.
pub fn outcomes(checked: &Checked) -> Vec<Outcome> {
    checked
        .plan
        .trajectories
        .iter()
        .zip(&checked.verdicts)
        .map(|(t, v)| Outcome {
            label: t.label.clone(),
            from: t.from,
            to: t.to,
            refused: v.refused.clone(),
            dispatched: false,
            error: None,
            reaching_error: None,
            l_ar: None,
            collided: None,
            measured: Vec::new(),
            time_scale: v.time_scale,
            duration: v.duration,
            outside_training: t.outside_training.clone(),
            view: t.view.clone(),
            refined: t.refined.as_ref().map(|r| r.change),
        })
        .collect()
}

/// The gripper commands a plan sends: one open before the first pick, then
/// one after each of the six trajectories.
pub const GRIPPER_COMMANDS: usize = 7;

/// Runs a confirmed, fully checked plan on the arm, trajectory by trajectory:
/// the gripper opens before the first, closes after each via point and opens
/// after each stacking position, each time waited for until the fingers are
/// still and checked (a close that met no cube stops the plan); at the first
/// fault the arm is stopped and nothing further is sent. `on_pose(trajectory
/// index, pose)` sees each measured pose as it comes.
pub fn execute(
    scene: &StackScene,
    checked: &Checked,
    arm: &mut dyn Arm,
    revision: u64,
    on_pose: &mut dyn FnMut(usize, Pose),
) -> Report {
    let name = arm.name();
    if let Some((t, why)) = checked.refused().next() {
        let summary = format!("refused, nothing sent: {}: {why}", t.label);
        return Report::unsent(PlanStatus::Refused, name, revision, checked, summary);
    }
    let mut report = Report::unsent(PlanStatus::Done, name, revision, checked, String::new());
    if let Some(first) = checked.plan.trajectories.first() {
        let opened = arm
            .gripper(false)
            .and_then(|grip| crate::arm::grasp(false, grip, first.cube.name()).map(|_| grip));
        match opened {
            Ok(grip) => {
                report.arm_seconds += grip.seconds;
                report.gripper_seconds += grip.seconds;
            }
            Err(e) => {
                arm.stop();
                report.status = PlanStatus::Failed;
                report.summary = format!(
                    "stopped before trajectory 1: opening the gripper before the first pick: {e}; nothing moved"
                );
                return report;
            }
        }
    }
    for (i, (t, v)) in checked
        .plan
        .trajectories
        .iter()
        .zip(&checked.verdicts)
        .enumerate()
    {
        let dispatch = Dispatch {
            label: t.label.clone(),
            positions: t.positions.clone(),
            yaw: t.yaw.clone(),
            dt: t.dt * v.time_scale,
            timeout: 2.0 * v.duration + 5.0,
        };
        report.trajectories[i].dispatched = true;
        // What the arm did, also when it faults part-way.
        let mut seen = Vec::new();
        let result = arm
            .execute(&dispatch, &mut |p| {
                seen.push(p);
                on_pose(i, p)
            })
            .and_then(crate::arm::finite)
            .and_then(|poses| {
                let closed = !t.to_stack;
                let grip = arm.gripper(closed)?;
                report.gripper_seconds += grip.seconds;
                report.arm_seconds += grip.seconds + poses.last().map_or(0.0, |p| p.0);
                crate::arm::grasp(closed, grip, t.cube.name())?;
                Ok(poses)
            });
        match result {
            Ok(poses) => {
                let o = &mut report.trajectories[i];
                let (l_ar, collided) = judge(t, &poses, v.time_scale, scene);
                let end = poses.last().map_or(t.from, |p| p.1);
                o.reaching_error = Some(distance(end, t.to));
                o.l_ar = Some(l_ar);
                o.collided = Some(collided);
                o.measured = poses;
            }
            Err(e) => {
                arm.stop();
                let outcomes = &mut report.trajectories;
                outcomes[i].measured = seen;
                let ran: Vec<String> = outcomes[..i].iter().map(|o| o.label.clone()).collect();
                outcomes[i].error = Some(e.to_string());
                report.status = PlanStatus::Failed;
                report.summary = format!(
                    "stopped in trajectory {} of 6 ({}): {e}; ran to the end before it: {}; not sent: the {} after it",
                    i + 1,
                    t.label,
                    if ran.is_empty() { "none".to_string() } else { ran.join(", ") },
                    5 - i
                );
                return report;
            }
        }
    }
    let worst = report
        .trajectories
        .iter()
        .filter_map(|o| o.reaching_error)
        .fold(0.0, f64::max);
    report.summary = format!(
        "stacked: 6 trajectories run, largest reaching error {:.1} mm; arm time {:.1} s ({:.1} s of it the gripper's)",
        worst * 1e3,
        report.arm_seconds,
        report.gripper_seconds
    );
    report
}

/// The executed path's L-AR and whether it met the cup or the table. The L-AR
/// is the paper preset's, whichever preset planned the path (so that every
/// planner is scored as Fig. 9 is): the path resampled on the paper's DMP
/// steps (resting at its end once the arm stops), in the paper policy's frame
/// for the move, with the cup as its obstacle.
fn judge(t: &Trajectory, poses: &[Pose], time_scale: f64, scene: &StackScene) -> (f64, bool) {
    // Parsed once: every executed trajectory is scored with it.
    static PAPER: std::sync::OnceLock<Preset> = std::sync::OnceLock::new();
    let paper =
        PAPER.get_or_init(|| Preset::shipped("paper").expect("the paper preset is shipped"));
    // Heights stay the base frame's: the reward's ground is the table (D16).
    let mut frame = trajectory::Frame::new(paper, t.from, t.to);
    frame.start[2] = t.from[2];
    // The paper's horizon, or longer if the arm takes longer.
    let dt = paper.dmp.dt;
    let ran = (t.positions.len().saturating_sub(1) as f64 * t.dt * time_scale / dt).ceil();
    let steps = paper.dmp.steps.max(ran as usize);
    let at = |time: f64| -> [f64; 3] {
        let i = poses.partition_point(|p| p.0 <= time);
        match (i.checked_sub(1).map(|j| poses[j]), poses.get(i)) {
            (Some(a), Some(b)) if b.0 > a.0 => {
                let f = (time - a.0) / (b.0 - a.0);
                std::array::from_fn(|k| a.1[k] + f * (b.1[k] - a.1[k]))
            }
            (Some(a), _) => a.1,
            (None, Some(b)) => b.1,
            (None, None) => t.from,
        }
    };
    let path: Vec<[f64; 3]> = (0..=steps)
        .map(|k| frame.to_canonical(at(k as f64 * dt * time_scale)))
        .collect();
    let canonical = Scene {
        start: paper.task.start,
        goal: frame.to_canonical(t.to),
        obstacle: frame.to_canonical(scene.cup.top()),
    };
    let reward = Reward::new(&paper.reward, scene.cup.radius, &canonical);
    let mut rewards = Vec::with_capacity(steps);
    for k in 1..=steps {
        let x = crate::rl::dmp::Vec3::from(path[k]);
        if k == steps {
            rewards.push(-reward.terminal_cost(&x));
        } else {
            let xdd = crate::rl::dmp::Vec3::from(std::array::from_fn(|i| {
                (path[k + 1][i] - 2.0 * path[k][i] + path[k - 1][i]) / (dt * dt)
            }));
            rewards.push(-reward.running_cost(&x, &xdd));
        }
    }
    let cup = &scene.cup;
    let collided = poses.iter().any(|(_, p)| {
        let h = ((p[0] - cup.base[0]).powi(2) + (p[1] - cup.base[1]).powi(2)).sqrt();
        p[2] < 0.0 || (h < cup.radius && p[2] <= cup.base[2] + cup.height)
    });
    (task::l_ar(&rewards), collided)
}

#[cfg(test)]
mod tests;
