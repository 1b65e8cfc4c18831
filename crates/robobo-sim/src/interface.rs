//! The deployable observation: what a policy sees computed only from what the course's `IRobobo` gives a
//! controller (the IR readings, the front camera's BGR image) and the action it took last, so that the
//! same computation runs on the real robot. A task trained on it uses the course's IR layout
//! ([`COURSE_IR`]); its camera features come from the image's colours through [`ColourClasses`], which on
//! the simulator's flat colours give exactly the features of the task's material mask (the tests check
//! it frame by frame). `crates/robobo-export/BUNDLE.md` states the same computation for the Python
//! runner.

use crate::error::{ErrorKind, SimError};
use crate::robot::GAZEBO_IR_GRID;
use crate::sensors::{CameraFeatures, PixelCounts};
use crate::task::{IrNoise, IrSpec, ObservationPart, Task};

/// The IR sensors of the course interface: 16 rays per sensor, as the course simulator's scene gives each
/// IR sensor 16 proximity sensors and its Lua script sums `0.1288 * d^-1.7887` over them (no noise: the
/// script's noise term is commented out). The course scene's own ray layout could not be read (its `.ttt`
/// and `.ttm` files are binary), so the layout is that of the Robobo makers' Gazebo model
/// (mintforpeople/robobo-gazebo-simulator, `model.urdf.xacro`, the same formula over its rays): a 4 x 4
/// grid, azimuth -0.2..0.17 rad and elevation -0.12..0.16 rad, 0.4 m range, the sensors about 3.1 cm
/// above the floor, FrontL, FrontR and BackC pitched 0.21 rad down. Its rays see the floor, which gives
/// the constant readings the course simulator shows with nothing near. Tasks keep their own `ir` (3-ray
/// planar fans) unless a deployable policy is trained on them.
pub const COURSE_IR: IrSpec = IrSpec {
    range: 0.4,
    // The grid's 4 columns over 21.2 degrees, for drawing top-down frames.
    rays: 4,
    fan_deg: 21.2,
    noise: IrNoise::Off,
    grid: Some(GAZEBO_IR_GRID),
};

/// The signals computed from the interface alone (see [`crate::SIGNAL_NAMES`] for their meaning): the IR
/// readings, the previous action and its wheel commands, the camera's colour features and the step
/// count. Every other signal needs the simulator's state (positions, contacts, the task's bookkeeping).
pub const INTERFACE_SIGNALS: [&str; 20] = [
    "ir_back_l",
    "ir_back_r",
    "ir_front_l",
    "ir_front_r",
    "ir_front_c",
    "ir_front_rr",
    "ir_back_c",
    "ir_front_ll",
    "wheel_left",
    "wheel_right",
    "action",
    "green_left",
    "green_center",
    "green_right",
    "red_left",
    "red_center",
    "red_right",
    "red_bottom",
    "green_bottom",
    "step",
];

/// One box of HSV space in OpenCV's 8-bit ranges (hue 0..180, saturation and value 0..255), bounds
/// inclusive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HsvRange {
    /// Hue, 0..180 (half the hue in degrees).
    pub h: (f64, f64),
    /// Saturation, 0..255.
    pub s: (f64, f64),
    /// Value, 0..255.
    pub v: (f64, f64),
}

impl HsvRange {
    fn holds(&self, (h, s, v): (f64, f64, f64)) -> bool {
        let within = |x: f64, (lo, hi): (f64, f64)| lo <= x && x <= hi;
        within(h, self.h) && within(s, self.s) && within(v, self.v)
    }
}

/// Which colours the camera counts as green (food, the target area) and red (the block): a pixel is of
/// a class when one of its ranges holds the pixel's HSV. The defaults cover the simulator's colours at
/// every distance shade and nothing else it draws; a real camera is checked against them with the
/// bundle's `calibrate_robobo.py`.
#[derive(Debug, Clone, PartialEq)]
pub struct ColourClasses {
    /// The ranges of green.
    pub green: Vec<HsvRange>,
    /// The ranges of red (its hue wraps around 0, hence two).
    pub red: Vec<HsvRange>,
}

impl Default for ColourClasses {
    fn default() -> Self {
        let range = |h: (f64, f64), s_min: f64| HsvRange {
            h,
            s: (s_min, 255.0),
            v: (20.0, 255.0),
        };
        ColourClasses {
            green: vec![range((35.0, 85.0), 80.0)],
            red: vec![range((0.0, 10.0), 100.0), range((170.0, 180.0), 100.0)],
        }
    }
}

/// A pixel's HSV in OpenCV's 8-bit ranges, unrounded: hue 0..180, saturation and value 0..255.
pub fn hsv([b, g, r]: [u8; 3]) -> (f64, f64, f64) {
    let (r, g, b) = (f64::from(r), f64::from(g), f64::from(b));
    let v = r.max(g).max(b);
    let d = v - r.min(g).min(b);
    let s = if v == 0.0 { 0.0 } else { 255.0 * d / v };
    let degrees = if d == 0.0 {
        0.0
    } else if v == r {
        (60.0 * (g - b) / d).rem_euclid(360.0)
    } else if v == g {
        60.0 * (b - r) / d + 120.0
    } else {
        60.0 * (r - g) / d + 240.0
    };
    (degrees / 2.0, s, v)
}

/// A BGR image as `IRobobo.read_image_front()` returns it: `height x width x 3` bytes, row by row from
/// the top.
#[derive(Debug, Clone, Copy)]
pub struct BgrImage<'a> {
    /// The pixels, `height * width * 3` bytes.
    pub bytes: &'a [u8],
    /// Rows.
    pub height: usize,
    /// Columns.
    pub width: usize,
}

/// The camera's colour features of `image` on a `grid_width x grid_height` grid (the task's camera
/// resolution; a larger or smaller image is sampled at the nearest pixel), counted as
/// [`CameraFeatures`] are: thirds by column, the bottom third from row `ceil(2 h / 3)`.
///
/// # Errors
/// The image's byte count is not `height * width * 3`, or it or the grid is empty.
pub fn camera_features(
    image: BgrImage<'_>,
    (grid_width, grid_height): (usize, usize),
    classes: &ColourClasses,
) -> Result<CameraFeatures, SimError> {
    let BgrImage { bytes, height, width } = image;
    if height == 0 || width == 0 || bytes.len() != height * width * 3 || grid_width == 0 || grid_height == 0 {
        return Err(SimError::new(ErrorKind::Argument {
            name: "image",
            message: format!(
                "must be a non-empty height x width x 3 BGR image (got {} bytes for {height} x {width}, \
                 grid {grid_width} x {grid_height})",
                bytes.len()
            ),
        }));
    }
    let (w, h) = (grid_width, grid_height);
    let nearest = |i: usize, grid: usize, image: usize| ((2 * i + 1) * image) / (2 * grid);
    let bottom_start = (2 * h).div_ceil(3);
    let (mut green, mut red, mut columns) = ([0usize; 3], [0usize; 3], [0usize; 3]);
    let (mut green_bottom, mut red_bottom) = (0usize, false);
    for c in 0..w {
        let third = c * 3 / w;
        columns[third] += 1;
        let column = nearest(c, w, width);
        for row in 0..h {
            let at = (nearest(row, h, height) * width + column) * 3;
            let pixel = hsv([bytes[at], bytes[at + 1], bytes[at + 2]]);
            let is_green = classes.green.iter().any(|range| range.holds(pixel));
            let is_red = classes.red.iter().any(|range| range.holds(pixel));
            green[third] += usize::from(is_green);
            red[third] += usize::from(is_red);
            if row >= bottom_start {
                green_bottom += usize::from(is_green);
                red_bottom |= is_red;
            }
        }
    }
    let counts = PixelCounts {
        green,
        red,
        green_bottom,
        red_bottom,
    };
    Ok(CameraFeatures::from_counts(counts, columns, (w, h)))
}

/// Writes `task`'s observation computed from the interface: `irs` (the IR readings in the course's order
/// and the simulator's units), the camera's `features` (from [`camera_features`]) and `wheels`, the
/// previous action's commands (0, 0 before the first). `out` must hold [`Task::observation_len`]
/// values.
///
/// # Errors
/// The task observes pixels (not part of the deployable observation), or `out` has the wrong length.
pub fn observation(
    task: &Task,
    irs: &[f64; 8],
    features: &CameraFeatures,
    wheels: (f64, f64),
    out: &mut [f32],
) -> Result<(), SimError> {
    if let Some(pixels) = task
        .observation
        .iter()
        .find(|p| matches!(p, ObservationPart::Pixels { .. }))
    {
        return Err(SimError::new(ErrorKind::Argument {
            name: "task",
            message: format!(
                "{}: its observation {pixels:?} is not part of the deployable observation",
                task.name
            ),
        }));
    }
    if out.len() != task.observation_len() {
        return Err(SimError::new(ErrorKind::Argument {
            name: "out",
            message: format!("must hold {} values (got {})", task.observation_len(), out.len()),
        }));
    }
    let mut values = out.iter_mut();
    let mut put = |value: f32| {
        if let Some(slot) = values.next() {
            *slot = value;
        }
    };
    for part in &task.observation {
        match *part {
            ObservationPart::Ir(n) => irs.iter().for_each(|&v| put(n.apply(v))),
            ObservationPart::Wheels(n) => [wheels.0, wheels.1].iter().for_each(|&v| put(n.apply(v))),
            ObservationPart::GreenThirds(n) => features.green.iter().for_each(|&v| put(n.apply(v))),
            ObservationPart::RedThirds(n) => features.red.iter().for_each(|&v| put(n.apply(v))),
            ObservationPart::RedBottom => put(f32::from(u8::from(features.red_bottom))),
            ObservationPart::Pixels { .. } => {}
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::{Env, Material};

    fn deployable(name: &str) -> Task {
        let mut task = Task::from_path(format!(
            "{}/../../scenarios/tasks/{name}.ron",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap();
        task.ir = COURSE_IR;
        task
    }

    /// On every arena task, at every step of random play, the features counted from the rendered BGR
    /// image are the material mask's, and the observation computed from the interface's readings is the
    /// environment's own, value for value.
    #[test]
    fn the_interface_observation_is_the_environments_on_every_arena_task() {
        let classes = ColourClasses::default();
        for name in ["avoid", "explore", "collect", "push_home"] {
            let task = deployable(name);
            let mut env = Env::new(&task).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let (mut coloured, mut wheels) = (0, (0.0, 0.0));
            let mut out = vec![0.0f32; task.observation_len()];
            for step in 0..400u64 {
                let camera = env.camera_image();
                let bgr = camera.to_bgr();
                let image = BgrImage {
                    bytes: &bgr,
                    height: camera.height(),
                    width: camera.width(),
                };
                let size = (camera.width(), camera.height());
                let features = camera_features(image, size, &classes).unwrap();
                let truth = camera.features();
                assert_eq!(features, truth, "{name} step {step}");
                coloured += usize::from(truth.green.iter().chain(&truth.red).any(|&v| v > 0.0));
                observation(&task, &env.ir(), &features, wheels, &mut out).unwrap();
                assert_eq!(out, env.observation(), "{name} step {step}");
                let action = rng.random_range(0..env.num_actions());
                wheels = (task.actions[action].left, task.actions[action].right);
                if env.step(action).unwrap().done() {
                    env.reset(step);
                    wheels = (0.0, 0.0);
                }
            }
            if name == "collect" || name == "push_home" {
                assert!(coloured > 40, "{name}: only {coloured} frames showed a colour");
            }
        }
    }

    /// Every material's colour at every distance shade is of the class the mask gives it, and of no other.
    #[test]
    fn the_default_classes_separate_the_simulators_colours_at_every_shade() {
        let classes = ColourClasses::default();
        let materials = [
            Material::Sky,
            Material::Floor,
            Material::Target,
            Material::Wall,
            Material::Obstacle,
            Material::Food,
            Material::Block,
        ];
        for material in materials {
            for k in 0..=100 {
                let factor = 0.35 + 0.65 * f32::from(k as u8) / 100.0;
                let [r, g, b] = material.rgb().map(|c| (f32::from(c) * factor) as u8);
                let pixel = hsv([b, g, r]);
                let green = classes.green.iter().any(|range| range.holds(pixel));
                let red = classes.red.iter().any(|range| range.holds(pixel));
                assert_eq!(
                    (green, red),
                    (material.is_green(), material.is_red()),
                    "{material:?} x {factor}"
                );
            }
        }
    }

    #[test]
    fn hsv_matches_opencvs_ranges_on_primaries_and_greys() {
        assert_eq!(hsv([0, 0, 255]), (0.0, 255.0, 255.0));
        assert_eq!(hsv([0, 255, 0]), (60.0, 255.0, 255.0));
        assert_eq!(hsv([255, 0, 0]), (120.0, 255.0, 255.0));
        assert_eq!(hsv([255, 0, 255]), (150.0, 255.0, 255.0));
        assert_eq!(hsv([90, 90, 90]), (0.0, 0.0, 90.0));
        assert_eq!(hsv([0, 0, 0]), (0.0, 0.0, 0.0));
    }

    #[test]
    fn a_larger_image_is_sampled_at_the_nearest_pixel_and_a_torn_one_is_refused() {
        // A 6 x 6 image, its left half red and right half green, on a 3 x 3 grid: one column per third.
        let mut bytes = Vec::new();
        for _ in 0..6 {
            for c in 0..6 {
                bytes.extend(if c < 3 { [30, 40, 210] } else { [40, 200, 30] });
            }
        }
        let image = BgrImage {
            bytes: &bytes,
            height: 6,
            width: 6,
        };
        let features = camera_features(image, (3, 3), &ColourClasses::default()).unwrap();
        // Grid columns sample image columns 1, 3, 5: red, green, green.
        assert_eq!(features.red, [100.0, 0.0, 0.0]);
        assert_eq!(features.green, [0.0, 100.0, 100.0]);
        assert_eq!(features.green_bottom, 200.0 / 3.0);
        assert!(features.red_bottom);
        let torn = BgrImage {
            bytes: &bytes[1..],
            height: 6,
            width: 6,
        };
        let error = camera_features(torn, (3, 3), &ColourClasses::default()).unwrap_err();
        assert!(error.to_string().contains("got 107 bytes for 6 x 6"), "{error}");
    }
}
