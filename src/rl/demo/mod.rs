//! Human demonstrations: loading, synthesising, normalising, regenerating actions and the demo buffer.
//! May import the rest of `rl` and `util`; never the store, the study or anything above them.
//!
//! Human demonstrations (paper section IV): hand trajectories in, demo buffer out.
//!
//! The chain, in the paper's order:
//! - [`format`](mod@format): the documented trajectory format (`data/README.md`) and its
//!   validating loader; bad trials are skipped with a reason, bad files are errors;
//! - [`synth`]: synthetic hand trajectories that follow the recording protocol of
//!   section IV-A (the real recordings cannot be downloaded here);
//! - [`normalise`](mod@normalise): section IV-B, uniform average speed by time scaling, and Table I;
//! - [`translate`]: section IV-C, PID action regeneration through the training DMP;
//! - [`buffer`]: the demo buffer on disk, binary and the authors' 25-column CSV;
//! - [`output`]: where a command may write (never over an input);
//! - [`bench`](mod@bench): timing of the whole chain (also `benches/demos.rs`).

pub mod bench;
pub mod buffer;
pub mod dagger;
pub mod format;
pub mod normalise;
pub mod output;
pub mod synth;
pub mod translate;

pub use bench::{time_chain, ChainTiming};
pub use buffer::{
    decode_transitions, encode_transitions, load_transitions, parse_transitions_csv,
    read_transitions_csv, save_transitions, transitions_csv, write_transitions_csv,
};
pub use format::{
    format_trials, load_trials, load_trials_with_table, parse_trials, trial_table_path,
    write_trials, SkippedTrial, Trial, TrialSet,
};
pub use normalise::{
    normalise, path_stats, table_one, KinematicSummary, Normalised, PathStats, Summary, TableOne,
};
pub use output::{check_output, file_kind, FileKind};
pub use synth::{synthesise, SynthConfig};
pub use translate::{
    build, build_with, hand_reference, BuildOptions, BuildReport, DemoBuild, DemoGoal,
    ErrorSummary, TrialPaths, TrialReport,
};

use crate::rl::config::{DemoSource, Preset};
use crate::rl::task::{self, Env, Episode, Scene, SceneError};
use crate::rl::transition::Transition;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// The shipped synthetic set (written by `ibcdmp demos synth --trials 544 --seed 7`).
pub const SHIPPED_TRAJECTORIES: &str = include_str!("../../../data/demos/synthetic-544.csv");
/// Its per-trial table of goal and obstacle.
pub const SHIPPED_TABLE: &str = include_str!("../../../data/demos/synthetic-544.trials.csv");
/// Where the shipped set lives in the source tree (shown in reports).
pub const SHIPPED_PATH: &str = "data/demos/synthetic-544.csv";
/// The seed and trial count that reproduce the shipped set.
pub const SHIPPED_SEED: u64 = 7;
pub const SHIPPED_TRIALS: usize = 544;

/// The embedded default set: synthetic, labelled so wherever it is shown.
pub fn shipped_trials() -> Result<TrialSet, DemoError> {
    parse_trials(
        SHIPPED_TRAJECTORIES,
        SHIPPED_PATH,
        SHIPPED_TABLE,
        "data/demos/synthetic-544.trials.csv",
    )
}

/// A preset's default demo buffer (`demo.source`): the shipped set through its
/// DMP, or the trajectory optimiser's paths.
pub fn default_transitions(preset: &Preset) -> Result<Vec<Transition>, DemoError> {
    match preset.demo.source {
        DemoSource::Human => Ok(build(&shipped_trials()?, preset).transitions),
        DemoSource::Optimiser {
            scenes,
            dagger_rounds,
        } => optimised(preset, scenes, dagger_rounds),
    }
}

/// The optimiser's best path on each of `n` test-domain scenes (a fixed draw, not
/// the evaluation's), replayed through the environment as transitions; then
/// `dagger_rounds` rounds of DAgger on them (`dagger`).
pub fn optimised(
    preset: &Preset,
    n: usize,
    dagger_rounds: usize,
) -> Result<Vec<Transition>, DemoError> {
    let scenes = optimiser_scenes(preset, n)?;
    let episodes = crate::rl::eval::optimal_episodes(preset, &scenes, &|_| {});
    let demos = episodes
        .iter()
        .flat_map(|e| transitions(preset, e))
        .collect();
    Ok(dagger::dagger(
        preset,
        &scenes,
        demos,
        dagger_rounds,
        dagger::FIT_STEPS,
    ))
}

/// The scenes of `optimised`: test-domain scenes drawn from ChaCha8 seed 0, stream 13.
pub fn optimiser_scenes(preset: &Preset, n: usize) -> Result<Vec<Scene>, SceneError> {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    rng.set_stream(13);
    (0..n)
        .map(|_| task::sample_scene(&preset.task, &preset.task.test, &mut rng))
        .collect()
}

/// An episode's forces replayed through the environment, as transitions.
pub fn transitions(preset: &Preset, episode: &Episode) -> Vec<Transition> {
    let mut env = Env::new(preset, episode.scene);
    episode
        .actions
        .iter()
        .map(|&a| {
            let obs = env.observation();
            Transition::from_step(&obs, &env.step(a))
        })
        .collect()
}

#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    // `error`, not `source`: the message carries it, so `{:#}` does not repeat it.
    #[error("cannot read {path}: {error}")]
    Read { path: String, error: std::io::Error },
    #[error("cannot write {path}: {error}")]
    Write { path: String, error: std::io::Error },
    #[error("{path}: not UTF-8 text (invalid byte at offset {offset})")]
    NotText { path: String, offset: usize },
    #[error("{path} line {line}: {message}")]
    Line {
        path: String,
        line: usize,
        message: String,
    },
    #[error("{path}: {message}")]
    File { path: String, message: String },
    #[error(
        "{trajectories} and {table} are not a pair: {trajectories} was written with a table \
         of checksum {expected:016x}, this one has {found:016x} (one file was replaced \
         without the other; write both again, or delete the \"# table-fnv1a:\" line to \
         accept this table)"
    )]
    NotAPair {
        trajectories: String,
        table: String,
        expected: u64,
        found: u64,
    },
    #[error("refusing to write {path}: {message}")]
    Output { path: String, message: String },
    #[error("{source_name}: no valid trials ({skipped} skipped{first})")]
    NoTrials {
        source_name: String,
        skipped: usize,
        first: String,
    },
    #[error(transparent)]
    Csv(#[from] crate::util::csv::CsvError),
    #[error(transparent)]
    Scene(#[from] SceneError),
}

/// Writes a file atomically (see `fsutil::write_atomic`).
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), DemoError> {
    crate::util::fsutil::write_atomic(path, bytes).map_err(|error| DemoError::Write {
        path: path.display().to_string(),
        error,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::config::Observation;

    #[test]
    fn the_optimiser_source_replays_its_paths_as_transitions() {
        let mut p = Preset::shipped("paper").unwrap();
        p.task.observation = Observation::GoalRelative;
        p.demo.source = DemoSource::Optimiser {
            scenes: 2,
            dagger_rounds: 0,
        };
        let t = default_transitions(&p).unwrap();
        assert_eq!(t.len(), 2 * p.dmp.steps);
        assert_eq!(default_transitions(&p).unwrap(), t);
        // Each path chains s' to s, and two scenes' starts differ in the goal they see.
        for path in t.chunks(p.dmp.steps) {
            assert!(path.windows(2).all(|w| w[0].next_obs == w[1].obs));
        }
        assert_ne!(t[0].obs, t[p.dmp.steps].obs);
    }
}
