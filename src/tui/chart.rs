//! The Train chart's own state (issue 25): which runs are compared, which
//! scalar is drawn, how it is smoothed and which episodes are shown; and the
//! series it draws, as plain data that `view` renders and the tests check.

use crate::app::{App, Run, RunId};
use crate::rl::agent::AgentKind;
use crate::rl::config::limits::MAX_LOGGED_MAGNITUDE;
use crate::rl::train::EpisodeEvent;
use ratatui::style::Color;

/// Fig. 6 smooths over this many episodes (the run panel and the Runs tab's
/// mean; the chart starts with it as the console's `chart.window`).
pub const SMOOTHING: usize = 10;

/// Moving-average windows (episodes) that `[` and `]` step through.
pub const WINDOWS: [usize; 6] = [1, 5, 10, 20, 50, 100];
/// Exponential smoothing weights (TensorBoard's slider) that `[` and `]` step through.
pub const WEIGHTS: [f64; 7] = [0.0, 0.3, 0.6, 0.8, 0.9, 0.95, 0.99];
/// `l` shows this many of the last episodes.
pub const LAST: usize = 100;
/// The fewest episodes a zoom shows.
const MIN_SPAN: f64 = 10.0;

/// Each agent's family of shades for the compared runs, lightest first: an
/// agent is a hue, its seeds are shades of it (in marking order).
pub fn family(agent: AgentKind) -> [(u8, u8, u8); 4] {
    match agent {
        AgentKind::Ibc => [(110, 200, 255), (30, 140, 220), (0, 90, 170), (0, 55, 120)],
        AgentKind::Demo => [(255, 214, 90), (245, 170, 30), (215, 120, 0), (160, 85, 0)],
        AgentKind::Ddpg => [
            (255, 140, 200),
            (230, 70, 150),
            (180, 30, 110),
            (120, 10, 75),
        ],
        AgentKind::Ebc => [(140, 220, 140), (60, 180, 80), (20, 130, 50), (10, 85, 30)],
        AgentKind::Qfilter => [
            (200, 170, 240),
            (150, 110, 210),
            (105, 65, 170),
            (70, 35, 120),
        ],
    }
}

/// The `shade`-th seed's colour in the agent's family (past four, they repeat).
pub fn run_color(agent: AgentKind, shade: usize) -> Color {
    let (r, g, b) = family(agent)[shade % 4];
    Color::Rgb(r, g, b)
}

/// What the chart plots per episode: what `EpisodeEvent` carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scalar {
    LAr,
    CriticLoss,
    ActorLoss,
    BcLoss,
    MeanQ,
    /// Share of the replay buffer that is demonstration data.
    DemoShare,
    UpdatesPerS,
}

impl Scalar {
    pub const ALL: [Scalar; 7] = [
        Scalar::LAr,
        Scalar::CriticLoss,
        Scalar::ActorLoss,
        Scalar::BcLoss,
        Scalar::MeanQ,
        Scalar::DemoShare,
        Scalar::UpdatesPerS,
    ];

    pub fn label(self) -> &'static str {
        match self {
            Scalar::LAr => "L-AR",
            Scalar::CriticLoss => "critic loss",
            Scalar::ActorLoss => "actor loss",
            Scalar::BcLoss => "BC loss",
            Scalar::MeanQ => "mean Q",
            Scalar::DemoShare => "demo share of replay",
            Scalar::UpdatesPerS => "updates/s",
        }
    }

    /// The episode's value (losses and Q are absent before the first update),
    /// within the chart's bounds (a live run's values are not clipped at read).
    pub fn of(self, e: &EpisodeEvent) -> Option<f64> {
        let v = match self {
            Scalar::LAr => Some(e.l_ar),
            Scalar::CriticLoss => e.critic_loss,
            Scalar::ActorLoss => e.actor_loss,
            Scalar::BcLoss => e.bc_loss,
            Scalar::MeanQ => e.mean_q,
            Scalar::DemoShare => Some(e.replay_demo_share),
            Scalar::UpdatesPerS => Some(e.updates_per_s),
        };
        v.and_then(bounded)
    }

    fn next(self) -> Scalar {
        let i = Scalar::ALL.iter().position(|&s| s == self).unwrap_or(0);
        Scalar::ALL[(i + 1) % Scalar::ALL.len()]
    }
}

/// The episodes the chart shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Episodes {
    All,
    /// The last n, following the runs as they grow.
    Last(usize),
    /// From, to.
    Range(f64, f64),
}

/// The chart's state, kept by the console (`Ui::chart`).
#[derive(Debug, Clone, PartialEq)]
pub struct ChartView {
    /// Runs drawn together, in the order they were marked (their colours).
    pub marked: Vec<RunId>,
    pub scalar: Scalar,
    /// The moving-average window (episodes; 1 is no smoothing).
    pub window: usize,
    /// The exponential smoothing weight, used instead of the window when `ema`.
    pub weight: f64,
    pub ema: bool,
    /// Each run's unsmoothed points drawn too.
    pub raw: bool,
    pub episodes: Episodes,
}

impl Default for ChartView {
    fn default() -> ChartView {
        ChartView {
            marked: Vec::new(),
            scalar: Scalar::LAr,
            window: SMOOTHING,
            weight: 0.6,
            ema: false,
            raw: true,
            episodes: Episodes::All,
        }
    }
}

/// The chart's keys (Train and Runs tabs), as the help lists them.
pub const KEYS: &[(&str, &str)] = &[
    (
        "space a f c",
        "Runs tab: mark the run; its agent's; by filter; clear",
    ),
    (
        "[ ] w r v",
        "chart: smoothing; mean or EMA; raw points; next scalar",
    ),
    (
        "+ - < > 0 l P",
        "chart: zoom; pan; all; last 100 episodes; write SVG and PNG",
    ),
];

impl ChartView {
    /// A chart key: true if it was one (and done).
    pub fn on_key(
        &mut self,
        c: char,
        app: &App,
        selected: Option<&Run>,
        on_runs_tab: bool,
    ) -> bool {
        let extent = Extent::of(&self.shown(app));
        match c {
            ' ' if on_runs_tab => {
                if let Some(r) = selected {
                    self.toggle(r.id);
                }
            }
            'a' => {
                if let Some(agent) = selected.map(|r| r.agent) {
                    self.mark_all(app.runs.iter().filter(|r| r.agent == agent).map(|r| r.id));
                }
            }
            'c' => self.marked.clear(),
            '[' | ']' => self.step_smoothing(c == ']'),
            'w' => self.ema = !self.ema,
            'r' => self.raw = !self.raw,
            '+' | '=' => self.zoom(0.5, extent),
            '-' => self.zoom(2.0, extent),
            '<' | ',' => self.pan(-1.0, extent),
            '>' | '.' => self.pan(1.0, extent),
            '0' => self.episodes = Episodes::All,
            'l' => self.episodes = Episodes::Last(LAST),
            'v' => self.scalar = self.scalar.next(),
            _ => return false,
        }
        true
    }

    pub fn toggle(&mut self, run: RunId) {
        match self.marked.iter().position(|&m| m == run) {
            Some(i) => {
                self.marked.remove(i);
            }
            None => self.marked.push(run),
        }
    }

    /// Marks every one of `runs` not yet marked.
    pub fn mark_all(&mut self, runs: impl IntoIterator<Item = RunId>) {
        for run in runs {
            if !self.marked.contains(&run) {
                self.marked.push(run);
            }
        }
    }

    /// The marked runs still in the core's list, with their colours: each
    /// agent's family, a shade per seed in marking order.
    pub fn compared<'a>(&self, app: &'a App) -> Vec<(&'a Run, Color)> {
        let runs: Vec<&Run> = self.marked.iter().filter_map(|&id| app.run(id)).collect();
        runs.iter()
            .enumerate()
            .map(|(i, r)| {
                let shade = runs[..i].iter().filter(|o| o.agent == r.agent).count();
                (*r, run_color(r.agent, shade))
            })
            .collect()
    }

    /// The run's colour on the chart if it is marked.
    pub fn color_of(&self, app: &App, run: RunId) -> Option<Color> {
        self.compared(app)
            .into_iter()
            .find(|(r, _)| r.id == run)
            .map(|(_, c)| c)
    }

    /// The runs the chart draws: the marked ones, else every run.
    pub fn shown<'a>(&self, app: &'a App) -> Vec<&'a Run> {
        if self.marked.is_empty() {
            app.runs.iter().collect()
        } else {
            self.compared(app).into_iter().map(|(r, _)| r).collect()
        }
    }

    fn step_smoothing(&mut self, more: bool) {
        fn step<T: PartialOrd + Copy>(steps: &[T], now: T, more: bool) -> T {
            let i = steps.iter().position(|&s| s >= now).unwrap_or(0);
            let i = if more {
                (i + 1).min(steps.len() - 1)
            } else {
                i.saturating_sub(1)
            };
            steps[i]
        }
        if self.ema {
            self.weight = step(&WEIGHTS, self.weight, more);
        } else {
            self.window = step(&WINDOWS, self.window, more);
        }
    }

    /// "10-episode mean" or "EMA 0.60", for the title.
    pub fn smoothing_label(&self) -> String {
        if self.ema {
            format!("EMA {:.2}", self.weight)
        } else {
            format!("{}-episode mean", self.window)
        }
    }

    /// The points smoothed as chosen.
    pub fn smooth(&self, points: &[(f64, f64)]) -> Vec<(f64, f64)> {
        if self.ema {
            ema(points, self.weight)
        } else {
            moving_average(points, self.window)
        }
    }

    /// The run's scalar, smoothed.
    pub fn curve(&self, run: &Run) -> Vec<(f64, f64)> {
        self.smooth(&series(run, self.scalar))
    }

    /// The episodes shown, within [0, the furthest target]; the last n end at
    /// the furthest episode reached.
    pub fn bounds(&self, extent: Extent) -> [f64; 2] {
        let x_max = extent.all;
        match self.episodes {
            Episodes::All => [0.0, x_max],
            Episodes::Last(n) => {
                let hi = extent.reached.max(MIN_SPAN).min(x_max);
                [(hi - n as f64).max(0.0), hi]
            }
            Episodes::Range(lo, hi) => [lo.max(0.0), hi.min(x_max).max(lo + 1.0)],
        }
    }

    /// Scales the span shown by `factor` about its middle (all of it at most).
    fn zoom(&mut self, factor: f64, extent: Extent) {
        let x_max = extent.all;
        let [lo, hi] = self.bounds(extent);
        let span = ((hi - lo) * factor).max(MIN_SPAN);
        if span >= x_max {
            self.episodes = Episodes::All;
            return;
        }
        let mid = (lo + hi) / 2.0;
        let lo = (mid - span / 2.0).clamp(0.0, x_max - span);
        self.episodes = Episodes::Range(lo, lo + span);
    }

    /// Moves the span by one step in `direction` (-1 left, 1 right), within
    /// [0, x_max]: a twentieth of all the episodes, between half the span and
    /// the whole span (so that twenty presses cross the axis, and no episode
    /// is skipped).
    fn pan(&mut self, direction: f64, extent: Extent) {
        let x_max = extent.all;
        let [lo, hi] = self.bounds(extent);
        let span = hi - lo;
        if span >= x_max {
            return;
        }
        let step = (x_max / PAN_STEPS).clamp(span / 2.0, span);
        let lo = (lo + direction * step).clamp(0.0, x_max - span);
        self.episodes = Episodes::Range(lo, lo + span);
    }
}

/// Pan presses that cross the whole episode axis (when zoomed in far enough).
pub const PAN_STEPS: f64 = 20.0;

/// The episode axis of the runs shown: the furthest target or episode
/// (`all`, 10 at least) and the furthest episode reached.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extent {
    pub all: f64,
    pub reached: f64,
}

impl Extent {
    pub fn of(runs: &[&Run]) -> Extent {
        let all = runs.iter().map(|r| r.target.max(r.episode())).max();
        let reached = runs.iter().map(|r| r.episode()).max();
        Extent {
            all: all.unwrap_or(1).max(10) as f64,
            reached: reached.unwrap_or(0) as f64,
        }
    }

    /// Every run of the list, targets and episodes alike (the tests' axis).
    pub fn upto(all: f64) -> Extent {
        Extent { all, reached: all }
    }
}

/// (episode, value) of the run's scalar, where it has one.
pub fn series(run: &Run, scalar: Scalar) -> Vec<(f64, f64)> {
    run.events
        .iter()
        .filter_map(|e| scalar.of(e).map(|v| (e.episode as f64, v)))
        .collect()
}

/// Trailing moving average: point i is the mean of the last `window` values up to i.
pub fn moving_average(points: &[(f64, f64)], window: usize) -> Vec<(f64, f64)> {
    let window = window.max(1);
    let mut sum = 0.0;
    points
        .iter()
        .enumerate()
        .map(|(i, &(x, y))| {
            sum += y;
            if i >= window {
                sum -= points[i - window].1;
            }
            (x, sum / (i + 1).min(window) as f64)
        })
        .collect()
}

/// TensorBoard's exponential smoothing, debiased: s_i = w s_{i-1} + (1 - w) y_i
/// from s_0 = 0, shown as s_i / (1 - w^i) so that the first points are not
/// pulled towards 0. Weight 0 gives the points themselves.
pub fn ema(points: &[(f64, f64)], weight: f64) -> Vec<(f64, f64)> {
    let mut last = 0.0;
    let mut debias = 1.0;
    points
        .iter()
        .map(|&(x, y)| {
            last = weight * last + (1.0 - weight) * y;
            debias *= weight;
            (
                x,
                if debias < 1.0 {
                    last / (1.0 - debias)
                } else {
                    y
                },
            )
        })
        .collect()
}

/// The points with x within the bounds.
pub fn within(points: &[(f64, f64)], [lo, hi]: [f64; 2]) -> Vec<(f64, f64)> {
    points
        .iter()
        .copied()
        .filter(|&(x, _)| x >= lo && x <= hi)
        .collect()
}

/// A value the chart can draw: finite, within ±MAX_LOGGED_MAGNITUDE (clipped
/// to it), so that no sum, range or pixel of the chart overflows.
pub fn bounded(v: f64) -> Option<f64> {
    let max = MAX_LOGGED_MAGNITUDE;
    v.is_finite().then(|| v.clamp(-max, max))
}

/// The y-range of the points (5 % padding; a unit around a single value),
/// non-finite ones left out and huge ones clipped: finite and wider than the
/// rounding of its ends, for any input.
pub fn y_range<'a>(points: impl IntoIterator<Item = &'a (f64, f64)>) -> Option<[f64; 2]> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for y in points.into_iter().filter_map(|&(_, y)| bounded(y)) {
        lo = lo.min(y);
        hi = hi.max(y);
    }
    if lo > hi {
        return None;
    }
    let least = if hi > lo { 1e-9 } else { 0.1 };
    // Far above the ends' rounding (1e-16 of their size), so the range never collapses.
    let pad = ((hi - lo) * 0.05)
        .max(least)
        .max(lo.abs().max(hi.abs()) * 1e-9);
    Some([lo - pad, hi + pad])
}

/// Which runs a filter names: `agent=ibc`, `seed=3`, or part of a run's name.
pub fn matching(app: &App, filter: &str) -> Result<Vec<RunId>, String> {
    let filter = filter.trim();
    let test: Box<dyn Fn(&Run) -> bool> = match filter.split_once('=') {
        Some((key, value)) => {
            let value = value.trim();
            match key.trim() {
                "agent" => {
                    let agent: crate::rl::agent::AgentKind = value.parse()?;
                    Box::new(move |r: &Run| r.agent == agent)
                }
                "seed" => {
                    let seed: u64 = value
                        .parse()
                        .map_err(|_| format!("seed {value:?}: expected a whole number"))?;
                    Box::new(move |r: &Run| r.seed == seed)
                }
                other => {
                    return Err(format!(
                        "{other:?}: expected agent=..., seed=... or part of a run's name"
                    ))
                }
            }
        }
        None if filter.is_empty() => {
            return Err("filter: expected agent=ibc, seed=3 or a name".into())
        }
        None => Box::new(move |r: &Run| app.run_name(r.id).contains(filter)),
    };
    let runs: Vec<RunId> = app.runs.iter().filter(|r| test(r)).map(|r| r.id).collect();
    if runs.is_empty() {
        return Err(format!("{filter:?}: no run matches"));
    }
    Ok(runs)
}
