//! The motion-planning task on top of the DMP: cost terms J1..J5 (Eq. 9-11),
//! reward, termination (Eq. 12), collision, the L-AR score and the sampling domains.

use crate::rl::config::{
    limits, DeadZone, DomainConfig, Observation, ObstacleAnchor, ObstacleShape, Preset,
    RewardConfig, TaskConfig,
};
use crate::rl::dmp::{Dmp, DmpState, Vec3};
use crate::rl::transition::{Step, OBS_DIM};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error(
        "none of {draws} goals drawn around {centre:?} (half-range {half_range:?}) was \
         min_goal_distance = {min_goal_distance} m or farther from the start {start:?}; \
         expected a domain that leaves goals to accept"
    )]
    NoGoal {
        draws: usize,
        centre: [f64; 3],
        half_range: [f64; 3],
        min_goal_distance: f64,
        start: [f64; 3],
    },
}

/// Start, goal and obstacle (the centre of the cylinder's top) of one episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    pub start: [f64; 3],
    pub goal: [f64; 3],
    pub obstacle: [f64; 3],
}

/// APF eta(x, eps0, eps1) of Eq. (10): `large` at or below eps0 (and never above it),
/// the barrier between eps0 and eps1, 0 from eps1 on. With eps1 <= eps0 the barrier
/// band is empty and eta is a flat penalty (the paper's obstacle constants).
pub fn eta(x: f64, eps0: f64, eps1: f64, large: f64) -> f64 {
    if x <= eps0 {
        large
    } else if x < eps1 {
        ((x - eps0).powi(-2) - (eps1 - eps0).powi(-2)).min(large)
    } else {
        0.0
    }
}

/// Dead-zone xi(x, eps) of Eq. (11).
pub fn dead_zone(x: f64, eps: f64, kind: DeadZone) -> f64 {
    let over = (x - eps).max(0.0);
    match kind {
        DeadZone::Linear => over,
        DeadZone::Squared => over * over,
    }
}

/// L-AR score L = -log(1 - sum r) (rewards are <= 0).
pub fn l_ar(rewards: &[f64]) -> f64 {
    -(1.0 - rewards.iter().sum::<f64>()).ln()
}

/// Inside the cylinder (horizontal distance < r_b and 0 <= z <= top) or below the ground.
pub fn collides(x: &Vec3, obstacle: &[f64; 3], radius: f64) -> bool {
    let horizontal = ((x[0] - obstacle[0]).powi(2) + (x[1] - obstacle[1]).powi(2)).sqrt();
    x[2] < 0.0 || (horizontal < radius && x[2] >= 0.0 && x[2] <= obstacle[2])
}

/// The raw cost terms J1..J4 at a position with the acceleration of its step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CostTerms {
    pub smoothness: f64,
    pub goal: f64,
    pub obstacle: f64,
    pub ground: f64,
    /// Beyond the paper: the weighted ceiling cost (0 without `reward.ceiling`).
    pub ceiling: f64,
}

/// The shaped reward of section III-B for one scene.
#[derive(Debug, Clone)]
pub struct Reward {
    cfg: RewardConfig,
    radius: f64,
    goal: Vec3,
    obstacle: [f64; 3],
}

impl Reward {
    pub fn new(cfg: &RewardConfig, radius: f64, scene: &Scene) -> Reward {
        Reward {
            cfg: cfg.clone(),
            radius,
            goal: Vec3::from(scene.goal),
            obstacle: scene.obstacle,
        }
    }

    /// J1..J4 of Eq. (9).
    pub fn terms(&self, x: &Vec3, xdd: &Vec3) -> CostTerms {
        let c = &self.cfg;
        let b = &self.obstacle;
        let horizontal = ((x[0] - b[0]).powi(2) + (x[1] - b[1]).powi(2)).sqrt();
        let obstacle_distance = match c.obstacle_shape {
            ObstacleShape::Band => (x[2] > 0.0 && x[2] < b[2]).then_some(horizontal),
            ObstacleShape::Capped if x[2] <= b[2] => Some(horizontal),
            ObstacleShape::Capped => Some((x - Vec3::from(*b)).norm()),
        };
        CostTerms {
            smoothness: xdd.norm_squared(),
            goal: (x - self.goal).norm_squared(),
            obstacle: obstacle_distance.map_or(0.0, |d| {
                eta(
                    d - self.radius,
                    c.obstacle_eps0,
                    c.obstacle_eps1,
                    c.apf_large,
                )
            }),
            ground: eta(
                x[2] + c.ground_shift,
                c.ground_eps0,
                c.ground_eps1,
                c.apf_large,
            ),
            ceiling: c
                .ceiling
                .map_or(0.0, |l| l.weight * (x[2] - l.height).max(0.0).powi(2)),
        }
    }

    /// alpha_1..4 weighted running cost.
    pub fn running_cost(&self, x: &Vec3, xdd: &Vec3) -> f64 {
        let t = self.terms(x, xdd);
        let a = &self.cfg.alpha;
        a[0] * t.smoothness + a[1] * t.goal + a[2] * t.obstacle + a[3] * t.ground + t.ceiling
    }

    /// alpha_5 * J5 at the final position.
    pub fn terminal_cost(&self, x: &Vec3) -> f64 {
        let d = (x - self.goal).norm();
        self.cfg.alpha[4] * dead_zone(d, self.cfg.eps_terminal, self.cfg.dead_zone)
    }

    pub fn at_goal(&self, x: &Vec3) -> bool {
        (x - self.goal).norm() <= self.cfg.eps_terminal
    }
}

/// The DMP as an RL environment for one scene.
#[derive(Debug, Clone)]
pub struct Env {
    dmp: Dmp,
    reward: Reward,
    reward_cfg: RewardConfig,
    scene: Scene,
    state: DmpState,
    t: usize,
    steps: usize,
    done: bool,
    seen: Observation,
    scale: f64,
}

impl Env {
    pub fn new(preset: &Preset, scene: Scene) -> Env {
        let dmp = Dmp::new(&preset.dmp, Vec3::from(scene.start), Vec3::from(scene.goal));
        Env {
            state: dmp.start_state(),
            dmp,
            reward: Reward::new(&preset.reward, preset.task.obstacle_radius, &scene),
            reward_cfg: preset.reward.clone(),
            scene,
            t: 0,
            steps: preset.dmp.steps,
            done: false,
            seen: preset.task.observation,
            scale: preset.task.observation_scale,
        }
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    pub fn state(&self) -> &DmpState {
        &self.state
    }

    pub fn dmp(&self) -> &Dmp {
        &self.dmp
    }

    pub fn reward(&self) -> &Reward {
        &self.reward
    }

    /// Steps taken so far.
    pub fn t(&self) -> usize {
        self.t
    }

    pub fn is_done(&self) -> bool {
        self.done
    }

    /// The comprehensive state X_t = [x, xd, x - x_b, zeta] (Eq. 11), or with
    /// x - g in place of x (`task.observation`), its first nine entries scaled by
    /// `task.observation_scale`.
    pub fn observation(&self) -> [f64; OBS_DIM] {
        let mut o = observation(&self.state, &self.scene, self.seen);
        for v in &mut o[..OBS_DIM - 1] {
            *v *= self.scale;
        }
        o
    }

    /// One step of Algorithm 1, lines 10-12. The reward is taken at the new position
    /// with this step's acceleration; the step that reaches T gets only the terminal
    /// term (Eq. 9). Stepping a finished episode repeats its last state with reward 0.
    pub fn step(&mut self, action: [f64; 3]) -> Step {
        if self.done {
            return Step {
                obs: self.observation(),
                action: [0.0; 3],
                reward: 0.0,
                terminal: true,
                done: true,
                collided: false,
            };
        }
        let f = self.dmp.clip(&Vec3::from(action));
        let (next, xdd) = self.dmp.step(&self.state, &f);
        self.state = next;
        self.t += 1;
        let at_goal = self.reward.at_goal(&next.x);
        let at_limit = self.t >= self.steps;
        let c = &self.reward_cfg;
        let reward = if c.end_at_goal && at_goal {
            0.0
        } else if at_limit {
            -self.reward.terminal_cost(&next.x)
        } else {
            -self.reward.running_cost(&next.x, &xdd)
        };
        self.done = at_limit || (c.end_at_goal && at_goal);
        Step {
            obs: self.observation(),
            action: [f[0], f[1], f[2]],
            reward,
            terminal: at_goal || (at_limit && c.time_limit_terminal),
            done: self.done,
            collided: collides(&next.x, &self.scene.obstacle, self.reward.radius),
        }
    }
}

pub fn observation(s: &DmpState, scene: &Scene, seen: Observation) -> [f64; OBS_DIM] {
    let origin = match seen {
        Observation::Paper => [0.0; 3],
        Observation::GoalRelative => scene.goal,
    };
    let obstacle = &scene.obstacle;
    [
        s.x[0] - origin[0],
        s.x[1] - origin[1],
        s.x[2] - origin[2],
        s.xd[0],
        s.xd[1],
        s.xd[2],
        s.x[0] - obstacle[0],
        s.x[1] - obstacle[1],
        s.x[2] - obstacle[2],
        s.zeta,
    ]
}

/// A whole rolled-out episode, as plain data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    pub scene: Scene,
    /// n + 1 positions, the first being the start.
    pub positions: Vec<[f64; 3]>,
    pub velocities: Vec<[f64; 3]>,
    /// n applied (clipped) forces.
    pub actions: Vec<[f64; 3]>,
    pub rewards: Vec<f64>,
    pub l_ar: f64,
    #[serde(rename = "return")]
    pub total_reward: f64,
    pub final_error: f64,
    pub collided: bool,
    pub terminated_early: bool,
}

impl Episode {
    pub fn steps(&self) -> usize {
        self.actions.len()
    }
}

/// Rolls out one episode with a policy mapping X_t to a force.
pub fn rollout(
    preset: &Preset,
    scene: Scene,
    mut policy: impl FnMut(&[f64; OBS_DIM]) -> [f64; 3],
) -> Episode {
    let mut episodes = rollout_many(preset, &[scene], |obs, out| out[0] = policy(&obs[0]));
    episodes.pop().expect("one scene, one episode")
}

/// Rolls out one episode per scene in lockstep, so a network can act on all of
/// them in one batch: `policy(observations, forces)` gets the X_t of every
/// episode still running and writes their forces.
pub fn rollout_many(
    preset: &Preset,
    scenes: &[Scene],
    mut policy: impl FnMut(&[[f64; OBS_DIM]], &mut [[f64; 3]]),
) -> Vec<Episode> {
    struct Running {
        env: Env,
        /// X_t, from the last step (each step computes it).
        obs: [f64; OBS_DIM],
        positions: Vec<[f64; 3]>,
        velocities: Vec<[f64; 3]>,
        actions: Vec<[f64; 3]>,
        rewards: Vec<f64>,
        collided: bool,
    }
    let mut running: Vec<Running> = scenes
        .iter()
        .map(|&scene| {
            let env = Env::new(preset, scene);
            let start = env.state().x;
            let mut positions = Vec::with_capacity(preset.dmp.steps + 1);
            positions.push([start[0], start[1], start[2]]);
            let mut velocities = Vec::with_capacity(preset.dmp.steps + 1);
            velocities.push([0.0; 3]);
            Running {
                obs: env.observation(),
                positions,
                velocities,
                actions: Vec::with_capacity(preset.dmp.steps),
                rewards: Vec::with_capacity(preset.dmp.steps),
                collided: collides(&start, &scene.obstacle, preset.task.obstacle_radius),
                env,
            }
        })
        .collect();
    let mut obs = Vec::with_capacity(scenes.len());
    let mut forces = Vec::with_capacity(scenes.len());
    loop {
        obs.clear();
        obs.extend(running.iter().filter(|r| !r.env.is_done()).map(|r| r.obs));
        if obs.is_empty() {
            break;
        }
        forces.clear();
        forces.resize(obs.len(), [0.0; 3]);
        policy(&obs, &mut forces);
        let live = running.iter_mut().filter(|r| !r.env.is_done());
        for (r, &force) in live.zip(&forces) {
            let step = r.env.step(force);
            r.obs = step.obs;
            let s = r.env.state();
            r.positions.push([s.x[0], s.x[1], s.x[2]]);
            r.velocities.push([s.xd[0], s.xd[1], s.xd[2]]);
            r.actions.push(step.action);
            r.rewards.push(step.reward);
            r.collided |= step.collided;
        }
    }
    running
        .into_iter()
        .map(|r| {
            let scene = *r.env.scene();
            let end = r.env.state().x;
            Episode {
                scene,
                final_error: (end - Vec3::from(scene.goal)).norm(),
                l_ar: l_ar(&r.rewards),
                total_reward: r.rewards.iter().sum(),
                terminated_early: r.actions.len() < preset.dmp.steps,
                positions: r.positions,
                velocities: r.velocities,
                actions: r.actions,
                rewards: r.rewards,
                collided: r.collided,
            }
        })
        .collect()
}

/// Samples a scene from a domain of section VI-B: the goal uniformly in its box
/// (resampled while closer than `min_goal_distance` to the start), the obstacle
/// uniformly around its anchor, the z half-range perturbing the top height.
/// A validated preset's domains accept at least `limits::MIN_GOAL_ACCEPTANCE` of
/// their goals; sampling gives up after `limits::MAX_GOAL_DRAWS` draws.
pub fn sample_scene(
    task: &TaskConfig,
    domain: &DomainConfig,
    rng: &mut impl Rng,
) -> Result<Scene, SceneError> {
    let start = task.start;
    let uniform = |rng: &mut dyn rand::RngCore, centre: [f64; 3], half: [f64; 3]| -> [f64; 3] {
        std::array::from_fn(|i| centre[i] + half[i] * (2.0 * rng.gen::<f64>() - 1.0))
    };
    let goal = (0..limits::MAX_GOAL_DRAWS)
        .map(|_| uniform(rng, domain.goal_centre, domain.goal_half_range))
        .find(|g| (Vec3::from(*g) - Vec3::from(start)).norm() >= domain.min_goal_distance)
        .ok_or(SceneError::NoGoal {
            draws: limits::MAX_GOAL_DRAWS,
            centre: domain.goal_centre,
            half_range: domain.goal_half_range,
            min_goal_distance: domain.min_goal_distance,
            start,
        })?;
    let midpoint = |p: [f64; 3]| [(start[0] + p[0]) / 2.0, (start[1] + p[1]) / 2.0];
    let xy = match &domain.obstacle_anchor {
        ObstacleAnchor::GoalMidpoint => midpoint(goal),
        ObstacleAnchor::CentreMidpoint => midpoint(domain.goal_centre),
        ObstacleAnchor::Fixed(xy) => *xy,
    };
    let centre = [xy[0], xy[1], domain.obstacle_top];
    let clear = |o: &[f64; 3]| {
        [start, goal]
            .iter()
            .all(|p| (p[0] - o[0]).hypot(p[1] - o[1]) >= domain.obstacle_clearance)
    };
    // The last draw stands if none clears (a box that small is the preset's choice).
    let mut obstacle = uniform(rng, centre, domain.obstacle_half_range);
    for _ in 1..limits::MAX_OBSTACLE_DRAWS {
        if clear(&obstacle) {
            break;
        }
        obstacle = uniform(rng, centre, domain.obstacle_half_range);
    }
    Ok(Scene {
        start,
        goal,
        obstacle,
    })
}

/// The fixed-goal test case of section VI-E.
pub fn fixed_scene(task: &TaskConfig) -> Scene {
    Scene {
        start: task.start,
        goal: task.fixed_goal,
        obstacle: task.fixed_obstacle,
    }
}

/// The test scenes of an evaluation: `episodes` of them, drawn from `seed`.
pub fn test_scenes(preset: &Preset, episodes: usize, seed: u64) -> Result<Vec<Scene>, SceneError> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(7);
    (0..episodes)
        .map(|_| sample_scene(&preset.task, &preset.task.test, &mut rng))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::config::Formulation;
    use rand::SeedableRng;

    fn paper() -> Preset {
        Preset::shipped("paper").unwrap()
    }

    fn scene() -> Scene {
        Scene {
            start: [0.0, 0.0, 0.05],
            goal: [0.3, 0.35, 0.08],
            obstacle: [0.15, 0.175, 0.16],
        }
    }

    #[test]
    fn the_goal_relative_observation_puts_x_minus_g_first() {
        let mut p = paper();
        let paper_obs = Env::new(&p, scene()).observation();
        p.task.observation = Observation::GoalRelative;
        let seen = Env::new(&p, scene()).observation();
        let s = scene();
        for k in 0..3 {
            assert_eq!(paper_obs[k], s.start[k]);
            assert!((seen[k] - (s.start[k] - s.goal[k])).abs() < 1e-12);
        }
        assert_eq!(seen[3..], paper_obs[3..]);
        p.task.observation_scale = 10.0;
        let scaled = Env::new(&p, scene()).observation();
        for k in 0..OBS_DIM - 1 {
            assert!((scaled[k] - 10.0 * seen[k]).abs() < 1e-12);
        }
        assert_eq!(scaled[OBS_DIM - 1], seen[OBS_DIM - 1]);
    }

    #[test]
    fn eta_at_hand_computed_points() {
        // Smooth band (ground constants 0.01, 0.05).
        assert_eq!(eta(0.06, 0.01, 0.05, 1e5), 0.0);
        assert_eq!(eta(0.05, 0.01, 0.05, 1e5), 0.0);
        let want = 0.02f64.powi(-2) - 0.04f64.powi(-2); // 2500 - 625
        assert!((eta(0.03, 0.01, 0.05, 1e5) - want).abs() < 1e-9);
        assert_eq!(eta(0.01, 0.01, 0.05, 1e5), 1e5);
        assert_eq!(eta(-1.0, 0.01, 0.05, 1e5), 1e5);
        // Just above eps0 the barrier exceeds the large number: capped.
        assert_eq!(eta(0.0101, 0.01, 0.05, 1e5), 1e5);
        // Obstacle constants 0.05 > 0.045: a flat penalty within 0.05, nothing outside.
        assert_eq!(eta(0.0499, 0.05, 0.045, 1e5), 1e5);
        assert_eq!(eta(0.05, 0.05, 0.045, 1e5), 1e5);
        assert_eq!(eta(0.0501, 0.05, 0.045, 1e5), 0.0);
    }

    #[test]
    fn dead_zone_edge() {
        assert_eq!(dead_zone(0.01, 0.01, DeadZone::Linear), 0.0);
        assert_eq!(dead_zone(0.005, 0.01, DeadZone::Squared), 0.0);
        assert!((dead_zone(0.03, 0.01, DeadZone::Linear) - 0.02).abs() < 1e-15);
        assert!((dead_zone(0.03, 0.01, DeadZone::Squared) - 0.0004).abs() < 1e-15);
    }

    #[test]
    fn the_ceiling_costs_only_above_its_height() {
        let mut p = paper();
        let xdd = Vec3::zeros();
        let x = Vec3::new(0.5, 0.5, 0.30);
        let plain = Reward::new(&p.reward, 0.035, &scene());
        assert_eq!(plain.terms(&x, &xdd).ceiling, 0.0);
        p.reward.ceiling = Some(crate::rl::config::Ceiling {
            height: 0.22,
            weight: 1e4,
        });
        let r = Reward::new(&p.reward, 0.035, &scene());
        let want = 1e4 * 0.08f64.powi(2);
        assert!((r.terms(&x, &xdd).ceiling - want).abs() < 1e-9);
        let extra = r.running_cost(&x, &xdd) - plain.running_cost(&x, &xdd);
        assert!((extra - want).abs() < 1e-9);
        assert_eq!(r.terms(&Vec3::new(0.5, 0.5, 0.22), &xdd).ceiling, 0.0);
    }

    #[test]
    fn cost_terms_inside_and_outside_each_band() {
        let p = paper();
        let r = Reward::new(&p.reward, 0.035, &scene());
        let xdd = Vec3::new(1.0, 2.0, 2.0);
        // Beside the obstacle, 0.08 m from its axis (0.045 from its surface), below the top.
        let x = Vec3::new(0.15 + 0.08, 0.175, 0.10);
        let t = r.terms(&x, &xdd);
        assert_eq!(t.smoothness, 9.0);
        let g = (x - Vec3::new(0.3, 0.35, 0.08)).norm_squared();
        assert!((t.goal - g).abs() < 1e-15);
        assert_eq!(t.obstacle, 1e5);
        assert_eq!(t.ground, 0.0);
        let cost = 0.001 * 9.0 + 10.0 * g + 0.001 * 1e5;
        assert!((r.running_cost(&x, &xdd) - cost).abs() < 1e-9);
        // 0.086 m from the axis: outside the band.
        let t = r.terms(&Vec3::new(0.15 + 0.086, 0.175, 0.10), &xdd);
        assert_eq!(t.obstacle, 0.0);
        // Above the top: no obstacle term in the paper's band reading...
        assert_eq!(r.terms(&Vec3::new(0.15, 0.175, 0.17), &xdd).obstacle, 0.0);
        // ...but within 0.085 m of the top centre in the released code's capped reading.
        let code = Preset::shipped("reference-code").unwrap();
        let rc = Reward::new(&code.reward, 0.035, &scene());
        assert_eq!(rc.terms(&Vec3::new(0.15, 0.175, 0.24), &xdd).obstacle, 1e5);
        assert_eq!(rc.terms(&Vec3::new(0.15, 0.175, 0.25), &xdd).obstacle, 0.0);
        // Ground, paper: barrier between 0.01 and 0.05 m; code: only below z = 0.
        let z = 0.03;
        let want = 0.02f64.powi(-2) - 0.04f64.powi(-2);
        assert!((r.terms(&Vec3::new(0.5, 0.5, z), &xdd).ground - want).abs() < 1e-9);
        assert_eq!(rc.terms(&Vec3::new(0.5, 0.5, z), &xdd).ground, 0.0);
        let below = rc.terms(&Vec3::new(0.5, 0.5, -0.02), &xdd).ground;
        assert!((below - (0.02f64.powi(-2) - 0.04f64.powi(-2))).abs() < 1e-9);
    }

    #[test]
    fn terminal_cost_uses_the_dead_zone() {
        let p = paper();
        let r = Reward::new(&p.reward, 0.035, &scene());
        let near = Vec3::new(0.3, 0.35, 0.089);
        assert_eq!(r.terminal_cost(&near), 0.0);
        let far = Vec3::new(0.3, 0.35, 0.11);
        assert!((r.terminal_cost(&far) - 1e5 * 0.02).abs() < 1e-6);
    }

    #[test]
    fn l_ar_of_known_sums() {
        assert_eq!(l_ar(&[]), 0.0);
        assert!((l_ar(&[-1.0, -2.0]) + 4f64.ln()).abs() < 1e-12);
    }

    #[test]
    fn collision_boundaries() {
        let b = [0.1, 0.1, 0.16];
        let r = 0.035;
        assert!(collides(&Vec3::new(0.1, 0.1, 0.0), &b, r));
        assert!(collides(&Vec3::new(0.1, 0.1, 0.16), &b, r));
        assert!(!collides(&Vec3::new(0.1, 0.1, 0.1601), &b, r));
        assert!(collides(&Vec3::new(0.1 + 0.0349, 0.1, 0.05), &b, r));
        assert!(!collides(&Vec3::new(0.1 + 0.035, 0.1, 0.05), &b, r));
        assert!(collides(&Vec3::new(0.5, 0.5, -1e-9), &b, r));
        assert!(!collides(&Vec3::new(0.5, 0.5, 0.0), &b, r));
    }

    #[test]
    fn episode_runs_t_steps_and_ends_with_the_terminal_term() {
        let p = paper();
        let ep = rollout(&p, scene(), |_| [0.0; 3]);
        assert_eq!(ep.steps(), 250);
        assert_eq!(ep.positions.len(), 251);
        assert!(!ep.terminated_early);
        // f = 0 converges within 5 s: the dead-zone leaves no terminal cost.
        assert!(ep.final_error < 0.01, "{}", ep.final_error);
        assert_eq!(*ep.rewards.last().unwrap(), 0.0);
        // The straight line crosses the obstacle.
        assert!(ep.collided);
        assert!((ep.l_ar - l_ar(&ep.rewards)).abs() < 1e-12);
    }

    #[test]
    fn termination_flags_follow_eq_12() {
        let mut p = paper();
        let far = Scene {
            obstacle: [0.9, 0.9, 0.16],
            ..scene()
        };
        // Paper reading: the episode runs to T; d = 1 at the goal and at T.
        let mut env = Env::new(&p, far);
        let mut flags = vec![];
        while !env.is_done() {
            let d = env.step([0.0; 3]).terminal;
            let error = (env.state().x - Vec3::from(far.goal)).norm();
            flags.push(d);
            assert_eq!(d, error <= 0.01 || env.t() == 250, "t = {}", env.t());
        }
        assert_eq!(flags.len(), 250);
        let first = flags.iter().position(|&d| d).unwrap();
        assert!(first < 200, "{first}");
        // Released code: ends at the goal with reward 0; the time limit is not terminal.
        p.reward.end_at_goal = true;
        let ep = rollout(&p, far, |_| [0.0; 3]);
        assert!(ep.terminated_early);
        assert_eq!(ep.steps(), first + 1);
        assert_eq!(*ep.rewards.last().unwrap(), 0.0);
        p.reward.time_limit_terminal = false;
        p.dmp.steps = 10;
        let mut env = Env::new(&p, far);
        let last = (0..10).map(|_| env.step([0.0; 3])).last().unwrap();
        assert!(last.done && !last.terminal);
    }

    #[test]
    fn literal_dmp_cannot_push_sideways_past_the_obstacle_radius() {
        // Notes section 1: maximal force perpendicular to the start-goal line.
        let mut p = paper();
        let s = scene();
        let line = (Vec3::from(s.goal) - Vec3::from(s.start)).normalize();
        let side = line.cross(&Vec3::z());
        let side = side / side.amax() * 5.0;
        let deviation = |p: &Preset| {
            let ep = rollout(p, s, |_| [side[0], side[1], side[2]]);
            ep.positions
                .iter()
                .map(|x| {
                    let r = Vec3::from(*x) - Vec3::from(s.start);
                    (r - line * r.dot(&line)).norm()
                })
                .fold(0.0, f64::max)
        };
        p.dmp.formulation = Formulation::Paper;
        let literal = deviation(&p);
        p.dmp.formulation = Formulation::Reference;
        let reference = deviation(&p);
        assert!(literal < 0.015, "{literal}");
        assert!(reference > 0.15, "{reference}");
    }

    #[test]
    fn sampled_scenes_stay_in_their_domains() {
        let p = paper();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..500 {
            let s = sample_scene(&p.task, &p.task.train, &mut rng).unwrap();
            for i in 0..3 {
                let d = &p.task.train;
                assert!((s.goal[i] - d.goal_centre[i]).abs() <= d.goal_half_range[i]);
            }
            let mid = [(s.goal[0]) / 2.0, (s.goal[1]) / 2.0];
            assert!((s.obstacle[0] - mid[0]).abs() <= 0.05);
            assert!((s.obstacle[1] - mid[1]).abs() <= 0.05);
            assert!((s.obstacle[2] - 0.16).abs() <= 0.02);
            let t = sample_scene(&p.task, &p.task.test, &mut rng).unwrap();
            assert!((Vec3::from(t.goal) - Vec3::from(t.start)).norm() >= 0.1);
            assert!((t.obstacle[0] - 0.16).abs() <= 0.05 && (t.obstacle[1] - 0.17).abs() <= 0.05);
        }
    }

    #[test]
    fn a_goal_box_that_never_clears_is_an_error_not_a_hang() {
        let p = paper();
        let mut domain = p.task.test.clone();
        // Not validated: no goal of the box is 5 m from the start.
        domain.min_goal_distance = 5.0;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let err = sample_scene(&p.task, &domain, &mut rng)
            .unwrap_err()
            .to_string();
        assert!(err.contains("min_goal_distance = 5 m"), "{err}");
        assert!(err.contains("100000 goals"), "{err}");
    }
}
