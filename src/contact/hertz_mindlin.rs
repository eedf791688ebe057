//! The Hertz–Mindlin contact: Hertz's normal force, Mindlin's tangential stiffness and the
//! dashpots of Tsuji, Tanaka & Ishida (1992), no tension.

use super::friction::TangentialSpring;
use super::{ContactLaw, ContactState, LawContext, PairGeometry};

/// Hertz–Mindlin law (`contact: "hertz_mindlin"`), with the material's `youngs_modulus` E and
/// `poisson_ratio` ν for both spheres:
///
/// * effective moduli `E* = E / (2 (1 − ν²))`, `G* = G / (2 (2 − ν))`, `G = E / (2 (1 + ν))`
///   (Johnson 1985, eq. 4.22 for two equal materials; Mindlin & Deresiewicz 1953);
/// * normal force `F_n = 4/3 E* √R* δ^{3/2}` on the elastic overlap `δ = u − u_0` (Hertz 1882;
///   Johnson 1985, eq. 4.23), its tangent stiffness `S_n = 2 E* √(R* δ)`;
/// * tangential stiffness `S_t = 8 G* √(R* δ)` (Mindlin 1949, the no-slip limit), the spring
///   of [`super::friction::Friction::sliding`];
/// * dashpots `c_n = 2 √(5/6) ζ √(S_n m*)` and `c_t = 2 √(5/6) ζ √(S_t m*)` (Tsuji et al.
///   1992, eq. 13, with the material's `damping_ratio` ζ in the place of
///   `−ln e / √(ln² e + π²)`, as LIGGGHTS's `hertz` model writes it);
/// * the total normal force is clamped at zero (no tension, as the compaction law). A bonded
///   neck left by sintering keeps the linear elastic bond `k_n (u − u_0)` of the compaction
///   law, which may carry tension.
///
/// The automatic time step reads the linear `contact_stiffness`; with this law give it the
/// Hertz stiffness at the largest overlap expected, or a fixed step.
#[derive(Debug, Clone, Copy)]
pub struct HertzMindlin {
    /// E*, Pa.
    pub effective_modulus: f64,
    /// G*, Pa.
    pub effective_shear_modulus: f64,
    /// ζ.
    pub damping_ratio: f64,
    /// k_n of the elastic bond of a sintered neck, N/m.
    pub bond_stiffness: f64,
}

/// 2 √(5/6), the dashpot factor of Tsuji et al. (1992).
const TSUJI: f64 = 1.825_741_858_350_553_8;

impl HertzMindlin {
    /// The law for Young's modulus `e` (Pa), Poisson's ratio `nu`, damping ratio `zeta`, and
    /// the bond stiffness of sintered necks.
    pub fn with(e: f64, nu: f64, zeta: f64, bond_stiffness: f64) -> Self {
        let g = e / (2.0 * (1.0 + nu));
        HertzMindlin {
            effective_modulus: e / (2.0 * (1.0 - nu * nu)),
            effective_shear_modulus: g / (2.0 * (2.0 - nu)),
            damping_ratio: zeta,
            bond_stiffness,
        }
    }

    /// Contact radius √(R* δ) of an elastic overlap δ (m), m.
    #[inline]
    fn contact_radius(g: &PairGeometry, s: &ContactState) -> f64 {
        (g.r_star * (g.overlap - s.rest_overlap).max(0.0)).sqrt()
    }
}

impl ContactLaw for HertzMindlin {
    const NAME: &'static str = "hertz_mindlin";
    // as the compaction law: the force reads only the permanent overlap and bond of sintering
    const HISTORY: bool = false;

    fn new(ctx: &LawContext) -> Self {
        let m = ctx.material;
        // the pipeline check refuses a run with this law and without the two moduli
        HertzMindlin::with(
            m.youngs_modulus.unwrap_or(0.0),
            m.poisson_ratio.unwrap_or(0.0),
            m.damping_ratio,
            m.contact_stiffness,
        )
    }

    #[inline]
    fn normal_force<const COMMIT: bool>(&self, g: &PairGeometry, s: &mut ContactState) -> f64 {
        if COMMIT {
            s.prev_overlap = g.overlap;
            s.touching = true;
        }
        if s.bonded {
            return self.bond_stiffness * (g.overlap - s.rest_overlap);
        }
        let a = Self::contact_radius(g, s);
        let delta = (g.overlap - s.rest_overlap).max(0.0);
        let stiffness = 2.0 * self.effective_modulus * a;
        let elastic = 2.0 / 3.0 * stiffness * delta;
        let damping = TSUJI * self.damping_ratio * stiffness.sqrt() * g.sqrt_reduced_mass;
        (elastic + damping * g.approach_rate).max(0.0)
    }

    #[inline]
    fn tangential_spring(&self, g: &PairGeometry, s: &ContactState) -> Option<TangentialSpring> {
        let a = Self::contact_radius(g, s);
        let stiffness = 8.0 * self.effective_shear_modulus * a;
        Some(TangentialSpring {
            stiffness,
            damping: TSUJI * self.damping_ratio * stiffness.sqrt() * g.sqrt_reduced_mass,
        })
    }
}
