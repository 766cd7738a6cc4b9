//! `ibcdmp bench --web`: what the browser view's server takes per probe and per
//! outcome map, on one core, and a probe's round trip over a real websocket.

use super::emit;
use anyhow::{Context, Result};
use futures_util::{SinkExt, StreamExt};
use ibc_dmp::app::host::Host;
use ibc_dmp::app::runtime::{outcome_map, Runtime};
use ibc_dmp::app::{App, DEFAULT_PARALLEL};
use ibc_dmp::rl::config::Preset;
use ibc_dmp::rl::policy::Policy;
use ibc_dmp::rl::task::{self, Scene};
use ibc_dmp::util::stats::percentile;
use ibc_dmp::web::{self, protocol, scene::Node, WebServer};
use serde::Serialize;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::oneshot;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::Message;

#[derive(Serialize)]
struct WebReport {
    /// One probe on the server: the policy's rollout, its metrics, the
    /// probe_result JSON and the /probe/path node (median, ms).
    probe_ms: f64,
    probe_ms_p90: f64,
    /// The outcome map: 24 x 20 goals and 20 test scenes rolled out as one
    /// batch through the actor, one core (median, ms).
    outcome_map_ms: f64,
    outcome_map_rollouts: usize,
    /// A probe sent over a websocket to `ibcdmp serve`'s loop until its
    /// probe_result arrives (median, ms), and how many were timed.
    round_trip_ms: f64,
    round_trip_ms_p90: f64,
    round_trips: usize,
    /// `ibcdmp serve`'s resident memory (VmRSS, MB) with no client; per
    /// websocket client (KB) with `clients` open that took their snapshot and
    /// idle, and with as many that never read (their send buffers full); and
    /// once they all closed (what the allocator kept).
    rss_base_mb: f64,
    rss_per_client_kb: f64,
    rss_per_stalled_client_kb: f64,
    rss_after_close_mb: f64,
    clients: usize,
    /// A stacking plan running on the simulated arm, `stack_estop` sent over a
    /// websocket: until its ack (the arm's flag is set before it is sent), and
    /// until /stack/status shows the run stopped by the e-stop (the arm stops
    /// at its next measured pose, every 0.1 s), with `estop_flooders` other
    /// clients flooding probes (median and p90 of `estop_trials`, ms), and
    /// with none (median).
    estop_ack_ms: f64,
    estop_ack_ms_p90: f64,
    estop_stopped_ms: f64,
    estop_stopped_ms_p90: f64,
    estop_stopped_unloaded_ms: f64,
    estop_flooders: usize,
    estop_trials: usize,
    /// Probes answered per second while they flooded.
    flood_probes_per_s: f64,
    /// The same e-stop with `estop_flooders` clients each sending issue 35's
    /// 59 KB probe of 5,400 unknown keys as soon as the last was answered
    /// (median and p90, ms; and how many of those were answered a second).
    estop_ack_many_keys_ms: f64,
    estop_ack_many_keys_ms_p90: f64,
    estop_stopped_many_keys_ms: f64,
    estop_stopped_many_keys_ms_p90: f64,
    many_keys_per_s: f64,
    /// The same e-stop from the operator's page opened while `clients` idle
    /// connections without the token hold every seat (it takes one of theirs).
    estop_ack_idle_ms: f64,
    estop_stopped_idle_ms: f64,
}

pub fn run(json: bool) -> Result<()> {
    let policy = Policy::shipped();
    let preset = policy.preset.clone();
    let fixed = task::fixed_scene(&preset.task);
    let scenes: Vec<Scene> = ibc_dmp::rl::task::test_scenes(&preset, 200, 5)?;

    let probe = probe_times(&policy, &preset, &scenes);
    let (maps, rollouts) = outcome_map_times(&policy)?;

    let mut trips = round_trips(&preset, fixed, 100)?;
    trips.sort_by(f64::total_cmp);

    let served = Served::start()?;
    let memory = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?
        .block_on(memory(&served, web::MAX_CLIENTS))?;
    let trials = 7;
    let flooders = web::MAX_CLIENTS - 1;
    let (unloaded, loaded, keys, idle) = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?
        .block_on(async {
            let unloaded = estops(&served, Load::Flood(0, probe_message), trials).await?;
            let loaded = estops(&served, Load::Flood(flooders, probe_message), trials).await?;
            let keys = estops(&served, Load::Flood(flooders, many_keys), trials).await?;
            let idle = estops(&served, Load::Idle(web::MAX_CLIENTS), trials).await?;
            anyhow::Ok((unloaded, loaded, keys, idle))
        })?;

    let report = WebReport {
        probe_ms: percentile(&probe, 0.5),
        probe_ms_p90: percentile(&probe, 0.9),
        outcome_map_ms: percentile(&maps, 0.5),
        outcome_map_rollouts: rollouts,
        round_trip_ms: percentile(&trips, 0.5),
        round_trip_ms_p90: percentile(&trips, 0.9),
        round_trips: trips.len(),
        rss_base_mb: memory.base_kb / 1024.0,
        rss_per_client_kb: memory.per_client_kb,
        rss_per_stalled_client_kb: memory.per_stalled_client_kb,
        rss_after_close_mb: memory.after_close_kb / 1024.0,
        clients: web::MAX_CLIENTS,
        estop_ack_ms: percentile(&loaded.ack, 0.5),
        estop_ack_ms_p90: percentile(&loaded.ack, 0.9),
        estop_stopped_ms: percentile(&loaded.stopped, 0.5),
        estop_stopped_ms_p90: percentile(&loaded.stopped, 0.9),
        estop_stopped_unloaded_ms: percentile(&unloaded.stopped, 0.5),
        estop_flooders: flooders,
        estop_trials: trials,
        flood_probes_per_s: loaded.probes_per_s,
        estop_ack_many_keys_ms: percentile(&keys.ack, 0.5),
        estop_ack_many_keys_ms_p90: percentile(&keys.ack, 0.9),
        estop_stopped_many_keys_ms: percentile(&keys.stopped, 0.5),
        estop_stopped_many_keys_ms_p90: percentile(&keys.stopped, 0.9),
        many_keys_per_s: keys.probes_per_s,
        estop_ack_idle_ms: percentile(&idle.ack, 0.5),
        estop_stopped_idle_ms: percentile(&idle.stopped, 0.5),
    };
    if json {
        emit(&serde_json::to_string(&report)?);
    } else {
        print_web(&report);
    }
    Ok(())
}

/// Each probe on the server, rollout, metrics and encoding (ms), sorted.
fn probe_times(policy: &Policy, preset: &Preset, scenes: &[Scene]) -> Vec<f64> {
    let mut probe = Vec::new();
    for scene in scenes {
        let t = Instant::now();
        let episode = task::rollout(preset, *scene, policy.controller());
        let metrics = ibc_dmp::rl::paths::PathMetrics::of_episode(&episode, preset.dmp.dt);
        let text = protocol::probe_result(None, 1, "shipped", &episode, &metrics);
        let positions = episode
            .positions
            .iter()
            .flatten()
            .map(|&v| v as f32)
            .collect();
        let line = protocol::LineProps {
            color: "#ffffff".into(),
            opacity: 1.0,
            label: String::new(),
            of: protocol::LineOf::Path {},
        };
        let node = Node::new("/probe/path", protocol::NodeProps::Line(line))
            .with_array("positions", positions);
        std::hint::black_box((text, node.encode()));
        probe.push(t.elapsed().as_secs_f64() * 1e3);
    }
    probe.sort_by(f64::total_cmp);
    probe
}

/// Seven outcome maps (ms), sorted, and the rollouts of one.
fn outcome_map_times(policy: &Policy) -> Result<(Vec<f64>, usize)> {
    let mut maps = Vec::new();
    let mut rollouts = 0;
    for i in 0..7 {
        let obstacle = [0.1 + 0.02 * i as f64, 0.15, 0.16];
        let t = Instant::now();
        let map = outcome_map(policy, "shipped".into(), 1, obstacle).map_err(anyhow::Error::msg)?;
        maps.push(t.elapsed().as_secs_f64() * 1e3);
        rollouts = map.l_ar.len() + map.tests.len();
    }
    maps.sort_by(f64::total_cmp);
    Ok((maps, rollouts))
}

fn print_web(report: &WebReport) {
    emit(&format!(
        "probe on the server (rollout, metrics, encode): median {:.2} ms (p90 {:.2})",
        report.probe_ms, report.probe_ms_p90
    ));
    emit(&format!(
        "outcome map ({} rollouts in one batch, one core): median {:.0} ms",
        report.outcome_map_rollouts, report.outcome_map_ms
    ));
    emit(&format!(
        "probe over the websocket, sent to answered: median {:.2} ms (p90 {:.2}, {} probes)",
        report.round_trip_ms, report.round_trip_ms_p90, report.round_trips
    ));
    emit(&format!(
        "serve's memory: {:.0} MB, {:.0} KB per idle websocket client ({:.0} KB per client that never reads; {} clients), {:.0} MB once they closed",
        report.rss_base_mb, report.rss_per_client_kb, report.rss_per_stalled_client_kb, report.clients, report.rss_after_close_mb
    ));
    emit(&format!(
        "e-stop with {} clients flooding probes ({:.0} answered a second): acked in {:.1} ms (p90 {:.1}), the run shown stopped in {:.0} ms (p90 {:.0}); unloaded {:.0} ms ({} trials each)",
        report.estop_flooders, report.flood_probes_per_s, report.estop_ack_ms, report.estop_ack_ms_p90, report.estop_stopped_ms, report.estop_stopped_ms_p90, report.estop_stopped_unloaded_ms, report.estop_trials
    ));
    emit(&format!(
        "e-stop with {} clients sending 59 KB messages of 5,400 keys ({:.0} refused a second): acked in {:.1} ms (p90 {:.1}), the run shown stopped in {:.0} ms (p90 {:.0})",
        report.estop_flooders, report.many_keys_per_s, report.estop_ack_many_keys_ms, report.estop_ack_many_keys_ms_p90, report.estop_stopped_many_keys_ms, report.estop_stopped_many_keys_ms_p90
    ));
    emit(&format!(
        "e-stop from the operator's page opened with {} idle tokenless connections holding every seat: acked in {:.1} ms, the run shown stopped in {:.0} ms",
        report.clients, report.estop_ack_idle_ms, report.estop_stopped_idle_ms
    ));
}

/// `serve`'s loop on a thread, and a websocket client timing `n` probes.
fn round_trips(preset: &Preset, fixed: Scene, n: usize) -> Result<Vec<f64>> {
    let runtime = Runtime::new(App::new(fixed, DEFAULT_PARALLEL), PathBuf::from("runs"));
    let server = WebServer::start("127.0.0.1:0".parse()?, &runtime, web::publisher(preset))?;
    let addr = server.addr();
    let host = Host::start(runtime, vec![Box::new(server)]);
    let client = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let times = client.block_on(async move {
        let mut request = format!("ws://{addr}/ws").into_client_request()?;
        request
            .headers_mut()
            .insert("Sec-WebSocket-Protocol", protocol::SUBPROTOCOL.parse()?);
        let (mut ws, _) = tokio_tungstenite::connect_async(request).await?;
        let mut times = Vec::with_capacity(n);
        for i in 0..n {
            let goal = [0.2 + 0.3 * i as f64 / n as f64, 0.3, 0.09];
            let msg = serde_json::json!({"type": "probe", "id": i, "goal": goal, "obstacle": fixed.obstacle});
            let t = Instant::now();
            ws.send(Message::text(msg.to_string())).await?;
            loop {
                match ws.next().await.context("the server closed")?? {
                    Message::Text(text) if text.as_str().contains("\"probe_result\"") => break,
                    _ => continue,
                }
            }
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
        anyhow::Ok(times)
    });
    host.stop();
    times
}

/// `ibcdmp serve` on a free port, measured from outside as a browser sees it.
struct Served {
    child: std::process::Child,
    /// host:port
    addr: String,
    token: String,
}

impl Served {
    fn start() -> Result<Served> {
        use std::io::BufRead;
        let mut child = std::process::Command::new(std::env::current_exe()?)
            .args(["serve", "--web", "127.0.0.1:0"])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::null())
            .spawn()?;
        let mut line = String::new();
        let stdout = child.stdout.take().context("serve's stdout")?;
        std::io::BufReader::new(stdout).read_line(&mut line)?;
        let url = line
            .trim()
            .strip_prefix("browser view: http://")
            .with_context(|| format!("serve printed {line:?}, expected its URL"))?;
        let (addr, token) = url.split_once("/?token=").context("a token in the URL")?;
        Ok(Served {
            addr: addr.to_string(),
            token: token.to_string(),
            child,
        })
    }

    /// Its VmRSS, KB.
    fn rss_kb(&self) -> Result<f64> {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.child.id()))?;
        let kb = status
            .lines()
            .find_map(|l| l.strip_prefix("VmRSS:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
            .context("VmRSS in /proc/PID/status")?;
        Ok(kb)
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// A websocket client of `addr` (the operator's with its token), or why the
/// server refused it.
async fn connect_as(addr: &str, token: Option<&str>) -> Result<Ws> {
    let query = token.map_or(String::new(), |t| format!("?token={t}"));
    let mut request = format!("ws://{addr}/ws{query}").into_client_request()?;
    request
        .headers_mut()
        .insert("Sec-WebSocket-Protocol", protocol::SUBPROTOCOL.parse()?);
    Ok(tokio_tungstenite::connect_async(request).await?.0)
}

async fn connect(addr: &str) -> Result<Ws> {
    connect_as(addr, None).await
}

/// Reads `ws` up to the end of its snapshot.
async fn snapshot(ws: &mut Ws) -> Result<()> {
    loop {
        if let Message::Text(t) = ws.next().await.context("the server closed")?? {
            if t.as_str().contains("\"snapshot_end\"") {
                return Ok(());
            }
        }
    }
}

/// Connects as soon as the server has a seat again (closed clients give theirs back).
async fn connect_when_free(addr: &str) -> Result<Ws> {
    for _ in 0..500 {
        match connect(addr).await {
            Ok(ws) => return Ok(ws),
            Err(_) => tokio::time::sleep(Duration::from_millis(10)).await,
        }
    }
    connect(addr).await
}

struct Memory {
    base_kb: f64,
    per_client_kb: f64,
    per_stalled_client_kb: f64,
    after_close_kb: f64,
}

/// The server's memory with `n` clients that took their snapshot, with `n`
/// that never read, and after they closed.
async fn memory(served: &Served, n: usize) -> Result<Memory> {
    // What the server writes into a stalled client's buffers has no event to wait on.
    let settle = || tokio::time::sleep(Duration::from_millis(500));
    let mut first = connect(&served.addr).await?;
    snapshot(&mut first).await?;
    drop(first);
    settle().await;
    let base_kb = served.rss_kb()?;
    let mut clients = Vec::with_capacity(n);
    for _ in 0..n {
        let mut ws = connect_when_free(&served.addr).await?;
        snapshot(&mut ws).await?;
        clients.push(ws);
    }
    settle().await;
    let per_client_kb = (served.rss_kb()? - base_kb) / n as f64;
    for mut ws in clients.drain(..) {
        let _ = ws.close(None).await;
    }
    let mut stalled = Vec::with_capacity(n);
    for _ in 0..n {
        stalled.push(connect_when_free(&served.addr).await?);
    }
    settle().await;
    let per_stalled_client_kb = (served.rss_kb()? - base_kb) / n as f64;
    drop(stalled);
    // All seats back: every connection has ended on the server.
    for _ in 0..n {
        clients.push(connect_when_free(&served.addr).await?);
    }
    drop(clients);
    settle().await;
    Ok(Memory {
        base_kb,
        per_client_kb,
        per_stalled_client_kb,
        after_close_kb: served.rss_kb()?,
    })
}

/// A client that keeps what the server says: the latest /stack/status and the
/// answers by id.
struct Watcher {
    ws: Ws,
    status: serde_json::Value,
    answers: std::collections::HashMap<u64, serde_json::Value>,
    next_id: u64,
}

impl Watcher {
    /// Sends `request` with a new id; the id.
    async fn send(&mut self, mut request: serde_json::Value) -> Result<u64> {
        self.next_id += 1;
        request["id"] = self.next_id.into();
        self.ws.send(Message::text(request.to_string())).await?;
        Ok(self.next_id)
    }

    /// Reads until `done` holds.
    async fn until(&mut self, done: impl Fn(&Watcher) -> bool) -> Result<()> {
        while !done(self) {
            match self.ws.next().await.context("the server closed")?? {
                Message::Text(t) => {
                    let v: serde_json::Value = serde_json::from_str(t.as_str())?;
                    if let Some(id) = v["id"].as_u64() {
                        self.answers.insert(id, v);
                    }
                }
                Message::Binary(b) => {
                    let node = web::scene::decode(&b).map_err(anyhow::Error::msg)?;
                    if node.header["path"] == "/stack/status" {
                        self.status = node.header["props"].clone();
                    }
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// Sends `request` and waits for its answer: a `stack_ack`, else an error saying so.
    async fn ask(&mut self, request: serde_json::Value) -> Result<serde_json::Value> {
        let id = self.send(request.clone()).await?;
        self.until(|w| w.answers.contains_key(&id)).await?;
        let answer = self.answers[&id].clone();
        anyhow::ensure!(
            answer["type"] == "stack_ack",
            "{request}: expected a stack_ack, got {answer}"
        );
        Ok(answer)
    }
}

/// What the e-stop trials measured (ms), and how fast the flood was answered.
struct Estops {
    ack: Vec<f64>,
    stopped: Vec<f64>,
    probes_per_s: f64,
}

/// What the other clients do while the e-stops are measured.
enum Load {
    /// This many, each sending the message `.1` makes (from a count) as soon
    /// as the last was answered.
    Flood(usize, fn(usize) -> String),
    /// This many connections without the token, holding their seats, idle.
    Idle(usize),
}

/// A probe to a goal that moves with `k`.
fn probe_message(k: usize) -> String {
    let goal = [0.2 + 0.003 * (k % 100) as f64, 0.3, 0.09];
    serde_json::json!({"type": "probe", "goal": goal, "obstacle": [0.1, 0.15, 0.16]}).to_string()
}

/// Issue 35's message: a probe with a wrong goal and 5,400 unknown keys.
fn many_keys(_: usize) -> String {
    let mut text = String::from(r#"{"type":"probe","goal":"x","obstacle":"x""#);
    for k in 0..5400 {
        text.push_str(&format!(r#","k{k:05}":0"#));
    }
    text.push('}');
    text
}

/// The load's clients, on a thread and runtime of their own as other programs
/// would be (so the operator's client is not held up by them in this process),
/// connected.
struct LoadClients {
    /// Sent to end them.
    stop: oneshot::Sender<()>,
    /// Once they are connected, or why not.
    connected: oneshot::Receiver<Result<()>>,
    /// How many messages they had answered.
    thread: std::thread::JoinHandle<Result<usize>>,
}

fn start_load(addr: &str, load: Load) -> LoadClients {
    let (stop, stopped) = oneshot::channel::<()>();
    let (ready, connected) = oneshot::channel::<Result<()>>();
    let addr = addr.to_string();
    let thread = std::thread::spawn(move || {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()?;
        runtime.block_on(async move {
            let flooding = Arc::new(AtomicBool::new(true));
            let mut floods = Vec::new();
            let mut idle = Vec::new();
            let opened: Result<()> = async {
                match load {
                    Load::Flood(n, message) => {
                        for _ in 0..n {
                            let ws = connect_when_free(&addr).await?;
                            floods.push(tokio::spawn(flood(ws, Arc::clone(&flooding), message)));
                        }
                    }
                    Load::Idle(n) => {
                        for _ in 0..n {
                            idle.push(connect_when_free(&addr).await?);
                        }
                    }
                }
                Ok(())
            }
            .await;
            let failed = opened.is_err();
            let _ = ready.send(opened);
            if !failed {
                let _ = stopped.await;
            }
            flooding.store(false, Ordering::SeqCst);
            drop(idle);
            let mut answered = 0;
            for f in floods {
                answered += f.await??;
            }
            Ok(answered)
        })
    });
    LoadClients {
        stop,
        connected,
        thread,
    }
}

/// `trials` plans dispatched to the simulated arm from the operator's
/// connection and e-stopped while it moves, under `load`.
async fn estops(served: &Served, load: Load, trials: usize) -> Result<Estops> {
    let LoadClients {
        stop,
        connected,
        thread,
    } = start_load(&served.addr, load);
    match connected.await {
        Ok(Ok(())) => {}
        Ok(Err(e)) => return Err(e.context("connecting the load's clients")),
        Err(_) => anyhow::bail!("the load's thread ended: {:?}", thread.join()),
    }
    let flood_start = Instant::now();
    let mut w = Watcher {
        ws: connect_as(&served.addr, Some(&served.token)).await?,
        status: serde_json::Value::Null,
        answers: Default::default(),
        next_id: 0,
    };
    let token = &served.token;
    let (mut ack, mut stopped) = (Vec::new(), Vec::new());
    let mut seed = 0;
    while ack.len() < trials {
        seed += 1;
        let generated = w
            .ask(serde_json::json!({"type": "stack_generate", "seed": seed}))
            .await?;
        let revision = generated["revision"].clone();
        w.until(|w| w.status["revision"] == revision && w.status["plan_current"] == true)
            .await?;
        if w.status["refused"] != 0 {
            continue; // a scene the checks refuse cannot be confirmed
        }
        w.ask(serde_json::json!({"type": "stack_confirm", "revision": revision, "token": token}))
            .await?;
        w.ask(serde_json::json!({"type": "stack_dispatch", "revision": revision, "token": token}))
            .await?;
        // The arm moving: on a trajectory, its first pose measured.
        w.until(|w| w.status["running"] == true && w.status["trajectory"].is_u64())
            .await?;
        let t = Instant::now();
        let id = w.send(serde_json::json!({"type": "stack_estop"})).await?;
        w.until(|w| w.answers.contains_key(&id)).await?;
        ack.push(t.elapsed().as_secs_f64() * 1e3);
        w.until(|w| w.status["running"] == false && !w.status["report"].is_null())
            .await?;
        stopped.push(t.elapsed().as_secs_f64() * 1e3);
        let summary = w.status["report"]["summary"].as_str().unwrap_or_default();
        anyhow::ensure!(
            summary.contains("e-stop"),
            "the run ended but not by the e-stop: {summary}"
        );
    }
    let _ = stop.send(());
    let probes = thread
        .join()
        .map_err(|_| anyhow::anyhow!("the load's thread panicked"))??;
    ack.sort_by(f64::total_cmp);
    stopped.sort_by(f64::total_cmp);
    Ok(Estops {
        ack,
        stopped,
        probes_per_s: probes as f64 / flood_start.elapsed().as_secs_f64(),
    })
}

/// Messages, each sent once the last is answered, until `stop`; how many were answered.
async fn flood(
    mut ws: Ws,
    flooding: Arc<AtomicBool>,
    message: fn(usize) -> String,
) -> Result<usize> {
    let mut answered = 0;
    while flooding.load(Ordering::SeqCst) {
        ws.send(Message::text(message(answered))).await?;
        loop {
            if let Message::Text(t) = ws.next().await.context("the server closed")?? {
                let text = t.as_str();
                if text.contains("\"probe_result\"") || text.contains("\"error\"") {
                    break;
                }
            }
        }
        answered += 1;
    }
    Ok(answered)
}
