//! `ibcdmp demos ...`: synthesise, inspect and translate the human demonstrations
//! (paper section IV). Thin: parsing and printing here, the logic in `ibc_dmp::rl::demo`.

use anyhow::{bail, Result};
use clap::{Args, Subcommand, ValueEnum};
use ibc_dmp::rl::config::{Formulation, Preset};
use ibc_dmp::rl::demo::{self, BuildOptions, DemoGoal, FileKind, TableOne, TrialSet};
use serde_json::json;
use std::fmt::Write;
use std::path::{Path, PathBuf};

#[derive(Args, Debug, Clone)]
pub struct PresetArg {
    /// Preset file, or a shipped preset's name or `presets/NAME.toml` path.
    #[arg(long, default_value = "presets/paper.toml")]
    pub preset: PathBuf,
}

#[derive(Args, Debug, Clone)]
pub struct SourceArgs {
    /// Hand trajectories (`trial,t,x,y,z`, see data/README.md); default: the shipped synthetic set.
    pub file: Option<PathBuf>,
    /// The per-trial table of goal and obstacle; default: FILE's `.trials.csv` beside it.
    #[arg(long, requires = "file")]
    pub table: Option<PathBuf>,
}

#[derive(Subcommand, Debug)]
pub enum DemosCommand {
    /// Synthesise hand trajectories following the recording protocol of section IV-A.
    Synth {
        #[arg(value_parser = crate::cli::count, long, default_value_t = demo::SHIPPED_TRIALS, allow_negative_numbers = true)]
        trials: usize,
        #[arg(value_parser = crate::cli::whole, long, default_value_t = demo::SHIPPED_SEED, allow_negative_numbers = true)]
        seed: u64,
        /// Trajectory file to write; the per-trial table goes to NAME.trials.csv beside it.
        #[arg(long)]
        out: PathBuf,
        /// Overwrite files at --out that hold something other than a trajectory pair.
        #[arg(long)]
        force: bool,
        #[command(flatten)]
        preset: PresetArg,
    },
    /// Print Table I: path length, maximal and average speed before and after normalisation.
    Stats {
        #[command(flatten)]
        source: SourceArgs,
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        preset: PresetArg,
    },
    /// Translate hand trajectories into the demo buffer (section IV-C) and report.
    Build {
        #[command(flatten)]
        source: SourceArgs,
        /// Where to write the demo buffer.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Buffer format; `auto` writes CSV for a `.csv` name, binary otherwise.
        #[arg(long, value_enum, default_value_t = BufferFormat::Auto)]
        format: BufferFormat,
        /// Override the preset's DMP formulation.
        #[arg(long, value_enum)]
        formulation: Option<FormulationArg>,
        /// The DMP's goal x_g: the trial's goal marker or the hand's last sample.
        #[arg(long, value_enum, default_value_t = GoalArg::Marker)]
        goal: GoalArg,
        /// Overwrite a file at --out that holds something other than a demo buffer.
        #[arg(long)]
        force: bool,
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        preset: PresetArg,
    },
    /// Read and validate the authors' 25-column transition CSV; optionally convert it.
    Import {
        file: PathBuf,
        /// Write the transitions here (binary, or CSV for a `.csv` name).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Overwrite a file at --out that holds something other than a demo buffer.
        #[arg(long)]
        force: bool,
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        preset: PresetArg,
    },
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum BufferFormat {
    Auto,
    Binary,
    Csv,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum FormulationArg {
    Paper,
    Reference,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum GoalArg {
    Marker,
    HandEnd,
}

pub fn run(cmd: DemosCommand) -> Result<()> {
    match cmd {
        DemosCommand::Synth {
            trials,
            seed,
            out,
            force,
            preset,
        } => {
            demo::check_output(&out, FileKind::Trajectories, &[], force)?;
            let table = demo::trial_table_path(&out);
            demo::check_output(&table, FileKind::TrialTable, &[], force)?;
            synth(trials, seed, &out, &load_preset(&preset)?)
        }
        DemosCommand::Stats {
            source,
            json,
            preset,
        } => stats(&load_source(&source)?, &load_preset(&preset)?, json),
        DemosCommand::Build {
            source,
            out,
            format,
            formulation,
            goal,
            force,
            json,
            preset,
        } => {
            if let Some(out) = &out {
                let inputs = source_files(&source);
                let inputs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
                demo::check_output(out, FileKind::DemoBuffer, &inputs, force)?;
            }
            let mut preset = load_preset(&preset)?;
            if let Some(f) = formulation {
                preset.dmp.formulation = match f {
                    FormulationArg::Paper => Formulation::Paper,
                    FormulationArg::Reference => Formulation::Reference,
                };
            }
            let goal = match goal {
                GoalArg::Marker => DemoGoal::Marker,
                GoalArg::HandEnd => DemoGoal::HandEnd,
            };
            build(
                &load_source(&source)?,
                &preset,
                goal,
                out.as_deref(),
                format,
                json,
            )
        }
        DemosCommand::Import {
            file,
            out,
            force,
            json,
            preset,
        } => {
            if let Some(out) = &out {
                demo::check_output(out, FileKind::DemoBuffer, &[&file], force)?;
            }
            import(&file, out.as_deref(), &load_preset(&preset)?, json)
        }
    }
}

fn load_preset(arg: &PresetArg) -> Result<Preset> {
    Ok(Preset::load(&arg.preset)?)
}

/// The files a source reads: the trajectories and their table.
fn source_files(source: &SourceArgs) -> Vec<PathBuf> {
    let Some(file) = &source.file else {
        return Vec::new();
    };
    let table = source
        .table
        .clone()
        .unwrap_or_else(|| demo::trial_table_path(file));
    vec![file.clone(), table]
}

fn load_source(source: &SourceArgs) -> Result<TrialSet> {
    let set = match (&source.file, &source.table) {
        (None, _) => demo::shipped_trials()?,
        (Some(file), None) => demo::load_trials(file)?,
        (Some(file), Some(table)) => demo::load_trials_with_table(file, table)?,
    };
    set.require_trials()?;
    Ok(set)
}

fn synth(trials: usize, seed: u64, out: &Path, preset: &Preset) -> Result<()> {
    if !(1..=100_000).contains(&trials) {
        bail!("--trials {trials}: expected 1 to 100000");
    }
    let cfg = demo::SynthConfig::from_preset(preset);
    let set = demo::synthesise(&cfg, trials, seed);
    let table = demo::write_trials(out, &set)?;
    let samples: usize = set.trials.iter().map(|t| t.t.len()).sum();
    let mut o = String::new();
    writeln!(
        o,
        "wrote {} SYNTHETIC trials ({samples} samples at {} Hz, seed {seed}) to {} and {}",
        set.trials.len(),
        (1.0 / cfg.sample_dt).round(),
        out.display(),
        table.display()
    )?;
    super::emit(o.trim_end());
    Ok(())
}

fn stats(set: &TrialSet, preset: &Preset, as_json: bool) -> Result<()> {
    let speed = preset.demo.normalised_speed;
    let table = demo::table_one(set, speed)?;
    let mut o = String::new();
    if as_json {
        let mut value = serde_json::to_value(&table)?;
        value["source"] = json!(set.source);
        value["synthetic"] = json!(set.synthetic);
        value["normalised_speed"] = json!(speed);
        value["skipped"] = serde_json::to_value(&set.skipped)?;
        super::emit(&serde_json::to_string_pretty(&value)?);
        return Ok(());
    }
    writeln!(
        o,
        "Table I: kinematic diversity of {} trajectories",
        table.trials
    )?;
    writeln!(o, "source: {}", set.label())?;
    skipped_lines(&mut o, set)?;
    writeln!(o)?;
    table_lines(
        &mut o,
        &table,
        &format!(
            "this set ({}; normalised to {speed} m/s, preset {})",
            set.kind(),
            preset.name
        ),
    )?;
    writeln!(o)?;
    table_lines(
        &mut o,
        &TableOne::paper(),
        "paper, 544 recorded trajectories",
    )?;
    super::emit(o.trim_end());
    Ok(())
}

fn table_lines(o: &mut impl Write, t: &TableOne, title: &str) -> Result<()> {
    writeln!(o, "{title}")?;
    writeln!(
        o,
        "{:18}{:>27}{:>27}",
        "", "Before normalisation", "After normalisation"
    )?;
    writeln!(
        o,
        "{:18}{:>9}{:>9}{:>9}{:>9}{:>9}{:>9}",
        "", "Mean", "Std", "Max-Min", "Mean", "Std", "Max-Min"
    )?;
    for (name, b, a) in [
        ("L (m)", t.before.length, t.after.length),
        ("max speed (m/s)", t.before.max_speed, t.after.max_speed),
        ("avg speed (m/s)", t.before.avg_speed, t.after.avg_speed),
    ] {
        writeln!(
            o,
            "{name:18}{:>9.4}{:>9.4}{:>9.4}{:>9.4}{:>9.4}{:>9.4}",
            b.mean, b.std, b.range, a.mean, a.std, a.range
        )?;
    }
    Ok(())
}

fn skipped_lines(o: &mut impl Write, set: &TrialSet) -> Result<()> {
    if set.skipped.is_empty() {
        return Ok(());
    }
    writeln!(o, "skipped {} trials:", set.skipped.len())?;
    for s in set.skipped.iter().take(10) {
        writeln!(o, "  trial {}: {}", s.trial, s.reason)?;
    }
    if set.skipped.len() > 10 {
        writeln!(
            o,
            "  ... and {} more (--json lists all)",
            set.skipped.len() - 10
        )?;
    }
    Ok(())
}

fn resolve_format(out: &Path, format: BufferFormat) -> BufferFormat {
    match format {
        BufferFormat::Auto
            if out
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("csv")) =>
        {
            BufferFormat::Csv
        }
        BufferFormat::Auto => BufferFormat::Binary,
        f => f,
    }
}

fn write_buffer(
    out: &Path,
    format: BufferFormat,
    transitions: &[ibc_dmp::rl::transition::Transition],
) -> Result<&'static str> {
    Ok(match resolve_format(out, format) {
        BufferFormat::Csv => {
            demo::write_transitions_csv(out, transitions)?;
            "25-column CSV"
        }
        _ => {
            demo::save_transitions(out, transitions)?;
            "binary"
        }
    })
}

fn build(
    set: &TrialSet,
    preset: &Preset,
    goal: DemoGoal,
    out: Option<&Path>,
    format: BufferFormat,
    as_json: bool,
) -> Result<()> {
    let result = demo::build_with(set, preset, &BuildOptions { goal });
    let r = &result.report;
    if r.transitions == 0 {
        bail!(
            "{}: no transitions (every trial was skipped: {})",
            set.source,
            r.skipped
                .first()
                .map(|s| format!("trial {}: {}", s.trial, s.reason))
                .unwrap_or_default()
        );
    }
    let written = match out {
        Some(path) => Some(write_buffer(path, format, &result.transitions)?),
        None => None,
    };
    let mut o = String::new();
    if as_json {
        let value = build_json(r, out, written);
        super::emit(&serde_json::to_string_pretty(&value)?);
        return Ok(());
    }
    let goal_text = match goal {
        DemoGoal::Marker => "the goal marker",
        DemoGoal::HandEnd => "the hand's last sample",
    };
    writeln!(o, "demo buffer from {}", set.label())?;
    writeln!(
        o,
        "preset {} (DMP formulation {}), x_g = {goal_text}, K_P = {}, K_D = {}",
        r.preset, r.formulation, preset.demo.k_p, preset.demo.k_d
    )?;
    skipped_lines(&mut o, set)?;
    let extra = r.skipped.len() - set.skipped.len();
    if extra > 0 {
        writeln!(o, "skipped {extra} more trials in translation:")?;
        for s in &r.skipped[set.skipped.len()..] {
            writeln!(o, "  trial {}: {}", s.trial, s.reason)?;
        }
    }
    writeln!(
        o,
        "trials {}, transitions {} ({:.1} per trial; the paper: 123171 from 544)",
        r.trials,
        r.transitions,
        r.transitions as f64 / r.trials.max(1) as f64
    )?;
    writeln!(
        o,
        "clipped to |f| <= {}: {} transitions ({:.1} %), {} of them while the hand moves",
        preset.dmp.action_limit,
        r.clipped,
        100.0 * r.clipped as f64 / r.transitions.max(1) as f64,
        r.clipped_motion
    )?;
    writeln!(
        o,
        "tracking error ||x - x^H||: mean {:.4} m, max {:.4} m over the demonstrations; \
         mean {:.4} m, max {:.4} m while the hand moves",
        r.tracking_error.mean,
        r.tracking_error.max,
        r.tracking_error_motion.mean,
        r.tracking_error_motion.max
    )?;
    let mut worst: Vec<_> = r.per_trial.iter().collect();
    worst.sort_by(|a, b| b.tracking.max.total_cmp(&a.tracking.max));
    let listed: Vec<String> = worst
        .iter()
        .take(5)
        .map(|t| format!("{} ({:.3} m)", t.trial, t.tracking.max))
        .collect();
    writeln!(o, "largest tracking errors: trials {}", listed.join(", "))?;
    writeln!(
        o,
        "hand motion longer than the episode ({} s): {} trials; demonstrations inside the obstacle or below the ground: {}",
        preset.dmp.steps as f64 * preset.dmp.dt,
        r.truncated,
        r.collided
    )?;
    if let (Some(path), Some(kind)) = (out, written) {
        writeln!(
            o,
            "wrote {} ({kind}, {} transitions)",
            path.display(),
            r.transitions
        )?;
    }
    super::emit(o.trim_end());
    Ok(())
}

/// The build's report as `--json` prints it.
fn build_json(
    r: &demo::BuildReport,
    out: Option<&Path>,
    written: Option<&'static str>,
) -> serde_json::Value {
    json!({
        "trials": r.trials,
        "transitions": r.transitions,
        "clipped": r.clipped,
        "clipped_motion": r.clipped_motion,
        "tracking_error": r.tracking_error,
        "tracking_error_motion": r.tracking_error_motion,
        "truncated": r.truncated,
        "collided": r.collided,
        "skipped": r.skipped,
        "source": r.source,
        "synthetic": r.synthetic,
        "preset": r.preset,
        "formulation": r.formulation,
        "goal": r.goal,
        "out": out.map(|p| p.display().to_string()),
        "format": written,
    })
}

fn import(file: &Path, out: Option<&Path>, preset: &Preset, as_json: bool) -> Result<()> {
    let transitions = demo::read_transitions_csv(file)?;
    let limit = preset.dmp.action_limit as f32;
    let beyond = transitions
        .iter()
        .filter(|t| t.action.iter().any(|a| a.abs() > limit))
        .count();
    let episodes = transitions.iter().filter(|t| t.done).count();
    let rewards: Vec<f64> = transitions.iter().map(|t| t.reward as f64).collect();
    let reward = ibc_dmp::rl::demo::Summary::of(&rewards);
    let written = match out {
        Some(path) => Some(write_buffer(path, BufferFormat::Auto, &transitions)?),
        None => None,
    };
    let mut o = String::new();
    if as_json {
        let value = json!({
            "file": file.display().to_string(),
            "transitions": transitions.len(),
            "done": episodes,
            "reward": reward,
            "beyond_action_limit": beyond,
            "out": out.map(|p| p.display().to_string()),
            "format": written,
        });
        super::emit(&serde_json::to_string_pretty(&value)?);
        return Ok(());
    }
    writeln!(
        o,
        "{}: {} transitions in the 25-column format, {episodes} with done = 1",
        file.display(),
        transitions.len()
    )?;
    writeln!(
        o,
        "reward: mean {:.4}, std {:.4}, max-min {:.4}; actions beyond the preset's |f| <= {limit}: {beyond}",
        reward.mean, reward.std, reward.range
    )?;
    if let (Some(path), Some(kind)) = (out, written) {
        writeln!(o, "wrote {} ({kind})", path.display())?;
    }
    super::emit(o.trim_end());
    Ok(())
}
