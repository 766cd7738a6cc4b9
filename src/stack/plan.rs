//! Algorithm 2: the six DMP trajectories of the stacking task, each planned by
//! the policy in its own canonical frame and mapped back to the robot's base
//! frame, with the gripper's yaw along it.

use super::distance;
use super::scene::{Colour, StackScene, COLOURS};
use crate::rl::config::Preset;
use crate::rl::policy::Policy;
use crate::rl::task::{self, Scene};
use serde::{Deserialize, Serialize};

/// Section VII-A: the gripper starts here.
pub const HOME: [f64; 3] = [0.356, 0.106, 0.277];
/// Via points are this far above each cube's top (section VII-A).
pub const VIA_HEIGHT: f64 = 0.05;

/// A rigid map from the base frame into the policy's canonical frame: a
/// rotation about z and a translation, taking a trajectory's start to the
/// preset's start and its goal's direction onto the training domain's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Rotation angle about z (rad), base to canonical.
    pub angle: f64,
    /// The trajectory's start in the base frame.
    pub from: [f64; 3],
    /// The preset's start, where `from` lands.
    pub start: [f64; 3],
}

impl Frame {
    /// The frame for a trajectory from `from` to `to` under `preset`.
    pub fn new(preset: &Preset, from: [f64; 3], to: [f64; 3]) -> Frame {
        let start = preset.task.start;
        let c = preset.task.train.goal_centre;
        let trained = (c[1] - start[1]).atan2(c[0] - start[0]);
        let heading = (to[1] - from[1]).atan2(to[0] - from[0]);
        Frame {
            angle: trained - heading,
            from,
            start,
        }
    }

    pub fn to_canonical(&self, p: [f64; 3]) -> [f64; 3] {
        let (s, c) = self.angle.sin_cos();
        let d = [
            p[0] - self.from[0],
            p[1] - self.from[1],
            p[2] - self.from[2],
        ];
        [
            self.start[0] + c * d[0] - s * d[1],
            self.start[1] + s * d[0] + c * d[1],
            self.start[2] + d[2],
        ]
    }

    pub fn to_base(&self, q: [f64; 3]) -> [f64; 3] {
        let (s, c) = self.angle.sin_cos();
        let d = [
            q[0] - self.start[0],
            q[1] - self.start[1],
            q[2] - self.start[2],
        ];
        [
            self.from[0] + c * d[0] + s * d[1],
            self.from[1] - s * d[0] + c * d[1],
            self.from[2] + d[2],
        ]
    }

    /// Velocities and other directions rotate only.
    pub fn vector_to_base(&self, v: [f64; 3]) -> [f64; 3] {
        let (s, c) = self.angle.sin_cos();
        [c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]]
    }
}

/// One of the six trajectories.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// "HOME -> via red", "via red -> stack red", ...
    pub label: String,
    pub cube: Colour,
    /// True for the move onto the column (the cube is released after it).
    pub to_stack: bool,
    pub from: [f64; 3],
    pub to: [f64; 3],
    /// The policy's x_b in the base frame: the cup's top, raised as the
    /// planning preset's `task.cup` says.
    pub obstacle: [f64; 3],
    pub frame: Frame,
    /// Sampled every `dt` of the DMP, in the base frame.
    pub positions: Vec<[f64; 3]>,
    pub velocities: Vec<[f64; 3]>,
    /// The gripper's yaw at each sample (pointing down throughout).
    pub yaw: Vec<f64>,
    pub dt: f64,
    /// The DMP's own L-AR, final error and collision flag in the canonical frame.
    pub l_ar: f64,
    pub final_error: f64,
    /// Where the goal or the cup maps outside the domain the policy was trained on.
    pub outside_training: Vec<String>,
    /// Set when the refinement replaced the policy's own path (`refine`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refined: Option<super::refine::Refined>,
}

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
    let frame = Frame::new(preset, from, to);
    let mut t = Trajectory {
        label,
        cube,
        to_stack,
        from,
        to,
        obstacle,
        frame,
        positions: Vec::new(),
        velocities: Vec::new(),
        yaw: vec![yaw_from, yaw_to],
        dt: preset.dmp.dt,
        l_ar: 0.0,
        final_error: 0.0,
        outside_training: Vec::new(),
        refined: None,
    };
    let scene = t.canonical(preset);
    t.outside_training = outside_training(preset, &scene);
    t.along(&task::rollout(preset, scene, policy.controller()))
}

/// The arm rests once the path has settled: samples after the last one farther
/// than this from the DMP's end are not sent (m).
pub const SETTLED: f64 = 0.0005;

impl Trajectory {
    /// The move's scene in the frame of `preset` (the planning policy's).
    pub fn canonical(&self, preset: &Preset) -> Scene {
        Scene {
            start: preset.task.start,
            goal: self.frame.to_canonical(self.to),
            obstacle: self.frame.to_canonical(self.obstacle),
        }
    }

    /// The same move along another episode of its canonical scene: mapped
    /// back, cut where it has settled, the yaw turned evenly from its first
    /// value to its last over it.
    pub fn along(&self, episode: &task::Episode) -> Trajectory {
        let end = episode
            .positions
            .last()
            .copied()
            .unwrap_or(self.frame.start);
        let settled = episode
            .positions
            .iter()
            .rposition(|p| distance(*p, end) > SETTLED)
            .map_or(episode.positions.len().min(2), |k| {
                (k + 2).min(episode.positions.len())
            });
        let positions: Vec<[f64; 3]> = episode.positions[..settled]
            .iter()
            .map(|&q| self.frame.to_base(q))
            .collect();
        let n = positions.len().max(2) - 1;
        let (yaw_from, yaw_to) = (self.yaw[0], *self.yaw.last().unwrap_or(&self.yaw[0]));
        Trajectory {
            yaw: (0..positions.len())
                .map(|k| yaw_from + (yaw_to - yaw_from) * k as f64 / n as f64)
                .collect(),
            final_error: positions
                .last()
                .map_or(f64::INFINITY, |&p| distance(p, self.to)),
            velocities: episode.velocities[..settled]
                .iter()
                .map(|&v| self.frame.vector_to_base(v))
                .collect(),
            positions,
            l_ar: episode.l_ar,
            refined: None,
            ..self.clone()
        }
    }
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
        crate::stack::scene::example().validated("test").unwrap()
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
