//! Synthesis panel: §4 — speech in, head motion out; ε_n, ε_m, ε_e against the IOHMM (Table 1).
//!
//! Filled by the analysis API (Stage I/II sweeps, segments, synthesis, evaluation) once it is in the core.

use super::super::workbench::AppCtx;
use super::{empty, header};

#[derive(Default)]
pub struct SynthesisPanel {}

impl SynthesisPanel {
    pub fn ui(&mut self, ui: &mut egui::Ui, _cx: &mut AppCtx<'_>) {
        header(
            ui,
            "Synthesis",
            "§4 — speech in, head motion out; ε_n, ε_m, ε_e against the IOHMM (Table 1)",
        );
        empty(
            ui,
            "Not available in this build",
            "This panel shows the results of the analysis engine (Stages I and II, synthesis), which is \
             not part of this build yet.",
        );
    }
}

impl SynthesisPanel {
    pub fn picked(&mut self, cx: &mut AppCtx<'_>, path: std::path::PathBuf) {
        cx.state.ws.file.synthesis_wav = Some(cx.state.ws.store_path(&path));
    }
}

/// The motion synthesized from a story's speech, when there is one.
pub fn synthesized_for(
    _state: &super::super::State,
    _story: &str,
) -> Option<crate::gesture::angles::HeadAngles> {
    None
}
