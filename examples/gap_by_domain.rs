//! The optimality gap of a policy on training-domain scenes (obstacle at the
//! start-goal midpoint: the goal can be inferred from the obstacle, which the
//! policy observes) against test-domain scenes (obstacle at the midpoint to the
//! domain's centre: it cannot). The policy does not observe the goal.
//!
//!   cargo run --release --example gap_by_domain [POLICY.json] [SCENES]

use ibc_dmp::rl::optimise::{optimise, OptimiseConfig};
use ibc_dmp::rl::policy::Policy;
use ibc_dmp::rl::task::{self, sample_scene};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let policy = match args.get(1) {
        Some(p) => Policy::load(std::path::Path::new(p)).expect("a policy file"),
        None => Policy::shipped(),
    };
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(12);
    let p = &policy.preset;
    for (name, domain) in [("training", &p.task.train), ("test", &p.task.test)] {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (mut gap, mut len, mut high) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let scene = sample_scene(&p.task, domain, &mut rng).expect("a scene");
            let e = task::rollout(p, scene, policy.controller());
            let best = optimise(p, scene, &OptimiseConfig::default());
            let m = ibc_dmp::rl::paths::PathMetrics::of_episode(&e, p.dmp.dt);
            gap += best.episode.l_ar - e.l_ar;
            len += m.length_ratio;
            high += m.highest_point;
        }
        let k = n as f64;
        println!(
            "{name:>8} domain, {n} scenes: optimality gap {:.3}, length ratio {:.2}, highest {:.3} m",
            gap / k,
            len / k,
            high / k
        );
    }
}
