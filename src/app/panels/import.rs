//! Import panel (§5.1): the corpus manifest of the workspace, the check of the corpus issue shown as a
//! list of every problem (each naming its story and file), the stories with their per-story train/test
//! split (an undoable workspace parameter), and a form that adds a story — a rectified stereo pair with
//! its calibration, a single video, or an angles CSV (project, talking_heads or OpenFace layout) — with
//! its speech WAV to the manifest (saved atomically, then re-checked).

use std::path::{Path, PathBuf};

use egui::RichText;

use crate::corpus::manifest::{Manifest, Motion, ProblemKind, StereoCalibration, Story};
use crate::corpus::{AngleFormat, Split};

use super::super::theme;
use super::super::workbench::{Action, AppCtx};
use super::{Pick, header, pick_file, save_file};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotionKind {
    Stereo,
    Video,
    Angles,
}

pub struct ImportPanel {
    pub corpus_text: String,
    pub new_id: String,
    pub new_audio: String,
    pub kind: MotionKind,
    pub left: String,
    pub right: String,
    pub video: String,
    pub angles: String,
    pub format: AngleFormat,
    pub calibration: StereoCalibration,
    pub rate_hz: f64,
    pub split: Split,
    pub form_error: Option<String>,
    /// The "Create a corpus" card (talking_heads folder, synthetic speaker).
    pub create: super::new_corpus::NewCorpusForms,
}

impl Default for ImportPanel {
    fn default() -> Self {
        Self {
            corpus_text: String::new(),
            new_id: String::new(),
            new_audio: String::new(),
            kind: MotionKind::Angles,
            left: String::new(),
            right: String::new(),
            video: String::new(),
            angles: String::new(),
            format: AngleFormat::HeadGesture,
            calibration: StereoCalibration {
                focal_px: 800.0,
                principal_point_px: [319.5, 239.5],
                baseline_m: 0.09,
                image_size: [640, 480],
            },
            rate_hz: 30.0,
            split: Split::Train,
            form_error: None,
            create: Default::default(),
        }
    }
}

impl ImportPanel {
    pub fn picked(&mut self, cx: &mut AppCtx<'_>, purpose: Pick, path: PathBuf) {
        let text = path.display().to_string();
        match purpose {
            Pick::Corpus => self.set_corpus(cx, &path),
            Pick::NewCorpus => {
                let m = Manifest::new(None, Vec::new());
                match m.create(&path) {
                    Ok(()) => self.set_corpus(cx, &path),
                    Err(e) => cx.jobs.report_error("Creating the corpus", e.to_string()),
                }
            }
            Pick::ImportAudio => self.new_audio = text,
            Pick::ImportLeft => self.left = text,
            Pick::ImportRight => self.right = text,
            Pick::ImportVideo => self.video = text,
            Pick::ImportAngles => self.angles = text,
            _ => {}
        }
    }

    fn set_corpus(&mut self, cx: &mut AppCtx<'_>, path: &Path) {
        let rel = cx.state.ws.store_path(path);
        cx.state.ws.file.corpus = Some(rel);
        self.corpus_text = path.display().to_string();
        cx.state.actions.push(Action::LoadCorpus);
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, cx: &mut AppCtx<'_>) {
        header(
            ui,
            "Import",
            "§5.1 — one speaker's stories: speech, and head motion from stereo video, video or angles",
        );
        if self.corpus_text.is_empty()
            && let Some(p) = cx.state.ws.corpus_path()
        {
            self.corpus_text = p.display().to_string();
        }
        egui::ScrollArea::vertical().show(ui, |ui| {
            theme::card(ui, |ui| {
                ui.set_width(ui.available_width());
                theme::section(
                    ui,
                    "Corpus manifest",
                    "corpus.json: paths inside are relative to it.",
                );
                ui.horizontal(|ui| {
                    ui.add(
                        egui::TextEdit::singleline(&mut self.corpus_text)
                            .desired_width(ui.available_width() - 300.0)
                            .hint_text("path/to/corpus.json"),
                    );
                    if ui.button("Open").clicked() {
                        let p = PathBuf::from(self.corpus_text.trim());
                        self.set_corpus(cx, &p);
                    }
                    if ui.button("Browse…").clicked() {
                        pick_file(cx.jobs, Pick::Corpus, &[("Corpus manifest", &["json"])]);
                    }
                    if ui.button("New…").clicked() {
                        save_file(
                            cx.jobs,
                            Pick::NewCorpus,
                            "corpus.json",
                            &[("Corpus manifest", &["json"])],
                        );
                    }
                    let busy = cx.jobs.is_busy("load");
                    if ui
                        .add_enabled(!busy, egui::Button::new("Check again"))
                        .clicked()
                    {
                        cx.state.actions.push(Action::LoadCorpus);
                    }
                });
            });
            ui.add_space(8.0);
            self.create.ui(ui, cx);
            ui.add_space(8.0);
            self.report_ui(ui, cx);
            ui.add_space(8.0);
            self.stories_ui(ui, cx);
            ui.add_space(8.0);
            self.add_form(ui, cx);
        });
    }

    fn report_ui(&mut self, ui: &mut egui::Ui, cx: &mut AppCtx<'_>) {
        theme::card(ui, |ui| {
            ui.set_width(ui.available_width());
            let Some(report) = &cx.state.session.report else {
                theme::section(ui, "Corpus check", "");
                if cx.jobs.is_busy("load") {
                    ui.horizontal(|ui| {
                        ui.spinner();
                        ui.label("Checking…");
                    });
                } else {
                    ui.weak("No corpus checked yet.");
                }
                return;
            };
            ui.horizontal(|ui| {
                ui.label(RichText::new("Corpus check").strong().size(14.5));
                if report.ok {
                    ui.colored_label(theme::GOOD, "✔ no problems");
                } else {
                    ui.colored_label(
                        theme::BAD,
                        format!("✖ {} problem(s)", report.problems.len()),
                    );
                }
                if !report.warnings.is_empty() {
                    ui.colored_label(
                        ui.visuals().warn_fg_color,
                        format!("{} warning(s)", report.warnings.len()),
                    );
                }
            });
            for (list, color) in [
                (&report.problems, theme::BAD),
                (&report.warnings, ui.visuals().warn_fg_color),
            ] {
                for p in list.iter() {
                    ui.horizontal_wrapped(|ui| {
                        ui.colored_label(color, "•");
                        ui.label(RichText::new(kind_name(p.kind)).monospace().color(color));
                        if let Some(s) = &p.story {
                            ui.label(RichText::new(format!("story {s}")).strong());
                        }
                        if let Some(f) = &p.file {
                            ui.label(RichText::new(f.display().to_string()).monospace().weak());
                        }
                        ui.label(&p.message);
                    });
                }
            }
        });
    }

    fn stories_ui(&mut self, ui: &mut egui::Ui, cx: &mut AppCtx<'_>) {
        theme::card(ui, |ui| {
            ui.set_width(ui.available_width());
            theme::section(
                ui,
                "Stories",
                "The split chosen here is a workspace parameter (undoable); the manifest keeps its own.",
            );
            let Some(report) = cx.state.session.report.clone() else {
                ui.weak("—");
                return;
            };
            egui::Grid::new("stories")
                .striped(true)
                .num_columns(7)
                .spacing([14.0, 4.0])
                .show(ui, |ui| {
                    for h in [
                        "story",
                        "split",
                        "motion",
                        "speech",
                        "motion frames",
                        "angles",
                        "",
                    ] {
                        ui.label(RichText::new(h).strong());
                    }
                    ui.end_row();
                    for s in &report.stories {
                        ui.monospace(&s.id);
                        let mut split = cx
                            .state
                            .ws
                            .file
                            .params
                            .splits
                            .get(&s.id)
                            .copied()
                            .unwrap_or(s.split);
                        let before = split;
                        egui::ComboBox::from_id_salt(("split", &s.id))
                            .selected_text(split_name(split))
                            .width(70.0)
                            .show_ui(ui, |ui| {
                                ui.selectable_value(&mut split, Split::Train, "train");
                                ui.selectable_value(&mut split, Split::Test, "test");
                            });
                        if split != before {
                            if split == s.split {
                                cx.state.ws.file.params.splits.remove(&s.id);
                            } else {
                                cx.state.ws.file.params.splits.insert(s.id.clone(), split);
                            }
                        }
                        let motion = match (s.angle_format, s.axes) {
                            (Some(f), _) => format!("angles ({})", f.name()),
                            _ => s.motion_kind.to_owned(),
                        };
                        ui.label(motion);
                        ui.label(match (s.audio_duration_s, s.audio_rate_hz) {
                            (Some(d), Some(r)) => format!("{d:.1} s @ {r} Hz"),
                            _ => "—".into(),
                        });
                        ui.label(match (s.motion_frames, s.motion_rate_hz) {
                            (Some(n), Some(r)) => format!("{n} @ {r:.2} fps"),
                            (Some(n), None) => n.to_string(),
                            _ => "—".into(),
                        });
                        let loaded = cx.state.session.story(&s.id);
                        match loaded {
                            Some(st) => match (&st.angles, &st.angles_note) {
                                (Some(a), _) => ui.label(RichText::new(&a.source).weak()),
                                (None, Some(n)) => ui.colored_label(ui.visuals().warn_fg_color, n),
                                _ => ui.label("—"),
                            },
                            None => ui.colored_label(theme::BAD, "not loaded (see problems)"),
                        };
                        ui.label("");
                        ui.end_row();
                    }
                });
            let (train, test) = report.stories.iter().fold((0, 0), |(a, b), s| {
                match cx.state.session.split_of(&cx.state.ws.file, &s.id) {
                    Split::Train => (a + 1, b),
                    Split::Test => (a, b + 1),
                }
            });
            ui.weak(format!("{train} train · {test} test"));
        });
    }

    fn add_form(&mut self, ui: &mut egui::Ui, cx: &mut AppCtx<'_>) {
        theme::card(ui, |ui| {
            ui.set_width(ui.available_width());
            theme::section(
                ui,
                "Add a story",
                "Written into the manifest (atomically); paths are stored relative to it.",
            );
            let path_row = |ui: &mut egui::Ui,
                            label: &str,
                            text: &mut String,
                            jobs: &mut super::super::jobs::Jobs<super::super::State>,
                            pick: Pick,
                            exts: &[&str]| {
                ui.label(label);
                ui.horizontal(|ui| {
                    ui.add(egui::TextEdit::singleline(text).desired_width(420.0));
                    if ui.button("Browse…").clicked() {
                        pick_file(jobs, pick, &[(label, exts)]);
                    }
                });
                ui.end_row();
            };
            egui::Grid::new("add story")
                .num_columns(2)
                .spacing([12.0, 6.0])
                .show(ui, |ui| {
                    ui.label("story id");
                    ui.add(egui::TextEdit::singleline(&mut self.new_id).desired_width(200.0));
                    ui.end_row();
                    path_row(
                        ui,
                        "speech WAV",
                        &mut self.new_audio,
                        cx.jobs,
                        Pick::ImportAudio,
                        &["wav"],
                    );
                    ui.label("head motion");
                    ui.horizontal(|ui| {
                        ui.selectable_value(
                            &mut self.kind,
                            MotionKind::Stereo,
                            "Stereo pair + calibration",
                        );
                        ui.selectable_value(&mut self.kind, MotionKind::Video, "Single video");
                        ui.selectable_value(&mut self.kind, MotionKind::Angles, "Angles CSV");
                    });
                    ui.end_row();
                    let video_exts: &[&str] = &["mp4", "mkv", "avi", "mov"];
                    match self.kind {
                        MotionKind::Stereo => {
                            path_row(
                                ui,
                                "left video",
                                &mut self.left,
                                cx.jobs,
                                Pick::ImportLeft,
                                video_exts,
                            );
                            path_row(
                                ui,
                                "right video",
                                &mut self.right,
                                cx.jobs,
                                Pick::ImportRight,
                                video_exts,
                            );
                            let c = &mut self.calibration;
                            ui.label("focal length (px)");
                            ui.add(egui::DragValue::new(&mut c.focal_px).range(1.0..=100_000.0));
                            ui.end_row();
                            ui.label("principal point (px)");
                            ui.horizontal(|ui| {
                                ui.add(egui::DragValue::new(&mut c.principal_point_px[0]));
                                ui.add(egui::DragValue::new(&mut c.principal_point_px[1]));
                            });
                            ui.end_row();
                            ui.label("baseline (m)");
                            ui.add(
                                egui::DragValue::new(&mut c.baseline_m)
                                    .range(0.001..=10.0)
                                    .speed(0.001)
                                    .fixed_decimals(3),
                            );
                            ui.end_row();
                            ui.label("image size (px)");
                            ui.horizontal(|ui| {
                                ui.add(egui::DragValue::new(&mut c.image_size[0]).range(1..=16384));
                                ui.label("×");
                                ui.add(egui::DragValue::new(&mut c.image_size[1]).range(1..=16384));
                            });
                            ui.end_row();
                            ui.label("frame rate (fps)");
                            ui.add(egui::DragValue::new(&mut self.rate_hz).range(1.0..=240.0));
                            ui.end_row();
                        }
                        MotionKind::Video => {
                            path_row(
                                ui,
                                "video",
                                &mut self.video,
                                cx.jobs,
                                Pick::ImportVideo,
                                video_exts,
                            );
                        }
                        MotionKind::Angles => {
                            path_row(
                                ui,
                                "angles CSV",
                                &mut self.angles,
                                cx.jobs,
                                Pick::ImportAngles,
                                &["csv"],
                            );
                            ui.label("layout");
                            egui::ComboBox::from_id_salt("angle format")
                                .selected_text(self.format.name())
                                .show_ui(ui, |ui| {
                                    for f in AngleFormat::ALL {
                                        ui.selectable_value(&mut self.format, f, f.name())
                                            .on_hover_text(f.axes());
                                    }
                                });
                            ui.end_row();
                        }
                    }
                    ui.label("split");
                    ui.horizontal(|ui| {
                        ui.selectable_value(&mut self.split, Split::Train, "train");
                        ui.selectable_value(&mut self.split, Split::Test, "test");
                    });
                    ui.end_row();
                });
            ui.add_space(4.0);
            ui.horizontal(|ui| {
                if ui.button("Add story to the corpus").clicked() {
                    self.form_error = self.add_story(cx).err();
                }
                if let Some(e) = &self.form_error {
                    ui.colored_label(theme::BAD, e);
                }
            });
        });
    }

    fn add_story(&mut self, cx: &mut AppCtx<'_>) -> Result<(), String> {
        let Some(manifest_path) = cx.state.ws.corpus_path() else {
            return Err("Open or create a corpus manifest first (New…).".into());
        };
        let id = self.new_id.trim().to_owned();
        if id.is_empty() {
            return Err("The story needs an id.".into());
        }
        if let Some(why) = crate::corpus::manifest::id_is_not_a_file_name(&id) {
            return Err(format!(
                "The id `{id}` {why}: it names files such as tracked/<id>.csv, so it must be a plain file name."
            ));
        }
        let mut manifest = match &cx.state.session.manifest {
            Some(m) => m.clone(),
            None => manifest_to_extend(&manifest_path)?,
        };
        if manifest.stories.iter().any(|s| s.id == id) {
            return Err(format!("There is already a story `{id}`."));
        }
        let base = manifest_path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        let rel = |t: &str| -> Result<String, String> {
            let t = t.trim();
            if t.is_empty() {
                return Err("Every path of the chosen source is needed.".into());
            }
            Ok(super::super::workspace::relative_to(&base, Path::new(t)))
        };
        let motion = match self.kind {
            MotionKind::Stereo => Motion::Stereo {
                left: rel(&self.left)?,
                right: rel(&self.right)?,
                calibration: self.calibration,
                rate_hz: Some(self.rate_hz),
            },
            MotionKind::Video => Motion::Video {
                path: rel(&self.video)?,
                intrinsics: None,
                rate_hz: None,
            },
            MotionKind::Angles => Motion::Angles {
                path: rel(&self.angles)?,
                format: self.format,
                rate_hz: None,
            },
        };
        manifest.stories.push(Story {
            id,
            split: self.split,
            audio: rel(&self.new_audio)?,
            motion,
            truth: None,
        });
        manifest.save(&manifest_path).map_err(|e| e.to_string())?;
        self.new_id.clear();
        cx.state.actions.push(Action::LoadCorpus);
        Ok(())
    }
}

fn split_name(s: Split) -> &'static str {
    match s {
        Split::Train => "train",
        Split::Test => "test",
    }
}

fn kind_name(k: ProblemKind) -> &'static str {
    match k {
        ProblemKind::ManifestFile => "manifest",
        ProblemKind::BadJson => "json",
        ProblemKind::FormatVersion => "version",
        ProblemKind::BadField => "field",
        ProblemKind::MissingFile => "missing",
        ProblemKind::UnreadableFile => "unreadable",
        ProblemKind::WrongRate => "rate",
        ProblemKind::LengthMismatch => "length",
        ProblemKind::BadCalibration => "calibration",
        ProblemKind::DuplicateId => "duplicate",
        ProblemKind::Notice => "note",
    }
}

/// The manifest a new story is added to when none is loaded: a new one only where there is no file;
/// a file that cannot be read or parsed is an error (it is not replaced by a manifest of one story).
fn manifest_to_extend(path: &Path) -> Result<Manifest, String> {
    if std::fs::metadata(path).is_err_and(|e| e.kind() == std::io::ErrorKind::NotFound) {
        return Ok(Manifest::new(None, Vec::new()));
    }
    let text = crate::fsutil::read_to_string(path).map_err(|e| e.to_string())?;
    serde_json::from_str::<Manifest>(&text).map_err(|e| {
        format!(
            "{}: not a corpus manifest ({e}); mend it or choose another (nothing was written)",
            path.display()
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_story_is_added_to_a_new_manifest_only_where_there_is_none() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("corpus.json");
        assert!(manifest_to_extend(&missing).unwrap().stories.is_empty());
        // Damaged (cut mid-object): an error naming the file, and the file is untouched.
        let damaged = dir.path().join("damaged.json");
        let text = "{\"format_version\": 1, \"stories\": [{\"id\": \"a\"";
        std::fs::write(&damaged, text).unwrap();
        let e = manifest_to_extend(&damaged).unwrap_err();
        assert!(
            e.contains("damaged.json") && e.contains("nothing was written"),
            "{e}"
        );
        assert_eq!(std::fs::read_to_string(&damaged).unwrap(), text);
        // A folder where the manifest should be: an error, not a new manifest.
        let folder = dir.path().join("folder.json");
        std::fs::create_dir(&folder).unwrap();
        assert!(manifest_to_extend(&folder).is_err());
    }
}
