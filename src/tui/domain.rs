//! Where the probe's goal and obstacle lie against the domains the policy
//! was trained and tested on (issue 32, item 6): a probe outside them is
//! taken, with a warning that names the domain.

use crate::app::{App, PolicyChoice};
use crate::rl::config::{DomainConfig, ObstacleAnchor, Preset, TaskConfig};
use crate::rl::policy::Shipped;
use std::sync::OnceLock;

/// The probe's warnings for its policy's preset (a policy file's is not known:
/// none), computed from the core's probe as it is.
pub fn probe_warnings(app: &App) -> Vec<String> {
    let p = &app.probe;
    let preset = match &p.policy {
        PolicyChoice::Shipped(s) => shipped_preset(*s).map(|(pr, name)| (pr, name.to_string())),
        PolicyChoice::Run(id) => app
            .run(*id)
            .and_then(|r| r.preset.as_ref().map(|pr| (pr, r.preset_name.clone()))),
        PolicyChoice::File(_) => None,
    };
    match preset {
        Some((preset, name)) => warnings(&preset.task, &name, p.goal, p.obstacle),
        None => Vec::new(),
    }
}

/// The preset a shipped policy was trained with (read once), and its name.
fn shipped_preset(s: Shipped) -> Option<(&'static Preset, &'static str)> {
    static PRESETS: [OnceLock<Option<Preset>>; 3] =
        [OnceLock::new(), OnceLock::new(), OnceLock::new()];
    let (i, name) = match s {
        Shipped::Paper => (0, "paper"),
        Shipped::Robot => (1, "robot"),
        Shipped::Stack => (2, "stack"),
    };
    let preset = PRESETS[i]
        .get_or_init(|| Preset::shipped(name).ok())
        .as_ref()?;
    Some((preset, name))
}

/// The box a domain draws from: (centre, half range) per axis.
type Box3 = ([f64; 3], [f64; 3]);

/// The goal's box, and the obstacle's for that goal (its anchor may follow the goal).
fn boxes(task: &TaskConfig, d: &DomainConfig, goal: [f64; 3]) -> (Box3, Box3) {
    let s = task.start;
    let midpoint = |p: [f64; 3]| [(s[0] + p[0]) / 2.0, (s[1] + p[1]) / 2.0];
    let xy = match &d.obstacle_anchor {
        ObstacleAnchor::GoalMidpoint => midpoint(goal),
        ObstacleAnchor::CentreMidpoint => midpoint(d.goal_centre),
        ObstacleAnchor::Fixed(xy) => *xy,
    };
    (
        (d.goal_centre, d.goal_half_range),
        ([xy[0], xy[1], d.obstacle_top], d.obstacle_half_range),
    )
}

fn inside(p: [f64; 3], (c, h): Box3) -> bool {
    (0..3).all(|i| (p[i] - c[i]).abs() <= h[i] + 1e-9)
}

/// "x 0.020..0.620, y 0.090..0.590, z 0.040..0.140"
fn describe((c, h): Box3) -> String {
    let axis = |i: usize, name: &str| format!("{name} {:.3}..{:.3}", c[i] - h[i], c[i] + h[i]);
    format!("{}, {}, {}", axis(0, "x"), axis(1, "y"), axis(2, "z"))
}

/// A warning for each of the goal and the obstacle outside the preset's test
/// domain, naming the domain's box (`preset` names the preset).
pub fn warnings(
    task: &TaskConfig,
    preset: &str,
    goal: [f64; 3],
    obstacle: [f64; 3],
) -> Vec<String> {
    let (goal_box, obstacle_box) = boxes(task, &task.test, goal);
    let mut out = Vec::new();
    if !inside(goal, goal_box) {
        out.push(format!(
            "goal outside the test domain of {preset}: {}",
            describe(goal_box)
        ));
    }
    if !inside(obstacle, obstacle_box) {
        out.push(format!(
            "obstacle outside the test domain of {preset}: {}",
            describe(obstacle_box)
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::config::Preset;

    #[test]
    fn a_goal_outside_the_test_domain_is_named_with_the_domain() {
        let p = Preset::shipped("paper").unwrap();
        let fixed = (p.task.fixed_goal, p.task.fixed_obstacle);
        assert!(warnings(&p.task, "paper", fixed.0, fixed.1).is_empty());
        let w = warnings(&p.task, "paper", [0.9, 0.9, 0.1], fixed.1);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].starts_with("goal outside the test domain of paper: x 0.020..0.620"),
            "{w:?}"
        );
    }
}
