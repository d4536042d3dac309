//! PNG plots of the study (plotters, bitmap backend, text with ab_glyph from
//! a system TrueType font).

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;

use super::{pareto, StudyRow};
use calor::error::{CalorError, Result};

/// Fonts tried, in order (Debian's fonts-dejavu-core first).
const FONTS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

fn font() -> Result<()> {
    static DONE: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        let path = FONTS.iter().find(|p| Path::new(p).is_file()).ok_or_else(|| {
            format!("no TrueType font for plot labels (looked for {}; Debian: fonts-dejavu-core)", FONTS.join(", "))
        })?;
        let bytes: &'static [u8] =
            Box::leak(std::fs::read(path).map_err(|e| format!("{path}: {e}"))?.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| format!("{path}: not a usable font"))
    })
    .clone()
    .map_err(|reason| CalorError::InvalidArgument { field: "plot".into(), reason })
}

fn plot_err(path: &Path) -> impl Fn(String) -> CalorError + '_ {
    move |e| CalorError::Io { path: path.to_path_buf(), source: std::io::Error::other(e) }
}

/// Error against wall time, log-log: colour by integrator, marker by
/// resolution (particles across the slab), the Pareto front as a staircase
/// with some of its points labelled by configuration.
pub fn error_vs_time(rows: &[StudyRow], case: &str, path: &Path) -> Result<()> {
    let pts: Vec<&StudyRow> = rows.iter().filter(|r| r.case == case).collect();
    let mut resolutions: Vec<usize> = pts.iter().map(|r| r.resolution).collect();
    resolutions.sort_unstable();
    resolutions.dedup();
    let front = pareto(rows, case);
    // The front's points labelled by configuration, those at least 1.4×
    // slower than the last labelled one (closer labels would overlap).
    let mut labelled: Vec<usize> = Vec::new();
    for &i in &front {
        if labelled.last().is_none_or(|&j| rows[i].seconds >= 1.4 * rows[j].seconds) {
            labelled.push(i);
        }
    }
    let on_front = |r: &StudyRow| labelled.iter().any(|&i| std::ptr::eq(&rows[i], r));
    let series: Vec<Series> = ["explicit", "implicit", "cranknicolson", "rkl2"]
        .iter()
        .map(|&name| Series {
            name: name.replace("cranknicolson", "crank_nicolson"),
            points: pts
                .iter()
                .filter(|r| r.integrator == name)
                .map(|r| {
                    let shape = resolutions.iter().position(|&n| n == r.resolution).unwrap_or(0);
                    let label = if on_front(r) {
                        format!("h/dx {} {} {}", r.h_ratio, r.kernel, r.precision)
                    } else {
                        String::new()
                    };
                    (r.seconds, r.error, shape, label)
                })
                .collect(),
        })
        .filter(|s| !s.points.is_empty())
        .collect();
    let markers: Vec<String> = resolutions.iter().map(|n| format!("L/dx = {n}")).collect();
    let markers: Vec<&str> = markers.iter().map(String::as_str).collect();
    let front: Vec<(f64, f64)> = front.into_iter().map(|i| (rows[i].seconds, rows[i].error)).collect();
    log_log_scatter(
        &format!("{case}: error against wall time"),
        "wall time of the time loop [s]",
        if case == "V1" { "max error / heated-face rise [-]" } else { "max error in θ [-]" },
        &series,
        &markers,
        &[("Pareto front", front)],
        path,
    )
}

/// The Okabe–Ito palette (Okabe & Ito 2008, "Color Universal Design"):
/// told apart with the common colour-vision deficiencies.
pub const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(230, 159, 0),   // orange
    RGBColor(86, 180, 233),  // sky blue
    RGBColor(0, 0, 0),       // black
];

/// A marker's outline, in pixels about its centre: shape 0 a disc, 1 a
/// square, 2 a triangle, 3 a diamond (then again), radius `r`.
fn marker(shape: usize, r: f64) -> Vec<(i32, i32)> {
    let (n, turn, scale) = match shape % 4 {
        0 => (16, 0.0, 1.0),
        1 => (4, 0.25, 1.25),
        2 => (3, -0.25, 1.35),
        _ => (4, 0.0, 1.35),
    };
    (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * (i as f64 / n as f64 + turn / 2.0);
            ((r * scale * a.cos()).round() as i32, (r * scale * a.sin()).round() as i32)
        })
        .collect()
}

/// A marker drawn at pixel `(x, y)` of a drawing area.
fn marker_at(shape: usize, (x, y): (i32, i32), r: f64, col: RGBColor) -> Polygon<(i32, i32)> {
    Polygon::new(marker(shape, r).into_iter().map(|(a, b)| (x + a, y + b)).collect::<Vec<_>>(), col.filled())
}

/// The k-th front's line: black, then greys (the colours are the series').
fn front_colour(k: usize) -> RGBColor {
    [RGBColor(0, 0, 0), RGBColor(140, 140, 140), RGBColor(200, 200, 200)][k % 3]
}

/// A plot's point series: its name (the legend's), and its points (x, y,
/// marker shape, label drawn beside the point or "").
pub struct Series {
    /// Legend entry.
    pub name: String,
    /// (x, y, marker shape index, label).
    pub points: Vec<(f64, f64, usize, String)>,
}

/// Tick values and their labels on a log axis over [lo, hi]: the decades,
/// with 2 and 5 between them where the range spans less than two decades
/// and every digit where it spans less than one;
/// labels are written from the digits, not from the floating-point value.
fn log_ticks(lo: f64, hi: f64) -> Vec<(f64, String)> {
    let (k0, k1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let mantissas: &[u32] = match hi / lo {
        r if r < 10.0 => &[1, 2, 3, 4, 5, 6, 7, 8, 9],
        r if r < 100.0 => &[1, 2, 5],
        _ => &[1],
    };
    let mut ticks = Vec::new();
    for k in k0..=k1 {
        for &m in mantissas {
            let v = m as f64 * 10f64.powi(k);
            if v >= lo * 0.999 && v <= hi * 1.001 {
                ticks.push((v, decimal(m, k)));
            }
        }
    }
    ticks
}

/// m · 10^k written out: "0.002", "50", "1e-5" beyond five places.
fn decimal(m: u32, k: i32) -> String {
    match k {
        k if (0..=5).contains(&k) => format!("{m}{}", "0".repeat(k as usize)),
        k if (-5..0).contains(&k) => format!("0.{}{m}", "0".repeat((-k - 1) as usize)),
        k => format!("{m}e{k}"),
    }
}

/// A log-log scatter plot with the legend beside the data: point series
/// (colour by series, marker shapes as `markers` names them), optional
/// point labels, and fronts drawn as staircases (label, points sorted by
/// x). Points with x or y ≤ 0 are left out.
pub fn log_log_scatter(
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[Series],
    markers: &[&str],
    fronts: &[(&str, Vec<(f64, f64)>)],
    path: &Path,
) -> Result<()> {
    font()?;
    let err = plot_err(path);
    let e = |x: &dyn std::fmt::Display| err(x.to_string());
    let all: Vec<(f64, f64)> =
        series.iter().flat_map(|s| s.points.iter().map(|p| (p.0, p.1))).filter(|&(x, y)| x > 0.0 && y > 0.0).collect();
    if all.is_empty() {
        return Ok(());
    }
    let (xmin, xmax) = all.iter().fold((f64::MAX, 0.0f64), |a, r| (a.0.min(r.0), a.1.max(r.0)));
    let (ymin, ymax) = all.iter().fold((f64::MAX, 0.0f64), |a, r| (a.0.min(r.1), a.1.max(r.1)));
    let (x0, x1, y0, y1) = (xmin / 1.3, xmax * 1.3, ymin / 1.3, ymax * 1.3);
    let (xt, yt) = (log_ticks(x0, x1), log_ticks(y0, y1));
    let root = BitMapBackend::new(path, (1200, 720)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let (plot, side) = root.split_horizontally(900);
    let mut chart = ChartBuilder::on(&plot)
        .caption(title, ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(55)
        .y_label_area_size(80)
        .build_cartesian_2d(
            (x0..x1).log_scale().with_key_points(xt.iter().map(|t| t.0).collect()),
            (y0..y1).log_scale().with_key_points(yt.iter().map(|t| t.0).collect()),
        )
        .map_err(|x| e(&x))?;
    let label_of = |ticks: &[(f64, String)], v: f64| {
        ticks.iter().find(|t| (t.0 / v - 1.0).abs() < 1e-9).map_or(String::new(), |t| t.1.clone())
    };
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&|v| label_of(&xt, *v))
        .y_label_formatter(&|v| label_of(&yt, *v))
        .light_line_style(WHITE)
        .bold_line_style(BLACK.mix(0.15))
        .label_style(("sans-serif", 17))
        .axis_desc_style(("sans-serif", 18))
        .draw()
        .map_err(|x| e(&x))?;
    for (k, (_, pts)) in fronts.iter().enumerate() {
        let mut stairs = Vec::new();
        for (i, &(x, y)) in pts.iter().enumerate() {
            if i > 0 {
                stairs.push((x, stairs.last().map_or(y, |p: &(f64, f64)| p.1)));
            }
            stairs.push((x, y));
        }
        chart.draw_series(LineSeries::new(stairs, front_colour(k).stroke_width(2))).map_err(|x| e(&x))?;
    }
    for (k, s) in series.iter().enumerate() {
        let col = PALETTE[k % PALETTE.len()];
        let pts: Vec<_> = s.points.iter().filter(|p| p.0 > 0.0 && p.1 > 0.0).collect();
        chart
            .draw_series(
                pts.iter().map(|p| EmptyElement::at((p.0, p.1)) + Polygon::new(marker(p.2, 5.0), col.filled())),
            )
            .map_err(|x| e(&x))?;
        chart
            .draw_series(pts.iter().filter(|p| !p.3.is_empty()).map(|p| {
                EmptyElement::at((p.0, p.1))
                    + Text::new(p.3.clone(), (7, -16), ("sans-serif", 13).into_font().color(&col))
            }))
            .map_err(|x| e(&x))?;
    }
    // The legend, beside the data: series (colour), markers (shape), fronts.
    let mut y = 70;
    let text = |s: &str, x: i32, y: i32| Text::new(s.to_string(), (x, y), ("sans-serif", 16).into_font());
    for (k, s) in series.iter().enumerate() {
        side.draw(&marker_at(0, (20, y + 8), 6.0, PALETTE[k % PALETTE.len()])).map_err(|x| e(&x))?;
        side.draw(&text(&s.name, 36, y)).map_err(|x| e(&x))?;
        y += 26;
    }
    // The marker shapes the points use, when they tell more than one thing apart.
    let used: Vec<usize> =
        (0..markers.len()).filter(|&k| series.iter().any(|s| s.points.iter().any(|p| p.2 == k))).collect();
    if used.len() > 1 {
        y += 12;
        for (k, m) in used.iter().map(|&k| (k, markers[k])) {
            side.draw(&marker_at(k, (20, y + 8), 6.0, RGBColor(90, 90, 90))).map_err(|x| e(&x))?;
            side.draw(&text(m, 36, y)).map_err(|x| e(&x))?;
            y += 26;
        }
    }
    if !fronts.is_empty() {
        y += 12;
        for (k, (name, _)) in fronts.iter().enumerate() {
            side.draw(&PathElement::new(vec![(8, y + 8), (32, y + 8)], front_colour(k).stroke_width(2)))
                .map_err(|x| e(&x))?;
            side.draw(&text(name, 36, y)).map_err(|x| e(&x))?;
            y += 26;
        }
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// The seed paper's Figure 1 remade: temperature along the cube's axis at
/// several times, Calor's probe values as markers over the exact curves.
pub fn figure1(
    x: &[f64],
    times: &[f64],
    calor: &[Vec<f64>],
    exact: impl Fn(f64, f64) -> f64,
    path: &Path,
) -> Result<()> {
    font()?;
    let err = plot_err(path);
    let tmax = calor.iter().flatten().fold(f64::MIN, |a, &b| a.max(b));
    let tmin = calor.iter().flatten().fold(f64::MAX, |a, &b| a.min(b));
    let root = BitMapBackend::new(path, (1150, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let (plot, side) = root.split_horizontally(930);
    let mut chart = ChartBuilder::on(&plot)
        .caption("Seed cube: temperature along the axis (markers: Calor, lines: exact V1)", ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, (tmin - 2.0)..(tmax + 5.0))
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("x [m]")
        .y_desc("T [K]")
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    let cols = PALETTE;
    for (k, &t) in times.iter().enumerate() {
        let col = cols[k % cols.len()];
        let line: Vec<(f64, f64)> = (0..=400).map(|i| i as f64 / 400.0).map(|xx| (xx, exact(xx, t))).collect();
        chart.draw_series(LineSeries::new(line, col.stroke_width(2))).map_err(|e| err(e.to_string()))?;
        chart
            .draw_series(
                x.iter()
                    .zip(&calor[k])
                    .map(|(&xx, &tt)| EmptyElement::at((xx, tt)) + Polygon::new(marker(k, 5.0), col.filled())),
            )
            .map_err(|e| err(e.to_string()))?;
        let y = 70 + 28 * k as i32;
        side.draw(&PathElement::new(vec![(6, y + 8), (34, y + 8)], col.stroke_width(2)))
            .map_err(|e| err(e.to_string()))?;
        side.draw(&marker_at(k, (20, y + 8), 5.0, col)).map_err(|e| err(e.to_string()))?;
        side.draw(&Text::new(format!("t = {t:.0} s"), (42, y), ("sans-serif", 16).into_font()))
            .map_err(|e| err(e.to_string()))?;
    }
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(integrator: &str, seconds: f64, error: f64) -> StudyRow {
        StudyRow {
            case: "V1",
            resolution: 20,
            h_ratio: 1.5,
            kernel: "wendlandc2".into(),
            integrator: integrator.into(),
            precision: "f32".into(),
            backend: "cpu".into(),
            particles: 320,
            steps: 10,
            seconds,
            error,
        }
    }

    #[test]
    fn plots_are_written_as_png() {
        if font().is_err() {
            eprintln!("skipped: no TrueType font on this machine");
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        let rows = vec![row("explicit", 0.1, 1e-2), row("implicit", 0.2, 5e-3), row("cranknicolson", 0.05, 2e-2)];
        let p = dir.path().join("e.png");
        error_vs_time(&rows, "V1", &p).unwrap();
        assert_eq!(log_ticks(0.003, 0.03).iter().map(|t| t.1.as_str()).collect::<Vec<_>>(), ["0.005", "0.01", "0.02"]);
        assert_eq!(log_ticks(0.05, 20.0).iter().map(|t| t.1.as_str()).collect::<Vec<_>>(), ["0.1", "1", "10"]);
        assert_eq!(decimal(1, -7), "1e-7");
        let f = dir.path().join("f.png");
        figure1(&[0.0, 0.5, 1.0], &[10.0], &[vec![310.0, 305.0, 300.0]], |x, _| 310.0 - 10.0 * x, &f).unwrap();
        for path in [p, f] {
            let bytes = std::fs::read(&path).unwrap();
            assert_eq!(&bytes[1..4], b"PNG", "{}", path.display());
            assert!(bytes.len() > 5000);
        }
    }
}
