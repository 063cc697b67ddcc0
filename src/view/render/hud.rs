//! HUD text, help, torque bars and the live plot (`HudPlugin`).

use crate::sim::Physics;
use crate::state::{PoseSource, Snapshot};
use crate::teleop;
use crate::view::live_plot::{LivePlot, PlotSample};
use crate::view::render::{
    BAR_FULL, Frame, HelpText, HudText, Note, PLOT_WINDOW_S, Plot, PlotImage, TorqueBar,
    ViewConfig, ViewSet, plot_size, text_font,
};
use bevy::asset::RenderAssetUsages;
use bevy::prelude::*;
use bevy::render::render_resource::{Extent3d, TextureDimension, TextureFormat};

/// HUD text, help, torque bars and the live plot.
pub(super) struct HudPlugin;
impl Plugin for HudPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(Startup, setup_hud)
            .add_systems(Update, update_hud.in_set(ViewSet::Hud));
    }
}

pub(super) fn setup_hud(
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

/// Above this fit residual the HUD says the body is off the weave (measured on the
/// simulator: up to 40 mm at moments of a steady climb, 50–130 mm while the body sticks and
/// strains, where the pose estimate also degrades: `robot::pose`).
pub(super) const OFF_THE_WEAVE_M: f64 = 0.045;

/// The HUD's text for a frame (`rtf`: the simulator's real-time factor, for the in-app sim).
pub(super) fn hud_text(
    f: &Snapshot,
    rtf: Option<f64>,
    frame_ms: f64,
    note: Option<&str>,
) -> String {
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
pub(super) fn update_hud(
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
