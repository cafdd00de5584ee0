//! The image grid of the quality matrix: a thumbnail of every reference and method of the
//! rows of `--grid-materials` and `--grid-gloss`, with the hit-mask FLIP under each.

use super::report::flip_text;
use super::{EVAL_EXPOSURE, EVAL_TONEMAP};
use crate::plot::{register_fonts, FONT};
use anyhow::Context;

/// A tone-mapped image (sRGB bytes) for the grid.
#[derive(Clone, Debug)]
pub struct Thumb {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Row-major sRGB bytes, three per pixel.
    pub rgb: Vec<u8>,
}

/// The thumbnail of `img`: tone-mapped as the FLIP comparison sees it.
pub fn thumb_of(img: &pemlight_core::image_io::RgbImage) -> Thumb {
    Thumb {
        width: img.width as u32,
        height: img.height as u32,
        rgb: img
            .data
            .iter()
            .flat_map(|&c| EVAL_TONEMAP.to_srgb8(c, EVAL_EXPOSURE))
            .collect(),
    }
}

/// One row of the grid: its label lines and the reference then one image per method (with
/// the FLIP under it; `None` for the reference).
#[derive(Clone, Debug)]
pub struct GridRow {
    /// Scene, environment and the case's label.
    pub label: [String; 3],
    /// The reference, then the methods in column order.
    pub images: Vec<(Thumb, Option<f64>)>,
}

/// Grid geometry, pixels: the label column at least this wide, wider for long labels
/// ([`GRID_LABEL_CHAR_W`] per character of the longest).
const GRID_LABEL_W: u32 = 112;
/// A generous width of one character of the 13-pixel labels (DejaVu Sans averages about 7).
const GRID_LABEL_CHAR_W: u32 = 8;
const GRID_TITLE_H: u32 = 26;
const GRID_HEADER_H: u32 = 20;
const GRID_CAPTION_H: u32 = 15;
const GRID_GAP: u32 = 4;

/// Draws the image grid (module docs): `title` above, the `columns` names over the columns,
/// one row of thumbnails `thumb_w` pixels wide per entry of `rows`.
pub fn grid_image(
    title: &str,
    columns: &[String],
    rows: &[GridRow],
    thumb_w: u32,
) -> anyhow::Result<image::RgbImage> {
    use plotters::prelude::*;
    let (src_w, src_h) = rows
        .first()
        .and_then(|r| r.images.first())
        .map_or((1, 1), |(t, _)| (t.width, t.height));
    let thumb_h = ((thumb_w as f64 * src_h as f64 / src_w as f64).round() as u32).max(1);
    let longest = rows
        .iter()
        .flat_map(|r| r.label.iter())
        .map(|l| l.chars().count() as u32)
        .max()
        .unwrap_or(0);
    let label_w = GRID_LABEL_W.max(12 + GRID_LABEL_CHAR_W * longest);
    let cell_w = thumb_w + GRID_GAP;
    let cell_h = thumb_h + GRID_CAPTION_H + GRID_GAP;
    let width = label_w + cell_w * columns.len() as u32 + GRID_GAP;
    let height = GRID_TITLE_H + GRID_HEADER_H + cell_h * rows.len() as u32 + GRID_GAP;
    let mut buf = vec![255u8; width as usize * height as usize * 3];
    let origin = |r: usize, c: usize| {
        (
            label_w + cell_w * c as u32,
            GRID_TITLE_H + GRID_HEADER_H + cell_h * r as u32,
        )
    };
    for (r, row) in rows.iter().enumerate() {
        for (c, (t, _)) in row.images.iter().enumerate() {
            let src = image::RgbImage::from_raw(t.width, t.height, t.rgb.clone())
                .context("a thumbnail has the wrong number of bytes")?;
            let small = image::imageops::resize(
                &src,
                thumb_w,
                thumb_h,
                image::imageops::FilterType::Triangle,
            );
            let (x0, y0) = origin(r, c);
            for (x, y, px) in small.enumerate_pixels() {
                let k = (((y0 + y) * width + x0 + x) * 3) as usize;
                buf[k..k + 3].copy_from_slice(&px.0);
            }
        }
    }
    register_fonts()?;
    let draw_err = |e: DrawingAreaErrorKind<_>| anyhow::anyhow!("drawing the grid failed: {e:?}");
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        let text = |size: u32| TextStyle::from((FONT, size).into_font()).color(&BLACK);
        root.draw(&Text::new(title.to_string(), (6, 5), text(15)))
            .map_err(draw_err)?;
        for (c, name) in columns.iter().enumerate() {
            let (x, _) = origin(0, c);
            root.draw(&Text::new(
                name.clone(),
                (x as i32, (GRID_TITLE_H + 3) as i32),
                text(13),
            ))
            .map_err(draw_err)?;
        }
        for (r, row) in rows.iter().enumerate() {
            let (_, y) = origin(r, 0);
            for (k, line) in row.label.iter().enumerate() {
                root.draw(&Text::new(
                    line.clone(),
                    (6, (y + 4 + 16 * k as u32) as i32),
                    text(13),
                ))
                .map_err(draw_err)?;
            }
            for (c, (_, flip)) in row.images.iter().enumerate() {
                if let Some(f) = flip {
                    let (x, y) = origin(r, c);
                    root.draw(&Text::new(
                        format!("FLIP {}", flip_text(*f)),
                        (x as i32, (y + thumb_h + 1) as i32),
                        text(11),
                    ))
                    .map_err(draw_err)?;
                }
            }
        }
        root.present().map_err(draw_err)?;
    }
    image::RgbImage::from_raw(width, height, buf).context("the grid has the wrong size")
}
