//! The live view's side of a recorder (the `foxglove-live` feature implements it).

use crate::control::Mode;
use crate::gait::Drive;
use crate::teleop::Setting;
use foxglove::SinkId;

/// A live view of a recorder's channels (`--foxglove`: the `foxglove-live` feature's
/// WebSocket server, a second sink on [`Recorder::context`](super::Recorder::context)), and the way back from its
/// clients to the world's control loop.
pub trait LiveView: Send + Sync {
    /// The clients (their sinks) that subscribed to `/scene` since the last call: the scene
    /// is logged once, so each is sent it when it subscribes.
    fn scene_wanted(&self) -> Vec<SinkId>;
    /// The clients' settings since the last call, oldest first.
    fn settings(&self) -> Vec<Setting>;
    /// The sets refused since the last call (read-only: a robot without
    /// `--foxglove-control`, the mirror), each in words, oldest first.
    fn refusals(&self) -> Vec<String>;
    /// The run's settable values as they stand after a snapshot (the clients are told when
    /// they change).
    fn show(&mut self, controller: Option<(Mode, f64)>, drive: Option<&Drive>);
    /// Stops serving (the clients are disconnected).
    fn stop(self: Box<Self>);
}
