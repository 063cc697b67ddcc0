//! Parsing with field paths, validation, and dotted-path overrides.

use super::{Amplitude, Scene, SpatialFrequency};

/// A scene that cannot be used. Every variant names the file; parse and validation errors
/// name the field path (`rack.gap_m`) too. Displayed as one line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SceneError {
    #[error("{file}: cannot read: {reason}")]
    /// The file cannot be read.
    Io {
        /// The file.
        file: String,
        /// Why.
        reason: String,
    },
    #[error("{file}: {}{reason}", if path.is_empty() { String::new() } else { format!("{path}: ") })]
    /// The file is not valid RON for a scene.
    Parse {
        /// The file.
        file: String,
        /// The field's path (`rack.gap_m`), empty when the error is not in a field.
        path: String,
        /// What is wrong.
        reason: String,
    },
    #[error("{file}: {path}: {reason}")]
    /// A field's value is out of its range.
    Invalid {
        /// The file (or `--set`).
        file: String,
        /// The field's path.
        path: String,
        /// What is wrong.
        reason: String,
    },
}

impl SceneError {
    /// The field path at fault ("" when the error is not about one field).
    pub fn field(&self) -> &str {
        match self {
            SceneError::Io { .. } => "",
            SceneError::Parse { path, .. } | SceneError::Invalid { path, .. } => path,
        }
    }
}

/// Parses RON text into a scene, tracking the field path of the first error.
pub(super) fn parse(text: &str, file: &str) -> Result<Scene, SceneError> {
    let parse_err = |path: String, reason: String| SceneError::Parse {
        file: file.to_string(),
        path,
        reason,
    };
    if text.trim().is_empty() {
        return Err(parse_err(
            String::new(),
            "empty scene file (write `()` for all defaults)".into(),
        ));
    }
    let mut de = ron::de::Deserializer::from_str(text)
        .map_err(|e| parse_err(String::new(), format!("at {}: {}", e.position, e.code)))?;
    let scene: Scene = match serde_path_to_error::deserialize(&mut de) {
        Ok(s) => s,
        Err(e) => {
            let path = e.path().to_string();
            let path = path
                .split('.')
                .filter(|p| *p != "?" && !p.is_empty())
                .collect::<Vec<_>>()
                .join(".");
            let inner = e.into_inner();
            let span = de.span_error(inner.clone());
            if let Some(number) = fraction_at(text, span.position.line, span.position.col) {
                return Err(parse_err(
                    path,
                    format!(
                        "at {}: a whole number is expected here, got {number}",
                        span.position
                    ),
                ));
            }
            return Err(parse_err(path, format!("at {}: {}", span.position, inner)));
        }
    };
    de.end().map_err(|e| {
        let span = de.span_error(e.clone());
        parse_err(
            String::new(),
            format!(
                "at {}: unexpected text after the scene: {}",
                span.position, e
            ),
        )
    })?;
    Ok(scene)
}

/// The number ending in a fraction at `line`:`col` (1-based, where RON stopped), as
/// `pipes: 10.5` stops at `.5` once `10` is read for a whole-number field; `None` where the
/// text there is no such number.
fn fraction_at(text: &str, line: usize, col: usize) -> Option<String> {
    let l = text.lines().nth(line.checked_sub(1)?)?;
    let chars: Vec<char> = l.chars().collect();
    let at = col.checked_sub(1)?;
    if chars.get(at) != Some(&'.') || !chars.get(at + 1).is_some_and(char::is_ascii_digit) {
        return None;
    }
    let start = (0..at)
        .rev()
        .take_while(|&i| chars[i].is_ascii_digit() || chars[i] == '-')
        .last()?;
    let end = (at + 1..chars.len())
        .take_while(|&i| chars[i].is_ascii_digit())
        .last()?;
    Some(chars[start..=end].iter().collect())
}

struct Checker<'a> {
    file: &'a str,
}

impl Checker<'_> {
    fn fail(&self, path: &str, reason: impl Into<String>) -> SceneError {
        SceneError::Invalid {
            file: self.file.to_string(),
            path: path.to_string(),
            reason: reason.into(),
        }
    }
    fn finite(&self, path: &str, v: f64) -> Result<(), SceneError> {
        if v.is_finite() {
            Ok(())
        } else {
            Err(self.fail(path, format!("must be a finite number, got {v}")))
        }
    }
    fn positive(&self, path: &str, v: f64) -> Result<(), SceneError> {
        self.finite(path, v)?;
        if v > 0.0 {
            Ok(())
        } else {
            Err(self.fail(path, format!("must be greater than zero, got {v}")))
        }
    }
    fn non_negative(&self, path: &str, v: f64) -> Result<(), SceneError> {
        self.finite(path, v)?;
        if v >= 0.0 {
            Ok(())
        } else {
            Err(self.fail(path, format!("must not be negative, got {v}")))
        }
    }
    fn whole(&self, path: &str, v: usize) -> Result<(), SceneError> {
        let (_, lo, hi, what) = WHOLE_FIELDS
            .iter()
            .find(|(p, ..)| *p == path)
            .copied()
            .unwrap_or((path, 0, u64::MAX, ""));
        if (lo..=hi).contains(&(v as u64)) {
            Ok(())
        } else {
            Err(self.fail(
                path,
                format!("must be a whole number from {lo} to {hi} ({what}), got {v}"),
            ))
        }
    }
    fn within(&self, path: &str, v: f64, lo: f64, hi: f64) -> Result<(), SceneError> {
        self.finite(path, v)?;
        if (lo..=hi).contains(&v) {
            Ok(())
        } else {
            Err(self.fail(path, format!("must be in [{lo}, {hi}], got {v}")))
        }
    }
}

/// Every rule a scene must satisfy; the first broken one is reported.
pub(super) fn check(s: &Scene, file: &str) -> Result<(), SceneError> {
    let c = Checker { file };
    let r = &s.robot;
    c.whole("robot.n", r.n)?;
    c.positive("robot.link_spacing_m", r.link_spacing_m)?;
    c.positive("robot.radius_m", r.radius_m)?;
    c.positive("robot.mass_kg", r.mass_kg)?;
    c.positive("robot.theta_max_rad", r.theta_max_rad)?;
    if r.theta_max_rad > std::f64::consts::PI {
        return Err(c.fail(
            "robot.theta_max_rad",
            format!("must not exceed π, got {}", r.theta_max_rad),
        ));
    }
    c.positive("robot.tau_max_nm", r.tau_max_nm)?;
    c.positive("robot.end_link_m", r.end_link_m)?;

    let k = &s.rack;
    c.whole("rack.pipes", k.pipes)?;
    c.positive("rack.pipe_radius_m", k.pipe_radius_m)?;
    c.positive("rack.gap_m", k.gap_m)?;
    c.positive("rack.movable_height_m", k.movable_height_m)?;
    c.positive("rack.pipe_length_m", k.pipe_length_m)?;
    c.non_negative("rack.bottom_z_m", k.bottom_z_m)?;
    if 2.0 * r.radius_m >= k.gap_m {
        return Err(c.fail(
            "robot.radius_m",
            format!(
                "a robot {:.1} mm thick does not fit the {:.1} mm gap between pipes (rack.gap_m)",
                2000.0 * r.radius_m,
                1000.0 * k.gap_m
            ),
        ));
    }
    if k.pipe_length_m < 4.0 * r.radius_m {
        return Err(c.fail(
            "rack.pipe_length_m",
            "pipes must be at least twice as long as the robot is thick",
        ));
    }

    let g = &s.gait;
    if let SpatialFrequency::RadPerM(v) = g.spatial_frequency {
        c.positive("gait.spatial_frequency", v)?;
    }
    if let Amplitude::Rad(v) = g.amplitude {
        c.non_negative("gait.amplitude", v)?;
        if v > r.theta_max_rad {
            return Err(c.fail(
                "gait.amplitude",
                format!("{v} rad exceeds robot.theta_max_rad"),
            ));
        }
    }
    c.positive(
        "gait.temporal_frequency_rad_per_s",
        g.temporal_frequency_rad_per_s,
    )?;
    c.non_negative("gait.torque_amplitude_nm", g.torque_amplitude_nm)?;
    if g.torque_amplitude_nm > r.tau_max_nm {
        return Err(c.fail("gait.torque_amplitude_nm", "exceeds robot.tau_max_nm"));
    }
    c.non_negative("gait.clearance_m", g.clearance_m)?;
    c.non_negative("gait.settle_s", g.settle_s)?;
    c.non_negative("gait.ramp_s", g.ramp_s)?;

    let ct = &s.controller;
    c.within("controller.ratio_r", ct.ratio_r, 0.0, 1.0)?;
    c.non_negative("controller.impedance.inertia", ct.impedance.inertia)?;
    c.non_negative("controller.impedance.damping", ct.impedance.damping)?;
    c.non_negative("controller.impedance.stiffness", ct.impedance.stiffness)?;
    c.positive("controller.admittance.inertia", ct.admittance.inertia)?;
    c.non_negative("controller.admittance.damping", ct.admittance.damping)?;
    c.non_negative("controller.admittance.stiffness", ct.admittance.stiffness)?;
    c.non_negative("controller.friction.inertia", ct.friction.inertia)?;
    c.non_negative("controller.friction.damping", ct.friction.damping)?;
    c.non_negative("controller.friction.coulomb_nm", ct.friction.coulomb_nm)?;
    c.non_negative("controller.torque_deadband_nm", ct.torque_deadband_nm)?;
    c.non_negative("controller.angle_deadband_rad", ct.angle_deadband_rad)?;
    c.positive("controller.rate_hz", ct.rate_hz)?;
    c.positive("controller.accel_filter_hz", ct.accel_filter_hz)?;

    let sv = &s.servo;
    c.positive("servo.kp_nm_per_rad", sv.kp_nm_per_rad)?;
    c.non_negative("servo.kd_nms_per_rad", sv.kd_nms_per_rad)?;
    c.positive(
        "servo.position_mode_kp_nm_per_rad",
        sv.position_mode_kp_nm_per_rad,
    )?;
    c.non_negative(
        "servo.position_mode_kd_nms_per_rad",
        sv.position_mode_kd_nms_per_rad,
    )?;
    c.positive(
        "servo.torque_constant_nm_per_a",
        sv.torque_constant_nm_per_a,
    )?;
    c.within("servo.overload_fraction", sv.overload_fraction, 0.01, 1.0)?;
    c.positive("servo.overload_time_s", sv.overload_time_s)?;
    c.non_negative("servo.armature_kgm2", sv.armature_kgm2)?;
    let f = &sv.friction;
    for (name, v) in [
        ("coulomb_nm", f.coulomb_nm),
        ("viscous_nms_per_rad", f.viscous_nms_per_rad),
        ("stribeck_nm", f.stribeck_nm),
        ("load_motor", f.load_motor),
        ("load_external", f.load_external),
        ("load_motor_stribeck", f.load_motor_stribeck),
        ("load_external_stribeck", f.load_external_stribeck),
        ("load_motor_quadratic_per_nm", f.load_motor_quadratic_per_nm),
        (
            "load_external_quadratic_per_nm",
            f.load_external_quadratic_per_nm,
        ),
    ] {
        c.non_negative(&format!("servo.friction.{name}"), v)?;
    }
    c.positive(
        "servo.friction.stribeck_velocity_rad_per_s",
        f.stribeck_velocity_rad_per_s,
    )?;
    c.positive("servo.friction.stribeck_exponent", f.stribeck_exponent)?;
    c.positive("servo.supply_voltage_v", sv.supply_voltage_v)?;
    c.positive("servo.resistance_ohm", sv.resistance_ohm)?;
    c.non_negative("servo.back_emf_v_s_per_rad", sv.back_emf_v_s_per_rad)?;
    c.within("servo.pwm_limit", sv.pwm_limit, 0.01, 1.0)?;

    let sm = &s.sim;
    c.within("sim.physics_hz", sm.physics_hz, 50.0, 20000.0)?;
    c.whole("sim.solver_iterations", sm.solver_iterations)?;
    c.whole("sim.pgs_iterations", sm.pgs_iterations)?;
    if ct.rate_hz > sm.physics_hz {
        return Err(c.fail("controller.rate_hz", "must not exceed sim.physics_hz"));
    }
    c.positive(
        "sim.gear_stiffness_nm_per_rad",
        sm.gear_stiffness_nm_per_rad,
    )?;
    c.within("sim.gear_backlash_rad", sm.gear_backlash_rad, 0.0, 0.1)?;
    if sm.joints == super::JointKind::Rotor
        && s.servo.model == super::ServoModel::Geared
        && s.servo.armature_kgm2 <= 0.0
    {
        return Err(c.fail(
            "servo.armature_kgm2",
            "sim.joints: Rotor integrates the rotor's inertia and needs an armature above 0 (use Impulse or Multibody for none)",
        ));
    }
    c.within("sim.friction", sm.friction, 0.0, 10.0)?;
    let bus = &s.bus;
    super::bus::check_baud(bus.baud).map_err(|why| c.fail("bus.baud", why.to_string()))?;
    if bus.return_delay_time > 254 {
        return Err(c.fail(
            "bus.return_delay_time",
            format!(
                "{} is not a Return Delay Time: 0 to 254 (2 µs units; factory 250)",
                bus.return_delay_time
            ),
        ));
    }
    c.within("bus.latency_timer_ms", bus.latency_timer_ms, 0.0, 255.0)?;
    c.positive("sim.contact_hz", sm.contact_hz)?;
    c.non_negative("sim.skin_stiffness_npm", sm.skin_stiffness_npm)?;
    c.non_negative("sim.skin_damping_nspm", sm.skin_damping_nspm)?;
    c.positive("sim.time_limit_s", sm.time_limit_s)?;
    c.non_negative("sim.gravity_mps2", sm.gravity_mps2)?;
    c.positive("sim.max_penetration_m", sm.max_penetration_m)?;
    c.positive("sim.max_joint_gap_m", sm.max_joint_gap_m)?;

    let rz = &s.randomize;
    c.non_negative("randomize.placement_m", rz.placement_m)?;
    c.non_negative("randomize.phase_rad", rz.phase_rad)?;
    c.non_negative("randomize.friction", rz.friction)?;
    if sm.friction - rz.friction < 0.0 {
        return Err(c.fail(
            "randomize.friction",
            "would draw a negative friction (exceeds sim.friction)",
        ));
    }
    c.non_negative("randomize.position_noise_rad", rz.position_noise_rad)?;
    c.non_negative("randomize.torque_noise_nm", rz.torque_noise_nm)?;
    c.within("randomize.servo_spread", rz.servo_spread, 0.0, 0.5)?;
    c.within("randomize.actuator_spread", rz.actuator_spread, 0.0, 0.9)?;
    c.non_negative("randomize.pipe_position_m", rz.pipe_position_m)?;
    if rz.pipe_position_m * 2.0 >= s.gap_clearance_m() {
        return Err(c.fail(
            "randomize.pipe_position_m",
            "pipe errors as large as the robot's clearance",
        ));
    }
    Ok(())
}

/// Parses an override value: a number, `true`/`false`, a bare variant name (`Woven`) or a
/// variant with one number (`RadPerM(14.2)`).
fn parse_value(text: &str) -> Option<serde_json::Value> {
    let t = text.trim();
    if t.is_empty() {
        return None;
    }
    if let Ok(v) = serde_json::from_str::<serde_json::Value>(t)
        && (v.is_number() || v.is_boolean())
    {
        return Some(v);
    }
    let is_ident = |s: &str| {
        s.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
            && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
    };
    if is_ident(t) {
        return Some(serde_json::Value::String(t.to_string()));
    }
    let (name, rest) = t.split_once('(')?;
    let inner = rest.strip_suffix(')')?;
    let num: serde_json::Value = serde_json::from_str(inner.trim()).ok()?;
    if is_ident(name.trim()) && num.is_number() {
        let mut m = serde_json::Map::new();
        m.insert(name.trim().to_string(), num);
        return Some(serde_json::Value::Object(m));
    }
    None
}

/// The whole-number fields, their ranges and what they count: `check` enforces them and
/// `--set` names them in its message.
pub(super) const WHOLE_FIELDS: [(&str, u64, u64, &str); 4] = [
    ("robot.n", 1, 64, "pitch joints"),
    ("rack.pipes", 2, 100, "pipes"),
    ("sim.solver_iterations", 1, 64, "substeps"),
    ("sim.pgs_iterations", 1, 64, "PGS iterations"),
];

/// The unit a scene field's name ends in (the scene's SI naming: `_m`, `_nm`, `_hz`, …).
pub fn field_unit(field: &str) -> Option<&'static str> {
    const UNITS: [(&str, &str); 20] = [
        ("_nms_per_rad", "N·m·s/rad"),
        ("_nm_per_rad", "N·m/rad"),
        ("_nm_per_a", "N·m/A"),
        ("_v_s_per_rad", "V·s/rad"),
        ("_rad_per_s", "rad/s"),
        ("_kgm2", "kg·m²"),
        ("_mps2", "m/s²"),
        ("_nspm", "N·s/m"),
        ("_npm", "N/m"),
        ("_mps", "m/s"),
        ("_ohm", "Ω"),
        ("_rad", "rad"),
        ("_deg", "°"),
        ("_kg", "kg"),
        ("_nm", "N·m"),
        ("_hz", "Hz"),
        ("_ms", "ms"),
        ("_m", "m"),
        ("_s", "s"),
        ("_v", "V"),
    ];
    let last = field.rsplit('.').next().unwrap_or(field);
    UNITS
        .iter()
        .find(|(suffix, _)| last.ends_with(suffix))
        .map(|(_, u)| *u)
}

/// What a valid value of the field at `path` (now `old`) looks like, for a `--set` that
/// gave `value`.
fn expected(path: &str, old: &serde_json::Value, value: &str) -> String {
    match old {
        serde_json::Value::Number(n) if n.is_u64() => {
            match WHOLE_FIELDS.iter().find(|(p, ..)| *p == path) {
                Some((_, lo, hi, what)) => {
                    format!("must be a whole number from {lo} to {hi} ({what}), got `{value}`")
                }
                None => format!("must be a whole number, 0 or more, got `{value}`"),
            }
        }
        serde_json::Value::Number(n) => format!(
            "`{value}` is not a number; give a number{} (now {n}, e.g. --set {path}={n})",
            field_unit(path).map_or(String::new(), |u| format!(" in {u}"))
        ),
        serde_json::Value::Bool(b) => format!("`{value}` is not true or false (now {b})"),
        _ => format!("cannot read `{value}` as a value"),
    }
}

/// The variant names serde lists in an unknown-variant error (`unknown variant `x`,
/// expected one of `A`, `B``, or `` expected `A` or `B` ``).
fn variant_names(msg: &str) -> Vec<String> {
    let Some((_, after)) = msg.split_once("expected") else {
        return Vec::new();
    };
    if !msg.contains("unknown variant") {
        return Vec::new();
    }
    after
        .split('`')
        .skip(1)
        .step_by(2)
        .map(String::from)
        .collect()
}

/// The variant name a `--set` value gives: a bare name or the key of `Name(value)`.
fn variant_of(v: &serde_json::Value) -> Option<String> {
    match v {
        serde_json::Value::String(s) => Some(s.clone()),
        serde_json::Value::Object(m) if m.len() == 1 => m.keys().next().cloned(),
        _ => None,
    }
}

/// The node at a dotted path.
fn node_at<'a>(tree: &'a mut serde_json::Value, path: &str) -> Option<&'a mut serde_json::Value> {
    let mut node = tree;
    for part in path.split('.') {
        node = node.as_object_mut()?.get_mut(part)?;
    }
    Some(node)
}

/// Renames the variant of a `--set` value to `name`.
fn rename_variant(v: &mut serde_json::Value, name: &str) {
    match v {
        serde_json::Value::String(s) => *s = name.to_string(),
        serde_json::Value::Object(m) => {
            if let Some(k) = m.keys().next().cloned()
                && let Some(inner) = m.remove(&k)
            {
                m.insert(name.to_string(), inner);
            }
        }
        _ => {}
    }
}

pub(super) fn set_field(
    scene: &mut Scene,
    path: &str,
    value: &str,
    file: &str,
) -> Result<(), SceneError> {
    set_fields(scene, &[(path, value)], file)
}

/// Sets several fields in order, each checked against its own field's type and range, then
/// checks the whole scene once: fields that only hold together (an armature of 0 with
/// multibody joints) are accepted in any order. The scene is unchanged when one is refused.
pub(super) fn set_fields(
    scene: &mut Scene,
    fields: &[(&str, &str)],
    file: &str,
) -> Result<(), SceneError> {
    let mut updated = scene.clone();
    for (path, value) in fields {
        set_field_unvalidated(&mut updated, path, value, file)?;
    }
    updated.validate(file)?;
    *scene = updated;
    Ok(())
}

/// [`set_field`] without the whole scene's check at the end.
fn set_field_unvalidated(
    scene: &mut Scene,
    path: &str,
    value: &str,
    file: &str,
) -> Result<(), SceneError> {
    let invalid = |reason: String| SceneError::Invalid {
        file: file.to_string(),
        path: path.to_string(),
        reason,
    };
    if path == "servo.bam_params" {
        // A file path (relative to the working directory), not a value.
        let mut updated = scene.clone();
        updated.apply_bam_params(std::path::Path::new(value.trim()), file)?;
        *scene = updated;
        return Ok(());
    }
    let mut tree = serde_json::to_value(&*scene).map_err(|e| invalid(e.to_string()))?;
    let mut node = &mut tree;
    for part in path.split('.') {
        node = node
            .as_object_mut()
            .and_then(|m| m.get_mut(part))
            .ok_or_else(|| invalid("unknown field".into()))?;
    }
    if node.is_object()
        && !node.as_object().is_some_and(|m| {
            m.len() == 1
                && m.keys()
                    .all(|k| k.chars().next().is_some_and(|c| c.is_ascii_uppercase()))
        })
    {
        return Err(invalid(
            "is a section, not a value: name one of its fields".into(),
        ));
    }
    let old = node.clone();
    let v = parse_value(value).ok_or_else(|| invalid(expected(path, &old, value)))?;
    *node = match (&old, &v) {
        // Whole-number fields: a float that is whole is accepted (`rack.pipes=10.0`);
        // anything else gets the field's range.
        (serde_json::Value::Number(n), serde_json::Value::Number(new)) if n.is_u64() => {
            match new.as_f64() {
                Some(f) if f >= 0.0 && f.fract() == 0.0 && f < 1e15 => {
                    serde_json::Value::from(f as u64)
                }
                _ => return Err(invalid(expected(path, &old, value))),
            }
        }
        (serde_json::Value::Number(_), serde_json::Value::Number(_)) => v.clone(),
        (serde_json::Value::Number(_), _) => return Err(invalid(expected(path, &old, value))),
        _ => v.clone(),
    };
    let updated: Scene = match serde_path_to_error::deserialize::<_, Scene>(tree.clone()) {
        Ok(s) => s,
        Err(e) => {
            // A variant named in another case (`woven` for `Woven`): the variant whose
            // name matches without regard to case, or the list of names.
            let msg = e.into_inner().to_string();
            let names = variant_names(&msg);
            let given = variant_of(&v);
            match names
                .iter()
                .find(|n| given.as_deref().is_some_and(|g| n.eq_ignore_ascii_case(g)))
            {
                Some(name) => {
                    if let Some(node) = node_at(&mut tree, path) {
                        rename_variant(node, name);
                    }
                    serde_path_to_error::deserialize(tree)
                        .map_err(|e| invalid(e.into_inner().to_string()))?
                }
                None if !names.is_empty() => {
                    return Err(invalid(format!(
                        "`{value}` is not one of {} (any case)",
                        names.join(", ")
                    )));
                }
                None => return Err(invalid(msg)),
            }
        }
    };
    *scene = updated;
    Ok(())
}
