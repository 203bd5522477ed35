//! Scenario → Plan: observation and action layouts per role, the ordered ECS system list, reward terms.
//!
//! Owned by the simulation work; `mrs compile` prints a [`Plan`] (text and stable JSON).

use serde::Serialize;

pub mod layout;
pub mod system;

pub use layout::{ObsLayout, RoleSlots, SelfField, SlotField, SlotLayout};
pub use system::{Phase, System};

use crate::diagnostic::UserError;
use crate::scenario::ir::{ObservationKind, Scenario};
use std::fmt;

/// Version of the JSON schema `mrs compile --format json` prints (docs/PLAN.md); raised when a field
/// changes meaning or is removed.
pub const SCHEMA_VERSION: u32 = 1;

/// Action width: speed and heading, each in −1..1.
pub const ACT_DIM: usize = 2;

/// What `mrs compile` shows: how a scenario becomes a simulation.
#[derive(Debug, Clone, Serialize)]
pub struct Plan {
    pub scenario: String,
    /// Agent slots (curriculum layout or the scenario's own).
    pub slots: SlotLayout,
    /// One entry per agent slot, in agent order.
    pub agents: Vec<AgentSlot>,
    /// Observation width shared by every agent.
    pub obs_dim: usize,
    /// The observation row the simulator writes (`obs_dim` is its width; `observations` spells it out).
    #[serde(skip)]
    pub layout: ObsLayout,
    /// Observation layout per role (slot roles), offsets into the agent's observation row.
    pub observations: Vec<RoleObservation>,
    /// Action layout per role present in the scenario.
    pub actions: Vec<RoleAction>,
    /// ECS systems in execution order: the simulator schedules exactly these.
    pub systems: Vec<System>,
    /// Reward terms per role present in the scenario.
    pub rewards: Vec<RoleRewards>,
    /// Outcomes in priority order.
    pub outcomes: Vec<OutcomePlan>,
}

/// One agent slot and the robot that fills it (if the scenario has it).
#[derive(Debug, Clone, Serialize)]
pub struct AgentSlot {
    pub id: String,
    pub role: String,
    pub team: String,
    /// Whether the scenario has a robot for this slot; absent slots are always masked.
    pub present: bool,
}

/// A named stretch of an observation row.
#[derive(Debug, Clone, Serialize)]
pub struct ObsField {
    pub name: String,
    pub offset: usize,
    pub size: usize,
    /// How the values are computed and normalised.
    pub meaning: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct RoleObservation {
    pub role: String,
    /// Global or local observation in this scenario (only what is masked depends on it, never the layout).
    pub observation: Option<ObservationKind>,
    pub fields: Vec<ObsField>,
}

#[derive(Debug, Clone, Serialize)]
pub struct RoleAction {
    pub role: String,
    /// `action[0]` in −1..1 maps linearly onto `[v_min, v_max]` (m/s).
    pub speed: (f32, f32),
    /// Heading centre `c` in degrees: `action[1]` in −1..1 maps onto the heading `θ = c + a·π`.
    pub heading_center: f32,
    /// The heading map in words (centre, and where the wrap at `a = ±1` points).
    pub heading: String,
    /// How the two outputs become `a = [v, θ]` (`Polar` or `Cartesian`, [`crate::scenario::ir::ActionSpace`]).
    pub space: crate::scenario::ir::ActionSpace,
}

#[derive(Debug, Clone, Serialize)]
pub struct RoleRewards {
    pub role: String,
    pub terms: Vec<TermPlan>,
}

#[derive(Debug, Clone, Serialize)]
pub struct TermPlan {
    pub name: String,
    pub eq: Option<String>,
    pub source: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct OutcomePlan {
    pub name: String,
    pub when: String,
    pub winner: Option<String>,
    pub truncation: bool,
    /// Terminal rewards `(role, expression)`.
    pub rewards: Vec<(String, String)>,
}

/// Compiles a scenario into its [`Plan`], laid out per `slots` (default: the scenario's own counts).
/// Errors when a scenario role is missing from `slots` or has more robots than its slots.
pub fn plan(scenario: &Scenario, slots: Option<&SlotLayout>) -> Result<Plan, UserError> {
    let slots = match slots {
        Some(s) => s.clone(),
        None => SlotLayout::of_scenario(scenario),
    };
    check_slots(scenario, &slots)?;
    let mut agents = Vec::new();
    for rs in &slots.roles {
        let count = scenario.role_id(&rs.role).map_or(0, |r| scenario.roles[r].count);
        for k in 0..rs.slots {
            agents.push(AgentSlot {
                id: format!("{}#{k}", rs.role),
                role: rs.role.clone(),
                team: rs.team.clone(),
                present: k < count,
            });
        }
    }
    let layout = ObsLayout::new(&slots);
    let fields = observation_fields(&slots);
    let observations = slots
        .roles
        .iter()
        .map(|rs| RoleObservation {
            role: rs.role.clone(),
            observation: scenario.role_id(&rs.role).map(|r| scenario.roles[r].observation),
            fields: fields.clone(),
        })
        .collect();
    let actions = scenario
        .roles
        .iter()
        .map(|r| RoleAction {
            role: r.name.clone(),
            speed: r.speed,
            heading_center: r.heading_center,
            heading: heading_words(r.heading_center),
            space: r.action,
        })
        .collect();
    let systems = System::ALL.to_vec();
    let rewards = scenario
        .roles
        .iter()
        .map(|r| RoleRewards {
            role: r.name.clone(),
            terms: r
                .rewards
                .iter()
                .map(|t| TermPlan { name: t.name.clone(), eq: t.eq.clone(), source: t.expr.source.clone() })
                .collect(),
        })
        .collect();
    let outcomes = scenario
        .outcomes
        .iter()
        .map(|o| OutcomePlan {
            name: o.name.clone(),
            when: o.when.source.clone(),
            winner: o.winner.clone(),
            truncation: o.truncation,
            rewards: o
                .rewards
                .iter()
                .map(|(r, e)| (scenario.roles[*r].name.clone(), e.source.clone()))
                .collect(),
        })
        .collect();
    Ok(Plan {
        scenario: scenario.name.clone(),
        obs_dim: layout.dim(),
        layout,
        slots,
        agents,
        observations,
        actions,
        systems,
        rewards,
        outcomes,
    })
}

/// Every scenario role must have a slot entry with the same team and enough slots.
pub fn check_slots(scenario: &Scenario, slots: &SlotLayout) -> Result<(), UserError> {
    for role in &scenario.roles {
        let Some(rs) = slots.roles.iter().find(|s| s.role == role.name) else {
            return Err(UserError::plain(format!(
                "{}: role `{}` has no slots in the shared layout (layout roles: {})",
                scenario.source.display(),
                role.name,
                slots.roles.iter().map(|r| r.role.as_str()).collect::<Vec<_>>().join(", ")
            )));
        };
        if rs.slots < role.count {
            return Err(UserError::plain(format!(
                "{}: role `{}` has {} robots but the shared layout gives it {} slots",
                scenario.source.display(),
                role.name,
                role.count,
                rs.slots
            )));
        }
        if rs.team != role.team {
            return Err(UserError::plain(format!(
                "{}: role `{}` is on team `{}` but the shared layout puts it on team `{}`",
                scenario.source.display(),
                role.name,
                role.team,
                rs.team
            )));
        }
    }
    Ok(())
}

/// The heading map of a role with heading centre `c` degrees, in words ([`Scenario`] role
/// `heading_center`; the map itself is `scenario::ir::Role::heading`).
fn heading_words(c: f32) -> String {
    let wrap = (c + 180.0).rem_euclid(360.0);
    format!("θ = {c}° + a·180° (a = 0 → {c}°, wrap at a = ±1 → {wrap}°)")
}

/// The observation fields of the layout (the same for every role), as [`ObsLayout`] places them.
fn observation_fields(slots: &SlotLayout) -> Vec<ObsField> {
    let mut fields: Vec<ObsField> = SelfField::ALL
        .iter()
        .map(|&f| ObsField {
            name: f.name().into(),
            offset: ObsLayout::own(f),
            size: f.size(),
            meaning: f.meaning().into(),
        })
        .collect();
    for (b, id) in slots.agent_ids().into_iter().enumerate() {
        fields.push(ObsField {
            name: id,
            offset: ObsLayout::slot(b, SlotField::Relative),
            size: ObsLayout::SLOT_BLOCK,
            meaning: SlotField::MEANING.into(),
        });
    }
    fields
}

impl fmt::Display for Plan {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "plan for scenario `{}`", self.scenario)?;
        writeln!(f, "agents ({}):", self.agents.len())?;
        for a in &self.agents {
            let absent = if a.present { "" } else { "  (absent: masked)" };
            writeln!(f, "  {:<12} team {}{absent}", a.id, a.team)?;
        }
        writeln!(f, "observation: {} floats per agent, the same layout for every role", self.obs_dim)?;
        for o in &self.observations {
            let kind = match o.observation {
                Some(k) => format!("{k:?}"),
                None => "absent".into(),
            };
            writeln!(f, "  role {} ({kind} observation)", o.role)?;
        }
        if let Some(o) = self.observations.first() {
            for field in &o.fields {
                writeln!(
                    f,
                    "    [{:>3}..{:>3}) {:<18} {}",
                    field.offset,
                    field.offset + field.size,
                    field.name,
                    field.meaning
                )?;
            }
        }
        writeln!(f, "actions: two outputs in −1..1 per agent")?;
        for a in &self.actions {
            match a.space {
                crate::scenario::ir::ActionSpace::Polar => writeln!(
                    f,
                    "  {:<10} Polar [speed, heading]: speed −1..1 → [{}, {}] m/s, heading {}",
                    a.role, a.speed.0, a.speed.1, a.heading
                )?,
                crate::scenario::ir::ActionSpace::Cartesian => writeln!(
                    f,
                    "  {:<10} Cartesian [x, y]: heading θ = atan2(y, x), speed {} + min(|(x, y)|, 1)·{} m/s",
                    a.role,
                    a.speed.0,
                    a.speed.1 - a.speed.0
                )?,
            }
        }
        writeln!(f, "systems (single-threaded, in order):")?;
        for (i, s) in self.systems.iter().enumerate() {
            writeln!(f, "  {:>2}. {:<12} {:<11} {}", i + 1, s.phase().name(), s.name(), s.doc())?;
        }
        writeln!(f, "rewards:")?;
        for r in &self.rewards {
            writeln!(f, "  {}:", r.role)?;
            for t in &r.terms {
                let eq = t.eq.as_deref().map(|e| format!("Eq. {e}")).unwrap_or_else(|| "-".into());
                writeln!(f, "    {:<14} {:<8} {}", t.name, eq, t.source)?;
            }
        }
        writeln!(f, "outcomes (priority order):")?;
        for o in &self.outcomes {
            let winner = o.winner.as_deref().unwrap_or("draw");
            let kind = if o.truncation { "truncation" } else { "terminal" };
            writeln!(f, "  {:<10} {kind:<10} winner {winner:<9} when {}", o.name, o.when)?;
            for (role, e) in &o.rewards {
                writeln!(f, "    + {role}: {e}")?;
            }
        }
        Ok(())
    }
}
