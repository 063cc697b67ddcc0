//! Figures 5–11 and the servo bench's, drawn with plotters as PNG and SVG (the sweep's heat
//! maps: [`super::heatmap`]).

use super::{ExperimentError, ExperimentOutcome, out_err, write_atomic};
use crate::scene::Scene;
use crate::state::Sample;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

pub(crate) use crate::plot::t;
pub use crate::plot::{DrawError, num, register_font};

pub(crate) type Draw<'a, DB> = &'a DrawingArea<DB, Shift>;
/// A named, coloured time series.
type Line<'a> = (&'a str, Vec<(f64, f64)>, RGBColor, Stroke);

/// How a time series is drawn: thin and solid, or as a nominal reference, dashed, wider and
/// on top of the others (so T₀ shows above a goal torque that bangs between its limits).
#[derive(Clone, Copy, PartialEq, Eq)]
enum Stroke {
    Thin,
    Nominal,
}
pub(crate) type Res = Result<(), DrawError>;

/// A figure that can draw itself on any plotters backend.
pub trait Figure {
    /// Its size in pixels (width, height).
    fn size(&self) -> (u32, u32);
    /// Draws it on `root`.
    fn draw<DB: DrawingBackend>(&self, root: Draw<'_, DB>) -> Res;
}

/// Writes `fig` as `dir/name.png` and `dir/name.svg`, each whole or not at all.
pub fn save<F: Figure>(dir: &Path, name: &str, fig: &F) -> Result<(), ExperimentError> {
    register_font();
    let (w, h) = fig.size();
    let png = dir.join(format!("{name}.png"));
    let tmp = dir.join(format!("{name}.tmp~.png"));
    {
        let root = BitMapBackend::new(&tmp, (w, h)).into_drawing_area();
        let res = root
            .fill(&WHITE)
            .map_err(DrawError::of)
            .and_then(|_| fig.draw(&root))
            .and_then(|_| root.present().map_err(DrawError::of));
        if let Err(e) = res {
            let _ = std::fs::remove_file(&tmp);
            return Err(out_err(&png, e));
        }
    }
    std::fs::rename(&tmp, &png).map_err(|e| out_err(&png, e))?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| out_err(&dir.join(name), e))?;
        fig.draw(&root)
            .map_err(|e| out_err(&dir.join(format!("{name}.svg")), e))?;
        root.present()
            .map_err(|e| out_err(&dir.join(format!("{name}.svg")), e))?;
    }
    write_atomic(&dir.join(format!("{name}.svg")), svg.as_bytes())
}

const CONTROLLER_COLORS: [RGBColor; 4] = [
    RGBColor(120, 120, 120),
    RGBColor(214, 96, 39),
    RGBColor(44, 123, 182),
    RGBColor(26, 150, 65),
];

fn controller_color(name: &str) -> RGBColor {
    match name {
        "position" => CONTROLLER_COLORS[0],
        "admittance" => CONTROLLER_COLORS[1],
        "impedance" => CONTROLLER_COLORS[2],
        _ => CONTROLLER_COLORS[3],
    }
}

/// `n thing` or `n things`.
pub fn count(n: usize, thing: &str) -> String {
    if n == 1 {
        format!("1 {thing}")
    } else {
        format!("{n} {thing}s")
    }
}

/// The width of the legend column beside a panel, px.
const LEGEND_W: u32 = 250;

/// How a legend entry is drawn.
#[derive(Clone, Copy)]
enum Mark {
    Line,
    Dashed,
    Dot,
    Ring,
    Triangle,
}

/// A legend in its own area (beside the plot, so it never covers data).
fn legend<DB: DrawingBackend>(area: Draw<'_, DB>, entries: &[(String, RGBColor, Mark)]) -> Res {
    let font = ("sans-serif", 14).into_font();
    for (k, (name, c, mark)) in entries.iter().enumerate() {
        let (x, y) = (6, 30 + 22 * k as i32);
        let c = *c;
        match mark {
            Mark::Line => {
                t!(area.draw(&PathElement::new([(x, y), (x + 22, y)], c.stroke_width(2))))
            }
            Mark::Dashed => {
                for dx in [0, 9, 18] {
                    t!(area.draw(&PathElement::new(
                        [(x + dx, y), (x + dx + 5, y)],
                        c.stroke_width(2)
                    )));
                }
            }
            Mark::Dot => t!(area.draw(&Circle::new((x + 11, y), 5, c.filled()))),
            Mark::Ring => t!(area.draw(&Circle::new((x + 11, y), 5, c.stroke_width(2)))),
            Mark::Triangle => t!(area.draw(&TriangleMarker::new((x + 11, y), 6, c.filled()))),
        }
        t!(area.draw(&Text::new(
            name.clone(),
            (x + 30, y),
            TextStyle::from(font.clone()).pos(Pos::new(HPos::Left, VPos::Center))
        )));
    }
    Ok(())
}

/// `lo..hi` padded by 8 % each side (0..1 when either is not finite).
pub(crate) fn pad_range(lo: f64, hi: f64) -> (f64, f64) {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() {
        (lo, hi)
    } else {
        (0.0, 1.0)
    };
    let span = (hi - lo).max(1e-3);
    (lo - 0.08 * span, hi + 0.08 * span)
}

fn finite(v: &[f64]) -> impl Iterator<Item = f64> + '_ {
    v.iter().copied().filter(|x| x.is_finite())
}

fn span_of(v: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    v.fold(None, |acc, x| match acc {
        None => Some((x, x)),
        Some((a, b)) => Some((a.min(x), b.max(x))),
    })
}

/// The range an axis shows when some values are failures: the successes (`kept`) and the
/// reference values (`refs`, e.g. 0 and the course's length) in full, plus every failure
/// (`others`) within one such span beyond them; a failure further out is drawn as a marker at
/// the axis' edge with its value, so one fallen trial cannot flatten the rest. With no
/// success at all, the failures inside Tukey's far fences (3 × IQR) take the successes' place.
/// Padded by 8 % each side.
pub fn robust_range(kept: &[f64], others: &[f64], refs: &[f64]) -> (f64, f64) {
    let mut core: Vec<f64> = finite(kept).chain(finite(refs)).collect();
    if finite(kept).next().is_none() {
        let all: Vec<f64> = finite(others).collect();
        if !all.is_empty() {
            let q = plotters::data::Quartiles::new(&all).values();
            let (q1, q3) = (f64::from(q[1]), f64::from(q[3]));
            let iqr = q3 - q1;
            core.extend(
                all.iter()
                    .copied()
                    .filter(|&x| x >= q1 - 3.0 * iqr && x <= q3 + 3.0 * iqr),
            );
        }
    }
    let Some((lo, hi)) = span_of(core.into_iter()) else {
        return pad_range(f64::NAN, f64::NAN);
    };
    let span = (hi - lo).max(1e-3);
    let inside = finite(others).filter(|&x| x >= lo - span && x <= hi + span);
    let (lo, hi) = span_of(inside).map_or((lo, hi), |(a, b)| (lo.min(a), hi.max(b)));
    pad_range(lo, hi)
}

/// Values beyond `lo..hi`: (count below, the lowest), (count above, the highest).
fn beyond(v: &[f64], lo: f64, hi: f64) -> ((usize, f64), (usize, f64)) {
    let below: Vec<f64> = finite(v).filter(|&x| x < lo).collect();
    let above: Vec<f64> = finite(v).filter(|&x| x > hi).collect();
    (
        (
            below.len(),
            below.iter().copied().fold(f64::INFINITY, f64::min),
        ),
        (
            above.len(),
            above.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        ),
    )
}

/// One controller's trials in Figures 5 and 6.
pub struct BoxGroup {
    /// The controller.
    pub name: String,
    /// Head travel of each trial, m.
    pub travel: Vec<f64>,
    /// Mean motor load of each trial, N·m.
    pub load: Vec<f64>,
    /// Whether each trial reached the end.
    pub reached: Vec<bool>,
}

impl BoxGroup {
    fn values(&self, pick: usize) -> &[f64] {
        if pick == 0 { &self.travel } else { &self.load }
    }
    fn split(&self, pick: usize) -> (Vec<f64>, Vec<f64>) {
        let v = self.values(pick);
        let ok = |i: usize| self.reached.get(i).copied().unwrap_or(false);
        (
            (0..v.len()).filter(|&i| ok(i)).map(|i| v[i]).collect(),
            (0..v.len()).filter(|&i| !ok(i)).map(|i| v[i]).collect(),
        )
    }
}

/// Figures 5 and 6: box plots of travel distance (left) and mean motor load (right) per
/// controller, as the paper's two panels; every trial a dot (hollow: did not reach the end).
pub struct BoxFigure {
    /// The figure's title.
    pub title: String,
    /// One group per controller.
    pub groups: Vec<BoxGroup>,
    /// The course's head travel, m (the success line).
    pub course_m: f64,
}

impl BoxFigure {
    /// The shown range of the travel (0) or load (1) panel: [`robust_range`] of the successes,
    /// with 0 (and, for travel, the course) as references.
    pub fn range(&self, pick: usize) -> (f64, f64) {
        let (mut kept, mut others) = (Vec::new(), Vec::new());
        for g in &self.groups {
            let (k, o) = g.split(pick);
            kept.extend(k);
            others.extend(o);
        }
        let refs: &[f64] = if pick == 0 {
            &[0.0, self.course_m]
        } else {
            &[0.0]
        };
        robust_range(&kept, &others, refs)
    }

    fn panel<DB: DrawingBackend>(
        &self,
        area: Draw<'_, DB>,
        title: &str,
        y_label: &str,
        pick: usize,
    ) -> Res {
        let n = self.groups.len().max(1);
        let (lo, hi) = self.range(pick);
        let mut chart = t!(ChartBuilder::on(area)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .margin_top(4)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..n as f64, lo..hi));
        t!(chart
            .configure_mesh()
            .max_light_lines(2)
            .disable_x_mesh()
            .x_labels(0)
            .y_desc(y_label)
            .y_label_formatter(&|v| num(*v, 2))
            .label_style(("sans-serif", 15))
            .draw());
        let label =
            TextStyle::from(("sans-serif", 16).into_font()).pos(Pos::new(HPos::Center, VPos::Top));
        let note = ("sans-serif", 12).into_font();
        if pick == 0 {
            t!(chart.draw_series(DashedLineSeries::new(
                [(0.0, self.course_m), (n as f64, self.course_m)],
                6,
                4,
                BLACK.mix(0.5).stroke_width(1),
            )));
            t!(chart.draw_series(std::iter::once(
                EmptyElement::at((n as f64, self.course_m))
                    + Text::new(
                        "end of the course",
                        (-4, -4),
                        TextStyle::from(note.clone()).pos(Pos::new(HPos::Right, VPos::Bottom))
                    )
            )));
        }
        for (i, g) in self.groups.iter().enumerate() {
            let x = i as f64 + 0.5;
            let color = controller_color(&g.name);
            t!(chart.draw_series(std::iter::once(
                EmptyElement::at((x, lo)) + Text::new(g.name.clone(), (0, 8), label.clone())
            )));
            let v: Vec<f64> = finite(g.values(pick)).collect();
            if v.is_empty() {
                continue;
            }
            // The box: quartiles of every trial; whiskers to the furthest trial within
            // 1.5 × IQR (Tukey), each clipped to the shown range.
            let q = plotters::data::Quartiles::new(&v).values().map(f64::from);
            let (q1, med, q3) = (q[1], q[2], q[3]);
            let iqr = q3 - q1;
            let w_lo = finite(&v)
                .filter(|&y| y >= q1 - 1.5 * iqr)
                .fold(q1, f64::min);
            let w_hi = finite(&v)
                .filter(|&y| y <= q3 + 1.5 * iqr)
                .fold(q3, f64::max);
            let c = |y: f64| y.clamp(lo, hi);
            let stroke = color.stroke_width(2);
            // A box whose middle half lies wholly beyond the axis is only its edge marker.
            if q3 >= lo && q1 <= hi {
                t!(chart.draw_series([
                    PathElement::new([(x, c(w_lo)), (x, c(q1))], stroke),
                    PathElement::new([(x, c(q3)), (x, c(w_hi))], stroke),
                    PathElement::new([(x - 0.08, c(w_lo)), (x + 0.08, c(w_lo))], stroke),
                    PathElement::new([(x - 0.08, c(w_hi)), (x + 0.08, c(w_hi))], stroke),
                ]));
                t!(chart.draw_series(std::iter::once(Rectangle::new(
                    [(x - 0.22, c(q1)), (x + 0.22, c(q3))],
                    stroke
                ))));
                if (lo..=hi).contains(&med) {
                    t!(chart.draw_series(std::iter::once(PathElement::new(
                        [(x - 0.22, med), (x + 0.22, med)],
                        color.stroke_width(3)
                    ))));
                }
            }
            // Every trial, spread sideways so equal values stay visible.
            let spread = v.len().max(1) as f64;
            let on_axis = g
                .values(pick)
                .iter()
                .enumerate()
                .filter(|(_, y)| y.is_finite() && **y >= lo && **y <= hi);
            t!(chart.draw_series(on_axis.map(|(k, &y)| {
                let dx = 0.3 * ((k as f64 + 0.5) / spread - 0.5);
                let ok = g.reached.get(k).copied().unwrap_or(false);
                let style = if ok {
                    color.mix(0.7).filled()
                } else {
                    color.stroke_width(1)
                };
                Circle::new((x + dx, y), 3, style)
            })));
            // Trials beyond the range: a marker at the edge with their count and extreme.
            let ((nb, min), (na, max)) = beyond(g.values(pick), lo, hi);
            let unit = if pick == 0 { "m" } else { "N·m" };
            let centred = TextStyle::from(note.clone()).pos(Pos::new(HPos::Center, VPos::Bottom));
            if nb > 0 {
                t!(chart.draw_series(std::iter::once(
                    EmptyElement::at((x, lo))
                        + Polygon::new(vec![(-7, -14), (7, -14), (0, -3)], color.filled())
                        + Text::new(
                            format!(
                                "{} below, lowest {} {unit}",
                                count(nb, "trial"),
                                num(min, 2)
                            ),
                            (0, -18),
                            centred.clone()
                        )
                )));
            }
            if na > 0 {
                t!(chart.draw_series(std::iter::once(
                    EmptyElement::at((x, hi))
                        + Polygon::new(vec![(-7, 14), (7, 14), (0, 3)], color.filled())
                        + Text::new(
                            format!(
                                "{} above, highest {} {unit}",
                                count(na, "trial"),
                                num(max, 2)
                            ),
                            (0, 30),
                            centred.clone()
                        )
                )));
            }
        }
        Ok(())
    }
}

impl Figure for BoxFigure {
    fn size(&self) -> (u32, u32) {
        (1200, 560)
    }
    fn draw<DB: DrawingBackend>(&self, root: Draw<'_, DB>) -> Res {
        let root = t!(root.titled(&self.title, ("sans-serif", 24)));
        let (_, h) = root.dim_in_pixel();
        let (panels, key) = root.split_vertically(h.saturating_sub(26));
        let (a, b) = panels.split_horizontally(600);
        self.panel(&a, "(a) travel distance", "head travel [m]", 0)?;
        self.panel(&b, "(b) motor load, mean over all motors", "load [N·m]", 1)?;
        t!(key.draw(&Text::new(
            "box: quartiles; whiskers: furthest trial within 1.5 × IQR; dots: trials \
             (hollow: did not reach the end); triangle at an edge: trials beyond the axis",
            (14, 4),
            ("sans-serif", 13).into_font()
        )));
        Ok(())
    }
}

/// One panel of time series with its legend beside it (Figures 7–10, the servo bench).
fn panel<DB: DrawingBackend>(area: Draw<'_, DB>, t_end: f64, y: &str, lines: &[Line<'_>]) -> Res {
    let (w, _) = area.dim_in_pixel();
    let (plot, key) = area.split_horizontally(w.saturating_sub(LEGEND_W));
    let vals = lines.iter().flat_map(|l| l.1.iter().map(|p| p.1));
    let (lo, hi) = span_of(vals.filter(|v| v.is_finite())).unwrap_or((f64::NAN, f64::NAN));
    let (lo, hi) = pad_range(lo, hi);
    let mut chart = t!(ChartBuilder::on(&plot)
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end, lo..hi));
    t!(chart
        .configure_mesh()
        .max_light_lines(2)
        .x_desc("time [s]")
        .y_desc(y)
        .y_label_formatter(&|v| num(*v, 2))
        .label_style(("sans-serif", 14))
        .draw());
    for (_, pts, color, _) in lines.iter().filter(|l| l.3 == Stroke::Thin) {
        t!(chart.draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(1))));
    }
    for (_, pts, color, _) in lines.iter().filter(|l| l.3 == Stroke::Nominal) {
        t!(chart.draw_series(DashedLineSeries::new(
            pts.iter().copied(),
            7,
            4,
            color.stroke_width(2)
        )));
    }
    let entries: Vec<(String, RGBColor, Mark)> = lines
        .iter()
        .map(|(name, _, c, s)| {
            (
                name.to_string(),
                *c,
                if *s == Stroke::Nominal {
                    Mark::Dashed
                } else {
                    Mark::Line
                },
            )
        })
        .collect();
    legend(&key, &entries)
}

/// The legends of Figures 7–10, in the paper's symbols (P_d^r written Pdʳ: the bundled
/// font has a superscript r but no subscript d).
const JOINT_LEGEND: [&str; 7] = [
    "nominal angle P₀ (dashed)",
    "adjusted (goal) angle Pdʳ",
    "actual angle P",
    "angle error P − Pdʳ (unscaled)",
    "nominal torque T₀ (dashed)",
    "adjusted (goal) torque Tdʳ",
    "input (measured) torque",
];

pub use crate::sim::trial::end_words;

/// A strip of its own for torque enable: off (0) and on (1) as its only ticks.
fn enable_strip<DB: DrawingBackend>(area: Draw<'_, DB>, t_end: f64, pts: &[(f64, f64)]) -> Res {
    let (w, _) = area.dim_in_pixel();
    let (plot, key) = area.split_horizontally(w.saturating_sub(LEGEND_W));
    let mut chart = t!(ChartBuilder::on(&plot)
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end, -0.25..1.25));
    t!(chart
        .configure_mesh()
        .max_light_lines(0)
        .x_desc("time [s]")
        .y_labels(2)
        .y_label_formatter(&|v: &f64| {
            if (v - 1.0).abs() < 0.01 {
                "on".into()
            } else if v.abs() < 0.01 {
                "off".into()
            } else {
                String::new()
            }
        })
        .label_style(("sans-serif", 14))
        .draw());
    let grey = RGBColor(90, 90, 90);
    t!(chart.draw_series(LineSeries::new(pts.iter().copied(), grey.stroke_width(2))));
    legend(&key, &[("torque enable".to_string(), grey, Mark::Line)])
}

/// Figures 7–10: the 3rd pitch joint over one trial.
pub struct JointFigure {
    /// The figure's title.
    pub title: String,
    /// The recorded trial's time series.
    pub samples: Vec<Sample>,
    /// Joint index (4 = the 3rd pitch joint).
    pub joint: usize,
}

impl Figure for JointFigure {
    fn size(&self) -> (u32, u32) {
        (1200, 780)
    }
    fn draw<DB: DrawingBackend>(&self, root: Draw<'_, DB>) -> Res {
        let root = t!(root.titled(&self.title, ("sans-serif", 22)));
        let (_, h) = root.dim_in_pixel();
        let (top, bottom) = root.split_vertically(h / 2);
        let j = self.joint;
        let t_end = self.samples.last().map_or(1.0, |s| s.t).max(1.0);
        let series = |f: &dyn Fn(&crate::control::JointTrace) -> f64| -> Vec<(f64, f64)> {
            self.samples
                .iter()
                .filter_map(|s| s.joints.get(j).map(|jt| (s.t, f(jt))))
                .collect()
        };
        let angles = [
            (
                JOINT_LEGEND[0],
                series(&|x| x.nominal_angle),
                RGBColor(40, 40, 40),
                Stroke::Nominal,
            ),
            (
                JOINT_LEGEND[1],
                series(&|x| x.goal_angle),
                RGBColor(44, 123, 182),
                Stroke::Thin,
            ),
            (
                JOINT_LEGEND[2],
                series(&|x| x.actual_angle),
                RGBColor(214, 96, 39),
                Stroke::Thin,
            ),
            (
                JOINT_LEGEND[3],
                series(&|x| x.actual_angle - x.goal_angle),
                RGBColor(150, 80, 160),
                Stroke::Thin,
            ),
        ];
        let torques = [
            (
                JOINT_LEGEND[4],
                series(&|x| x.nominal_torque),
                RGBColor(40, 40, 40),
                Stroke::Nominal,
            ),
            (
                JOINT_LEGEND[5],
                series(&|x| x.goal_torque),
                RGBColor(26, 150, 65),
                Stroke::Thin,
            ),
            (
                JOINT_LEGEND[6],
                series(&|x| x.input_torque),
                RGBColor(214, 96, 39),
                Stroke::Thin,
            ),
        ];
        panel(&top, t_end, "(a) angle [rad]", &angles)?;
        panel(&bottom, t_end, "(b) torque [N·m]", &torques)
    }
}

/// Figure 11: mean velocity of every hybrid trial, up and down.
pub struct VelocityFigure {
    /// (seed, mean velocity m/s, reached the end) of each upward trial.
    pub up: Vec<(u64, f64, bool)>,
    /// The same for each downward trial.
    pub down: Vec<(u64, f64, bool)>,
    /// The woven shape's no-slip speed, m/s.
    pub noslip: f64,
}

/// The paper's mean velocities of the hybrid controller (§4.3), m/s: up, down.
const PAPER_VELOCITY: [f64; 2] = [0.050, 0.051];

impl VelocityFigure {
    /// The shown velocity range: [`robust_range`] of the trials that reached the end, with
    /// the paper's values and the no-slip speed as references (not 0: the successes' spread
    /// is what this figure compares).
    pub fn range(&self) -> (f64, f64) {
        let all = self.up.iter().chain(&self.down);
        let kept: Vec<f64> = all.clone().filter(|v| v.2).map(|v| v.1).collect();
        let others: Vec<f64> = all.filter(|v| !v.2).map(|v| v.1).collect();
        let refs = [PAPER_VELOCITY[0], PAPER_VELOCITY[1], self.noslip];
        robust_range(&kept, &others, &refs)
    }
}

impl Figure for VelocityFigure {
    fn size(&self) -> (u32, u32) {
        (1100, 540)
    }
    fn draw<DB: DrawingBackend>(&self, root: Draw<'_, DB>) -> Res {
        let root = t!(root.titled(
            "Figure 11: hybrid control, mean velocity of every trial",
            ("sans-serif", 22)
        ));
        let (w, _) = root.dim_in_pixel();
        let (plot, key) = root.split_horizontally(w.saturating_sub(LEGEND_W + 40));
        let n = self.up.len().max(self.down.len()).max(1);
        let (lo, hi) = self.range();
        // Trial k (from 1) of each direction ran seed seeds[k − 1] (the same in both).
        let seeds: Vec<u64> = if self.up.len() >= self.down.len() {
            self.up.iter().map(|v| v.0).collect()
        } else {
            self.down.iter().map(|v| v.0).collect()
        };
        let mut chart = t!(ChartBuilder::on(&plot)
            .margin(14)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.5..(n as f64 + 0.5), lo..hi));
        // Integer ticks: the axis counts trials.
        t!(chart
            .configure_mesh()
            .max_light_lines(2)
            .x_desc("trial, by its seed")
            .y_desc("mean velocity [m/s]")
            .x_labels((n + 1).min(25))
            .x_label_formatter(&|v| {
                let k = v.round() as i64;
                if (v - v.round()).abs() < 1e-6 && k >= 1 {
                    seeds
                        .get(k as usize - 1)
                        .map_or(String::new(), |s| format!("seed {s}"))
                } else {
                    String::new()
                }
            })
            .y_label_formatter(&|v| num(*v, 3))
            .label_style(("sans-serif", 14))
            .draw());
        let blue = RGBColor(44, 123, 182);
        let orange = RGBColor(214, 96, 39);
        let grey = RGBColor(90, 90, 90);
        let refs = [
            (
                format!("paper, up: {:.3} m/s", PAPER_VELOCITY[0]),
                PAPER_VELOCITY[0],
                blue,
            ),
            (
                format!("paper, down: {:.3} m/s", PAPER_VELOCITY[1]),
                PAPER_VELOCITY[1],
                orange,
            ),
            (
                format!("no-slip speed: {:.3} m/s", self.noslip),
                self.noslip,
                grey,
            ),
        ];
        for (_, v, c) in &refs {
            t!(chart.draw_series(DashedLineSeries::new(
                [(0.5, *v), (n as f64 + 0.5, *v)],
                6,
                4,
                c.mix(0.7).stroke_width(1)
            )));
        }
        let note = ("sans-serif", 12).into_font();
        let mut beyond_axis = false;
        for (pts, c, dx) in [(&self.up, blue, -0.12), (&self.down, orange, 0.12)] {
            for (i, &(_, v, ok)) in pts.iter().enumerate() {
                let x = i as f64 + 1.0 + dx;
                if !v.is_finite() {
                    continue;
                }
                if v < lo || v > hi {
                    beyond_axis = true;
                    // Beyond the axis: a marker at the edge, with the value.
                    let (y, s, tdy) = if v < lo { (lo, -1, -24) } else { (hi, 1, 24) };
                    t!(chart.draw_series(std::iter::once(
                        EmptyElement::at((x, y))
                            + Polygon::new(vec![(-6, 14 * s), (6, 14 * s), (0, 3 * s)], c.filled())
                            + Text::new(
                                num(v, 3),
                                (0, tdy),
                                TextStyle::from(note.clone())
                                    .pos(Pos::new(HPos::Center, VPos::Center))
                            )
                    )));
                    continue;
                }
                let style = if ok { c.filled() } else { c.stroke_width(2) };
                t!(chart.draw_series(std::iter::once(Circle::new((x, v), 6, style))));
            }
        }
        let mut entries: Vec<(String, RGBColor, Mark)> = refs
            .iter()
            .map(|(name, _, c)| (name.clone(), *c, Mark::Dashed))
            .collect();
        // Only what is drawn.
        let any = |pts: &[(u64, f64, bool)], ok: bool| pts.iter().any(|p| p.2 == ok);
        for (pts, dir, c) in [(&self.up, "upward", blue), (&self.down, "downward", orange)] {
            if any(pts, true) {
                entries.push((format!("{dir}, reached the end"), c, Mark::Dot));
            }
            if any(pts, false) {
                entries.push((format!("{dir}, did not"), c, Mark::Ring));
            }
        }
        if beyond_axis {
            entries.push((
                "beyond the axis (value shown)".to_string(),
                grey,
                Mark::Triangle,
            ));
        }
        legend(&key, &entries)
    }
}

/// Figures 5–11 of an experiment.
pub fn experiment_figures(
    dir: &Path,
    outcome: &ExperimentOutcome,
    scene: &Scene,
) -> Result<(), ExperimentError> {
    let course = outcome.results.first().map_or(1.0, |r| r.course_travel_m);
    for (dir_name, fig, title) in [
        ("up", "fig5_up", "Figure 5: upward"),
        ("down", "fig6_down", "Figure 6: downward"),
    ] {
        let mut groups = Vec::new();
        for mode in crate::control::Mode::ALL {
            let rs: Vec<_> = outcome
                .results
                .iter()
                .filter(|r| r.controller == mode.name() && r.direction == dir_name)
                .collect();
            if rs.is_empty() {
                continue;
            }
            groups.push(BoxGroup {
                name: mode.name().to_string(),
                travel: rs.iter().map(|r| r.travel_m).collect(),
                load: rs.iter().map(|r| r.mean_load_nm).collect(),
                reached: rs.iter().map(|r| r.reached_end).collect(),
            });
        }
        let per = groups.first().map_or(0, |g| g.travel.len());
        save(
            dir,
            fig,
            &BoxFigure {
                title: format!("{title}, {} per controller", count(per, "trial")),
                groups,
                course_m: course,
            },
        )?;
    }
    let joint = 4.min(scene.robot.joints().saturating_sub(1));
    for (i, mode) in crate::control::Mode::ALL.iter().enumerate() {
        if let Some(samples) = outcome.traces.get(mode.name()) {
            let r = outcome
                .results
                .iter()
                .find(|r| r.controller == mode.name() && r.direction == "up");
            let end = r.map_or(String::new(), |r| {
                format!(
                    " — {} at {:.1} s",
                    end_words(&r.end_reason, &r.end_detail),
                    r.sim_seconds
                )
            });
            save(
                dir,
                &format!("fig{}_{}", 7 + i, mode.name()),
                &JointFigure {
                    title: format!(
                        "Figure {}: {} control, 3rd pitch joint, first upward trial{end}",
                        7 + i,
                        mode.name()
                    ),
                    samples: samples.clone(),
                    joint,
                },
            )?;
        }
    }
    let hybrid = |d: &str| -> Vec<(u64, f64, bool)> {
        outcome
            .results
            .iter()
            .filter(|r| r.controller == "hybrid" && r.direction == d)
            .map(|r| (r.seed, r.mean_velocity_mps, r.reached_end))
            .collect()
    };
    let noslip = outcome
        .results
        .iter()
        .find(|r| r.controller == "hybrid")
        .map_or(0.06, |r| r.noslip_velocity_mps);
    if !hybrid("up").is_empty() || !hybrid("down").is_empty() {
        save(
            dir,
            "fig11_velocity",
            &VelocityFigure {
                up: hybrid("up"),
                down: hybrid("down"),
                noslip,
            },
        )?;
    }
    Ok(())
}

/// `pipesnake servo-bench`: the pendulum's goal and angle, and the motor and friction
/// torques, over the trajectory.
pub struct ServoBenchFigure {
    /// The figure's title.
    pub title: String,
    /// The bench's rows at the physics rate.
    pub rows: Vec<crate::sim::bench::BenchRow>,
}

impl Figure for ServoBenchFigure {
    fn size(&self) -> (u32, u32) {
        (1100, 860)
    }
    fn draw<DB: DrawingBackend>(&self, root: Draw<'_, DB>) -> Res {
        let root = t!(root.titled(&self.title, ("sans-serif", 22)));
        let (top, rest) = root.split_vertically(330);
        let (enable, bottom) = rest.split_vertically(110);
        let t_end = self.rows.last().map_or(1.0, |r| r.t).max(1.0);
        let series = |f: &dyn Fn(&crate::sim::bench::BenchRow) -> f64| -> Vec<(f64, f64)> {
            self.rows.iter().map(|r| (r.t, f(r))).collect()
        };
        let angles = [
            (
                "goal angle",
                series(&|r| r.goal_rad),
                RGBColor(44, 123, 182),
                Stroke::Thin,
            ),
            (
                "angle q",
                series(&|r| r.q_rad),
                RGBColor(214, 96, 39),
                Stroke::Thin,
            ),
        ];

        let torques = [
            (
                "motor torque",
                series(&|r| r.motor_torque_nm),
                RGBColor(26, 150, 65),
                Stroke::Thin,
            ),
            (
                "gear friction torque",
                series(&|r| r.friction_torque_nm),
                RGBColor(150, 80, 160),
                Stroke::Thin,
            ),
        ];
        panel(&top, t_end, "angle [rad]", &angles)?;
        enable_strip(
            &enable,
            t_end,
            &series(&|r| f64::from(u8::from(r.torque_enable))),
        )?;
        panel(&bottom, t_end, "torque [N·m]", &torques)
    }
}

/// `servo-bench --replay`: a log's measured angle beside the simulated one, the goal, and
/// torque enable on an axis of its own.
pub struct ReplayFigure {
    /// The figure's title.
    pub title: String,
    /// The replayed entries.
    pub rows: Vec<crate::sim::replay::ReplayRow>,
}

impl Figure for ReplayFigure {
    fn size(&self) -> (u32, u32) {
        (1100, 560)
    }
    fn draw<DB: DrawingBackend>(&self, root: Draw<'_, DB>) -> Res {
        let root = t!(root.titled(&self.title, ("sans-serif", 20)));
        let (top, enable) = root.split_vertically(400);
        let t_end = self.rows.last().map_or(1.0, |r| r.t).max(1.0);
        let series = |f: &dyn Fn(&crate::sim::replay::ReplayRow) -> f64| -> Vec<(f64, f64)> {
            self.rows.iter().map(|r| (r.t, f(r))).collect()
        };
        let angles = [
            (
                "goal angle",
                series(&|r| r.goal_rad),
                RGBColor(40, 40, 40),
                Stroke::Nominal,
            ),
            (
                "measured angle (real servo)",
                series(&|r| r.measured_rad),
                RGBColor(214, 96, 39),
                Stroke::Thin,
            ),
            (
                "simulated angle",
                series(&|r| r.simulated_rad),
                RGBColor(44, 123, 182),
                Stroke::Thin,
            ),
        ];
        panel(&top, t_end, "angle [rad]", &angles)?;
        enable_strip(
            &enable,
            t_end,
            &series(&|r| f64::from(u8::from(r.torque_enable))),
        )
    }
}

/// The text elements of an SVG that plotters wrote: (x, y, text), XML entities decoded.
#[cfg(test)]
pub(crate) fn svg_texts(svg: &str) -> Vec<(f64, f64, String)> {
    let attr = |tag: &str, name: &str| -> f64 {
        tag.split_once(&format!(" {name}=\""))
            .and_then(|(_, r)| r.split_once('"'))
            .and_then(|(v, _)| v.parse().ok())
            .unwrap_or(f64::NAN)
    };
    let mut out = Vec::new();
    for part in svg.split("<text").skip(1) {
        let Some((tag, rest)) = part.split_once('>') else {
            continue;
        };
        let Some((body, _)) = rest.split_once("</text>") else {
            continue;
        };
        let text = body
            .trim()
            .replace("&lt;", "<")
            .replace("&gt;", ">")
            .replace("&quot;", "\"")
            .replace("&apos;", "'")
            .replace("&amp;", "&");
        out.push((attr(tag, "x"), attr(tag, "y"), text));
    }
    out
}

/// `fig` drawn as SVG, in memory.
#[cfg(test)]
pub(crate) fn svg_of<F: Figure>(fig: &F) -> String {
    register_font();
    let (w, h) = fig.size();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE).expect("fill");
        fig.draw(&root).expect("draw");
        root.present().expect("present");
    }
    svg
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fallen_trial_does_not_flatten_the_others() {
        // Worked by hand: successes at 0.95–1.00 m, the references 0 and the course (1.0 m):
        // the core is 0..1; a failure at 0.3 m is inside, one at −1.7 m (fell out) is more
        // than one span (1 m) below it and goes to the edge. Padded 8 %: −0.08..1.08.
        let (lo, hi) = robust_range(&[0.95, 0.97, 1.0], &[0.3, -1.7], &[0.0, 1.0]);
        assert!(
            (lo + 0.08).abs() < 1e-12 && (hi - 1.08).abs() < 1e-12,
            "{lo}..{hi}"
        );
        // A failure within one span stays on the axis.
        let (lo, _) = robust_range(&[0.95, 1.0], &[-0.6], &[0.0, 1.0]);
        assert!((lo - (-0.6 - 0.08 * 1.6)).abs() < 1e-12, "{lo}");
        // No success at all: Tukey's far fences decide (quartiles 0.1, 0.3; IQR 0.2: the
        // fences are −0.5 and 0.9, so 5.0 is out).
        let (lo, hi) = robust_range(&[], &[0.1, 0.1, 0.2, 0.3, 0.3, 5.0], &[]);
        assert!(lo < 0.1 && hi < 0.5, "{lo}..{hi}");
    }

    fn group(name: &str, travel: &[f64], reached: &[bool]) -> BoxGroup {
        BoxGroup {
            name: name.into(),
            travel: travel.to_vec(),
            load: travel.iter().map(|t| 0.5 + 0.1 * t).collect(),
            reached: reached.to_vec(),
        }
    }

    #[test]
    fn figure_5_with_a_fallen_trial_keeps_the_successes_readable() {
        let fig = BoxFigure {
            title: "Figure 5: upward, 5 trials per controller".into(),
            groups: vec![
                group("position", &[0.1, 0.2, 0.25, 0.3, 0.12], &[false; 5]),
                group(
                    "hybrid",
                    &[0.99, 0.99, 0.98, -1.70, 0.99],
                    &[true, true, true, false, true],
                ),
            ],
            course_m: 0.99,
        };
        let (lo, hi) = fig.range(0);
        // The successes (0.98–0.99 m) and the span from 0 to the course fill most of the
        // axis: more than 80 % of it lies between 0 and the course.
        assert!(0.99 / (hi - lo) > 0.8, "{lo}..{hi}");
        assert!(lo > -0.2, "the fallen trial set the range: {lo}");
        let texts = svg_texts(&svg_of(&fig));
        assert!(
            texts.iter().any(|t| t.2 == "1 trial below, lowest −1.70 m"),
            "no edge marker for the fallen trial: {:?}",
            texts.iter().map(|t| &t.2).collect::<Vec<_>>()
        );
        // The controllers name the boxes, left to right.
        let x_of = |s: &str| texts.iter().find(|t| t.2 == s).map(|t| t.0);
        assert!(x_of("position").unwrap() < x_of("hybrid").unwrap());
    }

    #[test]
    fn figure_11_shows_the_successes_spread_and_counts_trials_in_integers() {
        let up: Vec<(u64, f64, bool)> = (0..10)
            .map(|i| {
                if i == 3 {
                    (5 + i, -0.13, false)
                } else {
                    (5 + i, 0.055 + 0.0005 * i as f64, true)
                }
            })
            .collect();
        let down: Vec<(u64, f64, bool)> = (0..10)
            .map(|i| (5 + i, 0.056 + 0.0004 * i as f64, true))
            .collect();
        let fig = VelocityFigure {
            up,
            down,
            noslip: 0.061,
        };
        let (lo, hi) = fig.range();
        // The successes span 0.055–0.0595 m/s; with the references (0.050, 0.051, 0.061)
        // the axis is 0.050–0.061 padded: the successes fill over a third of it, where a
        // range down to −0.13 would have left them 2 %.
        assert!((0.0595 - 0.055) / (hi - lo) > 0.3, "{lo}..{hi}");
        assert!(lo > 0.04, "the failed trial set the range: {lo}");
        let texts = svg_texts(&svg_of(&fig));
        let words: Vec<&str> = texts.iter().map(|t| t.2.as_str()).collect();
        assert!(words.contains(&"−0.130"), "no marker value: {words:?}");
        // Trials are labelled by their seeds (5..14), and the legend lists what is drawn:
        // no downward trial failed.
        for s in 5..=14 {
            assert!(
                words.contains(&format!("seed {s}").as_str()),
                "no tick seed {s}: {words:?}"
            );
        }
        assert!(words.contains(&"upward, did not"), "{words:?}");
        assert!(!words.contains(&"downward, did not"), "{words:?}");
        assert!(words.contains(&"beyond the axis (value shown)"));
        assert!(
            !words
                .iter()
                .any(|w| *w == "1.0" || *w == "0.5" || *w == "1.5"),
            "{words:?}"
        );
    }

    /// Every legend and word a figure writes is in the bundled font (a missing glyph would
    /// be drawn as nothing).
    #[test]
    fn the_papers_symbols_are_in_the_bundled_font() {
        use ab_glyph::Font;
        let font =
            ab_glyph::FontRef::try_from_slice(include_bytes!("../../assets/fonts/DejaVuSans.ttf"))
                .unwrap();
        for text in JOINT_LEGEND {
            for ch in text.chars() {
                assert_ne!(font.glyph_id(ch).0, 0, "{ch:?} of {text:?}");
            }
        }
        assert!(
            !JOINT_LEGEND
                .iter()
                .any(|l| l.contains('_') || l.contains('^'))
        );
        // The check can fail: a CJK character is not in DejaVu Sans.
        assert_eq!(font.glyph_id('蛇').0, 0);
    }

    #[test]
    fn titles_say_how_a_trial_ended_in_words() {
        assert_eq!(end_words("reached_end", "reached_end"), "reached the end");
        assert_eq!(
            end_words("overload", "overload (joint 3)"),
            "servo overload (joint 3)"
        );
        assert_eq!(end_words("fell_out", "fell_out"), "fell out of the rack");
    }

    #[test]
    fn plurals_are_right() {
        assert_eq!(count(1, "trial"), "1 trial");
        assert_eq!(count(0, "trial"), "0 trials");
        assert_eq!(count(20, "trial"), "20 trials");
    }

    #[test]
    fn minus_signs_are_true_minus_signs() {
        assert_eq!(num(-1.7, 2), "−1.70");
        assert_eq!(num(-0.0001, 2), "0.00");
        assert_eq!(num(0.26, 1), "0.3");
    }
}
