//! # rollguard-plot
//!
//! The one place that owns how rollguard's figures look (campaign, replay
//! and calibration reports): a small figure API drawn with
//! [plotters](https://docs.rs/plotters)' SVG backend.
//!
//! Style, decided here once:
//! - colours from the Okabe–Ito palette ([`okabe_ito`]), colour-blind safe;
//!   legends show a swatch of each line, band or marker and never name a
//!   colour;
//! - ticks at round values: steps of 1, 2 or 5 × 10^k ([`nice_ticks`]),
//!   labelled with as many decimals as the step needs; units go in the axis
//!   titles;
//! - each panel's legend sits in its own strip between the panel title and
//!   the plot area, so it never covers data;
//! - data outside an axis range is drawn at the range's edge (clamped), as
//!   a ceiling, never outside the plot area.
//!
//! Output is deterministic: the same figure gives the same bytes (the
//! sharded campaign test compares SVGs byte for byte).
#![warn(missing_docs)]

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::element::{DashedPathElement, EmptyElement, Text};
use plotters::prelude::{
    ChartBuilder, Circle, Cross, DrawingArea, IntoDrawingArea, IntoFont, PathElement, RGBColor,
    Rectangle, SVGBackend, ShapeStyle, TextStyle, WHITE,
};
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{Color, FontTransform, TRANSPARENT};

/// Why a figure could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The drawing backend failed (plotters' message).
    #[error("drawing the figure failed: {0}")]
    Draw(String),
    /// A figure needs at least one panel and one column.
    #[error("a figure needs at least one panel and one column, found {panels} panels in {columns} columns")]
    Empty {
        /// Panels given.
        panels: usize,
        /// Columns asked for.
        columns: usize,
    },
}

/// An sRGB colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Colour(pub u8, pub u8, pub u8);

impl Colour {
    fn rgb(self) -> RGBColor {
        RGBColor(self.0, self.1, self.2)
    }
}

/// The Okabe–Ito colour-blind-safe palette (Okabe & Ito, *Color Universal
/// Design*, 2008).
pub mod okabe_ito {
    use super::Colour;
    /// Black.
    pub const BLACK: Colour = Colour(0x00, 0x00, 0x00);
    /// Orange.
    pub const ORANGE: Colour = Colour(0xE6, 0x9F, 0x00);
    /// Sky blue.
    pub const SKY_BLUE: Colour = Colour(0x56, 0xB4, 0xE9);
    /// Bluish green.
    pub const BLUISH_GREEN: Colour = Colour(0x00, 0x9E, 0x73);
    /// Yellow.
    pub const YELLOW: Colour = Colour(0xF0, 0xE4, 0x42);
    /// Blue.
    pub const BLUE: Colour = Colour(0x00, 0x72, 0xB2);
    /// Vermilion.
    pub const VERMILION: Colour = Colour(0xD5, 0x5E, 0x00);
    /// Reddish purple.
    pub const REDDISH_PURPLE: Colour = Colour(0xCC, 0x79, 0xA7);
}

/// Colours for series in order (Okabe–Ito, yellow left out: too light on
/// white).
pub const SERIES: [Colour; 7] = [
    okabe_ito::BLACK,
    okabe_ito::ORANGE,
    okabe_ito::BLUE,
    okabe_ito::BLUISH_GREEN,
    okabe_ito::VERMILION,
    okabe_ito::REDDISH_PURPLE,
    okabe_ito::SKY_BLUE,
];

/// Shading of intervals in which the monitor intervened.
pub const INTERVENTION: Colour = okabe_ito::VERMILION;
/// Opacity of that shading.
pub const INTERVENTION_OPACITY: f64 = 0.18;
/// Grey of gaps and reference lines.
pub const GREY: Colour = Colour(0x77, 0x77, 0x77);

const FONT: &str = "sans-serif";
/// Font sizes, px as plotters takes them (it writes size / 1.24 into the SVG).
const TITLE_PX: u32 = 17;
const DESC_PX: u32 = 15;
const LABEL_PX: u32 = 13;
const LEGEND_PX: u32 = 13;
/// Panel layout, px.
const TITLE_H_PX: u32 = 26;
const LEGEND_ROW_H_PX: u32 = 18;
const LEGEND_SWATCH_W_PX: i32 = 22;
const X_LABEL_AREA_PX: u32 = 42;
const Y_LABEL_AREA_PX: u32 = 62;
const MARGIN_PX: u32 = 14;
/// Room right of the plot for half the last x tick label.
const RIGHT_MARGIN_PX: u32 = 26;
const GRID: RGBColor = RGBColor(0xE4, 0xE4, 0xE4);

/// Round tick values in `[lo, hi]`: multiples of a step of 1, 2 or 5 ×
/// 10^k, the smallest such step that gives at most `max_ticks` ticks, at
/// least `min_step` (1 for counts). Returns the ticks and the decimals
/// their labels need. A non-finite or empty range gives no ticks.
pub fn nice_ticks(lo: f64, hi: f64, max_ticks: usize, min_step: f64) -> (Vec<f64>, usize) {
    if !(lo.is_finite() && hi.is_finite()) || max_ticks == 0 {
        return (Vec::new(), 0);
    }
    let (lo, hi) = (lo.min(hi), lo.max(hi));
    let span = (hi - lo).max(1e-12);
    let mut exp = (span / max_ticks as f64).log10().floor() as i32 - 1;
    loop {
        for m in [1.0, 2.0, 5.0] {
            let step = m * 10f64.powi(exp);
            if step + 1e-15 < min_step {
                continue;
            }
            let first = (lo / step - 1e-9).ceil() as i64;
            let last = (hi / step + 1e-9).floor() as i64;
            let n = (last - first + 1).max(0) as usize;
            if n <= max_ticks {
                let decimals = (-exp).max(0) as usize;
                let ticks = (first..=last).map(|k| k as f64 * step).collect();
                return (ticks, decimals);
            }
        }
        exp += 1;
        if exp > 308 {
            return (Vec::new(), 0);
        }
    }
}

/// A tick label: `decimals` decimals, and never "-0".
pub fn tick_label(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

/// How an axis chooses its ticks.
#[derive(Clone, Debug, PartialEq)]
pub enum Ticks {
    /// Round values ([`nice_ticks`]), about one per 70 px along x and
    /// 28 px along y.
    Auto,
    /// Round integers only (counts).
    Integers,
    /// These positions with these labels (categories, or a time axis with
    /// cuts).
    Custom(Vec<(f64, String)>),
}

/// One axis: its title (with the unit), range and ticks.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// Title, with the unit: "time, s".
    pub label: String,
    /// Data range shown.
    pub range: (f64, f64),
    /// Tick choice.
    pub ticks: Ticks,
    /// Grid lines at the ticks.
    pub grid: bool,
}

impl Axis {
    /// An axis over `[lo, hi]` with round ticks and grid lines. A
    /// non-finite or empty range becomes `[0, 1]` or is widened.
    pub fn new(label: &str, lo: f64, hi: f64) -> Self {
        let (lo, hi) = if lo.is_finite() && hi.is_finite() {
            (lo.min(hi), lo.max(hi))
        } else {
            (0.0, 1.0)
        };
        let hi = if hi - lo < 1e-9 { lo + 1.0 } else { hi };
        Self {
            label: label.to_string(),
            range: (lo, hi),
            ticks: Ticks::Auto,
            grid: true,
        }
    }

    /// Integer ticks only.
    pub fn integers(mut self) -> Self {
        self.ticks = Ticks::Integers;
        self
    }

    /// These ticks instead of round ones.
    pub fn custom(mut self, ticks: Vec<(f64, String)>) -> Self {
        self.ticks = Ticks::Custom(ticks);
        self
    }

    /// No grid lines.
    pub fn no_grid(mut self) -> Self {
        self.grid = false;
        self
    }

    /// The ticks, about one per `spacing_px` of the axis's `length_px`.
    fn ticks(&self, length_px: u32, spacing_px: u32) -> Vec<(f64, String)> {
        let max = (length_px / spacing_px.max(1)).clamp(2, 12) as usize;
        let (lo, hi) = self.range;
        let (ticks, decimals) = match &self.ticks {
            Ticks::Custom(t) => {
                return t
                    .iter()
                    .filter(|(x, _)| x.is_finite() && *x >= lo - 1e-9 && *x <= hi + 1e-9)
                    .cloned()
                    .collect()
            }
            Ticks::Auto => nice_ticks(lo, hi, max, 0.0),
            Ticks::Integers => nice_ticks(lo, hi, max, 1.0),
        };
        ticks
            .into_iter()
            .map(|t| (t, tick_label(t, decimals)))
            .collect()
    }

    fn clamp(&self, v: f64) -> f64 {
        v.clamp(self.range.0, self.range.1)
    }
}

/// How a line is stroked.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineStyle {
    /// Colour.
    pub colour: Colour,
    /// Width, px.
    pub width_px: u32,
    /// Dashed instead of solid.
    pub dashed: bool,
}

impl LineStyle {
    /// A solid 2-px line.
    pub const fn solid(colour: Colour) -> Self {
        Self {
            colour,
            width_px: 2,
            dashed: false,
        }
    }
    /// A dashed 2-px line.
    pub const fn dashed(colour: Colour) -> Self {
        Self {
            colour,
            width_px: 2,
            dashed: true,
        }
    }
    /// This width, px.
    pub const fn width(mut self, width_px: u32) -> Self {
        self.width_px = width_px;
        self
    }
    fn shape(&self) -> ShapeStyle {
        self.colour.rgb().stroke_width(self.width_px)
    }
}

/// A point marker's shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mark {
    /// ✕, stroked.
    Cross,
    /// A filled square.
    Square,
    /// A filled circle.
    Circle,
}

#[derive(Clone, Debug)]
enum Item {
    Line(LineStyle, Vec<Vec<(f64, f64)>>),
    HLine(LineStyle, f64),
    Points(Colour, Mark, Vec<(f64, f64)>),
    Bars(Colour, Vec<(f64, f64, f64)>),
    Bands(Colour, f64, Vec<(f64, f64, String)>),
    Labels(Colour, Vec<(f64, f64, String)>),
}

/// One plot: title, axes, what is drawn, and its legend.
#[derive(Clone, Debug)]
pub struct Panel {
    title: String,
    x: Axis,
    y: Axis,
    /// In drawing order; a label (non-empty) puts the item in the legend.
    items: Vec<(Item, String)>,
}

impl Panel {
    /// An empty panel.
    pub fn new(title: &str, x: Axis, y: Axis) -> Self {
        Self {
            title: title.to_string(),
            x,
            y,
            items: Vec::new(),
        }
    }

    /// A line through `points` (non-finite points break it); `label`
    /// names it in the legend ("" for none).
    pub fn line(&mut self, label: &str, style: LineStyle, points: &[(f64, f64)]) -> &mut Self {
        self.line_segments(label, style, vec![points.to_vec()])
    }

    /// A line drawn as separate pieces (e.g. broken at gaps in a log), one
    /// legend entry.
    pub fn line_segments(
        &mut self,
        label: &str,
        style: LineStyle,
        segments: Vec<Vec<(f64, f64)>>,
    ) -> &mut Self {
        let mut pieces = Vec::new();
        for seg in segments {
            let mut cur = Vec::new();
            for p in seg {
                if p.0.is_finite() && p.1.is_finite() {
                    cur.push((p.0, p.1));
                } else if !cur.is_empty() {
                    pieces.push(std::mem::take(&mut cur));
                }
            }
            if !cur.is_empty() {
                pieces.push(cur);
            }
        }
        self.items
            .push((Item::Line(style, pieces), label.to_string()));
        self
    }

    /// A horizontal line across the plot at `y` (a limit, a threshold),
    /// named in the legend by `label`.
    pub fn hline(&mut self, label: &str, style: LineStyle, y: f64) -> &mut Self {
        if y.is_finite() {
            self.items.push((Item::HLine(style, y), label.to_string()));
        }
        self
    }

    /// Markers at `points`.
    pub fn points(
        &mut self,
        label: &str,
        colour: Colour,
        mark: Mark,
        points: &[(f64, f64)],
    ) -> &mut Self {
        let pts = points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        self.items
            .push((Item::Points(colour, mark, pts), label.to_string()));
        self
    }

    /// A short text beside each point (x, y, text), up and to the right of
    /// it, drawn over everything else (e.g. which setting a marker is);
    /// never in the legend.
    pub fn labels(&mut self, colour: Colour, labels: &[(f64, f64, String)]) -> &mut Self {
        let labels = labels
            .iter()
            .filter(|(x, y, _)| x.is_finite() && y.is_finite())
            .cloned()
            .collect();
        self.items
            .push((Item::Labels(colour, labels), String::new()));
        self
    }

    /// Bars from y = 0: (left x, right x, height).
    pub fn bars(&mut self, label: &str, colour: Colour, bars: &[(f64, f64, f64)]) -> &mut Self {
        let bars = bars
            .iter()
            .copied()
            .filter(|(a, b, h)| a.is_finite() && b.is_finite() && h.is_finite())
            .collect();
        self.items
            .push((Item::Bars(colour, bars), label.to_string()));
        self
    }

    /// Full-height shading of x intervals (at least 1 px wide), each with
    /// an optional note written upright inside it; drawn under the data.
    pub fn bands(
        &mut self,
        label: &str,
        colour: Colour,
        opacity: f64,
        spans: &[(f64, f64, String)],
    ) -> &mut Self {
        let spans = spans
            .iter()
            .filter(|(a, b, _)| a.is_finite() && b.is_finite())
            .cloned()
            .collect();
        self.items
            .push((Item::Bands(colour, opacity, spans), label.to_string()));
        self
    }

    /// Legend entries, in order, each label once (the first item's swatch).
    fn legend(&self) -> Vec<(&str, &Item)> {
        let mut out: Vec<(&str, &Item)> = Vec::new();
        for (item, label) in &self.items {
            if !label.is_empty() && !out.iter().any(|(l, _)| *l == label) {
                out.push((label, item));
            }
        }
        out
    }

    /// Legend rows needed in a panel `width_px` wide.
    fn legend_rows(&self, width_px: u32) -> u32 {
        let avail = width_px.saturating_sub(Y_LABEL_AREA_PX + MARGIN_PX) as i32;
        let mut rows = 0;
        let mut x = avail; // forces a first row
        for (label, _) in self.legend() {
            let w = legend_entry_w(label);
            if x + w > avail {
                rows += 1;
                x = 0;
            }
            x += w;
        }
        rows
    }
}

fn text_w_px(s: &str, size_px: u32) -> i32 {
    // A sans-serif glyph averages about 0.56 em; the SVG font size is
    // plotters' size / 1.24.
    (s.chars().count() as f64 * 0.56 * f64::from(size_px) / 1.24).ceil() as i32
}

fn legend_entry_w(label: &str) -> i32 {
    LEGEND_SWATCH_W_PX + 6 + text_w_px(label, LEGEND_PX) + 18
}

/// A figure: panels of one size on a grid, filled row by row.
#[derive(Clone, Debug)]
pub struct Figure {
    columns: usize,
    panel_px: (u32, u32),
    panels: Vec<Panel>,
}

fn draw_err<E: std::fmt::Debug>(e: E) -> PlotError {
    PlotError::Draw(format!("{e:?}"))
}

/// A linear axis whose ticks are ours ([`Axis::ticks`]), not plotters'.
#[derive(Clone)]
struct Ticked {
    lo: f64,
    hi: f64,
    ticks: Vec<f64>,
}

impl Ranged for Ticked {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let f = (v - self.lo) / (self.hi - self.lo);
        let f = if f.is_finite() {
            f.clamp(-1.0, 2.0)
        } else {
            0.0
        };
        limit.0 + (f64::from(limit.1 - limit.0) * f).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, _hint: Hint) -> Vec<f64> {
        self.ticks.clone()
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

impl Figure {
    /// A figure of `columns` columns of panels, each `panel_px` (width,
    /// height) px including its title, legend and axis labels.
    pub fn new(columns: usize, panel_px: (u32, u32)) -> Self {
        Self {
            columns,
            panel_px,
            panels: Vec::new(),
        }
    }

    /// Adds a panel.
    pub fn push(&mut self, panel: Panel) -> &mut Self {
        self.panels.push(panel);
        self
    }

    /// The SVG document.
    pub fn to_svg(&self) -> Result<String, PlotError> {
        if self.panels.is_empty() || self.columns == 0 {
            return Err(PlotError::Empty {
                panels: self.panels.len(),
                columns: self.columns,
            });
        }
        let cols = self.columns.min(self.panels.len());
        let rows = self.panels.len().div_ceil(cols);
        let (pw, ph) = self.panel_px;
        let legend_rows = self
            .panels
            .iter()
            .map(|p| p.legend_rows(pw))
            .max()
            .unwrap_or(0);
        let mut out = String::new();
        {
            let size = (pw * cols as u32, ph * rows as u32);
            let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
            root.fill(&WHITE).map_err(draw_err)?;
            let areas = root.split_evenly((rows, cols));
            for (area, panel) in areas.iter().zip(&self.panels) {
                draw_panel(area, panel, legend_rows)?;
            }
            root.present().map_err(draw_err)?;
        }
        Ok(out)
    }
}

fn font(size_px: u32) -> TextStyle<'static> {
    (FONT, size_px).into_font().into()
}

fn draw_panel(area: &Area<'_>, p: &Panel, legend_rows: u32) -> Result<(), PlotError> {
    let (w_px, _) = area.dim_in_pixel();
    let (title_area, rest) = area.split_vertically(TITLE_H_PX);
    title_area
        .draw_text(
            &p.title,
            &font(TITLE_PX).pos(Pos::new(HPos::Center, VPos::Center)),
            ((w_px / 2) as i32, (TITLE_H_PX / 2) as i32 + 2),
        )
        .map_err(draw_err)?;
    let legend_h = legend_rows * LEGEND_ROW_H_PX + if legend_rows > 0 { 4 } else { 0 };
    let (legend_area, plot_area) = rest.split_vertically(legend_h);
    draw_legend(&legend_area, p, w_px)?;

    let (_, plot_h) = plot_area.dim_in_pixel();
    let x_len = w_px.saturating_sub(Y_LABEL_AREA_PX + RIGHT_MARGIN_PX);
    let y_len = plot_h.saturating_sub(X_LABEL_AREA_PX + MARGIN_PX / 2);
    let xt = p.x.ticks(x_len, 70);
    let yt = p.y.ticks(y_len, 28);
    let (x0, x1) = p.x.range;
    let (y0, y1) = p.y.range;
    let mut chart = ChartBuilder::on(&plot_area)
        .margin_right(RIGHT_MARGIN_PX)
        .margin_top(MARGIN_PX / 2)
        .x_label_area_size(X_LABEL_AREA_PX)
        .y_label_area_size(Y_LABEL_AREA_PX)
        .build_cartesian_2d(
            Ticked {
                lo: x0,
                hi: x1,
                ticks: xt.iter().map(|t| t.0).collect(),
            },
            Ticked {
                lo: y0,
                hi: y1,
                ticks: yt.iter().map(|t| t.0).collect(),
            },
        )
        .map_err(draw_err)?;
    let label_of = |ticks: &[(f64, String)], v: f64| -> String {
        ticks
            .iter()
            .min_by(|a, b| (a.0 - v).abs().total_cmp(&(b.0 - v).abs()))
            .map(|t| t.1.clone())
            .unwrap_or_default()
    };
    let fx = |v: &f64| label_of(&xt, *v);
    let fy = |v: &f64| label_of(&yt, *v);
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(p.x.label.as_str())
        .y_desc(p.y.label.as_str())
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .axis_desc_style(font(DESC_PX))
        .label_style(font(LABEL_PX))
        .bold_line_style(GRID)
        .light_line_style(TRANSPARENT);
    if !p.x.grid {
        mesh.disable_x_mesh();
    }
    if !p.y.grid {
        mesh.disable_y_mesh();
    }
    mesh.draw().map_err(draw_err)?;

    let cx = |x: f64| p.x.clamp(x);
    let cy = |y: f64| p.y.clamp(y);
    // Bands first (under everything), then bars, lines, limits, markers.
    for (item, _) in &p.items {
        if let Item::Bands(colour, opacity, spans) = item {
            let px_per_x = f64::from(x_len) / (x1 - x0);
            for (a, b, note) in spans {
                let (a, b) = (cx(*a), cx(*b));
                let b = b.max(a + 1.0 / px_per_x);
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(a, y1), (b, y0)],
                        colour.rgb().mix(*opacity).filled(),
                    )))
                    .map_err(draw_err)?;
                if !note.is_empty() {
                    let style = font(LABEL_PX - 2)
                        .transform(FontTransform::Rotate270)
                        .pos(Pos::new(HPos::Right, VPos::Center));
                    chart
                        .draw_series(std::iter::once(
                            EmptyElement::at(((a + b) / 2.0, y1))
                                + Text::new(note.clone(), (0, 6), style),
                        ))
                        .map_err(draw_err)?;
                }
            }
        }
    }
    for (item, _) in &p.items {
        match item {
            Item::Bars(colour, bars) => {
                chart
                    .draw_series(bars.iter().map(|(a, b, h)| {
                        Rectangle::new([(cx(*a), cy(*h)), (cx(*b), cy(0.0))], colour.rgb().filled())
                    }))
                    .map_err(draw_err)?;
            }
            Item::Line(style, pieces) => {
                for piece in pieces {
                    let pts: Vec<(f64, f64)> =
                        piece.iter().map(|(x, y)| (cx(*x), cy(*y))).collect();
                    if style.dashed {
                        chart
                            .draw_series(std::iter::once(DashedPathElement::new(
                                pts,
                                7,
                                5,
                                style.shape(),
                            )))
                            .map_err(draw_err)?;
                    } else {
                        chart
                            .draw_series(std::iter::once(PathElement::new(pts, style.shape())))
                            .map_err(draw_err)?;
                    }
                }
            }
            _ => {}
        }
    }
    for (item, _) in &p.items {
        match item {
            Item::HLine(style, y) => {
                let pts = vec![(x0, cy(*y)), (x1, cy(*y))];
                chart
                    .draw_series(std::iter::once(DashedPathElement::new(
                        pts,
                        9,
                        5,
                        style.shape(),
                    )))
                    .map_err(draw_err)?;
            }
            Item::Points(colour, mark, pts) => {
                let c = colour.rgb();
                let at = pts.iter().map(|&(x, y)| EmptyElement::at((cx(x), cy(y))));
                match mark {
                    Mark::Cross => chart
                        .draw_series(at.map(|e| e + Cross::new((0, 0), 5, c.stroke_width(3))))
                        .map(|_| ()),
                    Mark::Square => chart
                        .draw_series(at.map(|e| e + Rectangle::new([(-3, -3), (3, 3)], c.filled())))
                        .map(|_| ()),
                    Mark::Circle => chart
                        .draw_series(at.map(|e| e + Circle::new((0, 0), 4, c.filled())))
                        .map(|_| ()),
                }
                .map_err(draw_err)?;
            }
            _ => {}
        }
    }
    for (item, _) in &p.items {
        if let Item::Labels(colour, labels) = item {
            let rgb = colour.rgb();
            let style = font(LABEL_PX - 2)
                .color(&rgb)
                .pos(Pos::new(HPos::Left, VPos::Bottom));
            chart
                .draw_series(labels.iter().map(|(x, y, text)| {
                    EmptyElement::at((cx(*x), cy(*y)))
                        + Text::new(text.clone(), (5, -4), style.clone())
                }))
                .map_err(draw_err)?;
        }
    }
    Ok(())
}

/// A marker centred on `at`, px, drawn on `area`.
fn draw_mark(area: &Area<'_>, at: (i32, i32), colour: Colour, mark: Mark) -> Result<(), PlotError> {
    let c = colour.rgb();
    match mark {
        Mark::Cross => area.draw(&Cross::new(at, 5, c.stroke_width(3))),
        Mark::Square => area.draw(&Rectangle::new(
            [(at.0 - 3, at.1 - 3), (at.0 + 3, at.1 + 3)],
            c.filled(),
        )),
        Mark::Circle => area.draw(&Circle::new(at, 4, c.filled())),
    }
    .map_err(draw_err)
}

fn draw_legend(area: &Area<'_>, p: &Panel, w_px: u32) -> Result<(), PlotError> {
    let left = Y_LABEL_AREA_PX as i32;
    let avail = w_px.saturating_sub(Y_LABEL_AREA_PX + MARGIN_PX) as i32;
    let (mut x, mut row) = (avail, -1i32);
    for (label, item) in p.legend() {
        let w = legend_entry_w(label);
        if x + w > avail {
            row += 1;
            x = 0;
        }
        let y = row * LEGEND_ROW_H_PX as i32 + LEGEND_ROW_H_PX as i32 / 2 + 2;
        let sx = left + x;
        let swatch_end = sx + LEGEND_SWATCH_W_PX;
        match item {
            Item::Line(style, _) | Item::HLine(style, _) => {
                if style.dashed || matches!(item, Item::HLine(..)) {
                    area.draw(&DashedPathElement::new(
                        [(sx, y), (swatch_end, y)],
                        6,
                        3,
                        style.shape(),
                    ))
                } else {
                    area.draw(&PathElement::new(
                        vec![(sx, y), (swatch_end, y)],
                        style.shape(),
                    ))
                }
            }
            .map_err(draw_err)?,
            Item::Points(colour, mark, _) => {
                draw_mark(area, (sx + LEGEND_SWATCH_W_PX / 2, y), *colour, *mark)?
            }
            Item::Bars(colour, _) => area
                .draw(&Rectangle::new(
                    [(sx + 4, y - 6), (swatch_end - 4, y + 6)],
                    colour.rgb().filled(),
                ))
                .map_err(draw_err)?,
            Item::Bands(colour, opacity, _) => area
                .draw(&Rectangle::new(
                    [(sx, y - 7), (swatch_end, y + 7)],
                    colour.rgb().mix(*opacity).filled(),
                ))
                .map_err(draw_err)?,
            // Never labelled, so never in the legend.
            Item::Labels(..) => {}
        }
        area.draw_text(
            label,
            &font(LEGEND_PX).pos(Pos::new(HPos::Left, VPos::Center)),
            (swatch_end + 6, y),
        )
        .map_err(draw_err)?;
        x += w;
    }
    Ok(())
}

/// Reading a written figure back, for tests of the reports: the text
/// elements and the numeric tick labels per axis.
pub mod inspect {
    /// One `<text>` element.
    #[derive(Clone, Debug, PartialEq)]
    pub struct Text {
        /// Anchor point, px.
        pub x: i64,
        /// Anchor point, px.
        pub y: i64,
        /// `start`, `middle` or `end`.
        pub anchor: String,
        /// Written turned (a y-axis title, a note in a band).
        pub rotated: bool,
        /// Its text, unescaped.
        pub content: String,
    }

    fn attr(tag: &str, name: &str) -> Option<String> {
        let at = tag.find(&format!(" {name}=\""))? + name.len() + 3;
        Some(tag[at..].split_once('"')?.0.to_string())
    }

    /// Every text element, in document order.
    pub fn texts(svg: &str) -> Vec<Text> {
        svg.split("<text")
            .skip(1)
            .filter_map(|t| {
                let (tag, rest) = t.split_once('>')?;
                let body = rest.split_once("</text>")?.0;
                Some(Text {
                    x: attr(tag, "x")?.parse().ok()?,
                    y: attr(tag, "y")?.parse().ok()?,
                    anchor: attr(tag, "text-anchor").unwrap_or_default(),
                    rotated: attr(tag, "transform").is_some(),
                    content: body
                        .trim()
                        .replace("&lt;", "<")
                        .replace("&gt;", ">")
                        .replace("&quot;", "\"")
                        .replace("&apos;", "'")
                        .replace("&amp;", "&"),
                })
            })
            .collect()
    }

    /// One `<polyline>`: its stroke colour (`#RRGGBB`) and points, px.
    #[derive(Clone, Debug, PartialEq)]
    pub struct Polyline {
        /// Stroke colour as written.
        pub stroke: String,
        /// Points, px.
        pub points: Vec<(i64, i64)>,
    }

    /// Every polyline (lines, dashes, legend swatches), in document order.
    pub fn polylines(svg: &str) -> Vec<Polyline> {
        svg.split("<polyline")
            .skip(1)
            .filter_map(|t| {
                let tag = t.split_once('>')?.0;
                let points = attr(tag, "points")?
                    .split_whitespace()
                    .filter_map(|p| {
                        let (x, y) = p.split_once(',')?;
                        Some((x.parse().ok()?, y.parse().ok()?))
                    })
                    .collect();
                Some(Polyline {
                    stroke: attr(tag, "stroke").unwrap_or_default(),
                    points,
                })
            })
            .collect()
    }

    /// How many text elements read exactly `s`.
    pub fn count_text(svg: &str, s: &str) -> usize {
        texts(svg).iter().filter(|t| t.content == s).count()
    }

    /// The numeric tick labels of each axis: a run of numbers written one
    /// after another centred on one baseline (an x axis) or ending on one
    /// column (a y axis). Runs of fewer than two are left out.
    pub fn axis_ticks(svg: &str) -> Vec<Vec<f64>> {
        let mut groups: Vec<((bool, i64), Vec<f64>)> = Vec::new();
        for t in texts(svg).into_iter().filter(|t| !t.rotated) {
            let Ok(v) = t.content.parse::<f64>() else {
                continue;
            };
            let key = match t.anchor.as_str() {
                "middle" => (true, t.y),
                "end" => (false, t.x),
                _ => continue,
            };
            match groups.last_mut() {
                Some((k, g)) if *k == key => g.push(v),
                _ => groups.push((key, vec![v])),
            }
        }
        groups
            .into_iter()
            .map(|(_, g)| g)
            .filter(|g| g.len() >= 2)
            .collect()
    }

    /// Ticks are round: sorted, one step of 1, 2 or 5 × 10^k apart, each a
    /// multiple of the step.
    pub fn round_ticks(ticks: &[f64]) -> bool {
        let mut t = ticks.to_vec();
        t.sort_by(f64::total_cmp);
        t.dedup();
        if t.len() < 2 {
            return true;
        }
        let step = t[1] - t[0];
        if !(step.is_finite() && step > 0.0) {
            return false;
        }
        let k = step.log10().floor();
        let m = step / 10f64.powf(k);
        let tol = step * 1e-6;
        [1.0, 2.0, 5.0, 10.0].iter().any(|s| (m - s).abs() < 1e-6)
            && t.windows(2).all(|w| (w[1] - w[0] - step).abs() < tol)
            && t.iter()
                .all(|v| ((v / step) - (v / step).round()).abs() < 1e-6)
    }
}

#[cfg(test)]
mod tests {
    use super::inspect::{axis_ticks, count_text, round_ticks, texts};
    use super::*;

    #[test]
    fn ticks_are_multiples_of_one_two_or_five_times_a_power_of_ten() {
        for (lo, hi, n) in [
            (0.0, 9.42, 8),
            (0.0, 1.2, 6),
            (-0.58, -0.32, 5),
            (1.05, 6.0, 6),
            (0.0, 1.58, 5),
            (-2.42, 3.57, 5),
            (0.0, 3601.44, 10),
            (0.0, 1e-3, 4),
        ] {
            let (ticks, decimals) = nice_ticks(lo, hi, n, 0.0);
            assert!(ticks.len() >= 2 && ticks.len() <= n, "{lo} {hi}: {ticks:?}");
            assert!(round_ticks(&ticks), "{ticks:?}");
            let step = ticks[1] - ticks[0];
            for t in &ticks {
                assert!(*t >= lo - 1e-9 && *t <= hi + 1e-9);
                let label: f64 = tick_label(*t, decimals).parse().unwrap();
                assert!((label - t).abs() <= step * 1e-6, "{t} labelled {label}");
            }
        }
        // The old writer's ticks were not.
        assert!(!round_ticks(&[0.0, 1.18, 2.35, 3.53]));
        assert!(!round_ticks(&[-0.58, -0.53, -0.48]));
        // Integer axes step by whole numbers.
        let (t, d) = nice_ticks(0.0, 1.0, 10, 1.0);
        assert_eq!((t, d), (vec![0.0, 1.0], 0));
        assert_eq!(tick_label(-0.0001, 2), "0.00");
        assert!(nice_ticks(f64::NAN, 1.0, 5, 0.0).0.is_empty());
    }

    fn figure() -> String {
        let mut p = Panel::new(
            "index",
            Axis::new("time, s", 0.0, 9.42),
            Axis::new("index", 0.0, 1.2),
        );
        p.bands(
            "intervening",
            INTERVENTION,
            INTERVENTION_OPACITY,
            &[(1.0, 2.0, String::new()), (3.0, 3.2, "gap 60 s".into())],
        )
        .line(
            "index now",
            LineStyle::solid(okabe_ito::BLUE),
            &[(0.0, 0.2), (5.0, f64::NAN), (6.0, 2.0), (9.0, 0.5)],
        )
        .hline("ρ_max 0.8", LineStyle::dashed(GREY), 0.8)
        .points("rolled over", okabe_ito::BLACK, Mark::Cross, &[(9.0, 0.5)])
        .points("rolled over", okabe_ito::ORANGE, Mark::Cross, &[(8.0, 0.5)]);
        let mut f = Figure::new(1, (820, 300));
        f.push(p);
        f.to_svg().unwrap()
    }

    #[test]
    fn a_figure_labels_round_ticks_and_each_legend_entry_once() {
        let svg = figure();
        assert!(svg.starts_with("<svg"), "{}", &svg[..80]);
        for label in [
            "index now",
            "ρ_max 0.8",
            "intervening",
            "gap 60 s",
            "time, s",
        ] {
            assert_eq!(count_text(&svg, label), 1, "{label}: {:?}", texts(&svg));
        }
        assert_eq!(count_text(&svg, "rolled over"), 1);
        let axes = axis_ticks(&svg);
        assert_eq!(axes.len(), 2, "{axes:?}");
        for a in &axes {
            assert!(a.len() >= 3 && round_ticks(a), "{a:?}");
        }
        // No colour is named in a legend.
        for c in ["red", "blue", "orange", "black", "grey", "green"] {
            assert!(!texts(&svg).iter().any(|t| t.content.contains(c)), "{c}");
        }
        // Deterministic.
        assert_eq!(svg, figure());
    }

    #[test]
    fn an_empty_figure_is_an_error_not_a_panic() {
        assert!(matches!(
            Figure::new(1, (100, 100)).to_svg(),
            Err(PlotError::Empty { .. })
        ));
        let mut f = Figure::new(0, (300, 200));
        assert!(f.to_svg().is_err());
        // A panel with non-finite ranges and data draws.
        f = Figure::new(2, (300, 200));
        let mut p = Panel::new("x", Axis::new("a", f64::NAN, 1.0), Axis::new("b", 2.0, 2.0));
        p.line(
            "l",
            LineStyle::solid(okabe_ito::BLACK),
            &[(f64::INFINITY, 0.0)],
        );
        f.push(p);
        assert!(f.to_svg().is_ok());
    }
}
