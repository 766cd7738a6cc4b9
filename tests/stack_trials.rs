//! `ibcdmp stack trials`: the files (trials.json, Figs. 9 and 10 as PNG and SVG)
//! and the one-object JSON summary; the same arguments write the same trials.json.

mod common;

use serde_json::Value;
use std::ffi::OsStr;

fn trials(args: &[&str], out: &std::path::Path) -> (bool, String, String) {
    let head = ["stack", "trials"].iter().chain(args).map(OsStr::new);
    common::ibcdmp(head.chain([OsStr::new("--out"), out.as_os_str()]))
}

#[test]
fn it_writes_the_trials_the_figures_and_a_json_summary() {
    let tmp = tempfile::tempdir().unwrap();
    let (ok, out, err) = trials(&["--n", "3", "--json"], tmp.path());
    assert!(ok, "{err}");
    assert_eq!(out.trim().lines().count(), 1, "one JSON object: {out}");
    let summary: Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(summary["n"], 3);
    assert_eq!(summary["seed"], 1);
    assert_eq!(summary["paper"]["trials"], 22);
    let policies = summary["policies"].as_array().unwrap();
    assert_eq!(policies.len(), 1);
    let s = &policies[0];
    assert_eq!(s["policy"], ibc_dmp::rl::policy::Shipped::STACKING.name());
    assert_eq!(s["planner"], "refine");
    assert_eq!(s["trials"], 3);
    let count = |key: &str| s[key].as_u64().unwrap_or_else(|| panic!("{key}: {s}"));
    assert_eq!(count("refused") + count("executed") + count("failed"), 3);
    assert_eq!(count("trajectories"), 6 * count("executed"));
    for key in [
        "refused_rate",
        "reasons",
        "medians_above_floor",
        "medians_above_standard",
        "largest_reaching_error",
        "cup_contacts",
        "cup_contact_rate",
        "refined",
        "refusals_the_optimiser_solves",
        "arm_seconds_median",
    ] {
        assert!(s.get(key).is_some(), "{key} missing: {s}");
    }

    for name in ["fig9_lar", "fig10_reaching"] {
        let png = std::fs::read(tmp.path().join(format!("{name}.png"))).unwrap();
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "{name}.png");
        let svg = std::fs::read_to_string(tmp.path().join(format!("{name}.svg"))).unwrap();
        assert!(svg.contains("<svg"), "{name}.svg");
    }
    let file = std::fs::read_to_string(tmp.path().join("trials.json")).unwrap();
    let all: Value = serde_json::from_str(&file).unwrap();
    let runs = all["policies"][0]["trials"].as_array().unwrap();
    assert_eq!(runs.len(), 3);
    assert_eq!(all["scenes"].as_array().unwrap().len(), 3);
    for t in runs {
        assert_eq!(t["trajectories"].as_array().unwrap().len(), 6);
        match t["status"].as_str().unwrap() {
            "refused" => assert!(t["first_refusal"].is_string()),
            "done" => assert!(t["median_l_ar"].is_number()),
            other => panic!("status {other}"),
        }
    }

    let planning = &summary["planning"][0];
    assert!(
        planning["planning_seconds_median"].as_f64().unwrap() > 0.0,
        "{summary}"
    );

    // The same arguments again: the same file, byte for byte.
    let (ok, _, err) = trials(&["--n", "3"], tmp.path());
    assert!(ok, "{err}");
    assert_eq!(
        std::fs::read_to_string(tmp.path().join("trials.json")).unwrap(),
        file
    );
}

#[test]
fn bad_flags_are_clear_errors_and_the_flag_form_of_stack_still_parses() {
    let tmp = tempfile::tempdir().unwrap();
    let (ok, _, err) = trials(&["--n", "0"], tmp.path());
    assert!(!ok && err.contains("--n 0"), "{err}");
    let (ok, _, err) = trials(&["--n", "1", "--arm", "ur5"], tmp.path());
    assert!(!ok && err.contains("--arm ur5"), "{err}");
    let (ok, _, err) = trials(&["--n", "1", "--policy", "no-such.json"], tmp.path());
    assert!(!ok && err.contains("no-such.json"), "{err}");
    let (ok, _, err) = trials(&["--n", "1", "--views", "sideways"], tmp.path());
    assert!(
        !ok && err.contains("sideways: expected own, first, quickest"),
        "{err}"
    );
    // Flags of the one-scene form do not mix with the subcommand.
    let (ok, _, _) = common::ibcdmp(["stack", "--generate", "2", "trials"]);
    assert!(!ok);
}

#[test]
fn planners_compare_over_the_same_scenes() {
    let tmp = tempfile::tempdir().unwrap();
    let (ok, out, err) = trials(
        &[
            "--n",
            "2",
            "--seed",
            "1",
            "--policy",
            "shipped",
            "--planner",
            "policy",
            "--planner",
            "refine",
            "--json",
        ],
        tmp.path(),
    );
    assert!(ok, "{err}");
    let summary: Value = serde_json::from_str(out.trim()).unwrap();
    let planners: Vec<&str> = summary["policies"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["planner"].as_str().unwrap())
        .collect();
    assert_eq!(planners, ["policy", "refine"]);
    // Scene 1 is refused by the shipped policy alone and refined into a run.
    let all: Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("trials.json")).unwrap())
            .unwrap();
    let first = |k: usize| all["policies"][k]["trials"][0].clone();
    assert_eq!(first(0)["status"], "refused");
    assert!(first(0)["optimiser_alone"].is_string());
    assert_eq!(first(1)["status"], "done");
    let (ok, _, err) = trials(&["--n", "1", "--planner", "nosuch"], tmp.path());
    assert!(
        !ok && err.contains("nosuch: expected policy or refine"),
        "{err}"
    );
}
