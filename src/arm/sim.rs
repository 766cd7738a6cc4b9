//! The simulated arm: follows a trajectory's waypoints in time (no real
//! waiting: its clock is simulated), reports a measured pose every 0.1 s with
//! a small tracking lag, moves the gripper's fingers at a set speed (closing
//! on a cube stops them part-way), and can be told to fault, for tests and
//! dry runs.

use super::{Arm, ArmError, Dispatch, Grip, Pose, GRIPPER_SECONDS};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Measured poses come this often (s), like the Gen3's 10 Hz feedback loop.
pub const POSE_EVERY: f64 = 0.1;
/// The tracking lag of the simulated controller (s).
const LAG: f64 = 0.02;

/// Where a cube stops the closing fingers (0 open .. 1 closed).
pub const HOLDING_AT: f64 = 0.55;

/// A fault to inject at the `n`-th trajectory executed (0-based), or at the
/// `n`-th close of the gripper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// Stops after this share of the trajectory.
    StopAt {
        trajectory: usize,
        share: f64,
    },
    Refuse {
        trajectory: usize,
    },
    /// Never reports the end (a dropped feedback stream).
    Silent {
        trajectory: usize,
    },
    /// The `close`-th close of the gripper (0-based) finds no cube: the
    /// fingers close all the way.
    MissGrasp {
        close: usize,
    },
}

#[derive(Debug, Default)]
pub struct SimArm {
    pub fault: Option<Fault>,
    /// How many trajectories it was sent, including a faulted one.
    pub executed: usize,
    /// Where the fingers are (0 open .. 1 closed).
    pub fingers: f64,
    /// How many times the gripper was closed.
    pub closes: usize,
    pub stopped: bool,
    /// Every command it received, in order ("execute HOME -> via red", "gripper close", "stop").
    pub log: Vec<String>,
    /// Moves this many times faster than real time (1: real time, for an
    /// operator watching); `None`: as fast as it can (trials, tests).
    pub pace: Option<f64>,
    /// Set by the operator's e-stop; checked at every measured pose.
    pub estop: Option<Arc<AtomicBool>>,
}

impl SimArm {
    pub fn new(fault: Option<Fault>) -> SimArm {
        SimArm {
            fault,
            ..SimArm::default()
        }
    }

    /// Lets `seconds` of the arm's time pass at its pace.
    fn wait(&self, seconds: f64) {
        if let Some(pace) = self.pace {
            std::thread::sleep(std::time::Duration::from_secs_f64(seconds / pace));
        }
    }
}

/// The waypoint path at time `t` (linear between waypoints, held at the ends).
fn at(d: &Dispatch, t: f64) -> [f64; 3] {
    let n = d.positions.len();
    if n == 0 {
        return [0.0; 3];
    }
    let s = (t / d.dt).clamp(0.0, (n - 1) as f64);
    let i = (s.floor() as usize).min(n - 1);
    let j = (i + 1).min(n - 1);
    let f = s - i as f64;
    std::array::from_fn(|k| d.positions[i][k] + f * (d.positions[j][k] - d.positions[i][k]))
}

impl Arm for SimArm {
    fn name(&self) -> String {
        "sim".into()
    }

    fn execute(
        &mut self,
        d: &Dispatch,
        on_pose: &mut dyn FnMut(Pose),
    ) -> Result<Vec<Pose>, ArmError> {
        let index = self.executed;
        self.executed += 1;
        self.log.push(format!("execute {}", d.label));
        let duration = d.duration();
        let end = match self.fault {
            Some(Fault::Refuse { trajectory }) if trajectory == index => {
                self.stopped = true;
                return Err(ArmError::Refused("simulated refusal".into()));
            }
            Some(Fault::StopAt { trajectory, share }) if trajectory == index => {
                Some(duration * share.clamp(0.0, 1.0))
            }
            Some(Fault::Silent { trajectory }) if trajectory == index => {
                self.stopped = true;
                return Err(ArmError::Timeout {
                    within: d.timeout,
                    heard: "nothing (a simulated silence)".into(),
                });
            }
            _ => None,
        };
        let until = end.unwrap_or(duration + LAG);
        let mut poses = Vec::new();
        let mut t = 0.0;
        loop {
            if self
                .estop
                .as_ref()
                .is_some_and(|e| e.load(Ordering::SeqCst))
            {
                self.stopped = true;
                return Err(ArmError::Stopped {
                    at: t,
                    reason: "the operator's e-stop".into(),
                });
            }
            let pose = (t, at(d, t - LAG));
            on_pose(pose);
            poses.push(pose);
            if t >= until {
                break;
            }
            let next = (t + POSE_EVERY).min(until);
            self.wait(next - t);
            t = next;
        }
        if let Some(at) = end {
            self.stopped = true;
            return Err(ArmError::Stopped {
                at,
                reason: "simulated stop".into(),
            });
        }
        Ok(poses)
    }

    /// The fingers travel at one full stroke per `GRIPPER_SECONDS`, to
    /// `HOLDING_AT` when closing on a cube.
    fn gripper(&mut self, closed: bool) -> Result<Grip, ArmError> {
        self.log
            .push(format!("gripper {}", if closed { "close" } else { "open" }));
        let to = if !closed {
            0.0
        } else {
            let missed = self.fault == Some(Fault::MissGrasp { close: self.closes });
            self.closes += 1;
            if missed {
                1.0
            } else {
                HOLDING_AT
            }
        };
        let seconds = (to - self.fingers).abs() * GRIPPER_SECONDS;
        self.wait(seconds);
        self.fingers = to;
        Ok(Grip {
            fingers: to,
            seconds,
        })
    }

    fn stop(&mut self) {
        self.stopped = true;
        self.log.push("stop".into());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line() -> Dispatch {
        Dispatch {
            label: "line".into(),
            positions: (0..=100).map(|k| [k as f64 * 0.001, 0.0, 0.1]).collect(),
            yaw: vec![0.0; 101],
            dt: 0.02,
            timeout: 10.0,
        }
    }

    #[test]
    fn it_follows_the_waypoints_and_reports_poses_every_tenth_of_a_second() {
        let mut arm = SimArm::new(None);
        let mut seen = 0;
        let poses = arm.execute(&line(), &mut |_| seen += 1).unwrap();
        assert_eq!(seen, poses.len());
        assert!(poses
            .windows(2)
            .all(|w| w[1].0 - w[0].0 <= POSE_EVERY + 1e-12));
        let last = poses.last().unwrap();
        assert!(
            (last.1[0] - 0.1).abs() < 1e-12,
            "it ends at the last waypoint"
        );
        assert!((last.0 - (2.0 + LAG)).abs() < 1e-12);
    }

    #[test]
    fn faults_stop_it_and_say_where() {
        let mut arm = SimArm::new(Some(Fault::StopAt {
            trajectory: 1,
            share: 0.5,
        }));
        assert!(arm.execute(&line(), &mut |_| {}).is_ok());
        match arm.execute(&line(), &mut |_| {}) {
            Err(ArmError::Stopped { at, .. }) => assert!((at - 1.0).abs() < 1e-12),
            other => panic!("{other:?}"),
        }
        let mut arm = SimArm::new(Some(Fault::Silent { trajectory: 0 }));
        assert!(matches!(
            arm.execute(&line(), &mut |_| {}),
            Err(ArmError::Timeout { within, .. }) if within == 10.0
        ));
        let mut arm = SimArm::new(Some(Fault::Refuse { trajectory: 0 }));
        assert!(matches!(
            arm.execute(&line(), &mut |_| {}),
            Err(ArmError::Refused(_))
        ));
        assert!(arm.stopped);
        // The e-stop, pressed during the third pose.
        let estop = Arc::new(AtomicBool::new(false));
        let mut arm = SimArm::new(None);
        arm.estop = Some(Arc::clone(&estop));
        let mut n = 0;
        let result = arm.execute(&line(), &mut |_| {
            n += 1;
            if n == 3 {
                estop.store(true, Ordering::SeqCst);
            }
        });
        assert!(
            matches!(result, Err(ArmError::Stopped { reason, .. }) if reason.contains("e-stop"))
        );
        assert_eq!(n, 3, "no pose after the e-stop");
    }

    #[test]
    fn the_fingers_take_their_travel_and_a_missed_grasp_closes_them_all_the_way() {
        let mut arm = SimArm::new(Some(Fault::MissGrasp { close: 1 }));
        let open = arm.gripper(false).unwrap();
        assert_eq!((open.fingers, open.seconds), (0.0, 0.0), "open already");
        let held = arm.gripper(true).unwrap();
        assert_eq!(held.fingers, HOLDING_AT);
        assert!((held.seconds - HOLDING_AT * GRIPPER_SECONDS).abs() < 1e-12);
        assert!((arm.gripper(false).unwrap().seconds - held.seconds).abs() < 1e-12);
        let missed = arm.gripper(true).unwrap();
        assert_eq!(missed.fingers, 1.0);
        assert!((missed.seconds - GRIPPER_SECONDS).abs() < 1e-12);
    }
}
