//! Every angle importer on the shared real files (`../shared/data/talking_heads`): the talking_heads
//! conversion checked by rebuilding the rotation matrix both ways, an OpenFace-layout file made from the same
//! rotations with OpenFace's own decomposition (its `RotationMatrix2Euler`), the project layout round trip,
//! and `from-talking-heads` on the real folder.

use std::path::{Path, PathBuf};

use headgesture::corpus::import::{
    AngleFormat, import_angles, paper_to_talking_heads, talking_heads_to_paper,
};
use headgesture::corpus::manifest::{CheckOptions, Motion, Split, check_manifest};
use headgesture::corpus::talking_heads::{
    ClipSource, TalkingHeadsOptions, manifest_from_talking_heads,
};
use nalgebra::Matrix3;

fn data_dir() -> Option<PathBuf> {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/talking_heads");
    if d.is_dir() {
        Some(d)
    } else {
        eprintln!("skipping: {} is absent", d.display());
        None
    }
}

fn clips(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.join("head_pose.csv").is_file())
        .collect();
    v.sort();
    v
}

/// The file's rows: (time, [pitch, yaw, roll] degrees).
fn raw_rows(path: &Path) -> Vec<(f64, [f64; 3])> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let (ct, cp, cy, cr) = (
        col("time_s"),
        col("rot_x_pitch_deg"),
        col("rot_y_yaw_deg"),
        col("rot_z_roll_deg"),
    );
    lines
        .map(|l| {
            let f: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            (f[ct], [f[cp], f[cy], f[cr]])
        })
        .collect()
}

// Rotation matrices written out here, independently of the library.
fn rx(a: f64) -> Matrix3<f64> {
    Matrix3::new(1.0, 0.0, 0.0, 0.0, a.cos(), -a.sin(), 0.0, a.sin(), a.cos())
}
fn ry(a: f64) -> Matrix3<f64> {
    Matrix3::new(a.cos(), 0.0, a.sin(), 0.0, 1.0, 0.0, -a.sin(), 0.0, a.cos())
}
fn rz(a: f64) -> Matrix3<f64> {
    Matrix3::new(a.cos(), -a.sin(), 0.0, a.sin(), a.cos(), 0.0, 0.0, 0.0, 1.0)
}

/// The talking_heads rotation moved to the project frame (x right, y down, z away from the camera).
fn source_in_project_frame(pyr_deg: [f64; 3]) -> Matrix3<f64> {
    let [p, y, r] = pyr_deg.map(f64::to_radians);
    let s = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, -1.0, -1.0));
    s * (rz(r) * ry(y) * rx(p)) * s
}

/// OpenFace's `RotationMatrix2Euler` (quaternion route) for R = Rx·Ry·Rz, as in its source.
fn openface_euler(m: &Matrix3<f64>) -> [f64; 3] {
    let q0 = (1.0 + m[(0, 0)] + m[(1, 1)] + m[(2, 2)]).sqrt() / 2.0;
    let q1 = (m[(2, 1)] - m[(1, 2)]) / (4.0 * q0);
    let q2 = (m[(0, 2)] - m[(2, 0)]) / (4.0 * q0);
    let q3 = (m[(1, 0)] - m[(0, 1)]) / (4.0 * q0);
    let yaw = (2.0 * (q0 * q2 + q1 * q3)).asin();
    let pitch = (2.0 * (q0 * q1 - q2 * q3)).atan2(q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3);
    let roll = (2.0 * (q0 * q3 - q1 * q2)).atan2(q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3);
    [pitch, yaw, roll]
}

#[test]
fn talking_heads_conversion_rebuilds_the_rotation_both_ways() {
    let Some(dir) = data_dir() else { return };
    let mut worst_matrix: f64 = 0.0;
    let mut worst_back: f64 = 0.0;
    let mut largest_relabel_gap: f64 = 0.0;
    let mut rows = 0;
    for clip in clips(&dir) {
        let file = clip.join("head_pose.csv");
        let im = import_angles(&file, AngleFormat::TalkingHeads).unwrap();
        let raw = raw_rows(&file);
        assert_eq!(im.angles.rate_hz, 30.0, "{}", file.display());
        assert_eq!(im.angles.len(), raw.len());
        assert_eq!(im.translation.as_ref().map(Vec::len), Some(raw.len()));
        for ((_, src), e) in raw.iter().zip(&im.angles.deg) {
            // Forward: the paper's Rx(θ)Ry(φ)Rz(ψ) from the imported angles is the source rotation.
            let [t, p, s] = e.map(f64::to_radians);
            let paper = rx(t) * ry(p) * rz(s);
            worst_matrix = worst_matrix.max((paper - source_in_project_frame(*src)).abs().max());
            // Backward: the source angles are recovered from the imported ones.
            let back = paper_to_talking_heads(*e);
            for a in 0..3 {
                worst_back = worst_back.max((back[a] - src[a]).abs());
            }
            let relabel = [src[0], -src[1], -src[2]];
            for a in 0..3 {
                largest_relabel_gap = largest_relabel_gap.max((relabel[a] - e[a]).abs());
            }
            rows += 1;
        }
    }
    eprintln!(
        "{rows} rows: |R_paper - R_src| <= {worst_matrix:.2e}, angle round trip <= {worst_back:.2e} deg, \
         a plain relabelling would be off by up to {largest_relabel_gap:.3} deg"
    );
    assert!(rows > 3000);
    assert!(worst_matrix < 1e-12);
    assert!(worst_back < 1e-9);
    assert!(
        largest_relabel_gap > 0.05,
        "the data exercise the order of rotations"
    );
}

#[test]
fn openface_layout_agrees_with_the_talking_heads_import() {
    let Some(dir) = data_dir() else { return };
    let clip = dir.join("reagan_clip1");
    let file = clip.join("head_pose.csv");
    let th = import_angles(&file, AngleFormat::TalkingHeads).unwrap();
    let raw = raw_rows(&file);
    // An OpenFace 2 FeatureExtraction file: ", "-separated header, extra columns, one failed frame.
    let tmp = tempfile::tempdir().unwrap();
    let of = tmp.path().join("openface.csv");
    let mut text = String::from(
        "frame, face_id, timestamp, confidence, success, gaze_0_x, gaze_0_y, gaze_0_z, \
         pose_Tx, pose_Ty, pose_Tz, pose_Rx, pose_Ry, pose_Rz, x_0, y_0\n",
    );
    let failed = 100;
    for (k, (t, src)) in raw.iter().enumerate() {
        let [rx_, ry_, rz_] = openface_euler(&source_in_project_frame(*src));
        let success = if k == failed { 0 } else { 1 };
        text.push_str(&format!(
            "{}, 0, {t:.3}, 0.98, {success}, 0.1, 0.2, -0.9, 12.5, -30.1, 510.2, {rx_:.9}, {ry_:.9}, {rz_:.9}, 100.5, 200.25\n",
            k + 1
        ));
    }
    std::fs::write(&of, text).unwrap();
    let im = import_angles(&of, AngleFormat::OpenFace).unwrap();
    assert_eq!(im.angles.rate_hz, 30.0);
    assert_eq!(im.interpolated_frames, 1);
    let mut worst: f64 = 0.0;
    for (k, (a, b)) in im.angles.deg.iter().zip(&th.angles.deg).enumerate() {
        if k == failed {
            continue;
        }
        for i in 0..3 {
            worst = worst.max((a[i] - b[i]).abs());
        }
    }
    eprintln!("OpenFace vs talking_heads import: max difference {worst:.2e} deg");
    assert!(worst < 1e-6);
    // The failed frame is the mean of its neighbours.
    for i in 0..3 {
        let mid = 0.5 * (th.angles.deg[failed - 1][i] + th.angles.deg[failed + 1][i]);
        assert!((im.angles.deg[failed][i] - mid).abs() < 1e-6);
    }
    // Column names are checked: a talking_heads file is not OpenFace.
    let e = import_angles(&file, AngleFormat::OpenFace)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("timestamp") && e.contains("head_pose.csv"),
        "{e}"
    );
}

#[test]
fn project_layout_round_trips_the_imported_angles() {
    let Some(dir) = data_dir() else { return };
    let tmp = tempfile::tempdir().unwrap();
    for clip in clips(&dir) {
        let th = import_angles(&clip.join("head_pose.csv"), AngleFormat::TalkingHeads).unwrap();
        let p = tmp.path().join("angles.csv");
        th.angles.write_csv(&p).unwrap();
        let back = import_angles(&p, AngleFormat::HeadGesture).unwrap();
        assert_eq!(back.angles.rate_hz, th.angles.rate_hz);
        for (a, b) in back.angles.deg.iter().zip(&th.angles.deg) {
            for i in 0..3 {
                assert!((a[i] - b[i]).abs() < 1e-6);
            }
        }
    }
}

#[test]
fn small_rotations_keep_their_axes_and_the_frame_flips_turn_and_tilt() {
    // Per axis, the conversion is θ = pitch, φ = −yaw, ψ = −roll (frame change y-up → y-down).
    for (src, want) in [
        ([3.0, 0.0, 0.0], [3.0, 0.0, 0.0]),
        ([0.0, 4.0, 0.0], [0.0, -4.0, 0.0]),
        ([0.0, 0.0, 5.0], [0.0, 0.0, -5.0]),
    ] {
        let e = talking_heads_to_paper(src);
        for i in 0..3 {
            assert!((e[i] - want[i]).abs() < 1e-9, "{src:?} -> {e:?}");
        }
    }
}

#[test]
fn incomplete_clip_folders_are_listed_with_what_they_lack() {
    let d = tempfile::tempdir().unwrap();
    let mk = |name: &str, files: &[&str]| {
        let p = d.path().join(name);
        std::fs::create_dir_all(&p).unwrap();
        for f in files {
            std::fs::write(p.join(f), b"x").unwrap();
        }
    };
    mk("a_clip_1", &["audio.wav", "head_pose.csv", "video.mp4"]);
    mk("a_clip_2", &["audio.wav", "video.mp4"]);
    mk("a_clip_3", &["head_pose.csv"]);
    mk("a_clip_4", &["video.mp4"]);
    mk("notes", &["readme.txt"]);
    let got: Vec<(String, &str)> = headgesture::corpus::talking_heads::incomplete_clips(d.path())
        .into_iter()
        .map(|(p, m)| (p.file_name().unwrap().to_string_lossy().into_owned(), m))
        .collect();
    assert_eq!(
        got,
        [
            ("a_clip_2".to_owned(), "head_pose.csv"),
            ("a_clip_3".to_owned(), "audio.wav"),
            ("a_clip_4".to_owned(), "audio.wav and head_pose.csv"),
        ]
    );
}

#[test]
fn from_talking_heads_builds_a_clean_manifest_with_a_test_clip_per_speaker() {
    let Some(dir) = data_dir() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sub/corpus.json");
    let m = manifest_from_talking_heads(&dir, &out, &TalkingHeadsOptions::default()).unwrap();
    m.save(&out).unwrap();
    let split = |id: &str| m.stories.iter().find(|s| s.id == id).unwrap().split;
    assert_eq!(split("andrew_clip_1"), Split::Train);
    assert_eq!(split("andrew_clip_2"), Split::Test);
    assert_eq!(split("feifeili_clip3"), Split::Test);
    assert_eq!(split("feifeili_clip2_short"), Split::Train);
    assert_eq!(split("reagan_clip1"), Split::Train, "one clip: train only");
    assert!(m.stories[0].audio.starts_with(".."), "paths are relative");
    let r = check_manifest(&out, CheckOptions::default());
    assert!(r.ok, "{r}");
    assert_eq!(r.stories.len(), 6);

    // One speaker, and the video as the source (probed by ffprobe when installed).
    let opts = TalkingHeadsOptions {
        speaker: Some("andrew".into()),
        test_ids: vec!["andrew_clip_1".into()],
        source: ClipSource::Video,
    };
    let m = manifest_from_talking_heads(&dir, &out, &opts).unwrap();
    m.save(&out).unwrap();
    assert_eq!(m.stories.len(), 2);
    assert_eq!(m.stories[0].split, Split::Test);
    assert!(
        matches!(&m.stories[0].motion, Motion::Video { path, .. } if path.ends_with("video.mp4"))
    );
    let r = check_manifest(&out, CheckOptions::default());
    assert!(r.ok, "{r}");
    if headgesture::corpus::probe::ffprobe_available() {
        assert_eq!(r.stories[0].motion_frames, Some(752));
    }
    let e = manifest_from_talking_heads(
        &dir,
        &out,
        &TalkingHeadsOptions {
            test_ids: vec!["nobody_clip_9".into()],
            ..Default::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("nobody_clip_9"), "{e}");
}

#[test]
fn an_angle_no_head_has_is_refused_with_its_line() {
    // 9999° used to pass, wrapped to about -81° by the rotation round trip.
    let tmp = tempfile::tempdir().unwrap();
    let th = tmp.path().join("head_pose.csv");
    let mut text = String::from(
        "frame,time_s,rot_x_pitch_deg,rot_y_yaw_deg,rot_z_roll_deg,trans_x,trans_y,trans_z\n",
    );
    for k in 0..30 {
        let pitch = if k == 7 { 9999.0 } else { 1.5 };
        text.push_str(&format!(
            "{k},{:.4},{pitch},-2.0,0.5,0.0,0.0,0.6\n",
            k as f64 / 30.0
        ));
    }
    std::fs::write(&th, text).unwrap();
    let e = import_angles(&th, AngleFormat::TalkingHeads)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("head_pose.csv") && e.contains("line 9") && e.contains("rot_x_pitch_deg"),
        "{e}"
    );
    // 30 OpenFace rows at 30 Hz, row k with (success, pose_Ry).
    let openface = |name: &str, row: &dyn Fn(usize) -> (u8, f64)| {
        let path = tmp.path().join(name);
        let mut text = String::from(
            "frame, timestamp, success, pose_Tx, pose_Ty, pose_Tz, pose_Rx, pose_Ry, pose_Rz\n",
        );
        for k in 0..30 {
            let (ok, ry) = row(k);
            text.push_str(&format!(
                "{}, {:.4}, {ok}, 0, 0, 500, 0.1, {ry}, 0.0\n",
                k + 1,
                k as f64 / 30.0
            ));
        }
        std::fs::write(&path, text).unwrap();
        path
    };
    // OpenFace is in radians: 7 rad is beyond a turn, 3 rad is a (strange) head pose.
    let of = openface("openface.csv", &|k| (1, if k == 3 { 7.0 } else { 3.0 }));
    let e = import_angles(&of, AngleFormat::OpenFace)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("line 5") && e.contains("pose_Ry") && e.contains("radians"),
        "{e}"
    );
    // On a frame the tracker marked as failed the angles are dropped, so their size does not matter.
    let failed = openface("openface_failed.csv", &|k| {
        if k == 3 { (0, 99.0) } else { (1, 0.2) }
    });
    let im = import_angles(&failed, AngleFormat::OpenFace).unwrap();
    assert_eq!(im.interpolated_frames, 1);
}
