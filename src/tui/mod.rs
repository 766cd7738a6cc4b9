//! The console: one of the two peer views of the host, in the terminal.
//! May import `app`, `arm`, `detect`, `geom`, `rl`, `stack`, `store`, `study` and `util`; never the other view (`web`).
//!
//! The console: a view of the application core in the terminal (ratatui +
//! crossterm). `Ui` holds only what this view needs (tab, selection, forms);
//! keys become core messages; `view::draw` renders `App` and `Ui`.

pub mod chart;
pub mod domain;
pub mod export;
pub mod form;
pub mod text;
pub mod view;

use crate::app::host::{Host, View};
use crate::app::runtime::{Requests, Runtime};
use crate::app::scan::{Scan, ScanMsg};
use crate::app::stack::StackMsg;
use crate::app::{App, EvalMsg, Msg, PolicyChoice, ProbeMsg, ProbeTarget, RunSpec, RunStatus};
use crate::geom::scene::StackScene;
use crate::rl::agent::AgentKind;
use crate::rl::config::{HyperChange, Preset};
use crate::rl::policy::Shipped;
use crate::stack::proposal::Object;
use crate::store::session::Command;

/// "red cube", "the cup", "GOAL".
pub fn object_name(o: &Object) -> String {
    match o {
        Object::Cube(c) => format!("{} cube", c.name()),
        Object::Cup => "the cup".into(),
        Object::Goal => "GOAL".into(),
    }
}
use form::{field, Form, FormKind};
use ratatui::crossterm::event::{
    self, Event as TermEvent, KeyCode, KeyEvent, KeyEventKind, KeyModifiers,
};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The console redraws this often (20 frames/s).
pub const FRAME: Duration = Duration::from_millis(50);
/// The smallest terminal the console lays out for.
pub const MIN_SIZE: (u16, u16) = (80, 24);
/// Test episodes of an evaluation (section VI-F).
pub const EVAL_EPISODES: usize = 100;
/// Probe nudge per key press (m).
pub const NUDGE: f64 = 0.01;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tab {
    Train,
    Runs,
    Eval,
    Probe,
    Stack,
}

impl Tab {
    pub const ALL: [Tab; 5] = [Tab::Train, Tab::Runs, Tab::Eval, Tab::Probe, Tab::Stack];

    pub fn title(self) -> &'static str {
        match self {
            Tab::Train => "Train",
            Tab::Runs => "Runs",
            Tab::Eval => "Eval",
            Tab::Probe => "Probe",
            Tab::Stack => "Stack",
        }
    }

    fn index(self) -> usize {
        Tab::ALL.iter().position(|&t| t == self).unwrap_or(0)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Overlay {
    Help,
    /// Every recent message, whole.
    Messages,
    /// The browser view's URL with its token, whole.
    Url,
}

/// The console's own state.
#[derive(Debug, Clone, PartialEq)]
pub struct Ui {
    pub tab: Tab,
    /// Index into `App::runs`.
    pub selected: usize,
    /// A popup over the tab (any key closes it).
    pub overlay: Option<Overlay>,
    pub form: Option<Form>,
    pub probe_target: ProbeTarget,
    pub quit: bool,
    /// The preset a new-run form starts from.
    pub default_preset: String,
    /// The Train chart: compared runs, scalar, smoothing, episodes shown.
    pub chart: chart::ChartView,
    /// What the chart's last export wrote, or why it failed.
    pub exported: Option<String>,
    /// The browser view's address with its token, once it serves.
    pub web_url: Option<String>,
    /// The URL is to be copied to the terminal's clipboard (OSC 52) at the next draw.
    pub copy_url: bool,
    /// The Stack tab's selected object (red, orange, blue, cup, GOAL) and the one being edited.
    pub stack_selected: usize,
    pub stack_object: Option<Object>,
    /// The generator's last seed (g makes the next scene).
    pub stack_seed: u64,
    /// The Stack tab's trajectories shown (PgUp/PgDn), and a popup's lines.
    pub plan_scroll: text::Scroll,
    pub popup_scroll: text::Scroll,
    /// The folder the camera's frames are watched in (`tui --detect DIR`).
    pub watching: Option<PathBuf>,
}

impl Ui {
    pub fn new(default_preset: impl Into<String>) -> Ui {
        Ui {
            tab: Tab::Train,
            selected: 0,
            overlay: None,
            form: None,
            probe_target: ProbeTarget::Goal,
            quit: false,
            default_preset: default_preset.into(),
            chart: chart::ChartView::default(),
            exported: None,
            web_url: None,
            copy_url: false,
            stack_selected: 0,
            stack_object: None,
            stack_seed: 0,
            plan_scroll: text::Scroll::default(),
            popup_scroll: text::Scroll::default(),
            watching: None,
        }
    }

    /// The selected run's index, kept within the list.
    pub fn selected(&self, app: &App) -> Option<usize> {
        (!app.runs.is_empty()).then(|| self.selected.min(app.runs.len() - 1))
    }

    fn selected_run<'a>(&self, app: &'a App) -> Option<&'a crate::app::Run> {
        self.selected(app).map(|i| &app.runs[i])
    }

    /// One key press: changes this view's state, and the core messages it asks for.
    pub fn on_key(&mut self, key: KeyEvent, app: &App) -> Vec<Msg> {
        if key.kind == KeyEventKind::Release {
            return vec![];
        }
        let ctrl = key.modifiers.contains(KeyModifiers::CONTROL);
        if ctrl && key.code == KeyCode::Char('c') {
            self.quit = true;
            return vec![];
        }
        // The e-stop: one key, on every tab, over every popup and form.
        if key.code == KeyCode::Char('X') {
            self.overlay = None;
            return vec![Msg::Stack(StackMsg::Estop)];
        }
        if self.form.is_some() {
            return self.on_form_key(key, app);
        }
        if let Some(lines) = scroll_lines(key.code).filter(|_| self.overlay.is_some()) {
            self.popup_scroll.by(lines);
            return vec![];
        }
        if self.overlay.take().is_some() {
            return vec![]; // any other key closes a popup
        }
        let run = self.selected_run(app).map(|r| r.id);
        let control = |command| {
            run.map(|run| Msg::Control { run, command })
                .into_iter()
                .collect()
        };
        match key.code {
            KeyCode::Char('q') => self.quit = true,
            KeyCode::Char('?') => {
                self.overlay = Some(Overlay::Help);
                self.popup_scroll = text::Scroll::default();
            }
            KeyCode::Char('m') => {
                // The newest at the bottom, in view.
                self.overlay = Some(Overlay::Messages);
                self.popup_scroll = text::Scroll::at_end();
            }
            KeyCode::Char('u') if self.web_url.is_some() => {
                self.overlay = Some(Overlay::Url);
                self.copy_url = true;
            }
            KeyCode::Tab => self.tab = Tab::ALL[(self.tab.index() + 1) % Tab::ALL.len()],
            KeyCode::BackTab => {
                self.tab = Tab::ALL[(self.tab.index() + Tab::ALL.len() - 1) % Tab::ALL.len()]
            }
            KeyCode::Char(c @ '1'..='5') => self.tab = Tab::ALL[c as usize - '1' as usize],
            _ if self.tab == Tab::Stack => return self.on_stack_key(key, app),
            KeyCode::Char(c)
                if matches!(self.tab, Tab::Train | Tab::Runs)
                    && self
                        .chart
                        .on_key(c, app, self.selected_run(app), self.tab == Tab::Runs) => {}
            KeyCode::Char('P') if matches!(self.tab, Tab::Train | Tab::Runs) => {
                let dir = export::directory(app, self);
                self.exported = Some(match export::write(app, self, &dir) {
                    Ok(svg) => format!("chart written: {} and .png", svg.display()),
                    Err(e) => format!("chart export failed: {e}"),
                });
            }
            KeyCode::Char('f') if matches!(self.tab, Tab::Train | Tab::Runs) => {
                self.form = Some(filter_form())
            }
            KeyCode::Char('n') => self.form = Some(self.new_run_form()),
            KeyCode::Char('o') => self.form = Some(open_form()),
            KeyCode::Char(' ') => return self.pause_or_resume(app),
            KeyCode::Char('p') if self.tab != Tab::Probe => return self.pause_or_resume(app),
            KeyCode::Char('s') => return control(Command::Save),
            KeyCode::Char('x') => return control(Command::Stop),
            KeyCode::Char('h') => {
                if let Some(r) = self.selected_run(app) {
                    self.form = Some(hyper_form(r, &app.run_name(r.id)));
                }
            }
            KeyCode::Char('e') => {
                let policy = match run {
                    Some(id) if self.tab != Tab::Probe => PolicyChoice::Run(id),
                    _ => PolicyChoice::Shipped(Shipped::Paper),
                };
                self.tab = Tab::Eval;
                return vec![evaluate(policy)];
            }
            KeyCode::Char('E') => {
                self.tab = Tab::Eval;
                return vec![evaluate(PolicyChoice::Shipped(Shipped::Paper))];
            }
            _ if self.tab == Tab::Probe => return self.on_probe_key(key, app),
            KeyCode::Up | KeyCode::Char('k') => self.selected = self.selected.saturating_sub(1),
            KeyCode::Down | KeyCode::Char('j') => {
                self.selected = (self.selected + 1).min(app.runs.len().saturating_sub(1))
            }
            _ => {}
        }
        vec![]
    }

    /// Pauses the selected run, or resumes it if paused.
    fn pause_or_resume(&self, app: &App) -> Vec<Msg> {
        let Some(run) = self.selected_run(app) else {
            return vec![];
        };
        let command = match run.status {
            RunStatus::Paused => Command::Resume,
            _ => Command::Pause,
        };
        vec![Msg::Control {
            run: run.id,
            command,
        }]
    }

    fn on_stack_key(&mut self, key: KeyEvent, app: &App) -> Vec<Msg> {
        let stack = app.stack.as_ref();
        let revision = stack.map_or(0, |s| s.plan_revision);
        let msg = match key.code {
            KeyCode::Char('g') => {
                self.stack_seed += 1;
                StackMsg::Load {
                    scene: Box::new(StackScene::generate(self.stack_seed, 0.002)),
                    source: format!("generated, seed {}", self.stack_seed),
                }
            }
            KeyCode::Up | KeyCode::Char('k') => {
                self.stack_selected = self.stack_selected.saturating_sub(1);
                return vec![];
            }
            KeyCode::Down | KeyCode::Char('j') => {
                self.stack_selected = (self.stack_selected + 1).min(4);
                return vec![];
            }
            KeyCode::Char('t') => {
                let Some(s) = stack else { return vec![] };
                let objects = crate::app::stack::objects(&s.board);
                let Some((object, p, _)) = objects.get(self.stack_selected) else {
                    return vec![];
                };
                self.stack_object = Some(*object);
                self.form = Some(Form::new(
                    FormKind::StackEdit,
                    format!(
                        "Move {} (a new revision: confirm again)",
                        object_name(object)
                    ),
                    vec![field(
                        "position",
                        format!("{:.4}, {:.4}, {:.4}", p[0], p[1], p[2]),
                        "x, y, z (m, robot base frame)",
                    )],
                ));
                return vec![];
            }
            KeyCode::PageUp | KeyCode::PageDown => {
                self.plan_scroll
                    .by(if key.code == KeyCode::PageUp { -1 } else { 1 });
                return vec![];
            }
            KeyCode::Char('c') => StackMsg::Confirm { revision },
            KeyCode::Char('d') => StackMsg::Dispatch { revision },
            KeyCode::Char('r') => StackMsg::Replan,
            KeyCode::Char('v' | 'w' | 'V') => {
                return vec![Msg::Scan(scan_key(key.code, &app.scan))]
            }
            _ => return vec![],
        };
        vec![Msg::Stack(msg)]
    }

    fn on_probe_key(&mut self, key: KeyEvent, app: &App) -> Vec<Msg> {
        let nudge = |d: [f64; 3]| {
            Msg::Probe(ProbeMsg::Nudge {
                target: self.probe_target,
                delta: d,
            })
        };
        let msg = match key.code {
            KeyCode::Left => nudge([-NUDGE, 0.0, 0.0]),
            KeyCode::Right => nudge([NUDGE, 0.0, 0.0]),
            KeyCode::Up => nudge([0.0, NUDGE, 0.0]),
            KeyCode::Down => nudge([0.0, -NUDGE, 0.0]),
            KeyCode::PageUp => nudge([0.0, 0.0, NUDGE]),
            KeyCode::PageDown => nudge([0.0, 0.0, -NUDGE]),
            KeyCode::Char('g') => {
                self.probe_target = ProbeTarget::Goal;
                return vec![];
            }
            KeyCode::Char('b') => {
                self.probe_target = ProbeTarget::Obstacle;
                return vec![];
            }
            KeyCode::Char('t') => {
                let p = |v: [f64; 3]| format!("{:.3}, {:.3}, {:.3}", v[0], v[1], v[2]);
                self.form = Some(Form::new(
                    FormKind::Probe,
                    "Probe: goal and obstacle (m, robot base frame)",
                    vec![
                        field("goal", p(app.probe.goal), "x, y, z"),
                        field(
                            "obstacle",
                            p(app.probe.obstacle),
                            "x, y, z of the cylinder's top centre",
                        ),
                    ],
                ));
                return vec![];
            }
            KeyCode::Char('p') => {
                // Cycle: the shipped policy, the policy files, then each run's.
                let all = app.policies();
                let i = all.iter().position(|(_, c)| *c == app.probe.policy);
                let next = i.and_then(|i| all.get(i + 1)).map(|(_, c)| c.clone());
                Msg::Probe(ProbeMsg::Policy(
                    next.unwrap_or(PolicyChoice::Shipped(Shipped::Paper)),
                ))
            }
            KeyCode::Char('r') | KeyCode::Enter => Msg::Probe(ProbeMsg::Set {
                goal: app.probe.goal,
                obstacle: app.probe.obstacle,
            }),
            _ => return vec![],
        };
        vec![msg]
    }

    fn on_form_key(&mut self, key: KeyEvent, app: &App) -> Vec<Msg> {
        let selected = self.selected_run(app).map(|r| r.id);
        let Some(form) = self.form.as_mut() else {
            return vec![];
        };
        match key.code {
            KeyCode::Esc => self.form = None,
            KeyCode::Tab | KeyCode::Down => form.next(),
            KeyCode::BackTab | KeyCode::Up => form.previous(),
            KeyCode::Backspace => form.backspace(),
            KeyCode::Char(c) => form.type_char(c),
            KeyCode::Enter => {
                let submitted = match (form.kind, self.stack_object) {
                    (FormKind::Filter, _) => {
                        chart::matching(app, form.value("filter")).map(|runs| {
                            self.chart.mark_all(runs);
                            vec![]
                        })
                    }
                    (FormKind::StackEdit, Some(object)) => {
                        form::parse_point("position", form.value("position")).map(|position| {
                            vec![Msg::Stack(StackMsg::Edit {
                                object,
                                position,
                                source: "console".into(),
                            })]
                        })
                    }
                    _ => submit(form, app, selected),
                };
                match submitted {
                    Ok(msgs) => {
                        let kind = form.kind;
                        if kind == FormKind::NewRun {
                            // The new runs join the end of the list: show the first.
                            self.selected = app.runs.len();
                            self.tab = Tab::Train;
                        }
                        self.form = None;
                        return msgs;
                    }
                    Err(e) => form.refuse(e),
                }
            }
            _ => {}
        }
        vec![]
    }

    fn new_run_form(&self) -> Form {
        Form::new(
            FormKind::NewRun,
            "Start runs",
            vec![
                field("agent", "ibc", "ibc, demo, ddpg, ebc or qfilter"),
                field("seeds", "1", "e.g. 1, 1-10 or 1,4,7"),
                field("episodes", "", "blank: the preset's train.episodes"),
                field(
                    "preset",
                    self.default_preset.clone(),
                    "a shipped name or a .toml file",
                ),
            ],
        )
    }
}

fn evaluate(policy: PolicyChoice) -> Msg {
    Msg::Eval(EvalMsg::Start {
        policy,
        episodes: EVAL_EPISODES,
        seed: 1,
    })
}

/// The form that marks the runs to compare (f).
fn filter_form() -> Form {
    Form::new(
        FormKind::Filter,
        "Mark the runs to compare",
        vec![field(
            "filter",
            "agent=ibc",
            "agent=..., seed=... or part of a name",
        )],
    )
}

/// The form that opens run directories (o).
fn open_form() -> Form {
    Form::new(
        FormKind::Open,
        "Open run directories",
        vec![field(
            "path",
            "runs",
            "a run, a study's --out, or a folder of runs",
        )],
    )
}

fn hyper_form(run: &crate::app::Run, name: &str) -> Form {
    let current = |f: fn(&crate::rl::config::AgentConfig) -> f64| {
        run.preset
            .as_ref()
            .map(|p| f(&p.agent).to_string())
            .unwrap_or_default()
    };
    Form::new(
        FormKind::Hyper,
        format!("Change {name} from its next episode (blank: unchanged)"),
        vec![
            field(
                "lambda_bc",
                current(|a| a.lambda_bc),
                "weight of the BC term, Eq. (13)",
            ),
            field(
                "action_noise_variance",
                current(|a| a.action_noise_variance),
                "exploration noise",
            ),
            field("actor_lr", current(|a| a.actor_lr), "actor learning rate"),
            field(
                "critic_lr",
                current(|a| a.critic_lr),
                "critic learning rate",
            ),
        ],
    )
}

/// Checks a form and turns it into core messages.
fn submit(form: &Form, app: &App, selected: Option<usize>) -> Result<Vec<Msg>, String> {
    match form.kind {
        FormKind::NewRun => {
            let agent: AgentKind = form.value("agent").parse()?;
            let seeds = form::parse_seeds(form.value("seeds"))?;
            let preset =
                Preset::load(&PathBuf::from(form.value("preset"))).map_err(|e| e.to_string())?;
            let episodes = match form.value("episodes") {
                "" => preset.train.episodes,
                text => match text.parse::<usize>() {
                    Ok(n) if (1..=1_000_000).contains(&n) => n,
                    _ => {
                        return Err(format!(
                            "episodes {text:?}: expected a whole number from 1 to 1000000"
                        ))
                    }
                },
            };
            let specs = seeds
                .into_iter()
                .map(|seed| RunSpec::New {
                    preset: Box::new(preset.clone()),
                    agent,
                    seed,
                    episodes,
                    out: None,
                })
                .collect();
            Ok(vec![Msg::StartRuns(specs)])
        }
        FormKind::Hyper => {
            let run = selected.ok_or("no run selected")?;
            // Only what was edited changes.
            let get = |label: &str| match form.changed(label) {
                Some(text) => form::parse_optional(label, text),
                None => Ok(None),
            };
            let change = HyperChange {
                lambda_bc: get("lambda_bc")?,
                actor_lr: get("actor_lr")?,
                critic_lr: get("critic_lr")?,
                action_noise_variance: get("action_noise_variance")?,
            };
            if change == HyperChange::default() {
                return Err("no value changed (Esc closes the form)".into());
            }
            // Checked here against the run's preset, so that the error stays in the form
            // (the run would refuse it too, after the form had closed).
            if let Some(preset) = app.run(run).and_then(|r| r.preset.as_ref()) {
                preset.with_change(&change).map_err(|e| e.to_string())?;
            }
            Ok(vec![Msg::Control {
                run,
                command: Command::Set(change),
            }])
        }
        FormKind::Open => {
            let path = form.value("path");
            if path.is_empty() {
                return Err("path: expected a directory".into());
            }
            // Checked here, so that the form stays open with what was typed.
            let dir = PathBuf::from(path);
            if !dir.exists() {
                return Err(format!("path {path:?}: no such file or directory"));
            }
            if !dir.is_dir() {
                return Err(format!(
                    "path {path:?}: not a directory (expected a run, a study's --out or a folder of runs)"
                ));
            }
            Ok(vec![Msg::Follow(vec![dir])])
        }
        FormKind::StackEdit => Err("no object chosen".into()),
        FormKind::Filter => Err("the filter is the console's own".into()),
        FormKind::Probe => Ok(vec![Msg::Probe(ProbeMsg::Set {
            goal: form::parse_probe_point("goal", form.value("goal"))?,
            obstacle: form::parse_probe_point("obstacle", form.value("obstacle"))?,
        })]),
    }
}

/// The console until quit: it draws the core's state as `feed` last saw it
/// and sends the keys' messages through `host`. Quitting stops the host (every
/// live run stopped and checkpointed, said on screen while it happens); the
/// terminal is restored on return, on error and on panic. The last state.
pub fn run(host: Host, feed: Feed, ui: &mut Ui) -> std::io::Result<App> {
    let mut terminal = ratatui::try_init()?;
    let result = event_loop(&mut terminal, &host.requests(), &feed, ui);
    let _ = terminal.draw(|f| view::draw_stopping(f, &feed.latest()));
    let app = host.stop();
    ratatui::restore();
    result.map(|()| app)
}

fn event_loop(
    terminal: &mut ratatui::DefaultTerminal,
    requests: &Requests,
    feed: &Feed,
    ui: &mut Ui,
) -> std::io::Result<()> {
    let mut next_frame = Instant::now();
    while !ui.quit {
        let app = feed.latest();
        terminal.draw(|f| view::draw(f, &app, ui))?;
        if std::mem::take(&mut ui.copy_url) {
            if let Some(url) = &ui.web_url {
                copy_to_clipboard(url)?;
                // A terminal that prints the sequence instead of taking it
                // writes over the popup: the next frame is drawn whole.
                terminal.clear()?;
            }
        }
        next_frame += FRAME;
        // Keys until the next frame is due.
        while event::poll(next_frame.saturating_duration_since(Instant::now()))? {
            match event::read()? {
                TermEvent::Key(key) => {
                    for msg in ui.on_key(key, &feed.latest()) {
                        let sent = match msg {
                            // Ahead of everything queued: the arm's flag at once.
                            Msg::Stack(StackMsg::Estop) => requests.estop(),
                            msg => requests.send(msg),
                        };
                        if !sent {
                            ui.quit = true; // the core is gone
                        }
                    }
                    if ui.quit {
                        break;
                    }
                }
                TermEvent::Resize(..) => break,
                _ => {}
            }
        }
        if Instant::now() > next_frame + FRAME {
            // Far behind (a slow terminal): skip frames rather than queue them.
            next_frame = Instant::now();
        }
    }
    Ok(())
}

/// The console's copy of the core's state: taken on the host's thread when
/// something changed, at most once a frame (and once a second for the clock).
#[derive(Clone)]
pub struct Feed(Arc<Mutex<Latest>>);

struct Latest {
    app: Arc<App>,
    changes: u64,
    at: Instant,
}

impl Feed {
    pub fn new(app: &App) -> Feed {
        Feed(Arc::new(Mutex::new(Latest {
            app: Arc::new(app.clone()),
            changes: u64::MAX,
            at: Instant::now(),
        })))
    }

    /// The state as last taken.
    pub fn latest(&self) -> Arc<App> {
        Arc::clone(&self.lock().app)
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Latest> {
        // A view that panicked mid-copy left a whole `Arc`: still usable.
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl View for Feed {
    fn show(&mut self, runtime: &Runtime) {
        let mut latest = self.lock();
        let age = latest.at.elapsed();
        let changed = runtime.changes() != latest.changes;
        if (changed && age >= FRAME) || age >= Duration::from_secs(1) {
            latest.app = Arc::new(runtime.app().clone());
            latest.changes = runtime.changes();
            latest.at = Instant::now();
        }
    }
}

/// Asks the terminal to put `text` on the clipboard (OSC 52; terminals that
/// do not know it ignore it, tmux passes it on with `set-clipboard on`).
fn copy_to_clipboard(text: &str) -> std::io::Result<()> {
    use base64::Engine;
    use std::io::Write;
    let encoded = base64::engine::general_purpose::STANDARD.encode(text);
    let mut out = std::io::stdout().lock();
    write!(out, "\x1b]52;c;{encoded}\x07")?;
    out.flush()
}

/// The lines a popup's scroll key moves (up negative); `None` for other keys.
fn scroll_lines(code: KeyCode) -> Option<isize> {
    match code {
        KeyCode::Up | KeyCode::Char('k') => Some(-1),
        KeyCode::Down | KeyCode::Char('j') => Some(1),
        KeyCode::PageUp => Some(-10),
        KeyCode::PageDown => Some(10),
        _ => None,
    }
}

/// The scan's keys: `v` checks the move to the selected pose and, pressed
/// again on the move shown, confirms it; `w` checks the next pose; `V` saves
/// the tool's pose as a scan pose.
fn scan_key(code: KeyCode, scan: &Scan) -> ScanMsg {
    match (code, &scan.checked) {
        (KeyCode::Char('V'), _) => ScanMsg::Save,
        (KeyCode::Char('w'), _) => ScanMsg::Check {
            pose: scan.next_pose(),
        },
        (_, Some((id, m))) if !scan.running && m.to.name == scan.selected => {
            ScanMsg::Confirm { id: *id }
        }
        _ => ScanMsg::Check {
            pose: scan.selected.clone(),
        },
    }
}

#[cfg(test)]
mod tests;
