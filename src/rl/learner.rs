//! MADDPG / DDPG for all agents at once (Sect. 3.2, Eqs. 15–16): actors on own observations, critics on
//! all observations and actions (MADDPG) or on the agent's own (DDPG), target networks, one update round.
//!
//! Read top to bottom: [`Learner::update`] (critic step, actor step, soft target updates), then the
//! losses it steps on — the critic's first layer on its input, the TD target (Eq. 16), the critic and
//! actor losses (Eq. 15, with behaviour cloning) — then the machinery that batches agents into parts
//! and runs them on threads. The two algorithms differ only in `Slice::critic_pre` and
//! `own_action_rows`.

use super::backprop;
use super::nets::{Adam, BatchedMlp, Layers, clip_per_network};
use super::replay::Batch;
use super::{Algo, Config};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use tch::{Device, Kind, Tensor};

/// A loss that is not finite: which agent, which network, at which update round.
#[derive(Debug, Clone, PartialEq)]
pub struct NonFinite {
    pub agent: usize,
    pub network: &'static str,
    pub value: f32,
}

/// The phases of one update round ([`Learner::update`]), in order.
pub const UPDATE_PHASES: [&str; 6] = [
    "batch layout (feature-major inputs, joint input)",
    "critic gradients (target actors, TD target, forward, backward)",
    "critic clip + Adam",
    "actor gradients (actor forward, critic on its actions, backward)",
    "actor clip + Adam",
    "soft target updates",
];

/// Wall seconds per phase of [`Learner::update`] ([`UPDATE_PHASES`]), summed over `rounds` rounds.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct UpdatePhases {
    pub rounds: u64,
    pub seconds: [f64; 6],
}

impl UpdatePhases {
    fn add(&mut self, laps: &[f64]) {
        self.rounds += 1;
        for (s, l) in self.seconds.iter_mut().zip(laps) {
            *s += l;
        }
    }
}

/// Laps of wall time between phases, when on (one clock read per lap); off, nothing is read.
struct PhaseClock {
    last: Option<std::time::Instant>,
    laps: Vec<f64>,
}

impl PhaseClock {
    fn new(on: bool) -> PhaseClock {
        PhaseClock { last: on.then(std::time::Instant::now), laps: Vec::new() }
    }

    fn lap(&mut self) {
        if let Some(last) = &mut self.last {
            let now = std::time::Instant::now();
            self.laps.push((now - *last).as_secs_f64());
            *last = now;
        }
    }
}

/// What one update round measured, per agent (critics) or per actor network.
#[derive(Debug)]
pub struct UpdateStats {
    /// `[N]` whether the round computed agent `i` (its part trains at least one agent, [`active_parts`]);
    /// the per-agent values below mean nothing where it is false (frozen, held: they hold NaN).
    pub computed: Vec<bool>,
    /// Mean squared TD error per agent (Eq. 16).
    pub critic_loss: Vec<f32>,
    /// Actor loss per agent (−Q plus regularisation and cloning); empty in a round without an actor step
    /// ([`Learner::update_with`]).
    pub actor_loss: Vec<f32>,
    /// Mean Q_i(S, a) over the live rows of the batch, per agent.
    pub q: Vec<f32>,
    /// Global gradient norm before clipping: per critic `[N]` / per actor network `[G]`, left on the
    /// device until read ([`UpdateStats::grad_norms`]).
    critic_grad_norm: Tensor,
    actor_grad_norm: Tensor,
}

impl UpdateStats {
    /// The pre-clip gradient norms (critics per agent, actors per network), copied to the host.
    pub fn grad_norms(&self) -> (Vec<f32>, Vec<f32>) {
        let host = |t: &Tensor| Vec::<f32>::try_from(&t.to(Device::Cpu)).unwrap_or_default();
        (host(&self.critic_grad_norm), host(&self.actor_grad_norm))
    }
}

/// Actors, critics, their targets and optimisers for `N` agents.
#[derive(Debug)]
pub struct Learner {
    pub algo: Algo,
    pub n: usize,
    pub obs_dim: usize,
    pub act_dim: usize,
    pub actor: BatchedMlp,
    pub critic: BatchedMlp,
    pub target_actor: BatchedMlp,
    pub target_critic: BatchedMlp,
    pub actor_opt: Adam,
    pub critic_opt: Adam,
    /// `[N]` agent → actor network index (critics are always one per agent).
    pub group_of: Vec<usize>,
    /// `[N]` 1.0 where the agent is trained.
    trained: Tensor,
    /// `[G]` 1.0 where the actor network is trained.
    trained_groups: Tensor,
    /// `[N, 1, 1]` true where the agent acts through its actor (trained or frozen), false where its actions
    /// come from elsewhere (scripted, random); TD targets then use the stored next actions.
    uses_actor: Tensor,
    /// Agents whose gradients are computed together (one thread each), from [`Config::update_threads`].
    parts: Vec<Part>,
    /// What an update round computes: each part narrowed to the agents it trains now
    /// ([`active_parts`]; recomputed by [`Learner::hold`]).
    active: Vec<Active>,
    /// The threads that compute the parts (none with a single part).
    workers: Workers,
    /// Wall time per phase of [`Learner::update`], summed over rounds, while profiling
    /// ([`Learner::set_profiling`]; `mrs bench --train --profile`).
    profile: Option<UpdatePhases>,
    /// Gradient buffers laid out like the networks' parameters, `[N, P]` (critics) and `[G, P]` (actors),
    /// each part writing its own rows; allocated once.
    critic_grad: Tensor,
    actor_grad: Tensor,
    gamma: f64,
    tau: f64,
    grad_clip: f64,
    actor_reg: f64,
    /// `[N]` weight of behaviour cloning on each agent's demonstrations: [`Config::guide_bc`] for the
    /// agents of [`Config::guide_roles`], 0 for the others ([`Learner::clone_only`]).
    guide_bc: Tensor,
    /// Whether any agent clones (a weight above 0).
    cloning: bool,
    /// [`Config::guide_filter`].
    filter: bool,
    pub device: Device,
}

/// How each agent acts, for the learner (the trainer maps role policies onto this).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AgentKind {
    /// Trained by this learner.
    Trained,
    /// Acts through its actor but never updated (weights from a checkpoint).
    Frozen,
    /// Acts by some other means (scripted, random).
    External,
}

/// `[G]` 1.0 for each of the `groups` actor networks that one of its agents (`group_of`) trains, from
/// the agents' `[N]` trained flags.
fn trained_networks(group_of: &[usize], groups: usize, trained: &[f32]) -> Vec<f32> {
    let mut out = vec![0f32; groups];
    for (&g, &t) in group_of.iter().zip(trained) {
        out[g] = out[g].max(t);
    }
    out
}

impl Learner {
    /// Fresh networks. `group_of[i]` is agent `i`'s network (identity without parameter sharing).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        algo: Algo,
        cfg: &Config,
        obs_dim: usize,
        act_dim: usize,
        group_of: Vec<usize>,
        kinds: &[AgentKind],
        rng: &mut ChaCha8Rng,
        device: Device,
    ) -> Learner {
        let n = group_of.len();
        let groups = group_of.iter().max().map_or(0, |g| g + 1);
        let index = if group_of.iter().enumerate().all(|(i, &g)| i == g) {
            None
        } else {
            Some(group_of.iter().map(|&g| g as i64).collect::<Vec<_>>())
        };
        let dims = |input: usize, output: usize| {
            std::iter::once(input)
                .chain(cfg.hidden.iter().copied())
                .chain(std::iter::once(output))
                .collect::<Vec<_>>()
        };
        let actor = BatchedMlp::new(groups, &dims(obs_dim, act_dim), index, rng, device);
        // Critics stay one per agent even with parameter sharing: a MADDPG critic sees the joint state
        // and could not tell which agent it evaluates.
        let critic = BatchedMlp::new(n, &dims(critic_width(algo, n, obs_dim, act_dim), 1), None, rng, device);
        let actor_opt = Adam::new(&actor, cfg.actor_lr, cfg.adam_eps);
        let critic_opt = Adam::new(&critic, cfg.critic_lr, cfg.adam_eps);
        let trained_v: Vec<f32> = kinds.iter().map(|k| f32::from(*k == AgentKind::Trained)).collect();
        let trained_g = trained_networks(&group_of, groups, &trained_v);
        let uses: Vec<u8> = kinds.iter().map(|k| u8::from(*k != AgentKind::External)).collect();
        let parts = partition(&group_of, cfg.update_parts(n));
        let active = active_parts(&parts, &group_of, &trained_v, (algo, obs_dim, act_dim), device);
        let (critic_grad, actor_grad) = (critic.flat.zeros_like(), actor.flat.zeros_like());
        Learner {
            algo,
            n,
            obs_dim,
            act_dim,
            target_actor: actor.detached_copy(),
            target_critic: critic.detached_copy(),
            actor,
            critic,
            actor_opt,
            critic_opt,
            group_of,
            trained: Tensor::from_slice(&trained_v).to(device),
            trained_groups: Tensor::from_slice(&trained_g).to(device),
            uses_actor: Tensor::from_slice(&uses).to_kind(Kind::Bool).reshape([n as i64, 1, 1]).to(device),
            workers: Workers::new(if parts.len() > 1 { parts.len() } else { 0 }),
            profile: None,
            critic_grad,
            actor_grad,
            parts,
            active,
            gamma: cfg.gamma,
            tau: cfg.tau,
            grad_clip: cfg.grad_clip,
            actor_reg: cfg.actor_reg,
            guide_bc: Tensor::full([n as i64], cfg.guide_bc, (Kind::Float, device)),
            cloning: cfg.guide_bc > 0.0,
            filter: cfg.guide_filter,
            device,
        }
    }

    /// Behaviour cloning ([`Config::guide_bc`]) only for the agents where `cloned[i]` holds
    /// ([`Config::guide_roles`]); the others learn from their critics alone.
    pub fn clone_only(&mut self, cloned: &[bool], guide_bc: f64) {
        let w: Vec<f32> = cloned.iter().map(|&c| if c { guide_bc as f32 } else { 0.0 }).collect();
        self.cloning = guide_bc > 0.0 && cloned.iter().any(|&c| c);
        self.guide_bc = Tensor::from_slice(&w).to(self.device);
    }

    /// Deterministic actions `[B, N, A]` in −1..1 for observations `[B, N, O]` (one batched forward).
    pub fn act(&self, obs: &Tensor) -> Tensor {
        self.act_with(&self.actor, obs)
    }

    /// [`Learner::act`] through other actor networks laid out like this learner's (a snapshot of them,
    /// [`super::pool`]).
    pub fn act_with(&self, actor: &BatchedMlp, obs: &Tensor) -> Tensor {
        tch::no_grad(|| actor.forward(&obs.transpose(0, 1)).tanh().transpose(0, 1))
    }

    /// Starts (`true`, from zero) or stops timing the phases of [`Learner::update`]. The phases are
    /// timed with two clock reads each; CPU tensor operations finish before they return, so the laps are
    /// the phases' wall time (on a GPU they would time the launches).
    pub fn set_profiling(&mut self, on: bool) {
        self.profile = on.then(UpdatePhases::default);
    }

    /// The phase times summed since [`Learner::set_profiling`] turned profiling on.
    pub fn phases(&self) -> Option<UpdatePhases> {
        self.profile.clone()
    }

    /// Stops training the agents where `hold[i]` is true (their critics and, once no trained agent
    /// shares it, their actor network keep their weights from here on); the others train as before.
    pub fn hold(&mut self, hold: &[bool]) {
        let keep: Vec<f32> = Vec::<f32>::try_from(&self.trained.to(Device::Cpu))
            .expect("a float vector")
            .iter()
            .zip(hold)
            .map(|(&t, &h)| if h { 0.0 } else { t })
            .collect();
        let groups = trained_networks(&self.group_of, self.actor.groups() as usize, &keep);
        let device = self.trained.device();
        self.active =
            active_parts(&self.parts, &self.group_of, &keep, (self.algo, self.obs_dim, self.act_dim), device);
        self.trained = Tensor::from_slice(&keep).to(device);
        self.trained_groups = Tensor::from_slice(&groups).to(device);
    }

    /// One update round for every trained agent on `batch`: critics, then actors on the stepped critics
    /// (Eq. 15), then soft targets. The agents' gradients are computed per [`Part`], each part on its own
    /// thread (one libtorch thread each) when there are several; optimiser steps and soft updates then run
    /// once over all networks, so no tensor is modified while another thread still reads it. Gradients
    /// come from hand-written backward passes ([`backprop`]) into preallocated buffers, without an
    /// autograd graph.
    pub fn update(&mut self, batch: &Batch) -> Result<UpdateStats, NonFinite> {
        self.update_with(batch, true)
    }

    /// [`Learner::update`], with the actor step and the target actors' soft update only where
    /// `actor_step` holds (TD3's delayed policy update, [`super::config::Config::actor_every`]): the
    /// critics learn every round. A round without it reports no actor losses and zero actor gradient
    /// norms.
    pub fn update_with(&mut self, batch: &Batch, actor_step: bool) -> Result<UpdateStats, NonFinite> {
        let slices = |l: &Learner| (0..l.active.len()).map(|k| l.slice(k)).collect::<Vec<_>>();
        let mut clock = PhaseClock::new(self.profile.is_some());
        let batch = Inputs::new(batch);
        clock.lap();
        let critic = self.in_parts(slices(self), &batch, Slice::critic_grads)?;
        clock.lap();
        let critic_grad_norm = clip_per_network(&self.critic_grad, self.grad_clip);
        self.critic_opt.step(&mut self.critic, &self.critic_grad, &self.trained);
        clock.lap();

        let (actor_loss, actor_grad_norm) = if actor_step {
            let actor = self.in_parts(slices(self), &batch, Slice::actor_grads)?;
            clock.lap();
            let actor_grad_norm = clip_per_network(&self.actor_grad, self.grad_clip);
            self.actor_opt.step(&mut self.actor, &self.actor_grad, &self.trained_groups);
            clock.lap();
            (self.per_agent(&actor, 0), actor_grad_norm)
        } else {
            clock.lap();
            clock.lap();
            (Vec::new(), Tensor::zeros([self.actor.groups()], (Kind::Float, self.device)))
        };

        self.target_critic.soft_update(&self.critic, self.tau);
        if actor_step {
            self.target_actor.soft_update(&self.actor, self.tau);
        }
        clock.lap();
        if let Some(p) = &mut self.profile {
            p.add(&clock.laps);
        }
        // Critic parts report each agent's loss, then its mean Q.
        let (critic_loss, q) = (self.per_agent(&critic, 0), self.per_agent(&critic, 1));
        let mut computed = vec![false; self.n];
        for a in &self.active {
            computed[a.part.agents.clone()].fill(true);
        }
        Ok(UpdateStats { computed, critic_loss, actor_loss, q, critic_grad_norm, actor_grad_norm })
    }
}

// The losses (Eqs. 15–16), computed per part of the agents ([`Slice`]); the batching machinery that
// feeds them (parts, worker threads, views of the batch) follows below.

impl Slice {
    fn part(&self, t: &Tensor) -> Tensor {
        t.narrow(0, self.a0 as i64, self.n as i64)
    }

    /// The input of the part's critics' first layer and its pre-activation `[n, H, B]` (feature-major).
    /// DDPG: agent `i`'s own observation and action (`[n, O + A, B]`) through its own weights (one
    /// `baddbmm`). MADDPG: every critic reads the same joint input `[S, a_1..a_N]` (`joint: [N·(O + A),
    /// B]`), returned as it is, and multiplied by every critic's weights without copies of it. This and
    /// [`own_action_rows`] are the only places where MADDPG and DDPG differ.
    fn critic_pre(
        &self,
        net: &Layers,
        own_obs: &Tensor,
        own_act: &Tensor,
        joint: &Tensor,
    ) -> (Tensor, Tensor) {
        let (wt, bt) = (net.w[0].transpose(1, 2), net.b[0].transpose(1, 2));
        match self.algo {
            Algo::Ddpg => {
                let x = Tensor::cat(&[own_obs, own_act], 1);
                let pre = bt.baddbmm(&wt, &x, 1.0, 1.0);
                (x, pre)
            }
            Algo::Maddpg => {
                // One `[n·H, K] × [K, B]` product for all the part's critics: a batched product over the
                // joint input expanded `n` times packs it `n` times. The same bits; the product alone
                // takes 1,140 against 1,384 µs at batch 1024 on two threads (the whole round's gain is
                // within the noise, README). The weights' transposed view is copied into that shape
                // (`n·H·K` floats).
                let (n, width) = (self.n as i64, wt.size()[1]);
                let pre = bt.reshape([n * width, 1]).addmm(&wt.reshape([n * width, -1]), joint);
                (joint.shallow_clone(), pre.reshape([n, width, -1]))
            }
        }
    }

    /// The TD target y = r + γ (1 − terminated) m' Q'(S', a') of the part's agents (Eq. 16), `[n, B]`,
    /// a' from the target actors (the stored next action for agents that do not act through an actor).
    fn td_target(&self, x: &Inputs) -> Tensor {
        let own_next = self.target_actor_all.agent_layers().forward_t(&x.next_obs).tanh();
        let a_next = own_next.where_self(&self.uses_actor_all, &x.next_act) * x.next_mask.unsqueeze(1);
        let joint_next = match self.algo {
            Algo::Maddpg => Tensor::cat(&[&x.joint_next_obs, &a_next.reshape([-1, a_next.size()[2]])], 0),
            Algo::Ddpg => Tensor::new(),
        };
        let target = self.target_critic.layers();
        let (_, pre) = self.critic_pre(&target, &self.part(&x.next_obs), &self.part(&a_next), &joint_next);
        let q_next = target.forward_from_t(1, pre).squeeze_dim(1);
        let (rew, next_mask) = (self.part(&x.rew), self.part(&x.next_mask));
        td_target(&rew, &q_next, &x.terminated, &next_mask, self.gamma, x.discount.as_ref())
    }

    /// Critic gradients, written into the part's rows of the critic gradient buffer, and losses: masked
    /// mean squared TD error per agent against [`Slice::td_target`] (Eq. 16), then the mean Q values.
    /// With L = Σ_i trained_i · loss_i, ∂L/∂Q_i = 2 trained_i m_i (Q_i − y_i) / live_i, back-propagated
    /// by [`backprop::backward`].
    fn critic_grads(&self, x: &Inputs) -> Result<Vec<f32>, NonFinite> {
        tch::no_grad(|| {
            let mask = self.part(&x.mask);
            let live = mask.sum_dim_intlist(1, false, Kind::Float).clamp_min(1.0);
            let y = self.td_target(x);
            let critic = self.critic.layers();
            let (input, pre) = self.critic_pre(&critic, &self.part(&x.obs), &self.part(&x.act), &x.joint);
            let trace = backprop::forward_from(&critic, Some(input), pre);
            let q = trace.out.squeeze_dim(1);
            let err = (&q - &y) * &mask;
            let q_mean = (&q * &mask).sum_dim_intlist(1, false, Kind::Float) / &live;
            let loss = ((q - y).square() * &mask).sum_dim_intlist(1, false, Kind::Float) / &live;
            // One copy to the host: the losses (checked), then the mean Q values.
            // (A non-finite Q makes its loss non-finite, so the first bad value found is a loss.)
            let values = check_finite(&Tensor::cat(&[&loss, &q_mean], 0), "critic", self.a0)?;
            let scale = (&self.trained / &live * 2.0).unsqueeze(1);
            let delta = (err * scale).unsqueeze(1);
            let grad = self.critic.layers_of(&self.critic_grad);
            let _ = backprop::backward(&critic, &trace, delta, Some(&grad));
            Ok(values)
        })
    }

    /// Actor gradients, written into the part's rows of the actor gradient buffer, and losses: maximise
    /// Q_i with agent i's action from its actor and the others' from the batch. Critic i's first layer on
    /// that input is its first layer on the batch plus (π_i − a_i) through the rows that read agent i's
    /// own action: the joint part is computed once. The loss of agent i, divided by its live rows, is
    /// −Σ m Q_i(π_i) + actor_reg Σ m mean(pre²) (+ cloning, below), with π_i = tanh(pre) m; its gradient
    /// runs back through the critic to π_i (no critic weight gradients), then through the actor.
    fn actor_grads(&self, x: &Inputs) -> Result<Vec<f32>, NonFinite> {
        tch::no_grad(|| {
            let (obs, act, mask) = (self.part(&x.obs), self.part(&x.act), self.part(&x.mask));
            let live = mask.sum_dim_intlist(1, false, Kind::Float).clamp_min(1.0);
            let m = mask.unsqueeze(1);
            let actor = self.actor.agent_layers();
            let trace = backprop::forward(&actor, obs.shallow_clone());
            let pre = &trace.out;
            let t = pre.tanh();
            let pi = &t * &m;
            let critic = self.critic.layers();
            // [n, A, H]: critic i's first-layer weights on agent i's own action (a strided view).
            let (row, step) = self.own_action_rows;
            let w0 = &critic.w[0];
            let (size, stride) = (w0.size(), w0.stride());
            let own_w = w0.narrow(1, row, self.act_dim as i64).as_strided(
                [self.n as i64, self.act_dim as i64, size[2]],
                [stride[0] + step * stride[1], stride[1], stride[2]],
                None,
            );
            let own_wt = own_w.transpose(1, 2);
            let (_, batch_pre) = self.critic_pre(&critic, &obs, &act, &x.joint);
            let q_trace =
                backprop::forward_from(&critic, None, batch_pre.baddbmm(&own_wt, &(&pi - &act), 1.0, 1.0));
            let q_pi = q_trace.out.squeeze_dim(1);
            let reg =
                (pre.square().mean_dim(1, false, Kind::Float) * &mask).sum_dim_intlist(1, false, Kind::Float);
            let mut loss = -(&q_pi * &mask).sum_dim_intlist(1, false, Kind::Float) + reg * self.actor_reg;
            // ∂L/∂π_i from cloning, per unit of trained_i / live_i.
            let mut d_pi_bc = None;
            if let (Some(demo), Some(expert), true) = (&x.demo, &x.expert, self.cloning) {
                // Behaviour cloning on demonstrations, where the critic rates the demonstrated action ā_i above
                // the actor's own (the Q filter of Nair et al. 2018): ‖π_i(o) − ā_i‖² weighted by `guide_bc`.
                let expert = self.part(expert);
                let keep = if self.filter {
                    let q_expert = critic
                        .forward_from_t(1, batch_pre.baddbmm(&own_wt, &(&expert - &act), 1.0, 1.0))
                        .squeeze_dim(1);
                    q_expert.gt_tensor(&q_pi).to_kind(Kind::Float) * demo.unsqueeze(0) * &mask
                } else {
                    demo.unsqueeze(0) * &mask
                };
                let diff = &pi - &expert;
                let bc = diff.square().sum_dim_intlist(1, false, Kind::Float) * &keep;
                loss += bc.sum_dim_intlist(1, false, Kind::Float) * &self.guide_bc;
                d_pi_bc = Some(diff * (keep * self.guide_bc.unsqueeze(1) * 2.0).unsqueeze(1));
            }
            let loss = loss / &live;
            let values = check_finite(&loss, "actor", self.a0)?;
            // ∂L/∂Q_i = −trained_i m_i / live_i.
            let scale = (&self.trained / &live).unsqueeze(1).unsqueeze(2);
            let d_q = -(&m * &scale);
            let d_z0 = backprop::backward(&critic, &q_trace, d_q, None);
            let mut d_pi = own_w.bmm(&d_z0);
            if let Some(d) = d_pi_bc {
                d_pi += d * &scale;
            }
            // π = tanh(pre) m; the regulariser adds actor_reg · 2 pre / A per live row.
            let d_pre = d_pi * (t.square().g_mul_scalar(-1.0) + 1.0) * &m
                + pre * (&m * &scale * (2.0 * self.actor_reg / self.act_dim as f64));
            match &self.actor.index {
                None => {
                    let _ = backprop::backward(
                        &actor,
                        &trace,
                        d_pre,
                        Some(&self.actor.layers_of(&self.actor_grad)),
                    );
                }
                Some(index) => {
                    // Agents sharing a network: per-agent gradients, summed into it.
                    let per_agent = Tensor::zeros(
                        [self.n as i64, self.actor.params_per_network()],
                        (Kind::Float, obs.device()),
                    );
                    let _ =
                        backprop::backward(&actor, &trace, d_pre, Some(&self.actor.layers_of(&per_agent)));
                    let _ = self.actor_grad.shallow_clone().zero_().index_add_(0, index, &per_agent);
                }
            }
            Ok(values)
        })
    }
}

/// Critic input width: own observation and action (DDPG) or all of them (MADDPG).
pub fn critic_width(algo: Algo, n: usize, obs_dim: usize, act_dim: usize) -> usize {
    match algo {
        Algo::Ddpg => obs_dim + act_dim,
        Algo::Maddpg => n * (obs_dim + act_dim),
    }
}

/// The TD target of Eq. 16, `[N, B]`: `y = r + γ · (1 − terminated) · m' · Q'`. Only terminated
/// transitions cut the bootstrap (truncated ones keep it); `next_mask` (`m'`) also cuts it for an agent
/// that is no longer live in `S'` (destroyed this step), whose future is empty. With n-step returns
/// `discount` (`[B]`) replaces γ per transition (γᵐ, `r` then the discounted sum of m rewards).
pub fn td_target(
    rew: &Tensor,
    q_next: &Tensor,
    terminated: &Tensor,
    next_mask: &Tensor,
    gamma: f64,
    discount: Option<&Tensor>,
) -> Tensor {
    let cont = (terminated.ones_like() - terminated).unsqueeze(0) * next_mask;
    match discount {
        None => rew + cont * q_next * gamma,
        Some(d) => rew + cont * q_next * d.unsqueeze(0),
    }
}

/// The per-agent loss values; agent `first + i` for entry `i`.
fn check_finite(loss: &Tensor, network: &'static str, first: usize) -> Result<Vec<f32>, NonFinite> {
    let values: Vec<f32> = Vec::try_from(&loss.detach().to(Device::Cpu)).unwrap_or_default();
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(NonFinite { agent: first + i, network, value: values[i] }),
        None => Ok(values),
    }
}

impl Learner {
    /// Runs `step` for every part (in parallel when there are several), each writing its gradients into
    /// its rows of the learner's gradient buffers, and gathers the losses in agent order.
    fn in_parts(&self, slices: Vec<Slice>, batch: &Inputs, step: PartStep) -> Result<Gathered, NonFinite> {
        let results: Vec<PartResult> = if slices.len() == 1 {
            vec![step(&slices[0], batch)]
        } else {
            let jobs = slices.into_iter().map(|slice| {
                let batch = batch.shallow_clone();
                Box::new(move || step(&slice, &batch)) as Job
            });
            self.workers.run(jobs.collect())
        };
        let mut out = Gathered { values: Vec::new() };
        for r in results {
            out.values.push(r?);
        }
        Ok(out)
    }

    /// Entry `which` of each active part's values, `[values of its agents…]` per block, spread over all
    /// `N` agents: NaN for the agents no part computed this round (frozen, held).
    fn per_agent(&self, out: &Gathered, which: usize) -> Vec<f32> {
        let mut v = vec![f32::NAN; self.n];
        for (a, chunk) in self.active.iter().zip(out.chunks()) {
            let na = a.part.agents.len();
            v[a.part.agents.clone()].copy_from_slice(&chunk[which * na..(which + 1) * na]);
        }
        v
    }

    /// Views of everything part `k`'s update reads (Send: plain tensor handles sharing this learner's
    /// storage).
    fn slice(&self, k: usize) -> Slice {
        let Active { part, index, rows } = &self.active[k];
        let (a0, na) = (part.agents.start, part.agents.len());
        Slice {
            algo: self.algo,
            a0,
            n: na,
            act_dim: self.act_dim,
            actor: self.actor.narrow(
                part.groups.start,
                part.groups.len(),
                index.as_ref().map(|i| i.shallow_clone()),
            ),
            critic: self.critic.narrow(a0, na, None),
            critic_grad: self.critic_grad.narrow(0, a0 as i64, na as i64),
            actor_grad: self.actor_grad.narrow(0, part.groups.start as i64, part.groups.len() as i64),
            target_actor_all: self.target_actor.narrow(
                0,
                self.target_actor.groups() as usize,
                self.target_actor.index.as_ref().map(|i| i.shallow_clone()),
            ),
            target_critic: self.target_critic.narrow(a0, na, None),
            trained: self.trained.narrow(0, a0 as i64, na as i64),
            uses_actor_all: self.uses_actor.shallow_clone(),
            own_action_rows: *rows,
            gamma: self.gamma,
            actor_reg: self.actor_reg,
            guide_bc: self.guide_bc.narrow(0, a0 as i64, na as i64),
            cloning: self.cloning,
            filter: self.filter,
        }
    }

    /// Every tensor of the learner by name (networks, targets, optimiser state), for checkpoints: per
    /// layer `{net}.w{l}` `[G, in, out]` and `{net}.b{l}` `[G, 1, out]`, Adam moments `{opt}.m{i}` and
    /// `{opt}.v{i}` per parameter (weights then biases) and `{opt}.step` `[G]`. The tensors are views
    /// sharing the learner's storage.
    fn views(&self) -> Vec<(String, Tensor)> {
        let mut out = Vec::new();
        for (prefix, net) in [
            ("actor", &self.actor),
            ("critic", &self.critic),
            ("target_actor", &self.target_actor),
            ("target_critic", &self.target_critic),
        ] {
            let layers = net.layers();
            for (l, (w, b)) in layers.w.iter().zip(&layers.b).enumerate() {
                out.push((format!("{prefix}.w{l}"), w.detach()));
                out.push((format!("{prefix}.b{l}"), b.detach()));
            }
        }
        for (prefix, opt, net) in
            [("actor_opt", &self.actor_opt, &self.actor), ("critic_opt", &self.critic_opt, &self.critic)]
        {
            for (i, (m, v)) in opt.moments(net).into_iter().enumerate() {
                out.push((format!("{prefix}.m{i}"), m));
                out.push((format!("{prefix}.v{i}"), v));
            }
            out.push((format!("{prefix}.step"), opt.step.shallow_clone()));
        }
        out
    }

    /// Every tensor of the learner by name (see [`Learner::views`]), as contiguous copies for checkpoints.
    pub fn state(&self) -> Vec<(String, Tensor)> {
        self.views().into_iter().map(|(k, t)| (k, t.contiguous())).collect()
    }

    /// Restores every tensor from `state` (exact resume). Shapes must match.
    pub fn load_state(&mut self, state: &HashMap<String, Tensor>) -> anyhow::Result<()> {
        let device = self.device;
        tch::no_grad(|| {
            for (name, mut t) in self.views() {
                let src =
                    state.get(&name).ok_or_else(|| anyhow::anyhow!("checkpoint lacks tensor `{name}`"))?;
                if src.size() != t.size() {
                    anyhow::bail!(
                        "checkpoint tensor `{name}` has shape {:?}, expected {:?}",
                        src.size(),
                        t.size()
                    );
                }
                t.copy_(&src.to(device));
            }
            Ok(())
        })
    }

    /// Transfers networks, targets and optimiser state from a previous learner's `state` (Eq. 20): agent
    /// `i` takes agent `j`'s where `map[i] == Some(j)`; `None` keeps agent `i` fresh. `src_group_of` is the
    /// source's agent → network map. With `only_actor`, only the actor and its target are copied.
    pub fn transfer(
        &mut self,
        state: &HashMap<String, Tensor>,
        src_group_of: &[usize],
        map: &[Option<usize>],
        only_actor: bool,
    ) -> anyhow::Result<()> {
        anyhow::ensure!(map.len() == self.n, "agent map has {} entries for {} agents", map.len(), self.n);
        let group_of = self.group_of.clone();
        let device = self.device;
        tch::no_grad(|| {
            for (name, t) in self.views() {
                if only_actor && !(name.starts_with("actor.") || name.starts_with("target_actor.")) {
                    continue;
                }
                let src =
                    state.get(&name).ok_or_else(|| anyhow::anyhow!("source checkpoint lacks `{name}`"))?;
                if src.size()[1..] != t.size()[1..] {
                    anyhow::bail!(
                        "cannot transfer `{name}`: source shape {:?}, this layout needs {:?} (use a shared SlotLayout)",
                        src.size(),
                        t.size()
                    );
                }
                for (i, j) in map.iter().enumerate() {
                    if let Some(j) = *j {
                        let sg = *src_group_of.get(j).ok_or_else(|| {
                            anyhow::anyhow!("agent map names source agent {j}, which does not exist")
                        })?;
                        t.get(group_of[i] as i64).copy_(&src.get(sg as i64).to(device));
                    }
                }
            }
            Ok(())
        })
    }
}

/// A contiguous range of agents updated together, on one thread: their critics, and exactly the actor
/// networks `groups` they use (agents sharing an actor are never split).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Part {
    pub agents: std::ops::Range<usize>,
    pub groups: std::ops::Range<usize>,
}

/// Splits agents (`group_of[i]`: agent `i`'s actor network) into at most `k` contiguous parts of
/// near-equal size, cutting only where every network before the cut is below every network after it.
pub fn partition(group_of: &[usize], k: usize) -> Vec<Part> {
    let n = group_of.len();
    let valid = |c: usize| group_of[..c].iter().max() < group_of[c..].iter().min();
    let mut cuts = vec![0];
    for p in 1..k.max(1) {
        let last = *cuts.last().unwrap_or(&0);
        let ideal = p * n / k;
        if let Some(c) = (last + 1..n).filter(|&c| valid(c)).min_by_key(|&c| c.abs_diff(ideal)) {
            cuts.push(c);
        }
    }
    cuts.push(n);
    cuts.windows(2)
        .filter(|w| w[0] < w[1])
        .map(|w| {
            let gs = &group_of[w[0]..w[1]];
            let (lo, hi) = (gs.iter().min().copied().unwrap_or(0), gs.iter().max().map_or(0, |g| g + 1));
            Part { agents: w[0]..w[1], groups: lo..hi }
        })
        .collect()
}

/// One part of an update round as it runs now: the agents it computes (a [`Part`] narrowed to the hull
/// of its trained agents), their actor-network index relative to the first of its networks
/// ([`BatchedMlp::index`], `None` for the identity) and [`own_action_rows`].
#[derive(Debug)]
struct Active {
    part: Part,
    index: Option<Tensor>,
    rows: (i64, i64),
}

/// Each part narrowed to the agents it trains (`trained[i] > 0`): from its first trained agent to its
/// last (an untrained one between them is computed and weighted 0, as before), with the actor networks
/// those agents use; a part that trains none is left out. A round then spends nothing on frozen or held
/// agents (a best response's frozen predators, the opponents of a `finish_teams` stretch), whose
/// gradients would be weighted 0; the trained agents' gradients are the same computation.
fn active_parts(
    parts: &[Part],
    group_of: &[usize],
    trained: &[f32],
    (algo, obs_dim, act_dim): (Algo, usize, usize),
    device: Device,
) -> Vec<Active> {
    let n = group_of.len();
    parts
        .iter()
        .filter_map(|p| {
            let on: Vec<usize> = p.agents.clone().filter(|&i| trained[i] > 0.0).collect();
            let agents = *on.first()?..on.last()? + 1;
            let gs = &group_of[agents.clone()];
            let groups = gs.iter().min().copied().unwrap_or(0)..gs.iter().max().map_or(0, |g| g + 1);
            let local: Vec<i64> = gs.iter().map(|&g| (g - groups.start) as i64).collect();
            let index = (!local.iter().enumerate().all(|(i, &g)| i as i64 == g))
                .then(|| Tensor::from_slice(&local).to(device));
            let rows = own_action_rows(algo, n, agents.clone(), obs_dim, act_dim);
            Some(Active { part: Part { agents, groups }, index, rows })
        })
        .collect()
}

/// Where agent `i`'s own action enters critic `i`'s input, for the agents of a part: `(row, step)`, the
/// input row of the part's first agent `a0` and how far it moves from one agent to the next: row
/// `N·O + i·A` of the joint input (MADDPG), row `O` for every agent (DDPG).
fn own_action_rows(algo: Algo, n: usize, agents: std::ops::Range<usize>, o: usize, a: usize) -> (i64, i64) {
    match algo {
        Algo::Maddpg => ((n * o + agents.start * a) as i64, a as i64),
        Algo::Ddpg => (o as i64, 0),
    }
}

/// One part's gradient computation: writes the part's gradients, returns its per-agent losses.
type PartStep = fn(&Slice, &Inputs) -> PartResult;
type PartResult = Result<Vec<f32>, NonFinite>;
type Job = Box<dyn FnOnce() -> PartResult + Send>;

/// Long-lived threads, one per part, each with one libtorch (OpenMP, MKL) thread: created once per learner,
/// so the per-thread state libtorch and MKL build on first use is built once, not every round.
struct Workers {
    jobs: Vec<std::sync::mpsc::Sender<Job>>,
    results: Vec<std::sync::mpsc::Receiver<PartResult>>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl Workers {
    fn new(n: usize) -> Workers {
        let mut w = Workers { jobs: Vec::new(), results: Vec::new(), threads: Vec::new() };
        for _ in 0..n {
            let (job_tx, job_rx) = std::sync::mpsc::channel::<Job>();
            let (res_tx, res_rx) = std::sync::mpsc::channel();
            w.threads.push(std::thread::spawn(move || {
                tch::set_num_threads(1);
                for job in job_rx {
                    if res_tx.send(job()).is_err() {
                        break;
                    }
                }
            }));
            w.jobs.push(job_tx);
            w.results.push(res_rx);
        }
        w
    }

    /// Runs job `i` on thread `i` and returns the results in order.
    /// Runs job `k` on thread `k`; fewer jobs than threads (a part that trains nothing now) leave the
    /// last threads idle.
    fn run(&self, jobs: Vec<Job>) -> Vec<PartResult> {
        let k = jobs.len();
        for (tx, job) in self.jobs.iter().zip(jobs) {
            tx.send(job).expect("update worker thread is gone");
        }
        self.results.iter().take(k).map(|rx| rx.recv().expect("update worker thread panicked")).collect()
    }
}

impl Drop for Workers {
    fn drop(&mut self) {
        self.jobs.clear();
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl std::fmt::Debug for Workers {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Workers({})", self.threads.len())
    }
}

/// Per-agent losses, in agent order.
struct Gathered {
    /// Per part, in agent order: what its step reported (losses, then for critics the mean Q values).
    values: Vec<Vec<f32>>,
}

impl Gathered {
    fn chunks(&self) -> impl Iterator<Item = &[f32]> {
        self.values.iter().map(Vec::as_slice)
    }
}

/// What one part's gradient computation reads: views of the learner's networks for agents
/// `a0..a0 + n` (all target actors, whose actions every critic needs).
struct Slice {
    algo: Algo,
    a0: usize,
    n: usize,
    act_dim: usize,
    actor: BatchedMlp,
    critic: BatchedMlp,
    /// The part's rows of the learner's gradient buffers (critics `[n, P]`, actor networks).
    critic_grad: Tensor,
    actor_grad: Tensor,
    target_actor_all: BatchedMlp,
    target_critic: BatchedMlp,
    /// `[n]` 1.0 where the agent is trained.
    trained: Tensor,
    /// `[N, 1, 1]`, see [`Learner`].
    uses_actor_all: Tensor,
    /// [`own_action_rows`] of the part.
    own_action_rows: (i64, i64),
    gamma: f64,
    actor_reg: f64,
    /// `[n]` per-agent cloning weight, see [`Learner`].
    guide_bc: Tensor,
    cloning: bool,
    /// [`Config::guide_filter`].
    filter: bool,
}

/// A batch in the learner's feature-major layout (see [`Layers::forward_t`]), computed once per round
/// and shared by all parts.
struct Inputs {
    /// `[N, O, B]`, `[N, A, B]`, `[N, O, B]`, `[N, A, B]`.
    obs: Tensor,
    act: Tensor,
    next_obs: Tensor,
    next_act: Tensor,
    /// `[N·(O + A), B]` the joint input `[S, a_1..a_N]` of MADDPG critics, `[N·O, B]` the joint next
    /// observation.
    joint: Tensor,
    joint_next_obs: Tensor,
    /// `[N, B]`.
    rew: Tensor,
    mask: Tensor,
    next_mask: Tensor,
    /// `[B]` 1.0 where terminated.
    terminated: Tensor,
    /// `[B]` γᵐ per transition (n-step returns), `None` for one-step.
    discount: Option<Tensor>,
    /// `[B]` 1.0 on demonstrations (`guide_bc`), `None` without.
    demo: Option<Tensor>,
    /// `[N, A, B]` the demonstrated actions, with `demo`.
    expert: Option<Tensor>,
}

impl Inputs {
    fn new(batch: &Batch) -> Inputs {
        let agent_major = |t: &Tensor| t.permute([1, 2, 0]).contiguous();
        // Observations and actions copied once, into the joint input; `obs` and `act` are views of it.
        let (size, a) = (batch.obs.size(), batch.act.size()[2]);
        let (b, n, o) = (size[0], size[1], size[2]);
        let joint = Tensor::empty([n * (o + a), b], (batch.obs.kind(), batch.obs.device()));
        let (obs, act) =
            (joint.narrow(0, 0, n * o).view([n, o, b]), joint.narrow(0, n * o, n * a).view([n, a, b]));
        obs.shallow_clone().copy_(&batch.obs.permute([1, 2, 0]));
        act.shallow_clone().copy_(&batch.act.permute([1, 2, 0]));
        let next_obs = agent_major(&batch.next_obs);
        Inputs {
            joint,
            joint_next_obs: next_obs.reshape([n * o, b]),
            obs,
            act,
            next_obs,
            next_act: batch.next_act.permute([1, 2, 0]),
            rew: batch.rew.transpose(0, 1),
            mask: batch.mask.transpose(0, 1),
            next_mask: batch.next_mask.transpose(0, 1),
            terminated: batch.terminated.shallow_clone(),
            discount: batch.discount.as_ref().map(Tensor::shallow_clone),
            demo: batch.demo.as_ref().map(Tensor::shallow_clone),
            expert: batch.expert.as_ref().map(agent_major),
        }
    }

    /// Another handle on the same tensors (to hand to another thread).
    fn shallow_clone(&self) -> Inputs {
        Inputs {
            obs: self.obs.shallow_clone(),
            act: self.act.shallow_clone(),
            next_obs: self.next_obs.shallow_clone(),
            next_act: self.next_act.shallow_clone(),
            joint: self.joint.shallow_clone(),
            joint_next_obs: self.joint_next_obs.shallow_clone(),
            rew: self.rew.shallow_clone(),
            mask: self.mask.shallow_clone(),
            next_mask: self.next_mask.shallow_clone(),
            terminated: self.terminated.shallow_clone(),
            discount: self.discount.as_ref().map(Tensor::shallow_clone),
            demo: self.demo.as_ref().map(Tensor::shallow_clone),
            expert: self.expert.as_ref().map(Tensor::shallow_clone),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::replay::{Replay, Transition};
    use rand::SeedableRng;

    fn t(v: &[f32], shape: &[i64]) -> Tensor {
        Tensor::from_slice(v).reshape(shape)
    }

    /// Hand-computed: γ = 0.5; env 1 terminated (no bootstrap for anyone); agent 1 dead in env 2's `S'`.
    #[test]
    fn td_target_masks_terminals_and_dead_agents_but_not_truncations() {
        let rew = t(&[1., 2., 3., 0., 0., 0.], &[2, 3]);
        let q_next = t(&[10., 10., 10., 5., 5., 5.], &[2, 3]);
        let terminated = t(&[0., 1., 0.], &[3]);
        let next_mask = t(&[1., 1., 1., 1., 1., 0.], &[2, 3]);
        let y = td_target(&rew, &q_next, &terminated, &next_mask, 0.5, None);
        let y: Vec<f32> = Vec::try_from(&y.view(-1)).unwrap();
        assert_eq!(y, vec![6., 2., 8., 2.5, 0., 0.]);
    }

    /// Hand-computed n-step targets: per-transition discounts 0.25 (two steps at γ = 0.5), 0.5 (the
    /// episode ended one step on, truncated) and 0.125 replace γ; termination and dead agents still cut.
    #[test]
    fn td_target_uses_each_transitions_discount() {
        let rew = t(&[1., 2., 3., 0., 0., 0.], &[2, 3]);
        let q_next = t(&[8., 8., 8., 4., 4., 4.], &[2, 3]);
        let terminated = t(&[0., 0., 1.], &[3]);
        let next_mask = t(&[1., 1., 1., 1., 0., 1.], &[2, 3]);
        let discount = t(&[0.25, 0.5, 0.125], &[3]);
        let y = td_target(&rew, &q_next, &terminated, &next_mask, 0.5, Some(&discount));
        let y: Vec<f32> = Vec::try_from(&y.view(-1)).unwrap();
        // 1 + 0.25·8, 2 + 0.5·8, 3 (terminated); 0 + 0.25·4, 0 (dead in S'), 0 (terminated).
        assert_eq!(y, vec![3., 6., 3., 1., 0., 0.]);
    }

    /// 64 random transitions; with `demos`, every other one a demonstration with random actions ā.
    /// A learner for `kinds` with networks `group_of` (dims `(obs, act)`), weights from `seed`; with
    /// `cloned`, only those agents clone ([`Learner::clone_only`]).
    fn test_learner(
        algo: Algo,
        cfg: &Config,
        (o, a): (usize, usize),
        group_of: &[usize],
        kinds: &[AgentKind],
        seed: u64,
        cloned: Option<&[bool]>,
    ) -> Learner {
        let mut l = Learner::new(
            algo,
            cfg,
            o,
            a,
            group_of.to_vec(),
            kinds,
            &mut ChaCha8Rng::seed_from_u64(seed),
            Device::Cpu,
        );
        if let Some(cloned) = cloned {
            l.clone_only(cloned, cfg.guide_bc);
        }
        l
    }

    fn replay_with(n: usize, mask: &[f32], seed: u64, demos: bool) -> Replay {
        let (o, a) = (3, 2);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut r = Replay::with_columns(64, n, o, a, false, demos);
        let mut v = |len: usize| {
            (0..len).map(|_| rand::Rng::random_range(&mut rng, -1.0f32..1.0)).collect::<Vec<_>>()
        };
        for k in 0..64 {
            let (obs, act, rew, nobs, nact) = (v(n * o), v(n * a), v(n), v(n * o), v(n * a));
            let expert = if demos { v(n * a) } else { Vec::new() };
            r.push(&Transition {
                obs: &obs,
                act: &act,
                rew: &rew,
                next_obs: &nobs,
                next_act: &nact,
                mask,
                next_mask: mask,
                terminated: false,
                discount: 0.95,
                demo: demos && k % 2 == 0,
                expert: &expert,
            });
        }
        r
    }

    fn snapshot(net: &BatchedMlp, g: i64) -> Vec<Vec<f32>> {
        net.params().iter().map(|p| Vec::<f32>::try_from(&p.get(g).detach().reshape([-1])).unwrap()).collect()
    }

    /// Only trained, live agents move: an external agent and an always-masked trained agent keep their
    /// networks exactly.
    #[test]
    fn update_touches_only_trained_live_agents() {
        for algo in [Algo::Maddpg, Algo::Ddpg] {
            let cfg = Config { hidden: vec![8], ..Config::default() };
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let kinds = [AgentKind::Trained, AgentKind::External, AgentKind::Trained];
            let mut l = Learner::new(algo, &cfg, 3, 2, vec![0, 1, 2], &kinds, &mut rng, Device::Cpu);
            let replay = replay_with(3, &[1.0, 1.0, 0.0], 4, true);
            let before: Vec<_> = (0..3).map(|g| (snapshot(&l.actor, g), snapshot(&l.critic, g))).collect();
            let mut srng = ChaCha8Rng::seed_from_u64(5);
            for _ in 0..3 {
                l.update(&replay.sample(32, &mut srng, Device::Cpu)).unwrap();
            }
            let after: Vec<_> = (0..3).map(|g| (snapshot(&l.actor, g), snapshot(&l.critic, g))).collect();
            assert_ne!(before[0], after[0], "{algo:?}: trained agent 0 must change");
            assert_eq!(before[1], after[1], "{algo:?}: external agent 1 must not change");
            assert_eq!(before[2], after[2], "{algo:?}: masked agent 2 must not change");
        }
    }

    /// `hold` (the `finish_teams` stretch): held agents keep their actor and critic weights, the others
    /// keep training; with a shared actor, the network trains while one of its agents does.
    #[test]
    fn held_agents_keep_their_weights() {
        let cfg = Config { hidden: vec![8], ..Config::default() };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let kinds = [AgentKind::Trained; 3];
        // Agents 0 and 1 share actor 0; agent 2 has actor 1.
        let mut l = Learner::new(Algo::Maddpg, &cfg, 3, 2, vec![0, 0, 1], &kinds, &mut rng, Device::Cpu);
        let replay = replay_with(3, &[1.0, 1.0, 1.0], 4, false);
        let mut srng = ChaCha8Rng::seed_from_u64(5);
        l.update(&replay.sample(32, &mut srng, Device::Cpu)).unwrap();
        l.hold(&[false, true, true]);
        let actors: Vec<_> = (0..2).map(|g| snapshot(&l.actor, g)).collect();
        let critics: Vec<_> = (0..3).map(|i| snapshot(&l.critic, i)).collect();
        for _ in 0..3 {
            l.update(&replay.sample(32, &mut srng, Device::Cpu)).unwrap();
        }
        assert_ne!(actors[0], snapshot(&l.actor, 0), "actor 0 still trains through agent 0");
        assert_eq!(actors[1], snapshot(&l.actor, 1), "actor 1 (agent 2, held) must not change");
        assert_ne!(critics[0], snapshot(&l.critic, 0), "agent 0's critic trains");
        assert_eq!(critics[1], snapshot(&l.critic, 1), "held agent 1's critic must not change");
        assert_eq!(critics[2], snapshot(&l.critic, 2), "held agent 2's critic must not change");
    }

    /// A round without its actor step (`actor_every` > 1) moves the critics and their targets only:
    /// actors and target actors keep their weights, and the round reports no actor losses.
    #[test]
    fn a_round_without_its_actor_step_moves_only_the_critics() {
        let cfg = Config { hidden: vec![8], ..Config::default() };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let kinds = [AgentKind::Trained; 3];
        let mut l = Learner::new(Algo::Maddpg, &cfg, 3, 2, vec![0, 1, 2], &kinds, &mut rng, Device::Cpu);
        let replay = replay_with(3, &[1.0, 1.0, 1.0], 4, true);
        let mut srng = ChaCha8Rng::seed_from_u64(5);
        l.update(&replay.sample(32, &mut srng, Device::Cpu)).unwrap();
        let nets = |l: &Learner| {
            (0..3)
                .map(|g| [&l.actor, &l.target_actor, &l.critic, &l.target_critic].map(|net| snapshot(net, g)))
                .collect::<Vec<_>>()
        };
        let before = nets(&l);
        let stats = l.update_with(&replay.sample(32, &mut srng, Device::Cpu), false).unwrap();
        let after = nets(&l);
        assert!(stats.actor_loss.is_empty() && stats.critic_loss.len() == 3);
        for g in 0..3 {
            assert_eq!(before[g][0], after[g][0], "actor {g} must not change");
            assert_eq!(before[g][1], after[g][1], "target actor {g} must not change");
            assert_ne!(before[g][2], after[g][2], "critic {g} trains");
            assert_ne!(before[g][3], after[g][3], "target critic {g} follows");
        }
        let stats = l.update_with(&replay.sample(32, &mut srng, Device::Cpu), true).unwrap();
        assert_eq!(stats.actor_loss.len(), 3);
        assert_ne!(after[0][0], snapshot(&l.actor, 0), "the next actor step moves actor 0");
    }

    /// Parts that train nothing are left out of a round, on parallel parts too: with three parts and the
    /// middle one held, the round runs two jobs on three threads, moves the other parts' agents and
    /// reports NaN for the held ones.
    #[test]
    fn a_held_part_is_skipped_on_parallel_parts() {
        let cfg = Config { hidden: vec![8], update_threads: 3, ..Config::default() };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let kinds = [AgentKind::Trained; 6];
        let mut l = Learner::new(Algo::Maddpg, &cfg, 3, 2, (0..6).collect(), &kinds, &mut rng, Device::Cpu);
        assert_eq!(l.parts.len(), 3);
        l.hold(&[false, false, true, true, false, false]);
        assert_eq!(l.active.len(), 2);
        let replay = replay_with(6, &[1.0; 6], 4, false);
        let before: Vec<_> = (0..6).map(|g| snapshot(&l.critic, g)).collect();
        let mut srng = ChaCha8Rng::seed_from_u64(5);
        let stats = l.update(&replay.sample(32, &mut srng, Device::Cpu)).unwrap();
        for (i, was) in before.iter().enumerate() {
            let held = i == 2 || i == 3;
            assert_eq!(*was == snapshot(&l.critic, i as i64), held, "critic {i}");
            assert_eq!(stats.computed[i], !held, "computed {i}");
            assert_eq!(stats.critic_loss[i].is_finite(), !held, "critic loss {i}");
            assert_eq!(stats.actor_loss[i].is_finite(), !held, "actor loss {i}");
        }
    }

    #[test]
    fn profiling_times_every_phase_and_changes_nothing() {
        let cfg = Config { hidden: vec![8], ..Config::default() };
        let kinds = [AgentKind::Trained; 3];
        let new = || {
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            Learner::new(Algo::Maddpg, &cfg, 3, 2, vec![0, 1, 2], &kinds, &mut rng, Device::Cpu)
        };
        let (mut timed, mut plain) = (new(), new());
        timed.set_profiling(true);
        let replay = replay_with(3, &[1.0, 1.0, 1.0], 4, false);
        let (mut r1, mut r2) = (ChaCha8Rng::seed_from_u64(5), ChaCha8Rng::seed_from_u64(5));
        for _ in 0..3 {
            timed.update(&replay.sample(32, &mut r1, Device::Cpu)).unwrap();
            plain.update(&replay.sample(32, &mut r2, Device::Cpu)).unwrap();
        }
        let p = timed.phases().expect("profiling is on");
        assert_eq!(p.rounds, 3);
        assert!(p.seconds.iter().all(|&s| s > 0.0), "every phase takes time: {p:?}");
        assert_eq!(plain.phases(), None);
        for g in 0..3 {
            assert_eq!(snapshot(&timed.actor, g), snapshot(&plain.actor, g));
            assert_eq!(snapshot(&timed.critic, g), snapshot(&plain.critic, g));
        }
        timed.set_profiling(false);
        assert_eq!(timed.phases(), None);
    }

    /// One network of a checkpoint-style state, `x: [B, in]` → `[B, out]`, written the plain way.
    fn naive_mlp(state: &HashMap<String, Tensor>, net: &str, g: i64, x: &Tensor) -> Tensor {
        let mut h = x.shallow_clone();
        let layers = (0..).take_while(|l| state.contains_key(&format!("{net}.w{l}"))).count();
        for l in 0..layers {
            let (w, b) = (&state[&format!("{net}.w{l}")], &state[&format!("{net}.b{l}")]);
            h = h.matmul(&w.get(g)) + b.get(g);
            if l + 1 < layers {
                h = h.relu();
            }
        }
        h
    }

    /// The update's losses equal the equations evaluated the plain way, agent by agent: critic input by
    /// concatenation (Eq. 15 with the joint or own input), y from Eq. 16, the actor loss on the critic after
    /// its step with agent i's action from its actor and the others' from the batch, plus, on
    /// demonstrations, `guide_bc`·‖π_i − ā_i‖² where that critic rates ā_i above π_i (the Q filter), for the
    /// agents that clone (all, or those [`Learner::clone_only`] keeps: `guide_roles`). Guards the batched,
    /// feature-major computation in [`Learner::update`].
    #[test]
    fn update_losses_match_a_per_agent_reference() {
        // Own actors, then agents 0 and 2 sharing one actor (parameter sharing within a role); gradients in
        // one part or in parallel parts.
        let cases = [
            (Algo::Maddpg, [0, 1, 2]),
            (Algo::Ddpg, [0, 1, 2]),
            (Algo::Maddpg, [0, 1, 0]),
            (Algo::Ddpg, [0, 1, 0]),
        ];
        // Cloning for every agent, or for agents 1 and 2 only (agent 0 learns from its critic alone).
        let some = Some([false, true, true]);
        let runs = cases
            .into_iter()
            .flat_map(|c| [(c, 1, false, None), (c, 3, false, None), (c, 1, true, None), (c, 3, true, some)]);
        for ((algo, group_of), update_threads, demos, cloned) in runs {
            let cfg = Config { hidden: vec![8, 8], update_threads, ..Config::default() };
            let (n, o, a) = (3usize, 3usize, 2usize);
            let kinds = [AgentKind::Trained, AgentKind::External, AgentKind::Trained];
            let mask = [1.0, 1.0, 0.0];
            let mut l =
                test_learner(algo, &cfg, (o, a), &group_of, &kinds, 2, cloned.as_ref().map(|c| &c[..]));
            let clones = |i: i64| cloned.is_none_or(|c| c[i as usize]);
            let replay = replay_with(n, &mask, 6, demos);
            let batch = replay.sample(32, &mut ChaCha8Rng::seed_from_u64(8), Device::Cpu);
            let s0: HashMap<String, Tensor> = l.state().into_iter().map(|(k, v)| (k, v.copy())).collect();
            let stats = l.update(&batch).unwrap();
            let s1: HashMap<String, Tensor> = l.state().into_iter().map(|(k, v)| (k, v.copy())).collect();

            let b = batch.obs.size()[0];
            let joint = |t: &Tensor| t.reshape([b, -1]);
            let critic_in = |i: i64, obs: &Tensor, act: &Tensor| match algo {
                Algo::Ddpg => Tensor::cat(&[obs.select(1, i), act.select(1, i)], 1),
                Algo::Maddpg => Tensor::cat(&[joint(obs), joint(act)], 1),
            };
            // a' per agent: target actor for agents acting through an actor, the stored action otherwise.
            let a_next = Tensor::stack(
                &(0..n as i64)
                    .map(|j| {
                        let own = if kinds[j as usize] == AgentKind::External {
                            batch.next_act.select(1, j)
                        } else {
                            naive_mlp(
                                &s0,
                                "target_actor",
                                group_of[j as usize] as i64,
                                &batch.next_obs.select(1, j),
                            )
                            .tanh()
                        };
                        own * batch.next_mask.select(1, j).unsqueeze(1)
                    })
                    .collect::<Vec<_>>(),
                1,
            );
            for i in 0..n as i64 {
                // An untrained agent is computed only where its part also trains one (the hull of the
                // part's trained agents, [`active_parts`]): alone in its part (three threads, own actors)
                // it reports NaN.
                let in_a_part = l.active.iter().any(|p| p.part.agents.contains(&(i as usize)));
                assert_eq!(stats.computed[i as usize], in_a_part, "agent {i}: computed flag");
                if !in_a_part {
                    assert_ne!(kinds[i as usize], AgentKind::Trained, "a trained agent is always computed");
                    assert!(stats.critic_loss[i as usize].is_nan() && stats.actor_loss[i as usize].is_nan());
                    continue;
                }
                let m = batch.mask.select(1, i);
                let live = f64::max(m.sum(Kind::Float).double_value(&[]), 1.0);
                let q_next = naive_mlp(&s0, "target_critic", i, &critic_in(i, &batch.next_obs, &a_next))
                    .squeeze_dim(1);
                let cont = (batch.terminated.ones_like() - &batch.terminated) * batch.next_mask.select(1, i);
                let y = batch.rew.select(1, i) + cont * q_next * cfg.gamma;
                let q = naive_mlp(&s0, "critic", i, &critic_in(i, &batch.obs, &batch.act)).squeeze_dim(1);
                let critic = ((q - y).square() * &m).sum(Kind::Float).double_value(&[]) / live;

                let pre = naive_mlp(&s0, "actor", group_of[i as usize] as i64, &batch.obs.select(1, i));
                let pi = pre.tanh() * m.unsqueeze(1);
                let acts = batch.act.copy();
                acts.select(1, i).copy_(&pi);
                let q_pi = naive_mlp(&s1, "critic", i, &critic_in(i, &batch.obs, &acts)).squeeze_dim(1);
                let reg =
                    (pre.square().mean_dim(1, false, Kind::Float) * &m).sum(Kind::Float).double_value(&[]);
                let mut actor = -(&q_pi * &m).sum(Kind::Float).double_value(&[]) + reg * cfg.actor_reg;
                if let (Some(demo), Some(expert), true) = (&batch.demo, &batch.expert, clones(i)) {
                    let acts = batch.act.copy();
                    acts.select(1, i).copy_(&expert.select(1, i));
                    let q_expert =
                        naive_mlp(&s1, "critic", i, &critic_in(i, &batch.obs, &acts)).squeeze_dim(1);
                    let keep = q_expert.gt_tensor(&q_pi).to_kind(Kind::Float) * demo * &m;
                    let bc = (&pi - expert.select(1, i)).square().sum_dim_intlist(1, false, Kind::Float);
                    let cloned = (bc * &keep).sum(Kind::Float).double_value(&[]) * cfg.guide_bc;
                    // Agent 0 is trained and live: some of its demonstrations pass the filter and some not.
                    if i == 0 {
                        let kept = keep.sum(Kind::Float).double_value(&[]);
                        let demos = (demo * &m).sum(Kind::Float).double_value(&[]);
                        assert!(
                            kept > 0.0 && kept < demos && cloned > 1e-3,
                            "{algo:?}: {kept}/{demos}, {cloned}"
                        );
                    }
                    actor += cloned;
                }
                let actor = actor / live;

                let (got_c, got_a) =
                    (stats.critic_loss[i as usize] as f64, stats.actor_loss[i as usize] as f64);
                assert!(
                    (got_c - critic).abs() <= 1e-5 * (1.0 + critic.abs()),
                    "{algo:?} {update_threads} threads, agent {i}: critic {got_c} vs {critic}"
                );
                assert!(
                    (got_a - actor).abs() <= 1e-5 * (1.0 + actor.abs()),
                    "{algo:?} {update_threads} threads, agent {i}: actor {got_a} vs {actor}"
                );
            }
        }
    }

    /// A plain feature-major forward of networks `w`, `b` (`[n, in, out]`, `[n, 1, out]`) on `x: [n, in, B]`
    /// (ReLU between layers), recorded by autograd.
    fn autograd_mlp(w: &[Tensor], b: &[Tensor], x: &Tensor) -> Tensor {
        let mut h = x.shallow_clone();
        for l in 0..w.len() {
            if l > 0 {
                h = h.relu();
            }
            h = b[l].transpose(1, 2).baddbmm(&w[l].transpose(1, 2), &h, 1.0, 1.0);
        }
        h
    }

    /// Critic `i`'s input `[n, K, B]` for each agent `a0 + i` of slice `s`, with that agent's own action
    /// replaced by `own[i]` (`[n, A, B]`): the joint state and actions (MADDPG) or its own (DDPG).
    fn critic_input(s: &Slice, x: &Inputs, own: &Tensor) -> Tensor {
        match s.algo {
            Algo::Ddpg => Tensor::cat(&[&s.part(&x.obs), own], 1),
            Algo::Maddpg => {
                let (o, a) = (x.obs.size()[1], s.act_dim as i64);
                let n_all = x.obs.size()[0];
                let rows: Vec<Tensor> = (0..s.n as i64)
                    .map(|i| {
                        let at = n_all * o + (s.a0 as i64 + i) * a;
                        let k = x.joint.size()[0];
                        Tensor::cat(
                            &[x.joint.narrow(0, 0, at), own.get(i), x.joint.narrow(0, at + a, k - at - a)],
                            0,
                        )
                    })
                    .collect();
                Tensor::stack(&rows, 0)
            }
        }
    }

    /// Autograd's gradients of slice `s`'s critic and actor losses (Eqs. 15–16, as documented on
    /// [`Slice::critic_grads`] and [`Slice::actor_grads`]), `[n, P]` and `[networks, P]`, both on the
    /// current critic; each network's input built whole ([`critic_input`]).
    fn autograd_grads(s: &Slice, x: &Inputs) -> (Tensor, Tensor) {
        let (obs, act, mask) = (s.part(&x.obs), s.part(&x.act), s.part(&x.mask));
        let live = mask.sum_dim_intlist(1, false, Kind::Float).clamp_min(1.0);
        let trained_sum = |loss: Tensor| (loss / &live * &s.trained).sum(Kind::Float);
        let y = s.td_target(x);
        let critic_flat = s.critic.flat.detach().copy().set_requires_grad(true);
        let critic = s.critic.layers_of(&critic_flat);
        let q = autograd_mlp(&critic.w, &critic.b, &critic_input(s, x, &act)).squeeze_dim(1);
        let loss = ((q - y).square() * &mask).sum_dim_intlist(1, false, Kind::Float);
        let critic_grad = Tensor::run_backward(&[trained_sum(loss)], &[&critic_flat], false, false);

        let critic = s.critic.layers_of(&s.critic.flat.detach());
        let actor_flat = s.actor.flat.detach().copy().set_requires_grad(true);
        let actor = s.actor.layers_of(&actor_flat);
        let per_agent = |t: &Tensor| match &s.actor.index {
            Some(i) => t.index_select(0, i),
            None => t.shallow_clone(),
        };
        let (w, b): (Vec<_>, Vec<_>) =
            actor.w.iter().zip(&actor.b).map(|(w, b)| (per_agent(w), per_agent(b))).unzip();
        let pre = autograd_mlp(&w, &b, &obs);
        let pi = pre.tanh() * mask.unsqueeze(1);
        let q_of = |own: &Tensor| autograd_mlp(&critic.w, &critic.b, &critic_input(s, x, own)).squeeze_dim(1);
        let q_pi = q_of(&pi);
        let reg =
            (pre.square().mean_dim(1, false, Kind::Float) * &mask).sum_dim_intlist(1, false, Kind::Float);
        let mut loss = -(&q_pi * &mask).sum_dim_intlist(1, false, Kind::Float) + reg * s.actor_reg;
        if let (Some(demo), Some(expert), true) = (&x.demo, &x.expert, s.cloning) {
            let expert = s.part(expert);
            let keep = tch::no_grad(|| match s.filter {
                true => {
                    q_of(&expert).gt_tensor(&q_pi.detach()).to_kind(Kind::Float) * demo.unsqueeze(0) * &mask
                }
                false => demo.unsqueeze(0) * &mask,
            });
            let bc = (&pi - &expert).square().sum_dim_intlist(1, false, Kind::Float) * keep;
            loss += bc.sum_dim_intlist(1, false, Kind::Float) * &s.guide_bc;
        }
        let actor_grad = Tensor::run_backward(&[trained_sum(loss)], &[&actor_flat], false, false);
        (critic_grad[0].shallow_clone(), actor_grad[0].shallow_clone())
    }

    /// The hand-written backward passes ([`backprop`]) give autograd's gradients: MADDPG and DDPG, own and
    /// shared actors, a masked agent and an external one, cloning on (for some agents) and off, with and
    /// without the Q filter, one part and several.
    #[test]
    fn hand_written_gradients_match_autograd() {
        let cases = [
            (Algo::Maddpg, [0, 1, 2, 3]),
            (Algo::Ddpg, [0, 1, 2, 3]),
            (Algo::Maddpg, [0, 0, 1, 0]),
            (Algo::Ddpg, [0, 1, 1, 2]),
        ];
        for (algo, group_of) in cases {
            let mut filtered = None;
            for (update_threads, demos, cloned, guide_filter) in [
                (1, false, None, true),
                (3, true, None, true),
                (1, true, Some([true, false, true, true]), true),
                (1, true, Some([true, false, true, true]), false),
            ] {
                let cfg = Config { hidden: vec![16, 8], update_threads, guide_filter, ..Config::default() };
                let (o, a) = (3, 2);
                let kinds = [AgentKind::Trained, AgentKind::External, AgentKind::Trained, AgentKind::Trained];
                let l =
                    test_learner(algo, &cfg, (o, a), &group_of, &kinds, 11, cloned.as_ref().map(|c| &c[..]));
                let replay = replay_with(4, &[1.0, 1.0, 0.0, 1.0], 12, demos);
                let x = Inputs::new(&replay.sample(32, &mut ChaCha8Rng::seed_from_u64(13), Device::Cpu));
                let slices = |l: &Learner| (0..l.active.len()).map(|k| l.slice(k)).collect::<Vec<_>>();
                l.in_parts(slices(&l), &x, Slice::critic_grads).unwrap();
                l.in_parts(slices(&l), &x, Slice::actor_grads).unwrap();
                // Without the Q filter the same demonstrations are cloned where the critic rejected them:
                // the actor's gradient must change (the filter rejects some of them in these batches).
                if guide_filter {
                    filtered = Some(l.actor_grad.copy());
                } else if let Some(f) = &filtered {
                    let moved = (&l.actor_grad - f).norm().double_value(&[]);
                    assert!(
                        moved > 1e-4 * f.norm().double_value(&[]),
                        "{algo:?}: guide_filter off changed nothing"
                    );
                }
                // Each computed part's rows (a part training nothing, the external agent alone in its
                // part with three threads, is not computed: [`active_parts`]).
                let parts = slices(&l);
                let (critic, actor): (Vec<_>, Vec<_>) = parts.iter().map(|s| autograd_grads(s, &x)).unzip();
                let rows = |net: &Tensor, k: usize, groups: bool| {
                    let a = &l.active[k].part;
                    let (start, len) = if groups {
                        (a.groups.start, a.groups.len())
                    } else {
                        (a.agents.start, a.agents.len())
                    };
                    net.narrow(0, start as i64, len as i64)
                };
                let got_critic = Tensor::cat(
                    &(0..parts.len()).map(|k| rows(&l.critic_grad, k, false)).collect::<Vec<_>>(),
                    0,
                );
                let got_actor = Tensor::cat(
                    &(0..parts.len()).map(|k| rows(&l.actor_grad, k, true)).collect::<Vec<_>>(),
                    0,
                );
                for (name, got, want) in [
                    ("critic", &got_critic, Tensor::cat(&critic, 0)),
                    ("actor", &got_actor, Tensor::cat(&actor, 0)),
                ] {
                    assert!(want.abs().max().double_value(&[]) > 1e-3, "{name}: degenerate reference");
                    assert_eq!(got.size(), want.size(), "{name}: rows of the computed parts");
                    for g in 0..want.size()[0] {
                        let (got, want) = (got.get(g), want.get(g));
                        let err = (&got - &want).norm().double_value(&[]);
                        let scale = want.norm().double_value(&[]);
                        assert!(
                            err <= 1e-5 * scale + 1e-7,
                            "{algo:?} {group_of:?} {update_threads} parts, demos {demos}, filter {guide_filter}, \
                             {name} network {g}: \
                             |hand − autograd| {err} against |autograd| {scale}"
                        );
                    }
                }
            }
        }
    }

    /// Parts are contiguous, near-equal, and never split agents that share an actor.
    #[test]
    fn partition_keeps_shared_actors_together() {
        let ranges =
            |g: &[usize], k| partition(g, k).into_iter().map(|p| (p.agents, p.groups)).collect::<Vec<_>>();
        assert_eq!(ranges(&[0, 1, 2, 3, 4, 5], 2), vec![(0..3, 0..3), (3..6, 3..6)]);
        assert_eq!(ranges(&[0, 1, 2, 3, 4, 5], 3), vec![(0..2, 0..2), (2..4, 2..4), (4..6, 4..6)]);
        // Four predators sharing network 0, prey 1, jammer 2: the only cuts are after the predators and
        // after the prey.
        assert_eq!(ranges(&[0, 0, 0, 0, 1, 2], 2), vec![(0..4, 0..1), (4..6, 1..3)]);
        assert_eq!(ranges(&[0, 1, 0], 2), vec![(0..3, 0..2)]);
        assert_eq!(ranges(&[0, 1, 2], 1), vec![(0..3, 0..3)]);
    }

    #[test]
    fn critic_widths_differ_only_by_joint_part() {
        assert_eq!(critic_width(Algo::Ddpg, 6, 10, 2), 12);
        assert_eq!(critic_width(Algo::Maddpg, 6, 10, 2), 6 * 12);
    }

    /// Saving the state and loading it into a fresh learner gives bit-identical next updates.
    #[test]
    fn state_round_trip_is_exact() {
        let cfg = Config { hidden: vec![8, 8], ..Config::default() };
        let kinds = [AgentKind::Trained; 2];
        let mut a = Learner::new(
            Algo::Maddpg,
            &cfg,
            3,
            2,
            vec![0, 1],
            &kinds,
            &mut ChaCha8Rng::seed_from_u64(1),
            Device::Cpu,
        );
        let replay = replay_with(2, &[1.0, 1.0], 2, false);
        let mut srng = ChaCha8Rng::seed_from_u64(9);
        a.update(&replay.sample(16, &mut srng, Device::Cpu)).unwrap();
        let state: HashMap<String, Tensor> = a.state().into_iter().map(|(k, v)| (k, v.copy())).collect();
        let mut b = Learner::new(
            Algo::Maddpg,
            &cfg,
            3,
            2,
            vec![0, 1],
            &kinds,
            &mut ChaCha8Rng::seed_from_u64(77),
            Device::Cpu,
        );
        b.load_state(&state).unwrap();
        let batch = replay.sample(16, &mut srng, Device::Cpu);
        a.update(&batch).unwrap();
        b.update(&batch).unwrap();
        for ((na, ta), (_, tb)) in a.state().iter().zip(b.state().iter()) {
            assert!(ta.equal(tb), "{na} differs after the same update");
        }
    }
}
