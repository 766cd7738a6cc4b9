//! Synthetic hand trajectories that follow the recording protocol of section IV-A.
//!
//! The real recordings cannot be downloaded here, so this generator stands in for
//! them; every set it makes is marked synthetic. Per trial: the hand starts at the
//! corner origin (with jitter), the goal marker is random in the 0.6 m x 0.5 m
//! motion region and not too close, the obstacle (70 mm top) sits near the midway
//! point and neither beside the goal nor near the start. The wrist arcs around the
//! obstacle on a chosen side with clearance and a mild lift, with a bell-shaped
//! speed profile; subjects differ in speed, clearance, curvature, lift, profile
//! and hesitation. The tracker samples at 100 Hz with about 1 mm of noise.
//! The parameters are calibrated so that Table I's before-row is matched (tested).

use super::format::{Trial, TrialSet};
use crate::rl::config::Preset;
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Exp, LogNormal, Normal};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Every knob of the generator, with the calibrated defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SynthConfig {
    /// Tracker sampling interval (s): 100 Hz.
    pub sample_dt: f64,
    /// Nominal hand start (m): the corner origin at wrist height.
    pub start: [f64; 3],
    /// Std of the start's jitter per axis (m).
    pub start_jitter: [f64; 3],
    /// Motion region (m): x in [0, width], y in [0, depth] from the start corner.
    pub region: [f64; 2],
    /// Goal markers are placed at least this far inside the region (m).
    pub region_margin: f64,
    /// Height range of the goal marker (m), at wrist height.
    pub goal_z: [f64; 2],
    /// Goals closer than this to the start are rejected (m): "not too close".
    pub min_goal_distance: f64,
    /// Cylinder radius (m) the hand keeps clear of (the preset's r_b).
    pub obstacle_radius: f64,
    /// Height of the obstacle's top tracker (m): 66 mm bottle + tracker.
    pub obstacle_top: f64,
    /// Obstacle position along the start-goal line, as a fraction.
    pub obstacle_along: [f64; 2],
    /// Std of its sideways offset from the line (m).
    pub obstacle_lateral: f64,
    /// The obstacle's centre is at least this far from the start and the goal (m).
    pub obstacle_min_distance: f64,
    /// Std of the wrist's final position about the goal marker, per axis (m).
    pub wrist_offset: [f64; 3],
    /// Mean and std of how far the wrist stops short of the marker along the reach
    /// (m): the tracker sits on the wrist, the hand reaches on past it.
    pub wrist_short: [f64; 2],
    /// Tracker noise std per axis (m) and its correlation time (s).
    pub noise: f64,
    pub noise_time: f64,
    /// Simulated subjects (sessions); trials are split into equal blocks.
    pub subjects: usize,
    /// Average speed of the motion phase for a 0.45 m path (m/s)...
    pub speed: f64,
    /// ...scaling as (L / 0.45)^speed_exponent (longer reaches are faster).
    pub speed_exponent: f64,
    /// Log-normal spread of the speed between subjects and between trials.
    pub subject_speed_spread: f64,
    pub trial_speed_spread: f64,
    /// Range of the subjects' preferred clearance from the obstacle's surface (m).
    pub clearance: [f64; 2],
    /// Range of the subjects' natural sideways bulge, as a fraction of the reach.
    pub curvature: [f64; 2],
    /// Range of the subjects' lift of the wrist mid-way (m).
    pub lift: [f64; 2],
    /// Range of the speed profile's exponent a in s^a (1-s)^b (2 = minimum jerk).
    pub profile_shape: [f64; 2],
    /// Std of ln(b / a): the profile's asymmetry.
    pub profile_asymmetry: f64,
    /// Mean rest (s) recorded before and after the motion.
    pub rest: f64,
    /// Probability and mean (s) of a long hesitation before the motion.
    pub hesitation_probability: f64,
    pub hesitation: f64,
    /// Probability and mean extra sideways excursion of a wide swing, as a
    /// fraction of the reach...
    pub detour_probability: f64,
    pub detour: f64,
    /// ...and its largest value (fraction of the reach).
    pub detour_max: f64,
    /// Probability that the hand first heads for the previous trial's goal and
    /// corrects mid-way (a habitual reach), when that goal is at least 0.2 m away.
    pub correction_probability: f64,
}

impl Default for SynthConfig {
    fn default() -> SynthConfig {
        SynthConfig {
            sample_dt: 0.01,
            start: [0.0, 0.0, 0.05],
            start_jitter: [0.004, 0.004, 0.003],
            region: [0.6, 0.5],
            region_margin: 0.02,
            goal_z: [0.05, 0.10],
            min_goal_distance: 0.12,
            obstacle_radius: 0.035,
            obstacle_top: 0.07,
            obstacle_along: [0.4, 0.6],
            obstacle_lateral: 0.05,
            obstacle_min_distance: 0.06,
            wrist_offset: [0.008, 0.008, 0.005],
            wrist_short: [0.06, 0.01],
            noise: 0.001,
            noise_time: 0.2,
            subjects: 8,
            speed: 0.6175,
            speed_exponent: 0.1,
            subject_speed_spread: 0.05,
            trial_speed_spread: 0.214,
            clearance: [0.01, 0.03],
            curvature: [0.03, 0.08],
            lift: [0.0, 0.03],
            profile_shape: [1.577, 1.864],
            profile_asymmetry: 0.4,
            rest: 0.015,
            hesitation_probability: 0.15,
            hesitation: 0.134,
            detour_probability: 0.2,
            detour: 0.415,
            detour_max: 0.68,
            correction_probability: 0.03,
        }
    }
}

impl SynthConfig {
    /// The defaults with the sampling interval, start, obstacle radius and
    /// nothing else taken from a preset.
    pub fn from_preset(preset: &Preset) -> SynthConfig {
        SynthConfig {
            sample_dt: preset.demo.record_dt,
            start: preset.task.start,
            obstacle_radius: preset.task.obstacle_radius,
            ..SynthConfig::default()
        }
    }
}

/// How one simulated subject moves.
struct Style {
    speed: f64,
    clearance: f64,
    curvature: f64,
    lift: f64,
    shape: f64,
    asymmetry: f64,
    side_bias: f64,
    rest: f64,
}

impl Style {
    fn draw(cfg: &SynthConfig, rng: &mut ChaCha8Rng) -> Style {
        let mut u = |r: [f64; 2]| r[0] + (r[1] - r[0]) * rng.gen::<f64>();
        let (clearance, curvature, lift, shape) = (
            u(cfg.clearance),
            u(cfg.curvature),
            u(cfg.lift),
            u(cfg.profile_shape),
        );
        Style {
            speed: lognormal(rng, cfg.subject_speed_spread),
            clearance,
            curvature,
            lift,
            shape,
            asymmetry: gauss(rng, 0.05, 0.08),
            side_bias: gauss(rng, 0.0, 0.7),
            rest: lognormal(rng, 0.4),
        }
    }
}

fn gauss(rng: &mut ChaCha8Rng, mean: f64, std: f64) -> f64 {
    Normal::new(mean, std.max(0.0)).map_or(mean, |d| d.sample(rng))
}

fn lognormal(rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
    LogNormal::new(0.0, sigma.max(0.0)).map_or(1.0, |d| d.sample(rng))
}

fn exponential(rng: &mut ChaCha8Rng, mean: f64) -> f64 {
    if mean > 0.0 {
        Exp::new(1.0 / mean).map_or(0.0, |d| d.sample(rng))
    } else {
        0.0
    }
}

/// `n` synthetic trials, reproducible from `seed`, ids 1..=n.
pub fn synthesise(cfg: &SynthConfig, n: usize, seed: u64) -> TrialSet {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let subjects = cfg.subjects.max(1);
    let styles: Vec<Style> = (0..subjects).map(|_| Style::draw(cfg, &mut rng)).collect();
    let mut trials: Vec<Trial> = Vec::with_capacity(n);
    for i in 0..n {
        let style = &styles[(i * subjects / n.max(1)).min(subjects - 1)];
        // Separate streams, so the tracker noise does not change the motion.
        let mut motion = ChaCha8Rng::seed_from_u64(rng.gen());
        let mut tracker = ChaCha8Rng::seed_from_u64(rng.gen());
        let previous = trials.last().map(|t| t.goal);
        let id = i as u32 + 1;
        trials.push(one_trial(
            cfg,
            style,
            &mut motion,
            &mut tracker,
            id,
            previous,
        ));
    }
    TrialSet {
        source: format!("synthetic set (seed {seed}, {n} trials)"),
        synthetic: true,
        comments: vec![
            format!(
                "synthetic: generated by `ibcdmp demos synth --trials {n} --seed {seed}`; NOT human recordings"
            ),
            "follows the recording protocol of paper section IV-A; format in data/README.md".into(),
            "units: m and s; frame: origin at the motion region's corner, x right, y away from the subject, z up"
                .into(),
        ],
        trials,
        skipped: Vec::new(),
    }
}

/// Rounds to 10 micrometres, so a written and re-read set is the same set.
fn round5(v: f64) -> f64 {
    (v * 1e5).round() / 1e5
}

/// Segments of a trial's path (it has `M + 1` points).
const M: usize = 400;

fn one_trial(
    cfg: &SynthConfig,
    style: &Style,
    rng: &mut ChaCha8Rng,
    tracker: &mut ChaCha8Rng,
    id: u32,
    previous_goal: Option<[f64; 3]>,
) -> Trial {
    let Layout {
        start,
        goal,
        obstacle,
        end,
    } = layout(cfg, rng, tracker);
    let points = hand_path(cfg, style, rng, start, end, obstacle, previous_goal);
    let mut arc = vec![0.0; M + 1];
    for j in 1..=M {
        arc[j] = arc[j - 1] + super::format::distance(&points[j], &points[j - 1]);
    }
    let length = arc[M].max(1e-6);
    let timing = timing(cfg, style, rng, length);
    let (t, x) = track(cfg, tracker, &timing, &points, &arc, length);
    Trial {
        id,
        goal: goal.map(round5),
        obstacle: obstacle.map(round5),
        t,
        x,
    }
}

/// Where a trial's hand starts, its goal marker, the obstacle's top as the
/// tracker sees it, and where the wrist stops short of the goal.
struct Layout {
    start: [f64; 3],
    goal: [f64; 3],
    obstacle: [f64; 3],
    end: [f64; 3],
}

fn layout(cfg: &SynthConfig, rng: &mut ChaCha8Rng, tracker: &mut ChaCha8Rng) -> Layout {
    let start: [f64; 3] = std::array::from_fn(|k| gauss(rng, cfg.start[k], cfg.start_jitter[k]));
    let (goal, obstacle_xy) = place_goal_and_obstacle(cfg, rng, &start);
    let goal_z = cfg.goal_z[0] + (cfg.goal_z[1] - cfg.goal_z[0]) * rng.gen::<f64>();
    let goal = [goal[0], goal[1], goal_z];
    let obstacle = [
        obstacle_xy[0] + gauss(tracker, 0.0, cfg.noise),
        obstacle_xy[1] + gauss(tracker, 0.0, cfg.noise),
        cfg.obstacle_top + gauss(tracker, 0.0, cfg.noise),
    ];
    let short = gauss(rng, cfg.wrist_short[0], cfg.wrist_short[1]).max(0.0);
    let reach_xy = ((goal[0] - start[0]).powi(2) + (goal[1] - start[1]).powi(2))
        .sqrt()
        .max(1e-6);
    let back = [
        short * (goal[0] - start[0]) / reach_xy,
        short * (goal[1] - start[1]) / reach_xy,
        0.0,
    ];
    let mut end: [f64; 3] =
        std::array::from_fn(|k| gauss(rng, goal[k] - back[k], cfg.wrist_offset[k]));
    // The wrist stops clear of the bottle, not against it.
    let (ex, ey) = (end[0] - obstacle[0], end[1] - obstacle[1]);
    let gap = (ex * ex + ey * ey).sqrt();
    let keep = cfg.obstacle_radius + 0.015;
    if gap < keep {
        let (ux, uy) = if gap > 1e-9 {
            (ex / gap, ey / gap)
        } else {
            (1.0, 0.0)
        };
        end[0] = obstacle[0] + keep * ux;
        end[1] = obstacle[1] + keep * uy;
    }
    Layout {
        start,
        goal,
        obstacle,
        end,
    }
}

/// The hand's path from `start` to `end`, `M + 1` points: a sideways arc
/// around the obstacle, in the frame of the hand's chord.
fn hand_path(
    cfg: &SynthConfig,
    style: &Style,
    rng: &mut ChaCha8Rng,
    start: [f64; 3],
    end: [f64; 3],
    obstacle: [f64; 3],
    previous_goal: Option<[f64; 3]>,
) -> Vec<[f64; 3]> {
    let chord = [end[0] - start[0], end[1] - start[1]];
    let reach = (chord[0].powi(2) + chord[1].powi(2)).sqrt().max(1e-6);
    let dir = [chord[0] / reach, chord[1] / reach];
    let left = [-dir[1], dir[0]];
    let rel = [obstacle[0] - start[0], obstacle[1] - start[1]];
    let along = ((rel[0] * dir[0] + rel[1] * dir[1]) / reach).clamp(0.2, 0.8);
    let offset = rel[0] * left[0] + rel[1] * left[1];
    // People mostly take the short way round, some have a favourite side.
    let p_left = 1.0 / (1.0 + (offset / 0.012 - style.side_bias).exp());
    let side = if rng.gen::<f64>() < p_left { 1.0 } else { -1.0 };
    let clearance = (style.clearance * lognormal(rng, 0.25)).max(0.015);
    let natural = style.curvature * (0.6 + 0.8 * rng.gen::<f64>()) * reach;
    let extra = if rng.gen::<f64>() < cfg.detour_probability {
        reach * exponential(rng, cfg.detour).min(cfg.detour_max)
    } else {
        0.0
    };
    let habit = habit(cfg, rng, previous_goal, start, end);
    let peakiness = 0.8 + 0.8 * rng.gen::<f64>();
    let lift = style.lift * (0.5 + rng.gen::<f64>());
    let warp = 0.5f64.ln() / along.ln();
    let horizontal =
        |p: &[f64; 3]| ((p[0] - obstacle[0]).powi(2) + (p[1] - obstacle[1]).powi(2)).sqrt();
    // The ends are fixed: ask only for a clearance that bulging can give.
    let wanted =
        (cfg.obstacle_radius + 0.8 * clearance).min(0.9 * horizontal(&start).min(horizontal(&end)));
    let arc_on = |side: f64, habit: [f64; 2]| -> (Vec<[f64; 3]>, bool) {
        let mut bulge = (cfg.obstacle_radius + clearance + side * offset).max(natural) + extra;
        let curve = |u: f64, bulge: f64| -> [f64; 3] {
            let w = u.powf(warp);
            let sideways = side * bulge * (PI * w).sin().max(0.0).powf(peakiness);
            let smooth = u * u * (3.0 - 2.0 * u);
            // 4u(1-u): through the displaced midpoint at u = 1/2 (a quadratic Bezier).
            let turn = 4.0 * u * (1.0 - u);
            [
                start[0] + u * chord[0] + sideways * left[0] + turn * habit[0],
                start[1] + u * chord[1] + sideways * left[1] + turn * habit[1],
                start[2] + smooth * (end[2] - start[2]) + lift * (PI * u).sin().powi(2),
            ]
        };
        let mut points = Vec::new();
        for _ in 0..8 {
            points = (0..=M).map(|j| curve(j as f64 / M as f64, bulge)).collect();
            let closest = points.iter().map(horizontal).fold(f64::INFINITY, f64::min);
            if closest >= wanted {
                return (points, true);
            }
            bulge *= 1.1;
        }
        (points, false)
    };
    let mut candidates = vec![(side, habit), (-side, habit)];
    if habit != [0.0, 0.0] {
        candidates.extend([(side, [0.0, 0.0]), (-side, [0.0, 0.0])]);
    }
    least_bad(candidates, arc_on)
}

/// A habitual reach: towards the previous goal first, then on to this one; the
/// path's midpoint moves by the returned (x, y) (zero for an ordinary reach).
fn habit(
    cfg: &SynthConfig,
    rng: &mut ChaCha8Rng,
    previous_goal: Option<[f64; 3]>,
    start: [f64; 3],
    end: [f64; 3],
) -> [f64; 2] {
    let (corrects, how_far) = (
        rng.gen::<f64>() < cfg.correction_probability,
        rng.gen::<f64>(),
    );
    match previous_goal {
        Some(p)
            if corrects && ((p[0] - end[0]).powi(2) + (p[1] - end[1]).powi(2)).sqrt() >= 0.2 =>
        {
            let f = 0.6 + 0.4 * how_far;
            let mid = [(start[0] + end[0]) / 2.0, (start[1] + end[1]) / 2.0];
            [f * (p[0] - mid[0]), f * (p[1] - mid[1])]
        }
        _ => [0.0, 0.0],
    }
}

/// The first of the (side, habit) `candidates` whose arc is clear, or else the
/// least bad one. Nobody swings over the desk edge into their own body, or far
/// behind the start (more than 3 cm out of the region), and nobody walks the
/// hand through the bottle: the other side is taken, then the habitual detour
/// dropped.
fn least_bad(
    candidates: Vec<(f64, [f64; 2])>,
    arc_on: impl Fn(f64, [f64; 2]) -> (Vec<[f64; 3]>, bool),
) -> Vec<[f64; 3]> {
    let outside = |points: &[[f64; 3]]| {
        points
            .iter()
            .map(|p| (-p[0]).max(-p[1]))
            .fold(f64::NEG_INFINITY, f64::max)
            - 0.03
    };
    let mut points = Vec::new();
    let mut best = f64::INFINITY;
    for (s, h) in candidates {
        let (p, clear) = arc_on(s, h);
        let badness = outside(&p).max(0.0) + if clear { 0.0 } else { 1.0 };
        if badness < best {
            best = badness;
            points = p;
        }
        if badness == 0.0 {
            break;
        }
    }
    points
}

/// When the hand moves: a rest `pre`, the `motion` along the path with a
/// bell-shaped speed s^a (1-s)^b, a rest `post` (s).
struct Timing {
    profile: Profile,
    pre: f64,
    motion: f64,
    post: f64,
}

fn timing(cfg: &SynthConfig, style: &Style, rng: &mut ChaCha8Rng, length: f64) -> Timing {
    let speed = cfg.speed
        * style.speed
        * (length / 0.45).powf(cfg.speed_exponent)
        * lognormal(rng, cfg.trial_speed_spread);
    let motion = length / speed.max(1e-3);
    let a = style.shape * lognormal(rng, 0.1);
    let b = a * gauss(rng, style.asymmetry, cfg.profile_asymmetry).exp();
    let profile = Profile::new(a, b);
    let mut pre = exponential(rng, cfg.rest * style.rest);
    let post = exponential(rng, cfg.rest * style.rest);
    if rng.gen::<f64>() < cfg.hesitation_probability {
        pre += exponential(rng, cfg.hesitation);
    }
    Timing {
        profile,
        pre,
        motion,
        post,
    }
}

/// The tracker's samples of the hand moving along `points` (cumulative arc
/// length `arc`, total `length`) as `timing` says: times and positions.
fn track(
    cfg: &SynthConfig,
    tracker: &mut ChaCha8Rng,
    timing: &Timing,
    points: &[[f64; 3]],
    arc: &[f64],
    length: f64,
) -> (Vec<f64>, Vec<[f64; 3]>) {
    let (pre, motion, post) = (timing.pre, timing.motion, timing.post);
    let dt = cfg.sample_dt.clamp(1e-4, 1.0);
    // A whole number of samples per second gives exact decimal times (i / 100).
    let rate = (1.0 / dt).round();
    let exact_rate = ((1.0 / dt) - rate).abs() < 1e-9;
    let samples = (((pre + motion + post) / dt).ceil() as usize + 1).min(1_000_000);

    // Tracker noise: Gaussian, 1 mm std, correlated over `noise_time` (jitter, not white).
    let rho = (-dt / cfg.noise_time.max(1e-9)).exp();
    let innovation = cfg.noise * (1.0 - rho * rho).sqrt();
    let mut noise: [f64; 3] = std::array::from_fn(|_| gauss(tracker, 0.0, cfg.noise));
    let mut t = Vec::with_capacity(samples);
    let mut x = Vec::with_capacity(samples);
    let mut j = 1;
    for i in 0..samples {
        let time = i as f64 * dt;
        let phase = ((time - pre) / motion).clamp(0.0, 1.0);
        let s = length * timing.profile.cdf(phase);
        while j < M && arc[j] < s {
            j += 1;
        }
        let w = if arc[j] > arc[j - 1] {
            ((s - arc[j - 1]) / (arc[j] - arc[j - 1])).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let p: [f64; 3] =
            std::array::from_fn(|k| points[j - 1][k] + w * (points[j][k] - points[j - 1][k]));
        if i > 0 {
            for n in noise.iter_mut() {
                *n = rho * *n + gauss(tracker, 0.0, innovation);
            }
        }
        t.push(if exact_rate {
            i as f64 / rate
        } else {
            i as f64 * dt
        });
        x.push(std::array::from_fn(|k| round5(p[k] + noise[k])));
    }
    (t, x)
}

/// Goal marker (x, y) and obstacle centre (x, y) per the protocol, by rejection.
fn place_goal_and_obstacle(
    cfg: &SynthConfig,
    rng: &mut ChaCha8Rng,
    start: &[f64; 3],
) -> ([f64; 2], [f64; 2]) {
    let m = cfg.region_margin;
    let mut fallback = ([cfg.region[0] / 2.0, cfg.region[1] / 2.0], [0.0, 0.0]);
    fallback.1 = [
        (start[0] + fallback.0[0]) / 2.0,
        (start[1] + fallback.0[1]) / 2.0,
    ];
    for _ in 0..10_000 {
        let goal = [
            m + (cfg.region[0] - 2.0 * m) * rng.gen::<f64>(),
            m + (cfg.region[1] - 2.0 * m) * rng.gen::<f64>(),
        ];
        let chord = [goal[0] - start[0], goal[1] - start[1]];
        let reach = (chord[0].powi(2) + chord[1].powi(2)).sqrt();
        if reach < cfg.min_goal_distance {
            continue;
        }
        let along = cfg.obstacle_along[0]
            + (cfg.obstacle_along[1] - cfg.obstacle_along[0]) * rng.gen::<f64>();
        let lateral = gauss(rng, 0.0, cfg.obstacle_lateral)
            .clamp(-2.0 * cfg.obstacle_lateral, 2.0 * cfg.obstacle_lateral);
        let (dx, dy) = (chord[0] / reach, chord[1] / reach);
        let obstacle = [
            start[0] + along * chord[0] - lateral * dy,
            start[1] + along * chord[1] + lateral * dx,
        ];
        let from_start =
            ((obstacle[0] - start[0]).powi(2) + (obstacle[1] - start[1]).powi(2)).sqrt();
        // Measured from where the wrist stops, short of the marker.
        let stop = reach - cfg.wrist_short[0];
        let wrist = [start[0] + dx * stop, start[1] + dy * stop];
        let from_goal =
            ((obstacle[0] - wrist[0]).powi(2) + (obstacle[1] - wrist[1]).powi(2)).sqrt();
        let on_desk = (0.0..=cfg.region[0]).contains(&obstacle[0])
            && (0.0..=cfg.region[1]).contains(&obstacle[1]);
        if on_desk
            && from_start >= cfg.obstacle_min_distance
            && from_goal >= cfg.obstacle_min_distance
        {
            return (goal, obstacle);
        }
    }
    fallback
}

/// The normalised bell s^a (1-s)^b and its cumulative, tabulated.
struct Profile {
    cdf: Vec<f64>,
}

impl Profile {
    const GRID: usize = 1000;

    fn new(a: f64, b: f64) -> Profile {
        let (a, b) = (a.clamp(0.3, 20.0), b.clamp(0.3, 20.0));
        let g = Profile::GRID;
        let v = |s: f64| s.powf(a) * (1.0 - s).powf(b);
        let mut cdf = vec![0.0; g + 1];
        for i in 1..=g {
            let (s0, s1) = ((i - 1) as f64 / g as f64, i as f64 / g as f64);
            cdf[i] = cdf[i - 1] + 0.5 * (v(s0) + v(s1)) / g as f64;
        }
        let total = cdf[g].max(f64::MIN_POSITIVE);
        cdf.iter_mut().for_each(|c| *c /= total);
        Profile { cdf }
    }

    fn cdf(&self, phase: f64) -> f64 {
        let g = Profile::GRID as f64;
        let p = phase.clamp(0.0, 1.0) * g;
        let i = (p.floor() as usize).min(Profile::GRID - 1);
        let w = p - i as f64;
        self.cdf[i] + w * (self.cdf[i + 1] - self.cdf[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::demo::format::{distance, format_trials, parse_trials};
    use crate::rl::demo::normalise::table_one;

    #[test]
    fn synthetic_trials_follow_the_protocol() {
        let cfg = SynthConfig::default();
        let set = synthesise(&cfg, 120, 3);
        assert!(set.synthetic);
        assert_eq!(set.trials.len(), 120);
        for trial in &set.trials {
            trial.validate().unwrap();
            let start = trial.start();
            assert!(distance(&start, &cfg.start) < 0.03, "{start:?}");
            let g = trial.goal;
            assert!(
                (0.0..=0.6).contains(&g[0]) && (0.0..=0.5).contains(&g[1]),
                "{g:?}"
            );
            let reach = ((g[0] - start[0]).powi(2) + (g[1] - start[1]).powi(2)).sqrt();
            assert!(reach >= cfg.min_goal_distance - 1e-9, "{reach}");
            let b = trial.obstacle;
            assert!((b[2] - 0.07).abs() < 0.005);
            let from = |p: &[f64; 3]| ((b[0] - p[0]).powi(2) + (b[1] - p[1]).powi(2)).sqrt();
            assert!(
                from(&start) >= 0.055 && from(&g) >= 0.055,
                "trial {}",
                trial.id
            );
            // The wrist keeps clear of the cylinder.
            let closest = trial.x.iter().map(from).fold(f64::INFINITY, f64::min);
            assert!(
                closest > cfg.obstacle_radius,
                "trial {}: {closest}",
                trial.id
            );
            // ...and ends near, but not on, the goal marker (the tracker is on the wrist).
            let short = distance(trial.x.last().unwrap(), &g);
            assert!((0.005..0.1).contains(&short), "trial {}: {short}", trial.id);
            // 100 Hz.
            assert!(trial
                .t
                .windows(2)
                .all(|w| ((w[1] - w[0]) - 0.01).abs() < 1e-9));
        }
        // Both sides of the obstacle are used.
        let left = set
            .trials
            .iter()
            .filter(|t| {
                let (s, g, b) = (t.start(), t.goal, t.obstacle);
                let mid = t.x[t.x.len() / 2];
                let cross =
                    |p: [f64; 3]| (g[0] - s[0]) * (p[1] - s[1]) - (g[1] - s[1]) * (p[0] - s[0]);
                cross(mid) > cross(b)
            })
            .count();
        assert!((20..100).contains(&left), "{left} of 120 pass on the left");
    }

    #[test]
    fn synthesis_is_reproducible_and_round_trips_through_the_format() {
        let cfg = SynthConfig::default();
        let a = synthesise(&cfg, 20, 11);
        assert_eq!(a, synthesise(&cfg, 20, 11));
        assert_ne!(a.trials, synthesise(&cfg, 20, 12).trials);
        let (traj, table) = format_trials(&a);
        let back = parse_trials(&traj, &a.source, &table, "t").unwrap();
        assert_eq!(back.trials, a.trials);
        assert!(back.synthetic);
    }

    #[test]
    fn shipped_set_matches_table_one_before_normalisation_within_ten_percent() {
        let set = crate::rl::demo::shipped_trials().unwrap();
        assert!(set.synthetic);
        assert_eq!(set.trials.len(), crate::rl::demo::SHIPPED_TRIALS);
        assert!(set.skipped.is_empty(), "{:?}", set.skipped);
        for trial in &set.trials {
            let b = trial.obstacle;
            let closest = trial
                .x
                .iter()
                .map(|p| ((b[0] - p[0]).powi(2) + (b[1] - p[1]).powi(2)).sqrt())
                .fold(f64::INFINITY, f64::min);
            assert!(
                closest > 0.035,
                "trial {} passes {closest} m from the axis",
                trial.id
            );
        }
        let ours = table_one(&set, 0.2).unwrap();
        let paper = crate::rl::demo::normalise::TableOne::paper();
        let close = |name: &str, got: f64, want: f64| {
            assert!(
                (got - want).abs() <= 0.1 * want,
                "{name}: {got:.4} vs the paper's {want:.4}"
            );
        };
        for (name, got, want) in [
            ("length", ours.before.length, paper.before.length),
            ("max speed", ours.before.max_speed, paper.before.max_speed),
            ("avg speed", ours.before.avg_speed, paper.before.avg_speed),
            (
                "max speed after",
                ours.after.max_speed,
                paper.after.max_speed,
            ),
        ] {
            close(&format!("{name} mean"), got.mean, want.mean);
            close(&format!("{name} std"), got.std, want.std);
        }
        assert!((ours.after.avg_speed.mean - 0.2).abs() < 1e-12);
        assert!(ours.after.avg_speed.std < 1e-12);
    }

    #[test]
    fn shipped_set_is_what_synth_writes() {
        let preset = Preset::shipped("paper").unwrap();
        let cfg = SynthConfig::from_preset(&preset);
        let set = synthesise(
            &cfg,
            crate::rl::demo::SHIPPED_TRIALS,
            crate::rl::demo::SHIPPED_SEED,
        );
        let (traj, table) = format_trials(&set);
        assert!(
            traj == crate::rl::demo::SHIPPED_TRAJECTORIES,
            "regenerate data/demos/synthetic-544.csv"
        );
        assert!(
            table == crate::rl::demo::SHIPPED_TABLE,
            "regenerate data/demos/synthetic-544.trials.csv"
        );
    }

    /// Prints Table I for the configuration in IBC_SYNTH (JSON): the calibration loop.
    #[test]
    #[ignore]
    fn calibrate() {
        let cfg: SynthConfig = std::env::var("IBC_SYNTH")
            .ok()
            .map(|s| serde_json::from_str(&s).unwrap())
            .unwrap_or_default();
        let seed = std::env::var("IBC_SEED")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(7);
        let set = synthesise(&cfg, 544, seed);
        let t = table_one(&set, 0.2).unwrap();
        let p = crate::rl::demo::normalise::TableOne::paper();
        let chords: Vec<f64> = set
            .trials
            .iter()
            .map(|t| distance(&t.start(), t.x.last().unwrap()))
            .collect();
        let ratio: f64 = set
            .trials
            .iter()
            .zip(&chords)
            .map(|(t, c)| crate::rl::demo::format::path_length(&t.x) / c)
            .sum::<f64>()
            / chords.len() as f64;
        let mut longest: Vec<(f64, u32, f64)> = set
            .trials
            .iter()
            .zip(&chords)
            .map(|(t, c)| (crate::rl::demo::format::path_length(&t.x), t.id, *c))
            .collect();
        longest.sort_by(|a, b| b.0.total_cmp(&a.0));
        println!("longest (L, id, chord): {:?}", &longest[..3]);
        println!(
            "chord mean {:.4} std {:.4}; detour ratio {ratio:.4}",
            chords.iter().sum::<f64>() / chords.len() as f64,
            crate::rl::demo::normalise::Summary::of(&chords).std
        );
        for (name, a, b) in [
            ("L", t.before.length, p.before.length),
            ("Vmax", t.before.max_speed, p.before.max_speed),
            ("Vavg", t.before.avg_speed, p.before.avg_speed),
            ("Vmax'", t.after.max_speed, p.after.max_speed),
        ] {
            println!(
                "{name:6} mean {:.4} ({:+5.1}%)  std {:.4} ({:+5.1}%)  range {:.4} ({:+5.1}%)",
                a.mean,
                100.0 * (a.mean / b.mean - 1.0),
                a.std,
                100.0 * (a.std / b.std - 1.0),
                a.range,
                100.0 * (a.range / b.range - 1.0)
            );
        }
    }
}
