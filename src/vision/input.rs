//! Step 1 of §2.1: video input through OpenCV's videoio, streamed frame by frame.
//!
//! [`VideoSource`] is one file; [`FrameSource`] is what the tracker reads: a left/right pair of files, one
//! side-by-side file (left view in the left half), or one monocular file. Frame counts that differ between
//! the two files are reported ([`FrameSource::count_warning`]) and reading stops at the shorter one.
//! [`Prefetch`] decodes on a second thread so decoding and tracking overlap on two cores.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, sync_channel};
use std::thread::JoinHandle;

use opencv::core::{Mat, Rect};
use opencv::prelude::*;
use opencv::videoio::{self, VideoCapture};

use super::{Result, VisionError};

/// One video file being read.
pub struct VideoSource {
    path: PathBuf,
    cap: VideoCapture,
    /// Frame count from the container (may be approximate or missing for some formats).
    reported_frames: Option<usize>,
    fps: Option<f64>,
    next_frame: usize,
}

impl VideoSource {
    /// Opens a video file; a missing or undecodable file is an error naming it.
    pub fn open(path: &Path) -> Result<Self> {
        if path.is_dir() {
            return Err(VisionError::Open {
                path: path.to_path_buf(),
                reason: "it is a folder, not a video file".into(),
            });
        }
        if !path.is_file() {
            return Err(VisionError::Missing {
                path: path.to_path_buf(),
            });
        }
        let open_err = |reason: String| VisionError::Open {
            path: path.to_path_buf(),
            reason,
        };
        // The FFmpeg backend when OpenCV has it (it reads every container we write, and trying the other
        // backends on a bad file only fills stderr with their complaints), else whatever OpenCV has.
        let api = if videoio::has_backend(videoio::VideoCaptureAPIs::CAP_FFMPEG).unwrap_or(false) {
            videoio::CAP_FFMPEG
        } else {
            videoio::CAP_ANY
        };
        let cap = VideoCapture::from_file(path, api).map_err(|e| open_err(e.message.clone()))?;
        if !cap.is_opened().map_err(|e| open_err(e.message.clone()))? {
            return Err(open_err(
                "OpenCV's videoio found no decoder for it (not a video, or a codec it lacks)"
                    .into(),
            ));
        }
        let count = cap.get(videoio::CAP_PROP_FRAME_COUNT).unwrap_or(0.0);
        let fps = cap.get(videoio::CAP_PROP_FPS).unwrap_or(0.0);
        Ok(Self {
            path: path.to_path_buf(),
            cap,
            reported_frames: (count.is_finite() && count >= 1.0).then_some(count.round() as usize),
            fps: (fps.is_finite() && fps > 0.0 && fps < 1000.0).then_some(fps),
            next_frame: 0,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn reported_frames(&self) -> Option<usize> {
        self.reported_frames
    }

    pub fn fps(&self) -> Option<f64> {
        self.fps
    }

    /// The next BGR frame, `None` at the end. The first read failing is [`VisionError::Empty`].
    pub fn read(&mut self) -> Result<Option<Mat>> {
        let mut frame = Mat::default();
        let ok = self.cap.read(&mut frame).map_err(|e| VisionError::Frame {
            path: self.path.clone(),
            frame: self.next_frame,
            reason: e.message.clone(),
        })?;
        if !ok || frame.empty() {
            if self.next_frame == 0 {
                return Err(VisionError::Empty {
                    path: self.path.clone(),
                });
            }
            return Ok(None);
        }
        if frame.channels() == 1 {
            let mut bgr = Mat::default();
            opencv::imgproc::cvt_color_def(&frame, &mut bgr, opencv::imgproc::COLOR_GRAY2BGR)?;
            frame = bgr;
        }
        self.next_frame += 1;
        Ok(Some(frame))
    }
}

/// One decoded frame (or pair).
pub struct Frames {
    pub index: usize,
    /// BGR left (or only) view.
    pub left: Mat,
    /// BGR right view (stereo only).
    pub right: Option<Mat>,
}

enum Layout {
    Pair(VideoSource, VideoSource),
    SideBySide(VideoSource),
    Mono(VideoSource),
}

/// The frames the tracker reads.
pub struct FrameSource {
    layout: Layout,
    next: usize,
    view_size: Option<(i32, i32)>,
}

impl FrameSource {
    pub fn stereo_pair(left: &Path, right: &Path) -> Result<Self> {
        Ok(Self::new(Layout::Pair(
            VideoSource::open(left)?,
            VideoSource::open(right)?,
        )))
    }

    pub fn side_by_side(path: &Path) -> Result<Self> {
        Ok(Self::new(Layout::SideBySide(VideoSource::open(path)?)))
    }

    pub fn mono(path: &Path) -> Result<Self> {
        Ok(Self::new(Layout::Mono(VideoSource::open(path)?)))
    }

    fn new(layout: Layout) -> Self {
        Self {
            layout,
            next: 0,
            view_size: None,
        }
    }

    pub fn is_stereo(&self) -> bool {
        !matches!(self.layout, Layout::Mono(_))
    }

    /// The file the left (or only) view comes from.
    pub fn left_path(&self) -> &Path {
        match &self.layout {
            Layout::Pair(l, _) => l.path(),
            Layout::SideBySide(v) | Layout::Mono(v) => v.path(),
        }
    }

    /// Frames per second of the (left) video, if the container states it.
    pub fn fps(&self) -> Option<f64> {
        match &self.layout {
            Layout::Pair(l, _) => l.fps(),
            Layout::SideBySide(v) | Layout::Mono(v) => v.fps(),
        }
    }

    /// The number of frames that will be read, from the containers (the shorter of a pair).
    pub fn reported_frames(&self) -> Option<usize> {
        match &self.layout {
            Layout::Pair(l, r) => match (l.reported_frames(), r.reported_frames()) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            },
            Layout::SideBySide(v) | Layout::Mono(v) => v.reported_frames(),
        }
    }

    /// A message when the two files of a pair report different frame counts.
    pub fn count_warning(&self) -> Option<String> {
        if let Layout::Pair(l, r) = &self.layout
            && let (Some(a), Some(b)) = (l.reported_frames(), r.reported_frames())
            && a != b
        {
            return Some(format!(
                "left video {} has {a} frames, right video {} has {b}: using the first {}",
                l.path().display(),
                r.path().display(),
                a.min(b)
            ));
        }
        None
    }

    /// Width and height of one view, known after the first frame.
    pub fn view_size(&self) -> Option<(i32, i32)> {
        self.view_size
    }

    /// The next frame (pair); `None` when either file ends.
    pub fn read(&mut self) -> Result<Option<Frames>> {
        let index = self.next;
        let (left, right) = match &mut self.layout {
            Layout::Mono(v) => match v.read()? {
                Some(f) => (f, None),
                None => return Ok(None),
            },
            Layout::Pair(l, r) => {
                let a = l.read()?;
                let b = r.read()?;
                match (a, b) {
                    (Some(a), Some(b)) => {
                        if a.size()? != b.size()? {
                            let (sa, sb) = (a.size()?, b.size()?);
                            return Err(VisionError::SizeMismatch {
                                left: l.path().to_path_buf(),
                                right: r.path().to_path_buf(),
                                left_w: sa.width,
                                left_h: sa.height,
                                right_w: sb.width,
                                right_h: sb.height,
                            });
                        }
                        (a, Some(b))
                    }
                    _ => return Ok(None),
                }
            }
            Layout::SideBySide(v) => {
                let Some(f) = v.read()? else {
                    return Ok(None);
                };
                let s = f.size()?;
                if s.width % 2 != 0 || s.width < 2 {
                    return Err(VisionError::SideBySideWidth {
                        path: v.path().to_path_buf(),
                        width: s.width,
                        height: s.height,
                    });
                }
                let half = s.width / 2;
                let l = Mat::roi(&f, Rect::new(0, 0, half, s.height))?.try_clone()?;
                let r = Mat::roi(&f, Rect::new(half, 0, half, s.height))?.try_clone()?;
                (l, Some(r))
            }
        };
        let s = left.size()?;
        self.view_size = Some((s.width, s.height));
        self.next += 1;
        Ok(Some(Frames { index, left, right }))
    }
}

/// One background reader: a thread decoding `T`s into a bounded channel.
struct Reader<T> {
    rx: Option<Receiver<Result<Option<T>>>>,
    handle: Option<JoinHandle<()>>,
}

impl<T: Send + 'static> Reader<T> {
    fn spawn(depth: usize, mut next: impl FnMut() -> Result<Option<T>> + Send + 'static) -> Self {
        let (tx, rx) = sync_channel(depth.max(1));
        let handle = std::thread::spawn(move || {
            loop {
                let item = next();
                let stop = !matches!(item, Ok(Some(_)));
                if tx.send(item).is_err() || stop {
                    break;
                }
            }
        });
        Self {
            rx: Some(rx),
            handle: Some(handle),
        }
    }

    fn recv(&mut self) -> Result<Option<T>> {
        match self.rx.as_ref().map(|rx| rx.recv()) {
            Some(Ok(item)) => item,
            _ => Ok(None),
        }
    }
}

impl<T> Drop for Reader<T> {
    fn drop(&mut self) {
        // Dropping the receiver makes the reader's next send fail, which ends its loop.
        drop(self.rx.take());
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

enum Readers {
    /// Side-by-side or monocular: one decoder thread.
    One(Reader<Frames>),
    /// A left/right pair: one decoder thread per file, zipped here.
    Two {
        left: Reader<Mat>,
        right: Reader<Mat>,
        left_path: PathBuf,
        right_path: PathBuf,
        next: usize,
    },
}

/// Decodes frames on background threads (one per file), `depth` frames ahead, so decoding overlaps
/// tracking on a multi-core machine.
pub struct Prefetch {
    readers: Readers,
    done: bool,
}

impl Prefetch {
    pub fn start(source: FrameSource, depth: usize) -> Self {
        let readers = match source.layout {
            Layout::Pair(mut l, mut r) => Readers::Two {
                left_path: l.path().to_path_buf(),
                right_path: r.path().to_path_buf(),
                left: Reader::spawn(depth, move || l.read()),
                right: Reader::spawn(depth, move || r.read()),
                next: source.next,
            },
            layout => {
                let mut one = FrameSource { layout, ..source };
                Readers::One(Reader::spawn(depth, move || one.read()))
            }
        };
        Self {
            readers,
            done: false,
        }
    }

    /// The next frame; `None` at the end (of the shorter file of a pair).
    pub fn next_frames(&mut self) -> Result<Option<Frames>> {
        if self.done {
            return Ok(None);
        }
        let item = match &mut self.readers {
            Readers::One(r) => r.recv(),
            Readers::Two {
                left,
                right,
                left_path,
                right_path,
                next,
            } => {
                let a = left.recv();
                let b = right.recv();
                match (a, b) {
                    (Err(e), _) | (_, Err(e)) => Err(e),
                    (Ok(Some(a)), Ok(Some(b))) => {
                        let (sa, sb) = (a.size()?, b.size()?);
                        if sa != sb {
                            Err(VisionError::SizeMismatch {
                                left: left_path.clone(),
                                right: right_path.clone(),
                                left_w: sa.width,
                                left_h: sa.height,
                                right_w: sb.width,
                                right_h: sb.height,
                            })
                        } else {
                            let f = Frames {
                                index: *next,
                                left: a,
                                right: Some(b),
                            };
                            *next += 1;
                            Ok(Some(f))
                        }
                    }
                    _ => Ok(None),
                }
            }
        };
        if !matches!(item, Ok(Some(_))) {
            self.done = true;
        }
        item
    }
}
