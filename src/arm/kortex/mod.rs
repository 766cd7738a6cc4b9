//! The Kinova Gen3 behind the `Arm` trait: the Kortex protocol, the session and the held link.
//! May import the rest of `arm`, `geom` and `util`.
//!
//! A Kinova Gen3 behind the `Arm` trait, over the Kortex protocol on TCP
//! 10000 (framing in `frame`, the unpublished parts in `framing`, the
//! messages in `messages`, the session in `client`, waypoint thinning in
//! `thin`). A trajectory goes Kinova's way: SetServoingMode once,
//! ValidateWaypointList, ActionTopic, ExecuteWaypointTrajectory, measured
//! poses at 10 Hz until ACTION_END or ACTION_ABORT, Unsubscribe. Any fault: Stop, CloseSession, nothing more.
//! Before anything is sent, the arm is checked ready (`ready`: its firmware,
//! its state); the gripper is a step of its own (`gripper`), waited for
//! until the fingers are still. Every code it answers with is named (`codes`).

pub mod client;
pub mod codes;
pub mod frame;
pub mod framing;
pub mod gripper;
pub mod link;
pub mod messages;
pub mod ready;
pub mod thin;

use super::{Arm, ArmError, Dispatch, Grip, Pose};
use crate::geom::distance;
use client::{Client, Credentials, KortexError, Scrub, Timing};
use messages as m;
use prost::Message;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::RecvTimeoutError;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The Gen3's Cartesian linear speed limit (m/s).
pub const MAX_LINEAR_VELOCITY: f64 = 0.5;
/// A trajectory is sent only with the tool this near its first waypoint (m):
/// twice epsilon_N, as a plan's next trajectory starts where the last ended.
pub const START_WITHIN: f64 = 0.02;

/// The waypoint list of one trajectory: its waypoints thinned (`thin`, 1 mm),
/// in BASE, gripper pointing down (theta_x 180, theta_y 0, theta_z the yaw in
/// degrees), one speed for the whole path (its length over its duration, at
/// most 0.5 m/s), duration 0. Blending a third of the shorter adjacent
/// segment, 0 at the ends and at most the thinning tolerance, so the path the
/// arm blends stays within 2 mm of the one the safety checks passed.
///
/// The list is judged as the arm would get it (`judge`): a trajectory whose
/// sent list is not finite or strays from the checked path is an error.
pub fn waypoint_list(d: &Dispatch) -> Result<m::WaypointList, String> {
    let shape = shape(d);
    let kept = thin::keep(&shape, thin::TOLERANCE);
    let list = thinned_list(d, &kept);
    judge(&shape, &kept, &list)?;
    Ok(list)
}

/// The gripper's yaw at waypoint `i` (the last one given past the end).
fn yaw_at(d: &Dispatch, i: usize) -> f64 {
    d.yaw.get(i).or(d.yaw.last()).copied().unwrap_or(0.0)
}

/// The path as thinned: position and yaw (as the arc of `thin::YAW_REACH`).
fn shape(d: &Dispatch) -> Vec<[f64; 4]> {
    d.positions
        .iter()
        .enumerate()
        .map(|(i, q)| [q[0], q[1], q[2], yaw_at(d, i) * thin::YAW_REACH])
        .collect()
}

fn thinned_list(d: &Dispatch, kept: &[usize]) -> m::WaypointList {
    let p: Vec<[f64; 3]> = kept.iter().map(|&i| d.positions[i]).collect();
    let seg = |i: usize| distance(p[i], p[i + 1]);
    let length: f64 = (0..p.len().saturating_sub(1)).map(seg).sum();
    let duration = d.duration();
    let speed = if duration > 0.0 {
        length / duration
    } else {
        MAX_LINEAR_VELOCITY
    };
    let speed = speed.clamp(1e-3, MAX_LINEAR_VELOCITY);
    let waypoints = kept
        .iter()
        .enumerate()
        .map(|(i, &step)| {
            let q = p[i];
            let blending = if i == 0 || i + 1 == p.len() {
                0.0
            } else {
                (seg(i - 1).min(seg(i)) / 3.0).min(thin::TOLERANCE)
            };
            m::Waypoint {
                name: format!("{} {step}", d.label),
                kind: Some(m::WaypointKind::CartesianWaypoint(m::CartesianWaypoint {
                    pose: Some(m::Pose {
                        x: q[0] as f32,
                        y: q[1] as f32,
                        z: q[2] as f32,
                        theta_x: 180.0,
                        theta_y: 0.0,
                        theta_z: yaw_at(d, step).to_degrees() as f32,
                    }),
                    reference_frame: m::REFERENCE_FRAME_BASE,
                    maximum_linear_velocity: speed as f32,
                    maximum_angular_velocity: 0.0,
                    blending_radius: blending as f32,
                })),
            }
        })
        .collect();
    m::WaypointList {
        waypoints,
        duration: 0.0,
        use_optimal_blending: false,
    }
}

/// The f32 rounding of a sent waypoint (m): well under a micrometre in the workspace.
const SENT_ROUNDING: f64 = 1e-6;

/// The list as the arm gets it against the checked path (`shape`, thinned to
/// `kept`): every number in it finite, every waypoint Cartesian and within the
/// thinning tolerance of its step, and every step within the tolerance of the
/// sent segment around it (positions and yaw): the sent path and the checked
/// one are never farther apart than that.
fn judge(shape: &[[f64; 4]], kept: &[usize], list: &m::WaypointList) -> Result<(), String> {
    let whole = kept.first() == Some(&0) && kept.last() == shape.len().checked_sub(1).as_ref();
    if !whole || list.waypoints.len() != kept.len() {
        return Err(format!(
            "{} waypoints to send for a path of {} steps: expected its ends and the points between that shape it",
            list.waypoints.len(),
            shape.len()
        ));
    }
    let mut sent = Vec::with_capacity(kept.len());
    for (i, w) in list.waypoints.iter().enumerate() {
        let Some(m::WaypointKind::CartesianWaypoint(c)) = &w.kind else {
            return Err(format!("waypoint {i}: expected a Cartesian waypoint"));
        };
        let pose = c.pose.unwrap_or_default();
        let numbers = [
            ("x", pose.x),
            ("y", pose.y),
            ("z", pose.z),
            ("theta_x", pose.theta_x),
            ("theta_y", pose.theta_y),
            ("theta_z", pose.theta_z),
            ("maximum_linear_velocity", c.maximum_linear_velocity),
            ("blending_radius", c.blending_radius),
        ];
        if let Some((name, v)) = numbers.iter().find(|(_, v)| !v.is_finite()) {
            return Err(format!(
                "waypoint {i} of {}: {name} {v}, expected a finite number",
                kept.len()
            ));
        }
        sent.push([
            f64::from(pose.x),
            f64::from(pose.y),
            f64::from(pose.z),
            f64::from(pose.theta_z).to_radians() * thin::YAW_REACH,
        ]);
    }
    let allowed = thin::TOLERANCE + SENT_ROUNDING;
    // Each sent waypoint at its step of the checked path...
    for (i, (&step, w)) in kept.iter().zip(&sent).enumerate() {
        let off = thin::off_segment(*w, shape[step], shape[step]);
        if !(0.0..=allowed).contains(&off) {
            return Err(format!(
                "waypoint {i} is {:.1} mm from step {step} of the checked path, expected at most {:.1} mm",
                off * 1e3,
                thin::TOLERANCE * 1e3
            ));
        }
    }
    // ...and each step near the sent segment around it (a lone waypoint: itself).
    let segments: Vec<(usize, usize, usize)> = if kept.len() == 1 {
        vec![(0, 0, 0)]
    } else {
        (0..kept.len() - 1)
            .map(|i| (kept[i], kept[i + 1], i))
            .collect()
    };
    for (from, to, i) in segments {
        let (a, b) = (sent[i], sent[(i + 1).min(sent.len() - 1)]);
        for (step, &point) in shape.iter().enumerate().take(to + 1).skip(from) {
            let off = thin::off_segment(point, a, b);
            // NaN is in no range.
            if !(0.0..=allowed).contains(&off) {
                return Err(format!(
                    "step {step} of the checked path is {:.1} mm from the path sent, expected at most {:.1} mm",
                    off * 1e3,
                    thin::TOLERANCE * 1e3
                ));
            }
        }
    }
    Ok(())
}

/// Events a timeout lists at most.
const EVENTS_SHOWN: usize = 5;

/// What came on the trajectory's handle instead of its end, one line.
fn heard_events(handle: u32, heard: &[i32]) -> String {
    if heard.is_empty() {
        return format!("no notification on handle {handle}");
    }
    let mut shown: Vec<String> = heard
        .iter()
        .take(EVENTS_SHOWN)
        .map(|&e| codes::action_event(e))
        .collect();
    if heard.len() > EVENTS_SHOWN {
        shown.push(format!("and {} more", heard.len() - EVENTS_SHOWN));
    }
    format!(
        "{} notification(s) on handle {handle}: {}",
        heard.len(),
        shown.join(", ")
    )
}

/// Validation errors listed at most; the rest are counted.
const REPORT_ERRORS_SHOWN: usize = 5;

/// The errors of a validation report, one line; the arm's own words in it
/// made fit to show (`client::Scrub`).
fn report_errors(r: &m::WaypointValidationReport, scrub: &Scrub) -> Option<String> {
    let elements = &r
        .trajectory_error_report
        .as_ref()?
        .trajectory_error_elements;
    if elements.is_empty() {
        return None;
    }
    let mut shown: Vec<String> = elements
        .iter()
        .take(REPORT_ERRORS_SHOWN)
        .map(|e| {
            format!(
                "waypoint {}: {} (value {}, allowed {}..{}){}",
                e.waypoint_index,
                m::trajectory_error_name(e.error_type),
                e.error_value,
                e.min_value,
                e.max_value,
                if e.message.is_empty() {
                    String::new()
                } else {
                    format!(": {}", scrub.text(&e.message))
                }
            )
        })
        .collect();
    if elements.len() > REPORT_ERRORS_SHOWN {
        shown.push(format!("and {} more", elements.len() - REPORT_ERRORS_SHOWN));
    }
    Some(shown.join("; "))
}

/// What `KortexArm::check_link` found.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, ts_rs::TS)]
pub struct LinkCheck {
    pub session: u16,
    /// The arm state by name and number ("SERVOING_READY [7]").
    #[allow(rustdoc::broken_intra_doc_links)] // the page's types carry this text as it is
    pub state: String,
    /// "firmware 2.6.0", or "firmware version unknown (why)".
    pub firmware: String,
    /// Why no trajectory is sent to the arm as it is now, and what to do;
    /// null when it is ready.
    pub refusal: Option<String>,
    /// The tool's measured position (m, base frame).
    pub position: [f64; 3],
    /// Its orientation: theta_x, theta_y, theta_z (degrees, Kortex's convention).
    pub rotation: [f64; 3],
}

impl LinkCheck {
    /// The tool's pose it measured.
    pub fn pose(&self) -> crate::geom::Pose {
        crate::geom::Pose {
            translation: self.position,
            rotation: self.rotation,
        }
    }
}

impl std::fmt::Display for LinkCheck {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [x, y, z] = self.position;
        write!(
            f,
            "session {}, arm {}, {}, tool at x {x:.3} y {y:.3} z {z:.3} m",
            self.session, self.state, self.firmware
        )?;
        match &self.refusal {
            Some(why) => write!(f, "; not ready: {why}"),
            None => Ok(()),
        }
    }
}

pub struct KortexArm {
    client: Client,
    /// GetMeasuredCartesianPose this often (10 Hz on the arm).
    pub pose_every: Duration,
    /// Set by the operator's e-stop (`watch_estop`); checked at every measured pose.
    estop: Option<Arc<AtomicBool>>,
    servoing_set: bool,
    /// The firmware bundle the arm reported, read once per session.
    firmware: Option<ready::Firmware>,
    /// GetMeasuredGripperMovement this often while the fingers move.
    pub gripper_every: Duration,
    /// Fingers not at rest this long after a command are a fault.
    pub gripper_within: Duration,
    /// Trajectories sent, including a faulted one.
    pub executed: usize,
}

impl std::fmt::Debug for KortexArm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KortexArm")
            .field("client", &self.client)
            .field("executed", &self.executed)
            .finish_non_exhaustive()
    }
}

/// Where in a trajectory a fault came: before the arm moved, or after `at` s.
enum Phase {
    Before,
    Moving(f64),
}

fn arm_error(e: KortexError, phase: Phase) -> ArmError {
    match (e, phase) {
        (
            e @ (KortexError::Disconnected(_)
            | KortexError::Closed(_)
            | KortexError::Timeout { .. }),
            _,
        ) => ArmError::Disconnected(e.to_string()),
        (e, Phase::Before) => ArmError::Refused(e.to_string()),
        (e, Phase::Moving(at)) => ArmError::Stopped {
            at,
            reason: e.to_string(),
        },
    }
}

impl KortexArm {
    /// Opens a session with the arm at "HOST:PORT".
    pub fn connect(
        address: &str,
        credentials: Credentials,
        timing: Timing,
    ) -> Result<KortexArm, KortexError> {
        Ok(KortexArm {
            client: Client::connect(address, credentials, timing)?,
            pose_every: Duration::from_millis(100),
            estop: None,
            servoing_set: false,
            firmware: None,
            gripper_every: gripper::POLL_EVERY,
            gripper_within: gripper::WITHIN,
            executed: 0,
        })
    }

    pub fn session_id(&self) -> u16 {
        self.client.session_id()
    }

    pub fn is_closed(&self) -> bool {
        self.client.is_closed()
    }

    /// CloseSession; nothing more goes out on this session.
    pub fn close(&mut self) {
        self.client.close();
    }

    /// After a fault: Stop (a lost link refuses it at once), CloseSession,
    /// and nothing more on this session.
    fn fail(&mut self, e: ArmError) -> ArmError {
        if !self.client.is_closed() {
            let _ = self.client.call_within::<_, m::Empty>(
                m::STOP,
                &m::Empty {},
                Duration::from_millis(500),
            );
        }
        self.client.close();
        e
    }

    /// The operator's e-stop: it sends ApplyEmergencyStop the moment it is
    /// pressed, whatever call is in flight; the trajectory's loop sees it at
    /// its next pose and ends the session.
    pub fn watch_estop(&mut self, pressed: Arc<AtomicBool>) {
        self.client.watch_estop(Arc::clone(&pressed));
        self.estop = Some(pressed);
    }

    /// ApplyEmergencyStop (unless the watcher sent it), then the session closes.
    pub fn emergency_stop(&mut self) {
        if !self.client.is_closed() {
            self.client.emergency_stop();
        }
        self.client.close();
    }

    /// The link checked, nothing moved: the arm's state, its firmware (read
    /// once per session), whether a trajectory would be sent, and its
    /// measured pose.
    pub fn check_link(&mut self) -> Result<LinkCheck, ArmError> {
        let firmware = self.firmware()?;
        let state = self.arm_state()?;
        let (_, position, rotation) = self.tool(Instant::now())?;
        Ok(LinkCheck {
            session: self.session_id(),
            state: codes::arm_state(state),
            firmware: firmware.to_string(),
            refusal: firmware
                .refusal()
                .or_else(|| codes::arm_state_refusal(state)),
            position,
            rotation,
        })
    }

    /// Servoing mode (once) and validation: nothing has moved.
    fn prepare(&mut self, list: &m::WaypointList) -> Result<(), KortexError> {
        if !self.servoing_set {
            let mode = m::ServoingModeInformation {
                servoing_mode: m::SINGLE_LEVEL_SERVOING,
            };
            self.client
                .call::<_, m::Empty>(m::SET_SERVOING_MODE, &mode)?;
            self.servoing_set = true;
        }
        let report: m::WaypointValidationReport = self.client.call_within(
            m::VALIDATE_WAYPOINT_LIST,
            list,
            self.client.timing().trajectory_call_timeout,
        )?;
        if let Some(errors) = report_errors(&report, self.client.scrub()) {
            return Err(KortexError::Rpc {
                rpc: m::VALIDATE_WAYPOINT_LIST.name,
                code: 0,
                sub_code: 0,
                detail: errors,
            });
        }
        Ok(())
    }

    fn estop_pressed(&self) -> bool {
        self.estop
            .as_ref()
            .is_some_and(|e| e.load(Ordering::SeqCst))
    }

    /// The measured pose; one that is not finite is a fault.
    fn measured(&self, start: Instant) -> Result<Pose, ArmError> {
        self.tool(start).map(|(at, position, _)| (at, position))
    }

    /// The tool's measured pose at `start.elapsed()` s: position (m) and
    /// orientation (theta_x, theta_y, theta_z, degrees). Not finite is a fault.
    fn tool(&self, start: Instant) -> Result<(f64, [f64; 3], [f64; 3]), ArmError> {
        let p: m::Pose = self
            .client
            .call(m::GET_MEASURED_CARTESIAN_POSE, &m::Empty {})
            .map_err(|e| arm_error(e, Phase::Moving(start.elapsed().as_secs_f64())))?;
        let at = start.elapsed().as_secs_f64();
        let position = [p.x, p.y, p.z].map(f64::from);
        let rotation = [p.theta_x, p.theta_y, p.theta_z].map(f64::from);
        if !position.iter().chain(&rotation).all(|v| v.is_finite()) {
            return Err(super::not_finite(at, position));
        }
        Ok((at, position, rotation))
    }

    /// The arm goes from where it is to the first waypoint along a path no
    /// check saw: a trajectory is sent only when that is at most `START_WITHIN`.
    fn starts_here(&self, d: &Dispatch) -> Result<(), ArmError> {
        let Some(&first) = d.positions.first() else {
            return Ok(()); // `waypoint_list` refused it already
        };
        let (_, at, _) = self.tool(Instant::now()).map_err(|e| match e {
            ArmError::Stopped { reason, .. } => ArmError::Refused(reason),
            e => e,
        })?;
        let off = distance(at, first);
        if off > START_WITHIN {
            let [x, y, z] = at;
            let [a, b, c] = first;
            return Err(ArmError::Refused(format!(
                "{}: not sent: the tool is at x {x:.3} y {y:.3} z {z:.3}, {:.0} mm from where it starts (x {a:.3} y {b:.3} z {c:.3}); a trajectory starts within {:.0} mm of the tool (move the arm there first, e.g. a scan to `home`)",
                d.label,
                off * 1e3,
                START_WITHIN * 1e3
            )));
        }
        Ok(())
    }

    fn run(
        &mut self,
        d: &Dispatch,
        list: &m::WaypointList,
        on_pose: &mut dyn FnMut(Pose),
        poses: &mut Vec<Pose>,
    ) -> Result<(), ArmError> {
        self.ready()?;
        self.starts_here(d)?;
        self.prepare(list).map_err(|e| match e {
            // A report with errors is the arm's refusal, shown as it came.
            KortexError::Rpc {
                rpc,
                sub_code: 0,
                code: 0,
                detail,
            } if rpc == m::VALIDATE_WAYPOINT_LIST.name => {
                ArmError::Refused(format!("{rpc}: {detail}"))
            }
            e => arm_error(e, Phase::Before),
        })?;
        let handle: m::NotificationHandle = self
            .client
            .call(m::ACTION_TOPIC, &m::NotificationOptions::default())
            .map_err(|e| arm_error(e, Phase::Before))?;
        let events = self.client.notifications(handle.identifier);
        if self.estop_pressed() {
            return Err(ArmError::Stopped {
                at: 0.0,
                reason: "the operator's e-stop, before the trajectory was sent".into(),
            });
        }
        self.client
            .call_within::<_, m::Empty>(
                m::EXECUTE_WAYPOINT_TRAJECTORY,
                list,
                self.client.timing().trajectory_call_timeout,
            )
            .map_err(|e| arm_error(e, Phase::Before))?;
        let start = Instant::now();
        let timeout = Duration::from_secs_f64(d.timeout.max(0.0));
        let moving = |start: Instant| Phase::Moving(start.elapsed().as_secs_f64());
        // The events that came on the handle, for a timeout to say.
        let mut heard = Vec::new();
        loop {
            if self.estop_pressed() {
                let at = start.elapsed().as_secs_f64();
                self.emergency_stop();
                return Err(ArmError::Stopped {
                    at,
                    reason: "the operator's e-stop".into(),
                });
            }
            let pose = self.measured(start)?;
            on_pose(pose);
            poses.push(pose);
            let first = match events.recv_timeout(self.pose_every) {
                Ok(bytes) => Some(bytes),
                Err(RecvTimeoutError::Timeout) => None,
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(ArmError::Disconnected(
                        "the link closed while the arm moved".into(),
                    ))
                }
            };
            // Everything waiting: other notifications cannot hide the end.
            let came: Vec<m::ActionNotification> = first
                .into_iter()
                .chain(events.try_iter())
                .filter_map(|bytes| m::ActionNotification::decode(bytes.as_slice()).ok())
                .collect();
            heard.extend(came.iter().map(|n| n.action_event));
            let event = came
                .iter()
                .find(|n| n.action_event == m::ACTION_END || n.action_event == m::ACTION_ABORT);
            match event {
                Some(n) if n.action_event == m::ACTION_END => break,
                Some(n) => {
                    return Err(ArmError::Stopped {
                        at: start.elapsed().as_secs_f64(),
                        reason: format!(
                            "the arm aborted the trajectory ({}; details: {})",
                            codes::action_event(n.action_event),
                            codes::sub_error_code(n.abort_details)
                        ),
                    })
                }
                None => {}
            }
            if start.elapsed() > timeout {
                return Err(ArmError::Timeout {
                    within: d.timeout,
                    heard: heard_events(handle.identifier, &heard),
                });
            }
        }
        // Where the arm came to rest.
        let pose = self.measured(start)?;
        on_pose(pose);
        poses.push(pose);
        self.client.forget_notifications(handle.identifier);
        self.client
            .call::<_, m::Empty>(m::UNSUBSCRIBE, &handle)
            .map_err(|e| arm_error(e, moving(start)))?;
        Ok(())
    }
}

impl Arm for KortexArm {
    fn name(&self) -> String {
        format!("kortex://{}", self.client.address)
    }

    fn execute(
        &mut self,
        d: &Dispatch,
        on_pose: &mut dyn FnMut(Pose),
    ) -> Result<Vec<Pose>, ArmError> {
        if self.client.is_closed() {
            return Err(ArmError::Disconnected(
                "the session was closed after a fault: nothing more is sent".into(),
            ));
        }
        let list = match waypoint_list(d) {
            Ok(list) => list,
            Err(why) => {
                // Nothing of it goes out, and nothing after it.
                self.client.close();
                return Err(ArmError::Refused(format!("{}: not sent: {why}", d.label)));
            }
        };
        self.executed += 1;
        let mut poses = Vec::new();
        match self.run(d, &list, on_pose, &mut poses) {
            Ok(()) => Ok(poses),
            Err(e) => Err(self.fail(e)),
        }
    }

    fn gripper(&mut self, closed: bool) -> Result<Grip, ArmError> {
        if self.client.is_closed() {
            return Err(ArmError::Disconnected(
                "the session was closed after a fault: nothing more is sent".into(),
            ));
        }
        match self.ready().and_then(|()| self.grip(closed)) {
            Ok(grip) => Ok(grip),
            Err(e) => Err(self.fail(e)),
        }
    }

    fn stop(&mut self) {
        if !self.client.is_closed() {
            let _ = self.client.call_within::<_, m::Empty>(
                m::STOP,
                &m::Empty {},
                Duration::from_millis(500),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dispatch() -> Dispatch {
        Dispatch {
            label: "HOME -> via red".into(),
            positions: vec![
                [0.0, 0.0, 0.3],
                [0.3, 0.0, 0.3],
                [0.3, 0.6, 0.3],
                [0.3, 0.6, 0.0],
            ],
            yaw: vec![
                0.0,
                0.0,
                std::f64::consts::FRAC_PI_2,
                std::f64::consts::FRAC_PI_2,
            ],
            dt: 0.5,
            timeout: 10.0,
        }
    }

    fn cartesian(w: &m::Waypoint) -> m::CartesianWaypoint {
        match w.kind {
            Some(m::WaypointKind::CartesianWaypoint(c)) => c,
            _ => panic!("not Cartesian"),
        }
    }

    #[test]
    fn the_waypoint_list_is_in_base_pointing_down_with_blending_a_third_of_the_shorter_segment() {
        let list = waypoint_list(&dispatch()).unwrap();
        assert_eq!(list.duration, 0.0);
        let c: Vec<_> = list.waypoints.iter().map(cartesian).collect();
        assert_eq!(c.len(), 4);
        assert!(c
            .iter()
            .all(|w| w.reference_frame == m::REFERENCE_FRAME_BASE));
        let pose = c[2].pose.unwrap();
        assert_eq!((pose.theta_x, pose.theta_y), (180.0, 0.0));
        assert!((pose.theta_z - 90.0).abs() < 1e-4);
        // Segments 0.3, 0.6, 0.3: a third of them is beyond the tolerance.
        let blending: Vec<f32> = c.iter().map(|w| w.blending_radius).collect();
        let tolerance = thin::TOLERANCE as f32;
        assert_eq!(blending, [0.0, tolerance, tolerance, 0.0]);
        let short = Dispatch {
            positions: vec![
                [0.0, 0.0, 0.3],
                [0.0015, 0.0, 0.3],
                [0.0015, 0.0015, 0.3],
                [0.0, 0.0015, 0.3],
            ],
            ..dispatch()
        };
        let b = cartesian(&waypoint_list(&short).unwrap().waypoints[1]).blending_radius;
        assert!((b - 0.0005).abs() < 1e-6, "a third of 1.5 mm: {b}");
        // 1.2 m in 1.5 s = 0.8 m/s, capped at 0.5.
        assert!(c
            .iter()
            .all(|w| (w.maximum_linear_velocity - 0.5).abs() < 1e-6));
        let slow = Dispatch {
            dt: 2.0,
            ..dispatch()
        };
        let v = cartesian(&waypoint_list(&slow).unwrap().waypoints[0]).maximum_linear_velocity;
        assert!((v - 0.2).abs() < 1e-6, "1.2 m in 6 s: {v}");
    }

    #[test]
    fn a_dense_path_is_sent_thinned_with_its_ends_and_its_yaw() {
        // 251 steps: straight along x while the yaw turns, then straight down.
        let mut positions: Vec<[f64; 3]> =
            (0..=200).map(|k| [k as f64 * 0.0015, 0.0, 0.3]).collect();
        positions.extend((1..=50).map(|k| [0.3, 0.0, 0.3 - k as f64 * 0.004]));
        let yaw = (0..=250)
            .map(|k| (k.min(200) as f64 / 200.0) * 0.5)
            .collect();
        let d = Dispatch {
            positions,
            yaw,
            dt: 0.05,
            ..dispatch()
        };
        let c: Vec<_> = waypoint_list(&d)
            .unwrap()
            .waypoints
            .iter()
            .map(cartesian)
            .collect();
        assert_eq!(c.len(), 3, "ends and the corner");
        let at = |w: &m::CartesianWaypoint| {
            let p = w.pose.unwrap();
            [f64::from(p.x), f64::from(p.y), f64::from(p.z)]
        };
        assert!(distance(at(&c[0]), [0.0, 0.0, 0.3]) < 1e-6);
        assert!(distance(at(&c[1]), [0.3, 0.0, 0.3]) < 1e-6);
        assert!(distance(at(&c[2]), [0.3, 0.0, 0.1]) < 1e-6);
        assert!((c[1].pose.unwrap().theta_z - 0.5f32.to_degrees()).abs() < 1e-3);
        // A yaw that turns and turns back keeps its turning point.
        let turn = Dispatch {
            positions: vec![[0.0, 0.0, 0.3]; 3],
            yaw: vec![0.0, 0.6, 0.0],
            ..dispatch()
        };
        assert_eq!(waypoint_list(&turn).unwrap().waypoints.len(), 3);
    }

    #[test]
    fn a_list_that_is_not_finite_is_not_sent() {
        // Issue 21: a yaw of 1e308 thinned the path to its ends with theta_z = inf.
        let huge_yaw = Dispatch {
            yaw: vec![0.0, 1e308, 1e308, 1e308],
            ..dispatch()
        };
        let e = waypoint_list(&huge_yaw).unwrap_err();
        assert!(
            e.contains("theta_z inf") || e.contains("from the path sent"),
            "{e}"
        );
        for bad in [f64::NAN, f64::INFINITY, 1e39] {
            let mut d = dispatch();
            d.positions[2][1] = bad;
            assert!(waypoint_list(&d).is_err(), "{bad}");
            let mut d = dispatch();
            d.yaw[1] = bad;
            assert!(waypoint_list(&d).is_err(), "{bad}");
        }
        let empty = Dispatch {
            positions: vec![],
            yaw: vec![],
            ..dispatch()
        };
        assert!(waypoint_list(&empty).is_err());
        let lone = Dispatch {
            positions: vec![[0.3, 0.0, 0.2]],
            yaw: vec![0.1],
            ..dispatch()
        };
        assert_eq!(waypoint_list(&lone).unwrap().waypoints.len(), 1);
    }

    #[test]
    fn a_sent_list_that_strays_from_the_checked_path_is_refused() {
        // A dense sweep: thinned, it passes; any sent waypoint moved 2 mm does not.
        let d = Dispatch {
            positions: (0..250)
                .map(|k| {
                    let s = k as f64 / 249.0;
                    [0.3 + 0.2 * s, 0.1 * (3.0 * s).sin(), 0.1 + 0.1 * s * s]
                })
                .collect(),
            yaw: (0..250).map(|k| 0.002 * k as f64).collect(),
            dt: 0.02,
            ..dispatch()
        };
        let shape = shape(&d);
        let kept = thin::keep(&shape, thin::TOLERANCE);
        let list = thinned_list(&d, &kept);
        judge(&shape, &kept, &list).unwrap();
        for i in 0..list.waypoints.len() {
            for axis in 0..4 {
                let mut moved = list.clone();
                let Some(m::WaypointKind::CartesianWaypoint(c)) = &mut moved.waypoints[i].kind
                else {
                    unreachable!()
                };
                let p = c.pose.as_mut().unwrap();
                match axis {
                    0 => p.x += 0.002,
                    1 => p.y -= 0.002,
                    2 => p.z += 0.002,
                    // 2 mm of arc at the yaw reach.
                    _ => p.theta_z += (0.002 / thin::YAW_REACH).to_degrees() as f32,
                }
                let e = judge(&shape, &kept, &moved).unwrap_err();
                assert!(e.contains(&format!("waypoint {i} is 2.0 mm")), "{e}");
            }
        }
        // A waypoint dropped, or the ends not among those kept.
        let mut short = list.clone();
        short.waypoints.pop();
        assert!(judge(&shape, &kept, &short).is_err());
        assert!(judge(&shape, &kept[1..], &list).is_err());
    }

    #[test]
    fn a_report_with_errors_is_shown_and_an_empty_one_is_not() {
        let mut r = m::WaypointValidationReport::default();
        assert_eq!(report_errors(&r, &Scrub::default()), None);
        r.trajectory_error_report = Some(m::TrajectoryErrorReport {
            trajectory_error_elements: vec![m::TrajectoryErrorElement {
                error_type: m::INVALID_BLENDING_RADIUS,
                waypoint_index: 3,
                error_value: 0.2,
                max_value: 0.1,
                ..Default::default()
            }],
        });
        let s = report_errors(&r, &Scrub::default()).unwrap();
        assert!(
            s.contains("waypoint 3") && s.contains("INVALID_BLENDING_RADIUS"),
            "{s}"
        );
        // The arm's words: without the credentials, escaped, bounded.
        let scrub = Scrub::new(&Credentials {
            user: "op".into(),
            password: "pw-secret".into(),
        });
        let hostile = m::TrajectoryErrorElement {
            message: format!("bad pw-secret\u{1b}[31m{}", "y".repeat(100_000)),
            ..Default::default()
        };
        r.trajectory_error_report = Some(m::TrajectoryErrorReport {
            trajectory_error_elements: vec![hostile; 1000],
        });
        let s = report_errors(&r, &scrub).unwrap();
        assert!(!s.contains("pw-secret") && !s.contains('\u{1b}'), "{s}");
        assert!(s.ends_with("and 995 more") && s.len() < 2000, "{}", s.len());
    }
}
