//! Step 2 of §2.1: the rectangular head region by the boosted Haar cascade of Viola–Jones as improved by
//! Lienhart–Maydt (`haarcascade_frontalface_default.xml` from Debian's opencv-data).
//!
//! The cascade costs about 140 ms on a full 640×480 frame here, so [`FaceDetector::detect`] never runs it at
//! full size: the search region (the whole frame at (re)initialisation, or a window around the last face)
//! is downscaled so that the expected face is about `work_face_px` pixels wide, and the detector's scale
//! range is limited around that size when a previous face is known.

use std::path::Path;

use opencv::core::{Mat, Rect, Size, Vector};
use opencv::imgproc;
use opencv::objdetect::CascadeClassifier;
use opencv::prelude::*;

use super::{Result, VisionError};

pub use crate::gesture::tracker_settings::{DEFAULT_CASCADE, default_cascade_path};

/// A loaded Haar cascade with its downscaling policy.
pub struct FaceDetector {
    cascade: CascadeClassifier,
    /// Width of a face in the downscaled search image (pixels).
    pub work_face_px: f64,
    /// Largest side of the downscaled image when searching a whole frame.
    pub full_frame_max_px: i32,
    pub min_neighbors: i32,
}

impl FaceDetector {
    /// Loads a cascade file; a missing or unreadable cascade is an error naming the file.
    pub fn load(path: &Path) -> Result<Self> {
        let err = |reason: String| VisionError::Cascade {
            path: path.to_path_buf(),
            reason,
        };
        if !path.is_file() {
            return Err(err(
                "no such file (Debian: `apt-get install opencv-data`; or choose another cascade \
                 with `track --cascade` or in the Tracking panel's tracker settings)"
                    .into(),
            ));
        }
        let cascade = CascadeClassifier::new(path).map_err(|e| err(e.message.clone()))?;
        if cascade.empty().map_err(|e| err(e.message.clone()))? {
            return Err(err("not a Haar cascade OpenCV can load".into()));
        }
        Ok(Self {
            cascade,
            work_face_px: 60.0,
            full_frame_max_px: 240,
            min_neighbors: 4,
        })
    }

    /// The largest face in `gray` (8-bit, full frame), searched in `around` grown by half its size on each
    /// side when given (a previous face), else in the whole frame. Coordinates are full-frame pixels.
    pub fn detect(&mut self, gray: &Mat, around: Option<Rect>) -> Result<Option<Rect>> {
        let size = gray.size()?;
        let frame = Rect::new(0, 0, size.width, size.height);
        let (region, scale, min_px, max_px) = match around {
            Some(f) if f.width > 0 && f.height > 0 => {
                let grown = Rect::new(
                    f.x - f.width / 2,
                    f.y - f.height / 2,
                    f.width * 2,
                    f.height * 2,
                );
                let region = intersect(grown, frame);
                let scale = (self.work_face_px / f.width as f64).min(1.0);
                let w = f.width as f64 * scale;
                (region, scale, (w * 0.6) as i32, (w * 1.6).ceil() as i32)
            }
            _ => {
                let side = size.width.max(size.height) as f64;
                let scale = (self.full_frame_max_px as f64 / side).min(1.0);
                (frame, scale, 24, 0)
            }
        };
        if region.width < 24 || region.height < 24 {
            return Ok(None);
        }
        let crop = Mat::roi(gray, region)?;
        let mut small = Mat::default();
        let target = Size::new(
            ((region.width as f64 * scale).round() as i32).max(24),
            ((region.height as f64 * scale).round() as i32).max(24),
        );
        imgproc::resize(&crop, &mut small, target, 0.0, 0.0, imgproc::INTER_AREA)?;
        let mut eq = Mat::default();
        imgproc::equalize_hist(&small, &mut eq)?;
        let mut faces = Vector::<Rect>::new();
        self.cascade.detect_multi_scale(
            &eq,
            &mut faces,
            1.1,
            self.min_neighbors,
            0,
            Size::new(min_px.max(24), min_px.max(24)),
            Size::new(max_px, max_px),
        )?;
        let sx = region.width as f64 / target.width as f64;
        let sy = region.height as f64 / target.height as f64;
        Ok(faces.iter().max_by_key(|r| r.width * r.height).map(|r| {
            Rect::new(
                region.x + (r.x as f64 * sx).round() as i32,
                region.y + (r.y as f64 * sy).round() as i32,
                (r.width as f64 * sx).round() as i32,
                (r.height as f64 * sy).round() as i32,
            )
        }))
    }
}

/// `r` grown by `margin` pixels on every side and clipped to `within`.
pub fn grow_within(r: Rect, margin: i32, within: Rect) -> Rect {
    intersect(
        Rect::new(
            r.x - margin,
            r.y - margin,
            r.width + 2 * margin,
            r.height + 2 * margin,
        ),
        within,
    )
}

/// Intersection of two rectangles (empty rectangles have zero size).
pub fn intersect(a: Rect, b: Rect) -> Rect {
    let x0 = a.x.max(b.x);
    let y0 = a.y.max(b.y);
    let x1 = (a.x + a.width).min(b.x + b.width);
    let y1 = (a.y + a.height).min(b.y + b.height);
    Rect::new(x0, y0, (x1 - x0).max(0), (y1 - y0).max(0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intersection() {
        let r = intersect(Rect::new(-10, 5, 30, 30), Rect::new(0, 0, 15, 100));
        assert_eq!(r, Rect::new(0, 5, 15, 30));
        assert_eq!(
            intersect(Rect::new(0, 0, 5, 5), Rect::new(10, 10, 5, 5)).width,
            0
        );
    }

    #[test]
    fn missing_cascade_names_the_file() {
        let e = FaceDetector::load(Path::new("/nonexistent/cascade.xml"))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("/nonexistent/cascade.xml"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.xml");
        std::fs::write(&p, "<opencv_storage></opencv_storage>").unwrap();
        let e = FaceDetector::load(&p).err().unwrap().to_string();
        assert!(e.contains("bad.xml"), "{e}");
    }

    #[test]
    fn no_face_in_a_blank_image() {
        let path = default_cascade_path();
        if !path.is_file() {
            eprintln!("skipping: no cascade at {}", path.display());
            return;
        }
        let mut d = FaceDetector::load(&path).unwrap();
        let gray =
            Mat::new_rows_cols_with_default(240, 320, opencv::core::CV_8UC1, 128.into()).unwrap();
        assert!(d.detect(&gray, None).unwrap().is_none());
        assert!(
            d.detect(&gray, Some(Rect::new(100, 60, 80, 80)))
                .unwrap()
                .is_none()
        );
    }
}
