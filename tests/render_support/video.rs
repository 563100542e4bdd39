//! Reading back the videos the renderer writes: ffprobe's stream summary, one decoded frame, and how far
//! a pane of a frame is from a reference render.

use std::path::Path;
use std::process::Command;

/// ffprobe's summary of a video's streams (`codec_type=video|width=…|height=…|nb_frames=…` lines), or
/// `None` when ffprobe cannot be run.
pub fn probe(path: &Path) -> Option<String> {
    let out = Command::new("ffprobe")
        .args(["-v", "error", "-show_entries"])
        .args(["stream=codec_type,width,height,nb_frames", "-of", "compact"])
        .arg(path)
        .output()
        .ok()?;
    Some(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// True when ffmpeg and ffprobe both run (else a reason is printed).
pub fn ffmpeg_tools_or_skip() -> bool {
    let ok = headgesture::video::ffmpeg_available() && probe(Path::new("/dev/null")).is_some();
    if !ok {
        eprintln!("skipping the video checks: ffmpeg/ffprobe are not installed");
    }
    ok
}

/// True when ffmpeg, ffprobe and a GPU adapter are all there (else the missing one is printed).
pub fn video_and_gpu_or_skip() -> bool {
    if !ffmpeg_tools_or_skip() {
        return false;
    }
    match headgesture::render::Gpu::headless() {
        Err(e @ headgesture::render::RenderError::NoAdapter(_)) => {
            eprintln!("skipping: {e}");
            false
        }
        _ => true,
    }
}

/// Frame `k` of a video as RGB bytes, decoded by ffmpeg.
pub fn decode_frame(path: &Path, k: usize) -> Vec<u8> {
    let out = Command::new("ffmpeg")
        .args(["-v", "error", "-i"])
        .arg(path)
        .args(["-vf", &format!("select=eq(n\\,{k})"), "-vframes", "1"])
        .args(["-f", "rawvideo", "-pix_fmt", "rgb24", "-"])
        .output()
        .expect("ffmpeg runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

/// Mean absolute difference of the pixels in columns `x0..x1` of an RGB frame and an RGBA image of the
/// same size.
pub fn pane_difference(rgb: &[u8], img: &image::RgbaImage, x0: u32, x1: u32) -> f64 {
    let w = img.width() as usize;
    assert_eq!(rgb.len(), w * img.height() as usize * 3, "frame size");
    let (mut sum, mut n) = (0u64, 0u64);
    for y in 0..img.height() {
        for x in x0..x1 {
            let p = img.get_pixel(x, y);
            let i = (y as usize * w + x as usize) * 3;
            for c in 0..3 {
                sum += (rgb[i + c] as i64 - p[c] as i64).unsigned_abs();
                n += 1;
            }
        }
    }
    sum as f64 / n as f64
}
