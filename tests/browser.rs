//! The browser view in a real browser: `ibcdmp serve` training a quick run, and
//! Debian's chromium (headless, SwiftShader WebGL) driven by playwright-core
//! (tests/browser/view.mjs): the page loads and draws, a real mouse drag of the
//! goal probes the server, an out-of-domain probe is warned of, a refused value
//! is said beside its field, and a screenshot is saved to target/browser-view.png.
//! The stacking task (tests/browser/stack.mjs) runs with a camera frame, at
//! 1280x800 and 1280x720: target/browser-stack.png.
//!
//! Needs node, chromium and web/node_modules (`.ci/run` installs them). Without
//! them the test fails and says what is missing; IBCDMP_SKIP_BROWSER=1 skips it
//! on purpose.

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};

#[test]
fn the_page_draws_the_scene_and_a_dragged_goal_is_probed() {
    browser_script(
        "view.mjs",
        &["--train", "--preset", "quick", "--episodes", "40"],
        "browser-view.png",
    );
}

/// The Stack panel with a camera frame in it: a clear scene, confirmed with the
/// URL's token, dispatched, the measured path growing, the e-stop, the next
/// step, a replan taking the stopped run's path away; labels apart and the
/// buttons in the window at 1280x800 and 1280x720.
#[test]
fn the_page_confirms_dispatches_and_stops_a_stacking_plan() {
    if std::env::var_os("IBCDMP_SKIP_BROWSER").is_some() {
        eprintln!("IBCDMP_SKIP_BROWSER is set: the browser test is skipped");
        return;
    }
    let frames = tempfile::tempdir().unwrap();
    let frame = frames.path().join("frame.png");
    let rendered = Command::new(env!("CARGO_BIN_EXE_ibcdmp"))
        .args(["detect", "render", "--seed", "2", "--json", "--out"])
        .arg(&frame)
        .output()
        .unwrap();
    assert!(
        rendered.status.success(),
        "detect render: {}",
        String::from_utf8_lossy(&rendered.stderr)
    );
    let said: Value = serde_json::from_slice(&rendered.stdout).unwrap();
    let pose = said["pose"]
        .as_str()
        .expect("detect render --json names the pose");
    let frame = frame.to_str().unwrap();
    browser_script(
        "stack.mjs",
        &["--detect", frame, "--pose", pose],
        "browser-stack.png",
    );
}

/// Runs `ibcdmp serve ARGS` and tests/browser/SCRIPT against it; the screenshot goes to target/SHOT.
fn browser_script(script: &str, serve: &[&str], shot: &str) {
    if std::env::var_os("IBCDMP_SKIP_BROWSER").is_some() {
        eprintln!("IBCDMP_SKIP_BROWSER is set: the browser test is skipped");
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let chromium = std::env::var("CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into());
    let missing: Vec<String> = [
        (
            Path::new(&chromium).exists(),
            format!("{chromium} (apt-get install chromium)"),
        ),
        (
            root.join("web/node_modules/playwright-core").exists(),
            "web/node_modules/playwright-core (npm ci in web/)".to_string(),
        ),
        (
            Command::new("node").arg("--version").output().is_ok(),
            "node".to_string(),
        ),
    ]
    .into_iter()
    .filter(|(ok, _)| !ok)
    .map(|(_, what)| what)
    .collect();
    assert!(
        missing.is_empty(),
        "the browser test needs {} (.ci/run installs them; IBCDMP_SKIP_BROWSER=1 skips)",
        missing.join(", ")
    );

    let tmp = tempfile::tempdir().unwrap();
    let mut server = Command::new(env!("CARGO_BIN_EXE_ibcdmp"))
        .args(["serve", "--web", "127.0.0.1:0"])
        .args(serve)
        .current_dir(tmp.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut stdout = BufReader::new(server.stdout.take().unwrap());
    let mut line = String::new();
    stdout.read_line(&mut line).unwrap();
    let url = line
        .trim()
        .strip_prefix("browser view: ")
        .unwrap()
        .to_string();

    let shot = root.join("target").join(shot);
    let out = Command::new("node")
        .arg(root.join("tests/browser").join(script))
        .arg(&url)
        .arg(&shot)
        .env("CHROMIUM", &chromium)
        .output()
        .unwrap();
    let _ = Command::new("kill")
        .args(["-INT", &server.id().to_string()])
        .status();
    let _ = server.wait();
    drop(stdout);

    let report = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{script} failed:\n{report}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let result: Value = report
        .lines()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
        .unwrap_or_else(|| panic!("no JSON result in {report}"));
    eprintln!("browser: {result}");
    let png = std::fs::read(&shot).unwrap();
    assert!(png.starts_with(b"\x89PNG"), "a PNG screenshot");
    assert!(
        png.len() > 20_000,
        "a screenshot with something on it ({} bytes)",
        png.len()
    );
}
