//! The workbench without a window: an egui_kittest harness around the real [`Workbench`], rendered with
//! wgpu (Mesa's lavapipe when there is no GPU). Used by the GUI tests and by `headgesture bench gui`.

use std::time::Duration;

use egui_kittest::Harness;
use egui_kittest::wgpu::{WgpuTestRenderer, create_render_state, default_wgpu_setup};

use super::workbench::{Options, Workbench};

pub type HeadlessHarness = Harness<'static, Option<Workbench>>;

/// The workbench in a harness of `size` points; sound is never opened.
pub fn harness(opts: Options, size: [f32; 2]) -> (HeadlessHarness, egui_wgpu::RenderState) {
    // No native file dialog pops up from a test or a benchmark: a dialog answers "cancelled" at once.
    super::panels::set_native_dialogs(false);
    let render_state =
        create_render_state(default_wgpu_setup(), egui_wgpu::RendererOptions::default());
    let mut h = Harness::builder()
        .with_size(egui::vec2(size[0], size[1]))
        .with_max_steps(64)
        .renderer(WgpuTestRenderer::from_render_state(render_state.clone()))
        .build_ui_state(
            |ui, wb: &mut Option<Workbench>| {
                if let Some(wb) = wb {
                    wb.ui(ui);
                }
            },
            None,
        );
    let wb = Workbench::new(
        &h.ctx,
        Some(&render_state),
        Options {
            sound: false,
            ..opts
        },
    );
    *h.state_mut() = Some(wb);
    (h, render_state)
}

/// The workbench inside a harness.
pub fn workbench(h: &mut HeadlessHarness) -> &mut Workbench {
    h.state_mut()
        .as_mut()
        .unwrap_or_else(|| unreachable!("the harness is built with a workbench"))
}

/// Steps the harness while pumping jobs until the workbench is ready; false after `timeout`.
pub fn settle(h: &mut HeadlessHarness, timeout: Duration) -> bool {
    let t0 = std::time::Instant::now();
    while t0.elapsed() < timeout {
        let ready = workbench(h).settle(Duration::from_millis(200));
        h.run_steps(2);
        if ready && workbench(h).is_ready() {
            return true;
        }
    }
    false
}
