//! Every number the arm can answer with, named, with a short hint for the
//! operator: the error and sub-error codes of an error reply (and of an
//! ACTION_ABORT's details), the action events of a notification, and the arm
//! states. Shown as `NAME [number]: hint`.
//!
//! Provenance: the enums of Kinova's published protobuf files,
//! Kinovarobotics/ros_kortex `kortex_driver/protos/` (Kortex API 2.6.0, commit
//! 6cd75d45f4d00413d73fe2af96f4d0c7d8f234be): `ErrorCodes` and `SubErrorCodes`
//! of Errors.proto, `ActionEvent` of Base.proto, `ArmState` of Common.proto
//! (there prefixed ARMSTATE_). The names and numbers are theirs; the hints
//! are this project's words.

/// One value of an enum: its number, Kinova's name, what it means here.
pub struct Code {
    pub number: u32,
    pub name: &'static str,
    pub hint: &'static str,
}

const fn code(number: u32, name: &'static str, hint: &'static str) -> Code {
    Code { number, name, hint }
}

/// Errors.proto `ErrorCodes`: the frame's error code, in an error reply.
#[rustfmt::skip]
pub const ERROR_CODES: &[Code] = &[
    code(0, "ERROR_NONE", "no error"),
    code(1, "ERROR_PROTOCOL_SERVER", "the arm's protocol server failed the call"),
    code(2, "ERROR_PROTOCOL_CLIENT", "the arm found the request malformed"),
    code(3, "ERROR_DEVICE", "the arm refused or failed the call"),
    code(4, "ERROR_INTERNAL", "an internal error on the arm"),
];

/// Errors.proto `SubErrorCodes`: the detail of an error reply, and of an
/// ACTION_ABORT (`ActionNotification.abort_details`).
#[rustfmt::skip]
pub const SUB_ERROR_CODES: &[Code] = &[
    code(0, "SUB_ERROR_NONE", "no detail"),
    code(1, "METHOD_FAILED", "the call failed"),
    code(2, "UNIMPLEMENTED", "the arm does not implement this call"),
    code(3, "INVALID_PARAM", "a parameter was refused"),
    code(4, "UNSUPPORTED_SERVICE", "the arm does not know this service"),
    code(5, "UNSUPPORTED_METHOD", "the arm does not know this call (older firmware?)"),
    code(6, "TOO_LARGE_ENCODED_FRAME_BUFFER", "the frame is too large for the transport"),
    code(7, "FRAME_ENCODING_ERR", "the arm could not encode the frame"),
    code(8, "FRAME_DECODING_ERR", "the arm could not decode the frame"),
    code(9, "INCOMPATIBLE_HEADER_VERSION", "the frame header's version is not the arm's"),
    code(10, "UNSUPPORTED_FRAME_TYPE", "the arm does not know the frame type"),
    code(11, "UNREGISTERED_NOTIFICATION_RECEIVED", "a notification nobody subscribed to"),
    code(12, "INVALID_SESSION", "the session is not known to the arm (log in again)"),
    code(13, "PAYLOAD_DECODING_ERR", "the arm could not decode the request"),
    code(14, "UNREGISTERED_FRAME_RECEIVED", "a response to no call"),
    code(15, "INVALID_PASSWORD", "wrong password for this user"),
    code(16, "USER_NOT_FOUND", "no such user on the arm"),
    code(17, "ENTITY_NOT_FOUND", "the thing asked for does not exist"),
    code(18, "ROBOT_MOVEMENT_IN_PROGRESS", "the arm is moving: wait for it to stop"),
    code(19, "ROBOT_NOT_MOVING", "nothing to stop: the arm is not moving"),
    code(20, "NO_MORE_STORAGE_SPACE", "the arm's storage is full"),
    code(21, "ROBOT_NOT_READY", "the arm has not finished initialising"),
    code(22, "ROBOT_IN_FAULT", "the arm is in fault: clear it on the arm first"),
    code(23, "ROBOT_IN_MAINTENANCE", "the arm is in maintenance"),
    code(24, "ROBOT_IN_UPDATE_MODE", "the arm is updating its firmware"),
    code(25, "ROBOT_IN_EMERGENCY_STOP", "the arm is e-stopped: clear it before moving"),
    code(26, "SINGLE_LEVEL_SERVOING", "the arm is in single-level servoing"),
    code(27, "LOW_LEVEL_SERVOING", "the arm is in low-level servoing"),
    code(28, "MAPPING_GROUP_NON_ROOT", "a mapping error (non-root group)"),
    code(29, "MAPPING_INVALID_GROUP", "a mapping error (invalid group)"),
    code(30, "MAPPING_INVALID_MAP", "a mapping error (invalid map)"),
    code(31, "MAP_GROUP_INVALID_MAP", "a mapping error (invalid map in group)"),
    code(32, "MAP_GROUP_INVALID_PARENT", "a mapping error (invalid parent)"),
    code(33, "MAP_GROUP_INVALID_CHILD", "a mapping error (invalid child)"),
    code(34, "MAP_GROUP_INVALID_MOVE", "a mapping error (move not supported)"),
    code(35, "MAP_IN_USE", "the map is in use"),
    code(36, "WIFI_CONNECT_ERROR", "the arm could not join the Wi-Fi network"),
    code(37, "UNSUPPORTED_NETWORK_TYPE", "the network type is not supported"),
    code(38, "TOO_LARGE_ENCODED_PAYLOAD_BUFFER", "the payload is too large for the transport"),
    code(39, "UPDATE_PERMISSION_DENIED", "this cannot be changed"),
    code(40, "DELETE_PERMISSION_DENIED", "this cannot be deleted"),
    code(41, "DATABASE_ERROR", "the arm's database failed"),
    code(42, "UNSUPPORTED_OPTION", "the option is not supported"),
    code(43, "UNSUPPORTED_RESOLUTION", "the resolution is not supported"),
    code(44, "UNSUPPORTED_FRAME_RATE", "the frame rate is not supported"),
    code(45, "UNSUPPORTED_BIT_RATE", "the bit rate is not supported"),
    code(46, "UNSUPPORTED_ACTION", "the action is not supported"),
    code(47, "UNSUPPORTED_FOCUS_ACTION", "the focus action is not supported"),
    code(48, "VALUE_IS_ABOVE_MAXIMUM", "a value is above the arm's maximum"),
    code(49, "VALUE_IS_BELOW_MINIMUM", "a value is below the arm's minimum"),
    code(50, "DEVICE_DISCONNECTED", "a device of the arm is not connected"),
    code(51, "DEVICE_NOT_READY", "a device of the arm is not ready"),
    code(52, "INVALID_DEVICE", "no such device on the arm"),
    code(53, "SAFETY_THRESHOLD_REACHED", "a safety threshold was reached"),
    code(54, "INVALID_USER_SESSION_ACCESS", "this session may not make this call"),
    code(55, "CONTROL_MANUAL_STOP", "stopped by hand (or by a Stop)"),
    code(56, "CONTROL_OUTSIDE_WORKSPACE", "the target is outside the arm's workspace"),
    code(57, "CONTROL_ACTUATOR_COUNT_MISMATCH", "the command does not fit the arm's actuator count"),
    code(58, "CONTROL_INVALID_DURATION", "the duration is too short for the arm's limits"),
    code(59, "CONTROL_INVALID_SPEED", "a speed is negative"),
    code(60, "CONTROL_LARGE_SPEED", "a speed is above the arm's limit"),
    code(61, "CONTROL_INVALID_ACCELERATION", "the motion needs too large an acceleration"),
    code(62, "CONTROL_INVALID_TIME_STEP", "the time step does not fit the trajectory"),
    code(63, "CONTROL_LARGE_SIZE", "the trajectory is too long"),
    code(64, "CONTROL_WRONG_MODE", "the arm is not in a trajectory mode"),
    code(65, "CONTROL_JOINT_POSITION_LIMIT", "a joint would pass its limit"),
    code(66, "CONTROL_NO_FILE_IN_MEMORY", "no trajectory computed to start"),
    code(67, "CONTROL_INDEX_OUT_OF_TRAJECTORY", "a point past the trajectory's end"),
    code(68, "CONTROL_ALREADY_RUNNING", "a trajectory is already running"),
    code(69, "CONTROL_WRONG_STARTING_POINT", "the arm is not at the trajectory's first point"),
    code(70, "CONTROL_CARTESIAN_CANNOT_START", "the Cartesian motion cannot start"),
    code(71, "CONTROL_UNDEFINED_CONSTRAINT", "the arm's controller is not initialised"),
    code(72, "CONTROL_UNINITIALIZED", "a constraint is not defined"),
    code(73, "CONTROL_NO_ACTION", "no such action"),
    code(74, "CONTROL_UNDEFINED", "an undefined control error"),
    code(75, "WRONG_SERVOING_MODE", "the arm is not in the right servoing mode"),
    code(76, "CONTROL_WRONG_STARTING_SPEED", "the arm is not at the right speed to start"),
    code(100, "USERNAME_LENGTH_EXCEEDED", "the user name is too long"),
    code(101, "FIRSTNAME_LENGTH_EXCEEDED", "the first name is too long"),
    code(102, "LASTNAME_LENGTH_EXCEEDED", "the last name is too long"),
    code(103, "PASSWORD_LENGTH_EXCEEDED", "the password is too long"),
    code(104, "USERNAME_ALREADY_EXISTS", "the user name is taken"),
    code(105, "USERNAME_EMPTY", "the user name is empty"),
    code(106, "PASSWORD_NOT_CHANGED", "the new password is the old one"),
    code(107, "MAXIMUM_USER_PROFILES_USED", "no more user profiles"),
    code(108, "ROUTER_UNVAILABLE", "the client's router is not available"),
    code(120, "ADDRESS_NOT_IN_VALID_RANGE", "the IP address does not fit the netmask"),
    code(121, "ADDRESS_NOT_CONFIGURABLE", "the IP address cannot be set on this interface"),
    code(130, "SESSION_NOT_IN_CONTROL", "another session controls the arm"),
    code(131, "METHOD_TIMEOUT", "the call timed out on the arm"),
    code(132, "UNSUPPORTED_ROBOT_CONFIGURATION", "not supported on this arm's model"),
    code(133, "NVRAM_READ_FAIL", "the arm could not read its NVRAM"),
    code(134, "NVRAM_WRITE_FAIL", "the arm could not write its NVRAM"),
    code(135, "NETWORK_NO_ADDRESS_ASSIGNED", "the interface has no IP address"),
    code(136, "READ_PERMISSION_DENIED", "this cannot be read"),
    code(137, "CONTROLLER_INVALID_MAPPING", "the mapping does not suit the controller"),
    code(138, "ACTION_IN_USE", "the action is in use"),
    code(139, "SEND_FAILED", "the message could not be sent"),
    code(140, "CONTROL_WAYPOINT_TRAJECTORY_ABORTED", "the arm's controller aborted the waypoint trajectory"),
    code(141, "CONTROL_PERMISSION_DENIED", "the controller denied the routine"),
];

/// Base.proto `ActionEvent`: what an ActionNotification reports.
#[rustfmt::skip]
pub const ACTION_EVENTS: &[Code] = &[
    code(0, "UNSPECIFIED_ACTION_EVENT", "no event given"),
    code(1, "ACTION_END", "the trajectory reached its end"),
    code(2, "ACTION_ABORT", "the arm aborted the trajectory"),
    code(3, "ACTION_PAUSE", "the trajectory paused"),
    code(4, "ACTION_START", "the trajectory started"),
    code(5, "ACTION_PREPROCESS_START", "pre-processing started"),
    code(6, "ACTION_PREPROCESS_ABORT", "pre-processing aborted"),
    code(7, "ACTION_PREPROCESS_END", "pre-processing ended"),
    code(8, "ACTION_POSTPROCESS_START", "post-processing started"),
    code(9, "ACTION_POSTPROCESS_ABORT", "post-processing aborted"),
    code(10, "ACTION_POSTPROCESS_END", "post-processing ended"),
    code(11, "ACTION_FEEDBACK", "feedback on the running trajectory"),
];

/// Common.proto `ArmState`; the hint says what to do before a trajectory is
/// sent. SERVOING_READY ("ready to be controlled") is the one state in which
/// this client sends a trajectory.
#[rustfmt::skip]
pub const ARM_STATES: &[Code] = &[
    code(0, "UNSPECIFIED", "the arm reports no state: restart the arm's controller, then retry"),
    code(1, "BASE_INITIALIZATION", "the base is initialising: wait for it to finish, then retry"),
    code(2, "IDLE", "the arm is not ready for control: wait for SERVOING_READY (or release the brakes on the arm's web app), then retry"),
    code(3, "INITIALIZATION", "the arm is initialising: wait for it to finish, then retry"),
    code(4, "IN_FAULT", "clear the fault on the arm (its web app or the controller), then retry"),
    code(5, "MAINTENANCE", "finish maintenance on the arm's web app, then retry"),
    code(6, "SERVOING_LOW_LEVEL", "another client drives the arm in low-level servoing: stop it (back to single-level servoing), then retry"),
    code(7, "SERVOING_READY", "ready for a trajectory"),
    code(8, "SERVOING_PLAYING_SEQUENCE", "the arm is playing a sequence: stop or let it finish on the arm's web app, then retry"),
    code(9, "SERVOING_MANUALLY_CONTROLLED", "the arm is moved by hand or joystick: release it, then retry"),
    code(10, "BRAKE_RELEASING", "the brakes are being released: wait for it to finish, then retry"),
    code(255, "RESERVED", "the arm reports a state it should never report: restart the arm's controller, then retry"),
];

/// The arm state trajectories are sent in.
pub const SERVOING_READY: i32 = 7;

fn find(table: &'static [Code], number: u32) -> Option<&'static Code> {
    table.iter().find(|c| c.number == number)
}

/// `NAME [n]: hint`, or `unknown [n]` for a number the table does not hold.
fn shown(table: &'static [Code], number: u32) -> String {
    match find(table, number) {
        Some(c) => format!("{} [{number}]: {}", c.name, c.hint),
        None => format!("unknown [{number}]"),
    }
}

/// `NAME [n]`, without the hint.
fn named(table: &'static [Code], number: u32) -> String {
    match find(table, number) {
        Some(c) => format!("{} [{number}]", c.name),
        None => format!("unknown [{number}]"),
    }
}

pub fn error_code(n: u32) -> String {
    shown(ERROR_CODES, n)
}

pub fn sub_error_code(n: u32) -> String {
    shown(SUB_ERROR_CODES, n)
}

pub fn action_event(n: i32) -> String {
    named(ACTION_EVENTS, n as u32)
}

/// An arm state by name and number ("MAINTENANCE \[5\]").
pub fn arm_state(n: i32) -> String {
    named(ARM_STATES, n as u32)
}

/// Why no trajectory is sent in arm state `n`, and what to do; None in SERVOING_READY.
pub fn arm_state_refusal(n: i32) -> Option<String> {
    if n == SERVOING_READY {
        return None;
    }
    let todo = find(ARM_STATES, n as u32).map_or(
        "a state this program does not know: bring the arm to SERVOING_READY, then retry",
        |c| c.hint,
    );
    Some(format!("the arm is in {}: {todo}", arm_state(n)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_table_is_in_order_without_a_number_twice() {
        for table in [ERROR_CODES, SUB_ERROR_CODES, ACTION_EVENTS, ARM_STATES] {
            assert!(table.windows(2).all(|w| w[0].number < w[1].number));
            assert!(table
                .iter()
                .all(|c| !c.name.is_empty() && !c.hint.is_empty()));
        }
        // Errors.proto: 0-76, 100-108, 120-121, 130-141.
        assert_eq!(SUB_ERROR_CODES.len(), 77 + 9 + 2 + 12);
        assert_eq!(ACTION_EVENTS.len(), 12);
    }

    #[test]
    fn codes_are_shown_by_name_with_a_hint_and_the_number_in_brackets() {
        assert_eq!(
            error_code(3),
            "ERROR_DEVICE [3]: the arm refused or failed the call"
        );
        assert!(sub_error_code(15).starts_with("INVALID_PASSWORD [15]: "));
        assert!(sub_error_code(5).starts_with("UNSUPPORTED_METHOD [5]: "));
        assert_eq!(sub_error_code(77), "unknown [77]");
        assert_eq!(action_event(11), "ACTION_FEEDBACK [11]");
        assert_eq!(arm_state_refusal(SERVOING_READY), None);
        assert_eq!(
            arm_state_refusal(5).unwrap(),
            "the arm is in MAINTENANCE [5]: finish maintenance on the arm's web app, then retry"
        );
        for n in (0..=10).chain([255, 99]).filter(|&n| n != SERVOING_READY) {
            assert!(arm_state_refusal(n).unwrap().contains(&format!("[{n}]")));
        }
    }
}
