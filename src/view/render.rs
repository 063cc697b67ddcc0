//! The viewer's bevy app (feature `render`).

use crate::control::Applied;
use crate::scene::Scene;
use crate::sim::trial;
use crate::sim::{Brain, Physics, Servos, SimPlugin, TrialState};
use crate::state::{LiveRx, PoseSource, Snapshot};
use crate::teleop::{self, Action, Button, Key};
use bevy::asset::RenderAssetUsages;
use bevy::input::mouse::{AccumulatedMouseMotion, AccumulatedMouseScroll};
use bevy::prelude::*;
use bevy::render::render_resource::{Extent3d, TextureDimension, TextureFormat};
use bevy::render::view::screenshot::{Capturing, Screenshot, save_to_disk};
use std::path::PathBuf;

use super::live_plot::{LivePlot, PlotLabels, PlotSample};
use super::{Source, ViewError, display_available};

/// How to open the viewer.
#[derive(Clone)]
pub struct ViewOptions {
    /// What to show.
    pub source: Source,
    /// The scene (rack, robot) of the source.
    pub scene: Scene,
    /// Start paused.
    pub paused: bool,
    /// Render `frames` frames, save the last as this PNG, exit.
    pub screenshot: Option<PathBuf>,
    /// Frames to render before the screenshot.
    pub frames: u32,
    /// Window size, pixels.
    pub size: (u32, u32),
    /// The viewer closes when this is set (Ctrl-C, or the operator stopped the drive).
    pub close_when: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    /// Open in the fixed side view (V toggles it).
    pub side_view: bool,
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

/// The live plot's image.
#[derive(Component)]
struct PlotImage;

/// A support post of the rack, at this end of the pipes (bevy z sign).
#[derive(Component)]
struct Support(f32);

#[derive(Component)]
struct OrbitCamera {
    target: Vec3,
    yaw: f32,
    pitch: f32,
    distance: f32,
    follow: bool,
    side: bool,
}

/// The live plot's time window, s.
const PLOT_WINDOW_S: f64 = 10.0;
/// The torque bars' height at τ_max, px.
const BAR_FULL: f32 = 66.0;

/// The live plot's size for a window of `size` pixels: a third of its width, 300–520 px,
/// half as high.
fn plot_size(size: (u32, u32)) -> (u32, u32) {
    let w = (size.0 as f32 * 0.34).clamp(300.0, 520.0) as u32;
    (w, w / 2)
}

/// The source's state this frame.
#[derive(Resource)]
struct Frame(Snapshot);

/// The live source's channel.
#[derive(Resource)]
struct Live(LiveRx);

/// The actions pressed this frame.
#[derive(Resource, Default)]
struct Pressed(Vec<Action>);

/// The viewer's options, as opened (read by every plugin).
#[derive(Resource)]
struct ViewConfig(ViewOptions);

/// A message of the viewer's own (an action not available for this source) and when, s.
#[derive(Resource, Default)]
struct Note(Option<(String, f64)>);

/// Overlays (contacts, forces, torque heat map, backbone) shown.
#[derive(Resource, Default)]
struct OverlaysOn(bool);

/// Frames rendered and their summed time, s (the screenshot mode's count and fps).
#[derive(Resource, Default)]
struct FrameStats {
    frames: u32,
    time_sum: f64,
}

/// Screenshots: the `--screenshot` one taken, and how many F12 has saved.
#[derive(Resource, Default)]
struct Shots {
    taken: bool,
    saved: u32,
}

/// The live plot of the 3rd pitch joint ([`LivePlot`]), the image it is drawn into, and the
/// tick labels of its last drawing (the screenshot mode reports them).
#[derive(Resource)]
struct Plot {
    live: LivePlot,
    image: Handle<Image>,
    size: (u32, u32),
    labels: Option<PlotLabels>,
}

/// The links' materials (the torque heat map recolours them).
#[derive(Resource, Default)]
struct LinkMaterials(Vec<Handle<StandardMaterial>>);

/// Slow motion (¼ speed) on.
#[derive(Resource, Default)]
struct SlowMotion(bool);

/// The order of the viewer's systems each frame, as `SimSet` orders the simulator's.
#[derive(SystemSet, Debug, Clone, PartialEq, Eq, Hash)]
enum ViewSet {
    /// Keys and pads into this frame's actions.
    Input,
    /// The actions applied: to the simulator, the live source's driver, the viewer.
    Actions,
    /// The source's state into this frame's snapshot.
    Frame,
    /// The 3D scene follows the snapshot.
    Scene,
    /// The orbit camera.
    Camera,
    /// HUD text, torque bars, the plot.
    Hud,
    /// Overlays.
    Overlays,
    /// The screenshot mode and closing.
    Screenshot,
}

/// Keys and gamepads into [`Pressed`].
struct InputPlugin;
impl Plugin for InputPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<Pressed>()
            .add_systems(Update, collect_input.in_set(ViewSet::Input));
    }
}

/// The operator's actions: the simulator's, the live source's, the viewer's own.
struct ActionsPlugin;
impl Plugin for ActionsPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<Note>()
            .init_resource::<SlowMotion>()
            .add_systems(
                Update,
                (
                    sim_actions.run_if(resource_exists::<Physics>),
                    live_actions.run_if(resource_exists::<Live>),
                    view_actions,
                )
                    .chain()
                    .in_set(ViewSet::Actions),
            );
    }
}

/// The source (in-app simulator or live) into [`Frame`] each frame.
struct FramePlugin;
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

/// The rack, the floor, the lights and the links; the links follow the frame.
struct ScenePlugin;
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
fn lighten_for_a_software_renderer(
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

/// The orbit camera (mouse), following the body or in the fixed side view.
struct CameraPlugin;
impl Plugin for CameraPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(Update, camera_control.in_set(ViewSet::Camera));
    }
}

/// HUD text, help, torque bars and the live plot.
struct HudPlugin;
impl Plugin for HudPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(Startup, setup_hud)
            .add_systems(Update, update_hud.in_set(ViewSet::Hud));
    }
}

/// Contacts and forces, the torque heat map, the nominal backbone (O).
struct OverlayPlugin;
impl Plugin for OverlayPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<OverlaysOn>()
            .add_systems(Update, overlays.in_set(ViewSet::Overlays));
    }
}

/// `--screenshot`: render, save, exit; and closing when the source asks.
struct ScreenshotPlugin;
impl Plugin for ScreenshotPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<FrameStats>()
            .init_resource::<Shots>()
            .add_systems(
                Update,
                (count_frames, screenshot_mode)
                    .chain()
                    .in_set(ViewSet::Screenshot),
            );
    }
}

/// Opens the viewer (blocks until it is closed or the screenshot is written).
pub fn run(opts: ViewOptions) -> Result<(), ViewError> {
    run_app(app(opts)?)
}

/// Runs a viewer's app (from [`app`], with more plugins added, e.g. the serial plugin)
/// until it is closed or the screenshot is written; the app is dropped before this returns.
pub fn run_app(mut app: App) -> Result<(), ViewError> {
    let exit = app.run();
    drop(app);
    match exit {
        AppExit::Success => Ok(()),
        AppExit::Error(code) => Err(ViewError::Failed(code.get())),
    }
}

/// The viewer's app for `opts`: the window, the source and the viewer's plugins.
pub fn app(opts: ViewOptions) -> Result<App, ViewError> {
    if !display_available() {
        return Err(ViewError::NoDisplay {
            screenshot: opts.screenshot.is_some(),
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
    .insert_resource(ClearColor(Color::srgb(0.80, 0.84, 0.88)))
    .insert_resource(GlobalAmbientLight {
        color: Color::WHITE,
        brightness: 350.0,
        ..default()
    })
    .insert_resource(ViewConfig(opts.clone()))
    .configure_sets(
        Update,
        (
            ViewSet::Input,
            ViewSet::Actions,
            ViewSet::Frame,
            ViewSet::Scene,
            ViewSet::Camera,
            ViewSet::Hud,
            ViewSet::Overlays,
            ViewSet::Screenshot,
        )
            .chain(),
    )
    .add_plugins((
        InputPlugin,
        ActionsPlugin,
        FramePlugin,
        ScenePlugin,
        CameraPlugin,
        HudPlugin,
        OverlayPlugin,
        ScreenshotPlugin,
    ));
    match &opts.source {
        Source::Sim(spec) => {
            app.add_plugins(SimPlugin { spec: spec.clone() });
            let frame = crate::sim::snapshot_of(app.world(), "simulation");
            app.insert_resource(Frame(frame));
        }
        Source::Live(rx) => {
            let first = rx.latest().ok_or(ViewError::SourceGone)?;
            app.insert_resource(Frame(first))
                .insert_resource(Live(rx.clone()));
        }
    }
    if opts.paused {
        app.add_systems(Startup, |mut t: ResMut<Time<Virtual>>| t.pause());
    }
    Ok(app)
}

fn setup_scene(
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

fn text_font(size: f32) -> TextFont {
    TextFont::from_font_size(size)
}

fn setup_hud(
    mut commands: Commands,
    frame: Res<Frame>,
    config: Res<ViewConfig>,
    mut images: ResMut<Assets<Image>>,
) {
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
    // Torque bars, one per joint, along the bottom: |torque| to scale, the limit τ_max
    // marked by a line across them at full height.
    let n = frame.0.torques.len();
    let bars_w = 12.0 * n as f32;
    let tau_max = config.0.scene.robot.tau_max_nm;
    let ink = TextColor(Color::srgb(0.1, 0.1, 0.12));
    commands
        .spawn(Node {
            position_type: PositionType::Absolute,
            bottom: px(10),
            left: px(10),
            width: px(bars_w + 40.0),
            height: px(BAR_FULL + 32.0),
            ..default()
        })
        .with_children(|c| {
            c.spawn(Node {
                position_type: PositionType::Absolute,
                bottom: px(0),
                left: px(0),
                height: px(BAR_FULL + 2.0),
                align_items: AlignItems::FlexEnd,
                column_gap: px(3),
                ..default()
            })
            .with_children(|c| {
                for j in 0..n {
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
            // The limit line (at τ_max, its value above it on the left) and the zero line
            // (its value on the right).
            for bottom in [BAR_FULL + 2.0, 0.0] {
                c.spawn((
                    Node {
                        position_type: PositionType::Absolute,
                        bottom: px(bottom),
                        left: px(0),
                        width: px(bars_w),
                        height: px(1),
                        ..default()
                    },
                    BackgroundColor(Color::srgb(0.75, 0.1, 0.1)),
                ));
            }
            for (label, node) in [
                (
                    format!("limit {tau_max:.1} Nm"),
                    Node {
                        position_type: PositionType::Absolute,
                        bottom: px(BAR_FULL + 4.0),
                        left: px(0),
                        ..default()
                    },
                ),
                (
                    "0 Nm".to_string(),
                    Node {
                        position_type: PositionType::Absolute,
                        bottom: px(-5.0),
                        left: px(bars_w + 4.0),
                        ..default()
                    },
                ),
                (
                    "|torque| per joint, head to tail".to_string(),
                    Node {
                        position_type: PositionType::Absolute,
                        top: px(0),
                        left: px(0),
                        ..default()
                    },
                ),
            ] {
                c.spawn((Text::new(label), text_font(11.0), ink, node));
            }
        });
    // The 3rd pitch joint's live plot (bottom right), drawn into an image each frame.
    let size = plot_size(config.0.size);
    let image = images.add(Image::new_fill(
        Extent3d {
            width: size.0,
            height: size.1,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        &[255, 255, 255, 200],
        TextureFormat::Rgba8UnormSrgb,
        RenderAssetUsages::MAIN_WORLD | RenderAssetUsages::RENDER_WORLD,
    ));
    commands.spawn((
        ImageNode::new(image.clone()),
        Node {
            position_type: PositionType::Absolute,
            bottom: px(10),
            right: px(10),
            width: px(size.0 as f32),
            height: px(size.1 as f32),
            ..default()
        },
        PlotImage,
    ));
    commands.insert_resource(Plot {
        live: LivePlot::new(PLOT_WINDOW_S, tau_max),
        image,
        size,
        labels: None,
    });
}

/// The bevy key codes of a teleop key.
fn key_codes(k: Key) -> &'static [KeyCode] {
    match k {
        Key::Space => &[KeyCode::Space],
        Key::ArrowUp => &[KeyCode::ArrowUp],
        Key::ArrowDown => &[KeyCode::ArrowDown],
        Key::Plus => &[KeyCode::Equal, KeyCode::NumpadAdd],
        Key::Minus => &[KeyCode::Minus, KeyCode::NumpadSubtract],
        Key::BracketRight => &[KeyCode::BracketRight],
        Key::BracketLeft => &[KeyCode::BracketLeft],
        Key::F12 => &[KeyCode::F12],
        Key::Letter(c) => match c {
            'M' => &[KeyCode::KeyM],
            'R' => &[KeyCode::KeyR],
            'P' => &[KeyCode::KeyP],
            'N' => &[KeyCode::KeyN],
            'T' => &[KeyCode::KeyT],
            'O' => &[KeyCode::KeyO],
            'H' => &[KeyCode::KeyH],
            'F' => &[KeyCode::KeyF],
            'V' => &[KeyCode::KeyV],
            _ => &[],
        },
    }
}

/// The bevy gamepad button of a teleop button.
fn pad_button(b: Button) -> GamepadButton {
    match b {
        Button::Start => GamepadButton::Start,
        Button::Select => GamepadButton::Select,
        Button::Mode => GamepadButton::Mode,
        Button::DPadUp => GamepadButton::DPadUp,
        Button::DPadDown => GamepadButton::DPadDown,
        Button::DPadLeft => GamepadButton::DPadLeft,
        Button::DPadRight => GamepadButton::DPadRight,
        Button::RightBumper => GamepadButton::RightTrigger,
        Button::LeftBumper => GamepadButton::LeftTrigger,
        Button::RightTrigger => GamepadButton::RightTrigger2,
        Button::LeftTrigger => GamepadButton::LeftTrigger2,
        Button::North => GamepadButton::North,
        Button::South => GamepadButton::South,
        Button::East => GamepadButton::East,
        Button::West => GamepadButton::West,
        Button::RightThumb => GamepadButton::RightThumb,
        Button::LeftThumb => GamepadButton::LeftThumb,
    }
}

/// The actions pressed this frame, on the keyboard and on every pad (pads plugged in or out
/// while running come and go from the query).
fn collect_input(
    keys: Res<ButtonInput<KeyCode>>,
    pads: Query<&Gamepad>,
    mut pressed: ResMut<Pressed>,
) {
    pressed.0.clear();
    for b in teleop::BINDINGS {
        let key = key_codes(b.key).iter().any(|k| keys.just_pressed(*k));
        let pad = pads.iter().any(|p| p.just_pressed(pad_button(b.button)));
        if key || pad {
            pressed.0.push(b.action);
        }
    }
}

/// Robot actions go to the live source's driver; simulator actions get a note.
fn live_actions(
    pressed: Res<Pressed>,
    live: Res<Live>,
    frame: Res<Frame>,
    time: Res<Time<Real>>,
    mut note: ResMut<Note>,
) {
    for &a in &pressed.0 {
        if !teleop::robot_action(a) {
            if matches!(a, Action::Reset | Action::Step | Action::SlowMotion) {
                note.0 = Some((
                    "reset, single step and slow motion are for the simulator".into(),
                    time.elapsed_secs_f64(),
                ));
            }
            continue;
        }
        if frame.0.drive.is_none() {
            note.0 = Some((
                format!(
                    "{}: read only here, not driven by this program",
                    frame.0.source
                ),
                time.elapsed_secs_f64(),
            ));
            continue;
        }
        live.0.send(a);
    }
}

/// The viewer's own actions, for every source.
fn view_actions(
    mut commands: Commands,
    pressed: Res<Pressed>,
    mut overlays: ResMut<OverlaysOn>,
    mut shots: ResMut<Shots>,
    mut help: Query<&mut Visibility, With<HelpText>>,
    mut cams: Query<&mut OrbitCamera>,
) {
    for &a in &pressed.0 {
        match a {
            Action::ToggleOverlays => overlays.0 = !overlays.0,
            Action::Screenshot => {
                shots.saved += 1;
                let path = format!("pipesnake-{:03}.png", shots.saved);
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
            _ => {}
        }
    }
}

/// The simulator's state into the frame.
fn sim_frame(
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
fn live_frame(live: Res<Live>, mut frame: ResMut<Frame>) {
    if let Some(s) = live.0.latest() {
        frame.0 = s;
    }
}

/// The simulator's actions: the drive, the controller, reset, pause, step, slow motion.
fn sim_actions(
    mut commands: Commands,
    pressed: Res<Pressed>,
    mut brain: ResMut<Brain>,
    mut servos: ResMut<Servos>,
    mut state: ResMut<TrialState>,
    mut time: ResMut<Time<Virtual>>,
    mut slow: ResMut<SlowMotion>,
) {
    for &a in &pressed.0 {
        // The control loop's actions mean what they mean on the robot (`ControlLoop::apply`);
        // the rest are the viewer's own.
        match brain.core.apply(a) {
            Applied::Changed => {}
            Applied::Mode { to, .. } => {
                state.spec.mode = to;
                // As on the robot: torque off, new operating mode, torque on.
                for u in servos.units.iter_mut() {
                    let on = u.torque_enabled();
                    u.set_torque_enabled(false);
                    let _ = u.set_mode(to.operating_mode());
                    u.set_torque_enabled(on);
                }
            }
            // The simulation's time can stop.
            Applied::Pause => {
                if time.is_paused() {
                    time.unpause();
                } else {
                    time.pause();
                }
            }
            Applied::NotMine => match a {
                Action::Reset => {
                    let parts = trial::build(&state.spec);
                    commands.insert_resource(parts.physics);
                    commands.insert_resource(parts.servos);
                    commands.insert_resource(parts.brain);
                    commands.insert_resource(parts.noise);
                    commands.insert_resource(parts.state);
                }
                Action::Step if time.is_paused() => commands.run_schedule(FixedUpdate),
                Action::SlowMotion => {
                    slow.0 = !slow.0;
                    time.set_relative_speed(if slow.0 { 0.25 } else { 1.0 });
                }
                _ => {}
            },
        }
    }
}

fn sync_links(frame: Res<Frame>, mut links: Query<(&LinkVisual, &mut Transform)>) {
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

fn camera_control(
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

/// Above this fit residual the HUD says the body is off the weave (measured on the
/// simulator: up to 40 mm at moments of a steady climb, 50–130 mm while the body sticks and
/// strains, where the pose estimate also degrades: `robot::pose`).
const OFF_THE_WEAVE_M: f64 = 0.045;

/// The HUD's text for a frame (`rtf`: the simulator's real-time factor, for the in-app sim).
fn hud_text(f: &Snapshot, rtf: Option<f64>, frame_ms: f64, note: Option<&str>) -> String {
    let speed = match rtf {
        Some(r) => format!("real-time factor {r:4.2}"),
        None if f.rate_hz > 0.0 => format!("loop {:5.1} Hz", f.rate_hz),
        None => String::new(),
    };
    let mut out = format!(
        "{}   time {:6.2} s   {}   frame {:5.1} ms\n",
        f.source, f.t, speed, frame_ms
    );
    match (f.controller, f.drive) {
        (Some((mode, r)), Some(d)) => {
            out += &format!(
                "controller {}   r = {:.1}   direction {}   speed x{:.2}   {}\n",
                mode.name(),
                r,
                d.direction.name(),
                d.speed,
                f.status
            )
        }
        _ => out += &format!("{}\n", f.status),
    }
    let estimated = matches!(f.pose, PoseSource::Estimated { .. });
    out += &format!(
        "head travel{} {:+.3}{} m   velocity {:.4} m/s{}\n",
        if estimated { " (estimated)" } else { "" },
        f.travel_m,
        if f.course_travel_m > 0.0 {
            format!(" / {:.3}", f.course_travel_m)
        } else {
            String::new()
        },
        f.velocity_mps,
        if f.noslip_mps > 0.0 {
            format!(" (no-slip {:.4})", f.noslip_mps)
        } else {
            String::new()
        }
    );
    if let PoseSource::Estimated { rms_m } = f.pose {
        out += &format!(
            "pose estimated from the joint angles; shape {:.1} mm rms off the weave{}\n",
            1e3 * rms_m,
            if rms_m > OFF_THE_WEAVE_M {
                ": straining, slipping or held"
            } else {
                ""
            }
        );
    }
    out += &format!("{}   H: help", f.detail);
    for n in [note, Some(f.note.as_str())].into_iter().flatten() {
        if !n.is_empty() {
            out += &format!("\n{n}");
        }
    }
    out
}

#[allow(clippy::too_many_arguments)]
fn update_hud(
    frame: Res<Frame>,
    sim: Option<Res<Physics>>,
    time: Res<Time<Real>>,
    virt: Res<Time<Virtual>>,
    config: Res<ViewConfig>,
    mut note: ResMut<Note>,
    mut plot: ResMut<Plot>,
    mut images: ResMut<Assets<Image>>,
    mut text: Query<&mut Text, With<HudText>>,
    mut bars: Query<(&TorqueBar, &mut Node, &mut BackgroundColor)>,
) {
    let f = &frame.0;
    let dt = time.delta_secs_f64();
    let tau_max = config.0.scene.robot.tau_max_nm;
    let rtf = sim.is_some().then(|| {
        if dt > 0.0 {
            virt.delta_secs_f64() / dt
        } else {
            0.0
        }
    });
    let now = time.elapsed_secs_f64();
    if note.0.as_ref().is_some_and(|(_, t)| now - t > 4.0) {
        note.0 = None;
    }
    let note = note.0.as_ref().map(|(n, _)| n.as_str());
    for mut t in text.iter_mut() {
        *t = Text::new(hud_text(f, rtf, 1000.0 * dt, note));
    }
    for (b, mut node, mut color) in bars.iter_mut() {
        let Some(tau) = f.torques.get(b.0) else {
            continue;
        };
        let alert = f.alerts.get(b.0).copied().unwrap_or(false);
        let x = (tau.abs() / tau_max).min(1.0) as f32;
        node.height = px(2.0 + BAR_FULL * x);
        // Green (no load) to amber (τ_max); red only for a motor in overload.
        *color = BackgroundColor(if alert {
            Color::srgb(0.9, 0.0, 0.0)
        } else {
            Color::srgb(0.2 + 0.75 * x, 0.65 - 0.15 * x, 0.2 - 0.1 * x)
        });
    }
    // The plot of the 3rd pitch joint.
    if let Some(j) = f.joints.get(4) {
        plot.live.push(PlotSample {
            t: f.t,
            goal: j.goal_angle,
            actual: j.actual_angle,
            torque: j.input_torque,
        });
    }
    let (w, h) = plot.size;
    match plot.live.draw_rgba(w, h, 215) {
        Ok((px, labels)) => {
            if let Some(mut img) = images.get_mut(&plot.image) {
                img.data = Some(px);
            }
            plot.labels = Some(labels);
        }
        Err(e) => {
            // A plot that cannot be drawn is said once, not a reason to stop the viewer.
            if plot.labels.is_some() {
                warn!("the live plot could not be drawn: {e}");
            }
            plot.labels = None;
        }
    }
}

fn overlays(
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

/// Counts the frames and their time (for the screenshot mode and its fps).
fn count_frames(time: Res<Time<Real>>, mut stats: ResMut<FrameStats>) {
    stats.frames += 1;
    stats.time_sum += time.delta_secs_f64();
}

fn screenshot_mode(
    mut commands: Commands,
    config: Res<ViewConfig>,
    plot: Option<Res<Plot>>,
    stats: Res<FrameStats>,
    mut shots: ResMut<Shots>,
    capturing: Query<(), With<Capturing>>,
    mut exit: MessageWriter<AppExit>,
) {
    let opts = &config.0;
    if opts
        .close_when
        .as_ref()
        .is_some_and(|f| f.load(std::sync::atomic::Ordering::SeqCst))
    {
        exit.write(AppExit::Success);
        return;
    }
    let Some(path) = opts.screenshot.clone() else {
        return;
    };
    if !shots.taken && stats.frames >= opts.frames {
        shots.taken = true;
        commands
            .spawn(Screenshot::primary_window())
            .observe(save_to_disk(path.clone()));
        return;
    }
    if shots.taken && capturing.is_empty() && path.exists() {
        let mean_ms = 1000.0 * stats.time_sum / stats.frames.max(1) as f64;
        eprintln!(
            "screenshot: {} after {} frames, mean frame time {:.1} ms ({:.1} fps)",
            path.display(),
            stats.frames,
            mean_ms,
            1000.0 / mean_ms.max(1e-9)
        );
        if let Some(labels) = plot.as_ref().and_then(|p| p.labels.as_ref()) {
            eprintln!("screenshot: {labels}");
        }
        exit.write(AppExit::Success);
    }
    if stats.frames > opts.frames + 600 {
        eprintln!("screenshot: nothing written after 600 more frames");
        exit.write(AppExit::error());
    }
}
