//! The messages of docs/protocol.md: what a client may send, validated, and the
//! server's text messages.

use crate::geom::scene::Colour;
use crate::rl::config::limits::WORKSPACE;
use crate::rl::task::Episode;
use crate::stack::proposal::Object;
use crate::util::excerpt;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use ts_rs::TS;

pub const SUBPROTOCOL: &str = "ibcdmp.v1";
pub const PROTOCOL: u32 = 1;
/// The largest client message taken (bytes).
pub const MAX_MESSAGE: usize = 64 * 1024;
/// The most fields a client message may have (every message has at most 5).
pub const MAX_FIELDS: usize = 16;

/// A point in the robot's base frame, z up (m).
pub type Point = [f64; 3];

/// What a client sends: one of `ClientMessage` and an optional number `id`
/// that the answer quotes.
#[derive(Debug, Clone, PartialEq, Serialize, TS)]
pub struct ClientRequest {
    #[serde(skip_serializing_if = "Option::is_none")]
    #[ts(optional, type = "number | null")]
    pub id: Option<Value>,
    #[serde(flatten)]
    pub message: ClientMessage,
}

/// Every message a client may send (docs/protocol.md, "Client to server").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, TS)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ClientMessage {
    /// Sets the shared probe and rolls the policy out (`shipped` when absent).
    Probe {
        goal: Point,
        obstacle: Point,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[ts(optional = nullable)]
        policy: Option<String>,
    },
    /// Shows one shipped demonstration (null: none).
    PickDemo {
        #[serde(default)]
        #[ts(optional = nullable)]
        index: Option<usize>,
    },
    StackGenerate {
        seed: u64,
    },
    StackMove {
        object: ObjectName,
        position: Point,
    },
    /// Confirms the plan as drawn at `revision`, with the session's token.
    StackConfirm {
        revision: u64,
        token: String,
    },
    StackDispatch {
        revision: u64,
        token: String,
    },
    StackReplan {},
    StackEstop {},
    ScanCheck {
        pose: String,
    },
    ScanConfirm {
        scan: u64,
        token: String,
    },
    ScanSave {},
}

/// An object of the stacking scene, as a client names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, TS)]
#[serde(rename_all = "snake_case")]
pub enum ObjectName {
    Red,
    Orange,
    Blue,
    Cup,
    Goal,
}

impl From<ObjectName> for Object {
    fn from(name: ObjectName) -> Object {
        match name {
            ObjectName::Red => Object::Cube(Colour::Red),
            ObjectName::Orange => Object::Cube(Colour::Orange),
            ObjectName::Blue => Object::Cube(Colour::Blue),
            ObjectName::Cup => Object::Cup,
            ObjectName::Goal => Object::Goal,
        }
    }
}

/// A validated client request, as the server answers it.
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    Probe {
        id: Option<Value>,
        goal: [f64; 3],
        obstacle: [f64; 3],
        policy: Option<String>,
    },
    PickDemo {
        id: Option<Value>,
        index: Option<usize>,
    },
    /// The stacking task (docs/protocol.md, "Stacking").
    Stack {
        id: Option<Value>,
        request: StackRequest,
    },
}

#[derive(Debug, Clone, PartialEq)]
pub enum StackRequest {
    Generate {
        seed: u64,
    },
    Move {
        object: Object,
        position: [f64; 3],
    },
    /// These two need the session's token.
    Confirm {
        revision: u64,
        token: String,
    },
    Dispatch {
        revision: u64,
        token: String,
    },
    Estop,
    Replan,
    /// The camera's scan: check the move to a scan pose; confirm the move
    /// checked as `scan` (with the session's token); save the tool's pose.
    ScanCheck {
        pose: String,
    },
    ScanConfirm {
        scan: u64,
        token: String,
    },
    ScanSave,
}

impl Request {
    /// The id the request quoted, for its answer.
    pub fn id(&self) -> Option<Value> {
        match self {
            Request::Probe { id, .. }
            | Request::PickDemo { id, .. }
            | Request::Stack { id, .. } => id.clone(),
        }
    }

    fn new(id: Option<Value>, message: ClientMessage) -> Request {
        use ClientMessage as M;
        let stack = |request| Request::Stack {
            id: id.clone(),
            request,
        };
        match message {
            M::Probe {
                goal,
                obstacle,
                policy,
            } => Request::Probe {
                id,
                goal,
                obstacle,
                policy,
            },
            M::PickDemo { index } => Request::PickDemo { id, index },
            M::StackGenerate { seed } => stack(StackRequest::Generate { seed }),
            M::StackMove { object, position } => stack(StackRequest::Move {
                object: object.into(),
                position,
            }),
            M::StackConfirm { revision, token } => stack(StackRequest::Confirm { revision, token }),
            M::StackDispatch { revision, token } => {
                stack(StackRequest::Dispatch { revision, token })
            }
            M::StackReplan {} => stack(StackRequest::Replan),
            M::StackEstop {} => stack(StackRequest::Estop),
            M::ScanCheck { pose } => stack(StackRequest::ScanCheck { pose }),
            M::ScanConfirm { scan, token } => stack(StackRequest::ScanConfirm { scan, token }),
            M::ScanSave {} => stack(StackRequest::ScanSave),
        }
    }
}

/// A refused message: the id it quoted, if any could be read, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Refusal {
    pub id: Option<Value>,
    pub message: String,
}

impl Refusal {
    pub fn to_json(&self) -> String {
        error(self.id.clone(), &self.message)
    }
}

/// Parses and checks one text message from a client.
pub fn parse(text: &str) -> Result<Request, Refusal> {
    let refuse = |id: Option<Value>, message: String| Refusal { id, message };
    if text.len() > MAX_MESSAGE {
        return Err(refuse(
            None,
            format!(
                "message of {} bytes: expected at most {MAX_MESSAGE}",
                text.len()
            ),
        ));
    }
    // Counted first, without building it: a message of thousands of fields
    // costs one pass, no allocation (a text that is not an object is refused below).
    if let Ok(FieldCount(n)) = serde_json::from_str::<FieldCount>(text) {
        if n > MAX_FIELDS {
            return Err(refuse(
                None,
                format!("a message of {n} fields: expected at most {MAX_FIELDS} (type, id and its own, docs/protocol.md)"),
            ));
        }
    }
    let value: Value = serde_json::from_str(text).map_err(|e| {
        refuse(
            None,
            format!(
                "not JSON ({}): {}",
                excerpt::message(&e.to_string()),
                excerpt::quoted(text)
            ),
        )
    })?;
    let Value::Object(mut body) = value else {
        return Err(refuse(
            None,
            format!("expected a JSON object, got {}", excerpt::quoted(text)),
        ));
    };
    // The id first, so that every later refusal can quote it.
    let id = match body.remove("id") {
        None | Some(Value::Null) => None,
        Some(v @ Value::Number(_)) => Some(v),
        Some(other) => {
            return Err(refuse(
                None,
                format!("\"id\": {}: expected a number", shown(&other)),
            ))
        }
    };
    let message = read(body).map_err(|m| refuse(id.clone(), m))?;
    check(&message).map_err(|m| refuse(id.clone(), m))?;
    Ok(Request::new(id, message))
}

/// The number of fields of a JSON object, its values skipped unread.
struct FieldCount(usize);

impl<'de> Deserialize<'de> for FieldCount {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<FieldCount, D::Error> {
        struct Count;
        impl<'de> serde::de::Visitor<'de> for Count {
            type Value = FieldCount;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a JSON object")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<FieldCount, A::Error> {
                use serde::de::IgnoredAny;
                let mut n = 0;
                while map.next_entry::<IgnoredAny, IgnoredAny>()?.is_some() {
                    n += 1;
                }
                Ok(FieldCount(n))
            }
        }
        d.deserialize_map(Count)
    }
}

/// Deserialises a message, its serde error put in the protocol's words.
fn read(mut body: Map<String, Value>) -> Result<ClientMessage, String> {
    // A missing or non-string type is read as "", so that serde's answer lists the types.
    let kind = match body.get("type") {
        Some(Value::String(_)) => None,
        other => Some(other.map_or("missing".to_string(), shown)),
    };
    if kind.is_some() {
        body.insert("type".into(), Value::String(String::new()));
    }
    let err = match serde_json::from_value(Value::Object(body.clone())) {
        Ok(message) => return Ok(message),
        Err(e) => e.to_string(),
    };
    let names = |list: &str| list.replace('`', "\"");
    if let Some(rest) = err.strip_prefix("unknown variant `") {
        let (given, expected) = rest.split_once("`, expected ").unwrap_or((rest, ""));
        // The message's type, not a field's (an object's name is a variant too).
        if kind.is_some() || body["type"] == given {
            let given = kind.unwrap_or_else(|| format!("\"{}\"", excerpt::cut(given, 40)));
            return Err(format!("\"type\": {given}: expected {}", names(expected)));
        }
    }
    if let Some(rest) = err.strip_prefix("missing field `") {
        let field = rest.trim_end_matches('`');
        return Err(format!(
            "\"{field}\" is missing: expected {}",
            expected(field)
        ));
    }
    if let Some(rest) = err.strip_prefix("unknown field `") {
        let (field, allowed) = rest.split_once('`').unwrap_or((rest, ""));
        let allowed = allowed.trim_start_matches(", ");
        return Err(format!(
            "unknown field \"{}\": {}",
            excerpt::cut(field, 40),
            names(allowed)
        ));
    }
    // serde names no field in a wrong value's error: it reads the fields in
    // order and fails at the first wrong one, so that is the first whose value
    // does not read as its field's type (one look at each, whatever the size).
    let culprit = body
        .iter()
        .find(|(k, v)| *k != "type" && !reads_as_its_field(k, v));
    match culprit {
        Some((field, value)) => Err(format!(
            "\"{field}\": {}: expected {}",
            shown(value),
            expected(field)
        )),
        None => Err(excerpt::message(&err)),
    }
}

/// Whether `value` reads as the type of the field `field` has in some message
/// (a name no message has reads as anything: serde calls it unknown).
fn reads_as_its_field(field: &str, value: &Value) -> bool {
    fn reads<T: serde::de::DeserializeOwned>(v: &Value) -> bool {
        T::deserialize(v).is_ok()
    }
    match field {
        "goal" | "obstacle" | "position" => reads::<Point>(value),
        "policy" => reads::<Option<String>>(value),
        "index" => reads::<Option<usize>>(value),
        "seed" | "revision" | "scan" => reads::<u64>(value),
        "object" => reads::<ObjectName>(value),
        "token" | "pose" => reads::<String>(value),
        _ => true,
    }
}

/// What a field must hold, in the words of docs/protocol.md.
fn expected(field: &str) -> String {
    match field {
        "goal" | "obstacle" | "position" => {
            format!("[x, y, z] in metres, each within {WORKSPACE} m of the origin")
        }
        "policy" => "a policy name (a string of at most 256 bytes)".into(),
        "index" => "a demonstration number (0 or more) or null".into(),
        "seed" => "a whole number (0 or more)".into(),
        "object" => "\"red\", \"orange\", \"blue\", \"cup\" or \"goal\"".into(),
        "revision" => "the plan's revision as drawn (a whole number)".into(),
        "token" => "the session's token (the one in the page's URL)".into(),
        "pose" => "a scan pose's name (/scan lists them)".into(),
        "scan" => "the number of the scan checked (/scan's checked.id)".into(),
        other => format!(
            "the value docs/protocol.md gives \"{}\"",
            excerpt::cut(other, 40)
        ),
    }
}

/// What serde cannot say: finite points within the workspace, bounded strings.
fn check(message: &ClientMessage) -> Result<(), String> {
    let point = |field: &str, p: &Point| {
        if p.iter().all(|x| x.is_finite() && x.abs() <= WORKSPACE) {
            Ok(())
        } else {
            Err(format!(
                "\"{field}\": {}: expected {}",
                excerpt::cut(&format!("{p:?}"), 60),
                expected(field)
            ))
        }
    };
    let text = |field: &str, s: &str, bytes: std::ops::RangeInclusive<usize>| {
        if bytes.contains(&s.len()) {
            Ok(())
        } else {
            Err(format!(
                "\"{field}\": {}: expected {}",
                excerpt::quoted(s),
                expected(field)
            ))
        }
    };
    match message {
        ClientMessage::Probe {
            goal,
            obstacle,
            policy,
        } => {
            point("goal", goal)?;
            point("obstacle", obstacle)?;
            policy.as_deref().map_or(Ok(()), |p| text("policy", p, 0..=256))
        }
        ClientMessage::StackMove { position, .. } => point("position", position),
        ClientMessage::StackConfirm { token, .. }
        | ClientMessage::StackDispatch { token, .. }
        // An empty token is the server's to refuse, as a wrong one.
        | ClientMessage::ScanConfirm { token, .. } => text("token", token, 0..=256),
        ClientMessage::ScanCheck { pose } => text("pose", pose, 1..=64),
        ClientMessage::PickDemo { .. }
        | ClientMessage::StackGenerate { .. }
        | ClientMessage::StackReplan {}
        | ClientMessage::StackEstop {}
        | ClientMessage::ScanSave {} => Ok(()),
    }
}

fn shown(v: &Value) -> String {
    excerpt::cut(&v.to_string(), 60)
}

/// Every text message the server sends (docs/protocol.md, "Server to client").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, TS)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ServerMessage {
    /// The first message of a connection.
    Hello {
        protocol: u32,
        /// Random per server process: a client that sees another one clears its scene.
        session: String,
        server: String,
        frame: String,
    },
    /// Clear the scene: the node frames up to `snapshot_end` are the whole scene.
    Snapshot {
        version: u64,
    },
    SnapshotEnd {
        version: u64,
    },
    /// Remove the node at `path` and every node below it.
    Remove {
        path: String,
    },
    /// A stacking or scan request was taken; the plan is now at `revision`
    /// (null: the e-stop's ack, before the core has taken it).
    StackAck {
        #[ts(type = "number | null")]
        id: Option<Value>,
        revision: Option<u64>,
        message: String,
        /// What the message is (the page styles it by this).
        kind: MessageKind,
    },
    /// A request was refused; the connection stays up.
    Error {
        #[ts(type = "number | null")]
        id: Option<Value>,
        message: String,
    },
    /// The answer to this client's probe.
    ProbeResult {
        #[ts(type = "number | null")]
        id: Option<Value>,
        revision: u64,
        policy: String,
        l_ar: f64,
        collided: bool,
        final_error: f64,
        length_ratio: f64,
        highest_point: f64,
        positions: Vec<Point>,
        /// One line per sampling domain of the session's preset the goal and
        /// obstacle lie outside of, naming it and what is outside (empty: inside both).
        outside: Vec<String>,
    },
}

impl ServerMessage {
    pub fn to_text(&self) -> String {
        serde_json::to_string(self).expect("a server message always serialises")
    }
}

pub fn hello(session: &str) -> String {
    ServerMessage::Hello {
        protocol: PROTOCOL,
        session: session.into(),
        server: concat!("ibcdmp ", env!("CARGO_PKG_VERSION")).into(),
        frame: "z-up, metres (the robot's base frame)".into(),
    }
    .to_text()
}

pub fn snapshot(version: u64) -> String {
    ServerMessage::Snapshot { version }.to_text()
}

pub fn snapshot_end(version: u64) -> String {
    ServerMessage::SnapshotEnd { version }.to_text()
}

pub fn remove(path: &str) -> String {
    ServerMessage::Remove { path: path.into() }.to_text()
}

/// A stacking request was taken; the plan is now at `revision`; what the task says of it.
pub fn stack_ack(id: Option<Value>, revision: u64, said: &crate::app::Said) -> String {
    ServerMessage::StackAck {
        id,
        revision: Some(revision),
        message: said.text.clone(),
        kind: said.kind.into(),
    }
    .to_text()
}

/// The e-stop's ack, sent by the server as soon as the arm's flag is set,
/// before the core has taken it: no revision.
pub fn estop_ack(id: Option<Value>) -> String {
    ServerMessage::StackAck {
        id,
        revision: None,
        message:
            "E-STOP sent: the arm stops at its next measured pose (/stack/status says when it has)"
                .into(),
        kind: MessageKind::Warning,
    }
    .to_text()
}

pub fn error(id: Option<Value>, message: &str) -> String {
    ServerMessage::Error {
        id,
        message: message.into(),
    }
    .to_text()
}

/// The answer to a probe: the rollout's numbers and its positions (and no
/// domain warning: `probe_answer` gives them).
pub fn probe_result(
    id: Option<Value>,
    revision: u64,
    policy: &str,
    episode: &Episode,
    metrics: &crate::rl::paths::PathMetrics,
) -> String {
    probe_answer(id, revision, policy, episode, metrics, Vec::new())
}

/// The answer to a probe, with the domains its scene lies outside of (`web::domains`).
pub fn probe_answer(
    id: Option<Value>,
    revision: u64,
    policy: &str,
    episode: &Episode,
    metrics: &crate::rl::paths::PathMetrics,
    outside: Vec<String>,
) -> String {
    ServerMessage::ProbeResult {
        id,
        revision,
        policy: policy.into(),
        l_ar: episode.l_ar,
        collided: episode.collided,
        final_error: episode.final_error,
        length_ratio: metrics.length_ratio,
        highest_point: metrics.highest_point,
        positions: episode.positions.clone(),
        outside,
    }
    .to_text()
}

/// What a message to the operator is (the core's `app::Kind`): every view
/// styles a message by it, from one table (the page's web/words.js).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, TS)]
#[serde(rename_all = "snake_case")]
pub enum MessageKind {
    /// What was asked is done.
    Success,
    /// Work under way, or a fact worth knowing.
    Note,
    /// Done, but look.
    Warning,
    /// A request refused: nothing was done.
    Refusal,
    /// Work failed.
    Error,
}

impl From<crate::app::Kind> for MessageKind {
    fn from(kind: crate::app::Kind) -> MessageKind {
        use crate::app::Kind;
        match kind {
            Kind::Success => MessageKind::Success,
            Kind::Note => MessageKind::Note,
            Kind::Warning => MessageKind::Warning,
            Kind::Refusal => MessageKind::Refusal,
            Kind::Error => MessageKind::Error,
        }
    }
}

/// A scene node's kind and properties (docs/protocol.md, "Node kinds"): a
/// node frame's header carries them as `kind` and `props`.
#[derive(Debug, Clone, PartialEq, Serialize, TS)]
#[serde(tag = "kind", content = "props", rename_all = "snake_case")]
pub enum NodeProps {
    Region(RegionProps),
    Point(PointProps),
    Cylinder(CylinderProps),
    Box(BoxProps),
    Line(LineProps),
    Segments(SegmentsProps),
    Tiles(TilesProps),
    Arm(ArmProps),
    Scan(ScanProps),
    Camera(CameraProps),
    Stack(StackProps),
    Status(StatusProps),
}

/// A node frame's JSON header; its float32 arrays follow it.
#[derive(Debug, Clone, PartialEq, Serialize, TS)]
pub struct NodeHeader<'a> {
    #[serde(rename = "type")]
    #[ts(type = "\"node\"")]
    pub message: &'static str,
    pub path: &'a str,
    #[serde(flatten)]
    pub node: &'a NodeProps,
    /// Each array's name and its number of float32 values, in frame order.
    pub arrays: Vec<(&'a str, usize)>,
}

/// A region on the ground: [x, y] corners (the probe's table region, the
/// stacking workspace).
#[derive(Debug, Clone, PartialEq, Serialize, TS)]
pub struct RegionProps {
    pub min: [f64; 2],
    pub max: [f64; 2],
    pub label: String,
    /// How far beyond it the gripper may pass (m; the stacking workspace's safety check).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[ts(optional)]
    pub margin: Option<f64>,
}

/// A marker: the start, the probe's goal, the stacking GOAL and HOME.
#[derive(Debug, Clone, PartialEq, Serialize, TS)]
pub struct PointProps {
    pub position: Point,
    pub color: String,
    pub label: String,
    /// "start", "goal", "stack_goal" or "home".
    pub role: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    #[ts(optional)]
    pub object: Option<String>,
    /// Of the object's proposal: pending, confirmed, dispatched, rejected.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[ts(optional)]
    pub status: Option<String>,
}

/// The probe's obstacle or the cup: `position` is the centre of its top.
#[derive(Debug, Clone, PartialEq, Serialize, TS)]
pub struct CylinderProps {
    pub position: Point,
    pub radius: f64,
    /// The radius of the reward's penalty band (the cup's safety margin).
    pub band: f64,
    pub color: String,
    pub label: String,
    /// "obstacle" or "cup".
    pub role: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    #[ts(optional)]
    pub object: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    #[ts(optional)]
    pub status: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    #[ts(optional)]
    pub doubtful: Option<bool>,
}

/// A stacking cube: `position` is the centre of its top face.
#[derive(Debug, Clone, PartialEq, Serialize, TS)]
pub struct BoxProps {
    pub position: Point,
    pub edge: f64,
    pub yaw: f64,
    pub color: String,
    pub object: String,
    pub status: String,
    /// The detector placed it with low confidence.
    pub doubtful: bool,
    pub label: String,
}

/// A path (array `positions`: x, y, z per point) and what it is a path of.
#[derive(Debug, Clone, PartialEq, Serialize, TS)]
pub struct LineProps {
    pub color: String,
    pub opacity: f64,
    pub label: String,
    #[serde(flatten)]
    pub of: LineOf,
}

/// What a line shows, beyond its look.
#[derive(Debug, Clone, PartialEq, Serialize, TS)]
#[serde(untagged)]
pub enum LineOf {
    /// The probe's rollout.
    Probe {
        revision: u64,
        l_ar: f64,
        collided: bool,
        final_error: f64,
        length_ratio: f64,
        highest_point: f64,
        /// The sampling domains the probe's scene lies outside of, in words.
        outside: Vec<String>,
    },
    /// A run's latest training episode.
    Training {
        episode: usize,
        l_ar: f64,
        collided: bool,
    },
    /// A picked demonstration's hand or DMP path.
    Demo {
        index: usize,
        goal: Point,
        obstacle: Point,
    },
    /// One of the six planned stacking trajectories.
    Plan {
        /// Null, or why the checks refused it.
        refused: Option<String>,
        revision: u64,
        /// As executed (s).
        duration: f64,
        outside_training: Vec<String>,
        /// Null, or which other view of the move the policy planned it in
        /// (its own frame's path was refused).
        view: Option<String>,
        /// Null, or the largest distance (m) the refinement moved the policy's path.
        refined: Option<f64>,
    },
    /// A path with nothing more to say: a measured one, a scan move, the policy's own.
    Path {},
}

/// Polylines as segments (arrays `positions` and `colors`, per segment end).
#[derive(Debug, Clone, PartialEq, Serialize, TS)]
pub struct SegmentsProps {
    pub label: String,
    /// Polylines in it.
    pub count: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    #[ts(optional)]
    pub policy: Option<String>,
}

/// The outcome map (arrays `l_ar` and `collided`, nx * ny, x fastest).
#[derive(Debug, Clone, PartialEq, Serialize, TS)]
pub struct TilesProps {
    pub nx: usize,
    pub ny: usize,
    pub min: [f64; 2],
    pub max: [f64; 2],
    /// The goals' height.
    pub z: f64,
    pub obstacle: Point,
    pub policy: String,
    pub revision: u64,
    pub label: String,
}

/// The arm stacking plans run on and its link.
#[derive(Debug, Clone, PartialEq, Serialize, TS)]
pub struct ArmProps {
    /// "sim" or "kortex://HOST:PORT".
    pub arm: String,
    /// `state` sim, connecting, up, busy or down, and its `detail`.
    pub link: crate::arm::Link,
}

/// The camera's scan.
#[derive(Debug, Clone, PartialEq, Serialize, TS)]
pub struct ScanProps {
    pub poses: Vec<ScanPose>,
    /// The pose the next check is for.
    pub selected: String,
    /// The move checked and waiting for its confirmation, or running.
    pub checked: Option<CheckedScan>,
    pub running: bool,
    pub message: String,
    pub message_kind: MessageKind,
}

#[derive(Debug, Clone, PartialEq, Serialize, TS)]
pub struct ScanPose {
    pub name: String,
    /// m
    pub translation: Point,
    /// theta_x, theta_y, theta_z (degrees)
    pub rotation: [f64; 3],
}

#[derive(Debug, Clone, PartialEq, Serialize, TS)]
pub struct CheckedScan {
    pub id: u64,
    pub pose: String,
    pub text: String,
}

/// The last gripper-camera frame.
#[derive(Debug, Clone, PartialEq, Serialize, TS)]
pub struct CameraProps {
    pub source: String,
    pub width: u32,
    pub height: u32,
    /// A `data:image/jpeg;base64,` URL of the frame with the outlines drawn.
    pub image: Option<String>,
    pub findings: Vec<Finding>,
    /// Why the frame made no scene.
    pub no_scene: Option<String>,
    /// The tool's pose it was detected at.
    pub pose: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, TS)]
pub struct Finding {
    pub object: String,
    /// found, doubtful, ambiguous or missing.
    pub status: String,
    pub confidence: Option<f64>,
    pub candidates: usize,
    pub text: String,
}

/// The stacking task's state.
#[derive(Debug, Clone, PartialEq, Serialize, TS)]
pub struct StackProps {
    /// Of the scene.
    pub revision: u64,
    pub plan_revision: u64,
    pub plan_current: bool,
    pub plan_status: String,
    pub running: bool,
    /// The plan's state in words, with the next step; and what it is.
    pub message: String,
    pub message_kind: MessageKind,
    /// How many trajectories the checks refused.
    pub refused: usize,
    /// Of the last run.
    pub report: Option<RunReport>,
    /// The trajectory the arm is on while running (0-based).
    pub trajectory: Option<usize>,
    /// Who made the plan.
    pub planning: String,
    /// The plan revision whose run the measured paths (`/stack/measured/N`)
    /// are; null when none are shown (they go once another plan is drawn).
    pub measured_revision: Option<u64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, TS)]
pub struct RunReport {
    pub status: String,
    pub summary: String,
}

/// Runs, policies, notices.
#[derive(Debug, Clone, PartialEq, Serialize, TS)]
pub struct StatusProps {
    pub runs: Vec<RunRow>,
    /// The names a probe may use.
    pub policies: Vec<String>,
    pub probe_policy: String,
    /// Why the last probe failed.
    pub probe_error: Option<String>,
    /// Recent messages, newest last.
    pub notices: Vec<NoticeRow>,
    /// How many demonstrations `pick_demo` can show.
    pub demos: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, TS)]
pub struct RunRow {
    pub name: String,
    pub agent: String,
    pub status: String,
    pub episode: usize,
    pub target: usize,
    pub l_ar: Option<f64>,
    pub l_ar_avg10: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, TS)]
pub struct NoticeRow {
    pub text: String,
    /// What it is: the page styles it by this.
    pub kind: MessageKind,
    /// A refusal or an error (false: what was done, a note, a warning).
    pub error: bool,
    /// The core's clock (s).
    pub at: f64,
}

/// The page's types (web/protocol.d.ts), generated from the ones above.
pub fn typescript() -> String {
    let cfg = ts_rs::Config::new().with_large_int("number");
    let decls = [
        ClientRequest::decl(&cfg),
        ClientMessage::decl(&cfg),
        ObjectName::decl(&cfg),
        ServerMessage::decl(&cfg),
        MessageKind::decl(&cfg),
        NodeHeader::decl(&cfg),
        NodeProps::decl(&cfg),
        RegionProps::decl(&cfg),
        PointProps::decl(&cfg),
        CylinderProps::decl(&cfg),
        BoxProps::decl(&cfg),
        LineProps::decl(&cfg),
        LineOf::decl(&cfg),
        SegmentsProps::decl(&cfg),
        TilesProps::decl(&cfg),
        ArmProps::decl(&cfg),
        crate::arm::Link::decl(&cfg),
        crate::arm::kortex::LinkCheck::decl(&cfg),
        ScanProps::decl(&cfg),
        ScanPose::decl(&cfg),
        CheckedScan::decl(&cfg),
        CameraProps::decl(&cfg),
        Finding::decl(&cfg),
        StackProps::decl(&cfg),
        RunReport::decl(&cfg),
        StatusProps::decl(&cfg),
        RunRow::decl(&cfg),
        NoticeRow::decl(&cfg),
    ];
    let mut out = String::from(
        "// Generated from src/web/protocol.rs by `IBCDMP_WRITE_TYPES=1 cargo test --release --lib web::protocol`: do not edit.\n",
    );
    for decl in decls {
        out.push_str("\nexport ");
        out.push_str(&decl);
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn refused(text: &str) -> Refusal {
        parse(text).expect_err(text)
    }

    #[test]
    fn a_probe_parses() {
        let r = parse(r#"{"type":"probe","id":7,"goal":[0.3,0.3,0.1],"obstacle":[0.1,0.1,0.16]}"#);
        assert_eq!(
            r.unwrap(),
            Request::Probe {
                id: Some(json!(7)),
                goal: [0.3, 0.3, 0.1],
                obstacle: [0.1, 0.1, 0.16],
                policy: None
            }
        );
        let r = parse(r#"{"type":"probe","goal":[0,0,0],"obstacle":[1,1,1],"policy":"ibc-s1"}"#);
        assert!(matches!(r, Ok(Request::Probe { policy: Some(p), .. }) if p == "ibc-s1"));
    }

    #[test]
    fn bad_messages_are_refused_with_the_reason_and_the_id() {
        assert!(refused("junk").message.contains("not JSON"));
        assert!(refused("[1,2]").message.contains("JSON object"));
        assert!(refused(r#"{"id":1}"#).message.contains("\"type\""));
        let r = refused(r#"{"type":"fly","id":3}"#);
        assert_eq!(r.id, Some(json!(3)));
        assert!(r.message.contains("\"fly\""), "{}", r.message);
        let r = refused(r#"{"type":"probe","id":4,"goal":[0,0],"obstacle":[0,0,0]}"#);
        assert_eq!(r.id, Some(json!(4)));
        assert!(r.message.contains("\"goal\""), "{}", r.message);
        // JSON has no NaN; a number beyond f64 or the workspace is refused too.
        assert!(
            refused(r#"{"type":"probe","goal":[NaN,0,0],"obstacle":[0,0,0]}"#)
                .message
                .contains("not JSON")
        );
        let far = refused(r#"{"type":"probe","goal":[1e300,0,0],"obstacle":[0,0,0]}"#);
        assert!(far.message.contains("within 10 m"), "{}", far.message);
        assert!(refused(r#"{"type":"probe","goal":[0,0,0]}"#)
            .message
            .contains("\"obstacle\" is missing"));
        assert!(
            refused(r#"{"type":"probe","goal":[0,0,0],"obstacle":[0,0,0],"gaol":1}"#)
                .message
                .contains("unknown field \"gaol\"")
        );
        assert!(refused(r#"{"type":"probe","id":"x"}"#)
            .message
            .contains("\"id\""));
        assert!(refused(r#"{"type":"pick_demo","index":-1}"#)
            .message
            .contains("\"index\""));
        let huge = format!(r#"{{"type":"probe","pad":"{}"}}"#, "x".repeat(MAX_MESSAGE));
        assert!(refused(&huge).message.contains("at most"));
    }

    /// Issue 35: a probe with thousands of unknown keys after a wrong goal
    /// was re-parsed once per key (12.5 s of CPU); now it is refused for its
    /// size in fields, and a wrong value among a few is named in one look.
    #[test]
    fn a_message_of_many_fields_is_refused_without_looking_at_each() {
        let mut text = String::from(r#"{"type":"probe","goal":"x","obstacle":"x""#);
        for k in 0..5400 {
            text.push_str(&format!(r#","z{k:05}":0"#));
        }
        text.push('}');
        assert!(text.len() < MAX_MESSAGE, "{}", text.len());
        let m = refused(&text).message;
        assert!(m.contains("5403 fields: expected at most 16"), "{m}");
        let few = r#"{"type":"probe","id":1,"goal":[0,0,0],"obstacle":"x"}"#;
        let m = refused(few).message;
        assert!(
            m.starts_with("\"obstacle\": \"x\": expected [x, y, z]"),
            "{m}"
        );
    }

    #[test]
    fn server_messages_are_json_with_their_type() {
        let h: Value = serde_json::from_str(&hello("abc")).unwrap();
        assert_eq!(
            (h["type"].as_str(), h["protocol"].as_u64()),
            (Some("hello"), Some(1))
        );
        assert_eq!(h["session"], "abc");
        let e: Value = serde_json::from_str(&error(Some(json!(2)), "no")).unwrap();
        assert_eq!(
            (e["type"].as_str(), e["id"].as_u64()),
            (Some("error"), Some(2))
        );
    }

    /// web/protocol.d.ts is what `typescript()` makes of the types now.
    #[test]
    fn the_pages_types_are_generated_from_these() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/web/protocol.d.ts");
        let now = typescript();
        if std::env::var_os("IBCDMP_WRITE_TYPES").is_some() {
            std::fs::write(path, &now).unwrap();
        }
        let committed = std::fs::read_to_string(path).unwrap_or_default();
        assert!(
            committed == now,
            "web/protocol.d.ts is stale: regenerate it with `IBCDMP_WRITE_TYPES=1 cargo test --release --lib web::protocol`"
        );
    }

    #[test]
    fn wrong_values_name_their_field_and_what_it_takes() {
        let says = |text: &str, what: &str| {
            let m = refused(text).message;
            assert!(m.contains(what), "{text}: {m}");
        };
        says(
            r#"{"type":"stack_generate","seed":"x"}"#,
            "\"seed\": \"x\": expected a whole number",
        );
        says(
            r#"{"type":"stack_move","object":"cat","position":[0,0,0]}"#,
            "\"object\": \"cat\"",
        );
        says(
            r#"{"type":"stack_confirm","revision":1}"#,
            "\"token\" is missing",
        );
        says(
            r#"{"type":"probe","goal":[0,"a",0],"obstacle":[0,0,0]}"#,
            "\"goal\": [0,\"a\",0]",
        );
        says(
            r#"{"type":"probe","goal":[0,0,0],"obstacle":[0,0,0],"policy":7}"#,
            "\"policy\": 7",
        );
        says(r#"{"type":"scan_check","pose":""}"#, "a scan pose's name");
        says(
            r#"{"type":"stack_estop","now":true}"#,
            "unknown field \"now\"",
        );
        says(r#"{"type":7}"#, "\"type\": 7: expected one of \"probe\"");
        let unknown = refused(r#"{"type":"fly"}"#).message;
        for kind in ["probe", "pick_demo", "stack_move", "scan_save"] {
            assert!(unknown.contains(&format!("\"{kind}\"")), "{unknown}");
        }
        let r = parse(r#"{"type":"stack_move","id":2,"object":"cup","position":[0.3,0.1,0]}"#);
        assert_eq!(
            r.unwrap(),
            Request::Stack {
                id: Some(json!(2)),
                request: StackRequest::Move {
                    object: Object::Cup,
                    position: [0.3, 0.1, 0.0]
                }
            }
        );
        assert!(matches!(
            parse(r#"{"type":"stack_estop"}"#),
            Ok(Request::Stack {
                id: None,
                request: StackRequest::Estop
            })
        ));
    }

    /// The names a generated TypeScript union tells apart by `tag` ("type", "kind").
    fn tags_of(decl: &str, tag: &str) -> Vec<String> {
        let mark = format!("\"{tag}\": \"");
        decl.split(&mark)
            .skip(1)
            .filter_map(|rest| rest.split_once('"').map(|(name, _)| name.to_string()))
            .collect()
    }

    /// The first column's `names` of the tables of docs/protocol.md's section `heading`.
    fn table_of(doc: &str, heading: &str) -> Vec<String> {
        let section = doc
            .split_once(&format!("\n{heading}\n"))
            .unwrap_or_else(|| panic!("docs/protocol.md has no {heading}"))
            .1;
        let section = section.split("\n#").next().unwrap();
        section
            .lines()
            .filter_map(|l| l.strip_prefix("| `"))
            .filter_map(|l| l.split_once('`').map(|(name, _)| name.to_string()))
            .collect()
    }

    /// docs/protocol.md's tables name every message and node kind the types
    /// have, and no other.
    #[test]
    fn the_protocols_tables_are_the_types() {
        let doc = include_str!("../../docs/protocol.md");
        let cfg = ts_rs::Config::new();
        for (heading, decl, tag) in [
            ("## Client to server", ClientMessage::decl(&cfg), "type"),
            ("## Server to client", ServerMessage::decl(&cfg), "type"),
            ("### Node kinds", NodeProps::decl(&cfg), "kind"),
        ] {
            let mut typed = tags_of(&decl, tag);
            let mut documented = table_of(doc, heading);
            typed.sort();
            documented.sort();
            assert!(typed.len() >= 6, "{typed:?}");
            assert_eq!(
                documented, typed,
                "docs/protocol.md's table under {heading:?} (left) against the types of src/web/protocol.rs (right)"
            );
        }
    }
}
