//! Segments panel: every segment of a gesture label, with duration and likelihood; name the labels.
//!
//! Filled by the analysis API (Stage I/II sweeps, segments, synthesis, evaluation) once it is in the core.

use super::super::workbench::AppCtx;
use super::{empty, header};

#[derive(Default)]
pub struct SegmentsPanel {}

impl SegmentsPanel {
    pub fn ui(&mut self, ui: &mut egui::Ui, _cx: &mut AppCtx<'_>) {
        header(
            ui,
            "Segments",
            "every segment of a gesture label, with duration and likelihood; name the labels",
        );
        empty(
            ui,
            "Not available in this build",
            "This panel shows the results of the analysis engine (Stages I and II, synthesis), which is \
             not part of this build yet.",
        );
    }
}
