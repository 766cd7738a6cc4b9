//! The study's report (section VI): Tables IV-VI and the fixed-goal collision count in
//! `results.md`, beside the paper's numbers; Fig. 6 and Fig. 7 analogues as SVG and PNG;
//! the numbers again in `report.json`. Also the loader that merges the `summary.json` of
//! every run, from one study directory or from the shards of a cluster job.
//!
//! ```text
//! OUT/results.md                       the tables, the definitions, links to the figures
//! OUT/lar_curves.svg, .png             Fig. 6: L-AR in training, one panel per agent
//! OUT/lar_overlay.svg, .png            the agents' mean L-AR curves in one chart
//! OUT/fixed_goal.svg, .png             Fig. 7: the fixed-goal trajectory of every policy
//! OUT/report.json                      Report (the table numbers and the files)
//! ```

use super::plot::{self, CurveBand, Figure, FixedGoalPanel, PlotError, Trajectory};
use super::RunSummary;
use crate::rl::agent::AgentKind;
use crate::rl::eval::EvalReport;
use crate::rl::paths::{self, PathMetrics};
use crate::util::fsutil::write_atomic;
use crate::util::stats::mean_std;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The file every run leaves in its directory.
pub const SUMMARY_FILE: &str = "summary.json";
pub const RESULTS_FILE: &str = "results.md";
pub const REPORT_FILE: &str = "report.json";
pub const LAR_CURVES: &str = "lar_curves";
pub const LAR_OVERLAY: &str = "lar_overlay";
pub const FIXED_GOAL: &str = "fixed_goal";

/// How deep `load_runs` looks below a given directory (a study keeps runs at depth 2).
const MAX_DEPTH: usize = 6;

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{path}: {cause}")]
    Io { path: String, cause: std::io::Error },
    #[error("{path}: not a run summary: {cause}")]
    Json {
        path: String,
        cause: serde_json::Error,
    },
    #[error("{dir}: no {SUMMARY_FILE} found in it or below it")]
    NoSummaries { dir: String },
    #[error("no runs to report")]
    NoRuns,
    #[error(
        "agent {agent} seed {seed} appears twice, in {first} and in {second}; \
         shards to be merged must hold different (agent, seed) runs"
    )]
    Duplicate {
        agent: AgentKind,
        seed: u64,
        first: String,
        second: String,
    },
    #[error(
        "{second} has preset {second_preset:?} but {first} has {first_preset:?}; \
         report runs of one preset at a time"
    )]
    MixedPresets {
        first: String,
        first_preset: String,
        second: String,
        second_preset: String,
    },
    #[error(
        "{second} trained {second_episodes} episodes but {first} trained {first_episodes}; \
         report runs of one episode count at a time"
    )]
    MixedEpisodes {
        first: String,
        first_episodes: usize,
        second: String,
        second_episodes: usize,
    },
    #[error("obstacle radius {value}: expected a positive, finite number of metres")]
    ObstacleRadius { value: f64 },
    #[error(transparent)]
    Plot(#[from] PlotError),
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> ReportError + '_ {
    move |cause| ReportError::Io {
        path: path.display().to_string(),
        cause,
    }
}

/// A mean and a population standard deviation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanStd {
    pub mean: f64,
    pub std: f64,
}

impl MeanStd {
    fn of(values: &[f64]) -> MeanStd {
        let (mean, std) = mean_std(values);
        MeanStd { mean, std }
    }
}

/// The paper's numbers for one agent (Tables IV-VI, section VI-E).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PaperScores {
    /// Table IV: mu(L_N), sigma(L_N).
    pub training: MeanStd,
    /// Table V: mu(L), sigma(L).
    pub test: MeanStd,
    /// Table VI: mu(R_c) as a fraction, sigma(R_c).
    pub collision_rate: MeanStd,
    /// What section VI-E says of the fixed-goal test (10 policies per agent).
    pub fixed_goal: String,
}

/// The paper's scores, for the four agents it studies.
pub fn paper_scores(agent: AgentKind) -> Option<PaperScores> {
    let (training, test, collision_rate) = match agent {
        AgentKind::Ibc => ((-5.5415, 1.0542), (-6.1439, 0.8654), (0.137, 0.2641)),
        AgentKind::Demo => ((-6.2713, 1.5261), (-6.2848, 1.2455), (0.176, 0.3116)),
        AgentKind::Ddpg => ((-6.6617, 1.0423), (-6.2612, 0.6189), (0.303, 0.3326)),
        AgentKind::Ebc => ((-8.2584, 0.7677), (-8.2068, 1.1432), (0.895, 0.1595)),
        AgentKind::Qfilter => return None,
    };
    let pair = |(mean, std)| MeanStd { mean, std };
    Some(PaperScores {
        training: pair(training),
        test: pair(test),
        collision_rate: pair(collision_rate),
        fixed_goal: if agent == AgentKind::Ibc {
            "0 of 10".into()
        } else {
            "at least 2 of 10".into()
        },
    })
}

/// One agent's numbers in the tables.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgentScores {
    pub agent: AgentKind,
    pub label: String,
    /// The seeds of its policies, ascending.
    pub seeds: Vec<u64>,
    /// Table IV: mu(L_N), sigma(L_N) of the final training L-AR over seeds.
    pub training: MeanStd,
    /// Table V: mu(L), sigma(L) over all test episodes of all its policies.
    pub test: MeanStd,
    /// N_t: test episodes of all its policies.
    pub test_episodes: usize,
    /// Table VI: mean and std over policies of each policy's collision rate N_c / N_t.
    pub collision_rate: MeanStd,
    /// N_c: colliding test episodes of all its policies.
    pub test_collisions: usize,
    /// Policies whose fixed-goal trajectory collides (section VI-E).
    pub fixed_goal_collisions: usize,
    pub mean_train_seconds: f64,
    pub paper: Option<PaperScores>,
    /// Beyond the paper: the shape of the test paths (means over every test path
    /// of every policy), the share leaving the region by more than 2 cm, the
    /// fixed-goal paths' means, and the optimality gap over policies.
    #[serde(default)]
    pub paths: Option<PathMetrics>,
    #[serde(default)]
    pub outside_2cm: Option<f64>,
    #[serde(default)]
    pub fixed_paths: Option<PathMetrics>,
    #[serde(default)]
    pub optimality_gap: Option<MeanStd>,
}

/// Paths further than this outside the region count as leaving it (m).
pub const OUTSIDE_TOLERANCE: f64 = 0.02;

/// What `write_report` computed and wrote.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    pub preset: String,
    /// Training episodes per run (N).
    pub episodes: usize,
    pub obstacle_radius: f64,
    /// In the paper's order: ibc, demo, ddpg, ebc, then qfilter.
    pub agents: Vec<AgentScores>,
    /// The files written, relative to the output directory.
    pub files: Vec<String>,
}

/// A policy's collision rate: N_c / N_t over its own test episodes.
fn policy_collision_rate(eval: &EvalReport) -> f64 {
    if eval.collided.is_empty() {
        eval.collision_rate
    } else {
        eval.collided.iter().filter(|&&c| c).count() as f64 / eval.collided.len() as f64
    }
}

fn agent_scores(agent: AgentKind, runs: &[&RunSummary]) -> AgentScores {
    let finals: Vec<f64> = runs.iter().map(|r| r.final_l_ar).collect();
    let tests: Vec<f64> = runs
        .iter()
        .flat_map(|r| r.eval.l_ar.iter().copied())
        .collect();
    let rates: Vec<f64> = runs
        .iter()
        .map(|r| policy_collision_rate(&r.eval))
        .collect();
    let seconds: Vec<f64> = runs.iter().map(|r| r.train_seconds).collect();
    let test_paths: Vec<PathMetrics> = runs
        .iter()
        .flat_map(|r| r.eval.paths.iter().copied())
        .collect();
    let fixed_paths: Vec<PathMetrics> = runs.iter().filter_map(|r| r.eval.fixed_path).collect();
    let gaps: Vec<f64> = runs
        .iter()
        .filter_map(|r| r.eval.optimality_gap.as_ref().map(|g| g.mean))
        .collect();
    AgentScores {
        agent,
        label: agent.label().to_string(),
        seeds: runs.iter().map(|r| r.seed).collect(),
        training: MeanStd::of(&finals),
        test: MeanStd::of(&tests),
        test_episodes: tests.len(),
        collision_rate: MeanStd::of(&rates),
        test_collisions: runs
            .iter()
            .map(|r| r.eval.collided.iter().filter(|&&c| c).count())
            .sum(),
        fixed_goal_collisions: runs.iter().filter(|r| r.eval.fixed.collided).count(),
        mean_train_seconds: mean_std(&seconds).0,
        paper: paper_scores(agent),
        paths: paths::mean(&test_paths),
        outside_2cm: (!test_paths.is_empty()).then(|| {
            test_paths
                .iter()
                .filter(|p| p.outside_region > OUTSIDE_TOLERANCE)
                .count() as f64
                / test_paths.len() as f64
        }),
        fixed_paths: paths::mean(&fixed_paths),
        optimality_gap: (!gaps.is_empty()).then(|| MeanStd::of(&gaps)),
    }
}

/// The runs of each agent, agents in the paper's order, seeds ascending.
fn by_agent(runs: &[RunSummary]) -> BTreeMap<AgentKind, Vec<&RunSummary>> {
    let mut groups: BTreeMap<AgentKind, Vec<&RunSummary>> = BTreeMap::new();
    for run in runs {
        groups.entry(run.agent).or_default().push(run);
    }
    for group in groups.values_mut() {
        group.sort_by_key(|r| r.seed);
    }
    groups
}

/// All runs must come from one preset and one episode count; `origin` names run k.
fn check_consistent(
    runs: &[RunSummary],
    origin: impl Fn(usize) -> String,
) -> Result<(), ReportError> {
    let Some(first) = runs.first() else {
        return Err(ReportError::NoRuns);
    };
    for (k, run) in runs.iter().enumerate().skip(1) {
        if run.preset != first.preset {
            return Err(ReportError::MixedPresets {
                first: origin(0),
                first_preset: first.preset.clone(),
                second: origin(k),
                second_preset: run.preset.clone(),
            });
        }
        if run.episodes != first.episodes {
            return Err(ReportError::MixedEpisodes {
                first: origin(0),
                first_episodes: first.episodes,
                second: origin(k),
                second_episodes: run.episodes,
            });
        }
    }
    Ok(())
}

/// Writes `results.md`, the figures (SVG, then PNG) and `report.json` into `out_dir`.
///
/// The SVGs need no font. If the PNGs cannot be drawn for want of a system font, every
/// other file is still written and the font error is returned afterwards.
pub fn write_report(
    runs: &[RunSummary],
    obstacle_radius: f64,
    out_dir: &Path,
) -> Result<Report, ReportError> {
    if !(obstacle_radius.is_finite() && obstacle_radius > 0.0) {
        return Err(ReportError::ObstacleRadius {
            value: obstacle_radius,
        });
    }
    check_consistent(runs, |k| {
        format!("run {} (agent {} seed {})", k, runs[k].agent, runs[k].seed)
    })?;
    let groups = by_agent(runs);
    let mut report = Report {
        preset: runs[0].preset.clone(),
        episodes: runs[0].episodes,
        obstacle_radius,
        agents: groups
            .iter()
            .map(|(&agent, group)| agent_scores(agent, group))
            .collect(),
        files: vec![],
    };
    std::fs::create_dir_all(out_dir).map_err(io_error(out_dir))?;

    let bands: Vec<CurveBand> = groups
        .iter()
        .map(|(&agent, group)| {
            let curves: Vec<&[f64]> = group.iter().map(|r| r.curve.as_slice()).collect();
            CurveBand::from_curves(agent, &curves, plot::SMOOTHING_WINDOW)
        })
        .collect();
    let panels: Vec<FixedGoalPanel> = groups
        .iter()
        .map(|(&agent, group)| FixedGoalPanel {
            agent,
            scene: group[0].eval.fixed.scene,
            trajectories: group
                .iter()
                .map(|r| Trajectory {
                    seed: r.seed,
                    positions: r.eval.fixed.positions.clone(),
                    collided: r.eval.fixed.collided,
                })
                .collect(),
        })
        .collect();
    let figures = [
        (LAR_CURVES, Figure::LarCurves(&bands)),
        (LAR_OVERLAY, Figure::LarOverlay(&bands)),
        (
            FIXED_GOAL,
            Figure::FixedGoal {
                panels: &panels,
                obstacle_radius,
            },
        ),
    ];
    for (name, figure) in &figures {
        let file = format!("{name}.svg");
        plot::write_svg(figure, &out_dir.join(&file))?;
        report.files.push(file);
    }
    let mut png_error = None;
    for (name, figure) in &figures {
        let file = format!("{name}.png");
        match plot::write_png(figure, &out_dir.join(&file)) {
            Ok(()) => report.files.push(file),
            // Without a font no PNG can be drawn; one error says it.
            Err(e @ PlotError::Font { .. }) => {
                png_error = Some(e);
                break;
            }
            Err(e) => return Err(e.into()),
        }
    }

    let image_ext = if png_error.is_none() { "png" } else { "svg" };
    let markdown = results_markdown(&report, runs, image_ext);
    let results = out_dir.join(RESULTS_FILE);
    write_atomic(&results, markdown.as_bytes()).map_err(io_error(&results))?;
    report.files.push(RESULTS_FILE.into());
    report.files.push(REPORT_FILE.into());
    let json_path = out_dir.join(REPORT_FILE);
    let json = serde_json::to_vec_pretty(&report).map_err(|cause| ReportError::Json {
        path: json_path.display().to_string(),
        cause,
    })?;
    write_atomic(&json_path, &json).map_err(io_error(&json_path))?;
    match png_error {
        Some(e) => Err(e.into()),
        None => Ok(report),
    }
}

fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.4}")
    } else {
        "n/a".into()
    }
}

fn percent(v: f64) -> String {
    if v.is_finite() {
        format!("{:.1}%", 100.0 * v)
    } else {
        "n/a".into()
    }
}

fn paper_cell(paper: &Option<PaperScores>, cell: impl Fn(&PaperScores) -> String) -> String {
    paper.as_ref().map_or_else(|| "—".to_string(), cell)
}

fn seed_list(seeds: &[u64]) -> String {
    seeds
        .iter()
        .map(u64::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

/// The text of `results.md`. `writeln!` into a String cannot fail, hence the `let _`.
fn results_markdown(report: &Report, runs: &[RunSummary], image_ext: &str) -> String {
    let mut md = String::new();
    let test_per_policy: Vec<String> = {
        let mut counts: Vec<usize> = runs.iter().map(|r| r.eval.l_ar.len()).collect();
        counts.sort_unstable();
        counts.dedup();
        counts.iter().map(usize::to_string).collect()
    };
    let _ = writeln!(md, "# IBC-DMP study: results\n");
    let _ = writeln!(
        md,
        "Preset `{}`; N = {} training episodes per run; {} test episodes per policy. \
         Our numbers stand beside the paper's (section VI, Tables IV-VI, 10 policies per \
         agent, 100 test episodes each); \"—\" marks an agent the paper does not study. \
         Standard deviations are population ones (divided by n).\n",
        report.preset,
        report.episodes,
        test_per_policy.join(" or ")
    );

    write_runs(&mut md, report);
    write_table_iv(&mut md, report);
    write_table_v(&mut md, report);
    write_table_vi(&mut md, report);
    write_fixed_goal(&mut md, report, runs);
    write_paths(&mut md, report);
    write_figures(&mut md, image_ext);
    md
}

/// `## Runs`: each agent's seeds and mean training time.
fn write_runs(md: &mut String, report: &Report) {
    let _ = writeln!(md, "## Runs\n");
    let _ = writeln!(md, "| Agent | Policies | Seeds | Mean training time |");
    let _ = writeln!(md, "|---|---:|---|---:|");
    for a in &report.agents {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:.1} s |",
            a.label,
            a.seeds.len(),
            seed_list(&a.seeds),
            a.mean_train_seconds
        );
    }
}

/// Table IV: the training scores beside the paper's.
fn write_table_iv(md: &mut String, report: &Report) {
    let _ = writeln!(md, "\n## Table IV: training scores\n");
    let _ = writeln!(
        md,
        "L_N is the L-AR score L = −log(1 − Σ_t r_t) of a run's last training episode; \
         μ(L_N) and σ(L_N) are taken over an agent's seeds.\n"
    );
    let _ = writeln!(
        md,
        "| Agent | μ(L_N) | σ(L_N) | paper μ(L_N) | paper σ(L_N) |"
    );
    let _ = writeln!(md, "|---|---:|---:|---:|---:|");
    for a in &report.agents {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} |",
            a.label,
            num(a.training.mean),
            num(a.training.std),
            paper_cell(&a.paper, |p| num(p.training.mean)),
            paper_cell(&a.paper, |p| num(p.training.std)),
        );
    }
}

/// Table V: the test scores beside the paper's.
fn write_table_v(md: &mut String, report: &Report) {
    let _ = writeln!(md, "\n## Table V: test scores\n");
    let _ = writeln!(
        md,
        "μ(L) and σ(L) are taken over all N_t = policies × test episodes test runs of an \
         agent, in the test domain (section VI-B), without exploration noise.\n"
    );
    let _ = writeln!(
        md,
        "| Agent | N_t | μ(L) | σ(L) | paper μ(L) | paper σ(L) |"
    );
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|");
    for a in &report.agents {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} |",
            a.label,
            a.test_episodes,
            num(a.test.mean),
            num(a.test.std),
            paper_cell(&a.paper, |p| num(p.test.mean)),
            paper_cell(&a.paper, |p| num(p.test.std)),
        );
    }
}

/// Table VI: the collision rates beside the paper's.
fn write_table_vi(md: &mut String, report: &Report) {
    let _ = writeln!(md, "\n## Table VI: collision rates\n");
    let _ = writeln!(
        md,
        "For each policy, R_c = N_c / N_t over its own test episodes, N_c counting the \
         trajectories that enter the obstacle or go below the ground; μ(R_c) and σ(R_c) \
         are the mean and the standard deviation of these per-policy rates over the \
         agent's policies (as in the paper, μ as a percentage, σ as a fraction). The \
         pooled column is N_c / N_t over all test episodes of the agent.\n"
    );
    let _ = writeln!(
        md,
        "| Agent | Policies | pooled N_c / N_t | μ(R_c) | σ(R_c) | paper μ(R_c) | paper σ(R_c) |"
    );
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|---:|");
    for a in &report.agents {
        let _ = writeln!(
            md,
            "| {} | {} | {} / {} | {} | {} | {} | {} |",
            a.label,
            a.seeds.len(),
            a.test_collisions,
            a.test_episodes,
            percent(a.collision_rate.mean),
            num(a.collision_rate.std),
            paper_cell(&a.paper, |p| percent(p.collision_rate.mean)),
            paper_cell(&a.paper, |p| num(p.collision_rate.std)),
        );
    }
}

/// Section VI-E: the fixed-goal scene and each agent's colliding policies.
fn write_fixed_goal(md: &mut String, report: &Report, runs: &[RunSummary]) {
    let _ = writeln!(md, "\n## Fixed-goal test (section VI-E)\n");
    if let Some(run) = runs.first() {
        let f = |v: [f64; 3]| format!("({:.2}, {:.2}, {:.2}) m", v[0], v[1], v[2]);
        let scene = run.eval.fixed.scene;
        let _ = writeln!(
            md,
            "Start {}, goal {}, obstacle top {}, r_b = {} m. A trajectory collides if any \
             of its samples lies inside the cylinder or below the ground. The paper: \
             IBC-DMP 0 collisions of 10, every other agent at least 2.\n",
            f(scene.start),
            f(scene.goal),
            f(scene.obstacle),
            report.obstacle_radius
        );
    }
    let _ = writeln!(md, "| Agent | Colliding policies | paper |");
    let _ = writeln!(md, "|---|---:|---:|");
    for a in &report.agents {
        let _ = writeln!(
            md,
            "| {} | {} of {} | {} |",
            a.label,
            a.fixed_goal_collisions,
            a.seeds.len(),
            paper_cell(&a.paper, |p| p.fixed_goal.clone()),
        );
    }
}

/// The paths' shape per agent (beyond the paper), when the runs measured it.
fn write_paths(md: &mut String, report: &Report) {
    if report.agents.iter().any(|a| a.paths.is_some()) {
        let _ = writeln!(md, "\n## Paths (beyond the paper)\n");
        let _ = writeln!(
            md,
            "What the test paths look like to a robot: path length over the straight \
             start-goal distance, highest point, the share of paths leaving the 0.6 m x 0.5 m \
             region by more than {} cm, peak speed and acceleration (means over every test \
             path); the optimality gap is the trajectory optimiser's L-AR minus the policy's \
             on the same scenes (the first {} test scenes of each policy; mean +- std over \
             policies). The PID-regenerated demonstrations have a length ratio of about 1.14.\n",
            OUTSIDE_TOLERANCE * 100.0,
            crate::rl::eval::GAP_SCENES
        );
        let _ = writeln!(
            md,
            "| Agent | length ratio | highest (m) | leave region | peak speed (m/s) | peak accel. (m/s^2) | optimality gap | fixed goal: length, highest |"
        );
        let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|---:|---:|");
        for a in &report.agents {
            let Some(p) = &a.paths else { continue };
            let gap = a
                .optimality_gap
                .as_ref()
                .map_or("-".into(), |g| format!("{:.3} +- {:.3}", g.mean, g.std));
            let fixed = a.fixed_paths.as_ref().map_or("-".into(), |f| {
                format!("{:.2}, {:.3}", f.length_ratio, f.highest_point)
            });
            let _ = writeln!(
                md,
                "| {} | {:.2} | {:.3} | {} | {:.2} | {:.1} | {gap} | {fixed} |",
                a.label,
                p.length_ratio,
                p.highest_point,
                a.outside_2cm.map_or("-".into(), percent),
                p.peak_speed,
                p.peak_acceleration,
            );
        }
    }
}

/// The figures with their captions, linked as SVG and shown as `image_ext`.
fn write_figures(md: &mut String, image_ext: &str) {
    let _ = writeln!(md, "\n## Figures\n");
    let figures = [
        (
            LAR_CURVES,
            "Fig. 6 analogue",
            "L-AR in training per agent: each seed's curve smoothed over 10 episodes, then \
             mean (line) ± std (band) over seeds; the paper's baseline −8 dashed.",
        ),
        (
            LAR_OVERLAY,
            "Overlay",
            "The agents' mean training curves in one chart.",
        ),
        (
            FIXED_GOAL,
            "Fig. 7 analogue",
            "The fixed-goal trajectory of every policy, red where it collides.",
        ),
    ];
    for (name, title, caption) in figures {
        let _ = writeln!(
            md,
            "**{title}.** {caption} ([SVG]({name}.svg))\n\n![{title}]({name}.{image_ext})\n"
        );
    }
}

/// Finds every `summary.json` in or below `dirs` (study directories holding
/// `runs/<agent>-s<seed>/summary.json`, run directories, or the files themselves) and
/// merges them, sorted by agent and seed. The same file reached twice is read once; two
/// files for one (agent, seed), or runs of different presets or episode counts, are errors.
pub fn load_runs(dirs: &[PathBuf]) -> Result<Vec<RunSummary>, ReportError> {
    let mut seen = HashSet::new();
    let mut loaded: BTreeMap<(AgentKind, u64), (PathBuf, RunSummary)> = BTreeMap::new();
    for dir in dirs {
        let files = summary_files(dir)?;
        if files.is_empty() {
            return Err(ReportError::NoSummaries {
                dir: dir.display().to_string(),
            });
        }
        for file in files {
            let canonical = std::fs::canonicalize(&file).map_err(io_error(&file))?;
            if !seen.insert(canonical) {
                continue;
            }
            let run = read_summary(&file)?;
            if let Some((first, _)) = loaded.get(&(run.agent, run.seed)) {
                return Err(ReportError::Duplicate {
                    agent: run.agent,
                    seed: run.seed,
                    first: first.display().to_string(),
                    second: file.display().to_string(),
                });
            }
            loaded.insert((run.agent, run.seed), (file, run));
        }
    }
    let (paths, runs): (Vec<PathBuf>, Vec<RunSummary>) = loaded.into_values().unzip();
    check_consistent(&runs, |k| paths[k].display().to_string())?;
    Ok(runs)
}

/// Reads and parses one `summary.json`.
pub fn read_summary(path: &Path) -> Result<RunSummary, ReportError> {
    let text = crate::util::fsutil::read_text_capped(path, crate::util::fsutil::MAX_SUMMARY_BYTES)
        .map_err(io_error(path))?;
    serde_json::from_str(&text).map_err(|cause| ReportError::Json {
        path: path.display().to_string(),
        cause,
    })
}

fn summary_files(root: &Path) -> Result<Vec<PathBuf>, ReportError> {
    let meta = std::fs::metadata(root).map_err(io_error(root))?;
    if meta.is_file() {
        return Ok(vec![root.to_path_buf()]);
    }
    let direct = root.join(SUMMARY_FILE);
    if direct.is_file() {
        return Ok(vec![direct]);
    }
    let mut found = vec![];
    walk(root, 0, &mut found)?;
    found.sort();
    Ok(found)
}

fn walk(dir: &Path, depth: usize, found: &mut Vec<PathBuf>) -> Result<(), ReportError> {
    if depth > MAX_DEPTH {
        return Ok(());
    }
    let entries = std::fs::read_dir(dir).map_err(io_error(dir))?;
    for entry in entries {
        let entry = entry.map_err(io_error(dir))?;
        let path = entry.path();
        let name = entry.file_name();
        // Hidden entries are scratch files or tool state, never runs.
        if name.to_string_lossy().starts_with('.') {
            continue;
        }
        let meta = std::fs::metadata(&path).map_err(io_error(&path))?;
        if meta.is_dir() {
            walk(&path, depth + 1, found)?;
        } else if name == SUMMARY_FILE {
            found.push(path);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::task::{Episode, Scene};

    const FIXED: Scene = Scene {
        start: [0.0, 0.0, 0.05],
        goal: [0.32, 0.34, 0.09],
        obstacle: [0.13, 0.14, 0.16],
    };

    fn episode(positions: Vec<[f64; 3]>, collided: bool) -> Episode {
        Episode {
            scene: FIXED,
            positions,
            velocities: vec![],
            actions: vec![],
            rewards: vec![],
            l_ar: -6.0,
            total_reward: -400.0,
            final_error: 0.01,
            collided,
            terminated_early: false,
        }
    }

    fn run(
        agent: AgentKind,
        seed: u64,
        final_l_ar: f64,
        test: &[(f64, bool)],
        fixed_collided: bool,
    ) -> RunSummary {
        let curve: Vec<f64> = (0..20)
            .map(|i| -8.0 + 0.1 * i as f64 + 0.05 * seed as f64)
            .collect();
        let l_ar: Vec<f64> = test.iter().map(|t| t.0).collect();
        let collided: Vec<bool> = test.iter().map(|t| t.1).collect();
        let (l_ar_mean, l_ar_std) = mean_std(&l_ar);
        let lift = if fixed_collided { 0.0 } else { 0.1 };
        RunSummary {
            agent,
            seed,
            preset: "paper".into(),
            episodes: 20,
            curve_collided: vec![false; curve.len()],
            curve,
            final_l_ar,
            eval: EvalReport {
                episodes: test.len(),
                l_ar_mean,
                l_ar_std,
                collision_rate: collided.iter().filter(|&&c| c).count() as f64 / test.len() as f64,
                final_error_mean: 0.01,
                l_ar,
                collided,
                fixed: episode(
                    vec![FIXED.start, [0.13, 0.14, 0.1 + lift], FIXED.goal],
                    fixed_collided,
                ),
                paths: vec![],
                goal_outside: vec![],
                paths_mean: None,
                fixed_path: None,
                optimality_gap: None,
            },
            train_seconds: 10.0 + seed as f64,
        }
    }

    /// 3 seeds of IBC-DMP and of EBC-DMP, plus QF-EBC-DMP (beyond the paper), given in
    /// the wrong order.
    fn runs() -> Vec<RunSummary> {
        vec![
            run(AgentKind::Qfilter, 0, -6.0, &[(-6.0, false)], false),
            run(AgentKind::Ebc, 2, -8.0, &[(-8.0, true), (-9.0, true)], true),
            run(
                AgentKind::Ebc,
                0,
                -9.0,
                &[(-8.5, true), (-8.5, false)],
                true,
            ),
            run(
                AgentKind::Ebc,
                1,
                -7.0,
                &[(-7.5, false), (-8.5, true)],
                false,
            ),
            run(
                AgentKind::Ibc,
                1,
                -6.0,
                &[(-5.0, true), (-6.0, false)],
                false,
            ),
            run(
                AgentKind::Ibc,
                0,
                -5.0,
                &[(-6.0, false), (-7.0, false)],
                false,
            ),
            run(
                AgentKind::Ibc,
                2,
                -7.0,
                &[(-7.0, true), (-8.0, true)],
                false,
            ),
        ]
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn tables_hold_the_hand_computed_numbers() {
        let dir = tempfile::tempdir().unwrap();
        let report = write_report(&runs(), 0.035, dir.path()).unwrap();
        let order: Vec<AgentKind> = report.agents.iter().map(|a| a.agent).collect();
        assert_eq!(order, [AgentKind::Ibc, AgentKind::Ebc, AgentKind::Qfilter]);

        let ibc = &report.agents[0];
        assert_eq!(ibc.seeds, [0, 1, 2]);
        // Table IV: L_N = -5, -6, -7.
        assert!(close(ibc.training.mean, -6.0));
        assert!(close(ibc.training.std, (2.0f64 / 3.0).sqrt()));
        // Table V: -6 -7 -5 -6 -7 -8 pooled; squared deviations sum to 5.5.
        assert_eq!(ibc.test_episodes, 6);
        assert!(close(ibc.test.mean, -6.5));
        assert!(close(ibc.test.std, (5.5f64 / 6.0).sqrt()));
        // Table VI: per-policy rates 0, 0.5, 1.
        assert!(close(ibc.collision_rate.mean, 0.5));
        assert!(close(ibc.collision_rate.std, (0.5f64 / 3.0).sqrt()));
        assert_eq!(ibc.test_collisions, 3);
        assert_eq!(ibc.fixed_goal_collisions, 0);
        assert!(close(ibc.mean_train_seconds, 11.0));
        assert_eq!(ibc.paper.as_ref().unwrap().training.mean, -5.5415);

        let ebc = &report.agents[1];
        assert!(close(ebc.training.mean, -8.0));
        // Rates 0.5, 0.5, 1: mean 2/3.
        assert!(close(ebc.collision_rate.mean, 2.0 / 3.0));
        assert_eq!(ebc.fixed_goal_collisions, 2);
        assert!(report.agents[2].paper.is_none());
        assert!(close(report.agents[2].training.std, 0.0));
    }

    #[test]
    fn writes_every_file_with_the_labels_and_the_paper_beside_ours() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("report");
        let report = write_report(&runs(), 0.035, &out).unwrap();
        for name in [
            "lar_curves.svg",
            "lar_curves.png",
            "lar_overlay.svg",
            "lar_overlay.png",
            "fixed_goal.svg",
            "fixed_goal.png",
            RESULTS_FILE,
            REPORT_FILE,
        ] {
            assert!(report.files.iter().any(|f| f == name), "{name} not listed");
            assert!(out.join(name).is_file(), "{name} not written");
        }
        let png = std::fs::read(out.join("lar_curves.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        assert!(!std::fs::read_dir(&out).unwrap().any(|e| e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .starts_with('.')));

        for svg in ["lar_curves.svg", "lar_overlay.svg", "fixed_goal.svg"] {
            let text = std::fs::read_to_string(out.join(svg)).unwrap();
            for label in ["IBC-DMP", "EBC-DMP", "QF-EBC-DMP"] {
                assert!(text.contains(label), "{svg} lacks {label}");
            }
            assert!(!text.contains("DEMO-DMP"), "{svg} shows an absent agent");
        }
        let curves = std::fs::read_to_string(out.join("lar_curves.svg")).unwrap();
        assert!(curves.contains("episode") && curves.contains("L-AR"));
        let fixed = std::fs::read_to_string(out.join("fixed_goal.svg")).unwrap();
        assert!(fixed.contains("(b) EBC-DMP: 2 of 3 collide"));

        let md = std::fs::read_to_string(out.join(RESULTS_FILE)).unwrap();
        for text in [
            "| IBC-DMP | -6.0000 | 0.8165 | -5.5415 | 1.0542 |",
            "| IBC-DMP | 6 | -6.5000 | 0.9574 | -6.1439 | 0.8654 |",
            "| IBC-DMP | 3 | 3 / 6 | 50.0% | 0.4082 | 13.7% | 0.2641 |",
            "| EBC-DMP | 2 of 3 | at least 2 of 10 |",
            "| IBC-DMP | 0 of 3 | 0 of 10 |",
            "| QF-EBC-DMP | -6.0000 | 0.0000 | — | — |",
            "per-policy rates",
            "![Fig. 6 analogue",
            "(lar_curves.png)",
            "(fixed_goal.svg)",
        ] {
            assert!(md.contains(text), "results.md lacks {text:?}:\n{md}");
        }
        assert!(!md.contains("DEMO-DMP") && !md.contains("DDPG-DMP"));
        let ibc = md.find("| IBC-DMP |").unwrap();
        assert!(ibc < md.find("| EBC-DMP |").unwrap());
        assert!(md.find("| EBC-DMP |").unwrap() < md.find("| QF-EBC-DMP |").unwrap());

        let json: Report =
            serde_json::from_slice(&std::fs::read(out.join(REPORT_FILE)).unwrap()).unwrap();
        assert_eq!(json, report);
    }

    #[test]
    fn rejects_bad_radius_no_runs_and_mixed_runs() {
        let dir = tempfile::tempdir().unwrap();
        let e = write_report(&runs(), 0.0, dir.path()).unwrap_err();
        assert!(e.to_string().contains("obstacle radius 0"), "{e}");
        assert!(matches!(
            write_report(&[], 0.035, dir.path()),
            Err(ReportError::NoRuns)
        ));
        let mut mixed = runs();
        mixed[3].episodes = 500;
        let e = write_report(&mixed, 0.035, dir.path()).unwrap_err();
        assert!(e.to_string().contains("trained 500 episodes"), "{e}");
    }

    fn write_summary(dir: &Path, run: &RunSummary) -> PathBuf {
        let run_dir = dir
            .join("runs")
            .join(format!("{}-s{}", run.agent, run.seed));
        std::fs::create_dir_all(&run_dir).unwrap();
        let path = run_dir.join(SUMMARY_FILE);
        std::fs::write(&path, serde_json::to_vec(run).unwrap()).unwrap();
        path
    }

    #[test]
    fn load_runs_merges_shards_and_run_dirs() {
        let all = runs();
        let shards = tempfile::tempdir().unwrap();
        let (a, b) = (shards.path().join("a"), shards.path().join("b"));
        for run in &all[..3] {
            write_summary(&a, run);
        }
        for run in &all[3..6] {
            write_summary(&b, run);
        }
        // A run directory given on its own, and a hidden scratch copy that must be ignored.
        let single = write_summary(&shards.path().join("c"), &all[6]);
        let hidden = a.join(".tmp").join("runs").join("x");
        std::fs::create_dir_all(&hidden).unwrap();
        std::fs::write(hidden.join(SUMMARY_FILE), "not json").unwrap();

        let dirs = vec![
            a.clone(),
            b,
            single.parent().unwrap().to_path_buf(),
            a.join("runs"),
        ];
        let loaded = load_runs(&dirs).unwrap();
        let keys: Vec<(AgentKind, u64)> = loaded.iter().map(|r| (r.agent, r.seed)).collect();
        assert_eq!(
            keys,
            [
                (AgentKind::Ibc, 0),
                (AgentKind::Ibc, 1),
                (AgentKind::Ibc, 2),
                (AgentKind::Ebc, 0),
                (AgentKind::Ebc, 1),
                (AgentKind::Ebc, 2),
                (AgentKind::Qfilter, 0),
            ]
        );
        let mut expected = all.clone();
        expected.sort_by_key(|r| (r.agent, r.seed));
        assert_eq!(loaded, expected);
    }

    #[test]
    fn load_runs_rejects_duplicates_mixed_presets_and_bad_json() {
        let all = runs();
        let root = tempfile::tempdir().unwrap();
        let (a, b) = (root.path().join("a"), root.path().join("b"));
        let first = write_summary(&a, &all[0]);
        let second = write_summary(&b, &all[0]);
        let e = load_runs(&[a.clone(), b.clone()]).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, ReportError::Duplicate { seed: 0, .. }), "{msg}");
        assert!(msg.contains(&first.display().to_string()), "{msg}");
        assert!(msg.contains(&second.display().to_string()), "{msg}");

        let mut other = all[1].clone();
        other.preset = "reference".into();
        write_summary(&b, &other);
        std::fs::remove_file(&second).unwrap();
        let e = load_runs(&[a.clone(), b.clone()]).unwrap_err();
        assert!(e.to_string().contains("\"reference\""), "{e}");

        let bad = b.join("runs").join("ddpg-s0");
        std::fs::create_dir_all(&bad).unwrap();
        std::fs::write(bad.join(SUMMARY_FILE), "{\"agent\": \"ddpg\",").unwrap();
        let e = load_runs(std::slice::from_ref(&b)).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, ReportError::Json { .. }));
        assert!(
            msg.contains(&bad.join(SUMMARY_FILE).display().to_string()),
            "{msg}"
        );

        let empty = root.path().join("empty");
        std::fs::create_dir_all(&empty).unwrap();
        let e = load_runs(std::slice::from_ref(&empty)).unwrap_err();
        assert!(e.to_string().contains("no summary.json"), "{e}");
        let e = load_runs(&[root.path().join("missing")]).unwrap_err();
        assert!(e.to_string().contains("missing"), "{e}");
    }

    /// Without any font (an empty fontconfig), the SVGs, results.md and report.json are
    /// still written and the error names the PNG and the missing font. Runs in a child
    /// process because fontconfig reads its configuration once per process.
    #[test]
    fn without_a_font_the_svgs_are_still_written() {
        const CHILD: &str = "IBCDMP_REPORT_NO_FONT_DIR";
        if let Some(out) = std::env::var_os(CHILD) {
            let out = PathBuf::from(out);
            let e = write_report(&runs(), 0.035, &out).unwrap_err();
            let msg = e.to_string();
            eprintln!("the expected error: {msg}");
            assert!(
                matches!(e, ReportError::Plot(PlotError::Font { .. })),
                "{msg}"
            );
            assert!(
                msg.contains("lar_curves.png") && msg.contains("font"),
                "{msg}"
            );
            for name in [
                "lar_curves.svg",
                "lar_overlay.svg",
                "fixed_goal.svg",
                RESULTS_FILE,
            ] {
                assert!(out.join(name).is_file(), "{name} missing");
            }
            let svg = std::fs::read_to_string(out.join("lar_curves.svg")).unwrap();
            assert!(svg.contains("IBC-DMP") && svg.contains("episode"));
            let md = std::fs::read_to_string(out.join(RESULTS_FILE)).unwrap();
            assert!(md.contains("(lar_curves.svg)") && !md.contains("(lar_curves.png)"));
            assert!(!out.join("lar_curves.png").exists());
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        let config = dir.path().join("fonts.conf");
        std::fs::write(
            &config,
            "<?xml version=\"1.0\"?>\n<fontconfig></fontconfig>\n",
        )
        .unwrap();
        let out = dir.path().join("out");
        let status = std::process::Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "study::report::tests::without_a_font_the_svgs_are_still_written",
                "--test-threads=1",
            ])
            .env(CHILD, &out)
            .env("FONTCONFIG_FILE", &config)
            .env("FONTCONFIG_PATH", dir.path())
            .env("XDG_CACHE_HOME", dir.path())
            .status()
            .unwrap();
        assert!(status.success(), "the font-less child failed");
        assert!(
            out.join("fixed_goal.svg").is_file(),
            "the child did not run"
        );
    }

    /// Renders a report of made-up but paper-like data for a look at the figures:
    /// `IBCDMP_REPORT_SAMPLE=DIR cargo test --release --lib study::report -- --ignored`.
    #[test]
    #[ignore]
    fn render_sample_report() {
        use rand::{Rng, SeedableRng};
        let Some(out) = std::env::var_os("IBCDMP_REPORT_SAMPLE") else {
            return;
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        // (agent, final mean L-AR, seed spread, fixed-goal lateral offsets that collide)
        let agents = [
            (AgentKind::Ibc, -5.5, 0.8, 0),
            (AgentKind::Demo, -6.3, 1.3, 2),
            (AgentKind::Ddpg, -6.7, 0.9, 3),
            (AgentKind::Ebc, -8.3, 0.6, 9),
            (AgentKind::Qfilter, -6.0, 1.0, 2),
        ];
        let (radius, episodes) = (0.035, 500);
        let mut all = vec![];
        for (agent, target, spread, colliding) in agents {
            for seed in 0..10u64 {
                let end = target + spread * (rng.gen::<f64>() - 0.5) * 2.0;
                let curve: Vec<f64> = (0..episodes)
                    .map(|i| {
                        let progress = 1.0 - (-(i as f64) / 150.0).exp();
                        -8.0 + (end + 8.0) * progress + 0.6 * (rng.gen::<f64>() - 0.5)
                    })
                    .collect();
                let mut r = run(agent, seed, *curve.last().unwrap(), &[], false);
                r.episodes = episodes;
                r.curve_collided = vec![false; episodes];
                r.curve = curve;
                let tests: Vec<(f64, bool)> = (0..100)
                    .map(|_| {
                        (
                            end + rng.gen::<f64>() - 0.5,
                            rng.gen::<f64>() < 0.1 * (colliding as f64 + 1.0),
                        )
                    })
                    .collect();
                r.eval.l_ar = tests.iter().map(|t| t.0).collect();
                r.eval.collided = tests.iter().map(|t| t.1).collect();
                r.eval.episodes = 100;
                // An arc from start to goal, bent sideways (and up) around the obstacle.
                let collides = (seed as usize) < colliding;
                let side = if seed % 2 == 0 { 1.0 } else { -1.0 };
                let offset = if collides {
                    0.01 * rng.gen::<f64>()
                } else {
                    0.07 + 0.04 * rng.gen::<f64>()
                };
                let dir = [0.34 / 0.467, -0.32 / 0.467];
                let positions: Vec<[f64; 3]> = (0..=250)
                    .map(|t| {
                        let s = t as f64 / 250.0;
                        let s = s * s * (3.0 - 2.0 * s);
                        let bend = (std::f64::consts::PI * s).sin();
                        let p = |k: usize| FIXED.start[k] + (FIXED.goal[k] - FIXED.start[k]) * s;
                        [
                            p(0) + side * offset * bend * dir[0],
                            p(1) + side * offset * bend * dir[1],
                            p(2) + 0.05 * bend,
                        ]
                    })
                    .collect();
                let hits = positions.iter().any(|x| {
                    let o = FIXED.obstacle;
                    ((x[0] - o[0]).powi(2) + (x[1] - o[1]).powi(2)).sqrt() < radius && x[2] <= o[2]
                });
                r.eval.fixed = episode(positions, hits);
                all.push(r);
            }
        }
        let report = write_report(&all, radius, Path::new(&out)).unwrap();
        eprintln!("{:#?}", report.files);
    }
}
