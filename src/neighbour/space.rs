//! How distances are measured: free space, or a periodic box by the minimum image.

use crate::math::Vec3;

/// How distances are measured: plain space, or a periodic box (minimum image).
pub trait Space: Sync {
    /// Vector from `a` to `b`.
    fn delta(&self, a: &Vec3, b: &Vec3) -> Vec3;
    /// `(size, size / 2)` of a periodic box whose minimum image [`Space::delta`] takes
    /// ([`PeriodicSpace::image`]); `None` when `delta` is the plain difference.
    fn periodic_box(&self) -> Option<(Vec3, Vec3)>;
    /// A position moved less than a box length brought back into the space
    /// ([`PeriodicSpace::wrap`]; unchanged in free space).
    fn wrap(&self, x: Vec3) -> Vec3;
}

/// Non-periodic space (die and open containers).
#[derive(Debug, Clone, Copy)]
pub struct FreeSpace;

impl Space for FreeSpace {
    #[inline(always)]
    fn delta(&self, a: &Vec3, b: &Vec3) -> Vec3 {
        b - a
    }
    #[inline(always)]
    fn periodic_box(&self) -> Option<(Vec3, Vec3)> {
        None
    }
    #[inline(always)]
    fn wrap(&self, x: Vec3) -> Vec3 {
        x
    }
}

/// Periodic box [0, l) with minimum-image distances.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct PeriodicSpace {
    /// Box size, m.
    pub size: Vec3,
    /// size / 2.
    pub half: Vec3,
}

impl PeriodicSpace {
    /// A periodic space of `size`.
    pub fn new(size: Vec3) -> Self {
        PeriodicSpace {
            size,
            half: size * 0.5,
        }
    }

    /// Minimum image of a separation `d` whose components lie within ±1.5 box lengths (true
    /// for positions kept in the box by [`PeriodicSpace::wrap`] and moved less than half a box
    /// since). Comparisons instead of `round`, which is a library call on baseline x86-64.
    #[inline(always)]
    pub fn image(&self, mut d: Vec3) -> Vec3 {
        for k in 0..3 {
            let x = d[k];
            d[k] = if x > self.half[k] {
                x - self.size[k]
            } else if x < -self.half[k] {
                x + self.size[k]
            } else {
                x
            };
        }
        d
    }

    /// Bring a position that left the box by less than a box length back into [0, l).
    #[inline(always)]
    pub fn wrap(&self, mut x: Vec3) -> Vec3 {
        for k in 0..3 {
            if x[k] >= self.size[k] {
                x[k] -= self.size[k];
            } else if x[k] < 0.0 {
                x[k] += self.size[k];
            }
        }
        x
    }
}

impl Space for PeriodicSpace {
    #[inline(always)]
    fn delta(&self, a: &Vec3, b: &Vec3) -> Vec3 {
        self.image(b - a)
    }
    #[inline(always)]
    fn periodic_box(&self) -> Option<(Vec3, Vec3)> {
        Some((self.size, self.half))
    }
    #[inline(always)]
    fn wrap(&self, x: Vec3) -> Vec3 {
        PeriodicSpace::wrap(self, x)
    }
}
