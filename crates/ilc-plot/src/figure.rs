//! Figures: panels of lines in a grid under one title, written as one SVG document.
//!
//! The layout rules a paper figure needs are applied here, for every figure, rather than by
//! each caller: the legend goes where it hides no data (outside the plot area when no corner is
//! free), an equal-aspect panel draws a circle as a circle, a path can carry its start and
//! direction, and every element a test or a reader measures carries a class (`panel`, `data`,
//! `level`, `legend`, `tick x` / `tick y` with the tick's value in `data-v`).

use crate::axis::{Axis, Scale, Ticks, range};
use crate::color::PALETTE;
use crate::geometry::{pixel_runs, sample_runs};
use crate::text::{escape, push_tenths};
use std::fmt::Write;

/// One line of a panel.
#[derive(Debug, Clone, Default)]
pub struct Line {
    /// Legend label (empty: not in the legend).
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates (same length as `x`); non-finite values are gaps.
    pub y: Vec<f64>,
    /// CSS colour (None: the palette colour of the line's index).
    pub color: Option<String>,
    /// Drawn dashed (a model beside a measurement, a bound).
    pub dashed: bool,
    /// Stroke width, px (0: the default 1.3).
    pub width: f64,
    /// A dot at every point (few points: iterations).
    pub markers: bool,
    /// A black dot at the first point and an arrow along the line (a path: where it starts,
    /// which way it runs; the paper's Fig. 6).
    pub start: bool,
}

impl Line {
    /// A solid line in the palette colour of its index.
    pub fn new(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Self {
        Self {
            label: label.into(),
            x,
            y,
            ..Self::default()
        }
    }

    /// The same line in `color`.
    pub fn color(mut self, color: impl Into<String>) -> Self {
        self.color = Some(color.into());
        self
    }

    /// The same line dashed.
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }

    /// The same line with a dot at every point.
    pub fn markers(mut self) -> Self {
        self.markers = true;
        self
    }

    /// The same line `width` px wide.
    pub fn width(mut self, width: f64) -> Self {
        self.width = width;
        self
    }

    /// The same line with its start marked and its direction shown.
    pub fn start(mut self) -> Self {
        self.start = true;
        self
    }
}

/// A shaded band between two curves over the same abscissae (a spread over seeds or runs).
#[derive(Debug, Clone, Default)]
pub struct Band {
    /// Legend label (empty: not in the legend).
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Lower edge (same length as `x`); a non-finite value on either edge is a gap.
    pub lo: Vec<f64>,
    /// Upper edge.
    pub hi: Vec<f64>,
    /// CSS colour of the fill (drawn at 25 % opacity).
    pub color: String,
}

/// One plot of a [`Figure`].
#[derive(Debug, Clone, Default)]
pub struct Panel {
    /// Title above the plot area.
    pub title: String,
    /// Abscissa label, with its unit.
    pub x_label: String,
    /// Ordinate label, with its unit.
    pub y_label: String,
    /// Abscissa scale.
    pub x_scale: Scale,
    /// Ordinate scale.
    pub y_scale: Scale,
    /// Abscissa tick steps (linear scale).
    pub x_ticks: Ticks,
    /// Ordinate tick steps (linear scale).
    pub y_ticks: Ticks,
    /// The lines, drawn in order.
    pub lines: Vec<Line>,
    /// Horizontal reference levels (value, legend label), drawn dashed grey.
    pub levels: Vec<(f64, String)>,
    /// Shaded bands, drawn under the lines.
    pub bands: Vec<Band>,
    /// Fixed ordinate range (None: the data's, padded).
    pub y_range: Option<(f64, f64)>,
    /// One unit of x as long as one unit of y on screen (both axes the same quantity: a path).
    pub equal_aspect: bool,
}

impl Panel {
    /// An empty panel with a title and axis labels.
    pub fn new(title: impl Into<String>, x_label: impl Into<String>, y_label: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            ..Self::default()
        }
    }

    /// The same panel with `x` and `y` scales.
    pub fn scales(mut self, x: Scale, y: Scale) -> Self {
        self.x_scale = x;
        self.y_scale = y;
        self
    }

    /// The same panel with a line added.
    pub fn line(mut self, line: Line) -> Self {
        self.lines.push(line);
        self
    }

    /// The same panel with a shaded band between `lo` and `hi` over `x`.
    pub fn band(
        mut self,
        label: impl Into<String>,
        x: Vec<f64>,
        (lo, hi): (Vec<f64>, Vec<f64>),
        color: impl Into<String>,
    ) -> Self {
        self.bands.push(Band {
            label: label.into(),
            x,
            lo,
            hi,
            color: color.into(),
        });
        self
    }

    /// The same panel with a horizontal reference level.
    pub fn level(mut self, value: f64, label: impl Into<String>) -> Self {
        self.levels.push((value, label.into()));
        self
    }

    /// The same panel with abscissa ticks at whole numbers only.
    pub fn integer_x(mut self) -> Self {
        self.x_ticks = Ticks::Integer;
        self
    }

    /// The same panel with ordinate ticks at multiples of 45° or 90° (a phase).
    pub fn degrees_y(mut self) -> Self {
        self.y_ticks = Ticks::Degrees;
        self
    }

    /// The same panel with a fixed ordinate range.
    pub fn y_range(mut self, lo: f64, hi: f64) -> Self {
        self.y_range = Some((lo, hi));
        self
    }

    /// The same panel with equal aspect (linear axes).
    pub fn equal_aspect(mut self) -> Self {
        self.equal_aspect = true;
        self
    }

    /// Whether the panel has anything to draw.
    pub fn has_data(&self) -> bool {
        self.lines
            .iter()
            .any(|l| l.x.iter().zip(&l.y).any(|(x, y)| x.is_finite() && y.is_finite()))
            || self.bands.iter().any(|b| b.x.iter().any(|x| x.is_finite()))
    }
}

/// The width a figure is printed at (PDF).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PrintWidth {
    /// One column of a two-column paper, 3.5 in.
    OneColumn,
    /// The full text width of a two-column paper, 7 in.
    TwoColumn,
}

impl PrintWidth {
    /// The width, inches.
    pub fn inches(self) -> f64 {
        match self {
            Self::OneColumn => 3.5,
            Self::TwoColumn => 7.0,
        }
    }
}

/// Layout pixels per printed inch: 12 px text prints at 8 pt, a paper's figure text size.
pub const PRINT_PX_PER_INCH: f64 = 108.0;

/// Panels in a grid (row by row) under one title: one SVG document.
#[derive(Debug, Clone)]
pub struct Figure {
    /// Title over all panels.
    pub title: String,
    /// Panels per row.
    pub columns: usize,
    /// Size of one panel on screen, px (width, height).
    pub panel_size: (f64, f64),
    /// The panels.
    pub panels: Vec<Panel>,
    /// One legend for the whole figure, in a row under its title (the lines' labels and
    /// styles; their data are not drawn): for panels that share their lines' meaning.
    pub legend: Vec<Line>,
}

const MARGIN: (f64, f64, f64, f64) = (72.0, 16.0, 30.0, 46.0); // left, right, top, bottom
const TITLE_H: f64 = 34.0;
const CHAR_W: f64 = 7.2; // mean advance of a 12 px sans-serif glyph, for layout only
const ROW_H: f64 = 17.0; // one legend entry

impl Figure {
    /// A figure of `panels`, `columns` to a row, each `panel_size` px.
    pub fn new(title: impl Into<String>, columns: usize, panel_size: (f64, f64), panels: Vec<Panel>) -> Self {
        Self {
            title: title.into(),
            columns: columns.max(1),
            panel_size,
            panels,
            legend: Vec::new(),
        }
    }

    /// The same figure with one legend for all its panels: an entry per line (label, colour,
    /// dash, width; the data are ignored).
    pub fn with_legend(mut self, entries: Vec<Line>) -> Self {
        self.legend = entries;
        self
    }

    /// The width this figure prints at: one column for a single column of panels.
    pub fn print_width(&self) -> PrintWidth {
        if self.columns.min(self.panels.len().max(1)) == 1 {
            PrintWidth::OneColumn
        } else {
            PrintWidth::TwoColumn
        }
    }

    /// The SVG document at its screen size.
    pub fn to_svg(&self) -> String {
        self.svg_with(self.panel_size)
    }

    /// The SVG document laid out for print at [`Figure::print_width`]: panels narrowed to the
    /// printed width at [`PRINT_PX_PER_INCH`] (so 12 px text is 8 pt), heights in proportion
    /// but never so flat that a panel's labels crowd its data.
    pub fn to_print_svg(&self) -> String {
        let cols = self.columns.min(self.panels.len().max(1)) as f64;
        let w = self.print_width().inches() * PRINT_PX_PER_INCH / cols;
        let (pw, ph) = self.panel_size;
        let h = (ph * w / pw).clamp(0.75 * w, 1.0 * w).max(200.0);
        self.svg_with((w, h))
    }

    fn svg_with(&self, (pw, ph): (f64, f64)) -> String {
        let cols = self.columns.min(self.panels.len().max(1));
        let rows = self.panels.len().div_ceil(cols).max(1);
        let w = pw * cols as f64;
        // The figure's legend in rows under the title, entries left to right.
        let entry_w = |l: &Line| 36.0 + l.label.chars().count() as f64 * CHAR_W;
        let mut legend_rows: Vec<Vec<&Line>> = Vec::new();
        let mut used = f64::INFINITY;
        for l in self.legend.iter().filter(|l| !l.label.is_empty()) {
            if used + entry_w(l) > w - 16.0 {
                legend_rows.push(Vec::new());
                used = 0.0;
            }
            used += entry_w(l);
            if let Some(row) = legend_rows.last_mut() {
                row.push(l);
            }
        }
        let top = TITLE_H + ROW_H * legend_rows.len() as f64 + if legend_rows.is_empty() { 0.0 } else { 4.0 };
        let h = top + ph * rows as f64;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>"
        );
        // A long title shrinks to fit rather than run off the figure (bold glyphs ≈ 0.6 em).
        let chars = self.title.chars().count().max(1) as f64;
        let size = (0.95 * w / (0.6 * chars)).clamp(9.0, 16.0).floor();
        let _ = writeln!(
            s,
            "<text class=\"title\" x=\"{}\" y=\"23\" text-anchor=\"middle\" font-size=\"{size}\" font-weight=\"bold\">{}</text>",
            w / 2.0,
            escape(&self.title)
        );
        for (r, row) in legend_rows.iter().enumerate() {
            let width: f64 = row.iter().map(|l| entry_w(l)).sum();
            let mut x = (w - width) / 2.0;
            let y = TITLE_H + 8.0 + ROW_H * r as f64;
            s.push_str("<g class=\"figure-legend\">");
            for l in row {
                let dash = if l.dashed { " stroke-dasharray=\"6 3\"" } else { "" };
                let color = color_of(l, 0);
                let _ = write!(
                    s,
                    "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{color}\" stroke-width=\"{}\"{dash}/><text x=\"{:.1}\" y=\"{:.1}\">{}</text>",
                    x,
                    y - 4.0,
                    x + 22.0,
                    y - 4.0,
                    l.width.max(2.0),
                    x + 26.0,
                    y,
                    escape(&l.label)
                );
                x += entry_w(l);
            }
            s.push_str("</g>\n");
        }
        for (i, panel) in self.panels.iter().enumerate() {
            let (x, y) = ((i % cols) as f64 * pw, top + (i / cols) as f64 * ph);
            panel_svg(&mut s, panel, x, y, pw, ph);
        }
        s.push_str("</svg>\n");
        s
    }
}

/// How a legend entry is drawn.
enum Glyph {
    Band(String),
    Line { color: String, dashed: bool, width: f64 },
    Dot,
}

/// The axes of a panel over the plot area `(l, r, t, b)`.
fn axes(p: &Panel, (x0, x1): (f64, f64), (y0, y1): (f64, f64), (l, r, t, b): (f64, f64, f64, f64)) -> (Axis, Axis) {
    let (mut x0, mut x1, mut y0, mut y1) = (x0, x1, y0, y1);
    if p.equal_aspect && p.x_scale == Scale::Linear && p.y_scale == Scale::Linear {
        // The larger of the two units per pixel for both, each range widened about its centre.
        let u = ((x1 - x0) / (r - l)).max((y1 - y0) / (b - t));
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        (x0, x1) = (cx - u * (r - l) / 2.0, cx + u * (r - l) / 2.0);
        (y0, y1) = (cy - u * (b - t) / 2.0, cy + u * (b - t) / 2.0);
    }
    (
        Axis::new(p.x_scale, p.x_ticks, x0, x1, l, r),
        Axis::new(p.y_scale, p.y_ticks, y0, y1, b, t),
    )
}

/// Pixel runs of every line, and sample points of everything drawn (for the legend's place).
/// A line on screen: its runs of pixel points between gaps.
type Runs = Vec<Vec<(f64, f64)>>;

fn drawn(p: &Panel, xa: &Axis, ya: &Axis, (l, r): (f64, f64)) -> (Vec<Runs>, Vec<(f64, f64)>) {
    let runs: Vec<Runs> = p
        .lines
        .iter()
        .map(|line| pixel_runs(&line.x, &line.y, xa, ya))
        .collect();
    let mut pts = Vec::new();
    for r in &runs {
        sample_runs(r, 3.0, &mut pts);
    }
    for (v, _) in &p.levels {
        if let Some(y) = ya.px(*v) {
            sample_runs(&[vec![(l, y), (r, y)]], 3.0, &mut pts);
        }
    }
    for band in &p.bands {
        for edge in [&band.lo, &band.hi] {
            sample_runs(&pixel_runs(&band.x, edge, xa, ya), 3.0, &mut pts);
        }
    }
    (runs, pts)
}

/// A band as filled polygons, one per stretch where both edges have a pixel.
fn band_svg(s: &mut String, band: &Band, xa: &Axis, ya: &Axis, (t, b): (f64, f64)) {
    let mut stretches: Vec<Vec<(f64, f64, f64)>> = vec![Vec::new()];
    for ((x, lo), hi) in band.x.iter().zip(&band.lo).zip(&band.hi) {
        match (xa.px(*x), ya.px(*lo), ya.px(*hi)) {
            (Some(x), Some(lo), Some(hi)) => {
                let clamp = |v: f64| v.clamp(t.min(b), t.max(b));
                if let Some(st) = stretches.last_mut() {
                    st.push((x, clamp(lo), clamp(hi)));
                }
            }
            _ => stretches.push(Vec::new()),
        }
    }
    for st in stretches.iter().filter(|st| st.len() >= 2) {
        let mut d = String::new();
        for (i, (x, _, hi)) in st.iter().enumerate() {
            d.push(if i == 0 { 'M' } else { 'L' });
            push_tenths(&mut d, *x);
            d.push(',');
            push_tenths(&mut d, *hi);
            d.push(' ');
        }
        for (x, lo, _) in st.iter().rev() {
            d.push('L');
            push_tenths(&mut d, *x);
            d.push(',');
            push_tenths(&mut d, *lo);
            d.push(' ');
        }
        let _ = writeln!(
            s,
            "<path class=\"band\" d=\"{}Z\" fill=\"{}\" fill-opacity=\"0.25\" stroke=\"none\"/>",
            d, band.color
        );
    }
}

fn panel_svg(s: &mut String, p: &Panel, ox: f64, oy: f64, pw: f64, ph: f64) {
    let (ml, mr, mt, mb) = MARGIN;
    let (l, mut r, t, b) = (ox + ml, ox + pw - mr, oy + mt, oy + ph - mb);
    let title_y = oy + mt - 9.0;
    let _ = writeln!(
        s,
        "<g class=\"panel\" data-x-scale=\"{}\" data-y-scale=\"{}\" data-equal-aspect=\"{}\">",
        scale_name(p.x_scale),
        scale_name(p.y_scale),
        p.equal_aspect
    );
    let pad = if p.equal_aspect { 0.04 } else { 0.0 };
    let xs = p.lines.iter().flat_map(|l| l.x.iter().copied());
    let xr = range(
        xs.chain(p.bands.iter().flat_map(|b| b.x.iter().copied())),
        p.x_scale,
        pad,
    );
    let ys = p
        .lines
        .iter()
        .flat_map(|l| l.y.iter().copied())
        .chain(p.levels.iter().map(|(v, _)| *v))
        .chain(p.bands.iter().flat_map(|b| b.lo.iter().chain(&b.hi).copied()));
    let yr = p.y_range.or_else(|| range(ys, p.y_scale, 0.05));
    let (Some((x0, x1)), Some((y0, y1))) = (xr, yr) else {
        title_svg(s, p, oy + mt - 9.0, (ox, pw));
        let _ = writeln!(
            s,
            "<rect class=\"plot-area empty\" x=\"{l}\" y=\"{t}\" width=\"{}\" height=\"{}\" fill=\"#f6f6f6\" stroke=\"#999\"/><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" fill=\"#666\">no data to show</text>\n</g>",
            r - l,
            b - t,
            (l + r) / 2.0,
            (t + b) / 2.0
        );
        return;
    };
    let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };

    let mut legend: Vec<(String, Glyph)> = Vec::new();
    for (k, (_, label)) in p.levels.iter().enumerate() {
        if !label.is_empty() {
            let color = ["#555", "#999"][k % 2].to_owned();
            legend.push((
                label.clone(),
                Glyph::Line {
                    color,
                    dashed: true,
                    width: 1.2,
                },
            ));
        }
    }
    for (k, line) in p.lines.iter().enumerate() {
        if !line.label.is_empty() {
            legend.push((
                line.label.clone(),
                Glyph::Line {
                    color: color_of(line, k),
                    dashed: line.dashed,
                    width: line.width,
                },
            ));
        }
    }
    for band in p.bands.iter().filter(|b| !b.label.is_empty()) {
        legend.push((band.label.clone(), Glyph::Band(band.color.clone())));
    }
    if p.lines.iter().any(|l| l.start) {
        legend.push(("start; arrow: direction".into(), Glyph::Dot));
    }
    let widest = legend.iter().map(|e| e.0.chars().count()).max().unwrap_or(0) as f64;
    let size = (36.0 + widest * CHAR_W, 8.0 + ROW_H * legend.len() as f64);

    // The legend inside where it covers nothing; else in a strip right of a narrower plot area
    // (when that leaves the plot most of its width); else where it covers least.
    // The legend inside where it covers nothing; else in a strip beside (right) or above a
    // smaller plot area, whichever leaves the plot more of its area.
    let mut t = t;
    let (mut xa, mut ya) = axes(p, (x0, x1), (y0, y1), (l, r, t, b));
    let (mut runs, pts) = drawn(p, &xa, &ya, (l, r));
    let mut place = None;
    if !legend.is_empty() {
        let (best, covered) = legend_spot(size, &pts, (l, r, t, b));
        place = Some(best);
        if covered > 0 {
            let (w, h) = (r - l, b - t);
            let right = (w - size.0 - 12.0).max(0.0) * h * f64::from(size.1 <= h);
            // Above, the strip may reach left over the ordinate's labels (a narrow print panel).
            let above = w * (h - size.1 - 8.0).max(0.0) * f64::from(size.0 <= pw - 8.0);
            if right >= above && right > 0.4 * w * h {
                r -= size.0 + 12.0;
                place = Some((r + 8.0, t));
            } else if above > 0.4 * w * h {
                place = Some(((r - size.0).max(ox + 4.0), t));
                t += size.1 + 8.0;
            }
            (xa, ya) = axes(p, (x0, x1), (y0, y1), (l, r, t, b));
            runs = drawn(p, &xa, &ya, (l, r)).0;
        }
    }

    title_svg(s, p, title_y, (ox, pw));
    ticks_svg(s, &xa, &ya, (l, r, t, b));
    let _ = writeln!(
        s,
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>",
        (l + r) / 2.0,
        b + 34.0,
        escape(&p.x_label)
    );
    let _ = writeln!(
        s,
        "<text transform=\"translate({:.1},{:.1}) rotate(-90)\" text-anchor=\"middle\">{}</text>",
        ox + 16.0,
        (t + b) / 2.0,
        escape(&p.y_label)
    );
    for band in &p.bands {
        band_svg(s, band, &xa, &ya, (t, b));
    }
    for (k, (v, _)) in p.levels.iter().enumerate() {
        if let Some(y) = ya.px(*v) {
            let color = ["#555", "#999"][k % 2];
            let _ = writeln!(
                s,
                "<line class=\"level\" x1=\"{l}\" y1=\"{y:.1}\" x2=\"{r}\" y2=\"{y:.1}\" stroke=\"{color}\" stroke-width=\"1.2\" stroke-dasharray=\"2 3\"/>"
            );
        }
    }
    for (k, (line, runs)) in p.lines.iter().zip(&runs).enumerate() {
        line_svg(s, line, &color_of(line, k), runs);
    }
    for (line, runs) in p.lines.iter().zip(&runs) {
        if line.start {
            start_svg(s, runs);
        }
    }
    let _ = writeln!(
        s,
        "<rect class=\"plot-area\" x=\"{l}\" y=\"{t}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"black\"/>",
        r - l,
        b - t
    );
    if let Some(at) = place {
        legend_svg(s, &legend, at, size);
    }
    s.push_str("</g>\n");
}

fn scale_name(s: Scale) -> &'static str {
    match s {
        Scale::Linear => "linear",
        Scale::Log => "log",
    }
}

fn color_of(line: &Line, k: usize) -> String {
    line.color.clone().unwrap_or_else(|| PALETTE[k % PALETTE.len()].into())
}

/// The panel's title centred over the panel at `ox`, `pw` px wide, shrunk to fit it (glyphs
/// ≈ 0.55 em) rather than run into the next panel's.
fn title_svg(s: &mut String, p: &Panel, y: f64, (ox, pw): (f64, f64)) {
    let (x, width) = (ox + pw / 2.0, pw - 8.0);
    let chars = p.title.chars().count().max(1) as f64;
    let size = (width / (0.55 * chars)).clamp(8.0, 13.0).floor();
    let _ = writeln!(
        s,
        "<text x=\"{x:.1}\" y=\"{y:.1}\" text-anchor=\"middle\" font-size=\"{size}\">{}</text>",
        escape(&p.title)
    );
}

fn ticks_svg(s: &mut String, xa: &Axis, ya: &Axis, (l, r, t, b): (f64, f64, f64, f64)) {
    let (xmaj, xmin) = xa.ticks();
    let (ymaj, ymin) = ya.ticks();
    for v in xmin {
        if let Some(x) = xa.px(v) {
            let _ = writeln!(
                s,
                "<line x1=\"{x:.1}\" y1=\"{t}\" x2=\"{x:.1}\" y2=\"{b}\" stroke=\"#f0f0f0\"/>"
            );
        }
    }
    for v in ymin {
        if let Some(y) = ya.px(v) {
            let _ = writeln!(
                s,
                "<line x1=\"{l}\" y1=\"{y:.1}\" x2=\"{r}\" y2=\"{y:.1}\" stroke=\"#f0f0f0\"/>"
            );
        }
    }
    // Labels at least a label's width apart: thin the ticks rather than overlap them.
    let widest = xmaj.iter().map(|v| xa.label(*v).chars().count()).max().unwrap_or(1) as f64;
    let step = (((widest + 2.0) * CHAR_W) / ((r - l) / xmaj.len().max(1) as f64))
        .ceil()
        .max(1.0) as usize;
    for (k, v) in xmaj.iter().enumerate() {
        if let Some(x) = xa.px(*v) {
            let _ = write!(
                s,
                "<line x1=\"{x:.1}\" y1=\"{t}\" x2=\"{x:.1}\" y2=\"{b}\" stroke=\"#ddd\"/>"
            );
            if k % step == 0 {
                let _ = write!(
                    s,
                    "<text class=\"tick x\" data-v=\"{v:e}\" x=\"{x:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>",
                    b + 16.0,
                    xa.label(*v)
                );
            }
            s.push('\n');
        }
    }
    let ystep = ((18.0 / ((b - t) / ymaj.len().max(1) as f64)).ceil().max(1.0)) as usize;
    for (k, v) in ymaj.iter().enumerate() {
        if let Some(y) = ya.px(*v) {
            let _ = write!(
                s,
                "<line x1=\"{l}\" y1=\"{y:.1}\" x2=\"{r}\" y2=\"{y:.1}\" stroke=\"#ddd\"/>"
            );
            if k % ystep == 0 {
                let _ = write!(
                    s,
                    "<text class=\"tick y\" data-v=\"{v:e}\" x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>",
                    l - 5.0,
                    y + 4.0,
                    ya.label(*v)
                );
            }
            s.push('\n');
        }
    }
}

fn line_svg(s: &mut String, line: &Line, color: &str, runs: &[Vec<(f64, f64)>]) {
    let mut d = String::new();
    for run in runs {
        for (i, (x, y)) in run.iter().enumerate() {
            d.push(if i == 0 { 'M' } else { 'L' });
            push_tenths(&mut d, *x);
            d.push(',');
            push_tenths(&mut d, *y);
            d.push(' ');
            if line.markers {
                let _ = write!(
                    s,
                    "<circle class=\"data\" cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"2.6\" fill=\"{color}\"/>"
                );
            }
        }
    }
    if d.is_empty() {
        return;
    }
    let dash = if line.dashed { " stroke-dasharray=\"6 3\"" } else { "" };
    let width = if line.width > 0.0 { line.width } else { 1.3 };
    let _ = writeln!(
        s,
        "<path class=\"data\" d=\"{}\" fill=\"none\" stroke=\"{color}\" stroke-width=\"{width}\" stroke-linejoin=\"round\"{dash}/>",
        d.trim_end()
    );
}

/// A dot at the first point and an arrow head a tenth of the way along the first run.
fn start_svg(s: &mut String, runs: &[Vec<(f64, f64)>]) {
    let Some(run) = runs.first().filter(|r| r.len() >= 2) else {
        return;
    };
    let (x, y) = run[0];
    let _ = writeln!(
        s,
        "<circle class=\"data start\" cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"4\" fill=\"black\"/>"
    );
    let total: f64 = run.windows(2).map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1)).sum();
    let mut along = 0.0;
    for w in run.windows(2) {
        let d = (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1);
        along += d;
        if along >= 0.1 * total && d > 0.0 {
            let (ux, uy) = ((w[1].0 - w[0].0) / d, (w[1].1 - w[0].1) / d);
            let (tx, ty) = w[1];
            let (bx, by) = (tx - 10.0 * ux, ty - 10.0 * uy);
            let _ = writeln!(
                s,
                "<path class=\"data arrow\" d=\"M{tx:.1},{ty:.1} L{:.1},{:.1} L{:.1},{:.1} Z\" fill=\"black\"/>",
                bx - 4.5 * uy,
                by + 4.5 * ux,
                bx + 4.5 * uy,
                by - 4.5 * ux
            );
            return;
        }
    }
}

/// The inside spot for a legend of `size` that covers the fewest of `pts`, and how many: a
/// corner of the plot area, or half-way down one side.
fn legend_spot((w, h): (f64, f64), pts: &[(f64, f64)], (l, r, t, b): (f64, f64, f64, f64)) -> ((f64, f64), usize) {
    let mid = (t + b - h) / 2.0;
    let spots = [
        (r - w - 6.0, t + 6.0),
        (l + 6.0, t + 6.0),
        (r - w - 6.0, b - h - 6.0),
        (l + 6.0, b - h - 6.0),
        (r - w - 6.0, mid),
        (l + 6.0, mid),
    ];
    // A margin of 2 px: a line grazing the box reads as under it.
    let covered = |(x, y): (f64, f64)| {
        pts.iter()
            .filter(|p| p.0 >= x - 2.0 && p.0 <= x + w + 2.0 && p.1 >= y - 2.0 && p.1 <= y + h + 2.0)
            .count()
    };
    spots
        .iter()
        .map(|c| (*c, covered(*c)))
        .min_by_key(|(_, n)| *n)
        .unwrap_or((spots[0], 0))
}

fn legend_svg(s: &mut String, entries: &[(String, Glyph)], (x, y): (f64, f64), (w, h): (f64, f64)) {
    let _ = writeln!(
        s,
        "<g class=\"legend\"><rect x=\"{x:.1}\" y=\"{y:.1}\" width=\"{w:.1}\" height=\"{h:.1}\" fill=\"white\" fill-opacity=\"0.88\" stroke=\"#bbb\"/>"
    );
    for (k, (label, glyph)) in entries.iter().enumerate() {
        let ly = y + 13.0 + ROW_H * k as f64;
        match glyph {
            Glyph::Line { color, dashed, width } => {
                let dash = if *dashed { " stroke-dasharray=\"6 3\"" } else { "" };
                let _ = write!(
                    s,
                    "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{color}\" stroke-width=\"{}\"{dash}/>",
                    x + 6.0,
                    ly - 4.0,
                    x + 28.0,
                    ly - 4.0,
                    width.max(2.0)
                );
            }
            Glyph::Band(color) => {
                let _ = write!(
                    s,
                    "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"22\" height=\"10\" fill=\"{color}\" fill-opacity=\"0.25\"/>",
                    x + 6.0,
                    ly - 9.0
                );
            }
            Glyph::Dot => {
                let _ = write!(
                    s,
                    "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"4\" fill=\"black\"/>",
                    x + 17.0,
                    ly - 4.0
                );
            }
        }
        let _ = writeln!(s, "<text x=\"{:.1}\" y=\"{ly:.1}\">{}</text>", x + 32.0, escape(label));
    }
    s.push_str("</g>\n");
}

/// One line per series in a single panel, 800 × 416 px: the common case.
pub fn line_plot(title: &str, x_label: &str, y_label: &str, lines: Vec<Line>) -> String {
    let panel = Panel {
        lines,
        ..Panel::new("", x_label, y_label)
    };
    Figure::new(title, 1, (800.0, 416.0), vec![panel]).to_svg()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (x, y, w, h) of the legend box of the `i`-th panel.
    fn legend_box(svg: &str, i: usize) -> (f64, f64, f64, f64) {
        let g = svg.split("<g class=\"legend\"><rect ").nth(i + 1).unwrap();
        let attr = |n: &str| -> f64 {
            let a = g.split(&format!("{n}=\"")).nth(1).unwrap();
            a[..a.find('"').unwrap()].parse().unwrap()
        };
        (attr("x"), attr("y"), attr("width"), attr("height"))
    }

    /// Every vertex of every data path.
    fn vertices(svg: &str) -> Vec<(f64, f64)> {
        svg.split("<path class=\"data\" d=\"")
            .skip(1)
            .flat_map(|p| {
                let d = &p[..p.find('"').unwrap()];
                d.split(['M', 'L', ' '])
                    .filter(|c| !c.is_empty())
                    .map(|c| {
                        let (x, y) = c.split_once(',').unwrap();
                        (x.parse().unwrap(), y.parse().unwrap())
                    })
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    #[test]
    fn a_log_axis_skips_what_it_cannot_show() {
        let p = Panel::new("p", "f (Hz)", "|G| (-)")
            .scales(Scale::Log, Scale::Log)
            .line(Line::new("g", vec![0.0, 1.0, 10.0, 100.0], vec![1.0, 1.0, -1.0, 0.01]));
        let svg = Figure::new("t", 1, (600.0, 400.0), vec![p]).to_svg();
        // f = 0 and the negative value are gaps: two runs of one point each.
        let path = svg.split("<path class=\"data\" d=\"").nth(1).unwrap();
        let d = &path[..path.find('"').unwrap()];
        assert_eq!(d.matches('M').count(), 2, "{d}");
        assert!(!d.contains('L'), "{d}");
        assert!(!svg.contains("NaN") && !svg.contains("inf"));
    }

    #[test]
    fn a_figure_has_every_panel_its_labels_and_legends() {
        let x = vec![0.0, 1.0, 2.0];
        let a = Panel::new("A <1>", "time (s)", "error (µm)")
            .line(Line::new("a", x.clone(), vec![1.0, 2.0, f64::NAN]))
            .line(Line::new("b", x.clone(), vec![0.0, 1.0, 0.5]).dashed())
            .level(0.95, "threshold");
        let b = Panel::new("B", "f (Hz)", "|x| (-)");
        assert!(!b.has_data());
        let svg = Figure::new("T & co", 2, (400.0, 300.0), vec![a, b]).to_svg();
        assert!(svg.contains("A &lt;1&gt;") && svg.contains("T &amp; co") && svg.contains("error (µm)"));
        assert_eq!(svg.matches("<path class=\"data\"").count(), 2);
        assert!(svg.contains("threshold") && svg.contains("stroke-dasharray=\"6 3\""));
        // The empty panel says so instead of drawing nothing.
        assert!(svg.contains("no data to show"));
        assert!(svg.contains("width=\"800\" height=\"334\""));
    }

    #[test]
    fn the_legend_never_covers_data() {
        // A loop through every corner and both side middles: no inside spot is free, so the
        // legend moves to a strip beside a narrower plot area.
        let n = 400;
        let (x, y): (Vec<f64>, Vec<f64>) = (0..=n)
            .map(|i| {
                let a = i as f64 / n as f64 * std::f64::consts::TAU;
                (
                    a.cos().signum() * a.cos().abs().powf(0.2),
                    a.sin().signum() * a.sin().abs().powf(0.2),
                )
            })
            .unzip();
        let p = Panel::new("square-ish loop", "X (mm)", "Y (mm)")
            .line(Line::new("reference", x.clone(), y.clone()).color("#888"))
            .line(Line::new(
                "k = 0",
                x.iter().map(|v| 0.9 * v).collect(),
                y.iter().map(|v| 0.9 * v).collect(),
            ))
            .level(0.0, "zero");
        let svg = Figure::new("t", 1, (700.0, 500.0), vec![p]).to_svg();
        let (lx, ly, w, h) = legend_box(&svg, 0);
        let hidden = vertices(&svg)
            .into_iter()
            .filter(|p| p.0 >= lx && p.0 <= lx + w && p.1 >= ly && p.1 <= ly + h)
            .count();
        assert_eq!(hidden, 0, "legend at {lx} {ly} {w} {h}");
        // Outside the plot area, which shrank to make room.
        let area = svg.split("<rect class=\"plot-area\" ").nth(1).unwrap();
        let attr = |n: &str| -> f64 {
            area.split(&format!(" {n}=\""))
                .nth(1)
                .unwrap()
                .split('"')
                .next()
                .unwrap()
                .parse()
                .unwrap()
        };
        let (ax, ay, aw, ah) = (attr("x"), attr("y"), attr("width"), attr("height"));
        let apart = lx >= ax + aw || lx + w <= ax || ly >= ay + ah || ly + h <= ay;
        assert!(apart, "legend {lx} {ly} {w} {h} on the plot area {ax} {ay} {aw} {ah}");
    }

    #[test]
    fn an_equal_aspect_panel_draws_a_circle_round() {
        let (x, y): (Vec<f64>, Vec<f64>) = (0..=200)
            .map(|i| {
                let a = i as f64 / 200.0 * std::f64::consts::TAU;
                (300.0 + 20.0 * a.cos(), 5.0 + 20.0 * a.sin())
            })
            .unzip();
        for size in [(800.0, 300.0), (300.0, 800.0)] {
            let p = Panel::new("circle", "X (mm)", "Y (mm)")
                .line(Line::new("", x.clone(), y.clone()))
                .equal_aspect();
            let svg = Figure::new("t", 1, size, vec![p]).to_svg();
            let v = vertices(&svg);
            let (x0, x1) = v
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
            let (y0, y1) = v
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
            assert!(
                ((x1 - x0) / (y1 - y0) - 1.0).abs() < 0.01,
                "{size:?}: {} × {}",
                x1 - x0,
                y1 - y0
            );
            assert!(svg.contains("data-equal-aspect=\"true\""));
        }
    }

    #[test]
    fn a_path_shows_where_it_starts_and_which_way_it_runs() {
        // Counter-clockwise from (1, 0): the arrow points up (−y on screen) and left.
        let (x, y): (Vec<f64>, Vec<f64>) = (0..=100)
            .map(|i| {
                let a = i as f64 / 100.0 * std::f64::consts::TAU;
                (a.cos(), a.sin())
            })
            .unzip();
        let p = Panel::new("p", "X", "Y")
            .line(Line::new("path", x, y).start())
            .equal_aspect();
        let svg = Figure::new("t", 1, (500.0, 500.0), vec![p]).to_svg();
        assert_eq!(svg.matches("class=\"data start\"").count(), 1);
        let arrow = svg.split("class=\"data arrow\" d=\"M").nth(1).unwrap();
        let tip: Vec<f64> = arrow
            .split(' ')
            .next()
            .unwrap()
            .split(',')
            .map(|v| v.parse().unwrap())
            .collect();
        let start = svg.split("class=\"data start\" cx=\"").nth(1).unwrap();
        let sx: f64 = start.split('"').next().unwrap().parse().unwrap();
        let sy: f64 = start
            .split("cy=\"")
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!(tip[1] < sy && tip[0] < sx, "tip {tip:?}, start {sx} {sy}");
        assert!(svg.contains("start; arrow: direction"));
    }

    #[test]
    fn a_band_fills_between_its_edges_and_its_range_is_shown() {
        let x: Vec<f64> = (0..5).map(f64::from).collect();
        let p = Panel::new("spread", "k", "e (%)")
            .band(
                "range",
                x.clone(),
                (vec![1.0; 5], vec![3.0, 3.0, f64::NAN, 3.0, 3.0]),
                "#888",
            )
            .line(Line::new("median", x, vec![2.0; 5]));
        let svg = Figure::new("t", 1, (600.0, 400.0), vec![p]).to_svg();
        // The gap at k = 2 splits the band in two polygons; the range reaches the edges.
        assert_eq!(svg.matches("class=\"band\"").count(), 2);
        let ticks: Vec<f64> = svg
            .split("class=\"tick y\" data-v=\"")
            .skip(1)
            .map(|t| t.split('"').next().unwrap().parse().unwrap())
            .collect();
        assert!(
            ticks.first().unwrap() <= &1.0 && ticks.last().unwrap() >= &3.0,
            "{ticks:?}"
        );
        assert!(svg.contains(">range</text>"));
    }

    #[test]
    fn print_layout_is_a_column_or_the_page_wide() {
        let p = || Panel::new("p", "x", "y").line(Line::new("", vec![0.0, 1.0], vec![0.0, 1.0]));
        let one = Figure::new("t", 1, (800.0, 400.0), vec![p()]);
        assert_eq!(one.print_width(), PrintWidth::OneColumn);
        assert!(
            one.to_print_svg()
                .contains(&format!("width=\"{}\"", 3.5 * PRINT_PX_PER_INCH))
        );
        let two = Figure::new("t", 2, (560.0, 400.0), vec![p(), p()]);
        assert_eq!(two.print_width(), PrintWidth::TwoColumn);
        assert!(
            two.to_print_svg()
                .contains(&format!("width=\"{}\"", 7.0 * PRINT_PX_PER_INCH))
        );
    }
}
