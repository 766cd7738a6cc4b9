//! Checkpoints: everything needed to resume a run (networks, targets, Adam moments,
//! RNG states, buffers, episode counter), versioned, checksummed, written atomically.
//!
//! Layout: magic, format version (u32 LE), JSON length (u64 LE), the JSON of the
//! trainer state, the replay buffer, the demo buffer (count u64 LE + transitions),
//! and an FNV-1a 64 checksum of everything before it.

use crate::rl::agent::replay::ReplayBuffer;
use crate::rl::train::Snapshot;
use crate::rl::transition::Transition;
use crate::util::checksum::fnv1a;
use crate::util::fsutil;
use std::borrow::Cow;
use std::path::Path;

pub const MAGIC: &[u8; 16] = b"IBCDMP-CHECKPNT\n";
pub const VERSION: u32 = 1;

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("cannot read checkpoint {path}: {cause}")]
    Read { path: String, cause: std::io::Error },
    #[error("cannot write checkpoint {path}: {cause}")]
    Write { path: String, cause: std::io::Error },
    #[error("{path} is not an ibc-dmp checkpoint: {message}")]
    Foreign { path: String, message: String },
    #[error("checkpoint {path} is corrupt: {message}")]
    Corrupt { path: String, message: String },
}

pub fn encode(state: &Snapshot) -> Vec<u8> {
    let json = serde_json::to_vec(state).expect("a trainer state always serialises");
    let mut out =
        Vec::with_capacity(json.len() + (state.replay.len() + state.demo_buffer.len()) * 101 + 64);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&(json.len() as u64).to_le_bytes());
    out.extend_from_slice(&json);
    state.replay.write_le(&mut out);
    out.extend_from_slice(&(state.demo_buffer.len() as u64).to_le_bytes());
    for t in state.demo_buffer.iter() {
        t.write_le(&mut out);
    }
    let sum = fnv1a(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    out
}

pub fn decode(bytes: &[u8], path: &str) -> Result<Snapshot<'static>, CheckpointError> {
    let foreign = |message: String| CheckpointError::Foreign {
        path: path.to_string(),
        message,
    };
    let corrupt = |message: String| CheckpointError::Corrupt {
        path: path.to_string(),
        message,
    };
    if bytes.len() < MAGIC.len() + 4 || &bytes[..MAGIC.len()] != MAGIC {
        return Err(foreign(
            "it does not start with the checkpoint magic".into(),
        ));
    }
    let version = u32::from_le_bytes(bytes[16..20].try_into().unwrap());
    if version != VERSION {
        return Err(foreign(format!(
            "format version {version}, this build reads {VERSION}"
        )));
    }
    if bytes.len() < 36 {
        return Err(corrupt("truncated header".into()));
    }
    let (body, tail) = bytes.split_at(bytes.len() - 8);
    if fnv1a(body) != u64::from_le_bytes(tail.try_into().unwrap()) {
        return Err(corrupt(
            "checksum mismatch (truncated or damaged file)".into(),
        ));
    }
    let json_len = u64::from_le_bytes(body[20..28].try_into().unwrap()) as usize;
    let json = body
        .get(28..28usize.saturating_add(json_len))
        .ok_or_else(|| corrupt("state section is truncated".into()))?;
    let mut state: Snapshot =
        serde_json::from_slice(json).map_err(|e| corrupt(format!("state section: {e}")))?;
    let rest = &body[28 + json_len..];
    let (replay, rest) = ReplayBuffer::read_le(rest).map_err(corrupt)?;
    let count = rest
        .get(..8)
        .map(|b| u64::from_le_bytes(b.try_into().unwrap()) as usize)
        .ok_or_else(|| corrupt("demo buffer header is truncated".into()))?;
    let rest = &rest[8..];
    if count.checked_mul(Transition::BYTES) != Some(rest.len()) {
        return Err(corrupt(format!(
            "demo buffer claims {count} transitions, file holds {} bytes",
            rest.len()
        )));
    }
    let demo_buffer = rest
        .chunks_exact(Transition::BYTES)
        .map(Transition::read_le)
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| corrupt("a demo transition is not finite".into()))?;
    state.replay = Cow::Owned(replay);
    state.demo_buffer = Cow::Owned(demo_buffer);
    state
        .preset
        .validate(path)
        .map_err(|e| corrupt(format!("preset: {e}")))?;
    state
        .nets
        .validate()
        .map_err(|e| corrupt(format!("networks: {e}")))?;
    if state.history.len() != state.episode {
        return Err(corrupt(format!(
            "{} events for {} episodes",
            state.history.len(),
            state.episode
        )));
    }
    Ok(state)
}

pub fn save(state: &Snapshot, path: &Path) -> Result<(), CheckpointError> {
    fsutil::write_atomic(path, &encode(state)).map_err(|cause| CheckpointError::Write {
        path: path.display().to_string(),
        cause,
    })
}

/// Whether the file starts with the checkpoint magic (reads only that much).
pub fn is_checkpoint(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; MAGIC.len()];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok()
        && &head == MAGIC
}

pub fn load(path: &Path) -> Result<Snapshot<'static>, CheckpointError> {
    let shown = path.display().to_string();
    let bytes = fsutil::read_capped(path, fsutil::MAX_CHECKPOINT_BYTES).map_err(|cause| {
        CheckpointError::Read {
            path: shown.clone(),
            cause,
        }
    })?;
    decode(&bytes, &shown)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::agent::AgentKind;
    use crate::rl::config::Preset;
    use crate::rl::train::Trainer;

    fn demos(p: &Preset) -> Vec<Transition> {
        crate::rl::train::random_transitions(
            p,
            3000,
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(4),
        )
        .unwrap()
    }
    use rand::SeedableRng;

    #[test]
    fn resuming_from_a_checkpoint_gives_the_same_run() {
        let p = Preset::shipped("quick").unwrap();
        let d = demos(&p);
        let mut straight = Trainer::new(&p, AgentKind::Ibc, 11, &d).unwrap();
        let full: Vec<_> = (0..4).map(|_| straight.run_episode().unwrap()).collect();

        let mut first = Trainer::new(&p, AgentKind::Ibc, 11, &d).unwrap();
        first.run_episode().unwrap();
        first.run_episode().unwrap();
        let bytes = encode(&first.snapshot());
        let state = decode(&bytes, "mem").unwrap();
        let orig = first.snapshot();
        assert!(state.nets == orig.nets, "networks differ");
        assert!(state.replay == orig.replay, "replay differs");
        assert!(state.demo_buffer == orig.demo_buffer, "demo buffer differs");
        assert!(state.history == orig.history, "history differs");
        assert!(
            state.rng_batch == orig.rng_batch && state.rng_noise == orig.rng_noise,
            "rng differs"
        );
        assert!(state.preset == orig.preset, "preset differs");
        assert!(state == orig, "state differs");
        let mut resumed = Trainer::resume(state);
        resumed.run_episode().unwrap();
        resumed.run_episode().unwrap();
        let strip = |v: &[crate::rl::train::EpisodeEvent]| {
            v.iter()
                .map(|e| (e.l_ar, e.critic_loss, e.actor_loss, e.total_steps))
                .collect::<Vec<_>>()
        };
        assert_eq!(strip(resumed.history()), strip(&full));
        assert_eq!(resumed.snapshot().nets, straight.snapshot().nets);
    }

    #[test]
    fn foreign_truncated_and_damaged_files_are_clear_errors() {
        let p = Preset::shipped("quick").unwrap();
        let t = Trainer::new(&p, AgentKind::Demo, 1, &demos(&p)).unwrap();
        let bytes = encode(&t.snapshot());
        let err = decode(b"hello world, not a checkpoint", "x.bin")
            .unwrap_err()
            .to_string();
        assert!(err.contains("x.bin is not an ibc-dmp checkpoint"), "{err}");
        let err = decode(&bytes[..bytes.len() / 2], "x.bin")
            .unwrap_err()
            .to_string();
        assert!(err.contains("corrupt"), "{err}");
        let mut damaged = bytes.clone();
        damaged[100] ^= 0xff;
        assert!(decode(&damaged, "x.bin")
            .unwrap_err()
            .to_string()
            .contains("checksum"));
        let mut newer = bytes.clone();
        newer[16] = 9;
        assert!(decode(&newer, "x.bin")
            .unwrap_err()
            .to_string()
            .contains("version 9"));
        assert!(decode(&[], "x.bin").is_err());
    }
}
