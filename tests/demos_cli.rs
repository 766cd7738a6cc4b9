//! The `ibcdmp demos` commands, run as a binary.

use assert_cmd::Command;
use serde_json::Value;
use std::path::Path;

fn ibcdmp() -> Command {
    Command::cargo_bin("ibcdmp").unwrap()
}

fn json(args: &[&str]) -> Value {
    let out = ibcdmp().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Runs a command that must fail: exit code 2 and a one-line `error: ...`.
fn error(args: &[&str]) -> String {
    let out = ibcdmp().args(args).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "{args:?} did not fail with 2");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(err.starts_with("error: "), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    err
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn stats_of_the_shipped_set_match_table_one_and_say_synthetic() {
    let out = ibcdmp().args(["demos", "stats"]).output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("SYNTHETIC"), "{text}");
    assert!(text.contains("Table I"), "{text}");

    let v = json(&["demos", "stats", "--json"]);
    assert_eq!(v["trials"], 544);
    assert_eq!(v["synthetic"], true);
    let paper = [
        ("length", 0.4526, 0.1779),
        ("max_speed", 1.1667, 0.2787),
        ("avg_speed", 0.5793, 0.1316),
    ];
    for (key, mean, std) in paper {
        let got = &v["before"][key];
        for (field, want) in [("mean", mean), ("std", std)] {
            let g = got[field].as_f64().unwrap();
            assert!(
                (g - want).abs() <= 0.1 * want,
                "{key}.{field}: {g} vs {want}"
            );
        }
        assert!(got["range"].as_f64().unwrap() > 0.0);
    }
    let after = &v["after"];
    assert!((after["avg_speed"]["mean"].as_f64().unwrap() - 0.2).abs() < 1e-9);
    assert!(after["avg_speed"]["std"].as_f64().unwrap() < 1e-9);
    assert_eq!(after["length"], v["before"]["length"]);
}

#[test]
fn build_gives_a_demo_buffer_in_range_and_round_trips_binary_and_csv() {
    let dir = tempfile::tempdir().unwrap();
    let bin = dir.path().join("demo.buf");
    let v = json(&["demos", "build", "--out", s(&bin), "--json"]);
    let n = v["transitions"].as_u64().unwrap();
    assert_eq!(v["trials"], 544);
    assert!((100_000..=150_000).contains(&n), "{n}");
    assert!(v["clipped"].as_u64().unwrap() <= n);
    let mean = v["tracking_error"]["mean"].as_f64().unwrap();
    let max = v["tracking_error"]["max"].as_f64().unwrap();
    assert!(mean > 0.0 && mean <= max, "{mean} {max}");
    assert_eq!(v["synthetic"], true);
    let loaded = ibc_dmp::rl::demo::load_transitions(&bin).unwrap();
    assert_eq!(loaded.len() as u64, n);

    // The CSV on request, and its import back, give the same transitions.
    let csv = dir.path().join("demo.csv");
    json(&["demos", "build", "--out", s(&csv), "--json"]);
    let imported = json(&["demos", "import", s(&csv), "--json"]);
    assert_eq!(imported["transitions"].as_u64().unwrap(), n);
    let again = dir.path().join("again.buf");
    json(&["demos", "import", s(&csv), "--out", s(&again), "--json"]);
    assert_eq!(ibc_dmp::rl::demo::load_transitions(&again).unwrap(), loaded);
}

#[test]
fn synth_writes_a_set_that_stats_and_build_read() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("mine.csv");
    let o = ibcdmp()
        .args([
            "demos",
            "synth",
            "--trials",
            "30",
            "--seed",
            "5",
            "--out",
            s(&out),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("SYNTHETIC"));
    assert!(dir.path().join("mine.trials.csv").exists());
    let v = json(&["demos", "stats", s(&out), "--json"]);
    assert_eq!(v["trials"], 30);
    assert_eq!(v["synthetic"], true);
    let b = json(&[
        "demos",
        "build",
        s(&out),
        "--json",
        "--preset",
        "reference-code",
    ]);
    assert_eq!(b["trials"], 30);
    assert_eq!(b["preset"], "reference-code");
    // The same seed gives the same file.
    let other = dir.path().join("other.csv");
    ibcdmp()
        .args([
            "demos",
            "synth",
            "--trials",
            "30",
            "--seed",
            "5",
            "--out",
            s(&other),
        ])
        .assert()
        .success();
    assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&other).unwrap());
}

#[test]
fn a_bad_trial_is_reported_and_a_bad_file_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let traj = dir.path().join("h.csv");
    let mut text = String::from("trial,t,x,y,z\n");
    for id in [1, 2] {
        for i in 0..40 {
            let s = i as f64 / 39.0;
            let z = if id == 2 && i == 7 {
                "NaN".to_string()
            } else {
                "0.05".to_string()
            };
            text += &format!("{id},{},{},{},{z}\n", i as f64 / 100.0, 0.3 * s, 0.3 * s);
        }
    }
    std::fs::write(&traj, &text).unwrap();
    std::fs::write(
        dir.path().join("h.trials.csv"),
        "trial,goal_x,goal_y,goal_z,obstacle_x,obstacle_y,obstacle_z\n\
         1,0.3,0.3,0.05,0.2,0.1,0.07\n2,0.3,0.3,0.05,0.2,0.1,0.07\n",
    )
    .unwrap();
    let v = json(&["demos", "stats", s(&traj), "--json"]);
    assert_eq!(v["trials"], 1);
    assert_eq!(v["synthetic"], false);
    let reason = v["skipped"][0]["reason"].as_str().unwrap();
    assert!(
        reason.contains("NaN") && reason.contains("line 49"),
        "{reason}"
    );
    let text_out = ibcdmp()
        .args(["demos", "build", s(&traj)])
        .output()
        .unwrap();
    let shown = String::from_utf8_lossy(&text_out.stdout);
    assert!(
        shown.contains("skipped 1 trials") && shown.contains("trial 2"),
        "{shown}"
    );

    // Bad files: each a one-line error naming the file.
    let junk = dir.path().join("junk.csv");
    std::fs::write(&junk, "trial,t,x,y,z\n1,0,0,0\n").unwrap();
    let e = error(&["demos", "stats", s(&junk)]);
    assert!(e.contains("junk.trials.csv (the per-trial table of"), "{e}");
    assert_eq!(e.matches("os error 2").count(), 1, "{e}");
    std::fs::write(dir.path().join("junk.trials.csv"), "").unwrap();
    let e = error(&["demos", "stats", s(&junk)]);
    assert!(
        e.contains("junk.csv line 2") && e.contains("4 fields, expected 5"),
        "{e}"
    );
    let e = error(&["demos", "stats", "/nonexistent/none.csv"]);
    assert!(e.contains("/nonexistent/none.csv"), "{e}");
    let empty = dir.path().join("empty.csv");
    std::fs::write(&empty, "").unwrap();
    std::fs::write(dir.path().join("empty.trials.csv"), "").unwrap();
    assert!(error(&["demos", "build", s(&empty)]).contains("empty"));
}

#[test]
fn import_rejects_malformed_transition_files() {
    let dir = tempfile::tempdir().unwrap();
    let row = |done: &str| format!("{}{done}\n", "0.1,".repeat(24));
    let cases = [
        (
            "short.csv",
            format!("{}{}", row("0"), "0.1,0.2\n"),
            "2 columns, expected 25",
        ),
        ("nan.csv", row("0").replacen("0.1", "NaN", 1), "finite"),
        ("done.csv", row("2"), "done is 2"),
        ("empty.csv", String::new(), "no transitions"),
        (
            "bytes.csv",
            "\u{0}\u{1}garbage,,,\n".repeat(1000),
            "bytes.csv",
        ),
    ];
    for (name, text, want) in cases {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        let e = error(&["demos", "import", s(&path)]);
        assert!(e.contains(name) && e.contains(want), "{e}");
    }
    let ok = dir.path().join("ok.csv");
    std::fs::write(&ok, format!("{}{}", row("0"), row("1"))).unwrap();
    let v = json(&["demos", "import", s(&ok), "--json"]);
    assert_eq!(
        (v["transitions"].as_u64(), v["done"].as_u64()),
        (Some(2), Some(1))
    );
}

#[test]
fn build_with_the_literal_formulation_reports_its_tracking_error() {
    let reference = json(&["demos", "build", "--json"]);
    let literal = json(&["demos", "build", "--json", "--formulation", "paper"]);
    assert_eq!(literal["formulation"], "paper");
    let r = reference["tracking_error_motion"]["mean"].as_f64().unwrap();
    let l = literal["tracking_error_motion"]["mean"].as_f64().unwrap();
    assert!(l > 2.0 * r, "literal {l} vs reference {r}");
}
