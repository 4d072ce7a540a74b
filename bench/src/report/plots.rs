//! Line charts like the paper's Figs. 6-11, drawn once to PNG and once to SVG.
//!
//! Text is rendered with DejaVu Sans embedded in the binary (plotters' `ab_glyph` text
//! path), so the PNGs need no font installed on the machine.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use thiserror::Error;

/// Size of every chart, pixels.
pub const CHART_SIZE: (u32, u32) = (960, 540);

/// Font family name the charts ask for; the embedded DejaVu Sans is registered under it.
const FONT_FAMILY: &str = "sans-serif";

/// Colours of successive series (a colour-blind-safe palette).
const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
    RGBColor(150, 150, 150),
];

/// Why a chart could not be drawn.
#[derive(Debug, Error)]
pub enum PlotError {
    /// The embedded font was refused.
    #[error("the embedded DejaVu Sans font could not be registered")]
    Font,
    /// The chart has nothing to draw.
    #[error("chart `{0}` has no finite points")]
    Empty(String),
    /// Drawing or writing the file failed.
    #[error("drawing {path}: {message}")]
    Draw {
        /// Output file.
        path: PathBuf,
        /// The backend's message.
        message: String,
    },
}

/// One line of a chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// (x, y) points; non-finite ones are skipped.
    pub points: Vec<(f64, f64)>,
    /// Drawn dashed (setpoints), or solid (measurements).
    pub dashed: bool,
}

/// A chart: title, axis labels, lines.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// Caption above the plot.
    pub title: String,
    /// x-axis description.
    pub x_label: String,
    /// y-axis description.
    pub y_label: String,
    /// The lines, coloured in order.
    pub series: Vec<Series>,
}

fn register_embedded_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        register_font(FONT_FAMILY, FontStyle::Normal, dejavu::sans::regular()).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(PlotError::Font)
    }
}

/// How the x axis is scaled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum XScale {
    /// Evenly spaced values.
    Linear,
    /// Evenly spaced decades (frequency plots); points at x <= 0 are skipped.
    Log,
}

impl XScale {
    /// Whether a point can be drawn on this scale.
    fn shows(self, (x, y): (f64, f64)) -> bool {
        x.is_finite() && y.is_finite() && (self == Self::Linear || x > 0.0)
    }
}

/// Axis ranges covering every point `scale` can show, y padded by 5 % (and never empty).
fn ranges(chart: &Chart, scale: XScale) -> Option<((f64, f64), (f64, f64))> {
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for &(px, py) in chart.series.iter().flat_map(|s| &s.points) {
        if scale.shows((px, py)) {
            x = (x.0.min(px), x.1.max(px));
            y = (y.0.min(py), y.1.max(py));
        }
    }
    if !(x.0.is_finite() && y.0.is_finite()) {
        return None;
    }
    let pad = |(lo, hi): (f64, f64)| {
        let span = (hi - lo).max(1e-9);
        (lo - 0.05 * span, hi + 0.05 * span)
    };
    Some(((x.0, x.1.max(x.0 + 1e-9)), pad(y)))
}

fn draw_scaled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &Chart,
    (x, y): ((f64, f64), (f64, f64)),
    scale: XScale,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    match scale {
        XScale::Linear => draw(root, chart, x.0..x.1, y, scale),
        XScale::Log => draw(root, chart, (x.0..x.1).log_scale(), y, scale),
    }
}

fn draw<DB: DrawingBackend, X>(
    root: &DrawingArea<DB, Shift>,
    chart: &Chart,
    x: X,
    y: (f64, f64),
    scale: XScale,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    X: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
{
    root.fill(&WHITE)?;
    let mut c = ChartBuilder::on(root)
        .caption(&chart.title, (FONT_FAMILY, 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(x, y.0..y.1)?;
    c.configure_mesh()
        .x_desc(chart.x_label.as_str())
        .y_desc(chart.y_label.as_str())
        .label_style((FONT_FAMILY, 14))
        .axis_desc_style((FONT_FAMILY, 16))
        .draw()?;
    for (i, s) in chart.series.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let style = color.stroke_width(2);
        let points = s.points.iter().copied().filter(|&p| scale.shows(p));
        let drawn = if s.dashed {
            c.draw_series(DashedLineSeries::new(points, 8, 5, style))?
        } else {
            c.draw_series(LineSeries::new(points, style))?
        };
        drawn.label(s.name.as_str()).legend(move |(lx, ly)| {
            PathElement::new(vec![(lx, ly), (lx + 20, ly)], color.stroke_width(2))
        });
    }
    c.configure_series_labels()
        .label_font((FONT_FAMILY, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    root.present()
}

/// Draws `chart` to `<stem>.png` and `<stem>.svg`; returns both paths.
pub fn render(chart: &Chart, stem: &Path) -> Result<[PathBuf; 2], PlotError> {
    render_scaled(chart, stem, XScale::Linear)
}

/// Draws `chart` with its x axis scaled as `scale` to `<stem>.png` and `<stem>.svg`; returns
/// both paths.
pub fn render_scaled(chart: &Chart, stem: &Path, scale: XScale) -> Result<[PathBuf; 2], PlotError> {
    register_embedded_font()?;
    let r = ranges(chart, scale).ok_or_else(|| PlotError::Empty(chart.title.clone()))?;
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    let fail = |path: &Path, e: &dyn std::fmt::Display| PlotError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    {
        let root = BitMapBackend::new(&png, CHART_SIZE).into_drawing_area();
        draw_scaled(&root, chart, r, scale).map_err(|e| fail(&png, &e))?;
    }
    {
        let root = SVGBackend::new(&svg, CHART_SIZE).into_drawing_area();
        draw_scaled(&root, chart, r, scale).map_err(|e| fail(&svg, &e))?;
    }
    Ok([png, svg])
}
