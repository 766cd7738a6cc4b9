//! The link to a Gen3 held for as long as a view runs: a session opened at
//! start, the arm's state and pose read twice a second and reported, a lost
//! session opened again with backoff, and plans run on the session it holds.

use super::client::{Credentials, KortexError, Timing};
use super::KortexArm;
use crate::arm::poses::{still, PoseLog};
use crate::arm::scan::ScanMove;
use crate::arm::{Arm, Link};
use crate::geom::Pose;
use crate::util::guard::guarded;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The arm's state and pose are read this often while nothing runs.
pub const POLL_EVERY: Duration = Duration::from_millis(500);
/// The first wait before a session is opened again; it doubles up to `RETRY_MOST`.
pub const RETRY_FIRST: Duration = Duration::from_millis(500);
pub const RETRY_MOST: Duration = Duration::from_secs(16);
/// How often the keeper looks at the e-stop and at being told to end.
const TICK: Duration = Duration::from_millis(5);

struct Shared {
    /// The session held, if one is open; a run holds the lock while it moves.
    arm: Mutex<Option<KortexArm>>,
    ending: AtomicBool,
    /// Every tool pose the keeper measured, with when.
    poses: PoseLog,
}

impl Shared {
    fn arm(&self) -> MutexGuard<'_, Option<KortexArm>> {
        self.arm.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// The held link; dropping it closes the session.
pub struct HeldLink {
    shared: Arc<Shared>,
    keeper: Option<JoinHandle<()>>,
}

/// A handle a run thread uses to run on the held session.
#[derive(Clone)]
pub struct Session(Arc<Shared>);

impl HeldLink {
    /// Opens the session on a thread of its own and keeps it: `report` is
    /// told every change of the link. The operator's e-stop (`estop`) goes to
    /// the arm whether or not a plan runs.
    pub fn start(
        address: String,
        credentials: Credentials,
        estop: Arc<AtomicBool>,
        report: impl Fn(Link) + Send + 'static,
    ) -> HeldLink {
        let shared = Arc::new(Shared {
            arm: Mutex::new(None),
            ending: AtomicBool::new(false),
            poses: PoseLog::default(),
        });
        let keeper = {
            let shared = Arc::clone(&shared);
            std::thread::spawn(move || {
                let keep = || keep(&shared, &address, &credentials, &estop, &report);
                if let Err(why) = guarded("keeping the link to the arm", keep) {
                    report(Link::Down {
                        why,
                        retry_in: None,
                    });
                }
            })
        };
        HeldLink {
            shared,
            keeper: Some(keeper),
        }
    }

    pub fn session(&self) -> Session {
        Session(Arc::clone(&self.shared))
    }

    /// The tool poses the link measured: where the camera was for each frame.
    pub fn poses(&self) -> PoseLog {
        self.shared.poses.clone()
    }
}

impl Drop for HeldLink {
    fn drop(&mut self) {
        self.shared.ending.store(true, Ordering::SeqCst);
        if let Some(keeper) = self.keeper.take() {
            let _ = keeper.join();
        }
        if let Some(mut arm) = self.shared.arm().take() {
            arm.close();
        }
    }
}

impl Session {
    /// Runs `work` on the held session, with the e-stop watched; without a
    /// session (the link dropped after the dispatch was accepted; the views
    /// show why), runs nothing.
    pub fn run<R>(
        &self,
        estop: &Arc<AtomicBool>,
        work: impl FnOnce(&mut dyn Arm) -> R,
    ) -> Result<R, String> {
        self.hold(estop, "plan", |arm| work(arm))
    }

    /// `work` on the open session, the e-stop watched (`what` says what did
    /// not start without one).
    fn hold<R>(
        &self,
        estop: &Arc<AtomicBool>,
        what: &str,
        work: impl FnOnce(&mut KortexArm) -> R,
    ) -> Result<R, String> {
        let mut held = self.0.arm();
        match held.as_mut().filter(|a| !a.is_closed()) {
            Some(arm) => {
                arm.watch_estop(Arc::clone(estop));
                Ok(work(arm))
            }
            None => Err(format!(
                "the link to the arm went down before the {what} started: nothing sent"
            )),
        }
    }
}

/// A scan move waits this long at most for the tool to come to rest.
const STILL_WITHIN: Duration = Duration::from_secs(3);

impl Session {
    /// Runs a confirmed scan move on the held session, with the e-stop
    /// watched: the tool measured where the move was checked from (else
    /// nothing is sent), the move, then the tool's pose read until two in a
    /// row agree (it is still). Each pose measured goes to the pose log, so a
    /// frame taken after the move is detected at the pose it ended at.
    pub fn scan(
        &self,
        estop: &Arc<AtomicBool>,
        scan: &ScanMove,
        on_pose: &mut dyn FnMut(crate::arm::Pose),
    ) -> Result<Pose, String> {
        self.hold(estop, "scan", |arm| {
            let measure = |arm: &mut KortexArm| -> Result<Pose, String> {
                let pose = arm.check_link().map_err(|e| e.to_string())?.pose();
                self.0.poses.record(std::time::SystemTime::now(), pose);
                Ok(pose)
            };
            scan.starts_at(&measure(arm)?)?;
            arm.execute(&scan.dispatch, on_pose)
                .map_err(|e| e.to_string())?;
            until_still(arm, measure)
        })?
    }
}

/// The tool's pose once two measured in a row agree, at most `STILL_WITHIN`.
fn until_still(
    arm: &mut KortexArm,
    measure: impl Fn(&mut KortexArm) -> Result<Pose, String>,
) -> Result<Pose, String> {
    let waited = Instant::now();
    let mut last = measure(arm)?;
    loop {
        std::thread::sleep(arm.pose_every);
        let now = measure(arm)?;
        if still(&last, &now) {
            return Ok(now);
        }
        if waited.elapsed() > STILL_WITHIN {
            return Err(format!(
                "the tool did not come to rest within {:.0} s of the scan's end (last at {now})",
                STILL_WITHIN.as_secs_f64()
            ));
        }
        last = now;
    }
}

/// A login the arm refused is not tried again: the same credentials would be
/// refused again (and may lock the account).
fn retried(e: &KortexError) -> bool {
    !matches!(e, KortexError::Rpc { .. })
}

fn keep(
    shared: &Shared,
    address: &str,
    credentials: &Credentials,
    estop: &Arc<AtomicBool>,
    report: &dyn Fn(Link),
) {
    let mut retry = RETRY_FIRST;
    let mut last: Option<Link> = None;
    let say = |link: Link, last: &mut Option<Link>| {
        if last.as_ref() != Some(&link) {
            report(link.clone());
            *last = Some(link);
        }
    };
    // An e-stop pressed while nothing runs goes to the arm once per press.
    let mut press_handled = false;
    // The session's own watcher sends a press at once, even while a pose
    // request the arm is slow to answer holds this loop up. It is armed only
    // while the flag is down: a press already sent is not sent again.
    let mut watched = false;
    let mut next_poll = Instant::now();
    while !shared.ending.load(Ordering::SeqCst) {
        let pressed = estop.load(Ordering::SeqCst);
        press_handled &= pressed;
        let press_new = pressed && !press_handled;
        if Instant::now() < next_poll && !press_new {
            std::thread::sleep(TICK);
            continue;
        }
        let Ok(mut held) = shared.arm.try_lock() else {
            // A run holds the session and reports its own poses.
            say(Link::Busy, &mut last);
            next_poll = Instant::now() + POLL_EVERY;
            continue;
        };
        if press_new {
            press_handled = true;
            if let Some(arm) = held.as_mut() {
                // Sent, and the session ends: a new one starts with its own watcher.
                arm.emergency_stop();
            }
        }
        if let Some(arm) = held.as_mut().filter(|_| !watched && !pressed) {
            arm.watch_estop(Arc::clone(estop));
            watched = true;
        }
        match held.as_mut().filter(|a| !a.is_closed()) {
            Some(arm) => match arm.check_link() {
                Ok(check) => {
                    shared
                        .poses
                        .record(std::time::SystemTime::now(), check.pose());
                    say(Link::Up(check), &mut last);
                    next_poll = Instant::now() + POLL_EVERY;
                }
                Err(e) => {
                    arm.close();
                    let why = format!("the link was lost: {e}");
                    say(
                        Link::Down {
                            why,
                            retry_in: Some(0.0),
                        },
                        &mut last,
                    );
                    next_poll = Instant::now();
                }
            },
            None => {
                // A reason shown stays until the link is up again.
                if !matches!(last, Some(Link::Down { .. })) {
                    say(Link::Connecting, &mut last);
                }
                match KortexArm::connect(address, credentials.clone(), Timing::default()) {
                    Ok(arm) => {
                        *held = Some(arm);
                        watched = false;
                        retry = RETRY_FIRST;
                        next_poll = Instant::now();
                    }
                    Err(e) => {
                        let why = format!("cannot open a session: {e}");
                        if !retried(&e) {
                            say(
                                Link::Down {
                                    why,
                                    retry_in: None,
                                },
                                &mut last,
                            );
                            return;
                        }
                        say(
                            Link::Down {
                                why,
                                retry_in: Some(retry.as_secs_f64()),
                            },
                            &mut last,
                        );
                        next_poll = Instant::now() + retry;
                        retry = (retry * 2).min(RETRY_MOST);
                    }
                }
            }
        }
    }
}

impl std::fmt::Debug for HeldLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HeldLink").finish_non_exhaustive()
    }
}
