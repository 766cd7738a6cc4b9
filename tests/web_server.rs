//! The browser view's server, end to end: the real `ibcdmp serve`, a websocket
//! client speaking docs/protocol.md. Every wait is on a message, not on time.

mod common;

use common::kortex_mock::{Fault, Mock, REST, USER};
use common::{ibcdmp, password_file};
use futures_util::{SinkExt, StreamExt};
use ibc_dmp::web::scene::decode;
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, Command, Stdio};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};

type Ws = WebSocketStream<MaybeTlsStream<TcpStream>>;

/// `ibcdmp serve` on a free port; stopped with SIGINT when dropped.
struct Server {
    child: Child,
    url: String,
    /// Kept open: the server writes to it.
    _stdout: BufReader<std::process::ChildStdout>,
}

impl Server {
    fn start(args: &[&str]) -> Server {
        let mut child = Command::new(env!("CARGO_BIN_EXE_ibcdmp"))
            .arg("serve")
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut line = String::new();
        let mut stdout = BufReader::new(child.stdout.take().unwrap());
        stdout.read_line(&mut line).unwrap();
        let url = line
            .trim()
            .strip_prefix("browser view: ")
            .unwrap_or_else(|| panic!("expected the URL first, got {line:?}"))
            .to_string();
        Server {
            child,
            url,
            _stdout: stdout,
        }
    }

    /// host:port
    fn host(&self) -> String {
        let rest = self.url.strip_prefix("http://").unwrap();
        rest.split('/').next().unwrap().to_string()
    }

    fn local(&self) -> String {
        let port = self.host().rsplit_once(':').unwrap().1.to_string();
        format!("127.0.0.1:{port}")
    }

    fn token(&self) -> Option<String> {
        self.url.split_once("?token=").map(|(_, t)| t.to_string())
    }
}

impl Server {
    /// Sends `signal` ("-INT", "-TERM") and waits for the process to end.
    fn signal(&mut self, signal: &str) -> std::process::ExitStatus {
        Command::new("kill")
            .args([signal, &self.child.id().to_string()])
            .status()
            .unwrap();
        self.child.wait().unwrap()
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .args(["-INT", &self.child.id().to_string()])
            .status();
        let _ = self.child.wait();
    }
}

async fn connect(addr: &str, query: &str) -> Result<Ws, String> {
    let mut request = format!("ws://{addr}/ws{query}")
        .into_client_request()
        .unwrap();
    request
        .headers_mut()
        .insert("Sec-WebSocket-Protocol", "ibcdmp.v1".parse().unwrap());
    tokio_tungstenite::connect_async(request)
        .await
        .map(|(ws, _)| ws)
        .map_err(|e| e.to_string())
}

/// The connection an operator's page opens: with the session's token.
async fn operator(server: &Server) -> Ws {
    let token = server.token().expect("the URL carries the session's token");
    connect(&server.local(), &format!("?token={token}"))
        .await
        .unwrap()
}

async fn next_text(ws: &mut Ws) -> Value {
    loop {
        match ws.next().await.expect("the server closed").unwrap() {
            Message::Text(t) => return serde_json::from_str(t.as_str()).unwrap(),
            Message::Binary(_) | Message::Ping(_) | Message::Pong(_) => continue,
            other => panic!("unexpected {other:?}"),
        }
    }
}

/// The text message of `kind`, skipping node frames and other messages.
async fn next_of(ws: &mut Ws, kind: &str) -> Value {
    loop {
        let v = next_text(ws).await;
        if v["type"] == kind {
            return v;
        }
    }
}

/// hello, then the snapshot: every node's header by path.
async fn hello_and_snapshot(ws: &mut Ws) -> (Value, std::collections::BTreeMap<String, Value>) {
    let hello = next_text(ws).await;
    assert_eq!(hello["type"], "hello");
    assert_eq!(next_text_or_node(ws).await.0["type"], "snapshot");
    let mut nodes = std::collections::BTreeMap::new();
    loop {
        let (text, node) = next_text_or_node(ws).await;
        if let Some(d) = node {
            nodes.insert(d["path"].as_str().unwrap().to_string(), d);
        } else if text["type"] == "snapshot_end" {
            return (hello, nodes);
        }
    }
}

/// The next message: a text one, or a node's header (with its arrays' lengths).
async fn next_text_or_node(ws: &mut Ws) -> (Value, Option<Value>) {
    loop {
        match ws.next().await.expect("the server closed").unwrap() {
            Message::Text(t) => return (serde_json::from_str(t.as_str()).unwrap(), None),
            Message::Binary(b) => {
                let d = decode(&b).unwrap();
                let mut h = d.header.clone();
                h["decoded"] = json!(d
                    .arrays
                    .iter()
                    .map(|(n, v)| (n.clone(), v.len()))
                    .collect::<Vec<_>>());
                return (Value::Null, Some(h));
            }
            _ => continue,
        }
    }
}

/// Sends a request the server must refuse with an error saying `says`.
async fn refused(ws: &mut Ws, v: Value, says: &str) {
    send(ws, v).await;
    let e = next_of(ws, "error").await;
    let message = e["message"].as_str().unwrap();
    assert!(message.contains(says), "{message}");
}

async fn send(ws: &mut Ws, v: Value) {
    ws.send(Message::text(v.to_string())).await.unwrap();
}

#[tokio::test]
async fn hello_snapshot_and_a_probe_that_matches_the_rollout_command() {
    let server = Server::start(&["--web", "127.0.0.1:0"]);
    let mut ws = connect(&server.local(), "").await.unwrap();
    let (hello, nodes) = hello_and_snapshot(&mut ws).await;
    assert_eq!(hello["protocol"], 1);
    assert!(hello["session"].as_str().is_some_and(|s| s.len() >= 8));
    for path in [
        "/world/region",
        "/world/start",
        "/probe/goal",
        "/probe/obstacle",
        "/probe/path",
        "/demos/hand",
        "/status",
    ] {
        assert!(
            nodes.contains_key(path),
            "{path} missing from {:?}",
            nodes.keys()
        );
    }
    assert_eq!(nodes["/demos/hand"]["props"]["count"], 544);

    let (goal, obstacle) = ([0.42, 0.21, 0.1], [0.2, 0.1, 0.16]);
    send(
        &mut ws,
        json!({"type": "probe", "id": 7, "goal": goal, "obstacle": obstacle}),
    )
    .await;
    let r = next_of(&mut ws, "probe_result").await;
    assert_eq!(r["id"], 7);
    let (ok, out, err) = ibcdmp([
        "rollout",
        "--policy",
        "data/policies/ibc-paper.json",
        "--json",
        "--goal",
        "0.42,0.21,0.1",
        "--obstacle",
        "0.2,0.1,0.16",
    ]);
    assert!(ok, "{err}");
    let want: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        r["positions"], want["positions"],
        "the same trajectory as `ibcdmp rollout`"
    );
    assert_eq!(r["l_ar"], want["l_ar"]);
    assert_eq!(r["collided"], want["collided"]);
    assert_eq!(r["final_error"], want["final_error"]);
    // Issue 32: the goal is outside the training domain, the obstacle off the
    // test domain's place for it, and the answer says so.
    let outside: Vec<&str> = r["outside"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(Value::as_str)
        .collect();
    assert_eq!(outside.len(), 2, "{outside:?}");
    assert!(
        outside[0].starts_with("outside the training domain of preset paper: goal x 0.420 m"),
        "{outside:?}"
    );
    assert!(
        outside[1].starts_with("outside the test domain of preset paper: obstacle y 0.100 m, -0.070 m from the midpoint of the start and the goals' centre"),
        "{outside:?}"
    );

    // The shared probe: a browser that connects now sees the probed goal and path.
    let mut other = connect(&server.local(), "").await.unwrap();
    let (_, nodes) = hello_and_snapshot(&mut other).await;
    assert_eq!(nodes["/probe/goal"]["props"]["position"], json!(goal));
    assert_eq!(nodes["/probe/path"]["props"]["revision"], r["revision"]);
    // And the first one gets the new outcome map for the moved obstacle.
    loop {
        let (_, node) = next_text_or_node(&mut ws).await;
        if let Some(n) = node.filter(|n| n["path"] == "/probe/map") {
            if n["props"]["obstacle"] == json!(obstacle) {
                assert_eq!(
                    (n["props"]["nx"].as_u64(), n["props"]["ny"].as_u64()),
                    (Some(24), Some(20))
                );
                assert_eq!(n["decoded"], json!([["l_ar", 480], ["collided", 480]]));
                break;
            }
        }
    }
}

#[tokio::test]
async fn bad_messages_get_errors_and_the_connection_stays_up() {
    let server = Server::start(&["--web", "127.0.0.1:0"]);
    let mut ws = connect(&server.local(), "").await.unwrap();
    hello_and_snapshot(&mut ws).await;
    let huge = format!(r#"{{"type":"probe","pad":"{}"}}"#, "x".repeat(100_000));
    for (bad, says) in [
        ("junk".to_string(), "not JSON"),
        (huge, "at most"),
        (r#"{"type":"probe","id":3,"goal":[NaN,0,0],"obstacle":[0,0,0]}"#.into(), "not JSON"),
        (r#"{"type":"probe","id":4,"goal":[0.1,0.1],"obstacle":[0,0,0]}"#.into(), "\"goal\""),
        (r#"{"type":"teleport","id":5}"#.into(), "teleport"),
        (r#"{"type":"probe","id":6,"goal":[0.3,0.3,0.1],"obstacle":[0.1,0.1,0.16],"policy":"nope"}"#.into(), "expected one of shipped"),
        (r#"{"type":"pick_demo","id":8,"index":100000}"#.into(), "demonstration 100000"),
    ] {
        ws.send(Message::text(bad.clone())).await.unwrap();
        let e = next_of(&mut ws, "error").await;
        let message = e["message"].as_str().unwrap();
        assert!(message.contains(says), "{}: {message}", &bad[..bad.len().min(60)]);
    }
    ws.send(Message::Binary(vec![1u8, 2, 3].into()))
        .await
        .unwrap();
    assert!(next_of(&mut ws, "error").await["message"]
        .as_str()
        .unwrap()
        .contains("binary"));
    // Still up: a good probe is answered.
    send(
        &mut ws,
        json!({"type": "probe", "id": 9, "goal": [0.3, 0.3, 0.1], "obstacle": [0.1, 0.1, 0.16]}),
    )
    .await;
    assert_eq!(next_of(&mut ws, "probe_result").await["id"], 9);
    // A picked demonstration shows as two paths.
    send(&mut ws, json!({"type": "pick_demo", "id": 10, "index": 5})).await;
    let mut seen = std::collections::BTreeSet::new();
    while seen.len() < 2 {
        if let (_, Some(n)) = next_text_or_node(&mut ws).await {
            let path = n["path"].as_str().unwrap().to_string();
            if path.starts_with("/demos/picked/") {
                seen.insert(path);
            }
        }
    }
}

/// A raw HTTP request; the status line and body.
fn http(addr: &str, request: &str) -> (String, String) {
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.write_all(request.as_bytes()).unwrap();
    let mut out = Vec::new();
    let mut byte = [0u8; 1];
    while !out.ends_with(b"\r\n\r\n") && s.read(&mut byte).unwrap() == 1 {
        out.push(byte[0]);
    }
    let head = String::from_utf8_lossy(&out).to_string();
    let status = head.lines().next().unwrap_or_default().to_string();
    let mut body = Vec::new();
    if !status.contains("101") {
        s.read_to_end(&mut body).unwrap();
    }
    (status, String::from_utf8_lossy(&body).to_string())
}

#[tokio::test]
async fn the_upgrade_needs_the_subprotocol_and_a_matching_origin() {
    let server = Server::start(&["--web", "127.0.0.1:0"]);
    let addr = server.local();
    let upgrade = |extra: &str| {
        format!("GET /ws HTTP/1.1\r\nHost: {addr}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n{extra}\r\n")
    };
    let (status, body) = http(&addr, &upgrade(""));
    assert!(status.contains("400"), "{status}");
    assert!(body.contains("ibcdmp.v1"), "{body}");
    let (status, body) = http(
        &addr,
        &upgrade("Sec-WebSocket-Protocol: ibcdmp.v1\r\nOrigin: http://evil.example\r\n"),
    );
    assert!(status.contains("403"), "{status}");
    assert!(body.contains("Origin"), "{body}");
    let (status, _) = http(
        &addr,
        &upgrade(&format!(
            "Sec-WebSocket-Protocol: ibcdmp.v1\r\nOrigin: http://{addr}\r\n"
        )),
    );
    assert!(status.contains("101"), "{status}");
    // A loopback server refuses another Host (DNS rebinding).
    let (status, _) = http(&addr, "GET / HTTP/1.1\r\nHost: evil.example:80\r\n\r\n");
    assert!(status.contains("403"), "{status}");
    let (status, body) = http(&addr, &format!("GET / HTTP/1.1\r\nHost: {addr}\r\n\r\n"));
    assert!(status.contains("200"), "{status}");
    assert!(body.contains("<html"), "the page");
    let (status, _) = http(
        &addr,
        &format!("GET /etc/passwd HTTP/1.1\r\nHost: {addr}\r\n\r\n"),
    );
    assert!(status.contains("404"), "{status}");
    let (status, _) = http(&addr, "garbage\r\n\r\n");
    assert!(status.contains("400"), "{status}");
}

#[tokio::test]
async fn off_loopback_every_request_needs_the_token() {
    let server = Server::start(&["--web", "0.0.0.0:0"]);
    let token = server.token().expect("a token in the URL off loopback");
    assert!(token.len() >= 32);
    let addr = server.local();
    let (status, _) = http(&addr, &format!("GET / HTTP/1.1\r\nHost: {addr}\r\n\r\n"));
    assert!(status.contains("403"), "{status}");
    let (status, _) = http(
        &addr,
        &format!("GET /?token=wrong HTTP/1.1\r\nHost: {addr}\r\n\r\n"),
    );
    assert!(status.contains("403"), "{status}");
    let (status, _) = http(
        &addr,
        &format!("GET /?token={token} HTTP/1.1\r\nHost: {addr}\r\n\r\n"),
    );
    assert!(status.contains("200"), "{status}");
    // The page's own requests carry it as a cookie.
    let (status, _) = http(
        &addr,
        &format!("GET /main.js HTTP/1.1\r\nHost: {addr}\r\nCookie: ibcdmp_token={token}\r\n\r\n"),
    );
    assert!(status.contains("200"), "{status}");
    assert!(connect(&addr, "").await.is_err());
    let mut ws = connect(&addr, &format!("?token={token}")).await.unwrap();
    assert_eq!(next_text(&mut ws).await["type"], "hello");
}

/// The arm's status (/arm) once it satisfies `done`: the snapshot's, or a later one.
async fn arm_status(
    ws: &mut Ws,
    snapshot: &std::collections::BTreeMap<String, Value>,
    done: impl Fn(&Value) -> bool,
) -> Value {
    let arm = &snapshot.get("/arm").expect("the arm is in the snapshot")["props"];
    if done(arm) {
        return arm.clone();
    }
    loop {
        if let (_, Some(n)) = next_text_or_node(ws).await {
            if n["path"] == "/arm" && done(&n["props"]) {
                return n["props"].clone();
            }
        }
    }
}

/// The next /stack/status node whose props satisfy `done`.
async fn stack_status(ws: &mut Ws, done: impl Fn(&Value) -> bool) -> Value {
    loop {
        if let (_, Some(n)) = next_text_or_node(ws).await {
            if n["path"] == "/stack/status" && done(&n["props"]) {
                return n["props"].clone();
            }
        }
    }
}

/// The ack of request `id` and a /stack/status that satisfies `done`, in
/// whichever order they come (the status may be published before the ack).
async fn acked_and_status(ws: &mut Ws, id: u64, done: impl Fn(&Value) -> bool) -> Value {
    let (mut acked, mut status) = (false, None);
    while !acked || status.is_none() {
        match next_text_or_node(ws).await {
            (v, None) if v["type"] == "stack_ack" && v["id"] == id => acked = true,
            (_, Some(n)) if n["path"] == "/stack/status" && done(&n["props"]) => {
                status = Some(n["props"].clone())
            }
            _ => {}
        }
    }
    status.expect("seen")
}

/// Generates scene 2 (revision 1); its /stack/status once the plan is current.
async fn generated_and_planned(ws: &mut Ws) -> Value {
    send(ws, json!({"type": "stack_generate", "id": 1, "seed": 2})).await;
    acked_and_status(ws, 1, |p| p["plan_current"] == true && p["revision"] == 1).await
}

#[tokio::test]
async fn a_stacking_plan_runs_only_after_a_confirmation_with_the_token() {
    let server = Server::start(&["--web", "127.0.0.1:0"]);
    let token = server.token().expect("the URL carries the session's token");
    let mut ws = operator(&server).await;
    hello_and_snapshot(&mut ws).await;
    let status = generated_and_planned(&mut ws).await;
    assert_eq!(status["refused"], 0, "{status}");
    // Without the token, with a wrong one, or for another revision: refused.
    refused(
        &mut ws,
        json!({"type": "stack_confirm", "id": 2, "revision": 1}),
        "token",
    )
    .await;
    refused(
        &mut ws,
        json!({"type": "stack_confirm", "id": 3, "revision": 1, "token": "nope"}),
        "token",
    )
    .await;
    refused(
        &mut ws,
        json!({"type": "stack_confirm", "id": 4, "revision": 7, "token": token}),
        "revision 7 refused",
    )
    .await;
    refused(
        &mut ws,
        json!({"type": "stack_dispatch", "id": 5, "revision": 1, "token": token}),
        "not confirmed",
    )
    .await;
    // A drag makes a new revision: the plan of revision 1 is no longer the one to confirm.
    send(
        &mut ws,
        json!({"type": "stack_move", "id": 6, "object": "goal", "position": [0.53, 0.16, 0.0]}),
    )
    .await;
    let status = acked_and_status(&mut ws, 6, |p| {
        p["plan_current"] == true && p["revision"] == 2
    })
    .await;
    refused(
        &mut ws,
        json!({"type": "stack_confirm", "id": 7, "revision": 1, "token": token}),
        "refused",
    )
    .await;
    assert_eq!(
        status["refused"], 0,
        "the moved GOAL keeps every path clear: {status}"
    );
    send(
        &mut ws,
        json!({"type": "stack_confirm", "id": 8, "revision": 2, "token": token}),
    )
    .await;
    assert_eq!(next_of(&mut ws, "stack_ack").await["id"], 8);
    send(
        &mut ws,
        json!({"type": "stack_dispatch", "id": 9, "revision": 2, "token": token}),
    )
    .await;
    assert_eq!(next_of(&mut ws, "stack_ack").await["id"], 9);
    // The e-stop needs no token, and the run ends saying so.
    send(&mut ws, json!({"type": "stack_estop", "id": 10})).await;
    let status = acked_and_status(&mut ws, 10, |p| {
        p["running"] == false && !p["report"].is_null()
    })
    .await;
    assert_eq!(status["report"]["status"], "failed");
    assert!(
        status["report"]["summary"]
            .as_str()
            .unwrap()
            .contains("e-stop"),
        "{status}"
    );
}

/// `serve` on the mock arm, its password in a file under `dir`, with `more` arguments.
fn serve_on(mock: &Mock, dir: &std::path::Path, more: &[&str]) -> Server {
    let arm = format!("kortex://{}", mock.address);
    let password = password_file(dir);
    let mut args = vec![
        "--web",
        "127.0.0.1:0",
        "--arm",
        &arm,
        "--user",
        USER,
        "--password-file",
        &password,
    ];
    args.extend_from_slice(more);
    Server::start(&args)
}

/// Issue 22: with `--arm kortex://` and `--detect DIR`, each frame is detected
/// at the tool pose the arm's link measured when the frame was written: no
/// `--pose`, and the page shows the pose used.
#[tokio::test]
async fn frames_are_detected_at_the_pose_the_arm_measured_when_they_came() {
    let tmp = tempfile::tempdir().unwrap();
    let rendered = tmp.path().join("rendered.png");
    let (ok, out, err) = ibcdmp([
        "detect",
        "render",
        "--seed",
        "6",
        "--json",
        "--out",
        rendered.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let truth: Value = serde_json::from_str(&out).unwrap();
    let pose: Vec<f64> = truth["pose"]
        .as_str()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    // The mock's tool rests where the frame was rendered from.
    let mock = Mock::sessions_at(&[Fault::None], 0.1, pose.clone().try_into().unwrap());
    let frames = tmp.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    let server = serve_on(&mock, tmp.path(), &["--detect", frames.to_str().unwrap()]);
    let mut ws = operator(&server).await;
    let (_, snapshot) = hello_and_snapshot(&mut ws).await;
    arm_status(&mut ws, &snapshot, |p| p["link"]["state"] == "up").await;
    // The camera writes a frame once the link is up (written, then renamed in).
    let part = tmp.path().join("00001.png");
    std::fs::copy(&rendered, &part).unwrap();
    std::fs::rename(&part, frames.join("00001.png")).unwrap();
    let camera = loop {
        if let (_, Some(n)) = next_text_or_node(&mut ws).await {
            if n["path"] == "/stack/camera" {
                break n["props"].clone();
            }
        }
    };
    let shown = camera["pose"].as_str().unwrap_or_default();
    let expected = format!(
        "x {:.4} y {:.4} z {:.4} m, theta {:.2} {:.2} {:.2} deg",
        pose[0], pose[1], pose[2], pose[3], pose[4], pose[5]
    );
    assert_eq!(shown, expected, "{camera}");
    let findings = camera["findings"].as_array().unwrap();
    assert!(findings.iter().all(|f| f["status"] == "found"), "{camera}");
    drop(server);
    let seen = mock.finish();
    assert!(seen.violations.is_empty(), "{:?}", seen.violations);
}

/// Sends `request` and returns the `message` of the next reply of `kind`.
async fn answer(ws: &mut Ws, request: Value, kind: &str) -> String {
    send(ws, request).await;
    let reply = next_of(ws, kind).await;
    reply["message"].as_str().unwrap_or_default().to_string()
}

/// The next `/scan` node that `done` accepts.
async fn scan_status(ws: &mut Ws, done: impl Fn(&Value) -> bool) -> Value {
    loop {
        if let (_, Some(n)) = next_text_or_node(ws).await {
            if n["path"] == "/scan" && done(&n["props"]) {
                return n["props"].clone();
            }
        }
    }
}

/// Issue 22: the scan. The move to the scan pose is checked and drawn, goes
/// out only on a confirmation with the token, and the next frame is detected
/// at the pose the arm came to rest at. A plan is then refused on the arm
/// (it starts at HOME, far from the tool) until a scan takes the tool home.
#[tokio::test]
async fn a_confirmed_scan_moves_the_arm_and_the_next_frame_is_detected_there() {
    let tmp = tempfile::tempdir().unwrap();
    let mock = Mock::sessions(&[Fault::None], 0.5);
    let frames = tmp.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    let server = serve_on(&mock, tmp.path(), &["--detect", frames.to_str().unwrap()]);
    let token = server.token().unwrap();
    let mut ws = operator(&server).await;
    let (_, snapshot) = hello_and_snapshot(&mut ws).await;
    let scan = &snapshot["/scan"]["props"];
    let names: Vec<&str> = scan["poses"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["table", "home"], "{scan}");
    arm_status(&mut ws, &snapshot, |p| p["link"]["state"] == "up").await;
    // Nothing to confirm yet; an unknown pose is named with the known ones.
    let confirm = |id: u64, scan: u64, token: &str| json!({"type": "scan_confirm", "id": id, "scan": scan, "token": token});
    let check = |id: u64, pose: &str| json!({"type": "scan_check", "id": id, "pose": pose});
    let said = answer(&mut ws, confirm(1, 1, &token), "error").await;
    assert!(said.contains("check one first"), "{said}");
    let said = answer(&mut ws, check(2, "tabel"), "error").await;
    assert!(said.contains("did you mean table"), "{said}");
    // Checked: shown and drawn, nothing moves.
    let said = answer(&mut ws, check(3, "table"), "stack_ack").await;
    assert!(said.starts_with("scan to table"), "{said}");
    let checked = scan_status(&mut ws, |p| !p["checked"].is_null()).await;
    let id = checked["checked"]["id"].as_u64().unwrap();
    // Without the token: refused.
    let said = answer(&mut ws, confirm(4, id, "nope"), "error").await;
    assert!(said.contains("token"), "{said}");
    let said = answer(&mut ws, confirm(5, id, &token), "stack_ack").await;
    assert!(said.contains("moving to scan pose table"), "{said}");
    let done = scan_status(&mut ws, |p| p["running"] == false && p["checked"].is_null()).await;
    let message = done["message"].as_str().unwrap();
    assert!(
        message.contains("the next frame is detected here"),
        "{done}"
    );
    // A frame of the scene from the scan pose.
    let table = "0.425,0.125,0.8,180,0,90";
    let part = tmp.path().join("00001.png");
    let (ok, _, err) = ibcdmp([
        "detect",
        "render",
        "--seed",
        "6",
        "--pose",
        table,
        "--out",
        part.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    std::fs::rename(&part, frames.join("00001.png")).unwrap();
    let camera = loop {
        if let (_, Some(n)) = next_text_or_node(&mut ws).await {
            if n["path"] == "/stack/camera" {
                break n["props"].clone();
            }
        }
    };
    assert_eq!(
        camera["pose"], "x 0.4250 y 0.1250 z 0.8000 m, theta 180.00 0.00 90.00 deg",
        "{camera}"
    );
    assert!(
        camera["findings"]
            .as_array()
            .unwrap()
            .iter()
            .all(|f| f["status"] == "found"),
        "{camera}"
    );
    // The detected scene is planned; on the arm the plan is refused: the tool is at the scan pose.
    let status = loop {
        if let (_, Some(n)) = next_text_or_node(&mut ws).await {
            if n["path"] == "/stack/status" && n["props"]["plan_current"] == true {
                break n["props"].clone();
            }
        }
    };
    let revision = status["plan_revision"].as_u64().unwrap();
    for (i, kind) in ["stack_confirm", "stack_dispatch"].into_iter().enumerate() {
        send(
            &mut ws,
            json!({"type": kind, "id": 10 + i, "revision": revision, "token": token}),
        )
        .await;
        let ack = next_of(&mut ws, "stack_ack").await;
        assert_eq!(ack["id"], 10 + i, "{ack}");
    }
    let report = loop {
        if let (_, Some(n)) = next_text_or_node(&mut ws).await {
            if n["path"] == "/stack/status" && !n["props"]["report"].is_null() {
                break n["props"]["report"].clone();
            }
        }
    };
    let summary = report["summary"].as_str().unwrap();
    assert!(
        summary.contains("from where it starts") && summary.contains("not sent"),
        "{summary}"
    );
    drop(server);
    let seen = mock.finish();
    assert!(seen.violations.is_empty(), "{:?}", seen.violations);
    // One move went out, the scan's, and it ended at the scan pose.
    assert_eq!(seen.ends.len(), 1, "{:?}", seen.ends);
    let end = seen.ends[0];
    assert!(
        (0..3).all(|k| (end[k] - [0.425, 0.125, 0.8][k]).abs() < 1e-4),
        "{end:?}"
    );
}

#[tokio::test]
async fn on_a_kortex_arm_the_page_sees_the_link_the_trajectory_and_the_measured_path() {
    // Each pose asked for advances the mock's arm 1 s: the plan runs in seconds.
    // One session, held from the start (issue 22).
    let mock = Mock::with_step(Fault::None, 1.0);
    let arm = format!("kortex://{}", mock.address);
    let dir = tempfile::tempdir().unwrap();
    let server = serve_on(&mock, dir.path(), &[]);
    let token = server.token().expect("the URL carries the session's token");
    let mut ws = operator(&server).await;
    let (_, snapshot) = hello_and_snapshot(&mut ws).await;
    // The link is up from the start (issue 22): the arm's state, before any scene.
    let status = arm_status(&mut ws, &snapshot, |p| p["link"]["state"] != "connecting").await;
    assert_eq!(status["arm"], arm);
    assert_eq!(status["link"]["state"], "up", "{status}");
    assert_eq!(
        status["link"]["detail"]["state"], "SERVOING_READY [7]",
        "{status}"
    );
    let z = status["link"]["detail"]["position"][2].as_f64().unwrap();
    assert!((z - REST[2]).abs() < 1e-6, "{status}");
    generated_and_planned(&mut ws).await;
    for (id, kind) in [(2, "stack_confirm"), (3, "stack_dispatch")] {
        send(
            &mut ws,
            json!({"type": kind, "id": id, "revision": 1, "token": token}),
        )
        .await;
        assert_eq!(next_of(&mut ws, "stack_ack").await["id"], id);
    }
    // While it runs: on a trajectory, its measured path growing; then done.
    let (mut on_trajectory, mut measured) = (false, false);
    let done = loop {
        let (_, Some(n)) = next_text_or_node(&mut ws).await else {
            continue;
        };
        let p = &n["props"];
        let path = n["path"].as_str().unwrap_or_default();
        measured |= path.starts_with("/stack/measured/");
        if path == "/stack/status" {
            on_trajectory |= p["trajectory"].is_u64();
            if p["running"] == false && !p["report"].is_null() {
                break p.clone();
            }
        }
    };
    assert_eq!(done["report"]["status"], "done", "{done}");
    assert!(on_trajectory && measured, "{done}");
    assert!(done["trajectory"].is_null());
    // The session stays held after the run, and closes with the server.
    drop(server);
    let seen = mock.finish();
    assert!(seen.violations.is_empty(), "{:?}", seen.violations);
    let runs = seen
        .calls
        .iter()
        .filter(|c| *c == "Base.ExecuteWaypointTrajectory")
        .count();
    assert_eq!(runs, 6);
}

/// Issue 35: Ctrl-C (or SIGTERM) of `serve --arm kortex://...` during a plan
/// dropped the page and let the arm run the rest of the plan. Now the arm gets
/// ApplyEmergencyStop first and no trajectory after it.
#[tokio::test]
async fn an_interrupt_during_a_plan_stops_the_gen3_before_anything_else() {
    for signal in ["-INT", "-TERM"] {
        let mock = Mock::with_step(Fault::None, 0.05);
        let calls = mock.watch();
        let dir = tempfile::tempdir().unwrap();
        let mut server = serve_on(&mock, dir.path(), &[]);
        let token = server.token().unwrap();
        let mut ws = operator(&server).await;
        let (_, snapshot) = hello_and_snapshot(&mut ws).await;
        arm_status(&mut ws, &snapshot, |p| p["link"]["state"] == "up").await;
        generated_and_planned(&mut ws).await;
        for (id, kind) in [(2, "stack_confirm"), (3, "stack_dispatch")] {
            send(
                &mut ws,
                json!({"type": kind, "id": id, "revision": 1, "token": token}),
            )
            .await;
            assert_eq!(next_of(&mut ws, "stack_ack").await["id"], id);
        }
        while calls.recv().unwrap() != "Base.ExecuteWaypointTrajectory" {}
        server.signal(signal);
        let seen = mock.finish();
        let run = |c: &String| c == "Base.ExecuteWaypointTrajectory";
        let first = seen.calls.iter().position(run).unwrap();
        let estop = seen.calls[first..]
            .iter()
            .position(|c| c == "Base.ApplyEmergencyStop")
            .unwrap_or_else(|| {
                panic!(
                    "{signal}: no e-stop after the first trajectory: {:?}",
                    seen.calls
                )
            });
        assert!(
            !seen.calls[first + 1..].iter().any(run),
            "{signal}: a trajectory after the first (e-stop at {}): {:?}",
            first + estop,
            seen.calls
        );
    }
}

#[tokio::test]
async fn serve_trains_and_a_sigterm_leaves_a_checkpoint_to_resume_from() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let dir_arg = dir.to_str().unwrap().to_string();
    let server = Server::start(&[
        "--web",
        "127.0.0.1:0",
        "--train",
        "--preset",
        "quick",
        "--episodes",
        "100000",
        "--out",
        &dir_arg,
    ]);
    let mut ws = operator(&server).await;
    // Wait for the run to be training: its episodes show in /status.
    loop {
        if let (_, Some(n)) = next_text_or_node(&mut ws).await {
            let episode = n["props"]["runs"][0]["episode"].as_u64().unwrap_or(0);
            if n["path"] == "/status" && episode >= 2 {
                break;
            }
        }
    }
    let mut server = server;
    Command::new("kill")
        .args(["-TERM", &server.child.id().to_string()])
        .status()
        .unwrap();
    let status = server.child.wait().unwrap();
    assert!(status.success(), "{status:?}");
    assert!(
        dir.join("checkpoint.bin").exists(),
        "the stopped run is checkpointed"
    );
    // One episode beyond where it stopped.
    let log = std::fs::read_to_string(dir.join("events.jsonl")).unwrap();
    let done = log.lines().filter(|l| l.contains("\"l_ar\"")).count();
    let next = (done + 1).to_string();
    let (ok, _, err) = ibcdmp(["train", "--resume", &dir_arg, "--episodes", &next, "--json"]);
    assert!(ok, "{err}");
}

#[tokio::test]
async fn a_camera_frame_arrives_as_pending_proposals_the_operator_confirms() {
    let tmp = tempfile::tempdir().unwrap();
    let frame = tmp.path().join("frame.png");
    let frame_arg = frame.to_str().unwrap();
    let (ok, out, err) = ibcdmp([
        "detect", "render", "--seed", "6", "--json", "--out", frame_arg,
    ]);
    assert!(ok, "{err}");
    let truth: Value = serde_json::from_str(&out).unwrap();
    let pose = truth["pose"].as_str().unwrap();
    let server = Server::start(&[
        "--web",
        "127.0.0.1:0",
        "--detect",
        frame.to_str().unwrap(),
        "--pose",
        pose,
    ]);
    let token = server.token().unwrap();
    // A guard against a hang should the frame never make a scene; nothing waits on it.
    let guard = std::time::Duration::from_secs(300);
    tokio::time::timeout(guard, confirm_the_detection(&server, &token))
        .await
        .expect("the detection, its plan and the confirmation within the guard");
}

async fn confirm_the_detection(server: &Server, token: &str) {
    let mut ws = operator(server).await;
    let (_, mut nodes) = hello_and_snapshot(&mut ws).await;
    // The frame is detected as the server starts: in the snapshot, or soon after it.
    while !nodes.contains_key("/stack/camera") {
        if let (_, Some(n)) = next_text_or_node(&mut ws).await {
            nodes.insert(n["path"].as_str().unwrap().to_string(), n);
        }
    }
    let camera = &nodes["/stack/camera"]["props"];
    let findings = camera["findings"].as_array().unwrap();
    assert_eq!(findings.len(), 4, "{camera}");
    assert!(findings.iter().all(|f| f["status"] == "found"), "{camera}");
    assert!(camera["image"]
        .as_str()
        .unwrap()
        .starts_with("data:image/jpeg;base64,"));
    // The detection is the board's scene, pending until the operator confirms it.
    let status = stack_status(&mut ws, |p| p["plan_current"] == true).await;
    assert_eq!(status["plan_status"], "pending", "{status}");
    let revision = status["revision"].clone();
    send(
        &mut ws,
        json!({"type": "stack_confirm", "id": 1, "revision": revision, "token": token}),
    )
    .await;
    let ack = next_text(&mut ws).await;
    assert_eq!(
        (&ack["type"], &ack["id"]),
        (&json!("stack_ack"), &json!(1)),
        "{ack}"
    );
}

/// Issue 21: `serve --policy NAME` takes the shipped names that `eval` and
/// `stack` take (it read them as files: "cannot read policy robot").
#[test]
fn serve_takes_the_shipped_policies_by_name() {
    for shipped in ibc_dmp::rl::policy::Shipped::ALL {
        let server = Server::start(&["--web", "127.0.0.1:0", "--policy", shipped.name()]);
        assert!(server.url.starts_with("http://"), "{}", server.url);
    }
}

/// A raw websocket on `addr`, its upgrade answered: the socket at the server's first frame.
fn raw_ws(addr: &str) -> std::net::TcpStream {
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    write!(
        s,
        "GET /ws HTTP/1.1\r\nHost: {addr}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Protocol: ibcdmp.v1\r\n\r\n"
    )
    .unwrap();
    let mut head = Vec::new();
    let mut byte = [0u8; 1];
    while !head.ends_with(b"\r\n\r\n") {
        s.read_exact(&mut byte).unwrap();
        head.push(byte[0]);
    }
    let head = String::from_utf8_lossy(&head).to_string();
    assert!(head.starts_with("HTTP/1.1 101"), "{head}");
    s
}

/// A client's frame as RFC 6455 has it: `first` its first byte (FIN, RSV,
/// opcode), the payload length as `len` says, masked.
fn client_frame(first: u8, len: u64, payload: &[u8]) -> Vec<u8> {
    let mut out = vec![first];
    match len {
        0..=125 => out.push(0x80 | len as u8),
        126..=0xffff => {
            out.push(0x80 | 126);
            out.extend_from_slice(&(len as u16).to_be_bytes());
        }
        _ => {
            out.push(0x80 | 127);
            out.extend_from_slice(&len.to_be_bytes());
        }
    }
    let mask = [0x12, 0x34, 0x56, 0x78];
    out.extend_from_slice(&mask);
    out.extend(payload.iter().enumerate().map(|(i, b)| b ^ mask[i % 4]));
    out
}

/// The next frame from the server: its first byte (FIN, opcode) and payload;
/// `None` once the connection is closed.
fn server_frame(s: &mut std::net::TcpStream) -> Option<(u8, Vec<u8>)> {
    let mut two = [0u8; 2];
    s.read_exact(&mut two).ok()?;
    let len = match two[1] & 0x7f {
        126 => {
            let mut b = [0u8; 2];
            s.read_exact(&mut b).ok()?;
            u16::from_be_bytes(b) as usize
        }
        127 => {
            let mut b = [0u8; 8];
            s.read_exact(&mut b).ok()?;
            u64::from_be_bytes(b) as usize
        }
        n => n as usize,
    };
    assert_eq!(two[1] & 0x80, 0, "a server's frames are not masked");
    let mut payload = vec![0u8; len];
    s.read_exact(&mut payload).ok()?;
    Some((two[0], payload))
}

/// The close frame the server ends the connection with: its code and reason.
fn close_frame(s: &mut std::net::TcpStream) -> (u16, String) {
    loop {
        match server_frame(s) {
            Some((first, p)) if first & 0x0f == 0x8 => {
                let code = u16::from_be_bytes([p[0], p[1]]);
                return (code, String::from_utf8(p[2..].to_vec()).unwrap());
            }
            Some(_) => continue,
            None => panic!("the connection closed without a close frame"),
        }
    }
}

/// Issue 21: a frame over 1 MiB, a text message that is not UTF-8 and a
/// protocol error closed the TCP connection without a word.
#[test]
fn a_connection_that_cannot_go_on_is_closed_with_a_close_frame_saying_why() {
    let server = Server::start(&["--web", "127.0.0.1:0"]);
    let addr = server.local();
    let cases: [(Vec<u8>, u16, &str); 3] = [
        // Only the header of a 2 MiB binary frame: it is refused on its header.
        (client_frame(0x82, 2 << 20, &[]), 1009, "at most 1048576"),
        (client_frame(0x81, 3, &[0xff, 0xfe, 0xfd]), 1007, "UTF-8"),
        // A continuation with no message to continue.
        (client_frame(0x80, 2, b"{}"), 1002, "protocol"),
    ];
    for (frame, code, says) in cases {
        let mut s = raw_ws(&addr);
        s.write_all(&frame).unwrap();
        let (got, reason) = close_frame(&mut s);
        assert_eq!(got, code, "{reason}");
        assert!(reason.contains(says), "{code}: {reason}");
        // Then the server closes the connection.
        assert!(server_frame(&mut s).is_none());
    }
}

/// Issue 21: a request with two Host or Origin headers was taken with the last
/// one; headers that are lists may still come in parts.
#[test]
fn a_header_that_counts_given_twice_is_refused() {
    let server = Server::start(&["--web", "127.0.0.1:0"]);
    let addr = server.local();
    let upgrade = "Upgrade: websocket\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Protocol: ibcdmp.v1\r\n";
    for (request, header) in [
        (
            format!("GET / HTTP/1.1\r\nHost: {addr}\r\nHost: evil.example\r\n\r\n"),
            "Host",
        ),
        (
            format!("GET /ws HTTP/1.1\r\nHost: {addr}\r\nConnection: Upgrade\r\n{upgrade}Origin: http://{addr}\r\nOrigin: http://evil.example\r\n\r\n"),
            "Origin",
        ),
        (
            format!("GET /ws HTTP/1.1\r\nHost: {addr}\r\nConnection: Upgrade\r\n{upgrade}Sec-WebSocket-Key: AAAAAAAAAAAAAAAAAAAAAA==\r\n\r\n"),
            "Sec-WebSocket-Key",
        ),
    ] {
        let (status, body) = http(&addr, &request);
        assert!(status.contains("400"), "{header}: {status}");
        assert!(body.contains(&format!("header {header} given twice")), "{body}");
    }
    // Connection in two parts is one list: the upgrade goes through.
    let (status, _) = http(
        &addr,
        &format!("GET /ws HTTP/1.1\r\nHost: {addr}\r\nConnection: keep-alive\r\nConnection: Upgrade\r\n{upgrade}\r\n"),
    );
    assert!(status.contains("101"), "{status}");
}

/// Issue 21: each connection held a copy of the largest node (1.6 MB) in its
/// send buffer: nodes go out in fragments of at most `FRAGMENT` bytes, which
/// make up the node again.
#[test]
fn nodes_go_out_in_fragments_that_make_up_the_node_again() {
    let server = Server::start(&["--web", "127.0.0.1:0"]);
    let mut s = raw_ws(&server.local());
    let (mut message, mut largest, mut nodes) = (Vec::new(), 0, 0);
    loop {
        let (first, payload) = server_frame(&mut s).expect("the snapshot");
        assert!(payload.len() <= ibc_dmp::web::FRAGMENT, "{}", payload.len());
        message.extend_from_slice(&payload);
        if first & 0x80 == 0 {
            continue; // more fragments follow
        }
        if first & 0x0f == 0x2 || first & 0x0f == 0x0 {
            decode(&message).expect("the fragments make up a node");
            largest = largest.max(message.len());
            nodes += 1;
        } else if String::from_utf8_lossy(&message).contains("snapshot_end") {
            break;
        }
        message.clear();
    }
    assert!(nodes >= 7, "{nodes}");
    assert!(
        largest > 4 * ibc_dmp::web::FRAGMENT,
        "the demonstrations' node is larger than a fragment: {largest}"
    );
}

/// The close frame a connection ends with, skipping what comes before it.
async fn closed_with(ws: &mut Ws) -> (u16, String) {
    loop {
        match ws.next().await {
            Some(Ok(Message::Close(Some(frame)))) => {
                return (frame.code.into(), frame.reason.to_string())
            }
            Some(Ok(_)) => continue,
            other => panic!("expected a close frame, got {other:?}"),
        }
    }
}

/// Issue 21: websocket connections had no cap (300 idle ones took 500 MB).
/// Issue 35: 64 idle ones then kept the operator's page out; now a tokenless
/// one past the cap is closed at once saying why (1013), the operator's page
/// takes the seat of the oldest tokenless one (closed with 1008 saying why)
/// and its e-stop is answered; the e-stop over HTTP needs the token only.
#[tokio::test]
async fn the_operator_always_has_a_seat_and_the_estop_over_http() {
    let server = Server::start(&["--web", "127.0.0.1:0"]);
    let addr = server.local();
    let mut open = Vec::new();
    for _ in 0..ibc_dmp::web::MAX_CLIENTS {
        let mut ws = connect(&addr, "").await.unwrap();
        assert_eq!(next_text(&mut ws).await["type"], "hello");
        open.push(ws);
    }
    let mut late = connect(&addr, "").await.unwrap();
    let (code, reason) = closed_with(&mut late).await;
    assert_eq!(code, 1013, "{reason}");
    assert!(
        reason.contains(&format!("at most {}", ibc_dmp::web::MAX_CLIENTS)),
        "{reason}"
    );
    let mut page = operator(&server).await;
    assert_eq!(next_text(&mut page).await["type"], "hello");
    let (code, reason) = closed_with(&mut open[0]).await;
    assert_eq!(code, 1008, "{reason}");
    assert!(reason.contains("operator"), "{reason}");
    send(&mut page, json!({"type": "stack_estop", "id": 1})).await;
    let ack = next_of(&mut page, "stack_ack").await;
    assert_eq!(ack["id"], 1, "{ack}");
    // The page itself is still served; the e-stop over HTTP.
    let (status, _) = http(&addr, &format!("GET / HTTP/1.1\r\nHost: {addr}\r\n\r\n"));
    assert!(status.contains("200"), "{status}");
    let post = |query: &str| {
        http(
            &addr,
            &format!("POST /estop{query} HTTP/1.1\r\nHost: {addr}\r\nContent-Length: 0\r\n\r\n"),
        )
    };
    let (status, body) = post("");
    assert!(
        status.contains("403") && body.contains("token"),
        "{status} {body}"
    );
    let token = server.token().unwrap();
    let (status, body) = post(&format!("?token={token}"));
    assert!(
        status.contains("200") && body.contains("E-STOP sent"),
        "{status} {body}"
    );
}

/// Issue 35: changing the scene, the plan or the scan needs the token.
#[tokio::test]
async fn a_tokenless_connection_changes_nothing() {
    let server = Server::start(&["--web", "127.0.0.1:0"]);
    let mut ws = connect(&server.local(), "").await.unwrap();
    hello_and_snapshot(&mut ws).await;
    for (id, request) in [
        json!({"type": "stack_generate", "seed": 2}),
        json!({"type": "stack_move", "object": "goal", "position": [0.5, 0.1, 0.0]}),
        json!({"type": "stack_replan"}),
        json!({"type": "scan_check", "pose": "home"}),
        json!({"type": "scan_save"}),
    ]
    .into_iter()
    .enumerate()
    {
        let mut request = request;
        request["id"] = json!(id);
        send(&mut ws, request).await;
        let e = next_of(&mut ws, "error").await;
        assert_eq!(e["id"], id, "{e}");
        assert!(
            e["message"]
                .as_str()
                .unwrap()
                .contains("needs the session's token"),
            "{e}"
        );
    }
    // A probe and the e-stop need none.
    send(&mut ws, json!({"type": "stack_estop", "id": 9})).await;
    assert_eq!(next_of(&mut ws, "stack_ack").await["id"], 9);
}

/// Issue 35: a probe of 5,400 unknown keys froze the server for 12.5 s of CPU
/// per message, the e-stop with it. During a plan on the simulated arm,
/// another connection sends four; the operator's e-stop is acknowledged and
/// stops the plan, and each of the four is refused for its size in fields.
#[tokio::test]
async fn messages_of_thousands_of_keys_do_not_hold_the_estop() {
    let server = Server::start(&["--web", "127.0.0.1:0"]);
    let token = server.token().unwrap();
    let mut ws = operator(&server).await;
    hello_and_snapshot(&mut ws).await;
    let mut hostile = connect(&server.local(), "").await.unwrap();
    let mut text = String::from(r#"{"type":"probe","goal":"x","obstacle":"x""#);
    for k in 0..5400 {
        text.push_str(&format!(r#","k{k:05}":0"#));
    }
    text.push('}');
    generated_and_planned(&mut ws).await;
    for (id, kind) in [(2, "stack_confirm"), (3, "stack_dispatch")] {
        send(
            &mut ws,
            json!({"type": kind, "id": id, "revision": 1, "token": token}),
        )
        .await;
        assert_eq!(next_of(&mut ws, "stack_ack").await["id"], id);
    }
    for _ in 0..4 {
        hostile.send(Message::text(text.clone())).await.unwrap();
    }
    send(&mut ws, json!({"type": "stack_estop", "id": 4})).await;
    let status = acked_and_status(&mut ws, 4, |p| {
        p["running"] == false && !p["report"].is_null()
    })
    .await;
    assert_eq!(status["report"]["status"], "failed", "{status}");
    assert!(
        status["report"]["summary"]
            .as_str()
            .unwrap()
            .contains("e-stop"),
        "{status}"
    );
    for _ in 0..4 {
        let e = next_of(&mut hostile, "error").await;
        assert!(
            e["message"]
                .as_str()
                .unwrap()
                .contains("fields: expected at most 16"),
            "{e}"
        );
    }
}

/// Issue 21: the e-stop waited in the queue behind the probes (its own
/// client's and everyone's). Probes and then an e-stop, in one write: the
/// e-stop's ack comes before the last of the probes is answered.
#[test]
fn the_estop_is_answered_ahead_of_the_probes_sent_before_it() {
    let server = Server::start(&["--web", "127.0.0.1:0"]);
    let mut s = raw_ws(&server.local());
    let probes = 32;
    let mut burst = Vec::new();
    for i in 0..probes {
        let probe = json!({"type": "probe", "id": i, "goal": [0.3, 0.3, 0.1 + 1e-3 * i as f64], "obstacle": [0.1, 0.1, 0.16]}).to_string();
        burst.extend(client_frame(0x81, probe.len() as u64, probe.as_bytes()));
    }
    let estop = json!({"type": "stack_estop", "id": 100}).to_string();
    burst.extend(client_frame(0x81, estop.len() as u64, estop.as_bytes()));
    s.write_all(&burst).unwrap();
    let (mut answered, mut message) = (0, Vec::new());
    let ack = loop {
        let (first, payload) = server_frame(&mut s).expect("the server answers");
        message.extend_from_slice(&payload);
        if first & 0x80 == 0 {
            continue;
        }
        let text: Option<Value> =
            (first & 0x0f == 0x1).then(|| serde_json::from_slice(&message).unwrap());
        message.clear();
        match text {
            Some(v) if v["type"] == "probe_result" => answered += 1,
            Some(v) if v["id"] == 100 => break v,
            _ => {}
        }
    };
    assert_eq!(ack["type"], "stack_ack", "{ack}");
    assert!(
        ack["message"].as_str().unwrap().contains("E-STOP sent"),
        "{ack}"
    );
    assert!(
        answered < probes,
        "the ack came after all {answered} probes"
    );
}

/// Issue 32: a goal far outside the preset's domains is still probed, with a
/// warning naming each domain and the value; the shared probe's path carries it.
#[tokio::test]
async fn a_probe_outside_the_domains_is_answered_with_a_warning_naming_them() {
    let server = Server::start(&["--web", "127.0.0.1:0"]);
    let mut ws = connect(&server.local(), "").await.unwrap();
    hello_and_snapshot(&mut ws).await;
    send(
        &mut ws,
        json!({"type": "probe", "id": 3, "goal": [5.0, 5.0, 0.09], "obstacle": [0.13, 0.14, 0.16]}),
    )
    .await;
    // The answer, and the shared probe's path of its revision (in either order).
    let (mut answer, mut paths) = (None::<Value>, std::collections::HashMap::new());
    let (r, path) = loop {
        match next_text_or_node(&mut ws).await {
            (v, None) if v["type"] == "probe_result" => answer = Some(v),
            (_, Some(n)) if n["path"] == "/probe/path" => {
                paths.insert(n["props"]["revision"].to_string(), n);
            }
            _ => {}
        }
        if let Some(r) = &answer {
            if let Some(n) = paths.get(&r["revision"].to_string()) {
                break (r.clone(), n.clone());
            }
        }
    };
    let said = r["outside"].to_string();
    assert!(said.contains("outside the training domain of preset paper: goal x 5.000 m (the domain: 0.250 to 0.350 m)"), "{said}");
    assert!(said.contains("outside the test domain of preset paper: goal x 5.000 m (the domain: 0.020 to 0.620 m)"), "{said}");
    assert_eq!(path["props"]["outside"], r["outside"]);
    // Back inside both: no warning.
    send(
        &mut ws,
        json!({"type": "probe", "id": 4, "goal": [0.32, 0.34, 0.09], "obstacle": [0.13, 0.14, 0.16]}),
    )
    .await;
    assert_eq!(next_of(&mut ws, "probe_result").await["outside"], json!([]));
}
