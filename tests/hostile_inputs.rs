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

fn synth(out: &Path, seed: &str) -> std::process::Output {
    ibcdmp()
        .args([
            "demos",
            "synth",
            "--trials",
            "5",
            "--seed",
            seed,
            "--out",
            s(out),
        ])
        .output()
        .unwrap()
}

#[test]
fn synth_writes_the_pair_whole_or_not_at_all_and_stats_refuses_a_mismatched_pair() {
    let dir = tempfile::tempdir().unwrap();
    // A directory where the trajectories go: the old table beside it stays as it was.
    let traj = dir.path().join("a.csv");
    std::fs::create_dir(&traj).unwrap();
    std::fs::create_dir(traj.join("inside")).unwrap();
    let table = dir.path().join("a.trials.csv");
    std::fs::write(&table, "old table\n").unwrap();
    let o = synth(&traj, "1");
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(std::fs::read_to_string(&table).unwrap(), "old table\n");
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(left.len(), 2, "temporaries left behind: {left:?}");

    // Two sets; one's table beside the other's trajectories is refused.
    let a = dir.path().join("one.csv");
    let b = dir.path().join("two.csv");
    assert!(synth(&a, "1").status.success());
    assert!(synth(&b, "2").status.success());
    let (a_table, b_table) = (
        dir.path().join("one.trials.csv"),
        dir.path().join("two.trials.csv"),
    );
    assert!(ibcdmp()
        .args(["demos", "stats", s(&a)])
        .output()
        .unwrap()
        .status
        .success());
    std::fs::copy(&b_table, &a_table).unwrap();
    fails_with(
        &["demos", "stats", s(&a)],
        &["one.csv", "one.trials.csv", "not a pair"],
    );
    fails_with(
        &["demos", "build", s(&a), "--table", s(&b_table)],
        &["one.csv", "two.trials.csv", "not a pair"],
    );

    // The shipped pair carries its link and loads from its files.
    let out = ibcdmp()
        .args(["demos", "stats", "data/demos/synthetic-544.csv", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let head = std::fs::read_to_string("data/demos/synthetic-544.csv").unwrap();
    assert!(
        head.lines().any(|l| l.starts_with("# table-fnv1a:")),
        "no link line"
    );
}

#[test]
fn an_output_that_is_an_input_or_another_kind_of_file_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("t.csv");
    assert!(synth(&t, "1").status.success());
    let recordings = std::fs::read(&t).unwrap();
    let table = dir.path().join("t.trials.csv");
    let dotted = dir.path().join(".").join("t.csv");
    for out in [&t, &dotted, &table] {
        fails_with(
            &["demos", "build", s(&t), "--out", s(out)],
            &[s(out), "is an input"],
        );
        // Not even --force writes over an input.
        fails_with(
            &["demos", "build", s(&t), "--out", s(out), "--force"],
            &["is an input"],
        );
    }
    assert_eq!(std::fs::read(&t).unwrap(), recordings);

    // Another set's trajectories are not a demo buffer: refused without --force.
    let other = dir.path().join("other.csv");
    assert!(synth(&other, "2").status.success());
    fails_with(
        &["demos", "build", s(&t), "--out", s(&other)],
        &["other.csv", "hand trajectories", "--force"],
    );
    let build = |out: &Path, force: bool| {
        let mut c = ibcdmp();
        c.args(["demos", "build", s(&t), "--out", s(out)]);
        if force {
            c.arg("--force");
        }
        c.output().unwrap().status.success()
    };
    assert!(build(&other, true));
    // A demo buffer is replaced by a demo buffer without asking.
    let buf = dir.path().join("demo.buf");
    assert!(build(&buf, false));
    assert!(build(&buf, false));
    assert!(
        build(&other, false),
        "other.csv now holds a 25-column demo buffer"
    );

    // import and synth check the same way.
    fails_with(
        &["demos", "import", s(&other), "--out", s(&other)],
        &["is an input"],
    );
    fails_with(
        &["demos", "synth", "--trials", "3", "--out", s(&buf)],
        &["demo.buf", "demo buffer", "--force"],
    );
    let notes = dir.path().join("notes.txt");
    std::fs::write(&notes, "my notes\n").unwrap();
    fails_with(
        &["demos", "import", s(&other), "--out", s(&notes)],
        &["notes.txt", "--force"],
    );
    assert_eq!(std::fs::read_to_string(&notes).unwrap(), "my notes\n");
}

fn file_with(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn stdout_json(args: &[&str]) -> serde_json::Value {
    let out = ibcdmp().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn only_the_documented_header_is_a_header_and_a_bom_is_stripped() {
    let dir = tempfile::tempdir().unwrap();
    let rows = "1,2,3\n".repeat(250);
    // A typo in the first row is an error, not a header that shifts every action.
    let typo = file_with(dir.path(), "typo.csv", &format!("1,2,3x\n{rows}"));
    fails_with(
        &["rollout", "--actions", s(&typo)],
        &["typo.csv", "line 1", "\"1,2,3x\"", "fx,fy,fz"],
    );
    let other = file_with(
        dir.path(),
        "other.csv",
        &format!("force_x,force_y,force_z\n{rows}"),
    );
    fails_with(
        &["rollout", "--actions", s(&other)],
        &["other.csv", "line 1"],
    );
    // The documented header, in any case, after a UTF-8 BOM.
    for (name, text) in [
        ("bom-header.csv", format!("\u{feff}FX,fy,fz\n4,0,0\n{rows}")),
        ("bom-row.csv", format!("\u{feff}4,0,0\n{rows}")),
    ] {
        let f = file_with(dir.path(), name, &text);
        let v = stdout_json(&["rollout", "--actions", s(&f), "--json"]);
        assert_eq!(
            v["actions"][0],
            serde_json::json!([4.0, 0.0, 0.0]),
            "{name}"
        );
    }

    // The 25-column import: 1000 rows in, 1000 transitions out, or an error.
    let row = format!("{}0\n", "0.5,".repeat(24));
    let typo = file_with(dir.path(), "t25.csv", &format!("0.5x,{}", row.repeat(1000)));
    fails_with(
        &["demos", "import", s(&typo)],
        &["t25.csv", "line 1", "0.5x"],
    );
    let bom = file_with(
        dir.path(),
        "b25.csv",
        &format!("\u{feff}{}", row.repeat(1000)),
    );
    assert_eq!(
        stdout_json(&["demos", "import", s(&bom), "--json"])["transitions"],
        1000
    );

    // The trajectory CSV and its table, each after a BOM.
    let t = dir.path().join("h.csv");
    assert!(synth(&t, "3").status.success());
    for f in [t.clone(), dir.path().join("h.trials.csv")] {
        let text = std::fs::read_to_string(&f).unwrap();
        std::fs::write(&f, format!("\u{feff}{text}")).unwrap();
    }
    assert_eq!(
        stdout_json(&["demos", "stats", s(&t), "--json"])["trials"],
        5
    );
}

#[test]
fn control_characters_from_the_input_are_escaped_in_errors() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("h.csv");
    assert!(synth(&t, "4").status.success());
    let text = std::fs::read_to_string(&t).unwrap();
    let clear = "\u{1b}[2J\u{1b}[31m\r";
    let cases = [
        ("x", text.replacen(",0.", &format!(",{clear}0."), 1)),
        (
            "header",
            text.replacen("trial,t", &format!("trial{clear},t"), 1),
        ),
        ("trial", text.replacen("\n1,", &format!("\n{clear}1,"), 1)),
    ];
    for (what, bad) in cases {
        std::fs::write(&t, bad).unwrap();
        let err = fails_with(&["demos", "stats", s(&t)], &["h.csv", "\\u{1b}[2J"]);
        assert!(
            !err.contains('\u{1b}') && !err.contains('\r'),
            "{what}: {err:?}"
        );
    }
    let actions = file_with(dir.path(), "a.csv", &format!("1,2,3\n1,{clear},3\n"));
    let err = fails_with(
        &["rollout", "--actions", s(&actions)],
        &["line 2", "\\u{1b}"],
    );
    assert!(!err.contains('\u{1b}'), "{err:?}");
}

#[test]
fn policy_and_run_file_errors_name_the_field_and_duplicate_keys_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let shipped = std::fs::read_to_string("data/policies/ibc-paper.json").unwrap();
    let policy = |name: &str, text: String| file_with(dir.path(), name, &text);
    let null = policy(
        "null.json",
        shipped.replacen("\"params\":[", "\"params\":[null,", 1),
    );
    fails_with(
        &["rollout", "--policy", s(&null)],
        &["null.json", "actor.params[0]", "invalid type: null"],
    );
    let episode = policy(
        "ep.json",
        shipped.replacen("\"episode\":", "\"episode\":-", 1),
    );
    fails_with(
        &["rollout", "--policy", s(&episode)],
        &["ep.json", "episode"],
    );
    let twice = policy("twice.json", shipped.replacen("{", "{\"episode\":3,", 1));
    fails_with(
        &["rollout", "--policy", s(&twice)],
        &["twice.json", "duplicate key \"episode\""],
    );
    let nested = policy(
        "nested.json",
        shipped.replacen("\"tau\":", "\"omega\":1.0,\"tau\":", 1),
    );
    fails_with(
        &["rollout", "--policy", s(&nested)],
        &["nested.json", "preset.dmp", "duplicate key \"omega\""],
    );
    let agent = policy(
        "agent.json",
        shipped.replacen("\"agent\":\"ibc\"", "\"agent\":\"\\u001b[2J\"", 1),
    );
    let err = fails_with(
        &["rollout", "--policy", s(&agent)],
        &["agent.json", "agent"],
    );
    assert!(!err.contains('\u{1b}'), "{err:?}");

    // run.json of a run to resume.
    let run = dir.path().join("run");
    let o = ibcdmp()
        .args([
            "train",
            "--preset",
            "quick",
            "--episodes",
            "1",
            "--out",
            s(&run),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let info = run.join("run.json");
    let good = std::fs::read_to_string(&info).unwrap();
    assert!(good.contains("\"episodes\": 1"), "{good}");
    std::fs::write(
        &info,
        good.replace("\"episodes\": 1", "\"episodes\": \"1\""),
    )
    .unwrap();
    fails_with(
        &["train", "--resume", s(&run)],
        &["run.json", "episodes", "invalid type: string \"1\""],
    );
    std::fs::write(
        &info,
        good.replace("\"episodes\": 1", "\"episodes\": 1, \"seed\": 9"),
    )
    .unwrap();
    fails_with(
        &["train", "--resume", s(&run)],
        &["run.json", "duplicate key \"seed\""],
    );
}

#[test]
fn an_empty_demo_set_names_its_file() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.buf");
    ibc_dmp::rl::demo::save_transitions(&empty, &[]).unwrap();
    let args = ["--preset", "quick", "--episodes", "1", "--demos", s(&empty)];
    let train: Vec<&str> = ["train"].iter().chain(&args).copied().collect();
    fails_with(&train, &["empty.buf", "no transitions"]);
}

#[test]
fn huge_forces_are_clipped_with_a_warning_naming_the_row() {
    let dir = tempfile::tempdir().unwrap();
    let rows = format!("fx,fy,fz\n0,0,0\n1e300,0,-2e300\n{}", "0,0,0\n".repeat(300));
    let f = file_with(dir.path(), "huge.csv", &rows);
    let out = ibcdmp()
        .args(["rollout", "--actions", s(&f), "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["actions"][1], serde_json::json!([5.0, 0.0, -5.0]));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with("warning: ") && err.contains("huge.csv line 3") && err.contains("1e300"),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    // Rows within the limit, or past the episode's end, say nothing.
    let calm = file_with(
        dir.path(),
        "calm.csv",
        &format!("{}1e300,0,0\n", "5,-5,0\n".repeat(250)),
    );
    let out = ibcdmp()
        .args(["rollout", "--actions", s(&calm)])
        .output()
        .unwrap();
    assert!(
        out.status.success() && out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let inf = file_with(
        dir.path(),
        "inf.csv",
        &format!("{}inf,0,0\n", "0,0,0\n".repeat(250)),
    );
    fails_with(
        &["rollout", "--actions", s(&inf)],
        &["inf.csv line 251", "finite"],
    );
}
