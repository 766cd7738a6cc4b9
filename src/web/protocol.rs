//! The messages of docs/protocol.md: what a client may send, validated, and the
//! server's text messages.

use crate::config::limits::WORKSPACE;
use crate::excerpt;
use crate::stack::proposal::Object;
use crate::stack::scene::Colour;
use crate::task::Episode;
use serde_json::{json, Map, Value};

const TYPES: &str = "\"probe\", \"pick_demo\", \"stack_generate\", \"stack_move\", \"stack_confirm\", \"stack_dispatch\", \"stack_replan\", \"stack_estop\", \"scan_check\", \"scan_confirm\" or \"scan_save\"";

pub const SUBPROTOCOL: &str = "ibcdmp.v1";
pub const PROTOCOL: u32 = 1;
/// The largest client message taken (bytes).
pub const MAX_MESSAGE: usize = 64 * 1024;

/// A validated client request.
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
    let Value::Object(obj) = value else {
        return Err(refuse(
            None,
            format!("expected a JSON object, got {}", excerpt::quoted(text)),
        ));
    };
    let id = match obj.get("id") {
        None | Some(Value::Null) => None,
        Some(v @ Value::Number(_)) => Some(v.clone()),
        Some(other) => return Err(refuse(None, format!("\"id\": {other}: expected a number"))),
    };
    let kind = match obj.get("type") {
        Some(Value::String(s)) => s.as_str(),
        other => {
            return Err(refuse(
                id,
                format!(
                    "\"type\": {}: expected {TYPES}",
                    other.map_or("missing".to_string(), |v| v.to_string())
                ),
            ))
        }
    };
    let fail = |message: String| refuse(id.clone(), message);
    match kind {
        "probe" => {
            known_keys(&obj, &["type", "id", "goal", "obstacle", "policy"]).map_err(fail)?;
            let goal = point(&obj, "goal").map_err(fail)?;
            let obstacle = point(&obj, "obstacle").map_err(fail)?;
            let policy = match obj.get("policy") {
                None | Some(Value::Null) => None,
                Some(Value::String(s)) if s.len() <= 256 => Some(s.clone()),
                Some(other) => {
                    return Err(fail(format!(
                        "\"policy\": {}: expected a policy name (a string of at most 256 bytes)",
                        excerpt::quoted(&other.to_string())
                    )))
                }
            };
            Ok(Request::Probe {
                id,
                goal,
                obstacle,
                policy,
            })
        }
        "pick_demo" => {
            known_keys(&obj, &["type", "id", "index"]).map_err(fail)?;
            let index = match obj.get("index") {
                None | Some(Value::Null) => None,
                Some(v) => Some(v.as_u64().map(|i| i as usize).ok_or_else(|| {
                    fail(format!(
                        "\"index\": {v}: expected a demonstration number (0 or more) or null"
                    ))
                })?),
            };
            Ok(Request::PickDemo { id, index })
        }
        "stack_generate" => {
            known_keys(&obj, &["type", "id", "seed"]).map_err(fail)?;
            let seed = obj
                .get("seed")
                .and_then(Value::as_u64)
                .ok_or_else(|| fail("\"seed\": expected a whole number (0 or more)".to_string()))?;
            Ok(Request::Stack {
                id,
                request: StackRequest::Generate { seed },
            })
        }
        "stack_move" => {
            known_keys(&obj, &["type", "id", "object", "position"]).map_err(fail)?;
            let object =
                match obj.get("object").and_then(Value::as_str) {
                    Some("red") => Object::Cube(Colour::Red),
                    Some("orange") => Object::Cube(Colour::Orange),
                    Some("blue") => Object::Cube(Colour::Blue),
                    Some("cup") => Object::Cup,
                    Some("goal") => Object::Goal,
                    _ => return Err(fail(
                        "\"object\": expected \"red\", \"orange\", \"blue\", \"cup\" or \"goal\""
                            .into(),
                    )),
                };
            let position = point(&obj, "position").map_err(fail)?;
            Ok(Request::Stack {
                id,
                request: StackRequest::Move { object, position },
            })
        }
        "stack_confirm" | "stack_dispatch" => {
            known_keys(&obj, &["type", "id", "revision", "token"]).map_err(fail)?;
            let revision = obj.get("revision").and_then(Value::as_u64).ok_or_else(|| {
                fail("\"revision\": expected the plan's revision as drawn (a whole number)".into())
            })?;
            let token = token(&obj).map_err(fail)?;
            let request = if kind == "stack_confirm" {
                StackRequest::Confirm { revision, token }
            } else {
                StackRequest::Dispatch { revision, token }
            };
            Ok(Request::Stack { id, request })
        }
        "scan_check" => {
            known_keys(&obj, &["type", "id", "pose"]).map_err(fail)?;
            let pose = match obj.get("pose") {
                Some(Value::String(p)) if !p.is_empty() && p.len() <= 64 => p.clone(),
                other => {
                    return Err(fail(format!(
                        "\"pose\": {}: expected a scan pose's name (/scan lists them)",
                        other.map_or("missing".into(), |v| excerpt::quoted(&v.to_string()))
                    )))
                }
            };
            Ok(Request::Stack {
                id,
                request: StackRequest::ScanCheck { pose },
            })
        }
        "scan_confirm" => {
            known_keys(&obj, &["type", "id", "scan", "token"]).map_err(fail)?;
            let scan = obj.get("scan").and_then(Value::as_u64).ok_or_else(|| {
                fail(
                    "\"scan\": expected the number of the scan checked (/scan's checked.id)".into(),
                )
            })?;
            let token = token(&obj).map_err(fail)?;
            Ok(Request::Stack {
                id,
                request: StackRequest::ScanConfirm { scan, token },
            })
        }
        "scan_save" => {
            known_keys(&obj, &["type", "id"]).map_err(fail)?;
            Ok(Request::Stack {
                id,
                request: StackRequest::ScanSave,
            })
        }
        "stack_estop" | "stack_replan" => {
            known_keys(&obj, &["type", "id"]).map_err(fail)?;
            let request = if kind == "stack_estop" {
                StackRequest::Estop
            } else {
                StackRequest::Replan
            };
            Ok(Request::Stack { id, request })
        }
        other => Err(fail(format!(
            "\"type\": \"{}\": expected {TYPES}",
            excerpt::cut(other, 40)
        ))),
    }
}

fn token(obj: &Map<String, Value>) -> Result<String, String> {
    match obj.get("token") {
        Some(Value::String(t)) if t.len() <= 256 => Ok(t.clone()),
        _ => Err("\"token\": expected the session's token (the one in the page's URL)".into()),
    }
}

fn known_keys(obj: &Map<String, Value>, allowed: &[&str]) -> Result<(), String> {
    match obj.keys().find(|k| !allowed.contains(&k.as_str())) {
        Some(k) => Err(format!(
            "unknown field \"{}\": expected one of {}",
            excerpt::cut(k, 40),
            allowed.join(", ")
        )),
        None => Ok(()),
    }
}

fn point(obj: &Map<String, Value>, key: &str) -> Result<[f64; 3], String> {
    let expected = format!("expected [x, y, z] in metres, each within {WORKSPACE} m of the origin");
    let v = obj
        .get(key)
        .ok_or_else(|| format!("\"{key}\" is missing: {expected}"))?;
    let shown = || excerpt::cut(&v.to_string(), 60);
    let items = v
        .as_array()
        .filter(|a| a.len() == 3)
        .ok_or_else(|| format!("\"{key}\": {}: {expected}", shown()))?;
    let mut p = [0.0; 3];
    for (slot, item) in p.iter_mut().zip(items) {
        *slot = item
            .as_f64()
            .filter(|x| x.is_finite() && x.abs() <= WORKSPACE)
            .ok_or_else(|| format!("\"{key}\": {}: {expected}", shown()))?;
    }
    Ok(p)
}

pub fn hello(session: &str) -> String {
    json!({
        "type": "hello",
        "protocol": PROTOCOL,
        "session": session,
        "server": concat!("ibcdmp ", env!("CARGO_PKG_VERSION")),
        "frame": "z-up, metres (the robot's base frame)",
    })
    .to_string()
}

pub fn snapshot(version: u64) -> String {
    json!({"type": "snapshot", "version": version}).to_string()
}

pub fn snapshot_end(version: u64) -> String {
    json!({"type": "snapshot_end", "version": version}).to_string()
}

pub fn remove(path: &str) -> String {
    json!({"type": "remove", "path": path}).to_string()
}

/// A stacking request was taken; the plan is now at `revision`.
pub fn stack_ack(id: Option<Value>, revision: u64, message: &str) -> String {
    json!({"type": "stack_ack", "id": id, "revision": revision, "message": message}).to_string()
}

/// The e-stop's ack, sent by the server as soon as the arm's flag is set,
/// before the core has taken it: no revision.
pub fn estop_ack(id: Option<Value>) -> String {
    json!({
        "type": "stack_ack",
        "id": id,
        "revision": null,
        "message": "E-STOP sent: the arm stops at its next measured pose (/stack/status says when it has)",
    })
    .to_string()
}

pub fn error(id: Option<Value>, message: &str) -> String {
    json!({"type": "error", "id": id, "message": message}).to_string()
}

/// The answer to a probe: the rollout's numbers and its positions.
pub fn probe_result(
    id: Option<Value>,
    revision: u64,
    policy: &str,
    episode: &Episode,
    metrics: &crate::paths::PathMetrics,
) -> String {
    json!({
        "type": "probe_result",
        "id": id,
        "revision": revision,
        "policy": policy,
        "l_ar": episode.l_ar,
        "collided": episode.collided,
        "final_error": episode.final_error,
        "length_ratio": metrics.length_ratio,
        "highest_point": metrics.highest_point,
        "positions": episode.positions,
    })
    .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
