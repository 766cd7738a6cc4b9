//! The Train chart as shown, written as SVG and PNG in the study plots' style
//! (`study::plot`), next to the runs it draws.

use super::view::{chart_title, frame};
use super::Ui;
use crate::app::App;
use crate::study::plot::{self, ChartFigure, Figure};
use plotters::style::RGBColor;
use ratatui::style::Color;
use std::path::{Path, PathBuf};

/// The figure of what the chart shows now.
pub fn figure(app: &App, ui: &Ui) -> ChartFigure {
    let framed = frame(app, ui);
    let shown = framed.shown;
    ChartFigure {
        title: chart_title(app, ui),
        y_label: ui.chart.scalar.label().into(),
        x_range: (framed.x[0], framed.x[1]),
        y_range: (framed.y[0], framed.y[1]),
        curves: shown
            .lines
            .into_iter()
            .map(|c| (c.0, rgb(c.1), c.3))
            .collect(),
        bands: shown
            .bands
            .into_iter()
            .map(|(name, c, b)| {
                let b = b
                    .into_iter()
                    .filter(|p| p.0 >= framed.x[0] && p.0 <= framed.x[1])
                    .collect();
                (name, rgb(c), b)
            })
            .collect(),
        points: shown.points.into_iter().map(|(c, p)| (rgb(c), p)).collect(),
        references: shown.references.into_iter().map(|r| (r.0, r.2)).collect(),
        changes: shown.changes,
    }
}

/// Writes `chart-<scalar>.svg` and `.png` (each atomically) in `dir`; the SVG's path.
/// The PNG needs a system font: without one, the SVG is still written and the error says so.
pub fn write(app: &App, ui: &Ui, dir: &Path) -> Result<PathBuf, String> {
    let figure = figure(app, ui);
    let stem = format!("chart-{}", ui.chart.scalar.label().replace([' ', '/'], "-"));
    let svg = dir.join(format!("{stem}.svg"));
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    plot::write_svg(&Figure::Chart(&figure), &svg).map_err(|e| e.to_string())?;
    plot::write_png(&Figure::Chart(&figure), &svg.with_extension("png"))
        .map_err(|e| format!("{} written; {e}", svg.display()))?;
    Ok(svg)
}

/// Where an export goes: beside the runs drawn (the parent of the first's
/// directory), and for a study's run (`STUDY/runs/ibc-s1`) the study's
/// folder; else `runs/`.
pub fn directory(app: &App, ui: &Ui) -> PathBuf {
    let compared = ui.chart.compared(app);
    let first = match compared.first() {
        Some((r, _)) => Some(*r),
        None => ui.selected(app).map(|i| &app.runs[i]),
    };
    first
        .and_then(|r| r.dir.as_ref())
        .and_then(|d| d.parent())
        .filter(|p| !p.as_os_str().is_empty())
        .map(|p| study_folder(p).unwrap_or(p).to_path_buf())
        .unwrap_or_else(|| PathBuf::from("runs"))
}

/// The study whose `runs/` folder this is (`study::Job::dir`): the folder
/// above it, unless that is the working directory (`runs/` of `train`).
fn study_folder(runs: &Path) -> Option<&Path> {
    let study = runs
        .parent()
        .filter(|_| runs.file_name().is_some_and(|n| n == "runs"))?;
    let here = std::env::current_dir().ok();
    let is_here = study.as_os_str().is_empty()
        || study == Path::new(".")
        || (study.canonicalize().ok().is_some() && study.canonicalize().ok() == here);
    (!is_here).then_some(study)
}

/// The terminal colours in the figure (the agents' as the study plots draw them).
fn rgb(c: Color) -> RGBColor {
    use crate::rl::agent::AgentKind;
    let agent = |a| plot::agent_colour(a);
    match c {
        Color::Rgb(r, g, b) => RGBColor(r, g, b),
        Color::Cyan => agent(AgentKind::Ibc),
        Color::Yellow => agent(AgentKind::Demo),
        Color::Magenta => agent(AgentKind::Ddpg),
        Color::Green => agent(AgentKind::Ebc),
        Color::LightBlue => agent(AgentKind::Qfilter),
        Color::White => RGBColor(30, 30, 30),
        Color::DarkGray => RGBColor(110, 110, 110),
        _ => RGBColor(150, 150, 150),
    }
}
