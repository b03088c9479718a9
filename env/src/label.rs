//! What the camera can tell about an object: [`Label`], and its numeric code in files.

use serde::{Deserialize, Serialize};
use virl_scenes::{BottleColor, ObjectKind, Region, SceneKind};

/// An object's label as perceived: unknown, or one of the task's two classes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Label {
    /// Not (yet) known: an onion whose blemish has not been seen, or no confident detection.
    Unknown,
    /// An onion with a blemish (goes to the bin).
    Blemished,
    /// An onion without a blemish (goes to the good tray).
    Unblemished,
    /// A red bottle (pours into the black container).
    Red,
    /// A blue bottle (pours into the blue container).
    Blue,
}

impl Label {
    /// The two known labels of a task, in code order (1, 2).
    pub fn classes(kind: SceneKind) -> [Label; 2] {
        match kind {
            SceneKind::Onion => [Label::Blemished, Label::Unblemished],
            SceneKind::Pour => [Label::Red, Label::Blue],
        }
    }

    /// The numeric code used in files and in the observation's one-hot: 0 unknown, 1 blemished
    /// / red, 2 unblemished / blue.
    pub fn code(self) -> u8 {
        match self {
            Label::Unknown => 0,
            Label::Blemished | Label::Red => 1,
            Label::Unblemished | Label::Blue => 2,
        }
    }

    /// Decodes a file's code for a task.
    pub fn from_code(kind: SceneKind, code: LabelCode) -> Label {
        match code.0 {
            0 => Label::Unknown,
            c => Label::classes(kind)[c as usize - 1],
        }
    }

    /// The label's name, e.g. `blemished`.
    pub fn name(self) -> &'static str {
        match self {
            Label::Unknown => "unknown",
            Label::Blemished => "blemished",
            Label::Unblemished => "unblemished",
            Label::Red => "red",
            Label::Blue => "blue",
        }
    }

    /// Whether the label belongs to the task (unknown belongs to both).
    pub fn fits(self, kind: SceneKind) -> bool {
        self == Label::Unknown || Label::classes(kind).contains(&self)
    }

    /// The true label of an object (what inspection reveals).
    pub fn of(kind: &ObjectKind) -> Label {
        match kind {
            ObjectKind::Onion { blemished: true, .. } => Label::Blemished,
            ObjectKind::Onion { blemished: false, .. } => Label::Unblemished,
            ObjectKind::Bottle { color: BottleColor::Red } => Label::Red,
            ObjectKind::Bottle { color: BottleColor::Blue } => Label::Blue,
        }
    }

    /// Where an object with this label goes: the bin or the good tray (onions), the container its
    /// liquid is poured into (bottles). `None` for unknown.
    pub fn destination(self) -> Option<Region> {
        match self {
            Label::Unknown => None,
            Label::Blemished => Some(Region::Bin),
            Label::Unblemished => Some(Region::GoodZone),
            Label::Red => Some(BottleColor::Red.container()),
            Label::Blue => Some(BottleColor::Blue.container()),
        }
    }
}

/// A label as files write it: 0 unknown, 1 blemished / red, 2 unblemished / blue. Reading a file
/// checks the range, so a `LabelCode` always decodes ([`Label::from_code`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "u8", into = "u8")]
pub struct LabelCode(u8);

impl LabelCode {
    /// The code of a label.
    pub fn of(label: Label) -> LabelCode {
        LabelCode(label.code())
    }

    /// The number.
    pub fn get(self) -> u8 {
        self.0
    }
}

impl TryFrom<u8> for LabelCode {
    type Error = String;
    fn try_from(v: u8) -> Result<Self, Self::Error> {
        if v <= 2 {
            Ok(LabelCode(v))
        } else {
            Err(format!("label {v} is not 0 (unknown), 1 (blemished / red) or 2 (unblemished / blue)"))
        }
    }
}

impl From<LabelCode> for u8 {
    fn from(c: LabelCode) -> u8 {
        c.0
    }
}

impl From<Label> for LabelCode {
    fn from(l: Label) -> LabelCode {
        LabelCode::of(l)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_for_both_tasks() {
        for kind in SceneKind::ALL {
            for label in [Label::Unknown, Label::classes(kind)[0], Label::classes(kind)[1]] {
                assert!(label.fits(kind));
                assert_eq!(Label::from_code(kind, LabelCode::of(label)), label);
            }
        }
        assert!(!Label::Red.fits(SceneKind::Onion));
        assert!(LabelCode::try_from(3).is_err());
        let parsed: Result<LabelCode, _> = serde_json::from_str("7");
        assert!(parsed.unwrap_err().to_string().contains("label 7"));
    }

    #[test]
    fn destinations_follow_the_task_rules() {
        assert_eq!(Label::Blemished.destination(), Some(Region::Bin));
        assert_eq!(Label::Unblemished.destination(), Some(Region::GoodZone));
        assert_eq!(Label::Red.destination(), Some(Region::BlackContainer));
        assert_eq!(Label::Blue.destination(), Some(Region::BlueContainer));
        assert_eq!(Label::Unknown.destination(), None);
    }
}
