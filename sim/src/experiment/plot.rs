//! Figures, each written twice, as SVG and as PNG: learning curves and
//! regret curves (mean ± standard error over runs, as the paper's Fig. 1
//! left; regret on a log scale), the selected contexts (Fig. 1 right: all
//! runs in blue, one representative run in red) and the landing map (the
//! test targets and where the last evaluation's throws landed). The PNGs'
//! text is drawn with DejaVu Sans embedded in the binary, registered once,
//! so no font files are needed.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::error::ExperimentError;
use super::evaluation::OptimumLanding;
use super::method::{Method, Readout};
use super::output::ExperimentInfo;
use super::record::RunRecord;
use super::summary::{CurvePoint, curve, methods_in, readouts_in, representative_run};

/// File stem of the selected contexts.
pub const CONTEXTS_PLOT: &str = "selected_contexts";

/// `learning_curves-<readout>`: mean reward, policy read as `readout`.
pub fn learning_curves_stem(readout: Readout) -> String {
    format!("learning_curves-{}", readout.slug())
}

/// `regret_curves-<readout>`: mean regret, policy read as `readout`.
pub fn regret_curves_stem(readout: Readout) -> String {
    format!("regret_curves-{}", readout.slug())
}

/// `landing_map-<readout>`: where the last evaluation's throws landed.
pub fn landing_map_stem(readout: Readout) -> String {
    format!("landing_map-{}", readout.slug())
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

const FONT: &str = "sans-serif";

/// Registers DejaVu Sans as "sans-serif", once per process: the ab_glyph
/// text of both backends (the SVG's too, for its layout) needs a
/// registered font.
fn register_font() -> Result<(), String> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
                .map_err(|_| "the embedded DejaVu Sans font does not load".to_string())
        })
        .clone()
}

/// A drawing error as text (the backends' error types differ).
fn text<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// A figure that can be drawn on any backend.
trait Figure {
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Draws `figure` into `<dir>/<stem>.svg` and `<dir>/<stem>.png`.
fn write_figure(
    dir: &Path,
    stem: &str,
    figure: &impl Figure,
) -> Result<[PathBuf; 2], ExperimentError> {
    let svg = dir.join(format!("{stem}.svg"));
    let png = dir.join(format!("{stem}.png"));
    let fail = |path: &Path| {
        let path = path.to_path_buf();
        move |message| ExperimentError::Plot { path, message }
    };
    register_font().map_err(fail(&svg))?;
    render(figure, SVGBackend::new(&svg, figure.size())).map_err(fail(&svg))?;
    render(figure, BitMapBackend::new(&png, figure.size())).map_err(fail(&png))?;
    Ok([svg, png])
}

/// Draws `figure` on `backend` and writes it out (when the backend drops).
fn render<DB: DrawingBackend>(figure: &impl Figure, backend: DB) -> Result<(), String> {
    let root = backend.into_drawing_area();
    figure.draw(&root)?;
    root.present().map_err(text)
}

/// A tick label of the log axis, where the coordinate is log10(value):
/// the value to two significant digits.
fn power_label(log10: &f64) -> String {
    let v = 10f64.powf(*log10);
    if (1e-3..1e3).contains(&v) {
        let decimals = (1 - log10.floor() as i32).max(0) as usize;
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

/// Mean curves with shaded ± standard-error bands, one per method, the
/// legend beside the plot and the bands' meaning below it.
struct Curves {
    title: String,
    y_label: &'static str,
    episodes: usize,
    curves: Vec<Curve>,
    /// Runs behind the largest curve point.
    runs: usize,
    /// Log scale: values are drawn at log10, those ≤ 0 at the axis floor.
    log: bool,
}

impl Curves {
    /// The drawn coordinate of a value and the axis range.
    fn scale(&self) -> (impl Fn(f64) -> f64, (f64, f64)) {
        let values = || {
            self.curves
                .iter()
                .flat_map(|(_, p)| p.iter().flat_map(|&(_, m, e)| [m - e, m, m + e]))
        };
        let floor = if self.log {
            values()
                .filter(|v| *v > 0.0)
                .fold(f64::INFINITY, f64::min)
                .min(1.0)
                / 2.0
        } else {
            f64::NEG_INFINITY
        };
        let floor = if floor.is_finite() || !self.log {
            floor
        } else {
            1e-6
        };
        let log = self.log;
        let map = move |v: f64| {
            if log { v.max(floor).log10() } else { v }
        };
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in values() {
            lo = lo.min(map(v));
            hi = hi.max(map(v));
        }
        let range = if !lo.is_finite() || !hi.is_finite() {
            (0.0, 1.0)
        } else if hi - lo < 1e-12 {
            (lo - 0.5, hi + 0.5)
        } else {
            let pad = 0.05 * (hi - lo);
            (lo - pad, hi + pad)
        };
        (map, range)
    }
}

impl Figure for Curves {
    fn size(&self) -> (u32, u32) {
        (900, 560)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).map_err(text)?;
        let (main, caption) = root.split_vertically(520);
        let (plot, legend) = main.split_horizontally(730);
        let (map, (y0, y1)) = self.scale();
        let mut chart = ChartBuilder::on(&plot)
            .caption(&self.title, (FONT, 20))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(0..self.episodes as i64, y0..y1)
            .map_err(text)?;
        let power = |v: &f64| power_label(v);
        let plain = |v: &f64| format!("{v}");
        let mut mesh = chart.configure_mesh();
        mesh.x_desc("Episode")
            .y_desc(if self.log {
                format!("{} (log scale)", self.y_label)
            } else {
                self.y_label.to_string()
            })
            .x_label_formatter(&|x| x.to_string())
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 16))
            .light_line_style(BLACK.mix(0.04));
        if self.log {
            mesh.y_label_formatter(&power);
        } else {
            mesh.y_label_formatter(&plain);
        }
        mesh.draw().map_err(text)?;
        for (method, points) in &self.curves {
            let c = colour(*method);
            let band: Vec<(i64, f64)> = points
                .iter()
                .map(|&(x, m, e)| (x as i64, map(m + e)))
                .chain(points.iter().rev().map(|&(x, m, e)| (x as i64, map(m - e))))
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(band, c.mix(0.18))))
                .map_err(text)?;
            chart
                .draw_series(LineSeries::new(
                    points.iter().map(|&(x, m, _)| (x as i64, map(m))),
                    c.stroke_width(2),
                ))
                .map_err(text)?;
        }
        // The legend beside the plot, where it hides no curve.
        for (k, (method, _)) in self.curves.iter().enumerate() {
            let y = 70 + 26 * k as i32;
            let c = colour(*method);
            legend
                .draw(&PathElement::new(vec![(8, y), (36, y)], c.stroke_width(3)))
                .map_err(text)?;
            legend
                .draw(&Text::new(
                    method.name(),
                    (44, y - 8),
                    (FONT, 15).into_font().color(&BLACK),
                ))
                .map_err(text)?;
        }
        let mut note = format!(
            "Lines: mean over {} runs; shaded bands: ± 1 standard error of the mean.",
            self.runs
        );
        if self.log {
            note.push_str(
                " Values ≤ 0 (a policy beating the dense search) are drawn at the floor.",
            );
        }
        caption
            .draw(&Text::new(
                note,
                (20, 8),
                (FONT, 13).into_font().color(&BLACK),
            ))
            .map_err(text)
    }
}

fn curve_points(
    records: &[RunRecord],
    readout: Readout,
    pick: fn(&CurvePoint) -> (f64, Option<f64>),
) -> (Vec<Curve>, usize) {
    let mut runs = 0;
    let curves = methods_in(records)
        .into_iter()
        .map(|m| {
            let points = curve(records, m, readout)
                .iter()
                .map(|p| {
                    runs = runs.max(p.runs);
                    let (mean, se) = pick(p);
                    (p.episode, mean, se.unwrap_or(0.0))
                })
                .collect();
            (m, points)
        })
        .collect();
    (curves, runs)
}

/// A grid of panels, one per method, and the methods in it.
fn panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    methods: &[Method],
) -> Vec<(DrawingArea<DB, Shift>, Method)> {
    let cols = methods.len().clamp(1, 3);
    let rows = methods.len().div_ceil(cols).max(1);
    root.split_evenly((rows, cols))
        .into_iter()
        .zip(methods.iter().copied())
        .collect()
}

/// A method's panel of a grid: its caption (text, size), the axes over the
/// ranges with their descriptions, and a light mesh.
fn panel_chart<'a, DB: DrawingBackend>(
    panel: &'a DrawingArea<DB, Shift>,
    (caption, size): (&str, u32),
    (x_range, y_range): (Range<f64>, Range<f64>),
    (x_desc, y_desc): (&str, &str),
) -> Result<PanelChart<'a, DB>, String> {
    let mut chart = ChartBuilder::on(panel)
        .caption(caption, (FONT, size))
        .margin(8)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(x_range, y_range)
        .map_err(text)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, 12))
        .axis_desc_style((FONT, 14))
        .light_line_style(BLACK.mix(0.04))
        .draw()
        .map_err(text)?;
    Ok(chart)
}

/// The chart of one panel: f64 axes.
type PanelChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn grid_size(methods: usize, width: u32, height: u32) -> (u32, u32) {
    let cols = methods.clamp(1, 3) as u32;
    let rows = methods.div_ceil(cols as usize).max(1) as u32;
    (width * cols, height * rows)
}

/// The selected contexts, one panel per method: the first two context
/// dimensions (or the context against the episode for one dimension); the
/// representative run is chosen by the final reward read as `readout`.
struct Contexts<'a> {
    info: &'a ExperimentInfo,
    records: &'a [RunRecord],
    readout: Readout,
}

impl Figure for Contexts<'_> {
    fn size(&self) -> (u32, u32) {
        grid_size(methods_in(self.records).len(), 360, 340)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).map_err(text)?;
        let (info, records) = (self.info, self.records);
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
        let point = |t: &super::record::Trial| {
            if two_d {
                (t.context[0], t.context[1])
            } else {
                (t.context[0], t.episode as f64)
            }
        };
        for (panel, method) in panels(root, &methods_in(records)) {
            let representative = representative_run(records, method, self.readout);
            let mut chart = panel_chart(
                &panel,
                (method.name(), 18),
                (x_range.clone(), y_range.clone()),
                ("s0", if two_d { "s1" } else { "episode" }),
            )?;
            let of_method = || records.iter().filter(move |r| r.method == method);
            chart
                .draw_series(
                    of_method()
                        .flat_map(|r| &r.trials)
                        .map(|t| Circle::new(point(t), 2, BLUE.mix(0.45).filled())),
                )
                .map_err(text)?;
            chart
                .draw_series(
                    of_method()
                        .filter(|r| Some(r.run) == representative)
                        .flat_map(|r| &r.trials)
                        .map(|t| Circle::new(point(t), 3, RED.filled())),
                )
                .map_err(text)?;
        }
        Ok(())
    }
}

/// A top view of the target area per method: the context box, the test
/// targets (black crosses), where the dense search's best throws land
/// (black rings) and where the last evaluation's throws landed in every
/// run (dots, joined to their target), policy read as `readout`.
/// Two-dimensional contexts only.
struct Landings<'a> {
    info: &'a ExperimentInfo,
    records: &'a [RunRecord],
    readout: Readout,
    optima: &'a [OptimumLanding],
}

impl Landings<'_> {
    fn points(&self, method: Method) -> impl Iterator<Item = &super::record::LandingPoint> {
        self.records
            .iter()
            .filter(move |r| r.method == method)
            .flat_map(|r| &r.landings)
            .filter(|l| l.readout == self.readout)
    }

    /// The plotted area: the context box and every landing, with a margin.
    fn ranges(&self) -> (Range<f64>, Range<f64>) {
        let b = &self.info.context_bounds;
        let (mut lo, mut hi) = ([b.lower()[0], b.lower()[1]], [b.upper()[0], b.upper()[1]]);
        let points = self
            .records
            .iter()
            .flat_map(|r| &r.landings)
            .filter(|l| l.readout == self.readout)
            .map(|l| &l.point)
            .chain(self.optima.iter().map(|o| &o.point));
        for p in points {
            for i in 0..2 {
                lo[i] = lo[i].min(p[i]);
                hi[i] = hi[i].max(p[i]);
            }
        }
        let pad = |i: usize| 0.05 * (hi[i] - lo[i]);
        (
            lo[0] - pad(0)..hi[0] + pad(0),
            lo[1] - pad(1)..hi[1] + pad(1),
        )
    }
}

impl Figure for Landings<'_> {
    fn size(&self) -> (u32, u32) {
        let (w, h) = grid_size(methods_in(self.records).len(), 380, 400);
        (w, h + 40)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).map_err(text)?;
        let episode = self
            .records
            .iter()
            .flat_map(|r| &r.landings)
            .map(|l| l.episode)
            .max()
            .unwrap_or(0);
        let mut title = format!(
            "Test targets (×) and where the policy's throws land after {episode} episodes \
             (policy: {}), all runs",
            self.readout.name()
        );
        if !self.optima.is_empty() {
            title.push_str("; rings: the dense search's best throws");
        }
        let (top, body) = root.split_vertically(40);
        top.draw(&Text::new(
            title,
            (16, 12),
            (FONT, 17).into_font().color(&BLACK),
        ))
        .map_err(text)?;
        let (x_range, y_range) = self.ranges();
        let b = &self.info.context_bounds;
        for (panel, method) in panels(&body, &methods_in(self.records)) {
            let c = colour(method);
            let misses: Vec<f64> = self
                .points(method)
                .map(|l| (l.point[0] - l.target[0]).hypot(l.point[1] - l.target[1]))
                .collect();
            let mean_miss = misses.iter().sum::<f64>() / misses.len().max(1) as f64;
            let caption = format!("{}: mean miss {mean_miss:.3} m", method.name());
            let mut chart = panel_chart(
                &panel,
                (&caption, 16),
                (x_range.clone(), y_range.clone()),
                ("x (m), s0", "y (m), s1"),
            )?;
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(b.lower()[0], b.lower()[1]), (b.upper()[0], b.upper()[1])],
                    BLACK.mix(0.5).stroke_width(1),
                )))
                .map_err(text)?;
            chart
                .draw_series(self.points(method).map(|l| {
                    PathElement::new(
                        vec![(l.target[0], l.target[1]), (l.point[0], l.point[1])],
                        c.mix(0.35).stroke_width(1),
                    )
                }))
                .map_err(text)?;
            chart
                .draw_series(
                    self.points(method)
                        .map(|l| Circle::new((l.point[0], l.point[1]), 3, c.mix(0.8).filled())),
                )
                .map_err(text)?;
            chart
                .draw_series(
                    self.optima
                        .iter()
                        .map(|o| Circle::new((o.point[0], o.point[1]), 5, BLACK.stroke_width(2))),
                )
                .map_err(text)?;
            let mut targets: Vec<[u64; 2]> = self
                .points(method)
                .map(|l| [l.target[0].to_bits(), l.target[1].to_bits()])
                .collect();
            targets.sort_unstable();
            targets.dedup();
            chart
                .draw_series(targets.iter().map(|t| {
                    Cross::new(
                        (f64::from_bits(t[0]), f64::from_bits(t[1])),
                        5,
                        BLACK.stroke_width(2),
                    )
                }))
                .map_err(text)?;
        }
        Ok(())
    }
}

/// Writes the figures into `dir` and returns their paths, SVG then PNG of
/// each: learning and regret curves for every readout present, then (if
/// the records hold trials) the selected contexts and (if they hold
/// landings of a two-dimensional context) the landing map of every
/// readout.
pub fn write_plots(
    dir: &Path,
    info: &ExperimentInfo,
    records: &[RunRecord],
    optima: &[OptimumLanding],
) -> Result<Vec<PathBuf>, ExperimentError> {
    let episodes = info.protocol.episodes;
    let readouts = readouts_in(records);
    let mut paths = Vec::new();
    for &readout in &readouts {
        // (stem, title, y label, log scale, the curve's value).
        let kinds: [(_, _, _, _, fn(&CurvePoint) -> _); 2] = [
            (
                learning_curves_stem(readout),
                "Offline performance at the test contexts",
                "Mean reward",
                false,
                |p| p.reward,
            ),
            (
                regret_curves_stem(readout),
                "Regret against the per-context optimum",
                "Mean regret",
                true,
                |p| p.regret,
            ),
        ];
        for (stem, title, y_label, log, pick) in kinds {
            let (curves, runs) = curve_points(records, readout, pick);
            let figure = Curves {
                title: format!("{title}, policy: {}", readout.name()),
                y_label,
                episodes,
                curves,
                runs,
                log,
            };
            paths.extend(write_figure(dir, &stem, &figure)?);
        }
    }
    if records.iter().any(|r| !r.trials.is_empty()) {
        let contexts = Contexts {
            info,
            records,
            readout: readouts.first().copied().unwrap_or(Readout::Creps),
        };
        paths.extend(write_figure(dir, CONTEXTS_PLOT, &contexts)?);
    }
    if info.context_bounds.dim() == 2 {
        for &readout in &readouts {
            let map = Landings {
                info,
                records,
                readout,
                optima,
            };
            if records
                .iter()
                .any(|r| r.landings.iter().any(|l| l.readout == readout))
            {
                paths.extend(write_figure(dir, &landing_map_stem(readout), &map)?);
            }
        }
    }
    Ok(paths)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::output::tests::{info, record, scratch_dir};

    const PNG_MAGIC: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

    #[test]
    fn every_figure_is_svg_and_png_with_one_curve_per_method_and_one_panel_per_method() {
        let dir = scratch_dir("plots");
        let recs: Vec<RunRecord> = [Method::Random, Method::Aces1, Method::Aces20]
            .into_iter()
            .flat_map(|m| (0..3).map(move |r| record(m, r)))
            .collect();
        let optima = [OptimumLanding {
            target: vec![1.1875, -0.75],
            point: vec![1.15, -0.3],
        }];
        let paths = write_plots(&dir, &info(), &recs, &optima).unwrap();
        // Learning and regret curves of the two readouts present, the
        // contexts and the landing maps of the two readouts: 7 figures.
        assert_eq!(paths.len(), 14);
        for pair in paths.chunks(2) {
            let svg = std::fs::read_to_string(&pair[0]).unwrap();
            assert!(svg.starts_with("<svg"), "{}", pair[0].display());
            let png = std::fs::read(&pair[1]).unwrap();
            assert_eq!(png[..8], PNG_MAGIC, "{}", pair[1].display());
            assert_eq!(pair[0].with_extension("png"), pair[1]);
        }
        let learning = std::fs::read_to_string(&paths[0]).unwrap();
        for name in ["Random", "ACES_1", "ACES_20"] {
            assert_eq!(
                learning.matches(&format!("\n{name}\n")).count(),
                1,
                "{name}"
            );
        }
        assert!(learning.contains("1 standard error"));
        let regret = std::fs::read_to_string(&paths[2]).unwrap();
        assert!(regret.contains("log scale"));
        let contexts = std::fs::read_to_string(&paths[8]).unwrap();
        // 3 methods × 3 runs × 3 trials blue, plus 3 trials of each representative run red.
        assert_eq!(contexts.matches("<circle").count(), 27 + 9);
        let landings = std::fs::read_to_string(&paths[10]).unwrap();
        // One C-REPS landing per run of each method, one optimum per panel.
        assert_eq!(landings.matches("<circle").count(), 9 + 3);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn log_ticks_read_as_plain_numbers_and_powers() {
        assert_eq!(power_label(&-2.0), "0.01");
        assert_eq!(power_label(&0.0), "1");
        assert_eq!(power_label(&-5.0), "1.0e-5");
        assert_eq!(power_label(&-0.5), "0.32");
        assert_eq!(power_label(&-1.5), "0.032");
        assert_eq!(power_label(&1.0), "10");
    }
}
