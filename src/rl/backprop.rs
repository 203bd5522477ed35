//! Hand-written backward passes of the batched ReLU MLPs ([`Layers`], feature-major): the learner's
//! critic and actor gradients without an autograd graph, written straight into `[G, P]` buffers laid out
//! like [`super::nets::BatchedMlp::flat`].
//!
//! A network of `L` layers computes `z_l = W_lᵀ h_l + b_l` with `h_0` its input and `h_{l+1} = relu(z_l)`;
//! its output is `z_{L−1}`. Given `δ = ∂L/∂z_{L−1}`, the backward pass is, from the last layer down,
//! `∂L/∂W_l = h_l δᵀ`, `∂L/∂b_l = Σ_batch δ`, and `δ ← (W_l δ) ⊙ [h_l > 0]` for the layer below (the
//! same zero derivative at 0 as autograd's ReLU).

use super::nets::Layers;
use tch::{Kind, Tensor};

/// What a feature-major forward pass keeps for its backward pass.
pub struct Trace {
    /// `h_0`, the input of the first layer: `[n, in, B]`, or `[in, B]` read by all `n` networks (the
    /// MADDPG joint input); `None` where no weight gradient of the first layer is wanted.
    pub input: Option<Tensor>,
    /// `h_1 … h_{L−1}`, the ReLU outputs that feed layers `1 … L−1`, `[n, width, B]`.
    pub hidden: Vec<Tensor>,
    /// The last layer's output `z_{L−1}`, `[n, out, B]` (no activation).
    pub out: Tensor,
}

/// Layers `1 …` of `net` (one network per agent: no sharing index, see
/// [`super::nets::BatchedMlp::agent_layers`]) on `pre`, the first layer's pre-activation `[n, width, B]`
/// computed by the caller from `input` (overwritten: the ReLU runs in place); keeps what [`backward`]
/// needs.
pub fn forward_from(net: &Layers, input: Option<Tensor>, pre: Tensor) -> Trace {
    let mut hidden = Vec::with_capacity(net.w.len() - 1);
    let mut z = pre;
    for l in 1..net.w.len() {
        let h = z.relu_();
        z = net.b[l].transpose(1, 2).baddbmm(&net.w[l].transpose(1, 2), &h, 1.0, 1.0);
        hidden.push(h);
    }
    Trace { input, hidden, out: z }
}

/// The whole feature-major forward of `net` on `input: [n, in, B]`, keeping what [`backward`] needs.
pub fn forward(net: &Layers, input: Tensor) -> Trace {
    let pre = net.b[0].transpose(1, 2).baddbmm(&net.w[0].transpose(1, 2), &input, 1.0, 1.0);
    forward_from(net, Some(input), pre)
}

/// Backward pass of `net` through `trace` from `delta = ∂L/∂out` (`[n, out, B]`): with `grad` (views of
/// an `[n, P]` buffer, [`super::nets::BatchedMlp::layers`] of it), writes every layer's `∂L/∂W_l`
/// (`[n, in, out]`) and `∂L/∂b_l` there, overwriting what was there; returns `∂L/∂z_0`, the gradient
/// of the first layer's pre-activation `[n, width, B]`.
pub fn backward(net: &Layers, trace: &Trace, delta: Tensor, grad: Option<&Layers>) -> Tensor {
    let mut delta = delta;
    for l in (0..net.w.len()).rev() {
        if let Some(grad) = grad {
            let h = if l == 0 {
                let input = trace.input.as_ref().expect("a first-layer weight gradient needs the input");
                if input.dim() == 2 {
                    input.expand([delta.size()[0], -1, -1], false)
                } else {
                    input.shallow_clone()
                }
            } else {
                trace.hidden[l - 1].shallow_clone()
            };
            let _ = h.bmm_out(&grad.w[l], &delta.transpose(1, 2));
            let _ = delta.sum_intlist_out(&grad.b[l].squeeze_dim(1), [2i64].as_slice(), false, Kind::Float);
        }
        if l > 0 {
            delta = trace.hidden[l - 1].threshold_backward(&net.w[l].bmm(&delta), 0.0);
        }
    }
    delta
}
