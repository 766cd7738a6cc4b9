//! The agent: dual-buffer DDPG and its variants, with its replay buffers.
//! May import `rl::nn`, `rl::config` and `rl::transition`; nothing of the DMP, the task, the store or a view.
//!
//! The dual-buffer DDPG agent of section V and its variants (section VI-C).
//! It knows networks, buffers and losses; nothing of DMPs, terminals or sockets.

pub mod replay;

use crate::rl::config::{AgentConfig, TargetClip};
use crate::rl::nn::{self, Adam, Mlp, Output, Workspace};
use crate::rl::transition::{Transition, ACT_DIM, OBS_DIM};
use rand::Rng;
use replay::{Batch, ReplayBuffer};
use serde::{Deserialize, Serialize};

/// The agents of the study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum AgentKind {
    /// DIR + the IBC actor loss (Eq. 13-15) + the refined critic batch.
    Ibc,
    /// DIR only.
    Demo,
    /// No demonstrations; replay initialised from uniformly sampled actions.
    Ddpg,
    /// The explicit BC loss of Eq. (5) in place of IBC.
    Ebc,
    /// Explicit BC with the Q-filter of Nair et al. 2018 (beyond the paper).
    Qfilter,
}

impl AgentKind {
    pub const ALL: [AgentKind; 5] = [
        AgentKind::Ibc,
        AgentKind::Demo,
        AgentKind::Ddpg,
        AgentKind::Ebc,
        AgentKind::Qfilter,
    ];

    /// The paper's name for the agent.
    pub fn label(self) -> &'static str {
        match self {
            AgentKind::Ibc => "IBC-DMP",
            AgentKind::Demo => "DEMO-DMP",
            AgentKind::Ddpg => "DDPG-DMP",
            AgentKind::Ebc => "EBC-DMP",
            AgentKind::Qfilter => "QF-EBC-DMP",
        }
    }

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            AgentKind::Ibc => "ibc",
            AgentKind::Demo => "demo",
            AgentKind::Ddpg => "ddpg",
            AgentKind::Ebc => "ebc",
            AgentKind::Qfilter => "qfilter",
        }
    }

    /// Has a demo buffer (BC term and refined critic batch).
    pub fn uses_demo_buffer(self) -> bool {
        self.bc_term() != BcTerm::None
    }

    /// Initialises the replay buffer with demonstrations (DIR).
    pub fn imports_demos(self) -> bool {
        self != AgentKind::Ddpg
    }
}

impl std::str::FromStr for AgentKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        AgentKind::ALL
            .into_iter()
            .find(|k| k.name() == s.trim().to_ascii_lowercase())
            .ok_or_else(|| format!("agent {s:?}: expected one of ibc, demo, ddpg, ebc, qfilter"))
    }
}

impl std::fmt::Display for AgentKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Losses and values of one gradient update.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    pub critic_loss: f64,
    pub actor_loss: f64,
    /// lambda_BC times the BC term (IBC, EBC or Q-filtered EBC); 0 without a demo buffer.
    pub bc_loss: f64,
    /// Mean Q(s, a) over the critic batch.
    pub mean_q: f64,
}

/// The learnable state: source and target networks and their optimisers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Networks {
    pub actor: Mlp,
    pub critic: Mlp,
    pub actor_target: Mlp,
    pub critic_target: Mlp,
    pub actor_opt: Adam,
    pub critic_opt: Adam,
    /// The second critic of `twin_critic` (beyond the paper).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub twin: Option<TwinCritic>,
}

/// A second critic with its target and optimiser (TD3's clipped double Q).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TwinCritic {
    pub critic: Mlp,
    pub critic_target: Mlp,
    pub critic_opt: Adam,
}

impl Networks {
    /// Algorithm 1, lines 2-3: random source networks, targets copied from them.
    pub fn new(
        cfg: &AgentConfig,
        action_limit: f64,
        rng: &mut impl Rng,
    ) -> Result<Networks, nn::NnError> {
        let sizes = |input: usize, hidden: &[usize], output: usize| {
            let mut s = vec![input];
            s.extend_from_slice(hidden);
            s.push(output);
            s
        };
        let actor = Mlp::new(
            &sizes(OBS_DIM, &cfg.actor_hidden, ACT_DIM),
            Output::TanhScaled(action_limit as f32),
            rng,
        )?;
        let critic = Mlp::new(
            &sizes(OBS_DIM + ACT_DIM, &cfg.critic_hidden, 1),
            Output::Linear,
            rng,
        )?;
        // Drawn after the others, so that they do not change with it.
        let twin = if cfg.twin_critic {
            let critic = Mlp::new(
                &sizes(OBS_DIM + ACT_DIM, &cfg.critic_hidden, 1),
                Output::Linear,
                rng,
            )?;
            Some(TwinCritic {
                critic_opt: Adam::new(critic.num_params(), cfg.critic_lr as f32),
                critic_target: critic.clone(),
                critic,
            })
        } else {
            None
        };
        Ok(Networks {
            actor_opt: Adam::new(actor.num_params(), cfg.actor_lr as f32),
            critic_opt: Adam::new(critic.num_params(), cfg.critic_lr as f32),
            actor_target: actor.clone(),
            critic_target: critic.clone(),
            actor,
            critic,
            twin,
        })
    }

    /// Checks that the networks fit the agent's dimensions and are finite.
    pub fn validate(&self) -> Result<(), String> {
        let dims = |m: &Mlp| (m.input_dim(), m.output_dim());
        if dims(&self.actor) != (OBS_DIM, ACT_DIM) || dims(&self.actor_target) != (OBS_DIM, ACT_DIM)
        {
            return Err(format!(
                "actor maps {:?}, expected ({OBS_DIM}, {ACT_DIM})",
                dims(&self.actor)
            ));
        }
        if dims(&self.critic) != (OBS_DIM + ACT_DIM, 1)
            || dims(&self.critic_target) != (OBS_DIM + ACT_DIM, 1)
        {
            return Err(format!(
                "critic maps {:?}, expected ({}, 1)",
                dims(&self.critic),
                OBS_DIM + ACT_DIM
            ));
        }
        if self.actor.sizes() != self.actor_target.sizes()
            || self.critic.sizes() != self.critic_target.sizes()
        {
            return Err("target networks differ in shape from the source networks".into());
        }
        if let Some(t) = &self.twin {
            if t.critic.sizes() != self.critic.sizes()
                || t.critic_target.sizes() != self.critic.sizes()
            {
                return Err("the second critic differs in shape from the first".into());
            }
            t.critic_opt
                .validate(t.critic.num_params())
                .map_err(|e| e.to_string())?;
        }
        self.actor_opt
            .validate(self.actor.num_params())
            .map_err(|e| e.to_string())?;
        self.critic_opt
            .validate(self.critic.num_params())
            .map_err(|e| e.to_string())?;
        if !self.all_finite() {
            return Err("a network weight is not finite".into());
        }
        Ok(())
    }

    pub fn all_finite(&self) -> bool {
        let twin = self.twin.iter().flat_map(|t| [&t.critic, &t.critic_target]);
        [
            &self.actor,
            &self.critic,
            &self.actor_target,
            &self.critic_target,
        ]
        .into_iter()
        .chain(twin)
        .all(|m| m.all_finite())
    }
}

/// The behaviour-cloning term of the actor loss, Eq. (13).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BcTerm {
    /// No demo buffer: the actor loss is DDPG's alone.
    None,
    /// Eq. (14)-(15): ReLU(Q(s, a_D) - Q(s, pi(s))) over the demo batch.
    Implicit,
    /// Eq. (5): ||a_D - pi(s)||^2 over the demo batch.
    Explicit,
    /// Eq. (5), kept only where Q(s, a_D) > Q(s, pi(s)) (Nair et al. 2018).
    QFiltered,
}

impl BcTerm {
    /// Needs the critic's Q(s, a_D) on the demo batch.
    fn compares_q(self) -> bool {
        matches!(self, BcTerm::Implicit | BcTerm::QFiltered)
    }
}

impl AgentKind {
    pub fn bc_term(self) -> BcTerm {
        match self {
            AgentKind::Ibc => BcTerm::Implicit,
            AgentKind::Ebc => BcTerm::Explicit,
            AgentKind::Qfilter => BcTerm::QFiltered,
            AgentKind::Demo | AgentKind::Ddpg => BcTerm::None,
        }
    }
}

/// Reused buffers so the update loop does not allocate.
#[derive(Debug, Clone, Default)]
struct Scratch {
    critic_batch: Batch,
    actor_replay: Batch,
    actor_demo: Batch,
    critic_in: Vec<f32>,
    target_in: Vec<f32>,
    actor_in: Vec<f32>,
    q_in: Vec<f32>,
    label: Vec<f32>,
    d_q: Vec<f32>,
    d_action: Vec<f32>,
    actor_grad: Vec<f32>,
    critic_grad: Vec<f32>,
    ws_actor: Workspace,
    ws_actor_target: Workspace,
    ws_critic: Workspace,
    ws_critic_target: Workspace,
    ws_critic_pi: Workspace,
    ws_twin: Workspace,
    ws_twin_target: Workspace,
}

/// Rows [s_i, a_i] of the critic's input.
fn stack(out: &mut Vec<f32>, obs: &[f32], action: &[f32]) {
    for (s, a) in obs.chunks_exact(OBS_DIM).zip(action.chunks_exact(ACT_DIM)) {
        out.extend_from_slice(s);
        out.extend_from_slice(a);
    }
}

/// The agent: its networks and optimisers, and scratch space. The hyperparameters
/// come with each update, from the one preset its trainer owns.
#[derive(Debug, Clone)]
pub struct Agent {
    pub kind: AgentKind,
    pub nets: Networks,
    scratch: Scratch,
}

impl Agent {
    pub fn new(kind: AgentKind, nets: Networks) -> Agent {
        Agent {
            kind,
            nets,
            scratch: Scratch::default(),
        }
    }

    /// pi_theta(s), deterministic.
    pub fn act(&mut self, obs: &[f64; OBS_DIM]) -> [f64; ACT_DIM] {
        let input: [f32; OBS_DIM] = obs.map(|v| v as f32);
        let a = self
            .nets
            .actor
            .forward(&input, 1, &mut self.scratch.ws_actor);
        [a[0] as f64, a[1] as f64, a[2] as f64]
    }

    /// One gradient update of Algorithm 1 (lines 15-20): fresh, independent batches;
    /// the critic step, then the actor step with the critic frozen, then the targets.
    pub fn update(
        &mut self,
        cfg: &AgentConfig,
        replay: &ReplayBuffer,
        demo: &[Transition],
        rng: &mut impl Rng,
    ) -> UpdateStats {
        self.nets.actor_opt.lr = cfg.actor_lr as f32;
        self.nets.critic_opt.lr = cfg.critic_lr as f32;
        if let Some(t) = self.nets.twin.as_mut() {
            t.critic_opt.lr = cfg.critic_lr as f32;
        }
        let bc = if demo.is_empty() {
            BcTerm::None
        } else {
            self.kind.bc_term()
        };
        let (critic_loss, mean_q) = self.critic_step(cfg, bc != BcTerm::None, replay, demo, rng);
        let (actor_loss, bc_loss) = self.actor_step(cfg, bc, replay, demo, rng);
        // Eq. (4): Polyak averaging of the targets.
        let nets = &mut self.nets;
        let rho = cfg.polyak as f32;
        nn::polyak(nets.actor_target.params_mut(), nets.actor.params(), rho);
        nn::polyak(nets.critic_target.params_mut(), nets.critic.params(), rho);
        if let Some(t) = nets.twin.as_mut() {
            nn::polyak(t.critic_target.params_mut(), t.critic.params(), rho);
        }
        UpdateStats {
            critic_loss,
            actor_loss,
            bc_loss,
            mean_q,
        }
    }

    /// Eq. (6): one step of the critic towards l = r + gamma (1 - d) Q'(s', pi'(s'))
    /// (r times `reward_scale`, 1 in the paper),
    /// on the refined batch B^Q = B_D^Q u B_R^Q, or a plain replay batch without
    /// demonstrations. Returns the loss and the mean Q(s, a).
    fn critic_step(
        &mut self,
        cfg: &AgentConfig,
        refined: bool,
        replay: &ReplayBuffer,
        demo: &[Transition],
        rng: &mut impl Rng,
    ) -> (f64, f64) {
        let nets = &mut self.nets;
        let scratch = &mut self.scratch;
        let (demo_rows, replay_rows) = if refined {
            (cfg.critic_demo_batch, cfg.critic_replay_batch)
        } else {
            (0, cfg.plain_batch)
        };
        let batch = &mut scratch.critic_batch;
        batch.clear();
        batch.sample_from(demo, demo_rows, rng);
        batch.sample_from(replay.transitions(), replay_rows, rng);
        let n = batch.len;

        let next_action =
            nets.actor_target
                .forward(&batch.next_obs, n, &mut scratch.ws_actor_target);
        scratch.target_in.clear();
        stack(&mut scratch.target_in, &batch.next_obs, next_action);
        let q_next =
            nets.critic_target
                .forward(&scratch.target_in, n, &mut scratch.ws_critic_target);
        // TD3: the smaller of the two target critics' values.
        let q_next_twin = match &nets.twin {
            Some(t) => t
                .critic_target
                .forward(&scratch.target_in, n, &mut scratch.ws_twin_target),
            None => &[][..],
        };
        let gamma = cfg.gamma as f32;
        let scale = cfg.reward_scale as f32;
        scratch.label.clear();
        scratch.label.extend((0..n).map(|i| {
            let next = q_next_twin
                .get(i)
                .map_or(q_next[i], |&q2| q_next[i].min(q2));
            scale * batch.reward[i] + gamma * (1.0 - batch.done[i]) * next
        }));
        if cfg.target_clip == TargetClip::Nonpositive {
            scratch.label.iter_mut().for_each(|l| *l = l.min(0.0));
        }

        scratch.critic_in.clear();
        stack(&mut scratch.critic_in, &batch.obs, &batch.action);
        let fit = regress(
            &mut nets.critic,
            &mut nets.critic_opt,
            &scratch.critic_in,
            &scratch.label,
            &mut scratch.ws_critic,
            &mut scratch.d_q,
            &mut scratch.critic_grad,
        );
        if let Some(t) = nets.twin.as_mut() {
            regress(
                &mut t.critic,
                &mut t.critic_opt,
                &scratch.critic_in,
                &scratch.label,
                &mut scratch.ws_twin,
                &mut scratch.d_q,
                &mut scratch.critic_grad,
            );
        }
        fit
    }

    /// Eq. (13): one step of the actor on L_A = -mean_{B_R} Q(s, pi(s)) + lambda_BC L_BC(B_D),
    /// through the frozen critic. Returns L_A and its BC part.
    fn actor_step(
        &mut self,
        cfg: &AgentConfig,
        bc: BcTerm,
        replay: &ReplayBuffer,
        demo: &[Transition],
        rng: &mut impl Rng,
    ) -> (f64, f64) {
        let nets = &mut self.nets;
        let scratch = &mut self.scratch;
        let (demo_rows, replay_rows) = if bc == BcTerm::None {
            (0, cfg.plain_batch)
        } else {
            (cfg.actor_demo_batch, cfg.actor_replay_batch)
        };
        // B_R^pi, then B_D^pi, each drawn afresh.
        scratch.actor_replay.clear();
        scratch
            .actor_replay
            .sample_from(replay.transitions(), replay_rows, rng);
        scratch.actor_demo.clear();
        scratch.actor_demo.sample_from(demo, demo_rows, rng);
        let (n_replay, n_demo) = (scratch.actor_replay.len, scratch.actor_demo.len);
        let rows = n_replay + n_demo;
        scratch.actor_in.clear();
        scratch
            .actor_in
            .extend_from_slice(&scratch.actor_replay.obs);
        scratch.actor_in.extend_from_slice(&scratch.actor_demo.obs);
        let pi = nets
            .actor
            .forward(&scratch.actor_in, rows, &mut scratch.ws_actor);

        // Critic rows: [s, pi(s)] for every actor row, then [s_D, a_D] where the BC term compares Q.
        scratch.q_in.clear();
        stack(&mut scratch.q_in, &scratch.actor_in, pi);
        let q_rows = if bc.compares_q() {
            stack(
                &mut scratch.q_in,
                &scratch.actor_demo.obs,
                &scratch.actor_demo.action,
            );
            rows + n_demo
        } else {
            rows
        };
        let q = nets
            .critic
            .forward(&scratch.q_in, q_rows, &mut scratch.ws_critic_pi);

        // -mean_{B_R} Q(s, pi(s)): its gradient flows through Q.
        let mut actor_loss =
            -(q[..n_replay].iter().map(|&v| v as f64).sum::<f64>()) / n_replay.max(1) as f64;
        scratch.d_q.clear();
        scratch.d_q.resize(rows, 0.0);
        scratch.d_q[..n_replay].fill(-1.0 / n_replay.max(1) as f32);
        scratch.d_action.clear();
        scratch.d_action.resize(rows * ACT_DIM, 0.0);
        let lambda = cfg.lambda_bc as f32;
        let bc_sum = bc_gradient(
            bc,
            lambda,
            BcRows {
                q_pi: &q[n_replay..rows],
                q_demo: q.get(rows..).unwrap_or(&[]),
                pi: &pi[n_replay * ACT_DIM..],
                a_demo: &scratch.actor_demo.action,
            },
            &mut scratch.d_q[n_replay..],
            &mut scratch.d_action[n_replay * ACT_DIM..],
        );
        let bc_loss = if n_demo > 0 {
            lambda as f64 * bc_sum / n_demo as f64
        } else {
            0.0
        };
        actor_loss += bc_loss;

        // dL/da through the frozen critic, then into the actor.
        let d_in = nets
            .critic
            .input_grad(&scratch.d_q, &mut scratch.ws_critic_pi);
        for (i, row) in d_in.chunks_exact(OBS_DIM + ACT_DIM).enumerate() {
            for k in 0..ACT_DIM {
                scratch.d_action[i * ACT_DIM + k] += row[OBS_DIM + k];
            }
        }
        scratch.actor_grad.clear();
        scratch.actor_grad.resize(nets.actor.num_params(), 0.0);
        nets.actor.backward(
            &scratch.d_action,
            &mut scratch.ws_actor,
            &mut scratch.actor_grad,
        );
        nets.actor_opt
            .step(nets.actor.params_mut(), &scratch.actor_grad);
        (actor_loss, bc_loss)
    }
}

/// One Adam step of a critic towards `labels` (squared error); returns the loss
/// and the mean Q over the rows.
fn regress(
    critic: &mut Mlp,
    opt: &mut Adam,
    input: &[f32],
    labels: &[f32],
    ws: &mut Workspace,
    d_q: &mut Vec<f32>,
    grad: &mut Vec<f32>,
) -> (f64, f64) {
    let n = labels.len();
    let q = critic.forward(input, n, ws);
    let (mut loss, mut mean_q) = (0.0f64, 0.0f64);
    d_q.clear();
    for (q_i, label_i) in q.iter().zip(labels) {
        let e = q_i - label_i;
        loss += (e * e) as f64;
        mean_q += *q_i as f64;
        d_q.push(2.0 * e / n as f32);
    }
    grad.clear();
    grad.resize(critic.num_params(), 0.0);
    critic.backward(d_q, ws, grad);
    opt.step(critic.params_mut(), grad);
    (loss / n as f64, mean_q / n as f64)
}

/// The demo rows of the actor step.
struct BcRows<'a> {
    /// Q(s_D, pi(s_D)).
    q_pi: &'a [f32],
    /// Q(s_D, a_D), empty unless the term compares Q.
    q_demo: &'a [f32],
    /// pi(s_D), row-major.
    pi: &'a [f32],
    a_demo: &'a [f32],
}

/// The BC term summed over the demo rows (before lambda_BC / N_D), and its gradient:
/// into dL/dQ(s, pi(s)) for the implicit term, into dL/dpi(s) for the explicit ones.
fn bc_gradient(
    bc: BcTerm,
    lambda: f32,
    rows: BcRows,
    d_q: &mut [f32],
    d_action: &mut [f32],
) -> f64 {
    let n_demo = rows.q_pi.len();
    let mut sum = 0.0f64;
    for j in 0..n_demo {
        match bc {
            BcTerm::Implicit => {
                // Eq. (14)-(15): Q(s, a_D) is a constant here.
                let td = rows.q_demo[j] - rows.q_pi[j];
                let active = (td > 0.0) as u8 as f32;
                sum += (td * active) as f64;
                d_q[j] = -lambda * active / n_demo as f32;
            }
            BcTerm::Explicit | BcTerm::QFiltered => {
                let keep = match bc {
                    BcTerm::QFiltered => (rows.q_demo[j] > rows.q_pi[j]) as u8 as f32,
                    _ => 1.0,
                };
                for k in 0..ACT_DIM {
                    let e = rows.pi[j * ACT_DIM + k] - rows.a_demo[j * ACT_DIM + k];
                    sum += (keep * e * e) as f64;
                    d_action[j * ACT_DIM + k] = keep * 2.0 * lambda * e / n_demo as f32;
                }
            }
            BcTerm::None => {}
        }
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::config::Preset;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn transition(rng: &mut ChaCha8Rng, action: [f32; 3]) -> Transition {
        Transition {
            obs: std::array::from_fn(|_| rng.gen_range(-0.5..0.5)),
            action,
            reward: rng.gen_range(-1.0..0.0),
            next_obs: std::array::from_fn(|_| rng.gen_range(-0.5..0.5)),
            done: false,
        }
    }

    /// An agent and the hyperparameters of its updates.
    fn agent(kind: AgentKind) -> (Agent, AgentConfig) {
        let p = Preset::shipped("quick").unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let nets = Networks::new(&p.agent, 5.0, &mut rng).unwrap();
        (Agent::new(kind, nets), p.agent)
    }

    fn q(a: &Agent, s: &[f32; OBS_DIM], act: [f32; 3]) -> f32 {
        let mut x = s.to_vec();
        x.extend_from_slice(&act);
        a.nets.critic.forward(&x, 1, &mut Workspace::default())[0]
    }

    /// Demonstrations whose action is worse (under the critic) than the policy's,
    /// or better, at random states.
    fn demos(a: &mut Agent, rng: &mut ChaCha8Rng, better: bool) -> Vec<Transition> {
        let mut out = vec![];
        while out.len() < 32 {
            let t = transition(rng, [0.0; 3]);
            let pi = a.act(&t.obs.map(|v| v as f64)).map(|v| v as f32);
            let q_pi = q(a, &t.obs, pi);
            for _ in 0..50 {
                let cand: [f32; 3] = std::array::from_fn(|_| rng.gen_range(-5.0..5.0));
                if (q(a, &t.obs, cand) > q_pi) == better {
                    out.push(Transition { action: cand, ..t });
                    break;
                }
            }
        }
        out
    }

    #[test]
    fn ibc_term_is_zero_where_the_policy_beats_the_demonstration() {
        let (mut a, mut cfg) = agent(AgentKind::Ibc);
        cfg.critic_lr = 0.0;
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let worse = demos(&mut a, &mut rng, false);
        let mut replay = ReplayBuffer::new(100);
        replay.import_demos(&worse);
        // The same update without the IBC term (lambda_BC = 0) moves the actor identically.
        let mut plain = a.clone();
        let mut plain_cfg = cfg.clone();
        plain_cfg.lambda_bc = 0.0;
        let stats = a.update(&cfg, &replay, &worse, &mut ChaCha8Rng::seed_from_u64(9));
        plain.update(
            &plain_cfg,
            &replay,
            &worse,
            &mut ChaCha8Rng::seed_from_u64(9),
        );
        assert_eq!(stats.bc_loss, 0.0);
        assert_eq!(a.nets.actor.params(), plain.nets.actor.params());
        // A better demonstration makes the term positive and changes the update.
        let better = demos(&mut a, &mut rng, true);
        let mut b = a.clone();
        let stats = b.update(&cfg, &replay, &better, &mut ChaCha8Rng::seed_from_u64(9));
        assert!(stats.bc_loss > 0.0);
    }

    #[test]
    fn ibc_raises_q_of_the_policy_where_the_demonstration_is_better() {
        // Freeze learning of the critic (lr 0) and give the demo actions a higher Q:
        // the IBC term must push Q(s, pi(s)) up on the demo states.
        let (mut a, mut cfg) = agent(AgentKind::Ibc);
        cfg.critic_lr = 0.0;
        cfg.actor_lr = 1e-3;
        cfg.actor_replay_batch = 1;
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let states: Vec<_> = (0..32).map(|_| transition(&mut rng, [0.0; 3])).collect();
        // For each state pick the better of two extreme actions under the current critic.
        let demos: Vec<_> = states
            .iter()
            .map(|t| {
                let (lo, hi) = ([-5.0f32; 3], [5.0f32; 3]);
                let best = if q(&a, &t.obs, lo) > q(&a, &t.obs, hi) {
                    lo
                } else {
                    hi
                };
                Transition { action: best, ..*t }
            })
            .collect();
        let gap = |a: &mut Agent| -> f32 {
            demos
                .iter()
                .map(|t| {
                    let pi = a.act(&t.obs.map(|v| v as f64)).map(|v| v as f32);
                    (q(a, &t.obs, t.action) - q(a, &t.obs, pi)).max(0.0)
                })
                .sum()
        };
        let mut replay = ReplayBuffer::new(100);
        replay.import_demos(&demos);
        let before = gap(&mut a);
        assert!(before > 0.0);
        for _ in 0..200 {
            a.update(&cfg, &replay, &demos, &mut rng);
        }
        let after = gap(&mut a);
        assert!(after < 0.5 * before, "IBC gap {before} -> {after}");
    }

    #[test]
    fn targets_follow_by_polyak_averaging() {
        let (mut a, cfg) = agent(AgentKind::Demo);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let demos: Vec<_> = (0..64)
            .map(|_| transition(&mut rng, [1.0, -1.0, 0.5]))
            .collect();
        let mut replay = ReplayBuffer::new(100);
        replay.import_demos(&demos);
        let target_before = a.nets.actor_target.params().to_vec();
        a.update(&cfg, &replay, &[], &mut rng);
        let rho = cfg.polyak as f32;
        for ((t, b), s) in a
            .nets
            .actor_target
            .params()
            .iter()
            .zip(&target_before)
            .zip(a.nets.actor.params())
        {
            assert!((t - (rho * b + (1.0 - rho) * s)).abs() < 1e-6);
        }
    }

    #[test]
    fn nonpositive_target_clip_caps_the_labels_at_zero() {
        // A critic (and its target) that says Q = +50 everywhere, rewards in [-1, 0]:
        // Eq. (6) labels are near 49, the clipped ones exactly 0.
        let critic_loss = |clip: TargetClip| {
            let (mut a, mut cfg) = agent(AgentKind::Demo);
            cfg.target_clip = clip;
            for net in [&mut a.nets.critic, &mut a.nets.critic_target] {
                let n = net.num_params();
                let p = net.params_mut();
                p[..n - 1].fill(0.0);
                p[n - 1] = 50.0;
            }
            let mut rng = ChaCha8Rng::seed_from_u64(4);
            let demos: Vec<_> = (0..64).map(|_| transition(&mut rng, [0.0; 3])).collect();
            let mut replay = ReplayBuffer::new(100);
            replay.import_demos(&demos);
            a.update(&cfg, &replay, &[], &mut rng).critic_loss
        };
        let plain = critic_loss(TargetClip::None);
        let clipped = critic_loss(TargetClip::Nonpositive);
        assert!(
            plain < 4.0,
            "Eq. (6): (50 - (r + 0.99 * 50))^2 <= 2.25, got {plain}"
        );
        assert!(
            (clipped - 2500.0).abs() < 1e-3,
            "clipped: 50^2, got {clipped}"
        );
    }

    #[test]
    fn the_critic_fits_terminal_rewards_and_the_actor_climbs_it() {
        // Every transition terminal: the critic's label is the reward itself, here
        // the best at action (1, -1, 0.5); the actor must move towards that action.
        let mut p = Preset::shipped("quick").unwrap();
        p.agent.critic_hidden = vec![64, 64];
        let nets = Networks::new(&p.agent, 5.0, &mut ChaCha8Rng::seed_from_u64(7)).unwrap();
        let mut a = Agent::new(AgentKind::Demo, nets);
        let mut cfg = p.agent;
        cfg.critic_lr = 3e-3;
        cfg.actor_lr = 1e-3;
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let best = [1.0f32, -1.0, 0.5];
        let data: Vec<_> = (0..2000)
            .map(|_| {
                let action: [f32; 3] = std::array::from_fn(|_| rng.gen_range(-5.0..5.0));
                let cost: f32 = (0..3).map(|k| (action[k] - best[k]).powi(2)).sum();
                let t = transition(&mut rng, action);
                Transition {
                    obs: [0.0; OBS_DIM],
                    reward: -cost,
                    done: true,
                    ..t
                }
            })
            .collect();
        let mut replay = ReplayBuffer::new(4000);
        for t in &data {
            replay.push(*t);
        }
        let initial = (0..3)
            .map(|k| (a.act(&[0.0; OBS_DIM])[k] - best[k] as f64).powi(2))
            .sum::<f64>();
        let first = a.update(&cfg, &replay, &[], &mut rng);
        let mut last = first;
        for _ in 0..4000 {
            last = a.update(&cfg, &replay, &[], &mut rng);
        }
        assert!(
            last.critic_loss < 0.05 * first.critic_loss,
            "{} -> {}",
            first.critic_loss,
            last.critic_loss
        );
        // The action's true cost falls well below both the initial policy's and a random action's (~28).
        let cost = |pi: [f64; 3]| {
            (0..3)
                .map(|k| (pi[k] - best[k] as f64).powi(2))
                .sum::<f64>()
        };
        let after = cost(a.act(&[0.0; OBS_DIM]));
        assert!(
            after < 0.5 && after < 0.5 * initial,
            "cost {initial} -> {after}"
        );
    }

    #[test]
    fn agent_names_parse() {
        for k in AgentKind::ALL {
            assert_eq!(k.name().parse::<AgentKind>().unwrap(), k);
        }
        assert!("sac"
            .parse::<AgentKind>()
            .unwrap_err()
            .contains("expected one of"));
    }

    #[test]
    fn a_twin_critic_takes_the_smaller_target_value() {
        // Both source critics output 0, the first target says +50 everywhere and
        // the second -10: the labels are r + 0.99 * -10, not r + 0.99 * 50.
        let critic_loss = |twin: bool| {
            let p = Preset::shipped("quick").unwrap();
            let mut cfg = p.agent.clone();
            cfg.twin_critic = twin;
            let nets = Networks::new(&cfg, 5.0, &mut ChaCha8Rng::seed_from_u64(7)).unwrap();
            let mut a = Agent::new(AgentKind::Demo, nets);
            let constant = |net: &mut Mlp, value: f32| {
                let n = net.num_params();
                let p = net.params_mut();
                p[..n - 1].fill(0.0);
                p[n - 1] = value;
            };
            constant(&mut a.nets.critic, 0.0);
            constant(&mut a.nets.critic_target, 50.0);
            if let Some(t) = a.nets.twin.as_mut() {
                constant(&mut t.critic, 0.0);
                constant(&mut t.critic_target, -10.0);
            }
            let mut rng = ChaCha8Rng::seed_from_u64(4);
            let demos: Vec<_> = (0..64).map(|_| transition(&mut rng, [0.0; 3])).collect();
            let mut replay = ReplayBuffer::new(100);
            replay.import_demos(&demos);
            a.update(&cfg, &replay, &[], &mut rng).critic_loss
        };
        let single = critic_loss(false);
        let twin = critic_loss(true);
        // Rewards in [-1, 0]: labels in [49.5 - 1, 49.5] and [-9.9 - 1, -9.9].
        assert!(
            (48.5f64.powi(2)..=49.5f64.powi(2)).contains(&single),
            "{single}"
        );
        assert!((9.9f64.powi(2)..=10.9f64.powi(2)).contains(&twin), "{twin}");
    }

    #[test]
    fn the_reward_scale_scales_the_critics_labels() {
        // Critic and target output 0: the labels are scale * r, and the loss (their
        // mean square on the same batch) scales with the square.
        let critic_loss = |scale: f64| {
            let p = Preset::shipped("quick").unwrap();
            let mut cfg = p.agent.clone();
            cfg.reward_scale = scale;
            let nets = Networks::new(&cfg, 5.0, &mut ChaCha8Rng::seed_from_u64(7)).unwrap();
            let mut a = Agent::new(AgentKind::Demo, nets);
            for net in [&mut a.nets.critic, &mut a.nets.critic_target] {
                net.params_mut().fill(0.0);
            }
            let mut rng = ChaCha8Rng::seed_from_u64(4);
            let demos: Vec<_> = (0..64).map(|_| transition(&mut rng, [0.0; 3])).collect();
            let mut replay = ReplayBuffer::new(100);
            replay.import_demos(&demos);
            a.update(&cfg, &replay, &[], &mut rng).critic_loss
        };
        let (one, ten) = (critic_loss(1.0), critic_loss(10.0));
        assert!(one > 0.01, "{one}");
        assert!((ten / one - 100.0).abs() < 1e-3, "{one} {ten}");
    }

    #[test]
    fn the_second_critic_is_drawn_after_the_others_and_checked() {
        let p = Preset::shipped("quick").unwrap();
        let mut cfg = p.agent.clone();
        let plain = Networks::new(&cfg, 5.0, &mut ChaCha8Rng::seed_from_u64(7)).unwrap();
        cfg.twin_critic = true;
        let mut twin = Networks::new(&cfg, 5.0, &mut ChaCha8Rng::seed_from_u64(7)).unwrap();
        assert_eq!(twin.actor, plain.actor);
        assert_eq!(twin.critic, plain.critic);
        let second = twin.twin.as_ref().unwrap();
        assert_ne!(second.critic, plain.critic);
        assert!(twin.validate().is_ok());
        // A checkpoint without the second critic reads as before.
        let json = serde_json::to_string(&plain).unwrap();
        assert!(!json.contains("twin"));
        twin.twin.as_mut().unwrap().critic_target = Mlp::new(
            &[13, 4, 1],
            Output::Linear,
            &mut ChaCha8Rng::seed_from_u64(1),
        )
        .unwrap();
        assert!(twin.validate().unwrap_err().contains("second critic"));
    }
}
