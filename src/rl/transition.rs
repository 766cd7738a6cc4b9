//! The plain data the environment and the learner exchange: the state and
//! action sizes, one environment step and one stored transition {s, a, r, s', d}.

use serde::{Deserialize, Serialize};

/// Length of the comprehensive state X = [x, xd, x - x_b, zeta].
pub const OBS_DIM: usize = 10;
/// Length of the action f.
pub const ACT_DIM: usize = 3;

/// What one environment step returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// The state after the step, X_{t+1}.
    pub obs: [f64; OBS_DIM],
    /// The force actually applied (clipped).
    pub action: [f64; 3],
    pub reward: f64,
    /// d_t of Eq. (12), the bootstrapping flag.
    pub terminal: bool,
    /// The episode is over.
    pub done: bool,
    /// The new position is inside the obstacle or below the ground.
    pub collided: bool,
}

/// One stored transition {s, a, r, s', d}, in environment units (the 25 columns
/// of the authors' CSV). `done` is the flag used for bootstrapping.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    pub obs: [f32; OBS_DIM],
    pub action: [f32; ACT_DIM],
    pub reward: f32,
    pub next_obs: [f32; OBS_DIM],
    pub done: bool,
}

impl Transition {
    /// The transition {s, a, r, s', d} of one environment step taken from state `obs`.
    pub fn from_step(obs: &[f64; OBS_DIM], step: &Step) -> Transition {
        Transition {
            obs: obs.map(|v| v as f32),
            action: step.action.map(|v| v as f32),
            reward: step.reward as f32,
            next_obs: step.obs.map(|v| v as f32),
            done: step.terminal,
        }
    }

    /// Bytes of the little-endian binary layout: 25 f32 (obs, action, reward, next_obs, done as 0/1).
    pub const BYTES: usize = 4 * (2 * OBS_DIM + ACT_DIM + 2);

    /// The 25 columns in the authors' CSV order.
    pub fn columns(&self) -> [f32; 25] {
        let mut c = [0.0f32; 25];
        c[..10].copy_from_slice(&self.obs);
        c[10..13].copy_from_slice(&self.action);
        c[13] = self.reward;
        c[14..24].copy_from_slice(&self.next_obs);
        c[24] = self.done as u8 as f32;
        c
    }

    /// From the 25 columns; `None` if a value is not finite or `done` is not 0 or 1.
    pub fn from_columns(c: &[f32; 25]) -> Option<Transition> {
        if c.iter().any(|v| !v.is_finite()) || (c[24] != 0.0 && c[24] != 1.0) {
            return None;
        }
        Some(Transition {
            obs: c[..10].try_into().ok()?,
            action: c[10..13].try_into().ok()?,
            reward: c[13],
            next_obs: c[14..24].try_into().ok()?,
            done: c[24] == 1.0,
        })
    }

    pub fn write_le(&self, out: &mut Vec<u8>) {
        for v in self.columns() {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }

    /// Reads one transition from `Transition::BYTES` bytes.
    pub fn read_le(bytes: &[u8]) -> Option<Transition> {
        if bytes.len() != Self::BYTES {
            return None;
        }
        let mut c = [0.0f32; 25];
        for (v, b) in c.iter_mut().zip(bytes.chunks_exact(4)) {
            *v = f32::from_le_bytes(b.try_into().ok()?);
        }
        Transition::from_columns(&c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transition_bytes_round_trip() {
        let t = Transition {
            obs: std::array::from_fn(|i| i as f32 * 0.5),
            action: [1.0, -2.0, 3.5],
            reward: -7.25,
            next_obs: std::array::from_fn(|i| -(i as f32)),
            done: true,
        };
        let mut bytes = vec![];
        t.write_le(&mut bytes);
        assert_eq!(bytes.len(), Transition::BYTES);
        assert_eq!(Transition::read_le(&bytes), Some(t));
        assert_eq!(Transition::read_le(&bytes[1..]), None);
        bytes[96..].copy_from_slice(&0.5f32.to_le_bytes());
        assert_eq!(Transition::read_le(&bytes), None);
    }
}
