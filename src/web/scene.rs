//! The scene tree the browser view draws: nodes keyed by a slash path, each
//! kept as its latest encoded frame (not its history), with a version that
//! grows on every change, so a client asks "what changed since version v" and
//! gets the latest state of each changed path, or a fresh snapshot when it fell
//! too far behind. See docs/protocol.md.

use super::protocol::{NodeHeader, NodeProps};
use serde_json::Value;
use std::collections::{BTreeMap, VecDeque};

/// One encoded node frame (binary websocket message).
pub type Frame = tokio_tungstenite::tungstenite::Bytes;

/// A node: its path, kind and properties, and float32 arrays.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    pub path: String,
    pub props: NodeProps,
    pub arrays: Vec<(&'static str, Vec<f32>)>,
}

impl Node {
    pub fn new(path: impl Into<String>, props: NodeProps) -> Node {
        Node {
            path: path.into(),
            props,
            arrays: Vec::new(),
        }
    }

    pub fn with_array(mut self, name: &'static str, values: Vec<f32>) -> Node {
        self.arrays.push((name, values));
        self
    }

    /// u32 LE header length, the JSON header padded with spaces to a multiple of
    /// 4 bytes (with the length word), then the arrays as little-endian float32.
    pub fn encode(&self) -> Vec<u8> {
        let header = NodeHeader {
            message: "node",
            path: &self.path,
            node: &self.props,
            arrays: self
                .arrays
                .iter()
                .map(|(name, v)| (*name, v.len()))
                .collect(),
        };
        let mut text = serde_json::to_vec(&header).expect("a node header always serialises");
        while !text.len().is_multiple_of(4) {
            text.push(b' ');
        }
        let floats: usize = self.arrays.iter().map(|(_, v)| v.len()).sum();
        let mut out = Vec::with_capacity(4 + text.len() + 4 * floats);
        out.extend_from_slice(&(text.len() as u32).to_le_bytes());
        out.extend_from_slice(&text);
        for (_, values) in &self.arrays {
            for v in values {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        out
    }
}

/// A decoded node frame: the header and the arrays (for tests and clients in Rust).
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    pub header: Value,
    pub arrays: Vec<(String, Vec<f32>)>,
}

/// Reads a node frame back; an error says what is wrong with it.
pub fn decode(frame: &[u8]) -> Result<Decoded, String> {
    let len_bytes: [u8; 4] = frame
        .get(..4)
        .and_then(|b| b.try_into().ok())
        .ok_or("a node frame starts with a 4-byte header length")?;
    let n = u32::from_le_bytes(len_bytes) as usize;
    if !(4 + n).is_multiple_of(4) {
        return Err(format!("header length {n}: 4 + n must be a multiple of 4"));
    }
    let text = frame
        .get(4..4 + n)
        .ok_or(format!("header length {n} is beyond the frame"))?;
    let header: Value = serde_json::from_slice(text).map_err(|e| format!("header: {e}"))?;
    let mut arrays = Vec::new();
    let mut at = 4 + n;
    for entry in header["arrays"].as_array().ok_or("header has no arrays")? {
        let name = entry[0].as_str().ok_or("an array without a name")?;
        let count = entry[1].as_u64().ok_or("an array without a count")? as usize;
        let bytes = frame
            .get(at..at + 4 * count)
            .ok_or(format!("array {name} runs past the frame"))?;
        let values = bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        arrays.push((name.to_string(), values));
        at += 4 * count;
    }
    if at != frame.len() {
        return Err(format!("{} bytes after the arrays", frame.len() - at));
    }
    Ok(Decoded { header, arrays })
}

/// What a client gets for "changes since version v".
#[derive(Debug, Clone, PartialEq)]
pub enum Changes {
    /// Nothing new.
    None,
    /// The paths removed (each with its subtree), then the latest frame of each changed path.
    Update {
        version: u64,
        removed: Vec<String>,
        frames: Vec<Frame>,
    },
    /// Too far behind: clear and take the whole scene.
    Snapshot { version: u64, frames: Vec<Frame> },
}

/// Removals remembered for clients that are behind; older ones mean a snapshot.
const REMOVALS_KEPT: usize = 1024;
/// A client more than this many versions behind gets a snapshot instead.
pub const MAX_LAG: u64 = 4096;

#[derive(Debug, Default)]
pub struct Store {
    version: u64,
    nodes: BTreeMap<String, (u64, Frame)>,
    removals: VecDeque<(u64, String)>,
    /// Removals at or before this version are forgotten.
    horizon: u64,
}

impl Store {
    pub fn version(&self) -> u64 {
        self.version
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    pub fn set(&mut self, node: &Node) {
        self.version += 1;
        let frame = Frame::from(node.encode());
        self.nodes.insert(node.path.clone(), (self.version, frame));
    }

    /// Removes `path` and every node below it.
    pub fn remove(&mut self, path: &str) {
        let below = format!("{}/", path.trim_end_matches('/'));
        let doomed: Vec<String> = self
            .nodes
            .keys()
            .filter(|k| *k == path || k.starts_with(&below))
            .cloned()
            .collect();
        if doomed.is_empty() {
            return;
        }
        for k in &doomed {
            self.nodes.remove(k);
        }
        self.version += 1;
        self.removals.push_back((self.version, path.to_string()));
        while self.removals.len() > REMOVALS_KEPT {
            if let Some((v, _)) = self.removals.pop_front() {
                self.horizon = v;
            }
        }
    }

    pub fn paths(&self) -> impl Iterator<Item = &str> {
        self.nodes.keys().map(String::as_str)
    }

    pub fn snapshot(&self) -> Changes {
        Changes::Snapshot {
            version: self.version,
            frames: self.nodes.values().map(|(_, f)| f.clone()).collect(),
        }
    }

    /// What a client that has seen everything up to `seen` needs next.
    pub fn changes_since(&self, seen: u64) -> Changes {
        if seen == self.version {
            return Changes::None;
        }
        if seen > self.version || seen < self.horizon || self.version - seen > MAX_LAG {
            return self.snapshot();
        }
        let removed = self
            .removals
            .iter()
            .filter(|(v, _)| *v > seen)
            .map(|(_, p)| p.clone())
            .collect();
        let frames = self
            .nodes
            .values()
            .filter(|(v, _)| *v > seen)
            .map(|(_, f)| f.clone())
            .collect();
        Changes::Update {
            version: self.version,
            removed,
            frames,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::web::protocol::{LineOf, LineProps};

    fn line(path: &str, points: &[f32]) -> Node {
        let props = LineProps {
            color: "#ffffff".into(),
            opacity: 1.0,
            label: String::new(),
            of: LineOf::Path {},
        };
        Node::new(path, NodeProps::Line(props)).with_array("positions", points.to_vec())
    }

    #[test]
    fn a_node_frame_decodes_to_what_was_encoded_and_is_aligned() {
        for path in ["/a", "/ab", "/abc", "/abcd"] {
            let node = line(path, &[1.0, -2.5, 3.25, f32::MAX]).with_array("colors", vec![0.5]);
            let frame = node.encode();
            let n = u32::from_le_bytes(frame[..4].try_into().unwrap()) as usize;
            assert_eq!((4 + n) % 4, 0, "arrays start on a 4-byte boundary");
            let d = decode(&frame).unwrap();
            assert_eq!(d.header["path"], path);
            assert_eq!(d.header["kind"], "line");
            assert_eq!(d.header["props"]["color"], "#ffffff");
            assert_eq!(
                d.arrays[0],
                ("positions".into(), vec![1.0, -2.5, 3.25, f32::MAX])
            );
            assert_eq!(d.arrays[1], ("colors".into(), vec![0.5]));
            // Little-endian float32 right after the header.
            assert_eq!(&frame[4 + n..8 + n], &1.0f32.to_le_bytes());
        }
    }

    #[test]
    fn a_truncated_frame_is_an_error() {
        let frame = line("/a", &[1.0, 2.0, 3.0]).encode();
        assert!(decode(&frame[..frame.len() - 1]).is_err());
        assert!(decode(&frame[..3]).is_err());
        assert!(decode(&[]).is_err());
    }

    #[test]
    fn updates_are_coalesced_by_path() {
        let mut s = Store::default();
        s.set(&line("/probe/path", &[0.0]));
        let seen = s.version();
        for i in 0..100 {
            s.set(&line("/probe/path", &[i as f32]));
            s.set(&line("/status", &[]));
        }
        match s.changes_since(seen) {
            Changes::Update {
                frames, removed, ..
            } => {
                assert!(removed.is_empty());
                assert_eq!(frames.len(), 2, "one frame per changed path");
                let latest = frames
                    .iter()
                    .map(|f| decode(f).unwrap())
                    .find(|d| d.header["path"] == "/probe/path")
                    .unwrap();
                assert_eq!(latest.arrays[0].1, vec![99.0]);
            }
            other => panic!("expected an update, got {other:?}"),
        }
        assert_eq!(s.changes_since(s.version()), Changes::None);
    }

    #[test]
    fn removing_a_path_removes_its_subtree_only() {
        let mut s = Store::default();
        for p in [
            "/train/ibc-s1/latest",
            "/train/ibc-s1/history",
            "/train/ibc-s10/latest",
        ] {
            s.set(&line(p, &[]));
        }
        let seen = s.version();
        s.remove("/train/ibc-s1");
        let left: Vec<&str> = s.paths().collect();
        assert_eq!(left, ["/train/ibc-s10/latest"]);
        match s.changes_since(seen) {
            Changes::Update {
                removed, frames, ..
            } => {
                assert_eq!(removed, ["/train/ibc-s1"]);
                assert!(frames.is_empty());
            }
            other => panic!("expected an update, got {other:?}"),
        }
        // Removing what is not there changes nothing.
        let v = s.version();
        s.remove("/nothing");
        assert_eq!(s.version(), v);
    }

    #[test]
    fn a_snapshot_after_many_updates_holds_only_the_latest_of_each_path() {
        let mut s = Store::default();
        for i in 0..10_000 {
            s.set(&line(&format!("/n{}", i % 7), &[i as f32]));
        }
        match s.changes_since(0) {
            Changes::Snapshot { version, frames } => {
                assert_eq!(version, 10_000);
                assert_eq!(frames.len(), 7);
            }
            other => panic!("a client 10000 versions behind gets a snapshot, got {other:?}"),
        }
    }

    #[test]
    fn a_client_behind_the_forgotten_removals_gets_a_snapshot() {
        let mut s = Store::default();
        let seen = s.version();
        for i in 0..(REMOVALS_KEPT + 10) {
            s.set(&line("/x", &[i as f32]));
            s.remove("/x");
        }
        assert!(s.version() - seen <= MAX_LAG);
        assert!(matches!(s.changes_since(seen), Changes::Snapshot { .. }));
        // A client that kept up still gets a plain update.
        let recent = s.version() - 2;
        assert!(matches!(s.changes_since(recent), Changes::Update { .. }));
    }
}
