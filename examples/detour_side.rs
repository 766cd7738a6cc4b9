//! On which side of the obstacle do the optimiser's paths pass? Per-scene optima
//! that pick sides at random are a poor set of demonstrations: a policy that
//! clones them averages the two detours into one through the obstacle. The share
//! of test scenes (the optimiser demo source's draw) whose best path passes on
//! the side away from the obstacle's centre.
//!
//!   cargo run --release --example detour_side [PRESET.toml] [SCENES]

use ibc_dmp::rl::config::Preset;
use ibc_dmp::rl::optimise::{optimise, OptimiseConfig};
use ibc_dmp::rl::task::{sample_scene, Episode};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// +1 when the path passes the obstacle on the left of the start-goal line, -1 on
/// the right (at its point nearest the obstacle's axis); and the side away from it.
fn sides(e: &Episode) -> (f64, f64) {
    let s = &e.scene;
    let (dx, dy) = (s.goal[0] - s.start[0], s.goal[1] - s.start[1]);
    let normal = [-dy, dx];
    let across =
        |p: [f64; 3]| normal[0] * (p[0] - s.obstacle[0]) + normal[1] * (p[1] - s.obstacle[1]);
    let near = e
        .positions
        .iter()
        .min_by(|a, b| {
            let d = |p: &[f64; 3]| (p[0] - s.obstacle[0]).hypot(p[1] - s.obstacle[1]);
            d(a).total_cmp(&d(b))
        })
        .expect("a path");
    let offset =
        normal[0] * (s.obstacle[0] - s.start[0]) + normal[1] * (s.obstacle[1] - s.start[1]);
    (
        across(*near).signum(),
        if offset > 0.0 { -1.0 } else { 1.0 },
    )
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let preset = match args.get(1) {
        Some(p) => Preset::load(std::path::Path::new(p)).expect("a preset"),
        None => Preset::shipped("paper").expect("the paper preset"),
    };
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(40);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    rng.set_stream(13);
    let (mut away, mut l_ar, mut hits) = (0, 0.0, 0);
    for _ in 0..n {
        let scene = sample_scene(&preset.task, &preset.task.test, &mut rng).expect("a scene");
        let e = optimise(&preset, scene, &OptimiseConfig::default()).episode;
        let (passed, wanted) = sides(&e);
        away += usize::from(passed == wanted);
        l_ar += e.l_ar / n as f64;
        hits += usize::from(e.collided);
    }
    println!(
        "{away} of {n} optimised paths pass on the side away from the obstacle's centre \
         (mean L-AR {l_ar:.3}, {hits} collide)"
    );
}
