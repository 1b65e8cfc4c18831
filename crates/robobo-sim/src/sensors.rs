//! The IR sensors and the colour camera, cast against the world's boxes.

use crate::geometry::{Obb, Vec2, arena_exit};
use crate::robot;
use crate::task::{CameraSpec, IrGrid, IrSpec};
use crate::world::World;

/// What a camera pixel sees.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Material {
    /// Above the walls.
    Sky = 0,
    /// The grey floor.
    Floor = 1,
    /// The green target floor area.
    Target = 2,
    /// A wall.
    Wall = 3,
    /// A static obstacle.
    Obstacle = 4,
    /// A green food block.
    Food = 5,
    /// The red block.
    Block = 6,
}

impl Material {
    /// The colour a pixel of this material shows (before distance shading).
    pub fn rgb(self) -> [u8; 3] {
        match self {
            Material::Sky => [40, 44, 52],
            Material::Floor => [185, 185, 180],
            Material::Target => [60, 170, 70],
            Material::Wall => [120, 110, 100],
            Material::Obstacle => [70, 80, 150],
            Material::Food => [30, 200, 40],
            Material::Block => [210, 40, 30],
        }
    }

    /// Green to the camera's colour mask (food and the target area).
    pub fn is_green(self) -> bool {
        matches!(self, Material::Food | Material::Target)
    }

    /// Red to the camera's colour mask (the block).
    pub fn is_red(self) -> bool {
        self == Material::Block
    }

    fn from_u8(m: u8) -> Material {
        match m {
            1 => Material::Floor,
            2 => Material::Target,
            3 => Material::Wall,
            4 => Material::Obstacle,
            5 => Material::Food,
            6 => Material::Block,
            _ => Material::Sky,
        }
    }
}

#[derive(Debug, Clone, Copy)]
pub(crate) struct SceneItem {
    pub obb: Obb,
    pub height: f32,
    pub material: Material,
}

/// The boxes the sensors see this step (obstacles, remaining food, the block).
pub(crate) fn gather_scene(world: &World, scene: &mut Vec<SceneItem>) {
    scene.clear();
    scene.extend(world.obstacles.iter().map(|o| SceneItem {
        obb: o.obb,
        height: o.height,
        material: Material::Obstacle,
    }));
    scene.extend(world.food.iter().filter(|f| f.alive).map(|f| SceneItem {
        obb: f.solid.obb,
        height: f.solid.height,
        material: Material::Food,
    }));
    if let Some(b) = world.block_solid() {
        scene.push(SceneItem {
            obb: b.obb,
            height: b.height,
            material: Material::Block,
        });
    }
}

/// Distance from `origin` along unit `dir` to the first wall or box.
pub(crate) fn ray_distance(scene: &[SceneItem], half_arena: f32, origin: Vec2, dir: Vec2) -> f32 {
    let mut best = arena_exit(origin, dir, half_arena);
    for item in scene {
        if let Some((t0, _)) = item.obb.ray_interval(origin, dir)
            && t0 < best
        {
            best = t0;
        }
    }
    best
}

/// Horizontal distance from `origin` along unit `dir` to the first wall or box that a ray starting at
/// `height` (m) and rising `rise` m per horizontal metre meets below its top (a rising ray passes over
/// what is lower than it; infinite when it passes over everything).
fn ray_distance_3d(
    scene: &[SceneItem],
    (half_arena, wall_height): (f32, f32),
    origin: Vec2,
    dir: Vec2,
    (height, rise): (f32, f32),
) -> f32 {
    let below = |t: f32, top: f32| height + t * rise < top;
    let wall = arena_exit(origin, dir, half_arena);
    let mut best = if below(wall, wall_height) {
        wall
    } else {
        f32::INFINITY
    };
    for item in scene {
        if let Some((t0, _)) = item.obb.ray_interval(origin, dir)
            && t0 < best
            && below(t0, item.height)
        {
            best = t0;
        }
    }
    best
}

/// The directions of every sensor's IR rays, worked out once per env from the task's [`IrSpec`] (the
/// readings then only cast them).
#[derive(Debug, Clone)]
pub(crate) enum IrRays {
    /// The planar fan: each ray's angle off the sensor's heading (rad).
    Fan(Vec<f32>),
    /// The 3D grid: per sensor, in Robobo's order, its rays.
    Grid(Box<[Vec<GridRay>; 8]>),
}

/// One ray of an [`IrGrid`], in its sensor's frame after the sensor's pitch.
#[derive(Debug, Clone, Copy)]
pub(crate) struct GridRay {
    /// Its direction's angle off the sensor's heading, seen from above (rad, + = left).
    azimuth: f32,
    /// The horizontal part of its unit direction.
    horizontal: f64,
    /// Its rise per horizontal metre, and the sensor's height (m).
    height_and_rise: (f32, f32),
    /// Its length to the floor (m; infinite for a ray at or above the horizon).
    to_floor: f64,
}

impl IrRays {
    pub(crate) fn new(spec: &IrSpec) -> Self {
        match &spec.grid {
            Some(grid) => IrRays::Grid(Box::new(std::array::from_fn(|sensor| grid_rays(grid, sensor)))),
            None => {
                let fan = (spec.fan_deg as f32).to_radians();
                let n = spec.rays.max(1);
                IrRays::Fan(
                    (0..n)
                        .map(|k| {
                            if n == 1 {
                                0.0
                            } else {
                                fan * (k as f32 / (n - 1) as f32 - 0.5)
                            }
                        })
                        .collect(),
                )
            }
        }
    }
}

/// The 8 noise-free IR readings in Robobo's order: per sensor the sum over its rays of
/// `0.1288 * d^-1.7887` for rays that hit within `range` (the planar fan, or the spec's 3D grid).
pub(crate) fn ir_readings(
    rays: &IrRays,
    range: f64,
    scene: &[SceneItem],
    arena: (f32, f32),
    pose: (Vec2, f32),
    out: &mut [f64; 8],
) {
    let (p, heading) = pose;
    let axis = Vec2::from_angle(heading);
    for (i, (value, sensor)) in out.iter_mut().zip(robot::IR_SENSORS.iter()).enumerate() {
        let origin = p
            .add(axis.scale(sensor.x as f32))
            .add(axis.perp().scale(sensor.y as f32));
        let centre = heading + (sensor.heading_deg as f32).to_radians();
        let mut sum = 0.0;
        match rays {
            IrRays::Grid(per_sensor) => {
                for ray in &per_sensor[i] {
                    let mut d = ray.to_floor;
                    if ray.horizontal >= 1e-9 {
                        let dir = Vec2::from_angle(centre + ray.azimuth);
                        let flat = ray_distance_3d(scene, arena, origin, dir, ray.height_and_rise);
                        d = d.min(f64::from(flat) / ray.horizontal);
                    }
                    if d <= range {
                        sum += robot::ir_intensity(d);
                    }
                }
            }
            IrRays::Fan(offsets) => {
                for &offset in offsets {
                    let d = ray_distance(scene, arena.0, origin, Vec2::from_angle(centre + offset));
                    if f64::from(d) <= range {
                        sum += robot::ir_intensity(f64::from(d));
                    }
                }
            }
        }
        *value = sum;
    }
}

/// Sensor `sensor`'s rays of `grid`: `columns x rows` directions spread evenly over the grid's azimuth
/// and elevation, pitched down by the sensor's pitch.
fn grid_rays(grid: &IrGrid, sensor: usize) -> Vec<GridRay> {
    let spread = |(first, last): (f64, f64), n: u32, k: u32| {
        if n <= 1 {
            0.5 * (first + last)
        } else {
            first + (last - first) * f64::from(k) / f64::from(n - 1)
        }
    };
    let (height, pitch) = (grid.height[sensor], grid.pitch_rad[sensor]);
    let (columns, rows) = (grid.columns, grid.rows);
    (0..columns * rows)
        .map(|k| {
            let azimuth = spread(grid.azimuth_rad, columns, k / rows);
            let elevation = spread(grid.elevation_rad, rows, k % rows);
            // The ray's direction in the sensor's frame (x ahead, y left, z up), then pitched down about y.
            let (x, y, z) = (
                elevation.cos() * azimuth.cos(),
                elevation.cos() * azimuth.sin(),
                elevation.sin(),
            );
            let (x, z) = (
                x * pitch.cos() + z * pitch.sin(),
                -x * pitch.sin() + z * pitch.cos(),
            );
            let horizontal = x.hypot(y);
            GridRay {
                azimuth: y.atan2(x) as f32,
                horizontal,
                height_and_rise: (height as f32, (z / horizontal.max(1e-9)) as f32),
                to_floor: if z < 0.0 { height / -z } else { f64::INFINITY },
            }
        })
        .collect()
}

/// One camera frame: the material and horizontal distance each pixel sees (stored column by column,
/// each column top to bottom: the renderer fills a column at a time).
#[derive(Debug, Clone)]
pub struct CameraImage {
    width: usize,
    height: usize,
    materials: Vec<u8>,
    depth: Vec<f32>,
    /// Per row: tangent of the ray's elevation. Per column: the ray's angle relative to the heading.
    row_tan: Vec<f32>,
    /// Per row: distance to the floor per metre of lens height (infinite at or above the horizon).
    row_floor: Vec<f32>,
    /// Whether `row_tan` and `row_floor` never grow from one row to the next (every camera a task file
    /// allows but the most extreme tilts): then each test a pixel's ray makes changes its answer at
    /// most once down a column, and a column is filled from those rows ([`fill_column`]).
    rows_monotone: bool,
    /// Per column: the ray's direction in the robot's frame.
    column_dir: Vec<Vec2>,
    hits: Vec<Hit>,
    /// Per scene box this frame: its centre relative to the lens, and the distance from the centre
    /// beyond which a ray misses it.
    reach: Vec<(Vec2, f32)>,
}

/// How much farther than a box's half diagonal a ray must pass its centre to be taken as missing it
/// without the slab test (m): far more than the test's rounding, so the test would miss it too.
const MISS_MARGIN: f32 = 1e-3;

/// A box a column's ray passes through: where it enters and leaves (m, horizontally), its top (m)
/// and what it is made of.
type Hit = (f32, f32, f32, Material);

/// What a column's ray meets besides the boxes: the arena wall, and the stretch over the target area.
#[derive(Debug, Clone, Copy)]
struct Beyond {
    /// Horizontal distance to the arena wall (m).
    t_wall: f32,
    /// The ray's interval over the target area (empty when it misses it).
    target: (f32, f32),
    /// The lens's height (m).
    lens: f32,
    /// The arena walls' height (m).
    wall_height: f32,
}

impl Beyond {
    /// What a pixel whose ray passes every box sees: the floor (or the target area on it) where the ray
    /// meets the floor inside the arena, else the wall below its top, else the sky; and how far.
    fn seen(&self, tan: f32, t_floor: f32) -> (Material, f32) {
        if t_floor < self.t_wall {
            let m = if t_floor >= self.target.0 && t_floor <= self.target.1 {
                Material::Target
            } else {
                Material::Floor
            };
            (m, t_floor)
        } else if self.lens + self.t_wall * tan <= self.wall_height {
            (Material::Wall, self.t_wall)
        } else {
            (Material::Sky, f32::INFINITY)
        }
    }
}

/// The three tests the ray of a pixel at elevation tangent `tan` (meeting the floor at `t_floor`) makes
/// of a box it passes through, in the order they are made: the floor comes first (the ray meets it
/// before the box: nothing further matters), the box's near face is below the ray, the box's top is
/// below a descending ray. Each turns true at most once going down a column whose rows are monotone.
fn floor_first(t_floor: f32, &(t0, ..): &Hit) -> bool {
    t_floor < t0
}

fn face_below(lens: f32, tan: f32, &(t0, _, height, _): &Hit) -> bool {
    lens + t0 * tan <= height
}

fn top_below(lens: f32, tan: f32, &(_, t1, height, _): &Hit) -> bool {
    tan < 0.0 && lens + t1 * tan <= height
}

/// Fills one column pixel by pixel: each row's ray tries the boxes nearest first.
fn fill_column_per_pixel(
    (row_tan, row_floor): (&[f32], &[f32]),
    hits: &[Hit],
    beyond: &Beyond,
    materials: &mut [u8],
    depth: &mut [f32],
) {
    let lens = beyond.lens;
    let rows = row_tan.iter().zip(row_floor);
    for ((&tan, &floor), (material, d)) in rows.zip(materials.iter_mut().zip(depth.iter_mut())) {
        let t_floor = lens * floor;
        let mut seen = None;
        for hit in hits {
            if floor_first(t_floor, hit) {
                break;
            }
            if face_below(lens, tan, hit) {
                seen = Some((hit.3, hit.0));
                break;
            }
            if top_below(lens, tan, hit) {
                seen = Some((hit.3, (lens - hit.2) / -tan));
                break;
            }
        }
        let (m, distance) = seen.unwrap_or_else(|| beyond.seen(tan, t_floor));
        *material = m as u8;
        *d = distance;
    }
}

/// Fills one column of monotone rows with the same result as [`fill_column_per_pixel`], without a
/// branch per pixel: down such a column each test a ray makes (the floor before the wall, the wall
/// below its top, the floor point within the target area, and each box's three tests) turns true at
/// one row and stays true (or turns false and stays false), so the row where it turns is the count of
/// rows where it does not hold, and the column is filled a stretch of rows at a time. First every row
/// as if it passed all boxes, then each box, nearest first, over the rows no nearer box decided: a box
/// decides exactly the rows from the first of its three turning rows to where a nearer box took over.
fn fill_column(
    (row_tan, row_floor): (&[f32], &[f32]),
    hits: &[Hit],
    beyond: &Beyond,
    materials: &mut [u8],
    depth: &mut [f32],
) {
    let lens = beyond.lens;
    let (t_wall, (target_in, target_out)) = (beyond.t_wall, beyond.target);
    let floor_row = rows_not(row_floor, |f| lens * f < t_wall);
    let wall_row = rows_not(row_tan, |tan| lens + t_wall * tan <= beyond.wall_height);
    let sky_end = wall_row.min(floor_row);
    materials[..sky_end].fill(Material::Sky as u8);
    depth[..sky_end].fill(f32::INFINITY);
    materials[sky_end..floor_row].fill(Material::Wall as u8);
    depth[sky_end..floor_row].fill(t_wall);
    materials[floor_row..].fill(Material::Floor as u8);
    for (d, &f) in depth[floor_row..].iter_mut().zip(&row_floor[floor_row..]) {
        *d = lens * f;
    }
    // The floor point comes nearer down the column: beyond the target's far edge, then inside, then
    // short of its near edge.
    let target_from = rows_not(row_floor, |f| lens * f <= target_out).max(floor_row);
    let target_to = (row_floor.len() - rows_not(row_floor, |f| lens * f >= target_in)).max(target_from);
    materials[target_from..target_to].fill(Material::Target as u8);

    let mut decided_from = row_tan.len();
    for hit in hits {
        let floor_row = rows_not(row_floor, |f| floor_first(lens * f, hit));
        let face_row = rows_not(row_tan, |tan| face_below(lens, tan, hit));
        let top_row = rows_not(row_tan, |tan| top_below(lens, tan, hit));
        let first = floor_row.min(face_row).min(top_row);
        if first < decided_from {
            let (t0, _, height, m) = *hit;
            let top_end = face_row.min(floor_row).min(decided_from);
            materials[first..top_end].fill(m as u8);
            for (d, &tan) in depth[first..top_end].iter_mut().zip(&row_tan[first..top_end]) {
                *d = (lens - height) / -tan;
            }
            let face = face_row.max(first)..floor_row.min(decided_from);
            if !face.is_empty() {
                materials[face.clone()].fill(m as u8);
                depth[face].fill(t0);
            }
            decided_from = first;
        }
        if decided_from == 0 {
            break;
        }
    }
}

/// The rows where `holds` is false: the first row where it holds, for a test that turns true once
/// down a column (counted without a branch, so the compiler vectorises it).
fn rows_not(values: &[f32], holds: impl Fn(f32) -> bool) -> usize {
    values.iter().fold(0u32, |n, &v| n + u32::from(!holds(v))) as usize
}

/// The camera's colour features, counted from the material each pixel sees: an exact colour mask
/// (green = food and the target area, red = the block), as the course's HSV threshold would give on
/// these flat colours.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CameraFeatures {
    /// Green fraction (0..100) in the left, centre and right vertical thirds.
    pub green: [f64; 3],
    /// Red fraction (0..100) in the left, centre and right vertical thirds.
    pub red: [f64; 3],
    /// Green fraction (0..100) of the bottom third.
    pub green_bottom: f64,
    /// Whether any pixel of the bottom third is red.
    pub red_bottom: bool,
}

/// Pixel counts of one frame on a `w x h` grid, per vertical third and in the bottom third, from which
/// [`CameraFeatures`] are the percentages.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct PixelCounts {
    pub green: [usize; 3],
    pub red: [usize; 3],
    pub green_bottom: usize,
    pub red_bottom: bool,
}

impl CameraFeatures {
    /// The features of `counts` on a `(w, h)` grid whose thirds hold `third_columns` columns each: every
    /// counter of the camera (the material mask's, the image's colour classes) ends here, so the thirds,
    /// the bottom third (rows from `ceil(2 h / 3)`) and the percentages are computed once.
    pub(crate) fn from_counts(
        counts: PixelCounts,
        third_columns: [usize; 3],
        (w, h): (usize, usize),
    ) -> Self {
        let pct = |count: usize, of: usize| {
            if of == 0 {
                0.0
            } else {
                100.0 * count as f64 / of as f64
            }
        };
        let bottom_rows = h - (2 * h).div_ceil(3);
        CameraFeatures {
            green: [0, 1, 2].map(|i| pct(counts.green[i], third_columns[i] * h)),
            red: [0, 1, 2].map(|i| pct(counts.red[i], third_columns[i] * h)),
            green_bottom: pct(counts.green_bottom, bottom_rows * w),
            red_bottom: counts.red_bottom,
        }
    }
}

impl CameraImage {
    pub(crate) fn new(spec: &CameraSpec) -> Self {
        let (w, h) = (spec.width as usize, spec.height as usize);
        let half_h = (spec.hfov_deg.to_radians() / 2.0).tan();
        let half_v = half_h * h as f64 / w as f64;
        let tilt = spec.tilt_deg.to_radians();
        let row_tan: Vec<f32> = (0..h)
            .map(|r| {
                let ndc = 1.0 - 2.0 * (r as f64 + 0.5) / h as f64;
                (tilt + (ndc * half_v).atan()).tan() as f32
            })
            .collect();
        let pan = spec.pan_deg.to_radians();
        let column_dir = (0..w)
            .map(|c| {
                let ndc = 1.0 - 2.0 * (c as f64 + 0.5) / w as f64;
                Vec2::from_angle((pan + (ndc * half_h).atan()) as f32)
            })
            .collect();
        let row_floor: Vec<f32> = row_tan
            .iter()
            .map(|&t: &f32| if t < 0.0 { 1.0 / -t } else { f32::INFINITY })
            .collect();
        let never_grows = |v: &[f32]| v.windows(2).all(|p| p[1] <= p[0]);
        let rows_monotone = never_grows(&row_tan) && never_grows(&row_floor);
        Self {
            width: w,
            height: h,
            materials: vec![0; w * h],
            depth: vec![0.0; w * h],
            row_tan,
            row_floor,
            rows_monotone,
            column_dir,
            hits: Vec::new(),
            reach: Vec::new(),
        }
    }

    /// Width (px).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height (px).
    pub fn height(&self) -> usize {
        self.height
    }

    /// What pixel (`column`, `row`) sees; `Sky` outside the image.
    pub fn material(&self, column: usize, row: usize) -> Material {
        if column >= self.width || row >= self.height {
            return Material::Sky;
        }
        Material::from_u8(self.materials[column * self.height + row])
    }

    /// The pixel's colour, shaded by distance.
    pub fn rgb(&self, column: usize, row: usize) -> [u8; 3] {
        let m = self.material(column, row);
        if m == Material::Sky {
            return m.rgb();
        }
        let d = self.depth[column * self.height + row];
        let shade = 1.0 / (1.0 + 0.35 * d);
        m.rgb().map(|c| (f32::from(c) * (0.35 + 0.65 * shade)) as u8)
    }

    /// The frame as `IRobobo.read_image_front()` gives it: `height x width x 3` bytes in OpenCV's BGR
    /// order, row by row from the top, each pixel [`CameraImage::rgb`]'s colour.
    pub fn to_bgr(&self) -> Vec<u8> {
        let mut bgr = Vec::with_capacity(self.width * self.height * 3);
        for row in 0..self.height {
            for column in 0..self.width {
                let [red, green, blue] = self.rgb(column, row);
                bgr.extend([blue, green, red]);
            }
        }
        bgr
    }

    /// Renders the frame from `pose` with the lens at `mount_height` and returns its colour features.
    pub(crate) fn render(
        &mut self,
        scene: &[SceneItem],
        world: &World,
        pose: (Vec2, f32),
        mount_height: f32,
        wall_height: f32,
    ) -> CameraFeatures {
        let (p, heading) = pose;
        let (sin_h, cos_h) = heading.sin_cos();
        let lens = p.add(Vec2::new(cos_h, sin_h).scale(robot::CAMERA_X as f32));
        let h = self.height;
        // Each box's centre seen from the lens, and how far from it a ray must pass to miss it: its
        // half diagonal, plus a millimetre for the slab test's rounding (a few micrometres at most).
        self.reach.clear();
        self.reach.extend(
            scene
                .iter()
                .map(|item| (item.obb.centre.sub(lens), item.obb.half.length() + MISS_MARGIN)),
        );
        // A lens height the monotone fill cannot assume (never for a valid task) takes the per-pixel path.
        let monotone = self.rows_monotone && mount_height > 0.0 && mount_height.is_finite();
        for c in 0..self.width {
            let local = self.column_dir[c];
            let dir = Vec2::new(
                cos_h * local.x - sin_h * local.y,
                sin_h * local.x + cos_h * local.y,
            );
            let t_wall = arena_exit(lens, dir, world.half_arena);
            // The stretch of this column's ray over the target area: floor hits in it are green.
            let target = world
                .target
                .and_then(|t| t.ray_interval(lens, dir))
                .unwrap_or((f32::INFINITY, f32::NEG_INFINITY));
            self.hits.clear();
            for (item, &(to_centre, reach)) in scene.iter().zip(&self.reach) {
                // A box whose circumscribed circle the ray passes by (or lies behind) cannot be hit:
                // the exact slab test is left for the boxes near the ray.
                let across = dir.x * to_centre.y - dir.y * to_centre.x;
                if across.abs() > reach || to_centre.dot(dir) < -reach {
                    continue;
                }
                if let Some((t0, t1)) = item.obb.ray_interval(lens, dir)
                    && t0 < t_wall
                {
                    self.hits.push((t0, t1, item.height, item.material));
                }
            }
            if self.hits.len() > 1 {
                self.hits.sort_by(|a, b| a.0.total_cmp(&b.0));
            }
            let beyond = Beyond {
                t_wall,
                target,
                lens: mount_height,
                wall_height,
            };
            let rows = (self.row_tan.as_slice(), self.row_floor.as_slice());
            let materials = &mut self.materials[c * h..(c + 1) * h];
            let depth = &mut self.depth[c * h..(c + 1) * h];
            if monotone {
                fill_column(rows, &self.hits, &beyond, materials, depth);
            } else {
                fill_column_per_pixel(rows, &self.hits, &beyond, materials, depth);
            }
        }
        self.features()
    }

    /// The colour features of the current frame.
    pub fn features(&self) -> CameraFeatures {
        let (w, h) = (self.width, self.height);
        let mut green = [0usize; 3];
        let mut red = [0usize; 3];
        let mut third_columns = [0usize; 3];
        for c in 0..w {
            third_columns[c * 3 / w] += 1;
        }
        let bottom_start = (2 * h).div_ceil(3);
        let mut green_bottom = 0usize;
        let mut red_bottom = false;
        // Counted a byte at a time into byte-wide counters (which the compiler vectorises), 255 pixels
        // at most per counter: every frame is counted so.
        let count = |pixels: &[u8], is: &dyn Fn(u8) -> bool| -> usize {
            pixels
                .chunks(255)
                .map(|chunk| usize::from(chunk.iter().fold(0u8, |n, &m| n + u8::from(is(m)))))
                .sum()
        };
        let is_green = |m: u8| m == Material::Food as u8 || m == Material::Target as u8;
        let is_red = |m: u8| m == Material::Block as u8;
        for c in 0..w {
            let third = c * 3 / w;
            let (upper, bottom) = self.materials[c * h..(c + 1) * h].split_at(bottom_start);
            let green_low = count(bottom, &is_green);
            let red_low = count(bottom, &is_red);
            green[third] += count(upper, &is_green) + green_low;
            red[third] += count(upper, &is_red) + red_low;
            green_bottom += green_low;
            red_bottom |= red_low > 0;
        }
        CameraFeatures::from_counts(
            PixelCounts {
                green,
                red,
                green_bottom,
                red_bottom,
            },
            third_columns,
            (w, h),
        )
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::{Env, Task};

    fn task(name: &str) -> Task {
        Task::from_path(format!(
            "{}/../../scenarios/tasks/{name}.ron",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap()
    }

    /// Renders `camera` from `env`'s robot pose.
    fn render(camera: &mut CameraImage, env: &Env, mount_height: f64) -> CameraFeatures {
        let wall_height = env.task().wall_height as f32;
        camera.render(
            env.scene(),
            env.world(),
            env.world().robot_pose(),
            mount_height as f32,
            wall_height,
        )
    }

    /// The column fill by turning rows is the per-pixel scan, pixel for pixel and bit for bit (depth
    /// included), on every task with boxes, food, the block and the target in view, for cameras tilted
    /// down, level and up and lenses low and high; and the frames seen use every material.
    #[test]
    fn the_monotone_fill_gives_every_pixel_what_the_per_pixel_scan_gives() {
        let mut seen = [0u64; 7];
        let cameras = [
            (-20.0, 60.0, 0.12),
            (0.0, 120.0, 0.05),
            (30.0, 120.0, 0.3),
            (-45.0, 90.0, 0.12),
        ];
        for name in ["avoid", "explore", "collect", "push_home", "touch_front"] {
            let task = task(name);
            let mut env = Env::new(&task).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(7);
            for step in 0..600u64 {
                if env.step(rng.random_range(0..env.num_actions())).unwrap().done() {
                    env.reset(step);
                }
                let (tilt_deg, hfov_deg, mount_height) = cameras[step as usize % cameras.len()];
                let spec = CameraSpec {
                    tilt_deg,
                    hfov_deg,
                    mount_height,
                    ..task.camera
                };
                let mut fast = CameraImage::new(&spec);
                assert!(fast.rows_monotone, "{name}: camera {spec:?}");
                let mut slow = fast.clone();
                slow.rows_monotone = false;
                let features = render(&mut fast, &env, mount_height);
                assert_eq!(
                    features,
                    render(&mut slow, &env, mount_height),
                    "{name} step {step}"
                );
                assert_eq!(fast.materials, slow.materials, "{name} step {step}");
                let bits = |image: &CameraImage| image.depth.iter().map(|d| d.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&fast), bits(&slow), "{name} step {step}");
                for &m in &fast.materials {
                    seen[usize::from(m)] += 1;
                }
            }
        }
        assert!(seen.iter().all(|&n| n > 100), "pixels per material: {seen:?}");
    }

    /// A camera tilted so far up that its top rows look back over the vertical has rows that do not
    /// descend: it is rendered pixel by pixel, and still sees the floor below and the sky above.
    #[test]
    fn a_camera_whose_rows_do_not_descend_is_rendered_pixel_by_pixel() {
        let task = task("avoid");
        let spec = CameraSpec {
            width: 8,
            tilt_deg: 45.0,
            hfov_deg: 150.0,
            ..task.camera
        };
        let mut camera = CameraImage::new(&spec);
        assert!(!camera.rows_monotone);
        let env = Env::new(&task).unwrap();
        render(&mut camera, &env, spec.mount_height);
        let bottom = spec.height as usize - 1;
        assert!((0..8).all(|c| camera.material(c, bottom) == Material::Floor));
    }
}
