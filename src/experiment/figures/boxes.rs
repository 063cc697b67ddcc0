//! The box plots of the experiment's outcomes per controller (`BoxFigure`).

use crate::experiment::figures::{
    Draw, Figure, Res, beyond, controller_color, count, finite, robust_range,
};
use crate::plot::{num, t};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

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
