//! Test images the project makes itself: a known scene (the cubes with their
//! sizes and colours, the cup, the table) ray-cast through the camera model
//! under a directional light, with colour variation, blur and sensor noise,
//! all drawn from a seed. On top, what a real wrist camera adds (issue 24),
//! each effect a switch with its strength: a glossy sheen on the cubes, a
//! white-balance cast, a lighter grained wood, defocus, JPEG, more noise,
//! vignetting, a tilted view. The detector is measured on these
//! (`ibcdmp detect measure`).

use super::camera::{Calibration, Camera, GEN3_640X480};
use crate::geom::scene::SCAN_POSE;
use crate::geom::scene::{Colour, Cube, Cup, StackScene};
use crate::geom::Pose;
use image::{Rgb, RgbImage};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// What is on the table: any cubes (two of a colour, or none) and at most one cup.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Objects {
    pub cubes: Vec<Cube>,
    pub cup: Option<Cup>,
}

impl From<&StackScene> for Objects {
    fn from(scene: &StackScene) -> Objects {
        Objects {
            cubes: scene.cubes.clone(),
            cup: Some(scene.cup),
        }
    }
}

/// The light, the colours and the sensor of one render.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Look {
    /// Unit vector towards the light.
    pub light: [f64; 3],
    /// Share of light that comes from everywhere (the rest from `light`).
    pub ambient: f64,
    /// Exposure.
    pub gain: f64,
    /// Per-channel white balance.
    pub balance: [f64; 3],
    /// Per-object albedo scale per channel: red, orange, blue cubes, cup, table.
    pub tint: [[f64; 3]; 5],
    /// Gaussian blur (px) and noise (of 255).
    pub blur: f32,
    pub noise: f64,
    pub noise_seed: u64,
    /// A real camera's effects; none in the plain and the seeds' looks.
    #[serde(default)]
    pub effects: Effects,
}

impl Look {
    /// Even light from straight above, true colours, sharp and clean.
    pub const PLAIN: Look = Look {
        light: [0.0, 0.0, 1.0],
        ambient: 0.35,
        gain: 1.0,
        balance: [1.0; 3],
        tint: [[1.0; 3]; 5],
        blur: 0.0,
        noise: 0.0,
        noise_seed: 0,
        effects: Effects::NONE,
    };

    /// Light up to 30 degrees off vertical, exposure 0.85-1.15, white balance
    /// and each object's colour within 4 %, blur 0.4-1.2 px, noise 1-4 of 255.
    pub fn random(rng: &mut impl Rng) -> Look {
        let tilt = rng.gen_range(0.0f64..30.0).to_radians();
        let azimuth = rng.gen_range(0.0..std::f64::consts::TAU);
        let mut channel = |spread: f64| -> [f64; 3] {
            std::array::from_fn(|_| rng.gen_range(1.0 - spread..1.0 + spread))
        };
        let balance = channel(0.04);
        let tint = std::array::from_fn(|_| channel(0.04));
        Look {
            light: [
                tilt.sin() * azimuth.cos(),
                tilt.sin() * azimuth.sin(),
                tilt.cos(),
            ],
            ambient: rng.gen_range(0.25..0.45),
            gain: rng.gen_range(0.85..1.15),
            balance,
            tint,
            blur: rng.gen_range(0.4..1.2),
            noise: rng.gen_range(1.0..4.0),
            noise_seed: rng.gen(),
            effects: Effects::NONE,
        }
    }
}

/// One of a real camera's effects (issue 24).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Effect {
    Sheen,
    Cast,
    Wood,
    Defocus,
    Jpeg,
    Noise,
    Vignetting,
    Tilt,
}

impl Effect {
    pub const ALL: [Effect; 8] = [
        Effect::Sheen,
        Effect::Cast,
        Effect::Wood,
        Effect::Defocus,
        Effect::Jpeg,
        Effect::Noise,
        Effect::Vignetting,
        Effect::Tilt,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Effect::Sheen => "sheen",
            Effect::Cast => "cast",
            Effect::Wood => "wood",
            Effect::Defocus => "defocus",
            Effect::Jpeg => "jpeg",
            Effect::Noise => "noise",
            Effect::Vignetting => "vignetting",
            Effect::Tilt => "tilt",
        }
    }

    /// `all`, or effects' names separated by commas.
    pub fn parse_list(text: &str) -> Result<Vec<Effect>, String> {
        if text.trim() == "all" {
            return Ok(Effect::ALL.to_vec());
        }
        text.split(',')
            .map(|name| {
                Effect::ALL
                    .into_iter()
                    .find(|e| e.name() == name.trim())
                    .ok_or_else(|| {
                        let names: Vec<&str> = Effect::ALL.iter().map(|e| e.name()).collect();
                        format!(
                            "`{}`: expected `all` or some of {}, separated by commas",
                            name.trim(),
                            names.join(", ")
                        )
                    })
            })
            .collect()
    }
}

/// What a wrist camera sees that the plain renders lack, each off at 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Effects {
    /// A glossy highlight on the cubes: the white added at its peak (of the
    /// exposure's full scale; 0..1).
    pub sheen: f64,
    /// Unit vector towards the overhead lamp the sheen reflects.
    pub sheen_lamp: [f64; 3],
    /// The lamp's angular radius as the cubes reflect it (degrees): a few
    /// degrees cover part of a top.
    pub sheen_width_deg: f64,
    /// A white-balance cast: red's gain 1 - cast, blue's 1 + cast (cool when
    /// positive, warm when negative; -0.5..0.5).
    pub cast: f64,
    /// Lighter wood with a deeper grain: 0 the plain table, 1 half again as
    /// light with grain 3.5 times as deep.
    pub wood: f64,
    /// A Gaussian defocus (px), on top of the look's blur.
    pub defocus: f32,
    /// JPEG quality 1..100 the frame goes through; 0 for none.
    pub jpeg: u8,
    /// Sensor noise (of 255), on top of the look's.
    pub noise: f64,
    /// The share of light the frame's corners lose (0..1).
    pub vignetting: f64,
    /// The camera tilted this much more (degrees), towards `tilt_azimuth_deg`.
    pub tilt_deg: f64,
    pub tilt_azimuth_deg: f64,
}

impl Default for Effects {
    fn default() -> Effects {
        Effects::NONE
    }
}

impl Effects {
    pub const NONE: Effects = Effects {
        sheen: 0.0,
        sheen_lamp: [0.0, 0.0, 1.0],
        sheen_width_deg: 3.0,
        cast: 0.0,
        wood: 0.0,
        defocus: 0.0,
        jpeg: 0,
        noise: 0.0,
        vignetting: 0.0,
        tilt_deg: 0.0,
        tilt_azimuth_deg: 0.0,
    };

    /// The hard test set's effects for `seed`: each of `on` at a random
    /// strength (sheen 0.15-0.6 from a lamp within 15 degrees of vertical, 1.5-5
    /// degrees wide; cast up to 0.25 either way; wood 0.3-1; defocus 0.5-2 px;
    /// JPEG quality 50-90; noise 2-8; vignetting 0.1-0.4; tilt 2-6 degrees).
    /// Every strength is drawn whichever are on, so an effect has the same
    /// strength alone as with the others.
    pub fn random(seed: u64, on: &[Effect]) -> Effects {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x0eff_ec75);
        let lamp_tilt = rng.gen_range(0.0f64..15.0).to_radians();
        let lamp_azimuth = rng.gen_range(0.0..std::f64::consts::TAU);
        let all = Effects {
            sheen: rng.gen_range(0.15..0.6),
            sheen_lamp: [
                lamp_tilt.sin() * lamp_azimuth.cos(),
                lamp_tilt.sin() * lamp_azimuth.sin(),
                lamp_tilt.cos(),
            ],
            sheen_width_deg: rng.gen_range(1.5..5.0),
            cast: rng.gen_range(-0.25..0.25),
            wood: rng.gen_range(0.3..1.0),
            defocus: rng.gen_range(0.5..2.0),
            jpeg: rng.gen_range(50..=90),
            noise: rng.gen_range(2.0..8.0),
            vignetting: rng.gen_range(0.1..0.4),
            tilt_deg: rng.gen_range(2.0..6.0),
            tilt_azimuth_deg: rng.gen_range(0.0..360.0),
        };
        let mut effects = Effects::NONE;
        for effect in on {
            effects.take(*effect, &all);
        }
        effects
    }

    /// `effect` as `from` has it.
    fn take(&mut self, effect: Effect, from: &Effects) {
        match effect {
            Effect::Sheen => {
                self.sheen = from.sheen;
                self.sheen_lamp = from.sheen_lamp;
                self.sheen_width_deg = from.sheen_width_deg;
            }
            Effect::Cast => self.cast = from.cast,
            Effect::Wood => self.wood = from.wood,
            Effect::Defocus => self.defocus = from.defocus,
            Effect::Jpeg => self.jpeg = from.jpeg,
            Effect::Noise => self.noise = from.noise,
            Effect::Vignetting => self.vignetting = from.vignetting,
            Effect::Tilt => {
                self.tilt_deg = from.tilt_deg;
                self.tilt_azimuth_deg = from.tilt_azimuth_deg;
            }
        }
    }

    /// An error naming the strength out of its range.
    pub fn check(&self) -> Result<(), String> {
        let ranges: [(&str, f64, f64, f64); 7] = [
            ("sheen", self.sheen, 0.0, 1.0),
            ("cast", self.cast, -0.5, 0.5),
            ("wood", self.wood, 0.0, 1.0),
            ("defocus", self.defocus as f64, 0.0, 10.0),
            ("noise", self.noise, 0.0, 50.0),
            ("vignetting", self.vignetting, 0.0, 1.0),
            ("tilt", self.tilt_deg, 0.0, 20.0),
        ];
        for (name, value, lo, hi) in ranges {
            if !(lo..=hi).contains(&value) {
                return Err(format!("{name} {value}: expected {lo} to {hi}"));
            }
        }
        if self.jpeg > 100 {
            return Err(format!(
                "jpeg {}: expected a quality of 1 to 100, or 0 for none",
                self.jpeg
            ));
        }
        Ok(())
    }

    /// The pose tilted by `tilt_deg` towards `tilt_azimuth_deg`.
    fn tilted(&self, pose: Pose) -> Pose {
        let (s, c) = self.tilt_azimuth_deg.to_radians().sin_cos();
        let r = pose.rotation;
        Pose {
            rotation: [r[0] + self.tilt_deg * c, r[1] + self.tilt_deg * s, r[2]],
            ..pose
        }
    }
}

/// Albedos (linear 0..1) of the paper's objects.
pub(super) fn albedo(colour: Colour) -> [f64; 3] {
    match colour {
        Colour::Red => [0.78, 0.1, 0.1],
        Colour::Orange => [0.95, 0.45, 0.06],
        Colour::Blue => [0.1, 0.28, 0.78],
    }
}
const CUP: [f64; 3] = [0.92, 0.92, 0.9];
/// Wood: orange in hue but half as saturated as the orange cube.
const TABLE: [f64; 3] = [0.42, 0.32, 0.24];

/// One test image and what it shows.
#[derive(Debug, Clone)]
pub struct Render {
    pub scene: StackScene,
    pub pose: Pose,
    pub look: Look,
    pub image: RgbImage,
}

/// Render `seed`: a generated scene (no position noise), the scan pose moved by
/// up to 2 cm across and 3 cm in height and tilted by up to 1.5 degrees
/// (turned by up to 5 about the vertical), and a random look; the Gen3's
/// 640x480 camera.
pub fn random(seed: u64) -> Render {
    random_at(
        seed,
        StackScene::generate(seed, 0.0),
        None,
        &gen3(),
        Effects::NONE,
    )
}

/// `random(seed)` with `effects` (a tilt turns the seed's pose further).
pub fn hard(seed: u64, effects: Effects) -> Render {
    random_at(
        seed,
        StackScene::generate(seed, 0.0),
        None,
        &gen3(),
        effects,
    )
}

/// `scene` with `random(seed)`'s look and `effects`, the tool at `pose`
/// (the seed's when none; tilted by the effects' tilt) and the camera
/// `calibration`'s (its hand-eye offset too).
pub fn random_at(
    seed: u64,
    scene: StackScene,
    pose: Option<Pose>,
    calibration: &Calibration,
    effects: Effects,
) -> Render {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_cafe);
    let t = SCAN_POSE.translation;
    let r = SCAN_POSE.rotation;
    let seeds_pose = Pose {
        translation: [
            t[0] + rng.gen_range(-0.02..0.02),
            t[1] + rng.gen_range(-0.02..0.02),
            t[2] + rng.gen_range(-0.03..0.03),
        ],
        rotation: [
            r[0] + rng.gen_range(-1.5..1.5),
            r[1] + rng.gen_range(-1.5..1.5),
            r[2] + rng.gen_range(-5.0..5.0),
        ],
    };
    let look = Look {
        effects,
        ..Look::random(&mut rng)
    };
    let pose = effects.tilted(pose.unwrap_or(seeds_pose));
    let camera = calibration.camera(&pose);
    let image = render(&Objects::from(&scene), &camera, &look);
    Render {
        scene,
        pose,
        look,
        image,
    }
}

/// The Gen3's colour camera at 640x480, the hand-eye transform left out.
pub fn gen3() -> Calibration {
    Calibration {
        intrinsics: GEN3_640X480,
        hand_eye: None,
    }
}

/// A surface a ray met: distance, normal, albedo, whether it lies inside the
/// cup and whether it is glossy (a cube).
pub(super) struct Hit {
    pub(super) t: f64,
    pub(super) normal: [f64; 3],
    pub(super) albedo: [f64; 3],
    pub(super) inside: bool,
    pub(super) glossy: bool,
}

pub(super) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The ray's first hit of a cube (a box turned by its yaw about its vertical axis).
pub(super) fn hit_cube(o: [f64; 3], d: [f64; 3], cube: &Cube) -> Option<(f64, [f64; 3])> {
    let h = cube.edge / 2.0;
    let c = [cube.top[0], cube.top[1], cube.top[2] - h];
    let (s, k) = cube.yaw.sin_cos();
    // Into the cube's frame.
    let local = |v: [f64; 3]| [k * v[0] + s * v[1], -s * v[0] + k * v[1], v[2]];
    let lo = local([o[0] - c[0], o[1] - c[1], o[2] - c[2]]);
    let ld = local(d);
    let (mut near, mut far, mut axis) = (f64::MIN, f64::MAX, 0);
    for i in 0..3 {
        if ld[i].abs() < 1e-12 {
            if lo[i].abs() > h {
                return None;
            }
            continue;
        }
        let (a, b) = ((-h - lo[i]) / ld[i], (h - lo[i]) / ld[i]);
        let (a, b) = (a.min(b), a.max(b));
        if a > near {
            near = a;
            axis = i;
        }
        far = far.min(b);
    }
    if near > far || near <= 0.0 {
        return None;
    }
    let mut n = [0.0; 3];
    n[axis] = -ld[axis].signum();
    // Back to the base frame.
    let normal = [k * n[0] - s * n[1], s * n[0] + k * n[1], n[2]];
    Some((near, normal))
}

/// The ray's first hit of the cup: an open cylinder with a bottom.
pub(super) fn hit_cup(o: [f64; 3], d: [f64; 3], cup: &Cup) -> Option<Hit> {
    let (px, py) = (o[0] - cup.base[0], o[1] - cup.base[1]);
    let a = d[0] * d[0] + d[1] * d[1];
    let b = 2.0 * (px * d[0] + py * d[1]);
    let c = px * px + py * py - cup.radius * cup.radius;
    let disc = b * b - 4.0 * a * c;
    let top = cup.base[2] + cup.height;
    let z = |t: f64| o[2] + t * d[2];
    let wall = |t: f64, sign: f64| {
        let (x, y) = (px + t * d[0], py + t * d[1]);
        [sign * x / cup.radius, sign * y / cup.radius, 0.0]
    };
    if a <= 1e-12 || disc < 0.0 {
        return None;
    }
    let (t0, t1) = (
        (-b - disc.sqrt()) / (2.0 * a),
        (-b + disc.sqrt()) / (2.0 * a),
    );
    if t0 > 0.0 && (cup.base[2]..=top).contains(&z(t0)) {
        return Some(Hit {
            t: t0,
            normal: wall(t0, 1.0),
            albedo: CUP,
            inside: false,
            glossy: false,
        });
    }
    // Through the opening: the inner wall beyond, or the bottom.
    let t_top = (top - o[2]) / d[2];
    let (x, y) = (px + t_top * d[0], py + t_top * d[1]);
    if t_top <= 0.0 || x * x + y * y > cup.radius * cup.radius {
        return None;
    }
    if (cup.base[2]..=top).contains(&z(t1)) {
        return Some(Hit {
            t: t1,
            normal: wall(t1, -1.0),
            albedo: CUP,
            inside: true,
            glossy: false,
        });
    }
    Some(Hit {
        t: (cup.base[2] - o[2]) / d[2],
        normal: [0.0, 0.0, 1.0],
        albedo: CUP,
        inside: true,
        glossy: false,
    })
}

/// A reflected ray's share of the lamp's light: a Gaussian in the angle
/// between them, `width_deg` wide.
fn sheen(d: [f64; 3], normal: [f64; 3], effects: &Effects) -> f64 {
    let dn = dot(d, normal);
    let reflected: [f64; 3] = std::array::from_fn(|i| d[i] - 2.0 * dn * normal[i]);
    let angle = dot(reflected, effects.sheen_lamp).clamp(-1.0, 1.0).acos();
    effects.sheen * (-(angle / effects.sheen_width_deg.to_radians()).powi(2)).exp()
}

/// The table's albedo at (x, y): wood with a grain along x, and with `wood`
/// lighter and with fine streaks as well.
fn table(x: f64, y: f64, wood: f64) -> [f64; 3] {
    let grain = 0.06 * (x * 37.0).sin() * (y * 23.0 + x * 5.0).sin();
    let streaks = 0.12 * (y * 420.0 + 6.0 * (x * 9.0).sin()).sin() * (x * 3.0 + y).cos();
    let shade = (1.0 + 0.5 * wood) * (1.0 + grain * (1.0 + 2.5 * wood) + wood * streaks);
    TABLE.map(|a| a * shade)
}

/// The scene as the camera sees it.
pub fn render(objects: &Objects, camera: &Camera, look: &Look) -> RgbImage {
    let (w, h) = (camera.intrinsics.width, camera.intrinsics.height);
    let effects = &look.effects;
    let cast = [1.0 - effects.cast, 1.0, 1.0 + effects.cast];
    let corner = (w as f64 / 2.0).hypot(h as f64 / 2.0);
    let mut image = RgbImage::new(w, h);
    for (x, y, pixel) in image.enumerate_pixels_mut() {
        let (o, d) = camera.ray([x as f64 + 0.5, y as f64 + 0.5]);
        let mut best: Option<Hit> = None;
        let mut take = |hit: Hit| {
            if best.as_ref().is_none_or(|b| hit.t < b.t) {
                best = Some(hit);
            }
        };
        for cube in &objects.cubes {
            if let Some((t, normal)) = hit_cube(o, d, cube) {
                let k = crate::geom::scene::COLOURS
                    .iter()
                    .position(|c| *c == cube.colour)
                    .expect("a colour of the three");
                let a = albedo(cube.colour);
                take(Hit {
                    t,
                    normal,
                    albedo: std::array::from_fn(|i| a[i] * look.tint[k][i]),
                    inside: false,
                    glossy: true,
                });
            }
        }
        if let Some(cup) = &objects.cup {
            if let Some(mut hit) = hit_cup(o, d, cup) {
                hit.albedo = std::array::from_fn(|i| hit.albedo[i] * look.tint[3][i]);
                take(hit);
            }
        }
        let t = -o[2] / d[2];
        if t > 0.0 {
            let wood = table(o[0] + t * d[0], o[1] + t * d[1], effects.wood);
            take(Hit {
                t,
                normal: [0.0, 0.0, 1.0],
                albedo: std::array::from_fn(|i| wood[i] * look.tint[4][i]),
                inside: false,
                glossy: false,
            });
        }
        let Some(hit) = best else { continue };
        let direct = (1.0 - look.ambient) * dot(hit.normal, look.light).max(0.0);
        // Inside the cup the walls shade the light.
        let light = if hit.inside {
            look.ambient + 0.5 * direct
        } else {
            look.ambient + direct
        };
        // The sheen adds the lamp's white; the lens loses light towards the corners.
        let white = if hit.glossy && effects.sheen > 0.0 {
            sheen(d, hit.normal, effects)
        } else {
            0.0
        };
        let r = (x as f64 + 0.5 - w as f64 / 2.0).hypot(y as f64 + 0.5 - h as f64 / 2.0) / corner;
        let vignette = 1.0 - effects.vignetting * r * r;
        let rgb: [u8; 3] = std::array::from_fn(|i| {
            let linear = (hit.albedo[i] * light + white) * look.gain * look.balance[i] * cast[i];
            (linear * vignette * 255.0).clamp(0.0, 255.0) as u8
        });
        *pixel = Rgb(rgb);
    }
    // Blurs and noises add up in quadrature.
    let blur = look.blur.hypot(effects.defocus);
    if blur > 0.0 {
        image = imageproc::filter::gaussian_blur_f32(&image, blur);
    }
    let noise = look.noise.hypot(effects.noise);
    if noise > 0.0 {
        let mut rng = ChaCha8Rng::seed_from_u64(look.noise_seed);
        let noise = Normal::new(0.0, noise).expect("a positive deviation");
        for p in image.pixels_mut() {
            for c in p.0.iter_mut() {
                *c = (*c as f64 + noise.sample(&mut rng))
                    .round()
                    .clamp(0.0, 255.0) as u8;
            }
        }
    }
    if effects.jpeg > 0 {
        let bytes = super::overlay::jpeg(&image, effects.jpeg);
        image = image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg)
            .expect("a JPEG just encoded decodes")
            .to_rgb8();
    }
    image
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Seed 4's scene and pose under the plain look with `effects`.
    fn plain_with(effects: Effects) -> (RgbImage, Render) {
        let r = random(4);
        let camera = gen3().camera(&r.pose);
        let look = Look {
            effects,
            ..Look::PLAIN
        };
        (render(&Objects::from(&r.scene), &camera, &look), r)
    }

    fn mean(image: &RgbImage, channel: usize) -> f64 {
        image.pixels().map(|p| p.0[channel] as f64).sum::<f64>() / image.pixels().len() as f64
    }

    /// The sum of squared differences between horizontal neighbours (green).
    fn roughness(image: &RgbImage) -> f64 {
        let (w, h) = image.dimensions();
        let mut sum = 0.0;
        for y in 0..h {
            for x in 1..w {
                sum += (image.get_pixel(x, y).0[1] as f64 - image.get_pixel(x - 1, y).0[1] as f64)
                    .powi(2);
            }
        }
        sum
    }

    fn pixel_of(r: &Render, point: [f64; 3]) -> (u32, u32) {
        let p = gen3().camera(&r.pose).project(point).unwrap();
        (p[0] as u32, p[1] as u32)
    }

    #[test]
    fn without_effects_the_renders_are_as_before() {
        let (plain, r) = plain_with(Effects::NONE);
        let camera = gen3().camera(&r.pose);
        assert_eq!(
            plain,
            render(&Objects::from(&r.scene), &camera, &Look::PLAIN)
        );
        assert_eq!(random(4).image, hard(4, Effects::NONE).image);
        assert_eq!(Effects::random(4, &[]), Effects::NONE);
    }

    #[test]
    fn sheen_whitens_the_cubes_where_the_lamp_reflects_and_nothing_else() {
        // The lamp straight above, wide: every top reflects it.
        let sheen = Effects {
            sheen: 0.4,
            sheen_lamp: [0.0, 0.0, 1.0],
            sheen_width_deg: 30.0,
            ..Effects::NONE
        };
        let (plain, r) = plain_with(Effects::NONE);
        let (shiny, _) = plain_with(sheen);
        for cube in &r.scene.cubes {
            let (x, y) = pixel_of(&r, cube.top);
            let (a, b) = (plain.get_pixel(x, y).0, shiny.get_pixel(x, y).0);
            let min = |p: [u8; 3]| *p.iter().min().unwrap();
            assert!(min(b) > min(a) + 40, "{:?}: {a:?} -> {b:?}", cube.colour);
        }
        let table = pixel_of(&r, [0.2, -0.05, 0.0]);
        assert_eq!(
            plain.get_pixel(table.0, table.1),
            shiny.get_pixel(table.0, table.1)
        );
    }

    #[test]
    fn a_cast_scales_red_and_blue() {
        let (plain, _) = plain_with(Effects::NONE);
        let (cool, _) = plain_with(Effects {
            cast: 0.2,
            ..Effects::NONE
        });
        let ratio = |c: usize| mean(&cool, c) / mean(&plain, c);
        assert!((ratio(0) - 0.8).abs() < 0.01, "{}", ratio(0));
        assert!((ratio(1) - 1.0).abs() < 1e-9);
        // The white cup's blue clips at 255.
        assert!(ratio(2) > 1.1 && ratio(2) < 1.21, "{}", ratio(2));
    }

    #[test]
    fn wood_lightens_the_table_and_deepens_its_grain() {
        let (plain, _) = plain_with(Effects::NONE);
        let (wood, _) = plain_with(Effects {
            wood: 1.0,
            ..Effects::NONE
        });
        assert!(mean(&wood, 1) > 1.3 * mean(&plain, 1));
        assert!(roughness(&wood) > 3.0 * roughness(&plain));
    }

    #[test]
    fn defocus_smooths_and_noise_roughens() {
        let (plain, _) = plain_with(Effects::NONE);
        let (blurred, _) = plain_with(Effects {
            defocus: 2.0,
            ..Effects::NONE
        });
        let (noisy, _) = plain_with(Effects {
            noise: 8.0,
            ..Effects::NONE
        });
        assert!(roughness(&blurred) < 0.7 * roughness(&plain));
        // Of the difference, a deviation near 8.
        let n = plain.pixels().len() as f64 * 3.0;
        let var = plain
            .as_raw()
            .iter()
            .zip(noisy.as_raw())
            .map(|(a, b)| (*a as f64 - *b as f64).powi(2))
            .sum::<f64>()
            / n;
        assert!((var.sqrt() - 8.0).abs() < 0.5, "{}", var.sqrt());
    }

    #[test]
    fn jpeg_changes_the_frame_a_little_the_lower_its_quality_the_more() {
        let (plain, _) = plain_with(Effects::NONE);
        let off = |quality: u8| {
            let (jpeg, _) = plain_with(Effects {
                jpeg: quality,
                ..Effects::NONE
            });
            plain
                .as_raw()
                .iter()
                .zip(jpeg.as_raw())
                .map(|(a, b)| (*a as f64 - *b as f64).abs())
                .sum::<f64>()
                / plain.as_raw().len() as f64
        };
        let (good, poor) = (off(95), off(30));
        assert!(good > 0.0 && good < poor && poor < 8.0, "{good} {poor}");
    }

    #[test]
    fn vignetting_darkens_the_corners_by_its_share() {
        let (plain, _) = plain_with(Effects::NONE);
        let (dark, _) = plain_with(Effects {
            vignetting: 0.4,
            ..Effects::NONE
        });
        let ratio =
            |x: u32, y: u32| dark.get_pixel(x, y).0[0] as f64 / plain.get_pixel(x, y).0[0] as f64;
        assert!((ratio(1, 1) - 0.6).abs() < 0.03, "{}", ratio(1, 1));
        assert!((ratio(320, 240) - 1.0).abs() < 0.02);
    }

    #[test]
    fn tilt_turns_the_seeds_pose() {
        let tilt = Effects {
            tilt_deg: 5.0,
            tilt_azimuth_deg: 90.0,
            ..Effects::NONE
        };
        let (plain, tilted) = (random(4).pose, hard(4, tilt).pose);
        assert!((tilted.rotation[1] - plain.rotation[1] - 5.0).abs() < 1e-9);
        assert!((tilted.rotation[0] - plain.rotation[0]).abs() < 1e-9);
        assert_eq!(tilted.translation, plain.translation);
    }

    #[test]
    fn effects_are_drawn_from_the_seed_and_checked() {
        let all = Effects::random(9, &Effect::ALL);
        assert_eq!(all, Effects::random(9, &Effect::ALL));
        assert!(all.check().is_ok());
        let sheen = Effects::random(9, &[Effect::Sheen]);
        assert_eq!((sheen.sheen, sheen.cast), (all.sheen, 0.0));
        let bad = Effects {
            vignetting: 1.5,
            ..Effects::NONE
        };
        assert_eq!(bad.check().unwrap_err(), "vignetting 1.5: expected 0 to 1");
        assert_eq!(
            Effect::parse_list("sheen, jpeg").unwrap(),
            [Effect::Sheen, Effect::Jpeg]
        );
        assert!(Effect::parse_list("sheen,glare")
            .unwrap_err()
            .contains("`glare`"));
    }
}
