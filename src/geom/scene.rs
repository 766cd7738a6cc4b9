//! The cube-stacking scene of section VII, in the robot's base frame (metres):
//! three cubes (red, orange, blue: top-face centre, edge, yaw), the paper cup
//! (base centre, radius, height) and the GOAL where the column is built. From a
//! JSON file (data/README.md), or generated (section VII-A's placements).

use super::Pose;
use crate::util::excerpt;
use crate::util::json;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The gripper's scan pose over section VII-A's workspace: 0.8 m above the
/// table's centre, pointing down, the image's width along the base's y.
pub const SCAN_POSE: Pose = Pose {
    translation: [0.425, 0.125, 0.8],
    rotation: [180.0, 0.0, 90.0],
};

/// Section VII-A's workspace on the table: x 0.25..0.6 m, y -0.2..0.45 m.
pub const WORKSPACE_X: [f64; 2] = [0.25, 0.6];
pub const WORKSPACE_Y: [f64; 2] = [-0.2, 0.45];
/// The order of Algorithm 2.
pub const COLOURS: [Colour; 3] = [Colour::Red, Colour::Orange, Colour::Blue];

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Colour {
    Red,
    Orange,
    Blue,
}

impl Colour {
    pub fn name(self) -> &'static str {
        match self {
            Colour::Red => "red",
            Colour::Orange => "orange",
            Colour::Blue => "blue",
        }
    }

    /// The paper's sizes: two 57 mm cubes and one of 45 mm.
    pub fn paper_edge(self) -> f64 {
        match self {
            Colour::Red | Colour::Orange => 0.057,
            Colour::Blue => 0.045,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cube {
    pub colour: Colour,
    /// Centre of the top face.
    pub top: [f64; 3],
    /// Edge length (m).
    pub edge: f64,
    /// Rotation about z (rad).
    pub yaw: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cup {
    /// Centre of its base, on the table.
    pub base: [f64; 3],
    pub radius: f64,
    pub height: f64,
}

impl Cup {
    /// The policy's obstacle x_b: the centre of the top.
    pub fn top(&self) -> [f64; 3] {
        [self.base[0], self.base[1], self.base[2] + self.height]
    }
}

/// The cup of the paper's experiment as read here (docs/deviations.md, D10):
/// "radius 90 mm" taken as its diameter.
pub const PAPER_CUP_RADIUS: f64 = 0.045;
pub const PAPER_CUP_HEIGHT: f64 = 0.11;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StackScene {
    /// Red, orange and blue, in any order in a file; in that order once read.
    pub cubes: Vec<Cube>,
    pub cup: Cup,
    /// Where the column stands: the centre of its base, on the table.
    pub goal: [f64; 3],
}

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("cannot read scene {path}: {cause}")]
    Read { path: String, cause: std::io::Error },
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
}

/// Objects closer than this to each other (between their outlines) overlap.
pub const CLEARANCE: f64 = 0.005;
/// The largest |yaw| of a cube (rad): a cube's every orientation is within it.
pub const MAX_YAW: f64 = std::f64::consts::PI;
/// The largest scene file read.
const MAX_SCENE_BYTES: u64 = 1 << 20;

impl StackScene {
    pub fn cube(&self, colour: Colour) -> &Cube {
        self.cubes
            .iter()
            .find(|c| c.colour == colour)
            .expect("a validated scene has every colour")
    }

    pub fn load(path: &Path) -> Result<StackScene, SceneError> {
        let shown = path.display().to_string();
        let bytes = crate::util::fsutil::read_capped(path, MAX_SCENE_BYTES).map_err(|cause| {
            SceneError::Read {
                path: shown.clone(),
                cause,
            }
        })?;
        StackScene::from_json(&bytes, &shown)
    }

    pub fn from_json(bytes: &[u8], shown: &str) -> Result<StackScene, SceneError> {
        let scene: StackScene = json::from_slice(bytes).map_err(|e| SceneError::Invalid {
            path: shown.to_string(),
            message: excerpt::message(&e.to_string()),
        })?;
        scene.validated(shown)
    }

    /// Checks every object (finite, in the workspace, apart from each other and
    /// the cup, each colour once) and puts the cubes in Algorithm 2's order.
    pub fn validated(mut self, shown: &str) -> Result<StackScene, SceneError> {
        let fail = |message: String| SceneError::Invalid {
            path: shown.to_string(),
            message,
        };
        for colour in COLOURS {
            let n = self.cubes.iter().filter(|c| c.colour == colour).count();
            if n != 1 {
                return Err(fail(format!(
                    "{} cube: found {n}, expected exactly one",
                    colour.name()
                )));
            }
        }
        if self.cubes.len() != 3 {
            return Err(fail(format!(
                "{} cubes: expected three (red, orange, blue)",
                self.cubes.len()
            )));
        }
        self.cubes
            .sort_by_key(|c| COLOURS.iter().position(|k| *k == c.colour));
        let in_workspace = |what: &str, p: [f64; 3]| -> Result<(), SceneError> {
            if p.iter().any(|v| !v.is_finite()) {
                return Err(fail(format!("{what} at {p:?}: expected finite numbers")));
            }
            let inside = (WORKSPACE_X[0]..=WORKSPACE_X[1]).contains(&p[0])
                && (WORKSPACE_Y[0]..=WORKSPACE_Y[1]).contains(&p[1])
                && (0.0..=0.3).contains(&p[2]);
            if !inside {
                return Err(fail(format!(
                    "{what} at ({:.3}, {:.3}, {:.3}): outside the workspace x {:?}, y {:?}, z 0..0.3 m",
                    p[0], p[1], p[2], WORKSPACE_X, WORKSPACE_Y
                )));
            }
            Ok(())
        };
        for c in &self.cubes {
            let what = format!("{} cube", c.colour.name());
            in_workspace(&what, c.top)?;
            if !(0.02..=0.1).contains(&c.edge) {
                return Err(fail(format!(
                    "{what}: edge {:?} m, expected 0.02 to 0.1",
                    c.edge
                )));
            }
            if !(-MAX_YAW..=MAX_YAW).contains(&c.yaw) {
                return Err(fail(format!(
                    "{what}: yaw {:?} rad, expected an angle from -pi to pi",
                    c.yaw
                )));
            }
        }
        in_workspace("the cup", self.cup.base)?;
        in_workspace("GOAL", self.goal)?;
        let cup = &self.cup;
        if !(0.01..=0.2).contains(&cup.radius) || !(0.02..=0.3).contains(&cup.height) {
            return Err(fail(format!(
                "the cup: radius {:?} m and height {:?} m, expected 0.01-0.2 and 0.02-0.3",
                cup.radius, cup.height
            )));
        }
        // Footprints as circles: a cube's circumscribed one.
        let mut footprints: Vec<(String, [f64; 2], f64)> = self
            .cubes
            .iter()
            .map(|c| {
                (
                    format!("the {} cube", c.colour.name()),
                    [c.top[0], c.top[1]],
                    c.edge * std::f64::consts::FRAC_1_SQRT_2,
                )
            })
            .collect();
        footprints.push(("the cup".into(), [cup.base[0], cup.base[1]], cup.radius));
        let widest = self.cubes.iter().map(|c| c.edge).fold(0.0, f64::max);
        footprints.push((
            "GOAL (the column)".into(),
            [self.goal[0], self.goal[1]],
            widest * std::f64::consts::FRAC_1_SQRT_2,
        ));
        for (i, a) in footprints.iter().enumerate() {
            for b in &footprints[i + 1..] {
                let d = ((a.1[0] - b.1[0]).powi(2) + (a.1[1] - b.1[1]).powi(2)).sqrt();
                let needed = a.2 + b.2 + CLEARANCE;
                if d < needed {
                    // Rounded down and up (0.1 mm): the two never read the same.
                    return Err(fail(format!(
                        "{} and {} overlap: their centres are {:.1} mm apart, at least {:.1} mm needed",
                        a.0,
                        b.0,
                        (d * 1e4).floor() / 10.0,
                        (needed * 1e4).ceil() / 10.0
                    )));
                }
            }
        }
        Ok(self)
    }

    /// A scene as section VII-A made them: cubes and GOAL at random in the
    /// workspace, the cup between a cube and GOAL (a detour is needed), and
    /// detection noise of `noise` (m, standard deviation) on every position.
    pub fn generate(seed: u64, noise: f64) -> StackScene {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let jitter = Normal::new(0.0, noise.max(0.0)).expect("a non-negative deviation");
        for _ in 0..10_000 {
            let mut xy = || {
                [
                    rng.gen_range(WORKSPACE_X[0] + 0.04..WORKSPACE_X[1] - 0.04),
                    rng.gen_range(WORKSPACE_Y[0] + 0.04..WORKSPACE_Y[1] - 0.04),
                ]
            };
            let goal = xy();
            let places = [xy(), xy(), xy()];
            let cubes: Vec<Cube> = COLOURS
                .iter()
                .zip(places)
                .map(|(&colour, p)| Cube {
                    colour,
                    top: [p[0], p[1], colour.paper_edge()],
                    edge: colour.paper_edge(),
                    yaw: rng.gen_range(-std::f64::consts::FRAC_PI_4..std::f64::consts::FRAC_PI_4),
                })
                .collect();
            // The cup part-way along one cube's way to GOAL, to one side a little.
            let via = cubes[rng.gen_range(0..3)].top;
            let t = rng.gen_range(0.4..0.6);
            let side = rng.gen_range(-0.02..0.02);
            let (dx, dy) = (goal[0] - via[0], goal[1] - via[1]);
            let len = (dx * dx + dy * dy).sqrt().max(1e-9);
            let cup_xy = [
                via[0] + t * dx - side * dy / len,
                via[1] + t * dy + side * dx / len,
            ];
            let mut scene = StackScene {
                cubes,
                cup: Cup {
                    base: [cup_xy[0], cup_xy[1], 0.0],
                    radius: PAPER_CUP_RADIUS,
                    height: PAPER_CUP_HEIGHT,
                },
                goal: [goal[0], goal[1], 0.0],
            };
            for c in scene.cubes.iter_mut() {
                c.top[0] += jitter.sample(&mut rng);
                c.top[1] += jitter.sample(&mut rng);
            }
            scene.cup.base[0] += jitter.sample(&mut rng);
            scene.cup.base[1] += jitter.sample(&mut rng);
            if let Ok(s) = scene.validated("generated") {
                return s;
            }
        }
        unreachable!("the workspace holds three cubes, a cup and GOAL apart")
    }
}

/// A valid scene in no particular order (for tests).
#[cfg(test)]
pub(crate) fn example() -> StackScene {
    StackScene {
        cubes: vec![
            Cube {
                colour: Colour::Blue,
                top: [0.5, 0.3, 0.045],
                edge: 0.045,
                yaw: 0.0,
            },
            Cube {
                colour: Colour::Red,
                top: [0.3, -0.1, 0.057],
                edge: 0.057,
                yaw: 0.2,
            },
            Cube {
                colour: Colour::Orange,
                top: [0.55, -0.1, 0.057],
                edge: 0.057,
                yaw: -0.3,
            },
        ],
        cup: Cup {
            base: [0.4, 0.1, 0.0],
            radius: 0.045,
            height: 0.11,
        },
        goal: [0.3, 0.35, 0.0],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refused(scene: StackScene) -> String {
        scene.validated("s.json").unwrap_err().to_string()
    }

    #[test]
    fn a_valid_scene_is_put_in_algorithm_2s_order() {
        let s = example().validated("s.json").unwrap();
        let order: Vec<Colour> = s.cubes.iter().map(|c| c.colour).collect();
        assert_eq!(order, COLOURS);
        assert_eq!(s.cube(Colour::Blue).edge, 0.045);
        assert_eq!(s.cup.top(), [0.4, 0.1, 0.11]);
    }

    #[test]
    fn bad_scenes_name_the_object() {
        let mut s = example();
        s.cubes[0].top[0] = 0.9;
        let e = refused(s);
        assert!(
            e.contains("blue cube") && e.contains("outside the workspace"),
            "{e}"
        );
        let mut s = example();
        s.cubes.pop();
        assert!(refused(s).contains("orange cube: found 0"));
        let mut s = example();
        s.cubes[2].colour = Colour::Blue;
        assert!(refused(s).contains("orange cube: found 0"));
        let mut s = example();
        s.cup.base = [0.31, -0.08, 0.0];
        let e = refused(s);
        assert!(e.contains("red cube and the cup overlap"), "{e}");
        // Just short of the clearance (issue 21: "0.077 apart, at least 0.077 needed").
        let mut s = example();
        let red = s.cubes[1].top;
        let needed = 0.057 * std::f64::consts::FRAC_1_SQRT_2 + 0.045 + CLEARANCE;
        s.cup.base = [red[0] + needed - 1e-5, red[1], 0.0];
        let e = refused(s);
        assert!(
            e.contains("are 90.2 mm apart, at least 90.4 mm needed"),
            "{e}"
        );
        let mut s = example();
        s.goal[1] = f64::NAN;
        assert!(refused(s).contains("GOAL"));
        for yaw in [1e308, -3.2, f64::INFINITY, f64::NAN] {
            let mut s = example();
            s.cubes[1].yaw = yaw;
            let e = refused(s);
            assert!(
                e.contains(&format!("red cube: yaw {yaw:?} rad")) && e.contains("-pi to pi"),
                "{e}"
            );
        }
        let mut s = example();
        s.cubes[1].yaw = -std::f64::consts::PI;
        s.validated("s.json").unwrap();
        let e = StackScene::from_json(b"{\"cubes\": []}", "x.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.json"), "{e}");
        let e = StackScene::from_json(b"\x00garbage", "x.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.json"), "{e}");
    }

    #[test]
    fn generated_scenes_are_valid_deterministic_and_force_detours() {
        let a = StackScene::generate(3, 0.002);
        assert_eq!(a, StackScene::generate(3, 0.002));
        assert_ne!(a, StackScene::generate(4, 0.002));
        for seed in 0..50 {
            let s = StackScene::generate(seed, 0.002);
            s.clone().validated("generated").unwrap();
            // The cup lies near the segment from some cube to GOAL.
            let near = s.cubes.iter().any(|c| {
                let (p, q, m) = (c.top, s.goal, s.cup.base);
                let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
                let t = (((m[0] - p[0]) * dx + (m[1] - p[1]) * dy) / (dx * dx + dy * dy))
                    .clamp(0.0, 1.0);
                ((p[0] + t * dx - m[0]).powi(2) + (p[1] + t * dy - m[1]).powi(2)).sqrt() < 0.03
            });
            assert!(near, "seed {seed}: {s:?}");
        }
    }
}
