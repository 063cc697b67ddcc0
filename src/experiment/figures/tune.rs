//! `pipesnake tune`'s figures: the objective over the evaluations, and the success rate (with
//! its 95 % Wilson interval) and the mean load against each searched field.

use super::*;
use crate::experiment::tune::Measured;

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
        t!(chart
            .configure_mesh()
            .x_desc("evaluation")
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
