//! Networks of all agents batched into one tensor per layer (`[G, in, out]`, one `baddbmm` per layer),
//! with per-agent gradient clipping, a per-agent Adam and soft target updates.
//!
//! `G` is the number of distinct networks: one per agent, or one per role with parameter sharing, in which
//! case `index` maps each of the `N` agents to its network and gradients of sharing agents are summed.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use tch::{Device, Kind, Tensor};

/// An MLP per network, all `G` networks in one `[G, P]` tensor: row `g` holds every parameter of network
/// `g` (all weights layer by layer, then all biases), so optimiser steps, clipping and soft updates are a
/// handful of tensor operations whatever the depth.
#[derive(Debug)]
pub struct BatchedMlp {
    /// `[G, P]` (no autograd: the learner computes gradients by hand, [`super::backprop`]).
    pub flat: Tensor,
    /// `(in_l, out_l)` per layer.
    dims: Vec<(i64, i64)>,
    /// `[N]` agent → network, `None` when `G == N` and agent `i` uses network `i`.
    pub index: Option<Tensor>,
}

/// Views of one [`BatchedMlp`]'s layers (sharing its storage), taken once per computation so that
/// gradients can be asked for these exact tensors.
#[derive(Debug)]
pub struct Layers {
    /// `w[l]`: `[G, in_l, out_l]`.
    pub w: Vec<Tensor>,
    /// `b[l]`: `[G, 1, out_l]`.
    pub b: Vec<Tensor>,
    index: Option<Tensor>,
}

impl Layers {
    /// All parameters, weights then biases (the order of [`BatchedMlp::params`]).
    pub fn params(&self) -> Vec<&Tensor> {
        self.w.iter().chain(self.b.iter()).collect()
    }

    /// Layer `l`'s weights `[N, in, out]` and biases `[N, 1, out]`, one per agent.
    pub fn layer(&self, l: usize) -> (Tensor, Tensor) {
        match &self.index {
            Some(i) => (self.w[l].index_select(0, i), self.b[l].index_select(0, i)),
            None => (self.w[l].shallow_clone(), self.b[l].shallow_clone()),
        }
    }

    /// `x: [N, B, in]` → `[N, B, out]`, ReLU between layers, none after the last.
    pub fn forward(&self, x: &Tensor) -> Tensor {
        self.forward_t(&x.transpose(1, 2)).transpose(1, 2)
    }

    /// The same in feature-major layout, `xᵀ: [N, in, B]` → `[N, out, B]`: each layer is `Wᵀ·h + b`,
    /// one `baddbmm` whose long dimension is the batch. libtorch's CPU batched product is several times
    /// slower for a narrow output (`[B, 64] × [64, 1]`, the critics' Q) than for the transposed shape
    /// (`[1, 64] × [64, B]`), and feature-major lets the MADDPG first layer come out of one plain matrix
    /// product without a copy; so the learner computes in this layout throughout.
    pub fn forward_t(&self, xt: &Tensor) -> Tensor {
        let (w, b) = self.layer(0);
        self.forward_from_t(1, b.transpose(1, 2).baddbmm(&w.transpose(1, 2), xt, 1.0, 1.0))
    }

    /// The rest of [`Layers::forward_t`] from layer `from` on, given `pre: [N, width, B]`, the
    /// pre-activation output of layer `from − 1` (so a caller can compute the first layer its own way;
    /// overwritten: the ReLU runs in place).
    pub fn forward_from_t(&self, from: usize, pre: Tensor) -> Tensor {
        let mut h = pre;
        for l in from..self.w.len() {
            let (w, b) = self.layer(l);
            h = b.transpose(1, 2).baddbmm(&w.transpose(1, 2), &h.relu_(), 1.0, 1.0);
        }
        h
    }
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
            w.push(Tensor::from_slice(&wv).reshape([groups as i64, fan_in as i64, fan_out as i64]));
            b.push(Tensor::from_slice(&bv).reshape([groups as i64, 1, fan_out as i64]));
        }
        let index = index.map(|i| Tensor::from_slice(&i).to(device));
        BatchedMlp::from_layers(&w, &b, index, device)
    }

    /// Networks from per-layer weights `[G, in, out]` and biases `[G, 1, out]` (as checkpoints store them),
    /// not requiring gradients.
    pub fn from_layers(w: &[Tensor], b: &[Tensor], index: Option<Tensor>, device: Device) -> Self {
        let g = w[0].size()[0];
        let dims = w.iter().map(|t| (t.size()[1], t.size()[2])).collect();
        let rows: Vec<Tensor> = w.iter().chain(b).map(|t| t.detach().reshape([g, -1])).collect();
        BatchedMlp { flat: Tensor::cat(&rows, 1).to(device), dims, index }
    }

    /// Number of networks `G`.
    pub fn groups(&self) -> i64 {
        self.flat.size()[0]
    }

    /// Views of every layer into [`BatchedMlp::flat`].
    pub fn layers(&self) -> Layers {
        Layers { index: self.index.as_ref().map(|i| i.shallow_clone()), ..self.layers_of(&self.flat) }
    }

    /// Views of every layer of `flat`, any `[G', P]` tensor laid out like [`BatchedMlp::flat`] (a
    /// gradient buffer, optimiser moments), without a sharing index.
    pub fn layers_of(&self, flat: &Tensor) -> Layers {
        let g = flat.size()[0];
        let mut at = 0;
        let mut take = |shape: [i64; 3]| {
            let len = shape[1] * shape[2];
            let v = flat.narrow(1, at, len).view(shape);
            at += len;
            v
        };
        let w = self.dims.iter().map(|&(i, o)| take([g, i, o])).collect();
        let b = self.dims.iter().map(|&(_, o)| take([g, 1, o])).collect();
        Layers { w, b, index: None }
    }

    /// Every layer with one network per agent, `[N, in, out]` and `[N, 1, out]`: the views of
    /// [`BatchedMlp::layers`] without sharing, else each agent's network gathered from the shared ones
    /// (one `index_select` of [`BatchedMlp::flat`], a copy).
    pub fn agent_layers(&self) -> Layers {
        match &self.index {
            None => self.layers_of(&self.flat),
            Some(i) => self.layers_of(&self.flat.index_select(0, i)),
        }
    }

    /// Parameters per network, `P`.
    pub fn params_per_network(&self) -> i64 {
        self.flat.size()[1]
    }

    /// All parameters as views, weights then biases (the order checkpoints name them in).
    pub fn params(&self) -> Vec<Tensor> {
        let Layers { w, b, .. } = self.layers();
        w.into_iter().chain(b).collect()
    }

    /// `x: [N, B, in]` → `[N, B, out]`, ReLU between layers, none after the last.
    pub fn forward(&self, x: &Tensor) -> Tensor {
        self.layers().forward(x)
    }

    /// Networks `start..start + len` as a view sharing this storage (gradients flow back to `self`), with
    /// `index` mapping the view's agents to its networks.
    pub fn narrow(&self, start: usize, len: usize, index: Option<Tensor>) -> BatchedMlp {
        BatchedMlp { flat: self.flat.narrow(0, start as i64, len as i64), dims: self.dims.clone(), index }
    }

    /// A detached copy (target network), not requiring gradients.
    pub fn detached_copy(&self) -> BatchedMlp {
        BatchedMlp {
            flat: self.flat.detach().copy(),
            dims: self.dims.clone(),
            index: self.index.as_ref().map(|i| i.shallow_clone()),
        }
    }

    /// Soft update of `self` (a target) towards `online`: θ' ← (1 − τ) θ' + τ θ.
    pub fn soft_update(&mut self, online: &BatchedMlp, tau: f64) {
        tch::no_grad(|| {
            let _ = self.flat.lerp_(&online.flat, tau);
        });
    }

    /// Copies network `src` of `from` into network `dst` of `self` (all layers), without gradients.
    pub fn copy_group(&mut self, dst: i64, from: &BatchedMlp, src: i64) {
        tch::no_grad(|| self.flat.get(dst).copy_(&from.flat.get(src)));
    }
}

/// Scales each network's gradient `[G, P]` in place so that its global norm (over all its layers) is at
/// most `clip` (not at all for `clip <= 0`); returns the norms before clipping, `[G]`.
pub fn clip_per_network(grad: &Tensor, clip: f64) -> Tensor {
    let norm = grad.square().sum_dim_intlist(1, true, Kind::Float).sqrt();
    if clip > 0.0 {
        let scale = (&norm + 1e-6).reciprocal().g_mul_scalar(clip).clamp_max(1.0);
        let _ = grad.shallow_clone().g_mul_(&scale);
    }
    norm.squeeze_dim(1)
}

/// Adam with one step count per network, so networks can be frozen (`active` = 0) or transferred
/// between slots with their optimiser state.
#[derive(Debug)]
pub struct Adam {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    /// First moments, `[G, P]` like the network's parameters.
    pub m: Tensor,
    /// Second moments, `[G, P]`.
    pub v: Tensor,
    /// `[G]` steps taken by each network.
    pub step: Tensor,
}

impl Adam {
    /// Zero state for the parameters of `net`.
    pub fn new(net: &BatchedMlp, lr: f64, eps: f64) -> Adam {
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps,
            m: net.flat.detach().zeros_like(),
            v: net.flat.detach().zeros_like(),
            step: Tensor::zeros([net.groups()], (Kind::Float, net.flat.device())),
        }
    }

    /// One Adam step with gradient `grad: [G, P]` on the networks where `active[g] == 1` (`[G]` of 0/1);
    /// the others are left as they are.
    pub fn step(&mut self, net: &mut BatchedMlp, grad: &Tensor, active: &Tensor) {
        tch::no_grad(|| {
            self.step += active;
            let t = self.step.clamp_min(1.0);
            let a = active.unsqueeze(1);
            // Bias corrections 1 − β^t per network.
            let bc1 = ((t_pow(&t, self.beta1) * -1.0) + 1.0).unsqueeze(1);
            let bc2 = ((t_pow(&t, self.beta2) * -1.0) + 1.0).unsqueeze(1);
            // m ← m + a(1 − β1)(g − m); v likewise: unchanged where a = 0.
            let _ = self.m.lerp_tensor_(grad, &(&a * (1.0 - self.beta1)));
            let _ = self.v.lerp_tensor_(&grad.square(), &(&a * (1.0 - self.beta2)));
            // θ ← θ − a·lr·m̂ / (√v̂ + ε), m̂ = m / bc1, v̂ = v / bc2 (√v̂ = √v / √bc2).
            let mut denom = self.v.sqrt();
            let _ = denom.g_mul_(&bc2.rsqrt());
            let _ = denom.g_add_scalar_(self.eps);
            let mut update = &self.m / denom;
            let _ = update.g_mul_(&(a * self.lr / bc1));
            let _ = net.flat.g_sub_(&update);
        });
    }

    /// The moments as per-parameter views in [`BatchedMlp::params`] order (checkpoint names `m{i}`, `v{i}`).
    pub fn moments(&self, net: &BatchedMlp) -> Vec<(Tensor, Tensor)> {
        let view =
            |flat: &Tensor| BatchedMlp { flat: flat.shallow_clone(), dims: net.dims.clone(), index: None };
        view(&self.m).params().into_iter().zip(view(&self.v).params()).collect()
    }
}

fn t_pow(t: &Tensor, base: f64) -> Tensor {
    // base^t = exp(t ln base)
    (t * base.ln()).exp()
}
