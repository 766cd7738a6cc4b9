//! A trained policy as plain data: the actor and what it needs to plan, saved on
//! its own (small) for probing, evaluation and the hardware task.

use crate::rl::agent::AgentKind;
use crate::rl::config::Preset;
use crate::rl::nn::{Mlp, Workspace};
use crate::rl::task::{self, Episode, Scene};
use crate::rl::transition::{ACT_DIM, OBS_DIM};
use crate::util::fsutil;
use crate::util::json;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const POLICY_FORMAT: &str = "ibc-dmp-policy";
pub const POLICY_VERSION: u32 = 1;

#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    #[error("cannot read policy {path}: {cause}")]
    Read { path: String, cause: std::io::Error },
    #[error("{path} is not an ibc-dmp policy file: {message}")]
    Format { path: String, message: String },
    #[error("cannot write policy {path}: {cause}")]
    Write { path: String, cause: std::io::Error },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Policy {
    pub format: String,
    pub version: u32,
    pub agent: AgentKind,
    /// The preset it was trained with (the DMP and task it plans for).
    pub preset: Preset,
    /// Training episodes behind it.
    pub episode: usize,
    pub actor: Mlp,
}

/// A policy shipped with the program, embedded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Shipped {
    /// IBC-DMP trained with the paper's preset (data/policies/ibc-paper.json).
    Paper,
    /// Trained with presets/robot.toml for paths an arm can fly (data/policies/robot.json).
    Robot,
    /// IBC-DMP trained with presets/stack.toml for the moves of Algorithm 2
    /// (data/policies/stack.json): the stacking task's planner.
    Stack,
}

impl Shipped {
    /// The policy the stacking task plans with unless told otherwise.
    pub const STACKING: Shipped = Shipped::Stack;

    pub const ALL: [Shipped; 3] = [Shipped::Paper, Shipped::Robot, Shipped::Stack];

    /// Its name on command lines and in the browser.
    pub fn name(self) -> &'static str {
        match self {
            Shipped::Paper => "shipped",
            Shipped::Robot => "robot",
            Shipped::Stack => "stack",
        }
    }

    pub fn by_name(name: &str) -> Option<Shipped> {
        Shipped::ALL.into_iter().find(|s| s.name() == name)
    }

    /// "shipped IBC-DMP policy".
    pub fn label(self) -> &'static str {
        match self {
            Shipped::Paper => "shipped IBC-DMP policy",
            Shipped::Robot => "shipped robot policy",
            Shipped::Stack => "shipped stacking policy",
        }
    }

    /// The agent that trained it (tests/shipped.rs checks it against the file).
    pub fn agent(self) -> AgentKind {
        match self {
            Shipped::Paper => AgentKind::Ibc,
            Shipped::Robot => AgentKind::Ebc,
            Shipped::Stack => AgentKind::Ebc,
        }
    }

    pub fn path(self) -> &'static str {
        match self {
            Shipped::Paper => "data/policies/ibc-paper.json",
            Shipped::Robot => "data/policies/robot.json",
            Shipped::Stack => "data/policies/stack.json",
        }
    }

    fn bytes(self) -> &'static [u8] {
        match self {
            Shipped::Paper => include_bytes!("../../data/policies/ibc-paper.json"),
            Shipped::Robot => include_bytes!("../../data/policies/robot.json"),
            Shipped::Stack => include_bytes!("../../data/policies/stack.json"),
        }
    }

    pub fn load(self) -> Policy {
        Policy::from_json(self.bytes(), self.path())
            .expect("the shipped policies are valid (tests/shipped.rs)")
    }
}

impl Policy {
    pub fn new(agent: AgentKind, preset: &Preset, episode: usize, actor: Mlp) -> Policy {
        Policy {
            format: POLICY_FORMAT.into(),
            version: POLICY_VERSION,
            agent,
            preset: preset.clone(),
            episode,
            actor,
        }
    }

    /// The shipped IBC-DMP policy, trained with the paper's preset.
    pub fn shipped() -> Policy {
        Shipped::Paper.load()
    }

    /// f = pi(X), deterministic.
    pub fn act(&self, obs: &[f64; OBS_DIM], ws: &mut Workspace) -> [f64; ACT_DIM] {
        let input = obs.map(|v| v as f32);
        let a = self.actor.forward(&input, 1, ws);
        std::array::from_fn(|k| a[k] as f64)
    }

    /// The forces for many observations at once, through one batched forward pass.
    pub fn act_batch(
        &self,
        obs: &[[f64; OBS_DIM]],
        forces: &mut [[f64; ACT_DIM]],
        input: &mut Vec<f32>,
        ws: &mut Workspace,
    ) {
        input.clear();
        input.extend(obs.iter().flatten().map(|&v| v as f32));
        let out = self.actor.forward(input, obs.len(), ws);
        for (f, a) in forces.iter_mut().zip(out.chunks_exact(ACT_DIM)) {
            *f = std::array::from_fn(|k| a[k] as f64);
        }
    }

    /// Rolls the policy out on every scene, acting on all of them in one batch per step.
    pub fn rollout_many(&self, scenes: &[Scene]) -> Vec<Episode> {
        let mut ws = self.actor.workspace(scenes.len().max(1));
        let mut input = Vec::with_capacity(scenes.len() * OBS_DIM);
        task::rollout_many(&self.preset, scenes, |obs, forces| {
            self.act_batch(obs, forces, &mut input, &mut ws)
        })
    }

    /// A closure for `task::rollout`.
    pub fn controller(&self) -> impl FnMut(&[f64; OBS_DIM]) -> [f64; ACT_DIM] + '_ {
        let mut ws = self.actor.workspace(1);
        move |obs| self.act(obs, &mut ws)
    }

    pub fn save(&self, path: &Path) -> Result<(), PolicyError> {
        let json = serde_json::to_vec(self).expect("a policy always serialises");
        fsutil::write_atomic(path, &json).map_err(|cause| PolicyError::Write {
            path: path.display().to_string(),
            cause,
        })
    }

    pub fn load(path: &Path) -> Result<Policy, PolicyError> {
        let shown = path.display().to_string();
        let bytes = fsutil::read_capped(path, fsutil::MAX_POLICY_BYTES).map_err(|cause| {
            PolicyError::Read {
                path: shown.clone(),
                cause,
            }
        })?;
        Policy::from_json(&bytes, &shown)
    }

    pub fn from_json(bytes: &[u8], shown: &str) -> Result<Policy, PolicyError> {
        let format = |message: String| PolicyError::Format {
            path: shown.to_string(),
            message,
        };
        let value: serde_json::Value =
            json::from_slice(bytes).map_err(|e| format(e.to_string()))?;
        if value.get("format").and_then(|f| f.as_str()) != Some(POLICY_FORMAT) {
            return Err(format(format!("expected \"format\": \"{POLICY_FORMAT}\"")));
        }
        let version = value.get("version").and_then(|v| v.as_u64());
        if version != Some(POLICY_VERSION as u64) {
            return Err(format(format!(
                "version {version:?}, expected {POLICY_VERSION}"
            )));
        }
        let policy: Policy = json::from_value(value).map_err(|e| format(e.to_string()))?;
        policy
            .preset
            .validate(shown)
            .map_err(|e| format(e.to_string()))?;
        let dims = (policy.actor.input_dim(), policy.actor.output_dim());
        if dims != (OBS_DIM, ACT_DIM) {
            return Err(format(format!(
                "actor maps {dims:?}, expected ({OBS_DIM}, {ACT_DIM})"
            )));
        }
        if !policy.actor.all_finite() {
            return Err(format("an actor weight is not finite".into()));
        }
        Ok(policy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_batched_rollout_is_each_scene_rolled_out_alone() {
        let policy = Policy::shipped();
        let scenes = task::test_scenes(&policy.preset, 30, 3).unwrap();
        let batched = policy.rollout_many(&scenes);
        for (scene, episode) in scenes.iter().zip(&batched) {
            let alone = task::rollout(&policy.preset, *scene, policy.controller());
            assert_eq!(episode.positions.len(), alone.positions.len());
            for (a, b) in episode.positions.iter().zip(&alone.positions) {
                for k in 0..3 {
                    assert!((a[k] - b[k]).abs() < 1e-5, "{a:?} against {b:?}");
                }
            }
            assert!((episode.l_ar - alone.l_ar).abs() < 1e-4);
            assert_eq!(episode.collided, alone.collided);
        }
    }
}
