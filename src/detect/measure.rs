//! The detector measured on rendered scenes: position and yaw errors against
//! the scenes it was shown, missed and false detections, with a real
//! camera's effects or without, and per effect.

use super::preset::DetectPreset;
use super::render::{Effect, Effects};
use super::{detect, quarter_turn, render, Status};
use crate::stack::proposal::Object;
use crate::util::stats::percentile;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;

/// A candidate farther than this from its object is a false detection (m).
pub const FALSE_BEYOND: f64 = 0.02;
/// The target: 95 % of cube positions within this (m).
pub const TARGET: f64 = 0.005;

#[derive(Debug, Clone, Serialize)]
pub struct Errors {
    pub count: usize,
    pub mean: f64,
    pub p90: f64,
    pub p95: f64,
    pub max: f64,
}

impl Errors {
    fn of(mut values: Vec<f64>) -> Errors {
        values.sort_by(f64::total_cmp);
        let count = values.len();
        let at = |q: f64| percentile(&values, q);
        Errors {
            count,
            mean: values.iter().sum::<f64>() / count.max(1) as f64,
            p90: at(0.9),
            p95: at(0.95),
            max: at(1.0),
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct Measurement {
    pub renders: usize,
    pub first_seed: u64,
    /// The camera effects on, each at the seed's random strength.
    pub effects: Vec<Effect>,
    /// The error of the pose the detector was given (standard deviation per
    /// axis, m and degrees): the arm's and the hand-eye calibration's.
    pub pose_noise: [f64; 2],
    /// Cube top centres, horizontal error (mm).
    pub cube_position_mm: Errors,
    /// Share of cubes (of all rendered) found within 5 mm.
    pub cubes_within_5mm: f64,
    pub cube_yaw_deg: Errors,
    /// Cup base centres (mm).
    pub cup_position_mm: Errors,
    /// Objects with no usable detection: missing or ambiguous.
    pub missed_cubes: usize,
    pub missed_cups: usize,
    /// Taken (found or doubtful) but of low confidence.
    pub doubtful: usize,
    /// Candidates farther than 20 mm from the object of their colour.
    pub false_cubes: usize,
    pub false_cups: usize,
    /// Scenes whose three cubes were all taken (found or doubtful).
    pub scenes_with_all_cubes: usize,
    /// Every object not taken and every false candidate, with its seed and
    /// what the detector said.
    pub misses: Vec<String>,
}

/// Renders seeds `first_seed..first_seed + n` with `effects` on (at each
/// seed's strengths) and detects each with the pose it was taken from, off by
/// `pose_noise` (m, degrees; standard deviations).
pub fn measure(
    n: usize,
    first_seed: u64,
    pose_noise: [f64; 2],
    effects: &[Effect],
    preset: &DetectPreset,
) -> Measurement {
    let mut rng = ChaCha8Rng::seed_from_u64(first_seed);
    let position = Normal::new(0.0, pose_noise[0].max(0.0)).expect("a deviation");
    let angle = Normal::new(0.0, pose_noise[1].max(0.0)).expect("a deviation");
    let (mut cube_errors, mut yaw_errors, mut cup_errors) = (Vec::new(), Vec::new(), Vec::new());
    let (mut missed_cubes, mut missed_cups, mut doubtful) = (0, 0, 0);
    let (mut false_cubes, mut false_cups) = (0, 0);
    let (mut scenes_with_all_cubes, mut misses) = (0, Vec::new());
    for seed in first_seed..first_seed + n as u64 {
        let r = render::hard(seed, Effects::random(seed, effects));
        let mut pose = r.pose;
        for v in pose.translation.iter_mut() {
            *v += position.sample(&mut rng);
        }
        for v in pose.rotation.iter_mut() {
            *v += angle.sample(&mut rng);
        }
        let camera = render::gen3().camera(&pose);
        let found = detect(&r.image, &camera, preset, "render").expect("renders fit the camera");
        let cubes_taken = found
            .findings
            .iter()
            .filter(|f| matches!(f.object, Object::Cube(_)) && f.taken().is_some())
            .count();
        scenes_with_all_cubes += (cubes_taken == 3) as usize;
        for f in &found.findings {
            let (truth, yaw) = match f.object {
                Object::Cube(c) => {
                    let cube = r.scene.cube(c);
                    (cube.top, Some(cube.yaw))
                }
                _ => (r.scene.cup.base, None),
            };
            let off = |p: [f64; 3]| ((p[0] - truth[0]).powi(2) + (p[1] - truth[1]).powi(2)).sqrt();
            let wrong = f
                .candidates
                .iter()
                .filter(|d| off(d.position) > FALSE_BEYOND)
                .count();
            let is_cube = matches!(f.object, Object::Cube(_));
            if f.taken().is_none() || wrong > 0 {
                misses.push(format!("seed {seed}: {}", f.describe()));
            }
            if is_cube {
                false_cubes += wrong;
            } else {
                false_cups += wrong;
            }
            match f.taken() {
                Some(d) => {
                    doubtful += (f.status == Status::Doubtful) as usize;
                    if is_cube {
                        cube_errors.push(off(d.position) * 1e3);
                        if let (Some(a), Some(b)) = (d.yaw, yaw) {
                            yaw_errors.push(quarter_turn(a - b).abs().to_degrees());
                        }
                    } else {
                        cup_errors.push(off(d.position) * 1e3);
                    }
                }
                None if is_cube => missed_cubes += 1,
                None => missed_cups += 1,
            }
        }
    }
    let within = cube_errors.iter().filter(|e| **e <= TARGET * 1e3).count();
    Measurement {
        renders: n,
        first_seed,
        effects: effects.to_vec(),
        pose_noise,
        cubes_within_5mm: within as f64 / (3 * n).max(1) as f64,
        cube_position_mm: Errors::of(cube_errors),
        cube_yaw_deg: Errors::of(yaw_errors),
        cup_position_mm: Errors::of(cup_errors),
        missed_cubes,
        missed_cups,
        doubtful,
        false_cubes,
        false_cups,
        scenes_with_all_cubes,
        misses,
    }
}

/// `measure` without effects, with each effect alone, and with all of them.
pub fn per_effect(
    n: usize,
    first_seed: u64,
    pose_noise: [f64; 2],
    preset: &DetectPreset,
) -> Vec<Measurement> {
    let mut sets: Vec<Vec<Effect>> = vec![vec![]];
    sets.extend(Effect::ALL.iter().map(|e| vec![*e]));
    sets.push(Effect::ALL.to_vec());
    sets.iter()
        .map(|on| measure(n, first_seed, pose_noise, on, preset))
        .collect()
}
