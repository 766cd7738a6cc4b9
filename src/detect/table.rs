//! A model of the table, per frame (issue 38): the table is most of the
//! frame, so the mode of the frame's chromaticity is the table's, and its
//! spread the grain's. A pixel the model explains (of the table's
//! chromaticity, whatever its brightness: grain, shadows and vignetting
//! change how bright wood is, hardly its chromaticity) is not asked which
//! object it is. The light's colour is the mode of the chromaticity of the
//! bright pixels the table does not explain: the white cup's, the largest
//! thing of one colour on the table.

use image::RgbImage;

/// Chromaticity: (r, b) / (r + g + b), binned.
const BINS: usize = 128;

/// Pixels darker than this (r + g + b, of 765) have no chromaticity to speak
/// of: the table's, for want of a better account.
const DARK: u32 = 45;

/// The table's chromaticity and its spread, and its brightness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableModel {
    /// (r, b) / (r + g + b) at the mode.
    pub chroma: [f32; 2],
    /// Robust spread (1.4826 MAD) of each, over the pixels near the mode.
    pub spread: [f32; 2],
    /// The table's brightness (r + g + b): its median and 95th percentile.
    pub brightness: [f32; 2],
}

fn chroma_of(p: [u8; 3]) -> Option<([f32; 2], u32)> {
    let sum = p[0] as u32 + p[1] as u32 + p[2] as u32;
    (sum >= DARK).then(|| {
        let s = sum as f32;
        ([p[0] as f32 / s, p[2] as f32 / s], sum)
    })
}

fn bin(v: f32) -> usize {
    ((v * BINS as f32) as usize).min(BINS - 1)
}

/// The centre of the fullest cell of a 2-D histogram, smoothed over 3x3.
fn mode(histogram: &[u32]) -> Option<([f32; 2], u32)> {
    let mut best = (0, 0usize);
    for i in 1..BINS - 1 {
        for j in 1..BINS - 1 {
            let mut n = 0;
            for di in 0..3 {
                for dj in 0..3 {
                    n += histogram[(i + di - 1) * BINS + j + dj - 1];
                }
            }
            if n > best.0 {
                best = (n, i * BINS + j);
            }
        }
    }
    let (n, k) = best;
    (n > 0).then(|| {
        let centre = |i: usize| (i as f32 + 0.5) / BINS as f32;
        ([centre(k / BINS), centre(k % BINS)], n)
    })
}

/// Pixels sampled per row and column when the table is estimated.
const STRIDE: usize = 3;

impl TableModel {
    /// The table of `image`: the chromaticity mode of a sample of its pixels,
    /// its spread over the pixels within 0.05 of it, the brightness of those.
    pub fn estimate(image: &RgbImage) -> Option<TableModel> {
        let (w, h) = (image.width() as usize, image.height() as usize);
        let raw = image.as_raw();
        let sample = || {
            (0..h).step_by(STRIDE).flat_map(move |y| {
                (0..w)
                    .step_by(STRIDE)
                    .filter_map(move |x| chroma_of(pixel(raw, w, x, y)))
            })
        };
        let mut histogram = vec![0u32; BINS * BINS];
        for (c, _) in sample() {
            histogram[bin(c[0]) * BINS + bin(c[1])] += 1;
        }
        let (centre, _) = mode(&histogram)?;
        let near: Vec<([f32; 2], u32)> = sample()
            .filter(|(c, _)| (c[0] - centre[0]).abs() < 0.05 && (c[1] - centre[1]).abs() < 0.05)
            .collect();
        let median = |mut v: Vec<f32>| -> f32 {
            v.sort_by(f32::total_cmp);
            v.get(v.len() / 2).copied().unwrap_or(0.0)
        };
        let chroma = [0, 1].map(|k| median(near.iter().map(|(c, _)| c[k]).collect()));
        let spread = [0, 1]
            .map(|k| 1.4826 * median(near.iter().map(|(c, _)| (c[k] - chroma[k]).abs()).collect()));
        let mut sums: Vec<f32> = near.iter().map(|&(_, s)| s as f32).collect();
        sums.sort_by(f32::total_cmp);
        let at = |q: f64| sums.get(((sums.len() as f64 - 1.0) * q) as usize).copied();
        Some(TableModel {
            chroma,
            spread,
            brightness: [at(0.5)?, at(0.95)?],
        })
    }

    /// Whether the table explains a pixel: its chromaticity within the
    /// grain's spread (wider the darker the pixel: noise) and not far
    /// brighter than the table's brightest.
    pub fn explains(&self, p: [u8; 3]) -> bool {
        let Some((c, sum)) = chroma_of(p) else {
            return true;
        };
        if sum as f32 > BRIGHTER * self.brightness[1] {
            return false;
        }
        let noise = NOISE / sum as f32;
        let d =
            |k: usize| (c[k] - self.chroma[k]).abs() / (SPREADS * self.spread[k] + FLOOR + noise);
        d(0).hypot(d(1)) <= 1.0
    }

    /// The light's colour as gains per channel (brightness kept): the mode
    /// of the chromaticity of the bright pixels the table does not explain
    /// (the white cup's), when there are enough of them and it is nearly
    /// grey; none otherwise.
    pub fn white_point(&self, image: &RgbImage) -> Option<[f32; 3]> {
        let mut histogram = vec![0u32; BINS * BINS];
        for p in image.pixels() {
            let Some((c, sum)) = chroma_of(p.0) else {
                continue;
            };
            // Only colours a camera's white balance could make of white: not
            // a cube's top, however bright.
            let off = (c[0] - self.chroma[0]).hypot(c[1] - self.chroma[1]);
            if sum as f32 >= WHITE_BRIGHTNESS * self.brightness[0]
                && off >= WHITE_OFF_TABLE
                && gains_of(c).is_some()
                && !self.explains(p.0)
            {
                histogram[bin(c[0]) * BINS + bin(c[1])] += 1;
            }
        }
        let (c, n) = mode(&histogram)?;
        (n >= MIN_WHITE).then_some(gains_of(c)?)
    }
}

/// The gains that make a chromaticity grey, when a camera's white balance
/// could have made it of white (each gain within `MIN_GAIN` and its inverse).
fn gains_of(c: [f32; 2]) -> Option<[f32; 3]> {
    let white = [c[0], 1.0 - c[0] - c[1], c[1]];
    let gains = white.map(|w| 1.0 / (3.0 * w.max(1e-3)));
    gains
        .iter()
        .all(|g| (MIN_GAIN..=1.0 / MIN_GAIN).contains(g))
        .then_some(gains)
}

fn pixel(raw: &[u8], w: usize, x: usize, y: usize) -> [u8; 3] {
    let k = 3 * (y * w + x);
    [raw[k], raw[k + 1], raw[k + 2]]
}

/// A pixel is the table's within this many spreads of its chromaticity...
const SPREADS: f32 = 3.5;
/// ...plus this much (the spread of a plain table is next to none)...
const FLOOR: f32 = 0.012;
/// ...plus this over its brightness (sensor noise moves a dark pixel's
/// chromaticity more).
const NOISE: f32 = 3.0;
/// Brighter than this times the table's 95th percentile is not the table (a
/// top the sheen paled to the wood's chromaticity; 1.1-1.15 kept most
/// on both the hard and the field tuning set, 1.0 took the grain for cubes).
const BRIGHTER: f32 = 1.15;
/// The white is at least this far from the table's chromaticity (the
/// grain's darker bands lie just outside the table's spread).
const WHITE_OFF_TABLE: f32 = 0.03;
/// The white point needs this many pixels (of a sample) behind it...
const MIN_WHITE: u32 = 600;
/// ...and gains within this and its inverse (a cast stronger than any camera's is no white).
const MIN_GAIN: f32 = 0.65;
/// The white's pixels are at least this share of the table's median
/// brightness (a pale table can outshine the cup's shaded inside).
const WHITE_BRIGHTNESS: f32 = 0.6;
