//! The wgpu head renderer (feature `gui`): a lit, shaded head mesh rotated by the paper's Euler angles
//! (eq. 3, R = Rx(θ)·Ry(φ)·Rz(ψ), acting in the head frame as [`crate::mesh::frame`] defines), with a
//! camera, a depth buffer, MSAA where the adapter has it, and the mesh's neutral pose offset.
//!
//! One code path draws heads: [`pipeline::HeadPipeline::encode`] renders a list of [`Pane`]s (a
//! [`HeadView`] in a pixel rectangle) into a [`pipeline::FrameTarget`]. It is used by
//! - [`offscreen::OffscreenRenderer`]: frames to RGBA images with no window (tests, CI on Mesa's lavapipe,
//!   the `headgesture render` clips, the benchmark), read back through double-buffered staging buffers;
//! - [`clip`]: a video file of one or more heads moved by angle series, with the speech muxed in;
//! - [`egui_view`]: the one `egui_wgpu::CallbackTrait` bridge into the workbench (pipeline built once in
//!   the callback resources, per-frame uniforms only, any number of heads in one window).
//!
//! Shaders: `shaders/head.wgsl` (the head) and `shaders/composite.wgsl` (the view into egui's pass).

pub mod camera;
pub mod clip;
pub mod egui_view;
pub mod gpu;
pub mod offscreen;
pub mod pipeline;

pub use camera::Camera;
pub use gpu::Gpu;
pub use offscreen::OffscreenRenderer;
pub use pipeline::{HeadView, MeshHandle, Pane};

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(
        "no GPU adapter available ({0}); install Mesa's Vulkan drivers (Debian: mesa-vulkan-drivers, which \
         includes the lavapipe software rasteriser) or choose a backend with WGPU_BACKEND=vulkan|gl"
    )]
    NoAdapter(String),
    #[error("cannot open the GPU device: {0}")]
    Device(String),
    #[error("GPU error while {action}: {message}")]
    Gpu {
        action: &'static str,
        message: String,
    },
    #[error("image size {width}x{height} is not supported (1 to {max} pixels per side)")]
    Size { width: u32, height: u32, max: u32 },
    #[error("pane {index} ({rect:?}) lies outside the {width}x{height} frame")]
    Viewport {
        index: usize,
        rect: [u32; 4],
        width: u32,
        height: u32,
    },
    #[error("{requested}x MSAA is not supported by this adapter; use one of {supported:?}")]
    Samples { requested: u32, supported: Vec<u32> },
    #[error("reading the frame back from the GPU failed: {0}")]
    Readback(String),
}

/// Pixel rectangles `[x, y, width, height]` of `n` equal panes side by side in a `width`×`height` frame.
pub fn side_by_side(n: usize, width: u32, height: u32) -> Vec<[u32; 4]> {
    let n = n.max(1) as u32;
    (0..n)
        .map(|i| {
            let x0 = i * width / n;
            let x1 = (i + 1) * width / n;
            [x0, 0, x1 - x0, height]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn side_by_side_tiles_the_frame() {
        let r = side_by_side(3, 641, 480);
        assert_eq!(r.len(), 3);
        assert_eq!(r[0][0], 0);
        assert_eq!(r[2][0] + r[2][2], 641);
        for w in r.windows(2) {
            assert_eq!(w[0][0] + w[0][2], w[1][0]);
        }
    }
}
