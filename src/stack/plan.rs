//! Algorithm 2: the six DMP trajectories of the stacking task, each planned by
//! the policy in its own canonical frame and mapped back to the robot's base
//! frame, with the gripper's yaw along it.

use super::trajectory::{Frame, Trajectory};
use crate::geom::scene::{Colour, StackScene, COLOURS};
use crate::rl::config::Preset;
use crate::rl::policy::Policy;
use crate::rl::task::{self, Scene};
use serde::{Deserialize, Serialize};

/// Section VII-A: the gripper starts here.
pub const HOME: [f64; 3] = [0.356, 0.106, 0.277];
/// Via points are this far above each cube's top (section VII-A).
pub const VIA_HEIGHT: f64 = 0.05;

/// The whole plan: six trajectories, in Algorithm 2's order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub trajectories: Vec<Trajectory>,
    /// Where each cube's top is when stacked (G_red, G_org, G_blu).
    pub stack: Vec<[f64; 3]>,
}

/// Where the gripper lets each cube go: the centre of its top face once
/// stacked (GOAL raised by the edges of the cubes below it and its own), plus
/// `release` (the cube drops that far).
pub fn stack_positions(scene: &StackScene, release: f64) -> Vec<[f64; 3]> {
    let mut height = scene.goal[2];
    COLOURS
        .iter()
        .map(|&c| {
            height += scene.cube(c).edge;
            [scene.goal[0], scene.goal[1], height + release]
        })
        .collect()
}

/// Algorithm 2 for a scene: line 1 starts at HOME, line 2 takes the cup as
/// x_b; for each cube in turn (line 3), line 4-8 plan and follow HOME (or the
/// last stacking position) to the via point above it, line 9 grasps (the
/// vertical move from the via point to the cube, not a DMP trajectory), lines
/// 10-11 plan and follow to its stacking position, line 12 releases.
pub fn plan(scene: &StackScene, policy: &Policy, release: f64) -> Plan {
    let preset = &policy.preset;
    // Line 2: the cup is x_b, as high as the preset shows it (task.cup).
    let rim = scene.cup.top();
    let cup = &preset.task.cup;
    let stack = stack_positions(scene, release);
    let mut trajectories = Vec::with_capacity(6);
    let mut at = HOME; // line 1
    let mut yaw_at = 0.0;
    for (i, &colour) in COLOURS.iter().enumerate() {
        let cube = scene.cube(colour);
        let via = [cube.top[0], cube.top[1], cube.top[2] + VIA_HEIGHT];
        // Lines 4-8: to the via point, where the gripper has the cube's yaw.
        let to_via = trajectory(
            preset,
            policy,
            format!("{} -> via {}", place(i, at == HOME), colour.name()),
            colour,
            false,
            (at, via),
            cup.top(rim, None),
            (yaw_at, cube.yaw),
        );
        // Lines 10-11: to the stacking position; the column's yaw is 0.
        let to_stack = trajectory(
            preset,
            policy,
            format!("via {} -> stack {}", colour.name(), colour.name()),
            colour,
            true,
            (via, stack[i]),
            cup.top(rim, Some(cube.edge)),
            (cube.yaw, 0.0),
        );
        at = stack[i];
        yaw_at = 0.0;
        trajectories.push(to_via);
        trajectories.push(to_stack);
    }
    Plan {
        trajectories,
        stack,
    }
}

fn place(i: usize, home: bool) -> String {
    if home {
        "HOME".into()
    } else {
        format!("stack {}", COLOURS[i - 1].name())
    }
}

/// Lines 5-8 for one pair of points: the policy's DMP in the canonical frame, mapped back.
#[allow(clippy::too_many_arguments)]
fn trajectory(
    preset: &Preset,
    policy: &Policy,
    label: String,
    cube: Colour,
    to_stack: bool,
    (from, to): ([f64; 3], [f64; 3]),
    obstacle: [f64; 3],
    (yaw_from, yaw_to): (f64, f64),
) -> Trajectory {
    let t = Trajectory {
        label,
        cube,
        to_stack,
        from,
        to,
        obstacle,
        frame: Frame::new(preset, from, to),
        positions: Vec::new(),
        velocities: Vec::new(),
        yaw: vec![yaw_from, yaw_to],
        dt: preset.dmp.dt,
        l_ar: 0.0,
        final_error: 0.0,
        outside_training: Vec::new(),
        view: None,
        refined: None,
    };
    in_view(&t, policy, t.frame)
}

/// The move of `t` planned by the policy in `frame` (one of its views).
pub fn in_view(t: &Trajectory, policy: &Policy, frame: Frame) -> Trajectory {
    let preset = &policy.preset;
    let mut t = Trajectory { frame, ..t.clone() };
    let scene = t.canonical(preset);
    t.outside_training = outside_training(preset, &scene);
    t.along(&task::rollout(preset, scene, policy.controller()))
}

/// The turned views aim at a point this far to the side of the goal (m): the
/// edge of the stacking preset's goal band (+-0.02 m), and twice that (D20).
pub const VIEW_OFFSETS: [f64; 3] = [0.02, 0.04, 0.06];

/// The other views of a move, in the order the planner tries them when the
/// checks refuse its own (D20), each with its description: its mirror image
/// about the heading, then turned either way by atan(offset / length) for each
/// of `VIEW_OFFSETS`, unmirrored and mirrored. Each is the same move; only how
/// the policy sees it differs.
pub fn views(preset: &Preset, t: &Trajectory) -> Vec<(Frame, String)> {
    let length = ((t.to[0] - t.from[0]).powi(2) + (t.to[1] - t.from[1]).powi(2)).sqrt();
    let mut turns = vec![(0.0, true)];
    for offset in VIEW_OFFSETS {
        let turn = offset.atan2(length);
        turns.extend([(turn, false), (-turn, false), (turn, true), (-turn, true)]);
    }
    let n = turns.len();
    turns
        .into_iter()
        .enumerate()
        .map(|(k, (by, mirror))| {
            let how = match (by == 0.0, mirror) {
                (true, _) => "mirrored".to_string(),
                (false, false) => format!("turned {:+.1}°", by.to_degrees()),
                (false, true) => format!("mirrored, turned {:+.1}°", by.to_degrees()),
            };
            let frame = Frame::view(preset, t.from, t.to, by, mirror);
            (frame, format!("view {} of {n}: {how}", k + 1))
        })
        .collect()
}

/// What of a canonical scene lies outside the preset's training domain.
fn outside_training(preset: &Preset, scene: &Scene) -> Vec<String> {
    let d = &preset.task.train;
    let mut out = Vec::new();
    let axes = ["x", "y", "z"];
    for (k, axis) in axes.iter().enumerate() {
        let (lo, hi) = (
            d.goal_centre[k] - d.goal_half_range[k],
            d.goal_centre[k] + d.goal_half_range[k],
        );
        if !(lo..=hi).contains(&scene.goal[k]) {
            out.push(format!(
                "goal {axis} {:.3} m in the policy's frame, trained on {lo:.3} to {hi:.3}",
                scene.goal[k]
            ));
        }
    }
    // The obstacle was trained around the start-goal midpoint, its top near obstacle_top.
    let mid = [
        (scene.start[0] + scene.goal[0]) / 2.0,
        (scene.start[1] + scene.goal[1]) / 2.0,
        d.obstacle_top,
    ];
    for k in 0..3 {
        let off = scene.obstacle[k] - mid[k];
        if off.abs() > d.obstacle_half_range[k] + 1e-12 {
            out.push(format!(
                "cup {} {:+.3} m from where training put the obstacle (within {:.3})",
                axes[k], off, d.obstacle_half_range[k]
            ));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn scene() -> StackScene {
        crate::geom::scene::example().validated("test").unwrap()
    }

    #[test]
    fn the_frame_maps_start_and_goal_and_back() {
        let preset = Preset::shipped("paper").unwrap();
        let (from, to) = ([0.356, 0.106, 0.277], [0.5, -0.2, 0.107]);
        let f = Frame::new(&preset, from, to);
        let s = f.to_canonical(from);
        for (got, want) in s.iter().zip(preset.task.start) {
            assert!((got - want).abs() < 1e-12);
        }
        // The goal lies in the training domain's direction, at the same distance.
        let g = f.to_canonical(to);
        let c = preset.task.train.goal_centre;
        let cross = (g[0] - s[0]) * (c[1] - s[1]) - (g[1] - s[1]) * (c[0] - s[0]);
        assert!(cross.abs() < 1e-12 && g[0] > s[0]);
        let dist =
            |a: [f64; 3], b: [f64; 3]| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
        assert!((dist(g, s) - dist(to, from)).abs() < 1e-12);
        for p in [[0.1, 0.2, 0.3], to, [-1.0, 2.0, 0.0]] {
            let back = f.to_base(f.to_canonical(p));
            assert!(dist(back, p) < 1e-12, "{p:?} -> {back:?}");
        }
        let v = f.vector_to_base([1.0, 0.0, 0.5]);
        assert!((v[0].hypot(v[1]) - 1.0).abs() < 1e-12 && v[2] == 0.5);
    }

    #[test]
    fn each_view_is_a_rigid_map_that_keeps_the_move_and_puts_its_goal_where_it_says() {
        let preset = Preset::shipped("stack").unwrap();
        let (from, to) = ([0.356, 0.106, 0.277], [0.5, -0.2, 0.107]);
        let own = Frame::new(&preset, from, to);
        let t = Trajectory {
            from,
            to,
            frame: own,
            ..plan(&scene(), &Policy::shipped(), 0.0).trajectories[0].clone()
        };
        let views = views(&preset, &t);
        assert_eq!(views.len(), crate::stack::VIEWS);
        let dist =
            |a: [f64; 3], b: [f64; 3]| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
        let (start, own_goal) = (own.to_canonical(from), own.to_canonical(to));
        let mut sides = Vec::new();
        for (k, (f, said)) in views.iter().enumerate() {
            assert!(
                said.starts_with(&format!("view {} of {}: ", k + 1, views.len())),
                "{said}"
            );
            assert!(dist(f.to_canonical(from), start) < 1e-12, "{said}");
            let g = f.to_canonical(to);
            // The same distance and height, to the side the description says.
            assert!(
                (dist(g, start) - dist(own_goal, start)).abs() < 1e-12,
                "{said}"
            );
            assert!((g[2] - own_goal[2]).abs() < 1e-12, "{said}");
            let side = g[1] - start[1];
            let length = (to[0] - from[0]).hypot(to[1] - from[1]);
            let aimed = |o: &f64| length * o.atan2(length).sin();
            let offset = VIEW_OFFSETS
                .iter()
                .find(|o| (side.abs() - aimed(o)).abs() < 1e-9);
            assert!(
                offset.is_some() || (k == 0 && side.abs() < 1e-12),
                "{said}: {side}"
            );
            assert_eq!(said.contains("mirrored"), f.mirror.is_some(), "{said}");
            sides.push((f.mirror.is_some(), (side * 1e6).round() as i64));
            for p in [[0.1, 0.2, 0.3], to, [-1.0, 2.0, 0.0]] {
                let back = f.to_base(f.to_canonical(p));
                assert!(dist(back, p) < 1e-12, "{said}: {p:?} -> {back:?}");
            }
            // Directions map as points do: a mirror keeps lengths and turns sides.
            let (p, q) = ([0.3, 0.1, 0.2], [0.31, 0.12, 0.25]);
            let d = f.vector_to_base(std::array::from_fn(|i| {
                f.to_canonical(q)[i] - f.to_canonical(p)[i]
            }));
            assert!(
                dist(d, std::array::from_fn(|i| q[i] - p[i])) < 1e-12,
                "{said}"
            );
        }
        // The mirror of a point beside the move is on its other side.
        let beside = [from[0] + 0.1, from[1], from[2]];
        let (a, b) = (own.to_canonical(beside), views[0].0.to_canonical(beside));
        assert!((a[1] - start[1] + b[1] - start[1]).abs() < 1e-12 && (a[0] - b[0]).abs() < 1e-12);
        sides.sort();
        sides.dedup();
        assert_eq!(sides.len(), views.len(), "no two views alike: {sides:?}");
    }

    #[test]
    fn six_trajectories_from_home_through_each_via_point_to_the_column() {
        let policy = Policy::shipped();
        let s = scene();
        let p = plan(&s, &policy, 0.0);
        let stack = stack_positions(&s, 0.0);
        assert_eq!(
            stack,
            vec![[0.3, 0.35, 0.057], [0.3, 0.35, 0.114], [0.3, 0.35, 0.159]]
        );
        let ends: Vec<([f64; 3], [f64; 3])> =
            p.trajectories.iter().map(|t| (t.from, t.to)).collect();
        let near = |a: [f64; 3], b: [f64; 3]| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-12);
        let want = vec![
            (HOME, [0.3, -0.1, 0.107]),
            ([0.3, -0.1, 0.107], stack[0]),
            (stack[0], [0.55, -0.1, 0.107]),
            ([0.55, -0.1, 0.107], stack[1]),
            (stack[1], [0.5, 0.3, 0.095]),
            ([0.5, 0.3, 0.095], stack[2]),
        ];
        assert!(
            ends.iter()
                .zip(&want)
                .all(|(a, b)| near(a.0, b.0) && near(a.1, b.1)),
            "{ends:?}"
        );
        for t in &p.trajectories {
            let first = t.positions[0];
            assert!(
                (0..3).all(|k| (first[k] - t.from[k]).abs() < 1e-9),
                "{}",
                t.label
            );
            let last = *t.positions.last().unwrap();
            let err = (0..3)
                .map(|k| (last[k] - t.to[k]).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(
                (err - t.final_error).abs() < 1e-9,
                "{}: mapping keeps the error",
                t.label
            );
            assert_eq!(t.yaw.len(), t.positions.len());
            assert_eq!(t.obstacle, [0.4, 0.1, 0.11]);
        }
        assert_eq!(p.trajectories[0].yaw[0], 0.0);
        assert_eq!(*p.trajectories[0].yaw.last().unwrap(), 0.2);
        assert_eq!(p.trajectories[0].label, "HOME -> via red");
        assert_eq!(p.trajectories[2].label, "stack red -> via orange");
        // HOME is 0.17 m above the via point: far below the training domain's goals.
        assert!(p.trajectories[0]
            .outside_training
            .iter()
            .any(|w| w.starts_with("goal z")));
    }

    #[test]
    fn the_stacking_domain_covers_every_move_algorithm_2_asks_for() {
        let stack = Preset::shipped("stack").unwrap();
        let d = &stack.task.train;
        let policy = Policy::shipped();
        let (mut moves, mut inside) = (0, 0);
        for seed in 0..300 {
            let scene = StackScene::generate(seed, 0.002);
            for t in plan(&scene, &policy, 0.02).trajectories {
                let frame = Frame::new(&stack, t.from, t.to);
                let goal = frame.to_canonical(t.to);
                // A HOME move can be shorter than the box's 0.02 m (0.008 m the
                // least in 2,000 scenes): within 0.015 m of it, all.
                let off: Vec<f64> = (0..3)
                    .map(|k| (goal[k] - d.goal_centre[k]).abs() - d.goal_half_range[k])
                    .collect();
                assert!(
                    off.iter().all(|&o| o <= 0.015),
                    "{seed} {}: goal {goal:?}",
                    t.label
                );
                moves += 1;
                inside += off.iter().all(|&o| o <= 0.0) as usize;
                let s = stack.task.start;
                let dist = (0..3).map(|k| (goal[k] - s[k]).powi(2)).sum::<f64>().sqrt();
                assert!(dist >= d.min_goal_distance, "{seed} {}: {dist}", t.label);
                let carried = t.to_stack.then(|| scene.cube(t.cube).edge);
                let x_b = stack.task.cup.top(scene.cup.top(), carried);
                let top = frame.to_canonical(x_b)[2] - d.obstacle_top;
                assert!(
                    top.abs() <= d.obstacle_half_range[2] + 1e-9,
                    "{seed} {}: cup top {top}",
                    t.label
                );
            }
        }
        assert!(inside as f64 >= 0.995 * moves as f64, "{inside} of {moves}");
    }
}
