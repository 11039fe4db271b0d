//! Small 2-D and 3-D vector types (f64), enough for kinematics, projection and collision.

use std::ops::{Add, Mul, Neg, Sub};

/// A 2-D point or vector (metres in the world plane).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct V2 {
    /// x coordinate.
    pub x: f64,
    /// y coordinate.
    pub y: f64,
}

/// A 3-D point or vector (metres in the world, z up).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct V3 {
    /// x coordinate.
    pub x: f64,
    /// y coordinate.
    pub y: f64,
    /// z coordinate.
    pub z: f64,
}

impl V2 {
    /// A vector from its coordinates.
    #[must_use]
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }
    /// From an array.
    #[must_use]
    pub const fn from_array(a: [f64; 2]) -> Self {
        Self { x: a[0], y: a[1] }
    }
    /// Dot product.
    #[must_use]
    pub fn dot(self, o: Self) -> f64 {
        self.x * o.x + self.y * o.y
    }
    /// z component of the cross product.
    #[must_use]
    pub fn cross(self, o: Self) -> f64 {
        self.x * o.y - self.y * o.x
    }
    /// Squared length.
    #[must_use]
    pub fn norm2(self) -> f64 {
        self.dot(self)
    }
    /// Length.
    #[must_use]
    pub fn norm(self) -> f64 {
        self.norm2().sqrt()
    }
    /// The unit vector at angle `a` (radians) from +x.
    #[must_use]
    pub fn polar(a: f64) -> Self {
        Self::new(a.cos(), a.sin())
    }
    /// Rotated by `a` radians counter-clockwise.
    #[must_use]
    pub fn rotate(self, a: f64) -> Self {
        let (s, c) = a.sin_cos();
        Self::new(c * self.x - s * self.y, s * self.x + c * self.y)
    }
    /// As a 3-D point with z = 0.
    #[must_use]
    pub fn to_v3(self) -> V3 {
        V3::new(self.x, self.y, 0.0)
    }
}

impl V3 {
    /// A vector from its coordinates.
    #[must_use]
    pub const fn new(x: f64, y: f64, z: f64) -> Self {
        Self { x, y, z }
    }
    /// From an array.
    #[must_use]
    pub const fn from_array(a: [f64; 3]) -> Self {
        Self { x: a[0], y: a[1], z: a[2] }
    }
    /// As an array.
    #[must_use]
    pub const fn to_array(self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }
    /// Dot product.
    #[must_use]
    pub fn dot(self, o: Self) -> f64 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    /// Cross product.
    #[must_use]
    pub fn cross(self, o: Self) -> Self {
        Self::new(self.y * o.z - self.z * o.y, self.z * o.x - self.x * o.z, self.x * o.y - self.y * o.x)
    }
    /// Squared length.
    #[must_use]
    pub fn norm2(self) -> f64 {
        self.dot(self)
    }
    /// Length.
    #[must_use]
    pub fn norm(self) -> f64 {
        self.norm2().sqrt()
    }
    /// Unit vector in the same direction (zero stays zero).
    #[must_use]
    pub fn normalized(self) -> Self {
        let n = self.norm();
        if n > 0.0 {
            self * (1.0 / n)
        } else {
            self
        }
    }
    /// Component-wise minimum.
    #[must_use]
    pub fn min(self, o: Self) -> Self {
        Self::new(self.x.min(o.x), self.y.min(o.y), self.z.min(o.z))
    }
    /// Component-wise maximum.
    #[must_use]
    pub fn max(self, o: Self) -> Self {
        Self::new(self.x.max(o.x), self.y.max(o.y), self.z.max(o.z))
    }
}

macro_rules! vec_ops {
    ($t:ident, $($f:ident),+) => {
        impl Add for $t {
            type Output = $t;
            fn add(self, o: $t) -> $t { $t { $($f: self.$f + o.$f),+ } }
        }
        impl Sub for $t {
            type Output = $t;
            fn sub(self, o: $t) -> $t { $t { $($f: self.$f - o.$f),+ } }
        }
        impl Mul<f64> for $t {
            type Output = $t;
            fn mul(self, s: f64) -> $t { $t { $($f: self.$f * s),+ } }
        }
        impl Neg for $t {
            type Output = $t;
            fn neg(self) -> $t { $t { $($f: -self.$f),+ } }
        }
    };
}
vec_ops!(V2, x, y);
vec_ops!(V3, x, y, z);

/// A rigid transform in 3-D: `p_world = rot * p_local + trans` (rotation as row-major 3×3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Iso3 {
    /// Rotation matrix, row-major.
    pub rot: [[f64; 3]; 3],
    /// Translation.
    pub trans: V3,
}

impl Iso3 {
    /// The identity transform.
    pub const IDENTITY: Self =
        Self { rot: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], trans: V3::new(0.0, 0.0, 0.0) };

    /// The standard Denavit–Hartenberg link transform `Rz(theta) Tz(d) Tx(a) Rx(alpha)`.
    #[must_use]
    pub fn dh(theta: f64, d: f64, a: f64, alpha: f64) -> Self {
        let (st, ct) = theta.sin_cos();
        let (sa, ca) = alpha.sin_cos();
        Self {
            rot: [[ct, -st * ca, st * sa], [st, ct * ca, -ct * sa], [0.0, sa, ca]],
            trans: V3::new(a * ct, a * st, d),
        }
    }

    /// Composition `self * o` (apply `o` first).
    #[must_use]
    pub fn compose(&self, o: &Self) -> Self {
        let mut rot = [[0.0; 3]; 3];
        for (i, row) in rot.iter_mut().enumerate() {
            for (j, cell) in row.iter_mut().enumerate() {
                *cell = (0..3).map(|k| self.rot[i][k] * o.rot[k][j]).sum();
            }
        }
        Self { rot, trans: self.apply(o.trans) }
    }

    /// Transforms a point.
    #[must_use]
    pub fn apply(&self, p: V3) -> V3 {
        self.rotate(p) + self.trans
    }

    /// Rotates a vector.
    #[must_use]
    pub fn rotate(&self, p: V3) -> V3 {
        let r = &self.rot;
        V3::new(
            r[0][0] * p.x + r[0][1] * p.y + r[0][2] * p.z,
            r[1][0] * p.x + r[1][1] * p.y + r[1][2] * p.z,
            r[2][0] * p.x + r[2][1] * p.y + r[2][2] * p.z,
        )
    }

    /// The local z axis in world coordinates.
    #[must_use]
    pub fn z_axis(&self) -> V3 {
        V3::new(self.rot[0][2], self.rot[1][2], self.rot[2][2])
    }
}

/// Wraps an angle to `[-pi, pi)`.
#[must_use]
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut w = (a + std::f64::consts::PI).rem_euclid(two_pi) - std::f64::consts::PI;
    if w >= std::f64::consts::PI {
        w -= two_pi;
    }
    w
}

/// SplitMix64: a well-mixed 64-bit hash used to derive per-frame and per-camera seeds.
#[must_use]
pub fn mix_seed(a: u64, b: u64) -> u64 {
    let mut z = a ^ b.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(0x632B_E59B_D9B4_E019);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_angle_range() {
        use std::f64::consts::PI;
        assert!((wrap_angle(3.0 * PI) - (-PI)).abs() < 1e-12);
        assert!((wrap_angle(0.5) - 0.5).abs() < 1e-12);
        assert!((wrap_angle(-0.5 - 2.0 * PI) + 0.5).abs() < 1e-12);
    }

    #[test]
    fn dh_composes() {
        let t = Iso3::dh(std::f64::consts::FRAC_PI_2, 1.0, 2.0, 0.0);
        let p = t.apply(V3::new(0.0, 0.0, 0.0));
        assert!((p.x).abs() < 1e-12 && (p.y - 2.0).abs() < 1e-12 && (p.z - 1.0).abs() < 1e-12);
        let c = Iso3::IDENTITY.compose(&t);
        assert_eq!(c, t);
    }
}
