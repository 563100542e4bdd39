//! The planted joint process of the synthetic speaker: what Stage I (§3.1) should find in each stream and
//! what Stage II (§3.2) should find between them.
//!
//! - G gesture patterns (default 5, after Fig. 7): nod, turn left, turn right, tilt left, tilt right — each
//!   one axis, its own direction, amplitude range and duration range (≥ 0.6 s, so ≥ 18 frames for the 10
//!   states of Λg at 30 fps), starting and ending at the rest pose.
//! - P prosody patterns (default 5, after Fig. 9): pause without pitch, falling, rising, rise–fall,
//!   high–flat — distinct F0 shapes (in semitones about the voice's base F0) and intensity contours over
//!   0.3–1.5 s, spoken as syllables at about 5 per second.
//! - J joint patterns (default 6, after Fig. 11): each ties one gesture pattern to a distribution over
//!   prosody patterns (the coupling c, default 0.7, on a primary pattern, 1 − c on a secondary one);
//!   with J > G a gesture is tied to
//!   two different prosody distributions (distinct primaries), as Stage II found in the paper.
//!
//! A story is a sequence of events separated by short idle gaps (0.1–0.45 s of idle head motion and a
//! pause). An event draws a joint pattern uniformly, a gesture of its pattern and one or two prosody
//! segments from its distribution, spanning 0.85–1.2 times the gesture's duration; the gesture starts
//! `lag_s` after its prosody, `lag_s` uniform in ±0.3 s (the asynchrony of §1). Idle motion (Ornstein–Uhlenbeck drift per angle) and per-frame jitter run
//! under everything; frame 0 is exactly the rest pose (the tracker's reference frame k_r of §2.1).

use rand::Rng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;

use crate::gesture::euler::rotation_from_euler;
use crate::sampling::draw_index;
use crate::time::{GESTURE_RATE_HZ, PROSODY_RATE_HZ};

pub const GESTURE_NAMES: [&str; 5] = ["nod", "turn_left", "turn_right", "tilt_left", "tilt_right"];
pub const PROSODY_NAMES: [&str; 5] = ["pause", "falling", "rising", "rise_fall", "high_flat"];
/// Prosody pattern 0 is always the pause.
pub const PAUSE: usize = 0;

/// Label of frames outside every gesture (idle motion) and outside every joint event.
pub const NO_LABEL: i32 = -1;

#[derive(Debug, Clone, Serialize)]
pub struct GesturePattern {
    pub id: usize,
    pub name: &'static str,
    /// 0 = θ (nod, about x), 1 = φ (turn, about y), 2 = ψ (tilt, about z).
    pub axis: usize,
    /// Sign of the excursion in the project frame (θ > 0 nose down; φ > 0 towards the speaker's right;
    /// ψ > 0 towards the speaker's left shoulder).
    pub sign: f64,
    pub shape: &'static str,
    pub amplitude_deg: [f64; 2],
    pub duration_s: [f64; 2],
}

#[derive(Debug, Clone, Serialize)]
pub struct ProsodyPattern {
    pub id: usize,
    pub name: &'static str,
    pub voiced: bool,
    pub duration_s: [f64; 2],
    /// F0 shape in semitones about the base F0.
    pub f0_shape: &'static str,
    /// Intensity contour in dB.
    pub level_shape: &'static str,
}

#[derive(Debug, Clone, Serialize)]
pub struct JointPattern {
    pub id: usize,
    pub gesture: usize,
    pub gesture_name: &'static str,
    /// Probability of each prosody pattern (length P).
    pub prosody_distribution: Vec<f64>,
}

/// The speaker's voice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum VoiceKind {
    #[default]
    Male,
    Female,
}

impl VoiceKind {
    pub fn base_f0_hz(self) -> f64 {
        match self {
            VoiceKind::Male => 110.0,
            VoiceKind::Female => 205.0,
        }
    }
    /// Formant scale relative to the male vowel table.
    pub fn formant_scale(self) -> f64 {
        match self {
            VoiceKind::Male => 1.0,
            VoiceKind::Female => 1.17,
        }
    }
}

/// Everything planted, as written to `truth/planted.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Planted {
    pub gesture_patterns: Vec<GesturePattern>,
    pub prosody_patterns: Vec<ProsodyPattern>,
    pub joint_patterns: Vec<JointPattern>,
    /// |gesture start − prosody start| ≤ this.
    pub lag_max_s: f64,
    pub gap_s: [f64; 2],
    pub lead_in_s: f64,
    /// Stationary standard deviation of the idle drift per angle (deg) and its time constant.
    pub idle_drift_deg: [f64; 3],
    pub idle_time_constant_s: f64,
    pub jitter_deg: f64,
    pub voice: VoiceKind,
    pub base_f0_hz: f64,
}

fn all_gestures() -> [GesturePattern; 5] {
    let g = |id, axis, sign, shape, a: [f64; 2], d: [f64; 2]| GesturePattern {
        id,
        name: GESTURE_NAMES[id],
        axis,
        sign,
        shape,
        amplitude_deg: a,
        duration_s: d,
    };
    [
        g(
            0,
            0,
            1.0,
            "two down-up cycles: A*sin^2(2*pi*u)",
            [9.0, 14.0],
            [0.7, 1.1],
        ),
        g(
            1,
            1,
            -1.0,
            "plateau: rise over 30%, hold, return over 35%",
            [19.0, 30.0],
            [1.3, 2.0],
        ),
        g(
            2,
            1,
            1.0,
            "plateau: rise over 30%, hold, return over 35%",
            [12.0, 20.0],
            [1.0, 1.5],
        ),
        g(
            3,
            2,
            1.0,
            "plateau: rise over 35%, hold, return over 40%",
            [10.0, 16.0],
            [0.9, 1.4],
        ),
        g(
            4,
            2,
            -1.0,
            "plateau: rise over 35%, hold, return over 40%",
            [6.0, 10.0],
            [0.6, 1.0],
        ),
    ]
}

fn all_prosody() -> [ProsodyPattern; 5] {
    let p = |id, voiced, d: [f64; 2], f0, lv| ProsodyPattern {
        id,
        name: PROSODY_NAMES[id],
        voiced,
        duration_s: d,
        f0_shape: f0,
        level_shape: lv,
    };
    [
        p(0, false, [0.3, 0.7], "unvoiced silence", "silence"),
        p(
            1,
            true,
            [0.6, 1.2],
            "from +4..+6 st down to -4..-2.5 st (u^0.8)",
            "+1.5 dB falling by 8 dB",
        ),
        p(
            2,
            true,
            [0.5, 1.0],
            "from -2.5..-1 st up to +6..+8 st (u^1.6)",
            "-4 dB rising by 5 dB",
        ),
        p(
            3,
            true,
            [0.8, 1.5],
            "0 st up to a +7..+9 st peak at 50-65%, down to -3..-2 st",
            "-1 dB with a +4 dB bump at the peak",
        ),
        p(
            4,
            true,
            [0.5, 1.0],
            "high +6..+8 st, declining 1 st",
            "+2.5 dB flat",
        ),
    ]
}

/// Primary prosody pattern of the first joint pattern of each gesture.
const PRIMARY_FOR_GESTURE: [usize; 5] = [1, 2, 3, 4, 0];

impl Planted {
    /// The planted process for `g` gesture, `p` prosody and `j` joint patterns (validated by the caller:
    /// 1 ≤ g ≤ 5, 2 ≤ p ≤ 5, g ≤ j ≤ g·(p−1), 0.5 < coupling ≤ 1); each joint pattern puts `coupling`
    /// on its primary prosody pattern and the rest on a secondary one that `rng` chooses.
    pub fn new(
        g: usize,
        p: usize,
        j: usize,
        coupling: f64,
        voice: VoiceKind,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        let gestures: Vec<GesturePattern> = all_gestures().into_iter().take(g).collect();
        let prosody: Vec<ProsodyPattern> = all_prosody().into_iter().take(p).collect();
        let mut pairs: Vec<(usize, usize)> = Vec::new();
        for k in 0..j {
            let gesture = k % g;
            let round = k / g;
            let mut primary = (PRIMARY_FOR_GESTURE[gesture] + 2 * round) % 5 % p;
            while pairs.contains(&(gesture, primary)) {
                primary = (primary + 1) % p;
            }
            pairs.push((gesture, primary));
        }
        let joints = pairs
            .iter()
            .enumerate()
            .map(|(id, &(gesture, primary))| {
                let taken: Vec<usize> = pairs
                    .iter()
                    .filter(|(g2, _)| *g2 == gesture)
                    .map(|(_, p2)| *p2)
                    .collect();
                let mut options: Vec<usize> = (0..p).filter(|q| !taken.contains(q)).collect();
                if options.is_empty() {
                    options = (0..p).filter(|&q| q != primary).collect();
                }
                options.shuffle(rng);
                let mut dist = vec![0.0; p];
                dist[primary] = coupling;
                // Rounded so that 1 − 0.7 is written as 0.3 (the default speaker is unchanged).
                dist[options[0]] += ((1.0 - coupling) * 1e12).round() / 1e12;
                JointPattern {
                    id,
                    gesture,
                    gesture_name: GESTURE_NAMES[gesture],
                    prosody_distribution: dist,
                }
            })
            .collect();
        Self {
            gesture_patterns: gestures,
            prosody_patterns: prosody,
            joint_patterns: joints,
            lag_max_s: 0.3,
            gap_s: [0.1, 0.45],
            lead_in_s: 0.6,
            idle_drift_deg: [0.8, 1.0, 0.6],
            idle_time_constant_s: 1.2,
            jitter_deg: 0.08,
            voice,
            base_f0_hz: voice.base_f0_hz(),
        }
    }
}

/// The F0 and intensity contour of one voiced prosody segment (instance parameters drawn per segment).
#[derive(Debug, Clone, Copy, Serialize)]
#[serde(tag = "shape", rename_all = "snake_case")]
pub enum Contour {
    Silent,
    Falling {
        start_st: f64,
        end_st: f64,
    },
    Rising {
        start_st: f64,
        end_st: f64,
    },
    RiseFall {
        peak_st: f64,
        peak_at: f64,
        end_st: f64,
    },
    HighFlat {
        level_st: f64,
    },
}

fn smooth(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

impl Contour {
    fn draw(pattern: usize, rng: &mut ChaCha8Rng) -> Self {
        match pattern {
            1 => Contour::Falling {
                start_st: rng.random_range(4.0..6.0),
                end_st: rng.random_range(-4.0..-2.5),
            },
            2 => Contour::Rising {
                start_st: rng.random_range(-2.5..-1.0),
                end_st: rng.random_range(6.0..8.0),
            },
            3 => Contour::RiseFall {
                peak_st: rng.random_range(7.0..9.0),
                peak_at: rng.random_range(0.5..0.65),
                end_st: rng.random_range(-3.0..-2.0),
            },
            4 => Contour::HighFlat {
                level_st: rng.random_range(6.0..8.0),
            },
            _ => Contour::Silent,
        }
    }

    /// Semitones about the base F0 at relative position `u` ∈ [0, 1].
    pub fn semitones(&self, u: f64) -> f64 {
        match *self {
            Contour::Silent => 0.0,
            Contour::Falling { start_st, end_st } => start_st + (end_st - start_st) * u.powf(0.8),
            Contour::Rising { start_st, end_st } => start_st + (end_st - start_st) * u.powf(1.6),
            Contour::RiseFall {
                peak_st,
                peak_at,
                end_st,
            } => {
                if u < peak_at {
                    peak_st * smooth(u / peak_at)
                } else {
                    peak_st + (end_st - peak_st) * smooth((u - peak_at) / (1.0 - peak_at))
                }
            }
            Contour::HighFlat { level_st } => level_st - u,
        }
    }

    /// Intensity in dB at relative position `u`.
    pub fn level_db(&self, u: f64) -> f64 {
        match *self {
            Contour::Silent => f64::NEG_INFINITY,
            Contour::Falling { .. } => 1.5 - 8.0 * u,
            Contour::Rising { .. } => -4.0 + 5.0 * u,
            Contour::RiseFall { peak_at, .. } => {
                -1.0 + 4.0 * (-((u - peak_at) / 0.25).powi(2)).exp()
            }
            Contour::HighFlat { .. } => 2.5,
        }
    }
}

/// A gesture instance.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct GestureInstance {
    pub pattern: usize,
    pub start_s: f64,
    pub duration_s: f64,
    pub amplitude_deg: f64,
}

/// A prosody segment; segments tile the whole story (gaps are pauses with `event = None`).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ProsodySegment {
    pub pattern: usize,
    pub start_s: f64,
    pub duration_s: f64,
    pub event: Option<usize>,
    pub contour: Contour,
}

impl ProsodySegment {
    pub fn end_s(&self) -> f64 {
        self.start_s + self.duration_s
    }
}

/// One occurrence of a joint pattern.
#[derive(Debug, Clone, Serialize)]
pub struct Event {
    pub id: usize,
    pub joint: usize,
    pub gesture: GestureInstance,
    /// Indices into [`StoryPlan::prosody`].
    pub prosody_segments: Vec<usize>,
    pub prosody_patterns: Vec<usize>,
    /// Gesture start − prosody start (s): > 0 when the gesture lags its prosody.
    pub lag_s: f64,
    pub start_s: f64,
    pub end_s: f64,
}

/// The onset of a syllable.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Onset {
    Vowel,
    /// A voiced consonant (nasal-like murmur): voiced, quieter, low F1.
    Voiced {
        duration_s: f64,
    },
    /// An unvoiced fricative: noise, no F0. `band` 0 = s, 1 = sh, 2 = f.
    Fricative {
        duration_s: f64,
        band: u8,
    },
}

impl Onset {
    pub fn duration_s(&self) -> f64 {
        match *self {
            Onset::Vowel => 0.0,
            Onset::Voiced { duration_s } | Onset::Fricative { duration_s, .. } => duration_s,
        }
    }
}

/// One syllable of a voiced segment.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Syllable {
    pub start_s: f64,
    pub duration_s: f64,
    /// Index into the vowel table (a, e, i, o, u).
    pub vowel: usize,
    pub onset: Onset,
    /// Index of its prosody segment.
    pub segment: usize,
}

/// Vowel formants F1–F4 (Hz, adult male; scaled for other voices).
pub const VOWEL_FORMANTS_HZ: [[f64; 4]; 5] = [
    [730.0, 1090.0, 2440.0, 3400.0],
    [530.0, 1840.0, 2480.0, 3500.0],
    [300.0, 2200.0, 2950.0, 3600.0],
    [570.0, 840.0, 2410.0, 3300.0],
    [320.0, 900.0, 2240.0, 3300.0],
];
pub const NEUTRAL_FORMANTS_HZ: [f64; 4] = [500.0, 1500.0, 2500.0, 3500.0];
pub const NASAL_FORMANTS_HZ: [f64; 4] = [280.0, 1100.0, 2400.0, 3300.0];

/// The sound-production controls at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VoiceControl {
    pub f0_hz: f64,
    pub voiced: bool,
    /// Linear amplitude of the voiced source (intensity contour × syllable envelope × onset).
    pub level: f64,
    pub formants_hz: [f64; 4],
    /// Linear amplitude of fricative noise.
    pub frication: f64,
    pub band: u8,
}

/// Everything about one story, at every frame.
#[derive(Debug, Clone)]
pub struct StoryPlan {
    pub duration_s: f64,
    pub n_frames: usize,
    pub events: Vec<Event>,
    pub prosody: Vec<ProsodySegment>,
    pub syllables: Vec<Syllable>,
    /// Per video frame: `[θ, φ, ψ]` degrees.
    pub angles_deg: Vec<[f64; 3]>,
    /// Per video frame: head centre in the left-camera frame (m); X_cam = R·X_head + t.
    pub translation_m: Vec<[f64; 3]>,
    pub gesture_label: Vec<i32>,
    pub prosody_label: Vec<i32>,
    pub joint_label: Vec<i32>,
    /// Per 10 ms frame: planted F0 (0 when unvoiced) and prosody pattern.
    pub f0_hz: Vec<f64>,
    pub prosody_label_100hz: Vec<i32>,
    base_f0_hz: f64,
    formant_scale: f64,
    /// Slow F0 wander: (amplitude st, frequency Hz, phase) pairs.
    wander: [(f64, f64, f64); 2],
}

fn uniform(rng: &mut ChaCha8Rng, r: [f64; 2]) -> f64 {
    rng.random_range(r[0]..r[1])
}

/// Gesture excursion shape at relative time `u` ∈ [0, 1] (0 at both ends).
pub fn gesture_shape(pattern: usize, u: f64) -> f64 {
    if !(0.0..=1.0).contains(&u) {
        return 0.0;
    }
    match pattern {
        0 => (2.0 * std::f64::consts::PI * u).sin().powi(2),
        1 | 2 => smooth(u / 0.30) * (1.0 - smooth((u - 0.65) / 0.35)),
        _ => smooth(u / 0.35) * (1.0 - smooth((u - 0.60) / 0.40)),
    }
}

impl StoryPlan {
    /// Draws a story of `n_frames` video frames. `rest_centre_m` and `pivot_m` place the head (see
    /// [`super::scene::SceneLayout`]).
    pub fn draw(
        planted: &Planted,
        n_frames: usize,
        rest_centre_m: [f64; 3],
        pivot_m: [f64; 3],
        rng: &mut ChaCha8Rng,
    ) -> Self {
        let duration_s = n_frames as f64 / GESTURE_RATE_HZ;
        let tail_s = 0.3;
        let mut events: Vec<Event> = Vec::new();
        let mut prosody: Vec<ProsodySegment> = Vec::new();
        let mut t = planted.lead_in_s;
        loop {
            let joint = rng.random_range(0..planted.joint_patterns.len());
            let jp = &planted.joint_patterns[joint];
            let gp = &planted.gesture_patterns[jp.gesture];
            let g_dur = uniform(rng, gp.duration_s);
            let amp = uniform(rng, gp.amplitude_deg);
            let n_seg = if rng.random::<f64>() < 0.35 { 2 } else { 1 };
            let mut pats = vec![draw_index(rng, &jp.prosody_distribution)];
            if n_seg == 2 {
                let mut q = draw_index(rng, &jp.prosody_distribution);
                if q == pats[0] {
                    q = draw_index(rng, &jp.prosody_distribution);
                }
                pats.push(q);
            }
            let mut durs: Vec<f64> = pats
                .iter()
                .map(|&q| uniform(rng, planted.prosody_patterns[q].duration_s))
                .collect();
            // The prosody spans about as long as its gesture (0.85–1.2 ×), each segment kept within its
            // pattern's duration range: few idle frames inside an event.
            let target = g_dur * rng.random_range(0.85..1.2);
            let scale = target / durs.iter().sum::<f64>();
            for (d, &q) in durs.iter_mut().zip(&pats) {
                let [lo, hi] = planted.prosody_patterns[q].duration_s;
                *d = (*d * scale).clamp(lo, hi);
            }
            let lag = rng.random_range(-planted.lag_max_s..planted.lag_max_s);
            let p_start = t + (-lag).max(0.0);
            let g_start = p_start + lag;
            let p_end = p_start + durs.iter().sum::<f64>();
            let end = p_end.max(g_start + g_dur);
            if end > duration_s - tail_s {
                break;
            }
            let id = events.len();
            // Gap pause before this event's prosody.
            let prev_end = prosody.last().map(ProsodySegment::end_s).unwrap_or(0.0);
            if p_start > prev_end + 1e-9 {
                prosody.push(ProsodySegment {
                    pattern: PAUSE,
                    start_s: prev_end,
                    duration_s: p_start - prev_end,
                    event: None,
                    contour: Contour::Silent,
                });
            }
            let mut seg_ids = Vec::new();
            let mut s = p_start;
            for (&q, &d) in pats.iter().zip(&durs) {
                seg_ids.push(prosody.len());
                prosody.push(ProsodySegment {
                    pattern: q,
                    start_s: s,
                    duration_s: d,
                    event: Some(id),
                    contour: Contour::draw(q, rng),
                });
                s += d;
            }
            events.push(Event {
                id,
                joint,
                gesture: GestureInstance {
                    pattern: jp.gesture,
                    start_s: g_start,
                    duration_s: g_dur,
                    amplitude_deg: amp,
                },
                prosody_segments: seg_ids,
                prosody_patterns: pats,
                lag_s: lag,
                start_s: t,
                end_s: end,
            });
            t = end + uniform(rng, planted.gap_s);
        }
        let prev_end = prosody.last().map(ProsodySegment::end_s).unwrap_or(0.0);
        if duration_s > prev_end {
            prosody.push(ProsodySegment {
                pattern: PAUSE,
                start_s: prev_end,
                duration_s: duration_s - prev_end + 1.0,
                event: None,
                contour: Contour::Silent,
            });
        }
        let syllables = draw_syllables(&prosody, rng);
        let wander = [
            (0.2, 1.3, rng.random_range(0.0..std::f64::consts::TAU)),
            (0.15, 3.1, rng.random_range(0.0..std::f64::consts::TAU)),
        ];
        let (angles_deg, translation_m) =
            draw_motion(planted, &events, n_frames, rest_centre_m, pivot_m, rng);

        let mut plan = StoryPlan {
            duration_s,
            n_frames,
            events,
            prosody,
            syllables,
            angles_deg,
            translation_m,
            gesture_label: Vec::new(),
            prosody_label: Vec::new(),
            joint_label: Vec::new(),
            f0_hz: Vec::new(),
            prosody_label_100hz: Vec::new(),
            base_f0_hz: planted.base_f0_hz,
            formant_scale: planted.voice.formant_scale(),
            wander,
        };
        plan.fill_labels();
        plan
    }

    fn fill_labels(&mut self) {
        let seg_at = |t: f64, segs: &[ProsodySegment]| -> i32 {
            let i = segs.partition_point(|s| s.start_s <= t);
            if i == 0 {
                PAUSE as i32
            } else {
                segs[i - 1].pattern as i32
            }
        };
        for k in 0..self.n_frames {
            let t = k as f64 / GESTURE_RATE_HZ;
            let mut g = NO_LABEL;
            let mut j = NO_LABEL;
            for e in &self.events {
                if t >= e.gesture.start_s && t < e.gesture.start_s + e.gesture.duration_s {
                    g = e.gesture.pattern as i32;
                }
                if t >= e.start_s && t < e.end_s {
                    j = e.joint as i32;
                }
            }
            self.gesture_label.push(g);
            self.joint_label.push(j);
            self.prosody_label.push(seg_at(t, &self.prosody));
        }
        let n100 = (self.duration_s * PROSODY_RATE_HZ).round() as usize;
        let controls = self.controls(1.0 / PROSODY_RATE_HZ, n100);
        self.f0_hz = controls
            .iter()
            .map(|c| if c.voiced { c.f0_hz } else { 0.0 })
            .collect();
        self.prosody_label_100hz = (0..n100)
            .map(|k| seg_at(k as f64 / PROSODY_RATE_HZ, &self.prosody))
            .collect();
    }

    /// Voice controls every `step_s` seconds from t = 0 (`n` of them). The truth F0 is this function at
    /// 10 ms steps; the synthesiser uses it at 1 ms steps.
    pub fn controls(&self, step_s: f64, n: usize) -> Vec<VoiceControl> {
        let mut out = Vec::with_capacity(n);
        let mut si = 0usize; // segment cursor
        let mut yi = 0usize; // syllable cursor
        let mut formants = NEUTRAL_FORMANTS_HZ;
        for k in 0..n {
            let t = k as f64 * step_s;
            while si + 1 < self.prosody.len() && self.prosody[si].end_s() <= t {
                si += 1;
            }
            let seg = &self.prosody[si];
            while yi + 1 < self.syllables.len()
                && self.syllables[yi].start_s + self.syllables[yi].duration_s <= t
            {
                yi += 1;
            }
            let silent = VoiceControl {
                f0_hz: self.base_f0_hz,
                voiced: false,
                level: 0.0,
                formants_hz: formants,
                frication: 0.0,
                band: 0,
            };
            if !self.prosody_patterns_voiced(seg) || self.syllables.is_empty() {
                out.push(silent);
                continue;
            }
            let syl = &self.syllables[yi];
            if t < syl.start_s || syl.segment != si {
                out.push(silent);
                continue;
            }
            let u = ((t - seg.start_s) / seg.duration_s).clamp(0.0, 1.0);
            let wander: f64 = self
                .wander
                .iter()
                .map(|(a, f, ph)| a * (std::f64::consts::TAU * f * t + ph).sin())
                .sum();
            let f0 = self.base_f0_hz * 2f64.powf((seg.contour.semitones(u) + wander) / 12.0);
            let db = seg.contour.level_db(u);
            let pos = t - syl.start_s;
            let s = (pos / syl.duration_s).clamp(0.0, 1.0);
            let env = 0.45 + 0.55 * (std::f64::consts::PI * s).sin().powf(0.7);
            // Phrase attack and release against pauses (30 ms).
            let prev_pause = si == 0 || !self.prosody_patterns_voiced(&self.prosody[si - 1]);
            let next_pause = si + 1 >= self.prosody.len()
                || !self.prosody_patterns_voiced(&self.prosody[si + 1]);
            let mut edge = 1.0;
            if prev_pause {
                edge *= smooth((t - seg.start_s) / 0.03);
            }
            if next_pause {
                edge *= smooth((seg.end_s() - t) / 0.03);
            }
            let level = 10f64.powf(db / 20.0) * env * edge.max(0.05);
            let prev_vowel = if yi > 0 && self.syllables[yi - 1].segment + 1 >= si {
                VOWEL_FORMANTS_HZ[self.syllables[yi - 1].vowel]
            } else {
                NEUTRAL_FORMANTS_HZ
            };
            let target = VOWEL_FORMANTS_HZ[syl.vowel];
            let od = syl.onset.duration_s();
            let trans = smooth((pos - od) / (0.35 * syl.duration_s).max(1e-3));
            formants = [0, 1, 2, 3].map(|i| {
                (prev_vowel[i] + (target[i] - prev_vowel[i]) * trans) * self.formant_scale
            });
            let c = match syl.onset {
                // The voiced level carries on under the fricative: the synthesiser's voicing gate fades
                // the source out and in (no click).
                Onset::Fricative { duration_s, band } if pos < duration_s => VoiceControl {
                    f0_hz: f0,
                    voiced: false,
                    level,
                    formants_hz: formants,
                    frication: 0.3
                        * 10f64.powf(db / 20.0)
                        * (std::f64::consts::PI * pos / duration_s).sin(),
                    band,
                },
                Onset::Voiced { duration_s } if pos < duration_s => {
                    // A murmur dipping smoothly in and out (no clicks at its edges).
                    let bump = (std::f64::consts::PI * pos / duration_s).sin().powi(2);
                    VoiceControl {
                        f0_hz: f0,
                        voiced: true,
                        level: level * (1.0 - 0.7 * bump),
                        formants_hz: [0, 1, 2, 3].map(|i| {
                            formants[i]
                                + (NASAL_FORMANTS_HZ[i] * self.formant_scale - formants[i]) * bump
                        }),
                        frication: 0.0,
                        band: 0,
                    }
                }
                _ => VoiceControl {
                    f0_hz: f0,
                    voiced: true,
                    level,
                    formants_hz: formants,
                    frication: 0.0,
                    band: 0,
                },
            };
            out.push(c);
        }
        out
    }

    fn prosody_patterns_voiced(&self, seg: &ProsodySegment) -> bool {
        !matches!(seg.contour, Contour::Silent)
    }

    /// Number of frames of each gesture / prosody / joint label (index = label; idle/none not counted).
    pub fn label_counts(labels: &[i32], n: usize) -> Vec<usize> {
        let mut c = vec![0; n];
        for &l in labels {
            if l >= 0 && (l as usize) < n {
                c[l as usize] += 1;
            }
        }
        c
    }
}

/// Syllables tiling every voiced segment.
fn draw_syllables(prosody: &[ProsodySegment], rng: &mut ChaCha8Rng) -> Vec<Syllable> {
    let mut out = Vec::new();
    for (si, seg) in prosody.iter().enumerate() {
        if matches!(seg.contour, Contour::Silent) {
            continue;
        }
        let mut starts = vec![seg.start_s];
        let mut t = seg.start_s;
        loop {
            let d = rng.random_range(0.14..0.26);
            if t + d + 0.08 > seg.end_s() {
                break;
            }
            t += d;
            starts.push(t);
        }
        for (k, &s) in starts.iter().enumerate() {
            let e = starts.get(k + 1).copied().unwrap_or(seg.end_s());
            let r: f64 = rng.random();
            let fric_p = if k == 0 { 0.5 } else { 0.18 };
            let onset = if r < fric_p {
                Onset::Fricative {
                    duration_s: rng.random_range(0.04..0.07),
                    band: rng.random_range(0..3),
                }
            } else if r < fric_p + 0.4 {
                Onset::Voiced {
                    duration_s: rng.random_range(0.03..0.06),
                }
            } else {
                Onset::Vowel
            };
            out.push(Syllable {
                start_s: s,
                duration_s: e - s,
                vowel: rng.random_range(0..VOWEL_FORMANTS_HZ.len()),
                onset,
                segment: si,
            });
        }
    }
    out
}

/// Euler angles and head translation per video frame.
fn draw_motion(
    planted: &Planted,
    events: &[Event],
    n_frames: usize,
    rest_centre_m: [f64; 3],
    pivot_m: [f64; 3],
    rng: &mut ChaCha8Rng,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let dt = 1.0 / GESTURE_RATE_HZ;
    let a = (-dt / planted.idle_time_constant_s).exp();
    let sway_a = (-dt / 2.5f64).exp();
    let sway_sd = 0.002;
    let mut drift = [0.0f64; 3];
    let mut sway = [0.0f64; 3];
    let mut angles = Vec::with_capacity(n_frames);
    let mut trans = Vec::with_capacity(n_frames);
    let mut gi = 0usize;
    for k in 0..n_frames {
        let t = k as f64 * dt;
        let mut e = [0.0; 3];
        if k > 0 {
            for ax in 0..3 {
                let n: f64 = StandardNormal.sample(rng);
                drift[ax] = a * drift[ax] + (1.0 - a * a).sqrt() * planted.idle_drift_deg[ax] * n;
                let j: f64 = StandardNormal.sample(rng);
                e[ax] = drift[ax] + planted.jitter_deg * j;
                let s: f64 = StandardNormal.sample(rng);
                sway[ax] = sway_a * sway[ax] + (1.0 - sway_a * sway_a).sqrt() * sway_sd * s;
            }
        }
        while gi < events.len() && events[gi].gesture.start_s + events[gi].gesture.duration_s <= t {
            gi += 1;
        }
        if let Some(ev) = events.get(gi) {
            let g = &ev.gesture;
            let u = (t - g.start_s) / g.duration_s;
            let gp = &planted.gesture_patterns[g.pattern];
            let v = gp.sign * g.amplitude_deg * gesture_shape(g.pattern, u);
            e[gp.axis] += v;
            if gp.axis == 1 {
                e[2] += 0.08 * v; // a slight tilt goes with a turn
            }
        }
        let r = rotation_from_euler(e.map(f64::to_radians));
        let p = nalgebra::Vector3::from(pivot_m);
        let rp = r * p;
        trans.push([0, 1, 2].map(|i| rest_centre_m[i] + p[i] - rp[i] + sway[i]));
        angles.push(e);
    }
    (angles, trans)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn default_mapping_ties_each_gesture_and_keeps_pairs_distinct() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let p = Planted::new(5, 5, 6, 0.7, VoiceKind::Male, &mut rng);
        assert_eq!(p.joint_patterns.len(), 6);
        let mut gestures: Vec<usize> = p.joint_patterns.iter().map(|j| j.gesture).collect();
        gestures.sort();
        assert_eq!(gestures, vec![0, 0, 1, 2, 3, 4]);
        let mut pairs = Vec::new();
        for j in &p.joint_patterns {
            let sum: f64 = j.prosody_distribution.iter().sum();
            assert!((sum - 1.0).abs() < 1e-12);
            let primary = (0..5)
                .max_by(|&a, &b| j.prosody_distribution[a].total_cmp(&j.prosody_distribution[b]))
                .unwrap();
            assert!(!pairs.contains(&(j.gesture, primary)));
            pairs.push((j.gesture, primary));
        }
    }

    #[test]
    fn shapes_start_and_end_at_rest() {
        for g in 0..5 {
            assert!(gesture_shape(g, 0.0).abs() < 1e-12);
            assert!(gesture_shape(g, 1.0).abs() < 1e-12);
            let peak = (0..100)
                .map(|i| gesture_shape(g, i as f64 / 100.0))
                .fold(0.0, f64::max);
            assert!(peak > 0.99, "{g}: {peak}");
        }
    }
}
