//! `ibcdmp bench --console`: what the console costs training, and how fast it draws.
//! Two runs train on the paper's preset, once headless and once with the console
//! drawing every 50 ms (into ratatui's TestBackend: the same layout and diffing
//! work, without a terminal's I/O), through the same runtime.

use super::emit;
use anyhow::{bail, Result};
use ibc_dmp::agent::AgentKind;
use ibc_dmp::app::runtime::Runtime;
use ibc_dmp::app::{App, Msg, RunSpec, RunStatus, DEFAULT_PARALLEL};
use ibc_dmp::config::Preset;
use ibc_dmp::task;
use ibc_dmp::tui::{self, view, Ui};
use ratatui::backend::TestBackend;
use ratatui::Terminal;
use serde::Serialize;
use std::path::Path;
use std::time::{Duration, Instant};

#[derive(Serialize)]
pub struct ConsoleReport {
    preset: String,
    runs: usize,
    episodes_per_run: usize,
    /// Training episodes per second over both runs, no console.
    episodes_per_s_headless: f64,
    /// The same with the console drawing at 20 frames/s.
    episodes_per_s_console: f64,
    /// 1 - console / headless: the share of training speed the console costs.
    console_cost: f64,
    /// Frames drawn per second while both runs trained.
    frames_per_s: f64,
    /// Time to apply what arrived and draw one frame (120 x 40).
    frame_ms_median: f64,
    frame_ms_p90: f64,
    /// 1000 / frame_ms_p90: the frame rate the console could reach.
    max_frames_per_s: f64,
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// Trains `DEFAULT_PARALLEL` runs to `episodes`; with `draw`, renders each frame.
/// Returns the wall time and each frame's cost (s).
fn train_two(preset: &Preset, episodes: usize, root: &Path, draw: bool) -> Result<(f64, Vec<f64>)> {
    let mut runtime = Runtime::new(
        App::new(task::fixed_scene(&preset.task), DEFAULT_PARALLEL),
        root.to_path_buf(),
    );
    let specs = (1..=DEFAULT_PARALLEL as u64)
        .map(|seed| RunSpec::New {
            preset: Box::new(preset.clone()),
            agent: AgentKind::Ibc,
            seed,
            episodes,
            out: None,
        })
        .collect();
    let ui = Ui::new(preset.name.clone());
    let mut terminal = Terminal::new(TestBackend::new(120, 40))?;
    let started = Instant::now();
    runtime.dispatch(Msg::StartRuns(specs));
    let mut frames = Vec::new();
    let mut next = Instant::now();
    let done = |app: &App| {
        app.runs
            .iter()
            .all(|r| !r.status.is_active() && r.status != RunStatus::Queued)
    };
    while !done(runtime.app()) {
        if draw {
            let t = Instant::now();
            runtime.pump();
            terminal.draw(|f| view::draw(f, runtime.app(), &ui))?;
            frames.push(t.elapsed().as_secs_f64());
            next += tui::FRAME;
            std::thread::sleep(next.saturating_duration_since(Instant::now()));
        } else {
            runtime.wait(Duration::from_millis(100));
        }
    }
    let wall = started.elapsed().as_secs_f64();
    if let Some(r) = runtime
        .app()
        .runs
        .iter()
        .find(|r| matches!(r.status, RunStatus::Failed(_)))
    {
        bail!("bench run {} failed: {:?}", r.name(), r.message);
    }
    Ok((wall, frames))
}

pub fn run(preset: &Preset, episodes: usize, json: bool) -> Result<()> {
    let root = std::env::temp_dir().join(format!("ibcdmp-bench-console-{}", std::process::id()));
    let result = measure(preset, episodes, &root);
    let _ = std::fs::remove_dir_all(&root);
    let report = result?;
    if json {
        emit(&serde_json::to_string(&report)?);
    } else {
        emit(&format!(
            "{} runs x {} episodes, preset `{}`: {:.3} episodes/s headless, {:.3} with the console: it costs {:.1} %",
            report.runs,
            report.episodes_per_run,
            report.preset,
            report.episodes_per_s_headless,
            report.episodes_per_s_console,
            100.0 * report.console_cost
        ));
        emit(&format!(
            "console: {:.1} frames/s drawn, a frame {:.2} ms median (p90 {:.2}): up to {:.0} frames/s",
            report.frames_per_s, report.frame_ms_median, report.frame_ms_p90, report.max_frames_per_s
        ));
    }
    Ok(())
}

fn measure(preset: &Preset, episodes: usize, root: &Path) -> Result<ConsoleReport> {
    let total = (DEFAULT_PARALLEL * episodes) as f64;
    let (headless, _) = train_two(preset, episodes, &root.join("headless"), false)?;
    let (console, mut frames) = train_two(preset, episodes, &root.join("console"), true)?;
    if frames.is_empty() {
        bail!("no frame was drawn");
    }
    frames.sort_by(f64::total_cmp);
    let p90 = percentile(&frames, 0.9) * 1e3;
    Ok(ConsoleReport {
        preset: preset.name.clone(),
        runs: DEFAULT_PARALLEL,
        episodes_per_run: episodes,
        episodes_per_s_headless: total / headless,
        episodes_per_s_console: total / console,
        console_cost: 1.0 - headless / console,
        frames_per_s: frames.len() as f64 / console,
        frame_ms_median: percentile(&frames, 0.5) * 1e3,
        frame_ms_p90: p90,
        max_frames_per_s: 1e3 / p90,
    })
}
