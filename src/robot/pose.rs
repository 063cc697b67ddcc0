//! Where the real robot is, from what its servos report. The robot has no sensor for its
//! base pose, only 24 joint angles, so its 3D pose for the viewer is estimated in three steps:
//!
//! 1. [`forward_kinematics`]: the body's shape from the joint angles (pitch joints about the
//!    link's x axis, yaw joints about its z axis, links along +y, as in the simulator);
//! 2. [`PoseEstimator`]: that shape placed in the rack by a least-squares rigid fit (rotation
//!    about the pipes' axis, [`fit_about_x`]) of its head end, pitch joints and tail end onto
//!    the woven backbone, searched along the
//!    backbone's arc length near a prior (the gait's no-slip progress while driving, the last
//!    estimate while mirroring);
//! 3. [`clear_of_pipes`]: that placement moved rigidly, the least it can, until no link is
//!    inside a pipe (the rack as built: nominal pipe positions).
//!
//! The fit's RMS residual says how well the body matches the weave; a large one means the
//! robot is not where the weave puts it (jammed, slipped off, held by hand). The backbone
//! repeats every two pipes, so only the prior decides *which* pair of pipes the robot is on.

use crate::gait::woven::{self, Backbone};
use crate::scene::{Robot, Scene};
use crate::state::LinkPose;
use nalgebra::{UnitQuaternion, Vector3};

/// Link lengths head to tail: the end links, then one joint spacing between successive
/// joints (the simulator's links, `sim::world`).
pub fn link_lengths(robot: &Robot) -> Vec<f64> {
    let mut l = vec![robot.link_spacing_m; robot.links()];
    l[0] = robot.end_link_m;
    if let Some(last) = l.last_mut() {
        *last = robot.end_link_m;
    }
    l
}

/// The body's shape in its own frame: the head end at the origin, link 0 along +y. Returns
/// the link end points (head end, every joint, tail end) and each link's rotation.
pub fn forward_kinematics(
    lengths: &[f64],
    angles: &[f64],
) -> (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>) {
    let mut rot = UnitQuaternion::identity();
    let mut p = Vector3::zeros();
    let mut points = vec![p];
    let mut rots = Vec::with_capacity(lengths.len());
    for (i, &len) in lengths.iter().enumerate() {
        p += rot * Vector3::y() * len;
        points.push(p);
        rots.push(rot);
        if let Some(&theta) = angles.get(i) {
            let axis = if Robot::is_pitch(i) {
                Vector3::x_axis()
            } else {
                Vector3::z_axis()
            };
            rot *= UnitQuaternion::from_axis_angle(&axis, theta);
        }
    }
    (points, rots)
}

/// The rigid motion (R, t) that best maps `a` onto `b` in least squares with R a rotation
/// about the x axis (along the pipes), and the RMS residual. The body hangs in the rack's
/// plane with its pitch axes along the pipes; a general rotation would also fit the body
/// turned over (pitch axes reversed), which mirrors the weave and makes half a period
/// ambiguous.
pub fn fit_about_x(
    a: &[Vector3<f64>],
    b: &[Vector3<f64>],
) -> (UnitQuaternion<f64>, Vector3<f64>, f64) {
    let n = a.len().min(b.len()).max(1) as f64;
    let ca = a.iter().sum::<Vector3<f64>>() / n;
    let cb = b.iter().sum::<Vector3<f64>>() / n;
    let (mut sin, mut cos) = (0.0, 0.0);
    for (p, q) in a.iter().zip(b) {
        let (p, q) = (p - ca, q - cb);
        sin += p.y * q.z - p.z * q.y;
        cos += p.y * q.y + p.z * q.z;
    }
    let rot = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), sin.atan2(cos));
    let t = cb - rot * ca;
    let sq: f64 = a
        .iter()
        .zip(b)
        .map(|(p, q)| (rot * p + t - q).norm_squared())
        .sum();
    (rot, t, (sq / n).sqrt())
}

/// One estimate of the body's pose.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseEstimate {
    /// The links in the rack's frame (x along the pipes, z up), as the simulator reports them.
    pub links: Vec<LinkPose>,
    /// The head end's arc length on the backbone, m.
    pub u_head: f64,
    /// The head end, m.
    pub head: [f64; 3],
    /// RMS distance of the head end, pitch joints and tail end from the backbone, m.
    pub rms_m: f64,
}

/// Places the body measured by its joint angles onto the rack's woven backbone.
#[derive(Debug, Clone)]
pub struct PoseEstimator {
    backbone: Backbone,
    /// The body placed on the backbone at `PLACEMENTS` head positions over one period (the
    /// placement one period on is the same, two pipes higher).
    placements: Vec<Vec<Vector3<f64>>>,
    lengths: Vec<f64>,
    /// Indices into the FK points of the head end, the pitch joints and the tail end.
    fit_points: Vec<usize>,
    /// The rack's pipe axes (y, z) as built, and the closest a link's centre line can come.
    pipes: Vec<[f64; 2]>,
    contact_m: f64,
    u: f64,
}

/// Arc-length samples of the coarse search over one backbone period.
const GRID: usize = 64;

/// Tabulated placements over one backbone period (2.7 mm apart on the paper's rack; linear
/// interpolation between them is within micrometres of the curve).
const PLACEMENTS: usize = 256;

impl PoseEstimator {
    /// `u_start`: the head end's arc length to start tracking from (the course's start).
    pub fn new(scene: &Scene, u_start: f64) -> Self {
        let lengths = link_lengths(&scene.robot);
        let links = lengths.len();
        let mut fit_points = vec![0];
        fit_points.extend((0..scene.robot.n).map(|k| 2 * k + 1));
        fit_points.push(links);
        let backbone = crate::gait::backbone(scene);
        let chords = crate::gait::chords(&scene.robot);
        let period = backbone.period();
        let placements = (0..PLACEMENTS)
            .map(|k| {
                woven::place(&backbone, k as f64 * period / PLACEMENTS as f64, &chords)
                    .0
                    .iter()
                    .map(|p| Vector3::new(0.0, p[0], p[1]))
                    .collect()
            })
            .collect();
        Self {
            backbone,
            placements,
            lengths,
            fit_points,
            pipes: (0..scene.rack.pipes)
                .map(|k| [0.0, scene.rack.pipe_z_m(k)])
                .collect(),
            contact_m: scene.rack.pipe_radius_m + scene.robot.radius_m,
            u: u_start,
        }
    }

    fn cost(&self, body: &[Vector3<f64>], u: f64) -> f64 {
        let target = self.target(u);
        fit_about_x(body, &target).2
    }

    /// The body's head end, pitch joints and tail end on the backbone with the head at `u`.
    fn target(&self, u: f64) -> Vec<Vector3<f64>> {
        let x = u / self.backbone.period();
        let periods = x.floor();
        let s = (x - periods) * PLACEMENTS as f64;
        let i = (s.floor() as usize).min(PLACEMENTS - 1);
        let f = s - i as f64;
        let rise = |k: f64| Vector3::new(0.0, 0.0, 2.0 * self.backbone.pitch * k);
        let (a, b, b_rise) = if i + 1 < PLACEMENTS {
            (&self.placements[i], &self.placements[i + 1], rise(periods))
        } else {
            (
                &self.placements[i],
                &self.placements[0],
                rise(periods + 1.0),
            )
        };
        let a_rise = rise(periods);
        a.iter()
            .zip(b)
            .map(|(p, q)| (p + a_rise) * (1.0 - f) + (q + b_rise) * f)
            .collect()
    }

    /// Estimates the pose from the joint angles (rad, body order). `prior`: where the head
    /// end should be on the backbone (m of arc length), else near the last estimate.
    pub fn estimate(&mut self, angles: &[f64], prior: Option<f64>) -> PoseEstimate {
        let (points, rots) = forward_kinematics(&self.lengths, angles);
        let body: Vec<Vector3<f64>> = self.fit_points.iter().map(|&i| points[i]).collect();
        // Coarse: one period centred on the prior; fine: golden section around the best.
        let period = self.backbone.period();
        let centre = prior.filter(|u| u.is_finite()).unwrap_or(self.u);
        let step = period / GRID as f64;
        let (mut best_u, mut best) = (centre, f64::INFINITY);
        for k in 0..=GRID {
            let u = centre - 0.5 * period + k as f64 * step;
            let c = self.cost(&body, u);
            // Ties (a symmetric pose) go to the candidate nearest the prior.
            if c < best - 1e-9
                || ((c - best).abs() <= 1e-9 && (u - centre).abs() < (best_u - centre).abs())
            {
                best = c;
                best_u = u;
            }
        }
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let (mut lo, mut hi) = (best_u - step, best_u + step);
        let mut x1 = hi - g * (hi - lo);
        let mut x2 = lo + g * (hi - lo);
        let (mut f1, mut f2) = (self.cost(&body, x1), self.cost(&body, x2));
        for _ in 0..24 {
            if f1 < f2 {
                hi = x2;
                x2 = x1;
                f2 = f1;
                x1 = hi - g * (hi - lo);
                f1 = self.cost(&body, x1);
            } else {
                lo = x1;
                x1 = x2;
                f1 = f2;
                x2 = lo + g * (hi - lo);
                f2 = self.cost(&body, x2);
            }
        }
        let u = 0.5 * (lo + hi);
        let u = if self.cost(&body, u) <= best {
            u
        } else {
            best_u
        };
        self.u = u;
        let (rot, t, rms) = fit_about_x(&body, &self.target(u));
        let links = rots
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let c = rot * (0.5 * (points[i] + points[i + 1])) + t;
                let q = rot * r;
                LinkPose {
                    center: [c.x, c.y, c.z],
                    rotation: [q.i, q.j, q.k, q.w],
                    half_len: 0.5 * self.lengths[i],
                }
            })
            .collect::<Vec<_>>();
        // The weave is an idealisation: where the body is off it, the fit leaves links inside
        // pipes; the least rigid move out of them is much closer to the truth (measured
        // against the simulator, tests/sim_trials.rs: mean link error 9 → 2 mm).
        let links = clear_of_pipes(&links, &self.pipes, self.contact_m);
        let h = link_ends(&links[0]).0;
        PoseEstimate {
            links,
            u_head: u,
            head: [h.x, h.y, h.z],
            rms_m: rms,
        }
    }
}

/// The two ends of a link, m.
fn link_ends(l: &LinkPose) -> (Vector3<f64>, Vector3<f64>) {
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        l.rotation[3],
        l.rotation[0],
        l.rotation[1],
        l.rotation[2],
    ));
    let c = Vector3::from(l.center);
    let a = q * Vector3::y() * l.half_len;
    (c - a, c + a)
}

/// Distance in the rack's (y, z) plane from the pipe axis `q` to the segment a–b.
fn axis_distance(a: Vector3<f64>, b: Vector3<f64>, q: [f64; 2]) -> f64 {
    let (ay, az, by, bz) = (a.y, a.z, b.y, b.z);
    let (dy, dz) = (by - ay, bz - az);
    let len2 = dy * dy + dz * dz;
    let f = if len2 > 0.0 {
        (((q[0] - ay) * dy + (q[1] - az) * dz) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((ay + f * dy - q[0]).powi(2) + (az + f * dz - q[1]).powi(2)).sqrt()
}

/// Moves a placed body rigidly (a rotation about the pipes' axis through its centre and a
/// shift in the rack's plane), as little as it can, so that no link's centre line comes
/// closer than `rho` to a pipe axis (`pipes`: (y, z) of each axis). For drawing: the backbone
/// fit alone can leave links inside pipes where the body is off the weave.
pub fn clear_of_pipes(links: &[LinkPose], pipes: &[[f64; 2]], rho: f64) -> Vec<LinkPose> {
    let n = links.len().max(1) as f64;
    let centre = links
        .iter()
        .map(|l| Vector3::from(l.center))
        .sum::<Vector3<f64>>()
        / n;
    let ends: Vec<(Vector3<f64>, Vector3<f64>)> = links.iter().map(link_ends).collect();
    let moved = |p: &[f64; 3], v: Vector3<f64>| {
        let r = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), p[0]);
        r * (v - centre) + centre + Vector3::new(0.0, p[1], p[2])
    };
    // Least squares: the move (1 cm, 0.05 rad scales) and each penetration (1 mm scale).
    let cost = |p: &[f64; 3]| {
        let mut c = (p[0] / 0.05).powi(2) + (p[1] / 0.01).powi(2) + (p[2] / 0.01).powi(2);
        for (a, b) in &ends {
            let (a, b) = (moved(p, *a), moved(p, *b));
            for q in pipes {
                let pen = rho - axis_distance(a, b, *q);
                if pen > 0.0 {
                    c += (pen / 0.001).powi(2);
                }
            }
        }
        c
    };
    let best = nelder_mead(cost, [0.0; 3], [0.02, 0.005, 0.005], 300);
    if best == [0.0; 3] {
        return links.to_vec();
    }
    let r = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), best[0]);
    links
        .iter()
        .map(|l| {
            let c = moved(&best, Vector3::from(l.center));
            let q = r * UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                l.rotation[3],
                l.rotation[0],
                l.rotation[1],
                l.rotation[2],
            ));
            LinkPose {
                center: [c.x, c.y, c.z],
                rotation: [q.i, q.j, q.k, q.w],
                half_len: l.half_len,
            }
        })
        .collect()
}

/// Nelder–Mead in three dimensions from `x0` with initial steps `step`.
fn nelder_mead(
    f: impl Fn(&[f64; 3]) -> f64,
    x0: [f64; 3],
    step: [f64; 3],
    iters: usize,
) -> [f64; 3] {
    let mut simplex: Vec<([f64; 3], f64)> = vec![(x0, f(&x0))];
    for k in 0..3 {
        let mut x = x0;
        x[k] += step[k];
        simplex.push((x, f(&x)));
    }
    let comb = |a: &[f64; 3], b: &[f64; 3], t: f64| {
        [
            a[0] + t * (b[0] - a[0]),
            a[1] + t * (b[1] - a[1]),
            a[2] + t * (b[2] - a[2]),
        ]
    };
    for _ in 0..iters {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        if (simplex[3].1 - simplex[0].1).abs() < 1e-9 {
            break;
        }
        let mut c = [0.0; 3];
        for (x, _) in &simplex[..3] {
            for k in 0..3 {
                c[k] += x[k] / 3.0;
            }
        }
        let worst = simplex[3];
        let r = comb(&c, &worst.0, -1.0);
        let fr = f(&r);
        if fr < simplex[0].1 {
            let e = comb(&c, &worst.0, -2.0);
            let fe = f(&e);
            simplex[3] = if fe < fr { (e, fe) } else { (r, fr) };
        } else if fr < simplex[2].1 {
            simplex[3] = (r, fr);
        } else {
            let k = comb(&c, &worst.0, 0.5);
            let fk = f(&k);
            if fk < worst.1 {
                simplex[3] = (k, fk);
            } else {
                let best = simplex[0].0;
                for s in simplex.iter_mut().skip(1) {
                    s.0 = comb(&best, &s.0, 0.5);
                    s.1 = f(&s.0);
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    if simplex[0].1 < f(&x0) {
        simplex[0].0
    } else {
        x0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::{Direction, Gait};

    #[test]
    fn fit_recovers_a_motion_about_x_and_not_a_turn_over() {
        let a: Vec<Vector3<f64>> = (0..8)
            .map(|i| Vector3::new(0.0, (i as f64).sin() * 0.05, (i * i) as f64 * 0.01))
            .collect();
        let r = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 2.5);
        let t = Vector3::new(0.0, -1.0, 2.0);
        let b: Vec<_> = a.iter().map(|p| r * p + t).collect();
        let (r2, t2, rms) = fit_about_x(&a, &b);
        assert!(rms < 1e-9 && r2.angle_to(&r) < 1e-9 && (t2 - t).norm() < 1e-9);
        // The mirror image (y → −y) is a turn-over: it does not fit.
        let m: Vec<_> = b.iter().map(|p| Vector3::new(p.x, -p.y, p.z)).collect();
        assert!(fit_about_x(&a, &m).2 > 0.01);
    }

    #[test]
    fn fk_of_the_start_pose_lies_on_the_backbone_where_the_gait_put_it() {
        let scene = Scene::paper();
        for dir in [Direction::Up, Direction::Down] {
            let gait = Gait::new(&scene, dir, 0.0, 0.0);
            let angles: Vec<f64> = gait.start_angles().iter().copied().collect();
            // Start the search a third of a period off: the fit must still find the place.
            let u0 = gait.course.u_head_start;
            let mut est =
                PoseEstimator::new(&scene, u0 + 0.3 * crate::gait::backbone(&scene).period());
            let e = est.estimate(&angles, None);
            assert!(e.rms_m < 1e-4, "{dir:?}: rms {}", e.rms_m);
            assert!(
                (e.u_head - u0).abs() < 1e-3,
                "{dir:?}: u {} vs {u0}",
                e.u_head
            );
            // The links' ends meet (a chain) and lie in the body plane x = 0.
            for w in e.links.windows(2) {
                let end = |l: &LinkPose, s: f64| {
                    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                        l.rotation[3],
                        l.rotation[0],
                        l.rotation[1],
                        l.rotation[2],
                    ));
                    Vector3::from(l.center) + q * Vector3::y() * (s * l.half_len)
                };
                assert!((end(&w[0], 1.0) - end(&w[1], -1.0)).norm() < 1e-9);
                assert!(w[0].center[0].abs() < 1e-6);
            }
        }
    }

    #[test]
    fn a_body_inside_a_pipe_is_moved_out_the_least_and_a_clear_one_stays() {
        // A straight horizontal body along y at z = 0.02, a pipe axis at (0, 0): 20 mm from
        // the centre line, 50 mm needed.
        let link = |y: f64| LinkPose {
            center: [0.0, y, 0.02],
            // Link axis (+y) along the rack's y.
            rotation: [0.0, 0.0, 0.0, 1.0],
            half_len: 0.03,
        };
        let body: Vec<LinkPose> = (-3..=3).map(|k| link(0.06 * k as f64)).collect();
        let moved = clear_of_pipes(&body, &[[0.0, 0.0]], 0.05);
        let min_d = moved
            .iter()
            .map(|l| {
                let (a, b) = link_ends(l);
                axis_distance(a, b, [0.0, 0.0])
            })
            .fold(f64::INFINITY, f64::min);
        assert!((0.0495..0.055).contains(&min_d), "clearance {min_d}");
        // Moved up (the least move), not sideways or turned much.
        let dz = moved[3].center[2] - body[3].center[2];
        assert!((0.025..0.035).contains(&dz), "dz {dz}");
        assert!(moved[3].center[1].abs() < 0.005);
        let clear = clear_of_pipes(&body, &[[0.0, -0.2]], 0.05);
        assert_eq!(clear, body);
    }

    #[test]
    fn a_bent_body_fits_worse_than_the_woven_one() {
        let scene = Scene::paper();
        let gait = Gait::new(&scene, Direction::Up, 0.0, 0.0);
        let mut angles: Vec<f64> = gait.start_angles().iter().copied().collect();
        let mut est = PoseEstimator::new(&scene, gait.course.u_head_start);
        let good = est.estimate(&angles, None).rms_m;
        for a in angles.iter_mut().step_by(2) {
            *a = 0.0;
        }
        let straight = est.estimate(&angles, None).rms_m;
        assert!(
            straight > 100.0 * good.max(1e-6) && straight > 0.01,
            "{good} vs {straight}"
        );
    }
}
