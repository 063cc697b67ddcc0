//! Drawing with plotters, shared by the experiment's figures and the viewer's live plot: the
//! bundled font and the drawing error. A leaf: it imports nothing from the crate.

use plotters::style::FontStyle;
use std::sync::Once;

/// The font every drawing uses (DejaVu Sans, `assets/fonts`), so PNGs and the live plot need
/// no system fonts and have every glyph they write (−, ·, ², τ, subscripts).
static FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Registers the bundled font as plotters' `sans-serif` (once per process).
pub fn register_font() {
    REGISTER.call_once(|| {
        // The bundled font is known good; if it were not, text would be missing, not wrong.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// `v` with `digits` decimals as text and tables write it: no sign on a value that rounds to
/// zero (`-0.00000` is `0.00000`).
pub(crate) fn fixed(v: f64, digits: usize) -> String {
    let s = format!("{v:.digits$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => s,
    }
}

/// `fixed` (the sign-safe format tables use) as the drawings write it: with a true minus sign (−).
pub fn num(v: f64, digits: usize) -> String {
    let s = fixed(v, digits);
    match s.strip_prefix('-') {
        Some(rest) => format!("−{rest}"),
        None => s,
    }
}

/// A plotters drawing error, in words (plotters' error types are generic over the backend
/// and not `'static`, so the message is what can be kept).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct DrawError(pub String);

impl DrawError {
    /// The error's message.
    pub fn of(e: impl std::fmt::Display) -> Self {
        Self(e.to_string())
    }
}

/// A plotters call, its error as a [`DrawError`].
macro_rules! t {
    ($e:expr) => {
        $e.map_err($crate::plot::DrawError::of)?
    };
}
pub(crate) use t;
