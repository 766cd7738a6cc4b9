//! DAgger with the trajectory optimiser as the expert (beyond the paper; D13):
//! an actor fitted to the demonstrations by squared error is rolled out on the
//! demonstration scenes, and from a few steps of each rollout the optimiser gives
//! the best rest of the path from where the actor got to
//! (`optimise::optimise_after`). Those paths join the demonstrations, and the
//! actor is fitted on. The actor only serves the relabelling; training starts
//! from fresh networks on the demonstrations it leaves.

use crate::rl::agent::AgentKind;
use crate::rl::config::Preset;
use crate::rl::nn::{Adam, Mlp, Output};
use crate::rl::optimise::{optimise_after, OptimiseConfig};
use crate::rl::policy::Policy;
use crate::rl::task::{Episode, Scene};
use crate::rl::transition::{Transition, ACT_DIM, OBS_DIM};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The steps of a rollout from which the optimiser is asked for the rest.
pub const RELABEL_AT: [usize; 5] = [10, 25, 40, 60, 85];
/// Minibatches of 256 per fit.
pub const FIT_STEPS: usize = 40_000;

/// The optimiser of a relabelled path: 64 x 40 rollouts, a third of a full search.
pub fn relabel_config() -> OptimiseConfig {
    OptimiseConfig {
        population: 64,
        elites: 8,
        iterations: 40,
        ..OptimiseConfig::default()
    }
}

/// A fresh actor of the preset's shape, fitted to `demos`.
pub struct Imitator {
    pub actor: Mlp,
    opt: Adam,
    rng: ChaCha8Rng,
}

impl Imitator {
    pub fn new(preset: &Preset, seed: u64) -> Imitator {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut sizes = vec![OBS_DIM];
        sizes.extend(&preset.agent.actor_hidden);
        sizes.push(ACT_DIM);
        let limit = preset.dmp.action_limit as f32;
        let actor = Mlp::new(&sizes, Output::TanhScaled(limit), &mut rng)
            .expect("a validated preset's actor sizes");
        let opt = Adam::new(actor.num_params(), 1e-3);
        Imitator { actor, opt, rng }
    }

    /// `steps` Adam steps on minibatches of 256 drawn from `demos`; the squared
    /// error per sample (3 axes) over the last hundred or so.
    pub fn fit(&mut self, demos: &[Transition], steps: usize) -> f64 {
        let batch = 256;
        let mut ws = self.actor.workspace(batch);
        let (mut input, mut target, mut d_out) = (Vec::new(), Vec::new(), Vec::new());
        let mut grads = self.actor.zero_grads();
        let mut running = 0.0;
        for _ in 0..steps {
            input.clear();
            target.clear();
            for _ in 0..batch {
                let t = &demos[self.rng.gen_range(0..demos.len())];
                input.extend(t.obs);
                target.extend(t.action);
            }
            let out = self.actor.forward(&input, batch, &mut ws);
            d_out.clear();
            let mut loss = 0.0;
            for (o, a) in out.iter().zip(&target) {
                loss += ((o - a) * (o - a)) as f64;
                d_out.push(2.0 * (o - a) / batch as f32);
            }
            running = 0.99 * running + 0.01 * loss / batch as f64;
            grads.iter_mut().for_each(|g| *g = 0.0);
            self.actor.backward(&d_out, &mut ws, &mut grads);
            self.opt.step(self.actor.params_mut(), &grads);
        }
        running
    }

    pub fn policy(&self, preset: &Preset) -> Policy {
        Policy::new(AgentKind::Ebc, preset, 0, self.actor.clone())
    }
}

/// The optimiser's best rest of each rollout from the steps of `RELABEL_AT`, as
/// transitions from the state the rollout reached, in rollout order, on all cores.
pub fn relabel(preset: &Preset, rollouts: &[Episode], cfg: &OptimiseConfig) -> Vec<Transition> {
    let jobs: Vec<(&Episode, usize)> = rollouts
        .iter()
        .flat_map(|e| {
            RELABEL_AT
                .iter()
                .filter(|&&t| t < e.steps())
                .map(move |&t| (e, t))
        })
        .collect();
    crate::rl::eval::on_all_cores(&jobs, |&(e, t)| {
        let best = optimise_after(preset, e.scene, &e.actions[..t], cfg, &|_| {});
        super::transitions(preset, &best.episode).split_off(t)
    })
    .concat()
}

/// `rounds` of DAgger on `scenes`, from the demonstrations `demos` (the
/// optimiser's paths on them): the demonstrations with every relabelled path added.
pub fn dagger(
    preset: &Preset,
    scenes: &[Scene],
    mut demos: Vec<Transition>,
    rounds: usize,
    fit_steps: usize,
) -> Vec<Transition> {
    let mut clone = Imitator::new(preset, 0);
    let cfg = relabel_config();
    for _ in 0..rounds {
        clone.fit(&demos, fit_steps);
        let rollouts = clone.policy(preset).rollout_many(scenes);
        demos.extend(relabel(preset, &rollouts, &cfg));
    }
    demos
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::task;

    #[test]
    fn dagger_adds_the_optimisers_better_rest_of_each_rollout_from_where_it_got_to() {
        let p = Preset::shipped("robot").unwrap();
        let scenes = super::super::optimiser_scenes(&p, 2).unwrap();
        // Any demonstrations do to fit the imitator; these are f = 0.
        let base: Vec<Transition> = scenes
            .iter()
            .flat_map(|&s| super::super::transitions(&p, &task::rollout(&p, s, |_| [0.0; 3])))
            .collect();
        let out = dagger(&p, &scenes, base.clone(), 1, 200);
        assert_eq!(out[..base.len()], base[..]);
        let added = &out[base.len()..];
        let rests: Vec<usize> = RELABEL_AT.iter().map(|t| p.dmp.steps - t).collect();
        assert_eq!(added.len(), scenes.len() * rests.iter().sum::<usize>());

        // The same imitator's rollouts: each added path starts where they were at
        // its step, and does better from there on.
        let mut imitator = Imitator::new(&p, 0);
        imitator.fit(&base, 200);
        let rollouts = imitator.policy(&p).rollout_many(&scenes);
        let (mut relabelled, mut own) = (0.0, 0.0);
        let mut at = 0;
        for rollout in &rollouts {
            let steps = super::super::transitions(&p, rollout);
            for (&t, &len) in RELABEL_AT.iter().zip(&rests) {
                let path = &added[at..at + len];
                assert_eq!(path[0].obs, steps[t].obs, "step {t}");
                assert!(path.windows(2).all(|w| w[0].next_obs == w[1].obs));
                relabelled += path.iter().map(|s| s.reward as f64).sum::<f64>();
                own += steps[t..].iter().map(|s| s.reward as f64).sum::<f64>();
                at += len;
            }
        }
        assert!(
            relabelled > own,
            "{relabelled} against the imitator's {own}"
        );
        assert_eq!(dagger(&p, &scenes, base.clone(), 1, 200), out);
        assert_eq!(dagger(&p, &scenes, base.clone(), 0, 200), base);
    }
}
