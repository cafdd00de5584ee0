//! Plots of the studies (plotters, bitmap backend), with the DejaVu Sans font embedded so
//! that no system font is needed. Each plot is returned as an RGB image for the caller to
//! write.

use anyhow::{anyhow, Result};
use image::RgbImage;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::sync::OnceLock;

/// The font family name the plots use (the embedded DejaVu Sans, [`register_fonts`]).
pub const FONT: &str = "sans-serif";

/// Registers the embedded DejaVu Sans with plotters' `ab_glyph` text renderer (once per
/// process).
pub fn register_fonts() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
            && plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold()).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(anyhow!(
            "the embedded DejaVu Sans font could not be registered"
        ))
    }
}

/// One curve of a plot.
#[derive(Clone, Debug)]
pub struct Curve {
    /// Legend text.
    pub label: String,
    /// `(x, y)` points; for polar plots `(θ radians, r)`.
    pub points: Vec<(f64, f64)>,
    /// Line colour.
    pub color: RGBColor,
    /// Dashed instead of solid.
    pub dashed: bool,
}

/// A titled panel of curves.
#[derive(Clone, Debug)]
pub struct Panel {
    /// Panel title.
    pub title: String,
    /// The curves.
    pub curves: Vec<Curve>,
}

/// A palette of distinguishable colours for up to eight series.
pub fn palette(i: usize) -> RGBColor {
    const COLOURS: [RGBColor; 8] = [
        RGBColor(148, 0, 211),
        RGBColor(0, 0, 0),
        RGBColor(220, 20, 20),
        RGBColor(0, 150, 0),
        RGBColor(20, 60, 230),
        RGBColor(230, 140, 0),
        RGBColor(0, 170, 170),
        RGBColor(140, 90, 40),
    ];
    COLOURS[i % COLOURS.len()]
}

fn draw_err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("plotting failed: {e:?}")
}

/// Renders `draw` into a white `width × height` RGB image.
fn render(
    (width, height): (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<()>,
) -> Result<RgbImage> {
    register_fonts()?;
    let mut buf = vec![255u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        draw(&root)?;
        root.present().map_err(draw_err)?;
    }
    RgbImage::from_raw(width, height, buf).ok_or_else(|| anyhow!("the plot has the wrong size"))
}

fn draw_series<DB: DrawingBackend, CT: plotters::coord::CoordTranslate<From = (f64, f64)>>(
    chart: &mut ChartContext<'_, DB, CT>,
    curve: &Curve,
    points: Vec<(f64, f64)>,
) -> Result<()> {
    let style = ShapeStyle::from(curve.color).stroke_width(2);
    let color = curve.color;
    let anno = if curve.dashed {
        chart
            .draw_series(DashedLineSeries::new(points, 8, 5, style))
            .map_err(draw_err)?
    } else {
        chart
            .draw_series(LineSeries::new(points, style))
            .map_err(draw_err)?
    };
    let dashed = curve.dashed;
    anno.label(curve.label.clone()).legend(move |(x, y)| {
        let s = ShapeStyle::from(color).stroke_width(2);
        if dashed {
            PathElement::new(vec![(x, y), (x + 8, y)], s)
        } else {
            PathElement::new(vec![(x, y), (x + 20, y)], s)
        }
    });
    Ok(())
}

/// A grid of polar cross-section panels (the paper's Fig. 4): each curve's points are
/// `(θ, r)` with θ measured from the +y axis of the panel, drawn at `(r sin θ, r cos θ)`. All
/// panels share one scale so that lobes compare across panels.
pub fn polar_panels(title: &str, panels: &[Panel], columns: usize) -> Result<RgbImage> {
    let columns = columns.max(1);
    let rows = panels.len().div_ceil(columns).max(1);
    let r_max = panels
        .iter()
        .flat_map(|p| &p.curves)
        .flat_map(|c| &c.points)
        .map(|&(_, r)| r)
        .filter(|r| r.is_finite())
        .fold(0.0f64, f64::max)
        .max(1e-12)
        * 1.05;
    let (panel_w, panel_h) = (420u32, 360u32);
    // Equal scales on both axes, so that lobes keep their shape: the plotting area is the
    // panel less the label areas (44 px left, 28 px below), the margins (8 px each side) and
    // the caption (~26 px).
    let (plot_w, plot_h) = ((panel_w - 44 - 16) as f64, (panel_h - 28 - 16 - 26) as f64);
    let x_half = panels
        .iter()
        .flat_map(|p| &p.curves)
        .flat_map(|c| &c.points)
        .map(|&(t, r)| (r * t.sin()).abs())
        .filter(|x| x.is_finite())
        .fold(1.1 * r_max * plot_w / plot_h / 2.0, f64::max);
    let size = (panel_w * columns as u32, panel_h * rows as u32 + 40);
    render(size, |root| {
        let (top, body) = root.split_vertically(40);
        top.titled(title, (FONT, 24)).map_err(draw_err)?;
        for (panel, area) in panels.iter().zip(body.split_evenly((rows, columns))) {
            let mut chart = ChartBuilder::on(&area)
                .caption(&panel.title, (FONT, 18))
                .margin(8)
                .x_label_area_size(28)
                .y_label_area_size(44)
                .build_cartesian_2d(-x_half..x_half, -0.1 * r_max..r_max)
                .map_err(draw_err)?;
            chart
                .configure_mesh()
                .label_style((FONT, 12))
                .x_labels(5)
                .y_labels(5)
                .draw()
                .map_err(draw_err)?;
            for curve in &panel.curves {
                let pts = curve
                    .points
                    .iter()
                    .map(|&(t, r)| (r * t.sin(), r * t.cos()))
                    .collect();
                draw_series(&mut chart, curve, pts)?;
            }
            chart
                .configure_series_labels()
                .label_font((FONT, 12))
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(draw_err)?;
        }
        Ok(())
    })
}

/// Side-by-side panels of curves against a logarithmic x axis (the paper's Fig. 5): one
/// panel per entry, sharing the y range and the y label.
pub fn log_x_panels(
    title: &str,
    x_label: &str,
    y_label: &str,
    panels: &[Panel],
) -> Result<RgbImage> {
    let labelled: Vec<(&Panel, &str)> = panels.iter().map(|p| (p, y_label)).collect();
    log_x_plot(title, x_label, &labelled, true)
}

/// Side-by-side panels against a logarithmic x axis, each with its own y label and, unless
/// `shared_y`, its own y range.
pub fn log_x_plot(
    title: &str,
    x_label: &str,
    panels: &[(&Panel, &str)],
    shared_y: bool,
) -> Result<RgbImage> {
    let points = |p: &Panel| -> Vec<(f64, f64)> {
        p.curves
            .iter()
            .flat_map(|c| &c.points)
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite() && *x > 0.0)
            .collect()
    };
    let all: Vec<(f64, f64)> = panels.iter().flat_map(|(p, _)| points(p)).collect();
    let x_min = all.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let x_max = all.iter().map(|p| p.0).fold(0.0f64, f64::max);
    let y_top =
        |pts: &[(f64, f64)]| pts.iter().map(|p| p.1).fold(0.0f64, f64::max).max(1e-12) * 1.05;
    let shared_max = y_top(&all);
    if x_min >= x_max {
        return Err(anyhow!("nothing to plot in {title}"));
    }
    let n = panels.len().max(1);
    render((620 * n as u32, 500), |root| {
        let (top, body) = root.split_vertically(40);
        top.titled(title, (FONT, 24)).map_err(draw_err)?;
        for (&(panel, y_label), area) in panels.iter().zip(body.split_evenly((1, n))) {
            let y_max = if shared_y {
                shared_max
            } else {
                y_top(&points(panel))
            };
            let mut chart = ChartBuilder::on(&area)
                .caption(&panel.title, (FONT, 18))
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(56)
                .build_cartesian_2d((x_min..x_max).log_scale(), 0.0..y_max)
                .map_err(draw_err)?;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(y_label)
                .label_style((FONT, 13))
                .axis_desc_style((FONT, 15))
                .draw()
                .map_err(draw_err)?;
            for curve in &panel.curves {
                draw_series(&mut chart, curve, curve.points.clone())?;
            }
            chart
                .configure_series_labels()
                .label_font((FONT, 13))
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperLeft)
                .draw()
                .map_err(draw_err)?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(points: Vec<(f64, f64)>, dashed: bool) -> Curve {
        Curve {
            label: "test".into(),
            points,
            color: palette(2),
            dashed,
        }
    }

    /// The plots render with the embedded font and have ink on them.
    #[test]
    fn plots_have_content() {
        let lobe: Vec<(f64, f64)> = (0..=90)
            .map(|i| {
                let t = (i as f64 / 90.0 - 0.5) * std::f64::consts::PI;
                (t, t.cos())
            })
            .collect();
        let panels = vec![Panel {
            title: "panel".into(),
            curves: vec![curve(lobe.clone(), false), curve(lobe, true)],
        }];
        let polar = polar_panels("Polar", &panels, 2).unwrap();
        let err: Vec<(f64, f64)> = (0..10).map(|i| (10f64.powi(i), 0.1 * i as f64)).collect();
        let panels = vec![Panel {
            title: "errors".into(),
            curves: vec![curve(err, false)],
        }];
        let log = log_x_panels("Log", "s", "E", &panels).unwrap();
        for (name, img) in [("polar", polar), ("log", log)] {
            let dark = img
                .pixels()
                .filter(|px| px.0.iter().all(|&c| c < 100))
                .count();
            assert!(dark > 100, "{name}: {dark} dark pixels");
        }
    }

    #[test]
    fn empty_log_plot_is_an_error_naming_the_plot() {
        let err = log_x_panels("Lobe error", "x", "y", &[]).unwrap_err();
        assert!(
            err.to_string().contains("nothing to plot in Lobe error"),
            "{err}"
        );
    }
}
