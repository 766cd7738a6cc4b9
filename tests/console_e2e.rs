//! The console end to end: the real binary in a real terminal (tmux), driven by
//! keys and read off the screen. Every wait is on a condition, with a generous
//! deadline for a busy CI machine.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

/// How long any one condition may take to hold (CI is a busy 2-core machine).
const PATIENCE: Duration = Duration::from_secs(180);
/// How often the screen is captured while waiting.
const POLL: Duration = Duration::from_millis(100);
/// The quick preset trains tens of episodes a second: a target this far keeps the
/// run going while the test acts.
const EPISODES: &str = "100000";
const TMUX: &str = "tmux";
/// The tmux session the console runs in.
const SESSION: &str = "console";

/// What the status line at the bottom says: ` ibc-s1  running | episode 12/30 | ... | elapsed 0:00:05`.
#[derive(Debug, Clone, PartialEq)]
struct Status {
    name: String,
    label: String,
    episode: usize,
    target: usize,
    elapsed_s: u64,
}

impl Status {
    fn parse(screen: &str) -> Option<Status> {
        let line = screen.lines().rev().find(|l| l.contains("| episode "))?;
        let mut parts = line.split('|').map(str::trim);
        let mut head = parts.next()?.split_whitespace();
        let (name, label) = (head.next()?.to_string(), head.next()?.to_string());
        let (episode, target) = parts.next()?.strip_prefix("episode ")?.split_once('/')?;
        let elapsed = parts.find_map(|p| p.strip_prefix("elapsed "))?;
        let elapsed_s = elapsed
            .split(':')
            .try_fold(0, |s, v| v.parse::<u64>().ok().map(|v| 60 * s + v))?;
        Some(Status {
            name,
            label,
            episode: episode.parse().ok()?,
            target: target.parse().ok()?,
            elapsed_s,
        })
    }

    fn is(&self, label: &str) -> bool {
        self.label == label
    }
}

/// The episode the console's exit summary reports for `run`:
/// `runs/ibc-s1: stopped at episode 160/100000 (continue: ...)`.
fn summary_episode(screen: &str, run: &str) -> Option<usize> {
    let line = screen
        .lines()
        .find(|l| l.starts_with(&format!("{run}: ")))?;
    let rest = &line[line.find(" at episode ")? + " at episode ".len()..];
    rest.split('/').next()?.parse().ok()
}

fn tmux_installed() -> bool {
    Command::new(TMUX)
        .arg("-V")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// One console in its own tmux server; the server goes when this does, even on failure.
struct Console {
    socket: String,
    /// The server's socket file, which `kill-server` leaves behind.
    socket_path: Option<PathBuf>,
}

impl Console {
    /// Starts `ibcdmp ARGS` in a `width` x `height` terminal, in `dir`.
    fn start(test: &str, dir: &Path, (width, height): (u16, u16), args: &[&str]) -> Console {
        assert!(
            tmux_installed(),
            "tmux not found: these tests drive the console in a real terminal; \
             install it with `apt-get install tmux`"
        );
        let mut console = Console {
            socket: format!("ibcdmp-e2e-{test}-{}", std::process::id()),
            socket_path: None,
        };
        let (w, h) = (width.to_string(), height.to_string());
        let dir = dir.to_str().expect("the tempdir's path is UTF-8");
        // The pane stays after the binary exits, so its exit status can be read.
        let mut command = vec![
            "start-server",
            ";",
            "set",
            "-g",
            "remain-on-exit",
            "on",
            ";",
            "new-session",
            "-d",
            "-s",
            SESSION,
            "-x",
            &w,
            "-y",
            &h,
            "-c",
            dir,
            env!("CARGO_BIN_EXE_ibcdmp"),
        ];
        command.extend_from_slice(args);
        console.tmux(&command);
        console.socket_path = Some(PathBuf::from(console.pane("#{socket_path}")));
        console
    }

    fn run(&self, args: &[&str]) -> Output {
        Command::new(TMUX)
            .args(["-f", "/dev/null", "-L", &self.socket])
            .args(args)
            .env_remove("TMUX")
            .output()
            .expect("tmux runs")
    }

    fn tmux(&self, args: &[&str]) -> String {
        let out = self.run(args);
        assert!(
            out.status.success(),
            "tmux {args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    fn screen(&self) -> String {
        self.tmux(&["capture-pane", "-p", "-t", SESSION])
    }

    /// A tmux format of the pane, e.g. `#{alternate_on}`.
    fn pane(&self, format: &str) -> String {
        self.tmux(&["display", "-p", "-t", SESSION, format])
            .trim()
            .to_string()
    }

    fn keys(&self, keys: &str) {
        self.tmux(&["send-keys", "-t", SESSION, keys]);
    }

    fn resize(&self, width: u16, height: u16) {
        let (w, h) = (width.to_string(), height.to_string());
        self.tmux(&["resize-window", "-t", SESSION, "-x", &w, "-y", &h]);
    }

    /// Captures the screen until `holds` says yes; the screen it said yes to.
    fn wait_for(&self, mut holds: impl FnMut(&str) -> bool, what: &str) -> String {
        let deadline = Instant::now() + PATIENCE;
        loop {
            let screen = self.screen();
            if holds(&screen) {
                return screen;
            }
            if Instant::now() > deadline {
                panic!(
                    "waited {} s for {what}; the last screen:\n{screen}\n(pane: dead {}, alternate screen {})",
                    PATIENCE.as_secs(),
                    self.pane("#{pane_dead} #{pane_dead_status}"),
                    self.pane("#{alternate_on}"),
                );
            }
            std::thread::sleep(POLL);
        }
    }

    /// Waits for a status line that satisfies `holds`.
    fn wait_status(&self, mut holds: impl FnMut(&Status) -> bool, what: &str) -> Status {
        let screen = self.wait_for(|s| Status::parse(s).is_some_and(|st| holds(&st)), what);
        Status::parse(&screen).expect("a status line")
    }

    /// Waits for the binary to exit; its exit status and the screen it left.
    fn wait_exit(&self) -> (i32, String) {
        let ended = || {
            let pane = self.pane("#{pane_dead}|#{pane_dead_status}|#{pane_dead_signal}");
            let fields: Vec<String> = pane.split('|').map(str::to_string).collect();
            let dead = fields[0] == "1";
            let known = !fields[1].is_empty() || !fields[2].is_empty();
            if dead && !known {
                // tmux 3.3 can see the pty close yet miss the SIGCHLD, leaving the
                // binary a zombie; a child of its own makes the server reap them all.
                self.tmux(&["run-shell", "true"]);
            }
            (dead && known).then_some(fields)
        };
        self.wait_for(|_| ended().is_some(), "the console to exit");
        let fields = ended().expect("the pane stays dead");
        // With the history: tmux's "Pane is dead" line scrolls the top line into it.
        let screen = self.tmux(&["capture-pane", "-p", "-S", "-", "-t", SESSION]);
        assert!(
            fields[2].is_empty(),
            "the console died of signal {}; the screen:\n{screen}",
            fields[2]
        );
        (fields[1].parse().expect("an exit status"), screen)
    }

    /// Waits for a clean exit: status 0, the terminal back on its main screen.
    fn expect_clean_exit(&self) -> String {
        let (code, screen) = self.wait_exit();
        assert_eq!(code, 0, "exit status; the screen:\n{screen}");
        assert_eq!(
            self.pane("#{alternate_on}"),
            "0",
            "the alternate screen is still on after exit; the screen:\n{screen}"
        );
        screen
    }
}

impl Drop for Console {
    fn drop(&mut self) {
        let _ = self.run(&["kill-server"]);
        if let Some(path) = &self.socket_path {
            let _ = std::fs::remove_file(path);
        }
    }
}

/// On the Stack tab: a generated scene, its plan checked, confirmed and
/// dispatched, until the arm is in its first trajectory.
fn run_a_generated_plan(console: &Console) {
    console.keys("g");
    console.wait_for(|s| s.contains("confirm to run it"), "a checked plan");
    console.keys("c");
    console.wait_for(|s| s.contains("dispatch to run it"), "the confirmation");
    console.keys("d");
    console.wait_for(|s| s.contains("trajectory 1 of 6"), "the plan running");
}

fn line_count(path: &Path) -> usize {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .count()
}

#[test]
fn episodes_advance_pause_holds_resume_continues_and_quit_checkpoints() {
    let tmp = tempfile::tempdir().unwrap();
    let run_dir = tmp.path().join("runs/ibc-s1");
    let log = run_dir.join("events.jsonl");
    let console = Console::start(
        "pause",
        tmp.path(),
        (100, 30),
        &[
            "tui",
            "--web",
            "127.0.0.1:0",
            "--preset",
            "quick",
            "--episodes",
            EPISODES,
        ],
    );

    let first = console.wait_status(
        |s| s.name == "ibc-s1" && s.is("running") && s.episode >= 1,
        "ibc-s1 running, episode >= 1",
    );
    console.wait_status(
        |s| s.is("running") && s.episode > first.episode,
        "the episode to grow",
    );

    console.keys("Space");
    let paused = console.wait_status(|s| s.is("paused"), "the status to say paused");
    let screen = console.screen();
    assert!(
        screen.contains(&format!("{}/{}", paused.episode, paused.target)),
        "the Train tab's gauge shows {}/{}:\n{screen}",
        paused.episode,
        paused.target
    );
    let lines = line_count(&log);
    assert!(
        lines >= paused.episode,
        "{lines} log lines, episode {paused:?}"
    );
    // Three later frames (the console's clock moves on): nothing more trained or logged.
    for later in 1..=3 {
        let now = console.wait_status(
            |s| s.elapsed_s >= paused.elapsed_s + later,
            "the console's clock to move on while paused",
        );
        assert!(now.is("paused"), "still paused: {now:?}");
        assert_eq!(now.episode, paused.episode, "the episode while paused");
        assert_eq!(line_count(&log), lines, "events.jsonl grew while paused");
    }

    console.keys("Space");
    let resumed = console.wait_status(
        |s| s.is("running") && s.episode > paused.episode,
        "running again, past the paused episode",
    );

    console.keys("q");
    let screen = console.expect_clean_exit();
    assert!(run_dir.join("checkpoint.bin").is_file(), "checkpoint.bin");
    assert!(run_dir.join("run.json").is_file(), "run.json");
    let stopped = summary_episode(&screen, "runs/ibc-s1")
        .unwrap_or_else(|| panic!("the exit summary names runs/ibc-s1:\n{screen}"));
    assert!(
        stopped >= resumed.episode,
        "stopped at {stopped}, saw {resumed:?}"
    );
    drop(console);

    let console = Console::start(
        "pause-resume",
        tmp.path(),
        (100, 30),
        &[
            "tui",
            "--web",
            "127.0.0.1:0",
            "--resume",
            "runs/ibc-s1",
            "--episodes",
            EPISODES,
        ],
    );
    let continued = console.wait_status(
        |s| s.name == "ibc-s1" && s.is("running") && s.episode >= stopped,
        "the resumed run at or past its checkpointed episode",
    );
    assert!(continued.episode >= stopped, "{continued:?} from {stopped}");
    console.keys("q");
    console.expect_clean_exit();
}

#[test]
fn ibcdmp_alone_trains_ibc_seed_1_on_the_paper_preset() {
    let tmp = tempfile::tempdir().unwrap();
    let console = Console::start("alone", tmp.path(), (100, 30), &[]);
    console.wait_status(|s| s.name == "ibc-s1" && s.is("running"), "ibc-s1 running");
    let screen = console.wait_for(
        |s| Status::parse(s).is_some_and(|s| s.episode >= 1),
        "an episode >= 1",
    );
    assert!(
        screen
            .lines()
            .any(|l| l.contains("preset") && l.contains("paper")),
        "the run panel names the paper preset:\n{screen}"
    );
    console.keys("q");
    console.expect_clean_exit();
    assert!(tmp.path().join("runs/ibc-s1/checkpoint.bin").is_file());
}

#[test]
fn a_tiny_terminal_says_too_small_and_a_larger_one_brings_the_tabs_back() {
    let tmp = tempfile::tempdir().unwrap();
    let console = Console::start(
        "tiny",
        tmp.path(),
        (40, 10),
        &[
            "tui",
            "--web",
            "127.0.0.1:0",
            "--preset",
            "quick",
            "--episodes",
            EPISODES,
        ],
    );
    let too_small = |s: &str| s.contains("terminal too small");
    let tabs = |s: &str| s.contains("1 Train") && s.contains("4 Probe");
    console.wait_for(too_small, "\"terminal too small\" at 40x10");
    console.resize(100, 30);
    console.wait_for(
        |s| tabs(s) && !too_small(s) && Status::parse(s).is_some(),
        "the tabs and the status line at 100x30",
    );
    console.resize(40, 10);
    console.wait_for(too_small, "\"terminal too small\" again at 40x10");
    console.keys("q");
    console.expect_clean_exit();
}

#[test]
fn ctrl_c_quits_like_q() {
    let tmp = tempfile::tempdir().unwrap();
    let run_dir = tmp.path().join("runs/ibc-s1");
    let console = Console::start(
        "ctrl-c",
        tmp.path(),
        (100, 30),
        &[
            "tui",
            "--web",
            "127.0.0.1:0",
            "--preset",
            "quick",
            "--episodes",
            EPISODES,
        ],
    );
    console.wait_status(
        |s| s.is("running") && s.episode >= 1,
        "ibc-s1 running, episode >= 1",
    );
    console.keys("C-c");
    let screen = console.expect_clean_exit();
    assert!(run_dir.join("checkpoint.bin").is_file(), "checkpoint.bin");
    assert!(
        summary_episode(&screen, "runs/ibc-s1").is_some(),
        "the exit summary names runs/ibc-s1:\n{screen}"
    );
}

/// Issue 22: the console on a Gen3 (the mock, in the public framing): the
/// link up from the start on the status line and the Stack tab, a plan run
/// on the held session, and the e-stop in its first trajectory; the link
/// comes back on a new session, and a scan runs on it.
#[test]
fn on_a_gen3_the_console_shows_the_link_runs_a_plan_and_e_stops_it() {
    use common::kortex_mock::{Fault, Mock, USER};
    // The mock's arm moves at half the real speed: the plan's first
    // trajectory takes about 6 s, the whole plan about 40 s, within which the
    // e-stop is pressed.
    let mock = Mock::with_sessions(Fault::None, 0.05, 2);
    let tmp = tempfile::tempdir().unwrap();
    let password = common::password_file(tmp.path());
    let arm = format!("kortex://{}", mock.address);
    let console = Console::start(
        "gen3",
        tmp.path(),
        (140, 40),
        &[
            "tui",
            "--no-train",
            "--no-web",
            "--arm",
            &arm,
            "--user",
            USER,
            "--password-file",
            &password,
        ],
    );
    console.wait_for(|s| s.contains("arm up"), "\"arm up\" on the status line");
    console.keys("5");
    console.wait_for(
        |s| s.contains("SERVOING_READY") && s.contains("z 0.277 m"),
        "the arm's state and the tool's position on the Stack tab",
    );
    run_a_generated_plan(&console);
    console.keys("X");
    let stopped = console.wait_for(
        |s| s.contains("stopped in trajectory 1 of 6") && s.contains("arm up"),
        "the run ended by the e-stop, the link up again on a new session",
    );
    assert!(!stopped.contains("stacked"), "{stopped}");
    // The stop reason ("... after 0.20 s: the operator's e-stop") is read
    // whole in the status box (one word: the wrap may fall anywhere else).
    assert!(stopped.contains("operator's"), "{stopped}");
    // A scan from where the new session's tool rests: checked and shown, then moved.
    console.keys("v");
    let checked = console.wait_for(
        |s| s.contains("v again moves the arm"),
        "the scan's move checked and shown",
    );
    assert!(checked.contains("scan to table"), "{checked}");
    console.keys("v");
    console.wait_for(
        |s| s.contains("v check the move") && s.contains("still"),
        "the scan done, the tool still at the scan pose",
    );
    console.keys("q");
    console.expect_clean_exit();
    let seen = mock.finish();
    assert!(seen.violations.is_empty(), "{:?}", seen.violations);
    let count = |call: &str| seen.calls.iter().filter(|c| *c == call).count();
    assert_eq!(count("Base.ApplyEmergencyStop"), 1);
    assert_eq!(count("Session.CreateSession"), 2);
    assert!(
        count("Base.ExecuteWaypointTrajectory") < 6,
        "{:?}",
        seen.calls
    );
}

/// Issue 25: two finished runs opened from disk, marked on the Runs tab, are
/// drawn on one chart with both names in its legend.
#[test]
fn two_runs_opened_from_disk_are_compared_on_one_chart() {
    let tmp = tempfile::tempdir().unwrap();
    for (agent, seed) in [("ibc", "1"), ("demo", "2")] {
        let out = Command::new(env!("CARGO_BIN_EXE_ibcdmp"))
            .current_dir(tmp.path())
            .args([
                "train", "--preset", "quick", "--agent", agent, "--seed", seed,
            ])
            .args(["--episodes", "30", "--json"])
            .output()
            .expect("ibcdmp train runs");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let console = Console::start(
        "compare",
        tmp.path(),
        (120, 32),
        &[
            "tui",
            "--no-train",
            "--no-web",
            "runs/ibc-s1",
            "runs/demo-s2",
        ],
    );
    console.keys("2");
    console.wait_for(
        |s| s.contains("demo-s2") && s.contains("ibc-s1") && s.contains("30/30"),
        "both runs listed, read to their end",
    );
    // The selected run is the first; `a` marks its agent's runs, then the other's.
    console.keys("a");
    console.keys("Down");
    console.keys("a");
    console.keys("1");
    let screen = console.wait_for(
        |s| s.contains("2 runs compared"),
        "the Train chart to compare the two marked runs",
    );
    let legend: Vec<&str> = screen
        .lines()
        .filter(|l| l.contains("│demo-s2") || l.contains("│ibc-s1"))
        .collect();
    assert_eq!(
        legend.len(),
        2,
        "both names in the chart's legend:\n{screen}"
    );
    console.keys("q");
    let (status, _) = console.wait_exit();
    assert_eq!(status, 0);
}

/// Issue 23: at 80x24 the browser URL is readable whole (`u`, its 48-digit
/// token on one line), and a refusal reaches the message area.
#[test]
fn at_80x24_the_token_url_reads_whole_and_a_refusal_is_on_screen() {
    let tmp = tempfile::tempdir().unwrap();
    let console = Console::start(
        "url",
        tmp.path(),
        (80, 24),
        &["tui", "--no-train", "--web", "127.0.0.1:0"],
    );
    console.wait_for(|s| s.contains("u: browser URL"), "the status line's hint");
    console.keys("u");
    let token = |s: &str| {
        let at = s.find("?token=")? + "?token=".len();
        let digits: String = s[at..]
            .chars()
            .take_while(char::is_ascii_hexdigit)
            .collect();
        (digits.len() == 48).then_some(digits)
    };
    let screen = console.wait_for(|s| token(s).is_some(), "the URL with its whole token");
    assert!(
        screen.contains("http://127.0.0.1:"),
        "the address beside it:\n{screen}"
    );
    // Any key closes the popup (not Escape: with the next key it would read as Alt).
    console.keys("Enter");
    console.wait_for(|s| token(s).is_none(), "the popup closed");
    console.keys("5");
    console.wait_for(|s| s.contains("No stacking scene yet"), "the Stack tab");
    console.keys("c");
    console.wait_for(
        |s| s.contains("stack: no scene to confirm"),
        "the refusal in the message area",
    );
    console.keys("q");
    let (status, _) = console.wait_exit();
    assert_eq!(status, 0);
}

/// Issue 35, item 5: a run directory whose every episode has L-AR 1e308 froze
/// the console (95 % CPU, nothing redrawn, q ignored). Its numbers are clipped
/// at read and the message says so; the chart is drawn, the clock moves on,
/// a resize is redrawn and q quits.
#[test]
fn a_run_of_l_ar_1e308_is_shown_clipped_with_a_message_and_q_quits() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("huge");
    std::fs::create_dir_all(&run).unwrap();
    std::fs::write(
        run.join("run.json"),
        r#"{"agent": "ibc", "seed": 1, "episodes": 30}"#,
    )
    .unwrap();
    let log: String = (1..=30)
        .map(|n| {
            format!(
                concat!(
                    r#"{{"episode":{n},"l_ar":1e308,"return":-10.0,"final_error":0.01,"#,
                    r#""collided":false,"steps":100,"critic_loss":0.5,"actor_loss":null,"#,
                    r#""bc_loss":null,"mean_q":-3.0,"updates":100,"replay_size":1000,"#,
                    r#""demo_size":500,"replay_demo_share":0.5,"updates_per_s":2000.0,"#,
                    r#""total_steps":{steps}}}"#,
                    "\n"
                ),
                n = n,
                steps = 100 * n
            )
        })
        .collect();
    std::fs::write(run.join("events.jsonl"), log).unwrap();

    let console = Console::start(
        "huge",
        tmp.path(),
        (80, 24),
        &["tui", "--no-train", "--no-web", "huge"],
    );
    let message = "huge/events.jsonl line 1: l_ar = 1e308 clipped";
    let shown = console.wait_for(
        |s| {
            s.contains(message)
                && Status::parse(s).is_some_and(|st| st.name == "huge" && st.episode == 30)
        },
        "the run read to its end and the message naming the clipped number",
    );
    // The y axis's middle label: only the chart says e11.
    assert!(
        shown.contains("e11"),
        "the chart's axis up to the clip:\n{shown}"
    );
    let first = Status::parse(&shown).expect("a status line");
    // Redrawn, not frozen: the clock moves on, a resize is drawn.
    console.wait_status(
        |s| s.elapsed_s > first.elapsed_s,
        "the console's clock to move on",
    );
    console.resize(120, 36);
    console.wait_for(
        |s| s.lines().count() >= 36 && s.contains("L-AR per episode") && s.contains(message),
        "the chart and the message redrawn at 120x36",
    );
    // `m` shows the message whole (on one line at this width).
    console.keys("m");
    console.wait_for(
        |s| {
            s.contains("newest last")
                && s.contains("clipped to 1e12 (expected at most 1e12 in size)")
        },
        "the whole message, with what was expected",
    );
    console.keys("Enter");
    console.wait_for(|s| !s.contains("newest last"), "the messages closed");
    console.keys("q");
    console.expect_clean_exit();
}

/// Trains a quick 30-episode IBC run into `out` (relative to `dir`).
fn train_quick(dir: &Path, out: &str) {
    let output = Command::new(env!("CARGO_BIN_EXE_ibcdmp"))
        .current_dir(dir)
        .args([
            "train", "--preset", "quick", "--agent", "ibc", "--seed", "1",
        ])
        .args(["--episodes", "30", "--json", "--out", out])
        .output()
        .expect("ibcdmp train runs");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
}

/// Issue 32, item 3: at 80x24 and at 140x40 every tab's key facts read
/// whole: the run names (two folders of one name told apart), the keys that
/// apply to a followed run, the plan's rows (scrolled at 80x24, with their
/// position), the stack's status in `m`, the evaluation's policy and paths.
#[test]
fn at_80x24_and_140x40_every_tabs_key_facts_read_whole() {
    let tmp = tempfile::tempdir().unwrap();
    train_quick(tmp.path(), "runs/ibc-s1");
    train_quick(tmp.path(), "cmp/ibc-s1");
    let console = Console::start(
        "whole",
        tmp.path(),
        (80, 24),
        &[
            "tui",
            "--no-train",
            "--web",
            "127.0.0.1:0",
            "runs/ibc-s1",
            "cmp/ibc-s1",
        ],
    );
    for (width, height) in [(80, 24), (140, 40)] {
        console.resize(width, height);
        console.keys("1");
        let train = console.wait_for(
            |s| s.contains("30/30") && s.contains("following: no commands; e evaluate"),
            "the followed run read to its end, with the keys that apply",
        );
        assert!(
            train.contains(" runs/ibc-s1 "),
            "the status line names it:\n{train}"
        );
        assert!(!train.contains("s save"), "{train}");
        console.keys("2");
        console.wait_for(
            |s| s.contains("runs/ibc-s1") && s.contains("cmp/ibc-s1"),
            "both runs named by their folders on the Runs tab",
        );
        console.keys("5");
        if width == 80 {
            console.wait_for(|s| s.contains("No stacking scene yet"), "the Stack tab");
            console.keys("g");
            let plan = console.wait_for(
                |s| s.contains("confirm to run it") && s.contains("of 6 ↓"),
                "a checked plan, its rows scrolled with their position",
            );
            assert!(plan.contains("HOME -> via red"), "{plan}");
            assert!(
                plan.contains("c confirm, d dispatch ─"),
                "the title whole:\n{plan}"
            );
            console.keys("PageDown");
            console.keys("PageDown");
            console.wait_for(
                |s| s.contains("via blue -> stack blue") && s.contains("of 6 ↑"),
                "the last row, scrolled to",
            );
        } else {
            let plan = console.wait_for(
                |s| s.contains("via blue -> stack blue") && s.contains("HOME -> via red"),
                "all six rows at 140x40",
            );
            assert!(!plan.contains("of 6 ↓"), "{plan}");
        }
        console.keys("m");
        console.wait_for(
            |s| s.contains("newest last") && s.contains("confirm to run it"),
            "the stack's status among the messages",
        );
        console.keys("Enter");
        console.keys("u");
        let popup = console.wait_for(
            |s| s.contains("?token=") && s.contains("any key closes"),
            "the browser's URL",
        );
        // The popup keeps its right border: the URL's line ends at it.
        let url = popup
            .lines()
            .find(|l| l.contains("?token="))
            .unwrap_or_default();
        let after: String = url
            .split("?token=")
            .nth(1)
            .unwrap_or_default()
            .chars()
            .skip_while(char::is_ascii_hexdigit)
            .collect();
        assert!(
            after.starts_with('│'),
            "the popup's border overwritten:\n{popup}"
        );
        assert!(popup.contains("└ any key closes ─"), "{popup}");
        console.keys("Enter");
        console.wait_for(|s| !s.contains("any key closes"), "the popup closed");
    }
    console.resize(80, 24);
    console.keys("3");
    console.keys("E");
    let eval = console.wait_for(
        |s| s.contains("x straight") && s.contains("in the paper"),
        "the shipped policy evaluated, its paths whole",
    );
    assert!(eval.contains("shipped IBC-DMP policy"), "{eval}");
    console.keys("q");
    let (status, _) = console.wait_exit();
    assert_eq!(status, 0);
}

/// Issue 32: on the simulated arm, which moves in real time, an e-stop is
/// rehearsed at 80x24: the run stops in its first trajectory, the status says
/// why with the next step, and `m` holds the reason whole.
#[test]
fn at_80x24_an_e_stop_on_the_simulated_arm_says_why_and_what_next() {
    let tmp = tempfile::tempdir().unwrap();
    let console = Console::start(
        "estop-80x24",
        tmp.path(),
        (80, 24),
        &["tui", "--no-train", "--no-web"],
    );
    console.keys("5");
    run_a_generated_plan(&console);
    console.keys("X");
    let stopped = console.wait_for(
        |s| s.contains("stopped in trajectory 1 of 6"),
        "the run ended by the e-stop in its first trajectory",
    );
    assert!(!stopped.contains("stacked"), "{stopped}");
    console.keys("m");
    let messages = console.wait_for(|s| s.contains("operator's"), "the reason in m");
    assert!(messages.contains("next:"), "{messages}");
    // Enter, not Escape: tmux may send Escape and the next key as one Alt-key.
    console.keys("Enter");
    console.wait_for(|s| !s.contains("newest last"), "the messages closed");
    console.keys("q");
    console.expect_clean_exit();
}

/// Issue 32, item 3: at 120x36 the camera panel lists every object of a
/// detected frame, the cup's line included, beside the scene's table.
#[test]
fn at_120x36_the_camera_panel_lists_every_detected_object() {
    let tmp = tempfile::tempdir().unwrap();
    let frames = tmp.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    let frame = frames.join("f.png");
    let (ok, out, err) = common::ibcdmp([
        "detect",
        "render",
        "--seed",
        "3",
        "--out",
        frame.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let pose = out
        .split("--pose ")
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next())
        .unwrap_or_else(|| panic!("no pose in:\n{out}"));
    let console = Console::start(
        "camera-120x36",
        tmp.path(),
        (120, 36),
        &[
            "tui",
            "--no-train",
            "--no-web",
            "--detect",
            "frames",
            "--pose",
            pose,
        ],
    );
    console.keys("5");
    let screen = console.wait_for(
        |s| s.contains("gripper camera") && s.contains("cup: ("),
        "the camera panel with the cup's line",
    );
    for object in ["red cube: (", "orange cube: (", "blue cube: ("] {
        assert!(screen.contains(object), "{object} missing:\n{screen}");
    }
    console.keys("q");
    console.expect_clean_exit();
}
