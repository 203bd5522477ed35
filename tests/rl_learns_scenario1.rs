//! Does it learn on the real simulator (issue 4): MADDPG predators trained in scenario 1 against the
//! scripted prey win clearly more evaluation rounds than random predators against the same prey, for two
//! seeds: the trained Wilson 95% interval lies wholly above the random one, and above a stated margin.
//!
//! Budget and settings (`torch_threads: 1`): 20 000 env steps per seed (16 envs), one update round every
//! 4 env steps (4 500 rounds at batch 256), Adam 3e-3, one shared actor per role. Measured on the 2-core
//! machine (512 rounds each, vs random predators 0.6% [0.2, 1.7]): seed 1 8.8% [6.6, 11.6], seed 2 5.9%
//! [4.1, 8.2]; ~85-120 s wall for the whole test. Seeds 3 and 4 (not run here) gave 7.2% and 3.7%, and
//! 30 000 steps gave 3.5-24% depending on the seed: the win rate is noisy along training, so the budget
//! is fixed rather than "more is better". The defaults (batch 1024, learning_starts 25 600, one round per
//! 100 steps) need far more steps than a CI budget allows.

use mrs::rl::eval::{EvalReport, Source, evaluate_env};
use mrs::rl::{Algo, Budget, Config, RolePolicy, TrainJob, train};
use mrs::sim::SimEnv;
use std::path::{Path, PathBuf};

/// Evaluation rounds per policy (deterministic: eval seed 99, 32 envs).
const ROUNDS: u64 = 512;
/// Env steps of training per seed.
const STEPS: u64 = 20_000;

fn config() -> Config {
    Config {
        batch_size: 256,
        buffer_size: 100_000,
        learning_starts: 2_000,
        update_every: 4,
        num_envs: 16,
        actor_lr: 3e-3,
        critic_lr: 3e-3,
        share_params: true,
        explore_noise: 0.3,
        explore_noise_final: 0.05,
        explore_decay_steps: 40_000,
        checkpoint_every: 1_000_000,
        torch_threads: 1,
        ..Config::default()
    }
}

fn scenario() -> mrs::scenario::ir::Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/scenario1.ron");
    mrs::scenario::load(&path).expect("scenario 1 loads")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mrs-learn-s1-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn eval(predators: &Source) -> EvalReport {
    let mut env = SimEnv::new(&scenario(), None, 32).expect("sim env");
    evaluate_env(&mut env, predators, &Source::Scripted, ROUNDS, 99, tch::Device::Cpu).expect("eval")
}

#[test]
fn maddpg_predators_beat_random_ones_in_scenario1() {
    let random = eval(&Source::Random);
    eprintln!("random predators: {:?}", random.wins);
    for seed in [1, 2] {
        let started = std::time::Instant::now();
        let dir = tmp(&format!("seed{seed}"));
        let mut job = TrainJob::new(Some(scenario()), Algo::Maddpg, Budget::Steps(STEPS), seed, dir.clone());
        job.config = config();
        job.policies.insert("prey".into(), RolePolicy::Scripted);
        let summary = train(&job).expect("training runs");
        assert!(summary.update_rounds >= 4_000, "{} update rounds", summary.update_rounds);
        let trained = eval(&Source::Run(dir.clone()));
        eprintln!(
            "seed {seed}: trained {:?} vs random {:?} ({:.1}s)",
            trained.wins,
            random.wins,
            started.elapsed().as_secs_f64()
        );
        assert!(
            trained.wins.lo > random.wins.hi,
            "seed {seed}: trained win rate {:?} not clearly above random {:?}",
            trained.wins,
            random.wins
        );
        // A stated margin on top of separated intervals: at least 4 points more wins than random.
        assert!(
            trained.wins.rate >= random.wins.rate + 0.04,
            "seed {seed}: trained {:.3} vs random {:.3}: margin under 4 points",
            trained.wins.rate,
            random.wins.rate
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
