//! Presets: every hyperparameter of the paper's Tables II-IV (and the choices its
//! text leaves open) as one serde struct, loaded from TOML and validated.

use crate::rl::transition::{Transition, ACT_DIM, OBS_DIM};
use crate::util::excerpt::{self, toml_message};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The bounds that keep a run finite and inside memory, stated once.
pub mod limits {
    /// Most episodes a run may reach (a preset's `train.episodes`, `run.json`, `--episodes`).
    pub const MAX_EPISODES: usize = 1_000_000;
    /// Most weights and biases of the actor and the critic together.
    pub const MAX_NETWORK_PARAMETERS: usize = 50_000_000;
    /// Most bytes of transitions the buffers may hold: the replay buffer, the demo
    /// buffer and the fill drawn before it (DDPG's random transitions).
    pub const MAX_BUFFER_BYTES: usize = 8 << 30;
    /// Least share of a goal box that lies `min_goal_distance` or farther from the start.
    pub const MIN_GOAL_ACCEPTANCE: f64 = 0.01;
    /// Most goal draws for one scene; at the least acceptance, all fail with
    /// probability 0.99^100000 (about 1e-436).
    pub const MAX_GOAL_DRAWS: usize = 100_000;
    /// Most obstacle draws for one scene under `obstacle_clearance`.
    pub const MAX_OBSTACLE_DRAWS: usize = 1000;
    /// Positions (start, goals, obstacles) lie within this many metres of the origin on each axis.
    pub const WORKSPACE: f64 = 10.0;
    /// Largest size of a logged episode's number (L-AR, return, a loss, a rate)
    /// that a view takes as it is: far beyond any real one, far below where the
    /// sum of a million of them, their squares or a chart's pixel arithmetic
    /// overflow. Larger ones are clipped to it where they are read.
    pub const MAX_LOGGED_MAGNITUDE: f64 = 1e12;
}

/// The presets shipped in `presets/`, embedded so the binary runs from anywhere.
pub const SHIPPED: &[(&str, &str)] = &[
    ("paper", include_str!("../../presets/paper.toml")),
    (
        "reference-code",
        include_str!("../../presets/reference-code.toml"),
    ),
    ("quick", include_str!("../../presets/quick.toml")),
    (
        "paper-target-clip",
        include_str!("../../presets/paper-target-clip.toml"),
    ),
    ("robot", include_str!("../../presets/robot.toml")),
    ("stack", include_str!("../../presets/stack.toml")),
];

#[derive(Debug, thiserror::Error)]
pub enum PresetError {
    #[error("cannot read preset {path}: {cause}")]
    Read { path: String, cause: std::io::Error },
    #[error("preset {path}: no such file, nor a shipped preset: {hint}, or a preset file")]
    Unknown { path: String, hint: String },
    #[error("preset {path}: {message}")]
    Parse { path: String, message: String },
    #[error("preset {path}: `{key}` = {value}, expected {expected}")]
    Invalid {
        path: String,
        key: String,
        value: String,
        expected: String,
    },
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Preset {
    pub name: String,
    pub description: String,
    pub dmp: DmpConfig,
    pub reward: RewardConfig,
    pub task: TaskConfig,
    pub demo: DemoConfig,
    pub agent: AgentConfig,
    pub train: TrainConfig,
}

/// How the multi-DoF DMP is integrated (notes section 1).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Formulation {
    /// Eq. (7)-(8) as printed: tau*xdd = Ka(Kb(g-x)-xd) + zeta*gain*f, zeta decays by dt/tau*omega.
    Paper,
    /// The authors' released code: xdd = tau*Ka(Kb(g-x)-xd) + zeta*gain*f, zeta decays by tau*dt*omega.
    Reference,
}

/// The norm of (x_g - x_i) that scales the forcing term.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum GainNorm {
    L2,
    Linf,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DmpConfig {
    pub formulation: Formulation,
    pub gain_norm: GainNorm,
    pub k_alpha: [[f64; 3]; 3],
    pub k_beta: [[f64; 3]; 3],
    pub tau: f64,
    pub omega: f64,
    /// Sampling time Delta t (s).
    pub dt: f64,
    /// Episode length T (steps).
    pub steps: usize,
    /// |f| <= action_limit per component (f_lower = -limit, f_upper = +limit).
    pub action_limit: f64,
}

/// Where the obstacle term measures its distance from (notes section 2).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ObstacleShape {
    /// Eq. (10): horizontal distance, only while 0 < z < top.
    Band,
    /// Released code: horizontal distance below the top, 3-D distance to the top centre above it.
    Capped,
}

/// The terminal dead-zone xi of Eq. (11).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum DeadZone {
    /// As printed: d - eps.
    Linear,
    /// As named in the text and used in code: (d - eps)^2.
    Squared,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RewardConfig {
    /// alpha_1..alpha_5 of Eq. (9).
    pub alpha: [f64; 5],
    /// Dead-zone scalar eps_T (m), also the goal tolerance of Eq. (12).
    pub eps_terminal: f64,
    pub dead_zone: DeadZone,
    pub obstacle_shape: ObstacleShape,
    /// eta(dist - r_b, eps0_b, eps1_b).
    pub obstacle_eps0: f64,
    pub obstacle_eps1: f64,
    /// eta(z + ground_shift, eps0_d, eps1_d); 0 in the paper, 0.05 in the released code.
    pub ground_shift: f64,
    pub ground_eps0: f64,
    pub ground_eps1: f64,
    /// The "large number" eta takes at or below eps0; also caps eta.
    pub apf_large: f64,
    /// Released code: the episode ends, with reward 0, once ||x - x_g|| <= eps_T.
    pub end_at_goal: bool,
    /// Eq. (12): d = 1 at t = T. Spinning Up treats the time limit as not terminal.
    pub time_limit_terminal: bool,
    /// Beyond the paper: a running cost above a height, so that paths stay
    /// in a robot's workspace; absent in the paper's reward.
    #[serde(default)]
    pub ceiling: Option<Ceiling>,
}

/// A running cost `weight * (z - height)^2` while z > height.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Ceiling {
    pub height: f64,
    pub weight: f64,
}

/// How the obstacle's centre is placed in a sampling domain.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(rename_all = "snake_case")]
pub enum ObstacleAnchor {
    /// Midpoint of the start and the sampled goal (paper, training domain).
    GoalMidpoint,
    /// Midpoint of the start and the goal domain's centre (paper, test domain).
    CentreMidpoint,
    /// A fixed (x, y) (released code).
    Fixed([f64; 2]),
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DomainConfig {
    pub goal_centre: [f64; 3],
    pub goal_half_range: [f64; 3],
    pub obstacle_anchor: ObstacleAnchor,
    /// Nominal height of the obstacle top (m); the z half-range perturbs it.
    pub obstacle_top: f64,
    pub obstacle_half_range: [f64; 3],
    /// Goals closer than this to the start are rejected and resampled (m).
    pub min_goal_distance: f64,
    /// Beyond the paper: obstacles whose axis passes horizontally closer than
    /// this to the start or the goal are resampled (m; 0, the paper: never).
    /// The stacking scenes keep the cup this far from every cube and GOAL.
    #[serde(default, skip_serializing_if = "is_nought")]
    pub obstacle_clearance: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TaskConfig {
    /// Fixed initial position x_i (m).
    pub start: [f64; 3],
    /// Cylinder radius r_b (m).
    pub obstacle_radius: f64,
    pub train: DomainConfig,
    pub test: DomainConfig,
    /// The fixed-goal test case of section VI-E.
    pub fixed_goal: [f64; 3],
    pub fixed_obstacle: [f64; 3],
    /// Beyond the paper: what the actor and critic see (docs/deviations.md, D13).
    #[serde(default, skip_serializing_if = "Observation::is_paper")]
    pub observation: Observation,
    /// Beyond the paper: the state's positions and velocities are multiplied by
    /// this before the networks see them (zeta is not); 1 as in the paper (D13).
    #[serde(default = "unit", skip_serializing_if = "is_unit")]
    pub observation_scale: f64,
    /// Beyond the paper: the obstacle the stacking planner shows the policy for
    /// the cup (docs/deviations.md, D18); the cup's own top without it.
    #[serde(default, skip_serializing_if = "CupObstacle::is_rim")]
    pub cup: CupObstacle,
}

/// How high the stacking planner puts the obstacle's top over the cup's rim:
/// as the safety checks guard it (their margin above the rim, and the carried
/// cube hanging below the gripper) instead of the rim itself.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CupObstacle {
    /// Added to the rim on every move (m).
    #[serde(default)]
    pub above_rim: f64,
    /// On a move that carries a cube, its edge is added too.
    #[serde(default)]
    pub carried: bool,
}

impl CupObstacle {
    fn is_rim(&self) -> bool {
        *self == CupObstacle::default()
    }

    /// The obstacle (its top's centre) for a cup whose rim's centre is `rim`,
    /// on a move carrying a cube of this edge (m), if any.
    pub fn top(&self, rim: [f64; 3], carried: Option<f64>) -> [f64; 3] {
        let hang = if self.carried {
            carried.unwrap_or(0.0)
        } else {
            0.0
        };
        [rim[0], rim[1], rim[2] + self.above_rim + hang]
    }
}

/// The state the networks see.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Observation {
    /// [x, x', x - x_b, zeta], Eq. (11): the goal is not in it.
    #[default]
    Paper,
    /// [x - g, x', x - x_b, zeta]: the same size, with the goal in it.
    GoalRelative,
}

impl Observation {
    fn is_paper(&self) -> bool {
        *self == Observation::Paper
    }
}

fn unit() -> f64 {
    1.0
}

fn is_unit(v: &f64) -> bool {
    *v == 1.0
}

fn is_nought(v: &f64) -> bool {
    *v == 0.0
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DemoConfig {
    /// Sampling time of the recorded hand trajectories (s).
    pub record_dt: f64,
    /// Uniform average speed after normalisation (m/s).
    pub normalised_speed: f64,
    /// PID action regeneration gains K_P, K_D.
    pub k_p: f64,
    pub k_d: f64,
    /// Beyond the paper: the obstacle top (m) the demonstrations are translated
    /// with; absent: each trial's own (the recorded 70 mm bottle), as before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obstacle_top: Option<f64>,
    /// Beyond the paper: where the default demo buffer comes from (D13).
    #[serde(default, skip_serializing_if = "DemoSource::is_human")]
    pub source: DemoSource,
}

/// The default demo buffer: the shipped human set, or the trajectory optimiser's
/// best paths on test-domain scenes (a fixed draw, apart from the evaluation's).
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum DemoSource {
    #[default]
    Human,
    Optimiser {
        scenes: usize,
        /// Rounds of DAgger with the optimiser as the expert (`demo::dagger`); 0: none.
        #[serde(default, skip_serializing_if = "is_zero")]
        dagger_rounds: usize,
    },
}

fn is_zero(v: &usize) -> bool {
    *v == 0
}

impl DemoSource {
    fn is_human(&self) -> bool {
        *self == DemoSource::Human
    }
}

/// A bound on the critic's TD labels of Eq. (6).
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum TargetClip {
    /// As in the paper: l = r + gamma (1 - d) Q'(s', pi'(s')).
    #[default]
    None,
    /// l = min(0, ...): every reward is <= 0, so no true Q value is above 0.
    Nonpositive,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AgentConfig {
    pub actor_hidden: Vec<usize>,
    pub critic_hidden: Vec<usize>,
    /// Discount gamma.
    pub gamma: f64,
    /// Target factor lambda of Eq. (4).
    pub polyak: f64,
    pub actor_lr: f64,
    pub critic_lr: f64,
    /// sigma^2 of the Gaussian action noise, in raw action units.
    pub action_noise_variance: f64,
    /// N_R.
    pub replay_size: usize,
    /// N_D; DIR imports as many into the replay buffer.
    pub demo_size: usize,
    /// lambda_BC.
    pub lambda_bc: f64,
    /// N_D^Q and N_R^Q (refined critic batch).
    pub critic_demo_batch: usize,
    pub critic_replay_batch: usize,
    /// N_D^pi and N_R^pi.
    pub actor_demo_batch: usize,
    pub actor_replay_batch: usize,
    /// Batch size of the agents without a demo buffer (DEMO-DMP, DDPG-DMP), critic and actor.
    pub plain_batch: usize,
    /// Spinning Up schedule: from this many environment steps on...
    pub update_after: usize,
    /// ...every `update_every` steps run `update_every` gradient updates.
    pub update_every: usize,
    /// Beyond the paper; absent in files written before it existed.
    #[serde(default)]
    pub target_clip: TargetClip,
    /// Beyond the paper (Spinning Up's start_steps): uniformly random actions for
    /// this many first environment steps; 0 as in the released code.
    #[serde(default)]
    pub start_steps: usize,
    /// Beyond the paper (TD3's clipped double Q): a second critic, and Eq. (6)'s
    /// labels from the smaller of the two target critics; the actor uses the first.
    #[serde(default)]
    pub twin_critic: bool,
    /// Beyond the paper: the critic learns from rewards times this (the TD labels
    /// of Eq. (6) scale with it); the environment, L-AR and evaluation do not change.
    #[serde(default = "unit", skip_serializing_if = "is_unit")]
    pub reward_scale: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// N, episodes per run.
    pub episodes: usize,
    /// Test-domain episodes per policy in evaluation.
    pub eval_episodes: usize,
    /// Seeds per agent in the study.
    pub seeds: usize,
}

/// Hyperparameters that may change during a run; absent fields stay as they are.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HyperChange {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lambda_bc: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub actor_lr: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub critic_lr: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub action_noise_variance: Option<f64>,
}

impl Preset {
    /// Loads a preset file, or a shipped preset by name or by its `presets/NAME.toml` path
    /// when no such file exists.
    pub fn load(path: &Path) -> Result<Preset, PresetError> {
        let shown = path.display().to_string();
        match crate::util::fsutil::read_text_capped(path, crate::util::fsutil::MAX_PRESET_BYTES) {
            Ok(text) => Preset::parse(&text, &shown),
            // Only a file that is not there falls back: one that cannot be read is an error.
            Err(cause) if cause.kind() == std::io::ErrorKind::NotFound => match shipped(path) {
                Some(text) => Preset::parse(text, &shown),
                None => Err(unknown(&shown)),
            },
            Err(cause) => Err(PresetError::Read { path: shown, cause }),
        }
    }

    /// The shipped preset of this name (`paper`, `reference-code`, `quick`, `paper-target-clip`,
    /// `robot`).
    pub fn shipped(name: &str) -> Result<Preset, PresetError> {
        let text = shipped(Path::new(name)).ok_or_else(|| unknown(name))?;
        Preset::parse(text, &format!("presets/{name}.toml"))
    }

    pub fn parse(text: &str, path: &str) -> Result<Preset, PresetError> {
        let preset: Preset = toml::from_str(text).map_err(|e| PresetError::Parse {
            path: path.to_string(),
            message: toml_message(&e, text),
        })?;
        preset.validate(path)?;
        Ok(preset)
    }

    /// Checks every value against its allowed range.
    pub fn validate(&self, path: &str) -> Result<(), PresetError> {
        let mut v = Validator { path };
        validate_dmp(&mut v, &self.dmp)?;
        validate_reward(&mut v, &self.reward)?;
        validate_task(&mut v, &self.task)?;
        validate_demo(&mut v, &self.demo)?;
        validate_agent(&mut v, &self.agent)?;
        let n = &self.train;
        v.counts(&[
            ("train.episodes", n.episodes, 1, limits::MAX_EPISODES),
            ("train.eval_episodes", n.eval_episodes, 1, 10_000_000),
            ("train.seeds", n.seeds, 1, 10_000),
        ])
    }

    /// This preset with a live change of hyperparameters applied, validated.
    pub fn with_change(&self, change: &HyperChange) -> Result<Preset, PresetError> {
        let mut p = self.clone();
        let a = &mut p.agent;
        if let Some(v) = change.lambda_bc {
            a.lambda_bc = v;
        }
        if let Some(v) = change.actor_lr {
            a.actor_lr = v;
        }
        if let Some(v) = change.critic_lr {
            a.critic_lr = v;
        }
        if let Some(v) = change.action_noise_variance {
            a.action_noise_variance = v;
        }
        p.validate("hyperparameter change")?;
        Ok(p)
    }

    /// The preset as TOML text (stored beside runs so they are self-describing).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a preset always serialises")
    }
}

// The sections of `Preset::validate`, each checked in the order of its fields;
// a table is (key, value, least, most).

fn validate_dmp(v: &mut Validator, d: &DmpConfig) -> Result<(), PresetError> {
    v.matrix_diag_positive("dmp.k_alpha", &d.k_alpha)?;
    v.matrix_diag_positive("dmp.k_beta", &d.k_beta)?;
    v.ranges(&[
        ("dmp.tau", d.tau, 1e-6, 1e3),
        ("dmp.omega", d.omega, 0.0, 1e3),
        ("dmp.dt", d.dt, 1e-6, 1.0),
    ])?;
    v.count("dmp.steps", d.steps, 1, 1_000_000)?;
    v.range("dmp.action_limit", d.action_limit, 1e-9, 1e6)
}

fn validate_reward(v: &mut Validator, r: &RewardConfig) -> Result<(), PresetError> {
    for (i, a) in r.alpha.iter().enumerate() {
        v.range(&format!("reward.alpha[{i}]"), *a, 0.0, 1e12)?;
    }
    v.ranges(&[
        ("reward.eps_terminal", r.eps_terminal, 1e-9, 10.0),
        ("reward.obstacle_eps0", r.obstacle_eps0, -10.0, 10.0),
        ("reward.obstacle_eps1", r.obstacle_eps1, -10.0, 10.0),
        ("reward.ground_shift", r.ground_shift, -10.0, 10.0),
        ("reward.ground_eps0", r.ground_eps0, -10.0, 10.0),
        ("reward.ground_eps1", r.ground_eps1, -10.0, 10.0),
        ("reward.apf_large", r.apf_large, 0.0, 1e12),
    ])?;
    if let Some(c) = &r.ceiling {
        v.ranges(&[
            ("reward.ceiling.height", c.height, 0.0, 10.0),
            ("reward.ceiling.weight", c.weight, 0.0, 1e12),
        ])?;
    }
    Ok(())
}

fn validate_task(v: &mut Validator, t: &TaskConfig) -> Result<(), PresetError> {
    let w = limits::WORKSPACE;
    v.vector("task.start", &t.start, -w, w)?;
    v.range("task.obstacle_radius", t.obstacle_radius, 1e-6, 10.0)?;
    v.vector("task.fixed_goal", &t.fixed_goal, -w, w)?;
    v.vector("task.fixed_obstacle", &t.fixed_obstacle, -w, w)?;
    v.ranges(&[
        ("task.observation_scale", t.observation_scale, 1e-3, 1e3),
        ("task.cup.above_rim", t.cup.above_rim, 0.0, 0.5),
    ])?;
    for (name, dom) in [("task.train", &t.train), ("task.test", &t.test)] {
        validate_domain(v, name, dom, &t.start)?;
    }
    Ok(())
}

/// The domain `name` (`task.train`, `task.test`) of a task starting at `start`.
fn validate_domain(
    v: &mut Validator,
    name: &str,
    dom: &DomainConfig,
    start: &[f64; 3],
) -> Result<(), PresetError> {
    let w = limits::WORKSPACE;
    let key = |field: &str| format!("{name}.{field}");
    v.vector(&key("goal_centre"), &dom.goal_centre, -w, w)?;
    v.vector(&key("goal_half_range"), &dom.goal_half_range, 0.0, 10.0)?;
    v.vector(
        &key("obstacle_half_range"),
        &dom.obstacle_half_range,
        0.0,
        10.0,
    )?;
    v.range(&key("obstacle_top"), dom.obstacle_top, -10.0, 10.0)?;
    if let ObstacleAnchor::Fixed(xy) = &dom.obstacle_anchor {
        v.vector(&key("obstacle_anchor.fixed"), xy, -w, w)?;
    }
    v.range(&key("min_goal_distance"), dom.min_goal_distance, 0.0, 10.0)?;
    v.range(&key("obstacle_clearance"), dom.obstacle_clearance, 0.0, 1.0)?;
    // Rejection sampling must accept a fair share of the goal box, or it never ends.
    let share = goal_acceptance(start, dom);
    if share < limits::MIN_GOAL_ACCEPTANCE {
        return Err(v.invalid(
            &key("min_goal_distance"),
            dom.min_goal_distance,
            &format!(
                "a distance that at least {} % of the goal box clears from the start ({:.2} % does)",
                limits::MIN_GOAL_ACCEPTANCE * 100.0,
                share * 100.0
            ),
        ));
    }
    Ok(())
}

fn validate_demo(v: &mut Validator, m: &DemoConfig) -> Result<(), PresetError> {
    v.ranges(&[
        ("demo.record_dt", m.record_dt, 1e-6, 1.0),
        ("demo.normalised_speed", m.normalised_speed, 1e-6, 100.0),
        ("demo.k_p", m.k_p, 0.0, 1e9),
        ("demo.k_d", m.k_d, 0.0, 1e9),
    ])?;
    if let Some(top) = m.obstacle_top {
        v.range("demo.obstacle_top", top, 0.01, 1.0)?;
    }
    if let DemoSource::Optimiser {
        scenes,
        dagger_rounds,
    } = m.source
    {
        v.counts(&[
            ("demo.source.optimiser.scenes", scenes, 1, 10_000),
            ("demo.source.optimiser.dagger_rounds", dagger_rounds, 0, 10),
        ])?;
    }
    Ok(())
}

fn validate_agent(v: &mut Validator, a: &AgentConfig) -> Result<(), PresetError> {
    validate_networks(v, a)?;
    v.ranges(&[
        ("agent.gamma", a.gamma, 0.0, 1.0),
        ("agent.polyak", a.polyak, 0.0, 1.0),
        ("agent.actor_lr", a.actor_lr, 1e-12, 1.0),
        ("agent.critic_lr", a.critic_lr, 1e-12, 1.0),
        (
            "agent.action_noise_variance",
            a.action_noise_variance,
            0.0,
            1e3,
        ),
    ])?;
    v.counts(&[
        ("agent.replay_size", a.replay_size, 1, 100_000_000),
        ("agent.demo_size", a.demo_size, 1, 100_000_000),
    ])?;
    validate_buffers(v, a)?;
    v.range("agent.lambda_bc", a.lambda_bc, 0.0, 1e6)?;
    v.counts(&[
        ("agent.critic_demo_batch", a.critic_demo_batch, 0, 100_000),
        (
            "agent.critic_replay_batch",
            a.critic_replay_batch,
            1,
            100_000,
        ),
        ("agent.actor_demo_batch", a.actor_demo_batch, 1, 100_000),
        ("agent.actor_replay_batch", a.actor_replay_batch, 1, 100_000),
        ("agent.plain_batch", a.plain_batch, 1, 100_000),
        ("agent.update_after", a.update_after, 0, 1_000_000_000),
        ("agent.update_every", a.update_every, 1, 1_000_000),
        ("agent.start_steps", a.start_steps, 0, 1_000_000_000),
    ])?;
    v.range("agent.reward_scale", a.reward_scale, 1e-6, 1e6)
}

/// The actor's and the critic's layers, and their size together.
fn validate_networks(v: &mut Validator, a: &AgentConfig) -> Result<(), PresetError> {
    for (key, sizes) in [
        ("agent.actor_hidden", &a.actor_hidden),
        ("agent.critic_hidden", &a.critic_hidden),
    ] {
        if sizes.is_empty() || sizes.iter().any(|&n| n == 0 || n > 4096) {
            return Err(v.invalid_text(
                key,
                &format!("{sizes:?}"),
                "1 to 4096 units per layer, at least one layer",
            ));
        }
    }
    let parameters = network_parameters(OBS_DIM, &a.actor_hidden, ACT_DIM)
        .saturating_add(network_parameters(OBS_DIM + ACT_DIM, &a.critic_hidden, 1));
    if parameters > limits::MAX_NETWORK_PARAMETERS {
        return Err(v.invalid_text(
            "agent.actor_hidden, agent.critic_hidden",
            &format!(
                "{:?} and {:?} ({parameters} parameters)",
                a.actor_hidden, a.critic_hidden
            ),
            &format!(
                "at most {} parameters in the actor and the critic together",
                limits::MAX_NETWORK_PARAMETERS
            ),
        ));
    }
    Ok(())
}

/// The replay buffer, the demo buffer, and the fill drawn before either, in memory.
fn validate_buffers(v: &mut Validator, a: &AgentConfig) -> Result<(), PresetError> {
    let transitions = a.replay_size.saturating_add(a.demo_size.saturating_mul(2));
    let bytes = transitions.saturating_mul(std::mem::size_of::<Transition>());
    if bytes > limits::MAX_BUFFER_BYTES {
        return Err(v.invalid_text(
            "agent.replay_size + 2 x agent.demo_size",
            &format!(
                "{} + 2 x {} transitions of {} bytes ({:.2} GiB)",
                a.replay_size,
                a.demo_size,
                std::mem::size_of::<Transition>(),
                bytes as f64 / (1u64 << 30) as f64
            ),
            &format!("at most {} GiB of buffers", limits::MAX_BUFFER_BYTES >> 30),
        ));
    }
    Ok(())
}

/// A preset that is neither a file nor a shipped name, with the names.
fn unknown(shown: &str) -> PresetError {
    let names: Vec<&str> = SHIPPED.iter().map(|(name, _)| *name).collect();
    PresetError::Unknown {
        path: crate::util::excerpt::cut(shown, crate::util::excerpt::MAX_CHARS),
        hint: crate::util::names::expected_one_of(shown, &names),
    }
}

fn shipped(path: &Path) -> Option<&'static str> {
    let stem = path.file_stem()?.to_str()?;
    let in_presets = path
        .parent()
        .map(|p| p.as_os_str().is_empty() || p.ends_with("presets"))
        .unwrap_or(true);
    let named = path.extension().is_none_or(|e| e == "toml");
    SHIPPED
        .iter()
        .find(|(name, _)| *name == stem && in_presets && named)
        .map(|(_, text)| *text)
}

/// The share of the goal box at least `min_goal_distance` from the start: a fixed
/// grid of cell centres (24 per axis that has a range), so it is deterministic.
pub fn goal_acceptance(start: &[f64; 3], domain: &DomainConfig) -> f64 {
    const CELLS: usize = 24;
    let axis = |i: usize| -> Vec<f64> {
        let (c, h) = (domain.goal_centre[i], domain.goal_half_range[i]);
        if h == 0.0 {
            return vec![c];
        }
        (0..CELLS)
            .map(|k| c - h + h * (2 * k + 1) as f64 / CELLS as f64)
            .collect()
    };
    let (xs, ys, zs) = (axis(0), axis(1), axis(2));
    let mut accepted = 0usize;
    for x in &xs {
        for y in &ys {
            for z in &zs {
                let d = ((x - start[0]).powi(2) + (y - start[1]).powi(2) + (z - start[2]).powi(2))
                    .sqrt();
                accepted += (d >= domain.min_goal_distance) as usize;
            }
        }
    }
    accepted as f64 / (xs.len() * ys.len() * zs.len()) as f64
}

/// Weights and biases of an MLP with these layer sizes.
fn network_parameters(input: usize, hidden: &[usize], output: usize) -> usize {
    let sizes: Vec<usize> = std::iter::once(input)
        .chain(hidden.iter().copied())
        .chain(std::iter::once(output))
        .collect();
    sizes
        .windows(2)
        .map(|w| w[0].saturating_mul(w[1]).saturating_add(w[1]))
        .fold(0usize, usize::saturating_add)
}

struct Validator<'a> {
    path: &'a str,
}

impl Validator<'_> {
    fn invalid(&self, key: &str, value: f64, expected: &str) -> PresetError {
        self.invalid_text(key, &value.to_string(), expected)
    }

    fn invalid_text(&self, key: &str, value: &str, expected: &str) -> PresetError {
        PresetError::Invalid {
            path: self.path.to_string(),
            key: key.to_string(),
            value: excerpt::cut(value, excerpt::MAX_CHARS),
            expected: expected.to_string(),
        }
    }

    fn range(&mut self, key: &str, value: f64, lo: f64, hi: f64) -> Result<(), PresetError> {
        if value.is_finite() && value >= lo && value <= hi {
            Ok(())
        } else {
            Err(self.invalid(key, value, &format!("a finite number in [{lo}, {hi}]")))
        }
    }

    fn count(&mut self, key: &str, value: usize, lo: usize, hi: usize) -> Result<(), PresetError> {
        if (lo..=hi).contains(&value) {
            Ok(())
        } else {
            Err(self.invalid_text(
                key,
                &value.to_string(),
                &format!("an integer in [{lo}, {hi}]"),
            ))
        }
    }

    /// Each (key, value, least, most) of `table` in turn, as `range`.
    fn ranges(&mut self, table: &[(&str, f64, f64, f64)]) -> Result<(), PresetError> {
        for &(key, value, lo, hi) in table {
            self.range(key, value, lo, hi)?;
        }
        Ok(())
    }

    /// Each (key, value, least, most) of `table` in turn, as `count`.
    fn counts(&mut self, table: &[(&str, usize, usize, usize)]) -> Result<(), PresetError> {
        for &(key, value, lo, hi) in table {
            self.count(key, value, lo, hi)?;
        }
        Ok(())
    }

    fn vector(&mut self, key: &str, value: &[f64], lo: f64, hi: f64) -> Result<(), PresetError> {
        for (i, x) in value.iter().enumerate() {
            self.range(&format!("{key}[{i}]"), *x, lo, hi)?;
        }
        Ok(())
    }

    fn matrix_diag_positive(&mut self, key: &str, m: &[[f64; 3]; 3]) -> Result<(), PresetError> {
        for (i, row) in m.iter().enumerate() {
            for (j, x) in row.iter().enumerate() {
                let lo = if i == j { 1e-9 } else { -1e6 };
                self.range(&format!("{key}[{i}][{j}]"), *x, lo, 1e6)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_presets_load_and_validate() {
        for (name, _) in SHIPPED {
            let p = Preset::shipped(name).unwrap();
            assert_eq!(&p.name, name);
        }
    }

    #[test]
    fn paper_target_clip_is_the_paper_preset_but_for_the_clip() {
        let paper = Preset::shipped("paper").unwrap();
        let mut clip = Preset::shipped("paper-target-clip").unwrap();
        assert_eq!(paper.agent.target_clip, TargetClip::None);
        assert_eq!(clip.agent.target_clip, TargetClip::Nonpositive);
        clip.agent.target_clip = TargetClip::None;
        clip.name = paper.name.clone();
        clip.description = paper.description.clone();
        assert_eq!(clip, paper);
    }

    #[test]
    fn paper_preset_holds_the_paper_tables() {
        let p = Preset::shipped("paper").unwrap();
        assert_eq!(p.dmp.k_alpha[0][0], 10.0);
        assert_eq!(p.dmp.k_beta[2][2], 1.2);
        assert_eq!((p.dmp.tau, p.dmp.omega, p.dmp.dt), (0.25, 6.0, 0.02));
        assert_eq!(p.dmp.steps, 250);
        assert_eq!(p.reward.alpha, [0.001, 10.0, 0.001, 0.001, 1e5]);
        assert_eq!(
            (p.reward.obstacle_eps0, p.reward.obstacle_eps1),
            (0.05, 0.045)
        );
        assert_eq!((p.reward.ground_eps0, p.reward.ground_eps1), (0.01, 0.05));
        assert_eq!(p.agent.gamma, 0.99);
        assert_eq!(p.agent.polyak, 0.995);
        assert_eq!(p.agent.replay_size, 1_000_000);
        assert_eq!(p.agent.demo_size, 50_000);
        assert_eq!(
            (p.agent.critic_demo_batch, p.agent.critic_replay_batch),
            (450, 50)
        );
        assert_eq!(
            (p.agent.actor_demo_batch, p.agent.actor_replay_batch),
            (100, 500)
        );
        assert_eq!(p.agent.lambda_bc, 2.0);
        assert_eq!(p.train.episodes, 500);
    }

    #[test]
    fn an_out_of_range_value_names_file_key_value_and_range() {
        let text = Preset::shipped("paper")
            .unwrap()
            .to_toml()
            .replace("tau = 0.25", "tau = -1.0");
        let err = Preset::parse(&text, "mine.toml").unwrap_err().to_string();
        assert!(err.contains("mine.toml"), "{err}");
        assert!(err.contains("dmp.tau"), "{err}");
        assert!(err.contains("-1"), "{err}");
        assert!(err.contains("[0.000001, 1000]"), "{err}");
    }

    #[test]
    fn the_ceiling_is_optional_and_validated() {
        let paper = Preset::shipped("paper").unwrap();
        assert_eq!(paper.reward.ceiling, None);
        let text = paper.to_toml().replace(
            "[task]",
            "[reward.ceiling]\nheight = 0.22\nweight = 10000.0\n\n[task]",
        );
        let p = Preset::parse(&text, "mine.toml").unwrap();
        let want = Ceiling {
            height: 0.22,
            weight: 1e4,
        };
        assert_eq!(p.reward.ceiling, Some(want));
        let bad = text.replace("height = 0.22", "height = -0.5");
        let err = Preset::parse(&bad, "mine.toml").unwrap_err().to_string();
        assert!(err.contains("reward.ceiling.height"), "{err}");
        let bad = text.replace("weight = 10000.0", "weight = 10000.0\nheihgt = 1");
        assert!(Preset::parse(&bad, "mine.toml").is_err());
    }

    #[test]
    fn the_observation_and_the_demo_source_are_selectable_and_validated() {
        let paper = Preset::shipped("paper").unwrap();
        assert_eq!(paper.task.observation, Observation::Paper);
        assert_eq!(paper.demo.source, DemoSource::Human);
        let text = paper
            .to_toml()
            .replace(
                "[task.train]",
                "observation = \"goal_relative\"\n\n[task.train]",
            )
            .replace("[agent]", "[demo.source.optimiser]\nscenes = 20\n\n[agent]");
        let p = Preset::parse(&text, "mine.toml").unwrap();
        assert_eq!(p.task.observation, Observation::GoalRelative);
        assert_eq!(p.task.observation_scale, 1.0);
        assert_eq!(
            p.demo.source,
            DemoSource::Optimiser {
                scenes: 20,
                dagger_rounds: 0
            }
        );
        assert_eq!(Preset::parse(&p.to_toml(), "again.toml").unwrap(), p);
        let err = Preset::parse(&text.replace("scenes = 20", "scenes = 0"), "mine.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("demo.source.optimiser.scenes"), "{err}");
        let dagger = text.replace("scenes = 20", "scenes = 20\ndagger_rounds = 2");
        let d = Preset::parse(&dagger, "mine.toml").unwrap();
        assert_eq!(
            d.demo.source,
            DemoSource::Optimiser {
                scenes: 20,
                dagger_rounds: 2
            }
        );
        assert_eq!(Preset::parse(&d.to_toml(), "again.toml").unwrap(), d);
        let err = Preset::parse(&dagger.replace("rounds = 2", "rounds = 11"), "mine.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("demo.source.optimiser.dagger_rounds"), "{err}");
        let bad = text.replace("\"goal_relative\"", "\"goal\"");
        let err = Preset::parse(&bad, "mine.toml").unwrap_err().to_string();
        assert!(err.contains("goal_relative"), "{err}");
    }

    #[test]
    fn the_reward_scale_is_selectable_and_validated() {
        let paper = paper_text();
        // Absent from the shipped presets: 1, the paper's.
        assert!(!paper.contains("reward_scale"));
        assert_eq!(
            Preset::parse(&paper, "p.toml").unwrap().agent.reward_scale,
            1.0
        );
        let with = |v: &str| paper.replace("[agent]\n", &format!("[agent]\nreward_scale = {v}\n"));
        let scaled = Preset::parse(&with("0.01"), "p.toml").unwrap();
        assert_eq!(scaled.agent.reward_scale, 0.01);
        assert_eq!(
            Preset::parse(&scaled.to_toml(), "again.toml").unwrap(),
            scaled
        );
        for bad in ["0.0", "-1.0", "nan", "1e9"] {
            let err = Preset::parse(&with(bad), "p.toml").unwrap_err().to_string();
            assert!(err.contains("agent.reward_scale"), "{bad}: {err}");
        }
    }

    #[test]
    fn an_unknown_key_is_rejected() {
        let text = Preset::shipped("paper")
            .unwrap()
            .to_toml()
            .replace("tau = 0.25", "tau = 0.25\ntua = 3");
        let err = Preset::parse(&text, "typo.toml").unwrap_err().to_string();
        assert!(err.contains("typo.toml") && err.contains("tua"), "{err}");
    }

    #[test]
    fn a_wrong_type_is_rejected() {
        let text = Preset::shipped("paper")
            .unwrap()
            .to_toml()
            .replace("steps = 250", "steps = \"many\"");
        let err = Preset::parse(&text, "t.toml").unwrap_err().to_string();
        assert!(err.contains("steps"), "{err}");
    }

    #[test]
    fn a_missing_file_that_is_not_shipped_is_an_error() {
        let err = Preset::load(Path::new("/nonexistent/mine.toml")).unwrap_err();
        assert!(err.to_string().contains("/nonexistent/mine.toml"));
        assert!(Preset::load(Path::new("presets/paper.toml")).is_ok());
    }

    fn paper_text() -> String {
        Preset::shipped("paper").unwrap().to_toml()
    }

    #[test]
    fn a_goal_box_that_almost_never_clears_min_goal_distance_is_rejected() {
        // The farthest corner of the quick test box is 0.86 m from the start; 0.84 m
        // leaves a sliver of the box that rejection sampling practically never hits.
        let mut p = Preset::shipped("quick").unwrap();
        p.task.test.min_goal_distance = 0.84;
        let err = p.validate("sliver.toml").unwrap_err().to_string();
        assert!(err.contains("task.test.min_goal_distance"), "{err}");
        assert!(err.contains("1 %"), "{err}");
        // The shipped domains clear it easily.
        for (name, _) in SHIPPED {
            let p = Preset::shipped(name).unwrap();
            for d in [&p.task.train, &p.task.test] {
                assert!(goal_acceptance(&p.task.start, d) > 0.5, "{name}");
            }
        }
    }

    #[test]
    fn episodes_above_the_bound_are_rejected() {
        let text = paper_text().replace("episodes = 500", "episodes = 1000001");
        let err = Preset::parse(&text, "long.toml").unwrap_err().to_string();
        assert!(
            err.contains("train.episodes") && err.contains("1000000"),
            "{err}"
        );
    }

    #[test]
    fn a_network_over_the_parameter_budget_is_rejected() {
        let mut p = Preset::shipped("quick").unwrap();
        p.agent.actor_hidden = vec![4096; 64];
        let err = p.validate("deep.toml").unwrap_err().to_string();
        assert!(err.contains("agent.actor_hidden"), "{err}");
        assert!(err.contains("50000000"), "{err}");
    }

    #[test]
    fn buffers_over_the_memory_budget_are_rejected() {
        let mut p = Preset::shipped("paper").unwrap();
        p.agent.demo_size = 50_000_000;
        let err = p.validate("big.toml").unwrap_err().to_string();
        assert!(
            err.contains("agent.replay_size") && err.contains("agent.demo_size"),
            "{err}"
        );
        assert!(err.contains("8 GiB"), "{err}");
        assert!(err.contains("50000000"), "{err}");
    }

    #[test]
    fn an_existing_preset_file_that_cannot_be_read_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let presets = dir.path().join("presets");
        std::fs::create_dir_all(presets.join("quick.toml")).unwrap();
        let err = Preset::load(&presets.join("quick.toml")).unwrap_err();
        assert!(err.to_string().contains("quick.toml"), "{err}");
        let latin1 = presets.join("paper.toml");
        std::fs::write(&latin1, b"name = \"caf\xe9\"\n").unwrap();
        let err = Preset::load(&latin1).unwrap_err().to_string();
        assert!(err.contains("paper.toml"), "{err}");
    }

    #[test]
    fn a_toml_error_quotes_only_a_short_excerpt() {
        let long = format!("name = \"x\" {}\n", "y".repeat(5_000_000));
        let err = Preset::parse(&long, "long.toml").unwrap_err().to_string();
        assert!(err.len() < 400, "{} bytes: {}", err.len(), &err[..400]);
        assert!(err.contains("long.toml") && err.contains("line 1"), "{err}");
        // A CR-only file is one line to TOML: still a short excerpt.
        let cr = paper_text().replace('\n', "\r") + &"z".repeat(100_000);
        let err = Preset::parse(&cr, "cr.toml").unwrap_err().to_string();
        assert!(err.len() < 400, "{} bytes", err.len());
        assert!(!err.contains('\r'), "{err}");
        // A long value quoted in a validation error is cut too.
        let mut p = Preset::shipped("quick").unwrap();
        p.agent.critic_hidden = vec![0; 100_000];
        let err = p.validate("wide.toml").unwrap_err().to_string();
        assert!(err.len() < 400, "{} bytes", err.len());
    }

    fn fuzz_config() -> proptest::test_runner::Config {
        proptest::test_runner::Config::with_cases(crate::fuzz_cases())
    }

    proptest::proptest! {
        #![proptest_config(fuzz_config())]

        #[test]
        fn fuzz_preset_text_never_panics(text in "\\PC{0,400}") {
            let _ = Preset::parse(&text, "fuzz.toml");
        }

        #[test]
        fn fuzz_mutated_presets_give_a_preset_or_an_error(
            at in 0usize..4000,
            cut in 0usize..40,
            insert in "[0-9a-z_.=\\[\\]\", \\n\\r-]{0,12}",
        ) {
            let text = paper_text();
            let at = text.char_indices().map(|(i, _)| i).nth(at % text.chars().count()).unwrap_or(0);
            let end = text[at..].char_indices().map(|(i, _)| at + i).nth(cut).unwrap_or(text.len());
            let mutated = format!("{}{}{}", &text[..at], insert, &text[end..]);
            if let Err(e) = Preset::parse(&mutated, "fuzz.toml") {
                proptest::prop_assert!(e.to_string().len() < 600);
            }
        }
    }
}
