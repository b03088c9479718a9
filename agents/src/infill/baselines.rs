//! The simple in-fill baselines, and the frames every method is scored on.
//!
//! A frame is scored for a keypoint when the detector missed it there and detected it at some
//! frame before and some frame after, so that every method (including interpolation, which needs
//! both sides) is defined on the same frames.

use super::data::Track;

/// A baseline in-fill method.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Baseline {
    /// The last detection before the gap.
    Hold,
    /// Constant-velocity extrapolation from the last two detections before the gap (causal).
    ConstantVelocity,
    /// Linear interpolation between the detections on both sides of the gap (offline).
    Linear,
}

impl Baseline {
    /// Every baseline.
    pub const ALL: [Baseline; 3] = [Baseline::Hold, Baseline::ConstantVelocity, Baseline::Linear];

    /// The method's name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Baseline::Hold => "hold",
            Baseline::ConstantVelocity => "constant_velocity",
            Baseline::Linear => "linear",
        }
    }
}

/// The detections of one series: `Some(value)` where seen.
pub type Series<'a> = &'a [Option<[f64; 3]>];

/// Index of the last seen frame before `f`, and of the one before that.
fn before(s: Series, f: usize) -> (Option<usize>, Option<usize>) {
    let mut it = (0..f).rev().filter(|&i| s[i].is_some());
    let a = it.next();
    (a, it.next())
}

fn after(s: Series, f: usize) -> Option<usize> {
    (f + 1..s.len()).find(|&i| s[i].is_some())
}

/// Whether frame `f` of a series is scored: missed, with a detection on each side.
pub fn scored(s: Series, f: usize) -> bool {
    s[f].is_none() && before(s, f).0.is_some() && after(s, f).is_some()
}

/// The baseline's value at frame `f` of a series (`None` where it is undefined).
pub fn fill(method: Baseline, s: Series, f: usize) -> Option<[f64; 3]> {
    let (b1, b2) = before(s, f);
    let p1 = s[b1?]?;
    match method {
        Baseline::Hold => Some(p1),
        Baseline::ConstantVelocity => match b2 {
            Some(i0) => {
                let p0 = s[i0]?;
                let k = (f - b1?) as f64 / (b1? - i0) as f64;
                Some([0, 1, 2].map(|j| p1[j] + (p1[j] - p0[j]) * k))
            }
            None => Some(p1),
        },
        Baseline::Linear => {
            let a = after(s, f)?;
            let p2 = s[a]?;
            let k = (f - b1?) as f64 / (a - b1?) as f64;
            Some([0, 1, 2].map(|j| p1[j] + (p2[j] - p1[j]) * k))
        }
    }
}

/// The seen series of keypoint `k` of a track.
pub fn keypoint_series(t: &Track, k: usize) -> Vec<Option<[f64; 3]>> {
    t.keypoints_seen.iter().map(|f| f[k]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn baselines_on_a_hand_made_gap() {
        let s = [Some([0.0, 0.0, 0.0]), Some([1.0, 2.0, 0.0]), None, None, Some([4.0, 2.0, 3.0])];
        assert!(!scored(&s, 0) && !scored(&s, 1) && scored(&s, 2) && scored(&s, 3) && !scored(&s, 4));
        assert_eq!(fill(Baseline::Hold, &s, 3), Some([1.0, 2.0, 0.0]));
        // Velocity (1, 2, 0) per frame, two frames on.
        assert_eq!(fill(Baseline::ConstantVelocity, &s, 3), Some([3.0, 6.0, 0.0]));
        // Two thirds of the way from frame 1 to frame 4.
        assert_eq!(fill(Baseline::Linear, &s, 3), Some([3.0, 2.0, 2.0]));
        let lonely = [None, Some([1.0, 1.0, 1.0]), None, Some([2.0, 2.0, 2.0])];
        assert_eq!(fill(Baseline::ConstantVelocity, &lonely, 2), Some([1.0, 1.0, 1.0]));
        assert_eq!(fill(Baseline::Hold, &lonely, 0), None);
    }
}
