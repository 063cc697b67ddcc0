//! `pipesnake scene show`: a scene and the gait quantities derived from it.

use super::{Direction, Gait, amplitude_eq2, course};
use crate::scene::{PAPER_TRAVEL_M, Scene, TABLE2_LENGTH_M};
use std::path::Path;

/// A scene with what follows from it (`pipesnake scene show`): its resolved parameters,
/// the derived quantities of the gait (woven backbone, course, wave and no-slip speeds), and
/// the resolved scene as RON.
pub struct SceneSummary<'a> {
    scene: &'a Scene,
    file: Option<&'a Path>,
    /// What the bus makes of the loop, in words (the caller's: the timing is the bus
    /// layer's), printed after the bus's settings.
    pub bus_timing: Option<String>,
}

impl<'a> SceneSummary<'a> {
    /// The summary of `scene`, loaded from `file` (None: the paper's).
    pub fn new(scene: &'a Scene, file: Option<&'a Path>) -> Self {
        Self {
            scene,
            file,
            bus_timing: None,
        }
    }
}

impl std::fmt::Display for SceneSummary<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text())
    }
}

impl SceneSummary<'_> {
    fn text(&self) -> String {
        let (scene, file) = (self.scene, self.file);
        let name = file.map_or("(the paper's scene)".to_string(), |p| {
            p.display().to_string()
        });
        let up = course(scene, Direction::Up);
        let g = Gait::new(scene, Direction::Up, 0.0, 0.0);
        let b = g.backbone();
        let r = &scene.robot;
        let k = &scene.rack;
        let mut s = format!("scene {name}\n\n");
        s += &format!(
            "robot: n = {} ({} joints, {} links), δs = {:.1} mm, r_r = {:.2} mm, m = {} kg\n",
            r.n,
            r.joints(),
            r.links(),
            r.link_spacing_m * 1e3,
            r.radius_m * 1e3,
            r.mass_kg
        );
        s += &format!(
            "       θ_max = {} rad, τ_max = {} N·m, L = {:.3} m (Table 2 prints {} m)\n",
            r.theta_max_rad,
            r.tau_max_nm,
            r.length_m(),
            TABLE2_LENGTH_M
        );
        s += &format!(
            "rack:  p = {}, r_p = {:.2} mm, d_p = {:.1} mm, pitch 2r_p + d_p = {:.1} mm, w_p = {} m\n",
            k.pipes,
            k.pipe_radius_m * 1e3,
            k.gap_m * 1e3,
            k.pitch_m() * 1e3,
            k.movable_height_m
        );
        s += &format!(
            "       clearance between robot and pipes when centred: {:.1} mm each side\n",
            scene.gap_clearance_m() * 500.0
        );
        s += &format!(
            "gait:  shape {:?}, ω_η = {} rad/s, A_τ = {} N·m\n",
            scene.gait.shape,
            scene.gait.temporal_frequency_rad_per_s,
            scene.gait.torque_amplitude_nm
        );
        s += &format!(
            "       Eq. 2 A_θ = r_p + r_r = {:.4} (used as {:.4} rad by the Paper shape)\n",
            amplitude_eq2(k.pipe_radius_m, r.radius_m),
            scene.amplitude_rad()
        );
        s += &format!(
            "       Eq. 3 ω_λ = π/(2r_p + d_p) = {:.2} rad/m; Table 3 ω_λ = 15.58 rad/m; in use {:.2} rad/m ({:?})\n",
            scene.eq3_omega_lambda_rad_per_m(),
            scene.omega_lambda_rad_per_m(),
            scene.gait.spatial_frequency
        );
        s += &format!(
            "       wave speed ω_η/ω_λ = {:.4} m/s\n",
            scene.wave_speed_mps()
        );
        s += &format!(
            "woven: arc radius ρ = {:.2} mm, tangent points at α = {:.1}°, body per two pipes S = {:.3} m\n",
            b.rho * 1e3,
            b.alpha.to_degrees(),
            b.period()
        );
        s += &format!(
            "       no-slip vertical speed ω_η·2s/2π = {:.4} m/s\n",
            scene.gait.temporal_frequency_rad_per_s * 2.0 * k.pitch_m()
                / (2.0 * std::f64::consts::PI)
        );
        s += &format!(
            "course: head travel {:.3} m from the bottom to the top pipe (the paper reports {PAPER_TRAVEL_M} m)\n",
            up.travel_m
        );
        s += &format!(
            "controller: r = {}, M/B/K = {}/{}/{}, M_d/B_d/K_d = {}/{}/{}, I/G/T_f0 = {}/{}/{}, deadbands {} N·m, {} rad, {} Hz\n",
            scene.controller.ratio_r,
            scene.controller.impedance.inertia,
            scene.controller.impedance.damping,
            scene.controller.impedance.stiffness,
            scene.controller.admittance.inertia,
            scene.controller.admittance.damping,
            scene.controller.admittance.stiffness,
            scene.controller.friction.inertia,
            scene.controller.friction.damping,
            scene.controller.friction.coulomb_nm,
            scene.controller.torque_deadband_nm,
            scene.controller.angle_deadband_rad,
            scene.controller.rate_hz
        );
        let basis = scene.torque_basis();
        s += &format!(
            "servo: {:?} {:?}; mode 5 kp = {} N·m/rad (register {}), kd = {} N·m·s/rad (register {}); mode 3 kp = {:.2} N·m/rad (register {}), kd = {} N·m·s/rad (register {})\n",
            scene.servo.model,
            scene.servo.family,
            scene.servo.kp_nm_per_rad,
            basis.kp_to_register(scene.servo.kp_nm_per_rad),
            scene.servo.kd_nms_per_rad,
            basis.kd_to_register(scene.servo.kd_nms_per_rad),
            scene.servo.position_mode_kp_nm_per_rad,
            basis.kp_to_register(scene.servo.position_mode_kp_nm_per_rad),
            scene.servo.position_mode_kd_nms_per_rad,
            basis.kd_to_register(scene.servo.position_mode_kd_nms_per_rad),
        );
        s += &format!(
            "       registers on one torque basis: full PWM at stall k_t·V/R = {:.3} N·m, kt = {:.4} N·m/A (Current Limit {} for τ_max)\n",
            basis.stall_torque_nm,
            scene.servo.torque_constant_nm_per_a,
            basis.current_units(r.tau_max_nm)
        );
        s += &format!(
            "       overload: ≥ {:.0} % of τ_max for > {} s\n",
            scene.servo.overload_fraction * 100.0,
            scene.servo.overload_time_s
        );
        s += &format!(
            "sim:   {} Hz physics, {:?} joints, {} substep{} × {} PGS iterations, μ = {}, pipe contacts {} Hz, time limit {} s\n",
            scene.sim.physics_hz,
            scene.sim.joints,
            scene.sim.solver_iterations,
            if scene.sim.solver_iterations == 1 {
                ""
            } else {
                "s"
            },
            scene.sim.pgs_iterations,
            scene.sim.friction,
            scene.sim.contact_hz,
            scene.sim.time_limit_s
        );
        let b = &scene.bus;
        s += &format!(
            "bus:   {:?}, {} baud, Return Delay Time {} ({} µs), latency timer {} ms, {:?} / {:?}{}\n",
            b.model,
            b.baud,
            b.return_delay_time,
            b.return_delay_time * 2,
            b.latency_timer_ms,
            b.read,
            b.write,
            if b.strict_period {
                ", strict period"
            } else {
                ""
            }
        );
        if let Some(t) = &self.bus_timing {
            s += &format!("       {t}\n");
        }
        s += "\nresolved scene (RON):\n";
        s += &scene.to_ron();
        s.push('\n');
        s
    }
}
