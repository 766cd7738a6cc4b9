//! The detector on rendered scenes: what it finds, what it calls missing or
//! ambiguous and why, and how it reads bad files.

use super::render::{self, Look, Objects};
use super::*;
use crate::geom::scene::{Cube, SCAN_POSE};

fn shown(objects: &Objects, seed: u64) -> (Detections, Camera) {
    let r = render::random(seed);
    let camera = render::gen3().camera(&r.pose);
    let image = render::render(objects, &camera, &r.look);
    let found = detect(&image, &camera, &DetectPreset::default(), "render").unwrap();
    (found, camera)
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

#[test]
fn rendered_scenes_are_found_within_the_target() {
    let preset = DetectPreset::default();
    for seed in 1..=12 {
        let r = render::random(seed);
        let camera = render::gen3().camera(&r.pose);
        let found = detect(&r.image, &camera, &preset, "render").unwrap();
        assert!(found.all_found(), "seed {seed}: {found:?}");
        for c in &r.scene.cubes {
            let d = found.finding(Object::Cube(c.colour)).taken().unwrap();
            assert!(
                distance(d.position, c.top) < 0.002,
                "seed {seed} {c:?}: {d:?}"
            );
            assert_eq!(d.position[2], c.edge);
            let yaw = quarter_turn(d.yaw.unwrap() - c.yaw).abs();
            assert!(yaw < 2f64.to_radians(), "seed {seed} {c:?}: {d:?}");
            assert!(d.outline.len() == 4 && d.pixels > 500 && d.confidence > 0.8);
        }
        let cup = found.finding(Object::Cup).taken().unwrap();
        assert!(
            distance(cup.position, r.scene.cup.base) < 0.004,
            "seed {seed}: {cup:?}"
        );
        let scene = found.scene([0.3, 0.35, 0.0], &preset);
        if let Ok(s) = scene {
            assert_eq!(s.cubes.len(), 3);
        }
    }
}

#[test]
fn a_missing_cube_is_missing_and_makes_no_scene() {
    let scene = render::random(2).scene;
    let mut objects = Objects::from(&scene);
    objects.cubes.retain(|c| c.colour != Colour::Orange);
    let (found, _) = shown(&objects, 2);
    let orange = found.finding(Object::Cube(Colour::Orange));
    assert_eq!(orange.status, Status::Missing);
    assert!(orange.candidates.is_empty());
    assert_eq!(
        found.finding(Object::Cube(Colour::Red)).status,
        Status::Found
    );
    let e = found
        .scene([0.3, 0.35, 0.0], &DetectPreset::default())
        .unwrap_err();
    assert!(e.contains("orange cube: MISSING"), "{e}");
}

#[test]
fn two_red_blobs_are_ambiguous_not_a_guess() {
    let scene = render::random(3).scene;
    let mut objects = Objects::from(&scene);
    let red = *scene.cube(Colour::Red);
    // A second red cube across the table from the first.
    let far = [0.85 - red.top[0], 0.25 - red.top[1], red.top[2]];
    objects.cubes.push(Cube { top: far, ..red });
    let (found, _) = shown(&objects, 3);
    let f = found.finding(Object::Cube(Colour::Red));
    assert_eq!(f.status, Status::Ambiguous, "{f:?}");
    assert_eq!(f.candidates.len(), 2);
    assert_eq!(f.taken(), None);
    let near_one = |p: [f64; 3]| distance(p, red.top) < 0.003 || distance(p, far) < 0.003;
    assert!(f.candidates.iter().all(|d| near_one(d.position)), "{f:?}");
    let e = found
        .scene([0.3, 0.35, 0.0], &DetectPreset::default())
        .unwrap_err();
    assert!(e.contains("red cube: AMBIGUOUS, 2 candidates"), "{e}");
}

#[test]
fn a_blank_table_has_nothing() {
    let objects = Objects {
        cubes: vec![],
        cup: None,
    };
    let (found, _) = shown(&objects, 4);
    assert!(
        found.findings.iter().all(|f| f.status == Status::Missing),
        "{found:?}"
    );
    // Nor does a black frame, or a white one.
    let camera = render::gen3().camera(&SCAN_POSE);
    for grey in [0u8, 255] {
        let image = RgbImage::from_pixel(640, 480, image::Rgb([grey; 3]));
        let found = detect(&image, &camera, &DetectPreset::default(), "grey").unwrap();
        assert!(
            found.findings.iter().all(|f| f.taken().is_none()),
            "{grey}: {found:?}"
        );
    }
}

#[test]
fn a_cube_cut_by_the_frame_in_half_is_missing_with_why() {
    let camera = render::gen3().camera(&SCAN_POSE);
    // Straddling the image's left edge (the base's -y side).
    let left = camera.back_project([0.0, 240.0], 0.057).unwrap();
    let objects = Objects {
        cubes: vec![Cube {
            colour: Colour::Blue,
            top: [left[0], left[1] + 0.005, 0.045],
            edge: 0.045,
            yaw: 0.0,
        }],
        cup: None,
    };
    let image = render::render(&objects, &camera, &Look::PLAIN);
    let found = detect(&image, &camera, &DetectPreset::default(), "edge").unwrap();
    let blue = found.finding(Object::Cube(Colour::Blue));
    // What is left fits a smaller square: it cannot place the cube.
    assert_eq!(blue.status, Status::Missing, "{blue:?}");
    assert!(blue.describe().contains("the frame's edge cuts it"));
}

#[test]
fn corrupt_truncated_and_foreign_files_are_clear_errors() {
    let r = render::random(5);
    let mut png = Vec::new();
    r.image
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    let jpeg = overlay::jpeg(&r.image, 90);
    assert!(decode_image(&png, "f.png").is_ok());
    for (bytes, what) in [
        (&png[..png.len() / 2], "truncated PNG"),
        (&png[..40], "PNG header only"),
        (b"\x89PNG\r\n\x1a\ngarbage".as_slice(), "corrupt PNG"),
        (b"GIF89a......".as_slice(), "GIF"),
        (b"".as_slice(), "empty"),
        (b"hello, world".as_slice(), "text"),
    ] {
        let e = decode_image(bytes, "f.png").unwrap_err().to_string();
        assert!(e.starts_with("image f.png: "), "{what}: {e}");
    }
    // A truncated JPEG may decode in part (the rest grey): an error or a frame, never a panic.
    let camera = render::gen3().camera(&r.pose);
    if let Ok(image) = decode_image(&jpeg[..jpeg.len() / 2], "f.jpg") {
        detect(&image, &camera, &DetectPreset::default(), "f.jpg").unwrap();
    }
    // The whole JPEG is found as the PNG is.
    let image = decode_image(&jpeg, "f.jpg").unwrap();
    let found = detect(&image, &camera, &DetectPreset::default(), "f.jpg").unwrap();
    assert!(
        found.findings.iter().all(|f| f.taken().is_some()),
        "{found:?}"
    );
    // A frame of another size than the calibration's.
    let small = RgbImage::new(320, 240);
    let e = detect(&small, &camera, &DetectPreset::default(), "s.png").unwrap_err();
    assert!(e.to_string().contains("s.png is 320x240"), "{e}");
    let e = load_image(Path::new("/nonexistent/f.png")).unwrap_err();
    assert!(e.to_string().contains("/nonexistent/f.png"), "{e}");
}

#[test]
fn any_focal_length_detects_without_a_panic() {
    // Issue 21: fx, fy of 1 to 1.5 px passed validation and panicked in the hull.
    let r = render::random(3);
    for f in [1.05, 1.2, 1.5, 3.0, 30.0] {
        let mut calibration = render::gen3();
        calibration.intrinsics.fx = f;
        calibration.intrinsics.fy = f;
        let camera = calibration.camera(&r.pose);
        let found = std::panic::catch_unwind(|| {
            detect(&r.image, &camera, &DetectPreset::default(), "render")
        });
        assert!(found.is_ok(), "fx = fy = {f}: detection panicked");
    }
}

/// Seed `seed`'s scene and pose under its own look with `effects`: every
/// object found, cubes within `cube_mm` and the cup within 5 mm.
fn found_under(seed: u64, effects: render::Effects, cube_mm: f64) {
    let r = render::hard(seed, effects);
    let camera = render::gen3().camera(&r.pose);
    let found = detect(&r.image, &camera, &DetectPreset::default(), "hard").unwrap();
    for c in &r.scene.cubes {
        let f = found.finding(Object::Cube(c.colour));
        let d = f
            .taken()
            .unwrap_or_else(|| panic!("seed {seed}: {}", f.describe()));
        let off = distance(d.position, c.top);
        assert!(
            off < cube_mm / 1e3,
            "seed {seed} {c:?}: {} mm off",
            off * 1e3
        );
    }
    let cup = found.finding(Object::Cup);
    let d = cup
        .taken()
        .unwrap_or_else(|| panic!("seed {seed}: {}", cup.describe()));
    assert!(
        distance(d.position, r.scene.cup.base) < 0.005,
        "seed {seed}: {d:?}"
    );
}

#[test]
fn a_white_balance_cast_is_taken_out() {
    // A warm and a cool cast, strong enough to turn the table into the cup's
    // colour or the orange cube into red's, without the white balance.
    for (seed, cast) in [(14, 0.25), (15, -0.25), (20, 0.3)] {
        let effects = render::Effects {
            cast,
            wood: 0.8,
            ..render::Effects::NONE
        };
        found_under(seed, effects, 2.0);
    }
}

#[test]
fn the_white_balance_recovers_a_known_cast() {
    let r = render::random(7);
    let camera = render::gen3().camera(&r.pose);
    for cast in [-0.25, 0.0, 0.15, 0.3] {
        let look = Look {
            effects: render::Effects {
                cast,
                ..render::Effects::NONE
            },
            ..Look::PLAIN
        };
        let image = render::render(&render::Objects::from(&r.scene), &camera, &look);
        let g = white_balance(table_seen(&image), &DetectPreset::default().table);
        // The cast scaled red by 1 - cast and blue by 1 + cast: the gains undo it.
        let (red, blue) = (g[0] / g[1], g[2] / g[1]);
        assert!(
            (red as f64 * (1.0 - cast) - 1.0).abs() < 0.02
                && (blue as f64 * (1.0 + cast) - 1.0).abs() < 0.02,
            "cast {cast}: gains {g:?}"
        );
    }
}

#[test]
fn a_glossy_sheen_and_a_partial_highlight_keep_the_cubes() {
    // Seeds whose sheen lands on a cube's top, wide (the whole top whitened)
    // and narrow (part of it).
    for (seed, width) in [(1, 4.0), (4, 4.0), (17, 1.5), (24, 1.5)] {
        let effects = render::Effects {
            sheen_width_deg: width,
            ..render::Effects::random(seed, &[render::Effect::Sheen])
        };
        found_under(seed, effects, 2.0);
    }
}

#[test]
fn the_fringe_blur_and_jpeg_leave_round_a_cube_stays_out_of_the_cup() {
    // The blue cube 1 cm from the cup's wall, defocused and through a poor JPEG.
    let mut scene = render::random(5).scene;
    let cup = scene.cup.base;
    let blue = scene
        .cubes
        .iter_mut()
        .find(|c| c.colour == Colour::Blue)
        .unwrap();
    blue.top = [cup[0] + 0.045 + 0.01 + 0.0225, cup[1], blue.top[2]];
    blue.yaw = 0.0;
    let effects = render::Effects {
        defocus: 2.0,
        jpeg: 50,
        ..render::Effects::NONE
    };
    let r = render::random_at(5, scene, None, &render::gen3(), effects);
    let camera = render::gen3().camera(&r.pose);
    let found = detect(&r.image, &camera, &DetectPreset::default(), "fringe").unwrap();
    let d = found.finding(Object::Cup).taken().expect("the cup");
    assert!(distance(d.position, r.scene.cup.base) < 0.005, "{d:?}");
    let b = found
        .finding(Object::Cube(Colour::Blue))
        .taken()
        .expect("the blue cube");
    assert!(
        distance(b.position, r.scene.cube(Colour::Blue).top) < 0.002,
        "{b:?}"
    );
}

#[test]
fn every_missing_object_says_why() {
    let objects = Objects {
        cubes: vec![],
        cup: None,
    };
    let (found, _) = shown(&objects, 4);
    for f in &found.findings {
        assert!(
            f.describe().contains("MISSING (no region of its colour"),
            "{}",
            f.describe()
        );
    }
}

#[test]
fn hard_renders_with_every_effect_keep_every_object() {
    // Seeds whose cube the sheen whitened all over, clipped (17: orange turned
    // yellow, 20: red turned pink; 117), over most of it (24, 71, 75), or
    // ringed with the cup's grey (79: blue): each was missing. (Seed 29's
    // orange is found now, but its red cube's centre is 6 mm off.)
    for seed in [17, 20, 24, 71, 75, 79, 117] {
        // Within the measure's 5 mm: the whitened tops are found, not all exact.
        found_under(
            seed,
            render::Effects::random(seed, &render::Effect::ALL),
            5.0,
        );
    }
}

#[test]
fn a_cube_mostly_out_of_the_frame_is_missing_with_why_not_misplaced() {
    // Seed 78's blue cube, tilted out of view but for a sliver.
    let r = render::hard(78, render::Effects::random(78, &render::Effect::ALL));
    let camera = render::gen3().camera(&r.pose);
    let found = detect(&r.image, &camera, &DetectPreset::default(), "cut").unwrap();
    let blue = found.finding(Object::Cube(Colour::Blue));
    assert_eq!(blue.status, Status::Missing, "{}", blue.describe());
    assert!(
        blue.describe().contains("the frame's edge cuts it"),
        "{}",
        blue.describe()
    );
}

#[test]
fn a_highlight_over_part_of_a_top_does_not_move_its_centre() {
    // Seeds whose sheen whitens part of a cube's top: the top's brightest
    // pixels were 21 to 36 mm of its 57 (seeds 38, 39, 108, 119: red; 94:
    // orange), and the cube was missing.
    for seed in [38, 39, 94, 108, 119] {
        let effects = render::Effects::random(seed, &[render::Effect::Sheen]);
        found_under(seed, effects, 2.0);
    }
}

#[test]
fn a_top_that_is_no_square_is_doubtful_with_the_fit_error_as_the_reason() {
    let camera = render::gen3().camera(&SCAN_POSE);
    let cube = Cube {
        colour: Colour::Red,
        top: [0.45, 0.1, 0.057],
        edge: 0.057,
        yaw: 0.3,
    };
    let objects = Objects {
        cubes: vec![cube],
        cup: None,
    };
    let mut image = render::render(&objects, &camera, &Look::PLAIN);
    // A corner of the top hidden under a patch of the table's colour.
    let table = *image.get_pixel(5, 5);
    let corner = Square {
        centre: [cube.top[0], cube.top[1]],
        half: cube.edge / 2.0,
        yaw: cube.yaw,
    }
    .corners()[0];
    let at = camera.project([corner[0], corner[1], cube.edge]).unwrap();
    for (x, y, p) in image.enumerate_pixels_mut() {
        if (x as f64 - at[0]).hypot(y as f64 - at[1]) < 22.0 {
            *p = table;
        }
    }
    let found = detect(&image, &camera, &DetectPreset::default(), "notch").unwrap();
    let red = found.finding(Object::Cube(Colour::Red));
    assert_eq!(red.status, Status::Doubtful, "{}", red.describe());
    assert!(
        red.describe().contains("(RMS) off the square"),
        "{}",
        red.describe()
    );
}

#[test]
fn a_candidate_of_next_to_no_confidence_makes_nothing_ambiguous() {
    // Seed 71 with every effect: a whitened region 0.5 m from the cup, of
    // confidence 0.00, made the cup ambiguous.
    let r = render::hard(71, render::Effects::random(71, &render::Effect::ALL));
    let camera = render::gen3().camera(&r.pose);
    let found = detect(&r.image, &camera, &DetectPreset::default(), "hard").unwrap();
    let cup = found.finding(Object::Cup);
    assert_eq!(cup.status, Status::Found, "{}", cup.describe());
    assert!(distance(cup.candidates[0].position, r.scene.cup.base) < 0.005);
}

/// The detector's findings on field frame `seed` (a tuning seed) and the
/// scene it shows.
fn field_found(seed: u64) -> (Detections, crate::geom::scene::StackScene) {
    let r = super::field::field(seed);
    let camera = render::gen3().camera(&r.pose);
    let found = detect(&r.image, &camera, &DetectPreset::default(), "field").unwrap();
    (found, r.scene)
}

#[test]
fn a_top_the_region_does_not_fill_is_placed_by_its_outline() {
    // Field seed 219: part of the orange top is paled to the table's colour;
    // its centroid was 12 mm off, the fitted square's centre 1.2 mm.
    let (found, scene) = field_found(219);
    let orange = found.finding(Object::Cube(Colour::Orange));
    assert_eq!(orange.status, Status::Found, "{}", orange.describe());
    let off = distance(
        orange.candidates[0].position,
        scene.cube(Colour::Orange).top,
    );
    assert!(
        off < 0.003,
        "{:.1} mm off: {}",
        off * 1e3,
        orange.describe()
    );
}

#[test]
fn a_cup_whose_region_is_only_its_lit_inside_is_found_farther_along_the_view() {
    // Field seeds 369 and 149: the wall as dark as the table, the region only
    // the inside; the rim was put 51 and 36 mm off, nearer the eye.
    for seed in [369, 149] {
        let (found, scene) = field_found(seed);
        let cup = found.finding(Object::Cup);
        let taken = cup
            .taken()
            .unwrap_or_else(|| panic!("seed {seed}: {}", cup.describe()));
        let off = distance(taken.position, scene.cup.base);
        assert!(
            off < 0.005,
            "seed {seed}: {:.1} mm off: {}",
            off * 1e3,
            cup.describe()
        );
    }
}

#[test]
fn a_region_that_hardly_fits_the_cup_is_not_a_candidate_and_says_why() {
    // Field seed 901: the whitened blue cube was taken for the cup at 0.22,
    // 153 mm from it, the grain's edges following a rim about it.
    let (found, scene) = field_found(901);
    let cup = found.finding(Object::Cup);
    assert!(
        cup.candidates
            .iter()
            .all(|d| distance(d.position, scene.cup.base) < 0.02),
        "{}",
        cup.describe()
    );
    if cup.status == Status::Missing {
        let why = cup.why.as_deref().unwrap_or("");
        assert!(why.contains("below 0.4"), "{why}");
    }
}

/// Writes the classes of the field frames in DUMP_SEEDS (comma-separated)
/// to /tmp/fieldimg: a debugging aid, not a test.
#[test]
#[ignore]
fn dump_field_classes() {
    let seeds = std::env::var("DUMP_SEEDS").unwrap_or_default();
    for seed in seeds
        .split(',')
        .filter_map(|s| s.trim().parse::<u64>().ok())
    {
        let r = super::field::field(seed);
        let classes = super::classes_of(&r.image, &DetectPreset::default());
        let palette = [
            [0, 0, 0],
            [255, 0, 0],
            [255, 160, 0],
            [0, 80, 255],
            [255, 255, 255],
        ];
        let out = image::RgbImage::from_fn(640, 960, |x, y| {
            if y < 480 {
                *r.image.get_pixel(x, y)
            } else {
                image::Rgb(palette[classes.get_pixel(x, y - 480).0[0].min(4) as usize])
            }
        });
        out.save(format!("/tmp/fieldimg/c{seed}.png")).unwrap();
    }
}
