//! `ibcdmp optimise` and the path metrics of `ibcdmp eval`.

use assert_cmd::Command;
use serde_json::Value;

fn ibcdmp(args: &[&str]) -> std::process::Output {
    Command::cargo_bin("ibcdmp")
        .unwrap()
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn the_optimiser_is_deterministic_and_beats_zero_forces() {
    let run = || {
        let o = ibcdmp(&["optimise", "--iterations", "8", "--seed", "3", "--json"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let mut v: Value = serde_json::from_slice(&o.stdout).unwrap();
        v.as_object_mut().unwrap().remove("seconds");
        v
    };
    let a = run();
    assert_eq!(a, run());
    let zero = ibcdmp(&["rollout", "--zero", "--json"]);
    let zero: Value = serde_json::from_slice(&zero.stdout).unwrap();
    let best = a["episode"]["l_ar"].as_f64().unwrap();
    assert!(best > zero["l_ar"].as_f64().unwrap() + 1.0, "{best}");
    assert_eq!(a["rollouts"], 8 * 96);
    assert!(a["metrics"]["length_ratio"].as_f64().unwrap() >= 1.0);
    let history = a["l_ar_history"].as_array().unwrap();
    assert_eq!(history.len(), 8);
}

#[test]
fn bad_optimiser_settings_are_one_line_errors() {
    for args in [
        &["optimise", "--basis", "1"][..],
        &["optimise", "--iterations", "0"],
        &["optimise", "--goal", "0.3,0.2"],
    ] {
        let o = ibcdmp(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
}

#[test]
fn eval_reports_path_metrics_and_the_optimality_gap() {
    let o = ibcdmp(&[
        "eval",
        "--policy",
        "data/policies/ibc-paper.json",
        "--episodes",
        "4",
        "--gap-scenes",
        "2",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["paths"].as_array().unwrap().len(), 4);
    for key in [
        "length_ratio",
        "highest_point",
        "outside_region",
        "peak_speed",
        "peak_acceleration",
    ] {
        assert!(v["paths_mean"][key].as_f64().unwrap().is_finite(), "{key}");
        assert!(v["fixed_path"][key].as_f64().unwrap().is_finite(), "{key}");
    }
    let gap = &v["optimality_gap"];
    assert_eq!(gap["scenes"], 2);
    // The optimiser is the upper anchor: it beats the policy on the fixed goal.
    assert!(gap["fixed"].as_f64().unwrap() > 0.0, "{gap}");
}
