//! The console's keys (messages out) and rendering (ratatui's TestBackend).

use super::*;
use crate::app::{App, Effect, RunStatus, DEFAULT_PARALLEL};
use crate::rl::train::EpisodeEvent;
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use ratatui::Terminal;

fn key(code: KeyCode) -> KeyEvent {
    KeyEvent::new(code, KeyModifiers::NONE)
}

fn event(episode: usize, l_ar: f64) -> EpisodeEvent {
    EpisodeEvent {
        episode,
        l_ar,
        total_reward: -100.0,
        final_error: 0.004,
        collided: episode.is_multiple_of(7),
        steps: 250,
        critic_loss: Some(12.5),
        actor_loss: Some(-3.0),
        bc_loss: Some(0.25),
        mean_q: Some(-40.0),
        updates: 250,
        replay_size: 50_000 + 250 * episode,
        demo_size: 50_000,
        replay_demo_share: 0.9,
        updates_per_s: 400.0,
        total_steps: 250 * episode,
        warning: None,
    }
}

/// A core with two IBC runs and one DEMO run that have trained a while.
fn app() -> App {
    let preset = Preset::shipped("quick").unwrap();
    let mut app = App::new(crate::rl::task::fixed_scene(&preset.task), DEFAULT_PARALLEL);
    let specs = [
        (AgentKind::Ibc, 1),
        (AgentKind::Ibc, 2),
        (AgentKind::Demo, 1),
    ]
    .map(|(agent, seed)| RunSpec::New {
        preset: Box::new(preset.clone()),
        agent,
        seed,
        episodes: 30,
        out: None,
    })
    .to_vec();
    app.update(Msg::StartRuns(specs));
    for (id, (agent, seed)) in [(AgentKind::Ibc, 1), (AgentKind::Ibc, 2)]
        .into_iter()
        .enumerate()
    {
        app.update(Msg::RunStarted {
            run: id,
            dir: PathBuf::from(format!("runs/{agent}-s{seed}")),
            agent,
            seed,
            preset: Box::new(preset.clone()),
            target: 30,
            history: vec![],
        });
        for e in 1..=12 {
            app.update(Msg::Tick { clock: e as f64 });
            let event = Event::Episode(event(e, -8.0 + 0.2 * e as f64 + 0.1 * seed as f64));
            app.update(Msg::RunEvent { run: id, event });
        }
    }
    app
}

use crate::store::session::Event;

fn screen(app: &App, ui: &Ui, width: u16, height: u16) -> String {
    let mut terminal = Terminal::new(TestBackend::new(width, height)).unwrap();
    terminal.draw(|f| view::draw(f, app, ui)).unwrap();
    let buffer = terminal.backend().buffer();
    (0..height)
        .map(|y| {
            (0..width)
                .map(|x| buffer[(x, y)].symbol().to_string())
                .collect::<String>()
                + "\n"
        })
        .collect()
}

#[test]
fn the_train_tab_shows_the_chart_the_counters_and_the_references() {
    let app = app();
    let ui = Ui::new("quick");
    let s = screen(&app, &ui, 120, 36);
    assert!(s.contains("L-AR per episode"), "{s}");
    assert!(s.contains("IBC-DMP mean of 2"), "{s}");
    assert!(s.contains("paper mu(L_N) -5.54"), "{s}");
    assert!(s.contains("baseline -8"), "{s}");
    assert!(s.contains("12/30"), "the progress gauge: {s}");
    assert!(s.contains("episode 12/30"), "the status line: {s}");
    assert!(s.contains("mean Q") && s.contains("-40.00"), "{s}");
    assert!(
        s.contains("episodes/s   1.00"),
        "one episode per clock second: {s}"
    );
    // Braille cells: the curves are drawn.
    assert!(
        s.chars().any(|c| ('\u{2801}'..='\u{28ff}').contains(&c)),
        "{s}"
    );
}

#[test]
fn every_tab_draws_at_80x24_and_tiny_sizes_do_not_panic() {
    let mut app = app();
    let p = crate::rl::policy::Policy::shipped();
    let scene = crate::rl::task::fixed_scene(&p.preset.task);
    let episode = crate::rl::task::rollout(&p.preset, scene, p.controller());
    app.update(Msg::Probe(ProbeMsg::Done {
        revision: 0,
        result: Ok(crate::app::ProbeResult {
            revision: 0,
            label: "the shipped IBC-DMP policy".into(),
            metrics: crate::rl::paths::PathMetrics::of_episode(&episode, p.preset.dmp.dt),
            episode,
        }),
    }));
    let mut ui = Ui::new("quick");
    for tab in Tab::ALL {
        ui.tab = tab;
        let s = screen(&app, &ui, 80, 24);
        assert!(s.contains(tab.title()), "{s}");
        assert!(!s.contains("too small"), "{s}");
        for (w, h) in [(79, 24), (20, 5), (1, 1), (0, 0)] {
            let small = screen(&app, &ui, w, h);
            if w >= 20 {
                assert!(small.contains("too small"), "{small}");
            }
        }
    }
    ui.tab = Tab::Probe;
    let s = screen(&app, &ui, 100, 30);
    assert!(s.contains("L-AR         -4.987"), "{s}");
    assert!(s.contains("no collision"), "{s}");
    assert!(s.contains("path         1.80 x straight"), "{s}");
    ui.overlay = Some(super::Overlay::Help);
    assert!(screen(&app, &ui, 80, 24).contains("evaluate the selected run"));
}

#[test]
fn keys_control_the_selected_run() {
    let mut app = app();
    let mut ui = Ui::new("quick");
    assert_eq!(
        ui.on_key(key(KeyCode::Char(' ')), &app),
        [Msg::Control {
            run: 0,
            command: Command::Pause
        }]
    );
    ui.on_key(key(KeyCode::Down), &app);
    assert_eq!(
        ui.on_key(key(KeyCode::Char('s')), &app),
        [Msg::Control {
            run: 1,
            command: Command::Save
        }]
    );
    app.update(Msg::RunEvent {
        run: 1,
        event: Event::Paused { episode: 12 },
    });
    assert_eq!(app.runs[1].status, RunStatus::Paused);
    assert_eq!(
        ui.on_key(key(KeyCode::Char(' ')), &app),
        [Msg::Control {
            run: 1,
            command: Command::Resume
        }]
    );
    assert_eq!(
        ui.on_key(key(KeyCode::Char('x')), &app),
        [Msg::Control {
            run: 1,
            command: Command::Stop
        }]
    );
    // Selection stays within the list.
    for _ in 0..10 {
        ui.on_key(key(KeyCode::Down), &app);
    }
    assert_eq!(ui.selected(&app), Some(2));
    ui.on_key(key(KeyCode::Char('2')), &app);
    assert_eq!(ui.tab, Tab::Runs);
    ui.on_key(key(KeyCode::Tab), &app);
    assert_eq!(ui.tab, Tab::Eval);
    ui.on_key(key(KeyCode::Char('q')), &app);
    assert!(ui.quit);
    let mut ui = Ui::new("quick");
    ui.on_key(
        KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL),
        &app,
    );
    assert!(ui.quit);
}

fn type_text(ui: &mut Ui, app: &App, text: &str) {
    for c in text.chars() {
        ui.on_key(key(KeyCode::Char(c)), app);
    }
}

fn clear_field(ui: &mut Ui, app: &App) {
    for _ in 0..40 {
        ui.on_key(key(KeyCode::Backspace), app);
    }
}

#[test]
fn the_new_run_form_validates_and_queues_one_run_per_seed() {
    let app = app();
    let mut ui = Ui::new("quick");
    ui.on_key(key(KeyCode::Char('n')), &app);
    clear_field(&mut ui, &app);
    type_text(&mut ui, &app, "sac");
    assert!(ui.on_key(key(KeyCode::Enter), &app).is_empty());
    let error = ui.form.as_ref().unwrap().error.clone().unwrap();
    assert!(error.contains("expected one of ibc"), "{error}");
    clear_field(&mut ui, &app);
    type_text(&mut ui, &app, "ddpg");
    ui.on_key(key(KeyCode::Tab), &app);
    clear_field(&mut ui, &app);
    type_text(&mut ui, &app, "3-5");
    ui.on_key(key(KeyCode::Tab), &app);
    type_text(&mut ui, &app, "0");
    let refused = ui.on_key(key(KeyCode::Enter), &app);
    assert!(refused.is_empty());
    assert!(ui
        .form
        .as_ref()
        .unwrap()
        .error
        .as_ref()
        .unwrap()
        .contains("episodes \"0\""));
    clear_field(&mut ui, &app);
    type_text(&mut ui, &app, "7");
    let msgs = ui.on_key(key(KeyCode::Enter), &app);
    let [Msg::StartRuns(specs)] = msgs.as_slice() else {
        panic!("{msgs:?}")
    };
    let seeds: Vec<u64> = specs
        .iter()
        .map(|s| match s {
            RunSpec::New {
                agent: AgentKind::Ddpg,
                seed,
                episodes: 7,
                ..
            } => *seed,
            other => panic!("{other:?}"),
        })
        .collect();
    assert_eq!(seeds, [3, 4, 5]);
    assert!(ui.form.is_none());
    // Two train at once: the queue holds the rest.
    let mut core = app.clone();
    let effects = core.update(msgs[0].clone());
    assert!(
        effects
            .iter()
            .all(|e| !matches!(e, Effect::StartRun { .. })),
        "both slots are taken"
    );
}

#[test]
fn the_hyperparameter_form_starts_from_the_run_s_values_and_sends_what_was_edited() {
    let app = app();
    let mut ui = Ui::new("quick");
    ui.on_key(key(KeyCode::Char('h')), &app);
    let form = ui.form.as_ref().unwrap();
    assert_eq!(form.value("lambda_bc"), "2");
    clear_field(&mut ui, &app);
    type_text(&mut ui, &app, "0.5");
    let msgs = ui.on_key(key(KeyCode::Enter), &app);
    let [Msg::Control {
        run: 0,
        command: Command::Set(change),
    }] = msgs.as_slice()
    else {
        panic!("{msgs:?}")
    };
    assert_eq!(change.lambda_bc, Some(0.5));
    assert_eq!(change.actor_lr, None, "only edited fields change");
    // Submitting the form as it opened changes nothing and says so.
    ui.on_key(key(KeyCode::Char('h')), &app);
    assert!(ui.on_key(key(KeyCode::Enter), &app).is_empty());
    let error = ui.form.as_ref().unwrap().error.clone().unwrap();
    assert!(error.contains("no value changed"), "{error}");
    // Issue 23: a value the preset's ranges refuse stays in the form with why;
    // the keys after it are the form's, not the main screen's.
    clear_field(&mut ui, &app);
    type_text(&mut ui, &app, "-1");
    assert!(ui.on_key(key(KeyCode::Enter), &app).is_empty());
    let error = ui.form.as_ref().unwrap().error.clone().unwrap();
    assert!(error.contains("lambda_bc"), "{error}");
    type_text(&mut ui, &app, "1.5");
    assert_eq!(ui.tab, Tab::Train, "typing 1 went to the form");
    assert!(ui.form.is_some());
}

#[test]
fn probe_keys_nudge_the_chosen_point_and_cycle_the_policy() {
    let mut app = app();
    let mut ui = Ui::new("quick");
    ui.on_key(key(KeyCode::Char('4')), &app);
    let right = ui.on_key(key(KeyCode::Right), &app);
    assert_eq!(
        right,
        [Msg::Probe(ProbeMsg::Nudge {
            target: ProbeTarget::Goal,
            delta: [NUDGE, 0.0, 0.0]
        })]
    );
    ui.on_key(key(KeyCode::Char('b')), &app);
    let up = ui.on_key(key(KeyCode::PageUp), &app);
    assert_eq!(
        up,
        [Msg::Probe(ProbeMsg::Nudge {
            target: ProbeTarget::Obstacle,
            delta: [0.0, 0.0, NUDGE]
        })]
    );
    // The shipped policies come first, then the runs'.
    assert_eq!(
        ui.on_key(key(KeyCode::Char('p')), &app),
        [Msg::Probe(ProbeMsg::Policy(PolicyChoice::Shipped(
            Shipped::Robot
        )))]
    );
    app.update(Msg::Probe(ProbeMsg::Policy(PolicyChoice::Shipped(
        Shipped::Robot,
    ))));
    assert_eq!(
        ui.on_key(key(KeyCode::Char('p')), &app),
        [Msg::Probe(ProbeMsg::Policy(PolicyChoice::Shipped(
            Shipped::Stack
        )))]
    );
    app.update(Msg::Probe(ProbeMsg::Policy(PolicyChoice::Shipped(
        Shipped::Stack,
    ))));
    assert_eq!(
        ui.on_key(key(KeyCode::Char('p')), &app),
        [Msg::Probe(ProbeMsg::Policy(PolicyChoice::Run(0)))]
    );
    ui.on_key(key(KeyCode::Char('t')), &app);
    clear_field(&mut ui, &app);
    type_text(&mut ui, &app, "0.4, 0.3");
    assert!(ui.on_key(key(KeyCode::Enter), &app).is_empty());
    assert!(ui
        .form
        .as_ref()
        .unwrap()
        .error
        .as_ref()
        .unwrap()
        .contains("three numbers"));
    type_text(&mut ui, &app, ", 0.1");
    let msgs = ui.on_key(key(KeyCode::Enter), &app);
    assert!(
        matches!(msgs.as_slice(), [Msg::Probe(ProbeMsg::Set { goal, .. })] if *goal == [0.4, 0.3, 0.1]),
        "{msgs:?}"
    );
}

#[test]
fn the_stack_tab_generates_confirms_the_revision_shown_and_has_an_e_stop_everywhere() {
    let mut app = app();
    let mut ui = Ui::new("paper");
    ui.on_key(key(KeyCode::Char('5')), &app);
    assert_eq!(ui.tab, Tab::Stack);
    assert!(screen(&app, &ui, 120, 40).contains("No stacking scene yet"));
    let msgs = ui.on_key(key(KeyCode::Char('g')), &app);
    assert!(matches!(&msgs[..], [Msg::Stack(StackMsg::Load { .. })]));
    for m in msgs {
        // The runtime's plan, done here by hand.
        let effects = app.update(m);
        crate::app::stack::tests::plan(&mut app, effects);
    }
    assert!(
        screen(&app, &ui, 160, 40).contains("(policy stack, planner refine)"),
        "the plan names who made it"
    );
    let s = screen(&app, &ui, 120, 40);
    for text in [
        "red cube",
        "the cup",
        "GOAL",
        "HOME -> via red",
        "plan of revision 1",
        "X e-stop",
    ] {
        assert!(s.contains(text), "{text} missing:\n{s}");
    }
    assert_eq!(
        ui.on_key(key(KeyCode::Char('c')), &app),
        [Msg::Stack(StackMsg::Confirm { revision: 1 })]
    );
    // Typing a position: a form for the selected object, an edit when submitted.
    ui.on_key(key(KeyCode::Down), &app);
    ui.on_key(key(KeyCode::Char('t')), &app);
    assert!(ui.form.as_ref().unwrap().title.contains("orange cube"));
    let msgs = ui.on_key(key(KeyCode::Enter), &app);
    assert!(matches!(
        &msgs[..],
        [Msg::Stack(StackMsg::Edit {
            object: crate::stack::proposal::Object::Cube(_),
            ..
        })]
    ));
    // The e-stop from another tab.
    ui.on_key(key(KeyCode::Char('1')), &app);
    assert_eq!(
        ui.on_key(key(KeyCode::Char('X')), &app),
        [Msg::Stack(StackMsg::Estop)]
    );
}

/// Issue 23: every refusal and what was done reach the message area; `m`
/// shows them whole, `u` the browser's URL with its token; `X` is the e-stop
/// over a popup and in a form.
#[test]
fn messages_are_seen_the_url_is_read_whole_and_x_stops_from_anywhere() {
    let mut app = app();
    let mut ui = Ui::new("quick");
    let token = "2cd5de0c98df5fcbe94d123a2bb58054249e2e434c0fa9b1";
    ui.web_url = Some(format!("http://127.0.0.1:8080/?token={token}"));
    app.update(Msg::RunEvent {
        run: 0,
        event: Event::Saved { episode: 12 },
    });
    let long = format!(
        "stack: a refused plan cannot be confirmed ({})",
        "x".repeat(200)
    );
    app.update(Msg::Notice(crate::app::Said::error(long.clone())));
    let s = screen(&app, &ui, 80, 24);
    let lines: Vec<&str> = s.lines().collect();
    // The two lines above the status line: the save, then the refusal, cut with a pointer.
    assert!(
        lines[21].contains("ibc-s1: checkpoint saved at episode 12"),
        "{s}"
    );
    assert!(
        lines[22].contains("stack: a refused plan") && lines[22].contains("m: all"),
        "{s}"
    );
    // The status line names the page without the token, and how to see it.
    assert!(lines[23].contains("u: browser URL"), "{s}");
    ui.on_key(key(KeyCode::Char('m')), &app);
    let all = screen(&app, &ui, 80, 24).replace(['\n', '│', ' '], "");
    assert!(all.contains(&long.replace(' ', "")), "{all}");
    ui.on_key(key(KeyCode::Char('u')), &app);
    assert_eq!(ui.overlay, None, "any key closes the messages");
    ui.on_key(key(KeyCode::Char('u')), &app);
    assert!(ui.copy_url);
    let whole = ui.web_url.clone().unwrap();
    let shown = screen(&app, &ui, 80, 24);
    assert!(shown.lines().any(|l| l.contains(&whole)), "{shown}");
    // The e-stop over a popup, and in a form.
    assert_eq!(
        ui.on_key(key(KeyCode::Char('X')), &app),
        [Msg::Stack(StackMsg::Estop)]
    );
    assert_eq!(ui.overlay, None);
    ui.on_key(key(KeyCode::Char('n')), &app);
    assert!(ui.form.is_some());
    assert_eq!(
        ui.on_key(key(KeyCode::Char('X')), &app),
        [Msg::Stack(StackMsg::Estop)]
    );
    // The help is whole at 80 columns (wrapped, not cut).
    ui.form = None;
    ui.on_key(key(KeyCode::Char('?')), &app);
    let help = screen(&app, &ui, 80, 24).replace(['\n', '│', ' '], "");
    assert!(
        help.contains("quit:liverunsarestoppedandcheckpointed"),
        "{help}"
    );
}

/// The Train chart's title line at 120x32.
fn chart_title(app: &App, ui: &Ui) -> String {
    screen(app, ui, 120, 32).lines().nth(1).unwrap().to_string()
}

/// Issue 25, item 2 in part: `[` and `]` set the Train chart's moving-average
/// window, named in its title; the drawn mean follows it.
#[test]
fn brackets_change_the_charts_smoothing_window() {
    let app = app();
    let mut ui = Ui::new("quick");
    let title = |ui: &Ui| chart_title(&app, ui);
    assert!(title(&ui).contains("10-episode mean"), "{}", title(&ui));
    let ten = screen(&app, &ui, 120, 32);
    ui.on_key(key(KeyCode::Char(']')), &app);
    assert_eq!(ui.chart.window, 20);
    for _ in 0..3 {
        ui.on_key(key(KeyCode::Char('[')), &app);
    }
    assert_eq!(ui.chart.window, 1);
    ui.on_key(key(KeyCode::Char('[')), &app);
    assert_eq!(ui.chart.window, 1, "no window below one episode");
    assert!(title(&ui).contains("1-episode mean"), "{}", title(&ui));
    // Unsmoothed, the mean line runs through every point: the chart differs.
    assert_ne!(screen(&app, &ui, 120, 32), ten);
    for _ in 0..9 {
        ui.on_key(key(KeyCode::Char(']')), &app);
    }
    assert_eq!(ui.chart.window, 100);
}

/// The cells drawn in a colour, as text (braille and dots of that series).
fn cells_in(app: &App, ui: &Ui, color: ratatui::style::Color) -> String {
    let mut terminal = Terminal::new(TestBackend::new(120, 32)).unwrap();
    terminal.draw(|f| view::draw(f, app, ui)).unwrap();
    let buffer = terminal.backend().buffer();
    buffer
        .content()
        .iter()
        .filter(|c| c.fg == color)
        .map(|c| c.symbol().to_string())
        .collect()
}

fn braille(text: &str) -> usize {
    text.chars()
        .filter(|c| ('\u{2801}'..='\u{28ff}').contains(c))
        .count()
}

/// Issue 25, item 1: runs are marked on the Runs tab (space, a, c, f), and
/// the Train tab's space still pauses.
#[test]
fn runs_are_marked_to_compare_by_key_and_by_filter() {
    let app = app();
    let mut ui = Ui::new("quick");
    ui.on_key(key(KeyCode::Char('2')), &app);
    assert_eq!(ui.on_key(key(KeyCode::Char(' ')), &app), []);
    ui.on_key(key(KeyCode::Down), &app);
    ui.on_key(key(KeyCode::Down), &app);
    ui.on_key(key(KeyCode::Char(' ')), &app);
    assert_eq!(ui.chart.marked, [0, 2]);
    ui.on_key(key(KeyCode::Char(' ')), &app);
    assert_eq!(ui.chart.marked, [0], "space again unmarks");
    ui.on_key(key(KeyCode::Up), &app);
    ui.on_key(key(KeyCode::Char('a')), &app);
    assert_eq!(
        ui.chart.marked,
        [0, 1],
        "the selected run's agent: both IBC runs"
    );
    let runs = screen(&app, &ui, 120, 32);
    assert_eq!(
        runs.matches('■').count(),
        2,
        "the table shows the marks: {runs}"
    );
    ui.on_key(key(KeyCode::Char('c')), &app);
    assert!(ui.chart.marked.is_empty());

    ui.on_key(key(KeyCode::Char('f')), &app);
    clear_field(&mut ui, &app);
    type_text(&mut ui, &app, "agent=nope");
    ui.on_key(key(KeyCode::Enter), &app);
    let form = ui.form.as_ref().expect("a bad filter keeps the form open");
    assert!(form.error.is_some(), "{form:?}");
    clear_field(&mut ui, &app);
    type_text(&mut ui, &app, "s2");
    assert_eq!(ui.on_key(key(KeyCode::Enter), &app), []);
    assert!(ui.form.is_none());
    assert_eq!(ui.chart.marked, [1], "part of a name: ibc-s2");
    ui.on_key(key(KeyCode::Char('f')), &app);
    clear_field(&mut ui, &app);
    type_text(&mut ui, &app, "agent=demo");
    ui.on_key(key(KeyCode::Enter), &app);
    assert_eq!(ui.chart.marked, [1, 2]);

    ui.on_key(key(KeyCode::Char('1')), &app);
    assert_eq!(
        ui.on_key(key(KeyCode::Char(' ')), &app),
        [Msg::Control {
            run: 1,
            command: Command::Pause
        }],
        "space pauses on the Train tab"
    );
}

/// Issue 25, item 1: two marked runs give two named series, each in its own
/// colour, instead of the selected run's view.
#[test]
fn two_marked_runs_give_two_legend_entries_and_two_series() {
    let app = app();
    let mut ui = Ui::new("quick");
    let alone = screen(&app, &ui, 120, 32);
    assert!(
        alone.contains("IBC-DMP mean of 2") && !alone.contains("ibc-s2"),
        "{alone}"
    );
    ui.chart.toggle(0);
    ui.chart.toggle(1);
    let s = screen(&app, &ui, 120, 32);
    assert!(s.contains("ibc-s1") && s.contains("ibc-s2"), "{s}");
    assert!(!s.contains("IBC-DMP mean of 2"), "{s}");
    assert!(s.contains("2 runs compared"), "{s}");
    for i in 0..2 {
        let drawn = cells_in(&app, &ui, chart::run_color(AgentKind::Ibc, i));
        assert!(
            braille(&drawn) > 5,
            "run {i}'s curve in its colour: {drawn:?}"
        );
    }
    assert_eq!(
        braille(&cells_in(&app, &ui, chart::run_color(AgentKind::Ibc, 2))),
        0
    );
}

/// Issue 25, item 2: TensorBoard's debiased exponential smoothing.
#[test]
fn the_ema_follows_tensorboards_formula() {
    let points = [(1.0, 1.0), (2.0, 2.0), (3.0, 3.0)];
    let smoothed = chart::ema(&points, 0.5);
    // s = 0.5, 1.25, 2.125 over 1 - 0.5^i = 0.5, 0.75, 0.875.
    let expected = [1.0, 1.25 / 0.75, 2.125 / 0.875];
    for ((x, y), e) in smoothed.iter().zip(expected) {
        assert!((y - e).abs() < 1e-12, "episode {x}: {y} vs {e}");
    }
    assert_eq!(chart::ema(&points, 0.0), points, "weight 0: the points");
    assert_eq!(
        chart::moving_average(&points, 2),
        [(1.0, 1.0), (2.0, 1.5), (3.0, 2.5)]
    );
}

/// Issue 25, item 2: w switches to the EMA, [ ] then step its weight, r hides
/// the raw points; the drawn curve is the formula's.
#[test]
fn w_switches_the_chart_to_the_ema_and_r_hides_the_points() {
    let app = app();
    let mut ui = Ui::new("quick");
    let mean = screen(&app, &ui, 120, 32);
    ui.on_key(key(KeyCode::Char('w')), &app);
    assert!(ui.chart.ema);
    let title = |ui: &Ui| chart_title(&app, ui);
    assert!(title(&ui).contains("EMA 0.60"), "{}", title(&ui));
    ui.on_key(key(KeyCode::Char(']')), &app);
    assert_eq!(ui.chart.weight, 0.8);
    assert_eq!(ui.chart.window, 10, "the window is kept for w back");
    let ema = screen(&app, &ui, 120, 32);
    assert_ne!(ema, mean);
    let series = chart::series(&app.runs[0], chart::Scalar::LAr);
    let (mut s, mut debias) = (0.0, 1.0);
    for (&(_, y), &(_, drawn)) in series.iter().zip(&ui.chart.curve(&app.runs[0])) {
        s = 0.8 * s + 0.2 * y;
        debias *= 0.8;
        assert!((drawn - s / (1.0 - debias)).abs() < 1e-12);
    }
    let gray = |ui: &Ui| {
        braille(&cells_in(&app, ui, ratatui::style::Color::Gray))
            + cells_in(&app, ui, ratatui::style::Color::Gray)
                .matches('•')
                .count()
    };
    let with_points = gray(&ui);
    ui.on_key(key(KeyCode::Char('r')), &app);
    assert!(!ui.chart.raw);
    assert!(gray(&ui) < with_points, "{} < {with_points}", gray(&ui));
    assert!(!title(&ui).contains("(points)"), "{}", title(&ui));
}

/// Issue 25, item 3: + - zoom about the middle, < > pan, 0 shows all, l the
/// last 100; the axis follows.
#[test]
fn zoom_and_pan_move_the_episodes_shown() {
    use chart::Episodes;
    let app = app(); // 30 episodes' targets
    let mut ui = Ui::new("quick");
    let k = |ui: &mut Ui, c| {
        ui.on_key(key(KeyCode::Char(c)), &app);
    };
    k(&mut ui, '+');
    assert_eq!(ui.chart.episodes, Episodes::Range(7.5, 22.5));
    let all = |n| chart::Extent::upto(n);
    k(&mut ui, '>');
    assert_eq!(ui.chart.bounds(all(30.0)), [15.0, 30.0], "half the span");
    for _ in 0..5 {
        k(&mut ui, '<');
    }
    assert_eq!(
        ui.chart.bounds(all(30.0)),
        [0.0, 15.0],
        "no further than episode 0"
    );
    k(&mut ui, '+');
    let [lo, hi] = ui.chart.bounds(all(30.0));
    assert_eq!(hi - lo, 10.0, "ten episodes at least");
    let s = screen(&app, &ui, 120, 32);
    assert!(s.contains("ibc-s1"), "{s}");
    for _ in 0..3 {
        k(&mut ui, '-');
    }
    assert_eq!(ui.chart.episodes, Episodes::All);
    k(&mut ui, 'l');
    assert_eq!(ui.chart.bounds(all(300.0)), [200.0, 300.0]);
    assert_eq!(ui.chart.bounds(all(30.0)), [0.0, 30.0]);
    k(&mut ui, '+');
    k(&mut ui, '0');
    assert_eq!(ui.chart.episodes, Episodes::All);
}

/// Issue 25, item 4: v cycles the scalar; the title and axis name it.
#[test]
fn v_cycles_the_charts_scalar() {
    let app = app();
    let mut ui = Ui::new("quick");
    ui.on_key(key(KeyCode::Char('v')), &app);
    assert_eq!(ui.chart.scalar, chart::Scalar::CriticLoss);
    let s = screen(&app, &ui, 120, 32);
    assert!(s.contains("critic loss per episode"), "{s}");
    assert!(
        !s.contains("baseline -8"),
        "L-AR's references only on L-AR: {s}"
    );
    // The y-range fits the constant 12.5 of the test's events.
    assert!(s.contains("12.5") || s.contains("12.4"), "{s}");
    for _ in 0..chart::Scalar::ALL.len() - 1 {
        ui.on_key(key(KeyCode::Char('v')), &app);
    }
    assert_eq!(ui.chart.scalar, chart::Scalar::LAr);
}

/// Issue 25, item 6: the export holds what the chart shows, both marked runs
/// by name, and writes the SVG (the PNG where a system font is found).
#[test]
fn the_export_holds_both_marked_series() {
    let mut app = app();
    let mut ui = Ui::new("quick");
    ui.chart.toggle(0);
    ui.chart.toggle(1);
    app.update(Msg::RunEvent {
        run: 0,
        event: Event::HyperChanged {
            episode: 6,
            change: crate::rl::config::HyperChange {
                lambda_bc: Some(0.5),
                ..Default::default()
            },
        },
    });
    let figure = export::figure(&app, &ui);
    let names: Vec<&str> = figure.curves.iter().map(|c| c.0.as_str()).collect();
    assert_eq!(names, ["ibc-s1", "ibc-s2"]);
    assert_eq!(figure.curves[0].2, ui.chart.curve(&app.runs[0]));
    assert_eq!(figure.bands.len(), 1, "the IBC band of the two seeds");
    assert_eq!(figure.changes, [6.0]);
    assert_eq!(
        export::directory(&app, &ui),
        PathBuf::from("runs"),
        "beside the runs drawn"
    );
    let dir = tempfile::tempdir().unwrap();
    let written = export::write(&app, &ui, dir.path());
    let svg = dir.path().join("chart-L-AR.svg");
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("ibc-s1") && text.contains("ibc-s2"), "{text}");
    match written {
        Ok(path) => {
            assert_eq!(path, svg);
            assert!(dir.path().join("chart-L-AR.png").is_file());
        }
        Err(e) => assert!(e.contains("font"), "only the PNG may fail, for a font: {e}"),
    }
}

/// Issue 35: values no run logs (1e308, its opposite, infinities, NaN) from a
/// live run, in two runs of one agent (a band) and one of another.
fn app_of_huge_values() -> App {
    let mut app = app();
    let values = [
        1e308,
        -1e308,
        f64::INFINITY,
        f64::NAN,
        f64::NEG_INFINITY,
        1e308,
    ];
    for run in [0, 1] {
        for (i, &l_ar) in values.iter().cycle().take(30).enumerate() {
            let mut e = event(13 + i, l_ar);
            e.critic_loss = Some(l_ar);
            e.collided = true;
            app.update(Msg::RunEvent {
                run,
                event: Event::Episode(e),
            });
        }
    }
    app
}

/// Issue 35: the chart's range, band and labels are finite for values that
/// no sum or pixel could take as they are (the console spun in ratatui's line
/// drawing on a point at infinity).
#[test]
fn the_charts_range_and_band_are_finite_and_bounded_for_huge_and_non_finite_values() {
    let hostile = [1e308, -1e308, f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
    let points: Vec<(f64, f64)> = hostile.iter().map(|&y| (1.0, y)).collect();
    let max = crate::rl::config::limits::MAX_LOGGED_MAGNITUDE;
    let [lo, hi] = chart::y_range(&points).expect("a range");
    assert!(lo.is_finite() && hi.is_finite() && lo < hi, "[{lo}, {hi}]");
    assert!(lo <= -max && hi >= max && hi < 2.0 * max, "[{lo}, {hi}]");
    for y in [1e308, -1e308, max, 1e15] {
        let [lo, hi] = chart::y_range(&[(1.0, y)]).expect("a range");
        assert!(
            lo.is_finite() && hi.is_finite() && lo < hi,
            "{y}: [{lo}, {hi}]"
        );
    }
    assert_eq!(
        chart::y_range(&[(1.0, f64::NAN), (2.0, f64::INFINITY)]),
        None
    );
    for y in hostile {
        assert!(chart::bounded(y).is_none_or(|b| b.abs() <= max), "{y}");
    }

    // A band far narrower than its values' rounding: counted dots, one per row at most.
    let area = ratatui::layout::Rect::new(0, 0, 80, 20);
    let band = vec![(1.0, 1e15, 1e-3), (30.0, 1e15, 1e-3)];
    let hatched = view::hatch(
        &[(String::new(), ratatui::style::Color::Red, band)],
        [0.0, 30.0],
        [1e15 - 0.1, 1e15 + 0.1],
        area,
    );
    let dots = &hatched[0].2;
    assert!(
        !dots.is_empty() && dots.len() <= 80 * 17 * 4,
        "{} dots",
        dots.len()
    );
    assert!(dots.iter().all(|&(x, y)| x.is_finite() && y.is_finite()));
    // A band with a non-finite edge draws nothing rather than spinning.
    for bad in hostile {
        let band = vec![(1.0, 0.0, bad), (30.0, bad, 1.0)];
        let hatched = view::hatch(
            &[(String::new(), ratatui::style::Color::Red, band)],
            [0.0, 30.0],
            [-1.0, 1.0],
            area,
        );
        assert!(hatched[0].2.len() <= 80 * 17 * 4);
        assert!(hatched[0]
            .2
            .iter()
            .all(|&(x, y)| x.is_finite() && y.is_finite()));
    }

    // The whole chart as framed: every point drawn or exported is finite and within its bounds.
    let app = app_of_huge_values();
    let mut ui = Ui::new("quick");
    for scalar in [chart::Scalar::LAr, chart::Scalar::CriticLoss] {
        ui.chart.scalar = scalar;
        for marked in [vec![], vec![0, 1, 2]] {
            ui.chart.marked = marked;
            let framed = view::frame(&app, &ui);
            let [lo, hi] = framed.y;
            assert!(lo.is_finite() && hi.is_finite() && lo < hi, "[{lo}, {hi}]");
            let shown = framed.shown;
            let all = shown
                .lines
                .iter()
                .flat_map(|c| c.3.iter())
                .chain(shown.points.iter().flat_map(|p| p.1.iter()))
                .chain(&shown.collided);
            for &(x, y) in all {
                assert!(
                    x.is_finite() && y >= lo && y <= hi,
                    "({x}, {y}) in [{lo}, {hi}]"
                );
            }
            for (_, _, band) in &shown.bands {
                assert!(band.iter().all(|p| p.1.is_finite() && p.2.is_finite()));
            }
        }
    }
}

/// Issue 35: such a chart is drawn (it spun before), at both of the e2e tests' sizes.
#[test]
fn a_chart_of_huge_values_is_drawn() {
    let app = app_of_huge_values();
    let mut ui = Ui::new("quick");
    for (w, h) in [(80, 24), (120, 36)] {
        let s = screen(&app, &ui, w, h);
        assert!(
            s.contains("L-AR per episode") || s.contains("L-AR, 10-ep mean"),
            "{s}"
        );
        assert!(s.contains("e12"), "the axis at the clip: {s}");
        assert!(
            s.contains("1.000e308"),
            "the run panel's number in few columns: {s}"
        );
    }
    ui.chart.marked = vec![0, 1];
    let s = screen(&app, &ui, 120, 36);
    assert!(s.contains("2 runs compared"), "{s}");
}

/// The app with a checked stacking plan of revision 1 (the runtime's work done here).
fn app_with_plan() -> App {
    let mut app = app();
    let load = Msg::Stack(StackMsg::Load {
        scene: Box::new(StackScene::generate(1, 0.002)),
        source: "generated, seed 1".into(),
    });
    let effects = app.update(load);
    crate::app::stack::tests::plan(&mut app, effects);
    app
}

/// Issue 32, item 3: at 80x24 the plan's six rows scroll with their position
/// shown, its title reads whole, a long status wraps with a mark, and `m`
/// holds the status whole.
#[test]
fn at_80x24_the_plan_scrolls_with_its_position_and_the_status_reads_whole() {
    let mut app = app_with_plan();
    let mut ui = Ui::new("quick");
    ui.tab = Tab::Stack;
    let s = screen(&app, &ui, 80, 24);
    assert!(s.contains("HOME -> via red"), "{s}");
    assert!(
        s.contains("plan of revision 1: c confirm, d dispatch ─"),
        "the title whole:\n{s}"
    );
    assert!(
        s.contains("rows 1-5 of 6 ↓ PgUp/PgDn"),
        "the position:\n{s}"
    );
    assert!(!s.contains("via blue -> stack blue"), "{s}");
    ui.on_key(key(KeyCode::PageDown), &app);
    let s = screen(&app, &ui, 80, 24);
    assert!(
        s.contains("via blue -> stack blue") && s.contains("rows 2-6 of 6 ↑"),
        "{s}"
    );
    assert!(!s.contains("HOME -> via red"), "{s}");
    // The whole table at 140x40, no mark.
    let s = screen(&app, &ui, 140, 40);
    assert!(
        s.contains("HOME -> via red") && s.contains("via blue -> stack blue"),
        "{s}"
    );
    assert!(!s.contains("of 6"), "{s}");
    // A long stop reason: wrapped in the status box, whole in `m`.
    let reason = "stopped in trajectory 1 of 6 (HOME -> via red): the arm stopped mid-trajectory after 0.90 s: the operator's e-stop; ran to the end before it: none; not sent: the 5 after it; next: replan, then confirm and dispatch";
    app.stack.as_mut().unwrap().message = crate::app::Said::new(crate::app::Kind::Warning, reason);
    let s = screen(&app, &ui, 80, 24);
    let flat = |s: &str| s.replace(['\n', '│', ' '], "");
    assert!(
        s.contains("the operator's") && s.contains("next: replan, then confirm and dispatch"),
        "{s}"
    );
    ui.on_key(key(KeyCode::Char('m')), &app);
    let all = screen(&app, &ui, 80, 24);
    // The popup's columns only (the tab shows beside it).
    let popup: String = all
        .lines()
        .map(|l| l.chars().skip(3).take(74).collect::<String>())
        .collect();
    assert!(flat(&popup).contains(&flat(reason)), "{all}");
}

/// Issue 32, item 3: the side panel's keys fit at 80 columns (and at 140),
/// and name only what applies: a run followed from disk takes no commands.
#[test]
fn the_side_panel_shows_only_the_keys_that_apply_on_one_line() {
    let mut app = app();
    let ui = Ui::new("quick");
    for (w, h) in [(80, 24), (140, 40)] {
        let s = screen(&app, &ui, w, h);
        assert!(s.contains("spc pause s save x stop h change"), "{s}");
        assert!(s.contains("L-AR"), "{s}");
    }
    let s = screen(&app, &ui, 80, 24);
    let title = s.lines().nth(1).unwrap();
    assert!(
        title.contains(" L-AR, 10-ep mean; ? keys "),
        "a title that fits: {title}"
    );
    let status = s.lines().nth(23).unwrap();
    assert!(
        !status.contains("runs/ib") || status.contains("runs/ibc-s1"),
        "{status}"
    );
    app.runs[0].status = RunStatus::Following;
    let s = screen(&app, &ui, 80, 24);
    assert!(s.contains("following: no commands; e evaluate"), "{s}");
    assert!(!s.contains("s save"), "{s}");
}

/// Issue 32, item 4: the x range fits the runs shown; `l` is the last 100
/// episodes of the furthest; a pan step is a share of the axis.
#[test]
fn the_chart_fits_the_runs_shown_and_pans_by_a_share_of_the_axis() {
    let mut app = app();
    // A live run far longer than the two compared.
    app.runs[2].target = 500;
    let mut ui = Ui::new("quick");
    assert_eq!(
        view::frame(&app, &ui).x,
        [0.0, 500.0],
        "all runs: the longest"
    );
    ui.chart.toggle(0);
    ui.chart.toggle(1);
    assert_eq!(
        view::frame(&app, &ui).x,
        [0.0, 30.0],
        "the two marked: theirs"
    );
    ui.on_key(key(KeyCode::Char('l')), &app);
    assert_eq!(
        view::frame(&app, &ui).x,
        [0.0, 12.0],
        "up to the furthest episode"
    );
    ui.chart.marked.clear();
    ui.chart.episodes = chart::Episodes::Range(234.0, 266.0);
    for _ in 0..10 {
        ui.on_key(key(KeyCode::Char('<')), &app);
    }
    assert_eq!(
        ui.chart.episodes,
        chart::Episodes::Range(0.0, 32.0),
        "25 a press"
    );
}

/// Issue 32, item 4: runs whose folders share a name are named by as much of
/// their path as tells them apart; an agent's seeds are shades of its colour.
#[test]
fn runs_of_one_name_are_told_apart_and_seeds_are_shades_of_their_agent() {
    let mut app = app();
    let preset = Preset::shipped("quick").unwrap();
    app.update(Msg::RunStarted {
        run: 2,
        dir: PathBuf::from("cmp/ibc-s1"),
        agent: AgentKind::Ibc,
        seed: 1,
        preset: Box::new(preset),
        target: 30,
        history: vec![],
    });
    assert_eq!(app.run_name(0), "runs/ibc-s1");
    assert_eq!(app.run_name(2), "cmp/ibc-s1");
    assert_eq!(app.run_name(1), "ibc-s2");
    let mut ui = Ui::new("quick");
    ui.tab = Tab::Runs;
    let s = screen(&app, &ui, 120, 32);
    assert!(s.contains("runs/ibc-s1") && s.contains("cmp/ibc-s1"), "{s}");
    ui.chart.toggle(0);
    ui.chart.toggle(1);
    let colors: Vec<_> = ui
        .chart
        .compared(&app)
        .into_iter()
        .map(|(_, c)| c)
        .collect();
    assert_eq!(
        colors,
        [
            chart::run_color(AgentKind::Ibc, 0),
            chart::run_color(AgentKind::Ibc, 1)
        ]
    );
    assert_ne!(
        chart::run_color(AgentKind::Ibc, 0),
        chart::run_color(AgentKind::Demo, 0)
    );
    let figure = export::figure(&app, &ui);
    assert_eq!(
        figure.bands[0].0, "IBC-DMP ± std",
        "the band names its agent"
    );
}

/// Issue 32, item 4: in a study (`STUDY/runs/ibc-s1`) `P` writes in the study's folder.
#[test]
fn a_studys_chart_is_written_in_the_studys_folder() {
    let mut app = app();
    let preset = Preset::shipped("quick").unwrap();
    app.update(Msg::RunStarted {
        run: 2,
        dir: PathBuf::from("runs/study/runs/demo-s1"),
        agent: AgentKind::Demo,
        seed: 1,
        preset: Box::new(preset),
        target: 30,
        history: vec![],
    });
    let mut ui = Ui::new("quick");
    ui.chart.toggle(2);
    assert_eq!(export::directory(&app, &ui), PathBuf::from("runs/study"));
}

/// Issue 32, items 6 and 8: a refused value is shown beside its field and the
/// form keeps what was typed; a probe outside the test domain is taken, and
/// the Probe tab says which domain it is outside.
#[test]
fn refusals_stay_beside_their_field_and_a_probe_outside_the_domain_is_named() {
    let mut app = app();
    let mut ui = Ui::new("quick");
    ui.on_key(key(KeyCode::Char('o')), &app);
    clear_field(&mut ui, &app);
    type_text(&mut ui, &app, "no/such/dir");
    assert_eq!(ui.on_key(key(KeyCode::Enter), &app), []);
    let form = ui.form.as_ref().expect("the form stays open");
    assert_eq!(form.value("path"), "no/such/dir");
    let s = screen(&app, &ui, 80, 24);
    assert!(s.contains("no such file or directory"), "{s}");
    ui.form = None;

    ui.tab = Tab::Probe;
    ui.on_key(key(KeyCode::Char('t')), &app);
    ui.on_key(key(KeyCode::Tab), &app);
    clear_field(&mut ui, &app);
    type_text(&mut ui, &app, "0.3, 0.3, x");
    ui.on_key(key(KeyCode::Enter), &app);
    let s = screen(&app, &ui, 80, 24);
    let lines: Vec<&str> = s.lines().collect();
    let field = lines
        .iter()
        .position(|l| l.contains("obstacle              0.3"))
        .unwrap();
    assert!(
        lines[field + 2].contains("obstacle \"0.3, 0.3, x\""),
        "beside its field:\n{s}"
    );
    ui.form = None;
    ui.on_key(key(KeyCode::Char('t')), &app);
    clear_field(&mut ui, &app);
    type_text(&mut ui, &app, "0.9,0.9,0.1");
    let msgs = ui.on_key(key(KeyCode::Enter), &app);
    assert!(
        matches!(&msgs[..], [Msg::Probe(ProbeMsg::Set { goal, .. })] if *goal == [0.9, 0.9, 0.1])
    );
    for m in msgs {
        app.update(m);
    }
    let s = screen(&app, &ui, 80, 24);
    assert!(
        s.contains("goal outside the test domain of") && s.contains("paper: x 0.020..0.620, y"),
        "{s}"
    );
}

/// Issue 32, item 8: the help groups its keys, each description in its own
/// column; a Stack scene's absence says what is running.
#[test]
fn the_help_is_grouped_and_the_stack_tab_says_what_is_watched() {
    let app = app();
    let mut ui = Ui::new("quick");
    ui.on_key(key(KeyCode::Char('?')), &app);
    let lines = view_help(80);
    assert!(lines.iter().any(|l| l == "Stack tab"), "{lines:?}");
    let text_column = lines
        .iter()
        .find_map(|l| {
            l.strip_prefix(" 1-5, Tab")
                .map(|rest| 9 + rest.len() - rest.trim_start().len())
        })
        .unwrap();
    for l in &lines {
        let head: String = l.chars().take(text_column).collect();
        assert!(
            !head.starts_with(' ') || head.trim().is_empty() || head.starts_with(" "),
            "{l}"
        );
        assert!(!l.trim_start().starts_with("d dispatch"), "{l}");
    }
    let s = screen(&app, &ui, 140, 40);
    assert!(
        s.contains("Everywhere") && s.contains("Runs (Train and Runs tabs)"),
        "{s}"
    );
    ui.overlay = None;
    ui.tab = Tab::Stack;
    ui.watching = Some(PathBuf::from("frames"));
    let s = screen(&app, &ui, 80, 24);
    assert!(
        s.contains("Watching frames for the gripper camera's frames: none detected yet"),
        "{s}"
    );
    assert!(!s.contains("stack --scene"), "{s}");
    // A frame came and made no scene: not "none detected".
    let mut app = app;
    app.camera = Some(Box::new(crate::detect::watch::Frame::failed(
        std::path::Path::new("frames/f1.png"),
        "the cup is missing".into(),
    )));
    let s = screen(&app, &ui, 80, 24);
    assert!(s.contains("the last one made no scene"), "{s}");
    assert!(s.contains("the cup is missing"), "{s}");
    assert!(!s.contains("none detected yet"), "{s}");
}

fn view_help(width: usize) -> Vec<String> {
    view::help_lines(width)
        .iter()
        .map(|l| l.to_string())
        .collect()
}
