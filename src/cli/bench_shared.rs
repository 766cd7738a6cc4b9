//! What `ibcdmp bench` and `bench --peers` both time: the PyTorch twin of the
//! update, run with a given Python, and the trajectory optimiser.

use anyhow::{bail, Context, Result};
use ibc_dmp::rl::config::Preset;
use ibc_dmp::rl::task;
use serde::Serialize;
use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Instant;

/// The PyTorch twin of the full update, run by `--pytorch`.
const PYTORCH_SCRIPT: &str = include_str!("../../benches/pytorch_update.py");

#[derive(Serialize, serde::Deserialize)]
pub(super) struct PytorchReport {
    pub(super) torch: String,
    pub(super) full_update_ms: f64,
    pub(super) full_update_ms_p10: f64,
    pub(super) full_update_ms_p90: f64,
}

/// Runs the embedded PyTorch script with `python` at the preset's sizes.
pub(super) fn time_pytorch(
    python: &Path,
    preset: &Preset,
    updates: usize,
) -> Result<PytorchReport> {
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

/// The rollouts of one run of the optimiser at its default settings.
pub(super) fn optimise_rollouts() -> usize {
    let cfg = ibc_dmp::rl::optimise::OptimiseConfig::default();
    cfg.population * cfg.iterations
}

/// Three runs of the trajectory optimiser on `scene` (ms), sorted.
pub(super) fn optimise_times(preset: &Preset, scene: task::Scene) -> Vec<f64> {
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
