//! A live training session: the trainer on its own thread, driven by commands,
//! publishing one event per episode and a snapshot of the current policy.
//! The CLI, the terminal UI and the browser view are thin clients of it.

use crate::policy::Policy;
use crate::run::RunDir;
use crate::train::{EpisodeEvent, Trainer};
use serde::{Deserialize, Serialize};
use std::sync::mpsc::{self, Receiver, Sender, TryRecvError};
use std::sync::{Arc, RwLock};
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

/// Hyperparameters that may change during a run; absent fields stay as they are.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HyperChange {
    pub lambda_bc: Option<f64>,
    pub actor_lr: Option<f64>,
    pub critic_lr: Option<f64>,
    pub action_noise_variance: Option<f64>,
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

pub struct Session {
    commands: Sender<Command>,
    events: Receiver<Event>,
    policy: Arc<RwLock<Arc<Policy>>>,
    handle: Option<JoinHandle<()>>,
}

impl Session {
    /// Starts training on a new thread until `episodes` are done. With a run
    /// directory, every episode is logged and a checkpoint written every
    /// `checkpoint_every` episodes and at the end.
    pub fn start(
        mut trainer: Trainer,
        episodes: usize,
        mut run: Option<RunDir>,
        checkpoint_every: usize,
    ) -> Session {
        let (command_tx, command_rx) = mpsc::channel::<Command>();
        let (event_tx, event_rx) = mpsc::channel::<Event>();
        let policy = Arc::new(RwLock::new(Arc::new(trainer.policy())));
        let shared = Arc::clone(&policy);
        let handle = std::thread::spawn(move || {
            // A client that went away does not stop training; its events are dropped.
            let send = |e: Event| {
                let _ = event_tx.send(e);
            };
            let save = |trainer: &mut Trainer, run: &Option<RunDir>| -> Result<(), String> {
                match run {
                    Some(dir) => dir
                        .checkpoint(trainer.snapshot_state())
                        .map_err(|e| e.to_string()),
                    None => Ok(()),
                }
            };
            let mut paused = false;
            loop {
                let episode = trainer.state.episode;
                let command = if paused {
                    command_rx.recv().ok()
                } else {
                    match command_rx.try_recv() {
                        Ok(c) => Some(c),
                        Err(TryRecvError::Empty) => None,
                        Err(TryRecvError::Disconnected) => None,
                    }
                };
                match command {
                    Some(Command::Pause) => {
                        paused = true;
                        send(Event::Paused { episode });
                        continue;
                    }
                    Some(Command::Resume) => {
                        paused = false;
                        send(Event::Resumed { episode });
                        continue;
                    }
                    Some(Command::Save) => {
                        match save(&mut trainer, &run) {
                            Ok(()) => send(Event::Saved { episode }),
                            Err(message) => send(Event::Rejected { message }),
                        }
                        continue;
                    }
                    Some(Command::Set(change)) => {
                        match apply(&trainer, &change) {
                            Ok(preset) => {
                                trainer.set_preset(preset);
                                send(Event::HyperChanged { episode, change });
                            }
                            Err(message) => send(Event::Rejected { message }),
                        }
                        continue;
                    }
                    Some(Command::Stop) => {
                        match save(&mut trainer, &run) {
                            Ok(()) => send(Event::Stopped { episode }),
                            Err(message) => send(Event::Failed { episode, message }),
                        }
                        return;
                    }
                    None if paused => {
                        // Every client is gone while paused: keep what there is.
                        let _ = save(&mut trainer, &run);
                        return;
                    }
                    None => {}
                }
                if episode >= episodes {
                    match save(&mut trainer, &run) {
                        Ok(()) => send(Event::Finished { episode }),
                        Err(message) => send(Event::Failed { episode, message }),
                    }
                    return;
                }
                match trainer.run_episode() {
                    Ok(event) => {
                        let logged = match run.as_mut() {
                            Some(dir) => dir.log(&event).map_err(|e| e.to_string()),
                            None => Ok(()),
                        };
                        let saved = if event.episode % checkpoint_every.max(1) == 0 {
                            save(&mut trainer, &run)
                        } else {
                            Ok(())
                        };
                        *shared.write().unwrap_or_else(|p| p.into_inner()) =
                            Arc::new(trainer.policy());
                        send(Event::Episode(event));
                        if let Err(message) = logged.and(saved) {
                            send(Event::Failed {
                                episode: episode + 1,
                                message,
                            });
                            return;
                        }
                    }
                    Err(e) => {
                        send(Event::Failed {
                            episode: episode + 1,
                            message: e.to_string(),
                        });
                        return;
                    }
                }
            }
        });
        Session {
            commands: command_tx,
            events: event_rx,
            policy,
            handle: Some(handle),
        }
    }

    pub fn send(&self, command: Command) {
        // A finished session ignores commands.
        let _ = self.commands.send(command);
    }

    pub fn events(&self) -> &Receiver<Event> {
        &self.events
    }

    /// The current policy, for probing while training goes on.
    pub fn policy(&self) -> Arc<Policy> {
        Arc::clone(&self.policy.read().unwrap_or_else(|p| p.into_inner()))
    }

    /// Waits for the training thread to end.
    pub fn join(mut self) {
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// The preset with a change applied, validated.
fn apply(trainer: &Trainer, change: &HyperChange) -> Result<crate::config::Preset, String> {
    let mut p = trainer.state.preset.clone();
    let a = &mut p.agent;
    if let Some(v) = change.lambda_bc {
        a.lambda_bc = v;
    }
    if let Some(v) = change.actor_lr {
        a.actor_lr = v;
    }
    if let Some(v) = change.critic_lr {
        a.critic_lr = v;
    }
    if let Some(v) = change.action_noise_variance {
        a.action_noise_variance = v;
    }
    p.validate("hyperparameter change")
        .map_err(|e| e.to_string())?;
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::AgentKind;
    use crate::config::Preset;

    fn trainer() -> Trainer {
        let p = Preset::shipped("quick").unwrap();
        let demos = crate::train::random_transitions(
            &p,
            2000,
            &mut <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1),
        );
        Trainer::new(&p, AgentKind::Ibc, 3, &demos).unwrap()
    }

    fn collect(s: &Session) -> Vec<Event> {
        let mut out = vec![];
        while let Ok(e) = s.events().recv() {
            let last = e.is_final();
            out.push(e);
            if last {
                break;
            }
        }
        out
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
        s.send(Command::Pause);
        let first = s.events().recv().unwrap();
        let Event::Paused { episode } = first else {
            panic!("{first:?}")
        };
        assert!(s
            .events()
            .recv_timeout(std::time::Duration::from_millis(200))
            .is_err());
        assert_eq!(s.policy().episode, episode);
        s.send(Command::Resume);
        s.send(Command::Stop);
        let events = collect(&s);
        assert!(matches!(events.last(), Some(Event::Stopped { .. })));
        s.join();
    }
}
