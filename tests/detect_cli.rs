//! `ibcdmp detect`: a rendered scene's cubes and cup printed within the
//! target error, its scene file accepted by `ibcdmp stack`; the hand-eye
//! offset of rendered frames recovered by `detect calibrate`; bad frames and
//! flags end non-zero with a one-line reason naming them.

mod common;

use common::ibcdmp;
use serde_json::Value;

#[test]
fn a_rendered_scene_is_detected_within_5_mm_and_stacks() {
    let tmp = tempfile::tempdir().unwrap();
    let frame = tmp.path().join("frame.png");
    let frame = frame.to_str().unwrap();
    let (ok, out, err) = ibcdmp(["detect", "render", "--seed", "6", "--out", frame, "--json"]);
    assert!(ok, "{err}");
    let truth: Value = serde_json::from_str(&out).unwrap();
    let pose = truth["pose"].as_str().unwrap();
    let scene = tmp.path().join("scene.json");
    let (ok, out, err) = ibcdmp([
        "detect",
        frame,
        "--pose",
        pose,
        "--json",
        "--scene",
        scene.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let found: Value = serde_json::from_str(&out).unwrap();
    let findings = found["detections"]["findings"].as_array().unwrap();
    assert_eq!(findings.len(), 4);
    let near = |a: &Value, b: &Value| {
        let d: f64 = (0..2)
            .map(|k| (a[k].as_f64().unwrap() - b[k].as_f64().unwrap()).powi(2))
            .sum();
        d.sqrt()
    };
    for (k, f) in findings.iter().take(3).enumerate() {
        assert_eq!(f["status"], "found", "{f}");
        let cube = &truth["scene"]["cubes"][k];
        assert_eq!(f["object"]["colour"], cube["colour"]);
        let d = &f["candidates"][0];
        assert!(near(&d["position"], &cube["top"]) < 0.005, "{d} vs {cube}");
        assert!(d["pixels"].as_u64().unwrap() > 0 && d["outline"].as_array().unwrap().len() == 4);
    }
    assert_eq!(findings[3]["status"], "found");
    assert!(
        near(
            &findings[3]["candidates"][0]["position"],
            &truth["scene"]["cup"]["base"]
        ) < 0.005
    );
    // The scene file it wrote plans like any other.
    let runs = tmp.path().join("run");
    let (ok, out, err) = ibcdmp([
        "stack",
        "--scene",
        scene.to_str().unwrap(),
        "--out",
        runs.to_str().unwrap(),
        "--json",
    ]);
    assert!(ok, "{err}");
    let report: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(report["trajectories"].as_array().unwrap().len(), 6);
    // And in words.
    let (ok, out, _) = ibcdmp(["detect", frame, "--pose", pose]);
    assert!(ok);
    assert!(
        out.contains("red cube: (") && out.contains("cup: (") && out.contains("every object found"),
        "{out}"
    );
    // Issue 32: it ends with the next command.
    let last = out.trim_end().lines().last().unwrap();
    assert!(last.starts_with("next: add --scene OUT.json"), "{out}");
    let (ok, out, _) = ibcdmp([
        "detect",
        frame,
        "--pose",
        pose,
        "--scene",
        scene.to_str().unwrap(),
    ]);
    assert!(ok);
    let last = out.trim_end().lines().last().unwrap();
    assert!(
        last.starts_with(&format!("next: ibcdmp stack --scene {}", scene.display())),
        "{out}"
    );
}

#[test]
fn bad_frames_and_flags_are_one_line_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let pose = "0.425,0.125,0.8,180,0,90";
    let garbage = tmp.path().join("garbage.png");
    std::fs::write(&garbage, b"\x89PNG\r\n\x1a\nnot really").unwrap();
    let g = garbage.to_str().unwrap();
    // Issue 21: focal lengths of about a pixel panicked in the detector.
    let tiny = tmp.path().join("tiny.toml");
    std::fs::write(
        &tiny,
        "[intrinsics]\nwidth = 640\nheight = 480\nfx = 1.2\nfy = 1.2\ncx = 320\ncy = 240\n",
    )
    .unwrap();
    let tiny = tiny.to_str().unwrap();
    // Issue 21: a FIFO blocked `detect` forever.
    let fifo = tmp.path().join("frame.png");
    assert!(std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let fifo = fifo.to_str().unwrap();
    for (args, expected) in [
        (
            vec!["detect", g, "--pose", pose, "--camera", tiny],
            "fx 1.2 px gives a field of view of 179.6 deg across 640 px",
        ),
        (
            vec!["detect", fifo, "--pose", pose],
            "a FIFO, not a regular file",
        ),
        (
            vec!["detect", "render", "--out", "/proc/frame.gif"],
            "expected a name ending .png or .jpg",
        ),
        (vec!["detect", g, "--pose", pose], "garbage.png"),
        (
            vec!["detect", "/nonexistent.png", "--pose", pose],
            "/nonexistent.png",
        ),
        (vec!["detect", g], "--pose"),
        (vec!["detect", g, "--pose", "1,2,3"], "six"),
        (
            vec!["detect", g, "--pose", pose, "--camera", "/nonexistent.toml"],
            "gen3-640x480",
        ),
        (vec!["detect", "measure", "--n", "0"], "--n 0"),
        (
            vec!["detect", "measure", "--n", "1", "--effects", "glare"],
            "--effects `glare`: expected `all` or some of sheen, cast",
        ),
        (
            vec![
                "detect",
                "render",
                "--out",
                "/tmp/never.png",
                "--sheen",
                "2",
            ],
            "--sheen 2: expected 0 to 1",
        ),
        (
            vec!["detect", "render", "--out", "/tmp/never.png", "--jpeg", "0"],
            "--jpeg 0: expected a quality of 1 to 100",
        ),
        (
            vec![
                "detect",
                "render",
                "--out",
                "/tmp/never.png",
                "--cast",
                "-0.9",
            ],
            "--cast -0.9: expected -0.5 to 0.5",
        ),
        (
            vec![
                "detect", "measure", "--field", "held-out", "--seed", "0", "--n", "5",
            ],
            "--field --seed 0 --n 5: expected seeds 1 to 1000 of each set",
        ),
        (
            vec![
                "detect",
                "measure",
                "--field",
                "tuning",
                "--seed",
                "18446744073709551615",
                "--n",
                "2",
            ],
            "expected seeds 1 to 1000 of each set",
        ),
    ] {
        let (ok, _, err) = ibcdmp(&args);
        assert!(!ok, "{args:?}");
        assert!(
            err.contains(expected) && err.lines().count() == 1,
            "{args:?}: {err}"
        );
    }
}

/// Three cubes close together, measured by the operator (a scene file).
const CALIBRATION_SCENE: &str = r#"{
  "cubes": [
    {"colour": "red", "top": [0.38, 0.06, 0.057], "edge": 0.057, "yaw": 0.3},
    {"colour": "orange", "top": [0.47, 0.14, 0.057], "edge": 0.057, "yaw": -0.2},
    {"colour": "blue", "top": [0.37, 0.19, 0.045], "edge": 0.045, "yaw": 0.6}
  ],
  "cup": {"base": [0.56, -0.12, 0.0], "radius": 0.045, "height": 0.11},
  "goal": [0.3, 0.35, 0.0]
}"#;

/// Six tool poses with the camera (offset by HAND_EYE) looking at the cubes
/// from 0.5 to 0.7 m, tilted by up to 17 degrees and turned about the view by
/// up to 180 (src/detect/calibrate.rs's test poses).
const CALIBRATION_POSES: [&str; 6] = [
    "0.3612,0.1176,0.7280,178.397,-1.918,93.053",
    "0.2648,0.1651,0.6213,172.912,-11.878,33.807",
    "0.5250,-0.0035,0.5753,177.355,-17.395,152.289",
    "0.4387,0.3497,0.6643,165.215,-8.452,-25.749",
    "0.4413,-0.0865,0.6174,165.391,8.762,-147.450",
    "0.5730,0.2284,0.5151,166.344,-11.069,-84.581",
];
const HAND_EYE: &str = "0.01,0.06,-0.02,1.5,-2.0,3.0";

#[test]
fn rendered_frames_calibrate_the_hand_eye_within_1_mm_and_a_tenth_of_a_degree() {
    let tmp = tempfile::tempdir().unwrap();
    let at = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let scene = at("truth.json");
    std::fs::write(&scene, CALIBRATION_SCENE).unwrap();
    let mut frames = Vec::new();
    for (k, pose) in CALIBRATION_POSES.iter().enumerate() {
        let frame = at(&format!("frame{k}.png"));
        let seed = (k + 1).to_string();
        let (ok, out, err) = ibcdmp([
            "detect",
            "render",
            "--seed",
            &seed,
            "--scene",
            &scene,
            "--pose",
            pose,
            "--hand-eye",
            HAND_EYE,
            "--out",
            &frame,
        ]);
        assert!(ok, "{err}");
        assert!(
            out.contains("offset from the tool by 0.0100,0.0600,-0.0200,1.500,-2.000,3.000"),
            "{out}"
        );
        frames.push(frame);
    }
    let poses = at("poses.csv");
    std::fs::write(
        &poses,
        format!(
            "x,y,z,theta_x,theta_y,theta_z\n{}\n",
            CALIBRATION_POSES.join("\n")
        ),
    )
    .unwrap();
    let cal = at("cal.toml");
    let mut args = vec!["detect", "calibrate"];
    args.extend(frames.iter().map(String::as_str));
    args.extend(["--poses", &poses, "--truth", &scene, "--out", &cal]);
    let (ok, out, err) = ibcdmp(args.iter().copied().chain(["--json"]));
    assert!(ok, "{err}");
    let report: Value = serde_json::from_str(&out).unwrap();
    let fit = &report["fit"];
    assert_eq!(fit["cubes"], 18, "{fit}");
    assert_eq!(fit["frames"].as_array().unwrap().len(), 6);
    assert!(fit["rms_px"].as_f64().unwrap() < 1.0, "{fit}");
    // The file loads as any calibration and holds the offset.
    let written = ibc_dmp::detect::camera::Calibration::load(&cal).unwrap();
    let h = written.hand_eye.unwrap();
    let expected = [0.01, 0.06, -0.02, 1.5, -2.0, 3.0];
    for k in 0..3 {
        assert!((h.translation[k] - expected[k]).abs() < 1e-3, "{h:?}");
        assert!((h.rotation[k] - expected[3 + k]).abs() < 0.1, "{h:?}");
    }
    assert_eq!(written.intrinsics, ibc_dmp::detect::camera::GEN3_640X480);
    // A frame detected with it finds the cubes where they are.
    let (ok, out, err) = ibcdmp([
        "detect",
        &frames[3],
        "--pose",
        CALIBRATION_POSES[3],
        "--camera",
        &cal,
        "--json",
    ]);
    assert!(ok, "{err}");
    let found: Value = serde_json::from_str(&out).unwrap();
    let truth: Value = serde_json::from_str(CALIBRATION_SCENE).unwrap();
    for k in 0..3 {
        let p = &found["detections"]["findings"][k]["candidates"][0]["position"];
        let t = &truth["cubes"][k]["top"];
        let d = (0..2)
            .map(|i| (p[i].as_f64().unwrap() - t[i].as_f64().unwrap()).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(d < 0.002, "{p} vs {t}");
    }
    // And in words: the table and the expected error.
    let (ok, out, err) = ibcdmp(args.iter().copied());
    assert!(ok, "{err}");
    assert!(
        out.contains("hand-eye from 6 frames (18 cubes")
            && out.contains("residual px")
            && out.contains("expected detection error"),
        "{out}"
    );
    // Bad inputs: one line each, naming the input.
    let short = at("short.csv");
    std::fs::write(&short, format!("{}\n", CALIBRATION_POSES[..5].join("\n"))).unwrap();
    let nan = at("nan.csv");
    std::fs::write(
        &nan,
        format!("{}\n0,0,nan,180,0,90\n", CALIBRATION_POSES[..2].join("\n")),
    )
    .unwrap();
    let same = at("same.csv");
    std::fs::write(&same, format!("{}\n", [CALIBRATION_POSES[0]; 3].join("\n"))).unwrap();
    let three = [frames[0].as_str(), frames[0].as_str(), frames[0].as_str()];
    let two = [frames[0].as_str(), frames[1].as_str()];
    let bad = at("bad.toml");
    let two_poses = at("two.csv");
    std::fs::write(
        &two_poses,
        format!("{}\n", CALIBRATION_POSES[..2].join("\n")),
    )
    .unwrap();
    for (frames, poses, expected) in [
        (
            &frames.iter().map(String::as_str).collect::<Vec<_>>()[..],
            short.as_str(),
            "short.csv: 5 poses, expected one per frame (6)",
        ),
        (
            &three[..],
            nan.as_str(),
            "nan.csv line 3: column 3 is \"nan\", expected a finite number",
        ),
        (
            &three[..],
            same.as_str(),
            "the poses do not determine the hand-eye",
        ),
        (
            &two[..],
            two_poses.as_str(),
            "2 frames: expected at least 3",
        ),
    ] {
        let mut args = vec!["detect", "calibrate"];
        args.extend(frames);
        args.extend(["--poses", poses, "--truth", &scene, "--out", &bad]);
        let (ok, _, err) = ibcdmp(&args);
        assert!(!ok, "{args:?}");
        assert!(
            err.contains(expected) && err.lines().count() == 1,
            "{args:?}: {err}"
        );
    }
    assert!(!tmp.path().join("bad.toml").exists());
}

#[test]
fn a_hard_render_is_detected_and_its_effects_reported() {
    let tmp = tempfile::tempdir().unwrap();
    let frame = tmp.path().join("hard.jpg");
    let frame = frame.to_str().unwrap();
    let (ok, out, err) = ibcdmp([
        "detect",
        "render",
        "--seed",
        "6",
        "--effects",
        "cast,wood,noise",
        "--jpeg",
        "70",
        "--out",
        frame,
        "--json",
    ]);
    assert!(ok, "{err}");
    let truth: Value = serde_json::from_str(&out).unwrap();
    let effects = &truth["look"]["effects"];
    assert_eq!(effects["jpeg"], 70);
    assert!(
        effects["cast"].as_f64().unwrap() != 0.0 && effects["sheen"] == 0.0,
        "{effects}"
    );
    let pose = truth["pose"].as_str().unwrap();
    let (ok, out, err) = ibcdmp(["detect", frame, "--pose", pose]);
    assert!(ok, "{err}");
    assert!(out.contains("every object found"), "{out}");
    // The per-effect table has a row per effect, and one with none and one with all.
    let (ok, out, err) = ibcdmp(["detect", "measure", "--n", "1", "--per-effect"]);
    assert!(ok, "{err}");
    for row in [
        "none",
        "sheen",
        "cast",
        "wood",
        "defocus",
        "jpeg",
        "noise",
        "vignetting",
        "tilt",
        "all",
    ] {
        assert!(
            out.lines().any(|l| l.trim_start().starts_with(row)),
            "{row}: {out}"
        );
    }
}

#[test]
fn colours_fitted_on_a_render_detect_it_and_say_where_they_were_fitted() {
    let tmp = tempfile::tempdir().unwrap();
    let frame = tmp.path().join("site.png");
    let frame = frame.to_str().unwrap();
    let (ok, out, err) = ibcdmp([
        "detect", "render", "--seed", "11", "--cast", "0.2", "--wood", "0.8", "--out", frame,
        "--json",
    ]);
    assert!(ok, "{err}");
    let truth: Value = serde_json::from_str(&out).unwrap();
    let pose = truth["pose"].as_str().unwrap();
    let scene = tmp.path().join("truth.json");
    std::fs::write(&scene, truth["scene"].to_string()).unwrap();
    let preset = tmp.path().join("site.toml");
    let (ok, out, err) = ibcdmp([
        "detect",
        "colours",
        frame,
        "--scene",
        scene.to_str().unwrap(),
        "--pose",
        pose,
        "--out",
        preset.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(
        out.contains("red cube: hue") && out.contains("table: RGB"),
        "{out}"
    );
    let text = std::fs::read_to_string(&preset).unwrap();
    assert!(
        text.contains("site = ") && text.contains("site.png"),
        "{text}"
    );
    let (ok, out, err) = ibcdmp([
        "detect",
        frame,
        "--pose",
        pose,
        "--detect-preset",
        preset.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("every object found"), "{out}");
    // A pose that is not the frame's names what it cannot see, and writes nothing.
    let mut values: Vec<f64> = pose.split(',').map(|v| v.parse().unwrap()).collect();
    values[0] += 2.0;
    let elsewhere: Vec<String> = values.iter().map(|v| v.to_string()).collect();
    let (ok, _, err) = ibcdmp([
        "detect",
        "colours",
        frame,
        "--scene",
        scene.to_str().unwrap(),
        "--pose",
        &elsewhere.join(","),
        "--out",
        tmp.path().join("other.toml").to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("covers 0 px of the frame"), "{err}");
    assert!(!tmp.path().join("other.toml").exists());
    // Issue 35: --out naming the frame or the scene overwrote it with TOML and exited 0.
    let before = std::fs::read(&scene).unwrap();
    for target in [scene.to_str().unwrap(), frame] {
        let (ok, _, err) = ibcdmp([
            "detect",
            "colours",
            frame,
            "--scene",
            scene.to_str().unwrap(),
            "--pose",
            pose,
            "--out",
            target,
        ]);
        assert!(!ok && err.contains("it is fitted from"), "{err}");
    }
    assert_eq!(std::fs::read(&scene).unwrap(), before);
}
