//! Pitch (F0) by Boersma's autocorrelation method, as Praat's "To Pitch (ac)" — the paper's ref. 26,
//! used in §2.2 for the pitch contour V at 100 Hz.
//!
//! Per frame (Boersma 1993):
//! 1. take `periods_per_window` (3, or 6 with `very_accurate`) periods of the pitch floor around the frame
//!    centre, subtract the local mean (one floor period to each side), multiply by a Hanning window
//!    (Gaussian when `very_accurate`);
//! 2. autocorrelate by FFT (zero-padded so that the lags used are free of wrap-around), normalise by the
//!    zero-lag value and **divide by the window's own normalised autocorrelation** (eq. 9 of the 1993
//!    paper), which undoes the taper's bias towards short lags;
//! 3. every local maximum above `voicing_threshold / 2` is a candidate: parabolic interpolation gives a
//!    first lag, windowed-sinc interpolation (depth 30) its strength; the best `max_candidates - 1` survive
//!    (weakest judged by `strength - octave_cost * log2(floor / f)`); each survivor's peak is then refined
//!    by maximising the sinc interpolant (depth 70, or 700 for lags below 3.3 samples). Strengths above 1
//!    (short-window artefacts) are reflected to `1 / r`;
//! 4. an unvoiced candidate is always present, with strength
//!    `voicing_threshold + max(0, 2 - (local peak / global peak) / (silence_threshold / (1 + voicing_threshold)))`.
//!
//! The path finder is a Viterbi search over the candidates of all frames maximising
//! `Σ strength' − Σ transition costs`, where a voiced candidate's strength' is
//! `strength − octave_cost · log2(ceiling / f)`, a voiced-to-voiced step costs
//! `octave_jump_cost · |log2(f1 / f2)|` and a voicing change costs `voiced_unvoiced_cost`; both
//! transition costs are scaled by `0.01 s / time_step`. Candidates at or above the ceiling count as unvoiced.
//!
//! Frames are placed as in Praat: as many windows as fit, symmetric in the sound
//! ([`super::short_term_frames`], with Praat's floating-point steps, so that each frame also takes the
//! same samples). One [`PitchAnalyzer`] plans its FFT once and reuses all buffers across frames.
//!
//! Validation (`tests/pitch_keele.rs`): on the six Keele recordings and the two `praat_reference`
//! recordings every frame's voicing decision equals Praat 6.1.38's and F0 agrees to a median of
//! ~5·10⁻⁹ (relative), so GPE/VDE against the laryngograph equal Praat's (1.82 %, 6.03 %).

use std::sync::Arc;

use realfft::num_complex::Complex;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};

use crate::audio::Audio;
use crate::progress::{Cancelled, Control};

/// Every parameter of Praat's "To Pitch (ac)", with Praat's names and defaults.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PitchParams {
    /// Time between frame centres (s); 0 means Praat's automatic `periods_per_window / floor / 4`.
    pub time_step_s: f64,
    /// Lowest F0 looked for (Hz); sets the window length (3 periods, 6 when `very_accurate`).
    pub pitch_floor_hz: f64,
    /// Candidates per frame including the unvoiced one (raised to `ceiling / floor` when lower, as Praat).
    pub max_candidates: usize,
    /// Gaussian window of 6 periods instead of a Hanning window of 3.
    pub very_accurate: bool,
    /// Frames whose local peak is below this fraction of the global peak lean towards unvoiced.
    pub silence_threshold: f64,
    /// Strength (normalised autocorrelation) a voiced candidate must beat.
    pub voicing_threshold: f64,
    /// Favours higher-frequency candidates, per octave.
    pub octave_cost: f64,
    /// Cost of an octave jump between voiced frames (per 10 ms).
    pub octave_jump_cost: f64,
    /// Cost of a voiced/unvoiced transition (per 10 ms).
    pub voiced_unvoiced_cost: f64,
    /// Highest F0 (Hz); candidates at or above it are unvoiced.
    pub pitch_ceiling_hz: f64,
}

impl Default for PitchParams {
    fn default() -> Self {
        Self {
            time_step_s: 0.01,
            pitch_floor_hz: 75.0,
            max_candidates: 15,
            very_accurate: false,
            silence_threshold: 0.03,
            voicing_threshold: 0.45,
            octave_cost: 0.01,
            octave_jump_cost: 0.35,
            voiced_unvoiced_cost: 0.14,
            pitch_ceiling_hz: 600.0,
        }
    }
}

impl PitchParams {
    /// Defaults with the given floor and ceiling.
    pub fn with_range(pitch_floor_hz: f64, pitch_ceiling_hz: f64) -> Self {
        Self {
            pitch_floor_hz,
            pitch_ceiling_hz,
            ..Self::default()
        }
    }

    pub fn validate(&self) -> Result<(), PitchError> {
        if !floor_is_valid(self.pitch_floor_hz) {
            return Err(PitchError::InvalidFloor(self.pitch_floor_hz));
        }
        if !(self.pitch_ceiling_hz.is_finite()
            && self.pitch_ceiling_hz > self.pitch_floor_hz
            && self.pitch_ceiling_hz <= MAX_CEILING_OVER_FLOOR * self.pitch_floor_hz)
        {
            return Err(PitchError::InvalidCeiling {
                floor_hz: self.pitch_floor_hz,
                ceiling_hz: self.pitch_ceiling_hz,
            });
        }
        if !time_step_is_valid(self.time_step_s) {
            return Err(PitchError::InvalidTimeStep(self.time_step_s));
        }
        if !(2..=MAX_CANDIDATES).contains(&self.max_candidates) {
            return Err(PitchError::InvalidMaxCandidates(self.max_candidates));
        }
        for (name, value) in [
            ("silence_threshold", self.silence_threshold),
            ("voicing_threshold", self.voicing_threshold),
            ("octave_cost", self.octave_cost),
            ("octave_jump_cost", self.octave_jump_cost),
            ("voiced_unvoiced_cost", self.voiced_unvoiced_cost),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(PitchError::InvalidParameter { name, value });
            }
        }
        Ok(())
    }

    fn periods_per_window(&self) -> f64 {
        if self.very_accurate { 6.0 } else { 3.0 }
    }

    /// The time step actually used (resolves 0 = automatic: Praat's `3 / floor / 4`, also when
    /// `very_accurate` doubles the window).
    pub fn effective_time_step_s(&self) -> f64 {
        if self.time_step_s > 0.0 {
            self.time_step_s
        } else {
            3.0 / self.pitch_floor_hz / 4.0
        }
    }
}

/// Lowest pitch floor accepted (Hz): the analysis window is 3 (or 6) periods of the floor, so a
/// lower floor asks for windows of many seconds (and allocations to match).
pub const MIN_FLOOR_HZ: f64 = 1.0;
/// Largest ceiling / floor ratio accepted: the candidate count per frame grows with it (Praat raises
/// `max_candidates` to ceiling / floor), 1000 is far above any voice (600 / 75 = 8 by default).
pub const MAX_CEILING_OVER_FLOOR: f64 = 1000.0;
/// Most candidates per frame accepted (Praat's default is 15; memory and time grow with it).
pub const MAX_CANDIDATES: usize = 1000;
/// Shortest explicit time step accepted (s); 0 still means automatic.
pub const MIN_TIME_STEP_S: f64 = 1e-4;

/// A pitch floor (or intensity's minimum pitch) within [`MIN_FLOOR_HZ`], finite.
pub(crate) fn floor_is_valid(hz: f64) -> bool {
    hz.is_finite() && hz >= MIN_FLOOR_HZ
}

/// A time step of 0 (automatic) or at least [`MIN_TIME_STEP_S`], finite.
pub(crate) fn time_step_is_valid(s: f64) -> bool {
    s.is_finite() && (s == 0.0 || s >= MIN_TIME_STEP_S)
}

#[derive(Debug, thiserror::Error)]
pub enum PitchError {
    #[error("pitch floor must be at least {MIN_FLOOR_HZ} Hz, got {0}")]
    InvalidFloor(f64),
    #[error(
        "pitch ceiling ({ceiling_hz} Hz) must be above the pitch floor ({floor_hz} Hz) and at most \
         {MAX_CEILING_OVER_FLOOR} times it"
    )]
    InvalidCeiling { floor_hz: f64, ceiling_hz: f64 },
    #[error("time step must be 0 (automatic) or at least {MIN_TIME_STEP_S} s, got {0} s")]
    InvalidTimeStep(f64),
    #[error(
        "max_candidates must be at least 2 (the unvoiced one and one voiced) and at most \
         {MAX_CANDIDATES}, got {0}"
    )]
    InvalidMaxCandidates(usize),
    #[error("{name} must be a finite non-negative number, got {value}")]
    InvalidParameter { name: &'static str, value: f64 },
    #[error(
        "sample rate {sample_rate_hz} Hz is too low for a {floor_hz} Hz pitch floor (analysis window under 6 samples)"
    )]
    WindowTooShort { sample_rate_hz: u32, floor_hz: f64 },
    #[error(
        "the sound lasts {duration_s:.4} s, shorter than one pitch analysis window ({window_s:.4} s for a {floor_hz} Hz floor); use a longer recording or raise the pitch floor"
    )]
    TooShort {
        duration_s: f64,
        window_s: f64,
        floor_hz: f64,
    },
    #[error(transparent)]
    Cancelled(#[from] Cancelled),
}

/// One frame's candidate: `frequency_hz == 0` is the unvoiced candidate.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PitchCandidate {
    pub frequency_hz: f64,
    pub strength: f64,
}

/// A pitch contour: frame `i` is centred at `first_time_s + i * time_step_s`; `f0_hz[i] == 0` is unvoiced.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PitchTrack {
    pub first_time_s: f64,
    pub time_step_s: f64,
    pub f0_hz: Vec<f64>,
    /// Strength (normalised autocorrelation) of the chosen candidate; for unvoiced frames, that of the
    /// unvoiced candidate.
    pub strength: Vec<f64>,
    pub params: PitchParams,
}

impl PitchTrack {
    pub fn len(&self) -> usize {
        self.f0_hz.len()
    }
    pub fn is_empty(&self) -> bool {
        self.f0_hz.is_empty()
    }
    pub fn time_s(&self, i: usize) -> f64 {
        self.first_time_s + i as f64 * self.time_step_s
    }
    pub fn times_s(&self) -> Vec<f64> {
        (0..self.len()).map(|i| self.time_s(i)).collect()
    }
    pub fn voiced_fraction(&self) -> f64 {
        if self.is_empty() {
            0.0
        } else {
            self.f0_hz.iter().filter(|&&f| f > 0.0).count() as f64 / self.len() as f64
        }
    }
    /// Minimum and maximum voiced F0, `None` when nothing is voiced.
    pub fn f0_range_hz(&self) -> Option<(f64, f64)> {
        voiced_range_hz(&self.f0_hz)
    }
}

/// Minimum and maximum of the voiced (positive) values of an F0 contour, `None` when none is voiced.
pub fn voiced_range_hz(f0_hz: &[f64]) -> Option<(f64, f64)> {
    let voiced = f0_hz.iter().copied().filter(|&f| f > 0.0);
    voiced.fold(None, |acc, f| match acc {
        None => Some((f, f)),
        Some((lo, hi)) => Some((lo.min(f), hi.max(f))),
    })
}

/// Pitch of a whole sound with the given parameters (plans once; for many sounds at one rate, keep a
/// [`PitchAnalyzer`]).
pub fn to_pitch_ac(
    audio: &Audio,
    params: &PitchParams,
    ctl: &Control,
) -> Result<PitchTrack, PitchError> {
    PitchAnalyzer::new(params, audio.sample_rate_hz)?.analyze(&audio.samples, ctl)
}

/// Everything that depends only on the parameters and the sample rate: window, its autocorrelation, FFT
/// plans and scratch buffers.
pub struct PitchAnalyzer {
    params: PitchParams,
    sample_rate_hz: u32,
    time_step_s: f64,
    /// Effective ceiling: the requested one clipped to the Nyquist frequency.
    ceiling_hz: f64,
    max_candidates: usize,
    window_s: f64,
    nsamp_window: usize,
    half_window: usize,
    nsamp_period: usize,
    half_period: usize,
    maximum_lag: usize,
    brent_ixmax: usize,
    brent_depth: usize,
    window: Vec<f64>,
    window_r: Vec<f64>,
    /// `1 / window_r`, for the per-frame normalisation.
    inv_window_r: Vec<f64>,
    fft: Arc<dyn RealToComplex<f64>>,
    ifft: Arc<dyn ComplexToReal<f64>>,
    frame: Vec<f64>,
    spectrum: Vec<Complex<f64>>,
    scratch_fwd: Vec<Complex<f64>>,
    scratch_inv: Vec<Complex<f64>>,
    ac: Vec<f64>,
    /// Symmetric normalised autocorrelation, `r[brent_ixmax + lag]` for `lag` in `-brent_ixmax..=brent_ixmax`.
    r: Vec<f64>,
}

/// Sinc interpolation depth used to estimate a candidate's strength before refinement (Praat's 30).
const STRENGTH_SINC_DEPTH: usize = 30;
/// Absolute part of the peak refinement's tolerance (lags); with the relative part `√ε·|x|` this is
/// Praat's stopping rule (x being the position in the symmetric lag array, about 10⁻⁵ lags).
const REFINE_TOL_LAGS: f64 = 1e-10;

impl PitchAnalyzer {
    pub fn new(params: &PitchParams, sample_rate_hz: u32) -> Result<Self, PitchError> {
        params.validate()?;
        let fs = sample_rate_hz as f64;
        let floor = params.pitch_floor_hz;
        let ppw = params.periods_per_window();
        let (brent_depth, interpolation_depth) = if params.very_accurate {
            (700, 0.25)
        } else {
            (70, 0.5)
        };
        let max_candidates = params
            .max_candidates
            .max((params.pitch_ceiling_hz / floor).floor() as usize);
        let ceiling_hz = params.pitch_ceiling_hz.min(0.5 * fs);
        let nsamp_period = (fs / floor).floor() as usize;
        let half_period = nsamp_period / 2 + 1;
        let window_s = ppw / floor;
        let nsamp_window_raw = (window_s * fs).floor() as usize;
        let half_window = (nsamp_window_raw / 2).saturating_sub(1);
        if half_window < 2 {
            return Err(PitchError::WindowTooShort {
                sample_rate_hz,
                floor_hz: floor,
            });
        }
        let nsamp_window = 2 * half_window;
        let maximum_lag = ((nsamp_window as f64 / ppw).floor() as usize + 2).min(nsamp_window);
        let mut nfft = 1usize;
        while (nfft as f64) < nsamp_window as f64 * (1.0 + interpolation_depth) {
            nfft *= 2;
        }
        let brent_ixmax = (nsamp_window as f64 * interpolation_depth).floor() as usize;

        let n = nsamp_window;
        let window: Vec<f64> = if params.very_accurate {
            let imid = 0.5 * (n as f64 + 1.0);
            let edge = (-12.0f64).exp();
            (1..=n)
                .map(|i| {
                    let d = i as f64 - imid;
                    ((-48.0 * d * d / ((n + 1) as f64).powi(2)).exp() - edge) / (1.0 - edge)
                })
                .collect()
        } else {
            (1..=n)
                .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / (n + 1) as f64).cos())
                .collect()
        };

        let mut planner = RealFftPlanner::<f64>::new();
        let fft = planner.plan_fft_forward(nfft);
        let ifft = planner.plan_fft_inverse(nfft);
        let mut a = Self {
            params: params.clone(),
            sample_rate_hz,
            time_step_s: params.effective_time_step_s(),
            ceiling_hz,
            max_candidates,
            window_s,
            nsamp_window,
            half_window,
            nsamp_period,
            half_period,
            maximum_lag,
            brent_ixmax,
            brent_depth,
            window_r: Vec::new(),
            inv_window_r: Vec::new(),
            frame: fft.make_input_vec(),
            spectrum: fft.make_output_vec(),
            scratch_fwd: fft.make_scratch_vec(),
            scratch_inv: ifft.make_scratch_vec(),
            ac: ifft.make_output_vec(),
            r: vec![0.0; 2 * brent_ixmax + 1],
            window,
            fft,
            ifft,
        };
        // The window's own autocorrelation, normalised to 1 at lag 0.
        a.frame[..n].copy_from_slice(&a.window);
        a.frame[n..].fill(0.0);
        a.autocorrelate();
        let ac0 = a.ac[0];
        a.window_r = a.ac[..=n.min(nfft - 1)].iter().map(|v| v / ac0).collect();
        a.inv_window_r = a.window_r.iter().map(|v| 1.0 / v).collect();
        Ok(a)
    }

    pub fn params(&self) -> &PitchParams {
        &self.params
    }

    /// Analysis window length in seconds (3 or 6 floor periods).
    pub fn window_s(&self) -> f64 {
        self.window_s
    }

    /// `self.frame` (zero-padded) → power spectrum → `self.ac` (unnormalised autocorrelation).
    fn autocorrelate(&mut self) {
        // Buffer lengths are fixed by the plans, so these calls cannot fail.
        let _ = self.fft.process_with_scratch(
            &mut self.frame,
            &mut self.spectrum,
            &mut self.scratch_fwd,
        );
        for c in self.spectrum.iter_mut() {
            *c = Complex::new(c.norm_sqr(), 0.0);
        }
        let _ =
            self.ifft
                .process_with_scratch(&mut self.spectrum, &mut self.ac, &mut self.scratch_inv);
    }

    /// Pitch contour of `samples` (at the analyzer's sample rate).
    pub fn analyze(&mut self, samples: &[f32], ctl: &Control) -> Result<PitchTrack, PitchError> {
        let fs = self.sample_rate_hz as f64;
        let (n_frames, first_time_s) =
            super::short_term_frames(samples.len(), fs, self.window_s, self.time_step_s).ok_or(
                PitchError::TooShort {
                    duration_s: samples.len() as f64 / fs,
                    window_s: self.window_s,
                    floor_hz: self.params.pitch_floor_hz,
                },
            )?;
        let x: Vec<f64> = samples.iter().map(|&s| s as f64).collect();
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        let global_peak = x.iter().fold(0.0f64, |m, &v| m.max((v - mean).abs()));

        let mut frames: Vec<Vec<PitchCandidate>> = Vec::with_capacity(n_frames);
        let mut intensities = Vec::with_capacity(n_frames);
        let mut imax = Vec::with_capacity(self.max_candidates);
        for i in 0..n_frames {
            if i % 500 == 0 {
                ctl.check()?;
                ctl.report("pitch", i as u64, n_frames as u64);
            }
            let t = first_time_s + i as f64 * self.time_step_s;
            let mut cands = Vec::with_capacity(4);
            let intensity = if global_peak > 0.0 {
                self.frame_candidates(&x, t, global_peak, &mut cands, &mut imax)
            } else {
                cands.push(PitchCandidate {
                    frequency_hz: 0.0,
                    strength: 0.0,
                });
                0.0
            };
            frames.push(cands);
            intensities.push(intensity);
        }
        ctl.report("pitch", n_frames as u64, n_frames as u64);
        let path = self.path_finder(&frames, &intensities);
        let mut f0_hz = Vec::with_capacity(n_frames);
        let mut strength = Vec::with_capacity(n_frames);
        for (cands, &k) in frames.iter().zip(&path) {
            let c = cands[k];
            let voiced = c.frequency_hz > 0.0 && c.frequency_hz < self.ceiling_hz;
            f0_hz.push(if voiced { c.frequency_hz } else { 0.0 });
            strength.push(c.strength);
        }
        Ok(PitchTrack {
            first_time_s,
            time_step_s: self.time_step_s,
            f0_hz,
            strength,
            params: self.params.clone(),
        })
    }

    /// Candidates of the frame centred at `t` (seconds); returns the frame's relative intensity
    /// (local peak / global peak, at most 1). `cands[0]` is the unvoiced candidate.
    fn frame_candidates(
        &mut self,
        x: &[f64],
        t: f64,
        global_peak: f64,
        cands: &mut Vec<PitchCandidate>,
        imax: &mut Vec<usize>,
    ) -> f64 {
        let fs = self.sample_rate_hz as f64;
        let nx = x.len() as isize;
        // 0-based index of the sample at or left of t (sample i is centred at (i + 0.5) / fs).
        let left = super::low_sample_index(t, fs);
        let right = left + 1;
        let sample = |i: isize| -> f64 { if i < 0 || i >= nx { 0.0 } else { x[i as usize] } };
        // Local mean over one longest period to each side.
        let np = self.nsamp_period as isize;
        let mut local_mean = 0.0;
        for i in (right - np)..=(left + np) {
            local_mean += sample(i);
        }
        local_mean /= (2 * np) as f64;
        // Windowed frame without the local mean.
        let start = right - self.half_window as isize;
        let n = self.nsamp_window;
        for j in 0..n {
            self.frame[j] = (sample(start + j as isize) - local_mean) * self.window[j];
        }
        self.frame[n..].fill(0.0);
        // Local peak within half a longest period of the centre.
        let lo = (self.half_window + 1)
            .saturating_sub(self.half_period)
            .max(1)
            - 1;
        let hi = (self.half_window + self.half_period).min(n);
        let local_peak = self.frame[lo..hi]
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let intensity = if local_peak > global_peak {
            1.0
        } else {
            local_peak / global_peak
        };

        cands.clear();
        cands.push(PitchCandidate {
            frequency_hz: 0.0,
            strength: 0.0,
        });
        imax.clear();
        imax.push(0);
        if local_peak == 0.0 {
            return intensity;
        }

        self.autocorrelate();
        let m = self.brent_ixmax;
        let ac0 = self.ac[0];
        self.r[m] = 1.0;
        let inv_ac0 = 1.0 / ac0;
        for i in 1..=m {
            let v = self.ac[i] * inv_ac0 * self.inv_window_r[i];
            self.r[m + i] = v;
            self.r[m - i] = v;
        }
        let floor = self.params.pitch_floor_hz;
        let octave_cost = self.params.octave_cost;
        let half_voicing = 0.5 * self.params.voicing_threshold;
        let lag_end = self.maximum_lag.min(m);
        for i in 2..lag_end {
            let (rm, r0, rp) = (self.r[m + i - 1], self.r[m + i], self.r[m + i + 1]);
            if !(r0 > half_voicing && r0 > rm && r0 >= rp) {
                continue;
            }
            let dr = 0.5 * (rp - rm);
            let d2r = 2.0 * r0 - rm - rp;
            let lag = i as f64 + dr / d2r;
            let frequency_hz = fs / lag;
            let mut strength = sinc_interpolate(&self.r, m as f64 + lag, STRENGTH_SINC_DEPTH);
            if strength > 1.0 {
                strength = 1.0 / strength;
            }
            let place = if cands.len() < self.max_candidates {
                cands.push(PitchCandidate {
                    frequency_hz,
                    strength,
                });
                imax.push(i);
                continue;
            } else {
                let mut weakest = 2.0;
                let mut place = 0;
                for (k, c) in cands.iter().enumerate().skip(1) {
                    let local = c.strength - octave_cost * (floor / c.frequency_hz).log2();
                    if local < weakest {
                        weakest = local;
                        place = k;
                    }
                }
                if strength - octave_cost * (floor / frequency_hz).log2() <= weakest {
                    0
                } else {
                    place
                }
            };
            if place > 0 {
                cands[place] = PitchCandidate {
                    frequency_hz,
                    strength,
                };
                imax[place] = i;
            }
        }
        // Refine every voiced candidate by maximising the sinc interpolant of r.
        for k in 1..cands.len() {
            let depth = if cands[k].frequency_hz > 0.3 * fs {
                700
            } else {
                self.brent_depth
            };
            let centre = (m + imax[k]) as f64;
            let start = m as f64 + fs / cands[k].frequency_hz;
            let (xmid, ymid) = refine_maximum(&self.r, centre, start, depth);
            let lag = xmid - m as f64;
            cands[k].frequency_hz = fs / lag;
            cands[k].strength = if ymid > 1.0 { 1.0 / ymid } else { ymid };
        }
        intensity
    }

    /// Viterbi path through the candidates; returns the chosen candidate index per frame.
    fn path_finder(&self, frames: &[Vec<PitchCandidate>], intensities: &[f64]) -> Vec<usize> {
        let p = &self.params;
        let correction = 0.01 / self.time_step_s;
        let jump_cost = p.octave_jump_cost * correction;
        let vu_cost = p.voiced_unvoiced_cost * correction;
        let ceiling = self.ceiling_hz;
        let voiced = |f: f64| f > 0.0 && f < ceiling;
        let n = frames.len();
        if n == 0 {
            return Vec::new();
        }
        // Local scores and log2 frequencies (NaN for unvoiced candidates).
        let local: Vec<Vec<f64>> = frames
            .iter()
            .zip(intensities)
            .map(|(cands, &intensity)| {
                let unvoiced = if p.silence_threshold <= 0.0 {
                    0.0
                } else {
                    2.0 - intensity / (p.silence_threshold / (1.0 + p.voicing_threshold))
                };
                let unvoiced = p.voicing_threshold + unvoiced.max(0.0);
                cands
                    .iter()
                    .map(|c| {
                        if voiced(c.frequency_hz) {
                            c.strength - p.octave_cost * (ceiling / c.frequency_hz).log2()
                        } else {
                            unvoiced
                        }
                    })
                    .collect()
            })
            .collect();
        let logf: Vec<Vec<Option<f64>>> = frames
            .iter()
            .map(|cands| {
                cands
                    .iter()
                    .map(|c| voiced(c.frequency_hz).then(|| c.frequency_hz.log2()))
                    .collect()
            })
            .collect();
        let mut delta = local[0].clone();
        let mut psi: Vec<Vec<usize>> = Vec::with_capacity(n);
        psi.push(vec![0; frames[0].len()]);
        for i in 1..n {
            let mut next = Vec::with_capacity(frames[i].len());
            let mut back = Vec::with_capacity(frames[i].len());
            for (c2, &l2) in logf[i].iter().zip(&local[i]) {
                let mut best = f64::NEG_INFINITY;
                let mut place = 0;
                for (c1, (&l1, &d1)) in logf[i - 1].iter().zip(&delta).enumerate() {
                    let cost = match (l1, *c2) {
                        (None, None) => 0.0,
                        (Some(a), Some(b)) => jump_cost * (a - b).abs(),
                        _ => vu_cost,
                    };
                    let v = d1 - cost;
                    if v > best {
                        best = v;
                        place = c1;
                    }
                }
                next.push(best + l2);
                back.push(place);
            }
            delta = next;
            psi.push(back);
        }
        let mut place = 0;
        for (k, &d) in delta.iter().enumerate() {
            if d > delta[place] {
                place = k;
            }
        }
        let mut path = vec![0; n];
        for i in (0..n).rev() {
            path[i] = place;
            place = psi[i][place];
        }
        path
    }
}

/// Windowed-sinc interpolation of `y` at the (0-based, fractional) position `x`, using up to `depth`
/// samples on each side with a raised-cosine taper (Praat's `NUM_interpolate_sinc`); constant
/// extrapolation outside, nearest/linear/cubic when fewer than 3 samples are available on a side.
pub fn sinc_interpolate(y: &[f64], x: f64, depth: usize) -> f64 {
    let n = y.len();
    if n == 0 {
        return f64::NAN;
    }
    if x <= 0.0 {
        return y[0];
    }
    if x >= (n - 1) as f64 {
        return y[n - 1];
    }
    let midleft = x.floor() as usize;
    let midright = midleft + 1;
    if x == midleft as f64 {
        return y[midleft];
    }
    let depth = depth.min(midleft + 1).min(n - midright);
    match depth {
        0 => return y[(x + 0.5).floor() as usize],
        1 => return y[midleft] + (x - midleft as f64) * (y[midright] - y[midleft]),
        2 => {
            let (yl, yr) = (y[midleft], y[midright]);
            let dyl = 0.5 * (yr - y[midleft - 1]);
            let dyr = 0.5 * (y[midright + 1] - yl);
            let fil = x - midleft as f64;
            let fir = midright as f64 - x;
            return yl * fir + yr * fil
                - fil * fir * (0.5 * (dyr - dyl) + (fil - 0.5) * (dyl + dyr - 2.0 * (yr - yl)));
        }
        _ => {}
    }
    use std::f64::consts::PI;
    let left = midright - depth;
    let right = midleft + depth;
    // Left side: distances x - ix for ix = midleft down to left; right side: ix - x for ix = midright up
    // to right. Each tap is sinc(d) · ½(1 + cos(π d / span)).
    let left_sum = sinc_side(
        &y[left..=midleft],
        true,
        PI * (x - midleft as f64),
        x - left as f64 + 1.0,
    );
    let right_sum = sinc_side(
        &y[midright..=right],
        false,
        PI * (midright as f64 - x),
        right as f64 - x + 1.0,
    );
    left_sum + right_sum
}

/// One side of [`sinc_interpolate`] over `values` (nearest tap first): `a` is π times the distance of
/// the first tap, `span` the taper's half-length in samples. The taper cosines `cos((a + kπ) / span)`
/// follow the Chebyshev recurrence `c_{k+2} = 2 cos(2π/span) c_k − c_{k−2}` (one fused multiply-add per
/// tap), in two interleaved chains for even and odd taps.
fn sinc_side(values: &[f64], reversed: bool, a: f64, span: f64) -> f64 {
    if reversed {
        sinc_side_dir::<true>(values, a, span)
    } else {
        sinc_side_dir::<false>(values, a, span)
    }
}

fn sinc_side_dir<const REVERSED: bool>(values: &[f64], a: f64, span: f64) -> f64 {
    use std::f64::consts::PI;
    let n = values.len();
    let tap = |k: usize| {
        if REVERSED {
            values[n - 1 - k]
        } else {
            values[k]
        }
    };
    let half_sin = 0.5 * a.sin();
    let step = PI / span;
    let theta = a / span;
    let two_cos_2step = 2.0 * (2.0 * step).cos();
    // Even chain: cos θ_k with its predecessor cos θ_{k−2}; odd chain likewise from θ_1.
    let (mut c0, mut p0) = (theta.cos(), (theta - 2.0 * step).cos());
    let (mut c1, mut p1) = ((theta + step).cos(), (theta - step).cos());
    let (mut acc0, mut acc1) = (0.0, 0.0);
    let mut k = 0;
    while k + 1 < n {
        let d0 = a + k as f64 * PI;
        // sin(d0 + π) = −sin(d0): even taps add, odd taps subtract.
        acc0 += tap(k) * (half_sin / d0 * (1.0 + c0));
        acc1 -= tap(k + 1) * (half_sin / (d0 + PI) * (1.0 + c1));
        let (n0, n1) = (two_cos_2step * c0 - p0, two_cos_2step * c1 - p1);
        (p0, p1, c0, c1) = (c0, c1, n0, n1);
        k += 2;
    }
    if k < n {
        acc0 += tap(k) * (half_sin / (a + k as f64 * PI) * (1.0 + c0));
    }
    acc0 + acc1
}

/// Maximises the sinc interpolant of `y` on `[centre - 1, centre + 1]` by Brent's method, starting from
/// `start` (clamped into the bracket). Returns `(position, value)`.
fn refine_maximum(y: &[f64], centre: f64, start: f64, depth: usize) -> (f64, f64) {
    let n = y.len();
    if centre <= 0.0 || centre >= (n - 1) as f64 {
        let i = centre.clamp(0.0, (n - 1) as f64) as usize;
        return (i as f64, y[i]);
    }
    let f = |x: f64| -sinc_interpolate(y, x, depth);
    let (x, fx) = brent_minimize(f, centre - 1.0, centre + 1.0, start, REFINE_TOL_LAGS);
    (x, -fx)
}

/// Brent's (1973) derivative-free minimiser on `[a, b]` (golden section with parabolic steps), started
/// at `x0`.
fn brent_minimize(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64, x0: f64, tol: f64) -> (f64, f64) {
    const GOLDEN: f64 = 0.381_966_011_250_105_1;
    // Relative part of the tolerance, √ε as in Brent's and Praat's code.
    let eps = f64::EPSILON.sqrt();
    let mut x = if x0 > a && x0 < b {
        x0
    } else {
        a + GOLDEN * (b - a)
    };
    let (mut w, mut v) = (x, x);
    let mut fx = f(x);
    let (mut fw, mut fv) = (fx, fx);
    let mut d: f64 = 0.0;
    let mut e: f64 = 0.0;
    for _ in 0..100 {
        let m = 0.5 * (a + b);
        let tol1 = eps * x.abs() + tol / 3.0;
        let tol2 = 2.0 * tol1;
        if (x - m).abs() <= tol2 - 0.5 * (b - a) {
            break;
        }
        let mut golden = true;
        if e.abs() > tol1 {
            let r = (x - w) * (fx - fv);
            let mut q = (x - v) * (fx - fw);
            let mut p = (x - v) * q - (x - w) * r;
            q = 2.0 * (q - r);
            if q > 0.0 {
                p = -p;
            } else {
                q = -q;
            }
            let e_old = e;
            if p.abs() < (0.5 * q * e_old).abs() && p > q * (a - x) && p < q * (b - x) {
                e = d;
                d = p / q;
                let u = x + d;
                if u - a < tol2 || b - u < tol2 {
                    d = if x < m { tol1 } else { -tol1 };
                }
                golden = false;
            }
        }
        if golden {
            e = if x < m { b - x } else { a - x };
            d = GOLDEN * e;
        }
        let u = if d.abs() >= tol1 {
            x + d
        } else if d > 0.0 {
            x + tol1
        } else {
            x - tol1
        };
        let fu = f(u);
        if fu <= fx {
            if u < x {
                b = x;
            } else {
                a = x;
            }
            v = w;
            fv = fw;
            w = x;
            fw = fx;
            x = u;
            fx = fu;
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if fu <= fw || w == x {
                v = w;
                fv = fw;
                w = u;
                fw = fu;
            } else if fu <= fv || v == x || v == w {
                v = u;
                fv = fu;
            }
        }
    }
    (x, fx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_that_would_size_the_analysis_without_bound_are_refused() {
        let ok = PitchParams::default();
        assert!(ok.validate().is_ok());
        let bad = [
            PitchParams {
                pitch_floor_hz: 1e-9,
                ..ok.clone()
            },
            PitchParams {
                pitch_ceiling_hz: 1e20,
                ..ok.clone()
            },
            PitchParams {
                time_step_s: 1e-12,
                ..ok.clone()
            },
        ];
        let words = ["pitch floor", "pitch ceiling", "time step"];
        for (p, w) in bad.iter().zip(words) {
            let e = p.validate().unwrap_err().to_string();
            assert!(e.contains(w), "{e}");
        }
        // The limits themselves are accepted.
        let edge = PitchParams {
            pitch_floor_hz: MIN_FLOOR_HZ,
            pitch_ceiling_hz: MAX_CEILING_OVER_FLOOR * MIN_FLOOR_HZ,
            time_step_s: MIN_TIME_STEP_S,
            ..ok
        };
        assert!(edge.validate().is_ok());
    }

    #[test]
    fn sinc_interpolation_reproduces_band_limited_signal() {
        // A slow cosine sampled densely: the windowed sinc must interpolate it to ~1e-4.
        let y: Vec<f64> = (0..400).map(|i| (i as f64 * 0.05).cos()).collect();
        for &x in &[100.25, 200.5, 250.75, 199.1] {
            let v = sinc_interpolate(&y, x, 70);
            assert!((v - (x * 0.05).cos()).abs() < 1e-3, "{x}: {v}");
        }
        // Depth 700 (long Chebyshev chains) on a longer signal.
        let z: Vec<f64> = (0..2000).map(|i| (i as f64 * 0.05).cos()).collect();
        for &x in &[1000.25, 999.9] {
            let v = sinc_interpolate(&z, x, 700);
            assert!((v - (x * 0.05).cos()).abs() < 1e-4, "{x}: {v}");
        }
        assert_eq!(sinc_interpolate(&y, 10.0, 70), y[10]);
        assert_eq!(sinc_interpolate(&y, -3.0, 70), y[0]);
        assert_eq!(sinc_interpolate(&y, 1e9, 70), y[399]);
    }

    #[test]
    fn brent_finds_a_parabola_minimum() {
        let (x, fx) = brent_minimize(|x| (x - 0.3).powi(2) + 2.0, -1.0, 1.0, 0.9, 1e-10);
        assert!(
            (x - 0.3).abs() < 1e-7 && (fx - 2.0).abs() < 1e-12,
            "{x} {fx}"
        );
    }

    #[test]
    fn invalid_parameters_are_named() {
        let p = PitchParams {
            pitch_ceiling_hz: 50.0,
            ..PitchParams::default()
        };
        assert!(matches!(
            p.validate(),
            Err(PitchError::InvalidCeiling { .. })
        ));
        let p = PitchParams {
            octave_cost: f64::NAN,
            ..PitchParams::default()
        };
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("octave_cost"), "{e}");
    }

    #[test]
    fn window_autocorrelation_is_normalised() {
        let a = PitchAnalyzer::new(&PitchParams::default(), 16_000).unwrap();
        assert!((a.window_r[0] - 1.0).abs() < 1e-12);
        assert!(a.window_r[1] < 1.0 && a.window_r[a.brent_ixmax] > 0.0);
        // Direct (brute-force) autocorrelation of the window at a few lags.
        let w = &a.window;
        let r0: f64 = w.iter().map(|v| v * v).sum();
        for lag in [1, 37, a.brent_ixmax] {
            let r: f64 = (0..w.len() - lag).map(|i| w[i] * w[i + lag]).sum();
            assert!((r / r0 - a.window_r[lag]).abs() < 1e-10, "lag {lag}");
        }
    }
}
