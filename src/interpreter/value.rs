//! Values a rule computes with, and how they read in messages.

use crate::model::{InstanceId, MountAt};

/// A part as rules see it: one instance, or the group a step adds.
#[derive(Debug, Clone, PartialEq)]
pub struct PartVal {
    pub instances: Vec<InstanceId>,
    pub name: String,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Bool(bool),
    Number(f64),
    /// Metres.
    Length(f64),
    Fraction(f64),
    /// Radians.
    Angle(f64),
    Text(String),
    Part(PartVal),
    Mount(MountAt),
    /// A step index.
    Step(usize),
    State,
    List(Vec<Value>),
}

/// Numbers in messages: no trailing zeros, no `-0`.
pub fn number(x: f64) -> String {
    let rounded = (x * 1e6).round() / 1e6;
    let rounded = if rounded == 0.0 { 0.0 } else { rounded };
    let s = format!("{rounded:.6}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}
