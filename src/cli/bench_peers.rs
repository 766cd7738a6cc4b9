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
/// Passes over `bench --detect`'s frames a round (after one untimed), by ours
/// and by the OpenCV peer.
const DETECT_REPEATS: usize = 3;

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
    detection: Vec<f64>,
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
        opencv: available(Peer::Opencv),
        detection: detection::Frames::write()?,
        updates,
    };
    let measured = bench.rounds(Trainer::new(&preset, AgentKind::Ibc, 0, &demos)?)?;
    let opencv_agreement = measured
        .opencv
        .first()
        .map(|peer| bench.detection.agreement(peer))
        .transpose()?;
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
    opencv: bool,
    detection: detection::Frames,
    updates: usize,
}

/// All rounds' times, ours and the peers'.
struct Measured {
    ours: Ours,
    numpy: Vec<NumpyReport>,
    pytorch: Vec<PytorchReport>,
    opencv: Vec<detection::OpencvReport>,
}

impl Bench<'_> {
    /// Each round: ours (the sgemm rate, a map and a share of the probes, three
    /// times), the numpy peer, our update, the PyTorch peer, our detector,
    /// the OpenCV peer.
    fn rounds(&self, mut trainer: Trainer) -> Result<Measured> {
        let mut m = Measured {
            ours: Ours::default(),
            numpy: Vec::new(),
            pytorch: Vec::new(),
            opencv: Vec::new(),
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
            m.ours.detection.extend(self.detection.time_ours()?);
            if self.opencv {
                m.opencv.push(self.detection.run_opencv(self.python)?);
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
        (Task::Detection, &m.ours.detection, None),
    ]
    .into_iter()
    .map(|(task, times, rollouts)| {
        let ours_ms = median(times);
        let peer_times = match task {
            Task::Probe => numpy_times(|n| &n.probe_times_ms),
            Task::OutcomeMap => numpy_times(|n| &n.outcome_map_times_ms),
            Task::Update => m.pytorch.iter().map(|p| p.full_update_ms).collect(),
            Task::Detection => m.opencv.iter().flat_map(|o| o.times_ms.clone()).collect(),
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
        Row {
            task,
            ours_ms,
            floor_ms: floor,
            ours_over_floor: floor.map(|f| ours_ms / f),
            peer,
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

/// The detector's task: `bench --detect`'s frames, ours and the OpenCV peer's.
mod detection {
    use super::run_script;
    use super::DETECT_REPEATS;
    use super::OPENCV_SCRIPT;
    use crate::cli::bench_detect;
    use anyhow::{Context, Result};
    use ibc_dmp::detect::camera::Camera;
    use ibc_dmp::detect::preset::DetectPreset;
    use ibc_dmp::detect::render::{self, Render};
    use ibc_dmp::detect::Detector;
    use ibc_dmp::geom::scene::COLOURS;
    use ibc_dmp::stack::proposal::Object;
    use image::RgbImage;
    use serde::{Deserialize, Serialize};
    use std::path::{Path, PathBuf};
    use std::process::Command;

    /// The frames, written as PNG files with their job for the peer (the
    /// folder removed when dropped).
    pub struct Frames {
        renders: Vec<Render>,
        cameras: Vec<Camera>,
        detector: Detector,
        dir: PathBuf,
    }

    /// What the OpenCV script prints.
    #[derive(Deserialize)]
    pub struct OpencvReport {
        pub times_ms: Vec<f64>,
        /// Per frame, the red, orange and blue cubes' and the cup's centres (m).
        found: Vec<Vec<Option<[f64; 2]>>>,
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
            Ok(Frames {
                renders,
                cameras,
                detector: Detector::new(preset),
                dir,
            })
        }

        /// Ours on the frames as `bench --detect` times them (a pass untimed,
        /// then `DETECT_REPEATS` passes, no frame following itself), as the
        /// peer is timed: ms per frame.
        pub fn time_ours(&self) -> Result<Vec<f64>> {
            let stream: Vec<(&RgbImage, &Camera)> = self
                .renders
                .iter()
                .map(|r| &r.image)
                .zip(&self.cameras)
                .collect();
            let times = bench_detect::time_stream(&self.detector, &stream, DETECT_REPEATS)?;
            Ok(times.into_iter().map(|(ms, _)| ms).collect())
        }

        /// The OpenCV script on the same frames, one thread.
        pub fn run_opencv(&self, python: &Path) -> Result<OpencvReport> {
            let mut command = Command::new(python);
            command
                .arg("-")
                .arg("--input")
                .arg(self.dir.join("job.json"))
                .args(["--repeats", &DETECT_REPEATS.to_string()]);
            run_script(command, OPENCV_SCRIPT, "--peers", python, "OpenCV")
        }

        /// The peer's centres against the objects ours took.
        pub fn agreement(&self, peer: &OpencvReport) -> Result<Agreement> {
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

    impl Drop for Frames {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}
