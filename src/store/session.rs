//! A live training session: the trainer on its own thread, driven by commands,
//! publishing its events through a hub (any number of subscribers) and a snapshot
//! of the current policy. The CLI, the console and the browser view are its clients.

use crate::rl::config::HyperChange;
use crate::rl::policy::Policy;
use crate::rl::train::{EpisodeEvent, TrainError, Trainer, TrainingPath};
use crate::store::hub::{Hub, Subscriber};
use crate::store::run::{LogLine, RunDir, RunError, RunNote};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex, RwLock};
use std::thread::JoinHandle;

/// What a client can ask of a running session (applied between episodes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "command", rename_all = "snake_case")]
pub enum Command {
    Pause,
    Resume,
    /// Checkpoint and end the session.
    Stop,
    /// Checkpoint now.
    Save,
    /// Change hyperparameters from the next episode on.
    Set(HyperChange),
}

/// What a session reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Event {
    Episode(EpisodeEvent),
    Paused {
        episode: usize,
    },
    Resumed {
        episode: usize,
    },
    Saved {
        episode: usize,
    },
    HyperChanged {
        episode: usize,
        change: HyperChange,
    },
    /// A command could not be applied; the run goes on unchanged.
    Rejected {
        message: String,
    },
    /// The episode target was reached.
    Finished {
        episode: usize,
    },
    /// Stopped on request.
    Stopped {
        episode: usize,
    },
    /// Training cannot go on (divergence, disk error); the last good checkpoint is kept.
    Failed {
        episode: usize,
        message: String,
    },
}

impl Event {
    /// The session is over after this event.
    pub fn is_final(&self) -> bool {
        matches!(
            self,
            Event::Finished { .. } | Event::Stopped { .. } | Event::Failed { .. }
        )
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error(transparent)]
    Train(#[from] TrainError),
    #[error(transparent)]
    Run(#[from] RunError),
}

/// What the worker does after a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Flow {
    Continue,
    End,
}

/// The training thread's state: the trainer, where it logs, and who listens.
struct Worker {
    trainer: Trainer,
    target: usize,
    run: Option<RunDir>,
    checkpoint_every: usize,
    paused: bool,
    events: Hub<Event>,
    policy: Arc<RwLock<Arc<Policy>>>,
    paths: Arc<Mutex<VecDeque<Arc<TrainingPath>>>>,
}

impl Worker {
    fn episode(&self) -> usize {
        self.trainer.episode()
    }

    fn save(&self) -> Result<(), RunError> {
        match &self.run {
            Some(dir) => dir.checkpoint(&self.trainer.snapshot()),
            None => Ok(()),
        }
    }

    fn publish(&self, event: Event) {
        self.events.publish(event);
    }

    /// Applies one command and reports it.
    fn handle(&mut self, command: Command) -> Flow {
        let episode = self.episode();
        match command {
            Command::Pause => {
                self.paused = true;
                self.publish(Event::Paused { episode });
            }
            Command::Resume => {
                self.paused = false;
                self.publish(Event::Resumed { episode });
            }
            Command::Save => match self.save() {
                Ok(()) => self.publish(Event::Saved { episode }),
                Err(e) => self.publish(Event::Rejected {
                    message: e.to_string(),
                }),
            },
            Command::Set(change) => match self.change(&change) {
                Ok(()) => self.publish(Event::HyperChanged { episode, change }),
                Err(message) => self.publish(Event::Rejected { message }),
            },
            Command::Stop => {
                match self.save() {
                    Ok(()) => self.publish(Event::Stopped { episode }),
                    Err(e) => self.publish(Event::Failed {
                        episode,
                        message: e.to_string(),
                    }),
                }
                return Flow::End;
            }
        }
        Flow::Continue
    }

    /// A validated change of hyperparameters, logged, and checkpointed so that a
    /// resumed run has it too.
    fn change(&mut self, change: &HyperChange) -> Result<(), String> {
        let preset = self
            .trainer
            .preset()
            .with_change(change)
            .map_err(|e| e.to_string())?;
        self.trainer.set_preset(preset);
        if let Some(dir) = self.run.as_mut() {
            let note = RunNote::HyperChanged {
                episode: self.trainer.episode(),
                change: change.clone(),
            };
            dir.log(&LogLine::Note(note)).map_err(|e| e.to_string())?;
        }
        self.save().map_err(|e| e.to_string())
    }

    /// One episode, logged; or the end of the run once the target is reached.
    fn step(&mut self) -> Result<Event, SessionError> {
        if self.episode() >= self.target {
            self.save()?;
            return Ok(Event::Finished {
                episode: self.episode(),
            });
        }
        let (event, path) = self.trainer.run_episode_traced()?;
        *self.policy.write().unwrap_or_else(|p| p.into_inner()) = Arc::new(self.trainer.policy());
        {
            let mut paths = self.paths.lock().unwrap_or_else(|p| p.into_inner());
            if paths.len() == PATHS_KEPT {
                paths.pop_front();
            }
            paths.push_back(Arc::new(path));
        }
        if let Some(dir) = self.run.as_mut() {
            dir.log(&LogLine::Episode(event.clone()))?;
        }
        if event.episode % self.checkpoint_every.max(1) == 0 {
            self.save()?;
        }
        Ok(Event::Episode(event))
    }

    /// Commands first (all that wait, or the next one while paused), then an episode.
    fn run(mut self, commands: Receiver<Command>) {
        loop {
            let command = if self.paused {
                match commands.recv() {
                    Ok(c) => Some(c),
                    Err(_) => {
                        // Every client is gone while paused: keep what there is.
                        let _ = self.save();
                        break;
                    }
                }
            } else {
                commands.try_recv().ok()
            };
            if let Some(c) = command {
                if self.handle(c) == Flow::End {
                    break;
                }
                continue;
            }
            // A bug in an episode fails the run, as an error does; the last
            // checkpoint stays as it was written.
            let what = format!("episode {}", self.episode() + 1);
            let step = crate::util::guard::guarded(&what, || self.step())
                .and_then(|r| r.map_err(|e| e.to_string()));
            match step {
                Ok(event) => {
                    let last = event.is_final();
                    self.publish(event);
                    if last {
                        break;
                    }
                }
                Err(message) => {
                    self.publish(Event::Failed {
                        episode: self.episode() + 1,
                        message,
                    });
                    break;
                }
            }
        }
        self.events.close();
    }
}

pub struct Session {
    commands: Sender<Command>,
    events: Hub<Event>,
    policy: Arc<RwLock<Arc<Policy>>>,
    paths: Arc<Mutex<VecDeque<Arc<TrainingPath>>>>,
    handle: Option<JoinHandle<()>>,
}

/// Recent training paths a session keeps for the views.
pub const PATHS_KEPT: usize = 31;

impl Session {
    /// Starts training on a new thread until `episodes` are done. With a run
    /// directory, every episode is logged and a checkpoint written every
    /// `checkpoint_every` episodes and at the end.
    pub fn start(
        trainer: Trainer,
        episodes: usize,
        run: Option<RunDir>,
        checkpoint_every: usize,
    ) -> Session {
        let (commands, command_rx) = mpsc::channel::<Command>();
        let events = Hub::new();
        let policy = Arc::new(RwLock::new(Arc::new(trainer.policy())));
        let paths = Arc::new(Mutex::new(VecDeque::with_capacity(PATHS_KEPT)));
        let worker = Worker {
            trainer,
            target: episodes,
            run,
            checkpoint_every,
            paused: false,
            events: events.clone(),
            policy: Arc::clone(&policy),
            paths: Arc::clone(&paths),
        };
        let handle = std::thread::spawn(move || worker.run(command_rx));
        Session {
            commands,
            events,
            policy,
            paths,
            handle: Some(handle),
        }
    }

    pub fn send(&self, command: Command) {
        // A finished session ignores commands.
        let _ = self.commands.send(command);
    }

    /// A way to send it commands from another thread (a signal handler).
    pub fn commands(&self) -> Sender<Command> {
        self.commands.clone()
    }

    /// Every event of the session, from its first; iterating waits for the next.
    pub fn subscribe(&self) -> Subscriber<Event> {
        self.events.subscribe_from_start()
    }

    /// The current policy, for probing while training goes on.
    pub fn policy(&self) -> Arc<Policy> {
        Arc::clone(&self.policy.read().unwrap_or_else(|p| p.into_inner()))
    }

    /// The paths of the recent training episodes, oldest first.
    pub fn recent_paths(&self) -> Vec<Arc<TrainingPath>> {
        let paths = self.paths.lock().unwrap_or_else(|p| p.into_inner());
        paths.iter().cloned().collect()
    }

    /// Waits for the training thread to end.
    pub fn join(mut self) {
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::agent::AgentKind;
    use crate::rl::config::Preset;

    fn trainer() -> Trainer {
        let p = Preset::shipped("quick").unwrap();
        let demos = crate::rl::train::random_transitions(
            &p,
            2000,
            &mut <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1),
        )
        .unwrap();
        Trainer::new(&p, AgentKind::Ibc, 3, &demos).unwrap()
    }

    fn collect(s: &Session) -> Vec<Event> {
        s.subscribe().collect()
    }

    #[test]
    fn a_session_runs_to_its_target_and_takes_commands() {
        let s = Session::start(trainer(), 3, None, 10);
        s.send(Command::Set(HyperChange {
            lambda_bc: Some(-1.0),
            ..Default::default()
        }));
        s.send(Command::Set(HyperChange {
            actor_lr: Some(1e-4),
            ..Default::default()
        }));
        let events = collect(&s);
        assert!(matches!(
            events.last(),
            Some(Event::Finished { episode: 3 })
        ));
        assert!(events
            .iter()
            .any(|e| matches!(e, Event::Rejected { message } if message.contains("lambda_bc"))));
        assert!(events
            .iter()
            .any(|e| matches!(e, Event::HyperChanged { .. })));
        let episodes: Vec<_> = events
            .iter()
            .filter_map(|e| match e {
                Event::Episode(ev) => Some(ev.episode),
                _ => None,
            })
            .collect();
        assert_eq!(episodes, [1, 2, 3]);
        assert_eq!(s.policy().episode, 3);
        s.join();
    }

    #[test]
    fn pause_holds_training_until_resume_and_stop_ends_it() {
        let s = Session::start(trainer(), 1000, None, 10);
        let mut events = s.subscribe();
        s.send(Command::Pause);
        // Episodes may run before the pause arrives; none after it.
        let episode = loop {
            match events.recv() {
                Some(Event::Paused { episode }) => break episode,
                Some(Event::Episode(_)) => continue,
                other => panic!("{other:?}"),
            }
        };
        // Commands are taken in order while paused: a save answers before any episode.
        s.send(Command::Save);
        assert_eq!(events.recv(), Some(Event::Saved { episode }));
        assert_eq!(s.policy().episode, episode);
        s.send(Command::Resume);
        assert_eq!(events.recv(), Some(Event::Resumed { episode }));
        s.send(Command::Stop);
        let rest: Vec<Event> = events.collect();
        assert!(
            matches!(rest.last(), Some(Event::Stopped { .. })),
            "{rest:?}"
        );
        s.join();
    }

    #[test]
    fn a_hyperparameter_change_is_logged_and_survives_a_resume() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run");
        let t = trainer();
        let run = RunDir::create(&dir, &t.snapshot(), 2).unwrap();
        let s = Session::start(t, 2, Some(run), 10);
        s.send(Command::Set(HyperChange {
            lambda_bc: Some(0.5),
            ..Default::default()
        }));
        assert!(matches!(
            collect(&s).last(),
            Some(Event::Finished { episode: 2 })
        ));
        s.join();
        let log = || std::fs::read_to_string(dir.join("events.jsonl")).unwrap();
        let before = log();
        assert!(before.contains(r#""event":"hyper_changed""#), "{before}");
        let (_, state, _) = RunDir::resume(&dir).unwrap();
        assert_eq!(state.preset.agent.lambda_bc, 0.5);
        assert_eq!(log(), before);
    }
}
