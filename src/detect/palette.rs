//! The preset's colours as a test of eight pixels at a time (issue 38, item
//! 5): each (white-balanced) colour's HSV against the cubes' and the cup's
//! ranges, and whether it is the table's colour. `class_of` is the test's
//! definition; where the CPU has AVX2 the same operations run in the same
//! order on eight lanes, so the same classes to the bit, with no memory to
//! look in (a cache of the colours seen missed in L2 at every pixel, and a
//! camera's next frame brings new colours).

use super::preset::{self, DetectPreset};
use crate::geom::scene::COLOURS;

/// Bits 0-2 of an entry: the class (0 none, 1..=3 the cubes in `COLOURS`'
/// order, 4 the cup); bit 3: of the table's colour.
pub(super) const OF_TABLE: u8 = 8;

/// Pixels a test takes.
pub(super) const LANES: usize = 8;

/// Of the table's colour: within this many degrees of its hue and this much
/// of its saturation.
pub(super) const TABLE_HUE: f32 = 12.0;
pub(super) const TABLE_SATURATION: f32 = 0.15;

pub(super) struct Palette {
    /// Per class (the cubes in `COLOURS`' order, then the cup): its hue,
    /// saturation and value ranges.
    ranges: [[[f32; 2]; 3]; 4],
    /// The preset's table colour, as HSV.
    table: [f32; 3],
    avx2: bool,
}

impl Palette {
    pub(super) fn new(preset: &DetectPreset) -> Palette {
        let cube = |k: usize| {
            let c = preset.cubes.get(COLOURS[k]);
            [c.hue, c.saturation, c.value]
        };
        let cup = &preset.cup;
        Palette {
            ranges: [
                cube(0),
                cube(1),
                cube(2),
                [cup.hue, cup.saturation, cup.value],
            ],
            table: preset::hsv(preset.table.colour.map(|c| c as u8)),
            #[cfg(target_arch = "x86_64")]
            avx2: std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(not(target_arch = "x86_64"))]
            avx2: false,
        }
    }

    /// The entries of eight colours.
    pub(super) fn entries(&self, rgb: &[[u8; 3]; LANES]) -> [u8; LANES] {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: the CPU has AVX2.
            return unsafe { avx2::entries(self, rgb) };
        }
        rgb.map(|c| self.entry(c))
    }

    /// One colour's entry: `class_of` with the palette's table colour.
    fn entry(&self, rgb: [u8; 3]) -> u8 {
        let hsv = preset::hsv(rgb);
        let class = (0..4)
            .position(|k| {
                let [h, s, v] = self.ranges[k];
                preset::contains(h, s, v, hsv)
            })
            .map_or(0, |k| k as u8 + 1);
        let of_table = preset::near_in_colour(hsv, self.table, TABLE_HUE, TABLE_SATURATION);
        class | if of_table { OF_TABLE } else { 0 }
    }
}

/// The entry of one (white-balanced) colour, as the preset defines it.
#[cfg(test)]
fn class_of(rgb: [u8; 3], preset: &DetectPreset) -> u8 {
    let table = preset::hsv(preset.table.colour.map(|c| c as u8));
    let hsv = preset::hsv(rgb);
    let class = COLOURS
        .iter()
        .position(|&c| preset.cubes.get(c).contains(hsv))
        .map(|k| k as u8 + 1)
        .or_else(|| preset.cup.contains(hsv).then_some(4))
        .unwrap_or(0);
    let of_table = preset::near_in_colour(hsv, table, TABLE_HUE, TABLE_SATURATION);
    class | if of_table { OF_TABLE } else { 0 }
}

/// `Palette::entry` eight lanes at a time: `preset::hsv`, `preset::contains`
/// and `preset::near_in_colour` with their branches as blends. Their
/// `rem_euclid`s take numbers under one turn, where the remainder is the
/// number itself (or one turn less, at exactly one turn).
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::*;
    use std::arch::x86_64::*;

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn entries(palette: &Palette, rgb: &[[u8; 3]; LANES]) -> [u8; LANES] {
        let set = _mm256_set1_ps;
        let channel = |c: usize| -> [f32; LANES] { std::array::from_fn(|l| rgb[l][c] as f32) };
        let [r, g, b] = [channel(0), channel(1), channel(2)];
        let r = _mm256_div_ps(_mm256_loadu_ps(r.as_ptr()), set(255.0));
        let g = _mm256_div_ps(_mm256_loadu_ps(g.as_ptr()), set(255.0));
        let b = _mm256_div_ps(_mm256_loadu_ps(b.as_ptr()), set(255.0));
        // The colours are never negative: max and min as f32's.
        let max = _mm256_max_ps(_mm256_max_ps(r, g), b);
        let min = _mm256_min_ps(_mm256_min_ps(r, g), b);
        let delta = _mm256_sub_ps(max, min);
        let saturation = _mm256_blendv_ps(
            _mm256_div_ps(delta, max),
            _mm256_setzero_ps(),
            _mm256_cmp_ps::<_CMP_LE_OQ>(max, _mm256_setzero_ps()),
        );
        let hue = hue(r, g, b, max, delta);
        let mut class = _mm256_setzero_ps();
        for k in (0..4).rev() {
            let inside = contains(palette.ranges[k], hue, saturation, max);
            class = _mm256_blendv_ps(class, set((k + 1) as f32), inside);
        }
        let of_table = near_table(palette.table, hue, saturation);
        let entry = _mm256_add_ps(class, _mm256_and_ps(of_table, set(OF_TABLE as f32)));
        let mut out = [0i32; LANES];
        _mm256_storeu_si256(out.as_mut_ptr().cast(), _mm256_cvttps_epi32(entry));
        out.map(|e| e as u8)
    }

    /// `preset::hue_of`.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn hue(r: __m256, g: __m256, b: __m256, max: __m256, delta: __m256) -> __m256 {
        let set = _mm256_set1_ps;
        let of_red = _mm256_div_ps(_mm256_sub_ps(g, b), delta);
        let below = _mm256_cmp_ps::<_CMP_LT_OQ>(of_red, _mm256_setzero_ps());
        let of_red = _mm256_blendv_ps(of_red, _mm256_add_ps(of_red, set(6.0)), below);
        let of_red = _mm256_mul_ps(set(60.0), of_red);
        let of_green = _mm256_add_ps(_mm256_div_ps(_mm256_sub_ps(b, r), delta), set(2.0));
        let of_green = _mm256_mul_ps(set(60.0), of_green);
        let of_blue = _mm256_add_ps(_mm256_div_ps(_mm256_sub_ps(r, g), delta), set(4.0));
        let of_blue = _mm256_mul_ps(set(60.0), of_blue);
        let hue = _mm256_blendv_ps(of_blue, of_green, _mm256_cmp_ps::<_CMP_EQ_OQ>(max, g));
        let hue = _mm256_blendv_ps(hue, of_red, _mm256_cmp_ps::<_CMP_EQ_OQ>(max, r));
        let grey = _mm256_cmp_ps::<_CMP_LE_OQ>(delta, _mm256_setzero_ps());
        _mm256_blendv_ps(hue, _mm256_setzero_ps(), grey)
    }

    /// `preset::contains`: all lanes' bits where a colour is in the ranges.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn contains(ranges: [[f32; 2]; 3], h: __m256, s: __m256, v: __m256) -> __m256 {
        let set = _mm256_set1_ps;
        let [hue, saturation, value] = ranges;
        let from = _mm256_cmp_ps::<_CMP_GE_OQ>(h, set(hue[0]));
        let to = _mm256_cmp_ps::<_CMP_LE_OQ>(h, set(hue[1]));
        // A range whose first hue is the larger wraps through 0.
        let in_hue = if hue[0] <= hue[1] {
            _mm256_and_ps(from, to)
        } else {
            _mm256_or_ps(from, to)
        };
        _mm256_and_ps(
            in_hue,
            _mm256_and_ps(within(s, saturation), within(v, value)),
        )
    }

    /// Lanes of `x` within `range` (ends included). A function, not a
    /// closure: a closure over vectors left out of line is slow.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn within(x: __m256, range: [f32; 2]) -> __m256 {
        _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_LE_OQ>(_mm256_set1_ps(range[0]), x),
            _mm256_cmp_ps::<_CMP_LE_OQ>(x, _mm256_set1_ps(range[1])),
        )
    }

    /// `preset::near_in_colour(hsv, table, TABLE_HUE, TABLE_SATURATION)`.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn near_table(table: [f32; 3], h: __m256, s: __m256) -> __m256 {
        let set = _mm256_set1_ps;
        let turn = _mm256_sub_ps(h, set(table[0]));
        let whole = _mm256_cmp_ps::<_CMP_GE_OQ>(turn, set(360.0));
        let turn = _mm256_blendv_ps(turn, _mm256_sub_ps(turn, set(360.0)), whole);
        let below = _mm256_cmp_ps::<_CMP_LT_OQ>(turn, _mm256_setzero_ps());
        let turn = _mm256_blendv_ps(turn, _mm256_add_ps(turn, set(360.0)), below);
        let apart = _mm256_min_ps(turn, _mm256_sub_ps(set(360.0), turn));
        let off = _mm256_andnot_ps(set(-0.0), _mm256_sub_ps(s, set(table[1])));
        _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_LE_OQ>(apart, set(TABLE_HUE)),
            _mm256_cmp_ps::<_CMP_LE_OQ>(off, set(TABLE_SATURATION)),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_colour_has_the_entry_the_preset_gives_it() {
        let preset = DetectPreset::default();
        let palette = Palette::new(&preset);
        let colour = |k: u32| [(k >> 16) as u8, (k >> 8) as u8, k as u8];
        for first in (0..1u32 << 24).step_by(LANES) {
            let rgb: [[u8; 3]; LANES] = std::array::from_fn(|l| colour(first + l as u32));
            let entries = palette.entries(&rgb);
            for (l, &c) in rgb.iter().enumerate() {
                let truth = class_of(c, &preset);
                assert_eq!(entries[l], truth, "{c:?}");
                assert_eq!(palette.entry(c), truth, "{c:?}");
            }
        }
    }
}
