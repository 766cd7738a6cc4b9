//! How well can an actor clone the optimiser's demonstrations with no RL at all,
//! and does DAgger help? Fits a fresh actor of the preset's shape to its demo
//! buffer (`demo::dagger::Imitator`), evaluates it like any policy (collisions and
//! path shape on 100 test scenes, seed 1), then for each of ROUNDS rounds of
//! DAgger relabels its rollouts on the demonstration scenes with the optimiser
//! (`demo::dagger::relabel`), fits on, and evaluates again. ROUNDS = 0 is pure
//! cloning. The preset's demo source must be the optimiser without DAgger rounds.
//!
//!   cargo run --release --example clone_fit -- PRESET.toml HIDDEN STEPS ROUNDS ITERATIONS [DEMOS.bin]
//!   e.g. presets/robot.toml 64,128,64 40000 3 40 /tmp/robot-demos.bin
//!
//! HIDDEN replaces the preset's actor sizes; STEPS minibatches of 256 per fit;
//! ITERATIONS of the optimiser (population 64, 8 elites) per relabelled path.
//! DEMOS.bin caches the demo buffer (built and written when it does not exist).

use ibc_dmp::rl::config::Preset;
use ibc_dmp::rl::demo::{self, dagger};
use ibc_dmp::rl::eval;
use ibc_dmp::rl::optimise::OptimiseConfig;
use std::path::Path;

fn report(label: &str, imitator: &dagger::Imitator, preset: &Preset) {
    let r = eval::evaluate(&imitator.policy(preset), preset, 100, 1).expect("scenes");
    let p = r.paths_mean.expect("paths");
    println!(
        "{label}: collisions {:.0} %, L-AR {:.3}, length ratio {:.2}, highest {:.3} m, fixed goal collides: {}",
        r.collision_rate * 100.0,
        r.l_ar_mean,
        p.length_ratio,
        p.highest_point,
        r.fixed.collided
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mut preset = Preset::load(Path::new(&args[1])).expect("a preset");
    preset.agent.actor_hidden = args[2]
        .split(',')
        .map(|v| v.parse().expect("sizes"))
        .collect();
    let steps: usize = args[3].parse().expect("steps");
    let rounds: usize = args[4].parse().expect("rounds");
    let cfg = OptimiseConfig {
        iterations: args[5].parse().expect("iterations"),
        ..dagger::relabel_config()
    };
    let mut demos = match args.get(6).map(Path::new) {
        Some(p) if p.exists() => demo::load_transitions(p).expect("a demo buffer"),
        cache => {
            let d = demo::default_transitions(&preset).expect("demonstrations");
            if let Some(p) = cache {
                demo::save_transitions(p, &d).expect("written");
            }
            d
        }
    };
    let scenes = demo::optimiser_scenes(&preset, demos.len() / preset.dmp.steps).expect("scenes");
    let mut imitator = dagger::Imitator::new(&preset, 1);
    let loss = imitator.fit(&demos, steps);
    println!(
        "  cloning loss {loss:.3} per sample (squared N, 3 axes), {} demo transitions",
        demos.len()
    );
    report(
        &format!(
            "hidden {:?}, {steps} steps, cloned",
            preset.agent.actor_hidden
        ),
        &imitator,
        &preset,
    );
    for round in 1..=rounds {
        let rollouts = imitator.policy(&preset).rollout_many(&scenes);
        let hit = rollouts.iter().filter(|e| e.collided).count();
        demos.extend(dagger::relabel(&preset, &rollouts, &cfg));
        println!(
            "DAgger round {round}: {hit} of {} demonstration scenes collided; relabelled",
            scenes.len()
        );
        let loss = imitator.fit(&demos, steps);
        println!(
            "  cloning loss {loss:.3} per sample (squared N, 3 axes), {} demo transitions",
            demos.len()
        );
        report(&format!("  after round {round}"), &imitator, &preset);
    }
}
