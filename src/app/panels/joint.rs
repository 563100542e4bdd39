//! Joint model panel (Stage II, §3.2): α, β and ε_n of Γgp against M (Fig. 10) — click a point to choose
//! M and retrain — and the emission matrices of Γgp split into the gesture and prosody streams (Fig. 11):
//! states on x (branch by branch), labels on y, the probability under the pointer shown on hover.

use egui::RichText;
use egui_plot::{Heatmap, Plot, PlotPoint};

use super::super::theme;
use super::super::workbench::{Action, AppCtx};
use super::super::workspace::{LabelNames, Stream};
use super::patterns::sweep_plot;
use super::{empty, header, no_corpus};

#[derive(Default)]
pub struct JointPanel {
    pub settings: super::settings::Draft<crate::app::workspace::Stage2Params>,
}

impl JointPanel {
    pub fn ui(&mut self, ui: &mut egui::Ui, cx: &mut AppCtx<'_>) {
        header(
            ui,
            "Joint model (Stage II)",
            "§3.2 — Γgp on the joint label stream: α, β, ε_n against M (Fig. 10), emissions (Fig. 11)",
        );
        if no_corpus(ui, cx) {
            return;
        }
        super::settings::stage2(ui, &mut self.settings, &mut cx.state.ws.file.params.stage2);
        let Some(j) = cx.state.analysis.joint.clone() else {
            if cx.jobs.is_busy("stage2") {
                ui.horizontal(|ui| {
                    ui.spinner();
                    ui.label("Stage II is running (see the status bar)…");
                });
            } else {
                let failed = super::last_error(cx.jobs, "Stage II");
                empty(
                    ui,
                    "Stage II has not run",
                    failed.as_deref().or(cx.state.analysis.unavailable.as_deref()).unwrap_or(
                        "It runs by itself once Stage I has labelled both streams (Patterns panel).",
                    ),
                );
                if ui.button("▶ Run analysis").clicked() {
                    cx.state.actions.push(Action::RunAnalysis);
                }
            }
            return;
        };
        ui.horizontal(|ui| {
            ui.label(RichText::new("Γgp fitness against M (Fig. 10)").strong());
            ui.weak(format!(
                "M = {}{}, {} states per branch",
                j.sweep.chosen_m,
                j.sweep
                    .suggested_m
                    .map(|s| format!(" (suggested {s})"))
                    .unwrap_or_default(),
                j.states_per_branch
            ));
            if cx.jobs.is_busy("stage2") {
                ui.spinner();
                ui.weak("retraining…");
            }
            ui.separator();
            if ui
                .add_enabled(!cx.jobs.is_busy("export"), egui::Button::new("💾 Save model and TextGrids"))
                .on_hover_text(
                    "models/analysis.json (models/<name>.analysis.json for a workspace <name>.json; for \
                     `headgesture synthesize --model`) and exports/<story>.TextGrid next to the workspace, \
                     with the pattern names given in the Segments panel",
                )
                .clicked()
            {
                cx.state.actions.push(Action::Export);
            }
        });
        let h = (ui.available_height() * 0.3).clamp(140.0, 260.0);
        if let (Some(m), _) = sweep_plot(ui, "joint sweep", &j.sweep, h) {
            cx.state.ws.file.params.stage2.joint_m = Some(m);
        }
        ui.add_space(6.0);
        let names = cx.state.ws.file.labels.clone();
        let hm_h = ((ui.available_height() - 60.0) / 2.0).max(110.0);
        for (stream, title, matrix) in [
            (
                Stream::Gesture,
                "Gesture emissions P(ℓ^g | s) of Γg",
                &j.gesture_emissions,
            ),
            (
                Stream::Prosody,
                "Prosody emissions P(ℓ^p | s) of Γp",
                &j.prosody_emissions,
            ),
        ] {
            ui.label(RichText::new(title).strong());
            heatmap(ui, stream, matrix, j.states_per_branch, &names, hm_h);
        }
    }
}

/// `matrix[state][label]` as a heatmap: states on x, labels on y; hover shows the value.
fn heatmap(
    ui: &mut egui::Ui,
    stream: Stream,
    matrix: &[Vec<f64>],
    states_per_branch: usize,
    names: &LabelNames,
    height: f32,
) {
    let states = matrix.len();
    let labels = matrix.first().map_or(0, Vec::len);
    if states == 0 || labels == 0 {
        ui.weak("empty");
        return;
    }
    // Heatmap rows go bottom-up in plot coordinates: row r is label r.
    let mut values = Vec::with_capacity(states * labels);
    for l in 0..labels {
        for row in matrix {
            values.push(row[l]);
        }
    }
    let label_names: Vec<String> = (0..labels).map(|l| names.name(stream, l)).collect();
    let ln = label_names.clone();
    // The x axis names the joint patterns (the label timeline's ℓ joint), one mark at the middle of
    // each branch's states; the hover names the state.
    let n = states_per_branch.max(1);
    let branches = states.div_ceil(n);
    let joint_names: Vec<String> = (0..branches)
        .map(|b| names.name(Stream::Joint, b))
        .collect();
    let middle = move |b: usize| (b * n) as f64 + (n as f64 - 1.0) / 2.0;
    let r = Plot::new(("emissions", stream.title()))
        .height(height)
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
        .allow_boxed_zoom(false)
        .show_grid(false)
        .x_axis_label(format!(
            "joint pattern (its {n} states left to right; hover for each)"
        ))
        .x_grid_spacer(move |_| {
            (0..branches)
                .map(|b| egui_plot::GridMark {
                    value: middle(b),
                    step_size: n as f64,
                })
                .collect()
        })
        .y_axis_formatter(move |mark, _| {
            let i = mark.value.round();
            if (mark.value - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < ln.len() {
                ln[i as usize].clone()
            } else {
                String::new()
            }
        })
        .x_axis_formatter(move |mark, _| {
            (0..branches)
                .find(|&b| (mark.value - middle(b)).abs() < 1e-6)
                .map(|b| joint_names[b].clone())
                .unwrap_or_default()
        })
        .y_axis_min_width(60.0)
        .show(ui, |pu| {
            pu.heatmap(
                Heatmap::new(values, states)
                    .range(0.0, 1.0)
                    .at(PlotPoint::new(-0.5, -0.5))
                    .palette(&[
                        egui::Color32::from_rgb(0x10, 0x12, 0x18),
                        egui::Color32::from_rgb(0x1f, 0x3b, 0x6e),
                        theme::ACCENT,
                        egui::Color32::from_rgb(0xf2, 0xd0, 0x6b),
                    ])
                    .name(""),
            );
            // Branch boundaries.
            for b in 1..states / states_per_branch.max(1) {
                pu.vline(
                    egui_plot::VLine::new("", (b * states_per_branch) as f64 - 0.5)
                        .color(egui::Color32::from_gray(90))
                        .width(1.0),
                );
            }
        });
    if let Some(p) = r.response.hover_pos() {
        let v = r.transform.value_from_position(p);
        let (s, l) = (v.x.round(), v.y.round());
        if s >= 0.0 && l >= 0.0 && (s as usize) < states && (l as usize) < labels {
            let (s, l) = (s as usize, l as usize);
            r.response.on_hover_text(format!(
                "{}, state {}: P({} | s) = {:.3}",
                names.name(Stream::Joint, s / n),
                s % n + 1,
                label_names[l],
                matrix[s][l]
            ));
        }
    }
}
