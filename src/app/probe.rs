//! The probe in the core: a goal and an obstacle a view moves, the policy it
//! rolls out, its rollout and the outcome map over the test domain. Its own
//! messages (`ProbeMsg`) and update; the rollouts run in the runtime.

use super::refusal::{Refusal, Task};
use super::{Effect, PolicyChoice, PolicySource};
use crate::rl::config::Preset;
use crate::rl::task::{Episode, Scene};

/// What the probe moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProbeTarget {
    Goal,
    Obstacle,
}

/// The shared probe: a goal, an obstacle, a policy and its rollout. Every change
/// bumps the revision; a rollout of an older revision is dropped.
#[derive(Debug, Clone, PartialEq)]
pub struct Probe {
    pub goal: [f64; 3],
    /// The centre of the cylinder's top.
    pub obstacle: [f64; 3],
    pub policy: PolicyChoice,
    pub revision: u64,
    pub result: Option<ProbeResult>,
    pub error: Option<String>,
    /// The policy's outcome over the test domain for this obstacle (the latest done).
    pub map: Option<OutcomeMap>,
    /// A map is being computed; the obstacle and policy of the latest asked for.
    map_busy: bool,
    map_asked: Option<([f64; 3], PolicyChoice)>,
}

/// The probe policy's outcome over a grid of goals in the test domain, for one
/// obstacle, and its paths on the first test scenes.
#[derive(Debug, Clone, PartialEq)]
pub struct OutcomeMap {
    /// The probe revision it was asked for.
    pub revision: u64,
    pub label: String,
    pub obstacle: [f64; 3],
    pub nx: usize,
    pub ny: usize,
    /// The goal box the tiles cover (x, y); goals at the tile centres, at height `z`.
    pub min: [f64; 2],
    pub max: [f64; 2],
    pub z: f64,
    /// Row by row, x fastest.
    pub l_ar: Vec<f64>,
    pub collided: Vec<bool>,
    /// The policy on the first test scenes (their own goals and obstacles).
    pub tests: Vec<Episode>,
}

/// Tiles of the outcome map (at least 24 x 20, the floor).
pub const MAP_NX: usize = 24;
pub const MAP_NY: usize = 20;
/// Test scenes drawn with the map.
pub const MAP_TESTS: usize = 20;

impl OutcomeMap {
    /// The goals of the grid over a preset's test domain (row by row, x fastest).
    pub fn goals(preset: &Preset) -> (Vec<[f64; 3]>, [f64; 2], [f64; 2], f64) {
        let d = &preset.task.test;
        let min = [
            d.goal_centre[0] - d.goal_half_range[0],
            d.goal_centre[1] - d.goal_half_range[1],
        ];
        let max = [
            d.goal_centre[0] + d.goal_half_range[0],
            d.goal_centre[1] + d.goal_half_range[1],
        ];
        let z = d.goal_centre[2];
        let goals = (0..MAP_NY)
            .flat_map(|j| {
                (0..MAP_NX).map(move |i| {
                    [
                        min[0] + (i as f64 + 0.5) * (max[0] - min[0]) / MAP_NX as f64,
                        min[1] + (j as f64 + 0.5) * (max[1] - min[1]) / MAP_NY as f64,
                        z,
                    ]
                })
            })
            .collect();
        (goals, min, max, z)
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct ProbeResult {
    pub revision: u64,
    /// What rolled out: "the shipped IBC-DMP policy", "ibc-s1 at episode 40".
    pub label: String,
    pub episode: Episode,
    pub metrics: crate::rl::paths::PathMetrics,
}

/// What moves the probe, and what comes back from its rollouts.
#[derive(Debug, Clone, PartialEq)]
pub enum ProbeMsg {
    Set {
        goal: [f64; 3],
        obstacle: [f64; 3],
    },
    Nudge {
        target: ProbeTarget,
        delta: [f64; 3],
    },
    Policy(PolicyChoice),
    Done {
        revision: u64,
        result: Result<ProbeResult, String>,
    },
    MapDone {
        result: Result<OutcomeMap, String>,
    },
}

/// Where a choice's policy is (the runs know): `App::policy_source`.
pub type Sources<'a> = &'a dyn Fn(&PolicyChoice) -> Result<PolicySource, String>;

impl Probe {
    /// On the preset's fixed-goal case, with the shipped paper policy.
    pub fn new(fixed: Scene) -> Probe {
        Probe {
            goal: fixed.goal,
            obstacle: fixed.obstacle,
            policy: PolicyChoice::Shipped(crate::rl::policy::Shipped::Paper),
            revision: 0,
            result: None,
            error: None,
            map: None,
            map_busy: false,
            map_asked: None,
        }
    }

    /// A refused move: the probe says why, and so does the answer.
    fn refuse(&mut self, why: String) -> Vec<Effect> {
        self.error = Some(format!("probe: {why}"));
        vec![Effect::Refuse(Refusal::new(Task::Probe, why))]
    }

    /// A new revision of the probe, and its rollout; a new outcome map when the
    /// obstacle or the policy changed (the map does not depend on the goal).
    fn bump(&mut self, sources: Sources) -> Vec<Effect> {
        self.revision += 1;
        match sources(&self.policy) {
            Ok(policy) => {
                let mut effects = vec![Effect::Probe {
                    revision: self.revision,
                    policy,
                    goal: self.goal,
                    obstacle: self.obstacle,
                }];
                effects.extend(self.next_map(sources));
                effects
            }
            Err(e) => {
                self.error = Some(e);
                vec![]
            }
        }
    }

    /// A map for the probe's obstacle and policy, unless it was asked for already
    /// or one is being computed (then it follows that one).
    fn next_map(&mut self, sources: Sources) -> Option<Effect> {
        let key = (self.obstacle, self.policy.clone());
        if self.map_busy || self.map_asked.as_ref() == Some(&key) {
            return None;
        }
        let policy = sources(&self.policy).ok()?;
        self.map_busy = true;
        self.map_asked = Some(key);
        Some(Effect::Map {
            revision: self.revision,
            policy,
            obstacle: self.obstacle,
        })
    }
}

/// Applies one message: the work to do (a refusal is `Effect::Refuse`) and an
/// error of work in the background for the operator.
pub fn update(probe: &mut Probe, sources: Sources, msg: ProbeMsg) -> (Vec<Effect>, Option<String>) {
    let w = crate::rl::config::limits::WORKSPACE;
    let effects = match msg {
        ProbeMsg::Set { goal, obstacle } => {
            if goal
                .iter()
                .chain(&obstacle)
                .any(|v| !v.is_finite() || v.abs() > w)
            {
                return (
                    probe.refuse(format!(
                        "goal and obstacle must be finite numbers within {w} m of the origin"
                    )),
                    None,
                );
            }
            probe.goal = goal;
            probe.obstacle = obstacle;
            probe.bump(sources)
        }
        ProbeMsg::Nudge { target, delta } => {
            if delta.iter().any(|v| !v.is_finite()) {
                return (probe.refuse("a nudge must be finite".into()), None);
            }
            let point = match target {
                ProbeTarget::Goal => probe.goal,
                ProbeTarget::Obstacle => probe.obstacle,
            };
            // Whole millimetres, so repeated nudges stay on the grid.
            let moved: [f64; 3] =
                std::array::from_fn(|k| ((point[k] + delta[k]) * 1000.0).round() / 1000.0);
            if moved.iter().any(|v| v.abs() > w) {
                return (
                    probe.refuse(format!("a nudge may not leave {w} m of the origin")),
                    None,
                );
            }
            match target {
                ProbeTarget::Goal => probe.goal = moved,
                ProbeTarget::Obstacle => probe.obstacle = moved,
            }
            probe.bump(sources)
        }
        ProbeMsg::Policy(choice) => {
            probe.policy = choice;
            probe.bump(sources)
        }
        ProbeMsg::Done { revision, result } => {
            // Only the rollout of the probe as it is now is shown.
            if revision == probe.revision {
                match result {
                    Ok(r) => {
                        probe.result = Some(r);
                        probe.error = None;
                    }
                    Err(e) => probe.error = Some(e),
                }
            }
            vec![]
        }
        ProbeMsg::MapDone { result } => {
            probe.map_busy = false;
            let said = match result {
                Ok(map) => {
                    probe.map = Some(map);
                    None
                }
                Err(e) => Some(format!("outcome map: {e}")),
            };
            return (probe.next_map(sources).into_iter().collect(), said);
        }
    };
    (effects, None)
}
