//! The Kortex messages a trajectory dispatcher needs, written by hand from
//! the field numbers in `shared/notes/kortex-protocol.md` (Kortex API 2.6.0),
//! and the service and rpc ids. Enums are plain `int32` fields with their
//! values as constants; fields the notes do not give are left out (prost
//! skips unknown fields when decoding).

/// One call: its name (for errors), service id and rpc id.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rpc {
    pub name: &'static str,
    pub service: u16,
    pub function: u16,
}

pub const SESSION: u16 = 1;
pub const BASE: u16 = 2;
pub const BASE_CYCLIC: u16 = 3;
pub const CONTROL_CONFIG: u16 = 16;

const fn session(name: &'static str, function: u16) -> Rpc {
    Rpc {
        name,
        service: SESSION,
        function,
    }
}
const fn base(name: &'static str, function: u16) -> Rpc {
    Rpc {
        name,
        service: BASE,
        function,
    }
}

pub const CREATE_SESSION: Rpc = session("Session.CreateSession", 1);
pub const CLOSE_SESSION: Rpc = session("Session.CloseSession", 2);
pub const KEEP_ALIVE: Rpc = session("Session.KeepAlive", 3);

pub const EXECUTE_ACTION: Rpc = base("Base.ExecuteAction", 48);
pub const STOP_ACTION: Rpc = base("Base.StopAction", 50);
pub const UNSUBSCRIBE: Rpc = base("Base.Unsubscribe", 97);
pub const ACTION_TOPIC: Rpc = base("Base.ActionTopic", 106);
pub const STOP: Rpc = base("Base.Stop", 112);
pub const GET_MEASURED_CARTESIAN_POSE: Rpc = base("Base.GetMeasuredCartesianPose", 115);
pub const SEND_GRIPPER_COMMAND: Rpc = base("Base.SendGripperCommand", 136);
pub const GET_MEASURED_GRIPPER_MOVEMENT: Rpc = base("Base.GetMeasuredGripperMovement", 137);
pub const APPLY_EMERGENCY_STOP: Rpc = base("Base.ApplyEmergencyStop", 145);
pub const CLEAR_FAULTS: Rpc = base("Base.ClearFaults", 146);
pub const SET_SERVOING_MODE: Rpc = base("Base.SetServoingMode", 152);
pub const GET_ARM_STATE: Rpc = base("Base.GetArmState", 175);
pub const GET_FIRMWARE_BUNDLE_VERSIONS: Rpc = base("Base.GetFirmwareBundleVersions", 224);
pub const EXECUTE_WAYPOINT_TRAJECTORY: Rpc = base("Base.ExecuteWaypointTrajectory", 226);
pub const VALIDATE_WAYPOINT_LIST: Rpc = base("Base.ValidateWaypointList", 235);

/// Every rpc above, for naming a function id seen on the wire.
pub const ALL: [Rpc; 18] = [
    CREATE_SESSION,
    CLOSE_SESSION,
    KEEP_ALIVE,
    EXECUTE_ACTION,
    STOP_ACTION,
    UNSUBSCRIBE,
    ACTION_TOPIC,
    STOP,
    GET_MEASURED_CARTESIAN_POSE,
    SEND_GRIPPER_COMMAND,
    GET_MEASURED_GRIPPER_MOVEMENT,
    APPLY_EMERGENCY_STOP,
    CLEAR_FAULTS,
    SET_SERVOING_MODE,
    GET_ARM_STATE,
    GET_FIRMWARE_BUNDLE_VERSIONS,
    EXECUTE_WAYPOINT_TRAJECTORY,
    VALIDATE_WAYPOINT_LIST,
];

pub fn rpc_named(service: u16, function: u16) -> Option<Rpc> {
    ALL.into_iter()
        .find(|r| r.service == service && r.function == function)
}

/// SubErrorCodes CONTROL_OUTSIDE_WORKSPACE (all of them are named in `codes`).
pub const CONTROL_OUTSIDE_WORKSPACE: u32 = 56;

#[derive(Clone, Copy, PartialEq, Eq, prost::Message)]
pub struct Empty {}

/// Credentials travel in this message only; it is never printed (no Debug
/// of its fields: prost's derive would print the password).
#[derive(Clone, PartialEq, Eq, prost::Message)]
#[prost(skip_debug)]
pub struct CreateSessionInfo {
    #[prost(string, tag = "1")]
    pub username: String,
    #[prost(uint32, tag = "2")]
    pub session_inactivity_timeout: u32,
    #[prost(string, tag = "3")]
    pub password: String,
    #[prost(uint32, tag = "4")]
    pub connection_inactivity_timeout: u32,
}

impl std::fmt::Debug for CreateSessionInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CreateSessionInfo")
            .field(
                "session_inactivity_timeout",
                &self.session_inactivity_timeout,
            )
            .field(
                "connection_inactivity_timeout",
                &self.connection_inactivity_timeout,
            )
            .finish_non_exhaustive()
    }
}

/// Position in m, orientation in degrees.
#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct Pose {
    #[prost(float, tag = "1")]
    pub x: f32,
    #[prost(float, tag = "2")]
    pub y: f32,
    #[prost(float, tag = "3")]
    pub z: f32,
    #[prost(float, tag = "4")]
    pub theta_x: f32,
    #[prost(float, tag = "5")]
    pub theta_y: f32,
    #[prost(float, tag = "6")]
    pub theta_z: f32,
}

pub const REFERENCE_FRAME_BASE: i32 = 3;

#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct CartesianWaypoint {
    #[prost(message, optional, tag = "1")]
    pub pose: Option<Pose>,
    #[prost(int32, tag = "2")]
    pub reference_frame: i32,
    #[prost(float, tag = "3")]
    pub maximum_linear_velocity: f32,
    #[prost(float, tag = "4")]
    pub maximum_angular_velocity: f32,
    #[prost(float, tag = "5")]
    pub blending_radius: f32,
}

/// Its fields are not in the notes; never sent by this client.
#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct AngularWaypoint {}

#[derive(Clone, PartialEq, prost::Oneof)]
pub enum WaypointKind {
    #[prost(message, tag = "2")]
    AngularWaypoint(AngularWaypoint),
    #[prost(message, tag = "3")]
    CartesianWaypoint(CartesianWaypoint),
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct Waypoint {
    #[prost(string, tag = "1")]
    pub name: String,
    #[prost(oneof = "WaypointKind", tags = "2, 3")]
    pub kind: Option<WaypointKind>,
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct WaypointList {
    #[prost(message, repeated, tag = "1")]
    pub waypoints: Vec<Waypoint>,
    /// 0 = the arm's optimal duration.
    #[prost(float, tag = "2")]
    pub duration: f32,
    #[prost(bool, tag = "3")]
    pub use_optimal_blending: bool,
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct WaypointValidationReport {
    #[prost(message, optional, tag = "1")]
    pub trajectory_error_report: Option<TrajectoryErrorReport>,
    #[prost(message, optional, tag = "2")]
    pub optimal_waypoint_list: Option<WaypointList>,
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct TrajectoryErrorReport {
    #[prost(message, repeated, tag = "1")]
    pub trajectory_error_elements: Vec<TrajectoryErrorElement>,
}

pub const OUTSIDE_WORKSPACE: i32 = 1;
pub const INVALID_CARTESIAN_LINEAR_VELOCITY: i32 = 22;
pub const INVALID_BLENDING_RADIUS: i32 = 28;

pub fn trajectory_error_name(t: i32) -> &'static str {
    match t {
        OUTSIDE_WORKSPACE => "OUTSIDE_WORKSPACE",
        INVALID_CARTESIAN_LINEAR_VELOCITY => "INVALID_CARTESIAN_LINEAR_VELOCITY",
        INVALID_BLENDING_RADIUS => "INVALID_BLENDING_RADIUS",
        _ => "trajectory error",
    }
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct TrajectoryErrorElement {
    #[prost(int32, tag = "1")]
    pub error_type: i32,
    #[prost(float, tag = "3")]
    pub error_value: f32,
    #[prost(float, tag = "4")]
    pub min_value: f32,
    #[prost(float, tag = "5")]
    pub max_value: f32,
    #[prost(uint32, tag = "6")]
    pub index: u32,
    #[prost(string, tag = "7")]
    pub message: String,
    #[prost(uint32, tag = "8")]
    pub waypoint_index: u32,
}

#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct NotificationOptions {
    #[prost(int32, tag = "1")]
    pub r#type: i32,
    #[prost(uint32, tag = "2")]
    pub rate_m_sec: u32,
    #[prost(float, tag = "3")]
    pub threshold_value: f32,
}

#[derive(Clone, Copy, PartialEq, Eq, prost::Message)]
pub struct NotificationHandle {
    #[prost(uint32, tag = "1")]
    pub identifier: u32,
}

pub const ACTION_END: i32 = 1;
pub const ACTION_ABORT: i32 = 2;
pub const ACTION_PAUSE: i32 = 3;
pub const ACTION_START: i32 = 4;
pub const ACTION_FEEDBACK: i32 = 11;

/// The fields a dispatcher reads (timestamp, user_handle, connection and
/// trajectory_info are skipped).
#[derive(Clone, Copy, PartialEq, Eq, prost::Message)]
pub struct ActionNotification {
    #[prost(int32, tag = "1")]
    pub action_event: i32,
    /// Base.proto: "identifies the action for which this event occured".
    #[prost(message, optional, tag = "2")]
    pub handle: Option<ActionHandle>,
    /// A SubErrorCodes value, for an ACTION_ABORT.
    #[prost(uint32, tag = "5")]
    pub abort_details: u32,
}

/// Its action_type (2) and permission (3) are skipped.
#[derive(Clone, Copy, PartialEq, Eq, prost::Message)]
pub struct ActionHandle {
    #[prost(uint32, tag = "1")]
    pub identifier: u32,
}

pub const GRIPPER_SPEED: i32 = 2;
pub const GRIPPER_POSITION: i32 = 3;

#[derive(Clone, PartialEq, prost::Message)]
pub struct GripperCommand {
    #[prost(int32, tag = "1")]
    pub mode: i32,
    #[prost(message, optional, tag = "2")]
    pub gripper: Option<Gripper>,
    #[prost(uint32, tag = "3")]
    pub duration: u32,
}

#[derive(Clone, PartialEq, prost::Message)]
pub struct Gripper {
    #[prost(message, repeated, tag = "1")]
    pub finger: Vec<Finger>,
}

/// GetMeasuredGripperMovement's request: which measurement (GRIPPER_POSITION).
#[derive(Clone, Copy, PartialEq, Eq, prost::Message)]
pub struct GripperRequest {
    #[prost(int32, tag = "1")]
    pub mode: i32,
}

#[derive(Clone, PartialEq, Eq, prost::Message)]
pub struct FirmwareBundleVersions {
    #[prost(string, tag = "1")]
    pub main_bundle_version: String,
    #[prost(message, repeated, tag = "2")]
    pub components_versions: Vec<FirmwareComponentVersion>,
}

#[derive(Clone, PartialEq, Eq, prost::Message)]
pub struct FirmwareComponentVersion {
    #[prost(string, tag = "1")]
    pub name: String,
    #[prost(string, tag = "2")]
    pub version: String,
    #[prost(uint32, tag = "3")]
    pub device_id: u32,
}

/// value: position 0 open .. 1 closed.
#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct Finger {
    #[prost(uint32, tag = "1")]
    pub finger_identifier: u32,
    #[prost(float, tag = "2")]
    pub value: f32,
}

pub const SINGLE_LEVEL_SERVOING: i32 = 2;

#[derive(Clone, Copy, PartialEq, Eq, prost::Message)]
pub struct ServoingModeInformation {
    #[prost(int32, tag = "1")]
    pub servoing_mode: i32,
}

/// Common.proto ArmState (all of them are named in `codes`).
pub const ARM_STATE_IN_FAULT: i32 = 4;
pub const ARM_STATE_SERVOING_READY: i32 = super::codes::SERVOING_READY;

#[derive(Clone, Copy, PartialEq, Eq, prost::Message)]
pub struct ArmStateInformation {
    #[prost(int32, tag = "1")]
    pub active_state: i32,
}

#[cfg(test)]
mod tests {
    use super::*;
    use prost::Message;

    #[test]
    fn fields_go_on_the_wire_with_the_notes_numbers() {
        // Field 2 (reference_frame), varint 3: key (2 << 3) | 0 = 0x10.
        let w = CartesianWaypoint {
            reference_frame: REFERENCE_FRAME_BASE,
            ..Default::default()
        };
        assert_eq!(w.encode_to_vec(), vec![0x10, 3]);
        // waypoint_index is field 8, a varint: key (8 << 3) | 0 = 0x40.
        let e = TrajectoryErrorElement {
            waypoint_index: 5,
            ..Default::default()
        };
        assert_eq!(e.encode_to_vec(), vec![0x40, 5]);
        // Pose.theta_z is field 6, a 32-bit float: key (6 << 3) | 5 = 0x35.
        let p = Pose {
            theta_z: 1.0,
            ..Default::default()
        };
        assert_eq!(
            p.encode_to_vec(),
            [vec![0x35], 1.0f32.to_le_bytes().to_vec()].concat()
        );
    }

    #[test]
    fn a_waypoint_list_round_trips() {
        let list = WaypointList {
            waypoints: vec![Waypoint {
                name: "w0".into(),
                kind: Some(WaypointKind::CartesianWaypoint(CartesianWaypoint {
                    pose: Some(Pose {
                        x: 0.4,
                        y: -0.1,
                        z: 0.2,
                        theta_x: 180.0,
                        theta_y: 0.0,
                        theta_z: 45.0,
                    }),
                    reference_frame: REFERENCE_FRAME_BASE,
                    maximum_linear_velocity: 0.3,
                    maximum_angular_velocity: 0.0,
                    blending_radius: 0.01,
                })),
            }],
            duration: 0.0,
            use_optimal_blending: false,
        };
        let back = WaypointList::decode(list.encode_to_vec().as_slice()).unwrap();
        assert_eq!(back, list);
    }

    #[test]
    fn credentials_are_not_in_the_debug_output() {
        let info = CreateSessionInfo {
            username: "operator-name".into(),
            password: "pa55word".into(),
            session_inactivity_timeout: 60000,
            connection_inactivity_timeout: 2000,
        };
        let s = format!("{info:?}");
        assert!(
            !s.contains("pa55word") && !s.contains("operator-name"),
            "{s}"
        );
    }

    #[test]
    fn function_uids_and_names() {
        assert_eq!(rpc_named(2, 226), Some(EXECUTE_WAYPOINT_TRAJECTORY));
        assert_eq!(rpc_named(1, 3), Some(KEEP_ALIVE));
        assert_eq!(rpc_named(2, 137), Some(GET_MEASURED_GRIPPER_MOVEMENT));
        assert_eq!(rpc_named(2, 224), Some(GET_FIRMWARE_BUNDLE_VERSIONS));
    }
}
