//! `ibcdmp rollout`: one DMP episode under f = 0, a force file or a policy.

use super::{emit, load_policy, parse_point};
use anyhow::{bail, Result};
use ibc_dmp::rl::config::{Formulation, Preset};
use ibc_dmp::rl::task::{self, Episode, Scene};
use serde::Serialize;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct RolloutArgs {
    /// Preset file (or a shipped preset name: paper, reference-code, quick); with
    /// --policy, default: the policy's own preset.
    #[arg(long)]
    preset: Option<PathBuf>,
    /// Start position x,y,z (m); default from the preset.
    #[arg(long, allow_hyphen_values = true)]
    start: Option<String>,
    /// Goal position x,y,z (m); default: the preset's fixed-goal test case.
    #[arg(long, allow_hyphen_values = true)]
    goal: Option<String>,
    /// Obstacle position x,y,z (m), the centre of the cylinder's top.
    #[arg(long, allow_hyphen_values = true)]
    obstacle: Option<String>,
    /// f = 0 at every step.
    #[arg(long, group = "source")]
    zero: bool,
    /// Forces from a CSV file of rows fx,fy,fz (header optional, at least T rows).
    #[arg(long, group = "source")]
    actions: Option<PathBuf>,
    /// Forces from a trained policy (policy.json, checkpoint.bin, a run directory, or
    /// `shipped` or `robot`).
    #[arg(long, group = "source")]
    policy: Option<PathBuf>,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    json: bool,
}

pub fn run(args: RolloutArgs) -> Result<()> {
    let policy = args.policy.as_deref().map(load_policy).transpose()?;
    let preset = match (&args.preset, &policy) {
        (Some(p), _) => Preset::load(p)?,
        (None, Some(pol)) => pol.preset.clone(),
        (None, None) => Preset::load(Path::new("presets/paper.toml"))?,
    };
    let fixed = task::fixed_scene(&preset.task);
    let scene = Scene {
        start: parse_point("--start", args.start.as_deref())?.unwrap_or(fixed.start),
        goal: parse_point("--goal", args.goal.as_deref())?.unwrap_or(fixed.goal),
        obstacle: parse_point("--obstacle", args.obstacle.as_deref())?.unwrap_or(fixed.obstacle),
    };
    let ep = if let Some(path) = &args.actions {
        let forces = read_actions(path, preset.dmp.steps, preset.dmp.action_limit)?;
        let mut t = 0;
        task::rollout(&preset, scene, |_| {
            t += 1;
            forces[t - 1]
        })
    } else if let Some(pol) = &policy {
        task::rollout(&preset, scene, pol.controller())
    } else if args.zero {
        task::rollout(&preset, scene, |_| [0.0; 3])
    } else {
        bail!("choose an action source: --zero, --actions FILE.csv or --policy FILE");
    };
    if args.json {
        #[derive(Serialize)]
        struct Out<'a> {
            preset: &'a str,
            formulation: Formulation,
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

pub fn print_summary(preset: &Preset, ep: &Episode) {
    let s = &ep.scene;
    let f = |p: &[f64; 3]| format!("({:.3}, {:.3}, {:.3})", p[0], p[1], p[2]);
    emit(&format!(
        "  start {}  goal {}  obstacle top {}",
        f(&s.start),
        f(&s.goal),
        f(&s.obstacle)
    ));
    emit(&format!(
        "  {} steps ({:?} formulation), L-AR {:.4}, return {:.2}, final error {:.4} m, {}{}",
        ep.steps(),
        preset.dmp.formulation,
        ep.l_ar,
        ep.total_reward,
        ep.final_error,
        if ep.collided {
            "COLLIDED"
        } else {
            "no collision"
        },
        if ep.terminated_early {
            ", ended at the goal"
        } else {
            ""
        }
    ));
}

/// Reads at least `steps` force rows fx,fy,fz; warns (one line) when rows an
/// episode uses exceed `|f| <= limit`, which the DMP clips them to.
fn read_actions(path: &Path, steps: usize, limit: f64) -> Result<Vec<[f64; 3]>> {
    let table = ibc_dmp::util::csv::read_table(path, &ibc_dmp::util::csv::ACTION_HEADER)?;
    if table.rows.len() < steps {
        bail!(
            "{}: {} action rows, expected at least {steps} (one per step)",
            path.display(),
            table.rows.len()
        );
    }
    let beyond: Vec<usize> = (0..steps)
        .filter(|&i| table.rows[i].iter().any(|f| f.abs() > limit))
        .collect();
    if let Some(&first) = beyond.first() {
        let short = |f: &f64| {
            if f.abs() < 1e6 {
                format!("{f}")
            } else {
                format!("{f:e}")
            }
        };
        let shown: Vec<String> = table.rows[first].iter().map(short).collect();
        eprintln!(
            "warning: {} line {}: forces {} exceed the preset's |f| <= {limit} and are clipped \
             to it ({} of the {steps} rows the episode uses)",
            path.display(),
            table.lines[first],
            shown.join(","),
            beyond.len()
        );
    }
    Ok(table.rows.iter().map(|r| [r[0], r[1], r[2]]).collect())
}
