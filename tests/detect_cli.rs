//! `ibcdmp detect`: a rendered scene's cubes and cup printed within the
//! target error, its scene file accepted by `ibcdmp stack`; bad frames and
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
    ] {
        let (ok, _, err) = ibcdmp(&args);
        assert!(!ok, "{args:?}");
        assert!(
            err.contains(expected) && err.lines().count() == 1,
            "{args:?}: {err}"
        );
    }
}
