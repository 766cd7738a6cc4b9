//! The `ibcdmp rollout` command, run as a binary.

use assert_cmd::Command;
use serde_json::Value;
use std::io::Write;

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

fn csv(text: &str) -> tempfile::NamedTempFile {
    let mut f = tempfile::NamedTempFile::new().unwrap();
    f.write_all(text.as_bytes()).unwrap();
    f
}

#[test]
fn zero_rollout_json_has_every_field() {
    let v = json(&["rollout", "--zero", "--json"]);
    for key in [
        "preset",
        "formulation",
        "steps",
        "positions",
        "velocities",
        "actions",
        "rewards",
        "l_ar",
        "return",
        "final_error",
        "collided",
        "terminated_early",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    let n = v["steps"].as_u64().unwrap() as usize;
    assert_eq!(n, 250);
    assert_eq!(v["positions"].as_array().unwrap().len(), n + 1);
    assert_eq!(v["velocities"].as_array().unwrap().len(), n + 1);
    assert_eq!(v["actions"].as_array().unwrap().len(), n);
    assert_eq!(v["rewards"].as_array().unwrap().len(), n);
    assert_eq!(v["positions"][0], serde_json::json!([0.0, 0.0, 0.05]));
    let sum: f64 = v["rewards"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r.as_f64().unwrap())
        .sum();
    assert!((v["l_ar"].as_f64().unwrap() + (1.0 - sum).ln()).abs() < 1e-9);
}

#[test]
fn the_first_step_follows_eq_8_by_hand() {
    // Reference formulation, L2 gain: x1 = x0 (old velocity is 0); xd1 = dt * xdd0, with
    // xdd0 = tau*Ka*Kb*(g - x0) + 1 * ||g - x0|| * f.
    let actions = csv(&"1,-2,0.5\n".repeat(250));
    let v = json(&[
        "rollout",
        "--actions",
        actions.path().to_str().unwrap(),
        "--json",
        "--goal",
        "0.3,0.4,0.05",
        "--obstacle",
        "0.9,0.9,0.16",
    ]);
    let gain = 0.5;
    let f = [1.0, -2.0, 0.5];
    let e = [0.3, 0.4, 0.0];
    for d in 0..3 {
        let xdd = 0.25 * 12.0 * e[d] + gain * f[d];
        let got = v["velocities"][1][d].as_f64().unwrap();
        assert!((got - 0.02 * xdd).abs() < 1e-12, "axis {d}: {got}");
        assert_eq!(v["positions"][1][d], v["positions"][0][d]);
    }
}

#[test]
fn actions_are_clipped_to_the_limit() {
    let actions = csv(&format!("fx,fy,fz\n{}", "9,-9,3\n".repeat(250)));
    let v = json(&[
        "rollout",
        "--actions",
        actions.path().to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(v["actions"][0], serde_json::json!([5.0, -5.0, 3.0]));
}

#[test]
fn both_formulations_and_the_released_code_reading() {
    let paper = json(&["rollout", "--zero", "--json"]);
    let code = json(&["rollout", "--zero", "--json", "--preset", "reference-code"]);
    assert_eq!(paper["formulation"], "reference");
    assert_eq!(code["preset"], "reference-code");
    // The released code ends the episode at the goal.
    assert_eq!(code["terminated_early"], true);
    assert!(code["steps"].as_u64().unwrap() < 250);
    let text = std::fs::read_to_string("presets/paper.toml")
        .unwrap()
        .replace("formulation = \"reference\"", "formulation = \"paper\"");
    let literal = csv(&text);
    let v = json(&[
        "rollout",
        "--zero",
        "--json",
        "--preset",
        literal.path().to_str().unwrap(),
    ]);
    assert_eq!(v["formulation"], "paper");
    assert!(v["final_error"].as_f64().unwrap() < 0.01);
}

fn fails_with(args: &[&str], needle: &str) {
    let out = ibcdmp().args(args).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "{args:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(needle), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

#[test]
fn bad_input_is_a_one_line_error_with_exit_code_2() {
    let short = csv("1,2,3\n");
    fails_with(
        &["rollout", "--actions", short.path().to_str().unwrap()],
        "expected at least 250",
    );
    let nan = csv(&format!("{}1,NaN,3\n", "1,2,3\n".repeat(5)));
    fails_with(
        &["rollout", "--actions", nan.path().to_str().unwrap()],
        "line 6",
    );
    let cols = csv("1,2,3\n1,2,3,4\n");
    fails_with(
        &["rollout", "--actions", cols.path().to_str().unwrap()],
        "line 2: 4 columns, expected 3",
    );
    let junk = csv("1,2,3\n1,abc,3\n");
    fails_with(
        &["rollout", "--actions", junk.path().to_str().unwrap()],
        "\"abc\"",
    );
    fails_with(&["rollout", "--zero", "--goal", "1,2"], "--goal");
    fails_with(&["rollout", "--zero", "--start", "0,inf,0"], "finite");
    fails_with(
        &["rollout", "--zero", "--preset", "/no/such.toml"],
        "/no/such.toml",
    );
    fails_with(&["rollout", "--actions", "/no/such.csv"], "/no/such.csv");
    let bad = csv("name = 3\n");
    fails_with(
        &[
            "rollout",
            "--zero",
            "--preset",
            bad.path().to_str().unwrap(),
        ],
        "preset",
    );
}
