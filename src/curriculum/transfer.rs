//! One agent layout for every stage, and which agent's weights each stage starts from (Eq. 20).
//!
//! Eq. (20): the initial policy of the target task is the source task's policy, `π_t^0 = π_s`, through
//! correspondences of states and actions. Here the correspondence is the shared [`SlotLayout`]: every
//! stage runs with the same agent slots (role by role, as many as the largest count of the role in any
//! stage), so observation and action shapes agree and a slot's actor, critic, targets and optimiser state
//! can be copied as they are. Replay buffers are not carried: each stage fills its own.

use crate::compile::{RoleSlots, SlotLayout};
use serde::Serialize;

/// A role as one stage's scenario declares it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct StageRole {
    pub role: String,
    pub team: String,
    pub count: u32,
}

/// Two stages disagree about a role's team, so no layout can serve both.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LayoutConflict {
    /// The stage (0-based) where the disagreement shows.
    pub stage: usize,
    pub role: String,
    pub team: String,
    /// The earlier stage that declared the role, and its team there.
    pub first_stage: usize,
    pub first_team: String,
}

/// The layout fitting every stage: roles in order of first appearance, each with the largest count
/// it has in any stage.
pub fn shared_layout(stages: &[Vec<StageRole>]) -> Result<SlotLayout, LayoutConflict> {
    let mut roles: Vec<(RoleSlots, usize)> = Vec::new();
    for (s, stage) in stages.iter().enumerate() {
        for r in stage {
            match roles.iter_mut().find(|(slots, _)| slots.role == r.role) {
                Some((slots, first)) => {
                    if slots.team != r.team {
                        return Err(LayoutConflict {
                            stage: s,
                            role: r.role.clone(),
                            team: r.team.clone(),
                            first_stage: *first,
                            first_team: slots.team.clone(),
                        });
                    }
                    slots.slots = slots.slots.max(r.count);
                }
                None => {
                    roles.push((RoleSlots { role: r.role.clone(), team: r.team.clone(), slots: r.count }, s))
                }
            }
        }
    }
    Ok(SlotLayout { roles: roles.into_iter().map(|(r, _)| r).collect() })
}

/// Where one agent slot's starting weights come from in a stage.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// From this agent slot of the previous stage (index into the layout's agents).
    Previous(usize),
    /// New networks: the role is new in this stage (or this is the first stage).
    Fresh,
    /// The stage has no robot in this slot; it is masked and its networks are not used.
    Masked,
}

/// One agent slot of a stage.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct SlotTransfer {
    /// `role#index` in the shared layout.
    pub id: String,
    pub source: Source,
}

/// How many robots of `role` a stage has (0 when it lacks the role).
fn count_of(stage: &[StageRole], role: &str) -> u32 {
    stage.iter().find(|r| r.role == role).map_or(0, |r| r.count)
}

/// Per stage, where each slot's starting weights come from.
///
/// A live slot `role#k` takes the previous stage's `role#k` when that was live, else the previous
/// stage's `role#(k mod n)` (a teammate of the same role, when the stage adds robots to a role);
/// a role absent from the previous stage starts fresh. The first stage starts fresh everywhere.
pub fn plan(layout: &SlotLayout, stages: &[Vec<StageRole>]) -> Vec<Vec<SlotTransfer>> {
    let mut out = Vec::with_capacity(stages.len());
    for (s, stage) in stages.iter().enumerate() {
        let mut slots = Vec::new();
        let mut base = 0usize;
        for r in &layout.roles {
            let live = count_of(stage, &r.role);
            let prev = if s == 0 { 0 } else { count_of(&stages[s - 1], &r.role) };
            for k in 0..r.slots {
                let source = if k >= live {
                    Source::Masked
                } else if prev == 0 {
                    Source::Fresh
                } else {
                    Source::Previous(base + (k % prev) as usize)
                };
                slots.push(SlotTransfer { id: format!("{}#{k}", r.role), source });
            }
            base += r.slots as usize;
        }
        out.push(slots);
    }
    out
}

/// The trainer's agent map for one stage: for each agent slot, the previous run's agent whose weights
/// (actor, critic, targets, optimiser state) it starts from; `None` starts fresh.
pub fn agent_map(stage: &[SlotTransfer]) -> Vec<Option<usize>> {
    stage
        .iter()
        .map(|t| match t.source {
            Source::Previous(i) => Some(i),
            Source::Fresh | Source::Masked => None,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stage(roles: &[(&str, &str, u32)]) -> Vec<StageRole> {
        roles
            .iter()
            .map(|(r, t, c)| StageRole { role: r.to_string(), team: t.to_string(), count: *c })
            .collect()
    }

    #[test]
    fn layout_takes_largest_counts_in_first_appearance_order() {
        let stages = [
            stage(&[("predator", "p", 2), ("prey", "o", 1)]),
            stage(&[("predator", "p", 4), ("jammer", "o", 1), ("prey", "o", 2)]),
        ];
        let layout = shared_layout(&stages).unwrap();
        let got: Vec<_> = layout.roles.iter().map(|r| (r.role.as_str(), r.slots)).collect();
        assert_eq!(got, [("predator", 4), ("prey", 2), ("jammer", 1)]);
        assert_eq!(
            layout.agent_ids(),
            ["predator#0", "predator#1", "predator#2", "predator#3", "prey#0", "prey#1", "jammer#0"]
        );
    }

    #[test]
    fn team_disagreement_is_a_conflict() {
        let stages = [stage(&[("jammer", "a", 1)]), stage(&[("prey", "o", 1)]), stage(&[("jammer", "b", 1)])];
        let e = shared_layout(&stages).unwrap_err();
        assert_eq!((e.stage, e.first_stage, e.team.as_str(), e.first_team.as_str()), (2, 0, "b", "a"));
    }

    #[test]
    fn new_role_is_fresh_added_robots_copy_a_teammate_missing_ones_are_masked() {
        let stages = [
            stage(&[("predator", "p", 2), ("prey", "o", 1)]),
            stage(&[("predator", "p", 3), ("prey", "o", 1), ("jammer", "o", 1)]),
            stage(&[("predator", "p", 1), ("prey", "o", 1), ("jammer", "o", 1)]),
        ];
        let layout = shared_layout(&stages).unwrap();
        let plan = plan(&layout, &stages);
        use Source::*;
        let sources = |s: usize| plan[s].iter().map(|t| t.source.clone()).collect::<Vec<_>>();
        // slots: predator#0..2 (0,1,2), prey#0 (3), jammer#0 (4)
        assert_eq!(sources(0), [Fresh, Fresh, Masked, Fresh, Masked]);
        assert_eq!(sources(1), [Previous(0), Previous(1), Previous(0), Previous(3), Fresh]);
        assert_eq!(sources(2), [Previous(0), Masked, Masked, Previous(3), Previous(4)]);
        assert_eq!(agent_map(&plan[1]), [Some(0), Some(1), Some(0), Some(3), None]);
    }
}
