//! The host: the application state, its messages and effects, and the runtime that carries them out.
//! May import `arm`, `detect`, `geom`, `rl`, `stack`, `store`, `study` and `util`; never a view.
//!
//! The application core: one state (`App`), the messages that change it (`Msg`)
//! and `App::update`, which returns the work to do (`Effect`) for the runtime to
//! carry out. No terminal or socket in here: the console and the browser view
//! render `App` and send it messages; long work runs elsewhere and comes back as
//! messages.

pub mod evals;
pub mod follow;
pub mod host;
pub mod names;
pub mod probe;
pub mod refusal;
pub mod runtime;
pub mod scan;
pub mod stack;

pub use evals::{EvalJob, EvalMsg, EvalStatus};
pub use probe::{OutcomeMap, Probe, ProbeMsg, ProbeResult, ProbeTarget, MAP_NX, MAP_NY, MAP_TESTS};
pub use refusal::{Refusal, Task};

use crate::rl::agent::AgentKind;
use crate::rl::config::{HyperChange, Preset};
use crate::rl::policy::Shipped;
use crate::rl::task::Scene;
use crate::rl::train::EpisodeEvent;
use crate::store::run::RunNote;
use crate::store::session::{Command, Event};
use std::path::PathBuf;

pub type RunId = usize;

/// Runs that train at once (one per core of the reference machine); more wait.
pub const DEFAULT_PARALLEL: usize = 2;

/// What to train: a new run, or one to resume.
#[derive(Debug, Clone, PartialEq)]
pub enum RunSpec {
    New {
        preset: Box<Preset>,
        agent: AgentKind,
        seed: u64,
        episodes: usize,
        /// Run directory; `None`: a new one under runs/.
        out: Option<PathBuf>,
    },
    /// Continue the run in this directory (preset, agent and seed come from it),
    /// to its own episode target or to `episodes`.
    Resume {
        dir: PathBuf,
        episodes: Option<usize>,
    },
}

#[derive(Debug, Clone, PartialEq)]
pub enum RunStatus {
    Queued,
    Starting,
    Running,
    Paused,
    Finished,
    Stopped,
    Failed(String),
    /// Written by another process; read from its directory as it grows.
    Following,
}

impl RunStatus {
    /// Holds one of the training slots.
    pub fn is_active(&self) -> bool {
        matches!(
            self,
            RunStatus::Starting | RunStatus::Running | RunStatus::Paused
        )
    }

    pub fn label(&self) -> &'static str {
        match self {
            RunStatus::Queued => "queued",
            RunStatus::Starting => "starting",
            RunStatus::Running => "running",
            RunStatus::Paused => "paused",
            RunStatus::Finished => "finished",
            RunStatus::Stopped => "stopped",
            RunStatus::Failed(_) => "failed",
            RunStatus::Following => "following",
        }
    }
}

/// One training run, live in this process or followed on disk.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    pub id: RunId,
    pub agent: AgentKind,
    pub seed: u64,
    pub preset_name: String,
    /// Episodes the run is to reach.
    pub target: usize,
    pub dir: Option<PathBuf>,
    pub status: RunStatus,
    /// The L-AR curve and the rest of each episode's numbers.
    pub events: Vec<EpisodeEvent>,
    /// Hyperparameter changes, with the episode after which they were made.
    pub changes: Vec<(usize, HyperChange)>,
    /// When (App clock, s) each of the recent episodes arrived, for the rate.
    arrivals: Vec<f64>,
    /// The last rejected command or error, shown beside the run.
    pub message: Option<String>,
    /// Its preset with the changes made so far (known once it started here).
    pub preset: Option<Preset>,
    /// What it was started with, until it starts.
    spec: Option<RunSpec>,
}

impl Run {
    pub fn name(&self) -> String {
        match &self.dir {
            Some(d) => d
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| d.display().to_string()),
            None => format!("{}-s{}", self.agent, self.seed),
        }
    }

    pub fn episode(&self) -> usize {
        self.events.last().map_or(0, |e| e.episode)
    }

    /// Is training in this process (can take commands).
    pub fn is_live(&self) -> bool {
        self.status != RunStatus::Following && self.status != RunStatus::Queued
    }

    /// Episodes per second over the recent arrivals.
    pub fn episodes_per_s(&self) -> Option<f64> {
        let (first, last) = (self.arrivals.first()?, self.arrivals.last()?);
        let n = self.arrivals.len() - 1;
        (n > 0 && last > first).then(|| n as f64 / (last - first))
    }

    /// Seconds to the target at the recent rate.
    pub fn eta_s(&self) -> Option<f64> {
        let left = self.target.saturating_sub(self.episode());
        self.episodes_per_s().map(|r| left as f64 / r)
    }

    /// The mean of the last `window` L-AR scores (Fig. 6 smooths with 10).
    pub fn moving_average(&self, window: usize) -> Vec<(f64, f64)> {
        let mut out = Vec::with_capacity(self.events.len());
        let mut sum = 0.0;
        for (i, e) in self.events.iter().enumerate() {
            sum += e.l_ar;
            if i >= window {
                sum -= self.events[i - window].l_ar;
            }
            out.push((e.episode as f64, sum / (i + 1).min(window) as f64));
        }
        out
    }
}

/// Which policy a probe or an evaluation uses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PolicyChoice {
    /// A policy shipped with the program, embedded.
    Shipped(Shipped),
    /// The current policy of a run (its live snapshot, or its policy.json).
    Run(RunId),
    /// A policy file given on the command line (`ibcdmp serve --policy P`).
    File(PathBuf),
}

/// Where the runtime finds a chosen policy.
#[derive(Debug, Clone, PartialEq)]
pub enum PolicySource {
    Shipped(Shipped),
    Live(RunId),
    File(PathBuf),
}

/// Everything the views show.
#[derive(Debug, Clone, PartialEq)]
pub struct App {
    pub runs: Vec<Run>,
    pub evals: Vec<EvalJob>,
    pub probe: Probe,
    pub max_parallel: usize,
    /// Seconds since the core started (from the runtime's clock, so update stays pure).
    pub clock: f64,
    /// Recent notices (refusals and errors, and what was done), newest last.
    pub notices: Vec<Notice>,
    /// Policy files a probe or an evaluation can use besides the shipped one and the runs'.
    pub policy_files: Vec<PathBuf>,
    /// The cube-stacking task, once a scene is loaded.
    pub stack: Option<stack::Stack>,
    /// Who plans the stacking task (`--policy`, `--planner` of tui and serve).
    pub planning: stack::Planning,
    /// The arm the stacking task runs on, and its link.
    pub arm: crate::arm::ArmStatus,
    /// The last camera frame detected (`StackMsg::Detected`).
    pub camera: Option<Box<crate::detect::watch::Frame>>,
    /// The camera's scan: the poses, the move checked, its state.
    pub scan: scan::Scan,
    next_run: RunId,
}

/// What a message for the operator is: the one table every view styles
/// its messages by (the console's colours, the page's classes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// What was asked is done (a plan checked, a checkpoint saved).
    Success,
    /// Work under way, or a fact worth knowing.
    Note,
    /// Done, but look (a run's warning, a probe outside the domain).
    Warning,
    /// A request refused: nothing was done.
    Refusal,
    /// Work failed.
    Error,
}

impl Kind {
    /// Whether the message asks the operator to act on something wrong.
    pub fn is_bad(self) -> bool {
        matches!(self, Kind::Refusal | Kind::Error)
    }
}

/// A message for the operator, with its kind.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Said {
    pub kind: Kind,
    pub text: String,
}

impl Said {
    pub fn new(kind: Kind, text: impl Into<String>) -> Said {
        Said {
            kind,
            text: text.into(),
        }
    }
    pub fn success(text: impl Into<String>) -> Said {
        Said::new(Kind::Success, text)
    }
    pub fn note(text: impl Into<String>) -> Said {
        Said::new(Kind::Note, text)
    }
    pub fn warning(text: impl Into<String>) -> Said {
        Said::new(Kind::Warning, text)
    }
    pub fn refusal(text: impl Into<String>) -> Said {
        Said::new(Kind::Refusal, text)
    }
    pub fn error(text: impl Into<String>) -> Said {
        Said::new(Kind::Error, text)
    }
}

/// A message for the operator, kept in the core's list with when it came.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Notice {
    pub kind: Kind,
    pub text: String,
    /// The core's clock when it was made (s).
    pub at: f64,
}

/// What changes the state: the views' requests, then the runtime's results.
#[derive(Debug, Clone, PartialEq)]
pub enum Msg {
    /// Queue runs; they start as training slots free up.
    StartRuns(Vec<RunSpec>),
    /// A command to a live run.
    Control {
        run: RunId,
        command: Command,
    },
    /// Stop every live run (checkpointed) and start no queued one.
    StopAll,
    /// Follow run directories on disk (a run, a study, a folder of runs).
    Follow(Vec<PathBuf>),
    /// The evaluations' messages.
    Eval(EvalMsg),
    /// The probe's messages.
    Probe(ProbeMsg),
    /// Offer a policy file to probes and evaluations.
    AddPolicyFile(PathBuf),
    /// The runtime's clock.
    Tick {
        clock: f64,
    },

    RunStarted {
        run: RunId,
        dir: PathBuf,
        agent: AgentKind,
        seed: u64,
        preset: Box<Preset>,
        target: usize,
        history: Vec<EpisodeEvent>,
    },
    RunNotStarted {
        run: RunId,
        message: String,
    },
    RunEvent {
        run: RunId,
        event: Event,
    },
    /// A run directory found on disk.
    Followed {
        dir: PathBuf,
        agent: AgentKind,
        seed: u64,
        preset_name: String,
        target: usize,
    },
    /// What a followed run's log gained.
    FollowedLog {
        dir: PathBuf,
        reset: bool,
        events: Vec<EpisodeEvent>,
        notes: Vec<RunNote>,
    },
    /// A message for the operator (a request of a view or a followed
    /// directory failed, a warning, a shutdown's stop).
    Notice(Said),
    /// The arm's link changed (connecting, connected, a fault).
    Arm(crate::arm::ArmStatus),
    Stack(stack::StackMsg),
    Scan(scan::ScanMsg),
}

/// Work for the runtime.
#[derive(Debug, Clone, PartialEq)]
pub enum Effect {
    StartRun {
        run: RunId,
        spec: RunSpec,
    },
    Send {
        run: RunId,
        command: Command,
    },
    Follow(Vec<PathBuf>),
    Evaluate {
        job: usize,
        policy: PolicySource,
        episodes: usize,
        seed: u64,
    },
    Probe {
        revision: u64,
        policy: PolicySource,
        goal: [f64; 3],
        obstacle: [f64; 3],
    },
    Stack(stack::StackEffect),
    Scan(scan::ScanEffect),
    /// The request was refused: nothing of it was done (the view that asked
    /// is answered with why).
    Refuse(Refusal),
    /// The outcome map for the probe's obstacle, off the caller's thread.
    Map {
        revision: u64,
        policy: PolicySource,
        obstacle: [f64; 3],
    },
}

/// How many recent episode arrivals the rate is measured over.
const RATE_WINDOW: usize = 20;
const NOTICES_KEPT: usize = 20;

impl App {
    /// An empty core; the probe starts on the preset's fixed-goal case.
    pub fn new(fixed: Scene, max_parallel: usize) -> App {
        App {
            runs: Vec::new(),
            evals: Vec::new(),
            probe: Probe::new(fixed),
            max_parallel: max_parallel.max(1),
            clock: 0.0,
            notices: Vec::new(),
            policy_files: Vec::new(),
            stack: None,
            planning: stack::Planning {
                policy: PolicyChoice::Shipped(Shipped::STACKING),
                planner: crate::stack::Planner::default(),
            },
            arm: crate::arm::ArmStatus::default(),
            camera: None,
            scan: scan::Scan::new(crate::arm::scan::ScanPreset::default()),
            next_run: 0,
        }
    }

    pub fn run(&self, id: RunId) -> Option<&Run> {
        self.runs.iter().find(|r| r.id == id)
    }

    fn run_mut(&mut self, id: RunId) -> Option<&mut Run> {
        self.runs.iter_mut().find(|r| r.id == id)
    }

    fn say(&mut self, said: Said) {
        let at = self.clock;
        self.notices.push(Notice {
            kind: said.kind,
            text: said.text,
            at,
        });
        let excess = self.notices.len().saturating_sub(NOTICES_KEPT);
        self.notices.drain(..excess);
    }

    /// Where the chosen policy is; an error if the run has none yet.
    pub(crate) fn policy_source(&self, choice: &PolicyChoice) -> Result<PolicySource, String> {
        policy_source(&self.runs, choice)
    }

    /// Every policy a probe can use, by name: the shipped ones, the policy files, the runs.
    pub fn policies(&self) -> Vec<(String, PolicyChoice)> {
        let files = self
            .policy_files
            .iter()
            .map(|p| (file_label(p), PolicyChoice::File(p.clone())));
        let runs = self
            .runs
            .iter()
            .map(|r| (self.run_name(r.id), PolicyChoice::Run(r.id)));
        Shipped::ALL
            .into_iter()
            .map(|s| (s.name().to_string(), PolicyChoice::Shipped(s)))
            .chain(files)
            .chain(runs)
            .collect()
    }

    /// Who plans (or planned) the stacking task, as the views name it:
    /// "policy stack, planner refine".
    pub fn planning_label_of(&self, planning: &stack::Planning) -> String {
        format!(
            "policy {}, planner {}",
            self.policy_name(&planning.policy),
            planning.planner.name()
        )
    }

    /// The name `policies` gives a choice.
    pub fn policy_name(&self, choice: &PolicyChoice) -> String {
        self.policies()
            .into_iter()
            .find(|(_, c)| c == choice)
            .map_or_else(|| "?".to_string(), |(name, _)| name)
    }

    /// Queued runs into free training slots.
    fn schedule(&mut self) -> Vec<Effect> {
        let mut effects = Vec::new();
        let mut active = self.runs.iter().filter(|r| r.status.is_active()).count();
        for run in self.runs.iter_mut() {
            if active >= self.max_parallel {
                break;
            }
            if run.status == RunStatus::Queued {
                if let Some(spec) = run.spec.take() {
                    run.status = RunStatus::Starting;
                    effects.push(Effect::StartRun { run: run.id, spec });
                    active += 1;
                }
            }
        }
        effects
    }

    /// Applies one message: the work to do. A refused request's refusal is
    /// among it, and said to the operator here, whichever part refused it.
    pub fn update(&mut self, msg: Msg) -> Vec<Effect> {
        let effects = self.step(msg);
        for e in &effects {
            if let Effect::Refuse(r) = e {
                self.say(Said::refusal(r.to_string()));
            }
        }
        effects
    }

    fn step(&mut self, msg: Msg) -> Vec<Effect> {
        match msg {
            Msg::StartRuns(specs) => self.start_runs(specs),
            Msg::Control { run, command } => self.control(run, command),
            Msg::StopAll => self.stop_all(),
            Msg::Follow(paths) => vec![Effect::Follow(paths)],
            Msg::Eval(m) => {
                let (effects, said) = evals::update(&mut self.evals, &self.runs, m);
                if let Some(text) = said {
                    self.say(Said::error(text));
                }
                effects
            }
            Msg::Probe(m) => {
                let runs = &self.runs;
                let sources = |c: &PolicyChoice| policy_source(runs, c);
                let (effects, said) = probe::update(&mut self.probe, &sources, m);
                if let Some(text) = said {
                    self.say(Said::error(text));
                }
                effects
            }
            Msg::AddPolicyFile(path) => {
                if !self.policy_files.contains(&path) {
                    self.policy_files.push(path);
                }
                vec![]
            }
            Msg::Tick { clock } => {
                self.clock = clock;
                vec![]
            }
            Msg::RunStarted {
                run,
                dir,
                agent,
                seed,
                preset,
                target,
                history,
            } => {
                if let Some(r) = self.run_mut(run) {
                    r.dir = Some(dir);
                    r.agent = agent;
                    r.seed = seed;
                    r.preset_name = preset.name.clone();
                    r.preset = Some(*preset);
                    r.target = target;
                    r.events = history;
                    r.status = RunStatus::Running;
                }
                vec![]
            }
            Msg::RunNotStarted { run, message } => {
                if let Some(r) = self.run_mut(run) {
                    r.status = RunStatus::Failed(message.clone());
                    r.message = Some(message.clone());
                }
                self.say(Said::error(message));
                self.schedule()
            }
            Msg::RunEvent { run, event } => self.run_event(run, event),
            Msg::Followed {
                dir,
                agent,
                seed,
                preset_name,
                target,
            } => self.followed(dir, agent, seed, preset_name, target),
            Msg::FollowedLog {
                dir,
                reset,
                events,
                notes,
            } => self.followed_log(&dir, reset, events, notes),
            Msg::Notice(said) => {
                self.say(said);
                vec![]
            }
            Msg::Arm(status) => {
                self.arm = status;
                vec![]
            }
            Msg::Stack(m) => self.stack_msg(m),
            Msg::Scan(m) => {
                let plan_running = self.stack.as_ref().is_some_and(|s| s.running);
                let scene = self.stack.as_ref().map(|s| s.board.scene());
                let (effects, refusal) =
                    scan::update(&mut self.scan, &self.arm.link, scene, plan_running, m);
                let mut effects: Vec<Effect> = effects.into_iter().map(Effect::Scan).collect();
                effects.extend(refusal.map(Effect::Refuse));
                effects
            }
        }
    }

    /// Queues each spec as a run, then starts those the free slots take.
    fn start_runs(&mut self, specs: Vec<RunSpec>) -> Vec<Effect> {
        for spec in specs {
            let id = self.next_run;
            self.next_run += 1;
            // A resumed run's agent, seed and preset are known once it starts.
            let (agent, seed, preset_name, target, dir) = match &spec {
                RunSpec::New {
                    preset,
                    agent,
                    seed,
                    episodes,
                    out,
                } => (*agent, *seed, preset.name.clone(), *episodes, out.clone()),
                RunSpec::Resume { dir, episodes } => (
                    AgentKind::Ibc,
                    0,
                    "?".into(),
                    episodes.unwrap_or(0),
                    Some(dir.clone()),
                ),
            };
            let mut run = Run::new(id, agent, seed, preset_name, target, dir);
            run.spec = Some(spec);
            self.runs.push(run);
        }
        self.schedule()
    }

    /// A command to one run: a queued run stops in place, a live one is sent it.
    fn control(&mut self, run: RunId, command: Command) -> Vec<Effect> {
        match self.run_mut(run) {
            Some(r) if r.status == RunStatus::Queued && command == Command::Stop => {
                r.status = RunStatus::Stopped;
                r.spec = None;
                vec![]
            }
            Some(r) if r.status.is_active() => vec![Effect::Send { run, command }],
            Some(r) => {
                let refusal = Refusal::new(
                    Task::Run(r.name()),
                    format!("is {}, takes no commands", r.status.label()),
                );
                r.message = Some(refusal.to_string());
                vec![Effect::Refuse(refusal)]
            }
            None => vec![],
        }
    }

    fn stop_all(&mut self) -> Vec<Effect> {
        let mut effects = Vec::new();
        for r in self.runs.iter_mut() {
            if r.status == RunStatus::Queued {
                r.status = RunStatus::Stopped;
                r.spec = None;
            } else if r.status.is_active() {
                effects.push(Effect::Send {
                    run: r.id,
                    command: Command::Stop,
                });
            }
        }
        effects
    }

    /// A run directory found on disk, listed once as a followed run.
    fn followed(
        &mut self,
        dir: PathBuf,
        agent: AgentKind,
        seed: u64,
        preset_name: String,
        target: usize,
    ) -> Vec<Effect> {
        if self.runs.iter().any(|r| r.dir.as_ref() == Some(&dir)) {
            return vec![];
        }
        let id = self.next_run;
        self.next_run += 1;
        let mut run = Run::new(id, agent, seed, preset_name, target, Some(dir));
        run.status = RunStatus::Following;
        self.runs.push(run);
        vec![]
    }

    /// What a followed run's log gained (all of it again after a `reset`).
    fn followed_log(
        &mut self,
        dir: &std::path::Path,
        reset: bool,
        events: Vec<EpisodeEvent>,
        notes: Vec<RunNote>,
    ) -> Vec<Effect> {
        let clock = self.clock;
        if let Some(r) = self
            .runs
            .iter_mut()
            .find(|r| r.status == RunStatus::Following && r.dir.as_deref() == Some(dir))
        {
            if reset {
                r.events.clear();
                r.changes.clear();
                r.arrivals.clear();
            }
            for _ in &events {
                r.arrive(clock);
            }
            r.events.extend(events);
            r.changes.extend(notes.into_iter().map(|n| match n {
                RunNote::HyperChanged { episode, change } => (episode, change),
            }));
        }
        vec![]
    }

    /// A stacking message: the camera and the scan see it first (an e-stop
    /// stops a scan too; no dispatch while one runs), then the stacking task.
    fn stack_msg(&mut self, m: stack::StackMsg) -> Vec<Effect> {
        match &m {
            stack::StackMsg::Detected { frame } => self.camera = Some(frame.clone()),
            stack::StackMsg::Estop => self.scan.estop(),
            stack::StackMsg::Dispatch { .. } if self.scan.running => {
                return vec![Effect::Refuse(
                    Refusal::new(Task::Stack, "a scan is running")
                        .todo("dispatch once it has ended"),
                )];
            }
            _ => {}
        }
        let estop = m == stack::StackMsg::Estop;
        let (effects, refusal) = stack::update(&mut self.stack, &self.planning, &self.arm.link, m);
        if estop {
            let said = self.stack.as_ref().map(|s| s.message.clone());
            self.say(said.unwrap_or_else(|| Said::success(stack::NO_PLAN_RUNNING)));
        }
        let mut effects: Vec<Effect> = effects.into_iter().map(Effect::Stack).collect();
        effects.extend(refusal.map(Effect::Refuse));
        effects
    }

    fn run_event(&mut self, id: RunId, event: Event) -> Vec<Effect> {
        let clock = self.clock;
        // As the views name it: told apart from any run of the same name.
        let name = self.run_name(id);
        let Some(r) = self.run_mut(id) else {
            return vec![];
        };
        let mut said = None;
        let mut warned = None;
        match event {
            Event::Episode(e) => {
                r.arrive(clock);
                // Said once when it starts, not every episode it lasts.
                let started = r.events.last().is_none_or(|p| p.warning.is_none());
                if let Some(w) = e.warning.as_ref().filter(|_| started) {
                    // Eq. (6)'s expected overestimation is a note; a runaway a warning.
                    let expected = r
                        .preset
                        .as_ref()
                        .is_some_and(|p| crate::rl::train::paper_critic(&p.agent));
                    let kind = if expected { Kind::Note } else { Kind::Warning };
                    let text = format!("{} at episode {}: {w}", name, e.episode);
                    warned = Some(Said::new(kind, text));
                }
                r.events.push(e);
            }
            Event::Paused { .. } => r.status = RunStatus::Paused,
            Event::Resumed { .. } => r.status = RunStatus::Running,
            Event::Saved { episode } => {
                let text = format!("checkpoint saved at episode {episode}");
                said = Some(format!("{}: {text}", name));
                r.message = Some(text);
            }
            Event::HyperChanged { episode, change } => {
                let text = format!("changed after episode {episode}: {}", describe(&change));
                said = Some(format!("{}: {text}", name));
                r.message = Some(text);
                if let Some(p) = r.preset.as_ref().and_then(|p| p.with_change(&change).ok()) {
                    r.preset = Some(p);
                }
                r.changes.push((episode, change));
            }
            Event::Rejected { message } => {
                r.message = Some(message.clone());
                let text = format!("{}: {message}", name);
                self.say(Said::refusal(text));
            }
            Event::Finished { .. } => {
                r.status = RunStatus::Finished;
                r.arrivals.clear();
            }
            Event::Stopped { episode } => {
                r.status = RunStatus::Stopped;
                r.message = Some(format!(
                    "stopped at episode {episode}, checkpointed: resume with --resume"
                ));
                r.arrivals.clear();
            }
            Event::Failed { episode, message } => {
                r.status = RunStatus::Failed(message.clone());
                r.message = Some(format!("failed in episode {episode}: {message}"));
                r.arrivals.clear();
                let text = format!("{}: {message}", name);
                self.say(Said::error(text));
            }
        }
        if let Some(text) = said {
            self.say(Said::success(text));
        }
        if let Some(said) = warned {
            self.say(said);
        }
        self.schedule()
    }
}

impl Run {
    /// A queued run with no events yet.
    fn new(
        id: RunId,
        agent: AgentKind,
        seed: u64,
        preset_name: String,
        target: usize,
        dir: Option<PathBuf>,
    ) -> Run {
        Run {
            id,
            agent,
            seed,
            preset_name,
            target,
            dir,
            status: RunStatus::Queued,
            events: Vec::new(),
            changes: Vec::new(),
            arrivals: Vec::new(),
            message: None,
            preset: None,
            spec: None,
        }
    }

    fn arrive(&mut self, clock: f64) {
        self.arrivals.push(clock);
        let excess = self.arrivals.len().saturating_sub(RATE_WINDOW);
        self.arrivals.drain(..excess);
    }
}

/// Where the chosen policy is among `runs`; an error if the run has none yet.
pub(super) fn policy_source(runs: &[Run], choice: &PolicyChoice) -> Result<PolicySource, String> {
    match choice {
        PolicyChoice::Shipped(s) => Ok(PolicySource::Shipped(*s)),
        PolicyChoice::Run(id) => match runs.iter().find(|r| r.id == *id) {
            Some(r) if r.is_live() => Ok(PolicySource::Live(*id)),
            Some(Run { dir: Some(d), .. }) => Ok(PolicySource::File(d.join("policy.json"))),
            Some(r) => Err(format!(
                "{}: has no policy yet (it has not started)",
                r.name()
            )),
            None => Err(format!("run {id}: no such run")),
        },
        PolicyChoice::File(path) => Ok(PolicySource::File(path.clone())),
    }
}

/// A policy file's name: its file name without .json, or its run directory's
/// name for a run's policy.json.
pub fn file_label(path: &std::path::Path) -> String {
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned());
    match stem.as_deref() {
        Some("policy") | None => path.parent().and_then(|d| d.file_name()).map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        ),
        Some(s) => s.to_string(),
    }
}

/// "lambda_bc 0.5, actor_lr 0.0001".
pub fn describe(change: &HyperChange) -> String {
    let parts: Vec<String> = [
        ("lambda_bc", change.lambda_bc),
        ("actor_lr", change.actor_lr),
        ("critic_lr", change.critic_lr),
        ("action_noise_variance", change.action_noise_variance),
    ]
    .into_iter()
    .filter_map(|(k, v)| v.map(|v| format!("{k} {v}")))
    .collect();
    parts.join(", ")
}

#[cfg(test)]
mod tests;
