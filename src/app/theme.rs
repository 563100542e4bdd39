//! The workbench's look: a dark theme with one accent colour, fixed colours for the three Euler angles
//! (θ nod, φ turn, ψ tilt — the same in every plot) and a categorical palette for pattern labels.

use egui::{Color32, CornerRadius, FontFamily, FontId, Stroke, TextStyle, Visuals};

pub const ACCENT: Color32 = Color32::from_rgb(0x4c, 0x9b, 0xe8);
pub const PLAYHEAD: Color32 = Color32::from_rgb(0xff, 0xc8, 0x3d);
pub const LOST: Color32 = Color32::from_rgba_premultiplied(0x60, 0x10, 0x10, 0x60);
pub const UTTERANCE: Color32 = Color32::from_rgba_premultiplied(0x1c, 0x3a, 0x24, 0x50);
pub const SELECTION: Color32 = Color32::from_rgba_premultiplied(0x20, 0x40, 0x66, 0x60);
pub const STRIP_BG: Color32 = Color32::from_rgb(0x1e, 0x21, 0x26);
pub const STRIP_BORDER: Color32 = Color32::from_rgb(0x3a, 0x3f, 0x47);
pub const WAVEFORM: Color32 = Color32::from_rgb(0x7f, 0xa8, 0xc9);
pub const PITCH: Color32 = Color32::from_rgb(0x5f, 0xd0, 0x9a);
pub const INTENSITY: Color32 = Color32::from_rgb(0xe8, 0xa0, 0x4c);
pub const GOOD: Color32 = Color32::from_rgb(0x6c, 0xc0, 0x6c);
pub const BAD: Color32 = Color32::from_rgb(0xe0, 0x60, 0x5a);

/// θ (nod, about x), φ (turn, about y), ψ (tilt, about z).
pub const ANGLE_NAMES: [&str; 3] = ["θ nod", "φ turn", "ψ tilt"];
pub const ANGLE_COLORS: [Color32; 3] = [
    Color32::from_rgb(0xe8, 0x6a, 0x5f),
    Color32::from_rgb(0x6c, 0xc0, 0x6c),
    Color32::from_rgb(0x5f, 0x9c, 0xe8),
];

/// Tableau-like categorical colours for labels.
const LABELS: [Color32; 10] = [
    Color32::from_rgb(0x4e, 0x79, 0xa7),
    Color32::from_rgb(0xf2, 0x8e, 0x2b),
    Color32::from_rgb(0xe1, 0x57, 0x59),
    Color32::from_rgb(0x76, 0xb7, 0xb2),
    Color32::from_rgb(0x59, 0xa1, 0x4f),
    Color32::from_rgb(0xed, 0xc9, 0x48),
    Color32::from_rgb(0xb0, 0x7a, 0xa1),
    Color32::from_rgb(0xff, 0x9d, 0xa7),
    Color32::from_rgb(0x9c, 0x75, 0x5f),
    Color32::from_rgb(0xba, 0xb0, 0xac),
];

pub fn label_color(label: usize) -> Color32 {
    LABELS[label % LABELS.len()]
}

/// Installs the theme on a context.
pub fn apply(ctx: &egui::Context) {
    let mut v = Visuals::dark();
    v.panel_fill = Color32::from_rgb(0x16, 0x18, 0x1c);
    v.window_fill = Color32::from_rgb(0x1b, 0x1e, 0x23);
    v.extreme_bg_color = Color32::from_rgb(0x10, 0x12, 0x15);
    v.faint_bg_color = Color32::from_rgb(0x1d, 0x20, 0x25);
    v.selection.bg_fill = ACCENT.gamma_multiply(0.55);
    v.selection.stroke = Stroke::new(1.0, ACCENT);
    v.hyperlink_color = ACCENT;
    v.widgets.noninteractive.bg_stroke = Stroke::new(1.0, Color32::from_rgb(0x2a, 0x2e, 0x35));
    v.widgets.inactive.weak_bg_fill = Color32::from_rgb(0x26, 0x2a, 0x31);
    v.widgets.inactive.bg_fill = Color32::from_rgb(0x26, 0x2a, 0x31);
    v.widgets.hovered.weak_bg_fill = Color32::from_rgb(0x30, 0x36, 0x3f);
    v.widgets.active.weak_bg_fill = ACCENT.gamma_multiply(0.7);
    for w in [
        &mut v.widgets.noninteractive,
        &mut v.widgets.inactive,
        &mut v.widgets.hovered,
        &mut v.widgets.active,
        &mut v.widgets.open,
    ] {
        w.corner_radius = CornerRadius::same(4);
    }
    v.window_corner_radius = CornerRadius::same(6);
    ctx.set_visuals_of(egui::Theme::Dark, v);
    ctx.set_theme(egui::ThemePreference::Dark);
    ctx.all_styles_mut(|style| {
        style.spacing.item_spacing = egui::vec2(8.0, 6.0);
        style.spacing.button_padding = egui::vec2(8.0, 3.0);
        style.spacing.interact_size.y = 22.0;
        // Thin scroll bars that stay visible: egui's default floating bars appear only under the
        // mouse, so a table cut by its height (the Segments list) looked complete.
        style.spacing.scroll = egui::style::ScrollStyle::thin();
        style.text_styles.insert(
            TextStyle::Heading,
            FontId::new(19.0, FontFamily::Proportional),
        );
        style
            .text_styles
            .insert(TextStyle::Body, FontId::new(13.5, FontFamily::Proportional));
        style.text_styles.insert(
            TextStyle::Button,
            FontId::new(13.5, FontFamily::Proportional),
        );
        style.text_styles.insert(
            TextStyle::Small,
            FontId::new(11.0, FontFamily::Proportional),
        );
        style.text_styles.insert(
            TextStyle::Monospace,
            FontId::new(12.5, FontFamily::Monospace),
        );
    });
}

/// A panel section heading with a short explanation under it.
pub fn section(ui: &mut egui::Ui, title: &str, explanation: &str) {
    ui.add_space(2.0);
    ui.label(egui::RichText::new(title).strong().size(14.5));
    if !explanation.is_empty() {
        ui.label(egui::RichText::new(explanation).weak().size(12.0));
    }
    ui.add_space(2.0);
}

/// A framed card that groups controls.
pub fn card<R>(ui: &mut egui::Ui, add: impl FnOnce(&mut egui::Ui) -> R) -> R {
    egui::Frame::group(ui.style())
        .fill(Color32::from_rgb(0x1b, 0x1e, 0x23))
        .stroke(Stroke::new(1.0, Color32::from_rgb(0x2a, 0x2e, 0x35)))
        .corner_radius(CornerRadius::same(6))
        .inner_margin(egui::Margin::same(10))
        .show(ui, add)
        .inner
}

#[cfg(test)]
mod tests {
    /// Every non-ASCII character the workbench draws (keep in sync when adding labels): missing glyphs
    /// would show as boxes (and make egui_kittest panic).
    pub const UI_GLYPHS: &str = "•✔✖⚠▶⏸⏮🔁⛶↩↪θφψ×·…ΓαβεΔ✂📂🎥🔊📈🔗✨👥🔇◀§°±−²";

    #[test]
    fn every_ui_glyph_is_in_the_fonts() {
        let ctx = egui::Context::default();
        let mut out = ctx.run_ui(Default::default(), |_| {});
        out.textures_delta.clear();
        let missing: Vec<char> = ctx.fonts_mut(|f| {
            UI_GLYPHS
                .chars()
                .filter(|&c| {
                    !f.has_glyph(&egui::FontId::proportional(14.0), c)
                        || !f.has_glyph(&egui::FontId::monospace(12.0), c)
                })
                .collect()
        });
        assert!(missing.is_empty(), "missing glyphs: {missing:?}");
    }
}
