//! `ibcdmp tui` (and `ibcdmp` alone): the console.

use anyhow::{bail, Result};
use ibc_dmp::agent::AgentKind;
use ibc_dmp::app::runtime::Runtime;
use ibc_dmp::app::{App, Msg, RunSpec, DEFAULT_PARALLEL};
use ibc_dmp::config::Preset;
use ibc_dmp::task;
use ibc_dmp::tui::{self, Ui};
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct TuiArgs {
    /// Preset file or shipped preset name.
    #[arg(long, default_value = "presets/paper.toml")]
    pub preset: PathBuf,
    /// ibc, demo, ddpg, ebc or qfilter.
    #[arg(long, default_value = "ibc")]
    pub agent: AgentKind,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Episodes to reach (default: the preset's train.episodes).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Run directory of the new run (default: a new one under runs/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue this run directory from its checkpoint instead of starting a new run.
    #[arg(long, conflicts_with_all = ["out", "no_train"])]
    pub resume: Option<PathBuf>,
    /// Start no training (watch, evaluate, probe).
    #[arg(long)]
    pub no_train: bool,
    /// Run directories to follow: a run, a study's --out, or a folder of runs.
    /// With these, no new run starts unless --resume is given.
    pub run_dirs: Vec<PathBuf>,
}

impl TuiArgs {
    /// What `ibcdmp` with no arguments does: IBC-DMP, the paper's preset, seed 1.
    pub fn launch() -> TuiArgs {
        TuiArgs {
            preset: PathBuf::from("presets/paper.toml"),
            agent: AgentKind::Ibc,
            seed: 1,
            episodes: None,
            out: None,
            resume: None,
            no_train: false,
            run_dirs: Vec::new(),
        }
    }
}

pub fn run(args: TuiArgs) -> Result<()> {
    if !std::io::stdout().is_terminal() {
        // No terminal to draw on (a pipe, CI): the summary instead.
        return crate::overview();
    }
    let preset = Preset::load(&args.preset)?;
    if args.episodes == Some(0) {
        bail!("--episodes 0: expected at least 1");
    }
    let mut runtime = Runtime::new(
        App::new(task::fixed_scene(&preset.task), DEFAULT_PARALLEL),
        PathBuf::from("runs"),
    );
    if !args.run_dirs.is_empty() {
        runtime.dispatch(Msg::Follow(args.run_dirs.clone()));
    }
    if let Some(dir) = &args.resume {
        runtime.dispatch(Msg::StartRuns(vec![RunSpec::Resume {
            dir: dir.clone(),
            episodes: args.episodes,
        }]));
    } else if !args.no_train && args.run_dirs.is_empty() {
        runtime.dispatch(Msg::StartRuns(vec![RunSpec::New {
            episodes: args.episodes.unwrap_or(preset.train.episodes),
            preset: Box::new(preset.clone()),
            agent: args.agent,
            seed: args.seed,
            out: args.out.clone(),
        }]));
    }
    let mut ui = Ui::new(args.preset.display().to_string());
    tui::run(&mut runtime, &mut ui)?;
    // What was left where, once the terminal is back.
    for r in &runtime.app().runs {
        if let Some(dir) = &r.dir {
            let resume = match r.status {
                ibc_dmp::app::RunStatus::Stopped | ibc_dmp::app::RunStatus::Failed(_) => {
                    format!(" (continue: ibcdmp tui --resume {})", dir.display())
                }
                _ => String::new(),
            };
            eprintln!(
                "{}: {} at episode {}/{}{resume}",
                dir.display(),
                r.status.label(),
                r.episode(),
                r.target
            );
        }
    }
    Ok(())
}
