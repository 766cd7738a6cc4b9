//! The detector's thresholds: HSV ranges per object (of a frame whose white
//! balance is taken out), the table's colour, the objects' sizes and the
//! fit's settings, from a TOML preset (presets/detect.toml is the default,
//! embedded; `detect colours` fits one on site).

use crate::geom::scene::Colour;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const DEFAULT: &str = include_str!("../../presets/detect.toml");

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectPreset {
    /// Where the colours were fitted, in words.
    #[serde(default)]
    pub site: String,
    pub cubes: Cubes,
    pub cup: CupClass,
    #[serde(default)]
    pub table: TableClass,
    pub fit: Fit,
}

/// The table's colour under neutral light: a frame's white balance is what
/// turns it into the table's colour seen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableClass {
    /// RGB, 0 to 255 (only its proportions count).
    pub colour: [f32; 3],
}

impl Default for TableClass {
    /// The renderer's wood.
    fn default() -> TableClass {
        TableClass {
            colour: [107.1, 81.6, 61.2],
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cubes {
    pub red: CubeClass,
    pub orange: CubeClass,
    pub blue: CubeClass,
}

/// A range of colours in HSV: hue in degrees (wrapping through 0 when
/// `hue[0] > hue[1]`), saturation and value in 0..1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CubeClass {
    pub hue: [f32; 2],
    pub saturation: [f32; 2],
    pub value: [f32; 2],
    /// Edge length (m): the top face lies this high above the table.
    pub edge: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CupClass {
    pub hue: [f32; 2],
    pub saturation: [f32; 2],
    pub value: [f32; 2],
    pub radius: f64,
    pub height: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fit {
    pub min_pixels: usize,
    pub doubtful_below: f64,
}

/// Whether an HSV colour lies in the ranges.
pub fn contains(hue: [f32; 2], saturation: [f32; 2], value: [f32; 2], hsv: [f32; 3]) -> bool {
    let [h, s, v] = hsv;
    in_hue(hue, h)
        && (saturation[0]..=saturation[1]).contains(&s)
        && (value[0]..=value[1]).contains(&v)
}

/// Whether a hue (degrees) lies in a range, which wraps through 0 when
/// `range[0] > range[1]`.
pub fn in_hue(range: [f32; 2], h: f32) -> bool {
    if range[0] <= range[1] {
        (range[0]..=range[1]).contains(&h)
    } else {
        h >= range[0] || h <= range[1]
    }
}

/// Whether two HSV colours lie within `hue` degrees and `saturation` of each other.
pub fn near_in_colour(a: [f32; 3], b: [f32; 3], hue: f32, saturation: f32) -> bool {
    let turn = (a[0] - b[0]).rem_euclid(360.0);
    turn.min(360.0 - turn) <= hue && (a[1] - b[1]).abs() <= saturation
}

/// RGB (0..255) to HSV: hue in degrees 0..360, saturation and value 0..1.
pub fn hsv(rgb: [u8; 3]) -> [f32; 3] {
    let rgb = rgb.map(|c| c as f32 / 255.0);
    let max = rgb.iter().copied().fold(0.0, f32::max);
    let min = rgb.iter().copied().fold(f32::MAX, f32::min);
    let saturation = if max <= 0.0 { 0.0 } else { (max - min) / max };
    [hue_of(rgb), saturation, max]
}

/// The hue (degrees 0..360) of an RGB colour of any scale: the same with
/// white added to every channel.
pub fn hue_of([r, g, b]: [f32; 3]) -> f32 {
    let max = r.max(g).max(b);
    let delta = max - r.min(g).min(b);
    if delta <= 0.0 {
        0.0
    } else if max == r {
        60.0 * ((g - b) / delta).rem_euclid(6.0)
    } else if max == g {
        60.0 * ((b - r) / delta + 2.0)
    } else {
        60.0 * ((r - g) / delta + 4.0)
    }
}

impl CubeClass {
    pub fn contains(&self, hsv: [f32; 3]) -> bool {
        contains(self.hue, self.saturation, self.value, hsv)
    }
}

impl CupClass {
    pub fn contains(&self, hsv: [f32; 3]) -> bool {
        contains(self.hue, self.saturation, self.value, hsv)
    }
}

impl Cubes {
    pub fn get(&self, colour: Colour) -> &CubeClass {
        match colour {
            Colour::Red => &self.red,
            Colour::Orange => &self.orange,
            Colour::Blue => &self.blue,
        }
    }
}

impl Default for DetectPreset {
    fn default() -> DetectPreset {
        DetectPreset::parse(DEFAULT, "presets/detect.toml").expect("the shipped preset is valid")
    }
}

impl DetectPreset {
    /// The preset as a TOML file `parse` reads back, saying where it was fitted.
    pub fn to_toml(&self) -> String {
        let range = |r: [f32; 2]| format!("[{:?}, {:?}]", r[0], r[1]);
        let mut text = String::from(
            "# The classical detector's thresholds (ibcdmp detect, docs/detect.md), fitted by\n\
             # `ibcdmp detect colours`: HSV of the frame with its white balance taken out.\n\n",
        );
        text += &format!("site = {}\n", toml::Value::String(self.site.clone()));
        for colour in crate::geom::scene::COLOURS {
            let c = self.cubes.get(colour);
            text += &format!(
                "\n[cubes.{}]\nhue = {}\nsaturation = {}\nvalue = {}\nedge = {:?}\n",
                colour.name(),
                range(c.hue),
                range(c.saturation),
                range(c.value),
                c.edge
            );
        }
        let cup = &self.cup;
        text += &format!(
            "\n[cup]\nhue = {}\nsaturation = {}\nvalue = {}\nradius = {:?}\nheight = {:?}\n",
            range(cup.hue),
            range(cup.saturation),
            range(cup.value),
            cup.radius,
            cup.height
        );
        let [r, g, b] = self.table.colour;
        text += &format!("\n[table]\ncolour = [{r:?}, {g:?}, {b:?}]\n");
        text += &format!(
            "\n[fit]\nmin_pixels = {}\ndoubtful_below = {:?}\n",
            self.fit.min_pixels, self.fit.doubtful_below
        );
        text
    }

    pub fn load(path: &Path) -> Result<DetectPreset, String> {
        let shown = path.display().to_string();
        let text =
            crate::util::fsutil::read_text_capped(path, crate::util::fsutil::MAX_PRESET_BYTES)
                .map_err(|e| format!("detector preset {shown}: {e}"))?;
        DetectPreset::parse(&text, &shown)
    }

    pub fn parse(text: &str, shown: &str) -> Result<DetectPreset, String> {
        let p: DetectPreset = toml::from_str(text).map_err(|e| {
            format!(
                "detector preset {shown}: {}",
                crate::util::excerpt::toml_message(&e, text)
            )
        })?;
        let fail = |key: String, value: String, expected: &str| {
            Err(format!(
                "detector preset {shown}: `{key}` = {value}, expected {expected}"
            ))
        };
        let ranges = [
            (
                "cubes.red",
                p.cubes.red.hue,
                p.cubes.red.saturation,
                p.cubes.red.value,
            ),
            (
                "cubes.orange",
                p.cubes.orange.hue,
                p.cubes.orange.saturation,
                p.cubes.orange.value,
            ),
            (
                "cubes.blue",
                p.cubes.blue.hue,
                p.cubes.blue.saturation,
                p.cubes.blue.value,
            ),
            ("cup", p.cup.hue, p.cup.saturation, p.cup.value),
        ];
        for (name, hue, saturation, value) in ranges {
            if !hue.iter().all(|h| (0.0..=360.0).contains(h)) {
                return fail(
                    format!("{name}.hue"),
                    format!("{hue:?}"),
                    "degrees 0 to 360",
                );
            }
            for (key, r) in [("saturation", saturation), ("value", value)] {
                if !(r.iter().all(|v| (0.0..=1.0).contains(v)) && r[0] <= r[1]) {
                    return fail(
                        format!("{name}.{key}"),
                        format!("{r:?}"),
                        "[low, high] within 0 to 1",
                    );
                }
            }
        }
        for colour in crate::geom::scene::COLOURS {
            let edge = p.cubes.get(colour).edge;
            if !(0.02..=0.1).contains(&edge) {
                return fail(
                    format!("cubes.{}.edge", colour.name()),
                    edge.to_string(),
                    "0.02 to 0.1 m",
                );
            }
        }
        let c = p.table.colour;
        if !(c.iter().all(|v| (1.0..=255.0).contains(v))) {
            return fail(
                "table.colour".into(),
                format!("{c:?}"),
                "[r, g, b], each 1 to 255",
            );
        }
        if !(0.01..=0.2).contains(&p.cup.radius) || !(0.02..=0.3).contains(&p.cup.height) {
            return fail(
                "cup".into(),
                format!("radius {} height {}", p.cup.radius, p.cup.height),
                "radius 0.01-0.2 m, height 0.02-0.3 m",
            );
        }
        if !(1..=1_000_000).contains(&p.fit.min_pixels) {
            return fail(
                "fit.min_pixels".into(),
                p.fit.min_pixels.to_string(),
                "1 to 1000000",
            );
        }
        if !(0.0..=1.0).contains(&p.fit.doubtful_below) {
            return fail(
                "fit.doubtful_below".into(),
                p.fit.doubtful_below.to_string(),
                "0 to 1",
            );
        }
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hsv_of_primaries_and_greys() {
        assert_eq!(hsv([255, 0, 0]), [0.0, 1.0, 1.0]);
        assert_eq!(hsv([0, 255, 0]), [120.0, 1.0, 1.0]);
        assert_eq!(hsv([0, 0, 255]), [240.0, 1.0, 1.0]);
        assert_eq!(hsv([255, 0, 255]), [300.0, 1.0, 1.0]);
        assert_eq!(hsv([0, 0, 0]), [0.0, 0.0, 0.0]);
        assert_eq!(hsv([128, 128, 128])[1], 0.0);
    }

    #[test]
    fn the_shipped_preset_separates_the_paper_colours() {
        let p = DetectPreset::default();
        let red = hsv([200, 30, 30]);
        let dark_red = hsv([120, 10, 20]);
        let orange = hsv([240, 120, 20]);
        let blue = hsv([30, 70, 200]);
        let white = hsv([235, 235, 228]);
        assert!(p.cubes.red.contains(red) && p.cubes.red.contains(dark_red));
        assert!(!p.cubes.orange.contains(red) && !p.cubes.blue.contains(red));
        assert!(p.cubes.orange.contains(orange) && !p.cubes.red.contains(orange));
        assert!(p.cubes.blue.contains(blue));
        assert!(p.cup.contains(white) && !p.cup.contains(red));
    }

    #[test]
    fn a_preset_written_reads_back_the_same() {
        let p = DetectPreset::default();
        assert_eq!(DetectPreset::parse(&p.to_toml(), "written").unwrap(), p);
    }

    #[test]
    fn bad_presets_name_the_key() {
        let bad = DEFAULT.replace("doubtful_below = 0.6", "doubtful_below = 2.0");
        let e = DetectPreset::parse(&bad, "d.toml").unwrap_err();
        assert!(
            e.contains("d.toml") && e.contains("fit.doubtful_below"),
            "{e}"
        );
        let bad = DEFAULT.replace("saturation = [0.45, 1.0]", "saturation = [0.9, 0.1]");
        assert!(DetectPreset::parse(&bad, "d.toml")
            .unwrap_err()
            .contains("saturation"));
        let e = DetectPreset::parse("[cup]\n", "d.toml").unwrap_err();
        assert!(e.contains("d.toml"), "{e}");
    }
}
