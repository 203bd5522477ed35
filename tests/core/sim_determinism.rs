//! Same seed → bit-identical trajectories whatever the batch size: B = 1 against B = 64, and a rerun.

use crate::support;

use mrs::env::VecEnv;
use mrs::scenario::ir::Scenario;
use mrs::sim::SimEnv;

/// One environment's trajectory: every observation, reward, mask, flag and outcome, as raw bits.
#[derive(Debug, PartialEq, Default)]
struct Trajectory {
    obs: Vec<u32>,
    final_obs: Vec<u32>,
    rewards: Vec<u32>,
    terms: Vec<u32>,
    mask: Vec<u32>,
    flags: Vec<(bool, bool, i32)>,
}

/// Deterministic actions for env `b`, agent `a`, step `t` (independent of the batch size).
fn action(b: usize, a: usize, t: usize, k: usize) -> f32 {
    let h = (b as u64 * 1_000_003 + a as u64 * 10_007 + t as u64 * 101 + k as u64)
        .wrapping_mul(0x9E37_79B9_7F4A_7C15);
    ((h >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
}

/// Runs `num_envs` environments for `steps` and returns the trajectories of the first `keep`.
fn run(scenario: &Scenario, num_envs: usize, steps: usize, keep: usize, seed: u64) -> Vec<Trajectory> {
    let mut env = SimEnv::new(scenario, None, num_envs).expect("sim builds");
    let spec = env.spec().clone();
    let (na, d, t, ad) = (spec.agents.len(), spec.obs_dim, spec.max_terms, spec.act_dim);
    let mut out: Vec<Trajectory> = (0..keep).map(|_| Trajectory::default()).collect();
    let obs = env.reset(seed).to_vec();
    for (b, tr) in out.iter_mut().enumerate() {
        tr.obs.extend(obs[b * na * d..(b + 1) * na * d].iter().map(|x| x.to_bits()));
    }
    let mut actions = vec![0.0; num_envs * na * ad];
    let mut episodes_ended = 0;
    for step in 0..steps {
        for b in 0..num_envs {
            for a in 0..na {
                for k in 0..ad {
                    actions[(b * na + a) * ad + k] = action(b, a, step, k);
                }
            }
        }
        let s = env.step(&actions);
        for (b, tr) in out.iter_mut().enumerate() {
            let bits =
                |v: &[f32], w: usize| v[b * w..(b + 1) * w].iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            tr.obs.extend(bits(s.obs, na * d));
            tr.final_obs.extend(bits(s.final_obs, na * d));
            tr.rewards.extend(bits(s.rewards, na));
            tr.terms.extend(bits(s.term_rewards, na * t));
            tr.mask.extend(bits(s.mask, na));
            tr.flags.push((s.terminated[b], s.truncated[b], s.outcome[b]));
            if s.terminated[b] || s.truncated[b] {
                episodes_ended += 1;
            }
        }
    }
    assert!(episodes_ended > 0, "the run must cross an automatic reset to test per-episode seeding");
    out
}

fn check(scenario: &Scenario) {
    let steps = 3 * scenario.world.horizon as usize / 2;
    let one = run(scenario, 1, steps, 1, 7);
    let many = run(scenario, 64, steps, 4, 7);
    assert_eq!(one[0], many[0], "env 0 differs between B = 1 and B = 64");
    // Other envs differ from env 0 (seeded by env index), and a rerun is identical.
    assert_ne!(many[0].obs, many[1].obs, "env 1 should not replay env 0");
    let again = run(scenario, 64, steps, 4, 7);
    assert_eq!(many, again, "rerun with the same seed differs");
    let other_seed = run(scenario, 1, steps, 1, 8);
    assert_ne!(one[0].obs, other_seed[0].obs, "a different seed should give a different trajectory");
}

#[test]
fn b1_and_b64_identical_built_scenario_with_random_obstacles() {
    check(&support::sim::scenario(4));
}

#[test]
fn b1_and_b64_identical_shipped_scenarios() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for name in ["scenario1", "scenario2", "scenario3", "scenario4", "iras"] {
        let path = root.join("scenarios").join(format!("{name}.ron"));
        let scenario = mrs::scenario::load(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        check(&scenario);
    }
}

/// Runs `num_envs` environments with `threads` worker threads and returns every step's buffers as raw bits.
fn run_threads(scenario: &Scenario, num_envs: usize, threads: usize, steps: usize) -> (usize, Vec<Vec<u32>>) {
    let mut env = SimEnv::with_threads(scenario, None, num_envs, threads).expect("sim builds");
    let spec = env.spec().clone();
    let (na, ad) = (spec.agents.len(), spec.act_dim);
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let mut out = vec![bits(env.reset(3)), bits(env.mask())];
    let mut actions = vec![0.0; num_envs * na * ad];
    for step in 0..steps {
        for (i, a) in actions.iter_mut().enumerate() {
            let (b, rest) = (i / (na * ad), i % (na * ad));
            *a = action(b, rest / ad, step, rest % ad);
        }
        let s = env.step(&actions);
        out.extend([bits(s.obs), bits(s.final_obs), bits(s.rewards), bits(s.term_rewards), bits(s.mask)]);
        out.push(
            s.terminated.iter().zip(s.truncated).map(|(&t, &u)| u32::from(t) | u32::from(u) << 1).collect(),
        );
        out.push(s.outcome.iter().map(|&o| o as u32).collect());
    }
    (env.shards(), out)
}

#[test]
fn one_shard_and_several_shards_identical() {
    let scenario = support::sim::scenario(4);
    let steps = 3 * scenario.world.horizon as usize / 2;
    // 643 envs: one shard on one thread against 2 threads (5 shards of 128–129 envs, uneven).
    let (one_shards, one) = run_threads(&scenario, 643, 1, steps);
    let (many_shards, many) = run_threads(&scenario, 643, 2, steps);
    assert_eq!(one_shards, 1);
    assert!(many_shards > 2, "2 threads over 643 envs should give several shards, got {many_shards}");
    assert_eq!(one.len(), many.len());
    for (k, (a, b)) in one.iter().zip(&many).enumerate() {
        assert!(a == b, "buffer {k} differs between 1 shard and {many_shards} shards");
    }
    // Audits and states read through the shards agree too (envs 200, 400, 642 live in later shards).
    let mut a = SimEnv::with_threads(&scenario, None, 643, 1).expect("sim");
    let mut b = SimEnv::with_threads(&scenario, None, 643, 2).expect("sim");
    a.reset(3);
    b.reset(3);
    let (mut sa, mut sb) =
        (vec![0.0; 643 * a.spec().agents.len() * 2], vec![0.0; 643 * b.spec().agents.len() * 2]);
    for _ in 0..steps {
        a.scripted_actions(&mut sa);
        b.scripted_actions(&mut sb);
        assert_eq!(sa, sb, "scripted actions differ between shard counts");
        a.step(&sa);
        b.step(&sb);
    }
    for env in [0, 200, 400, 642] {
        assert_eq!(a.audit(env), b.audit(env), "audit of env {env} differs");
    }
}
