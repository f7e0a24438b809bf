//! The FIFO transition ring in contiguous f32 arrays.

use crate::agent::Batch;
use crate::env::{State, ACTION_DIM, STATE_DIM};

/// Transitions (s, a, r, s'), overwritten oldest-first once full.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Storage {
    capacity: usize,
    len: usize,
    next: usize,
    states: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    next_states: Vec<f32>,
}

impl Storage {
    /// An empty ring of `capacity` transitions (allocated at once).
    pub fn new(capacity: usize) -> Self {
        assert!(capacity > 0, "replay capacity must be positive");
        Self {
            capacity,
            len: 0,
            next: 0,
            states: vec![0.0; capacity * STATE_DIM],
            actions: vec![0.0; capacity * ACTION_DIM],
            rewards: vec![0.0; capacity],
            next_states: vec![0.0; capacity * STATE_DIM],
        }
    }

    /// Transitions held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True before the first push.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Stores one transition (reward already scaled); returns the slot it went to.
    pub fn push(&mut self, s: &State, a: [f64; 2], r: f64, s_next: &State) -> usize {
        let i = self.next;
        let put = |dst: &mut [f32], src: &[f64]| {
            dst.iter_mut().zip(src).for_each(|(d, &v)| *d = v as f32)
        };
        put(&mut self.states[i * STATE_DIM..(i + 1) * STATE_DIM], s);
        put(&mut self.actions[i * ACTION_DIM..(i + 1) * ACTION_DIM], &a);
        self.rewards[i] = r as f32;
        put(
            &mut self.next_states[i * STATE_DIM..(i + 1) * STATE_DIM],
            s_next,
        );
        self.next = (i + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        i
    }

    /// Copies the transitions at `slots` into `batch` (one column each).
    pub fn gather(&self, slots: &[usize], batch: &mut Batch<f32>) {
        for (k, &i) in slots.iter().enumerate() {
            debug_assert!(i < self.len, "slot {i} is empty");
            let (s, a) = (STATE_DIM, ACTION_DIM);
            batch.states[k * s..(k + 1) * s].copy_from_slice(&self.states[i * s..(i + 1) * s]);
            batch.actions[k * a..(k + 1) * a].copy_from_slice(&self.actions[i * a..(i + 1) * a]);
            batch.rewards[k] = self.rewards[i];
            batch.next_states[k * s..(k + 1) * s]
                .copy_from_slice(&self.next_states[i * s..(i + 1) * s]);
        }
    }

    /// The reward stored in `slot`.
    pub fn reward(&self, slot: usize) -> f32 {
        self.rewards[slot]
    }
}
