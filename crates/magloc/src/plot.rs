//! Plots as plain SVG: the map as a heat map with tracks over it, and cumulative error
//! curves (the paper's CEP figures). The heat map is embedded as a PNG image.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use fusion::metrics::TrackPoint;
use mag_map::{MagMap, SUPPORT_UNCOVERED};

/// A named, coloured track.
#[derive(Debug, Clone, Copy)]
pub struct Series<'a> {
    /// Legend label.
    pub label: &'a str,
    /// SVG colour.
    pub color: &'a str,
    /// The track.
    pub points: &'a [TrackPoint],
    /// Drawn as separate dots (waypoints, accepted fixes) instead of a line.
    pub dots: bool,
}

/// Colours of the solutions, as in the paper's figures: truth red, INS blue, MM cyan,
/// MM/INS black.
pub const TRUTH: &str = "#d62728";
/// INS colour.
pub const INS: &str = "#1f77b4";
/// MM colour.
pub const MM: &str = "#17becf";
/// MM/INS colour.
pub const MM_INS: &str = "#111111";
/// Colour of the accepted closed-loop fixes (`locate --plot`).
pub const FIX: &str = "#ff7f0e";
/// Colour of the offline smoothed closed loop (`mm_ins_smoothed`, `--smooth`).
pub const MM_INS_SMOOTHED: &str = "#2ca02c";

/// Largest raster side for heat maps, pixels.
const MAX_RASTER: usize = 1600;

/// Field magnitude `sqrt(m_h² + m_v²)` of covered nodes as an RGBA raster (north up),
/// downsampled to at most [`MAX_RASTER`] pixels a side; also the value range.
fn raster(map: &MagMap) -> (Vec<u8>, usize, usize, f32, f32) {
    let step = map.width().max(map.height()).div_ceil(MAX_RASTER).max(1);
    let (w, h) = (map.width().div_ceil(step), map.height().div_ceil(step));
    let mag = |v: [f32; 2]| (v[0] * v[0] + v[1] * v[1]).sqrt();
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for (v, &s) in map.values_ut().iter().zip(map.support()) {
        if s != SUPPORT_UNCOVERED {
            lo = lo.min(mag(*v));
            hi = hi.max(mag(*v));
        }
    }
    if !(hi > lo) {
        hi = lo + 1.0;
    }
    let mut rgba = vec![0u8; w * h * 4];
    for py in 0..h {
        let j = map.height() - 1 - (py * step).min(map.height() - 1);
        for px in 0..w {
            let i = (px * step).min(map.width() - 1);
            let k = (py * w + px) * 4;
            match map.node(i, j) {
                Some((v, s)) if s != SUPPORT_UNCOVERED => {
                    let c = viridis((mag(v) - lo) / (hi - lo));
                    rgba[k..k + 3].copy_from_slice(&c);
                    rgba[k + 3] = 255;
                }
                _ => rgba[k..k + 4].copy_from_slice(&[240, 240, 240, 255]),
            }
        }
    }
    (rgba, w, h, lo, hi)
}

fn encode_png(rgba: &[u8], w: usize, h: usize) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w as u32, h as u32);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().context("PNG header")?;
        writer.write_image_data(rgba).context("PNG data")?;
    }
    Ok(out)
}

/// Writes the map as a PNG heat map of the field magnitude.
pub fn map_png(map: &MagMap, path: &Path) -> Result<()> {
    let (rgba, w, h, _, _) = raster(map);
    std::fs::write(path, encode_png(&rgba, w, h)?)
        .with_context(|| format!("{}: cannot write", path.display()))
}

/// Writes the map as an SVG heat map with `tracks` drawn over it; the view is the map's
/// extent, or the tracks' bounding box (plus a margin) when `zoom_to_tracks`.
pub fn map_svg(
    map: &MagMap,
    tracks: &[Series],
    title: &str,
    zoom_to_tracks: bool,
    path: &Path,
) -> Result<()> {
    let (rgba, w, h, lo, hi) = raster(map);
    let png = encode_png(&rgba, w, h)?;
    let (mx0, my0, mx1, my1) = map.extent_m();
    let (mut x0, mut y0, mut x1, mut y1) = (mx0, my0, mx1, my1);
    if zoom_to_tracks {
        let pts = tracks.iter().flat_map(|t| t.points.iter());
        let (a, b, c, d) = pts.fold(
            (
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            ),
            |(a, b, c, d), p| (a.min(p.x_m), b.min(p.y_m), c.max(p.x_m), d.max(p.y_m)),
        );
        if a.is_finite() && d.is_finite() {
            let m = 3.0;
            (x0, y0, x1, y1) = (a - m, b - m, c + m, d + m);
        }
    }
    let span = (x1 - x0).max(y1 - y0).max(1.0);
    let scale = 800.0 / span; // px per metre
    let (pw, ph) = ((x1 - x0) * scale, (y1 - y0) * scale);
    let (left, top, right, bottom) = (60.0, 40.0, 170.0, 50.0);
    let sx = |x: f64| left + (x - x0) * scale;
    let sy = |y: f64| top + (y1 - y) * scale;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{:.0}" height="{:.0}" font-family="sans-serif" font-size="12">"#,
        pw + left + right,
        ph + top + bottom
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{left}" y="22" font-size="15">{}</text>"#,
        xml(title)
    );
    let _ = writeln!(
        s,
        r#"<clipPath id="view"><rect x="{left}" y="{top}" width="{pw:.1}" height="{ph:.1}"/></clipPath><g clip-path="url(#view)">"#
    );
    let _ = writeln!(
        s,
        r#"<image x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" preserveAspectRatio="none" style="image-rendering:pixelated" href="data:image/png;base64,{}"/>"#,
        sx(mx0),
        sy(my1),
        (mx1 - mx0) * scale,
        (my1 - my0) * scale,
        base64(&png)
    );
    for t in tracks.iter().filter(|t| !t.dots) {
        let mut d = String::new();
        let stride = (t.points.len() / 4000).max(1);
        for (k, p) in t.points.iter().step_by(stride).enumerate() {
            let _ = write!(
                d,
                "{}{:.1},{:.1} ",
                if k == 0 { "M" } else { "L" },
                sx(p.x_m),
                sy(p.y_m)
            );
        }
        let _ = writeln!(
            s,
            r#"<path d="{d}" fill="none" stroke="{}" stroke-width="1.6" stroke-linejoin="round"/>"#,
            t.color
        );
    }
    for t in tracks.iter().filter(|t| t.dots) {
        let _ = write!(
            s,
            r#"<g fill="{}" stroke="white" stroke-width="0.6">"#,
            t.color
        );
        for p in t.points {
            let _ = write!(
                s,
                r#"<circle cx="{:.1}" cy="{:.1}" r="3.2"/>"#,
                sx(p.x_m),
                sy(p.y_m)
            );
        }
        let _ = writeln!(s, "</g>");
    }
    let _ = writeln!(s, "</g>");
    let _ = writeln!(
        s,
        r#"<rect x="{left}" y="{top}" width="{pw:.1}" height="{ph:.1}" fill="none" stroke="black"/>"#
    );
    axis_ticks(&mut s, x0, x1, sx, top + ph, true);
    axis_ticks(&mut s, y0, y1, sy, left, false);
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">x (m)</text>"#,
        left + pw / 2.0,
        top + ph + 38.0
    );
    let _ = writeln!(
        s,
        r#"<text transform="translate(16,{:.1}) rotate(-90)" text-anchor="middle">y (m)</text>"#,
        top + ph / 2.0
    );
    // Legend and colour bar.
    let lx = left + pw + 15.0;
    for (k, t) in tracks.iter().enumerate() {
        let y = top + 10.0 + 18.0 * k as f64;
        if t.dots {
            let _ = write!(
                s,
                r#"<circle cx="{}" cy="{y}" r="3.2" fill="{}"/>"#,
                lx + 10.0,
                t.color
            );
        } else {
            let _ = write!(
                s,
                r#"<line x1="{lx}" y1="{y}" x2="{}" y2="{y}" stroke="{}" stroke-width="3"/>"#,
                lx + 20.0,
                t.color
            );
        }
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}">{}</text>"#,
            lx + 26.0,
            y + 4.0,
            xml(t.label)
        );
    }
    let cb_top = top + 20.0 + 18.0 * tracks.len() as f64;
    let cb_h = 160.0;
    for k in 0..32 {
        let c = viridis(1.0 - k as f32 / 31.0);
        let _ = writeln!(
            s,
            r#"<rect x="{lx}" y="{:.1}" width="14" height="{:.1}" fill="rgb({},{},{})"/>"#,
            cb_top + cb_h * k as f64 / 32.0,
            cb_h / 32.0 + 0.5,
            c[0],
            c[1],
            c[2]
        );
    }
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{:.1}">{hi:.1} µT</text><text x="{}" y="{:.1}">{lo:.1} µT</text><text x="{lx}" y="{:.1}">|M|</text>"#,
        lx + 18.0,
        cb_top + 10.0,
        lx + 18.0,
        cb_top + cb_h,
        cb_top - 4.0
    );
    let _ = writeln!(s, "</svg>");
    std::fs::write(path, s).with_context(|| format!("{}: cannot write", path.display()))
}

/// Writes the cumulative distribution of each error set (the paper's CEP plots).
pub fn cep_svg(curves: &[(&str, &str, &[f64])], title: &str, path: &Path) -> Result<()> {
    let max_err = curves
        .iter()
        .flat_map(|c| c.2.iter())
        .copied()
        .filter(|e| e.is_finite())
        .fold(0.0f64, f64::max)
        .max(0.5);
    let x_max = nice_ceil(max_err);
    let (left, top, w, h) = (60.0, 40.0, 560.0, 340.0);
    let sx = |e: f64| left + e / x_max * w;
    let sy = |p: f64| top + h - p / 100.0 * h;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{}" font-family="sans-serif" font-size="12">"#,
        left + w + 150.0,
        top + h + 50.0
    );
    let _ = writeln!(
        s,
        r#"<rect width="100%" height="100%" fill="white"/><text x="{left}" y="22" font-size="15">{}</text>"#,
        xml(title)
    );
    for k in 0..=4 {
        let p = 25.0 * k as f64;
        let _ = writeln!(
            s,
            r##"<line x1="{left}" x2="{}" y1="{:.1}" y2="{:.1}" stroke="#ddd"/><text x="{}" y="{:.1}" text-anchor="end">{p:.0} %</text>"##,
            left + w,
            sy(p),
            sy(p),
            left - 5.0,
            sy(p) + 4.0
        );
    }
    axis_ticks(&mut s, 0.0, x_max, sx, top + h, true);
    let _ = writeln!(
        s,
        r#"<rect x="{left}" y="{top}" width="{w}" height="{h}" fill="none" stroke="black"/><text x="{}" y="{}" text-anchor="middle">horizontal error (m)</text>"#,
        left + w / 2.0,
        top + h + 38.0
    );
    for (k, (label, color, errors)) in curves.iter().enumerate() {
        let mut e: Vec<f64> = errors.iter().copied().filter(|x| x.is_finite()).collect();
        e.sort_by(f64::total_cmp);
        let n = e.len().max(1) as f64;
        let mut d = format!("M{:.1},{:.1} ", sx(0.0), sy(0.0));
        let stride = (e.len() / 2000).max(1);
        for (i, v) in e.iter().enumerate().step_by(stride) {
            let _ = write!(d, "L{:.1},{:.1} ", sx(*v), sy(100.0 * (i + 1) as f64 / n));
        }
        if let Some(v) = e.last() {
            let _ = write!(d, "L{:.1},{:.1} ", sx(*v), sy(100.0));
        }
        let _ = writeln!(
            s,
            r#"<path d="{d}" fill="none" stroke="{color}" stroke-width="2"/>"#
        );
        let y = top + 10.0 + 18.0 * k as f64;
        let lx = left + w + 15.0;
        let _ = writeln!(
            s,
            r#"<line x1="{lx}" y1="{y}" x2="{}" y2="{y}" stroke="{color}" stroke-width="3"/><text x="{}" y="{}">{}</text>"#,
            lx + 20.0,
            lx + 26.0,
            y + 4.0,
            xml(label)
        );
    }
    let _ = writeln!(s, "</svg>");
    std::fs::write(path, s).with_context(|| format!("{}: cannot write", path.display()))
}

fn axis_ticks(
    s: &mut String,
    lo: f64,
    hi: f64,
    pos: impl Fn(f64) -> f64,
    at: f64,
    horizontal: bool,
) {
    let step = nice_step((hi - lo) / 6.0);
    let mut v = (lo / step).ceil() * step;
    while v <= hi + 1e-9 {
        let p = pos(v);
        if horizontal {
            let _ = writeln!(
                s,
                r#"<line x1="{p:.1}" x2="{p:.1}" y1="{at:.1}" y2="{:.1}" stroke="black"/><text x="{p:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
                at + 5.0,
                at + 18.0,
                fmt_tick(v)
            );
        } else {
            let _ = writeln!(
                s,
                r#"<line x1="{:.1}" x2="{at:.1}" y1="{p:.1}" y2="{p:.1}" stroke="black"/><text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"#,
                at - 5.0,
                at - 7.0,
                p + 4.0,
                fmt_tick(v)
            );
        }
        v += step;
    }
}

fn fmt_tick(v: f64) -> String {
    if (v - v.round()).abs() < 1e-9 {
        format!("{v:.0}")
    } else {
        format!("{v:.1}")
    }
}

fn nice_step(raw: f64) -> f64 {
    let raw = raw.max(1e-9);
    let p = 10f64.powf(raw.log10().floor());
    let m = raw / p;
    p * if m <= 1.0 {
        1.0
    } else if m <= 2.0 {
        2.0
    } else if m <= 5.0 {
        5.0
    } else {
        10.0
    }
}

fn nice_ceil(v: f64) -> f64 {
    let step = nice_step(v / 5.0);
    (v / step).ceil() * step
}

/// Viridis colour map, `t` in [0, 1].
fn viridis(t: f32) -> [u8; 3] {
    const STOPS: [[f32; 3]; 6] = [
        [68.0, 1.0, 84.0],
        [65.0, 68.0, 135.0],
        [42.0, 120.0, 142.0],
        [34.0, 168.0, 132.0],
        [122.0, 209.0, 81.0],
        [253.0, 231.0, 37.0],
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    } * (STOPS.len() - 1) as f32;
    let i = (t as usize).min(STOPS.len() - 2);
    let w = t - i as f32;
    let c = |k: usize| (STOPS[i][k] * (1.0 - w) + STOPS[i + 1][k] * w).round() as u8;
    [c(0), c(1), c(2)]
}

fn xml(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn base64(data: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(data.len().div_ceil(3) * 4);
    for chunk in data.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ALPHABET[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc4648_vectors() {
        for (raw, enc) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(raw.as_bytes()), enc);
        }
    }

    #[test]
    fn nice_steps() {
        assert_eq!(nice_step(0.7), 1.0);
        assert_eq!(nice_step(3.0), 5.0);
        assert_eq!(nice_step(13.0), 20.0);
        assert_eq!(nice_ceil(4.3), 5.0);
    }
}
