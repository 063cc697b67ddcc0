//! The control loop every world runs: gait, clock, the operator's drive and the hybrid
//! controller. The simulator's `control` system, the robot's drive and the viewer all hold one
//! [`ControlLoop`], call [`ControlLoop::cycle`] once per control period with what the servos
//! report, and hand every operator action to [`ControlLoop::apply`] — so an action means
//! the same thing in the simulator, on the robot and in the viewer.
//!
//! Two choices, the same in every world:
//! * **Changing the controller** (M) builds a fresh controller for the next mode; coming back to
//!   the hybrid controller restores the run's r (`--r`, else the scene's `controller.ratio_r`),
//!   not the r last set with ]/[ — a new controller starts from the run's settings.
//! * **Pause** (P) is [`Applied::Pause`]: a world whose time can stop (the simulator) stops
//!   it; the robot, whose physics cannot pause, stops its wave instead (as Space does).

use super::{HybridController, Mode};
use crate::gait::{Clock, Direction, Drive, Gait, Nominal};
use crate::scene::Scene;
use crate::servo::{Goal, Present};
use crate::teleop::{Action, SPEED_RANGE, Setting, adjust_r, adjust_speed};

/// What [`ControlLoop::apply`] did with an action.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Applied {
    /// The drive (wave on/off, direction, speed) or r changed.
    Changed,
    /// The controller changed from one mode to another. Where the operating mode differs
    /// ([`Mode::operating_mode`]), the servos must change it too (torque off, mode, gains,
    /// torque on).
    Mode {
        /// The mode before.
        from: Mode,
        /// The mode now.
        to: Mode,
    },
    /// Pause: the world stops its time if it can, else its wave (see the module's notes).
    Pause,
    /// Not an action of the control loop (camera, reset, single step, slow motion, …): the
    /// world that received it handles it.
    NotMine,
}

/// Gait, clock, drive and controller: one control cycle from the servos' present values to
/// their goals, the same code in every world.
#[derive(Debug, Clone)]
pub struct ControlLoop {
    /// The hybrid controller (Eq. 4–9) in its current mode.
    pub controller: HybridController,
    /// The nominal gait (Eq. 1–4) on the scene's course.
    pub gait: Gait,
    /// Gait time and wave phase.
    pub clock: Clock,
    /// The operator's inputs to the gait.
    pub drive: Drive,
    /// P₀ and T₀ of the last cycle (of the start pose before the first).
    pub nominal: Nominal,
    scene: Scene,
    run_r: Option<f64>,
}

impl ControlLoop {
    /// A loop for `scene` starting in `mode` towards `direction`; `r` is the run's ratio for
    /// the hybrid controller (None: the scene's).
    pub fn new(
        scene: &Scene,
        mode: Mode,
        r: Option<f64>,
        gait: Gait,
        direction: Direction,
    ) -> Self {
        let clock = Clock::default();
        let nominal = gait.nominal(&clock);
        Self {
            controller: Self::controller_for(scene, mode, r),
            gait,
            clock,
            drive: Drive::new(direction),
            nominal,
            scene: scene.clone(),
            run_r: r,
        }
    }

    fn controller_for(scene: &Scene, mode: Mode, r: Option<f64>) -> HybridController {
        let mut c = HybridController::new(scene, mode);
        if let Some(r) = r {
            c.set_r(r);
        }
        c
    }

    /// The control period, s.
    pub fn dt(&self) -> f64 {
        self.controller.dt()
    }

    /// One control cycle: the gait advances one period under the drive, gives P₀ and T₀
    /// (Eq. 1–4), and the controller turns them and the servos' `present` values into goals.
    pub fn cycle(&mut self, present: &[Present]) -> Vec<Goal> {
        let dt = self.controller.dt();
        if self.drive.shuttle {
            self.drive.direction = self.gait.shuttle(self.clock.phase, self.drive.direction);
        }
        self.gait.advance(&mut self.clock, &self.drive, dt);
        self.nominal = self.gait.nominal(&self.clock);
        self.controller
            .step(present, &self.nominal.angle, &self.nominal.torque)
    }

    /// Applies one operator setting (a value set outright, as a Foxglove client's parameter):
    /// r as ]/[ change it (the hybrid controller only), the wave speed as +/- do, the
    /// direction as the Up/Down keys. Always [`Applied::Changed`].
    pub fn set(&mut self, s: Setting) -> Applied {
        match s {
            Setting::R(r) => self.controller.set_r(r),
            Setting::Speed(v) => self.drive.speed = v.clamp(SPEED_RANGE.0, SPEED_RANGE.1),
            Setting::Up(true) => return self.apply(Action::Up),
            Setting::Up(false) => return self.apply(Action::Down),
        }
        Applied::Changed
    }

    /// Applies one operator action (see [`Applied`] for what the world must do besides).
    pub fn apply(&mut self, a: Action) -> Applied {
        match a {
            Action::ToggleWave => self.drive.running = !self.drive.running,
            Action::Up => self.drive.direction = Direction::Up,
            Action::Down => self.drive.direction = Direction::Down,
            Action::Faster | Action::Slower => {
                self.drive.speed = adjust_speed(self.drive.speed, a == Action::Faster)
            }
            Action::RUp | Action::RDown => self
                .controller
                .set_r(adjust_r(self.controller.r(), a == Action::RUp)),
            Action::CycleMode => {
                let from = self.controller.mode();
                let to = from.next();
                self.controller = Self::controller_for(&self.scene, to, self.run_r);
                return Applied::Mode { from, to };
            }
            Action::Pause => return Applied::Pause,
            _ => return Applied::NotMine,
        }
        Applied::Changed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn looped(r: Option<f64>) -> ControlLoop {
        let scene = Scene::paper();
        let gait = Gait::new(&scene, Direction::Up, 0.0, 0.0);
        ControlLoop::new(&scene, Mode::Hybrid, r, gait, Direction::Up)
    }

    #[test]
    fn a_shuttle_turns_at_each_end_of_the_course() {
        let scene = Scene::paper();
        for start in [Direction::Up, Direction::Down] {
            let gait = Gait::new(&scene, start, 0.0, 0.0);
            // The course in wave phase: its arc over the arc one wave period carries the head.
            let span = gait.course.arc_m / gait.backbone().period() * std::f64::consts::TAU;
            let mut c = ControlLoop::new(&scene, Mode::Hybrid, None, gait, start);
            c.drive.shuttle = true;
            let present = vec![Present::default(); scene.robot.joints()];
            let step = scene.gait.temporal_frequency_rad_per_s * c.dt();
            let (mut lo, mut hi, mut turns, mut last) = (0.0f64, 0.0f64, 0, start);
            // 200 s: the course takes ≈ 16 s each way at the no-slip speed.
            for _ in 0..(200.0 / c.dt()) as usize {
                c.cycle(&present);
                let p = c.clock.phase * start.sign();
                lo = lo.min(p);
                hi = hi.max(p);
                if c.drive.direction != last {
                    turns += 1;
                    last = c.drive.direction;
                }
            }
            // It never goes past either end by more than one cycle's phase.
            assert!(
                hi >= span && hi <= span + step * 1.01,
                "{start:?}: {hi} vs {span}"
            );
            assert!(lo <= 0.0 && lo >= -step * 1.01, "{start:?}: {lo}");
            assert!(turns >= 10, "{start:?}: {turns} turns in 200 s");
        }
        // Off (the default), the wave goes on past the end.
        let mut c = looped(None);
        assert!(!c.drive.shuttle);
        let present = vec![Present::default(); 24];
        for _ in 0..(40.0 / c.dt()) as usize {
            c.cycle(&present);
        }
        assert_eq!(c.drive.direction, Direction::Up);
    }

    #[test]
    fn a_setting_sets_what_its_keys_step() {
        let mut c = looped(Some(0.5));
        assert_eq!(c.set(Setting::R(0.25)), Applied::Changed);
        assert_eq!(c.controller.r(), 0.25);
        c.set(Setting::Speed(2.0));
        assert_eq!(c.drive.speed, 2.0);
        c.set(Setting::Up(false));
        assert_eq!(c.drive.direction, Direction::Down);
        c.set(Setting::Up(true));
        assert_eq!(c.drive.direction, Direction::Up);
        // r is the hybrid controller's own: another controller keeps its fixed split.
        c.apply(Action::CycleMode);
        assert_eq!(c.controller.mode(), Mode::Position);
        let r = c.controller.r();
        c.set(Setting::R(0.7));
        assert_eq!(c.controller.r(), r);
    }

    #[test]
    fn every_action_means_one_thing() {
        let mut c = looped(Some(0.5));
        assert_eq!(c.controller.r(), 0.5);
        assert!(c.drive.running);
        assert_eq!(c.apply(Action::ToggleWave), Applied::Changed);
        assert!(!c.drive.running);
        assert_eq!(c.apply(Action::Down), Applied::Changed);
        assert_eq!(c.drive.direction, Direction::Down);
        c.apply(Action::Faster);
        assert!((c.drive.speed - 1.1).abs() < 1e-12);
        c.apply(Action::Slower);
        c.apply(Action::Slower);
        assert!((c.drive.speed - 1.0 / 1.1).abs() < 1e-12);
        c.apply(Action::RUp);
        assert!((c.controller.r() - 0.6).abs() < 1e-12);
        c.apply(Action::RDown);
        c.apply(Action::RDown);
        assert!((c.controller.r() - 0.4).abs() < 1e-12);
        assert_eq!(c.apply(Action::Pause), Applied::Pause);
        for a in [Action::Reset, Action::Step, Action::SlowMotion] {
            assert_eq!(c.apply(a), Applied::NotMine, "{a:?}");
        }
        // Nothing else moved.
        assert!(!c.drive.running);
        assert_eq!(c.controller.mode(), Mode::Hybrid);
    }

    #[test]
    fn cycling_the_controller_comes_back_to_the_runs_r() {
        for (run_r, back) in [(Some(0.3), 0.3), (None, Scene::paper().controller.ratio_r)] {
            let mut c = looped(run_r);
            c.apply(Action::RUp);
            let mut seen = vec![Mode::Hybrid];
            loop {
                let Applied::Mode { from, to } = c.apply(Action::CycleMode) else {
                    panic!("CycleMode must change the mode");
                };
                assert_eq!(from, *seen.last().unwrap());
                assert_eq!(c.controller.mode(), to);
                if to == Mode::Hybrid {
                    break;
                }
                seen.push(to);
            }
            assert_eq!(seen.len(), 4, "{seen:?}");
            assert!((c.controller.r() - back).abs() < 1e-12, "{run_r:?}");
        }
    }

    #[test]
    fn a_cycle_advances_the_gait_by_one_period_under_the_drive() {
        let mut c = looped(None);
        let n = c.gait.start_angles().len();
        let present = vec![Present::default(); n];
        let goals = c.cycle(&present);
        assert_eq!(goals.len(), n);
        assert!((c.clock.t - c.dt()).abs() < 1e-12);
        // The nominal is the gait's at the new clock.
        assert_eq!(c.nominal, c.gait.nominal(&c.clock));
        // A stopped wave keeps its phase.
        c.apply(Action::ToggleWave);
        let phase = c.clock.phase;
        c.cycle(&present);
        assert_eq!(c.clock.phase, phase);
    }
}
