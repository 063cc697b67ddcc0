//! The scene's robot as URDF (`pipesnake urdf`): what ROS tools (RViz, MoveIt, Foxglove's 3D
//! panel, `robot_state_publisher`) and ROBOTIS's ROS 2 `dynamixel_hardware_interface` read.
//!
//! The body in its zero pose lies straight along +y from the head, as in the simulator
//! (`sim::world`) and the pose estimate (`robot::pose`): link k runs from joint k − 1 to joint
//! k (the head link from the head end, the tail link to the tail end); pitch joints (even j)
//! turn about x, yaw joints (odd j) about z. Each link is a capsule of the trunk radius r_r
//! around that segment, as in the physics; URDF has no capsule, so its collision is a
//! cylinder and a sphere at each end, and its inertia is the solid capsule's (uniform density,
//! the link's share of the robot's mass). Joint limits: ±θ_max, effort τ_max (Table 2) and
//! velocity the XH430's factory Velocity Limit (130 × 0.229 rev/min = 3.12 rad/s, e-manual);
//! dynamics: the gear friction (Coulomb and viscous) of the scene's servo. A `ros2_control`
//! block drives the 24 servos (IDs 1–24 in body order) through `dynamixel_hardware_interface`
//! in current-based position mode, as `robot` does.

use super::Scene;
use crate::servo::units;
use std::fmt::Write;

/// A solid capsule's mass properties about its centre, its axis along y: a cylinder of
/// length `h` and radius `r` with a hemisphere at each end, mass `m` at uniform density.
/// Returns (I_xx = I_zz, I_yy), kg·m².
pub fn capsule_inertia(m: f64, h: f64, r: f64) -> (f64, f64) {
    use std::f64::consts::PI;
    let v_cyl = PI * r * r * h;
    let v_caps = 4.0 / 3.0 * PI * r.powi(3);
    let m_cyl = m * v_cyl / (v_cyl + v_caps);
    let m_caps = m - m_cyl;
    let axial = m_cyl * r * r / 2.0 + m_caps * 2.0 * r * r / 5.0;
    // The two hemispheres about the capsule's centre (parallel axis from each one's own
    // centre of mass, 3r/8 from its flat face).
    let transverse = m_cyl * (h * h / 12.0 + r * r / 4.0)
        + m_caps * (2.0 * r * r / 5.0 + h * h / 4.0 + 3.0 * h * r / 8.0);
    (transverse, axial)
}

/// The serial port `pipesnake urdf` names in the `ros2_control` block when none is given
/// (and the URDF a recording carries on `/robot_description`).
pub const DEFAULT_PORT: &str = "/tmp/pipesnake-bus";

/// The name of link k, head first: `link00` … `link24` — the URDF's links and the
/// recordings' frames (one naming across the URDF, the recordings, the CSV and the viewer).
pub fn link_name(k: usize) -> String {
    format!("link{k:02}")
}

/// The name of joint j: `j00_pitch`, `j01_yaw`, … (the URDF's joints, the recordings' joint
/// states and the column prefixes of `timeseries.csv`).
pub fn joint_name(j: usize) -> String {
    let kind = if super::Robot::is_pitch(j) {
        "pitch"
    } else {
        "yaw"
    };
    format!("j{j:02}_{kind}")
}

/// The lengths of the links head to tail, m (end links, then the joint spacing).
fn link_lengths(scene: &Scene) -> Vec<f64> {
    let r = &scene.robot;
    (0..r.links())
        .map(|k| {
            if k == 0 || k + 1 == r.links() {
                r.end_link_m
            } else {
                r.link_spacing_m
            }
        })
        .collect()
}

impl Scene {
    /// The robot as URDF text, its `ros2_control` block on the serial port `port`.
    pub fn urdf(&self, port: &str) -> String {
        let r = &self.robot;
        let rho = r.radius_m;
        let m = r.link_mass_kg();
        let lens = link_lengths(self);
        let velocity = units::units_to_radps(130);
        let friction = self.servo.friction;
        let mut u = String::new();
        let _ = writeln!(u, "<?xml version=\"1.0\"?>");
        let _ = writeln!(
            u,
            "<!-- The snake robot of pipesnake's scene (Wang & Kamegawa 2022): {} links, {} joints; written by `pipesnake urdf`. -->",
            r.links(),
            r.joints()
        );
        let _ = writeln!(u, "<robot name=\"pipesnake\">");
        for (k, &len) in lens.iter().enumerate() {
            let (ixx, iyy) = capsule_inertia(m, len, rho);
            let c = len / 2.0;
            let _ = writeln!(u, "  <link name=\"{}\">", link_name(k));
            let _ = writeln!(
                u,
                "    <inertial>\n      <origin xyz=\"0 {c} 0\" rpy=\"0 0 0\"/>\n      <mass value=\"{m}\"/>\n      <inertia ixx=\"{ixx:e}\" ixy=\"0\" ixz=\"0\" iyy=\"{iyy:e}\" iyz=\"0\" izz=\"{ixx:e}\"/>\n    </inertial>"
            );
            // A cylinder's axis is its z: turned a quarter about x onto y.
            let cylinder = format!(
                "      <origin xyz=\"0 {c} 0\" rpy=\"1.5707963267948966 0 0\"/>\n      <geometry><cylinder radius=\"{rho}\" length=\"{len}\"/></geometry>"
            );
            let _ = writeln!(u, "    <visual>\n{cylinder}\n    </visual>");
            let _ = writeln!(u, "    <collision>\n{cylinder}\n    </collision>");
            for y in [0.0, len] {
                let _ = writeln!(
                    u,
                    "    <collision>\n      <origin xyz=\"0 {y} 0\" rpy=\"0 0 0\"/>\n      <geometry><sphere radius=\"{rho}\"/></geometry>\n    </collision>"
                );
            }
            let _ = writeln!(u, "  </link>");
        }
        for (j, &len) in lens.iter().enumerate().take(r.joints()) {
            let axis = if super::Robot::is_pitch(j) {
                "1 0 0"
            } else {
                "0 0 1"
            };
            let _ = writeln!(
                u,
                "  <joint name=\"{}\" type=\"revolute\">\n    <parent link=\"{}\"/>\n    <child link=\"{}\"/>\n    <origin xyz=\"0 {} 0\" rpy=\"0 0 0\"/>\n    <axis xyz=\"{axis}\"/>\n    <limit lower=\"{}\" upper=\"{}\" effort=\"{}\" velocity=\"{velocity}\"/>\n    <dynamics damping=\"{}\" friction=\"{}\"/>\n  </joint>",
                joint_name(j),
                link_name(j),
                link_name(j + 1),
                len,
                -r.theta_max_rad,
                r.theta_max_rad,
                r.tau_max_nm,
                friction.viscous_nms_per_rad,
                friction.coulomb_nm,
            );
        }
        self.write_ros2_control(&mut u, port);
        let _ = writeln!(u, "</robot>");
        u
    }

    fn write_ros2_control(&self, u: &mut String, port: &str) {
        let n = self.robot.joints();
        let identity: Vec<String> = (0..n * n)
            .map(|k| if k / n == k % n { "1" } else { "0" }.to_string())
            .collect();
        let identity = identity.join(", ");
        let _ = writeln!(
            u,
            "  <ros2_control name=\"pipesnake\" type=\"system\">\n    <hardware>\n      <plugin>dynamixel_hardware_interface/DynamixelHardwareInterface</plugin>\n      <param name=\"port_name\">{port}</param>\n      <param name=\"baud_rate\">1000000</param>\n      <param name=\"error_timeout_ms\">500</param>\n      <param name=\"number_of_joints\">{n}</param>\n      <param name=\"number_of_transmissions\">{n}</param>\n      <param name=\"transmission_to_joint_matrix\">{identity}</param>\n      <param name=\"joint_to_transmission_matrix\">{identity}</param>\n    </hardware>"
        );
        for j in 0..n {
            let _ = writeln!(
                u,
                "    <joint name=\"{}\">\n      <command_interface name=\"position\"/>\n      <command_interface name=\"effort\"/>\n      <state_interface name=\"position\"/>\n      <state_interface name=\"velocity\"/>\n      <state_interface name=\"effort\"/>\n    </joint>",
                joint_name(j)
            );
        }
        for j in 0..n {
            let _ = writeln!(
                u,
                "    <gpio name=\"dxl{}\">\n      <param name=\"type\">dxl</param>\n      <param name=\"ID\">{}</param>\n      <command_interface name=\"Goal Position\"/>\n      <command_interface name=\"Goal Current\"/>\n      <state_interface name=\"Present Position\"/>\n      <state_interface name=\"Present Velocity\"/>\n      <state_interface name=\"Present Current\"/>\n      <param name=\"Operating Mode\">5</param>\n      <param name=\"Return Delay Time\">0</param>\n    </gpio>",
                j + 1,
                j + 1
            );
        }
        let _ = writeln!(u, "  </ros2_control>");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_capsule_without_length_is_a_sphere_and_without_radius_a_rod() {
        // By hand: a solid sphere 2/5 m r², a thin rod m h²/12 about its middle.
        let (t, a) = capsule_inertia(2.0, 0.0, 0.1);
        assert!((t - 0.4 * 2.0 * 0.01).abs() < 1e-15 && (a - t).abs() < 1e-15);
        let (t, a) = capsule_inertia(2.0, 0.3, 1e-9);
        assert!((t - 2.0 * 0.09 / 12.0).abs() < 1e-9 && a < 1e-15);
    }

    #[test]
    fn joint_names_are_the_timeseries_columns() {
        assert_eq!(joint_name(0), "j00_pitch");
        assert_eq!(joint_name(23), "j23_yaw");
    }
}
