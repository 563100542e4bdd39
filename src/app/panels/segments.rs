//! Segments panel (the annotator's): every segment of a chosen gesture label with its duration and
//! log-likelihood; selecting one plays its video frames and speech and shows its angles and the head.
//! The user names labels here ("Nod", "Tilt left"); the names are workspace data and flow into every plot,
//! the exports and the TextGrid.

use egui::RichText;
use egui_plot::{Plot, VLine};

use super::super::frames::{FrameReader, FrameTexture};
use super::super::playback::{Clip, clock};
use super::super::plots;
use super::super::theme;
use super::super::workbench::AppCtx;
use super::super::workspace::Stream;
use super::{empty, header, no_corpus};

#[derive(Default)]
pub struct SegmentsPanel {
    pub label: usize,
    /// Index into the stream's segment list.
    pub selected: Option<usize>,
    pub sort_by_likelihood: bool,
    frames: Option<(String, FrameTexture)>,
}

impl SegmentsPanel {
    /// Selects segment `index` (of the gesture stream) and plays it.
    pub fn select(&mut self, cx: &mut AppCtx<'_>, index: usize) {
        let Some(r) = cx.state.analysis.gesture.as_ref() else {
            return;
        };
        let Some(seg) = r.segments.get(index) else {
            return;
        };
        let Some(story) = cx.state.session.story(&seg.story) else {
            return;
        };
        self.selected = Some(index);
        let (t0, t1) = (seg.start as f64 / r.rate_hz, seg.end as f64 / r.rate_hz);
        cx.player.load(Clip {
            key: format!("segment:{}:{}", seg.story, seg.start),
            audio: Some(story.audio.clone()),
            start_s: t0,
            end_s: t1,
        });
        cx.player.seek(t0);
        cx.player.play();
        *cx.story = Some(seg.story.clone());
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, cx: &mut AppCtx<'_>) {
        header(
            ui,
            "Segments",
            "every segment of a gesture pattern, with its duration and likelihood; name the patterns",
        );
        if no_corpus(ui, cx) {
            return;
        }
        let Some(r) = cx.state.analysis.gesture.clone() else {
            empty(
                ui,
                "No gesture segments yet",
                "Stage I (Patterns panel) segments the head motion into patterns; its segments are listed here.",
            );
            return;
        };
        let m = r.patterns();
        self.label = self.label.min(m.saturating_sub(1));
        // Left: the patterns with their names.
        egui::Panel::left("segment labels")
            .resizable(false)
            .exact_size(250.0)
            .frame(egui::Frame::new().inner_margin(egui::Margin {
                right: 12,
                ..Default::default()
            }))
            .show(ui, |ui| {
                theme::section(
                    ui,
                    "Gesture patterns",
                    "Segments in every story, test stories too (the Patterns panel's cards count \
                     the training stories'). Click to list; type to name.",
                );
                for l in 0..m {
                    let count = r.segments_of(l).count();
                    ui.horizontal(|ui| {
                        let (sw, _) =
                            ui.allocate_exact_size(egui::vec2(12.0, 12.0), egui::Sense::hover());
                        ui.painter().rect_filled(sw, 2.0, theme::label_color(l));
                        let selected = self.label == l;
                        let default = cx.state.ws.file.labels.name(Stream::Gesture, l);
                        if ui
                            .selectable_label(selected, format!("G{} · {count}×", l + 1))
                            .on_hover_text(format!(
                                "list its {count} segments (all stories, test stories too)"
                            ))
                            .clicked()
                        {
                            self.label = l;
                            self.selected = None;
                        }
                        let names = cx.state.ws.file.labels.map_mut(Stream::Gesture);
                        let mut text = names.get(&l).cloned().unwrap_or_default();
                        let edit = ui.add(
                            egui::TextEdit::singleline(&mut text)
                                .hint_text(default)
                                .desired_width(110.0)
                                .id_salt(("label name", l)),
                        );
                        if edit.changed() {
                            if text.trim().is_empty() {
                                names.remove(&l);
                            } else {
                                names.insert(l, text);
                            }
                        }
                    });
                }
            });
        let label = self.label;
        let name = cx.state.ws.file.labels.name(Stream::Gesture, label);
        let mut rows: Vec<usize> = r.segments_of(label).map(|(i, _)| i).collect();
        if self.sort_by_likelihood {
            rows.sort_by(|&a, &b| {
                r.segments[b]
                    .log_likelihood
                    .total_cmp(&r.segments[a].log_likelihood)
            });
        }
        ui.horizontal(|ui| {
            ui.label(RichText::new(format!("{name}: {} segments", rows.len())).strong());
            ui.separator();
            ui.checkbox(&mut self.sort_by_likelihood, "most likely first");
        });
        let table_h = (ui.available_height() * 0.36).max(120.0);
        let mut clicked = None;
        egui::ScrollArea::vertical()
            .id_salt("segment table")
            .max_height(table_h)
            .show(ui, |ui| {
                egui::Grid::new("segments")
                    .striped(true)
                    .num_columns(5)
                    .spacing([18.0, 3.0])
                    .show(ui, |ui| {
                        for h in ["#", "story", "start", "duration", "log-likelihood"] {
                            ui.label(RichText::new(h).strong());
                        }
                        ui.end_row();
                        for (n, &i) in rows.iter().enumerate() {
                            let s = &r.segments[i];
                            let sel = self.selected == Some(i);
                            if ui
                                .selectable_label(sel, format!("{}", n + 1))
                                .on_hover_text("play this segment")
                                .clicked()
                            {
                                clicked = Some(i);
                            }
                            // Every cell of the row plays the segment, not only its number.
                            for cell in [
                                s.story.clone(),
                                clock(s.start as f64 / r.rate_hz),
                                format!("{:.2} s", s.duration_s(r.rate_hz)),
                                format!("{:.1}", s.log_likelihood),
                            ] {
                                let text = RichText::new(cell).monospace();
                                let text = if sel { text.strong() } else { text };
                                if ui
                                    .add(egui::Label::new(text).sense(egui::Sense::click()))
                                    .on_hover_cursor(egui::CursorIcon::PointingHand)
                                    .clicked()
                                {
                                    clicked = Some(i);
                                }
                            }
                            ui.end_row();
                        }
                    });
            });
        if let Some(i) = clicked {
            self.select(cx, i);
        }
        ui.separator();
        let Some(sel) = self.selected.and_then(|i| r.segments.get(i).cloned()) else {
            ui.weak("Select a segment to play its frames, speech and angles.");
            return;
        };
        let Some(story) = cx.state.session.story(&sel.story) else {
            return;
        };
        let (t0, t1) = (sel.start as f64 / r.rate_hz, sel.end as f64 / r.rate_hz);
        ui.horizontal(|ui| {
            ui.label(RichText::new(format!("{name} in {} at {}", sel.story, clock(t0))).strong());
            ui.weak(format!(
                "{:.2} s, log-likelihood {:.1}",
                t1 - t0,
                sel.log_likelihood
            ));
        });
        cx.player.transport_ui(ui);
        let t = cx.player.position_s();
        let video = story.video.clone();
        let angles = story.angles.clone();
        let h = (ui.available_height() - 8.0).max(140.0);
        ui.horizontal(|ui| {
            let w = ui.available_width();
            let side = (h * 4.0 / 3.0).min(w * 0.32);
            // The video frame (left camera) when there is video, else the head.
            let (rect, _) = ui.allocate_exact_size(egui::vec2(side, h), egui::Sense::hover());
            ui.painter().rect_filled(rect, 4.0, egui::Color32::BLACK);
            let mut drawn = false;
            if let Some(v) = &video {
                if self.frames.as_ref().map(|(p, _)| p.as_str()) != Some(&sel.story) {
                    self.frames = Some((
                        sel.story.clone(),
                        FrameTexture::new(FrameReader::open(&v.left, v.rate_hz, cx.waker.clone())),
                    ));
                }
                if let Some((_, ft)) = &mut self.frames {
                    let k = (t * v.rate_hz).floor().max(0.0) as usize;
                    if let Some((tex, _)) = ft.update(ui.ctx(), k) {
                        let s = tex.size_vec2();
                        let scale = (rect.width() / s.x).min(rect.height() / s.y);
                        let r = egui::Rect::from_center_size(rect.center(), s * scale);
                        ui.painter().image(
                            tex.id(),
                            r,
                            egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0)),
                            egui::Color32::WHITE,
                        );
                        drawn = true;
                    }
                }
            }
            let (hrect, _) = ui.allocate_exact_size(egui::vec2(side, h), egui::Sense::hover());
            ui.painter()
                .rect_filled(hrect, 4.0, egui::Color32::from_rgb(0x20, 0x24, 0x2b));
            if let (Some(heads), Some(a)) = (cx.heads, &angles) {
                let k = ((t * a.angles.rate_hz).floor().max(0.0) as usize)
                    .min(a.angles.len().saturating_sub(1));
                let view = crate::render::HeadView::new(heads.a.clone())
                    .with_angles(a.angles.deg.get(k).copied().unwrap_or_default());
                crate::render::egui_view::paint(
                    ui.painter(),
                    egui::Id::unique("segment head"),
                    hrect,
                    view,
                );
            }
            if !drawn {
                ui.painter().text(
                    rect.center(),
                    egui::Align2::CENTER_CENTER,
                    if video.is_some() {
                        "decoding…"
                    } else {
                        "no video"
                    },
                    egui::FontId::proportional(12.0),
                    egui::Color32::from_gray(160),
                );
            }
            // The segment's angles with a margin around it.
            if let Some(a) = &angles {
                let pad = 0.5;
                Plot::new(("segment angles", sel.story.as_str(), sel.start))
                    .height(h)
                    .include_x(t0 - pad)
                    .include_x(t1 + pad)
                    .y_axis_label("degrees")
                    .allow_scroll(false)
                    .legend(egui_plot::Legend::default().position(egui_plot::Corner::RightTop))
                    .show(ui, |pu| {
                        plots::spans(pu, "", std::iter::once((t0, t1)), theme::SELECTION);
                        // Only the neighbourhood of the segment.
                        let rate = a.angles.rate_hz;
                        let k0 = ((t0 - pad) * rate).max(0.0) as usize;
                        let k1 = (((t1 + pad) * rate) as usize).min(a.angles.len());
                        for axis in 0..3 {
                            let pts: Vec<[f64; 2]> = (k0..k1)
                                .map(|k| [k as f64 / rate, a.angles.deg[k][axis]])
                                .collect();
                            pu.line(
                                egui_plot::Line::new(
                                    theme::ANGLE_NAMES[axis],
                                    egui_plot::PlotPoints::new(pts),
                                )
                                .color(theme::ANGLE_COLORS[axis])
                                .width(1.6),
                            );
                        }
                        pu.vline(VLine::new("", t).color(theme::PLAYHEAD).width(1.5));
                    });
            }
        });
    }
}
