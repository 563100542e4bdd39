//! The Import panel's "Create a corpus" card: a manifest from a folder of talking_heads clips (as
//! `headgesture corpus from-talking-heads`), or a new synthetic speaker with planted truth (as
//! `headgesture corpus synth`). Both run as jobs (the synthesis with progress and Cancel), and the new
//! manifest becomes the workspace's corpus.

use std::path::{Path, PathBuf};

use egui::RichText;

use crate::corpus::synthetic::{SynthParams, VoiceKind};
use crate::corpus::talking_heads::{
    ClipSource, TalkingHeadsOptions, manifest_from_talking_heads, parse_clip_name,
};

use super::super::jobs::apply;
use super::super::theme;
use super::super::workbench::{Action, AppCtx, State};
use super::{Pick, pick_folder, save_file};

pub struct NewCorpusForms {
    /// The talking_heads folder.
    pub th_dir: String,
    /// Keep the clips of this speaker only (empty: every speaker).
    pub th_speaker: String,
    /// Clip ids for the test split, comma separated (empty: the importer's rule).
    pub th_test: String,
    pub th_source: ClipSource,
    /// The speakers found in `th_dir` (scanned when the folder changes).
    th_scanned: Option<(String, Vec<String>)>,
    pub synth: SynthParams,
}

impl Default for NewCorpusForms {
    fn default() -> Self {
        Self {
            th_dir: String::new(),
            th_speaker: String::new(),
            th_test: String::new(),
            th_source: ClipSource::Angles,
            th_scanned: None,
            // A quick speaker by default (the CLI's default is 4 stories of 90 s with video).
            synth: SynthParams {
                stories: 3,
                story_seconds: 45.0,
                video: false,
                ..SynthParams::default()
            },
        }
    }
}

/// The speakers of the clip folders in `dir` (sorted, each once).
fn speakers_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.path().is_dir())
        .map(|e| parse_clip_name(&e.file_name().to_string_lossy()).0)
        .collect();
    v.sort();
    v.dedup();
    v
}

/// The options the talking_heads form describes.
fn th_options(speaker: &str, test: &str, source: ClipSource) -> TalkingHeadsOptions {
    TalkingHeadsOptions {
        speaker: Some(speaker.trim().to_owned()).filter(|s| !s.is_empty()),
        test_ids: test
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(str::to_owned)
            .collect(),
        source,
    }
}

impl NewCorpusForms {
    pub fn picked(&mut self, cx: &mut AppCtx<'_>, purpose: Pick, path: PathBuf) {
        match purpose {
            Pick::TalkingHeadsFolder => self.th_dir = path.display().to_string(),
            Pick::TalkingHeadsManifest => self.create_from_talking_heads(cx, path),
            Pick::SynthFolder => self.create_synthetic(cx, path),
            _ => {}
        }
    }

    /// Writes the manifest of the talking_heads form to `out` (a job), then opens it.
    pub fn create_from_talking_heads(&mut self, cx: &mut AppCtx<'_>, out: PathBuf) {
        let dir = PathBuf::from(self.th_dir.trim());
        let opts = th_options(&self.th_speaker, &self.th_test, self.th_source);
        cx.jobs.spawn(
            "new corpus",
            format!("Importing the clips of {}", dir.display()),
            move |_| {
                let manifest = manifest_from_talking_heads(&dir, &out, &opts)?;
                // The manifest never replaces one of the clip files it lists (paths relative to it).
                let base = out.parent().unwrap_or(Path::new("."));
                for s in &manifest.stories {
                    for (_, rel) in s.data_files() {
                        let input = base.join(rel);
                        if crate::fsutil::same_file(&input, &out) {
                            anyhow::bail!(
                                "refusing to write the manifest over {}, a file of story {}; choose \
                                 another name",
                                input.display(),
                                s.id
                            );
                        }
                    }
                }
                manifest.save(&out)?;
                Ok(apply(move |s: &mut State| {
                    s.messages.push(format!(
                        "wrote {} ({} stories)",
                        out.display(),
                        manifest.stories.len()
                    ));
                    s.actions.push(Action::Picked(Pick::Corpus, out));
                    Ok(())
                }))
            },
        );
    }

    /// Generates the synthetic speaker of the form into the folder `dir` (a job with progress and
    /// Cancel), then opens its manifest. The folder must be empty or new; a cancelled or failed
    /// generation leaves it empty (or absent) again.
    pub fn create_synthetic(&mut self, cx: &mut AppCtx<'_>, dir: PathBuf) {
        let params = self.synth.clone();
        cx.jobs.spawn(
            "new corpus",
            format!("Generating a synthetic speaker in {}", dir.display()),
            move |ctl| {
                if let Ok(mut entries) = std::fs::read_dir(&dir)
                    && entries.next().is_some()
                {
                    anyhow::bail!(
                        "{} is not empty: a synthetic speaker is generated into an empty or new folder, \
                         so that nothing there is written over",
                        dir.display()
                    );
                }
                let existed = dir.exists();
                let report = match crate::corpus::synthetic::synthesize(&dir, &params, ctl) {
                    Ok(r) => r,
                    Err(e) => {
                        // Cancelled or failed: no half-written speaker is left (the folder was empty).
                        let _ = std::fs::remove_dir_all(&dir);
                        if existed {
                            let _ = std::fs::create_dir(&dir);
                        }
                        return Err(e.into());
                    }
                };
                let manifest = report.manifest.clone();
                Ok(apply(move |s: &mut State| {
                    s.messages.push(format!(
                        "generated {} stories in {} ({:.1} s)",
                        report.stories.len(),
                        dir.display(),
                        report.total_s
                    ));
                    s.actions.push(Action::Picked(Pick::Corpus, manifest));
                    Ok(())
                }))
            },
        );
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, cx: &mut AppCtx<'_>) {
        theme::card(ui, |ui| {
            ui.set_width(ui.available_width());
            egui::CollapsingHeader::new(RichText::new("Create a corpus").strong())
                .id_salt("create a corpus")
                .show(ui, |ui| {
                    self.talking_heads_ui(ui, cx);
                    ui.separator();
                    self.synthetic_ui(ui, cx);
                });
        });
    }

    fn talking_heads_ui(&mut self, ui: &mut egui::Ui, cx: &mut AppCtx<'_>) {
        theme::section(
            ui,
            "From talking_heads clips",
            "A folder of clip folders, each with audio.wav and head_pose.csv (and video.mp4), as \
             `headgesture corpus from-talking-heads`.",
        );
        let busy = cx.jobs.is_busy("new corpus");
        ui.horizontal(|ui| {
            ui.label("Folder");
            ui.add(
                egui::TextEdit::singleline(&mut self.th_dir)
                    .desired_width((ui.available_width() - 120.0).max(160.0))
                    .hint_text("path/to/talking_heads"),
            );
            if ui.button("Browse…").clicked() {
                pick_folder(cx.jobs, Pick::TalkingHeadsFolder);
            }
        });
        let dir = self.th_dir.trim().to_owned();
        if self.th_scanned.as_ref().map(|(d, _)| d.as_str()) != Some(dir.as_str()) {
            let found = if dir.is_empty() {
                Vec::new()
            } else {
                speakers_in(Path::new(&dir))
            };
            self.th_scanned = Some((dir.clone(), found));
        }
        let speakers = self
            .th_scanned
            .as_ref()
            .map(|(_, v)| v.clone())
            .unwrap_or_default();
        ui.horizontal(|ui| {
            ui.label("Speaker");
            egui::ComboBox::from_id_salt("talking heads speaker")
                .selected_text(if self.th_speaker.is_empty() {
                    "every speaker".to_owned()
                } else {
                    self.th_speaker.clone()
                })
                .show_ui(ui, |ui| {
                    ui.selectable_value(&mut self.th_speaker, String::new(), "every speaker");
                    for s in &speakers {
                        ui.selectable_value(&mut self.th_speaker, s.clone(), s);
                    }
                });
            ui.label("head motion");
            ui.selectable_value(&mut self.th_source, ClipSource::Angles, "head_pose.csv")
                .on_hover_text("The measured head angles of each clip");
            ui.selectable_value(&mut self.th_source, ClipSource::Video, "video.mp4")
                .on_hover_text("Each clip's video, to be tracked (monocular) in the Tracking panel");
            ui.label("test clips");
            ui.add(
                egui::TextEdit::singleline(&mut self.th_test)
                    .desired_width(180.0)
                    .hint_text("ids, comma separated"),
            )
            .on_hover_text(
                "The clip ids of the test split; empty: for each speaker with two or more clips, the one with the \
                 highest number (as the CLI does)",
            );
            let ready = !dir.is_empty() && !busy;
            if ui
                .add_enabled(ready, egui::Button::new("Create corpus…"))
                .on_disabled_hover_text("Choose the folder first.")
                .clicked()
            {
                let name = if self.th_speaker.is_empty() {
                    "corpus.json".to_owned()
                } else {
                    format!("{}_corpus.json", self.th_speaker)
                };
                save_file(
                    cx.jobs,
                    Pick::TalkingHeadsManifest,
                    &name,
                    &[("Corpus manifest", &["json"])],
                );
            }
        });
        if !dir.is_empty() && speakers.is_empty() {
            ui.colored_label(theme::BAD, format!("no clip folders in {dir}"));
        }
    }

    fn synthetic_ui(&mut self, ui: &mut egui::Ui, cx: &mut AppCtx<'_>) {
        theme::section(
            ui,
            "A synthetic speaker",
            "Speech, head motion and (optionally) stereo video with planted gesture and prosody patterns \
             and their truth, as `headgesture corpus synth`; the last story is the test split.",
        );
        let p = &mut self.synth;
        ui.horizontal(|ui| {
            ui.label("stories");
            ui.add(egui::DragValue::new(&mut p.stories).range(1..=50));
            ui.label("seconds each");
            ui.add(egui::DragValue::new(&mut p.story_seconds).range(5.0..=3600.0));
            ui.label("seed");
            ui.add(egui::DragValue::new(&mut p.seed));
            ui.label("coupling");
            ui.add(
                egui::DragValue::new(&mut p.coupling)
                    .range(0.51..=1.0)
                    .speed(0.01),
            )
            .on_hover_text(
                "Probability of each joint pattern's primary prosody pattern: how much the speech says \
                 about the gesture (0.7 by default)",
            );
            egui::ComboBox::from_id_salt("synthetic voice")
                .selected_text(match p.voice {
                    VoiceKind::Male => "male voice",
                    VoiceKind::Female => "female voice",
                })
                .show_ui(ui, |ui| {
                    ui.selectable_value(&mut p.voice, VoiceKind::Male, "male voice");
                    ui.selectable_value(&mut p.voice, VoiceKind::Female, "female voice");
                });
            ui.checkbox(&mut p.video, "stereo video")
                .on_hover_text("Also render a stereo pair per story (slow: to be tracked)");
        });
        ui.horizontal(|ui| {
            ui.label("planted patterns: gesture");
            ui.add(egui::DragValue::new(&mut p.gesture_patterns).range(1..=5));
            ui.label("prosody");
            ui.add(egui::DragValue::new(&mut p.prosody_patterns).range(1..=5));
            ui.label("joint");
            ui.add(egui::DragValue::new(&mut p.joint_patterns).range(1..=20));
            let busy = cx.jobs.is_busy("new corpus");
            if ui
                .add_enabled(!busy, egui::Button::new("Generate into a folder…"))
                .on_hover_text("Choose an empty or new folder")
                .clicked()
            {
                pick_folder(cx.jobs, Pick::SynthFolder);
            }
        });
        if let Err(e) = p.validate() {
            ui.colored_label(theme::BAD, e.to_string());
        }
    }
}
