//! Contacts and forces, the torque heat map, the nominal backbone (`OverlayPlugin`).

use crate::view::render::{Frame, LinkMaterials, OverlaysOn, ViewConfig, ViewSet, to_bevy};
use bevy::prelude::*;

/// Contacts and forces, the torque heat map, the nominal backbone (O).
pub(super) struct OverlayPlugin;
impl Plugin for OverlayPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<OverlaysOn>()
            .add_systems(Update, overlays.in_set(ViewSet::Overlays));
    }
}

pub(super) fn overlays(
    config: Res<ViewConfig>,
    on: Res<OverlaysOn>,
    link_materials: Res<LinkMaterials>,
    frame: Res<Frame>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mut gizmos: Gizmos,
) {
    let f = &frame.0;
    let tau_max = config.0.scene.robot.tau_max_nm;
    for (i, h) in link_materials.0.iter().enumerate() {
        if let Some(mut m) = materials.get_mut(h) {
            let shade = if i % 2 == 0 { 0.22 } else { 0.30 };
            m.base_color = if on.0 {
                // Torque heat map: the larger |τ| of the link's joints, blue (0) to red (τ_max).
                let t = [i.checked_sub(1), Some(i)]
                    .iter()
                    .flatten()
                    .filter_map(|&j| f.torques.get(j))
                    .map(|t| t.abs())
                    .fold(0.0, f64::max);
                let x = (t / tau_max).min(1.0) as f32;
                Color::srgb(0.15 + 0.8 * x, 0.2, 0.8 - 0.7 * x)
            } else {
                Color::srgb(shade, shade + 0.03, shade + 0.10)
            };
        }
    }
    if !on.0 {
        return;
    }
    // The nominal backbone through the rack.
    let b = crate::gait::backbone(&config.0.scene);
    let top = f.pipes.iter().map(|p| p.z).fold(0.0, f64::max) + b.pitch;
    let pts: Vec<Vec3> = (0..2000)
        .map(|k| k as f64 * 0.002)
        .map(|u| b.point(u))
        .take_while(|p| p[1] < top)
        .map(|p| to_bevy([0.0, p[0], p[1]]))
        .collect();
    gizmos.linestrip(pts, Color::srgb(0.1, 0.8, 0.2));
    // Contact points and forces on the pipes (the simulator's; a real robot has no
    // contact sensors).
    for c in &f.contacts {
        let p = to_bevy(c.point);
        let n = to_bevy(c.normal);
        gizmos.sphere(
            Isometry3d::from_translation(p),
            0.006,
            Color::srgb(1.0, 0.9, 0.0),
        );
        gizmos.arrow(
            p,
            p + n * (0.01 * c.force_n as f32).min(0.3),
            Color::srgb(1.0, 0.3, 0.0),
        );
    }
}
