//! The field set (issue 38): photo-like frames of a variety the detector was
//! not shaped on. Wooden tables from pale to dark, in planks with grain; the
//! white cup; the paper's cubes, glossy; a key light with soft shadows and a
//! hemispheric sky; specular highlights on the cubes and a varnish sheen on
//! the table; a white balance from warm to cool; exposure, vignetting,
//! defocus, sensor noise, an sRGB tone curve and JPEG; the Gen3's 640x480
//! camera 0.4-0.6 m above the table, tilted by up to 10 degrees. The objects
//! are placed where the camera sees them whole.
//!
//! Seeds are split (docs/detect.md): `TUNING` for choices, `HELD_OUT` for the
//! figures only.

use super::camera::{Camera, GEN3_640X480};
use super::render::{albedo, dot, gen3, hit_cube, hit_cup};
use crate::geom::scene::{Cube, Cup, StackScene, COLOURS};
use crate::geom::Pose;
use image::{Rgb, RgbImage};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// The seeds every detector choice may be made on.
pub const TUNING: std::ops::RangeInclusive<u64> = 1..=1000;
/// The seeds no choice is made on: measured for the figures only.
pub const HELD_OUT: std::ops::RangeInclusive<u64> = 500_001..=501_000;

/// A wooden table: planks of one wood with grain.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Wood {
    /// The wood's albedo (linear) between its grain's dark bands.
    pub albedo: [f64; 3],
    /// How much darker (and more saturated) the grain's late wood is (0..1).
    pub grain: f64,
    /// The grain's period across it (m) and its direction on the table (rad).
    pub period: f64,
    pub direction: f64,
    /// The planks' width (m); each plank a little lighter or darker.
    pub plank: f64,
    pub phase: f64,
}

/// Everything random about one field frame but the scene and the pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FieldLook {
    pub wood: Wood,
    /// Unit vector towards the key light, its angular radius (rad: the
    /// shadows' softness) and its share of the light (the rest the sky's).
    pub light: [f64; 3],
    pub light_radius: f64,
    pub key: f64,
    /// The sky's light from above and the table's bounce from below (RGB).
    pub sky: [f64; 3],
    /// The cubes' specular strength and exponent; the table's varnish.
    pub gloss: [f64; 2],
    pub varnish: [f64; 2],
    /// Per-object albedo scale: red, orange, blue cubes, cup.
    pub tint: [[f64; 3]; 4],
    pub exposure: f64,
    /// The camera's white balance per channel (warm to cool, a green tint).
    pub balance: [f64; 3],
    pub vignetting: f64,
    pub defocus: f32,
    pub noise: f64,
    pub noise_seed: u64,
    pub jpeg: u8,
}

/// One field frame and what it shows.
#[derive(Debug, Clone)]
pub struct FieldRender {
    pub scene: StackScene,
    pub pose: Pose,
    pub look: FieldLook,
    pub image: RgbImage,
}

/// The field frame of `seed`.
pub fn field(seed: u64) -> FieldRender {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xf1e1_d5e7);
    let pose = pose(&mut rng);
    let camera = gen3().camera(&pose);
    let scene = place(&mut rng, &camera);
    let look = look(&mut rng);
    let image = shade(&scene, &camera, &look);
    FieldRender {
        scene,
        pose,
        look,
        image,
    }
}

/// 0.4-0.6 m above the workspace's middle (within 5 cm across and 8 along),
/// pointing down, tilted by up to 10 degrees any way, turned by up to 40.
fn pose(rng: &mut ChaCha8Rng) -> Pose {
    let tilt = rng.gen_range(0.0f64..10.0);
    let (s, c) = rng.gen_range(0.0..std::f64::consts::TAU).sin_cos();
    Pose {
        translation: [
            0.425 + rng.gen_range(-0.05..0.05),
            0.125 + rng.gen_range(-0.08..0.08),
            rng.gen_range(0.4..0.6),
        ],
        rotation: [
            180.0 + tilt * c,
            tilt * s,
            90.0 + rng.gen_range(-40.0..40.0),
        ],
    }
}

/// Pixels kept free at the frame's edge round every object.
const MARGIN: f64 = 12.0;

/// The three cubes and the cup where the camera sees each whole: tops and
/// the rim inside the frame, apart on the table, no cube behind the cup.
fn place(rng: &mut ChaCha8Rng, camera: &Camera) -> StackScene {
    let (w, h) = (GEN3_640X480.width as f64, GEN3_640X480.height as f64);
    let mut fallback = None;
    for _ in 0..10_000 {
        let mut at = |height: f64| {
            let p = [rng.gen_range(0.0..w), rng.gen_range(0.0..h)];
            camera.back_project(p, height)
        };
        let cubes: Option<Vec<Cube>> = COLOURS
            .iter()
            .map(|&colour| {
                let edge = if colour == crate::geom::scene::Colour::Blue {
                    0.045
                } else {
                    0.057
                };
                at(edge).map(|top| Cube {
                    colour,
                    top,
                    edge,
                    yaw: 0.0,
                })
            })
            .collect();
        let (Some(mut cubes), Some(rim)) = (cubes, at(0.11)) else {
            continue;
        };
        for cube in cubes.iter_mut() {
            cube.yaw = rng.gen_range(-std::f64::consts::FRAC_PI_4..std::f64::consts::FRAC_PI_4);
        }
        let cup = Cup {
            base: [rim[0], rim[1], 0.0],
            radius: 0.045,
            height: 0.11,
        };
        let scene = StackScene {
            cubes,
            cup,
            goal: [0.3, 0.35, 0.0],
        };
        fallback.get_or_insert_with(|| scene.clone());
        if whole_in_view(&scene, camera, [w, h]) {
            return scene;
        }
    }
    fallback.expect("10000 tries place something")
}

fn whole_in_view(scene: &StackScene, camera: &Camera, size: [f64; 2]) -> bool {
    let inside = |p: [f64; 3]| {
        camera.project(p).is_some_and(|q| {
            q[0] > MARGIN && q[1] > MARGIN && q[0] < size[0] - MARGIN && q[1] < size[1] - MARGIN
        })
    };
    let cup = &scene.cup;
    let rim = (0..16).all(|k| {
        let (s, c) = (k as f64 * std::f64::consts::TAU / 16.0).sin_cos();
        let r = cup.radius;
        inside([cup.base[0] + r * c, cup.base[1] + r * s, cup.height])
            && inside([cup.base[0] + r * c, cup.base[1] + r * s, 0.0])
    });
    let apart = |a: [f64; 3], b: [f64; 3], d: f64| (a[0] - b[0]).hypot(a[1] - b[1]) >= d;
    let cubes = scene.cubes.iter().enumerate().all(|(k, cube)| {
        let corners = cube_corners(cube);
        corners
            .iter()
            .all(|&p| inside(p) && seen(p, cube, scene, camera))
            && apart(cube.top, cup.base, cup.radius + 0.055)
            && scene.cubes[..k]
                .iter()
                .all(|other| apart(cube.top, other.top, 0.09))
    });
    rim && cubes
}

/// A cube's top centre and corners.
fn cube_corners(cube: &Cube) -> [[f64; 3]; 5] {
    let (s, c) = cube.yaw.sin_cos();
    let h = cube.edge / 2.0;
    let corner = |u: f64, v: f64| {
        [
            cube.top[0] + c * u - s * v,
            cube.top[1] + s * u + c * v,
            cube.top[2],
        ]
    };
    [
        cube.top,
        corner(-h, -h),
        corner(h, -h),
        corner(h, h),
        corner(-h, h),
    ]
}

/// Whether the camera sees `p` on `cube`'s top: nothing else nearer on its ray.
fn seen(p: [f64; 3], cube: &Cube, scene: &StackScene, camera: &Camera) -> bool {
    let o = camera.base_from_camera.translation.vector;
    let o = [o.x, o.y, o.z];
    let d = [p[0] - o[0], p[1] - o[1], p[2] - o[2]];
    let before = |t: f64| t < 0.999;
    let cup = hit_cup(o, d, &scene.cup).is_some_and(|hit| before(hit.t));
    let cubes = scene
        .cubes
        .iter()
        .filter(|c| c.colour != cube.colour)
        .any(|c| hit_cube(o, d, c).is_some_and(|(t, _)| before(t)));
    !cup && !cubes
}

/// The light, the wood, the colours and the sensor of one frame.
fn look(rng: &mut ChaCha8Rng) -> FieldLook {
    let tilt = rng.gen_range(0.0f64..40.0).to_radians();
    let (s, c) = rng.gen_range(0.0..std::f64::consts::TAU).sin_cos();
    let cast = rng.gen_range(-0.3..0.3);
    let mut tint = || std::array::from_fn(|_| rng.gen_range(0.92..1.08));
    let tints = [tint(), tint(), tint(), tint()];
    let wood = wood(rng);
    FieldLook {
        wood,
        light: [tilt.sin() * c, tilt.sin() * s, tilt.cos()],
        light_radius: rng.gen_range(2.0f64..9.0).to_radians(),
        key: rng.gen_range(0.45..0.8),
        sky: [
            rng.gen_range(0.9..1.0),
            rng.gen_range(0.95..1.0),
            rng.gen_range(1.0..1.15),
        ],
        gloss: [rng.gen_range(0.1..0.6), rng.gen_range(15.0..150.0)],
        varnish: [rng.gen_range(0.0..0.1), rng.gen_range(4.0..20.0)],
        tint: tints,
        // Brightens the darker woods as an automatic exposure would, a little.
        exposure: rng.gen_range(0.8..1.25) * (0.45 / wood.albedo[1]).powf(0.4),
        balance: [1.0 - cast, 1.0 + rng.gen_range(-0.06..0.06), 1.0 + cast],
        vignetting: rng.gen_range(0.1..0.4),
        defocus: rng.gen_range(0.5..1.8),
        noise: rng.gen_range(1.5..6.0),
        noise_seed: rng.gen(),
        jpeg: rng.gen_range(55..=95),
    }
}

/// From pale maple to dark walnut, yellowish to reddish.
fn wood(rng: &mut ChaCha8Rng) -> Wood {
    let red = rng.gen_range(0.22..0.85);
    let green = red * rng.gen_range(0.58..0.85);
    let blue = green * rng.gen_range(0.55..0.85);
    Wood {
        albedo: [red, green, blue],
        grain: rng.gen_range(0.1..0.45),
        period: rng.gen_range(0.004..0.02),
        direction: rng.gen_range(0.0..std::f64::consts::PI),
        plank: rng.gen_range(0.09..0.2),
        phase: rng.gen_range(0.0..100.0),
    }
}

/// The wood's albedo at (x, y) on the table.
fn wood_at(wood: &Wood, x: f64, y: f64) -> [f64; 3] {
    let (s, c) = wood.direction.sin_cos();
    // Along the grain and across it.
    let (u, v) = (c * x + s * y, -s * x + c * y);
    let plank = (v / wood.plank + wood.phase).floor();
    let across = (v / wood.plank + wood.phase).fract();
    let lightness = 1.0 + 0.08 * (plank * 12.9898).sin();
    let warp = 0.6 * (u * 9.0 + plank * 3.7).sin() + 0.25 * (u * 31.0 + plank).sin();
    let ring = (v / wood.period + warp + plank * 0.37).rem_euclid(1.0);
    let late = ((1.0 - (ring * std::f64::consts::TAU).cos()) / 2.0).powi(3);
    let streak = 0.05 * (v * 2300.0 + 4.0 * (u * 40.0).sin()).sin();
    let seam = if across < 0.006 { 0.55 } else { 1.0 };
    // Late wood is darker, and its blue darker still (more saturated).
    let dark = [0.8, 1.0, 1.2].map(|k| 1.0 - wood.grain * late * k);
    std::array::from_fn(|i| wood.albedo[i] * lightness * (1.0 + streak) * dark[i] * seam)
}

/// What a ray from the camera meets: its distance, the point, the normal,
/// the albedo, the specular strength and exponent, inside the cup or not.
struct Surface {
    point: [f64; 3],
    normal: [f64; 3],
    albedo: [f64; 3],
    gloss: [f64; 2],
    inside: bool,
}

fn surface(scene: &StackScene, look: &FieldLook, o: [f64; 3], d: [f64; 3]) -> Option<Surface> {
    let mut best: Option<(f64, Surface)> = None;
    let at = |t: f64| [o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]];
    for (k, cube) in scene.cubes.iter().enumerate() {
        if let Some((t, normal)) = hit_cube(o, d, cube) {
            if best.as_ref().is_none_or(|b| t < b.0) {
                let a = albedo(cube.colour);
                let albedo = std::array::from_fn(|i| a[i] * look.tint[k][i]);
                best = Some((
                    t,
                    Surface {
                        point: at(t),
                        normal,
                        albedo,
                        gloss: look.gloss,
                        inside: false,
                    },
                ));
            }
        }
    }
    if let Some(hit) = hit_cup(o, d, &scene.cup) {
        if best.as_ref().is_none_or(|b| hit.t < b.0) {
            let albedo = std::array::from_fn(|i| 0.9 * look.tint[3][i]);
            let gloss = [0.03, 8.0];
            best = Some((
                hit.t,
                Surface {
                    point: at(hit.t),
                    normal: hit.normal,
                    albedo,
                    gloss,
                    inside: hit.inside,
                },
            ));
        }
    }
    let t = -o[2] / d[2];
    if t > 0.0 && best.as_ref().is_none_or(|b| t < b.0) {
        let p = at(t);
        let albedo = wood_at(&look.wood, p[0], p[1]);
        best = Some((
            t,
            Surface {
                point: p,
                normal: [0.0, 0.0, 1.0],
                albedo,
                gloss: look.varnish,
                inside: false,
            },
        ));
    }
    best.map(|(_, s)| s)
}

/// The share of the key light (a disc `light_radius` wide) that reaches
/// `p`: 12 rays to its disc, each blocked by a cube or the cup or not.
fn lit(scene: &StackScene, look: &FieldLook, p: [f64; 3], normal: [f64; 3]) -> f64 {
    let l = look.light;
    let o = [
        p[0] + 1e-6 * normal[0],
        p[1] + 1e-6 * normal[1],
        p[2] + 1e-6 * normal[2],
    ];
    // Only what stands near the central ray can shade: its bounding sphere
    // grown by the penumbra.
    let near = |centre: [f64; 3], radius: f64| {
        let v = [centre[0] - o[0], centre[1] - o[1], centre[2] - o[2]];
        let along = dot(v, l);
        let off = (dot(v, v) - along * along).max(0.0).sqrt();
        along > -radius && off < radius + along.abs() * look.light_radius * 1.5
    };
    let cup = &scene.cup;
    let cup_near = near(
        [cup.base[0], cup.base[1], cup.height / 2.0],
        cup.radius.hypot(cup.height / 2.0),
    );
    let cubes: Vec<&Cube> = scene
        .cubes
        .iter()
        .filter(|c| near([c.top[0], c.top[1], c.top[2] - c.edge / 2.0], c.edge * 0.87))
        .collect();
    if !cup_near && cubes.is_empty() {
        return 1.0;
    }
    // A perpendicular pair to spread the rays over the light's disc.
    let a = if l[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let e1 = normalised(cross(l, a));
    let e2 = cross(l, e1);
    let open = (0..12)
        .filter(|&k| {
            let r = look.light_radius * if k < 4 { 0.4 } else { 0.85 };
            let (s, c) = (k as f64 * 2.4).sin_cos();
            let d: [f64; 3] = std::array::from_fn(|i| l[i] + r * (c * e1[i] + s * e2[i]));
            let blocked = (cup_near && hit_cup(o, d, cup).is_some())
                || cubes.iter().any(|c| hit_cube(o, d, c).is_some());
            !blocked
        })
        .count();
    open as f64 / 12.0
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn normalised(v: [f64; 3]) -> [f64; 3] {
    let n = dot(v, v).sqrt();
    v.map(|x| x / n)
}

/// The linear light leaving a surface towards the camera (direction `d`
/// from the camera), before exposure.
fn radiance(scene: &StackScene, look: &FieldLook, s: &Surface, d: [f64; 3]) -> [f64; 3] {
    let n = s.normal;
    let up = (1.0 + n[2]) / 2.0;
    let bounce = look.wood.albedo;
    let occluded = if s.inside { 0.55 } else { 1.0 };
    let ambient: [f64; 3] = std::array::from_fn(|i| {
        (1.0 - look.key) * occluded * (look.sky[i] * up + 1.5 * bounce[i] * (1.0 - up))
    });
    let facing = dot(n, look.light).max(0.0);
    let key = if facing > 0.0 {
        let shade = if s.inside {
            0.5
        } else {
            lit(scene, look, s.point, n)
        };
        look.key * facing * shade
    } else {
        0.0
    };
    // Blinn-Phong: the half vector between the light and the eye.
    let view = normalised(d.map(|x| -x));
    let half = normalised(std::array::from_fn(|i| view[i] + look.light[i]));
    let specular = if key > 0.0 {
        s.gloss[0] * dot(n, half).max(0.0).powf(s.gloss[1]) * key / facing.max(1e-3)
    } else {
        0.0
    };
    std::array::from_fn(|i| s.albedo[i] * (ambient[i] + key) + specular)
}

/// The scene through the camera: light, exposure, white balance, vignetting,
/// the tone curve, defocus, noise and JPEG.
pub fn shade(scene: &StackScene, camera: &Camera, look: &FieldLook) -> RgbImage {
    let (w, h) = (camera.intrinsics.width, camera.intrinsics.height);
    let corner = (w as f64 / 2.0).hypot(h as f64 / 2.0);
    let mut image = RgbImage::new(w, h);
    for (x, y, pixel) in image.enumerate_pixels_mut() {
        let (o, d) = camera.ray([x as f64 + 0.5, y as f64 + 0.5]);
        let Some(s) = surface(scene, look, o, d) else {
            continue;
        };
        let light = radiance(scene, look, &s, d);
        let r = (x as f64 + 0.5 - w as f64 / 2.0).hypot(y as f64 + 0.5 - h as f64 / 2.0) / corner;
        let vignette = 1.0 - look.vignetting * r * r;
        *pixel = Rgb(std::array::from_fn(|i| {
            let linear = (light[i] * look.exposure * look.balance[i] * vignette).clamp(0.0, 1.0);
            (255.0 * linear.powf(1.0 / 2.2)).round() as u8
        }));
    }
    image = imageproc::filter::gaussian_blur_f32(&image, look.defocus);
    let mut rng = ChaCha8Rng::seed_from_u64(look.noise_seed);
    let noise = Normal::new(0.0, look.noise).expect("a positive deviation");
    for p in image.pixels_mut() {
        for c in p.0.iter_mut() {
            *c = (*c as f64 + noise.sample(&mut rng))
                .round()
                .clamp(0.0, 255.0) as u8;
        }
    }
    let bytes = super::overlay::jpeg(&image, look.jpeg);
    image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg)
        .expect("a JPEG just encoded decodes")
        .to_rgb8()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_seed_gives_the_same_frame_and_the_objects_are_in_view() {
        let a = field(17);
        assert_eq!(a.image, field(17).image);
        assert_ne!(a.image, field(18).image);
        let camera = gen3().camera(&a.pose);
        assert!(whole_in_view(&a.scene, &camera, [640.0, 480.0]));
        assert!((0.4..0.6).contains(&a.pose.translation[2]));
    }

    #[test]
    fn the_tables_run_from_pale_to_dark_and_the_casts_from_warm_to_cool() {
        let looks: Vec<FieldLook> = (1..=40).map(field_look).collect();
        let green = |l: &FieldLook| l.wood.albedo[1];
        assert!(looks.iter().any(|l| green(l) > 0.5) && looks.iter().any(|l| green(l) < 0.2));
        assert!(
            looks.iter().any(|l| l.balance[2] > 1.2) && looks.iter().any(|l| l.balance[2] < 0.8)
        );
    }

    fn field_look(seed: u64) -> FieldLook {
        field(seed).look
    }

    #[test]
    fn a_cube_casts_a_soft_shadow_on_the_table() {
        let mut r = field(3);
        r.look.light = normalised([0.6, 0.0, 0.8]);
        let cube = &r.scene.cubes[0];
        let l = r.look.light;
        // The top centre's shadow on the table, outside the cube's footprint.
        let t = cube.edge / l[2];
        let p = [cube.top[0] - l[0] * t, cube.top[1] - l[1] * t, 0.0];
        assert!(lit(&r.scene, &r.look, p, [0.0, 0.0, 1.0]) < 0.5);
        assert_eq!(
            lit(&r.scene, &r.look, [5.0, 5.0, 0.0], [0.0, 0.0, 1.0]),
            1.0
        );
    }
}
#[cfg(test)]
#[test]
#[ignore]
fn dump_frames() {
    for seed in 1..=12 {
        field(seed)
            .image
            .save(format!("/tmp/fieldimg/f{seed}.png"))
            .unwrap();
    }
}
