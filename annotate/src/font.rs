//! The TrueType font plot text is drawn with (plotters' `ab_glyph` backend, pure Rust).
//!
//! Looked up once per process: `$SADP_FONT`, then the usual DejaVu / Liberation paths of Debian,
//! Arch and Fedora, then the DejaVu Sans that matplotlib ships in the project venv (`make setup`).

use std::path::PathBuf;
use std::sync::OnceLock;

use plotters::style::FontStyle;

use crate::PlotError;

/// The family name plots use.
pub(crate) const FAMILY: &str = "sans-serif";

fn candidates() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::env::var_os("SADP_FONT")
        .filter(|p| !p.is_empty())
        .map(PathBuf::from)
        .into_iter()
        .collect();
    for p in [
        "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
        "/usr/share/fonts/TTF/DejaVuSans.ttf",
        "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
        "/usr/share/fonts/dejavu/DejaVuSans.ttf",
        "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../.venv/lib/python3.11/site-packages/matplotlib/mpl-data/fonts/ttf/DejaVuSans.ttf"
        ),
    ] {
        v.push(PathBuf::from(p));
    }
    v
}

/// Registers the plot font (once). Errors list the paths tried.
pub(crate) fn ensure_font() -> Result<(), PlotError> {
    static DONE: OnceLock<Result<(), PlotError>> = OnceLock::new();
    DONE.get_or_init(|| {
        let tried = candidates();
        for path in &tried {
            let Ok(bytes) = std::fs::read(path) else {
                continue;
            };
            // Registered fonts must live for the whole process.
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            if plotters::style::register_font(FAMILY, FontStyle::Normal, bytes).is_ok() {
                return Ok(());
            }
        }
        Err(PlotError::Font(format!(
            "none of {} is a readable TrueType font; set SADP_FONT to a .ttf file",
            tried
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )))
    })
    .clone()
}
