//! A video clip of rendered heads: every frame rendered offscreen, piped to ffmpeg with the speech muxed
//! in, written atomically (a hidden temporary file renamed into place; a failed or cancelled clip leaves
//! nothing behind). `headgesture render` and the workbench's "Render video…" buttons (Synthesis and
//! Transplant panels) both call [`render_clip`].

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::gesture::angles::HeadAngles;
use crate::progress::{Cancelled, Control};
use crate::time::convert_index;
use crate::video::{Codec, VideoError, VideoWriter, ffmpeg_available};

use super::{Gpu, HeadView, OffscreenRenderer, RenderError, side_by_side};

/// One head of the clip: its mesh and camera (`view`; its angles are ignored) and the angle series that
/// moves it.
#[derive(Clone)]
pub struct ClipPane<'a> {
    pub view: HeadView,
    pub angles: &'a HeadAngles,
}

/// What to render.
pub struct ClipSpec<'a> {
    /// The heads, left to right, in equal panes.
    pub panes: Vec<ClipPane<'a>>,
    /// The pane whose series is the clip's clock: its rate is the frame rate and its length the clip's.
    /// The other series follow it in time (nearest frame, held at their last frame).
    pub clock: usize,
    /// Size of one pane in pixels (even numbers; the clip is `panes` times as wide).
    pub pane_width: u32,
    pub pane_height: u32,
    /// MSAA sample count; `None` for the adapter's default (4 on GPUs, 1 on software rasterisers).
    pub msaa: Option<u32>,
    /// Speech muxed into the clip (the clip ends with the shorter of video and audio).
    pub audio: Option<&'a Path>,
    /// H.264 quality (CRF, lower is better; 18 is visually lossless).
    pub crf: u8,
}

/// What was written.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ClipReport {
    pub out: PathBuf,
    pub frames: usize,
    pub rate_hz: f64,
    /// Size of the whole frame.
    pub width: u32,
    pub height: u32,
    pub duration_s: f64,
    pub adapter: String,
    pub msaa_samples: u32,
    pub render_seconds: f64,
    pub frames_per_second: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum ClipError {
    #[error("cannot write {}: a clip needs at least one head", out.display())]
    NoPanes { out: PathBuf },
    #[error("cannot write {}: the clock pane {clock} is not one of the {panes} heads", out.display())]
    Clock {
        out: PathBuf,
        clock: usize,
        panes: usize,
    },
    #[error("cannot write {}: the angle series of head {pane} has no frames", out.display())]
    Empty { out: PathBuf, pane: usize },
    #[error(
        "cannot write {}: the angle series of head {pane} has rate {rate_hz} Hz, not a usable frame rate",
        out.display()
    )]
    Rate {
        out: PathBuf,
        pane: usize,
        rate_hz: f64,
    },
    #[error("cannot write {}: frame {frame} of head {pane} has a non-finite angle", out.display())]
    NonFinite {
        out: PathBuf,
        pane: usize,
        frame: usize,
    },
    #[error(
        "cannot write {}: pane size {width}x{height} must be positive and even (e.g. 640x480)",
        out.display()
    )]
    OddSize {
        out: PathBuf,
        width: u32,
        height: u32,
    },
    #[error(
        "cannot write {}: the `ffmpeg` program is needed to encode video and was not found. Install it \
         (Debian: `apt-get install ffmpeg`, or run scripts/deps)",
        out.display()
    )]
    NoFfmpeg { out: PathBuf },
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error(transparent)]
    Video(#[from] VideoError),
    #[error(transparent)]
    Cancelled(#[from] Cancelled),
}

impl ClipSpec<'_> {
    /// Every check that can be made before the GPU and ffmpeg are started.
    pub fn check(&self, out: &Path) -> Result<(), ClipError> {
        let out = out.to_path_buf();
        if self.panes.is_empty() {
            return Err(ClipError::NoPanes { out });
        }
        if self.clock >= self.panes.len() {
            return Err(ClipError::Clock {
                out,
                clock: self.clock,
                panes: self.panes.len(),
            });
        }
        for (pane, p) in self.panes.iter().enumerate() {
            if p.angles.is_empty() {
                return Err(ClipError::Empty { out, pane });
            }
            if !crate::gesture::angles::rate_is_valid(p.angles.rate_hz) {
                return Err(ClipError::Rate {
                    out,
                    pane,
                    rate_hz: p.angles.rate_hz,
                });
            }
            if let Some(frame) = p
                .angles
                .deg
                .iter()
                .position(|e| !e.iter().all(|a| a.is_finite()))
            {
                return Err(ClipError::NonFinite { out, pane, frame });
            }
        }
        if self.pane_width == 0
            || self.pane_height == 0
            || self.pane_width % 2 == 1
            || self.pane_height % 2 == 1
        {
            return Err(ClipError::OddSize {
                out,
                width: self.pane_width,
                height: self.pane_height,
            });
        }
        Ok(())
    }
}

/// Renders `spec` into the video file `out` (Matroska for .mkv, AVI for .avi, QuickTime for .mov, MP4 for
/// any other name), reporting
/// progress per frame and stopping at the next frame when `ctl` is cancelled (the partial file is removed).
pub fn render_clip(
    spec: &ClipSpec<'_>,
    out: &Path,
    ctl: &Control,
) -> Result<ClipReport, ClipError> {
    spec.check(out)?;
    if !ffmpeg_available() {
        return Err(ClipError::NoFfmpeg {
            out: out.to_path_buf(),
        });
    }
    let clock = spec.panes[spec.clock].angles;
    let heads = spec.panes.len() as u32;
    let frame_w = spec.pane_width * heads;
    let height = spec.pane_height;
    let gpu = Gpu::headless()?;
    let adapter = gpu.describe();
    let mut renderer = match spec.msaa {
        Some(samples) => OffscreenRenderer::with_samples(gpu, frame_w, height, samples)?,
        None => OffscreenRenderer::new(gpu, frame_w, height)?,
    };
    let rects = side_by_side(spec.panes.len(), frame_w, height);
    let mut writer = VideoWriter::create(
        out,
        frame_w,
        height,
        clock.rate_hz,
        Codec::H264 { crf: spec.crf },
        spec.audio,
    )?;
    // The clip ends with the shorter of video and audio: frames past the speech are not rendered.
    let n = match spec.audio.and_then(wav_seconds) {
        Some(secs) => clock
            .len()
            .min(((secs * clock.rate_hz).ceil() as usize).max(1)),
        None => clock.len(),
    };
    let mut rgb = vec![0u8; frame_w as usize * height as usize * 3];
    let started = Instant::now();
    renderer.render_sequence(
        n,
        |k| {
            ctl.check()?;
            Ok::<_, ClipError>(
                spec.panes
                    .iter()
                    .zip(&rects)
                    .map(|(p, r)| {
                        let ang = at_time_of(p.angles, k, clock.rate_hz);
                        (p.view.clone().with_angles(ang), *r)
                    })
                    .collect(),
            )
        },
        |k, rgba| {
            for (dst, src) in rgb.chunks_exact_mut(3).zip(rgba.chunks_exact(4)) {
                dst.copy_from_slice(&src[..3]);
            }
            writer.write_rgb(&rgb)?;
            ctl.report("rendering the video", k as u64 + 1, n as u64);
            Ok(())
        },
    )?;
    let render_seconds = started.elapsed().as_secs_f64();
    // When ffmpeg ended with the speech before the last frames (audio it could not measure), the clip is
    // as long as the frames it took.
    let n = if writer.ended_early() {
        writer.frames()
    } else {
        n
    };
    // A cancel while the encoder flushes (after the last frame) still leaves no file.
    ctl.check()?;
    let Some(out) = writer.finish_if(|| !ctl.is_cancelled())? else {
        return Err(Cancelled.into());
    };
    Ok(ClipReport {
        out,
        frames: n,
        rate_hz: clock.rate_hz,
        width: frame_w,
        height,
        duration_s: n as f64 / clock.rate_hz,
        adapter,
        msaa_samples: renderer.sample_count(),
        render_seconds,
        frames_per_second: n as f64 / render_seconds.max(1e-9),
    })
}

/// The length of a WAV file: from its header when hound reads it, else by decoding it as the analysis
/// does (64-bit float, odd chunks and the other layouts only [`crate::audio::load_wav`] reads).
fn wav_seconds(path: &Path) -> Option<f64> {
    if let Ok(r) = hound::WavReader::open(path) {
        let spec = r.spec();
        if spec.sample_rate > 0
            && !(spec.sample_format == hound::SampleFormat::Float && spec.bits_per_sample != 32)
        {
            return Some(r.duration() as f64 / spec.sample_rate as f64);
        }
    }
    crate::audio::load_wav(path).ok().map(|a| a.duration_s())
}

/// The angles of `s` at the time of frame `k` of a series at `rate_hz` (held at its last frame).
pub fn at_time_of(s: &HeadAngles, k: usize, rate_hz: f64) -> [f64; 3] {
    let j = convert_index(k, rate_hz, s.rate_hz).min(s.len().saturating_sub(1));
    s.deg[j]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn other_series_follow_the_clock() {
        let s = HeadAngles::new(15.0, (0..10).map(|k| [k as f64, 0.0, 0.0]).collect());
        // Frame 4 at 30 Hz is t = 0.1333 s → frame 2 at 15 Hz; beyond the end, the last frame.
        assert_eq!(at_time_of(&s, 4, 30.0)[0], 2.0);
        assert_eq!(at_time_of(&s, 100, 30.0)[0], 9.0);
        assert_eq!(at_time_of(&s, 7, 15.0)[0], 7.0);
        assert_eq!(at_time_of(&s, 70, 15.0)[0], 9.0);
    }

    #[test]
    fn bad_specs_are_refused_before_any_work() {
        let good = HeadAngles::new(30.0, vec![[0.0; 3]; 4]);
        let empty = HeadAngles::new(30.0, vec![]);
        let nan = HeadAngles::new(30.0, vec![[0.0; 3], [f64::NAN, 0.0, 0.0]]);
        let zero_rate = HeadAngles::new(0.0, vec![[0.0; 3]]);
        let view = HeadView::new(super::super::MeshHandle::new(crate::mesh::builtin::head()));
        fn spec<'a>(
            view: &HeadView,
            panes: Vec<&'a HeadAngles>,
            clock: usize,
            w: u32,
        ) -> ClipSpec<'a> {
            ClipSpec {
                panes: panes
                    .into_iter()
                    .map(|a| ClipPane {
                        view: view.clone(),
                        angles: a,
                    })
                    .collect(),
                clock,
                pane_width: w,
                pane_height: 120,
                msaa: None,
                audio: None,
                crf: 18,
            }
        }
        let out = Path::new("/nonexistent/clip.mp4");
        let msg = |s: ClipSpec<'_>| s.check(out).unwrap_err().to_string();
        assert!(msg(spec(&view, vec![], 0, 160)).contains("at least one head"));
        assert!(msg(spec(&view, vec![&good], 1, 160)).contains("clock pane 1"));
        assert!(msg(spec(&view, vec![&good, &empty], 0, 160)).contains("head 1 has no frames"));
        assert!(msg(spec(&view, vec![&nan], 0, 160)).contains("frame 1 of head 0"));
        assert!(msg(spec(&view, vec![&zero_rate], 0, 160)).contains("rate 0 Hz"));
        assert!(
            msg(spec(&view, vec![&good], 0, 161)).contains("161x120 must be positive and even")
        );
        spec(&view, vec![&good, &good], 1, 160).check(out).unwrap();
    }
}
