//! Issue 36's DAgger round on refined paths: the stacking policy plans N
//! generated scenes (seeds SEED.., none of the trials' validation 7000-7049 or
//! test 5000-5199 scenes); every trajectory the checks refuse is refined from
//! the policy's own forces, and the refined path (which passes every check) is
//! replayed in its canonical frame as demonstration transitions. They are
//! written, after the preset's default demonstrations, as a 25-column CSV for
//! `ibcdmp train --demos`.
//!
//! cargo run --release --example stack_dagger -- RUN_DIR|POLICY.json N SEED OUT.csv

use ibc_dmp::geom::scene::StackScene;
use ibc_dmp::rl::demo;
use ibc_dmp::rl::policy::Policy;
use ibc_dmp::rl::task;
use ibc_dmp::stack::{self, trials, Settings};
use std::path::Path;

fn main() {
    if let Err(e) = run() {
        eprintln!("stack_dagger: {e}");
        std::process::exit(2);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [run, n, seed, out] = args.as_slice() else {
        return Err("usage: stack_dagger RUN_DIR|POLICY.json N SEED OUT.csv".into());
    };
    let count = |name: &str, v: &str| {
        v.parse::<u64>()
            .map_err(|e| format!("{name} {v:?}: {e}; expected a whole number"))
    };
    let (n, seed) = (count("N", n)?, count("SEED", seed)?);
    let run = Path::new(run);
    let file = if run.is_dir() {
        run.join("policy.json")
    } else {
        run.into()
    };
    let policy = Policy::load(&file)?;
    let preset = &policy.preset;
    let mut transitions = demo::default_transitions(preset)?;
    let defaults = transitions.len();
    let mut refined = 0;
    for scene_seed in seed..seed + n {
        let scene = StackScene::generate(scene_seed, trials::NOISE);
        // Planned, checked and refined as the stacking task plans it.
        let checked = stack::prepare(&scene, &policy, &Settings::default());
        for t in &checked.plan.trajectories {
            let Some(forces) = t.refined.as_ref().map(|r| &r.forces) else {
                continue;
            };
            let mut k = 0;
            let episode = task::rollout(preset, t.canonical(preset), |_| {
                k += 1;
                forces[k - 1]
            });
            transitions.extend(demo::transitions(preset, &episode));
            refined += 1;
        }
    }
    demo::write_transitions_csv(Path::new(out), &transitions)?;
    println!(
        "{n} scenes from seed {seed}: {refined} refused trajectories refined and added \
         ({} transitions after the preset's {defaults}) to {out}",
        transitions.len() - defaults
    );
    Ok(())
}
