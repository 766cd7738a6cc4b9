//! Fuzz targets of the project's own parsers (issue 9): arbitrary bytes, and
//! valid files with random edits, never panic and give a value or an error; an
//! error is one short line without control characters.
//!
//! 64 cases per target by default, so `cargo test --release` stays fast; a long
//! run: `PROPTEST_CASES=100000 cargo test --release --test fuzz`.

use ibc_dmp::rl::agent::AgentKind;
use ibc_dmp::rl::config::Preset;
use ibc_dmp::rl::demo;
use ibc_dmp::rl::nn::{Mlp, Output};
use ibc_dmp::rl::policy::Policy;
use ibc_dmp::rl::transition::Transition;
use proptest::prelude::*;

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: ibc_dmp::fuzz_cases(),
        ..ProptestConfig::default()
    }
}

/// An error a person reads: one line, short, nothing that drives the terminal.
fn readable(e: impl std::fmt::Display) -> Result<(), TestCaseError> {
    let m = e.to_string();
    prop_assert!(m.len() < 600, "{} bytes: {m:.600}", m.len());
    prop_assert!(!m.chars().any(char::is_control), "{m:?}");
    Ok(())
}

/// One random edit of a valid file.
#[derive(Debug, Clone)]
enum Edit {
    Set(usize, u8),
    Insert(usize, Vec<u8>),
    Delete(usize, usize),
    Truncate(usize),
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    let interesting = prop::sample::select(b",\n\r-.e0159#\"{}[]:naifNI\x00\x1b\xff \t".to_vec());
    let edit = prop_oneof![
        (
            any::<usize>(),
            prop_oneof![interesting.clone(), any::<u8>()]
        )
            .prop_map(|(i, b)| Edit::Set(i, b)),
        (
            any::<usize>(),
            prop::collection::vec(prop_oneof![interesting, any::<u8>()], 1..8)
        )
            .prop_map(|(i, b)| Edit::Insert(i, b)),
        (any::<usize>(), 1..16usize).prop_map(|(i, n)| Edit::Delete(i, n)),
        any::<usize>().prop_map(Edit::Truncate),
    ];
    prop::collection::vec(edit, 1..6)
}

fn apply(valid: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = valid.to_vec();
    for e in edits {
        let at = |i: usize, len: usize| if len == 0 { 0 } else { i % (len + 1) };
        match e {
            Edit::Set(i, v) if !b.is_empty() => {
                let i = i % b.len();
                b[i] = *v;
            }
            Edit::Set(..) => {}
            Edit::Insert(i, v) => {
                let i = at(*i, b.len());
                b.splice(i..i, v.iter().copied());
            }
            Edit::Delete(i, n) => {
                let i = at(*i, b.len());
                let end = (i + n).min(b.len());
                b.drain(i..end);
            }
            Edit::Truncate(i) => b.truncate(at(*i, b.len())),
        }
    }
    b
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn transitions(n: usize) -> Vec<Transition> {
    (0..n)
        .map(|i| Transition {
            obs: std::array::from_fn(|k| (i * 10 + k) as f32 * 0.01),
            action: [1.0, -2.5, 0.125],
            reward: -(i as f32),
            next_obs: std::array::from_fn(|k| (i * 10 + k) as f32 * -0.02),
            done: i % 3 == 2,
        })
        .collect()
}

fn small_trial_set() -> (String, String) {
    let cfg = demo::SynthConfig::from_preset(&Preset::shipped("paper").unwrap());
    let mut set = demo::synthesise(&cfg, 3, 1);
    // A few samples a trial keep each case fast; the loader needs at least 10.
    for t in &mut set.trials {
        t.t.truncate(14);
        t.x.truncate(14);
    }
    demo::format_trials(&set)
}

fn small_policy() -> Vec<u8> {
    let preset = Preset::shipped("quick").unwrap();
    let sizes = [10, 4, 3];
    let n = (10 + 1) * 4 + (4 + 1) * 3;
    let params = (0..n).map(|i| (i as f32 * 0.37).sin()).collect();
    let actor = Mlp::from_params(&sizes, Output::TanhScaled(5.0), params).unwrap();
    serde_json::to_vec(&Policy::new(AgentKind::Ibc, &preset, 7, actor)).unwrap()
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn action_csv(bytes in prop::collection::vec(any::<u8>(), 0..512), e in edits()) {
        let valid = format!("fx,fy,fz\n{}", "1,-2.5,3e-1\n".repeat(20));
        for input in [text(&bytes), text(&apply(valid.as_bytes(), &e))] {
            match ibc_dmp::util::csv::parse_table(&input, &ibc_dmp::util::csv::ACTION_HEADER, "a.csv") {
                Ok(t) => {
                    prop_assert_eq!(t.rows.len(), t.lines.len());
                    prop_assert!(t.rows.iter().flatten().all(|v| v.is_finite()));
                    prop_assert!(t.rows.iter().all(|r| r.len() == 3));
                }
                Err(err) => readable(err)?,
            }
        }
    }

    #[test]
    fn trajectory_csv_pair(
        bytes in prop::collection::vec(any::<u8>(), 0..512),
        e in edits(),
        which in 0..3u8,
    ) {
        let (traj, table) = small_trial_set();
        let (t, tab) = match which {
            0 => (text(&apply(traj.as_bytes(), &e)), table.clone()),
            1 => (traj.clone(), text(&apply(table.as_bytes(), &e))),
            _ => (text(&bytes), text(&apply(table.as_bytes(), &e))),
        };
        match demo::parse_trials(&t, "h.csv", &tab, "h.trials.csv") {
            Ok(set) => {
                for trial in &set.trials {
                    prop_assert!(trial.validate().is_ok());
                }
            }
            Err(err) => readable(err)?,
        }
    }

    #[test]
    fn transitions_csv(bytes in prop::collection::vec(any::<u8>(), 0..1024), e in edits()) {
        let valid = demo::transitions_csv(&transitions(6));
        for input in [text(&bytes), text(&apply(valid.as_bytes(), &e))] {
            match demo::parse_transitions_csv(&input, "a.csv") {
                Ok(ts) => prop_assert!(!ts.is_empty()),
                Err(err) => readable(err)?,
            }
        }
    }

    #[test]
    fn demo_buffer_binary(bytes in prop::collection::vec(any::<u8>(), 0..1024), e in edits()) {
        let valid = demo::encode_transitions(&transitions(6));
        for input in [bytes.clone(), apply(&valid, &e)] {
            match demo::decode_transitions(&input, "d.buf") {
                // What decodes is exactly what encodes to these bytes.
                Ok(ts) => prop_assert_eq!(demo::encode_transitions(&ts), input),
                Err(err) => readable(err)?,
            }
        }
    }

    #[test]
    fn policy_json(bytes in prop::collection::vec(any::<u8>(), 0..512), e in edits()) {
        let valid = small_policy();
        for input in [bytes.clone(), apply(&valid, &e)] {
            match Policy::from_json(&input, "p.json") {
                Ok(p) => prop_assert!(p.actor.all_finite()),
                Err(err) => readable(err)?,
            }
        }
    }

    #[test]
    fn run_info_json(bytes in prop::collection::vec(any::<u8>(), 0..256), e in edits()) {
        let valid = br#"{"agent": "ibc", "seed": 3, "episodes": 500}"#;
        for input in [bytes.clone(), apply(valid, &e)] {
            if let Err(err) = ibc_dmp::util::json::from_slice::<ibc_dmp::store::run::RunInfo>(&input) {
                readable(err)?;
            }
        }
    }
}

#[test]
fn the_valid_inputs_of_the_targets_are_valid() {
    let (traj, table) = small_trial_set();
    assert_eq!(
        demo::parse_trials(&traj, "h", &table, "t")
            .unwrap()
            .trials
            .len(),
        3
    );
    Policy::from_json(&small_policy(), "p.json").unwrap();
    let csv = demo::transitions_csv(&transitions(6));
    assert_eq!(demo::parse_transitions_csv(&csv, "a").unwrap().len(), 6);
}
