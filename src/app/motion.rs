//! Saving head motion from the workbench, as the CLI does: the synthesized angles as a CSV
//! (`synthesize --out`), a BVH or an animated glTF head (`export bvh|gltf`), and a video clip of the
//! rendered heads with the speech (`render`, [`crate::render::clip`]). Each runs as a job in the status
//! bar and never writes over a file the workspace reads ([`protected_inputs`]). The CSV, BVH and glTF
//! are written at once, atomically; a video reports progress per frame, and Cancel stops it leaving no
//! file. What is saved is captured when the button is pressed, not when the save dialog answers.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, bail};

use crate::gesture::angles::HeadAngles;
use crate::render::clip::{ClipPane, ClipSpec, render_clip};
use crate::render::{HeadView, MeshHandle};

use super::jobs::{Jobs, apply};
use super::workbench::State;

/// A file format for head motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MotionFormat {
    /// `time_s,theta_deg,phi_deg,psi_deg` with the rate and convention in a header comment.
    AnglesCsv,
    /// Biovision hierarchy: a Neck root and an animated Head joint.
    Bvh,
    /// Binary glTF: the head mesh with a quaternion rotation animation.
    Gltf,
    /// H.264 video of the rendered heads with the speech (AAC).
    Video,
}

impl MotionFormat {
    pub const ALL: [MotionFormat; 4] = [Self::AnglesCsv, Self::Bvh, Self::Gltf, Self::Video];

    pub fn extension(self) -> &'static str {
        match self {
            Self::AnglesCsv => "csv",
            Self::Bvh => "bvh",
            Self::Gltf => "glb",
            Self::Video => "mp4",
        }
    }

    /// The extensions a save dialog offers.
    pub fn extensions(self) -> &'static [&'static str] {
        match self {
            Self::AnglesCsv => &["csv"],
            Self::Bvh => &["bvh"],
            Self::Gltf => &["glb"],
            Self::Video => &["mp4", "mkv", "mov", "avi"],
        }
    }

    /// The button that saves in this format (with "…" when it opens a save dialog).
    pub fn button(self, dialog: bool) -> String {
        let base = match self {
            Self::AnglesCsv => "Save angles (CSV)",
            Self::Bvh => "Export BVH",
            Self::Gltf => "Export glTF",
            Self::Video => "Render video",
        };
        if dialog {
            format!("{base}…")
        } else {
            base.to_owned()
        }
    }

    /// What the file dialog's filter is called.
    pub fn kind(self) -> &'static str {
        match self {
            Self::AnglesCsv => "Angle CSV",
            Self::Bvh => "BVH motion",
            Self::Gltf => "Binary glTF",
            Self::Video => "Video",
        }
    }

    pub fn hover(self) -> &'static str {
        match self {
            Self::AnglesCsv => {
                "The synthesized Euler angles, time_s,theta_deg,phi_deg,psi_deg at the gesture rate (as \
                 `headgesture synthesize --out`)"
            }
            Self::Bvh => {
                "A BVH skeleton (Neck root, Head joint, CHANNELS Xrotation Yrotation Zrotation) for Blender \
                 and other animation tools (as `headgesture export bvh`)"
            }
            Self::Gltf => {
                "The head mesh with the motion as a quaternion animation, for Blender and web viewers (as \
                 `headgesture export gltf`)"
            }
            Self::Video => {
                "An MP4 of the rendered head with the speech, to send to others (as `headgesture render`); \
                 needs ffmpeg"
            }
        }
    }
}

/// The folder, inside the workspace's, where saves go when no file is chosen.
pub const EXPORTS_DIR: &str = "exports";

/// `dir/name`, or, when that exists or `taken` says it is being written, `dir/<stem>-2.<ext>`, `-3`, … :
/// a name no earlier save has, so a save without a dialog never replaces one. Path separators in
/// `name` become `_`. `None` after 10,000 taken names.
pub fn free_name(dir: &Path, name: &str, taken: impl Fn(&Path) -> bool) -> Option<PathBuf> {
    let name: String = name
        .chars()
        .map(|c| if c == '/' || c == '\\' { '_' } else { c })
        .collect();
    let free = |p: &Path| std::fs::symlink_metadata(p).is_err() && !taken(p);
    let first = dir.join(&name);
    if free(&first) {
        return Some(first);
    }
    let p = Path::new(&name);
    let stem = p
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| name.clone());
    let ext = p
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    (2u64..10_000)
        .map(|k| dir.join(format!("{stem}-{k}{ext}")))
        .find(|c| free(c))
}

/// The job key of an export to `target` (a second export to the same file replaces the first).
pub fn job_key(target: &Path) -> String {
    format!("motion export {}", target.display())
}

/// [`free_name`] in the exports folder `dir`, counting files that a running export is writing as taken;
/// the error names the folder.
pub fn export_name(jobs: &Jobs<State>, dir: &Path, name: &str) -> Result<PathBuf, String> {
    free_name(dir, name, |p| jobs.is_busy(&job_key(p))).ok_or_else(|| {
        format!(
            "no free name for {name} in {}: tidy the folder, or tick \"choose the file\"",
            dir.display()
        )
    })
}

/// The checkbox that chooses between a save dialog and a new name in `folder` (shown in its hover).
pub fn choose_file_checkbox(ui: &mut egui::Ui, choose: &mut bool, folder: &Path) {
    ui.checkbox(choose, "choose the file").on_hover_text(format!(
        "On: a save dialog asks where. Off: saved in {} under a new name each time (the status bar \
         names the file)",
        folder.display()
    ));
}

/// Picture sizes of one head in a rendered video.
pub const VIDEO_SIZES: [[u32; 2]; 5] = [
    [320, 240],
    [640, 480],
    [960, 720],
    [1280, 720],
    [1920, 1080],
];

/// The default size of one head in a rendered video.
pub const DEFAULT_VIDEO_SIZE: [u32; 2] = [640, 480];

/// A combo box choosing the size of one head's picture in a rendered video.
pub fn video_size_combo(ui: &mut egui::Ui, id: &str, size: &mut [u32; 2]) {
    egui::ComboBox::from_id_salt(id)
        .selected_text(format!("{}×{} per head", size[0], size[1]))
        .show_ui(ui, |ui| {
            for s in VIDEO_SIZES {
                ui.selectable_value(size, s, format!("{}×{}", s[0], s[1]));
            }
        })
        .response
        .on_hover_text(
            "The size of one head's picture in a rendered video (two heads side by side make a \
             picture twice as wide)",
        );
}

/// `path` when its extension is one of the format's (any case); else `path` with the format's extension
/// appended to the whole name (`speech.synth-seed3` → `speech.synth-seed3.csv`).
pub fn with_extension(path: &Path, format: MotionFormat) -> PathBuf {
    let known = path.extension().and_then(|e| e.to_str()).is_some_and(|e| {
        format
            .extensions()
            .contains(&e.to_ascii_lowercase().as_str())
    });
    if known {
        return path.to_path_buf();
    }
    let Some(name) = path.file_name() else {
        return path.join(format!("motion.{}", format.extension()));
    };
    let mut name = name.to_owned();
    if !name.to_string_lossy().ends_with('.') {
        name.push(".");
    }
    name.push(format.extension());
    path.with_file_name(name)
}

/// Every file the workbench reads for its workspace, which an export must never write over: the
/// workspace file, its autosave and every path it stores (corpus manifest, models, speech, second mesh,
/// tracked angles, Haar cascade), the loaded stories' speech, and every file of the loaded corpus ([`crate::corpus::manifest::manifest_input_files`]:
/// speech, motion sources, tracked angles and details, truth folders).
pub fn protected_inputs(state: &State) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = state.ws.path.iter().cloned().collect();
    v.extend(state.ws.referenced_files().into_iter().map(|(_, p)| p));
    // The manifest with the path it was loaded from (the workspace may already name another).
    if let (Some(path), Some(manifest)) = (&state.session.corpus_path, &state.session.manifest) {
        v.extend(
            crate::corpus::manifest::manifest_input_files(path, manifest, true)
                .into_iter()
                .map(|(_, p)| p),
        );
    }
    v.extend(state.session.stories.iter().map(|s| s.audio_path.clone()));
    if let Some(ws) = &state.ws.path {
        v.push(super::workspace::autosave_path(ws));
    }
    v
}

/// One head of an export: the series that moves it, its mesh, and the camera's yaw.
#[derive(Clone)]
pub struct MotionPane {
    pub angles: Arc<HeadAngles>,
    pub mesh: MeshHandle,
    pub yaw_deg: f32,
}

/// What to save. CSV, BVH and glTF take the `clock` pane's series; a video shows every pane side by
/// side, timed by the `clock` pane.
#[derive(Clone)]
pub struct MotionExport {
    /// For the status bar and messages, e.g. "the synthesized motion".
    pub what: String,
    pub format: MotionFormat,
    pub panes: Vec<MotionPane>,
    pub clock: usize,
    /// The speech muxed into a video.
    pub audio: Option<PathBuf>,
    /// Size of one head's picture in a video.
    pub pane_size: [u32; 2],
    /// Files the export reads (never written over).
    pub inputs: Vec<PathBuf>,
}

/// Writes `export` to `out` (the format's extension added when it has none). Blocking; the job body.
pub fn write(
    export: &MotionExport,
    out: &Path,
    ctl: &crate::progress::Control,
) -> anyhow::Result<PathBuf> {
    let out = with_extension(out, export.format);
    ctl.check()?;
    if let Some(input) = export
        .inputs
        .iter()
        .find(|i| crate::fsutil::same_target(i, &out))
    {
        bail!(
            "refusing to write {} over {}, which this export reads; choose another file",
            export.format.kind(),
            input.display()
        );
    }
    let Some(main) = export.panes.get(export.clock) else {
        bail!(
            "cannot write {}: there is no head motion to save",
            out.display()
        );
    };
    match export.format {
        // Written atomically: a cancel before this point leaves nothing, after it the whole file.
        MotionFormat::AnglesCsv => main
            .angles
            .write_csv(&out)
            .with_context(|| format!("saving {}", out.display()))?,
        MotionFormat::Bvh => crate::export::bvh::write(&main.angles, &out)?,
        MotionFormat::Gltf => crate::export::gltf::write(&main.angles, main.mesh.mesh(), &out)?,
        MotionFormat::Video => {
            let spec = ClipSpec {
                panes: export
                    .panes
                    .iter()
                    .map(|p| {
                        let mut view = HeadView::new(p.mesh.clone());
                        view.camera = view.camera.orbit(p.yaw_deg, 0.0);
                        ClipPane {
                            view,
                            angles: &p.angles,
                        }
                    })
                    .collect(),
                clock: export.clock,
                pane_width: export.pane_size[0],
                pane_height: export.pane_size[1],
                msaa: None,
                audio: export.audio.as_deref(),
                crf: 18,
            };
            render_clip(&spec, &out, ctl)?;
        }
    }
    Ok(out)
}

/// Starts the export of `export` to `out` as a job; the status bar shows its progress and a Cancel
/// button, and a message names the file written.
pub fn spawn(jobs: &mut Jobs<State>, export: MotionExport, out: PathBuf) {
    let target = with_extension(&out, export.format);
    let key = job_key(&target);
    let name = format!(
        "Saving {} as {}",
        export.what,
        super::workbench::short(&target)
    );
    jobs.spawn(&key, name, move |ctl| {
        let written = write(&export, &out, &ctl)?;
        let message = format!("saved {} to {}", export.what, written.display());
        Ok(apply(move |s: &mut State| {
            s.messages.push(message);
            Ok(())
        }))
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_extension_is_the_formats() {
        assert_eq!(
            with_extension(Path::new("/tmp/a"), MotionFormat::Gltf),
            PathBuf::from("/tmp/a.glb")
        );
        assert_eq!(
            with_extension(Path::new("/tmp/a.mkv"), MotionFormat::Video),
            PathBuf::from("/tmp/a.mkv")
        );
        assert_eq!(
            with_extension(
                Path::new("/tmp/speech.synth-seed3"),
                MotionFormat::AnglesCsv
            ),
            PathBuf::from("/tmp/speech.synth-seed3.csv")
        );
        assert_eq!(
            with_extension(Path::new("/tmp/a."), MotionFormat::Bvh),
            PathBuf::from("/tmp/a.bvh")
        );
        assert_eq!(
            with_extension(Path::new("/tmp/clip.MP4"), MotionFormat::Video),
            PathBuf::from("/tmp/clip.MP4")
        );
        assert_eq!(
            with_extension(Path::new("/tmp/x.csv"), MotionFormat::Video),
            PathBuf::from("/tmp/x.csv.mp4")
        );
        assert_eq!(
            with_extension(Path::new("/tmp/dir/"), MotionFormat::AnglesCsv),
            PathBuf::from("/tmp/dir.csv")
        );
        for f in MotionFormat::ALL {
            assert!(f.extensions().contains(&f.extension()));
        }
    }

    #[test]
    fn a_free_name_is_never_an_existing_file() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let none = |_: &Path| false;
        assert_eq!(
            free_name(d, "a.synth-seed1.csv", none),
            Some(d.join("a.synth-seed1.csv"))
        );
        std::fs::write(d.join("a.synth-seed1.csv"), b"1").unwrap();
        assert_eq!(
            free_name(d, "a.synth-seed1.csv", none),
            Some(d.join("a.synth-seed1-2.csv"))
        );
        std::fs::write(d.join("a.synth-seed1-2.csv"), b"2").unwrap();
        assert_eq!(
            free_name(d, "a.synth-seed1.csv", none),
            Some(d.join("a.synth-seed1-3.csv"))
        );
        std::fs::create_dir(d.join("speaker")).unwrap();
        assert_eq!(free_name(d, "speaker", none), Some(d.join("speaker-2")));
        // A name being written by a running export is taken too; a dangling link is taken.
        let busy = d.join("v.mp4");
        assert_eq!(
            free_name(d, "v.mp4", |p| p == busy),
            Some(d.join("v-2.mp4"))
        );
        std::os::unix::fs::symlink(d.join("nowhere"), d.join("l.csv")).unwrap();
        assert_eq!(free_name(d, "l.csv", none), Some(d.join("l-2.csv")));
        // Separators do not leave the folder.
        assert_eq!(free_name(d, "../x/y.csv", none), Some(d.join(".._x_y.csv")));
        assert_eq!(free_name(d, "z.csv", |_| true), None);
    }

    #[test]
    fn an_export_never_writes_over_its_inputs() {
        let dir = tempfile::tempdir().unwrap();
        let recorded = dir.path().join("recorded.csv");
        std::fs::write(&recorded, b"time_s,theta_deg,phi_deg,psi_deg\n").unwrap();
        // Read once it exists (the tracked angles of a story not tracked yet).
        let later = dir.path().join("tracked").join("story1.csv");
        let export = MotionExport {
            what: "the synthesized motion".into(),
            format: MotionFormat::AnglesCsv,
            panes: vec![MotionPane {
                angles: Arc::new(HeadAngles::new(30.0, vec![[1.0, 2.0, 3.0]; 3])),
                mesh: MeshHandle::new(crate::mesh::builtin::head()),
                yaw_deg: 0.0,
            }],
            clock: 0,
            audio: None,
            pane_size: [160, 120],
            inputs: vec![recorded.clone(), later.clone()],
        };
        let e = write(&export, &recorded, &crate::progress::Control::none()).unwrap_err();
        assert!(e.to_string().contains("recorded.csv"), "{e}");
        assert_eq!(
            std::fs::read(&recorded).unwrap(),
            b"time_s,theta_deg,phi_deg,psi_deg\n"
        );
        // Also through a detour, and for a file that does not exist yet.
        let detour = dir.path().join("tracked").join("..").join("recorded.csv");
        std::fs::create_dir(dir.path().join("tracked")).unwrap();
        assert!(write(&export, &detour, &crate::progress::Control::none()).is_err());
        let e = write(&export, &later, &crate::progress::Control::none()).unwrap_err();
        assert!(e.to_string().contains("story1.csv"), "{e}");
        assert!(!later.exists());
        // Another name is written, with the extension added.
        let out = write(
            &export,
            &dir.path().join("motion"),
            &crate::progress::Control::none(),
        )
        .unwrap();
        assert_eq!(out, dir.path().join("motion.csv"));
        let back = HeadAngles::read_csv(&out).unwrap();
        assert_eq!(back.deg, vec![[1.0, 2.0, 3.0]; 3]);
        assert_eq!(back.rate_hz, 30.0);
    }
}
