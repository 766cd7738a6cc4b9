//! HTTP for the page and a websocket for the scene, on one port (tokio +
//! tokio-tungstenite). Each client has a reader, which sends the e-stop at once
//! and queues the rest; a worker, which turns those requests into work on the
//! runtime's thread, in order; and a writer, which sends the replies and what
//! changed in the scene at most `ROUND_EVERY`, coalesced by path. Training never
//! waits on a socket, and the e-stop never waits behind a probe. The
//! operator's connections (opened with the token) run on a thread and runtime
//! of their own (`serve_operators`): what the others send cannot delay theirs.

use super::assets;
use super::protocol::{self, Request, StackRequest, SUBPROTOCOL};
use super::scene::Changes;
use super::{Shared, FRAGMENT, MAX_CLIENTS};
use crate::app::runtime::{Reply, Request as CoreRequest};
use crate::app::scan::ScanMsg;
use crate::app::stack::StackMsg;
use crate::app::Msg;
use crate::geom::scene::StackScene;
use futures_util::{SinkExt, StreamExt};
use serde_json::Value;
use std::collections::hash_map::Entry;
use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{mpsc, oneshot};
use tokio::time::Instant;
use tokio_tungstenite::tungstenite::error::{CapacityError, ProtocolError};
use tokio_tungstenite::tungstenite::handshake::derive_accept_key;
use tokio_tungstenite::tungstenite::protocol::frame::coding::{CloseCode, Data, OpCode};
use tokio_tungstenite::tungstenite::protocol::frame::Frame;
use tokio_tungstenite::tungstenite::protocol::CloseFrame;
use tokio_tungstenite::tungstenite::protocol::{Role, WebSocketConfig};
use tokio_tungstenite::tungstenite::Bytes;
use tokio_tungstenite::tungstenite::{Error as WsError, Message};
use tokio_tungstenite::WebSocketStream;

/// At most one scene round per client this often (about 30 a second).
const ROUND_EVERY: Duration = Duration::from_millis(33);
/// The largest request head taken.
const MAX_HEAD: usize = 16 * 1024;
/// A client that sends no complete request head in this time is dropped.
const HEAD_TIMEOUT: Duration = Duration::from_secs(10);
/// Replies waiting for a client's writer; a client that floods waits for them.
const REPLIES_QUEUED: usize = 64;
/// Requests waiting for a client's worker; past this a request is refused as busy.
const REQUESTS_QUEUED: usize = 64;
/// Frames larger than this close the connection (tungstenite's own limit);
/// text messages above `protocol::MAX_MESSAGE` get an error and the connection stays.
const MAX_FRAME: usize = 1 << 20;
/// What a connection reads into at first; it grows for a larger frame.
const READ_BUFFER: usize = 16 * 1024;
/// Characters of a close frame's reason: its payload is at most 125 bytes
/// with the 2-byte code (the reasons here are ASCII, `cut` adds 3 bytes).
const MAX_CLOSE_REASON: usize = 100;
/// How long a closing connection may take to send its last frames.
const CLOSE_WAIT: Duration = Duration::from_secs(5);
/// A text message of at most this many bytes is parsed by the reader itself,
/// so that an e-stop is taken the moment its frame is read; a larger one goes
/// to the connection's worker as it is and is parsed off the socket's thread.
const READ_AT_ONCE: usize = 1024;
/// A connection that sends nothing for this long is pinged; one that then
/// sends nothing (not even the pong) for as long again is closed.
const IDLE: Duration = Duration::from_secs(30);

/// The first pause after a failed accept (out of file descriptors, say); it
/// doubles up to `ACCEPT_BACKOFF_MAX` while accepting fails.
const ACCEPT_BACKOFF_FIRST: Duration = Duration::from_millis(10);
const ACCEPT_BACKOFF_MAX: Duration = Duration::from_secs(1);

/// The pause after a failed accept, given the one before it (`None` after a success).
fn accept_backoff(previous: Option<Duration>) -> Duration {
    previous.map_or(ACCEPT_BACKOFF_FIRST, |d| (d * 2).min(ACCEPT_BACKOFF_MAX))
}

/// Accepts connections until `stop` fires. A failed accept (EMFILE leaves the
/// connection waiting, so the next accept fails at once) pauses the loop
/// instead of spinning on it.
pub async fn serve(listener: TcpListener, shared: Arc<Shared>, stop: oneshot::Receiver<()>) {
    tokio::pin!(stop);
    let mut backoff = None;
    loop {
        tokio::select! {
            _ = &mut stop => break,
            accepted = listener.accept() => match accepted {
                Ok((stream, _)) => {
                    backoff = None;
                    let _ = stream.set_nodelay(true);
                    tokio::spawn(connection(stream, Arc::clone(&shared)));
                }
                Err(_) => {
                    let pause = accept_backoff(backoff);
                    backoff = Some(pause);
                    tokio::select! {
                        _ = &mut stop => break,
                        _ = tokio::time::sleep(pause) => {}
                    }
                }
            }
        }
    }
}

/// A parsed request head.
#[derive(Debug)]
struct Head {
    method: String,
    path: String,
    query: HashMap<String, String>,
    /// Lower-case names.
    headers: HashMap<String, String>,
}

impl Head {
    fn header(&self, name: &str) -> Option<&str> {
        self.headers.get(name).map(String::as_str)
    }

    fn cookie(&self, name: &str) -> Option<&str> {
        self.header("cookie")?.split(';').find_map(|c| {
            let (k, v) = c.trim().split_once('=')?;
            (k == name).then_some(v)
        })
    }
}

async fn connection(mut stream: TcpStream, shared: Arc<Shared>) {
    let head = match tokio::time::timeout(HEAD_TIMEOUT, read_head(&mut stream)).await {
        Ok(Ok(head)) => head,
        Ok(Err(reason)) => {
            return respond(&mut stream, 400, "text/plain", reason.as_bytes(), &[]).await
        }
        Err(_) => return,
    };
    if let Err((status, reason)) = authorise(&head, &shared) {
        return respond(&mut stream, status, "text/plain", reason.as_bytes(), &[]).await;
    }
    let operator = head
        .query
        .get("token")
        .map(String::as_str)
        .or(head.cookie(COOKIE))
        == Some(shared.token.as_str());
    if head.path == "/ws" {
        if let Err((status, reason)) = upgrade(&mut stream, &head).await {
            return respond(&mut stream, status, "text/plain", reason.as_bytes(), &[]).await;
        }
        if !operator {
            return websocket(stream, shared, false).await;
        }
        // Handed to the operator's thread (`serve_operators`); if that fails the
        // connection closes and the page opens it again.
        if let Ok(stream) = stream.into_std() {
            let _ = shared.operators.send(stream);
        }
        return;
    }
    if head.path == "/estop" {
        return estop_over_http(&mut stream, &head, &shared, operator).await;
    }
    if head.method != "GET" && head.method != "HEAD" {
        let allow = [("Allow", "GET, HEAD".to_string())];
        return respond(&mut stream, 405, "text/plain", b"only GET and HEAD", &allow).await;
    }
    // A token given in the URL becomes a cookie, so the page's own requests carry it.
    let mut extra = Vec::new();
    let token = &shared.token;
    if let Some(given) = head.query.get("token") {
        if given == token {
            extra.push((
                "Set-Cookie",
                format!("{COOKIE}={token}; Path=/; HttpOnly; SameSite=Strict"),
            ));
        }
    }
    let (status, mime, body) = match assets::find(&head.path) {
        Ok(a) => (200, a.mime, a.body),
        Err(Some(reason)) => (503, "text/plain", reason.as_bytes()),
        Err(None) => (404, "text/plain", "not found".as_bytes()),
    };
    let body = if head.method == "HEAD" { &[][..] } else { body };
    respond(&mut stream, status, mime, body, &extra).await;
}

/// A websocket on `stream`, upgraded, for as long as the client stays, or
/// closed at once with the reason when there is no seat for it.
async fn websocket(stream: TcpStream, shared: Arc<Shared>, operator: bool) {
    let config = WebSocketConfig::default()
        .max_message_size(Some(MAX_FRAME))
        .max_frame_size(Some(MAX_FRAME))
        .read_buffer_size(READ_BUFFER)
        .write_buffer_size(FRAGMENT);
    let mut ws = WebSocketStream::from_raw_socket(stream, Role::Server, Some(config)).await;
    match Seat::take(&shared, operator) {
        Ok(seat) => client(ws, Arc::clone(&shared), seat, operator).await,
        // A close frame, not a 503: a page can read its reason.
        Err(reason) => {
            let frame = CloseFrame {
                code: CloseCode::Again,
                reason: crate::util::excerpt::cut(&reason, MAX_CLOSE_REASON).into(),
            };
            let _ = tokio::time::timeout(CLOSE_WAIT, ws.close(Some(frame))).await;
        }
    }
}

/// Serves the operator's websockets, handed over by `connection` once
/// upgraded, on this thread's runtime until `stop` fires.
pub async fn serve_operators(
    mut handed: mpsc::UnboundedReceiver<std::net::TcpStream>,
    shared: Arc<Shared>,
    stop: oneshot::Receiver<()>,
) {
    tokio::pin!(stop);
    loop {
        tokio::select! {
            _ = &mut stop => break,
            stream = handed.recv() => match stream.map(TcpStream::from_std) {
                Some(Ok(stream)) => {
                    tokio::spawn(websocket(stream, Arc::clone(&shared), true));
                }
                Some(Err(_)) => {} // dropped: the page opens it again
                None => break,
            }
        }
    }
}

const COOKIE: &str = "ibcdmp_token";

/// The websocket connections open now: at most `MAX_CLIENTS` of them, but one
/// with the session's token (the operator's page) is never refused for that:
/// the oldest one without it is closed to make room.
#[derive(Default)]
pub(super) struct Seats {
    next: u64,
    held: Vec<Held>,
}

struct Held {
    id: u64,
    operator: bool,
    /// Dropped to close the connection (its receiver is the `Seat`'s).
    evict: oneshot::Sender<()>,
}

/// A connection's seat, given back when dropped; `evicted` fires when the
/// operator needs it.
struct Seat {
    shared: Arc<Shared>,
    id: u64,
    evicted: oneshot::Receiver<()>,
}

impl Seat {
    fn take(shared: &Arc<Shared>, operator: bool) -> Result<Seat, String> {
        let mut seats = shared.seats.lock().unwrap_or_else(|p| p.into_inner());
        if seats.held.len() >= MAX_CLIENTS && operator {
            if let Some(i) = seats.held.iter().position(|h| !h.operator) {
                drop(seats.held.remove(i).evict);
            }
        }
        // The operator's tabs beyond the cap (none without the token left) get
        // as many seats again, no more.
        let cap = if operator {
            2 * MAX_CLIENTS
        } else {
            MAX_CLIENTS
        };
        if seats.held.len() >= cap {
            return Err(format!(
                "the server has {} websocket connections, at most {MAX_CLIENTS}: close one (a tab, a script), or open the URL with the token",
                seats.held.len()
            ));
        }
        let (evict, evicted) = oneshot::channel();
        let id = seats.next;
        seats.next += 1;
        seats.held.push(Held {
            id,
            operator,
            evict,
        });
        Ok(Seat {
            shared: Arc::clone(shared),
            id,
            evicted,
        })
    }
}

impl Drop for Seat {
    fn drop(&mut self) {
        let mut seats = self.shared.seats.lock().unwrap_or_else(|p| p.into_inner());
        seats.held.retain(|h| h.id != self.id);
    }
}

/// `POST /estop` with the token: the e-stop outside the websocket and its cap.
async fn estop_over_http(stream: &mut TcpStream, head: &Head, shared: &Shared, operator: bool) {
    if head.method != "POST" {
        let allow = [("Allow", "POST".to_string())];
        return respond(
            stream,
            405,
            "text/plain",
            b"POST /estop?token=... sends the e-stop",
            &allow,
        )
        .await;
    }
    if !operator {
        let reason = "the e-stop over HTTP needs the session's token: POST /estop?token=... (the console's X and the arm's own button need none)";
        return respond(stream, 403, "text/plain", reason.as_bytes(), &[]).await;
    }
    let (status, said) = match shared.requests.estop() {
        true => (200, "E-STOP sent"),
        false => (503, "the session has ended: the e-stop was NOT sent"),
    };
    respond(stream, status, "text/plain", said.as_bytes(), &[]).await;
}

/// Headers the server decides on that a request gives once: a second one is
/// refused, not "the last one wins" (a proxy and the server could each read another).
const SINGLE_HEADERS: [&str; 5] = [
    "host",
    "origin",
    "cookie",
    "sec-websocket-key",
    "sec-websocket-version",
];

/// Reads up to the blank line that ends a request head.
async fn read_head(stream: &mut TcpStream) -> Result<Head, String> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 2048];
    let end = loop {
        let n = stream.read(&mut chunk).await.map_err(|e| e.to_string())?;
        if n == 0 {
            return Err("the connection closed before the request head ended".into());
        }
        buf.extend_from_slice(&chunk[..n]);
        if let Some(i) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            break i;
        }
        if buf.len() > MAX_HEAD {
            return Err(format!("request head over {MAX_HEAD} bytes"));
        }
    };
    let text = std::str::from_utf8(&buf[..end]).map_err(|_| "request head is not UTF-8")?;
    let mut lines = text.split("\r\n");
    let first = lines.next().unwrap_or_default();
    let mut parts = first.split(' ');
    let (method, target) = match (parts.next(), parts.next(), parts.next()) {
        (Some(m), Some(t), Some(v)) if v.starts_with("HTTP/1.") => (m, t),
        _ => {
            return Err(format!(
                "bad request line {}",
                crate::util::excerpt::quoted(first)
            ))
        }
    };
    let (path, query) = target.split_once('?').unwrap_or((target, ""));
    let query = query
        .split('&')
        .filter_map(|kv| kv.split_once('='))
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    let mut headers: HashMap<String, String> = HashMap::new();
    for (name, value) in lines.filter_map(|l| l.split_once(':')) {
        let value = value.trim();
        match headers.entry(name.trim().to_ascii_lowercase()) {
            Entry::Vacant(e) => {
                e.insert(value.to_string());
            }
            Entry::Occupied(e) if SINGLE_HEADERS.contains(&e.key().as_str()) => {
                return Err(format!(
                    "header {} given twice ({} and {}): expected it once",
                    name.trim(),
                    crate::util::excerpt::quoted(e.get()),
                    crate::util::excerpt::quoted(value)
                ));
            }
            // A list-valued header may come in parts (RFC 9110 section 5.3).
            Entry::Occupied(mut e) => {
                let joined = e.get_mut();
                joined.push_str(", ");
                joined.push_str(value);
            }
        }
    }
    Ok(Head {
        method: method.to_string(),
        path: path.to_string(),
        query,
        headers,
    })
}

/// The host a request names must be this server's (no DNS rebinding onto a
/// loopback server); off loopback, the token is needed; a websocket's
/// `Origin`, when there is one, must be the page's own.
fn authorise(head: &Head, shared: &Shared) -> Result<(), (u16, String)> {
    let host = head
        .header("host")
        .ok_or((400, "a Host header is needed".to_string()))?;
    if shared.loopback {
        let name = host.rsplit_once(':').map_or(host, |(n, _)| n);
        if !matches!(name, "127.0.0.1" | "localhost" | "[::1]") {
            return Err((
                403,
                format!(
                    "Host {}: this server listens on loopback only; use http://{}/",
                    crate::util::excerpt::quoted(host),
                    shared.addr
                ),
            ));
        }
    }
    if !shared.loopback {
        let given = head
            .query
            .get("token")
            .map(String::as_str)
            .or(head.cookie(COOKIE));
        if given != Some(shared.token.as_str()) {
            return Err((
                403,
                "this server needs the token printed with its URL: add ?token=... to the address"
                    .to_string(),
            ));
        }
    }
    if head.path == "/ws" {
        if let Some(origin) = head.header("origin") {
            let own = [format!("http://{host}"), format!("https://{host}")];
            if !own.iter().any(|o| o == origin) {
                return Err((
                    403,
                    format!(
                        "Origin {}: expected this server's own page, http://{host}",
                        crate::util::excerpt::quoted(origin)
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Checks the websocket upgrade and answers it (101, with the subprotocol).
async fn upgrade(stream: &mut TcpStream, head: &Head) -> Result<(), (u16, String)> {
    let has = |name: &str, token: &str| {
        head.header(name)
            .is_some_and(|v| v.split(',').any(|t| t.trim().eq_ignore_ascii_case(token)))
    };
    if head.method != "GET" || !has("upgrade", "websocket") || !has("connection", "upgrade") {
        return Err((
            400,
            "/ws is a websocket: expected a GET with Upgrade: websocket".into(),
        ));
    }
    if head.header("sec-websocket-version") != Some("13") {
        return Err((400, "expected Sec-WebSocket-Version: 13".into()));
    }
    if !has("sec-websocket-protocol", SUBPROTOCOL) {
        return Err((
            400,
            format!(
                "expected websocket subprotocol {SUBPROTOCOL} (offered: {})",
                head.header("sec-websocket-protocol").unwrap_or("none")
            ),
        ));
    }
    let key = head
        .header("sec-websocket-key")
        .ok_or((400, "expected a Sec-WebSocket-Key".to_string()))?;
    let reply = format!(
        "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Accept: {}\r\nSec-WebSocket-Protocol: {SUBPROTOCOL}\r\n\r\n",
        derive_accept_key(key.as_bytes())
    );
    stream
        .write_all(reply.as_bytes())
        .await
        .map_err(|e| (500, e.to_string()))
}

async fn respond(
    stream: &mut TcpStream,
    status: u16,
    mime: &str,
    body: &[u8],
    extra: &[(&str, String)],
) {
    let reason = match status {
        200 => "OK",
        400 => "Bad Request",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        503 => "Service Unavailable",
        _ => "Error",
    };
    let mut head = format!(
        "HTTP/1.1 {status} {reason}\r\nContent-Type: {mime}\r\nContent-Length: {}\r\nCache-Control: no-cache\r\nX-Content-Type-Options: nosniff\r\nConnection: close\r\n",
        body.len()
    );
    for (k, v) in extra {
        head.push_str(&format!("{k}: {v}\r\n"));
    }
    head.push_str("\r\n");
    let _ = stream.write_all(head.as_bytes()).await;
    let _ = stream.write_all(body).await;
    let _ = stream.shutdown().await;
}

/// One websocket client: hello, a snapshot, then rounds of changes; its
/// requests answered in order, but the e-stop at once. Pinged when idle,
/// closed when it stays so or when the operator needs its seat.
async fn client(
    ws: WebSocketStream<TcpStream>,
    shared: Arc<Shared>,
    mut seat: Seat,
    operator: bool,
) {
    let (sink, mut incoming) = ws.split();
    let (replies, reply_rx) = mpsc::channel::<Message>(REPLIES_QUEUED);
    let (work, work_rx) = mpsc::channel::<Work>(REQUESTS_QUEUED);
    let writer = tokio::spawn(write_loop(sink, Arc::clone(&shared), reply_rx));
    let worker = tokio::spawn(work_loop(
        work_rx,
        Arc::clone(&shared),
        replies.clone(),
        operator,
    ));
    let mut quiet_since = Instant::now();
    let mut pinged = false;
    loop {
        let wake = quiet_since + IDLE;
        let read = tokio::select! {
            read = incoming.next() => read,
            _ = &mut seat.evicted => {
                let frame = CloseFrame {
                    code: CloseCode::Policy,
                    reason: "closed to give its seat to the operator's page (the server takes 64 connections)".into(),
                };
                let _ = replies.send(Message::Close(Some(frame))).await;
                break;
            }
            _ = tokio::time::sleep_until(wake) => {
                if pinged {
                    let frame = CloseFrame {
                        code: CloseCode::Away,
                        reason: format!("idle: nothing sent, not even a pong, for {} s", 2 * IDLE.as_secs()).into(),
                    };
                    let _ = replies.send(Message::Close(Some(frame))).await;
                    break;
                }
                pinged = true;
                quiet_since = Instant::now();
                if replies.send(Message::Ping(Bytes::new())).await.is_err() {
                    break;
                }
                continue;
            }
        };
        let Some(read) = read else { break };
        (quiet_since, pinged) = (Instant::now(), false);
        let reply = match read {
            Ok(Message::Text(text)) => take(text.as_str(), &shared, &work),
            Ok(Message::Binary(_)) => Some(protocol::error(
                None,
                "binary messages are not accepted: send JSON text (docs/protocol.md)",
            )),
            Ok(Message::Close(_)) => break,
            Ok(_) => None,
            Err(e) => {
                // The stream cannot be read on from here: say why, then close.
                if let Some(frame) = closing(&e) {
                    let _ = replies.send(Message::Close(Some(frame))).await;
                }
                break;
            }
        };
        if let Some(text) = reply {
            if replies.send(Message::text(text)).await.is_err() {
                break;
            }
        }
    }
    // What the client sent before it left is still carried out.
    drop(work);
    let _ = worker.await;
    drop(replies);
    let _ = writer.await;
}

/// What the reader hands a connection's worker, in the order it came.
enum Work {
    Parsed(Request),
    /// A message larger than `READ_AT_ONCE`, parsed by the worker.
    Text(String),
}

/// What the reader does with one text message: a small one is parsed here and
/// an e-stop carried out at once, ahead of everything this or any client
/// queued (the arm's flag is set before the ack is queued); the rest goes to
/// the client's worker; a reply, if there is one now.
fn take(text: &str, shared: &Shared, work: &mpsc::Sender<Work>) -> Option<String> {
    let item = if text.len() <= READ_AT_ONCE {
        match protocol::parse(text) {
            Err(refusal) => return Some(refusal.to_json()),
            Ok(Request::Stack {
                id,
                request: StackRequest::Estop,
            }) => return Some(estop(shared, id)),
            Ok(request) => Work::Parsed(request),
        }
    } else {
        Work::Text(text.to_string())
    };
    match work.try_send(item) {
        Ok(()) => None,
        Err(mpsc::error::TrySendError::Full(item)) => Some(protocol::error(
            match item {
                Work::Parsed(request) => request.id(),
                Work::Text(_) => None,
            },
            &format!("busy: {REQUESTS_QUEUED} requests of this connection are waiting for their answers; wait for them before sending more"),
        )),
        Err(mpsc::error::TrySendError::Closed(_)) => None,
    }
}

fn estop(shared: &Shared, id: Option<Value>) -> String {
    match shared.requests.estop() {
        true => protocol::estop_ack(id),
        false => protocol::error(id, "the session has ended: the e-stop was NOT sent"),
    }
}

/// Answers a client's queued requests one at a time, in order; a large
/// message is parsed on a blocking thread, never on the sockets' one.
async fn work_loop(
    mut work: mpsc::Receiver<Work>,
    shared: Arc<Shared>,
    replies: mpsc::Sender<Message>,
    operator: bool,
) {
    while let Some(item) = work.recv().await {
        let parsed = match item {
            Work::Parsed(request) => Ok(request),
            Work::Text(text) => {
                // One at a time over every connection: a flood of large
                // messages takes one core, never the sockets' thread's.
                let _turn = shared.parsing.acquire().await;
                tokio::task::spawn_blocking(move || protocol::parse(&text))
                    .await
                    .unwrap_or_else(|e| {
                        Err(protocol::Refusal {
                            id: None,
                            message: format!("the message could not be read: {e}"),
                        })
                    })
            }
        };
        let reply = match parsed {
            Err(refusal) => Some(refusal.to_json()),
            Ok(Request::Stack {
                id,
                request: StackRequest::Estop,
            }) => Some(estop(&shared, id)),
            Ok(request) => answer(request, &shared, operator).await,
        };
        if let Some(text) = reply {
            if replies.send(Message::text(text)).await.is_err() {
                return; // the client is gone
            }
        }
    }
}

/// The close frame that tells a client why a read error ends its connection
/// (RFC 6455 7.4.1 codes); `None` when the connection is gone already.
fn closing(error: &WsError) -> Option<CloseFrame> {
    let (code, reason) = match error {
        WsError::Capacity(CapacityError::MessageTooLong { size, max_size }) => (
            CloseCode::Size,
            format!("a frame or message of {size} bytes: at most {max_size}"),
        ),
        WsError::Capacity(e) => (CloseCode::Size, e.to_string()),
        WsError::Utf8(_) => (
            CloseCode::Invalid,
            "a text message that is not UTF-8".to_string(),
        ),
        WsError::Protocol(ProtocolError::ResetWithoutClosingHandshake) => return None,
        WsError::Protocol(e) => (CloseCode::Protocol, format!("websocket protocol: {e}")),
        _ => return None,
    };
    Some(CloseFrame {
        code,
        reason: crate::util::excerpt::cut(&reason, MAX_CLOSE_REASON).into(),
    })
}

/// The reply to one request, if it has one. What changes the stacking scene,
/// its plan or the scan needs a connection opened with the token; what moves
/// the arm names the token itself too.
async fn answer(request: Request, shared: &Shared, operator: bool) -> Option<String> {
    match request {
        Request::PickDemo { id, index } => {
            let result = shared.with_scene(|publisher, store| publisher.pick_demo(index, store));
            result.err().map(|e| protocol::error(id, &e))
        }
        Request::Stack { id, request } => {
            if let StackRequest::Confirm { token, .. }
            | StackRequest::Dispatch { token, .. }
            | StackRequest::ScanConfirm { token, .. } = &request
            {
                if *token != shared.token {
                    return Some(protocol::error(
                        id,
                        "refused: a confirmation or dispatch needs the session's token (the one in the URL the console printed)",
                    ));
                }
            } else if !operator && request != StackRequest::Estop {
                return Some(protocol::error(
                    id,
                    "refused: changing the stacking scene, its plan or the scan needs the session's token: open the URL the console printed (with ?token=...)",
                ));
            }
            Some(ask(shared, id, CoreRequest::Msg(Box::new(core_msg(request)))).await)
        }
        Request::Probe {
            id,
            goal,
            obstacle,
            policy,
        } => Some(
            ask(
                shared,
                id,
                CoreRequest::Probe {
                    goal,
                    obstacle,
                    policy,
                },
            )
            .await,
        ),
    }
}

/// What a stacking request asks of the core. (The e-stop comes here only
/// from a caller that did not send it ahead: `take` does.)
fn core_msg(request: StackRequest) -> Msg {
    match request {
        StackRequest::Generate { seed } => Msg::Stack(StackMsg::Load {
            scene: Box::new(StackScene::generate(seed, 0.002)),
            source: format!("generated, seed {seed} (browser)"),
        }),
        StackRequest::Move { object, position } => Msg::Stack(StackMsg::Edit {
            object,
            position,
            source: "browser".into(),
        }),
        StackRequest::Confirm { revision, .. } => Msg::Stack(StackMsg::Confirm { revision }),
        StackRequest::Dispatch { revision, .. } => Msg::Stack(StackMsg::Dispatch { revision }),
        StackRequest::Estop => Msg::Stack(StackMsg::Estop),
        StackRequest::Replan => Msg::Stack(StackMsg::Replan),
        StackRequest::ScanCheck { pose } => Msg::Scan(ScanMsg::Check { pose }),
        StackRequest::ScanConfirm { scan, .. } => Msg::Scan(ScanMsg::Confirm { id: scan }),
        StackRequest::ScanSave => Msg::Scan(ScanMsg::Save),
    }
}

/// Asks the core and words its reply for the client: an acknowledgement with
/// the plan's revision and what the task says, a probe's rollout, or the
/// core's refusal. The session's end is an error reply, not a hang.
async fn ask(shared: &Shared, id: Option<Value>, request: CoreRequest) -> String {
    let reply = match shared.requests.ask(request) {
        Some(answer) => answer.await.ok(),
        None => None,
    };
    match reply {
        Some(Reply::Done { revision, said }) => protocol::stack_ack(id, revision, &said),
        Some(Reply::Probe(r)) => {
            let outside =
                shared.with_scene(|publisher, _| publisher.outside_domains(&r.episode.scene));
            protocol::probe_answer(id, r.revision, &r.label, &r.episode, &r.metrics, outside)
        }
        Some(Reply::Refused(why)) => protocol::error(id, &why.to_string()),
        None => protocol::error(id, "the session has ended"),
    }
}

/// Sends a client its hello and snapshot, then replies as they come and the
/// scene's changes at most every `ROUND_EVERY`.
async fn write_loop(
    mut sink: futures_util::stream::SplitSink<WebSocketStream<TcpStream>, Message>,
    shared: Arc<Shared>,
    mut replies: mpsc::Receiver<Message>,
) {
    let mut version = shared.version.subscribe();
    if sink
        .send(Message::text(protocol::hello(&shared.session)))
        .await
        .is_err()
    {
        return;
    }
    let mut seen = None;
    let mut dirty = true;
    let mut next_round = Instant::now();
    loop {
        tokio::select! {
            reply = replies.recv() => match reply {
                Some(m) => {
                    let last = matches!(m, Message::Close(_));
                    if sink.send(m).await.is_err() || last { return }
                }
                None => {
                    // Sends the reply to a client's close, if it sent one.
                    let _ = tokio::time::timeout(CLOSE_WAIT, sink.close()).await;
                    return;
                }
            },
            changed = version.changed(), if !dirty => {
                if changed.is_err() {
                    return;
                }
                dirty = true;
            }
            _ = tokio::time::sleep_until(next_round), if dirty => {
                // The first round is the whole scene.
                let changes = shared.with_scene(|_, store| match seen {
                    Some(v) => store.changes_since(v),
                    None => store.snapshot(),
                });
                seen = match send_changes(&mut sink, changes, seen.unwrap_or(0)).await {
                    Ok(v) => Some(v),
                    Err(_) => return,
                };
                dirty = false;
                next_round = Instant::now() + ROUND_EVERY;
            }
        }
    }
}

/// One node frame, as fragments sharing its bytes.
async fn feed_node(
    sink: &mut futures_util::stream::SplitSink<WebSocketStream<TcpStream>, Message>,
    node: Bytes,
) -> Result<(), tokio_tungstenite::tungstenite::Error> {
    for piece in fragments(node) {
        sink.feed(Message::Frame(piece)).await?;
    }
    Ok(())
}

/// A binary message as RFC 6455 fragments of at most `FRAGMENT` bytes: the
/// first binary, the rest continuations, the last final.
fn fragments(message: Bytes) -> Vec<Frame> {
    let n = message.len().div_ceil(FRAGMENT).max(1);
    (0..n)
        .map(|i| {
            let piece = message.slice(i * FRAGMENT..((i + 1) * FRAGMENT).min(message.len()));
            let opcode = if i == 0 { Data::Binary } else { Data::Continue };
            Frame::message(piece, OpCode::Data(opcode), i + 1 == n)
        })
        .collect()
}

/// Sends one round; returns the version the client has now seen.
async fn send_changes(
    sink: &mut futures_util::stream::SplitSink<WebSocketStream<TcpStream>, Message>,
    changes: Changes,
    seen: u64,
) -> Result<u64, tokio_tungstenite::tungstenite::Error> {
    match changes {
        Changes::None => Ok(seen),
        Changes::Update {
            version,
            removed,
            frames,
        } => {
            for path in removed {
                sink.feed(Message::text(protocol::remove(&path))).await?;
            }
            for f in frames {
                feed_node(sink, f).await?;
            }
            sink.flush().await?;
            Ok(version)
        }
        Changes::Snapshot { version, frames } => {
            sink.feed(Message::text(protocol::snapshot(version)))
                .await?;
            for f in frames {
                feed_node(sink, f).await?;
            }
            sink.feed(Message::text(protocol::snapshot_end(version)))
                .await?;
            sink.flush().await?;
            Ok(version)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failing_accept_backs_off_doubling_to_a_second_and_starts_again_after_a_success() {
        let mut pauses = Vec::new();
        let mut backoff = None;
        for _ in 0..10 {
            let pause = accept_backoff(backoff);
            pauses.push(pause.as_millis());
            backoff = Some(pause);
        }
        assert_eq!(pauses, [10, 20, 40, 80, 160, 320, 640, 1000, 1000, 1000]);
        // A success resets it (`serve` sets `None`).
        assert_eq!(accept_backoff(None), ACCEPT_BACKOFF_FIRST);
    }

    #[test]
    fn a_node_goes_out_in_fragments_that_make_it_up_again() {
        for len in [0, 1, FRAGMENT, FRAGMENT + 1, 3 * FRAGMENT - 7] {
            let node = Bytes::from((0..len).map(|i| i as u8).collect::<Vec<u8>>());
            let pieces = fragments(node.clone());
            assert_eq!(pieces.len(), len.div_ceil(FRAGMENT).max(1), "{len}");
            let mut joined = Vec::new();
            for (i, p) in pieces.iter().enumerate() {
                let want = if i == 0 { Data::Binary } else { Data::Continue };
                assert_eq!(p.header().opcode, OpCode::Data(want), "{len}: piece {i}");
                assert_eq!(
                    p.header().is_final,
                    i + 1 == pieces.len(),
                    "{len}: piece {i}"
                );
                assert!(p.payload().len() <= FRAGMENT);
                joined.extend_from_slice(p.payload());
            }
            assert_eq!(joined, node, "{len}");
        }
    }
}
