//! The Kortex arm driven against the mock Kortex server (tests/common):
//! the call order, the session, the BASE frame, the speeds and the keep-alive
//! gaps checked; faults injected (error frame, ABORT on trajectory k, dropped
//! link, silence, a validation report with errors, an arm in fault, a refused
//! login); the gripper waited for, every arm state, the firmware, slow
//! validation, a missing end and notifications keyed otherwise (issue 33).

mod common;

use common::kortex_mock::{
    dist, Fault, Mock, Seen, CLOSED_ON_NOTHING, FIRMWARE, FLOOD, HOLDING_AT, OLD_FIRMWARE,
    PASSWORD, REST, SESSION, USER,
};
use ibc_dmp::arm::kortex::client::{Credentials, Timing};
use ibc_dmp::arm::kortex::codes;
use ibc_dmp::arm::kortex::link::HeldLink;
use ibc_dmp::arm::kortex::{KortexArm, LinkCheck};
use ibc_dmp::arm::{Arm, ArmError, Dispatch, Link};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// Generous timeouts, so that a busy machine never fails a call that the mock
/// answers: only the silence test waits for a timeout (a short one).
fn timing() -> Timing {
    Timing {
        call_timeout: Duration::from_secs(10),
        connection_timeout: Duration::from_secs(10),
        ..Timing::default()
    }
}

fn credentials() -> Credentials {
    Credentials {
        user: USER.into(),
        password: PASSWORD.into(),
    }
}

fn connect(mock: &Mock) -> KortexArm {
    connect_with(mock, timing())
}

fn connect_with(mock: &Mock, timing: Timing) -> KortexArm {
    let credentials = credentials();
    let mut arm = KortexArm::connect(&mock.address, credentials, timing).unwrap();
    arm.pose_every = Duration::from_millis(2);
    arm.gripper_every = Duration::from_millis(2);
    arm
}

/// From where the mock's tool rests, round and back there.
fn trajectory(k: usize) -> Dispatch {
    let x = 0.3 + 0.05 * k as f64;
    let [a, b, c] = [REST[0], REST[1], REST[2]];
    Dispatch {
        label: format!("trajectory {k}"),
        positions: vec![
            [a, b, c],
            [x, b, c],
            [x, b + 0.2, c],
            [x, b + 0.2, c - 0.15],
            [a, b, c],
        ],
        yaw: vec![0.0; 5],
        dt: 0.5,
        timeout: 5.0,
    }
}

fn no_secrets(s: &str) {
    assert!(
        !s.contains(PASSWORD) && !s.contains(USER),
        "credentials in: {s}"
    );
}

/// Text from the arm as shown: no control character, one bounded line.
fn fit_to_show(s: &str) {
    assert!(
        !s.chars().any(char::is_control),
        "control characters in: {s:?}"
    );
    assert!(s.len() < 1000, "{} bytes", s.len());
}

#[test]
fn three_trajectories_run_in_kinovas_order_with_poses_along_the_waypoints() {
    let mock = Mock::start(Fault::None);
    let mut arm = connect(&mock);
    assert_eq!(arm.session_id(), SESSION);
    arm.gripper(false).unwrap();
    for k in 0..3 {
        let d = trajectory(k);
        let mut seen = 0;
        let poses = arm.execute(&d, &mut |_| seen += 1).unwrap();
        assert_eq!(seen, poses.len());
        assert!(poses.len() > 3);
        let end = poses.last().unwrap().1;
        assert!(dist(end, *d.positions.last().unwrap()) < 1e-5, "{end:?}");
        arm.gripper(k % 2 == 0).unwrap();
    }
    no_secrets(&format!("{arm:?}"));
    drop(arm);
    let seen = mock.finish();
    assert!(seen.violations.is_empty(), "{:?}", seen.violations);
    assert_eq!(
        seen.calls.first().map(String::as_str),
        Some("Session.CreateSession")
    );
    assert_eq!(
        seen.calls.last().map(String::as_str),
        Some("Session.CloseSession")
    );
    let count = |n: &str| seen.calls.iter().filter(|c| *c == n).count();
    assert_eq!(count("Base.SetServoingMode"), 1);
    assert_eq!(count("Base.ExecuteWaypointTrajectory"), 3);
    assert_eq!(count("Base.Unsubscribe"), 3);
    assert_eq!(seen.gripper, vec![0.0, 1.0, 0.0, 1.0]);
}

#[test]
fn keep_alives_keep_a_quiet_session_within_the_connection_timeout() {
    let mock = Mock::start(Fault::None);
    let calls = mock.watch();
    let arm = connect(&mock);
    // Until the mock has seen four keep-alives (however long that takes here).
    let mut keep_alives = 0;
    while keep_alives < 4 {
        let call = calls
            .recv()
            .expect("the mock serves until the session closes");
        keep_alives += usize::from(call == "Session.KeepAlive");
    }
    drop(arm);
    let seen = mock.finish();
    assert!(seen.violations.is_empty(), "{:?}", seen.violations);
    let n = seen
        .calls
        .iter()
        .filter(|c| *c == "Session.KeepAlive")
        .count();
    assert!(n >= 4, "{n} keep-alives");
}

/// Runs trajectories 0..3 against a faulting mock; the error and what the
/// server saw after the call that faulted.
fn fault(f: Fault) -> (usize, ArmError, Vec<String>, Seen) {
    fault_with(f, timing())
}

fn fault_with(f: Fault, timing: Timing) -> (usize, ArmError, Vec<String>, Seen) {
    let mock = Mock::start(f);
    let mut arm = connect_with(&mock, timing);
    let mut failed = None;
    for k in 0..3 {
        if let Err(e) = arm.execute(&trajectory(k), &mut |_| {}) {
            failed = Some((k, e));
            break;
        }
    }
    let (k, e) = failed.expect("a fault");
    // Nothing more goes out once it faulted.
    assert!(arm.execute(&trajectory(k + 1), &mut |_| {}).is_err());
    assert!(arm.gripper(true).is_err());
    arm.stop();
    no_secrets(&e.to_string());
    drop(arm);
    let seen = mock.finish();
    let at = seen
        .calls
        .iter()
        .rposition(|c| c != "Session.CloseSession" && c != "Base.Stop" && c != "Session.KeepAlive")
        .unwrap();
    let after = seen.calls[at + 1..].to_vec();
    (k, e, after, seen)
}

fn closed_cleanly(after: &[String], seen: &Seen) {
    assert!(seen.violations.is_empty(), "{:?}", seen.violations);
    assert_eq!(
        after.iter().filter(|c| *c == "Base.Stop").count(),
        1,
        "{after:?}"
    );
    assert_eq!(
        after.last().map(String::as_str),
        Some("Session.CloseSession"),
        "{after:?}"
    );
}

#[test]
fn an_error_frame_stops_the_arm_names_the_code_and_closes_the_session() {
    let (k, e, after, seen) = fault(Fault::ErrorFrame(1));
    assert_eq!(k, 1);
    let s = e.to_string();
    assert!(
        s.contains("Base.ExecuteWaypointTrajectory") && s.contains("CONTROL_OUTSIDE_WORKSPACE"),
        "{s}"
    );
    closed_cleanly(&after, &seen);
}

#[test]
fn an_abort_on_trajectory_k_stops_there() {
    let (k, e, after, seen) = fault(Fault::Abort(2));
    assert_eq!(k, 2);
    assert!(
        matches!(&e, ArmError::Stopped { reason, .. } if reason.contains("ACTION_ABORT")),
        "{e}"
    );
    closed_cleanly(&after, &seen);
}

#[test]
fn a_validation_report_with_errors_refuses_before_anything_moves() {
    let (k, e, after, seen) = fault(Fault::Invalid(0));
    assert_eq!(k, 0);
    assert!(
        matches!(&e, ArmError::Refused(s) if s.contains("OUTSIDE_WORKSPACE") && s.contains("waypoint 2")),
        "{e}"
    );
    assert!(!seen
        .calls
        .iter()
        .any(|c| c == "Base.ExecuteWaypointTrajectory"));
    closed_cleanly(&after, &seen);
}

#[test]
fn an_arm_in_fault_is_refused() {
    let (k, e, after, seen) = fault(Fault::State(4));
    assert_eq!(k, 0);
    assert!(
        matches!(&e, ArmError::Refused(s) if s.contains("the arm is in IN_FAULT [4]: clear the fault")),
        "{e}"
    );
    closed_cleanly(&after, &seen);
}

#[test]
fn a_dropped_link_is_reported_and_nothing_more_is_tried() {
    let (k, e, after, seen) = fault(Fault::Drop(1));
    assert_eq!(k, 1);
    assert!(matches!(e, ArmError::Disconnected(_)), "{e}");
    assert!(seen.violations.is_empty(), "{:?}", seen.violations);
    assert!(after.is_empty(), "{after:?}");
}

#[test]
fn silence_times_out_then_stop_and_close_are_sent() {
    // The one test that waits for a timeout to fire: short enough to be quick,
    // long enough that the mock's answers to the calls before it always come first.
    let short = Timing {
        call_timeout: Duration::from_secs(3),
        trajectory_call_timeout: Duration::from_secs(3),
        ..timing()
    };
    let (k, e, after, seen) = fault_with(Fault::Silence(0), short);
    assert_eq!(k, 0);
    assert!(e.to_string().contains("no reply within"), "{e}");
    // The link answered before: the framing is not in doubt.
    assert!(!e.to_string().contains("framing"), "{e}");
    closed_cleanly(&after, &seen);
}

/// Issue 22: an arm answering in another framing (here the project's first
/// guess, a response of frame type 2) is a timeout that says what went out
/// and what came back, not only "no reply".
#[test]
fn replies_in_another_framing_are_named_in_the_timeout() {
    let mock = Mock::start(Fault::OldFraming);
    let credentials = credentials();
    let short = Timing {
        call_timeout: Duration::from_secs(2),
        ..timing()
    };
    let e = KortexArm::connect(&mock.address, credentials, short)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("Session.CreateSession: no reply within 2.0 s (1 frame(s) came back, of frame type 2, none a response in this layout; the request went out in the notes' framing (Header frame_info 1, message_info 2, service_info 3, payload_info 4; request frame type 1, response 3, notification 5)")
            && e.contains("src/arm/kortex/framing.rs"),
        "{e}"
    );
    assert_eq!(mock.finish().calls, vec!["Session.CreateSession"]);
}

#[test]
fn a_refused_login_names_the_code_and_never_the_credentials() {
    let mock = Mock::start(Fault::BadLogin);
    let credentials = credentials();
    no_secrets(&format!("{credentials:?}"));
    let e = KortexArm::connect(&mock.address, credentials, timing()).unwrap_err();
    let s = e.to_string();
    assert!(
        s.contains("INVALID_SESSION") && s.contains("Session.CreateSession"),
        "{s}"
    );
    // The refusal quotes the credentials, escapes and 900 kB (issue 21).
    no_secrets(&s);
    no_secrets(&format!("{e:?}"));
    fit_to_show(&s);
    assert!(s.contains("login failed for *** with password ***"), "{s}");
    let seen = mock.finish();
    assert_eq!(seen.calls, vec!["Session.CreateSession"]);
}

#[test]
fn a_hostile_error_text_is_scrubbed_escaped_and_bounded() {
    let (k, e, after, seen) = fault(Fault::Hostile(1));
    assert_eq!(k, 1);
    let s = e.to_string();
    no_secrets(&s);
    fit_to_show(&s);
    assert!(s.contains("with password ***\\u{1b}[2J\\u{7}\\0xxx"), "{s}");
    closed_cleanly(&after, &seen);
}

#[test]
fn a_measured_pose_that_is_not_finite_stops_the_arm_and_says_so() {
    let (k, e, after, seen) = fault(Fault::NanPose(1));
    assert_eq!(k, 1);
    assert!(
        matches!(&e, ArmError::Stopped { reason, .. } if reason.contains("not finite") && reason.contains("NaN")),
        "{e}"
    );
    closed_cleanly(&after, &seen);
}

/// The process's peak resident memory (kB), from /proc.
fn peak_kb() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    let line = status.lines().find(|l| l.starts_with("VmHWM:")).unwrap();
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

#[test]
fn a_flood_of_notifications_is_dropped_past_a_bounded_queue() {
    // 150 MB of notifications before each trajectory: the client keeps a few kB.
    let before = peak_kb();
    let mock = Mock::start(Fault::Flood);
    let mut arm = connect(&mock);
    for k in 0..2 {
        let poses = arm.execute(&trajectory(k), &mut |_| {}).unwrap();
        let end = poses.last().unwrap().1;
        assert!(dist(end, *trajectory(k).positions.last().unwrap()) < 1e-5);
    }
    drop(arm);
    let seen = mock.finish();
    assert!(seen.violations.is_empty(), "{:?}", seen.violations);
    let grown_mb = peak_kb().saturating_sub(before) / 1024;
    assert!(
        grown_mb < (FLOOD / 3) as u64,
        "the peak grew {grown_mb} MB under {FLOOD} MB of notifications"
    );
}

#[test]
fn a_trajectory_whose_sent_list_is_not_finite_is_refused_and_nothing_is_sent() {
    // Issue 21: yaw 1e308 thinned to the two ends with theta_z = inf.
    let mock = Mock::start(Fault::None);
    let mut arm = connect(&mock);
    let mut d = trajectory(0);
    d.yaw = vec![0.0, 1e308, 1e308, 1e308, 1e308];
    let mut poses = 0;
    let e = arm.execute(&d, &mut |_| poses += 1).unwrap_err();
    assert!(
        matches!(&e, ArmError::Refused(s) if s.contains("not sent") && s.contains("trajectory 0")),
        "{e}"
    );
    assert_eq!(poses, 0);
    // Nothing more on this session either.
    assert!(arm.execute(&trajectory(1), &mut |_| {}).is_err());
    drop(arm);
    let seen = mock.finish();
    assert!(seen.violations.is_empty(), "{:?}", seen.violations);
    let sent: Vec<&String> = seen
        .calls
        .iter()
        .filter(|c| *c != "Session.KeepAlive")
        .collect();
    assert_eq!(sent, ["Session.CreateSession", "Session.CloseSession"]);
}

/// A held link to `address`, and every state it reports, in order.
fn held(address: &str, estop: &Arc<AtomicBool>) -> (HeldLink, std::sync::mpsc::Receiver<Link>) {
    let (tx, rx) = std::sync::mpsc::channel();
    let link = HeldLink::start(address.into(), credentials(), Arc::clone(estop), move |l| {
        let _ = tx.send(l);
    });
    (link, rx)
}

/// The next state reported that `pick` takes, skipping others (up to a minute).
fn next_state<T>(states: &std::sync::mpsc::Receiver<Link>, pick: impl Fn(&Link) -> Option<T>) -> T {
    loop {
        let link = states
            .recv_timeout(Duration::from_secs(60))
            .expect("the link reports");
        if let Some(t) = pick(&link) {
            return t;
        }
    }
}

fn up(link: &Link) -> Option<LinkCheck> {
    match link {
        Link::Up(check) => Some(check.clone()),
        _ => None,
    }
}

fn down(link: &Link) -> Option<(String, Option<f64>)> {
    match link {
        Link::Down { why, retry_in } => Some((why.clone(), *retry_in)),
        _ => None,
    }
}

/// Issue 22: a view's link opens at start and is held: the arm's state and
/// pose before any dispatch; a link dropped while idle is reported and opened
/// again on a new session.
#[test]
fn the_held_link_shows_the_arm_then_a_drop_then_the_link_up_again() {
    let mock = Mock::sessions(&[Fault::DropIdle(2), Fault::None], 0.1);
    let estop = Arc::new(AtomicBool::new(false));
    let (link, states) = held(&mock.address, &estop);
    assert_eq!(states.recv().unwrap(), Link::Connecting);
    let check = next_state(&states, up);
    assert_eq!(check.session, SESSION);
    assert_eq!(check.state, "SERVOING_READY [7]");
    assert_eq!(check.firmware, format!("firmware {FIRMWARE}"));
    assert!(
        dist(check.position, [REST[0], REST[1], REST[2]]) < 1e-6,
        "{check:?}"
    );
    let (why, retry_in) = next_state(&states, down);
    assert!(why.contains("the link was lost"), "{why}");
    assert_eq!(retry_in, Some(0.0), "a lost link is opened again at once");
    next_state(&states, up);
    drop(link);
    let seen = mock.finish();
    assert!(seen.violations.is_empty(), "{:?}", seen.violations);
    let opened = seen.calls.iter().filter(|c| *c == "Session.CreateSession");
    assert_eq!(opened.count(), 2);
    assert_eq!(
        seen.calls.last().unwrap(),
        "Session.CloseSession",
        "closed when dropped"
    );
}

/// An arm that is not there is tried again with a growing wait; credentials
/// the arm refuses are shown (scrubbed) and not tried again.
#[test]
fn a_missing_arm_is_retried_with_backoff_and_a_refused_login_is_not() {
    let estop = Arc::new(AtomicBool::new(false));
    let closed = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let address = closed.local_addr().unwrap().to_string();
    drop(closed);
    let (link, states) = held(&address, &estop);
    let waits: Vec<Option<f64>> = (0..3).map(|_| next_state(&states, down).1).collect();
    assert_eq!(waits, [Some(0.5), Some(1.0), Some(2.0)]);
    drop(link);

    let mock = Mock::start(Fault::BadLogin);
    let (link, states) = held(&mock.address, &estop);
    let (why, retry_in) = next_state(&states, down);
    assert_eq!(retry_in, None);
    assert!(
        why.contains("cannot open a session") && why.contains("Session.CreateSession"),
        "{why}"
    );
    no_secrets(&why);
    let shown = Link::Down { why, retry_in }.to_string();
    assert!(
        shown.contains("restart with the right credentials"),
        "{shown}"
    );
    drop(link);
    let seen = mock.finish();
    let opened = seen.calls.iter().filter(|c| *c == "Session.CreateSession");
    assert_eq!(opened.count(), 1, "a refused login is not tried again");
}

/// An e-stop pressed while nothing runs reaches the arm too; the session it
/// ended is opened again.
#[test]
fn an_e_stop_while_idle_reaches_the_arm_and_the_link_comes_back() {
    let mock = Mock::with_sessions(Fault::None, 0.1, 2);
    let calls = mock.watch();
    let estop = Arc::new(AtomicBool::new(false));
    let (link, states) = held(&mock.address, &estop);
    next_state(&states, up);
    estop.store(true, Ordering::SeqCst);
    while calls.recv_timeout(Duration::from_secs(60)).expect("calls") != "Base.ApplyEmergencyStop" {
    }
    next_state(&states, up);
    drop(link);
    let seen = mock.finish();
    assert!(seen.violations.is_empty(), "{:?}", seen.violations);
    let stops = seen
        .calls
        .iter()
        .filter(|c| *c == "Base.ApplyEmergencyStop");
    assert_eq!(
        stops.count(),
        1,
        "once per press, not again on the new session"
    );
}

/// Issue 35: an e-stop pressed while the idle link waits on a pose request
/// the arm is slow to answer goes out at once, not after that call.
#[test]
fn an_e_stop_while_idle_does_not_wait_for_a_pose_request_in_flight() {
    let mock = Mock::sessions(&[Fault::HoldIdlePose(2), Fault::None], 0.1);
    let calls = mock.watch();
    let estop = Arc::new(AtomicBool::new(false));
    let (link, states) = held(&mock.address, &estop);
    next_state(&states, up);
    let next_call = || calls.recv_timeout(Duration::from_secs(60)).expect("calls");
    let mut poses = 0;
    while poses < 2 {
        poses += usize::from(next_call() == "Base.GetMeasuredCartesianPose");
    }
    estop.store(true, Ordering::SeqCst);
    while next_call() != "Base.ApplyEmergencyStop" {}
    next_state(&states, up);
    drop(link);
    let seen = mock.finish();
    assert!(seen.violations.is_empty(), "{:?}", seen.violations);
    assert!(seen.estop_while_held, "{:?}", seen.calls);
    let stops = seen
        .calls
        .iter()
        .filter(|c| *c == "Base.ApplyEmergencyStop");
    assert_eq!(stops.count(), 1, "{:?}", seen.calls);
}

/// Issue 33: the gripper is waited for. The mock's fingers move a step per
/// reading: the client reads them until they rest, so no trajectory starts
/// while they move (the mock calls that a violation), the first starts with
/// them open, a close on a cube stops short and one on nothing goes (nearly)
/// all the way.
#[test]
fn the_gripper_is_waited_for_until_the_fingers_rest_at_their_command() {
    let mock = Mock::start(Fault::MissedGrasp(1));
    let mut arm = connect(&mock);
    let mut grips = vec![arm.gripper(false).unwrap()];
    for k in 0..3 {
        arm.execute(&trajectory(k), &mut |_| {}).unwrap();
        grips.push(arm.gripper(k % 2 == 0).unwrap());
    }
    drop(arm);
    let fingers: Vec<f64> = grips.iter().map(|g| g.fingers).collect();
    let rounded: Vec<f64> = fingers
        .iter()
        .map(|f| (f * 100.0).round() / 100.0)
        .collect();
    assert_eq!(rounded, [0.0, HOLDING_AT, 0.0, CLOSED_ON_NOTHING]);
    let seen = mock.finish();
    assert!(seen.violations.is_empty(), "{:?}", seen.violations);
    assert_eq!(seen.fingers_at_execute, [0.0, HOLDING_AT, 0.0]);
    // Each command was followed by readings until two agreed.
    assert!(
        seen.finger_readings.iter().all(|&n| n >= 2),
        "{:?}",
        seen.finger_readings
    );
    // A plan makes of the last one: no cube held.
    let e = ibc_dmp::arm::grasp(true, grips[3], "red")
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("no cube held after closing on red: the fingers closed to 0.98"),
        "{e}"
    );
}

/// The measured wait per gripper command at the client's own reading rate
/// (printed with --nocapture for the notes).
#[test]
fn the_gripper_wait_per_command_at_the_default_reading_rate() {
    let mock = Mock::start(Fault::None);
    let mut arm = KortexArm::connect(&mock.address, credentials(), timing()).unwrap();
    let open = arm.gripper(false).unwrap();
    let close = arm.gripper(true).unwrap();
    let reopen = arm.gripper(false).unwrap();
    drop(arm);
    let seen = mock.finish();
    assert!(seen.violations.is_empty(), "{:?}", seen.violations);
    eprintln!(
        "gripper wait on the mock: open from {FINGERS:.2} {:.3} s, close on a cube {:.3} s, open {:.3} s; readings {:?}",
        open.seconds, close.seconds, reopen.seconds, seen.finger_readings,
        FINGERS = common::kortex_mock::FINGERS_AT_START
    );
    assert!(open.seconds > 0.0 && close.seconds > 0.0 && reopen.seconds > 0.0);
}

#[test]
fn fingers_that_never_rest_are_a_named_fault_and_the_arm_is_stopped() {
    let mock = Mock::start(Fault::StuckFingers);
    let mut arm = connect(&mock);
    arm.gripper_within = Duration::from_millis(200);
    let e = arm.gripper(false).unwrap_err().to_string();
    assert!(
        e.contains("the fingers did not come to rest within 0.2 s of the command to open")
            && e.contains("from 0.55 to 0.55"),
        "{e}"
    );
    assert!(arm.execute(&trajectory(0), &mut |_| {}).is_err());
    drop(arm);
    let seen = mock.finish();
    assert!(seen.violations.is_empty(), "{:?}", seen.violations);
    assert_eq!(seen.calls.iter().filter(|c| *c == "Base.Stop").count(), 1);
    assert!(!seen
        .calls
        .iter()
        .any(|c| c == "Base.ExecuteWaypointTrajectory"));
}

/// Every arm state but SERVOING_READY (Common.proto) is refused by name,
/// with what to do, before the gripper or a trajectory is sent; the link
/// check names it and says why a dispatch would be refused.
#[test]
fn every_state_but_servoing_ready_is_refused_by_name_before_anything_is_sent() {
    for state in codes::ARM_STATES
        .iter()
        .filter(|c| c.name != "SERVOING_READY")
    {
        let n = state.number as i32;
        let mock = Mock::start(Fault::State(n));
        let mut arm = connect(&mock);
        let check = arm.check_link().unwrap();
        let named = format!("{} [{n}]", state.name);
        assert_eq!(check.state, named);
        let why = check.refusal.clone().unwrap();
        assert_eq!(why, format!("the arm is in {named}: {}", state.hint));
        assert!(!Link::Up(check).ready());
        let e = arm.gripper(false).unwrap_err().to_string();
        assert!(e.contains(&why), "{e}");
        assert!(arm.execute(&trajectory(0), &mut |_| {}).is_err());
        drop(arm);
        let seen = mock.finish();
        assert!(seen.violations.is_empty(), "{:?}", seen.violations);
        for sent in [
            "Base.SendGripperCommand",
            "Base.SetServoingMode",
            "Base.ValidateWaypointList",
            "Base.ExecuteWaypointTrajectory",
        ] {
            assert!(
                !seen.calls.iter().any(|c| c == sent),
                "{named}: {sent} sent"
            );
        }
    }
    let e = fault(Fault::State(5)).1.to_string();
    assert!(
        e.contains(
            "the arm is in MAINTENANCE [5]: finish maintenance on the arm's web app, then retry"
        ),
        "{e}"
    );
}

/// The firmware is read when the link is checked (once per session): a new
/// one shown, an old one refused naming it and what is needed, one the arm
/// does not answer for shown as unknown and not refused.
#[test]
fn firmware_old_is_refused_unknown_is_shown_and_new_runs() {
    let mock = Mock::start(Fault::None);
    let mut arm = connect(&mock);
    let check = arm.check_link().unwrap();
    assert_eq!(check.firmware, format!("firmware {FIRMWARE}"));
    assert!(
        check
            .to_string()
            .contains("arm SERVOING_READY [7], firmware 2.6.0"),
        "{check}"
    );
    assert_eq!(check.refusal, None);
    arm.check_link().unwrap();
    arm.execute(&trajectory(0), &mut |_| {}).unwrap();
    drop(arm);
    let seen = mock.finish();
    let asked = seen
        .calls
        .iter()
        .filter(|c| *c == "Base.GetFirmwareBundleVersions");
    assert_eq!(asked.count(), 1, "once per session");

    let mock = Mock::start(Fault::OldFirmware);
    let mut arm = connect(&mock);
    let check = arm.check_link().unwrap();
    let why = check.refusal.clone().unwrap();
    assert!(
        why.contains(&format!("firmware {OLD_FIRMWARE} is older than 2.3"))
            && why.contains("ExecuteWaypointTrajectory")
            && why.contains("update the arm to firmware 2.3 or later"),
        "{why}"
    );
    let e = arm
        .execute(&trajectory(0), &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains(&why), "{e}");
    drop(arm);
    let seen = mock.finish();
    assert!(!seen.calls.iter().any(|c| c == "Base.ValidateWaypointList"));
    assert!(!seen.calls.iter().any(|c| c == "Base.SetServoingMode"));

    let mock = Mock::start(Fault::NoFirmware);
    let mut arm = connect(&mock);
    let check = arm.check_link().unwrap();
    assert!(
        check.firmware.starts_with(
            "firmware version unknown (Base.GetFirmwareBundleVersions: ERROR_DEVICE [3]"
        ) && check.firmware.contains("UNSUPPORTED_METHOD [5]"),
        "{}",
        check.firmware
    );
    assert_eq!(check.refusal, None);
    arm.execute(&trajectory(0), &mut |_| {}).unwrap();
    drop(arm);
    assert!(mock.finish().violations.is_empty());
}

/// A validation the arm takes 5 s over succeeds with the default timing
/// (10 s for validation and execution, as Kinova's Python API waits).
#[test]
fn a_validation_the_arm_takes_5_s_over_succeeds() {
    let mock = Mock::start(Fault::SlowValidation);
    let mut arm = connect_with(&mock, Timing::default());
    arm.execute(&trajectory(0), &mut |_| {}).unwrap();
    drop(arm);
    let seen = mock.finish();
    assert!(seen.violations.is_empty(), "{:?}", seen.violations);
}

/// A trajectory whose end never comes is stopped at its budget, saying what
/// was expected and what came instead.
#[test]
fn a_trajectory_without_an_end_is_stopped_saying_what_came_instead() {
    let mock = Mock::start(Fault::NoEnd(0));
    let mut arm = connect(&mock);
    let d = Dispatch {
        timeout: 0.5,
        ..trajectory(0)
    };
    let e = arm.execute(&d, &mut |_| {}).unwrap_err();
    let s = e.to_string();
    assert!(
        s.contains("within 0.5 s: expected ACTION_END or ACTION_ABORT, came instead: 1 notification(s) on handle 7: ACTION_START [4]"),
        "{s}"
    );
    drop(arm);
    let seen = mock.finish();
    assert!(seen.violations.is_empty(), "{:?}", seen.violations);
    assert_eq!(seen.calls.iter().filter(|c| *c == "Base.Stop").count(), 1);
}

/// Notifications routed by the payload's handle, the header as a second key:
/// an arm that keys the header otherwise (or only the header) ends each
/// trajectory at once. The trajectory ends at the first pose and the client
/// waits 10 s for a notification between poses: one it did not match would
/// run into the 5 s budget; matched, exactly one pose (where the arm came to
/// rest) is read after the end.
#[test]
fn notifications_keyed_only_in_the_payload_end_each_trajectory_at_once() {
    for keyed in [Fault::PayloadKeyed, Fault::HeaderKeyed, Fault::None] {
        let mock = Mock::with_step(keyed, 100.0);
        let mut arm = connect(&mock);
        arm.pose_every = Duration::from_secs(10);
        for k in 0..3 {
            arm.execute(&trajectory(k), &mut |_| {})
                .unwrap_or_else(|e| panic!("{keyed:?}: {e}"));
        }
        drop(arm);
        let seen = mock.finish();
        assert!(seen.violations.is_empty(), "{:?}", seen.violations);
        assert_eq!(seen.poses_after_end, [1, 1, 1], "{keyed:?}");
    }
}
