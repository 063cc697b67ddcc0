//! The time series every run writes: one [`Sample`] per control cycle, and its CSV.

use crate::control::JointTrace;

/// One row of the time series, at the control rate.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Time since the start, s.
    pub t: f64,
    /// The head link's centre, m (`NaN` where it is not known, as on the robot).
    pub head: [f64; 3],
    /// Per joint: the nominal, goal and actual angle and torque (Figures 7–10).
    pub joints: Vec<JointTrace>,
}

impl Sample {
    /// The CSV header of a time series: time, head position, and per joint the nominal, goal
    /// and actual angle, and the nominal, goal and input torque (`pipesnake run --out`, the
    /// robot's log).
    pub fn csv_header(joints: usize) -> String {
        let mut out = String::from("t_s,head_x_m,head_y_m,head_z_m");
        for j in 0..joints {
            let name = crate::scene::urdf::joint_name(j);
            for col in [
                "nominal_angle_rad",
                "goal_angle_rad",
                "actual_angle_rad",
                "nominal_torque_nm",
                "goal_torque_nm",
                "input_torque_nm",
            ] {
                out += &format!(",{name}_{col}");
            }
        }
        out.push('\n');
        out
    }

    /// One CSV row (a head position that is not known, as on the robot, is written `NaN`).
    pub fn csv_row(&self) -> String {
        let mut out = format!(
            "{:.3},{:.5},{:.5},{:.5}",
            self.t, self.head[0], self.head[1], self.head[2]
        );
        for j in &self.joints {
            out += &format!(
                ",{:.5},{:.5},{:.5},{:.4},{:.4},{:.4}",
                j.nominal_angle,
                j.goal_angle,
                j.actual_angle,
                j.nominal_torque,
                j.goal_torque,
                j.input_torque
            );
        }
        out.push('\n');
        out
    }
}
