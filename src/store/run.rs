//! A run directory: the preset, the event log, the latest checkpoint and policy.
//!
//! ```text
//! DIR/preset.toml       the preset the run started with
//! DIR/run.json          agent, seed, episode target
//! DIR/events.jsonl      the log: one JSON line per episode, and one per change made during the run
//! DIR/checkpoint.bin    everything to resume (see checkpoint.rs)
//! DIR/policy.json       the latest actor, small, for probing and evaluation
//! DIR/lock              the pid of the process writing the run, while it does
//! ```

use crate::rl::agent::AgentKind;
use crate::rl::config::{limits, HyperChange};
use crate::rl::policy::Policy;
use crate::rl::train::{EpisodeEvent, Snapshot};
use crate::store::checkpoint::{self, CheckpointError};
use crate::util::fsutil;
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

/// `DIR/lock`, created with `create_new` and holding this process's id: one
/// writer per run directory. Removed on drop.
#[derive(Debug)]
struct RunLock {
    path: PathBuf,
    /// The id of a process that died holding the lock, which this one took over.
    took_over: Option<u32>,
}

impl RunLock {
    fn acquire(dir: &Path) -> Result<RunLock, RunError> {
        let path = dir.join("lock");
        let locked = |message: String| RunError::Invalid {
            path: dir.display().to_string(),
            message,
        };
        let mut took_over = None;
        // Twice at most: once more after removing a dead process's lock.
        for _ in 0..2 {
            match OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(mut f) => {
                    writeln!(f, "{}", std::process::id()).map_err(io(&path))?;
                    return Ok(RunLock { path, took_over });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let text = std::fs::read_to_string(&path).unwrap_or_default();
                    match text.trim().parse::<u32>() {
                        Ok(pid) if !process_alive(pid) => {
                            // Left by a killed process: take it over.
                            match std::fs::remove_file(&path) {
                                Ok(()) => took_over = Some(pid),
                                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                                Err(e) => return Err(io(&path)(e)),
                            }
                        }
                        Ok(pid) => {
                            return Err(locked(format!(
                                "process {pid} is writing this run ({}); wait for it to end, \
                                 or delete the lock if no such process runs",
                                path.display()
                            )))
                        }
                        Err(_) => {
                            return Err(locked(format!(
                                "{} names no process ({:?}); another process may be taking it, \
                                 or delete it if none writes this run",
                                path.display(),
                                crate::util::excerpt::cut(
                                    text.trim(),
                                    crate::util::excerpt::MAX_CHARS
                                )
                            )))
                        }
                    }
                }
                Err(e) => return Err(io(&path)(e)),
            }
        }
        Err(locked(format!(
            "another process took {} first",
            path.display()
        )))
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Whether a process of this id runs; without /proc to ask, assume it does.
fn process_alive(pid: u32) -> bool {
    let proc = Path::new("/proc");
    !proc.join("self").exists() || proc.join(pid.to_string()).exists()
}

/// An episode target: 1 to `limits::MAX_EPISODES`, and not below the `done` episodes.
/// `what` names the input (a file or a flag).
pub fn check_target(what: &str, episodes: usize, done: usize) -> Result<(), RunError> {
    let invalid = |message: String| RunError::Invalid {
        path: what.to_string(),
        message,
    };
    if episodes == 0 || episodes > limits::MAX_EPISODES {
        return Err(invalid(format!(
            "episodes = {episodes}, expected 1 to {}",
            limits::MAX_EPISODES
        )));
    }
    if episodes < done {
        return Err(invalid(format!(
            "episodes = {episodes} is below the checkpoint's episode {done}; expected at least {done}"
        )));
    }
    Ok(())
}

/// The metadata of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    pub agent: AgentKind,
    pub seed: u64,
    /// Episodes the run is to reach.
    pub episodes: usize,
}

impl RunInfo {
    /// `run.json`'s text, with its episode target in bounds.
    pub fn parse(text: &str, path: &Path) -> Result<RunInfo, RunError> {
        // Field paths in errors, duplicate keys refused.
        let info: RunInfo =
            crate::util::json::from_slice(text.as_bytes()).map_err(|e| RunError::Invalid {
                path: path.display().to_string(),
                message: crate::util::excerpt::message(&e.to_string()),
            })?;
        check_target(&path.display().to_string(), info.episodes, 0)?;
        Ok(info)
    }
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

/// The longest line of events.jsonl that is read: far above any real one
/// (under 1 KB), so that a line that never ends (a zero-filled tail) is not held whole.
pub const MAX_LOG_LINE_BYTES: usize = 1 << 20;

/// One line of events.jsonl.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum LogLine {
    Note(RunNote),
    Episode(EpisodeEvent),
}

impl LogLine {
    /// A note has an `event` tag; an episode line has none. An episode's number
    /// is one a run can reach (the chart's episode axis is drawn from it).
    pub fn parse(line: &[u8]) -> Result<LogLine, serde_json::Error> {
        let value: serde_json::Value = serde_json::from_slice(line)?;
        if value.get("event").is_some() {
            return Ok(LogLine::Note(serde_json::from_value(value)?));
        }
        let event: EpisodeEvent = serde_json::from_value(value)?;
        if !(1..=limits::MAX_EPISODES).contains(&event.episode) {
            return Err(serde::de::Error::custom(format!(
                "episode = {}, expected 1 to {}",
                event.episode,
                limits::MAX_EPISODES
            )));
        }
        Ok(LogLine::Episode(event))
    }
}

/// A logged number beyond [`limits::MAX_LOGGED_MAGNITUDE`] in size, as it was read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clipped {
    /// Its name in events.jsonl.
    pub field: &'static str,
    pub value: f64,
}

impl Clipped {
    /// What it was clipped to.
    pub fn to(&self) -> f64 {
        limits::MAX_LOGGED_MAGNITUDE.copysign(self.value)
    }
}

/// Clips the episode's numbers to ±[`limits::MAX_LOGGED_MAGNITUDE`] (an
/// infinite one too); those it clipped, in the order of the log's fields.
/// Clipped rather than refused: the run stays readable, its curve at the edge.
pub fn clip_episode(event: &mut EpisodeEvent) -> Vec<Clipped> {
    let max = limits::MAX_LOGGED_MAGNITUDE;
    let mut clipped = Vec::new();
    let mut clip = |field: &'static str, value: &mut f64| {
        if value.abs() > max {
            clipped.push(Clipped {
                field,
                value: *value,
            });
            *value = max.copysign(*value);
        }
    };
    clip("l_ar", &mut event.l_ar);
    clip("return", &mut event.total_reward);
    clip("final_error", &mut event.final_error);
    for (field, value) in [
        ("critic_loss", &mut event.critic_loss),
        ("actor_loss", &mut event.actor_loss),
        ("bc_loss", &mut event.bc_loss),
        ("mean_q", &mut event.mean_q),
    ] {
        if let Some(value) = value {
            clip(field, value);
        }
    }
    clip("replay_demo_share", &mut event.replay_demo_share);
    clip("updates_per_s", &mut event.updates_per_s);
    clipped
}

/// The notes of a log, read a line at a time: a line that is not a note, or is
/// longer than [`MAX_LOG_LINE_BYTES`] (a zero-filled tail), is passed over. A
/// log that is not a regular file (a link to /dev/zero, a FIFO) is refused.
fn logged_notes(path: &Path) -> Result<Vec<RunNote>, RunError> {
    use std::io::{BufRead, BufReader, Read};
    match std::fs::metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io(path)(e)),
        Ok(meta) if !meta.is_file() => {
            return Err(RunError::Invalid {
                path: path.display().to_string(),
                message: "not a regular file: expected the run's log, a file of JSON lines".into(),
            })
        }
        Ok(_) => {}
    }
    let mut log = BufReader::new(File::open(path).map_err(io(path))?);
    let mut notes = Vec::new();
    let mut line = Vec::new();
    loop {
        line.clear();
        // One byte past the cap tells a line of exactly the cap from a longer one.
        let mut within = (&mut log).take(MAX_LOG_LINE_BYTES as u64 + 1);
        if within.read_until(b'\n', &mut line).map_err(io(path))? == 0 {
            return Ok(notes);
        }
        if !line.ends_with(b"\n") && line.len() > MAX_LOG_LINE_BYTES {
            skip_line(&mut log).map_err(io(path))?;
        } else if let Ok(LogLine::Note(note)) = LogLine::parse(&line) {
            notes.push(note);
        }
    }
}

/// Reads past the rest of a line, a buffer at a time.
fn skip_line(log: &mut impl std::io::BufRead) -> std::io::Result<()> {
    loop {
        let buffer = log.fill_buf()?;
        if buffer.is_empty() {
            return Ok(());
        }
        match buffer.iter().position(|&b| b == b'\n') {
            Some(end) => {
                log.consume(end + 1);
                return Ok(());
            }
            None => {
                let read = buffer.len();
                log.consume(read);
            }
        }
    }
}

fn json_line(line: &LogLine) -> String {
    serde_json::to_string(line).expect("log lines serialise") + "\n"
}

pub struct RunDir {
    pub path: PathBuf,
    events: File,
    lock: RunLock,
}

impl RunDir {
    /// Locks the directory and removes what a killed writer left half-written.
    fn lock(path: &Path) -> Result<RunLock, RunError> {
        let lock = RunLock::acquire(path)?;
        fsutil::remove_orphan_temporaries(path).map_err(io(path))?;
        Ok(lock)
    }

    /// Starts a new run directory (it may exist but must not hold a checkpoint past
    /// episode 0: a run that failed in its first episode is started afresh).
    pub fn create(path: &Path, state: &Snapshot, episodes: usize) -> Result<RunDir, RunError> {
        check_target(&path.display().to_string(), episodes, 0)?;
        std::fs::create_dir_all(path).map_err(io(path))?;
        let lock = RunDir::lock(path)?;
        let ckpt = path.join("checkpoint.bin");
        let started = ckpt.exists() && checkpoint::load(&ckpt).map_or(true, |s| s.episode > 0);
        if started {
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
        let dir = RunDir::open_log(path, lock)?;
        dir.checkpoint(state)?;
        Ok(dir)
    }

    /// Opens a run to resume: its checkpoint, and the log cut back to the checkpoint's episode.
    pub fn resume(path: &Path) -> Result<(RunDir, Snapshot<'static>, RunInfo), RunError> {
        let shown = path.display().to_string();
        let invalid = |message: String| RunError::Invalid {
            path: shown.clone(),
            message,
        };
        if !path.is_dir() {
            return Err(invalid(
                "no such run directory: expected one that `ibcdmp train` or the console made"
                    .into(),
            ));
        }
        let lock = RunDir::lock(path)?;
        let info_path = path.join("run.json");
        let ckpt = path.join("checkpoint.bin");
        if !ckpt.exists() {
            // Stopped before its first checkpoint (killed, or out of disk): nothing to
            // continue, but everything to start it again in the same place.
            let info = match info_path.exists() {
                true => Some(RunInfo::parse(
                    &fsutil::read_text_capped(&info_path, fsutil::MAX_RUN_INFO_BYTES)
                        .map_err(io(&info_path))?,
                    &info_path,
                )?),
                false => None,
            };
            let again = match info {
                Some(i) if path.join("preset.toml").exists() => format!(
                    "ibcdmp train --preset {shown}/preset.toml --agent {} --seed {} --episodes {} --out {shown}",
                    i.agent, i.seed, i.episodes
                ),
                _ => format!("ibcdmp train --out {shown} (with the preset, agent and seed it had)"),
            };
            return Err(invalid(format!(
                "this run has no checkpoint yet (it stopped before its first was written): start it again with `{again}` (and its --demos, if it had any)"
            )));
        }
        let text = fsutil::read_text_capped(&info_path, fsutil::MAX_RUN_INFO_BYTES)
            .map_err(io(&info_path))?;
        let info = RunInfo::parse(&text, &info_path)?;
        let state = checkpoint::load(&ckpt)?;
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
        let mut notes = logged_notes(&p)?;
        notes.retain(|n| n.episode() <= state.episode);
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
        Ok((RunDir::open_log(path, lock)?, state, info))
    }

    /// A new episode target for a resumed run (`done` episodes in its checkpoint), in run.json.
    pub fn retarget(
        &self,
        info: &mut RunInfo,
        episodes: usize,
        done: usize,
    ) -> Result<(), RunError> {
        let shown = self.path.join("run.json").display().to_string();
        check_target(&shown, episodes, done)?;
        info.episodes = episodes;
        RunDir::write_info(&self.path, info)
    }

    /// The id of a dead process whose stale lock this run took over, if any.
    pub fn took_over(&self) -> Option<u32> {
        self.lock.took_over
    }

    fn open_log(path: &Path, lock: RunLock) -> Result<RunDir, RunError> {
        let log = path.join("events.jsonl");
        let events = OpenOptions::new()
            .append(true)
            .open(&log)
            .map_err(io(&log))?;
        Ok(RunDir {
            path: path.to_path_buf(),
            events,
            lock,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::agent::AgentKind;
    use crate::rl::config::Preset;
    use crate::rl::train::Trainer;

    fn trainer() -> Trainer {
        let p = Preset::shipped("quick").unwrap();
        let demos = crate::rl::train::random_transitions(
            &p,
            500,
            &mut <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1),
        )
        .unwrap();
        Trainer::new(&p, AgentKind::Demo, 1, &demos).unwrap()
    }

    #[test]
    fn a_run_being_written_is_locked_and_a_dead_writers_lock_taken_over() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run");
        let first = RunDir::create(&dir, &trainer().snapshot(), 3).unwrap();
        let err = RunDir::resume(&dir).err().unwrap().to_string();
        assert!(
            err.contains(&format!("process {}", std::process::id())),
            "{err}"
        );
        assert!(err.contains("lock"), "{err}");
        assert!(RunDir::create(&dir, &trainer().snapshot(), 3).is_err());
        drop(first);
        assert!(!dir.join("lock").exists());
        // Above any pid_max: a process that no longer runs.
        std::fs::write(dir.join("lock"), "4194999\n").unwrap();
        let (run, _, _) = RunDir::resume(&dir).unwrap();
        assert_eq!(run.took_over(), Some(4194999));
        assert_eq!(
            std::fs::read_to_string(dir.join("lock")).unwrap().trim(),
            std::process::id().to_string()
        );
    }

    #[test]
    fn a_run_without_a_checkpoint_says_how_to_start_it_again_and_that_works() {
        // Issue 21: "cannot read checkpoint: No such file", and "DIR/lock" for a missing DIR.
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run");
        let e = RunDir::resume(&dir).err().unwrap().to_string();
        assert_eq!(
            e,
            format!(
                "{}: no such run directory: expected one that `ibcdmp train` or the console made",
                dir.display()
            )
        );
        drop(RunDir::create(&dir, &trainer().snapshot(), 3).unwrap());
        std::fs::remove_file(dir.join("checkpoint.bin")).unwrap();
        let e = RunDir::resume(&dir).err().unwrap().to_string();
        let d = dir.display();
        assert!(
            e.contains("this run has no checkpoint yet (it stopped before its first was written)")
                && e.contains(&format!(
                    "`ibcdmp train --preset {d}/preset.toml --agent demo --seed 1 --episodes 3 --out {d}`"
                )),
            "{e}"
        );
        assert!(!dir.join("lock").exists());
        // What it says to do is accepted: the same directory starts afresh.
        RunDir::create(&dir, &trainer().snapshot(), 3).unwrap();
    }

    #[test]
    fn episode_targets_are_bounded_and_not_below_the_checkpoint() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run");
        for n in [0, limits::MAX_EPISODES + 1] {
            let err = RunDir::create(&dir, &trainer().snapshot(), n)
                .err()
                .unwrap();
            assert!(err.to_string().contains("expected 1 to 1000000"), "{err}");
        }
        assert!(!dir.exists(), "nothing is written for a bad target");
        let run = RunDir::create(&dir, &trainer().snapshot(), 3).unwrap();
        let mut info = RunInfo {
            agent: AgentKind::Demo,
            seed: 1,
            episodes: 3,
        };
        let err = run.retarget(&mut info, 4, 5).unwrap_err().to_string();
        assert!(
            err.contains("episodes = 4") && err.contains("episode 5"),
            "{err}"
        );
        run.retarget(&mut info, 7, 5).unwrap();
        drop(run);
        let err = RunInfo::parse(r#"{"agent":"ibc","seed":0,"episodes":99999999999}"#, &dir)
            .unwrap_err()
            .to_string();
        assert!(err.contains("episodes = 99999999999"), "{err}");
        let long = format!(
            r#"{{"agent":"{}","seed":0,"episodes":3}}"#,
            "x".repeat(100_000)
        );
        let err = RunInfo::parse(&long, &dir).unwrap_err().to_string();
        assert!(err.len() < 400, "{} bytes", err.len());
    }

    #[test]
    fn a_run_that_never_finished_an_episode_can_be_started_again() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run");
        drop(RunDir::create(&dir, &trainer().snapshot(), 3).unwrap());
        let mut t = trainer();
        let run = RunDir::create(&dir, &t.snapshot(), 3).unwrap();
        t.run_episode().unwrap();
        run.checkpoint(&t.snapshot()).unwrap();
        drop(run);
        let err = RunDir::create(&dir, &trainer().snapshot(), 3)
            .err()
            .unwrap();
        assert!(err.to_string().contains("already holds a run"), "{err}");
    }

    #[test]
    fn orphan_temporaries_are_removed_when_the_run_is_opened() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run");
        drop(RunDir::create(&dir, &trainer().snapshot(), 3).unwrap());
        let orphan = dir.join(".checkpoint.bin.4194999.tmp");
        std::fs::write(&orphan, b"half a checkpoint").unwrap();
        let _run = RunDir::resume(&dir).unwrap();
        assert!(!orphan.exists());
    }

    /// Issue 35: resuming read the whole log into memory, whatever it was.
    #[test]
    fn resume_passes_over_an_overlong_line_and_refuses_a_log_that_is_not_a_file() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run");
        drop(RunDir::create(&dir, &trainer().snapshot(), 3).unwrap());
        let note = LogLine::Note(RunNote::HyperChanged {
            episode: 0,
            change: HyperChange {
                lambda_bc: Some(0.5),
                ..HyperChange::default()
            },
        });
        let log = dir.join("events.jsonl");
        let mut text = vec![0u8; 2 << 20];
        text.extend_from_slice(format!("\n{}", json_line(&note)).as_bytes());
        text.extend(std::iter::repeat_n(0, 2 << 20));
        std::fs::write(&log, &text).unwrap();
        drop(RunDir::resume(&dir).unwrap());
        assert_eq!(std::fs::read_to_string(&log).unwrap(), json_line(&note));

        std::fs::remove_file(&log).unwrap();
        std::os::unix::fs::symlink("/dev/zero", &log).unwrap();
        let err = RunDir::resume(&dir).err().unwrap().to_string();
        assert_eq!(
            err,
            format!(
                "{}: not a regular file: expected the run's log, a file of JSON lines",
                log.display()
            )
        );
    }

    fn fuzz_config() -> proptest::test_runner::Config {
        proptest::test_runner::Config::with_cases(crate::fuzz_cases())
    }

    proptest::proptest! {
        #![proptest_config(fuzz_config())]

        #[test]
        fn fuzz_run_json_gives_a_run_or_a_short_error(
            text in r#"\{("(agent|seed|episodes|x)": ?("ibc"|"ddpg"|-?[0-9]{0,22}(\.[0-9])?|null|\[\]|"\PC{0,30}"),? ?){0,4}\}?|\PC{0,200}"#
        ) {
            if let Err(e) = RunInfo::parse(&text, Path::new("run.json")) {
                proptest::prop_assert!(e.to_string().len() < 400);
            }
        }
    }
}
