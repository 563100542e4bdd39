//! Post-smoothing of the Euler-angle track by the Kalman filter of §2.1.3 (eqs. 6–7), its
//! Rauch–Tung–Striebel smoother, and linear interpolation of short gaps.
//!
//! State f_k = [e_k; Δe_k] (angles and their first differences, degrees), f_{k+1} = F f_k + G u_k,
//! z_k = H f_k + r_k with F = [[I, I], [0, I]], G = I₆, H = [I 0]. The model noise u_k has covariance
//! diag(σ_e², σ_e², σ_e², σ_Δ², σ_Δ², σ_Δ²) and the measurement noise r_k has σ_z² I₃ — the three noise
//! levels are [`KalmanParams`]. Frames without a measurement (`None`) are predicted only, so the filter and
//! smoother also bridge tracking gaps.
//!
//! The paper runs the filter; offline the smoother is preferable because it has no lag, so the tracker
//! uses [`kalman_smooth`] and [`kalman_filter`] is kept for causal use.

use nalgebra::{SMatrix, SVector};

type M6 = SMatrix<f64, 6, 6>;
type V6 = SVector<f64, 6>;
type M36 = SMatrix<f64, 3, 6>;

/// Noise levels of eqs. 6–7 (standard deviations, degrees per frame).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct KalmanParams {
    /// σ_e: model noise on the angles.
    pub process_angle_deg: f64,
    /// σ_Δ: model noise on the first differences (how fast the angular velocity may change).
    pub process_rate_deg: f64,
    /// σ_z: measurement noise of the tracked angles.
    pub measurement_deg: f64,
    /// Standard deviation of the initial state (angles and differences).
    pub initial_std_deg: f64,
}

impl Default for KalmanParams {
    fn default() -> Self {
        Self {
            process_angle_deg: 0.05,
            process_rate_deg: 0.25,
            measurement_deg: 0.3,
            initial_std_deg: 10.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KalmanError {
    #[error("Kalman parameter {name} = {value} must be a positive finite number (degrees)")]
    InvalidParam { name: &'static str, value: f64 },
    #[error("Kalman smoothing: no frame has a measurement")]
    NoMeasurement,
}

impl KalmanParams {
    pub fn validate(&self) -> Result<(), KalmanError> {
        for (name, value) in [
            ("process_angle_deg", self.process_angle_deg),
            ("process_rate_deg", self.process_rate_deg),
            ("measurement_deg", self.measurement_deg),
            ("initial_std_deg", self.initial_std_deg),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(KalmanError::InvalidParam { name, value });
            }
        }
        Ok(())
    }
}

struct Model {
    f: M6,
    q: M6,
    h: M36,
    r: SMatrix<f64, 3, 3>,
}

fn model(p: &KalmanParams) -> Model {
    let mut f = M6::identity();
    let mut q = M6::zeros();
    let mut h = M36::zeros();
    for i in 0..3 {
        f[(i, i + 3)] = 1.0;
        q[(i, i)] = p.process_angle_deg.powi(2);
        q[(i + 3, i + 3)] = p.process_rate_deg.powi(2);
        h[(i, i)] = 1.0;
    }
    Model {
        f,
        q,
        h,
        r: SMatrix::<f64, 3, 3>::identity() * p.measurement_deg.powi(2),
    }
}

struct Pass {
    /// Filtered means and covariances.
    xf: Vec<V6>,
    pf: Vec<M6>,
    /// One-step predictions x_{k|k-1}, P_{k|k-1}.
    xp: Vec<V6>,
    pp: Vec<M6>,
}

fn forward(obs: &[Option<[f64; 3]>], p: &KalmanParams) -> Result<(Pass, Model), KalmanError> {
    p.validate()?;
    let first = obs
        .iter()
        .flatten()
        .next()
        .ok_or(KalmanError::NoMeasurement)?;
    let m = model(p);
    let n = obs.len();
    let mut pass = Pass {
        xf: Vec::with_capacity(n),
        pf: Vec::with_capacity(n),
        xp: Vec::with_capacity(n),
        pp: Vec::with_capacity(n),
    };
    let mut x = V6::new(first[0], first[1], first[2], 0.0, 0.0, 0.0);
    let mut pc = M6::identity() * p.initial_std_deg.powi(2);
    for (k, z) in obs.iter().enumerate() {
        if k > 0 {
            x = m.f * x;
            pc = m.f * pc * m.f.transpose() + m.q;
        }
        pass.xp.push(x);
        pass.pp.push(pc);
        if let Some(z) = z {
            let zv = SVector::<f64, 3>::new(z[0], z[1], z[2]);
            let s = m.h * pc * m.h.transpose() + m.r;
            // S is symmetric positive definite (R > 0), so the inverse exists.
            let s_inv = s.try_inverse().unwrap_or_else(SMatrix::<f64, 3, 3>::zeros);
            let gain = pc * m.h.transpose() * s_inv;
            x += gain * (zv - m.h * x);
            // Joseph form keeps P symmetric positive definite.
            let ikh = M6::identity() - gain * m.h;
            pc = ikh * pc * ikh.transpose() + gain * m.r * gain.transpose();
        }
        pass.xf.push(x);
        pass.pf.push(pc);
    }
    Ok((pass, m))
}

fn to_rows(xs: &[V6]) -> Vec<[f64; 6]> {
    xs.iter()
        .map(|x| [x[0], x[1], x[2], x[3], x[4], x[5]])
        .collect()
}

/// The causal Kalman filter of eqs. 6–7: per frame the filtered state [θ, φ, ψ, Δθ, Δφ, Δψ] (degrees).
pub fn kalman_filter(
    obs: &[Option<[f64; 3]>],
    params: &KalmanParams,
) -> Result<Vec<[f64; 6]>, KalmanError> {
    let (pass, _) = forward(obs, params)?;
    Ok(to_rows(&pass.xf))
}

/// The Rauch–Tung–Striebel smoother of the same model: per frame E[f_k | all measurements].
pub fn kalman_smooth(
    obs: &[Option<[f64; 3]>],
    params: &KalmanParams,
) -> Result<Vec<[f64; 6]>, KalmanError> {
    let (pass, m) = forward(obs, params)?;
    let n = obs.len();
    let mut xs = pass.xf.clone();
    let mut ps = pass.pf.clone();
    for k in (0..n.saturating_sub(1)).rev() {
        let Some(pp_inv) = pass.pp[k + 1].try_inverse() else {
            continue;
        };
        let c = pass.pf[k] * m.f.transpose() * pp_inv;
        xs[k] = pass.xf[k] + c * (xs[k + 1] - pass.xp[k + 1]);
        ps[k] = pass.pf[k] + c * (ps[k + 1] - pass.pp[k + 1]) * c.transpose();
    }
    Ok(to_rows(&xs))
}

/// Fills runs of at most `max_gap` missing frames that have a measurement on both sides by linear
/// interpolation; longer gaps and gaps at either end stay `None`. Returns the series and, per frame,
/// whether it was filled.
pub fn interpolate_gaps(
    obs: &[Option<[f64; 3]>],
    max_gap: usize,
) -> (Vec<Option<[f64; 3]>>, Vec<bool>) {
    let mut out = obs.to_vec();
    let mut filled = vec![false; obs.len()];
    let mut last: Option<usize> = None;
    for k in 0..obs.len() {
        let Some(b) = obs[k] else { continue };
        if let Some(j) = last {
            let gap = k - j - 1;
            if gap > 0
                && gap <= max_gap
                && let Some(a) = obs[j]
            {
                for (i, slot) in out.iter_mut().enumerate().take(k).skip(j + 1) {
                    let w = (i - j) as f64 / (k - j) as f64;
                    *slot = Some([
                        a[0] + w * (b[0] - a[0]),
                        a[1] + w * (b[1] - a[1]),
                        a[2] + w * (b[2] - a[2]),
                    ]);
                    filled[i] = true;
                }
            }
        }
        last = Some(k);
    }
    (out, filled)
}

/// Fills every missing frame: interior gaps linearly, leading and trailing gaps by holding the nearest
/// measurement. `None` when nothing was measured.
pub fn fill_all(obs: &[Option<[f64; 3]>]) -> Option<Vec<[f64; 3]>> {
    let (inner, _) = interpolate_gaps(obs, usize::MAX);
    let first = inner.iter().flatten().next().copied()?;
    let mut held = first;
    Some(
        inner
            .iter()
            .map(|e| {
                if let Some(e) = e {
                    held = *e;
                }
                held
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    fn noisy_ramp(n: usize, slope: [f64; 3], sd: f64, seed: u64) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0, sd).unwrap();
        let truth: Vec<[f64; 3]> = (0..n)
            .map(|k| {
                let t = k as f64;
                [slope[0] * t, 5.0 + slope[1] * t, -2.0 + slope[2] * t]
            })
            .collect();
        let meas = truth
            .iter()
            .map(|e| {
                [
                    e[0] + noise.sample(&mut rng),
                    e[1] + noise.sample(&mut rng),
                    e[2] + noise.sample(&mut rng),
                ]
            })
            .collect();
        (truth, meas)
    }

    fn rms(a: &[[f64; 3]], b: impl Fn(usize) -> [f64; 3]) -> f64 {
        let mut s = 0.0;
        for (k, x) in a.iter().enumerate() {
            let y = b(k);
            s += (0..3).map(|i| (x[i] - y[i]).powi(2)).sum::<f64>();
        }
        (s / (3 * a.len()) as f64).sqrt()
    }

    #[test]
    fn smoother_reduces_noise_on_a_ramp_and_recovers_the_slope() {
        let slope = [0.2, -0.1, 0.05];
        let (truth, meas) = noisy_ramp(300, slope, 1.0, 7);
        let obs: Vec<_> = meas.iter().map(|m| Some(*m)).collect();
        let p = KalmanParams {
            process_angle_deg: 0.01,
            process_rate_deg: 0.005,
            measurement_deg: 1.0,
            initial_std_deg: 10.0,
        };
        let raw = rms(&meas, |k| truth[k]);
        let sm = kalman_smooth(&obs, &p).unwrap();
        let sm_angles: Vec<[f64; 3]> = sm.iter().map(|s| [s[0], s[1], s[2]]).collect();
        let err = rms(&sm_angles, |k| truth[k]);
        assert!(err < 0.3 * raw, "smoothed rms {err} vs raw {raw}");
        let filt = kalman_filter(&obs, &p).unwrap();
        let f_angles: Vec<[f64; 3]> = filt.iter().map(|s| [s[0], s[1], s[2]]).collect();
        let ferr = rms(&f_angles[50..], |k| truth[k + 50]);
        assert!(
            ferr < 0.6 * raw && err < ferr,
            "filter {ferr}, smoother {err}"
        );
        for s in &sm[20..280] {
            for i in 0..3 {
                assert!((s[3 + i] - slope[i]).abs() < 0.03, "rate {:?}", s);
            }
        }
    }

    #[test]
    fn missing_measurements_are_bridged() {
        let slope = [0.3, 0.0, -0.2];
        let (truth, meas) = noisy_ramp(100, slope, 0.05, 3);
        let obs: Vec<_> = meas
            .iter()
            .enumerate()
            .map(|(k, m)| {
                if (40..50).contains(&k) {
                    None
                } else {
                    Some(*m)
                }
            })
            .collect();
        let sm = kalman_smooth(&obs, &KalmanParams::default()).unwrap();
        for k in 40..50 {
            for i in 0..3 {
                assert!((sm[k][i] - truth[k][i]).abs() < 0.3, "frame {k}");
            }
        }
    }

    #[test]
    fn bad_parameters_and_empty_input_are_errors() {
        let p = KalmanParams {
            measurement_deg: 0.0,
            ..KalmanParams::default()
        };
        assert_eq!(
            kalman_smooth(&[Some([0.0; 3])], &p).unwrap_err(),
            KalmanError::InvalidParam {
                name: "measurement_deg",
                value: 0.0
            }
        );
        assert_eq!(
            kalman_filter(&[None, None], &KalmanParams::default()).unwrap_err(),
            KalmanError::NoMeasurement
        );
    }

    #[test]
    fn short_gaps_are_interpolated_and_long_ones_kept() {
        let obs = vec![
            None,
            Some([0.0, 0.0, 0.0]),
            None,
            None,
            Some([3.0, -3.0, 6.0]),
            None,
            None,
            None,
            Some([0.0; 3]),
            None,
        ];
        let (out, filled) = interpolate_gaps(&obs, 2);
        assert_eq!(out[2], Some([1.0, -1.0, 2.0]));
        assert_eq!(out[3], Some([2.0, -2.0, 4.0]));
        assert!(filled[2] && filled[3] && !filled[1]);
        assert!(out[5].is_none() && out[0].is_none() && out[9].is_none());
        let all = fill_all(&obs).unwrap();
        assert_eq!(all[0], [0.0; 3]);
        assert_eq!(all[6], [1.5, -1.5, 3.0]);
        assert_eq!(all[9], [0.0; 3]);
        assert!(fill_all(&[None, None]).is_none());
    }
}
