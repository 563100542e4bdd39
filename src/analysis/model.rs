//! The saved analysis model ([`AnalysisModel`], `model.json`): everything Stage I and II produced that a
//! user looks at or synthesis needs.
//!
//! - every sweep curve (α, β, their min–max-normalised values, and for Γgp the held-out ε_n), the
//!   suggestion and the rule that produced it, the chosen M's and whether the user overrode them;
//! - Λg, Λp, Γgp (each in the HMM engine's own JSON layout with its `format_version` and `kind`);
//! - the Γgp emission matrices per stream (Fig. 11) and the gesture pattern each Γgp state emits most
//!   (eq. 19);
//! - per training story the segments and frame labels of every stream (for TextGrid export and plots);
//! - per pattern the mean ± standard deviation trajectories over its segments in normalised time
//!   (Fig. 7: θ, φ, ψ in degrees; Fig. 9: F0 in Hz over voiced frames and intensity in dB relative to the
//!   speaker's mean, floored [`TRAJECTORY_INTENSITY_FLOOR_DB`] below it), with segment counts and
//!   durations;
//! - the prosody parameters with the pooled statistics (applied to every new speech signal), the training
//!   angle range and mean pose (synthesis bounds and the mean-pose baseline);
//! - the pattern names the user gave ([`PatternNames`]; defaults G1…, P1…, J1…).
//!
//! Loading rejects an unknown `format_version`, another file kind, and any HMM that fails its own
//! validation.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::data::{CorpusData, StoryData, StoryInfo};
use super::select::{CurvePoint, Suggestion};
use super::stage1::{ChosenStream, Stage1, Stage1Sweep, StoryLabels};
use super::stage2::{Stage2, Stage2Sweep};
use super::{AnalysisError, AnalysisParams, MRange, Stream};
use crate::fsutil;
use crate::gesture::angles::{MAX_RATE_HZ, MIN_RATE_HZ, rate_is_valid};
use crate::hmm::{MultistreamDiscreteHmm, ParallelGaussianHmm};
use crate::prosody::{ProsodyParams, ProsodyStats};
use crate::time::PROSODY_RATE_HZ;

/// Dimensions of f^g (eq. 1) and f^p (§2.2), which Λg and Λp model.
const GESTURE_DIM: usize = 6;
const PROSODY_DIM: usize = 3;

/// Version of the analysis model file layout.
pub const MODEL_FORMAT_VERSION: u32 = 1;

/// The `kind` field of the model file.
pub const MODEL_KIND: &str = "headgesture_analysis_model";

/// Normalised-time points of a pattern trajectory.
pub const TRAJECTORY_POINTS: usize = 50;

/// How far below the speaker's mean intensity a Fig. 9 trajectory goes (dB): quieter frames count as
/// this floor. Exact digital silence has no level (Praat's marker, −300 dB, in
/// [`crate::signal::intensity`]); averaged as a level it put a pause pattern at −360 dB and gave
/// patterns holding a few such frames a spread of 130 dB. Real rooms stay well above it.
pub const TRAJECTORY_INTENSITY_FLOOR_DB: f64 = 60.0;

/// Serde helper: an HMM stored in its own JSON layout (with `format_version` and `kind`) and validated
/// on load.
pub mod hmm_json {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    use crate::hmm::{Emissions, ParallelHmm};

    /// The HMM as a JSON value (its own `to_json` layout).
    pub(super) fn to_value<E: Emissions>(
        model: &ParallelHmm<E>,
    ) -> Result<serde_json::Value, String> {
        let text = model.to_json().map_err(|e| e.to_string())?;
        serde_json::from_str(&text).map_err(|e| e.to_string())
    }

    /// The HMM back from [`to_value`]'s value. Errors are [`crate::jsonpath::embedded`] messages: the
    /// HMM's own field path (`model.emissions.means[3]: …`) or its error, which the model's reader
    /// puts under the field that holds the HMM.
    pub(super) fn from_value<E: Emissions>(
        value: &serde_json::Value,
    ) -> Result<ParallelHmm<E>, String> {
        use crate::hmm::HmmError;
        ParallelHmm::from_json(&value.to_string(), "the HMM").map_err(|e| match e {
            HmmError::ModelFormat { message, .. } => message,
            HmmError::UnsupportedFormatVersion {
                found, supported, ..
            } => format!(
                "format_version: {found} is not supported (this build reads HMMs of version \
                 {supported})"
            ),
            HmmError::WrongModelKind {
                found, expected, ..
            } => format!("kind: `{found}`, expected `{expected}`"),
            other => other.to_string(),
        })
    }

    pub fn serialize<E: Emissions, S: Serializer>(
        model: &ParallelHmm<E>,
        s: S,
    ) -> Result<S::Ok, S::Error> {
        to_value(model)
            .map_err(serde::ser::Error::custom)?
            .serialize(s)
    }

    pub fn deserialize<'de, E: Emissions, D: Deserializer<'de>>(
        d: D,
    ) -> Result<ParallelHmm<E>, D::Error> {
        let value = serde_json::Value::deserialize(d)?;
        from_value(&value).map_err(|m| serde::de::Error::custom(crate::jsonpath::embedded(&m)))
    }
}

/// Every model of a sweep, `[{"m": M, "model": …}, …]`, each HMM as [`hmm_json`] writes it.
pub mod swept_json {
    use serde::{Deserialize, Deserializer, Serializer};

    use super::hmm_json::{from_value, to_value};
    use crate::hmm::{Emissions, ParallelHmm};

    pub fn serialize<E: Emissions, S: Serializer>(
        models: &[(usize, ParallelHmm<E>)],
        s: S,
    ) -> Result<S::Ok, S::Error> {
        let mut out = Vec::with_capacity(models.len());
        for (m, h) in models {
            let model = to_value(h).map_err(serde::ser::Error::custom)?;
            out.push(serde_json::json!({ "m": m, "model": model }));
        }
        s.collect_seq(out)
    }

    pub fn deserialize<'de, E: Emissions, D: Deserializer<'de>>(
        d: D,
    ) -> Result<Vec<(usize, ParallelHmm<E>)>, D::Error> {
        #[derive(Deserialize)]
        struct Entry {
            m: usize,
            model: serde_json::Value,
        }
        Vec::<Entry>::deserialize(d)?
            .into_iter()
            .enumerate()
            .map(|(i, e)| {
                from_value(&e.model).map(|h| (e.m, h)).map_err(|m| {
                    let at = crate::jsonpath::under(&format!("[{i}].model"), &m);
                    serde::de::Error::custom(crate::jsonpath::embedded(&at))
                })
            })
            .collect()
    }
}

/// The names the user gave the patterns of each stream (index = label).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PatternNames {
    pub gesture: Vec<String>,
    pub prosody: Vec<String>,
    pub joint: Vec<String>,
}

impl PatternNames {
    /// G1…G{m_g}, P1…, J1….
    pub fn defaults(m_g: usize, m_p: usize, m_gp: usize) -> Self {
        let names = |prefix: &str, m: usize| (1..=m).map(|k| format!("{prefix}{k}")).collect();
        Self {
            gesture: names("G", m_g),
            prosody: names("P", m_p),
            joint: names("J", m_gp),
        }
    }

    /// The names of one stream.
    pub fn of(&self, stream: Stream) -> &[String] {
        match stream {
            Stream::Gesture => &self.gesture,
            Stream::Prosody => &self.prosody,
            Stream::Joint => &self.joint,
        }
    }

    /// The name of label `k` of a stream (its default when out of range).
    pub fn name(&self, stream: Stream, k: usize) -> String {
        self.of(stream).get(k).cloned().unwrap_or_else(|| {
            let prefix = match stream {
                Stream::Gesture => "G",
                Stream::Prosody => "P",
                Stream::Joint => "J",
            };
            format!("{prefix}{}", k + 1)
        })
    }
}

/// Mean ± standard deviation trajectories of one pattern over its segments, in normalised time
/// (Figs. 7 and 9). `mean[c][i]` is channel c at time i/(points−1) of the segment; `None` where no
/// segment had a value (F0 of unvoiced frames).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PatternTrajectory {
    pub pattern: usize,
    /// Number of segments of this pattern in the training data.
    pub segments: usize,
    /// Frames labelled with this pattern.
    pub frames: usize,
    pub mean_duration_s: f64,
    pub std_duration_s: f64,
    pub channels: Vec<String>,
    pub mean: Vec<Vec<Option<f64>>>,
    pub std: Vec<Vec<Option<f64>>>,
}

/// A sweep's curve as stored in the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepSummary {
    /// N.
    pub n_states: usize,
    pub requested: MRange,
    pub max_supported_m: usize,
    pub frames: usize,
    pub points: Vec<CurvePoint>,
    pub suggestion: Suggestion,
}

/// One Stage I stream in the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "StageOneStreamFile")]
pub struct StageOneStream {
    pub sweep: SweepSummary,
    #[serde(flatten)]
    pub chosen: ChosenStream,
    pub patterns: Vec<PatternTrajectory>,
    /// The fitted model of every swept M, so that choosing another M after loading needs no new sweep
    /// (empty in models written before they were kept).
    #[serde(default, skip_serializing_if = "Vec::is_empty", with = "swept_json")]
    pub swept: Vec<(usize, ParallelGaussianHmm)>,
}

/// [`StageOneStream`] as it is read: the same fields with the chosen stream's spelt out, since serde
/// reads a flattened struct from a buffer, and an error in it would name neither the field nor its
/// line (`prosody.m` would be reported as `prosody`, at the end of the whole object).
#[derive(Deserialize)]
#[serde(expecting = "a Stage I stream (struct StageOneStream)")]
struct StageOneStreamFile {
    sweep: SweepSummary,
    stream: Stream,
    m: usize,
    chosen_by_user: bool,
    #[serde(deserialize_with = "hmm_json::deserialize")]
    model: ParallelGaussianHmm,
    patterns: Vec<PatternTrajectory>,
    #[serde(default, deserialize_with = "swept_json::deserialize")]
    swept: Vec<(usize, ParallelGaussianHmm)>,
}

impl From<StageOneStreamFile> for StageOneStream {
    fn from(f: StageOneStreamFile) -> Self {
        Self {
            sweep: f.sweep,
            chosen: ChosenStream {
                stream: f.stream,
                m: f.m,
                chosen_by_user: f.chosen_by_user,
                model: f.model,
            },
            patterns: f.patterns,
            swept: f.swept,
        }
    }
}

/// Stage II in the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageTwo {
    pub sweep: SweepSummary,
    /// What the sweep's ε_n was computed on.
    pub eps_n_data: String,
    /// The chosen M of Γgp.
    pub m: usize,
    pub chosen_by_user: bool,
    /// Γgp: stream 0 = ℓ^g, stream 1 = ℓ^p.
    #[serde(with = "hmm_json")]
    pub model: MultistreamDiscreteHmm,
    /// Fig. 11: P(ℓ^g | s), one row per Γgp state (flat index m·N + n), one column per gesture pattern.
    pub gesture_emissions: Vec<Vec<f64>>,
    /// Fig. 11: P(ℓ^p | s).
    pub prosody_emissions: Vec<Vec<f64>>,
    /// argmax_m P(m | s, Γg) per state (eq. 19).
    pub gesture_of_state: Vec<usize>,
    /// Every swept Γgp, as [`StageOneStream::swept`].
    #[serde(default, skip_serializing_if = "Vec::is_empty", with = "swept_json")]
    pub swept: Vec<(usize, MultistreamDiscreteHmm)>,
}

/// The saved analysis model (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnalysisModel {
    pub format_version: u32,
    pub kind: String,
    pub speaker: Option<String>,
    /// Video rate of f^g, ℓ^g, ℓ^gp and synthesized angles.
    pub gesture_rate_hz: f64,
    pub prosody_rate_hz: f64,
    pub params: AnalysisParams,
    /// The prosody parameters to apply to new speech (`fixed_stats` = the pooled training statistics).
    pub prosody_params: ProsodyParams,
    pub training_stories: Vec<StoryInfo>,
    pub gesture: StageOneStream,
    pub prosody: StageOneStream,
    pub joint: StageTwo,
    pub labels: Vec<StoryLabels>,
    pub names: PatternNames,
    /// Per axis [min, max] of the training angles (degrees).
    pub angle_range_deg: [[f64; 2]; 3],
    /// Mean training angles (degrees): the mean-pose baseline.
    pub mean_pose_deg: [f64; 3],
    /// Recovery of the planted structure, when the corpus has ground truth (the synthetic speaker).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recovery: Option<super::recovery::Recovery>,
    /// What in the corpus analysed without error but deserves a look (silent speech, a still head).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
    /// The fingerprint of the inputs the workbench trained this model from, the one its workspace file
    /// records beside the model's path. A workspace reloads the model only when both match its inputs:
    /// a model file that a later training replaced (a workspace and a copy that names its model file,
    /// as a "Save as" of an older build left it) carries another. None from `headgesture analyze`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inputs_fingerprint: Option<String>,
}

/// Per axis [min, max] of the stories' angles (degrees).
pub(crate) fn training_angle_range(stories: &[&StoryData]) -> [[f64; 2]; 3] {
    angle_stats(stories).0
}

fn angle_stats(stories: &[&StoryData]) -> ([[f64; 2]; 3], [f64; 3]) {
    let mut range = [[f64::INFINITY, f64::NEG_INFINITY]; 3];
    let mut sum = [0.0; 3];
    let mut n = 0usize;
    for s in stories {
        for e in &s.angles.deg {
            for a in 0..3 {
                range[a][0] = range[a][0].min(e[a]);
                range[a][1] = range[a][1].max(e[a]);
                sum[a] += e[a];
            }
            n += 1;
        }
    }
    (range, sum.map(|v| v / n.max(1) as f64))
}

impl AnalysisModel {
    /// Puts the pieces of a finished analysis together.
    pub fn assemble(
        data: &CorpusData,
        params: &AnalysisParams,
        sweep1: &Stage1Sweep,
        s1: &Stage1,
        sweep2: &Stage2Sweep,
        s2: &Stage2,
    ) -> Result<Self, AnalysisError> {
        let train = data.train();
        let (angle_range_deg, mean_pose_deg) = angle_stats(&train);
        let gamma = &s2.model;
        let e = gamma.emissions();
        let gesture_emissions = e.emission_matrix(0)?;
        let prosody_emissions = e.emission_matrix(1)?;
        let gesture_of_state = (0..gamma.topology().total_states())
            .map(|s| e.most_likely_symbol(0, s))
            .collect();
        let recovery = match super::recovery::recovery(
            &train,
            &s2.labels,
            [s1.gesture.m, s1.prosody.m, s2.m],
            Some(sweep1),
        ) {
            Some(Ok(r)) => Some(r),
            Some(Err(e)) => {
                log::warn!("ground truth present but unreadable: {e}");
                None
            }
            None => None,
        };
        Ok(Self {
            format_version: MODEL_FORMAT_VERSION,
            kind: MODEL_KIND.into(),
            speaker: data.speaker.clone(),
            gesture_rate_hz: data.gesture_rate_hz,
            prosody_rate_hz: PROSODY_RATE_HZ,
            params: params.clone(),
            prosody_params: data.prosody_params.clone(),
            training_stories: train.iter().map(|s| StoryInfo::from(*s)).collect(),
            gesture: StageOneStream {
                sweep: sweep1.gesture.curve.clone(),
                chosen: s1.gesture.clone(),
                patterns: s1.gesture_patterns.clone(),
                swept: sweep1.gesture.models().to_vec(),
            },
            prosody: StageOneStream {
                sweep: sweep1.prosody.curve.clone(),
                chosen: s1.prosody.clone(),
                patterns: s1.prosody_patterns.clone(),
                swept: sweep1.prosody.models().to_vec(),
            },
            joint: StageTwo {
                sweep: sweep2.curve.clone(),
                eps_n_data: sweep2.eps_n_data.clone(),
                m: s2.m,
                chosen_by_user: s2.chosen_by_user,
                model: s2.model.clone(),
                gesture_emissions,
                prosody_emissions,
                gesture_of_state,
                swept: sweep2.models().to_vec(),
            },
            labels: s2.labels.clone(),
            names: PatternNames::defaults(s1.gesture.m, s1.prosody.m, s2.m),
            angle_range_deg,
            mean_pose_deg,
            recovery,
            warnings: data.warnings.clone(),
            inputs_fingerprint: None,
        })
    }

    /// Λg.
    pub fn lambda_g(&self) -> &ParallelGaussianHmm {
        &self.gesture.chosen.model
    }

    /// Λp.
    pub fn lambda_p(&self) -> &ParallelGaussianHmm {
        &self.prosody.chosen.model
    }

    /// Γgp.
    pub fn gamma_gp(&self) -> &MultistreamDiscreteHmm {
        &self.joint.model
    }

    /// M of Λg, Λp and Γgp.
    pub fn pattern_counts(&self) -> [usize; 3] {
        [self.gesture.chosen.m, self.prosody.chosen.m, self.joint.m]
    }

    /// The stored labels of a training story.
    pub fn story_labels(&self, id: &str) -> Result<&StoryLabels, AnalysisError> {
        self.labels
            .iter()
            .find(|l| l.id == id)
            .ok_or_else(|| AnalysisError::UnknownStory {
                story: id.to_owned(),
                known: self
                    .labels
                    .iter()
                    .map(|l| l.id.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// The gesture, prosody and joint label segments of a training story as Praat TextGrid interval
    /// tiers named `gesture`, `prosody`, `joint`, each interval carrying the pattern's name. Prosody keeps
    /// its 10 ms resolution; gesture and joint are at the video rate.
    pub fn story_textgrid(
        &self,
        id: &str,
    ) -> Result<crate::export::textgrid::TextGrid, AnalysisError> {
        use crate::export::textgrid::{TextGrid, Tier};
        let l = self.story_labels(id)?;
        let duration_s = (l.gesture.len() as f64 / l.rate_hz)
            .max(l.prosody_100hz.len() as f64 / self.prosody_rate_hz);
        let tiers = vec![
            Tier::from_labels("gesture", &l.gesture, l.rate_hz, |k| {
                self.names.name(Stream::Gesture, k)
            }),
            Tier::from_labels("prosody", &l.prosody_100hz, self.prosody_rate_hz, |k| {
                self.names.name(Stream::Prosody, k)
            }),
            Tier::from_labels("joint", &l.joint, l.rate_hz, |k| {
                self.names.name(Stream::Joint, k)
            }),
        ];
        Ok(TextGrid::new(duration_s, tiers))
    }

    /// Renames pattern `k` of a stream (the names show in plots and TextGrid tiers).
    pub fn rename(&mut self, stream: Stream, k: usize, name: &str) -> Result<(), AnalysisError> {
        let list = match stream {
            Stream::Gesture => &mut self.names.gesture,
            Stream::Prosody => &mut self.names.prosody,
            Stream::Joint => &mut self.names.joint,
        };
        let n = list.len();
        let slot = list
            .get_mut(k)
            .ok_or_else(|| AnalysisError::InvalidParameter {
                name: "pattern index",
                reason: format!("{stream} pattern {k} does not exist (there are {n})"),
            })?;
        *slot = name.to_owned();
        Ok(())
    }

    /// The model as pretty JSON.
    pub fn to_json(&self) -> Result<String, AnalysisError> {
        serde_json::to_string_pretty(self).map_err(|e| AnalysisError::ModelFormat {
            path: String::new(),
            message: e.to_string(),
        })
    }

    /// Parses [`Self::to_json`] output; `origin` names the source in errors.
    pub fn from_json(text: &str, origin: &str) -> Result<Self, AnalysisError> {
        let format = |message: String| AnalysisError::ModelFormat {
            path: origin.to_owned(),
            message,
        };
        // The kind and version first (the rest of the text is skipped, not built into a tree), then
        // the model straight from the text: a JSON tree of the per-frame labels would cost about 20
        // times the file's size.
        #[derive(Deserialize)]
        struct Probe {
            kind: Option<serde_json::Value>,
            format_version: Option<serde_json::Value>,
        }
        // Only an object can be a model (serde would also take a struct from an array).
        let probe = if text.trim_start().starts_with('{') {
            serde_json::from_str(text).map_err(|e| format(e.to_string()))?
        } else {
            serde_json::from_str::<serde::de::IgnoredAny>(text)
                .map_err(|e| format(e.to_string()))?;
            Probe {
                kind: None,
                format_version: None,
            }
        };
        let kind = probe.kind.as_ref().and_then(|v| v.as_str());
        if kind != Some(MODEL_KIND) {
            let found = match (kind, &probe.kind) {
                (Some(k), _) => format!("kind is `{k}`"),
                (None, Some(v)) => format!("kind is {v}, not a string"),
                (None, None) => "no `kind` field".to_owned(),
            };
            return Err(format(format!(
                "{found}, expected `{MODEL_KIND}` (is this an HMM or a corpus file?)"
            )));
        }
        let version = probe
            .format_version
            .as_ref()
            .and_then(|v| v.as_u64())
            .ok_or_else(|| format("no integer format_version field".into()))?;
        if version != MODEL_FORMAT_VERSION as u64 {
            return Err(AnalysisError::UnsupportedFormatVersion {
                path: origin.to_owned(),
                found: version,
                supported: MODEL_FORMAT_VERSION,
            });
        }
        let model: Self = crate::jsonpath::from_str(text).map_err(format)?;
        model.validate().map_err(format)?;
        Ok(model)
    }

    /// Consistency between the parts (sizes of the label alphabets and the HMMs).
    fn validate(&self) -> Result<(), String> {
        let [mg, mp, mgp] = self.pattern_counts();
        // What every Gamma_gp (chosen or swept) must read: the two label streams of the chosen Stage I.
        let joint_streams_fit = |h: &MultistreamDiscreteHmm| {
            let e = h.emissions();
            e.n_streams() == 2 && e.alphabet_size(0) == mg && e.alphabet_size(1) == mp
        };
        for (field, hmm, stored) in [
            ("gesture.chosen.m", self.lambda_g().n_branches(), mg),
            ("prosody.chosen.m", self.lambda_p().n_branches(), mp),
            ("joint.m", self.gamma_gp().n_branches(), mgp),
        ] {
            if hmm != stored {
                return Err(format!(
                    "{field} is {stored}, but the model's HMM for it has {hmm} branches"
                ));
            }
        }
        if !joint_streams_fit(self.gamma_gp()) {
            return Err(format!(
                "Gamma_gp must have two streams with {mg} gesture and {mp} prosody labels"
            ));
        }
        if self.lambda_g().emissions().dim() != GESTURE_DIM
            || self.lambda_p().emissions().dim() != PROSODY_DIM
        {
            return Err(
                "Lambda_g must model 6 gesture features and Lambda_p 3 prosody features".into(),
            );
        }
        // Rates within what a recording can have (a huge rate would size the synthesis from it).
        for (name, rate) in [
            ("gesture rate", self.gesture_rate_hz),
            ("prosody rate", self.prosody_rate_hz),
        ] {
            if !rate_is_valid(rate) {
                return Err(format!(
                    "{name} {rate} Hz (at least {MIN_RATE_HZ}, at most {MAX_RATE_HZ})"
                ));
            }
        }
        const AXES: [&str; 3] = ["theta", "phi", "psi"];
        for (a, [lo, hi]) in self.angle_range_deg.iter().enumerate() {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(format!(
                    "angle_range_deg of {}: [{lo}, {hi}] (two finite values, min <= max)",
                    AXES[a]
                ));
            }
        }
        if let Some(a) = self.mean_pose_deg.iter().position(|v| !v.is_finite()) {
            return Err(format!("mean_pose_deg of {} is not finite", AXES[a]));
        }
        // The speech of a synthesis is analysed with these (§4.1.1).
        self.prosody_params
            .validate()
            .map_err(|e| format!("prosody_params: {e}"))?;
        // The evaluation synthesizes with these (the label rule and the seed may be overridden).
        crate::synthesis::check_params(&self.params.synthesis)
            .map_err(|e| format!("params.synthesis: {e}"))?;
        let states = mgp * self.gamma_gp().n_states();
        for (name, rows, width) in [
            ("gesture_emissions", &self.joint.gesture_emissions, mg),
            ("prosody_emissions", &self.joint.prosody_emissions, mp),
        ] {
            if rows.len() != states {
                return Err(format!(
                    "joint.{name} has {} rows, expected one per Gamma_gp state ({states})",
                    rows.len()
                ));
            }
            if let Some(r) = rows.iter().position(|row| row.len() != width) {
                return Err(format!(
                    "joint.{name} row {r} has {} values, expected {width}",
                    rows[r].len()
                ));
            }
        }
        if self.joint.gesture_of_state.len() != states
            || self.joint.gesture_of_state.iter().any(|&g| g >= mg)
        {
            return Err(format!(
                "joint.gesture_of_state must give one gesture pattern below {mg} for each of the \
                 {states} Gamma_gp states"
            ));
        }
        for l in &self.labels {
            l.validate(mg, mp, mgp)
                .map_err(|e| format!("labels of story `{}`: {e}", l.id))?;
        }
        // One label record per training story (the IOHMM baseline, the segments and the TextGrid
        // export read them by story).
        if self.training_stories.is_empty() {
            return Err(
                "training_stories is empty (a model is trained on at least one story)".into(),
            );
        }
        let ids = |v: Vec<&str>| v.join(", ");
        let mut trained: Vec<&str> = self
            .training_stories
            .iter()
            .map(|s| s.id.as_str())
            .collect();
        let mut labelled: Vec<&str> = self.labels.iter().map(|l| l.id.as_str()).collect();
        trained.sort_unstable();
        labelled.sort_unstable();
        if trained != labelled {
            return Err(format!(
                "labels are for the stories [{}], but training_stories lists [{}]: each training story \
                 needs its labels",
                ids(labelled),
                ids(trained)
            ));
        }
        // The swept fits are reused when M is chosen again after loading.
        for (name, swept, dim) in [
            ("gesture", &self.gesture.swept, GESTURE_DIM),
            ("prosody", &self.prosody.swept, PROSODY_DIM),
        ] {
            if let Some((m, _)) = swept
                .iter()
                .find(|(m, h)| h.n_branches() != *m || h.emissions().dim() != dim)
            {
                return Err(format!(
                    "{name}.swept: the fit stored for M = {m} does not have {m} branches over {dim} \
                     features"
                ));
            }
        }
        if let Some((m, _)) = self
            .joint
            .swept
            .iter()
            .find(|(m, h)| h.n_branches() != *m || !joint_streams_fit(h))
        {
            return Err(format!(
                "joint.swept: the fit stored for M = {m} does not have {m} branches over {mg} gesture \
                 and {mp} prosody labels"
            ));
        }
        Ok(())
    }

    /// Saves the model as JSON, atomically.
    pub fn save(&self, path: &Path) -> Result<(), AnalysisError> {
        let mut text = self.to_json()?;
        text.push('\n');
        fsutil::atomic_write(path, text.as_bytes())?;
        Ok(())
    }

    /// Loads a model saved by [`Self::save`].
    pub fn load(path: &Path) -> Result<Self, AnalysisError> {
        let text = fsutil::read_to_string(path)?;
        Self::from_json(&text, &path.display().to_string())
    }
}

/// Mean and standard deviation of values (None when empty; std 0 for one value).
fn mean_std(v: &[f64]) -> (Option<f64>, Option<f64>) {
    if v.is_empty() {
        return (None, None);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
    (Some(m), Some(var.sqrt()))
}

/// Trajectories of every pattern: `sample(story, frame)` gives the channel values of a frame (None =
/// missing), segments come from `segments(labels)`.
fn trajectories(
    m: usize,
    channels: &[&str],
    rate_hz: f64,
    segs: &[(usize, Vec<crate::hmm::Segment>)],
    sample: impl Fn(usize, usize) -> Vec<Option<f64>>,
) -> Vec<PatternTrajectory> {
    let c = channels.len();
    (0..m)
        .map(|pattern| {
            let mut values = vec![vec![Vec::new(); TRAJECTORY_POINTS]; c];
            let mut durations = Vec::new();
            for (story, list) in segs {
                for seg in list.iter().filter(|s| s.branch == pattern) {
                    durations.push(seg.len() as f64 / rate_hz);
                    for i in 0..TRAJECTORY_POINTS {
                        let u = i as f64 / (TRAJECTORY_POINTS - 1) as f64;
                        let k = seg.start + (u * (seg.len() - 1) as f64).round() as usize;
                        for (ch, v) in sample(*story, k).into_iter().enumerate() {
                            if let Some(v) = v {
                                values[ch][i].push(v);
                            }
                        }
                    }
                }
            }
            let (mean_d, std_d) = mean_std(&durations);
            let stats: Vec<Vec<(Option<f64>, Option<f64>)>> = values
                .iter()
                .map(|ch| ch.iter().map(|v| mean_std(v)).collect())
                .collect();
            PatternTrajectory {
                pattern,
                segments: durations.len(),
                frames: (durations.iter().sum::<f64>() * rate_hz).round() as usize,
                mean_duration_s: mean_d.unwrap_or(0.0),
                std_duration_s: std_d.unwrap_or(0.0),
                channels: channels.iter().map(|s| s.to_string()).collect(),
                mean: stats
                    .iter()
                    .map(|ch| ch.iter().map(|s| s.0).collect())
                    .collect(),
                std: stats
                    .iter()
                    .map(|ch| ch.iter().map(|s| s.1).collect())
                    .collect(),
            }
        })
        .collect()
}

/// Fig. 7: θ, φ, ψ of every gesture pattern.
pub(crate) fn gesture_trajectories(
    stories: &[&StoryData],
    labels: &[StoryLabels],
    m: usize,
) -> Vec<PatternTrajectory> {
    let segs: Vec<(usize, Vec<crate::hmm::Segment>)> = labels
        .iter()
        .enumerate()
        .map(|(i, l)| (i, l.gesture_segments.clone()))
        .collect();
    let rate = stories.first().map_or(30.0, |s| s.gesture_rate_hz());
    trajectories(
        m,
        &["theta_deg", "phi_deg", "psi_deg"],
        rate,
        &segs,
        |s, k| {
            let e = stories[s].angles.deg[k];
            e.iter().map(|v| Some(*v)).collect()
        },
    )
}

/// Fig. 9: F0 (Hz, voiced frames) and intensity (dB minus the speaker's mean, floored
/// [`TRAJECTORY_INTENSITY_FLOOR_DB`] below it) of every prosody pattern.
pub(crate) fn prosody_trajectories(
    stories: &[&StoryData],
    labels: &[StoryLabels],
    m: usize,
    stats: &ProsodyStats,
) -> Vec<PatternTrajectory> {
    let segs: Vec<(usize, Vec<crate::hmm::Segment>)> = labels
        .iter()
        .enumerate()
        .map(|(i, l)| (i, l.prosody_segments.clone()))
        .collect();
    let mean_db = stats.intensity_mean_db.unwrap_or(0.0);
    trajectories(
        m,
        &["pitch_hz", "intensity_db"],
        PROSODY_RATE_HZ,
        &segs,
        |s, k| {
            let p = &stories[s].prosody;
            let f0 = p.f0_hz[k];
            vec![
                (f0 > 0.0 && p.active[k]).then_some(f0),
                Some((p.intensity_db[k] - mean_db).max(-TRAJECTORY_INTENSITY_FLOOR_DB)),
            ]
        },
    )
}
