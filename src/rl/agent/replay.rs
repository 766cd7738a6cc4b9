//! The replay buffer (a ring of N_R transitions) and batch sampling.

use crate::rl::transition::{Transition, ACT_DIM, OBS_DIM};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// A ring buffer: once full, each new transition replaces the oldest. Transitions
/// imported from demonstrations (DIR) are marked, so their share can be reported.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReplayBuffer {
    capacity: usize,
    data: Vec<Transition>,
    from_demo: Vec<bool>,
    /// Where the next transition goes once the buffer is full.
    head: usize,
    demo_count: usize,
}

impl ReplayBuffer {
    pub fn new(capacity: usize) -> ReplayBuffer {
        ReplayBuffer {
            capacity: capacity.max(1),
            data: Vec::new(),
            from_demo: Vec::new(),
            head: 0,
            demo_count: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.data.len()
    }

    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Transitions in storage order (oldest first once the ring has wrapped is not kept).
    pub fn transitions(&self) -> &[Transition] {
        &self.data
    }

    /// Share of the stored transitions that came from demonstrations.
    pub fn demo_share(&self) -> f64 {
        if self.data.is_empty() {
            0.0
        } else {
            self.demo_count as f64 / self.data.len() as f64
        }
    }

    pub fn push(&mut self, t: Transition) {
        self.insert(t, false);
    }

    /// DIR: imports demonstration transitions, marked as such.
    pub fn import_demos(&mut self, demos: &[Transition]) {
        for t in demos {
            self.insert(*t, true);
        }
    }

    fn insert(&mut self, t: Transition, demo: bool) {
        if self.data.len() < self.capacity {
            self.data.push(t);
            self.from_demo.push(demo);
        } else {
            self.demo_count -= self.from_demo[self.head] as usize;
            self.data[self.head] = t;
            self.from_demo[self.head] = demo;
            self.head = (self.head + 1) % self.capacity;
        }
        self.demo_count += demo as usize;
    }

    /// Binary form: capacity, head, count (u64 LE), then per transition its bytes and a demo flag.
    pub fn write_le(&self, out: &mut Vec<u8>) {
        for v in [self.capacity, self.head, self.data.len()] {
            out.extend_from_slice(&(v as u64).to_le_bytes());
        }
        for (t, &d) in self.data.iter().zip(&self.from_demo) {
            t.write_le(out);
            out.push(d as u8);
        }
    }

    /// Reads the binary form; returns the buffer and the bytes after it.
    pub fn read_le(bytes: &[u8]) -> Result<(ReplayBuffer, &[u8]), String> {
        let word = |i: usize| -> Result<usize, String> {
            let b = bytes
                .get(8 * i..8 * i + 8)
                .ok_or("replay buffer header is truncated")?;
            usize::try_from(u64::from_le_bytes(b.try_into().unwrap())).map_err(|e| e.to_string())
        };
        let (capacity, head, count) = (word(0)?, word(1)?, word(2)?);
        let record = Transition::BYTES + 1;
        let body = count
            .checked_mul(record)
            .filter(|&n| n <= bytes.len() - 24)
            .ok_or_else(|| {
                format!("replay buffer claims {count} transitions, more than the file holds")
            })?;
        let mut rb = ReplayBuffer::new(capacity);
        rb.head = head;
        for (i, chunk) in bytes[24..24 + body].chunks_exact(record).enumerate() {
            let t = Transition::read_le(&chunk[..Transition::BYTES]).ok_or_else(|| {
                format!("replay transition {i} is not finite or has a bad done flag")
            })?;
            let demo = match chunk[Transition::BYTES] {
                0 => false,
                1 => true,
                f => {
                    return Err(format!(
                        "replay transition {i} has demo flag {f}, expected 0 or 1"
                    ))
                }
            };
            rb.data.push(t);
            rb.from_demo.push(demo);
            rb.demo_count += demo as usize;
        }
        rb.validate()?;
        Ok((rb, &bytes[24 + body..]))
    }

    /// Checks the invariants of a deserialised buffer.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.data.len();
        if n > self.capacity || self.from_demo.len() != n || (self.head >= self.capacity) {
            return Err(format!(
                "replay buffer of capacity {} holds {n} transitions, {} flags, head {}",
                self.capacity,
                self.from_demo.len(),
                self.head
            ));
        }
        if self.from_demo.iter().filter(|&&d| d).count() != self.demo_count {
            return Err("replay buffer demonstration count does not match its flags".into());
        }
        Ok(())
    }
}

/// A sampled batch as row-major matrices, reused across updates.
#[derive(Debug, Clone, Default)]
pub struct Batch {
    pub len: usize,
    pub obs: Vec<f32>,
    pub action: Vec<f32>,
    pub reward: Vec<f32>,
    pub next_obs: Vec<f32>,
    pub done: Vec<f32>,
}

impl Batch {
    pub fn clear(&mut self) {
        self.len = 0;
        self.obs.clear();
        self.action.clear();
        self.reward.clear();
        self.next_obs.clear();
        self.done.clear();
    }

    /// Appends `n` transitions drawn uniformly (with replacement) from `source`.
    pub fn sample_from(&mut self, source: &[Transition], n: usize, rng: &mut impl Rng) {
        if source.is_empty() {
            return;
        }
        for _ in 0..n {
            let t = &source[rng.gen_range(0..source.len())];
            self.obs.extend_from_slice(&t.obs);
            self.action.extend_from_slice(&t.action);
            self.reward.push(t.reward);
            self.next_obs.extend_from_slice(&t.next_obs);
            self.done.push(t.done as u8 as f32);
            self.len += 1;
        }
        debug_assert_eq!(self.obs.len(), self.len * OBS_DIM);
        debug_assert_eq!(self.action.len(), self.len * ACT_DIM);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(r: f32) -> Transition {
        Transition {
            obs: [r; OBS_DIM],
            action: [r; ACT_DIM],
            reward: r,
            next_obs: [r; OBS_DIM],
            done: false,
        }
    }

    #[test]
    fn demonstrations_are_forgotten_after_capacity_new_transitions() {
        let mut rb = ReplayBuffer::new(10);
        rb.import_demos(&(0..4).map(|i| t(-(i as f32))).collect::<Vec<_>>());
        assert_eq!(rb.demo_share(), 1.0);
        for i in 0..6 {
            rb.push(t(i as f32 + 1.0));
        }
        assert_eq!(rb.len(), 10);
        assert!((rb.demo_share() - 0.4).abs() < 1e-12);
        for i in 0..3 {
            rb.push(t(100.0 + i as f32));
        }
        assert!((rb.demo_share() - 0.1).abs() < 1e-12);
        rb.push(t(200.0));
        assert_eq!(rb.demo_share(), 0.0);
        assert!(rb.transitions().iter().all(|x| x.reward > 0.0));
        // N_R new transitions after the import replace everything once.
        for i in 0..10 {
            rb.push(t(300.0 + i as f32));
        }
        assert!(rb.transitions().iter().all(|x| x.reward >= 300.0));
        rb.validate().unwrap();
    }

    #[test]
    fn binary_round_trip_keeps_the_ring_position() {
        let mut rb = ReplayBuffer::new(4);
        rb.import_demos(&[t(-1.0), t(-2.0)]);
        for i in 0..5 {
            rb.push(t(i as f32));
        }
        let mut bytes = vec![];
        rb.write_le(&mut bytes);
        bytes.extend_from_slice(b"rest");
        let (back, rest) = ReplayBuffer::read_le(&bytes).unwrap();
        assert_eq!(back, rb);
        assert_eq!(rest, b"rest");
        assert!(ReplayBuffer::read_le(&bytes[..30]).is_err());
        let mut huge = bytes.clone();
        huge[16..24].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(ReplayBuffer::read_le(&huge).is_err());
    }

    #[test]
    fn batches_are_row_major() {
        let src: Vec<_> = (0..3).map(|i| t(i as f32)).collect();
        let mut b = Batch::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        b.sample_from(&src, 5, &mut rng);
        assert_eq!(b.len, 5);
        assert_eq!(b.obs.len(), 50);
        for i in 0..5 {
            let r = b.reward[i];
            assert!(b.obs[i * OBS_DIM..(i + 1) * OBS_DIM]
                .iter()
                .all(|&v| v == r));
            assert!(b.action[i * ACT_DIM..(i + 1) * ACT_DIM]
                .iter()
                .all(|&v| v == r));
        }
    }

    use rand::SeedableRng;
}
