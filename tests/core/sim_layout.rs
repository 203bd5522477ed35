//! Observation/action layouts: they depend only on the slot layout, absent slots are masked, and the
//! plan lists the systems the simulator runs.

use crate::support;

use mrs::compile::{ObsLayout, RoleSlots, SlotField, SlotLayout};
use mrs::env::VecEnv;
use mrs::scenario::ir::ObservationKind;
use mrs::sim::SimEnv;

fn layout(pred: u32, prey: u32, jam: u32) -> SlotLayout {
    let s = |role: &str, team: &str, slots| RoleSlots { role: role.into(), team: team.into(), slots };
    SlotLayout {
        roles: vec![
            s("predator", "defenders", pred),
            s("prey", "intruders", prey),
            s("jammer", "intruders", jam),
        ],
    }
}

#[test]
fn obs_dim_depends_only_on_slots() {
    let local = support::sim::scenario(0);
    let mut global = support::sim::scenario(2);
    for role in &mut global.roles {
        role.observation = ObservationKind::Global;
        role.sensing_radius = Some(25.0);
    }
    let slots = layout(5, 2, 1);
    let a = mrs::compile::plan(&local, Some(&slots)).expect("plan");
    let b = mrs::compile::plan(&global, Some(&slots)).expect("plan");
    // 6 self floats + 6 per slot × 8 slots.
    assert_eq!(a.obs_dim, 6 + 6 * 8);
    assert_eq!(
        serde_json::to_value(&a.observations[0].fields).unwrap(),
        serde_json::to_value(&b.observations[0].fields).unwrap()
    );
    let own = mrs::compile::plan(&local, None).expect("plan");
    assert_eq!(own.obs_dim, 6 + 6 * 6);
    // A role missing from the layout is a user error.
    let short = SlotLayout { roles: layout(5, 2, 1).roles[..2].to_vec() };
    let err = mrs::compile::plan(&local, Some(&short)).unwrap_err();
    assert!(err.message.contains("jammer"), "{}", err.message);
}

#[test]
fn absent_slots_are_masked_and_zero() {
    let scenario = support::sim::scenario(0);
    let mut env = SimEnv::new(&scenario, Some(&layout(5, 2, 1)), 3).expect("sim");
    let spec = env.spec().clone();
    assert_eq!(spec.agents.len(), 8);
    assert_eq!(spec.agents[4].id, "predator#4");
    let obs = env.reset(1).to_vec();
    let mask = env.mask().to_vec();
    let d = spec.obs_dim;
    for b in 0..3 {
        // predator#4 (slot 4) and prey#1 (slot 6) are absent.
        assert_eq!(&mask[b * 8..(b + 1) * 8], &[1.0, 1.0, 1.0, 1.0, 0.0, 1.0, 0.0, 1.0]);
        let row = &obs[(b * 8 + 4) * d..(b * 8 + 5) * d];
        assert!(row.iter().all(|&x| x == 0.0));
        // The prey (global observation) sees every present robot: visible flags of present slots are 1,
        // absent slots 0.
        let prey = &obs[(b * 8 + 5) * d..(b * 8 + 6) * d];
        let flags: Vec<f32> = (0..8).map(|k| prey[ObsLayout::slot(k, SlotField::Visible)]).collect();
        assert_eq!(flags, [1.0, 1.0, 1.0, 1.0, 0.0, 1.0, 0.0, 1.0]);
    }
    let actions = vec![0.5; 3 * 8 * 2];
    let step = env.step(&actions);
    assert_eq!(step.rewards.len(), 3 * 8);
    assert_eq!(step.rewards[4], 0.0);
}

#[test]
fn plan_lists_the_schedule() {
    let plan = mrs::compile::plan(&support::sim::scenario(0), None).expect("plan");
    let phases: Vec<&str> = plan.systems.iter().map(|s| s.phase().name()).collect();
    let mut dedup = phases.clone();
    dedup.dedup();
    assert_eq!(dedup, ["Act", "Move", "Sense", "Communicate", "Reward", "Outcome", "Observe"]);
    let text = plan.to_string();
    assert!(text.contains("comm           Eq. 8"), "{text}");
}
