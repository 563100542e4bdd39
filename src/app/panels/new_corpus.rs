//! The Import panel's "Create a corpus" card: a manifest from a folder of talking_heads clips (as
//! `headgesture corpus from-talking-heads`), or a new synthetic speaker with planted truth (as
//! `headgesture corpus synth`). Both run as jobs (the synthesis with progress and Cancel), and the new
//! manifest becomes the workspace's corpus.

use std::path::{Path, PathBuf};

use egui::RichText;

use crate::corpus::synthetic::{SynthParams, VoiceKind};
use crate::corpus::talking_heads::{
    ClipSource, TalkingHeadsOptions, is_clip_folder, manifest_from_talking_heads, parse_clip_name,
};

use super::super::jobs::apply;
use super::super::theme;
use super::super::workbench::{Action, AppCtx, State};
use super::{Pick, pick_folder, save_file};

/// The folder, inside the workspace's, where new corpora go when no place is chosen.
pub const CORPORA_DIR: &str = "corpora";

pub struct NewCorpusForms {
    /// The talking_heads folder.
    pub th_dir: String,
    /// Keep the clips of this speaker only (empty: every speaker).
    pub th_speaker: String,
    /// Clip ids for the test split, comma separated (empty: the importer's rule).
    pub th_test: String,
    pub th_source: ClipSource,
    /// The speakers found in `th_dir` (scanned when the folder changes).
    th_scanned: Option<(String, Result<Vec<String>, String>)>,
    pub synth: SynthParams,
    /// What "Create corpus…" captured, until its save dialog answers.
    pub pending_import: Option<PendingImport>,
    /// The settings "Generate into a folder…" captured, until its folder dialog answers.
    pub pending_synth: Option<SynthParams>,
    /// Ask where (a dialog); otherwise a new name in the workspace's `corpora` folder.
    pub choose_file: bool,
    /// The folder "Generate" chose (no dialog), handled once the form is drawn.
    generate_into: Option<PathBuf>,
}

impl Default for NewCorpusForms {
    fn default() -> Self {
        Self {
            th_dir: String::new(),
            th_speaker: String::new(),
            th_test: String::new(),
            th_source: ClipSource::Angles,
            th_scanned: None,
            pending_import: None,
            pending_synth: None,
            choose_file: false,
            generate_into: None,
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

/// The speakers of the clip folders in `dir` (folders with audio.wav and head_pose.csv; sorted, each
/// once), or why there are none.
fn speakers_in(dir: &Path) -> Result<Vec<String>, String> {
    let entries =
        std::fs::read_dir(dir).map_err(|e| format!("cannot list {}: {e}", dir.display()))?;
    let mut v: Vec<String> = entries
        .flatten()
        .filter(|e| is_clip_folder(&e.path()))
        .map(|e| parse_clip_name(&e.file_name().to_string_lossy()).0)
        .collect();
    v.sort();
    v.dedup();
    if v.is_empty() {
        return Err(format!(
            "no clip folders (with audio.wav and head_pose.csv) in {}",
            dir.display()
        ));
    }
    Ok(v)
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

/// What "Create corpus…" captured when it was pressed.
#[derive(Clone)]
pub struct PendingImport {
    pub dir: PathBuf,
    pub options: TalkingHeadsOptions,
    /// Files the new manifest must not replace: every file the workspace reads.
    pub protected: Vec<PathBuf>,
}

impl NewCorpusForms {
    pub fn picked(&mut self, cx: &mut AppCtx<'_>, purpose: Pick, path: PathBuf) {
        match purpose {
            Pick::TalkingHeadsFolder => self.th_dir = path.display().to_string(),
            Pick::TalkingHeadsManifest => match self.pending_import.take() {
                Some(p) => create_from_talking_heads(cx, p, path),
                None => cx.jobs.report_error(
                    "Importing talking_heads clips",
                    "nothing was waiting for this manifest: press Create corpus… again",
                ),
            },
            Pick::SynthFolder => match self.pending_synth.take() {
                Some(p) => create_synthetic(cx, p, path),
                None => cx.jobs.report_error(
                    "Generating a synthetic speaker",
                    "nothing was waiting for this folder: press Generate into a folder… again",
                ),
            },
            _ => {}
        }
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, cx: &mut AppCtx<'_>) {
        theme::card(ui, |ui| {
            ui.set_width(ui.available_width());
            egui::CollapsingHeader::new(RichText::new("Create a corpus").strong())
                .id_salt("create a corpus")
                .show(ui, |ui| {
                    let corpora = cx.state.ws.dir().join(CORPORA_DIR);
                    ui.checkbox(&mut self.choose_file, "choose where each corpus is written")
                        .on_hover_text(format!(
                            "On: a dialog asks for the manifest's file or the speaker's folder. \
                             Off: written in {} under a new name each time",
                            corpora.display()
                        ));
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
                Ok(Vec::new())
            } else {
                speakers_in(Path::new(&dir))
            };
            if !found.as_ref().is_ok_and(|v| v.contains(&self.th_speaker)) {
                self.th_speaker.clear();
            }
            self.th_scanned = Some((dir.clone(), found));
        }
        let scanned = self
            .th_scanned
            .as_ref()
            .map(|(_, v)| v.clone())
            .unwrap_or(Ok(Vec::new()));
        let speakers = scanned.clone().unwrap_or_default();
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
            let ready = !speakers.is_empty() && !busy;
            if ui
                .add_enabled(
                    ready,
                    egui::Button::new(if self.choose_file {
                        "Create corpus…"
                    } else {
                        "Create corpus"
                    }),
                )
                .on_disabled_hover_text("Choose a folder of clips first.")
                .clicked()
            {
                self.pending_import = Some(PendingImport {
                    dir: PathBuf::from(&dir),
                    options: th_options(&self.th_speaker, &self.th_test, self.th_source),
                    protected: super::super::motion::protected_inputs(cx.state),
                });
                let name = if self.th_speaker.is_empty() {
                    "corpus.json".to_owned()
                } else {
                    format!("{}_corpus.json", self.th_speaker)
                };
                if self.choose_file {
                    save_file(
                        cx.jobs,
                        Pick::TalkingHeadsManifest,
                        &name,
                        &[("Corpus manifest", &["json"])],
                    );
                } else {
                    let corpora = cx.state.ws.dir().join(CORPORA_DIR);
                    match super::super::motion::free_name(&corpora, &name, |_| false) {
                        Some(out) => self.picked(cx, Pick::TalkingHeadsManifest, out),
                        None => cx.jobs.report_error(
                            "Importing talking_heads clips",
                            format!("no free name for {name} in {}", corpora.display()),
                        ),
                    }
                }
            }
        });
        if let Err(e) = &scanned {
            ui.colored_label(theme::BAD, e);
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
            let valid = p.validate();
            if ui
                .add_enabled(
                    !busy && valid.is_ok(),
                    egui::Button::new(if self.choose_file {
                        "Generate into a folder…"
                    } else {
                        "Generate"
                    }),
                )
                .on_hover_text(if self.choose_file {
                    "Choose an empty or new folder"
                } else {
                    "Into a new folder of the workspace's corpora folder"
                })
                .clicked()
            {
                self.pending_synth = Some(p.clone());
                if self.choose_file {
                    pick_folder(cx.jobs, Pick::SynthFolder);
                } else {
                    let corpora = cx.state.ws.dir().join(CORPORA_DIR);
                    let name = format!("synthetic-seed{}", p.seed);
                    self.generate_into =
                        super::super::motion::free_name(&corpora, &name, |_| false);
                }
            }
            if let Err(e) = valid {
                ui.colored_label(theme::BAD, e.to_string());
            }
        });
        if let Some(out) = self.generate_into.take() {
            match out.parent().map(std::fs::create_dir_all) {
                Some(Err(e)) => {
                    self.pending_synth = None;
                    cx.jobs.report_error(
                        "Generating a synthetic speaker",
                        format!(
                            "cannot create the folder for {} ({e}); tick \"choose where each corpus \
                             is written\" to pick another place",
                            out.display()
                        ),
                    )
                }
                _ => self.picked(cx, Pick::SynthFolder, out),
            }
        }
    }
}

/// Writes the manifest of the clips `p` describes to `out` (a job), then opens it. Refuses to replace
/// any clip file of the folder or any file the workspace reads.
fn create_from_talking_heads(cx: &mut AppCtx<'_>, p: PendingImport, out: PathBuf) {
    let out = if out.extension().is_some() {
        out
    } else {
        out.with_extension("json")
    };
    cx.jobs.spawn(
        "new corpus",
        format!("Importing the clips of {}", p.dir.display()),
        move |_| {
            let manifest = manifest_from_talking_heads(&p.dir, &out, &p.options)?;
            let clips = crate::corpus::talking_heads::clip_files(&p.dir);
            let inputs = clips
                .iter()
                .map(|(what, f)| (what.clone(), f.clone()))
                .chain(
                    p.protected
                        .iter()
                        .map(|f| ("a file the workspace reads".to_owned(), f.clone())),
                );
            for (what, input) in inputs {
                if crate::fsutil::same_target(&input, &out) {
                    anyhow::bail!(
                        "refusing to write the manifest over {} ({what}); choose another name",
                        input.display()
                    );
                }
            }
            manifest.save(&out)?;
            let skipped: Vec<String> = crate::corpus::talking_heads::incomplete_clips(&p.dir)
                .into_iter()
                .map(|(folder, missing)| format!("{} (no {missing})", folder.display()))
                .collect();
            Ok(apply(move |s: &mut State| {
                s.messages.push(format!(
                    "wrote {} ({} stories{})",
                    out.display(),
                    manifest.stories.len(),
                    if skipped.is_empty() {
                        String::new()
                    } else {
                        format!("; skipped {}", skipped.join(", "))
                    }
                ));
                s.actions.push(Action::Picked(Pick::Corpus, out));
                Ok(())
            }))
        },
    );
}

/// Generates the synthetic speaker `params` into the folder `dir` (a job with progress and Cancel),
/// then opens its manifest. `dir` must be a new name or an empty folder (not a link); a cancelled or
/// failed generation leaves it as it was ([`crate::corpus::synthetic::synthesize_new`]).
fn create_synthetic(cx: &mut AppCtx<'_>, params: SynthParams, dir: PathBuf) {
    cx.jobs.spawn(
        "new corpus",
        format!("Generating a synthetic speaker in {}", dir.display()),
        move |ctl| {
            let report = crate::corpus::synthetic::synthesize_new(&dir, &params, ctl)?;
            let manifest = dir.join("corpus.json");
            Ok(apply(move |s: &mut State| {
                s.messages.push(format!(
                    "generated {} stories in {} ({:.1} s)",
                    report.stories.len(),
                    dir.display(),
                    report.total_s
                ));
                for l in &report.leftovers {
                    s.messages.push(format!(
                        "{} was left by a generation into the same folder that was stopped before \
                         it finished; nothing reads it, and it can be deleted (unless another \
                         generation into that folder is still running)",
                        l.display()
                    ));
                }
                s.actions.push(Action::Picked(Pick::Corpus, manifest));
                Ok(())
            }))
        },
    );
}
