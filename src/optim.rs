//! The one optimiser of every fit: `servo-fit` (a servo's parameters from bench logs),
//! `tune` (scene fields for an objective) and any later search. A bounded, derivative-free,
//! global search — argmin's particle swarm, seeded, so the same seed gives the same point —
//! with an optional Nelder–Mead polish from the swarm's best. Plain Rust: no bevy, no rapier.

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use argmin::solver::particleswarm::ParticleSwarm;
use rand::SeedableRng;

/// The range one parameter is searched over, `min ≤ x ≤ max`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower bound.
    pub min: f64,
    /// Upper bound.
    pub max: f64,
}

/// Why a search returned no point.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OptimError {
    /// argmin's solver refused its setup or failed while running.
    #[error("the optimiser failed: {0}")]
    Solver(String),
    /// The swarm ended without a best point (no evaluation finished).
    #[error("the particle swarm found no point")]
    NoPoint,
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
/// on the servo bench's round trip the swarm alone stopped at 4× the known parameters'
/// error (docs/servo-replay.md). `progress` is called once per evaluation.
pub fn minimise(
    loss: &(dyn Fn(&[f64]) -> f64 + Sync),
    bounds: &[Interval],
    search: Search,
    progress: &(dyn Fn() + Sync),
) -> Result<(Vec<f64>, f64), OptimError> {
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
        .map_err(|e| OptimError::Solver(e.to_string()))?;
    let state = res.state();
    let best = state.get_best_param().cloned().ok_or(OptimError::NoPoint)?;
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
        .map_err(|e| OptimError::Solver(e.to_string()))?;
    let res = Executor::new(
        Problem {
            loss: &boxed,
            progress,
        },
        nm,
    )
    .configure(|s| s.max_iters(polish))
    .run()
    .map_err(|e| OptimError::Solver(e.to_string()))?;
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

impl Search {
    /// A search of at most `budget` evaluations and no polish: a swarm of up to 8 particles,
    /// as many iterations as the budget allows after the first round (argmin's swarm
    /// evaluates every particle once to start, then once an iteration).
    pub fn for_budget(budget: usize, seed: u64) -> Search {
        let particles = budget.clamp(2, 8);
        Search {
            particles,
            iterations: (budget / particles).saturating_sub(1) as u64,
            polish: 0,
            seed,
        }
    }
}

/// Maximises `objective` over the box `bounds` as [`minimise`] minimises its negative;
/// returns the best point and its objective.
pub fn maximise(
    objective: &(dyn Fn(&[f64]) -> f64 + Sync),
    bounds: &[Interval],
    search: Search,
    progress: &(dyn Fn() + Sync),
) -> Result<(Vec<f64>, f64), OptimError> {
    let loss = |x: &[f64]| -objective(x);
    let (x, cost) = minimise(&loss, bounds, search, progress)?;
    Ok((x, -cost))
}

#[cfg(test)]
mod tests {
    use super::*;

    const fn i(min: f64, max: f64) -> Interval {
        Interval { min, max }
    }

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
        let bounds = [i(-1.0, 1.0), i(-2.0, 0.0), i(0.0, 5.0), i(0.0, 0.1)];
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
        let bounds = [i(-2.0, 2.0), i(-1.0, 3.0)];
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

    /// The budget's arithmetic by hand: 20 evaluations are a swarm of 8, one first round and
    /// 20 / 8 − 1 = 1 iteration more (16 evaluations in all, under 20); 3 are a swarm of 3
    /// and no iteration after the first round; 1 is still a swarm of 2 (argmin's least).
    #[test]
    fn a_budget_is_a_swarm_that_stays_inside_it() {
        let s = Search::for_budget(20, 5);
        assert_eq!((s.particles, s.iterations, s.polish, s.seed), (8, 1, 0, 5));
        let s = Search::for_budget(3, 5);
        assert_eq!((s.particles, s.iterations), (3, 0));
        assert_eq!(Search::for_budget(1, 5).particles, 2);
    }

    /// Maximising is minimising the negative: the peak 2 − (x − 0.4)² at x = 0.4.
    #[test]
    fn the_peak_is_found_with_its_value() {
        let peak = |x: &[f64]| 2.0 - (x[0] - 0.4).powi(2);
        let (x, v) = maximise(&peak, &[i(-1.0, 1.0)], Search::for_budget(200, 1), &|| {}).unwrap();
        assert!((x[0] - 0.4).abs() < 1e-2, "{x:?}");
        assert!((v - 2.0).abs() < 1e-4, "{v}");
    }
}
