//! The camera's scan: the tool taken to a named pose over the table (from
//! presets/scan.toml, or the pose the operator saved) so that the next frame is
//! detected from there. The move rises straight up from where the tool is,
//! crosses at the higher of the two heights and comes straight down onto the
//! pose, each leg from rest to rest; it is checked here and shown to the
//! operator, who confirms it before it goes out on the held link.

use super::poses::{angle_between, apart, still};
use super::Dispatch;
use crate::geom::distance;
use crate::geom::retime::retime;
use crate::geom::retime::{peaks, Limits};
use crate::geom::scene::{StackScene, WORKSPACE_X, WORKSPACE_Y};
use crate::geom::Pose;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const SHIPPED: &str = include_str!("../../presets/scan.toml");
/// A scan pose points the gripper down to within this (degrees).
const DOWN_DEG: f64 = 1.0;
/// The move is sampled this often (s).
const DT: f64 = 0.02;
/// A leg shorter than this is left out (m).
const LEG_LEAST: f64 = 0.001;
/// The arm's fastest turn a scan preset may ask for (deg/s).
const TURN_SPEED_MOST: f64 = 90.0;

fn turn_speed() -> f64 {
    30.0
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScanPreset {
    /// Highest speed of a scan move (m/s).
    pub speed: f64,
    /// Heights a scan pose may have; the top one the move may not pass (m).
    pub height: [f64; 2],
    /// Kept above every object of the scene while passing over it (m).
    pub clearance: f64,
    /// Fastest turn of the tool about the vertical (deg/s).
    #[serde(default = "turn_speed")]
    pub turn_speed: f64,
    #[serde(rename = "pose", default)]
    pub poses: Vec<NamedPose>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NamedPose {
    pub name: String,
    pub translation: [f64; 3],
    pub rotation: [f64; 3],
}

impl NamedPose {
    pub fn new(name: &str, pose: Pose) -> NamedPose {
        NamedPose {
            name: name.into(),
            translation: pose.translation,
            rotation: pose.rotation,
        }
    }

    pub fn pose(&self) -> Pose {
        Pose {
            translation: self.translation,
            rotation: self.rotation,
        }
    }
}

impl Default for ScanPreset {
    fn default() -> ScanPreset {
        ScanPreset::parse(SHIPPED, "presets/scan.toml").expect("the shipped scan preset is valid")
    }
}

impl ScanPreset {
    pub fn load(path: &Path) -> Result<ScanPreset, String> {
        let shown = path.display().to_string();
        let text =
            crate::util::fsutil::read_text_capped(path, crate::util::fsutil::MAX_PRESET_BYTES)
                .map_err(|e| format!("scan preset {shown}: {e}"))?;
        ScanPreset::parse(&text, &shown)
    }

    pub fn parse(text: &str, shown: &str) -> Result<ScanPreset, String> {
        let p: ScanPreset = toml::from_str(text).map_err(|e| {
            format!(
                "scan preset {shown}: {}",
                crate::util::excerpt::toml_message(&e, text)
            )
        })?;
        let fail = |key: &str, value: String, expected: &str| {
            Err(format!(
                "scan preset {shown}: `{key}` = {value}, expected {expected}"
            ))
        };
        let most = Limits::default().max_speed;
        if !(p.speed > 0.0 && p.speed <= most) {
            return fail(
                "speed",
                p.speed.to_string(),
                &format!("above 0 and at most the arm's limit {most} m/s"),
            );
        }
        let [lo, hi] = p.height;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < hi && hi <= 1.2) {
            return fail(
                "height",
                format!("{:?}", p.height),
                "two heights from above 0 to 1.2 m, the lower first",
            );
        }
        if !(p.clearance.is_finite() && (0.0..=0.5).contains(&p.clearance)) {
            return fail("clearance", p.clearance.to_string(), "0 to 0.5 m");
        }
        if !(p.turn_speed > 0.0 && p.turn_speed <= TURN_SPEED_MOST) {
            return fail(
                "turn_speed",
                p.turn_speed.to_string(),
                &format!("above 0 and at most {TURN_SPEED_MOST} deg/s"),
            );
        }
        if p.poses.is_empty() {
            return fail("pose", "none".into(), "at least one [[pose]]");
        }
        for (i, pose) in p.poses.iter().enumerate() {
            let key = format!("pose[{i}]");
            if pose.name.trim().is_empty() || pose.name.chars().count() > 40 {
                return fail(
                    &format!("{key}.name"),
                    format!("{:?}", pose.name),
                    "a name of 1 to 40 characters",
                );
            }
            if p.poses[..i].iter().any(|q| q.name == pose.name) {
                return fail(
                    &format!("{key}.name"),
                    format!("{:?}", pose.name),
                    "a name no other pose has",
                );
            }
            if let Err(why) = p.fits(&pose.pose()) {
                return fail(
                    &format!("{key} ({})", pose.name),
                    pose.pose().to_string(),
                    &why,
                );
            }
        }
        Ok(p)
    }

    pub fn find(&self, name: &str) -> Option<&NamedPose> {
        self.poses.iter().find(|p| p.name == name)
    }

    /// Whether `pose` may be a scan pose: the gripper pointing down, over the
    /// workspace, at a height of `height`; if not, what it must be.
    pub fn fits(&self, pose: &Pose) -> Result<(), String> {
        pointing_down(pose)?;
        over_workspace(pose.translation)?;
        let [lo, hi] = self.height;
        let z = pose.translation[2];
        if !(lo..=hi).contains(&z) {
            return Err(format!(
                "a scan pose at a height of {lo:.2} to {hi:.2} m (this one is at z {z:.3})"
            ));
        }
        Ok(())
    }
}

/// A scan move as checked, for the operator to confirm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScanMove {
    pub to: NamedPose,
    /// The tool's pose the move starts from, as the link measured it.
    pub from: Pose,
    pub dispatch: Dispatch,
    /// Up, across and down (m), each 0 when left out.
    pub legs: [f64; 3],
}

impl ScanMove {
    /// The move from `from` to `to`, checked against the workspace, the height
    /// limit, the arm's speed and acceleration and (with a scene) the objects
    /// on the table; or why it is refused.
    pub fn plan(
        from: &Pose,
        to: &NamedPose,
        scene: Option<&StackScene>,
        preset: &ScanPreset,
    ) -> Result<ScanMove, String> {
        let target = to.pose();
        preset
            .fits(&target)
            .map_err(|why| format!("{} is not a scan pose: expected {why}", to.name))?;
        pointing_down(from)
            .map_err(|why| format!("the tool ({from}) cannot start a scan: expected {why}; turn it with the arm's own controls"))?;
        over_workspace(from.translation).map_err(|why| {
            format!("the tool ({from}) cannot start a scan: expected {why}; move it there with the arm's own controls")
        })?;
        let (a, b) = (from.translation, target.translation);
        let least = Limits::default().z[0];
        if a[2] < least || a[2] > preset.height[1] {
            return Err(format!(
                "the tool is at z {:.3} m: a scan starts between {least:.2} and {:.2} m",
                a[2], preset.height[1]
            ));
        }
        let h = a[2].max(b[2]);
        let corners = [a, [a[0], a[1], h], [b[0], b[1], h], b];
        if let Some(scene) = scene {
            clear_of(scene, [corners[1], corners[2]], preset.clearance)?;
            clear_of(scene, [corners[2], corners[3]], preset.clearance)?;
        }
        let legs: [f64; 3] = std::array::from_fn(|k| distance(corners[k], corners[k + 1]));
        let limits = Limits {
            max_speed: preset.speed,
            ..Limits::default()
        };
        let mut positions = vec![a];
        for k in 0..3 {
            if legs[k] >= LEG_LEAST {
                let leg = straight(corners[k], corners[k + 1]);
                positions.extend(retime(&leg, DT, &limits).into_iter().skip(1));
            }
        }
        // The yaw turns evenly over the move, the shorter way round: the tool
        // rests at the pose until the turn is done at `turn_speed`.
        let (y0, turn) = (
            from.rotation[2],
            signed_turn(from.rotation[2], target.rotation[2]),
        );
        let turning = (turn.abs() / preset.turn_speed / DT).ceil() as usize;
        while positions.len() < 2 || positions.len() - 1 < turning {
            positions.push(b);
        }
        let (speed, acceleration) = peaks(&positions, DT);
        if speed > preset.speed + 1e-9 || acceleration > limits.max_acceleration + 1e-9 {
            return Err(format!(
                "the move's peak speed {speed:.3} m/s or acceleration {acceleration:.3} m/s^2 is over the limits ({}, {})",
                preset.speed, limits.max_acceleration
            ));
        }
        let n = positions.len();
        let turn_rate = turn.abs() / ((n - 1) as f64 * DT);
        if turn_rate > preset.turn_speed + 1e-9 {
            return Err(format!(
                "the move turns the tool at {turn_rate:.1} deg/s, over the limit {} deg/s",
                preset.turn_speed
            ));
        }
        let yaw = (0..n)
            .map(|k| (y0 + turn * k as f64 / (n - 1) as f64).to_radians())
            .collect();
        let dispatch = Dispatch {
            label: format!("scan to {}", to.name),
            positions,
            yaw,
            dt: DT,
            timeout: 0.0,
        };
        let dispatch = Dispatch {
            timeout: 2.0 * dispatch.duration() + 5.0,
            ..dispatch
        };
        Ok(ScanMove {
            to: to.clone(),
            from: *from,
            dispatch,
            legs,
        })
    }

    /// Whether the tool at `now` is where the move was checked from.
    pub fn starts_at(&self, now: &Pose) -> Result<(), String> {
        if !still(now, &self.from) {
            let (moved, turned) = apart(now, &self.from);
            return Err(format!(
                "the tool moved {:.1} mm and turned {turned:.2} deg since the scan was checked: nothing sent; ask for the scan again",
                moved * 1e3
            ));
        }
        Ok(())
    }
}

/// "scan to table (x 0.425 ...): up 0.320 m, across 0.210 m, down 0.000 m, 4.1 s".
impl std::fmt::Display for ScanMove {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [up, across, down] = self.legs;
        let turn = signed_turn(self.from.rotation[2], self.to.rotation[2]);
        write!(
            f,
            "scan to {} ({}): up {up:.3} m, across {across:.3} m, down {down:.3} m, turn {turn:+.1} deg, {:.1} s",
            self.to.name,
            self.to.pose(),
            self.dispatch.duration()
        )
    }
}

/// Points every `STEP` along `[p, q]`, both ends kept (the retiming caps the
/// speed at inner points only).
fn straight(p: [f64; 3], q: [f64; 3]) -> Vec<[f64; 3]> {
    const STEP: f64 = 0.005;
    let n = (distance(p, q) / STEP).ceil().max(1.0) as usize;
    (0..=n)
        .map(|k| std::array::from_fn(|i| p[i] + (q[i] - p[i]) * k as f64 / n as f64))
        .collect()
}

/// The turn from `a` to `b` degrees the shorter way, in -180..180.
fn signed_turn(a: f64, b: f64) -> f64 {
    (b - a + 180.0).rem_euclid(360.0) - 180.0
}

fn pointing_down(pose: &Pose) -> Result<(), String> {
    let [x, y, _] = pose.rotation;
    let finite = pose
        .rotation
        .iter()
        .chain(&pose.translation)
        .all(|v| v.is_finite());
    if !finite || angle_between(x, 180.0) > DOWN_DEG || angle_between(y, 0.0) > DOWN_DEG {
        return Err(format!(
            "the gripper pointing down (theta_x 180, theta_y 0, to within {DOWN_DEG} deg; here {x:.2}, {y:.2})"
        ));
    }
    Ok(())
}

fn over_workspace(p: [f64; 3]) -> Result<(), String> {
    let w = Limits::default().workspace_margin;
    let (xs, ys) = (
        [WORKSPACE_X[0] - w, WORKSPACE_X[1] + w],
        [WORKSPACE_Y[0] - w, WORKSPACE_Y[1] + w],
    );
    if !((xs[0]..=xs[1]).contains(&p[0]) && (ys[0]..=ys[1]).contains(&p[1])) {
        return Err(format!(
            "the tool over the workspace, x {xs:.2?} and y {ys:.2?} m (here x {:.3} y {:.3})",
            p[0], p[1]
        ));
    }
    Ok(())
}

/// Refuses a straight leg `[p, q]` that passes lower than `clearance` over an
/// object of `scene` (within its footprint widened by the clearance).
fn clear_of(scene: &StackScene, [p, q]: [[f64; 3]; 2], clearance: f64) -> Result<(), String> {
    let cup = &scene.cup;
    let objects = scene
        .cubes
        .iter()
        .map(|c| {
            let reach = c.edge * std::f64::consts::FRAC_1_SQRT_2;
            (format!("the {} cube", c.colour.name()), c.top, reach)
        })
        .chain([("the cup".to_string(), cup.top(), cup.radius)]);
    let low = p[2].min(q[2]);
    for (name, top, reach) in objects {
        let near = horizontal_distance(top, p, q) < reach + clearance;
        if near && low < top[2] + clearance {
            return Err(format!(
                "the move passes {:.0} mm over {name} (at least {:.0} mm needed): pick a higher scan pose or move the tool up first",
                (low - top[2]) * 1e3,
                clearance * 1e3
            ));
        }
    }
    Ok(())
}

/// The horizontal distance from `c` to the segment `[p, q]`.
fn horizontal_distance(c: [f64; 3], p: [f64; 3], q: [f64; 3]) -> f64 {
    let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
    let length2 = dx * dx + dy * dy;
    let f = if length2 > 0.0 {
        (((c[0] - p[0]) * dx + (c[1] - p[1]) * dy) / length2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((p[0] + f * dx - c[0]).powi(2) + (p[1] + f * dy - c[1]).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(t: [f64; 3], rz: f64) -> Pose {
        Pose {
            translation: t,
            rotation: [180.0, 0.0, rz],
        }
    }

    #[test]
    fn the_shipped_preset_parses_and_bad_ones_say_which_key_and_what_is_expected() {
        let p = ScanPreset::default();
        assert_eq!(
            p.find("table").unwrap().translation,
            crate::geom::scene::SCAN_POSE.translation
        );
        let bad = |text: &str, says: &str| {
            let e = ScanPreset::parse(text, "s.toml").unwrap_err();
            assert!(e.contains("scan preset s.toml") && e.contains(says), "{e}");
        };
        let head = "speed = 0.2\nheight = [0.3, 0.85]\nclearance = 0.1\n";
        let with = |pose: &str| format!("{head}[[pose]]\nname = \"a\"\n{pose}");
        bad("speed = 0.2\n", "height");
        bad(
            &head.replace("0.2", "0.9"),
            "`speed` = 0.9, expected above 0 and at most",
        );
        bad(&head.replace("[0.3, 0.85]", "[0.85, 0.3]"), "`height`");
        bad(head, "at least one [[pose]]");
        bad(
            &with("translation = [0.4, 0.1, 0.5]\nrotation = [170.0, 0.0, 90.0]\n"),
            "pointing down",
        );
        bad(
            &with("translation = [0.9, 0.1, 0.5]\nrotation = [180.0, 0.0, 90.0]\n"),
            "over the workspace",
        );
        bad(
            &with("translation = [0.4, 0.1, 0.2]\nrotation = [180.0, 0.0, 90.0]\n"),
            "height of 0.30 to 0.85",
        );
        bad(
            &with("translation = [0.4, 0.1, 0.5]\nrotation = [180.0, 0.0, 90.0]\nspeed = 1\n"),
            "unknown field",
        );
        let twice = format!(
            "{}[[pose]]\nname = \"a\"\ntranslation = [0.4, 0.1, 0.5]\nrotation = [180.0, 0.0, 90.0]\n",
            with("translation = [0.4, 0.1, 0.5]\nrotation = [180.0, 0.0, 90.0]\n")
        );
        bad(&twice, "a name no other pose has");
    }

    /// Issue 35: a scan to `home` from HOME with theta_z 90 was checked as
    /// "0.0 s" and sent as two identical waypoints that turned the wrist 90
    /// degrees with nothing bounding the angular speed.
    #[test]
    fn a_turn_in_place_is_timed_at_the_presets_turn_speed_and_a_nan_angle_is_refused() {
        let preset = ScanPreset::default();
        let home = preset.find("home").unwrap().clone();
        let from = pose(home.translation, 90.0);
        let m = ScanMove::plan(&from, &home, None, &preset).unwrap();
        let d = &m.dispatch;
        assert!(d.positions.iter().all(|p| *p == home.translation));
        // 90 degrees at 30 deg/s: 3 s, the yaw turned evenly over it.
        assert!((d.duration() - 3.0).abs() < 1e-9, "{}", d.duration());
        let steps: Vec<f64> = d
            .yaw
            .windows(2)
            .map(|w| (w[1] - w[0]).abs().to_degrees() / d.dt)
            .collect();
        assert!(steps.iter().all(|s| *s <= 30.0 + 1e-9), "{steps:?}");
        assert!(m.to_string().contains("turn -90.0 deg, 3.0 s"), "{m}");
        let nan = pose(home.translation, f64::NAN);
        let why = ScanMove::plan(&nan, &home, None, &preset).unwrap_err();
        assert!(why.contains("pointing down"), "{why}");
        let slow = ScanPreset::parse(&SHIPPED.replace("turn_speed = 30.0", "turn_speed = 0"), "t")
            .unwrap_err();
        assert!(
            slow.contains("`turn_speed` = 0, expected above 0"),
            "{slow}"
        );
    }

    #[test]
    fn a_scan_rises_crosses_and_comes_down_within_the_limits_and_turns_the_short_way() {
        let preset = ScanPreset::default();
        let from = pose([0.3, 0.0, 0.3], 170.0);
        let to = NamedPose::new("t", pose([0.5, 0.2, 0.6], -170.0));
        let m = ScanMove::plan(&from, &to, None, &preset).unwrap();
        assert_eq!(m.legs.map(|l| (l * 1e3).round()), [300.0, 283.0, 0.0]);
        let d = &m.dispatch;
        assert_eq!(d.positions[0], from.translation);
        assert_eq!(*d.positions.last().unwrap(), to.translation);
        // Straight up first, then across at the pose's height: never lower.
        let rise = d
            .positions
            .iter()
            .take_while(|p| p[0] == 0.3 && p[1] == 0.0)
            .count();
        assert!(d.positions[..rise].windows(2).all(|w| w[1][2] >= w[0][2]));
        assert!(d.positions[rise..]
            .iter()
            .all(|p| (p[2] - 0.6).abs() < 1e-12));
        let (speed, acceleration) = peaks(&d.positions, d.dt);
        assert!(
            speed <= 0.2 + 1e-9 && acceleration <= 0.4 + 1e-9,
            "{speed} {acceleration}"
        );
        // 170 to -170 degrees: 20 degrees through 180, not 340 back.
        let last = d.yaw.last().unwrap().to_degrees();
        assert!((last - 190.0).abs() < 1e-9, "{last}");
        assert!(d.yaw.windows(2).all(|w| w[1] >= w[0]));
        assert!(d.timeout > d.duration());
        assert!(m.to_string().starts_with("scan to t (x 0.5000"), "{m}");
        // From higher than the pose: across first, then down.
        let m = ScanMove::plan(&pose([0.3, 0.0, 0.7], 90.0), &to, None, &preset).unwrap();
        assert_eq!(m.legs.map(|l| (l * 1e3).round()), [0.0, 283.0, 100.0]);
    }

    #[test]
    fn a_scan_that_would_pass_low_over_an_object_or_start_badly_is_refused_with_why() {
        let preset = ScanPreset::default();
        let scene = StackScene::generate(3, 0.0);
        let cup = scene.cup.top();
        // A pose right over the cup, lower than the clearance above its top.
        let low = Pose {
            translation: [cup[0], cup[1], 0.3],
            rotation: [180.0, 0.0, 90.0],
        };
        let strict = ScanPreset {
            clearance: 0.3 - cup[2] + 0.01,
            ..preset.clone()
        };
        let e = ScanMove::plan(
            &pose([0.3, 0.0, 0.3], 90.0),
            &NamedPose::new("low", low),
            Some(&scene),
            &strict,
        )
        .unwrap_err();
        assert!(e.contains("over the cup") && e.contains("needed"), "{e}");
        // Without a scene there is nothing to pass over.
        assert!(ScanMove::plan(
            &pose([0.3, 0.0, 0.3], 90.0),
            &NamedPose::new("low", low),
            None,
            &strict
        )
        .is_ok());
        let table = preset.find("table").unwrap();
        for (from, says) in [
            (
                Pose {
                    translation: [0.3, 0.0, 0.3],
                    rotation: [150.0, 0.0, 90.0],
                },
                "pointing down",
            ),
            (pose([0.9, 0.0, 0.3], 90.0), "over the workspace"),
            (pose([0.3, 0.0, 0.01], 90.0), "a scan starts between 0.02"),
        ] {
            let e = ScanMove::plan(&from, table, Some(&scene), &preset).unwrap_err();
            assert!(e.contains("cannot start a scan") || e.contains(says), "{e}");
            assert!(e.contains(says), "{e}");
        }
        // The tool moved since the move was checked.
        let m = ScanMove::plan(&pose([0.3, 0.0, 0.3], 90.0), table, Some(&scene), &preset).unwrap();
        assert!(m.starts_at(&pose([0.3005, 0.0, 0.3], 90.05)).is_ok());
        let e = m.starts_at(&pose([0.303, 0.0, 0.3], 90.0)).unwrap_err();
        assert!(
            e.contains("moved 3.0 mm") && e.contains("nothing sent"),
            "{e}"
        );
    }
}
