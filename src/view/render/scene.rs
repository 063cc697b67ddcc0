//! The rack, the floor, the lights and the links, which follow the frame (`ScenePlugin`).

use crate::view::render::{
    Frame, LinkMaterials, LinkVisual, OrbitCamera, Support, ViewConfig, ViewSet,
    sim_to_bevy_rotation, to_bevy,
};
use bevy::prelude::*;

/// The rack, the floor, the lights and the links; the links follow the frame.
pub(super) struct ScenePlugin;
impl Plugin for ScenePlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<LinkMaterials>()
            .add_systems(Startup, setup_scene)
            .add_systems(
                Update,
                (sync_links, lighten_for_a_software_renderer).in_set(ViewSet::Scene),
            );
    }
}

/// On a software renderer (wgpu's `DeviceType::Cpu`: Mesa's llvmpipe/lavapipe, SwiftShader)
/// the sun's cascaded shadow maps and 4× MSAA are most of each frame: the viewer turns both off
/// once the adapter is known, and says so once. Measured under Xvfb with lavapipe on 2 cores,
/// 640 × 360, a robot on a virtual bus: 446 ms a frame with them, 149 ms without.
pub(super) fn lighten_for_a_software_renderer(
    adapter: Option<Res<bevy::render::renderer::RenderAdapterInfo>>,
    mut done: Local<bool>,
    mut lights: Query<&mut DirectionalLight>,
    mut msaa: Query<&mut Msaa, With<Camera3d>>,
) {
    let Some(adapter) = adapter else {
        return;
    };
    if *done {
        return;
    }
    *done = true;
    // wgpu's `DeviceType` is not re-exported by bevy; its Debug name is its variant's.
    if format!("{:?}", adapter.device_type) != "Cpu" {
        return;
    }
    for mut light in &mut lights {
        light.shadow_maps_enabled = false;
    }
    for mut m in &mut msaa {
        *m = Msaa::Off;
    }
    eprintln!(
        "view: software renderer ({}): shadows and anti-aliasing off for speed",
        adapter.name
    );
}

pub(super) fn setup_scene(
    mut commands: Commands,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    frame: Res<Frame>,
    config: Res<ViewConfig>,
    mut link_materials: ResMut<LinkMaterials>,
) {
    let scene = &config.0.scene;
    let f = &frame.0;
    let metal = materials.add(StandardMaterial {
        base_color: Color::srgb(0.72, 0.74, 0.78),
        metallic: 0.9,
        perceptual_roughness: 0.28,
        ..default()
    });
    let support = materials.add(StandardMaterial {
        base_color: Color::srgb(0.25, 0.27, 0.30),
        metallic: 0.6,
        perceptual_roughness: 0.5,
        ..default()
    });
    let floor = materials.add(StandardMaterial {
        base_color: Color::srgb(0.45, 0.47, 0.45),
        perceptual_roughness: 0.9,
        ..default()
    });
    let ring = materials.add(StandardMaterial {
        base_color: Color::srgb(0.95, 0.62, 0.10),
        perceptual_roughness: 0.95,
        ..default()
    });
    let pitch_mark = materials.add(StandardMaterial {
        base_color: Color::srgb(0.85, 0.15, 0.10),
        ..default()
    });
    let yaw_mark = materials.add(StandardMaterial {
        base_color: Color::srgb(0.10, 0.65, 0.85),
        ..default()
    });

    // The rack: pipes along bevy z, two supports at their ends, a floor.
    let len = scene.rack.pipe_length_m as f32;
    let top = f.pipes.iter().map(|p| p.z).fold(0.0, f64::max) as f32 + 0.2;
    for p in &f.pipes {
        commands.spawn((
            Mesh3d(meshes.add(Cylinder::new(p.radius as f32, len))),
            MeshMaterial3d(metal.clone()),
            Transform::from_translation(to_bevy([0.0, p.y, p.z]))
                .with_rotation(Quat::from_rotation_x(std::f32::consts::FRAC_PI_2)),
        ));
    }
    for side in [-1.0f32, 1.0] {
        commands.spawn((
            Mesh3d(meshes.add(Cuboid::new(0.05, top, 0.05))),
            MeshMaterial3d(support.clone()),
            Transform::from_xyz(0.0, top / 2.0, side * (len / 2.0 + 0.03)),
            Support(side),
        ));
    }
    commands.spawn((
        Mesh3d(meshes.add(Plane3d::default().mesh().size(4.0, 4.0))),
        MeshMaterial3d(floor),
        Transform::default(),
    ));

    // The snake: one capsule per module, its sponge-rubber ring, joint markers (red pitch,
    // blue yaw). Links are not bevy children of each other; markers are children of a link.
    let r = scene.robot.radius_m as f32;
    for (i, pose) in f.links.iter().enumerate() {
        let shade = if i % 2 == 0 { 0.22 } else { 0.30 };
        let mat = materials.add(StandardMaterial {
            base_color: Color::srgb(shade, shade + 0.03, shade + 0.10),
            metallic: 0.3,
            perceptual_roughness: 0.5,
            ..default()
        });
        link_materials.0.push(mat.clone());
        let hl = pose.half_len as f32;
        commands
            .spawn((
                Mesh3d(meshes.add(Capsule3d::new(r * 0.92, 2.0 * hl))),
                MeshMaterial3d(mat),
                Transform::default(),
                LinkVisual(i),
            ))
            .with_children(|c| {
                c.spawn((
                    Mesh3d(meshes.add(Torus {
                        minor_radius: 0.2 * r,
                        major_radius: 0.85 * r,
                    })),
                    MeshMaterial3d(ring.clone()),
                    Transform::default(),
                ));
                if i + 1 < f.links.len() {
                    let pitch = crate::scene::Robot::is_pitch(i);
                    c.spawn((
                        Mesh3d(meshes.add(Sphere::new(0.35 * r))),
                        MeshMaterial3d(if pitch {
                            pitch_mark.clone()
                        } else {
                            yaw_mark.clone()
                        }),
                        Transform::from_xyz(
                            if pitch { 0.9 * r } else { 0.0 },
                            hl,
                            if pitch { 0.0 } else { 0.9 * r },
                        ),
                    ));
                }
            });
    }

    commands.spawn((
        DirectionalLight {
            illuminance: 9000.0,
            shadow_maps_enabled: true,
            ..default()
        },
        Transform::from_xyz(2.0, 4.0, 3.0).looking_at(Vec3::new(0.0, 1.0, 0.0), Vec3::Y),
    ));
    let target = Vec3::new(
        0.0,
        (scene.rack.bottom_z_m + scene.rack.pitch_m() * scene.rack.pipes as f64 / 2.0) as f32,
        0.0,
    );
    commands.spawn((
        Camera3d::default(),
        Transform::default(),
        OrbitCamera {
            target,
            yaw: 0.6,
            pitch: 0.15,
            distance: 1.9,
            follow: true,
            side: config.0.side_view,
        },
    ));
}

pub(super) fn sync_links(frame: Res<Frame>, mut links: Query<(&LinkVisual, &mut Transform)>) {
    let poses = &frame.0.links;
    let m = sim_to_bevy_rotation();
    for (l, mut t) in links.iter_mut() {
        if let Some(p) = poses.get(l.0) {
            let q = Quat::from_xyzw(
                p.rotation[0] as f32,
                p.rotation[1] as f32,
                p.rotation[2] as f32,
                p.rotation[3] as f32,
            );
            t.translation = to_bevy(p.center);
            t.rotation = m * q * m.inverse();
        }
    }
}
