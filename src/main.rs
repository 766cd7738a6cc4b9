//! `ibcdmp`: the command line. Parses, calls a command, maps errors to exit codes.

// The commands' doc comments are their --help text, written for the terminal, not rustdoc.
#![allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]

mod cli;

use anyhow::Result;
use clap::{Parser, Subcommand};
use cli::emit;
use ibc_dmp::rl::config::Preset;
use ibc_dmp::rl::policy::Policy;
use ibc_dmp::rl::task;

#[derive(Parser, Debug)]
#[command(
    name = "ibcdmp",
    version,
    about = "IBC-DMP: reinforcement learning from human demonstrations for robot motion planning"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Roll out one DMP episode and print its trajectory and rewards.
    Rollout(cli::rollout::RolloutArgs),
    /// Human demonstrations: synthesise, inspect, build the demo buffer, import.
    #[command(subcommand)]
    Demos(cli::demos::DemosCommand),
    /// Train one agent (IBC-DMP or an ablation) for one seed.
    Train(cli::train::TrainArgs),
    /// Evaluate a policy on the test domain and the fixed-goal case.
    Eval(cli::train::EvalArgs),
    /// The paper's study: every agent and seed, then its tables and figures.
    Study(cli::study::StudyArgs),
    /// Measure gradient updates, environment steps and episodes per second.
    Bench(cli::bench::BenchArgs),
    /// The best path an optimiser finds for one scene under the reward (an upper anchor).
    Optimise(cli::optimise::OptimiseArgs),
    /// The console: live training, runs on disk, evaluation, probing (the default).
    Tui(cli::tui::TuiArgs),
    /// The cube-stacking task: plan a scene, check it, and with --confirm run it on the arm;
    /// `stack trials` runs section VII's trials on generated scenes.
    Stack(cli::stack::StackCommand),
    /// The cubes and the cup in a gripper-camera frame (`detect render`: a test image,
    /// `detect measure`: the detector on rendered scenes).
    Detect(cli::detect::DetectCommand),
    /// The browser view without a terminal (for a training machine reached over ssh -L).
    Serve(cli::tui::ServeArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Rollout(args)) => cli::rollout::run(args),
        Some(Command::Demos(cmd)) => cli::demos::run(cmd),
        Some(Command::Train(args)) => cli::train::train(args),
        Some(Command::Eval(args)) => cli::train::evaluate(args),
        Some(Command::Study(args)) => cli::study::run(args),
        Some(Command::Bench(args)) => cli::bench::run(args),
        Some(Command::Tui(args)) => cli::tui::run(args),
        Some(Command::Serve(args)) => cli::tui::serve(args),
        Some(Command::Stack(args)) => cli::stack::run(args),
        Some(Command::Detect(args)) => cli::detect::run(args),
        Some(Command::Optimise(args)) => cli::optimise::run(args),
        None => cli::tui::run(cli::tui::TuiArgs::launch()),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(2);
    }
}

/// What `ibcdmp` prints without a terminal: the fixed-goal case and the commands.
pub(crate) fn overview() -> Result<()> {
    let preset = Preset::shipped("paper")?;
    let scene = task::fixed_scene(&preset.task);
    emit("ibc-dmp: the multi-DoF DMP motion planner of the IBC-DMP paper\n");
    emit(&format!(
        "Fixed-goal test case (preset `{}`), f = 0:",
        preset.name
    ));
    cli::rollout::print_summary(&preset, &task::rollout(&preset, scene, |_| [0.0; 3]));
    let policy = Policy::shipped();
    emit(&format!(
        "The shipped {} policy ({} training episodes, data/policies/ibc-paper.json):",
        policy.agent.label(),
        policy.episode
    ));
    cli::rollout::print_summary(&preset, &task::rollout(&preset, scene, policy.controller()));
    emit("\nCommands (ibcdmp <command> --help for flags):");
    for (name, what) in [
        ("rollout", "roll out one episode (--zero, --actions FILE.csv or --policy FILE), --json for the trajectory"),
        ("demos", "synth | stats | build | import: the human demonstrations"),
        ("train", "train one agent: --agent ibc|demo|ddpg|ebc|qfilter --seed S --episodes N --out DIR"),
        ("eval", "evaluate a policy: 100 test-domain episodes and the fixed-goal case"),
        ("study", "the paper's study: every agent x 10 seeds, tables and figures"),
        ("bench", "gradient updates, environment steps and episodes per second"),
        ("optimise", "the best path a trajectory optimiser finds for one scene (the reward's upper anchor)"),
        ("tui", "the console (what `ibcdmp` alone opens in a terminal): train, runs, eval, probe"),
        ("stack", "the cube-stacking task: --generate SEED or --scene FILE, checked; --confirm runs it on the arm (--arm sim, or kortex://HOST for a Gen3); stack trials: section VII's trials, Figs. 9 and 10"),
        ("detect", "the cubes and the cup in a camera frame: IMAGE --pose X,Y,Z,RX,RY,RZ; detect render | measure"),
        ("serve", "the browser 3-D view without a terminal, http://127.0.0.1:8765/ (--train to train too)"),
    ] {
        emit(&format!("  {name:<8} {what}"));
    }
    Ok(())
}
