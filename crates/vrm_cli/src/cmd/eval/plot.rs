//! PNG plots of `vrm eval` (plotters' bitmap backend into a buffer, encoded with `png`;
//! text in the embedded DejaVu Sans, so no system font is needed).

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;

const FONT: &str = "sans-serif";

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded font is a valid TTF; should it not parse, text is skipped and
        // the drawing calls below report the error.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    });
}

fn plot_error(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("drawing the plot: {e}")
}

/// The palette of series, in order.
pub const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(90, 90, 90),
];

/// One line of a line plot.
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

/// Draws `series` against a log-scaled x axis into `path` (PNG, `size` pixels).
pub fn line_plot(
    path: &Path,
    size: (u32, u32),
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[Series],
) -> anyhow::Result<()> {
    let xs = series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
    let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    let y1 = series.iter().flat_map(|s| s.points.iter().map(|p| p.1)).fold(0.0f64, f64::max);
    anyhow::ensure!(x0.is_finite() && x1.is_finite() && x0 > 0.0, "{title}: nothing to plot");
    let (x0, x1) = (x0 / 1.15, x1 * 1.15);
    let y1 = if y1 > 0.0 { y1 * 1.1 } else { 1.0 };
    render_png(path, size, title, |builder| {
        let mut chart = builder.build_cartesian_2d((x0..x1).log_scale(), 0.0..y1).map_err(plot_error)?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .label_style((FONT, 14))
            .x_label_formatter(&|x| log_label(*x))
            .draw()
            .map_err(plot_error)?;
        for (i, s) in series.iter().enumerate() {
            let color = COLORS[i % COLORS.len()];
            chart
                .draw_series(LineSeries::new(s.points.iter().copied(), color.stroke_width(2)))
                .map_err(plot_error)?
                .label(s.name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            chart.draw_series(s.points.iter().map(|&p| Circle::new(p, 3, color.filled()))).map_err(plot_error)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(plot_error)?;
        Ok(())
    })
}

/// A log axis's label: only at 1, 2 and 5 times a power of ten (the others crowd).
fn log_label(x: f64) -> String {
    let mantissa = x / 10f64.powf(x.log10().floor());
    if [1.0, 2.0, 5.0, 10.0].iter().any(|m| (mantissa - m).abs() < 1e-6) {
        format!("{x:.0}")
    } else {
        String::new()
    }
}

/// A bar chart of `values` at x = 1, 2, ..., the bar at `highlight` (1-based) in red.
pub fn bar_plot(
    path: &Path,
    size: (u32, u32),
    title: &str,
    x_desc: &str,
    y_desc: &str,
    values: &[f64],
    highlight: Option<usize>,
) -> anyhow::Result<()> {
    anyhow::ensure!(!values.is_empty(), "{title}: nothing to plot");
    let y1 = values.iter().copied().fold(0.0f64, f64::max).max(1e-9) * 1.1;
    render_png(path, size, title, |builder| {
        let mut chart = builder.build_cartesian_2d(0.5..values.len() as f64 + 0.5, 0.0..y1).map_err(plot_error)?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .label_style((FONT, 14))
            .x_labels(values.len())
            .x_label_formatter(&|x| format!("{x:.0}"))
            .disable_x_mesh()
            .draw()
            .map_err(plot_error)?;
        chart
            .draw_series(values.iter().enumerate().map(|(i, &v)| {
                let d = i + 1;
                let color = if Some(d) == highlight { COLORS[1] } else { COLORS[0] };
                let x = d as f64;
                Rectangle::new([(x - 0.35, 0.0), (x + 0.35, v)], color.filled())
            }))
            .map_err(plot_error)?;
        Ok(())
    })
}

/// A scatter plot of `points` coloured by `hue` in [0, 1) (a cyclic colour wheel).
pub fn scatter_plot(
    path: &Path,
    size: (u32, u32),
    title: &str,
    axes: (&str, &str),
    points: &[(f64, f64)],
    hue: &[f64],
) -> anyhow::Result<()> {
    anyhow::ensure!(!points.is_empty() && hue.len() == points.len(), "{title}: nothing to plot");
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in points {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    let (px, py) = (0.05 * (x1 - x0).max(1e-9), 0.05 * (y1 - y0).max(1e-9));
    render_png(path, size, title, |builder| {
        let mut chart = builder.build_cartesian_2d(x0 - px..x1 + px, y0 - py..y1 + py).map_err(plot_error)?;
        chart.configure_mesh().x_desc(axes.0).y_desc(axes.1).label_style((FONT, 14)).draw().map_err(plot_error)?;
        chart
            .draw_series(points.iter().zip(hue).map(|(&p, &h)| Circle::new(p, 2, HSLColor(h, 0.8, 0.45).filled())))
            .map_err(plot_error)?;
        Ok(())
    })
}

/// Draws a chart titled `title` into `path` (PNG, `size` pixels): `draw` gets the chart
/// builder with the plots' common caption, margin and label areas, and sets up its axes.
fn render_png(
    path: &Path,
    size: (u32, u32),
    title: &str,
    draw: impl FnOnce(&mut ChartBuilder<'_, '_, BitMapBackend<'_>>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    register_font();
    let mut buf = vec![255u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        let mut builder = ChartBuilder::on(&root);
        builder.caption(title, (FONT, 20)).margin(14).x_label_area_size(44).y_label_area_size(64);
        draw(&mut builder)?;
        root.present().map_err(plot_error)?;
    }
    write_png(path, size, &buf)
}

pub fn write_png(path: &Path, size: (u32, u32), rgb: &[u8]) -> anyhow::Result<()> {
    let mut bytes = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut bytes, size.0, size.1);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(|e| anyhow::anyhow!("{}: PNG header: {e}", path.display()))?;
        writer.write_image_data(rgb).map_err(|e| anyhow::anyhow!("{}: PNG data: {e}", path.display()))?;
        writer.finish().map_err(|e| anyhow::anyhow!("{}: PNG: {e}", path.display()))?;
    }
    super::write_file(path, &bytes)
}
