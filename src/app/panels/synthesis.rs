//! Synthesis panel (§4): pick a speech file, synthesize head motion from it with the trained models, and
//! compare: the original and synthesized Euler angles overlaid, the rendered heads playing with the
//! speech, and the ε_n / ε_m / ε_e table of Γgp against the IOHMM and the reference points over many
//! trials (Table 1).

use std::path::PathBuf;

use egui::RichText;

use super::super::analysis::SynthesisResult;

use super::super::motion::{self, MotionExport, MotionFormat, MotionPane};
use super::super::playback::Clip;
use super::super::plots;
use super::super::theme;
use super::super::workbench::{Action, AppCtx};
use super::prosody::clicked_time;
use super::{Pick, empty, header, no_corpus, pick_file, save_file};

pub struct SynthesisPanel {
    pub wav_text: String,
    /// A rendered video shows the recorded head beside the synthesized one, when the speech has
    /// recorded motion.
    pub video_beside_recorded: bool,
    /// Size of one head's picture in a rendered video.
    pub video_size: [u32; 2],
    /// What a save button captured when it was pressed, until its save dialog answers.
    pub pending: Option<MotionExport>,
    /// Save through a dialog; otherwise under a new name in the workspace's exports folder.
    pub choose_file: bool,
}

impl Default for SynthesisPanel {
    fn default() -> Self {
        Self {
            wav_text: String::new(),
            video_beside_recorded: true,
            video_size: motion::DEFAULT_VIDEO_SIZE,
            pending: None,
            choose_file: false,
        }
    }
}

impl SynthesisPanel {
    /// What saving the current synthesis in `format` writes: the synthesized series (with the recorded
    /// one beside it in a video, when chosen and known), the panel's head, the video size and the
    /// protected inputs, all as they are now.
    fn export_of(
        &self,
        cx: &AppCtx<'_>,
        s: &SynthesisResult,
        format: MotionFormat,
    ) -> MotionExport {
        let mesh = cx
            .heads
            .map(|h| h.a.clone())
            .unwrap_or_else(|| crate::render::MeshHandle::new(crate::mesh::builtin::head()));
        let mut panes = vec![MotionPane {
            angles: s.synthesized.clone(),
            mesh: mesh.clone(),
            yaw_deg: 0.0,
        }];
        let mut clock = 0;
        if format == MotionFormat::Video
            && self.video_beside_recorded
            && let Some(o) = &s.original
        {
            panes.insert(
                0,
                MotionPane {
                    angles: o.clone(),
                    mesh,
                    yaw_deg: 0.0,
                },
            );
            clock = 1;
        }
        let mut inputs = vec![s.wav.clone()];
        inputs.extend(motion::protected_inputs(cx.state));
        MotionExport {
            what: "the synthesized motion".into(),
            format,
            panes,
            clock,
            audio: Some(s.wav.clone()),
            pane_size: self.video_size,
            inputs,
        }
    }

    /// Saves what the save button of `format` captured to `path` (the save dialog's answer), as a job.
    pub fn export_to(&mut self, cx: &mut AppCtx<'_>, format: MotionFormat, path: PathBuf) {
        match self.pending.take() {
            Some(e) if e.format == format => motion::spawn(cx.jobs, e, path),
            _ => cx.jobs.report_error(
                "Saving the synthesized motion",
                format!(
                    "nothing was waiting to be saved as {}: press {} again",
                    path.display(),
                    format.button(true)
                ),
            ),
        }
    }

    /// The buttons that save the synthesized motion.
    fn export_row(&mut self, ui: &mut egui::Ui, cx: &mut AppCtx<'_>, s: &SynthesisResult) {
        ui.horizontal_wrapped(|ui| {
            ui.label("Save the synthesized motion:");
            let stem = s
                .wav
                .file_stem()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| "speech".into());
            let exports = cx.state.ws.dir().join(motion::EXPORTS_DIR);
            for f in MotionFormat::ALL {
                if ui
                    .button(f.button(self.choose_file))
                    .on_hover_text(f.hover())
                    .clicked()
                {
                    let export = self.export_of(cx, s, f);
                    let name = format!("{stem}.synth-seed{}.{}", s.seed, f.extension());
                    if self.choose_file {
                        self.pending = Some(export);
                        save_file(
                            cx.jobs,
                            Pick::SynthesisExport(f),
                            &name,
                            &[(f.kind(), f.extensions())],
                        );
                    } else {
                        match motion::export_name(cx.jobs, &exports, &name) {
                            Ok(out) => motion::spawn(cx.jobs, export, out),
                            Err(e) => cx.jobs.report_error("Saving the synthesized motion", e),
                        }
                    }
                }
            }
            motion::choose_file_checkbox(ui, &mut self.choose_file, &exports);
            ui.label("video");
            motion::video_size_combo(ui, "synthesis video size", &mut self.video_size);
            if s.original.is_some() {
                ui.checkbox(
                    &mut self.video_beside_recorded,
                    "recorded head beside it",
                )
                .on_hover_text(
                    "The video shows the recorded motion on the left, the synthesized on the right",
                );
            }
        });
    }

    pub fn picked(&mut self, cx: &mut AppCtx<'_>, path: PathBuf) {
        self.wav_text = path.display().to_string();
        cx.state.ws.file.synthesis_wav = Some(cx.state.ws.store_path(&path));
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, cx: &mut AppCtx<'_>) {
        header(
            ui,
            "Synthesis",
            "§4 — speech in, head motion out; ε_n, ε_m, ε_e against the IOHMM (Table 1)",
        );
        if no_corpus(ui, cx) {
            return;
        }
        if self.wav_text.is_empty()
            && let Some(w) = &cx.state.ws.file.synthesis_wav
        {
            self.wav_text = cx.state.ws.resolve(w).display().to_string();
        }
        let trained = cx.state.analysis.joint.is_some();
        theme::card(ui, |ui| {
            ui.set_width(ui.available_width());
            ui.horizontal_wrapped(|ui| {
                ui.label("Speech");
                ui.add(
                    egui::TextEdit::singleline(&mut self.wav_text)
                        .desired_width((ui.available_width() - 700.0).max(160.0))
                        .hint_text("speech.wav"),
                );
                if ui.button("Browse…").clicked() {
                    pick_file(cx.jobs, Pick::SynthesisWav, &[("Speech", &["wav"])]);
                }
                ui.label("seed");
                ui.add(egui::DragValue::new(
                    &mut cx.state.ws.file.params.synthesis.seed,
                ));
                {
                    use crate::synthesis::LabelDecoding;
                    let d = &mut cx.state.ws.file.params.synthesis.label_decoding;
                    egui::ComboBox::from_id_salt("label decoding")
                        .selected_text(match d {
                            LabelDecoding::Viterbi => "labels: Viterbi (eq. 19)",
                            LabelDecoding::Posterior => "labels: posterior",
                            LabelDecoding::Sampled => "labels: sampled path",
                        })
                        .show_ui(ui, |ui| {
                            ui.selectable_value(
                                d,
                                LabelDecoding::Viterbi,
                                "Viterbi path, eq. 19 (paper)",
                            );
                            ui.selectable_value(
                                d,
                                LabelDecoding::Posterior,
                                "frame-wise posterior (most probable label per frame)",
                            );
                            ui.selectable_value(
                                d,
                                LabelDecoding::Sampled,
                                "a path drawn from the posterior (another per seed)",
                            );
                        })
                        .response
                        .on_hover_text(
                            "How the gesture labels are read off Γgp for new speech; changing it \
                             re-runs Stage II's held-out ε_n",
                        );
                }
                {
                    use crate::synthesis::SpeechStats;
                    let before = cx.state.ws.file.params.synthesis.speech_stats;
                    let d = &mut cx.state.ws.file.params.synthesis.speech_stats;
                    egui::ComboBox::from_id_salt("speech stats")
                        .selected_text(match d {
                            SpeechStats::Own => "speech: own normalisation",
                            SpeechStats::Model => "speech: speaker's normalisation",
                        })
                        .show_ui(ui, |ui| {
                            ui.selectable_value(
                                d,
                                SpeechStats::Own,
                                "the speech's own mean and spread (§4; any voice)",
                            );
                            ui.selectable_value(
                                d,
                                SpeechStats::Model,
                                "the training speaker's (stored in the model)",
                            );
                        })
                        .response
                        .on_hover_text(
                            "Whose mean pitch and intensity are removed from the speech (§2.2), for \
                             Synthesize and for Evaluate. Another speaker's voice or recording level \
                             needs its own (prosody transplant)",
                        );
                    // A Table 1 of the other setting no longer describes what Evaluate would give.
                    if cx.state.ws.file.params.synthesis.speech_stats != before {
                        cx.state.analysis.evaluation = None;
                    }
                }
                let busy = cx.jobs.is_busy("synthesis");
                if ui
                    .add_enabled(
                        trained && !busy && !self.wav_text.trim().is_empty(),
                        egui::Button::new(RichText::new("✨ Synthesize").strong()),
                    )
                    .on_disabled_hover_text("Train Stages I and II first (Patterns, Joint model).")
                    .clicked()
                {
                    let p = PathBuf::from(self.wav_text.trim());
                    cx.state.ws.file.synthesis_wav = Some(cx.state.ws.store_path(&p));
                    cx.state.actions.push(Action::Synthesize(p));
                }
                ui.separator();
                ui.label("trials");
                ui.add(
                    egui::DragValue::new(&mut cx.state.ws.file.params.synthesis.trials)
                        .range(1..=1000).clamp_existing_to_range(false),
                );
                let busy = cx.jobs.is_busy("evaluate");
                if ui
                    .add_enabled(
                        trained && !busy,
                        egui::Button::new("Evaluate on the test split"),
                    )
                    .clicked()
                {
                    cx.state.actions.push(Action::Evaluate);
                }
            });
        });
        ui.add_space(6.0);
        if !trained {
            empty(
                ui,
                "No trained model yet",
                cx.state.analysis.unavailable.as_deref().unwrap_or(
                    "Synthesis needs Λg, Λp (Stage I) and Γgp (Stage II); they train by themselves once the \
                     corpus has angles and prosody.",
                ),
            );
            return;
        }
        // Table 1.
        if let Some(rows) = &cx.state.analysis.evaluation {
            theme::card(ui, |ui| {
                ui.set_width(ui.available_width());
                theme::section(
                    ui,
                    "Test split, mean ± std over trials (Table 1)",
                    "ε_n: normalised error (eq. 20), ε_m: Mahalanobis (eq. 21), ε_e: Euclidean (degrees). \
                     Green: the best of the four methods; the rows below the mean pose are yardsticks, not methods.",
                );
                egui::Grid::new("table 1")
                    .striped(true)
                    .spacing([28.0, 4.0])
                    .show(ui, |ui| {
                        for h in ["model", "ε_n", "ε_m", "ε_e (°)"] {
                            ui.label(RichText::new(h).strong());
                        }
                        ui.end_row();
                        let best = |f: fn(&super::super::analysis::MethodScores) -> f64| {
                            rows.iter()
                                .take(super::super::engine::TABLE1_METHODS)
                                .map(f)
                                .fold(f64::INFINITY, f64::min)
                        };
                        let (bn, bm, be) = (
                            best(|r| r.eps_n[0]),
                            best(|r| r.eps_m[0]),
                            best(|r| r.eps_e[0]),
                        );
                        for (k, r) in rows.iter().enumerate() {
                            ui.label(&r.method);
                            let method = k < super::super::engine::TABLE1_METHODS;
                            for (v, b) in [(r.eps_n, bn), (r.eps_m, bm), (r.eps_e, be)] {
                                let text =
                                    RichText::new(format!("{:.3} ± {:.3}", v[0], v[1])).monospace();
                                ui.label(if method && v[0] == b {
                                    text.color(theme::GOOD).strong()
                                } else {
                                    text
                                });
                            }
                            ui.end_row();
                        }
                    });
            });
            ui.add_space(6.0);
        } else if cx.jobs.is_busy("evaluate") {
            ui.horizontal(|ui| {
                ui.spinner();
                ui.label("Evaluating…");
            });
        }
        let Some(s) = cx.state.analysis.synthesis.clone() else {
            if cx.jobs.is_busy("synthesis") {
                ui.horizontal(|ui| {
                    ui.spinner();
                    ui.label("Synthesizing…");
                });
            } else {
                ui.weak("Choose a speech file and press Synthesize.");
            }
            return;
        };
        let duration = s.audio.duration_s();
        cx.player.load(Clip {
            key: format!("synthesis:{}:{}", s.wav.display(), s.seed),
            audio: Some(s.audio.clone()),
            start_s: 0.0,
            end_s: duration,
        });
        ui.horizontal(|ui| {
            // The story's name first: every talking_heads clip's speech is called audio.wav.
            let source = match &s.story {
                Some(story) => format!("{story}'s speech"),
                None => super::super::workbench::short(&s.wav),
            };
            ui.label(RichText::new(source).strong())
                .on_hover_text(s.wav.display().to_string());
            ui.weak(format!(
                "{} frames at {} fps, seed {}{}",
                s.synthesized.len(),
                s.synthesized.rate_hz,
                s.seed,
                if s.original.is_some() {
                    " — solid: recorded, dashed: synthesized"
                } else {
                    " — no recorded motion for this speech"
                }
            ));
        });
        self.export_row(ui, cx, &s);
        cx.player.transport_ui(ui);
        let t = cx.player.position_s();
        let h = (ui.available_height() - 8.0).max(160.0);
        ui.horizontal(|ui| {
            let heads_w = (h * 0.8).min(ui.available_width() * 0.4);
            if let Some(heads) = cx.heads {
                let at = |a: &crate::gesture::angles::HeadAngles| {
                    let k =
                        ((t * a.rate_hz).floor().max(0.0) as usize).min(a.len().saturating_sub(1));
                    a.deg.get(k).copied().unwrap_or_default()
                };
                let mut views = vec![("synthesized", at(&s.synthesized))];
                if let Some(o) = &s.original {
                    views.insert(0, ("recorded", at(o)));
                }
                let n = views.len() as f32;
                ui.vertical(|ui| {
                    ui.horizontal(|ui| {
                        for (i, (caption, ang)) in views.iter().enumerate() {
                            ui.vertical(|ui| {
                                let (rect, _) = ui.allocate_exact_size(
                                    egui::vec2(heads_w / n, h - 24.0),
                                    egui::Sense::hover(),
                                );
                                ui.painter().rect_filled(
                                    rect,
                                    6.0,
                                    egui::Color32::from_rgb(0x20, 0x24, 0x2b),
                                );
                                let view =
                                    crate::render::HeadView::new(heads.a.clone()).with_angles(*ang);
                                crate::render::egui_view::paint(
                                    ui.painter(),
                                    egui::Id::unique(("synthesis head", i)),
                                    rect,
                                    view,
                                );
                                ui.label(RichText::new(*caption).weak());
                            });
                        }
                    });
                });
            }
            let link = egui::Id::unique(("synthesis time", s.wav.display().to_string()));
            let r = plots::time_plot("synthesis angles", link, h)
                .default_x_bounds(0.0, duration)
                .y_axis_label("degrees")
                .legend(egui_plot::Legend::default().position(egui_plot::Corner::RightTop))
                .show(ui, |pu| {
                    if let Some(o) = &s.original {
                        plots::angle_lines(
                            pu,
                            &o.deg,
                            o.rate_hz,
                            &[],
                            "recorded ",
                            egui_plot::LineStyle::Solid,
                        );
                    }
                    plots::angle_lines(
                        pu,
                        &s.synthesized.deg,
                        s.synthesized.rate_hz,
                        &[],
                        "synthesized ",
                        egui_plot::LineStyle::dashed_dense(),
                    );
                    plots::cursor(pu, t);
                });
            if let Some(t) = clicked_time(&r) {
                cx.player.seek(t);
            }
        });
    }
}
