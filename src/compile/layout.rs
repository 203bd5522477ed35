//! Layouts: the agent slots of a scenario or curriculum ([`SlotLayout`]) and the observation row every
//! agent gets ([`ObsLayout`]): the offsets `sim::systems::observe` writes at and `mrs compile` prints.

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

impl SlotLayout {
    /// The scenario's own layout: one slot per robot, roles in declaration order.
    pub fn of_scenario(scenario: &crate::scenario::ir::Scenario) -> SlotLayout {
        SlotLayout {
            roles: scenario
                .roles
                .iter()
                .map(|r| RoleSlots { role: r.name.clone(), team: r.team.clone(), slots: r.count })
                .collect(),
        }
    }

    /// Total agent slots.
    pub fn total(&self) -> usize {
        self.roles.iter().map(|r| r.slots as usize).sum()
    }

    /// Agent ids `role#index`, role by role.
    pub fn agent_ids(&self) -> Vec<String> {
        self.roles.iter().flat_map(|r| (0..r.slots).map(move |k| format!("{}#{k}", r.role))).collect()
    }
}

/// For a block's field enum with `ALL` (its fields in block order) and `size`: `offset`, the sizes of
/// the fields before a field, and `WIDTH`, the block's width.
macro_rules! block_fields {
    ($field:ty) => {
        impl $field {
            /// Offset of the field within its block: the sizes of the fields before it.
            pub const fn offset(self) -> usize {
                let mut offset = 0;
                let mut i = 0;
                while (Self::ALL[i] as usize) < (self as usize) {
                    offset += Self::ALL[i].size();
                    i += 1;
                }
                offset
            }

            /// Width of the block: the sizes of all its fields.
            pub const WIDTH: usize = {
                let last = Self::ALL[Self::ALL.len() - 1];
                last.offset() + last.size()
            };
        }
    };
}

block_fields!(SelfField);
block_fields!(SlotField);

/// The fields of the block that opens every observation row: the agent's own state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SelfField {
    /// Own `(x, y)`, 2 floats.
    Position,
    /// Own velocity, 2 floats.
    Velocity,
    /// Own comm radius, 1 float.
    CommRadius,
    /// Steps taken over the horizon, 1 float.
    Time,
}

impl SelfField {
    /// The fields in row order.
    pub const ALL: [SelfField; 4] =
        [SelfField::Position, SelfField::Velocity, SelfField::CommRadius, SelfField::Time];

    /// Floats the field takes.
    pub const fn size(self) -> usize {
        match self {
            SelfField::Position | SelfField::Velocity => 2,
            SelfField::CommRadius | SelfField::Time => 1,
        }
    }

    /// The field's name in `mrs compile`.
    pub const fn name(self) -> &'static str {
        match self {
            SelfField::Position => "self.position",
            SelfField::Velocity => "self.velocity",
            SelfField::CommRadius => "self.comm_radius",
            SelfField::Time => "self.time",
        }
    }

    /// How the values are computed and normalised.
    pub const fn meaning(self) -> &'static str {
        match self {
            SelfField::Position => "own (x, y) scaled to −1..1 over the world",
            SelfField::Velocity => "own velocity of the last move / own v_max",
            SelfField::CommRadius => "own comm radius r_c (Eq. 3) / the world's larger side; 0 without comm",
            SelfField::Time => "steps taken / horizon",
        }
    }
}

/// The fields of the block each agent slot gets after the self block: what the observing agent sees
/// of the slot's robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SlotField {
    /// Relative `(dx, dy)` over the world size, 2 floats.
    Relative,
    /// 1 when the robot is visible, 1 float.
    Visible,
    /// 1 when the robot is directly linked to the observer, 1 float.
    Linked,
    /// The robot's velocity of its last move over the observer's own v_max, 2 floats: what the scripted
    /// predators intercept with (`sim::scripted`), so a trained actor can see it too.
    Velocity,
}

impl SlotField {
    /// The fields in block order.
    pub const ALL: [SlotField; 4] =
        [SlotField::Relative, SlotField::Visible, SlotField::Linked, SlotField::Velocity];

    /// Floats the field takes.
    pub const fn size(self) -> usize {
        match self {
            SlotField::Relative | SlotField::Velocity => 2,
            SlotField::Visible | SlotField::Linked => 1,
        }
    }

    /// What a slot block holds, in words (`mrs compile` prints it once per slot).
    pub const MEANING: &'static str = "relative (dx, dy) / world size, visible flag, linked flag, velocity (vx, vy) / own v_max; all 0 when not \
                                       visible (absent, destroyed, or under local observation neither in the \
                                       group nor joint-sensed)";
}

/// The observation row of one agent: the self block ([`SelfField`]s), then one block of
/// [`SlotField`]s per agent slot of the layout, in agent order. The same for every role, and it depends
/// only on the number of slots, so policies keep their shapes across the stages of a curriculum.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ObsLayout {
    /// Agent slots, each with its own block.
    pub slots: usize,
}

impl ObsLayout {
    /// Width of the self block.
    pub const SELF_BLOCK: usize = SelfField::WIDTH;
    /// Width of one slot block.
    pub const SLOT_BLOCK: usize = SlotField::WIDTH;

    /// The layout for `slots`.
    pub fn new(slots: &SlotLayout) -> ObsLayout {
        ObsLayout { slots: slots.total() }
    }

    /// Floats per observation row.
    pub const fn dim(&self) -> usize {
        Self::SELF_BLOCK + Self::SLOT_BLOCK * self.slots
    }

    /// Offset of a self field in the row.
    pub const fn own(field: SelfField) -> usize {
        field.offset()
    }

    /// Offset of `field` of agent slot `slot` in the row.
    pub const fn slot(slot: usize, field: SlotField) -> usize {
        Self::SELF_BLOCK + slot * Self::SLOT_BLOCK + field.offset()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_tile_their_blocks() {
        let mut at = 0;
        for f in SelfField::ALL {
            assert_eq!(f.offset(), at);
            at += f.size();
        }
        assert_eq!(at, ObsLayout::SELF_BLOCK);
        let mut at = 0;
        for f in SlotField::ALL {
            assert_eq!(f.offset(), at);
            at += f.size();
        }
        assert_eq!(at, ObsLayout::SLOT_BLOCK);
        assert_eq!(ObsLayout { slots: 5 }.dim(), 6 + 6 * 5);
        assert_eq!(ObsLayout::slot(1, SlotField::Linked), 6 + 6 + 3);
        assert_eq!(ObsLayout::slot(1, SlotField::Velocity), 6 + 6 + 4);
    }
}
