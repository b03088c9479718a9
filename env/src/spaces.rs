//! Observation and action spaces (Gymnasium's `Box`).

use rand::{Rng, RngExt};
use serde::Serialize;

/// A box of real vectors, `low[i] ≤ x[i] ≤ high[i]`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BoxSpace {
    /// Lower bounds.
    pub low: Vec<f64>,
    /// Upper bounds.
    pub high: Vec<f64>,
    /// A name for each component, e.g. `ee_x`.
    pub names: Vec<String>,
}

impl BoxSpace {
    /// A box from bounds and component names.
    pub fn new(low: Vec<f64>, high: Vec<f64>, names: Vec<String>) -> BoxSpace {
        assert!(low.len() == high.len() && low.len() == names.len(), "BoxSpace: bounds and names differ in length");
        BoxSpace { low, high, names }
    }

    /// Number of components.
    pub fn dim(&self) -> usize {
        self.low.len()
    }

    /// Whether `x` has the right length, is finite and lies in the box.
    pub fn contains(&self, x: &[f64]) -> bool {
        x.len() == self.dim()
            && x.iter().zip(self.low.iter().zip(&self.high)).all(|(v, (l, h))| v.is_finite() && *v >= *l && *v <= *h)
    }

    /// A uniform sample (each component uniform in its bounds).
    pub fn sample(&self, rng: &mut impl Rng) -> Vec<f64> {
        self.low.iter().zip(&self.high).map(|(l, h)| if l < h { rng.random_range(*l..=*h) } else { *l }).collect()
    }

    /// `x` clipped into the box (NaN is not clipped: callers reject it first).
    pub fn clip(&self, x: &[f64]) -> Vec<f64> {
        x.iter().zip(self.low.iter().zip(&self.high)).map(|(v, (l, h))| v.clamp(*l, *h)).collect()
    }
}
