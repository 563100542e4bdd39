//! The whole tracker on a synthetic stereo story rendered here with known Euler angles: a textured head
//! ellipsoid (skin-coloured, 3-D value-noise texture, Lambertian shading) on a textured non-skin background
//! plane, ray-cast into two rectified views, moving with known angles that include one excursion beyond
//! the 25° incremental threshold. The videos are written losslessly with ffmpeg and read back through
//! OpenCV, as real input is. Also: the side-by-side layout, the monocular mode, and bad inputs.
//!
//! The rendered head is not a face the Haar cascade recognises, so the initial face region comes from the
//! generic skin prior (the documented fallback); the cascade itself is tested on real faces in
//! `vision_real.rs`.

#![cfg(feature = "vision")]

use std::path::PathBuf;
use std::process::Command;

use headgesture::gesture::angles::HeadAngles;
use headgesture::gesture::camera::StereoCalibration;
use headgesture::gesture::euler::rotation_from_euler;
use headgesture::progress::Control;
use headgesture::video::{Codec, VideoWriter, ffmpeg_available};
use headgesture::vision::evaluate::score;
use headgesture::vision::face::default_cascade_path;
use headgesture::vision::tracker::FaceSource;
use headgesture::vision::{Quality, TrackInput, TrackOptions, VisionError, track_video};
use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// The tests' view size; `keep_a_story` can render other sizes (the focal length scales with the width).
const W: usize = 320;
const H: usize = 240;
const RATE_HZ: f64 = 30.0;

fn calib() -> StereoCalibration {
    calib_sized(W, H)
}

fn calib_sized(w: usize, h: usize) -> StereoCalibration {
    StereoCalibration {
        focal_px: 300.0 * w as f64 / 320.0,
        cx: w as f64 / 2.0,
        cy: h as f64 / 2.0,
        baseline_m: 0.08,
        width: w as u32,
        height: h as u32,
    }
}

/// Hash-based lattice value in [0, 1].
fn lattice(x: i64, y: i64, z: i64, seed: u32) -> f64 {
    let mut h = (x as u32).wrapping_mul(0x8da6_b343)
        ^ (y as u32).wrapping_mul(0xd816_3841)
        ^ (z as u32).wrapping_mul(0xcb1a_b31f)
        ^ seed.wrapping_mul(0x9e37_79b9);
    h ^= h >> 13;
    h = h.wrapping_mul(0x5bd1_e995);
    h ^= h >> 15;
    (h & 0xffff) as f64 / 65535.0
}

/// Smooth 3-D value noise in [0, 1] at `p / cell`.
fn noise(p: [f64; 3], cell: f64, seed: u32) -> f64 {
    let q = [p[0] / cell, p[1] / cell, p[2] / cell];
    let i = [q[0].floor(), q[1].floor(), q[2].floor()];
    let f: Vec<f64> = (0..3)
        .map(|a| {
            let t = q[a] - i[a];
            t * t * (3.0 - 2.0 * t)
        })
        .collect();
    let (x, y, z) = (i[0] as i64, i[1] as i64, i[2] as i64);
    let mut acc = 0.0;
    for dz in 0..2 {
        for dy in 0..2 {
            for dx in 0..2 {
                let w = (if dx == 1 { f[0] } else { 1.0 - f[0] })
                    * (if dy == 1 { f[1] } else { 1.0 - f[1] })
                    * (if dz == 1 { f[2] } else { 1.0 - f[2] });
                acc += w * lattice(x + dx, y + dy, z + dz, seed);
            }
        }
    }
    acc
}

fn skin_texture(q: [f64; 3], seed: u32) -> f64 {
    0.5 * noise(q, 0.011, 1 + seed)
        + 0.3 * noise(q, 0.0055, 2 + seed)
        + 0.2 * noise(q, 0.025, 3 + seed)
}

/// The head: an ellipsoid centred at `centre` (reference pose, camera frame) with semi-axes `radii`,
/// turning about `pivot` (below and behind the centre, like a neck).
struct Scene {
    centre: Vector3<f64>,
    radii: Vector3<f64>,
    pivot: Vector3<f64>,
    background_z: f64,
    noise_sd: f64,
    shading: f64,
    /// Changes the skin texture (a different face for the optical flow).
    texture_seed: u32,
    /// Render the background only (the face has left the picture).
    no_head: bool,
}

impl Scene {
    fn new() -> Self {
        let centre = Vector3::new(0.0, 0.0, 0.6);
        Self {
            centre,
            radii: Vector3::new(0.075, 0.1, 0.09),
            pivot: centre + Vector3::new(0.0, 0.07, 0.04),
            background_z: 1.6,
            noise_sd: 0.8,
            shading: 0.3,
            texture_seed: 0,
            no_head: false,
        }
    }

    /// One BGR view (camera at `eye` = (0,0,0) for the left and (baseline,0,0) for the right) of the head
    /// at rotation `r_cam` (camera frame) and translation `t`.
    fn render(
        &self,
        c: &StereoCalibration,
        eye: f64,
        r_cam: &Matrix3<f64>,
        t: &Vector3<f64>,
        rng: &mut ChaCha8Rng,
    ) -> Vec<u8> {
        let (w, h) = (c.width as usize, c.height as usize);
        let noise_px = Normal::new(0.0, self.noise_sd.max(1e-9)).unwrap();
        let rt = r_cam.transpose();
        let o = Vector3::new(eye, 0.0, 0.0);
        // Ray origin in the head's reference pose: X0 = Rᵀ(X − pivot − t) + pivot.
        let o_ref = rt * (o - self.pivot - t) + self.pivot;
        let inv_r2 = Vector3::new(
            1.0 / self.radii.x.powi(2),
            1.0 / self.radii.y.powi(2),
            1.0 / self.radii.z.powi(2),
        );
        let mut img = vec![0u8; w * h * 3];
        for v in 0..h {
            for u in 0..w {
                let d = Vector3::new(
                    (u as f64 - c.cx) / c.focal_px,
                    (v as f64 - c.cy) / c.focal_px,
                    1.0,
                );
                let d_ref = rt * d;
                let oc = o_ref - self.centre;
                let a: f64 = (0..3).map(|i| d_ref[i] * d_ref[i] * inv_r2[i]).sum();
                let b: f64 = (0..3).map(|i| 2.0 * oc[i] * d_ref[i] * inv_r2[i]).sum();
                let cc: f64 = (0..3).map(|i| oc[i] * oc[i] * inv_r2[i]).sum::<f64>() - 1.0;
                let disc = b * b - 4.0 * a * cc;
                let bgr = if disc > 0.0 && !self.no_head {
                    let s = (-b - disc.sqrt()) / (2.0 * a);
                    let q = oc + d_ref * s;
                    let n_ref =
                        Vector3::new(q.x * inv_r2.x, q.y * inv_r2.y, q.z * inv_r2.z).normalize();
                    let n_cam = r_cam * n_ref;
                    let lambert = (-n_cam.z).max(0.0);
                    let shade = 1.0 - self.shading + self.shading * lambert;
                    let tex = 0.65 + 0.7 * skin_texture([q.x, q.y, q.z], self.texture_seed);
                    let k = shade * tex;
                    [120.0 * k, 150.0 * k, 205.0 * k]
                } else {
                    // Background plane z = background_z.
                    let s = self.background_z / d.z;
                    let p = o + d * s;
                    let tex = 0.6 + 0.8 * noise([p.x, p.y, 0.0], 0.02, 7);
                    [150.0 * tex, 105.0 * tex, 70.0 * tex]
                };
                let i = (v * w + u) * 3;
                for ch in 0..3 {
                    img[i + ch] = (bgr[ch] + noise_px.sample(rng)).clamp(0.0, 255.0) as u8;
                }
            }
        }
        img
    }
}

/// True angles [θ, φ, ψ] (degrees, the project's camera frame) at frame k: smooth nods, turns and tilts plus one turn
/// to about 31° (beyond the 25° switch) and back.
fn truth_deg(k: usize) -> [f64; 3] {
    let t = k as f64 / RATE_HZ;
    let tau = std::f64::consts::TAU;
    [
        9.0 * (tau * 0.45 * t).sin(),
        5.0 * (tau * 0.3 * t).sin() + 30.0 * (-((t - 1.6) / 0.45).powi(2)).exp(),
        7.0 * (tau * 0.5 * t + 0.6).sin() - 7.0 * 0.6f64.sin(),
    ]
}

fn translation(k: usize) -> Vector3<f64> {
    let t = k as f64 / RATE_HZ;
    Vector3::new(
        0.012 * (1.3 * t).sin(),
        -0.008 * (0.9 * t).sin(),
        0.015 * (0.7 * t).sin(),
    )
}

fn bgr_to_rgb(bgr: &[u8]) -> Vec<u8> {
    bgr.chunks(3).flat_map(|p| [p[2], p[1], p[0]]).collect()
}

struct Story {
    _dir: tempfile::TempDir,
    left: PathBuf,
    right: PathBuf,
    side_by_side: PathBuf,
    calib: PathBuf,
    truth: PathBuf,
    frames: usize,
}

/// Renders the story into lossless videos (and a side-by-side copy).
fn story(frames: usize) -> Story {
    story_sized(frames, W, H)
}

fn story_sized(frames: usize, w: usize, h: usize) -> Story {
    let c = calib_sized(w, h);
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::new();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let left = dir.path().join("left.mkv");
    let right = dir.path().join("right.mkv");
    let sbs = dir.path().join("sbs.mkv");
    let mut wl =
        VideoWriter::create(&left, w as u32, h as u32, RATE_HZ, Codec::LosslessRgb, None).unwrap();
    let mut wr = VideoWriter::create(
        &right,
        w as u32,
        h as u32,
        RATE_HZ,
        Codec::LosslessRgb,
        None,
    )
    .unwrap();
    let mut ws = VideoWriter::create(
        &sbs,
        2 * w as u32,
        h as u32,
        RATE_HZ,
        Codec::LosslessRgb,
        None,
    )
    .unwrap();
    let mut truth = Vec::new();
    for k in 0..frames {
        let e = truth_deg(k);
        truth.push(e);
        let r_view = rotation_from_euler([e[0].to_radians(), e[1].to_radians(), e[2].to_radians()]);
        let r_cam = r_view;
        let t = translation(k);
        let l = bgr_to_rgb(&scene.render(&c, 0.0, &r_cam, &t, &mut rng));
        let r = bgr_to_rgb(&scene.render(&c, c.baseline_m, &r_cam, &t, &mut rng));
        wl.write_rgb(&l).unwrap();
        wr.write_rgb(&r).unwrap();
        let mut both = Vec::with_capacity(l.len() * 2);
        for row in 0..h {
            both.extend_from_slice(&l[row * w * 3..(row + 1) * w * 3]);
            both.extend_from_slice(&r[row * w * 3..(row + 1) * w * 3]);
        }
        ws.write_rgb(&both).unwrap();
    }
    wl.finish().unwrap();
    wr.finish().unwrap();
    ws.finish().unwrap();
    let calib_path = dir.path().join("calib.json");
    std::fs::write(&calib_path, serde_json::to_string(&c).unwrap()).unwrap();
    let truth_path = dir.path().join("truth.csv");
    HeadAngles::new(RATE_HZ, truth)
        .write_csv(&truth_path)
        .unwrap();
    Story {
        _dir: dir,
        left,
        right,
        side_by_side: sbs,
        calib: calib_path,
        truth: truth_path,
        frames,
    }
}

fn ready() -> bool {
    if !ffmpeg_available() {
        eprintln!("skipping: ffmpeg is not installed");
        return false;
    }
    if !default_cascade_path().is_file() {
        eprintln!(
            "skipping: no Haar cascade at {}",
            default_cascade_path().display()
        );
        return false;
    }
    true
}

fn opts() -> TrackOptions {
    TrackOptions {
        calibration: Some(calib()),
        ..TrackOptions::default()
    }
}

/// `HG_SYNTH_KEEP=DIR [HG_SYNTH_SIZE=640x480] [HG_SYNTH_FRAMES=96] cargo test --test vision_synthetic
/// keep -- --ignored` writes a story to DIR for looking at it, tracking it by hand or timing the tracker.
#[test]
#[ignore]
fn keep_a_story() {
    let Some(dir) = std::env::var_os("HG_SYNTH_KEEP") else {
        return;
    };
    let (w, h) = std::env::var("HG_SYNTH_SIZE")
        .ok()
        .and_then(|v| {
            let (a, b) = v.split_once('x')?;
            Some((a.parse().ok()?, b.parse().ok()?))
        })
        .unwrap_or((W, H));
    let frames = std::env::var("HG_SYNTH_FRAMES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(96);
    let s = story_sized(frames, w, h);
    std::fs::create_dir_all(&dir).unwrap();
    for p in [&s.left, &s.right, &s.side_by_side, &s.calib, &s.truth] {
        std::fs::copy(p, PathBuf::from(&dir).join(p.file_name().unwrap())).unwrap();
    }
}

#[test]
fn stereo_story_through_the_cli_meets_the_accuracy_goal() {
    if !ready() {
        return;
    }
    let s = story(96);
    let out_dir = tempfile::tempdir().unwrap();
    let out = out_dir.path().join("angles.csv");
    let overlay = out_dir.path().join("overlay.mp4");
    let run = Command::new(env!("CARGO_BIN_EXE_headgesture"))
        .args(["track", "--left"])
        .arg(&s.left)
        .arg("--right")
        .arg(&s.right)
        .arg("--calib")
        .arg(&s.calib)
        .arg("--out")
        .arg(&out)
        .arg("--overlay")
        .arg(&overlay)
        .arg("--truth")
        .arg(&s.truth)
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    eprintln!("{}", serde_json::to_string_pretty(&json).unwrap());
    assert_eq!(json["frames"], s.frames);
    assert!(json["lost_frames"].as_u64().unwrap() <= 2, "{json}");
    assert!(
        json["incremental_frames"].as_u64().unwrap() > 0,
        "the 31° turn must switch to eq. 5"
    );
    let mae: Vec<f64> = json["truth"]["mean_abs_error_deg"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    for (axis, e) in ["theta", "phi", "psi"].iter().zip(&mae) {
        assert!(*e <= 1.0, "{axis}: mean absolute error {e:.2}° > 1°");
    }
    // The outputs: the shared angle layout, the details and the overlay.
    let angles = HeadAngles::read_csv(&out).unwrap();
    assert_eq!(angles.len(), s.frames);
    assert!((angles.rate_hz - RATE_HZ).abs() < 1e-9);
    let details = std::fs::read_to_string(out_dir.path().join("angles.frames.csv")).unwrap();
    assert_eq!(details.lines().count(), s.frames + 1);
    assert!(details.lines().nth(1).unwrap().contains("skin_prior"));
    assert!(std::fs::metadata(&overlay).unwrap().len() > 1000);
}

#[test]
fn side_by_side_matches_the_pair_and_monocular_is_close() {
    if !ready() {
        return;
    }
    let s = story(72);
    let truth = HeadAngles::read_csv(&s.truth).unwrap();
    let mut first_source = None;
    let pair = track_video(
        &TrackInput::Stereo {
            left: s.left.clone(),
            right: s.right.clone(),
        },
        &opts(),
        Control::none(),
        &mut |rec, _, _| {
            if rec.frame == 0 {
                first_source = rec.face_source;
            }
            Ok(())
        },
    )
    .unwrap();
    assert_eq!(first_source, Some(FaceSource::SkinPrior));
    let sbs = track_video(
        &TrackInput::SideBySide(s.side_by_side.clone()),
        &opts(),
        Control::none(),
        &mut |_, _, _| Ok(()),
    )
    .unwrap();
    assert_eq!(sbs.angles.len(), pair.angles.len());
    let max_diff = pair
        .angles
        .deg
        .iter()
        .zip(&sbs.angles.deg)
        .flat_map(|(a, b)| (0..3).map(move |i| (a[i] - b[i]).abs()))
        .fold(0.0f64, f64::max);
    assert!(
        max_diff < 1e-6,
        "side-by-side differs from the pair by {max_diff}°"
    );

    let mono = track_video(
        &TrackInput::Mono(s.left.clone()),
        &TrackOptions::default(),
        Control::none(),
        &mut |_, _, _| Ok(()),
    )
    .unwrap();
    let sc = score(&mono.angles, &truth, mono.summary.reference_frame);
    eprintln!("monocular: {:?}", sc);
    let st = score(&pair.angles, &truth, pair.summary.reference_frame);
    eprintln!("stereo: {:?}", st);
    for axis in 0..3 {
        assert!(
            sc.mean_abs_error_deg[axis] <= 3.0,
            "monocular axis {axis}: {sc:?}"
        );
    }
}

#[test]
fn different_frame_counts_use_the_shorter_and_say_so() {
    if !ready() {
        return;
    }
    let long = story(20);
    let short = story(12);
    let out = track_video(
        &TrackInput::Stereo {
            left: long.left.clone(),
            right: short.right.clone(),
        },
        &opts(),
        Control::none(),
        &mut |_, _, _| Ok(()),
    )
    .unwrap();
    assert_eq!(out.summary.frames, 12);
    let w = out.summary.warnings.join(" ");
    assert!(w.contains("20 frames") && w.contains("12"), "{w}");
}

#[test]
fn bad_inputs_are_clear_errors_or_flagged_frames() {
    if !ready() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // Missing file.
    let missing = dir.path().join("nope.mkv");
    let e = track_video(
        &TrackInput::Mono(missing.clone()),
        &TrackOptions::default(),
        Control::none(),
        &mut |_, _, _| Ok(()),
    )
    .unwrap_err();
    assert!(
        matches!(e, VisionError::Missing { .. }) && e.to_string().contains("nope.mkv"),
        "{e}"
    );
    // Not a video.
    let junk = dir.path().join("junk.mp4");
    std::fs::write(&junk, b"this is not a video").unwrap();
    let e = track_video(
        &TrackInput::Mono(junk.clone()),
        &TrackOptions::default(),
        Control::none(),
        &mut |_, _, _| Ok(()),
    )
    .unwrap_err();
    assert!(e.to_string().contains("junk.mp4"), "{e}");
    // Empty file.
    let empty = dir.path().join("empty.mkv");
    std::fs::write(&empty, b"").unwrap();
    let e = track_video(
        &TrackInput::Mono(empty.clone()),
        &TrackOptions::default(),
        Control::none(),
        &mut |_, _, _| Ok(()),
    )
    .unwrap_err();
    assert!(e.to_string().contains("empty.mkv"), "{e}");
    // A video without a face: every frame flagged, then an error naming the file.
    let noface = dir.path().join("background.mkv");
    let mut w = VideoWriter::create(&noface, 64, 48, RATE_HZ, Codec::LosslessRgb, None).unwrap();
    for i in 0..8u8 {
        let frame: Vec<u8> = (0..64 * 48)
            .flat_map(|p| [40, 90 + (p % 7) as u8 + i, 160])
            .collect();
        w.write_rgb(&frame).unwrap();
    }
    w.finish().unwrap();
    let mut flags = Vec::new();
    let e = track_video(
        &TrackInput::Mono(noface.clone()),
        &TrackOptions::default(),
        Control::none(),
        &mut |rec, _, _| {
            flags.push(rec.quality);
            Ok(())
        },
    )
    .unwrap_err();
    assert!(
        matches!(e, VisionError::NoFace { frames: 8, .. })
            && e.to_string().contains("background.mkv"),
        "{e}"
    );
    assert_eq!(flags, vec![Quality::NoFace; 8]);
    // Stereo with a calibration for another size.
    let s = story(3);
    let mut wrong = calib();
    wrong.width = 640;
    wrong.cx = 320.0;
    let e = track_video(
        &TrackInput::Stereo {
            left: s.left.clone(),
            right: s.right.clone(),
        },
        &TrackOptions {
            calibration: Some(wrong),
            ..TrackOptions::default()
        },
        Control::none(),
        &mut |_, _, _| Ok(()),
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("640x240") && e.to_string().contains("left.mkv"),
        "{e}"
    );
}

/// The monocular geometry alone: with exact correspondences on the rendered head (no tracking), the
/// ellipsoid fitted to the head's image ellipse gives the pose within a few percent.
#[test]
fn monocular_geometry_from_exact_correspondences() {
    use headgesture::gesture::rigid::RigidMotion;
    use headgesture::vision::mono::{HeadShape, HeadShapeParams, PnpParams, solve_pose};
    let scene = Scene::new();
    let c = calib();
    let k = c.intrinsics();
    // The ellipse the tracker fits to frame 0 of the story.
    let ell = headgesture::vision::Ellipse {
        cx: 159.8,
        cy: 120.0,
        a: 49.5,
        b: 36.7,
        angle_rad: -std::f64::consts::FRAC_PI_2,
    };
    let shape = HeadShape::from_ellipse(
        &ell,
        &k,
        &HeadShapeParams {
            face_width_m: 0.15,
            depth_ratio: 1.2,
        },
    );
    let inv_r2 = Vector3::new(
        1.0 / scene.radii.x.powi(2),
        1.0 / scene.radii.y.powi(2),
        1.0 / scene.radii.z.powi(2),
    );
    for e1 in [
        [10.0f64, 0.0, 0.0],
        [0.0, 10.0, 0.0],
        [0.0, 0.0, 10.0],
        [-8.0, 30.0, 5.0],
    ] {
        let rb = rotation_from_euler([e1[0].to_radians(), e1[1].to_radians(), e1[2].to_radians()]);
        let mut model = Vec::new();
        let mut image = Vec::new();
        for v in (60..180).step_by(4) {
            for u in (100..220).step_by(4) {
                if !ell.contains_scaled(u as f64, v as f64, 0.9) {
                    continue;
                }
                // The true surface point seen at (u, v) in frame 0, moved to the pose, projected.
                let d = Vector3::new(
                    (u as f64 - c.cx) / c.focal_px,
                    (v as f64 - c.cy) / c.focal_px,
                    1.0,
                );
                let oc = -scene.centre;
                let aa: f64 = (0..3).map(|i| d[i] * d[i] * inv_r2[i]).sum();
                let bb: f64 = (0..3).map(|i| 2.0 * oc[i] * d[i] * inv_r2[i]).sum();
                let cc: f64 = (0..3).map(|i| oc[i] * oc[i] * inv_r2[i]).sum::<f64>() - 1.0;
                let disc = bb * bb - 4.0 * aa * cc;
                if disc <= 0.0 {
                    continue;
                }
                let x0 = d * ((-bb - disc.sqrt()) / (2.0 * aa));
                let xb = rb * (x0 - scene.pivot) + scene.pivot;
                let Some(m) = shape.lift(&RigidMotion::identity(), &k, [u as f64, v as f64]) else {
                    continue;
                };
                model.push(m);
                image.push(k.project(&xb).unwrap());
            }
        }
        let (pose, _) = solve_pose(
            &model,
            &image,
            &k,
            &RigidMotion::identity(),
            &PnpParams::default(),
        )
        .unwrap()
        .unwrap();
        let est = headgesture::vision::tracker::angles_deg(&pose);
        for a in 0..3 {
            assert!(
                (est[a] - e1[a]).abs() <= 0.06 * e1[a].abs() + 0.2,
                "true {e1:?}, estimated {est:?}"
            );
        }
    }
}

/// Frames straight into the tracker (no files): a story where the face leaves the picture twice — for 5
/// frames (interpolated) and for 25 frames, after which its texture has changed so the old reference
/// cannot be tracked any more — must flag the gaps, re-initialise, and keep tracking.
#[test]
fn gaps_are_flagged_interpolated_and_the_tracker_reinitialises() {
    use headgesture::vision::input::Frames;
    use headgesture::vision::run::finish_angles;
    use headgesture::vision::tracker::{Tracker, TrackerParams};
    if !default_cascade_path().is_file() {
        eprintln!("skipping: no Haar cascade");
        return;
    }
    let c = calib();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let to_mat = |bgr: Vec<u8>| {
        use opencv::prelude::*;
        let m = opencv::core::Mat::new_rows_cols_with_data(H as i32, (W * 3) as i32, &bgr).unwrap();
        m.reshape(3, H as i32).unwrap().try_clone().unwrap()
    };
    let params = TrackerParams::default();
    let mut tracker = Tracker::stereo(c, params.clone()).unwrap();
    let mut raw = Vec::new();
    let mut quality = Vec::new();
    for k in 0..80 {
        let mut scene = Scene::new();
        scene.no_head = (20..25).contains(&k) || (40..65).contains(&k);
        scene.texture_seed = if k >= 40 { 100 } else { 0 };
        // Slow motion so the interpolation over the short gap is meaningful.
        // After the long gap the head is somewhere else (3 cm to the side, turned 10° more).
        let moved = k >= 40;
        let e = [
            3.0 * (k as f64 * 0.05).sin(),
            4.0 * (k as f64 * 0.04).sin() + if moved { 10.0 } else { 0.0 },
            0.0,
        ];
        let r = rotation_from_euler([e[0].to_radians(), e[1].to_radians(), e[2].to_radians()]);
        let t = Vector3::new(if moved { 0.03 } else { 0.0 }, 0.0, 0.0);
        let frames = Frames {
            index: k,
            left: to_mat(scene.render(&c, 0.0, &r, &t, &mut rng)),
            right: Some(to_mat(scene.render(&c, c.baseline_m, &r, &t, &mut rng))),
        };
        let rec = tracker.process(&frames).unwrap();
        raw.push(rec.angles_deg);
        quality.push(rec.quality);
    }
    assert!(
        quality[20..25].iter().all(|q| *q == Quality::NoFace),
        "{quality:?}"
    );
    assert!(
        quality[40..65].iter().all(|q| *q == Quality::NoFace),
        "{quality:?}"
    );
    let reinit = quality.iter().position(|q| *q == Quality::Reinitialised);
    assert!(
        matches!(reinit, Some(i) if (65..70).contains(&i)),
        "{quality:?}"
    );
    let after = reinit.unwrap_or(0) + 1;
    assert!(quality[after..].iter().all(|q| !q.is_lost()), "{quality:?}");
    assert!(quality[..20].iter().all(|q| !q.is_lost()), "{quality:?}");
    let (angles, interpolated) = finish_angles(&raw, 30.0, &params).unwrap().unwrap();
    assert!(interpolated[20..25].iter().all(|f| *f) && !interpolated[45]);
    assert_eq!(angles.len(), 80);
    // Across the short gap the filled angles stay near the true slow motion.
    for k in 20..25 {
        let e = [3.0 * (k as f64 * 0.05).sin(), 4.0 * (k as f64 * 0.04).sin()];
        assert!((angles.deg[k][0] - e[0]).abs() < 0.5 && (angles.deg[k][1] - e[1]).abs() < 0.5);
    }
}
