//! `ibcdmp study`: the paper's study, every (agent, seed) in parallel, then the
//! tables and figures; `ibcdmp study report DIR...` merges shards.

use super::{demo_transitions, emit};
use anyhow::{bail, Context, Result};
use ibc_dmp::rl::agent::AgentKind;
use ibc_dmp::rl::config::Preset;
use ibc_dmp::study::{self, report, Progress};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use std::collections::HashMap;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Mutex;

#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct StudyArgs {
    #[command(subcommand)]
    report: Option<StudyCommand>,
    #[arg(long, default_value = "presets/paper.toml")]
    preset: PathBuf,
    /// Comma-separated agents.
    #[arg(long, default_value = "ibc,demo,ddpg,ebc", value_delimiter = ',')]
    agents: Vec<AgentKind>,
    /// Seeds per agent (default: the preset's train.seeds).
    #[arg(value_parser = crate::cli::count, long, allow_negative_numbers = true)]
    seeds: Option<usize>,
    /// Episodes per run (default: the preset's train.episodes).
    #[arg(value_parser = crate::cli::count, long, allow_negative_numbers = true)]
    episodes: Option<usize>,
    /// Runs in parallel.
    #[arg(value_parser = crate::cli::count, long, default_value_t = 2, allow_negative_numbers = true)]
    jobs: usize,
    #[arg(long, default_value = "runs/study")]
    out: PathBuf,
    /// Run only slice i of n (1-based), e.g. one task of a Slurm job array.
    #[arg(long)]
    shard: Option<String>,
    /// Demonstration transitions (default: the shipped synthetic set).
    #[arg(long)]
    demos: Option<PathBuf>,
}

#[derive(clap::Subcommand, Debug)]
pub enum StudyCommand {
    /// Merge study directories (shards) and write the tables and figures.
    Report {
        /// Study output directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where to write the report (default: the first directory's report/).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Preset for the obstacle radius in the figures.
        #[arg(long, default_value = "presets/paper.toml")]
        preset: PathBuf,
    },
}

pub fn run(args: StudyArgs) -> Result<()> {
    if let Some(StudyCommand::Report { dirs, out, preset }) = args.report {
        let preset = Preset::load(&preset)?;
        let runs = report::load_runs(&dirs)?;
        let out = out.unwrap_or_else(|| dirs[0].join("report"));
        return write(&runs, preset.task.obstacle_radius, &out);
    }
    if args.agents.is_empty() {
        bail!("--agents: expected at least one of ibc, demo, ddpg, ebc, qfilter");
    }
    study::check_agents(&args.agents)?;
    if args.jobs == 0 {
        bail!("--jobs 0: expected at least 1 run in parallel");
    }
    let preset = Preset::load(&args.preset)?;
    let seeds = args.seeds.unwrap_or(preset.train.seeds);
    let episodes = args.episodes.unwrap_or(preset.train.episodes);
    if seeds == 0 {
        bail!("--seeds 0: expected at least 1");
    }
    ibc_dmp::store::run::check_target("--episodes", episodes, 0)?;
    let shard = match &args.shard {
        Some(s) => study::parse_shard(s)?,
        None => (1, 1),
    };
    let jobs = study::jobs(&args.agents, seeds, shard);
    let needs_demos = args.agents.iter().any(|&a| a != AgentKind::Ddpg);
    let demos = if needs_demos {
        demo_transitions(&preset, args.demos.as_deref())?
    } else {
        Vec::new()
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create the study directory {}", args.out.display()))?;
    eprintln!(
        "study: {} runs ({} agents x {seeds} seeds{}), {episodes} episodes each, {} in parallel, preset `{}`, into {}",
        jobs.len(),
        args.agents.len(),
        if shard.1 > 1 { format!(", shard {}/{}", shard.0, shard.1) } else { String::new() },
        args.jobs,
        preset.name,
        args.out.display()
    );

    let bars = StudyBars::new(jobs.len(), episodes);
    let progress = |p: Progress| bars.show(p);
    // Ctrl-C (or SIGTERM) stops every live run checkpointed and starts no other.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let pressed = std::sync::Arc::clone(&stop);
    super::on_interrupt(
        move || pressed.store(true, std::sync::atomic::Ordering::SeqCst),
        || {},
    )?;
    let workers = study::Workers {
        threads: args.jobs,
        progress: &progress,
        stop: &stop,
    };
    let runs = study::run_jobs(&preset, &jobs, episodes, &args.out, &demos, &workers);
    bars.total.finish_and_clear();
    let runs = runs?;
    if shard.1 > 1 {
        eprintln!(
            "shard {}/{} done; merge every shard with `ibcdmp study report DIR...`",
            shard.0, shard.1
        );
    }
    let all = report::load_runs(std::slice::from_ref(&args.out))?;
    let _ = runs;
    write(&all, preset.task.obstacle_radius, &args.out.join("report"))
}

/// The study's progress bars: the total, and one per run while it lives; off
/// a terminal, plain lines of the total and of each run's end.
struct StudyBars {
    multi: MultiProgress,
    total: ProgressBar,
    plain: Option<super::progress::Progress>,
    style: ProgressStyle,
    bars: Mutex<HashMap<(AgentKind, u64), ProgressBar>>,
    episodes: usize,
}

impl StudyBars {
    fn new(runs: usize, episodes: usize) -> StudyBars {
        let multi = MultiProgress::new();
        let total = multi.add(ProgressBar::new((runs * episodes) as u64));
        total.set_style(
            ProgressStyle::with_template(
                "study {bar:40.green/white} {pos}/{len} episodes [{elapsed} < {eta}]",
            )
            .expect("valid template"),
        );
        let style =
            ProgressStyle::with_template("  {prefix:<14} {bar:30.cyan/blue} {pos:>4}/{len} {msg}")
                .expect("valid template");
        let plain = (!std::io::stderr().is_terminal())
            .then(|| super::progress::Progress::new("study", "episodes", runs * episodes));
        StudyBars {
            multi,
            total,
            plain,
            style,
            bars: Mutex::new(HashMap::new()),
            episodes,
        }
    }

    fn show(&self, p: Progress) {
        let (multi, total, episodes) = (&self.multi, &self.total, self.episodes);
        let say = |line: String| match &self.plain {
            Some(_) => eprintln!("{line}"),
            None => {
                let _ = multi.println(line);
            }
        };
        let mut bars = self.bars.lock().unwrap_or_else(|e| e.into_inner());
        let mut bar = |job: study::Job| {
            bars.entry((job.agent, job.seed))
                .or_insert_with(|| {
                    let b = multi.add(ProgressBar::new(episodes as u64));
                    b.set_style(self.style.clone());
                    b.set_prefix(format!("{} s{}", job.agent.label(), job.seed));
                    b
                })
                .clone()
        };
        match p {
            Progress::Started { job, done } => {
                bar(job).set_position(done as u64);
                total.inc(done as u64);
            }
            Progress::Episode { job, episode, l_ar } => {
                let b = bar(job);
                b.set_position(episode as u64);
                b.set_message(format!("L-AR {l_ar:.3}"));
                total.inc(1);
            }
            Progress::Evaluating { job } => {
                bar(job).set_message("evaluating");
                if self.plain.is_some() {
                    say(format!(
                        "{} seed {}: trained; evaluating on the test domain",
                        job.agent.label(),
                        job.seed
                    ));
                }
            }
            Progress::Finished { job, summary } => {
                let b = bar(job);
                b.finish_and_clear();
                multi.remove(&b);
                say(format!(
                    "{} seed {}: L_N {:.3}, test L-AR {:.3}, collisions {:.0} %",
                    job.agent.label(),
                    job.seed,
                    summary.final_l_ar,
                    summary.eval.l_ar_mean,
                    100.0 * summary.eval.collision_rate
                ));
            }
            Progress::Skipped { job } => {
                total.inc(episodes as u64);
                say(format!(
                    "{} seed {}: already done",
                    job.agent.label(),
                    job.seed
                ));
            }
        }
        if let Some(plain) = &self.plain {
            plain.at(total.position() as usize, "");
        }
    }
}

fn write(runs: &[study::RunSummary], radius: f64, out: &std::path::Path) -> Result<()> {
    let written = report::write_report(runs, radius, out)?;
    for f in &written.files {
        emit(&format!("wrote {}", out.join(f).display()));
    }
    Ok(())
}
