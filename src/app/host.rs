//! The one main loop: a thread that owns the runtime (and so `App`), applies
//! what arrives, and shows the state to its views after each round. The
//! console and the browser view's server are peers: each is a `View`, asks
//! through `Requests`, and neither knows of the other.

use super::runtime::{Requests, Runtime};
use super::App;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// The longest the loop waits for something to arrive before it shows the
/// state again (the clock moves on).
const ROUND: Duration = Duration::from_millis(50);

/// Something that shows the core's state: told after every round on the
/// host's thread, so it must be quick (copy what it needs, send it on).
pub trait View: Send {
    fn show(&mut self, runtime: &Runtime);
}

pub struct Host {
    requests: Requests,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<App>>,
}

impl Host {
    /// Runs `runtime` on a thread of its own, showing its state to `views`.
    pub fn start(mut runtime: Runtime, mut views: Vec<Box<dyn View>>) -> Host {
        let requests = runtime.requests();
        let stop = Arc::new(AtomicBool::new(false));
        let stopping = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("core".into())
            .spawn(move || {
                let show = |runtime: &Runtime, views: &mut Vec<Box<dyn View>>| {
                    for v in views.iter_mut() {
                        v.show(runtime);
                    }
                };
                while !stopping.load(Ordering::SeqCst) {
                    let shown = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        show(&runtime, &mut views)
                    }));
                    if let Err(panic) = shown {
                        // The arm stops before any view (the page, its e-stop) goes.
                        runtime.halt();
                        std::panic::resume_unwind(panic);
                    }
                    runtime.wait(ROUND);
                }
                // Every run writes its checkpoint; the views see them stop.
                runtime.shutdown();
                show(&runtime, &mut views);
                drop(views);
                runtime.app().clone()
            })
            .expect("the core's thread starts");
        Host {
            requests,
            stop,
            thread: Some(thread),
        }
    }

    /// How a view asks the core.
    pub fn requests(&self) -> Requests {
        self.requests.clone()
    }

    /// Stops the loop (and wakes the host), the arm e-stopped at once if a
    /// plan or a scan moves it: for a Ctrl-C handler.
    pub fn stopper(&self) -> impl Fn() + Send + 'static {
        let (stop, requests) = (Arc::clone(&self.stop), self.requests());
        move || {
            requests.stop_arm();
            stop.store(true, Ordering::SeqCst);
            requests.wake();
        }
    }

    /// Waits for the loop to end (`stopper`), every run stopped and
    /// checkpointed; the last state.
    pub fn join(mut self) -> App {
        let thread = self.thread.take().expect("joined once");
        thread
            .join()
            .unwrap_or_else(|e| std::panic::resume_unwind(e))
    }

    /// Stops the loop (every run stopped and checkpointed); the last state.
    pub fn stop(self) -> App {
        (self.stopper())();
        self.join()
    }
}

impl Drop for Host {
    fn drop(&mut self) {
        if let Some(thread) = self.thread.take() {
            (self.stopper())();
            let _ = thread.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::runtime::{Reply, Request};
    use crate::app::stack::StackMsg;
    use crate::app::{Msg, Task};
    use std::sync::mpsc;

    /// Tells the test each state it was shown (the probe's revision).
    struct Seen(mpsc::Sender<u64>);

    impl View for Seen {
        fn show(&mut self, runtime: &Runtime) {
            let _ = self.0.send(runtime.app().probe.revision);
        }
    }

    #[test]
    fn requests_get_their_own_replies_through_the_host_and_views_see_the_state() {
        let preset = crate::rl::config::Preset::shipped("quick").unwrap();
        let app = App::new(crate::rl::task::fixed_scene(&preset.task), 1);
        let (tx, shown) = mpsc::channel();
        let host = Host::start(
            Runtime::new(app, std::path::PathBuf::from("runs")),
            vec![Box::new(Seen(tx))],
        );
        let requests = host.requests();
        let probe = requests.ask(Request::Probe {
            goal: [0.4, 0.3, 0.1],
            obstacle: [0.1, 0.1, 0.16],
            policy: None,
        });
        let refused = requests.ask(Request::Msg(Box::new(Msg::Stack(StackMsg::Confirm {
            revision: 3,
        }))));
        let unknown = requests.ask(Request::Probe {
            goal: [0.4, 0.3, 0.1],
            obstacle: [0.1, 0.1, 0.16],
            policy: Some("robto".into()),
        });
        match probe.unwrap().blocking_recv().unwrap() {
            Reply::Probe(r) => assert_eq!((r.revision, r.episode.scene.goal), (1, [0.4, 0.3, 0.1])),
            other => panic!("{other:?}"),
        }
        match refused.unwrap().blocking_recv().unwrap() {
            Reply::Refused(r) => {
                assert_eq!(r.task, Task::Stack);
                assert_eq!(r.to_string(), "stack: no scene to confirm");
            }
            other => panic!("{other:?}"),
        }
        match unknown.unwrap().blocking_recv().unwrap() {
            Reply::Refused(r) => assert!(r.why.contains("robot"), "the nearest name: {r}"),
            other => panic!("{other:?}"),
        }
        let last = host.stop();
        // The view was shown the probe's new revision (stopping dropped the
        // views, so everything they were sent is in the channel).
        assert!(shown.try_iter().any(|revision| revision == 1));
        assert_eq!(last.probe.revision, 1);
        assert!(
            last.notices
                .iter()
                .any(|n| n.kind == crate::app::Kind::Refusal
                    && n.text == "stack: no scene to confirm")
        );
    }
}
