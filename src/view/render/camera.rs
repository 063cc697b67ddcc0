//! The orbit camera (`CameraPlugin`).

use crate::view::render::{Frame, OrbitCamera, Support, ViewSet, to_bevy};
use bevy::input::mouse::{AccumulatedMouseMotion, AccumulatedMouseScroll};
use bevy::prelude::*;

/// The orbit camera (mouse), following the body or in the fixed side view.
pub(super) struct CameraPlugin;
impl Plugin for CameraPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(Update, camera_control.in_set(ViewSet::Camera));
    }
}

pub(super) fn camera_control(
    buttons: Res<ButtonInput<MouseButton>>,
    motion: Res<AccumulatedMouseMotion>,
    scroll: Res<AccumulatedMouseScroll>,
    frame: Res<Frame>,
    mut cams: Query<(&mut OrbitCamera, &mut Transform)>,
    mut supports: Query<(&Support, &mut Visibility)>,
) {
    for (mut c, mut t) in cams.iter_mut() {
        if buttons.pressed(MouseButton::Left) {
            c.yaw -= motion.delta.x * 0.005;
            c.pitch = (c.pitch + motion.delta.y * 0.005).clamp(-1.4, 1.4);
        }
        if buttons.pressed(MouseButton::Right) {
            let right = t.right();
            let up = t.up();
            let k = c.distance * 0.0015;
            c.target += (-right * motion.delta.x + up * motion.delta.y) * k;
        }
        c.distance = (c.distance * (1.0 - scroll.delta.y * 0.1)).clamp(0.3, 12.0);
        if c.follow {
            // The middle of the body.
            let mid = to_bevy(frame.0.middle());
            c.target = c.target.lerp(mid, 0.1);
        }
        if c.side {
            // Along the pipes, as the paper's photographs: the weave is seen edge on to the pipes.
            *t = Transform::from_translation(c.target + Vec3::new(0.25, 0.1, c.distance))
                .looking_at(c.target, Vec3::Y);
        } else {
            let dir = Vec3::new(
                c.pitch.cos() * c.yaw.sin(),
                c.pitch.sin(),
                c.pitch.cos() * c.yaw.cos(),
            );
            *t = Transform::from_translation(c.target + dir * c.distance)
                .looking_at(c.target, Vec3::Y);
        }
        // The side view looks along the pipes from beyond their ends: the support post at
        // the near end would hide the body, so it is hidden there.
        let near = (t.translation.z - c.target.z).signum();
        for (s, mut v) in supports.iter_mut() {
            let hide = c.side && s.0 == near;
            v.set_if_neq(if hide {
                Visibility::Hidden
            } else {
                Visibility::Inherited
            });
        }
    }
}
