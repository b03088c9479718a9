//! Error metrics per axis, in the layout of the paper's Tables 2 and 4.

use serde::Serialize;

/// Below this variance of the true values (m², 1 mm²), R² is undefined and reported as null.
pub const MIN_VARIANCE_FOR_R2: f64 = 1e-6;

/// MSE (m²), RMSE (m), MAE (m) and R² of predictions on one axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct AxisMetrics {
    /// Mean squared error, m².
    pub mse: f64,
    /// Root mean squared error, m.
    pub rmse: f64,
    /// Mean absolute error, m.
    pub mae: f64,
    /// Coefficient of determination against the true values' variance over the scored frames;
    /// `None` where that variance is below [`MIN_VARIANCE_FOR_R2`].
    pub r2: Option<f64>,
    /// Frames scored.
    pub n: usize,
}

/// Metrics of `(predicted, true)` pairs; `None` for no pairs.
pub fn axis_metrics(pairs: &[(f64, f64)]) -> Option<AxisMetrics> {
    if pairs.is_empty() {
        return None;
    }
    let n = pairs.len() as f64;
    let mse = pairs.iter().map(|(p, t)| (p - t).powi(2)).sum::<f64>() / n;
    let mae = pairs.iter().map(|(p, t)| (p - t).abs()).sum::<f64>() / n;
    let mean = pairs.iter().map(|(_, t)| t).sum::<f64>() / n;
    let var = pairs.iter().map(|(_, t)| (t - mean).powi(2)).sum::<f64>() / n;
    let r2 = (var >= MIN_VARIANCE_FOR_R2).then(|| 1.0 - mse / var);
    Some(AxisMetrics { mse, rmse: mse.sqrt(), mae, r2, n: pairs.len() })
}

/// Metrics per axis (x, y, z).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct XyzMetrics {
    /// x.
    pub x: AxisMetrics,
    /// y.
    pub y: AxisMetrics,
    /// z.
    pub z: AxisMetrics,
}

/// Metrics per axis of `(predicted, true)` points.
pub fn xyz_metrics(points: &[([f64; 3], [f64; 3])]) -> Option<XyzMetrics> {
    let axis = |j: usize| axis_metrics(&points.iter().map(|(p, t)| (p[j], t[j])).collect::<Vec<_>>());
    Some(XyzMetrics { x: axis(0)?, y: axis(1)?, z: axis(2)? })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_of_a_hand_computed_case() {
        let m = axis_metrics(&[(1.0, 0.0), (1.0, 2.0), (3.0, 4.0)]).unwrap();
        assert!((m.mse - 1.0).abs() < 1e-12 && (m.rmse - 1.0).abs() < 1e-12 && (m.mae - 1.0).abs() < 1e-12);
        // Variance of (0, 2, 4) is 8/3: R² = 1 − 1 / (8/3).
        assert!((m.r2.unwrap() - (1.0 - 3.0 / 8.0)).abs() < 1e-12);
        let flat = axis_metrics(&[(0.1, 1.0), (0.2, 1.0005)]).unwrap();
        assert_eq!(flat.r2, None, "a variance below 1 mm² has no R²");
        assert!(axis_metrics(&[]).is_none());
    }
}
