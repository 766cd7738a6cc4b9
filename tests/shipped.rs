//! What a fresh clone ships: presets, the synthetic demonstration set and the IBC-DMP policy.

use assert_cmd::Command;

#[test]
fn the_main_job_runs_on_embedded_defaults_from_any_directory() {
    let tmp = tempfile::tempdir().unwrap();
    let out = Command::cargo_bin("ibcdmp")
        .unwrap()
        .current_dir(tmp.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("The shipped IBC-DMP policy (500 training episodes"),
        "{text}"
    );
}

#[test]
fn the_shipped_policy_clears_the_fixed_goal_obstacle() {
    let out = Command::cargo_bin("ibcdmp")
        .unwrap()
        .args([
            "rollout",
            "--json",
            "--policy",
            "data/policies/ibc-paper.json",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["collided"], false);
    assert!(v["final_error"].as_f64().unwrap() < 0.01);
    // Better than the f = 0 baseline of about -7.8 on this scene.
    assert!(v["l_ar"].as_f64().unwrap() > -7.0);
}
