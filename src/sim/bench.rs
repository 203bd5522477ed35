//! `mrs bench` for the simulator: random actions through the full pipeline, env-steps/s (and threads used;
//! `MRS_SIM_THREADS` sets the thread count).

use crate::env::VecEnv;
use std::time::Instant;

/// What one simulator benchmark measured (`mrs bench --json` prints it as one object).
#[derive(Debug, Clone, serde::Serialize)]
pub struct SimBench {
    pub scenario: String,
    pub envs: usize,
    pub threads: usize,
    pub shards: usize,
    pub steps: usize,
    pub seconds: f64,
    pub episodes: u64,
    pub env_steps_per_s: f64,
    /// Problems worth a warning on stderr (random obstacle groups that never place).
    #[serde(skip)]
    pub warnings: Vec<String>,
}

/// Runs the simulator benchmark: `steps` steps of `envs` environments of the scenario at `path` on
/// random actions.
pub fn run(path: &std::path::Path, envs: usize, steps: usize, seed: u64) -> anyhow::Result<SimBench> {
    let scenario = crate::scenario::load(path)?;
    anyhow::ensure!(envs >= 1 && steps >= 1, "--envs and --steps must be at least 1");
    let mut env = super::SimEnv::new(&scenario, None, envs)?;
    let spec = env.spec().clone();
    let warnings = env
        .model()
        .infeasible_generators()
        .into_iter()
        .map(|(k, count)| {
            format!(
                "{}: random obstacles #{k} ({count}): no placement satisfies the constraints \
                 (avoid_areas, avoid_spawns, min_gap); none are placed",
                path.display()
            )
        })
        .collect();
    let mut rng = ActionRng(seed ^ 0x5EED_5EED_5EED_5EED);
    let mut actions = vec![0.0f32; spec.num_envs * spec.agents.len() * spec.act_dim];
    env.reset(seed);
    let mut episodes = 0u64;
    let start = Instant::now();
    for _ in 0..steps {
        for a in actions.iter_mut() {
            *a = rng.next();
        }
        let step = env.step(&actions);
        episodes += step.terminated.iter().zip(step.truncated).filter(|(t, u)| **t || **u).count() as u64;
    }
    let seconds = start.elapsed().as_secs_f64();
    Ok(SimBench {
        scenario: scenario.name.clone(),
        envs,
        threads: env.threads(),
        shards: env.shards(),
        steps,
        seconds,
        episodes,
        env_steps_per_s: (envs * steps) as f64 / seconds,
        warnings,
    })
}

/// The benchmark's random actions: xorshift64 (as cheap as the plain-loop reference's generator, so
/// that the benchmark times the simulator rather than a cryptographic-grade action generator).
struct ActionRng(u64);

impl ActionRng {
    /// The next action value, uniform in [−1, 1).
    fn next(&mut self) -> f32 {
        let s = &mut self.0;
        *s ^= *s << 13;
        *s ^= *s >> 7;
        *s ^= *s << 17;
        (*s >> 40) as f32 / (1u64 << 23) as f32 - 1.0
    }
}

impl std::fmt::Display for SimBench {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {} envs × {} steps on {} thread(s) in {:.3} s ({} episodes): {:.0} env-steps/s",
            self.scenario,
            self.envs,
            self.steps,
            self.threads,
            self.seconds,
            self.episodes,
            self.env_steps_per_s
        )
    }
}
