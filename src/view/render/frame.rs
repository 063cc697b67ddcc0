//! The source (in-app simulator or live) into the frame's snapshot (`FramePlugin`).

use crate::sim::{Brain, Physics, Servos, TrialState};
use crate::view::render::{Frame, Live, ViewSet};
use bevy::prelude::*;

/// The source (in-app simulator or live) into [`Frame`] each frame.
pub(super) struct FramePlugin;
impl Plugin for FramePlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(
            Update,
            (
                sim_frame.run_if(resource_exists::<Physics>),
                live_frame.run_if(resource_exists::<Live>),
            )
                .in_set(ViewSet::Frame),
        );
    }
}

/// The simulator's state into the frame.
pub(super) fn sim_frame(
    physics: Res<Physics>,
    brain: Res<Brain>,
    servos: Res<Servos>,
    state: Res<TrialState>,
    time: Res<Time<Virtual>>,
    mut frame: ResMut<Frame>,
) {
    let mut f = crate::sim::snapshot("simulation", &physics.0, &brain, &servos, &state);
    if time.is_paused() && !f.ended {
        f.status = "paused".into();
    }
    frame.0 = f;
}

/// The live source's latest snapshot into the frame.
pub(super) fn live_frame(live: Res<Live>, mut frame: ResMut<Frame>) {
    if let Some(s) = live.0.latest() {
        frame.0 = s;
    }
}
