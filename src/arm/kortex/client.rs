//! A Kortex session over TCP: one reader thread routes responses to their
//! callers by message id and notifications to their subscribers by handle;
//! a keep-alive thread runs for as long as the session lives. No call blocks
//! past its timeout; once the session is closed (at the end or after a
//! fault) nothing more is sent.

use super::codes;
use super::frame::{self, FrameError, FrameInfo, MessageInfo, Packet, ServiceInfo};
use super::framing::{self, FRAME_TYPE_NOTIFICATION, FRAME_TYPE_REQUEST, FRAME_TYPE_RESPONSE};
use super::messages::{self as m, Rpc};
use crate::util::excerpt;
use prost::Message;
use std::collections::HashMap;
use std::net::{Shutdown, TcpStream, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, AtomicU16, AtomicUsize, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender, SyncSender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

pub const DEFAULT_PORT: u16 = 10000;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KortexError {
    /// Shown with the codes' names and hints (`codes`), the numbers in brackets.
    #[error("{rpc}: {}; {}{}",
        codes::error_code(*code),
        codes::sub_error_code(*sub_code),
        if detail.is_empty() { String::new() } else { format!("; the arm says: {detail}") })]
    Rpc {
        rpc: &'static str,
        code: u32,
        sub_code: u32,
        detail: String,
    },
    /// `hint`: on a link that never answered, what went out and what came back.
    #[error("{rpc}: no reply within {after:.1} s{hint}")]
    Timeout {
        rpc: &'static str,
        after: f64,
        hint: String,
    },
    #[error("{0}")]
    Disconnected(String),
    #[error("{rpc}: the reply does not decode: {why}")]
    Protocol { rpc: &'static str, why: String },
    #[error("the session is closed ({0}): nothing more is sent")]
    Closed(String),
}

/// How a session is opened. The password goes out in CreateSession only; it
/// is in no Debug output and no error.
#[derive(Clone)]
pub struct Credentials {
    pub user: String,
    pub password: String,
}

impl std::fmt::Debug for Credentials {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Credentials { .. }")
    }
}

/// Text from the arm as this program shows, logs and publishes it: the
/// session's credentials replaced by `***`, control characters escaped, at
/// most `excerpt::MAX_MESSAGE_CHARS` characters (a hostile arm can neither
/// leak them nor flood or garble the terminal).
#[derive(Clone, Default)]
pub struct Scrub {
    /// The secrets, longest first (a user name inside the password goes with it).
    secrets: Vec<String>,
}

impl std::fmt::Debug for Scrub {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Scrub { .. }")
    }
}

impl Scrub {
    pub fn new(credentials: &Credentials) -> Scrub {
        let mut secrets: Vec<String> = [&credentials.user, &credentials.password]
            .into_iter()
            .filter(|s| !s.is_empty())
            .cloned()
            .collect();
        secrets.sort_by_key(|s| std::cmp::Reverse(s.len()));
        Scrub { secrets }
    }

    pub fn text(&self, from_arm: &str) -> String {
        let mut text = from_arm.to_string();
        for secret in &self.secrets {
            text = text.replace(secret.as_str(), "***");
        }
        excerpt::message(&text)
    }
}

#[derive(Debug, Clone, Copy)]
pub struct Timing {
    /// No reply to a call within this is a fault.
    pub call_timeout: Duration,
    /// The same for ValidateWaypointList and ExecuteWaypointTrajectory: a
    /// long Cartesian list takes the arm a while (Kinova's Python API waits
    /// 10 s for every call; its C++ API 3 s).
    pub trajectory_call_timeout: Duration,
    /// The robot drops a session whose connection is quiet this long.
    pub connection_timeout: Duration,
    pub session_timeout: Duration,
    /// KeepAlive this often: well within `connection_timeout`.
    pub keep_alive_every: Duration,
}

impl Default for Timing {
    fn default() -> Timing {
        // Kinova's examples: 60000 / 2000 ms.
        Timing {
            call_timeout: Duration::from_secs(3),
            trajectory_call_timeout: Duration::from_secs(10),
            connection_timeout: Duration::from_millis(2000),
            session_timeout: Duration::from_millis(60000),
            keep_alive_every: Duration::from_millis(500),
        }
    }
}

type Waiters = Mutex<HashMap<u16, Sender<Packet>>>;

struct Shared {
    writer: Mutex<TcpStream>,
    waiters: Waiters,
    /// By subscription handle (`NotificationHandle.identifier`).
    subscribers: Mutex<HashMap<u32, SyncSender<Vec<u8>>>>,
    scrub: Scrub,
    next_id: AtomicU16,
    session_id: AtomicU16,
    closed: AtomicBool,
    /// ApplyEmergencyStop has gone out on this session.
    estop_sent: AtomicBool,
    /// Responses matched to a call so far: none means the framing may be off.
    answered: AtomicUsize,
    /// Frames of a type this client does not read: how many, the last one's type.
    strays: Mutex<(usize, u8)>,
    /// Why the link is gone (the reader's last error), once it is.
    lost: Mutex<Option<String>>,
}

impl Shared {
    fn send(&self, rpc: Rpc, payload: Vec<u8>) -> Result<(u16, Receiver<Packet>), KortexError> {
        if self.closed.load(Ordering::SeqCst) {
            return Err(KortexError::Closed(rpc.name.into()));
        }
        if let Some(why) = self.lost.lock().unwrap_or_else(|e| e.into_inner()).clone() {
            return Err(KortexError::Disconnected(why));
        }
        let id = self.next_id.fetch_add(1, Ordering::SeqCst);
        let (tx, rx) = mpsc::channel();
        self.waiters
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(id, tx);
        let packet = Packet {
            frame: FrameInfo::new(FRAME_TYPE_REQUEST),
            service: ServiceInfo::new(rpc.service, rpc.function),
            message: MessageInfo {
                session_id: self.session_id.load(Ordering::SeqCst),
                message_id: id,
            },
            payload,
        };
        let mut w = self.writer.lock().unwrap_or_else(|e| e.into_inner());
        frame::write(&mut *w, &packet)
            .map_err(|e| KortexError::Disconnected(format!("{}: sending failed: {e}", rpc.name)))?;
        Ok((id, rx))
    }

    /// ApplyEmergencyStop, once per session, without waiting for its reply:
    /// nothing queues in front of it but the frame being written.
    fn emergency_stop(&self) -> Option<(u16, Receiver<Packet>)> {
        if self.estop_sent.swap(true, Ordering::SeqCst) {
            return None;
        }
        self.send(m::APPLY_EMERGENCY_STOP, Vec::new()).ok()
    }

    fn forget(&self, id: u16) {
        self.waiters
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .remove(&id);
    }
}

pub struct Client {
    shared: Arc<Shared>,
    timing: Timing,
    reader: Option<JoinHandle<()>>,
    keep_alive: Option<(Sender<()>, JoinHandle<()>)>,
    estop_watch: Option<(Sender<()>, JoinHandle<()>)>,
    pub address: String,
}

impl std::fmt::Debug for Client {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Client")
            .field("address", &self.address)
            .field("session_id", &self.session_id())
            .finish_non_exhaustive()
    }
}

impl Client {
    /// Connects, creates the session (adopting its id) and starts the
    /// keep-alive. Any failure closes what was opened.
    pub fn connect(
        address: &str,
        credentials: Credentials,
        timing: Timing,
    ) -> Result<Client, KortexError> {
        let addr = address
            .to_socket_addrs()
            .map_err(|e| KortexError::Disconnected(format!("{address}: {e}")))?
            .next()
            .ok_or_else(|| KortexError::Disconnected(format!("{address}: no address")))?;
        let stream = TcpStream::connect_timeout(&addr, timing.call_timeout)
            .map_err(|e| KortexError::Disconnected(format!("connecting to {address}: {e}")))?;
        let _ = stream.set_nodelay(true);
        let _ = stream.set_write_timeout(Some(timing.call_timeout));
        let read_half = stream
            .try_clone()
            .map_err(|e| KortexError::Disconnected(format!("{address}: {e}")))?;
        let shared = Arc::new(Shared {
            writer: Mutex::new(stream),
            waiters: Mutex::new(HashMap::new()),
            subscribers: Mutex::new(HashMap::new()),
            next_id: AtomicU16::new(1),
            session_id: AtomicU16::new(0),
            closed: AtomicBool::new(false),
            estop_sent: AtomicBool::new(false),
            answered: AtomicUsize::new(0),
            strays: Mutex::new((0, 0)),
            lost: Mutex::new(None),
            scrub: Scrub::new(&credentials),
        });
        let reader = {
            let shared = Arc::clone(&shared);
            std::thread::spawn(move || read_loop(read_half, &shared))
        };
        let mut client = Client {
            shared,
            timing,
            reader: Some(reader),
            keep_alive: None,
            estop_watch: None,
            address: address.to_string(),
        };
        let info = m::CreateSessionInfo {
            username: credentials.user,
            password: credentials.password,
            session_inactivity_timeout: timing.session_timeout.as_millis() as u32,
            connection_inactivity_timeout: timing.connection_timeout.as_millis() as u32,
        };
        let reply = client.call_raw(m::CREATE_SESSION, info.encode_to_vec());
        drop(info);
        let reply = match reply {
            Ok(r) => r,
            Err(e) => {
                client.shutdown();
                return Err(e);
            }
        };
        client
            .shared
            .session_id
            .store(reply.message.session_id, Ordering::SeqCst);
        client.start_keep_alive();
        Ok(client)
    }

    pub fn session_id(&self) -> u16 {
        self.shared.session_id.load(Ordering::SeqCst)
    }

    pub fn timing(&self) -> Timing {
        self.timing
    }

    /// What makes text from the arm fit to show.
    pub fn scrub(&self) -> &Scrub {
        &self.shared.scrub
    }

    pub fn is_closed(&self) -> bool {
        self.shared.closed.load(Ordering::SeqCst)
    }

    fn start_keep_alive(&mut self) {
        let (stop, stopped) = mpsc::channel::<()>();
        let shared = Arc::clone(&self.shared);
        let every = self.timing.keep_alive_every;
        let handle = std::thread::spawn(move || loop {
            match stopped.recv_timeout(every) {
                Err(RecvTimeoutError::Timeout) => match shared.send(m::KEEP_ALIVE, Vec::new()) {
                    // Its reply is not waited for: the reader drops it.
                    Ok((id, _)) => shared.forget(id),
                    Err(_) => return,
                },
                _ => return,
            }
        });
        self.keep_alive = Some((stop, handle));
    }

    /// Sends ApplyEmergencyStop the moment `pressed` is set, from a thread of
    /// its own, whatever call is in flight (a pose request the arm is slow to
    /// answer holds up only the caller).
    pub fn watch_estop(&mut self, pressed: Arc<AtomicBool>) {
        let (stop, stopped) = mpsc::channel::<()>();
        let shared = Arc::clone(&self.shared);
        let handle = std::thread::spawn(move || loop {
            match stopped.recv_timeout(ESTOP_POLL) {
                Err(RecvTimeoutError::Timeout) if pressed.load(Ordering::SeqCst) => {
                    if let Some((id, _)) = shared.emergency_stop() {
                        shared.forget(id);
                    }
                    return;
                }
                Err(RecvTimeoutError::Timeout) => {}
                _ => return,
            }
        });
        self.estop_watch = Some((stop, handle));
    }

    /// ApplyEmergencyStop unless it went out already, its reply briefly waited for.
    pub fn emergency_stop(&self) {
        if let Some((id, rx)) = self.shared.emergency_stop() {
            let _ = rx.recv_timeout(Duration::from_millis(500));
            self.shared.forget(id);
        }
    }

    /// One request and its response (the raw packet), within the call timeout.
    fn call_raw(&self, rpc: Rpc, payload: Vec<u8>) -> Result<Packet, KortexError> {
        self.call_raw_within(rpc, payload, self.timing.call_timeout)
    }

    fn call_raw_within(
        &self,
        rpc: Rpc,
        payload: Vec<u8>,
        timeout: Duration,
    ) -> Result<Packet, KortexError> {
        let (id, rx) = self.shared.send(rpc, payload)?;
        let reply = rx.recv_timeout(timeout);
        self.shared.forget(id);
        let reply = match reply {
            Ok(p) => p,
            Err(RecvTimeoutError::Timeout) => {
                return Err(KortexError::Timeout {
                    rpc: rpc.name,
                    after: timeout.as_secs_f64(),
                    hint: self.framing_hint(),
                })
            }
            Err(RecvTimeoutError::Disconnected) => return Err(self.lost(rpc)),
        };
        if reply.frame.error_code != 0 || reply.frame.sub_error_code != 0 {
            let e = framing::Error::decode(reply.payload.as_slice()).unwrap_or_default();
            return Err(KortexError::Rpc {
                rpc: rpc.name,
                code: if e.error_code != 0 {
                    e.error_code
                } else {
                    u32::from(reply.frame.error_code)
                },
                sub_code: if e.error_sub_code != 0 {
                    e.error_sub_code
                } else {
                    u32::from(reply.frame.sub_error_code)
                },
                detail: self.shared.scrub.text(&e.error_sub_string),
            });
        }
        Ok(reply)
    }

    /// On a link that has never answered a call: what went out, what came back.
    fn framing_hint(&self) -> String {
        if self.shared.answered.load(Ordering::SeqCst) > 0 {
            return String::new();
        }
        let (n, kind) = *self.shared.strays.lock().unwrap_or_else(|e| e.into_inner());
        let heard = match n {
            0 => "nothing came back".to_string(),
            n => format!(
                "{n} frame(s) came back, of frame type {kind}, none a response in this layout"
            ),
        };
        format!(
            " ({heard}; the request went out in the notes' framing ({}): an arm that is up and answers nothing may frame its messages otherwise, see src/arm/kortex/framing.rs)",
            framing::layout()
        )
    }

    fn lost(&self, rpc: Rpc) -> KortexError {
        let why = self
            .shared
            .lost
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
            .unwrap_or_else(|| "the link closed".into());
        KortexError::Disconnected(format!("{}: {why}", rpc.name))
    }

    /// One call: the request encoded, the response decoded.
    pub fn call<Req: Message, Resp: Message + Default>(
        &self,
        rpc: Rpc,
        request: &Req,
    ) -> Result<Resp, KortexError> {
        self.call_within(rpc, request, self.timing.call_timeout)
    }

    pub fn call_within<Req: Message, Resp: Message + Default>(
        &self,
        rpc: Rpc,
        request: &Req,
        timeout: Duration,
    ) -> Result<Resp, KortexError> {
        let reply = self.call_raw_within(rpc, request.encode_to_vec(), timeout)?;
        Resp::decode(reply.payload.as_slice()).map_err(|e| KortexError::Protocol {
            rpc: rpc.name,
            why: e.to_string(),
        })
    }

    /// Routes the notifications of this handle to the receiver: at most
    /// `NOTIFICATIONS_QUEUED` wait there (`deliver`).
    pub fn notifications(&self, handle: u32) -> Receiver<Vec<u8>> {
        let (tx, rx) = mpsc::sync_channel(NOTIFICATIONS_QUEUED);
        self.shared
            .subscribers
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(handle, tx);
        rx
    }

    pub fn forget_notifications(&self, handle: u32) {
        self.shared
            .subscribers
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .remove(&handle);
    }

    /// Closes the session (CloseSession, briefly waited for) and the link;
    /// afterwards nothing is sent. Safe to call more than once.
    pub fn close(&mut self) {
        if !self.is_closed() {
            stop_thread(&mut self.estop_watch);
            stop_thread(&mut self.keep_alive);
            let _ = self.call_raw_within(
                m::CLOSE_SESSION,
                Vec::new(),
                self.timing.call_timeout.min(Duration::from_secs(1)),
            );
        }
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.shared.closed.store(true, Ordering::SeqCst);
        stop_thread(&mut self.estop_watch);
        stop_thread(&mut self.keep_alive);
        let _ = self
            .shared
            .writer
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .shutdown(Shutdown::Both);
        if let Some(reader) = self.reader.take() {
            let _ = reader.join();
        }
    }
}

/// Ends a helper thread (its channel dropped) and waits for it.
fn stop_thread(thread: &mut Option<(Sender<()>, JoinHandle<()>)>) {
    if let Some((stop, handle)) = thread.take() {
        drop(stop);
        let _ = handle.join();
    }
}

/// How often the e-stop watcher looks at the operator's e-stop.
const ESTOP_POLL: Duration = Duration::from_millis(5);

impl Drop for Client {
    fn drop(&mut self) {
        self.close();
    }
}

/// Notifications waiting for their subscriber at most; more are dropped (an
/// arm flooding them costs at most this many of `MAX_NOTIFICATION_BYTES`).
pub const NOTIFICATIONS_QUEUED: usize = 64;
/// The largest notification kept: an ActionNotification is tens of bytes.
pub const MAX_NOTIFICATION_BYTES: usize = 4096;

/// Queues a notification unless it is oversized or the queue is full.
fn deliver(subscriber: &SyncSender<Vec<u8>>, payload: Vec<u8>) {
    if payload.len() <= MAX_NOTIFICATION_BYTES {
        let _ = subscriber.try_send(payload);
    }
}

/// The subscriber a notification is for: the handle in its payload
/// (`ActionNotification.handle.identifier`, field 2), else the low 16 bits of
/// the header's message id. How a real arm keys the header is not settled by
/// any public file; the payload carries its handle either way.
fn subscriber<'a>(
    subs: &'a HashMap<u32, SyncSender<Vec<u8>>>,
    p: &Packet,
) -> Option<&'a SyncSender<Vec<u8>>> {
    if p.payload.len() > MAX_NOTIFICATION_BYTES {
        return None; // `deliver` would drop it: not decoded either
    }
    let in_payload = m::ActionNotification::decode(p.payload.as_slice())
        .ok()
        .and_then(|n| n.handle)
        .and_then(|h| subs.get(&h.identifier));
    in_payload.or_else(|| subs.get(&u32::from(p.message.message_id)))
}

fn read_loop(mut stream: TcpStream, shared: &Shared) {
    let why = loop {
        match frame::read(&mut stream) {
            Ok(p) if p.frame.frame_type == FRAME_TYPE_NOTIFICATION => {
                let subs = shared.subscribers.lock().unwrap_or_else(|e| e.into_inner());
                if let Some(tx) = subscriber(&subs, &p) {
                    deliver(tx, p.payload);
                }
            }
            // A reply of another session (once this one has its id) is not ours.
            Ok(p)
                if p.frame.frame_type == FRAME_TYPE_RESPONSE
                    && !matches!(shared.session_id.load(Ordering::SeqCst), 0)
                    && p.message.session_id != shared.session_id.load(Ordering::SeqCst) =>
            {
                let mut strays = shared.strays.lock().unwrap_or_else(|e| e.into_inner());
                *strays = (strays.0 + 1, p.frame.frame_type);
            }
            Ok(p) if p.frame.frame_type == FRAME_TYPE_RESPONSE => {
                let waiters = shared.waiters.lock().unwrap_or_else(|e| e.into_inner());
                if let Some(tx) = waiters.get(&p.message.message_id) {
                    shared.answered.fetch_add(1, Ordering::SeqCst);
                    let _ = tx.send(p);
                }
            }
            Ok(p) => {
                let mut strays = shared.strays.lock().unwrap_or_else(|e| e.into_inner());
                *strays = (strays.0 + 1, p.frame.frame_type);
            }
            Err(FrameError::Io(e)) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                break "the arm closed the connection".to_string()
            }
            Err(e) => break format!("the link failed: {e}"),
        }
    };
    *shared.lost.lock().unwrap_or_else(|e| e.into_inner()) = Some(why);
    // Callers and subscribers waiting now see the link gone.
    shared
        .waiters
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .clear();
    shared
        .subscribers
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .clear();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_from_the_arm_loses_the_credentials_and_is_escaped_and_bounded() {
        let scrub = Scrub::new(&Credentials {
            user: "admin".into(),
            password: "hunter2-admin".into(),
        });
        let hostile = format!(
            "login failed for admin with password hunter2-admin\u{1b}[2J\u{7}\0{}",
            "x".repeat(900_000)
        );
        let shown = scrub.text(&hostile);
        assert!(
            !shown.contains("admin") && !shown.contains("hunter2"),
            "{shown}"
        );
        assert!(
            shown.starts_with("login failed for *** with password ***\\u{1b}[2J\\u{7}\\0x"),
            "{shown}"
        );
        assert!(!shown.chars().any(char::is_control), "{shown}");
        // 200 characters of it, a few of them escaped, and the mark of the cut.
        assert!(shown.ends_with("xx…"), "{shown}");
        assert!(
            shown.chars().count() < 2 * excerpt::MAX_MESSAGE_CHARS,
            "{shown}"
        );
        assert_eq!(Scrub::default().text("plain"), "plain");
        assert!(!format!("{scrub:?}").contains("hunter2"));
    }

    #[test]
    fn a_subscriber_queues_a_bounded_number_of_small_notifications() {
        let (tx, rx) = mpsc::sync_channel(NOTIFICATIONS_QUEUED);
        for _ in 0..10 * NOTIFICATIONS_QUEUED {
            deliver(&tx, vec![0; 100]);
        }
        deliver(&tx, vec![0; MAX_NOTIFICATION_BYTES + 1]);
        assert_eq!(rx.try_iter().count(), NOTIFICATIONS_QUEUED);
        deliver(&tx, vec![0; MAX_NOTIFICATION_BYTES + 1]);
        assert!(rx.try_recv().is_err(), "an oversized one is dropped");
        deliver(&tx, vec![1; 10]);
        assert_eq!(rx.try_recv().unwrap(), vec![1; 10]);
    }
}
