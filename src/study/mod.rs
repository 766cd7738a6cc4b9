//! The paper's study: every agent and seed trained and evaluated, its tables and its figures.
//! May import `rl`, `store` and `util`; never the stacking task, the arm, the host or a view.
//!
//! The paper's study (sections VI-D to VI-F): every (agent, seed) trained and
//! evaluated, then the tables and figures.

pub mod plot;
pub mod report;

use crate::rl::agent::AgentKind;
use crate::rl::eval::EvalReport;
use serde::{Deserialize, Serialize};

/// What one (agent, seed) run of the study leaves in its `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    pub agent: AgentKind,
    pub seed: u64,
    /// The preset's name.
    pub preset: String,
    pub episodes: usize,
    /// L-AR per training episode (L_1 .. L_N).
    pub curve: Vec<f64>,
    /// Collision per training episode.
    pub curve_collided: Vec<bool>,
    /// L_N, the ultimate training score.
    pub final_l_ar: f64,
    pub eval: EvalReport,
    pub train_seconds: f64,
}

use crate::rl::config::Preset;
use crate::rl::train::Trainer;
use crate::rl::transition::Transition;
use crate::store::run::RunDir;
use crate::store::session::{Event, Session};
use crate::util::fsutil;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Instant;

#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error("--shard {0}: expected i/n with 1 <= i <= n")]
    Shard(String),
    #[error("{agent} seed {seed}: {message}")]
    Run {
        agent: AgentKind,
        seed: u64,
        message: String,
    },
    #[error("{path}: {message}")]
    File { path: String, message: String },
    #[error("--agents {given}: {agent} is given twice; expected each agent once")]
    DuplicateAgent { given: String, agent: AgentKind },
    #[error("{agent} seed {seed} is listed twice; two workers would write one run directory")]
    DuplicateJob { agent: AgentKind, seed: u64 },
    /// Stopped on request (Ctrl-C): the runs that trained are checkpointed.
    #[error("stopped: {finished} of {of} runs finished, {checkpointed} checkpointed part-way, {waiting} not started; run the same command again to continue (finished runs are skipped, the others resume from their checkpoints)")]
    Stopped {
        finished: usize,
        checkpointed: usize,
        waiting: usize,
        of: usize,
    },
}

/// How the jobs are run: on how many threads, who is told their progress, and
/// the flag that stops them (every live run checkpointed).
pub struct Workers<'a> {
    pub threads: usize,
    pub progress: &'a (dyn Fn(Progress) + Sync),
    pub stop: &'a AtomicBool,
}

/// Each agent at most once (two would train into one run directory).
pub fn check_agents(agents: &[AgentKind]) -> Result<(), StudyError> {
    for (i, agent) in agents.iter().enumerate() {
        if agents[..i].contains(agent) {
            let given: Vec<String> = agents.iter().map(|a| a.to_string()).collect();
            return Err(StudyError::DuplicateAgent {
                given: given.join(","),
                agent: *agent,
            });
        }
    }
    Ok(())
}

/// One (agent, seed) of the study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Job {
    pub agent: AgentKind,
    pub seed: u64,
}

impl Job {
    pub fn dir(&self, out: &Path) -> PathBuf {
        out.join("runs")
            .join(format!("{}-s{}", self.agent, self.seed))
    }
}

/// Parses "i/n" (1-based).
pub fn parse_shard(text: &str) -> Result<(usize, usize), StudyError> {
    let bad = || StudyError::Shard(text.to_string());
    let (i, n) = text.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i == 0 || i > n {
        return Err(bad());
    }
    Ok((i, n))
}

/// Every (agent, seed), seeds 1..=seeds, seed by seed (so a study cut short has
/// every agent at the same seeds), and the slice `shard = (i, n)` of them.
pub fn jobs(agents: &[AgentKind], seeds: usize, shard: (usize, usize)) -> Vec<Job> {
    let all =
        (1..=seeds as u64).flat_map(|seed| agents.iter().map(move |&agent| Job { agent, seed }));
    all.enumerate()
        .filter(|(k, _)| k % shard.1 == shard.0 - 1)
        .map(|(_, j)| j)
        .collect()
}

/// Progress of the study's jobs, for a client to draw.
#[derive(Debug, Clone, PartialEq)]
pub enum Progress {
    Started { job: Job, done: usize },
    Episode { job: Job, episode: usize, l_ar: f64 },
    Evaluating { job: Job },
    Finished { job: Job, summary: Box<RunSummary> },
    Skipped { job: Job },
}

/// Trains (or resumes) and evaluates one job, writing its run directory and summary.
pub fn run_job(
    preset: &Preset,
    job: Job,
    episodes: usize,
    out: &Path,
    demos: &[Transition],
    progress: &(dyn Fn(Progress) + Sync),
    stop: &AtomicBool,
) -> Result<Option<RunSummary>, StudyError> {
    let fail = |message: String| StudyError::Run {
        agent: job.agent,
        seed: job.seed,
        message,
    };
    let dir = job.dir(out);
    let summary_path = dir.join("summary.json");
    let earlier = crate::util::fsutil::read_text_capped(
        &summary_path,
        crate::util::fsutil::MAX_SUMMARY_BYTES,
    )
    .ok()
    .and_then(|text| serde_json::from_str::<RunSummary>(&text).ok())
    .filter(|s| s.episodes == episodes && s.preset == preset.name);
    if let Some(s) = &earlier {
        // A summary from before path metrics and the gap is evaluated again.
        if s.eval.optimality_gap.is_some() {
            progress(Progress::Skipped { job });
            return Ok(Some(s.clone()));
        }
    }
    let started = Instant::now();
    let (run, trainer) = if dir.join("checkpoint.bin").exists() {
        let (run, state, _) = RunDir::resume(&dir).map_err(|e| fail(e.to_string()))?;
        (run, Trainer::resume(state))
    } else {
        let trainer =
            Trainer::new(preset, job.agent, job.seed, demos).map_err(|e| fail(e.to_string()))?;
        let run =
            RunDir::create(&dir, &trainer.snapshot(), episodes).map_err(|e| fail(e.to_string()))?;
        (run, trainer)
    };
    progress(Progress::Started {
        job,
        done: trainer.episode(),
    });
    let session = Session::start(trainer, episodes, Some(run), 25);
    let Some(policy) = follow_job(session, job, progress, stop).map_err(fail)? else {
        return Ok(None);
    };
    progress(Progress::Evaluating { job });
    let state = crate::store::checkpoint::load(&dir.join("checkpoint.bin"))
        .map_err(|e| fail(e.to_string()))?;
    let eval = crate::rl::eval::evaluate_with_gap(
        &policy,
        preset,
        preset.train.eval_episodes,
        job.seed,
        crate::rl::eval::GAP_SCENES,
        &|_| {},
    )
    .map_err(|e| fail(e.to_string()))?;
    let summary = RunSummary {
        agent: job.agent,
        seed: job.seed,
        preset: preset.name.clone(),
        episodes,
        curve: state.history.iter().map(|e| e.l_ar).collect(),
        curve_collided: state.history.iter().map(|e| e.collided).collect(),
        final_l_ar: state.history.last().map_or(f64::NAN, |e| e.l_ar),
        eval,
        train_seconds: earlier.map_or(started.elapsed().as_secs_f64(), |s| s.train_seconds),
    };
    let json = serde_json::to_vec(&summary).expect("summaries serialise");
    fsutil::write_atomic(&summary_path, &json).map_err(|e| StudyError::File {
        path: summary_path.display().to_string(),
        message: e.to_string(),
    })?;
    progress(Progress::Finished {
        job,
        summary: Box::new(summary.clone()),
    });
    Ok(Some(summary))
}

/// Follows a job's session to its end, asking it to stop once `stop` is set:
/// its policy, none if it stopped part-way, or the message it failed with.
fn follow_job(
    session: Session,
    job: Job,
    progress: &(dyn Fn(Progress) + Sync),
    stop: &AtomicBool,
) -> Result<Option<std::sync::Arc<crate::rl::policy::Policy>>, String> {
    let commands = session.commands();
    let mut failure = None;
    let mut stopped = false;
    for event in session.subscribe() {
        if stop.load(Ordering::SeqCst) && !stopped {
            // Checkpointed by the session as it stops.
            stopped = commands.send(crate::store::session::Command::Stop).is_ok();
        }
        match &event {
            Event::Episode(e) => progress(Progress::Episode {
                job,
                episode: e.episode,
                l_ar: e.l_ar,
            }),
            Event::Failed { message, .. } => failure = Some(message.clone()),
            _ => {}
        }
        if event.is_final() {
            break;
        }
    }
    let policy = session.policy();
    session.join();
    if let Some(message) = failure {
        return Err(message);
    }
    Ok((!stopped).then_some(policy))
}

/// One job's end: its summary, none if it was stopped part-way, or its error.
type JobResult = Result<Option<RunSummary>, StudyError>;

/// Runs the jobs on the workers' threads; returns every summary (in job
/// order), or, once the stop flag is set, `Stopped` with what was done.
pub fn run_jobs(
    preset: &Preset,
    jobs: &[Job],
    episodes: usize,
    out: &Path,
    demos: &[Transition],
    workers: &Workers,
) -> Result<Vec<RunSummary>, StudyError> {
    for (i, job) in jobs.iter().enumerate() {
        if jobs[..i].contains(job) {
            return Err(StudyError::DuplicateJob {
                agent: job.agent,
                seed: job.seed,
            });
        }
    }
    let next = Mutex::new(0usize);
    let results: Mutex<Vec<Option<JobResult>>> = Mutex::new(jobs.iter().map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..workers.threads.max(1).min(jobs.len().max(1)) {
            scope.spawn(|| loop {
                if workers.stop.load(Ordering::SeqCst) {
                    break;
                }
                let k = {
                    let mut n = next.lock().unwrap_or_else(|p| p.into_inner());
                    let k = *n;
                    *n += 1;
                    k
                };
                let Some(&job) = jobs.get(k) else { break };
                let demos = if job.agent == AgentKind::Ddpg {
                    &[][..]
                } else {
                    demos
                };
                let r = run_job(
                    preset,
                    job,
                    episodes,
                    out,
                    demos,
                    workers.progress,
                    workers.stop,
                );
                results.lock().unwrap_or_else(|p| p.into_inner())[k] = Some(r);
            });
        }
    });
    let results = results.into_inner().unwrap_or_else(|p| p.into_inner());
    if workers.stop.load(Ordering::SeqCst) {
        let count =
            |f: &dyn Fn(&Option<JobResult>) -> bool| results.iter().filter(|r| f(r)).count();
        return Err(StudyError::Stopped {
            finished: count(&|r| matches!(r, Some(Ok(Some(_))))),
            checkpointed: count(&|r| matches!(r, Some(Ok(None)))),
            waiting: count(&|r| r.is_none()),
            of: jobs.len(),
        });
    }
    results
        .into_iter()
        .map(|r| {
            r.expect("every job ran")
                .map(|s| s.expect("a job not stopped has its summary"))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_jobs() {
        let agents = [AgentKind::Ibc, AgentKind::Ddpg];
        let mut all = jobs(&agents, 5, (1, 1));
        assert_eq!(all.len(), 10);
        // Seed by seed: every agent of seed 1 first.
        assert_eq!((all[0].seed, all[1].seed, all[2].seed), (1, 1, 2));
        all.sort_by_key(|j| (j.agent, j.seed));
        let mut merged: Vec<Job> = (1..=3).flat_map(|i| jobs(&agents, 5, (i, 3))).collect();
        merged.sort_by_key(|j| (j.agent, j.seed));
        assert_eq!(merged, all);
        assert_eq!(parse_shard("2/3").unwrap(), (2, 3));
        for bad in ["0/3", "4/3", "x", "1/0", "1/2/3"] {
            assert!(parse_shard(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_tiny_study_runs_resumes_and_skips_finished_jobs() {
        let mut p = Preset::shipped("quick").unwrap();
        p.dmp.steps = 60;
        p.agent.update_after = 60;
        p.train.eval_episodes = 3;
        let demos = crate::rl::train::random_transitions(
            &p,
            1000,
            &mut <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(2),
        )
        .unwrap();
        let out = tempfile::tempdir().unwrap();
        let js = jobs(&[AgentKind::Ibc, AgentKind::Ddpg], 2, (1, 1));
        let quiet = |_: Progress| {};
        let go = AtomicBool::new(false);
        let workers = |threads, progress| Workers {
            threads,
            progress,
            stop: &go,
        };
        let first = run_jobs(&p, &js, 3, out.path(), &demos, &workers(2, &quiet)).unwrap();
        assert_eq!(first.len(), 4);
        assert!(first
            .iter()
            .all(|s| s.curve.len() == 3 && s.eval.episodes == 3));
        let skipped = std::sync::atomic::AtomicUsize::new(0);
        let count = |e: Progress| {
            if matches!(e, Progress::Skipped { .. }) {
                skipped.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
        };
        let again = run_jobs(&p, &js, 3, out.path(), &demos, &workers(1, &count)).unwrap();
        assert_eq!(again, first);
        assert_eq!(skipped.into_inner(), 4);
        // Stopped before anything runs: nothing is lost, and it says so.
        let stop = AtomicBool::new(true);
        let stopped = Workers {
            threads: 1,
            progress: &quiet,
            stop: &stop,
        };
        let e = run_jobs(&p, &js, 3, out.path(), &demos, &stopped).unwrap_err();
        assert!(
            matches!(
                e,
                StudyError::Stopped {
                    finished: 0,
                    checkpointed: 0,
                    waiting: 4,
                    of: 4
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("run the same command again"), "{e}");
    }
}
