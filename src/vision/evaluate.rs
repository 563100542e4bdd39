//! Scoring a tracked angle series against a reference: per-axis mean absolute error (synthetic truth) and
//! per-axis correlation (real clips with a model-fitted reference).
//!
//! The tracker's angles are relative to its reference frame k_r, the truth is absolute; the estimate is
//! anchored at the truth's pose in frame k_r: R_abs(k) = R_est(k)·R_truth(k_r) (W_k = R_k·W_kr), then both
//! are compared as Euler angles (eq. 4) over the frames both series have.

use crate::gesture::angles::HeadAngles;
use crate::gesture::euler::{euler_from_rotation, rotation_from_euler};
use crate::metrics::correlation;

/// Per-axis scores [θ, φ, ψ].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AxisScores {
    pub mean_abs_error_deg: [f64; 3],
    pub rms_error_deg: [f64; 3],
    pub max_abs_error_deg: [f64; 3],
    pub correlation: [f64; 3],
    pub frames: usize,
}

fn rad(e: &[f64; 3]) -> [f64; 3] {
    [e[0].to_radians(), e[1].to_radians(), e[2].to_radians()]
}

/// The estimate (relative to frame `reference_frame`) expressed absolutely by the truth's pose there.
pub fn anchor(estimate: &[[f64; 3]], truth: &[[f64; 3]], reference_frame: usize) -> Vec<[f64; 3]> {
    let Some(t_ref) = truth.get(reference_frame) else {
        return estimate.to_vec();
    };
    let r_ref = rotation_from_euler(rad(t_ref));
    estimate
        .iter()
        .map(|e| {
            let a = euler_from_rotation(&(rotation_from_euler(rad(e)) * r_ref));
            [a[0].to_degrees(), a[1].to_degrees(), a[2].to_degrees()]
        })
        .collect()
}

/// Scores `estimate` against `truth` after anchoring at `reference_frame`.
pub fn score(estimate: &HeadAngles, truth: &HeadAngles, reference_frame: usize) -> AxisScores {
    let n = estimate.len().min(truth.len());
    let est = anchor(&estimate.deg[..n], &truth.deg[..n], reference_frame);
    let tr = &truth.deg[..n];
    let mut s = AxisScores {
        mean_abs_error_deg: [0.0; 3],
        rms_error_deg: [0.0; 3],
        max_abs_error_deg: [0.0; 3],
        correlation: [0.0; 3],
        frames: n,
    };
    if n == 0 {
        return s;
    }
    for axis in 0..3 {
        let mut sum = 0.0;
        let mut sq = 0.0;
        let mut mx: f64 = 0.0;
        for k in 0..n {
            // Wrap the difference into (−180, 180].
            let d = (est[k][axis] - tr[k][axis] + 180.0).rem_euclid(360.0) - 180.0;
            sum += d.abs();
            sq += d * d;
            mx = mx.max(d.abs());
        }
        s.mean_abs_error_deg[axis] = sum / n as f64;
        s.rms_error_deg[axis] = (sq / n as f64).sqrt();
        s.max_abs_error_deg[axis] = mx;
        let a: Vec<f64> = est.iter().map(|e| e[axis]).collect();
        let b: Vec<f64> = tr.iter().map(|e| e[axis]).collect();
        s.correlation[axis] = correlation(&a, &b);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn anchoring_recovers_absolute_angles() {
        // Truth: absolute angles; estimate: rotations relative to frame 1.
        let truth = vec![[5.0, -3.0, 2.0], [10.0, 4.0, -6.0], [20.0, -15.0, 8.0]];
        let r1 = rotation_from_euler(rad(&truth[1]));
        let est: Vec<[f64; 3]> = truth
            .iter()
            .map(|t| {
                let rel = rotation_from_euler(rad(t)) * r1.transpose();
                let a = euler_from_rotation(&rel);
                [a[0].to_degrees(), a[1].to_degrees(), a[2].to_degrees()]
            })
            .collect();
        let s = score(
            &HeadAngles::new(30.0, est),
            &HeadAngles::new(30.0, truth),
            1,
        );
        for a in 0..3 {
            assert!(s.mean_abs_error_deg[a] < 1e-9, "{s:?}");
            assert!((s.correlation[a] - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn errors_and_correlation_by_hand() {
        let truth = HeadAngles::new(30.0, vec![[0.0; 3], [1.0, 2.0, 3.0], [2.0, 4.0, 6.0]]);
        let est = HeadAngles::new(
            30.0,
            vec![[0.0; 3], [2.0, 2.0, 3.0], [2.0, 4.0, 9.0], [5.0; 3]],
        );
        let s = score(&est, &truth, 0);
        assert_eq!(s.frames, 3);
        assert!((s.mean_abs_error_deg[0] - 1.0 / 3.0).abs() < 1e-6);
        assert!((s.max_abs_error_deg[2] - 3.0).abs() < 1e-6);
        assert!(s.mean_abs_error_deg[1] < 1e-6);
        assert!((correlation(&[1.0, 2.0, 3.0], &[-2.0, -4.0, -6.0]) + 1.0).abs() < 1e-12);
        assert_eq!(correlation(&[1.0, 1.0], &[0.0, 2.0]), 0.0);
    }
}
