//! The arm a plan runs on: the `Arm` trait, the simulated arm, the Gen3 over Kortex, the tool's pose log and the camera's scan move.
//! May import `geom` and `util`; never the stacking task, the detector or anything above them.
//!
//! The arm a confirmed plan runs on, behind one trait: the simulated arm
//! (`sim`, the default) and a Kinova Gen3 over the Kortex protocol
//! (`kortex://HOST[:PORT]`).

pub mod kortex;
pub mod poses;
pub mod scan;
pub mod sim;

use crate::util::excerpt::{cut, MAX_CHARS};
use kortex::client::{Credentials, Timing, DEFAULT_PORT};
use kortex::KortexArm;
use serde::{Deserialize, Serialize};
use sim::SimArm;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// One confirmed, checked trajectory as the arm is to follow it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dispatch {
    pub label: String,
    /// Cartesian waypoints in the base frame, gripper pointing down.
    pub positions: Vec<[f64; 3]>,
    /// The gripper's yaw at each waypoint (rad).
    pub yaw: Vec<f64>,
    /// Seconds between waypoints as executed (the DMP's dt, retimed).
    pub dt: f64,
    /// No end reported within this many seconds is a fault.
    pub timeout: f64,
}

impl Dispatch {
    pub fn duration(&self) -> f64 {
        self.dt * self.positions.len().saturating_sub(1) as f64
    }
}

/// A measured pose: time since the trajectory's start (s) and position.
pub type Pose = (f64, [f64; 3]);

#[derive(Debug, Clone, PartialEq, thiserror::Error, Serialize, Deserialize)]
pub enum ArmError {
    #[error("the arm refused the trajectory: {0}")]
    Refused(String),
    #[error("the arm stopped mid-trajectory after {at:.2} s: {reason}")]
    Stopped { at: f64, reason: String },
    #[error("no end of the trajectory reported within {within:.1} s: expected ACTION_END or ACTION_ABORT, came instead: {heard}; the arm was stopped")]
    Timeout { within: f64, heard: String },
    #[error("no cube held after closing on {cube}: the fingers closed to {fingers:.2} (a cube stops them short of {NOTHING_HELD_FROM:.2}); the arm was stopped")]
    NoCube { cube: String, fingers: f64 },
    #[error("the gripper: {0}; the arm was stopped")]
    Gripper(String),
    #[error("the connection to the arm was lost: {0}")]
    Disconnected(String),
}

/// Where the gripper's fingers came to rest after a command (0 open .. 1
/// closed) and how long the arm took from the command to then (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grip {
    pub fingers: f64,
    pub seconds: f64,
}

/// Fingers this near their command are there.
pub const FINGERS_WITHIN: f64 = 0.05;
/// A close that ends this far closed or more met no cube.
pub const NOTHING_HELD_FROM: f64 = 1.0 - FINGERS_WITHIN;
/// The time a plan allows each gripper command (s): the fingers' full
/// stroke, open to closed, as the simulated arm models it (Kinova's gripper
/// example waits about 1 s).
pub const GRIPPER_SECONDS: f64 = 1.0;

/// What a plan makes of where the fingers came to rest: after a close on
/// `cube`, a cube between them (else `NoCube`); after an open, open.
pub fn grasp(closed: bool, grip: Grip, cube: &str) -> Result<(), ArmError> {
    if closed && grip.fingers >= NOTHING_HELD_FROM {
        return Err(ArmError::NoCube {
            cube: cube.into(),
            fingers: grip.fingers,
        });
    }
    if !closed && grip.fingers > FINGERS_WITHIN {
        return Err(ArmError::Gripper(format!(
            "opened around {cube}, the fingers came to rest at {:.2}, expected at most {FINGERS_WITHIN:.2}",
            grip.fingers
        )));
    }
    Ok(())
}

/// A measured pose that is not finite is the arm's fault, never a position:
/// the poses as they are if all are finite.
pub fn finite(poses: Vec<Pose>) -> Result<Vec<Pose>, ArmError> {
    match poses.iter().find(|p| !p.1.iter().all(|v| v.is_finite())) {
        None => Ok(poses),
        Some(&(at, p)) => Err(not_finite(at, p)),
    }
}

/// The fault of a measured pose `p` that is not finite, at `at` s.
pub fn not_finite(at: f64, p: [f64; 3]) -> ArmError {
    ArmError::Stopped {
        at,
        reason: format!(
            "the arm measured a pose that is not finite ({p:?}): a fault, the arm was stopped"
        ),
    }
}

pub trait Arm {
    /// "sim", "kortex://192.168.1.10:10000".
    fn name(&self) -> String;
    /// Follows one trajectory to its end, reporting each measured pose as it
    /// comes; returns them all. An error leaves the arm stopped.
    fn execute(
        &mut self,
        trajectory: &Dispatch,
        on_pose: &mut dyn FnMut(Pose),
    ) -> Result<Vec<Pose>, ArmError>;
    /// Closes (or opens) the gripper and waits for the fingers to come to
    /// rest: where, and how long it took. An error leaves the arm stopped.
    fn gripper(&mut self, closed: bool) -> Result<Grip, ArmError>;
    /// Stops at once (the operator's e-stop, or after a fault).
    fn stop(&mut self);
}

/// The arm `--arm` names: `sim`, or `kortex://HOST[:PORT]` (port 10000 by default).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ArmUrl {
    Sim,
    /// "HOST:PORT", as a socket address is written.
    Kortex(String),
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("--arm {value}: {why}; expected `sim` or `kortex://HOST[:PORT]` (port {DEFAULT_PORT} by default)")]
pub struct ArmUrlError {
    /// The value as given, cut short (credentials in it replaced by `...`).
    pub value: String,
    pub why: &'static str,
}

impl ArmUrl {
    pub fn parse(text: &str) -> Result<ArmUrl, ArmUrlError> {
        if text == "sim" {
            return Ok(ArmUrl::Sim);
        }
        let fail = |value: &str, why| ArmUrlError {
            value: cut(value, MAX_CHARS),
            why,
        };
        let Some(rest) = text.strip_prefix("kortex://") else {
            return Err(fail(text, "not an arm"));
        };
        if let Some((_, host)) = rest.rsplit_once('@') {
            // Never echo what came before the @: it may be a password.
            return Err(fail(
                &format!("kortex://...@{host}"),
                "credentials do not go in the URL (use KORTEX_USER and KORTEX_PASSWORD)",
            ));
        }
        // What follows a colon may be a password (`kortex://admin:hunter2`):
        // it is echoed only if it is digits.
        let shown = masked(rest);
        let fail = |why| fail(&shown, why);
        let rest = rest.strip_suffix('/').unwrap_or(rest);
        let (host, port) = match rest.rsplit_once(':') {
            // A bare IPv6 address has colons of its own: it needs brackets.
            Some((host, port)) if !host.contains(':') || host.ends_with(']') => {
                match port.parse::<u16>() {
                    Ok(p) if p > 0 => (host, p),
                    _ => return Err(fail("the port is not a number from 1 to 65535")),
                }
            }
            _ => (rest, DEFAULT_PORT),
        };
        let bracketed = host.starts_with('[') && host.ends_with(']');
        if host.is_empty()
            || (host.contains(':') && !bracketed)
            || host
                .chars()
                .any(|c| !(c.is_ascii_alphanumeric() || "-._:[]".contains(c)))
        {
            return Err(fail("no host name or IP address"));
        }
        Ok(ArmUrl::Kortex(format!("{host}:{port}")))
    }
}

/// `kortex://REST` as an error may show it: anything after the first colon
/// outside brackets replaced by `...` unless it is a port's digits.
fn masked(rest: &str) -> String {
    let mut depth = 0;
    let colon = rest.char_indices().find(|&(_, c)| {
        match c {
            '[' => depth += 1,
            ']' => depth -= 1,
            _ => {}
        }
        c == ':' && depth == 0
    });
    match colon {
        Some((i, _)) => {
            let port = rest[i + 1..].strip_suffix('/').unwrap_or(&rest[i + 1..]);
            if port.chars().all(|c| c.is_ascii_digit()) {
                format!("kortex://{rest}")
            } else {
                format!("kortex://{}:...", &rest[..i])
            }
        }
        None => format!("kortex://{rest}"),
    }
}

/// Which arm runs confirmed plans, and how a session with it is opened.
#[derive(Debug, Clone)]
pub enum ArmChoice {
    Sim,
    Kortex {
        address: String,
        credentials: Credentials,
    },
}

impl ArmChoice {
    /// As `Arm::name` says it: "sim", "kortex://192.168.1.10:10000".
    pub fn name(&self) -> String {
        match self {
            ArmChoice::Sim => "sim".into(),
            ArmChoice::Kortex { address, .. } => format!("kortex://{address}"),
        }
    }

    /// Opens a session, reads the arm's state and pose, closes it: nothing moves.
    pub fn check_link(&self) -> Result<kortex::LinkCheck, String> {
        let ArmChoice::Kortex {
            address,
            credentials,
        } = self
        else {
            return Err(
                "the simulated arm has no link to check: expected --arm kortex://HOST".into(),
            );
        };
        let name = self.name();
        let mut arm = KortexArm::connect(address, credentials.clone(), Timing::default())
            .map_err(|e| format!("{name}: cannot open a session: {e}"))?;
        arm.check_link().map_err(|e| format!("{name}: {e}"))
    }

    /// The arm to run a plan on: `sim` as given (paced or not, a fault to
    /// inject), or a new session with the Gen3. The e-stop stops the simulated
    /// arm at its next pose; the Gen3 is sent ApplyEmergencyStop at once.
    pub fn open(&self, sim: SimArm, estop: Arc<AtomicBool>) -> Result<Box<dyn Arm + Send>, String> {
        match self {
            ArmChoice::Sim => Ok(Box::new(SimArm {
                estop: Some(estop),
                ..sim
            })),
            ArmChoice::Kortex {
                address,
                credentials,
            } => {
                let mut arm =
                    KortexArm::connect(address, credentials.clone(), Timing::default())
                        .map_err(|e| format!("{}: cannot open a session: {e}", self.name()))?;
                arm.watch_estop(estop);
                Ok(Box::new(arm))
            }
        }
    }
}

/// The link to the arm, as the views show it (the browser's `/arm` node).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ts_rs::TS)]
#[serde(rename_all = "snake_case", tag = "state", content = "detail")]
pub enum Link {
    /// The simulated arm: always there.
    Sim,
    /// Opening the session.
    Connecting,
    /// The session is held: what the arm last reported (read twice a second).
    Up(kortex::LinkCheck),
    /// A plan or a scan is running on the session (its poses come with it).
    Busy,
    /// No session: why, and in how many seconds it is tried again (never,
    /// for credentials the arm refused).
    Down { why: String, retry_in: Option<f64> },
}

impl Link {
    /// Whether a plan may be dispatched on it: the simulated arm, or a Gen3
    /// whose firmware and state the link check found fit for a trajectory.
    pub fn ready(&self) -> bool {
        match self {
            Link::Sim => true,
            Link::Up(check) => check.refusal.is_none(),
            _ => false,
        }
    }
}

/// The arm and its link, for the views.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmStatus {
    pub name: String,
    pub link: Link,
}

impl ArmStatus {
    /// Before anything was dispatched.
    pub fn idle(choice: &ArmChoice) -> ArmStatus {
        ArmStatus {
            name: choice.name(),
            link: match choice {
                ArmChoice::Sim => Link::Sim,
                ArmChoice::Kortex { .. } => Link::Connecting,
            },
        }
    }
}

impl Default for ArmStatus {
    fn default() -> ArmStatus {
        ArmStatus::idle(&ArmChoice::Sim)
    }
}

impl std::fmt::Display for Link {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Link::Sim => f.write_str("simulated"),
            Link::Connecting => f.write_str("connecting"),
            Link::Up(check) => write!(f, "up: {check}"),
            Link::Busy => f.write_str("up, the arm is moving (a plan or a scan)"),
            Link::Down { why, retry_in } => match retry_in {
                Some(s) if *s > 0.0 => write!(f, "down: {why}; trying again in {s:.1} s"),
                Some(_) => write!(f, "down: {why}; trying again now"),
                None => write!(
                    f,
                    "down: {why}; not tried again: restart with the right credentials"
                ),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arm_urls_parse_with_the_default_port_and_bad_ones_say_what_is_expected() {
        let ok = |s: &str| ArmUrl::parse(s).unwrap();
        assert_eq!(ok("sim"), ArmUrl::Sim);
        assert_eq!(
            ok("kortex://192.168.1.10"),
            ArmUrl::Kortex("192.168.1.10:10000".into())
        );
        assert_eq!(
            ok("kortex://127.0.0.1:4567/"),
            ArmUrl::Kortex("127.0.0.1:4567".into())
        );
        assert_eq!(
            ok("kortex://gen3.lab"),
            ArmUrl::Kortex("gen3.lab:10000".into())
        );
        assert_eq!(ok("kortex://[::1]:9"), ArmUrl::Kortex("[::1]:9".into()));
        for (bad, shown) in [
            ("ur5", "ur5"),
            ("kortex://", "kortex://"),
            ("kortex://host:0", "kortex://host:0"),
            ("kortex://host:port", "kortex://host:..."),
            ("kortex://host:70000", "kortex://host:70000"),
            ("kortex://::1", "kortex://:..."),
            ("kortex://[::1]:x", "kortex://[::1]:..."),
            ("kortex://a b", "kortex://a b"),
            ("http://192.168.1.10", "http://192.168.1.10"),
        ] {
            let e = ArmUrl::parse(bad).unwrap_err().to_string();
            assert!(e.contains(&format!("--arm {shown}:")), "{e}");
            assert!(e.contains("kortex://HOST[:PORT]"), "{e}");
        }
        // Issue 21: no @, and what may be a password is still not echoed.
        for secret in [
            "kortex://admin:hunter2",
            "kortex://admin:hun:ter2",
            "kortex://admin:hunter2/",
        ] {
            let e = ArmUrl::parse(secret).unwrap_err().to_string();
            assert!(!e.contains("hunter2") && !e.contains("ter2"), "{e}");
            assert!(e.contains("--arm kortex://admin:...:"), "{e}");
        }
        let e = ArmUrl::parse("kortex://admin:hunter2@10.0.0.1").unwrap_err();
        let e = e.to_string();
        assert!(!e.contains("hunter2") && !e.contains("admin"), "{e}");
        assert!(e.contains("KORTEX_USER") && e.contains("10.0.0.1"), "{e}");
    }
}
