//! Line plots as PNG files (plotters, with an embedded font so that a headless machine draws
//! text too), written beside their final name and renamed.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::{Error, Result};

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Makes the embedded font the plots' `sans-serif`.
pub fn register_font() {
    let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
}

/// The colours of successive series (colour-blind safe: Okabe and Ito's, with grey), enough for
/// the Sawyer's seven joints.
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(230, 159, 0),
    RGBColor(127, 127, 127),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
];

/// A temporary sibling of `path` that keeps the `.png` extension the backend needs.
pub fn temp_png(path: &Path) -> PathBuf {
    PathBuf::from(format!("{}.png", virl_env::fsio::temp_sibling(path, "tmp").display()))
}

/// One chart: a title and its series (name, points).
pub struct Panel {
    /// The chart's title.
    pub title: String,
    /// The lines: name and points.
    pub series: Vec<(String, Vec<(f64, f64)>)>,
}

/// Draws `series` (name, points) as lines on one chart into `path`.
pub fn curves(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(String, Vec<(f64, f64)>)],
) -> Result<()> {
    panels(path, &[Panel { title: title.to_string(), series: series.to_vec() }], x_label, y_label, 720)
}

/// Draws charts side by side on shared axis ranges into `path`, each `width` pixels wide; a
/// series keeps its colour across the charts by its place in each chart's list.
pub fn panels(path: &Path, charts: &[Panel], x_label: &str, y_label: &str, width: u32) -> Result<()> {
    register_font();
    let err = |e: &dyn std::fmt::Display| Error::file(path, format!("cannot draw the plot: {e}"));
    let points = charts.iter().flat_map(|c| c.series.iter()).flat_map(|(_, p)| p.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for (x, y) in points.filter(|(x, y)| x.is_finite() && y.is_finite()) {
        (x0, x1, y0, y1) = (x0.min(*x), x1.max(*x), y0.min(*y), y1.max(*y));
    }
    if !x0.is_finite() || charts.is_empty() {
        return Err(Error::file(path, "nothing to plot"));
    }
    let pad = |a: f64, b: f64| if b > a { (b - a) * 0.05 } else { 1.0 };
    let (px, py) = (pad(x0, x1), pad(y0, y1));
    let tmp = temp_png(path);
    let drawn = (|| -> Result<()> {
        let root = BitMapBackend::new(&tmp, (width * charts.len() as u32, 440)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        for (area, panel) in root.split_evenly((1, charts.len())).iter().zip(charts) {
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, ("sans-serif", 20))
                .margin(12)
                .x_label_area_size(36)
                .y_label_area_size(64)
                .build_cartesian_2d(x0 - px..x1 + px, y0 - py..y1 + py)
                .map_err(|e| err(&e))?;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(y_label)
                .label_style(("sans-serif", 13))
                .draw()
                .map_err(|e| err(&e))?;
            for (i, (name, pts)) in panel.series.iter().enumerate() {
                let style = ShapeStyle::from(PALETTE[i % PALETTE.len()]).stroke_width(2);
                chart
                    .draw_series(LineSeries::new(pts.iter().copied(), style))
                    .map_err(|e| err(&e))?
                    .label(name.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], style));
                chart.draw_series(pts.iter().map(|&p| Circle::new(p, 2, style.filled()))).map_err(|e| err(&e))?;
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 13))
                .draw()
                .map_err(|e| err(&e))?;
        }
        root.present().map_err(|e| err(&e))?;
        Ok(())
    })();
    if let Err(e) = drawn {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path).map_err(|e| Error::file(path, format!("cannot write: {e}")))
}
