//! `--screenshot`: render, save, exit; and closing when the source asks (`ScreenshotPlugin`).

use super::*;

/// `--screenshot`: render, save, exit; and closing when the source asks.
pub(super) struct ScreenshotPlugin;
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

/// Counts the frames and their time (for the screenshot mode and its fps).
pub(super) fn count_frames(time: Res<Time<Real>>, mut stats: ResMut<FrameStats>) {
    stats.frames += 1;
    stats.time_sum += time.delta_secs_f64();
}

pub(super) fn screenshot_mode(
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
