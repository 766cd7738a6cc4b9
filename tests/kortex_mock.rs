//! A mock Kortex server on loopback, written from the protocol notes, and the
//! Kortex arm driven against it: the call order, the session, the BASE frame,
//! the speeds and the keep-alive gaps checked; faults injected (error frame,
//! ABORT on trajectory k, dropped link, silence, a validation report with
//! errors, an arm in fault, a refused login). Simulated motion: each pose
//! asked for advances the arm 0.1 s along the waypoints.

use ibc_dmp::arm::kortex::client::{Credentials, Timing};
use ibc_dmp::arm::kortex::frame::{self, FrameInfo, MessageInfo, Packet};
use ibc_dmp::arm::kortex::messages as m;
use ibc_dmp::arm::kortex::unverified::{
    self, FRAME_TYPE_NOTIFICATION, FRAME_TYPE_REQUEST, FRAME_TYPE_RESPONSE,
};
use ibc_dmp::arm::kortex::KortexArm;
use ibc_dmp::arm::{Arm, ArmError, Dispatch};
use prost::Message;
use std::net::{TcpListener, TcpStream};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

const USER: &str = "op-user-7731";
const PASSWORD: &str = "pw-Zq9-secret";
const SESSION: u16 = 42;
const HANDLE: u32 = 7;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Fault {
    None,
    ErrorFrame(usize),
    Abort(usize),
    Drop(usize),
    Silence(usize),
    Invalid(usize),
    InFault,
    BadLogin,
}

#[derive(Default)]
struct Seen {
    calls: Vec<String>,
    violations: Vec<String>,
    gripper: Vec<f32>,
}

struct Mock {
    address: String,
    seen: Arc<Mutex<Seen>>,
    server: JoinHandle<()>,
}

impl Mock {
    fn start(fault: Fault) -> Mock {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let address = listener.local_addr().unwrap().to_string();
        let seen = Arc::new(Mutex::new(Seen::default()));
        let server = {
            let seen = Arc::clone(&seen);
            std::thread::spawn(move || {
                let (stream, _) = listener.accept().unwrap();
                serve(stream, fault, &seen);
            })
        };
        Mock {
            address,
            seen,
            server,
        }
    }

    /// Waits for the client to hang up; what the server saw.
    fn finish(self) -> Seen {
        self.server.join().unwrap();
        Arc::try_unwrap(self.seen)
            .ok()
            .unwrap()
            .into_inner()
            .unwrap()
    }
}

struct Motion {
    points: Vec<[f64; 3]>,
    speed: f64,
    t: f64,
    abort: bool,
    ended: bool,
}

impl Motion {
    fn length(&self) -> f64 {
        self.points.windows(2).map(|w| dist(w[0], w[1])).sum()
    }
    fn at(&self, s: f64) -> [f64; 3] {
        let mut left = s;
        for w in self.points.windows(2) {
            let d = dist(w[0], w[1]);
            if left <= d && d > 0.0 {
                let f = left / d;
                return std::array::from_fn(|k| w[0][k] + f * (w[1][k] - w[0][k]));
            }
            left -= d;
        }
        *self.points.last().unwrap()
    }
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

fn reply(stream: &mut TcpStream, request: &Packet, payload: Vec<u8>) {
    let p = Packet {
        frame: FrameInfo::new(FRAME_TYPE_RESPONSE),
        payload,
        ..request.clone()
    };
    let _ = frame::write(stream, &p);
}

fn serve(mut stream: TcpStream, fault: Fault, seen: &Mutex<Seen>) {
    stream
        .set_read_timeout(Some(Duration::from_secs(20)))
        .unwrap();
    let mut session: Option<(u16, u32)> = None; // id, connection timeout (ms)
    let mut closed = false;
    let mut silent = false;
    let mut validated: Option<Vec<u8>> = None;
    let mut trajectory = 0;
    let mut motion: Option<Motion> = None;
    let mut last_sign_of_life = Instant::now();
    let mut at_rest = [0.0, 0.0, 0.3];
    let violation = |s: String| seen.lock().unwrap().violations.push(s);
    loop {
        let Ok(p) = frame::read(&mut stream) else {
            break;
        };
        let name = m::rpc_named(p.service.service_id, p.service.function_id).map_or_else(
            || format!("unknown {:?}", p.service),
            |r| r.name.to_string(),
        );
        seen.lock().unwrap().calls.push(name.clone());
        if p.frame.frame_type != FRAME_TYPE_REQUEST
            || p.frame.version != 1
            || p.service.version != 1
        {
            violation(format!(
                "{name}: bad frame info {:?} / {:?}",
                p.frame, p.service
            ));
        }
        if closed {
            violation(format!("{name} after CloseSession"));
        }
        if let Some((_, timeout)) = session {
            let gap = last_sign_of_life.elapsed();
            if gap > Duration::from_millis(u64::from(timeout)) {
                violation(format!("{name}: the link was quiet {gap:?}"));
            }
        }
        last_sign_of_life = Instant::now();
        match (session, name.as_str()) {
            (None, "Session.CreateSession") => {
                if p.message.session_id != 0 {
                    violation(format!(
                        "CreateSession with session id {}",
                        p.message.session_id
                    ));
                }
                let info = m::CreateSessionInfo::decode(p.payload.as_slice()).unwrap_or_default();
                if info.username != USER || info.password != PASSWORD {
                    violation("CreateSession without the credentials".into());
                }
                if fault == Fault::BadLogin {
                    let e = unverified::Error {
                        error_code: 1,
                        error_sub_code: 12,
                        error_sub_string: "login refused".into(),
                    };
                    let p = Packet {
                        frame: FrameInfo {
                            error_code: 1,
                            sub_error_code: 12,
                            ..FrameInfo::new(FRAME_TYPE_RESPONSE)
                        },
                        payload: e.encode_to_vec(),
                        ..p.clone()
                    };
                    let _ = frame::write(&mut stream, &p);
                    continue;
                }
                session = Some((SESSION, info.connection_inactivity_timeout));
                let r = Packet {
                    message: MessageInfo {
                        session_id: SESSION,
                        message_id: p.message.message_id,
                    },
                    ..p.clone()
                };
                reply(&mut stream, &r, vec![]);
                continue;
            }
            (None, _) => violation(format!("{name} before CreateSession")),
            (Some((id, _)), _) if p.message.session_id != id => {
                violation(format!("{name} with session id {}", p.message.session_id))
            }
            _ => {}
        }
        if name == "Session.CloseSession" {
            closed = true;
        }
        if silent {
            continue;
        }
        match name.as_str() {
            "Base.GetArmState" => {
                let state = if fault == Fault::InFault {
                    m::ARM_STATE_IN_FAULT
                } else {
                    m::ARM_STATE_SERVOING_READY
                };
                reply(
                    &mut stream,
                    &p,
                    m::ArmStateInformation {
                        active_state: state,
                    }
                    .encode_to_vec(),
                );
            }
            "Base.ValidateWaypointList" => {
                let list = m::WaypointList::decode(p.payload.as_slice()).unwrap_or_default();
                for (i, w) in list.waypoints.iter().enumerate() {
                    match &w.kind {
                        Some(m::WaypointKind::CartesianWaypoint(c)) => {
                            if c.reference_frame != m::REFERENCE_FRAME_BASE {
                                violation(format!("waypoint {i}: frame {}", c.reference_frame));
                            }
                            if c.maximum_linear_velocity > 0.5 + 1e-6 {
                                violation(format!(
                                    "waypoint {i}: speed {}",
                                    c.maximum_linear_velocity
                                ));
                            }
                        }
                        _ => violation(format!("waypoint {i}: not Cartesian")),
                    }
                }
                let mut report = m::WaypointValidationReport::default();
                if fault == Fault::Invalid(trajectory) {
                    report.trajectory_error_report = Some(m::TrajectoryErrorReport {
                        trajectory_error_elements: vec![m::TrajectoryErrorElement {
                            error_type: m::OUTSIDE_WORKSPACE,
                            waypoint_index: 2,
                            message: "beyond reach".into(),
                            ..Default::default()
                        }],
                    });
                }
                validated = Some(p.payload.clone());
                reply(&mut stream, &p, report.encode_to_vec());
            }
            "Base.ExecuteWaypointTrajectory" => {
                if validated.take().as_deref() != Some(p.payload.as_slice()) {
                    violation("ExecuteWaypointTrajectory of a list not validated".into());
                }
                let k = trajectory;
                trajectory += 1;
                match fault {
                    Fault::ErrorFrame(j) if j == k => {
                        let e = unverified::Error {
                            error_code: 1,
                            error_sub_code: m::CONTROL_OUTSIDE_WORKSPACE,
                            error_sub_string: "target out of reach".into(),
                        };
                        let r = Packet {
                            frame: FrameInfo {
                                error_code: 1,
                                sub_error_code: m::CONTROL_OUTSIDE_WORKSPACE as u16,
                                ..FrameInfo::new(FRAME_TYPE_RESPONSE)
                            },
                            payload: e.encode_to_vec(),
                            ..p.clone()
                        };
                        let _ = frame::write(&mut stream, &r);
                        continue;
                    }
                    Fault::Drop(j) if j == k => break,
                    Fault::Silence(j) if j == k => {
                        silent = true;
                        continue;
                    }
                    _ => {}
                }
                let list = m::WaypointList::decode(p.payload.as_slice()).unwrap_or_default();
                let mut points = Vec::new();
                let mut speed = 0.5;
                for w in &list.waypoints {
                    if let Some(m::WaypointKind::CartesianWaypoint(c)) = &w.kind {
                        let q = c.pose.unwrap_or_default();
                        points.push([f64::from(q.x), f64::from(q.y), f64::from(q.z)]);
                        speed = f64::from(c.maximum_linear_velocity);
                    }
                }
                motion = Some(Motion {
                    points,
                    speed,
                    t: 0.0,
                    abort: fault == Fault::Abort(k),
                    ended: false,
                });
                reply(&mut stream, &p, vec![]);
            }
            "Base.GetMeasuredCartesianPose" => {
                let mut event = None;
                if let Some(mo) = motion.as_mut() {
                    mo.t += 0.1;
                    let length = mo.length();
                    let s = (mo.t * mo.speed).min(length);
                    at_rest = mo.at(s);
                    let end = if mo.abort { 0.5 * length } else { length };
                    if s >= end && !mo.ended {
                        mo.ended = true;
                        event = Some(if mo.abort {
                            m::ACTION_ABORT
                        } else {
                            m::ACTION_END
                        });
                    }
                }
                let pose = m::Pose {
                    x: at_rest[0] as f32,
                    y: at_rest[1] as f32,
                    z: at_rest[2] as f32,
                    theta_x: 180.0,
                    ..Default::default()
                };
                reply(&mut stream, &p, pose.encode_to_vec());
                if let Some(e) = event {
                    let n = Packet {
                        frame: FrameInfo::new(FRAME_TYPE_NOTIFICATION),
                        message: MessageInfo {
                            session_id: SESSION,
                            message_id: HANDLE as u16,
                        },
                        payload: m::ActionNotification {
                            action_event: e,
                            abort_details: 0,
                        }
                        .encode_to_vec(),
                        ..p.clone()
                    };
                    let _ = frame::write(&mut stream, &n);
                }
            }
            "Base.ActionTopic" => {
                reply(
                    &mut stream,
                    &p,
                    m::NotificationHandle { identifier: HANDLE }.encode_to_vec(),
                );
            }
            "Base.SendGripperCommand" => {
                let c = m::GripperCommand::decode(p.payload.as_slice()).unwrap_or_default();
                if c.mode != m::GRIPPER_POSITION {
                    violation(format!("gripper mode {}", c.mode));
                }
                let v = c
                    .gripper
                    .and_then(|g| g.finger.first().map(|f| f.value))
                    .unwrap_or(-1.0);
                seen.lock().unwrap().gripper.push(v);
                reply(&mut stream, &p, vec![]);
            }
            "Base.Unsubscribe" => {
                motion = None;
                reply(&mut stream, &p, vec![]);
            }
            _ => reply(&mut stream, &p, vec![]),
        }
    }
    if session.is_some() && !closed && !matches!(fault, Fault::Drop(_)) {
        violation("the client hung up without CloseSession".into());
    }
}

/// Generous timeouts, so that a busy machine never fails a call that the mock
/// answers: only the silence test waits for a timeout (a short one).
fn timing() -> Timing {
    Timing {
        call_timeout: Duration::from_secs(10),
        connection_timeout: Duration::from_secs(10),
        ..Timing::default()
    }
}

fn connect(mock: &Mock) -> KortexArm {
    connect_with(mock, timing())
}

fn connect_with(mock: &Mock, timing: Timing) -> KortexArm {
    let credentials = Credentials {
        user: USER.into(),
        password: PASSWORD.into(),
    };
    let mut arm = KortexArm::connect(&mock.address, credentials, timing).unwrap();
    arm.pose_every = Duration::from_millis(2);
    arm
}

fn trajectory(k: usize) -> Dispatch {
    let x = 0.3 + 0.05 * k as f64;
    Dispatch {
        label: format!("trajectory {k}"),
        positions: vec![[0.0, 0.0, 0.3], [x, 0.0, 0.3], [x, 0.2, 0.3], [x, 0.2, 0.1]],
        yaw: vec![0.0; 4],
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

#[test]
fn three_trajectories_run_in_kinovas_order_with_poses_along_the_waypoints() {
    let mock = Mock::start(Fault::None);
    let mut arm = connect(&mock);
    assert_eq!(arm.session_id(), SESSION);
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
    assert_eq!(seen.gripper, vec![1.0, 0.0, 1.0]);
}

#[test]
fn keep_alives_keep_a_quiet_session_within_the_connection_timeout() {
    let mock = Mock::start(Fault::None);
    let arm = connect(&mock);
    // Until the mock has seen four keep-alives (however long that takes here).
    let keep_alives = |m: &Mock| {
        let seen = m.seen.lock().unwrap();
        seen.calls
            .iter()
            .filter(|c| *c == "Session.KeepAlive")
            .count()
    };
    while keep_alives(&mock) < 4 {
        std::thread::sleep(Duration::from_millis(20));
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
    let (k, e, after, seen) = fault(Fault::InFault);
    assert_eq!(k, 0);
    assert!(
        matches!(&e, ArmError::Refused(s) if s.contains("ROBOT_IN_FAULT")),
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
        ..timing()
    };
    let (k, e, after, seen) = fault_with(Fault::Silence(0), short);
    assert_eq!(k, 0);
    assert!(e.to_string().contains("no reply within"), "{e}");
    closed_cleanly(&after, &seen);
}

#[test]
fn a_refused_login_names_the_code_and_never_the_credentials() {
    let mock = Mock::start(Fault::BadLogin);
    let credentials = Credentials {
        user: USER.into(),
        password: PASSWORD.into(),
    };
    no_secrets(&format!("{credentials:?}"));
    let e = KortexArm::connect(&mock.address, credentials, timing()).unwrap_err();
    let s = e.to_string();
    assert!(
        s.contains("INVALID_SESSION") && s.contains("Session.CreateSession"),
        "{s}"
    );
    no_secrets(&s);
    no_secrets(&format!("{e:?}"));
    let seen = mock.finish();
    assert_eq!(seen.calls, vec!["Session.CreateSession"]);
}
