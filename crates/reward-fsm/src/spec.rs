//! The file shape: plain serde structs mirroring the RON, each rejecting unknown fields. Nothing here is
//! checked; [`crate::compile`] turns a [`MachineSpec`] into a machine that cannot be invalid.

use std::cell::Cell;
use std::fmt;

use serde::de::{MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

thread_local! {
    /// Sequence number of the next [`Text`] read on this thread (see [`crate::locate`]).
    static NEXT_TEXT: Cell<usize> = const { Cell::new(0) };
}

/// Restarts the numbering of [`Text`]s; called before each parse.
pub(crate) fn restart_text_numbering() {
    NEXT_TEXT.with(|next| next.set(0));
}

/// A string of the file, with the sequence number that locates it in the source.
#[derive(Debug, Clone, Default)]
pub(crate) struct Text {
    pub(crate) value: String,
    /// The index of this string among the file's string literals; `None` when not read from a file.
    pub(crate) ordinal: Option<usize>,
}

impl Text {
    pub(crate) fn as_str(&self) -> &str {
        &self.value
    }
}

impl PartialEq for Text {
    fn eq(&self, other: &Self) -> bool {
        self.value == other.value
    }
}

impl<'de> Deserialize<'de> for Text {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let value = String::deserialize(deserializer)?;
        let ordinal = NEXT_TEXT.with(|next| {
            let n = next.get();
            next.set(n + 1);
            n
        });
        Ok(Text {
            value,
            ordinal: Some(ordinal),
        })
    }
}

impl Serialize for Text {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(&self.value)
    }
}

/// The type of a signal. `#[non_exhaustive]`: a later version may add types.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum SignalType {
    /// Any finite number.
    Number,
    /// A flag: true when the value is non-zero (environments send 0.0 or 1.0).
    Bool,
}

/// How a terminal condition ends an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum TerminalKind {
    /// The task's own end (success or failure): the learner does not bootstrap.
    Terminated,
    /// A time limit: the learner bootstraps from the next state.
    Truncated,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}
fn is_one(x: &f64) -> bool {
    *x == 1.0
}
fn one() -> f64 {
    1.0
}
fn one_u32() -> u32 {
    1
}
fn is_one_u32(x: &u32) -> bool {
    *x == 1
}

/// `Machine(...)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename = "Machine", deny_unknown_fields)]
pub(crate) struct MachineSpec {
    #[serde(default, skip_serializing_if = "text_is_empty")]
    pub(crate) name: Text,
    #[serde(with = "signal_map")]
    pub(crate) signals: Vec<(Text, SignalType)>,
    #[serde(default, with = "optional_text", skip_serializing_if = "Option::is_none")]
    pub(crate) initial: Option<Text>,
    pub(crate) phases: Vec<PhaseSpec>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub(crate) fallbacks: Vec<FallbackSpec>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub(crate) terminals: Vec<TerminalSpec>,
    #[serde(default, with = "optional_text", skip_serializing_if = "Option::is_none")]
    pub(crate) potential: Option<Text>,
    #[serde(default, with = "optional_shaping", skip_serializing_if = "Option::is_none")]
    pub(crate) shaping: Option<ShapingSpec>,
}

/// `shaping: Automatic(gamma: 0.9)`: potentials computed from the machine itself.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) enum ShapingSpec {
    /// Phi(u) = -v(u), v by value iteration over the phase graph with this discount.
    Automatic {
        /// The value iteration's discount, in [0, 1).
        gamma: f64,
    },
}

/// The shaping is written plainly (`shaping: Automatic(gamma: 0.9)`), not as `Some(...)`.
mod optional_shaping {
    use super::*;

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(
        deserializer: D,
    ) -> Result<Option<ShapingSpec>, D::Error> {
        ShapingSpec::deserialize(deserializer).map(Some)
    }

    pub(crate) fn serialize<S: Serializer>(
        shaping: &Option<ShapingSpec>,
        serializer: S,
    ) -> Result<S::Ok, S::Error> {
        match shaping {
            Some(shaping) => shaping.serialize(serializer),
            None => serializer.serialize_none(),
        }
    }
}

fn text_is_empty(text: &Text) -> bool {
    text.value.is_empty()
}

/// `Phase(...)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename = "Phase", deny_unknown_fields)]
pub(crate) struct PhaseSpec {
    pub(crate) name: Text,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub(crate) terms: Vec<TermSpec>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub(crate) transitions: Vec<TransitionSpec>,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub(crate) on_enter: f64,
    #[serde(default, with = "optional_text", skip_serializing_if = "Option::is_none")]
    pub(crate) potential: Option<Text>,
}

/// `Term(...)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename = "Term", deny_unknown_fields)]
pub(crate) struct TermSpec {
    pub(crate) name: Text,
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub(crate) weight: f64,
    pub(crate) expr: Text,
}

/// `Transition(...)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename = "Transition", deny_unknown_fields)]
pub(crate) struct TransitionSpec {
    pub(crate) name: Text,
    pub(crate) to: Text,
    pub(crate) when: Text,
    #[serde(default = "one_u32", skip_serializing_if = "is_one_u32")]
    pub(crate) dwell: u32,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub(crate) bonus: f64,
}

/// `Fallback(...)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename = "Fallback", deny_unknown_fields)]
pub(crate) struct FallbackSpec {
    pub(crate) name: Text,
    pub(crate) from: Vec<Text>,
    pub(crate) to: Text,
    pub(crate) when: Text,
    #[serde(default = "one_u32", skip_serializing_if = "is_one_u32")]
    pub(crate) dwell: u32,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub(crate) bonus: f64,
}

/// `Terminal(...)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename = "Terminal", deny_unknown_fields)]
pub(crate) struct TerminalSpec {
    pub(crate) name: Text,
    pub(crate) kind: TerminalKind,
    pub(crate) when: Text,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub(crate) reward: f64,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub(crate) phases: Vec<Text>,
}

/// Optional strings are written plainly (`potential: "x"`), not as `Some("x")`.
mod optional_text {
    use super::*;

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Option<Text>, D::Error> {
        Text::deserialize(deserializer).map(Some)
    }

    pub(crate) fn serialize<S: Serializer>(text: &Option<Text>, serializer: S) -> Result<S::Ok, S::Error> {
        match text {
            Some(text) => text.serialize(serializer),
            None => serializer.serialize_none(),
        }
    }
}

/// The signal map keeps the file's order and its duplicates (reported by the compiler with a position).
mod signal_map {
    use super::*;

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(
        deserializer: D,
    ) -> Result<Vec<(Text, SignalType)>, D::Error> {
        struct Entries;
        impl<'de> Visitor<'de> for Entries {
            type Value = Vec<(Text, SignalType)>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a map of signal names to `Number` or `Bool`")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
                let mut entries = Vec::new();
                while let Some(entry) = map.next_entry::<Text, SignalType>()? {
                    entries.push(entry);
                }
                Ok(entries)
            }
        }
        deserializer.deserialize_map(Entries)
    }

    pub(crate) fn serialize<S: Serializer>(
        entries: &[(Text, SignalType)],
        serializer: S,
    ) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(entries.len()))?;
        for (name, kind) in entries {
            map.serialize_entry(name, kind)?;
        }
        map.end()
    }
}
