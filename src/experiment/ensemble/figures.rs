//! The ensemble's figures: for each headline outcome its indices as bars (Sobol': S1 and ST
//! with their intervals; Morris: μ* with its interval and σ), and for each claim its rate
//! over the two factors that drive it most (a heat map of the sets binned in thirds of each
//! factor's range).

use super::{Analysis, EnsembleRun, SetRow, outcomes};
use crate::experiment::ExperimentError;
use crate::experiment::figures::{Draw, Figure, Res, num, save, t};
use crate::experiment::heatmap::{Cell, GridAxis, HeatMap, Scale};
use plotters::prelude::*;
use std::path::Path;

/// The outcomes that get a bar figure (those present).
pub(super) const HEADLINE: [&str; 8] = [
    "hybrid_travel",
    "hybrid_load_nm",
    "hybrid_angle_error_rad",
    "impedance_travel",
    "admittance_travel",
    "impedance_success",
    "admittance_success",
    "claims_all",
];

/// A series of bars: its label, (value, interval) per factor, its colour.
type Series = (String, Vec<(f64, (f64, f64))>, RGBColor);

/// One outcome's indices, a bar pair per factor.
struct Bars {
    title: String,
    factors: Vec<String>,
    series: Vec<Series>,
    y_label: String,
}

impl Figure for Bars {
    fn size(&self) -> (u32, u32) {
        (
            1000,
            (160 + 34 * self.factors.len() as u32).clamp(360, 1400),
        )
    }
    fn draw<DB: DrawingBackend>(&self, root: Draw<'_, DB>) -> Res {
        let root = t!(root.titled(&self.title, ("sans-serif", 18)));
        let n = self.factors.len().max(1);
        let top = self
            .series
            .iter()
            .flat_map(|(_, v, _)| v.iter().flat_map(|(x, (lo, hi))| [*x, *lo, *hi]))
            .filter(|v| v.is_finite())
            .fold(0.0f64, f64::max);
        let top = if top > 0.0 { top * 1.1 } else { 1.0 };
        // Factors down the side, the first at the top; bars to the right.
        let mut chart = t!(ChartBuilder::on(&root)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(280)
            .build_cartesian_2d(0.0..top, -0.5..n as f64 - 0.5));
        let names = &self.factors;
        t!(chart
            .configure_mesh()
            .y_labels(n.min(60))
            .y_label_formatter(&|v| {
                let k = v.round();
                if (v - k).abs() < 1e-6 && k >= 0.0 {
                    names.get(n - 1 - k as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .x_desc(self.y_label.as_str())
            .x_label_formatter(&|v| num(*v, 2))
            .label_style(("sans-serif", 13))
            .draw());
        let h = 0.8 / self.series.len().max(1) as f64;
        for (s, (label, values, colour)) in self.series.iter().enumerate() {
            let colour = *colour;
            let y_of = |i: usize| (n - 1 - i) as f64 + 0.4 - h * (s as f64 + 1.0);
            t!(chart
                .draw_series(
                    values
                        .iter()
                        .enumerate()
                        .filter(|(_, v)| v.0.is_finite())
                        .map(|(i, (v, _))| {
                            let y = y_of(i);
                            Rectangle::new([(0.0, y), (v.max(0.0), y + h * 0.9)], colour.filled())
                        })
                )
                .map(
                    |s| s.label(label.as_str()).legend(move |(x, y)| Rectangle::new(
                        [(x, y - 5), (x + 10, y + 5)],
                        colour.filled()
                    ))
                ));
            t!(chart.draw_series(
                values
                    .iter()
                    .enumerate()
                    .filter(|(_, v)| v.1.0.is_finite() && v.1.1.is_finite())
                    .map(|(i, (_, (lo, hi)))| {
                        let y = y_of(i) + h * 0.45;
                        PathElement::new([(lo.max(0.0), y), (*hi, y)], BLACK.stroke_width(1))
                    })
            ));
        }
        t!(chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::LowerRight)
            .draw());
        Ok(())
    }
}

/// A value as a tick label: a number with three significant digits, a word as it is.
fn short(v: &str) -> String {
    match v.parse::<f64>() {
        Ok(x) if x != 0.0 && x.is_finite() => {
            let digits = (2 - x.abs().log10().floor() as i32).max(0) as usize;
            num(x, digits)
        }
        _ => v.to_string(),
    }
}

/// Writes the figures of `a` (see the module's doc) into `out`.
pub(super) fn write(
    out: &Path,
    run: &EnsembleRun,
    a: &Analysis,
    rows: &[SetRow],
) -> Result<(), ExperimentError> {
    let factors = run.factor_names();
    let names = outcomes::names(&run.spec.controllers);
    let blue = RGBColor(44, 123, 182);
    let orange = RGBColor(214, 96, 39);
    for o in HEADLINE.iter().filter(|o| names.iter().any(|n| n == *o)) {
        let rows: Vec<&super::IndexRow> = a.indices.iter().filter(|r| r.outcome == *o).collect();
        let (series, y_label) = if rows.iter().any(|r| r.sobol.is_some()) {
            (
                vec![
                    (
                        "S1 (first order)".to_string(),
                        rows.iter()
                            .map(|r| {
                                r.sobol
                                    .map_or((f64::NAN, (f64::NAN, f64::NAN)), |s| (s.s1, s.s1_ci))
                            })
                            .collect(),
                        blue,
                    ),
                    (
                        "ST (total)".to_string(),
                        rows.iter()
                            .map(|r| {
                                r.sobol
                                    .map_or((f64::NAN, (f64::NAN, f64::NAN)), |s| (s.st, s.st_ci))
                            })
                            .collect(),
                        orange,
                    ),
                ],
                "Sobol' index (95 % bootstrap interval)".to_string(),
            )
        } else {
            (
                vec![
                    (
                        "μ* (mean |elementary effect|)".to_string(),
                        rows.iter()
                            .map(|r| {
                                r.morris.map_or((f64::NAN, (f64::NAN, f64::NAN)), |m| {
                                    (m.mu_star, m.mu_star_ci)
                                })
                            })
                            .collect(),
                        blue,
                    ),
                    (
                        "σ (their spread)".to_string(),
                        rows.iter()
                            .map(|r| {
                                r.morris.map_or((f64::NAN, (f64::NAN, f64::NAN)), |m| {
                                    (m.sigma, (f64::NAN, f64::NAN))
                                })
                            })
                            .collect(),
                        orange,
                    ),
                ],
                format!("{o} per unit of a factor's range"),
            )
        };
        save(
            out,
            &format!("indices-{o}"),
            &Bars {
                title: format!("{o}: which factor drives it ({} sets)", run.rows().len()),
                factors: factors.clone(),
                series,
                y_label,
            },
        )?;
    }
    claim_maps(out, run, a, rows, &factors, &names)
}

/// Each claim's rate over the two factors whose total index (or μ*) on it is largest.
fn claim_maps(
    out: &Path,
    run: &EnsembleRun,
    a: &Analysis,
    rows: &[SetRow],
    factors: &[String],
    names: &[String],
) -> Result<(), ExperimentError> {
    if factors.len() < 2 {
        return Ok(());
    }
    const BINS: usize = 3;
    for c in &a.claims {
        let Some(o) = names.iter().position(|n| n == &c.claim) else {
            continue;
        };
        let weight = |f: &String| {
            a.indices
                .iter()
                .find(|r| r.outcome == c.claim && &r.factor == f)
                .map_or(0.0, super::IndexRow::strength)
        };
        let mut order: Vec<usize> = (0..factors.len()).collect();
        order.sort_by(|&i, &j| weight(&factors[j]).total_cmp(&weight(&factors[i])));
        let (fx, fy) = (order[0], order[1]);
        let bin = |u: f64| ((u * BINS as f64) as usize).min(BINS - 1);
        let mut cells = vec![vec![(0usize, 0usize); BINS]; BINS];
        for r in rows {
            let cell = &mut cells[bin(r.unit[fy])][bin(r.unit[fx])];
            cell.0 += 1;
            cell.1 += usize::from(r.outcomes[o] > 0.5);
        }
        let axis = |f: usize| {
            let d = &run.spec.factors[run.varied[f]].dist;
            GridAxis {
                field: factors[f].clone(),
                values: (0..BINS)
                    .map(|b| {
                        format!(
                            "{}–{}",
                            short(&d.value(b as f64 / BINS as f64)),
                            short(&d.value((b + 1) as f64 / BINS as f64))
                        )
                    })
                    .collect(),
            }
        };
        let grid = cells
            .iter()
            .map(|row| {
                row.iter()
                    .map(|&(n, k)| Cell::rate(k, n, "no set"))
                    .collect()
            })
            .collect();
        save(
            out,
            &format!("claim-{}", c.claim),
            &HeatMap {
                title: format!(
                    "{}: the rate of sets where it holds, over its two strongest factors",
                    c.words
                ),
                x: axis(fx),
                y: Some(axis(fy)),
                cells: grid,
                scale: Scale {
                    label: "sets where it holds".into(),
                    lo: 0.0,
                    hi: 1.0,
                    percent: true,
                },
            },
        )?;
    }
    Ok(())
}
