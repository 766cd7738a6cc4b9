//! Hostile input at the command line: every bound is an error that names the
//! input, the value and what was expected; nothing hangs, races or aborts.

use assert_cmd::Command;
use std::path::Path;

fn ibcdmp() -> Command {
    Command::cargo_bin("ibcdmp").unwrap()
}

/// Runs `args`, expects exit code 2, returns stderr.
fn fails(args: &[&str], cwd: &Path) -> String {
    let o = ibcdmp().args(args).current_dir(cwd).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

fn quick_with(dir: &Path, name: &str, from: &str, to: &str) -> String {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/quick.toml");
    let text = std::fs::read_to_string(shipped).unwrap().replace(from, to);
    assert!(text.contains(to), "{to}");
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

#[test]
fn a_goal_domain_that_would_hang_sampling_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let text = ibc_dmp::rl::config::Preset::shipped("quick")
        .unwrap()
        .to_toml();
    // The second min_goal_distance is the test domain's.
    let at = text.rfind("min_goal_distance = 0.1").unwrap();
    let text = format!(
        "{}min_goal_distance = 0.84{}",
        &text[..at],
        &text[at + 23..]
    );
    let preset = tmp.path().join("sliver.toml");
    std::fs::write(&preset, text).unwrap();
    let p = preset.display().to_string();
    let err = fails(
        &[
            "eval",
            "--policy",
            "data/policies/ibc-paper.json",
            "--preset",
            &p,
        ],
        Path::new(env!("CARGO_MANIFEST_DIR")),
    );
    assert!(err.contains("task.test.min_goal_distance"), "{err}");
}

#[test]
fn duplicate_study_agents_are_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let err = fails(
        &[
            "study",
            "--preset",
            "quick",
            "--agents",
            "ibc,ibc",
            "--seeds",
            "1",
            "--episodes",
            "1",
        ],
        tmp.path(),
    );
    assert!(err.contains("--agents") && err.contains("ibc"), "{err}");
}

#[test]
fn a_live_run_is_not_resumed_twice() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    ibcdmp()
        .args(["train", "--preset", "quick", "--episodes", "1", "--out"])
        .arg(&run)
        .assert()
        .success();
    assert!(
        !run.join("lock").exists(),
        "the lock is released at the end"
    );
    // This test process stands for a live trainer holding the run.
    std::fs::write(run.join("lock"), format!("{}\n", std::process::id())).unwrap();
    let err = fails(
        &[
            "train",
            "--resume",
            run.to_str().unwrap(),
            "--episodes",
            "2",
        ],
        tmp.path(),
    );
    assert!(err.contains(&std::process::id().to_string()), "{err}");
    assert!(err.contains("lock"), "{err}");
    // A lock whose process is gone (a kill -9) is taken over, with a note.
    std::fs::write(run.join("lock"), "4194999\n").unwrap();
    let o = ibcdmp()
        .args([
            "train",
            "--resume",
            run.to_str().unwrap(),
            "--episodes",
            "2",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("4194999"), "{err}");
    // Fewer episodes than the checkpoint holds.
    let err = fails(
        &[
            "train",
            "--resume",
            run.to_str().unwrap(),
            "--episodes",
            "1",
        ],
        tmp.path(),
    );
    assert!(err.contains("1") && err.contains("episode 2"), "{err}");
}

#[test]
fn run_length_is_bounded() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r").display().to_string();
    for n in ["0", "1000001"] {
        let err = fails(
            &["train", "--preset", "quick", "--episodes", n, "--out", &out],
            tmp.path(),
        );
        assert!(err.contains(n) && err.contains("1000000"), "{err}");
    }
    let run = tmp.path().join("run.json-run");
    std::fs::create_dir(&run).unwrap();
    std::fs::write(
        run.join("run.json"),
        br#"{"agent":"ibc","seed":0,"episodes":99999999999}"#,
    )
    .unwrap();
    let err = fails(&["train", "--resume", run.to_str().unwrap()], tmp.path());
    assert!(err.contains("run.json") && err.contains("1000000"), "{err}");
}

#[test]
fn zero_counts_are_errors_not_quiet_changes() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r").display().to_string();
    let err = fails(
        &[
            "train",
            "--preset",
            "quick",
            "--checkpoint-every",
            "0",
            "--out",
            &out,
        ],
        tmp.path(),
    );
    assert!(err.contains("--checkpoint-every 0"), "{err}");
    let err = fails(&["study", "--preset", "quick", "--jobs", "0"], tmp.path());
    assert!(err.contains("--jobs 0"), "{err}");
    let err = fails(
        &["bench", "--preset", "quick", "--updates", "0"],
        tmp.path(),
    );
    assert!(err.contains("--updates 0"), "{err}");
}

#[test]
fn oversized_networks_and_buffers_are_errors_not_aborts() {
    let tmp = tempfile::tempdir().unwrap();
    let deep = quick_with(
        tmp.path(),
        "deep.toml",
        "actor_hidden = [32, 32]",
        &format!("actor_hidden = {:?}", vec![4096; 64]),
    );
    let out = tmp.path().join("r").display().to_string();
    let err = fails(&["train", "--preset", &deep, "--out", &out], tmp.path());
    assert!(
        err.contains("agent.actor_hidden") && err.contains("50000000"),
        "{err}"
    );
    let big = quick_with(
        tmp.path(),
        "big.toml",
        "demo_size = 4000",
        "demo_size = 50000000",
    );
    let err = fails(
        &["train", "--agent", "ddpg", "--preset", &big, "--out", &out],
        tmp.path(),
    );
    assert!(
        err.contains("agent.demo_size") && err.contains("8 GiB"),
        "{err}"
    );
}

#[test]
fn a_preset_file_that_cannot_be_read_is_not_replaced_by_the_built_in_one() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(tmp.path().join("presets/quick.toml")).unwrap();
    let err = fails(
        &["rollout", "--zero", "--preset", "presets/quick.toml"],
        tmp.path(),
    );
    assert!(err.contains("presets/quick.toml"), "{err}");
    std::fs::remove_dir(tmp.path().join("presets/quick.toml")).unwrap();
    std::fs::write(tmp.path().join("presets/quick.toml"), b"name = \"\xff\"").unwrap();
    let err = fails(
        &["rollout", "--zero", "--preset", "presets/quick.toml"],
        tmp.path(),
    );
    assert!(err.contains("presets/quick.toml"), "{err}");
}

#[test]
fn a_toml_error_is_a_short_message() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("long.toml");
    std::fs::write(&path, format!("name = 1 {}", "x".repeat(1_000_000))).unwrap();
    let err = fails(
        &["rollout", "--zero", "--preset", path.to_str().unwrap()],
        tmp.path(),
    );
    assert!(err.len() < 600, "{} bytes", err.len());
}

#[test]
fn rollout_positions_outside_the_workspace_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let err = fails(&["rollout", "--zero", "--start", "100,100,100"], tmp.path());
    assert!(
        err.contains("--start") && err.contains("100") && err.contains("10"),
        "{err}"
    );
}

#[test]
fn negative_numbers_get_a_clear_message() {
    let tmp = tempfile::tempdir().unwrap();
    let err = fails(&["train", "--preset", "quick", "--seed", "-1"], tmp.path());
    assert!(!err.contains("unexpected argument"), "{err}");
    assert!(err.contains("-1") && err.contains("--seed"), "{err}");
    // Issue 32: it read "invalid digit found in string".
    let err = fails(&["train", "--preset", "quick", "--episodes", "-5"], tmp.path());
    assert!(err.contains("-5 is negative: expected a whole number"), "{err}");
    let err = fails(&["stack", "trials", "--n", "2.5"], tmp.path());
    assert!(err.contains("2.5 is not whole"), "{err}");
    // A negative coordinate is a value, not a flag.
    ibcdmp()
        .args(["rollout", "--zero", "--goal", "-0.1,0.2,0.1"])
        .current_dir(tmp.path())
        .assert()
        .success();
}

#[test]
fn study_io_errors_name_the_path() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("not-a-dir");
    std::fs::write(&file, b"x").unwrap();
    let err = fails(
        &[
            "study",
            "--preset",
            "quick",
            "--agents",
            "ddpg",
            "--seeds",
            "1",
            "--episodes",
            "1",
            "--out",
            file.to_str().unwrap(),
        ],
        tmp.path(),
    );
    assert!(err.contains("not-a-dir"), "{err}");
}

/// Issue 23: a mistyped preset or policy name lists the shipped names and
/// the nearest one, wherever the name is taken.
#[test]
fn a_mistyped_name_lists_the_shipped_names_and_the_nearest() {
    let tmp = tempfile::tempdir().unwrap();
    for (args, nearest) in [
        (&["train", "--preset", "quikc"][..], "did you mean quick?"),
        (&["eval", "--policy", "robto"][..], "did you mean robot?"),
        (
            &["stack", "--generate", "2", "--policy", "stak"][..],
            "did you mean stack?",
        ),
    ] {
        let err = fails(args, tmp.path());
        assert!(
            err.contains("expected one of") && err.contains(nearest),
            "{args:?}: {err}"
        );
    }
    let err = fails(&["train", "--preset", "zzzzzzzz"], tmp.path());
    assert!(
        err.contains("paper, reference-code, quick") && !err.contains("did you mean"),
        "{err}"
    );
}
