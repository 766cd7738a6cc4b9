//! How close do a policy's test paths and the optimiser's come to the obstacle's
//! axis (horizontal distance, over the points at or below its top)? For each
//! colliding test episode: the straight line's clearance, the policy's and the
//! optimiser's on the same scene.
//!
//!   cargo run --release --example clearance -- POLICY.json SEED

use ibc_dmp::rl::eval;
use ibc_dmp::rl::policy::Policy;
use ibc_dmp::rl::task::Episode;

fn clearance(e: &Episode) -> f64 {
    let o = e.scene.obstacle;
    e.positions
        .iter()
        .filter(|p| p[2] <= o[2])
        .map(|p| (p[0] - o[0]).hypot(p[1] - o[1]))
        .fold(f64::INFINITY, f64::min)
}

fn straight(e: &Episode) -> f64 {
    let (s, g, o) = (e.scene.start, e.scene.goal, e.scene.obstacle);
    let d = [g[0] - s[0], g[1] - s[1]];
    let t = (((o[0] - s[0]) * d[0] + (o[1] - s[1]) * d[1]) / (d[0] * d[0] + d[1] * d[1]))
        .clamp(0.0, 1.0);
    (s[0] + t * d[0] - o[0]).hypot(s[1] + t * d[1] - o[1])
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let policy = Policy::load(std::path::Path::new(&args[1])).expect("a policy");
    let seed: u64 = args[2].parse().expect("a seed");
    let scenes = ibc_dmp::rl::task::test_scenes(&policy.preset, 100, seed).expect("scenes");
    let eps = policy.rollout_many(&scenes);
    let hit: Vec<_> = eps.iter().filter(|e| e.collided).cloned().collect();
    let scenes_hit: Vec<_> = hit.iter().map(|e| e.scene).collect();
    let opt = eval::optimal_episodes(&policy.preset, &scenes_hit, &|_| {});
    let near = eps.iter().filter(|e| straight(e) < 0.08).count();
    println!(
        "{} of 100 collide; {} of 100 have the straight line within 8 cm of the axis",
        hit.len(),
        near
    );
    println!("straight  policy  optimiser  (m, horizontal from the axis)");
    for (e, o) in hit.iter().zip(&opt) {
        println!(
            "{:.3}     {:.3}   {:.3}  goal z {:.3}",
            straight(e),
            clearance(e),
            clearance(o),
            e.scene.goal[2]
        );
    }
    let all_opt = eval::optimal_episodes(&policy.preset, &scenes[..30], &|_| {});
    let mut c: Vec<f64> = all_opt
        .iter()
        .filter(|e| straight(e) < 0.06)
        .map(clearance)
        .collect();
    c.sort_by(f64::total_cmp);
    println!(
        "optimiser clearances where the line passes within 6 cm: {:?}",
        c.iter()
            .map(|v| (v * 1000.0).round() / 1000.0)
            .collect::<Vec<_>>()
    );
}
