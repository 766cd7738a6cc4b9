//! Whether the arm can take a trajectory, asked before anything is sent: its
//! firmware bundle (GetFirmwareBundleVersions, read once per session) is one
//! with waypoint trajectories, and its state (GetArmState, read every time)
//! is SERVOING_READY. A refusal names what was found and what to do.

use super::client::KortexError;
use super::messages as m;
use super::{arm_error, codes, KortexArm, Phase};
use crate::arm::ArmError;

/// ExecuteWaypointTrajectory and ValidateWaypointList first appear in the
/// Kortex API 2.3 protos: the first firmware bundle they run on.
pub const FIRST_WAYPOINT_FIRMWARE: (u32, u32) = (2, 3);

/// The arm's firmware bundle as it reported it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Firmware {
    /// `main_bundle_version`, made fit to show.
    Version(String),
    /// The arm did not answer the call (why): shown, not refused.
    Unknown(String),
}

/// "2.5.1-r.2" -> (2, 5); None if it does not start with two numbers.
fn major_minor(version: &str) -> Option<(u32, u32)> {
    let version = version.trim().trim_start_matches(['v', 'V']);
    let mut parts = version.split(|c: char| !c.is_ascii_digit());
    let major = parts.next()?.parse().ok()?;
    let minor = parts.next()?.parse().ok()?;
    Some((major, minor))
}

impl Firmware {
    /// Why no trajectory is sent on it (with what is needed); None when it has
    /// waypoint trajectories or is not known.
    pub fn refusal(&self) -> Option<String> {
        let Firmware::Version(v) = self else {
            return None;
        };
        let (major, minor) = major_minor(v)?;
        let (need_major, need_minor) = FIRST_WAYPOINT_FIRMWARE;
        ((major, minor) < FIRST_WAYPOINT_FIRMWARE).then(|| {
            format!(
                "the arm's firmware {v} is older than {need_major}.{need_minor}, the first with waypoint trajectories (ExecuteWaypointTrajectory, ValidateWaypointList): update the arm to firmware {need_major}.{need_minor} or later (Kinova's web app, Upgrade), then retry"
            )
        })
    }
}

impl std::fmt::Display for Firmware {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Firmware::Version(v) if major_minor(v).is_some() => write!(f, "firmware {v}"),
            Firmware::Version(v) => write!(f, "firmware version unknown ({v:?} is not one)"),
            Firmware::Unknown(why) => write!(f, "firmware version unknown ({why})"),
        }
    }
}

impl KortexArm {
    /// The firmware bundle, asked once per session. An arm that answers the
    /// call with an error, or not at all, is `Unknown`; a lost link is an error.
    pub(super) fn firmware(&mut self) -> Result<Firmware, ArmError> {
        if let Some(f) = &self.firmware {
            return Ok(f.clone());
        }
        let reply = self
            .client
            .call::<_, m::FirmwareBundleVersions>(m::GET_FIRMWARE_BUNDLE_VERSIONS, &m::Empty {});
        let firmware = match reply {
            Ok(v) if v.main_bundle_version.trim().is_empty() => {
                Firmware::Unknown("the arm reported an empty version".into())
            }
            Ok(v) => Firmware::Version(self.client.scrub().text(v.main_bundle_version.trim())),
            Err(e @ (KortexError::Disconnected(_) | KortexError::Closed(_))) => {
                return Err(arm_error(e, Phase::Before))
            }
            Err(e) => Firmware::Unknown(e.to_string()),
        };
        self.firmware = Some(firmware.clone());
        Ok(firmware)
    }

    /// The arm state (Common.proto ArmState).
    pub(super) fn arm_state(&mut self) -> Result<i32, ArmError> {
        self.client
            .call::<_, m::ArmStateInformation>(m::GET_ARM_STATE, &m::Empty {})
            .map(|s| s.active_state)
            .map_err(|e| arm_error(e, Phase::Before))
    }

    /// Refuses an arm whose firmware has no waypoint trajectories or whose
    /// state is not SERVOING_READY, by name and with what to do.
    pub(super) fn ready(&mut self) -> Result<(), ArmError> {
        if let Some(why) = self.firmware()?.refusal() {
            return Err(ArmError::Refused(why));
        }
        match codes::arm_state_refusal(self.arm_state()?) {
            Some(why) => Err(ArmError::Refused(why)),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bundle_before_2_3_is_refused_by_version_and_an_unknown_one_is_shown() {
        for old in ["2.2.1", "1.9", "v2.0.0-r.5"] {
            let why = Firmware::Version(old.into()).refusal().unwrap();
            assert!(why.contains(old) && why.contains("2.3 or later"), "{why}");
        }
        for new in ["2.3.0", "2.6.0", "2.10.1-r.2", "3.0"] {
            assert_eq!(Firmware::Version(new.into()).refusal(), None, "{new}");
        }
        assert_eq!(
            Firmware::Version("2.6.0".into()).to_string(),
            "firmware 2.6.0"
        );
        let unknown = Firmware::Unknown("no reply".into());
        assert_eq!(unknown.refusal(), None);
        assert_eq!(unknown.to_string(), "firmware version unknown (no reply)");
        let garbled = Firmware::Version("beta".into());
        assert_eq!(garbled.refusal(), None);
        assert!(garbled.to_string().starts_with("firmware version unknown"));
    }
}
