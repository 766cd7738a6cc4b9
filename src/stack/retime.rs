//! The time law a trajectory is executed with (docs/deviations.md, D15). The
//! DMP's own timing starts with a jump in acceleration and creeps onto its goal,
//! so stretching its time evenly until the jump fits the Gen3's limits makes
//! every move 2-3 times slower than it needs to be. The arm follows the DMP's
//! path instead (the same points, in the same order) as fast as the limits
//! allow: the speed along it capped by the speed limit and, on bends, by the
//! normal acceleration; speeding up and slowing down within the tangential
//! acceleration; at rest at both ends. Resampled every `dt`.

use super::distance;
use super::plan::Trajectory;
use super::safety::Limits;

/// A retimed path longer than this many samples is left as it was.
const MAX_SAMPLES: usize = 100_000;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stack::safety::peaks;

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
