//! Colours from the site (issue 24): the detector's colour ranges fitted to
//! one frame of the site's cubes, cup and table whose places are known (a
//! scene file: a rendered frame's, or one the operator measured or
//! confirmed). The white cup is the light's colour: the table's colour is
//! the frame's with that cast taken out, and the frame is balanced by it as
//! the detector will balance it; each cube's hue,
//! saturation and value ranges are its top's, widened by a margin and kept
//! apart from the table's and each other's; the cup's saturation is its
//! inside's, kept under the table's.

use super::camera::Camera;
use super::preset::{self, CubeClass, CupClass, DetectPreset, TableClass};
use super::{table_seen, white_balance};
use crate::geom::scene::{Colour, StackScene, COLOURS};
use crate::util::stats::percentile;
use image::RgbImage;

/// Why no colours were fitted.
#[derive(Debug, thiserror::Error)]
pub enum ColourFitError {
    #[error("the {object} covers {pixels} px of the frame, expected {expected} or more: is it in view, and the pose the frame's?")]
    TooFew {
        object: String,
        pixels: usize,
        expected: usize,
    },
    #[error("the fitted preset is not valid ({0}): a frame whose colours the detector cannot tell apart?")]
    Invalid(String),
}

/// An object's pixels counted only when at least this many.
const MIN_PIXELS: usize = 40;
/// A top's pixels lie this share of its edge inside it (blur and JPEG mix
/// the edge's pixels with the table's).
const INSET: f64 = 0.15;
/// The hue ranges reach this many degrees past the tops' hues seen...
const HUE_MARGIN: f32 = 8.0;
/// ...and the saturation and value ranges this far below them (a sheen
/// lowers saturation, a shade the value).
const SATURATION_MARGIN: f32 = 0.2;
const VALUE_SHARE: f32 = 0.4;
/// The table's pixels lie this far from any object (m).
const CLEAR: f64 = 0.02;

/// The preset `base` with its colours and sizes fitted to `image` of
/// `scene` taken by `camera`; `site` says where.
pub fn fit_colours(
    image: &RgbImage,
    camera: &Camera,
    scene: &StackScene,
    base: &DetectPreset,
    site: &str,
) -> Result<DetectPreset, ColourFitError> {
    // The cup is white: the light's colour. The table under white light is
    // the table seen with the cup's cast taken out.
    let (width, height) = image.dimensions();
    let inside: Vec<[u8; 3]> = (0..height)
        .flat_map(|y| (0..width).map(move |x| (x, y)))
        .filter(|&(x, y)| inside_rim(camera, [x as f64 + 0.5, y as f64 + 0.5], scene))
        .map(|(x, y)| image.get_pixel(x, y).0)
        .collect();
    enough_pixels("cup's inside".into(), inside.len())?;
    let light: [f32; 3] =
        std::array::from_fn(|c| quantile(inside.iter().map(|p| p[c] as f32).collect(), 0.5));
    let seen = table_seen(image);
    let grey = light.iter().sum::<f32>() / 3.0;
    let table = TableClass {
        colour: std::array::from_fn(|c| (seen[c] * grey / light[c].max(1.0)).clamp(1.0, 255.0)),
    };
    let gains = white_balance(seen, &table);
    let balanced = |x: u32, y: u32| -> [f32; 3] {
        let p = image.get_pixel(x, y).0;
        preset::hsv(std::array::from_fn(|c| {
            (p[c] as f32 * gains[c]).min(255.0) as u8
        }))
    };
    let Sorted { tops, cup, wood } = sort_pixels(image, camera, scene, balanced);
    for (k, colour) in COLOURS.iter().enumerate() {
        enough_pixels(format!("{} cube's top", colour.name()), tops[k].len())?;
    }
    enough_pixels("table".into(), wood.len())?;
    let table_saturation = quantile(wood.iter().map(|p| p[1]).collect(), 0.99);
    let table_hue = circular_mean(wood.iter().map(|p| p[0]));
    let mut hues: Vec<[f32; 2]> = tops.iter().map(|t| hue_range(t)).collect();
    keep_apart(&mut hues);
    let cube = |k: usize, colour: Colour| {
        let t = &tops[k];
        let low = quantile(t.iter().map(|p| p[1]).collect(), 0.05) - SATURATION_MARGIN;
        // A cube of the table's hue is told from it by saturation alone.
        let floor = if preset::in_hue(hues[k], table_hue) {
            table_saturation + 0.05
        } else {
            0.15
        };
        CubeClass {
            hue: hues[k],
            saturation: [round(low.max(floor).min(0.95)), 1.0],
            value: [
                round(VALUE_SHARE * quantile(t.iter().map(|p| p[2]).collect(), 0.05)),
                1.0,
            ],
            edge: scene.cube(colour).edge,
        }
    };
    let wood_low = quantile(wood.iter().map(|p| p[1]).collect(), 0.01);
    let cup_high = quantile(cup.iter().map(|p| p[1]).collect(), 0.98) + 0.08;
    let fitted = DetectPreset {
        site: site.to_string(),
        cubes: preset::Cubes {
            red: cube(0, Colour::Red),
            orange: cube(1, Colour::Orange),
            blue: cube(2, Colour::Blue),
        },
        cup: CupClass {
            hue: [0.0, 360.0],
            // The table stays out of the cup's colour.
            saturation: [0.0, round(cup_high.min(wood_low - 0.03).max(0.05))],
            value: [
                round(VALUE_SHARE * quantile(cup.iter().map(|p| p[2]).collect(), 0.02)),
                1.0,
            ],
            radius: scene.cup.radius,
            height: scene.cup.height,
        },
        table: TableClass {
            colour: table.colour.map(|c| (c * 10.0).round() / 10.0),
        },
        fit: base.fit,
    };
    DetectPreset::parse(&fitted.to_toml(), "the fitted preset").map_err(ColourFitError::Invalid)
}

/// An image's balanced colours (HSV) by what each pixel shows: a cube's top
/// (per colour of `COLOURS`), the cup's inside, or the table clear of everything.
struct Sorted {
    tops: Vec<Vec<[f32; 3]>>,
    cup: Vec<[f32; 3]>,
    wood: Vec<[f32; 3]>,
}

fn sort_pixels(
    image: &RgbImage,
    camera: &Camera,
    scene: &StackScene,
    balanced: impl Fn(u32, u32) -> [f32; 3],
) -> Sorted {
    let (width, height) = image.dimensions();
    let mut tops: Vec<Vec<[f32; 3]>> = vec![Vec::new(); COLOURS.len()];
    let (mut cup, mut wood) = (Vec::new(), Vec::new());
    for y in 0..height {
        for x in 0..width {
            let pixel = [x as f64 + 0.5, y as f64 + 0.5];
            if let Some(k) = COLOURS
                .iter()
                .position(|&c| on_top(camera, pixel, scene, c))
            {
                tops[k].push(balanced(x, y));
            } else if inside_rim(camera, pixel, scene) {
                cup.push(balanced(x, y));
            } else if clear_of_everything(camera, pixel, scene) {
                wood.push(balanced(x, y));
            }
        }
    }
    Sorted { tops, cup, wood }
}

fn enough_pixels(object: String, pixels: usize) -> Result<(), ColourFitError> {
    if pixels < MIN_PIXELS {
        return Err(ColourFitError::TooFew {
            object,
            pixels,
            expected: MIN_PIXELS,
        });
    }
    Ok(())
}

fn round(v: f32) -> f32 {
    (v * 100.0).round() / 100.0
}

/// The `q` quantile (0..1) of `values`; 0 for none.
fn quantile(mut values: Vec<f32>, q: f32) -> f32 {
    values.sort_by(f32::total_cmp);
    if values.is_empty() {
        0.0
    } else {
        percentile(&values, q)
    }
}

/// The mean of hues (degrees) on the circle, 0..360.
fn circular_mean(hues: impl Iterator<Item = f32>) -> f32 {
    let (s, c) = hues.fold((0.0f32, 0.0f32), |(s, c), h| {
        let (hs, hc) = h.to_radians().sin_cos();
        (s + hs, c + hc)
    });
    s.atan2(c).to_degrees().rem_euclid(360.0)
}

/// A top's hue range: its hues' spread about their circular mean (2nd to
/// 98th percentile) and a margin, wrapping through 0 as a range does.
fn hue_range(top: &[[f32; 3]]) -> [f32; 2] {
    let mean = circular_mean(top.iter().map(|p| p[0]));
    let offsets: Vec<f32> = top
        .iter()
        .map(|p| (p[0] - mean + 180.0).rem_euclid(360.0) - 180.0)
        .collect();
    let low = quantile(offsets.clone(), 0.02) - HUE_MARGIN;
    let high = quantile(offsets, 0.98) + HUE_MARGIN;
    [
        (mean + low).rem_euclid(360.0).round(),
        (mean + high).rem_euclid(360.0).round(),
    ]
}

/// Overlapping hue ranges meet half-way through their overlap.
fn keep_apart(hues: &mut [[f32; 2]]) {
    let width = |r: [f32; 2]| (r[1] - r[0]).rem_euclid(360.0);
    for a in 0..hues.len() {
        for b in 0..hues.len() {
            if a == b {
                continue;
            }
            // b starts inside a: a ends, and b starts, half-way.
            let start = (hues[b][0] - hues[a][0]).rem_euclid(360.0);
            if start < width(hues[a]) {
                let overlap = width(hues[a]) - start;
                let mid = (hues[b][0] + overlap / 2.0).rem_euclid(360.0);
                hues[a][1] = (mid - 1.0).rem_euclid(360.0).round();
                hues[b][0] = mid.round();
            }
        }
    }
}

/// Whether `pixel` sees the top of the cube of `colour`, away from its edges.
fn on_top(camera: &Camera, pixel: [f64; 2], scene: &StackScene, colour: Colour) -> bool {
    let cube = scene.cube(colour);
    let Some(p) = camera.back_project(pixel, cube.top[2]) else {
        return false;
    };
    let (s, c) = cube.yaw.sin_cos();
    let (dx, dy) = (p[0] - cube.top[0], p[1] - cube.top[1]);
    let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
    let half = cube.edge * (0.5 - INSET);
    u.abs() <= half && v.abs() <= half
}

/// Whether `pixel` sees into the cup, inside its rim.
fn inside_rim(camera: &Camera, pixel: [f64; 2], scene: &StackScene) -> bool {
    let cup = &scene.cup;
    camera
        .back_project(pixel, cup.height)
        .is_some_and(|p| (p[0] - cup.base[0]).hypot(p[1] - cup.base[1]) <= 0.8 * cup.radius)
}

/// Whether the ray of `pixel`, between the table and the tallest object's
/// height, passes `CLEAR` or more from every object.
fn clear_of_everything(camera: &Camera, pixel: [f64; 2], scene: &StackScene) -> bool {
    let top = scene
        .cubes
        .iter()
        .map(|c| c.top[2])
        .fold(scene.cup.height, f64::max);
    let (Some(low), Some(high)) = (
        camera.back_project(pixel, 0.0),
        camera.back_project(pixel, top),
    ) else {
        return false;
    };
    let objects = scene
        .cubes
        .iter()
        .map(|c| {
            (
                [c.top[0], c.top[1]],
                c.edge * std::f64::consts::FRAC_1_SQRT_2,
            )
        })
        .chain(std::iter::once((
            [scene.cup.base[0], scene.cup.base[1]],
            scene.cup.radius,
        )));
    objects
        .into_iter()
        .all(|(centre, reach)| segment_distance(centre, low, high) > reach + CLEAR)
}

/// The horizontal distance from `p` to the segment from `a` to `b`.
fn segment_distance(p: [f64; 2], a: [f64; 3], b: [f64; 3]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let length = dx * dx + dy * dy;
    let t = if length > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / length).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a[0] + t * dx - p[0]).hypot(a[1] + t * dy - p[1])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::{detect, render, Status};
    use crate::stack::proposal::Object;

    #[test]
    fn overlapping_hue_ranges_meet_half_way() {
        let mut hues = [[340.0, 20.0], [10.0, 50.0], [200.0, 250.0]];
        keep_apart(&mut hues);
        assert_eq!(hues, [[340.0, 14.0], [15.0, 50.0], [200.0, 250.0]]);
    }

    #[test]
    fn the_colour_fit_recovers_ranges_that_detect_the_render_that_made_them() {
        // A cool cast on light wood, which the shipped colours were not made for.
        for seed in [3, 11] {
            let effects = render::Effects {
                cast: 0.2,
                wood: 0.8,
                ..render::Effects::NONE
            };
            let r = render::hard(seed, effects);
            let camera = render::gen3().camera(&r.pose);
            let fitted = fit_colours(
                &r.image,
                &camera,
                &r.scene,
                &DetectPreset::default(),
                "a test render",
            )
            .unwrap();
            assert_eq!(fitted.site, "a test render");
            let found = detect(&r.image, &camera, &fitted, "fitted").unwrap();
            for f in &found.findings {
                assert_eq!(f.status, Status::Found, "seed {seed}: {}", f.describe());
            }
            let red = found.finding(Object::Cube(Colour::Red)).taken().unwrap();
            let truth = r.scene.cube(Colour::Red).top;
            assert!((red.position[0] - truth[0]).hypot(red.position[1] - truth[1]) < 0.002);
            // The cup told the cast: the white balance takes most of it out
            // (the cup is not quite white, its inside shaded by its wall).
            let g = white_balance(table_seen(&r.image), &fitted.table);
            let (red, blue) = (g[0] / g[1], g[2] / g[1]);
            assert!(
                (red * 0.8 - 1.0).abs() < 0.1 && (blue * 1.2 - 1.0).abs() < 0.1,
                "{g:?}"
            );
        }
    }

    #[test]
    fn a_scene_out_of_view_is_an_error_naming_the_object() {
        let r = render::random(3);
        let mut scene = r.scene.clone();
        let red = scene
            .cubes
            .iter_mut()
            .find(|c| c.colour == Colour::Red)
            .unwrap();
        red.top[0] += 2.0;
        let camera = render::gen3().camera(&r.pose);
        let e = fit_colours(&r.image, &camera, &scene, &DetectPreset::default(), "x")
            .unwrap_err()
            .to_string();
        assert!(e.contains("red cube's top") && e.contains("0 px"), "{e}");
    }
}
