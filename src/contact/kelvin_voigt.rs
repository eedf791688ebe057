//! The compaction contact: Kelvin–Voigt spring and dashpot in parallel, no tension (eq. 3–10).

use super::{ContactLaw, ContactState, LawContext, PairGeometry, SpringDashpot};

/// Kelvin–Voigt compaction law.
///
/// `F = k_n (u − u_0) + c_n u̇` (eq. 3, 4, 7), clamped at zero so the total force is never
/// attractive (eq. 6 as `docs/model.md` reads it): the dashpot cannot pull separating spheres together.
/// `c_n = ζ C_cr`, `C_cr = 2 √(m_i m_j k_n / (m_i + m_j))` (eq. 9, 10) with the scaled masses.
/// `u_0` is the permanent overlap a contact kept from sintering (0 for a fresh contact).
/// A bonded neck (see [`super::sintering`]) stays an elastic bond `F = k_n (u − u_0)` that
/// may carry tension, under either law, damped by the neck's dashpot `c u̇`,
/// `c = ζ_s 2 √(m* k_n)`, when the material sets `neck_damping` ζ_s.
///
/// With the material's `plasticity` p > 0 the spring is Walton & Braun's (1986, eq. 1–2):
/// loading follows `k_n (1 − p) u`, unloading `k_n (u − u_0)` with the permanent overlap
/// `u_0 = p u_max` — written here as `u_0 ← min(max(u_0, p u), u)` at every committed step,
/// which gives both branches with one formula. A contact whose overlap falls below `u_0` carries
/// no force but stays a contact (a green compact keeps its flattened contacts when unloaded),
/// and its permanent overlap follows the overlap down, so a later law starts from zero force.
#[derive(Debug, Clone, Copy)]
pub struct KelvinVoigt {
    /// Contact stiffness k_n, N/m.
    pub stiffness: f64,
    /// Damping ratio ζ.
    pub damping_ratio: f64,
    /// ζ · 2 √k_n, so that c_n = this · √m* (eq. 9, 10), √(N/m).
    damping_per_root_mass: f64,
    /// Walton & Braun's plastic fraction p (0: elastic).
    pub plasticity: f64,
    /// ζ_s · 2 √k_n of a bonded neck's dashpot (`neck_damping`), so that c = this · √m*; 0:
    /// a bond is undamped.
    bond_damping_per_root_mass: f64,
}

impl KelvinVoigt {
    /// Damping coefficient c_n = ζ · 2 √(m* k_n) (eq. 9, 10), kg/s.
    #[inline]
    pub fn damping(&self, reduced_mass: f64) -> f64 {
        self.damping_from_root(reduced_mass.sqrt())
    }
    /// The same from √m*.
    #[inline]
    pub fn damping_from_root(&self, sqrt_reduced_mass: f64) -> f64 {
        self.damping_per_root_mass * sqrt_reduced_mass
    }
    /// The law for stiffness k_n (N/m) and damping ratio ζ.
    pub fn with(stiffness: f64, damping_ratio: f64) -> Self {
        KelvinVoigt {
            stiffness,
            damping_ratio,
            damping_per_root_mass: damping_ratio * 2.0 * stiffness.sqrt(),
            plasticity: 0.0,
            bond_damping_per_root_mass: 0.0,
        }
    }
}

impl ContactLaw for KelvinVoigt {
    const NAME: &'static str = "kelvin_voigt";
    const BRANCHLESS: bool = true;
    // the force reads the permanent overlap and the bond, which only sintering creates; the
    // committed overlap and contact flag are for a law that follows
    const HISTORY: bool = false;

    fn new(ctx: &LawContext) -> Self {
        let m = ctx.material;
        KelvinVoigt {
            plasticity: m.plasticity,
            bond_damping_per_root_mass: m.neck_damping * 2.0 * m.contact_stiffness.sqrt(),
            ..KelvinVoigt::with(m.contact_stiffness, m.damping_ratio)
        }
    }

    fn spring_dashpot(&self) -> Option<SpringDashpot> {
        // the vector kernel commits no permanent overlap and takes bonds undamped
        if self.plasticity > 0.0 || self.bond_damping_per_root_mass > 0.0 {
            return None;
        }
        Some(SpringDashpot {
            stiffness: self.stiffness,
            damping_per_root_mass: self.damping_per_root_mass,
        })
    }

    #[inline]
    fn normal_force<const COMMIT: bool>(&self, g: &PairGeometry, s: &mut ContactState) -> f64 {
        if self.plasticity > 0.0 && !s.bonded {
            // Walton & Braun: the permanent overlap follows the largest overlap
            // (never beyond the overlap itself: a contact unloaded past its permanent overlap
            // carries no force, and keeps only what it has, so that a law that follows — the
            // sintering law's Maxwell spring — starts from that zero force, not from tension)
            let permanent = s
                .rest_overlap
                .max(self.plasticity * g.overlap)
                .min(g.overlap.max(0.0));
            let elastic = self.stiffness * (g.overlap - permanent);
            if COMMIT {
                s.prev_overlap = g.overlap;
                s.touching = true;
                s.rest_overlap = permanent;
            }
            return (elastic + self.damping_from_root(g.sqrt_reduced_mass) * g.approach_rate)
                .max(0.0);
        }
        let elastic = self.stiffness * (g.overlap - s.rest_overlap);
        if COMMIT {
            s.prev_overlap = g.overlap;
            s.touching = true;
        }
        if s.bonded {
            return elastic
                + self.bond_damping_per_root_mass * g.sqrt_reduced_mass * g.approach_rate;
        }
        (elastic + self.damping_from_root(g.sqrt_reduced_mass) * g.approach_rate).max(0.0)
    }
}
