//! Networks of all agents batched into one tensor per layer (`[G, in, out]`, one `baddbmm` per layer),
//! with per-agent gradient clipping, a per-agent Adam and soft target updates.
//!
//! `G` is the number of distinct networks: one per agent, or one per role with parameter sharing, in which
//! case `index` maps each of the `N` agents to its network and gradients of sharing agents are summed.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use tch::{Device, Kind, Tensor};

/// An MLP per network, all `G` networks in one set of `[G, in, out]` weights.
#[derive(Debug)]
pub struct BatchedMlp {
    /// `w[l]`: `[G, in_l, out_l]`.
    pub w: Vec<Tensor>,
    /// `b[l]`: `[G, 1, out_l]`.
    pub b: Vec<Tensor>,
    /// `[N]` agent → network, `None` when `G == N` and agent `i` uses network `i`.
    pub index: Option<Tensor>,
}

impl BatchedMlp {
    /// `G` fresh networks with layer widths `dims` (input, hidden..., output), initialised like
    /// PyTorch's `nn.Linear` (uniform ±1/√in) from `rng`, so the same seed gives the same weights.
    pub fn new(
        groups: usize,
        dims: &[usize],
        index: Option<Vec<i64>>,
        rng: &mut ChaCha8Rng,
        device: Device,
    ) -> Self {
        let mut w = Vec::new();
        let mut b = Vec::new();
        for pair in dims.windows(2) {
            let (fan_in, fan_out) = (pair[0], pair[1]);
            let bound = 1.0 / (fan_in as f32).sqrt();
            let mut uniform =
                |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-bound..bound)).collect() };
            let wv = uniform(groups * fan_in * fan_out);
            let bv = uniform(groups * fan_out);
            w.push(
                Tensor::from_slice(&wv).reshape([groups as i64, fan_in as i64, fan_out as i64]).to(device),
            );
            b.push(Tensor::from_slice(&bv).reshape([groups as i64, 1, fan_out as i64]).to(device));
        }
        let index = index.map(|i| Tensor::from_slice(&i).to(device));
        let mut net = BatchedMlp { w, b, index };
        net.set_requires_grad(true);
        net
    }

    /// Number of networks `G`.
    pub fn groups(&self) -> i64 {
        self.w[0].size()[0]
    }

    /// All parameters, weights then biases.
    pub fn params(&self) -> Vec<&Tensor> {
        self.w.iter().chain(self.b.iter()).collect()
    }

    /// All parameters, mutable.
    pub fn params_mut(&mut self) -> Vec<&mut Tensor> {
        self.w.iter_mut().chain(self.b.iter_mut()).collect()
    }

    fn set_requires_grad(&mut self, on: bool) {
        for p in self.params_mut() {
            *p = p.detach().set_requires_grad(on);
        }
    }

    /// `x: [N, B, in]` → `[N, B, out]`, ReLU between layers, none after the last.
    pub fn forward(&self, x: &Tensor) -> Tensor {
        let last = self.w.len() - 1;
        let mut h = x.shallow_clone();
        for (l, (w, b)) in self.w.iter().zip(&self.b).enumerate() {
            let (w, b) = match &self.index {
                Some(i) => (w.index_select(0, i), b.index_select(0, i)),
                None => (w.shallow_clone(), b.shallow_clone()),
            };
            h = b.baddbmm(&h, &w, 1.0, 1.0);
            if l < last {
                h = h.relu();
            }
        }
        h
    }

    /// A detached copy (target network), not requiring gradients.
    pub fn detached_copy(&self) -> BatchedMlp {
        BatchedMlp {
            w: self.w.iter().map(|t| t.detach().copy()).collect(),
            b: self.b.iter().map(|t| t.detach().copy()).collect(),
            index: self.index.as_ref().map(|i| i.shallow_clone()),
        }
    }

    /// Soft update of `self` (a target) towards `online`: θ' ← (1 − τ) θ' + τ θ.
    pub fn soft_update(&mut self, online: &BatchedMlp, tau: f64) {
        tch::no_grad(|| {
            for (t, o) in self.params_mut().into_iter().zip(online.params()) {
                let _ = t.g_mul_scalar_(1.0 - tau).g_add_(&(o * tau));
            }
        });
    }

    /// Copies network `src` of `from` into network `dst` of `self` (all layers), without gradients.
    pub fn copy_group(&mut self, dst: i64, from: &BatchedMlp, src: i64) {
        tch::no_grad(|| {
            for (t, o) in self.params_mut().into_iter().zip(from.params()) {
                t.get(dst).copy_(&o.get(src));
            }
        });
    }
}

/// Scales each network's gradients so that its global norm (over all its layers) is at most `clip`.
pub fn clip_per_network(grads: &mut [Tensor], clip: f64) {
    if clip <= 0.0 || grads.is_empty() {
        return;
    }
    let g = grads[0].size()[0];
    let sq = grads.iter().map(|t| t.square().reshape([g, -1]).sum_dim_intlist(1, false, Kind::Float)).fold(
        None::<Tensor>,
        |acc, s| {
            Some(match acc {
                Some(a) => a + s,
                None => s,
            })
        },
    );
    let Some(sq) = sq else { return };
    let scale = (sq.sqrt() + 1e-6).reciprocal().g_mul_scalar(clip).clamp_max(1.0);
    for t in grads.iter_mut() {
        let shape: Vec<i64> = std::iter::once(g).chain(std::iter::repeat_n(1, t.dim() - 1)).collect();
        *t = &*t * scale.reshape(&shape);
    }
}

/// Adam with one step count per network, so networks can be frozen (`active` = 0) or transferred
/// between slots with their optimiser state.
#[derive(Debug)]
pub struct Adam {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    /// First moments, one per parameter.
    pub m: Vec<Tensor>,
    /// Second moments, one per parameter.
    pub v: Vec<Tensor>,
    /// `[G]` steps taken by each network.
    pub step: Tensor,
}

impl Adam {
    /// Zero state for the parameters of `net`.
    pub fn new(net: &BatchedMlp, lr: f64, eps: f64) -> Adam {
        let zeros = |t: &Tensor| t.zeros_like().detach();
        let params = net.params();
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps,
            m: params.iter().map(|p| zeros(p)).collect(),
            v: params.iter().map(|p| zeros(p)).collect(),
            step: Tensor::zeros([net.groups()], (Kind::Float, params[0].device())),
        }
    }

    /// One Adam step on the networks where `active[g] == 1` (`[G]` of 0/1); the others are left as they are.
    pub fn step(&mut self, net: &mut BatchedMlp, grads: &[Tensor], active: &Tensor) {
        tch::no_grad(|| {
            self.step += active;
            let t = self.step.clamp_min(1.0);
            // Bias corrections 1 − β^t per network.
            let bc1 = (t_pow(&t, self.beta1) * -1.0) + 1.0;
            let bc2 = (t_pow(&t, self.beta2) * -1.0) + 1.0;
            for (i, p) in net.params_mut().into_iter().enumerate() {
                let g = &grads[i];
                let shape: Vec<i64> =
                    std::iter::once(-1).chain(std::iter::repeat_n(1, g.dim() - 1)).collect();
                let a = active.reshape(&shape);
                // m ← m + a(1 − β1)(g − m); v likewise: unchanged where a = 0.
                let dm = (g - &self.m[i]) * &a * (1.0 - self.beta1);
                self.m[i] += dm;
                let dv = (g.square() - &self.v[i]) * &a * (1.0 - self.beta2);
                self.v[i] += dv;
                let mhat = &self.m[i] / bc1.reshape(&shape);
                let vhat = &self.v[i] / bc2.reshape(&shape);
                let upd = mhat / (vhat.sqrt() + self.eps) * &a * self.lr;
                let _ = p.g_sub_(&upd);
            }
        });
    }
}

fn t_pow(t: &Tensor, base: f64) -> Tensor {
    // base^t = exp(t ln base)
    (t * base.ln()).exp()
}
