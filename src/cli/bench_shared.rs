//! What `ibcdmp bench` and `bench --peers` both time: the PyTorch twin of the
//! update, run with a given Python, and the trajectory optimiser.

use anyhow::{ensure, Context, Result};
use ibc_dmp::rl::config::Preset;
use ibc_dmp::rl::task;
use serde::de::DeserializeOwned;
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
    let mut command = Command::new(python);
    command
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
        .args(["--buffer", &a.demo_size.to_string()]);
    run_script(command, PYTORCH_SCRIPT, "--pytorch", python, "PyTorch")
}

/// Runs a peer's Python `script`, fed on stdin to `command` (the interpreter
/// `python` with the script's arguments): the one JSON line it prints, or an
/// error naming `flag`, the interpreter and `what` ran.
pub fn run_script<T: DeserializeOwned>(
    mut command: Command,
    script: &str,
    flag: &str,
    python: &Path,
    what: &str,
) -> Result<T> {
    let python = python.display();
    let mut child = command
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("{flag} {python}: cannot start it"))?;
    // An interpreter that exits without reading closes the pipe: its status and
    // stderr below say why.
    let sent = (child.stdin.take().expect("stdin is piped")).write_all(script.as_bytes());
    if let Err(e) = sent {
        ensure!(
            e.kind() == std::io::ErrorKind::BrokenPipe,
            "{flag} {python}: cannot send it the {what} script: {e}"
        );
    }
    let out = child.wait_with_output()?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    ensure!(
        out.status.success(),
        "{flag} {python}: the {what} benchmark failed ({}): {}",
        out.status,
        stderr.lines().last().unwrap_or("no message")
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(stdout.trim()).with_context(|| {
        format!(
            "{flag} {python}: expected one JSON line from the {what} script, got {:?}",
            ibc_dmp::util::excerpt::cut(stdout.trim(), 200)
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
