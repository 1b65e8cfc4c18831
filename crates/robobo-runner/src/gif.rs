//! The GIF of a cell's final greedy policy: its first evaluation episode, recorded while it is evaluated.

use std::path::Path;

use robobo_sim::GifRecorder;

use crate::error::{Error, Result};

/// Frame size of the GIFs (pixels, square: the top-down view with the camera inset).
pub const GIF_SIZE: u32 = 320;
/// How long each frame shows: one agent step of 0.3 s, played at about twice real time.
pub const GIF_FRAME_MS: u32 = 150;

/// A recorder for a grid's GIF.
pub fn recorder() -> GifRecorder {
    GifRecorder::new(GIF_SIZE, GIF_FRAME_MS)
}

/// Writes the recorded episode to `path` (atomically: a GIF is whole or absent), creating its directory.
pub fn save(recorder: &GifRecorder, path: &Path) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    recorder.save(path).map_err(|source| Error::Sim {
        context: format!("recording {}", path.display()),
        cause: source,
    })
}
