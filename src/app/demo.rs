//! The built-in demo workspace: on first launch, a small synthetic speaker ([`crate::corpus::synthetic`]:
//! three stories of 45 s with 320×240 stereo video in H.264) is generated into the user's data folder and
//! opened; the workbench then analyses it in the background. Later launches reopen it.
//!
//! The data folder is `$HEADGESTURE_DATA_DIR` when set (tests, scripts), else the platform's data
//! directory from the `directories` crate (Linux: `~/.local/share/headgesture`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::corpus::synthetic::{self, SynthParams, VoiceKind};
use crate::progress::Control;
use crate::video::Codec;

use super::workspace::{AnglesSource, TrackedAngles, WorkspaceFile};

/// The user's data folder for headgesture.
pub fn data_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("HEADGESTURE_DATA_DIR") {
        return PathBuf::from(d);
    }
    directories::ProjectDirs::from("org", "headgesture", "headgesture")
        .map(|p| p.data_dir().to_path_buf())
        .unwrap_or_else(|| PathBuf::from(".headgesture"))
}

/// Where the demo workspace lives.
pub fn workspace_path() -> PathBuf {
    data_dir().join("demo").join("workspace.json")
}

/// The demo speaker's parameters: small enough to generate in well under a minute.
pub fn synth_params() -> SynthParams {
    SynthParams {
        stories: 3,
        story_seconds: 45.0,
        seed: 2008,
        size: [320, 240],
        video: crate::video::ffmpeg_available(),
        voice: VoiceKind::Male,
        codec: Codec::H264 { crf: 18 },
        ..SynthParams::default()
    }
}

/// Generates the demo corpus next to `workspace` and returns the workspace document for it. The
/// stereo stories' angles are the speaker's true angles until the tracker runs (the Tracking panel says so).
pub fn generate(
    workspace: &Path,
    params: &SynthParams,
    ctl: Control,
) -> anyhow::Result<WorkspaceFile> {
    let dir = workspace.parent().unwrap_or(Path::new("."));
    let corpus_dir = dir.join("corpus");
    let report = synthetic::synthesize(&corpus_dir, params, ctl)
        .with_context(|| format!("generating the demo speaker in {}", corpus_dir.display()))?;
    let mut tracked = BTreeMap::new();
    if params.video {
        for s in &report.stories {
            tracked.insert(
                s.id.clone(),
                TrackedAngles {
                    path: format!("corpus/truth/{}/angles.csv", s.id),
                    source: AnglesSource::GroundTruth,
                    lost_frames: Vec::new(),
                },
            );
        }
    }
    let mut file = WorkspaceFile {
        corpus: Some("corpus/corpus.json".into()),
        tracked,
        ..WorkspaceFile::default()
    };
    // The synthetic speaker planted 5 gesture and 5 prosody patterns; the analyst still chooses M.
    // Narrower sweeps and fewer restarts than `headgesture analyze` (a new workspace's defaults), so
    // that the first launch fills every panel within a minute.
    file.params.stage1.m_max = 8;
    file.params.stage1.restarts = 3;
    file.params.stage2.m_max = 10;
    // Test synthesis on the test story's speech by default.
    if let Some(test) = report
        .stories
        .iter()
        .find(|s| s.split == crate::corpus::Split::Test)
    {
        file.synthesis_wav = Some(format!("corpus/{}/audio.wav", test.id));
    }
    // A workspace already there (its corpus was deleted, say) keeps the user's parameters, labels and
    // splits: only the corpus was made again. One that cannot be read is moved aside, not replaced.
    if workspace.exists() {
        match WorkspaceFile::load(workspace) {
            Ok(existing) => return Ok(existing),
            Err(_) => {
                crate::fsutil::move_aside_unreadable(workspace)?;
            }
        }
    }
    file.save(workspace)?;
    Ok(file)
}

/// True when the demo workspace and its corpus exist.
pub fn exists(workspace: &Path) -> bool {
    workspace.exists()
        && workspace
            .parent()
            .is_some_and(|d| d.join("corpus").join("corpus.json").exists())
}
