//! The runtime around the core: carries out `Effect`s (training sessions, run
//! directories followed on disk, evaluations, probe rollouts) and turns what
//! comes back into `Msg`s. Everything arrives on one channel, so a view can wait
//! on it instead of polling; what the arm says and the operator's e-stop come
//! on a second, urgent one, applied before anything queued on the first.

use super::follow::{self, Poll, RunFollower};
use super::scan::{ScanEffect, ScanMsg};
use super::stack::{StackEffect, StackMsg};
use super::{
    App, Effect, EvalMsg, Msg, OutcomeMap, PolicyChoice, PolicySource, ProbeMsg, ProbeResult,
    Refusal, RunId, RunSpec, Said, Task, MAP_NX, MAP_NY, MAP_TESTS,
};
use crate::arm::kortex::link::HeldLink;
use crate::arm::poses::PoseLog;
use crate::arm::sim::SimArm;
use crate::arm::{Arm, ArmChoice, ArmStatus};
use crate::rl::agent::AgentKind;
use crate::rl::demo;
use crate::rl::eval;
use crate::rl::policy::{Policy, Shipped};
use crate::rl::task::{self, Scene};
use crate::rl::train::{Trainer, TrainingPath};
use crate::stack::Settings;
use crate::store::run::RunDir;
use crate::store::session::Session;
use crate::util::guard::guarded;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::oneshot;

/// A run directory's log is read again this often.
const FOLLOW_EVERY: Duration = Duration::from_millis(500);
/// At most this many queued reports per `pump`: a view shows the state between
/// them however fast clients refill the queue (probes did, and /stack/status
/// went unpublished for 20 s).
const PUMP_MOST: usize = 64;
/// A live run writes a checkpoint this often (episodes), and on stop.
pub const CHECKPOINT_EVERY: usize = 10;

/// What background work sends back.
enum Report {
    Started {
        run: RunId,
        session: Session,
        msg: Msg,
    },
    /// Run directories opened and read up to now, off the view's thread, and
    /// what could not be opened.
    Opened {
        followers: Vec<(RunFollower, Poll)>,
        notices: Vec<String>,
    },
    Msg(Msg),
    /// A view's request, and where its reply goes.
    Ask {
        request: Request,
        reply: oneshot::Sender<Reply>,
    },
    /// Something came on the urgent channel, or the host is to look at its
    /// stop flag (a runtime waiting on this one wakes).
    Wake,
}

/// What a view asks the core: the console's keys, a browser's requests, the
/// frame watcher's detections. Each is answered on a channel of its own, so a
/// reply cannot reach the wrong request.
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    /// Apply a message: answered `Done` or `Refused`.
    Msg(Box<Msg>),
    /// Move the probe (and pick its policy by name): answered with the rollout.
    Probe {
        goal: [f64; 3],
        obstacle: [f64; 3],
        policy: Option<String>,
    },
}

/// The core's answer to one request.
#[derive(Debug, Clone, PartialEq)]
pub enum Reply {
    /// Done: the stacking plan's revision, and what the task asked of now
    /// says (the stack's or the scan's message; empty for the others).
    Done {
        revision: u64,
        said: Said,
    },
    Probe(Box<ProbeResult>),
    Refused(Refusal),
}

/// Sends work to a runtime's thread (see `Runtime::requests`).
#[derive(Clone)]
pub struct Requests {
    queued: Sender<Report>,
    urgent: Sender<Report>,
    /// The arm's e-stop flag (`Runtime::estop`).
    estop: Arc<AtomicBool>,
    /// Set while a plan or a scan moves the arm (`Runtime::moving`).
    moving: Arc<AtomicBool>,
}

impl Requests {
    /// Queues a request; its reply comes on the channel returned (`None` if
    /// the runtime is gone).
    pub fn ask(&self, request: Request) -> Option<oneshot::Receiver<Reply>> {
        let (reply, answer) = oneshot::channel();
        self.queued
            .send(Report::Ask { request, reply })
            .ok()
            .map(|_| answer)
    }

    /// Queues a message whose answer nobody waits for (a refusal still
    /// reaches the notices); false if the runtime is gone.
    pub fn send(&self, msg: Msg) -> bool {
        self.queued.send(Report::Msg(msg)).is_ok()
    }

    /// Wakes the runtime's thread (its host looks at its stop flag).
    pub fn wake(&self) -> bool {
        self.queued.send(Report::Wake).is_ok()
    }

    /// The operator's e-stop, ahead of everything queued: the arm's flag at
    /// once, from this thread; then the core's `StackMsg::Estop` before the
    /// next queued report. False if the runtime is gone.
    pub fn estop(&self) -> bool {
        self.estop.store(true, Ordering::SeqCst);
        self.urgent(Msg::Stack(StackMsg::Estop))
    }

    /// The e-stop if a plan or a scan is moving the arm (an idle arm is left
    /// alone): for shutdown, from any thread. Whether the arm was moving.
    pub fn stop_arm(&self) -> bool {
        let moving = self.moving.load(Ordering::SeqCst);
        if moving {
            self.estop();
        }
        moving
    }

    /// Whether a plan or a scan is moving the arm now.
    pub fn moving(&self) -> bool {
        self.moving.load(Ordering::SeqCst)
    }

    /// `msg`, applied before anything queued.
    fn urgent(&self, msg: Msg) -> bool {
        self.urgent.send(Report::Msg(msg)).is_ok() && self.queued.send(Report::Wake).is_ok()
    }
}

/// A session started by this process.
struct Live {
    session: Option<Session>,
    /// Brings the session's events onto the runtime's channel.
    forwarder: Option<std::thread::JoinHandle<()>>,
    /// The policy when the session ended (it is joined then).
    last_policy: Option<Arc<Policy>>,
}

impl Live {
    /// Waits for the session's thread, keeping its last policy.
    fn end(&mut self) {
        if let Some(s) = self.session.take() {
            self.last_policy = Some(s.policy());
            s.join();
        }
    }

    fn recent_paths(&self) -> Vec<Arc<TrainingPath>> {
        self.session
            .as_ref()
            .map(Session::recent_paths)
            .unwrap_or_default()
    }

    fn policy(&self) -> Option<Arc<Policy>> {
        match &self.session {
            Some(s) => Some(s.policy()),
            None => self.last_policy.clone(),
        }
    }
}

pub struct Runtime {
    app: App,
    /// Messages applied (`changes`).
    changes: u64,
    started: Instant,
    live: HashMap<RunId, Live>,
    /// Commands for runs whose session is still being built.
    pending: HashMap<RunId, Vec<crate::store::session::Command>>,
    followers: Vec<RunFollower>,
    last_follow: Instant,
    reports: Receiver<Report>,
    report_tx: Sender<Report>,
    /// The arm's reports and the e-stop (see `Requests::urgent`).
    urgent: Receiver<Report>,
    urgent_tx: Sender<Report>,
    shipped: HashMap<Shipped, Arc<Policy>>,
    /// Where new run directories go (runs/ of the working directory).
    runs_root: PathBuf,
    files: PolicyFiles,
    /// The operator's e-stop for the arm running a stacking plan.
    estop: Arc<AtomicBool>,
    /// The thread of the plan or scan moving the arm, and its flag (set
    /// until the thread has sent its last report).
    moving: Option<std::thread::JoinHandle<()>>,
    moving_flag: Arc<AtomicBool>,
    /// The arm stacking plans run on.
    arm: ArmChoice,
    /// A Gen3's session, held from `set_arm` on.
    held: Option<HeldLink>,
}

/// A runtime dropped while the arm moves (a panic on the core's thread) stops it first.
impl Drop for Runtime {
    fn drop(&mut self) {
        self.halt();
    }
}

/// Policy files read once and again only when they change on disk (a followed
/// run rewrites its policy.json), so that a probe does not parse JSON each time.
#[derive(Default)]
struct PolicyFiles {
    cache: std::cell::RefCell<HashMap<PathBuf, (std::time::SystemTime, Arc<Policy>)>>,
}

impl PolicyFiles {
    fn load(&self, path: &Path) -> Result<Arc<Policy>, String> {
        let modified = std::fs::metadata(path)
            .and_then(|m| m.modified())
            .map_err(|e| format!("cannot read policy {}: {e}", path.display()))?;
        if let Some((when, policy)) = self.cache.borrow().get(path) {
            if *when == modified {
                return Ok(Arc::clone(policy));
            }
        }
        let policy = Arc::new(Policy::load(path).map_err(|e| e.to_string())?);
        self.cache
            .borrow_mut()
            .insert(path.to_path_buf(), (modified, Arc::clone(&policy)));
        Ok(policy)
    }
}

impl Runtime {
    pub fn new(app: App, runs_root: PathBuf) -> Runtime {
        let (report_tx, reports) = mpsc::channel();
        let (urgent_tx, urgent) = mpsc::channel();
        Runtime {
            app,
            changes: 0,
            started: Instant::now(),
            live: HashMap::new(),
            pending: HashMap::new(),
            followers: Vec::new(),
            last_follow: Instant::now(),
            reports,
            report_tx,
            urgent,
            urgent_tx,
            shipped: Shipped::ALL
                .into_iter()
                .map(|s| (s, Arc::new(s.load())))
                .collect(),
            runs_root,
            files: PolicyFiles::default(),
            estop: Arc::new(AtomicBool::new(false)),
            moving: None,
            moving_flag: Arc::new(AtomicBool::new(false)),
            arm: ArmChoice::Sim,
            held: None,
        }
    }

    /// The arm plans run on from now on (the simulated one by default). A
    /// Gen3's session opens at once, off this thread, and is held: its state
    /// and pose show from the start, a wrong address or refused credentials
    /// within seconds, and a lost link is opened again with backoff.
    pub fn set_arm(&mut self, arm: ArmChoice) {
        self.held = None;
        self.dispatch(Msg::Arm(ArmStatus::idle(&arm)));
        if let ArmChoice::Kortex {
            address,
            credentials,
        } = &arm
        {
            let tx = self.report_tx.clone();
            let name = arm.name();
            self.held = Some(HeldLink::start(
                address.clone(),
                credentials.clone(),
                Arc::clone(&self.estop),
                move |link| {
                    let status = ArmStatus {
                        name: name.clone(),
                        link,
                    };
                    let _ = tx.send(Report::Msg(Msg::Arm(status)));
                },
            ));
        }
        self.arm = arm;
    }

    /// The tool poses the arm's link measures (none on the simulated arm):
    /// where the camera was for each frame.
    pub fn tool_poses(&self) -> Option<PoseLog> {
        self.held.as_ref().map(HeldLink::poses)
    }

    pub fn app(&self) -> &App {
        &self.app
    }

    /// The recent training paths of a run training in this process, oldest first.
    pub fn recent_paths(&self, run: RunId) -> Vec<Arc<TrainingPath>> {
        self.live
            .get(&run)
            .map(Live::recent_paths)
            .unwrap_or_default()
    }

    /// A way for another thread (the browser view's server) to run work on
    /// the runtime's thread, in turn with everything else that arrives, and
    /// to send the e-stop ahead of it.
    pub fn requests(&self) -> Requests {
        Requests {
            queued: self.report_tx.clone(),
            urgent: self.urgent_tx.clone(),
            estop: Arc::clone(&self.estop),
            moving: Arc::clone(&self.moving_flag),
        }
    }

    /// Applies a message and carries out the work it asks for; why not, if
    /// it was refused.
    pub fn dispatch(&mut self, msg: Msg) -> Option<Refusal> {
        self.changes += 1;
        let mut refused = None;
        for effect in self.app.update(msg) {
            if let Effect::Refuse(r) = &effect {
                refused = Some(r.clone());
            }
            self.execute(effect);
        }
        refused
    }

    /// How many messages were applied so far (a view shows the state again
    /// when it grew).
    pub fn changes(&self) -> u64 {
        self.changes
    }

    /// Carries out a view's request and answers it.
    pub fn answer(&mut self, request: Request) -> Reply {
        match request {
            Request::Msg(msg) => {
                // What the task the message was for says once it is applied.
                let said: fn(&App) -> Said = match *msg {
                    Msg::Stack(_) => |app| {
                        app.stack
                            .as_ref()
                            .map_or_else(|| Said::note(""), |s| s.message.clone())
                    },
                    Msg::Scan(_) => |app| app.scan.message.clone(),
                    _ => |_| Said::note(""),
                };
                match self.dispatch(*msg) {
                    Some(r) => Reply::Refused(r),
                    None => Reply::Done {
                        revision: self.app.stack.as_ref().map_or(0, |s| s.board.revision()),
                        said: said(&self.app),
                    },
                }
            }
            Request::Probe {
                goal,
                obstacle,
                policy,
            } => {
                if let Some(name) = policy {
                    let policies = self.app.policies();
                    let Some((_, choice)) = policies.iter().find(|(n, _)| *n == name) else {
                        let names: Vec<&str> = policies.iter().map(|(n, _)| n.as_str()).collect();
                        return Reply::Refused(Refusal::new(
                            Task::Probe,
                            format!(
                                "policy {}: {}",
                                crate::util::excerpt::quoted(&name),
                                crate::util::names::expected_one_of(&name, &names)
                            ),
                        ));
                    };
                    if *choice != self.app.probe.policy {
                        self.dispatch(Msg::Probe(ProbeMsg::Policy(choice.clone())));
                    }
                }
                if let Some(r) = self.dispatch(Msg::Probe(ProbeMsg::Set { goal, obstacle })) {
                    return Reply::Refused(r);
                }
                // `Effect::Probe` rolls out on this thread (a few milliseconds),
                // so the rollout of this revision is here, or why not.
                let p = &self.app.probe;
                match &p.result {
                    Some(r) if r.revision == p.revision => Reply::Probe(Box::new(r.clone())),
                    _ => Reply::Refused(Refusal::new(
                        Task::Probe,
                        p.error.as_deref().unwrap_or("the probe has no result"),
                    )),
                }
            }
        }
    }

    /// Applies what arrived, up to `PUMP_MOST` queued reports; follows the run
    /// directories when due. Returns whether anything arrived. Once something
    /// urgent was applied it returns, leaving the rest queued, so that the
    /// view shows it first.
    pub fn pump(&mut self) -> bool {
        self.apply(None)
    }

    /// Waits up to `timeout` for something to arrive, then applies what did (as `pump`).
    pub fn wait(&mut self, timeout: Duration) -> bool {
        match self.reports.recv_timeout(timeout) {
            Ok(report) => {
                self.apply(Some(report));
                true
            }
            Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => self.pump(),
        }
    }

    /// `first` (already taken off the queue), then the queue, each report
    /// after everything urgent; stops at the first urgent one.
    fn apply(&mut self, first: Option<Report>) -> bool {
        let clock = self.started.elapsed().as_secs_f64();
        self.app.update(Msg::Tick { clock });
        let mut urgent = self.apply_urgent();
        let mut any = urgent || first.is_some();
        let mut applied = 0;
        if let Some(report) = first {
            self.receive(report);
            applied += 1;
            urgent |= self.apply_urgent();
        }
        while !urgent && applied < PUMP_MOST {
            let Ok(report) = self.reports.try_recv() else {
                break;
            };
            any = true;
            self.receive(report);
            applied += 1;
            urgent = self.apply_urgent();
        }
        if self.last_follow.elapsed() >= FOLLOW_EVERY {
            any |= self.poll_followers();
        }
        any
    }

    /// Applies what came on the urgent channel; whether anything did.
    fn apply_urgent(&mut self) -> bool {
        let mut any = false;
        while let Ok(report) = self.urgent.try_recv() {
            self.receive(report);
            any = true;
        }
        any
    }

    /// Reads what the followed run directories gained.
    pub fn poll_followers(&mut self) -> bool {
        self.last_follow = Instant::now();
        let mut msgs = Vec::new();
        for f in self.followers.iter_mut() {
            match f.poll() {
                Ok(p) => {
                    msgs.extend(
                        p.warnings
                            .iter()
                            .map(|w| Msg::Notice(Said::warning(w.to_string()))),
                    );
                    if p.reset || !p.events.is_empty() || !p.notes.is_empty() {
                        msgs.push(Msg::FollowedLog {
                            dir: f.dir().to_path_buf(),
                            reset: p.reset,
                            events: p.events,
                            notes: p.notes,
                        })
                    }
                }
                Err(e) => msgs.push(Msg::Notice(Said::error(e.to_string()))),
            }
        }
        let any = !msgs.is_empty();
        for m in msgs {
            self.dispatch(m);
        }
        any
    }

    /// Stops every live run (each writes its checkpoint) and waits for them.
    pub fn shutdown(&mut self) {
        if let Some(said) = self.stop_moving() {
            eprintln!("{said}");
            self.dispatch(Msg::Notice(Said::warning(said)));
        }
        self.dispatch(Msg::StopAll);
        // Runs still starting come back as sessions: stop those too.
        while self
            .app
            .runs
            .iter()
            .any(|r| r.status == super::RunStatus::Starting)
        {
            match self.reports.recv() {
                Ok(report) => self.receive(report),
                Err(_) => break,
            }
            self.apply_urgent();
            self.dispatch(Msg::StopAll);
        }
        // Each session ends with its checkpoint and its last event; once their
        // forwarders are done, every event is on the channel.
        for live in self.live.values_mut() {
            live.end();
            if let Some(f) = live.forwarder.take() {
                let _ = f.join();
            }
        }
        while let Ok(report) = self.reports.try_recv() {
            self.receive(report);
        }
        self.apply_urgent();
    }

    fn receive(&mut self, report: Report) {
        match report {
            Report::Started { run, session, msg } => {
                // Its events come through the same channel, from its first.
                let tx = self.report_tx.clone();
                let events = session.subscribe();
                let forwarder = std::thread::spawn(move || {
                    for event in events {
                        let last = event.is_final();
                        if tx.send(Report::Msg(Msg::RunEvent { run, event })).is_err() || last {
                            break;
                        }
                    }
                });
                for command in self.pending.remove(&run).unwrap_or_default() {
                    session.send(command);
                }
                self.live.insert(
                    run,
                    Live {
                        session: Some(session),
                        forwarder: Some(forwarder),
                        last_policy: None,
                    },
                );
                self.dispatch(msg);
            }
            Report::Opened { followers, notices } => {
                for text in notices {
                    self.dispatch(Msg::Notice(Said::error(text)));
                }
                for (f, poll) in followers {
                    let dir = f.dir().to_path_buf();
                    if self.followers.iter().any(|g| g.dir() == dir)
                        || self.app.runs.iter().any(|r| r.dir.as_deref() == Some(&dir))
                    {
                        continue;
                    }
                    self.dispatch(Msg::Followed {
                        dir: dir.clone(),
                        agent: f.info().agent,
                        seed: f.info().seed,
                        preset_name: f.preset_name().to_string(),
                        target: f.info().episodes,
                    });
                    for w in &poll.warnings {
                        self.dispatch(Msg::Notice(Said::warning(w.to_string())));
                    }
                    self.dispatch(Msg::FollowedLog {
                        dir,
                        reset: poll.reset,
                        events: poll.events,
                        notes: poll.notes,
                    });
                    self.followers.push(f);
                }
            }
            Report::Ask { request, reply } => {
                let answer = self.answer(request);
                let _ = reply.send(answer); // the asker may have gone
            }
            Report::Wake => {}
            Report::Msg(msg) => {
                if let Msg::RunEvent { run, event } = &msg {
                    if event.is_final() {
                        self.end_session(*run);
                    }
                }
                self.dispatch(msg);
            }
        }
    }

    fn end_session(&mut self, run: RunId) {
        if let Some(live) = self.live.get_mut(&run) {
            live.end();
        }
    }

    fn execute(&mut self, effect: Effect) {
        match effect {
            Effect::StartRun { run, spec } => {
                let tx = self.report_tx.clone();
                let root = self.runs_root.clone();
                std::thread::spawn(move || {
                    let started = guarded("starting the run", || start(run, &spec, &root));
                    let report = match started.and_then(|r| r) {
                        Ok((session, msg)) => Report::Started { run, session, msg },
                        Err(message) => Report::Msg(Msg::RunNotStarted { run, message }),
                    };
                    let _ = tx.send(report);
                });
            }
            Effect::Send { run, command } => {
                match self.live.get(&run).and_then(|l| l.session.as_ref()) {
                    Some(s) => s.send(command),
                    // Still starting: sent as soon as its session exists.
                    None => self.pending.entry(run).or_default().push(command),
                }
            }
            Effect::Follow(paths) => self.follow(paths),
            Effect::Evaluate {
                job,
                policy,
                episodes,
                seed,
            } => self.evaluate(job, &policy, episodes, seed),
            Effect::Probe {
                revision,
                policy,
                goal,
                obstacle,
            } => self.probe(revision, &policy, goal, obstacle),
            // `dispatch` answers it to whoever asked.
            Effect::Refuse(_) => {}
            Effect::Stack(e) => self.stack(e),
            Effect::Scan(ScanEffect::Run { scan, .. }) => self.scan(*scan),
            Effect::Map {
                revision,
                policy,
                obstacle,
            } => match self.resolve(&policy) {
                Ok((policy, label)) => {
                    let tx = self.report_tx.clone();
                    std::thread::spawn(move || {
                        let result = guarded("the outcome map", || {
                            outcome_map(&policy, label, revision, obstacle)
                        })
                        .and_then(|r| r);
                        let _ = tx.send(Report::Msg(Msg::Probe(ProbeMsg::MapDone { result })));
                    });
                }
                Err(e) => {
                    self.dispatch(Msg::Probe(ProbeMsg::MapDone { result: Err(e) }));
                }
            },
        }
    }

    /// An evaluation of `policy` on its own thread, its progress and result
    /// sent back as messages.
    fn evaluate(&mut self, job: usize, policy: &PolicySource, episodes: usize, seed: u64) {
        match self.resolve(policy) {
            Ok((policy, _)) => {
                let tx = self.report_tx.clone();
                let send = move |m: Msg| {
                    let _ = tx.send(Report::Msg(m));
                };
                send(Msg::Eval(EvalMsg::Agent {
                    job,
                    agent: policy.agent,
                }));
                std::thread::spawn(move || {
                    let preset = policy.preset.clone();
                    let report = guarded("the evaluation", || {
                        // The test episodes, then the optimiser's anchor on the first scenes.
                        let total = eval::steps(episodes, eval::GAP_SCENES);
                        eval::evaluate_with_gap(
                            &policy,
                            &preset,
                            episodes,
                            seed,
                            eval::GAP_SCENES,
                            &|done| send(Msg::Eval(EvalMsg::Progress { job, done, total })),
                        )
                        .map_err(|e| e.to_string())
                    });
                    send(match report.and_then(|r| r) {
                        Ok(report) => Msg::Eval(EvalMsg::Done {
                            job,
                            report: Box::new(report),
                        }),
                        Err(message) => Msg::Eval(EvalMsg::Failed { job, message }),
                    });
                });
            }
            Err(message) => {
                self.dispatch(Msg::Eval(EvalMsg::Failed { job, message }));
            }
        }
    }

    /// The probe's rollout of `policy` in its scene, answered as a message.
    fn probe(&mut self, revision: u64, policy: &PolicySource, goal: [f64; 3], obstacle: [f64; 3]) {
        // One rollout takes a few milliseconds: at once, on this thread.
        let result = self.resolve(policy).map(|(policy, label)| {
            let scene = Scene {
                start: policy.preset.task.start,
                goal,
                obstacle,
            };
            let episode = task::rollout(&policy.preset, scene, policy.controller());
            ProbeResult {
                revision,
                label,
                metrics: crate::rl::paths::PathMetrics::of_episode(&episode, policy.preset.dmp.dt),
                episode,
            }
        });
        self.dispatch(Msg::Probe(ProbeMsg::Done { revision, result }));
    }

    /// The stacking task's work: plans at once (six moves, each in its 14
    /// views: about 30 ms; the e-stop's flag does not wait for it), runs on a thread.
    fn stack(&mut self, effect: StackEffect) {
        let policy = |rt: &Runtime, choice: &PolicyChoice| {
            rt.app
                .policy_source(choice)
                .and_then(|source| rt.resolve(&source))
                .map(|(p, _)| p)
        };
        match effect {
            StackEffect::Plan {
                revision,
                scene,
                planning,
            } => {
                let settings = Settings {
                    planner: planning.planner,
                    ..Settings::default()
                };
                let result = policy(self, &planning.policy)
                    .map(|p| Box::new(crate::stack::prepare(&scene, &p, &settings)));
                self.dispatch(Msg::Stack(StackMsg::Planned { revision, result }));
            }
            StackEffect::Run {
                revision,
                scene,
                checked,
            } => {
                self.estop.store(false, Ordering::SeqCst);
                let estop = Arc::clone(&self.estop);
                // The arm's reports go ahead of queued work (probes): the views
                // see a stop as soon as it happens.
                let requests = self.requests();
                let name = self.arm.name();
                let session = self.held.as_ref().map(HeldLink::session);
                self.move_arm(move || {
                    let send = |m: Msg| {
                        requests.urgent(m);
                    };
                    let failed = |summary: String| {
                        crate::stack::Report::unsent(
                            crate::stack::PlanStatus::Failed,
                            name.clone(),
                            revision,
                            &checked,
                            summary,
                        )
                    };
                    let run = |arm: &mut dyn Arm| {
                        guarded("running the plan", || {
                            crate::stack::execute(
                                &scene,
                                &checked,
                                arm,
                                revision,
                                &mut |trajectory, pose| {
                                    send(Msg::Stack(StackMsg::Pose { trajectory, pose }))
                                },
                            )
                        })
                        .unwrap_or_else(|e| {
                            arm.stop();
                            failed(format!("{e}; the arm was told to stop"))
                        })
                    };
                    let report = match session {
                        Some(session) => session.run(&estop, run).unwrap_or_else(failed),
                        None => {
                            let mut arm = SimArm {
                                pace: Some(1.0),
                                estop: Some(estop),
                                ..SimArm::default()
                            };
                            run(&mut arm)
                        }
                    };
                    send(Msg::Stack(StackMsg::Done {
                        report: Box::new(report),
                    }));
                });
            }
            StackEffect::Stop => self.estop.store(true, Ordering::SeqCst),
        }
    }

    /// A confirmed scan move, on the held link's session, on a thread of its
    /// own; its end comes back ahead of queued work.
    fn scan(&mut self, scan: crate::arm::scan::ScanMove) {
        let Some(session) = self.held.as_ref().map(HeldLink::session) else {
            let result = Err("no link to a Gen3 is held: nothing sent".into());
            self.dispatch(Msg::Scan(ScanMsg::Done { result }));
            return;
        };
        self.estop.store(false, Ordering::SeqCst);
        let estop = Arc::clone(&self.estop);
        let requests = self.requests();
        self.move_arm(move || {
            let result = guarded("running the scan", || {
                session.scan(&estop, &scan, &mut |_| {})
            })
            .and_then(|r| r);
            requests.urgent(Msg::Scan(ScanMsg::Done { result }));
        });
    }

    /// Runs `work` (a plan or a scan) on a thread of its own, `moving` set
    /// until it has sent its last report. (The core runs one at a time.)
    fn move_arm(&mut self, work: impl FnOnce() + Send + 'static) {
        self.moving_flag.store(true, Ordering::SeqCst);
        let moving = Arc::clone(&self.moving_flag);
        self.moving = Some(std::thread::spawn(move || {
            work();
            moving.store(false, Ordering::SeqCst);
        }));
    }

    /// Stops the arm if a plan or a scan moves it (the e-stop, before any
    /// view or link is dropped) and waits for its thread to end: nothing is
    /// sent to the arm after this. What was stopped, if anything.
    fn stop_moving(&mut self) -> Option<String> {
        let was_moving = self.halt()?;
        // Its last report (stopped by the e-stop) reaches the views.
        self.apply_urgent();
        was_moving.then(|| {
            "shutting down: the arm was moving, the e-stop was sent and nothing more went to it"
                .to_string()
        })
    }

    /// The e-stop if the arm moves, then the wait for the thread that moved
    /// it: whether it was moving (`None`: no plan or scan ever ran).
    pub fn halt(&mut self) -> Option<bool> {
        let thread = self.moving.take()?;
        let was_moving = self.requests().stop_arm();
        let _ = thread.join();
        Some(was_moving)
    }

    /// The policy a source names, with a label for it.
    fn resolve(&self, source: &PolicySource) -> Result<(Arc<Policy>, String), String> {
        match source {
            PolicySource::Shipped(s) => {
                Ok((Arc::clone(&self.shipped[s]), format!("the {}", s.label())))
            }
            PolicySource::Live(id) => {
                let name = self.app.run(*id).map(|r| r.name()).unwrap_or_default();
                let policy = self
                    .live
                    .get(id)
                    .and_then(Live::policy)
                    .ok_or_else(|| format!("{name}: has no policy yet (it did not start)"))?;
                let label = format!("{name} at episode {}", policy.episode);
                Ok((policy, label))
            }
            PolicySource::File(path) => {
                let policy = self.files.load(path)?;
                let label = format!("{} (episode {})", path.display(), policy.episode);
                Ok((policy, label))
            }
        }
    }

    /// Opens and reads run directories on a thread of their own (a study's logs can be long).
    fn follow(&mut self, paths: Vec<PathBuf>) {
        let tx = self.report_tx.clone();
        std::thread::spawn(move || {
            let opened = guarded("opening run directories", || open_runs(&paths));
            let (followers, notices) = opened.unwrap_or_else(|e| (Vec::new(), vec![e]));
            let _ = tx.send(Report::Opened { followers, notices });
        });
    }
}

/// The run directories under `paths`, each read up to now, and what could not be opened.
fn open_runs(paths: &[PathBuf]) -> (Vec<(RunFollower, Poll)>, Vec<String>) {
    let mut notices = Vec::new();
    let mut opened = Vec::new();
    for path in paths {
        match follow::discover(path) {
            Ok(dirs) => {
                for dir in dirs {
                    match RunFollower::open(&dir).and_then(|mut f| f.poll().map(|p| (f, p))) {
                        Ok(pair) => opened.push(pair),
                        Err(e) => notices.push(e.to_string()),
                    }
                }
            }
            Err(e) => notices.push(e.to_string()),
        }
    }
    (opened, notices)
}

/// The policy's outcome over the grid of test goals for one obstacle, and its
/// paths on the first test scenes: one batch through the actor.
pub fn outcome_map(
    policy: &Policy,
    label: String,
    revision: u64,
    obstacle: [f64; 3],
) -> Result<OutcomeMap, String> {
    let preset = &policy.preset;
    let (goals, min, max, z) = OutcomeMap::goals(preset);
    let scenes = map_scenes(preset, &goals, obstacle)?;
    let mut episodes = policy.rollout_many(&scenes);
    let tests = episodes.split_off(goals.len());
    Ok(OutcomeMap {
        revision,
        label,
        obstacle,
        nx: MAP_NX,
        ny: MAP_NY,
        min,
        max,
        z,
        l_ar: episodes.iter().map(|e| e.l_ar).collect(),
        collided: episodes.iter().map(|e| e.collided).collect(),
        tests,
    })
}

/// The outcome map's scenes: one per goal of the grid `goals` with `obstacle`,
/// then the first `MAP_TESTS` test scenes.
pub fn map_scenes(
    preset: &crate::rl::config::Preset,
    goals: &[[f64; 3]],
    obstacle: [f64; 3],
) -> Result<Vec<Scene>, String> {
    let mut scenes: Vec<Scene> = goals
        .iter()
        .map(|&goal| Scene {
            start: preset.task.start,
            goal,
            obstacle,
        })
        .collect();
    scenes.extend(task::test_scenes(preset, MAP_TESTS, 1).map_err(|e| e.to_string())?);
    Ok(scenes)
}

/// A new run directory under `root`: `stem` (a run's `<agent>-s<seed>`), or
/// stem-2, stem-3, ... if taken. Created here, atomically, so two runs never
/// pick the same one.
pub fn new_run_dir(root: &Path, stem: &str) -> Result<PathBuf, String> {
    std::fs::create_dir_all(root).map_err(|e| format!("{}: {e}", root.display()))?;
    for n in 1..10_000 {
        let name = match n {
            1 => stem.to_string(),
            _ => format!("{stem}-{n}"),
        };
        let dir = root.join(name);
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(format!("{}: {e}", dir.display())),
        }
    }
    Err(format!("{}: no free run directory name", root.display()))
}

/// Builds the trainer and its run directory, and starts its session.
fn start(run: RunId, spec: &RunSpec, root: &Path) -> Result<(Session, Msg), String> {
    let (trainer, dir, target) = match spec {
        RunSpec::Resume { dir, episodes } => {
            let (run_dir, snapshot, mut info) = RunDir::resume(dir).map_err(|e| e.to_string())?;
            if let Some(n) = episodes {
                run_dir
                    .retarget(&mut info, *n, snapshot.episode)
                    .map_err(|e| e.to_string())?;
            }
            (Trainer::resume(snapshot), run_dir, info.episodes)
        }
        RunSpec::New {
            preset,
            agent,
            seed,
            episodes,
            out,
        } => {
            let demos = if *agent == AgentKind::Ddpg {
                Vec::new()
            } else {
                demo::default_transitions(preset).map_err(|e| e.to_string())?
            };
            let trainer = Trainer::new(preset, *agent, *seed, &demos).map_err(|e| e.to_string())?;
            let path = match out {
                Some(p) => p.clone(),
                None => new_run_dir(root, &format!("{agent}-s{seed}"))?,
            };
            let dir =
                RunDir::create(&path, &trainer.snapshot(), *episodes).map_err(|e| e.to_string())?;
            (trainer, dir, *episodes)
        }
    };
    let msg = Msg::RunStarted {
        run,
        dir: dir.path.clone(),
        agent: trainer.kind(),
        seed: trainer.seed(),
        preset: Box::new(trainer.preset().clone()),
        target,
        history: trainer.history().to_vec(),
    };
    Ok((
        Session::start(trainer, target, Some(dir), CHECKPOINT_EVERY),
        msg,
    ))
}

/// Waits (on events, not on time) until `done` holds of the state, for tests
/// and headless clients; `None` if the runtime went quiet for `patience`.
pub fn wait_until(
    runtime: &mut Runtime,
    patience: Duration,
    done: impl Fn(&App) -> bool,
) -> Option<()> {
    let mut quiet_since = Instant::now();
    while !done(runtime.app()) {
        if runtime.wait(Duration::from_millis(100)) {
            quiet_since = Instant::now();
        } else if quiet_since.elapsed() > patience {
            return None;
        }
    }
    Some(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 21: the e-stop waited behind every client's probes (1.48 s with
    /// 300 of them flooding).
    #[test]
    fn an_estop_sets_the_arms_flag_at_once_and_reaches_the_core_before_what_is_queued() {
        let preset = crate::rl::config::Preset::shipped("quick").unwrap();
        let app = App::new(
            task::fixed_scene(&preset.task),
            super::super::DEFAULT_PARALLEL,
        );
        let mut rt = Runtime::new(app, PathBuf::from("runs"));
        let requests = rt.requests();
        let mut answers = Vec::new();
        for i in 0..50 {
            let asked = requests.ask(Request::Probe {
                goal: [0.3, 0.3, 0.1 + 1e-3 * i as f64],
                obstacle: [0.1, 0.1, 0.16],
                policy: None,
            });
            answers.push(asked.unwrap());
        }
        assert!(requests.estop());
        assert!(
            rt.estop.load(Ordering::SeqCst),
            "the arm's flag is set before the runtime's thread runs anything"
        );
        // One pump: the e-stop, then back to the view before any probe.
        assert!(rt.pump());
        assert!(
            rt.app()
                .notices
                .last()
                .is_some_and(|n| n.text.contains("e-stop: no plan was running")),
            "{:?}",
            rt.app().notices
        );
        assert_eq!(rt.app().probe.revision, 0, "no probe ran first");
        while rt.pump() {}
        for mut answer in answers {
            assert!(matches!(answer.try_recv(), Ok(Reply::Probe(_))));
        }
        assert_eq!(
            rt.app().probe.revision,
            50,
            "every probe ran after the e-stop"
        );
    }
}
