//! Shared helpers of the render tests: a GPU or a printed reason to skip, the shared meshes, silhouettes.
#![allow(dead_code)]

use std::path::PathBuf;

pub mod video;

use headgesture::mesh::{self, Mesh, Placement};
use headgesture::render::{Gpu, OffscreenRenderer, RenderError};

/// An offscreen renderer, or `None` after printing why the test is skipped (no GPU adapter).
pub fn renderer(width: u32, height: u32) -> Option<OffscreenRenderer> {
    renderer_with_samples(width, height, None)
}

/// As [`renderer`] with an MSAA sample count (`None`: the renderer's default for the adapter).
pub fn renderer_with_samples(
    width: u32,
    height: u32,
    samples: Option<u32>,
) -> Option<OffscreenRenderer> {
    match Gpu::headless() {
        Ok(gpu) => {
            eprintln!("rendering on {}", gpu.describe());
            let r = match samples {
                Some(n) => OffscreenRenderer::with_samples(gpu, width, height, n),
                None => OffscreenRenderer::new(gpu, width, height),
            };
            Some(r.expect("offscreen renderer"))
        }
        Err(e @ RenderError::NoAdapter(_)) => {
            eprintln!("skipping: {e}");
            None
        }
        Err(e) => panic!("GPU set-up failed: {e}"),
    }
}

pub fn shared_mesh_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/meshes")
        .join(name)
}

/// The Lee Perry-Smith scan, or `None` after printing why it is skipped.
pub fn lee_perry_smith() -> Option<Mesh> {
    let p = shared_mesh_path("LeePerrySmith.glb");
    if !p.exists() {
        eprintln!(
            "skipping the Lee Perry-Smith mesh: {} is absent",
            p.display()
        );
        return None;
    }
    Some(mesh::load(&p, &Placement::default()).expect("LeePerrySmith.glb loads"))
}

/// Centroid `(x, y)` in pixels and area of the pixels whose alpha exceeds one half.
pub fn silhouette(img: &image::RgbaImage) -> (f64, f64, usize) {
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
    for (x, y, p) in img.enumerate_pixels() {
        if p[3] > 127 {
            sx += x as f64;
            sy += y as f64;
            n += 1;
        }
    }
    if n == 0 {
        (f64::NAN, f64::NAN, 0)
    } else {
        (sx / n as f64, sy / n as f64, n)
    }
}

/// Orientation (degrees, counter-clockwise on screen, in (−90, 90]) of the principal axis of the pixels whose
/// alpha exceeds one half, and the ratio of the principal second moments (≥ 1; near 1 = ill-defined axis).
pub fn principal_axis_deg(img: &image::RgbaImage) -> (f64, f64) {
    let (cx, cy, n) = silhouette(img);
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for (x, y, p) in img.enumerate_pixels() {
        if p[3] > 127 {
            let dx = x as f64 - cx;
            let dy = -(y as f64 - cy); // y up
            sxx += dx * dx;
            syy += dy * dy;
            sxy += dx * dy;
        }
    }
    let n = n.max(1) as f64;
    let (sxx, syy, sxy) = (sxx / n, syy / n, sxy / n);
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let tr = sxx + syy;
    let det = sxx * syy - sxy * sxy;
    let disc = (tr * tr / 4.0 - det).max(0.0).sqrt();
    let (l1, l2) = (tr / 2.0 + disc, (tr / 2.0 - disc).max(1e-9));
    (angle.to_degrees(), l1 / l2)
}
