//! `pipesnake compare`'s figure: per joint, the RMS and the largest difference of the angle
//! and of the torque between two recordings.

use crate::experiment::figures::{Draw, Figure, Res, finite, span_of};
use crate::plot::t;
use crate::state::compare::Comparison;
use plotters::prelude::*;

/// Two recordings' per-joint differences as bars (RMS) with the largest as a mark.
pub struct CompareFigure {
    /// What was compared.
    pub title: String,
    /// The comparison.
    pub comparison: Comparison,
}

impl Figure for CompareFigure {
    fn size(&self) -> (u32, u32) {
        (1000, 720)
    }
    fn draw<DB: DrawingBackend>(&self, root: Draw<'_, DB>) -> Res {
        let root = t!(root.titled(&format!("compare: {}", self.title), ("sans-serif", 20)));
        let (top, bottom) = root.split_vertically(340);
        let joints = &self.comparison.joints;
        let n = joints.len().max(1);
        // The snake's joint names shortened to fit under a bar (j00_pitch → j00p).
        let names: Vec<String> = joints
            .iter()
            .map(|j| j.joint.replace("_pitch", "p").replace("_yaw", "y"))
            .collect();
        type Pick = fn(&crate::state::compare::JointDifference) -> (f64, f64);
        let panels: [(&_, &str, f64, Pick); 2] = [
            (
                &top,
                "angle difference [mrad] (bar: RMS, line: largest)",
                1000.0,
                |j| (j.angle_rms_rad, j.angle_max_rad),
            ),
            (
                &bottom,
                "torque difference [N·m] (bar: RMS, line: largest)",
                1.0,
                |j| (j.torque_rms_nm, j.torque_max_nm),
            ),
        ];
        for (area, label, scale, pick) in panels {
            let values: Vec<f64> = joints
                .iter()
                .flat_map(|j| {
                    let (r, m) = pick(j);
                    [r * scale, m * scale]
                })
                .collect();
            // Two recordings that do not differ (a recording against itself): an axis of 0 to
            // 1, not one of nanounits whose every tick reads 0.0.
            let hi = match span_of(finite(&values)) {
                Some((_, top)) if top > 1e-9 => top * 1.1,
                _ => 1.0,
            };
            let mut chart = t!(ChartBuilder::on(area)
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(80)
                .build_cartesian_2d(-0.5..n as f64 - 0.5, 0.0..hi));
            t!(chart
                .configure_mesh()
                .x_labels(n.min(25))
                .x_label_formatter(&|v| {
                    let k = v.round();
                    if (v - k).abs() < 1e-6 && k >= 0.0 {
                        names.get(k as usize).cloned().unwrap_or_default()
                    } else {
                        String::new()
                    }
                })
                .y_desc(label)
                .y_label_formatter(&|v| crate::plot::num(*v, if hi < 0.1 { 4 } else { 2 }))
                .label_style(("sans-serif", 12))
                .draw());
            let blue = RGBColor(44, 123, 182);
            let orange = RGBColor(214, 96, 39);
            for (k, j) in joints.iter().enumerate() {
                let (rms, max) = pick(j);
                let x = k as f64;
                if rms.is_finite() {
                    t!(chart.draw_series(std::iter::once(Rectangle::new(
                        [(x - 0.35, 0.0), (x + 0.35, rms * scale)],
                        blue.filled()
                    ))));
                }
                if max.is_finite() {
                    t!(chart.draw_series(std::iter::once(PathElement::new(
                        [(x - 0.4, max * scale), (x + 0.4, max * scale)],
                        orange.stroke_width(2)
                    ))));
                }
            }
        }
        Ok(())
    }
}
