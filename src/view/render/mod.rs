//! The viewer's bevy app (feature `render`).

mod actions;
mod camera;
mod frame;
mod hud;
mod input;
mod overlays;
mod scene;
mod screenshot;

use crate::scene::Scene;
use crate::sim::SimPlugin;
use crate::state::{LiveRx, Snapshot};
use crate::teleop::Action;
use bevy::prelude::*;
use std::path::PathBuf;

use super::live_plot::{LivePlot, PlotLabels};
use super::{Source, ViewError, display_available};

use actions::ActionsPlugin;
use camera::CameraPlugin;
use frame::FramePlugin;
use hud::HudPlugin;
use input::InputPlugin;
use overlays::OverlayPlugin;
use scene::ScenePlugin;
use screenshot::ScreenshotPlugin;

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
    /// The frame the `--screenshot` was taken of (`--frames`) and the frames' time to it.
    of_frame: u32,
    time_to_shot: f64,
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

fn text_font(size: f32) -> TextFont {
    TextFont::from_font_size(size)
}
