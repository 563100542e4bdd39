//! Builds a manifest from folders laid out like `../shared/data/talking_heads`: one folder per clip, named
//! `<speaker>_clip<N>[_suffix]` (e.g. `andrew_clip_1`, `feifeili_clip2_short`), each with `audio.wav`,
//! `head_pose.csv` (the [`AngleFormat::TalkingHeads`] importer) and usually `video.mp4`.
//!
//! Split rule (the paper's §5.1 holds one story of a speaker out for testing): for every speaker with two or
//! more clips, the clip with the highest number is the test story and the others train; a speaker with one
//! clip only trains. `test_ids` overrides the rule: exactly those clips are tested.

use std::path::{Path, PathBuf};

use crate::corpus::import::AngleFormat;
use crate::corpus::manifest::{Manifest, Motion, Split, Story};

/// Which file of a clip becomes the story's motion source.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ClipSource {
    /// `head_pose.csv` through the talking_heads importer.
    #[default]
    Angles,
    /// `video.mp4` as a monocular video (to be tracked).
    Video,
}

#[derive(Debug, Clone, Default)]
pub struct TalkingHeadsOptions {
    /// Keep only the clips of this speaker (folder name before `_clip`).
    pub speaker: Option<String>,
    /// Clip ids to put in the test split instead of the rule.
    pub test_ids: Vec<String>,
    pub source: ClipSource,
}

#[derive(Debug, thiserror::Error)]
pub enum TalkingHeadsError {
    #[error("cannot list {}: {source}", dir.display())]
    List {
        dir: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: no clip folders (a folder with audio.wav and head_pose.csv){}", dir.display(),
        speaker.as_ref().map(|s| format!(" for speaker `{s}`")).unwrap_or_default())]
    NoClips {
        dir: PathBuf,
        speaker: Option<String>,
    },
    #[error("the test clip `{0}` (--test) is not one of the clips found")]
    UnknownTestId(String),
    #[error("{}: clip `{clip}` has no {file}", dir.display())]
    MissingVideo {
        dir: PathBuf,
        clip: String,
        file: &'static str,
    },
}

/// Whether the folder `p` is a clip: it holds audio.wav and head_pose.csv.
pub fn is_clip_folder(p: &Path) -> bool {
    p.join("audio.wav").is_file() && p.join("head_pose.csv").is_file()
}

/// The clip files under `dir`, in every clip folder there (also those a manifest leaves out, by speaker
/// or as incomplete), each labelled: each folder's audio.wav, head_pose.csv and video.mp4. What a
/// manifest written from `dir` must never replace.
pub fn clip_files(dir: &Path) -> Vec<(String, PathBuf)> {
    let mut v = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return v;
    };
    for e in entries.flatten() {
        let clip = e.path();
        if !clip.is_dir() {
            continue;
        }
        let name = e.file_name().to_string_lossy().into_owned();
        for f in ["audio.wav", "head_pose.csv", "video.mp4"] {
            v.push((
                format!("clip `{name}` {f} of {}", dir.display()),
                clip.join(f),
            ));
        }
    }
    v
}

/// The speaker and clip number of a folder name such as `andrew_clip_1` or `feifeili_clip2_short`.
pub fn parse_clip_name(name: &str) -> (String, Option<u32>) {
    match name.find("_clip") {
        Some(i) => {
            let rest = name[i + 5..].trim_start_matches('_');
            let digits: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
            (name[..i].to_owned(), digits.parse().ok())
        }
        None => (name.to_owned(), None),
    }
}

/// The folders of `dir` that look like clips but are skipped by [`manifest_from_talking_heads`], with
/// the file each lacks: a folder holding some of `audio.wav`, `head_pose.csv` and `video.mp4`, but not
/// both of the first two. Sorted by path.
pub fn incomplete_clips(dir: &Path) -> Vec<(PathBuf, &'static str)> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut out: Vec<(PathBuf, &'static str)> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_dir())
        .filter_map(|p| {
            let has = |f: &str| p.join(f).is_file();
            let missing = match (has("audio.wav"), has("head_pose.csv")) {
                (true, true) => return None,
                (false, false) if !has("video.mp4") => return None,
                (false, false) => "audio.wav and head_pose.csv",
                (false, true) => "audio.wav",
                (true, false) => "head_pose.csv",
            };
            Some((p, missing))
        })
        .collect();
    out.sort();
    out
}

/// Scans `dir` and builds the manifest that `out_manifest` will hold (paths relative to its folder).
pub fn manifest_from_talking_heads(
    dir: &Path,
    out_manifest: &Path,
    opts: &TalkingHeadsOptions,
) -> Result<Manifest, TalkingHeadsError> {
    let entries = std::fs::read_dir(dir).map_err(|source| TalkingHeadsError::List {
        dir: dir.to_path_buf(),
        source,
    })?;
    let mut clips: Vec<(String, String, Option<u32>, PathBuf)> = Vec::new();
    for e in entries.flatten() {
        let p = e.path();
        if !p.is_dir() || !is_clip_folder(&p) {
            continue;
        }
        let name = e.file_name().to_string_lossy().into_owned();
        let (speaker, number) = parse_clip_name(&name);
        if opts.speaker.as_ref().is_some_and(|s| *s != speaker) {
            continue;
        }
        clips.push((name, speaker, number, p));
    }
    if clips.is_empty() {
        return Err(TalkingHeadsError::NoClips {
            dir: dir.to_path_buf(),
            speaker: opts.speaker.clone(),
        });
    }
    clips.sort_by(|a, b| (&a.1, a.2, &a.0).cmp(&(&b.1, b.2, &b.0)));
    for t in &opts.test_ids {
        if !clips.iter().any(|c| c.0 == *t) {
            return Err(TalkingHeadsError::UnknownTestId(t.clone()));
        }
    }
    let out_dir = match out_manifest.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut stories = Vec::new();
    for (name, speaker, _, p) in &clips {
        let split = if opts.test_ids.is_empty() {
            let same: Vec<_> = clips.iter().filter(|c| c.1 == *speaker).collect();
            let last = same.last().map(|c| c.0 == *name).unwrap_or(false);
            if same.len() >= 2 && last {
                Split::Test
            } else {
                Split::Train
            }
        } else if opts.test_ids.contains(name) {
            Split::Test
        } else {
            Split::Train
        };
        let rel = |f: &str| {
            relative_path(&out_dir, &p.join(f))
                .to_string_lossy()
                .into_owned()
        };
        let motion = match opts.source {
            ClipSource::Angles => Motion::Angles {
                path: rel("head_pose.csv"),
                format: AngleFormat::TalkingHeads,
                rate_hz: None,
            },
            ClipSource::Video => {
                if !p.join("video.mp4").is_file() {
                    return Err(TalkingHeadsError::MissingVideo {
                        dir: dir.to_path_buf(),
                        clip: name.clone(),
                        file: "video.mp4",
                    });
                }
                Motion::Video {
                    path: rel("video.mp4"),
                    intrinsics: None,
                    rate_hz: None,
                }
            }
        };
        stories.push(Story {
            id: name.clone(),
            split,
            audio: rel("audio.wav"),
            motion,
            truth: None,
        });
    }
    let speakers: Vec<&str> = {
        let mut v: Vec<&str> = clips.iter().map(|c| c.1.as_str()).collect();
        v.dedup();
        v
    };
    let mut m = Manifest::new(Some(speakers.join("+")), stories);
    m.description = Some(format!(
        "built by `headgesture corpus from-talking-heads` from {}",
        dir.display()
    ));
    Ok(m)
}

/// `target` relative to the folder `base`, as the kernel will resolve it from `base`: `base` is
/// [`fsutil::resolved_path`](crate::fsutil::resolved_path) and `target`
/// [`fsutil::resolved_file`](crate::fsutil::resolved_file) (its folder resolved, its name kept, so a file
/// that is a symlink, e.g. into a git-annex store, is named by its link). Absolute when they share no
/// root.
pub fn relative_path(base: &Path, target: &Path) -> PathBuf {
    let b = crate::fsutil::resolved_path(base);
    let t = crate::fsutil::resolved_file(target);
    let bc: Vec<_> = b.components().collect();
    let tc: Vec<_> = t.components().collect();
    let common = bc.iter().zip(&tc).take_while(|(x, y)| x == y).count();
    if common == 0 {
        return t;
    }
    let mut out = PathBuf::new();
    for _ in common..bc.len() {
        out.push("..");
    }
    for c in &tc[common..] {
        out.push(c.as_os_str());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clip_names() {
        assert_eq!(parse_clip_name("andrew_clip_1"), ("andrew".into(), Some(1)));
        assert_eq!(
            parse_clip_name("feifeili_clip2_short"),
            ("feifeili".into(), Some(2))
        );
        assert_eq!(parse_clip_name("other"), ("other".into(), None));
    }

    #[cfg(unix)]
    #[test]
    fn a_relative_path_from_a_symlinked_folder_reaches_the_target() {
        let d = tempfile::tempdir().unwrap();
        let target = d.path().join("data/x/audio.wav");
        std::fs::create_dir_all(target.parent().unwrap()).unwrap();
        std::fs::write(&target, b"x").unwrap();
        std::fs::create_dir_all(d.path().join("a/b/c")).unwrap();
        let link = d.path().join("link");
        std::os::unix::fs::symlink(d.path().join("a/b/c"), &link).unwrap();
        // Lexically `link/../data/x/audio.wav`; the kernel resolves `..` from a/b/c, so that misses.
        let rel = relative_path(&link, &target);
        assert!(
            crate::fsutil::same_file(&link.join(&rel), &target),
            "{}",
            rel.display()
        );
        // A folder still to be made under the link: right once it exists.
        let base = link.join("new/folder");
        let rel = relative_path(&base, &target);
        std::fs::create_dir_all(&base).unwrap();
        assert!(
            crate::fsutil::same_file(&base.join(&rel), &target),
            "{}",
            rel.display()
        );
    }

    #[cfg(unix)]
    #[test]
    fn a_symlinked_file_keeps_its_name_and_dotdot_follows_the_kernel() {
        let d = tempfile::tempdir().unwrap();
        let root = std::fs::canonicalize(d.path()).unwrap();
        // A clip whose audio is a link into a content store: the manifest names the link.
        std::fs::create_dir_all(root.join("store")).unwrap();
        std::fs::write(root.join("store/9f55"), b"sound").unwrap();
        std::fs::create_dir_all(root.join("th/clip")).unwrap();
        std::os::unix::fs::symlink(root.join("store/9f55"), root.join("th/clip/audio.wav"))
            .unwrap();
        std::fs::create_dir_all(root.join("out")).unwrap();
        assert_eq!(
            relative_path(&root.join("out"), &root.join("th/clip/audio.wav")),
            PathBuf::from("../th/clip/audio.wav")
        );
        // `lnk/../thC` is deep/thC for the kernel (lnk -> deep/a), not thC.
        std::fs::create_dir_all(root.join("deep/a")).unwrap();
        std::fs::create_dir_all(root.join("deep/thC/clip")).unwrap();
        std::fs::create_dir_all(root.join("thC/clip")).unwrap();
        std::os::unix::fs::symlink(root.join("deep/a"), root.join("lnk")).unwrap();
        let target = root.join("lnk/../thC/clip/audio.wav");
        std::fs::write(root.join("deep/thC/clip/audio.wav"), b"the scanned one").unwrap();
        std::fs::write(root.join("thC/clip/audio.wav"), b"another recording").unwrap();
        let rel = relative_path(&root.join("out"), &target);
        assert_eq!(
            std::fs::read(root.join("out").join(&rel)).unwrap(),
            b"the scanned one",
            "{}",
            rel.display()
        );
    }

    #[test]
    fn relative_paths() {
        assert_eq!(
            relative_path(Path::new("/a/b/out"), Path::new("/a/data/x/audio.wav")),
            PathBuf::from("../../data/x/audio.wav")
        );
        assert_eq!(
            relative_path(Path::new("/a/b"), Path::new("/a/b/c.csv")),
            PathBuf::from("c.csv")
        );
    }
}
