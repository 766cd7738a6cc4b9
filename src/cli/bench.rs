//! `ibcdmp bench`: gradient updates, environment steps and episodes per second
//! (`--peers`: beside numpy and PyTorch, in bench_peers.rs).

use super::bench_shared::{optimise_rollouts, optimise_times, time_pytorch, PytorchReport};
use super::emit;
use anyhow::{bail, Result};
use ibc_dmp::rl::agent::AgentKind;
use ibc_dmp::rl::config::Preset;
use ibc_dmp::rl::task;
use ibc_dmp::rl::train::{self, Trainer};
use ibc_dmp::util::stats::percentile;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    #[arg(long, default_value = "presets/paper.toml")]
    preset: PathBuf,
    /// Timed gradient updates (after warm-up).
    #[arg(value_parser = crate::cli::count, long, default_value_t = 300, allow_negative_numbers = true)]
    updates: usize,
    /// Timed training episodes, end to end (default 4; with --console, 12 per run and phase).
    #[arg(value_parser = crate::cli::count, long, allow_negative_numbers = true)]
    episodes: Option<usize>,
    /// Instead: training speed headless and with the console drawing (two runs),
    /// and the console's frame rate.
    #[arg(long, conflicts_with = "pytorch")]
    console: bool,
    /// Instead: the browser view's server: a probe, the outcome map, and a
    /// probe's round trip over a websocket.
    #[arg(long, conflicts_with_all = ["pytorch", "console"])]
    web: bool,
    /// Instead: the detector on rendered 640x480 frames, one core (median ms per frame).
    #[arg(long, conflicts_with_all = ["pytorch", "console", "web"])]
    detect: bool,
    /// Instead: planning a stacking scene with the shipped stacking policy and the
    /// refinement, one core (median and 95th percentile, s).
    #[arg(long, conflicts_with_all = ["pytorch", "console", "web", "detect"])]
    stack: bool,
    /// With --console: headless and console phases, alternated this many times.
    #[arg(value_parser = crate::cli::count, long, default_value_t = 3, requires = "console", allow_negative_numbers = true)]
    repeats: usize,
    #[arg(long)]
    json: bool,
    /// Also time the same update in PyTorch on one thread with this Python
    /// (one with torch installed), and report the speed-up.
    #[arg(long, value_name = "PYTHON")]
    pytorch: Option<PathBuf>,
    /// Instead: ours beside what a user would write instead, with this Python
    /// (numpy rollouts, the PyTorch update; a peer whose module is missing is
    /// reported unavailable), interleaved on one thread, each as a ratio, and
    /// the probe and the outcome map against their FLOP floor. With
    /// --detect: the detector beside the OpenCV pipeline alone, in more
    /// pairs of passes.
    #[arg(long, value_name = "PYTHON", conflicts_with_all = ["pytorch", "console", "web", "stack"])]
    peers: Option<PathBuf>,
}

#[derive(Serialize)]
struct BenchReport {
    preset: String,
    /// Median wall time of one full IBC-DMP update at the preset's batch sizes.
    full_update_ms: f64,
    full_update_ms_p10: f64,
    full_update_ms_p90: f64,
    updates_per_s: f64,
    env_steps_per_s: f64,
    /// Training episodes (T steps and their updates) per second, IBC-DMP.
    episodes_per_s: f64,
    /// Median of the demonstration chain for the shipped set: load, Table I, build.
    demo_chain_ms: f64,
    /// Median of the trajectory optimiser on the fixed-goal scene (default settings, one core).
    optimise_ms: f64,
    /// Its rollouts a second at that median (population x iterations of them).
    optimise_rollouts_per_s: f64,
    /// With `--pytorch`: the same update in PyTorch, one thread, and ours' speed-up over it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pytorch: Option<PytorchReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    speedup_vs_pytorch: Option<f64>,
}

pub fn run(args: BenchArgs) -> Result<()> {
    if args.updates < 10 {
        bail!(
            "--updates {}: expected at least 10 timed updates",
            args.updates
        );
    }
    if args.episodes == Some(0) {
        bail!("--episodes 0: expected at least 1 timed episode");
    }
    if args.repeats == 0 {
        bail!("--repeats 0: expected at least 1 headless and console phase");
    }
    if args.detect {
        return match &args.peers {
            Some(python) => super::bench_peers::run_detection(python, args.json),
            None => super::bench_detect::run(args.json),
        };
    }
    if args.stack {
        return super::bench_stack::run(args.json);
    }
    if args.web {
        return super::bench_web::run(args.json);
    }
    if let Some(python) = &args.peers {
        return super::bench_peers::run(python, &args.preset, args.updates, args.json);
    }
    let preset = Preset::load(&args.preset)?;
    if args.console {
        return super::bench_console::run(
            &preset,
            args.episodes.unwrap_or(12),
            args.repeats,
            args.json,
        );
    }
    let episodes = args.episodes.unwrap_or(4);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    // Update cost does not depend on the data: random transitions fill the buffers.
    let demos = train::random_transitions(&preset, preset.agent.demo_size, &mut rng)?;
    let mut trainer = Trainer::new(&preset, AgentKind::Ibc, 0, &demos)?;

    let updates = args.updates;
    // First, so a bad interpreter fails before the long part.
    let pytorch = match &args.pytorch {
        Some(python) => Some(time_pytorch(python, &preset, updates)?),
        None => None,
    };
    let mut times = trainer.time_updates(updates / 5 + 1, updates);
    times.sort_by(f64::total_cmp);
    let full_update_ms = percentile(&times, 0.5) * 1e3;

    let scene = task::fixed_scene(&preset.task);
    let env_steps_per_s = env_steps_per_s(&preset, scene);

    // Past the update_after warm-up so every episode carries its updates.
    trainer.skip_warmup();
    let started = Instant::now();
    for _ in 0..episodes {
        trainer.run_episode()?;
    }
    let episodes_per_s = episodes as f64 / started.elapsed().as_secs_f64();

    let chain = ibc_dmp::rl::demo::time_chain(&preset, 10)?;
    let optimise = optimise_times(&preset, scene);

    let report = BenchReport {
        preset: preset.name.clone(),
        full_update_ms,
        full_update_ms_p10: percentile(&times, 0.1) * 1e3,
        full_update_ms_p90: percentile(&times, 0.9) * 1e3,
        updates_per_s: 1e3 / full_update_ms,
        env_steps_per_s,
        episodes_per_s,
        demo_chain_ms: chain.total.median_ms,
        optimise_ms: percentile(&optimise, 0.5),
        optimise_rollouts_per_s: optimise_rollouts() as f64 / percentile(&optimise, 0.5) * 1e3,
        speedup_vs_pytorch: pytorch.as_ref().map(|p| p.full_update_ms / full_update_ms),
        pytorch,
    };
    if args.json {
        emit(&serde_json::to_string(&report)?);
    } else {
        print_bench(&preset, &report);
    }
    Ok(())
}

/// Environment steps a second, rolling out a do-nothing policy on `scene`.
fn env_steps_per_s(preset: &Preset, scene: task::Scene) -> f64 {
    let steps = 20_000usize;
    let started = Instant::now();
    let mut done = 0;
    while done < steps {
        done += task::rollout(preset, scene, |_| [0.0; 3]).steps();
    }
    done as f64 / started.elapsed().as_secs_f64()
}

fn print_bench(preset: &Preset, report: &BenchReport) {
    emit(&format!(
        "full IBC update (batches {}+{} critic, {}+{} actor): median {:.3} ms (p10 {:.3}, p90 {:.3}), {:.0} updates/s",
        preset.agent.critic_demo_batch,
        preset.agent.critic_replay_batch,
        preset.agent.actor_demo_batch,
        preset.agent.actor_replay_batch,
        report.full_update_ms,
        report.full_update_ms_p10,
        report.full_update_ms_p90,
        report.updates_per_s
    ));
    emit(&format!(
        "environment: {:.0} steps/s",
        report.env_steps_per_s
    ));
    emit(&format!(
        "training, end to end: {:.2} episodes/s",
        report.episodes_per_s
    ));
    emit(&format!(
        "trajectory optimiser, fixed-goal scene: {:.0} ms median ({} rollouts: {:.0} a second)",
        report.optimise_ms,
        optimise_rollouts(),
        report.optimise_rollouts_per_s
    ));
    if let (Some(p), Some(speedup)) = (&report.pytorch, report.speedup_vs_pytorch) {
        emit(&format!(
            "PyTorch {} (one thread), same update: median {:.3} ms (p10 {:.3}, p90 {:.3}); ours is {speedup:.2}x faster",
            p.torch, p.full_update_ms, p.full_update_ms_p10, p.full_update_ms_p90
        ));
    }
}
