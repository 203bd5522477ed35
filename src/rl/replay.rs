//! The replay buffer: plain `Vec<f32>` rings of `(S, a_1..a_N, r_1..r_N, S', masks, terminated)`,
//! sampled uniformly with the trainer's seeded RNG.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use tch::{Device, Tensor};

/// One transition of one environment, borrowed from collection buffers.
pub struct Transition<'a> {
    /// `[N][obs_dim]`.
    pub obs: &'a [f32],
    /// `[N][act_dim]`, zero for agents not live at `S`.
    pub act: &'a [f32],
    /// `[N]`.
    pub rew: &'a [f32],
    /// `[N][obs_dim]`: `S'` (the final observation when the episode ended).
    pub next_obs: &'a [f32],
    /// `[N][act_dim]`: actions taken at `S'` (used for agents that are not trained: scripted, random).
    pub next_act: &'a [f32],
    /// `[N]` live mask at `S` (0 also where the agent is not to learn from the transition:
    /// `pool_scripted_hold_learn`; its action is then the one it took).
    pub mask: &'a [f32],
    /// `[N]` live mask at `S'`.
    pub next_mask: &'a [f32],
    /// The episode ended in a terminal state at `S'` (not a truncation).
    pub terminated: bool,
    /// γᵐ, the discount of the bootstrap at `S'` when `S'` is m > 1 steps on (n-step returns, `rew` then
    /// the discounted sum of the m rewards); ignored by a buffer that stores one-step transitions.
    pub discount: f32,
    /// The transition is a demonstration for behaviour cloning (`guide_bc`); ignored by a buffer that
    /// keeps no demonstrations.
    pub demo: bool,
    /// `[N][act_dim]`: the demonstrated actions at `S` (the scripted policy's, or the guide's taken
    /// action); ignored by a buffer that keeps no demonstrations.
    pub expert: &'a [f32],
}

/// Fixed-capacity ring of transitions.
#[derive(Debug)]
pub struct Replay {
    capacity: usize,
    len: usize,
    head: usize,
    n: usize,
    obs_dim: usize,
    act_dim: usize,
    obs: Vec<f32>,
    act: Vec<f32>,
    rew: Vec<f32>,
    next_obs: Vec<f32>,
    next_act: Vec<f32>,
    mask: Vec<f32>,
    next_mask: Vec<f32>,
    terminated: Vec<f32>,
    /// Per transition γᵐ ([`Transition::discount`]); kept only by a buffer of n-step transitions.
    discount: Option<Vec<f32>>,
    /// Per transition 1.0 where it is a demonstration ([`Transition::demo`]); kept only when asked for.
    demo: Option<Vec<f32>>,
    /// Per transition the demonstrated actions ([`Transition::expert`]); kept with `demo`.
    expert: Option<Vec<f32>>,
}

/// A sampled minibatch as tensors, agent-major where the update wants it.
#[derive(Debug)]
pub struct Batch {
    /// `[B, N, O]`.
    pub obs: Tensor,
    /// `[B, N, A]`.
    pub act: Tensor,
    /// `[B, N]`.
    pub rew: Tensor,
    /// `[B, N, O]`.
    pub next_obs: Tensor,
    /// `[B, N, A]`.
    pub next_act: Tensor,
    /// `[B, N]`.
    pub mask: Tensor,
    /// `[B, N]`.
    pub next_mask: Tensor,
    /// `[B]` 1.0 where terminated.
    pub terminated: Tensor,
    /// `[B]` γᵐ of each transition's bootstrap (n-step buffers); `None`: γ for all (one-step).
    pub discount: Option<Tensor>,
    /// `[B]` 1.0 where the transition is a demonstration (buffers that keep demonstrations).
    pub demo: Option<Tensor>,
    /// `[B, N, A]` the demonstrated actions (buffers that keep demonstrations).
    pub expert: Option<Tensor>,
}

impl Replay {
    /// An empty buffer for `n` agents (allocated lazily as it fills) of one-step transitions.
    pub fn new(capacity: usize, n: usize, obs_dim: usize, act_dim: usize) -> Replay {
        Replay::with_columns(capacity, n, obs_dim, act_dim, false, false)
    }

    /// An empty buffer that also keeps each transition's bootstrap discount when `discounts` (n-step
    /// returns) and its demonstration flag and actions when `demos` (the checkpoint then holds
    /// `replay.discount`, `replay.demo` and `replay.expert` too).
    pub fn with_columns(
        capacity: usize,
        n: usize,
        obs_dim: usize,
        act_dim: usize,
        discounts: bool,
        demos: bool,
    ) -> Replay {
        Replay {
            capacity,
            len: 0,
            head: 0,
            n,
            obs_dim,
            act_dim,
            obs: Vec::new(),
            act: Vec::new(),
            rew: Vec::new(),
            next_obs: Vec::new(),
            next_act: Vec::new(),
            mask: Vec::new(),
            next_mask: Vec::new(),
            terminated: Vec::new(),
            discount: discounts.then(Vec::new),
            demo: demos.then(Vec::new),
            expert: demos.then(Vec::new),
        }
    }

    /// Transitions held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the buffer holds no transition.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Adds one transition, overwriting the oldest when full.
    pub fn push(&mut self, t: &Transition) {
        let (no, na, n) = (self.n * self.obs_dim, self.n * self.act_dim, self.n);
        debug_assert_eq!(t.obs.len(), no);
        fn put(v: &mut Vec<f32>, at: usize, width: usize, x: &[f32]) {
            if v.len() < (at + 1) * width {
                v.extend_from_slice(x);
            } else {
                v[at * width..(at + 1) * width].copy_from_slice(x);
            }
        }
        let h = self.head;
        put(&mut self.obs, h, no, t.obs);
        put(&mut self.act, h, na, t.act);
        put(&mut self.rew, h, n, t.rew);
        put(&mut self.next_obs, h, no, t.next_obs);
        put(&mut self.next_act, h, na, t.next_act);
        put(&mut self.mask, h, n, t.mask);
        put(&mut self.next_mask, h, n, t.next_mask);
        put(&mut self.terminated, h, 1, &[if t.terminated { 1.0 } else { 0.0 }]);
        if let Some(d) = &mut self.discount {
            put(d, h, 1, &[t.discount]);
        }
        if let Some(d) = &mut self.demo {
            put(d, h, 1, &[if t.demo { 1.0 } else { 0.0 }]);
        }
        if let Some(e) = &mut self.expert {
            debug_assert_eq!(t.expert.len(), na);
            put(e, h, na, t.expert);
        }
        self.head = (self.head + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// The buffer's contents as named tensors for a checkpoint (`replay.obs`, ...: the filled rows in
    /// storage order, flat), with `[capacity, len, head]` as `replay.cursor`.
    pub fn to_tensors(&self) -> Vec<(String, Tensor)> {
        let cursor = [self.capacity as i64, self.len as i64, self.head as i64];
        let mut out = vec![("replay.cursor".to_string(), Tensor::from_slice(&cursor))];
        for (name, v) in self.columns() {
            out.push((format!("replay.{name}"), Tensor::from_slice(v)));
        }
        out
    }

    /// Restores what [`Replay::to_tensors`] wrote into this (empty) buffer of the same shapes; the
    /// capacity must be the same (changing `buffer_size` on resume would change which rows are kept).
    pub fn load_tensors(&mut self, state: &HashMap<String, Tensor>) -> anyhow::Result<()> {
        let get =
            |name: &str| state.get(name).ok_or_else(|| anyhow::anyhow!("checkpoint lacks tensor `{name}`"));
        let cursor: Vec<i64> = Vec::try_from(get("replay.cursor")?)?;
        let [capacity, len, head] = cursor[..] else {
            anyhow::bail!("checkpoint `replay.cursor` is not 3 numbers")
        };
        if capacity as usize != self.capacity {
            return Err(crate::diagnostic::UserError::plain(format!(
                "the checkpoint's replay buffer holds {capacity} transitions, this run's buffer_size is {} \
                 (buffer_size must not change on resume)",
                self.capacity
            ))
            .into());
        }
        anyhow::ensure!(
            (0..=capacity).contains(&len) && (0..capacity.max(1)).contains(&head),
            "checkpoint `replay.cursor` is out of range"
        );
        let (no, na, n) = (self.n * self.obs_dim, self.n * self.act_dim, self.n);
        let mut widths = vec![no, na, n, no, na, n, n, 1];
        widths.extend(self.discount.as_ref().map(|_| 1));
        widths.extend(self.demo.as_ref().map(|_| 1));
        widths.extend(self.expert.as_ref().map(|_| na));
        let mut columns: Vec<Vec<f32>> = Vec::new();
        for ((name, _), width) in self.columns().iter().zip(widths) {
            let key = format!("replay.{name}");
            let v: Vec<f32> = match state.get(&key) {
                // Checkpoints from before `guide_label` cloned toward the action taken.
                None if *name == "expert" => columns[1].clone(),
                _ => Vec::try_from(get(&key)?)?,
            };
            anyhow::ensure!(
                v.len() == len as usize * width,
                "checkpoint `replay.{name}` holds {} values, expected {} × {width}",
                v.len(),
                len
            );
            columns.push(v);
        }
        let mut it = columns.into_iter();
        for v in [
            &mut self.obs,
            &mut self.act,
            &mut self.rew,
            &mut self.next_obs,
            &mut self.next_act,
            &mut self.mask,
            &mut self.next_mask,
            &mut self.terminated,
        ] {
            *v = it.next().expect("eight columns");
        }
        if let Some(d) = &mut self.discount {
            *d = it.next().expect("the discount column");
        }
        if let Some(d) = &mut self.demo {
            *d = it.next().expect("the demo column");
        }
        if let Some(e) = &mut self.expert {
            *e = it.next().expect("the expert column");
        }
        self.len = len as usize;
        self.head = head as usize;
        Ok(())
    }

    /// The storage columns by name, in one fixed order (`discount`, then `demo` and `expert` last, where
    /// kept).
    fn columns(&self) -> Vec<(&'static str, &Vec<f32>)> {
        let mut columns = vec![
            ("obs", &self.obs),
            ("act", &self.act),
            ("rew", &self.rew),
            ("next_obs", &self.next_obs),
            ("next_act", &self.next_act),
            ("mask", &self.mask),
            ("next_mask", &self.next_mask),
            ("terminated", &self.terminated),
        ];
        columns.extend(self.discount.as_ref().map(|d| ("discount", d)));
        columns.extend(self.demo.as_ref().map(|d| ("demo", d)));
        columns.extend(self.expert.as_ref().map(|e| ("expert", e)));
        columns
    }

    /// `batch` transitions drawn uniformly with replacement using `rng`.
    pub fn sample(&self, batch: usize, rng: &mut ChaCha8Rng, device: Device) -> Batch {
        let idx: Vec<usize> = (0..batch).map(|_| rng.random_range(0..self.len)).collect();
        self.gather(&idx, device)
    }

    /// The transitions at `idx` (oldest-first positions in storage order) as a [`Batch`].
    pub fn gather(&self, idx: &[usize], device: Device) -> Batch {
        let (n, o, a) = (self.n as i64, self.obs_dim as i64, self.act_dim as i64);
        let b = idx.len() as i64;
        let take = |v: &[f32], width: usize, shape: &[i64]| {
            let mut out = Vec::with_capacity(idx.len() * width);
            for &i in idx {
                out.extend_from_slice(&v[i * width..(i + 1) * width]);
            }
            Tensor::from_slice(&out).reshape(shape).to(device)
        };
        let (no, na, nn) = (self.n * self.obs_dim, self.n * self.act_dim, self.n);
        Batch {
            obs: take(&self.obs, no, &[b, n, o]),
            act: take(&self.act, na, &[b, n, a]),
            rew: take(&self.rew, nn, &[b, n]),
            next_obs: take(&self.next_obs, no, &[b, n, o]),
            next_act: take(&self.next_act, na, &[b, n, a]),
            mask: take(&self.mask, nn, &[b, n]),
            next_mask: take(&self.next_mask, nn, &[b, n]),
            terminated: take(&self.terminated, 1, &[b]),
            discount: self.discount.as_ref().map(|d| take(d, 1, &[b])),
            demo: self.demo.as_ref().map(|d| take(d, 1, &[b])),
            expert: self.expert.as_ref().map(|e| take(e, na, &[b, n, a])),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three transitions of two agents with one-float observations and actions; the expert action is the
    /// taken one plus 10, so the two columns can be told apart.
    fn filled() -> Replay {
        let mut r = Replay::with_columns(4, 2, 1, 1, false, true);
        for k in 0..3 {
            let x = k as f32;
            r.push(&Transition {
                obs: &[x, x],
                act: &[x, -x],
                rew: &[0.0, 0.0],
                next_obs: &[x, x],
                next_act: &[0.0, 0.0],
                mask: &[1.0, 1.0],
                next_mask: &[1.0, 1.0],
                terminated: false,
                discount: 1.0,
                demo: k != 1,
                expert: &[x + 10.0, -x + 10.0],
            });
        }
        r
    }

    fn column(b: &Batch, t: impl Fn(&Batch) -> &Tensor) -> Vec<f32> {
        Vec::try_from(t(b).reshape([-1])).unwrap()
    }

    /// Demonstration flags and actions come back from a checkpoint as stored; a checkpoint from before
    /// the expert column (`guide_label`) clones toward the action taken, as such runs did.
    #[test]
    fn demonstrations_round_trip_and_older_checkpoints_clone_the_taken_action() {
        let r = filled();
        let b = r.gather(&[0, 1, 2], Device::Cpu);
        assert_eq!(column(&b, |b| b.demo.as_ref().unwrap()), vec![1.0, 0.0, 1.0]);
        assert_eq!(column(&b, |b| b.expert.as_ref().unwrap()), vec![10.0, 10.0, 11.0, 9.0, 12.0, 8.0]);

        let state: HashMap<String, Tensor> = r.to_tensors().into_iter().collect();
        let mut back = Replay::with_columns(4, 2, 1, 1, false, true);
        back.load_tensors(&state).unwrap();
        let b = back.gather(&[0, 1, 2], Device::Cpu);
        assert_eq!(column(&b, |b| b.expert.as_ref().unwrap()), vec![10.0, 10.0, 11.0, 9.0, 12.0, 8.0]);

        let mut older = state;
        older.remove("replay.expert");
        let mut back = Replay::with_columns(4, 2, 1, 1, false, true);
        back.load_tensors(&older).unwrap();
        let b = back.gather(&[0, 1, 2], Device::Cpu);
        assert_eq!(column(&b, |b| b.expert.as_ref().unwrap()), column(&b, |b| &b.act));
        assert_eq!(column(&b, |b| &b.act), vec![0.0, 0.0, 1.0, -1.0, 2.0, -2.0]);
    }
}
