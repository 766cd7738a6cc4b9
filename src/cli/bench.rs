//! `ibcdmp bench`: gradient updates, environment steps and episodes per second.

use super::emit;
use anyhow::{bail, Context, Result};
use ibc_dmp::rl::agent::AgentKind;
use ibc_dmp::rl::config::Preset;
use ibc_dmp::rl::task;
use ibc_dmp::rl::train::{self, Trainer};
use ibc_dmp::util::stats::percentile;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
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
}

/// The PyTorch twin of the full update, run by `--pytorch`.
const PYTORCH_SCRIPT: &str = include_str!("../../benches/pytorch_update.py");

#[derive(Serialize, serde::Deserialize)]
struct PytorchReport {
    torch: String,
    full_update_ms: f64,
    full_update_ms_p10: f64,
    full_update_ms_p90: f64,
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

/// Runs the embedded PyTorch script with `python` at the preset's sizes.
fn time_pytorch(python: &Path, preset: &Preset, updates: usize) -> Result<PytorchReport> {
    let a = &preset.agent;
    let list = |v: &[usize]| {
        v.iter()
            .map(|n| n.to_string())
            .collect::<Vec<_>>()
            .join(",")
    };
    let mut child = Command::new(python)
        .args(["-", "--json", "--updates", &updates.to_string()])
        .args(["--actor-hidden", &list(&a.actor_hidden)])
        .args(["--critic-hidden", &list(&a.critic_hidden)])
        .args([
            "--batches",
            &list(&[
                a.critic_demo_batch,
                a.critic_replay_batch,
                a.actor_demo_batch,
                a.actor_replay_batch,
            ]),
        ])
        .args(["--buffer", &a.demo_size.to_string()])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("--pytorch {}: cannot start it", python.display()))?;
    // An interpreter that exits without reading closes the pipe: its status and
    // stderr below say why.
    let sent = (child.stdin.take().expect("stdin is piped")).write_all(PYTORCH_SCRIPT.as_bytes());
    if let Err(e) = sent {
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            bail!(
                "--pytorch {}: cannot send it the script: {e}",
                python.display()
            );
        }
    }
    let out = child.wait_with_output()?;
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr);
        bail!(
            "--pytorch {}: the PyTorch benchmark failed ({}): {}",
            python.display(),
            out.status,
            stderr.lines().last().unwrap_or("no message")
        );
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(stdout.trim()).with_context(|| {
        format!(
            "--pytorch {}: expected one JSON line with full_update_ms, got {:?}",
            python.display(),
            stdout.trim()
        )
    })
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
        return super::bench_detect::run(args.json);
    }
    if args.stack {
        return super::bench_stack::run(args.json);
    }
    if args.web {
        return super::bench_web::run(args.json);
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

/// The rollouts of one run of the optimiser at its default settings.
fn optimise_rollouts() -> usize {
    let cfg = ibc_dmp::rl::optimise::OptimiseConfig::default();
    cfg.population * cfg.iterations
}

/// Three runs of the trajectory optimiser on `scene` (ms), sorted.
fn optimise_times(preset: &Preset, scene: task::Scene) -> Vec<f64> {
    let mut optimise: Vec<f64> = (0..3)
        .map(|seed| {
            let cfg = ibc_dmp::rl::optimise::OptimiseConfig {
                seed,
                ..Default::default()
            };
            let t = Instant::now();
            ibc_dmp::rl::optimise::optimise(preset, scene, &cfg);
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    optimise.sort_by(f64::total_cmp);
    optimise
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
