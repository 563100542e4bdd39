//! Intensity contour as Praat's "To Intensity": the paper's I of §2.2 ("squared sound intensities weighted
//! with a 32 ms Kaiser-20 window … shifted by 10 ms").
//!
//! With minimum pitch `p` (100 Hz in the paper) the effective window is `3.2 / p` (32 ms) and the physical
//! window twice that, `6.4 / p` (64 ms): `2·⌊(3.2/p)·fs⌋ + 1` samples weighted by a Kaiser window
//! `w(x) = I0(β·√(1 − x²))`, `x ∈ [−1, 1]`, with `β = 2π² + 0.5` ("Kaiser-20": about −20·π dB side lobes).
//! Each frame's value is `10·log10( (Σ w·s²) / (Σ w) / (2·10⁻⁵)² )` dB, i.e. samples are read as pressure
//! in pascal against the hearing threshold; values below 10⁻³⁰ of it give −300 dB. With `subtract_mean`
//! (Praat's default, and what the reference CSVs use) each window's mean pressure is removed first.
//! Frames are placed as Praat places them ([`super::short_term_frames`] with the physical window).

use crate::audio::Audio;
use crate::signal::pitch::{MIN_FLOOR_HZ, MIN_TIME_STEP_S, floor_is_valid, time_step_is_valid};

/// Parameters of "To Intensity".
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntensityParams {
    /// Sets the window: effective `3.2 / minimum_pitch_hz`, physical twice that.
    pub minimum_pitch_hz: f64,
    /// Time between frame centres (s); 0 means Praat's automatic `0.8 / minimum_pitch_hz`.
    pub time_step_s: f64,
    /// Remove each window's mean pressure (DC) before squaring.
    pub subtract_mean: bool,
}

impl Default for IntensityParams {
    fn default() -> Self {
        Self {
            minimum_pitch_hz: 100.0,
            time_step_s: 0.01,
            subtract_mean: true,
        }
    }
}

/// Kaiser window parameter of Praat's intensity analysis.
pub const KAISER_BETA: f64 = 2.0 * std::f64::consts::PI * std::f64::consts::PI + 0.5;
/// Reference pressure of the dB scale (Pa).
pub const HEARING_THRESHOLD_PA: f64 = 2.0e-5;

#[derive(Debug, thiserror::Error)]
pub enum IntensityError {
    #[error("minimum pitch must be at least {MIN_FLOOR_HZ} Hz, got {0}")]
    InvalidMinimumPitch(f64),
    #[error("time step must be 0 (automatic) or at least {MIN_TIME_STEP_S} s, got {0} s")]
    InvalidTimeStep(f64),
    #[error(
        "the sound lasts {duration_s:.4} s, shorter than one intensity window ({window_s:.4} s = 6.4 / minimum pitch)"
    )]
    TooShort { duration_s: f64, window_s: f64 },
}

/// Intensity in dB; frame `i` is centred at `first_time_s + i * time_step_s`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct IntensityTrack {
    pub first_time_s: f64,
    pub time_step_s: f64,
    pub db: Vec<f64>,
}

impl IntensityTrack {
    pub fn len(&self) -> usize {
        self.db.len()
    }
    pub fn is_empty(&self) -> bool {
        self.db.is_empty()
    }
    pub fn time_s(&self, i: usize) -> f64 {
        self.first_time_s + i as f64 * self.time_step_s
    }
}

/// Modified Bessel function of the first kind, order 0 (power series; accurate to rounding for the
/// arguments of a Kaiser window).
pub fn bessel_i0(x: f64) -> f64 {
    let q = 0.25 * x * x;
    let mut term = 1.0;
    let mut sum = 1.0;
    let mut k = 1.0;
    while term > 1e-17 * sum {
        term *= q / (k * k);
        sum += term;
        k += 1.0;
    }
    sum
}

impl IntensityParams {
    /// The minimum pitch and time step within what [`to_intensity`] accepts.
    pub fn validate(&self) -> Result<(), IntensityError> {
        if !floor_is_valid(self.minimum_pitch_hz) {
            return Err(IntensityError::InvalidMinimumPitch(self.minimum_pitch_hz));
        }
        if !time_step_is_valid(self.time_step_s) {
            return Err(IntensityError::InvalidTimeStep(self.time_step_s));
        }
        Ok(())
    }
}

/// The intensity contour of `audio`.
pub fn to_intensity(
    audio: &Audio,
    params: &IntensityParams,
) -> Result<IntensityTrack, IntensityError> {
    params.validate()?;
    let fs = audio.sample_rate_hz as f64;
    let logical_window_s = 3.2 / params.minimum_pitch_hz;
    let step_s = if params.time_step_s > 0.0 {
        params.time_step_s
    } else {
        logical_window_s / 4.0
    };
    let physical_window_s = 2.0 * logical_window_s;
    let half_window_s = 0.5 * physical_window_s;
    let half = (half_window_s * fs).floor() as usize;
    let window: Vec<f64> = (0..=2 * half)
        .map(|i| {
            let x = (i as f64 - half as f64) / fs / half_window_s;
            bessel_i0(KAISER_BETA * (1.0 - x * x).max(0.0).sqrt())
        })
        .collect();
    let x = &audio.samples;
    let (n_frames, first_time_s) = super::short_term_frames(x.len(), fs, physical_window_s, step_s)
        .ok_or(IntensityError::TooShort {
            duration_s: audio.duration_s(),
            window_s: physical_window_s,
        })?;
    let reference = HEARING_THRESHOLD_PA * HEARING_THRESHOLD_PA;
    let mut db = Vec::with_capacity(n_frames);
    let mut buf = Vec::with_capacity(window.len());
    for i in 0..n_frames {
        let t = first_time_s + i as f64 * step_s;
        // Nearest sample to t (sample j is centred at (j + 0.5) / fs).
        let centre = super::nearest_sample_index(t, fs);
        let lo = (centre - half as isize).max(0);
        let hi = (centre + half as isize).min(x.len() as isize - 1);
        if hi < lo {
            db.push(-300.0);
            continue;
        }
        let (lo, hi) = (lo as usize, hi as usize);
        let w_off = (lo as isize - (centre - half as isize)) as usize;
        buf.clear();
        buf.extend(x[lo..=hi].iter().map(|&s| s as f64));
        if params.subtract_mean {
            let mean = buf.iter().sum::<f64>() / buf.len() as f64;
            buf.iter_mut().for_each(|v| *v -= mean);
        }
        let w = &window[w_off..w_off + buf.len()];
        let sum_xw: f64 = buf.iter().zip(w).map(|(v, w)| v * v * w).sum();
        let sum_w: f64 = w.iter().sum();
        let ratio = sum_xw / sum_w / reference;
        db.push(if ratio < 1e-30 {
            -300.0
        } else {
            10.0 * ratio.log10()
        });
    }
    Ok(IntensityTrack {
        first_time_s,
        time_step_s: step_s,
        db,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_minimum_pitch_or_time_step_without_bound_is_refused() {
        let audio = Audio {
            sample_rate_hz: 16_000,
            samples: vec![0.0; 16_000],
        };
        for (p, w) in [
            (
                IntensityParams {
                    minimum_pitch_hz: 1e-9,
                    ..IntensityParams::default()
                },
                "minimum pitch",
            ),
            (
                IntensityParams {
                    time_step_s: 1e-12,
                    ..IntensityParams::default()
                },
                "time step",
            ),
        ] {
            let e = to_intensity(&audio, &p).unwrap_err().to_string();
            assert!(e.contains(w), "{e}");
        }
    }

    #[test]
    fn bessel_matches_tabulated_values() {
        // Abramowitz & Stegun table 9.8: I0(1) = 1.266065878, I0(5) = 27.23987182.
        assert!((bessel_i0(0.0) - 1.0).abs() < 1e-15);
        assert!((bessel_i0(1.0) - 1.266_065_877_752_008).abs() < 1e-12);
        assert!((bessel_i0(5.0) - 27.239_871_823_604_44).abs() < 1e-9);
    }

    #[test]
    fn sine_of_known_amplitude_gives_its_power_in_db() {
        // A 1 Pa amplitude sine has mean power 0.5 Pa²: 10·log10(0.5 / 4e-10) = 90.97 dB.
        let fs = 16_000;
        let audio = Audio {
            sample_rate_hz: fs,
            samples: (0..fs)
                .map(|i| (2.0 * std::f64::consts::PI * 440.0 * i as f64 / fs as f64).sin() as f32)
                .collect(),
        };
        let tr = to_intensity(&audio, &IntensityParams::default()).unwrap();
        let expected = 10.0 * (0.5f64 / 4e-10).log10();
        for &v in &tr.db {
            assert!((v - expected).abs() < 0.01, "{v} vs {expected}");
        }
        // Frames: floor((1 - 0.064) / 0.01) + 1 = 94, first centred at 0.5 - 0.47 + 0.005.
        assert_eq!(tr.len(), 94);
        assert!((tr.first_time_s - 0.035).abs() < 1e-12);
    }

    #[test]
    fn silence_and_short_sounds() {
        let silent = Audio {
            sample_rate_hz: 8000,
            samples: vec![0.0; 8000],
        };
        let tr = to_intensity(&silent, &IntensityParams::default()).unwrap();
        assert!(tr.db.iter().all(|&v| v == -300.0));
        let short = Audio {
            sample_rate_hz: 8000,
            samples: vec![0.1; 100],
        };
        assert!(matches!(
            to_intensity(&short, &IntensityParams::default()),
            Err(IntensityError::TooShort { .. })
        ));
    }
}
