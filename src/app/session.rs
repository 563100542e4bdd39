//! What the workbench has loaded from the workspace's corpus: the check report, and per story its speech
//! (with a waveform envelope), head angles, prosody stream and video files. Loading runs as background
//! jobs through the same core functions the CLI uses (`corpus::check_manifest`, `audio::load_wav`,
//! `corpus::import_angles`, `gesture::angles::HeadAngles::read_csv`, `prosody::prosody_features`).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Context as _;

use crate::audio::{self, Audio};
use crate::corpus::import_angles;
use crate::corpus::manifest::{
    CheckOptions, CheckReport, Corpus, CorpusError, Manifest, Motion, Problem, ProblemKind, Split,
    check_manifest,
};
use crate::gesture::angles::HeadAngles;
use crate::progress::Control;
use crate::prosody::{ProsodyFeatures, ProsodyParams, prosody_features};

use super::plots::Envelope;
use super::workspace::{AnglesSource, WorkspaceFile};

/// A story's head angles and where they came from.
pub struct AnglesData {
    pub angles: HeadAngles,
    /// For the UI: "angles CSV (talking_heads)", "tracked", "true angles (synthetic speaker)".
    pub source: String,
    pub lost: Vec<bool>,
    /// Per frame, what the tracker saw in the left view (from the details CSV `headgesture track`
    /// writes next to the angles); empty when there is none.
    pub overlay: Vec<Option<TrackOverlay>>,
}

/// The tracker's face ellipse and tracked points of one frame, in left-image pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackOverlay {
    /// Centre x, centre y, semi-axes a, b, angle (degrees).
    pub ellipse: Option<[f32; 5]>,
    pub points: Vec<[f32; 2]>,
}

/// Lost frames and overlays from a tracker details CSV (`<story>.frames.csv`, written by
/// `headgesture track`; columns by name, see `vision::run::DETAILS_HEADER`).
pub fn read_track_details(
    path: &Path,
    frames: usize,
) -> anyhow::Result<(Vec<bool>, Vec<Option<TrackOverlay>>)> {
    use anyhow::Context;
    let text = crate::fsutil::read_to_string(path)?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .with_context(|| format!("{}: empty file", path.display()))?
        .split(',')
        .collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .with_context(|| format!("{}: no `{name}` column", path.display()))
    };
    let (c_frame, c_quality, c_points) = (col("frame")?, col("quality")?, col("points")?);
    let c_ellipse = [
        col("ellipse_cx")?,
        col("ellipse_cy")?,
        col("ellipse_a")?,
        col("ellipse_b")?,
        col("ellipse_angle_deg")?,
    ];
    let mut lost = vec![false; frames];
    let mut overlay = vec![None; frames];
    for (i, line) in lines.enumerate() {
        let row = i + 2;
        let cells: Vec<&str> = line.split(',').collect();
        let cell = |c: usize| {
            cells
                .get(c)
                .copied()
                .with_context(|| format!("{}: line {row}: too few columns", path.display()))
        };
        let k: usize = cell(c_frame)?
            .trim()
            .parse()
            .with_context(|| format!("{}: line {row}: bad frame number", path.display()))?;
        if k >= frames {
            continue;
        }
        lost[k] = matches!(cell(c_quality)?.trim(), "no_face" | "too_few_points");
        let mut e = [0f32; 5];
        let mut has_ellipse = true;
        for (v, &c) in e.iter_mut().zip(&c_ellipse) {
            match cell(c)?.trim().parse::<f32>() {
                Ok(x) if x.is_finite() => *v = x,
                _ => has_ellipse = false,
            }
        }
        let points = cell(c_points)?
            .split(';')
            .filter_map(|p| {
                let mut it = p.split_whitespace().map(|v| v.parse::<f32>());
                match (it.next(), it.next()) {
                    (Some(Ok(x)), Some(Ok(y))) => Some([x, y]),
                    _ => None,
                }
            })
            .collect();
        overlay[k] = Some(TrackOverlay {
            ellipse: has_ellipse.then_some(e),
            points,
        });
    }
    Ok((lost, overlay))
}

/// The video files of a story.
#[derive(Debug, Clone)]
pub struct VideoFiles {
    pub left: PathBuf,
    /// The right view of a stereo pair.
    pub right: Option<PathBuf>,
    pub rate_hz: f64,
}

pub struct StoryData {
    pub id: String,
    pub manifest_split: Split,
    pub audio_path: PathBuf,
    pub audio: Arc<Audio>,
    pub waveform: Arc<Envelope>,
    pub motion_kind: &'static str,
    pub angles: Option<Arc<AnglesData>>,
    /// Why there are no angles (e.g. "not tracked yet").
    pub angles_note: Option<String>,
    /// Length and content hash of the speech file and of the angle file read (an imported angles
    /// file, the workspace's tracked angles or the corpus's `tracked/` file), so that a re-recorded or
    /// re-tracked file makes a saved model stale. They stand for the files in the model's fingerprint,
    /// which names no path: a "Save as" into another folder rewrites the paths, not the inputs. Each
    /// is taken before and after its file is read, and a file that changed in between is not loaded
    /// ([`unchanged_since`]), so a stamp is that of the bytes analysed.
    pub stamps: Vec<String>,
    pub prosody: Option<Arc<ProsodyFeatures>>,
    pub video: Option<VideoFiles>,
    pub truth_dir: Option<PathBuf>,
}

impl StoryData {
    pub fn duration_s(&self) -> f64 {
        self.audio.duration_s()
    }
}

/// The loaded corpus.
#[derive(Default)]
pub struct Session {
    pub corpus_path: Option<PathBuf>,
    pub report: Option<CheckReport>,
    pub manifest: Option<Manifest>,
    pub stories: Vec<StoryData>,
    /// Bumped on every (re)load: results of jobs started for an older load are dropped.
    pub generation: u64,
    /// A reason the corpus could not be read at all.
    pub load_error: Option<String>,
}

impl Session {
    pub fn story(&self, id: &str) -> Option<&StoryData> {
        self.stories.iter().find(|s| s.id == id)
    }

    pub fn story_mut(&mut self, id: &str) -> Option<&mut StoryData> {
        self.stories.iter_mut().find(|s| s.id == id)
    }

    pub fn index_of(&self, id: &str) -> Option<usize> {
        self.stories.iter().position(|s| s.id == id)
    }

    /// The split in effect: the workspace's choice, else the manifest's.
    pub fn split_of(&self, ws: &WorkspaceFile, id: &str) -> Split {
        ws.params.splits.get(id).copied().unwrap_or_else(|| {
            self.story(id)
                .map(|s| s.manifest_split)
                .unwrap_or(Split::Train)
        })
    }

    pub fn total_duration_s(&self) -> f64 {
        self.stories.iter().map(StoryData::duration_s).sum()
    }
}

/// Checks the manifest and loads every story without problems (speech, angles, video paths). Stories the
/// check found problems with are left out; the report lists why.
pub fn load(
    corpus_path: &Path,
    ws: &WorkspaceFile,
    ws_dir: &Path,
    ctl: Control,
) -> anyhow::Result<Session> {
    ctl.report("checking the corpus", 0, 1);
    let mut report = check_manifest(corpus_path, CheckOptions::default());
    ctl.check()?;
    // An unreadable or invalid manifest is not an error here: the report lists why.
    let manifest: Option<Manifest> = crate::fsutil::read_to_string(corpus_path)
        .ok()
        .and_then(|text| serde_json::from_str(&text).ok());
    let dir = match corpus_path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut stories = Vec::new();
    // For the tracked angles of video stories (`tracked/<story>.csv`, as `headgesture track --corpus`
    // writes them), read the way the CLI's analysis reads them.
    let corpus = manifest.as_ref().map(|m| Corpus {
        path: corpus_path.to_path_buf(),
        dir: dir.clone(),
        manifest: m.clone(),
        report: report.clone(),
    });
    if let Some(m) = &manifest {
        let n = m.stories.len() as u64;
        for (i, s) in m.stories.iter().enumerate() {
            ctl.report("loading stories", i as u64, n);
            ctl.check()?;
            let broken = report
                .problems
                .iter()
                .any(|p| p.story.as_deref() == Some(&s.id));
            if broken {
                continue;
            }
            // A story that still cannot be loaded (its speech changed since the check, say) is left
            // out and listed with the check's problems, as a broken story is.
            match load_story(&dir, s, ws, ws_dir, corpus.as_ref()) {
                Ok(story) => stories.push(story),
                Err(e) => {
                    report.ok = false;
                    report.problems.push(Problem {
                        kind: ProblemKind::UnreadableFile,
                        story: Some(s.id.clone()),
                        file: None,
                        message: format!("{e:#}"),
                    });
                }
            }
        }
        ctl.report("loading stories", n, n);
    }
    Ok(Session {
        corpus_path: Some(corpus_path.to_path_buf()),
        report: Some(report),
        manifest,
        stories,
        generation: 0,
        load_error: None,
    })
}

fn load_story(
    dir: &Path,
    s: &crate::corpus::Story,
    ws: &WorkspaceFile,
    ws_dir: &Path,
    corpus: Option<&Corpus>,
) -> anyhow::Result<StoryData> {
    let audio_path = dir.join(&s.audio);
    let before = file_stamp(&audio_path);
    let audio = audio::load_wav(&audio_path)?;
    let audio_stamp = unchanged_since(&audio_path, before)?;
    let waveform = Arc::new(Envelope::new(&audio.samples, audio.sample_rate_hz as f64));
    let video = match &s.motion {
        Motion::Angles { .. } => None,
        Motion::Stereo {
            left,
            right,
            rate_hz,
            ..
        } => Some(VideoFiles {
            left: dir.join(left),
            right: Some(dir.join(right)),
            rate_hz: rate_hz.unwrap_or(crate::time::GESTURE_RATE_HZ),
        }),
        Motion::Video { path, rate_hz, .. } => Some(VideoFiles {
            left: dir.join(path),
            right: None,
            rate_hz: rate_hz.unwrap_or(crate::time::GESTURE_RATE_HZ),
        }),
    };
    // Angles that cannot be read leave this story waiting for its angles, with the reason, and do
    // not stop the other stories from loading.
    let mut stamps = vec![audio_stamp.unwrap_or_default()];
    let (angles, angles_note, angles_stamp) = match story_angles(dir, s, ws, ws_dir, corpus) {
        Ok(found) => found,
        Err(e) => (
            None,
            Some(format!("its head angles could not be read: {e:#}")),
            None,
        ),
    };
    stamps.extend(angles_stamp);
    Ok(StoryData {
        id: s.id.clone(),
        manifest_split: s.split,
        audio_path,
        audio: Arc::new(audio),
        waveform,
        motion_kind: s.motion.kind(),
        angles,
        angles_note,
        stamps,
        prosody: None,
        video,
        truth_dir: s.truth.as_ref().map(|t| dir.join(t)),
    })
}

type FoundAngles = (Option<Arc<AnglesData>>, Option<String>, Option<String>);

/// A story's head angles, or why there are none (a note), and the stamp of the angle file read.
fn story_angles(
    dir: &Path,
    s: &crate::corpus::Story,
    ws: &WorkspaceFile,
    ws_dir: &Path,
    corpus: Option<&Corpus>,
) -> anyhow::Result<FoundAngles> {
    let mut angles = None;
    let mut angles_note = None;
    let mut angles_stamp = None;
    if let Motion::Angles { path, format, .. } = &s.motion {
        let path = dir.join(path);
        let before = file_stamp(&path);
        let imported = import_angles(&path, *format)?;
        angles_stamp = unchanged_since(&path, before)?;
        let lost = vec![false; imported.angles.len()];
        angles = Some(Arc::new(AnglesData {
            angles: imported.angles,
            source: format!("angles CSV ({})", format.name()),
            lost,
            overlay: Vec::new(),
        }));
    }
    if angles.is_none() {
        match ws.tracked.get(&s.id) {
            Some(t) => {
                let path = ws_dir.join(&t.path);
                let before = file_stamp(&path);
                let a = HeadAngles::read_csv(&path).with_context(|| {
                    format!(
                        "the workspace's tracked angles of `{}` (`tracked.{}.path`)",
                        s.id, s.id
                    )
                })?;
                angles_stamp = unchanged_since(&path, before)?;
                let mut lost = vec![false; a.len()];
                for &k in &t.lost_frames {
                    if k < lost.len() {
                        lost[k] = true;
                    }
                }
                let source = match t.source {
                    AnglesSource::Tracker => "tracked from the video".to_owned(),
                    AnglesSource::GroundTruth => {
                        "true angles of the synthetic speaker (not tracked)".to_owned()
                    }
                };
                angles = Some(Arc::new(AnglesData {
                    angles: a,
                    source,
                    lost,
                    overlay: Vec::new(),
                }));
            }
            None => {
                match corpus.map(|c| (c, file_stamp(&c.tracked_angles_path(s)), c.load_angles(s))) {
                    Some((c, before, Ok(imported))) => {
                        let path = c.tracked_angles_path(s);
                        let n = imported.angles.len();
                        let details = c.tracked_details_path(s);
                        let (lost, overlay) = if details.is_file() {
                            read_track_details(&details, n)?
                        } else {
                            (vec![false; n], Vec::new())
                        };
                        angles_stamp = unchanged_since(&path, before)?;
                        angles = Some(Arc::new(AnglesData {
                            angles: imported.angles,
                            source: format!(
                                "tracked from the video ({})",
                                path.strip_prefix(dir).unwrap_or(&path).display()
                            ),
                            lost,
                            overlay,
                        }));
                    }
                    Some((
                        _,
                        _,
                        Err(
                            e @ (CorpusError::StaleTracking { .. }
                            | CorpusError::TrackedFromOtherEntry { .. }
                            | CorpusError::TrackingRecord { .. }),
                        ),
                    )) => angles_note = Some(e.to_string()),
                    Some((_, _, Err(CorpusError::NotTracked { .. }))) | None => {
                        angles_note = Some(format!(
                            "not tracked yet (Tracking panel: ▶ Track this story; or \
                             `headgesture track --corpus {}`)",
                            corpus
                                .map(|c| c.path.display().to_string())
                                .unwrap_or_else(|| "corpus.json".into())
                        ))
                    }
                    Some((_, _, Err(e))) => return Err(e.into()),
                }
            }
        }
    }
    Ok((angles, angles_note, angles_stamp))
}

/// The §2.2 prosody stream of one story's speech.
pub fn story_prosody(
    audio: &Audio,
    params: &ProsodyParams,
    ctl: Control,
) -> anyhow::Result<ProsodyFeatures> {
    Ok(prosody_features(audio, params, &ctl)?)
}

/// The stamp ([`file_stamp`]) of a file just read, taken `before` it was read: an error when the file
/// changed in between (another program was writing it), since its stamp would then not be that of the
/// bytes analysed, and a model trained on them would later be taken for one of the new file.
fn unchanged_since(path: &Path, before: Option<String>) -> anyhow::Result<Option<String>> {
    let after = file_stamp(path);
    if after != before {
        anyhow::bail!(
            "{} changed while it was being read (is another program writing it?); \
             open the corpus again when it is complete",
            path.display()
        );
    }
    Ok(after)
}

/// `length:hash` of a file's bytes (None when it cannot be read). By content, not by modification
/// time: a corpus copied, cloned or unpacked elsewhere keeps its stamps, and a file written again
/// with other bytes of the same length does not.
fn file_stamp(path: &Path) -> Option<String> {
    let bytes = std::fs::read(path).ok()?;
    Some(format!(
        "{}:{:016x}",
        bytes.len(),
        crate::fsutil::fnv1a64(&bytes)
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_changed_while_it_was_read_is_not_stamped() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("audio.wav");
        std::fs::write(&f, b"first bytes").unwrap();
        let before = file_stamp(&f);
        assert!(before.is_some());
        // Unchanged: the stamp of the bytes read.
        assert_eq!(unchanged_since(&f, before.clone()).unwrap(), before);
        // Rewritten with other bytes of the same length, then removed: both are errors naming it.
        std::fs::write(&f, b"other bytes").unwrap();
        let e = unchanged_since(&f, before.clone()).unwrap_err().to_string();
        assert!(
            e.contains("audio.wav") && e.contains("changed while"),
            "{e}"
        );
        std::fs::remove_file(&f).unwrap();
        assert!(unchanged_since(&f, before).is_err());
        // A file that could be stamped neither time keeps no stamp, as before.
        assert_eq!(unchanged_since(&f, None).unwrap(), None);
    }
}
