//! Figures: one small description type, drawn by plotters to SVG and PNG alike.
//!
//! Text in the PNG files is rendered with the DejaVu Sans font shipped in `data/fonts/`
//! (through plotters' pure-Rust `ab_glyph` backend), so figures need no system fonts.

use std::path::{Path, PathBuf};
use std::sync::Once;

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;
use plotters::style::colors::colormaps::ViridisRGB;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Style {
    /// A solid polyline.
    Line,
    /// A dashed polyline.
    Dashed,
    /// Unconnected dots.
    Points,
}

/// One labelled series of (x, y) points.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text; empty for no legend entry.
    pub label: String,
    /// The points.
    pub points: Vec<(f64, f64)>,
    /// Index into the palette.
    pub color: usize,
    /// Line, dashes or points.
    pub style: Style,
}

impl Series {
    /// A solid line.
    pub fn line(label: &str, color: usize, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.to_owned(),
            points,
            color,
            style: Style::Line,
        }
    }
    /// A dashed line.
    pub fn dashed(label: &str, color: usize, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.to_owned(),
            points,
            color,
            style: Style::Dashed,
        }
    }
    /// Dots.
    pub fn points(label: &str, color: usize, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.to_owned(),
            points,
            color,
            style: Style::Points,
        }
    }
}

/// A scalar field on a regular grid, drawn as coloured cells under the series.
#[derive(Clone, Debug)]
pub struct Heatmap {
    /// x range of the grid.
    pub x: (f64, f64),
    /// y range of the grid.
    pub y: (f64, f64),
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// Values, row-major with x fastest: `values[j * nx + i]`.
    pub values: Vec<f64>,
}

/// A 2-D chart.
#[derive(Clone, Debug, Default)]
pub struct Chart {
    /// Title above the plot.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// The series, drawn in order.
    pub series: Vec<Series>,
    /// Optional background field.
    pub heatmap: Option<Heatmap>,
    /// Fixed x range; otherwise the data's range with a margin.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range; otherwise the data's range with a margin.
    pub y_range: Option<(f64, f64)>,
    /// Equal scales on both axes (for paths in the plane).
    pub equal_aspect: bool,
}

/// The palette of every figure: the eight colours of Okabe & Ito's colour-blind-safe
/// set, with its yellow (hard to see on white) replaced by a neutral grey. A series names
/// its colour by one of the constants below; no two labelled series of a chart may share
/// both colour and style ([`save`] refuses such a chart), so every legend entry is
/// distinguishable.
const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(230, 159, 0),   // orange
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(86, 180, 233),  // sky blue
    RGBColor(0, 0, 0),       // black
    RGBColor(110, 110, 110), // grey
];

/// Palette index: blue.
pub const BLUE: usize = 0;
/// Palette index: vermillion.
pub const VERMILLION: usize = 1;
/// Palette index: bluish green (the goal, in every figure that has one).
pub const GREEN: usize = 2;
/// Palette index: orange.
pub const ORANGE: usize = 3;
/// Palette index: reddish purple.
pub const PURPLE: usize = 4;
/// Palette index: black.
pub const BLACK_INK: usize = 6;
/// Palette index: grey (measurements, thresholds, set-points).
pub const GREY: usize = 7;

/// The labelled series of `chart` that share colour and style with an earlier one.
fn clashes(chart: &Chart) -> Vec<String> {
    let labelled: Vec<&Series> = chart
        .series
        .iter()
        .filter(|s| !s.label.is_empty())
        .collect();
    let mut out = Vec::new();
    for (i, a) in labelled.iter().enumerate() {
        if let Some(b) = labelled[..i].iter().find(|b| {
            b.color % PALETTE.len() == a.color % PALETTE.len()
                && b.style == a.style
                && b.label != a.label
        }) {
            out.push(format!("`{}` looks like `{}`", a.label, b.label));
        }
    }
    out
}

/// A point on an ellipse {p : (p−c)ᵀ S⁻¹ (p−c) = k²} for a 2×2 covariance `s`, as a
/// closed polyline of `n` points.
pub fn ellipse(c: (f64, f64), s: [[f64; 2]; 2], k: f64, n: usize) -> Vec<(f64, f64)> {
    let (a, b, d) = (s[0][0], s[0][1], s[1][1]);
    // Cholesky factor L with L Lᵀ = S maps the unit circle onto the 1-σ ellipse.
    let l11 = a.max(0.0).sqrt();
    let l21 = if l11 > 0.0 { b / l11 } else { 0.0 };
    let l22 = (d - l21 * l21).max(0.0).sqrt();
    (0..=n)
        .map(|i| {
            let t = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
            let (u, v) = (k * t.cos(), k * t.sin());
            (c.0 + l11 * u, c.1 + l21 * u + l22 * v)
        })
        .collect()
}

/// A circle of radius `r` about `c`.
pub fn circle(c: (f64, f64), r: f64, n: usize) -> Vec<(f64, f64)> {
    ellipse(c, [[r * r, 0.0], [0.0, r * r]], 1.0, n)
}

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../data/fonts/DejaVuSans.ttf");
        // A font that fails to parse would only cost the PNG its text; the SVG is unaffected.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, bytes);
    });
}

/// Writes `chart` to `dir/stem.svg` and `dir/stem.png`, returning both paths.
pub fn save(chart: &Chart, dir: &Path, stem: &str) -> Result<Vec<PathBuf>> {
    let c = clashes(chart);
    if !c.is_empty() {
        return Err(anyhow!("figure {stem}: {}", c.join("; ")));
    }
    register_font();
    std::fs::create_dir_all(dir)?;
    let svg = dir.join(format!("{stem}.svg"));
    let png = dir.join(format!("{stem}.png"));
    let size = (900, 640);
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        draw(&root, chart)?;
        root.present()
            .map_err(|e| anyhow!("writing {}: {e}", svg.display()))?;
    }
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        draw(&root, chart)?;
        root.present()
            .map_err(|e| anyhow!("writing {}: {e}", png.display()))?;
    }
    Ok(vec![svg, png])
}

fn data_range(chart: &Chart) -> ((f64, f64), (f64, f64)) {
    let mut xr = (f64::INFINITY, f64::NEG_INFINITY);
    let mut yr = (f64::INFINITY, f64::NEG_INFINITY);
    for s in &chart.series {
        for &(x, y) in &s.points {
            if x.is_finite() && y.is_finite() {
                xr = (xr.0.min(x), xr.1.max(x));
                yr = (yr.0.min(y), yr.1.max(y));
            }
        }
    }
    if let Some(h) = &chart.heatmap {
        xr = (xr.0.min(h.x.0), xr.1.max(h.x.1));
        yr = (yr.0.min(h.y.0), yr.1.max(h.y.1));
    }
    let pad = |r: (f64, f64)| {
        if !r.0.is_finite() {
            return (0.0, 1.0);
        }
        let w = (r.1 - r.0).max(1e-9);
        (r.0 - 0.05 * w, r.1 + 0.05 * w)
    };
    let mut x = chart.x_range.unwrap_or_else(|| pad(xr));
    let mut y = chart.y_range.unwrap_or_else(|| pad(yr));
    if chart.equal_aspect {
        // Plot area is about 780×540 px; widen the narrower axis to keep 1 m = 1 m.
        let aspect = 780.0 / 540.0;
        let (w, h) = (x.1 - x.0, y.1 - y.0);
        if w / h < aspect {
            let extra = (h * aspect - w) / 2.0;
            x = (x.0 - extra, x.1 + extra);
        } else {
            let extra = (w / aspect - h) / 2.0;
            y = (y.0 - extra, y.1 + extra);
        }
    }
    (x, y)
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, chart: &Chart) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing: {err:?}");
    root.fill(&WHITE).map_err(e)?;
    let (xr, yr) = data_range(chart);
    let mut ctx = ChartBuilder::on(root)
        .caption(&chart.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(e)?;
    ctx.configure_mesh()
        .x_desc(&chart.x_label)
        .y_desc(&chart.y_label)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(e)?;

    if let Some(h) = &chart.heatmap {
        let (lo, hi) = h
            .values
            .iter()
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let dx = (h.x.1 - h.x.0) / h.nx as f64;
        let dy = (h.y.1 - h.y.0) / h.ny as f64;
        let cells = (0..h.ny)
            .flat_map(|j| (0..h.nx).map(move |i| (i, j)))
            .map(|(i, j)| {
                let v = h.values[j * h.nx + i];
                let t = if hi > lo && v.is_finite() {
                    (v - lo) / (hi - lo)
                } else {
                    0.0
                };
                let color = ViridisRGB::get_color(t);
                let x0 = h.x.0 + i as f64 * dx;
                let y0 = h.y.0 + j as f64 * dy;
                Rectangle::new([(x0, y0), (x0 + dx, y0 + dy)], color.filled())
            });
        ctx.draw_series(cells).map_err(e)?;
    }

    for s in &chart.series {
        let color = PALETTE[s.color % PALETTE.len()];
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        let anno = match s.style {
            Style::Line => ctx
                .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                .map_err(e)?,
            Style::Dashed => ctx
                .draw_series(DashedLineSeries::new(pts, 6, 4, color.stroke_width(2)))
                .map_err(e)?,
            // A filled marker with a black rim: visible on white and on the heat map.
            Style::Points => ctx
                .draw_series(pts.into_iter().map(|p| {
                    EmptyElement::at(p)
                        + Circle::new((0, 0), 6, color.filled())
                        + Circle::new((0, 0), 6, BLACK.stroke_width(1))
                }))
                .map_err(e)?,
        };
        if !s.label.is_empty() {
            // The legend entry is drawn as the series is: a line, dashes or a marker.
            let style = s.style;
            anno.label(s.label.clone()).legend(move |(x, y)| {
                let none = RGBAColor(0, 0, 0, 0.0);
                type Segment = Vec<(i32, i32)>;
                let (a, b, dot): (Segment, Segment, bool) = match style {
                    Style::Line => (vec![(0, 0), (18, 0)], vec![], false),
                    Style::Dashed => (vec![(0, 0), (6, 0)], vec![(10, 0), (16, 0)], false),
                    Style::Points => (vec![], vec![], true),
                };
                let (fill, rim) = if dot {
                    (color.filled(), BLACK.stroke_width(1))
                } else {
                    (none.filled(), none.stroke_width(1))
                };
                EmptyElement::at((x, y))
                    + PathElement::new(a, color.stroke_width(2))
                    + PathElement::new(b, color.stroke_width(2))
                    + Circle::new((9, 0), 5, fill)
                    + Circle::new((9, 0), 5, rim)
            });
        }
    }
    if chart.series.iter().any(|s| !s.label.is_empty()) {
        ctx.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(e)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chart(series: Vec<Series>) -> Chart {
        Chart {
            title: "palette check".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series,
            equal_aspect: true,
            ..Default::default()
        }
    }

    #[test]
    fn series_that_look_alike_are_refused() {
        let c = chart(vec![
            Series::line("a", BLUE, vec![(0.0, 0.0), (1.0, 1.0)]),
            Series::line("b", BLUE, vec![(0.0, 1.0), (1.0, 0.0)]),
            Series::dashed("c", BLUE, vec![(0.0, 0.5), (1.0, 0.5)]),
        ]);
        assert_eq!(clashes(&c), vec!["`b` looks like `a`".to_owned()]);
    }

    /// Renders every colour in every style to `target/plot-check/palette.png`, for a look.
    #[test]
    fn the_palette_renders_in_every_style() {
        let mut series = Vec::new();
        for (i, name) in [
            "blue",
            "vermillion",
            "green",
            "orange",
            "purple",
            "sky",
            "black",
            "grey",
        ]
        .iter()
        .enumerate()
        {
            let y = i as f64;
            series.push(Series::line(
                &format!("{name} line"),
                i,
                vec![(0.0, y), (1.0, y + 0.3)],
            ));
            series.push(Series::dashed(
                &format!("{name} dashed"),
                i,
                vec![(1.5, y), (2.5, y + 0.3)],
            ));
            series.push(Series::points(
                &format!("{name} points"),
                i,
                vec![(3.0, y), (3.5, y + 0.3)],
            ));
        }
        let c = Chart {
            equal_aspect: false,
            ..chart(series)
        };
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/plot-check");
        let files = save(&c, &dir, "palette").unwrap();
        assert!(
            files
                .iter()
                .all(|f| std::fs::metadata(f).unwrap().len() > 0)
        );
    }
}
