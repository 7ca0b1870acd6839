//! Heatmaps of a sweep, with the project's plotting (`plotters` and the embedded DejaVu font
//! of [`report::figures`]): one per law, and an overview with every law.
//!
//! A cell's colour is its convergence margin, `log10(max_i RMS e_i(t >= t0) / bound_i)`:
//! blue below 0 (converged; darker is further inside), red above (not converged), black where
//! the run diverged and grey where the cell's scenario is invalid. The black contour is the
//! convergence boundary, the level 0 of the margin (marching squares over the cell centres).
//! Cells sit at equal distances whatever the axis's spacing; the tick labels give the values.

use std::ops::Range;
use std::path::Path;

use anyhow::Context;
use plotters::coord::Shift;
use plotters::prelude::*;
use scenario::LawName;
use sweep::Results;
use sweep::keys::axis_key;
use sweep::results::Kind;

use report::figures::{FONT, register_fonts};

/// The margin's colour scale [log10].
const LOW: f64 = -3.0;
const HIGH: f64 = 2.0;
const DIVERGED: RGBColor = RGBColor(25, 25, 25);
const INVALID: RGBColor = RGBColor(200, 200, 200);
const CONTOUR: RGBColor = RGBColor(0, 0, 0);

/// What one cell shows.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Shade {
    /// The convergence margin (log10).
    Margin(f64),
    Diverged,
    Invalid,
}

/// The shades of one law's cells, indexed `[j][i]` (row = second axis).
fn shades(results: &Results, law: LawName) -> Vec<Vec<Shade>> {
    let grid = &results.grid;
    let nx = grid.axes[0].len();
    let ny = grid.axes.get(1).map_or(1, Vec::len);
    let mut out = vec![vec![Shade::Invalid; nx]; ny];
    for c in 0..grid.cells() {
        let Some(r) = results.get(c, law) else {
            continue;
        };
        let (i, j) = (c % nx, c / nx);
        out[j][i] = match r.outcome {
            Kind::Diverged => Shade::Diverged,
            Kind::Invalid => Shade::Invalid,
            _ => r.margin().map_or(Shade::Invalid, Shade::Margin),
        };
    }
    out
}

/// The field the contour follows: the margin, diverged cells far outside, invalid ones unknown.
fn level(s: Shade) -> f64 {
    match s {
        Shade::Margin(m) => m.clamp(LOW, HIGH),
        Shade::Diverged => HIGH + 1.0,
        Shade::Invalid => f64::NAN,
    }
}

fn mix(a: (f64, f64, f64), b: (f64, f64, f64), u: f64) -> RGBColor {
    let c = |x: f64, y: f64| (x + (y - x) * u).round().clamp(0.0, 255.0) as u8;
    RGBColor(c(a.0, b.0), c(a.1, b.1), c(a.2, b.2))
}

/// Blue (well inside) to white (the boundary) to red (far outside).
fn color(s: Shade) -> RGBColor {
    match s {
        Shade::Diverged => DIVERGED,
        Shade::Invalid => INVALID,
        Shade::Margin(m) => {
            let m = m.clamp(LOW, HIGH);
            if m <= 0.0 {
                mix((247.0, 251.0, 255.0), (8.0, 48.0, 107.0), m / LOW)
            } else {
                mix((255.0, 245.0, 235.0), (165.0, 15.0, 21.0), m / HIGH)
            }
        }
    }
}

/// Segments of the level-0 contour of `field` (`[j][i]`, centres at integer coordinates),
/// by marching squares; squares with an unknown corner are left out.
fn contour(field: &[Vec<f64>]) -> Vec<[(f64, f64); 2]> {
    let mut segments = Vec::new();
    let ny = field.len();
    let nx = field.first().map_or(0, Vec::len);
    if ny < 2 {
        // One axis: the boundary is where neighbours disagree, a vertical line between them.
        for i in 1..nx {
            let (a, b) = (field[0][i - 1], field[0][i]);
            if a.is_finite() && b.is_finite() && (a < 0.0) != (b < 0.0) {
                let x = i as f64 - 1.0 + a / (a - b);
                segments.push([(x, -0.5), (x, 0.5)]);
            }
        }
        return segments;
    }
    for j in 0..ny - 1 {
        for i in 0..nx - 1 {
            // Corners counter-clockwise from the lower left.
            let corners = [
                ((i as f64, j as f64), field[j][i]),
                (((i + 1) as f64, j as f64), field[j][i + 1]),
                (((i + 1) as f64, (j + 1) as f64), field[j + 1][i + 1]),
                ((i as f64, (j + 1) as f64), field[j + 1][i]),
            ];
            if corners.iter().any(|(_, v)| !v.is_finite()) {
                continue;
            }
            // Where the level crosses each edge.
            let mut crossings = Vec::with_capacity(4);
            for e in 0..4 {
                let (p, a) = corners[e];
                let (q, b) = corners[(e + 1) % 4];
                if (a < 0.0) != (b < 0.0) {
                    let u = a / (a - b);
                    crossings.push((p.0 + u * (q.0 - p.0), p.1 + u * (q.1 - p.1)));
                }
            }
            match crossings.len() {
                2 => segments.push([crossings[0], crossings[1]]),
                4 => {
                    // A saddle: the centre's mean decides which corners connect.
                    let mean = corners.iter().map(|(_, v)| v).sum::<f64>() / 4.0;
                    if (mean < 0.0) == (corners[0].1 < 0.0) {
                        segments.push([crossings[0], crossings[3]]);
                        segments.push([crossings[1], crossings[2]]);
                    } else {
                        segments.push([crossings[0], crossings[1]]);
                        segments.push([crossings[2], crossings[3]]);
                    }
                }
                _ => {}
            }
        }
    }
    segments
}

/// The value at a fractional index of an axis, interpolated between neighbours.
fn value_at(values: &[f64], x: f64) -> f64 {
    let last = values.len().saturating_sub(1);
    let x = x.clamp(0.0, last as f64);
    let i = (x.floor() as usize).min(last.saturating_sub(1));
    if last == 0 {
        return values[0];
    }
    let u = x - i as f64;
    values[i] * (1.0 - u) + values[i + 1] * u
}

/// A value as a tick label: about three significant digits, in scientific notation for small
/// or large numbers and throughout an axis that spans more than two decades (`wide`).
fn label(v: f64, wide: bool) -> String {
    let a = v.abs();
    if v == 0.0 || a < 1e-12 {
        "0".into()
    } else if wide || !(1e-2..1e4).contains(&a) {
        format!("{v:.1e}")
    } else {
        let decimals = (2.0 - a.log10().floor()).max(0.0) as usize;
        let s = format!("{v:.decimals$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    }
}

fn axis_title(results: &Results, n: usize) -> String {
    let key = &results.sweep.file.axes[n].key;
    let unit = axis_key(key).map_or("", |k| k.unit);
    format!("{key} [{unit}]")
}

/// Draws one law's map into `area`.
fn draw_map<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    results: &Results,
    law: LawName,
    title: &str,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let shades = shades(results, law);
    let nx = shades[0].len();
    let ny = shades.len();
    let xs = results.grid.axes[0].clone();
    let ys = results
        .grid
        .axes
        .get(1)
        .cloned()
        .unwrap_or_else(|| vec![0.0]);
    let x_range: Range<f64> = -0.5..nx as f64 - 0.5;
    let y_range: Range<f64> = -0.5..ny as f64 - 0.5;
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 20))
        .margin(14)
        .x_label_area_size(52)
        .y_label_area_size(if ny > 1 { 78 } else { 10 })
        .build_cartesian_2d(x_range, y_range)?;
    let wide = |values: &[f64]| {
        let (lo, hi) = values.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
            (lo.min(v.abs()), hi.max(v.abs()))
        });
        lo > 0.0 && hi / lo > 100.0
    };
    let (x_wide, y_wide) = (wide(&xs), wide(&ys));
    let x_label = |x: &f64| label(value_at(&xs, *x), x_wide);
    let y_label = |y: &f64| label(value_at(&ys, *y), y_wide);
    let mut mesh = chart.configure_mesh();
    mesh.disable_mesh()
        .x_desc(axis_title(results, 0))
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .x_labels(nx.min(9))
        .x_label_formatter(&x_label);
    if ny > 1 {
        mesh.y_desc(axis_title(results, 1))
            .y_labels(ny.min(9))
            .y_label_formatter(&y_label);
    } else {
        mesh.y_labels(0);
    }
    mesh.draw()?;
    chart.draw_series(shades.iter().enumerate().flat_map(|(j, row)| {
        row.iter().enumerate().map(move |(i, s)| {
            let (x, y) = (i as f64, j as f64);
            Rectangle::new([(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)], color(*s).filled())
        })
    }))?;
    let field: Vec<Vec<f64>> = shades
        .iter()
        .map(|row| row.iter().map(|s| level(*s)).collect())
        .collect();
    let style = ShapeStyle {
        color: CONTOUR.to_rgba(),
        filled: false,
        stroke_width: 2,
    };
    chart.draw_series(
        contour(&field)
            .into_iter()
            .map(|[a, b]| PathElement::new(vec![a, b], style)),
    )?;
    Ok(())
}

/// The colour scale and the legend, in a strip.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (w, h) = area.dim_in_pixel();
    let (w, h) = (w as i32, h as i32);
    let text = |size| (FONT, size).into_font().color(&BLACK);
    let top = 60;
    let bottom = h - 230;
    let bar = (20, 50);
    let span = (bottom - top).max(1);
    for p in top..bottom {
        let m = HIGH - (HIGH - LOW) * (p - top) as f64 / span as f64;
        area.draw(&Rectangle::new(
            [(bar.0, p), (bar.1, p + 1)],
            color(Shade::Margin(m)).filled(),
        ))?;
    }
    for m in [2.0, 1.0, 0.0, -1.0, -2.0, -3.0] {
        let p = top + ((HIGH - m) / (HIGH - LOW) * span as f64) as i32;
        area.draw(&PathElement::new(vec![(bar.1, p), (bar.1 + 5, p)], BLACK))?;
        area.draw(&Text::new(format!("{m:+.0}"), (bar.1 + 8, p - 7), text(14)))?;
    }
    area.draw(&Text::new("margin", (10, top - 44), text(15)))?;
    area.draw(&Text::new("log10(RMS e / bound)", (10, top - 24), text(12)))?;
    let mut y = bottom + 24;
    for (swatch, what) in [
        (None, "convergence boundary"),
        (Some(DIVERGED), "diverged"),
        (Some(INVALID), "invalid scenario"),
    ] {
        match swatch {
            Some(c) => area.draw(&Rectangle::new([(bar.0, y), (bar.1, y + 16)], c.filled()))?,
            None => area.draw(&PathElement::new(
                vec![(bar.0, y + 8), (bar.1, y + 8)],
                ShapeStyle {
                    color: CONTOUR.to_rgba(),
                    filled: false,
                    stroke_width: 2,
                },
            ))?,
        }
        area.draw(&Text::new(what, (bar.0, y + 20), text(13)))?;
        y += 58;
    }
    let _ = w;
    Ok(())
}

const LEGEND_WIDTH: u32 = 170;

fn law_title(results: &Results, law: LawName) -> String {
    format!(
        "{}: basin area {:.3}",
        law.as_str(),
        results.basin(law).area()
    )
}

/// One law's heatmap as a PNG.
pub fn draw_law(results: &Results, law: LawName, path: &Path) -> anyhow::Result<()> {
    register_fonts()?;
    let context = || format!("drawing {}", path.display());
    let root = BitMapBackend::new(path, (820 + LEGEND_WIDTH, 760)).into_drawing_area();
    root.fill(&WHITE).with_context(context)?;
    let body = root
        .titled(&format!("Sweep {}", results.sweep.file.name), (FONT, 24))
        .with_context(context)?;
    let (map, legend) = body.split_horizontally(820);
    draw_map(&map, results, law, &law_title(results, law)).with_context(context)?;
    draw_legend(&legend).with_context(context)?;
    root.present().with_context(context)?;
    Ok(())
}

/// Every law's heatmap side by side (two a row), with one legend.
pub fn draw_overview(results: &Results, path: &Path) -> anyhow::Result<()> {
    register_fonts()?;
    let laws = &results.sweep.file.laws;
    let columns = laws.len().min(2);
    let rows = laws.len().div_ceil(2);
    let (cell_w, cell_h) = (600u32, 540u32);
    let width = cell_w * columns as u32 + LEGEND_WIDTH;
    let height = 50 + cell_h * rows as u32;
    let context = || format!("drawing {}", path.display());
    let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
    root.fill(&WHITE).with_context(context)?;
    let body = root
        .titled(
            &format!(
                "Sweep {}: where each law converges",
                results.sweep.file.name
            ),
            (FONT, 24),
        )
        .with_context(context)?;
    let (maps, legend) = body.split_horizontally(cell_w * columns as u32);
    let areas = maps.split_evenly((rows, columns));
    for (law, area) in laws.iter().zip(&areas) {
        draw_map(area, results, *law, &law_title(results, *law)).with_context(context)?;
    }
    draw_legend(&legend).with_context(context)?;
    root.present().with_context(context)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A disc of converged cells gives a closed contour around it, between its cells and
    /// their neighbours.
    #[test]
    fn the_contour_surrounds_a_converged_region() {
        let n = 9;
        let field: Vec<Vec<f64>> = (0..n)
            .map(|j| {
                (0..n)
                    .map(|i| {
                        let (x, y) = (i as f64 - 4.0, j as f64 - 4.0);
                        (x * x + y * y).sqrt() - 2.5
                    })
                    .collect()
            })
            .collect();
        let segments = contour(&field);
        assert!(segments.len() > 8, "{}", segments.len());
        for [a, b] in &segments {
            for p in [a, b] {
                let r = ((p.0 - 4.0).powi(2) + (p.1 - 4.0).powi(2)).sqrt();
                assert!((r - 2.5).abs() < 0.3, "{p:?} at radius {r}");
            }
        }
        // Unknown cells leave their squares out.
        let mut holey = field.clone();
        holey[4][6] = f64::NAN;
        assert!(contour(&holey).len() < segments.len());
    }

    #[test]
    fn values_between_cells_are_interpolated() {
        let v = [1.0, 2.0, 4.0];
        assert_eq!(value_at(&v, 0.0), 1.0);
        assert_eq!(value_at(&v, 1.5), 3.0);
        assert_eq!(value_at(&v, 2.0), 4.0);
        assert_eq!(value_at(&[5.0], 0.3), 5.0);
        assert_eq!(label(0.000123, false), "1.2e-4");
        assert_eq!(label(-0.5, false), "-0.5");
        assert_eq!(label(2000.0, false), "2000");
        assert_eq!(label(0.0316, true), "3.2e-2");
    }
}
