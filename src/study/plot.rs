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

/// Draws the series legend of a chart, boxed, in the labels' font.
fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> std::result::Result<(), String> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .draw()
        .map_err(|e| e.to_string())
}

/// A plot's point series: its label, colour and (x, y) points.
pub type Series<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

/// Error against wall time, log-log, one colour per integrator, the Pareto
/// front joined by a line.
pub fn error_vs_time(rows: &[StudyRow], case: &str, path: &Path) -> Result<()> {
    let pts: Vec<&StudyRow> = rows.iter().filter(|r| r.case == case).collect();
    let colours = [("explicit", RED), ("implicit", BLUE), ("cranknicolson", GREEN), ("rkl2", MAGENTA)];
    let series: Vec<Series> = colours
        .iter()
        .map(|&(name, col)| {
            (name, col, pts.iter().filter(|r| r.integrator == name).map(|r| (r.seconds, r.error)).collect())
        })
        .collect();
    let front: Vec<(f64, f64)> = pareto(rows, case).into_iter().map(|i| (rows[i].seconds, rows[i].error)).collect();
    log_log_scatter(
        &format!("{case}: error against wall time (Pareto front joined)"),
        "wall time of the time loop [s]",
        if case == "V1" { "max error / heated-face rise" } else { "max error in θ" },
        &series,
        &[("Pareto front", front)],
        path,
    )
}

/// A log-log scatter plot: point series (label, colour, (x, y) points) and
/// black lines (label, points); points with x or y ≤ 0 are left out.
pub fn log_log_scatter(
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[Series],
    lines: &[(&str, Vec<(f64, f64)>)],
    path: &Path,
) -> Result<()> {
    font()?;
    let err = plot_err(path);
    let all: Vec<(f64, f64)> =
        series.iter().flat_map(|s| s.2.iter().copied()).filter(|&(x, y)| x > 0.0 && y > 0.0).collect();
    if all.is_empty() {
        return Ok(());
    }
    let (tmin, tmax) = all.iter().fold((f64::MAX, 0.0f64), |a, r| (a.0.min(r.0), a.1.max(r.0)));
    let (emin, emax) = all.iter().fold((f64::MAX, 0.0f64), |a, r| (a.0.min(r.1), a.1.max(r.1)));
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 26))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d((tmin * 0.7..tmax * 1.4).log_scale(), (emin * 0.7..emax * 1.4).log_scale())
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    for (name, col, pts) in series {
        let col = *col;
        let pts: Vec<(f64, f64)> = pts.iter().copied().filter(|&(x, y)| x > 0.0 && y > 0.0).collect();
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 4, col.filled())))
            .map_err(|e| err(e.to_string()))?
            .label(*name)
            .legend(move |(x, y)| Circle::new((x, y), 4, col.filled()));
    }
    for (name, pts) in lines {
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), BLACK.stroke_width(2)))
            .map_err(|e| err(e.to_string()))?
            .label(*name);
    }
    legend(&mut chart).map_err(&err)?;
    root.present().map_err(|e| err(e.to_string()))?;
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
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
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
    let cols = [RED, BLUE, GREEN, MAGENTA, CYAN, BLACK];
    for (k, &t) in times.iter().enumerate() {
        let col = cols[k % cols.len()];
        let line: Vec<(f64, f64)> = (0..=400).map(|i| i as f64 / 400.0).map(|xx| (xx, exact(xx, t))).collect();
        chart
            .draw_series(LineSeries::new(line, col.stroke_width(2)))
            .map_err(|e| err(e.to_string()))?
            .label(format!("t = {t:.0} s"))
            .legend(move |(a, b)| PathElement::new(vec![(a, b), (a + 20, b)], col.stroke_width(2)));
        chart
            .draw_series(x.iter().zip(&calor[k]).map(|(&xx, &tt)| Circle::new((xx, tt), 4, col.filled())))
            .map_err(|e| err(e.to_string()))?;
    }
    legend(&mut chart).map_err(&err)?;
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
        let f = dir.path().join("f.png");
        figure1(&[0.0, 0.5, 1.0], &[10.0], &[vec![310.0, 305.0, 300.0]], |x, _| 310.0 - 10.0 * x, &f).unwrap();
        for path in [p, f] {
            let bytes = std::fs::read(&path).unwrap();
            assert_eq!(&bytes[1..4], b"PNG", "{}", path.display());
            assert!(bytes.len() > 5000);
        }
    }
}
