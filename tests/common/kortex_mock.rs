//! A mock Kortex server on loopback, written from the protocol notes (never
//! from Kinova's code): it speaks the framing, answers the calls a trajectory
//! dispatcher makes, checks what it is sent (the call order, the session, the
//! BASE frame, the speeds, the finger id, the keep-alive gaps) and can be told
//! to fail (error frame, ABORT on trajectory k, dropped link, silence, a
//! validation report with errors, an arm in any state, a refused login, old
//! or no firmware, a missed grasp, stuck fingers, a slow validation, no end
//! reported, notifications keyed otherwise).
//! Simulated motion: each pose asked for advances the arm `step` seconds
//! along the waypoints; each finger position asked for moves the fingers
//! `FINGER_STEP` towards where they go (a cube stops a close at `HOLDING_AT`).
//! Shared by tests/kortex_mock.rs and tests/stack_kortex.rs.

use ibc_dmp::arm::kortex::frame::{self, FrameInfo, MessageInfo, Packet};
use ibc_dmp::arm::kortex::framing;
use ibc_dmp::arm::kortex::messages as m;
use prost::Message;
use std::net::{TcpListener, TcpStream};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The frame types of the notes (MSG_FRAME_REQUEST 1, RESPONSE 3,
/// NOTIFICATION 5), written here from the notes, not taken from the client.
const FRAME_TYPE_REQUEST: u8 = 1;
const FRAME_TYPE_RESPONSE: u8 = 3;
const FRAME_TYPE_NOTIFICATION: u8 = 5;

pub const USER: &str = "op-user-7731";
pub const PASSWORD: &str = "pw-Zq9-secret";
pub const SESSION: u16 = 42;
pub const HANDLE: u32 = 7;
/// The header's message id of a notification from an arm that keys the
/// header otherwise (`Fault::PayloadKeyed`).
pub const OTHER_KEY: u16 = 0xbeef;
/// What the arm reports as its firmware bundle, new and old.
pub const FIRMWARE: &str = "2.6.0";
pub const OLD_FIRMWARE: &str = "2.2.1";
/// How far the fingers move per reading of their position (0 open .. 1 closed).
pub const FINGER_STEP: f64 = 0.2;
/// Where the fingers rest at the start (closed on nothing in particular).
pub const FINGERS_AT_START: f64 = 0.55;
/// Where a cube stops a close; where a close on nothing ends.
pub const HOLDING_AT: f64 = 0.6;
pub const CLOSED_ON_NOTHING: f64 = 0.98;
/// How long a slow arm takes to validate a list (`Fault::SlowValidation`).
pub const SLOW: Duration = Duration::from_secs(5);

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    None,
    ErrorFrame(usize),
    Abort(usize),
    Drop(usize),
    Silence(usize),
    Invalid(usize),
    /// GetArmState reports this state (Common.proto ArmState).
    State(i32),
    BadLogin,
    /// An error frame on trajectory k whose text is `hostile_text()`.
    Hostile(usize),
    /// Measured poses of NaN once trajectory k moves.
    NanPose(usize),
    /// `FLOOD` notifications of about 1 MB each on the action handle, after
    /// each ActionTopic.
    Flood,
    /// The first pose asked for once trajectory k moves is answered only after
    /// an ApplyEmergencyStop (an arm slow to answer): `Seen::estop_while_held`.
    HoldPose(usize),
    /// The k-th pose asked for while nothing moves (counted from 1) is
    /// answered only after an ApplyEmergencyStop: `Seen::estop_while_held`.
    HoldIdlePose(usize),
    /// Answers as the project's first guesses did (a response is frame type 2):
    /// a client of the public framing hears no reply.
    OldFraming,
    /// The link drops at the k-th GetArmState (counted from 1) of a session
    /// that runs nothing: a cable pulled while the arm is idle.
    DropIdle(usize),
    /// The k-th close of the gripper (0-based) finds no cube.
    MissedGrasp(usize),
    /// The fingers never move.
    StuckFingers,
    /// The firmware bundle is `OLD_FIRMWARE`.
    OldFirmware,
    /// GetFirmwareBundleVersions is answered UNSUPPORTED_METHOD.
    NoFirmware,
    /// ValidateWaypointList is answered after `SLOW`.
    SlowValidation,
    /// Trajectory k reports ACTION_START, then nothing.
    NoEnd(usize),
    /// Notifications carry the handle in the payload only: the header's
    /// message id is `OTHER_KEY`.
    PayloadKeyed,
    /// Notifications carry the handle in the header only.
    HeaderKeyed,
}

/// Notifications a flooding arm pushes per trajectory (about 1 MB each).
pub const FLOOD: usize = 150;

/// An arm's error text that quotes the credentials, garbles a terminal
/// (escape, BEL, NUL) and runs to 900 kB.
pub fn hostile_text() -> String {
    format!(
        "login failed for {USER} with password {PASSWORD}\u{1b}[2J\u{7}\0{}",
        "x".repeat(900_000)
    )
}

#[derive(Default)]
pub struct Seen {
    pub calls: Vec<String>,
    pub violations: Vec<String>,
    pub gripper: Vec<f32>,
    /// Where the fingers were at each ExecuteWaypointTrajectory.
    pub fingers_at_execute: Vec<f64>,
    /// How many finger readings the client took after each gripper command.
    pub finger_readings: Vec<usize>,
    /// Measured poses asked for between each trajectory's end notification and its Unsubscribe.
    pub poses_after_end: Vec<usize>,
    /// Where the tool was when each trajectory ended (or aborted).
    pub ends: Vec<[f64; 3]>,
    /// ApplyEmergencyStop came while a held pose request waited (`Fault::HoldPose`).
    pub estop_while_held: bool,
    /// Told each call's name as it arrives (see `Mock::watch`).
    watcher: Option<std::sync::mpsc::Sender<String>>,
}

pub struct Mock {
    pub address: String,
    pub seen: Arc<Mutex<Seen>>,
    server: JoinHandle<()>,
}

impl Mock {
    pub fn start(fault: Fault) -> Mock {
        Mock::with_step(fault, 0.1)
    }

    /// Each pose asked for advances the arm `step` s (0.1 s is the real 10 Hz).
    pub fn with_step(fault: Fault, step: f64) -> Mock {
        Mock::with_sessions(fault, step, 1)
    }

    /// Serves `sessions` connections one after the other, each with `fault`.
    pub fn with_sessions(fault: Fault, step: f64, sessions: usize) -> Mock {
        Mock::sessions(&vec![fault; sessions], step)
    }

    /// Serves one connection per fault, one after the other (a link that
    /// drops, then the session opened again).
    pub fn sessions(faults: &[Fault], step: f64) -> Mock {
        Mock::sessions_at(faults, step, REST)
    }

    /// As `sessions`, the tool at rest at `rest`: x, y, z (m), theta_x,
    /// theta_y, theta_z (degrees) until a trajectory moves it.
    pub fn sessions_at(faults: &[Fault], step: f64, rest: [f64; 6]) -> Mock {
        let faults = faults.to_vec();
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let address = listener.local_addr().unwrap().to_string();
        let seen = Arc::new(Mutex::new(Seen::default()));
        let server = {
            let seen = Arc::clone(&seen);
            std::thread::spawn(move || {
                for fault in faults {
                    let (stream, _) = listener.accept().unwrap();
                    serve(stream, fault, step, rest, &seen);
                }
            })
        };
        Mock {
            address,
            seen,
            server,
        }
    }

    /// Waits for the client to hang up; what the server saw.
    /// Each call's name from now on, as it arrives: a test waits on these.
    pub fn watch(&self) -> std::sync::mpsc::Receiver<String> {
        let (tx, rx) = std::sync::mpsc::channel();
        self.seen.lock().unwrap().watcher = Some(tx);
        rx
    }

    pub fn finish(self) -> Seen {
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
    /// The last waypoint's theta_z: the tool turns to it by the end.
    turn_to: f32,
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

pub fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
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

/// Where the tool rests until a trajectory moves it (x, y, z, theta_x, theta_y, theta_z).
/// At HOME, where the stacking plans start (`stack::plan::HOME`).
pub const REST: [f64; 6] = [0.356, 0.106, 0.277, 180.0, 0.0, 0.0];

fn serve(mut stream: TcpStream, fault: Fault, step: f64, rest: [f64; 6], seen: &Mutex<Seen>) {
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
    let mut at_rest = [rest[0], rest[1], rest[2]];
    let [theta_x, theta_y] = [rest[3], rest[4]].map(|v| v as f32);
    let mut theta_z = rest[5] as f32;
    let mut held: Option<Packet> = None;
    let mut hold = matches!(fault, Fault::HoldPose(_));
    let mut states_asked = 0;
    let mut idle_poses = 0;
    // The fingers: where they are, where they go, how many closes so far.
    let mut fingers = FINGERS_AT_START;
    let mut fingers_to = FINGERS_AT_START;
    let mut closes = 0;
    let mut poses_after_end: Option<usize> = None;
    let violation = |s: String| seen.lock().unwrap().violations.push(s);
    while let Ok(p) = frame::read(&mut stream) {
        let name = m::rpc_named(p.service.service_id, p.service.function_id).map_or_else(
            || format!("unknown {:?}", p.service),
            |r| r.name.to_string(),
        );
        {
            let mut seen = seen.lock().unwrap();
            seen.calls.push(name.clone());
            if let Some(w) = &seen.watcher {
                let _ = w.send(name.clone());
            }
        }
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
                    let e = framing::Error {
                        error_code: 1,
                        error_sub_code: 12,
                        error_sub_string: hostile_text(),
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
                if fault == Fault::OldFraming {
                    let old = Packet {
                        frame: FrameInfo::new(2),
                        ..p.clone()
                    };
                    let _ = frame::write(&mut stream, &old);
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
                states_asked += 1;
                if fault == Fault::DropIdle(states_asked) && motion.is_none() {
                    break;
                }
                let state = match fault {
                    Fault::State(s) => s,
                    _ => m::ARM_STATE_SERVOING_READY,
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
            "Base.GetFirmwareBundleVersions" if fault == Fault::NoFirmware => {
                let e = framing::Error {
                    error_code: 3,
                    error_sub_code: 5,
                    error_sub_string: String::new(),
                };
                let r = Packet {
                    frame: FrameInfo {
                        error_code: 3,
                        sub_error_code: 5,
                        ..FrameInfo::new(FRAME_TYPE_RESPONSE)
                    },
                    payload: e.encode_to_vec(),
                    ..p.clone()
                };
                let _ = frame::write(&mut stream, &r);
            }
            "Base.GetFirmwareBundleVersions" => {
                let version = if fault == Fault::OldFirmware {
                    OLD_FIRMWARE
                } else {
                    FIRMWARE
                };
                let v = m::FirmwareBundleVersions {
                    main_bundle_version: version.into(),
                    components_versions: vec![m::FirmwareComponentVersion {
                        name: "base".into(),
                        version: version.into(),
                        device_id: 1,
                    }],
                };
                reply(&mut stream, &p, v.encode_to_vec());
            }
            "Base.GetMeasuredGripperMovement" => {
                let r = m::GripperRequest::decode(p.payload.as_slice()).unwrap_or_default();
                if r.mode != m::GRIPPER_POSITION {
                    violation(format!("GetMeasuredGripperMovement mode {}", r.mode));
                }
                if fault != Fault::StuckFingers {
                    let left = fingers_to - fingers;
                    fingers = if left.abs() <= FINGER_STEP {
                        fingers_to
                    } else {
                        fingers + FINGER_STEP.copysign(left)
                    };
                }
                if let Some(n) = seen.lock().unwrap().finger_readings.last_mut() {
                    *n += 1;
                }
                let g = m::Gripper {
                    finger: vec![m::Finger {
                        finger_identifier: 1,
                        value: fingers as f32,
                    }],
                };
                reply(&mut stream, &p, g.encode_to_vec());
            }
            "Base.ValidateWaypointList" => {
                if fault == Fault::SlowValidation {
                    std::thread::sleep(SLOW);
                    last_sign_of_life = Instant::now();
                }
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
                if fingers != fingers_to {
                    violation(format!(
                        "ExecuteWaypointTrajectory while the fingers move (at {fingers:.2}, going to {fingers_to:.2})"
                    ));
                }
                seen.lock().unwrap().fingers_at_execute.push(fingers);
                let k = trajectory;
                trajectory += 1;
                match fault {
                    Fault::ErrorFrame(j) | Fault::Hostile(j) if j == k => {
                        let e = framing::Error {
                            error_code: 1,
                            error_sub_code: m::CONTROL_OUTSIDE_WORKSPACE,
                            error_sub_string: if fault == Fault::Hostile(j) {
                                hostile_text()
                            } else {
                                "target out of reach".into()
                            },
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
                // From where the tool is, as a real arm moves.
                let mut points = vec![at_rest];
                let mut speed = 0.5;
                let mut turn_to = theta_z;
                for w in &list.waypoints {
                    if let Some(m::WaypointKind::CartesianWaypoint(c)) = &w.kind {
                        let q = c.pose.unwrap_or_default();
                        points.push([f64::from(q.x), f64::from(q.y), f64::from(q.z)]);
                        speed = f64::from(c.maximum_linear_velocity);
                        turn_to = q.theta_z;
                    }
                }
                motion = Some(Motion {
                    points,
                    speed,
                    t: 0.0,
                    abort: fault == Fault::Abort(k),
                    ended: false,
                    turn_to,
                });
                reply(&mut stream, &p, vec![]);
            }
            "Base.GetMeasuredCartesianPose"
                if motion.is_none() && {
                    idle_poses += 1;
                    matches!(fault, Fault::HoldIdlePose(k) if idle_poses == k)
                } =>
            {
                held = Some(p.clone());
            }
            "Base.GetMeasuredCartesianPose"
                if hold
                    && motion.is_some()
                    && matches!(fault, Fault::HoldPose(j) if trajectory == j + 1) =>
            {
                hold = false;
                held = Some(p.clone());
            }
            "Base.ApplyEmergencyStop" if held.is_some() => {
                seen.lock().unwrap().estop_while_held = true;
                reply(&mut stream, &p, vec![]);
                let pose = m::Pose {
                    x: at_rest[0] as f32,
                    y: at_rest[1] as f32,
                    z: at_rest[2] as f32,
                    theta_x,
                    theta_y,
                    theta_z,
                };
                reply(&mut stream, &held.take().unwrap(), pose.encode_to_vec());
            }
            "Base.GetMeasuredCartesianPose" => {
                if let Some(n) = poses_after_end.as_mut() {
                    *n += 1;
                }
                let mut event = None;
                if let Some(mo) = motion.as_mut() {
                    mo.t += step;
                    let length = mo.length();
                    let s = (mo.t * mo.speed).min(length);
                    at_rest = mo.at(s);
                    let end = if mo.abort { 0.5 * length } else { length };
                    if fault == Fault::NoEnd(trajectory - 1) {
                        // ACTION_START at the first pose, then nothing.
                        if !mo.ended {
                            event = Some(m::ACTION_START);
                        }
                        mo.ended = true;
                    } else if s >= end && !mo.ended {
                        mo.ended = true;
                        poses_after_end = Some(0);
                        seen.lock().unwrap().ends.push(at_rest);
                        if !mo.abort {
                            theta_z = mo.turn_to;
                        }
                        event = Some(if mo.abort {
                            m::ACTION_ABORT
                        } else {
                            m::ACTION_END
                        });
                    }
                }
                let nan = matches!(fault, Fault::NanPose(j) if trajectory == j + 1);
                let pose = m::Pose {
                    x: if nan { f32::NAN } else { at_rest[0] as f32 },
                    y: at_rest[1] as f32,
                    z: at_rest[2] as f32,
                    theta_x,
                    theta_y,
                    theta_z,
                };
                reply(&mut stream, &p, pose.encode_to_vec());
                if let Some(e) = event {
                    let n = Packet {
                        frame: FrameInfo::new(FRAME_TYPE_NOTIFICATION),
                        message: MessageInfo {
                            session_id: SESSION,
                            message_id: if fault == Fault::PayloadKeyed {
                                OTHER_KEY
                            } else {
                                HANDLE as u16
                            },
                        },
                        payload: m::ActionNotification {
                            action_event: e,
                            handle: (fault != Fault::HeaderKeyed)
                                .then_some(m::ActionHandle { identifier: HANDLE }),
                            abort_details: if e == m::ACTION_ABORT {
                                m::CONTROL_OUTSIDE_WORKSPACE
                            } else {
                                0
                            },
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
                if fault == Fault::Flood {
                    let n = Packet {
                        frame: FrameInfo::new(FRAME_TYPE_NOTIFICATION),
                        message: MessageInfo {
                            session_id: SESSION,
                            message_id: HANDLE as u16,
                        },
                        payload: vec![0x55; 1_000_000],
                        ..p.clone()
                    };
                    for _ in 0..FLOOD {
                        let _ = frame::write(&mut stream, &n);
                    }
                }
            }
            "Base.SendGripperCommand" => {
                let c = m::GripperCommand::decode(p.payload.as_slice()).unwrap_or_default();
                if c.mode != m::GRIPPER_POSITION {
                    violation(format!("gripper mode {}", c.mode));
                }
                let finger = c.gripper.and_then(|g| g.finger.first().copied());
                // Kinova's examples name the Robotiq 2F-85's finger 1.
                if finger.map(|f| f.finger_identifier) != Some(1) {
                    violation(format!("gripper finger {finger:?}"));
                }
                let v = finger.map_or(-1.0, |f| f.value);
                {
                    let mut seen = seen.lock().unwrap();
                    seen.gripper.push(v);
                    seen.finger_readings.push(0);
                }
                fingers_to = if v < 0.5 {
                    0.0
                } else {
                    closes += 1;
                    if fault == Fault::MissedGrasp(closes - 1) {
                        CLOSED_ON_NOTHING
                    } else {
                        HOLDING_AT.max(fingers)
                    }
                };
                reply(&mut stream, &p, vec![]);
            }
            "Base.Unsubscribe" => {
                motion = None;
                if let Some(n) = poses_after_end.take() {
                    seen.lock().unwrap().poses_after_end.push(n);
                }
                reply(&mut stream, &p, vec![]);
            }
            _ => reply(&mut stream, &p, vec![]),
        }
    }
    if session.is_some() && !closed && !matches!(fault, Fault::Drop(_) | Fault::DropIdle(_)) {
        violation("the client hung up without CloseSession".into());
    }
}
