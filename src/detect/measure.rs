//! The detector measured on rendered scenes: position and yaw errors against
//! the scenes it was shown, missed and false detections, with a real
//! camera's effects or without, and per effect.

use super::preset::DetectPreset;
use super::render::{Effect, Effects};
use super::{field, quarter_turn, render, Detections, Detector, Finding, Status};
use crate::geom::scene::StackScene;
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
/// Issue 38's target for the cup: within this (m).
pub const CUP_TARGET: f64 = 0.01;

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
    /// Share of the cubes taken (found or doubtful) that are within 5 mm:
    /// issue 38's "found cubes within 5 mm".
    pub found_cubes_within_5mm: f64,
    pub cube_yaw_deg: Errors,
    /// Cup base centres (mm).
    pub cup_position_mm: Errors,
    /// Share of cups (of all rendered) found within 10 mm.
    pub cups_within_10mm: f64,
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
    /// Every object not taken, every false candidate and every object taken
    /// beyond its target (5 mm for a cube, 10 mm for the cup), with its seed
    /// and what the detector said.
    pub misses: Vec<String>,
}

/// What the findings of the scenes seen so far add up to.
#[derive(Default)]
struct Tally {
    cube_errors: Vec<f64>,
    yaw_errors: Vec<f64>,
    cup_errors: Vec<f64>,
    missed_cubes: usize,
    missed_cups: usize,
    doubtful: usize,
    false_cubes: usize,
    false_cups: usize,
    scenes_with_all_cubes: usize,
    misses: Vec<String>,
    renders: usize,
}

impl Tally {
    /// One frame's findings against the scene it shows.
    fn add(&mut self, seed: u64, found: &Detections, scene: &StackScene) {
        self.renders += 1;
        let cubes_taken = found
            .findings
            .iter()
            .filter(|f| matches!(f.object, Object::Cube(_)) && f.taken().is_some())
            .count();
        self.scenes_with_all_cubes += (cubes_taken == 3) as usize;
        for f in &found.findings {
            self.add_finding(seed, f, scene);
        }
    }

    fn add_finding(&mut self, seed: u64, f: &Finding, scene: &StackScene) {
        let (truth, yaw) = match f.object {
            Object::Cube(c) => {
                let cube = scene.cube(c);
                (cube.top, Some(cube.yaw))
            }
            _ => (scene.cup.base, None),
        };
        let off = |p: [f64; 3]| ((p[0] - truth[0]).powi(2) + (p[1] - truth[1]).powi(2)).sqrt();
        let wrong = f
            .candidates
            .iter()
            .filter(|d| off(d.position) > FALSE_BEYOND)
            .count();
        let is_cube = matches!(f.object, Object::Cube(_));
        let target = if is_cube { TARGET } else { CUP_TARGET };
        match f.taken() {
            Some(d) if wrong == 0 => {
                if off(d.position) > target {
                    self.misses.push(format!(
                        "seed {seed}: {}: {:.1} mm off (target {:.0} mm)",
                        f.describe(),
                        off(d.position) * 1e3,
                        target * 1e3
                    ));
                }
            }
            _ => self.misses.push(format!("seed {seed}: {}", f.describe())),
        }
        if is_cube {
            self.false_cubes += wrong;
        } else {
            self.false_cups += wrong;
        }
        match f.taken() {
            Some(d) => {
                self.doubtful += (f.status == Status::Doubtful) as usize;
                if is_cube {
                    self.cube_errors.push(off(d.position) * 1e3);
                    if let (Some(a), Some(b)) = (d.yaw, yaw) {
                        self.yaw_errors.push(quarter_turn(a - b).abs().to_degrees());
                    }
                } else {
                    self.cup_errors.push(off(d.position) * 1e3);
                }
            }
            None if is_cube => self.missed_cubes += 1,
            None => self.missed_cups += 1,
        }
    }

    fn finish(self, first_seed: u64, effects: &[Effect], pose_noise: [f64; 2]) -> Measurement {
        let within = |errors: &[f64], limit: f64| errors.iter().filter(|e| **e <= limit).count();
        let n = self.renders;
        Measurement {
            renders: n,
            first_seed,
            effects: effects.to_vec(),
            pose_noise,
            cubes_within_5mm: within(&self.cube_errors, TARGET * 1e3) as f64
                / (3 * n).max(1) as f64,
            found_cubes_within_5mm: within(&self.cube_errors, TARGET * 1e3) as f64
                / self.cube_errors.len().max(1) as f64,
            cups_within_10mm: within(&self.cup_errors, CUP_TARGET * 1e3) as f64 / n.max(1) as f64,
            cube_position_mm: Errors::of(self.cube_errors),
            cube_yaw_deg: Errors::of(self.yaw_errors),
            cup_position_mm: Errors::of(self.cup_errors),
            missed_cubes: self.missed_cubes,
            missed_cups: self.missed_cups,
            doubtful: self.doubtful,
            false_cubes: self.false_cubes,
            false_cups: self.false_cups,
            scenes_with_all_cubes: self.scenes_with_all_cubes,
            misses: self.misses,
        }
    }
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
    let detector = Detector::new(preset.clone());
    let mut tally = Tally::default();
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
        let found = detector
            .detect(&r.image, &camera, "render")
            .expect("renders fit the camera");
        tally.add(seed, &found, &r.scene);
    }
    tally.finish(first_seed, effects, pose_noise)
}

/// The field set's seeds `first_seed..first_seed + n` (docs/detect.md: the
/// tuning seeds or the held-out ones), each detected at the pose it was
/// rendered from.
pub fn measure_field(n: usize, first_seed: u64, preset: &DetectPreset) -> Measurement {
    let detector = Detector::new(preset.clone());
    let mut tally = Tally::default();
    for seed in first_seed..first_seed + n as u64 {
        let r = field::field(seed);
        let camera = render::gen3().camera(&r.pose);
        let found = detector
            .detect(&r.image, &camera, "render")
            .expect("renders fit the camera");
        tally.add(seed, &found, &r.scene);
    }
    tally.finish(first_seed, &[], [0.0, 0.0])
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
