//! The simulated control loop on the bus's times (`scene.bus`, [`timing::cycle`]): each
//! servo's reading is latched at the physics step its status packet would have been
//! produced, the controller runs at the step the host would hold them all, and each goal
//! takes effect at the step its write would have landed. The cycle starts every control
//! period, or as soon as the bus is free when it cannot keep the period (the period
//! stretches, as `pipesnake robot`'s loop does). All on simulated time, at the physics
//! rate's resolution.

use crate::dynamixel::timing::{self, BusParams, CycleTiming};
use crate::scene::{BusModel, Scene, SceneError};
use crate::servo::{Goal, Present};

/// The cycle in physics steps.
#[derive(Debug, Clone, PartialEq)]
pub struct BusClock {
    /// The cycle's times, s.
    pub timing: CycleTiming,
    /// Steps from the cycle's start to each servo's sample.
    sample_step: Vec<u32>,
    /// Steps to the computation.
    compute_step: u32,
    /// Steps from the computation to each servo's goal landing.
    land_after: Vec<u32>,
    /// Steps from one cycle's start to the next.
    pub period_steps: u32,
    /// The period `controller.rate_hz` asks for, steps.
    nominal_steps: u32,
    /// The physics step.
    pub h: f64,
    phase: u32,
    latched: Vec<Present>,
    /// Goals on their way: (steps left, servo, goal).
    pending: Vec<(u32, usize, Goal)>,
}

/// The nominal control period in physics steps.
pub(crate) fn nominal_steps(scene: &Scene) -> u32 {
    (scene.sim.physics_hz / scene.controller.rate_hz)
        .round()
        .max(1.0) as u32
}

/// The scene's cycle (`None`: `bus.model: Ideal`).
pub(crate) fn of(scene: &Scene) -> Option<BusClock> {
    if scene.bus.model == BusModel::Ideal {
        return None;
    }
    let n = scene.robot.joints();
    let t = timing::cycle(&BusParams::of(&scene.bus), n);
    let h = 1.0 / scene.sim.physics_hz;
    let steps = |s: f64| (s / h).round() as u32;
    let busy = (t.busy_s / h).ceil() as u32;
    let period_steps = nominal_steps(scene).max(busy).max(1);
    // Within the cycle's steps (rounding may put the receive on the period's last step + 1).
    let compute_step = steps(t.received_s).min(period_steps - 1);
    let sample_step = t
        .sample_s
        .iter()
        .map(|&s| steps(s).min(compute_step))
        .collect();
    let land_after = t
        .land_s
        .iter()
        .map(|&s| steps(s).saturating_sub(compute_step))
        .collect();
    Some(BusClock {
        timing: t,
        sample_step,
        compute_step,
        land_after,
        period_steps,
        nominal_steps: nominal_steps(scene),
        h,
        phase: 0,
        latched: vec![Present::default(); n],
        pending: Vec::new(),
    })
}

/// A scene whose bus cannot keep `controller.rate_hz` while it asks `bus.strict_period`:
/// refused, naming the two.
pub(crate) fn check_strict(scene: &Scene, file: &str) -> Result<(), SceneError> {
    let Some(c) = of(scene).filter(|_| scene.bus.strict_period) else {
        return Ok(());
    };
    if c.stretched() {
        return Err(SceneError::Invalid {
            file: file.into(),
            path: "bus.strict_period".into(),
            reason: format!(
                "the bus needs {:.2} ms a cycle for {} servos, longer than the {:.2} ms of controller.rate_hz {}",
                c.timing.busy_s * 1e3,
                scene.robot.joints(),
                1e3 / scene.controller.rate_hz,
                scene.controller.rate_hz
            ),
        });
    }
    Ok(())
}

impl BusClock {
    /// The loop's period, s (stretched where the bus cannot keep the nominal one).
    pub fn period_s(&self) -> f64 {
        self.period_steps as f64 * self.h
    }

    /// The cycle in words (`scene show`): bytes, when the host holds the readings, their
    /// ages, the goals' delay, the period.
    pub fn describe(&self) -> String {
        let t = &self.timing;
        format!(
            "a cycle: {} bytes out, {} in; readings held {:.2} ms after the read starts, {:.0}–{:.0} ms old (at the physics step); goals land {:.0} ms after the computation; period {:.0} ms{}",
            t.bytes_out,
            t.bytes_in,
            t.received_s * 1e3,
            (self.compute_step - self.sample_step.iter().max().copied().unwrap_or(0)) as f64
                * self.h
                * 1e3,
            self.reading_age_max_s() * 1e3,
            self.goal_delay_s() * 1e3,
            self.period_s() * 1e3,
            if self.stretched() {
                format!(
                    " (stretched from the {:.0} ms of controller.rate_hz: the bus needs {:.2} ms)",
                    self.nominal_steps as f64 * self.h * 1e3,
                    t.busy_s * 1e3
                )
            } else {
                String::new()
            }
        )
    }

    /// Whether the bus stretched the period beyond `controller.rate_hz`'s.
    pub fn stretched(&self) -> bool {
        self.period_steps > self.nominal_steps
    }

    /// The oldest reading at the computation, s, on the physics steps.
    pub fn reading_age_max_s(&self) -> f64 {
        let oldest = self.sample_step.iter().min().copied().unwrap_or(0);
        (self.compute_step - oldest) as f64 * self.h
    }

    /// From the computation to the last goal's landing, s, on the physics steps.
    pub fn goal_delay_s(&self) -> f64 {
        self.land_after.iter().max().copied().unwrap_or(0) as f64 * self.h
    }

    /// One physics step of the loop: goals whose time has come are applied through
    /// `apply`; readings due are latched from `present`; at the computation step `compute`
    /// turns the latched readings into goals, which leave for the servos. Returns whether
    /// the controller ran.
    pub fn step(
        &mut self,
        present: &[Present],
        compute: impl FnOnce(&[Present]) -> Vec<Goal>,
        mut apply: impl FnMut(usize, Goal),
    ) -> bool {
        self.land(&mut apply);
        for (i, &s) in self.sample_step.iter().enumerate() {
            if s == self.phase {
                self.latched[i] = present[i];
            }
        }
        let mut ran = false;
        if self.phase == self.compute_step {
            let goals = compute(&self.latched);
            for (i, g) in goals.into_iter().enumerate() {
                self.pending.push((self.land_after[i], i, g));
            }
            ran = true;
            // A goal with no delay acts in this very step.
            self.land(&mut apply);
        }
        for p in &mut self.pending {
            p.0 = p.0.saturating_sub(1);
        }
        self.phase = (self.phase + 1) % self.period_steps;
        ran
    }

    fn land(&mut self, apply: &mut impl FnMut(usize, Goal)) {
        self.pending.retain(|&(left, i, g)| {
            if left == 0 {
                apply(i, g);
                false
            } else {
                true
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn readings_age_and_goals_land_on_the_bus_steps() {
        // The default: 24 servos, Sync Read at 1 Mbit/s, RDT 0, a 1 ms latency timer, at
        // 1 kHz: servo 1 samples at 0.38 ms (step 0), servo 24 at 5.21 ms (step 5), the host
        // computes at 6.42 ms (step 6), the goals land at 8.62 ms (step 9, 3 steps later);
        // the period stays 10 steps.
        let scene = Scene::paper();
        let mut c = of(&scene).unwrap();
        assert_eq!(c.period_steps, 10);
        assert_eq!(
            (c.sample_step[0], c.sample_step[23], c.compute_step),
            (0, 5, 6)
        );
        assert_eq!(c.land_after[0], 3);
        // Present Position = the step's number: what each servo latched tells its age.
        let mut applied = Vec::new();
        let mut seen = Vec::new();
        for k in 0..30u32 {
            let present: Vec<Present> = (0..24)
                .map(|_| Present {
                    position: k as i32,
                    ..Present::default()
                })
                .collect();
            let ran = c.step(
                &present,
                |p| {
                    seen.push((k, p[0].position, p[23].position));
                    vec![
                        Goal {
                            position: k as i32,
                            current: 0
                        };
                        24
                    ]
                },
                |i, g| applied.push((k, i, g.position)),
            );
            assert_eq!(ran, k % 10 == 6, "step {k}");
        }
        assert_eq!(seen, [(6, 0, 5), (16, 10, 15), (26, 20, 25)]);
        // The goal computed at step 6 acts at step 9 on every servo.
        assert!(applied.iter().filter(|a| a.2 == 6).all(|a| a.0 == 9));
        assert_eq!(applied.iter().filter(|a| a.2 == 6).count(), 24);
    }

    #[test]
    fn a_receive_that_rounds_onto_the_next_cycle_still_computes_in_this_one() {
        // 4.5 Mbit/s and an 8.3 ms latency timer: 542 bytes of read are 1.204 ms, the host
        // holds them at 9.504 ms (rounds to step 10), the writes end at 9.993 ms (10 steps):
        // the period is 10 steps, so the computation must fall on step 9, not on a step 10
        // the cycle never reaches.
        let mut scene = Scene::paper();
        scene.bus.baud = 4_500_000;
        scene.bus.latency_timer_ms = 8.3;
        let mut c = of(&scene).unwrap();
        assert_eq!((c.period_steps, c.compute_step), (10, 9));
        let present = vec![Present::default(); 24];
        let runs = (0..30)
            .filter(|_| c.step(&present, |_| vec![Goal::default(); 24], |_, _| {}))
            .count();
        assert_eq!(runs, 3);
    }

    #[test]
    fn a_bus_that_cannot_keep_the_period_stretches_it_or_is_refused() {
        // The paper's sourced setup: one transaction per servo at 16 ms of latency, 1.2 s a
        // cycle (dynamixel::timing's hand count): the period stretches to 1 209 steps.
        let mut scene = Scene::paper();
        scene.bus = crate::scene::Bus::paper();
        let c = of(&scene).unwrap();
        assert_eq!(c.period_steps, 1209);
        assert!(check_strict(&scene, "x").is_ok());
        scene.bus.strict_period = true;
        let e = check_strict(&scene, "x.ron").unwrap_err().to_string();
        assert!(
            e.starts_with("x.ron: bus.strict_period: the bus needs 1208.88 ms"),
            "{e}"
        );
        scene.bus.model = BusModel::Ideal;
        assert!(of(&scene).is_none() && check_strict(&scene, "x").is_ok());
    }
}
