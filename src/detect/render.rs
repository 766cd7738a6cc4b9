//! Test images the project makes itself: a known scene (the cubes with their
//! sizes and colours, the cup, the table) ray-cast through the camera model
//! under a directional light, with colour variation, blur and sensor noise,
//! all drawn from a seed. The detector is measured on these
//! (`ibcdmp detect measure`).

use super::camera::{Calibration, Camera, Pose, GEN3_640X480};
use crate::stack::scene::{Colour, Cube, Cup, StackScene};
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
        }
    }
}

/// Albedos (linear 0..1) of the paper's objects.
fn albedo(colour: Colour) -> [f64; 3] {
    match colour {
        Colour::Red => [0.78, 0.1, 0.1],
        Colour::Orange => [0.95, 0.45, 0.06],
        Colour::Blue => [0.1, 0.28, 0.78],
    }
}
const CUP: [f64; 3] = [0.92, 0.92, 0.9];
/// Wood: orange in hue but half as saturated as the orange cube.
const TABLE: [f64; 3] = [0.42, 0.32, 0.24];

/// The gripper's scan pose over section VII-A's workspace: 0.8 m above the
/// table's centre, pointing down, the image's width along the base's y.
pub const SCAN_POSE: Pose = Pose {
    translation: [0.425, 0.125, 0.8],
    rotation: [180.0, 0.0, 90.0],
};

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
    random_at(seed, StackScene::generate(seed, 0.0), None, &gen3())
}

/// `scene` with `random(seed)`'s look, the tool at `pose` (the seed's when
/// none) and the camera `calibration`'s (its hand-eye offset too).
pub fn random_at(
    seed: u64,
    scene: StackScene,
    pose: Option<Pose>,
    calibration: &Calibration,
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
    let look = Look::random(&mut rng);
    let pose = pose.unwrap_or(seeds_pose);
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

/// A surface a ray met: distance, normal, albedo, and whether it lies inside the cup.
struct Hit {
    t: f64,
    normal: [f64; 3],
    albedo: [f64; 3],
    inside: bool,
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The ray's first hit of a cube (a box turned by its yaw about its vertical axis).
fn hit_cube(o: [f64; 3], d: [f64; 3], cube: &Cube) -> Option<(f64, [f64; 3])> {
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
fn hit_cup(o: [f64; 3], d: [f64; 3], cup: &Cup) -> Option<Hit> {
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
        });
    }
    Some(Hit {
        t: (cup.base[2] - o[2]) / d[2],
        normal: [0.0, 0.0, 1.0],
        albedo: CUP,
        inside: true,
    })
}

/// The scene as the camera sees it.
pub fn render(objects: &Objects, camera: &Camera, look: &Look) -> RgbImage {
    let (w, h) = (camera.intrinsics.width, camera.intrinsics.height);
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
                let k = crate::stack::scene::COLOURS
                    .iter()
                    .position(|c| *c == cube.colour)
                    .expect("a colour of the three");
                let a = albedo(cube.colour);
                take(Hit {
                    t,
                    normal,
                    albedo: std::array::from_fn(|i| a[i] * look.tint[k][i]),
                    inside: false,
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
            // A table with a faint grain.
            let (tx, ty) = (o[0] + t * d[0], o[1] + t * d[1]);
            let grain = 1.0 + 0.06 * (tx * 37.0).sin() * (ty * 23.0 + tx * 5.0).sin();
            take(Hit {
                t,
                normal: [0.0, 0.0, 1.0],
                albedo: std::array::from_fn(|i| TABLE[i] * look.tint[4][i] * grain),
                inside: false,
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
        let rgb: [u8; 3] = std::array::from_fn(|i| {
            (hit.albedo[i] * light * look.gain * look.balance[i] * 255.0).clamp(0.0, 255.0) as u8
        });
        *pixel = Rgb(rgb);
    }
    if look.blur > 0.0 {
        image = imageproc::filter::gaussian_blur_f32(&image, look.blur);
    }
    if look.noise > 0.0 {
        let mut rng = ChaCha8Rng::seed_from_u64(look.noise_seed);
        let noise = Normal::new(0.0, look.noise).expect("a positive deviation");
        for p in image.pixels_mut() {
            for c in p.0.iter_mut() {
                *c = (*c as f64 + noise.sample(&mut rng))
                    .round()
                    .clamp(0.0, 255.0) as u8;
            }
        }
    }
    image
}
