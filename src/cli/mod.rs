//! The command layer: each command parses its flags, calls the library, prints.

pub mod bench;
pub mod bench_console;
pub mod demos;
pub mod rollout;
pub mod study;
pub mod train;
pub mod tui;

use anyhow::{bail, Context, Result};
use ibc_dmp::checkpoint;
use ibc_dmp::config::Preset;
use ibc_dmp::demo;
use ibc_dmp::policy::Policy;
use ibc_dmp::task::Transition;
use std::path::Path;

/// Prints a line; a closed pipe (`| head`) ends the program quietly.
pub fn emit(line: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if let Err(e) = writeln!(out, "{line}").and_then(|_| out.flush()) {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        eprintln!("error: cannot write to stdout: {e}");
        std::process::exit(2);
    }
}

/// Parses "x,y,z" into finite numbers.
pub fn parse_point(flag: &str, text: Option<&str>) -> Result<Option<[f64; 3]>> {
    let Some(text) = text else { return Ok(None) };
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        bail!("{flag} {text:?}: expected three numbers x,y,z");
    }
    let mut p = [0.0; 3];
    for (i, s) in parts.iter().enumerate() {
        let v: f64 = s
            .parse()
            .with_context(|| format!("{flag} {text:?}: {s:?} is not a number"))?;
        if !v.is_finite() {
            bail!("{flag} {text:?}: {s} is not a finite number");
        }
        p[i] = v;
    }
    Ok(Some(p))
}

/// A policy from a policy file, a checkpoint, or a run directory (its policy.json).
pub fn load_policy(path: &Path) -> Result<Policy> {
    if path.is_dir() {
        return Ok(Policy::load(&path.join("policy.json"))?);
    }
    if checkpoint::is_checkpoint(path) {
        let state = checkpoint::load(path)?;
        return Ok(Policy::new(
            state.kind,
            &state.preset,
            state.episode,
            state.nets.into_owned().actor,
        ));
    }
    Ok(Policy::load(path)?)
}

/// Demonstration transitions: a built demo buffer (binary or 25-column CSV), or
/// the shipped (synthetic) set built through this preset's DMP.
pub fn demo_transitions(preset: &Preset, path: Option<&Path>) -> Result<Vec<Transition>> {
    match path {
        Some(p) if p.extension().is_some_and(|e| e == "csv") => Ok(demo::read_transitions_csv(p)?),
        Some(p) => {
            let transitions = demo::load_transitions(p)?;
            if transitions.is_empty() {
                bail!(
                    "{}: no transitions, expected a demo buffer of at least one",
                    p.display()
                );
            }
            Ok(transitions)
        }
        None => {
            let trials = demo::shipped_trials()?;
            Ok(demo::build(&trials, preset).transitions)
        }
    }
}
