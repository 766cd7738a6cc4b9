//! How well can an actor clone the optimiser's demonstrations with no RL at all,
//! and does DAgger help? Fits a fresh actor of the given hidden sizes to the
//! preset's demo buffer by squared error (Adam, minibatches of 256), evaluates it
//! like any policy (collisions and path shape on 100 test scenes, seed 1), then
//! for each of ROUNDS rounds of DAgger: rolls the actor out on the demonstration
//! scenes, asks the optimiser for the best rest of each path from where the actor
//! got to at a few steps (`optimise::optimise_after`), adds those paths to the
//! demonstrations, fits on, and evaluates again. ROUNDS = 0 is pure cloning.
//!
//!   cargo run --release --example clone_fit -- PRESET.toml HIDDEN STEPS ROUNDS ITERATIONS [DEMOS.bin]
//!   e.g. presets/robot.toml 64,128,64 40000 3 40 /tmp/robot-demos.bin
//!
//! STEPS minibatches of 256 per fit; ITERATIONS of the optimiser (population 64,
//! 8 elites) for each relabelled path.
//!
//! DEMOS.bin caches the demo buffer (built and written when it does not exist).

use ibc_dmp::agent::AgentKind;
use ibc_dmp::config::Preset;
use ibc_dmp::demo;
use ibc_dmp::eval;
use ibc_dmp::nn::{Adam, Mlp, Output};
use ibc_dmp::optimise::{optimise_after, OptimiseConfig};
use ibc_dmp::policy::Policy;
use ibc_dmp::task::{Episode, Transition, ACT_DIM, OBS_DIM};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// The steps of a rollout from which the optimiser is asked for the rest.
const RELABEL_AT: [usize; 5] = [10, 25, 40, 60, 85];

fn fit(actor: &mut Mlp, opt: &mut Adam, demos: &[Transition], steps: usize, rng: &mut ChaCha8Rng) {
    let batch = 256;
    let mut ws = actor.workspace(batch);
    let (mut input, mut target, mut d_out) = (Vec::new(), Vec::new(), Vec::new());
    let mut grads = actor.zero_grads();
    let mut running = 0.0;
    for _ in 0..steps {
        input.clear();
        target.clear();
        for _ in 0..batch {
            let t = &demos[rng.gen_range(0..demos.len())];
            input.extend(t.obs);
            target.extend(t.action);
        }
        let out = actor.forward(&input, batch, &mut ws);
        d_out.clear();
        let mut loss = 0.0;
        for (o, a) in out.iter().zip(&target) {
            loss += ((o - a) * (o - a)) as f64;
            d_out.push(2.0 * (o - a) / batch as f32);
        }
        running = 0.99 * running + 0.01 * loss / batch as f64;
        grads.iter_mut().for_each(|g| *g = 0.0);
        actor.backward(&d_out, &mut ws, &mut grads);
        opt.step(actor.params_mut(), &grads);
    }
    println!(
        "  cloning loss {running:.3} per sample (squared N, 3 axes), {} demo transitions",
        demos.len()
    );
}

fn report(label: &str, actor: &Mlp, preset: &Preset) {
    let policy = Policy::new(AgentKind::Ebc, preset, 0, actor.clone());
    let r = eval::evaluate(&policy, preset, 100, 1).expect("scenes");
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

/// The optimiser's best rest of each rollout from the steps of `RELABEL_AT`, as
/// transitions from the state the rollout reached, on all cores.
fn relabel(preset: &Preset, rollouts: &[Episode], iterations: usize) -> Vec<Transition> {
    let cfg = OptimiseConfig {
        population: 64,
        elites: 8,
        iterations,
        ..OptimiseConfig::default()
    };
    let jobs: Vec<(&Episode, usize)> = rollouts
        .iter()
        .flat_map(|e| {
            RELABEL_AT
                .iter()
                .filter(|&&t| t < e.steps())
                .map(move |&t| (e, t))
        })
        .collect();
    let cfg = &cfg;
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get());
    let per = jobs.len().div_ceil(workers).max(1);
    std::thread::scope(|s| {
        let handles: Vec<_> = jobs
            .chunks(per)
            .map(|chunk| {
                s.spawn(move || {
                    chunk
                        .iter()
                        .flat_map(|&(e, t)| {
                            let best = optimise_after(preset, e.scene, &e.actions[..t], cfg);
                            demo::transitions(preset, &best.episode).split_off(t)
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a worker"))
            .collect()
    })
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let preset = Preset::load(Path::new(&args[1])).expect("a preset");
    let hidden: Vec<usize> = args[2]
        .split(',')
        .map(|v| v.parse().expect("sizes"))
        .collect();
    let steps: usize = args[3].parse().expect("steps");
    let rounds: usize = args[4].parse().expect("rounds");
    let iterations: usize = args[5].parse().expect("iterations");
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
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut sizes = vec![OBS_DIM];
    sizes.extend(&hidden);
    sizes.push(ACT_DIM);
    let limit = preset.dmp.action_limit as f32;
    let mut actor = Mlp::new(&sizes, Output::TanhScaled(limit), &mut rng).expect("an actor");
    let mut opt = Adam::new(actor.num_params(), 1e-3);
    fit(&mut actor, &mut opt, &demos, steps, &mut rng);
    report(
        &format!("hidden {hidden:?}, {steps} steps, cloned"),
        &actor,
        &preset,
    );
    for round in 1..=rounds {
        let policy = Policy::new(AgentKind::Ebc, &preset, 0, actor.clone());
        let rollouts = policy.rollout_many(&scenes);
        let hit = rollouts.iter().filter(|e| e.collided).count();
        demos.extend(relabel(&preset, &rollouts, iterations));
        println!(
            "DAgger round {round}: {hit} of {} demonstration scenes collided; relabelled",
            scenes.len()
        );
        fit(&mut actor, &mut opt, &demos, steps, &mut rng);
        report(&format!("  after round {round}"), &actor, &preset);
    }
}
