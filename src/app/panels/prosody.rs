//! Prosody panel (§2.2): the waveform, the pitch contour (Praat's AC method) and the intensity (Kaiser-20,
//! 32 ms) of a story with the active utterances shaded, optionally the features f^p = [V, ΔV, I]; all
//! plots share one zoomable time axis and the play head; clicking a plot seeks. The utterance-detection
//! thresholds are edited on the right (undoable) and the stream is recomputed in the background.

use egui::RichText;
use egui_plot::{Line, PlotPoints};

use super::super::plots::{self, series_runs};
use super::super::theme;
use super::super::workbench::AppCtx;
use super::{header, load_story_clip, no_corpus, story_picker};

#[derive(Default)]
pub struct ProsodyPanel {
    pub show_features: bool,
}

impl ProsodyPanel {
    pub fn ui(&mut self, ui: &mut egui::Ui, cx: &mut AppCtx<'_>) {
        header(
            ui,
            "Prosody",
            "§2.2 — pitch, intensity and active utterances; f^p = [V, ΔV, I] at 100 Hz",
        );
        if no_corpus(ui, cx) {
            return;
        }
        let mut idx = 0;
        ui.horizontal(|ui| {
            idx = story_picker(ui, cx).unwrap_or(0);
            ui.separator();
            ui.checkbox(&mut self.show_features, "Features V, ΔV, I");
        });
        load_story_clip(cx, idx, "story");
        cx.player.transport_ui(ui);
        ui.add_space(4.0);

        egui::Panel::right("prosody params")
            .resizable(false)
            .exact_size(260.0)
            .frame(egui::Frame::new().inner_margin(egui::Margin {
                left: 12,
                ..Default::default()
            }))
            .show(ui, |ui| self.params_ui(ui, cx, idx));

        let story = &cx.state.session.stories[idx];
        let duration = story.duration_s();
        let link = egui::Id::unique(("prosody time", &story.id));
        let t_play = cx.player.position_s();
        let n_plots = if self.show_features { 4.0 } else { 3.0 };
        let h = ((ui.available_height() - 8.0 * n_plots) / n_plots).max(90.0);
        let prosody = story.prosody.clone();
        let utterances: Vec<(f64, f64)> = prosody
            .as_ref()
            .map(|p| {
                p.utterances
                    .iter()
                    .map(|u| (u.start as f64 / p.rate_hz, u.end as f64 / p.rate_hz))
                    .collect()
            })
            .unwrap_or_default();
        let mut seek = None;

        let env = story.waveform.clone();
        let r = plots::time_plot("waveform", link, h)
            .default_x_bounds(0.0, duration)
            .y_axis_label("amplitude")
            .show(ui, |pu| {
                let (t0, t1) = plots::visible_x(pu, duration);
                let pts = env.points(t0, t1, plots::columns(pu));
                plots::spans(pu, "", utterances.iter().copied(), theme::UTTERANCE);
                pu.line(
                    Line::new("waveform", PlotPoints::new(pts))
                        .color(theme::WAVEFORM)
                        .width(1.0),
                );
                plots::cursor(pu, t_play);
            });
        seek = seek.or(clicked_time(&r));

        match &prosody {
            None => {
                ui.add_space(8.0);
                if cx.jobs.is_busy(&format!("prosody:{}", story.id)) {
                    ui.horizontal(|ui| {
                        ui.spinner();
                        ui.label("Computing pitch and intensity…");
                    });
                } else {
                    ui.weak("The prosody stream has not been computed.");
                }
            }
            Some(p) => {
                let rate = p.rate_hz;
                let r = plots::time_plot("pitch", link, h)
                    .default_x_bounds(0.0, duration)
                    .y_axis_label("F0 (Hz)")
                    .show(ui, |pu| {
                        let (t0, t1) = plots::visible_x(pu, duration);
                        plots::spans(pu, "", utterances.iter().copied(), theme::UTTERANCE);
                        for run in
                            series_runs(&p.f0_hz, rate, t0, t1, plots::columns(pu), |f| f > 0.0)
                        {
                            pu.line(
                                Line::new("F0", PlotPoints::new(run))
                                    .color(theme::PITCH)
                                    .width(1.6),
                            );
                        }
                        plots::cursor(pu, t_play);
                    });
                seek = seek.or(clicked_time(&r));
                let r = plots::time_plot("intensity", link, h)
                    .default_x_bounds(0.0, duration)
                    .y_axis_label("intensity (dB)")
                    .show(ui, |pu| {
                        let (t0, t1) = plots::visible_x(pu, duration);
                        plots::spans(pu, "", utterances.iter().copied(), theme::UTTERANCE);
                        // Digital silence reads as −300 dB: show only the top 80 dB.
                        let floor = p
                            .intensity_db
                            .iter()
                            .copied()
                            .filter(|v| v.is_finite())
                            .fold(f64::MIN, f64::max)
                            - 80.0;
                        for run in
                            series_runs(&p.intensity_db, rate, t0, t1, plots::columns(pu), |v| {
                                v.is_finite() && v > floor
                            })
                        {
                            pu.line(
                                Line::new("intensity", PlotPoints::new(run))
                                    .color(theme::INTENSITY)
                                    .width(1.4),
                            );
                        }
                        plots::cursor(pu, t_play);
                    });
                seek = seek.or(clicked_time(&r));
                if self.show_features {
                    let r = plots::time_plot("features", link, h)
                        .default_x_bounds(0.0, duration)
                        .y_axis_label("f^p")
                        .legend(egui_plot::Legend::default())
                        .show(ui, |pu| {
                            let (t0, t1) = plots::visible_x(pu, duration);
                            let cols = plots::columns(pu);
                            for (name, values, color) in [
                                ("V", &p.v, theme::PITCH),
                                ("ΔV", &p.dv, theme::ACCENT),
                                ("I", &p.i, theme::INTENSITY),
                            ] {
                                for run in series_runs(values, rate, t0, t1, cols, f64::is_finite) {
                                    pu.line(
                                        Line::new(name, PlotPoints::new(run))
                                            .color(color)
                                            .width(1.2),
                                    );
                                }
                            }
                            plots::cursor(pu, t_play);
                        });
                    seek = seek.or(clicked_time(&r));
                }
            }
        }
        if let Some(t) = seek {
            cx.player.seek(t);
        }
    }

    fn params_ui(&mut self, ui: &mut egui::Ui, cx: &mut AppCtx<'_>, idx: usize) {
        theme::card(ui, |ui| {
            ui.set_width(ui.available_width());
            theme::section(
                ui,
                "Active utterances",
                "Loud runs of the intensity, joined across short pauses.",
            );
            let u = &mut cx.state.ws.file.params.prosody.utterance;
            egui::Grid::new("utt params").num_columns(2).show(ui, |ui| {
                ui.label("below peak (dB)");
                ui.add(
                    egui::DragValue::new(&mut u.speech_db_below_peak)
                        .range(5.0..=80.0)
                        .clamp_existing_to_range(false)
                        .speed(0.5),
                );
                ui.end_row();
                ui.label("above floor (dB)");
                ui.add(
                    egui::DragValue::new(&mut u.noise_margin_db)
                        .range(0.0..=40.0)
                        .clamp_existing_to_range(false)
                        .speed(0.25),
                );
                ui.end_row();
                ui.label("min pause (s)");
                ui.add(
                    egui::DragValue::new(&mut u.min_pause_s)
                        .range(0.0..=2.0)
                        .clamp_existing_to_range(false)
                        .speed(0.01)
                        .fixed_decimals(2),
                );
                ui.end_row();
                ui.label("min utterance (s)");
                ui.add(
                    egui::DragValue::new(&mut u.min_utterance_s)
                        .range(0.0..=5.0)
                        .clamp_existing_to_range(false)
                        .speed(0.01)
                        .fixed_decimals(2),
                );
                ui.end_row();
                ui.label("hangover (s)");
                ui.add(
                    egui::DragValue::new(&mut u.hangover_s)
                        .range(0.0..=0.5)
                        .clamp_existing_to_range(false)
                        .speed(0.005)
                        .fixed_decimals(3),
                );
                ui.end_row();
            });
            ui.add_space(4.0);
            theme::section(ui, "Pitch", "Praat's \"To Pitch (ac)\" range.");
            let p = &mut cx.state.ws.file.params.prosody;
            egui::Grid::new("pitch params")
                .num_columns(2)
                .show(ui, |ui| {
                    ui.label("floor (Hz)");
                    ui.add(
                        egui::DragValue::new(&mut p.pitch.pitch_floor_hz)
                            .range(30.0..=300.0)
                            .clamp_existing_to_range(false),
                    );
                    ui.end_row();
                    ui.label("ceiling (Hz)");
                    ui.add(
                        egui::DragValue::new(&mut p.pitch.pitch_ceiling_hz)
                            .range(100.0..=1200.0)
                            .clamp_existing_to_range(false),
                    );
                    ui.end_row();
                    ui.label("V low-pass (Hz)");
                    ui.add(
                        egui::DragValue::new(&mut p.pitch_lowpass_cutoff_hz)
                            .range(0.5..=40.0)
                            .clamp_existing_to_range(false)
                            .speed(0.1),
                    );
                    ui.end_row();
                });
            if ui.small_button("Defaults").clicked() {
                cx.state.ws.file.params.prosody = crate::prosody::ProsodyParams::default();
            }
        });
        ui.add_space(8.0);
        let story = &cx.state.session.stories[idx];
        theme::card(ui, |ui| {
            ui.set_width(ui.available_width());
            theme::section(ui, "This story", "");
            match &story.prosody {
                Some(p) => {
                    egui::Grid::new("prosody stats")
                        .num_columns(2)
                        .show(ui, |ui| {
                            let row = |ui: &mut egui::Ui, k: &str, v: String| {
                                ui.label(RichText::new(k).weak());
                                ui.monospace(v);
                                ui.end_row();
                            };
                            row(ui, "frames", format!("{} @ {} Hz", p.len(), p.rate_hz));
                            row(ui, "utterances", p.utterances.len().to_string());
                            row(
                                ui,
                                "active",
                                format!("{:.0} %", 100.0 * p.active_fraction()),
                            );
                            row(
                                ui,
                                "voiced",
                                format!("{:.0} %", 100.0 * p.voiced_fraction()),
                            );
                            if let Some(m) = p.stats.pitch_mean_hz {
                                row(ui, "mean F0", format!("{m:.1} Hz"));
                            }
                            if let Some(m) = p.stats.intensity_mean_db {
                                row(ui, "mean I", format!("{m:.1} dB"));
                            }
                        });
                }
                None => {
                    ui.weak("not computed yet");
                }
            }
        });
    }
}

/// The time under a click on a time plot.
pub fn clicked_time<R>(r: &egui_plot::PlotResponse<R>) -> Option<f64> {
    if r.response.clicked() {
        let pos = r.response.interact_pointer_pos()?;
        Some(r.transform.value_from_position(pos).x)
    } else {
        None
    }
}
