//! The sensors' own scene representation: oriented boxes and ray/box intervals in the floor plane.
//!
//! The IR sensors and the camera cast against this rather than rapier's query pipeline: a scene of a
//! few dozen boxes is cheapest as a flat array scanned with the slab test.

/// A 2D point or direction.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Vec2 {
    /// x (m).
    pub x: f32,
    /// y (m).
    pub y: f32,
}

impl Vec2 {
    /// `(x, y)`.
    pub const fn new(x: f32, y: f32) -> Self {
        Self { x, y }
    }

    /// The unit vector at `angle` radians from +x.
    pub fn from_angle(angle: f32) -> Self {
        let (s, c) = angle.sin_cos();
        Self::new(c, s)
    }

    pub(crate) fn dot(self, o: Vec2) -> f32 {
        self.x * o.x + self.y * o.y
    }

    pub(crate) fn length(self) -> f32 {
        self.dot(self).sqrt()
    }

    /// The vector turned by +90 degrees.
    pub(crate) fn perp(self) -> Vec2 {
        Vec2::new(-self.y, self.x)
    }

    pub(crate) fn add(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x + o.x, self.y + o.y)
    }

    pub(crate) fn sub(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x - o.x, self.y - o.y)
    }

    pub(crate) fn scale(self, k: f32) -> Vec2 {
        Vec2::new(self.x * k, self.y * k)
    }
}

/// An oriented box on the floor: centre, unit x axis, half extents.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Obb {
    pub centre: Vec2,
    /// The box's local x axis (unit); its y axis is `axis.perp()`.
    pub axis: Vec2,
    pub half: Vec2,
}

impl Obb {
    pub fn new(centre: Vec2, angle: f32, half: Vec2) -> Self {
        Self {
            centre,
            axis: Vec2::from_angle(angle),
            half,
        }
    }

    /// `p` in the box's frame.
    pub fn to_local(self, p: Vec2) -> Vec2 {
        let d = p.sub(self.centre);
        Vec2::new(d.dot(self.axis), d.dot(self.axis.perp()))
    }

    /// A point of the box frame in world coordinates.
    pub fn to_world(self, local: Vec2) -> Vec2 {
        self.centre
            .add(self.axis.scale(local.x))
            .add(self.axis.perp().scale(local.y))
    }

    pub fn contains(&self, p: Vec2) -> bool {
        let l = self.to_local(p);
        l.x.abs() <= self.half.x && l.y.abs() <= self.half.y
    }

    /// The four corners, counter-clockwise.
    pub fn corners(&self) -> [Vec2; 4] {
        let (hx, hy) = (self.half.x, self.half.y);
        [
            self.to_world(Vec2::new(hx, hy)),
            self.to_world(Vec2::new(-hx, hy)),
            self.to_world(Vec2::new(-hx, -hy)),
            self.to_world(Vec2::new(hx, -hy)),
        ]
    }

    /// The parameter interval `[t_in, t_out]` (t_out >= 0) over which the ray `origin + t * dir`
    /// (`dir` a unit vector) lies inside the box, `t_in` clamped at 0 when the origin is inside.
    pub fn ray_interval(&self, origin: Vec2, dir: Vec2) -> Option<(f32, f32)> {
        let o = self.to_local(origin);
        let d = Vec2::new(dir.dot(self.axis), dir.dot(self.axis.perp()));
        let mut t_in = 0.0f32;
        let mut t_out = f32::INFINITY;
        for (oc, dc, h) in [(o.x, d.x, self.half.x), (o.y, d.y, self.half.y)] {
            if dc.abs() < 1e-9 {
                if oc.abs() > h {
                    return None;
                }
            } else {
                let inv = 1.0 / dc;
                let (a, b) = ((-h - oc) * inv, (h - oc) * inv);
                let (a, b) = if a < b { (a, b) } else { (b, a) };
                t_in = t_in.max(a);
                t_out = t_out.min(b);
                if t_in > t_out {
                    return None;
                }
            }
        }
        Some((t_in, t_out))
    }

    /// Whether two boxes overlap (separating axis test).
    pub fn overlaps(&self, other: &Obb) -> bool {
        let axes = [self.axis, self.axis.perp(), other.axis, other.axis.perp()];
        let d = other.centre.sub(self.centre);
        axes.iter().all(|&a| {
            let r1 = self.half.x * self.axis.dot(a).abs() + self.half.y * self.axis.perp().dot(a).abs();
            let r2 = other.half.x * other.axis.dot(a).abs() + other.half.y * other.axis.perp().dot(a).abs();
            d.dot(a).abs() <= r1 + r2
        })
    }
}

/// Distance along the unit ray `origin + t * dir` (origin inside) to the square arena's wall at
/// `|x| = half` or `|y| = half`.
pub(crate) fn arena_exit(origin: Vec2, dir: Vec2, half: f32) -> f32 {
    let axis = |o: f32, d: f32| {
        if d > 1e-9 {
            (half - o) / d
        } else if d < -1e-9 {
            (-half - o) / d
        } else {
            f32::INFINITY
        }
    };
    axis(origin.x, dir.x).min(axis(origin.y, dir.y)).max(0.0)
}

/// `angle` wrapped to (-pi, pi].
pub(crate) fn wrap_angle(angle: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let a = (angle + std::f64::consts::PI).rem_euclid(tau) - std::f64::consts::PI;
    if a <= -std::f64::consts::PI { a + tau } else { a }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ray_enters_and_leaves_an_axis_aligned_box() {
        let b = Obb::new(Vec2::new(1.0, 0.0), 0.0, Vec2::new(0.25, 0.5));
        let (t0, t1) = b.ray_interval(Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0)).unwrap();
        assert!((t0 - 0.75).abs() < 1e-6 && (t1 - 1.25).abs() < 1e-6);
        assert!(
            b.ray_interval(Vec2::new(0.0, 0.0), Vec2::new(-1.0, 0.0))
                .is_none()
        );
        assert!(b.ray_interval(Vec2::new(0.0, 0.6), Vec2::new(1.0, 0.0)).is_none());
    }

    #[test]
    fn ray_hits_a_rotated_box_at_its_corner_distance() {
        // A unit square turned 45 degrees at (2, 0): its near corner is at x = 2 - sqrt(2)/2.
        let b = Obb::new(
            Vec2::new(2.0, 0.0),
            std::f32::consts::FRAC_PI_4,
            Vec2::new(0.5, 0.5),
        );
        let (t0, _) = b.ray_interval(Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0)).unwrap();
        assert!((t0 - (2.0 - 0.5f32.sqrt())).abs() < 1e-5, "{t0}");
    }

    #[test]
    fn arena_exit_and_overlap() {
        assert!((arena_exit(Vec2::new(0.5, 0.0), Vec2::new(1.0, 0.0), 1.0) - 0.5).abs() < 1e-6);
        let a = Obb::new(Vec2::new(0.0, 0.0), 0.0, Vec2::new(0.5, 0.5));
        let b = Obb::new(
            Vec2::new(1.1, 0.0),
            std::f32::consts::FRAC_PI_4,
            Vec2::new(0.5, 0.5),
        );
        // b's corner reaches 1.1 - 0.707 = 0.393 < 0.5: they overlap; moved to 1.3 they do not.
        assert!(a.overlaps(&b));
        let c = Obb::new(
            Vec2::new(1.3, 0.0),
            std::f32::consts::FRAC_PI_4,
            Vec2::new(0.5, 0.5),
        );
        assert!(!a.overlaps(&c));
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
    }
}
