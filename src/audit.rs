//! The audit view of one environment state: what the simulator sees after a move (sensing, comms,
//! groups, rewards, outcome). Produced by the simulator; printed by `mrs audit`, drawn by `mrs render`.
//!
//! CONTRACT: the JSON form of [`AuditReport`] is the documented `mrs audit --format json` output.

use serde::{Deserialize, Serialize};

/// One robot's audited state. `sensed`/`joint_sensed` list opponents; `jamming` is, for a jammer,
/// the predators within its jamming radius.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotAudit {
    /// `role#index`.
    pub id: String,
    pub role: String,
    pub position: [f32; 2],
    /// Comm mode name (Eq. 3), or `"none"` for roles without comm.
    pub comm_mode: String,
    /// Comm radius `r_c` in the current mode (Eq. 3).
    pub comm_radius: f32,
    /// Index into [`AuditReport::groups`] (Eq. 4).
    pub group: usize,
    /// Directly linked teammates (Eq. 2).
    pub linked: Vec<String>,
    /// Opponents within `r_s` (Eq. 1).
    pub sensed: Vec<String>,
    /// Opponents sensed by the robot's group (Eq. 5).
    pub joint_sensed: Vec<String>,
    /// Predators within this jammer's jamming radius (Eq. 13).
    pub jamming: Vec<String>,
    /// Whether the robot has been destroyed.
    pub destroyed: bool,
    /// Reward per term, in the scenario's declared order (JSON: an object `{"term": value}` in that order).
    #[serde(with = "ordered_terms")]
    pub rewards: Vec<(String, f32)>,
    pub reward_total: f32,
}

/// A whole environment's audited state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AuditReport {
    pub robots: Vec<RobotAudit>,
    /// Groups of robot ids (Eq. 4); singletons included.
    pub groups: Vec<Vec<String>>,
    /// `"running"` or the name of the outcome that holds.
    pub outcome: String,
    /// Obstacles in force (after random placement), for drawing.
    pub obstacles: Vec<crate::scenario::ir::Shape>,
}

/// `Vec<(name, value)>` as a JSON object, keeping the declared order both ways.
mod ordered_terms {
    use serde::de::{MapAccess, Visitor};
    use serde::ser::SerializeMap;
    use serde::{Deserializer, Serializer};

    pub fn serialize<S: Serializer>(terms: &[(String, f32)], s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(terms.len()))?;
        for (k, v) in terms {
            map.serialize_entry(k, v)?;
        }
        map.end()
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<(String, f32)>, D::Error> {
        struct Terms;
        impl<'de> Visitor<'de> for Terms {
            type Value = Vec<(String, f32)>;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("an object of reward terms")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
                let mut out = Vec::new();
                while let Some((k, v)) = map.next_entry::<String, f32>()? {
                    out.push((k, v));
                }
                Ok(out)
            }
        }
        d.deserialize_map(Terms)
    }
}
