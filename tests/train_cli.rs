//! `ibcdmp train`, `eval` and `rollout --policy`, run as a binary: a killed run resumes
//! to exactly the run it would have been.

use assert_cmd::Command;
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::process::Stdio;

fn ibcdmp() -> Command {
    Command::cargo_bin("ibcdmp").unwrap()
}

fn events(dir: &std::path::Path) -> Vec<Value> {
    std::fs::read_to_string(dir.join("events.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn l_ars(events: &[Value]) -> Vec<f64> {
    events.iter().map(|e| e["l_ar"].as_f64().unwrap()).collect()
}

#[test]
fn train_json_prints_one_event_per_episode_and_eval_reads_the_policy() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let o = ibcdmp()
        .args([
            "train",
            "--preset",
            "quick",
            "--agent",
            "ibc",
            "--seed",
            "1",
            "--episodes",
            "3",
            "--json",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let lines: Vec<Value> = String::from_utf8(o.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let episodes: Vec<_> = lines.iter().filter(|e| e["event"] == "episode").collect();
    assert_eq!(episodes.len(), 3);
    assert_eq!(episodes[2]["episode"], 3);
    assert!(episodes[0]["l_ar"].as_f64().unwrap() < 0.0);
    assert_eq!(lines.last().unwrap()["event"], "finished");
    assert_eq!(events(&out).len(), 3);
    for f in ["checkpoint.bin", "policy.json", "preset.toml", "run.json"] {
        assert!(out.join(f).exists(), "{f}");
    }

    let o = ibcdmp()
        .args(["eval", "--episodes", "5", "--json", "--policy"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["episodes"], 5);
    assert_eq!(v["l_ar"].as_array().unwrap().len(), 5);
    assert!(v["collision_rate"].as_f64().unwrap() >= 0.0);
    assert!(v["fixed"]["positions"].as_array().unwrap().len() > 1);

    for source in ["policy.json", "checkpoint.bin"] {
        let o = ibcdmp()
            .args(["rollout", "--json", "--policy"])
            .arg(out.join(source))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["preset"], "quick");
    }
    // An existing run is not overwritten.
    let o = ibcdmp()
        .args(["train", "--preset", "quick", "--episodes", "1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
}

#[test]
fn a_killed_run_resumes_to_the_uninterrupted_result() {
    let tmp = tempfile::tempdir().unwrap();
    let straight = tmp.path().join("straight");
    let killed = tmp.path().join("killed");
    let common = [
        "train",
        "--preset",
        "quick",
        "--agent",
        "ibc",
        "--seed",
        "4",
        "--episodes",
        "24",
        "--checkpoint-every",
        "3",
    ];
    ibcdmp()
        .args(common)
        .arg("--out")
        .arg(&straight)
        .assert()
        .success();

    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("ibcdmp"))
        .args(common)
        .args(["--json", "--out"])
        .arg(&killed)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let reader = BufReader::new(child.stdout.take().unwrap());
    for line in reader.lines() {
        let v: Value = serde_json::from_str(&line.unwrap()).unwrap();
        if v["event"] == "episode" && v["episode"].as_u64().unwrap() >= 8 {
            break;
        }
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let partial = events(&killed).len();
    assert!(
        partial < 24,
        "the run was killed before it ended ({partial} episodes)"
    );

    ibcdmp()
        .args(["train", "--resume"])
        .arg(&killed)
        .assert()
        .success();
    let resumed = events(&killed);
    assert_eq!(resumed.len(), 24);
    let numbers: Vec<u64> = resumed
        .iter()
        .map(|e| e["episode"].as_u64().unwrap())
        .collect();
    assert_eq!(numbers, (1..=24).collect::<Vec<_>>());
    assert_eq!(l_ars(&resumed), l_ars(&events(&straight)));
    assert_eq!(
        std::fs::read(killed.join("policy.json")).unwrap(),
        std::fs::read(straight.join("policy.json")).unwrap()
    );
}

#[test]
fn corrupt_and_foreign_files_are_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let bad = tmp.path().join("policy.json");
    std::fs::write(&bad, b"{\"hello\": 1}").unwrap();
    let o = ibcdmp()
        .args(["eval", "--policy"])
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not an ibc-dmp policy file"));
    let run = tmp.path().join("run");
    std::fs::create_dir(&run).unwrap();
    std::fs::write(
        run.join("run.json"),
        b"{\"agent\":\"ibc\",\"seed\":0,\"episodes\":3}",
    )
    .unwrap();
    std::fs::write(
        run.join("checkpoint.bin"),
        b"IBCDMP-CHECKPNT\n\x01\x00\x00\x00garbage",
    )
    .unwrap();
    let o = ibcdmp()
        .args(["train", "--resume"])
        .arg(&run)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("corrupt"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// Issue 23: Ctrl-C in `train` checkpoints what it has (no episode lost, even
/// far from the next periodic checkpoint) and says how to continue.
#[test]
fn ctrl_c_checkpoints_the_run_and_says_how_to_continue() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("ibcdmp"))
        .args(["train", "--preset", "quick", "--episodes", "100000"])
        .args(["--checkpoint-every", "100000", "--json", "--out"])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let reader = BufReader::new(child.stdout.take().unwrap());
    let mut stopped = None;
    let mut interrupted = false;
    for line in reader.lines() {
        let v: Value = serde_json::from_str(&line.unwrap()).unwrap();
        if !interrupted && v["event"] == "episode" && v["episode"].as_u64().unwrap() >= 3 {
            let pid = child.id().to_string();
            let sent = std::process::Command::new("kill")
                .args(["-INT", &pid])
                .status();
            assert!(sent.unwrap().success());
            interrupted = true;
        }
        if v["event"] == "stopped" {
            stopped = v["episode"].as_u64();
        }
    }
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(!o.status.success(), "{err}");
    let episode = stopped.expect("a stopped event");
    assert!(
        err.contains(&format!(
            "interrupted at episode {episode}/100000: checkpointed"
        )) && err.contains("ibcdmp train --resume"),
        "{err}"
    );
    assert_eq!(events(&out).len() as u64, episode, "every episode logged");
    ibcdmp()
        .args(["train", "--resume"])
        .arg(&out)
        .args(["--episodes", &(episode + 1).to_string()])
        .assert()
        .success();
    assert_eq!(
        events(&out).len() as u64,
        episode + 1,
        "resumed from the checkpoint"
    );
}

/// Issue 23: Ctrl-C in `study` stops the live run checkpointed, starts no
/// other, and says what was done and how to continue.
#[test]
fn ctrl_c_stops_a_study_checkpointed_and_says_how_to_continue() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("study");
    let child = std::process::Command::new(assert_cmd::cargo::cargo_bin("ibcdmp"))
        .args([
            "study", "--preset", "quick", "--agents", "ibc", "--seeds", "2",
        ])
        .args(["--jobs", "1", "--episodes", "100000", "--out"])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Until the first run has logged an episode (the log is written as it goes).
    let run = out.join("runs").join("ibc-s1");
    let trained =
        || std::fs::read_to_string(run.join("events.jsonl")).is_ok_and(|t| t.lines().count() >= 2);
    while !trained() {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let pid = child.id().to_string();
    let sent = std::process::Command::new("kill")
        .args(["-INT", &pid])
        .status();
    assert!(sent.unwrap().success());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("stopped: 0 of 2 runs finished, 1 checkpointed part-way, 1 not started")
            && err.contains("run the same command again"),
        "{err}"
    );
    assert!(run.join("checkpoint.bin").exists());
    let logged = events(&run).len();
    assert!(logged >= 2, "{logged} episodes");
    assert!(
        !out.join("runs").join("ibc-s2").exists(),
        "the second run never started"
    );
}
