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
/// each side, on a grid of `step`, then finer about the best. Each grid's
/// places are scored nearest its middle first: the best is usually near, and
/// its score bounds the others' early (`score` stops once a place cannot
/// win). Of places that score alike the first in the grid's raster order
/// wins, as when the grid is scanned in that order.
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
        let mut grid: Vec<(i32, i32)> = (-n..=n)
            .flat_map(|i| (-n..=n).map(move |j| (i, j)))
            .collect();
        grid.sort_by_key(|&(i, j)| i * i + j * j);
        // The best's place in raster order; none while no place of this grid beat the last's.
        let mut best_order: Option<i32> = None;
        for (i, j) in grid {
            let order = (i + n) * (2 * n + 1) + j + n;
            let wins_ties = best_order.is_some_and(|b| order < b);
            let at = [centre[0] + i as f64 * step, centre[1] + j as f64 * step];
            if let Some((score, _)) = score(image, &view, &circle, at, best.0, wins_ties) {
                if score > best.0 || (wins_ties && score == best.0) {
                    best = (score, at);
                    best_order = Some(order);
                }
            }
        }
    }
    let (_, support) = score(image, &view, &circle, best.1, f64::MIN, false)?;
    (best.0 > f64::MIN).then_some(RimFit {
        centre: best.1,
        support,
    })
}

/// The mean change across the rim at `centre` (capped), and the share of
/// its points on an edge; none as soon as the mean cannot be more than
/// `beat` (or as much, when `wins_ties`): the search only asks whether a
/// place is better.
fn score(
    image: &RgbImage,
    view: &PlaneView,
    circle: &[[f64; 2]],
    centre: [f64; 2],
    beat: f64,
    wins_ties: bool,
) -> Option<(f64, f64)> {
    let mut projected = [None; POINTS];
    for (to, p) in projected.iter_mut().zip(circle) {
        *to = view.project([centre[0] + p[0], centre[1] + p[1]]);
    }
    let n = projected.len();
    let losing = losing_sum(beat, wins_ties, n);
    let (mut sum, mut on_edge) = (0.0, 0usize);
    for k in 0..n {
        // Each point left adds at most `CAP`.
        if sum + CAP * (n - k) as f64 <= losing {
            return None;
        }
        let (Some(before), Some(p), Some(after)) = (
            projected[(k + n - 1) % n],
            projected[k],
            projected[(k + 1) % n],
        ) else {
            continue;
        };
        if let Some(change) = change_at(image, before, p, after) {
            sum += change.min(CAP);
            on_edge += (change >= EDGE) as usize;
        }
    }
    Some((sum / n as f64, on_edge as f64 / n as f64))
}

/// The largest sum of `n` points' changes whose mean does not beat `beat`
/// (is not more, or less when it `wins_ties`); -1 for none. The sums are
/// whole numbers, so a sum loses exactly when it is at most this: a
/// comparison a point instead of a division.
fn losing_sum(beat: f64, wins_ties: bool, n: usize) -> f64 {
    let loses = |sum: f64| {
        let mean = sum / n as f64;
        mean < beat || (mean == beat && !wins_ties)
    };
    let most = CAP * n as f64;
    let mut sum = (beat * n as f64).floor().clamp(-1.0, most);
    while sum < most && loses(sum + 1.0) {
        sum += 1.0;
    }
    while sum >= 0.0 && !loses(sum) {
        sum -= 1.0;
    }
    sum
}

/// The change across the ellipse at `p`, perpendicular to its tangent (from
/// the point `before` to the point `after`).
fn change_at(image: &RgbImage, before: [f64; 2], p: [f64; 2], after: [f64; 2]) -> Option<f64> {
    let (tx, ty) = (after[0] - before[0], after[1] - before[1]);
    // 1.5 px either side of `p` along the normal.
    let sides = |len: f64| {
        let normal = [ty / len, -tx / len];
        [1.5, -1.5].map(|d| [p[0] + d * normal[0], p[1] + d * normal[1]])
    };
    // The square root of the sum is a few units in the last place off
    // `hypot` (a call a point: a fifth of the search), which moves the sides
    // by far less than 1e-9 px: only a side that near a pixel's edge needs `hypot`.
    let quick = (tx * tx + ty * ty).sqrt();
    let near_an_edge = |v: f64| {
        let fraction = (v - v as i64 as f64).abs();
        !(1e-9..1.0 - 1e-9).contains(&fraction)
    };
    let mut at = sides(quick);
    if !(quick > 1e-100) || at.iter().flatten().any(|&v| near_an_edge(v)) {
        let len = tx.hypot(ty);
        if len <= 0.0 {
            return None;
        }
        at = sides(len);
    }
    change_between(image, at[0], at[1])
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

/// The colour's change between the pixels at `a` and `b`, when both are in the frame.
fn change_between(image: &RgbImage, a: [f64; 2], b: [f64; 2]) -> Option<f64> {
    let (width, height) = (image.width() as usize, image.height() as usize);
    let raw = image.as_raw();
    let at = |[x, y]: [f64; 2]| {
        (x >= 0.0 && y >= 0.0 && x < width as f64 && y < height as f64).then(|| {
            let k = 3 * (y as usize * width + x as usize);
            [raw[k], raw[k + 1], raw[k + 2]]
        })
    };
    let (a, b) = (at(a)?, at(b)?);
    // In whole numbers: the same sum.
    Some((0..3).map(|c| a[c].abs_diff(b[c]) as u32).sum::<u32>() as f64)
}
