//! `mrs bench` for the simulator: random actions through the full pipeline, env-steps/s (and threads used;
//! `MRS_SIM_THREADS` sets the thread count).

use crate::env::VecEnv;
use rand::{Rng, SeedableRng};
use std::time::Instant;

/// Runs the simulator benchmark and prints `env_steps_per_s`.
pub fn run(path: &std::path::Path, envs: usize, steps: usize, seed: u64, json: bool) -> anyhow::Result<()> {
    let scenario = crate::scenario::load(path)?;
    anyhow::ensure!(envs >= 1 && steps >= 1, "--envs and --steps must be at least 1");
    let mut env = super::SimEnv::new(&scenario, None, envs)?;
    let spec = env.spec().clone();
    for (k, count) in env.model().infeasible_generators() {
        eprintln!(
            "warning: {}: random obstacles #{k} ({count}): no placement satisfies the constraints \
             (avoid_areas, avoid_spawns, min_gap); none are placed",
            path.display()
        );
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x5EED);
    let mut actions = vec![0.0f32; spec.num_envs * spec.agents.len() * spec.act_dim];
    env.reset(seed);
    let mut episodes = 0u64;
    let start = Instant::now();
    for _ in 0..steps {
        for a in actions.iter_mut() {
            *a = rng.random_range(-1.0..1.0);
        }
        let step = env.step(&actions);
        episodes += step.terminated.iter().zip(step.truncated).filter(|(t, u)| **t || **u).count() as u64;
    }
    let secs = start.elapsed().as_secs_f64();
    let env_steps = (envs * steps) as f64;
    let rate = env_steps / secs;
    if json {
        println!(
            "{}",
            serde_json::json!({
                "scenario": scenario.name,
                "envs": envs,
                "threads": env.threads(),
                "shards": env.shards(),
                "steps": steps,
                "seconds": secs,
                "episodes": episodes,
                "env_steps_per_s": rate,
            })
        );
    } else {
        println!(
            "{}: {} envs × {} steps on {} thread(s) in {secs:.3} s ({episodes} episodes): {rate:.0} env-steps/s",
            scenario.name,
            envs,
            steps,
            env.threads()
        );
    }
    Ok(())
}
