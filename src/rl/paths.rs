//! How a path looks to a robot: its length against the straight line, how high it
//! climbs, how far it leaves the task's region, its peak speed and acceleration.

use crate::rl::task::Episode;
use serde::{Deserialize, Serialize};

/// The planar motion region of the recordings (section IV-A): x in [0, 0.6] m,
/// y in [0, 0.5] m, its origin at the start's corner.
pub const REGION: [[f64; 2]; 2] = [[0.0, 0.6], [0.0, 0.5]];

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PathMetrics {
    /// Path length over the straight start-goal distance (1 is a straight line).
    pub length_ratio: f64,
    /// The highest z of the path (m).
    pub highest_point: f64,
    /// The largest horizontal distance of the path outside REGION (m; 0 inside).
    pub outside_region: f64,
    /// Peak ||x'|| (m/s).
    pub peak_speed: f64,
    /// Peak ||x''|| (m/s^2), from the velocities by finite differences.
    pub peak_acceleration: f64,
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Horizontal distance of a point from REGION.
pub fn outside(p: [f64; 3]) -> f64 {
    let d = |v: f64, [lo, hi]: [f64; 2]| (lo - v).max(v - hi).max(0.0);
    d(p[0], REGION[0]).hypot(d(p[1], REGION[1]))
}

impl PathMetrics {
    /// The metrics of positions sampled every `dt` seconds, with their velocities.
    pub fn of(
        positions: &[[f64; 3]],
        velocities: &[[f64; 3]],
        goal: [f64; 3],
        dt: f64,
    ) -> PathMetrics {
        let length: f64 = positions.windows(2).map(|w| norm(sub(w[1], w[0]))).sum();
        let straight = positions.first().map_or(0.0, |&s| norm(sub(goal, s)));
        let peak_acceleration = velocities
            .windows(2)
            .map(|w| norm(sub(w[1], w[0])) / dt)
            .fold(0.0, f64::max);
        PathMetrics {
            length_ratio: if straight > 0.0 {
                length / straight
            } else {
                f64::INFINITY
            },
            highest_point: positions
                .iter()
                .map(|p| p[2])
                .fold(f64::NEG_INFINITY, f64::max),
            outside_region: positions.iter().map(|&p| outside(p)).fold(0.0, f64::max),
            peak_speed: velocities.iter().map(|&v| norm(v)).fold(0.0, f64::max),
            peak_acceleration,
        }
    }

    pub fn of_episode(e: &Episode, dt: f64) -> PathMetrics {
        PathMetrics::of(&e.positions, &e.velocities, e.scene.goal, dt)
    }
}

/// Means of the metrics over paths, each the mean of one field.
pub fn mean(metrics: &[PathMetrics]) -> Option<PathMetrics> {
    if metrics.is_empty() {
        return None;
    }
    let n = metrics.len() as f64;
    let m = |f: fn(&PathMetrics) -> f64| metrics.iter().map(f).sum::<f64>() / n;
    Some(PathMetrics {
        length_ratio: m(|p| p.length_ratio),
        highest_point: m(|p| p.highest_point),
        outside_region: m(|p| p.outside_region),
        peak_speed: m(|p| p.peak_speed),
        peak_acceleration: m(|p| p.peak_acceleration),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_straight_line_at_constant_speed() {
        // From (0, 0, 0.05) to (0.3, 0.4, 0.05): 0.5 m in 10 steps of 0.1 s.
        let positions: Vec<[f64; 3]> = (0..=10)
            .map(|i| [0.03 * i as f64, 0.04 * i as f64, 0.05])
            .collect();
        let velocities = vec![[0.3, 0.4, 0.0]; 11];
        let m = PathMetrics::of(&positions, &velocities, [0.3, 0.4, 0.05], 0.1);
        assert!((m.length_ratio - 1.0).abs() < 1e-12);
        assert_eq!(m.highest_point, 0.05);
        assert_eq!(m.outside_region, 0.0);
        assert!((m.peak_speed - 0.5).abs() < 1e-12);
        assert_eq!(m.peak_acceleration, 0.0);
    }

    #[test]
    fn a_half_circle_over_the_line_is_pi_over_two_long_and_one_radius_high() {
        // Radius 0.2 m in the x-z plane, from (0.1, 0.2, 0) over to (0.5, 0.2, 0).
        let n = 2000;
        let positions: Vec<[f64; 3]> = (0..=n)
            .map(|i| {
                let a = std::f64::consts::PI * (1.0 - i as f64 / n as f64);
                [0.3 + 0.2 * a.cos(), 0.2, 0.2 * a.sin()]
            })
            .collect();
        let m = PathMetrics::of(&positions, &[[0.0; 3]], [0.5, 0.2, 0.0], 0.01);
        assert!(
            (m.length_ratio - std::f64::consts::FRAC_PI_2).abs() < 1e-5,
            "{}",
            m.length_ratio
        );
        assert!((m.highest_point - 0.2).abs() < 1e-9);
        assert_eq!(m.outside_region, 0.0);
    }

    #[test]
    fn leaving_the_region_is_measured_horizontally_from_its_edge() {
        assert_eq!(outside([0.3, 0.2, 5.0]), 0.0);
        assert!((outside([0.7, 0.2, 0.0]) - 0.1).abs() < 1e-12);
        assert!((outside([-0.03, -0.04, 0.0]) - 0.05).abs() < 1e-12);
        let positions = [[0.0, 0.0, 0.05], [0.65, 0.25, 0.1], [0.5, 0.4, 0.05]];
        let velocities = [[0.0; 3], [1.0, 0.0, 0.0], [1.0, 2.0, 2.0]];
        let m = PathMetrics::of(&positions, &velocities, [0.5, 0.4, 0.05], 0.5);
        assert!((m.outside_region - 0.05).abs() < 1e-12);
        assert!((m.peak_speed - 3.0).abs() < 1e-12);
        // |(0, 2, 2)| / 0.5 s
        assert!((m.peak_acceleration - 8f64.sqrt() / 0.5).abs() < 1e-12);
    }
}
