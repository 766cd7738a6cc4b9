//! Timing of the whole demonstration chain (load, Table I, translation) for
//! `ibcdmp bench`; `benches/demos.rs` measures the same with criterion.

use super::{build, shipped_trials, table_one, DemoError};
use crate::rl::config::Preset;
use crate::util::stats::percentile;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Median and fastest wall time of repeated runs (ms).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    pub median_ms: f64,
    pub min_ms: f64,
}

impl Timing {
    fn of(mut ms: Vec<f64>) -> Timing {
        ms.sort_by(f64::total_cmp);
        Timing {
            median_ms: if ms.is_empty() {
                0.0
            } else {
                percentile(&ms, 0.5)
            },
            min_ms: ms.first().copied().unwrap_or(0.0),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChainTiming {
    pub runs: usize,
    pub trials: usize,
    pub transitions: usize,
    /// Parsing and validating the shipped trajectory files.
    pub load: Timing,
    /// Normalisation and Table I.
    pub table_one: Timing,
    /// PID regeneration through the DMP: the demo buffer.
    pub build: Timing,
    /// All three, one after the other.
    pub total: Timing,
}

/// Runs the chain on the shipped set `runs` times (at least once).
pub fn time_chain(preset: &Preset, runs: usize) -> Result<ChainTiming, DemoError> {
    let runs = runs.max(1);
    let (mut load, mut table, mut translate, mut total) = (vec![], vec![], vec![], vec![]);
    let (mut trials, mut transitions) = (0, 0);
    let ms = |t: Instant| t.elapsed().as_secs_f64() * 1e3;
    for _ in 0..runs {
        let start = Instant::now();
        let set = shipped_trials()?;
        load.push(ms(start));
        let t = Instant::now();
        let stats = table_one(&set, preset.demo.normalised_speed)?;
        table.push(ms(t));
        let t = Instant::now();
        let demo = build(&set, preset);
        translate.push(ms(t));
        total.push(ms(start));
        trials = stats.trials;
        transitions = demo.transitions.len();
    }
    Ok(ChainTiming {
        runs,
        trials,
        transitions,
        load: Timing::of(load),
        table_one: Timing::of(table),
        build: Timing::of(translate),
        total: Timing::of(total),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_chain_runs_and_reports_every_stage() {
        let t = time_chain(&Preset::shipped("quick").unwrap(), 1).unwrap();
        assert_eq!(t.trials, 544);
        assert!(t.transitions > 0);
        assert!(t.total.median_ms >= t.build.median_ms);
    }
}
