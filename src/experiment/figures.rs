//! Figures 5–11 (and the sweep's heat maps), drawn with plotters as PNG and SVG.

use super::{ExperimentError, ExperimentOutcome, out_err, write_atomic};
use crate::scene::Scene;
use crate::state::Sample;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// The font the figures use (DejaVu Sans, `assets/fonts`), so PNGs need no system fonts.
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // The bundled font is known good; if it were not, text would be missing, not wrong.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

type Draw<'a, DB> = &'a DrawingArea<DB, Shift>;
/// A named, coloured time series.
type Line<'a> = (&'a str, Vec<(f64, f64)>, RGBColor);
type Res = Result<(), DrawError>;

/// A plotters drawing error, in words (plotters' error types are generic over the backend
/// and not `'static`, so the message is what can be kept).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct DrawError(pub String);

impl DrawError {
    fn of(e: impl std::fmt::Display) -> Self {
        Self(e.to_string())
    }
}

macro_rules! t {
    ($e:expr) => {
        $e.map_err(DrawError::of)?
    };
}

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

/// Figures 5 and 6: box plots of travel distance and mean motor load per controller.
pub struct BoxFigure {
    /// The figure's title.
    pub title: String,
    /// (controller, travel values, load values)
    pub groups: Vec<(String, Vec<f64>, Vec<f64>)>,
    /// The course's head travel, m (the success line).
    pub course_m: f64,
}

fn pad_range(lo: f64, hi: f64) -> (f64, f64) {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() {
        (lo, hi)
    } else {
        (0.0, 1.0)
    };
    let span = (hi - lo).max(1e-3);
    (lo - 0.08 * span, hi + 0.08 * span)
}

impl BoxFigure {
    fn panel<DB: DrawingBackend>(
        &self,
        area: Draw<'_, DB>,
        title: &str,
        y_label: &str,
        pick: usize,
    ) -> Res {
        let names: Vec<&str> = self.groups.iter().map(|g| g.0.as_str()).collect();
        let vals: Vec<&Vec<f64>> = self
            .groups
            .iter()
            .map(|g| if pick == 0 { &g.1 } else { &g.2 })
            .collect();
        let all: Vec<f64> = vals
            .iter()
            .flat_map(|v| v.iter().copied())
            .filter(|x| x.is_finite())
            .collect();
        let mut lo = all.iter().copied().fold(f64::INFINITY, f64::min);
        let mut hi = all.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if pick == 0 {
            lo = lo.min(0.0);
            hi = hi.max(self.course_m);
        } else {
            lo = lo.min(0.0);
        }
        let (lo, hi) = pad_range(lo, hi);
        let n = names.len() as i32;
        let mut chart = t!(ChartBuilder::on(area)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .build_cartesian_2d((0..n).into_segmented(), lo as f32..hi as f32));
        t!(chart
            .configure_mesh()
            .disable_x_mesh()
            .y_desc(y_label)
            .x_label_formatter(&|v| match v {
                SegmentValue::CenterOf(i) =>
                    names.get(*i as usize).copied().unwrap_or("").to_string(),
                _ => String::new(),
            })
            .label_style(("sans-serif", 15))
            .draw());
        if pick == 0 {
            t!(chart.draw_series(LineSeries::new(
                [
                    (SegmentValue::Exact(0), self.course_m as f32),
                    (SegmentValue::Exact(n), self.course_m as f32)
                ],
                BLACK.mix(0.4).stroke_width(1),
            )));
        }
        for (i, v) in vals.iter().enumerate() {
            let v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
            if v.is_empty() {
                continue;
            }
            let color = controller_color(names[i]);
            let q = plotters::data::Quartiles::new(&v);
            t!(chart.draw_series(std::iter::once(
                Boxplot::new_vertical(SegmentValue::CenterOf(i as i32), &q)
                    .width(40)
                    .style(color.stroke_width(2))
            )));
            t!(chart.draw_series(v.iter().map(|&y| Circle::new(
                (SegmentValue::CenterOf(i as i32), y as f32),
                3,
                color.mix(0.6).filled()
            ))));
        }
        Ok(())
    }
}

impl Figure for BoxFigure {
    fn size(&self) -> (u32, u32) {
        (1200, 520)
    }
    fn draw<DB: DrawingBackend>(&self, root: Draw<'_, DB>) -> Res {
        let root = t!(root.titled(&self.title, ("sans-serif", 26)));
        let (a, b) = root.split_horizontally(600);
        self.panel(&a, "travel distance", "head travel [m]", 0)?;
        self.panel(&b, "motor load (mean over all motors)", "load [N·m]", 1)
    }
}

/// One panel of time series with a legend (Figures 7–10, the servo bench).
fn panel<DB: DrawingBackend>(area: Draw<'_, DB>, t_end: f64, y: &str, lines: &[Line<'_>]) -> Res {
    let vals = lines.iter().flat_map(|l| l.1.iter().map(|p| p.1));
    let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let (lo, hi) = pad_range(lo, hi);
    let mut chart = t!(ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end, lo..hi));
    t!(chart
        .configure_mesh()
        .x_desc("time [s]")
        .y_desc(y)
        .label_style(("sans-serif", 14))
        .draw());
    for (name, pts, color) in lines {
        let c = *color;
        t!(chart
            .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(1)))
            .map(|s| s
                .label(*name)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], c.stroke_width(2)))));
    }
    t!(chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", 14))
        .draw());
    Ok(())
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
        (1100, 760)
    }
    fn draw<DB: DrawingBackend>(&self, root: Draw<'_, DB>) -> Res {
        let root = t!(root.titled(&self.title, ("sans-serif", 24)));
        let (top, bottom) = root.split_vertically(370);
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
                "nominal angle P₀",
                series(&|x| x.nominal_angle),
                RGBColor(120, 120, 120),
            ),
            (
                "adjusted (goal) angle P_d^r",
                series(&|x| x.goal_angle),
                RGBColor(44, 123, 182),
            ),
            (
                "actual angle P",
                series(&|x| x.actual_angle),
                RGBColor(214, 96, 39),
            ),
            (
                "angle error P − P_d^r (×10)",
                series(&|x| 10.0 * (x.actual_angle - x.goal_angle)),
                RGBColor(150, 80, 160),
            ),
        ];
        let torques = [
            (
                "nominal torque T₀",
                series(&|x| x.nominal_torque),
                RGBColor(120, 120, 120),
            ),
            (
                "adjusted (goal) torque T_d^r",
                series(&|x| x.goal_torque),
                RGBColor(26, 150, 65),
            ),
            (
                "input (measured) torque",
                series(&|x| x.input_torque),
                RGBColor(214, 96, 39),
            ),
        ];
        panel(&top, t_end, "angle [rad]", &angles)?;
        panel(&bottom, t_end, "torque [N·m]", &torques)
    }
}

/// Figure 11: mean velocity of every hybrid trial, up and down.
pub struct VelocityFigure {
    /// (mean velocity m/s, reached the end) of each upward trial.
    pub up: Vec<(f64, bool)>,
    /// The same for each downward trial.
    pub down: Vec<(f64, bool)>,
    /// The woven shape's no-slip speed, m/s.
    pub noslip: f64,
}

impl Figure for VelocityFigure {
    fn size(&self) -> (u32, u32) {
        (900, 520)
    }
    fn draw<DB: DrawingBackend>(&self, root: Draw<'_, DB>) -> Res {
        let n = self.up.len().max(self.down.len()).max(1);
        let all = self.up.iter().chain(&self.down).map(|v| v.0);
        let hi = all.fold(self.noslip, f64::max).max(0.06) * 1.15;
        let lo = self
            .up
            .iter()
            .chain(&self.down)
            .map(|v| v.0)
            .fold(0.0, f64::min);
        let mut chart = t!(ChartBuilder::on(root)
            .caption(
                "Figure 11: hybrid control, mean velocity of every trial",
                ("sans-serif", 22)
            )
            .margin(14)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d(0.5..(n as f64 + 0.5), lo..hi));
        t!(chart
            .configure_mesh()
            .x_desc("trial")
            .y_desc("velocity [m/s]")
            .label_style(("sans-serif", 14))
            .draw());
        let refs = [
            ("paper, up: 0.050 m/s", 0.050, RGBColor(44, 123, 182)),
            ("paper, down: 0.051 m/s", 0.051, RGBColor(214, 96, 39)),
            (
                "no-slip speed of the shape",
                self.noslip,
                RGBColor(90, 90, 90),
            ),
        ];
        for (name, v, c) in refs {
            t!(chart
                .draw_series(DashedLineSeries::new(
                    [(0.5, v), (n as f64 + 0.5, v)],
                    6,
                    4,
                    c.mix(0.7).stroke_width(1)
                ))
                .map(|s| s.label(name).legend(move |(x, y)| PathElement::new(
                    [(x, y), (x + 18, y)],
                    c.stroke_width(1)
                ))));
        }
        for (name, pts, c, dx) in [
            ("upward", &self.up, RGBColor(44, 123, 182), -0.1),
            ("downward", &self.down, RGBColor(214, 96, 39), 0.1),
        ] {
            t!(chart
                .draw_series(pts.iter().enumerate().map(|(i, &(v, ok))| {
                    let style = if ok { c.filled() } else { c.stroke_width(2) };
                    Circle::new((i as f64 + 1.0 + dx, v), 6, style)
                }))
                .map(|s| s
                    .label(format!("{name} (hollow: did not reach the end)"))
                    .legend(move |(x, y)| Circle::new((x + 9, y), 5, c.filled()))));
        }
        t!(chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.3))
            .label_font(("sans-serif", 14))
            .draw());
        Ok(())
    }
}

/// A heat map of one value over a 2-D (or 1-D) grid of two scene fields.
pub struct HeatMap {
    /// The figure's title.
    pub title: String,
    /// The swept field along x.
    pub x_name: String,
    /// The swept field along y.
    pub y_name: String,
    /// Its values along x.
    pub xs: Vec<f64>,
    /// Its values along y.
    pub ys: Vec<f64>,
    /// `value[yi][xi]`; NaN: no data.
    pub values: Vec<Vec<f64>>,
    /// The values' unit.
    pub unit: String,
}

fn heat_color(f: f64) -> RGBColor {
    // Dark blue (0) → yellow (1), a perceptually ordered ramp.
    let f = f.clamp(0.0, 1.0);
    let stops = [
        (0.0, (48, 18, 59)),
        (0.35, (40, 120, 180)),
        (0.7, (120, 200, 90)),
        (1.0, (250, 230, 40)),
    ];
    for w in stops.windows(2) {
        let ((a, ca), (b, cb)) = (w[0], w[1]);
        if f <= b {
            let u = (f - a) / (b - a);
            let mix = |x: u8, y: u8| (x as f64 + u * (y as f64 - x as f64)).round() as u8;
            return RGBColor(mix(ca.0, cb.0), mix(ca.1, cb.1), mix(ca.2, cb.2));
        }
    }
    RGBColor(250, 230, 40)
}

impl Figure for HeatMap {
    fn size(&self) -> (u32, u32) {
        (900, 640)
    }
    fn draw<DB: DrawingBackend>(&self, root: Draw<'_, DB>) -> Res {
        let nx = self.xs.len().max(1);
        let ny = self.ys.len().max(1);
        let finite: Vec<f64> = self
            .values
            .iter()
            .flatten()
            .copied()
            .filter(|v| v.is_finite())
            .collect();
        let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let (lo, hi) = if lo.is_finite() {
            (lo, if hi > lo { hi } else { lo + 1e-9 })
        } else {
            (0.0, 1.0)
        };
        let xs = self.xs.clone();
        let ys = self.ys.clone();
        let mut chart = t!(ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 22))
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..nx as f64, 0.0..ny as f64));
        t!(chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(&self.x_name)
            .y_desc(&self.y_name)
            .x_labels(nx.min(12))
            .y_labels(ny.min(12))
            .x_label_formatter(&|v| {
                let i = v.floor() as usize;
                if (v - v.floor() - 0.5).abs() < 0.26 {
                    xs.get(i).map_or(String::new(), |x| format!("{x:.4}"))
                } else {
                    String::new()
                }
            })
            .y_label_formatter(&|v| {
                let i = v.floor() as usize;
                if (v - v.floor() - 0.5).abs() < 0.26 {
                    ys.get(i).map_or(String::new(), |y| format!("{y:.4}"))
                } else {
                    String::new()
                }
            })
            .label_style(("sans-serif", 13))
            .draw());
        for (yi, row) in self.values.iter().enumerate() {
            for (xi, &v) in row.iter().enumerate() {
                let color = if v.is_finite() {
                    heat_color((v - lo) / (hi - lo))
                } else {
                    RGBColor(230, 230, 230)
                };
                let (x0, y0) = (xi as f64, yi as f64);
                t!(chart.draw_series(std::iter::once(Rectangle::new(
                    [(x0, y0), (x0 + 1.0, y0 + 1.0)],
                    color.filled()
                ))));
                if v.is_finite() && nx * ny <= 400 {
                    let text_color = if (v - lo) / (hi - lo) > 0.6 {
                        BLACK
                    } else {
                        WHITE
                    };
                    t!(chart.draw_series(std::iter::once(Text::new(
                        format!("{v:.3}"),
                        (x0 + 0.3, y0 + 0.6),
                        ("sans-serif", 12).into_font().color(&text_color)
                    ))));
                }
            }
        }
        let _ = &self.unit;
        Ok(())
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
        let mut groups: Vec<(String, Vec<f64>, Vec<f64>)> = Vec::new();
        for mode in crate::control::Mode::ALL {
            let rs: Vec<_> = outcome
                .results
                .iter()
                .filter(|r| r.controller == mode.name() && r.direction == dir_name)
                .collect();
            if rs.is_empty() {
                continue;
            }
            groups.push((
                mode.name().to_string(),
                rs.iter().map(|r| r.travel_m).collect(),
                rs.iter().map(|r| r.mean_load_nm).collect(),
            ));
        }
        save(
            dir,
            fig,
            &BoxFigure {
                title: format!(
                    "{title}, {} trials per controller",
                    groups.first().map_or(0, |g| g.1.len())
                ),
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
                format!(" — ended: {} at {:.1} s", r.end_detail, r.sim_seconds)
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
    let hybrid = |d: &str| -> Vec<(f64, bool)> {
        outcome
            .results
            .iter()
            .filter(|r| r.controller == "hybrid" && r.direction == d)
            .map(|r| (r.mean_velocity_mps, r.reached_end))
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
        (1100, 760)
    }
    fn draw<DB: DrawingBackend>(&self, root: Draw<'_, DB>) -> Res {
        let root = t!(root.titled(&self.title, ("sans-serif", 22)));
        let (top, bottom) = root.split_vertically(370);
        let t_end = self.rows.last().map_or(1.0, |r| r.t).max(1.0);
        let series = |f: &dyn Fn(&crate::sim::bench::BenchRow) -> f64| -> Vec<(f64, f64)> {
            self.rows.iter().map(|r| (r.t, f(r))).collect()
        };
        let angles = [
            (
                "goal angle",
                series(&|r| r.goal_rad),
                RGBColor(44, 123, 182),
            ),
            ("angle q", series(&|r| r.q_rad), RGBColor(214, 96, 39)),
            (
                "torque enable (0/1)",
                series(&|r| f64::from(u8::from(r.torque_enable))),
                RGBColor(150, 150, 150),
            ),
        ];
        let torques = [
            (
                "motor torque",
                series(&|r| r.motor_torque_nm),
                RGBColor(26, 150, 65),
            ),
            (
                "gear friction torque",
                series(&|r| r.friction_torque_nm),
                RGBColor(150, 80, 160),
            ),
        ];
        panel(&top, t_end, "angle [rad]", &angles)?;
        panel(&bottom, t_end, "torque [N·m]", &torques)
    }
}
