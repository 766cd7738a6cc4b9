//! `ibcdmp stack`: the scripted path of the stacking task. Plans and checks a
//! scene; only with `--confirm` (the operator's explicit, logged confirmation)
//! does it run the plan on the arm (`--arm sim` or `kortex://HOST`). `ibcdmp stack trials` runs section VII's
//! trials on generated scenes and draws Figs. 9 and 10.

use super::arm::ArmArgs;
use super::{emit, load_policy};
use anyhow::{bail, Context, Result};
use ibc_dmp::arm::sim::{Fault, SimArm};
use ibc_dmp::arm::ArmChoice;
use ibc_dmp::geom::scene::StackScene;
use ibc_dmp::rl::policy::Shipped;
use ibc_dmp::stack::proposal::Board;
use ibc_dmp::stack::trials::{self, paper, Summary};
use ibc_dmp::stack::{self, PlanStatus, Report};
use ibc_dmp::stack::{Planner, Settings};
use ibc_dmp::util::excerpt::{cut, MAX_CHARS};
use ibc_dmp::util::fsutil;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// `ibcdmp stack [flags]` plans one scene; `ibcdmp stack trials` runs many.
#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct StackCommand {
    #[command(subcommand)]
    command: Option<StackSubcommand>,
    #[command(flatten)]
    plan: StackArgs,
}

#[derive(clap::Subcommand, Debug)]
enum StackSubcommand {
    /// Section VII's trials: N generated scenes planned, checked and (unless refused) run on
    /// the simulated arm with each policy; trials.json, Figs. 9 and 10, the summary beside the paper's.
    Trials(TrialsArgs),
}

/// How a scene is planned, for `stack` and `stack trials` alike.
#[derive(clap::Args, Debug)]
struct PlanningArgs {
    /// The gripper lets each cube go this far above its place on the column (m;
    /// 0 is Algorithm 2 as printed; docs/deviations.md, D12).
    #[arg(long, default_value_t = stack::RELEASE_HEIGHT, value_name = "M")]
    release_height: f64,
    /// Which of the policy's views of each move is kept (its own frame, its
    /// mirror image, turned either way; docs/deviations.md, D20): `quickest`
    /// (the one that passes the checks the arm runs quickest), `first` (its
    /// own, or the first other that passes where its own is refused) or `own`
    /// (its own frame only, the paper's).
    #[arg(long, value_parser = parse_views, default_value = "quickest", value_name = "WHICH")]
    views: stack::Views,
}

#[derive(clap::Args, Debug)]
struct TrialsArgs {
    /// Trials (generated scenes).
    #[arg(value_parser = crate::cli::count, long, default_value_t = 100, allow_negative_numbers = true)]
    n: usize,
    /// The arm: `sim` (the simulated arm).
    #[arg(long, default_value = "sim")]
    arm: String,
    /// A policy to run (repeatable): a policy file, checkpoint or run directory, or a shipped
    /// one by name (default: the shipped stacking policy alone).
    #[arg(long)]
    policy: Vec<String>,
    /// A planner to run each policy with (repeatable): `policy` (the policy alone) or
    /// `refine` (the policy, and the safety-constrained refinement of what the checks refuse).
    #[arg(long, value_parser = parse_planner, default_value = "refine")]
    planner: Vec<Planner>,
    /// Trial k's scene is `ibcdmp stack --generate SEED+k-1`.
    #[arg(value_parser = crate::cli::whole, long, default_value_t = 1, allow_negative_numbers = true)]
    seed: u64,
    /// Where trials.json and the figures go.
    #[arg(long, default_value = "runs/stack-trials")]
    out: PathBuf,
    #[command(flatten)]
    planning: PlanningArgs,
    /// Print the summary as one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(command: StackCommand) -> Result<()> {
    match command.command {
        Some(StackSubcommand::Trials(args)) => run_trials(args),
        None => run_plan(command.plan),
    }
}

#[derive(clap::Args, Debug)]
pub struct StackArgs {
    /// The scene: a JSON file (data/README.md; examples in data/scenes/).
    #[arg(
        long,
        conflicts_with = "generate",
        required_unless_present = "generate"
    )]
    scene: Option<PathBuf>,
    /// Or a generated scene from this seed (section VII-A's placements, 2 mm detection noise).
    #[arg(value_parser = crate::cli::whole, long, allow_negative_numbers = true)]
    generate: Option<u64>,
    #[command(flatten)]
    arm: ArmArgs,
    /// The planner's policy: a policy file, checkpoint or run directory, or a shipped one
    /// by name (default: the shipped stacking policy).
    #[arg(long)]
    policy: Option<PathBuf>,
    /// `refine` (the policy, and the safety-constrained refinement of what the checks
    /// refuse) or `policy` (the policy alone).
    #[arg(long, value_parser = parse_planner, default_value = "refine")]
    planner: Planner,
    /// Run the plan: it is printed first and, on a terminal, asked for (the
    /// operator's confirmation of the plan as printed, logged).
    #[arg(long)]
    confirm: bool,
    /// With --confirm: run without asking (scripts; no terminal and no --yes is refused).
    #[arg(long, requires = "confirm")]
    yes: bool,
    /// How many times faster than real time the simulated arm moves: 1 (real
    /// time, so that an e-stop can be rehearsed) to 100, or `max` (as fast as it
    /// can: scripts and tests).
    #[arg(long, value_parser = parse_pace, default_value = "1", value_name = "FACTOR")]
    sim_speed: Pace,
    /// With --arm kortex://HOST and without --confirm: open a session, read the
    /// arm's state and pose, close it. Nothing moves.
    #[arg(long, conflicts_with = "confirm")]
    check_link: bool,
    /// Run directory: scene, plan, confirmation and executed paths (default: a
    /// confirmed run a new runs/stack, runs/stack-2, ...; a plan alone runs/stack-plan,
    /// rewritten each time).
    #[arg(long)]
    out: Option<PathBuf>,
    /// The simulated arm faults at a trajectory (for dry runs of the fault handling):
    /// stop:N:SHARE, refuse:N or silent:N (N 1-based), or miss:K (the K-th close of the
    /// gripper, 1 to 3, finds no cube).
    #[arg(long, value_name = "FAULT")]
    sim_fault: Option<String>,
    #[command(flatten)]
    planning: PlanningArgs,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

/// The simulated arm's pace: times real time, or `None` as fast as it can.
#[derive(Debug, Clone, Copy)]
struct Pace(Option<f64>);

/// `--sim-speed FACTOR`.
fn parse_pace(text: &str) -> Result<Pace, String> {
    if text == "max" {
        return Ok(Pace(None));
    }
    match text.parse::<f64>() {
        Ok(k) if (1.0..=100.0).contains(&k) => Ok(Pace(Some(k))),
        _ => Err(format!(
            "{}: expected 1 to 100 (times real time) or `max`",
            cut(text, MAX_CHARS)
        )),
    }
}

/// `--planner NAME`.
pub fn parse_planner(text: &str) -> Result<Planner, String> {
    Planner::parse(text).ok_or_else(|| {
        let names: Vec<&str> = Planner::ALL.iter().map(|p| p.name()).collect();
        format!("{}: expected {}", cut(text, MAX_CHARS), names.join(" or "))
    })
}

/// `--views WHICH`.
fn parse_views(text: &str) -> Result<stack::Views, String> {
    stack::Views::parse(text).ok_or_else(|| {
        let names: Vec<&str> = stack::Views::ALL.iter().map(|v| v.name()).collect();
        format!("{}: expected {}", cut(text, MAX_CHARS), names.join(", "))
    })
}

fn fault(text: &str) -> Result<Fault> {
    let parts: Vec<&str> = text.split(':').collect();
    let n = |s: &str| -> Result<usize> {
        match s.parse::<usize>() {
            Ok(n) if (1..=6).contains(&n) => Ok(n - 1),
            _ => bail!("--sim-fault {text}: trajectory {s:?}, expected 1 to 6"),
        }
    };
    Ok(match parts[..] {
        ["stop", i, share] => Fault::StopAt {
            trajectory: n(i)?,
            share: share
                .parse::<f64>()
                .ok()
                .filter(|s| (0.0..=1.0).contains(s))
                .with_context(|| format!("--sim-fault {text}: share {share:?}, expected 0 to 1"))?,
        },
        ["refuse", i] => Fault::Refuse { trajectory: n(i)? },
        ["silent", i] => Fault::Silent { trajectory: n(i)? },
        ["miss", k] => match k.parse::<usize>() {
            Ok(k) if (1..=3).contains(&k) => Fault::MissGrasp { close: k - 1 },
            _ => bail!("--sim-fault {text}: close {k:?}, expected 1 to 3"),
        },
        _ => bail!("--sim-fault {text}: expected stop:N:SHARE, refuse:N, silent:N or miss:K"),
    })
}

fn run_plan(args: StackArgs) -> Result<()> {
    use std::io::IsTerminal;
    let arm = args.arm.choice()?;
    let fault = args.sim_fault.as_deref().map(fault).transpose()?;
    if fault.is_some() && !matches!(arm, ArmChoice::Sim) {
        bail!("--sim-fault is for --arm sim only");
    }
    if args.confirm && !args.yes && !std::io::stdin().is_terminal() {
        bail!(
            "--confirm: no terminal to show the plan on and ask before the arm moves; \
             add --yes to confirm it without asking (scripts)"
        );
    }
    let (scene, source) = match (&args.scene, args.generate) {
        (Some(path), _) => (StackScene::load(path)?, format!("file {}", path.display())),
        (None, Some(seed)) => (
            StackScene::generate(seed, 0.002),
            format!("generated, seed {seed}"),
        ),
        (None, None) => bail!("give --scene FILE or --generate SEED"),
    };
    let policy = match &args.policy {
        Some(p) => load_policy(p)?,
        None => Shipped::STACKING.load(),
    };
    let mut board = Board::new(scene, &source);
    let settings = Settings {
        planner: args.planner,
        ..settings(&args.planning)?
    };
    let checked = stack::prepare(board.scene(), &policy, &settings);
    let dir = match &args.out {
        Some(d) => d.clone(),
        // A record of motion is never written over; a plan alone is.
        None if args.confirm => ibc_dmp::app::runtime::new_run_dir(Path::new("runs"), "stack")
            .map_err(anyhow::Error::msg)?,
        None => PathBuf::from("runs/stack-plan"),
    };
    std::fs::create_dir_all(&dir).with_context(|| {
        format!(
            "cannot create the stacking run's directory {}",
            dir.display()
        )
    })?;
    write_json(&dir, "scene.json", board.scene())?;
    write_json(&dir, "plan.json", &checked)?;

    let mut report = Report::unsent(
        PlanStatus::Planned,
        arm.name(),
        board.revision(),
        &checked,
        String::new(),
    );
    let refused = checked
        .refused()
        .next()
        .map(|(t, r)| format!("{}: {r}", t.label));
    let mut not_recorded = None;
    if let Some(why) = &refused {
        report.status = PlanStatus::Refused;
        report.summary = format!("refused, nothing sent: {why}");
    } else if !args.confirm {
        report.summary = format!(
            "planned and checked (revision {}): nothing sent; --confirm runs it",
            board.revision()
        );
    } else if !args.yes && !asked(&report, &arm, &args)? {
        // The plan is on the screen: said once, recorded, and nothing sent.
        report.summary = format!(
            "not confirmed at the prompt (revision {}): nothing sent",
            board.revision()
        );
        write_json(&dir, "report.json", &report)?;
        bail!("{} ({})", report.summary, dir.display());
    } else {
        let sim = SimArm {
            pace: args.sim_speed.0,
            ..SimArm::new(fault)
        };
        not_recorded =
            confirm_and_run(&mut board, &source, &checked, &arm, sim, &dir, &mut report)?;
    }
    finish_plan(&args, &arm, &report, &dir, not_recorded)
}

/// Shows the checked plan on the terminal and asks whether to run it: yes
/// only for `y` or `yes`.
fn asked(report: &Report, arm: &ArmChoice, args: &StackArgs) -> Result<bool> {
    use std::io::{BufRead, Write};
    let mut err = std::io::stderr().lock();
    let mut say = |line: &str| writeln!(err, "{line}");
    say(&format!(
        "The plan of revision {}, checked:",
        report.revision
    ))?;
    for line in report_lines(report) {
        say(&line)?;
    }
    let pace = match (arm, args.sim_speed.0) {
        (ArmChoice::Sim, Some(1.0)) => " (simulated, in real time; Ctrl-C is the e-stop)".into(),
        (ArmChoice::Sim, Some(k)) => format!(" (simulated, {k}x real time; Ctrl-C is the e-stop)"),
        (ArmChoice::Sim, None) => " (simulated, as fast as it can)".into(),
        _ => " (Ctrl-C is the e-stop)".into(),
    };
    write!(err, "Run it on {}{pace}? [y/N] ", arm.name())?;
    err.flush()?;
    let mut answer = String::new();
    std::io::stdin().lock().read_line(&mut answer)?;
    Ok(matches!(
        answer.trim().to_ascii_lowercase().as_str(),
        "y" | "yes"
    ))
}

/// The operator's confirmation of the board's revision, logged in `dir` before
/// anything moves, then the run on the arm with Ctrl-C as its e-stop; what
/// the arm did goes to `report`. Returns why the motion record is incomplete.
fn confirm_and_run(
    board: &mut Board,
    source: &str,
    checked: &stack::Checked,
    arm: &ArmChoice,
    sim: SimArm,
    dir: &Path,
    report: &mut Report,
) -> Result<Option<String>> {
    board.confirm(board.revision())?;
    let line = serde_json::json!({"revision": board.revision(), "by": "ibcdmp stack --confirm",
                                  "scene": source, "unix_time": unix_time()});
    let confirmations = dir.join("confirmations.jsonl");
    fsutil::write_atomic(&confirmations, format!("{line}\n").as_bytes()).with_context(|| {
        format!(
            "cannot record the confirmation in {}: nothing was sent to the arm",
            confirmations.display()
        )
    })?;
    let scene = board.dispatch()?;
    // From here Ctrl-C is the e-stop: the arm stops at once and the report is written.
    let estop = Arc::new(AtomicBool::new(false));
    let pressed = Arc::clone(&estop);
    // A second Ctrl-C leaves the arm's e-stop watcher (every 5 ms) time to send it.
    super::on_interrupt(
        move || pressed.store(true, Ordering::SeqCst),
        || std::thread::sleep(std::time::Duration::from_millis(50)),
    )?;
    // The record of motion, kept as the arm moves: a run cut short keeps it.
    let mut record = MotionRecord::create(&dir.join("measured.jsonl"));
    match arm.open(sim, estop) {
        Ok(mut arm) => {
            *report = stack::execute(
                &scene,
                checked,
                arm.as_mut(),
                board.revision(),
                &mut |trajectory, pose| record.pose(trajectory, pose),
            );
        }
        Err(e) => {
            report.status = PlanStatus::Failed;
            report.summary = format!("nothing sent: {e}");
        }
    }
    Ok(record.failure)
}

/// Says the outcome (and the link, for `--check-link`), then records the
/// report; an error when something went unrecorded or the plan did not run.
fn finish_plan(
    args: &StackArgs,
    arm: &ArmChoice,
    report: &Report,
    dir: &Path,
    not_recorded: Option<String>,
) -> Result<()> {
    let link = args
        .check_link
        .then(|| arm.check_link().map_err(anyhow::Error::msg))
        .transpose()?;
    // The outcome first: whatever cannot be written, the operator learns what the arm did.
    if args.json {
        let mut json = serde_json::to_value(report)?;
        if let Some(link) = &link {
            json["link"] = serde_json::to_value(link)?;
        }
        emit(&serde_json::to_string(&json)?);
    } else {
        if let Some(link) = &link {
            emit(&format!(
                "link to {}: up, {link}; nothing moved",
                arm.name()
            ));
        }
        print_report(report, dir);
    }
    let mut unwritten: Vec<String> = not_recorded.into_iter().collect();
    if let Err(e) = write_json(dir, "report.json", report) {
        unwritten.push(format!("{e:#}"));
    }
    if !unwritten.is_empty() {
        let moved = report.trajectories.iter().any(|t| t.dispatched);
        bail!(
            "{}{}; not recorded: {}",
            if moved { "the arm moved: " } else { "" },
            report.summary.replace(['\n', '\r'], " "),
            unwritten.join("; ")
        );
    }
    if let Some(why) = link.as_ref().and_then(|l| l.refusal.as_ref()) {
        bail!(
            "link to {}: up, but no plan would be sent: {why}",
            arm.name()
        );
    }
    if matches!(report.status, PlanStatus::Failed | PlanStatus::Refused) {
        // One line, whatever the arm's own messages hold.
        bail!("{}", report.summary.replace(['\n', '\r'], " "));
    }
    Ok(())
}

/// Every measured pose, a JSON line each, written as it comes. A write that
/// fails (a full disk) does not stop the arm: it is said at the end.
struct MotionRecord {
    file: Option<std::fs::File>,
    path: std::path::PathBuf,
    failure: Option<String>,
}

impl MotionRecord {
    fn create(path: &Path) -> MotionRecord {
        let mut record = MotionRecord {
            file: None,
            path: path.to_path_buf(),
            failure: None,
        };
        match std::fs::File::create(path) {
            Ok(f) => record.file = Some(f),
            Err(e) => record.fail(e),
        }
        record
    }

    fn pose(&mut self, trajectory: usize, (t, position): ibc_dmp::arm::Pose) {
        use std::io::Write;
        let line = serde_json::json!({"trajectory": trajectory + 1, "t": t, "position": position});
        if let Some(f) = &mut self.file {
            if let Err(e) = writeln!(f, "{line}") {
                self.fail(e);
            }
        }
    }

    fn fail(&mut self, e: std::io::Error) {
        self.file = None;
        self.failure = Some(format!("{}: {e}", self.path.display()));
    }
}

fn unix_time() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

fn print_report(report: &Report, dir: &Path) {
    for line in report_lines(report) {
        emit(&line);
    }
    emit(&format!("{} ({})", report.summary, dir.display()));
}

/// The report's table: a row per trajectory, what the checks said last.
fn report_lines(report: &Report) -> Vec<String> {
    let mut lines = vec![format!(
        "{:<26} {:>7} {:>9} {:>8} {:>9}  {:<8}  checks",
        "trajectory", "time s", "reach mm", "L-AR", "collided", "arm"
    )];
    for o in &report.trajectories {
        let opt = |v: Option<f64>, scale: f64, digits: usize| {
            v.map_or("-".to_string(), |v| format!("{:.*}", digits, v * scale))
        };
        let arm = match (o.dispatched, &o.error) {
            (false, _) => "not sent",
            (true, Some(_)) => "fault",
            (true, None) => "ran",
        };
        lines.push(format!(
            "{:<26} {:>7.2} {:>9} {:>8} {:>9}  {arm:<8}  {}",
            o.label,
            o.duration,
            opt(o.reaching_error, 1e3, 1),
            opt(o.l_ar, 1.0, 3),
            o.collided.map_or("-", |c| if c { "yes" } else { "no" }),
            checks(o)
        ));
    }
    lines
}

/// What the checks said of a trajectory, with its notes.
fn checks(o: &stack::Outcome) -> String {
    let mut notes = Vec::new();
    if let Some(view) = &o.view {
        notes.push(format!("planned in {view}"));
    }
    if let Some(change) = o.refined {
        notes.push(format!("refined: moved up to {:.0} mm", change * 1e3));
    }
    if !o.outside_training.is_empty() {
        notes.push(format!(
            "outside training: {}",
            o.outside_training.join("; ")
        ));
    }
    let notes = if notes.is_empty() {
        String::new()
    } else {
        format!(" ({})", notes.join("; "))
    };
    match (&o.refused, &o.error) {
        (Some(r), _) => format!("REFUSED: {r}"),
        (None, Some(e)) => format!("FAULT: {e}{notes}"),
        (None, None) => format!("ok{notes}"),
    }
}

/// One file of the run directory, written atomically.
fn write_json(dir: &Path, name: &str, value: &impl serde::Serialize) -> Result<()> {
    let path = dir.join(name);
    let text = serde_json::to_string_pretty(value).expect("plain data serialises");
    fsutil::write_atomic(&path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

/// The most trials one run draws (the figures give each about 13 px, up to 2400).
const MAX_TRIALS: usize = 1000;

fn run_trials(args: TrialsArgs) -> Result<()> {
    if args.arm != "sim" {
        bail!(
            "--arm {}: the trials run on the simulated arm only; expected `sim`",
            cut(&args.arm, MAX_CHARS)
        );
    }
    if !(1..=MAX_TRIALS).contains(&args.n) {
        bail!("--n {}: expected 1 to {MAX_TRIALS} trials", args.n);
    }
    if args.seed.checked_add(args.n as u64).is_none() {
        bail!("--seed {}: too large for {} trials", args.seed, args.n);
    }
    let named = if args.policy.is_empty() {
        vec![Shipped::STACKING.name().to_string()]
    } else {
        args.policy.clone()
    };
    let policies = named
        .into_iter()
        .map(|name| {
            let policy =
                load_policy(Path::new(&name)).with_context(|| format!("--policy {name}"))?;
            Ok((name, policy))
        })
        .collect::<Result<Vec<_>>>()?;
    // Ctrl-C (or SIGTERM) ends at the next trial; the trials done are written.
    let stop = Arc::new(AtomicBool::new(false));
    let pressed = Arc::clone(&stop);
    super::on_interrupt(move || pressed.store(true, Ordering::SeqCst), || {})?;
    let runs = policies.len() * args.planner.len();
    let progress = super::progress::Progress::new("stack trials", "trials", runs * args.n);
    let mut done = 0;
    let found = trials::run(
        &policies,
        &args.planner,
        args.n,
        args.seed,
        &settings(&args.planning)?,
        &stop,
        &mut |policy, planner, k| {
            done += 1;
            progress.at(
                done,
                &format!("{policy} ({}): scene {k} of {}", planner.name(), args.n),
            );
        },
    );
    progress.finish();
    if found.policies.is_empty() {
        bail!("interrupted before the first trial ended: nothing written");
    }
    let files = trials::write(&found, &args.out)?;
    if stop.load(Ordering::SeqCst) {
        let done: Vec<String> = found
            .policies
            .iter()
            .map(|p| format!("{} ({}): {}", p.policy, p.planner.name(), p.trials.len()))
            .collect();
        bail!(
            "interrupted: the trials done are written to {} (of {} scenes each: {}); run the command again for all of them",
            args.out.display(),
            args.n,
            if done.is_empty() { "none".to_string() } else { done.join(", ") }
        );
    }
    let summaries: Vec<&Summary> = found.policies.iter().map(|p| &p.summary).collect();
    let timing: Vec<(f64, f64)> = found
        .policies
        .iter()
        .map(|p| trials::planning_seconds(&p.trials))
        .collect();
    if args.json {
        let planning: Vec<serde_json::Value> = found
            .policies
            .iter()
            .zip(&timing)
            .map(|(p, (median, p95))| {
                serde_json::json!({"policy": p.policy, "planner": p.planner.name(),
                                   "planning_seconds_median": median, "planning_seconds_p95": p95})
            })
            .collect();
        let line = serde_json::json!({
            "n": found.n,
            "seed": found.seed,
            "arm": found.arm,
            "out": args.out.display().to_string(),
            "files": files,
            "policies": summaries,
            "planning": planning,
            "paper": {
                "trials": paper::TRIALS,
                "medians_above_floor": paper::MEDIANS_ABOVE_FLOOR,
                "medians_above_standard": paper::MEDIANS_ABOVE_STANDARD,
                "largest_reaching_error_below": paper::REACH,
                "collision_rate": paper::COLLISION_RATE,
            },
        });
        emit(&line.to_string());
    } else {
        print_trials(&found, &summaries, &timing, &args.out);
    }
    Ok(())
}

/// The summary beside the paper's 22 trials on the Gen3, a column per policy.
fn print_trials(found: &trials::Trials, summaries: &[&Summary], timing: &[(f64, f64)], dir: &Path) {
    emit(&format!(
        "Stacking trials: {} generated scenes (seeds {} to {}), simulated arm",
        found.n,
        found.seed,
        found.seed + found.n as u64 - 1
    ));
    let width = summaries
        .iter()
        .map(|s| s.policy.chars().count() + s.planner.name().len() + 5)
        .fold(30, usize::max);
    let row = |what: &str, ours: Vec<String>, theirs: &str| {
        let cells: String = ours.iter().map(|c| format!("{c:<width$}")).collect();
        emit(&format!("  {what:<30}{cells}{theirs}"));
    };
    let each = |f: &dyn Fn(&Summary) -> String| summaries.iter().map(|s| f(s)).collect();
    row(
        "",
        each(&|s| format!("{} ({})", s.policy, s.planner.name())),
        "paper (Gen3)",
    );
    for (what, cell, theirs) in trial_rows() {
        row(what, each(&cell), &theirs);
    }
    row(
        "planning a scene (measured)",
        timing
            .iter()
            .map(|(m, p95)| format!("median {m:.2} s (p95 {p95:.2})"))
            .collect(),
        "-",
    );
    for s in summaries.iter().filter(|s| !s.reasons.is_empty()) {
        emit(&format!(
            "Most common refusals ({}, planner {}):",
            s.policy,
            s.planner.name()
        ));
        for r in s.reasons.iter().take(3) {
            emit(&format!("  {:>4} trials  {}", r.trials, r.reason));
        }
    }
    emit(&format!(
        "{}, {}.svg/.png, {}.svg/.png in {}",
        trials::TRIALS_FILE,
        trials::LAR_FIGURE,
        trials::REACHING_FIGURE,
        dir.display()
    ));
}

/// "3 of 200".
fn of(part: usize, whole: usize) -> String {
    format!("{part} of {whole}")
}

/// A row of the trials' table: what, each policy's cell, the paper's.
type TrialRow = (&'static str, fn(&Summary) -> String, String);

/// The rows of the trials' table that compare with the paper or say more.
fn trial_rows() -> Vec<TrialRow> {
    let theirs = |part: usize| of(part, paper::TRIALS);
    vec![
        (
            "trials",
            |s| s.trials.to_string(),
            paper::TRIALS.to_string(),
        ),
        (
            "refused by the checks",
            |s| format!("{} ({:.1} %)", s.refused, 100.0 * s.refused_rate),
            "none reported".into(),
        ),
        (
            "run to the end",
            |s| s.executed.to_string(),
            paper::TRIALS.to_string(),
        ),
        (
            "medians above -7",
            |s| of(s.medians_above_floor, s.executed),
            theirs(paper::MEDIANS_ABOVE_FLOOR),
        ),
        (
            "medians above -6",
            |s| of(s.medians_above_standard, s.executed),
            theirs(paper::MEDIANS_ABOVE_STANDARD),
        ),
        (
            "largest reaching error",
            |s| {
                s.largest_reaching_error
                    .map_or("-".into(), |e| format!("{:.1} mm", e * 1e3))
            },
            format!("under {:.0} mm", paper::REACH * 1e3),
        ),
        (
            "reaching errors under 10 mm",
            |s| of(s.reaching_errors_within_epsilon, s.trajectories),
            "all".into(),
        ),
        (
            "paths with cup contact",
            |s| {
                format!(
                    "{:.2} % ({})",
                    100.0 * s.cup_contact_rate,
                    of(s.cup_contacts, s.trajectories)
                )
            },
            format!("{:.2} %", 100.0 * paper::COLLISION_RATE),
        ),
        (
            "trials with cup contact",
            |s| of(s.trials_with_contact, s.executed),
            "-".into(),
        ),
        (
            "passed by the policy alone",
            |s| of(s.passed_alone, s.planned),
            "-".into(),
        ),
        (
            "of them in another view",
            |s| of(s.passed_in_another_view, s.passed_alone),
            "-".into(),
        ),
        (
            "trajectories refined",
            |s| format!("{} (in {} trials)", s.refined, s.trials_refined),
            "-".into(),
        ),
        (
            "refinement moved a path",
            |s| match (s.refined_change_median, s.refined_change_max) {
                (Some(m), Some(x)) => format!("median {:.0} mm (max {:.0})", m * 1e3, x * 1e3),
                _ => "-".into(),
            },
            "-".into(),
        ),
        (
            "refusals the optimiser solves",
            |s| of(s.refusals_the_optimiser_solves, s.refused),
            "-".into(),
        ),
        (
            "arm time, six moves",
            |s| match (s.arm_seconds_median, s.arm_seconds_max) {
                (Some(m), Some(x)) => format!("median {m:.1} s (max {x:.1})"),
                _ => "-".into(),
            },
            "-".into(),
        ),
    ]
}

/// The settings of the command line's planning flags.
fn settings(args: &PlanningArgs) -> Result<Settings> {
    let release_height = args.release_height;
    if !(0.0..=0.05).contains(&release_height) {
        bail!("--release-height {release_height}: expected 0 to 0.05 m");
    }
    Ok(Settings {
        release_height,
        views: args.views,
        ..Settings::default()
    })
}
