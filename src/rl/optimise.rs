//! A per-scene trajectory optimiser, the upper anchor of "how good could a path be
//! under this reward": the cross-entropy method over a smooth open-loop forcing
//! term (Gaussian radial basis functions in time, per axis), through the same
//! `task::rollout` and reward as training.

use crate::rl::config::Preset;
use crate::rl::task::{self, Episode, Scene};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptimiseConfig {
    /// Basis functions per axis over the episode.
    pub basis: usize,
    pub population: usize,
    /// The best this many of each population set the next distribution.
    pub elites: usize,
    pub iterations: usize,
    pub seed: u64,
}

impl Default for OptimiseConfig {
    fn default() -> Self {
        OptimiseConfig {
            basis: 10,
            population: 96,
            elites: 12,
            iterations: 80,
            seed: 0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Optimised {
    /// basis x 3 weights, axis-major.
    pub weights: Vec<f64>,
    pub episode: Episode,
    /// The best L-AR found after each iteration.
    pub l_ar_history: Vec<f64>,
    pub rollouts: usize,
}

/// The basis functions' values at every step of an episode of `steps`:
/// Gaussians spread evenly over it, phi_j(t / (T - 1)). The same for every
/// candidate of a search, so computed once for all of them.
pub struct Basis {
    basis: usize,
    /// steps x basis, step-major.
    phi: Vec<f64>,
}

impl Basis {
    pub fn new(basis: usize, steps: usize) -> Basis {
        let width = 1.0 / (basis.max(2) - 1) as f64;
        let phi = (0..steps)
            .flat_map(|t| {
                let s = t as f64 / (steps.max(2) - 1) as f64;
                (0..basis).map(move |j| {
                    let c = j as f64 * width;
                    (-0.5 * ((s - c) / width).powi(2)).exp()
                })
            })
            .collect();
        Basis { basis, phi }
    }

    /// f(t) = sum_j w_{k,j} phi_j(t): `weights` are basis x 3, axis-major.
    pub fn force(&self, weights: &[f64], t: usize) -> [f64; 3] {
        let phi = &self.phi[t * self.basis..(t + 1) * self.basis];
        std::array::from_fn(|k| {
            let w = &weights[k * self.basis..(k + 1) * self.basis];
            w.iter().zip(phi).fold(0.0, |f, (w, phi)| f + w * phi)
        })
    }
}

/// The episode of one weight vector, after the forces of `prefix` (`basis`
/// then spans the steps that remain).
pub fn rollout(
    preset: &Preset,
    scene: Scene,
    prefix: &[[f64; 3]],
    weights: &[f64],
    basis: &Basis,
) -> Episode {
    let mut t = 0;
    task::rollout(preset, scene, |_| {
        let f = prefix
            .get(t)
            .copied()
            .unwrap_or_else(|| basis.force(weights, t - prefix.len()));
        t += 1;
        f
    })
}

/// The cross-entropy method: sample a population from a diagonal Gaussian, keep the
/// elites, refit. Deterministic from `cfg.seed`; the best weights ever seen win.
pub fn optimise(preset: &Preset, scene: Scene, cfg: &OptimiseConfig) -> Optimised {
    optimise_after(preset, scene, &[], cfg, &|_| {})
}

/// `optimise` for the rest of an episode whose first forces are `prefix`: the best
/// path on from the state they lead to (the prefix's rewards are the same for every
/// candidate, so the whole episode's L-AR ranks them as the rest's would).
/// `progress` is told how many iterations are done after each.
pub fn optimise_after(
    preset: &Preset,
    scene: Scene,
    prefix: &[[f64; 3]],
    cfg: &OptimiseConfig,
    progress: &dyn Fn(usize),
) -> Optimised {
    let limit = preset.dmp.action_limit;
    let basis = Basis::new(cfg.basis, preset.dmp.steps.saturating_sub(prefix.len()));
    let done = std::cell::Cell::new(0);
    let search = cem(
        3 * cfg.basis,
        limit,
        cfg,
        |w| rollout(preset, scene, prefix, w, &basis).l_ar,
        |_| {
            done.set(done.get() + 1);
            progress(done.get());
            false
        },
    );
    Optimised {
        episode: rollout(preset, scene, prefix, &search.best, &basis),
        weights: search.best,
        l_ar_history: search.history,
        rollouts: search.rollouts,
    }
}

/// What the cross-entropy method found.
pub struct Search {
    pub best: Vec<f64>,
    pub best_score: f64,
    /// The best score after each iteration.
    pub history: Vec<f64>,
    pub rollouts: usize,
}

/// The cross-entropy method over `dims` weights, from N(0, `std0`): each
/// iteration samples `cfg.population` candidates, `score`s them (higher is
/// better) and refits to the elites; the best ever seen wins. It stops after
/// `cfg.iterations`, or earlier once `done(best score)` says so.
pub fn cem(
    dims: usize,
    std0: f64,
    cfg: &OptimiseConfig,
    mut score: impl FnMut(&[f64]) -> f64,
    done: impl Fn(f64) -> bool,
) -> Search {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut mean = vec![0.0; dims];
    let mut std = vec![std0; dims];
    let mut best = (f64::NEG_INFINITY, vec![0.0; dims]);
    let mut history = Vec::with_capacity(cfg.iterations);
    let mut rollouts = 0;
    let elites = cfg.elites.clamp(1, cfg.population.max(1));
    for _ in 0..cfg.iterations {
        let mut scored: Vec<(f64, Vec<f64>)> = (0..cfg.population.max(1))
            .map(|_| {
                let w: Vec<f64> = (0..dims)
                    .map(|i| {
                        let z: f64 = StandardNormal.sample(&mut rng);
                        mean[i] + std[i] * z
                    })
                    .collect();
                (score(&w), w)
            })
            .collect();
        rollouts += scored.len();
        scored.sort_by(|a, b| b.0.total_cmp(&a.0));
        if scored[0].0 > best.0 {
            best = scored[0].clone();
        }
        for i in 0..dims {
            let values: Vec<f64> = scored[..elites].iter().map(|(_, w)| w[i]).collect();
            let (m, s) = crate::util::stats::mean_std(&values);
            mean[i] = m;
            // A floor keeps the search from collapsing before it settles.
            std[i] = s.max(0.01 * std0);
        }
        history.push(best.0);
        if done(best.0) {
            break;
        }
    }
    Search {
        best: best.1,
        best_score: best.0,
        history,
        rollouts,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn the_optimiser_beats_zero_and_random_forces_and_repeats_itself() {
        let p = Preset::shipped("paper").unwrap();
        let scene = task::fixed_scene(&p.task);
        let cfg = OptimiseConfig {
            iterations: 25,
            ..OptimiseConfig::default()
        };
        let a = optimise(&p, scene, &cfg);
        let zero = task::rollout(&p, scene, |_| [0.0; 3]).l_ar;
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let random: Vec<f64> = (0..3 * cfg.basis)
            .map(|_| rng.gen_range(-5.0..5.0))
            .collect();
        let random = rollout(&p, scene, &[], &random, &Basis::new(cfg.basis, p.dmp.steps)).l_ar;
        assert!(
            a.episode.l_ar > zero + 1.0,
            "{} vs f = 0: {zero}",
            a.episode.l_ar
        );
        assert!(
            a.episode.l_ar > random + 1.0,
            "{} vs random: {random}",
            a.episode.l_ar
        );
        assert!(!a.episode.collided);
        assert!(a.l_ar_history.windows(2).all(|w| w[1] >= w[0]));
        assert_eq!(a.rollouts, 25 * 96);
        assert_eq!(optimise(&p, scene, &cfg), a);
        assert_ne!(
            optimise(&p, scene, &OptimiseConfig { seed: 1, ..cfg }).weights,
            a.weights
        );
    }

    #[test]
    fn after_a_prefix_the_optimiser_keeps_it_and_improves_on_what_follows() {
        let p = Preset::shipped("paper").unwrap();
        let scene = task::fixed_scene(&p.task);
        let cfg = OptimiseConfig {
            iterations: 15,
            ..OptimiseConfig::default()
        };
        // 10 steps pushing sideways, away from the goal, then free.
        let prefix = vec![[0.0, -2.0, 0.0]; 10];
        let after = optimise_after(&p, scene, &prefix, &cfg, &|_| {});
        let e = &after.episode;
        assert_eq!(e.steps(), p.dmp.steps);
        for (a, b) in e.actions[..10].iter().zip(&prefix) {
            assert_eq!(a, b);
        }
        let hold = task::rollout(&p, scene, {
            let mut t = 0;
            move |_| {
                t += 1;
                if t <= 10 {
                    [0.0, -2.0, 0.0]
                } else {
                    [0.0; 3]
                }
            }
        });
        assert!(
            e.l_ar > hold.l_ar + 1.0,
            "{} vs f = 0 after the prefix: {}",
            e.l_ar,
            hold.l_ar
        );
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let random: Vec<f64> = (0..3 * cfg.basis)
            .map(|_| rng.gen_range(-5.0..5.0))
            .collect();
        let basis = Basis::new(cfg.basis, p.dmp.steps - prefix.len());
        let random = rollout(&p, scene, &prefix, &random, &basis).l_ar;
        assert!(
            e.l_ar > random + 1.0,
            "{} vs random after the prefix: {random}",
            e.l_ar
        );
        // Told each iteration as it ends, 1 to 15 in order.
        let told = std::sync::Mutex::new(Vec::new());
        let again = optimise_after(&p, scene, &prefix, &cfg, &|k| told.lock().unwrap().push(k));
        assert_eq!(again, after);
        assert_eq!(told.into_inner().unwrap(), (1..=15).collect::<Vec<_>>());
        assert_eq!(
            optimise_after(&p, scene, &[], &cfg, &|_| {}),
            optimise(&p, scene, &cfg)
        );
    }

    /// The force as it was computed before the table: every basis value afresh at every step.
    fn recomputed_force(weights: &[f64], basis: usize, steps: usize, t: usize) -> [f64; 3] {
        let s = t as f64 / (steps.max(2) - 1) as f64;
        let width = 1.0 / (basis.max(2) - 1) as f64;
        let mut f = [0.0; 3];
        for j in 0..basis {
            let c = j as f64 * width;
            let phi = (-0.5 * ((s - c) / width).powi(2)).exp();
            for (k, fk) in f.iter_mut().enumerate() {
                *fk += weights[k * basis + j] * phi;
            }
        }
        f
    }

    #[test]
    fn the_basis_table_gives_the_recomputed_forces_to_the_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for (basis, steps) in [(10, 250), (10, 240), (1, 5), (7, 1), (3, 2)] {
            let weights: Vec<f64> = (0..3 * basis).map(|_| rng.gen_range(-5.0..5.0)).collect();
            let table = Basis::new(basis, steps);
            for t in 0..steps {
                let want = recomputed_force(&weights, basis, steps, t).map(f64::to_bits);
                assert_eq!(
                    table.force(&weights, t).map(f64::to_bits),
                    want,
                    "{basis} x {steps} at {t}"
                );
            }
        }
    }

    #[test]
    fn the_basis_covers_the_episode_and_weights_scale_it() {
        let w: Vec<f64> = (0..30).map(|i| if i < 10 { 1.0 } else { 0.0 }).collect();
        let basis = Basis::new(10, 250);
        for t in [0, 100, 249] {
            let f = basis.force(&w, t);
            assert!(f[0] > 0.9 && f[0] < 3.0, "{f:?} at {t}");
            assert_eq!((f[1], f[2]), (0.0, 0.0));
        }
    }
}
