//! `ibcdmp stack --arm kortex://...` against the mock Kortex server
//! (tests/common) in this process: the whole plan runs, a fault stops it with
//! a one-line reason and a report of what ran, nothing connects without
//! --confirm, and the credentials (given by env) are in no output or file.

mod common;

use common::kortex_mock::{Fault, Mock, Seen, PASSWORD, REST, USER};
use serde_json::Value;
use std::net::TcpListener;
use std::path::Path;
use std::time::Duration;

/// A failure guard only: a run against the mock takes seconds.
const GUARD: Duration = Duration::from_secs(300);

struct Run {
    ok: bool,
    report: Value,
    stdout: String,
    stderr: String,
}

/// `ibcdmp stack ARGS --out OUT --json` with the credentials in the environment.
fn stack(args: &[&str], out: &Path) -> Run {
    let o = assert_cmd::Command::new(env!("CARGO_BIN_EXE_ibcdmp"))
        .arg("stack")
        .args(args)
        .arg("--out")
        .arg(out)
        .arg("--json")
        .env("KORTEX_USER", USER)
        .env("KORTEX_PASSWORD", PASSWORD)
        .timeout(GUARD)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    Run {
        ok: o.status.success(),
        report: serde_json::from_str(&stdout).unwrap_or(Value::Null),
        stdout,
        stderr: String::from_utf8_lossy(&o.stderr).to_string(),
    }
}

/// `data/scenes/clear.json`, confirmed, on `arm`.
fn confirmed_clear_scene(arm: &str, out: &Path) -> Run {
    stack(
        &[
            "--scene",
            "data/scenes/clear.json",
            "--arm",
            arm,
            "--confirm",
            "--yes",
        ],
        out,
    )
}

/// Neither credential in the output nor in any file of the run directory.
fn no_secrets(run: &Run, out: &Path) {
    let mut texts = vec![
        ("stdout".to_string(), run.stdout.clone()),
        ("stderr".to_string(), run.stderr.clone()),
    ];
    for entry in std::fs::read_dir(out).unwrap() {
        let path = entry.unwrap().path();
        texts.push((
            path.display().to_string(),
            String::from_utf8_lossy(&std::fs::read(&path).unwrap()).to_string(),
        ));
    }
    for (what, text) in texts {
        assert!(
            !text.contains(USER) && !text.contains(PASSWORD),
            "credentials in {what}"
        );
    }
}

fn clean(seen: &Seen) {
    assert!(seen.violations.is_empty(), "{:?}", seen.violations);
    assert_eq!(
        seen.calls.last().map(String::as_str),
        Some("Session.CloseSession")
    );
}

fn url(mock: &Mock) -> String {
    format!("kortex://{}", mock.address)
}

/// Each pose the client asks for advances the mock's arm 1 s, so the six
/// trajectories (about a minute of motion) take seconds.
const STEP: f64 = 1.0;

#[test]
fn a_confirmed_plan_runs_all_six_trajectories_on_the_mock_gen3() {
    let mock = Mock::with_step(Fault::None, STEP);
    let tmp = tempfile::tempdir().unwrap();
    let arm = url(&mock);
    let run = confirmed_clear_scene(&arm, tmp.path());
    assert!(run.ok, "{}", run.stderr);
    let r = &run.report;
    assert_eq!(r["status"], "done");
    assert_eq!(r["arm"], arm);
    let t = r["trajectories"].as_array().unwrap();
    assert_eq!(t.len(), 6);
    for o in t {
        assert_eq!(o["dispatched"], true);
        assert!(o["error"].is_null(), "{o}");
        assert!(o["measured"].as_array().unwrap().len() > 2);
        assert!(o["l_ar"].as_f64().unwrap().is_finite());
        let reach = o["reaching_error"].as_f64().unwrap();
        assert!(reach < 0.01, "{reach}");
    }
    no_secrets(&run, tmp.path());
    let seen = mock.finish();
    clean(&seen);
    let count = |n: &str| seen.calls.iter().filter(|c| *c == n).count();
    assert_eq!(count("Base.ExecuteWaypointTrajectory"), 6);
    // Opened before the first pick, then closed and opened around each cube;
    // no trajectory started while the fingers moved (a violation, `clean`).
    assert_eq!(count("Base.SendGripperCommand"), 7);
    assert_eq!(seen.gripper, [0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0]);
    assert_eq!(
        seen.fingers_at_execute[0], 0.0,
        "the first pick starts open"
    );
    let gripper = r["gripper_seconds"].as_f64().unwrap();
    assert!(
        gripper > 0.0 && r["arm_seconds"].as_f64().unwrap() > gripper,
        "{r}"
    );
}

/// Issue 33: a close that meets no cube stops the run there, saying so.
#[test]
fn a_missed_grasp_stops_the_run_with_its_message() {
    let mock = Mock::with_step(Fault::MissedGrasp(0), STEP);
    let tmp = tempfile::tempdir().unwrap();
    let run = confirmed_clear_scene(&url(&mock), tmp.path());
    assert!(!run.ok);
    let err = run.stderr.trim();
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(
        err.contains("stopped in trajectory 1 of 6")
            && err.contains("no cube held after closing on red: the fingers closed to 0.98"),
        "{err}"
    );
    let seen = mock.finish();
    clean(&seen);
    let count = |n: &str| seen.calls.iter().filter(|c| *c == n).count();
    assert_eq!(count("Base.ExecuteWaypointTrajectory"), 1);
    assert_eq!(count("Base.Stop"), 1);
}

/// Issue 33: an arm whose firmware has no waypoint trajectories is refused
/// before anything is sent, naming the version and what is needed.
#[test]
fn old_firmware_is_refused_before_anything_is_sent() {
    let mock = Mock::with_step(Fault::OldFirmware, STEP);
    let tmp = tempfile::tempdir().unwrap();
    let run = confirmed_clear_scene(&url(&mock), tmp.path());
    assert!(!run.ok);
    let err = run.stderr.trim();
    assert!(
        err.contains("firmware 2.2.1 is older than 2.3") && err.contains("2.3 or later"),
        "{err}"
    );
    let seen = mock.finish();
    clean(&seen);
    assert!(!seen.calls.iter().any(|c| c == "Base.SendGripperCommand"));
    assert!(!seen
        .calls
        .iter()
        .any(|c| c == "Base.ExecuteWaypointTrajectory"));
}

#[test]
fn an_abort_on_trajectory_3_stops_there_and_the_report_says_what_ran() {
    let mock = Mock::with_step(Fault::Abort(2), STEP);
    let tmp = tempfile::tempdir().unwrap();
    let arm = url(&mock);
    let run = confirmed_clear_scene(&arm, tmp.path());
    assert!(!run.ok);
    let err = run.stderr.trim();
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(
        err.contains("stopped in trajectory 3 of 6") && err.contains("ACTION_ABORT"),
        "{err}"
    );
    let r = &run.report;
    assert_eq!(r["status"], "failed");
    let t = r["trajectories"].as_array().unwrap();
    let sent: Vec<bool> = t.iter().map(|o| o["dispatched"] == true).collect();
    assert_eq!(sent, [true, true, true, false, false, false]);
    for o in &t[..2] {
        assert!(o["error"].is_null() && o["reaching_error"].is_f64(), "{o}");
    }
    assert!(t[2]["error"].as_str().unwrap().contains("ACTION_ABORT"));
    let file: Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("report.json")).unwrap())
            .unwrap();
    assert_eq!(&file, r);
    no_secrets(&run, tmp.path());
    let seen = mock.finish();
    clean(&seen);
    let count = |n: &str| seen.calls.iter().filter(|c| *c == n).count();
    assert_eq!(count("Base.ExecuteWaypointTrajectory"), 3);
    assert_eq!(count("Base.Stop"), 1);
}

#[test]
fn without_confirm_nothing_connects_and_bad_arms_are_one_line_errors() {
    let tmp = tempfile::tempdir().unwrap();
    // Nothing unconfirmed reaches the arm: not even a connection.
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let arm = format!("kortex://{}", listener.local_addr().unwrap());
    let run = stack(
        &["--scene", "data/scenes/clear.json", "--arm", &arm],
        tmp.path(),
    );
    assert!(run.ok, "{}", run.stderr);
    assert_eq!(run.report["status"], "planned");
    listener.set_nonblocking(true).unwrap();
    assert!(listener.accept().is_err(), "the plan-only run connected");
    no_secrets(&run, tmp.path());

    // Nobody listening: a one-line reason naming the host, nothing sent.
    let port = listener.local_addr().unwrap().port();
    drop(listener);
    let tmp = tempfile::tempdir().unwrap();
    let refused = format!("kortex://127.0.0.1:{port}");
    let run = confirmed_clear_scene(&refused, tmp.path());
    assert!(!run.ok);
    let err = run.stderr.trim();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains(&format!("127.0.0.1:{port}")) && err.contains("nothing sent"),
        "{err}"
    );
    assert!(run.report["trajectories"]
        .as_array()
        .unwrap()
        .iter()
        .all(|o| o["dispatched"] == false));
    no_secrets(&run, tmp.path());

    // No credentials: said before anything is planned.
    let o = assert_cmd::Command::new(env!("CARGO_BIN_EXE_ibcdmp"))
        .args(["stack", "--generate", "2", "--arm", "kortex://192.168.1.10"])
        .env_remove("KORTEX_USER")
        .env_remove("KORTEX_PASSWORD")
        .timeout(GUARD)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("192.168.1.10:10000: no user") && err.contains("KORTEX_USER"),
        "{err}"
    );
    // A user but no password, and no terminal to ask on (stdin is not one here).
    let o = assert_cmd::Command::new(env!("CARGO_BIN_EXE_ibcdmp"))
        .args(["stack", "--generate", "2", "--arm", "kortex://192.168.1.10"])
        .env("KORTEX_USER", "admin")
        .env_remove("KORTEX_PASSWORD")
        .timeout(GUARD)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("no password; set KORTEX_PASSWORD, give --password-file FILE"),
        "{err}"
    );
    // A URL that is not one, and credentials in it, never echoed (issue 21:
    // `kortex://USER:PASSWORD`, without an @, neither).
    let run = stack(&["--generate", "2", "--arm", "kortex://h:x"], tmp.path());
    assert!(
        !run.ok && run.stderr.contains("--arm kortex://h:..."),
        "{}",
        run.stderr
    );
    let no_at = format!("kortex://{USER}:{PASSWORD}");
    let run = stack(&["--generate", "2", "--arm", &no_at], tmp.path());
    assert!(
        !run.ok && run.stderr.contains("the port is not a number"),
        "{}",
        run.stderr
    );
    assert!(!run.stderr.contains(PASSWORD), "{}", run.stderr);
    let inline = format!("kortex://{USER}:{PASSWORD}@10.0.0.1");
    let run = stack(&["--generate", "2", "--arm", &inline], tmp.path());
    assert!(
        !run.ok && run.stderr.contains("KORTEX_USER"),
        "{}",
        run.stderr
    );
    no_secrets(&run, tmp.path());
}

/// `ibcdmp stack --confirm` of the clear scene on the mock, sent SIGINT once
/// the arm moves (the first pose asked for after the trajectory went out);
/// its stderr, once it has exited non-zero.
fn interrupted_while_moving(mock: &Mock, calls: std::sync::mpsc::Receiver<String>) -> String {
    let tmp = tempfile::tempdir().unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_ibcdmp"))
        .args([
            "stack",
            "--scene",
            "data/scenes/clear.json",
            "--confirm",
            "--yes",
            "--json",
        ])
        .args(["--arm", &url(mock), "--out"])
        .arg(tmp.path())
        .env("KORTEX_USER", USER)
        .env("KORTEX_PASSWORD", PASSWORD)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut sent = false;
    loop {
        let call = calls.recv_timeout(GUARD).expect("the arm never moved");
        sent |= call == "Base.ExecuteWaypointTrajectory";
        if sent && call == "Base.GetMeasuredCartesianPose" {
            break;
        }
    }
    assert!(std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap()
        .success());
    let mut stderr = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert!(!child.wait().unwrap().success());
    stderr
}

#[test]
fn ctrl_c_while_the_arm_moves_is_the_e_stop() {
    // In real time (0.1 s a pose): the first trajectory takes 13 s.
    let mock = Mock::start(Fault::None);
    let calls = mock.watch();
    let stderr = interrupted_while_moving(&mock, calls);
    assert!(
        stderr.contains("stopped in trajectory 1 of 6") && stderr.contains("e-stop"),
        "{stderr}"
    );
    let seen = mock.finish();
    clean(&seen);
    assert!(seen.calls.iter().any(|c| c == "Base.ApplyEmergencyStop"));
    assert_eq!(
        seen.calls
            .iter()
            .filter(|c| *c == "Base.ExecuteWaypointTrajectory")
            .count(),
        1
    );
}

/// Issue 21: Ctrl-C while the arm is slow to answer a pose request sends
/// ApplyEmergencyStop at once, not after that call.
#[test]
fn ctrl_c_sends_the_e_stop_while_a_pose_call_is_in_flight() {
    let mock = Mock::with_step(Fault::HoldPose(0), STEP);
    let calls = mock.watch();
    let stderr = interrupted_while_moving(&mock, calls);
    assert!(
        stderr.contains("stopped in trajectory 1 of 6") && stderr.contains("e-stop"),
        "{stderr}"
    );
    let seen = mock.finish();
    clean(&seen);
    assert!(seen.estop_while_held, "{:?}", seen.calls);
    assert_eq!(
        seen.calls
            .iter()
            .filter(|c| *c == "Base.ApplyEmergencyStop")
            .count(),
        1,
        "{:?}",
        seen.calls
    );
}

/// Issue 21: an arm whose error text quotes the credentials, garbles the
/// terminal and runs to 900 kB: one bounded, escaped line without them,
/// on stderr and in report.json.
#[test]
fn a_hostile_error_text_reaches_neither_terminal_nor_report_raw() {
    let mock = Mock::with_step(Fault::Hostile(1), STEP);
    let tmp = tempfile::tempdir().unwrap();
    let run = confirmed_clear_scene(&url(&mock), tmp.path());
    assert!(!run.ok);
    let err = run.stderr.trim();
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.len() < 2000, "{} bytes", err.len());
    assert!(!err.chars().any(char::is_control), "{err:?}");
    assert!(err.contains("stopped in trajectory 2 of 6"), "{err}");
    let report = std::fs::read_to_string(tmp.path().join("report.json")).unwrap();
    assert!(report.len() < 200_000, "{} bytes", report.len());
    assert!(!report.contains("\\u001b") && !report.contains('\u{1b}'));
    no_secrets(&run, tmp.path());
    clean(&mock.finish());
}

/// Issue 21: NaN measured poses are a fault, never "done, error 0.0 mm".
#[test]
fn a_measured_pose_that_is_not_finite_fails_the_run() {
    let mock = Mock::with_step(Fault::NanPose(0), STEP);
    let tmp = tempfile::tempdir().unwrap();
    let run = confirmed_clear_scene(&url(&mock), tmp.path());
    assert!(!run.ok);
    assert_eq!(run.report["status"], "failed");
    let err = run.stderr.trim();
    assert!(
        err.contains("stopped in trajectory 1 of 6") && err.contains("not finite"),
        "{err}"
    );
    let seen = mock.finish();
    clean(&seen);
    assert_eq!(seen.calls.iter().filter(|c| *c == "Base.Stop").count(), 1);
}

/// Issue 22: `--check-link` opens a session, reads the arm's state and pose,
/// and closes it; nothing is validated, executed or gripped.
#[test]
fn check_link_reads_the_arm_and_moves_nothing() {
    let mock = Mock::start(Fault::None);
    let tmp = tempfile::tempdir().unwrap();
    let run = stack(
        &[
            "--scene",
            "data/scenes/clear.json",
            "--arm",
            &url(&mock),
            "--check-link",
        ],
        tmp.path(),
    );
    assert!(run.ok, "{}", run.stderr);
    assert_eq!(run.report["status"], "planned");
    let link = &run.report["link"];
    assert_eq!(link["state"], "SERVOING_READY [7]", "{link}");
    assert_eq!(link["firmware"], "firmware 2.6.0", "{link}");
    assert!(link["refusal"].is_null(), "{link}");
    assert_eq!(link["session"], 42);
    let z = link["position"][2].as_f64().unwrap();
    assert!((z - REST[2]).abs() < 1e-6, "{link}");
    no_secrets(&run, tmp.path());
    let seen = mock.finish();
    clean(&seen);
    let calls: Vec<&str> = seen
        .calls
        .iter()
        .map(String::as_str)
        .filter(|c| *c != "Session.KeepAlive")
        .collect();
    assert_eq!(
        calls,
        [
            "Session.CreateSession",
            "Base.GetFirmwareBundleVersions",
            "Base.GetArmState",
            "Base.GetMeasuredCartesianPose",
            "Session.CloseSession"
        ]
    );
    // An arm that would refuse a plan: the check says why and fails.
    let mock = Mock::start(Fault::State(5)); // MAINTENANCE (Common.proto ArmState)
    let args = [
        "--scene",
        "data/scenes/clear.json",
        "--arm",
        &url(&mock),
        "--check-link",
    ];
    let run = stack(&args, tmp.path());
    assert!(!run.ok, "a refused link check exits non-zero");
    assert!(run.stderr.contains("MAINTENANCE"), "{}", run.stderr);
    assert!(!run.report["link"]["refusal"].is_null(), "{}", run.report);
    clean(&mock.finish());
    // Without an arm to check, it says so.
    let run = stack(&["--generate", "2", "--check-link"], tmp.path());
    assert!(
        !run.ok && run.stderr.contains("expected --arm kortex://HOST"),
        "{}",
        run.stderr
    );
}
