//! What a running robot, mirror or virtual bus shows in the viewer, and how the viewer's
//! teleop reaches it. The bus is served on its own thread at its own rate; the viewer only
//! reads the latest [`Snapshot`] each frame and sends [`Action`]s back, so a slow frame (a
//! software-rendered 4 fps) never delays a servo reply or a control cycle.

use super::{Contact, LinkPose, Pipe};
use crate::control::{JointTrace, Mode};
use crate::gait::Drive;
use crate::teleop::Action;
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};

/// Where the pose shown comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum PoseSource {
    /// The simulator's rigid bodies.
    Simulated,
    /// Joint angles placed on the backbone (`robot::pose`), with the fit's RMS residual, m.
    /// Joint angles placed on the backbone (`robot::pose`).
    Estimated {
        /// The fit's RMS residual, m.
        rms_m: f64,
    },
}

/// One moment of a robot, real or simulated, for the viewer's 3D scene and HUD.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// What is shown, e.g. "robot on /dev/ttyUSB0 (24 servos)".
    pub source: String,
    /// The rack's pipes.
    pub pipes: Vec<Pipe>,
    /// The links' poses.
    pub links: Vec<LinkPose>,
    /// Where the pose comes from.
    pub pose: PoseSource,
    /// Time since the start, s.
    pub t: f64,
    /// Control or read cycles per second (0 when not measured).
    pub rate_hz: f64,
    /// Per joint: goal and present angle, goal and present torque.
    pub joints: Vec<JointTrace>,
    /// Per joint: the torque the motor applies, N·m, and whether it reports an alert.
    pub torques: Vec<f64>,
    /// Per joint: whether it reports an alert.
    pub alerts: Vec<bool>,
    /// Link–pipe contacts (the simulator).
    pub contacts: Vec<Contact>,
    /// The controller and its r, when this side runs one.
    pub controller: Option<(Mode, f64)>,
    /// The operator's drive (direction, speed, running), when this side runs the gait.
    pub drive: Option<Drive>,
    /// "running", "wave stopped", "ended: …".
    pub status: String,
    /// Head travel along the direction, m.
    pub travel_m: f64,
    /// The course's full travel, m.
    pub course_travel_m: f64,
    /// Mean velocity since the wave started, m/s.
    pub velocity_mps: f64,
    /// The woven shape's no-slip speed, m/s.
    pub noslip_mps: f64,
    /// One more HUD line (seed, failed cycles, bus traffic).
    pub detail: String,
    /// A message for the operator (an action that is not available here), shown briefly.
    pub note: String,
    /// The driver has stopped (torque is off on a driven robot).
    pub ended: bool,
    /// Something has been measured (the servos answered, or the sim is built): the viewer
    /// opens on this, so a robot that does not answer fails before a window appears.
    pub measured: bool,
}

impl Snapshot {
    /// A body of `links` with nothing measured yet.
    pub fn new(source: impl Into<String>, pipes: Vec<Pipe>, links: Vec<LinkPose>) -> Self {
        let joints = links.len().saturating_sub(1);
        Self {
            source: source.into(),
            pipes,
            links,
            pose: PoseSource::Simulated,
            t: 0.0,
            rate_hz: 0.0,
            joints: vec![JointTrace::default(); joints],
            torques: vec![0.0; joints],
            alerts: vec![false; joints],
            contacts: Vec::new(),
            controller: None,
            drive: None,
            status: "starting".into(),
            travel_m: 0.0,
            course_travel_m: 0.0,
            velocity_mps: 0.0,
            noslip_mps: 0.0,
            detail: String::new(),
            note: String::new(),
            ended: false,
            measured: false,
        }
    }

    /// The middle of the body (the camera's target), m.
    pub fn middle(&self) -> [f64; 3] {
        let n = self.links.len().max(1) as f64;
        let mut m = [0.0; 3];
        for l in &self.links {
            for (a, b) in m.iter_mut().zip(l.center) {
                *a += b / n;
            }
        }
        m
    }
}

/// The driver's end: publishes snapshots, receives the operator's actions.
pub struct LiveTx {
    snapshot: Arc<Mutex<Snapshot>>,
    actions: Receiver<Action>,
}

/// The viewer's end.
#[derive(Clone)]
pub struct LiveRx {
    snapshot: Arc<Mutex<Snapshot>>,
    actions: Sender<Action>,
}

/// A connected pair, starting from `initial`.
pub fn channel(initial: Snapshot) -> (LiveTx, LiveRx) {
    let snapshot = Arc::new(Mutex::new(initial));
    let (tx, rx) = mpsc::channel();
    (
        LiveTx {
            snapshot: snapshot.clone(),
            actions: rx,
        },
        LiveRx {
            snapshot,
            actions: tx,
        },
    )
}

impl LiveTx {
    /// Replaces the shown snapshot (a poisoned lock — a viewer that panicked — is ignored).
    pub fn publish(&self, s: Snapshot) {
        if let Ok(mut g) = self.snapshot.lock() {
            *g = s;
        }
    }

    /// Changes the shown snapshot in place.
    pub fn update(&self, f: impl FnOnce(&mut Snapshot)) {
        if let Ok(mut g) = self.snapshot.lock() {
            f(&mut g);
        }
    }

    /// The actions sent since the last call.
    pub fn actions(&self) -> Vec<Action> {
        self.actions.try_iter().collect()
    }
}

impl LiveRx {
    /// The latest snapshot.
    pub fn latest(&self) -> Option<Snapshot> {
        self.snapshot.lock().ok().map(|g| g.clone())
    }

    /// Sends an action to the driver (ignored once it has gone).
    pub fn send(&self, a: Action) {
        let _ = self.actions.send(a);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn snapshots_and_actions_cross_threads() {
        let (tx, rx) = channel(Snapshot::new("test", Vec::new(), Vec::new()));
        rx.send(Action::Up);
        rx.send(Action::Faster);
        let h = std::thread::spawn(move || {
            let got = tx.actions();
            tx.update(|s| s.status = format!("{} actions", got.len()));
            got
        });
        assert_eq!(h.join().unwrap(), vec![Action::Up, Action::Faster]);
        assert_eq!(rx.latest().unwrap().status, "2 actions");
        // The driver has gone: sending is harmless.
        rx.send(Action::Down);
    }
}
