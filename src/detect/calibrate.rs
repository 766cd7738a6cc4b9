//! Hand-eye calibration (issue 22): the camera's pose in the tool frame from
//! frames of the cubes, at places the operator measured, taken at several
//! tool poses. Least squares on the cubes' reprojection: each found cube's
//! top centre in pixels against the measured top centre projected through
//! the tool pose and the hand-eye estimate, solved by Levenberg-Marquardt
//! with numeric Jacobians.
//!
//! The observed pixel of a cube is the detector's top centre projected back
//! through the camera it was detected with. That camera holds the estimate,
//! so the frames are detected again with each new estimate until it stands
//! still: the observations are then what the detector sees with the
//! calibration it is given, and the residuals its errors.

use super::camera::{Calibration, HandEye, Intrinsics};
use super::preset::DetectPreset;
use super::{pixel_size, DetectError, Detector, Status};
use crate::geom::scene::{Colour, StackScene, COLOURS};
use crate::geom::Pose;
use crate::stack::proposal::Object;
use image::RgbImage;
use nalgebra::{
    DMatrix, DVector, Isometry3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6,
};
use serde::Serialize;

/// Fewer frames than this are refused.
pub const MIN_FRAMES: usize = 3;
/// One pixel of detection error moving the estimate by more than this (mm,
/// degrees) means the poses do not determine the hand-eye.
pub const MAX_MM_PER_PIXEL: f64 = 5.0;
pub const MAX_DEG_PER_PIXEL: f64 = 0.5;
/// Detect-and-fit rounds at most; they stop when the estimate moves less than
/// `STILL` (mm and mrad).
const MAX_ROUNDS: usize = 6;
const STILL: f64 = 1e-3;
/// Levenberg-Marquardt iterations per fit, and the numeric Jacobian's step (mm, mrad).
const MAX_ITERATIONS: usize = 100;
const STEP: f64 = 1e-3;

/// The header of a poses file: one tool pose per frame, as `--pose` takes it.
pub const POSE_HEADER: [&str; 6] = ["x", "y", "z", "theta_x", "theta_y", "theta_z"];

/// A poses file's poses, one per frame: `frames` of them.
pub fn read_poses(path: &std::path::Path, frames: usize) -> Result<Vec<Pose>, String> {
    let table = crate::util::csv::read_table(path, &POSE_HEADER).map_err(|e| e.to_string())?;
    poses_of(&table, &path.display().to_string(), frames)
}

pub fn parse_poses(text: &str, shown: &str, frames: usize) -> Result<Vec<Pose>, String> {
    let table =
        crate::util::csv::parse_table(text, &POSE_HEADER, shown).map_err(|e| e.to_string())?;
    poses_of(&table, shown, frames)
}

fn poses_of(
    table: &crate::util::csv::Table,
    shown: &str,
    frames: usize,
) -> Result<Vec<Pose>, String> {
    if table.rows.len() != frames {
        return Err(format!(
            "{shown}: {} poses, expected one per frame ({frames})",
            table.rows.len()
        ));
    }
    table
        .rows
        .iter()
        .zip(&table.lines)
        .map(|(row, line)| Pose::from_values(row).map_err(|e| format!("{shown} line {line}: {e}")))
        .collect()
}

/// One calibration frame and the tool's pose when it was taken.
#[derive(Debug, Clone)]
pub struct CalibrationFrame {
    pub name: String,
    pub image: RgbImage,
    pub pose: Pose,
}

/// How well the estimate explains one frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameResidual {
    pub frame: String,
    /// The cubes found in it, used in the fit.
    pub cubes: Vec<Colour>,
    /// The cubes not used, and why (doubtful, ambiguous, missing).
    pub left_out: Vec<String>,
    /// RMS reprojection error (px).
    pub rms_px: f64,
    /// RMS distance on the cube's top plane between where the detector puts
    /// the cube with the estimate and where the operator measured it (mm).
    pub rms_mm: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HandEyeFit {
    pub hand_eye: HandEye,
    /// One standard deviation of the estimate: translation (mm, tool frame)
    /// and rotation (degrees, about the camera's axes).
    pub sd_translation_mm: [f64; 3],
    pub sd_rotation_deg: [f64; 3],
    /// How far one pixel of detection error moves the estimate, at most over
    /// the axes (mm, degrees): the poses' geometry alone.
    pub mm_per_px: f64,
    pub deg_per_px: f64,
    pub frames: Vec<FrameResidual>,
    /// Cubes used in all frames.
    pub cubes: usize,
    pub rms_px: f64,
    pub rms_mm: f64,
    /// The estimate's uncertainty (one sd) as a cube position error on the
    /// table at the frames' poses, RMS over the cubes (mm).
    pub calibration_mm: f64,
    /// The detection error to expect with this calibration at poses like the
    /// frames': the residual on the table and the calibration's uncertainty,
    /// added in quadrature (mm).
    pub expected_mm: f64,
    /// Detect-and-fit rounds.
    pub rounds: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    #[error("{frames} frames: expected at least {MIN_FRAMES}, at tool poses that differ in position and rotation")]
    TooFewFrames { frames: usize },
    #[error(transparent)]
    Detect(#[from] DetectError),
    #[error("frame {frame}: no cube found ({findings}): expected at least one cube of the truth scene in full view")]
    NoCube { frame: String, findings: String },
    #[error("{cubes} cubes found in all frames: expected at least 4 (the hand-eye has 6 unknowns, each cube gives 2 equations)")]
    TooFewCubes { cubes: usize },
    #[error("frame {frame}: the {colour} cube of the truth scene is behind the camera at hand-eye {translation:?} m, {rotation:?} deg: expected the pose and the truth scene to put it in view (or a start hand-eye closer to the camera's, with --camera)")]
    BehindCamera {
        frame: String,
        colour: &'static str,
        translation: [f64; 3],
        rotation: [f64; 3],
    },
    #[error("the poses do not determine the hand-eye: one pixel of detection error moves the estimate by up to {mm_per_px:.1} mm and {deg_per_px:.2} deg (expected at most {MAX_MM_PER_PIXEL} mm and {MAX_DEG_PER_PIXEL} deg): take frames at tool poses turned by 10 degrees or more about at least two axes, and at different heights")]
    IllConditioned { mm_per_px: f64, deg_per_px: f64 },
    #[error("the estimate {0}: the frames, their poses or the truth scene do not agree")]
    Implausible(String),
}

/// A found cube in one frame: where the operator measured it and where the frame shows it.
#[derive(Debug, Clone, Copy)]
struct Observation {
    frame: usize,
    colour: Colour,
    truth: [f64; 3],
    pixel: [f64; 2],
}

/// The hand-eye of `frames` of `truth`'s cubes, starting from `start`'s
/// hand-eye (identity when it has none) with its intrinsics.
pub fn calibrate(
    frames: &[CalibrationFrame],
    truth: &StackScene,
    start: &Calibration,
    preset: &DetectPreset,
) -> Result<HandEyeFit, CalibrateError> {
    if frames.len() < MIN_FRAMES {
        return Err(CalibrateError::TooFewFrames {
            frames: frames.len(),
        });
    }
    let intrinsics = start.intrinsics;
    let mut hand_eye = start.hand_eye.unwrap_or(HandEye::IDENTITY);
    let detector = Detector::new(preset.clone());
    let mut rounds = 0;
    let (observations, left_out) = loop {
        rounds += 1;
        let (observations, left_out) =
            observe(frames, truth, &intrinsics, hand_eye, &detector, rounds == 1)?;
        let fitted = fit(frames, &observations, &intrinsics, hand_eye)?;
        let moved = difference(&hand_eye, &fitted);
        hand_eye = fitted;
        if (rounds > 1 && moved < STILL) || rounds == MAX_ROUNDS {
            break (observations, left_out);
        }
    };
    hand_eye = tidy(hand_eye);
    hand_eye
        .check()
        .map_err(|e| CalibrateError::Implausible(e.to_string()))?;
    report(
        frames,
        &observations,
        left_out,
        &intrinsics,
        hand_eye,
        rounds,
    )
}

/// Each frame's found cubes, detected with the camera at `hand_eye`. The
/// start may be centimetres off, putting the cubes at the wrong depth and so
/// of the wrong size (doubtful): the first round takes doubtful cubes too;
/// later ones only found cubes (a doubtful cube is then one the frame's edge
/// cuts, its centre off).
fn observe(
    frames: &[CalibrationFrame],
    truth: &StackScene,
    intrinsics: &Intrinsics,
    hand_eye: HandEye,
    detector: &Detector,
    first: bool,
) -> Result<(Vec<Observation>, Vec<Vec<String>>), CalibrateError> {
    let calibration = Calibration {
        intrinsics: *intrinsics,
        hand_eye: Some(hand_eye),
    };
    let mut observations = Vec::new();
    let mut left_out = Vec::with_capacity(frames.len());
    for (k, frame) in frames.iter().enumerate() {
        let camera = calibration.camera(&frame.pose);
        let found = detector.detect(&frame.image, &camera, &frame.name)?;
        let mut unused = Vec::new();
        let before = observations.len();
        for colour in COLOURS {
            let finding = found.finding(Object::Cube(colour));
            let usable =
                finding.status == Status::Found || (first && finding.status == Status::Doubtful);
            let pixel = finding
                .taken()
                .filter(|_| usable)
                .and_then(|d| camera.project(d.position));
            match pixel {
                Some(pixel) => observations.push(Observation {
                    frame: k,
                    colour,
                    truth: truth.cube(colour).top,
                    pixel,
                }),
                None => unused.push(finding.describe()),
            }
        }
        if observations.len() == before {
            return Err(CalibrateError::NoCube {
                frame: frame.name.clone(),
                findings: unused.join("; "),
            });
        }
        left_out.push(unused);
    }
    if observations.len() < 4 {
        return Err(CalibrateError::TooFewCubes {
            cubes: observations.len(),
        });
    }
    Ok((observations, left_out))
}

/// `hand_eye` moved by `d`: its translation by d[0..3] (mm, tool frame), its
/// rotation by d[3..6] (mrad, a rotation vector about the camera's axes).
fn moved(hand_eye: &HandEye, d: &[f64]) -> HandEye {
    let iso = hand_eye.pose().isometry();
    let translation = iso.translation.vector + Vector3::new(d[0], d[1], d[2]) * 1e-3;
    let rotation =
        iso.rotation * UnitQuaternion::from_scaled_axis(Vector3::new(d[3], d[4], d[5]) * 1e-3);
    HandEye::from_pose(&Pose::from_isometry(&Isometry3::from_parts(
        Translation3::from(translation),
        rotation,
    )))
}

/// How far apart two hand-eyes are: the larger of the translation (mm) and the rotation (mrad).
fn difference(a: &HandEye, b: &HandEye) -> f64 {
    let (a, b) = (a.pose().isometry(), b.pose().isometry());
    let translation = (a.translation.vector - b.translation.vector).norm() * 1e3;
    let rotation = a.rotation.angle_to(&b.rotation) * 1e3;
    translation.max(rotation)
}

/// Rounded to a micrometre and a ten-thousandth of a degree (far below what
/// the frames tell), so the file reads plainly: the decimal's nearest float.
fn tidy(hand_eye: HandEye) -> HandEye {
    let round = |v: f64, digits: usize| format!("{v:.digits$}").parse().unwrap_or(v) + 0.0;
    HandEye {
        translation: hand_eye.translation.map(|v| round(v, 6)),
        rotation: hand_eye.rotation.map(|v| round(v, 4)),
    }
}

/// Predicted minus observed pixel of every observation (x, y in turn); the
/// colour and frame of the first cube behind the camera when one is.
fn residuals(
    frames: &[CalibrationFrame],
    observations: &[Observation],
    intrinsics: &Intrinsics,
    hand_eye: HandEye,
) -> Result<DVector<f64>, (usize, Colour)> {
    let calibration = Calibration {
        intrinsics: *intrinsics,
        hand_eye: Some(hand_eye),
    };
    let mut r = DVector::zeros(2 * observations.len());
    for (i, o) in observations.iter().enumerate() {
        let p = calibration
            .camera(&frames[o.frame].pose)
            .project(o.truth)
            .ok_or((o.frame, o.colour))?;
        r[2 * i] = p[0] - o.pixel[0];
        r[2 * i + 1] = p[1] - o.pixel[1];
    }
    Ok(r)
}

/// The residuals' derivatives by central differences (px per mm and mrad).
fn jacobian(
    frames: &[CalibrationFrame],
    observations: &[Observation],
    intrinsics: &Intrinsics,
    hand_eye: HandEye,
) -> Result<DMatrix<f64>, (usize, Colour)> {
    let mut j = DMatrix::zeros(2 * observations.len(), 6);
    for k in 0..6 {
        let mut d = [0.0; 6];
        d[k] = STEP;
        let plus = residuals(frames, observations, intrinsics, moved(&hand_eye, &d))?;
        d[k] = -STEP;
        let minus = residuals(frames, observations, intrinsics, moved(&hand_eye, &d))?;
        j.set_column(k, &((plus - minus) / (2.0 * STEP)));
    }
    Ok(j)
}

/// Levenberg-Marquardt from `start` on fixed observations.
fn fit(
    frames: &[CalibrationFrame],
    observations: &[Observation],
    intrinsics: &Intrinsics,
    start: HandEye,
) -> Result<HandEye, CalibrateError> {
    let behind = |hand_eye: HandEye| {
        move |(frame, colour): (usize, Colour)| CalibrateError::BehindCamera {
            frame: frames[frame].name.clone(),
            colour: colour.name(),
            translation: hand_eye.translation,
            rotation: hand_eye.rotation,
        }
    };
    let mut hand_eye = start;
    let mut r = residuals(frames, observations, intrinsics, hand_eye).map_err(behind(hand_eye))?;
    let mut lambda = 1e-3;
    for _ in 0..MAX_ITERATIONS {
        let j = jacobian(frames, observations, intrinsics, hand_eye).map_err(behind(hand_eye))?;
        let normal: Matrix6<f64> = (j.transpose() * &j).fixed_view::<6, 6>(0, 0).into();
        let gradient: Vector6<f64> = (j.transpose() * &r).fixed_rows::<6>(0).into();
        let mut step = None;
        while lambda < 1e12 {
            let damped = normal + Matrix6::from_diagonal(&normal.diagonal()) * lambda;
            let candidate = damped
                .cholesky()
                .map(|c| c.solve(&-gradient))
                .map(|d| (d, moved(&hand_eye, d.as_slice())))
                .and_then(|(d, h)| {
                    residuals(frames, observations, intrinsics, h)
                        .ok()
                        .filter(|rc| rc.norm_squared() < r.norm_squared())
                        .map(|rc| (d, h, rc))
                });
            match candidate {
                Some(accepted) => {
                    step = Some(accepted);
                    lambda = (lambda / 10.0).max(1e-12);
                    break;
                }
                None => lambda *= 10.0,
            }
        }
        // No step lowers the error: at the minimum.
        let Some((d, h, rc)) = step else { break };
        hand_eye = h;
        r = rc;
        if d.norm() < 1e-6 {
            break;
        }
    }
    Ok(hand_eye)
}

/// The residuals per frame, the estimate's uncertainty and what it means on
/// the table; an error when the poses do not determine the estimate.
fn report(
    frames: &[CalibrationFrame],
    observations: &[Observation],
    left_out: Vec<Vec<String>>,
    intrinsics: &Intrinsics,
    hand_eye: HandEye,
    rounds: usize,
) -> Result<HandEyeFit, CalibrateError> {
    let r = residuals(frames, observations, intrinsics, hand_eye)
        .map_err(|_| CalibrateError::Implausible("puts a cube behind the camera".into()))?;
    let j = jacobian(frames, observations, intrinsics, hand_eye)
        .map_err(|_| CalibrateError::Implausible("puts a cube behind the camera".into()))?;
    let normal: Matrix6<f64> = (j.transpose() * &j).fixed_view::<6, 6>(0, 0).into();
    // Per pixel of observation error (mm and mrad per px), then scaled by the residuals' sd.
    let per_pixel = normal
        .try_inverse()
        .unwrap_or(Matrix6::from_element(f64::INFINITY));
    let sd_per_px: [f64; 6] = std::array::from_fn(|k| per_pixel[(k, k)].max(0.0).sqrt());
    let mm_per_px = sd_per_px[..3].iter().copied().fold(0.0, f64::max);
    let deg_per_px = sd_per_px[3..].iter().copied().fold(0.0, f64::max) * 1e-3f64.to_degrees();
    let determined = per_pixel.iter().all(|v| v.is_finite())
        && mm_per_px <= MAX_MM_PER_PIXEL
        && deg_per_px <= MAX_DEG_PER_PIXEL;
    if !determined {
        return Err(CalibrateError::IllConditioned {
            mm_per_px,
            deg_per_px,
        });
    }
    let m = r.len() as f64;
    let sigma = (r.norm_squared() / (m - 6.0)).sqrt();
    let covariance = per_pixel * sigma * sigma;
    let calibration = Calibration {
        intrinsics: *intrinsics,
        hand_eye: Some(hand_eye),
    };
    // Per observation: reprojection error (px), error on the table (mm), and
    // the prediction's sd from the estimate's uncertainty (mm).
    let mut per_observation = Vec::with_capacity(observations.len());
    for (i, o) in observations.iter().enumerate() {
        let camera = calibration.camera(&frames[o.frame].pose);
        let px = (r[2 * i].powi(2) + r[2 * i + 1].powi(2)).sqrt();
        let mm = camera
            .back_project(o.pixel, o.truth[2])
            .map_or(f64::INFINITY, |p| {
                ((p[0] - o.truth[0]).powi(2) + (p[1] - o.truth[1]).powi(2)).sqrt() * 1e3
            });
        let row = j.fixed_rows::<2>(2 * i);
        let variance = (row * covariance * row.transpose()).trace();
        let calibration_mm =
            variance.max(0.0).sqrt() * pixel_size(&camera, o.pixel, o.truth[2]) * 1e3;
        per_observation.push((o.frame, px, mm, calibration_mm));
    }
    let rms = |values: &mut dyn Iterator<Item = f64>| {
        let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
        (sum / n.max(1) as f64).sqrt()
    };
    let frame_residuals = frames
        .iter()
        .zip(left_out)
        .enumerate()
        .map(|(k, (frame, left_out))| FrameResidual {
            frame: frame.name.clone(),
            cubes: observations
                .iter()
                .filter(|o| o.frame == k)
                .map(|o| o.colour)
                .collect(),
            left_out,
            rms_px: rms(&mut per_observation.iter().filter(|o| o.0 == k).map(|o| o.1)),
            rms_mm: rms(&mut per_observation.iter().filter(|o| o.0 == k).map(|o| o.2)),
        })
        .collect();
    let rms_mm = rms(&mut per_observation.iter().map(|o| o.2));
    let calibration_mm = rms(&mut per_observation.iter().map(|o| o.3));
    let sd = |k: usize| covariance[(k, k)].max(0.0).sqrt();
    Ok(HandEyeFit {
        hand_eye,
        sd_translation_mm: [sd(0), sd(1), sd(2)],
        sd_rotation_deg: [3, 4, 5].map(|k| (sd(k) * 1e-3).to_degrees()),
        mm_per_px,
        deg_per_px,
        frames: frame_residuals,
        cubes: observations.len(),
        rms_px: rms(&mut per_observation.iter().map(|o| o.1)),
        rms_mm,
        calibration_mm,
        expected_mm: rms_mm.hypot(calibration_mm),
        rounds,
    })
}

impl HandEyeFit {
    /// The calibration file: `intrinsics` and the estimate, with a comment
    /// saying where it came from; `Calibration::load` reads it.
    pub fn calibration_toml(&self, intrinsics: &Intrinsics) -> String {
        let calibration = Calibration {
            intrinsics: *intrinsics,
            hand_eye: Some(self.hand_eye),
        };
        format!(
            "# Hand-eye calibration by `ibcdmp detect calibrate` from {} frames ({} cubes):\n\
             # residual {:.2} px RMS, {:.2} mm on the table; expected detection error {:.2} mm.\n{}",
            self.frames.len(),
            self.cubes,
            self.rms_px,
            self.rms_mm,
            self.expected_mm,
            toml::to_string(&calibration).expect("plain data serialises")
        )
    }
}

#[cfg(test)]
mod tests {
    use super::super::render::{self, Look};
    use super::*;
    use crate::geom::scene::{Cube, Cup};
    use nalgebra::Rotation3;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// The offset the frames are rendered with.
    const HAND_EYE: HandEye = HandEye {
        translation: [0.01, 0.06, -0.02],
        rotation: [1.5, -2.0, 3.0],
    };

    /// Three cubes close enough to stay in view from tilted poses.
    fn scene() -> StackScene {
        let cube = |colour: Colour, x: f64, y: f64, yaw: f64| Cube {
            colour,
            top: [x, y, colour.paper_edge()],
            edge: colour.paper_edge(),
            yaw,
        };
        StackScene {
            cubes: vec![
                cube(Colour::Red, 0.38, 0.06, 0.3),
                cube(Colour::Orange, 0.47, 0.14, -0.2),
                cube(Colour::Blue, 0.37, 0.19, 0.6),
            ],
            cup: Cup {
                base: [0.56, -0.12, 0.0],
                radius: 0.045,
                height: 0.11,
            },
            goal: [0.3, 0.35, 0.0],
        }
        .validated("calibration scene")
        .unwrap()
    }

    /// The camera at `eye` looking at `target`, the image's x along the
    /// base's y turned by `roll` degrees about the view: the tool's pose for
    /// it (as the operator centres the cubes in the live image).
    fn looking_at(eye: [f64; 3], target: [f64; 3], roll: f64) -> Pose {
        let (eye, target) = (Vector3::from(eye), Vector3::from(target));
        let z = (target - eye).normalize();
        let x = (Vector3::y() - z * z.y).normalize();
        let y = z.cross(&x);
        let r = Rotation3::from_basis_unchecked(&[x, y, z])
            * Rotation3::from_axis_angle(&Vector3::z_axis(), roll.to_radians());
        let camera = Isometry3::from_parts(
            Translation3::from(eye),
            UnitQuaternion::from_rotation_matrix(&r),
        );
        Pose::from_isometry(&(camera * HAND_EYE.pose().isometry().inverse()))
    }

    const TARGET: [f64; 3] = [0.42, 0.13, 0.05];

    /// Six camera poses 0.5 to 0.7 m above the cubes, tilted by up to 17
    /// degrees and turned about the view by up to 180.
    fn poses() -> Vec<Pose> {
        [
            ([0.42, 0.13, 0.75], 0.0),
            ([0.30, 0.12, 0.65], 60.0),
            ([0.55, 0.05, 0.60], -60.0),
            ([0.42, 0.30, 0.70], 120.0),
            ([0.40, -0.05, 0.65], -120.0),
            ([0.52, 0.22, 0.55], 180.0),
        ]
        .iter()
        .map(|&(eye, roll)| looking_at(eye, TARGET, roll))
        .collect()
    }

    /// The frames at `poses`, under `look` (each seed's own when none: light
    /// up to 30 degrees off vertical, blur, noise).
    fn frames(poses: &[Pose], look: Option<Look>) -> Vec<CalibrationFrame> {
        let calibration = Calibration {
            hand_eye: Some(HAND_EYE),
            ..render::gen3()
        };
        poses
            .iter()
            .enumerate()
            .map(|(k, pose)| {
                let r = render::random_at(
                    k as u64 + 1,
                    scene(),
                    Some(*pose),
                    &calibration,
                    render::Effects::NONE,
                );
                let image = match look {
                    Some(look) => render::render(
                        &render::Objects::from(&r.scene),
                        &calibration.camera(pose),
                        &look,
                    ),
                    None => r.image,
                };
                CalibrationFrame {
                    name: format!("frame{k}"),
                    image,
                    pose: *pose,
                }
            })
            .collect()
    }

    fn run(frames: &[CalibrationFrame]) -> Result<HandEyeFit, CalibrateError> {
        calibrate(frames, &scene(), &render::gen3(), &DetectPreset::default())
    }

    /// Translation (mm) and rotation (deg) from the rendered offset.
    fn error(fit: &HandEyeFit) -> (f64, f64) {
        let (a, b) = (fit.hand_eye.pose().isometry(), HAND_EYE.pose().isometry());
        (
            (a.translation.vector - b.translation.vector).norm() * 1e3,
            a.rotation.angle_to(&b.rotation).to_degrees(),
        )
    }

    #[test]
    fn six_poses_recover_the_offset_within_1_mm_and_a_tenth_of_a_degree() {
        // Light from above, sharp and clean: what is left is the geometry's.
        let fit = run(&frames(&poses(), Some(Look::PLAIN))).unwrap();
        let (mm, deg) = error(&fit);
        eprintln!("plain look: off by {mm:.3} mm, {deg:.4} deg; {fit:?}");
        assert!(mm < 1.0 && deg < 0.1, "{mm} mm, {deg} deg: {fit:?}");
        assert_eq!(fit.cubes, 18, "{fit:?}");
        assert!(fit.frames.iter().all(|f| f.left_out.is_empty()));
        assert!(fit.rms_px < 0.5 && fit.rms_mm < 0.5, "{fit:?}");
        assert!(fit.expected_mm >= fit.rms_mm && fit.calibration_mm > 0.0);
        // The file it makes reads back as the estimate.
        let text = fit.calibration_toml(&render::gen3().intrinsics);
        let back = Calibration::parse(&text, "cal.toml").unwrap();
        assert_eq!(back.hand_eye, Some(fit.hand_eye));
    }

    #[test]
    fn under_varied_light_the_error_is_within_the_reported_uncertainty() {
        let fit = run(&frames(&poses(), None)).unwrap();
        let (mm, deg) = error(&fit);
        let norm = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let (sd_mm, sd_deg) = (norm(fit.sd_translation_mm), norm(fit.sd_rotation_deg));
        eprintln!(
            "seeds' looks: off by {mm:.3} mm, {deg:.4} deg; sd {sd_mm:.3} mm, {sd_deg:.4} deg; {fit:?}"
        );
        assert!(mm < 3.0 * sd_mm && deg < 3.0 * sd_deg, "{fit:?}");
        assert!(mm < 2.0 && deg < 0.2, "{fit:?}");
        assert_eq!(fit.cubes, 18, "{fit:?}");
    }

    #[test]
    fn the_residual_grows_with_the_pose_noise() {
        let frames = frames(&poses(), None);
        let mut rng = ChaCha8Rng::seed_from_u64(22);
        let mut last = -1.0;
        let mut without = 0.0;
        for noise_mm in [0.0, 1.0, 3.0] {
            let normal = Normal::new(0.0, noise_mm * 1e-3).unwrap();
            let mut noisy = frames.clone();
            for f in &mut noisy {
                for v in &mut f.pose.translation {
                    *v += normal.sample(&mut rng);
                }
            }
            let fit = run(&noisy).unwrap();
            eprintln!(
                "pose noise {noise_mm} mm: residual {:.3} px, {:.3} mm; expected detection error {:.3} mm; off by {:?}; sd {:?} mm {:?} deg",
                fit.rms_px,
                fit.rms_mm,
                fit.expected_mm,
                error(&fit),
                fit.sd_translation_mm,
                fit.sd_rotation_deg
            );
            assert!(fit.rms_mm > last, "{noise_mm} mm: {fit:?}");
            last = fit.rms_mm;
            // The camera moves with the tool: its error adds to the
            // detector's, about sqrt(2) times the noise on the table.
            if noise_mm == 0.0 {
                without = fit.rms_mm;
            }
            let expected = without.hypot(2f64.sqrt() * noise_mm);
            assert!(
                (0.6 * expected..1.5 * expected).contains(&fit.rms_mm),
                "{noise_mm} mm: {} mm, expected about {expected} mm",
                fit.rms_mm
            );
        }
    }

    #[test]
    fn too_few_frames_and_one_pose_are_refused() {
        let poses = poses();
        let e = run(&frames(&poses[..2], None)).unwrap_err().to_string();
        assert!(e.starts_with("2 frames: expected at least 3"), "{e}");
        let e = run(&frames(&[poses[0]; 6], None)).unwrap_err().to_string();
        eprintln!("six frames at one pose: {e}");
        assert!(e.contains("the poses do not determine the hand-eye"), "{e}");
        let e = parse_poses(
            "x,y,z,theta_x,theta_y,theta_z\n0,0,0.5,180,0,90\n",
            "p.csv",
            2,
        )
        .unwrap_err();
        assert_eq!(e, "p.csv: 1 poses, expected one per frame (2)");
        let e = parse_poses("0,0,0.5,180,0,90\n0,0,50,180,0,90\n", "p.csv", 2).unwrap_err();
        assert_eq!(e, "p.csv line 2: a position beyond 10 m, expected metres");
        let e = parse_poses("0,0,0.5,180,0,90\n0,0,0.5,180,0\n", "p.csv", 2).unwrap_err();
        assert!(e.contains("p.csv line 2: 5 columns, expected 6"), "{e}");
        assert_eq!(
            parse_poses(
                "x,y,z,theta_x,theta_y,theta_z\n0.4,0.1,0.5,180,0,90\n",
                "p.csv",
                1
            ),
            Ok(vec![Pose::parse("0.4,0.1,0.5,180,0,90").unwrap()])
        );
    }

    #[test]
    fn a_frame_without_cubes_is_named() {
        let mut frames = frames(&poses()[..3], None);
        frames[1].image = RgbImage::from_pixel(640, 480, image::Rgb([120, 90, 70]));
        let e = run(&frames).unwrap_err().to_string();
        assert!(
            e.starts_with("frame frame1: no cube found (red cube: MISSING"),
            "{e}"
        );
    }
}
