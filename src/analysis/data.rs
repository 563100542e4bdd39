//! The feature streams of a corpus, ready for Stage I: f^g (eq. 1) from each story's head angles at the
//! corpus's video rate and f^p (§2.2, eq. 9) from its speech at 100 Hz.
//!
//! **Prosody normalisation is pooled over the training stories.** The paper removes "the mean of all pitch
//! contours over all active utterances" of the speaker, not each file's own mean. So the contours (pitch
//! and intensity, the expensive part) are computed once per story, a first pass gives every training
//! story's own statistics, [`ProsodyStats::pooled`] combines them, and the second pass builds every
//! story's stream — training and test alike — with those pooled statistics. The same statistics are stored
//! in the model and reused for synthesis from new speech ([`prosody_for_speech`]): a test story or a new
//! speaker's speech is centred and scaled by the *training speaker's* statistics, as the paper's synthesis
//! of §4.1.1 uses the features "as described in Section 2.2".
//!
//! Fill noise is seeded per story (`seed + story index`), so stories do not share the same noise.

use serde::{Deserialize, Serialize};

use super::AnalysisError;
use crate::audio::Audio;
use crate::corpus::{Corpus, Split, Story};
use crate::gesture::angles::HeadAngles;
use crate::gesture::gesture_features;
use crate::progress::Control;
use crate::prosody::{ProsodyFeatures, ProsodyParams, ProsodyStats, features_from_contours};
use crate::signal::intensity::to_intensity;
use crate::signal::pitch::to_pitch_ac;

/// One story's streams.
#[derive(Debug, Clone)]
pub struct StoryData {
    pub id: String,
    pub split: Split,
    /// Original head angles (degrees) at `angles.rate_hz`, the ground truth of §5.3.
    pub angles: HeadAngles,
    /// f^g = [θ, φ, ψ, Δθ, Δφ, Δψ] per video frame (eq. 1).
    pub gesture: Vec<[f64; 6]>,
    /// The §2.2 stream (with masks and raw contours), normalised with the pooled training statistics.
    pub prosody: ProsodyFeatures,
    /// The corpus's ground-truth folder for this story, when it has one (the synthetic speaker).
    pub truth_dir: Option<std::path::PathBuf>,
}

impl StoryData {
    /// The gesture (video) frame rate of this story.
    pub fn gesture_rate_hz(&self) -> f64 {
        self.angles.rate_hz
    }

    /// Number of gesture frames.
    pub fn gesture_frames(&self) -> usize {
        self.gesture.len()
    }
}

/// Every story of a corpus with its streams, and the pooled prosody statistics of the training split.
#[derive(Debug, Clone)]
pub struct CorpusData {
    pub speaker: Option<String>,
    pub stories: Vec<StoryData>,
    /// Pooled over the training stories (see the module docs).
    pub prosody_stats: ProsodyStats,
    /// The parameters the prosody streams were made with (`fixed_stats` = `prosody_stats`).
    pub prosody_params: ProsodyParams,
    /// The gesture frame rate shared by all stories.
    pub gesture_rate_hz: f64,
    /// What analyses without error but should be looked at ([`story_warnings`] of every story).
    pub warnings: Vec<String>,
}

impl CorpusData {
    /// The stories of one split.
    pub fn split(&self, split: Split) -> impl Iterator<Item = &StoryData> {
        self.stories.iter().filter(move |s| s.split == split)
    }

    /// The training stories.
    pub fn train(&self) -> Vec<&StoryData> {
        self.split(Split::Train).collect()
    }

    /// A story by id.
    pub fn story(&self, id: &str) -> Option<&StoryData> {
        self.stories.iter().find(|s| s.id == id)
    }
}

/// The contours of one story, computed once.
struct Contours {
    duration_s: f64,
    pitch: crate::signal::pitch::PitchTrack,
    intensity: crate::signal::intensity::IntensityTrack,
}

fn contours(
    audio: &Audio,
    params: &ProsodyParams,
    ctl: &Control,
) -> Result<Contours, AnalysisError> {
    let pitch =
        to_pitch_ac(audio, &params.pitch, ctl).map_err(crate::prosody::ProsodyError::from)?;
    let intensity =
        to_intensity(audio, &params.intensity).map_err(crate::prosody::ProsodyError::from)?;
    Ok(Contours {
        duration_s: audio.duration_s(),
        pitch,
        intensity,
    })
}

fn story_seed(base: u64, index: usize) -> u64 {
    base.wrapping_add(index as u64)
}

/// Loads every story of `corpus` (angles and speech) and builds the streams with prosody statistics
/// pooled over the training stories. Stories are processed in parallel (pitch tracking dominates).
pub fn load_corpus_data(
    corpus: &Corpus,
    prosody: &ProsodyParams,
    ctl: &Control,
) -> Result<CorpusData, AnalysisError> {
    let stories: Vec<&Story> = corpus.manifest.stories.iter().collect();
    if !stories.iter().any(|s| s.split == Split::Train) {
        return Err(AnalysisError::NoTrainingStories {
            corpus: corpus.path.clone(),
        });
    }
    let indexed: Vec<(usize, &Story)> = stories.iter().copied().enumerate().collect();
    let parts = read_stories(corpus, &indexed, ctl, |_, _, angles, audio| {
        Ok((angles, contours(&audio, prosody, ctl)?))
    })?;
    let rate = parts[0].0.rate_hz;
    if let Some((story, (a, _))) = stories
        .iter()
        .zip(&parts)
        .find(|(_, (a, _))| (a.rate_hz - rate).abs() > 1e-6)
    {
        return Err(AnalysisError::MixedRates {
            story: story.id.clone(),
            rate_hz: a.rate_hz,
            expected_hz: rate,
        });
    }

    // Pass 1: each training story's own statistics, pooled.
    let own: Vec<ProsodyFeatures> = stories
        .iter()
        .zip(&parts)
        .enumerate()
        .filter(|(_, (s, _))| s.split == Split::Train)
        .map(|(i, (_, (_, c)))| {
            let p = ProsodyParams {
                fixed_stats: None,
                seed: story_seed(prosody.seed, i),
                ..prosody.clone()
            };
            features_from_contours(c.duration_s, &c.pitch, &c.intensity, &p)
        })
        .collect::<Result<_, _>>()?;
    let pooled = ProsodyStats::pooled(&own);
    let fixed = ProsodyParams {
        fixed_stats: Some(pooled.clone()),
        ..prosody.clone()
    };

    // Pass 2: every story with the pooled statistics.
    let mut out = Vec::with_capacity(parts.len());
    for (i, (story, (angles, c))) in stories.iter().zip(parts).enumerate() {
        let p = ProsodyParams {
            seed: story_seed(prosody.seed, i),
            ..fixed.clone()
        };
        let features = features_from_contours(c.duration_s, &c.pitch, &c.intensity, &p)?;
        out.push(StoryData {
            id: story.id.clone(),
            split: story.split,
            gesture: gesture_features(&angles.deg),
            angles,
            prosody: features,
            truth_dir: story.truth.as_ref().map(|t| corpus.resolve(t)),
        });
    }
    let warnings = out.iter().flat_map(story_warnings).collect();
    Ok(CorpusData {
        speaker: corpus.manifest.speaker.clone(),
        stories: out,
        prosody_stats: pooled,
        prosody_params: fixed,
        gesture_rate_hz: rate,
        warnings,
    })
}

/// Below this share of voiced 10 ms frames a story's pitch stream is mostly fill noise.
pub const MIN_VOICED_SHARE: f64 = 0.01;
/// Below this standard deviation (degrees) on every axis the head does not move.
pub const MIN_ANGLE_STD_DEG: f64 = 0.05;

/// What in one story's streams analyses without error but deserves a look: speech with no voiced or
/// no loud frame (the prosody stream is then the fill noise of §2.2, which is right for a listener's
/// story but wrong for a muted or mis-chosen file), or a head that does not move.
pub fn story_warnings(story: &StoryData) -> Vec<String> {
    let mut out: Vec<String> = speech_warning(&story.prosody)
        .map(|w| format!("story `{}`: {w}", story.id))
        .into_iter()
        .collect();
    if story.angles.deg.len() > 1
        && crate::metrics::axis_std(&story.angles.deg)
            .iter()
            .all(|&sd| sd < MIN_ANGLE_STD_DEG)
    {
        out.push(format!(
            "story `{}`: the head angles vary by less than {MIN_ANGLE_STD_DEG}° (standard \
             deviation) on every axis: there is no gesture in it to learn",
            story.id
        ));
    }
    out
}

/// What in the prosody stream of one speech analyses or synthesizes without error but deserves a
/// look: no utterance, no voiced frame, or hardly any (the stream is then the fill noise of §2.2). In
/// words, for after the speech's name.
pub fn speech_warning(p: &ProsodyFeatures) -> Option<String> {
    let voiced = p.voiced_fraction();
    Some(if !p.is_empty() && p.utterances.is_empty() {
        format!(
            "no speech found (no stretch is loud enough, with voiced frames, to count as an \
             utterance{}), so its whole prosody stream is fill noise (right for a listener who does \
             not speak; otherwise check the audio file)",
            if voiced == 0.0 {
                ", and no frame is voiced"
            } else {
                ""
            }
        )
    } else if voiced == 0.0 {
        "no voiced frame in its speech, so its pitch stream is fill noise (check the pitch floor \
         and ceiling, or the audio file)"
            .to_owned()
    } else if voiced < MIN_VOICED_SHARE {
        format!(
            "only {:.2} % of its 10 ms frames are voiced, so its pitch stream is mostly fill noise",
            100.0 * voiced
        )
    } else {
        return None;
    })
}

/// The prosody stream of new speech normalised with a model's statistics (§4.1.1): `params` are the
/// model's prosody parameters (their `fixed_stats` are the training speaker's); `seed` seeds the fill
/// noise.
pub fn prosody_for_speech(
    audio: &Audio,
    params: &ProsodyParams,
    seed: u64,
    ctl: &Control,
) -> Result<ProsodyFeatures, AnalysisError> {
    let c = contours(audio, params, ctl)?;
    let p = ProsodyParams {
        seed,
        ..params.clone()
    };
    Ok(features_from_contours(
        c.duration_s,
        &c.pitch,
        &c.intensity,
        &p,
    )?)
}

/// Loads the stories of one split with a model's prosody parameters (their `fixed_stats` are the
/// training speaker's): the evaluation's view of a corpus, also when the corpus is another speaker's.
pub fn load_split(
    corpus: &Corpus,
    split: Split,
    model_prosody: &ProsodyParams,
    ctl: &Control,
) -> Result<Vec<StoryData>, AnalysisError> {
    let stories: Vec<(usize, &Story)> = corpus
        .manifest
        .stories
        .iter()
        .enumerate()
        .filter(|(_, s)| s.split == split)
        .collect();
    if stories.is_empty() {
        return Err(AnalysisError::NoStoriesInSplit {
            split: match split {
                Split::Train => "train",
                Split::Test => "test",
            },
        });
    }
    read_stories(corpus, &stories, ctl, |i, story, angles, audio| {
        let prosody = prosody_for_speech(
            &audio,
            model_prosody,
            story_seed(model_prosody.seed, i),
            ctl,
        )?;
        Ok(StoryData {
            id: story.id.clone(),
            split: story.split,
            gesture: gesture_features(&angles.deg),
            angles,
            prosody,
            truth_dir: story.truth.as_ref().map(|t| corpus.resolve(t)),
        })
    })
}

/// Reads the angles and audio of `stories` (manifest index, story) in parallel with progress, checks
/// the angles are long enough and maps each with `f`.
fn read_stories<T: Send>(
    corpus: &Corpus,
    stories: &[(usize, &Story)],
    ctl: &Control,
    f: impl Fn(usize, &Story, HeadAngles, Audio) -> Result<T, AnalysisError> + Sync,
) -> Result<Vec<T>, AnalysisError> {
    use rayon::prelude::*;
    let stage = "reading stories (angles, pitch, intensity)";
    let total = stories.len() as u64;
    let done = std::sync::atomic::AtomicU64::new(0);
    ctl.report(stage, 0, total);
    stories
        .par_iter()
        .map(|&(i, story)| {
            ctl.check()?;
            let angles = corpus.load_angles(story)?.angles;
            if angles.len() < 2 {
                return Err(AnalysisError::StoryTooShort {
                    story: story.id.clone(),
                    frames: angles.len(),
                });
            }
            let audio = corpus.load_audio(story)?;
            let out = f(i, story, angles, audio)?;
            let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            ctl.report(stage, d, total);
            Ok(out)
        })
        .collect()
}

/// Serializable summary of a story used for training (kept in the model).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StoryInfo {
    pub id: String,
    pub gesture_frames: usize,
    pub prosody_frames: usize,
    pub duration_s: f64,
}

impl From<&StoryData> for StoryInfo {
    fn from(s: &StoryData) -> Self {
        Self {
            id: s.id.clone(),
            gesture_frames: s.gesture.len(),
            prosody_frames: s.prosody.len(),
            duration_s: s.angles.duration_s(),
        }
    }
}
