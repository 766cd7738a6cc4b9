//! Where a probe's goal and obstacle lie against the preset's sampling domains
//! (section VI-B): the page warns, naming the domain, when a probe asks the
//! policy about a scene it was neither trained nor tested on (issue 32).

use crate::rl::config::{DomainConfig, ObstacleAnchor, TaskConfig};
use crate::rl::task::Scene;

/// One line per domain the scene lies outside of, each naming the domain and
/// what of the scene is outside it: "outside the training domain of preset
/// paper: goal x 5.000 m (the domain: 0.250 to 0.350 m); ...". Empty inside both.
pub fn outside(preset: &str, task: &TaskConfig, scene: &Scene) -> Vec<String> {
    [("training", &task.train), ("test", &task.test)]
        .into_iter()
        .filter_map(|(name, domain)| {
            let what = breaches(domain, scene);
            (!what.is_empty()).then(|| {
                format!(
                    "outside the {name} domain of preset {preset}: {}",
                    what.join("; ")
                )
            })
        })
        .collect()
}

/// What of `scene` lies outside `domain`, in words.
fn breaches(domain: &DomainConfig, scene: &Scene) -> Vec<String> {
    const AXES: [&str; 3] = ["x", "y", "z"];
    let mut out = Vec::new();
    for (k, axis) in AXES.iter().enumerate() {
        let (lo, hi) = (
            domain.goal_centre[k] - domain.goal_half_range[k],
            domain.goal_centre[k] + domain.goal_half_range[k],
        );
        if !(lo - 1e-9..=hi + 1e-9).contains(&scene.goal[k]) {
            out.push(format!(
                "goal {axis} {:.3} m (the domain: {lo:.3} to {hi:.3} m)",
                scene.goal[k]
            ));
        }
    }
    let distance = (0..3)
        .map(|k| (scene.goal[k] - scene.start[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    if distance < domain.min_goal_distance {
        out.push(format!(
            "goal {distance:.3} m from the start (the domain: at least {:.3} m)",
            domain.min_goal_distance
        ));
    }
    let anchor = obstacle_anchor(domain, scene);
    for (k, axis) in AXES.iter().enumerate() {
        let off = scene.obstacle[k] - anchor.0[k];
        let half = domain.obstacle_half_range[k];
        if off.abs() > half + 1e-9 {
            out.push(format!(
                "obstacle {axis} {:.3} m, {off:+.3} m from {} (the domain: within {half:.3} m)",
                scene.obstacle[k], anchor.1
            ));
        }
    }
    out
}

/// Where the domain puts the obstacle's top, and what that place is called.
fn obstacle_anchor(domain: &DomainConfig, scene: &Scene) -> ([f64; 3], &'static str) {
    let midpoint = |p: [f64; 3]| {
        [
            (scene.start[0] + p[0]) / 2.0,
            (scene.start[1] + p[1]) / 2.0,
            domain.obstacle_top,
        ]
    };
    match domain.obstacle_anchor {
        ObstacleAnchor::GoalMidpoint => (midpoint(scene.goal), "the start-goal midpoint"),
        ObstacleAnchor::CentreMidpoint => (
            midpoint(domain.goal_centre),
            "the midpoint of the start and the goals' centre",
        ),
        ObstacleAnchor::Fixed([x, y]) => ([x, y, domain.obstacle_top], "the domain's fixed place"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::config::Preset;

    fn scene(goal: [f64; 3], obstacle: [f64; 3]) -> Scene {
        Scene {
            start: [0.0, 0.0, 0.05],
            goal,
            obstacle,
        }
    }

    #[test]
    fn the_fixed_case_is_inside_both_domains() {
        let p = Preset::shipped("paper").unwrap();
        let s = scene(p.task.fixed_goal, p.task.fixed_obstacle);
        assert_eq!(outside("paper", &p.task, &s), Vec::<String>::new());
    }

    #[test]
    fn a_far_goal_names_both_domains_and_the_value() {
        let p = Preset::shipped("paper").unwrap();
        let said = outside(
            "paper",
            &p.task,
            &scene([5.0, 5.0, 0.09], p.task.fixed_obstacle),
        );
        assert_eq!(said.len(), 2, "{said:?}");
        assert!(said[0].starts_with("outside the training domain of preset paper: goal x 5.000 m (the domain: 0.250 to 0.350 m)"), "{}", said[0]);
        assert!(said[1].starts_with("outside the test domain of preset paper: goal x 5.000 m (the domain: 0.020 to 0.620 m)"), "{}", said[1]);
        // The training obstacle sits at the start-goal midpoint: far from this one.
        assert!(
            said[0].contains("obstacle x 0.130 m, -2.370 m from the start-goal midpoint"),
            "{}",
            said[0]
        );
    }

    #[test]
    fn inside_the_test_domain_but_not_the_training_one() {
        let p = Preset::shipped("paper").unwrap();
        let said = outside(
            "paper",
            &p.task,
            &scene([0.55, 0.2, 0.09], [0.16, 0.17, 0.16]),
        );
        assert_eq!(said.len(), 1, "{said:?}");
        assert!(
            said[0].starts_with("outside the training domain"),
            "{}",
            said[0]
        );
        assert!(said[0].contains("goal x 0.550 m"), "{}", said[0]);
    }
}
