//! Manifest checks: each kind of problem reported clearly (naming the story and the file), and every
//! problem of a manifest reported at once.

use std::path::Path;

use headgesture::audio::{Audio, write_wav};
use headgesture::corpus::manifest::{
    CheckOptions, CheckReport, Corpus, CorpusError, ProblemKind, check_manifest,
};
use headgesture::gesture::angles::HeadAngles;
use headgesture::video::{Codec, VideoWriter, ffmpeg_available};

/// `a.wav` (2 s), `a.csv` (60 frames at 30 Hz = 2 s), `long.csv` (90 frames = 3 s), `a25.csv` (50 frames at
/// 25 Hz = 2 s), `broken.wav` (not a WAV).
fn fixture(dir: &Path) {
    write_wav(
        &dir.join("a.wav"),
        &Audio {
            sample_rate_hz: 16_000,
            samples: (0..32_000).map(|i| (i as f32 * 0.01).sin() * 0.1).collect(),
        },
    )
    .unwrap();
    std::fs::copy(dir.join("a.wav"), dir.join("b.wav")).unwrap();
    let angles = |n: usize, rate: f64| {
        HeadAngles::new(rate, (0..n).map(|k| [k as f64 * 0.1, 0.0, -1.0]).collect())
    };
    angles(60, 30.0).write_csv(&dir.join("a.csv")).unwrap();
    angles(90, 30.0).write_csv(&dir.join("long.csv")).unwrap();
    angles(50, 25.0).write_csv(&dir.join("a25.csv")).unwrap();
    std::fs::write(dir.join("broken.wav"), b"RIFF....not really").unwrap();
}

fn story(id: &str, split: &str, audio: &str, angles: &str, rate: Option<f64>) -> String {
    let rate = rate
        .map(|r| format!(r#", "rate_hz": {r}"#))
        .unwrap_or_default();
    format!(
        r#"{{ "id": "{id}", "split": "{split}", "audio": "{audio}",
             "motion": {{ "kind": "angles", "path": "{angles}", "format": "headgesture"{rate} }} }}"#
    )
}

fn manifest(stories: &[String]) -> String {
    format!(
        r#"{{ "format_version": 1, "speaker": "test", "stories": [{}] }}"#,
        stories.join(",\n")
    )
}

fn check(dir: &Path, text: &str) -> CheckReport {
    let p = dir.join("corpus.json");
    std::fs::write(&p, text).unwrap();
    check_manifest(&p, CheckOptions::default())
}

fn only(r: &CheckReport, kind: ProblemKind) -> String {
    assert_eq!(r.problems.len(), 1, "{r}");
    assert_eq!(r.problems[0].kind, kind, "{r}");
    r.problems[0].to_string()
}

#[test]
fn a_valid_manifest_checks_clean_and_loads() {
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    let r = check(
        d.path(),
        &manifest(&[
            story("s1", "train", "a.wav", "a.csv", Some(30.0)),
            story("s2", "test", "b.wav", "a25.csv", None),
        ]),
    );
    assert!(r.ok, "{r}");
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert_eq!(r.stories[0].motion_frames, Some(60));
    assert_eq!(r.stories[1].motion_rate_hz, Some(25.0));
    assert!((r.stories[0].audio_duration_s.unwrap() - 2.0).abs() < 1e-9);
    let c = Corpus::load(&d.path().join("corpus.json")).unwrap();
    let s1 = &c.manifest.stories[0];
    assert_eq!(c.load_angles(s1).unwrap().angles.len(), 60);
    assert_eq!(c.load_audio(s1).unwrap().samples.len(), 32_000);
    assert_eq!(c.stories(headgesture::corpus::Split::Test).count(), 1);
}

#[test]
fn missing_file_is_named() {
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    let r = check(
        d.path(),
        &manifest(&[story("s1", "train", "nope.wav", "a.csv", None)]),
    );
    let m = only(&r, ProblemKind::MissingFile);
    assert!(
        m.contains("s1") && m.contains("nope.wav") && m.contains("not found"),
        "{m}"
    );
}

#[test]
fn wrong_rate_is_named() {
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    let r = check(
        d.path(),
        &manifest(&[story("s1", "train", "a.wav", "a25.csv", Some(30.0))]),
    );
    let m = only(&r, ProblemKind::WrongRate);
    assert!(
        m.contains("a25.csv") && m.contains("25") && m.contains("30"),
        "{m}"
    );
}

#[test]
fn length_mismatch_is_named() {
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    let r = check(
        d.path(),
        &manifest(&[story("s1", "train", "a.wav", "long.csv", None)]),
    );
    let m = only(&r, ProblemKind::LengthMismatch);
    assert!(
        m.contains("long.csv") && m.contains("a.wav") && m.contains("-30.0 frames"),
        "{m}"
    );
    assert!(m.contains("3.000 s") && m.contains("2.000 s"), "{m}");
    // Within the tolerance it is fine: 61 frames against 60.
    HeadAngles::new(30.0, vec![[0.0; 3]; 61])
        .write_csv(&d.path().join("long.csv"))
        .unwrap();
    let r = check(
        d.path(),
        &manifest(&[story("s1", "train", "a.wav", "long.csv", None)]),
    );
    assert!(r.ok, "{r}");
}

#[test]
fn bad_json_is_reported_with_its_position() {
    let d = tempfile::tempdir().unwrap();
    let r = check(
        d.path(),
        "{ \"format_version\": 1, \"stories\": [ { \"id\": \"s1\", } ] }",
    );
    let m = only(&r, ProblemKind::BadJson);
    assert!(
        m.contains("corpus.json") && m.contains("line 1") && m.contains("column"),
        "{m}"
    );
    assert_eq!(m.matches("line").count(), 1, "the position once: {m}");
}

#[test]
fn unknown_or_missing_format_version() {
    let d = tempfile::tempdir().unwrap();
    let r = check(d.path(), r#"{ "format_version": 7, "stories": [] }"#);
    let m = only(&r, ProblemKind::FormatVersion);
    assert!(
        m.contains("format_version 7") && m.contains("reads format_version 1"),
        "{m}"
    );
    let r = check(d.path(), r#"{ "stories": [] }"#);
    let m = only(&r, ProblemKind::FormatVersion);
    assert!(m.contains("no `format_version`"), "{m}");
}

#[test]
fn malformed_stories_and_typos_are_named() {
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    let bad_split = story("s1", "training", "a.wav", "a.csv", None);
    let typo = r#"{ "id": "s2", "split": "test", "audio": "a.wav", "motoin": {} }"#.to_string();
    let r = check(d.path(), &manifest(&[bad_split, typo]));
    assert_eq!(r.problems.len(), 2, "{r}");
    let all = r.to_string();
    assert!(
        all.contains("story `s1`") && all.contains("training"),
        "{all}"
    );
    assert!(
        all.contains("story `s2`") && all.contains("motoin"),
        "{all}"
    );
}

#[test]
fn every_problem_is_reported_at_once() {
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    let text = manifest(&[
        story("ok", "train", "a.wav", "a.csv", None),
        story("missing", "train", "gone.wav", "a.csv", None),
        story("rate", "train", "a.wav", "a25.csv", Some(30.0)),
        story("length", "train", "a.wav", "long.csv", None),
        story("broken", "test", "broken.wav", "no_such.csv", None),
        story("ok", "test", "a.wav", "a.csv", None),
        r#"{ "id": "nosplit", "audio": "a.wav", "motion": { "kind": "angles", "path": "a.csv", "format": "headgesture" } }"#.into(),
    ]);
    let r = check(d.path(), &text);
    let kinds: Vec<(Option<&str>, ProblemKind)> = r
        .problems
        .iter()
        .map(|p| (p.story.as_deref(), p.kind))
        .collect();
    eprintln!("{r}");
    for want in [
        (Some("missing"), ProblemKind::MissingFile),
        (Some("rate"), ProblemKind::WrongRate),
        (Some("length"), ProblemKind::LengthMismatch),
        (Some("broken"), ProblemKind::UnreadableFile),
        (Some("broken"), ProblemKind::MissingFile),
        (Some("ok"), ProblemKind::DuplicateId),
        (Some("nosplit"), ProblemKind::BadField),
    ] {
        assert!(kinds.contains(&want), "{want:?} not reported in {kinds:?}");
    }
    assert_eq!(r.problems.len(), 7, "{r}");
    // Each problem names its file.
    for p in &r.problems {
        assert!(p.file.is_some(), "{p}");
    }
    // Loading refuses with the whole list.
    match Corpus::load(&d.path().join("corpus.json")) {
        Err(CorpusError::Invalid(rep)) => {
            let msg = rep.to_string();
            assert!(
                msg.contains("7 problem(s)")
                    && msg.contains("gone.wav")
                    && msg.contains("no_such.csv"),
                "{msg}"
            );
        }
        other => panic!("expected Invalid, got {:?}", other.map(|_| ())),
    }
}

#[test]
fn stories_sharing_a_file_are_a_warning() {
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    // The test story reads the training story's speech (spelt differently) and its angles.
    let r = check(
        d.path(),
        &manifest(&[
            story("s1", "train", "a.wav", "a.csv", None),
            story("s2", "test", "./a.wav", "a.csv", None),
            story("s3", "test", "b.wav", "a25.csv", None),
        ]),
    );
    assert!(r.ok, "a warning, not a problem: {r}");
    let shared: Vec<String> = r
        .warnings
        .iter()
        .filter(|w| w.message.contains("also the"))
        .map(|w| w.to_string())
        .collect();
    assert_eq!(shared.len(), 2, "speech and motion of s2: {shared:?}");
    assert!(
        shared
            .iter()
            .all(|w| w.contains("s2") && w.contains("`s1`") && w.contains("trained on")),
        "{shared:?}"
    );
}

#[test]
fn a_declared_rate_outside_the_frame_rates_is_named() {
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    let r = check(
        d.path(),
        &manifest(&[
            story("s1", "train", "a.wav", "a.csv", Some(1e9)),
            story("s2", "test", "b.wav", "a25.csv", None),
        ]),
    );
    assert!(!r.ok);
    let text = r.to_string();
    assert!(
        r.problems
            .iter()
            .any(|p| p.kind == ProblemKind::BadField
                && p.to_string().contains("rate_hz = 1000000000")),
        "{text}"
    );
}

#[test]
fn a_new_corpus_never_replaces_an_existing_file() {
    let d = tempfile::tempdir().unwrap();
    let existing = d.path().join("corpus.json");
    std::fs::write(&existing, "the old corpus").unwrap();
    let m = headgesture::corpus::Manifest::new(None, Vec::new());
    let e = m.create(&existing).unwrap_err().to_string();
    assert!(
        e.contains("corpus.json") && e.contains("already there"),
        "{e}"
    );
    assert_eq!(
        std::fs::read_to_string(&existing).unwrap(),
        "the old corpus"
    );
    let fresh = d.path().join("new/corpus.json");
    m.create(&fresh).unwrap();
    assert!(fresh.is_file());
}

#[test]
fn no_test_story_is_a_warning() {
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    let r = check(
        d.path(),
        &manifest(&[story("s1", "train", "a.wav", "a.csv", None)]),
    );
    assert!(r.ok);
    assert!(
        r.warnings.iter().any(|w| w.message.contains("test split")),
        "{:?}",
        r.warnings
    );
}

fn video(path: &Path, frames: usize, w: u32, h: u32) {
    let mut v = VideoWriter::create(path, w, h, 30.0, Codec::LosslessRgb, None).unwrap();
    for k in 0..frames {
        v.write_rgb(&vec![(k % 250) as u8; (w * h * 3) as usize])
            .unwrap();
    }
    v.finish().unwrap();
}

#[test]
fn stereo_pairs_are_probed_against_each_other_the_calibration_and_the_audio() {
    if !ffmpeg_available() || !headgesture::corpus::probe::ffprobe_available() {
        eprintln!("skipping: ffmpeg/ffprobe not installed");
        return;
    }
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    video(&d.path().join("l.mkv"), 60, 64, 48);
    video(&d.path().join("r.mkv"), 60, 64, 48);
    video(&d.path().join("r_short.mkv"), 50, 64, 48);
    let stereo = |id: &str, right: &str, size: [u32; 2], rate: f64| {
        format!(
            r#"{{ "id": "{id}", "split": "train", "audio": "a.wav",
                 "motion": {{ "kind": "stereo", "left": "l.mkv", "right": "{right}", "rate_hz": {rate},
                   "calibration": {{ "focal_px": 80, "principal_point_px": [31.5, 23.5], "baseline_m": 0.09,
                                     "image_size": [{}, {}] }} }} }}"#,
            size[0], size[1]
        )
    };
    let r = check(
        d.path(),
        &manifest(&[stereo("good", "r.mkv", [64, 48], 30.0)]),
    );
    assert!(r.ok, "{r}");
    assert_eq!(r.stories[0].motion_frames, Some(60));
    let r = check(
        d.path(),
        &manifest(&[
            stereo("short", "r_short.mkv", [64, 48], 30.0),
            stereo("size", "r.mkv", [80, 60], 30.0),
            stereo("rate", "r.mkv", [64, 48], 25.0),
        ]),
    );
    eprintln!("{r}");
    let kinds: Vec<(Option<&str>, ProblemKind)> = r
        .problems
        .iter()
        .map(|p| (p.story.as_deref(), p.kind))
        .collect();
    assert!(
        kinds.contains(&(Some("short"), ProblemKind::LengthMismatch)),
        "{kinds:?}"
    );
    assert!(
        kinds.contains(&(Some("size"), ProblemKind::BadCalibration)),
        "{kinds:?}"
    );
    assert!(
        kinds.contains(&(Some("rate"), ProblemKind::WrongRate)),
        "{kinds:?}"
    );
    // Loading a stereo story's angles is refused with a hint.
    let c = Corpus::load(&{
        let p = d.path().join("corpus.json");
        std::fs::write(&p, manifest(&[stereo("good", "r.mkv", [64, 48], 30.0)])).unwrap();
        p
    })
    .unwrap();
    let e = c
        .load_angles(&c.manifest.stories[0])
        .unwrap_err()
        .to_string();
    assert!(e.contains("stereo") && e.contains("track"), "{e}");
}

#[test]
fn an_id_that_is_not_a_plain_file_name_is_refused() {
    // Ids name files (tracked/<id>.csv): `../x` would make `track --corpus` write beside the manifest's
    // folder, over whatever `x.csv` is there.
    let d = tempfile::tempdir().unwrap();
    fixture(d.path());
    for bad in ["../precious", "a/b", "..", ".", "a\\\\b", "tab\\there"] {
        let r = check(
            d.path(),
            &manifest(&[
                story("fine", "train", "a.wav", "a.csv", None),
                story(bad, "test", "a.wav", "a.csv", None),
            ]),
        );
        let m = only(&r, ProblemKind::BadField);
        assert!(m.contains("plain file name"), "{bad}: {m}");
        assert!(
            matches!(
                Corpus::load(&d.path().join("corpus.json")),
                Err(CorpusError::Invalid(_))
            ),
            "{bad}"
        );
    }
    // Dots, spaces and non-ASCII letters inside a name are fine.
    let r = check(
        d.path(),
        &manifest(&[
            story("clip.1 take two", "train", "a.wav", "a.csv", None),
            story("çà", "test", "a.wav", "a.csv", None),
        ]),
    );
    assert!(r.ok, "{r}");
}
