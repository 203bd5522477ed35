//! Every trainer hyperparameter in one typed struct ([`Config`]), its CLI flags ([`ConfigFlags`]) and RON file.
//!
//! Defaults are the recipe the learning benchmark measures (`mrs bench --learn`, docs/LEARNING.md): γ 0.95,
//! τ 0.01, 2×64 ReLU and gradient clip 0.5 as openai/maddpg, but Adam 1e-3 (actors) / 3e-3 (critics),
//! batch 256, one update round every 4 env steps from 2,000 stored transitions, one shared actor per role,
//! exploration noise 0.3 → 0.05 over 100,000 env steps, half the early episodes played by the scenario's
//! scripted policy as demonstrations (decaying to none at 100,000 steps, so a default 60,000-step run is
//! guided to its end), and every transition labelled with the scripted policy's action and cloned toward
//! it where the critic rates it higher (`guide_scripted` 0.5, `guide_bc` 30, `guide_label`).
//! openai/maddpg's own (Adam 1e-2, batch 1024, one round per 100 env steps from 25,600 transitions)
//! trained almost nothing within minutes.
//! Precedence: CLI flag > `--config FILE` > default.

use crate::diagnostic::UserError;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Declares [`Config`] and its all-`Option` twin [`ConfigFlags`] from one field list, so a field, its
/// default, its doc line and its `--flag` cannot drift apart.
macro_rules! config {
    ($( $(#[doc = $doc:literal])+ $name:ident : $ty:ty = $default:expr ),+ $(,)?) => {
        /// Trainer hyperparameters (MADDPG and DDPG alike); written to every run directory as `config.ron`.
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(default, deny_unknown_fields)]
        pub struct Config {
            $( $(#[doc = $doc])+ pub $name: $ty, )+
        }

        impl Default for Config {
            fn default() -> Self {
                Config { $( $name: $default, )+ }
            }
        }

        /// Command-line overrides of [`Config`]: every field as an optional `--flag` (also read from
        /// JSON, where a sweep passes a grid cell's settings on to a curriculum).
        #[derive(Debug, Clone, Default, clap::Args, Deserialize)]
        #[serde(default, deny_unknown_fields)]
        pub struct ConfigFlags {
            $( $(#[doc = $doc])+ #[arg(long)] pub $name: Option<$ty>, )+
        }

        impl ConfigFlags {
            /// Writes every flag that was given onto `config`.
            pub fn apply(&self, config: &mut Config) {
                $( if let Some(v) = &self.$name { config.$name = v.clone(); } )+
            }
        }
    };
}

config! {
    /// Adam learning rate of the actors.
    actor_lr: f64 = 1e-3,
    /// Adam learning rate of the critics.
    critic_lr: f64 = 3e-3,
    /// Adam ε (numerical floor of the denominator).
    adam_eps: f64 = 1e-8,
    /// Discount factor γ of the TD target (Eq. 16).
    gamma: f64 = 0.95,
    /// n of n-step returns: a TD target sums the next n rewards and bootstraps from the critic at the
    /// state n steps on, discounted by γⁿ (fewer steps, and γ to that many, where the episode ends sooner).
    /// 1 is Eq. 16's one-step target. A terminal bonus then reaches the decisions n steps before it at once.
    n_step: usize = 1,
    /// Soft target update rate τ: θ' ← (1 − τ) θ' + τ θ.
    tau: f64 = 0.01,
    /// Transitions per sampled minibatch.
    batch_size: usize = 256,
    /// Replay buffer capacity in transitions (one transition = one env step of one environment).
    buffer_size: usize = 200_000,
    /// Hidden layer widths of actors and critics (ReLU between layers).
    hidden: Vec<usize> = vec![64, 64],
    /// Env steps (summed over environments) between update rounds; one round updates every trained agent.
    update_every: usize = 4,
    /// Update rounds per actor step (TD3's delayed policy update, Fujimoto et al. 2018): the critics
    /// learn every round, the actors and their target networks every `actor_every`-th. 1: every round
    /// (Eqs. 15–16 as openai/maddpg runs them).
    actor_every: usize = 1,
    /// Transitions in the buffer before the first update (openai/maddpg: 25,600, batch × episode length).
    learning_starts: usize = 2_000,
    /// Std of the Gaussian exploration noise added to trained actors' actions at the start.
    explore_noise: f64 = 0.3,
    /// Std of the exploration noise after `explore_decay_steps` (linear decay in between).
    explore_noise_final: f64 = 0.05,
    /// Env steps over which the exploration noise decays linearly.
    explore_decay_steps: u64 = 100_000,
    /// Share of episodes, at the start, in which trained agents act by the scenario's scripted policy
    /// (plus exploration noise) instead of their actor: off-policy demonstrations that show the critics
    /// what a capture is worth. Moves linearly to `guide_scripted_final` over `explore_decay_steps`; 0
    /// turns it off.
    guide_scripted: f64 = 0.5,
    /// Share of episodes played by the scripted policy after `explore_decay_steps`, where
    /// `guide_scripted`'s share ends (a floor when below it; above it the share rises): a co-trained
    /// opponent keeps meeting the script itself, not only the actors' copy of it. Ignored when
    /// `guide_scripted` is 0.
    guide_scripted_final: f64 = 0.0,
    /// Weight of behaviour cloning in the actor loss on demonstrations (every transition with
    /// `guide_label`, else guided ones, `guide_scripted`): ‖π(o) − ā‖² toward the demonstrated action ā
    /// wherever the critic rates it above the actor's own (the Q filter of Nair et al. 2018, DDPG from
    /// demonstrations). 0 turns it off.
    guide_bc: f64 = 30.0,
    /// Behaviour cloning (`guide_bc`) on every transition, toward the scripted policy's action at the
    /// transition's state (DAgger's relabelling, Ross et al. 2011): the actor learns the script on the
    /// states it reaches itself, not only on the guide's. false: only guided transitions, toward the
    /// action taken there.
    guide_label: bool = true,
    /// Clone only where the critic rates the demonstrated action above the actor's own (the Q filter of
    /// `guide_bc`). false: clone on every demonstration, whatever the critic says (in the guided A-SCL
    /// curriculum this made the predators worse: docs/LEARNING.md rows 13b, 13f).
    guide_filter: bool = true,
    /// The roles that take demonstrations and cloning (`guide_scripted`, `guide_bc`, `guide_label`); empty:
    /// every trained role. A curriculum can guide its predators by the scripted guard while the prey and
    /// jammers it trains against learn from their rewards alone.
    guide_roles: Vec<String> = Vec::new(),
    /// Teams whose episodes may be played by a past copy of their actors (opponent sampling, fictitious
    /// self-play; [`super::pool`]): e.g. `["opponents"]` trains the predators against the prey's and
    /// jammers' recent history of strategies, not only their latest. Empty: off.
    pool_teams: Vec<String> = Vec::new(),
    /// Share of a pooled team's episodes played by one of its snapshots (drawn per episode, uniformly).
    pool_share: f64 = 0.5,
    /// The pooled teams `pool_share` applies to; empty: every team of `pool_teams`. E.g. `["opponents"]`
    /// with `pool_teams: ["predators", "opponents"]`: the predators learn against the prey's and jammers'
    /// history while their own snapshots are only kept (for `select_teams`).
    pool_share_teams: Vec<String> = Vec::new(),
    /// Share of a pooled team's episodes played by the scenario's scripted policy for that team (drawn per
    /// episode before `pool_share`'s snapshot, with exploration noise on trained agents as for any
    /// actor): e.g. the scripted prey and jammer, which attack head on, keep meeting predators whose
    /// co-trained prey has learned to wait, so the predators do not forget to defend. 0: never (the
    /// trainer's random stream is as without it).
    pool_scripted: f64 = 0.0,
    /// The pooled teams `pool_scripted` applies to; empty: every team of `pool_teams`.
    pool_scripted_teams: Vec<String> = Vec::new(),
    /// Share of `pool_scripted`'s episodes in which the scripted prey holds back: until a step drawn
    /// uniformly from 1 to the horizon it only evades the nearest capturer (drifting away from it, to the
    /// far wall), then attacks head on as the scripted prey does. A stand-in for the prey a best response
    /// learns against a guard line (it waits out of reach), so that predators co-trained against prey
    /// that attack keep meeting one that waits. 0: never (the trainer's random stream is as without it).
    pool_scripted_hold: f64 = 0.0,
    /// Whether the agents of a team whose episode a held-back scripted prey plays (`pool_scripted_hold`)
    /// learn from that episode. false: its transitions are masked out of those agents' own losses (critic
    /// and actor; the other teams learn from them as from any), so co-trained prey do not learn to wait
    /// from the scripted prey's waiting, while the predators still meet it.
    pool_scripted_hold_learn: bool = true,
    /// Env steps between snapshots of the actors (the first at the run's start).
    pool_every: u64 = 2_500,
    /// Snapshots kept (the oldest is replaced).
    pool_size: usize = 10,
    /// Teams whose final actors are chosen among the pool's snapshots and their latest actors by greedy
    /// rounds against the other teams' candidates ([`super::pool::OpponentPool::select`]; the scores are
    /// kept in the run's `selection.json`): the run ends on the policy that wins most against the other
    /// side's recent history, not on wherever a cycling arms race stands when the budget runs out. With
    /// `pool_scripted`, the other side's scripted policy is part of that history: every candidate also
    /// plays it, and its score counts with the scripted share. Needs `pool_teams` (its snapshots;
    /// `pool_share: 0` takes them without playing them). Empty: off.
    select_teams: Vec<String> = Vec::new(),
    /// Greedy rounds per pair of candidates in `select_teams`' choice. Opponents that several candidates
    /// share (the same networks: snapshots taken while they held their weights, `finish_teams`) are
    /// played once, since identical networks from the same seeds play identical rounds.
    select_rounds: u64 = 20,
    /// Play opponents that several candidates share (see `select_rounds`) for the rounds of all those
    /// candidates pooled (`select_rounds` × their count), a sharper score against them at the cost of
    /// the replays it saves. false: `select_rounds` rounds, the scores of replaying every pair. Over
    /// seeds 1–15 of curricula/a-scl.ron (docs/LEARNING.md row 19e) pooling sharpened the choice against
    /// the final, held opponents and moved A-SCL's predators from 87.2% to 89.6% against their
    /// co-trained opponents but from 61.5% to 52.0% against a best response.
    select_pool_rounds: bool = false,
    /// Weight, in `select_teams`' choice, of rounds against the other pooled teams' scripted policy with
    /// the prey holding back (until a step drawn uniformly from 1 to the horizon it only evades the
    /// nearest capturer, then attacks head on; see `pool_scripted_hold`): each candidate also plays
    /// `select_rounds` such rounds, and its mean is that win rate weighted by `select_hold` and the
    /// score of the other opponents by the rest. It changes which snapshot is kept, not what either side
    /// learns: predators that wait at their line for a prey that never comes are not kept over ones that
    /// go and find it. 0: off.
    select_hold: f64 = 0.0,
    /// Teams that alone keep learning over the last `finish_share` of the run's budget: from there on
    /// every other trained agent holds its weights (it still acts as trained agents do, with exploration
    /// noise and any guided episodes), so these teams' last snapshots and final actors are responses to
    /// the others' final policies (the last word in a co-trained run, which its exploitability check then
    /// tests; with `select_teams` the final choice may still pick an earlier snapshot). The stretch is
    /// counted from the budget, so a stage that an `until` rule ends early may never reach it. A
    /// curriculum's best-response runs do not apply it. Empty, or a share of 0: off.
    finish_teams: Vec<String> = Vec::new(),
    /// Share of the run's budget (its episodes or env steps), at its end, in which only `finish_teams`
    /// learn.
    finish_share: f64 = 0.2,
    /// Factor on every reward stored for learning (episode returns and reports stay unscaled): keeps Q
    /// values near unit scale when a scenario's terminal bonuses are large.
    reward_scale: f64 = 1.0,
    /// Per-agent gradient-norm clip of actor and critic updates.
    grad_clip: f64 = 0.5,
    /// Weight of the squared pre-tanh actor output in the actor loss (openai/maddpg: 1e-3).
    actor_reg: f64 = 1e-3,
    /// Agents of one role share one actor (gradients summed); critics stay one per agent.
    share_params: bool = true,
    /// Environments stepped together during collection (one batched actor forward per step for all).
    num_envs: usize = 16,
    /// Env steps between checkpoints (a final checkpoint is always written).
    checkpoint_every: u64 = 100_000,
    /// libtorch intra-op threads of the training thread (0: one when updates run in parallel parts, see
    /// `update_threads`, else libtorch's default of one per core).
    torch_threads: i32 = 0,
    /// Threads of one update round: agents are split into this many parts (agents sharing an actor stay
    /// together), whose gradients are computed in parallel with one libtorch thread each (0: one per
    /// core). 1: one batched computation for all agents on `torch_threads` intra-op threads, the faster on
    /// an idle 2-core machine (`mrs bench --train`: 64–71 against 51–64 rounds/s); parts hold up better
    /// while other processes compete for the cores (no OpenMP thread spinning).
    update_threads: usize = 1,
    /// Episodes averaged for the progress bar's returns and win rate.
    stats_window: usize = 100,
    /// Update rounds between logged update statistics (losses, Q, gradient norms; `--log`).
    log_every: u64 = 50,
    /// Env steps between greedy evaluations during training (no exploration; trained roles by their
    /// current actors, the others as in training), logged as `eval/*` and shown on the progress line.
    /// 0: none.
    eval_every: u64 = 0,
    /// Rounds of each greedy evaluation (`eval_every`), the same rounds every time.
    eval_rounds: u64 = 100,
}

/// Bounds [`Config::validate`] holds sizes to, so that a typo cannot ask for more memory than a
/// machine has (a 4096-wide layer is 16M weights per agent; 65536 environments are ~1 GB of states).
const MAX_WIDTH: usize = 4096;
const MAX_LAYERS: usize = 8;
const MAX_ENVS: usize = crate::sim::MAX_ENVS;
const MAX_BATCH: usize = 1 << 20;
const MAX_BUFFER: usize = 100_000_000;
const MAX_THREADS: usize = 256;
const MAX_N_STEP: usize = 100;

impl Config {
    /// Parts an update round of `agents` agents is split into ([`Config::update_threads`]).
    pub fn update_parts(&self, agents: usize) -> usize {
        let threads = match self.update_threads {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            t => t,
        };
        threads.clamp(1, agents.max(1))
    }

    /// The intra-op threads to set for a run with `agents` agents, `None` for libtorch's default
    /// ([`Config::torch_threads`]): with parallel update parts the training thread stays on one, since a
    /// second OpenMP thread would spin against the parts' threads.
    pub fn intra_op_threads(&self, agents: usize) -> Option<i32> {
        match self.torch_threads {
            0 if self.update_parts(agents) > 1 => Some(1),
            0 => None,
            t => Some(t),
        }
    }

    /// Reads a RON config file; missing fields keep their defaults, unknown ones are errors.
    pub fn load(path: &Path) -> Result<Config, UserError> {
        let text = crate::diagnostic::read_input(path, "config")?;
        Self::parse(path, &text)
    }

    /// Parses RON config text that came from `path` (used for locations in errors).
    pub fn parse(path: &Path, text: &str) -> Result<Config, UserError> {
        let config: Config = ron::from_str(text).map_err(|e| {
            let style = crate::diagnostic::RonStyle {
                prefix: "invalid config: ",
                help: Some("fields are those of `mrs::rl::Config`; see `mrs train --help`"),
                wording: crate::diagnostic::Wording::Ours,
                marks: crate::diagnostic::Marks::Span,
            };
            crate::diagnostic::ron_error(path, text, 0, text, &e, &style)
        })?;
        config.validate().map_err(|m| UserError::plain(format!("{}: {m}", path.display())))?;
        Ok(config)
    }

    /// Checks value ranges (NaN and infinities fail every float check); the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        let pos = |x: f64| x > 0.0 && x.is_finite();
        let non_neg = |x: f64| x >= 0.0 && x.is_finite();
        let checks: [(bool, &str); 36] = [
            ((0.0..=1.0).contains(&self.pool_share), "pool_share must be in 0..=1"),
            ((0.0..=1.0).contains(&self.pool_scripted), "pool_scripted must be in 0..=1"),
            ((0.0..=1.0).contains(&self.pool_scripted_hold), "pool_scripted_hold must be in 0..=1"),
            ((0.0..=1.0).contains(&self.select_hold), "select_hold must be in 0..=1"),
            (
                self.pool_share_teams.iter().all(|t| self.pool_teams.contains(t)),
                "pool_share_teams must be teams of pool_teams (a snapshot plays a pooled team's episodes)",
            ),
            (
                self.pool_scripted_teams.iter().all(|t| self.pool_teams.contains(t)),
                "pool_scripted_teams must be teams of pool_teams (the scripted policy plays a pooled team's episodes)",
            ),
            (self.select_rounds > 0, "select_rounds must be > 0"),
            (
                self.select_teams.is_empty() || !self.pool_teams.is_empty(),
                "select_teams chooses among the snapshots of the opponent pool: set pool_teams too (pool_share: 0 takes snapshots without playing them)",
            ),
            (
                self.pool_every > 0 && (1..=1000).contains(&self.pool_size),
                "pool_every must be > 0 and pool_size in 1..=1000",
            ),
            (pos(self.reward_scale), "reward_scale must be finite and > 0"),
            ((0.0..=1.0).contains(&self.guide_scripted), "guide_scripted must be in 0..=1"),
            ((0.0..=1.0).contains(&self.guide_scripted_final), "guide_scripted_final must be in 0..=1"),
            ((0.0..=1.0).contains(&self.finish_share), "finish_share must be in 0..=1"),
            ((1..=MAX_N_STEP).contains(&self.n_step), "n_step must be in 1..=100"),
            (non_neg(self.guide_bc), "guide_bc must be finite and >= 0"),
            (pos(self.actor_lr) && pos(self.critic_lr), "actor_lr and critic_lr must be finite and > 0"),
            (pos(self.adam_eps), "adam_eps must be finite and > 0"),
            ((0.0..=1.0).contains(&self.gamma), "gamma must be in 0..=1"),
            (self.tau > 0.0 && self.tau <= 1.0, "tau must be in (0, 1]"),
            (self.batch_size > 0, "batch_size must be > 0"),
            (self.batch_size <= MAX_BATCH, "batch_size must be at most 1048576"),
            (self.buffer_size >= self.batch_size, "buffer_size must be >= batch_size"),
            (self.buffer_size <= MAX_BUFFER, "buffer_size must be at most 100000000"),
            (self.update_every > 0, "update_every must be > 0"),
            (self.actor_every > 0, "actor_every must be > 0"),
            (self.num_envs > 0, "num_envs must be > 0"),
            (self.num_envs <= MAX_ENVS, "num_envs must be at most 65536"),
            (self.hidden.iter().all(|&h| h > 0), "hidden widths must be > 0"),
            (
                self.hidden.len() <= MAX_LAYERS && self.hidden.iter().all(|&h| h <= MAX_WIDTH),
                "hidden: at most 8 layers of at most 4096 units",
            ),
            (non_neg(self.explore_noise), "explore_noise must be finite and >= 0"),
            (non_neg(self.explore_noise_final), "explore_noise_final must be finite and >= 0"),
            (pos(self.grad_clip), "grad_clip must be finite and > 0"),
            (non_neg(self.actor_reg), "actor_reg must be finite and >= 0"),
            (self.checkpoint_every > 0, "checkpoint_every must be > 0"),
            ((0..=MAX_THREADS as i32).contains(&self.torch_threads), "torch_threads must be in 0..=256"),
            (
                self.update_threads <= MAX_THREADS && self.stats_window > 0,
                "update_threads must be at most 256 and stats_window > 0",
            ),
        ];
        match checks.iter().find(|(ok, _)| !ok) {
            Some((_, msg)) => Err(msg.to_string()),
            None => Ok(()),
        }
    }

    /// The exploration noise std after `env_steps` env steps (linear decay).
    pub fn noise_at(&self, env_steps: u64) -> f64 {
        self.explore_noise + (self.explore_noise_final - self.explore_noise) * self.decayed(env_steps)
    }

    /// How far the exploration schedule is after `env_steps` env steps: 0 at the start, 1 from
    /// `explore_decay_steps` on (1 at once when that is 0).
    fn decayed(&self, env_steps: u64) -> f64 {
        if self.explore_decay_steps == 0 {
            1.0
        } else {
            (env_steps as f64 / self.explore_decay_steps as f64).min(1.0)
        }
    }

    /// The share of newly started episodes played by the scripted guide after `env_steps` env steps
    /// ([`Config::guide_scripted`], linear decay to [`Config::guide_scripted_final`] over
    /// `explore_decay_steps`).
    pub fn guide_at(&self, env_steps: u64) -> f64 {
        let d = self.decayed(env_steps);
        (self.guide_scripted * (1.0 - d) + self.guide_scripted_final * d).clamp(0.0, 1.0)
    }

    /// The config as pretty RON (what `config.ron` in a run directory holds).
    pub fn to_ron(&self) -> anyhow::Result<String> {
        Ok(ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ron_round_trip_and_partial_files() {
        let c = Config::default();
        let back = Config::parse(Path::new("c.ron"), &c.to_ron().unwrap()).unwrap();
        assert_eq!(c, back);
        let partial = Config::parse(Path::new("c.ron"), "(gamma: 0.9, hidden: [32])").unwrap();
        assert_eq!(partial.gamma, 0.9);
        assert_eq!(partial.hidden, vec![32]);
        assert_eq!(partial.tau, 0.01);
    }

    #[test]
    fn unknown_field_is_located() {
        let e = Config::parse(Path::new("c.ron"), "(\n  gamma: 0.9,\n  gamam: 1.0,\n)").unwrap_err();
        assert!(e.message.starts_with("c.ron:3:"), "{}", e.message);
        assert!(e.message.contains("gamam"), "{}", e.message);
    }

    #[test]
    fn noise_decays_linearly() {
        let c = Config {
            explore_noise: 0.3,
            explore_noise_final: 0.1,
            explore_decay_steps: 100,
            ..Default::default()
        };
        assert!((c.noise_at(0) - 0.3).abs() < 1e-12);
        assert!((c.noise_at(50) - 0.2).abs() < 1e-12);
        assert!((c.noise_at(1000) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn guide_share_decays_to_its_floor() {
        let c = Config { guide_scripted: 0.5, explore_decay_steps: 100, ..Default::default() };
        assert_eq!(c.guide_at(100), 0.0);
        let floor = Config { guide_scripted_final: 0.2, ..c.clone() };
        assert!((floor.guide_at(0) - 0.5).abs() < 1e-12);
        assert!((floor.guide_at(50) - 0.35).abs() < 1e-12);
        assert!((floor.guide_at(1000) - 0.2).abs() < 1e-12);
        let bad = Config { guide_scripted_final: 1.5, ..c.clone() };
        assert!(bad.validate().unwrap_err().contains("guide_scripted_final"));
        let bad = Config { finish_share: -0.1, ..c };
        assert!(bad.validate().unwrap_err().contains("finish_share"));
    }
}
