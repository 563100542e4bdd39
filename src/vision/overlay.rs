//! The overlay video: the left view with the tracked points, the ellipse E_k and the angles drawn on it, as
//! the workbench shows them. Frames go to [`crate::video::VideoWriter`] (ffmpeg, atomic).

use std::path::Path;

use opencv::core::{Mat, Point, Rect, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;

use super::Result;
use super::tracker::{FrameRecord, Quality};
use crate::video::{Codec, VideoWriter};

/// Draws `rec` onto a copy of the BGR frame.
pub fn draw(bgr: &Mat, rec: &FrameRecord) -> Result<Mat> {
    let mut img = bgr.try_clone()?;
    let lost = rec.quality.is_lost();
    let colour = match rec.quality {
        Quality::Reference => Scalar::new(0.0, 220.0, 0.0, 0.0),
        Quality::Incremental => Scalar::new(0.0, 200.0, 255.0, 0.0),
        Quality::Reinitialised => Scalar::new(255.0, 120.0, 0.0, 0.0),
        _ => Scalar::new(0.0, 0.0, 255.0, 0.0),
    };
    if let Some(e) = rec.ellipse {
        imgproc::ellipse(
            &mut img,
            Point::new(e.cx.round() as i32, e.cy.round() as i32),
            Size::new(e.a.round() as i32, e.b.round() as i32),
            e.angle_rad.to_degrees(),
            0.0,
            360.0,
            colour,
            2,
            imgproc::LINE_AA,
            0,
        )?;
    }
    for p in &rec.points {
        imgproc::circle(
            &mut img,
            Point::new(p[0].round() as i32, p[1].round() as i32),
            2,
            Scalar::new(0.0, 255.0, 255.0, 0.0),
            -1,
            imgproc::LINE_8,
            0,
        )?;
    }
    let text = match rec.angles_deg {
        Some(a) if !lost => format!(
            "{} th {:+.1} ph {:+.1} ps {:+.1} n={}",
            rec.frame, a[0], a[1], a[2], rec.n_valid_3d
        ),
        _ => format!("{} {}", rec.frame, rec.quality.as_str()),
    };
    imgproc::put_text(
        &mut img,
        &text,
        Point::new(6, 18),
        imgproc::FONT_HERSHEY_SIMPLEX,
        0.5,
        colour,
        1,
        imgproc::LINE_AA,
        false,
    )?;
    Ok(img)
}

/// RGB24 bytes of a BGR frame cropped to even width and height (what the encoder accepts).
pub fn rgb_bytes_even(bgr: &Mat) -> Result<(Vec<u8>, u32, u32)> {
    let s = bgr.size()?;
    let (w, h) = (s.width & !1, s.height & !1);
    let crop = Mat::roi(bgr, Rect::new(0, 0, w, h))?;
    let mut rgb = Mat::default();
    imgproc::cvt_color_def(&crop, &mut rgb, imgproc::COLOR_BGR2RGB)?;
    // cvtColor allocates a fresh, continuous matrix.
    Ok((rgb.data_bytes()?.to_vec(), w as u32, h as u32))
}

/// An overlay video being written; created on the first frame.
pub struct OverlayWriter {
    path: std::path::PathBuf,
    fps: f64,
    writer: Option<VideoWriter>,
}

impl OverlayWriter {
    pub fn new(path: &Path, fps: f64) -> Self {
        Self {
            path: path.to_path_buf(),
            fps,
            writer: None,
        }
    }

    pub fn push(&mut self, bgr: &Mat, rec: &FrameRecord) -> Result<()> {
        let img = draw(bgr, rec)?;
        let (bytes, w, h) = rgb_bytes_even(&img)?;
        if self.writer.is_none() {
            self.writer = Some(VideoWriter::create(
                &self.path,
                w,
                h,
                self.fps,
                Codec::H264 { crf: 20 },
                None,
            )?);
        }
        if let Some(wr) = self.writer.as_mut() {
            wr.write_rgb(&bytes)?;
        }
        Ok(())
    }

    pub fn finish(self) -> Result<()> {
        if let Some(w) = self.writer {
            w.finish()?;
        }
        Ok(())
    }
}
