//! The viewer's live plot of the 3rd pitch joint: goal and actual angle (left axis) and the
//! input torque (right axis, the limit ±τ_max marked) over a moving time window, with axes,
//! units and a legend, drawn with plotters into an RGBA image each frame (the viewer shows it
//! as a UI image). Plain Rust in every build, so that it is tested without a GPU.

use crate::plot::{DrawError, num, register_font, t};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::cell::RefCell;
use std::collections::VecDeque;

/// One frame's values of the plotted joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlotSample {
    /// The source's time, s.
    pub t: f64,
    /// Goal angle, rad (NaN: none, e.g. a mirror).
    pub goal: f64,
    /// Present angle, rad.
    pub actual: f64,
    /// Input (measured) torque, N·m.
    pub torque: f64,
}

/// What the plot's axes said when it was last drawn: the tick labels plotters drew.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlotLabels {
    /// The window's length, s.
    pub window_s: f64,
    /// Time ticks.
    pub time: Vec<String>,
    /// Angle ticks (left axis).
    pub angle: Vec<String>,
    /// Torque ticks (right axis).
    pub torque: Vec<String>,
}

impl std::fmt::Display for PlotLabels {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "live plot (last {:.0} s): time [s] {}; angle [rad] {}; torque [N·m] {}",
            self.window_s,
            self.time.join(" "),
            self.angle.join(" "),
            self.torque.join(" ")
        )
    }
}

/// The live plot's samples over its window.
#[derive(Debug, Clone)]
pub struct LivePlot {
    samples: VecDeque<PlotSample>,
    /// The window's length, s.
    pub window_s: f64,
    /// The torque limit marked on the right axis, N·m.
    pub tau_max: f64,
}

const BLUE: RGBColor = RGBColor(44, 123, 182);
const ORANGE: RGBColor = RGBColor(214, 96, 39);
const GREEN: RGBColor = RGBColor(26, 150, 65);
const LIMIT: RGBColor = RGBColor(200, 30, 30);

impl LivePlot {
    /// An empty plot over `window_s` seconds with the limit ±`tau_max`.
    pub fn new(window_s: f64, tau_max: f64) -> Self {
        Self {
            samples: VecDeque::new(),
            window_s,
            tau_max,
        }
    }

    /// The samples in the window, oldest first.
    pub fn samples(&self) -> impl Iterator<Item = &PlotSample> {
        self.samples.iter()
    }

    /// Adds a frame's sample. The same time again (paused) adds nothing; time going back
    /// (a new trial) starts the plot afresh; samples older than the window are dropped.
    pub fn push(&mut self, s: PlotSample) {
        if !s.t.is_finite() {
            return;
        }
        match self.samples.back() {
            Some(last) if s.t == last.t => return,
            Some(last) if s.t < last.t => self.samples.clear(),
            _ => {}
        }
        self.samples.push_back(s);
        while self
            .samples
            .front()
            .is_some_and(|f| f.t < s.t - self.window_s)
        {
            self.samples.pop_front();
        }
    }

    /// The time axis: the last `window_s` seconds (from 0 until a whole window has passed).
    pub fn time_range(&self) -> (f64, f64) {
        let t1 = self.samples.back().map_or(0.0, |s| s.t);
        let t1 = t1.max(self.window_s);
        (t1 - self.window_s, t1)
    }

    /// The angle axis: the window's goal and actual angles, padded, at least 0.4 rad.
    pub fn angle_range(&self) -> (f64, f64) {
        let vals = self
            .samples
            .iter()
            .flat_map(|s| [s.goal, s.actual])
            .filter(|v| v.is_finite());
        let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
        let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 0.0) };
        let mid = 0.5 * (lo + hi);
        let half = (0.5 * (hi - lo) * 1.1).max(0.2);
        (mid - half, mid + half)
    }

    /// Draws the plot as `w` × `h` RGBA pixels (row-major, top first) on a white panel of
    /// opacity `alpha`; returns them and the tick labels drawn.
    pub fn draw_rgba(&self, w: u32, h: u32, alpha: u8) -> Result<(Vec<u8>, PlotLabels), DrawError> {
        register_font();
        let mut rgb = vec![255u8; (w * h * 3) as usize];
        let labels = self.draw_on(&mut rgb, w, h)?;
        let rgba = rgb
            .chunks_exact(3)
            .flat_map(|p| [p[0], p[1], p[2], alpha])
            .collect();
        Ok((rgba, labels))
    }

    fn draw_on(&self, rgb: &mut [u8], w: u32, h: u32) -> Result<PlotLabels, DrawError> {
        let (t0, t1) = self.time_range();
        let (lo, hi) = self.angle_range();
        let tm = self.tau_max.abs().max(1e-6);
        let time = RefCell::new(Vec::new());
        let angle = RefCell::new(Vec::new());
        let torque = RefCell::new(Vec::new());
        let keep = |cell: &RefCell<Vec<String>>, s: String| {
            let mut v = cell.borrow_mut();
            if !v.contains(&s) {
                v.push(s.clone());
            }
            s
        };
        {
            let root = BitMapBackend::with_buffer(rgb, (w, h)).into_drawing_area();
            t!(root.fill(&WHITE));
            let (head, body) = root.split_vertically(38);
            let small = ("sans-serif", 12).into_font();
            t!(head.draw(&Text::new(
                format!("3rd pitch joint, last {:.0} s", self.window_s),
                (6, 3),
                ("sans-serif", 13).into_font()
            )));
            let mut x = 6;
            for (name, c, dashed) in [
                ("goal angle", BLUE, false),
                ("angle", ORANGE, false),
                ("torque", GREEN, false),
                ("±τ_max", LIMIT, true),
            ] {
                let y = 28;
                if dashed {
                    for dx in [0, 8] {
                        t!(head.draw(&PathElement::new(
                            [(x + dx, y), (x + dx + 5, y)],
                            c.stroke_width(2)
                        )));
                    }
                } else {
                    t!(head.draw(&PathElement::new([(x, y), (x + 14, y)], c.stroke_width(2))));
                }
                t!(head.draw(&Text::new(
                    name,
                    (x + 18, y),
                    TextStyle::from(small.clone()).pos(Pos::new(HPos::Left, VPos::Center))
                )));
                x += 26 + 7 * name.chars().count() as i32;
            }
            let mut chart = t!(ChartBuilder::on(&body)
                .margin(4)
                .margin_right(2)
                .x_label_area_size(30)
                .y_label_area_size(46)
                .right_y_label_area_size(46)
                .build_cartesian_2d(t0..t1, lo..hi)
                .map(|c| c.set_secondary_coord(t0..t1, -1.2 * tm..1.2 * tm)));
            t!(chart
                .configure_mesh()
                .max_light_lines(1)
                .x_labels(6)
                .y_labels(5)
                .x_desc("time [s]")
                .y_desc("angle [rad]")
                .x_label_formatter(&|v| keep(&time, num(*v, 0)))
                .y_label_formatter(&|v| keep(&angle, num(*v, 1)))
                .label_style(("sans-serif", 11))
                .axis_desc_style(("sans-serif", 11))
                .draw());
            t!(chart
                .configure_secondary_axes()
                .y_labels(5)
                .y_desc("torque [N·m]")
                .y_label_formatter(&|v| keep(&torque, num(*v, 1)))
                .label_style(("sans-serif", 11))
                .axis_desc_style(("sans-serif", 11))
                .draw());
            for lim in [tm, -tm] {
                t!(chart.draw_secondary_series(DashedLineSeries::new(
                    [(t0, lim), (t1, lim)],
                    5,
                    3,
                    LIMIT.stroke_width(2)
                )));
            }
            // Torque first: the angles are drawn over it.
            let tau = self
                .samples
                .iter()
                .filter(|s| s.torque.is_finite())
                .map(|s| (s.t, s.torque.clamp(-1.2 * tm, 1.2 * tm)));
            t!(chart.draw_secondary_series(LineSeries::new(tau, GREEN.stroke_width(2))));
            let goal = self
                .samples
                .iter()
                .filter(|s| s.goal.is_finite())
                .map(|s| (s.t, s.goal));
            t!(chart.draw_series(LineSeries::new(goal, BLUE.stroke_width(2))));
            let actual = self
                .samples
                .iter()
                .filter(|s| s.actual.is_finite())
                .map(|s| (s.t, s.actual));
            t!(chart.draw_series(LineSeries::new(actual, ORANGE.stroke_width(2))));
            t!(root.present());
        }
        Ok(PlotLabels {
            window_s: self.window_s,
            time: time.into_inner(),
            angle: angle.into_inner(),
            torque: torque.into_inner(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine(plot: &mut LivePlot, from: f64, to: f64) {
        let mut t = from;
        while t <= to + 1e-9 {
            plot.push(PlotSample {
                t,
                goal: 0.8 * (t * 0.6).sin(),
                actual: 0.75 * (t * 0.6 - 0.1).sin(),
                torque: 3.0 * (t * 1.3).sin(),
            });
            t += 1.0 / 60.0;
        }
    }

    #[test]
    fn the_window_moves_and_drops_what_left_it() {
        let mut p = LivePlot::new(10.0, 4.8);
        assert_eq!(p.time_range(), (0.0, 10.0));
        sine(&mut p, 0.0, 30.0);
        let (t0, t1) = p.time_range();
        assert!((t1 - 30.0).abs() < 0.02 && (t1 - t0 - 10.0).abs() < 1e-12);
        assert!(p.samples().all(|s| s.t >= t0 - 1e-9));
        // ~60 frames a second for 10 s.
        let n = p.samples().count();
        assert!((590..=602).contains(&n), "{n}");
        // Paused: the same time adds nothing. A new trial (time back to 0) starts afresh.
        let last = *p.samples().last().unwrap();
        p.push(last);
        assert_eq!(p.samples().count(), n);
        sine(&mut p, 0.0, 1.0);
        assert!(p.samples().all(|s| s.t <= 1.0 + 1e-9));
    }

    #[test]
    fn it_draws_lines_with_axes_units_and_a_legend() {
        let mut p = LivePlot::new(10.0, 4.8);
        sine(&mut p, 0.0, 25.0);
        let (w, h) = (480, 240);
        let (px, labels) = p.draw_rgba(w, h, 220).unwrap();
        assert_eq!(px.len(), (w * h * 4) as usize);
        // The time ticks are in the window, 15–25 s; they are whole seconds.
        let ticks: Vec<f64> = labels.time.iter().map(|s| s.parse().unwrap()).collect();
        assert!(ticks.len() >= 3, "{labels}");
        assert!(
            ticks.iter().all(|&t| (15.0..=25.0).contains(&t)),
            "{labels}"
        );
        // The torque axis spans ±1.2 τ_max: its ticks reach beyond ±4.
        let tau: Vec<f64> = labels
            .torque
            .iter()
            .map(|s| s.replace('−', "-").parse().unwrap())
            .collect();
        assert!(
            tau.iter().any(|&v| v <= -4.0) && tau.iter().any(|&v| v >= 4.0),
            "{labels}"
        );
        assert!(!labels.angle.is_empty());
        let text = labels.to_string();
        assert!(
            text.contains("last 10 s")
                && text.contains("angle [rad]")
                && text.contains("torque [N·m]")
        );
        // Lines in the three colours (many pixels each, not a few dots).
        let count = |c: RGBColor| {
            px.chunks_exact(4)
                .filter(|p| {
                    (p[0] as i32 - c.0 as i32).abs() < 30
                        && (p[1] as i32 - c.1 as i32).abs() < 30
                        && (p[2] as i32 - c.2 as i32).abs() < 30
                })
                .count()
        };
        for (name, c) in [
            ("blue", BLUE),
            ("orange", ORANGE),
            ("green", GREEN),
            ("red", LIMIT),
        ] {
            assert!(count(c) > 300, "{name}: {} px", count(c));
        }
        assert!(px.chunks_exact(4).all(|p| p[3] == 220));
    }

    #[test]
    fn a_mirror_without_goals_draws_its_angle() {
        let mut p = LivePlot::new(5.0, 4.8);
        for k in 0..300 {
            let t = k as f64 / 60.0;
            p.push(PlotSample {
                t,
                goal: f64::NAN,
                actual: t.sin(),
                torque: 0.5,
            });
        }
        let (lo, hi) = p.angle_range();
        assert!(lo < -0.99 && hi > 0.99, "{lo}..{hi}");
        assert!(p.draw_rgba(400, 200, 255).is_ok());
    }
}
