//! Section IV-B: normalisation of the hand trajectories to a uniform average speed,
//! and the kinematic statistics of Table I.
//!
//! The normalised trajectory keeps every sample and scales time so that the
//! average speed L / duration becomes V* (the paper's new interval
//! Delta tau' = L / (V* T)); velocities are backward finite differences.

use super::format::{distance, path_length, Trial, TrialSet};
use super::DemoError;
use serde::{Deserialize, Serialize};

/// Length, maximal and average speed of one trajectory (the rows of Table I).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PathStats {
    /// L = sum ||x_i - x_{i-1}|| (m).
    pub length: f64,
    /// V^ = max ||(x_i - x_{i-1}) / (t_i - t_{i-1})|| (m/s).
    pub max_speed: f64,
    /// V- = L / (t_last - t_first) (m/s).
    pub avg_speed: f64,
}

/// The statistics of samples `x` at times `t`. Degenerate input (fewer than two
/// samples, no time elapsed) gives zeros rather than NaN.
pub fn path_stats(t: &[f64], x: &[[f64; 3]]) -> PathStats {
    let n = t.len().min(x.len());
    let length = path_length(&x[..n]);
    let duration = if n >= 2 { t[n - 1] - t[0] } else { 0.0 };
    let max_speed = (1..n)
        .map(|i| {
            let dt = t[i] - t[i - 1];
            if dt > 0.0 {
                distance(&x[i], &x[i - 1]) / dt
            } else {
                0.0
            }
        })
        .fold(0.0, f64::max);
    PathStats {
        length,
        max_speed,
        avg_speed: if duration > 0.0 {
            length / duration
        } else {
            0.0
        },
    }
}

/// A hand trajectory after normalisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalised {
    /// Sample times from 0, scaled so the average speed is V*.
    pub t: Vec<f64>,
    /// The original samples.
    pub x: Vec<[f64; 3]>,
    /// v_i = (x_i - x_{i-1}) / (t_i - t_{i-1}) for i >= 1; v_0 = v_1, the velocity
    /// of the first segment (the reference is the piecewise-linear path).
    pub v: Vec<[f64; 3]>,
    /// The time scale applied: t' = (t - t_0) * scale.
    pub scale: f64,
}

impl Normalised {
    pub fn duration(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }

    pub fn stats(&self) -> PathStats {
        path_stats(&self.t, &self.x)
    }
}

/// Normalises a trial to average speed `speed` (m/s). A trial that does not move
/// (or that `Trial::validate` would reject) keeps its own timing.
pub fn normalise(trial: &Trial, speed: f64) -> Normalised {
    let n = trial.t.len().min(trial.x.len());
    let stats = path_stats(&trial.t[..n], &trial.x[..n]);
    let duration = if n >= 2 {
        trial.t[n - 1] - trial.t[0]
    } else {
        0.0
    };
    let scale = if stats.length > 0.0 && duration > 0.0 && speed > 0.0 {
        // Delta tau' / Delta tau = L / (V* * duration).
        stats.length / (speed * duration)
    } else {
        1.0
    };
    let t0 = trial.t.first().copied().unwrap_or(0.0);
    let t: Vec<f64> = trial.t[..n].iter().map(|t| (t - t0) * scale).collect();
    let x = trial.x[..n].to_vec();
    let mut v = vec![[0.0; 3]; n];
    for i in 1..n {
        let dt = t[i] - t[i - 1];
        if dt > 0.0 {
            v[i] = std::array::from_fn(|k| (x[i][k] - x[i - 1][k]) / dt);
        }
    }
    if n >= 2 {
        v[0] = v[1];
    }
    Normalised { t, x, v, scale }
}

/// Mean, standard deviation (over n - 1) and extreme deviation (max - min).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub mean: f64,
    pub std: f64,
    pub range: f64,
}

impl Summary {
    pub fn of(values: &[f64]) -> Summary {
        let n = values.len();
        if n == 0 {
            return Summary {
                mean: 0.0,
                std: 0.0,
                range: 0.0,
            };
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let var = if n > 1 {
            values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64
        } else {
            0.0
        };
        let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let min = values.iter().copied().fold(f64::INFINITY, f64::min);
        Summary {
            mean,
            std: var.sqrt(),
            range: max - min,
        }
    }
}

/// One half of Table I.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KinematicSummary {
    pub length: Summary,
    pub max_speed: Summary,
    pub avg_speed: Summary,
}

impl KinematicSummary {
    pub fn of(stats: &[PathStats]) -> KinematicSummary {
        let col = |f: fn(&PathStats) -> f64| Summary::of(&stats.iter().map(f).collect::<Vec<_>>());
        KinematicSummary {
            length: col(|s| s.length),
            max_speed: col(|s| s.max_speed),
            avg_speed: col(|s| s.avg_speed),
        }
    }
}

/// Table I: the kinematic diversity before and after normalisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TableOne {
    pub trials: usize,
    pub before: KinematicSummary,
    pub after: KinematicSummary,
}

impl TableOne {
    /// The paper's Table I (544 recorded trajectories).
    pub fn paper() -> TableOne {
        let s = |mean, std, range| Summary { mean, std, range };
        TableOne {
            trials: 544,
            before: KinematicSummary {
                length: s(0.4526, 0.1779, 1.1706),
                max_speed: s(1.1667, 0.2787, 1.6096),
                avg_speed: s(0.5793, 0.1316, 0.7842),
            },
            after: KinematicSummary {
                length: s(0.4526, 0.1779, 1.1706),
                max_speed: s(0.3998, 0.0595, 0.4807),
                avg_speed: s(0.2, 0.0, 0.0),
            },
        }
    }
}

/// Table I of a set, normalised to `speed`.
pub fn table_one(set: &TrialSet, speed: f64) -> Result<TableOne, DemoError> {
    set.require_trials()?;
    let before: Vec<PathStats> = set.trials.iter().map(|t| path_stats(&t.t, &t.x)).collect();
    let after: Vec<PathStats> = set
        .trials
        .iter()
        .map(|t| normalise(t, speed).stats())
        .collect();
    Ok(TableOne {
        trials: set.trials.len(),
        before: KinematicSummary::of(&before),
        after: KinematicSummary::of(&after),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A quarter circle of radius 0.3 m with a minimum-jerk timing, 100 Hz.
    fn arc(duration: f64) -> Trial {
        let n = (duration * 100.0).round() as usize;
        let t: Vec<f64> = (0..=n).map(|i| i as f64 / 100.0).collect();
        let x = t
            .iter()
            .map(|&t| {
                let s = t / duration;
                let p = 10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5);
                let a = p * std::f64::consts::FRAC_PI_2;
                [0.3 * (1.0 - a.cos()), 0.3 * a.sin(), 0.05]
            })
            .collect();
        Trial {
            id: 0,
            goal: [0.3, 0.3, 0.05],
            obstacle: [0.15, 0.15, 0.07],
            t,
            x,
        }
    }

    #[test]
    fn normalisation_gives_exactly_the_target_average_speed_and_keeps_the_length() {
        for duration in [0.4, 0.81, 1.7, 3.3] {
            let trial = arc(duration);
            let before = path_stats(&trial.t, &trial.x);
            let norm = normalise(&trial, 0.2);
            let after = norm.stats();
            assert!((after.avg_speed - 0.2).abs() < 1e-12, "{}", after.avg_speed);
            assert_eq!(after.length, before.length);
            assert!((before.length - 0.3 * std::f64::consts::FRAC_PI_2).abs() < 1e-3);
            // Time scaling scales every speed by the same factor.
            let ratio = after.max_speed / before.max_speed;
            assert!((ratio - 0.2 / before.avg_speed).abs() < 1e-9);
            assert!((norm.duration() - before.length / 0.2).abs() < 1e-12);
            // Minimum jerk: peak speed 1.875 times the average (sampling lowers it a little).
            let peak = after.max_speed / after.avg_speed;
            assert!((1.82..1.876).contains(&peak), "{peak}");
        }
    }

    #[test]
    fn velocities_are_backward_differences() {
        let norm = normalise(&arc(1.0), 0.2);
        let i = 30;
        let dt = norm.t[i] - norm.t[i - 1];
        for k in 0..3 {
            assert!((norm.v[i][k] - (norm.x[i][k] - norm.x[i - 1][k]) / dt).abs() < 1e-12);
        }
        assert_eq!(norm.v[0], norm.v[1]);
        assert_eq!(norm.t[0], 0.0);
    }

    #[test]
    fn summary_statistics() {
        let s = Summary::of(&[1.0, 2.0, 3.0, 6.0]);
        assert_eq!(s.mean, 3.0);
        assert!((s.std - (14.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(s.range, 5.0);
        assert_eq!(Summary::of(&[]).mean, 0.0);
    }

    #[test]
    fn degenerate_paths_give_zeros_not_nan() {
        let s = path_stats(&[0.0], &[[0.0; 3]]);
        assert_eq!((s.length, s.max_speed, s.avg_speed), (0.0, 0.0, 0.0));
        let still = Trial {
            t: vec![0.0, 0.01],
            x: vec![[0.0; 3]; 2],
            ..arc(1.0)
        };
        let n = normalise(&still, 0.2);
        assert_eq!(n.scale, 1.0);
        assert!(n.v.iter().flatten().all(|v| v.is_finite()));
    }
}
