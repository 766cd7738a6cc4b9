//! `ibcdmp bench --console`: what the console costs training, and how fast it draws.
//! Two runs train on the paper's preset, once headless and once with the console
//! drawing every 50 ms (into ratatui's TestBackend: the same layout and diffing
//! work, without a terminal's I/O), through the same runtime.

use super::emit;
use anyhow::{bail, Result};
use ibc_dmp::app::runtime::Runtime;
use ibc_dmp::app::{App, Msg, RunSpec, RunStatus, DEFAULT_PARALLEL};
use ibc_dmp::rl::agent::AgentKind;
use ibc_dmp::rl::config::Preset;
use ibc_dmp::rl::task;
use ibc_dmp::tui::{self, view, Ui};
use ibc_dmp::util::stats::{median, percentile};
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
    /// Headless and console phases, alternated this many times each.
    repeats: usize,
    /// Training episodes per second over both runs, no console: the median phase.
    episodes_per_s_headless: f64,
    /// The same with the console drawing at 20 frames/s.
    episodes_per_s_console: f64,
    /// 1 - console / headless of the medians: the share of training speed the
    /// console costs, measured (wall-clock noise of a few % on a shared machine).
    console_cost: f64,
    /// The console's own CPU time per second over the machine's cores: what it
    /// can take from training at most.
    console_cpu_share: f64,
    /// Each phase's episodes/s, in order: headless, console, headless, ...
    phases: Vec<f64>,
    /// Frames drawn per second while both runs trained.
    frames_per_s: f64,
    /// Time to apply what arrived and draw one frame (120 x 40).
    frame_ms_median: f64,
    frame_ms_p90: f64,
    /// 1000 / frame_ms_p90: the frame rate the console could reach.
    max_frames_per_s: f64,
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

pub fn run(preset: &Preset, episodes: usize, repeats: usize, json: bool) -> Result<()> {
    let root = std::env::temp_dir().join(format!("ibcdmp-bench-console-{}", std::process::id()));
    let result = measure(preset, episodes, repeats, &root);
    let _ = std::fs::remove_dir_all(&root);
    let report = result?;
    if json {
        emit(&serde_json::to_string(&report)?);
    } else {
        emit(&format!(
            "{} runs x {} episodes, preset `{}`, median of {} phases each: {:.3} episodes/s headless, {:.3} with the console ({:+.1} %)",
            report.runs,
            report.episodes_per_run,
            report.preset,
            report.repeats,
            report.episodes_per_s_headless,
            report.episodes_per_s_console,
            -100.0 * report.console_cost
        ));
        emit(&format!(
            "the console's own CPU: {:.2} % of the machine",
            100.0 * report.console_cpu_share
        ));
        emit(&format!(
            "console: {:.1} frames/s drawn, a frame {:.2} ms median (p90 {:.2}): up to {:.0} frames/s",
            report.frames_per_s, report.frame_ms_median, report.frame_ms_p90, report.max_frames_per_s
        ));
    }
    Ok(())
}

fn measure(preset: &Preset, episodes: usize, repeats: usize, root: &Path) -> Result<ConsoleReport> {
    let total = (DEFAULT_PARALLEL * episodes) as f64;
    let (mut headless, mut console, mut phases) = (Vec::new(), Vec::new(), Vec::new());
    let mut frames = Vec::new();
    let mut drawing = 0.0;
    for i in 0..repeats {
        let (wall, _) = train_two(preset, episodes, &root.join(format!("headless-{i}")), false)?;
        headless.push(total / wall);
        phases.push(total / wall);
        let (wall, f) = train_two(preset, episodes, &root.join(format!("console-{i}")), true)?;
        console.push(total / wall);
        phases.push(total / wall);
        drawing += wall;
        frames.extend(f);
    }
    if frames.is_empty() {
        bail!("no frame was drawn");
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get()) as f64;
    let busy: f64 = frames.iter().sum();
    frames.sort_by(f64::total_cmp);
    let p90 = percentile(&frames, 0.9) * 1e3;
    let (h, c) = (median(&headless), median(&console));
    Ok(ConsoleReport {
        preset: preset.name.clone(),
        runs: DEFAULT_PARALLEL,
        episodes_per_run: episodes,
        repeats,
        episodes_per_s_headless: h,
        episodes_per_s_console: c,
        console_cost: 1.0 - c / h,
        console_cpu_share: busy / drawing / cores,
        phases,
        frames_per_s: frames.len() as f64 / drawing,
        frame_ms_median: percentile(&frames, 0.5) * 1e3,
        frame_ms_p90: p90,
        max_frames_per_s: 1e3 / p90,
    })
}
