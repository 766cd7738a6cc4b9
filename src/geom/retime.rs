//! The time law a trajectory is executed with (docs/deviations.md, D15). The
//! DMP's own timing starts with a jump in acceleration and creeps onto its goal,
//! so stretching its time evenly until the jump fits the Gen3's limits makes
//! every move 2-3 times slower than it needs to be. The arm follows the DMP's
//! path instead (the same points, in the same order) as fast as the limits
//! allow: the speed along it capped by the speed limit and, on bends, by the
//! normal acceleration; speeding up and slowing down within the tangential
//! acceleration; at rest at both ends. Resampled every `dt`. Here too: the
//! `Limits` every path is checked and retimed under, and a path's `peaks`.

use super::distance;
use serde::{Deserialize, Serialize};

/// A retimed path longer than this many samples is left as it was.
const MAX_SAMPLES: usize = 100_000;

/// The limits every path is checked against before anything moves, and
/// retimed under (the stacking task's safety checks and the camera's scan).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    /// The table region the gripper may be over, widened by this margin (m).
    pub workspace_margin: f64,
    /// Lowest and highest gripper height (m).
    pub z: [f64; 2],
    /// How far a carried cube's bottom may dip below the table top (m).
    pub table_tolerance: f64,
    /// Horizontal clearance from the cup's wall (m), below its rim plus this.
    pub cup_margin: f64,
    /// Gen3 Cartesian limits (../shared/notes/kortex-protocol.md): m/s, m/s^2.
    pub max_speed: f64,
    pub max_acceleration: f64,
    /// Executed at most this share of the limits (the retiming's headroom).
    pub headroom: f64,
    /// Algorithm 2's epsilon_N (m).
    pub reach: f64,
}

impl Default for Limits {
    fn default() -> Limits {
        Limits {
            workspace_margin: 0.1,
            z: [0.02, 0.6],
            table_tolerance: 0.002,
            cup_margin: 0.02,
            max_speed: 0.5,
            max_acceleration: 0.4,
            headroom: 0.9,
            reach: 0.01,
        }
    }
}

/// The path `positions` retimed and resampled every `dt` (the first and last
/// points kept). A path shorter than two distinct points is returned as it is.
pub fn retime(positions: &[[f64; 3]], dt: f64, limits: &Limits) -> Vec<[f64; 3]> {
    if dt.is_nan() || dt <= 0.0 || positions.iter().flatten().any(|x| !x.is_finite()) {
        return positions.to_vec();
    }
    // The distinct points, and the arc length at each.
    let mut points: Vec<[f64; 3]> = Vec::with_capacity(positions.len());
    for &p in positions {
        if points.last().is_none_or(|&q| distance(p, q) > 1e-9) {
            points.push(p);
        }
    }
    if points.len() < 2 {
        return positions.to_vec();
    }
    let n = points.len();
    let segment: Vec<f64> = points.windows(2).map(|w| distance(w[0], w[1])).collect();
    // Half the acceleration budget along the path, half across it: the sum stays within it.
    let a = limits.headroom * limits.max_acceleration * std::f64::consts::FRAC_1_SQRT_2;
    let v_max = limits.headroom * limits.max_speed;
    let mut v: Vec<f64> = (0..n)
        .map(|i| {
            if i == 0 || i == n - 1 {
                return 0.0;
            }
            let (u, w) = (sub(points[i], points[i - 1]), sub(points[i + 1], points[i]));
            let cos = dot(u, w) / (segment[i - 1] * segment[i]);
            let turn = cos.clamp(-1.0, 1.0).acos();
            let curvature = turn / (0.5 * (segment[i - 1] + segment[i]));
            if curvature > 0.0 {
                v_max.min((a / curvature).sqrt())
            } else {
                v_max
            }
        })
        .collect();
    for i in 1..n {
        v[i] = v[i].min((v[i - 1].powi(2) + 2.0 * a * segment[i - 1]).sqrt());
    }
    for i in (0..n - 1).rev() {
        v[i] = v[i].min((v[i + 1].powi(2) + 2.0 * a * segment[i]).sqrt());
    }
    // The time at each point: each segment at its mean speed (one between two
    // rests: speeding up over its first half, slowing down over the second).
    let mut time = vec![0.0; n];
    for i in 1..n {
        let mean = 0.5 * (v[i - 1] + v[i]);
        let at_rest = 2.0 * (segment[i - 1] / a).sqrt();
        time[i] = time[i - 1]
            + if mean > 0.0 {
                segment[i - 1] / mean
            } else {
                at_rest
            };
    }
    let total = time[n - 1];
    if !(total.is_finite() && total / dt < MAX_SAMPLES as f64) {
        return positions.to_vec();
    }
    let samples = (total / dt).ceil().max(1.0) as usize;
    let mut out = Vec::with_capacity(samples + 1);
    let mut j = 0;
    for k in 0..samples {
        let t = k as f64 * dt;
        while j + 2 < n && time[j + 1] <= t {
            j += 1;
        }
        // Within a segment the speed changes evenly (from rest to rest: up, then down).
        let (span, tau) = (time[j + 1] - time[j], t - time[j]);
        let along = if v[j] + v[j + 1] > 0.0 {
            let change = (v[j + 1] - v[j]) / span.max(1e-12);
            v[j] * tau + 0.5 * change * tau * tau
        } else if tau < 0.5 * span {
            0.5 * a * tau * tau
        } else {
            segment[j] - 0.5 * a * (span - tau).powi(2)
        };
        let f = (along / segment[j]).clamp(0.0, 1.0);
        out.push(std::array::from_fn(|i| {
            points[j][i] + f * (points[j + 1][i] - points[j][i])
        }));
    }
    out.push(points[n - 1]);
    out
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| a[i] - b[i])
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| a[i] * b[i]).sum()
}

/// Peak speed and acceleration of a path sampled every `dt`, by finite differences.
pub fn peaks(positions: &[[f64; 3]], dt: f64) -> (f64, f64) {
    let v: Vec<[f64; 3]> = positions
        .windows(2)
        .map(|w| std::array::from_fn(|k| (w[1][k] - w[0][k]) / dt))
        .collect();
    let norm = |x: &[f64; 3]| (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
    let speed = v.iter().map(norm).fold(0.0, f64::max);
    let acceleration = v
        .windows(2)
        .map(|w| norm(&std::array::from_fn(|k| (w[1][k] - w[0][k]) / dt)))
        .fold(0.0, f64::max);
    (speed, acceleration)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_straight_line_runs_a_trapezoid_within_the_limits_and_keeps_its_ends() {
        let l = Limits::default();
        // 0.4 m in 250 samples, the DMP's way: most of it in the first second.
        let line: Vec<[f64; 3]> = (0..=250)
            .map(|k| {
                let s = 1.0 - (-(k as f64) / 30.0).exp();
                [0.3, -0.1 + 0.4 * s, 0.2]
            })
            .collect();
        let r = retime(&line, 0.02, &l);
        assert_eq!(r[0], line[0]);
        assert_eq!(*r.last().unwrap(), *line.last().unwrap());
        let (speed, acceleration) = peaks(&r, 0.02);
        assert!(speed <= l.headroom * l.max_speed + 1e-6, "{speed}");
        // Discretisation may add a little; the checks stretch time for it.
        assert!(
            acceleration <= 1.05 * l.headroom * l.max_acceleration,
            "{acceleration}"
        );
        // The time-optimal trapezoid for 0.4 m at a = 0.255 m/s^2 (speed cap not reached): 2.5 s.
        let a = l.headroom * l.max_acceleration * std::f64::consts::FRAC_1_SQRT_2;
        let want = 2.0 * (0.4 / a).sqrt();
        let took = 0.02 * (r.len() - 1) as f64;
        assert!((took - want).abs() < 0.1, "{took} s, want {want}");
        // Every point lies on the line.
        assert!(r.iter().all(|p| p[0] == 0.3 && p[2] == 0.2));
    }

    #[test]
    fn a_bend_is_taken_slower_than_a_straight() {
        let l = Limits::default();
        let mut corner: Vec<[f64; 3]> = (0..=100)
            .map(|k| [0.3 + 0.002 * k as f64, 0.0, 0.2])
            .collect();
        corner.extend((1..=100).map(|k| [0.5, 0.002 * k as f64, 0.2]));
        let straight: Vec<[f64; 3]> = (0..=200)
            .map(|k| [0.3 + 0.002 * k as f64, 0.0, 0.2])
            .collect();
        let (c, s) = (retime(&corner, 0.02, &l), retime(&straight, 0.02, &l));
        assert!(c.len() > s.len(), "{} vs {}", c.len(), s.len());
    }

    #[test]
    fn a_point_or_a_non_finite_path_is_left_alone() {
        let l = Limits::default();
        let still = vec![[0.3, 0.0, 0.2]; 5];
        assert_eq!(retime(&still, 0.02, &l), still);
        let bad = vec![[0.3, 0.0, 0.2], [f64::NAN, 0.0, 0.2], [0.4, 0.0, 0.2]];
        assert_eq!(retime(&bad, 0.02, &l).len(), 3);
    }
}
