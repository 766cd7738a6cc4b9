//! Rendering: `draw` only reads the core's state and the console's own.

use super::chart::{self, Episodes, Extent, Scalar, SMOOTHING};
use super::form::Form;
use super::text::{cut, fit, position, wrap};
use super::{Overlay, Tab, Ui, MIN_SIZE};
use crate::app::{describe, App, EvalJob, EvalStatus, Kind, ProbeTarget, Run, RunStatus, Said};
use crate::arm::Link;
use crate::rl::agent::AgentKind;
use crate::study::report::paper_scores;
use ratatui::layout::{Alignment, Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style, Stylize};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::canvas::{Canvas, Circle, Context, Line as CanvasLine, Points, Rectangle};
use ratatui::widgets::{
    Axis, Block, Cell, Chart, Clear, Dataset, Gauge, GraphType, LegendPosition, Paragraph, Row,
    Table, Tabs, Wrap,
};
use ratatui::Frame;

/// A ± std band of the chart: its name, colour and outline's points.
type BandPoints = (String, Color, Vec<(f64, f64)>);

/// The paper's baseline level of the L-AR score (section VI-D).
const BASELINE: f64 = -8.0;

pub fn agent_color(agent: AgentKind) -> Color {
    match agent {
        AgentKind::Ibc => Color::Cyan,
        AgentKind::Demo => Color::Yellow,
        AgentKind::Ddpg => Color::Magenta,
        AgentKind::Ebc => Color::Green,
        AgentKind::Qfilter => Color::LightBlue,
    }
}

/// What the run is doing, in the page's words: a run read from its
/// directory is "following" (another process writes it, or wrote it).
fn status_text(run: &Run) -> &'static str {
    run.status.label()
}

fn status_color(status: &RunStatus) -> Color {
    match status {
        RunStatus::Running => Color::Green,
        RunStatus::Paused => Color::Yellow,
        RunStatus::Failed(_) => Color::Red,
        RunStatus::Finished => Color::Cyan,
        _ => Color::Gray,
    }
}

pub fn draw(f: &mut Frame, app: &App, ui: &Ui) {
    let area = f.area();
    if area.width < MIN_SIZE.0 || area.height < MIN_SIZE.1 {
        let text = format!(
            "terminal too small: {}x{}, the console needs {}x{} (q quits)",
            area.width, area.height, MIN_SIZE.0, MIN_SIZE.1
        );
        f.render_widget(Paragraph::new(text).wrap(Wrap { trim: true }), area);
        return;
    }
    let [tabs, body, messages, status] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Min(0),
        Constraint::Length(MESSAGE_LINES),
        Constraint::Length(1),
    ])
    .areas(area);
    draw_tabs(f, ui, tabs);
    match ui.tab {
        Tab::Train => draw_train(f, app, ui, body),
        Tab::Runs => draw_runs(f, app, ui, body),
        Tab::Eval => draw_eval(f, app, ui, body),
        Tab::Probe => draw_probe(f, app, ui, body),
        Tab::Stack => draw_stack(f, app, ui, body),
    }
    draw_messages(f, app, messages);
    draw_status(f, app, ui, status);
    if let Some(form) = &ui.form {
        draw_form(f, form, area);
    } else {
        match ui.overlay {
            Some(Overlay::Help) => draw_help(f, ui, area),
            Some(Overlay::Messages) => draw_all_messages(f, app, ui, area),
            Some(Overlay::Url) => draw_url(f, ui, area),
            None => {}
        }
    }
}

/// The message area's height: the last messages, newest at the bottom.
const MESSAGE_LINES: u16 = 2;
/// A message this young (s) is drawn bold: it just came.
const FRESH: f64 = 10.0;

/// The console's style of each kind of message: the one table its views use.
pub(super) fn kind_style(kind: Kind) -> Style {
    Style::new().fg(match kind {
        Kind::Success => Color::Green,
        Kind::Note => Color::Reset,
        Kind::Warning => Color::Yellow,
        Kind::Refusal | Kind::Error => Color::Red,
    })
}

/// A message in its kind's style.
fn said_line(said: &Said) -> Line<'static> {
    Line::from(said.text.clone()).style(kind_style(said.kind))
}

fn notice_line(n: &crate::app::Notice, clock_now: f64) -> Line<'static> {
    let mut style = kind_style(n.kind);
    if clock_now - n.at < FRESH {
        style = style.bold();
    }
    Line::from(vec![
        Span::styled(format!("{} ", clock(n.at)), Style::new().dark_gray()),
        Span::styled(n.text.clone(), style),
    ])
}

/// The last messages (refusals and errors red, what was done green), each one
/// line; `m` shows them whole.
fn draw_messages(f: &mut Frame, app: &App, area: Rect) {
    let shown = app.notices.len().min(area.height as usize);
    let mut lines: Vec<Line> = app.notices[app.notices.len() - shown..]
        .iter()
        .map(|n| notice_line(n, app.clock))
        .collect();
    let width = area.width as usize;
    let newest = lines.len().saturating_sub(1);
    if lines.iter().any(|l| l.width() > width) {
        // Each cut line marked, and the newest says where the rest is.
        for (i, line) in lines.iter_mut().enumerate() {
            let keep = if i == newest {
                width.saturating_sub(9)
            } else {
                width
            };
            if line.width() <= keep && i != newest {
                continue;
            }
            let style = line.spans.last().map_or(Style::new(), |s| s.style);
            let text = cut(&line.to_string(), keep);
            let mut spans = vec![Span::styled(text, style)];
            if i == newest {
                spans.push(Span::styled(" … m: all", Style::new().dark_gray()));
            }
            *line = Line::from(spans);
        }
    }
    f.render_widget(Paragraph::new(lines), area);
}

/// Lines of `text` in `style`, wrapped to `width`; the first starts with
/// `head` (dark), the rest are indented as far.
fn wrapped(head: &str, text: &str, style: Style, width: usize) -> Vec<Line<'static>> {
    let indent = head.chars().count();
    wrap(text, width.saturating_sub(indent).max(1))
        .into_iter()
        .enumerate()
        .map(|(i, part)| {
            let lead = if i == 0 {
                head.to_string()
            } else {
                " ".repeat(indent)
            };
            Line::from(vec![
                Span::styled(lead, Style::new().dark_gray()),
                Span::styled(part, style),
            ])
        })
        .collect()
}

/// Every recent message whole, then what the stack, the scan and the camera
/// say now (their status boxes may be too short to hold it), wrapped to `width`.
fn message_lines(app: &App, ui: &Ui, width: usize) -> Vec<Line<'static>> {
    let mut lines: Vec<Line> = Vec::new();
    if app.notices.is_empty() {
        lines.push(Line::from("no messages yet").dim());
    }
    for n in &app.notices {
        let mut style = kind_style(n.kind);
        if app.clock - n.at < FRESH {
            style = style.bold();
        }
        lines.extend(wrapped(&format!("{} ", clock(n.at)), &n.text, style, width));
    }
    let mut now: Vec<(String, Style)> = Vec::new();
    if let Some(note) = &ui.exported {
        now.push((note.clone(), Style::new()));
    }
    if let Some(s) = &app.stack {
        now.push((s.message.text.clone(), kind_style(s.message.kind)));
    }
    if !app.scan.message.text.is_empty() {
        now.push((
            app.scan.message.text.clone(),
            kind_style(app.scan.message.kind),
        ));
    }
    now.extend(camera_lines(app).into_iter().map(|l| {
        let style = l.spans.first().map_or(l.style, |s| l.style.patch(s.style));
        (l.to_string(), style)
    }));
    if !now.is_empty() {
        lines.push(Line::from(""));
        lines.push(Line::from("now").bold());
        for (text, style) in now {
            lines.extend(wrapped("  ", &text, style, width));
        }
    }
    lines
}

fn draw_all_messages(f: &mut Frame, app: &App, ui: &Ui, area: Rect) {
    let rect = centered(
        area,
        area.width.saturating_sub(4),
        area.height.saturating_sub(4),
    );
    let lines = message_lines(app, ui, rect.width.saturating_sub(2) as usize);
    draw_scrolled(f, ui, rect, " messages, newest last ", lines);
}

/// A popup of `lines` (each at most its inner width) that scrolls with the
/// arrow keys and PgUp/PgDn, its position at the bottom when it is longer.
fn draw_scrolled(f: &mut Frame, ui: &Ui, rect: Rect, title: &str, lines: Vec<Line<'static>>) {
    f.render_widget(Clear, rect);
    let visible = rect.height.saturating_sub(2) as usize;
    let top = ui.popup_scroll.fit(lines.len(), visible);
    let at = position("lines", top, visible, lines.len());
    let bottom = if at.is_empty() {
        " any key closes ".to_string()
    } else {
        format!(" {at}  up/down PgUp/PgDn scroll, other keys close ")
    };
    let bottom = fit(
        &[bottom, format!(" {at} ")],
        rect.width.saturating_sub(2) as usize,
    );
    let shown: Vec<Line> = lines.into_iter().skip(top).take(visible).collect();
    f.render_widget(
        Paragraph::new(shown).block(
            Block::bordered()
                .title(title.to_string())
                .title_bottom(bottom),
        ),
        rect,
    );
}

/// The browser view's URL whole (wrapped), as copied to the clipboard.
fn draw_url(f: &mut Frame, ui: &Ui, area: Rect) {
    let Some(url) = &ui.web_url else { return };
    // On one line where the terminal is wide enough (80 columns are), to select whole.
    let width = (url.len() as u16 + 2).max(40);
    let rect = centered(area, width, 7);
    f.render_widget(Clear, rect);
    f.render_widget(
        Paragraph::new(vec![
            Line::from(url.clone()).bold(),
            Line::from(""),
            Line::from("copied to the clipboard where the terminal allows it (OSC 52); also printed when the console started").dim(),
        ])
        .wrap(Wrap { trim: false })
        .block(
            Block::bordered()
                .title(" browser view (its token confirms plans) ")
                .title_bottom(" any key closes "),
        ),
        rect,
    );
}

/// Shown while quitting: runs are being stopped and checkpointed.
pub fn draw_stopping(f: &mut Frame, app: &App) {
    let live = app.runs.iter().filter(|r| r.status.is_active()).count();
    let text = format!("stopping {live} run(s) and writing their checkpoints ...");
    let area = centered(f.area(), 60, 3);
    f.render_widget(Clear, area);
    f.render_widget(
        Paragraph::new(text).block(Block::bordered().title(" ibc-dmp ")),
        area,
    );
}

fn draw_tabs(f: &mut Frame, ui: &Ui, area: Rect) {
    let titles = Tab::ALL
        .iter()
        .enumerate()
        .map(|(i, t)| format!("{} {}", i + 1, t.title()));
    let [left, right] =
        Layout::horizontal([Constraint::Min(0), Constraint::Length(30)]).areas(area);
    f.render_widget(
        Tabs::new(titles)
            .select(ui.tab as usize)
            .highlight_style(Style::new().bold().reversed())
            .divider("|"),
        left,
    );
    f.render_widget(
        Paragraph::new(Line::from(vec![
            Span::styled(
                " X e-stop ",
                Style::new().bold().fg(Color::White).bg(Color::Red),
            ),
            Span::raw("  ? help  q quit"),
        ]))
        .alignment(Alignment::Right)
        .dark_gray(),
        right,
    );
}

fn draw_status(f: &mut Frame, app: &App, ui: &Ui, area: Rect) {
    let mut spans = vec![];
    match ui.selected(app).map(|i| &app.runs[i]) {
        Some(r) => {
            spans.push(Span::styled(
                format!(" {} ", cut(&app.run_name(r.id), 30)),
                Style::new().bold().reversed(),
            ));
            spans.push(Span::raw(format!(
                " {} | episode {}/{} | ",
                status_text(r),
                r.episode(),
                r.target
            )));
        }
        None => spans.push(Span::raw(" no run (n starts one) | ")),
    }
    // A Gen3's link on every tab: the Stack tab says what it reports.
    let arm = match &app.arm.link {
        Link::Sim => None,
        Link::Connecting => Some(("arm connecting".to_string(), Color::Yellow)),
        // The arm's state named: a state no trajectory is sent in is not "up".
        Link::Up(check) if check.refusal.is_some() => {
            Some((format!("arm not ready: {}", check.state), Color::Yellow))
        }
        Link::Up(check) => Some((format!("arm up, {}", check.state), Color::Green)),
        Link::Busy => Some(("arm running".to_string(), Color::Green)),
        Link::Down { .. } => Some(("arm down".to_string(), Color::Red)),
    };
    if let Some((text, colour)) = arm {
        spans.push(Span::styled(text, Style::new().fg(colour).bold()));
        spans.push(Span::raw(" | "));
    }
    if ui.web_url.is_some() {
        // The token makes the URL too long for a status line: `u` shows it whole.
        spans.push(Span::styled("u: browser URL", Style::new().fg(Color::Cyan)));
        spans.push(Span::raw(" | "));
    }
    spans.push(Span::raw(format!("elapsed {}", clock(app.clock))));
    // The directory where it fits whole (the Runs tab shows it always).
    if let Some(d) = ui.selected(app).and_then(|i| app.runs[i].dir.as_ref()) {
        let dir = format!(" | {}", d.display());
        let used: usize = spans.iter().map(|s| s.width()).sum();
        if used + dir.chars().count() <= area.width as usize {
            spans.push(Span::raw(dir));
        }
    }
    f.render_widget(Paragraph::new(Line::from(spans)), area);
}

/// h:mm:ss
fn clock(seconds: f64) -> String {
    let s = seconds.max(0.0) as u64;
    format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
}

fn draw_train(f: &mut Frame, app: &App, ui: &Ui, area: Rect) {
    let [chart, side] =
        Layout::horizontal([Constraint::Min(40), Constraint::Length(36)]).areas(area);
    draw_lar_chart(f, app, ui, chart);
    draw_run_panel(f, app, ui, side);
}

/// (episode, mean, std) over seeds.
pub(super) type Band = Vec<(f64, f64, f64)>;

/// Per-episode mean and standard deviation of the runs' smoothed curves (Fig. 6's
/// band), at each episode that at least two of the runs have reached.
fn band(curves: &[Vec<(f64, f64)>]) -> Band {
    let mut at: std::collections::BTreeMap<u64, Vec<f64>> = Default::default();
    for &(x, y) in curves.iter().flatten() {
        at.entry(x as u64).or_default().push(y);
    }
    at.into_iter()
        .filter(|(_, v)| v.len() >= 2)
        .map(|(x, v)| {
            let (m, s) = crate::util::stats::mean_std(&v);
            (x as f64, m, s)
        })
        .collect()
}

/// What the chart draws, clipped to the episodes shown.
#[derive(Default)]
pub(super) struct Shown {
    /// Agent bands (hatched): "IBC-DMP ± std", in their agent's colour.
    pub bands: Vec<(String, Color, Band)>,
    /// Unsmoothed points, per colour.
    pub points: Vec<(Color, Vec<(f64, f64)>)>,
    /// Episodes that collided (L-AR only).
    pub collided: Vec<(f64, f64)>,
    pub lines: Vec<Curve>,
    /// Lines at fixed values (paper, baseline), drawn across the chart.
    pub references: Vec<(String, Color, f64)>,
    /// Episodes after which a hyperparameter changed.
    pub changes: Vec<f64>,
}

/// The chart without marks: the selected run's points and curve, each agent's
/// mean of seeds and the selected agent's band (Fig. 6), the paper's levels.
fn selected_run_view(app: &App, ui: &Ui, bounds: [f64; 2]) -> Shown {
    let view = &ui.chart;
    let selected = ui.selected(app).map(|i| &app.runs[i]);
    let mut agents: Vec<AgentKind> = app.runs.iter().map(|r| r.agent).collect();
    agents.sort();
    agents.dedup();
    let mut shown = Shown::default();
    for &agent in &agents {
        let runs: Vec<(&Run, Vec<(f64, f64)>)> = app
            .runs
            .iter()
            .filter(|r| r.agent == agent)
            .map(|r| (r, view.curve(r)))
            .filter(|(_, c)| !c.is_empty())
            .collect();
        let color = agent_color(agent);
        if runs.len() >= 2 {
            let curves: Vec<Vec<(f64, f64)>> = runs.iter().map(|(_, c)| c.clone()).collect();
            let b = band(&curves);
            let mean: Vec<(f64, f64)> = b.iter().map(|&(x, m, _)| (x, m)).collect();
            shown.lines.push(Curve(
                format!("{} mean of {}", agent.label(), runs.len()),
                color,
                true,
                chart::within(&mean, bounds),
            ));
            // Fig. 6 draws one agent per panel: the band only for the selected run's agent.
            if selected.map(|s| s.agent) == Some(agent) {
                shown.bands.push((band_name(agent), color, b));
            }
        }
        let alone = runs.len() == 1;
        for (r, curve) in runs {
            let is_selected = selected.map(|s| s.id) == Some(r.id);
            if alone || is_selected {
                shown.lines.push(Curve(
                    if is_selected {
                        app.run_name(r.id)
                    } else {
                        String::new()
                    },
                    color,
                    is_selected,
                    chart::within(&curve, bounds),
                ));
            }
        }
    }
    if let Some(r) = selected {
        if view.raw {
            let raw = chart::within(&chart::series(r, view.scalar), bounds);
            shown.points.push((Color::Gray, raw));
        }
        if view.scalar == Scalar::LAr {
            let collided: Vec<(f64, f64)> = r
                .events
                .iter()
                .filter(|e| e.collided)
                .filter_map(|e| Some((e.episode as f64, Scalar::LAr.of(e)?)))
                .collect();
            shown.collided = chart::within(&collided, bounds);
            if let Some(paper) = paper_scores(r.agent) {
                shown.references.push((
                    format!("paper mu(L_N) {:.2}", paper.training.mean),
                    Color::White,
                    paper.training.mean,
                ));
            }
        }
        shown.changes = r.changes.iter().map(|(e, _)| *e as f64).collect();
    }
    shown
}

/// A band's name in the legend: whose seeds it is over.
fn band_name(agent: AgentKind) -> String {
    format!("{} ± std", agent.label())
}

/// The chart with marks: each marked run's curve in its own colour, named, and
/// the band of each agent with two marked runs or more.
fn compared_runs_view(app: &App, ui: &Ui, bounds: [f64; 2]) -> Shown {
    let view = &ui.chart;
    let compared = view.compared(app);
    let mut shown = Shown::default();
    let mut agents: Vec<AgentKind> = compared.iter().map(|(r, _)| r.agent).collect();
    agents.sort();
    agents.dedup();
    for agent in agents {
        let curves: Vec<Vec<(f64, f64)>> = compared
            .iter()
            .filter(|(r, _)| r.agent == agent)
            .map(|(r, _)| view.curve(r))
            .collect();
        if curves.len() >= 2 {
            shown
                .bands
                .push((band_name(agent), agent_color(agent), band(&curves)));
        }
    }
    for (r, color) in &compared {
        if view.raw {
            let raw = chart::within(&chart::series(r, view.scalar), bounds);
            shown.points.push((*color, raw));
        }
        shown.lines.push(Curve(
            app.run_name(r.id),
            *color,
            true,
            chart::within(&view.curve(r), bounds),
        ));
        shown
            .changes
            .extend(r.changes.iter().map(|(e, _)| *e as f64));
    }
    shown
}

/// The chart as shown: what it draws, the episodes and the y-range.
pub(super) struct Framed {
    pub shown: Shown,
    pub x: [f64; 2],
    pub y: [f64; 2],
}

/// What the Train chart shows now (drawn here, exported by `export`).
pub(super) fn frame(app: &App, ui: &Ui) -> Framed {
    let view = &ui.chart;
    let bounds = view.bounds(Extent::of(&view.shown(app)));
    let mut shown = if view.marked.is_empty() {
        selected_run_view(app, ui, bounds)
    } else {
        compared_runs_view(app, ui, bounds)
    };
    if view.scalar == Scalar::LAr {
        shown
            .references
            .push(("baseline -8".into(), Color::DarkGray, BASELINE));
    }
    shown.changes.retain(|&x| x >= bounds[0] && x <= bounds[1]);

    // The y-range fits what is shown; the paper's levels count when all episodes are.
    let band_edges: Vec<(f64, f64)> = shown
        .bands
        .iter()
        .flat_map(|(_, _, b)| b.iter())
        .filter(|p| p.0 >= bounds[0] && p.0 <= bounds[1])
        .flat_map(|&(x, m, s)| [(x, m - s), (x, m + s)])
        .collect();
    let reference_points: Vec<(f64, f64)> = match view.episodes {
        Episodes::All => shown.references.iter().map(|r| (0.0, r.2)).collect(),
        _ => vec![],
    };
    let y = chart::y_range(
        shown
            .lines
            .iter()
            .flat_map(|c| c.3.iter())
            .chain(shown.points.iter().flat_map(|p| p.1.iter()))
            .chain(&band_edges)
            .chain(&reference_points),
    )
    .unwrap_or([BASELINE - 1.0, BASELINE + 1.0]);
    shown.references.retain(|r| r.2 >= y[0] && r.2 <= y[1]);

    Framed {
        shown,
        x: bounds,
        y,
    }
}

/// "L-AR per episode (points), 10-episode mean (lines), 2 runs compared".
pub(super) fn chart_title(app: &App, ui: &Ui) -> String {
    let view = &ui.chart;
    format!(
        "{} per episode{}, {} (lines){}",
        view.scalar.label(),
        if view.raw { " (points)" } else { "" },
        view.smoothing_label(),
        if view.marked.is_empty() {
            String::new()
        } else {
            format!(", {} runs compared", view.compared(app).len())
        },
    )
}

/// The chart's title, as long as fits in `width`: the whole, without the
/// keys' hint, then the short names ("L-AR, 10-ep mean, 2 runs").
fn chart_title_fit(app: &App, ui: &Ui, width: usize) -> String {
    let view = &ui.chart;
    let smoothing = if view.ema {
        format!("EMA {:.2}", view.weight)
    } else {
        format!("{}-ep mean", view.window)
    };
    let compared = match view.compared(app).len() {
        0 => String::new(),
        n => format!(", {n} runs"),
    };
    let short = format!(" {}, {smoothing}{compared} ", view.scalar.label());
    fit(
        &[
            format!(" {}; ? keys ", chart_title(app, ui)),
            format!(" {} ", chart_title(app, ui)),
            format!(" {}, {smoothing}{compared}; ? keys ", view.scalar.label()),
            short,
        ],
        width,
    )
}

fn draw_lar_chart(f: &mut Frame, app: &App, ui: &Ui, area: Rect) {
    let view = &ui.chart;
    let inner = area.width.saturating_sub(2) as usize;
    let mut block = Block::bordered().title(chart_title_fit(app, ui, inner));
    if let Some(note) = &ui.exported {
        // The export's path is read whole in `m` too.
        block = block.title_bottom(cut(&format!(" {note} "), inner));
    }
    if app.runs.iter().all(|r| r.events.is_empty()) {
        let text = if app.runs.is_empty() {
            "No runs. n starts one, o opens run directories."
        } else {
            "Waiting for the first episode ..."
        };
        f.render_widget(
            Paragraph::new(text)
                .block(block)
                .alignment(Alignment::Center),
            area,
        );
        return;
    }
    let Framed {
        shown,
        x: bounds,
        y: [y_lo, y_hi],
    } = frame(app, ui);
    // Everything a dataset borrows lives here, for the frame.
    let band_points = hatch(&shown.bands, bounds, [y_lo, y_hi], area);
    let reference_lines: Vec<Curve> = shown
        .references
        .iter()
        .map(|(name, c, y)| {
            Curve(
                name.clone(),
                *c,
                false,
                vec![(bounds[0], *y), (bounds[1], *y)],
            )
        })
        .collect();
    let change_lines: Vec<Vec<(f64, f64)>> = shown
        .changes
        .iter()
        .map(|&x| vec![(x, y_lo), (x, y_hi)])
        .collect();

    let with_collided = view.scalar == Scalar::LAr && view.marked.is_empty();
    let datasets = lar_datasets(
        &shown,
        &band_points,
        &change_lines,
        &reference_lines,
        with_collided,
    );
    // The legend goes where the curves are not.
    let curve_points = shown
        .lines
        .iter()
        .flat_map(|c| c.3.iter())
        .chain(shown.points.iter().flat_map(|p| p.1.iter()));
    let legend_corner = quiet_corner(curve_points, bounds, [y_lo, y_hi]);
    let [x_lo, x_hi] = bounds;
    let x_labels = [x_lo, (x_lo + x_hi) / 2.0, x_hi].map(|v| Span::raw(format!("{v:.0}")));
    let y_labels = [y_lo, (y_lo + y_hi) / 2.0, y_hi].map(|v| Span::raw(axis_number(v)));
    let chart = Chart::new(datasets)
        .block(block)
        .x_axis(
            Axis::default()
                .title("episode")
                .bounds(bounds)
                .labels(x_labels.to_vec())
                .style(Style::new().gray()),
        )
        .y_axis(
            Axis::default()
                .title(view.scalar.label())
                .bounds([y_lo, y_hi])
                .labels(y_labels.to_vec())
                .style(Style::new().gray()),
        )
        .legend_position(Some(legend_corner))
        .hidden_legend_constraints((Constraint::Ratio(1, 2), Constraint::Ratio(1, 2)));
    f.render_widget(chart, area);
}

/// The Train chart's datasets, back to front: agent bands, hyperparameter
/// changes, raw points, collisions (`with_collided`), curves, reference levels.
fn lar_datasets<'a>(
    shown: &'a Shown,
    band_points: &'a [BandPoints],
    change_lines: &'a [Vec<(f64, f64)>],
    reference_lines: &'a [Curve],
    with_collided: bool,
) -> Vec<Dataset<'a>> {
    // Every legend name as wide as the widest, so that each fills its row of
    // the legend's box (a shorter one let the lines behind show through).
    let names = band_points
        .iter()
        .map(|b| b.0.as_str())
        .chain(shown.lines.iter().map(|c| c.0.as_str()))
        .chain(reference_lines.iter().map(|c| c.0.as_str()))
        .chain(["collided", "h change"]);
    let width = names.map(|n| n.chars().count()).max().unwrap_or(0);
    let pad = |name: &str| format!("{name:<width$}");
    let mut datasets = Vec::new();
    for (name, c, pts) in band_points {
        datasets.push(
            Dataset::default()
                .name(pad(name))
                .marker(Marker::Braille)
                .graph_type(GraphType::Scatter)
                .style(Style::new().fg(*c).add_modifier(Modifier::DIM))
                .data(pts),
        );
    }
    for (i, pts) in change_lines.iter().enumerate() {
        let d = Dataset::default()
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(
                Style::new()
                    .fg(Color::LightYellow)
                    .add_modifier(Modifier::DIM),
            )
            .data(pts);
        datasets.push(if i == 0 { d.name(pad("h change")) } else { d });
    }
    for (c, pts) in &shown.points {
        datasets.push(
            Dataset::default()
                .marker(Marker::Dot)
                .graph_type(GraphType::Scatter)
                .style(Style::new().fg(*c))
                .data(pts),
        );
    }
    if with_collided {
        datasets.push(
            Dataset::default()
                .name(pad("collided"))
                .marker(Marker::Dot)
                .graph_type(GraphType::Scatter)
                .style(Style::new().fg(Color::Red))
                .data(&shown.collided),
        );
    }
    for Curve(name, color, bold, pts) in &shown.lines {
        let mut style = Style::new().fg(*color);
        if *bold {
            style = style.add_modifier(Modifier::BOLD);
        }
        let mut d = Dataset::default()
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(style)
            .data(pts);
        if !name.is_empty() {
            d = d.name(pad(name));
        }
        datasets.push(d);
    }
    for Curve(name, color, _, pts) in reference_lines {
        datasets.push(
            Dataset::default()
                .name(pad(name))
                .marker(Marker::Braille)
                .graph_type(GraphType::Line)
                .style(Style::new().fg(*color))
                .data(pts),
        );
    }
    datasets
}

/// -8.0, 0.25 or 1.2e4: a y label of few characters at any scale.
fn axis_number(v: f64) -> String {
    match v.abs() {
        a if a >= 1e4 => format!("{v:.1e}"),
        a if a >= 1.0 || a == 0.0 => format!("{v:.1}"),
        _ => format!("{v:.2}"),
    }
}

/// The bands as columns of braille dots between mean - std and mean + std, one
/// column per dot of the chart's width, interpolated between episodes; at most
/// one dot per dot row of the chart in a column, whatever the values.
pub(super) fn hatch(
    bands: &[(String, Color, Band)],
    [x_lo, x_hi]: [f64; 2],
    [y_lo, y_hi]: [f64; 2],
    area: Rect,
) -> Vec<BandPoints> {
    let dot_rows = area.height.saturating_sub(3).max(1) as usize * 4;
    let step = (y_hi - y_lo) / dot_rows as f64;
    let dot_columns = area.width.saturating_sub(8).max(1) as usize * 2;
    bands
        .iter()
        .map(|(name, c, b)| {
            let mut pts = Vec::new();
            let (Some(first), Some(last)) = (b.first(), b.last()) else {
                return (name.clone(), *c, pts);
            };
            // Every other dot column: a hatch that the curves stay readable through.
            for col in (0..=dot_columns).step_by(2) {
                let x = x_lo + (x_hi - x_lo) * col as f64 / dot_columns as f64;
                if x < first.0 || x > last.0 {
                    continue;
                }
                let j = b.partition_point(|p| p.0 < x).min(b.len() - 1);
                let i = j.saturating_sub(1);
                let w = if b[j].0 > b[i].0 {
                    (x - b[i].0) / (b[j].0 - b[i].0)
                } else {
                    0.0
                };
                let m = b[i].1 * (1.0 - w) + b[j].1 * w;
                let sd = b[i].2 * (1.0 - w) + b[j].2 * w;
                let (from, to) = ((m - sd).max(y_lo), (m + sd).min(y_hi));
                // Counted, not stepped: y += step stands still where step is below y's rounding.
                let dots = ((to - from) / step).floor();
                if dots.is_finite() && dots >= 0.0 {
                    let dots = (dots as usize).min(dot_rows);
                    pts.extend((0..=dots).map(|k| (x, from + k as f64 * step)));
                }
            }
            (name.clone(), *c, pts)
        })
        .collect()
}

/// The corner of the chart (a third of each axis) with the fewest points in it.
fn quiet_corner<'a>(
    points: impl Iterator<Item = &'a (f64, f64)>,
    x: [f64; 2],
    y: [f64; 2],
) -> LegendPosition {
    let corners = [
        (LegendPosition::TopRight, true, true),
        (LegendPosition::TopLeft, false, true),
        (LegendPosition::BottomRight, true, false),
        (LegendPosition::BottomLeft, false, false),
    ];
    let mut counts = [0usize; 4];
    for &(px, py) in points {
        let fx = (px - x[0]) / (x[1] - x[0]);
        let fy = (py - y[0]) / (y[1] - y[0]);
        for (count, &(_, right, top)) in counts.iter_mut().zip(&corners) {
            let in_x = if right {
                fx > 2.0 / 3.0
            } else {
                fx < 1.0 / 3.0
            };
            let in_y = if top { fy > 2.0 / 3.0 } else { fy < 1.0 / 3.0 };
            *count += (in_x && in_y) as usize;
        }
    }
    let best = (0..4).min_by_key(|&i| counts[i]).unwrap_or(0);
    corners[best].0
}

/// A line of the chart: its legend name (empty: none), colour, weight, points.
pub(super) struct Curve(pub String, pub Color, pub bool, pub Vec<(f64, f64)>);

/// A number of the run panel, in few columns at any size (1e308 is 1.000e308).
fn opt(v: Option<f64>, precision: usize) -> String {
    v.map_or("-".into(), |v| match v.abs() {
        a if a >= 1e7 => format!("{v:.precision$e}"),
        _ => format!("{v:.precision$}"),
    })
}

fn draw_run_panel(f: &mut Frame, app: &App, ui: &Ui, area: Rect) {
    let Some(r) = ui.selected(app).map(|i| &app.runs[i]) else {
        f.render_widget(
            Paragraph::new("n: start a run\no: open run directories\n?: help")
                .block(Block::bordered().title(" run ")),
            area,
        );
        return;
    };
    let name = cut(&app.run_name(r.id), area.width.saturating_sub(4) as usize);
    let block = Block::bordered().title(format!(" {name} "));
    let inner = block.inner(area);
    f.render_widget(block, area);
    let [gauge_area, text_area] =
        Layout::vertical([Constraint::Length(1), Constraint::Min(0)]).areas(inner);
    let ratio = if r.target == 0 {
        0.0
    } else {
        (r.episode() as f64 / r.target as f64).min(1.0)
    };
    f.render_widget(
        Gauge::default()
            .ratio(ratio)
            .label(format!("{}/{}", r.episode(), r.target))
            .gauge_style(Style::new().fg(agent_color(r.agent))),
        gauge_area,
    );
    let last = r.events.last();
    let ma = r.moving_average(SMOOTHING).last().map(|p| p.1);
    let kv = |k: &str, v: String| {
        Line::from(vec![
            Span::styled(format!("{k:<13}"), Style::new().gray()),
            Span::raw(v),
        ])
    };
    let mut text = vec![
        Line::from(vec![
            Span::styled(
                r.agent.label(),
                Style::new().fg(agent_color(r.agent)).bold(),
            ),
            Span::raw(format!(" seed {} ", r.seed)),
            Span::styled(status_text(r), Style::new().fg(status_color(&r.status))),
        ]),
        kv("preset", r.preset_name.clone()),
        kv(
            "L-AR",
            format!("{}  (10: {})", opt(last.map(|e| e.l_ar), 3), opt(ma, 3)),
        ),
        kv("episodes/s", opt(r.episodes_per_s(), 2)),
        kv("updates/s", opt(last.map(|e| e.updates_per_s), 0)),
        kv("ETA", r.eta_s().map_or("-".into(), clock)),
        kv("critic loss", opt(last.and_then(|e| e.critic_loss), 3)),
        kv("actor loss", opt(last.and_then(|e| e.actor_loss), 3)),
        kv("BC loss", opt(last.and_then(|e| e.bc_loss), 3)),
        kv("mean Q", opt(last.and_then(|e| e.mean_q), 2)),
        kv(
            "replay",
            last.map_or("-".into(), |e| {
                format!(
                    "{} ({:.0} % demo)",
                    e.replay_size,
                    100.0 * e.replay_demo_share
                )
            }),
        ),
        kv(
            "demo buffer",
            last.map_or("-".into(), |e| e.demo_size.to_string()),
        ),
    ];
    if let Some(p) = &r.preset {
        text.push(kv("lambda_BC", format!("{}", p.agent.lambda_bc)));
        text.push(kv(
            "noise var",
            format!("{}", p.agent.action_noise_variance),
        ));
        text.push(kv(
            "lr a / c",
            format!("{} / {}", p.agent.actor_lr, p.agent.critic_lr),
        ));
    }
    if let Some(m) = &r.message {
        text.push(Line::styled(
            m.clone(),
            Style::new().fg(if matches!(r.status, RunStatus::Failed(_)) {
                Color::Red
            } else {
                Color::Yellow
            }),
        ));
    }
    text.push(Line::styled(run_keys(r), Style::new().dark_gray()));
    f.render_widget(Paragraph::new(text).wrap(Wrap { trim: true }), text_area);
}

/// The keys that apply to the run, in the side panel's 34 columns.
fn run_keys(r: &Run) -> &'static str {
    match r.status {
        RunStatus::Running | RunStatus::Starting => "spc pause s save x stop h change",
        RunStatus::Paused => "spc resume s save x stop h change",
        RunStatus::Queued => "queued: x takes it off",
        RunStatus::Following => "following: no commands; e evaluate",
        _ => "e evaluate its policy",
    }
}

fn draw_runs(f: &mut Frame, app: &App, ui: &Ui, area: Rect) {
    let header = Row::new([
        "", "run", "agent", "seed", "preset", "status", "episode", "L-AR", "10-ep", "ep/s",
    ])
    .style(Style::new().bold().underlined());
    let selected = ui.selected(app);
    let rows = app.runs.iter().enumerate().map(|(i, r)| {
        let ma = r.moving_average(SMOOTHING).last().map(|p| p.1);
        let mark = match ui.chart.color_of(app, r.id) {
            Some(c) => Span::styled("■", Style::new().fg(c)),
            None => Span::raw(" "),
        };
        let row = Row::new([
            Cell::from(mark),
            Cell::from(app.run_name(r.id)),
            Cell::from(Span::styled(
                r.agent.label(),
                Style::new().fg(agent_color(r.agent)),
            )),
            Cell::from(r.seed.to_string()),
            Cell::from(r.preset_name.clone()),
            Cell::from(Span::styled(
                status_text(r),
                Style::new().fg(status_color(&r.status)),
            )),
            Cell::from(format!("{}/{}", r.episode(), r.target)),
            Cell::from(opt(r.events.last().map(|e| e.l_ar), 3)),
            Cell::from(opt(ma, 3)),
            Cell::from(opt(r.episodes_per_s(), 2)),
        ]);
        if Some(i) == selected {
            row.style(Style::new().reversed())
        } else {
            row
        }
    });
    let widths = [
        Constraint::Length(1),
        Constraint::Min(12),
        Constraint::Length(10),
        Constraint::Length(4),
        Constraint::Length(12),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(7),
        Constraint::Length(7),
        Constraint::Length(5),
    ];
    let [table, detail] = Layout::vertical([Constraint::Min(3), Constraint::Length(4)]).areas(area);
    let n = app.runs.len();
    let title = fit(
        &[
            format!(" {n} runs (o opens a run, a study or a folder of runs; space marks one to compare, a its agent's, f by filter, c clears) "),
            format!(" {n} runs (o opens; space marks to compare, a its agent's, f by filter, c clears) "),
            format!(" {n} runs (o opens; space a f c mark to compare) "),
        ],
        table.width.saturating_sub(2) as usize,
    );
    f.render_widget(
        Table::new(rows, widths)
            .header(header)
            .block(Block::bordered().title(title)),
        table,
    );
    let mut lines = vec![];
    if let Some(r) = selected.map(|i| &app.runs[i]) {
        if let Some(d) = &r.dir {
            lines.push(Line::raw(format!("{}", d.display())));
        }
        for (episode, change) in &r.changes {
            lines
                .push(Line::raw(format!("after episode {episode}: {}", describe(change))).yellow());
        }
        if let Some(m) = &r.message {
            lines.push(Line::raw(m.clone()));
        }
    }
    f.render_widget(Paragraph::new(lines).wrap(Wrap { trim: true }), detail);
}

fn draw_eval(f: &mut Frame, app: &App, ui: &Ui, area: Rect) {
    let target = ui.selected(app).map(|i| app.run_name(app.runs[i].id));
    let width = area.width.saturating_sub(2) as usize;
    let hint = match target {
        Some(name) => fit(
            &[
                format!(" e: evaluate {name}'s current policy   E: the shipped policy "),
                format!(" e: evaluate {name}   E: the shipped policy "),
                " e: the selected run   E: the shipped policy ".to_string(),
            ],
            width,
        ),
        None => " E: evaluate the shipped policy ".into(),
    };
    let block = Block::bordered().title(hint);
    let inner = block.inner(area);
    f.render_widget(block, area);
    if app.evals.is_empty() {
        f.render_widget(
            Paragraph::new("100 test-domain episodes without noise, and the fixed-goal case (section VI-E/F), in the background.")
                .wrap(Wrap { trim: true }),
            inner,
        );
        return;
    }
    let mut lines = vec![
        Line::from(eval_columns("", "test L-AR", "collisions", "fixed goal"))
            .bold()
            .underlined(),
    ];
    for job in app.evals.iter().rev() {
        lines.extend(eval_lines(job, width));
    }
    let visible = inner.height as usize;
    if lines.len() > visible {
        // The newest first: older ones go below, said so.
        let more = lines.len() + 1 - visible;
        lines.truncate(visible.saturating_sub(1));
        lines.push(Line::from(format!("... {more} more lines of older evaluations")).dark_gray());
    }
    f.render_widget(Paragraph::new(lines), inner);
}

/// "  ours   -5.657 +- 1.487  3.0 %       -4.987, no collision": the Eval tab's columns.
fn eval_columns(who: &str, l_ar: &str, collisions: &str, fixed: &str) -> String {
    format!("  {who:<6} {l_ar:<17} {collisions:<11} {fixed}")
}

/// One evaluation: its policy named whole, our numbers and the paper's, and
/// the paths' measures (wrapped to `width`).
fn eval_lines(job: &EvalJob, width: usize) -> Vec<Line<'static>> {
    let mut lines: Vec<Line> = wrapped("", &job.label, Style::new().bold(), width);
    match &job.status {
        EvalStatus::Running { done, total } => {
            let bar = 20;
            let filled = if *total == 0 {
                0
            } else {
                (done * bar / total).min(bar)
            };
            let what = if done < total {
                "test episodes".to_string()
            } else {
                "test episodes done; now the fixed-goal case and the paths' measures".into()
            };
            let text = format!(
                "{}{} {done}/{total} {what}",
                "#".repeat(filled),
                ".".repeat(bar - filled)
            );
            lines.extend(wrapped("  ours   ", &text, Style::new(), width));
        }
        EvalStatus::Failed(m) => {
            lines.extend(wrapped("  ours   ", m, kind_style(Kind::Error), width))
        }
        EvalStatus::Done(r) => {
            let fixed = format!(
                "{:.3}, {}",
                r.fixed.l_ar,
                if r.fixed.collided {
                    "collides"
                } else {
                    "no collision"
                }
            );
            lines.push(Line::from(eval_columns(
                "ours",
                &format!("{:.3} +- {:.3}", r.l_ar_mean, r.l_ar_std),
                &format!("{:.1} %", 100.0 * r.collision_rate),
                &fixed,
            )));
            if let Some(p) = &r.paths_mean {
                let mut text = format!(
                    "{:.2} x straight, top {:.2} m, {:.3} m out of the region",
                    p.length_ratio, p.highest_point, p.outside_region
                );
                if let Some(g) = &r.optimality_gap {
                    text += &format!(", gap {:.2}", g.mean);
                }
                if let Some(fp) = r.fixed_path {
                    text += &format!(
                        "; fixed goal {:.2} x, top {:.2} m",
                        fp.length_ratio, fp.highest_point
                    );
                }
                lines.extend(wrapped("  paths  ", &text, Style::new().gray(), width));
            }
        }
    }
    if let Some(p) = job.agent.and_then(paper_scores) {
        let who = job.agent.map(|a| a.label()).unwrap_or("");
        lines.push(
            Line::from(eval_columns(
                "paper",
                &format!("{:.3} +- {:.3}", p.test.mean, p.test.std),
                &format!("{:.1} %", 100.0 * p.collision_rate.mean),
                &format!("{} ({who} in the paper)", p.fixed_goal),
            ))
            .dark_gray(),
        );
    }
    lines
}

fn draw_probe(f: &mut Frame, app: &App, ui: &Ui, area: Rect) {
    let [left, right] =
        Layout::horizontal([Constraint::Length(34), Constraint::Min(30)]).areas(area);
    f.render_widget(
        Paragraph::new(probe_text(app, ui)).block(Block::bordered().title(" probe ")),
        left,
    );
    let [top, side] =
        Layout::vertical([Constraint::Percentage(55), Constraint::Percentage(45)]).areas(right);
    let views = ProbeViews::new(&app.probe);
    views.draw_top(f, top);
    views.draw_side(f, side);
}

/// The probe panel's words: the scene, the policy, the rollout's outcome, the keys.
fn probe_text(app: &App, ui: &Ui) -> Vec<Line<'static>> {
    let p = &app.probe;
    let mark = |t: ProbeTarget| if ui.probe_target == t { "> " } else { "  " };
    let point = |v: [f64; 3]| format!("{:.3} {:.3} {:.3}", v[0], v[1], v[2]);
    let policy = app.policy_name(&p.policy);
    let mut text = vec![
        Line::from(format!(
            "{}goal      {}",
            mark(ProbeTarget::Goal),
            point(p.goal)
        ))
        .fg(Color::Magenta),
        Line::from(format!(
            "{}obstacle  {}",
            mark(ProbeTarget::Obstacle),
            point(p.obstacle)
        ))
        .fg(Color::Yellow),
        Line::from(format!("  policy    {policy}")),
        Line::raw(""),
    ];
    // Taken, but said: the policy never saw such a scene.
    for w in super::domain::probe_warnings(app) {
        text.extend(wrapped("", &w, kind_style(Kind::Warning), 32));
    }
    match (&p.result, &p.error) {
        (_, Some(e)) => text.extend(wrapped("", e, kind_style(Kind::Error), 32)),
        (Some(r), None) => {
            let ep = &r.episode;
            text.push(Line::raw(r.label.clone()).dark_gray());
            text.push(Line::raw(format!("L-AR         {:.3}", ep.l_ar)));
            text.push(Line::raw(format!(
                "final error  {:.1} mm",
                1000.0 * ep.final_error
            )));
            text.push(Line::raw(format!("steps        {}", ep.steps())));
            text.push(Line::raw(format!(
                "path         {:.2} x straight",
                r.metrics.length_ratio
            )));
            text.push(Line::raw(format!(
                "highest      {:.3} m",
                r.metrics.highest_point
            )));
            text.push(if ep.collided {
                Line::raw("COLLIDES").red().bold()
            } else {
                Line::raw("no collision").green()
            });
        }
        (None, None) => text.push(Line::raw("rolling out ...")),
    }
    text.push(Line::raw("arrows x/y, PgUp/PgDn z: 1 cm").dark_gray());
    text.push(Line::raw("g goal  b obstacle  t type").dark_gray());
    text.push(Line::raw("p next policy  e evaluate it").dark_gray());
    text
}

/// The probe's rollout and scene as its top (x-y) and side (x-z) views draw
/// them, each with equal-ish scales.
struct ProbeViews {
    path: Vec<[f64; 3]>,
    path_color: Color,
    start: [f64; 3],
    goal: [f64; 3],
    obstacle: [f64; 3],
    radius: f64,
    /// Bounds on x, y and z.
    xb: [f64; 2],
    yb: [f64; 2],
    zb: [f64; 2],
}

impl ProbeViews {
    fn new(p: &crate::app::Probe) -> ProbeViews {
        let path: Vec<[f64; 3]> = p
            .result
            .as_ref()
            .map(|r| r.episode.positions.clone())
            .unwrap_or_default();
        let collided = p.result.as_ref().is_some_and(|r| r.episode.collided);
        let start = p
            .result
            .as_ref()
            .map_or([0.0, 0.0, 0.05], |r| r.episode.scene.start);
        let radius = 0.035;
        let path_color = if collided { Color::Red } else { Color::Cyan };
        let bounds = |axis: usize, extra: &[f64]| {
            let mut lo = f64::INFINITY;
            let mut hi = f64::NEG_INFINITY;
            for v in path.iter().map(|q| q[axis]).chain(extra.iter().copied()) {
                lo = lo.min(v);
                hi = hi.max(v);
            }
            let pad = ((hi - lo) * 0.08).max(0.05);
            [lo - pad, hi + pad]
        };
        let xb = bounds(
            0,
            &[
                start[0],
                p.goal[0],
                p.obstacle[0] - radius,
                p.obstacle[0] + radius,
                0.0,
                0.6,
            ],
        );
        let yb = bounds(
            1,
            &[
                start[1],
                p.goal[1],
                p.obstacle[1] - radius,
                p.obstacle[1] + radius,
                -0.05,
                0.5,
            ],
        );
        let zb = bounds(2, &[0.0, start[2], p.goal[2], p.obstacle[2]]);
        ProbeViews {
            path,
            path_color,
            start,
            goal: p.goal,
            obstacle: p.obstacle,
            radius,
            xb,
            yb,
            zb,
        }
    }

    /// The path projected on axes `a` (across) and `b` (up).
    fn draw_path(&self, ctx: &mut Context, a: usize, b: usize) {
        for w in self.path.windows(2) {
            ctx.draw(&CanvasLine {
                x1: w[0][a],
                y1: w[0][b],
                x2: w[1][a],
                y2: w[1][b],
                color: self.path_color,
            });
        }
    }

    fn draw_top(&self, f: &mut Frame, area: Rect) {
        let (start, goal, obstacle) = (self.start, self.goal, self.obstacle);
        f.render_widget(
            Canvas::default()
                .block(Block::bordered().title(" top view (x right, y up) "))
                .marker(Marker::Braille)
                .x_bounds(self.xb)
                .y_bounds(self.yb)
                .paint(|ctx| {
                    // The 0.6 m x 0.5 m region of the task.
                    ctx.draw(&Rectangle {
                        x: 0.0,
                        y: -0.0,
                        width: 0.6,
                        height: 0.5,
                        color: Color::DarkGray,
                    });
                    ctx.draw(&Circle {
                        x: obstacle[0],
                        y: obstacle[1],
                        radius: self.radius,
                        color: Color::Yellow,
                    });
                    ctx.layer();
                    self.draw_path(ctx, 0, 1);
                    ctx.draw(&Points::new(&[(start[0], start[1])], Color::White));
                    ctx.print(start[0], start[1], Span::raw("o").white());
                    ctx.print(goal[0], goal[1], Span::raw("x").magenta().bold());
                }),
            area,
        );
    }

    fn draw_side(&self, f: &mut Frame, area: Rect) {
        let (start, goal, obstacle, radius) = (self.start, self.goal, self.obstacle, self.radius);
        let xb = self.xb;
        f.render_widget(
            Canvas::default()
                .block(Block::bordered().title(" side view (x right, z up) "))
                .marker(Marker::Braille)
                .x_bounds(xb)
                .y_bounds(self.zb)
                .paint(|ctx| {
                    ctx.draw(&CanvasLine {
                        x1: xb[0],
                        y1: 0.0,
                        x2: xb[1],
                        y2: 0.0,
                        color: Color::DarkGray,
                    });
                    ctx.draw(&Rectangle {
                        x: obstacle[0] - radius,
                        y: 0.0,
                        width: 2.0 * radius,
                        height: obstacle[2],
                        color: Color::Yellow,
                    });
                    ctx.layer();
                    self.draw_path(ctx, 0, 2);
                    ctx.print(start[0], start[2], Span::raw("o").white());
                    ctx.print(goal[0], goal[2], Span::raw("x").magenta().bold());
                }),
            area,
        );
    }
}

fn centered(area: Rect, width: u16, height: u16) -> Rect {
    let w = width.min(area.width);
    let h = height.min(area.height);
    Rect::new(
        area.x + (area.width - w) / 2,
        area.y + (area.height - h) / 2,
        w,
        h,
    )
}

fn draw_form(f: &mut Frame, form: &Form, area: Rect) {
    let inner = 74usize;
    let error: Vec<String> = form
        .error
        .as_deref()
        .map_or(vec![], |e| wrap(e, inner - 22));
    let height = form.fields.len() as u16 * 2 + 4 + error.len() as u16;
    let rect = centered(area, 76, height);
    f.render_widget(Clear, rect);
    let block = Block::bordered()
        .title(format!(" {} ", form.title))
        .title_bottom(" Enter submit  Tab next  Esc cancel ");
    let mut lines = Vec::new();
    for (i, fl) in form.fields.iter().enumerate() {
        let focused = i == form.focus;
        let cursor = if focused { "_" } else { "" };
        let style = if focused {
            Style::new().bold().fg(Color::Cyan)
        } else {
            Style::new()
        };
        lines.push(Line::from(vec![
            Span::styled(format!("{:<22}", fl.label), style),
            Span::styled(format!("{}{cursor}", fl.value), style.underlined()),
        ]));
        lines.push(Line::styled(
            format!("{:<22}{}", "", fl.hint),
            Style::new().dark_gray(),
        ));
        if i == form.error_at {
            // Refused: why, beside the field it is about.
            for e in &error {
                lines.push(Line::styled(
                    format!("{:<22}{e}", ""),
                    kind_style(Kind::Refusal),
                ));
            }
        }
    }
    f.render_widget(
        Paragraph::new(lines)
            .wrap(Wrap { trim: false })
            .block(block),
        rect,
    );
}

/// The help's groups of keys: (group, [(keys, what they do)]).
type KeyGroup = (&'static str, &'static [(&'static str, &'static str)]);

const HELP: &[KeyGroup] = &[
    (
        "Everywhere",
        &[
            ("1-5, Tab", "switch tab: Train, Runs, Eval, Probe, Stack"),
            (
                "X",
                "e-stop: the arm stops at once (any tab, also in a form)",
            ),
            ("m", "every recent message and the stack's status, whole"),
            ("u", "the browser view's URL with its token"),
            ("?", "these keys (up/down, PgUp/PgDn scroll a popup)"),
            ("q, Ctrl-C", "quit: live runs are stopped and checkpointed"),
        ],
    ),
    (
        "Runs (Train and Runs tabs)",
        &[
            ("up/down, j/k", "select a run"),
            ("space, p", "pause / resume the selected run"),
            ("s", "save a checkpoint of the selected run now"),
            (
                "x",
                "stop the selected run (checkpointed; --resume continues it)",
            ),
            (
                "n",
                "start runs: agent, seeds, episodes, preset (two at once)",
            ),
            (
                "h",
                "change lambda_BC, noise, learning rates of the selected run",
            ),
            (
                "o",
                "open run directories (a run, a study, a folder of runs)",
            ),
            (
                "e / E",
                "evaluate the selected run's policy / the shipped one",
            ),
        ],
    ),
    ("Chart (Train and Runs tabs)", chart::KEYS),
    (
        "Probe tab",
        &[
            ("arrows", "nudge the goal or obstacle 1 cm in x, y"),
            ("PgUp/PgDn", "nudge it 1 cm in z"),
            ("g / b", "choose the goal / the obstacle"),
            ("t", "type both"),
            ("p / e", "next policy / evaluate it"),
        ],
    ),
    (
        "Stack tab",
        &[
            ("g", "generate a new scene"),
            ("up/down, t", "select an object; type its position"),
            ("c / d", "confirm / dispatch the plan shown"),
            ("r", "replan"),
            ("PgUp/PgDn", "scroll the plan's trajectories"),
        ],
    ),
    (
        "Scan (Stack tab, on a Gen3)",
        &[
            ("v", "check the move to the scan pose; v again moves"),
            ("w", "the next scan pose"),
            ("V", "save the tool's pose as a scan pose"),
        ],
    ),
];

/// The help's lines at `width`: each group's name, then its keys in one
/// column and what they do beside them, wrapped within their own column.
pub(super) fn help_lines(width: usize) -> Vec<Line<'static>> {
    let keys_width = HELP
        .iter()
        .flat_map(|(_, keys)| keys.iter())
        .map(|(k, _)| k.chars().count())
        .max()
        .unwrap_or(0)
        + 3;
    let mut lines = Vec::new();
    for (i, (group, keys)) in HELP.iter().enumerate() {
        if i > 0 {
            lines.push(Line::from(""));
        }
        lines.push(Line::from(*group).bold().underlined());
        for (k, what) in keys.iter() {
            let parts = wrap(what, width.saturating_sub(keys_width).max(10));
            for (j, part) in parts.into_iter().enumerate() {
                let key = if j == 0 {
                    format!(" {k}")
                } else {
                    String::new()
                };
                lines.push(Line::from(vec![
                    Span::styled(
                        format!("{key:<keys_width$}"),
                        Style::new().bold().fg(Color::Cyan),
                    ),
                    Span::raw(part),
                ]));
            }
        }
    }
    lines
}

fn draw_help(f: &mut Frame, ui: &Ui, area: Rect) {
    let width = area.width.saturating_sub(4).min(90);
    let lines = help_lines(width.saturating_sub(2) as usize);
    let height = (lines.len() as u16 + 2).min(area.height.saturating_sub(2));
    let rect = centered(area, width, height);
    draw_scrolled(f, ui, rect, " keys ", lines);
}

/// The Stack tab: the scene's proposals, the six planned paths with their
/// verdicts, and a top view of the table.
fn draw_stack(f: &mut Frame, app: &App, ui: &Ui, area: Rect) {
    let Some(s) = &app.stack else {
        draw_no_stack(f, app, ui, area);
        return;
    };
    let [left, right] =
        Layout::horizontal([Constraint::Min(60), Constraint::Length(44)]).areas(area);
    let width = left.width.saturating_sub(2) as usize;
    let mut status: Vec<Line> = wrapped(
        "",
        &arm_line(app, s.running_trajectory()),
        Style::new(),
        width,
    );
    for line in scan_lines(app) {
        let style = line
            .spans
            .first()
            .map_or(line.style, |sp| line.style.patch(sp.style));
        status.extend(wrapped("", &line.to_string(), style, width));
    }
    status.extend(wrapped(
        "",
        &s.message.text,
        kind_style(s.message.kind),
        width,
    ));
    let camera: Vec<Line> = camera_lines(app)
        .into_iter()
        .flat_map(|l| {
            let style = l
                .spans
                .first()
                .map_or(l.style, |sp| l.style.patch(sp.style));
            wrapped("", &l.to_string(), style, width)
        })
        .collect();
    let heights = stack_heights(left.height, camera.len(), status.len());
    let [objects, camera_area, plan, message] =
        Layout::vertical(heights.map(Constraint::Length)).areas(left);
    draw_stack_objects(f, s, ui, objects);
    if !camera.is_empty() {
        draw_lines(f, camera_area, " gripper camera ", camera);
    }
    draw_stack_plan(f, app, s, ui, plan);
    draw_lines(f, message, " status ", status);
    draw_stack_top(f, s, right);
}

/// The Stack tab's left column, top to bottom: the objects' table (all
/// five), the camera's findings, the plan's rows and the status. The plan
/// keeps two rows at least, then the status gets what it needs, then the
/// camera, then the plan its six rows; what is left goes to the status.
fn stack_heights(height: u16, camera_lines: usize, status_lines: usize) -> [u16; 4] {
    const OBJECTS: u16 = 8;
    const PLAN_ALL: u16 = 9;
    const PLAN_LEAST: u16 = 5;
    let objects = OBJECTS.min(height);
    let rest = height - objects;
    let boxed = |n: usize| if n == 0 { 0 } else { n as u16 + 2 };
    let free = rest.saturating_sub(PLAN_LEAST);
    let status = boxed(status_lines.max(1)).min(free);
    let camera = boxed(camera_lines).min(free - status);
    let plan = (rest - status - camera).min(PLAN_ALL);
    [objects, camera, plan, rest - camera - plan]
}

/// Wrapped `lines` in a bordered box; cut with a mark saying where the rest is.
fn draw_lines(f: &mut Frame, area: Rect, title: &str, mut lines: Vec<Line<'static>>) {
    let visible = area.height.saturating_sub(2) as usize;
    if lines.len() > visible && visible > 0 {
        let more = lines.len() + 1 - visible;
        lines.truncate(visible - 1);
        lines.push(Line::from(format!("... {more} more lines: m shows them whole")).dark_gray());
    }
    f.render_widget(
        Paragraph::new(lines).block(Block::bordered().title(title.to_string())),
        area,
    );
}

/// The Stack tab before a scene: what makes one, and what is running (the
/// arm, the scan, a camera folder watched).
fn draw_no_stack(f: &mut Frame, app: &App, ui: &Ui, area: Rect) {
    let text = match (&ui.watching, &app.camera) {
        (Some(dir), None) => format!(
            "Watching {} for the gripper camera's frames: none detected yet. The first frame detected makes the scene here; g generates one meanwhile (section VII-A's placements).",
            dir.display()
        ),
        (Some(dir), Some(_)) => format!(
            "Watching {} for the gripper camera's frames: the last one made no scene (why: below). The next frame that makes one makes the scene here; g generates one meanwhile (section VII-A's placements).",
            dir.display()
        ),
        (None, _) => "No stacking scene yet: g generates one (section VII-A's placements), or start the console with `ibcdmp tui --detect IMAGE|DIR --pose ...` (or `--detect DIR --arm kortex://HOST`, at the pose the arm measures) for the gripper camera's frames.".into(),
    };
    let mut lines = vec![Line::from(text), Line::from(arm_line(app, None))];
    lines.extend(scan_lines(app));
    lines.push(Line::from(""));
    lines.extend(camera_lines(app));
    f.render_widget(
        Paragraph::new(lines)
            .wrap(Wrap { trim: true })
            .block(Block::bordered().title(" stacking ")),
        area,
    );
}

/// The scene's objects: where each is and its proposal's status.
fn draw_stack_objects(f: &mut Frame, s: &crate::app::stack::Stack, ui: &Ui, area: Rect) {
    let rows = crate::app::stack::objects(&s.board)
        .into_iter()
        .enumerate()
        .map(|(i, (o, p, status))| {
            let mark = if i == ui.stack_selected { "> " } else { "  " };
            Row::new(vec![
                format!("{mark}{}", super::object_name(&o)),
                format!("{:.3}", p[0]),
                format!("{:.3}", p[1]),
                format!("{:.3}", p[2]),
                status.to_string(),
            ])
        });
    f.render_widget(
        Table::new(
            rows,
            [
                Constraint::Length(16),
                Constraint::Length(7),
                Constraint::Length(7),
                Constraint::Length(7),
                Constraint::Length(11),
            ],
        )
        .header(Row::new(vec!["object", "x", "y", "z", "status"]).bold())
        .block(Block::bordered().title(format!(
            " scene: revision {}, plan {} ",
            s.board.revision(),
            s.board.plan_status()
        ))),
        area,
    );
}

/// A trajectory's verdict, or what it did on the arm, and its colour.
fn plan_outcome(s: &crate::app::stack::Stack, i: usize) -> (String, Color) {
    let Some(c) = &s.checked else {
        return (String::new(), Color::Reset);
    };
    let (t, v) = (&c.plan.trajectories[i], &c.verdicts[i]);
    let outcome = s.report.as_ref().and_then(|r| r.trajectories.get(i));
    let ran = outcome
        .and_then(|o| o.reaching_error)
        .map_or(String::new(), |e| format!("reached, {:.1} mm", e * 1e3));
    match (&v.refused, outcome.and_then(|o| o.error.as_ref())) {
        (Some(r), _) => (format!("REFUSED: {r}"), Color::Red),
        (None, Some(e)) => (format!("FAULT: {e}"), Color::Red),
        (None, None) if !ran.is_empty() => (ran, Color::Green),
        (None, None) if s.running && s.measured.get(i).is_some_and(|m| !m.is_empty()) => {
            ("running".into(), Color::Yellow)
        }
        (None, None) => match (&t.refined, &t.view) {
            (Some(r), _) => (
                format!("ok, refined (moved up to {:.0} mm)", r.change * 1e3),
                Color::Cyan,
            ),
            (None, Some(view)) => (format!("ok, {view}"), Color::Reset),
            (None, None) => ("ok".into(), Color::Reset),
        },
    }
}

/// The plan's trajectories, each with its checks' verdict or what it did on
/// the arm; the rows scroll (PgUp/PgDn) with their position in the title.
fn draw_stack_plan(f: &mut Frame, app: &App, s: &crate::app::stack::Stack, ui: &Ui, area: Rect) {
    let total = s
        .checked
        .as_ref()
        .map_or(0, |c| c.plan.trajectories.len().min(c.verdicts.len()));
    let visible = area.height.saturating_sub(3) as usize;
    let top = ui.plan_scroll.fit(total, visible);
    // The result column's width: a cut one is read whole in the status and `m`.
    let result_width = area.width.saturating_sub(2 + 26 + 7 + 2) as usize;
    let plan_rows: Vec<Row> = match &s.checked {
        Some(c) => (top..(top + visible).min(total))
            .map(|i| {
                let (text, color) = plan_outcome(s, i);
                Row::new(vec![
                    Cell::from(c.plan.trajectories[i].label.clone()),
                    Cell::from(format!("{:.1} s", c.verdicts[i].duration)),
                    Cell::from(cut(&text, result_width)).style(Style::new().fg(color)),
                ])
            })
            .collect(),
        None => vec![Row::new(vec!["planning ..."])],
    };
    let (current, short) = if s.plan_is_current() {
        ("", "")
    } else {
        (" (out of date)", ", old")
    };
    let r = s.plan_revision;
    let title = fit(
        &[
            format!(
                " plan of revision {r}{current} ({}): c confirm, d dispatch ",
                app.planning_label_of(&s.planning)
            ),
            format!(" plan of revision {r}{current}: c confirm, d dispatch "),
            format!(" plan r{r}{short}: c confirm, d dispatch "),
            format!(" plan r{r}{short}: c, d "),
        ],
        area.width.saturating_sub(2) as usize,
    );
    let at = position("rows", top, visible, total);
    let bottom = if at.is_empty() {
        String::new()
    } else {
        format!(" {at} PgUp/PgDn ")
    };
    f.render_widget(
        Table::new(
            plan_rows,
            [
                Constraint::Length(26),
                Constraint::Length(7),
                Constraint::Min(20),
            ],
        )
        .header(Row::new(vec!["trajectory", "time", "checks / result"]).bold())
        .block(Block::bordered().title(title).title_bottom(bottom)),
        area,
    );
}

/// "arm kortex://192.168.1.10:10000: connected, trajectory 3 of 6".
fn arm_line(app: &App, trajectory: Option<usize>) -> String {
    let running = trajectory.map_or(String::new(), |i| format!(", trajectory {} of 6", i + 1));
    format!("arm {}: {}{running}", app.arm.name, app.arm.link)
}

/// The scan on a Gen3 (the simulated arm carries no camera): the pose
/// selected, the keys, and the move checked or what happened last.
fn scan_lines(app: &App) -> Vec<Line<'static>> {
    use crate::arm::Link;
    let scan = &app.scan;
    if app.arm.link == Link::Sim {
        return Vec::new();
    }
    let keys = match &scan.checked {
        _ if scan.running => "X e-stop".to_string(),
        Some((_, m)) if m.to.name == scan.selected => "v again moves the arm; X withdraws".into(),
        _ => "v check the move, w next pose, V save the tool's pose".into(),
    };
    let mut lines = vec![Line::from(format!("scan pose {}: {keys}", scan.selected)).bold()];
    if !scan.message.text.is_empty() {
        lines.push(said_line(&scan.message));
    }
    lines
}

/// The last camera frame: each object's finding, coloured by how sure it is,
/// and whether it made the scene.
fn camera_lines(app: &App) -> Vec<Line<'static>> {
    use crate::detect::Status;
    let Some(frame) = &app.camera else {
        return Vec::new();
    };
    let mut lines = vec![Line::from(format!("frame {}", frame.source)).bold()];
    if let Some(pose) = &frame.pose {
        lines.push(Line::from(format!("tool at {pose}")).dim());
    }
    for finding in &frame.findings {
        let color = match finding.status {
            Status::Found => Color::Green,
            Status::Doubtful => Color::Yellow,
            Status::Ambiguous | Status::Missing => Color::Red,
        };
        lines.push(Line::from(finding.describe()).style(Style::new().fg(color)));
    }
    if let Err(e) = &frame.scene {
        lines.push(Line::from(e.clone()).style(Style::new().fg(Color::Red)));
    }
    lines
}

/// The table from above: workspace, cubes, cup, GOAL, planned and measured paths.
fn draw_stack_top(f: &mut Frame, s: &crate::app::stack::Stack, area: Rect) {
    use crate::geom::scene::{Colour, WORKSPACE_X, WORKSPACE_Y};
    let scene = s.board.scene();
    let colour = |c: Colour| match c {
        Colour::Red => Color::Red,
        Colour::Orange => Color::LightRed,
        Colour::Blue => Color::Blue,
    };
    let canvas = Canvas::default()
        .block(Block::bordered().title(fit(
            &[" top view (x right, y up) ".into(), " top view ".into()],
            area.width.saturating_sub(2) as usize,
        )))
        .marker(Marker::Braille)
        .x_bounds([WORKSPACE_X[0] - 0.1, WORKSPACE_X[1] + 0.1])
        .y_bounds([WORKSPACE_Y[0] - 0.1, WORKSPACE_Y[1] + 0.1])
        .paint(|ctx| {
            ctx.draw(&Rectangle {
                x: WORKSPACE_X[0],
                y: WORKSPACE_Y[0],
                width: WORKSPACE_X[1] - WORKSPACE_X[0],
                height: WORKSPACE_Y[1] - WORKSPACE_Y[0],
                color: Color::DarkGray,
            });
            if let Some(c) = &s.checked {
                for (t, v) in c.plan.trajectories.iter().zip(&c.verdicts) {
                    let color = if v.refused.is_some() {
                        Color::Red
                    } else {
                        Color::Gray
                    };
                    let points: Vec<(f64, f64)> =
                        t.positions.iter().map(|p| (p[0], p[1])).collect();
                    ctx.draw(&Points {
                        coords: &points,
                        color,
                    });
                }
            }
            for m in &s.measured {
                let points: Vec<(f64, f64)> = m.iter().map(|(_, p)| (p[0], p[1])).collect();
                ctx.draw(&Points {
                    coords: &points,
                    color: Color::Green,
                });
            }
            ctx.layer();
            let cup = &scene.cup;
            ctx.draw(&Circle {
                x: cup.base[0],
                y: cup.base[1],
                radius: cup.radius,
                color: Color::White,
            });
            for c in &scene.cubes {
                let h = c.edge / 2.0;
                ctx.draw(&Rectangle {
                    x: c.top[0] - h,
                    y: c.top[1] - h,
                    width: c.edge,
                    height: c.edge,
                    color: colour(c.colour),
                });
            }
            ctx.print(
                scene.goal[0],
                scene.goal[1],
                Span::styled("G", Style::new().bold().fg(Color::Green)),
            );
            ctx.print(
                crate::stack::plan::HOME[0],
                crate::stack::plan::HOME[1],
                Span::styled("H", Style::new().bold().fg(Color::Yellow)),
            );
        });
    f.render_widget(canvas, area);
}
