//! The command line: each command parses its flags, calls the library, prints and maps errors to exit codes.
//! May import `app`, `arm`, `detect`, `geom`, `rl`, `stack`, `store`, `study`, `tui`, `util` and `web` (the library, as `ibc_dmp`).
//!
//! The command layer: each command parses its flags, calls the library, prints.

pub mod arm;
pub mod bench;
pub mod bench_console;
pub mod bench_detect;
pub mod bench_stack;
pub mod bench_web;
pub mod demos;
pub mod detect;
pub mod optimise;
pub mod progress;
pub mod rollout;
pub mod stack;
pub mod study;
pub mod train;
pub mod tui;

use anyhow::{bail, Context, Result};
use ibc_dmp::rl::config::{limits, Preset};
use ibc_dmp::rl::demo;
use ibc_dmp::rl::policy::{Policy, Shipped};
use ibc_dmp::rl::transition::Transition;
use ibc_dmp::store::checkpoint;
use ibc_dmp::util::excerpt::{cut, MAX_CHARS};
use std::path::Path;

/// Prints a line; a closed pipe (`| head`) ends the program quietly.
/// A count argument (`--episodes`, `--n`): a whole number, 0 or more.
pub fn count(text: &str) -> Result<usize, String> {
    whole(text).and_then(|n| usize::try_from(n).map_err(|_| format!("{n}: too large")))
}

/// A whole-number argument (a seed, a count), 0 or more.
pub fn whole(text: &str) -> Result<u64, String> {
    let shown = ibc_dmp::util::excerpt::cut(text, ibc_dmp::util::excerpt::MAX_CHARS);
    match text.trim().parse::<u64>() {
        Ok(n) => Ok(n),
        Err(_) if text.trim().parse::<i128>().is_ok() => {
            Err(format!("{shown} is negative: expected a whole number, 0 or more"))
        }
        Err(_) if text.trim().parse::<f64>().is_ok() => {
            Err(format!("{shown} is not whole: expected a whole number, 0 or more"))
        }
        Err(_) => Err(format!("{shown}: expected a whole number, 0 or more")),
    }
}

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

/// Calls `then` (once) on Ctrl-C or SIGTERM, which from now on no longer end
/// the process (both are caught before this returns); a second one calls
/// `last` and exits at once (code 130): the files are written atomically.
pub fn on_interrupt(
    then: impl FnOnce() + Send + 'static,
    last: impl FnOnce() + Send + 'static,
) -> Result<()> {
    use tokio::signal::unix::{signal, SignalKind};
    let signals = tokio::runtime::Builder::new_current_thread()
        .enable_io()
        .build()
        .context("signal handling")?;
    let (mut interrupt, mut term) = {
        let _inside = signals.enter();
        (
            signal(SignalKind::interrupt()).context("catching Ctrl-C")?,
            signal(SignalKind::terminate()).context("catching SIGTERM")?,
        )
    };
    std::thread::spawn(move || {
        let mut next = || {
            signals.block_on(async {
                tokio::select! {
                    _ = interrupt.recv() => {}
                    _ = term.recv() => {}
                }
            })
        };
        next();
        then();
        next();
        last();
        eprintln!("interrupted again: exiting now");
        std::process::exit(130);
    });
    Ok(())
}

/// What a second Ctrl-C does first where an arm may move: waits (at most a
/// second) for the e-stop the first one sent to have stopped it.
pub fn arm_stopped(requests: ibc_dmp::app::runtime::Requests) -> impl FnOnce() + Send + 'static {
    move || {
        let until = std::time::Instant::now() + std::time::Duration::from_secs(1);
        while requests.moving() && std::time::Instant::now() < until {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }
}

/// Parses "x,y,z" into finite numbers inside the workspace every preset keeps to.
pub fn parse_point(flag: &str, text: Option<&str>) -> Result<Option<[f64; 3]>> {
    let Some(full) = text else { return Ok(None) };
    let text = &cut(full, MAX_CHARS);
    let parts: Vec<&str> = full.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        bail!("{flag} {text:?}: expected three numbers x,y,z");
    }
    let w = limits::WORKSPACE;
    let mut p = [0.0; 3];
    for (i, s) in parts.iter().enumerate() {
        let part = cut(s, MAX_CHARS);
        let v: f64 = s
            .parse()
            .with_context(|| format!("{flag} {text:?}: {part:?} is not a number"))?;
        if !v.is_finite() {
            bail!("{flag} {text:?}: {part} is not a finite number");
        }
        if v.abs() > w {
            bail!("{flag} {text:?}: {v} is outside the workspace, expected -{w} to {w} m on each axis");
        }
        p[i] = v;
    }
    Ok(Some(p))
}

/// What a `--policy` names, read the same by every command.
#[derive(Debug, Clone, PartialEq)]
pub enum PolicyArg<'a> {
    /// A shipped policy, by one of the names of `Shipped::ALL`.
    Shipped(Shipped),
    /// A policy file, a checkpoint or a run directory.
    File(&'a Path),
}

impl PolicyArg<'_> {
    pub fn parse(path: &Path) -> PolicyArg<'_> {
        match path.to_str().and_then(Shipped::by_name) {
            Some(shipped) => PolicyArg::Shipped(shipped),
            None => PolicyArg::File(path),
        }
    }
}

/// `path` if it is there; else what a policy can be: the shipped names (the
/// nearest first), a policy file, a checkpoint or a run directory.
pub fn existing_policy(path: &Path) -> Result<&Path> {
    if path.exists() {
        return Ok(path);
    }
    let names: Vec<&str> = Shipped::ALL.iter().map(|s| s.name()).collect();
    let shown = path.display().to_string();
    bail!(
        "policy {}: no such file, nor a shipped policy: {}, or a policy file, a checkpoint or a run directory",
        cut(&shown, MAX_CHARS),
        ibc_dmp::util::names::expected_one_of(&shown, &names)
    )
}

/// A shipped policy by name (`stack`, `shipped`, `robot`), or one from a policy file, a
/// checkpoint, or a run directory (its policy.json).
pub fn load_policy(path: &Path) -> Result<Policy> {
    if let PolicyArg::Shipped(shipped) = PolicyArg::parse(path) {
        return Ok(shipped.load());
    }
    existing_policy(path)?;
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
/// the preset's default (`demo.source`: the shipped synthetic set through its DMP,
/// or the optimiser's paths).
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
        None => Ok(demo::default_transitions(preset)?),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shipped_name_is_a_shipped_policy_and_anything_else_a_file() {
        for shipped in Shipped::ALL {
            let name = Path::new(shipped.name());
            assert_eq!(PolicyArg::parse(name), PolicyArg::Shipped(shipped));
            assert_eq!(load_policy(name).unwrap(), shipped.load());
        }
        for file in ["robot.json", "runs/robot", "./robot", "Shipped"] {
            assert_eq!(
                PolicyArg::parse(Path::new(file)),
                PolicyArg::File(Path::new(file))
            );
        }
    }

    #[test]
    fn points_parse_inside_the_workspace_only() {
        assert_eq!(
            parse_point("--goal", Some("-0.1, 0.2,0.1")).unwrap(),
            Some([-0.1, 0.2, 0.1])
        );
        assert_eq!(parse_point("--goal", None).unwrap(), None);
        let err = parse_point("--start", Some("100,100,100")).unwrap_err();
        assert!(err.to_string().contains("-10 to 10 m"), "{err}");
        let long = "1".repeat(10_000) + ",0,0";
        let err = parse_point("--start", Some(&long)).unwrap_err();
        assert!(format!("{err:#}").len() < 400, "{err:#}");
    }

    fn fuzz_config() -> proptest::test_runner::Config {
        proptest::test_runner::Config::with_cases(ibc_dmp::fuzz_cases())
    }

    proptest::proptest! {
        #![proptest_config(fuzz_config())]

        #[test]
        fn fuzz_points_give_a_point_in_the_workspace_or_a_short_error(
            text in r"([ +-]?[0-9.eE+-]{0,8}(inf|nan)?[ ,]?){0,5}|\PC{0,200}"
        ) {
            match parse_point("--goal", Some(&text)) {
                Ok(Some(p)) => proptest::prop_assert!(p.iter().all(|v| v.abs() <= limits::WORKSPACE)),
                Ok(None) => proptest::prop_assert!(false, "a value was given"),
                Err(e) => {
                    let message = format!("{e:#}");
                    proptest::prop_assert!(message.len() < 600, "{}", message);
                }
            }
        }
    }
}
