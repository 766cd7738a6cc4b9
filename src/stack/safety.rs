//! The checks every trajectory passes before anything moves: on every sample,
//! inside the workspace and above the table, clear of the cup, under the Gen3's
//! Cartesian speed and acceleration limits as it will be executed, and ending
//! within epsilon_N of its goal. A trajectory that fails is refused, with why.

use super::trajectory::Trajectory;
use crate::geom::retime::{peaks, Limits};
use crate::geom::scene::{StackScene, WORKSPACE_X, WORKSPACE_Y};
use serde::{Deserialize, Serialize};

/// How a trajectory is to be executed, or why it is refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// The DMP's time stretched by this factor (>= 1) so that its peak speed
    /// and acceleration stay within `headroom` of the limits.
    pub time_scale: f64,
    /// Seconds the arm takes for it.
    pub duration: f64,
    /// Peak speed and acceleration as executed.
    pub peak_speed: f64,
    pub peak_acceleration: f64,
    /// None: it may be dispatched (once confirmed).
    pub refused: Option<String>,
    /// How far it is from passing, 0 when it passes: the depth (m) by which
    /// each sample breaks each check, summed, plus the reaching error beyond
    /// epsilon_N (infinite when not finite). The refinement ranks by it.
    #[serde(default)]
    pub violation: f64,
}

/// Checks one trajectory of a scene's plan. `carried`: the edge of the cube the
/// gripper holds (its bottom then hangs that far below the gripper).
pub fn check(t: &Trajectory, scene: &StackScene, carried: Option<f64>, limits: &Limits) -> Verdict {
    let (speed, acceleration) = peaks(&t.positions, t.dt);
    let m = limits.headroom;
    let time_scale = 1f64
        .max(speed / (m * limits.max_speed))
        .max((acceleration / (m * limits.max_acceleration)).sqrt());
    let mut verdict = Verdict {
        time_scale,
        duration: time_scale * t.dt * (t.positions.len().saturating_sub(1)) as f64,
        peak_speed: speed / time_scale,
        peak_acceleration: acceleration / (time_scale * time_scale),
        refused: None,
        violation: 0.0,
    };
    (verdict.refused, verdict.violation) = breaches(t, scene, carried, limits, &verdict);
    verdict
}

/// The first breach (what the operator reads) and the summed depth of all.
fn breaches(
    t: &Trajectory,
    scene: &StackScene,
    carried: Option<f64>,
    limits: &Limits,
    v: &Verdict,
) -> (Option<String>, f64) {
    if !v.time_scale.is_finite() || t.positions.iter().flatten().any(|x| !x.is_finite()) {
        return (Some("the trajectory is not finite".into()), f64::INFINITY);
    }
    let w = limits.workspace_margin;
    let (xs, ys) = (
        [WORKSPACE_X[0] - w, WORKSPACE_X[1] + w],
        [WORKSPACE_Y[0] - w, WORKSPACE_Y[1] + w],
    );
    let outside = |v: f64, [lo, hi]: [f64; 2]| (lo - v).max(v - hi).max(0.0);
    let cup = &scene.cup;
    let rim = cup.base[2] + cup.height + limits.cup_margin;
    let guard = cup.radius + limits.cup_margin;
    let hang = carried.unwrap_or(0.0);
    let mut first: Option<String> = None;
    let mut depth = 0.0;
    for (k, p) in t.positions.iter().enumerate() {
        let time = k as f64 * t.dt * v.time_scale;
        let mut breach = |amount: f64, why: &dyn Fn() -> String| {
            if amount > 0.0 {
                depth += amount;
                if first.is_none() {
                    first = Some(why());
                }
            }
        };
        breach(outside(p[0], xs) + outside(p[1], ys), &|| {
            format!(
                "leaves the workspace at {time:.2} s: ({:.3}, {:.3}) outside x {xs:.2?}, y {ys:.2?}",
                p[0], p[1]
            )
        });
        breach(outside(p[2], limits.z), &|| {
            format!(
                "at {time:.2} s the gripper is at z {:.3} m, outside {:.2}..{:.2}",
                p[2], limits.z[0], limits.z[1]
            )
        });
        // A carried cube may touch the table (it is put down there) but not go into it.
        let bottom = p[2] - hang;
        breach(-limits.table_tolerance - bottom, &|| {
            // Say how deep it goes, not just where it first goes too deep.
            let (j, deepest) = t.positions[k..]
                .iter()
                .map(|q| q[2] - hang)
                .enumerate()
                .fold((0, bottom), |a, (j, z)| if z < a.1 { (j, z) } else { a });
            format!(
                "from {time:.2} s the carried cube's bottom goes below the table, down to {:.1} mm at {:.2} s",
                -deepest * 1e3,
                (k + j) as f64 * t.dt * v.time_scale
            )
        });
        let horizontal = ((p[0] - cup.base[0]).powi(2) + (p[1] - cup.base[1]).powi(2)).sqrt();
        // Into the guarded cylinder: the shorter way out, sideways or up.
        let into_cup = (guard - horizontal).min(rim - bottom);
        breach(if horizontal < guard { into_cup } else { 0.0 }, &|| {
            format!(
                "at {time:.2} s it passes {horizontal:.3} m from the cup's axis below its rim (at least {guard:.3} needed)"
            )
        });
    }
    if v.peak_speed > limits.max_speed + 1e-9
        || v.peak_acceleration > limits.max_acceleration + 1e-9
    {
        depth += 1.0;
        first.get_or_insert_with(|| {
            format!(
                "peak speed {:.3} m/s or acceleration {:.3} m/s^2 over the limits ({}, {})",
                v.peak_speed, v.peak_acceleration, limits.max_speed, limits.max_acceleration
            )
        });
    }
    let Some(end) = t.positions.last() else {
        return (first, depth);
    };
    let error = (0..3)
        .map(|k| (end[k] - t.to[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    if error > limits.reach {
        depth += error - limits.reach;
        first.get_or_insert_with(|| {
            format!(
                "ends {:.1} mm from its goal (epsilon_N is {:.0} mm)",
                error * 1e3,
                limits.reach * 1e3
            )
        });
    }
    (first, depth)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::scene::Colour;
    use crate::stack::trajectory::{Frame, Trajectory};

    fn scene() -> StackScene {
        crate::geom::scene::example().validated("test").unwrap()
    }

    /// A straight line from `from` to `to` at constant speed over `n` steps of 0.02 s.
    fn line(from: [f64; 3], to: [f64; 3], n: usize) -> Trajectory {
        let positions: Vec<[f64; 3]> = (0..=n)
            .map(|k| std::array::from_fn(|i| from[i] + (to[i] - from[i]) * k as f64 / n as f64))
            .collect();
        Trajectory {
            label: "test".into(),
            cube: Colour::Red,
            to_stack: false,
            from,
            to,
            obstacle: [0.4, 0.1, 0.11],
            frame: Frame {
                angle: 0.0,
                from,
                start: from,
                mirror: None,
            },
            velocities: vec![[0.0; 3]; positions.len()],
            yaw: vec![0.0; positions.len()],
            positions,
            dt: 0.02,
            l_ar: 0.0,
            final_error: 0.0,
            outside_training: vec![],
            view: None,
            refined: None,
        }
    }

    #[test]
    fn a_clear_slow_line_passes() {
        let v = check(
            &line([0.3, -0.1, 0.2], [0.3, 0.3, 0.2], 250),
            &scene(),
            None,
            &Limits::default(),
        );
        assert_eq!(v.refused, None);
        assert_eq!(v.time_scale, 1.0);
        assert!((v.peak_speed - 0.4 / 5.0).abs() < 1e-9);
    }

    #[test]
    fn a_fast_line_is_slowed_to_within_the_limits() {
        // 0.4 m in 0.2 s: 2 m/s.
        let v = check(
            &line([0.3, -0.1, 0.2], [0.3, 0.3, 0.2], 10),
            &scene(),
            None,
            &Limits::default(),
        );
        assert_eq!(v.refused, None);
        assert!((v.time_scale - 2.0 / 0.45).abs() < 1e-9, "{}", v.time_scale);
        assert!((v.peak_speed - 0.45).abs() < 1e-9);
    }

    #[test]
    fn each_check_at_its_boundary() {
        let l = Limits::default();
        let s = scene();
        // The cup: its axis at x 0.4; radius 0.045 + margin 0.02 = 0.065.
        let pass = line([0.4 - 0.066, 0.0, 0.1], [0.4 - 0.066, 0.2, 0.1], 250);
        assert_eq!(check(&pass, &s, None, &l).refused, None);
        let hit = line([0.4 - 0.064, 0.0, 0.1], [0.4 - 0.064, 0.2, 0.1], 250);
        assert!(check(&hit, &s, None, &l)
            .refused
            .unwrap()
            .contains("cup's axis"));
        // Above the rim plus margin (0.13) it may pass over; a carried cube hangs lower.
        let over = line([0.4, 0.0, 0.131], [0.4, 0.2, 0.131], 250);
        assert_eq!(check(&over, &s, None, &l).refused, None);
        assert!(check(&over, &s, Some(0.057), &l)
            .refused
            .unwrap()
            .contains("cup"));
        // A carried cube may be put on the table, not pushed 2 mm into it.
        let down = line([0.3, -0.1, 0.1], [0.3, 0.0, 0.057], 250);
        assert_eq!(check(&down, &s, Some(0.057), &l).refused, None);
        let into = line([0.3, -0.1, 0.1], [0.3, 0.0, 0.0549], 250);
        let why = check(&into, &s, Some(0.057), &l).refused.unwrap();
        assert!(why.contains("down to 2.1 mm at 5.00 s"), "{why}");
        // The table: z 0.02 is the floor.
        let low = line([0.3, -0.1, 0.0199], [0.3, 0.0, 0.0199], 250);
        assert!(check(&low, &s, None, &l)
            .refused
            .unwrap()
            .contains("gripper is at z 0.020"));
        let ok = line([0.3, -0.1, 0.0201], [0.3, 0.0, 0.0201], 250);
        assert_eq!(check(&ok, &s, None, &l).refused, None);
        // The workspace: x up to 0.6 + 0.1.
        let out = line([0.69, 0.0, 0.2], [0.71, 0.0, 0.2], 250);
        assert!(check(&out, &s, None, &l)
            .refused
            .unwrap()
            .contains("workspace"));
        // Reaching: the last sample within 10 mm of `to`.
        let mut short = line([0.3, -0.1, 0.2], [0.3, 0.3, 0.2], 250);
        short.to[1] += 0.0101;
        assert!(check(&short, &s, None, &l)
            .refused
            .unwrap()
            .contains("10.1 mm"));
        short.to[1] -= 0.0002;
        assert_eq!(check(&short, &s, None, &l).refused, None);
        let mut nan = line([0.3, -0.1, 0.2], [0.3, 0.3, 0.2], 250);
        nan.positions[3][0] = f64::NAN;
        assert!(check(&nan, &s, None, &l).refused.is_some());
    }
}
