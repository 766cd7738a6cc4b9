//! The project's figures: Fig. 6 (L-AR training curves, one panel per agent), an overlay of
//! the agents' mean curves, Fig. 7 (the fixed-goal trajectories of every policy, 3-D), and
//! box plots of numbered groups (Figs. 9 and 10, the stacking trials).
//!
//! Each figure is drawn by one function generic over the plotters backend and rendered
//! twice: to SVG, where text is left to the viewer, and to PNG, where text is rasterised
//! with a TrueType font found through fontconfig. Titles, legends and panel headings are
//! placed by hand instead of with plotters' captions and series legends, because those
//! measure text with the system font and would make the SVG depend on one too.

use crate::rl::agent::AgentKind;
use crate::rl::paths::PathMetrics;
use crate::rl::task::Scene;
use crate::util::fsutil::write_atomic;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::{Path, PathBuf};

/// Pixel size of every figure but the box plots, which widen with their groups.
pub const SIZE: (u32, u32) = (1200, 800);
/// Fig. 6 is smoothed over 10 episodes.
pub const SMOOTHING_WINDOW: usize = 10;
/// "The L-AR scores of all agents start from an approximate level -8" (section VI-D).
pub const PAPER_BASELINE: f64 = -8.0;

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("{path}: {cause}")]
    Io { path: String, cause: std::io::Error },
    #[error(
        "{path}: cannot render text, no usable system font was found ({message}); \
         install a TrueType font such as fonts-dejavu-core (the SVG figures need none)"
    )]
    Font { path: String, message: String },
    #[error("{path}: drawing failed: {message}")]
    Draw { path: String, message: String },
}

/// One agent's training curves summarised over seeds, per episode (Fig. 6).
#[derive(Debug, Clone, PartialEq)]
pub struct CurveBand {
    pub agent: AgentKind,
    pub seeds: usize,
    /// Mean over seeds of the smoothed L-AR, per episode.
    pub mean: Vec<f64>,
    /// Population standard deviation over seeds of the smoothed L-AR, per episode.
    pub std: Vec<f64>,
}

impl CurveBand {
    /// Smooths each seed's curve with a trailing moving average of `window` episodes, then
    /// takes mean and std over the seeds that reached each episode (as Spinning Up's
    /// plotter smooths each run before averaging). Non-finite values are left out.
    pub fn from_curves(agent: AgentKind, curves: &[&[f64]], window: usize) -> CurveBand {
        let smoothed: Vec<Vec<f64>> = curves.iter().map(|c| moving_average(c, window)).collect();
        let episodes = smoothed.iter().map(Vec::len).max().unwrap_or(0);
        let (mut mean, mut std) = (Vec::with_capacity(episodes), Vec::with_capacity(episodes));
        for i in 0..episodes {
            let values: Vec<f64> = smoothed
                .iter()
                .filter_map(|c| c.get(i).copied())
                .filter(|v| v.is_finite())
                .collect();
            let (m, s) = crate::util::stats::mean_std(&values);
            mean.push(m);
            std.push(s);
        }
        CurveBand {
            agent,
            seeds: curves.len(),
            mean,
            std,
        }
    }
}

/// Trailing moving average: element i is the mean of the finite values among the last
/// `window` elements up to i (NaN if there are none).
pub fn moving_average(values: &[f64], window: usize) -> Vec<f64> {
    let window = window.max(1);
    (0..values.len())
        .map(|i| {
            let recent = &values[(i + 1).saturating_sub(window)..=i];
            let finite: Vec<f64> = recent.iter().copied().filter(|v| v.is_finite()).collect();
            if finite.is_empty() {
                f64::NAN
            } else {
                finite.iter().sum::<f64>() / finite.len() as f64
            }
        })
        .collect()
}

/// One policy's fixed-goal trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub seed: u64,
    pub positions: Vec<[f64; 3]>,
    pub collided: bool,
}

/// One agent's panel of Fig. 7.
#[derive(Debug, Clone, PartialEq)]
pub struct FixedGoalPanel {
    pub agent: AgentKind,
    pub scene: Scene,
    pub trajectories: Vec<Trajectory>,
}

/// What to draw.
#[derive(Debug, Clone, Copy)]
pub enum Figure<'a> {
    /// Fig. 6: one panel per agent, mean ± std band, shared y-axis.
    LarCurves(&'a [CurveBand]),
    /// All agents' mean curves in one chart.
    LarOverlay(&'a [CurveBand]),
    /// Fig. 7: one 3-D panel per agent.
    FixedGoal {
        panels: &'a [FixedGoalPanel],
        obstacle_radius: f64,
    },
    /// Figs. 9 and 10: a box per group, one panel per series.
    Boxes(&'a BoxPlot),
    /// The console's Train chart as shown (issue 25).
    Chart(&'a ChartFigure),
}

/// A named curve: (name, colour, (episode, value) points).
pub type NamedCurve = (String, RGBColor, Vec<(f64, f64)>);
/// A shaded band: (colour, (episode, mean, std)).
/// A band's name (whose seeds it is over), colour and (x, mean, std) points.
pub type ShadedBand = (String, RGBColor, Vec<(f64, f64, f64)>);

/// A chart of named curves over episodes, as the console showed it: its
/// episodes and y-range, agent bands, raw points, reference levels and the
/// episodes after which a hyperparameter changed.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ChartFigure {
    pub title: String,
    pub y_label: String,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
    pub curves: Vec<NamedCurve>,
    pub bands: Vec<ShadedBand>,
    pub points: Vec<(RGBColor, Vec<(f64, f64)>)>,
    pub references: Vec<(String, f64)>,
    pub changes: Vec<f64>,
}

impl Figure<'_> {
    /// Pixel size: box plots get about 13 px per group and 560 px per panel.
    pub fn size(&self) -> (u32, u32) {
        match self {
            Figure::Boxes(plot) => {
                let groups = plot
                    .panels
                    .iter()
                    .map(|p| p.groups.len())
                    .max()
                    .unwrap_or(0);
                let panels = plot.panels.len().max(1) as u32;
                (
                    (260 + 13 * groups as u32).clamp(SIZE.0, 2400),
                    130 + 560 * panels,
                )
            }
            _ => SIZE,
        }
    }
}

/// A box plot of numbered groups (x = 1, 2, ...), one panel per series, sharing the y-axis.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxPlot {
    pub title: String,
    pub x_desc: String,
    pub y_desc: String,
    pub panels: Vec<BoxPanel>,
    /// Horizontal lines across every panel.
    pub references: Vec<Reference>,
    /// The y-axis goes no lower than this (0 for distances).
    pub y_floor: Option<f64>,
    /// What a muted group stands for, in the legend ("refused: the planned paths, not run").
    pub muted: String,
}

#[derive(Debug, Clone, PartialEq)]
pub struct BoxPanel {
    pub heading: String,
    /// Group k is drawn at x = k + 1.
    pub groups: Vec<BoxGroup>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct BoxGroup {
    pub values: Vec<f64>,
    /// Values of another kind than the rest's (planned, not measured): drawn grey on a
    /// shaded column, with a cross at the bottom, so they are seen and not mistaken.
    pub muted: bool,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    pub value: f64,
    pub label: String,
    /// Drawn like Fig. 6's baseline (grey) rather than as a threshold (coloured).
    pub baseline: bool,
}

/// A box as matplotlib draws one: quartiles interpolated linearly, whiskers at the
/// furthest values within 1.5 IQR of the box, the values beyond them outliers.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxStats {
    pub q1: f64,
    pub median: f64,
    pub q3: f64,
    pub low: f64,
    pub high: f64,
    pub outliers: Vec<f64>,
}

impl BoxStats {
    /// Of the finite values; None if there are none.
    pub fn of(values: &[f64]) -> Option<BoxStats> {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let q = |p: f64| crate::util::stats::quantile(&v, p);
        let (q1, median, q3) = (q(0.25), q(0.5), q(0.75));
        let reach = 1.5 * (q3 - q1);
        let inside = || {
            v.iter()
                .copied()
                .filter(|x| (q1 - reach..=q3 + reach).contains(x))
        };
        let low = inside().fold(q1, f64::min);
        let high = inside().fold(q3, f64::max);
        let outliers = v
            .iter()
            .copied()
            .filter(|x| *x < low || *x > high)
            .collect();
        Some(BoxStats {
            q1,
            median,
            q3,
            low,
            high,
            outliers,
        })
    }
}

/// The colour of an agent, the same in every figure.
pub fn agent_colour(agent: AgentKind) -> RGBColor {
    match agent {
        AgentKind::Ibc => RGBColor(31, 119, 180),
        AgentKind::Demo => RGBColor(44, 160, 44),
        AgentKind::Ddpg => RGBColor(255, 127, 14),
        AgentKind::Ebc => RGBColor(148, 103, 189),
        AgentKind::Qfilter => RGBColor(140, 86, 75),
    }
}

const INK: RGBColor = RGBColor(30, 30, 30);
const GRID: RGBColor = RGBColor(225, 225, 225);
const SAFE: RGBColor = RGBColor(30, 90, 210);
const COLLIDED: RGBColor = RGBColor(214, 39, 40);
const START: RGBColor = RGBColor(20, 40, 200);
const GOAL: RGBColor = RGBColor(128, 0, 170);
const OBSTACLE: RGBColor = RGBColor(222, 170, 0);

/// Renders `figure` to an SVG file (written atomically). Needs no system font.
pub fn write_svg(figure: &Figure, path: &Path) -> Result<(), PlotError> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, figure.size()).into_drawing_area();
        draw(figure, &root).map_err(|e| draw_error(path, e))?;
        root.present().map_err(|e| draw_error(path, e))?;
    }
    write_atomic(path, svg.as_bytes()).map_err(|cause| io_error(path, cause))
}

/// Renders `figure` to a PNG file (written atomically). Needs a system TrueType font.
pub fn write_png(figure: &Figure, path: &Path) -> Result<(), PlotError> {
    check_font().map_err(|message| PlotError::Font {
        path: path.display().to_string(),
        message,
    })?;
    // plotters encodes the PNG only into a file of its own: render beside the target, then
    // move the bytes into place atomically.
    let scratch = scratch_path(path)?;
    let result = (|| {
        {
            let root = BitMapBackend::new(&scratch, figure.size()).into_drawing_area();
            draw(figure, &root).map_err(|e| draw_error(path, e))?;
            root.present().map_err(|e| draw_error(path, e))?;
        }
        let bytes = std::fs::read(&scratch).map_err(|cause| io_error(&scratch, cause))?;
        write_atomic(path, &bytes).map_err(|cause| io_error(path, cause))
    })();
    let _ = std::fs::remove_file(&scratch);
    result
}

/// Whether plotters can measure text with a system sans-serif font.
pub fn check_font() -> Result<(), String> {
    FontDesc::new(FontFamily::SansSerif, 20.0, FontStyle::Normal)
        .box_size("L-AR 0.5")
        .map(|_| ())
        .map_err(|e| e.to_string())
}

fn scratch_path(path: &Path) -> Result<PathBuf, PlotError> {
    let name = path.file_name().ok_or_else(|| PlotError::Draw {
        path: path.display().to_string(),
        message: "not a file path".into(),
    })?;
    // The image encoder picks the format from the extension, so keep ".png" last.
    Ok(path.with_file_name(format!(
        ".{}.{}.render.png",
        name.to_string_lossy(),
        std::process::id()
    )))
}

fn io_error(path: &Path, cause: std::io::Error) -> PlotError {
    PlotError::Io {
        path: path.display().to_string(),
        cause,
    }
}

fn draw_error<E: std::error::Error + Send + Sync>(
    path: &Path,
    e: DrawingAreaErrorKind<E>,
) -> PlotError {
    let message = e.to_string();
    let path = path.display().to_string();
    // plotters' DrawingErrorKind is not re-exported, so recognise its font variant by text.
    if message.contains("Font loading error") {
        PlotError::Font { path, message }
    } else {
        PlotError::Draw { path, message }
    }
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn draw<DB: DrawingBackend>(figure: &Figure, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    match *figure {
        Figure::LarCurves(bands) => draw_lar_curves(root, bands),
        Figure::LarOverlay(bands) => draw_lar_overlay(root, bands),
        Figure::FixedGoal {
            panels,
            obstacle_radius,
        } => draw_fixed_goal(root, panels, obstacle_radius),
        Figure::Boxes(plot) => draw_boxes(root, plot),
        Figure::Chart(chart) => draw_chart(root, chart),
    }
}

fn text_style(size: f64) -> TextStyle<'static> {
    TextStyle::from(("sans-serif", size).into_font()).color(&INK)
}

fn centred(size: f64) -> TextStyle<'static> {
    text_style(size).pos(Pos::new(HPos::Center, VPos::Center))
}

fn left(size: f64) -> TextStyle<'static> {
    text_style(size).pos(Pos::new(HPos::Left, VPos::Center))
}

/// Rows and columns for `n` panels: a row up to three, 2x2 for four, then rows of three.
fn grid(n: usize) -> (usize, usize) {
    match n {
        0 | 1 => (1, 1),
        2 | 3 => (1, n),
        4 => (2, 2),
        _ => (n.div_ceil(3), 3),
    }
}

/// "(a)", "(b)", ... as in the paper's subfigures.
fn panel_letter(index: usize) -> char {
    (b'a' + (index % 26) as u8) as char
}

/// Draws a heading centred in a strip at the top of `area`, returning the rest.
fn with_heading<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    height: u32,
    heading: &str,
    size: f64,
) -> Result<DrawingArea<DB, Shift>, DrawingAreaErrorKind<DB::ErrorType>> {
    let (w, _) = area.dim_in_pixel();
    let (head, rest) = area.split_vertically(height);
    head.draw(&Text::new(
        heading.to_string(),
        (w as i32 / 2, height as i32 / 2),
        centred(size),
    ))?;
    Ok(rest)
}

/// The y-range shared by all panels: every band and the baseline, with a margin.
fn common_y_range(bands: &[CurveBand]) -> (f64, f64) {
    let (mut lo, mut hi) = (PAPER_BASELINE, PAPER_BASELINE);
    for band in bands {
        for (m, s) in band.mean.iter().zip(&band.std) {
            if m.is_finite() && s.is_finite() {
                lo = lo.min(m - s);
                hi = hi.max(m + s);
            }
        }
    }
    let pad = ((hi - lo) * 0.06).max(0.25);
    (lo - pad, hi + pad)
}

fn x_extent(bands: &[CurveBand]) -> f64 {
    bands.iter().map(|b| b.mean.len()).max().unwrap_or(0).max(1) as f64
}

/// Ticks without trailing zeros ("-8", "-7.5", "0.25").
fn tick(v: f64) -> String {
    let s = format!("{v:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

/// (episode, value) points of a band, episodes counted from 1, non-finite ones left out.
fn band_points(band: &CurveBand) -> Vec<(f64, f64, f64)> {
    band.mean
        .iter()
        .zip(&band.std)
        .enumerate()
        .filter(|(_, (m, s))| m.is_finite() && s.is_finite())
        .map(|(i, (m, s))| ((i + 1) as f64, *m, *s))
        .collect()
}

type CurveChart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// Axes over episodes `x` of the scalar `y_label` in `y`.
fn curve_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    (x_lo, x_hi): (f64, f64),
    (y_lo, y_hi): (f64, f64),
    y_label: &str,
) -> Result<CurveChart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut chart = ChartBuilder::on(area)
        .margin_top(6)
        .margin_right(22)
        .margin_left(8)
        .margin_bottom(4)
        .x_label_area_size(52)
        .y_label_area_size(66)
        .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)?;
    chart
        .configure_mesh()
        .light_line_style(TRANSPARENT)
        .bold_line_style(GRID)
        .axis_style(INK.mix(0.8))
        .x_labels(6)
        .y_labels(7)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| tick(*v))
        .label_style(text_style(15.0))
        .axis_desc_style(text_style(18.0))
        .x_desc("episode")
        .y_desc(y_label)
        .draw()?;
    Ok(chart)
}

fn draw_baseline<DB: DrawingBackend>(chart: &mut CurveChart<DB>, episodes: f64) -> DrawResult<DB> {
    chart.draw_series(DashedLineSeries::new(
        vec![(0.0, PAPER_BASELINE), (episodes, PAPER_BASELINE)],
        9,
        6,
        INK.mix(0.55).stroke_width(1),
    ))?;
    chart.draw_series(std::iter::once(
        EmptyElement::at((episodes, PAPER_BASELINE))
            + Text::new(
                "paper baseline −8",
                (-4, -5),
                text_style(13.0)
                    .color(&INK.mix(0.7))
                    .pos(Pos::new(HPos::Right, VPos::Bottom)),
            ),
    ))?;
    Ok(())
}

fn draw_band<DB: DrawingBackend>(
    chart: &mut CurveChart<DB>,
    band: &CurveBand,
    fill_alpha: f64,
) -> DrawResult<DB> {
    let points = band_points(band);
    if points.is_empty() {
        return Ok(());
    }
    let colour = agent_colour(band.agent);
    let outline: Vec<(f64, f64)> = points
        .iter()
        .map(|&(x, m, s)| (x, m + s))
        .chain(points.iter().rev().map(|&(x, m, s)| (x, m - s)))
        .collect();
    chart.draw_series(std::iter::once(Polygon::new(
        outline,
        colour.mix(fill_alpha).filled(),
    )))?;
    chart.draw_series(LineSeries::new(
        points.iter().map(|&(x, m, _)| (x, m)),
        colour.stroke_width(2),
    ))?;
    Ok(())
}

fn draw_lar_curves<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    bands: &[CurveBand],
) -> DrawResult<DB> {
    let body = with_heading(
        root,
        56,
        &format!(
            "L-AR in training: mean ± std over seeds, {SMOOTHING_WINDOW}-episode moving average"
        ),
        24.0,
    )?;
    let y_range = common_y_range(bands);
    let episodes = x_extent(bands);
    for (k, (band, area)) in bands
        .iter()
        .zip(body.split_evenly(grid(bands.len())))
        .enumerate()
    {
        let area = area.margin(4, 8, 6, 6);
        let heading = format!(
            "({}) {}, {} seeds",
            panel_letter(k),
            band.agent.label(),
            band.seeds
        );
        let plot = with_heading(&area, 30, &heading, 19.0)?;
        let mut chart = curve_chart(&plot, (0.0, episodes), y_range, "L-AR")?;
        draw_band(&mut chart, band, 0.25)?;
        draw_baseline(&mut chart, episodes)?;
    }
    Ok(())
}

fn draw_lar_overlay<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    bands: &[CurveBand],
) -> DrawResult<DB> {
    let body = with_heading(
        root,
        56,
        &format!("Mean L-AR in training per agent ({SMOOTHING_WINDOW}-episode moving average)"),
        24.0,
    )?;
    let (w, _) = body.dim_in_pixel();
    let (plot, legend) = body.split_horizontally(w.saturating_sub(260));
    let plot = plot.margin(4, 12, 10, 0);
    let episodes = x_extent(bands);
    let mut chart = curve_chart(&plot, (0.0, episodes), common_y_range(bands), "L-AR")?;
    for band in bands {
        draw_band(&mut chart, band, 0.08)?;
    }
    draw_baseline(&mut chart, episodes)?;

    let row = |i: usize| 40 + 36 * i as i32;
    for (i, band) in bands.iter().enumerate() {
        let y = row(i);
        legend.draw(&PathElement::new(
            vec![(16, y), (60, y)],
            agent_colour(band.agent).stroke_width(3),
        ))?;
        legend.draw(&Text::new(
            format!("{} ({} seeds)", band.agent.label(), band.seeds),
            (70, y),
            left(17.0),
        ))?;
    }
    let y = row(bands.len());
    for x in [16, 31, 46] {
        legend.draw(&PathElement::new(
            vec![(x, y), (x + 9, y)],
            INK.mix(0.55).stroke_width(1),
        ))?;
    }
    legend.draw(&Text::new("paper baseline −8", (70, y), left(17.0)))?;
    legend.draw(&Text::new(
        "shade: ± std over seeds",
        (16, y + 36),
        left(15.0),
    ))?;
    Ok(())
}

fn draw_chart<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    figure: &ChartFigure,
) -> DrawResult<DB> {
    let body = with_heading(root, 56, &figure.title, 24.0)?;
    let (w, _) = body.dim_in_pixel();
    let (plot, legend) = body.split_horizontally(w.saturating_sub(300));
    let plot = plot.margin(4, 12, 10, 0);
    let (x_lo, x_hi) = figure.x_range;
    let mut chart = curve_chart(&plot, figure.x_range, figure.y_range, &figure.y_label)?;
    for (_, colour, band) in &figure.bands {
        let outline: Vec<(f64, f64)> = band
            .iter()
            .map(|&(x, m, s)| (x, m + s))
            .chain(band.iter().rev().map(|&(x, m, s)| (x, m - s)))
            .collect();
        chart.draw_series(std::iter::once(Polygon::new(
            outline,
            colour.mix(0.12).filled(),
        )))?;
    }
    for (colour, points) in &figure.points {
        chart.draw_series(
            points
                .iter()
                .map(|&p| Circle::new(p, 2, colour.mix(0.45).filled())),
        )?;
    }
    let (y_lo, y_hi) = figure.y_range;
    for &x in &figure.changes {
        chart.draw_series(DashedLineSeries::new(
            vec![(x, y_lo), (x, y_hi)],
            5,
            5,
            OBSTACLE.stroke_width(1),
        ))?;
    }
    for (_, y) in &figure.references {
        chart.draw_series(DashedLineSeries::new(
            vec![(x_lo, *y), (x_hi, *y)],
            9,
            6,
            INK.mix(0.55).stroke_width(1),
        ))?;
    }
    for (_, colour, points) in &figure.curves {
        chart.draw_series(LineSeries::new(
            points.iter().copied(),
            colour.stroke_width(2),
        ))?;
    }

    let row = |i: usize| 40 + 36 * i as i32;
    for (i, (name, colour, _)) in figure.curves.iter().enumerate() {
        let y = row(i);
        legend.draw(&PathElement::new(
            vec![(16, y), (60, y)],
            colour.stroke_width(3),
        ))?;
        legend.draw(&Text::new(name.clone(), (70, y), left(17.0)))?;
    }
    let references: Vec<String> = figure.references.iter().map(|r| r.0.clone()).collect();
    let changes: Vec<String> = if figure.changes.is_empty() {
        vec![]
    } else {
        vec!["hyperparameter change".into()]
    };
    let dashed = [(INK.mix(0.55), references), (OBSTACLE.mix(1.0), changes)];
    let mut i = figure.curves.len();
    for (colour, names) in dashed {
        for name in names {
            let y = row(i);
            for x in [16, 31, 46] {
                legend.draw(&PathElement::new(
                    vec![(x, y), (x + 9, y)],
                    colour.stroke_width(1),
                ))?;
            }
            legend.draw(&Text::new(name, (70, y), left(17.0)))?;
            i += 1;
        }
    }
    for (name, colour, _) in &figure.bands {
        let y = row(i);
        legend.draw(&Rectangle::new(
            [(16, y - 6), (60, y + 6)],
            colour.mix(0.25).filled(),
        ))?;
        legend.draw(&Text::new(
            format!("{name} ± std over seeds"),
            (70, y),
            left(15.0),
        ))?;
        i += 1;
    }
    Ok(())
}

const BOX_EDGE: RGBColor = RGBColor(31, 90, 170);
const BOX_FILL: RGBColor = RGBColor(198, 219, 239);
const MEDIAN: RGBColor = RGBColor(214, 39, 40);
const MUTED: RGBColor = RGBColor(130, 130, 130);
/// Threshold lines, in the order given.
const THRESHOLDS: [RGBColor; 3] = [
    RGBColor(44, 150, 44),
    RGBColor(230, 120, 0),
    RGBColor(148, 103, 189),
];
/// The strip under the boxes where the muted groups' crosses go, as a share of the y-range.
const MUTED_STRIP: f64 = 0.07;

/// The y-range shared by the panels: every value and reference line with a margin, the
/// floor, and room below for the crosses of muted groups.
fn box_y_range(plot: &BoxPlot) -> (f64, f64) {
    let groups = || plot.panels.iter().flat_map(|p| &p.groups);
    let values = groups()
        .flat_map(|g| &g.values)
        .chain(plot.references.iter().map(|r| &r.value))
        .copied()
        .filter(|v| v.is_finite());
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (0.0, 1.0) };
    let pad = ((hi - lo) * 0.05).max(1e-3 * hi.abs().max(1.0));
    let strip = if groups().any(|g| g.muted) {
        MUTED_STRIP * (hi - lo)
    } else {
        0.0
    };
    let floor = plot.y_floor.map_or(f64::NEG_INFINITY, |f| f - strip);
    ((lo - pad - strip).max(floor), hi + pad)
}

fn draw_boxes<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, plot: &BoxPlot) -> DrawResult<DB> {
    let body = with_heading(root, 50, &plot.title, 24.0)?;
    let (legend, body) = body.split_vertically(40);
    draw_box_legend(&legend, &plot.muted)?;
    let y_range = box_y_range(plot);
    let panels = body.split_evenly((plot.panels.len().max(1), 1));
    for (panel, area) in plot.panels.iter().zip(panels) {
        let area = area.margin(2, 6, 6, 10);
        let chart_area = with_heading(&area, 30, &panel.heading, 18.0)?;
        draw_box_panel(&chart_area, plot, panel, y_range)?;
    }
    Ok(())
}

/// A box with whiskers at (x, y) in pixels, for the legend.
fn legend_box<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (x, y): (i32, i32),
    fill: RGBColor,
    edge: RGBColor,
    median: RGBColor,
) -> DrawResult<DB> {
    area.draw(&Rectangle::new(
        [(x, y - 8), (x + 16, y + 8)],
        fill.filled(),
    ))?;
    area.draw(&Rectangle::new(
        [(x, y - 8), (x + 16, y + 8)],
        edge.stroke_width(1),
    ))?;
    area.draw(&PathElement::new(
        vec![(x + 8, y - 15), (x + 8, y - 8)],
        edge.stroke_width(1),
    ))?;
    area.draw(&PathElement::new(
        vec![(x + 8, y + 8), (x + 8, y + 15)],
        edge.stroke_width(1),
    ))?;
    area.draw(&PathElement::new(
        vec![(x, y + 2), (x + 16, y + 2)],
        median.stroke_width(2),
    ))?;
    Ok(())
}

fn draw_box_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    muted: &str,
) -> DrawResult<DB> {
    let (w, _) = area.dim_in_pixel();
    let y = 20;
    let mut x = (w as i32 - 1080).max(0) / 2;
    legend_box(area, (x, y), BOX_FILL, BOX_EDGE, MEDIAN)?;
    area.draw(&Text::new(
        "quartiles and median (red), whiskers to 1.5 IQR",
        (x + 26, y),
        left(16.0),
    ))?;
    x += 420;
    area.draw(&Circle::new((x + 6, y), 3, BOX_EDGE.stroke_width(1)))?;
    area.draw(&Text::new("outlier", (x + 18, y), left(16.0)))?;
    x += 100;
    area.draw(&Rectangle::new(
        [(x - 4, y - 17), (x + 20, y + 17)],
        MUTED.mix(0.12).filled(),
    ))?;
    legend_box(area, (x, y - 2), WHITE, MUTED, MUTED)?;
    area.draw(&Cross::new((x + 8, y + 13), 3, MUTED.stroke_width(2)))?;
    area.draw(&Text::new(muted.to_string(), (x + 30, y), left(16.0)))?;
    Ok(())
}

fn draw_box_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    plot: &BoxPlot,
    panel: &BoxPanel,
    (y_lo, y_hi): (f64, f64),
) -> DrawResult<DB> {
    let groups = panel.groups.len().max(1);
    let (x_lo, x_hi) = (0.5, groups as f64 + 0.5);
    let mut chart = ChartBuilder::on(area)
        .margin_top(6)
        // The reference lines are labelled in this margin, clear of the boxes.
        .margin_right(170)
        .margin_left(8)
        .margin_bottom(4)
        .x_label_area_size(50)
        .y_label_area_size(66)
        .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)?;
    chart
        .configure_mesh()
        .light_line_style(TRANSPARENT)
        .bold_line_style(GRID)
        .axis_style(INK.mix(0.8))
        .disable_x_mesh()
        // Asking for no more labels than groups keeps the ticks on whole numbers.
        .x_labels(groups.min(12))
        .y_labels(8)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| tick(*v))
        .label_style(text_style(15.0))
        .axis_desc_style(text_style(18.0))
        .x_desc(plot.x_desc.as_str())
        .y_desc(plot.y_desc.as_str())
        .draw()?;

    // Muted groups: a shaded column, and a cross in the strip at the bottom.
    let cross_at = y_lo + 0.03 * (y_hi - y_lo);
    for (k, _) in panel.groups.iter().enumerate().filter(|(_, g)| g.muted) {
        let x = (k + 1) as f64;
        chart.draw_series([Rectangle::new(
            [(x - 0.5, y_lo), (x + 0.5, y_hi)],
            MUTED.mix(0.1).filled(),
        )])?;
        chart.draw_series([Cross::new((x, cross_at), 3, MUTED.stroke_width(2))])?;
    }

    let half = 0.32;
    for (k, group) in panel.groups.iter().enumerate() {
        let Some(stats) = BoxStats::of(&group.values) else {
            continue;
        };
        let x = (k + 1) as f64;
        let (edge, fill, median) = if group.muted {
            (
                MUTED.mix(0.55).stroke_width(1),
                WHITE.mix(0.7).filled(),
                MUTED.mix(0.8).stroke_width(2),
            )
        } else {
            (
                BOX_EDGE.stroke_width(1),
                BOX_FILL.filled(),
                MEDIAN.stroke_width(2),
            )
        };
        let cap = |y: f64| PathElement::new(vec![(x - half / 2.0, y), (x + half / 2.0, y)], edge);
        chart.draw_series([
            PathElement::new(vec![(x, stats.low), (x, stats.q1)], edge),
            PathElement::new(vec![(x, stats.q3), (x, stats.high)], edge),
            cap(stats.low),
            cap(stats.high),
        ])?;
        let corners = [(x - half, stats.q1), (x + half, stats.q3)];
        chart.draw_series([Rectangle::new(corners, fill), Rectangle::new(corners, edge)])?;
        chart.draw_series([PathElement::new(
            vec![(x - half, stats.median), (x + half, stats.median)],
            median,
        )])?;
        chart.draw_series(stats.outliers.iter().map(|&v| Circle::new((x, v), 3, edge)))?;
    }

    // The reference lines over the boxes, each labelled in the right margin.
    let mut thresholds = THRESHOLDS.iter().cycle();
    for r in &plot.references {
        let (colour, width) = if r.baseline {
            (INK.mix(0.55), 1)
        } else {
            (thresholds.next().expect("cycled").mix(0.9), 2)
        };
        chart.draw_series(DashedLineSeries::new(
            vec![(x_lo, r.value), (x_hi, r.value)],
            9,
            6,
            colour.stroke_width(width),
        ))?;
        chart.draw_series([EmptyElement::at((x_hi, r.value))
            + Text::new(r.label.clone(), (8, 0), left(14.0).color(&colour))])?;
    }
    Ok(())
}

/// An axis-aligned box in world coordinates (metres, z up).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Bounds {
    lo: [f64; 3],
    hi: [f64; 3],
}

impl Bounds {
    fn contains(&self, p: &[f64; 3]) -> bool {
        (0..3).all(|k| p[k].is_finite() && p[k] >= self.lo[k] && p[k] <= self.hi[k])
    }
}

/// How far beyond the scene a trajectory is still drawn; a diverging policy must not
/// shrink the scene to a dot.
const SCENE_REACH: f64 = 0.25;

/// The box shared by all panels: start, goal, the cylinder and every trajectory point,
/// limited to SCENE_REACH around the scene, with a small margin; z starts at the ground.
fn fixed_goal_bounds(panels: &[FixedGoalPanel], radius: f64) -> Bounds {
    let mut scene = Bounds {
        lo: [f64::INFINITY; 3],
        hi: [f64::NEG_INFINITY; 3],
    };
    let grow = |b: &mut Bounds, p: [f64; 3]| {
        for (k, v) in p.into_iter().enumerate() {
            if v.is_finite() {
                b.lo[k] = b.lo[k].min(v);
                b.hi[k] = b.hi[k].max(v);
            }
        }
    };
    for panel in panels {
        let Scene {
            start,
            goal,
            obstacle: o,
        } = panel.scene;
        grow(&mut scene, start);
        grow(&mut scene, goal);
        grow(&mut scene, [o[0] - radius, o[1] - radius, 0.0]);
        grow(&mut scene, [o[0] + radius, o[1] + radius, o[2]]);
    }
    if !(0..3).all(|k| scene.lo[k] <= scene.hi[k]) {
        scene = Bounds {
            lo: [0.0; 3],
            hi: [0.1; 3],
        };
    }
    let reach = Bounds {
        lo: scene.lo.map(|v| v - SCENE_REACH),
        hi: scene.hi.map(|v| v + SCENE_REACH),
    };
    let mut all = scene;
    for p in panels
        .iter()
        .flat_map(|p| &p.trajectories)
        .flat_map(|t| &t.positions)
    {
        if reach.contains(p) {
            grow(&mut all, *p);
        }
    }
    let extent = (0..3).map(|k| all.hi[k] - all.lo[k]).fold(0.0, f64::max);
    let pad = (extent * 0.04).max(0.005);
    Bounds {
        lo: [all.lo[0] - pad, all.lo[1] - pad, all.lo[2].min(0.0)],
        hi: all.hi.map(|v| v + pad),
    }
}

/// The runs of consecutive points inside `bounds` (a polyline is cut where it leaves).
fn inside_runs(points: &[[f64; 3]], bounds: &Bounds) -> Vec<Vec<[f64; 3]>> {
    let mut runs = vec![];
    let mut current = vec![];
    for p in points {
        if bounds.contains(p) {
            current.push(*p);
        } else if !current.is_empty() {
            runs.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        runs.push(current);
    }
    runs
}

/// World (x, y, z with z up) to plotters' 3-D chart order (x, up, depth).
fn chart_point(p: &[f64; 3]) -> (f64, f64, f64) {
    (p[0], p[2], p[1])
}

/// A five-pointed star around (0, 0) in pixels, pointing up.
fn star(outer: f64, inner: f64) -> Vec<(i32, i32)> {
    (0..10)
        .map(|i| {
            let r = if i % 2 == 0 { outer } else { inner };
            let a = std::f64::consts::PI * (i as f64 / 5.0 - 0.5);
            ((r * a.cos()).round() as i32, (r * a.sin()).round() as i32)
        })
        .collect()
}

fn draw_fixed_goal<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panels: &[FixedGoalPanel],
    radius: f64,
) -> DrawResult<DB> {
    let scene_text = panels.first().map_or(String::new(), |p| {
        let f = |v: [f64; 3]| format!("({:.2}, {:.2}, {:.2})", v[0], v[1], v[2]);
        format!(
            "start {}, goal {}, obstacle top {}, r_b = {:.3} m",
            f(p.scene.start),
            f(p.scene.goal),
            f(p.scene.obstacle),
            radius
        )
    });
    let (w, h) = root.dim_in_pixel();
    let (head, rest) = root.split_vertically(70);
    head.draw(&Text::new(
        "Fixed-goal test: the trajectory of every trained policy",
        (w as i32 / 2, 22),
        centred(24.0),
    ))?;
    head.draw(&Text::new(scene_text, (w as i32 / 2, 52), centred(16.0)))?;
    let (body, legend) = rest.split_vertically(h.saturating_sub(70 + 44));
    draw_fixed_goal_legend(&legend)?;

    let bounds = fixed_goal_bounds(panels, radius);
    for (k, (panel, area)) in panels
        .iter()
        .zip(body.split_evenly(grid(panels.len())))
        .enumerate()
    {
        let colliding = panel.trajectories.iter().filter(|t| t.collided).count();
        let heading = format!(
            "({}) {}: {} of {} collide",
            panel_letter(k),
            panel.agent.label(),
            colliding,
            panel.trajectories.len()
        );
        // The paths' shape: mean length over the straight line and highest point.
        let metrics: Vec<PathMetrics> = panel
            .trajectories
            .iter()
            .map(|t| PathMetrics::of(&t.positions, &[], panel.scene.goal, 1.0))
            .collect();
        let shape = crate::rl::paths::mean(&metrics).map_or(String::new(), |m| {
            format!(
                "paths {:.2} x the straight line, highest {:.2} m, up to {:.2} m outside the region",
                m.length_ratio,
                m.highest_point,
                metrics.iter().map(|p| p.outside_region).fold(0.0, f64::max)
            )
        });
        let plot = with_heading(&area.margin(2, 2, 4, 4), 26, &heading, 18.0)?;
        let plot = with_heading(&plot, 20, &shape, 14.0)?;
        draw_fixed_goal_panel(&plot, panel, &bounds, radius)?;
    }
    Ok(())
}

fn draw_fixed_goal_legend<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
    let (w, _) = area.dim_in_pixel();
    let y = 20;
    let mut x = (w as i32 - 900).max(0) / 2;
    for (colour, label) in [(SAFE, "no collision"), (COLLIDED, "collision")] {
        area.draw(&PathElement::new(
            vec![(x, y), (x + 40, y)],
            colour.stroke_width(3),
        ))?;
        area.draw(&Text::new(label, (x + 50, y), left(17.0)))?;
        x += 190;
    }
    area.draw(&Circle::new((x + 20, y), 6, START.filled()))?;
    area.draw(&Text::new("start", (x + 36, y), left(17.0)))?;
    x += 140;
    let goal: Vec<(i32, i32)> = star(10.0, 4.2)
        .into_iter()
        .map(|(dx, dy)| (x + 20 + dx, y + dy))
        .collect();
    area.draw(&Polygon::new(goal, GOAL.filled()))?;
    area.draw(&Text::new("goal", (x + 36, y), left(17.0)))?;
    x += 130;
    area.draw(&Rectangle::new(
        [(x + 12, y - 9), (x + 28, y + 9)],
        OBSTACLE.mix(0.5).filled(),
    ))?;
    area.draw(&Text::new("obstacle (cylinder)", (x + 36, y), left(17.0)))?;
    Ok(())
}

fn draw_fixed_goal_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &FixedGoalPanel,
    bounds: &Bounds,
    radius: f64,
) -> DrawResult<DB> {
    let (lo, hi) = (bounds.lo, bounds.hi);
    let mut chart = ChartBuilder::on(area).margin(4).build_cartesian_3d(
        lo[0]..hi[0],
        lo[2]..hi[2],
        lo[1]..hi[1],
    )?;
    // Same metres per pixel in x and y so the cylinder is round; z is stretched if flat.
    // plotters rounds 3-D points to whole units before projecting, so the box is laid
    // out OVERSAMPLE times larger and the projection scaled back, or lines would zigzag.
    const OVERSAMPLE: f64 = 8.0;
    let (pw, ph) = chart.plotting_area().dim_in_pixel();
    let size = f64::from(pw.min(ph)) * 0.74 * OVERSAMPLE;
    let extent = |k: usize| hi[k] - lo[k];
    let horizontal = extent(0).max(extent(1));
    let px = |k: usize| (size * extent(k) / horizontal).round() as i32;
    let z_px = ((size * extent(2) / horizontal).clamp(0.45 * size, size)).round() as i32;
    chart.set_3d_pixel_range((px(0), z_px, px(1)));
    // Start on the left, goal on the right, seen from above the side.
    chart.with_projection(|mut p| {
        p.yaw = -0.6;
        p.pitch = 0.6;
        p.scale = 1.0 / OVERSAMPLE;
        p.into_matrix()
    });
    let metres = |v: &f64| tick(*v);
    chart
        .configure_axes()
        .light_grid_style(TRANSPARENT)
        .bold_grid_style(BLACK.mix(0.08))
        .axis_panel_style(BLACK.mix(0.03))
        .x_labels(4)
        .y_labels(3)
        .z_labels(4)
        .label_style(text_style(13.0))
        .x_formatter(&metres)
        .y_formatter(&metres)
        .z_formatter(&metres)
        .draw()?;

    // plotters' 3-D axes have no titles; these offsets fit the fixed view above, where
    // x runs along the front-right edge, y along the front-left and z up the right.
    let mid = |k: usize| (lo[k] + hi[k]) / 2.0;
    for (text, at, offset) in [
        ("x (m)", [mid(0), hi[1], lo[2]], (26, 34)),
        ("y (m)", [lo[0], mid(1), lo[2]], (-34, 30)),
        ("z (m)", [hi[0], hi[1], hi[2]], (0, -14)),
    ] {
        chart.draw_series(std::iter::once(
            EmptyElement::at(chart_point(&at)) + Text::new(text, offset, centred(14.0)),
        ))?;
    }

    draw_cylinder(&mut chart, panel.scene.obstacle, radius, bounds)?;

    // Red last, so a colliding policy is never hidden under a safe one.
    let mut ordered: Vec<&Trajectory> = panel.trajectories.iter().collect();
    ordered.sort_by_key(|t| t.collided);
    for t in ordered {
        let style = if t.collided {
            COLLIDED.mix(0.95).stroke_width(2)
        } else {
            SAFE.mix(0.8).stroke_width(2)
        };
        for run in inside_runs(&t.positions, bounds) {
            chart.draw_series(LineSeries::new(run.iter().map(chart_point), style))?;
        }
    }

    let Scene { start, goal, .. } = panel.scene;
    if bounds.contains(&start) {
        chart.draw_series(std::iter::once(
            EmptyElement::at(chart_point(&start)) + Circle::new((0, 0), 6, START.filled()),
        ))?;
    }
    if bounds.contains(&goal) {
        chart.draw_series(std::iter::once(
            EmptyElement::at(chart_point(&goal)) + Polygon::new(star(11.0, 4.6), GOAL.filled()),
        ))?;
    }
    Ok(())
}

type Chart3d<'a, DB> = ChartContext<
    'a,
    DB,
    plotters::coord::ranged3d::Cartesian3d<
        plotters::coord::types::RangedCoordf64,
        plotters::coord::types::RangedCoordf64,
        plotters::coord::types::RangedCoordf64,
    >,
>;

/// The obstacle: a cylinder of radius r_b standing on the ground up to its top centre,
/// drawn as translucent side faces, a filled top and a wireframe of circles and verticals.
fn draw_cylinder<DB: DrawingBackend>(
    chart: &mut Chart3d<DB>,
    top: [f64; 3],
    radius: f64,
    bounds: &Bounds,
) -> DrawResult<DB> {
    let base = 0.0_f64.max(bounds.lo[2]);
    let height = top[2].min(bounds.hi[2]);
    let drawable = height > base && top[0].is_finite() && top[1].is_finite();
    if !drawable {
        return Ok(());
    }
    const SEGMENTS: usize = 48;
    let rim = |i: usize, z: f64| {
        let a = std::f64::consts::TAU * i as f64 / SEGMENTS as f64;
        chart_point(&[top[0] + radius * a.cos(), top[1] + radius * a.sin(), z])
    };
    chart.draw_series((0..SEGMENTS).map(|i| {
        Polygon::new(
            vec![
                rim(i, base),
                rim(i + 1, base),
                rim(i + 1, height),
                rim(i, height),
            ],
            OBSTACLE.mix(0.10).filled(),
        )
    }))?;
    chart.draw_series(std::iter::once(Polygon::new(
        (0..SEGMENTS).map(|i| rim(i, height)).collect::<Vec<_>>(),
        OBSTACLE.mix(0.35).filled(),
    )))?;
    let edge = OBSTACLE.mix(0.9).stroke_width(1);
    for z in [base, (base + height) / 2.0, height] {
        chart.draw_series(LineSeries::new((0..=SEGMENTS).map(|i| rim(i, z)), edge))?;
    }
    for i in (0..SEGMENTS).step_by(SEGMENTS / 12) {
        chart.draw_series(LineSeries::new([rim(i, base), rim(i, height)], edge))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moving_average_is_trailing_and_skips_nan() {
        let v = [1.0, 2.0, 3.0, f64::NAN, 5.0];
        let m = moving_average(&v, 2);
        assert_eq!(&m[..3], &[1.0, 1.5, 2.5]);
        assert_eq!(m[3], 3.0);
        assert_eq!(m[4], 5.0);
        assert!(moving_average(&[f64::NAN], 10)[0].is_nan());
        assert_eq!(moving_average(&[4.0, 6.0], 0), vec![4.0, 6.0]);
    }

    #[test]
    fn band_smooths_each_seed_then_takes_mean_and_std() {
        let a = [0.0, 2.0, 4.0];
        let b = [2.0, 4.0];
        let band = CurveBand::from_curves(AgentKind::Ibc, &[&a, &b], 2);
        // Smoothed: a -> [0, 1, 3], b -> [2, 3]; the third episode has only seed a.
        assert_eq!(band.seeds, 2);
        assert_eq!(band.mean, vec![1.0, 2.0, 3.0]);
        assert_eq!(band.std, vec![1.0, 1.0, 0.0]);
    }

    #[test]
    fn boxes_are_drawn_as_matplotlib_draws_them() {
        let b = BoxStats::of(&[4.0, 1.0, 100.0, 3.0, 2.0, f64::NAN]).unwrap();
        assert_eq!((b.q1, b.median, b.q3), (2.0, 3.0, 4.0));
        // Whiskers at the furthest values within 1.5 IQR (2 .. 4 +- 3); 100 is beyond.
        assert_eq!((b.low, b.high), (1.0, 4.0));
        assert_eq!(b.outliers, vec![100.0]);
        let b = BoxStats::of(&[7.0, 15.0, 36.0, 39.0, 40.0, 41.0]).unwrap();
        assert_eq!((b.q1, b.median, b.q3), (20.25, 37.5, 39.75));
        assert!(BoxStats::of(&[f64::NAN]).is_none());
        assert_eq!(BoxStats::of(&[5.0]).unwrap().low, 5.0);
    }

    #[test]
    fn grid_and_letters_follow_the_paper_layout() {
        assert_eq!(grid(1), (1, 1));
        assert_eq!(grid(3), (1, 3));
        assert_eq!(grid(4), (2, 2));
        assert_eq!(grid(5), (2, 3));
        assert_eq!(panel_letter(0), 'a');
        assert_eq!(panel_letter(3), 'd');
        assert_eq!(tick(-8.0), "-8");
        assert_eq!(tick(-7.5), "-7.5");
        assert_eq!(tick(0.25), "0.25");
        assert_eq!(tick(-0.001), "0");
    }

    fn scene() -> Scene {
        Scene {
            start: [0.0, 0.0, 0.05],
            goal: [0.32, 0.34, 0.09],
            obstacle: [0.13, 0.14, 0.16],
        }
    }

    #[test]
    fn bounds_hold_the_scene_and_cut_runaway_trajectories() {
        let panel = FixedGoalPanel {
            agent: AgentKind::Ddpg,
            scene: scene(),
            trajectories: vec![Trajectory {
                seed: 0,
                positions: vec![
                    [0.0, 0.0, 0.05],
                    [0.1, 0.1, 0.1],
                    [5.0, 5.0, 5.0],
                    [0.3, 0.3, 0.1],
                ],
                collided: false,
            }],
        };
        let b = fixed_goal_bounds(std::slice::from_ref(&panel), 0.035);
        assert_eq!(b.lo[2], 0.0);
        assert!(b.contains(&[0.13 + 0.035, 0.14, 0.16]));
        assert!(
            b.hi[0] < 1.0,
            "the runaway point must not stretch the box: {b:?}"
        );
        let runs = inside_runs(&panel.trajectories[0].positions, &b);
        assert_eq!(runs.len(), 2);
        assert_eq!(runs[0].len(), 2);
        assert_eq!(runs[1], vec![[0.3, 0.3, 0.1]]);
    }

    #[test]
    fn svg_has_panels_and_labels() {
        let dir = tempfile::tempdir().unwrap();
        let curve: Vec<f64> = (0..30).map(|i| -8.0 + i as f64 * 0.05).collect();
        let bands = [
            CurveBand::from_curves(AgentKind::Ibc, &[&curve, &curve], SMOOTHING_WINDOW),
            CurveBand::from_curves(AgentKind::Ebc, &[&curve[..20]], SMOOTHING_WINDOW),
        ];
        let path = dir.path().join("curves.svg");
        write_svg(&Figure::LarCurves(&bands), &path).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        for text in [
            "(a) IBC-DMP, 2 seeds",
            "(b) EBC-DMP, 1 seeds",
            "episode",
            "L-AR",
            "paper baseline",
        ] {
            assert!(svg.contains(text), "{text} missing");
        }

        let panels = [FixedGoalPanel {
            agent: AgentKind::Ibc,
            scene: scene(),
            trajectories: vec![Trajectory {
                seed: 1,
                positions: vec![[0.0, 0.0, 0.05], [0.2, 0.1, 0.2], [0.32, 0.34, 0.09]],
                collided: true,
            }],
        }];
        let path = dir.path().join("fixed.svg");
        let figure = Figure::FixedGoal {
            panels: &panels,
            obstacle_radius: 0.035,
        };
        write_svg(&figure, &path).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.contains("(a) IBC-DMP: 1 of 1 collide"));
        assert!(svg.contains("#D62728"), "no red trajectory");
    }

    #[test]
    fn empty_inputs_draw_without_error() {
        let dir = tempfile::tempdir().unwrap();
        let empty = [CurveBand {
            agent: AgentKind::Demo,
            seeds: 0,
            mean: vec![],
            std: vec![],
        }];
        write_svg(&Figure::LarOverlay(&empty), &dir.path().join("o.svg")).unwrap();
        let panels = [FixedGoalPanel {
            agent: AgentKind::Demo,
            scene: Scene {
                start: [f64::NAN; 3],
                goal: [0.0; 3],
                obstacle: [0.0; 3],
            },
            trajectories: vec![Trajectory {
                seed: 0,
                positions: vec![],
                collided: false,
            }],
        }];
        let figure = Figure::FixedGoal {
            panels: &panels,
            obstacle_radius: 0.035,
        };
        write_svg(&figure, &dir.path().join("f.svg")).unwrap();
    }
}
