//! # rollguard-plot
//!
//! A tiny SVG writer for rollguard's reports (campaign and calibration
//! plots), so that no plotting stack enters the build.
#![warn(missing_docs)]

use std::fmt::Write;

/// Fill of shaded intervals ([`Axes::shade_x`]).
pub const INTERVENTION_FILL: &str = "#D55E00";

/// Colours per series, colour-blind safe (Okabe–Ito).
pub const PALETTE: [&str; 6] = [
    "#000000", "#E69F00", "#0072B2", "#009E73", "#D55E00", "#CC79A7",
];

/// An SVG document being written.
pub struct Svg {
    body: String,
    width: f64,
    height: f64,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

impl Svg {
    /// A blank canvas, px.
    pub fn new(width: f64, height: f64) -> Self {
        Self {
            body: String::new(),
            width,
            height,
        }
    }

    /// A line segment.
    pub fn line(&mut self, x1: f64, y1: f64, x2: f64, y2: f64, color: &str, width: f64) {
        let _ = writeln!(
            self.body,
            r#"<line x1="{x1:.1}" y1="{y1:.1}" x2="{x2:.1}" y2="{y2:.1}" stroke="{color}" stroke-width="{width}"/>"#
        );
    }

    /// A polyline through the points.
    pub fn polyline(&mut self, pts: &[(f64, f64)], color: &str, width: f64) {
        let mut d = String::new();
        for (x, y) in pts.iter().filter(|(x, y)| x.is_finite() && y.is_finite()) {
            let _ = write!(d, "{x:.1},{y:.1} ");
        }
        let _ = writeln!(
            self.body,
            r#"<polyline points="{d}" fill="none" stroke="{color}" stroke-width="{width}"/>"#
        );
    }

    /// A filled rectangle.
    pub fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, fill: &str, opacity: f64) {
        let _ = writeln!(
            self.body,
            r#"<rect x="{x:.1}" y="{y:.1}" width="{w:.1}" height="{h:.1}" fill="{fill}" fill-opacity="{opacity}"/>"#
        );
    }

    /// Text; `anchor` is start, middle or end.
    pub fn text(&mut self, x: f64, y: f64, s: &str, size: f64, anchor: &str) {
        let _ = writeln!(
            self.body,
            r#"<text x="{x:.1}" y="{y:.1}" font-size="{size}" font-family="sans-serif" text-anchor="{anchor}">{}</text>"#,
            esc(s)
        );
    }

    /// The finished document.
    pub fn finish(self) -> String {
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n{}</svg>\n",
            self.body,
            w = self.width,
            h = self.height
        )
    }
}

/// A rectangular plot area with data ranges.
#[derive(Clone, Copy, Debug)]
pub struct Axes {
    /// Pixel box: left, top, width, height.
    pub px: (f64, f64, f64, f64),
    /// Data x range.
    pub x: (f64, f64),
    /// Data y range.
    pub y: (f64, f64),
}

impl Axes {
    /// Data → pixel x.
    pub fn sx(&self, x: f64) -> f64 {
        self.px.0 + (x - self.x.0) / (self.x.1 - self.x.0).max(1e-12) * self.px.2
    }
    /// Data → pixel y.
    pub fn sy(&self, y: f64) -> f64 {
        self.px.1 + self.px.3 - (y - self.y.0) / (self.y.1 - self.y.0).max(1e-12) * self.px.3
    }

    /// Shades the full height of the plot between data x0 and x1 (at least
    /// half a pixel wide): an interval such as a monitor intervention.
    pub fn shade_x(&self, svg: &mut Svg, x0: f64, x1: f64) {
        let (l, r) = (self.sx(x0), self.sx(x1));
        svg.rect(
            l,
            self.px.1,
            (r - l).max(0.5),
            self.px.3,
            INTERVENTION_FILL,
            0.2,
        );
    }

    /// Frame, ticks and labels.
    pub fn draw(
        &self,
        svg: &mut Svg,
        title: &str,
        xlabel: &str,
        ylabel: &str,
        xticks: usize,
        yticks: usize,
    ) {
        let (l, t, w, h) = self.px;
        svg.line(l, t + h, l + w, t + h, "#000", 1.0);
        svg.line(l, t, l, t + h, "#000", 1.0);
        svg.text(l + w / 2.0, t - 8.0, title, 13.0, "middle");
        svg.text(l + w / 2.0, t + h + 34.0, xlabel, 11.0, "middle");
        let _ = writeln!(
            svg.body,
            r#"<text x="{x:.1}" y="{y:.1}" font-size="11" font-family="sans-serif" text-anchor="middle" transform="rotate(-90 {x:.1} {y:.1})">{}</text>"#,
            esc(ylabel),
            x = l - 34.0,
            y = t + h / 2.0
        );
        for i in (0..=xticks).filter(|_| xticks > 0) {
            let x = self.x.0 + (self.x.1 - self.x.0) * i as f64 / xticks.max(1) as f64;
            svg.line(self.sx(x), t + h, self.sx(x), t + h + 4.0, "#000", 1.0);
            svg.text(self.sx(x), t + h + 16.0, &tick(x), 10.0, "middle");
        }
        for i in 0..=yticks {
            let y = self.y.0 + (self.y.1 - self.y.0) * i as f64 / yticks.max(1) as f64;
            svg.line(l - 4.0, self.sy(y), l, self.sy(y), "#000", 1.0);
            svg.line(l, self.sy(y), l + w, self.sy(y), "#eee", 1.0);
            svg.text(l - 6.0, self.sy(y) + 3.0, &tick(y), 10.0, "end");
        }
    }
}

fn tick(v: f64) -> String {
    if (v - v.round()).abs() < 1e-9 {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}
