//! One PNG per recording, laid out like the paper's figures: nominal and actual trajectories,
//! tracking error, phase trajectories and forces for every law; the sliding surface and the
//! error phase spaces for sliding mode (Figs. 3-4); parameter estimates and the Lyapunov
//! function for Slotine-Li (Figs. 5-7).
//!
//! Text needs a font and CI machines need not have one, so DejaVu Sans comes from the `dejavu`
//! crate, embedded in the binary.

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use super::{LawSeries, ReportError, Run};

const WIDTH: u32 = 1400;
const ROW_HEIGHT: u32 = 420;
const TITLE_HEIGHT: u32 = 50;
pub const FONT: &str = "sans-serif";

/// Matplotlib's "tab10" colours: axis 1, axis 2, then the parameter estimates.
const COLORS: [RGBColor; 5] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
];
const NOMINAL: RGBColor = RGBColor(0, 0, 0);

/// One line of a panel.
struct Series {
    label: String,
    points: Vec<(f64, f64)>,
    color: RGBColor,
    dashed: bool,
    /// A guide (a prescription, an exact value) that does not set the axis ranges.
    guide: bool,
}

impl Series {
    fn solid(label: impl Into<String>, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points,
            color,
            dashed: false,
            guide: false,
        }
    }

    fn dashed(label: impl Into<String>, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Self {
            dashed: true,
            ..Self::solid(label, color, points)
        }
    }

    fn guide(label: impl Into<String>, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Self {
            guide: true,
            ..Self::dashed(label, color, points)
        }
    }
}

/// One chart of the figure.
struct Panel {
    title: String,
    x_desc: String,
    y_desc: String,
    series: Vec<Series>,
    /// Fit the y range to the bulk of the samples and clip the rest: a start-up peak hundreds
    /// of times the steady value would otherwise flatten the whole run into one line.
    clip_peaks: bool,
}

impl Panel {
    fn new(title: &str, x_desc: &str, y_desc: &str, series: Vec<Series>) -> Self {
        Self {
            title: title.into(),
            x_desc: x_desc.into(),
            y_desc: y_desc.into(),
            series,
            clip_peaks: false,
        }
    }

    fn clipping_peaks(self) -> Self {
        Self {
            clip_peaks: true,
            ..self
        }
    }
}

/// Draws the figure of one run into `path` (PNG).
pub fn draw(run: &Run, path: &Path) -> crate::Result<()> {
    register_fonts()?;
    let rows = panels(run);
    let height = TITLE_HEIGHT + ROW_HEIGHT * rows.len() as u32;
    let root = BitMapBackend::new(path, (WIDTH, height)).into_drawing_area();
    let context = |e: DrawingAreaErrorKind<_>| ReportError::Draw {
        path: path.to_path_buf(),
        cause: e.to_string(),
    };
    root.fill(&WHITE).map_err(context)?;
    let disturbance = if run.disturbed() {
        "with disturbance"
    } else {
        "without disturbance"
    };
    let title = format!(
        "{}: {} law, {disturbance}, {} s",
        run.name(),
        run.law().as_str(),
        run.scenario.duration
    );
    let body = root.titled(&title, (FONT, 28)).map_err(context)?;
    let row_areas = body.split_evenly((rows.len(), 1));
    for (row, area) in rows.iter().zip(&row_areas) {
        for (panel, cell) in row.iter().zip(area.split_evenly((1, row.len()))) {
            draw_panel(&cell, panel).map_err(context)?;
        }
    }
    root.present().map_err(context)?;
    Ok(())
}

pub fn register_fonts() -> crate::Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
            && register_font(FONT, FontStyle::Bold, dejavu::sans::bold()).is_ok()
    });
    if !ok {
        return Err(ReportError::Fonts);
    }
    Ok(())
}

/// The figure's rows of panels for the run's law: trajectories and tracking error, the phase
/// trajectories, the settled error and the forces, then the law's own diagnostics.
fn panels(run: &Run) -> Vec<Vec<Panel>> {
    let errors: Vec<[f64; 2]> = (0..run.t.len()).map(|i| run.error(i)).collect();
    let mut rows = vec![
        vec![trajectories(run), tracking_error(run, &errors)],
        vec![phase_panel(run, 0, "rad"), phase_panel(run, 1, "m")],
        vec![settled_error(run, &errors), forces(run)],
    ];
    // The law's own diagnostics, as its declaration asks, two panels a row.
    let mut law_panels: Vec<Panel> = Vec::new();
    for series in &run.law_series {
        law_panels.extend(law_field_panels(run, series));
    }
    while !law_panels.is_empty() {
        let rest = law_panels.split_off(law_panels.len().min(2));
        rows.push(std::mem::replace(&mut law_panels, rest));
    }
    rows
}

/// Axis `i` of `xs` over the times `t`.
fn over_time(t: &[f64], xs: &[[f64; 2]], i: usize) -> Vec<(f64, f64)> {
    t.iter().zip(xs).map(|(t, x)| (*t, x[i])).collect()
}

fn trajectories(run: &Run) -> Panel {
    let t = &run.t;
    Panel::new(
        "Trajectories: nominal (dashed) and actual",
        "t [s]",
        "q1 [rad], q2 [m]",
        vec![
            Series::solid("q1 [rad]", COLORS[0], over_time(t, &run.q, 0)),
            Series::solid("q2 [m]", COLORS[1], over_time(t, &run.q, 1)),
            Series::dashed("nominal", NOMINAL, over_time(t, &run.q_nominal, 0)),
            Series::dashed("", NOMINAL, over_time(t, &run.q_nominal, 1)),
        ],
    )
}

fn tracking_error(run: &Run, errors: &[[f64; 2]]) -> Panel {
    Panel::new(
        "Tracking error e = q - q_nominal",
        "t [s]",
        "e1 [rad], e2 [m]",
        vec![
            Series::solid("e1 [rad]", COLORS[0], over_time(&run.t, errors, 0)),
            Series::solid("e2 [m]", COLORS[1], over_time(&run.t, errors, 1)),
        ],
    )
}

/// The tracking error after [`super::SETTLE_TIME`].
fn settled_error(run: &Run, errors: &[[f64; 2]]) -> Panel {
    let settle_tick = (super::SETTLE_TIME / run.scenario.period).round() as u64;
    let settled = |i: usize| -> Vec<(f64, f64)> {
        (0..run.t.len())
            .filter(|&k| run.tick[k] >= settle_tick)
            .map(|k| (run.t[k], errors[k][i]))
            .collect()
    };
    Panel::new(
        &format!(
            "Tracking error after the start-up (t >= {} s)",
            super::SETTLE_TIME
        ),
        "t [s]",
        "e1 [rad], e2 [m]",
        vec![
            Series::solid("e1 [rad]", COLORS[0], settled(0)),
            Series::solid("e2 [m]", COLORS[1], settled(1)),
        ],
    )
}

/// Velocity over position of axis `i`, actual and nominal.
fn phase_panel(run: &Run, i: usize, unit: &str) -> Panel {
    let phase = |q: &[[f64; 2]], qd: &[[f64; 2]]| -> Vec<(f64, f64)> {
        q.iter().zip(qd).map(|(q, qd)| (q[i], qd[i])).collect()
    };
    Panel::new(
        &format!(
            "Phase trajectory of q{}: nominal (dashed) and actual",
            i + 1
        ),
        &format!("q{} [{unit}]", i + 1),
        &format!("q{}' [{unit}/s]", i + 1),
        vec![
            Series::solid("actual", COLORS[i], phase(&run.q, &run.qd)),
            Series::dashed("nominal", NOMINAL, phase(&run.q_nominal, &run.qd_nominal)),
        ],
    )
}

/// The applied forces, and in a disturbed run the negated disturbance beside them.
fn forces(run: &Run) -> Panel {
    let t = &run.force_t;
    let mut series = vec![
        Series::solid("Q1 [N m]", COLORS[0], over_time(t, &run.force, 0)),
        Series::solid("Q2 [N]", COLORS[1], over_time(t, &run.force, 1)),
    ];
    if run.disturbed() {
        // The paper points out the "negative" image of the disturbance in the forces.
        for i in 0..2 {
            let minus_d = t
                .iter()
                .zip(&run.disturbance)
                .map(|(t, d)| (*t, -d[i]))
                .collect();
            series.push(Series::dashed(
                format!("-d{} (disturbance, negated)", i + 1),
                COLORS[i],
                minus_d,
            ));
        }
    }
    Panel::new(
        "Generalised forces applied by the plant",
        "t [s]",
        "Q1 [N m], Q2 [N]",
        series,
    )
    .clipping_peaks()
}

/// A declared field's description without its unit, and the unit: `"S = ... [rad/s, m/s]."`
/// gives `("S = ...", "rad/s, m/s")`.
fn title_and_unit(field: &controller::laws::Field) -> (String, String) {
    let d = field.description.trim_end_matches('.');
    match d.rsplit_once(" [") {
        Some((title, unit)) => (title.to_string(), unit.trim_end_matches(']').to_string()),
        None => (d.to_string(), String::new()),
    }
}

/// Names of a field's components for the legend.
fn component_names(field: &controller::laws::Field, n: usize) -> Vec<String> {
    if !field.components.is_empty() {
        return field.components.iter().map(|c| c.to_string()).collect();
    }
    match n {
        1 => vec![field.name.to_string()],
        2 => vec!["axis 1".into(), "axis 2".into()],
        _ => (0..n).map(|i| format!("{}[{i}]", field.name)).collect(),
    }
}

/// The panels of one declared field: over time (with its reference dashed), the two axes
/// against each other, and each axis's phase space against its prescribed relaxation.
fn law_field_panels(run: &Run, series: &LawSeries) -> Vec<Panel> {
    let field = series.field;
    let plot = field.plot;
    let values = &series.values;
    let n = values.first().map_or(0, Vec::len);
    let (title, unit) = title_and_unit(field);
    let names = component_names(field, n);
    let component = |j: usize| -> Vec<(f64, f64)> {
        run.t
            .iter()
            .zip(values)
            .filter_map(|(t, v)| v.get(j).map(|x| (*t, *x)))
            .collect()
    };
    let mut panels = Vec::new();
    let mut over_time = Vec::new();
    let reference = plot.reference.map(|r| r(&run.scenario));
    let (t0, t1) = bounds(run.t.iter().copied());
    for j in 0..n {
        let color = COLORS[j % COLORS.len()];
        let label = names.get(j).cloned().unwrap_or_default();
        over_time.push(Series::solid(label, color, component(j)));
        if let Some(exact) = reference.as_ref().and_then(|r| r.get(j)) {
            over_time.push(Series::dashed("", color, vec![(t0, *exact), (t1, *exact)]));
        }
    }
    let heading = if reference.is_some() {
        format!("{title} (dashed: exact values)")
    } else {
        title.clone()
    };
    let over_time = Panel::new(&heading, "t [s]", &unit, over_time);
    if plot.series {
        panels.push(if plot.clip_peaks {
            over_time.clipping_peaks()
        } else {
            over_time
        });
    }
    if plot.axes_phase && n == 2 {
        let points = values.iter().map(|v| (v[0], v[1])).collect();
        panels.push(
            Panel::new(
                &format!("{title}: axis 1 against axis 2"),
                &names[0],
                &names[1],
                vec![Series::solid("", COLORS[2], points)],
            )
            .clipping_peaks(),
        );
    }
    if let Some(relaxation) = plot.relaxation {
        for j in 0..n {
            panels.push(rate_phase(run, values, j, &names[j], relaxation));
        }
    }
    panels
}

/// The phase space `(x, x')` of one component against the prescribed relaxation
/// `x' = f(x)` (for the sliding surface, paper eq. 2 and Figs. 3-4).
fn rate_phase(
    run: &Run,
    values: &[Vec<f64>],
    j: usize,
    name: &str,
    relaxation: fn(&scenario::Scenario, f64) -> f64,
) -> Panel {
    let period = run.scenario.period;
    let points: Vec<(f64, f64)> = (1..values.len())
        .map(|k| {
            let dt = (run.tick[k] - run.tick[k - 1]) as f64 * period;
            (values[k][j], (values[k][j] - values[k - 1][j]) / dt)
        })
        .collect();
    let (lo, hi) = bounds(points.iter().map(|p| p.0));
    let prescribed = (0..=200)
        .map(|i| {
            let x = lo + (hi - lo) * i as f64 / 200.0;
            (x, relaxation(&run.scenario, x))
        })
        .collect();
    Panel::new(
        &format!("Phase space of {name}"),
        name,
        &format!("rate of {name} [1/s]"),
        vec![
            Series::solid("(x, x')", COLORS[j % COLORS.len()], points),
            Series::guide("prescribed relaxation", NOMINAL, prescribed),
        ],
    )
    .clipping_peaks()
}

/// Smallest and largest finite value; `(0, 1)` for none.
fn bounds(xs: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = xs
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x), hi.max(x))
        });
    if lo > hi { (0.0, 1.0) } else { (lo, hi) }
}

/// The largest magnitude an axis shows. A chart's range, its margins and its span must stay
/// finite: near `f64::MAX` they overflow (a state of -1.7e308 gave an axis from -inf, on which
/// the chart never finished). Values beyond are clipped, and the title says so.
const PLOT_LIMIT: f64 = 1e300;

/// Where a point beyond the axes is moved before clipping, so that the clipping arithmetic
/// stays finite; a line to it leaves the chart where the line to the real point would, to a
/// thousandth of a segment.
const POINT_LIMIT: f64 = 1e303;

/// `(lo, hi)` within [`PLOT_LIMIT`], noting on `clipped` what was cut off.
fn within_plot_limit((lo, hi): (f64, f64), name: &str, clipped: &mut Vec<String>) -> (f64, f64) {
    let limited = (lo.max(-PLOT_LIMIT), hi.min(PLOT_LIMIT));
    if limited != (lo, hi) && !clipped.iter().any(|c| c.starts_with(name)) {
        clipped.push(format!("{name} {} to {}", short(lo), short(hi)));
    }
    if limited.0 > limited.1 {
        // Everything lies beyond one side.
        return if lo > 0.0 {
            (PLOT_LIMIT / 2.0, PLOT_LIMIT)
        } else {
            (-PLOT_LIMIT, -PLOT_LIMIT / 2.0)
        };
    }
    limited
}

/// A plotting range around `(lo, hi)`: `below` and `above` are margins as fractions of the
/// span; never empty.
fn padded((lo, hi): (f64, f64), below: f64, above: f64) -> std::ops::Range<f64> {
    let span = hi - lo;
    if span > 0.0 {
        (lo - span * below)..(hi + span * above)
    } else {
        let pad = (lo.abs() * 0.1).max(1e-9);
        (lo - pad)..(hi + pad)
    }
}

/// The range of the bulk of `ys` (0.2 % to 99.8 %) with a generous margin, clamped to the full
/// range; `None` when nothing lies outside it.
fn bulk_range(mut ys: Vec<f64>) -> Option<(f64, f64)> {
    ys.retain(|y| y.is_finite());
    if ys.len() < 100 {
        return None;
    }
    ys.sort_by(f64::total_cmp);
    let at = |q: f64| ys[((ys.len() - 1) as f64 * q).round() as usize];
    let (lo, hi) = (at(0.002), at(0.998));
    let span = (hi - lo).max(1e-12);
    let (lo, hi) = (
        (lo - 0.5 * span).max(ys[0]),
        (hi + 0.5 * span).min(ys[ys.len() - 1]),
    );
    (lo > ys[0] || hi < ys[ys.len() - 1]).then_some((lo, hi))
}

/// Tick labels for an axis spanning `range`: fixed decimals when the numbers read well that
/// way, else scientific notation.
fn tick_formatter(range: &std::ops::Range<f64>) -> impl Fn(&f64) -> String + use<> {
    let magnitude = range.start.abs().max(range.end.abs());
    let span = (range.end - range.start).abs().max(1e-300);
    let fixed = (1e-2..1e4).contains(&magnitude);
    // Plotters puts about ten labels on an axis; one more digit than their step needs.
    let decimals = (1.0 - (span / 10.0).log10()).floor().clamp(0.0, 6.0) as usize;
    move |v: &f64| {
        if v.abs() < span * 1e-9 {
            "0".into()
        } else if fixed {
            let s = format!("{v:.decimals$}");
            if s.contains('.') {
                s.trim_end_matches('0').trim_end_matches('.').to_string()
            } else {
                s
            }
        } else {
            format!("{v:.1e}")
        }
    }
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let data = || {
        panel
            .series
            .iter()
            .filter(|s| !s.guide)
            .flat_map(|s| s.points.iter())
    };
    let labelled = panel.series.iter().any(|s| !s.label.is_empty());
    let mut title = panel.title.clone();
    let mut clipped = Vec::new();
    let axis_bounds =
        |coordinate: fn(&(f64, f64)) -> f64, name: &str, clipped: &mut Vec<String>| {
            let full = bounds(data().map(coordinate));
            match panel
                .clip_peaks
                .then(|| bulk_range(data().map(coordinate).collect()))
            {
                Some(Some(bulk)) => {
                    clipped.push(format!("{name} {} to {}", short(full.0), short(full.1)));
                    bulk
                }
                _ => full,
            }
        };
    let x_bounds = axis_bounds(|p| p.0, "x", &mut clipped);
    let x_bounds = within_plot_limit(x_bounds, "x", &mut clipped);
    let y_bounds = axis_bounds(|p| p.1, "y", &mut clipped);
    let y_bounds = within_plot_limit(y_bounds, "y", &mut clipped);
    if !clipped.is_empty() {
        title += &format!(" [clipped; {}]", clipped.join(", "));
    }
    let x = padded(x_bounds, 0.02, 0.02);
    // Head room for the legend in the upper right corner.
    let y = padded(y_bounds, 0.06, if labelled { 0.3 } else { 0.06 });
    let (x_label, y_label) = (tick_formatter(&x), tick_formatter(&y));
    let (x_lo, x_hi, y_lo, y_hi) = (x.start, x.end, y.start, y.end);
    let mut chart = ChartBuilder::on(area)
        .caption(&title, (FONT, 19))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(84)
        .build_cartesian_2d(x, y)?;
    chart
        .configure_mesh()
        .x_desc(&panel.x_desc)
        .y_desc(&panel.y_desc)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .x_label_formatter(&x_label)
        .y_label_formatter(&y_label)
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()?;
    for s in &panel.series {
        let style = ShapeStyle {
            color: s.color.to_rgba(),
            filled: false,
            stroke_width: if s.dashed { 1 } else { 2 },
        };
        let rect = (x_lo, x_hi, y_lo, y_hi);
        let mut anno = None;
        for piece in clip_polyline(&s.points, rect) {
            let drawn = if s.dashed {
                chart.draw_series(DashedLineSeries::new(piece, 7, 5, style))?
            } else {
                chart.draw_series(LineSeries::new(piece, style))?
            };
            anno = Some(drawn);
        }
        let Some(anno) = anno else { continue };
        if !s.label.is_empty() {
            anno.label(s.label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], style));
        }
    }
    if labelled {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .label_font((FONT, 14))
            .draw()?;
    }
    Ok(())
}

/// The parts of a polyline inside `(x_lo, x_hi, y_lo, y_hi)`, each segment cut where it
/// crosses the border (Liang-Barsky), so clipped peaks leave the chart as they would on paper.
fn clip_polyline(points: &[(f64, f64)], rect: (f64, f64, f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let mut pieces: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut open = false;
    // Only finite values: a non-finite point is not drawn at all.
    let limit = |v: f64| {
        if v.is_finite() {
            v.clamp(-POINT_LIMIT, POINT_LIMIT)
        } else {
            v
        }
    };
    let near = |(x, y): (f64, f64)| (limit(x), limit(y));
    for w in points.windows(2) {
        let w = [near(w[0]), near(w[1])];
        let Some((a, b)) = clip_segment(w[0], w[1], rect) else {
            open = false;
            continue;
        };
        match pieces.last_mut() {
            Some(piece) if open && piece.last() == Some(&a) => piece.push(b),
            _ => pieces.push(vec![a, b]),
        }
        // The next segment continues this piece only if this one ended at its own end point.
        open = b == w[1];
    }
    if points.len() == 1 {
        let (x, y) = points[0];
        if (rect.0..=rect.1).contains(&x) && (rect.2..=rect.3).contains(&y) {
            pieces.push(vec![points[0]]);
        }
    }
    pieces
}

fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    (x_lo, x_hi, y_lo, y_hi): (f64, f64, f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - x_lo),
        (dx, x_hi - a.0),
        (-dy, a.1 - y_lo),
        (dy, y_hi - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    if t0 > t1 || !(a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite()) {
        return None;
    }
    let at = |t: f64| {
        if t == 0.0 {
            a
        } else if t == 1.0 {
            b
        } else {
            (a.0 + t * dx, a.1 + t * dy)
        }
    };
    Some((at(t0), at(t1)))
}

/// A number in about three significant digits, for a title.
fn short(v: f64) -> String {
    let a = v.abs();
    let s = if a >= 1e6 {
        // Fixed notation would print every one of up to 309 digits.
        return format!("{v:.2e}");
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else if a >= 1e-2 {
        format!("{v:.3}")
    } else {
        return format!("{v:.2e}");
    };
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}
