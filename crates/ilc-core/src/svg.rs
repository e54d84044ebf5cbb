//! SVG figures: a grid of line-plot panels on linear or log axes, with "nice" ticks, labels
//! with units, reference levels and a legend placed where it hides the least data. Text is SVG
//! `<text>`, rendered by the viewer, so no font ships with the figures.

use std::fmt::Write;

/// How an axis maps values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scale {
    /// Linear.
    #[default]
    Linear,
    /// Base-10 logarithmic; values ≤ 0 are gaps in the line.
    Log,
}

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
    /// The lines, drawn in order.
    pub lines: Vec<Line>,
    /// Horizontal reference levels (value, legend label), drawn dashed grey.
    pub levels: Vec<(f64, String)>,
    /// Fixed ordinate range (None: the data's, padded).
    pub y_range: Option<(f64, f64)>,
    /// Abscissa ticks at whole numbers only (an iteration axis).
    pub integer_x: bool,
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

    /// The same panel with a horizontal reference level.
    pub fn level(mut self, value: f64, label: impl Into<String>) -> Self {
        self.levels.push((value, label.into()));
        self
    }

    /// The same panel with abscissa ticks at whole numbers only.
    pub fn integer_x(mut self) -> Self {
        self.integer_x = true;
        self
    }

    /// The same panel with a fixed ordinate range.
    pub fn y_range(mut self, lo: f64, hi: f64) -> Self {
        self.y_range = Some((lo, hi));
        self
    }
}

/// Panels in a grid (row by row) under one title: one SVG document.
#[derive(Debug, Clone)]
pub struct Figure {
    /// Title over all panels.
    pub title: String,
    /// Panels per row.
    pub columns: usize,
    /// Size of one panel, px (width, height).
    pub panel_size: (f64, f64),
    /// The panels.
    pub panels: Vec<Panel>,
}

/// Colours of lines without one: distinguishable, and readable on white.
pub const PALETTE: [&str; 8] = [
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf",
];

/// A colour on a perceptually ordered ramp (viridis' anchors, dark violet → yellow-green) for
/// `t` in [0, 1]: lines coloured by iteration read from early (dark) to late (light).
pub fn ramp(t: f64) -> String {
    const ANCHORS: [(f64, f64, f64); 6] = [
        (68.0, 1.0, 84.0),
        (65.0, 68.0, 135.0),
        (42.0, 120.0, 142.0),
        (34.0, 168.0, 132.0),
        (122.0, 209.0, 81.0),
        (200.0, 215.0, 40.0),
    ];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let s = t * (ANCHORS.len() - 1) as f64;
    let i = (s.floor() as usize).min(ANCHORS.len() - 2);
    let f = s - i as f64;
    let (a, b) = (ANCHORS[i], ANCHORS[i + 1]);
    let mix = |p: f64, q: f64| (p + f * (q - p)).round() as u8;
    format!("#{:02x}{:02x}{:02x}", mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

const MARGIN: (f64, f64, f64, f64) = (72.0, 16.0, 30.0, 46.0); // left, right, top, bottom
const TITLE_H: f64 = 34.0;
const CHAR_W: f64 = 7.2; // mean advance of a 12 px sans-serif glyph, for layout only

/// Linear tick positions covering `[lo, hi]` at a 1-2-5 step, about `target` of them.
fn linear_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    let span = (hi - lo).max(f64::MIN_POSITIVE);
    let raw = span / target as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// Labelled and unlabelled (minor) ticks of a log axis over `[lo, hi]` (both > 0): decades,
/// every other decade on wide ranges, 2 and 5 labelled too within two decades.
fn log_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    let (a, b) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let decades = b - a;
    let stride = (decades / 7 + 1).max(1);
    let mut major = Vec::new();
    let mut minor = Vec::new();
    for e in a..=b {
        // 10^e correctly rounded (10^|e| is exact up to 10^22, and one division rounds once).
        let d = if e >= 0 { 10f64.powi(e) } else { 1.0 / 10f64.powi(-e) };
        if (e - a) % stride == 0 {
            major.push(d);
        } else {
            minor.push(d);
        }
        for m in 2..10 {
            let v = m as f64 * d;
            if decades <= 2 && (m == 2 || m == 5) {
                major.push(v);
            } else if decades <= 6 {
                minor.push(v);
            }
        }
    }
    let inside = |v: &f64| *v >= lo * (1.0 - 1e-9) && *v <= hi * (1.0 + 1e-9);
    (
        major.into_iter().filter(inside).collect(),
        minor.into_iter().filter(inside).collect(),
    )
}

/// `v` with one decimal, as `{v:.1}` writes it, by integer formatting: a path holds tens of
/// thousands of coordinates, and float formatting was most of a page's cost.
fn push_tenths(s: &mut String, v: f64) {
    let n = (v * 10.0).round();
    if !n.is_finite() || n.abs() > 1e15 {
        let _ = write!(s, "{v:.1}");
        return;
    }
    let n = n as i64;
    if n < 0 {
        s.push('-');
    }
    let a = n.unsigned_abs();
    let mut digits = [0u8; 20];
    let (mut i, mut q) = (digits.len(), a / 10);
    loop {
        i -= 1;
        digits[i] = b'0' + (q % 10) as u8;
        q /= 10;
        if q == 0 {
            break;
        }
    }
    s.extend(digits[i..].iter().map(|d| *d as char));
    s.push('.');
    s.push((b'0' + (a % 10) as u8) as char);
}

/// `s` safe as XML / HTML text or attribute value (`&`, `<`, `>`, `"`).
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn fmt_linear(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

/// `10⁻³`-style labels for decades, plain numbers otherwise.
fn fmt_log(v: f64) -> String {
    let e = v.log10().round();
    if (v / 10f64.powf(e) - 1.0).abs() > 1e-9 {
        return if (1e-3..1e4).contains(&v) {
            fmt_linear(v)
        } else {
            format!("{v:.0e}")
        };
    }
    if (0.0..=3.0).contains(&e) {
        return fmt_linear(v);
    }
    const SUP: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::from("10");
    if e < 0.0 {
        s.push('⁻');
    }
    for c in format!("{}", e.abs() as i64).chars() {
        s.push(SUP[c.to_digit(10).unwrap_or(0) as usize]);
    }
    s
}

/// One axis: data range → pixels.
#[derive(Clone, Copy)]
struct Axis {
    scale: Scale,
    lo: f64,
    hi: f64,
    p0: f64,
    p1: f64,
    /// `value(lo)` and pixels per unit of `value`: computed once, not per point.
    origin: f64,
    gain: f64,
}

impl Axis {
    fn new(scale: Scale, lo: f64, hi: f64, p0: f64, p1: f64) -> Self {
        let mut a = Self {
            scale,
            lo,
            hi,
            p0,
            p1,
            origin: 0.0,
            gain: 0.0,
        };
        let (va, vb) = (a.value(lo), a.value(hi));
        a.origin = va;
        a.gain = (p1 - p0) / (vb - va);
        a
    }
    fn value(&self, v: f64) -> f64 {
        match self.scale {
            Scale::Linear => v,
            Scale::Log => v.log10(),
        }
    }
    /// Pixel of `v`, or None where the scale has no place for it.
    fn px(&self, v: f64) -> Option<f64> {
        if !v.is_finite() || (self.scale == Scale::Log && v <= 0.0) {
            return None;
        }
        Some(self.p0 + (self.value(v) - self.origin) * self.gain)
    }
    fn ticks(&self) -> (Vec<f64>, Vec<f64>) {
        match self.scale {
            Scale::Linear => {
                let n = (((self.p1 - self.p0).abs() / 55.0).round() as usize).clamp(4, 10);
                let mut t = linear_ticks(self.lo, self.hi, n);
                // A 1-2-5 step can leave a short axis one tick: ask for a finer one.
                if t.len() < 3 {
                    t = linear_ticks(self.lo, self.hi, 2 * n);
                }
                (t, Vec::new())
            }
            Scale::Log => log_ticks(self.lo, self.hi),
        }
    }
    fn label(&self, v: f64) -> String {
        match self.scale {
            Scale::Linear => fmt_linear(v),
            Scale::Log => fmt_log(v),
        }
    }
}

/// The range of the values a scale can show, padded by `pad` of its span (in log space for a
/// log scale); None without any.
fn range(values: impl Iterator<Item = f64>, scale: Scale, pad: f64) -> Option<(f64, f64)> {
    let ok = |v: &f64| v.is_finite() && (scale == Scale::Linear || *v > 0.0);
    let (lo, hi) = values
        .filter(ok)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return None;
    }
    Some(match scale {
        Scale::Linear => {
            let (lo, hi) = if hi - lo < 1e-300 {
                (lo - 1.0, hi + 1.0)
            } else {
                (lo, hi)
            };
            let p = pad * (hi - lo);
            (lo - p, hi + p)
        }
        Scale::Log => {
            let (a, b) = (lo.log10(), hi.log10());
            let (a, b) = if b - a < 1e-12 { (a - 0.5, b + 0.5) } else { (a, b) };
            let p = pad * (b - a);
            (10f64.powf(a - p), 10f64.powf(b + p))
        }
    })
}

/// Pixel points of one line, split at gaps, thinned to what a screen shows: where x only grows
/// (a time series), each pixel column keeps its first, lowest, highest and last point, so the
/// drawn envelope is exact; elsewhere (a path) a point closer than 0.4 px to the last kept is
/// dropped.
fn pixel_runs(line: &Line, xa: &Axis, ya: &Axis) -> Vec<Vec<(f64, f64)>> {
    let area = (xa.p0.min(xa.p1), xa.p0.max(xa.p1), ya.p0.min(ya.p1), ya.p0.max(ya.p1));
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut run: Vec<(f64, f64)> = Vec::new();
    let mut prev: Option<(f64, f64)> = None;
    for (x, y) in line.x.iter().zip(&line.y) {
        let Some(p) = xa.px(*x).zip(ya.px(*y)) else {
            prev = None;
            continue;
        };
        match prev {
            // A lone point (the first of a run) is kept where the area holds it.
            None if inside(p, area) => {
                if !run.is_empty() {
                    runs.push(std::mem::take(&mut run));
                }
                run.push(p);
            }
            None => {}
            Some(q) => match clip((q, p), area) {
                Some((a, b)) => {
                    if run.last() != Some(&a) {
                        if !run.is_empty() {
                            runs.push(std::mem::take(&mut run));
                        }
                        run.push(a);
                    }
                    run.push(b);
                }
                None => {
                    if !run.is_empty() {
                        runs.push(std::mem::take(&mut run));
                    }
                }
            },
        }
        prev = Some(p);
    }
    if !run.is_empty() {
        runs.push(run);
    }
    let monotone = runs.iter().all(|r| r.windows(2).all(|w| w[1].0 >= w[0].0));
    runs.into_iter()
        .map(|r| if monotone { thin_columns(&r) } else { thin_distance(&r) })
        .collect()
}

fn inside(p: (f64, f64), (x0, x1, y0, y1): (f64, f64, f64, f64)) -> bool {
    p.0 >= x0 && p.0 <= x1 && p.1 >= y0 && p.1 <= y1
}

/// The part of segment `a → b` inside the rectangle (Liang–Barsky), or None. Lines are clipped
/// here rather than by an SVG clip: a clip path needs an id, and ids collide when figures are
/// inlined side by side into one page (a nested `<svg>` clips too, at a renderer's layer cost).
fn clip((a, b): ((f64, f64), (f64, f64)), (x0, x1, y0, y1): (f64, f64, f64, f64)) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-dx, a.0 - x0), (dx, x1 - a.0), (-dy, a.1 - y0), (dy, y1 - a.1)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| {
        if t == 0.0 {
            a
        } else if t == 1.0 {
            b
        } else {
            (a.0 + t * dx, a.1 + t * dy)
        }
    };
    Some((at(t0), at(t1)))
}

fn thin_columns(r: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(r.len().min(4096));
    let mut i = 0;
    while i < r.len() {
        let col = r[i].0.floor();
        let mut j = i;
        let (mut lo, mut hi) = (i, i);
        while j < r.len() && r[j].0.floor() == col {
            if r[j].1 < r[lo].1 {
                lo = j;
            }
            if r[j].1 > r[hi].1 {
                hi = j;
            }
            j += 1;
        }
        let mut keep = [i, lo, hi, j - 1];
        keep.sort_unstable();
        let mut last = usize::MAX;
        for k in keep {
            if k != last {
                out.push(r[k]);
                last = k;
            }
        }
        i = j;
    }
    out
}

fn thin_distance(r: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(r.len().min(4096));
    for (k, p) in r.iter().enumerate() {
        let far = out
            .last()
            .is_none_or(|q| (p.0 - q.0).abs() > 0.4 || (p.1 - q.1).abs() > 0.4);
        if far || k + 1 == r.len() {
            out.push(*p);
        }
    }
    out
}

impl Figure {
    /// A figure of `panels`, `columns` to a row, each `panel_size` px.
    pub fn new(title: impl Into<String>, columns: usize, panel_size: (f64, f64), panels: Vec<Panel>) -> Self {
        Self {
            title: title.into(),
            columns: columns.max(1),
            panel_size,
            panels,
        }
    }

    /// The SVG document.
    pub fn to_svg(&self) -> String {
        let cols = self.columns.min(self.panels.len().max(1));
        let rows = self.panels.len().div_ceil(cols).max(1);
        let (pw, ph) = self.panel_size;
        let (w, h) = (pw * cols as f64, TITLE_H + ph * rows as f64);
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
            "<text x=\"{}\" y=\"23\" text-anchor=\"middle\" font-size=\"{size}\" font-weight=\"bold\">{}</text>",
            w / 2.0,
            escape(&self.title)
        );
        for (i, panel) in self.panels.iter().enumerate() {
            let (x, y) = ((i % cols) as f64 * pw, TITLE_H + (i / cols) as f64 * ph);
            panel_svg(&mut s, panel, x, y, pw, ph);
        }
        s.push_str("</svg>\n");
        s
    }
}

fn panel_svg(s: &mut String, p: &Panel, ox: f64, oy: f64, pw: f64, ph: f64) {
    let (ml, mr, mt, mb) = MARGIN;
    let (l, r, t, b) = (ox + ml, ox + pw - mr, oy + mt, oy + ph - mb);
    let _ = writeln!(
        s,
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" font-size=\"13\">{}</text>",
        (l + r) / 2.0,
        oy + mt - 9.0,
        escape(&p.title)
    );
    let xr = range(p.lines.iter().flat_map(|l| l.x.iter().copied()), p.x_scale, 0.0);
    let ys = p
        .lines
        .iter()
        .flat_map(|l| l.y.iter().copied())
        .chain(p.levels.iter().map(|(v, _)| *v));
    let yr = p.y_range.or_else(|| range(ys, p.y_scale, 0.05));
    let (Some((x0, x1)), Some((y0, y1))) = (xr, yr) else {
        let _ = writeln!(
            s,
            "<rect x=\"{l}\" y=\"{t}\" width=\"{}\" height=\"{}\" fill=\"#f6f6f6\" stroke=\"#999\"/><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" fill=\"#666\">no data to show</text>",
            r - l,
            b - t,
            (l + r) / 2.0,
            (t + b) / 2.0
        );
        return;
    };
    let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
    let xa = Axis::new(p.x_scale, x0, x1, l, r);
    let ya = Axis::new(p.y_scale, y0, y1, b, t);
    let (mut xmaj, xmin) = xa.ticks();
    if p.integer_x && p.x_scale == Scale::Linear {
        xmaj.retain(|v| v.fract() == 0.0);
        if xmaj.len() < 2 {
            xmaj = (x0.ceil() as i64..=x1.floor() as i64).map(|v| v as f64).collect();
        }
    }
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
                    "<text x=\"{x:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>",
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
                    "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>",
                    l - 5.0,
                    y + 4.0,
                    ya.label(*v)
                );
            }
            s.push('\n');
        }
    }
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
    let mut legend: Vec<(String, String, bool)> = Vec::new();
    let mut drawn: Vec<(f64, f64)> = Vec::new();
    for (k, (v, label)) in p.levels.iter().enumerate() {
        if let Some(y) = ya.px(*v) {
            let color = ["#555", "#999"][k % 2];
            let _ = writeln!(
                s,
                "<line x1=\"{l}\" y1=\"{y:.1}\" x2=\"{r}\" y2=\"{y:.1}\" stroke=\"{color}\" stroke-width=\"1.2\" stroke-dasharray=\"2 3\"/>"
            );
            if !label.is_empty() {
                legend.push((label.clone(), color.into(), true));
            }
        }
    }
    for (k, line) in p.lines.iter().enumerate() {
        let color = line.color.clone().unwrap_or_else(|| PALETTE[k % PALETTE.len()].into());
        let mut d = String::new();
        for run in pixel_runs(line, &xa, &ya) {
            for (i, (x, y)) in run.iter().enumerate() {
                d.push(if i == 0 { 'M' } else { 'L' });
                push_tenths(&mut d, *x);
                d.push(',');
                push_tenths(&mut d, *y);
                d.push(' ');
                if line.markers {
                    let _ = write!(s, "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"2.6\" fill=\"{color}\"/>");
                }
            }
            // What the legend would hide: the vertices and points every 4 px along long segments.
            for w in run.windows(2) {
                let (p, q) = (w[0], w[1]);
                let d2 = (q.0 - p.0).powi(2) + (q.1 - p.1).powi(2);
                let n = if d2 <= 16.0 {
                    1
                } else {
                    (d2.sqrt() / 4.0).ceil() as usize
                };
                drawn.extend((0..n).map(|i| {
                    let f = i as f64 / n as f64;
                    (p.0 + f * (q.0 - p.0), p.1 + f * (q.1 - p.1))
                }));
            }
            drawn.extend(run.last());
        }
        let dash = if line.dashed { " stroke-dasharray=\"6 3\"" } else { "" };
        let width = if line.width > 0.0 { line.width } else { 1.3 };
        let _ = writeln!(
            s,
            "<path d=\"{}\" fill=\"none\" stroke=\"{color}\" stroke-width=\"{width}\" stroke-linejoin=\"round\"{dash}/>",
            d.trim_end()
        );
        if !line.label.is_empty() {
            legend.push((line.label.clone(), color, line.dashed));
        }
    }
    let _ = writeln!(
        s,
        "<rect x=\"{l}\" y=\"{t}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"black\"/>",
        r - l,
        b - t
    );
    legend_svg(s, &legend, &drawn, (l, r, t, b));
}

/// The legend where it covers the fewest drawn points: a corner of the plot area, or half-way
/// down one side.
fn legend_svg(s: &mut String, entries: &[(String, String, bool)], drawn: &[(f64, f64)], area: (f64, f64, f64, f64)) {
    if entries.is_empty() {
        return;
    }
    let (l, r, t, b) = area;
    let widest = entries.iter().map(|e| e.0.chars().count()).max().unwrap_or(0) as f64;
    let (w, h) = (36.0 + widest * CHAR_W, 8.0 + 17.0 * entries.len() as f64);
    let mid = (t + b - h) / 2.0;
    let corners = [
        (r - w - 6.0, t + 6.0),
        (l + 6.0, t + 6.0),
        (r - w - 6.0, b - h - 6.0),
        (l + 6.0, b - h - 6.0),
        (r - w - 6.0, mid),
        (l + 6.0, mid),
    ];
    let covered = |(x, y): (f64, f64)| {
        drawn
            .iter()
            .filter(|p| p.0 >= x && p.0 <= x + w && p.1 >= y && p.1 <= y + h)
            .count()
    };
    let (x, y) = corners
        .iter()
        .copied()
        .min_by_key(|c| covered(*c))
        .unwrap_or(corners[0]);
    let _ = writeln!(
        s,
        "<rect x=\"{x:.1}\" y=\"{y:.1}\" width=\"{w:.1}\" height=\"{h:.1}\" fill=\"white\" fill-opacity=\"0.88\" stroke=\"#bbb\"/>"
    );
    for (k, (label, color, dashed)) in entries.iter().enumerate() {
        let ly = y + 13.0 + 17.0 * k as f64;
        let dash = if *dashed { " stroke-dasharray=\"6 3\"" } else { "" };
        let _ = writeln!(
            s,
            "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{color}\" stroke-width=\"2\"{dash}/><text x=\"{:.1}\" y=\"{:.1}\">{}</text>",
            x + 6.0,
            ly - 4.0,
            x + 28.0,
            ly - 4.0,
            x + 32.0,
            ly,
            escape(label)
        );
    }
}

/// One line per series in a single panel, 800 × 450 px: the common case.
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

    #[test]
    fn linear_ticks_are_round_and_cover_the_range() {
        assert_eq!(linear_ticks(0.0, 6.0, 6), vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let t = linear_ticks(-0.23, 0.31, 6);
        assert!(t.iter().all(|v| (v * 10.0 - (v * 10.0).round()).abs() < 1e-9), "{t:?}");
        assert!(t[0] >= -0.23 && *t.last().unwrap() <= 0.31 && t.len() >= 4, "{t:?}");
    }

    #[test]
    fn log_ticks_are_decades_with_superscript_labels() {
        let (major, minor) = log_ticks(3e-4, 2.0);
        assert_eq!(major, vec![1e-3, 1e-2, 1e-1, 1.0]);
        let has = |v: f64| minor.iter().any(|m| (m / v - 1.0).abs() < 1e-12);
        assert!(has(5e-4) && has(3e-3) && has(2.0) && !has(2e-4), "{minor:?}");
        assert_eq!(fmt_log(1e-3), "10⁻³");
        assert_eq!(fmt_log(1e5), "10⁵");
        assert_eq!(fmt_log(10.0), "10");
        assert_eq!(fmt_log(20.0), "20");
        // Within two decades the 2s and 5s carry labels.
        assert_eq!(log_ticks(1.5, 9.0).0, vec![2.0, 5.0]);
        // Eighteen decades: every third labelled, no minor per-digit ticks.
        let (major, minor) = log_ticks(1e-12, 1e6);
        assert_eq!(major.len(), 7);
        assert!(minor.iter().all(|v| (v.log10() - v.log10().round()).abs() < 1e-12));
    }

    #[test]
    fn a_log_axis_skips_what_it_cannot_show() {
        let p = Panel::new("p", "f (Hz)", "|G| (-)")
            .scales(Scale::Log, Scale::Log)
            .line(Line::new("g", vec![0.0, 1.0, 10.0, 100.0], vec![1.0, 1.0, -1.0, 0.01]));
        let svg = Figure::new("t", 1, (600.0, 400.0), vec![p]).to_svg();
        // f = 0 and the negative value are gaps: two runs of one point each.
        let path = svg.split("<path d=\"").nth(1).unwrap();
        let d = &path[..path.find('"').unwrap()];
        assert_eq!(d.matches('M').count(), 2, "{d}");
        assert!(!d.contains('L'), "{d}");
        assert!(!svg.contains("NaN") && !svg.contains("inf"));
    }

    #[test]
    fn thinning_keeps_each_columns_extremes() {
        // 10 000 samples of a sawtooth over 200 px: the thinned line keeps every peak.
        let x: Vec<f64> = (0..10_000).map(|i| i as f64).collect();
        let y: Vec<f64> = (0..10_000).map(|i| (i % 50) as f64).collect();
        let xa = Axis::new(Scale::Linear, 0.0, 9_999.0, 0.0, 200.0);
        let ya = Axis::new(Scale::Linear, 0.0, 49.0, 100.0, 0.0);
        let runs = pixel_runs(&Line::new("", x, y), &xa, &ya);
        let pts = &runs[0];
        assert!(pts.len() <= 4 * 201, "{}", pts.len());
        let top = pts.iter().filter(|p| p.1 < 1e-9).count();
        let bottom = pts.iter().filter(|p| (p.1 - 100.0).abs() < 1e-9).count();
        assert!(top >= 190 && bottom >= 190, "{top} {bottom}");
    }

    #[test]
    fn a_figure_has_every_panel_its_labels_and_legends() {
        let x = vec![0.0, 1.0, 2.0];
        let a = Panel::new("A <1>", "time (s)", "error (µm)")
            .line(Line::new("a", x.clone(), vec![1.0, 2.0, f64::NAN]))
            .line(Line::new("b", x.clone(), vec![0.0, 1.0, 0.5]).dashed())
            .level(0.95, "threshold");
        let b = Panel::new("B", "f (Hz)", "|x| (-)");
        let svg = Figure::new("T & co", 2, (400.0, 300.0), vec![a, b]).to_svg();
        assert!(svg.contains("A &lt;1&gt;") && svg.contains("T &amp; co") && svg.contains("error (µm)"));
        assert_eq!(svg.matches("<path").count(), 2);
        assert!(svg.contains("threshold") && svg.contains("stroke-dasharray=\"6 3\""));
        // The empty panel says so instead of drawing nothing.
        assert!(svg.contains("no data to show"));
        assert!(svg.contains("width=\"800\" height=\"334\""));
    }

    #[test]
    fn lines_are_clipped_to_the_plot_area() {
        let area = (0.0, 10.0, 0.0, 10.0);
        assert_eq!(clip(((-5.0, 5.0), (5.0, 5.0)), area), Some(((0.0, 5.0), (5.0, 5.0))));
        assert_eq!(clip(((5.0, -5.0), (5.0, 15.0)), area), Some(((5.0, 0.0), (5.0, 10.0))));
        assert_eq!(clip(((-5.0, -5.0), (-1.0, 20.0)), area), None);
        // A line leaving the area and coming back is two runs.
        let xa = Axis::new(Scale::Linear, 0.0, 4.0, 0.0, 4.0);
        let ya = Axis::new(Scale::Linear, 0.0, 1.0, 0.0, 1.0);
        let runs = pixel_runs(
            &Line::new("", vec![0.0, 1.0, 2.0, 3.0, 4.0], vec![0.5, 0.5, 9.0, 0.5, 0.5]),
            &xa,
            &ya,
        );
        assert_eq!(runs.len(), 2, "{runs:?}");
        assert!(runs.iter().flatten().all(|p| p.1 <= 1.0 && p.1 >= 0.0));
    }

    #[test]
    fn tenths_are_written_as_float_formatting_writes_them() {
        for v in [0.0, 0.04, 0.05, -0.04, -0.06, 12.25, 12.35, 799.96, -3.0, 1e6 + 0.07] {
            let mut s = String::new();
            push_tenths(&mut s, v);
            let want = format!("{:.1}", (v * 10.0f64).round() / 10.0);
            // -0.0 prints as "-0.0"; a path coordinate of 0 either way draws the same.
            assert_eq!(s.trim_start_matches('-'), want.trim_start_matches('-'), "{v}");
        }
    }

    #[test]
    fn the_ramp_runs_dark_to_light() {
        let lum = |c: String| {
            let v = u32::from_str_radix(&c[1..], 16).unwrap();
            0.2126 * ((v >> 16) & 255) as f64 + 0.7152 * ((v >> 8) & 255) as f64 + 0.0722 * (v & 255) as f64
        };
        let l: Vec<f64> = (0..=10).map(|i| lum(ramp(i as f64 / 10.0))).collect();
        assert!(l.windows(2).all(|w| w[1] > w[0]), "{l:?}");
        assert_eq!(ramp(f64::NAN), ramp(0.0));
    }
}
