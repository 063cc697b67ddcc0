//! The scene's `robot` and `rack` sections: the snake and the pipe rack (§2, Table 2).

use serde::{Deserialize, Serialize};

/// The snake robot (§2.1, Table 2): 2n + 1 links, 2n joints δs apart, pitch and yaw alternating.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Robot {
    /// n: number of pitch joints (= number of yaw joints). Table 2: 12.
    pub n: usize,
    /// δs: distance between adjacent joints, m. Table 2: 60 mm.
    pub link_spacing_m: f64,
    /// r_r: trunk radius (the sponge-rubber ring), m. Table 2: 51 mm.
    pub radius_m: f64,
    /// m: total mass, kg. Table 2: 3 kg.
    pub mass_kg: f64,
    /// θ_max: joint angle limit, rad. Table 2: 1.57 rad.
    pub theta_max_rad: f64,
    /// τ_max: maximum joint torque, N·m. Table 2: 4.8 N·m.
    pub tau_max_nm: f64,
    /// Length of the head link and of the tail link from the body's end to their joint, m.
    ///
    /// Paper inconsistency (2): Table 2 prints L = 165 mm, which cannot be the length of
    /// 25 links of 60 mm (1.5 m); 1650 mm would need 135 mm end links. We keep the 25 modules
    /// of δs = 60 mm the paper describes, so this defaults to δs and L = (2n+1)·δs = 1.5 m.
    pub end_link_m: f64,
}

impl Default for Robot {
    fn default() -> Self {
        Self {
            n: 12,
            link_spacing_m: 0.060,
            radius_m: 0.051,
            mass_kg: 3.0,
            theta_max_rad: 1.57,
            tau_max_nm: 4.8,
            end_link_m: 0.060,
        }
    }
}

impl Robot {
    /// Number of joints, 2n.
    pub fn joints(&self) -> usize {
        2 * self.n
    }
    /// Number of links, 2n + 1.
    pub fn links(&self) -> usize {
        2 * self.n + 1
    }
    /// Body length L = (2n − 1)·δs + 2·end link, m.
    pub fn length_m(&self) -> f64 {
        (self.joints() as f64 - 1.0) * self.link_spacing_m + 2.0 * self.end_link_m
    }
    /// Mass of one link, kg (the mass is spread evenly).
    pub fn link_mass_kg(&self) -> f64 {
        self.mass_kg / self.links() as f64
    }
    /// Joint j (0-based) is a pitch joint when j is even: the joint next to the head is pitch.
    pub fn is_pitch(j: usize) -> bool {
        j.is_multiple_of(2)
    }
    /// ζ_j: distance of joint j (0-based) from the head joint along the body, m (Eq. 1).
    pub fn zeta_m(&self, j: usize) -> f64 {
        j as f64 * self.link_spacing_m
    }
}

/// The crowded pipes (§2.2, Table 2): p horizontal pipes stacked vertically.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Rack {
    /// p: number of pipes. Table 2: 10.
    pub pipes: usize,
    /// r_p: pipe radius, m. Table 2: 44.55 mm.
    pub pipe_radius_m: f64,
    /// d_p: gap between adjacent pipes (surface to surface), m. Table 2: 132.5 mm.
    pub gap_m: f64,
    /// w_p: the rack's movable distance in the vertical direction, m. Table 2: 2481 mm.
    /// Shown for reference; the simulated travel distance is derived from the geometry.
    pub movable_height_m: f64,
    /// Length of each pipe along its axis, m (long enough that the snake cannot slip off).
    pub pipe_length_m: f64,
    /// Height of the lowest pipe's axis above the floor, m.
    pub bottom_z_m: f64,
}

impl Default for Rack {
    fn default() -> Self {
        Self {
            pipes: 10,
            pipe_radius_m: 0.04455,
            gap_m: 0.1325,
            movable_height_m: 2.481,
            pipe_length_m: 1.2,
            bottom_z_m: 0.3,
        }
    }
}

impl Rack {
    /// Pipe pitch s = 2 r_p + d_p, m: the distance between adjacent pipe axes.
    pub fn pitch_m(&self) -> f64 {
        2.0 * self.pipe_radius_m + self.gap_m
    }
    /// Height of pipe k's axis, m.
    pub fn pipe_z_m(&self, k: usize) -> f64 {
        self.bottom_z_m + k as f64 * self.pitch_m()
    }
}
