//! `pipesnake tune`'s figures: the objective over the evaluations, and the success rate (with
//! its 95 % Wilson interval) and the mean load against each searched field.

use crate::experiment::figures::{Draw, Figure, Res, finite, pad_range, span_of};
use crate::experiment::tune::Measured;
use crate::plot::{num, t};
use plotters::prelude::*;

/// The objective of each evaluation, in the order the search made them.
pub struct TuneObjectiveFigure {
    /// The objective's name.
    pub objective: String,
    /// Its value at each evaluation.
    pub values: Vec<f64>,
}

impl Figure for TuneObjectiveFigure {
    fn size(&self) -> (u32, u32) {
        (900, 480)
    }
    fn draw<DB: DrawingBackend>(&self, root: Draw<'_, DB>) -> Res {
        let v: Vec<f64> = finite(&self.values).collect();
        let (lo, hi) = span_of(v.iter().copied()).unwrap_or((0.0, 1.0));
        let (lo, hi) = pad_range(lo, hi);
        let n = self.values.len().max(1) as f64;
        let mut chart = t!(ChartBuilder::on(root)
            .caption(
                format!("tune: objective `{}` over the evaluations", self.objective),
                ("sans-serif", 20)
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(-0.5..n - 0.5, lo..hi));
        // Ticks at whole evaluations only (at most about ten).
        let step = (self.values.len() / 10).max(1);
        t!(chart
            .configure_mesh()
            .x_desc("evaluation")
            .x_labels(self.values.len().div_ceil(step).max(2))
            .x_label_formatter(&|v| {
                let k = v.round();
                if (v - k).abs() < 1e-6 && k >= 0.0 && (k as usize).is_multiple_of(step) {
                    format!("{k:.0}")
                } else {
                    String::new()
                }
            })
            .y_desc("objective")
            .draw());
        let pts: Vec<(f64, f64)> = self
            .values
            .iter()
            .enumerate()
            .filter(|(_, y)| y.is_finite())
            .map(|(i, &y)| (i as f64, y))
            .collect();
        let blue = RGBColor(44, 123, 182);
        t!(chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, blue.filled()))));
        // The best so far.
        let mut best = f64::NEG_INFINITY;
        let running: Vec<(f64, f64)> = pts
            .iter()
            .map(|&(x, y)| {
                best = best.max(y);
                (x, best)
            })
            .collect();
        t!(chart.draw_series(LineSeries::new(
            running,
            RGBColor(214, 96, 39).stroke_width(2)
        )));
        Ok(())
    }
}

/// The success rate with its 95 % interval, and the mean load, at each evaluated value of one
/// searched field.
pub struct TuneParamFigure {
    /// The field.
    pub field: String,
    /// Its searched range.
    pub range: (f64, f64),
    /// (value, what was measured there), one per evaluation.
    pub points: Vec<(f64, Measured)>,
}

impl Figure for TuneParamFigure {
    fn size(&self) -> (u32, u32) {
        (900, 720)
    }
    fn draw<DB: DrawingBackend>(&self, root: Draw<'_, DB>) -> Res {
        let root = t!(root.titled(
            &format!("tune: success and load against {}", self.field),
            ("sans-serif", 20)
        ));
        let (top, bottom) = root.split_vertically(340);
        let (x0, x1) = pad_range(self.range.0, self.range.1);
        let green = RGBColor(26, 150, 65);
        let mut chart = t!(ChartBuilder::on(&top)
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, -0.05..1.05));
        t!(chart
            .configure_mesh()
            .y_desc("success rate (95 % interval)")
            .draw());
        for (x, m) in &self.points {
            let rate = m.successes as f64 / m.trials.max(1) as f64;
            t!(chart.draw_series(std::iter::once(PathElement::new(
                [(*x, m.success_ci95.0), (*x, m.success_ci95.1)],
                green.mix(0.5).stroke_width(2)
            ))));
            t!(chart.draw_series(std::iter::once(Circle::new((*x, rate), 4, green.filled()))));
        }
        let loads: Vec<f64> = self.points.iter().map(|(_, m)| m.load_nm).collect();
        let (l0, l1) = pad_range(
            span_of(finite(&loads)).map_or(0.0, |s| s.0),
            span_of(finite(&loads)).map_or(1.0, |s| s.1),
        );
        let mut chart = t!(ChartBuilder::on(&bottom)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, l0..l1));
        t!(chart
            .configure_mesh()
            .x_desc(self.field.as_str())
            .y_desc("mean load [N·m]")
            .draw());
        let purple = RGBColor(150, 80, 160);
        t!(chart.draw_series(
            self.points
                .iter()
                .filter(|(_, m)| m.load_nm.is_finite())
                .map(|(x, m)| Circle::new((*x, m.load_nm), 4, purple.filled()))
        ));
        Ok(())
    }
}

/// `tune --over`: at each value of the held field, the best value of each searched field
/// (one panel each, over its searched range) and the success rate with its 95 % interval,
/// in the search (light) and on the held-out seeds (dark).
pub struct TuneOverFigure {
    /// The held field.
    pub field: String,
    /// The searched fields and their ranges.
    pub params: Vec<(String, f64, f64)>,
    /// Per value of the held field: the value as given, the best point, the search's
    /// measurement of it and the held-out one.
    pub points: Vec<(String, Vec<f64>, Measured, Measured)>,
}

impl TuneOverFigure {
    /// Where each value is drawn: at its number when every value is one, else at its index.
    fn positions(&self) -> (Vec<f64>, bool) {
        let nums: Option<Vec<f64>> = self
            .points
            .iter()
            .map(|p| p.0.parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect();
        match nums {
            Some(v) => (v, true),
            None => ((0..self.points.len()).map(|k| k as f64).collect(), false),
        }
    }
}

impl Figure for TuneOverFigure {
    fn size(&self) -> (u32, u32) {
        (900, 300 + 260 * self.params.len() as u32)
    }
    fn draw<DB: DrawingBackend>(&self, root: Draw<'_, DB>) -> Res {
        let root = t!(root.titled(
            &format!(
                "tune over {}: the best point and its success rate",
                self.field
            ),
            ("sans-serif", 20)
        ));
        let (xs, numeric) = self.positions();
        let (x0, x1) = span_of(xs.iter().copied()).unwrap_or((0.0, 1.0));
        let (x0, x1) = pad_range(x0, x1);
        let labels: Vec<String> = self.points.iter().map(|p| p.0.clone()).collect();
        let label = |v: &f64| -> String {
            if numeric {
                num(*v, 4)
            } else {
                let k = v.round();
                if (v - k).abs() < 1e-6 && k >= 0.0 {
                    labels.get(k as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            }
        };
        let n = self.params.len() as u32;
        let breaks: Vec<u32> = (1..=n).map(|k| 260 * k).collect();
        let panels = root.split_by_breakpoints::<u32, u32, _, _>([], breaks);
        let blue = RGBColor(44, 123, 182);
        for (k, (name, lo, hi)) in self.params.iter().enumerate() {
            let (y0, y1) = pad_range(*lo, *hi);
            let mut chart = t!(ChartBuilder::on(&panels[k])
                .margin(12)
                .x_label_area_size(36)
                .y_label_area_size(70)
                .build_cartesian_2d(x0..x1, y0..y1));
            t!(chart
                .configure_mesh()
                .x_labels(if numeric { 8 } else { labels.len() + 1 })
                .x_label_formatter(&label)
                .y_desc(format!("best {name}"))
                .draw());
            let pts: Vec<(f64, f64)> = xs
                .iter()
                .zip(&self.points)
                .filter_map(|(&x, p)| p.1.get(k).map(|&y| (x, y)))
                .collect();
            t!(chart.draw_series(LineSeries::new(pts.clone(), blue.mix(0.4).stroke_width(1))));
            t!(chart.draw_series(pts.iter().map(|&p| Circle::new(p, 5, blue.filled()))));
        }
        let bottom = &panels[self.params.len()];
        let mut chart = t!(ChartBuilder::on(bottom)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, -0.05..1.05));
        t!(chart
            .configure_mesh()
            .x_labels(if numeric { 8 } else { labels.len() + 1 })
            .x_label_formatter(&label)
            .x_desc(self.field.as_str())
            .y_desc("success rate, 95 % interval (light: search, dark: held out)")
            .draw());
        // The search's own figure a little left, the held-out one a little right.
        let dx = 0.012 * (x1 - x0);
        let green = RGBColor(26, 150, 65);
        for (&x, (_, _, search, held)) in xs.iter().zip(&self.points) {
            for (m, x, colour) in [
                (search, x - dx, green.mix(0.35)),
                (held, x + dx, green.mix(1.0)),
            ] {
                let rate = m.successes as f64 / m.trials.max(1) as f64;
                t!(chart.draw_series(std::iter::once(PathElement::new(
                    [(x, m.success_ci95.0), (x, m.success_ci95.1)],
                    colour.stroke_width(2)
                ))));
                t!(chart.draw_series(std::iter::once(Circle::new((x, rate), 4, colour.filled()))));
            }
        }
        Ok(())
    }
}
