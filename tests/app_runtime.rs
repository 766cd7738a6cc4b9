//! The application core driven by the real runtime: training sessions in run
//! directories, followed directories, evaluations and probe rollouts. Every wait
//! is on the runtime's messages, never on the clock.

use ibc_dmp::app::runtime::{wait_until, Runtime};
use ibc_dmp::app::{
    App, EvalMsg, EvalStatus, Msg, PolicyChoice, ProbeMsg, Run, RunSpec, RunStatus,
    DEFAULT_PARALLEL,
};
use ibc_dmp::rl::agent::AgentKind;
use ibc_dmp::rl::config::{HyperChange, Preset};
use ibc_dmp::rl::policy::Policy;
use ibc_dmp::rl::policy::Shipped;
use ibc_dmp::rl::task::{self, fixed_scene};
use ibc_dmp::rl::train::EpisodeEvent;
use ibc_dmp::store::run::{RunDir, RunInfo, RunNote};
use ibc_dmp::store::session::Command;
use std::io::Write;
use std::path::Path;
use std::time::Duration;

/// How long the runtime may stay quiet before a wait gives up.
const PATIENCE: Duration = Duration::from_secs(120);

/// Long enough that a run is still training when a test stops or pauses it.
const LONG: usize = 100_000;

fn quick() -> Preset {
    Preset::shipped("quick").unwrap()
}

fn runtime(runs_root: &Path) -> Runtime {
    let app = App::new(fixed_scene(&quick().task), DEFAULT_PARALLEL);
    Runtime::new(app, runs_root.to_path_buf())
}

fn new_run(seed: u64, episodes: usize) -> RunSpec {
    RunSpec::New {
        preset: Box::new(quick()),
        agent: AgentKind::Ibc,
        seed,
        episodes,
        out: None,
    }
}

fn run(runtime: &Runtime, id: usize) -> &Run {
    runtime.app().run(id).expect("the run is in the core")
}

/// The run has ended, one way or another.
fn settled(app: &App, id: usize) -> bool {
    app.run(id).is_some_and(|r| {
        matches!(
            r.status,
            RunStatus::Finished | RunStatus::Stopped | RunStatus::Failed(_)
        )
    })
}

fn wait_finished(runtime: &mut Runtime, id: usize) {
    wait_until(runtime, PATIENCE, |app| settled(app, id))
        .expect("the run ends before the runtime goes quiet");
    let r = run(runtime, id);
    assert_eq!(r.status, RunStatus::Finished, "{:?}", r.message);
}

fn episodes(events: &[EpisodeEvent]) -> Vec<usize> {
    events.iter().map(|e| e.episode).collect()
}

fn log(dir: &Path) -> Vec<EpisodeEvent> {
    std::fs::read_to_string(dir.join("events.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn append(path: &Path, text: &str) {
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .unwrap();
    file.write_all(text.as_bytes()).unwrap();
}

fn event(episode: usize) -> EpisodeEvent {
    EpisodeEvent {
        episode,
        l_ar: -1.0 / episode as f64,
        total_reward: -10.0,
        final_error: 0.01,
        collided: false,
        steps: 250,
        critic_loss: Some(0.5),
        actor_loss: None,
        bc_loss: None,
        mean_q: Some(-3.0),
        updates: 10,
        replay_size: 1000,
        demo_size: 500,
        replay_demo_share: 0.5,
        updates_per_s: 2000.0,
        total_steps: 250 * episode,
        warning: None,
    }
}

fn line(event: &impl serde::Serialize) -> String {
    serde_json::to_string(event).unwrap() + "\n"
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn a_new_run_trains_to_its_target_in_a_directory_of_its_own() {
    let root = tempfile::tempdir().unwrap();
    let mut runtime = runtime(root.path());
    runtime.dispatch(Msg::StartRuns(vec![new_run(1, 3)]));
    wait_finished(&mut runtime, 0);

    let dir = root.path().join("ibc-s1");
    let r = run(&runtime, 0);
    assert_eq!(r.dir.as_deref(), Some(dir.as_path()));
    assert_eq!(r.name(), "ibc-s1");
    assert_eq!((r.agent, r.seed, r.target), (AgentKind::Ibc, 1, 3));
    assert_eq!(r.preset_name, "quick");
    assert_eq!(episodes(&r.events), [1, 2, 3]);
    // One log line per episode, the same events the core shows.
    assert_eq!(log(&dir), r.events);
    assert!(dir.join("checkpoint.bin").is_file());
    assert_eq!(Policy::load(&dir.join("policy.json")).unwrap().episode, 3);

    // The same agent and seed again: the next free name.
    runtime.dispatch(Msg::StartRuns(vec![new_run(1, 3)]));
    wait_finished(&mut runtime, 1);
    assert_eq!(
        run(&runtime, 1).dir.as_deref(),
        Some(root.path().join("ibc-s1-2").as_path())
    );
    assert_eq!(log(&root.path().join("ibc-s1-2")).len(), 3);
}

#[test]
fn a_run_pauses_and_resumes_on_command() {
    let root = tempfile::tempdir().unwrap();
    let mut runtime = runtime(root.path());
    runtime.dispatch(Msg::StartRuns(vec![new_run(2, LONG)]));
    wait_until(&mut runtime, PATIENCE, |app| {
        app.run(0).is_some_and(|r| r.episode() >= 1)
    })
    .expect("the run trains a first episode");

    runtime.dispatch(Msg::Control {
        run: 0,
        command: Command::Pause,
    });
    wait_until(&mut runtime, PATIENCE, |app| {
        app.run(0).unwrap().status == RunStatus::Paused
    })
    .expect("the run reports that it paused");
    let paused_at = run(&runtime, 0).episode();
    // A paused run still holds its slot and takes commands.
    assert!(run(&runtime, 0).status.is_active());

    runtime.dispatch(Msg::Control {
        run: 0,
        command: Command::Resume,
    });
    wait_until(&mut runtime, PATIENCE, |app| {
        let r = app.run(0).unwrap();
        r.status == RunStatus::Running && r.episode() > paused_at
    })
    .expect("the run resumes and trains on");
    // The curve goes on without a gap.
    let r = run(&runtime, 0);
    assert_eq!(episodes(&r.events), (1..=r.episode()).collect::<Vec<_>>());

    runtime.dispatch(Msg::StopAll);
    wait_until(&mut runtime, PATIENCE, |app| settled(app, 0)).expect("the run stops");
    assert_eq!(run(&runtime, 0).status, RunStatus::Stopped);
    runtime.shutdown();
}

#[test]
fn a_run_stopped_at_shutdown_resumes_from_its_checkpoint_to_the_target() {
    let root = tempfile::tempdir().unwrap();
    let dir = root.path().join("ibc-s3");
    let before = {
        let mut runtime = runtime(root.path());
        runtime.dispatch(Msg::StartRuns(vec![new_run(3, LONG)]));
        wait_until(&mut runtime, PATIENCE, |app| {
            app.run(0).is_some_and(|r| r.episode() >= 2)
        })
        .expect("the run trains two episodes");
        runtime.dispatch(Msg::StopAll);
        runtime.shutdown();
        log(&dir)
    };
    // The checkpoint holds every episode the log does.
    let stopped_at = Policy::load(&dir.join("policy.json")).unwrap().episode;
    assert!(stopped_at >= 2, "stopped at episode {stopped_at}");
    assert_eq!(episodes(&before), (1..=stopped_at).collect::<Vec<_>>());

    // A new process continues it, to two more episodes.
    let target = stopped_at + 2;
    let mut runtime = runtime(root.path());
    runtime.dispatch(Msg::StartRuns(vec![RunSpec::Resume {
        dir: dir.clone(),
        episodes: Some(target),
    }]));
    wait_finished(&mut runtime, 0);
    let r = run(&runtime, 0);
    assert_eq!(r.name(), "ibc-s3");
    assert_eq!((r.agent, r.seed, r.target), (AgentKind::Ibc, 3, target));
    assert_eq!(r.preset_name, "quick");
    assert_eq!(episodes(&r.events), (1..=target).collect::<Vec<_>>());
    // The history is the first run's; the curve continues after it.
    assert_eq!(r.events[..stopped_at], before[..]);
    assert_eq!(log(&dir), r.events);
    let info: RunInfo =
        serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).unwrap()).unwrap();
    assert_eq!(info.episodes, target);
}

#[test]

fn stop_all_stops_a_run_that_is_still_starting() {
    let root = tempfile::tempdir().unwrap();
    let mut runtime = runtime(root.path());
    // Few episodes, so that the test ends even when the stop is lost.
    runtime.dispatch(Msg::StartRuns(vec![new_run(4, 5)]));
    assert_eq!(run(&runtime, 0).status, RunStatus::Starting);
    runtime.dispatch(Msg::StopAll);
    wait_until(&mut runtime, PATIENCE, |app| settled(app, 0)).expect("the run ends");
    assert_eq!(run(&runtime, 0).status, RunStatus::Stopped);
}

#[test]
fn a_resume_of_a_directory_without_a_run_fails_naming_it() {
    let root = tempfile::tempdir().unwrap();
    let mut runtime = runtime(root.path());
    let missing = root.path().join("no-such-run");
    runtime.dispatch(Msg::StartRuns(vec![RunSpec::Resume {
        dir: missing.clone(),
        episodes: None,
    }]));
    wait_until(&mut runtime, PATIENCE, |app| settled(app, 0)).expect("the run fails");
    let r = run(&runtime, 0);
    let RunStatus::Failed(message) = &r.status else {
        panic!("{:?}", r.status)
    };
    assert!(
        message.contains(&missing.display().to_string()),
        "{message}"
    );
    let texts: Vec<&String> = runtime.app().notices.iter().map(|n| &n.text).collect();
    assert_eq!(texts, [message]);
}

#[test]
fn a_followed_directory_shows_what_its_writer_appends() {
    let root = tempfile::tempdir().unwrap();
    let mut runtime = runtime(root.path());
    let study = root.path().join("study");
    let dir = study.join("runs/ddpg-s4");
    std::fs::create_dir_all(&dir).unwrap();
    let info = RunInfo {
        agent: AgentKind::Ddpg,
        seed: 4,
        episodes: 30,
    };
    RunDir::write_info(&dir, &info).unwrap();
    std::fs::write(dir.join("preset.toml"), quick().to_toml()).unwrap();

    runtime.dispatch(Msg::Follow(vec![study.clone()]));
    wait_until(&mut runtime, PATIENCE, |app| !app.runs.is_empty())
        .expect("the study's run is opened");
    let r = run(&runtime, 0);
    assert_eq!(r.status, RunStatus::Following);
    assert_eq!(r.dir.as_deref(), Some(dir.as_path()));
    assert_eq!((r.agent, r.seed, r.target), (AgentKind::Ddpg, 4, 30));
    assert_eq!(r.preset_name, "quick");
    assert!(r.events.is_empty());
    // No log yet: nothing to read.
    assert!(!runtime.poll_followers());

    let events = dir.join("events.jsonl");
    append(&events, &(line(&event(1)) + &line(&event(2))));
    assert!(runtime.poll_followers());
    assert_eq!(run(&runtime, 0).events, [event(1), event(2)]);

    // A note, and an episode line half written.
    let change = HyperChange {
        lambda_bc: Some(0.5),
        ..Default::default()
    };
    let note = RunNote::HyperChanged {
        episode: 2,
        change: change.clone(),
    };
    let third = line(&event(3));
    let (head, tail) = third.split_at(30);
    append(&events, &(line(&note) + head));
    assert!(runtime.poll_followers());
    let r = run(&runtime, 0);
    assert_eq!(r.events.len(), 2);
    assert_eq!(r.changes, [(2, change)]);
    append(&events, tail);
    assert!(runtime.poll_followers());
    assert_eq!(run(&runtime, 0).events, [event(1), event(2), event(3)]);
    assert!(!runtime.poll_followers());

    // Followed again, directly, with a path holding no run: still one run, and a
    // notice naming the path (both come back together).
    let empty = root.path().join("empty");
    runtime.dispatch(Msg::Follow(vec![dir.clone(), empty.clone()]));
    wait_until(&mut runtime, PATIENCE, |app| !app.notices.is_empty()).expect("a notice");
    assert_eq!(runtime.app().runs.len(), 1);
    let notice = &runtime.app().notices.last().unwrap().text;
    assert!(notice.contains(&empty.display().to_string()), "{notice}");
}

#[test]
fn an_evaluation_of_the_shipped_policy_reports_every_episode() {
    let root = tempfile::tempdir().unwrap();
    let mut runtime = runtime(root.path());
    runtime.dispatch(Msg::Eval(EvalMsg::Start {
        policy: PolicyChoice::Shipped(Shipped::Paper),
        episodes: 5,
        seed: 1,
    }));
    wait_until(&mut runtime, PATIENCE, |app| {
        !matches!(app.evals[0].status, EvalStatus::Running { .. })
    })
    .expect("the evaluation ends");
    let job = &runtime.app().evals[0];
    assert_eq!(job.agent, Some(AgentKind::Ibc));
    let EvalStatus::Done(report) = &job.status else {
        panic!("{:?}", job.status)
    };
    assert_eq!(report.episodes, 5);
    assert_eq!(report.l_ar.len(), 5);
    assert!(
        report.l_ar.iter().all(|v| v.is_finite()),
        "{:?}",
        report.l_ar
    );
}

#[test]
fn a_probe_of_the_shipped_policy_ends_near_its_goal() {
    let root = tempfile::tempdir().unwrap();
    let mut runtime = runtime(root.path());
    let task = quick().task;
    let goal = [0.3, 0.36, 0.08];
    runtime.dispatch(Msg::Probe(ProbeMsg::Set {
        goal,
        obstacle: task.fixed_obstacle,
    }));
    // A rollout is quick: it is done by the time the message is handled.
    let probe = &runtime.app().probe;
    assert_eq!(probe.error, None);
    let result = probe.result.as_ref().expect("the probe rolled out");
    assert_eq!(result.revision, probe.revision);
    assert_eq!(result.label, "the shipped IBC-DMP policy");
    assert_eq!(result.episode.scene.goal, goal);
    let end = *result.episode.positions.last().unwrap();
    assert!(
        distance(end, goal) < 0.01,
        "ends at {end:?}, {} m from {goal:?}",
        distance(end, goal)
    );
    assert!(!result.episode.collided);
}

#[test]
fn a_finished_run_is_probed_and_evaluated_with_its_own_policy() {
    let root = tempfile::tempdir().unwrap();
    let mut runtime = runtime(root.path());
    runtime.dispatch(Msg::StartRuns(vec![new_run(5, 3)]));
    wait_finished(&mut runtime, 0);

    runtime.dispatch(Msg::Probe(ProbeMsg::Policy(PolicyChoice::Run(0))));
    let probe = &runtime.app().probe;
    assert_eq!(probe.error, None);
    let result = probe.result.as_ref().expect("the probe rolled out");
    assert_eq!(result.label, "ibc-s5 at episode 3");
    // The run's last policy, as its directory holds it too.
    let policy = Policy::load(&root.path().join("ibc-s5/policy.json")).unwrap();
    let scene = task::Scene {
        start: policy.preset.task.start,
        goal: probe.goal,
        obstacle: probe.obstacle,
    };
    assert_eq!(
        result.episode,
        task::rollout(&policy.preset, scene, policy.controller())
    );

    runtime.dispatch(Msg::Eval(EvalMsg::Start {
        policy: PolicyChoice::Run(0),
        episodes: 2,
        seed: 1,
    }));
    wait_until(&mut runtime, PATIENCE, |app| {
        !matches!(app.evals[0].status, EvalStatus::Running { .. })
    })
    .expect("the evaluation ends");
    let job = &runtime.app().evals[0];
    assert_eq!(job.label, "ibc-s5 at episode 3");
    assert_eq!(job.agent, Some(AgentKind::Ibc));
    assert!(
        matches!(&job.status, EvalStatus::Done(r) if r.l_ar.len() == 2),
        "{:?}",
        job.status
    );
}
