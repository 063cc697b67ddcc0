//! The 3D viewer (feature `render`): a bevy PBR render of the rack and the snake with an orbit
//! camera, a HUD, live torque bars and a plot of the 3rd pitch joint, overlays, keyboard and
//! gamepad teleop, and a screenshot mode for machines without a screen (Xvfb, Mesa's
//! software Vulkan).
//!
//! It shows one of two sources, through the same [`Snapshot`](crate::state::Snapshot) each frame:
//! - [`Source::Sim`] (`pipesnake view`): the `SimPlugin` of the headless trials in this app.
//!   The simulation stays on its fixed step (`FixedUpdate`) whatever the frame rate:
//!   rendering reads the physics state, never writes it, so a seed gives the same physics in
//!   the viewer as headless (pausing, slow motion and single steps change only when steps
//!   happen).
//! - [`Source::Live`] (`pipesnake robot`, `mirror`, `virtual-bus`): a driver on its own
//!   thread publishes snapshots and takes the robot's teleop actions (`state::live`), so the
//!   bus never waits for a frame.
//!
//! The source type and the display check are here in every build, so that builds without
//! the viewer (and the command line) know them; the app itself is in `render`.

use crate::sim::trial::TrialSpec;

/// What the viewer shows: a simulated trial in this app, or a robot, mirror or virtual bus
/// on another thread.
#[derive(Clone)]
#[allow(clippy::large_enum_variant)]
pub enum Source {
    /// A simulated trial in the viewer's app.
    Sim(TrialSpec),
    /// A robot, mirror or virtual bus on another thread.
    Live(crate::state::LiveRx),
}

/// Whether a window can be opened here (an X or Wayland display is set).
pub fn display_available() -> bool {
    ["DISPLAY", "WAYLAND_DISPLAY"]
        .iter()
        .any(|v| std::env::var_os(v).is_some_and(|s| !s.is_empty()))
}

/// Why the viewer could not open or failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ViewError {
    /// No X or Wayland display is set.
    #[error("{}", no_display_help(*screenshot))]
    NoDisplay {
        /// A screenshot was asked for (the help names Xvfb).
        screenshot: bool,
    },
    /// The robot's, mirror's or virtual bus's thread stopped before the viewer opened.
    #[error("the robot's thread stopped before the viewer opened")]
    SourceGone,
    /// The app exited with an error code.
    #[error("the viewer failed (code {0})")]
    Failed(u8),
}

fn no_display_help(screenshot: bool) -> &'static str {
    if screenshot {
        "pipesnake view --screenshot needs an X server: run it under Xvfb, e.g. \
         xvfb-run -a -s \"-screen 0 1920x1080x24\" pipesnake view --screenshot shot.png (Debian: apt-get install xvfb mesa-vulkan-drivers)"
    } else {
        "pipesnake view needs a display (no DISPLAY or WAYLAND_DISPLAY is set). Without a screen, render to a file under Xvfb: \
         xvfb-run -a pipesnake view --screenshot shot.png (or run trials headless: pipesnake run, pipesnake experiment)"
    }
}

pub mod live_plot;

#[cfg(feature = "render")]
mod render;
#[cfg(feature = "render")]
pub use render::{ViewOptions, app, run, run_app};
