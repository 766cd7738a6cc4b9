//! The measurements behind docs/deviations.md:
//! `cargo run --release --example deviations`.

use ibc_dmp::rl::config::{Formulation, GainNorm, Preset};
use ibc_dmp::rl::dmp::Vec3;
use ibc_dmp::rl::task::{self, Scene};
use ibc_dmp::util::stats::mean_std;
use rand::{Rng, SeedableRng};

/// Largest distance from the start-goal line under the maximal sideways force.
fn sideways_reach(preset: &Preset, scene: Scene) -> f64 {
    let (start, goal) = (Vec3::from(scene.start), Vec3::from(scene.goal));
    let line = (goal - start).normalize();
    let side = line.cross(&Vec3::z());
    let side = side / side.amax() * preset.dmp.action_limit;
    let ep = task::rollout(preset, scene, |_| [side[0], side[1], side[2]]);
    ep.positions
        .iter()
        .map(|x| {
            let r = Vec3::from(*x) - start;
            (r - line * r.dot(&line)).norm()
        })
        .fold(0.0, f64::max)
}

fn main() {
    let paper = Preset::shipped("paper").unwrap();
    let code = Preset::shipped("reference-code").unwrap();
    let fixed = task::fixed_scene(&paper.task);

    println!("D1. Sideways reach under |f| = 5 perpendicular to the start-goal line (fixed-goal scene), obstacle radius 0.035 m:");
    for form in [Formulation::Paper, Formulation::Reference] {
        for norm in [GainNorm::L2, GainNorm::Linf] {
            let mut p = paper.clone();
            p.dmp.formulation = form;
            p.dmp.gain_norm = norm;
            println!(
                "    {form:?} formulation, {norm:?} gain: {:.4} m",
                sideways_reach(&p, fixed)
            );
        }
    }

    println!("\nD2. f = 0 on the fixed-goal scene:");
    for p in [&paper, &code] {
        let ep = task::rollout(p, fixed, |_| [0.0; 3]);
        println!(
            "    preset {:<15} L-AR {:.4}, steps {}, final error {:.4} m, collided {}",
            p.name,
            ep.l_ar,
            ep.steps(),
            ep.final_error,
            ep.collided
        );
    }

    println!("\nD3. Baseline L-AR over 1000 training-domain scenes (the paper reports ~ -8), mean (std):");
    for p in [&paper, &code] {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let (mut zero, mut random, mut collided) = (vec![], vec![], 0);
        for _ in 0..1000 {
            let scene = task::sample_scene(&p.task, &p.task.train, &mut rng)
                .expect("the shipped presets accept their goals");
            let ep = task::rollout(p, scene, |_| [0.0; 3]);
            collided += ep.collided as usize;
            zero.push(ep.l_ar);
            let ep = task::rollout(p, scene, |_| {
                std::array::from_fn(|_| rng.gen_range(-5.0..5.0))
            });
            random.push(ep.l_ar);
        }
        let (zm, zs) = mean_std(&zero);
        let (rm, rs) = mean_std(&random);
        println!(
            "    preset {:<15} f = 0: {zm:.3} ({zs:.3}), {:.1} % collide;  uniform random f: {rm:.3} ({rs:.3})",
            p.name,
            collided as f64 / 10.0
        );
    }

    println!("\nD8. Test scenes whose goal lies inside the cylinder, or inside its penalty band (100,000 scenes, paper preset):");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let (r_b, band) = (paper.task.obstacle_radius, paper.reward.obstacle_eps0);
    let (mut inside, mut in_band) = (0usize, 0usize);
    let n = 100_000;
    for _ in 0..n {
        let s = task::sample_scene(&paper.task, &paper.task.test, &mut rng)
            .expect("the paper preset samples");
        let d = (s.goal[0] - s.obstacle[0]).hypot(s.goal[1] - s.obstacle[1]);
        let below_top = s.goal[2] <= s.obstacle[2];
        inside += (below_top && d <= r_b) as usize;
        in_band += (below_top && d <= r_b + band) as usize;
    }
    println!(
        "    goal inside the cylinder: {:.2} %; within r_b + eps0 = {:.3} m of its axis, below its top: {:.2} %",
        100.0 * inside as f64 / n as f64,
        r_b + band,
        100.0 * in_band as f64 / n as f64
    );
}
