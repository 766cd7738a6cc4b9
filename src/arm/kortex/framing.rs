//! The parts of the Kortex framing that Kinova does not publish, each with
//! where its number comes from (`../shared/notes/kortex-protocol.md`), kept
//! here and nowhere else. The header's bit layout, the magic and the length
//! prefix are published facts and live in `frame.rs`.
//!
//! Source of the numbers below: two public Kortex codecs agree on them, a
//! minimal C++ client written from the API's traffic and a Rust client written
//! against Kortex's `Frame.proto`. The project's first guesses (service_info as
//! field 2, frame types 1/2/3) were wrong by both. One packet capture of a
//! Kinova client talking to a real Gen3 is still the final word (README,
//! "Running against a real Kinova Gen3"); should it disagree, change this
//! file only.
//!
//! STILL UNVERIFIED: the gripper's finger id (`GRIPPER_FINGER`), which the
//! notes give only by example.

/// frame_info bits 27-24, what the frame is: MSG_FRAME_REQUEST = 1,
/// MSG_FRAME_RESPONSE = 3, MSG_FRAME_NOTIFICATION = 5 (both codecs).
pub const FRAME_TYPE_REQUEST: u8 = 1;
pub const FRAME_TYPE_RESPONSE: u8 = 3;
pub const FRAME_TYPE_NOTIFICATION: u8 = 5;

/// `Header { fixed32 frame_info = 1; fixed32 message_info = 2;
/// fixed32 service_info = 3; fixed32 payload_info = 4; }` (both codecs).
#[derive(Clone, Copy, PartialEq, Eq, prost::Message)]
pub struct Header {
    #[prost(fixed32, tag = "1")]
    pub frame_info: u32,
    #[prost(fixed32, tag = "2")]
    pub message_info: u32,
    #[prost(fixed32, tag = "3")]
    pub service_info: u32,
    #[prost(fixed32, tag = "4")]
    pub payload_info: u32,
}

/// `Frame { Header header = 1; bytes payload = 2; }` (both codecs).
#[derive(Clone, PartialEq, Eq, prost::Message)]
pub struct Frame {
    #[prost(message, optional, tag = "1")]
    pub header: Option<Header>,
    #[prost(bytes = "vec", tag = "2")]
    pub payload: Vec<u8>,
}

/// The payload of a response whose frame_info error code is non-zero:
/// Errors.proto (published) `Error { error_code = 1; error_sub_code = 2;
/// error_sub_string = 3 }`.
#[derive(Clone, PartialEq, Eq, prost::Message)]
pub struct Error {
    #[prost(uint32, tag = "1")]
    pub error_code: u32,
    #[prost(uint32, tag = "2")]
    pub error_sub_code: u32,
    #[prost(string, tag = "3")]
    pub error_sub_string: String,
}

/// UNVERIFIED. `Finger.finger_identifier` of the one finger a GripperCommand
/// names. Kinova's examples send 1 for the Robotiq 2F-85 on the Gen3 (0 is not
/// used); the notes give no list of ids, so this is the examples' value, not a
/// fact. A capture of Kinova's gripper example, or one command with the arm's
/// web app watching the gripper, settles it.
pub const GRIPPER_FINGER: u32 = 1;

/// How a request goes out, for an error that says nothing came back in it.
pub fn layout() -> String {
    format!(
        "Header frame_info 1, message_info 2, service_info 3, payload_info 4; request frame type {FRAME_TYPE_REQUEST}, response {FRAME_TYPE_RESPONSE}, notification {FRAME_TYPE_NOTIFICATION}"
    )
}
