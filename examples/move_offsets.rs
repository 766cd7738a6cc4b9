//! The moves Algorithm 2 asks a planner for, measured on generated scenes (the
//! stacking preset's domains come from this, issue 20). For each of the six
//! move kinds, in the move's own frame (its heading along +x, its start at the
//! origin): the horizontal length, the height change, and where the cup's top
//! lies from the move's midpoint (along and across the heading, and its height
//! above the start). Quantiles over the scenes.
//!
//!   cargo run --release --example move_offsets -- [SCENES] [SEED]

use ibc_dmp::geom::scene::StackScene;
use ibc_dmp::rl::policy::Policy;
use ibc_dmp::stack::{plan, trials::NOISE, RELEASE_HEIGHT};

fn quantiles(mut v: Vec<f64>) -> String {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    format!(
        "{:+.3} {:+.3} {:+.3} {:+.3} {:+.3}",
        q(0.0),
        q(0.05),
        q(0.5),
        q(0.95),
        q(1.0)
    )
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: u64 = args.get(1).map_or(2000, |a| a.parse().expect("a count"));
    let seed: u64 = args.get(2).map_or(0, |a| a.parse().expect("a seed"));
    let policy = Policy::shipped();
    let stack = ibc_dmp::rl::config::Preset::shipped("stack").expect("the stack preset is shipped");
    // [kind][measure] -> values
    let mut m: Vec<[Vec<f64>; 6]> = (0..6).map(|_| Default::default()).collect();
    let mut labels = vec![String::new(); 6];
    for i in 0..n {
        let scene = StackScene::generate(seed + i, NOISE);
        let p = plan::plan(&scene, &policy, RELEASE_HEIGHT);
        for (k, t) in p.trajectories.iter().enumerate() {
            labels[k] = t
                .label
                .replace("red", "1st")
                .replace("orange", "2nd")
                .replace("blue", "3rd");
            let (dx, dy) = (t.to[0] - t.from[0], t.to[1] - t.from[1]);
            let len = dx.hypot(dy);
            let (ux, uy) = if len > 1e-9 {
                (dx / len, dy / len)
            } else {
                (1.0, 0.0)
            };
            let (cx, cy) = (t.obstacle[0] - t.from[0], t.obstacle[1] - t.from[1]);
            let along = cx * ux + cy * uy;
            let across = -cx * uy + cy * ux;
            let v = &mut m[k];
            v[0].push(len);
            v[1].push(t.to[2] - t.from[2]);
            v[2].push(
                (t.to[0] - t.from[0])
                    .hypot(t.to[1] - t.from[1])
                    .hypot(t.to[2] - t.from[2]),
            );
            v[3].push(along - len / 2.0);
            v[4].push(across);
            // The obstacle's top as the stacking preset shows the cup (task.cup).
            let carried = t.to_stack.then(|| scene.cube(t.cube).edge);
            v[5].push(stack.task.cup.top(scene.cup.top(), carried)[2] - t.from[2]);
        }
    }
    println!("{n} scenes from seed {seed}; min p5 median p95 max (m)");
    let names = [
        "horizontal length",
        "height change",
        "3-D length",
        "cup along, from the midpoint",
        "cup across",
        "obstacle top above the start",
    ];
    for (k, label) in labels.iter().enumerate() {
        println!("{label}");
        for (j, name) in names.iter().enumerate() {
            println!("  {name:<30} {}", quantiles(m[k][j].clone()));
        }
    }
    println!("all moves");
    for (j, name) in names.iter().enumerate() {
        let all: Vec<f64> = m.iter().flat_map(|v| v[j].iter().copied()).collect();
        println!("  {name:<30} {}", quantiles(all));
    }
}
