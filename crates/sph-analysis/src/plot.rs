//! PNG pictures: maps with a colour bar, and line plots (spectra, PDFs,
//! time series), drawn with plotters into memory and encoded with `png`.
//! The font (DejaVu Sans, Bitstream Vera licence, `assets/`) is embedded,
//! so a fresh machine needs no font library. The functions return the PNG
//! bytes; the caller writes them (atomically, in phantom-rs).

use crate::AnalysisError;
use ndarray::Array2;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use std::ops::Range;
use std::sync::OnceLock;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

fn plot_error(e: impl std::fmt::Display) -> AnalysisError {
    AnalysisError::Plot(e.to_string())
}

/// Registers the embedded font as "sans-serif" (once per process).
fn ensure_font() -> Result<(), AnalysisError> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
                .map_err(|_| "the embedded font is not a valid TrueType font".to_string())
        })
        .clone()
        .map_err(AnalysisError::Plot)
}

fn encode_png(buffer: &[u8], size: (u32, u32)) -> Result<Vec<u8>, AnalysisError> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, size.0, size.1);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(plot_error)?;
    writer.write_image_data(buffer).map_err(plot_error)?;
    writer.finish().map_err(plot_error)?;
    Ok(out)
}

fn check_size(size: (u32, u32)) -> Result<(), AnalysisError> {
    if size.0 < 200 || size.1 < 150 || size.0 > 8192 || size.1 > 8192 {
        return Err(AnalysisError::Parameter(format!(
            "picture size {}x{} must be between 200x150 and 8192x8192",
            size.0, size.1
        )));
    }
    Ok(())
}

/// How a map is drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct MapPlot {
    /// Title above the map (with the time stamp).
    pub title: String,
    /// Label of the colour bar.
    pub colour_label: String,
    /// Labels of the horizontal and vertical axes.
    pub axis_labels: [String; 2],
    /// Data extent: horizontal min, max, vertical min, max.
    pub extent: [f64; 4],
    /// Colour by log10 of the value.
    pub log: bool,
    /// Colour range in plotted units (log10 when `log`); `None`: the data's
    /// range (at most 4 decades below the maximum when `log`).
    pub range: Option<(f64, f64)>,
    /// Picture size in pixels.
    pub size: (u32, u32),
}

/// A rendered map: the PNG and where the data sit in it.
#[derive(Debug, Clone, PartialEq)]
pub struct MapImage {
    /// The PNG file's bytes.
    pub png: Vec<u8>,
    /// Picture columns covered by the map.
    pub columns: Range<i32>,
    /// Picture rows covered by the map.
    pub rows: Range<i32>,
    /// The colour range used, in plotted units.
    pub range: (f64, f64),
}

/// The value as plotted (log10 when `log`; non-positive values map below
/// any range).
pub fn plotted_value(value: f64, log: bool) -> f64 {
    if !log {
        value
    } else if value > 0.0 {
        value.log10()
    } else {
        f64::NEG_INFINITY
    }
}

/// The colour of a plotted value in a colour range (viridis, clamped).
pub fn colour(plotted: f64, range: (f64, f64)) -> RGBColor {
    let t = if range.1 > range.0 {
        ((plotted - range.0) / (range.1 - range.0)).clamp(0.0, 1.0)
    } else {
        0.5
    };
    let t = if t.is_nan() { 0.0 } else { t };
    ViridisRGB.get_color(t as f32)
}

/// The data pixel (horizontal, vertical) shown at picture pixel (column,
/// row) of a map drawn over `columns` x `rows` (nearest pixel; row 0 of the
/// picture is the top, vertical pixel 0 of the data the bottom).
pub fn data_pixel(
    column: i32,
    row: i32,
    columns: &Range<i32>,
    rows: &Range<i32>,
    pixels: [usize; 2],
) -> [usize; 2] {
    let fx = (column - columns.start) as f64 + 0.5;
    let fy = (rows.end - 1 - row) as f64 + 0.5;
    let width = (columns.end - columns.start) as f64;
    let height = (rows.end - rows.start) as f64;
    [
        ((fx / width * pixels[0] as f64) as usize).min(pixels[0] - 1),
        ((fy / height * pixels[1] as f64) as usize).min(pixels[1] - 1),
    ]
}

/// The colour range of a map: the finite plotted values' extent, at most 4
/// decades deep when logarithmic.
fn default_range(map: &Array2<f64>, log: bool) -> (f64, f64) {
    let values = map
        .iter()
        .map(|&v| plotted_value(v, log))
        .filter(|v| v.is_finite());
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let lo = if log { lo.max(hi - 4.0) } else { lo };
    if hi > lo {
        (lo, hi)
    } else {
        (lo - 0.5, hi + 0.5)
    }
}

/// Renders a map (indexed [horizontal, vertical]) with axes, title and a
/// colour bar.
pub fn render_map(map: &Array2<f64>, plot: &MapPlot) -> Result<MapImage, AnalysisError> {
    check_size(plot.size)?;
    ensure_font()?;
    let pixels = [map.shape()[0], map.shape()[1]];
    if pixels[0] == 0 || pixels[1] == 0 {
        return Err(AnalysisError::Parameter("the map has no pixels".into()));
    }
    let range = plot.range.unwrap_or_else(|| default_range(map, plot.log));
    let mut buffer = vec![0u8; (plot.size.0 * plot.size.1 * 3) as usize];
    let (columns, rows) = {
        let root = BitMapBackend::with_buffer(&mut buffer, plot.size).into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        let bar_width = 110.min(plot.size.0 / 4);
        let (left, right) = root.split_horizontally(plot.size.0 - bar_width);
        let [x0, x1, y0, y1] = plot.extent;
        let mut chart = ChartBuilder::on(&left)
            .caption(&plot.title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(plot_error)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(&plot.axis_labels[0])
            .y_desc(&plot.axis_labels[1])
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(plot_error)?;
        let (columns, rows) = chart.plotting_area().get_pixel_range();
        for column in columns.clone() {
            for row in rows.clone() {
                let [i, j] = data_pixel(column, row, &columns, &rows, pixels);
                let c = colour(plotted_value(map[[i, j]], plot.log), range);
                root.draw_pixel((column, row), &c).map_err(plot_error)?;
            }
        }
        // The colour bar: a vertical gradient with its own axis.
        let mut bar = ChartBuilder::on(&right)
            .margin_top(12 + 22)
            .margin_bottom(12 + 40)
            .margin_right(8)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..1.0, range.0..range.1)
            .map_err(plot_error)?;
        bar.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(&plot.colour_label)
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(plot_error)?;
        let (bar_columns, bar_rows) = bar.plotting_area().get_pixel_range();
        let right_offset = (plot.size.0 - bar_width) as i32;
        for row in bar_rows.clone() {
            let t =
                (bar_rows.end - 1 - row) as f64 / (bar_rows.end - bar_rows.start - 1).max(1) as f64;
            let c = colour(range.0 + t * (range.1 - range.0), range);
            for column in bar_columns.clone() {
                right
                    .draw_pixel((column - right_offset, row), &c)
                    .map_err(plot_error)?;
            }
        }
        root.present().map_err(plot_error)?;
        (columns, rows)
    };
    Ok(MapImage {
        png: encode_png(&buffer, plot.size)?,
        columns,
        rows,
        range,
    })
}

/// An axis scale.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// Linear.
    Linear,
    /// Logarithmic (non-positive values are not drawn).
    Log,
}

/// One curve of a line plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry.
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates.
    pub y: Vec<f64>,
    /// Error bars (+- this), if any.
    pub spread: Option<Vec<f64>>,
    /// Draw dashed (references, theory).
    pub dashed: bool,
}

/// A line plot.
#[derive(Debug, Clone, PartialEq)]
pub struct LinePlot {
    /// Title.
    pub title: String,
    /// Horizontal axis label.
    pub x_label: String,
    /// Vertical axis label.
    pub y_label: String,
    /// Horizontal scale.
    pub x_scale: Scale,
    /// Vertical scale.
    pub y_scale: Scale,
    /// The curves.
    pub series: Vec<Series>,
    /// Picture size in pixels.
    pub size: (u32, u32),
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// A tick label with at most 3 significant digits ("1e-5", "0.25", "300").
fn tick_label(value: f64) -> String {
    let magnitude = value.abs();
    if value == 0.0 {
        "0".into()
    } else if !(1e-3..1e4).contains(&magnitude) {
        let exponent = magnitude.log10().floor() as i32;
        let mantissa = value / 10f64.powi(exponent);
        if (mantissa.abs() - 1.0).abs() < 1e-6 {
            format!("{}1e{exponent}", if value < 0.0 { "-" } else { "" })
        } else {
            format!("{mantissa:.2}e{exponent}")
        }
    } else {
        let text = format!("{value:.3}");
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// The deepest a logarithmic axis goes below its largest value.
const LOG_DEPTH: f64 = 1e-12;

fn drawable(value: f64, scale: Scale) -> bool {
    value.is_finite() && (scale == Scale::Linear || value > 0.0)
}

fn data_range(
    values: impl Iterator<Item = f64>,
    scale: Scale,
) -> Result<Range<f64>, AnalysisError> {
    let (lo, hi) = values
        .filter(|&v| drawable(v, scale))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return Err(AnalysisError::Parameter("nothing to plot".into()));
    }
    Ok(match scale {
        Scale::Linear => {
            let pad = if hi > lo {
                0.05 * (hi - lo)
            } else {
                0.5 * lo.abs().max(1.0)
            };
            (lo - pad)..(hi + pad)
        }
        Scale::Log => {
            // At most 12 decades: a PDF's lognormal tail reaches 1e-300,
            // and a mesh over hundreds of decades draws for minutes.
            let lo = lo.max(hi * LOG_DEPTH);
            let (lo, hi) = if hi > lo {
                (lo, hi)
            } else {
                (lo / 2.0, hi * 2.0)
            };
            (lo / 1.3)..(hi * 1.3)
        }
    })
}

/// Renders a line plot to PNG.
pub fn render_lines(plot: &LinePlot) -> Result<Vec<u8>, AnalysisError> {
    check_size(plot.size)?;
    ensure_font()?;
    for s in &plot.series {
        if s.x.len() != s.y.len() || s.spread.as_ref().is_some_and(|e| e.len() != s.y.len()) {
            return Err(AnalysisError::Parameter(format!(
                "series {:?}: x, y and spread differ in length",
                s.label
            )));
        }
    }
    let x_range = data_range(
        plot.series.iter().flat_map(|s| s.x.iter().copied()),
        plot.x_scale,
    )?;
    let y_range = data_range(
        plot.series.iter().flat_map(|s| {
            let spread = s.spread.clone().unwrap_or_else(|| vec![0.0; s.y.len()]);
            s.y.iter()
                .zip(spread)
                .flat_map(|(y, e)| [*y, y + e, if y - e > 0.0 { y - e } else { *y }])
                .collect::<Vec<_>>()
        }),
        plot.y_scale,
    )?;
    let mut buffer = vec![0u8; (plot.size.0 * plot.size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, plot.size).into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        let floor = y_range.start;
        match (plot.x_scale, plot.y_scale) {
            (Scale::Linear, Scale::Linear) => draw_lines(&root, plot, x_range, y_range, floor)?,
            (Scale::Log, Scale::Linear) => {
                draw_lines(&root, plot, x_range.log_scale(), y_range, floor)?
            }
            (Scale::Linear, Scale::Log) => {
                draw_lines(&root, plot, x_range, y_range.log_scale(), floor)?
            }
            (Scale::Log, Scale::Log) => {
                draw_lines(&root, plot, x_range.log_scale(), y_range.log_scale(), floor)?
            }
        }
        root.present().map_err(plot_error)?;
    }
    encode_png(&buffer, plot.size)
}

fn draw_lines<'a, X, Y>(
    root: &DrawingArea<BitMapBackend<'a>, Shift>,
    plot: &LinePlot,
    x: X,
    y: Y,
    y_floor: f64,
) -> Result<(), AnalysisError>
where
    X: plotters::coord::ranged1d::AsRangedCoord<Value = f64>,
    Y: plotters::coord::ranged1d::AsRangedCoord<Value = f64>,
    X::CoordDescType: plotters::coord::ranged1d::ValueFormatter<f64>,
    Y::CoordDescType: plotters::coord::ranged1d::ValueFormatter<f64>,
{
    let mut chart = ChartBuilder::on(root)
        .caption(&plot.title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(x, y)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .x_desc(&plot.x_label)
        .y_desc(&plot.y_label)
        .x_label_formatter(&|v| tick_label(*v))
        .y_label_formatter(&|v| tick_label(*v))
        .label_style(("sans-serif", 13))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(plot_error)?;
    for (index, series) in plot.series.iter().enumerate() {
        let colour = PALETTE[index % PALETTE.len()];
        let points: Vec<(f64, f64)> = series
            .x
            .iter()
            .zip(&series.y)
            .filter(|(x, y)| drawable(**x, plot.x_scale) && drawable(**y, plot.y_scale))
            .filter(|(_, y)| plot.y_scale == Scale::Linear || **y >= y_floor)
            .map(|(x, y)| (*x, *y))
            .collect();
        let style = colour.stroke_width(2);
        let legend = if series.dashed {
            chart
                .draw_series(DashedLineSeries::new(points, 8, 5, style))
                .map_err(plot_error)?
        } else {
            chart
                .draw_series(LineSeries::new(points, style))
                .map_err(plot_error)?
        };
        legend.label(&series.label).legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
        });
        if let Some(spread) = &series.spread {
            let bars = series
                .x
                .iter()
                .zip(&series.y)
                .zip(spread)
                .filter(|((x, y), _)| drawable(**x, plot.x_scale) && drawable(**y, plot.y_scale))
                .map(|((x, y), e)| {
                    let low = if plot.y_scale == Scale::Log && y - e <= 0.0 {
                        *y
                    } else {
                        y - e
                    };
                    PathElement::new(vec![(*x, low), (*x, y + e)], colour.stroke_width(1))
                });
            chart.draw_series(bars).map_err(plot_error)?;
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(plot_error)?;
    Ok(())
}
