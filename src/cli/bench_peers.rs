//! `ibcdmp bench --peers PYTHON`: ours beside what a user would write instead,
//! on one thread, in interleaved rounds (ours, then each peer, then ours again),
//! each as a ratio; and the probe and the outcome map against their FLOP floor,
//! their multiply-adds at the machine's one-thread sgemm rate measured in the
//! same run.

use super::bench_shared::{
    optimise_rollouts, optimise_times, run_script, time_pytorch, PytorchReport,
};
use super::emit;
use anyhow::{Context, Result};
use ibc_dmp::app::runtime::{map_scenes, outcome_map};
use ibc_dmp::app::OutcomeMap;
use ibc_dmp::rl::agent::AgentKind;
use ibc_dmp::rl::config::Preset;
use ibc_dmp::rl::nn;
use ibc_dmp::rl::policy::Policy;
use ibc_dmp::rl::task::{self, Scene};
use ibc_dmp::rl::train::{self, Trainer};
use ibc_dmp::util::stats::{median, percentile};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// The numpy twin of the probe and the outcome map.
const NUMPY_SCRIPT: &str = include_str!("../../benches/numpy_rollout.py");
/// The OpenCV pipeline beside the detector.
const OPENCV_SCRIPT: &str = include_str!("../../benches/opencv_detect.py");
/// Pairs of passes over `bench --detect`'s frames a round (after one
/// untimed each), one by ours and one by the OpenCV peer; with `--detect`,
/// all the bench does, `DETECT_ONLY_PAIRS` in all.
const DETECT_PAIRS: usize = 4;
const DETECT_ONLY_PAIRS: usize = 40;

/// Rounds of ours and the peers, interleaved.
const ROUNDS: usize = 3;
/// Probes (rollouts at batch 1) of ours a round, on test scenes.
const PROBES: usize = 42;
/// Outcome maps of ours a round, each after one sgemm product of `SGEMM_N`
/// square that measures the machine's rate.
const MAPS: usize = 3;
const SGEMM_N: usize = 1024;
/// The numpy peer's position and L-AR tolerances against ours (float32 networks
/// summed in another order; measured 1.2e-7 m and 3.9e-7).
const POSITION_TOLERANCE: f64 = 1e-5;
const L_AR_TOLERANCE: f64 = 1e-4;

/// What a peer stands beside: one of ours, timed the same way.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
enum Task {
    /// One probe on the server: one DMP rollout with the actor at batch 1.
    Probe,
    /// The outcome map: its 500 rollouts as one batch through the actor.
    OutcomeMap,
    /// One full IBC-DMP update at the preset's batch sizes.
    Update,
    /// One 640x480 frame through the detector (`bench --detect`'s frames).
    Detection,
}

impl Task {
    /// The peer that does the same work.
    fn peer(self) -> Peer {
        match self {
            Task::Probe | Task::OutcomeMap => Peer::Numpy,
            Task::Update => Peer::Pytorch,
            Task::Detection => Peer::Opencv,
        }
    }
}

/// The peers: a script each, run with `--peers PYTHON`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Peer {
    /// `benches/numpy_rollout.py`: the probe and the outcome map.
    Numpy,
    /// `benches/pytorch_update.py`: the update.
    Pytorch,
    /// `benches/opencv_detect.py`: the detector's frame.
    Opencv,
}

impl Peer {
    const ALL: [Peer; 3] = [Peer::Numpy, Peer::Pytorch, Peer::Opencv];

    fn name(self) -> &'static str {
        match self {
            Peer::Numpy => "numpy",
            Peer::Pytorch => "PyTorch",
            Peer::Opencv => "OpenCV",
        }
    }

    /// The module a Python needs for this peer.
    fn module(self) -> &'static str {
        match self {
            Peer::Numpy => "numpy",
            Peer::Pytorch => "torch",
            Peer::Opencv => "cv2",
        }
    }
}

/// One of ours beside its peer.
#[derive(Serialize)]
struct Row {
    task: Task,
    /// Median over all rounds, ms.
    ours_ms: f64,
    /// Multiply-adds of the actor's (or networks') passes at the sgemm rate, ms
    /// (none for the update: its backward passes are not one product).
    #[serde(skip_serializing_if = "Option::is_none")]
    floor_ms: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    ours_over_floor: Option<f64>,
    peer: PeerResult,
    /// The detection's passes, ours and the peer's, in pairs.
    #[serde(skip_serializing_if = "Option::is_none")]
    paired: Option<detection::PairedRatio>,
}

#[derive(Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
enum PeerResult {
    Measured {
        peer: &'static str,
        version: String,
        /// Median over all rounds, ms.
        ms: f64,
        /// Its time over ours.
        ours_faster_by: f64,
    },
    Unavailable {
        peer: &'static str,
        why: String,
    },
}

#[derive(Serialize)]
struct PeersReport {
    preset: String,
    threads: usize,
    rounds: usize,
    /// One-thread `matrixmultiply::sgemm` on 1024 x 1024 matrices (median, GFLOP/s).
    sgemm_gflops: f64,
    rows: Vec<Row>,
    /// The trajectory optimiser's rollouts a second (96 x 80 on the fixed-goal scene; no peer).
    optimise_rollouts_per_s: f64,
    /// The actor's forward alone (median, µs): through sgemm as training runs
    /// it, and with the weights packed once as a policy's rollouts run it.
    forward_us: ForwardTimes,
    /// The numpy peer against ours: the largest position difference of the probe
    /// (m), the largest L-AR difference over the probe and the map's rollouts,
    /// and the map's rollouts whose collision flag differs.
    #[serde(skip_serializing_if = "Option::is_none")]
    numpy_check: Option<Check>,
    /// The OpenCV peer's centres against our detections on the same frames.
    #[serde(skip_serializing_if = "Option::is_none")]
    opencv_agreement: Option<detection::Agreement>,
}

#[derive(Serialize)]
struct ForwardTimes {
    sgemm_batch_1: f64,
    packed_batch_1: f64,
    sgemm_batch_500: f64,
    packed_batch_500: f64,
}

impl ForwardTimes {
    fn measure() -> ForwardTimes {
        let r = nn::bench_packed_forward(200);
        let us = |t: nn::Timing| t.median.as_secs_f64() * 1e6;
        ForwardTimes {
            sgemm_batch_1: us(r.sgemm_1),
            packed_batch_1: us(r.packed_1),
            sgemm_batch_500: us(r.sgemm_500),
            packed_batch_500: us(r.packed_500),
        }
    }
}

#[derive(Serialize, Clone, Copy)]
struct Check {
    position: f64,
    l_ar: f64,
    collided_differ: usize,
    position_tolerance: f64,
    l_ar_tolerance: f64,
    within: bool,
}

/// What the numpy script prints.
#[derive(Deserialize)]
struct NumpyReport {
    probe_times_ms: Vec<f64>,
    outcome_map_times_ms: Vec<f64>,
    probe_positions: Vec<[f64; 3]>,
    probe_l_ar: f64,
    map_l_ar: Vec<f64>,
    map_collided: Vec<bool>,
}

/// The numpy script's input: the policy, one probe's scene and the map's scenes.
#[derive(Serialize)]
struct NumpyJob<'a> {
    policy: &'a Policy,
    probe_scene: Scene,
    map_scenes: &'a [Scene],
}

/// Times of ours, all rounds pooled.
#[derive(Default)]
struct Ours {
    probe: Vec<f64>,
    map: Vec<f64>,
    update: Vec<f64>,
    sgemm: Vec<f64>,
}

pub fn run(python: &Path, preset_path: &Path, updates: usize, json: bool) -> Result<()> {
    let policy = Policy::shipped();
    let preset = Preset::load(preset_path)?;
    let probe_scenes = task::test_scenes(&policy.preset, PROBES, 5)?;
    let obstacle = policy.preset.task.fixed_obstacle;
    let goals = OutcomeMap::goals(&policy.preset).0;
    let map_scenes = map_scenes(&policy.preset, &goals, obstacle).map_err(anyhow::Error::msg)?;
    let versions: Vec<(Peer, Result<String, String>)> = Peer::ALL
        .iter()
        .map(|&peer| (peer, module_version(python, peer.module())))
        .collect();
    let available = |peer: Peer| versions.iter().any(|(p, v)| *p == peer && v.is_ok());

    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let demos = train::random_transitions(&preset, preset.agent.demo_size, &mut rng)?;
    let bench = Bench {
        python,
        policy: &policy,
        preset: &preset,
        obstacle,
        probe_scenes: &probe_scenes,
        job: write_job(&policy, probe_scenes[0], &map_scenes)?,
        numpy: available(Peer::Numpy),
        pytorch: available(Peer::Pytorch),
        detection: detection::Frames::write()?,
        updates,
    };
    let mut opencv = match available(Peer::Opencv) {
        true => Some(bench.detection.start_opencv(python)?),
        false => None,
    };
    let trainer = Trainer::new(&preset, AgentKind::Ibc, 0, &demos)?;
    let measured = bench.rounds(trainer, opencv.as_mut())?;
    let opencv_agreement = opencv
        .as_ref()
        .map(|peer| bench.detection.agreement(peer))
        .transpose()?;
    let frames_a_pass = bench.detection.len();
    drop(opencv);
    drop(bench);
    let optimise = optimise_times(&preset, task::fixed_scene(&preset.task));

    let sgemm_gflops = median(&measured.ours.sgemm);
    let numpy_check = measured
        .numpy
        .first()
        .map(|n| check_numpy(n, &policy, probe_scenes[0], obstacle))
        .transpose()?;
    let report = PeersReport {
        preset: preset.name.clone(),
        threads: 1,
        rounds: ROUNDS,
        sgemm_gflops,
        rows: rows(
            &measured,
            &versions,
            &policy,
            map_scenes.len(),
            sgemm_gflops,
            frames_a_pass,
        ),
        optimise_rollouts_per_s: optimise_rollouts() as f64 / percentile(&optimise, 0.5) * 1e3,
        forward_us: ForwardTimes::measure(),
        numpy_check,
        opencv_agreement,
    };
    if json {
        emit(&serde_json::to_string(&report)?);
    } else {
        print_peers(&report);
    }
    match report.numpy_check {
        Some(c) if !c.within => anyhow::bail!(
            "the numpy peer's rollouts are not ours: positions {:.1e} m apart (tolerance {POSITION_TOLERANCE:.0e}), \
             L-AR {:.1e} (tolerance {L_AR_TOLERANCE:.0e}), {} collision flags differ; its times compare other work",
            c.position,
            c.l_ar,
            c.collided_differ
        ),
        _ => Ok(()),
    }
}

/// What the rounds time, and with what.
struct Bench<'a> {
    python: &'a Path,
    policy: &'a Policy,
    preset: &'a Preset,
    obstacle: [f64; 3],
    probe_scenes: &'a [Scene],
    job: JobFile,
    numpy: bool,
    pytorch: bool,
    detection: detection::Frames,
    updates: usize,
}

/// All rounds' times, ours and the peers'.
struct Measured {
    ours: Ours,
    numpy: Vec<NumpyReport>,
    pytorch: Vec<PytorchReport>,
    detection: detection::Pairs,
}

impl Bench<'_> {
    /// Each round: ours (the sgemm rate, a map and a share of the probes, three
    /// times), the numpy peer, our update, the PyTorch peer, our detector
    /// and the OpenCV peer pass by pass.
    fn rounds(
        &self,
        mut trainer: Trainer,
        mut opencv: Option<&mut detection::OpencvPeer>,
    ) -> Result<Measured> {
        let mut m = Measured {
            ours: Ours::default(),
            numpy: Vec::new(),
            pytorch: Vec::new(),
            detection: detection::Pairs::default(),
        };
        for round in 0..ROUNDS {
            // The rate beside each map, so both see the same load on a shared machine.
            for probes in self.probe_scenes.chunks(PROBES / MAPS) {
                m.ours.sgemm.push(nn::sgemm_gflops(SGEMM_N));
                let t = Instant::now();
                let map = outcome_map(self.policy, "shipped".into(), 1, self.obstacle);
                std::hint::black_box(map.map_err(anyhow::Error::msg)?);
                m.ours.map.push(t.elapsed().as_secs_f64() * 1e3);
                for scene in probes {
                    let t = Instant::now();
                    let preset = &self.policy.preset;
                    std::hint::black_box(task::rollout(preset, *scene, self.policy.controller()));
                    m.ours.probe.push(t.elapsed().as_secs_f64() * 1e3);
                }
            }
            if self.numpy {
                m.numpy.push(run_numpy(self.python, &self.job.0)?);
            }
            let warmup = if round == 0 { self.updates / 5 + 1 } else { 1 };
            let times = trainer.time_updates(warmup, self.updates);
            m.ours.update.extend(times.iter().map(|s| s * 1e3));
            if self.pytorch {
                m.pytorch
                    .push(time_pytorch(self.python, self.preset, self.updates)?);
            }
            match opencv.as_deref_mut() {
                Some(peer) => self
                    .detection
                    .time_pairs(peer, DETECT_PAIRS, &mut m.detection)?,
                None => (m.detection.ours).extend(self.detection.time_ours(DETECT_PAIRS)?),
            }
        }
        Ok(m)
    }
}

/// Each task's row: ours, its floor, its peer's time or why there is none.
fn rows(
    m: &Measured,
    versions: &[(Peer, Result<String, String>)],
    policy: &Policy,
    map_rollouts: usize,
    sgemm_gflops: f64,
    frames_a_pass: usize,
) -> Vec<Row> {
    let steps = policy.preset.dmp.steps;
    let floor_ms = |rollouts: usize| {
        let macs = nn::forward_macs(policy.actor.sizes(), rollouts * steps);
        2.0 * macs as f64 / (sgemm_gflops * 1e9) * 1e3
    };
    let numpy_times = |times: fn(&NumpyReport) -> &[f64]| -> Vec<f64> {
        m.numpy.iter().flat_map(|n| times(n).to_vec()).collect()
    };
    [
        (Task::Probe, &m.ours.probe, Some(1)),
        (Task::OutcomeMap, &m.ours.map, Some(map_rollouts)),
        (Task::Update, &m.ours.update, None),
        (Task::Detection, &m.detection.ours, None),
    ]
    .into_iter()
    .map(|(task, times, rollouts)| {
        let ours_ms = median(times);
        let peer_times = match task {
            Task::Probe => numpy_times(|n| &n.probe_times_ms),
            Task::OutcomeMap => numpy_times(|n| &n.outcome_map_times_ms),
            Task::Update => m.pytorch.iter().map(|p| p.full_update_ms).collect(),
            Task::Detection => m.detection.peer.clone(),
        };
        let peer = task.peer();
        let version = versions.iter().find(|(p, _)| *p == peer);
        let peer = match version.map(|(_, v)| v.clone()) {
            Some(Ok(version)) => PeerResult::Measured {
                peer: peer.name(),
                version,
                ms: median(&peer_times),
                ours_faster_by: median(&peer_times) / ours_ms,
            },
            Some(Err(why)) => PeerResult::Unavailable {
                peer: peer.name(),
                why,
            },
            None => PeerResult::Unavailable {
                peer: peer.name(),
                why: "not asked".into(),
            },
        };
        let floor = rollouts.map(floor_ms);
        let measured = matches!(peer, PeerResult::Measured { .. });
        Row {
            task,
            ours_ms,
            floor_ms: floor,
            ours_over_floor: floor.map(|f| ours_ms / f),
            peer,
            paired: (task == Task::Detection && measured).then(|| m.detection.ratio(frames_a_pass)),
        }
    })
    .collect()
}

/// The numpy job file, removed when dropped.
struct JobFile(PathBuf);

impl Drop for JobFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

fn write_job(policy: &Policy, probe_scene: Scene, map_scenes: &[Scene]) -> Result<JobFile> {
    let path = std::env::temp_dir().join(format!("ibcdmp-peers-{}.json", std::process::id()));
    let job = NumpyJob {
        policy,
        probe_scene,
        map_scenes,
    };
    std::fs::write(&path, serde_json::to_vec(&job)?)
        .with_context(|| format!("cannot write the numpy job {}", path.display()))?;
    Ok(JobFile(path))
}

/// The version of `module` in `python`, or why it cannot be had (in one line).
fn module_version(python: &Path, module: &str) -> Result<String, String> {
    let out = Command::new(python)
        .args([
            "-c",
            &format!("import {module}; print({module}.__version__)"),
        ])
        .output()
        .map_err(|e| format!("cannot start {}: {e}", python.display()))?;
    if out.status.success() {
        return Ok(String::from_utf8_lossy(&out.stdout).trim().to_string());
    }
    let stderr = String::from_utf8_lossy(&out.stderr);
    Err(format!(
        "{} {}: {}",
        python.display(),
        out.status,
        stderr.lines().last().unwrap_or("no message")
    ))
}

/// Runs the numpy script on the job with `python`, its BLAS on one thread.
fn run_numpy(python: &Path, job: &Path) -> Result<NumpyReport> {
    let mut command = Command::new(python);
    command
        .arg("-")
        .arg("--input")
        .arg(job)
        .args(["--probes", "6", "--maps", "2"])
        // Set on some processors for old OpenBLAS builds; they slow a current
        // one, so they are unset (both) for this command alone.
        .env_remove("OPENBLAS_CORETYPE")
        .env_remove("OPENBLAS_L2_SIZE");
    run_script(command, NUMPY_SCRIPT, "--peers", python, "numpy")
}

/// The numpy rollouts against ours on the probe's scene and the map's scenes.
fn check_numpy(
    numpy: &NumpyReport,
    policy: &Policy,
    probe: Scene,
    obstacle: [f64; 3],
) -> Result<Check> {
    let ours = task::rollout(&policy.preset, probe, policy.controller());
    let map = outcome_map(policy, "shipped".into(), 1, obstacle).map_err(anyhow::Error::msg)?;
    let ours_l_ar = map
        .l_ar
        .iter()
        .copied()
        .chain(map.tests.iter().map(|e| e.l_ar));
    let ours_collided = map
        .collided
        .iter()
        .copied()
        .chain(map.tests.iter().map(|e| e.collided));
    let position = if ours.positions.len() == numpy.probe_positions.len() {
        (ours.positions.iter().zip(&numpy.probe_positions))
            .flat_map(|(a, b)| (0..3).map(move |k| (a[k] - b[k]).abs()))
            .fold(0.0, f64::max)
    } else {
        f64::INFINITY
    };
    let l_ar = ours_l_ar
        .zip(&numpy.map_l_ar)
        .map(|(a, b)| (a - b).abs())
        .fold((ours.l_ar - numpy.probe_l_ar).abs(), f64::max);
    let collided_differ = ours_collided
        .zip(&numpy.map_collided)
        .filter(|(a, b)| a != *b)
        .count();
    let count_same = numpy.map_l_ar.len() == map.l_ar.len() + map.tests.len();
    Ok(Check {
        position,
        l_ar,
        collided_differ,
        position_tolerance: POSITION_TOLERANCE,
        l_ar_tolerance: L_AR_TOLERANCE,
        within: count_same
            && position <= POSITION_TOLERANCE
            && l_ar <= L_AR_TOLERANCE
            && collided_differ == 0,
    })
}

fn print_peers(report: &PeersReport) {
    emit(&format!(
        "ours beside the peers, one thread, {} rounds interleaved (medians); sgemm {:.1} GFLOP/s on {SGEMM_N}x{SGEMM_N}",
        report.rounds, report.sgemm_gflops
    ));
    for row in &report.rows {
        let name = match row.task {
            Task::Probe => "probe (1 rollout, batch 1)",
            Task::OutcomeMap => "outcome map (500 rollouts)",
            Task::Update => "full IBC update",
            Task::Detection => "detection (640x480 frame)",
        };
        let floor = match (row.floor_ms, row.ours_over_floor) {
            (Some(f), Some(r)) => format!("; {r:.2}x its floor of {f:.3} ms"),
            _ => String::new(),
        };
        let peer = match &row.peer {
            PeerResult::Measured {
                peer,
                version,
                ms,
                ours_faster_by,
            } if *ours_faster_by >= 1.0 => {
                format!("{peer} {version} {ms:.3} ms: ours {ours_faster_by:.1}x faster")
            }
            PeerResult::Measured {
                peer,
                version,
                ms,
                ours_faster_by,
            } => format!(
                "{peer} {version} {ms:.3} ms: ours {:.1}x slower",
                1.0 / ours_faster_by
            ),
            PeerResult::Unavailable { peer, why } => format!("{peer} unavailable ({why})"),
        };
        emit(&format!(
            "  {name:<28} ours {:>9.3} ms{floor}; {peer}",
            row.ours_ms
        ));
        if let Some(p) = &row.paired {
            emit(&format!("  {:<28} {}", "", paired_line(p)));
        }
    }
    emit(&format!(
        "  trajectory optimiser        {:.0} rollouts a second (no peer)",
        report.optimise_rollouts_per_s
    ));
    let f = &report.forward_us;
    emit(&format!(
        "  actor forward alone: batch 1 {:.2} µs packed, {:.2} through sgemm; batch 500 {:.0} µs packed, {:.0} through sgemm",
        f.packed_batch_1, f.sgemm_batch_1, f.packed_batch_500, f.sgemm_batch_500
    ));
    match &report.numpy_check {
        Some(c) => emit(&format!(
            "numpy against ours: positions within {:.1e} m, L-AR within {:.1e}, {} collision flags differ ({})",
            c.position,
            c.l_ar,
            c.collided_differ,
            if c.within {
                format!("within {:.0e} m and {:.0e}", c.position_tolerance, c.l_ar_tolerance)
            } else {
                "BEYOND the tolerances".to_string()
            }
        )),
        None => emit("numpy against ours: not checked (numpy unavailable)"),
    }
    if let Some(a) = &report.opencv_agreement {
        emit(&format!(
            "OpenCV against ours: {} of {} objects we took placed within {:.0} mm by it (its thresholds, no white balance)",
            a.within, a.taken_by_ours, a.within_mm
        ));
    }
}

/// A detection pairing in one line.
fn paired_line(p: &detection::PairedRatio) -> String {
    format!(
        "paired, {} passes of {} frames each: OpenCV's median over ours {:.2} (p10 {:.2}, p90 {:.2}); ours faster in {} of {}",
        p.pairs, p.frames_a_pass, p.median, p.p10, p.p90, p.ours_faster_in, p.pairs
    )
}

/// The detector against the OpenCV peer alone (`bench --detect --peers`).
#[derive(Serialize)]
struct DetectPeersReport {
    /// Medians over all passes, ms per frame.
    ours_ms: f64,
    opencv_ms: f64,
    opencv_version: String,
    paired: detection::PairedRatio,
    agreement: detection::Agreement,
}

/// `bench --detect --peers PYTHON`: `DETECT_ONLY_PAIRS` pairs of passes,
/// ours and the OpenCV peer's, and how far they agree.
pub fn run_detection(python: &Path, json: bool) -> Result<()> {
    let version = module_version(python, Peer::Opencv.module())
        .map_err(|why| anyhow::anyhow!("--peers {}: no OpenCV: {why}", python.display()))?;
    let frames = detection::Frames::write()?;
    let mut peer = frames.start_opencv(python)?;
    let mut pairs = detection::Pairs::default();
    frames.time_pairs(&mut peer, DETECT_ONLY_PAIRS, &mut pairs)?;
    let report = DetectPeersReport {
        ours_ms: median(&pairs.ours),
        opencv_ms: median(&pairs.peer),
        opencv_version: version,
        paired: pairs.ratio(frames.len()),
        agreement: frames.agreement(&peer)?,
    };
    if json {
        emit(&serde_json::to_string(&report)?);
    } else {
        emit(&format!(
            "detection, 640x480 frame, one thread: ours {:.3} ms, OpenCV {} {:.3} ms (medians over all passes)",
            report.ours_ms, report.opencv_version, report.opencv_ms
        ));
        emit(&format!("  {}", paired_line(&report.paired)));
        let a = &report.agreement;
        emit(&format!(
            "  OpenCV against ours: {} of {} objects we took placed within {:.0} mm by it",
            a.within, a.taken_by_ours, a.within_mm
        ));
    }
    Ok(())
}

/// The detector's task: `bench --detect`'s frames, ours and the OpenCV
/// peer's, timed pass by pass in pairs.
mod detection {
    use crate::cli::bench_detect;
    use anyhow::{bail, Context, Result};
    use ibc_dmp::detect::camera::Camera;
    use ibc_dmp::detect::preset::DetectPreset;
    use ibc_dmp::detect::render::{self, Render};
    use ibc_dmp::detect::Detector;
    use ibc_dmp::geom::scene::COLOURS;
    use ibc_dmp::stack::proposal::Object;
    use ibc_dmp::util::excerpt;
    use ibc_dmp::util::stats::{median, quantile};
    use image::RgbImage;
    use serde::de::DeserializeOwned;
    use serde::{Deserialize, Serialize};
    use std::io::{BufRead, BufReader, Write};
    use std::path::{Path, PathBuf};
    use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

    /// The frames, written as PNG files with their job for the peer (the
    /// folder removed when dropped), and our detector, warm.
    pub struct Frames {
        renders: Vec<Render>,
        cameras: Vec<Camera>,
        detector: Detector,
        dir: PathBuf,
    }

    /// The OpenCV script, alive from its first line until dropped: a timed
    /// pass of the frames for each `pass` it is sent.
    pub struct OpencvPeer {
        child: Child,
        stdin: Option<ChildStdin>,
        stdout: BufReader<ChildStdout>,
        stderr: PathBuf,
        python: String,
        frames: usize,
        /// Per frame, the red, orange and blue cubes' and the cup's centres
        /// (m), from its untimed pass.
        found: Vec<Vec<Option<[f64; 2]>>>,
    }

    /// The script's first line.
    #[derive(Deserialize)]
    struct First {
        found: Vec<Vec<Option<[f64; 2]>>>,
    }

    /// The script's line for a pass: each frame's time, ms.
    #[derive(Deserialize)]
    struct Pass {
        times_ms: Vec<f64>,
    }

    /// Passes of ours and of the peer in pairs, a moment apart, which one
    /// first in turn: every frame's time, and each pair's ratio of medians
    /// (the peer's over ours), in which the machine's drift between pairs
    /// cancels.
    #[derive(Default)]
    pub struct Pairs {
        pub ours: Vec<f64>,
        pub peer: Vec<f64>,
        ratios: Vec<f64>,
    }

    /// The pairs' ratios (the peer's pass median over ours).
    #[derive(Serialize, Clone, Copy)]
    pub struct PairedRatio {
        pub pairs: usize,
        pub frames_a_pass: usize,
        pub median: f64,
        pub p10: f64,
        pub p90: f64,
        /// Pairs where ours took less time than the peer.
        pub ours_faster_in: usize,
    }

    impl Pairs {
        pub fn ratio(&self, frames_a_pass: usize) -> PairedRatio {
            let mut sorted = self.ratios.clone();
            sorted.sort_by(f64::total_cmp);
            PairedRatio {
                pairs: sorted.len(),
                frames_a_pass,
                median: quantile(&sorted, 0.5),
                p10: quantile(&sorted, 0.1),
                p90: quantile(&sorted, 0.9),
                ours_faster_in: sorted.iter().filter(|&&r| r > 1.0).count(),
            }
        }
    }

    /// How many of the objects ours took the peer placed within `within_mm` of ours.
    #[derive(Serialize)]
    pub struct Agreement {
        pub taken_by_ours: usize,
        pub within: usize,
        pub within_mm: f64,
    }

    #[derive(Serialize)]
    struct Job<'a> {
        frames: Vec<JobFrame>,
        cubes: &'a ibc_dmp::detect::preset::Cubes,
        cup: &'a ibc_dmp::detect::preset::CupClass,
    }

    #[derive(Serialize)]
    struct JobFrame {
        path: String,
        camera: JobCamera,
    }

    /// The pinhole and its pose, as camera.rs has them.
    #[derive(Serialize)]
    struct JobCamera {
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
        /// base_from_camera's rotation (rows) and translation.
        rotation: [[f64; 3]; 3],
        translation: [f64; 3],
    }

    impl Frames {
        pub fn write() -> Result<Frames> {
            let renders = bench_detect::frames();
            let cameras: Vec<Camera> = renders
                .iter()
                .map(|r| render::gen3().camera(&r.pose))
                .collect();
            let dir =
                std::env::temp_dir().join(format!("ibcdmp-peers-detect-{}", std::process::id()));
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("cannot make {}", dir.display()))?;
            let preset = DetectPreset::default();
            let mut frames = Vec::new();
            for (k, (r, camera)) in renders.iter().zip(&cameras).enumerate() {
                let path = dir.join(format!("frame{k:02}.png"));
                r.image
                    .save(&path)
                    .with_context(|| format!("cannot write {}", path.display()))?;
                let m = camera.base_from_camera.rotation.to_rotation_matrix();
                let i = camera.intrinsics;
                let t = camera.base_from_camera.translation.vector;
                frames.push(JobFrame {
                    path: path.display().to_string(),
                    camera: JobCamera {
                        fx: i.fx,
                        fy: i.fy,
                        cx: i.cx,
                        cy: i.cy,
                        rotation: std::array::from_fn(|row| {
                            std::array::from_fn(|col| m.matrix()[(row, col)])
                        }),
                        translation: [t.x, t.y, t.z],
                    },
                });
            }
            let job = Job {
                frames,
                cubes: &preset.cubes,
                cup: &preset.cup,
            };
            std::fs::write(dir.join("job.json"), serde_json::to_vec(&job)?)
                .with_context(|| format!("cannot write the OpenCV job in {}", dir.display()))?;
            let frames = Frames {
                renders,
                cameras,
                detector: Detector::new(preset),
                dir,
            };
            bench_detect::warm(&frames.detector, &frames.stream())?;
            Ok(frames)
        }

        pub fn len(&self) -> usize {
            self.renders.len()
        }

        fn stream(&self) -> Vec<(&RgbImage, &Camera)> {
            (self.renders.iter().map(|r| &r.image))
                .zip(&self.cameras)
                .collect()
        }

        /// Ours alone: `passes` passes as `bench --detect` times them, ms
        /// per frame.
        pub fn time_ours(&self, passes: usize) -> Result<Vec<f64>> {
            let stream = self.stream();
            let mut times = Vec::new();
            for _ in 0..passes {
                times.extend(self.pass(&stream)?);
            }
            Ok(times)
        }

        fn pass(&self, stream: &[(&RgbImage, &Camera)]) -> Result<Vec<f64>> {
            let times = bench_detect::time_pass(&self.detector, stream)?;
            Ok(times.into_iter().map(|(ms, _)| ms).collect())
        }

        /// `n` more pairs of a pass of ours and one of the peer's, into `pairs`.
        pub fn time_pairs(&self, peer: &mut OpencvPeer, n: usize, pairs: &mut Pairs) -> Result<()> {
            let stream = self.stream();
            for _ in 0..n {
                let (ours, theirs) = if pairs.ratios.len().is_multiple_of(2) {
                    let ours = self.pass(&stream)?;
                    (ours, peer.pass()?)
                } else {
                    let theirs = peer.pass()?;
                    (self.pass(&stream)?, theirs)
                };
                pairs.ratios.push(median(&theirs) / median(&ours));
                pairs.ours.extend(ours);
                pairs.peer.extend(theirs);
            }
            Ok(())
        }

        /// The OpenCV script on the same frames, one thread, started.
        pub fn start_opencv(&self, python: &Path) -> Result<OpencvPeer> {
            let script = self.dir.join("opencv_detect.py");
            std::fs::write(&script, super::OPENCV_SCRIPT)
                .with_context(|| format!("cannot write {}", script.display()))?;
            let stderr = self.dir.join("opencv.stderr");
            let shown = python.display().to_string();
            let mut child = Command::new(python)
                .arg(&script)
                .arg("--input")
                .arg(self.dir.join("job.json"))
                .stdin(Stdio::piped())
                .stdout(Stdio::piped())
                .stderr(
                    std::fs::File::create(&stderr)
                        .with_context(|| format!("cannot make {}", stderr.display()))?,
                )
                .spawn()
                .with_context(|| format!("--peers {shown}: cannot start it"))?;
            let stdin = child.stdin.take();
            let stdout = BufReader::new(child.stdout.take().expect("stdout is piped"));
            let mut peer = OpencvPeer {
                child,
                stdin,
                stdout,
                stderr,
                python: shown,
                frames: self.len(),
                found: Vec::new(),
            };
            let first: First = peer.line("its untimed pass")?;
            peer.check_frames(first.found.len(), "found objects in")?;
            peer.found = first.found;
            Ok(peer)
        }

        /// The peer's centres against the objects ours took.
        pub fn agreement(&self, peer: &OpencvPeer) -> Result<Agreement> {
            const WITHIN_MM: f64 = 20.0;
            let (mut taken, mut within) = (0, 0);
            for ((r, camera), theirs) in self.renders.iter().zip(&self.cameras).zip(&peer.found) {
                let ours = self.detector.detect(&r.image, camera, "bench")?;
                let objects = COLOURS
                    .iter()
                    .map(|&c| Object::Cube(c))
                    .chain([Object::Cup]);
                for (object, theirs) in objects.zip(theirs) {
                    let Some(d) = ours.finding(object).taken() else {
                        continue;
                    };
                    taken += 1;
                    let close = theirs.is_some_and(|p| {
                        (p[0] - d.position[0]).hypot(p[1] - d.position[1]) * 1e3 <= WITHIN_MM
                    });
                    within += close as usize;
                }
            }
            Ok(Agreement {
                taken_by_ours: taken,
                within,
                within_mm: WITHIN_MM,
            })
        }
    }

    impl OpencvPeer {
        /// One timed pass of the frames, ms per frame.
        fn pass(&mut self) -> Result<Vec<f64>> {
            let stdin = self.stdin.as_mut().expect("open until dropped");
            // A script that has ended closes the pipe: `line` says why.
            let _ = stdin.write_all(b"pass\n").and_then(|_| stdin.flush());
            let pass: Pass = self.line("a pass's times")?;
            self.check_frames(pass.times_ms.len(), "timed a pass of")?;
            Ok(pass.times_ms)
        }

        /// That the script gave one entry a frame (`did`: what it did with them).
        fn check_frames(&self, got: usize, did: &str) -> Result<()> {
            if got != self.frames {
                bail!(
                    "--peers {}: the OpenCV script {did} {got} frames, expected {}",
                    self.python,
                    self.frames
                );
            }
            Ok(())
        }

        /// The script's next line, as `T`.
        fn line<T: DeserializeOwned>(&mut self, what: &str) -> Result<T> {
            let mut line = String::new();
            let read = self.stdout.read_line(&mut line);
            if read.as_ref().map_or(true, |&n| n == 0) {
                let status = self.child.wait()?;
                let stderr = std::fs::read_to_string(&self.stderr).unwrap_or_default();
                bail!(
                    "--peers {}: the OpenCV script ended ({status}) before {what}: {}",
                    self.python,
                    excerpt::message(stderr.lines().last().unwrap_or("no message"))
                );
            }
            serde_json::from_str(line.trim()).with_context(|| {
                format!(
                    "--peers {}: expected one JSON line ({what}) from the OpenCV script, got {}",
                    self.python,
                    excerpt::quoted(line.trim())
                )
            })
        }
    }

    impl Drop for OpencvPeer {
        fn drop(&mut self) {
            self.stdin.take();
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }

    impl Drop for Frames {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}
