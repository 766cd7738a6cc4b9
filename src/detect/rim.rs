//! The cup by its shape (issue 38): its rim is a circle of known radius at a
//! known height, so for the camera's pose its image at each place is an
//! ellipse of known size. Where the cup's colour region says the cup is
//! about, the places nearby are searched for the ellipse the frame's edges
//! follow best: along the rim the inside (the bottom and the inner wall)
//! meets the table beyond and the outer wall in front, and both differ from
//! it in brightness or colour. The region's colour is the support that
//! starts the search, not the measure.

use super::camera::Camera;
use image::RgbImage;

/// Points along the rim.
const POINTS: usize = 64;
/// A point is on an edge when the colour across it changes by this much
/// (the sum over the channels, of 765, across 3 px).
const EDGE: f64 = 24.0;
/// A change counts up to this much: one strong edge does not make a rim.
const CAP: f64 = 120.0;

/// The rim the edges follow best: its centre on the table, and the share of
/// its points on an edge.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct RimFit {
    pub centre: [f64; 2],
    pub support: f64,
}

/// The search: from `start` (m, on the table) over a square `reach` wide
/// each side, on a grid of `step`, then finer about the best.
pub(super) fn search(
    image: &RgbImage,
    camera: &Camera,
    start: [f64; 2],
    rim: f64,
    radius: f64,
) -> Option<RimFit> {
    let circle: Vec<[f64; 2]> = (0..POINTS)
        .map(|k| {
            let (s, c) = (k as f64 * std::f64::consts::TAU / POINTS as f64).sin_cos();
            [radius * c, radius * s]
        })
        .collect();
    let view = PlaneView::new(camera, rim);
    let mut best = (f64::MIN, start);
    for (reach, step) in [(0.04f64, 0.004f64), (0.004, 0.0005), (0.0005, 0.0001)] {
        let centre = best.1;
        let n = (reach / step).round() as i32;
        for i in -n..=n {
            for j in -n..=n {
                let at = [centre[0] + i as f64 * step, centre[1] + j as f64 * step];
                if let Some((score, _)) = score(image, &view, &circle, at, best.0) {
                    if score > best.0 {
                        best = (score, at);
                    }
                }
            }
        }
    }
    let (_, support) = score(image, &view, &circle, best.1, f64::MIN)?;
    (best.0 > f64::MIN).then_some(RimFit {
        centre: best.1,
        support,
    })
}

/// The mean change across the rim at `centre` (capped), and the share of
/// its points on an edge; none as soon as the mean cannot be more than
/// `beat` (each point adds at most `CAP`; the sums are whole numbers, so
/// the bound is exact): the search only asks whether a place is better.
fn score(
    image: &RgbImage,
    view: &PlaneView,
    circle: &[[f64; 2]],
    centre: [f64; 2],
    beat: f64,
) -> Option<(f64, f64)> {
    let mut projected = [None; POINTS];
    for (to, p) in projected.iter_mut().zip(circle) {
        *to = view.project([centre[0] + p[0], centre[1] + p[1]]);
    }
    let (mut sum, mut on_edge) = (0.0, 0usize);
    let n = projected.len();
    for k in 0..n {
        if (sum + CAP * (n - k) as f64) / n as f64 <= beat {
            return None;
        }
        let (Some(before), Some(p), Some(after)) = (
            projected[(k + n - 1) % n],
            projected[k],
            projected[(k + 1) % n],
        ) else {
            continue;
        };
        // Across the ellipse: perpendicular to its tangent.
        let (tx, ty) = (after[0] - before[0], after[1] - before[1]);
        let len = tx.hypot(ty);
        if len <= 0.0 {
            continue;
        }
        let normal = [ty / len, -tx / len];
        let Some(change) = change_across(image, p, normal) else {
            continue;
        };
        sum += change.min(CAP);
        on_edge += (change >= EDGE) as usize;
    }
    Some((sum / n as f64, on_edge as f64 / n as f64))
}

/// The rim's plane z = `rim` as the camera sees it: `Camera::project` of
/// its points with the camera's rotation as a matrix, worked out once for the
/// search's 54,000 points (the same pixels to about 1e-13 px: the quaternion
/// rotates in another order of operations).
struct PlaneView {
    /// The base-to-camera rotation's rows, and the camera's centre.
    rows: [[f64; 3]; 3],
    eye: [f64; 3],
    rim: f64,
    intrinsics: super::camera::Intrinsics,
}

impl PlaneView {
    fn new(camera: &Camera, rim: f64) -> PlaneView {
        let m = camera.base_from_camera.rotation.to_rotation_matrix();
        let t = camera.base_from_camera.translation.vector;
        PlaneView {
            // The inverse rotation: the transpose, so the matrix's columns.
            rows: std::array::from_fn(|r| std::array::from_fn(|c| m.matrix()[(c, r)])),
            eye: [t.x, t.y, t.z],
            rim,
            intrinsics: camera.intrinsics,
        }
    }

    /// The pixel where the plane's point `p` appears, if in front of the lens.
    fn project(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        let d = [
            p[0] - self.eye[0],
            p[1] - self.eye[1],
            self.rim - self.eye[2],
        ];
        let c = self.rows.map(|r| r[0] * d[0] + r[1] * d[1] + r[2] * d[2]);
        if c[2] <= 1e-9 {
            return None;
        }
        let i = &self.intrinsics;
        Some([i.fx * c[0] / c[2] + i.cx, i.fy * c[1] / c[2] + i.cy])
    }
}

/// The colour's change between 1.5 px either side of `p` along `normal`.
fn change_across(image: &RgbImage, p: [f64; 2], normal: [f64; 2]) -> Option<f64> {
    let (width, height) = (image.width() as usize, image.height() as usize);
    let raw = image.as_raw();
    let at = |d: f64| {
        let (x, y) = (p[0] + d * normal[0], p[1] + d * normal[1]);
        (x >= 0.0 && y >= 0.0 && x < width as f64 && y < height as f64).then(|| {
            let k = 3 * (y as usize * width + x as usize);
            [raw[k], raw[k + 1], raw[k + 2]]
        })
    };
    let (a, b) = (at(1.5)?, at(-1.5)?);
    Some((0..3).map(|c| (a[c] as f64 - b[c] as f64).abs()).sum())
}
