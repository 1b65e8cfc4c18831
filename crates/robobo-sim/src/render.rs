//! Pictures of an environment: a top-down view, the camera's image, and episode GIFs.

use std::io::{BufWriter, Write};
use std::path::Path;

use image::{Rgb, RgbImage};

use crate::env::Env;
use crate::error::{ErrorKind, SimError};
use crate::geometry::{Obb, Vec2};
use crate::robot;
use crate::sensors::{CameraImage, Material, ray_distance};

const BACKGROUND: Rgb<u8> = Rgb([40, 44, 52]);

/// Maps world metres to pixels.
struct Canvas {
    image: RgbImage,
    scale: f32,
    half: f32,
}

impl Canvas {
    fn pixel(&self, p: Vec2) -> (f32, f32) {
        ((p.x + self.half) * self.scale, (self.half - p.y) * self.scale)
    }

    fn world(&self, px: f32, py: f32) -> Vec2 {
        Vec2::new(px / self.scale - self.half, self.half - py / self.scale)
    }

    fn fill(&mut self, obb: &Obb, colour: [u8; 3]) {
        let corners = obb.corners().map(|c| self.pixel(c));
        let (w, h) = (self.image.width() as f32, self.image.height() as f32);
        let x0 = corners
            .iter()
            .map(|c| c.0)
            .fold(f32::INFINITY, f32::min)
            .clamp(0.0, w) as u32;
        let x1 = corners
            .iter()
            .map(|c| c.0)
            .fold(f32::NEG_INFINITY, f32::max)
            .clamp(0.0, w)
            .ceil() as u32;
        let y0 = corners
            .iter()
            .map(|c| c.1)
            .fold(f32::INFINITY, f32::min)
            .clamp(0.0, h) as u32;
        let y1 = corners
            .iter()
            .map(|c| c.1)
            .fold(f32::NEG_INFINITY, f32::max)
            .clamp(0.0, h)
            .ceil() as u32;
        for py in y0..y1.min(self.image.height()) {
            for px in x0..x1.min(self.image.width()) {
                if obb.contains(self.world(px as f32 + 0.5, py as f32 + 0.5)) {
                    self.image.put_pixel(px, py, Rgb(colour));
                }
            }
        }
    }

    fn line(&mut self, a: Vec2, b: Vec2, colour: [u8; 3]) {
        let (ax, ay) = self.pixel(a);
        let (bx, by) = self.pixel(b);
        let n = ((bx - ax).abs().max((by - ay).abs()).ceil() as usize).max(1);
        for i in 0..=n {
            let t = i as f32 / n as f32;
            let (x, y) = (ax + (bx - ax) * t, ay + (by - ay) * t);
            if x >= 0.0 && y >= 0.0 && (x as u32) < self.image.width() && (y as u32) < self.image.height() {
                self.image.put_pixel(x as u32, y as u32, Rgb(colour));
            }
        }
    }
}

/// A top-down picture of the current state, `size` x `size` pixels: the floor and target area, the
/// walls, obstacles, food and block, the robot (body, pusher, heading mark), its IR rays (yellow up to
/// where they hit, grey when they see nothing in range) and the camera's field of view (white).
pub fn render_top_down(env: &Env, size: u32) -> RgbImage {
    let world = env.world();
    let task = env.task();
    let margin = 0.04f32;
    let half = world.half_arena + margin;
    let size = size.max(16);
    let mut canvas = Canvas {
        image: RgbImage::from_pixel(size, size, Rgb(Material::Wall.rgb())),
        scale: size as f32 / (2.0 * half),
        half,
    };
    let arena = Obb::new(
        Vec2::default(),
        0.0,
        Vec2::new(world.half_arena, world.half_arena),
    );
    canvas.fill(&arena, Material::Floor.rgb());
    if let Some(t) = world.target {
        canvas.fill(&t, Material::Target.rgb());
    }
    for o in &world.obstacles {
        canvas.fill(&o.obb, Material::Obstacle.rgb());
    }
    for f in world.food.iter().filter(|f| f.alive) {
        canvas.fill(&f.solid.obb, Material::Food.rgb());
    }
    if let Some(b) = world.block_solid() {
        canvas.fill(&b.obb, Material::Block.rgb());
    }

    let (p, heading) = world.robot_pose();
    let axis = Vec2::from_angle(heading);
    for part in world.robot_boxes().iter().flatten() {
        canvas.fill(part, [235, 235, 235]);
    }
    let nose = p.add(axis.scale(robot::BODY_FRONT as f32));
    canvas.line(p, nose, [20, 20, 20]);

    // IR rays.
    let fan = (task.ir.fan_deg as f32).to_radians();
    let n = task.ir.rays.max(1);
    let range = task.ir.range as f32;
    for sensor in &robot::IR_SENSORS {
        let origin = p
            .add(axis.scale(sensor.x as f32))
            .add(axis.perp().scale(sensor.y as f32));
        let centre = heading + (sensor.heading_deg as f32).to_radians();
        for k in 0..n {
            let offset = if n == 1 {
                0.0
            } else {
                fan * (k as f32 / (n - 1) as f32 - 0.5)
            };
            let dir = Vec2::from_angle(centre + offset);
            let d = ray_distance(env.scene(), world.half_arena, origin, dir);
            let (len, colour) = if d <= range {
                (d, [250, 210, 0])
            } else {
                (range, [150, 150, 150])
            };
            canvas.line(origin, origin.add(dir.scale(len)), colour);
        }
    }

    // Camera field of view.
    let lens = p.add(axis.scale(robot::CAMERA_X as f32));
    let pan = (task.camera.pan_deg as f32).to_radians();
    let half_fov = (task.camera.hfov_deg as f32).to_radians() / 2.0;
    for side in [1.0f32, -1.0] {
        let dir = Vec2::from_angle(heading + pan + side * half_fov);
        let d = ray_distance(env.scene(), world.half_arena, lens, dir).min(0.6);
        canvas.line(lens, lens.add(dir.scale(d)), [255, 255, 255]);
    }
    canvas.image
}

/// The camera's current image, each pixel drawn as a `scale` x `scale` block.
pub fn render_camera(env: &Env, scale: u32) -> RgbImage {
    draw_camera(&env.camera_image(), scale)
}

/// `camera`'s image, each pixel drawn as a `scale` x `scale` block.
fn draw_camera(camera: &CameraImage, scale: u32) -> RgbImage {
    let scale = scale.max(1);
    let (w, h) = (camera.width() as u32, camera.height() as u32);
    let mut image = RgbImage::from_pixel(w * scale, h * scale, BACKGROUND);
    for r in 0..h {
        for c in 0..w {
            let colour = Rgb(camera.rgb(c as usize, r as usize));
            for dy in 0..scale {
                for dx in 0..scale {
                    image.put_pixel(c * scale + dx, r * scale + dy, colour);
                }
            }
        }
    }
    image
}

/// The top-down view with the camera image inset in its top-left corner (with a thin border).
pub fn render_frame(env: &Env, size: u32) -> RgbImage {
    let mut frame = render_top_down(env, size);
    // Taken once: in a task whose camera sees no colour, each call renders the frame.
    let camera = env.camera_image();
    let scale = (size / 3 / camera.width().max(1) as u32).max(1);
    let inset = draw_camera(&camera, scale);
    let (x0, y0) = (6u32, 6u32);
    for y in 0..inset.height() + 4 {
        for x in 0..inset.width() + 4 {
            let (fx, fy) = (x0 + x - 2, y0 + y - 2);
            if fx >= frame.width() || fy >= frame.height() {
                continue;
            }
            let inside = x >= 2 && y >= 2 && x < inset.width() + 2 && y < inset.height() + 2;
            let colour = if inside {
                *inset.get_pixel(x - 2, y - 2)
            } else {
                Rgb([255, 255, 255])
            };
            frame.put_pixel(fx, fy, colour);
        }
    }
    frame
}

/// Saves an image as PNG, atomically: a reader sees the old file or the whole new one, never a torn half.
pub fn save_png(image: &RgbImage, path: impl AsRef<Path>) -> Result<(), SimError> {
    let path = path.as_ref();
    write_atomic(path, |out| {
        use image::ImageEncoder as _;
        image::codecs::png::PngEncoder::new(out)
            .write_image(
                image.as_raw(),
                image.width(),
                image.height(),
                image::ExtendedColorType::Rgb8,
            )
            .map_err(|e| e.to_string())
    })
}

/// Writes `path` through `encode` atomically (a temporary file in the same directory, fsync, rename, fsync
/// of the directory: the workspace's `atomic-files` crate, its one way of writing a file); an error
/// leaves any previous file untouched and no temporary behind.
fn write_atomic(
    path: &Path,
    encode: impl FnOnce(&mut BufWriter<&mut dyn Write>) -> Result<(), String>,
) -> Result<(), SimError> {
    atomic_files::write_with(path, |file| {
        let mut out = BufWriter::new(file);
        encode(&mut out).map_err(std::io::Error::other)?;
        out.flush()
    })
    .map_err(|e| {
        SimError::new(ErrorKind::Image {
            path: path.to_path_buf(),
            message: format!("{} failed: {}", e.operation, e.source),
        })
    })
}

/// Records an episode frame by frame ([`render_frame`]) and writes it as a looping GIF.
#[derive(Debug, Clone)]
pub struct GifRecorder {
    size: u32,
    frame_ms: u32,
    frames: Vec<RgbImage>,
}

impl GifRecorder {
    /// Frames of `size` x `size` pixels shown `frame_ms` milliseconds each.
    pub fn new(size: u32, frame_ms: u32) -> Self {
        Self {
            size,
            frame_ms,
            frames: Vec::new(),
        }
    }

    /// Adds the environment's current state as a frame.
    pub fn record(&mut self, env: &Env) {
        self.frames.push(render_frame(env, self.size));
    }

    /// The frames recorded so far.
    pub fn frames(&self) -> &[RgbImage] {
        &self.frames
    }

    /// Writes the GIF, atomically (as [`save_png`]). Each frame after the first stores only the
    /// rectangle that changed since the frame before (drawn over it), with an exact palette of its
    /// colours; a rectangle of more than 256 colours (the camera's distance shading can make them) is
    /// reduced to 256 by NeuQuant, as the `image` crate's encoder does for every frame.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), SimError> {
        let path = path.as_ref();
        let side = u16::try_from(self.size).map_err(|_| {
            SimError::new(ErrorKind::Image {
                path: path.to_path_buf(),
                message: format!("a GIF is at most 65535 pixels wide, not {}", self.size),
            })
        })?;
        // GIF delays are in hundredths of a second.
        let delay = u16::try_from(self.frame_ms.div_ceil(10)).unwrap_or(u16::MAX);
        write_atomic(path, |out| {
            let mut encoder = gif::Encoder::new(out, side, side, &[]).map_err(|e| e.to_string())?;
            encoder
                .set_repeat(gif::Repeat::Infinite)
                .map_err(|e| e.to_string())?;
            let mut previous: Option<&RgbImage> = None;
            for image in &self.frames {
                let mut frame = gif_frame(image, changed_rect(image, previous));
                frame.delay = delay;
                encoder.write_frame(&frame).map_err(|e| e.to_string())?;
                previous = Some(image);
            }
            Ok(())
        })
    }
}

/// A rectangle of pixels: left, top, width, height.
type Rect = (u32, u32, u32, u32);

/// The smallest rectangle holding every pixel where `image` differs from `previous`: the whole image
/// for the first frame (or after a size change), one pixel when nothing changed (a GIF frame cannot be
/// empty).
fn changed_rect(image: &RgbImage, previous: Option<&RgbImage>) -> Rect {
    let (w, h) = image.dimensions();
    let Some(previous) = previous.filter(|p| p.dimensions() == (w, h)) else {
        return (0, 0, w, h);
    };
    let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
    let row_len = 3 * w as usize;
    let rows = image.as_raw().chunks_exact(row_len);
    for (y, (row, before)) in rows.zip(previous.as_raw().chunks_exact(row_len)).enumerate() {
        if row == before {
            continue;
        }
        let first = row.iter().zip(before).position(|(a, b)| a != b).unwrap_or(0) / 3;
        let last = row.iter().zip(before).rposition(|(a, b)| a != b).unwrap_or(0) / 3;
        let y = y as u32;
        (x0, x1) = (x0.min(first as u32), x1.max(last as u32 + 1));
        (y0, y1) = (y0.min(y), y + 1);
    }
    if x0 >= x1 {
        (0, 0, 1, 1)
    } else {
        (x0, y0, x1 - x0, y1 - y0)
    }
}

/// The GIF frame showing `rect` of `image` at its place, drawn over the frame before (`Keep`).
fn gif_frame(image: &RgbImage, (left, top, width, height): Rect) -> gif::Frame<'static> {
    let mut rgb = Vec::with_capacity(3 * (width * height) as usize);
    for y in top..top + height {
        let start = 3 * (y * image.width() + left) as usize;
        rgb.extend_from_slice(&image.as_raw()[start..start + 3 * width as usize]);
    }
    // The frame's sides come from an image whose side fits a u16 (checked by the caller).
    let (w16, h16) = (width as u16, height as u16);
    let mut frame =
        exact_palette_frame(w16, h16, &rgb).unwrap_or_else(|| gif::Frame::from_rgb_speed(w16, h16, &rgb, 10));
    frame.left = left as u16;
    frame.top = top as u16;
    frame.dispose = gif::DisposalMethod::Keep;
    frame
}

/// The frame with a palette of exactly its colours, `None` for more than 256. Written here rather than
/// taken from the gif crate, whose equivalent builds a `BTreeSet` of every pixel: neighbouring pixels
/// mostly share a colour, so the last colour is checked first and the palette searched only on a change.
fn exact_palette_frame(width: u16, height: u16, rgb: &[u8]) -> Option<gif::Frame<'static>> {
    let mut palette: Vec<[u8; 3]> = Vec::with_capacity(256);
    let mut indices = Vec::with_capacity(rgb.len() / 3);
    let mut last: Option<([u8; 3], u8)> = None;
    for pixel in rgb.chunks_exact(3) {
        let colour = [pixel[0], pixel[1], pixel[2]];
        let index = match last {
            Some((c, i)) if c == colour => i,
            _ => {
                let i = match palette.iter().position(|&c| c == colour) {
                    Some(i) => i,
                    None if palette.len() < 256 => {
                        palette.push(colour);
                        palette.len() - 1
                    }
                    None => return None,
                };
                // At most 256 entries, so every index fits a byte.
                let i = i as u8;
                last = Some((colour, i));
                i
            }
        };
        indices.push(index);
    }
    Some(gif::Frame::from_palette_pixels(
        width,
        height,
        indices,
        palette.concat(),
        None,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("robobo-sim-render-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn entries(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn a_failed_encoding_leaves_the_previous_file_whole_and_no_temporary() {
        let dir = scratch("atomic");
        let path = dir.join("frame.png");
        let image = RgbImage::from_pixel(4, 3, Rgb([10, 200, 30]));
        save_png(&image, &path).unwrap();
        let before = std::fs::read(&path).unwrap();
        assert_eq!(image::open(&path).unwrap().to_rgb8(), image);
        // A 0 x 0 image cannot be encoded as PNG: the encoder fails after the file was opened. A plain
        // write would have truncated the old file by then.
        let error = save_png(&RgbImage::new(0, 0), &path).unwrap_err();
        assert!(
            matches!(error.kind(), ErrorKind::Image { path: p, .. } if p == &path),
            "{error}"
        );
        assert_eq!(std::fs::read(&path).unwrap(), before);
        assert_eq!(entries(&dir), vec!["frame.png".to_string()]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
