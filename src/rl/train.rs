//! Algorithm 1: training an IBC-DMP agent (and its variants), one episode at a time.

use crate::rl::agent::replay::ReplayBuffer;
use crate::rl::agent::{Agent, AgentKind, Networks, UpdateStats};
use crate::rl::config::Preset;
use crate::rl::policy::Policy;
use crate::rl::task::{self, Env, Scene};
use crate::rl::transition::Transition;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::time::Instant;

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("agent {agent} needs demonstration transitions, but the demonstration set is empty")]
    NoDemonstrations { agent: AgentKind },
    #[error("cannot build the networks: {0}")]
    Networks(#[from] crate::rl::nn::NnError),
    #[error(transparent)]
    Scene(#[from] task::SceneError),
    #[error("training diverged in episode {episode}: {what} is not finite; the last good checkpoint is kept")]
    Diverged { episode: usize, what: String },
}

/// Every reward is a cost (at most 0), so no return is above 0: a critic whose
/// mean Q is far above it has run away (overestimation feeding on itself).
/// Early in training a mean Q of about +1 is common (the quick preset's run
/// in tests/browser.rs reached 1.2) and passes; the runaway was +910.
const MEAN_Q_MOST: f64 = 10.0;

/// Whether the critic learns from the paper's Eq. (6) as printed (no cap on
/// its labels, one critic): its overestimation is then expected (D7).
pub fn paper_critic(agent: &crate::rl::config::AgentConfig) -> bool {
    agent.target_clip == crate::rl::config::TargetClip::None && !agent.twin_critic
}

/// What a mean Q far above 0 means for the critic of `agent`, if it is.
/// Under Eq. (6) as printed it is the overestimation D7 measured as harmless,
/// and said as such; with a cap or a twin critic it is a runaway, with advice.
pub fn runaway(mean_q: f64, agent: &crate::rl::config::AgentConfig) -> Option<String> {
    if mean_q <= MEAN_Q_MOST {
        return None;
    }
    Some(if paper_critic(agent) {
        format!(
            "mean Q {mean_q:.1} is above 0, the largest return possible: Eq. (6)'s overestimation, expected under this preset (docs/deviations.md D7: it reached the thousands in the study without spoiling the policy; capping it made every score worse)"
        )
    } else {
        format!(
            "mean Q {mean_q:.1} is far above 0, the largest return possible (every reward is a cost), though the critic's labels are capped or twinned: the critic is running away; lower the critic's learning rate"
        )
    })
}

/// One event per training episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeEvent {
    /// 1-based episode number.
    pub episode: usize,
    pub l_ar: f64,
    #[serde(rename = "return")]
    pub total_reward: f64,
    pub final_error: f64,
    pub collided: bool,
    pub steps: usize,
    /// Means over this episode's gradient updates (absent before the first update).
    pub critic_loss: Option<f64>,
    pub actor_loss: Option<f64>,
    pub bc_loss: Option<f64>,
    pub mean_q: Option<f64>,
    pub updates: usize,
    pub replay_size: usize,
    pub demo_size: usize,
    /// Share of the replay buffer that is still demonstration data (DIR).
    pub replay_demo_share: f64,
    pub updates_per_s: f64,
    pub total_steps: usize,
    /// Training looks wrong though nothing is NaN yet (`runaway`), in words.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warning: Option<String>,
}

/// Everything a run needs to continue exactly where it stopped: what a checkpoint
/// holds. Built on demand from the trainer (borrowed), or read back (owned).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot<'a> {
    pub preset: Cow<'a, Preset>,
    pub kind: AgentKind,
    pub seed: u64,
    /// Episodes completed.
    pub episode: usize,
    pub total_steps: usize,
    pub nets: Cow<'a, Networks>,
    /// Stored beside the JSON, in binary (checkpoint.rs).
    #[serde(skip)]
    pub replay: Cow<'a, ReplayBuffer>,
    #[serde(skip)]
    pub demo_buffer: Cow<'a, [Transition]>,
    pub rng_scene: Cow<'a, ChaCha8Rng>,
    pub rng_noise: Cow<'a, ChaCha8Rng>,
    pub rng_batch: Cow<'a, ChaCha8Rng>,
    /// The events so far (the L-AR curve).
    pub history: Cow<'a, [EpisodeEvent]>,
}

impl Default for ReplayBuffer {
    fn default() -> Self {
        ReplayBuffer::new(1)
    }
}

/// Independent random streams, so that e.g. a batch size does not change the scenes.
fn stream(seed: u64, id: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(id);
    rng
}

/// A training run in memory. The agent owns the networks, the trainer the
/// buffers, the random streams and the one preset.
pub struct Trainer {
    preset: Preset,
    seed: u64,
    episode: usize,
    total_steps: usize,
    agent: Agent,
    replay: ReplayBuffer,
    demo_buffer: Vec<Transition>,
    rng_scene: ChaCha8Rng,
    rng_noise: ChaCha8Rng,
    rng_batch: ChaCha8Rng,
    history: Vec<EpisodeEvent>,
}

impl Trainer {
    /// Algorithm 1, lines 1-3: fill the buffers, initialise the networks.
    pub fn new(
        preset: &Preset,
        kind: AgentKind,
        seed: u64,
        demos: &[Transition],
    ) -> Result<Trainer, TrainError> {
        let cfg = &preset.agent;
        let mut rng_init = stream(seed, 0);
        let needs_demos = kind.uses_demo_buffer() || kind.imports_demos();
        if needs_demos && demos.is_empty() {
            return Err(TrainError::NoDemonstrations { agent: kind });
        }
        // Line 1: N_D demonstration transitions, shuffled, into both buffers.
        let mut drawn: Vec<Transition> = demos.to_vec();
        drawn.shuffle(&mut rng_init);
        drawn.truncate(cfg.demo_size);
        let mut replay = ReplayBuffer::new(cfg.replay_size);
        match kind {
            AgentKind::Ddpg => {
                // As many as DIR would import.
                let count = if demos.is_empty() {
                    cfg.demo_size
                } else {
                    drawn.len()
                };
                for t in random_transitions(preset, count, &mut rng_init)? {
                    replay.push(t);
                }
            }
            _ => replay.import_demos(&drawn),
        }
        let demo_buffer = if kind.uses_demo_buffer() {
            drawn
        } else {
            Vec::new()
        };
        // Lines 2-3.
        let nets = Networks::new(cfg, preset.dmp.action_limit, &mut rng_init)?;
        Ok(Trainer {
            preset: preset.clone(),
            seed,
            episode: 0,
            total_steps: 0,
            agent: Agent::new(kind, nets),
            replay,
            demo_buffer,
            rng_scene: stream(seed, 1),
            rng_noise: stream(seed, 2),
            rng_batch: stream(seed, 3),
            history: Vec::new(),
        })
    }

    /// Continues from a checkpoint's snapshot.
    pub fn resume(s: Snapshot) -> Trainer {
        Trainer {
            preset: s.preset.into_owned(),
            seed: s.seed,
            episode: s.episode,
            total_steps: s.total_steps,
            agent: Agent::new(s.kind, s.nets.into_owned()),
            replay: s.replay.into_owned(),
            demo_buffer: s.demo_buffer.into_owned(),
            rng_scene: s.rng_scene.into_owned(),
            rng_noise: s.rng_noise.into_owned(),
            rng_batch: s.rng_batch.into_owned(),
            history: s.history.into_owned(),
        }
    }

    /// The state as it is now, for a checkpoint.
    pub fn snapshot(&self) -> Snapshot<'_> {
        Snapshot {
            preset: Cow::Borrowed(&self.preset),
            kind: self.agent.kind,
            seed: self.seed,
            episode: self.episode,
            total_steps: self.total_steps,
            nets: Cow::Borrowed(&self.agent.nets),
            replay: Cow::Borrowed(&self.replay),
            demo_buffer: Cow::Borrowed(&self.demo_buffer),
            rng_scene: Cow::Borrowed(&self.rng_scene),
            rng_noise: Cow::Borrowed(&self.rng_noise),
            rng_batch: Cow::Borrowed(&self.rng_batch),
            history: Cow::Borrowed(&self.history),
        }
    }

    pub fn preset(&self) -> &Preset {
        &self.preset
    }

    pub fn kind(&self) -> AgentKind {
        self.agent.kind
    }

    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Episodes completed.
    pub fn episode(&self) -> usize {
        self.episode
    }

    /// One event per completed episode.
    pub fn history(&self) -> &[EpisodeEvent] {
        &self.history
    }

    /// The current deterministic policy.
    pub fn policy(&self) -> Policy {
        Policy::new(
            self.agent.kind,
            &self.preset,
            self.episode,
            self.agent.nets.actor.clone(),
        )
    }

    /// Wall times (s) of `timed` gradient updates after `warmup` untimed ones.
    pub fn time_updates(&mut self, warmup: usize, timed: usize) -> Vec<f64> {
        let cfg = &self.preset.agent;
        for _ in 0..warmup {
            self.agent
                .update(cfg, &self.replay, &self.demo_buffer, &mut self.rng_batch);
        }
        (0..timed)
            .map(|_| {
                let t = Instant::now();
                self.agent
                    .update(cfg, &self.replay, &self.demo_buffer, &mut self.rng_batch);
                t.elapsed().as_secs_f64()
            })
            .collect()
    }

    /// Skips the update_after warm-up, so that every episode carries its updates (benchmarks).
    pub fn skip_warmup(&mut self) {
        self.total_steps = self.total_steps.max(self.preset.agent.update_after);
    }

    /// Changes hyperparameters between episodes (validated by the caller).
    pub fn set_preset(&mut self, preset: Preset) {
        self.preset = preset;
    }

    /// Algorithm 1, lines 4-23, for one episode i.
    pub fn run_episode(&mut self) -> Result<EpisodeEvent, TrainError> {
        self.run_episode_traced().map(|(event, _)| event)
    }

    /// One episode, with the path it took (for the views).
    pub fn run_episode_traced(&mut self) -> Result<(EpisodeEvent, TrainingPath), TrainError> {
        let p = &self.preset;
        let cfg = &p.agent;
        let noise =
            Normal::new(0.0, cfg.action_noise_variance.sqrt()).expect("variance validated >= 0");
        let limit = p.dmp.action_limit;
        let started = Instant::now();
        // Line 5: sample x_i, x_b, x_g. Line 6: s_0 = X_0.
        let scene = task::sample_scene(&p.task, &p.task.train, &mut self.rng_scene)?;
        let mut env = Env::new(p, scene);
        let mut rewards = Vec::with_capacity(p.dmp.steps);
        let mut collided = false;
        let x0 = env.state().x;
        let mut positions = Vec::with_capacity(p.dmp.steps + 1);
        positions.push([x0[0] as f32, x0[1] as f32, x0[2] as f32]);
        let mut sum = UpdateStats::default();
        let mut updates = 0usize;
        while !env.is_done() {
            // Line 8: observe s_t. Line 9: a_t = pi(s_t) + eps_t.
            let s = env.observation();
            let a: [f64; 3] = if self.total_steps < cfg.start_steps {
                // Spinning Up's start_steps: uniform exploration first.
                std::array::from_fn(|_| self.rng_noise.gen_range(-limit..=limit))
            } else {
                let pi = self.agent.act(&s);
                std::array::from_fn(|k| {
                    (pi[k] + noise.sample(&mut self.rng_noise)).clamp(-limit, limit)
                })
            };
            // Lines 10-12: DMP update, s'_t, r_t, d_t.
            let step = env.step(a);
            rewards.push(step.reward);
            collided |= step.collided;
            let x = env.state().x;
            positions.push([x[0] as f32, x[1] as f32, x[2] as f32]);
            // Line 13: store {s, a, s', r, d}.
            self.replay.push(Transition::from_step(&s, &step));
            self.total_steps += 1;
            // Lines 14-21: UPDATE every `update_every` steps from `update_after` on,
            // as many updates as steps (Spinning Up).
            if self.total_steps >= cfg.update_after
                && self.total_steps.is_multiple_of(cfg.update_every)
            {
                for _ in 0..cfg.update_every {
                    let u = self.agent.update(
                        cfg,
                        &self.replay,
                        &self.demo_buffer,
                        &mut self.rng_batch,
                    );
                    sum.critic_loss += u.critic_loss;
                    sum.actor_loss += u.actor_loss;
                    sum.bc_loss += u.bc_loss;
                    sum.mean_q += u.mean_q;
                    updates += 1;
                }
            }
        }
        self.episode += 1;
        let episode = self.episode;
        let mean = |v: f64| (updates > 0).then(|| v / updates as f64);
        let end = env.state().x;
        let event = EpisodeEvent {
            episode,
            l_ar: task::l_ar(&rewards),
            total_reward: rewards.iter().sum(),
            final_error: (end - crate::rl::dmp::Vec3::from(scene.goal)).norm(),
            collided,
            steps: rewards.len(),
            critic_loss: mean(sum.critic_loss),
            actor_loss: mean(sum.actor_loss),
            bc_loss: mean(sum.bc_loss),
            mean_q: mean(sum.mean_q),
            updates,
            replay_size: self.replay.len(),
            demo_size: self.demo_buffer.len(),
            replay_demo_share: self.replay.demo_share(),
            updates_per_s: updates as f64 / started.elapsed().as_secs_f64().max(1e-9),
            total_steps: self.total_steps,
            warning: mean(sum.mean_q).and_then(|q| runaway(q, &self.preset.agent)),
        };
        // Divergence guard.
        let losses = [
            event.critic_loss,
            event.actor_loss,
            event.bc_loss,
            event.mean_q,
        ];
        if losses.iter().flatten().any(|v| !v.is_finite()) {
            return Err(TrainError::Diverged {
                episode,
                what: "a loss".into(),
            });
        }
        if !self.agent.nets.all_finite() {
            return Err(TrainError::Diverged {
                episode,
                what: "a network weight".into(),
            });
        }
        self.history.push(event.clone());
        let path = TrainingPath {
            episode,
            scene,
            positions,
            l_ar: event.l_ar,
            collided,
        };
        Ok((event, path))
    }
}

/// Where one training episode went (with exploration noise), for drawing.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingPath {
    pub episode: usize,
    pub scene: Scene,
    pub positions: Vec<[f32; 3]>,
    pub l_ar: f64,
    pub collided: bool,
}

/// DDPG-DMP's replay initialisation: training-domain episodes under uniformly sampled actions.
pub fn random_transitions(
    preset: &Preset,
    count: usize,
    rng: &mut impl Rng,
) -> Result<Vec<Transition>, task::SceneError> {
    let limit = preset.dmp.action_limit;
    let mut out = Vec::with_capacity(count);
    while out.len() < count {
        let scene = task::sample_scene(&preset.task, &preset.task.train, rng)?;
        let mut env = Env::new(preset, scene);
        while !env.is_done() && out.len() < count {
            let s = env.observation();
            let a: [f64; 3] = std::array::from_fn(|_| rng.gen_range(-limit..=limit));
            let step = env.step(a);
            out.push(Transition::from_step(&s, &step));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Demonstrations for tests: a simple arc-around controller's transitions.
    pub(crate) fn test_demos(preset: &Preset, n: usize) -> Vec<Transition> {
        let mut rng = ChaCha8Rng::seed_from_u64(99);
        let mut out = Vec::new();
        while out.len() < n {
            let scene = task::sample_scene(&preset.task, &preset.task.train, &mut rng).unwrap();
            let mut env = Env::new(preset, scene);
            while !env.is_done() {
                let s = env.observation();
                // Push sideways, away from the obstacle, early in the episode.
                let away = [s[6], s[7], 0.5];
                let a = away.map(|v| (v * 40.0).clamp(-5.0, 5.0));
                let step = env.step(a);
                out.push(Transition::from_step(&s, &step));
            }
        }
        out
    }

    #[test]
    fn a_short_run_on_the_quick_preset_raises_l_ar() {
        let p = Preset::shipped("quick").unwrap();
        let demos =
            crate::rl::demo::build(&crate::rl::demo::shipped_trials().unwrap(), &p).transitions;
        let mut t = Trainer::new(&p, AgentKind::Ibc, 1, &demos).unwrap();
        let l: Vec<f64> = (0..16).map(|_| t.run_episode().unwrap().l_ar).collect();
        let first = l[..3].iter().sum::<f64>() / 3.0;
        let mut late = l[9..].to_vec();
        late.sort_by(f64::total_cmp);
        let median = late[late.len() / 2];
        assert!(
            median > first + 1.0,
            "first {first:.2}, late median {median:.2}: {l:?}"
        );
    }

    #[test]
    fn divergence_stops_the_run_with_a_clear_error() {
        let p = Preset::shipped("quick").unwrap();
        let mut t = Trainer::new(&p, AgentKind::Demo, 1, &test_demos(&p, 2000)).unwrap();
        t.run_episode().unwrap();
        let mut wild = p.clone();
        wild.agent.critic_lr = 1e30;
        wild.agent.actor_lr = 1e30;
        t.set_preset(wild);
        let err = (0..5)
            .find_map(|_| t.run_episode().err())
            .expect("diverges");
        assert!(matches!(err, TrainError::Diverged { .. }), "{err}");
        assert!(err.to_string().contains("not finite"), "{err}");
        // The failed episode is not in the history.
        assert!(t.history().len() < t.episode());
    }

    #[test]
    fn same_preset_and_seed_give_identical_runs() {
        let p = Preset::shipped("quick").unwrap();
        let demos = test_demos(&p, 2000);
        let run = |seed| {
            let mut t = Trainer::new(&p, AgentKind::Ibc, seed, &demos).unwrap();
            (0..3)
                .map(|_| t.run_episode().unwrap().l_ar)
                .collect::<Vec<_>>()
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5), run(6));
    }

    #[test]
    fn start_steps_explore_uniformly_then_the_policy_takes_over() {
        let mut p = Preset::shipped("quick").unwrap();
        p.agent.start_steps = 100;
        let demos = test_demos(&p, 5000);
        let mut t = Trainer::new(&p, AgentKind::Ibc, 1, &demos).unwrap();
        t.run_episode().unwrap();
        let all = t.replay.transitions();
        let episode: Vec<[f32; 3]> = all[all.len() - 250..].iter().map(|x| x.action).collect();
        let mean_abs = |a: &[[f32; 3]]| {
            a.iter().flatten().map(|v| v.abs() as f64).sum::<f64>() / (3 * a.len()) as f64
        };
        // Uniform on [-5, 5]: mean |a| near 2.5; the untrained policy's, before any
        // update (update_after = 250), near 0 plus noise.
        let (uniform, policy) = (mean_abs(&episode[..100]), mean_abs(&episode[100..]));
        assert!((2.0..3.0).contains(&uniform), "{uniform}");
        assert!(policy < 1.0, "{policy}");
        // Off by default: the golden test below holds the bits of that.
        assert_eq!(Preset::shipped("paper").unwrap().agent.start_steps, 0);
    }

    #[test]
    fn ddpg_replay_starts_with_as_many_random_transitions_as_dir_imports() {
        let p = Preset::shipped("quick").unwrap();
        let demos = test_demos(&p, 5000);
        let ddpg = Trainer::new(&p, AgentKind::Ddpg, 1, &demos).unwrap();
        let demo = Trainer::new(&p, AgentKind::Demo, 1, &demos).unwrap();
        assert_eq!(ddpg.replay.len(), p.agent.demo_size);
        assert_eq!(demo.replay.len(), p.agent.demo_size);
        assert_eq!(ddpg.replay.demo_share(), 0.0);
        assert_eq!(demo.replay.demo_share(), 1.0);
        assert!(demo.demo_buffer.is_empty());
        let ibc = Trainer::new(&p, AgentKind::Ibc, 1, &demos).unwrap();
        assert_eq!(ibc.demo_buffer.len(), p.agent.demo_size);
        assert!(matches!(
            Trainer::new(&p, AgentKind::Ibc, 1, &[]),
            Err(TrainError::NoDemonstrations { .. })
        ));
    }
}

/// Bit-for-bit regression guard: refactors of the agent, trainer or session must
/// not change a single weight.
#[cfg(test)]
mod golden {
    use super::*;

    fn fingerprint(kind: AgentKind) -> u64 {
        let p = Preset::shipped("quick").unwrap();
        let demos =
            crate::rl::demo::build(&crate::rl::demo::shipped_trials().unwrap(), &p).transitions;
        let mut t = Trainer::new(&p, kind, 1, &demos).unwrap();
        let mut bits: Vec<u64> = Vec::new();
        for _ in 0..3 {
            let e = t.run_episode().unwrap();
            bits.extend(
                [
                    e.l_ar,
                    e.critic_loss.unwrap_or(0.0),
                    e.mean_q.unwrap_or(0.0),
                ]
                .map(f64::to_bits),
            );
        }
        let policy = t.policy();
        bits.extend(policy.actor.params().iter().map(|v| v.to_bits() as u64));
        bits.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
            (h ^ b).wrapping_mul(0x0000_0100_0000_01b3)
        })
    }

    #[test]
    fn three_quick_episodes_of_every_agent_are_bit_identical_to_the_recorded_ones() {
        let got: Vec<(AgentKind, u64)> = AgentKind::ALL
            .iter()
            .map(|&k| (k, fingerprint(k)))
            .collect();
        let want: [(AgentKind, u64); 5] = [
            (AgentKind::Ibc, 0x34ae2f1c10dfbaad),
            (AgentKind::Demo, 0x3fef0f003b7c4cf0),
            (AgentKind::Ddpg, 0xf98d5a7d811a91dd),
            (AgentKind::Ebc, 0xf7db1800470dcba4),
            (AgentKind::Qfilter, 0x028fcb2be4e21ca0),
        ];
        assert_eq!(got, want);
    }
}
