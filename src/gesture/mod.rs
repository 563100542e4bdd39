//! Head-gesture geometry and features (§2.1): Euler angles in the paper's convention (eqs. 3–5), the
//! angle-series type shared by every module with its one CSV layout, and the gesture feature stream f^g
//! (eq. 1).
//!
//! Convention (everywhere in the project): R = Rx(θ)·Ry(φ)·Rz(ψ); θ about x (nod), φ about y (turn), ψ about
//! z (tilt). Degrees in files and UI, radians inside the maths.

pub mod angles;
pub mod camera;
pub mod euler;
pub mod kalman;
pub mod rigid;
pub mod tracker_settings;

pub use angles::{AngleError, HeadAngles};
pub use euler::{euler_from_rotation, rotation_from_euler};

/// The gesture feature vector of eq. 1 for every frame: f_k = [θ, φ, ψ, Δθ, Δφ, Δψ] (degrees), with
/// Δe_k = e_k − e_{k−1} and Δe_0 = 0.
pub fn gesture_features(angles_deg: &[[f64; 3]]) -> Vec<[f64; 6]> {
    angles_deg
        .iter()
        .enumerate()
        .map(|(k, e)| {
            let prev = if k == 0 { e } else { &angles_deg[k - 1] };
            [
                e[0],
                e[1],
                e[2],
                e[0] - prev[0],
                e[1] - prev[1],
                e[2] - prev[2],
            ]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn features_are_angles_and_first_differences() {
        let f = gesture_features(&[[1.0, 2.0, 3.0], [2.0, 0.0, 3.5]]);
        assert_eq!(f[0], [1.0, 2.0, 3.0, 0.0, 0.0, 0.0]);
        assert_eq!(f[1], [2.0, 0.0, 3.5, 1.0, -2.0, 0.5]);
    }
}
