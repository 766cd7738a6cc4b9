//! The multi-DoF dynamic movement primitive, Eq. (7), discretised as Eq. (8).
//! It knows nothing of rewards or obstacles: a state, a force, the next state.

use crate::rl::config::{DmpConfig, Formulation, GainNorm};
use nalgebra::{Matrix3, Vector3};

pub type Vec3 = Vector3<f64>;

/// The DMP's internal state: position, velocity and canonical variable zeta.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DmpState {
    pub x: Vec3,
    pub xd: Vec3,
    pub zeta: f64,
}

/// One DMP for a given start and goal.
#[derive(Debug, Clone)]
pub struct Dmp {
    formulation: Formulation,
    k_alpha: Matrix3<f64>,
    k_alpha_beta: Matrix3<f64>,
    tau: f64,
    omega: f64,
    dt: f64,
    action_limit: f64,
    start: Vec3,
    goal: Vec3,
    /// ||x_g - x_i||, the forcing term's gain.
    gain: f64,
}

impl Dmp {
    pub fn new(cfg: &DmpConfig, start: Vec3, goal: Vec3) -> Dmp {
        let k_alpha = Matrix3::from_fn(|i, j| cfg.k_alpha[i][j]);
        let k_beta = Matrix3::from_fn(|i, j| cfg.k_beta[i][j]);
        let span = goal - start;
        let gain = match cfg.gain_norm {
            GainNorm::L2 => span.norm(),
            GainNorm::Linf => span.amax(),
        };
        Dmp {
            formulation: cfg.formulation,
            k_alpha,
            k_alpha_beta: k_alpha * k_beta,
            tau: cfg.tau,
            omega: cfg.omega,
            dt: cfg.dt,
            action_limit: cfg.action_limit,
            start,
            goal,
            gain,
        }
    }

    /// x_0 = x_i, xd_0 = 0, zeta_0 = 1.
    pub fn start_state(&self) -> DmpState {
        DmpState {
            x: self.start,
            xd: Vec3::zeros(),
            zeta: 1.0,
        }
    }

    pub fn goal(&self) -> Vec3 {
        self.goal
    }

    pub fn start(&self) -> Vec3 {
        self.start
    }

    /// Clips each component of a force to [-limit, limit]; NaN becomes 0.
    #[inline]
    pub fn clip(&self, f: &Vec3) -> Vec3 {
        let l = self.action_limit;
        f.map(|v| if v.is_nan() { 0.0 } else { v.clamp(-l, l) })
    }

    /// Eq. (7): the acceleration under an (already clipped) force.
    #[inline]
    pub fn acceleration(&self, s: &DmpState, f: &Vec3) -> Vec3 {
        let spring = self.k_alpha_beta * (self.goal - s.x) - self.k_alpha * s.xd;
        let forcing = s.zeta * self.gain * f;
        match self.formulation {
            Formulation::Paper => (spring + forcing) / self.tau,
            Formulation::Reference => self.tau * spring + forcing,
        }
    }

    /// Eq. (8): one explicit Euler step (position with the old velocity). The force
    /// is clipped first; returns the next state and the acceleration used.
    #[inline]
    pub fn step(&self, s: &DmpState, f: &Vec3) -> (DmpState, Vec3) {
        let xdd = self.acceleration(s, &self.clip(f));
        let decay = match self.formulation {
            Formulation::Paper => self.dt / self.tau * self.omega,
            Formulation::Reference => self.tau * self.dt * self.omega,
        };
        let next = DmpState {
            x: s.x + self.dt * s.xd,
            xd: s.xd + self.dt * xdd,
            zeta: s.zeta - decay * s.zeta,
        };
        (next, xdd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::config::Preset;

    fn cfg(formulation: Formulation, dt: f64) -> DmpConfig {
        let mut c = Preset::shipped("paper").unwrap().dmp;
        c.formulation = formulation;
        c.dt = dt;
        c
    }

    /// Closed-form error e(t) = x(t) - x_g of e'' + c e' + k e = 0, e(0) = e0, e'(0) = 0.
    fn spring_damper(c: f64, k: f64, e0: f64, t: f64) -> f64 {
        let disc = c * c / 4.0 - k;
        if disc > 0.0 {
            let (r1, r2) = (-c / 2.0 + disc.sqrt(), -c / 2.0 - disc.sqrt());
            e0 * (r2 * (r1 * t).exp() - r1 * (r2 * t).exp()) / (r2 - r1)
        } else {
            let w = (-disc).sqrt();
            let s = c / 2.0;
            e0 * (-s * t).exp() * ((w * t).cos() + s / w * (w * t).sin())
        }
    }

    fn roll(dmp: &Dmp, steps: usize) -> Vec<DmpState> {
        let mut s = dmp.start_state();
        let mut out = vec![s];
        for _ in 0..steps {
            s = dmp.step(&s, &Vec3::zeros()).0;
            out.push(s);
        }
        out
    }

    #[test]
    fn zero_force_follows_the_closed_form_spring_damper_in_both_formulations() {
        // Reference: xdd = tau*Ka*Kb*e - tau*Ka*xd  ->  s^2 + 2.5 s + 3 (under-damped).
        // Paper:     xdd = (Ka*Kb*e - Ka*xd)/tau   ->  s^2 + 40 s + 48 (over-damped).
        for (form, c, k) in [
            (Formulation::Reference, 0.25 * 10.0, 0.25 * 12.0),
            (Formulation::Paper, 10.0 / 0.25, 12.0 / 0.25),
        ] {
            let dt = 1e-5;
            let start = Vec3::new(0.0, 0.0, 0.05);
            let goal = Vec3::new(0.3, 0.35, 0.08);
            let dmp = Dmp::new(&cfg(form, dt), start, goal);
            let steps = (3.0 / dt) as usize;
            let traj = roll(&dmp, steps);
            for i in (0..=steps).step_by(steps / 30) {
                let t = i as f64 * dt;
                for d in 0..3 {
                    let want = goal[d] + spring_damper(c, k, start[d] - goal[d], t);
                    let got = traj[i].x[d];
                    assert!(
                        (got - want).abs() < 2e-5,
                        "{form:?} t={t} d={d}: {got} vs {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn euler_error_shrinks_linearly_with_dt() {
        let start = Vec3::new(0.0, 0.0, 0.05);
        let goal = Vec3::new(0.3, 0.35, 0.08);
        let err = |dt: f64| {
            let dmp = Dmp::new(&cfg(Formulation::Reference, dt), start, goal);
            let steps = (1.0 / dt).round() as usize;
            let x = roll(&dmp, steps)[steps].x[0];
            (x - (goal[0] + spring_damper(2.5, 3.0, -0.3, 1.0))).abs()
        };
        let ratio = err(0.02) / err(0.01);
        assert!((1.8..2.2).contains(&ratio), "first-order ratio {ratio}");
    }

    #[test]
    fn zero_force_reaches_the_goal_within_the_episode() {
        for form in [Formulation::Reference, Formulation::Paper] {
            let c = cfg(form, 0.02);
            let goal = Vec3::new(0.3, 0.35, 0.08);
            let dmp = Dmp::new(&c, Vec3::new(0.0, 0.0, 0.05), goal);
            let last = roll(&dmp, c.steps)[c.steps];
            assert!(
                (last.x - goal).norm() < 0.01,
                "{form:?}: {}",
                (last.x - goal).norm()
            );
        }
    }

    #[test]
    fn canonical_variable_decays_at_the_formulations_rate() {
        let start = Vec3::zeros();
        let goal = Vec3::new(0.3, 0.0, 0.0);
        let paper = Dmp::new(&cfg(Formulation::Paper, 0.02), start, goal);
        let reference = Dmp::new(&cfg(Formulation::Reference, 0.02), start, goal);
        let z = |d: &Dmp| d.step(&d.start_state(), &Vec3::zeros()).0.zeta;
        assert!((z(&paper) - 0.52).abs() < 1e-12);
        assert!((z(&reference) - 0.97).abs() < 1e-12);
    }

    #[test]
    fn position_moves_with_the_old_velocity_and_forces_are_clipped() {
        let c = cfg(Formulation::Reference, 0.02);
        let dmp = Dmp::new(&c, Vec3::zeros(), Vec3::new(0.4, 0.0, 0.0));
        let (s1, xdd) = dmp.step(&dmp.start_state(), &Vec3::new(100.0, f64::NAN, -7.0));
        assert_eq!(s1.x, Vec3::zeros());
        // tau*Ka*Kb*0.4 + 1 * 0.4 * 5 on x; NaN -> 0 on y; -5 * 0.4 on z.
        assert!((xdd[0] - (0.25 * 12.0 * 0.4 + 0.4 * 5.0)).abs() < 1e-12);
        assert_eq!(xdd[1], 0.0);
        assert!((xdd[2] + 0.4 * 5.0).abs() < 1e-12);
        assert!((s1.xd - 0.02 * xdd).norm() < 1e-15);
    }

    #[test]
    fn gain_norm_selects_l2_or_linf() {
        let mut c = cfg(Formulation::Reference, 0.02);
        let span = Vec3::new(0.3, -0.4, 0.0);
        c.gain_norm = GainNorm::L2;
        assert!((Dmp::new(&c, Vec3::zeros(), span).gain - 0.5).abs() < 1e-12);
        c.gain_norm = GainNorm::Linf;
        assert!((Dmp::new(&c, Vec3::zeros(), span).gain - 0.4).abs() < 1e-12);
    }
}
