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
                    show(&runtime, &mut views);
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

    /// A flag that stops the loop when set (and the host woken): for a
    /// Ctrl-C handler.
    pub fn stopper(&self) -> impl Fn() + Send + 'static {
        let (stop, requests) = (Arc::clone(&self.stop), self.requests());
        move || {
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
