//! `pipesnake servo-fit`: a servo's parameters identified from real bench logs, as BAM
//! identifies them (its parameter set and bounds for each friction model, `bam/model.py` and
//! `bam/dynamixel/actuator.py`; the mean absolute replay error as the loss), by argmin's
//! particle swarm (bounded, global, derivative-free: BAM itself uses Optuna's CMA-ES). The
//! result is written as BAM's own params JSON, so BAM's `load_model` reads it.

use super::replay::{self, BamLog, LogError};
use crate::scene::{Family, Scene};
use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use argmin::solver::particleswarm::ParticleSwarm;
use rand::SeedableRng;
use rayon::prelude::*;

/// One fitted parameter: BAM's name and bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// BAM's name (`kt`, `friction_base`, …).
    pub name: &'static str,
    /// Lower bound.
    pub min: f64,
    /// Upper bound.
    pub max: f64,
}

const fn b(name: &'static str, min: f64, max: f64) -> Bound {
    Bound { name, min, max }
}

/// BAM's parameters of `model` (m1 … m6) on `family`, with BAM's bounds: the actuator's
/// k_t, R and armature (`XL330Actuator.initialize`; `MXActuator`'s for the MX-106), the
/// bench's `q_offset`, then the model's friction terms (`Model.set_actuator`).
pub fn parameters(family: Family, model: &str) -> Option<Vec<Bound>> {
    let (stribeck, load, directional, quadratic) = crate::scene::bam::model_flags(model)?;
    let mut v = match family {
        Family::Xl330M288 => vec![
            b("kt", 0.1, 3.0),
            b("R", 2.0, 5.0),
            b("armature", 0.0001, 0.05),
        ],
        Family::Mx106 => vec![
            b("kt", 1.0, 3.0),
            b("R", 1.0, 5.0),
            b("armature", 0.001, 0.05),
        ],
        _ => return None,
    };
    v.push(b("q_offset", -0.1, 0.1));
    v.push(b("friction_base", 0.0, 0.2));
    if stribeck {
        v.push(b("friction_stribeck", 0.0, 0.2));
    }
    if load {
        if directional {
            v.push(b("load_friction_motor", 0.0, 0.5));
            v.push(b("load_friction_external", 0.0, 0.5));
        } else {
            v.push(b("load_friction_base", 0.0, 0.5));
        }
        if stribeck {
            if directional {
                v.push(b("load_friction_motor_stribeck", 0.0, 1.0));
                v.push(b("load_friction_external_stribeck", 0.0, 1.0));
            } else {
                v.push(b("load_friction_stribeck", 0.0, 1.0));
            }
            if quadratic {
                v.push(b("load_friction_motor_quad", 0.0, 0.01));
                v.push(b("load_friction_external_quad", 0.0, 0.01));
            }
        }
    }
    if stribeck {
        v.push(b("dtheta_stribeck", 0.01, 5.0));
        v.push(b("alpha", 0.5, 10.0));
    }
    v.push(b("friction_viscous", 0.0, 1.0));
    Some(v)
}

/// The BAM params JSON of `values` (in the order of `bounds`), as BAM writes it: every
/// parameter by name, then `model` and `actuator`.
pub fn params_json(bounds: &[Bound], values: &[f64], model: &str, actuator: &str) -> String {
    let mut m = serde_json::Map::new();
    for (b, v) in bounds.iter().zip(values) {
        m.insert(b.name.into(), serde_json::json!(v));
    }
    m.insert("model".into(), model.into());
    m.insert("actuator".into(), actuator.into());
    serde_json::Value::Object(m).to_string()
}

/// Mean replay error of `values` over `logs`, rad; a parameter set the scene refuses is
/// infinitely bad.
pub fn loss(
    base: &Scene,
    logs: &[BamLog],
    bounds: &[Bound],
    values: &[f64],
    model: &str,
    actuator: &str,
) -> f64 {
    let text = params_json(bounds, values, model, actuator);
    let mut scene = base.clone();
    let Ok(q_offset) = replay::apply_bench_params(&mut scene, &text, "servo-fit", "servo-fit")
    else {
        return f64::INFINITY;
    };
    let errors: Vec<f64> = logs
        .par_iter()
        .map(|log| replay::replay(&scene, log, q_offset).map_or(f64::INFINITY, |r| r.mae_rad))
        .collect();
    let e = errors.iter().sum::<f64>() / errors.len().max(1) as f64;
    if e.is_finite() { e } else { f64::INFINITY }
}

/// What a fit found.
#[derive(Debug, Clone, PartialEq)]
pub struct Fitted {
    /// The parameters, in the order of `bounds`.
    pub values: Vec<f64>,
    /// Their names and bounds.
    pub bounds: Vec<Bound>,
    /// The mean replay error on the fitted logs, rad.
    pub loss_rad: f64,
    /// Evaluations of the loss.
    pub evaluations: u64,
}

/// A loss over bounded parameters, for argmin.
struct Problem<'a> {
    loss: &'a (dyn Fn(&[f64]) -> f64 + Sync),
    progress: &'a (dyn Fn() + Sync),
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, p: &Self::Param) -> Result<f64, argmin::core::Error> {
        (self.progress)();
        Ok((self.loss)(p))
    }
}

/// Minimises `loss` over the box `bounds` as `search` says: a particle swarm of `particles`
/// for `iterations` (global), seeded by `seed` (the same seed, the same result), then `polish` iterations of
/// Nelder–Mead from the swarm's best (local; each point clamped to the box), which walks
/// out of the swarm's early stall along the nearly degenerate directions (k_t against R) —
/// on the virtual bench's round trip the swarm alone stopped at 4× the known parameters'
/// error (docs/servo-replay.md). `progress` is called once per evaluation.
pub fn minimise(
    loss: &(dyn Fn(&[f64]) -> f64 + Sync),
    bounds: &[Bound],
    search: Search,
    progress: &(dyn Fn() + Sync),
) -> Result<(Vec<f64>, f64), String> {
    let Search {
        particles,
        iterations,
        polish,
        seed,
    } = search;
    let lo: Vec<f64> = bounds.iter().map(|b| b.min).collect();
    let hi: Vec<f64> = bounds.iter().map(|b| b.max).collect();
    let solver = ParticleSwarm::new((lo.clone(), hi.clone()), particles.max(2))
        .with_rng_generator(rand::rngs::StdRng::seed_from_u64(seed));
    let res = Executor::new(Problem { loss, progress }, solver)
        .configure(|s| s.max_iters(iterations))
        .run()
        .map_err(|e| e.to_string())?;
    let state = res.state();
    let best = state
        .get_best_param()
        .cloned()
        .ok_or_else(|| "the swarm found no point".to_string())?;
    let (mut x, mut cost) = (best.position, state.get_best_cost());
    if polish == 0 {
        return Ok((x, cost));
    }
    let clamp = |p: &[f64]| -> Vec<f64> {
        p.iter()
            .zip(lo.iter().zip(&hi))
            .map(|(v, (l, h))| v.clamp(*l, *h))
            .collect()
    };
    let boxed = |p: &[f64]| loss(&clamp(p));
    // The first simplex: the swarm's best and a step of 5 % of each range from it, inwards.
    let mut simplex = vec![x.clone()];
    for i in 0..x.len() {
        let step = 0.05 * (hi[i] - lo[i]);
        let mut v = x.clone();
        v[i] = if v[i] + step <= hi[i] {
            v[i] + step
        } else {
            v[i] - step
        };
        simplex.push(v);
    }
    let nm = NelderMead::new(simplex)
        .with_sd_tolerance(1e-9)
        .map_err(|e| e.to_string())?;
    let res = Executor::new(
        Problem {
            loss: &boxed,
            progress,
        },
        nm,
    )
    .configure(|s| s.max_iters(polish))
    .run()
    .map_err(|e| e.to_string())?;
    let state = res.state();
    if let Some(p) = state.get_best_param()
        && state.get_best_cost() < cost
    {
        x = clamp(p);
        cost = state.get_best_cost();
    }
    Ok((x, cost))
}

/// How long [`minimise`] searches: the swarm's particles and iterations, the polish's
/// iterations, the seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Search {
    /// Particles in the swarm.
    pub particles: usize,
    /// The swarm's iterations.
    pub iterations: u64,
    /// Nelder–Mead iterations after it.
    pub polish: u64,
    /// The swarm's seed.
    pub seed: u64,
}

/// Fits `model`'s parameters on `logs` (all of one family), as [`minimise`] does. Once
/// `stop` is set no more log is replayed (the search runs out on +∞ at once) and the result
/// is `None`.
pub fn fit(
    base: &Scene,
    logs: &[BamLog],
    model: &str,
    search: Search,
    progress: &(dyn Fn() + Sync),
    stop: &std::sync::atomic::AtomicBool,
) -> Result<Option<Fitted>, LogError> {
    let first = logs.first().ok_or_else(|| LogError::Io {
        file: "--logs".into(),
        reason: "no log to fit".into(),
    })?;
    let family = first.family;
    let actuator = first.motor.clone();
    if let Some(other) = logs.iter().find(|l| l.family != family) {
        return Err(LogError::Field {
            file: other.file.display().to_string(),
            field: "motor".into(),
            reason: format!("{} where the other logs are {actuator}", other.motor),
        });
    }
    let bounds = parameters(family, model).ok_or_else(|| LogError::Field {
        file: first.file.display().to_string(),
        field: "motor".into(),
        reason: format!("no BAM parameter set for {actuator} model {model}"),
    })?;
    let mut scene = base.clone();
    scene.servo.family = family;
    let evaluations = std::sync::atomic::AtomicU64::new(0);
    let l = |v: &[f64]| {
        if stop.load(std::sync::atomic::Ordering::Relaxed) {
            return f64::INFINITY;
        }
        loss(&scene, logs, &bounds, v, model, &actuator)
    };
    let counted = || {
        evaluations.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        progress();
    };
    let (values, loss_rad) =
        minimise(&l, &bounds, search, &counted).map_err(|reason| LogError::Io {
            file: "servo-fit".into(),
            reason,
        })?;
    if stop.load(std::sync::atomic::Ordering::Relaxed) {
        return Ok(None);
    }
    Ok(Some(Fitted {
        values,
        bounds,
        loss_rad,
        evaluations: evaluations.into_inner(),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The swarm finds a known optimum: a shifted, scaled bowl in 4 dimensions whose
    /// minimum (0 at (0.3, −1.2, 2.5, 0.01)) lies inside the box; the same seed gives the same
    /// point.
    #[test]
    fn the_swarm_finds_a_known_optimum() {
        let at = [0.3, -1.2, 2.5, 0.01];
        let bowl = |x: &[f64]| {
            x.iter()
                .zip(at)
                .enumerate()
                .map(|(i, (x, a))| (i as f64 + 1.0) * (x - a).powi(2))
                .sum::<f64>()
        };
        let bounds = [
            b("a", -1.0, 1.0),
            b("b", -2.0, 0.0),
            b("c", 0.0, 5.0),
            b("d", 0.0, 0.1),
        ];
        let search = Search {
            particles: 30,
            iterations: 200,
            polish: 0,
            seed: 7,
        };
        let (x, cost) = minimise(&bowl, &bounds, search, &|| {}).unwrap();
        for (x, a) in x.iter().zip(at) {
            assert!((x - a).abs() < 1e-3, "{x} vs {a}");
        }
        assert!(cost < 1e-6, "{cost}");
        let (y, _) = minimise(&bowl, &bounds, search, &|| {}).unwrap();
        assert_eq!(x, y, "deterministic for a seed");
    }

    #[test]
    fn the_polish_walks_a_narrow_valley_to_its_floor() {
        // Rosenbrock's valley, minimum 0 at (1, 1) (by hand: both terms vanish there), in
        // a box: a short swarm lands on the valley, Nelder–Mead follows it to the floor.
        let valley = |x: &[f64]| (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2);
        let bounds = [b("x", -2.0, 2.0), b("y", -1.0, 3.0)];
        let (x, cost) = minimise(
            &valley,
            &bounds,
            Search {
                particles: 8,
                iterations: 5,
                polish: 400,
                seed: 3,
            },
            &|| {},
        )
        .unwrap();
        assert!(cost < 1e-8, "{cost} at {x:?}");
        assert!(
            (x[0] - 1.0).abs() < 1e-3 && (x[1] - 1.0).abs() < 1e-3,
            "{x:?}"
        );
    }

    #[test]
    fn the_parameter_sets_are_bams() {
        let m1: Vec<&str> = parameters(Family::Xl330M288, "m1")
            .unwrap()
            .iter()
            .map(|b| b.name)
            .collect();
        assert_eq!(
            m1,
            [
                "kt",
                "R",
                "armature",
                "q_offset",
                "friction_base",
                "friction_viscous"
            ]
        );
        let m6 = parameters(Family::Xl330M288, "m6").unwrap();
        assert_eq!(m6.len(), 15);
        // Every field of BAM's published m6 is fitted (and nothing else).
        let published: serde_json::Value =
            serde_json::from_str(include_str!("../../assets/bam/xl330/m6.json")).unwrap();
        let mut keys: Vec<&str> = published
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .filter(|k| *k != "model" && *k != "actuator")
            .collect();
        keys.sort();
        let mut ours: Vec<&str> = m6.iter().map(|b| b.name).collect();
        ours.sort();
        assert_eq!(keys, ours);
        assert!(parameters(Family::Xh430W350, "m1").is_none());
        assert!(parameters(Family::Xl330M288, "m9").is_none());
    }
}
