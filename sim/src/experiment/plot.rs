//! SVG figures: learning curves and regret curves (mean ± standard error
//! over runs, as the paper's Fig. 1 left) and the selected contexts (Fig. 1
//! right: all runs in blue, one representative run in red). SVG only: text is
//! left to the viewer, so no font files are needed.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::error::ExperimentError;
use super::learner::{Method, Readout};
use super::output::ExperimentInfo;
use super::runner::RunRecord;
use super::summary::{CurvePoint, curve, methods_in, readouts_in, representative_run};

pub const CONTEXTS_PLOT_FILE: &str = "selected_contexts.svg";

/// `learning_curves-<readout>.svg`: mean reward, policy read as `readout`.
pub fn learning_curves_file(readout: Readout) -> String {
    format!("learning_curves-{}.svg", readout.slug())
}

/// `regret_curves-<readout>.svg`: mean regret, policy read as `readout`.
pub fn regret_curves_file(readout: Readout) -> String {
    format!("regret_curves-{}.svg", readout.slug())
}

/// A method's curve: (episode, mean, standard error) per evaluation point.
type Curve = (Method, Vec<(usize, f64, f64)>);

fn colour(method: Method) -> RGBColor {
    match method {
        Method::Random => RGBColor(127, 127, 127),
        Method::BoCpsUcb => RGBColor(31, 119, 180),
        Method::BoCpsEs => RGBColor(44, 160, 44),
        Method::Aces1 => RGBColor(255, 127, 14),
        Method::Aces20 => RGBColor(214, 39, 40),
        Method::AcesLocal => RGBColor(148, 103, 189),
    }
}

fn plot_error(path: &Path) -> impl Fn(&dyn std::fmt::Display) -> ExperimentError + '_ {
    move |e| ExperimentError::Plot {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// y range covering every mean ± error, with a 5 % margin (and a unit range
/// if all values coincide).
fn y_range(curves: &[Curve]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, points) in curves {
        for &(_, m, e) in points {
            lo = lo.min(m - e);
            hi = hi.max(m + e);
        }
    }
    if !lo.is_finite() || !hi.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 {
        return (lo - 0.5, hi + 0.5);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

/// Mean curves with shaded ± standard-error bands, one per method.
fn draw_curves(
    path: &Path,
    title: &str,
    y_label: &str,
    episodes: usize,
    curves: &[Curve],
) -> Result<(), ExperimentError> {
    let err = plot_error(path);
    let root = SVGBackend::new(path, (800, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (y0, y1) = y_range(curves);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0f64..episodes as f64, y0..y1)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("Episode")
        .y_desc(y_label)
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(|e| err(&e))?;
    for (method, points) in curves {
        let c = colour(*method);
        let band: Vec<(f64, f64)> = points
            .iter()
            .map(|&(x, m, e)| (x as f64, m + e))
            .chain(points.iter().rev().map(|&(x, m, e)| (x as f64, m - e)))
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(band, c.mix(0.18))))
            .map_err(|e| err(&e))?;
        chart
            .draw_series(LineSeries::new(
                points.iter().map(|&(x, m, _)| (x as f64, m)),
                c.stroke_width(2),
            ))
            .map_err(|e| err(&e))?
            .label(method.name())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

fn curve_points(
    records: &[RunRecord],
    readout: Readout,
    pick: fn(&CurvePoint) -> (f64, Option<f64>),
) -> Vec<Curve> {
    methods_in(records)
        .into_iter()
        .map(|m| {
            let points = curve(records, m, readout)
                .iter()
                .map(|p| {
                    let (mean, se) = pick(p);
                    (p.episode, mean, se.unwrap_or(0.0))
                })
                .collect();
            (m, points)
        })
        .collect()
}

/// The selected contexts, one panel per method: the first two context
/// dimensions (or the context against the episode for one dimension); the
/// representative run is chosen by the final reward read as `readout`.
fn draw_contexts(
    path: &Path,
    info: &ExperimentInfo,
    records: &[RunRecord],
    readout: Readout,
) -> Result<(), ExperimentError> {
    let err = plot_error(path);
    let methods = methods_in(records);
    let cols = methods.len().clamp(1, 3);
    let rows = methods.len().div_ceil(cols).max(1);
    let root = SVGBackend::new(path, (360 * cols as u32, 340 * rows as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let b = &info.context_bounds;
    let two_d = b.dim() >= 2;
    let (x_range, y_range) = if two_d {
        (b.lower()[0]..b.upper()[0], b.lower()[1]..b.upper()[1])
    } else {
        (
            b.lower()[0]..b.upper()[0],
            0.0..info.protocol.episodes as f64,
        )
    };
    let point = |t: &super::runner::Trial| {
        if two_d {
            (t.context[0], t.context[1])
        } else {
            (t.context[0], t.episode as f64)
        }
    };
    for (panel, &method) in root.split_evenly((rows, cols)).iter().zip(&methods) {
        let representative = representative_run(records, method, readout);
        let mut chart = ChartBuilder::on(panel)
            .caption(method.name(), ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(35)
            .y_label_area_size(45)
            .build_cartesian_2d(x_range.clone(), y_range.clone())
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("s0")
            .y_desc(if two_d { "s1" } else { "episode" })
            .label_style(("sans-serif", 12))
            .axis_desc_style(("sans-serif", 14))
            .draw()
            .map_err(|e| err(&e))?;
        let of_method = || records.iter().filter(move |r| r.method == method);
        chart
            .draw_series(
                of_method()
                    .flat_map(|r| &r.trials)
                    .map(|t| Circle::new(point(t), 2, BLUE.mix(0.45).filled())),
            )
            .map_err(|e| err(&e))?;
        chart
            .draw_series(
                of_method()
                    .filter(|r| Some(r.run) == representative)
                    .flat_map(|r| &r.trials)
                    .map(|t| Circle::new(point(t), 3, RED.filled())),
            )
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}

/// Writes the figures into `dir` and returns their paths: learning and
/// regret curves for every readout present, then the selected contexts.
pub fn write_plots(
    dir: &Path,
    info: &ExperimentInfo,
    records: &[RunRecord],
) -> Result<Vec<PathBuf>, ExperimentError> {
    let episodes = info.protocol.episodes;
    let readouts = readouts_in(records);
    let mut paths = Vec::new();
    for &readout in &readouts {
        let learning = dir.join(learning_curves_file(readout));
        draw_curves(
            &learning,
            &format!(
                "Offline performance at the test contexts, policy: {}",
                readout.name()
            ),
            "Mean reward",
            episodes,
            &curve_points(records, readout, |p| p.reward),
        )?;
        let regret = dir.join(regret_curves_file(readout));
        draw_curves(
            &regret,
            &format!(
                "Regret against the per-context optimum, policy: {}",
                readout.name()
            ),
            "Mean regret",
            episodes,
            &curve_points(records, readout, |p| p.regret),
        )?;
        paths.extend([learning, regret]);
    }
    let contexts = dir.join(CONTEXTS_PLOT_FILE);
    draw_contexts(
        &contexts,
        info,
        records,
        readouts.first().copied().unwrap_or(Readout::Creps),
    )?;
    paths.push(contexts);
    Ok(paths)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::output::tests::{info, record, scratch_dir};

    #[test]
    fn plots_are_svg_with_one_curve_per_method_and_readout_and_one_panel_per_method() {
        let dir = scratch_dir("plots");
        let recs: Vec<RunRecord> = [Method::Random, Method::Aces1, Method::Aces20]
            .into_iter()
            .flat_map(|m| (0..3).map(move |r| record(m, r)))
            .collect();
        let paths = write_plots(&dir, &info(), &recs).unwrap();
        // Learning and regret curves of the two readouts present, contexts.
        assert_eq!(paths.len(), 5);
        for p in &paths {
            let svg = std::fs::read_to_string(p).unwrap();
            assert!(svg.starts_with("<svg"), "{}", p.display());
        }
        let learning = std::fs::read_to_string(&paths[0]).unwrap();
        for name in ["Random", "ACES_1", "ACES_20"] {
            assert_eq!(
                learning.matches(&format!("\n{name}\n")).count(),
                1,
                "{name}"
            );
        }
        let contexts = std::fs::read_to_string(&paths[4]).unwrap();
        // 3 methods × 3 runs × 3 trials blue, plus 3 trials of each representative run red.
        assert_eq!(contexts.matches("<circle").count(), 27 + 9);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
