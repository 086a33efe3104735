//! A small SVG chart: lines, points, markers, shaded spans and text on linear axes with round
//! ticks, a legend beside the data, an optional equal aspect (metres as metres on both axes) and
//! data clipped to the plot area. No fonts, no scripts, no external references: the text is
//! SVG `<text>` in the browser's sans-serif, so that a chart inlined in an HTML page or saved as
//! a `.svg` file looks the same offline.
//!
//! ```
//! use wsnav_report::svg::{Chart, Style};
//! let mut chart = Chart::new("err", "position error during the outage", 640.0, 320.0);
//! chart.axes("time since GNSS was cut (s)", "position error (m)");
//! chart.line("fused", &[(0.0, 0.0), (10.0, 0.4), (20.0, 0.7)], Style::solid("#ff7f0e"));
//! chart.y_from_zero();
//! let svg = chart.render();
//! assert!(svg.starts_with("<svg") && svg.contains("fused"));
//! ```

use std::fmt::Write as _;

/// At most this many points of a series are drawn (every k-th, the last kept).
pub const MAX_POINTS: usize = 2500;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Style {
    /// Stroke (and fill) colour, as CSS (`#1f77b4`).
    pub color: &'static str,
    /// Line width (px).
    pub width: f64,
    /// SVG dash pattern (`"6 3"`), None for solid.
    pub dash: Option<&'static str>,
    /// Opacity, 0-1.
    pub opacity: f64,
}

impl Style {
    /// A solid line, 1.5 px.
    pub const fn solid(color: &'static str) -> Self {
        Self { color, width: 1.5, dash: None, opacity: 1.0 }
    }

    /// This style with another width.
    #[must_use]
    pub const fn width(self, width: f64) -> Self {
        Self { width, ..self }
    }

    /// This style dashed.
    #[must_use]
    pub const fn dashed(self, dash: &'static str) -> Self {
        Self { dash: Some(dash), ..self }
    }

    /// This style with an opacity.
    #[must_use]
    pub const fn opacity(self, opacity: f64) -> Self {
        Self { opacity, ..self }
    }
}

/// A marker's shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    /// A filled circle with a dark rim.
    Circle,
    /// An X.
    Cross,
    /// A filled square with a dark rim.
    Square,
    /// A filled triangle, pointing up, with a dark rim.
    Triangle,
    /// A filled diamond with a dark rim.
    Diamond,
}

#[derive(Clone, Debug)]
enum Item {
    Line { points: Vec<(f64, f64)>, style: Style },
    Points { points: Vec<(f64, f64)>, style: Style, radius: f64 },
    Marker { at: (f64, f64), shape: Shape, style: Style, size: f64 },
    Span { from: f64, to: f64, color: &'static str },
    VLine { x: f64, style: Style },
    Label { at: (f64, f64), text: String, color: &'static str },
}

#[derive(Clone, Debug)]
struct LegendEntry {
    name: String,
    sample: Sample,
}

#[derive(Clone, Copy, Debug)]
enum Sample {
    Line(Style),
    Points(Style),
    Marker(Shape, Style),
    Span(&'static str),
}

/// A chart; see the module docs.
#[derive(Clone, Debug)]
pub struct Chart {
    id: String,
    title: String,
    width: f64,
    height: f64,
    x_label: String,
    y_label: String,
    items: Vec<Item>,
    legend: Vec<LegendEntry>,
    notes: Vec<String>,
    x_range: Option<(f64, f64)>,
    y_range: Option<(f64, f64)>,
    y_from_zero: bool,
    equal_aspect: bool,
    /// A message instead of the data (nothing to draw, and why).
    message: Option<String>,
    /// Named rows instead of y numbers: `y = i` is `categories[i]`.
    categories: Vec<String>,
}

/// Escape text for SVG and HTML.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// Every `k`-th point so that at most [`MAX_POINTS`] remain (the last kept).
fn thin(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let k = points.len().div_ceil(MAX_POINTS).max(1);
    let mut out: Vec<(f64, f64)> = points.iter().step_by(k).copied().collect();
    if k > 1
        && let Some(&last) = points.last()
        && out.last() != Some(&last)
    {
        out.push(last);
    }
    out
}

/// Round tick positions over `lo..hi` (about `target` of them): steps of 1, 2 or 5 times a
/// power of ten.
pub fn ticks(lo: f64, hi: f64, target: usize) -> (Vec<f64>, f64) {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return (Vec::new(), 1.0);
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    let ticks = (first..=last).map(|k| k as f64 * step).collect();
    (ticks, step)
}

/// A tick label with as many decimals as the step needs (one more for steps of 2.5).
fn tick_label(v: f64, step: f64) -> String {
    let v = if v.abs() < step * 1e-6 { 0.0 } else { v };
    if v.abs() >= 1e6 {
        return format!("{v:.2e}");
    }
    let exponent = step.log10().floor();
    let mantissa = step / 10f64.powf(exponent);
    let decimals =
        (-exponent).max(0.0) as usize + usize::from((mantissa - 2.5).abs() < 1e-6 && exponent < 1.0);
    format!("{v:.prec$}", prec = decimals.min(12))
}

/// The range of values (finite ones), or None.
fn extent(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    (lo <= hi).then_some((lo, hi))
}

/// `(lo, hi)` padded by 5 % (at least `min_span` wide).
fn padded((lo, hi): (f64, f64), min_span: f64) -> (f64, f64) {
    let span = (hi - lo).max(min_span);
    let mid = 0.5 * (lo + hi);
    let half = 0.5 * span * 1.1;
    (mid - half, mid + half)
}

const MARGIN_LEFT: f64 = 72.0;
const MARGIN_TOP: f64 = 34.0;
const MARGIN_BOTTOM: f64 = 46.0;
const LEGEND_WIDTH: f64 = 190.0;
const NOTE_HEIGHT: f64 = 15.0;

impl Chart {
    /// A chart `width` x `height` px; `id` names its clip path (unique within a page).
    pub fn new(id: &str, title: &str, width: f64, height: f64) -> Self {
        Self {
            id: id.chars().map(|c| if c.is_ascii_alphanumeric() { c } else { '-' }).collect(),
            title: title.to_owned(),
            width,
            height,
            x_label: String::new(),
            y_label: String::new(),
            items: Vec::new(),
            legend: Vec::new(),
            notes: Vec::new(),
            x_range: None,
            y_range: None,
            y_from_zero: false,
            equal_aspect: false,
            message: None,
            categories: Vec::new(),
        }
    }

    /// Axis labels (with their units).
    pub fn axes(&mut self, x_label: &str, y_label: &str) -> &mut Self {
        x_label.clone_into(&mut self.x_label);
        y_label.clone_into(&mut self.y_label);
        self
    }

    /// A line through `points` (x, y); non-finite points break it. Named in the legend unless
    /// `name` is empty.
    pub fn line(&mut self, name: &str, points: &[(f64, f64)], style: Style) -> &mut Self {
        if !name.is_empty() {
            self.legend.push(LegendEntry { name: name.to_owned(), sample: Sample::Line(style) });
        }
        self.items.push(Item::Line { points: thin(points), style });
        self
    }

    /// Dots at `points`.
    pub fn points(&mut self, name: &str, points: &[(f64, f64)], style: Style, radius: f64) -> &mut Self {
        if !name.is_empty() {
            self.legend.push(LegendEntry { name: name.to_owned(), sample: Sample::Points(style) });
        }
        self.items.push(Item::Points { points: thin(points), style, radius });
        self
    }

    /// A marker at `at`, `size` px across.
    pub fn marker(&mut self, name: &str, at: (f64, f64), shape: Shape, style: Style, size: f64) -> &mut Self {
        if !name.is_empty() && !self.legend.iter().any(|l| l.name == name) {
            self.legend.push(LegendEntry { name: name.to_owned(), sample: Sample::Marker(shape, style) });
        }
        if at.0.is_finite() && at.1.is_finite() {
            self.items.push(Item::Marker { at, shape, style, size });
        }
        self
    }

    /// A shaded span of x (`from..to`) over the whole height, behind the data.
    pub fn span(&mut self, name: &str, from: f64, to: f64, color: &'static str) -> &mut Self {
        if !name.is_empty() && !self.legend.iter().any(|l| l.name == name) {
            self.legend.push(LegendEntry { name: name.to_owned(), sample: Sample::Span(color) });
        }
        self.items.insert(0, Item::Span { from, to, color });
        self
    }

    /// A vertical line at `x` over the whole height.
    pub fn vline(&mut self, x: f64, style: Style) -> &mut Self {
        self.items.push(Item::VLine { x, style });
        self
    }

    /// Text at a data position.
    pub fn label(&mut self, at: (f64, f64), text: &str, color: &'static str) -> &mut Self {
        self.items.push(Item::Label { at, text: text.to_owned(), color });
        self
    }

    /// A line of text under the chart (what is clipped, what a curve is).
    pub fn note(&mut self, text: &str) -> &mut Self {
        self.notes.push(text.to_owned());
        self
    }

    /// Instead of data, this message (nothing to draw, and why).
    pub fn message(&mut self, text: &str) -> &mut Self {
        self.message = Some(text.to_owned());
        self
    }

    /// The x range (else the data's, padded).
    pub fn x_range(&mut self, lo: f64, hi: f64) -> &mut Self {
        self.x_range = (lo.is_finite() && hi.is_finite() && hi > lo).then_some((lo, hi));
        self
    }

    /// The y range (else the data's, padded).
    pub fn y_range(&mut self, lo: f64, hi: f64) -> &mut Self {
        self.y_range = (lo.is_finite() && hi.is_finite() && hi > lo).then_some((lo, hi));
        self
    }

    /// The y axis starts at zero (errors, distances).
    pub fn y_from_zero(&mut self) -> &mut Self {
        self.y_from_zero = true;
        self
    }

    /// Rows named instead of y numbers: data at `y = i` is in row `names[i]` (a timeline).
    pub fn y_categories(&mut self, names: Vec<String>) -> &mut Self {
        let n = names.len().max(1) as f64;
        self.y_range = Some((-0.6, n - 0.4));
        self.categories = names;
        self
    }

    /// One metre is as long on both axes (the ranges widened to fill the plot area).
    pub fn equal_aspect(&mut self) -> &mut Self {
        self.equal_aspect = true;
        self
    }

    /// The y values of the data drawn so far (lines, points and markers).
    fn data_points(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.items.iter().flat_map(|i| -> Box<dyn Iterator<Item = (f64, f64)> + '_> {
            match i {
                Item::Line { points, .. } | Item::Points { points, .. } => Box::new(points.iter().copied()),
                Item::Marker { at, .. } => Box::new(core::iter::once(*at)),
                _ => Box::new(core::iter::empty()),
            }
        })
    }

    /// The legend's entries: lines and points in the order drawn, then markers, then spans.
    fn legend_entries(&self) -> Vec<&LegendEntry> {
        let rank = |e: &LegendEntry| match e.sample {
            Sample::Line(_) | Sample::Points(_) => 0,
            Sample::Marker(..) => 1,
            Sample::Span(_) => 2,
        };
        let mut out: Vec<&LegendEntry> = self.legend.iter().collect();
        out.sort_by_key(|e| rank(e));
        out
    }

    fn legend_width(&self) -> f64 {
        if self.legend.is_empty() {
            return 16.0;
        }
        let widest = self.legend.iter().map(|e| e.name.chars().count()).max().unwrap_or(0) as f64;
        let cap = (0.4 * self.width).max(LEGEND_WIDTH);
        (widest * 6.2 + 52.0).max(LEGEND_WIDTH).min(cap)
    }

    fn plot_area(&self) -> (f64, f64, f64, f64) {
        let legend = self.legend_width();
        let notes = NOTE_HEIGHT * self.notes.len() as f64;
        let widest = self.categories.iter().map(|c| c.chars().count()).max().unwrap_or(0) as f64;
        let left = MARGIN_LEFT.max(widest * 6.6 + 14.0);
        let (x0, y0) = (left, MARGIN_TOP);
        let w = (self.width - left - legend).max(40.0);
        let h = (self.height - MARGIN_TOP - MARGIN_BOTTOM - notes).max(40.0);
        (x0, y0, w, h)
    }

    fn ranges(&self, w: f64, h: f64) -> ((f64, f64), (f64, f64)) {
        let mut xr = self
            .x_range
            .or_else(|| extent(self.data_points().map(|p| p.0)).map(|r| padded(r, 1e-9)))
            .unwrap_or((0.0, 1.0));
        let mut yr = self
            .y_range
            .or_else(|| {
                extent(self.data_points().map(|p| p.1)).map(|(lo, hi)| {
                    if self.y_from_zero {
                        let hi = hi.max(0.0);
                        (lo.min(0.0), if hi > 0.0 { hi * 1.08 } else { 1.0 })
                    } else {
                        padded((lo, hi), 1e-9)
                    }
                })
            })
            .unwrap_or((0.0, 1.0));
        if self.equal_aspect {
            let (sx, sy) = ((xr.1 - xr.0) / w, (yr.1 - yr.0) / h);
            if sx > sy {
                let c = 0.5 * (yr.0 + yr.1);
                yr = (c - 0.5 * sx * h, c + 0.5 * sx * h);
            } else {
                let c = 0.5 * (xr.0 + xr.1);
                xr = (c - 0.5 * sy * w, c + 0.5 * sy * w);
            }
        }
        (xr, yr)
    }

    /// The chart as an SVG document (also valid inline in HTML).
    pub fn render(&self) -> String {
        let (x0, y0, w, h) = self.plot_area();
        let ((xa, xb), (ya, yb)) = self.ranges(w, h);
        let px = |x: f64| x0 + (x - xa) / (xb - xa) * w;
        let py = |y: f64| y0 + h - (y - ya) / (yb - ya) * h;
        let mut s = String::with_capacity(16 * 1024);
        let _ = write!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {W} {H}" width="{W}" height="{H}" font-family="sans-serif" font-size="12" role="img" aria-label="{t}">"#,
            W = self.width,
            H = self.height,
            t = escape(&self.title)
        );
        let _ = write!(
            s,
            r##"<rect width="100%" height="100%" fill="#fff"/><text x="{}" y="20" font-size="14" font-weight="bold">{}</text>"##,
            x0,
            escape(&self.title)
        );
        if let Some(m) = &self.message {
            let _ = write!(
                s,
                r##"<rect x="{x0}" y="{y0}" width="{w:.1}" height="{h:.1}" fill="#f7f7f7" stroke="#bbb"/>"##
            );
            for (i, line) in wrap(m, ((w / 7.0) as usize).max(20)).iter().enumerate() {
                let _ = write!(
                    s,
                    r##"<text x="{:.1}" y="{:.1}" fill="#333">{}</text>"##,
                    x0 + 12.0,
                    y0 + 24.0 + 16.0 * i as f64,
                    escape(line)
                );
            }
            s.push_str("</svg>");
            return s;
        }
        let clip = format!("clip-{}", self.id);
        let _ = write!(
            s,
            r#"<defs><clipPath id="{clip}"><rect x="{x0}" y="{y0}" width="{w:.1}" height="{h:.1}"/></clipPath></defs>"#
        );
        // Grid and ticks.
        let (xt, xs) = ticks(xa, xb, (w / 90.0).round().max(2.0) as usize);
        let (yt, ys) = ticks(ya, yb, (h / 55.0).round().max(2.0) as usize);
        s.push_str(r##"<g stroke="#e4e4e4" stroke-width="1">"##);
        for &t in &xt {
            let _ = write!(s, r#"<line x1="{0:.1}" y1="{y0}" x2="{0:.1}" y2="{1:.1}"/>"#, px(t), y0 + h);
        }
        let yt: Vec<f64> = if self.categories.is_empty() {
            yt
        } else {
            (0..self.categories.len()).map(|i| i as f64).collect()
        };
        for &t in &yt {
            let _ = write!(s, r#"<line x1="{x0}" y1="{0:.1}" x2="{1:.1}" y2="{0:.1}"/>"#, py(t), x0 + w);
        }
        s.push_str("</g>");
        s.push_str(r##"<g fill="#333" font-size="11">"##);
        for &t in &xt {
            let _ = write!(
                s,
                r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
                px(t),
                y0 + h + 15.0,
                tick_label(t, xs)
            );
        }
        for &t in &yt {
            let text = match self.categories.get(t as usize) {
                Some(name) => escape(name),
                None => tick_label(t, ys),
            };
            let _ = write!(
                s,
                r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{text}</text>"#,
                x0 - 6.0,
                py(t) + 4.0
            );
        }
        s.push_str("</g>");
        let _ = write!(
            s,
            r##"<text x="{:.1}" y="{:.1}" text-anchor="middle" fill="#333">{}</text>"##,
            x0 + w / 2.0,
            y0 + h + 33.0,
            escape(&self.x_label)
        );
        let _ = write!(
            s,
            r##"<text transform="translate(16 {:.1}) rotate(-90)" text-anchor="middle" fill="#333">{}</text>"##,
            y0 + h / 2.0,
            escape(&self.y_label)
        );
        // The data, clipped.
        let _ = write!(s, r#"<g clip-path="url(#{clip})">"#);
        for item in &self.items {
            match item {
                Item::Span { from, to, color } => {
                    let (a, b) = (px(*from).max(x0), px(*to).min(x0 + w));
                    if b > a {
                        let _ = write!(
                            s,
                            r#"<rect x="{a:.1}" y="{y0}" width="{:.1}" height="{h:.1}" fill="{color}"/>"#,
                            b - a
                        );
                    }
                }
                Item::VLine { x, style } => {
                    let _ = write!(
                        s,
                        r#"<line x1="{0:.1}" y1="{y0}" x2="{0:.1}" y2="{1:.1}"{2}/>"#,
                        px(*x),
                        y0 + h,
                        stroke(style)
                    );
                }
                Item::Line { points, style } => {
                    let mut d = String::new();
                    let mut pen = false;
                    for &(x, y) in points {
                        if !(x.is_finite() && y.is_finite()) {
                            pen = false;
                            continue;
                        }
                        // Far outside the area: clamp (the clip path cuts it), keeping the slope's side.
                        let (qx, qy) = (px(x).clamp(-1e5, 1e5), py(y).clamp(-1e5, 1e5));
                        let _ = write!(d, "{}{qx:.1} {qy:.1}", if pen { "L" } else { "M" });
                        pen = true;
                    }
                    if !d.is_empty() {
                        let _ = write!(
                            s,
                            r#"<path d="{d}" fill="none" stroke-linejoin="round"{}/>"#,
                            stroke(style)
                        );
                    }
                }
                Item::Points { points, style, radius } => {
                    let _ = write!(s, r#"<g fill="{}" fill-opacity="{}">"#, style.color, style.opacity);
                    for &(x, y) in points.iter().filter(|p| p.0.is_finite() && p.1.is_finite()) {
                        let _ = write!(s, r#"<circle cx="{:.1}" cy="{:.1}" r="{radius}"/>"#, px(x), py(y));
                    }
                    s.push_str("</g>");
                }
                Item::Marker { at, shape, style, size } => {
                    s.push_str(&marker(*shape, style, px(at.0), py(at.1), *size));
                }
                Item::Label { at, text, color } => {
                    let _ = write!(
                        s,
                        r#"<text x="{:.1}" y="{:.1}" fill="{color}" font-size="11">{}</text>"#,
                        px(at.0) + 6.0,
                        py(at.1) - 6.0,
                        escape(text)
                    );
                }
            }
        }
        s.push_str("</g>");
        let _ = write!(
            s,
            r##"<rect x="{x0}" y="{y0}" width="{w:.1}" height="{h:.1}" fill="none" stroke="#888"/>"##
        );
        // The legend, right of the data.
        let lx = x0 + w + 14.0;
        for (i, e) in self.legend_entries().into_iter().enumerate() {
            let ly = y0 + 8.0 + 18.0 * i as f64;
            match e.sample {
                Sample::Line(style) => {
                    let _ = write!(
                        s,
                        r#"<line x1="{lx:.1}" y1="{ly:.1}" x2="{:.1}" y2="{ly:.1}"{}/>"#,
                        lx + 24.0,
                        stroke(&Style { width: style.width.max(1.5), ..style })
                    );
                }
                Sample::Points(style) => {
                    let _ = write!(
                        s,
                        r#"<circle cx="{:.1}" cy="{ly:.1}" r="3" fill="{}"/>"#,
                        lx + 12.0,
                        style.color
                    );
                }
                Sample::Marker(shape, style) => s.push_str(&marker(shape, &style, lx + 12.0, ly, 10.0)),
                Sample::Span(color) => {
                    let _ = write!(
                        s,
                        r##"<rect x="{lx:.1}" y="{:.1}" width="24" height="10" fill="{color}" stroke="#ccc"/>"##,
                        ly - 5.0
                    );
                }
            }
            let _ = write!(
                s,
                r##"<text x="{:.1}" y="{:.1}" fill="#222" font-size="11">{}</text>"##,
                lx + 30.0,
                ly + 4.0,
                escape(&e.name)
            );
        }
        for (i, n) in self.notes.iter().enumerate() {
            let _ = write!(
                s,
                r##"<text x="{x0}" y="{:.1}" fill="#555" font-size="11">{}</text>"##,
                y0 + h + MARGIN_BOTTOM + NOTE_HEIGHT * i as f64 - 1.0,
                escape(n)
            );
        }
        s.push_str("</svg>");
        s
    }
}

fn stroke(style: &Style) -> String {
    let mut out = format!(r#" stroke="{}" stroke-width="{}""#, style.color, style.width);
    if let Some(d) = style.dash {
        let _ = write!(out, r#" stroke-dasharray="{d}""#);
    }
    if style.opacity < 1.0 {
        let _ = write!(out, r#" stroke-opacity="{}""#, style.opacity);
    }
    out
}

fn marker(shape: Shape, style: &Style, x: f64, y: f64, size: f64) -> String {
    let r = size / 2.0;
    let rim = r##"stroke="#222" stroke-width="1""##;
    match shape {
        Shape::Circle => {
            format!(r#"<circle cx="{x:.1}" cy="{y:.1}" r="{r:.1}" fill="{}" {rim}/>"#, style.color)
        }
        Shape::Square => format!(
            r#"<rect x="{:.1}" y="{:.1}" width="{size:.1}" height="{size:.1}" fill="{}" {rim}/>"#,
            x - r,
            y - r,
            style.color
        ),
        Shape::Triangle => format!(
            r#"<path d="M{x:.1} {:.1}L{:.1} {:.1}L{:.1} {:.1}Z" fill="{}" {rim}/>"#,
            y - r,
            x + r,
            y + r,
            x - r,
            y + r,
            style.color
        ),
        Shape::Diamond => format!(
            r#"<path d="M{x:.1} {:.1}L{:.1} {y:.1}L{x:.1} {:.1}L{:.1} {y:.1}Z" fill="{}" {rim}/>"#,
            y - r,
            x + r,
            y + r,
            x - r,
            style.color
        ),
        Shape::Cross => format!(
            r#"<path d="M{:.1} {:.1}L{:.1} {:.1}M{:.1} {:.1}L{:.1} {:.1}" stroke="{}" stroke-width="3" stroke-linecap="round"/>"#,
            x - r,
            y - r,
            x + r,
            y + r,
            x - r,
            y + r,
            x + r,
            y - r,
            style.color
        ),
    }
}

/// `text` in lines of at most `width` characters (at spaces).
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        if !line.is_empty() && line.len() + 1 + word.len() > width {
            lines.push(core::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        lines.push(line);
    }
    lines
}

/// Charts one under the other, as one SVG document (the report's multi-panel files).
pub fn stack(charts: &[Chart]) -> String {
    let width = charts.iter().map(|c| c.width).fold(0.0, f64::max);
    let height: f64 = charts.iter().map(|c| c.height).sum();
    let mut s = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {width} {height}" width="{width}" height="{height}">"#
    );
    let mut y = 0.0;
    for c in charts {
        let inner = c.render();
        // The chart's own <svg> placed at its offset.
        let _ = write!(s, "{}", inner.replacen("<svg ", &format!(r#"<svg x="0" y="{y}" "#), 1));
        y += c.height;
    }
    s.push_str("</svg>");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_inside() {
        let (t, step) = ticks(0.0, 1.0, 5);
        assert!((step - 0.2).abs() < 1e-12, "{step}");
        assert_eq!(t.len(), 6);
        let (t, step) = ticks(0.314_95, 0.315_05, 4);
        assert!((step - 2.5e-5).abs() < 1e-12, "{step}");
        assert!(t.iter().all(|v| (0.314_95..=0.315_05).contains(v)));
        assert_eq!(tick_label(0.315, 2.5e-5), "0.315000");
        assert_eq!(tick_label(0.25, 0.05), "0.25");
        assert_eq!(tick_label(-40.0, 20.0), "-40");
        assert!(ticks(1.0, 1.0, 5).0.is_empty());
    }

    #[test]
    fn equal_aspect_gives_both_axes_one_scale() {
        let mut c = Chart::new("t", "track", 800.0, 500.0);
        c.line("x", &[(0.0, 0.0), (40.0, 1000.0)], Style::solid("#000"));
        c.equal_aspect();
        let (_, _, w, h) = c.plot_area();
        let ((xa, xb), (ya, yb)) = c.ranges(w, h);
        assert!(((xb - xa) / w - (yb - ya) / h).abs() < 1e-9);
        assert!(yb - ya >= 1000.0 && xb - xa > 1000.0 * w / h * 0.99);
    }

    #[test]
    fn a_message_chart_says_why_and_lines_break_at_non_finite_points() {
        let mut c = Chart::new("m", "error", 600.0, 200.0);
        c.message("no GNSS outage in this run: give --gnss-outage START:END");
        let svg = c.render();
        assert!(svg.contains("no GNSS outage") && !svg.contains("<path"));
        let mut c = Chart::new("g", "gap <&>", 600.0, 300.0);
        c.line(
            "a",
            &[(0.0, 0.0), (1.0, 1.0), (2.0, f64::NAN), (3.0, 1.0), (4.0, 0.0)],
            Style::solid("#123456"),
        );
        let svg = c.render();
        assert!(svg.contains("gap &lt;&amp;&gt;"));
        let path = svg.split("<path d=\"").nth(1).unwrap();
        assert_eq!(path.split('"').next().unwrap().matches('M').count(), 2, "{path}");
    }
}
