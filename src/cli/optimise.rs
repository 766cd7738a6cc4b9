//! `ibcdmp optimise`: the best path the optimiser finds for one scene.

use super::{emit, parse_point};
use anyhow::{bail, Result};
use ibc_dmp::rl::config::Preset;
use ibc_dmp::rl::optimise::{self, OptimiseConfig};
use ibc_dmp::rl::paths::PathMetrics;
use ibc_dmp::rl::task::{self, Scene};
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args, Debug)]
pub struct OptimiseArgs {
    #[arg(long, default_value = "presets/paper.toml")]
    preset: PathBuf,
    /// x,y,z (default: the preset's fixed-goal case).
    #[arg(long, allow_hyphen_values = true)]
    goal: Option<String>,
    /// x,y,z of the cylinder's top centre (default: the fixed-goal case's).
    #[arg(long, allow_hyphen_values = true)]
    obstacle: Option<String>,
    #[arg(value_parser = crate::cli::whole, long, default_value_t = 0, allow_negative_numbers = true)]
    seed: u64,
    /// Cross-entropy iterations.
    #[arg(value_parser = crate::cli::count, long, default_value_t = OptimiseConfig::default().iterations, allow_negative_numbers = true)]
    iterations: usize,
    /// Candidates per iteration.
    #[arg(value_parser = crate::cli::count, long, default_value_t = OptimiseConfig::default().population, allow_negative_numbers = true)]
    population: usize,
    /// Radial basis functions per axis.
    #[arg(value_parser = crate::cli::count, long, default_value_t = OptimiseConfig::default().basis, allow_negative_numbers = true)]
    basis: usize,
    /// The result, its trajectory and forces as one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(args: OptimiseArgs) -> Result<()> {
    let preset = Preset::load(&args.preset)?;
    if args.iterations == 0 || args.population < 2 || !(2..=64).contains(&args.basis) {
        bail!(
            "--iterations {}, --population {}, --basis {}: expected at least 1, at least 2, and 2 to 64",
            args.iterations,
            args.population,
            args.basis
        );
    }
    let fixed = task::fixed_scene(&preset.task);
    let scene = Scene {
        start: preset.task.start,
        goal: parse_point("--goal", args.goal.as_deref())?.unwrap_or(fixed.goal),
        obstacle: parse_point("--obstacle", args.obstacle.as_deref())?.unwrap_or(fixed.obstacle),
    };
    let cfg = OptimiseConfig {
        seed: args.seed,
        iterations: args.iterations,
        population: args.population,
        basis: args.basis,
        elites: (args.population / 8).max(1),
    };
    let started = Instant::now();
    let progress = super::progress::Progress::new("optimise", "iterations", cfg.iterations);
    let best = optimise::optimise_after(&preset, scene, &[], &cfg, &|k| progress.at(k, ""));
    progress.finish();
    let seconds = started.elapsed().as_secs_f64();
    let metrics = PathMetrics::of_episode(&best.episode, preset.dmp.dt);
    if args.json {
        #[derive(serde::Serialize)]
        struct Out<'a> {
            preset: &'a str,
            config: &'a OptimiseConfig,
            seconds: f64,
            metrics: PathMetrics,
            #[serde(flatten)]
            best: &'a optimise::Optimised,
        }
        emit(&serde_json::to_string(&Out {
            preset: &preset.name,
            config: &cfg,
            seconds,
            metrics,
            best: &best,
        })?);
        return Ok(());
    }
    let e = &best.episode;
    emit(&format!(
        "optimised forcing term ({} rollouts in {seconds:.2} s, seed {}): L-AR {:.4}, final error {:.4} m, {}",
        best.rollouts,
        cfg.seed,
        e.l_ar,
        e.final_error,
        if e.collided { "COLLIDES" } else { "no collision" }
    ));
    emit(&format!(
        "path: length {:.2} x the straight line, highest point {:.3} m, {:.3} m outside the region, peak speed {:.2} m/s, peak acceleration {:.1} m/s^2",
        metrics.length_ratio, metrics.highest_point, metrics.outside_region, metrics.peak_speed, metrics.peak_acceleration
    ));
    Ok(())
}
