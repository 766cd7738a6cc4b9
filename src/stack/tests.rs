//! The whole stacking flow on the simulated arm, with faults injected.

use super::*;
use crate::arm::sim::{Fault, SimArm};
use crate::rl::policy::{Policy, Shipped};
use crate::stack::proposal::Board;

/// A generated scene whose six trajectories all pass the checks with the shipped policy.
const CLEAR_SEED: u64 = 2;
/// One where the cup is too close to a planned path.
const REFUSED_SEED: u64 = 1;
/// One where the stacking policy's own frame gives a path the checks refuse
/// and another view one they pass.
const VIEWED_SEED: u64 = 4;

/// The policy alone: a refused trajectory refuses the plan.
fn alone() -> Settings {
    Settings {
        planner: Planner::Policy,
        ..Settings::default()
    }
}

/// The policy alone, each move in its own frame only (no other views).
fn own_view() -> Settings {
    Settings {
        views: Views::Own,
        ..alone()
    }
}

fn run(seed: u64, fault: Option<Fault>) -> (Report, SimArm) {
    let policy = Policy::shipped();
    let mut board = Board::new(StackScene::generate(seed, 0.002), "generated");
    let checked = prepare(board.scene(), &policy, &own_view());
    board.confirm(board.revision()).unwrap();
    let scene = board.dispatch().unwrap();
    let mut arm = SimArm::new(fault);
    let mut poses = 0;
    let report = execute(&scene, &checked, &mut arm, board.revision(), &mut |_, _| {
        poses += 1
    });
    let measured: usize = report.trajectories.iter().map(|o| o.measured.len()).sum();
    assert_eq!(
        poses, measured,
        "every measured pose is reported as it comes"
    );
    (report, arm)
}

fn executes(arm: &SimArm) -> usize {
    arm.log.iter().filter(|l| l.starts_with("execute")).count()
}

#[test]
fn a_clear_plan_runs_all_six_with_the_gripper_between() {
    let (report, arm) = run(CLEAR_SEED, None);
    assert_eq!(report.status, PlanStatus::Done, "{}", report.summary);
    assert_eq!(report.trajectories.len(), 6);
    for o in &report.trajectories {
        assert!(o.dispatched && o.refused.is_none() && o.error.is_none());
        assert!(
            o.reaching_error.unwrap() < 0.01,
            "{}: {:?}",
            o.label,
            o.reaching_error
        );
        assert!(o.l_ar.unwrap().is_finite());
        assert_eq!(o.collided, Some(false));
    }
    // The gripper opened before the first pick.
    let expected: Vec<&str> = std::iter::once("gripper open")
        .chain((0..3).flat_map(|_| ["execute", "gripper close", "execute", "gripper open"]))
        .collect();
    let got: Vec<&str> = arm
        .log
        .iter()
        .map(|l| {
            if l.starts_with("execute") {
                "execute"
            } else {
                l.as_str()
            }
        })
        .collect();
    assert_eq!(got, expected);
    // The arm's time: the moves and the fingers' travel (open already at the
    // start; three closes onto a cube and three opens from it).
    let moves: f64 = report
        .trajectories
        .iter()
        .map(|o| o.measured.last().unwrap().0)
        .sum();
    let fingers = 6.0 * crate::arm::sim::HOLDING_AT * crate::arm::GRIPPER_SECONDS;
    assert!((report.gripper_seconds - fingers).abs() < 1e-9);
    assert!((report.arm_seconds - moves - fingers).abs() < 1e-9);
    assert!(report.summary.contains("arm time"), "{}", report.summary);
}

#[test]
fn a_missed_grasp_stops_the_plan_at_the_close_and_says_no_cube_is_held() {
    let (report, arm) = run(CLEAR_SEED, Some(Fault::MissGrasp { close: 1 }));
    assert_eq!(report.status, PlanStatus::Failed, "{}", report.summary);
    // The second pick (trajectory 3) closed on nothing: nothing moves after it.
    assert_eq!(executes(&arm), 3);
    assert_eq!(arm.log.last().map(String::as_str), Some("stop"));
    let cube = report.trajectories[2].label.clone();
    let t = &report.trajectories;
    assert!(t[2]
        .error
        .as_deref()
        .unwrap()
        .contains("no cube held after closing on"));
    assert!(t[3..].iter().all(|o| !o.dispatched));
    assert!(
        report.summary.contains("stopped in trajectory 3 of 6")
            && report.summary.contains("the fingers closed to 1.00"),
        "{} ({cube})",
        report.summary
    );
}

#[test]
fn a_refused_plan_sends_nothing() {
    let (report, arm) = run(REFUSED_SEED, None);
    assert_eq!(report.status, PlanStatus::Refused);
    assert!(
        report.summary.starts_with("refused, nothing sent"),
        "{}",
        report.summary
    );
    assert!(arm.log.is_empty());
    assert!(report.trajectories.iter().all(|o| !o.dispatched));
    assert!(report.trajectories.iter().any(|o| o.refused.is_some()));
}

#[test]
fn a_fault_stops_the_plan_there_and_the_report_says_what_ran() {
    for fault in [
        Fault::StopAt {
            trajectory: 2,
            share: 0.5,
        },
        Fault::Refuse { trajectory: 2 },
        Fault::Silent { trajectory: 2 },
    ] {
        let (report, arm) = run(CLEAR_SEED, Some(fault));
        assert_eq!(report.status, PlanStatus::Failed, "{fault:?}");
        assert_eq!(
            executes(&arm),
            3,
            "{fault:?}: nothing is sent after the fault"
        );
        assert_eq!(arm.log.last().map(String::as_str), Some("stop"));
        let t = &report.trajectories;
        assert!(t[..2]
            .iter()
            .all(|o| o.dispatched && o.error.is_none() && o.reaching_error.is_some()));
        assert!(t[2].dispatched && t[2].error.is_some());
        assert!(t[3..].iter().all(|o| !o.dispatched));
        assert!(
            report.summary.contains("stopped in trajectory 3 of 6"),
            "{}",
            report.summary
        );
        assert!(
            report
                .summary
                .contains("HOME -> via red, via red -> stack red"),
            "{}",
            report.summary
        );
        assert!(
            report.summary.contains("not sent: the 3 after it"),
            "{}",
            report.summary
        );
    }
}

#[test]
fn refinement_turns_a_refused_trajectory_into_one_that_passes_and_repeats_itself() {
    let policy = Policy::shipped();
    let scene = StackScene::generate(REFUSED_SEED, 0.002);
    let before = prepare(&scene, &policy, &own_view());
    let refused: Vec<usize> = (0..6)
        .filter(|&i| before.verdicts[i].refused.is_some())
        .collect();
    assert!(
        !refused.is_empty(),
        "the fixture scene is refused by the policy alone"
    );
    let refine = Settings {
        views: Views::Own,
        ..Settings::default()
    };
    let after = prepare(&scene, &policy, &refine);
    assert_eq!(after.refused().count(), 0, "{:?}", after.refused().next());
    for i in 0..6 {
        let t = &after.plan.trajectories[i];
        // What will be sent is what was checked: check it again as it stands.
        let carried = t.to_stack.then(|| scene.cube(t.cube).edge);
        let again = safety::check(t, &scene, carried, &Settings::default().limits);
        assert_eq!(again, after.verdicts[i], "{}", t.label);
        let r = t.refined.as_ref();
        assert_eq!(r.is_some(), refused.contains(&i), "{}", t.label);
        if let Some(r) = r {
            assert_eq!(Some(&r.policy_refusal), before.verdicts[i].refused.as_ref());
            assert_eq!(r.policy_positions, before.plan.trajectories[i].positions);
            assert!(r.change > 0.0 && r.rollouts > 0);
            // Its forces, replayed from the policy's start, are the path that passed.
            let preset = &policy.preset;
            let policys = &before.plan.trajectories[i];
            let mut k = 0;
            let replayed = task::rollout(preset, policys.canonical(preset), |_| {
                k += 1;
                r.forces[k - 1]
            });
            let replayed = policys.along(&replayed);
            let limits = &Settings::default().limits;
            let verdict = safety::check(&replayed, &scene, carried, limits);
            assert_eq!(verdict.refused, None, "{}", t.label);
        }
        assert!(t.positions.iter().flatten().all(|x| x.is_finite()));
    }
    assert_eq!(after, prepare(&scene, &policy, &refine));
}

#[test]
fn a_move_its_own_frame_refuses_is_planned_in_another_view_and_the_rest_stay_as_they_were() {
    let policy = Shipped::STACKING.load();
    let scene = StackScene::generate(VIEWED_SEED, 0.002);
    let before = prepare(&scene, &policy, &own_view());
    let first = Settings {
        views: Views::First,
        ..alone()
    };
    let after = prepare(&scene, &policy, &first);
    assert_eq!(after.refused().count(), 0, "{:?}", after.refused().next());
    let limits = &Settings::default().limits;
    let mut viewed = 0;
    for (i, t) in after.plan.trajectories.iter().enumerate() {
        let was = &before.plan.trajectories[i];
        assert!(t.refined.is_none(), "{}", t.label);
        if before.verdicts[i].refused.is_none() {
            assert!(
                t == was,
                "{}: a move its own frame passes is kept as it was",
                t.label
            );
            continue;
        }
        viewed += 1;
        let view = t.view.as_deref().expect("planned in another view");
        assert!(view.starts_with("view "), "{view}");
        assert_ne!(t.frame, was.frame, "{}", t.label);
        assert_eq!((t.from, t.to, t.obstacle), (was.from, was.to, was.obstacle));
        let reach = crate::stack::trials::paper::REACH;
        assert!(t.final_error < reach, "{}: {}", t.label, t.final_error);
        let carried = t.to_stack.then(|| scene.cube(t.cube).edge);
        assert_eq!(safety::check(t, &scene, carried, limits), after.verdicts[i]);
    }
    assert!(
        viewed > 0,
        "the fixture scene has a move its own frame refuses"
    );
    assert!(outcomes(&after).iter().any(|o| o.view.is_some()));
}

#[test]
fn the_quickest_view_runs_each_move_no_slower_than_the_first_that_passes() {
    let policy = Shipped::STACKING.load();
    let scene = StackScene::generate(VIEWED_SEED, 0.002);
    let first = Settings {
        views: Views::First,
        ..alone()
    };
    let (first, quickest) = (
        prepare(&scene, &policy, &first),
        prepare(&scene, &policy, &alone()),
    );
    assert_eq!(quickest.refused().count(), 0);
    let limits = &Settings::default().limits;
    let mut quicker = 0;
    for (i, t) in quickest.plan.trajectories.iter().enumerate() {
        let (q, f) = (&quickest.verdicts[i], &first.verdicts[i]);
        assert!(
            q.duration <= f.duration + 1e-12,
            "{}: {} > {}",
            t.label,
            q.duration,
            f.duration
        );
        quicker += usize::from(q.duration < f.duration - 1e-3);
        let carried = t.to_stack.then(|| scene.cube(t.cube).edge);
        assert_eq!(&safety::check(t, &scene, carried, limits), q, "{}", t.label);
    }
    assert!(quicker > 0, "some move is quicker in another view");
}

#[test]
fn a_scene_no_planner_can_solve_is_refused_with_both_reasons() {
    // No path can start at HOME (0.277 m) under a 0.2 m ceiling.
    let mut settings = Settings::default();
    settings.limits.z = [0.02, 0.2];
    settings.refine.iterations = 3;
    let scene = StackScene::generate(CLEAR_SEED, 0.002);
    let checked = prepare(&scene, &Policy::shipped(), &settings);
    let (t, why) = checked.refused().next().expect("refused");
    assert_eq!(t.label, "HOME -> via red");
    assert!(t.refined.is_none());
    assert!(
        why.starts_with("at 0.00 s the gripper is at z 0.277"),
        "{why}"
    );
    assert!(
        why.contains("; refinement found no path that passes every check (the closest: "),
        "{why}"
    );
}

#[test]
fn the_retimed_paths_keep_their_ends_and_run_faster_than_the_stretched_ones() {
    let policy = Policy::shipped();
    let scene = StackScene::generate(CLEAR_SEED, 0.002);
    let stretched = prepare(
        &scene,
        &policy,
        &Settings {
            retime: false,
            ..own_view()
        },
    );
    let retimed = prepare(&scene, &policy, &own_view());
    for (a, b) in stretched
        .plan
        .trajectories
        .iter()
        .zip(&retimed.plan.trajectories)
    {
        assert_eq!(a.positions[0], b.positions[0]);
        assert_eq!(a.positions.last(), b.positions.last());
        assert_eq!(b.yaw.len(), b.positions.len());
    }
    let time = |c: &Checked| c.verdicts.iter().map(|v| v.duration).sum::<f64>();
    assert!(
        time(&retimed) < 0.6 * time(&stretched),
        "{} vs {}",
        time(&retimed),
        time(&stretched)
    );
}

/// An arm whose every measured pose is NaN (issue 21): the plan stops there.
struct NanArm {
    log: Vec<&'static str>,
}

impl Arm for NanArm {
    fn name(&self) -> String {
        "nan".into()
    }
    fn execute(
        &mut self,
        _: &Dispatch,
        on_pose: &mut dyn FnMut(Pose),
    ) -> Result<Vec<Pose>, crate::arm::ArmError> {
        self.log.push("execute");
        let pose = (0.1, [f64::NAN, 0.0, 0.3]);
        on_pose(pose);
        Ok(vec![pose])
    }
    fn gripper(&mut self, _: bool) -> Result<crate::arm::Grip, crate::arm::ArmError> {
        self.log.push("gripper");
        Ok(crate::arm::Grip {
            fingers: 0.0,
            seconds: 0.0,
        })
    }
    fn stop(&mut self) {
        self.log.push("stop");
    }
}

#[test]
fn a_measured_pose_that_is_not_finite_is_a_fault_and_the_arm_is_stopped() {
    let policy = Policy::shipped();
    let scene = StackScene::generate(CLEAR_SEED, 0.002);
    let checked = prepare(&scene, &policy, &Settings::default());
    let mut arm = NanArm { log: Vec::new() };
    let report = execute(&scene, &checked, &mut arm, 1, &mut |_, _| {});
    assert_eq!(report.status, PlanStatus::Failed, "{}", report.summary);
    assert!(
        report.summary.contains("stopped in trajectory 1 of 6")
            && report.summary.contains("not finite"),
        "{}",
        report.summary
    );
    assert!(!report.summary.contains("0.0 mm"), "{}", report.summary);
    assert_eq!(arm.log, ["gripper", "execute", "stop"]);
    assert!(report.trajectories[0].reaching_error.is_none());
}
