//! The embedded plot font: DejaVu Sans (Bitstream Vera licence, text in the crate's assets/fonts/), so plots render
//! the same on a machine with no system fonts.

use std::sync::OnceLock;

use plotters::style::FontStyle;

use super::error::{ReportError, ReportErrorKind};

/// DejaVu Sans 2.37 from Debian's fonts-dejavu-core, unmodified.
static DEJAVU_SANS: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

/// The font family name the plots ask for; plotters' own default text (tick labels) asks for it too.
pub const FAMILY: &str = "sans-serif";

/// Registers the embedded font with plotters once per process.
pub(crate) fn ensure_registered() -> Result<(), ReportError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        // The generic families plotters may ask for all map to the one embedded face.
        ["sans-serif", "serif", "monospace"]
            .iter()
            .all(|family| plotters::style::register_font(family, FontStyle::Normal, DEJAVU_SANS).is_ok())
    });
    if ok {
        Ok(())
    } else {
        Err(ReportErrorKind::Font.into())
    }
}
