//! The serde types of the scenario file format (RON), exactly as written: every field optional so that
//! a file using `extends` can override only what it changes; `resolve` checks what a complete scenario needs.

use serde::Deserialize;
use serde::de::{self, Deserializer, MapAccess, Visitor};
use std::fmt;

/// A number written in the file, or a string: the name of a constant from `constants` (`"r_s"`) or a
/// constant expression of numbers and constants (`"r_l - 20"`, see [`crate::dsl::constant`]).
#[derive(Debug, Clone, PartialEq)]
pub enum Num {
    Value(f64),
    Const(String),
}

impl<'de> Deserialize<'de> for Num {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = Num;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number or the name of a constant (a string)")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Num, E> {
                Ok(Num::Value(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Num, E> {
                Ok(Num::Value(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Num, E> {
                Ok(Num::Value(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Num, E> {
                Ok(Num::Const(v.to_string()))
            }
        }
        d.deserialize_any(V)
    }
}

/// A map written `{ "key": value, ... }`, kept in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct Ordered<T>(pub Vec<(String, T)>);

impl<T> Default for Ordered<T> {
    fn default() -> Self {
        Ordered(Vec::new())
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Ordered<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<T>(std::marker::PhantomData<T>);
        impl<'de, T: Deserialize<'de>> Visitor<'de> for V<T> {
            type Value = Ordered<T>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a map `{ \"name\": value, ... }`")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Ordered<T>, A::Error> {
                let mut out = Vec::new();
                while let Some((k, v)) = map.next_entry::<String, T>()? {
                    out.push((k, v));
                }
                Ok(Ordered(out))
            }
        }
        d.deserialize_map(V(std::marker::PhantomData))
    }
}

/// The top-level `Scenario(...)`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, rename = "Scenario")]
pub struct FileScenario {
    pub name: Option<String>,
    /// Path of the scenario this one extends, relative to this file.
    pub extends: Option<String>,
    pub world: Option<FileWorld>,
    pub areas: Option<Ordered<FileShape>>,
    pub obstacles: Option<FileObstacles>,
    pub constants: Option<Ordered<Num>>,
    pub roles: Option<Vec<FileRole>>,
    pub outcomes: Option<Vec<FileOutcome>>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, rename = "World")]
pub struct FileWorld {
    /// `(width, height)` in metres.
    pub size: Option<(f32, f32)>,
    /// Step length in seconds.
    pub dt: Option<f32>,
    /// Episode length in steps.
    pub horizon: Option<u32>,
}

/// A shape: `Circle(center: (x, y), radius: r)`, `Rect(min: (x, y), max: (x, y))`, `Polygon(points: [...])`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, rename = "Shape")]
pub enum FileShape {
    Circle { center: (f32, f32), radius: f32 },
    Rect { min: (f32, f32), max: (f32, f32) },
    Polygon { points: Vec<(f32, f32)> },
}

/// A spawn region: a shape, or `Area("name")` for a named area.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, rename = "Region")]
pub enum FileRegion {
    Area(String),
    Circle { center: (f32, f32), radius: f32 },
    Rect { min: (f32, f32), max: (f32, f32) },
    Polygon { points: Vec<(f32, f32)> },
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, rename = "Obstacles")]
pub struct FileObstacles {
    pub fixed: Option<Vec<FileShape>>,
    pub random: Option<Vec<FileRandom>>,
    /// Links need line of sight (scenario 4).
    pub block_links: Option<bool>,
    /// Every robot's controller turns a commanded heading that runs into an obstacle.
    pub steer_clear: Option<bool>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "Random")]
pub struct FileRandom {
    pub count: Option<u32>,
    pub shape: Option<FileRandomShape>,
    #[serde(default)]
    pub avoid_areas: Vec<String>,
    #[serde(default)]
    pub avoid_spawns: bool,
    #[serde(default)]
    pub min_gap: f32,
}

/// `Circle(radius: (min, max))` or `Rect(width: (min, max), height: (min, max))`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "RandomShape")]
pub enum FileRandomShape {
    Circle { radius: (f32, f32) },
    Rect { width: (f32, f32), height: (f32, f32) },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename = "Observation")]
pub enum FileObservation {
    Global,
    Local,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, rename = "Role")]
pub struct FileRole {
    pub name: Option<String>,
    pub team: Option<String>,
    pub count: Option<u32>,
    /// `(min, max)` in m/s: the action space of the speed output.
    pub speed: Option<(Num, Num)>,
    /// Degrees (counter-clockwise from +x) the heading output 0 points along: `θ = center + a·π`, so the
    /// wrap `a = ±1` lies opposite. Default 180 (`θ = (a + 1)·π ∈ [0, 2π)`).
    pub heading_center: Option<Num>,
    /// How the two policy outputs map onto `a = [v, θ]`: `Polar` (default: speed and heading) or
    /// `Cartesian` (a direction whose length is the speed).
    pub action: Option<crate::scenario::ir::ActionSpace>,
    pub sensing_radius: Option<Num>,
    pub capture_radius: Option<Num>,
    pub captures: Option<Vec<String>>,
    pub jamming_radius: Option<Num>,
    pub comm_modes: Option<Vec<FileCommMode>>,
    pub observation: Option<FileObservation>,
    pub spawn: Option<FileRegion>,
    pub patrol_area: Option<String>,
    pub rewards: Option<Vec<FileReward>>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "CommMode")]
pub struct FileCommMode {
    pub name: Option<String>,
    pub radius: Option<Num>,
    pub when: Option<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "Reward")]
pub struct FileReward {
    pub name: Option<String>,
    pub eq: Option<String>,
    pub expr: Option<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "Outcome")]
pub struct FileOutcome {
    pub name: Option<String>,
    pub when: Option<String>,
    pub winner: Option<String>,
    pub truncation: Option<bool>,
    /// Terminal rewards: `{ "role": "expr", ... }`.
    pub rewards: Option<Ordered<String>>,
}
