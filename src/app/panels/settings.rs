//! The analysis settings of the Patterns and Joint model panels: states per branch, the swept M range of
//! each stream, restarts, seeds and the stream weights κ of eq. 18. Edits go to a draft; "Apply and
//! retrain" writes them into the workspace in one step (one undo step), and the analysis engine re-runs
//! what they change. Nothing retrains while a value is being dragged.

use egui::{DragValue, RichText};

use super::super::workspace::{Stage1Params, Stage2Params};
use crate::gesture::rigid::RigidSolver;
use crate::gesture::tracker_settings::TrackerSettings;

/// What the user is editing, kept across frames.
#[derive(Default)]
pub struct Draft<T> {
    value: Option<T>,
    /// The workspace's value the draft started from.
    base: Option<T>,
}

fn range_row(ui: &mut egui::Ui, label: &str, min: &mut usize, max: &mut usize) {
    ui.label(label);
    ui.add(
        DragValue::new(min)
            .range(1..=64)
            .clamp_existing_to_range(false)
            .prefix("M from "),
    );
    ui.add(
        DragValue::new(max)
            .range(1..=64)
            .clamp_existing_to_range(false)
            .prefix("to "),
    );
    if *max < *min {
        *max = *min;
    }
    ui.end_row();
}

/// The labels of the buttons under a draft.
struct ButtonLabels {
    apply: &'static str,
    apply_hover: Option<&'static str>,
    reset: &'static str,
    reset_hover: &'static str,
}

/// The analysis drafts' buttons.
const RETRAIN: ButtonLabels = ButtonLabels {
    apply: "Apply and retrain",
    apply_hover: None,
    reset: "Defaults",
    reset_hover: "The settings of headgesture analyze: the paper's N = 10 (Λg), 5 (Λp), 4 (Γgp) and κ = 1, \
                  the M ranges and restarts, and the knee-of-α M rule (not the paper's crossing); the \
                  chosen M's and Stage I's seed are kept",
};

/// The buttons under a draft: "apply" writes the draft into `current`; "reset" resets the draft with
/// `reset`.
fn buttons<T: Clone + PartialEq>(
    ui: &mut egui::Ui,
    labels: &ButtonLabels,
    draft: &mut T,
    current: &mut T,
    reset: impl FnOnce(&mut T),
) {
    let changed = draft != current;
    ui.horizontal(|ui| {
        let apply = ui.add_enabled(changed, egui::Button::new(labels.apply));
        let apply = match labels.apply_hover {
            Some(hover) => apply.on_hover_text(hover),
            None => apply,
        };
        if apply.clicked() {
            *current = draft.clone();
        }
        if ui
            .button(labels.reset)
            .on_hover_text(labels.reset_hover)
            .clicked()
        {
            reset(draft);
        }
        if changed {
            ui.colored_label(
                ui.visuals().warn_fg_color,
                "edited, not applied: what runs now still uses the settings before these edits",
            );
        } else {
            ui.weak("no changes");
        }
    });
}

/// Stage I settings; edits `current` (the workspace's) only on "Apply and retrain".
pub fn stage1(ui: &mut egui::Ui, draft: &mut Draft<Stage1Params>, current: &mut Stage1Params) {
    egui::CollapsingHeader::new(RichText::new("Stage I settings").strong())
        .id_salt("stage1 settings")
        .show(ui, |ui| {
            let d = draft.edit(current);
            let mut p_min = d.prosody_m_min.unwrap_or(d.m_min);
            let mut p_max = d.prosody_m_max.unwrap_or(d.m_max);
            egui::Grid::new("stage1 settings grid")
                .num_columns(3)
                .spacing([10.0, 4.0])
                .show(ui, |ui| {
                    ui.label("States per branch N");
                    ui.add(
                        DragValue::new(&mut d.gesture_states)
                            .range(2..=40)
                            .clamp_existing_to_range(false)
                            .prefix("Λg "),
                    );
                    ui.add(
                        DragValue::new(&mut d.prosody_states)
                            .range(2..=40)
                            .clamp_existing_to_range(false)
                            .prefix("Λp "),
                    );
                    ui.end_row();
                    range_row(ui, "Swept M of Λg", &mut d.m_min, &mut d.m_max);
                    range_row(ui, "Swept M of Λp", &mut p_min, &mut p_max);
                    ui.label("Restarts, seed");
                    ui.add(
                        DragValue::new(&mut d.restarts)
                            .range(1..=32)
                            .clamp_existing_to_range(false),
                    );
                    ui.add(DragValue::new(&mut d.seed).prefix("seed "));
                    ui.end_row();
                    ui.label("Suggested M");
                    use crate::analysis::select::MRule;
                    ui.selectable_value(&mut d.m_rule, MRule::AlphaKnee, MRule::AlphaKnee.label())
                        .on_hover_text(
                            "Where α(M) stops rising: the L-method, two straight lines fitted to α \
                             against M (α alone: β is the curve that EM noise moves)",
                        );
                    ui.selectable_value(&mut d.m_rule, MRule::Crossing, MRule::Crossing.label())
                        .on_hover_text(
                            "§5.2: the first M where the min–max normalised α reaches the normalised β",
                        );
                    ui.end_row();
                });
            let same = p_min == d.m_min && p_max == d.m_max;
            d.prosody_m_min = (!same).then_some(p_min);
            d.prosody_m_max = (!same).then_some(p_max);
            buttons(ui, &RETRAIN, d, current, |d| {
                let keep = (d.gesture_m, d.prosody_m, d.seed);
                *d = Stage1Params::default();
                (d.gesture_m, d.prosody_m, d.seed) = keep;
            });
        });
}

/// Stage II settings, as [`stage1`].
pub fn stage2(ui: &mut egui::Ui, draft: &mut Draft<Stage2Params>, current: &mut Stage2Params) {
    egui::CollapsingHeader::new(RichText::new("Stage II settings").strong())
        .id_salt("stage2 settings")
        .show(ui, |ui| {
            let d = draft.edit(current);
            egui::Grid::new("stage2 settings grid")
                .num_columns(3)
                .spacing([10.0, 4.0])
                .show(ui, |ui| {
                    ui.label("States per branch N");
                    ui.add(
                        DragValue::new(&mut d.states)
                            .range(1..=20)
                            .clamp_existing_to_range(false),
                    );
                    ui.label("");
                    ui.end_row();
                    range_row(ui, "Swept M of Γgp", &mut d.m_min, &mut d.m_max);
                    ui.label("Stream weights (eq. 18)")
                        .on_hover_text("P(ℓ^gp | s) = P(ℓ^g | s)^κg · P(ℓ^p | s)^κp");
                    ui.add(
                        DragValue::new(&mut d.kappa_gesture)
                            .range(0.05..=10.0)
                            .clamp_existing_to_range(false)
                            .speed(0.01)
                            .prefix("κg "),
                    );
                    ui.add(
                        DragValue::new(&mut d.kappa_prosody)
                            .range(0.05..=10.0)
                            .clamp_existing_to_range(false)
                            .speed(0.01)
                            .prefix("κp "),
                    );
                    ui.end_row();
                });
            buttons(ui, &RETRAIN, d, current, Stage2Params::reset_keeping_choice);
        });
}

/// A rectangle `[x, y, w, h]` that can be switched off, edited in one row.
fn rect_row(ui: &mut egui::Ui, label: &str, hover: &str, rect: &mut Option<[i32; 4]>) {
    let mut on = rect.is_some();
    ui.checkbox(&mut on, label).on_hover_text(hover);
    let r = rect.get_or_insert([0, 0, 64, 64]);
    ui.horizontal(|ui| {
        for (k, (v, p)) in r.iter_mut().zip(["x ", "y ", "w ", "h "]).enumerate() {
            // Width and height of at least one pixel (the tracker refuses an empty rectangle).
            let lo = if k < 2 { 0 } else { 1 };
            ui.add_enabled(
                on,
                DragValue::new(v)
                    .range(lo..=8192)
                    .clamp_existing_to_range(false)
                    .prefix(p),
            );
        }
    });
    ui.end_row();
    if !on {
        *rect = None;
    }
}

/// Tracker settings (the Tracking panel); edits `current` only on "Apply". Nothing is re-tracked until
/// the user asks for it. Returns true when the user asked to browse for a cascade file (the caller opens
/// the dialog; the choice goes into the draft).
pub fn tracking(
    ui: &mut egui::Ui,
    draft: &mut Draft<TrackerSettings>,
    current: &mut TrackerSettings,
) -> bool {
    let mut browse = false;
    egui::CollapsingHeader::new(RichText::new("Tracker settings").strong())
        .id_salt("tracker settings")
        .show(ui, |ui| {
            let d = draft.edit(current);
            egui::Grid::new("tracker settings grid")
                .num_columns(2)
                .spacing([10.0, 4.0])
                .show(ui, |ui| {
                    ui.label("Rigid-motion solver");
                    ui.horizontal(|ui| {
                        ui.radio_value(&mut d.solver, RigidSolver::Kabsch, "SVD (Kabsch)");
                        ui.radio_value(
                            &mut d.solver,
                            RigidSolver::StiefelNewton,
                            "Newton on the Stiefel manifold (Appendix)",
                        );
                    });
                    ui.end_row();
                    ui.label("Interpolate gaps up to");
                    ui.add(
                        DragValue::new(&mut d.max_gap_frames)
                            .range(0..=300)
                            .clamp_existing_to_range(false)
                            .suffix(" frames"),
                    );
                    ui.end_row();
                    ui.checkbox(&mut d.smooth, "Kalman smoothing (eqs. 6–7)");
                    ui.horizontal(|ui| {
                        for (v, p) in [
                            (&mut d.kalman_angle_noise_deg, "σe "),
                            (&mut d.kalman_rate_noise_deg, "σΔ "),
                            (&mut d.kalman_measurement_noise_deg, "σz "),
                        ] {
                            ui.add_enabled(
                                d.smooth,
                                DragValue::new(v)
                                    .range(0.001..=20.0)
                                    .clamp_existing_to_range(false)
                                    .speed(0.01)
                                    .prefix(p)
                                    .suffix("°"),
                            );
                        }
                    });
                    ui.end_row();
                    ui.label("Monocular head depth / half width");
                    ui.add(
                        DragValue::new(&mut d.head_depth_ratio)
                            .range(0.3..=3.0)
                            .clamp_existing_to_range(false)
                            .speed(0.01),
                    );
                    ui.end_row();
                    rect_row(
                        ui,
                        "Initial face rectangle",
                        "Used when the Haar cascade finds no face in the first frame (pixels)",
                        &mut d.face_rect,
                    );
                    rect_row(
                        ui,
                        "Skin sample rectangle",
                        "The first-frame rectangle the skin colour is learned from (else the face's centre)",
                        &mut d.skin_rect,
                    );
                    browse = cascade_row(ui, &mut d.cascade);
                });
            let labels = ButtonLabels {
                apply: "Apply tracker settings",
                apply_hover: Some("Used by the next \"Track\"; undo restores the previous ones"),
                reset: "Tracker defaults",
                reset_hover: "The tracker's own defaults (those of `headgesture track`)",
            };
            buttons(ui, &labels, d, current, |d| *d = TrackerSettings::default());
        });
    browse
}

/// The face detector's cascade file: a path (empty = the default), "Browse…" and "Default". Returns
/// true when "Browse…" was clicked.
fn cascade_row(ui: &mut egui::Ui, cascade: &mut Option<std::path::PathBuf>) -> bool {
    let default = crate::gesture::tracker_settings::default_cascade_path();
    let label = ui.label("Haar cascade file").on_hover_text(
        "The face detector's cascade XML; a relative path is relative to the workspace",
    );
    let mut browse = false;
    ui.horizontal(|ui| {
        let mut text = cascade
            .as_ref()
            .map(|p| p.to_string_lossy().into_owned())
            .unwrap_or_default();
        let edit = ui
            .add(
                egui::TextEdit::singleline(&mut text)
                    .hint_text(format!("default: {}", default.display()))
                    .desired_width(260.0),
            )
            .labelled_by(label.id);
        if edit.changed() {
            *cascade = (!text.is_empty()).then(|| text.into());
        }
        browse = ui.button("Browse…").clicked();
        if ui
            .add_enabled(cascade.is_some(), egui::Button::new("Default"))
            .on_hover_text(format!("{}", default.display()))
            .clicked()
        {
            *cascade = None;
        }
    });
    ui.end_row();
    browse
}

impl<T: Clone + PartialEq> Draft<T> {
    /// The draft to edit this frame: the workspace's value until the user changes something.
    pub(super) fn edit(&mut self, current: &T) -> &mut T {
        self.sync(current);
        self.value.get_or_insert_with(|| current.clone())
    }

    /// Whether the draft holds edits of `current` that were not applied.
    pub fn pending(&self, current: &T) -> bool {
        self.base.as_ref() == Some(current) && self.value.as_ref().is_some_and(|v| v != current)
    }

    /// Forgets the draft when the workspace's value changed under it (undo, a click on a sweep plot,
    /// another panel), so the draft always starts from what the workspace holds.
    fn sync(&mut self, current: &T) {
        if self.base.as_ref() != Some(current) {
            self.value = None;
            self.base = Some(current.clone());
        }
    }
}
