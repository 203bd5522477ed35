//! The simulator's systems as a typed list: each [`System`] with its [`Phase`], its name and what it
//! computes. The simulator runs exactly [`System::ALL`], in this order (`sim::systems::schedule`
//! maps every variant to the function it runs with an exhaustive `match`, and runs Act to Outcome in
//! one bevy system, Observe in another), and `mrs compile` prints it.

use serde::ser::SerializeStruct;
use serde::{Serialize, Serializer};

/// The phases of a step, run in this order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    Act,
    Move,
    Sense,
    Communicate,
    Reward,
    Outcome,
    Observe,
}

impl Phase {
    /// Every phase, in execution order.
    pub const ALL: [Phase; 7] = [
        Phase::Act,
        Phase::Move,
        Phase::Sense,
        Phase::Communicate,
        Phase::Reward,
        Phase::Outcome,
        Phase::Observe,
    ];

    /// The phase's name, as `mrs compile` prints it.
    pub const fn name(self) -> &'static str {
        match self {
            Phase::Act => "Act",
            Phase::Move => "Move",
            Phase::Sense => "Sense",
            Phase::Communicate => "Communicate",
            Phase::Reward => "Reward",
            Phase::Outcome => "Outcome",
            Phase::Observe => "Observe",
        }
    }
}

/// One system of a step, in schedule order (`System::ALL`). Each is one function of `sim::systems`
/// of the same name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum System {
    Act,
    Motion,
    Capture,
    Perception,
    Jamming,
    CommMode,
    Links,
    Rewards,
    Outcome,
    Observe,
}

impl System {
    /// Every system, in execution order.
    pub const ALL: [System; 10] = [
        System::Act,
        System::Motion,
        System::Capture,
        System::Perception,
        System::Jamming,
        System::CommMode,
        System::Links,
        System::Rewards,
        System::Outcome,
        System::Observe,
    ];

    /// The phase the system runs in.
    pub const fn phase(self) -> Phase {
        match self {
            System::Act => Phase::Act,
            System::Motion | System::Capture => Phase::Move,
            System::Perception | System::Jamming => Phase::Sense,
            System::CommMode | System::Links => Phase::Communicate,
            System::Rewards => Phase::Reward,
            System::Outcome => Phase::Outcome,
            System::Observe => Phase::Observe,
        }
    }

    /// The name of the system, which is also the name of the `sim::systems` function it runs.
    pub const fn name(self) -> &'static str {
        match self {
            System::Act => "act",
            System::Motion => "motion",
            System::Capture => "capture",
            System::Perception => "perception",
            System::Jamming => "jamming",
            System::CommMode => "comm_mode",
            System::Links => "links",
            System::Rewards => "rewards",
            System::Outcome => "outcome",
            System::Observe => "observe",
        }
    }

    /// What the system computes, in words (the model's equations it implements).
    pub const fn doc(self) -> &'static str {
        match self {
            System::Act => {
                "policy outputs −1..1 → velocity per robot through its role's action space (Role::velocity)"
            }
            System::Motion => {
                "position += v·dt along θ, clamped to the world; a move ending inside an obstacle is blocked and \
                 counts as a hit (Eq. 6)"
            }
            System::Capture => {
                "robots within a capturer's destruction radius are destroyed and leave the world"
            }
            System::Perception => "sensed opponents: within r_s, or all under global observation (Eq. 1)",
            System::Jamming => {
                "for each jammer, the robots with comm modes within its jamming radius (Eq. 13)"
            }
            System::CommMode => {
                "comm mode and radius r_c: the first declared mode whose condition holds (Eq. 3)"
            }
            System::Links => {
                "links d_ik ≤ min(r_i, r_k) (line of sight where obstacles block links), c_i (Eq. 2), groups by DFS \
                 (Eq. 4), joint sensing (Eq. 5), joint comm scope vs obstacles (Eq. 7)"
            }
            System::Rewards => "each role's reward terms (compiled DSL) per live robot, and their sum",
            System::Outcome => {
                "first outcome whose condition holds (priority order), terminal rewards; horizon truncates"
            }
            System::Observe => {
                "observations in the plan's layout, masks; finished environments keep final_obs and reset"
            }
        }
    }

    /// Whether the system is a pure computation on one environment's state, run after the move: what
    /// `mrs audit` evaluates on a given state (everything from `capture` to `outcome`).
    pub const fn after_move(self) -> bool {
        !matches!(self, System::Act | System::Motion | System::Observe)
    }

    /// Whether a reset runs the system so that first observations see sensing and comms (the
    /// post-move systems before any reward).
    pub fn on_reset(self) -> bool {
        self.after_move() && self.phase() < Phase::Reward
    }
}

/// JSON: `{"phase", "name", "computes"}`, the form `mrs compile --format json` documents.
impl Serialize for System {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut st = s.serialize_struct("System", 3)?;
        st.serialize_field("phase", &self.phase())?;
        st.serialize_field("name", self.name())?;
        st.serialize_field("computes", self.doc())?;
        st.end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn systems_run_in_phase_order() {
        assert!(System::ALL.windows(2).all(|w| w[0].phase() <= w[1].phase()));
        assert!(System::ALL.windows(2).all(|w| w[0] < w[1]), "ALL lists the variants in declaration order");
        for p in Phase::ALL {
            assert!(System::ALL.iter().any(|s| s.phase() == p), "phase {p:?} has a system");
        }
    }
}
