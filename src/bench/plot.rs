//! The bench command's figures: relMSE against render time on log–log axes, one line
//! per configuration, and crops of the images at one budget side by side with the
//! reference. Drawn with `plotters` into an RGB buffer (the font is DejaVu Sans,
//! embedded, so no system font is needed) and encoded as PNG.

use plotters::prelude::*;

use super::Summary;

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // Fails only for an unparsable font, which an embedded one is not.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

fn png(width: u32, height: u32, rgb: Vec<u8>) -> Result<Vec<u8>, String> {
    let img = image::RgbImage::from_raw(width, height, rgb).ok_or("image size mismatch")?;
    let mut buf = std::io::Cursor::new(Vec::new());
    img.write_to(&mut buf, image::ImageFormat::Png)
        .map_err(|e| e.to_string())?;
    Ok(buf.into_inner())
}

/// A range that holds every value with a margin on a log axis (a factor of 1.3).
fn log_range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for v in values.filter(|v| v.is_finite() && *v > 0.0) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !(lo.is_finite() && hi > 0.0) {
        return 0.1..10.0;
    }
    if hi / lo < 4.0 {
        // Too narrow a span shows no tick: widen it around its middle.
        let mid = (lo * hi).sqrt();
        return mid / 3.0..mid * 3.0;
    }
    lo / 1.3..hi * 1.3
}

/// Ticks at 1, 2 and 5 times each power of ten in the range (plotters' own log axis
/// labels only whole decades, and none on a span inside one).
fn ticks(r: &std::ops::Range<f64>) -> Vec<f64> {
    let mut out = Vec::new();
    for k in r.start.log10().floor() as i32..=r.end.log10().ceil() as i32 {
        for m in [1.0, 2.0, 5.0] {
            let v = m * 10f64.powi(k);
            if r.contains(&v) {
                out.push(v);
            }
        }
    }
    out
}

/// Tick labels that read well from 1e-6 to 1e4.
fn tick_label(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e4).contains(&a) {
        format!("{v:.0e}")
    } else {
        let s = format!("{v:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// relMSE (mean over repeats) against mean render time, log–log, a line per
/// configuration with its points marked; the title names the scene. PNG bytes.
pub fn error_plot(summaries: &[Summary], title: &str) -> Result<Vec<u8>, String> {
    register_font();
    let (w, h) = (900u32, 600u32);
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        let err = |e: plotters::drawing::DrawingAreaErrorKind<_>| format!("plot: {e}");
        let x = log_range(summaries.iter().map(|s| s.seconds));
        let y = log_range(summaries.iter().map(|s| s.rel_mse));
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(
                x.clone().log_scale().with_key_points(ticks(&x)),
                y.clone().log_scale().with_key_points(ticks(&y)),
            )
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("render time (s)")
            .y_desc("relMSE")
            .x_label_formatter(&|v| tick_label(*v))
            .y_label_formatter(&|v| tick_label(*v))
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .draw()
            .map_err(err)?;
        let mut labels: Vec<String> = Vec::new();
        for s in summaries {
            let l = s.config.label();
            if !labels.contains(&l) {
                labels.push(l);
            }
        }
        for (i, label) in labels.iter().enumerate() {
            let colour = Palette99::pick(i).to_rgba();
            let mut points: Vec<(f64, f64)> = summaries
                .iter()
                .filter(|s| &s.config.label() == label && s.rel_mse > 0.0)
                .map(|s| (s.seconds, s.rel_mse))
                .collect();
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            chart
                .draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))
                .map_err(err)?
                .label(label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(2))
                });
            chart
                .draw_series(points.iter().map(|&p| Circle::new(p, 4, colour.filled())))
                .map_err(err)?;
        }
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    png(w, h, rgb)
}

/// A rectangle of the image, in pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Crop {
    pub x: u32,
    pub y: u32,
    pub width: u32,
    pub height: u32,
}

impl Crop {
    /// The centred square of half the shorter side (at least 64 pixels, at most the
    /// image).
    pub fn centre(width: u32, height: u32) -> Crop {
        let side = (width.min(height) / 2).max(64).min(width).min(height);
        Crop {
            x: (width - side) / 2,
            y: (height - side) / 2,
            width: side,
            height: side,
        }
    }

    pub fn fits(&self, width: u32, height: u32) -> bool {
        self.width > 0
            && self.height > 0
            && self.x.checked_add(self.width).is_some_and(|r| r <= width)
            && self.y.checked_add(self.height).is_some_and(|b| b <= height)
    }
}

/// One image of the side-by-side figure.
pub struct Panel<'a> {
    pub label: String,
    pub pixels: &'a [[f32; 3]],
}

/// The same crop of every panel (each `width` pixels wide), magnified by a whole factor
/// to at least 200 pixels, side by side with its label above it; tone-mapped with the
/// exposure in stops. PNG bytes.
pub fn side_by_side(
    panels: &[Panel],
    width: u32,
    crop: Crop,
    exposure: f32,
) -> Result<Vec<u8>, String> {
    register_font();
    let zoom = 200u32.div_ceil(crop.width.min(crop.height)).clamp(1, 16);
    let (pw, ph) = (crop.width * zoom, crop.height * zoom);
    let (gap, label_h) = (8u32, 40u32);
    let n = panels.len() as u32;
    let w = n * pw + (n + 1) * gap;
    let h = ph + label_h + gap;
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    for (i, p) in panels.iter().enumerate() {
        let x0 = gap + i as u32 * (pw + gap);
        for y in 0..crop.height {
            let start = ((crop.y + y) * width + crop.x) as usize;
            let row = crate::film::srgb8(&p.pixels[start..start + crop.width as usize], exposure);
            for dy in 0..zoom {
                let oy = label_h + y * zoom + dy;
                for x in 0..crop.width {
                    for dx in 0..zoom {
                        let o = ((oy * w + x0 + x * zoom + dx) * 3) as usize;
                        rgb[o..o + 3].copy_from_slice(&row[x as usize * 3..x as usize * 3 + 3]);
                    }
                }
            }
        }
    }
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        let err = |e: plotters::drawing::DrawingAreaErrorKind<_>| format!("figure: {e}");
        for (i, p) in panels.iter().enumerate() {
            let x0 = (gap + i as u32 * (pw + gap)) as i32;
            for (k, line) in p.label.lines().take(2).enumerate() {
                root.draw(&Text::new(
                    line.to_string(),
                    (x0, 4 + 17 * k as i32),
                    ("sans-serif", 14).into_font().color(&BLACK),
                ))
                .map_err(err)?;
            }
        }
        root.present().map_err(err)?;
    }
    png(w, h, rgb)
}
