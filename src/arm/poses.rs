//! The tool poses a held link measured, each with when: the pose a camera
//! frame was taken at, found from the frame's time.

use crate::geom::{distance, Pose};
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime};

/// Poses kept: about half an hour at the link's two a second.
const KEPT: usize = 4096;
/// A frame between two poses further apart in time than this has no pose.
pub const MOST_GAP: Duration = Duration::from_millis(1500);
/// How long after a frame's time its next pose may come.
pub const WAIT: Duration = Duration::from_secs(3);
/// The tool counts as still between two poses closer than this (m, degrees):
/// the detector needs its pose to about 1 mm and 0.1 degrees.
pub const STILL_M: f64 = 0.001;
pub const STILL_DEG: f64 = 0.1;

/// Shared by the link that records and the frame watcher that reads.
#[derive(Clone, Default)]
pub struct PoseLog(Arc<Mutex<VecDeque<(SystemTime, Pose)>>>);

/// The tool's pose at a frame's time.
#[derive(Debug, Clone, PartialEq)]
pub enum PoseAt {
    Known(Pose),
    /// No pose after the frame's time yet: ask again shortly.
    NotYet,
    Unknown(String),
}

impl PoseLog {
    pub fn record(&self, at: SystemTime, pose: Pose) {
        let mut log = self.0.lock().unwrap_or_else(|e| e.into_inner());
        if log.len() == KEPT {
            log.pop_front();
        }
        log.push_back((at, pose));
    }

    /// The tool's pose at `t` (a frame's modification time), asked at `now`:
    /// the pose measured next to it, when the poses measured before and after
    /// it are close in time and the tool did not move between them.
    pub fn at(&self, t: SystemTime, now: SystemTime) -> PoseAt {
        if t > now + WAIT {
            return PoseAt::Unknown(format!(
                "the frame's time is more than {:.0} s ahead of this machine's clock: are the camera's and this machine's clocks set?",
                WAIT.as_secs_f64()
            ));
        }
        let log = self.0.lock().unwrap_or_else(|e| e.into_inner());
        let after = log.iter().position(|(at, _)| *at >= t);
        let before = match after {
            Some(0) => None,
            Some(i) => Some(i - 1),
            None => log.len().checked_sub(1),
        };
        let secs =
            |a: SystemTime, b: SystemTime| a.duration_since(b).unwrap_or_default().as_secs_f64();
        let (Some(b), Some(a)) = (before, after) else {
            return match (before, after) {
                (_, None) if now < t + WAIT => PoseAt::NotYet,
                (_, None) => PoseAt::Unknown(format!(
                    "no pose of the tool was measured in the {:.0} s after the frame: is the arm's link up?",
                    WAIT.as_secs_f64()
                )),
                _ => PoseAt::Unknown(
                    "the frame is older than the first pose of the tool measured".into(),
                ),
            };
        };
        let ((tb, pb), (ta, pa)) = (log[b], log[a]);
        let gap = secs(ta, tb);
        if gap > MOST_GAP.as_secs_f64() {
            return PoseAt::Unknown(format!(
                "no pose of the tool was measured within {:.1} s of the frame ({gap:.1} s between the two round it; was a plan running?)",
                MOST_GAP.as_secs_f64()
            ));
        }
        if !still(&pa, &pb) {
            let (moved, turned) = apart(&pa, &pb);
            return PoseAt::Unknown(format!(
                "the tool moved {:.1} mm and turned {turned:.2} deg while the frame was taken: hold the arm still",
                moved * 1e3
            ));
        }
        PoseAt::Known(if secs(t, tb) <= secs(ta, t) { pb } else { pa })
    }
}

/// How far apart two poses are: metres, and degrees on the axis turned most.
pub fn apart(a: &Pose, b: &Pose) -> (f64, f64) {
    let turned = (0..3)
        .map(|k| angle_between(a.rotation[k], b.rotation[k]))
        .fold(0.0, f64::max);
    (distance(a.translation, b.translation), turned)
}

/// Whether the tool was still between two poses (within `STILL_M`, `STILL_DEG`).
pub fn still(a: &Pose, b: &Pose) -> bool {
    let (moved, turned) = apart(a, b);
    moved <= STILL_M && turned <= STILL_DEG
}

/// |a - b| in degrees, across the ±180 seam.
pub(crate) fn angle_between(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

impl std::fmt::Debug for PoseLog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = self.0.lock().map(|l| l.len()).unwrap_or(0);
        write!(f, "PoseLog({n} poses)")
    }
}

/// Two logs are the same when they are one log.
impl PartialEq for PoseLog {
    fn eq(&self, other: &PoseLog) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(x: f64, rz: f64) -> Pose {
        Pose {
            translation: [x, 0.0, 0.4],
            rotation: [180.0, 0.0, rz],
        }
    }

    #[test]
    fn a_frame_gets_the_pose_measured_next_to_it_while_the_tool_is_still() {
        let t0 = SystemTime::UNIX_EPOCH + Duration::from_secs(1_000_000);
        let s = |secs: f64| t0 + Duration::from_secs_f64(secs);
        let log = PoseLog::default();
        assert_eq!(log.at(s(0.0), s(0.1)), PoseAt::NotYet);
        log.record(s(0.0), pose(0.3, 179.99));
        log.record(s(0.5), pose(0.3002, -179.99));
        // Within 1 mm and 0.1 deg (across the seam): the nearer pose.
        assert_eq!(log.at(s(0.4), s(1.0)), PoseAt::Known(pose(0.3002, -179.99)));
        assert_eq!(log.at(s(0.1), s(1.0)), PoseAt::Known(pose(0.3, 179.99)));
        // After the last pose: wait for the next, then give up.
        assert_eq!(log.at(s(0.7), s(1.0)), PoseAt::NotYet);
        let PoseAt::Unknown(why) = log.at(s(0.7), s(4.0)) else {
            panic!()
        };
        assert!(why.contains("is the arm's link up"), "{why}");
        // Moved between the poses round it.
        log.record(s(1.0), pose(0.31, -179.99));
        let PoseAt::Unknown(why) = log.at(s(0.7), s(1.0)) else {
            panic!()
        };
        assert!(
            why.contains("moved 9.8 mm") && why.contains("hold the arm still"),
            "{why}"
        );
        // A gap (a plan ran): no pose.
        log.record(s(3.0), pose(0.31, -179.99));
        let PoseAt::Unknown(why) = log.at(s(2.0), s(3.0)) else {
            panic!()
        };
        assert!(why.contains("within 1.5 s"), "{why}");
        let PoseAt::Unknown(why) = log.at(t0 - Duration::from_secs(1), s(3.0)) else {
            panic!()
        };
        assert!(why.contains("older than the first pose"), "{why}");
        // A frame from the future (a camera's clock ahead) does not wait for ever.
        let PoseAt::Unknown(why) = log.at(s(10.0), s(3.0)) else {
            panic!()
        };
        assert!(why.contains("ahead of this machine's clock"), "{why}");
    }
}
