//! Patterns panel (Stage I, §3.1): for the gesture stream (Λg) and the prosody stream (Λp), the fitness
//! measures α and β against the number of patterns M (Figs. 6 and 8) with the suggested M marked (and
//! the other rule's, where it differs); clicking a point chooses that M and retrains. Below, the label
//! timeline of a story (ℓ^g, ℓ^p and, after Stage II, the joint labels) under the one transport, and the
//! per-pattern mean ± std trajectories (Figs. 7, 9).

use egui::RichText;
use egui_plot::{FilledArea, Line, LineStyle, MarkerShape, Plot, PlotPoints, Points, VLine};

use super::super::analysis::{StreamResult, Sweep};
use super::super::engine::STAGE1;
use super::super::plots;
use super::super::theme;
use super::super::workbench::{Action, AppCtx};
use super::super::workspace::Stream;
use super::{empty, header, load_story_clip, no_corpus, story_picker};

#[derive(Default)]
pub struct PatternsPanel {
    /// Which stream's trajectories are shown.
    pub trajectories_of: Option<Stream>,
    /// The last frame's transforms of the gesture and prosody sweep plots (where each M is on screen).
    pub sweep_transforms: [Option<egui_plot::PlotTransform>; 2],
    pub settings: super::settings::Draft<crate::app::workspace::Stage1Params>,
}

/// The M under a click on a sweep plot (the nearest swept M), if any.
pub fn clicked_m(r: &egui_plot::PlotResponse<()>, sweep: &Sweep) -> Option<usize> {
    if !r.response.clicked() {
        return None;
    }
    let pos = r.response.interact_pointer_pos()?;
    let x = r.transform.value_from_position(pos).x;
    sweep
        .rows
        .iter()
        .min_by(|a, b| (a.m as f64 - x).abs().total_cmp(&(b.m as f64 - x).abs()))
        .map(|row| row.m)
}

/// α, β (and ε_n when present) against M, the suggestion dashed, the other Stage I rule's M dotted,
/// the chosen M ringed.
/// Returns the M clicked, if any, and the plot's transform (where each M is on screen).
pub fn sweep_plot(
    ui: &mut egui::Ui,
    id: &str,
    sweep: &Sweep,
    height: f32,
) -> (Option<usize>, egui_plot::PlotTransform) {
    let rows = &sweep.rows;
    let series = |f: &dyn Fn(&super::super::analysis::SweepRow) -> Option<f64>| -> Vec<[f64; 2]> {
        rows.iter()
            .filter_map(|r| f(r).map(|v| [r.m as f64, v]))
            .collect()
    };
    let alpha = series(&|r| Some(r.alpha_norm));
    let beta = series(&|r| Some(r.beta_norm));
    let eps = series(&|r| r.eps_n_norm);
    let raw = rows.clone();
    let chosen = sweep.chosen_m;
    // Room on the right for the legend, so it covers no point (α is 1 at the largest M).
    let (lo, hi) = (
        rows.iter().map(|r| r.m).min().unwrap_or(1) as f64,
        rows.iter().map(|r| r.m).max().unwrap_or(1) as f64,
    );
    const LEGEND_W: f32 = 150.0;
    let pad = f64::from(LEGEND_W) * (hi - lo).max(1.0)
        / f64::from((ui.available_width() - LEGEND_W - 60.0).max(120.0));
    let r = Plot::new(id)
        .height(height)
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
        .allow_boxed_zoom(false)
        .show_grid([true, true])
        .x_axis_label("M (patterns)")
        .y_axis_label("normalised")
        .include_y(0.0)
        .include_y(1.0)
        .include_x(lo - 0.3)
        .include_x(hi + 0.3 + pad)
        .label_formatter(move |hover| {
            let egui_plot::HoverPosition::NearDataPoint { position, .. } = hover else {
                return None;
            };
            let m = position.x.round();
            raw.iter().find(|r| r.m as f64 == m).map(|r| {
                format!(
                    "M = {}\nα = {:.3}\nβ = {:.3}{}",
                    r.m,
                    r.alpha,
                    r.beta,
                    r.eps_n
                        .map(|e| format!("\nε_n = {e:.4}"))
                        .unwrap_or_default()
                )
            })
        })
        .legend(egui_plot::Legend::default().position(egui_plot::Corner::RightTop))
        .show(ui, |pu| {
            if let Some(s) = sweep.suggested_m {
                pu.vline(
                    VLine::new("suggested M", s as f64)
                        .style(LineStyle::dashed_loose())
                        .color(egui::Color32::from_gray(150)),
                );
            }
            if let Some((rule, m)) = sweep.other_rule {
                pu.vline(
                    VLine::new(format!("{} M", rule.label()), m as f64)
                        .style(LineStyle::dotted_dense())
                        .color(egui::Color32::from_gray(110)),
                );
            }
            for (name, pts, color) in [
                ("α", &alpha, theme::ACCENT),
                ("β", &beta, theme::INTENSITY),
                ("ε_n", &eps, theme::PITCH),
            ] {
                if pts.is_empty() {
                    continue;
                }
                pu.line(
                    Line::new(name, PlotPoints::new(pts.clone()))
                        .color(color)
                        .width(1.8),
                );
                pu.points(
                    Points::new(name, PlotPoints::new(pts.clone()))
                        .color(color)
                        .radius(3.5)
                        .filled(true),
                );
                if let Some(p) = pts.iter().find(|p| p[0] as usize == chosen) {
                    pu.points(
                        Points::new("", PlotPoints::new(vec![*p]))
                            .shape(MarkerShape::Circle)
                            .radius(8.0)
                            .filled(false)
                            .color(egui::Color32::WHITE),
                    );
                }
            }
        });
    (clicked_m(&r, sweep), r.transform)
}

impl PatternsPanel {
    pub fn ui(&mut self, ui: &mut egui::Ui, cx: &mut AppCtx<'_>) {
        header(
            ui,
            "Patterns (Stage I)",
            "§3.1 — α and β against M (Figs. 6, 8); click a point to choose M; label timeline; Figs. 7, 9",
        );
        if no_corpus(ui, cx) {
            return;
        }
        super::settings::stage1(ui, &mut self.settings, &mut cx.state.ws.file.params.stage1);
        let analysis = &cx.state.analysis;
        if let Some(note) = analysis.model_note.as_deref() {
            ui.label(RichText::new(note).color(ui.visuals().warn_fg_color));
        }
        for w in analysis.engine.warnings() {
            ui.label(RichText::new(format!("⚠ {w}")).color(ui.visuals().warn_fg_color));
        }
        if analysis.gesture.is_none() && analysis.prosody.is_none() {
            let busy = cx.jobs.is_busy(STAGE1);
            if busy {
                ui.horizontal(|ui| {
                    ui.spinner();
                    ui.label("Stage I is running (see the status bar)…");
                });
            } else {
                let failed = super::last_error(cx.jobs, "Stage I");
                empty(
                    ui,
                    "Stage I has not run",
                    failed
                        .as_deref()
                        .or(analysis.unavailable.as_deref())
                        .unwrap_or(
                            "It runs by itself once every story has angles and a prosody stream.",
                        ),
                );
                if ui.button("▶ Run analysis").clicked() {
                    cx.state.actions.push(Action::RunAnalysis);
                }
            }
            return;
        }
        // The two sweeps side by side.
        let sweep_h = (ui.available_height() * 0.28).clamp(140.0, 260.0);
        let mut chosen: [Option<usize>; 2] = [None, None];
        ui.columns(2, |cols| {
            for (i, (stream, title)) in [
                (Stream::Gesture, "Gesture patterns Λg (Fig. 6)"),
                (Stream::Prosody, "Prosody patterns Λp (Fig. 8)"),
            ]
            .into_iter()
            .enumerate()
            {
                let ui = &mut cols[i];
                match cx.state.analysis.stream(stream) {
                    Some(r) => {
                        ui.horizontal(|ui| {
                            ui.label(RichText::new(title).strong());
                            ui.label(
                                RichText::new(format!(
                                    "M = {}{}",
                                    r.sweep.chosen_m,
                                    r.sweep
                                        .suggested_m
                                        .map(|s| format!(" (suggested {s})"))
                                        .unwrap_or_default()
                                ))
                                .weak(),
                            )
                            .on_hover_text(&r.sweep.suggestion_rule);
                            if let Some((rule, m)) = r.sweep.other_rule {
                                ui.weak(format!("{}: {m}", rule.label())).on_hover_text(
                                    "What the other rule suggests (the dotted line). Click its M \
                                     on the plot to choose it, or switch the rule in the settings.",
                                );
                            }
                            if cx.jobs.is_busy(STAGE1) {
                                ui.spinner();
                                ui.weak("retraining…");
                            }
                        });
                        let (m, transform) =
                            sweep_plot(ui, &format!("sweep {}", stream.title()), &r.sweep, sweep_h);
                        chosen[i] = m;
                        self.sweep_transforms[i] = Some(transform);
                    }
                    None => {
                        ui.label(RichText::new(title).strong());
                        ui.weak("not trained");
                    }
                }
            }
        });
        let s1 = &mut cx.state.ws.file.params.stage1;
        if let Some(m) = chosen[0] {
            s1.gesture_m = Some(m);
        }
        if let Some(m) = chosen[1] {
            s1.prosody_m = Some(m);
        }
        ui.add_space(6.0);
        // The label timeline of one story.
        let mut idx = 0;
        ui.horizontal(|ui| {
            ui.label(RichText::new("Label timeline").strong());
            ui.separator();
            idx = story_picker(ui, cx).unwrap_or(0);
        });
        load_story_clip(cx, idx, "story");
        cx.player.transport_ui(ui);
        let story = cx.state.session.stories[idx].id.clone();
        let duration = cx.state.session.stories[idx].duration_s();
        let t_play = cx.player.position_s();
        let a = &cx.state.analysis;
        let labels = &cx.state.ws.file.labels;
        let mut seek = None;
        for (stream, lab) in [
            (
                Stream::Gesture,
                a.gesture
                    .as_ref()
                    .map(|r| (r.labels.get(&story), r.rate_hz)),
            ),
            (
                Stream::Prosody,
                a.prosody
                    .as_ref()
                    .map(|r| (r.labels.get(&story), r.rate_hz)),
            ),
            (
                Stream::Joint,
                a.joint
                    .as_ref()
                    .map(|r| (r.labels.get(&story), crate::time::GESTURE_RATE_HZ)),
            ),
        ] {
            let Some((Some(l), rate)) = lab else { continue };
            ui.horizontal(|ui| {
                ui.add_sized(
                    [70.0, 22.0],
                    egui::Label::new(RichText::new(format!("ℓ {}", stream.title())).weak()),
                );
                let (rect, resp) = ui.allocate_exact_size(
                    egui::vec2(ui.available_width(), 22.0),
                    egui::Sense::click(),
                );
                let runs: Vec<(f64, f64, Option<usize>)> = plots::label_runs(l)
                    .into_iter()
                    .map(|(s, e, v)| (s as f64 / rate, e as f64 / rate, v))
                    .collect();
                plots::label_strip(ui.painter(), rect, &runs, 0.0, duration, |k| {
                    labels.name(stream, k)
                });
                let x = rect.left() + (t_play / duration.max(1e-9)) as f32 * rect.width();
                ui.painter()
                    .vline(x, rect.y_range(), egui::Stroke::new(1.5, theme::PLAYHEAD));
                if resp.clicked()
                    && let Some(p) = resp.interact_pointer_pos()
                {
                    seek = Some(((p.x - rect.left()) / rect.width()) as f64 * duration);
                }
                if let Some(p) = resp.hover_pos() {
                    let t = ((p.x - rect.left()) / rect.width()) as f64 * duration;
                    let k = ((t * rate) as usize).min(l.len().saturating_sub(1));
                    if let Some(Some(v)) = l.get(k) {
                        resp.on_hover_text(format!(
                            "{} at {}",
                            labels.name(stream, *v),
                            super::super::playback::clock(t)
                        ));
                    }
                }
            });
        }
        if let Some(t) = seek {
            cx.player.seek(t);
        }
        ui.add_space(6.0);
        // Trajectories.
        let which = self.trajectories_of.unwrap_or(Stream::Gesture);
        ui.horizontal(|ui| {
            ui.label(RichText::new("Pattern trajectories, mean ± std").strong());
            ui.separator();
            let mut w = which;
            ui.selectable_value(&mut w, Stream::Gesture, "gesture (Fig. 7)");
            ui.selectable_value(&mut w, Stream::Prosody, "prosody (Fig. 9)");
            self.trajectories_of = Some(w);
        });
        if let Some(r) = cx.state.analysis.stream(which) {
            trajectories(ui, r, &cx.state.ws.file.labels);
        }
    }
}

/// Small multiples: one card per pattern, each channel's mean with a ± std band over the segments of
/// that pattern, against the time through the segment (start → end, normalised). Gesture: θ, φ, ψ in
/// one plot (degrees); prosody: F0 (Hz) and intensity (dB relative to the speaker's mean) in two
/// plots, since they share no unit.
fn trajectories(ui: &mut egui::Ui, r: &StreamResult, names: &super::super::workspace::LabelNames) {
    let n = r.trajectories.len().max(1);
    let cols = n.min(6);
    let gesture = r.stream == Stream::Gesture;
    let (colors, groups, units): (Vec<egui::Color32>, Vec<Vec<usize>>, Vec<&str>) = if gesture {
        (theme::ANGLE_COLORS.to_vec(), vec![vec![0, 1, 2]], vec!["°"])
    } else {
        (
            vec![theme::PITCH, theme::INTENSITY],
            vec![vec![0], vec![1]],
            vec!["Hz", "dB re mean"],
        )
    };
    // The key: what each colour is, in what unit, and what the x axis is.
    ui.horizontal_wrapped(|ui| {
        for (c, name) in r.channels.iter().enumerate() {
            let (sw, _) = ui.allocate_exact_size(egui::vec2(14.0, 4.0), egui::Sense::hover());
            ui.painter()
                .rect_filled(sw, 1.0, colors[c % colors.len()]);
            let unit = units[groups.iter().position(|g| g.contains(&c)).unwrap_or(0)];
            ui.label(format!("{name} ({unit})"));
        }
        ui.weak(
            "mean ± std over the pattern's segments; x: time through the segment, from its start to its \
             end (normalised, so segments of any length line up)",
        );
    });
    // Each plot up to 220 px high, the two of a prosody card sharing what is left below.
    let h = (ui.available_height() - 40.0).clamp(90.0, 220.0 * groups.len() as f32);
    let plot_h = (h / groups.len() as f32).max(60.0);
    egui::ScrollArea::horizontal().show(ui, |ui| {
        ui.horizontal(|ui| {
            let w = ((ui.available_width() - 8.0 * cols as f32) / cols as f32).max(150.0);
            for t in &r.trajectories {
                ui.vertical(|ui| {
                    ui.set_width(w);
                    ui.horizontal(|ui| {
                        let (sw, _) =
                            ui.allocate_exact_size(egui::vec2(10.0, 10.0), egui::Sense::hover());
                        ui.painter()
                            .rect_filled(sw, 2.0, theme::label_color(t.label));
                        ui.label(RichText::new(names.name(r.stream, t.label)).strong());
                        ui.weak(format!("{}× · {:.2} s", t.count, t.mean_duration_s))
                            .on_hover_text(
                                "segments in the training stories · their mean duration (the \
                                 Segments panel lists the test stories' too)",
                            );
                    });
                    for (g, group) in groups.iter().enumerate() {
                        // The bottom plot of a card names the x axis: the segment's start, middle
                        // and end (its share of the way through, as the key says).
                        let bottom = g + 1 == groups.len();
                        Plot::new(("trajectory", r.stream.title(), t.label, g))
                            .width(w)
                            .height(plot_h)
                            .allow_drag(false)
                            .allow_zoom(false)
                            .allow_scroll(false)
                            .show_axes([bottom, true])
                            .include_x(0.0)
                            .include_x(1.0)
                            .x_grid_spacer(|_| {
                                [0.0, 0.5, 1.0]
                                    .map(|value| egui_plot::GridMark {
                                        value,
                                        step_size: 0.5,
                                    })
                                    .to_vec()
                            })
                            .x_axis_formatter(|mark, _| match (2.0 * mark.value).round() as i64 {
                                0 => "start".to_owned(),
                                1 => "middle".to_owned(),
                                2 => "end".to_owned(),
                                _ => String::new(),
                            })
                            .y_axis_min_width(36.0)
                            .y_axis_label(units[g])
                            .show(ui, |pu| {
                                for &c in group {
                                    let (Some(mean), Some(std)) = (t.mean.get(c), t.std.get(c))
                                    else {
                                        continue;
                                    };
                                    let len = mean.len().max(2) - 1;
                                    // Points with a value (F0 is undefined where no segment was voiced).
                                    let keep: Vec<usize> = (0..mean.len().min(std.len()))
                                        .filter(|&k| mean[k].is_finite() && std[k].is_finite())
                                        .collect();
                                    let xs: Vec<f64> =
                                        keep.iter().map(|&k| k as f64 / len as f64).collect();
                                    let lo: Vec<f64> =
                                        keep.iter().map(|&k| mean[k] - std[k]).collect();
                                    let hi: Vec<f64> =
                                        keep.iter().map(|&k| mean[k] + std[k]).collect();
                                    let mean: Vec<f64> = keep.iter().map(|&k| mean[k]).collect();
                                    let color = colors[c % colors.len()];
                                    let name = r.channels.get(c).cloned().unwrap_or_default();
                                    pu.add(
                                        FilledArea::new(name.clone(), &xs, &lo, &hi)
                                            .fill_color(color.gamma_multiply(0.25)),
                                    );
                                    let pts: Vec<[f64; 2]> =
                                        xs.iter().zip(&mean).map(|(x, y)| [*x, *y]).collect();
                                    pu.line(
                                        Line::new(name, PlotPoints::new(pts))
                                            .color(color)
                                            .width(1.6),
                                    );
                                }
                            });
                    }
                });
            }
        });
    });
}
