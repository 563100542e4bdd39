//! Plot helpers shared by the panels: level-of-detail for long series (a 7-minute story has 6.7 M audio
//! samples and 42 000 prosody frames; a plot draws at most a few points per pixel of what is visible),
//! the angle plot with lost frames marked, the playback cursor, and the label timeline.

use egui::{Color32, Stroke};
use egui_plot::{Line, Plot, PlotBounds, PlotPoints, PlotUi, Span, VLine};

use super::theme;

/// A min/max pyramid of a long signal (the waveform): level k holds (min, max) over blocks of 16^k samples.
pub struct Envelope {
    pub rate_hz: f64,
    levels: Vec<(usize, Vec<(f32, f32)>)>,
}

const ENVELOPE_FACTOR: usize = 16;

impl Envelope {
    pub fn new(samples: &[f32], rate_hz: f64) -> Self {
        let mut levels: Vec<(usize, Vec<(f32, f32)>)> =
            vec![(1, samples.iter().map(|&s| (s, s)).collect())];
        while let Some((block, prev)) = levels.last().filter(|(_, v)| v.len() > 4096) {
            let block = *block;
            let next: Vec<(f32, f32)> = prev
                .chunks(ENVELOPE_FACTOR)
                .map(|c| {
                    c.iter()
                        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &(a, b)| {
                            (lo.min(a), hi.max(b))
                        })
                })
                .collect();
            levels.push((block * ENVELOPE_FACTOR, next));
        }
        Self { rate_hz, levels }
    }

    pub fn duration_s(&self) -> f64 {
        self.levels
            .first()
            .map_or(0.0, |(_, v)| v.len() as f64 / self.rate_hz)
    }

    /// A zig-zag through (t, min), (t, max) of each column over `t0..t1`, at most about `columns` columns.
    pub fn points(&self, t0: f64, t1: f64, columns: usize) -> Vec<[f64; 2]> {
        let Some((_, base)) = self.levels.first() else {
            return Vec::new();
        };
        let n = base.len();
        if n == 0 || t1 <= t0 {
            return Vec::new();
        }
        let i0 = ((t0 * self.rate_hz).floor().max(0.0) as usize).min(n);
        let i1 = ((t1 * self.rate_hz).ceil().max(0.0) as usize).min(n);
        let visible = i1.saturating_sub(i0);
        let columns = columns.max(16);
        let per_column = visible.div_ceil(columns).max(1);
        // The coarsest level whose blocks are no longer than a column.
        let (block, data) = self
            .levels
            .iter()
            .rev()
            .find(|(b, _)| *b <= per_column)
            .unwrap_or(&self.levels[0]);
        let (b0, b1) = (i0 / block, i1.div_ceil(*block).min(data.len()));
        let blocks_per_column = per_column.div_ceil(*block).max(1);
        let mut out = Vec::with_capacity(2 * (b1 - b0) / blocks_per_column + 2);
        let mut b = b0;
        while b < b1 {
            let e = (b + blocks_per_column).min(b1);
            let (lo, hi) = data[b..e]
                .iter()
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &(a, c)| {
                    (lo.min(a), hi.max(c))
                });
            let t = (b * block) as f64 / self.rate_hz;
            if blocks_per_column == 1 && *block == 1 {
                out.push([t, lo as f64]);
            } else {
                out.push([t, lo as f64]);
                out.push([t, hi as f64]);
            }
            b = e;
        }
        out
    }
}

/// Points of a regularly sampled series over `t0..t1` at no more than about `2 * columns` points, split
/// into runs where `valid` holds (e.g. voiced pitch frames): min and max of each column keep the peaks.
pub fn series_runs(
    values: &[f64],
    rate_hz: f64,
    t0: f64,
    t1: f64,
    columns: usize,
    valid: impl Fn(f64) -> bool,
) -> Vec<Vec<[f64; 2]>> {
    let n = values.len();
    let mut runs: Vec<Vec<[f64; 2]>> = Vec::new();
    if n == 0 || t1 <= t0 {
        return runs;
    }
    let i0 = ((t0 * rate_hz).floor().max(0.0) as usize)
        .saturating_sub(1)
        .min(n);
    let i1 = (((t1 * rate_hz).ceil().max(0.0) as usize) + 2).min(n);
    let per_column = ((i1 - i0) / columns.max(16)).max(1);
    let mut current: Vec<[f64; 2]> = Vec::new();
    let mut i = i0;
    while i < i1 {
        let e = (i + per_column).min(i1);
        let mut lo = (f64::INFINITY, 0usize);
        let mut hi = (f64::NEG_INFINITY, 0usize);
        let mut any = false;
        for (k, &v) in values[i..e].iter().enumerate() {
            if valid(v) {
                any = true;
                if v < lo.0 {
                    lo = (v, i + k);
                }
                if v > hi.0 {
                    hi = (v, i + k);
                }
            }
        }
        if any && per_column > 1 {
            let (a, b) = if lo.1 <= hi.1 { (lo, hi) } else { (hi, lo) };
            current.push([a.1 as f64 / rate_hz, a.0]);
            if b.1 != a.1 {
                current.push([b.1 as f64 / rate_hz, b.0]);
            }
        } else if any {
            current.push([i as f64 / rate_hz, values[i]]);
        } else if !current.is_empty() {
            runs.push(std::mem::take(&mut current));
        }
        i = e;
    }
    if !current.is_empty() {
        runs.push(current);
    }
    runs
}

/// The visible x range of a plot (the previous frame's bounds) clamped to `0..duration_s`.
pub fn visible_x(plot_ui: &PlotUi<'_>, duration_s: f64) -> (f64, f64) {
    let b = plot_ui.plot_bounds();
    let (a, z) = (b.min()[0], b.max()[0]);
    if !(a.is_finite() && z.is_finite()) || z <= a {
        return (0.0, duration_s);
    }
    (a.max(0.0), z.min(duration_s.max(a + 1e-3)))
}

/// Columns available to a plot (its width in points).
pub fn columns(plot_ui: &PlotUi<'_>) -> usize {
    plot_ui.response().rect.width().max(64.0) as usize
}

/// A time-series plot that zooms and pans in x only, linked with the other plots in `link`.
pub fn time_plot<'a>(id: impl egui::AsIdSalt, link: egui::Id, height: f32) -> Plot<'a> {
    Plot::new(id)
        .height(height)
        .link_axis(link, [true, false])
        .link_cursor(link, [true, false])
        .allow_zoom([true, false])
        .allow_drag([true, false])
        .allow_scroll([true, false])
        .allow_boxed_zoom(false)
        .auto_bounds([false, true])
        // Wide enough for every tick label these plots show ("-0.25", "120"), so stacked plots keep
        // one x scale and the play head is at one x in all of them.
        .y_axis_min_width(58.0)
        .show_grid([true, true])
}

/// The play head.
pub fn cursor(plot_ui: &mut PlotUi<'_>, t_s: f64) {
    plot_ui.vline(
        VLine::new("", t_s)
            .color(theme::PLAYHEAD)
            .width(1.5)
            .allow_hover(false),
    );
}

/// Shaded spans (e.g. utterances, a selected segment) over `t0..t1`.
pub fn spans(
    plot_ui: &mut PlotUi<'_>,
    name: &str,
    ranges: impl Iterator<Item = (f64, f64)>,
    color: Color32,
) {
    let (v0, v1) = {
        let b = plot_ui.plot_bounds();
        (b.min()[0], b.max()[0])
    };
    for (a, b) in ranges {
        if b < v0 || a > v1 {
            continue;
        }
        plot_ui.span(Span::new(name, a..=b).fill(color).border_width(0.0));
    }
}

/// The three Euler angles over time (degrees), with lost frames marked as red bands.
pub fn angle_lines(
    plot_ui: &mut PlotUi<'_>,
    deg: &[[f64; 3]],
    rate_hz: f64,
    lost: &[bool],
    prefix: &str,
    style: egui_plot::LineStyle,
) {
    let duration = deg.len() as f64 / rate_hz.max(1e-9);
    let (t0, t1) = visible_x(plot_ui, duration);
    let cols = columns(plot_ui);
    for axis in 0..3 {
        let values: Vec<f64> = deg.iter().map(|a| a[axis]).collect();
        let name = format!("{prefix}{}", theme::ANGLE_NAMES[axis]);
        for run in series_runs(&values, rate_hz, t0, t1, cols, f64::is_finite) {
            plot_ui.line(
                Line::new(name.clone(), PlotPoints::new(run))
                    .color(theme::ANGLE_COLORS[axis])
                    .style(style)
                    .width(1.4),
            );
        }
    }
    if lost.iter().any(|&l| l) {
        let mut ranges = Vec::new();
        let mut k = 0;
        while k < lost.len() {
            if lost[k] {
                let s = k;
                while k < lost.len() && lost[k] {
                    k += 1;
                }
                ranges.push((s as f64 / rate_hz, k as f64 / rate_hz));
            } else {
                k += 1;
            }
        }
        spans(plot_ui, "lost frames", ranges.into_iter(), theme::LOST);
    }
}

/// Sets x bounds once (e.g. to a segment's range) on a plot that otherwise keeps its own.
pub fn set_x(plot_ui: &mut PlotUi<'_>, t0: f64, t1: f64) {
    let b = plot_ui.plot_bounds();
    plot_ui.set_plot_bounds(PlotBounds::from_min_max(
        [t0, b.min()[1]],
        [t1.max(t0 + 1e-3), b.max()[1]],
    ));
}

/// Runs of equal labels: (start, end, label) over frame indices, `None` for frames with no label.
pub fn label_runs(labels: &[Option<usize>]) -> Vec<(usize, usize, Option<usize>)> {
    let mut out = Vec::new();
    let mut k = 0;
    while k < labels.len() {
        let s = k;
        while k < labels.len() && labels[k] == labels[s] {
            k += 1;
        }
        out.push((s, k, labels[s]));
    }
    out
}

/// A one-row timeline of labels (coloured blocks with names where they fit), `t0..t1` across `rect`.
pub fn label_strip(
    painter: &egui::Painter,
    rect: egui::Rect,
    runs: &[(f64, f64, Option<usize>)],
    t0: f64,
    t1: f64,
    name: impl Fn(usize) -> String,
) {
    painter.rect_filled(rect, 2.0, theme::STRIP_BG);
    let span = (t1 - t0).max(1e-9);
    let x = |t: f64| rect.left() + ((t - t0) / span) as f32 * rect.width();
    for &(a, b, l) in runs {
        let Some(l) = l else { continue };
        if b < t0 || a > t1 {
            continue;
        }
        let r = egui::Rect::from_min_max(
            egui::pos2(x(a).max(rect.left()), rect.top()),
            egui::pos2(x(b).min(rect.right()), rect.bottom()),
        );
        painter.rect_filled(r, 0.0, theme::label_color(l));
        if r.width() > 28.0 {
            painter.text(
                r.center(),
                egui::Align2::CENTER_CENTER,
                name(l),
                egui::FontId::proportional(11.0),
                Color32::from_black_alpha(220),
            );
        }
    }
    painter.rect_stroke(
        rect,
        2.0,
        Stroke::new(1.0, theme::STRIP_BORDER),
        egui::StrokeKind::Inside,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelope_keeps_extremes_and_limits_points() {
        let rate = 16_000.0;
        let n = 16_000 * 60;
        let mut s: Vec<f32> = (0..n).map(|i| ((i as f32) * 0.01).sin() * 0.1).collect();
        s[123_457] = 0.9;
        s[700_001] = -0.8;
        let env = Envelope::new(&s, rate);
        assert!((env.duration_s() - 60.0).abs() < 1e-9);
        let pts = env.points(0.0, 60.0, 800);
        assert!(
            pts.len() <= 2 * 800 + 4 && pts.len() >= 800,
            "{}",
            pts.len()
        );
        let max = pts.iter().map(|p| p[1]).fold(f64::MIN, f64::max);
        let min = pts.iter().map(|p| p[1]).fold(f64::MAX, f64::min);
        assert!((max - 0.9).abs() < 1e-6 && (min + 0.8).abs() < 1e-6);
        // Zoomed in to 0.01 s: raw samples.
        let z = env.points(7.0, 7.01, 800);
        assert_eq!(z.len(), 160);
        assert_eq!(z[0], [7.0, s[112_000] as f64]);
    }

    #[test]
    fn series_runs_break_at_invalid_frames_and_keep_peaks() {
        // 100 Hz, voiced 0..1 s and 2..3 s, with a peak.
        let mut v = vec![0.0; 300];
        for k in (0..100).chain(200..300) {
            v[k] = 100.0 + (k % 7) as f64;
        }
        v[250] = 180.0;
        let runs = series_runs(&v, 100.0, 0.0, 3.0, 1000, |x| x > 0.0);
        assert_eq!(runs.len(), 2);
        assert_eq!(runs[0].len(), 100, "one point per frame when it fits");
        let runs = series_runs(&v, 100.0, 0.0, 3.0, 16, |x| x > 0.0);
        assert_eq!(runs.len(), 2);
        let peak = runs[1].iter().map(|p| p[1]).fold(f64::MIN, f64::max);
        assert_eq!(peak, 180.0);
        assert!(runs.iter().map(Vec::len).sum::<usize>() <= 2 * 300 / 16 + 4);
    }

    #[test]
    fn label_runs_group_equal_neighbours() {
        let l = [Some(1), Some(1), None, Some(0), Some(0), Some(0)];
        assert_eq!(
            label_runs(&l),
            vec![(0, 2, Some(1)), (2, 3, None), (3, 6, Some(0))]
        );
    }
}
