//! Video frames for the Tracking and Segments panels, decoded by the `ffmpeg` program on a worker thread
//! per video (the core path: no OpenCV needed). The UI asks for frame `k` and shows the newest frame that
//! has arrived; playing forward reads on from the running decoder, a jump restarts it with an accurate
//! seek (`-ss` before `-i`). Frames come as RGB24.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Mutex};

use crate::corpus::probe::probe_video;

/// One decoded frame.
#[derive(Clone)]
pub struct Frame {
    pub index: usize,
    pub width: u32,
    pub height: u32,
    pub rgb: Arc<Vec<u8>>,
}

#[derive(Default)]
struct Shared {
    frame: Option<Frame>,
    error: Option<String>,
    size: Option<(u32, u32, usize)>,
}

/// A video being read; dropping it stops the worker and its ffmpeg.
pub struct FrameReader {
    pub path: PathBuf,
    tx: Sender<usize>,
    shared: Arc<Mutex<Shared>>,
    last_request: Option<usize>,
}

impl FrameReader {
    /// Starts the worker. `wake` is called whenever a frame arrives (egui's `request_repaint`).
    pub fn open(path: &Path, rate_hz: f64, wake: Arc<dyn Fn() + Send + Sync>) -> Self {
        let (tx, rx) = channel::<usize>();
        let shared = Arc::new(Mutex::new(Shared::default()));
        let s2 = shared.clone();
        let p2 = path.to_path_buf();
        let spawned = std::thread::Builder::new()
            .name(format!("frames: {}", path.display()))
            .spawn(move || worker(&p2, rate_hz, rx, &s2, &*wake));
        if let Err(e) = spawned
            && let Ok(mut s) = shared.lock()
        {
            s.error = Some(format!("cannot start the video reader: {e}"));
        }
        Self {
            path: path.to_path_buf(),
            tx,
            shared,
            last_request: None,
        }
    }

    /// Asks for frame `k` (cheap; repeated requests for the same frame are ignored).
    pub fn request(&mut self, k: usize) {
        if self.last_request != Some(k) {
            self.last_request = Some(k);
            // The worker is gone only after an error, which `error()` reports.
            let _ = self.tx.send(k);
        }
    }

    /// The newest frame decoded.
    pub fn latest(&self) -> Option<Frame> {
        self.shared.lock().ok().and_then(|s| s.frame.clone())
    }

    pub fn error(&self) -> Option<String> {
        self.shared.lock().ok().and_then(|s| s.error.clone())
    }

    /// `(width, height, frames)` once probed.
    pub fn size(&self) -> Option<(u32, u32, usize)> {
        self.shared.lock().ok().and_then(|s| s.size)
    }
}

struct Decoder {
    child: Child,
    out: ChildStdout,
    next: usize,
}

impl Drop for Decoder {
    fn drop(&mut self) {
        // The decoder may already have exited at the end of the file.
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn start(path: &Path, k: usize, rate_hz: f64) -> Result<Decoder, String> {
    let t = ((k as f64 - 0.25) / rate_hz).max(0.0);
    let mut child = Command::new("ffmpeg")
        .args(["-v", "error", "-nostdin", "-ss", &format!("{t:.4}"), "-i"])
        .arg(path)
        .args(["-an", "-f", "rawvideo", "-pix_fmt", "rgb24", "-"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| {
            format!("cannot run ffmpeg ({e}); install it (Debian: apt-get install ffmpeg)")
        })?;
    let out = child.stdout.take().ok_or("ffmpeg gave no output pipe")?;
    Ok(Decoder {
        child,
        out,
        next: k,
    })
}

/// Frames read on from the running decoder instead of seeking when the jump forward is at most this.
const READ_AHEAD_FRAMES: usize = 45;

fn worker(
    path: &Path,
    rate_hz: f64,
    rx: Receiver<usize>,
    shared: &Mutex<Shared>,
    wake: &(dyn Fn() + Send + Sync),
) {
    let set_error = |e: String| {
        if let Ok(mut s) = shared.lock() {
            s.error = Some(e);
        }
        wake();
    };
    let info = match probe_video(path) {
        Ok(i) => i,
        Err(e) => return set_error(format!("{}: {e}", path.display())),
    };
    let (w, h) = (info.width, info.height);
    if let Ok(mut s) = shared.lock() {
        s.size = Some((w, h, info.frames));
    }
    let frame_bytes = w as usize * h as usize * 3;
    let rate_hz = if rate_hz > 0.0 { rate_hz } else { info.rate_hz };
    let mut dec: Option<Decoder> = None;
    let mut shown: Option<usize> = None;
    while let Ok(mut want) = rx.recv() {
        // Only the newest request matters.
        while let Ok(k) = rx.try_recv() {
            want = k;
        }
        let want = want.min(info.frames.saturating_sub(1));
        if shown == Some(want) {
            continue;
        }
        let reuse = dec
            .as_ref()
            .is_some_and(|d| want >= d.next && want - d.next <= READ_AHEAD_FRAMES);
        if !reuse {
            // Stop the old decoder before starting the new one.
            drop(dec.take());
            match start(path, want, rate_hz) {
                Ok(d) => dec = Some(d),
                Err(e) => return set_error(e),
            }
        }
        let Some(d) = dec.as_mut() else { continue };
        let mut buf = vec![0u8; frame_bytes];
        let mut ok = true;
        while d.next <= want {
            if let Err(e) = d.out.read_exact(&mut buf) {
                ok = false;
                if d.next == 0 {
                    set_error(format!("{}: cannot decode: {e}", path.display()));
                }
                break;
            }
            d.next += 1;
        }
        if !ok {
            dec = None;
            continue;
        }
        shown = Some(want);
        if let Ok(mut s) = shared.lock() {
            s.frame = Some(Frame {
                index: want,
                width: w,
                height: h,
                rgb: Arc::new(buf),
            });
        }
        wake();
    }
}

/// A texture that follows a [`FrameReader`]: uploads a frame when a new one arrived.
pub struct FrameTexture {
    pub reader: FrameReader,
    texture: Option<egui::TextureHandle>,
    shown: Option<usize>,
}

impl FrameTexture {
    pub fn new(reader: FrameReader) -> Self {
        Self {
            reader,
            texture: None,
            shown: None,
        }
    }

    /// Requests frame `k` and returns the texture of the newest frame (and its index).
    pub fn update(
        &mut self,
        ctx: &egui::Context,
        k: usize,
    ) -> Option<(&egui::TextureHandle, usize)> {
        self.reader.request(k);
        if let Some(f) = self.reader.latest()
            && self.shown != Some(f.index)
        {
            let img = egui::ColorImage::from_rgb([f.width as usize, f.height as usize], &f.rgb);
            match &mut self.texture {
                Some(t) => t.set(img, egui::TextureOptions::LINEAR),
                None => {
                    self.texture = Some(ctx.load_texture(
                        format!("frame {}", self.reader.path.display()),
                        img,
                        egui::TextureOptions::LINEAR,
                    ))
                }
            }
            self.shown = Some(f.index);
        }
        let shown = self.shown?;
        self.texture.as_ref().map(|t| (t, shown))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::video::{Codec, VideoWriter, ffmpeg_available};
    use std::time::{Duration, Instant};

    #[test]
    fn reads_the_requested_frames() {
        if !ffmpeg_available() {
            eprintln!("skipping: no ffmpeg");
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ramp.mkv");
        let (w, h) = (32u32, 16u32);
        let mut vw = VideoWriter::create(&path, w, h, 30.0, Codec::Ffv1, None).unwrap();
        for k in 0..120u32 {
            // Frame k is a flat grey of level 2k: the decoded value tells the frame.
            let v = (2 * k) as u8;
            vw.write_rgb(&vec![v; (w * h * 3) as usize]).unwrap();
        }
        vw.finish().unwrap();
        let mut r = FrameReader::open(&path, 30.0, Arc::new(|| {}));
        for k in [0usize, 1, 2, 50, 51, 100, 10] {
            r.request(k);
            let t0 = Instant::now();
            loop {
                if let Some(f) = r.latest()
                    && f.index == k
                {
                    assert_eq!(f.rgb[0], (2 * k) as u8, "frame {k}");
                    break;
                }
                assert!(r.error().is_none(), "{:?}", r.error());
                assert!(
                    t0.elapsed() < Duration::from_secs(20),
                    "frame {k} never came"
                );
                std::thread::sleep(Duration::from_millis(2));
            }
        }
        assert_eq!(r.size(), Some((w, h, 120)));
        let bad = FrameReader::open(&dir.path().join("missing.mkv"), 30.0, Arc::new(|| {}));
        let t0 = Instant::now();
        while bad.error().is_none() && t0.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(5));
        }
        assert!(bad.error().unwrap().contains("missing.mkv"));
    }
}
