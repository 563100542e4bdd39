//! Per-step costs of the tracker (feature `vision`) on a real face frame placed in a 640×480 canvas:
//! the Haar cascade at full size (what the design avoids), on the downscaled full frame (at
//! (re)initialisation) and in a window around the last face (every K frames); pyramidal LK of 150 points
//! with the forward–backward check; SAD disparity of 150 points. Sizes are in the ids.
//! Run: `cargo bench --bench vision` (needs `../shared/data` and Debian's cascade; skips otherwise).

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use headgesture::vision::Ellipse;
use headgesture::vision::face::{FaceDetector, default_cascade_path};
use headgesture::vision::flow::{self, LkParams};
use headgesture::vision::input::FrameSource;
use headgesture::vision::stereo::{self, BandPass, SadParams};
use opencv::core::{Mat, Rect, Size, Vector};
use opencv::prelude::*;
use opencv::{core, imgproc, objdetect::CascadeClassifier};

fn canvas() -> Option<Mat> {
    let clip =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/sadtalker/talking_head_512.mp4");
    if !clip.is_file() || !default_cascade_path().is_file() {
        eprintln!("skipping: {} or the cascade is absent", clip.display());
        return None;
    }
    let f = FrameSource::mono(&clip).ok()?.read().ok()??;
    let mut small = Mat::default();
    imgproc::resize(
        &f.left,
        &mut small,
        Size::new(400, 400),
        0.0,
        0.0,
        imgproc::INTER_AREA,
    )
    .ok()?;
    let mut big =
        Mat::new_rows_cols_with_default(480, 640, core::CV_8UC3, core::Scalar::all(90.0)).ok()?;
    let mut roi = Mat::roi_mut(&mut big, Rect::new(120, 40, 400, 400)).ok()?;
    small.copy_to(&mut roi).ok()?;
    Some(big)
}

/// `gray` moved by (dx, dy) pixels.
fn shift(gray: &Mat, dx: f64, dy: f64) -> Mat {
    let mut out = Mat::default();
    let m = Mat::from_slice_2d(&[[1.0f64, 0.0, dx], [0.0, 1.0, dy]]).unwrap();
    imgproc::warp_affine(
        gray,
        &mut out,
        &m,
        Size::new(640, 480),
        imgproc::INTER_LINEAR,
        core::BORDER_REFLECT,
        core::Scalar::default(),
    )
    .unwrap();
    out
}

fn bench(c: &mut Criterion) {
    let Some(frame) = canvas() else { return };
    let gray = flow::gray(&frame).unwrap();
    let mut det = FaceDetector::load(&default_cascade_path()).unwrap();
    let face = det
        .detect(&gray, None)
        .unwrap()
        .expect("a face in the canvas");
    let mut g = c.benchmark_group("vision");
    g.sample_size(20);
    let mut full = CascadeClassifier::new(default_cascade_path()).unwrap();
    g.bench_function("haar_full_size_640x480", |b| {
        b.iter(|| {
            let mut v = Vector::<Rect>::new();
            full.detect_multi_scale(&gray, &mut v, 1.1, 4, 0, Size::new(24, 24), Size::new(0, 0))
                .unwrap();
            v
        })
    });
    g.bench_function("haar_downscaled_640x480", |b| {
        b.iter(|| det.detect(&gray, None).unwrap())
    });
    g.bench_function("haar_window_640x480", |b| {
        b.iter(|| det.detect(&gray, Some(face)).unwrap())
    });
    let e = Ellipse {
        cx: (face.x + face.width / 2) as f64,
        cy: (face.y + face.height / 2) as f64,
        a: face.height as f64 * 0.6,
        b: face.width as f64 * 0.45,
        angle_rad: std::f64::consts::FRAC_PI_2,
    };
    let p = LkParams::default();
    let pts = flow::select_features(&gray, &e, 0.9, 150, 6.0, 0.001).unwrap();
    let pyr0 = flow::pyramid(&gray, &p).unwrap();
    let shifted = shift(&gray, 1.5, -0.7);
    let pyr1 = flow::pyramid(&shifted, &p).unwrap();
    g.bench_function(format!("lk_fb_{}_points_640x480", pts.len()), |b| {
        b.iter(|| flow::track(&pyr0, &pyr1, &pts, None, &p).unwrap())
    });
    g.bench_function("lk_pyramid_640x480", |b| {
        b.iter(|| flow::pyramid(&shifted, &p).unwrap())
    });
    let region = e.window(1.3, 640, 480);
    let sp = SadParams {
        min_disparity_px: 10,
        max_disparity_px: 60,
        ..SadParams::default()
    };
    let left = stereo::band_pass(&gray, region, &BandPass::default()).unwrap();
    // The right view: the left one moved 30 px to the left (disparity 30).
    let right_img = shift(&gray, -30.0, 0.0);
    let right = stereo::band_pass(
        &right_img,
        stereo::right_region(region, &sp, 640, 480),
        &BandPass::default(),
    )
    .unwrap();
    g.bench_function(format!("sad_{}_points_range_50", pts.len()), |b| {
        b.iter(|| {
            pts.iter()
                .filter(|q| {
                    stereo::disparity_at(&left, &right, q[0] as f64, q[1] as f64, &sp).is_ok()
                })
                .count()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
