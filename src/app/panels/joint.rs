//! Joint model (Stage II) panel: §3.2 — α, β, ε_n against M (Fig. 10); emissions of Γgp (Fig. 11).
//!
//! Filled by the analysis API (Stage I/II sweeps, segments, synthesis, evaluation) once it is in the core.

use super::super::workbench::AppCtx;
use super::{empty, header};

#[derive(Default)]
pub struct JointPanel {}

impl JointPanel {
    pub fn ui(&mut self, ui: &mut egui::Ui, _cx: &mut AppCtx<'_>) {
        header(
            ui,
            "Joint model (Stage II)",
            "§3.2 — α, β, ε_n against M (Fig. 10); emissions of Γgp (Fig. 11)",
        );
        empty(
            ui,
            "Not available in this build",
            "This panel shows the results of the analysis engine (Stages I and II, synthesis), which is \
             not part of this build yet.",
        );
    }
}
