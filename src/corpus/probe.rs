//! Video facts (size, frame rate, frame count) for the manifest checks, from the `ffprobe` program when it is
//! installed: the core has no OpenCV, and counting packets needs no decoding.

use std::path::Path;
use std::process::{Command, Stdio};

/// What `ffprobe` says about a file's first video stream.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct VideoInfo {
    pub width: u32,
    pub height: u32,
    pub rate_hz: f64,
    pub frames: usize,
}

impl VideoInfo {
    pub fn duration_s(&self) -> f64 {
        self.frames as f64 / self.rate_hz
    }
}

/// True when an `ffprobe` program can be started.
pub fn ffprobe_available() -> bool {
    crate::video::program_available("ffprobe")
}

/// Probes a video file; the error is a human-readable reason (the caller names the file).
pub fn probe_video(path: &Path) -> Result<VideoInfo, String> {
    let out = Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0", "-count_packets"])
        .args([
            "-show_entries",
            "stream=width,height,r_frame_rate,avg_frame_rate,nb_read_packets",
        ])
        .args(["-of", "json"])
        .arg(path)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("cannot run ffprobe: {e}"))?;
    if !out.status.success() {
        let msg = String::from_utf8_lossy(&out.stderr);
        return Err(format!("not a readable video: {}", msg.trim()));
    }
    parse_ffprobe_json(&String::from_utf8_lossy(&out.stdout))
}

fn parse_ffprobe_json(text: &str) -> Result<VideoInfo, String> {
    let v: serde_json::Value =
        serde_json::from_str(text).map_err(|e| format!("unexpected ffprobe output: {e}"))?;
    let s = v
        .get("streams")
        .and_then(|s| s.get(0))
        .ok_or("no video stream")?;
    let int = |k: &str| -> Result<u64, String> {
        match s.get(k) {
            Some(serde_json::Value::Number(n)) => n.as_u64().ok_or(format!("bad {k}")),
            Some(serde_json::Value::String(t)) => t.parse().map_err(|_| format!("bad {k} `{t}`")),
            _ => Err(format!("ffprobe gave no {k}")),
        }
    };
    let ratio = |k: &str| -> Option<f64> {
        let t = s.get(k)?.as_str()?;
        let (a, b) = t.split_once('/')?;
        let (a, b): (f64, f64) = (a.parse().ok()?, b.parse().ok()?);
        (a > 0.0 && b > 0.0).then(|| a / b)
    };
    let rate_hz = ratio("avg_frame_rate")
        .or_else(|| ratio("r_frame_rate"))
        .ok_or("ffprobe gave no frame rate")?;
    Ok(VideoInfo {
        width: int("width")? as u32,
        height: int("height")? as u32,
        rate_hz,
        frames: int("nb_read_packets")? as usize,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_ffprobe_json() {
        let j = r#"{"programs":[],"streams":[{"width":256,"height":256,"r_frame_rate":"30/1",
                   "avg_frame_rate":"30000/1001","nb_read_packets":"752"}]}"#;
        let v = parse_ffprobe_json(j).unwrap();
        assert_eq!((v.width, v.height, v.frames), (256, 256, 752));
        assert!((v.rate_hz - 29.97003).abs() < 1e-4);
        assert!(parse_ffprobe_json(r#"{"streams":[]}"#).is_err());
    }
}
