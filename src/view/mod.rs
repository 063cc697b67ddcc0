//! `pipesnake view`: the 3D viewer (feature `render`). A bevy PBR render of the rack and the
//! snake over the same `SimPlugin` as the headless trials, with an orbit camera, a HUD, live
//! torque bars and a plot of the 3rd pitch joint, overlays, keyboard and gamepad teleop, and a
//! screenshot mode for machines without a screen (Xvfb, Mesa's software Vulkan).
//!
//! The simulation stays on its fixed step (`FixedUpdate`) whatever the frame rate: rendering
//! reads the physics state, never writes it, so a seed gives the same physics in the viewer
//! as headless (pausing, slow motion and single steps change only when steps happen).

use crate::control::{HybridController, Mode};
use crate::gait::Direction;
use crate::sim::trial::{self, TrialSpec};
use crate::sim::{Brain, Physics, Servos, SimPlugin, TrialState};
use crate::teleop::{self, Action};
use bevy::input::mouse::{AccumulatedMouseMotion, AccumulatedMouseScroll};
use bevy::prelude::*;
use bevy::render::view::screenshot::{Capturing, Screenshot, save_to_disk};
use std::path::PathBuf;

/// How to open the viewer.
#[derive(Debug, Clone)]
pub struct ViewOptions {
    pub spec: TrialSpec,
    pub paused: bool,
    /// Render `frames` frames, save the last as this PNG, exit.
    pub screenshot: Option<PathBuf>,
    pub frames: u32,
    pub size: (u32, u32),
}

/// Sim (x along the pipes, y across, z up) to bevy (y up): x_b = y, y_b = z, z_b = x.
fn to_bevy(p: [f64; 3]) -> Vec3 {
    Vec3::new(p[1] as f32, p[2] as f32, p[0] as f32)
}

fn sim_to_bevy_rotation() -> Quat {
    Quat::from_mat3(&Mat3::from_cols(Vec3::Z, Vec3::X, Vec3::Y))
}

#[derive(Component)]
struct LinkVisual(usize);

#[derive(Component)]
struct HudText;

#[derive(Component)]
struct HelpText;

#[derive(Component)]
struct TorqueBar(usize);

#[derive(Component)]
struct PlotDot(usize, usize);

#[derive(Component)]
struct OrbitCamera {
    target: Vec3,
    yaw: f32,
    pitch: f32,
    distance: f32,
    follow: bool,
    side: bool,
}

const PLOT_SAMPLES: usize = 120;
const PLOT_W: f32 = 360.0;
const PLOT_H: f32 = 130.0;

#[derive(Resource)]
struct ViewState {
    opts: ViewOptions,
    overlays: bool,
    frames: u32,
    frame_time_sum: f64,
    screenshot_taken: bool,
    shots: u32,
    plot: std::collections::VecDeque<[f32; 3]>,
    link_materials: Vec<Handle<StandardMaterial>>,
    slow: bool,
}

/// Whether a window can be opened here.
pub fn display_available() -> bool {
    ["DISPLAY", "WAYLAND_DISPLAY"]
        .iter()
        .any(|v| std::env::var_os(v).is_some_and(|s| !s.is_empty()))
}

/// Opens the viewer (blocks until it is closed or the screenshot is written).
pub fn run(opts: ViewOptions) -> Result<(), String> {
    if !display_available() {
        return Err(match &opts.screenshot {
            None => "pipesnake view needs a display (no DISPLAY or WAYLAND_DISPLAY is set). Without a screen, render to a file under Xvfb: \
                     xvfb-run -a pipesnake view --screenshot shot.png (or run trials headless: pipesnake run, pipesnake experiment)"
                .into(),
            Some(_) => "pipesnake view --screenshot needs an X server: run it under Xvfb, e.g. \
                        xvfb-run -a -s \"-screen 0 1920x1080x24\" pipesnake view --screenshot shot.png (Debian: apt-get install xvfb mesa-vulkan-drivers)"
                .into(),
        });
    }
    let (w, h) = opts.size;
    let mut app = App::new();
    app.add_plugins(DefaultPlugins.set(WindowPlugin {
        primary_window: Some(Window {
            title: "pipesnake — hybrid force–position control in crowded pipes".into(),
            resolution: (w, h).into(),
            ..default()
        }),
        ..default()
    }))
    .add_plugins(SimPlugin {
        spec: opts.spec.clone(),
    })
    .insert_resource(ClearColor(Color::srgb(0.80, 0.84, 0.88)))
    .insert_resource(GlobalAmbientLight {
        color: Color::WHITE,
        brightness: 350.0,
        ..default()
    })
    .insert_resource(ViewState {
        opts: opts.clone(),
        overlays: false,
        frames: 0,
        frame_time_sum: 0.0,
        screenshot_taken: false,
        shots: 0,
        plot: Default::default(),
        link_materials: Vec::new(),
        slow: false,
    })
    .add_systems(Startup, (setup_scene, setup_hud))
    .add_systems(
        Update,
        (
            teleop_input,
            sync_links,
            camera_control,
            update_hud,
            overlays,
            screenshot_mode,
        )
            .chain(),
    );
    if opts.paused {
        app.add_systems(Startup, |mut t: ResMut<Time<Virtual>>| t.pause());
    }
    match app.run() {
        AppExit::Success => Ok(()),
        AppExit::Error(code) => Err(format!("the viewer failed (code {code})")),
    }
}

fn setup_scene(
    mut commands: Commands,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    physics: Res<Physics>,
    state: Res<TrialState>,
    mut view: ResMut<ViewState>,
) {
    let scene = &state.spec.scene;
    let w = &physics.0;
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
    let top = w.pipes().iter().map(|p| p.z).fold(0.0, f64::max) as f32 + 0.2;
    for p in w.pipes() {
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
    for (i, pose) in w.link_poses().iter().enumerate() {
        let shade = if i % 2 == 0 { 0.22 } else { 0.30 };
        let mat = materials.add(StandardMaterial {
            base_color: Color::srgb(shade, shade + 0.03, shade + 0.10),
            metallic: 0.3,
            perceptual_roughness: 0.5,
            ..default()
        });
        view.link_materials.push(mat.clone());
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
                if i + 1 < w.link_poses().len() {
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
            side: false,
        },
    ));
}

fn text_font(size: f32) -> TextFont {
    TextFont::from_font_size(size)
}

fn setup_hud(mut commands: Commands, servos: Res<Servos>) {
    commands.spawn((
        Text::new(""),
        text_font(15.0),
        TextColor(Color::srgb(0.05, 0.05, 0.08)),
        Node {
            position_type: PositionType::Absolute,
            top: px(8),
            left: px(10),
            ..default()
        },
        HudText,
    ));
    commands.spawn((
        Text::new(teleop::help_text()),
        text_font(13.0),
        TextColor(Color::WHITE),
        BackgroundColor(Color::srgba(0.0, 0.0, 0.0, 0.7)),
        Node {
            position_type: PositionType::Absolute,
            top: px(180),
            left: px(10),
            padding: UiRect::all(px(8)),
            ..default()
        },
        Visibility::Hidden,
        HelpText,
    ));
    // Torque bars, one per joint, along the bottom.
    commands
        .spawn(Node {
            position_type: PositionType::Absolute,
            bottom: px(10),
            left: px(10),
            height: px(70),
            align_items: AlignItems::FlexEnd,
            column_gap: px(3),
            ..default()
        })
        .with_children(|c| {
            for j in 0..servos.units.len() {
                c.spawn((
                    Node {
                        width: px(9),
                        height: px(2),
                        ..default()
                    },
                    BackgroundColor(Color::srgb(0.2, 0.6, 0.3)),
                    TorqueBar(j),
                ));
            }
        });
    // The 3rd pitch joint's plot: command angle, actual angle, torque (bottom right).
    commands
        .spawn((
            Node {
                position_type: PositionType::Absolute,
                bottom: px(10),
                right: px(10),
                width: px(PLOT_W),
                height: px(PLOT_H),
                ..default()
            },
            BackgroundColor(Color::srgba(1.0, 1.0, 1.0, 0.75)),
        ))
        .with_children(|c| {
            c.spawn((
                Text::new("3rd pitch joint: goal angle (blue), actual angle (orange), input torque (green)"),
                text_font(11.0),
                TextColor(Color::srgb(0.1, 0.1, 0.1)),
                Node { position_type: PositionType::Absolute, top: px(2), left: px(4), ..default() },
            ));
            let colors = [
                Color::srgb(0.17, 0.48, 0.71),
                Color::srgb(0.84, 0.38, 0.15),
                Color::srgb(0.10, 0.59, 0.25),
            ];
            for (s, color) in colors.iter().enumerate() {
                for k in 0..PLOT_SAMPLES {
                    c.spawn((
                        Node {
                            position_type: PositionType::Absolute,
                            width: px(3),
                            height: px(3),
                            ..default()
                        },
                        BackgroundColor(*color),
                        PlotDot(s, k),
                    ));
                }
            }
        });
}

fn actions(keys: &ButtonInput<KeyCode>, pads: &Query<&Gamepad>) -> Vec<Action> {
    let key_map = [
        (KeyCode::Space, Action::ToggleWave),
        (KeyCode::ArrowUp, Action::Up),
        (KeyCode::ArrowDown, Action::Down),
        (KeyCode::Equal, Action::Faster),
        (KeyCode::NumpadAdd, Action::Faster),
        (KeyCode::Minus, Action::Slower),
        (KeyCode::NumpadSubtract, Action::Slower),
        (KeyCode::BracketRight, Action::RUp),
        (KeyCode::BracketLeft, Action::RDown),
        (KeyCode::KeyM, Action::CycleMode),
        (KeyCode::KeyR, Action::Reset),
        (KeyCode::KeyP, Action::Pause),
        (KeyCode::KeyN, Action::Step),
        (KeyCode::KeyT, Action::SlowMotion),
        (KeyCode::KeyO, Action::ToggleOverlays),
        (KeyCode::F12, Action::Screenshot),
        (KeyCode::KeyH, Action::Help),
        (KeyCode::KeyF, Action::FollowHead),
        (KeyCode::KeyV, Action::SideView),
    ];
    let pad_map = [
        (GamepadButton::Start, Action::ToggleWave),
        (GamepadButton::DPadUp, Action::Up),
        (GamepadButton::DPadDown, Action::Down),
        (GamepadButton::DPadRight, Action::Faster),
        (GamepadButton::DPadLeft, Action::Slower),
        (GamepadButton::RightTrigger, Action::RUp),
        (GamepadButton::LeftTrigger, Action::RDown),
        (GamepadButton::North, Action::CycleMode),
        (GamepadButton::Select, Action::Reset),
        (GamepadButton::East, Action::Pause),
        (GamepadButton::West, Action::Step),
        (GamepadButton::South, Action::SlowMotion),
        (GamepadButton::RightTrigger2, Action::ToggleOverlays),
        (GamepadButton::LeftTrigger2, Action::Screenshot),
        (GamepadButton::Mode, Action::Help),
        (GamepadButton::RightThumb, Action::FollowHead),
        (GamepadButton::LeftThumb, Action::SideView),
    ];
    let mut out: Vec<Action> = key_map
        .iter()
        .filter(|(k, _)| keys.just_pressed(*k))
        .map(|(_, a)| *a)
        .collect();
    // Pads plugged in or out while running come and go from this query.
    for pad in pads.iter() {
        out.extend(
            pad_map
                .iter()
                .filter(|(b, _)| pad.just_pressed(*b))
                .map(|(_, a)| *a),
        );
    }
    out
}

#[allow(clippy::too_many_arguments)]
fn teleop_input(
    mut commands: Commands,
    keys: Res<ButtonInput<KeyCode>>,
    pads: Query<&Gamepad>,
    mut brain: ResMut<Brain>,
    mut servos: ResMut<Servos>,
    mut state: ResMut<TrialState>,
    mut time: ResMut<Time<Virtual>>,
    mut view: ResMut<ViewState>,
    mut help: Query<&mut Visibility, With<HelpText>>,
    mut cams: Query<&mut OrbitCamera>,
) {
    for a in actions(&keys, &pads) {
        match a {
            Action::ToggleWave => brain.drive.running = !brain.drive.running,
            Action::Up => brain.drive.direction = Direction::Up,
            Action::Down => brain.drive.direction = Direction::Down,
            Action::Faster | Action::Slower => {
                brain.drive.speed = teleop::adjust_speed(brain.drive.speed, a == Action::Faster)
            }
            Action::RUp | Action::RDown => {
                let r = teleop::adjust_r(brain.controller.r(), a == Action::RUp);
                brain.controller.set_r(r);
            }
            Action::CycleMode => {
                let mode = brain.controller.mode().next();
                let mut c = HybridController::new(&state.spec.scene, mode);
                if mode == Mode::Hybrid {
                    c.set_r(state.spec.scene.controller.ratio_r);
                }
                brain.controller = c;
                state.spec.mode = mode;
                // As on the robot: torque off, new operating mode, torque on.
                for u in servos.units.iter_mut() {
                    let on = u.torque_enabled();
                    u.set_torque_enabled(false);
                    let _ = u.set_mode(mode.operating_mode());
                    u.set_torque_enabled(on);
                }
            }
            Action::Reset => {
                let parts = trial::build(&state.spec);
                commands.insert_resource(parts.physics);
                commands.insert_resource(parts.servos);
                commands.insert_resource(parts.brain);
                commands.insert_resource(parts.noise);
                commands.insert_resource(parts.state);
            }
            Action::Pause => {
                if time.is_paused() {
                    time.unpause();
                } else {
                    time.pause();
                }
            }
            Action::Step => {
                if time.is_paused() {
                    commands.run_schedule(FixedUpdate);
                }
            }
            Action::SlowMotion => {
                view.slow = !view.slow;
                time.set_relative_speed(if view.slow { 0.25 } else { 1.0 });
            }
            Action::ToggleOverlays => view.overlays = !view.overlays,
            Action::Screenshot => {
                view.shots += 1;
                let path = format!("pipesnake-{:03}.png", view.shots);
                info!("saving {path}");
                commands
                    .spawn(Screenshot::primary_window())
                    .observe(save_to_disk(path));
            }
            Action::Help => {
                for mut v in help.iter_mut() {
                    *v = if *v == Visibility::Hidden {
                        Visibility::Visible
                    } else {
                        Visibility::Hidden
                    };
                }
            }
            Action::FollowHead => {
                for mut c in cams.iter_mut() {
                    c.follow = !c.follow;
                }
            }
            Action::SideView => {
                for mut c in cams.iter_mut() {
                    c.side = !c.side;
                }
            }
        }
    }
}

fn sync_links(physics: Res<Physics>, mut links: Query<(&LinkVisual, &mut Transform)>) {
    let poses = physics.0.link_poses();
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

fn camera_control(
    buttons: Res<ButtonInput<MouseButton>>,
    motion: Res<AccumulatedMouseMotion>,
    scroll: Res<AccumulatedMouseScroll>,
    physics: Res<Physics>,
    mut cams: Query<(&mut OrbitCamera, &mut Transform)>,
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
            // The middle of the body, between head and tail.
            let (h, t) = (physics.0.head(), physics.0.tail());
            let mid = to_bevy([
                0.5 * (h[0] + t[0]),
                0.5 * (h[1] + t[1]),
                0.5 * (h[2] + t[2]),
            ]);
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
    }
}

#[allow(clippy::too_many_arguments)]
fn update_hud(
    brain: Res<Brain>,
    servos: Res<Servos>,
    state: Res<TrialState>,
    time: Res<Time<Real>>,
    virt: Res<Time<Virtual>>,
    mut view: ResMut<ViewState>,
    mut text: Query<&mut Text, With<HudText>>,
    mut bars: Query<(&TorqueBar, &mut Node, &mut BackgroundColor), Without<PlotDot>>,
    mut dots: Query<(&PlotDot, &mut Node), Without<TorqueBar>>,
) {
    let dt = time.delta_secs_f64();
    view.frames += 1;
    view.frame_time_sum += dt;
    let tau_max = state.spec.scene.robot.tau_max_nm;
    let settle = brain.gait.settle_s();
    let wave_t = state.wave_time(settle);
    let v = if wave_t > 0.0 {
        state.travel_m / wave_t
    } else {
        0.0
    };
    let rtf = if dt > 0.0 {
        virt.delta_secs_f64() / dt
    } else {
        0.0
    };
    let overloads = servos.units.iter().filter(|u| u.alert()).count();
    let status = match &state.end {
        Some(e) => format!("ended: {e}"),
        None if virt.is_paused() => "paused".into(),
        None if !brain.drive.running => "wave stopped".into(),
        None => "running".into(),
    };
    for mut t in text.iter_mut() {
        *t = Text::new(format!(
            "sim time {:6.2} s   real-time factor {:4.2}   frame {:5.1} ms\n\
             controller {}   r = {:.1}   direction {}   speed x{:.2}   {}\n\
             head travel {:+.3} / {:.3} m   velocity {:.4} m/s (no-slip {:.4})\n\
             motors in overload: {}   seed {}   H: help",
            state.sim_time,
            rtf,
            1000.0 * dt,
            brain.controller.mode().name(),
            brain.controller.r(),
            brain.drive.direction.name(),
            brain.drive.speed,
            status,
            state.travel_m,
            state.course_travel_m,
            v,
            brain.gait.noslip_velocity_mps() * brain.drive.speed,
            overloads,
            state.spec.seed,
        ));
    }
    for (b, mut node, mut color) in bars.iter_mut() {
        let Some(u) = servos.units.get(b.0) else {
            continue;
        };
        let f = (u.torque_nm().abs() / tau_max).min(1.0) as f32;
        node.height = px(2.0 + 66.0 * f);
        // Green (no load) to amber (τ_max); red only for a motor in overload.
        *color = BackgroundColor(if u.alert() {
            Color::srgb(0.9, 0.0, 0.0)
        } else {
            Color::srgb(0.2 + 0.75 * f, 0.65 - 0.15 * f, 0.2 - 0.1 * f)
        });
    }
    // The plot of the 3rd pitch joint.
    if let Some(j) = brain.controller.trace().get(4) {
        view.plot.push_back([
            j.goal_angle as f32,
            j.actual_angle as f32,
            (j.input_torque / tau_max) as f32,
        ]);
        while view.plot.len() > PLOT_SAMPLES {
            view.plot.pop_front();
        }
    }
    let n = view.plot.len();
    for (d, mut node) in dots.iter_mut() {
        let Some(sample) = (d.1 < n).then(|| view.plot[d.1]) else {
            node.display = Display::None;
            continue;
        };
        node.display = Display::Flex;
        let y = match d.0 {
            0 | 1 => sample[d.0] / 1.6,
            _ => sample[2],
        };
        node.left = px(PLOT_W * d.1 as f32 / PLOT_SAMPLES as f32);
        node.top = px(PLOT_H * (0.5 - 0.45 * y.clamp(-1.0, 1.0)));
    }
}

fn overlays(
    view: Res<ViewState>,
    physics: Res<Physics>,
    brain: Res<Brain>,
    servos: Res<Servos>,
    state: Res<TrialState>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mut gizmos: Gizmos,
) {
    let tau_max = state.spec.scene.robot.tau_max_nm;
    for (i, h) in view.link_materials.iter().enumerate() {
        if let Some(mut m) = materials.get_mut(h) {
            let shade = if i % 2 == 0 { 0.22 } else { 0.30 };
            m.base_color = if view.overlays {
                // Torque heat map: the larger |τ| of the link's joints, blue (0) to red (τ_max).
                let t = [i.checked_sub(1), Some(i)]
                    .iter()
                    .flatten()
                    .filter_map(|&j| servos.units.get(j))
                    .map(|u| u.torque_nm().abs())
                    .fold(0.0, f64::max);
                let f = (t / tau_max).min(1.0) as f32;
                Color::srgb(0.15 + 0.8 * f, 0.2, 0.8 - 0.7 * f)
            } else {
                Color::srgb(shade, shade + 0.03, shade + 0.10)
            };
        }
    }
    if !view.overlays {
        return;
    }
    // The nominal backbone through the rack.
    let b = brain.gait.backbone();
    let top = physics.0.pipes().iter().map(|p| p.z).fold(0.0, f64::max) + b.pitch;
    let pts: Vec<Vec3> = (0..2000)
        .map(|k| k as f64 * 0.002)
        .map(|u| b.point(u))
        .take_while(|p| p[1] < top)
        .map(|p| to_bevy([0.0, p[0], p[1]]))
        .collect();
    gizmos.linestrip(pts, Color::srgb(0.1, 0.8, 0.2));
    // Contact points and forces on the pipes.
    for c in physics.0.contacts() {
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

fn screenshot_mode(
    mut commands: Commands,
    mut view: ResMut<ViewState>,
    capturing: Query<(), With<Capturing>>,
    mut exit: MessageWriter<AppExit>,
) {
    let Some(path) = view.opts.screenshot.clone() else {
        return;
    };
    if !view.screenshot_taken && view.frames >= view.opts.frames {
        view.screenshot_taken = true;
        commands
            .spawn(Screenshot::primary_window())
            .observe(save_to_disk(path.clone()));
        return;
    }
    if view.screenshot_taken && capturing.is_empty() && path.exists() {
        let mean_ms = 1000.0 * view.frame_time_sum / view.frames.max(1) as f64;
        eprintln!(
            "screenshot: {} after {} frames, mean frame time {:.1} ms ({:.1} fps)",
            path.display(),
            view.frames,
            mean_ms,
            1000.0 / mean_ms.max(1e-9)
        );
        exit.write(AppExit::Success);
    }
    if view.frames > view.opts.frames + 600 {
        eprintln!("screenshot: nothing written after 600 more frames");
        exit.write(AppExit::error());
    }
}
