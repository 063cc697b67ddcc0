//! The woven backbone: a curve through the rack made of arcs around the pipes on alternating
//! sides, joined by their internal common tangents (`docs/design/woven-backbone.md`).
//!
//! Coordinates are the body's plane: `y` across the rack, `z` up; pipe k's axis is at
//! (0, z₀ + k·s). The curve is parameterised by arc length `u`, increasing upwards; `u = 0`
//! is the inflection point half a pitch below pipe 0, and pipe k's arc is on the +y side for
//! even k. One half period `H` (one pipe) is tangent + arc + tangent.

use std::f64::consts::PI;

/// A point in the body's plane: (y, z), m.
pub type P2 = [f64; 2];

fn dist(a: P2, b: P2) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// The arcs-and-tangents curve.
#[derive(Debug, Clone, PartialEq)]
pub struct Backbone {
    /// Pipe pitch s, m.
    pub pitch: f64,
    /// Arc radius ρ, m.
    pub rho: f64,
    /// Height of pipe 0's axis, m.
    pub z0: f64,
    /// α = arccos(2ρ/s): angle of the tangent points from the rack's axis.
    pub alpha: f64,
    /// Length of one tangent piece (inflection point to tangent point), m.
    pub tangent_len: f64,
    /// Length of one arc, m.
    pub arc_len: f64,
    /// (sin α, cos α), computed once: [`Backbone::point`] needs them at every call.
    sin_cos_alpha: (f64, f64),
}

impl Backbone {
    /// `rho` must be below half the pitch (the caller caps it).
    pub fn new(pitch: f64, rho: f64, z0: f64) -> Self {
        let half = pitch / 2.0;
        let rho = rho.min(0.99 * half);
        let alpha = (rho / half).acos();
        Self {
            pitch,
            rho,
            z0,
            alpha,
            tangent_len: (half * half - rho * rho).sqrt(),
            arc_len: (PI - 2.0 * alpha) * rho,
            sin_cos_alpha: alpha.sin_cos(),
        }
    }

    /// H: arc length of half a period (one pipe), m.
    pub fn half_period(&self) -> f64 {
        2.0 * self.tangent_len + self.arc_len
    }

    /// S: arc length of one period (two pipes), m.
    pub fn period(&self) -> f64 {
        2.0 * self.half_period()
    }

    /// The point at arc length `u`.
    pub fn point(&self, u: f64) -> P2 {
        let h = self.half_period();
        let k = (u / h).floor();
        let w = u - k * h;
        let sigma = if (k as i64).rem_euclid(2) == 0 {
            1.0
        } else {
            -1.0
        };
        let cz = self.z0 + k * self.pitch;
        let (sa, ca) = self.sin_cos_alpha;
        let rho = self.rho;
        if w < self.tangent_len {
            let m = [0.0, cz - self.pitch / 2.0];
            let t = [sigma * rho * sa, cz - rho * ca];
            let f = w / self.tangent_len;
            [m[0] + (t[0] - m[0]) * f, m[1] + (t[1] - m[1]) * f]
        } else if w < self.tangent_len + self.arc_len {
            let beta = self.alpha + (w - self.tangent_len) / rho;
            [sigma * rho * beta.sin(), cz - rho * beta.cos()]
        } else {
            let t = [sigma * rho * sa, cz + rho * ca];
            let m = [0.0, cz + self.pitch / 2.0];
            let f = (w - self.tangent_len - self.arc_len) / self.tangent_len;
            [t[0] + (m[0] - t[0]) * f, t[1] + (m[1] - t[1]) * f]
        }
    }

    /// Walks down the curve from `u_from` to the first point at straight-line distance
    /// `chord`; returns its arc length.
    pub fn walk_down(&self, u_from: f64, chord: f64) -> f64 {
        let p0 = self.point(u_from);
        let step = chord / 16.0;
        let mut lo = u_from;
        let mut hi = u_from - step;
        let mut guard = 0;
        while dist(self.point(hi), p0) < chord {
            lo = hi;
            hi -= step;
            guard += 1;
            if guard > 10_000 {
                break;
            }
        }
        for _ in 0..50 {
            let mid = 0.5 * (lo + hi);
            if dist(self.point(mid), p0) < chord {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// The phase ψ of arc length `u` for the nominal torque (Eq. 4): 0 at the inflection
    /// points going into a +y arc, π/2 at that arc's vertex (sin ψ follows the curvature).
    pub fn phase(&self, u: f64) -> f64 {
        PI * u / self.half_period()
    }
}

/// The polyline a body makes on the backbone with its head end at `u_head`: successive
/// points at the given chord lengths, and their arc lengths.
pub fn place(backbone: &Backbone, u_head: f64, chords: &[f64]) -> (Vec<P2>, Vec<f64>) {
    let mut us = vec![u_head];
    let mut u = u_head;
    for &c in chords {
        u = backbone.walk_down(u, c);
        us.push(u);
    }
    (us.iter().map(|&u| backbone.point(u)).collect(), us)
}

/// In-plane direction angle φ = atan2(dz, dy) of the segment a → b.
pub fn direction(a: P2, b: P2) -> f64 {
    (b[1] - a[1]).atan2(b[0] - a[0])
}

/// Wraps an angle to (−π, π].
pub fn wrap(a: f64) -> f64 {
    let mut x = a % (2.0 * PI);
    if x > PI {
        x -= 2.0 * PI;
    } else if x <= -PI {
        x += 2.0 * PI;
    }
    x
}

/// The turning angles of a polyline at its interior points: φ(next segment) − φ(previous).
pub fn turning_angles(points: &[P2]) -> Vec<f64> {
    points
        .windows(3)
        .map(|w| wrap(direction(w[1], w[2]) - direction(w[0], w[1])))
        .collect()
}

/// Rebuilds a polyline from its start point, first direction, turning angles and segment
/// lengths.
fn polyline(start: P2, phi0: f64, turns: &[f64], lengths: &[f64]) -> Vec<P2> {
    let mut pts = vec![start];
    let mut phi = phi0;
    let mut p = start;
    for (i, &len) in lengths.iter().enumerate() {
        if i > 0 {
            phi += turns[i - 1];
        }
        p = [p[0] + len * phi.cos(), p[1] + len * phi.sin()];
        pts.push(p);
    }
    pts
}

fn segment_distance(a: P2, b: P2, q: P2) -> f64 {
    let ab = [b[0] - a[0], b[1] - a[1]];
    let aq = [q[0] - a[0], q[1] - a[1]];
    let len2 = ab[0] * ab[0] + ab[1] * ab[1];
    let f = if len2 > 0.0 {
        ((aq[0] * ab[0] + aq[1] * ab[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((aq[0] - f * ab[0]).powi(2) + (aq[1] - f * ab[1]).powi(2)).sqrt()
}

/// How far the polyline's segments reach inside the circles of radius `min_dist` around
/// `pipes`: the largest intrusion, m (≤ 0 when clear).
pub fn intrusion(points: &[P2], pipes: &[P2], min_dist: f64) -> f64 {
    points
        .windows(2)
        .flat_map(|w| {
            pipes
                .iter()
                .map(move |&q| min_dist - segment_distance(w[0], w[1], q))
        })
        .fold(f64::NEG_INFINITY, f64::max)
}

/// The start pose "placed by hand": the polyline moved the least (in its turning angles and
/// placement) so that no segment comes within `min_dist` of a pipe axis, by damped least
/// squares (Levenberg–Marquardt). Segment lengths are kept. Returns the input when it is
/// already clear; where no clear pose is near, the least intruding one found.
pub fn push_clear(points: &[P2], pipes: &[P2], min_dist: f64) -> Vec<P2> {
    use nalgebra::{DMatrix, DVector};
    if points.len() < 3 || intrusion(points, pipes, min_dist) <= 0.0 {
        return points.to_vec();
    }
    let lengths: Vec<f64> = points.windows(2).map(|w| dist(w[0], w[1])).collect();
    let turns0 = turning_angles(points);
    let phi0 = direction(points[0], points[1]);
    // Variables: start point (2), first direction, turning angles.
    let x0: Vec<f64> = [points[0][0], points[0][1], phi0]
        .into_iter()
        .chain(turns0.iter().copied())
        .collect();
    let nv = x0.len();
    let build = |x: &[f64]| polyline([x[0], x[1]], x[2], &x[3..], &lengths);
    // Aim a little beyond min_dist so the result is clear, not on the edge.
    let target = min_dist + 0.0002;
    let residuals = |x: &[f64]| -> DVector<f64> {
        let pts = build(x);
        let mut r: Vec<f64> = pts
            .windows(2)
            .flat_map(|w| {
                pipes
                    .iter()
                    .map(move |&q| 30.0 * (target - segment_distance(w[0], w[1], q)).max(0.0))
            })
            .collect();
        // Stay near the nominal shape and place (weights: 1 rad of turn ~ 3 mm of intrusion).
        r.extend(x.iter().zip(&x0).enumerate().map(|(i, (a, b))| {
            if i < 2 {
                0.3 * (a - b)
            } else {
                0.003 * (a - b)
            }
        }));
        DVector::from_vec(r)
    };
    let mut x = x0.clone();
    let mut r = residuals(&x);
    let mut lambda = 1e-3;
    for _ in 0..200 {
        let m = r.len();
        let mut jac = DMatrix::zeros(m, nv);
        for i in 0..nv {
            let mut xp = x.clone();
            xp[i] += 1e-7;
            let rp = residuals(&xp);
            jac.set_column(i, &((rp - &r) / 1e-7));
        }
        let jt = jac.transpose();
        let jtj = &jt * &jac;
        let g = &jt * &r;
        let mut improved = false;
        for _ in 0..20 {
            let a = &jtj + DMatrix::identity(nv, nv) * lambda;
            let Some(step) = a.lu().solve(&(-&g)) else {
                break;
            };
            let xn: Vec<f64> = x.iter().zip(step.iter()).map(|(a, d)| a + d).collect();
            let rn = residuals(&xn);
            if rn.norm_squared() < r.norm_squared() {
                x = xn;
                r = rn;
                lambda = (lambda * 0.3).max(1e-9);
                improved = true;
                break;
            }
            lambda *= 10.0;
        }
        if !improved || intrusion(&build(&x), pipes, min_dist) <= 0.0 {
            break;
        }
    }
    build(&x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> Backbone {
        // s = 2·44.55 + 132.5 mm, ρ = min(95.55 + 25, 0.99·s/2) mm.
        let s = 0.2216;
        Backbone::new(s, 0.12055, 0.3)
    }

    #[test]
    fn geometry_is_capped_and_tangent() {
        let b = paper();
        assert!((b.rho - 0.99 * 0.1108).abs() < 1e-12);
        assert!((b.alpha - (0.99f64).acos()).abs() < 1e-12);
        // Tangent length √((s/2)² − ρ²), arc (π − 2α)ρ.
        let t = (0.1108f64.powi(2) - (0.99 * 0.1108f64).powi(2)).sqrt();
        assert!((b.tangent_len - t).abs() < 1e-12);
        // The body per two pipes lies in the 0.60–0.69 m range the MuJoCo study found.
        assert!(b.period() > 0.60 && b.period() < 0.70, "{}", b.period());
    }

    #[test]
    fn curve_is_continuous_and_unit_speed() {
        let b = paper();
        let n = 4000;
        let du = 3.0 * b.period() / n as f64;
        for i in 0..n {
            let u = -b.period() + i as f64 * du;
            let d = dist(b.point(u), b.point(u + du));
            assert!(
                (d - du).abs() < 1e-6 * du.max(1.0) + 1e-9,
                "jump at u = {u}: {d} vs {du}"
            );
        }
    }

    #[test]
    fn keeps_rho_from_every_pipe() {
        let b = paper();
        for i in 0..2000 {
            let u = i as f64 * 5.0 * b.half_period() / 2000.0;
            let p = b.point(u);
            for k in -1..8 {
                let c = [0.0, b.z0 + k as f64 * b.pitch];
                assert!(
                    dist(p, c) >= b.rho - 1e-9,
                    "u = {u} is inside pipe {k}'s circle"
                );
            }
        }
        // It passes pipe 0 at its +y side and pipe 1 at −y.
        let h = b.half_period();
        let v0 = b.point(h / 2.0);
        assert!((v0[0] - b.rho).abs() < 1e-9 && (v0[1] - b.z0).abs() < 1e-9);
        let v1 = b.point(1.5 * h);
        assert!((v1[0] + b.rho).abs() < 1e-9 && (v1[1] - b.z0 - b.pitch).abs() < 1e-9);
        // Inflection points on the rack's axis, halfway between pipes.
        let m = b.point(h);
        assert!(m[0].abs() < 1e-9 && (m[1] - b.z0 - b.pitch / 2.0).abs() < 1e-9);
    }

    #[test]
    fn chord_walk_and_turning_angles() {
        let b = paper();
        let chords = [0.06, 0.12, 0.12, 0.12];
        let (pts, us) = place(&b, 1.0, &chords);
        for (w, c) in pts.windows(2).zip(chords) {
            assert!((dist(w[0], w[1]) - c).abs() < 1e-9);
        }
        assert!(us.windows(2).all(|w| w[1] < w[0]));
        // On an arc the turning angle of a polyline inscribed with chords c, c is 2·asin(c/2ρ).
        let u_mid = 2.5 * b.half_period(); // vertex of pipe 2's arc, +y side
        let (arc_pts, _) = place(&b, u_mid + 0.06, &[0.06, 0.06]);
        let ang = turning_angles(&arc_pts);
        let expect = 2.0 * (0.06f64 / (2.0 * b.rho)).asin();
        assert!(
            (ang[0].abs() - expect).abs() < 1e-6,
            "{} vs {}",
            ang[0],
            expect
        );
        // Going down the +y arc the body turns one way; φ is measured about +x.
        assert!(ang[0] < 0.0);
    }

    #[test]
    fn push_clear_removes_intrusion_and_keeps_lengths() {
        let b = paper();
        let chords = [0.06, 0.12, 0.12, 0.12, 0.12, 0.12, 0.12, 0.12];
        let (pts, _) = place(&b, 1.2, &chords);
        let pipes: Vec<P2> = (0..8).map(|k| [0.0, b.z0 + k as f64 * b.pitch]).collect();
        let r = 0.09555 + 0.001;
        assert!(
            intrusion(&pts, &pipes, r) > 0.001,
            "the inscribed polyline cuts into the clearance"
        );
        let clear = push_clear(&pts, &pipes, r);
        assert!(
            intrusion(&clear, &pipes, r) <= 1e-4,
            "{}",
            intrusion(&clear, &pipes, r)
        );
        for (w, c) in clear.windows(2).zip(chords) {
            assert!((dist(w[0], w[1]) - c).abs() < 1e-9);
        }
        // A small correction, not a different pose.
        for (a, c) in pts.iter().zip(&clear) {
            assert!(dist(*a, *c) < 0.02, "{a:?} -> {c:?}");
        }
    }

    #[test]
    fn wrap_range() {
        assert!((wrap(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap(-PI) - PI).abs() < 1e-12);
        assert!((wrap(0.5) - 0.5).abs() < 1e-12);
    }
}
