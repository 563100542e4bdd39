//! The prosody feature stream of §2.2: `f^p_k = [V_k, ΔV_k, I_k]` at 100 Hz (eq. 9).
//!
//! Pipeline, for one recording:
//! 1. **Contours.** Pitch by [`crate::signal::pitch`] (Praat's "To Pitch (ac)", the paper's ref. 26) and
//!    intensity by [`crate::signal::intensity`] (32 ms Kaiser-20, the paper's I), both at their own frame
//!    times, then put on the 100 Hz grid of [`crate::time`] (frame `k` at `k / 100` s) by nearest frame.
//!    Grid frames outside the pitch analysis are unvoiced; outside the intensity analysis they take the
//!    nearest edge frame's value.
//! 2. **Active utterances** ([`UtteranceParams`]): a frame is *loud* when its intensity exceeds
//!    `max(P95 − speech_db_below_peak, P10 + noise_margin_db)`, P95/P10 being the 95th/10th percentiles of
//!    the file's intensity (the loud level and the noise floor). Loud runs separated by pauses shorter
//!    than `min_pause_s` are joined; runs shorter than `min_utterance_s` or with fewer than
//!    `min_voiced_frames` voiced frames are dropped; survivors are widened by `hangover_s` on each side.
//! 3. **V.** The mean F0 over the voiced frames of the active utterances is removed; inside each
//!    utterance, unvoiced frames are bridged by linear interpolation between the neighbouring voiced
//!    values (held flat at the utterance's edges), and the contour is low-pass filtered with a zero-phase
//!    Butterworth ([`ProsodyParams::pitch_lowpass_cutoff_hz`], order [`ProsodyParams::pitch_lowpass_order`])
//!    "to reduce discontinuities".
//! 4. **I.** The mean intensity (dB) over the active frames is removed. A frame of digital silence (a
//!    window of exact zeros: Praat's −300 dB) counts as a level like any other. No real recording in
//!    `../shared/data` has one inside an utterance; the synthetic voice's exact-zero pauses do (10–21
//!    of about 5,800 active frames per 90 s story, which make the deviation of step 7 21–26 dB
//!    instead of 14). Putting them at the quietest measured level was tried (stop 20) and made the
//!    synthetic Table 1 worse on 4 of 6 seeds, so it is left as Praat's value.
//! 5. **ΔV** by the regression of eq. 8, `ΔV_k = Σ_{i=1}^{2} i (V_{k+i} − V_{k−i}) / (2 Σ i²)`, of the
//!    post-processed contour of each utterance, indices clamped at the utterance's edges.
//! 6. **Fill.** Every frame outside the active utterances gets zero-mean Gaussian noise in the
//!    contours' own units, as the paper says: unit variance in V (Hz) and in I (dB), and in ΔV the
//!    spread eq. 8 gives unit white noise, σ = √(1/10) Hz per frame ([`FILL_DELTA_STD`]) — one seeded
//!    `ChaCha8Rng`, V first, then I, then ΔV, in frame order. ΔV gets its own draws rather than eq. 8
//!    over the V noise: between utterances there is no pitch contour to differentiate, and the
//!    regression of white noise is a fixed linear function of the neighbouring V values — a temporal
//!    structure (worth ≈ 0.5 nats per frame) that a parallel HMM models by chopping every pause into
//!    short segments of extra branches, which then are not left for the speech patterns.
//! 7. **Scale.** With `normalise` (default), V, ΔV and I — fill included — are divided by their standard
//!    deviation over the active frames (ΔV: its root mean square), so speech has unit variance in each
//!    dimension and the pauses keep the paper's proportion: a narrow cluster at 0 (σ = 1 Hz or 1 dB
//!    against speech spreads of tens of Hz and several dB). Scaling the fill to unit variance along with
//!    speech would make pauses as wide as speech, and a 2-pattern Λp would then split by pitch level
//!    instead of speech against pause. Without `normalise` V stays in Hz, ΔV in Hz per frame and I in
//!    dB. Means and deviations are the recording's own unless [`ProsodyParams::fixed_stats`] supplies
//!    corpus-wide ones (the paper's mean is over all contours).
//!
//! The raw contours on the grid, the voicing and activity masks and the utterances are kept next to the
//! features for plots.

use std::io::Write;
use std::path::Path;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::audio::Audio;
use crate::fsutil::{self, FileError};
use crate::progress::Control;
use crate::signal::filters::{FilterError, lowpass_zero_phase};
use crate::signal::intensity::{IntensityError, IntensityParams, IntensityTrack, to_intensity};
use crate::signal::pitch::{PitchError, PitchParams, PitchTrack, to_pitch_ac};
use crate::time::PROSODY_RATE_HZ;

/// Active-utterance detection; every threshold is named here with its default.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UtteranceParams {
    /// Loud frames are within this many dB of the file's loud level (its 95th intensity percentile).
    /// Default 35 dB.
    pub speech_db_below_peak: f64,
    /// …and at least this many dB above its noise floor (10th percentile). Default 6 dB.
    pub noise_margin_db: f64,
    /// Pauses shorter than this between loud runs are bridged (s). Default 0.15 s: longer than most stop
    /// closures inside words, shorter than the pauses between phrases (espeak's ≈ 0.22 s, for one).
    pub min_pause_s: f64,
    /// Utterances shorter than this are dropped (s). Default 0.2 s.
    pub min_utterance_s: f64,
    /// Utterances with fewer voiced frames than this are dropped. Default 5 (50 ms).
    pub min_voiced_frames: usize,
    /// Utterances are widened by this much on each side (s). Default 0.03 s (about the smear of the 64 ms
    /// intensity window).
    pub hangover_s: f64,
}

impl Default for UtteranceParams {
    fn default() -> Self {
        Self {
            speech_db_below_peak: 35.0,
            noise_margin_db: 6.0,
            min_pause_s: 0.15,
            min_utterance_s: 0.2,
            min_voiced_frames: 5,
            hangover_s: 0.03,
        }
    }
}

/// All parameters of the §2.2 stream.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProsodyParams {
    /// Pitch tracker (Praat defaults: floor 75 Hz, ceiling 600 Hz, 10 ms).
    pub pitch: PitchParams,
    /// Intensity (minimum pitch 100 Hz: the paper's 32 ms Kaiser-20 window, 10 ms).
    pub intensity: IntensityParams,
    pub utterance: UtteranceParams,
    /// Cut-off of the low-pass on the mean-removed pitch contour (Hz); the paper gives none. Default 8 Hz:
    /// keeps syllable-rate (≈ 4–5 Hz) intonation and removes frame-to-frame jitter and the corners left
    /// by bridging unvoiced gaps.
    pub pitch_lowpass_cutoff_hz: f64,
    /// Butterworth order of that low-pass (run forward and backward). Default 2.
    pub pitch_lowpass_order: usize,
    /// Divide V, ΔV and I (fill included) by their deviation over active frames (see the module doc).
    /// Default true.
    pub normalise: bool,
    /// Seed of the fill noise.
    pub seed: u64,
    /// Means and deviations to use instead of this recording's own. The paper removes "the mean of all
    /// pitch contours over all active utterances" of a speaker: compute [`ProsodyStats`] over the whole
    /// corpus (e.g. [`ProsodyStats::pooled`] of a first pass) and pass them here so that every file is
    /// centred and scaled alike. Fields left `None` fall back to the file's own value.
    pub fixed_stats: Option<ProsodyStats>,
}

impl Default for ProsodyParams {
    fn default() -> Self {
        Self {
            pitch: PitchParams::default(),
            intensity: IntensityParams::default(),
            utterance: UtteranceParams::default(),
            pitch_lowpass_cutoff_hz: 8.0,
            pitch_lowpass_order: 2,
            normalise: true,
            seed: 0,
            fixed_stats: None,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ProsodyError {
    #[error(transparent)]
    Pitch(#[from] PitchError),
    #[error(transparent)]
    Intensity(#[from] IntensityError),
    #[error(transparent)]
    Filter(#[from] FilterError),
    #[error("{name} must be a finite non-negative number, got {value}")]
    InvalidParameter { name: &'static str, value: f64 },
    #[error("{field}: {message}")]
    Field {
        field: &'static str,
        message: String,
    },
    #[error(
        "{name} must be finite and below 10^6 in size{}, got {value}",
        if *positive { ", and not negative" } else { "" }
    )]
    InvalidStatistic {
        name: &'static str,
        value: f64,
        positive: bool,
    },
    #[error(transparent)]
    File(#[from] FileError),
}

/// An active utterance: grid frames `start..end`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Utterance {
    pub start: usize,
    pub end: usize,
}

/// Statistics the normalisation used (absent when nothing was active or voiced).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProsodyStats {
    /// Mean F0 over voiced active frames (Hz), removed from V.
    pub pitch_mean_hz: Option<f64>,
    /// Standard deviation of the filtered, mean-removed contour over active frames (Hz).
    pub pitch_std_hz: Option<f64>,
    /// Mean intensity over active frames (dB), removed from I.
    pub intensity_mean_db: Option<f64>,
    /// Its standard deviation over active frames (dB).
    pub intensity_std_db: Option<f64>,
    /// Standard deviation of ΔV (eq. 8, before scaling) over active frames (Hz per frame); ΔV is divided
    /// by it when normalising. Absent in models saved before it existed (then the file's own is used).
    #[serde(default)]
    pub pitch_delta_std_hz: Option<f64>,
}

impl ProsodyStats {
    /// Corpus-level statistics from several recordings' features: means weighted by their voiced active
    /// (pitch) or active (intensity) frame counts, deviations pooled from the within-file variances and
    /// the spread of the file means.
    pub fn pooled(files: &[ProsodyFeatures]) -> ProsodyStats {
        let (pitch_mean_hz, pitch_std_hz) = pool_moments(files.iter().map(|f| {
            let n = (0..f.len())
                .filter(|&k| f.active[k] && f.f0_hz[k] > 0.0)
                .count();
            (f.stats.pitch_mean_hz, f.stats.pitch_std_hz, n)
        }));
        let (intensity_mean_db, intensity_std_db) = pool_moments(files.iter().map(|f| {
            let n = f.active.iter().filter(|&&a| a).count();
            (f.stats.intensity_mean_db, f.stats.intensity_std_db, n)
        }));
        // ΔV has mean ≈ 0 inside every utterance; pool its deviation about 0.
        let (_, pitch_delta_std_hz) = pool_moments(files.iter().map(|f| {
            let n = f.active.iter().filter(|&&a| a).count();
            (
                f.stats.pitch_delta_std_hz.map(|_| 0.0),
                f.stats.pitch_delta_std_hz,
                n,
            )
        }));
        ProsodyStats {
            pitch_mean_hz,
            pitch_std_hz,
            intensity_mean_db,
            intensity_std_db,
            pitch_delta_std_hz,
        }
    }
}

/// Pooled mean and standard deviation of groups given as (mean, deviation, count).
fn pool_moments(
    groups: impl Iterator<Item = (Option<f64>, Option<f64>, usize)>,
) -> (Option<f64>, Option<f64>) {
    let parts: Vec<(f64, f64, f64)> = groups
        .filter_map(|g| match g {
            (Some(m), sd, n) if n > 0 => Some((m, sd.unwrap_or(0.0), n as f64)),
            _ => None,
        })
        .collect();
    let n: f64 = parts.iter().map(|p| p.2).sum();
    if n == 0.0 {
        return (None, None);
    }
    let mean = parts.iter().map(|p| p.0 * p.2).sum::<f64>() / n;
    let var = parts
        .iter()
        .map(|p| p.2 * (p.1 * p.1 + (p.0 - mean).powi(2)))
        .sum::<f64>()
        / n;
    (Some(mean), Some(var.sqrt()))
}

/// The §2.2 stream with everything it was made from.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ProsodyFeatures {
    pub rate_hz: f64,
    /// V_k (normalised, or Hz when `normalise` is off).
    pub v: Vec<f64>,
    /// ΔV_k by eq. 8.
    pub dv: Vec<f64>,
    /// I_k (normalised, or dB when `normalise` is off).
    pub i: Vec<f64>,
    /// Raw F0 on the grid (Hz, 0 = unvoiced).
    pub f0_hz: Vec<f64>,
    /// Raw intensity on the grid (dB re 2·10⁻⁵ Pa).
    pub intensity_db: Vec<f64>,
    /// Inside an active utterance.
    pub active: Vec<bool>,
    pub utterances: Vec<Utterance>,
    pub stats: ProsodyStats,
    pub params: ProsodyParams,
}

impl ProsodyFeatures {
    pub fn len(&self) -> usize {
        self.v.len()
    }
    pub fn is_empty(&self) -> bool {
        self.v.is_empty()
    }
    pub fn time_s(&self, k: usize) -> f64 {
        crate::time::frame_time_s(k, self.rate_hz)
    }
    /// `f^p_k = [V_k, ΔV_k, I_k]` (eq. 9).
    pub fn frames(&self) -> Vec<[f64; 3]> {
        (0..self.len())
            .map(|k| [self.v[k], self.dv[k], self.i[k]])
            .collect()
    }
    pub fn voiced_fraction(&self) -> f64 {
        fraction(self.f0_hz.iter().map(|&f| f > 0.0))
    }
    pub fn active_fraction(&self) -> f64 {
        fraction(self.active.iter().copied())
    }

    /// Saves `time_s,V,dV,I,f0_hz,intensity_db,voiced,active` (one row per 10 ms frame) atomically,
    /// after a `# headgesture prosody; rate_hz=…` comment line.
    pub fn write_csv(&self, path: &Path) -> Result<(), FileError> {
        fsutil::atomic_write_with(path, |w| {
            writeln!(
                w,
                "# headgesture prosody (Sargin et al. 2008, sec. 2.2); rate_hz={}; normalised={}; seed={}",
                self.rate_hz, self.params.normalise, self.params.seed
            )?;
            writeln!(w, "{CSV_HEADER}")?;
            for k in 0..self.len() {
                writeln!(
                    w,
                    "{:.6},{:.6},{:.6},{:.6},{:.4},{:.4},{},{}",
                    self.time_s(k),
                    self.v[k],
                    self.dv[k],
                    self.i[k],
                    self.f0_hz[k],
                    self.intensity_db[k],
                    u8::from(self.f0_hz[k] > 0.0),
                    u8::from(self.active[k])
                )?;
            }
            Ok(())
        })
    }
}

pub const CSV_HEADER: &str = "time_s,V,dV,I,f0_hz,intensity_db,voiced,active";

fn fraction(it: impl ExactSizeIterator<Item = bool>) -> f64 {
    let n = it.len();
    if n == 0 {
        0.0
    } else {
        it.filter(|&b| b).count() as f64 / n as f64
    }
}

/// Standard deviation of eq. 8 over unit white noise: √(Σ 2 i² / (2 Σ i²)²) = √(10 / 100).
pub const FILL_DELTA_STD: f64 = 0.316_227_766_016_837_94;

/// Eq. 8: `ΔV_k = Σ_{i=1}^{2} i (V_{k+i} − V_{k−i}) / (2 Σ_{i=1}^{2} i²)`, indices clamped at the ends.
pub fn delta_eq8(v: &[f64]) -> Vec<f64> {
    let n = v.len() as isize;
    let at = |k: isize| v[k.clamp(0, n - 1) as usize];
    (0..n)
        .map(|k| {
            let num: f64 = (1..=2).map(|i| i as f64 * (at(k + i) - at(k - i))).sum();
            num / (2.0 * (1.0 + 4.0))
        })
        .collect()
}

/// The prosody stream of `audio` (§2.2).
pub fn prosody_features(
    audio: &Audio,
    params: &ProsodyParams,
    ctl: &Control,
) -> Result<ProsodyFeatures, ProsodyError> {
    params.validate()?;
    let pitch = to_pitch_ac(audio, &params.pitch, ctl)?;
    ctl.check().map_err(PitchError::from)?;
    let intensity = to_intensity(audio, &params.intensity)?;
    features_from_contours(audio.duration_s(), &pitch, &intensity, params)
}

impl ProsodyParams {
    /// Every parameter within what the §2.2 stream accepts: the pitch tracker's and intensity's own
    /// checks, the low-pass (designed once at the prosody rate), the utterance thresholds, and the fixed
    /// statistics (finite means, positive deviations). A saved model's parameters are checked with it.
    pub fn validate(&self) -> Result<(), ProsodyError> {
        self.pitch.validate().map_err(|e| ProsodyError::Field {
            field: "pitch",
            message: e.to_string(),
        })?;
        self.intensity.validate().map_err(|e| ProsodyError::Field {
            field: "intensity",
            message: e.to_string(),
        })?;
        crate::signal::filters::butterworth_lowpass(
            self.pitch_lowpass_order,
            self.pitch_lowpass_cutoff_hz,
            PROSODY_RATE_HZ,
        )
        .map_err(|e| ProsodyError::Field {
            field: "pitch_lowpass_cutoff_hz / pitch_lowpass_order",
            message: e.to_string(),
        })?;
        check_utterance(self)?;
        if let Some(s) = &self.fixed_stats {
            for (name, value, deviation) in [
                ("fixed_stats.pitch_mean_hz", s.pitch_mean_hz, false),
                ("fixed_stats.pitch_std_hz", s.pitch_std_hz, true),
                ("fixed_stats.intensity_mean_db", s.intensity_mean_db, false),
                ("fixed_stats.intensity_std_db", s.intensity_std_db, true),
                ("fixed_stats.pitch_delta_std_hz", s.pitch_delta_std_hz, true),
            ] {
                if let Some(v) = value
                    && !(v.is_finite() && v.abs() < 1e6 && (!deviation || v >= 0.0))
                {
                    return Err(ProsodyError::InvalidStatistic {
                        name,
                        value: v,
                        positive: deviation,
                    });
                }
            }
        }
        Ok(())
    }
}

fn check_utterance(p: &ProsodyParams) -> Result<(), ProsodyError> {
    let u = &p.utterance;
    for (name, value) in [
        ("speech_db_below_peak", u.speech_db_below_peak),
        ("noise_margin_db", u.noise_margin_db),
        ("min_pause_s", u.min_pause_s),
        ("min_utterance_s", u.min_utterance_s),
        ("hangover_s", u.hangover_s),
        ("pitch_lowpass_cutoff_hz", p.pitch_lowpass_cutoff_hz),
    ] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(ProsodyError::InvalidParameter { name, value });
        }
    }
    Ok(())
}

/// Steps 2–7 on already computed contours of a sound lasting `duration_s`.
pub fn features_from_contours(
    duration_s: f64,
    pitch: &PitchTrack,
    intensity: &IntensityTrack,
    params: &ProsodyParams,
) -> Result<ProsodyFeatures, ProsodyError> {
    params.validate()?;
    let rate_hz = PROSODY_RATE_HZ;
    let n = ((duration_s * rate_hz).round() as usize).max(1);
    let nearest = |t: f64, first: f64, step: f64| ((t - first) / step).round();
    let f0_hz: Vec<f64> = (0..n)
        .map(|k| {
            let j = nearest(k as f64 / rate_hz, pitch.first_time_s, pitch.time_step_s);
            if j >= 0.0 && (j as usize) < pitch.len() {
                pitch.f0_hz[j as usize]
            } else {
                0.0
            }
        })
        .collect();
    let intensity_db: Vec<f64> = (0..n)
        .map(|k| {
            let j = nearest(
                k as f64 / rate_hz,
                intensity.first_time_s,
                intensity.time_step_s,
            );
            let j = j.clamp(0.0, intensity.len().saturating_sub(1) as f64) as usize;
            intensity.db.get(j).copied().unwrap_or(-300.0)
        })
        .collect();
    let voiced: Vec<bool> = f0_hz.iter().map(|&f| f > 0.0).collect();
    let utterances = detect_utterances(&intensity_db, &voiced, rate_hz, &params.utterance);
    let mut active = vec![false; n];
    for u in &utterances {
        active[u.start..u.end].iter_mut().for_each(|a| *a = true);
    }

    // V: mean removal over voiced active frames, bridging, low-pass per utterance.
    let voiced_active: Vec<f64> = (0..n)
        .filter(|&k| active[k] && voiced[k])
        .map(|k| f0_hz[k])
        .collect();
    let fixed = params.fixed_stats.as_ref();
    let pitch_mean_hz = fixed
        .and_then(|s| s.pitch_mean_hz)
        .or_else(|| mean(&voiced_active));
    let mut v = vec![0.0; n];
    if let Some(mu) = pitch_mean_hz {
        for u in &utterances {
            let seg = bridge_unvoiced(&f0_hz[u.start..u.end], mu);
            let seg = lowpass_zero_phase(
                &seg,
                params.pitch_lowpass_cutoff_hz,
                rate_hz,
                params.pitch_lowpass_order,
            )?;
            v[u.start..u.end].copy_from_slice(&seg);
        }
    }
    let active_values =
        |x: &[f64]| -> Vec<f64> { (0..n).filter(|&k| active[k]).map(|k| x[k]).collect() };
    let pitch_std_hz = fixed
        .and_then(|s| s.pitch_std_hz)
        .or_else(|| pitch_mean_hz.and_then(|_| std_dev(&active_values(&v))));

    // I: mean removal over active frames.
    let active_db = active_values(&intensity_db);
    let intensity_mean_db = fixed
        .and_then(|s| s.intensity_mean_db)
        .or_else(|| mean(&active_db));
    let intensity_std_db = fixed
        .and_then(|s| s.intensity_std_db)
        .or_else(|| std_dev(&active_db));
    let mut i: Vec<f64> = intensity_db
        .iter()
        .map(|&d| d - intensity_mean_db.unwrap_or(0.0))
        .collect();

    // ΔV (eq. 8) of the post-processed contour, inside each utterance only (indices clamped at the
    // utterance's edges): between utterances there is no pitch, so there is no derivative of one.
    let mut dv = vec![0.0; n];
    for u in &utterances {
        dv[u.start..u.end].copy_from_slice(&delta_eq8(&v[u.start..u.end]));
    }
    let pitch_delta_std_hz = fixed
        .and_then(|s| s.pitch_delta_std_hz)
        .or_else(|| pitch_mean_hz.and_then(|_| rms(&active_values(&dv))));

    // Fill between utterances, in the contours' own units as the paper does: N(0, 1) Hz in V, then
    // N(0, 1) dB in I, then ΔV with the spread eq. 8 gives unit white noise, N(0, 1/10) (Hz per
    // frame), drawn independently (a derivative taken over the fill noise would be a fixed linear
    // function of the neighbouring V noise, a temporal structure an HMM spends branches on).
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    for (x, sd) in [(&mut v, 1.0), (&mut i, 1.0), (&mut dv, FILL_DELTA_STD)] {
        for k in (0..n).filter(|&k| !active[k]) {
            let z: f64 = StandardNormal.sample(&mut rng);
            x[k] = sd * z;
        }
    }

    // Scale the whole stream, fill included, so that the fill stays as narrow next to speech as in the
    // paper's units (a diagonal Gaussian HMM is indifferent to the units; the ratio is what matters).
    if params.normalise {
        for (x, s) in [
            (&mut v, pitch_std_hz),
            (&mut i, intensity_std_db),
            (&mut dv, pitch_delta_std_hz),
        ] {
            if let Some(s) = s.filter(|&s| s > 0.0) {
                x.iter_mut().for_each(|e| *e /= s);
            }
        }
    }
    Ok(ProsodyFeatures {
        rate_hz,
        v,
        dv,
        i,
        f0_hz,
        intensity_db,
        active,
        utterances,
        stats: ProsodyStats {
            pitch_mean_hz,
            pitch_std_hz,
            intensity_mean_db,
            intensity_std_db,
            pitch_delta_std_hz,
        },
        params: params.clone(),
    })
}

/// Root mean square (deviation about 0).
fn rms(x: &[f64]) -> Option<f64> {
    (!x.is_empty()).then(|| (x.iter().map(|e| e * e).sum::<f64>() / x.len() as f64).sqrt())
}

fn mean(x: &[f64]) -> Option<f64> {
    (!x.is_empty()).then(|| x.iter().sum::<f64>() / x.len() as f64)
}

/// Population standard deviation (None for fewer than 2 values).
fn std_dev(x: &[f64]) -> Option<f64> {
    if x.len() < 2 {
        return None;
    }
    let m = mean(x)?;
    Some((x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt())
}

/// `f0 − mean` on voiced frames; unvoiced frames linearly interpolated between the nearest voiced ones,
/// held flat before the first and after the last. All-unvoiced gives zeros.
fn bridge_unvoiced(f0_hz: &[f64], mean_hz: f64) -> Vec<f64> {
    let voiced: Vec<usize> = (0..f0_hz.len()).filter(|&k| f0_hz[k] > 0.0).collect();
    let (Some(&first), Some(&last)) = (voiced.first(), voiced.last()) else {
        return vec![0.0; f0_hz.len()];
    };
    let val = |k: usize| f0_hz[k] - mean_hz;
    let mut out = vec![0.0; f0_hz.len()];
    out[..first].iter_mut().for_each(|o| *o = val(first));
    out[last..].iter_mut().for_each(|o| *o = val(last));
    for w in voiced.windows(2) {
        let (a, b) = (w[0], w[1]);
        for (k, o) in out.iter_mut().enumerate().take(b).skip(a) {
            let t = (k - a) as f64 / (b - a) as f64;
            *o = val(a) + t * (val(b) - val(a));
        }
    }
    out
}

/// Percentile (0..1) by nearest rank of a copy of `x`.
fn percentile(x: &[f64], p: f64) -> f64 {
    let mut s = x.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    s[((p * (s.len() - 1) as f64).round() as usize).min(s.len() - 1)]
}

/// Active utterances from the grid intensity and voicing (see the module doc, step 2).
pub fn detect_utterances(
    intensity_db: &[f64],
    voiced: &[bool],
    rate_hz: f64,
    p: &UtteranceParams,
) -> Vec<Utterance> {
    let n = intensity_db.len();
    if n == 0 {
        return Vec::new();
    }
    let loud_level = percentile(intensity_db, 0.95);
    let noise_floor = percentile(intensity_db, 0.10);
    let threshold = (loud_level - p.speech_db_below_peak).max(noise_floor + p.noise_margin_db);
    // Loud runs.
    let mut runs: Vec<Utterance> = Vec::new();
    let mut k = 0;
    while k < n {
        if intensity_db[k] > threshold {
            let start = k;
            while k < n && intensity_db[k] > threshold {
                k += 1;
            }
            runs.push(Utterance { start, end: k });
        } else {
            k += 1;
        }
    }
    // Bridge short pauses.
    let min_pause = (p.min_pause_s * rate_hz).round() as usize;
    let mut joined: Vec<Utterance> = Vec::new();
    for r in runs {
        match joined.last_mut() {
            Some(last) if r.start - last.end < min_pause => last.end = r.end,
            _ => joined.push(r),
        }
    }
    // Drop short or unvoiced ones, widen by the hangover without overlapping neighbours.
    let min_len = (p.min_utterance_s * rate_hz).round() as usize;
    let hang = (p.hangover_s * rate_hz).round() as usize;
    let kept: Vec<Utterance> = joined
        .into_iter()
        .filter(|u| {
            u.end - u.start >= min_len
                && voiced[u.start..u.end].iter().filter(|&&v| v).count() >= p.min_voiced_frames
        })
        .collect();
    let mut out: Vec<Utterance> = Vec::with_capacity(kept.len());
    for u in kept {
        let start = u.start.saturating_sub(hang);
        let end = u.end.saturating_add(hang).min(n);
        match out.last_mut() {
            Some(last) if start <= last.end => last.end = end,
            _ => out.push(Utterance { start, end }),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_refuse_a_misspelt_field_at_any_depth() {
        // The saved form reads back; a misspelt field is named instead of being dropped (and erased
        // on the next save), and a missing one is still an error (a damaged model is refused).
        let good = serde_json::to_value(ProsodyParams::default()).unwrap();
        let back: ProsodyParams = serde_json::from_value(good.clone()).unwrap();
        assert_eq!(back, ProsodyParams::default());
        for (outer, inner) in [
            (None, "fixed_stat"),
            (Some("pitch"), "pitch_flor_hz"),
            (Some("intensity"), "minimum_pitch"),
            (Some("utterance"), "min_pause"),
        ] {
            let mut v = good.clone();
            let obj = match outer {
                None => v.as_object_mut().unwrap(),
                Some(k) => v[k].as_object_mut().unwrap(),
            };
            obj.insert(inner.into(), serde_json::json!(1.0));
            let e = serde_json::from_value::<ProsodyParams>(v)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("unknown field") && e.contains(inner),
                "{inner}: {e}"
            );
        }
        let mut v = good;
        v["pitch"].as_object_mut().unwrap().remove("pitch_floor_hz");
        let e = serde_json::from_value::<ProsodyParams>(v)
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing field"), "{e}");
    }

    #[test]
    fn eq8_on_a_ramp_is_its_slope() {
        let v: Vec<f64> = (0..20).map(|k| 3.0 + 0.25 * k as f64).collect();
        let d = delta_eq8(&v);
        for &x in &d[2..18] {
            assert!((x - 0.25).abs() < 1e-12);
        }
        // At the ends the clamped indices see a flat continuation: k = 0 gives (1·0.25 + 2·0.5) / 10.
        assert!((d[0] - 0.125).abs() < 1e-12);
        // A parabola v = k² has ΔV_k = 2k exactly in the interior (the regression is a central slope).
        let p: Vec<f64> = (0..10).map(|k| (k * k) as f64).collect();
        assert!((delta_eq8(&p)[5] - 10.0).abs() < 1e-12);
    }

    #[test]
    fn bridging_interpolates_and_holds() {
        let f0 = [0.0, 110.0, 0.0, 0.0, 140.0, 0.0];
        let b = bridge_unvoiced(&f0, 100.0);
        assert_eq!(b, vec![10.0, 10.0, 20.0, 30.0, 40.0, 40.0]);
        assert_eq!(bridge_unvoiced(&[0.0; 3], 100.0), vec![0.0; 3]);
    }

    #[test]
    fn utterances_bridge_pauses_and_drop_blips() {
        let rate = 100.0;
        let mut db = vec![20.0; 300];
        let mut voiced = vec![false; 300];
        // Speech 0.5–1.0 s and 1.1–1.6 s (0.1 s pause, bridged), 2.0–2.3 s (0.4 s pause, separate),
        // a 50 ms click at 2.5 s (dropped).
        for k in (50..100).chain(110..160).chain(200..230) {
            db[k] = 70.0;
            voiced[k] = true;
        }
        for d in &mut db[250..255] {
            *d = 80.0;
        }
        let u = detect_utterances(&db, &voiced, rate, &UtteranceParams::default());
        assert_eq!(
            u,
            vec![
                Utterance {
                    start: 47,
                    end: 163
                },
                Utterance {
                    start: 197,
                    end: 233
                }
            ]
        );
    }
}
