//! Episode start: random obstacles and spawn positions, seeded per environment from
//! `(seed, env index, episode count)` only, so trajectories do not depend on the batch size.

use super::geometry::Solid;
use super::model::{EnvState, Model};
use crate::scenario::ir::{RandomShape, Shape};
use glam::Vec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Attempts per random obstacle or spawn point before giving up on it.
const MAX_TRIES: usize = 200;

/// SplitMix64 finaliser: spreads `(seed, env, episode)` into an RNG seed.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The RNG of episode `episode` of environment `env` under `seed`.
pub fn episode_rng(seed: u64, env: usize, episode: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(mix(mix(mix(seed) ^ env as u64) ^ episode))
}

/// Starts a new episode in `s`: places obstacles and robots, clears flags, and computes sensing and
/// comms (the stages after a move, up to but excluding rewards) so the first observation sees them.
pub fn reset_env(m: &Model, s: &mut EnvState, seed: u64, env: usize, episode: u64) {
    let mut rng = episode_rng(seed, env, episode);
    s.seed = seed;
    s.episode = episode;
    place_obstacles(m, &mut rng, &mut s.obstacles);
    for r in 0..m.n {
        s.pos[r] = spawn_point(&m.spawns[m.role_of[r]], &s.obstacles, &mut rng);
    }
    start_episode(m, s);
}

/// Clears the per-episode state of `s` (positions and obstacles kept) and runs the post-move stages
/// that derive sensing and comms.
pub fn start_episode(m: &Model, s: &mut EnvState) {
    s.vel.fill(Vec2::ZERO);
    s.destroyed.fill(false);
    s.live_at_start.fill(true);
    s.hit.fill(false);
    s.hit_mask = 0;
    s.step = 0;
    s.terms.fill(0.0);
    s.total.fill(0.0);
    s.outcome = -1;
    s.terminated = false;
    s.truncated = false;
    super::systems::run_stages(m, s, crate::compile::System::on_reset);
}

/// Fixed obstacles plus the scenario's random ones, placed under their constraints.
fn place_obstacles(m: &Model, rng: &mut ChaCha8Rng, out: &mut Vec<Solid>) {
    out.clear();
    out.extend(m.fixed_obstacles.iter().cloned());
    for (k, spec) in m.scenario.obstacles.random.iter().enumerate() {
        if !m.feasible_generators[k] {
            continue;
        }
        for _ in 0..spec.count {
            if let Some(solid) = try_place(m, spec, rng, out) {
                out.push(solid);
            }
        }
    }
}

/// Which random obstacle generators admit a placement: a trial placement of one obstacle each (fixed
/// seed, `MAX_TRIES` attempts per obstacle, up to its count).
pub fn feasible_generators(m: &Model) -> Vec<bool> {
    let mut rng = episode_rng(0, 0, 0);
    // Each generator alone, against the fixed obstacles.
    m.scenario
        .obstacles
        .random
        .iter()
        .map(|spec| {
            (0..spec.count.max(1)).any(|_| try_place(m, spec, &mut rng, &m.fixed_obstacles).is_some())
        })
        .collect()
}

/// One obstacle of `spec` satisfying its constraints against `placed`, or `None` after `MAX_TRIES`.
fn try_place(
    m: &Model,
    spec: &crate::scenario::ir::RandomObstacles,
    rng: &mut ChaCha8Rng,
    placed: &[Solid],
) -> Option<Solid> {
    for _ in 0..MAX_TRIES {
        let shape = match spec.kind {
            RandomShape::Circle { radius } => {
                let r = uniform(rng, radius);
                let c = Vec2::new(uniform(rng, (r, m.world.x - r)), uniform(rng, (r, m.world.y - r)));
                Shape::Circle { center: c, radius: r }
            }
            RandomShape::Rect { width, height } => {
                let (w, h) = (uniform(rng, width), uniform(rng, height));
                let min = Vec2::new(uniform(rng, (0.0, m.world.x - w)), uniform(rng, (0.0, m.world.y - h)));
                Shape::Rect { min, max: min + Vec2::new(w, h) }
            }
        };
        let solid = Solid::new(&shape);
        let clear_of_areas = spec.avoid_areas.iter().all(|&a| !m.areas[a].overlaps(&solid));
        let clear_of_spawns = !spec.avoid_spawns || m.spawns.iter().all(|sp| !sp.overlaps(&solid));
        let gap_ok = placed.iter().all(|o| !o.overlaps(&solid) && o.gap(&solid) >= spec.min_gap);
        if clear_of_areas && clear_of_spawns && gap_ok {
            return Some(solid);
        }
    }
    None
}

fn uniform(rng: &mut ChaCha8Rng, (lo, hi): (f32, f32)) -> f32 {
    if hi > lo { rng.random_range(lo..hi) } else { lo }
}

/// A point uniform in `region` (rejection from its bounding box) and outside every obstacle.
fn spawn_point(region: &Solid, obstacles: &[Solid], rng: &mut ChaCha8Rng) -> Vec2 {
    let (lo, hi) = region.bounds();
    let mut p = (lo + hi) * 0.5;
    for _ in 0..MAX_TRIES {
        p = Vec2::new(uniform(rng, (lo.x, hi.x)), uniform(rng, (lo.y, hi.y)));
        if region.contains(p) && !obstacles.iter().any(|o| o.contains(p)) {
            break;
        }
    }
    p
}
