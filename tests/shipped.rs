//! What a fresh clone ships: presets, the synthetic demonstration set and the policies.

mod common;

use assert_cmd::Command;
use common::ibcdmp;
use ibc_dmp::rl::config::Preset;
use ibc_dmp::rl::policy::{Policy, Shipped};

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
    let (ok, out, err) = ibcdmp([
        "rollout",
        "--json",
        "--policy",
        "data/policies/ibc-paper.json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["collided"], false);
    assert!(v["final_error"].as_f64().unwrap() < 0.01);
    // Better than the f = 0 baseline of about -7.8 on this scene.
    assert!(v["l_ar"].as_f64().unwrap() > -7.0);
}

#[test]
fn every_shipped_policy_is_what_its_name_says() {
    for shipped in Shipped::ALL {
        let policy = shipped.load();
        assert_eq!(policy.agent, shipped.agent(), "{}", shipped.path());
        assert_eq!(policy.episode, 500, "{}", shipped.path());
        assert_eq!(Shipped::by_name(shipped.name()), Some(shipped));
    }
    assert_eq!(Policy::shipped(), Shipped::Paper.load());
    // The robot policy plans with the shipped robot preset (it is one seed of the robot study).
    assert_eq!(
        Shipped::Robot.load().preset,
        Preset::shipped("robot").unwrap()
    );
    assert_eq!(
        Shipped::Stack.load().preset,
        Preset::shipped("stack").unwrap()
    );
    assert_eq!(Shipped::STACKING, Shipped::Stack);
}

#[test]
fn the_robot_policy_flies_short_low_paths() {
    let (ok, out, err) = ibcdmp(["eval", "--policy", "robot", "--seed", "1", "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let paths = &v["paths_mean"];
    assert!(paths["length_ratio"].as_f64().unwrap() < 1.35, "{paths}");
    assert!(paths["highest_point"].as_f64().unwrap() < 0.25, "{paths}");
}
