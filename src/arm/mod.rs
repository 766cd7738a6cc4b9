//! The arm a confirmed plan runs on, behind one trait: the simulated arm
//! (`sim`, the default) and, later, a Kinova Gen3 over the Kortex protocol.

pub mod kortex;
pub mod sim;

use serde::{Deserialize, Serialize};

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
    #[error("no end of the trajectory reported within {0:.1} s")]
    Timeout(f64),
    #[error("the connection to the arm was lost: {0}")]
    Disconnected(String),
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
    fn gripper(&mut self, closed: bool) -> Result<(), ArmError>;
    /// Stops at once (the operator's e-stop, or after a fault).
    fn stop(&mut self);
}
