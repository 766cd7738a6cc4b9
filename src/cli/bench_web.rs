//! `ibcdmp bench --web`: what the browser view's server takes per probe and per
//! outcome map, on one core, and a probe's round trip over a real websocket.

use super::bench::percentile;
use super::emit;
use anyhow::{Context, Result};
use futures_util::{SinkExt, StreamExt};
use ibc_dmp::app::runtime::{outcome_map, Runtime};
use ibc_dmp::app::{App, DEFAULT_PARALLEL};
use ibc_dmp::config::Preset;
use ibc_dmp::policy::Policy;
use ibc_dmp::task::{self, Scene};
use ibc_dmp::web::{self, protocol, scene::Node, WebServer};
use serde::Serialize;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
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
}

pub fn run(json: bool) -> Result<()> {
    let policy = Policy::shipped();
    let preset = policy.preset.clone();
    let fixed = task::fixed_scene(&preset.task);
    let scenes: Vec<Scene> = ibc_dmp::eval::test_scenes(&preset, 200, 5)?;

    let mut probe = Vec::new();
    for scene in &scenes {
        let t = Instant::now();
        let episode = task::rollout(&preset, *scene, policy.controller());
        let metrics = ibc_dmp::paths::PathMetrics::of_episode(&episode, preset.dmp.dt);
        let text = protocol::probe_result(None, 1, "shipped", &episode, &metrics);
        let positions = episode
            .positions
            .iter()
            .flatten()
            .map(|&v| v as f32)
            .collect();
        let node = Node::new("/probe/path", "line", serde_json::json!({}))
            .with_array("positions", positions);
        std::hint::black_box((text, node.encode()));
        probe.push(t.elapsed().as_secs_f64() * 1e3);
    }
    probe.sort_by(f64::total_cmp);

    let mut maps = Vec::new();
    let mut rollouts = 0;
    for i in 0..7 {
        let obstacle = [0.1 + 0.02 * i as f64, 0.15, 0.16];
        let t = Instant::now();
        let map =
            outcome_map(&policy, "shipped".into(), 1, obstacle).map_err(anyhow::Error::msg)?;
        maps.push(t.elapsed().as_secs_f64() * 1e3);
        rollouts = map.l_ar.len() + map.tests.len();
    }
    maps.sort_by(f64::total_cmp);

    let mut trips = round_trips(&preset, fixed, 100)?;
    trips.sort_by(f64::total_cmp);

    let report = WebReport {
        probe_ms: percentile(&probe, 0.5),
        probe_ms_p90: percentile(&probe, 0.9),
        outcome_map_ms: percentile(&maps, 0.5),
        outcome_map_rollouts: rollouts,
        round_trip_ms: percentile(&trips, 0.5),
        round_trip_ms_p90: percentile(&trips, 0.9),
        round_trips: trips.len(),
    };
    if json {
        emit(&serde_json::to_string(&report)?);
    } else {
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
    }
    Ok(())
}

/// `serve`'s loop on a thread, and a websocket client timing `n` probes.
fn round_trips(preset: &Preset, fixed: Scene, n: usize) -> Result<Vec<f64>> {
    let mut runtime = Runtime::new(App::new(fixed, DEFAULT_PARALLEL), PathBuf::from("runs"));
    let server = WebServer::start("127.0.0.1:0".parse()?, &runtime, web::publisher(preset))?;
    let addr = server.addr();
    let stop = Arc::new(AtomicBool::new(false));
    let wake = runtime.requests();
    let looping = Arc::clone(&stop);
    let serving = std::thread::spawn(move || {
        while !looping.load(Ordering::SeqCst) {
            runtime.wait(Duration::from_millis(100));
            server.publish(&runtime);
        }
    });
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
    stop.store(true, Ordering::SeqCst);
    wake.run(|_| {});
    let _ = serving.join();
    times
}
