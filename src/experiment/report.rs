//! The experiment's report (`report.md`, a self-contained `report.html`) and the terminal
//! summary table, with the paper's numbers beside ours and every comparison computed from
//! the results.

use super::stats::{self, Verdict};
use super::{ExperimentError, ExperimentOutcome, ExperimentSpec, GroupSummary, write_atomic};
use std::path::Path;

/// "mean ± std" of the successful trials' velocity, or "—" when none succeeded.
fn velocity(g: &GroupSummary) -> String {
    match (g.velocity_mean_mps, g.velocity_std_mps) {
        (Some(m), Some(sd)) => stats::mean_pm(m, sd, g.successes, 4),
        _ => "—".into(),
    }
}

/// The summary as a fixed-width text table.
pub fn summary_table(groups: &[GroupSummary]) -> String {
    let mut s = format!(
        "{:<11} {:<5} {:>8} {:>13} {:>15} {:>15} {:>17} {:>9}\n",
        "controller",
        "dir",
        "success",
        "95 % CI",
        "travel [m]",
        "load [N·m]",
        "velocity [m/s]",
        "overload"
    );
    for g in groups {
        let vel = velocity(g);
        s += &format!(
            "{:<11} {:<5} {:>8} {:>13} {:>15} {:>15} {:>17} {:>9}\n",
            g.controller,
            g.direction,
            format!("{}/{}", g.successes, g.trials),
            format!(
                "{:.0}–{:.0} %",
                100.0 * g.success_ci95_low,
                100.0 * g.success_ci95_high
            ),
            stats::mean_pm(g.travel_mean_m, g.travel_std_m, g.trials, 3),
            stats::mean_pm(g.load_mean_nm, g.load_std_nm, g.trials, 3),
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

/// One of the paper's claims held against our results.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    /// The claim, with the paper's figure.
    pub claim: String,
    /// Whether our trials agree, disagree or cannot tell (the interval straddles the
    /// claim's threshold).
    pub verdict: Verdict,
    /// Our measurement, with its interval.
    pub detail: String,
}

fn claim(claim: &str, verdict: Verdict, detail: String) -> Claim {
    Claim {
        claim: claim.into(),
        verdict,
        detail,
    }
}

/// The claim "our rate of k in n is the paper's": agrees only when our 95 % Wilson interval
/// lies inside the paper's own (our data pin the rate down to what the paper's could tell,
/// an equivalence: an interval that merely contains the paper's rate, as two trials' always
/// do, shows nothing), disagrees when the two do not even overlap, undecided between.
fn same_rate(k: usize, n: usize, paper_k: usize, paper_n: usize) -> Verdict {
    let ours = stats::wilson(k, n, stats::Z95);
    let paper = stats::wilson(paper_k, paper_n, stats::Z95);
    const EPS: f64 = 1e-12;
    if ours.0 >= paper.0 - EPS && ours.1 <= paper.1 + EPS {
        Verdict::Agrees
    } else if ours.1 < paper.0 || ours.0 > paper.1 {
        Verdict::Disagrees
    } else {
        Verdict::Undecided { n }
    }
}

/// [`same_rate`] of a group's successes.
fn rate_as_paper(g: &GroupSummary, paper_k: usize, paper_n: usize) -> Verdict {
    same_rate(g.successes, g.trials, paper_k, paper_n)
}

/// The claim "a's mean is below b's", by the 95 % normal interval of the difference of the
/// two means (Welch's standard error); undecided with fewer than two trials in either.
fn mean_below(a: &GroupSummary, b: &GroupSummary) -> Verdict {
    if a.trials < 2 || b.trials < 2 {
        return Verdict::Undecided {
            n: a.trials.min(b.trials),
        };
    }
    let se =
        (a.load_std_nm.powi(2) / a.trials as f64 + b.load_std_nm.powi(2) / b.trials as f64).sqrt();
    let d = a.load_mean_nm - b.load_mean_nm;
    Verdict::below(
        (d - stats::Z95 * se, d + stats::Z95 * se),
        0.0,
        a.trials.min(b.trials),
    )
}

/// Every verdict agrees: agrees; any disagrees: disagrees; else undecided.
fn all_of(vs: &[Verdict]) -> Verdict {
    if vs.contains(&Verdict::Disagrees) {
        Verdict::Disagrees
    } else if let Some(u) = vs.iter().find(|v| matches!(v, Verdict::Undecided { .. })) {
        *u
    } else {
        Verdict::Agrees
    }
}

/// The paper's claims, each checked against our results with 95 % intervals.
pub fn comparisons(groups: &[GroupSummary]) -> Vec<Claim> {
    let mut out = Vec::new();
    let both = |c: &str| group(groups, c, "both");
    if let Some(h) = both("hybrid") {
        out.push(claim(
            "Hybrid control (r = 0.8) reaches the end in every trial, both ways (paper: 20/20).",
            rate_as_paper(h, 20, 20),
            format!("here {} ({})", rate(h).describe(), reasons(h)),
        ));
        // One overload refutes "never"; none agrees only where the trials could have shown
        // one as often as the paper's 20 could (its 0 of 20, by the same equivalence).
        out.push(claim(
            "Hybrid control never overloads a motor (paper: no motor reset in 20 trials).",
            if h.overloads > 0 {
                Verdict::Disagrees
            } else {
                same_rate(0, h.trials, 0, 20)
            },
            format!(
                "here {} of {} trials ended in overload",
                h.overloads, h.trials
            ),
        ));
        let others: Vec<&GroupSummary> = ["position", "admittance", "impedance"]
            .iter()
            .filter_map(|c| both(c))
            .collect();
        if !others.is_empty() {
            let lowest = all_of(&others.iter().map(|o| mean_below(h, o)).collect::<Vec<_>>());
            let tightest = Verdict::of(others.iter().all(|o| h.load_std_nm < o.load_std_nm));
            let detail = std::iter::once(format!(
                "hybrid {}",
                stats::mean_pm(h.load_mean_nm, h.load_std_nm, h.trials, 3)
            ))
            .chain(others.iter().map(|o| {
                format!(
                    "{} {}",
                    o.controller,
                    stats::mean_pm(o.load_mean_nm, o.load_std_nm, o.trials, 3)
                )
            }))
            .collect::<Vec<_>>()
            .join(", ");
            out.push(claim(
                "Hybrid control has the lowest mean motor load (Figures 5, 6).",
                lowest,
                format!("N·m (mean ± sd over trials): {detail}"),
            ));
            out.push(claim(
                "Hybrid control has the smallest spread of motor load across trials.",
                tightest,
                format!("N·m, the sds compared as measured: {detail}"),
            ));
        }
        if let (Some(up), Some(down)) = (
            group(groups, "hybrid", "up"),
            group(groups, "hybrid", "down"),
        ) {
            let speed = |g: &GroupSummary| match (g.velocity_mean_mps, g.velocity_std_mps) {
                (Some(m), Some(sd)) => match stats::mean_interval95(m, sd, g.successes) {
                    Some(iv) => Verdict::within(iv, 0.035, 0.065, g.successes),
                    None => Verdict::Undecided { n: g.successes },
                },
                _ => Verdict::Undecided { n: 0 },
            };
            out.push(claim(
                "Hybrid control climbs at the paper's order of speed, 0.035–0.065 m/s (paper: 0.050 m/s up, 0.051 m/s down).",
                all_of(&[speed(up), speed(down)]),
                format!(
                    "here {} m/s up, {} m/s down (mean ± sd of the successes)",
                    velocity(up),
                    velocity(down)
                ),
            ));
        }
    }
    if let Some(i) = both("impedance") {
        out.push(claim(
            "Impedance control (r = 1) succeeds in some trials but not all (paper: 11/20 = 55 %).",
            rate_as_paper(i, 11, 20),
            format!("here {} ({})", rate(i).describe(), reasons(i)),
        ));
    }
    if let Some(a) = both("admittance") {
        let mostly = Verdict::below((a.success_ci95_low, a.success_ci95_high), 0.5, a.trials);
        let by_overload = Verdict::of(a.overloads * 2 > a.trials - a.successes);
        out.push(claim(
            "Admittance control (r = 0) fails mostly, by motor overload (paper: overload at 15 s in Figure 8).",
            all_of(&[mostly, by_overload]),
            format!("here {} succeeded; {}", rate(a).describe(), reasons(a)),
        ));
    }
    if let Some(p) = both("position") {
        out.push(claim(
            "Pure position control hardly moves: it jams after the first cycle (paper: Figure 7).",
            Verdict::below((p.success_ci95_low, p.success_ci95_high), 0.5, p.trials),
            format!(
                "here {} succeeded, mean travel {:.3} m; {}",
                rate(p).describe(),
                p.travel_mean_m,
                reasons(p)
            ),
        ));
    }
    out
}

fn rate(g: &GroupSummary) -> stats::Rate {
    stats::Rate::wilson95(g.successes, g.trials)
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
        "Figure 7 — position control, 3rd pitch joint, first upward trial: (a) nominal angle P₀, adjusted (goal) angle Pdʳ, actual angle P and the angle error P − Pdʳ (unscaled); (b) nominal torque T₀, adjusted (goal) torque Tdʳ and the input torque the servo reports.",
    ),
    (
        "fig8_admittance",
        "Figure 8 — admittance control (r = 0), 3rd pitch joint, first upward trial; panels as Figure 7.",
    ),
    (
        "fig9_impedance",
        "Figure 9 — impedance control (r = 1), 3rd pitch joint, first upward trial; panels as Figure 7.",
    ),
    (
        "fig10_hybrid",
        "Figure 10 — hybrid control (r = 0.8), 3rd pitch joint, first upward trial; panels as Figure 7 (T₀ dashed, on top).",
    ),
    (
        "fig11_velocity",
        "Figure 11 — mean velocity of every hybrid trial, up and down, each labelled by its seed, against the paper's velocities and the shape's no-slip speed.",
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
    md += "## Summary\n\nMeans ± standard deviations over the trials; success rates with their \
           95 % Wilson intervals.\n\n| controller | direction | reached the end | travel [m] | load [N·m] | velocity of successes [m/s] | overloads | how trials ended |\n|---|---|---|---|---|---|---|---|\n";
    for g in &outcome.summary {
        md += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
            g.controller,
            g.direction,
            rate(g).describe(),
            stats::mean_pm(g.travel_mean_m, g.travel_std_m, g.trials, 3),
            stats::mean_pm(g.load_mean_nm, g.load_std_nm, g.trials, 3),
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
    md += "\n## The paper's results beside ours\n\nSuccess rates with their 95 % Wilson \
           intervals; a claim whose interval straddles its threshold (or the paper's own \
           interval) is *undecided*: these trials cannot tell.\n\n| the paper | here | verdict |\n|---|---|---|\n";
    let claims = comparisons(&outcome.summary);
    for c in &claims {
        md += &format!(
            "| {} | {} | {} |\n",
            c.claim,
            c.detail,
            match c.verdict {
                Verdict::Agrees => "agrees".to_string(),
                Verdict::Disagrees => "**disagrees**".to_string(),
                v => v.word(),
            }
        );
    }
    let disagreements = claims
        .iter()
        .filter(|c| c.verdict == Verdict::Disagrees)
        .count();
    let undecided = claims
        .iter()
        .filter(|c| matches!(c.verdict, Verdict::Undecided { .. }))
        .count();
    md += &if disagreements == 0 && undecided == 0 {
        "\nEvery claim of the paper checked here holds in the simulator.\n".to_string()
    } else {
        format!(
            "\nThe simulator disagrees with the paper on {disagreements} and cannot tell on \
             {undecided} of these points. The randomization was not tuned to make it agree; \
             `docs/fidelity.md` gives the likely causes.\n"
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
            success_ci95_low: crate::experiment::stats::wilson(
                succ,
                n,
                crate::experiment::stats::Z95,
            )
            .0,
            success_ci95_high: crate::experiment::stats::wilson(
                succ,
                n,
                crate::experiment::stats::Z95,
            )
            .1,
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
        let c = comparisons(&paper_like);
        assert!(c.iter().all(|c| c.verdict == Verdict::Agrees), "{c:?}");
        let mut worse = paper_like.clone();
        // 18 of 20 hybrid: [0.699, 0.972] excludes the paper's 100 % but overlaps its own
        // interval [0.839, 1]: undecided. Mean loads 0.9 ± 0.4 against impedance's 0.8 ± 0.2:
        // the difference's interval (0.1 ± 1.96·√(0.16/20 + 0.04/20) = 0.1 ± 0.196) straddles 0.
        worse[0] = g("hybrid", 18, 20, 0.9, 0.4, 0, "fell_out");
        worse[2] = g("admittance", 10, 20, 1.0, 0.3, 0, "fell_out");
        let c = comparisons(&worse);
        assert_eq!(c[0].verdict, Verdict::Undecided { n: 20 });
        assert_eq!(c[1].verdict, Verdict::Agrees);
        assert_eq!(c[2].verdict, Verdict::Undecided { n: 20 });
        // 10 of 20 admittance: [0.299, 0.701] straddles 0.5, and no failure was an overload.
        let a = c
            .iter()
            .find(|x| x.claim.starts_with("Admittance"))
            .unwrap();
        assert_eq!(a.verdict, Verdict::Disagrees);
        // Hybrid 0.5 ± 0.05 against position 1.2 ± 0.3 is decided; 20 of 20 impedance is
        // outside the paper's 11/20 interval [0.342, 0.742]: disagrees.
        let mut all_climb = paper_like.clone();
        all_climb[1] = g("impedance", 20, 20, 0.8, 0.2, 0, "");
        let c = comparisons(&all_climb);
        let i = c.iter().find(|x| x.claim.starts_with("Impedance")).unwrap();
        assert_eq!(i.verdict, Verdict::Disagrees);
        assert!(
            i.detail.contains("20/20 = 100 % (95 % CI 84–100 %)"),
            "{}",
            i.detail
        );
    }

    /// `experiment --trials 1`: two trials a controller confirm no claim of a rate, whatever
    /// they show (2 of 2: [0.342, 1], which the paper's 11/20 [0.342, 0.742] and 20/20
    /// [0.839, 1] both overlap without holding it).
    #[test]
    fn two_trials_decide_no_rate() {
        let two = vec![
            g("hybrid", 2, 2, 0.5, 0.05, 0, ""),
            g("impedance", 2, 2, 0.8, 0.2, 0, ""),
            g("admittance", 0, 2, 1.0, 0.3, 2, "overload"),
            g("position", 0, 2, 1.2, 0.3, 2, "overload"),
        ];
        let c = comparisons(&two);
        for start in [
            "Hybrid control (r = 0.8) reaches",
            "Hybrid control never",
            "Impedance",
        ] {
            let x = c.iter().find(|x| x.claim.starts_with(start)).unwrap();
            assert_eq!(x.verdict, Verdict::Undecided { n: 2 }, "{start}: {x:?}");
        }
        // One overload in 20 refutes "never overloads".
        let mut one = two.clone();
        one[0] = g("hybrid", 19, 20, 0.5, 0.05, 1, "overload");
        let c = comparisons(&one);
        let x = c
            .iter()
            .find(|x| x.claim.starts_with("Hybrid control never"))
            .unwrap();
        assert_eq!(x.verdict, Verdict::Disagrees);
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
