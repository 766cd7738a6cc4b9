//! `ibcdmp train` and `ibcdmp eval`: the first clients of a training session.

use super::{demo_transitions, emit, load_policy};
use anyhow::{bail, Result};
use ibc_dmp::rl::agent::AgentKind;
use ibc_dmp::rl::config::Preset;
use ibc_dmp::rl::eval::{self, EvalReport};
use ibc_dmp::rl::train::Trainer;
use ibc_dmp::store::run::RunDir;
use ibc_dmp::store::session::{Command, Event, Session};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    /// Preset file or shipped preset name.
    #[arg(long, default_value = "presets/paper.toml")]
    preset: PathBuf,
    /// ibc, demo, ddpg, ebc or qfilter.
    #[arg(long, default_value = "ibc")]
    agent: AgentKind,
    #[arg(value_parser = crate::cli::whole, long, default_value_t = 0, allow_negative_numbers = true)]
    seed: u64,
    /// Episodes to reach (default: the preset's train.episodes).
    #[arg(value_parser = crate::cli::count, long, allow_negative_numbers = true)]
    episodes: Option<usize>,
    /// Run directory (default runs/<agent>-s<seed>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue the run in this directory from its last checkpoint.
    #[arg(long, conflicts_with_all = ["agent", "seed", "out", "preset", "demos"])]
    resume: Option<PathBuf>,
    /// Demonstration transitions (a buffer from `demos build`, or 25-column CSV);
    /// default: the shipped synthetic set.
    #[arg(long)]
    demos: Option<PathBuf>,
    /// Write a checkpoint every this many episodes (and at the end).
    #[arg(value_parser = crate::cli::count, long, default_value_t = 10, allow_negative_numbers = true)]
    checkpoint_every: usize,
    /// One JSON event per line on stdout instead of a progress bar.
    #[arg(long)]
    json: bool,
}

pub fn train(args: TrainArgs) -> Result<()> {
    if args.checkpoint_every == 0 {
        bail!("--checkpoint-every 0: expected at least 1 (episodes between checkpoints)");
    }
    let (dir, trainer, target) = open_run(&args)?;
    if let Some(pid) = dir.took_over() {
        eprintln!(
            "note: {} was locked by process {pid}, which no longer runs; took its lock over",
            dir.path.display()
        );
    }
    let path = dir.path.clone();
    let kind = trainer.kind();
    let done = trainer.episode();
    if !args.json {
        eprintln!(
            "training {} (seed {}) on preset `{}` to episode {target} in {}{}",
            kind.label(),
            trainer.seed(),
            trainer.preset().name,
            path.display(),
            if done > 0 {
                format!(", resuming after episode {done}")
            } else {
                String::new()
            }
        );
    }
    let session = Session::start(trainer, target, Some(dir), args.checkpoint_every);
    // Ctrl-C (or SIGTERM) checkpoints and ends the run, as `x` does in the console.
    let commands = session.commands();
    super::on_interrupt(
        move || {
            let _ = commands.send(Command::Stop);
        },
        || {},
    )?;
    let outcome = watch(&session, args.json, target, done, &path)?;
    session.join();
    outcome?;
    if !args.json {
        eprintln!(
            "done: {}/policy.json (evaluate with `ibcdmp eval --policy {}`)",
            path.display(),
            path.display()
        );
    }
    Ok(())
}

/// The run to train and the episode it trains to: resumed from its
/// directory, or new from the preset (and its demonstrations) in a new one.
fn open_run(args: &TrainArgs) -> Result<(RunDir, Trainer, usize)> {
    Ok(match &args.resume {
        Some(path) => {
            let (dir, state, mut info) = RunDir::resume(path)?;
            if let Some(n) = args.episodes {
                dir.retarget(&mut info, n, state.episode)?;
            }
            let episodes = info.episodes;
            (dir, Trainer::resume(state), episodes)
        }
        None => {
            let preset = Preset::load(&args.preset)?;
            let episodes = args.episodes.unwrap_or(preset.train.episodes);
            let demos = if args.agent == AgentKind::Ddpg {
                Vec::new()
            } else {
                demo_transitions(&preset, args.demos.as_deref())?
            };
            let trainer = Trainer::new(&preset, args.agent, args.seed, &demos)?;
            let out = args
                .out
                .clone()
                .unwrap_or_else(|| PathBuf::from(format!("runs/{}-s{}", args.agent, args.seed)));
            let dir = RunDir::create(&out, &trainer.snapshot(), episodes)?;
            (dir, trainer, episodes)
        }
    })
}

/// Shows the session's events (JSON lines, or a progress bar or a line every
/// 10 episodes) until its last: how the run ended.
fn watch(
    session: &Session,
    json: bool,
    target: usize,
    done: usize,
    path: &Path,
) -> Result<Result<()>> {
    let bar = (!json && std::io::stderr().is_terminal()).then(|| {
        let b = ProgressBar::new(target as u64);
        b.set_style(
            ProgressStyle::with_template(
                "{bar:40.cyan/blue} {pos}/{len} episodes  {msg}  [{elapsed} < {eta}]",
            )
            .expect("valid template"),
        );
        b.set_position(done as u64);
        b
    });
    let mut recent: Vec<f64> = Vec::new();
    let mut outcome = Ok(());
    for event in session.subscribe() {
        if json {
            emit(&serde_json::to_string(&event)?);
        }
        match &event {
            Event::Episode(e) => {
                recent.push(e.l_ar);
                let window = &recent[recent.len().saturating_sub(10)..];
                let mean = window.iter().sum::<f64>() / window.len() as f64;
                if let Some(b) = &bar {
                    b.set_position(e.episode as u64);
                    b.set_message(format!(
                        "L-AR {:.3} (last 10: {mean:.3})  {:.0} updates/s",
                        e.l_ar, e.updates_per_s
                    ));
                } else if !json && e.episode % 10 == 0 {
                    eprintln!(
                        "episode {:>5}  L-AR {:.3}  last-10 mean {mean:.3}",
                        e.episode, e.l_ar
                    );
                }
            }
            Event::Failed { message, .. } => outcome = Err(anyhow::anyhow!("{message}")),
            Event::Stopped { episode } => {
                outcome = Err(anyhow::anyhow!(
                    "interrupted at episode {episode}/{target}: checkpointed in {}; continue with `ibcdmp train --resume {}`",
                    path.display(),
                    path.display()
                ))
            }
            _ => {}
        }
        if event.is_final() {
            break;
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    Ok(outcome)
}

#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// policy.json, checkpoint.bin, a run directory, or a shipped policy: `shipped`, `robot`.
    #[arg(long)]
    policy: PathBuf,
    /// Preset for the test domain (default: the policy's own).
    #[arg(long)]
    preset: Option<PathBuf>,
    /// Test-domain episodes (default: the preset's train.eval_episodes).
    #[arg(value_parser = crate::cli::count, long, allow_negative_numbers = true)]
    episodes: Option<usize>,
    /// Seed of the test scenes.
    #[arg(value_parser = crate::cli::whole, long, default_value_t = 0, allow_negative_numbers = true)]
    seed: u64,
    /// The optimality gap against the trajectory optimiser on this many of the
    /// test scenes (and the fixed goal); 0: none. About 0.2 s per scene per core.
    #[arg(value_parser = crate::cli::count, long, default_value_t = eval::GAP_SCENES, allow_negative_numbers = true)]
    gap_scenes: usize,
    #[arg(long)]
    json: bool,
}

pub fn evaluate(args: EvalArgs) -> Result<()> {
    let policy = load_policy(&args.policy)?;
    let preset = match &args.preset {
        Some(p) => Preset::load(p)?,
        None => policy.preset.clone(),
    };
    let episodes = args.episodes.unwrap_or(preset.train.eval_episodes);
    if episodes == 0 {
        bail!("--episodes 0: expected at least 1");
    }
    // An evaluation writes nothing part-way: Ctrl-C says so rather than nothing.
    super::on_interrupt(
        || {
            eprintln!(
            "eval interrupted: nothing was lost or written (an evaluation only reads the policy); run it again, with fewer --episodes for a quicker answer"
        );
            std::process::exit(130);
        },
        || {},
    )?;
    let progress =
        super::progress::Progress::new("eval", "steps", eval::steps(episodes, args.gap_scenes));
    let report = eval::evaluate_with_gap(
        &policy,
        &preset,
        episodes,
        args.seed,
        args.gap_scenes,
        &|done| {
            let doing = if done < episodes {
                "test episodes"
            } else {
                "the optimiser on the gap scenes"
            };
            progress.at(done, doing)
        },
    );
    progress.finish();
    let report = report?;
    if args.json {
        #[derive(serde::Serialize)]
        struct Out<'a> {
            agent: AgentKind,
            trained_episodes: usize,
            preset: &'a str,
            #[serde(flatten)]
            report: &'a EvalReport,
        }
        emit(&serde_json::to_string(&Out {
            agent: policy.agent,
            trained_episodes: policy.episode,
            preset: &preset.name,
            report: &report,
        })?);
    } else {
        print_eval(&policy.agent, policy.episode, &report, &args.policy);
    }
    Ok(())
}

fn print_eval(agent: &AgentKind, trained: usize, r: &EvalReport, path: &Path) {
    emit(&format!(
        "{} ({} training episodes) from {}",
        agent.label(),
        trained,
        path.display()
    ));
    emit(&format!(
        "  test domain, {} episodes: L-AR {:.4} +- {:.4}, collision rate {:.1} %, mean final error {:.4} m",
        r.episodes,
        r.l_ar_mean,
        r.l_ar_std,
        100.0 * r.collision_rate,
        r.final_error_mean
    ));
    emit(&format!(
        "  fixed goal: L-AR {:.4}, final error {:.4} m, {}",
        r.fixed.l_ar,
        r.fixed.final_error,
        if r.fixed.collided {
            "COLLIDED"
        } else {
            "no collision"
        }
    ));
    let describe = |p: &ibc_dmp::rl::paths::PathMetrics| {
        format!(
            "length {:.2} x straight, highest {:.3} m, {:.3} m outside the region, peak speed {:.2} m/s, peak acceleration {:.1} m/s^2",
            p.length_ratio, p.highest_point, p.outside_region, p.peak_speed, p.peak_acceleration
        )
    };
    if let Some(p) = &r.paths_mean {
        emit(&format!("  test paths (means): {}", describe(p)));
        let far = |p: &ibc_dmp::rl::paths::PathMetrics| p.outside_region > 0.02;
        let inside: Vec<_> = r
            .paths
            .iter()
            .zip(&r.goal_outside)
            .filter(|(_, &g)| g <= 0.02)
            .collect();
        emit(&format!(
            "  {} of {} test paths leave the region by more than 2 cm; {} of the {} whose goal lies within 2 cm of it",
            r.paths.iter().filter(|p| far(p)).count(),
            r.paths.len(),
            inside.iter().filter(|(p, _)| far(p)).count(),
            inside.len()
        ));
    }
    if let Some(p) = &r.fixed_path {
        emit(&format!("  fixed-goal path: {}", describe(p)));
    }
    if let Some(g) = &r.optimality_gap {
        emit(&format!(
            "  optimality gap (optimiser's L-AR - the policy's): {:.3} mean over {} test scenes, {:.3} on the fixed goal (optimiser {:.3})",
            g.mean, g.scenes, g.fixed, g.fixed_optimal_l_ar
        ));
        if let Some(p) = &g.optimal_paths_mean {
            emit(&format!(
                "  the optimiser's paths there (means): {}",
                describe(p)
            ));
        }
    }
}
