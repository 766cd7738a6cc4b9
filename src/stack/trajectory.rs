//! One trajectory of the stacking plan: where it runs from and to, the frame
//! the policy planned it in, its samples in the base frame, and the same move
//! along another episode or retimed for the arm (docs/deviations.md, D15).

use crate::geom::distance;
use crate::geom::retime::{retime, Limits};
use crate::geom::scene::Colour;
use crate::rl::config::Preset;
use crate::rl::task::{self, Scene};
use serde::{Deserialize, Serialize};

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
    /// Set for the mirror image of the move: after the rotation the canonical
    /// frame is reflected in the vertical plane through `start` at this
    /// heading (rad), the training domain's, which keeps the goal in place.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mirror: Option<f64>,
}

impl Frame {
    /// The frame for a trajectory from `from` to `to` under `preset`.
    pub fn new(preset: &Preset, from: [f64; 3], to: [f64; 3]) -> Frame {
        Frame::view(preset, from, to, 0.0, false)
    }

    /// Another view of the same move: turned by `turn` (rad) beyond the
    /// frame of `new`, and mirrored about the training heading when `mirror`.
    pub fn view(preset: &Preset, from: [f64; 3], to: [f64; 3], turn: f64, mirror: bool) -> Frame {
        let start = preset.task.start;
        let c = preset.task.train.goal_centre;
        let trained = (c[1] - start[1]).atan2(c[0] - start[0]);
        let heading = (to[1] - from[1]).atan2(to[0] - from[0]);
        Frame {
            angle: trained - heading + turn,
            from,
            start,
            mirror: mirror.then_some(trained),
        }
    }

    pub fn to_canonical(&self, p: [f64; 3]) -> [f64; 3] {
        let d = self.vector_to_canonical([
            p[0] - self.from[0],
            p[1] - self.from[1],
            p[2] - self.from[2],
        ]);
        std::array::from_fn(|i| self.start[i] + d[i])
    }

    pub fn to_base(&self, q: [f64; 3]) -> [f64; 3] {
        let d = self.vector_to_base([
            q[0] - self.start[0],
            q[1] - self.start[1],
            q[2] - self.start[2],
        ]);
        std::array::from_fn(|i| self.from[i] + d[i])
    }

    fn vector_to_canonical(&self, v: [f64; 3]) -> [f64; 3] {
        let (s, c) = self.angle.sin_cos();
        self.reflect([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])
    }

    /// Velocities and other directions rotate (and reflect) only.
    pub fn vector_to_base(&self, v: [f64; 3]) -> [f64; 3] {
        let v = self.reflect(v);
        let (s, c) = self.angle.sin_cos();
        [c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]]
    }

    /// The mirror's reflection (its own inverse), or `v` itself.
    fn reflect(&self, v: [f64; 3]) -> [f64; 3] {
        match self.mirror {
            None => v,
            Some(heading) => {
                let (s, c) = (2.0 * heading).sin_cos();
                [c * v[0] + s * v[1], s * v[0] - c * v[1], v[2]]
            }
        }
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
    /// Set when the checks refused the move as the policy saw it in its own
    /// frame and it was planned in another view (`plan::views`): which one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub view: Option<String>,
    /// Set when the refinement replaced the policy's own path (`refine`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refined: Option<Refined>,
}

/// How a refined trajectory came about: drawn beside it, said in the plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Refined {
    /// The path the policy planned, which the checks refused (base frame).
    pub policy_positions: Vec<[f64; 3]>,
    /// Why the checks refused it.
    pub policy_refusal: String,
    /// The largest distance between the two paths at the same step (m).
    pub change: f64,
    /// Rollouts the search took.
    pub rollouts: usize,
    /// The refined path's forces in its canonical frame, step by step: a
    /// demonstration of a move the checks accept (not written with the plan).
    #[serde(skip)]
    pub forces: Vec<[f64; 3]>,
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

/// `t` as the arm will run it under `retime`: its velocities by central
/// differences, its yaw turned evenly along the new samples.
pub fn retimed(t: &Trajectory, limits: &Limits) -> Trajectory {
    let positions = retime(&t.positions, t.dt, limits);
    let n = positions.len();
    let velocities = (0..n)
        .map(|k| {
            let (a, b) = (
                positions[k.saturating_sub(1)],
                positions[(k + 1).min(n - 1)],
            );
            let span = ((k + 1).min(n - 1) - k.saturating_sub(1)).max(1) as f64 * t.dt;
            std::array::from_fn(|i| (b[i] - a[i]) / span)
        })
        .collect();
    let (from, to) = (t.yaw[0], *t.yaw.last().unwrap_or(&t.yaw[0]));
    let steps = (n.max(2) - 1) as f64;
    Trajectory {
        yaw: (0..n)
            .map(|k| from + (to - from) * k as f64 / steps)
            .collect(),
        velocities,
        positions,
        ..t.clone()
    }
}
