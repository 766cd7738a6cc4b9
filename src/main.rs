//! `ibcdmp`: the command line. Parses, calls a command, maps errors to exit codes.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use ibc_dmp::config::Preset;
use ibc_dmp::task::{self, Episode, Scene};
use serde::Serialize;
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(name = "ibcdmp", version, about = "IBC-DMP: reinforcement learning from human demonstrations for robot motion planning")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Roll out one DMP episode and print its trajectory and rewards.
    Rollout(RolloutArgs),
}

#[derive(clap::Args, Debug)]
struct RolloutArgs {
    /// Preset file (or a shipped preset name: paper, reference-code, quick).
    #[arg(long, default_value = "presets/paper.toml")]
    preset: PathBuf,
    /// Start position x,y,z (m); default from the preset.
    #[arg(long)]
    start: Option<String>,
    /// Goal position x,y,z (m); default: the preset's fixed-goal test case.
    #[arg(long)]
    goal: Option<String>,
    /// Obstacle position x,y,z (m), the centre of the cylinder's top.
    #[arg(long)]
    obstacle: Option<String>,
    /// f = 0 at every step.
    #[arg(long, group = "source")]
    zero: bool,
    /// Forces from a CSV file of rows fx,fy,fz (header optional, at least T rows).
    #[arg(long, group = "source")]
    actions: Option<PathBuf>,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    json: bool,
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Rollout(args)) => rollout(args),
        None => overview(),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(2);
    }
}

/// What `cargo run --release` shows until the terminal UI exists.
fn overview() -> Result<()> {
    let preset = Preset::load(Path::new("presets/paper.toml"))?;
    let scene = task::fixed_scene(&preset.task);
    let ep = task::rollout(&preset, scene, |_| [0.0; 3]);
    println!("ibc-dmp: the multi-DoF DMP planner of the IBC-DMP paper\n");
    println!("Fixed-goal test case with f = 0 (preset `{}`):", preset.name);
    print_summary(&preset, &ep);
    println!("\nCommands (ibcdmp <command> --help for flags):");
    println!("  rollout   roll out one episode (--zero or --actions FILE.csv), --json for the trajectory");
    Ok(())
}

fn rollout(args: RolloutArgs) -> Result<()> {
    let preset = Preset::load(&args.preset)?;
    let fixed = task::fixed_scene(&preset.task);
    let scene = Scene {
        start: parse_point("--start", args.start.as_deref())?.unwrap_or(fixed.start),
        goal: parse_point("--goal", args.goal.as_deref())?.unwrap_or(fixed.goal),
        obstacle: parse_point("--obstacle", args.obstacle.as_deref())?.unwrap_or(fixed.obstacle),
    };
    let ep = if let Some(path) = &args.actions {
        let forces = read_actions(path, preset.dmp.steps)?;
        let mut t = 0;
        task::rollout(&preset, scene, |_| {
            t += 1;
            forces[t - 1]
        })
    } else if args.zero {
        task::rollout(&preset, scene, |_| [0.0; 3])
    } else {
        bail!("choose an action source: --zero or --actions FILE.csv");
    };
    if args.json {
        #[derive(Serialize)]
        struct Out<'a> {
            preset: &'a str,
            formulation: ibc_dmp::config::Formulation,
            steps: usize,
            #[serde(flatten)]
            episode: &'a Episode,
        }
        let out = Out {
            preset: &preset.name,
            formulation: preset.dmp.formulation,
            steps: ep.steps(),
            episode: &ep,
        };
        emit(&serde_json::to_string(&out)?);
    } else {
        print_summary(&preset, &ep);
    }
    Ok(())
}

/// Prints a line; a closed pipe (`| head`) ends the program quietly.
fn emit(line: &str) {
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

fn print_summary(preset: &Preset, ep: &Episode) {
    let s = &ep.scene;
    let f = |p: &[f64; 3]| format!("({:.3}, {:.3}, {:.3})", p[0], p[1], p[2]);
    println!(
        "  start {}  goal {}  obstacle top {}",
        f(&s.start),
        f(&s.goal),
        f(&s.obstacle)
    );
    println!(
        "  {} steps ({:?} formulation), L-AR {:.4}, return {:.2}, final error {:.4} m, {}{}",
        ep.steps(),
        preset.dmp.formulation,
        ep.l_ar,
        ep.total_reward,
        ep.final_error,
        if ep.collided { "COLLIDED" } else { "no collision" },
        if ep.terminated_early { ", ended at the goal" } else { "" }
    );
}

/// Parses "x,y,z" into finite numbers.
fn parse_point(flag: &str, text: Option<&str>) -> Result<Option<[f64; 3]>> {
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

/// Reads at least `steps` force rows fx,fy,fz.
fn read_actions(path: &Path, steps: usize) -> Result<Vec<[f64; 3]>> {
    let table = ibc_dmp::csv::read_table(path, 3)?;
    if table.rows.len() < steps {
        bail!(
            "{}: {} action rows, expected at least {steps} (one per step)",
            path.display(),
            table.rows.len()
        );
    }
    Ok(table.rows.iter().map(|r| [r[0], r[1], r[2]]).collect())
}
