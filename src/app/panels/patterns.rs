//! Patterns (Stage I) panel: §3.1 — α and β against M per stream (Figs. 6, 8), label timeline, per-pattern trajectories (Figs. 7, 9).
//!
//! Filled by the analysis API (Stage I/II sweeps, segments, synthesis, evaluation) once it is in the core.

use super::super::workbench::AppCtx;
use super::{empty, header};

#[derive(Default)]
pub struct PatternsPanel {}

impl PatternsPanel {
    pub fn ui(&mut self, ui: &mut egui::Ui, _cx: &mut AppCtx<'_>) {
        header(
            ui,
            "Patterns (Stage I)",
            "§3.1 — α and β against M per stream (Figs. 6, 8), label timeline, per-pattern trajectories (Figs. 7, 9)",
        );
        empty(
            ui,
            "Not available in this build",
            "This panel shows the results of the analysis engine (Stages I and II, synthesis), which is \
             not part of this build yet.",
        );
    }
}
