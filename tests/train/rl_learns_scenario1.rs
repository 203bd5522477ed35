//! Does it learn on the real simulator (issue 4, issue 10): MADDPG predators trained in scenario 1 against
//! the scripted prey win far more evaluation rounds than random predators against the same prey, for each
//! of [`SEEDS`]: per seed, the trained win rate's Wilson 95% interval lies wholly above the random one and
//! the rate is at least [`SEED_MARGIN`] above random; over the seeds, the mean trained rate is at least
//! [`MEAN_MARGIN`] above random.
//!
//! Budget and settings ([`config`], `torch_threads: 1`; the seeds train concurrently, one thread each):
//! 40 000 env steps per seed (16 envs), one update round every 4 env steps (9 500 rounds at batch 256),
//! Adam 1e-3 (actor) and 3e-3 (critic), one shared actor per role, exploration noise 0.3 → 0.05 over the
//! run; scenario 1's roles declare `Cartesian` actions. Measured on the 2-core machine (1024 rounds,
//! random predators 0.6% [0.3, 1.3]): seed 1 86.2% [84.0, 88.2], seed 2 87.4% [85.2, 89.3], seed 3 91.3%
//! [89.4, 92.9]; 145 s per seed with the three seeds sharing the two cores.
//!
//! The bars are high on purpose: with the former `[speed, heading]` actions the same settings gave 54.5%,
//! 4.5% and 62.7% (seed 2 stalled), so a change that breaks what makes the predators learn (the action
//! map, the update, the recipe) fails here, while the 25-point slack under the lowest measured seed absorbs
//! float-level changes of a trajectory.

use mrs::rl::eval::{EvalReport, Rounds, Source, evaluate_env};
use mrs::rl::{Algo, Budget, Config, RolePolicy, TrainJob, train};
use mrs::sim::SimEnv;
use std::path::{Path, PathBuf};

/// Evaluation rounds per policy (deterministic: eval seed 99, 32 envs).
const ROUNDS: u64 = 1024;
/// Env steps of training per seed.
const STEPS: u64 = 40_000;
/// Training seeds; each must clear the bar on its own.
const SEEDS: [u64; 3] = [1, 2, 3];
/// Win-rate points every trained seed must gain over random predators, on top of separated intervals.
const SEED_MARGIN: f64 = 0.6;
/// Win-rate points the mean over seeds must gain over random predators.
const MEAN_MARGIN: f64 = 0.75;

fn config() -> Config {
    Config {
        batch_size: 256,
        buffer_size: 100_000,
        learning_starts: 2_000,
        update_every: 4,
        num_envs: 16,
        actor_lr: 1e-3,
        critic_lr: 3e-3,
        share_params: true,
        explore_noise: 0.3,
        explore_noise_final: 0.05,
        explore_decay_steps: STEPS,
        checkpoint_every: 1_000_000,
        torch_threads: 1,
        // Pinned: the numbers above were measured with the update in two parts (predators | prey).
        update_threads: 2,
        // Pinned: no scripted demonstrations, so this tests what the critic and actor learn by themselves.
        // With the defaults' guide (`guide_scripted` 0.5, `guide_bc` 10) decaying over these 40k steps the
        // seeds gave 73.0%, 58.5% and 93.9%: demonstrations still in play at the end of a short run hold
        // scenario 1 back (at the benchmark's 60k, decaying by 50k, they give 89.8–96.0%).
        guide_scripted: 0.0,
        guide_label: false,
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
    let rounds = Rounds::new(ROUNDS, 99, tch::Device::Cpu);
    evaluate_env(&mut env, predators, &Source::Scripted, &rounds).expect("eval")
}

/// Trains predators with `seed` against the scripted prey and evaluates them; also returns wall seconds.
fn train_and_eval(seed: u64) -> (EvalReport, f64) {
    let started = std::time::Instant::now();
    let dir = tmp(&format!("seed{seed}"));
    let mut job = TrainJob::new(Some(scenario()), Algo::Maddpg, Budget::Steps(STEPS), seed, dir.clone());
    job.config = config();
    job.policies.insert("prey".into(), RolePolicy::Scripted);
    let summary = train(&job).expect("training runs");
    assert!(summary.update_rounds >= 9_000, "seed {seed}: {} update rounds", summary.update_rounds);
    let trained = eval(&Source::Run(dir.clone()));
    let _ = std::fs::remove_dir_all(&dir);
    (trained, started.elapsed().as_secs_f64())
}

#[test]
fn maddpg_predators_beat_random_ones_in_scenario1() {
    let random = eval(&Source::Random);
    eprintln!("random predators: {:?}", random.wins);
    // One thread per seed (each libtorch-single-threaded): the seeds share the machine's cores.
    let results: Vec<(u64, EvalReport, f64)> = std::thread::scope(|s| {
        let runs: Vec<_> = SEEDS
            .iter()
            .map(|&seed| {
                s.spawn(move || {
                    let (report, secs) = train_and_eval(seed);
                    (seed, report, secs)
                })
            })
            .collect();
        runs.into_iter().map(|h| h.join().expect("training thread")).collect()
    });
    for (seed, trained, secs) in &results {
        eprintln!("seed {seed}: trained {:?} vs random {:?} ({secs:.1}s)", trained.wins, random.wins);
    }
    for (seed, trained, _) in &results {
        assert!(
            trained.wins.lo > random.wins.hi,
            "seed {seed}: trained win rate {:?} not clearly above random {:?}",
            trained.wins,
            random.wins
        );
        assert!(
            trained.wins.rate >= random.wins.rate + SEED_MARGIN,
            "seed {seed}: trained {:.3} vs random {:.3}: margin under {:.0} points",
            trained.wins.rate,
            random.wins.rate,
            SEED_MARGIN * 100.0
        );
    }
    let mean = results.iter().map(|(_, t, _)| t.wins.rate).sum::<f64>() / results.len() as f64;
    assert!(
        mean >= random.wins.rate + MEAN_MARGIN,
        "mean trained win rate {mean:.3} vs random {:.3}: margin under {:.0} points",
        random.wins.rate,
        MEAN_MARGIN * 100.0
    );
}
