//! Scenario → Plan: observation and action layouts per role, the ordered ECS system list, reward terms.
//!
//! Owned by the simulation work; `mrs compile` prints a [`Plan`] (text and stable JSON).

use serde::Serialize;

/// Agent slots per role for a layout shared across scenarios (curricula, Eq. 20): each role gets
/// `slots` agent slots; a scenario with fewer robots of a role (or without the role) masks the rest.
/// Roles are in slot order; agents are numbered role by role.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct SlotLayout {
    pub roles: Vec<RoleSlots>,
}

/// One role's slots in a [`SlotLayout`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct RoleSlots {
    pub role: String,
    pub team: String,
    pub slots: u32,
}
