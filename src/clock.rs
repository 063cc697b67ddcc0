//! Time for the loops that run against the wall clock — the robot's drive and mirror, the
//! virtual servo chain's Bus Watchdog and tick — behind one small trait, so their tests run on
//! a [`ManualClock`] that advances only when the loop waits, without sleeping (as copper-rs
//! gives its tasks a mock robot clock).

use std::sync::Arc;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// A monotonic clock a loop reads and waits on.
pub trait RobotClock: Send + Sync + std::fmt::Debug {
    /// Time since the clock's start.
    fn now(&self) -> Duration;
    /// Waits until `now() >= t` (returns at once when it already is).
    fn sleep_until(&self, t: Duration);
}

/// The wall clock: `std::time::Instant` and `std::thread::sleep`.
#[derive(Debug, Clone, Copy)]
pub struct WallClock {
    start: Instant,
}

impl WallClock {
    /// A clock starting now.
    pub fn new() -> Self {
        Self {
            start: Instant::now(),
        }
    }
}

impl Default for WallClock {
    fn default() -> Self {
        Self::new()
    }
}

impl RobotClock for WallClock {
    fn now(&self) -> Duration {
        self.start.elapsed()
    }

    fn sleep_until(&self, t: Duration) {
        let now = self.now();
        if t > now {
            std::thread::sleep(t - now);
        }
    }
}

/// A clock that moves only when told: [`RobotClock::sleep_until`] jumps to the time waited
/// for, [`ManualClock::advance`] moves it by hand. Clones share one time.
#[derive(Debug, Clone, Default)]
pub struct ManualClock {
    now: Arc<Mutex<Duration>>,
}

impl ManualClock {
    /// A clock at zero.
    pub fn new() -> Self {
        Self::default()
    }

    /// Moves the clock forward by `d`.
    pub fn advance(&self, d: Duration) {
        if let Ok(mut g) = self.now.lock() {
            *g += d;
        }
    }
}

impl RobotClock for ManualClock {
    fn now(&self) -> Duration {
        self.now.lock().map(|g| *g).unwrap_or_default()
    }

    fn sleep_until(&self, t: Duration) {
        if let Ok(mut g) = self.now.lock() {
            *g = (*g).max(t);
        }
    }
}

/// Waits until the next period starts (`next` moves on by `period`), without trying to
/// catch up when late: a late loop starts its next period now.
pub fn wait_for(clock: &dyn RobotClock, next: &mut Duration, period: Duration) {
    *next += period;
    let now = clock.now();
    if *next > now {
        clock.sleep_until(*next);
    } else {
        *next = now;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_manual_clock_jumps_to_what_is_waited_for_and_never_back() {
        let c = ManualClock::new();
        let shared = c.clone();
        assert_eq!(c.now(), Duration::ZERO);
        c.sleep_until(Duration::from_millis(30));
        assert_eq!(shared.now(), Duration::from_millis(30));
        c.sleep_until(Duration::from_millis(10));
        assert_eq!(c.now(), Duration::from_millis(30));
        shared.advance(Duration::from_millis(5));
        assert_eq!(c.now(), Duration::from_millis(35));
    }

    #[test]
    fn a_late_loop_does_not_catch_up() {
        let c = ManualClock::new();
        let mut next = Duration::ZERO;
        let period = Duration::from_millis(10);
        wait_for(&c, &mut next, period);
        assert_eq!(c.now(), period);
        // The work of this period took 25 ms: the next period starts now, not at 20 ms.
        c.advance(Duration::from_millis(25));
        wait_for(&c, &mut next, period);
        assert_eq!(next, Duration::from_millis(35));
        assert_eq!(c.now(), Duration::from_millis(35));
        wait_for(&c, &mut next, period);
        assert_eq!(c.now(), Duration::from_millis(45));
    }
}
