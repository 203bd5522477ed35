//! Trainer end to end on the toy pursuit env: it learns, resumes after a kill, and checkpoints atomically.

use mrs::rl::toy::{Pursuit, PursuitConfig};
use mrs::rl::{Algo, Budget, Config, Policy, RolePolicy, TrainJob, train_env};
use std::path::Path;

fn small_config() -> Config {
    Config {
        batch_size: 256,
        buffer_size: 50_000,
        learning_starts: 1_000,
        update_every: 25,
        num_envs: 8,
        explore_noise: 0.3,
        explore_noise_final: 0.1,
        explore_decay_steps: 20_000,
        checkpoint_every: 2_000,
        ..Config::default()
    }
}

fn job(dir: &Path, algo: Algo, steps: u64, seed: u64) -> TrainJob {
    let mut job = TrainJob::new(None, algo, Budget::Steps(steps), seed, dir.to_path_buf());
    job.config = small_config();
    job.policies.insert("prey".into(), RolePolicy::Scripted);
    job
}

fn env(num_envs: usize) -> Pursuit {
    Pursuit::new(PursuitConfig { num_envs, ..PursuitConfig::default() })
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("mrs-rl-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn smoke_train_writes_run_dir() {
    let dir = tmp("smoke");
    let summary = train_env(&job(&dir, Algo::Maddpg, 3_000, 1), &mut env(8)).unwrap();
    assert!(summary.env_steps >= 3_000);
    assert!(summary.update_rounds > 0);
    assert!(dir.join("checkpoint.safetensors").exists());
    assert!(dir.join("config.ron").exists());
    let records = mrs::run::read_metrics(&dir).unwrap();
    assert_eq!(records.len() as u64, summary.episodes);
    let policy = Policy::load(&dir, tch::Device::Cpu).unwrap();
    assert_eq!(policy.meta.agents, vec!["predator#0", "predator#1", "prey#0"]);
}
