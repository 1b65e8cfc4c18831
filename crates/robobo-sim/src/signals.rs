//! The signal table: the same names in the same order for every task.

/// The number of signals.
pub const NUM_SIGNALS: usize = 44;

/// The signal names, in the order of [`crate::Env::signals`]. Units and neutral values:
///
/// | signal | meaning |
/// | --- | --- |
/// | `ir_back_l` .. `ir_front_ll` | the 8 IR readings in Robobo's order (BackL, BackR, FrontL, FrontR, FrontC, FrontRR, BackC, FrontLL), noise included: the sum over the sensor's rays of `0.1288 * d^-1.7887` (d in m, clamped at 0.01 m; a ray that hits nothing within the task's `ir.range` adds 0). Larger is closer; 0 = nothing in range. One ray reads 140.9 at 2 cm, 27.36 at 5 cm, 7.918 at 10 cm, 2.292 at 20 cm. |
/// | `wheel_left`, `wheel_right` | the last action's wheel commands, -100..100 (0 after reset) |
/// | `action` | index of the last action (-1 after reset) |
/// | `green_left`, `green_center`, `green_right` | camera green fraction per vertical third, 0..100 |
/// | `red_left`, `red_center`, `red_right` | camera red fraction per vertical third, 0..100 |
/// | `red_bottom` | 1 if any pixel of the image's bottom third is red |
/// | `green_bottom` | green fraction of the bottom third, 0..100 |
/// | `x`, `y`, `heading` | the axle midpoint (m, arena centre = 0) and heading (rad, (-pi, pi], 0 = +x) |
/// | `speed` | forward speed over the last step (m/s): net displacement along the mean heading / step duration |
/// | `displacement` | net distance the axle midpoint moved this step (m) |
/// | `distance_travelled` | path length so far this episode (m) |
/// | `collided` | 1 if the robot (body or pusher) touched a wall or obstacle at any physics step of this agent step |
/// | `collisions` | agent steps with `collided` so far this episode |
/// | `food_distance`, `food_bearing` | axle midpoint to the nearest remaining food's centre (m) and its bearing (rad, 0 = ahead, + = left); with no food left or none in the task: the arena diagonal and 0 |
/// | `food_collected` | food blocks collected this step |
/// | `food_total` | food blocks collected so far |
/// | `food_remaining` | food blocks left (0 in a task without food) |
/// | `block_distance`, `block_bearing` | axle midpoint to the red block's centre (m, rad); no block: the arena diagonal and 0 |
/// | `block_in_pusher` | 1 if the block's centre is inside the pusher's mouth (no pusher: touching the front) |
/// | `block_target_distance` | block centre to target centre (m); no block or target: the arena diagonal |
/// | `target_distance`, `target_bearing` | axle midpoint to the target area's centre (m, rad); no target: the arena diagonal and 0 |
/// | `delivered` | 1 if the block's centre lies inside the target area |
/// | `step` | agent steps so far this episode |
/// | `contact` | 1 if the robot (body or pusher) came within 2 mm of the block at any physics step of this agent step |
/// | `contact_front` | 1 if that first contact was with the front: the block's centre ahead of the body's front face and within the body's width (the pusher's mouth and prong tips count) |
/// | `contact_other` | 1 if that first contact was with any other part (a side, the back, the outside of a prong) |
/// | `wall_hit` | 1 if the robot touched an arena wall at any physics step of this agent step (obstacles excluded) |
pub const SIGNAL_NAMES: [&str; NUM_SIGNALS] = [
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
    "x",
    "y",
    "heading",
    "speed",
    "displacement",
    "distance_travelled",
    "collided",
    "collisions",
    "food_distance",
    "food_bearing",
    "food_collected",
    "food_total",
    "food_remaining",
    "block_distance",
    "block_bearing",
    "block_in_pusher",
    "block_target_distance",
    "target_distance",
    "target_bearing",
    "delivered",
    "step",
    "contact",
    "contact_front",
    "contact_other",
    "wall_hit",
];

/// Index of each signal in [`SIGNAL_NAMES`].
pub(crate) mod idx {
    pub const IR: usize = 0;
    pub const WHEEL_LEFT: usize = 8;
    pub const WHEEL_RIGHT: usize = 9;
    pub const ACTION: usize = 10;
    pub const GREEN: usize = 11;
    pub const RED: usize = 14;
    pub const RED_BOTTOM: usize = 17;
    pub const GREEN_BOTTOM: usize = 18;
    pub const X: usize = 19;
    pub const Y: usize = 20;
    pub const HEADING: usize = 21;
    pub const SPEED: usize = 22;
    pub const DISPLACEMENT: usize = 23;
    pub const DISTANCE_TRAVELLED: usize = 24;
    pub const COLLIDED: usize = 25;
    pub const COLLISIONS: usize = 26;
    pub const FOOD_DISTANCE: usize = 27;
    pub const FOOD_BEARING: usize = 28;
    pub const FOOD_COLLECTED: usize = 29;
    pub const FOOD_TOTAL: usize = 30;
    pub const FOOD_REMAINING: usize = 31;
    pub const BLOCK_DISTANCE: usize = 32;
    pub const BLOCK_BEARING: usize = 33;
    pub const BLOCK_IN_PUSHER: usize = 34;
    pub const BLOCK_TARGET_DISTANCE: usize = 35;
    pub const TARGET_DISTANCE: usize = 36;
    pub const TARGET_BEARING: usize = 37;
    pub const DELIVERED: usize = 38;
    pub const STEP: usize = 39;
    pub const CONTACT: usize = 40;
    pub const CONTACT_FRONT: usize = 41;
    pub const CONTACT_OTHER: usize = 42;
    pub const WALL_HIT: usize = 43;
}

/// The index of signal `name` in [`SIGNAL_NAMES`].
pub fn signal_index(name: &str) -> Option<usize> {
    SIGNAL_NAMES.iter().position(|&n| n == name)
}
