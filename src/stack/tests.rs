//! The whole stacking flow on the simulated arm, with faults injected.

use super::*;
use crate::arm::sim::{Fault, SimArm};
use crate::policy::Policy;
use crate::stack::proposal::Board;

/// A generated scene whose six trajectories all pass the checks with the shipped policy.
const CLEAR_SEED: u64 = 2;
/// One where the cup is too close to a planned path.
const REFUSED_SEED: u64 = 1;

fn run(seed: u64, fault: Option<Fault>) -> (Report, SimArm) {
    let policy = Policy::shipped();
    let mut board = Board::new(StackScene::generate(seed, 0.002), "generated");
    let checked = prepare(board.scene(), &policy, &Settings::default());
    board.confirm(board.revision()).unwrap();
    let scene = board.dispatch().unwrap();
    let mut arm = SimArm::new(fault);
    let mut poses = 0;
    let report = execute(
        &scene,
        &checked,
        &policy.preset,
        &mut arm,
        board.revision(),
        &mut |_, _| poses += 1,
    );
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
    let expected: Vec<&str> = (0..3)
        .flat_map(|_| ["execute", "gripper close", "execute", "gripper open"])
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
