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
        &[
            "--scene",
            "data/scenes/clear.json",
            "--confirm",
            "--yes",
            "--sim-speed",
            "max",
        ],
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
            "--yes",
            "--sim-speed",
            "max",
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
            "--yes",
            "--sim-speed",
            "max",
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
            "--yes",
            "--sim-speed",
            "max",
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
        &[
            "--scene",
            "data/scenes/clear.json",
            "--confirm",
            "--yes",
            "--sim-speed",
            "max",
        ],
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

/// Issue 32: `--confirm` with no terminal to ask on and no `--yes` is refused
/// before anything is planned or sent.
#[test]
fn confirm_without_a_terminal_or_yes_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let (ok, _, err) = stack(
        &["--scene", "data/scenes/clear.json", "--confirm"],
        tmp.path(),
    );
    assert!(!ok);
    assert!(
        err.contains("no terminal") && err.contains("--yes"),
        "{err}"
    );
    assert!(!tmp.path().join("confirmations.jsonl").exists());
}

/// `ibcdmp stack ARGS` on a pseudo-terminal (util-linux `script`), answering
/// the prompt with `answer` once it is shown: everything it wrote, and
/// whether it succeeded.
fn on_a_terminal(args: &[&str], answer: &str) -> (bool, String) {
    use std::io::{Read, Write};
    let command = std::iter::once(env!("CARGO_BIN_EXE_ibcdmp").to_string())
        .chain(std::iter::once("stack".to_string()))
        .chain(args.iter().map(|a| a.to_string()))
        .collect::<Vec<_>>()
        .join(" ");
    let mut child = std::process::Command::new("script")
        .args(["-qfec", &command, "/dev/null"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("util-linux `script` runs");
    let mut out = child.stdout.take().unwrap();
    let mut seen = Vec::new();
    let mut buf = [0u8; 4096];
    // Read until the prompt shows: the plan is on the screen before the question.
    while !String::from_utf8_lossy(&seen).contains("[y/N]") {
        let n = out.read(&mut buf).unwrap();
        assert!(
            n > 0,
            "ended before asking: {}",
            String::from_utf8_lossy(&seen)
        );
        seen.extend_from_slice(&buf[..n]);
    }
    let mut stdin = child.stdin.take().unwrap();
    writeln!(stdin, "{answer}").unwrap();
    out.read_to_end(&mut seen).unwrap();
    drop(stdin);
    let ok = child.wait().unwrap().success();
    (ok, String::from_utf8_lossy(&seen).replace('\r', ""))
}

/// Issue 32: on a terminal `--confirm` shows the checked plan, with each
/// trajectory's notes, and asks before the first trajectory; only `y` runs it.
#[test]
fn on_a_terminal_confirm_shows_the_plan_and_asks_first() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().to_str().unwrap();
    let args = [
        "--scene",
        "data/scenes/clear.json",
        "--confirm",
        "--sim-speed",
        "max",
        "--out",
        out,
    ];
    let (ok, text) = on_a_terminal(&args, "n");
    let (plan, after) = text.split_once("[y/N]").unwrap();
    assert!(plan.contains("The plan of revision 1, checked:"), "{text}");
    assert_eq!(plan.matches("not sent").count(), 6, "{text}");
    assert!(
        plan.contains("Run it on sim (simulated, as fast as it can)?"),
        "{text}"
    );
    assert!(
        !ok && after.contains("not confirmed at the prompt"),
        "{text}"
    );
    assert!(!tmp.path().join("confirmations.jsonl").exists());

    let (ok, text) = on_a_terminal(&args, "y");
    assert!(ok, "{text}");
    assert_eq!(
        text.split_once("[y/N]").unwrap().1.matches(" ran ").count(),
        6,
        "{text}"
    );
    assert!(tmp.path().join("confirmations.jsonl").exists());
}

/// Issue 32: the simulated arm moves in real time by default, so an e-stop
/// (Ctrl-C) can be rehearsed on it: sent once its first pose is recorded, it
/// stops the first trajectory part way.
#[test]
fn an_e_stop_is_rehearsed_on_the_real_time_simulated_arm() {
    let tmp = tempfile::tempdir().unwrap();
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_ibcdmp"))
        .args([
            "stack",
            "--scene",
            "data/scenes/clear.json",
            "--confirm",
            "--yes",
            "--json",
        ])
        .arg("--out")
        .arg(tmp.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The first pose on disk is the event: the arm is moving.
    let measured = tmp.path().join("measured.jsonl");
    let guard = std::time::Instant::now();
    while std::fs::read_to_string(&measured).map_or(true, |m| m.lines().count() < 2) {
        assert!(guard.elapsed().as_secs() < 120, "the arm never moved");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    assert!(std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap()
        .success());
    let out = child.wait_with_output().unwrap();
    assert!(!out.status.success());
    let r: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["status"], "failed");
    let first = &r["trajectories"][0];
    assert!(
        first["error"].as_str().unwrap().contains("e-stop"),
        "{first}"
    );
    let last_t = first["measured"].as_array().unwrap().last().unwrap()[0]
        .as_f64()
        .unwrap();
    assert!(
        last_t < first["duration"].as_f64().unwrap(),
        "stopped part way: {last_t}"
    );
    assert_eq!(r["trajectories"][1]["dispatched"], false);
}
