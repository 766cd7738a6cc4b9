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
use ibc_dmp::stack::{plan, refine, safety, trials, Settings};
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [run, n, seed, out] = args.as_slice() else {
        return Err("usage: stack_dagger RUN_DIR|POLICY.json N SEED OUT.csv".into());
    };
    let (n, seed): (u64, u64) = (n.parse()?, seed.parse()?);
    let run = Path::new(run);
    let policy = Policy::load(&if run.is_dir() { run.join("policy.json") } else { run.into() })?;
    let preset = &policy.preset;
    let settings = Settings::default();
    let mut transitions = demo::default_transitions(preset)?;
    let defaults = transitions.len();
    let (mut refused, mut refined) = (0, 0);
    for scene_seed in seed..seed + n {
        let scene = StackScene::generate(scene_seed, trials::NOISE);
        let planned = plan::plan(&scene, &policy, settings.release_height);
        for t in &planned.trajectories {
            let carried = t.to_stack.then(|| scene.cube(t.cube).edge);
            let verdict = safety::check(t, &scene, carried, &settings.limits);
            let Some(why) = verdict.refused else { continue };
            refused += 1;
            let canonical = t.canonical(preset);
            let own = task::rollout(preset, canonical, policy.controller());
            let cfg = &settings.refine;
            let limits = &settings.limits;
            let Ok((better, _)) =
                refine::refine(t, &why, &own.actions, preset, &scene, carried, limits, cfg)
            else {
                continue;
            };
            let forces = better.refined.map(|r| r.forces).unwrap_or_default();
            let mut k = 0;
            let episode = task::rollout(preset, canonical, |_| {
                k += 1;
                forces[k - 1]
            });
            transitions.extend(demo::transitions(preset, &episode));
            refined += 1;
        }
    }
    demo::write_transitions_csv(Path::new(out), &transitions)?;
    println!(
        "{n} scenes from seed {seed}: {refused} trajectories refused, {refined} refined and added \
         ({} transitions after the preset's {defaults}) to {out}",
        transitions.len() - defaults
    );
    Ok(())
}
