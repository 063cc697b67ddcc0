//! The bodies every edge shows and logs: the rack's pipes, the links' poses, contacts.

use crate::scene::Scene;

/// Where a pipe is (its axis in the y–z plane) and its radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pipe {
    /// Axis height across the rack (y) and up it (z), m.
    pub y: f64,
    /// See `y`.
    pub z: f64,
    /// Radius, m.
    pub radius: f64,
    /// Length along x, m.
    pub length: f64,
}

/// One contact point between a link and a pipe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Where, m (world frame).
    pub point: [f64; 3],
    /// The contact normal (unit, world frame).
    pub normal: [f64; 3],
    /// The normal force, N.
    pub force_n: f64,
}

/// The pose of one link for rendering and logs: centre, rotation (x, y, z, w), half length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkPose {
    /// Centre, m.
    pub center: [f64; 3],
    /// Rotation as a unit quaternion (x, y, z, w).
    pub rotation: [f64; 4],
    /// Half the link's length along its axis, m.
    pub half_len: f64,
}

/// The rack as built (the robot's own rack has no measured pipe errors: the nominal one).
pub fn rack_pipes(scene: &Scene) -> Vec<Pipe> {
    (0..scene.rack.pipes)
        .map(|k| Pipe {
            y: 0.0,
            z: scene.rack.pipe_z_m(k),
            radius: scene.rack.pipe_radius_m,
            length: scene.rack.pipe_length_m,
        })
        .collect()
}
