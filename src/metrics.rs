//! Objective measures between original and synthesized head motion (§5.3, Table 1), and the measures
//! modern work adds.
//!
//! - ε_n, the normalised Euclidean distance of eq. 20, which penalises angles in the wrong direction;
//! - ε_m, the mean Mahalanobis distance of eq. 21 with Σ the covariance of the *original* angles;
//! - ε_e, the mean Euclidean distance in degrees;
//! - per-axis diversity (std of synthesized / std of original), the ratio of mean absolute angular
//!   velocities, and the lag that maximises the cross-correlation between motion energy and speech intensity;
//! - [`MeanStd`] for statistics over repeated synthesis trials.
//!
//! All inputs are Euler angles `[θ, φ, ψ]` in degrees, frame-aligned.

use nalgebra::{Matrix3, Vector3};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MetricError {
    #[error(
        "the series have different lengths: original {original} frames, synthesized {synthesized}"
    )]
    LengthMismatch { original: usize, synthesized: usize },
    #[error("need at least {needed} frames, got {got}")]
    TooShort { needed: usize, got: usize },
    #[error("frame {frame} of the {which} series is not finite")]
    NotFinite { which: &'static str, frame: usize },
    #[error(
        "the covariance of the original angles is singular (the original motion has no variance along some direction); ε_m is undefined"
    )]
    SingularCovariance,
}

fn check(original: &[[f64; 3]], synthesized: &[[f64; 3]]) -> Result<(), MetricError> {
    if original.len() != synthesized.len() {
        return Err(MetricError::LengthMismatch {
            original: original.len(),
            synthesized: synthesized.len(),
        });
    }
    if original.is_empty() {
        return Err(MetricError::TooShort { needed: 1, got: 0 });
    }
    for (which, s) in [("original", original), ("synthesized", synthesized)] {
        if let Some(frame) = s.iter().position(|e| !e.iter().all(|v| v.is_finite())) {
            return Err(MetricError::NotFinite { which, frame });
        }
    }
    Ok(())
}

fn v3(e: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(e[0], e[1], e[2])
}

/// ε_n of eq. 20: Σ‖ê−e‖² / Σ‖ê+e‖².
pub fn eps_n(original: &[[f64; 3]], synthesized: &[[f64; 3]]) -> Result<f64, MetricError> {
    check(original, synthesized)?;
    let (mut num, mut den) = (0.0, 0.0);
    for (e, s) in original.iter().zip(synthesized) {
        let (e, s) = (v3(e), v3(s));
        num += (s - e).norm_squared();
        den += (s + e).norm_squared();
    }
    Ok(if den == 0.0 { 0.0 } else { num / den })
}

/// Sample covariance (divide by K−1) of a series of angle vectors.
pub fn covariance(series: &[[f64; 3]]) -> Result<Matrix3<f64>, MetricError> {
    if series.len() < 2 {
        return Err(MetricError::TooShort {
            needed: 2,
            got: series.len(),
        });
    }
    let n = series.len() as f64;
    let mean = series.iter().map(v3).sum::<Vector3<f64>>() / n;
    let mut c = Matrix3::zeros();
    for e in series {
        let d = v3(e) - mean;
        c += d * d.transpose();
    }
    Ok(c / (n - 1.0))
}

/// ε_m of eq. 21: (1/K) Σ sqrt((ê−e)ᵀ Σ⁻¹ (ê−e)), Σ the covariance of the original angles.
pub fn eps_m(original: &[[f64; 3]], synthesized: &[[f64; 3]]) -> Result<f64, MetricError> {
    check(original, synthesized)?;
    let cov = covariance(original)?;
    eps_m_with(original, synthesized, &cov)
}

/// ε_m with a given covariance Σ (e.g. of the whole test split rather than one story).
pub fn eps_m_with(
    original: &[[f64; 3]],
    synthesized: &[[f64; 3]],
    cov: &Matrix3<f64>,
) -> Result<f64, MetricError> {
    check(original, synthesized)?;
    // Cholesky fails for singular or indefinite Σ; a relative eigenvalue test catches near-singular ones.
    let eig = cov.symmetric_eigenvalues();
    let max = eig.max();
    if max.is_nan() || max <= 0.0 || eig.min() <= max * 1e-12 {
        return Err(MetricError::SingularCovariance);
    }
    let chol = cov.cholesky().ok_or(MetricError::SingularCovariance)?;
    let mut sum = 0.0;
    for (e, s) in original.iter().zip(synthesized) {
        let d = v3(s) - v3(e);
        let y = chol.solve(&d);
        sum += d.dot(&y).max(0.0).sqrt();
    }
    Ok(sum / original.len() as f64)
}

/// ε_e: (1/K) Σ ‖ê−e‖ in degrees.
pub fn eps_e(original: &[[f64; 3]], synthesized: &[[f64; 3]]) -> Result<f64, MetricError> {
    check(original, synthesized)?;
    let sum: f64 = original
        .iter()
        .zip(synthesized)
        .map(|(e, s)| (v3(s) - v3(e)).norm())
        .sum();
    Ok(sum / original.len() as f64)
}

/// Standard deviation of each axis (divide by K−1).
pub fn axis_std(series: &[[f64; 3]]) -> [f64; 3] {
    let n = series.len();
    if n < 2 {
        return [0.0; 3];
    }
    let mut out = [0.0; 3];
    for (a, o) in out.iter_mut().enumerate() {
        // A still axis is exactly still: its rounded mean would leave a std of about 1e-15.
        if series.iter().all(|e| e[a] == series[0][a]) {
            continue;
        }
        let mean = series.iter().map(|e| e[a]).sum::<f64>() / n as f64;
        let var = series.iter().map(|e| (e[a] - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        *o = var.sqrt();
    }
    out
}

/// Per-axis diversity: std of synthesized / std of original (1 = as varied as the original). An axis on
/// which the original does not move gives `NaN`.
pub fn diversity(original: &[[f64; 3]], synthesized: &[[f64; 3]]) -> [f64; 3] {
    let (so, ss) = (axis_std(original), axis_std(synthesized));
    [0, 1, 2].map(|a| if so[a] > 0.0 { ss[a] / so[a] } else { f64::NAN })
}

/// Mean absolute angular velocity in degrees per second, per axis.
pub fn mean_abs_velocity(series: &[[f64; 3]], rate_hz: f64) -> [f64; 3] {
    if series.len() < 2 {
        return [0.0; 3];
    }
    let mut out = [0.0; 3];
    for w in series.windows(2) {
        for a in 0..3 {
            out[a] += (w[1][a] - w[0][a]).abs();
        }
    }
    out.map(|v| v * rate_hz / (series.len() - 1) as f64)
}

/// Ratio of mean absolute angular speeds (all axes together): synthesized / original.
pub fn velocity_ratio(original: &[[f64; 3]], synthesized: &[[f64; 3]], rate_hz: f64) -> f64 {
    let o: f64 = mean_abs_velocity(original, rate_hz).iter().sum();
    let s: f64 = mean_abs_velocity(synthesized, rate_hz).iter().sum();
    if o > 0.0 { s / o } else { f64::NAN }
}

/// Motion energy per frame: the angular speed ‖e_k − e_{k−1}‖ (degrees per frame); frame 0 copies frame 1.
pub fn motion_energy(series: &[[f64; 3]]) -> Vec<f64> {
    let mut out: Vec<f64> = series
        .windows(2)
        .map(|w| (v3(&w[1]) - v3(&w[0])).norm())
        .collect();
    if let Some(&first) = out.first() {
        out.insert(0, first);
    }
    out
}

/// Pearson correlation of two equal-length series (0 when either is constant).
pub fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    if n < 2 {
        return 0.0;
    }
    let ma = a[..n].iter().sum::<f64>() / n as f64;
    let mb = b[..n].iter().sum::<f64>() / n as f64;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let (x, y) = (a[i] - ma, b[i] - mb);
        sab += x * y;
        saa += x * x;
        sbb += y * y;
    }
    if saa <= 0.0 || sbb <= 0.0 {
        0.0
    } else {
        sab / (saa * sbb).sqrt()
    }
}

/// The lag (in frames) within ±`max_lag` maximising `corr(motion[k + lag], speech[k])`, and that correlation.
/// A positive lag means the motion follows the speech feature. Both series are at the same rate.
pub fn best_lag(motion: &[f64], speech: &[f64], max_lag: usize) -> Option<(i64, f64)> {
    let n = motion.len().min(speech.len());
    let mut best: Option<(i64, f64)> = None;
    for lag in -(max_lag as i64)..=(max_lag as i64) {
        let (m, s) = if lag >= 0 {
            let l = lag as usize;
            if l >= n {
                continue;
            }
            (&motion[l..n], &speech[..n - l])
        } else {
            let l = (-lag) as usize;
            if l >= n {
                continue;
            }
            (&motion[..n - l], &speech[l..n])
        };
        if m.len() < 3 {
            continue;
        }
        let c = correlation(m, s);
        if best.is_none_or(|(_, bc)| c > bc) {
            best = Some((lag, c));
        }
    }
    best
}

/// Mean and standard deviation (divide by n−1) over trials.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MeanStd {
    pub mean: f64,
    pub std: f64,
}

impl MeanStd {
    pub fn of(xs: &[f64]) -> Self {
        let n = xs.len();
        if n == 0 {
            return Self {
                mean: f64::NAN,
                std: f64::NAN,
            };
        }
        let mean = xs.iter().sum::<f64>() / n as f64;
        let std = if n < 2 {
            0.0
        } else {
            (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        };
        Self { mean, std }
    }

    /// `[mean, std]`, the layout of the `evaluate --json` output and of Table 1.
    pub fn pair(&self) -> [f64; 2] {
        [self.mean, self.std]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A still head's std is 0, not the ~1e-15 its rounded mean leaves (the mean pose's diversity
    /// printed 5e-15); a moving axis beside it keeps its std (by hand: 0, 1, 0, 1, … over 2700 frames
    /// → √(675/2699); 3, 5, 3, 5 → √(4/3)).
    #[test]
    fn a_still_axis_has_a_std_of_exactly_zero() {
        let series: Vec<[f64; 3]> = (0..2700)
            .map(|k| [3.7, 0.1 * 3.0, (k % 2) as f64])
            .collect();
        let sd = axis_std(&series);
        assert_eq!(&sd[..2], &[0.0, 0.0]);
        assert!(
            (sd[2] - (2700.0 / 4.0 / 2699.0f64).sqrt()).abs() < 1e-12,
            "{sd:?}"
        );
        let short = [
            [1.0, 2.0, 3.0],
            [1.0, 2.0, 5.0],
            [1.0, 2.0, 3.0],
            [1.0, 2.0, 5.0],
        ];
        assert!((axis_std(&short)[2] - (4.0f64 / 3.0).sqrt()).abs() < 1e-12);
    }

    // Hand-computed case: two frames.
    // e = (1,0,0),(0,2,0); ê = (0,0,0),(0,2,2).
    // eps_n: num = 1 + 4 = 5; den = 1 + (0,4,2)² = 1 + 20 = 21 -> 5/21.
    // eps_e: (1 + 2)/2 = 1.5.
    #[test]
    fn eps_n_and_eps_e_by_hand() {
        let e = [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]];
        let s = [[0.0, 0.0, 0.0], [0.0, 2.0, 2.0]];
        assert!((eps_n(&e, &s).unwrap() - 5.0 / 21.0).abs() < 1e-15);
        assert!((eps_e(&e, &s).unwrap() - 1.5).abs() < 1e-15);
        // Perfect synthesis scores 0, the mirrored motion scores the maximum penalty of eq. 20 (den -> 0).
        assert_eq!(eps_n(&e, &e).unwrap(), 0.0);
        let zero = [[0.0; 3]; 2];
        assert!(
            (eps_n(&e, &zero).unwrap() - 1.0).abs() < 1e-15,
            "mean pose scores 1"
        );
    }

    #[test]
    fn eps_m_by_hand_with_diagonal_covariance() {
        // Original: axis variances 4, 1, 9 (independent), built from ±2, ±1, ±3 patterns.
        let original: Vec<[f64; 3]> = (0..400)
            .map(|k| {
                let s = |p: usize| if (k / p).is_multiple_of(2) { 1.0 } else { -1.0 };
                [2.0 * s(1), 1.0 * s(2), 3.0 * s(4)]
            })
            .collect();
        let cov = covariance(&original).unwrap();
        // Errors of (2, 0, 0) everywhere: Mahalanobis = 2 / sqrt(var_x).
        let synth: Vec<[f64; 3]> = original.iter().map(|e| [e[0] + 2.0, e[1], e[2]]).collect();
        let expected = 2.0 / cov[(0, 0)].sqrt();
        assert!((eps_m(&original, &synth).unwrap() - expected).abs() < 1e-9);
        assert!((cov[(0, 0)] - 4.0 * 400.0 / 399.0).abs() < 1e-9);
        assert!(cov[(0, 1)].abs() < 1e-9);
    }

    #[test]
    fn errors_are_typed() {
        let e = [[0.0; 3]; 3];
        assert!(matches!(
            eps_n(&e, &e[..2]),
            Err(MetricError::LengthMismatch { .. })
        ));
        let bad = [[0.0, f64::NAN, 0.0]; 3];
        assert_eq!(
            eps_e(&e, &bad),
            Err(MetricError::NotFinite {
                which: "synthesized",
                frame: 0
            })
        );
        assert_eq!(eps_m(&e, &e), Err(MetricError::SingularCovariance));
    }

    #[test]
    fn lag_of_a_delayed_copy_is_found() {
        // Speech-like bursts; the motion is the same bursts delayed by 7 frames.
        let speech: Vec<f64> = (0..600)
            .map(|k| ((k as f64 * 0.05).sin() * (k as f64 * 0.013).cos()).max(0.0))
            .collect();
        let motion: Vec<f64> = (0..600)
            .map(|k| if k >= 7 { speech[k - 7] } else { 0.0 })
            .collect();
        let (lag, c) = best_lag(&motion, &speech, 20).unwrap();
        assert_eq!(lag, 7);
        assert!(c > 0.99);
    }

    #[test]
    fn velocity_and_diversity() {
        let o: Vec<[f64; 3]> = (0..101)
            .map(|k| [k as f64 * 0.1, 0.0, (k % 2) as f64])
            .collect();
        let v = mean_abs_velocity(&o, 30.0);
        assert!((v[0] - 3.0).abs() < 1e-12 && v[1] == 0.0 && (v[2] - 30.0).abs() < 1e-12);
        let s: Vec<[f64; 3]> = o.iter().map(|e| [e[0] * 2.0, e[1], e[2]]).collect();
        let d = diversity(&o, &s);
        assert!((d[0] - 2.0).abs() < 1e-12 && d[1].is_nan() && (d[2] - 1.0).abs() < 1e-12);
        let ms = MeanStd::of(&[1.0, 2.0, 3.0]);
        assert_eq!(ms.pair(), [2.0, 1.0]);
    }
}
