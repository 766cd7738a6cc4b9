//! Following run directories that another process (a train, a study, a cluster
//! job) may still be writing, for the console's Runs tab.

use crate::rl::train::EpisodeEvent;
use crate::store::run::{Clipped, LogLine, RunInfo, RunNote, MAX_LOG_LINE_BYTES};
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
    #[error("{path}: {kind}, not a regular file: expected the run's log, a file of JSON lines")]
    NotAFile { path: String, kind: &'static str },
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

/// The log is read this much at a time, each piece parsed before the next.
const READ_CHUNK: u64 = 1 << 20;
/// Most of the log read in one poll: a long one is read over several, redrawn between.
const MAX_READ_PER_POLL: u64 = 64 << 20;

/// What was read but not as written; the run is followed on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FollowWarning {
    #[error(
        "{path} line {line}: {field} = {value:e} clipped to {to:e} (expected at most {max:e} in size); {count} numbers clipped, later ones without a message",
        to = .clipped.to(),
        value = .clipped.value,
        field = .clipped.field,
        max = crate::rl::config::limits::MAX_LOGGED_MAGNITUDE
    )]
    Clipped {
        path: String,
        line: usize,
        clipped: Clipped,
        /// Numbers clipped in this poll.
        count: usize,
    },
    #[error("{path} line {line}: longer than {cap} bytes with no end of line (expected one JSON event per line): skipped to its end")]
    LongLine {
        path: String,
        line: usize,
        cap: usize,
    },
}

/// What the log gained since the last poll.
#[derive(Debug, Default, PartialEq)]
pub struct Poll {
    /// The log was replaced (a resumed run cut it back): drop the events seen so far.
    pub reset: bool,
    pub events: Vec<EpisodeEvent>,
    /// Changes made during the run (hyperparameters).
    pub notes: Vec<RunNote>,
    /// Lines read otherwise than written (clipped, skipped), to tell the operator.
    pub warnings: Vec<FollowWarning>,
}

impl Poll {
    /// Anything to hand on.
    pub fn is_empty(&self) -> bool {
        !self.reset && self.events.is_empty() && self.notes.is_empty() && self.warnings.is_empty()
    }
}

/// How the complete lines read so far went.
enum Parsed {
    All,
    /// A bad line stays to be reported on the next poll, with nothing else in it.
    HeldBack,
    Failed(FollowError),
}

/// One run directory, read as its log grows.
pub struct RunFollower {
    dir: PathBuf,
    info: RunInfo,
    preset_name: String,
    /// Bytes of events.jsonl read so far.
    offset: u64,
    /// Read but not yet parsed: at most a last line still being written (up to
    /// [`MAX_LOG_LINE_BYTES`]), or a bad line held back.
    unread: Vec<u8>,
    /// Complete lines parsed so far, to number the bad ones.
    lines: usize,
    identity: Option<(u64, u64)>,
    /// Inside a line longer than [`MAX_LOG_LINE_BYTES`]: dropped as read, up to its end.
    skipping: bool,
    /// Clipped numbers have been named once.
    clipping_said: bool,
    /// The log is not a regular file, and that has been said.
    refusal_said: bool,
}

impl RunFollower {
    pub fn open(dir: &Path) -> Result<RunFollower, FollowError> {
        let info_path = dir.join("run.json");
        let text = crate::util::fsutil::read_text_capped(
            &info_path,
            crate::util::fsutil::MAX_RUN_INFO_BYTES,
        )
        .map_err(io(&info_path))?;
        let info =
            crate::util::json::from_slice(text.as_bytes()).map_err(|e| FollowError::Info {
                path: info_path.display().to_string(),
                message: e.to_string(),
            })?;
        let preset_name = crate::util::fsutil::read_text_capped(
            &dir.join("preset.toml"),
            crate::util::fsutil::MAX_PRESET_BYTES,
        )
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
            skipping: false,
            clipping_said: false,
            refusal_said: false,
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

    /// The complete lines appended to events.jsonl since the last poll (up to
    /// `MAX_READ_PER_POLL` bytes of them), their numbers clipped to
    /// ±[`limits::MAX_LOGGED_MAGNITUDE`](crate::rl::config::limits::MAX_LOGGED_MAGNITUDE).
    pub fn poll(&mut self) -> Result<Poll, FollowError> {
        let path = self.dir.join("events.jsonl");
        let Some(mut file) = self.open_log(&path)? else {
            return Ok(Poll::default());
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
            self.skipping = false;
            self.clipping_said = false;
        }
        file.seek(SeekFrom::Start(self.offset)).map_err(io(&path))?;

        let mut poll = Poll {
            reset,
            ..Poll::default()
        };
        let mut clips = Clips::default();
        let mut budget = MAX_READ_PER_POLL;
        loop {
            let read = (&mut file)
                .take(READ_CHUNK.min(budget))
                .read_to_end(&mut self.unread)
                .map_err(io(&path))? as u64;
            self.offset += read;
            budget -= read;
            self.finish_skipping();
            match self.take_lines(&path, &mut poll, &mut clips) {
                Parsed::All => {}
                Parsed::HeldBack => break,
                // Nothing else was read in this poll to lose with it.
                Parsed::Failed(e) => return Err(e),
            }
            self.cap_unfinished_line(&path, &mut poll);
            if read == 0 || budget == 0 {
                break;
            }
        }
        if let Some((line, clipped)) = clips.first.filter(|_| !self.clipping_said) {
            self.clipping_said = true;
            poll.warnings.push(FollowWarning::Clipped {
                path: path.display().to_string(),
                line,
                clipped,
                count: clips.count,
            });
        }
        Ok(poll)
    }

    /// The log if there is one yet. Only a regular file: a FIFO would block the
    /// reader until a writer came, a device (a link to /dev/zero) never end.
    fn open_log(&mut self, path: &Path) -> Result<Option<File>, FollowError> {
        let meta = match std::fs::metadata(path) {
            Ok(meta) => meta,
            // The run has not written its log yet.
            Err(e) if e.kind() == ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(io(path)(e)),
        };
        if !meta.is_file() {
            // Said once: the console polls every half second.
            if std::mem::replace(&mut self.refusal_said, true) {
                return Ok(None);
            }
            return Err(FollowError::NotAFile {
                path: path.display().to_string(),
                kind: file_kind(&meta),
            });
        }
        self.refusal_said = false;
        match File::open(path) {
            Ok(file) => Ok(Some(file)),
            Err(e) if e.kind() == ErrorKind::NotFound => Ok(None),
            Err(e) => Err(io(path)(e)),
        }
    }

    /// Drops what was read of an overlong line, up to its end if that came.
    fn finish_skipping(&mut self) {
        if !self.skipping {
            return;
        }
        match self.unread.iter().position(|&b| b == b'\n') {
            Some(end) => {
                self.unread.drain(..=end);
                self.skipping = false;
                self.lines += 1;
            }
            None => self.unread.clear(),
        }
    }

    /// Parses the complete lines read, each episode's numbers clipped.
    fn take_lines(&mut self, path: &Path, poll: &mut Poll, clips: &mut Clips) -> Parsed {
        let mut parsed = 0;
        let mut outcome = Parsed::All;
        let complete = self
            .unread
            .split_inclusive(|&b| b == b'\n')
            .take_while(|line| line.ends_with(b"\n"));
        for line in complete {
            match LogLine::parse(line) {
                Ok(LogLine::Episode(mut event)) => {
                    let clipped = crate::store::run::clip_episode(&mut event);
                    clips.add(self.lines + 1, &clipped);
                    poll.events.push(event);
                }
                Ok(LogLine::Note(note)) => poll.notes.push(note),
                // A bad line is reported on its own poll, so nothing read is lost with it.
                Err(_) if !poll.is_empty() => {
                    outcome = Parsed::HeldBack;
                    break;
                }
                Err(e) => {
                    outcome = Parsed::Failed(FollowError::Event {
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
            if matches!(outcome, Parsed::Failed(_)) {
                break;
            }
        }
        self.unread.drain(..parsed);
        outcome
    }

    /// A last line past [`MAX_LOG_LINE_BYTES`] with no end yet is dropped and named,
    /// and the rest of it skipped as it is read.
    fn cap_unfinished_line(&mut self, path: &Path, poll: &mut Poll) {
        let start = self
            .unread
            .iter()
            .rposition(|&b| b == b'\n')
            .map_or(0, |i| i + 1);
        if self.unread.len() - start <= MAX_LOG_LINE_BYTES {
            return;
        }
        let before = self.unread[..start].iter().filter(|&&b| b == b'\n').count();
        poll.warnings.push(FollowWarning::LongLine {
            path: path.display().to_string(),
            line: self.lines + before + 1,
            cap: MAX_LOG_LINE_BYTES,
        });
        self.unread.truncate(start);
        self.unread.shrink_to(MAX_LOG_LINE_BYTES);
        self.skipping = true;
    }
}

/// The numbers clipped in one poll: how many, and the first with its line.
#[derive(Default)]
struct Clips {
    count: usize,
    first: Option<(usize, Clipped)>,
}

impl Clips {
    fn add(&mut self, line: usize, clipped: &[Clipped]) {
        if let (None, Some(&c)) = (&self.first, clipped.first()) {
            self.first = Some((line, c));
        }
        self.count += clipped.len();
    }
}

/// "a directory", "a character device": what the log is instead of a file.
fn file_kind(meta: &Metadata) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let kind = meta.file_type();
    if kind.is_dir() {
        "a directory"
    } else if kind.is_char_device() {
        "a character device"
    } else if kind.is_block_device() {
        "a block device"
    } else if kind.is_fifo() {
        "a FIFO"
    } else if kind.is_socket() {
        "a socket"
    } else {
        "not a regular file"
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
    use crate::rl::agent::AgentKind;
    use crate::rl::config::Preset;
    use crate::store::run::RunDir;
    use crate::util::fsutil::write_atomic;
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
                ..Poll::default()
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

    fn huge(episode: usize) -> EpisodeEvent {
        EpisodeEvent {
            l_ar: 1e308,
            ..event(episode)
        }
    }

    /// Issue 35: a run whose every L-AR is 1e308 froze the console's chart.
    #[test]
    fn huge_numbers_are_clipped_at_read_and_named_once() {
        let root = tempfile::tempdir().unwrap();
        make_run(root.path(), AgentKind::Ibc, 1);
        let log = root.path().join("events.jsonl");
        let text: String = (1..=30)
            .map(|n| serde_json::to_string(&huge(n)).unwrap() + "\n")
            .collect();
        assert!(text.contains("\"l_ar\":1e+308"), "{text}");
        append(&log, &text);
        let mut follower = RunFollower::open(root.path()).unwrap();
        let poll = follower.poll().unwrap();
        let max = crate::rl::config::limits::MAX_LOGGED_MAGNITUDE;
        let clipped = (1..=30).map(|n| EpisodeEvent {
            l_ar: max,
            ..event(n)
        });
        assert_eq!(poll.events, clipped.collect::<Vec<_>>());
        let [warning] = &poll.warnings[..] else {
            panic!("one warning: {:?}", poll.warnings)
        };
        assert_eq!(
            warning.to_string(),
            format!(
                "{}: l_ar = 1e308 clipped to 1e12 (expected at most 1e12 in size); 30 numbers clipped, later ones without a message",
                log.display().to_string() + " line 1"
            )
        );

        // Later ones are clipped too, without a message each poll.
        let minus = EpisodeEvent {
            critic_loss: Some(-1e300),
            ..event(31)
        };
        append(&log, &(serde_json::to_string(&minus).unwrap() + "\n"));
        let poll = follower.poll().unwrap();
        assert_eq!(poll.events[0].critic_loss, Some(-max));
        assert!(poll.warnings.is_empty(), "{:?}", poll.warnings);
    }

    #[test]
    fn an_episode_number_no_run_reaches_is_a_bad_line() {
        let root = tempfile::tempdir().unwrap();
        make_run(root.path(), AgentKind::Ibc, 1);
        let far = serde_json::to_string(&event(1))
            .unwrap()
            .replace("\"episode\":1,", "\"episode\":18446744073709551615,");
        append(&root.path().join("events.jsonl"), &(far + "\n"));
        let err = RunFollower::open(root.path())
            .unwrap()
            .poll()
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("line 1")
                && err.contains("episode = 18446744073709551615, expected 1 to 1000000"),
            "{err}"
        );
    }

    /// Issue 35: a last line that never ended was held whole (GBs for /dev/zero).
    #[test]
    fn a_last_line_that_never_ends_is_capped_named_and_skipped_to_its_end() {
        let root = tempfile::tempdir().unwrap();
        make_run(root.path(), AgentKind::Ibc, 1);
        let log = root.path().join("events.jsonl");
        // A zero-filled tail of 2 MiB after two events, with no end of line.
        let mut bytes = lines(1..=2).into_bytes();
        bytes.resize(bytes.len() + (2 << 20), 0);
        std::fs::write(&log, &bytes).unwrap();
        let mut follower = RunFollower::open(root.path()).unwrap();
        let poll = follower.poll().unwrap();
        assert_eq!(poll.events, vec![event(1), event(2)]);
        assert_eq!(
            poll.warnings,
            vec![FollowWarning::LongLine {
                path: log.display().to_string(),
                line: 3,
                cap: MAX_LOG_LINE_BYTES,
            }]
        );
        assert_eq!(
            poll.warnings[0].to_string(),
            format!(
                "{} line 3: longer than 1048576 bytes with no end of line (expected one JSON event per line): skipped to its end",
                log.display()
            )
        );
        // What was kept: nothing of the long line.
        assert!(
            follower.unread.is_empty(),
            "{} bytes kept",
            follower.unread.len()
        );
        assert!(follower.skipping);

        // 16 MiB more of it: still nothing kept, nothing said again.
        let mut file = std::fs::OpenOptions::new().append(true).open(&log).unwrap();
        file.write_all(&vec![b'x'; 16 << 20]).unwrap();
        assert_eq!(follower.poll().unwrap(), Poll::default());
        assert!(
            follower.unread.is_empty(),
            "{} bytes kept",
            follower.unread.len()
        );
        assert!(
            follower.unread.capacity() <= MAX_LOG_LINE_BYTES + 2 * READ_CHUNK as usize,
            "{} bytes of buffer",
            follower.unread.capacity()
        );

        // Its end comes: the next line is read, numbered after it.
        append(
            &log,
            &("\n".to_string() + &lines([4]) + "{\"episode\": 5}\n"),
        );
        assert_eq!(follower.poll().unwrap().events, vec![event(4)]);
        let err = follower.poll().unwrap_err().to_string();
        assert!(err.contains("events.jsonl line 5"), "{err}");
    }

    #[test]
    fn a_log_that_is_not_a_regular_file_is_refused_once() {
        let root = tempfile::tempdir().unwrap();
        make_run(root.path(), AgentKind::Ibc, 1);
        let log = root.path().join("events.jsonl");
        std::os::unix::fs::symlink("/dev/zero", &log).unwrap();
        let mut follower = RunFollower::open(root.path()).unwrap();
        let err = follower.poll().unwrap_err().to_string();
        assert_eq!(
            err,
            format!(
                "{}: a character device, not a regular file: expected the run's log, a file of JSON lines",
                log.display()
            )
        );
        assert_eq!(follower.poll().unwrap(), Poll::default());
        assert!(follower.unread.is_empty());
        // Replaced by a file, it is read.
        std::fs::remove_file(&log).unwrap();
        append(&log, &lines([1]));
        assert_eq!(follower.poll().unwrap().events, vec![event(1)]);
    }
}
