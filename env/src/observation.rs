//! The task observation: a typed [`Observation`] that owns the names, offsets and bounds of the
//! 12-number vector the environments return, so no code reads `obs[7]`.
//!
//! Layout: TCP xyz; `obj_present` (0/1) and the object of interest's xyz (zeros when there is
//! none: missing is explicit, never a sentinel); its label one-hot (unknown, then the task's two
//! classes); and two Markov extras, `held` (0/1) and `fill` (the object's liquid fraction; 0 for
//! onions).

use std::ops::Range;

use nalgebra::Vector3;
use virl_scenes::SceneKind;

use crate::label::Label;
use crate::spaces::BoxSpace;

/// The observation of a task environment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    /// End effector (TCP) position, world, m.
    pub ee: Vector3<f64>,
    /// The object of interest's position, world, m; `None` when there is none.
    pub object: Option<Vector3<f64>>,
    /// Its label (unknown when there is no object).
    pub label: Label,
    /// Whether the gripper holds an object.
    pub held: bool,
    /// The object of interest's liquid fraction, 0..1 (0 for onions).
    pub fill: f64,
}

/// Offsets of the observation vector's parts.
impl Observation {
    /// Length of the vector.
    pub const DIM: usize = 12;
    /// End effector xyz.
    pub const EE: Range<usize> = 0..3;
    /// Object-present flag.
    pub const OBJ_PRESENT: usize = 3;
    /// Object xyz.
    pub const OBJ: Range<usize> = 4..7;
    /// Label one-hot: unknown, class 1, class 2 ([`Label::code`] order).
    pub const LABEL: Range<usize> = 7..10;
    /// Held flag.
    pub const HELD: usize = 10;
    /// Fill fraction.
    pub const FILL: usize = 11;

    /// The component names for a task, e.g. `label_blemished`.
    pub fn names(kind: SceneKind) -> Vec<String> {
        let [a, b] = Label::classes(kind);
        ["ee_x", "ee_y", "ee_z", "obj_present", "obj_x", "obj_y", "obj_z", "label_unknown"]
            .iter()
            .map(|s| s.to_string())
            .chain([format!("label_{}", a.name()), format!("label_{}", b.name()), "held".into(), "fill".into()])
            .collect()
    }

    /// The observation space of a task: positions within ±2 m (z −0.5 .. 2.5 m), flags and
    /// fractions in 0..1.
    pub fn space(kind: SceneKind) -> BoxSpace {
        let lo = vec![-2.0, -2.0, -0.5, 0.0, -2.0, -2.0, -0.5, 0.0, 0.0, 0.0, 0.0, 0.0];
        let hi = vec![2.0, 2.0, 2.5, 1.0, 2.0, 2.0, 2.5, 1.0, 1.0, 1.0, 1.0, 1.0];
        BoxSpace::new(lo, hi, Observation::names(kind))
    }

    /// The vector (not clipped; see [`BoxSpace::clip`]).
    pub fn to_vec(&self) -> Vec<f64> {
        let mut v = vec![0.0; Observation::DIM];
        v[Observation::EE].copy_from_slice(self.ee.as_slice());
        if let Some(o) = self.object {
            v[Observation::OBJ_PRESENT] = 1.0;
            v[Observation::OBJ].copy_from_slice(o.as_slice());
        }
        v[Observation::LABEL.start + self.label.code() as usize] = 1.0;
        v[Observation::HELD] = self.held as u8 as f64;
        v[Observation::FILL] = self.fill;
        v
    }

    /// Reads a vector of a task's observation space back: `None` if the length is wrong or the
    /// label one-hot does not have exactly one 1.
    pub fn from_slice(kind: SceneKind, v: &[f64]) -> Option<Observation> {
        if v.len() != Observation::DIM {
            return None;
        }
        let hot: Vec<usize> =
            v[Observation::LABEL].iter().enumerate().filter(|(_, x)| **x == 1.0).map(|(k, _)| k).collect();
        let label = match hot.as_slice() {
            [0] => Label::Unknown,
            [k] => Label::classes(kind)[k - 1],
            _ => return None,
        };
        Some(Observation {
            ee: Vector3::from_column_slice(&v[Observation::EE]),
            object: (v[Observation::OBJ_PRESENT] > 0.5).then(|| Vector3::from_column_slice(&v[Observation::OBJ])),
            label,
            held: v[Observation::HELD] > 0.5,
            fill: v[Observation::FILL],
        })
    }

    /// The paper's state without the Markov extras: end effector xyz, object xyz (zeros when
    /// missing) with its presence flag, and the label one-hot (10 numbers).
    pub fn paper_state(&self) -> Vec<f64> {
        self.to_vec()[..Observation::HELD].to_vec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vector_round_trips_and_names_match_offsets() {
        let o = Observation {
            ee: Vector3::new(0.1, 0.2, 1.1),
            object: Some(Vector3::new(0.5, -0.3, 1.0)),
            label: Label::Red,
            held: true,
            fill: 0.25,
        };
        let v = o.to_vec();
        assert_eq!(Observation::from_slice(SceneKind::Pour, &v), Some(o));
        let names = Observation::names(SceneKind::Pour);
        assert_eq!(names[Observation::LABEL.start + 1], "label_red");
        assert_eq!(names[Observation::OBJ_PRESENT], "obj_present");
        assert_eq!(names[Observation::FILL], "fill");
        assert_eq!(v[Observation::LABEL.start + 1], 1.0);
        let none = Observation { object: None, label: Label::Unknown, held: false, fill: 0.0, ..o };
        let v = none.to_vec();
        assert_eq!(&v[Observation::OBJ], &[0.0, 0.0, 0.0]);
        assert_eq!(Observation::from_slice(SceneKind::Onion, &v), Some(none));
        assert_eq!(Observation::from_slice(SceneKind::Onion, &v[..11]), None);
        assert_eq!(o.paper_state().len(), 10);
    }
}
