//! The experiment's report (`report.md`, a self-contained `report.html`) and the terminal
//! summary table, with the paper's numbers beside ours and every comparison computed from
//! the results.

use super::{ExperimentError, ExperimentOutcome, ExperimentSpec, GroupSummary, write_atomic};
use std::path::Path;

/// "mean ± std" of the successful trials' velocity, or "—" when none succeeded.
fn velocity(g: &GroupSummary) -> String {
    match (g.velocity_mean_mps, g.velocity_std_mps) {
        (Some(m), Some(sd)) => format!("{m:.4} ± {sd:.4}"),
        _ => "—".into(),
    }
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("—".into(), |x| format!("{x:.digits$}"))
}

/// The summary as a fixed-width text table.
pub fn summary_table(groups: &[GroupSummary]) -> String {
    let mut s = format!(
        "{:<11} {:<5} {:>8} {:>15} {:>15} {:>17} {:>9}\n",
        "controller", "dir", "success", "travel [m]", "load [N·m]", "velocity [m/s]", "overload"
    );
    for g in groups {
        let vel = velocity(g);
        s += &format!(
            "{:<11} {:<5} {:>8} {:>15} {:>15} {:>17} {:>9}\n",
            g.controller,
            g.direction,
            format!("{}/{}", g.successes, g.trials),
            format!("{:.3} ± {:.3}", g.travel_mean_m, g.travel_std_m),
            format!("{:.3} ± {:.3}", g.load_mean_nm, g.load_std_nm),
            vel,
            g.overloads
        );
    }
    s
}

fn group<'a>(groups: &'a [GroupSummary], controller: &str, dir: &str) -> Option<&'a GroupSummary> {
    groups
        .iter()
        .find(|g| g.controller == controller && g.direction == dir)
}

/// The paper's claims, each checked against our results: (claim, verdict, detail).
pub fn comparisons(groups: &[GroupSummary]) -> Vec<(String, bool, String)> {
    let mut out = Vec::new();
    let both = |c: &str| group(groups, c, "both");
    if let Some(h) = both("hybrid") {
        out.push((
            "Hybrid control (r = 0.8) reaches the end in every trial, both ways (paper: 20/20)."
                .into(),
            h.successes == h.trials,
            format!("here {}/{} ({})", h.successes, h.trials, reasons(h)),
        ));
        out.push((
            "Hybrid control never overloads a motor (paper: no motor reset).".into(),
            h.overloads == 0,
            format!("here {} trials ended in overload", h.overloads),
        ));
        let others: Vec<&GroupSummary> = ["position", "admittance", "impedance"]
            .iter()
            .filter_map(|c| both(c))
            .collect();
        if !others.is_empty() {
            let lowest = others.iter().all(|o| h.load_mean_nm < o.load_mean_nm);
            let tightest = others.iter().all(|o| h.load_std_nm < o.load_std_nm);
            let detail = std::iter::once(format!(
                "hybrid {:.3} ± {:.3}",
                h.load_mean_nm, h.load_std_nm
            ))
            .chain(others.iter().map(|o| {
                format!(
                    "{} {:.3} ± {:.3}",
                    o.controller, o.load_mean_nm, o.load_std_nm
                )
            }))
            .collect::<Vec<_>>()
            .join(", ");
            out.push((
                "Hybrid control has the lowest mean motor load (Figures 5, 6).".into(),
                lowest,
                format!("N·m: {detail}"),
            ));
            out.push((
                "Hybrid control has the smallest spread of motor load across trials.".into(),
                tightest,
                format!("N·m: {detail}"),
            ));
        }
        if let (Some(up), Some(down)) = (
            group(groups, "hybrid", "up"),
            group(groups, "hybrid", "down"),
        ) {
            let ok = [up, down].iter().all(|g| {
                g.velocity_mean_mps
                    .is_some_and(|v| (0.035..=0.065).contains(&v))
            });
            out.push((
                "Hybrid control climbs at the paper's order of speed (paper: 0.050 m/s up, 0.051 m/s down).".into(),
                ok,
                format!("here {} m/s up, {} m/s down", opt(up.velocity_mean_mps, 4), opt(down.velocity_mean_mps, 4)),
            ));
        }
    }
    if let Some(i) = both("impedance") {
        out.push((
            "Impedance control (r = 1) succeeds in some trials but not all (paper: 55 %).".into(),
            i.successes > 0 && i.successes < i.trials,
            format!(
                "here {}/{} = {:.0} % ({})",
                i.successes,
                i.trials,
                100.0 * i.success_rate,
                reasons(i)
            ),
        ));
    }
    if let Some(a) = both("admittance") {
        out.push((
            "Admittance control (r = 0) fails mostly, by motor overload (paper: overload at 15 s in Figure 8).".into(),
            a.success_rate < 0.5 && a.overloads * 2 > a.trials - a.successes,
            format!("here {}/{} succeeded; {}", a.successes, a.trials, reasons(a)),
        ));
    }
    if let Some(p) = both("position") {
        out.push((
            "Pure position control hardly moves: it jams after the first cycle (paper: Figure 7)."
                .into(),
            p.success_rate < 0.5,
            format!(
                "here {}/{} succeeded, mean travel {:.3} m; {}",
                p.successes,
                p.trials,
                p.travel_mean_m,
                reasons(p)
            ),
        ));
    }
    out
}

fn reasons(g: &GroupSummary) -> String {
    g.end_reasons
        .iter()
        .map(|(k, v)| format!("{v} {k}"))
        .collect::<Vec<_>>()
        .join(", ")
}

const FIGURES: [(&str, &str); 7] = [
    (
        "fig5_up",
        "Figure 5 — upward: travel distance and mean motor load per controller.",
    ),
    (
        "fig6_down",
        "Figure 6 — downward: travel distance and mean motor load per controller.",
    ),
    (
        "fig7_position",
        "Figure 7 — position control, 3rd pitch joint: nominal, adjusted and actual angle; nominal, adjusted and input torque.",
    ),
    (
        "fig8_admittance",
        "Figure 8 — admittance control (r = 0), 3rd pitch joint.",
    ),
    (
        "fig9_impedance",
        "Figure 9 — impedance control (r = 1), 3rd pitch joint (angle error ×10).",
    ),
    (
        "fig10_hybrid",
        "Figure 10 — hybrid control (r = 0.8), 3rd pitch joint (angle error ×10).",
    ),
    (
        "fig11_velocity",
        "Figure 11 — mean velocity of every hybrid trial, up and down.",
    ),
];

/// The report body in Markdown; `figure` renders one figure reference.
fn markdown(
    spec: &ExperimentSpec,
    outcome: &ExperimentOutcome,
    dir: &Path,
    figure: &dyn Fn(&str, &str) -> String,
) -> String {
    let s = &spec.scene;
    let course = outcome.results.first().map_or(0.0, |r| r.course_travel_m);
    let mut md = String::from("# pipesnake: the paper's experiment in simulation\n\n");
    md += &format!(
        "Wang & Kamegawa, Sensors 2022, §4.3: four controllers × {n} upward + {n} downward trials \
         ({total} trials), seeds {s0}–{s1} (trial i of every controller uses seed {s0} + i), \
         {shape:?} shape, pipe pitch {pitch:.1} mm, robot radius {rr:.1} mm, travel distance {course:.3} m \
         (the paper's rack: 1.11 m). Ran in {wall:.1} s.\n\n",
        n = spec.trials,
        total = outcome.results.len(),
        s0 = spec.seed,
        s1 = spec.seed + spec.trials as u64 - 1,
        shape = s.gait.shape,
        pitch = s.rack.pitch_m() * 1e3,
        rr = s.robot.radius_m * 1e3,
        wall = outcome.wall_seconds,
    );
    md += "## Summary\n\n| controller | direction | reached the end | travel [m] | load [N·m] | velocity of successes [m/s] | overloads | how trials ended |\n|---|---|---|---|---|---|---|---|\n";
    for g in &outcome.summary {
        md += &format!(
            "| {} | {} | {}/{} | {:.3} ± {:.3} | {:.3} ± {:.3} | {} | {} | {} |\n",
            g.controller,
            g.direction,
            g.successes,
            g.trials,
            g.travel_mean_m,
            g.travel_std_m,
            g.load_mean_nm,
            g.load_std_nm,
            velocity(g),
            g.overloads,
            reasons(g)
        );
    }
    md += "\n## Torque chatter and velocity jitter\n\nPer controller, both directions, mean over the trials, over the wave (after settling), at the \
           control rate: sign changes per second of the goal torque T_d^r of the 3rd pitch joint \
           (Figures 7–10), the rms of its adjustment T_d^r − T₀, and the rms change of present \
           velocity from one control cycle to the next (all joints). The paper shows no figure of \
           its own for these.\n\n| controller | T_d^r sign changes [1/s] | rms T_d^r − T₀ [N·m] | velocity jitter [rad/s] |\n|---|---|---|---|\n";
    for g in outcome.summary.iter().filter(|g| g.direction == "both") {
        md += &if g.controller == "position" {
            // Position control sends Goal Current = τ_max: there is no adjusted torque.
            format!(
                "| position | — (goal current τ_max) | — | {:.3} |\n",
                g.velocity_jitter_radps
            )
        } else {
            format!(
                "| {} | {:.1} | {:.3} | {:.3} |\n",
                g.controller,
                g.chatter_sign_changes_per_s,
                g.chatter_rms_nm,
                g.velocity_jitter_radps
            )
        };
    }
    md += "\n## The paper's results beside ours\n\n| the paper | here | agrees |\n|---|---|---|\n";
    for (claim, ok, detail) in comparisons(&outcome.summary) {
        md += &format!(
            "| {claim} | {detail} | {} |\n",
            if ok { "yes" } else { "**no**" }
        );
    }
    let disagreements = comparisons(&outcome.summary)
        .iter()
        .filter(|c| !c.1)
        .count();
    md += &if disagreements == 0 {
        "\nEvery claim of the paper checked here holds in the simulator.\n".to_string()
    } else {
        format!(
            "\nThe simulator disagrees with the paper on {disagreements} of these points. The \
             randomization was not tuned to make it agree; see the README (\"What the simulator \
             shows\" and \"Known limits\") for the likely causes.\n"
        )
    };
    md += "\n## Figures\n\n";
    for (name, caption) in FIGURES {
        if dir.join(format!("{name}.svg")).exists() {
            md += &figure(name, caption);
        }
    }
    md += "\nData: `results.csv` (one row per trial), `summary.json` (per controller and direction).\n";
    md
}

/// Writes `report.md` (figures as PNG links) and `report.html` (figures inlined as SVG).
pub fn write_report(
    dir: &Path,
    spec: &ExperimentSpec,
    outcome: &ExperimentOutcome,
) -> Result<(), ExperimentError> {
    let md = markdown(spec, outcome, dir, &|name, caption| {
        format!("![{caption}]({name}.png)\n\n*{caption}*\n\n")
    });
    write_atomic(&dir.join("report.md"), md.as_bytes())?;
    let body = markdown(spec, outcome, dir, &|name, caption| {
        let svg = std::fs::read_to_string(dir.join(format!("{name}.svg"))).unwrap_or_default();
        format!(
            "\u{0}FIG<figure>{svg}<figcaption>{}</figcaption></figure>\u{0}\n\n",
            html_escape(caption)
        )
    });
    write_atomic(&dir.join("report.html"), markdown_to_html(&body).as_bytes())
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn inline(s: &str) -> String {
    let mut out = String::new();
    let mut bold = false;
    let mut code = false;
    let mut chars = html_escape(s)
        .chars()
        .peekable()
        .collect::<Vec<_>>()
        .into_iter()
        .peekable();
    while let Some(c) = chars.next() {
        if c == '*' && chars.peek() == Some(&'*') {
            chars.next();
            out += if bold { "</strong>" } else { "<strong>" };
            bold = !bold;
        } else if c == '`' {
            out += if code { "</code>" } else { "<code>" };
            code = !code;
        } else {
            out.push(c);
        }
    }
    out
}

/// The small Markdown subset the report uses (headings, paragraphs, tables), to HTML, with
/// figure blocks (between NUL marks) passed through.
fn markdown_to_html(md: &str) -> String {
    let mut html = String::from(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>pipesnake experiment</title><style>\
         body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}\
         table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:4px 8px;text-align:left}\
         th{background:#eee}figure{margin:2em 0}figure svg{max-width:100%;height:auto}figcaption{font-style:italic}\
         </style></head><body>\n",
    );
    let mut in_table = false;
    for block in md.split('\u{0}') {
        if let Some(fig) = block.strip_prefix("FIG") {
            html += fig;
            continue;
        }
        for line in block.lines() {
            let l = line.trim();
            if l.starts_with('|') {
                let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
                if cells.iter().all(|c| c.chars().all(|ch| ch == '-')) {
                    continue;
                }
                if !in_table {
                    html += "<table><tr>";
                    html += &cells
                        .iter()
                        .map(|c| format!("<th>{}</th>", inline(c)))
                        .collect::<String>();
                    html += "</tr>\n";
                    in_table = true;
                } else {
                    html += "<tr>";
                    html += &cells
                        .iter()
                        .map(|c| format!("<td>{}</td>", inline(c)))
                        .collect::<String>();
                    html += "</tr>\n";
                }
                continue;
            }
            if in_table {
                html += "</table>\n";
                in_table = false;
            }
            if let Some(h) = l.strip_prefix("## ") {
                html += &format!("<h2>{}</h2>\n", inline(h));
            } else if let Some(h) = l.strip_prefix("# ") {
                html += &format!("<h1>{}</h1>\n", inline(h));
            } else if !l.is_empty() {
                html += &format!("<p>{}</p>\n", inline(l));
            }
        }
    }
    if in_table {
        html += "</table>\n";
    }
    html + "</body></html>\n"
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn g(
        c: &str,
        succ: usize,
        n: usize,
        load: f64,
        sd: f64,
        overloads: usize,
        reason: &str,
    ) -> GroupSummary {
        let mut end_reasons = BTreeMap::new();
        end_reasons.insert("reached_end".into(), succ);
        if n > succ {
            end_reasons.insert(reason.into(), n - succ);
        }
        GroupSummary {
            controller: c.into(),
            direction: "both".into(),
            trials: n,
            successes: succ,
            success_rate: succ as f64 / n as f64,
            travel_mean_m: 1.0,
            travel_std_m: 0.1,
            load_mean_nm: load,
            load_std_nm: sd,
            velocity_mean_mps: Some(0.05),
            velocity_std_mps: Some(0.01),
            overloads,
            chatter_sign_changes_per_s: 0.0,
            chatter_rms_nm: 0.0,
            velocity_jitter_radps: 0.0,
            end_reasons,
        }
    }

    #[test]
    fn comparisons_follow_the_data() {
        let paper_like = vec![
            g("hybrid", 20, 20, 0.5, 0.05, 0, ""),
            g("impedance", 11, 20, 0.8, 0.2, 9, "overload"),
            g("admittance", 2, 20, 1.0, 0.3, 18, "overload"),
            g("position", 0, 20, 1.2, 0.3, 20, "overload"),
        ];
        assert!(
            comparisons(&paper_like).iter().all(|c| c.1),
            "{:?}",
            comparisons(&paper_like)
        );
        let mut worse = paper_like.clone();
        worse[0] = g("hybrid", 18, 20, 0.9, 0.4, 0, "fell_out");
        worse[2] = g("admittance", 10, 20, 1.0, 0.3, 0, "fell_out");
        let c = comparisons(&worse);
        assert!(!c[0].1 && c[1].1 && !c[2].1);
        assert!(c.iter().any(|x| x.0.starts_with("Admittance") && !x.1));
    }

    #[test]
    fn html_escapes_and_renders_tables() {
        let h = markdown_to_html("# T <x>\n\n| a | b |\n|---|---|\n| **1** | `2` |\n\ntext");
        assert!(h.contains("<h1>T &lt;x&gt;</h1>"));
        assert!(
            h.contains("<th>a</th>")
                && h.contains("<td><strong>1</strong></td>")
                && h.contains("<code>2</code>")
        );
        assert!(h.contains("<p>text</p>"));
    }
}
