//! `ibcdmp bench`: the JSON it promises, and the wiring of `--pytorch` to the
//! PyTorch twin of the update (through a stand-in interpreter, since torch is
//! not part of the test machine).

use assert_cmd::Command;
use serde_json::Value;
use std::os::unix::fs::PermissionsExt;

fn bench(extra: &[&str]) -> std::process::Output {
    Command::cargo_bin("ibcdmp")
        .unwrap()
        .args([
            "bench",
            "--preset",
            "quick",
            "--updates",
            "20",
            "--episodes",
            "1",
        ])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn json_has_the_promised_rates() {
    let o = bench(&["--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    for key in [
        "full_update_ms",
        "updates_per_s",
        "env_steps_per_s",
        "episodes_per_s",
        "optimise_ms",
    ] {
        let x = v[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} missing: {v}"));
        assert!(x.is_finite() && x > 0.0, "{key} = {x}");
    }
    let ms = v["full_update_ms"].as_f64().unwrap();
    let per_s = v["updates_per_s"].as_f64().unwrap();
    assert!((ms * per_s - 1e3).abs() < 1e-6);
    assert!(v.get("pytorch").is_none());
}

/// An executable that answers as the PyTorch script does and records what it was given.
fn stand_in(dir: &std::path::Path, answer: &str) -> std::path::PathBuf {
    let path = dir.join("python");
    let script = format!(
        "#!/bin/sh\necho \"$@\" > '{args}'\ncat > '{stdin}'\n{answer}\n",
        args = dir.join("args").display(),
        stdin = dir.join("stdin").display(),
    );
    std::fs::write(&path, script).unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    path
}

#[test]
fn pytorch_gets_the_script_and_the_presets_sizes_and_gives_the_speedup() {
    let tmp = tempfile::tempdir().unwrap();
    let python = stand_in(
        tmp.path(),
        r#"echo '{"torch":"stand-in","full_update_ms":80.0,"full_update_ms_p10":70.0,"full_update_ms_p90":90.0}'"#,
    );
    let o = bench(&["--json", "--pytorch", python.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["pytorch"]["torch"], "stand-in");
    let ours = v["full_update_ms"].as_f64().unwrap();
    let speedup = v["speedup_vs_pytorch"].as_f64().unwrap();
    assert!((speedup - 80.0 / ours).abs() < 1e-9 * speedup);

    // The quick preset's networks and batches (critic 45+5, actor 10+50, 4000 demos).
    let args = std::fs::read_to_string(tmp.path().join("args")).unwrap();
    assert_eq!(
        args.trim(),
        "- --json --updates 20 --actor-hidden 32,32 --critic-hidden 32,32 --batches 45,5,10,50 --buffer 4000"
    );
    let script = std::fs::read_to_string(tmp.path().join("stdin")).unwrap();
    assert!(script.contains("torch.set_num_threads(1)"));
}

#[test]
fn a_bad_interpreter_is_a_one_line_error() {
    let o = bench(&["--pytorch", "/nonexistent/python"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--pytorch /nonexistent/python: cannot start it"),
        "{err}"
    );

    let tmp = tempfile::tempdir().unwrap();
    let python = stand_in(
        tmp.path(),
        "echo 'ModuleNotFoundError: No module named torch' >&2; exit 1",
    );
    let o = bench(&["--pytorch", python.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("No module named torch"), "{err}");

    let python = stand_in(tmp.path(), "echo 'not json'");
    let o = bench(&["--pytorch", python.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("expected one JSON line"), "{err}");
}

#[test]
fn the_console_bench_reports_both_speeds_and_the_frame_rate() {
    let o = Command::cargo_bin("ibcdmp")
        .unwrap()
        .args(["bench", "--console", "--preset", "quick", "--episodes", "3"])
        .args(["--repeats", "1", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    for key in [
        "episodes_per_s_headless",
        "episodes_per_s_console",
        "frames_per_s",
        "frame_ms_median",
        "console_cpu_share",
    ] {
        let x = v[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} missing: {v}"));
        assert!(x.is_finite() && x > 0.0, "{key} = {x}");
    }
    assert_eq!(v["runs"], 2);
    assert_eq!(v["phases"].as_array().unwrap().len(), 2);
    assert!(v["console_cost"].as_f64().unwrap().is_finite());
}

#[test]
fn zero_console_repeats_are_an_error() {
    let o = Command::cargo_bin("ibcdmp")
        .unwrap()
        .args(["bench", "--console", "--repeats", "0"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--repeats 0"), "{err}");
}

/// Without the peers' Python the bench still measures ours and says, per peer, why not theirs.
#[test]
fn peers_without_their_python_are_reported_unavailable_and_ours_measured() {
    let o = bench(&["--json", "--peers", "/nonexistent/python"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["threads"], 1);
    assert!(v["sgemm_gflops"].as_f64().unwrap() > 0.0);
    let rows = v["rows"].as_array().unwrap();
    let tasks: Vec<&str> = rows.iter().map(|r| r["task"].as_str().unwrap()).collect();
    assert_eq!(tasks, ["probe", "outcome_map", "update", "detection"]);
    for row in rows {
        assert!(row["ours_ms"].as_f64().unwrap() > 0.0, "{row}");
        assert_eq!(row["peer"]["status"], "unavailable", "{row}");
        let why = row["peer"]["why"].as_str().unwrap();
        assert!(why.contains("cannot start /nonexistent/python"), "{why}");
    }
    assert!(rows[1]["ours_over_floor"].as_f64().unwrap() > 0.0);
    assert!(v.get("numpy_check").is_none());
    assert!(v.get("opencv_agreement").is_none());
}

/// A stand-in for a Python with OpenCV: it says its version, copies the
/// script it is given, answers its untimed pass with no object found in
/// `frames` frames, then `per_pass` for each line `pass` it reads.
fn opencv_stand_in(dir: &std::path::Path, frames: usize, per_pass: &str) -> std::path::PathBuf {
    let path = dir.join("python");
    let found = vec!["[null,null,null,null]"; frames].join(",");
    let script = format!(
        "#!/bin/sh\n\
         if [ \"$1\" = -c ]; then echo 9.9.9; exit 0; fi\n\
         echo \"$@\" > '{args}'\n\
         cp \"$1\" '{copy}'\n\
         echo '{{\"found\":[{found}]}}'\n\
         while read line; do\n\
         [ \"$line\" = pass ] || exit 3\n\
         {per_pass}\n\
         done\n",
        args = dir.join("args").display(),
        copy = dir.join("script.py").display(),
    );
    std::fs::write(&path, script).unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    path
}

/// `bench --detect --peers`: one peer process for all passes, each pair a
/// pass of ours and one of its, each pair's ratio of medians.
#[test]
fn detection_beside_opencv_is_timed_pass_by_pass_in_pairs() {
    let tmp = tempfile::tempdir().unwrap();
    let times = vec!["1000.0"; 20].join(",");
    let python = opencv_stand_in(
        tmp.path(),
        20,
        &format!("echo '{{\"times_ms\":[{times}]}}'"),
    );
    let o = bench(&["--json", "--detect", "--peers", python.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["opencv_version"], "9.9.9");
    assert_eq!(v["opencv_ms"], 1000.0);
    let ours = v["ours_ms"].as_f64().unwrap();
    assert!(ours > 0.0 && ours < 1000.0, "{v}");
    let p = &v["paired"];
    assert_eq!(
        (p["pairs"].as_u64(), p["frames_a_pass"].as_u64()),
        (Some(40), Some(20))
    );
    assert_eq!(p["ours_faster_in"], 40);
    let (p10, median, p90) = (
        p["p10"].as_f64().unwrap(),
        p["median"].as_f64().unwrap(),
        p["p90"].as_f64().unwrap(),
    );
    assert!(1.0 < p10 && p10 <= median && median <= p90, "{p}");
    // The stand-in found nothing: none of ours is within 20 mm of it.
    assert!(v["agreement"]["taken_by_ours"].as_u64().unwrap() > 0);
    assert_eq!(v["agreement"]["within"], 0);
    let args = std::fs::read_to_string(tmp.path().join("args")).unwrap();
    let args: Vec<&str> = args.split_whitespace().collect();
    assert!(
        args[0].ends_with("opencv_detect.py") && args[1] == "--input",
        "{args:?}"
    );
    assert!(args[2].ends_with("job.json"), "{args:?}");
    let script = std::fs::read_to_string(tmp.path().join("script.py")).unwrap();
    assert!(script.contains("cv2.setNumThreads(1)"));
}

/// A peer that ends mid-way, or none at all, is an error that says so.
#[test]
fn a_detection_peer_that_ends_or_is_missing_is_named_with_why() {
    let tmp = tempfile::tempdir().unwrap();
    let python = opencv_stand_in(
        tmp.path(),
        20,
        "echo 'cv2.error: out of memory' >&2; exit 4",
    );
    let o = bench(&["--detect", "--peers", python.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("the OpenCV script ended (exit status: 4) before a pass's times"),
        "{err}"
    );
    assert!(err.contains("cv2.error: out of memory"), "{err}");

    let python = opencv_stand_in(tmp.path(), 3, "exit 0");
    let o = bench(&["--detect", "--peers", python.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("found objects in 3 frames, expected 20"),
        "{err}"
    );

    let o = bench(&["--detect", "--peers", "/nonexistent/python"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--peers /nonexistent/python: no OpenCV: cannot start"),
        "{err}"
    );
}
