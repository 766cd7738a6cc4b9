//! `ibcdmp stack`: nothing runs without --confirm; --confirm runs the plan on the
//! simulated arm and logs the confirmation; bad scenes and faults end non-zero
//! with a one-line reason.

use assert_cmd::Command;
use serde_json::Value;

fn stack(args: &[&str], out: &std::path::Path) -> (bool, Value, String) {
    let o = Command::cargo_bin("ibcdmp")
        .unwrap()
        .arg("stack")
        .args(args)
        .arg("--out")
        .arg(out)
        .arg("--json")
        .output()
        .unwrap();
    let report = serde_json::from_slice(&o.stdout).unwrap_or(Value::Null);
    (
        o.status.success(),
        report,
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

#[test]
fn without_confirm_it_plans_and_checks_and_sends_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let (ok, r, _) = stack(&["--scene", "data/scenes/clear.json"], tmp.path());
    assert!(ok);
    assert_eq!(r["status"], "planned");
    let t = r["trajectories"].as_array().unwrap();
    assert_eq!(t.len(), 6);
    assert!(t
        .iter()
        .all(|o| o["dispatched"] == false && o["refused"].is_null()));
    for f in ["scene.json", "plan.json", "report.json"] {
        assert!(tmp.path().join(f).exists(), "{f}");
    }
    assert!(!tmp.path().join("confirmations.jsonl").exists());
}

#[test]
fn with_confirm_it_runs_on_the_simulated_arm_and_logs_the_confirmation() {
    let tmp = tempfile::tempdir().unwrap();
    let (ok, r, err) = stack(
        &["--scene", "data/scenes/clear.json", "--confirm"],
        tmp.path(),
    );
    assert!(ok, "{err}");
    assert_eq!(r["status"], "done");
    for o in r["trajectories"].as_array().unwrap() {
        for key in [
            "from",
            "to",
            "reaching_error",
            "l_ar",
            "collided",
            "refused",
        ] {
            assert!(o.get(key).is_some(), "{key}");
        }
        assert!(o["reaching_error"].as_f64().unwrap() < 0.01);
    }
    let log = std::fs::read_to_string(tmp.path().join("confirmations.jsonl")).unwrap();
    let line: Value = serde_json::from_str(log.lines().next().unwrap()).unwrap();
    assert_eq!(line["revision"], r["revision"]);
}

#[test]
fn a_refused_plan_and_a_fault_end_non_zero_with_the_reason() {
    let tmp = tempfile::tempdir().unwrap();
    let (ok, r, err) = stack(
        &[
            "--scene",
            "data/scenes/refused.json",
            "--confirm",
            "--policy",
            "shipped",
            "--planner",
            "policy",
        ],
        tmp.path(),
    );
    assert!(!ok);
    assert_eq!(r["status"], "refused");
    assert!(err.contains("refused, nothing sent"), "{err}");
    assert!(r["trajectories"]
        .as_array()
        .unwrap()
        .iter()
        .all(|o| o["dispatched"] == false));

    // The refinement (the default planner) makes the same scene runnable.
    let tmp = tempfile::tempdir().unwrap();
    let (ok, r, err) = stack(
        &[
            "--scene",
            "data/scenes/refused.json",
            "--confirm",
            "--policy",
            "shipped",
        ],
        tmp.path(),
    );
    assert!(ok, "{err}");
    assert_eq!(r["status"], "done");
    let plan: Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("plan.json")).unwrap())
            .unwrap();
    let refined = plan["plan"]["trajectories"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|t| t["refined"].is_object())
        .count();
    assert!(refined > 0, "{plan}");

    let tmp = tempfile::tempdir().unwrap();
    let (ok, r, err) = stack(
        &[
            "--scene",
            "data/scenes/clear.json",
            "--confirm",
            "--sim-fault",
            "silent:4",
        ],
        tmp.path(),
    );
    assert!(!ok);
    assert_eq!(r["status"], "failed");
    assert!(err.contains("stopped in trajectory 4 of 6"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    let sent: Vec<bool> = r["trajectories"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o["dispatched"].as_bool().unwrap())
        .collect();
    assert_eq!(sent, [true, true, true, true, false, false]);
}

#[test]
fn bad_scenes_and_flags_are_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let (ok, _, err) = stack(&["--scene", "data/scenes/bad-cup-on-red.json"], tmp.path());
    assert!(!ok);
    assert!(err.contains("the red cube and the cup overlap"), "{err}");
    let junk = tmp.path().join("junk.json");
    std::fs::write(&junk, "{\"cubes\": 3").unwrap();
    let (ok, _, err) = stack(&["--scene", junk.to_str().unwrap()], tmp.path());
    assert!(!ok && err.contains("junk.json"), "{err}");
    // Issue 21: a yaw the arm would be sent as theta_z = inf is refused when read.
    let clear = std::fs::read_to_string("data/scenes/clear.json").unwrap();
    let huge_yaw = tmp.path().join("huge-yaw.json");
    std::fs::write(&huge_yaw, clear.replacen("-0.515", "1e308", 1)).unwrap();
    let (ok, _, err) = stack(&["--scene", huge_yaw.to_str().unwrap()], tmp.path());
    assert!(!ok, "{err}");
    assert!(
        err.contains("huge-yaw.json")
            && err.contains("red cube: yaw 1e308 rad, expected an angle from -pi to pi"),
        "{err}"
    );
    let (ok, _, err) = stack(&["--generate", "2", "--arm", "ur5"], tmp.path());
    assert!(!ok && err.contains("--arm ur5"), "{err}");
    let (ok, _, err) = stack(
        &["--generate", "2", "--sim-fault", "stop:9:0.5"],
        tmp.path(),
    );
    assert!(!ok && err.contains("expected 1 to 6"), "{err}");
}

/// Issue 21: a record that cannot be written (here report.json is a folder;
/// a full disk does the same) does not hide what the arm did: the outcome
/// is printed first, the poses were recorded as the arm moved, and the error
/// says the arm moved and what was not recorded.
#[test]
fn a_report_that_cannot_be_written_still_says_what_the_arm_did() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(tmp.path().join("report.json/in-the-way")).unwrap();
    let (ok, r, err) = stack(
        &["--scene", "data/scenes/clear.json", "--confirm"],
        tmp.path(),
    );
    assert!(!ok);
    assert_eq!(r["status"], "done", "the outcome is on stdout: {err}");
    assert!(
        err.contains("the arm moved: ")
            && err.contains("not recorded: cannot write")
            && err.contains("report.json"),
        "{err}"
    );
    let poses = std::fs::read_to_string(tmp.path().join("measured.jsonl")).unwrap();
    let last: Value = serde_json::from_str(poses.lines().last().unwrap()).unwrap();
    assert_eq!(last["trajectory"], 6, "{poses:.300}");
}
