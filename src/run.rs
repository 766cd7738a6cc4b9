//! A run directory: the preset, the event log, the latest checkpoint and policy.
//!
//! ```text
//! DIR/preset.toml       the preset the run started with
//! DIR/run.json          agent, seed, episode target
//! DIR/events.jsonl      the log: one JSON line per episode, and one per change made during the run
//! DIR/checkpoint.bin    everything to resume (see checkpoint.rs)
//! DIR/policy.json       the latest actor, small, for probing and evaluation
//! ```

use crate::agent::AgentKind;
use crate::checkpoint::{self, CheckpointError};
use crate::config::HyperChange;
use crate::fsutil;
use crate::policy::Policy;
use crate::train::{EpisodeEvent, Snapshot};
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("{path}: {cause}")]
    Io { path: String, cause: std::io::Error },
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |cause| RunError::Io {
        path: path.display().to_string(),
        cause,
    }
}

/// The metadata of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    pub agent: AgentKind,
    pub seed: u64,
    /// Episodes the run is to reach.
    pub episodes: usize,
}

/// A change made during a run, logged between the episodes it falls between.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum RunNote {
    /// Hyperparameters changed after `episode` episodes.
    HyperChanged { episode: usize, change: HyperChange },
}

impl RunNote {
    /// Episodes completed when the note was made.
    pub fn episode(&self) -> usize {
        match self {
            RunNote::HyperChanged { episode, .. } => *episode,
        }
    }
}

/// One line of events.jsonl.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum LogLine {
    Note(RunNote),
    Episode(EpisodeEvent),
}

impl LogLine {
    /// A note has an `event` tag; an episode line has none.
    pub fn parse(line: &[u8]) -> Result<LogLine, serde_json::Error> {
        let value: serde_json::Value = serde_json::from_slice(line)?;
        if value.get("event").is_some() {
            Ok(LogLine::Note(serde_json::from_value(value)?))
        } else {
            Ok(LogLine::Episode(serde_json::from_value(value)?))
        }
    }
}

fn json_line(line: &LogLine) -> String {
    serde_json::to_string(line).expect("log lines serialise") + "\n"
}

pub struct RunDir {
    pub path: PathBuf,
    events: File,
}

impl RunDir {
    /// Starts a new run directory (it may exist but must not hold a checkpoint).
    pub fn create(path: &Path, state: &Snapshot, episodes: usize) -> Result<RunDir, RunError> {
        std::fs::create_dir_all(path).map_err(io(path))?;
        let ckpt = path.join("checkpoint.bin");
        if ckpt.exists() {
            return Err(RunError::Invalid {
                path: path.display().to_string(),
                message: "already holds a run (checkpoint.bin); use --resume to continue it or choose another --out".into(),
            });
        }
        let info = RunInfo {
            agent: state.kind,
            seed: state.seed,
            episodes,
        };
        let p = path.join("preset.toml");
        fsutil::write_atomic(&p, state.preset.to_toml().as_bytes()).map_err(io(&p))?;
        Self::write_info(path, &info)?;
        let log = path.join("events.jsonl");
        fsutil::write_atomic(&log, b"").map_err(io(&log))?;
        let dir = RunDir::open_log(path)?;
        dir.checkpoint(state)?;
        Ok(dir)
    }

    /// Opens a run to resume: its checkpoint, and the log cut back to the checkpoint's episode.
    pub fn resume(path: &Path) -> Result<(RunDir, Snapshot<'static>, RunInfo), RunError> {
        let info_path = path.join("run.json");
        let text = fsutil::read_text_capped(&info_path, fsutil::MAX_RUN_INFO_BYTES)
            .map_err(io(&info_path))?;
        let info: RunInfo =
            crate::json::from_slice(text.as_bytes()).map_err(|e| RunError::Invalid {
                path: info_path.display().to_string(),
                message: e.to_string(),
            })?;
        let state = checkpoint::load(&path.join("checkpoint.bin"))?;
        if state.kind != info.agent || state.seed != info.seed {
            return Err(RunError::Invalid {
                path: path.display().to_string(),
                message: format!(
                    "run.json says {} seed {}, the checkpoint {} seed {}",
                    info.agent, info.seed, state.kind, state.seed
                ),
            });
        }
        // Episodes after the checkpoint are replayed exactly, so their log lines go;
        // notes up to the checkpoint stay, each after the episode it followed.
        let p = path.join("events.jsonl");
        let old = std::fs::read_to_string(&p).unwrap_or_default();
        let notes: Vec<RunNote> = old
            .lines()
            .filter_map(|l| match LogLine::parse(l.as_bytes()) {
                Ok(LogLine::Note(n)) => Some(n),
                _ => None,
            })
            .filter(|n| n.episode() <= state.episode)
            .collect();
        let mut log = String::new();
        for episode in 0..=state.episode {
            if let Some(e) = episode.checked_sub(1).and_then(|i| state.history.get(i)) {
                log += &json_line(&LogLine::Episode(e.clone()));
            }
            for n in notes.iter().filter(|n| n.episode() == episode) {
                log += &json_line(&LogLine::Note(n.clone()));
            }
        }
        fsutil::write_atomic(&p, log.as_bytes()).map_err(io(&p))?;
        Ok((RunDir::open_log(path)?, state, info))
    }

    fn open_log(path: &Path) -> Result<RunDir, RunError> {
        let log = path.join("events.jsonl");
        let events = OpenOptions::new()
            .append(true)
            .open(&log)
            .map_err(io(&log))?;
        Ok(RunDir {
            path: path.to_path_buf(),
            events,
        })
    }

    pub fn write_info(path: &Path, info: &RunInfo) -> Result<(), RunError> {
        let p = path.join("run.json");
        let json = serde_json::to_vec_pretty(info).expect("run info serialises");
        fsutil::write_atomic(&p, &json).map_err(io(&p))
    }

    /// Appends one line to the log.
    pub fn log(&mut self, line: &LogLine) -> Result<(), RunError> {
        let p = self.path.join("events.jsonl");
        self.events
            .write_all(json_line(line).as_bytes())
            .map_err(io(&p))?;
        self.events.flush().map_err(io(&p))
    }

    /// Writes the checkpoint and the policy beside it.
    pub fn checkpoint(&self, state: &Snapshot) -> Result<(), RunError> {
        checkpoint::save(state, &self.path.join("checkpoint.bin"))?;
        let policy = Policy::new(
            state.kind,
            &state.preset,
            state.episode,
            state.nets.actor.clone(),
        );
        policy
            .save(&self.path.join("policy.json"))
            .map_err(|e| RunError::Invalid {
                path: self.path.display().to_string(),
                message: e.to_string(),
            })
    }
}
