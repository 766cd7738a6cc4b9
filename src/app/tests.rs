//! Tests of the core: messages in, state and effects out.
use super::*;
use crate::rl::policy::Policy;
use crate::rl::task::{self, fixed_scene, Episode};

/// The effects of a refused request: its refusal alone.
fn refused(effects: &[Effect]) -> bool {
    matches!(effects, [Effect::Refuse(_)])
}

fn quick() -> Preset {
    Preset::shipped("quick").unwrap()
}

fn app() -> App {
    App::new(fixed_scene(&quick().task), DEFAULT_PARALLEL)
}

fn new_run(seed: u64) -> RunSpec {
    RunSpec::New {
        preset: Box::new(quick()),
        agent: AgentKind::Ibc,
        seed,
        episodes: 10,
        out: None,
    }
}

fn event(episode: usize, l_ar: f64) -> EpisodeEvent {
    EpisodeEvent {
        episode,
        l_ar,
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

fn statuses(app: &App) -> Vec<RunStatus> {
    app.runs.iter().map(|r| r.status.clone()).collect()
}

/// What the runtime reports once a run's session is up.
fn started(app: &mut App, run: RunId) -> Vec<Effect> {
    let seed = app.run(run).unwrap().seed;
    app.update(Msg::RunStarted {
        run,
        dir: PathBuf::from(format!("runs/ibc-s{seed}")),
        agent: AgentKind::Ibc,
        seed,
        preset: Box::new(quick()),
        target: 10,
        history: Vec::new(),
    })
}

fn run_event(app: &mut App, run: RunId, event: Event) -> Vec<Effect> {
    app.update(Msg::RunEvent { run, event })
}

fn episode_at(app: &mut App, run: RunId, clock: f64, episode: usize) {
    app.update(Msg::Tick { clock });
    run_event(app, run, Event::Episode(event(episode, -1.0)));
}

/// A core with one run in each of `Starting`/`Running` (the two slots) and a third queued.
fn three_runs() -> App {
    let mut app = app();
    app.update(Msg::StartRuns(vec![new_run(1), new_run(2), new_run(3)]));
    started(&mut app, 0);
    started(&mut app, 1);
    app
}

fn followed(app: &mut App, dir: &str) -> Vec<Effect> {
    app.update(Msg::Followed {
        dir: PathBuf::from(dir),
        agent: AgentKind::Ddpg,
        seed: 4,
        preset_name: "quick".into(),
        target: 30,
    })
}

fn shipped_episode() -> Episode {
    let preset = quick();
    task::rollout(
        &preset,
        fixed_scene(&preset.task),
        Policy::shipped().controller(),
    )
}

fn probe_result(revision: u64, label: &str) -> ProbeResult {
    let episode = shipped_episode();
    ProbeResult {
        revision,
        label: label.into(),
        metrics: crate::rl::paths::PathMetrics::of_episode(&episode, 0.02),
        episode,
    }
}

fn assert_close(got: &[(f64, f64)], want: &[(f64, f64)]) {
    assert_eq!(got.len(), want.len(), "{got:?} vs {want:?}");
    for (g, w) in got.iter().zip(want) {
        assert!(
            (g.0 - w.0).abs() < 1e-12 && (g.1 - w.1).abs() < 1e-12,
            "{got:?} vs {want:?}"
        );
    }
}

// --- Queueing ---

/// The notices' texts, oldest first.
fn texts(app: &App) -> Vec<&str> {
    app.notices.iter().map(|n| n.text.as_str()).collect()
}

#[test]
fn three_runs_fill_the_two_slots_and_the_third_waits() {
    let mut app = app();
    assert_eq!(app.max_parallel, 2);
    let effects = app.update(Msg::StartRuns(vec![new_run(1), new_run(2), new_run(3)]));
    assert_eq!(
        effects,
        vec![
            Effect::StartRun {
                run: 0,
                spec: new_run(1)
            },
            Effect::StartRun {
                run: 1,
                spec: new_run(2)
            },
        ]
    );
    assert_eq!(
        statuses(&app),
        [RunStatus::Starting, RunStatus::Starting, RunStatus::Queued]
    );
    assert!(started(&mut app, 0).is_empty());
    assert_eq!(app.run(0).unwrap().status, RunStatus::Running);
    assert_eq!(app.run(0).unwrap().name(), "ibc-s1");
    // An episode of a running run starts nothing.
    assert!(run_event(&mut app, 0, Event::Episode(event(1, -1.0))).is_empty());

    let effects = run_event(&mut app, 0, Event::Finished { episode: 10 });
    assert_eq!(
        effects,
        vec![Effect::StartRun {
            run: 2,
            spec: new_run(3)
        }]
    );
    assert_eq!(
        statuses(&app),
        [
            RunStatus::Finished,
            RunStatus::Starting,
            RunStatus::Starting
        ]
    );
    // Nothing is left to start.
    assert!(run_event(&mut app, 1, Event::Finished { episode: 10 }).is_empty());
}

#[test]
fn a_run_that_did_not_start_frees_its_slot() {
    let mut app = app();
    app.update(Msg::StartRuns(vec![new_run(1), new_run(2), new_run(3)]));
    let effects = app.update(Msg::RunNotStarted {
        run: 0,
        message: "runs/ibc-s1: permission denied".into(),
    });
    assert_eq!(
        effects,
        vec![Effect::StartRun {
            run: 2,
            spec: new_run(3)
        }]
    );
    let r = app.run(0).unwrap();
    assert_eq!(
        r.status,
        RunStatus::Failed("runs/ibc-s1: permission denied".into())
    );
    assert_eq!(r.message.as_deref(), Some("runs/ibc-s1: permission denied"));
    assert_eq!(texts(&app), ["runs/ibc-s1: permission denied"]);
}

#[test]
fn stopped_and_failed_runs_free_their_slots_too() {
    let mut app = app();
    app.update(Msg::StartRuns((1..=4).map(new_run).collect()));
    started(&mut app, 0);
    started(&mut app, 1);
    assert_eq!(
        run_event(&mut app, 0, Event::Stopped { episode: 3 }),
        vec![Effect::StartRun {
            run: 2,
            spec: new_run(3)
        }]
    );
    let failed = Event::Failed {
        episode: 4,
        message: "diverged".into(),
    };
    assert_eq!(
        run_event(&mut app, 1, failed),
        vec![Effect::StartRun {
            run: 3,
            spec: new_run(4)
        }]
    );
}

#[test]
fn a_paused_run_keeps_its_slot() {
    let mut app = three_runs();
    assert!(run_event(&mut app, 0, Event::Paused { episode: 2 }).is_empty());
    assert_eq!(app.run(0).unwrap().status, RunStatus::Paused);
    assert_eq!(app.run(2).unwrap().status, RunStatus::Queued);
    assert!(run_event(&mut app, 0, Event::Resumed { episode: 2 }).is_empty());
    assert_eq!(app.run(0).unwrap().status, RunStatus::Running);
}

#[test]
fn followed_runs_take_no_slot() {
    let mut app = app();
    assert!(followed(&mut app, "elsewhere/ddpg-s4").is_empty());
    let effects = app.update(Msg::StartRuns(vec![new_run(1), new_run(2)]));
    assert_eq!(effects.len(), 2, "{effects:?}");
}

#[test]
fn a_resumed_run_is_known_once_it_starts() {
    let mut app = app();
    let spec = RunSpec::Resume {
        dir: PathBuf::from("runs/ebc-s7"),
        episodes: Some(40),
    };
    let effects = app.update(Msg::StartRuns(vec![spec.clone()]));
    assert_eq!(effects, vec![Effect::StartRun { run: 0, spec }]);
    assert_eq!(app.run(0).unwrap().name(), "ebc-s7");
    assert_eq!(app.run(0).unwrap().target, 40);
    let history = vec![event(1, -3.0), event(2, -2.0)];
    app.update(Msg::RunStarted {
        run: 0,
        dir: PathBuf::from("runs/ebc-s7"),
        agent: AgentKind::Ebc,
        seed: 7,
        preset: Box::new(quick()),
        target: 40,
        history: history.clone(),
    });
    let r = app.run(0).unwrap();
    assert_eq!(
        (r.agent, r.seed, r.preset_name.as_str()),
        (AgentKind::Ebc, 7, "quick")
    );
    assert_eq!(r.events, history);
    assert_eq!(r.episode(), 2);
    assert_eq!(r.status, RunStatus::Running);
}

// --- Commands ---

#[test]
fn a_command_to_an_active_run_is_sent() {
    let mut app = three_runs();
    for command in [
        Command::Pause,
        Command::Resume,
        Command::Save,
        Command::Stop,
    ] {
        assert_eq!(
            app.update(Msg::Control {
                run: 1,
                command: command.clone()
            }),
            vec![Effect::Send { run: 1, command }]
        );
    }
    run_event(&mut app, 1, Event::Paused { episode: 1 });
    assert_eq!(
        app.update(Msg::Control {
            run: 1,
            command: Command::Resume
        }),
        vec![Effect::Send {
            run: 1,
            command: Command::Resume
        }]
    );
    assert!(app.notices.is_empty());
    // A starting run will hold a session: its commands go to the runtime too.
    let mut app = self::app();
    app.update(Msg::StartRuns(vec![new_run(1)]));
    assert_eq!(
        app.update(Msg::Control {
            run: 0,
            command: Command::Save
        }),
        vec![Effect::Send {
            run: 0,
            command: Command::Save
        }]
    );
    assert!(app.notices.is_empty());
}

#[test]
fn a_command_to_a_finished_run_is_refused_with_a_notice() {
    let mut app = three_runs();
    run_event(&mut app, 0, Event::Finished { episode: 10 });
    let effects = app.update(Msg::Control {
        run: 0,
        command: Command::Pause,
    });
    assert!(refused(&effects), "{effects:?}");
    let message = app.run(0).unwrap().message.clone().unwrap();
    assert!(
        message.contains("ibc-s1") && message.contains("finished"),
        "{message}"
    );
    assert_eq!(texts(&app), [message]);
}

#[test]
fn a_command_to_a_followed_run_is_refused_with_a_notice() {
    let mut app = app();
    followed(&mut app, "elsewhere/ddpg-s4");
    let effects = app.update(Msg::Control {
        run: 0,
        command: Command::Stop,
    });
    assert!(refused(&effects), "{effects:?}");
    let message = app.run(0).unwrap().message.clone().unwrap();
    assert!(
        message.contains("ddpg-s4") && message.contains("following"),
        "{message}"
    );
    assert_eq!(app.notices.len(), 1);
    // An unknown run is nothing to do.
    assert!(app
        .update(Msg::Control {
            run: 9,
            command: Command::Stop
        })
        .is_empty());
}

#[test]
fn stopping_a_queued_run_needs_no_effect_and_it_never_starts() {
    let mut app = three_runs();
    let effects = app.update(Msg::Control {
        run: 2,
        command: Command::Stop,
    });
    assert!(effects.is_empty(), "{effects:?}");
    assert_eq!(app.run(2).unwrap().status, RunStatus::Stopped);
    assert!(run_event(&mut app, 0, Event::Finished { episode: 10 }).is_empty());
    assert_eq!(app.run(2).unwrap().status, RunStatus::Stopped);
}

#[test]
fn a_queued_run_takes_no_other_command() {
    let mut app = three_runs();
    let effects = app.update(Msg::Control {
        run: 2,
        command: Command::Pause,
    });
    assert!(refused(&effects), "{effects:?}");
    assert_eq!(app.run(2).unwrap().status, RunStatus::Queued);
    assert!(app.notices[0].text.contains("queued"), "{:?}", app.notices);
}

#[test]
fn stop_all_stops_the_active_runs_and_drops_the_queued() {
    let mut app = app();
    followed(&mut app, "elsewhere/ddpg-s4");
    app.update(Msg::StartRuns(vec![new_run(1), new_run(2), new_run(3)]));
    // Run 1 running, run 2 still starting, run 3 queued.
    started(&mut app, 1);
    run_event(&mut app, 1, Event::Paused { episode: 1 });
    let effects = app.update(Msg::StopAll);
    assert_eq!(
        effects,
        vec![
            Effect::Send {
                run: 1,
                command: Command::Stop
            },
            Effect::Send {
                run: 2,
                command: Command::Stop
            },
        ]
    );
    assert_eq!(
        statuses(&app),
        [
            RunStatus::Following,
            RunStatus::Paused,
            RunStatus::Starting,
            RunStatus::Stopped
        ]
    );
    // The slots that free up start nothing.
    assert!(run_event(&mut app, 1, Event::Stopped { episode: 1 }).is_empty());
    let r = app.run(1).unwrap();
    assert_eq!(r.status, RunStatus::Stopped);
    assert!(r.message.as_ref().unwrap().contains("episode 1"), "{r:?}");
}

// --- Training events ---

#[test]
fn episodes_build_the_curve_and_its_moving_average() {
    let mut app = three_runs();
    for k in 1..=12 {
        run_event(&mut app, 0, Event::Episode(event(k, -(k as f64))));
    }
    let r = app.run(0).unwrap();
    assert_eq!(r.episode(), 12);
    let curve: Vec<f64> = r.events.iter().map(|e| e.l_ar).collect();
    assert_eq!(curve, (1..=12).map(|k| -(k as f64)).collect::<Vec<_>>());
    // Until the window is full, the mean of all so far: -(1 + ... + k) / k = -(k + 1) / 2;
    // then of the last ten: -(2 + ... + 11) / 10 = -6.5 and -(3 + ... + 12) / 10 = -7.5.
    let mut want: Vec<(f64, f64)> = (1..=10)
        .map(|k| (k as f64, -(k as f64 + 1.0) / 2.0))
        .collect();
    want.extend([(11.0, -6.5), (12.0, -7.5)]);
    assert_close(&r.moving_average(10), &want);
    assert_close(
        &r.moving_average(1),
        &(1..=12)
            .map(|k| (k as f64, -(k as f64)))
            .collect::<Vec<_>>(),
    );
    assert!(app.run(1).unwrap().moving_average(10).is_empty());
}

#[test]
fn the_rate_and_the_eta_come_from_the_clock_at_each_episode() {
    let mut app = three_runs();
    let rate = |app: &App| app.run(0).unwrap().episodes_per_s();
    assert_eq!(rate(&app), None);
    episode_at(&mut app, 0, 1.0, 1);
    // One arrival is no rate yet.
    assert_eq!(rate(&app), None);
    assert_eq!(app.run(0).unwrap().eta_s(), None);
    episode_at(&mut app, 0, 1.5, 2);
    episode_at(&mut app, 0, 2.0, 3);
    // Two episodes in one second; seven left of ten.
    assert_eq!(rate(&app), Some(2.0));
    assert_eq!(app.run(0).unwrap().eta_s(), Some(3.5));
    // The other run's clock is its own.
    assert_eq!(app.run(1).unwrap().episodes_per_s(), None);

    run_event(&mut app, 0, Event::Finished { episode: 3 });
    assert_eq!(rate(&app), None);
    assert_eq!(app.run(0).unwrap().eta_s(), None);
}

#[test]
fn the_rate_is_over_the_last_twenty_episodes() {
    let mut app = three_runs();
    // Five slow episodes (10 s apart), then twenty at one a second.
    for k in 1..=5 {
        episode_at(&mut app, 0, 10.0 * k as f64, k);
    }
    for k in 6..=25 {
        episode_at(&mut app, 0, 50.0 + (k - 5) as f64, k);
    }
    let r = app.run(0).unwrap();
    assert_eq!(r.episodes_per_s(), Some(1.0));
    // The target is 10: none left.
    assert_eq!(r.eta_s(), Some(0.0));
}

#[test]
fn a_hyperparameter_change_is_recorded_with_its_episode() {
    let mut app = three_runs();
    let change = HyperChange {
        lambda_bc: Some(0.5),
        actor_lr: Some(1e-4),
        ..Default::default()
    };
    let effects = run_event(
        &mut app,
        0,
        Event::HyperChanged {
            episode: 3,
            change: change.clone(),
        },
    );
    assert!(effects.is_empty());
    let r = app.run(0).unwrap();
    assert_eq!(r.changes, vec![(3, change.clone())]);
    assert_eq!(r.preset, Some(quick().with_change(&change).unwrap()));
    assert_eq!(
        r.message.as_deref(),
        Some("changed after episode 3: lambda_bc 0.5, actor_lr 0.0001")
    );
}

#[test]
fn a_failed_run_keeps_its_message() {
    let mut app = three_runs();
    run_event(
        &mut app,
        0,
        Event::Failed {
            episode: 4,
            message: "critic loss is NaN".into(),
        },
    );
    let r = app.run(0).unwrap();
    assert_eq!(r.status, RunStatus::Failed("critic loss is NaN".into()));
    assert_eq!(r.status.label(), "failed");
    assert!(!r.status.is_active());
    assert_eq!(
        r.message.as_deref(),
        Some("failed in episode 4: critic loss is NaN")
    );
    assert_eq!(texts(&app), ["ibc-s1: critic loss is NaN"]);
}

#[test]
fn saved_and_rejected_are_shown_beside_the_run() {
    let mut app = three_runs();
    run_event(&mut app, 0, Event::Saved { episode: 5 });
    assert_eq!(
        app.run(0).unwrap().message.as_deref(),
        Some("checkpoint saved at episode 5")
    );
    run_event(
        &mut app,
        0,
        Event::Rejected {
            message: "lambda_bc: expected >= 0, got -1".into(),
        },
    );
    assert_eq!(
        app.run(0).unwrap().message.as_deref(),
        Some("lambda_bc: expected >= 0, got -1")
    );
    // Both reach the message area: the save as done, the rejection as an error.
    assert_eq!(
        texts(&app),
        [
            "ibc-s1: checkpoint saved at episode 5",
            "ibc-s1: lambda_bc: expected >= 0, got -1"
        ]
    );
    assert_eq!(
        app.notices.iter().map(|n| n.kind).collect::<Vec<_>>(),
        [Kind::Success, Kind::Refusal]
    );
    assert_eq!(app.run(0).unwrap().status, RunStatus::Running);
}

#[test]
fn events_of_an_unknown_run_change_nothing() {
    let mut app = three_runs();
    let before = app.clone();
    assert!(run_event(&mut app, 9, Event::Finished { episode: 1 }).is_empty());
    assert_eq!(app, before);
}

#[test]
fn notices_keep_the_newest_twenty() {
    let mut app = app();
    for k in 0..25 {
        app.update(Msg::Notice(Said::error(format!("notice {k}"))));
    }
    assert_eq!(app.notices.len(), 20);
    assert_eq!(app.notices.first().unwrap().text, "notice 5");
    assert_eq!(app.notices.last().unwrap().text, "notice 24");
}

// --- Followed runs ---

#[test]
fn a_followed_run_grows_with_its_log_and_starts_again_on_a_reset() {
    let mut app = app();
    assert_eq!(
        app.update(Msg::Follow(vec![PathBuf::from("study")])),
        vec![Effect::Follow(vec![PathBuf::from("study")])]
    );
    followed(&mut app, "study/runs/ddpg-s4");
    let r = app.run(0).unwrap();
    assert_eq!(r.status, RunStatus::Following);
    assert!(!r.is_live());
    assert_eq!((r.agent, r.seed, r.target), (AgentKind::Ddpg, 4, 30));
    assert_eq!(r.name(), "ddpg-s4");

    let dir = PathBuf::from("study/runs/ddpg-s4");
    let log = |reset, events, notes| Msg::FollowedLog {
        dir: dir.clone(),
        reset,
        events,
        notes,
    };
    let change = HyperChange {
        critic_lr: Some(1e-4),
        ..Default::default()
    };
    let note = RunNote::HyperChanged {
        episode: 2,
        change: change.clone(),
    };
    app.update(Msg::Tick { clock: 1.0 });
    app.update(log(false, vec![event(1, -3.0), event(2, -2.0)], vec![note]));
    app.update(Msg::Tick { clock: 2.0 });
    app.update(log(false, vec![event(3, -1.0)], vec![]));
    let r = app.run(0).unwrap();
    assert_eq!(
        r.events,
        vec![event(1, -3.0), event(2, -2.0), event(3, -1.0)]
    );
    assert_eq!(r.changes, vec![(2, change)]);
    // Arrivals at 1, 1 and 2 s: two episodes in one second.
    assert_eq!(r.episodes_per_s(), Some(2.0));

    app.update(log(true, vec![event(1, -4.0)], vec![]));
    let r = app.run(0).unwrap();
    assert_eq!(r.events, vec![event(1, -4.0)]);
    assert!(r.changes.is_empty());
    assert_eq!(r.episodes_per_s(), None);
}

#[test]
fn a_directory_followed_twice_is_one_run() {
    let mut app = app();
    followed(&mut app, "study/runs/ddpg-s4");
    assert!(followed(&mut app, "study/runs/ddpg-s4").is_empty());
    assert_eq!(app.runs.len(), 1);
    // A log of a directory no one follows is dropped.
    let before = app.clone();
    app.update(Msg::FollowedLog {
        dir: PathBuf::from("elsewhere"),
        reset: false,
        events: vec![event(1, -1.0)],
        notes: vec![],
    });
    assert_eq!(app, before);
}

#[test]
fn a_followed_log_does_not_reach_a_live_run_of_the_same_directory() {
    let mut app = three_runs();
    app.update(Msg::FollowedLog {
        dir: PathBuf::from("runs/ibc-s1"),
        reset: false,
        events: vec![event(1, -1.0)],
        notes: vec![],
    });
    assert!(app.run(0).unwrap().events.is_empty());
    // Nor is a live run's directory followed as a second run.
    followed(&mut app, "runs/ibc-s1");
    assert_eq!(app.runs.len(), 3);
}

// --- Evaluations ---

fn evaluate(app: &mut App, policy: PolicyChoice) -> Vec<Effect> {
    app.update(Msg::Eval(EvalMsg::Start {
        policy,
        episodes: 5,
        seed: 11,
    }))
}

#[test]
fn evaluating_the_shipped_policy_creates_a_job() {
    let mut app = app();
    let effects = evaluate(&mut app, PolicyChoice::Shipped(Shipped::Paper));
    assert_eq!(
        effects,
        vec![Effect::Evaluate {
            job: 0,
            policy: PolicySource::Shipped(Shipped::Paper),
            episodes: 5,
            seed: 11
        }]
    );
    assert_eq!(
        app.evals,
        vec![EvalJob {
            id: 0,
            label: "shipped IBC-DMP policy".into(),
            agent: Some(AgentKind::Ibc),
            status: EvalStatus::Running { done: 0, total: 5 },
        }]
    );
    // Each evaluation is a job of its own.
    let effects = evaluate(&mut app, PolicyChoice::Shipped(Shipped::Paper));
    assert!(matches!(effects[..], [Effect::Evaluate { job: 1, .. }]));
    assert_eq!(app.evals.len(), 2);
}

#[test]
fn evaluating_a_live_run_uses_its_live_policy() {
    let mut app = three_runs();
    run_event(&mut app, 0, Event::Episode(event(1, -1.0)));
    run_event(&mut app, 0, Event::Episode(event(2, -1.0)));
    let effects = evaluate(&mut app, PolicyChoice::Run(0));
    assert_eq!(
        effects,
        vec![Effect::Evaluate {
            job: 0,
            policy: PolicySource::Live(0),
            episodes: 5,
            seed: 11
        }]
    );
    assert_eq!(app.evals[0].label, "ibc-s1 at episode 2");
    assert_eq!(app.evals[0].agent, Some(AgentKind::Ibc));

    // A finished run still has its policy in this process.
    run_event(&mut app, 0, Event::Finished { episode: 2 });
    assert!(matches!(
        evaluate(&mut app, PolicyChoice::Run(0))[..],
        [Effect::Evaluate {
            policy: PolicySource::Live(0),
            ..
        }]
    ));
}

#[test]
fn evaluating_a_followed_run_reads_its_policy_file() {
    let mut app = app();
    followed(&mut app, "study/runs/ddpg-s4");
    let effects = evaluate(&mut app, PolicyChoice::Run(0));
    assert_eq!(
        effects,
        vec![Effect::Evaluate {
            job: 0,
            policy: PolicySource::File(PathBuf::from("study/runs/ddpg-s4/policy.json")),
            episodes: 5,
            seed: 11
        }]
    );
    assert_eq!(app.evals[0].label, "ddpg-s4 at episode 0");
    assert_eq!(app.evals[0].agent, Some(AgentKind::Ddpg));
}

#[test]

fn evaluating_a_run_without_a_policy_is_not_the_shipped_policy() {
    let mut app = three_runs();
    // Run 2 is queued: it has no policy anywhere yet.
    let effects = evaluate(&mut app, PolicyChoice::Run(2));
    assert!(
        !matches!(
            effects[..],
            [Effect::Evaluate {
                policy: PolicySource::Shipped(Shipped::Paper),
                ..
            }]
        ),
        "{effects:?} evaluates the shipped policy as {:?}",
        app.evals[0].label
    );
}

#[test]
fn an_evaluation_reports_progress_then_its_result_or_its_failure() {
    let mut app = app();
    evaluate(&mut app, PolicyChoice::Shipped(Shipped::Paper));
    evaluate(&mut app, PolicyChoice::Shipped(Shipped::Paper));
    app.update(Msg::Eval(EvalMsg::Progress {
        job: 0,
        done: 3,
        total: 5,
    }));
    assert_eq!(
        app.evals[0].status,
        EvalStatus::Running { done: 3, total: 5 }
    );
    assert_eq!(
        app.evals[1].status,
        EvalStatus::Running { done: 0, total: 5 }
    );
    app.update(Msg::Eval(EvalMsg::Agent {
        job: 0,
        agent: AgentKind::Demo,
    }));
    assert_eq!(app.evals[0].agent, Some(AgentKind::Demo));

    let preset = quick();
    let report =
        crate::rl::eval::evaluate_with_progress(&Policy::shipped(), &preset, 2, 1, &|_| {})
            .unwrap();
    app.update(Msg::Eval(EvalMsg::Done {
        job: 0,
        report: Box::new(report.clone()),
    }));
    assert_eq!(app.evals[0].status, EvalStatus::Done(Box::new(report)));

    app.update(Msg::Eval(EvalMsg::Failed {
        job: 1,
        message: "runs/x/policy.json: no such file".into(),
    }));
    assert_eq!(
        app.evals[1].status,
        EvalStatus::Failed("runs/x/policy.json: no such file".into())
    );
    assert_eq!(texts(&app), ["runs/x/policy.json: no such file"]);
    // Reports of unknown jobs are dropped.
    let before = app.clone();
    app.update(Msg::Eval(EvalMsg::Progress {
        job: 7,
        done: 1,
        total: 2,
    }));
    assert_eq!(app, before);
}

// --- The probe ---

/// The probe rollouts among effects (an outcome map may come with them).
fn probes(effects: Vec<Effect>) -> Vec<Effect> {
    effects
        .into_iter()
        .filter(|e| matches!(e, Effect::Probe { .. }))
        .collect()
}

fn maps(effects: &[Effect]) -> Vec<[f64; 3]> {
    effects
        .iter()
        .filter_map(|e| match e {
            Effect::Map { obstacle, .. } => Some(*obstacle),
            _ => None,
        })
        .collect()
}

fn map_done(app: &mut App, obstacle: [f64; 3]) -> Vec<Effect> {
    app.update(Msg::Probe(ProbeMsg::MapDone {
        result: Ok(crate::app::OutcomeMap {
            revision: app.probe.revision,
            label: "shipped".into(),
            obstacle,
            nx: 1,
            ny: 1,
            min: [0.0; 2],
            max: [1.0; 2],
            z: 0.1,
            l_ar: vec![-5.0],
            collided: vec![false],
            tests: vec![],
        }),
    }))
}

#[test]
fn one_outcome_map_at_a_time_and_then_the_latest_obstacle() {
    let mut app = app();
    let a = [0.15, 0.15, 0.16];
    let effects = app.update(Msg::Probe(ProbeMsg::Set {
        goal: [0.3, 0.3, 0.1],
        obstacle: a,
    }));
    assert_eq!(maps(&effects), [a], "the first probe asks for a map");
    // The goal alone does not change the map; while one is computed, nothing more is asked.
    let effects = app.update(Msg::Probe(ProbeMsg::Set {
        goal: [0.4, 0.3, 0.1],
        obstacle: a,
    }));
    assert!(maps(&effects).is_empty());
    let (b, c) = ([0.2, 0.1, 0.16], [0.25, 0.1, 0.16]);
    for o in [b, c] {
        let effects = app.update(Msg::Probe(ProbeMsg::Set {
            goal: [0.4, 0.3, 0.1],
            obstacle: o,
        }));
        assert!(maps(&effects).is_empty(), "busy: the map follows later");
        assert_eq!(probes(effects).len(), 1, "the path is rolled out at once");
    }
    // When the map of a is done, the next is for the obstacle as it is now (c), not b.
    assert_eq!(maps(&map_done(&mut app, a)), [c]);
    assert_eq!(app.probe.map.as_ref().unwrap().obstacle, a);
    assert!(
        maps(&map_done(&mut app, c)).is_empty(),
        "nothing changed since"
    );
    // A new policy means a new map for the same obstacle.
    let effects = app.update(Msg::Probe(ProbeMsg::Policy(PolicyChoice::File(
        "p.json".into(),
    ))));
    assert_eq!(maps(&effects), [c]);
    // A failed map is a notice, and frees the slot.
    app.update(Msg::Probe(ProbeMsg::MapDone {
        result: Err("broken".into()),
    }));
    assert!(app.notices.last().unwrap().text.contains("broken"));
    let effects = app.update(Msg::Probe(ProbeMsg::Set {
        goal: [0.4, 0.3, 0.1],
        obstacle: a,
    }));
    assert_eq!(maps(&effects), [a]);
}

#[test]
fn policies_are_named_for_the_views() {
    let mut app = three_runs();
    app.update(Msg::AddPolicyFile("trained/ibc-arm.json".into()));
    app.update(Msg::AddPolicyFile("trained/ibc-arm.json".into()));
    app.update(Msg::AddPolicyFile("runs/ibc-s7/policy.json".into()));
    let names: Vec<String> = app.policies().into_iter().map(|(n, _)| n).collect();
    assert_eq!(
        names[..5],
        ["shipped", "robot", "stack", "ibc-arm", "ibc-s7"]
    );
    assert_eq!(names.len(), 5 + app.runs.len());
    assert_eq!(
        app.policy_name(&PolicyChoice::Run(app.runs[0].id)),
        app.runs[0].name()
    );
    assert_eq!(
        app.policy_name(&PolicyChoice::Shipped(Shipped::Paper)),
        "shipped"
    );
    assert_eq!(
        app.policy_name(&PolicyChoice::Shipped(Shipped::Robot)),
        "robot"
    );
}

#[test]
fn the_probe_starts_on_the_fixed_goal_case() {
    let mut app = app();
    let task = quick().task;
    assert_eq!(app.probe.goal, task.fixed_goal);
    assert_eq!(app.probe.obstacle, task.fixed_obstacle);
    assert_eq!(app.probe.policy, PolicyChoice::Shipped(Shipped::Paper));
    assert_eq!(app.probe.revision, 0);
    assert_eq!(
        probes(
            app.update(Msg::Probe(ProbeMsg::Policy(PolicyChoice::Shipped(
                Shipped::Paper
            ))))
        ),
        [Effect::Probe {
            revision: 1,
            policy: PolicySource::Shipped(Shipped::Paper),
            goal: task.fixed_goal,
            obstacle: task.fixed_obstacle,
        }]
    );
}

#[test]
fn setting_the_probe_bumps_its_revision_and_rolls_it_out() {
    let mut app = app();
    let (goal, obstacle) = ([0.3, 0.3, 0.1], [0.15, 0.15, 0.16]);
    let effects = probes(app.update(Msg::Probe(ProbeMsg::Set { goal, obstacle })));
    assert_eq!(
        effects,
        vec![Effect::Probe {
            revision: 1,
            policy: PolicySource::Shipped(Shipped::Paper),
            goal,
            obstacle
        }]
    );
    assert_eq!((app.probe.goal, app.probe.obstacle), (goal, obstacle));
    assert_eq!(app.probe.revision, 1);
}

#[test]
fn a_probe_that_is_not_finite_is_rejected_without_an_effect() {
    let mut app = app();
    let before = app.probe.clone();
    for (goal, obstacle) in [
        ([f64::NAN, 0.3, 0.1], [0.15, 0.15, 0.16]),
        ([0.3, 0.3, 0.1], [0.15, f64::INFINITY, 0.16]),
    ] {
        let effects = app.update(Msg::Probe(ProbeMsg::Set { goal, obstacle }));
        assert!(refused(&effects), "{effects:?}");
        assert_eq!(
            (app.probe.goal, app.probe.obstacle, app.probe.revision),
            (before.goal, before.obstacle, 0)
        );
        assert!(
            app.probe.error.as_ref().unwrap().contains("finite"),
            "{:?}",
            app.probe.error
        );
    }
}

#[test]
fn a_nudge_moves_the_probe_by_whole_millimetres() {
    let mut app = app();
    // From the fixed goal (0.32, 0.34, 0.09): +10.4 mm, -0.6 mm, +0.5 mm.
    let effects = probes(app.update(Msg::Probe(ProbeMsg::Nudge {
        target: ProbeTarget::Goal,
        delta: [0.0104, -0.0006, 0.0005],
    })));
    assert_eq!(app.probe.goal, [0.33, 0.339, 0.091]);
    assert_eq!(app.probe.obstacle, quick().task.fixed_obstacle);
    assert_eq!(app.probe.revision, 1);
    assert_eq!(
        effects,
        [Effect::Probe {
            revision: 1,
            policy: PolicySource::Shipped(Shipped::Paper),
            goal: app.probe.goal,
            obstacle: app.probe.obstacle,
        }]
    );

    // Ten 1 mm steps stay on the grid.
    for _ in 0..10 {
        app.update(Msg::Probe(ProbeMsg::Nudge {
            target: ProbeTarget::Obstacle,
            delta: [0.001, 0.0, -0.001],
        }));
    }
    assert_eq!(app.probe.obstacle, [0.14, 0.14, 0.15]);
    assert_eq!(app.probe.goal, [0.33, 0.339, 0.091]);
    assert_eq!(app.probe.revision, 11);
}

#[test]

fn a_nudge_that_is_not_finite_is_rejected() {
    let mut app = app();
    let effects = app.update(Msg::Probe(ProbeMsg::Nudge {
        target: ProbeTarget::Goal,
        delta: [f64::NAN, 0.0, 0.0],
    }));
    assert!(
        app.probe.goal.iter().all(|v| v.is_finite()),
        "{:?}",
        app.probe.goal
    );
    assert!(refused(&effects), "{effects:?}");
}

#[test]
fn choosing_the_probe_policy_rolls_it_out_again() {
    let mut app = three_runs();
    let effects = probes(app.update(Msg::Probe(ProbeMsg::Policy(PolicyChoice::Run(1)))));
    assert_eq!(app.probe.policy, PolicyChoice::Run(1));
    assert_eq!(app.probe.revision, 1);
    assert!(matches!(
        effects[..],
        [Effect::Probe {
            revision: 1,
            policy: PolicySource::Live(1),
            ..
        }]
    ));
    followed(&mut app, "study/runs/ddpg-s4");
    let effects = probes(app.update(Msg::Probe(ProbeMsg::Policy(PolicyChoice::Run(3)))));
    assert!(matches!(
        &effects[..],
        [Effect::Probe { revision: 2, policy: PolicySource::File(p), .. }]
            if p == &PathBuf::from("study/runs/ddpg-s4/policy.json")
    ));
}

#[test]
fn only_the_rollout_of_the_current_revision_is_shown() {
    let mut app = app();
    app.update(Msg::Probe(ProbeMsg::Set {
        goal: [0.3, 0.3, 0.1],
        obstacle: [0.15, 0.15, 0.16],
    }));
    app.update(Msg::Probe(ProbeMsg::Nudge {
        target: ProbeTarget::Goal,
        delta: [0.001, 0.0, 0.0],
    }));
    assert_eq!(app.probe.revision, 2);

    // The rollout of revision 1 comes back late: dropped.
    let effects = app.update(Msg::Probe(ProbeMsg::Done {
        revision: 1,
        result: Ok(probe_result(1, "stale")),
    }));
    assert!(effects.is_empty());
    assert_eq!(app.probe.result, None);
    app.update(Msg::Probe(ProbeMsg::Done {
        revision: 1,
        result: Err("stale failure".into()),
    }));
    assert_eq!(app.probe.error, None);

    let current = probe_result(2, "the shipped IBC-DMP policy");
    app.update(Msg::Probe(ProbeMsg::Done {
        revision: 2,
        result: Ok(current.clone()),
    }));
    assert_eq!(app.probe.result, Some(current.clone()));
    assert_eq!(app.probe.error, None);

    // A failure of the current revision is shown; the last result stays beside it.
    app.update(Msg::Probe(ProbeMsg::Done {
        revision: 2,
        result: Err("ibc-s1: has no policy yet".into()),
    }));
    assert_eq!(
        app.probe.error.as_deref(),
        Some("ibc-s1: has no policy yet")
    );
    assert_eq!(app.probe.result, Some(current));
}

// --- The stacking task ---

mod stacking {
    use super::*;
    use crate::app::stack::{StackEffect, StackMsg};
    use crate::geom::scene::StackScene;
    use crate::stack::proposal::Object;

    fn loaded() -> (App, u64) {
        let mut app = app();
        let effects = app.update(Msg::Stack(StackMsg::Load {
            scene: Box::new(StackScene::generate(2, 0.002)),
            source: "generated".into(),
        }));
        assert!(matches!(
            &effects[..],
            [Effect::Stack(StackEffect::Plan {
                planning: crate::app::stack::Planning {
                    policy: PolicyChoice::Shipped(Shipped::STACKING),
                    planner: crate::stack::Planner::Refine,
                },
                ..
            })]
        ));
        let revision = crate::app::stack::tests::plan(&mut app, effects);
        (app, revision)
    }

    fn stack(app: &App) -> &crate::app::stack::Stack {
        app.stack.as_ref().unwrap()
    }

    #[test]
    fn a_confirmation_before_the_plan_is_drawn_says_there_is_none_yet() {
        // Issue 21: it read "revision 1 refused: the plan is now at revision 1".
        let mut app = app();
        app.update(Msg::Stack(StackMsg::Load {
            scene: Box::new(StackScene::generate(2, 0.002)),
            source: "generated".into(),
        }));
        let r = stack(&app).board.revision();
        assert!(refused(
            &app.update(Msg::Stack(StackMsg::Confirm { revision: r }))
        ));
        let n = &app.notices.last().unwrap().text;
        assert!(
            n.contains(&format!("revision {r} has no checked plan to confirm yet"))
                && !n.contains("now at revision"),
            "{n}"
        );
    }

    #[test]
    fn only_a_fresh_confirmation_of_the_plan_as_drawn_dispatches() {
        let (mut app, r) = loaded();
        assert!(stack(&app).plan_is_current());
        // No dispatch before a confirmation.
        assert!(refused(
            &app.update(Msg::Stack(StackMsg::Dispatch { revision: r }))
        ));
        assert!(app.notices.last().unwrap().text.contains("not confirmed"));
        // A stale confirmation is refused.
        assert!(refused(
            &app.update(Msg::Stack(StackMsg::Confirm { revision: r + 1 }))
        ));
        assert!(app.notices.last().unwrap().text.contains("refused"));
        app.update(Msg::Stack(StackMsg::Confirm { revision: r }));
        let effects = app.update(Msg::Stack(StackMsg::Dispatch { revision: r }));
        assert!(
            matches!(&effects[..], [Effect::Stack(StackEffect::Run { revision, .. })] if *revision == r)
        );
        assert!(stack(&app).running);
        // Nothing moves while it runs; a second dispatch is refused.
        let cup = stack(&app).board.scene().cup.base;
        assert!(refused(&app.update(Msg::Stack(StackMsg::Edit {
            object: Object::Cup,
            position: cup,
            source: "edit".into()
        }))));
        assert!(refused(
            &app.update(Msg::Stack(StackMsg::Dispatch { revision: r }))
        ));
        // The e-stop always goes out.
        assert_eq!(
            app.update(Msg::Stack(StackMsg::Estop)),
            [Effect::Stack(StackEffect::Stop)]
        );
    }

    /// Issue 21: the e-stop goes ahead of queued requests, so a dispatch sent
    /// before it may be applied after it: it must not start the arm.
    #[test]
    fn an_estop_withdraws_a_confirmation_not_yet_dispatched() {
        use crate::stack::proposal::Status;
        let (mut app, r) = loaded();
        app.update(Msg::Stack(StackMsg::Confirm { revision: r }));
        assert_eq!(stack(&app).board.plan_status(), Status::Confirmed);
        assert_eq!(
            app.update(Msg::Stack(StackMsg::Estop)),
            [Effect::Stack(StackEffect::Stop)]
        );
        assert_eq!(stack(&app).board.plan_status(), Status::Pending);
        assert!(
            stack(&app).message.text.contains("withdrawn"),
            "{:?}",
            stack(&app).message
        );
        assert!(refused(
            &app.update(Msg::Stack(StackMsg::Dispatch { revision: r }))
        ));
        assert!(
            app.notices.last().unwrap().text.contains("not confirmed"),
            "{:?}",
            app.notices
        );
        // Confirmed again, it runs.
        app.update(Msg::Stack(StackMsg::Confirm { revision: r }));
        assert!(matches!(
            &app.update(Msg::Stack(StackMsg::Dispatch { revision: r }))[..],
            [Effect::Stack(StackEffect::Run { .. })]
        ));
    }

    /// Dispatches the current plan and ends its run with `status`, one pose measured.
    fn run_to(app: &mut App, r: u64, status: crate::stack::PlanStatus) {
        app.update(Msg::Stack(StackMsg::Confirm { revision: r }));
        app.update(Msg::Stack(StackMsg::Dispatch { revision: r }));
        app.update(Msg::Stack(StackMsg::Pose {
            trajectory: 0,
            pose: (0.1, [0.3, 0.0, 0.2]),
        }));
        let checked = stack(app).checked.clone().unwrap();
        let report =
            crate::stack::Report::unsent(status, "sim".into(), r, &checked, "it ended".into());
        app.update(Msg::Stack(StackMsg::Done {
            report: Box::new(report),
        }));
    }

    /// Issue 32: a stopped run's outcomes and measured path stay with its plan
    /// (out of date, with the next step); a new plan is a fresh sheet.
    #[test]
    fn a_new_plan_shows_nothing_of_the_last_plans_run() {
        let (mut app, r) = loaded();
        assert_eq!(stack(&app).message.kind, Kind::Success);
        run_to(&mut app, r, crate::stack::PlanStatus::Failed);
        let s = stack(&app);
        assert_eq!(s.message.kind, Kind::Error);
        assert!(s.message.text.contains("next: replan"), "{:?}", s.message);
        assert!(!s.plan_is_current() && s.report.is_some() && !s.measured[0].is_empty());
        let effects = app.update(Msg::Stack(StackMsg::Replan));
        let r2 = crate::app::stack::tests::plan(&mut app, effects);
        let s = stack(&app);
        assert!(r2 > r && s.plan_is_current());
        assert!(
            s.report.is_none() && s.measured.is_empty(),
            "{:?}",
            s.report
        );
        // Stopped by the operator's e-stop, the end is a warning, not a fault.
        app.update(Msg::Stack(StackMsg::Confirm { revision: r2 }));
        app.update(Msg::Stack(StackMsg::Dispatch { revision: r2 }));
        app.update(Msg::Stack(StackMsg::Estop));
        let checked = stack(&app).checked.clone().unwrap();
        let report = crate::stack::Report::unsent(
            crate::stack::PlanStatus::Failed,
            "sim".into(),
            r2,
            &checked,
            "stopped: the operator's e-stop".into(),
        );
        app.update(Msg::Stack(StackMsg::Done {
            report: Box::new(report),
        }));
        assert_eq!(stack(&app).message.kind, Kind::Warning, "{:?}", stack(&app).message);
    }

    /// Issue 32: after a full stack the objects are done, not "dispatched",
    /// and the message says the scene must be seen again.
    #[test]
    fn a_finished_stack_marks_its_objects_done_and_says_what_next() {
        use crate::stack::proposal::Status;
        let (mut app, r) = loaded();
        run_to(&mut app, r, crate::stack::PlanStatus::Done);
        let s = stack(&app);
        assert_eq!(s.message.kind, Kind::Success);
        assert!(
            s.message.text.contains("detect or load the scene again"),
            "{:?}",
            s.message
        );
        let statuses: Vec<Status> = crate::app::stack::objects(&s.board)
            .iter()
            .map(|o| o.2)
            .collect();
        assert!(
            statuses.iter().all(|st| *st == Status::Done),
            "{statuses:?}"
        );
        // A replan makes them pending again.
        app.update(Msg::Stack(StackMsg::Replan));
        assert!(crate::app::stack::objects(&stack(&app).board)
            .iter()
            .all(|o| o.2 == Status::Pending));
    }

    /// Issue 22: a dispatch on a Gen3 link that is not up is refused with the
    /// link's reason; the confirmation stands, and once up it runs.
    #[test]
    fn a_dispatch_on_a_link_that_is_not_up_is_refused_with_why() {
        use crate::arm::{ArmStatus, Link};
        let (mut app, r) = loaded();
        app.update(Msg::Stack(StackMsg::Confirm { revision: r }));
        let status = |link| {
            Msg::Arm(ArmStatus {
                name: "kortex://10.0.0.7:10000".into(),
                link,
            })
        };
        for link in [
            Link::Connecting,
            Link::Busy,
            Link::Down {
                why: "cannot open a session: connection refused".into(),
                retry_in: Some(2.0),
            },
        ] {
            app.update(status(link.clone()));
            assert!(refused(
                &app.update(Msg::Stack(StackMsg::Dispatch { revision: r }))
            ));
            let n = &app.notices.last().unwrap().text;
            assert!(
                n.contains(&format!("the arm's link is {link}")) && n.contains("nothing sent"),
                "{n}"
            );
        }
        assert!(app
            .notices
            .last()
            .unwrap()
            .text
            .contains("connection refused"));
        app.update(status(Link::Up(crate::arm::kortex::LinkCheck {
            session: 42,
            state: "SERVOING_READY [7]".into(),
            firmware: "firmware 2.6.0".into(),
            refusal: None,
            position: [0.0, 0.0, 0.3],
            rotation: [180.0, 0.0, 90.0],
        })));
        assert!(matches!(
            &app.update(Msg::Stack(StackMsg::Dispatch { revision: r }))[..],
            [Effect::Stack(StackEffect::Run { .. })]
        ));
    }

    #[test]
    fn an_edit_after_confirming_needs_a_new_plan_and_confirmation() {
        let (mut app, r) = loaded();
        app.update(Msg::Stack(StackMsg::Confirm { revision: r }));
        let cup = stack(&app).board.scene().cup.base;
        let moved = [cup[0] + 0.004, cup[1], cup[2]];
        let effects = app.update(Msg::Stack(StackMsg::Edit {
            object: Object::Cup,
            position: moved,
            source: "browser".into(),
        }));
        assert!(
            matches!(&effects[..], [Effect::Stack(StackEffect::Plan { revision, .. })] if *revision == r + 1)
        );
        assert!(
            !stack(&app).plan_is_current(),
            "the old plan is not the one to confirm"
        );
        // The old plan's late answer is dropped; the old confirmation does not carry over.
        assert!(refused(
            &app.update(Msg::Stack(StackMsg::Dispatch { revision: r + 1 }))
        ));
        assert!(
            refused(&app.update(Msg::Stack(StackMsg::Confirm { revision: r + 1 }))),
            "not planned yet"
        );
        assert!(app
            .notices
            .last()
            .unwrap()
            .text
            .contains("has no checked plan to confirm yet"));
    }
}

#[test]
fn a_new_stacking_scene_continues_the_revisions() {
    use crate::app::stack::StackMsg;
    let mut app = app();
    for (seed, want) in [(2, 1), (5, 2), (6, 3)] {
        app.update(Msg::Stack(StackMsg::Load {
            scene: Box::new(crate::geom::scene::StackScene::generate(seed, 0.002)),
            source: "generated".into(),
        }));
        assert_eq!(app.stack.as_ref().unwrap().board.revision(), want);
    }
}

#[test]
fn a_probe_beyond_the_workspace_is_rejected() {
    let mut app = app();
    let effects = app.update(Msg::Probe(ProbeMsg::Set {
        goal: [10.5, 0.0, 0.1],
        obstacle: [0.1, 0.1, 0.16],
    }));
    assert!(refused(&effects));
    assert!(app.probe.error.as_ref().unwrap().contains("within 10 m"));
    app.update(Msg::Probe(ProbeMsg::Set {
        goal: [9.999, 0.0, 0.1],
        obstacle: [0.1, 0.1, 0.16],
    }));
    let before = app.probe.goal;
    assert!(refused(&app.update(Msg::Probe(ProbeMsg::Nudge {
        target: ProbeTarget::Goal,
        delta: [0.01, 0.0, 0.0],
    }))));
    assert_eq!(app.probe.goal, before);
}

#[test]
fn the_stacking_plan_keeps_its_own_policy_and_planner_whatever_the_probe_picks() {
    use crate::app::stack::{Planning, StackEffect, StackMsg};
    use crate::geom::scene::StackScene;
    let mut app = app();
    app.planning = Planning {
        policy: PolicyChoice::Shipped(Shipped::Robot),
        planner: crate::stack::Planner::Policy,
    };
    app.update(Msg::Probe(ProbeMsg::Policy(PolicyChoice::Shipped(
        Shipped::Paper,
    ))));
    let effects = app.update(Msg::Stack(StackMsg::Load {
        scene: Box::new(StackScene::generate(2, 0.002)),
        source: "generated".into(),
    }));
    let [Effect::Stack(StackEffect::Plan { planning, .. })] = &effects[..] else {
        panic!("a plan is asked for: {effects:?}")
    };
    assert_eq!(planning, &app.planning);
    assert_eq!(
        app.planning_label_of(planning),
        "policy robot, planner policy"
    );
    // Another probe policy, then a replan: the stacking planning stays.
    app.update(Msg::Probe(ProbeMsg::Policy(PolicyChoice::Shipped(
        Shipped::Stack,
    ))));
    let effects = app.update(Msg::Stack(StackMsg::Replan));
    let [Effect::Stack(StackEffect::Plan { planning, .. })] = &effects[..] else {
        panic!("a plan is asked for: {effects:?}")
    };
    assert_eq!(planning.policy, PolicyChoice::Shipped(Shipped::Robot));
}

/// Issue 23: a critic's mean Q far above any return possible is said once
/// when it starts, though nothing is NaN yet. Issue 32: under Eq. (6) as
/// printed (the quick preset's critic) it is said as expected (D7), a note
/// without advice; with a cap or a twin critic it is a runaway, with advice.
#[test]
fn a_runaway_critic_is_warned_of_once() {
    let mut app = three_runs();
    let paper = quick().agent;
    let high = |episode| {
        let mut e = event(episode, -6.0);
        e.mean_q = Some(910.0);
        e.warning = crate::rl::train::runaway(910.0, &paper);
        Event::Episode(e)
    };
    run_event(&mut app, 0, Event::Episode(event(1, -6.0)));
    assert!(app.notices.is_empty());
    run_event(&mut app, 0, high(2));
    run_event(&mut app, 0, high(3));
    assert_eq!(app.notices.len(), 1, "{:?}", app.notices);
    let n = &app.notices[0];
    assert!(
        n.kind == Kind::Note
            && n.text
                .contains("ibc-s1 at episode 2: mean Q 910.0 is above 0")
            && n.text.contains("expected")
            && n.text.contains("D7")
            && !n.text.contains("learning rate"),
        "{n:?}"
    );
    assert!(crate::rl::train::runaway(-40.0, &paper).is_none());
    // Early overestimation (+1.2 in the quick preset's first episodes) is not a runaway.
    assert!(crate::rl::train::runaway(1.2, &paper).is_none());
    let mut twin = paper.clone();
    twin.twin_critic = true;
    let expected = crate::rl::train::runaway(910.0, &twin).unwrap();
    assert!(
        expected.contains("learning rate") && !expected.contains("D7"),
        "{expected}"
    );
}

/// Issue 32: runs of one folder name in two places are told apart in the
/// core's messages and policy names too, not only in the console's tables.
#[test]
fn messages_tell_runs_of_one_name_apart() {
    let mut app = app();
    followed(&mut app, "runs/ddpg-s4");
    followed(&mut app, "cmp/ddpg-s4");
    let ids: Vec<RunId> = app.runs.iter().map(|r| r.id).collect();
    run_event(&mut app, ids[1], Event::Saved { episode: 5 });
    let said = &app.notices.last().unwrap().text;
    assert!(said.starts_with("cmp/ddpg-s4: checkpoint saved"), "{said}");
    let names: Vec<String> = app.policies().into_iter().map(|(n, _)| n).collect();
    assert!(names.contains(&"runs/ddpg-s4".to_string()), "{names:?}");
}
