//! `mrs bench` for the simulator: random actions through the full pipeline, env-steps/s (and threads used;
//! `MRS_SIM_THREADS` sets the thread count); with `--profile`, the time per system per step.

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
    /// With `--profile`: a second run of as many steps with every system timed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub profile: Option<Profile>,
    /// Problems worth a warning on stderr (random obstacle groups that never place).
    #[serde(skip)]
    pub warnings: Vec<String>,
}

/// Time per system per step, from a run with every system timed (`mrs bench --profile`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Profile {
    /// Wall seconds of the timed run (timing adds two clock reads per system and shard per step).
    pub seconds: f64,
    /// The schedule's systems in order, then `other`: the rest of a step (copying actions in and
    /// buffers out, waking and waiting for the workers), the wall time less the systems' time per thread.
    pub systems: Vec<SystemTime>,
}

/// One row of a [`Profile`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct SystemTime {
    pub system: String,
    pub phase: String,
    /// Microseconds per step (of the whole batch), summed over threads.
    pub us_per_step: f64,
    /// Nanoseconds per env-step.
    pub ns_per_env_step: f64,
    /// Fraction of the systems' and `other`'s total.
    pub share: f64,
}

/// Runs the simulator benchmark: `steps` steps of `envs` environments of the scenario at `path` on
/// random actions; with `profile`, a second run of as many steps times every system.
pub fn run(
    path: &std::path::Path,
    envs: usize,
    steps: usize,
    seed: u64,
    profile: bool,
) -> anyhow::Result<SimBench> {
    let scenario = crate::scenario::load(path)?;
    for (flag, n) in [("--num-envs", envs), ("--steps", steps)] {
        if n == 0 {
            return Err(
                crate::diagnostic::UserError::plain(format!("{flag} 0: at least one is needed")).into()
            );
        }
    }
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
    let profile = profile.then(|| {
        env.set_profiling(true);
        let start = Instant::now();
        for _ in 0..steps {
            for a in actions.iter_mut() {
                *a = rng.next();
            }
            env.step(&actions);
        }
        let wall = start.elapsed().as_secs_f64();
        env.set_profiling(false);
        let mut rows: Vec<(String, String, f64)> = env
            .profile()
            .into_iter()
            .map(|(s, secs)| (s.name().to_string(), s.phase().name().to_string(), secs))
            .collect();
        let threads = env.threads() as f64;
        let in_systems: f64 = rows.iter().map(|r| r.2).sum();
        rows.push(("other".into(), "-".into(), (wall * threads - in_systems).max(0.0)));
        let total: f64 = rows.iter().map(|r| r.2).sum();
        Profile {
            seconds: wall,
            systems: rows
                .into_iter()
                .map(|(system, phase, secs)| SystemTime {
                    system,
                    phase,
                    us_per_step: secs / steps as f64 * 1e6,
                    ns_per_env_step: secs / (steps * envs) as f64 * 1e9,
                    share: if total > 0.0 { secs / total } else { 0.0 },
                })
                .collect(),
        }
    });
    Ok(SimBench {
        scenario: scenario.name.clone(),
        envs,
        threads: env.threads(),
        shards: env.shards(),
        steps,
        seconds,
        episodes,
        env_steps_per_s: (envs * steps) as f64 / seconds,
        profile,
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
        )?;
        if let Some(p) = &self.profile {
            writeln!(f)?;
            writeln!(f, "profile ({:.3} s with every system timed; times summed over threads):", p.seconds)?;
            writeln!(
                f,
                "{:<12} {:<12} {:>10} {:>14} {:>7}",
                "system", "phase", "µs/step", "ns/env-step", "share"
            )?;
            for row in &p.systems {
                writeln!(
                    f,
                    "{:<12} {:<12} {:>10.1} {:>14.1} {:>6.1}%",
                    row.system,
                    row.phase,
                    row.us_per_step,
                    row.ns_per_env_step,
                    row.share * 100.0
                )?;
            }
        }
        Ok(())
    }
}
