//! Writing video files through the `ffmpeg` program (core: no OpenCV needed), for the synthetic speaker's
//! stereo videos and the rendered animation clips.
//!
//! Frames are raw RGB24 piped into `ffmpeg`; the output goes to a temporary file next to the target and is
//! renamed over it when ffmpeg succeeds, so a failed or cancelled encode never leaves a broken file behind.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::thread::JoinHandle;

/// The containers a written video takes from its file extension (`.mkv` Matroska, `.avi`, `.mov`,
/// `.mp4`); any other extension is written as MP4.
pub const WRITTEN_EXTENSIONS: &[&str] = &["mp4", "mkv", "avi", "mov"];

/// How the frames are encoded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Codec {
    /// Lossless H.264 in RGB (`libx264rgb -qp 0`): exact pixels, read back by OpenCV's FFmpeg backend.
    /// Use `.mkv` or `.avi`.
    LosslessRgb,
    /// FFV1 lossless (`.mkv` or `.avi`).
    Ffv1,
    /// H.264 yuv420p at the given CRF (lower is better, 18 is visually lossless): for clips people watch.
    /// Use `.mp4`.
    H264 { crf: u8 },
}

#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    #[error(
        "cannot run `ffmpeg` to write {}: {reason}. Install it (Debian: `apt-get install ffmpeg`, or run scripts/deps)",
        path.display()
    )]
    NoFfmpeg { path: PathBuf, reason: String },
    #[error("{}: frame {frame} has {got} bytes, expected {expected} ({width}x{height} RGB)", path.display())]
    FrameSize {
        path: PathBuf,
        frame: usize,
        expected: usize,
        got: usize,
        width: u32,
        height: u32,
    },
    #[error("{}: ffmpeg failed: {message}", path.display())]
    Ffmpeg { path: PathBuf, message: String },
    #[error("{}: width and height must be positive and even, got {width}x{height}", path.display())]
    BadSize {
        path: PathBuf,
        width: u32,
        height: u32,
    },
}

/// True when an `ffmpeg` program can be started.
pub fn ffmpeg_available() -> bool {
    program_available("ffmpeg")
}

/// True when `program -version` runs and succeeds (ffmpeg, ffprobe, ...).
pub fn program_available(program: &str) -> bool {
    Command::new(program)
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
}

/// A video being written; call [`VideoWriter::finish`] to complete it.
pub struct VideoWriter {
    path: PathBuf,
    tmp: PathBuf,
    width: u32,
    height: u32,
    frames: usize,
    child: Child,
    stdin: Option<ChildStdin>,
    stderr: Option<JoinHandle<String>>,
    /// Speech is muxed in (with `-shortest`, so ffmpeg may stop reading frames when the speech ends).
    has_audio: bool,
    /// ffmpeg finished successfully before all frames were written: the speech was shorter.
    ended: bool,
}

impl VideoWriter {
    /// Starts ffmpeg writing `path` at `fps` frames per second; `audio` (a WAV) is muxed in when given.
    pub fn create(
        path: &Path,
        width: u32,
        height: u32,
        fps: f64,
        codec: Codec,
        audio: Option<&Path>,
    ) -> Result<Self, VideoError> {
        if width == 0 || height == 0 || width % 2 == 1 || height % 2 == 1 {
            return Err(VideoError::BadSize {
                path: path.to_path_buf(),
                width,
                height,
            });
        }
        let dir = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        if let Err(e) = std::fs::create_dir_all(dir) {
            return Err(VideoError::Ffmpeg {
                path: path.to_path_buf(),
                message: format!("cannot create folder {}: {e}", dir.display()),
            });
        }
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("mkv")
            .to_ascii_lowercase();
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        // Unique per writer, so two encoders of the same file in one process never share a temporary.
        static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let serial = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let tmp = dir.join(format!(".{name}.tmp-{}-{serial}.{ext}", std::process::id()));
        let format = match ext.as_str() {
            "mkv" => "matroska",
            "avi" => "avi",
            "mov" => "mov",
            _ => "mp4",
        };
        let mut cmd = Command::new("ffmpeg");
        cmd.args(["-hide_banner", "-loglevel", "error", "-nostats", "-y"]);
        cmd.args(["-f", "rawvideo", "-pix_fmt", "rgb24"]);
        cmd.args(["-s", &format!("{width}x{height}"), "-r", &format!("{fps}")]);
        cmd.args(["-i", "-"]);
        if let Some(a) = audio {
            cmd.arg("-i").arg(a);
        }
        // The same frames give the same file: no random segment id, date or encoder version in the
        // container or the streams (Matroska writes a random SegmentUID and the date otherwise).
        cmd.args(["-fflags", "+bitexact", "-flags:v", "+bitexact"]);
        if audio.is_some() {
            cmd.args(["-flags:a", "+bitexact"]);
        }
        match codec {
            Codec::LosslessRgb => {
                cmd.args(["-c:v", "libx264rgb", "-qp", "0", "-preset", "ultrafast"]);
            }
            Codec::Ffv1 => {
                cmd.args(["-c:v", "ffv1", "-level", "3"]);
            }
            Codec::H264 { crf } => {
                cmd.args([
                    "-c:v", "libx264", "-pix_fmt", "yuv420p", "-preset", "veryfast",
                ]);
                cmd.args(["-crf", &crf.to_string()]);
                if format == "mp4" {
                    cmd.args(["-movflags", "+faststart"]);
                }
            }
        }
        if audio.is_some() {
            cmd.args([
                "-c:a",
                if format == "avi" { "pcm_s16le" } else { "aac" },
                "-shortest",
            ]);
        }
        cmd.args(["-f", format]).arg(&tmp);
        cmd.stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        let mut child = cmd.spawn().map_err(|e| VideoError::NoFfmpeg {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        let stdin = child.stdin.take();
        let stderr = child.stderr.take().map(|mut s| {
            std::thread::spawn(move || {
                let mut text = String::new();
                let _ = s.read_to_string(&mut text);
                text
            })
        });
        Ok(Self {
            path: path.to_path_buf(),
            tmp,
            width,
            height,
            frames: 0,
            child,
            stdin,
            stderr,
            has_audio: audio.is_some(),
            ended: false,
        })
    }

    /// True when ffmpeg has stopped taking frames because the speech ended (the clip ends with the
    /// shorter of video and audio): later frames are dropped, and [`Self::finish`] keeps the clip.
    pub fn ended_early(&self) -> bool {
        self.ended
    }

    /// Number of frames written to the encoder so far (after [`Self::ended_early`], ffmpeg may have
    /// dropped the last few it had buffered).
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Appends one RGB24 frame (`width * height * 3` bytes, rows top to bottom).
    pub fn write_rgb(&mut self, rgb: &[u8]) -> Result<(), VideoError> {
        let expected = self.width as usize * self.height as usize * 3;
        if rgb.len() != expected {
            return Err(VideoError::FrameSize {
                path: self.path.clone(),
                frame: self.frames,
                expected,
                got: rgb.len(),
                width: self.width,
                height: self.height,
            });
        }
        if self.ended {
            return Ok(());
        }
        let Some(stdin) = self.stdin.as_mut() else {
            return Err(self.failure("the encoder is already closed".into()));
        };
        if let Err(e) = stdin.write_all(rgb) {
            // ffmpeg stopped reading: it ended with the speech (`-shortest`), or it died.
            self.stdin = None;
            let status = self.child.wait();
            if self.has_audio
                && e.kind() == std::io::ErrorKind::BrokenPipe
                && status.as_ref().is_ok_and(|s| s.success())
            {
                self.ended = true;
                return Ok(());
            }
            let msg = self
                .stderr
                .take()
                .and_then(|h| h.join().ok())
                .unwrap_or_default();
            let _ = std::fs::remove_file(&self.tmp);
            let status = match status {
                Ok(s) => format!("ffmpeg {s}"),
                Err(w) => format!("waiting for ffmpeg: {w}"),
            };
            return Err(self.failure(format!(
                "writing frame {}: {e} ({status}){}",
                self.frames,
                if msg.trim().is_empty() {
                    String::new()
                } else {
                    format!(": {}", msg.trim())
                }
            )));
        }
        self.frames += 1;
        Ok(())
    }

    fn failure(&self, message: String) -> VideoError {
        VideoError::Ffmpeg {
            path: self.path.clone(),
            message,
        }
    }

    /// Closes the stream, waits for ffmpeg and moves the finished file into place.
    pub fn finish(self) -> Result<PathBuf, VideoError> {
        let path = self.path.clone();
        self.finish_if(|| true)?.ok_or_else(|| VideoError::Ffmpeg {
            path,
            message: "the finished file was not kept".into(),
        })
    }

    /// As [`Self::finish`], but asks `keep` once ffmpeg has finished, just before the file is moved into
    /// place: when it says no (the user cancelled while the encoder was flushing), the temporary file is
    /// removed and `Ok(None)` returned.
    pub fn finish_if(mut self, keep: impl FnOnce() -> bool) -> Result<Option<PathBuf>, VideoError> {
        drop(self.stdin.take());
        let status = match self.child.wait() {
            Ok(s) => s,
            Err(e) => {
                let _ = std::fs::remove_file(&self.tmp);
                return Err(self.failure(e.to_string()));
            }
        };
        let msg = self
            .stderr
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default();
        if !status.success() {
            let _ = std::fs::remove_file(&self.tmp);
            return Err(self.failure(format!("exit status {status}: {}", msg.trim())));
        }
        if !keep() {
            let _ = std::fs::remove_file(&self.tmp);
            return Ok(None);
        }
        if let Err(e) = std::fs::rename(&self.tmp, &self.path) {
            let _ = std::fs::remove_file(&self.tmp);
            return Err(self.failure(format!("renaming: {e}")));
        }
        Ok(Some(self.path.clone()))
    }
}

impl Drop for VideoWriter {
    fn drop(&mut self) {
        // Not finished (error or cancel): stop ffmpeg and remove the partial file. (After a finish the
        // temporary has been renamed or removed already; its name is this writer's own.)
        if self.stdin.is_some() {
            drop(self.stdin.take());
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        let _ = std::fs::remove_file(&self.tmp);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_a_lossless_video_or_reports_missing_ffmpeg() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.mkv");
        if !ffmpeg_available() {
            eprintln!("skipping: ffmpeg is not installed");
            return;
        }
        let mut w = VideoWriter::create(&p, 32, 16, 30.0, Codec::LosslessRgb, None).unwrap();
        for i in 0..10u8 {
            w.write_rgb(&vec![i * 20; 32 * 16 * 3]).unwrap();
        }
        let e = w.write_rgb(&[0; 5]).unwrap_err().to_string();
        assert!(e.contains("frame 10") && e.contains("t.mkv"), "{e}");
        assert_eq!(w.frames(), 10);
        w.finish().unwrap();
        assert!(std::fs::metadata(&p).unwrap().len() > 0);
        // No temporary file left behind.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    /// A 640×480 H.264 writer of `dir/name` with `samples` of 16 kHz speech muxed in (`dir/short.wav`).
    fn writer_with_speech(dir: &Path, name: &str, samples: Vec<f32>) -> (PathBuf, VideoWriter) {
        let wav = dir.join("short.wav");
        crate::audio::write_wav(
            &wav,
            &crate::audio::Audio {
                sample_rate_hz: 16_000,
                samples,
            },
        )
        .unwrap();
        let p = dir.join(name);
        let w =
            VideoWriter::create(&p, 640, 480, 30.0, Codec::H264 { crf: 30 }, Some(&wav)).unwrap();
        (p, w)
    }

    /// With speech shorter than the frames, ffmpeg (`-shortest`) stops reading and closes the pipe: the
    /// clip is kept, as long as the speech, and the frames after it are dropped without an error.
    #[test]
    fn speech_shorter_than_the_frames_ends_the_clip_instead_of_failing() {
        if !ffmpeg_available() {
            eprintln!("skipping: ffmpeg is not installed");
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        let speech = (0..3_200).map(|i| (i as f32 * 0.05).sin() * 0.2).collect();
        let (p, mut w) = writer_with_speech(dir.path(), "clip.mp4", speech);
        // 20 s of large frames: far more than the pipe buffers after the 0.2 s of speech.
        let frame = vec![90u8; 640 * 480 * 3];
        for k in 0..600 {
            w.write_rgb(&frame)
                .unwrap_or_else(|e| panic!("frame {k}: {e}"));
        }
        assert!(w.ended_early(), "ffmpeg took all 600 frames");
        assert!(w.frames() < 600, "{}", w.frames());
        w.finish().unwrap();
        assert!(std::fs::metadata(&p).unwrap().len() > 0);
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 2, "{names:?}");
    }

    #[test]
    fn a_dropped_writer_that_ended_early_leaves_no_file() {
        if !ffmpeg_available() {
            eprintln!("skipping: ffmpeg is not installed");
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        let (_, mut w) = writer_with_speech(dir.path(), "clip.mkv", vec![0.0; 1_600]);
        let frame = vec![10u8; 640 * 480 * 3];
        for _ in 0..600 {
            w.write_rgb(&frame).unwrap();
        }
        assert!(w.ended_early());
        drop(w); // a cancel after the speech ended
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "only the speech"
        );
    }

    #[test]
    fn odd_size_is_rejected() {
        let e = VideoWriter::create(Path::new("/tmp/x.mkv"), 31, 16, 30.0, Codec::Ffv1, None);
        assert!(matches!(e, Err(VideoError::BadSize { .. })));
    }
}
