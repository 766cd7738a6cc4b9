//! `ibcdmp stack`: the scripted path of the stacking task. Plans and checks a
//! scene; only with `--confirm` (the operator's explicit, logged confirmation)
//! does it run the plan on the arm.

use super::emit;
use anyhow::{bail, Context, Result};
use ibc_dmp::arm::sim::{Fault, SimArm};
use ibc_dmp::fsutil;
use ibc_dmp::policy::Policy;
use ibc_dmp::stack::proposal::Board;
use ibc_dmp::stack::safety::Limits;
use ibc_dmp::stack::scene::StackScene;
use ibc_dmp::stack::{self, PlanStatus, Report};
use std::path::{Path, PathBuf};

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
    #[arg(long)]
    generate: Option<u64>,
    /// The arm: `sim` (the simulated arm).
    #[arg(long, default_value = "sim")]
    arm: String,
    /// The planner's policy (default: the shipped IBC-DMP policy).
    #[arg(long)]
    policy: Option<PathBuf>,
    /// Run the plan: the operator's confirmation of the plan as printed (logged).
    #[arg(long)]
    confirm: bool,
    /// Run directory: scene, plan, confirmation and executed paths (default: runs/stack-N).
    #[arg(long)]
    out: Option<PathBuf>,
    /// The simulated arm faults at a trajectory (for dry runs of the fault handling):
    /// stop:N:SHARE, refuse:N or silent:N (N 1-based).
    #[arg(long, value_name = "FAULT")]
    sim_fault: Option<String>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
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
        _ => bail!("--sim-fault {text}: expected stop:N:SHARE, refuse:N or silent:N"),
    })
}

pub fn run(args: StackArgs) -> Result<()> {
    if args.arm != "sim" {
        bail!(
            "--arm {}: expected `sim` (the Kinova Gen3 over Kortex is not built yet)",
            args.arm
        );
    }
    let fault = args.sim_fault.as_deref().map(fault).transpose()?;
    let (scene, source) = match (&args.scene, args.generate) {
        (Some(path), _) => (StackScene::load(path)?, format!("file {}", path.display())),
        (None, Some(seed)) => (
            StackScene::generate(seed, 0.002),
            format!("generated, seed {seed}"),
        ),
        (None, None) => bail!("give --scene FILE or --generate SEED"),
    };
    let policy = match &args.policy {
        Some(p) => Policy::load(p)?,
        None => Policy::shipped(),
    };
    let mut board = Board::new(scene, &source);
    let checked = stack::prepare(board.scene(), &policy, &Limits::default());
    let dir = match &args.out {
        Some(d) => d.clone(),
        None => ibc_dmp::app::runtime::new_run_dir(Path::new("runs"), "stack")
            .map_err(anyhow::Error::msg)?,
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("{}", dir.display()))?;
    write_json(&dir, "scene.json", board.scene())?;
    write_json(&dir, "plan.json", &checked)?;

    let mut report = Report {
        status: PlanStatus::Planned,
        arm: args.arm.clone(),
        revision: board.revision(),
        trajectories: stack::outcomes(&checked),
        summary: String::new(),
    };
    let refused = checked
        .refused()
        .next()
        .map(|(t, r)| format!("{}: {r}", t.label));
    if let Some(why) = &refused {
        report.status = PlanStatus::Refused;
        report.summary = format!("refused, nothing sent: {why}");
    } else if !args.confirm {
        report.summary = format!(
            "planned and checked (revision {}): nothing sent; --confirm runs it",
            board.revision()
        );
    } else {
        // The operator's confirmation of this revision, logged before anything moves.
        board.confirm(board.revision())?;
        let line = serde_json::json!({"revision": board.revision(), "by": "ibcdmp stack --confirm",
                                      "scene": source, "unix_time": unix_time()});
        fsutil::write_atomic(
            &dir.join("confirmations.jsonl"),
            format!("{line}\n").as_bytes(),
        )?;
        let scene = board.dispatch()?;
        let mut arm = SimArm::new(fault);
        report = stack::execute(
            &scene,
            &checked,
            &policy.preset,
            &mut arm,
            board.revision(),
            &mut |_, _| {},
        );
    }
    write_json(&dir, "report.json", &report)?;
    if args.json {
        emit(&serde_json::to_string(&report)?);
    } else {
        print_report(&report, &dir);
    }
    if matches!(report.status, PlanStatus::Failed | PlanStatus::Refused) {
        bail!("{}", report.summary);
    }
    Ok(())
}

fn unix_time() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

fn print_report(report: &Report, dir: &Path) {
    emit(&format!(
        "{:<26} {:>7} {:>9} {:>8} {:>9}  checks",
        "trajectory", "time s", "reach mm", "L-AR", "collided"
    ));
    for o in &report.trajectories {
        let opt = |v: Option<f64>, scale: f64, digits: usize| {
            v.map_or("-".to_string(), |v| format!("{:.*}", digits, v * scale))
        };
        emit(&format!(
            "{:<26} {:>7.2} {:>9} {:>8} {:>9}  {}",
            o.label,
            o.duration,
            opt(o.reaching_error, 1e3, 1),
            opt(o.l_ar, 1.0, 3),
            o.collided.map_or("-", |c| if c { "yes" } else { "no" }),
            match (&o.refused, &o.error) {
                (Some(r), _) => format!("REFUSED: {r}"),
                (None, Some(e)) => format!("FAULT: {e}"),
                (None, None) if !o.outside_training.is_empty() => {
                    format!("ok (outside training: {})", o.outside_training.join("; "))
                }
                (None, None) => "ok".to_string(),
            }
        ));
    }
    emit(&format!("{} ({})", report.summary, dir.display()));
}

/// One file of the run directory, written atomically.
fn write_json(dir: &Path, name: &str, value: &impl serde::Serialize) -> Result<()> {
    let path = dir.join(name);
    let text = serde_json::to_string_pretty(value).expect("plain data serialises");
    fsutil::write_atomic(&path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}
