//! Issue 9, as a hostile user would try it: every loader of the binary against
//! input that is malformed, mismatched, endless or in the wrong place.

use assert_cmd::Command;
use std::path::Path;
use std::time::Duration;

fn ibcdmp() -> Command {
    let mut c = Command::cargo_bin("ibcdmp").unwrap();
    // An endless input must be an error, not a hang.
    c.timeout(Duration::from_secs(30));
    c
}

/// Runs a command that must fail: exit code 2, one line `error: ...` containing every needle.
fn fails_with(args: &[&str], needles: &[&str]) -> String {
    let out = ibcdmp().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.starts_with("error: "), "{args:?}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: {err:?} lacks {n:?}");
    }
    err
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn endless_files_are_refused_at_a_size_cap_naming_the_file() {
    let zero = "/dev/zero";
    fails_with(&["rollout", "--zero", "--preset", zero], &[zero, "cap"]);
    fails_with(&["demos", "stats", zero], &[zero, "cap"]);
    fails_with(&["demos", "import", zero], &[zero, "cap"]);
    fails_with(&["rollout", "--actions", zero], &[zero, "cap"]);
    fails_with(&["rollout", "--policy", zero], &[zero, "cap"]);
    fails_with(
        &[
            "train",
            "--preset",
            "quick",
            "--episodes",
            "1",
            "--demos",
            zero,
        ],
        &[zero, "cap"],
    );
}
