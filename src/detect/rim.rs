//! The cup by its shape (issue 38): its rim is a circle of known radius at a
//! known height, so for the camera's pose its image at each place is an
//! ellipse of known size. Where the cup's colour region says the cup is
//! about, the places nearby are searched for the ellipse the frame's edges
//! follow best: along the rim the inside (the bottom and the inner wall)
//! meets the table beyond and the outer wall in front, and both differ from
//! it in brightness or colour. The region's colour is the support that
//! starts the search, not the measure.

use super::camera::{Camera, PlaneView};
use image::RgbImage;

/// Points along the rim (`avx2::score` takes four at a time).
const POINTS: usize = 64;
const _: () = assert!(POINTS.is_multiple_of(4));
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
    let circle = circle(radius);
    let view = PlaneView::new(camera, rim);
    let mut best = (f64::MIN, start);
    for (&(reach, step), grid) in GRIDS.iter().zip(places()) {
        let centre = best.1;
        let n = (reach / step).round() as i32;
        // The best's place in raster order; none while no place of this grid beat the last's.
        let mut best_order: Option<i32> = None;
        for &(i, j) in grid {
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

/// The search's grids, coarse to fine: how far each side (m) and the step.
const GRIDS: [(f64, f64); 3] = [(0.04, 0.004), (0.004, 0.0005), (0.0005, 0.0001)];

/// Each grid's places (i, j) from -n to n, nearest its middle first, ties in
/// raster order: worked out once.
fn places() -> &'static [Vec<(i32, i32)>; 3] {
    static PLACES: std::sync::OnceLock<[Vec<(i32, i32)>; 3]> = std::sync::OnceLock::new();
    PLACES.get_or_init(|| {
        GRIDS.map(|(reach, step)| {
            let n = (reach / step).round() as i32;
            let mut grid: Vec<(i32, i32)> = (-n..=n)
                .flat_map(|i| (-n..=n).map(move |j| (i, j)))
                .collect();
            grid.sort_by_key(|&(i, j)| i * i + j * j);
            grid
        })
    })
}

/// The rim's points about its centre.
fn circle(radius: f64) -> [[f64; 2]; POINTS] {
    std::array::from_fn(|k| {
        let (s, c) = (k as f64 * std::f64::consts::TAU / POINTS as f64).sin_cos();
        [radius * c, radius * s]
    })
}

/// The mean change across the rim at `centre` (capped), and the share of
/// its points on an edge; none as soon as the mean cannot be more than
/// `beat` (or as much, when `wins_ties`): the search only asks whether a
/// place is better.
fn score(
    image: &RgbImage,
    view: &PlaneView,
    circle: &[[f64; 2]; POINTS],
    centre: [f64; 2],
    beat: f64,
    wins_ties: bool,
) -> Option<(f64, f64)> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2.
        return unsafe { avx2::score(image, view, circle, centre, beat, wins_ties) };
    }
    score_portable(image, view, circle, centre, beat, wins_ties)
}

/// `score`, a point at a time.
fn score_portable(
    image: &RgbImage,
    view: &PlaneView,
    circle: &[[f64; 2]; POINTS],
    centre: [f64; 2],
    beat: f64,
    wins_ties: bool,
) -> Option<(f64, f64)> {
    let mut projected = [None; POINTS];
    for (to, p) in projected.iter_mut().zip(circle) {
        *to = view.project([centre[0] + p[0], centre[1] + p[1]]);
    }
    let n = POINTS;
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

/// `score_portable` four points at a time: the same operations in the same
/// order on each, so the same bits. The changes are whole numbers, so they
/// are summed as integers, four at a time, to the same sum.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::*;
    use std::arch::x86_64::*;

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn score(
        image: &RgbImage,
        view: &PlaneView,
        circle: &[[f64; 2]; POINTS],
        centre: [f64; 2],
        beat: f64,
        wins_ties: bool,
    ) -> Option<(f64, f64)> {
        let n = POINTS;
        let set = _mm256_set1_pd;
        let (x, y, front) = project(view, circle, centre);
        let (width, height) = (image.width() as usize, image.height() as usize);
        let raw = image.as_raw();
        if !(4..=i32::MAX as usize).contains(&raw.len()) {
            return score_portable(image, view, circle, centre, beat, wins_ties);
        }
        let losing = losing_sum(beat, wins_ties, n);
        let (mut sum, mut sum_to_last, mut on_edge) = (0i32, 0i32, 0u32);
        for k in (0..n).step_by(4) {
            // As the portable one's check at point k.
            if f64::from(sum) + CAP * (n - k) as f64 <= losing {
                return None;
            }
            let (px, py) = (load(&x, k + 1), load(&y, k + 1));
            let tx = _mm256_sub_pd(load(&x, k + 2), load(&x, k));
            let ty = _mm256_sub_pd(load(&y, k + 2), load(&y, k));
            // As `change_at`: the normal of the tangent of the quick length.
            let quick = _mm256_sqrt_pd(_mm256_add_pd(_mm256_mul_pd(tx, tx), _mm256_mul_pd(ty, ty)));
            let nx = _mm256_div_pd(ty, quick);
            let ny = _mm256_div_pd(_mm256_xor_pd(tx, set(-0.0)), quick);
            // No closure over vectors here: one left out of line is slow.
            let sides = [
                [
                    _mm256_add_pd(px, _mm256_mul_pd(set(1.5), nx)),
                    _mm256_add_pd(py, _mm256_mul_pd(set(1.5), ny)),
                ],
                [
                    _mm256_add_pd(px, _mm256_mul_pd(set(-1.5), nx)),
                    _mm256_add_pd(py, _mm256_mul_pd(set(-1.5), ny)),
                ],
            ];
            // Lanes where the quick length decides the pixels, as `near_an_edge` says.
            let mut quick_decides = _mm256_cmp_pd::<_CMP_GT_OQ>(quick, set(1e-100));
            let mut in_frame = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
            for side in &sides {
                for (v, end) in side.iter().zip([width, height]) {
                    let whole = _mm256_round_pd::<{ _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC }>(*v);
                    let fraction = _mm256_andnot_pd(set(-0.0), _mm256_sub_pd(*v, whole));
                    let far = _mm256_and_pd(
                        _mm256_cmp_pd::<_CMP_GE_OQ>(fraction, set(1e-9)),
                        _mm256_cmp_pd::<_CMP_LT_OQ>(fraction, set(1.0 - 1e-9)),
                    );
                    quick_decides = _mm256_and_pd(quick_decides, far);
                    let inside = _mm256_and_pd(
                        _mm256_cmp_pd::<_CMP_GE_OQ>(*v, set(0.0)),
                        _mm256_cmp_pd::<_CMP_LT_OQ>(*v, set(end as f64)),
                    );
                    in_frame = _mm256_and_pd(in_frame, inside);
                }
            }
            let quick_decides = _mm256_movemask_pd(quick_decides);
            let in_frame = _mm256_movemask_pd(in_frame);
            // The lanes whose point and both neighbours are in front of the lens.
            let f = (front >> k) as i32;
            let fronts = f & f >> 1 & f >> 2 & 0xf;
            // The sides' pixels' offsets in `raw`, where in the frame.
            let (a, b) = (offsets(sides[0], width), offsets(sides[1], width));
            // A pixel is read as 4 bytes: the last one's take the scalar path.
            let last = _mm_set1_epi32(raw.len() as i32 - 4);
            let past = _mm_or_si128(_mm_cmpgt_epi32(a, last), _mm_cmpgt_epi32(b, last));
            let fits = !_mm_movemask_ps(_mm_castsi128_ps(past));
            let by_pixels = fronts & quick_decides & in_frame;
            let mut change = pixels_changes(raw, a, b, lanes(by_pixels & fits));
            let exact = fronts & !quick_decides;
            if exact | (by_pixels & !fits) != 0 {
                let mut lane_changes = [0i32; 4];
                _mm_storeu_si128(lane_changes.as_mut_ptr().cast(), change);
                let (mut at_a, mut at_b) = ([0i32; 4], [0i32; 4]);
                _mm_storeu_si128(at_a.as_mut_ptr().cast(), a);
                _mm_storeu_si128(at_b.as_mut_ptr().cast(), b);
                for (lane, k) in (k..k + 4).enumerate() {
                    if exact >> lane & 1 == 1 {
                        let t = [x[k + 2] - x[k], y[k + 2] - y[k]];
                        let change = change_exact(image, [x[k + 1], y[k + 1]], t);
                        lane_changes[lane] = change.map_or(0, |c| c as i32);
                    } else if (by_pixels & !fits) >> lane & 1 == 1 {
                        let (a, b) = (at_a[lane] as usize, at_b[lane] as usize);
                        lane_changes[lane] = pixels_change(raw, a, b) as i32;
                    }
                }
                change = _mm_loadu_si128(lane_changes.as_ptr().cast());
            }
            let capped = _mm_min_epi32(change, _mm_set1_epi32(CAP as i32));
            let edges = _mm_cmpgt_epi32(change, _mm_set1_epi32(EDGE as i32 - 1));
            // The point before the last is summed apart for the last check.
            sum_to_last = sum
                + _mm_extract_epi32::<0>(capped)
                + _mm_extract_epi32::<1>(capped)
                + _mm_extract_epi32::<2>(capped);
            sum = sum_to_last + _mm_extract_epi32::<3>(capped);
            on_edge += _mm_movemask_ps(_mm_castsi128_ps(edges)).count_ones();
        }
        // The portable one checks each point; the bound falls point by point,
        // so it holds at some point exactly when it holds at the last.
        if f64::from(sum_to_last) + CAP <= losing {
            return None;
        }
        Some((f64::from(sum) / n as f64, f64::from(on_edge) / n as f64))
    }

    /// The offsets in the image's bytes of the pixels at `[x, y]`, for the
    /// lanes in the frame (a row `width` px).
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn offsets([x, y]: [__m256d; 2], width: usize) -> __m128i {
        let (x, y) = (_mm256_cvttpd_epi32(x), _mm256_cvttpd_epi32(y));
        let at = _mm_add_epi32(_mm_mullo_epi32(y, _mm_set1_epi32(width as i32)), x);
        _mm_mullo_epi32(at, _mm_set1_epi32(3))
    }

    /// The lanes of a 4-bit mask, as all ones or all zeros.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn lanes(mask: i32) -> __m128i {
        let bits = _mm_setr_epi32(1, 2, 4, 8);
        _mm_cmpeq_epi32(_mm_and_si128(_mm_set1_epi32(mask), bits), bits)
    }

    /// `pixels_change` in each lane of `read` for the pixels at offsets `a`
    /// and `b` in `raw`; 0 in the others, whose offsets are not read. Each
    /// pixel is read as 4 bytes, its 3 and the next one's first: the offsets
    /// read must be at most `raw.len() - 4`.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn pixels_changes(raw: &[u8], a: __m128i, b: __m128i, read: __m128i) -> __m128i {
        let (a, b) = (pixels(raw, a, read), pixels(raw, b, read));
        let difference = _mm_sub_epi8(_mm_max_epu8(a, b), _mm_min_epu8(a, b));
        // Each lane's first 3 bytes summed (the 4th times 0), in pairs then the pairs.
        let pairs = _mm_maddubs_epi16(difference, _mm_set1_epi32(0x00_01_01_01));
        _mm_madd_epi16(pairs, _mm_set1_epi16(1))
    }

    /// The 4 bytes at each offset in `at` in `raw`, in the lanes of `read`;
    /// 0 in the others, whose offsets are not read (the first pixel is read
    /// in their place: `raw` holds at least 4 bytes). Loaded one by one: a
    /// gather of 4 was a little slower on AMD's Zen 3.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn pixels(raw: &[u8], at: __m128i, read: __m128i) -> __m128i {
        let at = _mm_and_si128(at, read);
        let word = |offset: i32| {
            raw.as_ptr()
                .add(offset as usize)
                .cast::<i32>()
                .read_unaligned()
        };
        let words = _mm_setr_epi32(
            word(_mm_cvtsi128_si32(at)),
            word(_mm_extract_epi32::<1>(at)),
            word(_mm_extract_epi32::<2>(at)),
            word(_mm_extract_epi32::<3>(at)),
        );
        _mm_and_si128(words, read)
    }

    /// The rim's points in the image four at a time, as `score_portable`
    /// projects them: entry k + 1 of `x` and `y` is point k, with its
    /// neighbours either side (round the rim); bit k + 1 of the mask: point k
    /// is in front of the lens.
    #[target_feature(enable = "avx2")]
    unsafe fn project(
        view: &PlaneView,
        circle: &[[f64; 2]; POINTS],
        centre: [f64; 2],
    ) -> ([f64; POINTS + 2], [f64; POINTS + 2], u128) {
        let n = POINTS;
        let set = _mm256_set1_pd;
        let i = &view.intrinsics;
        let r = &view.rows;
        let d2 = view.height - view.eye[2];
        let (mut x, mut y) = ([0.0f64; POINTS + 2], [0.0f64; POINTS + 2]);
        let mut front = 0u128;
        for k in (0..n).step_by(4) {
            let q = |c: usize| [0, 1, 2, 3].map(|l| circle[k + l][c]);
            let d0 = _mm256_sub_pd(
                _mm256_add_pd(set(centre[0]), _mm256_loadu_pd(q(0).as_ptr())),
                set(view.eye[0]),
            );
            let d1 = _mm256_sub_pd(
                _mm256_add_pd(set(centre[1]), _mm256_loadu_pd(q(1).as_ptr())),
                set(view.eye[1]),
            );
            let c = [
                row(r[0], d0, d1, d2),
                row(r[1], d0, d1, d2),
                row(r[2], d0, d1, d2),
            ];
            let px = _mm256_add_pd(
                _mm256_div_pd(_mm256_mul_pd(set(i.fx), c[0]), c[2]),
                set(i.cx),
            );
            let py = _mm256_add_pd(
                _mm256_div_pd(_mm256_mul_pd(set(i.fy), c[1]), c[2]),
                set(i.cy),
            );
            _mm256_storeu_pd(x[k + 1..].as_mut_ptr(), px);
            _mm256_storeu_pd(y[k + 1..].as_mut_ptr(), py);
            let ahead = _mm256_cmp_pd::<_CMP_NLE_UQ>(c[2], set(1e-9));
            front |= (_mm256_movemask_pd(ahead) as u128) << (k + 1);
        }
        for v in [&mut x, &mut y] {
            (v[0], v[n + 1]) = (v[n], v[1]);
        }
        front |= (front >> n & 1) | (front >> 1 & 1) << (n + 1);
        (x, y, front)
    }

    /// Four of `v`'s entries from `at` on.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn load(v: &[f64; POINTS + 2], at: usize) -> __m256d {
        _mm256_loadu_pd(v[at..at + 4].as_ptr())
    }

    /// One row of the rotation times the offsets from the eye (d2 the same for all four).
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn row(r: [f64; 3], d0: __m256d, d1: __m256d, d2: f64) -> __m256d {
        let set = _mm256_set1_pd;
        _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(set(r[0]), d0), _mm256_mul_pd(set(r[1]), d1)),
            _mm256_mul_pd(set(r[2]), set(d2)),
        )
    }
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
/// the point `before` to the point `after`). The square root of the sum is
/// a few units in the last place off `hypot` (a call a point: a fifth of the
/// search), which moves the sides by far less than 1e-9 px: only a side that
/// near a pixel's edge needs `hypot`.
fn change_at(image: &RgbImage, before: [f64; 2], p: [f64; 2], after: [f64; 2]) -> Option<f64> {
    let t = [after[0] - before[0], after[1] - before[1]];
    let quick = (t[0] * t[0] + t[1] * t[1]).sqrt();
    let at = sides(p, t, quick);
    if quick > 1e-100 && !at.iter().flatten().any(|&v| near_an_edge(v)) {
        change_between(image, at[0], at[1])
    } else {
        change_exact(image, p, t)
    }
}

/// `change_at` with the tangent `t`'s length by `hypot`.
fn change_exact(image: &RgbImage, p: [f64; 2], t: [f64; 2]) -> Option<f64> {
    let len = t[0].hypot(t[1]);
    if len <= 0.0 {
        return None;
    }
    let [a, b] = sides(p, t, len);
    change_between(image, a, b)
}

/// 1.5 px either side of `p` along the normal of the tangent `t`, of length `len`.
fn sides(p: [f64; 2], t: [f64; 2], len: f64) -> [[f64; 2]; 2] {
    let normal = [t[1] / len, -t[0] / len];
    [1.5, -1.5].map(|d| [p[0] + d * normal[0], p[1] + d * normal[1]])
}

/// Within 1e-9 of a whole number (or no number at all).
fn near_an_edge(v: f64) -> bool {
    let fraction = (v - v as i64 as f64).abs();
    !(1e-9..1.0 - 1e-9).contains(&fraction)
}

/// The colour's change between the pixels at `a` and `b`, when both are in the frame.
fn change_between(image: &RgbImage, a: [f64; 2], b: [f64; 2]) -> Option<f64> {
    let (width, height) = (image.width() as usize, image.height() as usize);
    let raw = image.as_raw();
    let at = |[x, y]: [f64; 2]| {
        (x >= 0.0 && y >= 0.0 && x < width as f64 && y < height as f64)
            .then(|| 3 * (y as usize * width + x as usize))
    };
    let (a, b) = (at(a)?, at(b)?);
    Some(pixels_change(raw, a, b))
}

/// The colour's change between the pixels at `a` and `b` (in `raw`), in
/// whole numbers: the sum over the channels.
fn pixels_change(raw: &[u8], a: usize, b: usize) -> f64 {
    (0..3)
        .map(|c| raw[a + c].abs_diff(raw[b + c]) as u32)
        .sum::<u32>() as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::render;
    use rand::{Rng, SeedableRng};

    #[test]
    fn the_quick_length_takes_the_pixels_hypot_takes() {
        let image = render::hard(1, render::Effects::random(1, &render::Effect::ALL)).image;
        let mut rng = rand::rngs::StdRng::seed_from_u64(38);
        for _ in 0..1_000_000 {
            let p = [rng.gen_range(-5.0..645.0), rng.gen_range(-5.0..485.0)];
            // Whole and half pixels too: where the sides' pixels change.
            let p = match rng.gen_range(0..3) {
                0 => p,
                1 => p.map(f64::round),
                _ => p.map(|v: f64| v.round() + 0.5),
            };
            let t = [rng.gen_range(-20.0..20.0), rng.gen_range(-20.0..20.0)];
            let t = if rng.gen_bool(0.2) {
                t.map(f64::round)
            } else {
                t
            };
            let before = [p[0] - t[0] / 2.0, p[1] - t[1] / 2.0];
            let after = [before[0] + t[0], before[1] + t[1]];
            let t = [after[0] - before[0], after[1] - before[1]];
            assert_eq!(
                change_at(&image, before, p, after),
                change_exact(&image, p, t),
                "{p:?} {t:?}"
            );
        }
    }

    /// The AVX2 score and the portable one give the same bits at `centre`.
    #[cfg(target_arch = "x86_64")]
    fn assert_the_same_bits(
        image: &RgbImage,
        view: &PlaneView,
        circle: &[[f64; 2]; POINTS],
        centre: [f64; 2],
        rng: &mut impl Rng,
    ) {
        let beat = if rng.gen_bool(0.3) {
            f64::MIN
        } else {
            rng.gen_range(0.0..100.0f64).round()
        };
        let wins_ties = rng.gen_bool(0.5);
        let bits = |s: Option<(f64, f64)>| s.map(|(a, b)| (a.to_bits(), b.to_bits()));
        let portable = score_portable(image, view, circle, centre, beat, wins_ties);
        // SAFETY: the caller found the CPU has AVX2.
        let avx2 = unsafe { avx2::score(image, view, circle, centre, beat, wins_ties) };
        assert_eq!(bits(avx2), bits(portable), "at {centre:?}");
    }

    #[test]
    fn the_avx2_score_is_the_portable_one_to_the_bit() {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            let mut rng = rand::rngs::StdRng::seed_from_u64(5);
            for seed in 1..=6 {
                let r = render::hard(seed, render::Effects::random(seed, &render::Effect::ALL));
                let camera = render::gen3().camera(&r.pose);
                let cup = &r.scene.cup;
                let view = PlaneView::new(&camera, cup.height);
                let circle = circle(cup.radius);
                for _ in 0..5000 {
                    let centre = [0, 1].map(|k| cup.base[k] + rng.gen_range(-0.05..0.05));
                    assert_the_same_bits(&r.image, &view, &circle, centre, &mut rng);
                }
            }
        }
    }

    #[test]
    fn the_avx2_score_is_the_portable_one_at_the_frame_s_edges() {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            let mut rng = rand::rngs::StdRng::seed_from_u64(6);
            let r = render::hard(1, render::Effects::random(1, &render::Effect::ALL));
            let camera = render::gen3().camera(&r.pose);
            let cup = &r.scene.cup;
            let view = PlaneView::new(&camera, cup.height);
            let circle = circle(cup.radius);
            let (width, height) = (r.image.width() as f64, r.image.height() as f64);
            for _ in 0..20_000 {
                // A rim point a few pixels about a corner or along a side,
                // the last pixel's corner most: it is read apart.
                let near = |end: f64, rng: &mut rand::rngs::StdRng| match rng.gen_range(0..4) {
                    0 => rng.gen_range(-4.0..4.0),
                    1 => rng.gen_range(0.0..end),
                    _ => end + rng.gen_range(-4.0..4.0),
                };
                let pixel = [near(width, &mut rng), near(height, &mut rng)];
                let Some(on_rim) = camera.back_project(pixel, cup.height) else {
                    continue;
                };
                let p = circle[rng.gen_range(0..POINTS)];
                let centre = [on_rim[0] - p[0], on_rim[1] - p[1]];
                assert_the_same_bits(&r.image, &view, &circle, centre, &mut rng);
            }
        }
    }
}
