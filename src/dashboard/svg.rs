//! A small server-side SVG chart writer: axes with units and ticks, legends, scatter points,
//! lines and filled densities, linear or logarithmic scales. No JavaScript, no fonts to load:
//! the output is an inline `<svg>` element (a maud [`Markup`]) a browser renders as it is.
//! Every text and attribute from data is escaped by maud; only the numbers of coordinates
//! and path data are formatted here.

use maud::{html, Markup, Render};
use std::fmt::Write as _;

/// A coordinate in px with one decimal, as the chart writes every position.
#[derive(Debug, Clone, Copy)]
struct Px(f64);

impl Render for Px {
    fn render_to(&self, buffer: &mut String) {
        // Numbers only: nothing to escape.
        let _ = write!(buffer, "{:.1}", self.0);
    }
}

/// Colour-blind-friendly palette (Okabe–Ito), in series order.
pub const PALETTE: [&str; 8] = [
    "#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442",
];

/// The colour of series number `i`.
pub fn colour(i: usize) -> &'static str {
    PALETTE[i % PALETTE.len()]
}

/// How an axis maps values to positions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// Linear.
    Linear,
    /// Base-10 logarithmic; non-positive values are left out.
    Log,
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mark {
    /// Circles of the given radius (px).
    Points(f64),
    /// A polyline through the points in order.
    Line,
    /// A dashed polyline.
    Dashed,
    /// A polyline filled down to y = 0 (densities).
    Area,
}

/// One data series.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// Stroke/fill colour.
    pub colour: String,
    /// How to draw it.
    pub mark: Mark,
    /// (x, y) in data units.
    pub points: Vec<(f64, f64)>,
    /// Optional link for each point (same length as points, or empty).
    pub links: Vec<String>,
}

impl Series {
    /// The lognormal density of one speed as a line in the speed's colour (`i`-th speed).
    pub fn speed_density(i: usize, speed_kmh: f64, x: &[f64], pdf: &[f64]) -> Self {
        Series {
            name: format!("{speed_kmh:.0} km/h"),
            colour: colour(i).into(),
            mark: Mark::Line,
            points: x.iter().copied().zip(pdf.iter().copied()).collect(),
            links: vec![],
        }
    }
}

/// A chart in the making; [`Chart::render`] writes the SVG.
#[derive(Debug, Clone)]
pub struct Chart {
    title: String,
    x_label: String,
    y_label: String,
    x_scale: Scale,
    y_scale: Scale,
    x_range: Option<(f64, f64)>,
    y_range: Option<(f64, f64)>,
    width: f64,
    height: f64,
    series: Vec<Series>,
    vlines: Vec<(f64, String)>,
    hlines: Vec<(f64, String)>,
    id: String,
    legend: LegendPos,
    y_floor: Option<f64>,
}

/// Where the legend goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LegendPos {
    /// A box in the top left corner of the plot area (data rising to the right).
    TopLeft,
    /// A box in the top right corner (data peaking on the left, e.g. densities).
    TopRight,
    /// Rows under the chart (busy time histories).
    Below,
}

/// One legend entry: a marker and the series name, baseline at y.
fn legend_item(x: f64, y: f64, s: &Series) -> Markup {
    let (x1, x2, ym) = (Px(x + 4.0), Px(x + 20.0), Px(y - 4.0));
    html! {
        @match s.mark {
            Mark::Points(_) => {
                circle cx=(Px(x + 12.0)) cy=(ym) r="3.5" fill=(s.colour) {}
            }
            Mark::Dashed => {
                line x1=(x1) y1=(ym) x2=(x2) y2=(ym) stroke=(s.colour) stroke-width="2" stroke-dasharray="5 3" {}
            }
            _ => {
                line x1=(x1) y1=(ym) x2=(x2) y2=(ym) stroke=(s.colour) stroke-width="2" {}
            }
        }
        text x=(Px(x + 26.0)) y=(Px(y)) { (s.name) }
    }
}

const MARGIN_LEFT: f64 = 64.0;
const MARGIN_RIGHT: f64 = 16.0;
const MARGIN_TOP: f64 = 34.0;
const MARGIN_BOTTOM: f64 = 48.0;

impl Chart {
    /// A chart with a title and axis labels (put the unit in the label, e.g. "force (kN)").
    pub fn new(title: &str, x_label: &str, y_label: &str) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            x_scale: Scale::Linear,
            y_scale: Scale::Linear,
            x_range: None,
            y_range: None,
            width: 640.0,
            height: 380.0,
            series: Vec::new(),
            vlines: Vec::new(),
            hlines: Vec::new(),
            id: String::new(),
            legend: LegendPos::TopLeft,
            y_floor: None,
        }
    }

    /// Sets an id attribute on the `<svg>` (for links and tests).
    pub fn id(mut self, id: &str) -> Self {
        self.id = id.into();
        self
    }

    /// Sets the drawing size in px (the SVG scales to its container).
    pub fn size(mut self, width: f64, height: f64) -> Self {
        self.width = width.max(200.0);
        self.height = height.max(150.0);
        self
    }

    /// Sets the x scale.
    pub fn x_scale(mut self, s: Scale) -> Self {
        self.x_scale = s;
        self
    }

    /// Sets the y scale.
    pub fn y_scale(mut self, s: Scale) -> Self {
        self.y_scale = s;
        self
    }

    /// Fixes the x range instead of fitting it to the data.
    pub fn x_range(mut self, lo: f64, hi: f64) -> Self {
        self.x_range = Some((lo, hi));
        self
    }

    /// Fixes the y range instead of fitting it to the data.
    pub fn y_range(mut self, lo: f64, hi: f64) -> Self {
        self.y_range = Some((lo, hi));
        self
    }

    /// Places the legend.
    pub fn legend(mut self, pos: LegendPos) -> Self {
        self.legend = pos;
        self
    }

    /// Keeps the fitted y range from going below `floor` (e.g. 0 for forces).
    pub fn y_at_least(mut self, floor: f64) -> Self {
        self.y_floor = Some(floor);
        self
    }

    /// Adds a series.
    pub fn series(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }

    /// Adds a scatter series in the next palette colour.
    pub fn points(self, name: &str, pts: Vec<(f64, f64)>) -> Self {
        let c = colour(self.series.len());
        self.series(Series {
            name: name.into(),
            colour: c.into(),
            mark: Mark::Points(2.5),
            points: pts,
            links: Vec::new(),
        })
    }

    /// Adds a line series in the next palette colour.
    pub fn line(self, name: &str, pts: Vec<(f64, f64)>) -> Self {
        let c = colour(self.series.len());
        self.series(Series {
            name: name.into(),
            colour: c.into(),
            mark: Mark::Line,
            points: pts,
            links: Vec::new(),
        })
    }

    /// Adds a labelled vertical reference line at x.
    pub fn vline(mut self, x: f64, label: &str) -> Self {
        self.vlines.push((x, label.into()));
        self
    }

    /// Adds a labelled horizontal reference line at y.
    pub fn hline(mut self, y: f64, label: &str) -> Self {
        self.hlines.push((y, label.into()));
        self
    }

    fn usable(v: f64, scale: Scale) -> bool {
        v.is_finite() && (scale == Scale::Linear || v > 0.0)
    }

    /// Data range of one coordinate over all series and reference lines.
    fn data_range(
        &self,
        pick: impl Fn(&(f64, f64)) -> f64,
        scale: Scale,
        refs: &[f64],
    ) -> Option<(f64, f64)> {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        let vals = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(&pick))
            .chain(refs.iter().copied());
        for v in vals {
            if Self::usable(v, scale) {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        (lo <= hi).then_some((lo, hi))
    }

    /// Rows of a legend below the chart: items flow left to right, a new row when full.
    fn legend_rows_below(&self) -> Vec<Vec<(f64, &Series)>> {
        let mut rows: Vec<Vec<(f64, &Series)>> = Vec::new();
        if self.legend != LegendPos::Below {
            return rows;
        }
        let mut x = MARGIN_LEFT;
        for s in self.series.iter().filter(|s| !s.name.is_empty()) {
            let iw = s.name.chars().count() as f64 * 6.2 + 40.0;
            if rows.is_empty() || (x + iw > self.width - MARGIN_RIGHT && x > MARGIN_LEFT) {
                rows.push(Vec::new());
                x = MARGIN_LEFT;
            }
            if let Some(r) = rows.last_mut() {
                r.push((x, s));
            }
            x += iw;
        }
        rows
    }

    /// Writes the chart as an `<svg>` element.
    pub fn render(&self) -> Markup {
        let (w, h) = (self.width, self.height);
        let pw = w - MARGIN_LEFT - MARGIN_RIGHT;
        let ph = h - MARGIN_TOP - MARGIN_BOTTOM;
        let below_rows = self.legend_rows_below();
        let total_h =
            h + below_rows.len() as f64 * 16.0 + if below_rows.is_empty() { 0.0 } else { 6.0 };
        let xr = self.x_range.or_else(|| {
            let refs: Vec<f64> = self.vlines.iter().map(|v| v.0).collect();
            self.data_range(|p| p.0, self.x_scale, &refs)
        });
        let yr = self.y_range.or_else(|| {
            let refs: Vec<f64> = self.hlines.iter().map(|v| v.0).collect();
            self.data_range(|p| p.1, self.y_scale, &refs)
                .map(|(lo, hi)| match self.y_floor {
                    Some(f) if hi > f => (lo.max(f), hi),
                    _ => (lo, hi),
                })
        });
        let id = (!self.id.is_empty()).then_some(self.id.as_str());
        html! {
            svg xmlns="http://www.w3.org/2000/svg" id=[id] class="chart"
                viewBox={ "0 0 " (w) " " (total_h) } width=(w) height=(total_h) role="img"
                aria-label=(self.title) font-family="system-ui,sans-serif" font-size="11" {
                title { (self.title) }
                text x=(w / 2.0) y="18" text-anchor="middle" font-size="13" font-weight="600" {
                    (self.title)
                }
                @if let (Some(xr), Some(yr)) = (xr, yr) {
                    (self.plot(xr, yr, &below_rows))
                } @else {
                    rect x=(MARGIN_LEFT) y=(MARGIN_TOP) width=(pw) height=(ph) fill="none" stroke="#bbb" {}
                    text class="no-data" x=(MARGIN_LEFT + pw / 2.0) y=(MARGIN_TOP + ph / 2.0)
                        text-anchor="middle" fill="#666" { "no data" }
                }
            }
        }
    }

    /// Frame, axes, reference lines, data and legend of a chart with data in `xr` × `yr`.
    fn plot(&self, xr: (f64, f64), yr: (f64, f64), below_rows: &[Vec<(f64, &Series)>]) -> Markup {
        let h = self.height;
        let pw = self.width - MARGIN_LEFT - MARGIN_RIGHT;
        let ph = h - MARGIN_TOP - MARGIN_BOTTOM;
        let bottom = MARGIN_TOP + ph;
        let xa = Axis::new(xr, self.x_scale, self.x_range.is_some());
        let ya = Axis::new(yr, self.y_scale, self.y_range.is_some());
        let px = |x: f64| MARGIN_LEFT + xa.frac(x) * pw;
        let py = |y: f64| MARGIN_TOP + (1.0 - ya.frac(y)) * ph;
        // Data, clipped to the plot area.
        let clip = format!("clip{}", clip_id(&self.title, &self.id));
        html! {
            // Frame, grid and ticks.
            rect x=(MARGIN_LEFT) y=(MARGIN_TOP) width=(pw) height=(ph) fill="#fff" stroke="#888" {}
            g class="x-axis" {
                @for t in xa.ticks() {
                    @let x = Px(px(t));
                    line x1=(x) y1=(MARGIN_TOP) x2=(x) y2=(Px(bottom)) stroke="#eee" {}
                    line x1=(x) y1=(Px(bottom)) x2=(x) y2=(Px(bottom + 4.0)) stroke="#888" {}
                    text class="tick" x=(x) y=(Px(bottom + 16.0)) text-anchor="middle" { (fmt_tick(t)) }
                }
                text class="axis-label" x=(Px(MARGIN_LEFT + pw / 2.0)) y=(Px(h - 10.0))
                    text-anchor="middle" font-size="12" { (self.x_label) }
            }
            g class="y-axis" {
                @for t in ya.ticks() {
                    @let y = py(t);
                    line x1=(MARGIN_LEFT) y1=(Px(y)) x2=(Px(MARGIN_LEFT + pw)) y2=(Px(y)) stroke="#eee" {}
                    line x1=(Px(MARGIN_LEFT - 4.0)) y1=(Px(y)) x2=(MARGIN_LEFT) y2=(Px(y)) stroke="#888" {}
                    text class="tick" x=(Px(MARGIN_LEFT - 6.0)) y=(Px(y + 3.5)) text-anchor="end" {
                        (fmt_tick(t))
                    }
                }
                text class="axis-label"
                    transform={ "translate(14 " (Px(MARGIN_TOP + ph / 2.0)) ") rotate(-90)" }
                    text-anchor="middle" font-size="12" { (self.y_label) }
            }
            // Reference lines.
            @for (x, label) in &self.vlines {
                @if xa.contains(*x) {
                    @let vx = px(*x);
                    line class="ref" x1=(Px(vx)) y1=(MARGIN_TOP) x2=(Px(vx)) y2=(Px(bottom))
                        stroke="#c00" stroke-dasharray="4 3" {}
                    text x=(Px(vx + 3.0)) y=(Px(MARGIN_TOP + 12.0)) fill="#c00" { (label) }
                }
            }
            @for (y, label) in &self.hlines {
                @if ya.contains(*y) {
                    @let vy = py(*y);
                    line class="ref" x1=(MARGIN_LEFT) y1=(Px(vy)) x2=(Px(MARGIN_LEFT + pw)) y2=(Px(vy))
                        stroke="#c00" stroke-dasharray="4 3" {}
                    text x=(Px(MARGIN_LEFT + pw - 3.0)) y=(Px(vy - 3.0)) fill="#c00" text-anchor="end" {
                        (label)
                    }
                }
            }
            clipPath id=(clip) {
                rect x=(MARGIN_LEFT) y=(MARGIN_TOP) width=(pw) height=(ph) {}
            }
            g clip-path={ "url(#" (clip) ")" } {
                @for (si, s) in self.series.iter().enumerate() {
                    (self.series_markup(si, s, &px, &py, &ya))
                }
            }
            (self.legend_markup(below_rows, pw))
        }
    }

    /// One data series in plot coordinates; points outside the scales' domain are left out.
    fn series_markup(
        &self,
        si: usize,
        s: &Series,
        px: &impl Fn(f64) -> f64,
        py: &impl Fn(f64) -> f64,
        ya: &Axis,
    ) -> Markup {
        let pts: Vec<(usize, f64, f64)> = s
            .points
            .iter()
            .enumerate()
            .filter(|(_, p)| Self::usable(p.0, self.x_scale) && Self::usable(p.1, self.y_scale))
            .map(|(i, p)| (i, px(p.0), py(p.1)))
            .collect();
        match s.mark {
            Mark::Points(r) => html! {
                g class="series points" data-series=(si) data-n=(pts.len()) fill=(s.colour)
                    fill-opacity="0.7" {
                    @for (i, x, y) in &pts {
                        @let circle = html! { circle class="pt" cx=(Px(*x)) cy=(Px(*y)) r=(r) {} };
                        @if let Some(href) = s.links.get(*i) {
                            a href=(href) { (circle) }
                        } @else {
                            (circle)
                        }
                    }
                }
            },
            Mark::Line | Mark::Dashed | Mark::Area => {
                let (Some(first), Some(last)) = (pts.first(), pts.last()) else {
                    return html! {};
                };
                // Path data from numbers only. A line breaks at a NaN point (a value that does
                // not exist there, e.g. a P2 that does not develop); an area never breaks.
                let mut d = String::new();
                let mut pen_up = true;
                let mut kept = pts.iter().peekable();
                for (i, p) in s.points.iter().enumerate() {
                    if s.mark != Mark::Area && (p.0.is_nan() || p.1.is_nan()) {
                        pen_up = true;
                        continue;
                    }
                    let Some((_, x, y)) = kept.next_if(|(k, _, _)| *k == i) else {
                        continue;
                    };
                    let cmd = if pen_up { "M" } else { "L" };
                    let sep = if d.is_empty() { "" } else { " " };
                    let _ = write!(d, "{sep}{cmd}{x:.1},{y:.1}");
                    pen_up = false;
                }
                let area = (s.mark == Mark::Area).then(|| {
                    let base = py(if ya.contains(0.0) { 0.0 } else { ya.lo_value() });
                    format!("{d} L{:.1},{base:.1} L{:.1},{base:.1} Z", last.1, first.1)
                });
                let dash = (s.mark == Mark::Dashed).then_some("6 4");
                html! {
                    @if let Some(area) = area {
                        path class="area" d=(area) fill=(s.colour) fill-opacity="0.12" stroke="none" {}
                    }
                    path class="series line" data-series=(si) data-n=(pts.len()) d=(d) fill="none"
                        stroke=(s.colour) stroke-width="1.6" stroke-dasharray=[dash] {
                        title { (s.name) }
                    }
                }
            }
        }
    }

    /// The legend: a box inside the plot area, or rows under the axis label.
    fn legend_markup(&self, below_rows: &[Vec<(f64, &Series)>], pw: f64) -> Markup {
        let named: Vec<&Series> = self.series.iter().filter(|s| !s.name.is_empty()).collect();
        if named.is_empty() {
            return html! {};
        }
        let h = self.height;
        html! {
            g class="legend" {
                @match self.legend {
                    LegendPos::Below => {
                        @for (row, items) in below_rows.iter().enumerate() {
                            @for (x, s) in items {
                                (legend_item(*x, h + 14.0 + row as f64 * 16.0, s))
                            }
                        }
                    }
                    LegendPos::TopLeft | LegendPos::TopRight => {
                        (self.legend_box(&named, pw))
                    }
                }
            }
        }
    }

    /// A legend box in the top left or right corner of the plot area.
    fn legend_box(&self, named: &[&Series], pw: f64) -> Markup {
        let longest = named
            .iter()
            .map(|s| s.name.chars().count())
            .max()
            .unwrap_or(0) as f64;
        let lw = (longest * 6.2 + 30.0).min(pw - 16.0);
        let lh = named.len() as f64 * 15.0 + 6.0;
        let lx = if self.legend == LegendPos::TopRight {
            MARGIN_LEFT + pw - 8.0 - lw
        } else {
            MARGIN_LEFT + 8.0
        };
        let ly = MARGIN_TOP + 8.0;
        html! {
            rect x=(Px(lx)) y=(ly) width=(format!("{lw:.0}")) height=(lh) fill="#fff"
                fill-opacity="0.85" stroke="#ccc" {}
            @for (k, s) in named.iter().enumerate() {
                (legend_item(lx, ly + 13.0 + k as f64 * 15.0, s))
            }
        }
    }
}

/// A short deterministic id fragment so several charts on one page do not share a clip path.
fn clip_id(title: &str, id: &str) -> String {
    // FNV-1a: stable across runs, no dependency.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in title.bytes().chain(id.bytes()) {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{:x}", h & 0xffff_ffff)
}

/// Tick label: few digits, no trailing zeros, no "-0".
pub fn fmt_tick(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    let s = if !(1e-3..1e6).contains(&a) {
        format!("{v:.0e}")
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    };
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

/// The mapping of one axis.
#[derive(Debug, Clone, Copy)]
struct Axis {
    lo: f64,
    hi: f64,
    scale: Scale,
    step: f64,
}

impl Axis {
    /// An axis covering [lo, hi], widened to nice tick values unless the range is fixed.
    fn new((lo, hi): (f64, f64), scale: Scale, fixed: bool) -> Self {
        match scale {
            Scale::Linear => {
                let (mut lo, mut hi) = (lo, hi);
                if hi - lo <= f64::EPSILON * hi.abs().max(1.0) {
                    let pad = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
                    lo -= pad;
                    hi += pad;
                }
                let step = nice_step((hi - lo) / 6.0);
                if !fixed {
                    lo = (lo / step).floor() * step;
                    hi = (hi / step).ceil() * step;
                }
                Self {
                    lo,
                    hi,
                    scale,
                    step,
                }
            }
            Scale::Log => {
                let (mut l, mut h) = (lo.max(1e-300).log10(), hi.max(1e-300).log10());
                if !fixed {
                    l = l.floor();
                    h = h.ceil();
                }
                if h - l < 1e-9 {
                    l -= 0.5;
                    h += 0.5;
                }
                Self {
                    lo: l,
                    hi: h,
                    scale,
                    step: 1.0,
                }
            }
        }
    }

    /// Position of a value as a fraction of the axis length.
    fn frac(&self, v: f64) -> f64 {
        let t = match self.scale {
            Scale::Linear => v,
            Scale::Log => v.log10(),
        };
        (t - self.lo) / (self.hi - self.lo)
    }

    fn contains(&self, v: f64) -> bool {
        let f = self.frac(v);
        f.is_finite() && (-1e-9..=1.0 + 1e-9).contains(&f)
    }

    /// The data value at the low end.
    fn lo_value(&self) -> f64 {
        match self.scale {
            Scale::Linear => self.lo,
            Scale::Log => 10f64.powf(self.lo),
        }
    }

    /// Tick values in data units.
    fn ticks(&self) -> Vec<f64> {
        match self.scale {
            Scale::Linear => {
                let first = (self.lo / self.step - 1e-9).ceil() as i64;
                let last = (self.hi / self.step + 1e-9).floor() as i64;
                (first..=last).map(|k| k as f64 * self.step).collect()
            }
            Scale::Log => {
                let mut out = Vec::new();
                let decades = self.hi - self.lo;
                let mults: &[f64] = if decades <= 3.0 {
                    &[1.0, 2.0, 5.0]
                } else {
                    &[1.0]
                };
                let mut d = self.lo.floor() as i32;
                while (d as f64) <= self.hi.ceil() {
                    for m in mults {
                        let v = m * 10f64.powi(d);
                        let t = v.log10();
                        if t >= self.lo - 1e-9 && t <= self.hi + 1e-9 {
                            out.push(v);
                        }
                    }
                    d += 1;
                }
                out
            }
        }
    }
}

/// A 1, 2 or 5 × 10^k step close to `raw`.
fn nice_step(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let n = if f < 1.5 {
        1.0
    } else if f < 3.5 {
        2.0
    } else if f < 7.5 {
        5.0
    } else {
        10.0
    };
    n * mag
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup() {
        // Text in attributes too: the title is also the aria-label.
        let svg = Chart::new("a<b & \"c\"", "x", "y").render().into_string();
        assert!(svg.contains("aria-label=\"a&lt;b &amp; &quot;c&quot;\""));
        let svg = Chart::new("<script>", "x (mm)", "y & z")
            .points("</svg>", vec![(1.0, 2.0)])
            .render()
            .into_string();
        assert!(!svg.contains("<script>") && !svg.contains("</svg><"));
        assert!(svg.contains("&lt;script&gt;") && svg.contains("y &amp; z"));
    }

    #[test]
    fn ticks_are_nice_and_cover_the_data() {
        let a = Axis::new((0.3, 9.7), Scale::Linear, false);
        assert_eq!(a.ticks(), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        let a = Axis::new((-12.0, 31.0), Scale::Linear, false);
        let t = a.ticks();
        assert!(t[0] <= -12.0 && *t.last().unwrap() >= 31.0);
        assert_eq!(a.step, 5.0);
        assert!(t.windows(2).all(|w| (w[1] - w[0] - 5.0).abs() < 1e-9));
        let a = Axis::new((0.8, 40.0), Scale::Log, false);
        let t = a.ticks();
        assert_eq!(t.first().copied(), Some(0.1));
        assert!(t.contains(&2.0) && t.contains(&50.0) && t.contains(&100.0));
        assert_eq!(nice_step(0.037), 0.05);
        assert_eq!(fmt_tick(0.1 + 0.2), "0.3");
        assert_eq!(fmt_tick(-0.0), "0");
        assert_eq!(fmt_tick(1500.0), "1500");
    }

    #[test]
    fn renders_points_lines_legend_and_axes() {
        let svg = Chart::new("Force vs inclination", "inclination (mrad)", "force (kN)")
            .id("scatter-140")
            .points(
                "140 km/h",
                vec![(1.0, 10.0), (2.0, 21.0), (f64::NAN, 3.0), (3.0, 29.0)],
            )
            .line("F = 9.9 θ, R² = 0.99", vec![(0.0, 0.0), (3.0, 29.7)])
            .vline(1.0, "limit")
            .render()
            .into_string();
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>"));
        assert_eq!(svg.matches("class=\"pt\"").count(), 3, "NaN point skipped");
        assert!(svg.contains("data-n=\"3\"") && svg.contains("class=\"series line\""));
        assert!(svg.contains("inclination (mrad)") && svg.contains("force (kN)"));
        assert!(svg.contains("F = 9.9 θ, R² = 0.99") && svg.contains("class=\"legend\""));
        assert!(svg.contains("id=\"scatter-140\"") && svg.contains("class=\"ref\""));
        assert!(svg.matches("class=\"tick\"").count() >= 6);
        // Every opening tag of the data group is closed: balanced <g>.
        assert_eq!(svg.matches("<g").count(), svg.matches("</g>").count());
    }

    #[test]
    fn log_scale_drops_non_positive_and_empty_says_so() {
        let svg = Chart::new("t", "x", "y")
            .x_scale(Scale::Log)
            .points("p", vec![(0.0, 1.0), (-1.0, 1.0), (10.0, 2.0)])
            .render()
            .into_string();
        assert_eq!(svg.matches("class=\"pt\"").count(), 1);
        let empty = Chart::new("t", "x", "y")
            .points("p", vec![])
            .render()
            .into_string();
        assert!(empty.contains("no data"));
        // A single point (zero range) still gets a finite axis.
        let one = Chart::new("t", "x", "y")
            .points("p", vec![(5.0, 5.0)])
            .render()
            .into_string();
        assert!(!one.contains("NaN") && one.contains("class=\"pt\""));
    }

    #[test]
    fn legend_below_grows_the_drawing() {
        let c = Chart::new("t", "x", "y")
            .size(400.0, 300.0)
            .line("first series", vec![(0.0, 0.0), (1.0, 1.0)])
            .line("second series", vec![(0.0, 1.0), (1.0, 0.0)])
            .line(
                "third series with a long name",
                vec![(0.0, 0.5), (1.0, 0.5)],
            );
        let inside = c.clone().render().into_string();
        assert!(inside.contains("height=\"300\""));
        let below = c.legend(LegendPos::Below).render().into_string();
        // Three items of ~100–220 px do not fit one 400 px row: two rows of 16 px + 6.
        assert!(below.contains("height=\"338\""), "{}", &below[..200]);
        assert_eq!(below.matches("class=\"legend\"").count(), 1);
        assert!(below.contains("third series with a long name"));
        let floored = Chart::new("t", "x", "y")
            .y_at_least(0.0)
            .line("l", vec![(0.0, -0.6), (1.0, 50.0)])
            .render()
            .into_string();
        assert!(!floored.contains(">-10<") && !floored.contains(">-20<"));
    }

    #[test]
    fn area_and_links() {
        let mut s = Series {
            name: "density".into(),
            colour: colour(0).into(),
            mark: Mark::Area,
            points: vec![(0.0, 0.0), (1.0, 0.5), (2.0, 0.1)],
            links: vec![],
        };
        let svg = Chart::new("d", "x", "pdf")
            .series(s.clone())
            .render()
            .into_string();
        assert!(svg.contains("class=\"area\"") && svg.ends_with("</svg>"));
        s.mark = Mark::Points(3.0);
        s.links = vec!["/a?x=1&y=2".into(), "/b".into(), "/c".into()];
        let svg = Chart::new("d", "x", "pdf").series(s).render().into_string();
        assert!(svg.contains("<a href=\"/a?x=1&amp;y=2\">"));
    }

    #[test]
    fn lines_break_at_missing_values() {
        let path_of = |svg: &str| -> String {
            let at = svg.find("class=\"series line\"").expect("a line");
            let d = &svg[at..];
            let d = &d[d.find(" d=\"").expect("path data") + 4..];
            d[..d.find('"').expect("end")].to_string()
        };
        let gapped = Chart::new("t", "x", "y")
            .line(
                "p2",
                vec![
                    (1.0, 1.0),
                    (2.0, 2.0),
                    (3.0, f64::NAN),
                    (4.0, 4.0),
                    (5.0, 5.0),
                ],
            )
            .render()
            .into_string();
        let d = path_of(&gapped);
        assert_eq!(d.matches('M').count(), 2, "{d}");
        assert_eq!(d.matches('L').count(), 2, "{d}");
        assert!(gapped.contains("data-n=\"4\""));
        // Without a gap: one stroke; a point off a log scale is skipped, not a gap.
        let log = Chart::new("t", "x", "y")
            .y_scale(Scale::Log)
            .line("l", vec![(1.0, 1.0), (2.0, 0.0), (3.0, 3.0)])
            .render()
            .into_string();
        let d = path_of(&log);
        assert_eq!(
            (d.matches('M').count(), d.matches('L').count()),
            (1, 1),
            "{d}"
        );
    }
}
