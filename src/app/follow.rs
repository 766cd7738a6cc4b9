//! Following run directories that another process (a train, a study, a cluster
//! job) may still be writing, for the console's Runs tab.

use crate::run::{LogLine, RunInfo, RunNote};
use crate::train::EpisodeEvent;
use std::fs::{File, Metadata};
use std::io::{ErrorKind, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum FollowError {
    #[error("{path}: {cause}")]
    Io { path: String, cause: std::io::Error },
    #[error("{path}: no run directory here (expected run.json in it, in runs/*/ or in */)")]
    NoRuns { path: String },
    #[error("{path}: expected the run's agent, seed and episodes as JSON: {message}")]
    Info { path: String, message: String },
    #[error(
        "{path} line {line}: expected an episode event or a note as JSON, got {text:?}: {message}"
    )]
    Event {
        path: String,
        line: usize,
        text: String,
        message: String,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> FollowError + '_ {
    move |cause| FollowError::Io {
        path: path.display().to_string(),
        cause,
    }
}

fn is_run(dir: &Path) -> bool {
    dir.join("run.json").is_file()
}

/// `root` if it is a run directory, else the runs of a study (`root/runs/*`) and of a folder (`root/*`), sorted.
pub fn discover(root: &Path) -> Result<Vec<PathBuf>, FollowError> {
    if is_run(root) {
        return Ok(vec![root.to_path_buf()]);
    }
    let mut runs = runs_in(root)?;
    let study = root.join("runs");
    if study.is_dir() {
        runs.extend(runs_in(&study)?);
    }
    if runs.is_empty() {
        return Err(FollowError::NoRuns {
            path: root.display().to_string(),
        });
    }
    runs.sort();
    Ok(runs)
}

fn runs_in(dir: &Path) -> Result<Vec<PathBuf>, FollowError> {
    let mut runs = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io(dir))? {
        let path = entry.map_err(io(dir))?.path();
        if is_run(&path) {
            runs.push(path);
        }
    }
    Ok(runs)
}

/// What the log gained since the last poll.
#[derive(Debug, Default, PartialEq)]
pub struct Poll {
    /// The log was replaced (a resumed run cut it back): drop the events seen so far.
    pub reset: bool,
    pub events: Vec<EpisodeEvent>,
    /// Changes made during the run (hyperparameters).
    pub notes: Vec<RunNote>,
}

/// One run directory, read as its log grows.
pub struct RunFollower {
    dir: PathBuf,
    info: RunInfo,
    preset_name: String,
    /// Bytes of events.jsonl read so far.
    offset: u64,
    /// Read but not yet parsed: at most a last line still being written, or a bad line held back.
    unread: Vec<u8>,
    /// Complete lines parsed so far, to number the bad ones.
    lines: usize,
    identity: Option<(u64, u64)>,
}

impl RunFollower {
    pub fn open(dir: &Path) -> Result<RunFollower, FollowError> {
        let info_path = dir.join("run.json");
        let text = crate::fsutil::read_text_capped(&info_path, crate::fsutil::MAX_RUN_INFO_BYTES)
            .map_err(io(&info_path))?;
        let info = crate::json::from_slice(text.as_bytes()).map_err(|e| FollowError::Info {
            path: info_path.display().to_string(),
            message: e.to_string(),
        })?;
        let preset_name = std::fs::read_to_string(dir.join("preset.toml"))
            .ok()
            .and_then(|toml| preset_name(&toml))
            .unwrap_or_else(|| "unknown".into());
        Ok(RunFollower {
            dir: dir.to_path_buf(),
            info,
            preset_name,
            offset: 0,
            unread: Vec::new(),
            lines: 0,
            identity: None,
        })
    }

    pub fn info(&self) -> &RunInfo {
        &self.info
    }

    pub fn preset_name(&self) -> &str {
        &self.preset_name
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The complete lines appended to events.jsonl since the last poll.
    pub fn poll(&mut self) -> Result<Poll, FollowError> {
        let path = self.dir.join("events.jsonl");
        let mut file = match File::open(&path) {
            Ok(file) => file,
            // The run has not written its log yet.
            Err(e) if e.kind() == ErrorKind::NotFound => return Ok(Poll::default()),
            Err(e) => return Err(io(&path)(e)),
        };
        let meta = file.metadata().map_err(io(&path))?;
        let identity = identity(&meta);
        // A resumed run renames a log cut back to its checkpoint over the old one.
        let reset = self.offset > 0 && (meta.len() < self.offset || identity != self.identity);
        self.identity = identity;
        if reset {
            self.offset = 0;
            self.unread.clear();
            self.lines = 0;
        }
        file.seek(SeekFrom::Start(self.offset)).map_err(io(&path))?;
        self.offset += file.read_to_end(&mut self.unread).map_err(io(&path))? as u64;

        let mut events = Vec::new();
        let mut notes = Vec::new();
        let mut parsed = 0;
        let mut failure = None;
        let complete = self
            .unread
            .split_inclusive(|&b| b == b'\n')
            .take_while(|line| line.ends_with(b"\n"));
        for line in complete {
            match LogLine::parse(line) {
                Ok(LogLine::Episode(event)) => events.push(event),
                Ok(LogLine::Note(note)) => notes.push(note),
                // A bad line is reported on its own poll, so no event or reset is lost with it.
                Err(_) if reset || !events.is_empty() || !notes.is_empty() => break,
                Err(e) => {
                    failure = Some(FollowError::Event {
                        path: path.display().to_string(),
                        line: self.lines + 1,
                        text: String::from_utf8_lossy(line)
                            .trim_end()
                            .chars()
                            .take(80)
                            .collect(),
                        message: e.to_string(),
                    });
                }
            }
            parsed += line.len();
            self.lines += 1;
            if failure.is_some() {
                break;
            }
        }
        self.unread.drain(..parsed);
        match failure {
            Some(e) => Err(e),
            None => Ok(Poll {
                reset,
                events,
                notes,
            }),
        }
    }
}

/// The `name` of a preset file.
fn preset_name(toml: &str) -> Option<String> {
    let table: toml::Table = toml.parse().ok()?;
    Some(table.get("name")?.as_str()?.to_string())
}

#[cfg(unix)]
fn identity(meta: &Metadata) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    Some((meta.dev(), meta.ino()))
}

/// Elsewhere a replaced log shows only by being shorter.
#[cfg(not(unix))]
fn identity(_: &Metadata) -> Option<(u64, u64)> {
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::AgentKind;
    use crate::config::Preset;
    use crate::fsutil::write_atomic;
    use crate::run::RunDir;
    use std::io::Write;

    fn event(episode: usize) -> EpisodeEvent {
        EpisodeEvent {
            episode,
            l_ar: -1.0 / episode as f64,
            total_reward: -10.0,
            final_error: 0.01,
            collided: false,
            steps: 100,
            critic_loss: Some(0.5),
            actor_loss: None,
            bc_loss: None,
            mean_q: Some(-3.0),
            updates: 100,
            replay_size: 1000,
            demo_size: 500,
            replay_demo_share: 0.5,
            updates_per_s: 2000.0,
            total_steps: 100 * episode,
            warning: None,
        }
    }

    fn lines(episodes: impl IntoIterator<Item = usize>) -> String {
        episodes
            .into_iter()
            .map(|n| serde_json::to_string(&event(n)).unwrap() + "\n")
            .collect()
    }

    fn make_run(dir: &Path, agent: AgentKind, seed: u64) {
        std::fs::create_dir_all(dir).unwrap();
        let info = RunInfo {
            agent,
            seed,
            episodes: 10,
        };
        RunDir::write_info(dir, &info).unwrap();
    }

    fn append(path: &Path, text: &str) {
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .unwrap();
        file.write_all(text.as_bytes()).unwrap();
    }

    #[test]
    fn discovers_a_run_a_study_and_a_folder_of_runs() {
        let root = tempfile::tempdir().unwrap();
        let run = root.path().join("one");
        make_run(&run, AgentKind::Ibc, 1);
        assert_eq!(discover(&run).unwrap(), vec![run.clone()]);
        make_run(&root.path().join("runs/ibc-s1"), AgentKind::Ibc, 1);
        make_run(&root.path().join("runs/ddpg-s1"), AgentKind::Ddpg, 1);
        std::fs::create_dir_all(root.path().join("report")).unwrap();
        assert_eq!(
            discover(root.path()).unwrap(),
            vec![
                root.path().join("one"),
                root.path().join("runs/ddpg-s1"),
                root.path().join("runs/ibc-s1"),
            ]
        );
    }

    #[test]
    fn an_empty_or_missing_directory_is_an_error_naming_it() {
        let root = tempfile::tempdir().unwrap();
        let err = discover(root.path()).unwrap_err().to_string();
        assert!(err.contains(&root.path().display().to_string()), "{err}");
        assert!(err.contains("run.json"), "{err}");
        let missing = root.path().join("missing");
        let err = discover(&missing).unwrap_err().to_string();
        assert!(err.contains(&missing.display().to_string()), "{err}");
    }

    #[test]
    fn open_reads_the_info_and_the_preset_name() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("demo-s3");
        make_run(&dir, AgentKind::Demo, 3);
        let follower = RunFollower::open(&dir).unwrap();
        assert_eq!(follower.info().agent, AgentKind::Demo);
        assert_eq!(follower.info().seed, 3);
        assert_eq!(follower.preset_name(), "unknown");
        assert_eq!(follower.dir(), dir);
        let preset = Preset::shipped("quick").unwrap();
        std::fs::write(dir.join("preset.toml"), preset.to_toml()).unwrap();
        assert_eq!(RunFollower::open(&dir).unwrap().preset_name(), "quick");

        std::fs::write(dir.join("run.json"), r#"{"agent": "sac", "seed": 1}"#).unwrap();
        let err = RunFollower::open(&dir).err().unwrap().to_string();
        assert!(err.contains("run.json") && err.contains("sac"), "{err}");
    }

    #[test]
    fn a_missing_log_is_nothing_yet() {
        let root = tempfile::tempdir().unwrap();
        make_run(root.path(), AgentKind::Ibc, 1);
        let mut follower = RunFollower::open(root.path()).unwrap();
        assert_eq!(follower.poll().unwrap(), Poll::default());
        append(&root.path().join("events.jsonl"), &lines([1]));
        assert_eq!(follower.poll().unwrap().events, vec![event(1)]);
    }

    #[test]
    fn follows_appends_and_finishes_a_half_written_line() {
        let root = tempfile::tempdir().unwrap();
        make_run(root.path(), AgentKind::Ibc, 1);
        let log = root.path().join("events.jsonl");
        let mut follower = RunFollower::open(root.path()).unwrap();
        let third = lines([3]);
        let (head, tail) = third.split_at(40);
        append(&log, &(lines(1..=2) + head));
        let poll = follower.poll().unwrap();
        assert!(!poll.reset);
        assert_eq!(poll.events, vec![event(1), event(2)]);

        append(&log, &(tail.to_string() + &lines([4])));
        let poll = follower.poll().unwrap();
        assert!(!poll.reset);
        assert_eq!(poll.events, vec![event(3), event(4)]);
        assert_eq!(follower.poll().unwrap(), Poll::default());
    }

    #[test]
    fn a_log_rewritten_shorter_is_read_again_from_the_start() {
        let root = tempfile::tempdir().unwrap();
        make_run(root.path(), AgentKind::Ebc, 2);
        let log = root.path().join("events.jsonl");
        append(&log, &lines(1..=5));
        let mut follower = RunFollower::open(root.path()).unwrap();
        assert_eq!(follower.poll().unwrap().events.len(), 5);

        write_atomic(&log, lines(1..=3).as_bytes()).unwrap();
        let poll = follower.poll().unwrap();
        assert!(poll.reset);
        assert_eq!(poll.events, vec![event(1), event(2), event(3)]);
        append(&log, &lines([4]));
        assert_eq!(
            follower.poll().unwrap(),
            Poll {
                reset: false,
                events: vec![event(4)],
                notes: vec![]
            }
        );
    }

    #[cfg(unix)]
    #[test]
    fn a_log_replaced_by_one_as_long_is_read_again() {
        let root = tempfile::tempdir().unwrap();
        make_run(root.path(), AgentKind::Qfilter, 1);
        let log = root.path().join("events.jsonl");
        append(&log, &lines(1..=2));
        let mut follower = RunFollower::open(root.path()).unwrap();
        follower.poll().unwrap();

        write_atomic(&log, lines(1..=3).as_bytes()).unwrap();
        let poll = follower.poll().unwrap();
        assert!(poll.reset);
        assert_eq!(poll.events, vec![event(1), event(2), event(3)]);
    }

    #[test]
    fn a_malformed_line_is_an_error_with_its_number_then_reading_goes_on() {
        let root = tempfile::tempdir().unwrap();
        make_run(root.path(), AgentKind::Ddpg, 1);
        let log = root.path().join("events.jsonl");
        append(&log, &(lines(1..=2) + "{\"episode\": 3}\n" + &lines([4])));
        let mut follower = RunFollower::open(root.path()).unwrap();

        // The events before the bad line come first, so none are lost with it.
        assert_eq!(follower.poll().unwrap().events, vec![event(1), event(2)]);
        let err = follower.poll().unwrap_err().to_string();
        assert!(err.contains("events.jsonl line 3"), "{err}");
        assert!(err.contains("missing field `l_ar`"), "{err}");
        assert_eq!(follower.poll().unwrap().events, vec![event(4)]);
        append(&log, &lines([5]));
        assert_eq!(follower.poll().unwrap().events, vec![event(5)]);
    }
}
