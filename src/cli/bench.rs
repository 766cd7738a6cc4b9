//! `ibcdmp bench`: gradient updates, environment steps and episodes per second.

use super::emit;
use anyhow::Result;
use ibc_dmp::agent::AgentKind;
use ibc_dmp::config::Preset;
use ibc_dmp::task;
use ibc_dmp::train::{self, Trainer};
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
    #[arg(long, default_value_t = 300)]
    updates: usize,
    /// Timed training episodes, end to end.
    #[arg(long, default_value_t = 4)]
    episodes: usize,
    #[arg(long)]
    json: bool,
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
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

pub fn run(args: BenchArgs) -> Result<()> {
    let preset = Preset::load(&args.preset)?;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    // Update cost does not depend on the data: random transitions fill the buffers.
    let demos = train::random_transitions(&preset, preset.agent.demo_size, &mut rng);
    let mut trainer = Trainer::new(&preset, AgentKind::Ibc, 0, &demos)?;

    let updates = args.updates.max(10);
    let mut times = trainer.time_updates(updates / 5 + 1, updates);
    times.sort_by(f64::total_cmp);
    let full_update_ms = percentile(&times, 0.5) * 1e3;

    let steps = 20_000usize;
    let scene = task::fixed_scene(&preset.task);
    let started = Instant::now();
    let mut done = 0;
    while done < steps {
        done += task::rollout(&preset, scene, |_| [0.0; 3]).steps();
    }
    let env_steps_per_s = done as f64 / started.elapsed().as_secs_f64();

    // Past the update_after warm-up so every episode carries its updates.
    trainer.state.total_steps = trainer.state.total_steps.max(preset.agent.update_after);
    let started = Instant::now();
    for _ in 0..args.episodes.max(1) {
        trainer.run_episode()?;
    }
    let episodes_per_s = args.episodes.max(1) as f64 / started.elapsed().as_secs_f64();

    let chain = ibc_dmp::demo::time_chain(&preset, 10)?;

    let report = BenchReport {
        preset: preset.name.clone(),
        full_update_ms,
        full_update_ms_p10: percentile(&times, 0.1) * 1e3,
        full_update_ms_p90: percentile(&times, 0.9) * 1e3,
        updates_per_s: 1e3 / full_update_ms,
        env_steps_per_s,
        episodes_per_s,
        demo_chain_ms: chain.total.median_ms,
    };
    if args.json {
        emit(&serde_json::to_string(&report)?);
    } else {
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
    }
    Ok(())
}
