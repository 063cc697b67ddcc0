//! Whether the physics is still trustworthy: the deepest link-in-pipe penetration, the
//! largest joint gap, finite state.

use super::SimWorld;
use bevy_rapier3d::rapier::math::Vector;

/// Why the physics stopped being trustworthy.
#[derive(Debug, Clone, PartialEq)]
pub enum Invalid {
    /// A body's position or velocity is NaN or infinite.
    NotFinite,
    /// A link is deeper in a pipe than the limit.
    Penetration {
        /// The link.
        link: usize,
        /// The pipe.
        pipe: usize,
        /// How deep, m.
        depth_m: f64,
    },
    /// A joint's anchors drifted apart beyond the limit.
    JointGap {
        /// The joint.
        joint: usize,
        /// The gap, m.
        gap_m: f64,
    },
}

impl std::fmt::Display for Invalid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Invalid::NotFinite => write!(f, "physics_nan"),
            Invalid::Penetration {
                link,
                pipe,
                depth_m,
            } => {
                write!(
                    f,
                    "link_in_pipe (link {link} {:.1} mm inside pipe {pipe})",
                    depth_m * 1000.0
                )
            }
            Invalid::JointGap { joint, gap_m } => {
                write!(
                    f,
                    "joint_torn (joint {joint} pulled apart by {:.1} mm)",
                    gap_m * 1000.0
                )
            }
        }
    }
}

/// What [`SimWorld::check`] measured.
#[derive(Debug, Clone, PartialEq)]
pub struct Health {
    /// Deepest link-in-pipe penetration, m (negative: clear).
    pub depth_m: f64,
    /// Largest joint anchor gap, m.
    pub gap_m: f64,
    /// Why the physics is no longer valid, if it is not.
    pub invalid: Option<Invalid>,
}

impl SimWorld {
    /// The deepest link-in-pipe penetration: (link, pipe, depth m), depth ≤ 0 when clear.
    pub fn deepest_penetration(&self) -> (usize, usize, f64) {
        let mut worst = (0, 0, f64::NEG_INFINITY);
        for i in 0..self.links.len() {
            let (c, t) = self.link_frame(i);
            let h = t * self.links[i].half_len as f32;
            let (a, b) = (c - h, c + h);
            let (z_lo, z_hi) = (a.z.min(b.z) as f64, a.z.max(b.z) as f64);
            for (k, p) in self.pipes.iter().enumerate() {
                // The segment is at least as far from the axis as its height range is from
                // the axis's height: a pipe that cannot beat the deepest so far (with a margin
                // far above f32 rounding) is skipped, so the answer is the full search's.
                let below_or_above = (z_lo - p.z).max(p.z - z_hi).max(0.0);
                if p.radius + self.robot_radius - below_or_above + 1e-4 <= worst.2 {
                    continue;
                }
                let q = Vector::new(a.x, p.y as f32, p.z as f32);
                // The pipe's axis is along x: the distance from the segment to the axis is
                // the in-plane distance from the segment to the point (y, z).
                let (a2, b2, q2) = ([a.y, a.z], [b.y, b.z], [q.y, q.z]);
                let ab = [b2[0] - a2[0], b2[1] - a2[1]];
                let aq = [q2[0] - a2[0], q2[1] - a2[1]];
                let len2 = ab[0] * ab[0] + ab[1] * ab[1];
                let f = if len2 > 0.0 {
                    ((aq[0] * ab[0] + aq[1] * ab[1]) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let d = ((aq[0] - f * ab[0]).powi(2) + (aq[1] - f * ab[1]).powi(2)).sqrt() as f64;
                let depth = p.radius + self.robot_radius - d;
                if depth > worst.2 {
                    worst = (i, k, depth);
                }
            }
        }
        worst
    }

    /// The largest distance between the two anchors of any joint: (joint, gap m).
    pub fn largest_joint_gap(&self) -> (usize, f64) {
        let mut worst = (0, 0.0);
        for (j, jt) in self.joints.iter().enumerate() {
            let (cp, tp) = self.link_frame(jt.parent);
            let (cc, tc) = self.link_frame(jt.child);
            let a = cp + tp * self.links[jt.parent].half_len as f32;
            let b = cc - tc * self.links[jt.child].half_len as f32;
            let gap = (a - b).length() as f64;
            if gap > worst.1 {
                worst = (j, gap);
            }
        }
        worst
    }

    /// Measures the state — deepest penetration, largest joint gap — and checks it: finite,
    /// no link deeper than `max_penetration_m` inside a pipe, no joint torn further than
    /// `max_joint_gap_m`.
    pub fn check(&self, max_penetration_m: f64, max_joint_gap_m: f64) -> Health {
        let (link, pipe, depth_m) = self.deepest_penetration();
        let (joint, gap_m) = self.largest_joint_gap();
        let finite = self.links.iter().all(|l| {
            let b = &self.world.bodies[l.body];
            b.translation().is_finite() && b.linvel().is_finite() && b.rotation().is_finite()
        });
        let invalid = if !finite {
            Some(Invalid::NotFinite)
        } else if depth_m > max_penetration_m {
            Some(Invalid::Penetration {
                link,
                pipe,
                depth_m,
            })
        } else if gap_m > max_joint_gap_m {
            Some(Invalid::JointGap { joint, gap_m })
        } else {
            None
        };
        Health {
            depth_m,
            gap_m,
            invalid,
        }
    }
}
