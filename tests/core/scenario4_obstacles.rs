//! Scenario 4 really places its random obstacles (4 per episode, MODEL.md: not on spawn regions).

use mrs::env::VecEnv;
use mrs::scenario::ir::Shape;
use mrs::sim::SimEnv;
use std::path::Path;

#[test]
fn scenario4_places_four_obstacles_clear_of_spawns_and_the_protected_band() {
    let scenario = mrs::scenario::load(Path::new("scenarios/scenario4.ron")).expect("scenario 4 loads");
    let mut env = SimEnv::new(&scenario, None, 16).expect("simulator builds");
    env.reset(7);
    for b in 0..16 {
        let obstacles = env.audit(b).obstacles;
        assert_eq!(obstacles.len(), 4, "env {b}: {obstacles:?}");
        for o in &obstacles {
            let Shape::Circle { center, radius } = o else { panic!("scenario 4 declares circles: {o:?}") };
            assert!((6.0..=12.0).contains(radius), "radius {radius}");
            // Protected band is x < 40, predator spawn x in 40..80, prey/jammer spawn x > 160.
            assert!(center.x - radius >= 80.0 && center.x + radius <= 160.0, "centre {center} r {radius}");
        }
    }
}
