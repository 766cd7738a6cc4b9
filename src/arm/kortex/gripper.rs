//! The gripper as a step of its own, as Kinova's gripper example drives it:
//! SendGripperCommand is answered when the command is accepted, not when the
//! fingers got there, so the measured finger position
//! (GetMeasuredGripperMovement, GRIPPER_POSITION) is read until the fingers
//! are still, at most `WITHIN`.

use super::messages as m;
use super::{arm_error, framing, KortexArm, Phase};
use crate::arm::{ArmError, Grip, FINGERS_WITHIN};
use std::time::{Duration, Instant};

/// The finger position is read this often while the fingers move.
pub const POLL_EVERY: Duration = Duration::from_millis(50);
/// Fingers not at rest this long after a command are a fault (a Robotiq
/// 2F-85 closes its full stroke in about a second).
pub const WITHIN: Duration = Duration::from_secs(5);
/// Two readings in a row this near each other: the fingers are still.
pub const STILL: f64 = 0.005;

/// Whether fingers commanded to `command` that started at `from` came to
/// rest at `now` (read after `last`): still, and either at the command or
/// stopped short of it after moving (on a cube). Fingers that have not yet
/// moved off where they started are not at rest.
pub fn at_rest(command: f64, from: f64, last: f64, now: f64) -> bool {
    let still = (now - last).abs() <= STILL;
    let there = (now - command).abs() <= FINGERS_WITHIN;
    let moved = (now - from).abs() > FINGERS_WITHIN;
    still && (there || moved)
}

impl KortexArm {
    /// The command, then the fingers read until they are at rest (`at_rest`).
    pub(super) fn grip(&mut self, closed: bool) -> Result<Grip, ArmError> {
        let command: f32 = if closed { 1.0 } else { 0.0 };
        let what = if closed { "close" } else { "open" };
        let started = Instant::now();
        let from = self.fingers()?;
        let gripper_command = m::GripperCommand {
            mode: m::GRIPPER_POSITION,
            gripper: Some(m::Gripper {
                finger: vec![m::Finger {
                    finger_identifier: framing::GRIPPER_FINGER,
                    value: command,
                }],
            }),
            duration: 0,
        };
        self.client
            .call::<_, m::Empty>(m::SEND_GRIPPER_COMMAND, &gripper_command)
            .map_err(|e| arm_error(e, Phase::Before))?;
        let command = f64::from(command);
        let mut last = from;
        loop {
            if self.estop_pressed() {
                self.emergency_stop();
                return Err(ArmError::Gripper(format!(
                    "the operator's e-stop while the fingers moved to {what}"
                )));
            }
            std::thread::sleep(self.gripper_every);
            let now = self.fingers()?;
            if at_rest(command, from, last, now) {
                return Ok(Grip {
                    fingers: now,
                    seconds: started.elapsed().as_secs_f64(),
                });
            }
            if started.elapsed() > self.gripper_within {
                return Err(ArmError::Gripper(format!(
                    "the fingers did not come to rest within {:.1} s of the command to {what} ({command:.2}): they went from {from:.2} to {now:.2} (last reading {last:.2})",
                    self.gripper_within.as_secs_f64()
                )));
            }
            last = now;
        }
    }

    /// The measured position of the gripper's finger (0 open .. 1 closed).
    fn fingers(&self) -> Result<f64, ArmError> {
        let request = m::GripperRequest {
            mode: m::GRIPPER_POSITION,
        };
        let g: m::Gripper = self
            .client
            .call(m::GET_MEASURED_GRIPPER_MOVEMENT, &request)
            .map_err(|e| arm_error(e, Phase::Before))?;
        let Some(finger) = g.finger.first() else {
            return Err(ArmError::Gripper(
                "GetMeasuredGripperMovement measured no finger: expected one (is a gripper attached?)"
                    .into(),
            ));
        };
        let value = f64::from(finger.value);
        if !(-FINGERS_WITHIN..=1.0 + FINGERS_WITHIN).contains(&value) {
            return Err(ArmError::Gripper(format!(
                "the finger's measured position is {value}, expected 0 (open) to 1 (closed)"
            )));
        }
        Ok(value)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fingers_are_at_rest_when_still_and_at_the_command_or_stopped_on_a_cube() {
        // Not yet moving after a close: not at rest.
        assert!(!at_rest(1.0, 0.0, 0.0, 0.0));
        // Moving.
        assert!(!at_rest(1.0, 0.0, 0.25, 0.5));
        // Stopped on a cube, or closed on nothing.
        assert!(at_rest(1.0, 0.0, 0.55, 0.55));
        assert!(at_rest(1.0, 0.0, 0.98, 0.98));
        // Opened, or open already.
        assert!(at_rest(0.0, 0.55, 0.0, 0.0));
        assert!(at_rest(0.0, 0.0, 0.0, 0.0));
    }
}
