//! Tracking panel (§2.1): the left and right video frames of a story, the Euler angles θ (nod), φ (turn),
//! ψ (tilt) against time with lost frames marked, a frame scrubber, and play at the video rate (the one
//! transport, with the speech). Frames are decoded by ffmpeg ([`crate::app::frames`]).

use egui::RichText;

use super::super::frames::{FrameReader, FrameTexture};
use super::super::plots;
use super::super::theme;
use super::super::workbench::{Action, AppCtx};
use super::prosody::clicked_time;
use super::{Pick, empty, header, load_story_clip, no_corpus, story_picker};

#[derive(Default)]
pub struct TrackingPanel {
    /// The story whose videos are open, and the readers.
    open: Option<String>,
    left: Option<FrameTexture>,
    right: Option<FrameTexture>,
    /// The tracker settings being edited.
    pub settings: super::settings::Draft<crate::gesture::tracker_settings::TrackerSettings>,
}

impl TrackingPanel {
    /// A cascade file chosen with "Browse…": into the draft, relative to the workspace when it can be.
    pub fn picked(&mut self, cx: &mut AppCtx<'_>, path: std::path::PathBuf) {
        let stored = cx.state.ws.store_path(&path);
        self.settings
            .edit(&cx.state.ws.file.params.tracking)
            .cascade = Some(stored.into());
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, cx: &mut AppCtx<'_>) {
        header(
            ui,
            "Tracking",
            "§2.1 — video frames (a stereo pair or one camera), tracked head, Euler angles \
             R = Rx(θ)·Ry(φ)·Rz(ψ)",
        );
        if no_corpus(ui, cx) {
            return;
        }
        let mut idx = 0;
        ui.horizontal(|ui| {
            idx = story_picker(ui, cx).unwrap_or(0);
        });
        load_story_clip(cx, idx, "story");
        let story = &cx.state.session.stories[idx];

        // Open the story's videos once.
        if self.open.as_deref() != Some(story.id.as_str()) {
            self.open = Some(story.id.clone());
            self.left = None;
            self.right = None;
            if let Some(v) = &story.video {
                let wake = cx.waker.clone();
                self.left = Some(FrameTexture::new(FrameReader::open(
                    &v.left,
                    v.rate_hz,
                    wake.clone(),
                )));
                self.right = v
                    .right
                    .as_ref()
                    .map(|r| FrameTexture::new(FrameReader::open(r, v.rate_hz, wake)));
            }
        }
        let rate = story
            .video
            .as_ref()
            .map(|v| v.rate_hz)
            .or(story.angles.as_ref().map(|a| a.angles.rate_hz))
            .unwrap_or(crate::time::GESTURE_RATE_HZ);
        let t = cx.player.position_s();
        let frame = (t * rate).floor().max(0.0) as usize;
        let n_frames = story
            .angles
            .as_ref()
            .map(|a| a.angles.len())
            .unwrap_or_else(|| (story.duration_s() * rate).round() as usize);

        // Whether the story's angles were tracked (the Track button then reads "Track again").
        let tracked_before = story
            .angles
            .as_ref()
            .is_some_and(|a| a.source.starts_with("tracked"));

        // Transport with a frame counter.
        ui.horizontal(|ui| {
            ui.add_space(0.0);
        });
        cx.player.transport_ui(ui);
        ui.horizontal(|ui| {
            ui.monospace(format!("frame {frame} / {}", n_frames.saturating_sub(1)));
            if ui.small_button("◀ frame").clicked() {
                cx.player.seek(((frame as f64 - 1.0).max(0.0) + 0.5) / rate);
            }
            if ui.small_button("frame ▶").clicked() {
                cx.player.seek((frame as f64 + 1.5) / rate);
            }
            ui.separator();
            if story.video.is_some() {
                let busy = cx.jobs.is_busy("tracking");
                let label = if tracked_before {
                    "▶ Track again"
                } else {
                    "▶ Track this story"
                };
                if ui
                    .add_enabled(!busy, egui::Button::new(label))
                    .on_hover_text(
                        "Runs the §2.1 tracker on this story's video into the corpus's \
                         tracked/<story>.csv (as `headgesture track --corpus`), then reloads",
                    )
                    .clicked()
                {
                    cx.state.actions.push(Action::Track(story.id.clone()));
                }
                if busy {
                    ui.spinner();
                }
                if self.settings.pending(&cx.state.ws.file.params.tracking) {
                    ui.colored_label(
                        ui.visuals().warn_fg_color,
                        "the tracker settings below are edited but not applied: tracking uses \
                         the applied ones",
                    );
                }
            }
            match (&story.angles, &story.angles_note) {
                (Some(a), _) => {
                    ui.label(RichText::new(format!("angles: {}", a.source)).weak());
                    let lost = a.lost.iter().filter(|&&l| l).count();
                    if lost > 0 {
                        ui.colored_label(theme::BAD, format!("{lost} lost frames"));
                    }
                }
                (None, Some(n)) => {
                    ui.colored_label(ui.visuals().warn_fg_color, n);
                }
                _ => {}
            }
        });
        if cx.state.session.stories[idx].video.is_some()
            && super::settings::tracking(
                ui,
                &mut self.settings,
                &mut cx.state.ws.file.params.tracking,
            )
        {
            super::pick_file(cx.jobs, Pick::Cascade, &[("Haar cascade", &["xml"])]);
        }
        ui.add_space(4.0);

        let story = &cx.state.session.stories[idx];
        let overlay = story
            .angles
            .as_ref()
            .and_then(|a| a.overlay.get(frame))
            .and_then(|o| o.clone());
        let has_overlay = story.angles.as_ref().is_some_and(|a| !a.overlay.is_empty());
        let avail = ui.available_size();
        let video_h = (avail.y * 0.55).max(160.0);
        if let Some(video) = &story.video {
            let ctx = ui.ctx().clone();
            // A single video has one view: no empty "right camera" beside it.
            let stereo = video.right.is_some();
            ui.horizontal(|ui| {
                let w = if stereo {
                    (ui.available_width() - 12.0) / 2.0
                } else {
                    ui.available_width()
                };
                let views = [
                    (
                        if stereo {
                            "left camera"
                        } else {
                            "the camera (a single video)"
                        },
                        &mut self.left,
                    ),
                    ("right camera", &mut self.right),
                ];
                for (k, (name, tex)) in views
                    .into_iter()
                    .take(if stereo { 2 } else { 1 })
                    .enumerate()
                {
                    ui.vertical(|ui| {
                        ui.label(RichText::new(name).weak());
                        let size = egui::vec2(w, video_h - 24.0);
                        let (rect, _) = ui.allocate_exact_size(size, egui::Sense::hover());
                        ui.painter().rect_filled(rect, 4.0, egui::Color32::BLACK);
                        match tex {
                            Some(ft) => {
                                let err = ft.reader.error();
                                match ft.update(&ctx, frame) {
                                    Some((t, shown)) => {
                                        let img_size = t.size_vec2();
                                        let scale = (rect.width() / img_size.x)
                                            .min(rect.height() / img_size.y);
                                        let r = egui::Rect::from_center_size(
                                            rect.center(),
                                            img_size * scale,
                                        );
                                        ui.painter().image(
                                            t.id(),
                                            r,
                                            egui::Rect::from_min_max(
                                                egui::pos2(0.0, 0.0),
                                                egui::pos2(1.0, 1.0),
                                            ),
                                            egui::Color32::WHITE,
                                        );
                                        // The tracker's overlay is of the first (left) view.
                                        if k == 0
                                            && let Some(o) = &overlay
                                        {
                                            draw_overlay(ui.painter(), r, scale, o);
                                        }
                                        if shown != frame {
                                            ui.painter().text(
                                                r.right_top() + egui::vec2(-6.0, 6.0),
                                                egui::Align2::RIGHT_TOP,
                                                "decoding…",
                                                egui::FontId::proportional(11.0),
                                                egui::Color32::from_gray(200),
                                            );
                                        }
                                    }
                                    None => {
                                        let msg = err.unwrap_or_else(|| "decoding…".into());
                                        ui.painter().text(
                                            rect.center(),
                                            egui::Align2::CENTER_CENTER,
                                            msg,
                                            egui::FontId::proportional(12.0),
                                            egui::Color32::from_gray(180),
                                        );
                                    }
                                }
                            }
                            None => {
                                ui.painter().text(
                                    rect.center(),
                                    egui::Align2::CENTER_CENTER,
                                    "no video for this view",
                                    egui::FontId::proportional(12.0),
                                    egui::Color32::from_gray(150),
                                );
                            }
                        }
                    });
                }
            });
            let view = if stereo { "the left view" } else { "the view" };
            if has_overlay {
                ui.weak(format!(
                    "On {view}: the fitted face ellipse E_k and the points the tracker kept (green). \
                     The angles are the head's rotation from its pose in the tracker's reference \
                     frame (normally the first good frame; a new one after a long loss), which \
                     counts as 0°: stories tracked one by one may differ by a constant offset."
                ));
            } else {
                let button = if tracked_before {
                    "▶ Track again"
                } else {
                    "▶ Track this story"
                };
                ui.weak(format!(
                    "Tracked points and the fitted face ellipse are drawn on {view} by a tracking \
                     run of this workbench or of the CLI ({button}, above; or `headgesture track \
                     --corpus …`)."
                ));
            }
        } else {
            empty(
                ui,
                "No video",
                "This story's head motion is an angles file: there are no frames to show.",
            );
        }
        ui.add_space(6.0);
        let story = &cx.state.session.stories[idx];
        match &story.angles {
            Some(a) => {
                let duration = a.angles.duration_s();
                let h = (ui.available_height() - 8.0).max(120.0);
                let r = plots::time_plot(
                    ("tracking angles", &story.id),
                    egui::Id::unique(("tracking", &story.id)),
                    h,
                )
                .default_x_bounds(0.0, duration)
                .y_axis_label("degrees")
                .legend(egui_plot::Legend::default().position(egui_plot::Corner::RightTop))
                .show(ui, |pu| {
                    plots::angle_lines(
                        pu,
                        &a.angles.deg,
                        a.angles.rate_hz,
                        &a.lost,
                        "",
                        egui_plot::LineStyle::Solid,
                    );
                    plots::cursor(pu, t);
                });
                if let Some(t) = clicked_time(&r) {
                    cx.player.seek(t);
                }
            }
            None => empty(
                ui,
                "No angles yet",
                "Run the tracker on this story's video to get its Euler angles.",
            ),
        }
    }
}

/// The tracker's ellipse and points of one frame over the left image drawn at `r` (image pixels × `scale`).
fn draw_overlay(
    painter: &egui::Painter,
    r: egui::Rect,
    scale: f32,
    o: &crate::app::session::TrackOverlay,
) {
    let at = |x: f32, y: f32| r.min + egui::vec2(x, y) * scale;
    if let Some([cx, cy, a, b, angle]) = o.ellipse {
        let (s, c) = angle.to_radians().sin_cos();
        let pts: Vec<egui::Pos2> = (0..48)
            .map(|i| {
                let t = i as f32 / 48.0 * std::f32::consts::TAU;
                let (x, y) = (a * t.cos(), b * t.sin());
                at(cx + x * c - y * s, cy + x * s + y * c)
            })
            .collect();
        painter.add(egui::Shape::closed_line(
            pts,
            egui::Stroke::new(1.5, theme::ACCENT),
        ));
    }
    for p in &o.points {
        painter.circle_filled(
            at(p[0], p[1]),
            2.0,
            egui::Color32::from_rgb(0x5c, 0xd6, 0x7a),
        );
    }
}
