//! The sintering contact: driving force in parallel with a Maxwell element (eq. 11–18).

use super::friction::{ContactKinematics, Friction, TangentialForce};
use super::{ContactForce, ContactLaw, ContactState, LawContext, PairGeometry};
use crate::config::Material;
use crate::math::Vec3;

/// Boltzmann constant k, J/K (eq. 18).
pub const BOLTZMANN: f64 = 1.380_649e-23;

/// Viscoelastic sintering law of Nosewicz et al. (2013).
///
/// * Maxwell element: spring `k_n` in series with dashpot `η`; the spring force
///   `F_e = k_n (u − u_v)` obeys `u̇ = Ḟ_e / k_n + F_e / η` (eq. 11–15), `u_v` being the
///   viscous overlap (stored as `rest_overlap`). Over a step with constant approach rate
///   `u̇ = Δu/Δt` it is integrated exactly:
///   `F_e(t+Δt) = F_e(t) e^{−Δt/τ} + η u̇ (1 − e^{−Δt/τ})`, `τ = η / k_n`, stable for any `η`.
/// * Driving force `F_sint = π γ_s [4 r (1 − cos Ψ/2) + a sin Ψ/2]` (eq. 16) with `r = 2 R*`,
///   pulling the spheres together: the total normal force is `F_e − F_sint`.
/// * Viscosity `η = π a⁴ / (8 D_b)` (eq. 17), `D_b = D_g δ_g Ω / (k T)` (eq. 18).
/// * Neck radius from the overlap, `a² = 4 R* u`, floored at `a_min = min_neck_radius · R*`.
///   When it reaches `a_eq = r_min sin(Ψ/2)` the neck has its equilibrium shape: driving force
///   and flow stop and the contact becomes an elastic bond `F = k_n (u − u_0)` with `u_0`
///   chosen so the force is continuous at that instant; a bond may carry tension.
/// * A contact that separates (`u ≤ 0`) loses its neck.
/// * With the material's `neck_damping` ζ_s > 0 a dashpot `c = ζ_s · 2 √(m* k_n)` acts on the
///   spring's rate alone, `F_d = c (u̇ − u̇_v) = c Ḟ_e / k_n`, taken over the step as
///   `c (F_e(t+Δt) − F_e(t)) / (k_n Δt)`: it damps the neck's elastic ringing (a neck is an
///   undamped spring where the Maxwell time η/k_n exceeds the contact's period, as it does
///   just above the onset) and leaves steady creep (`Ḟ_e = 0`) alone. This is the damping of
///   the Kratos implementation of this law by Nosewicz and Celigueta (`c (v_rel − v_sint)`);
///   the paper's law has none (ζ_s = 0). A bonded neck is damped on its whole rate, `c u̇`.
///
/// In a step with tangential forces ([`ContactLaw::contact_force`]) a neck resists sliding
/// as a tangential Maxwell element: the tangential spring `k_t` in series with the neck's
/// sliding viscosity `η_T = η_t π a² R² / (8 D_b)`, `R = 2R*` (Bouvard & McMeeking 1996,
/// eq. 27, the form Martin et al. 2006, eq. 6, and Henrich et al. 2007 use in DEM, with their
/// dimensionless multiplier η_t: `neck_viscosity`), integrated exactly over the step as the
/// normal Maxwell element is: `F_t ← F_t e^{−Δt/τ_t} − η_T v_t (1 − e^{−Δt/τ_t})`,
/// `τ_t = η_T / k_t`. Coulomb friction does not act on a neck (it is a grain boundary, not a
/// sliding contact). A bonded neck carries the elastic tangential force of the spring alone,
/// `F_t ← F_t − k_t v_t Δt`. The normal-direction form is the paper's: we take the same
/// grain-boundary diffusion for the shear as Bouvard & McMeeking derive, so that one material
/// parameter (D_b) sets both, and η_t lets a user weaken it as Martin et al. do to match
/// rearrangement.
#[derive(Debug, Clone, Copy)]
pub struct Sintering {
    /// k_n, N/m.
    pub stiffness: f64,
    /// π γ_s, N/m.
    pub(crate) pi_gamma: f64,
    /// sin(Ψ/2).
    pub(crate) sin_half: f64,
    /// 1 − cos(Ψ/2).
    pub(crate) one_minus_cos_half: f64,
    /// π / (8 D_b), s/m⁴·N (so that η = a⁴ · this).
    pub(crate) eta_per_a4: f64,
    /// a_min / R*.
    pub(crate) min_neck_fraction: f64,
    /// 2 E* of a Hertzian Maxwell spring (`hertzian_sintering`), Pa; 0 for the constant `k_n`.
    pub(crate) hertz_modulus: f64,
    /// ζ_s · 2 of the neck's dashpot (`neck_damping`), so that c = this · √(m* k); 0: undamped.
    pub(crate) damping: f64,
}

/// Effective grain-boundary diffusion coefficient D_b = D_g δ_g Ω / (k T) (eq. 18), m⁵/(J s).
pub fn effective_diffusion(material: &Material, temperature: f64) -> f64 {
    material.boundary_diffusion.at(temperature) * material.atomic_volume / (BOLTZMANN * temperature)
}

impl Sintering {
    /// The Maxwell spring's stiffness at this contact: `k_n`, or with `hertzian_sintering` the
    /// Hertz tangent stiffness `2 E* √(R* u)` of the contact (as the Kratos implementation of
    /// this law takes it), its radius floored at a_min (N/m).
    #[inline]
    pub fn spring_stiffness(&self, g: &PairGeometry) -> f64 {
        if self.hertz_modulus == 0.0 {
            return self.stiffness;
        }
        let a = (g.r_star * g.overlap.max(0.0))
            .sqrt()
            .max(self.min_neck_fraction * g.r_star);
        self.hertz_modulus * a
    }

    /// Equilibrium neck radius a_eq = r_min sin(Ψ/2), m.
    #[inline]
    pub fn equilibrium_neck(&self, r_min: f64) -> f64 {
        r_min * self.sin_half
    }
    /// Neck radius for overlap `u` (m): √(4 R* u), floored at a_min and capped at a_eq.
    #[inline]
    pub fn neck_radius(&self, overlap: f64, r_star: f64, r_min: f64) -> f64 {
        (4.0 * r_star * overlap.max(0.0))
            .sqrt()
            .max(self.min_neck_fraction * r_star)
            .min(self.equilibrium_neck(r_min))
    }
    /// Sintering driving force F_sint (eq. 16) with r = 2R*, N.
    #[inline]
    pub fn driving_force(&self, neck: f64, r_star: f64) -> f64 {
        self.pi_gamma * (4.0 * 2.0 * r_star * self.one_minus_cos_half + neck * self.sin_half)
    }
    /// Viscosity η = π a⁴ / (8 D_b) (eq. 17), N s/m; infinite when there is no diffusion.
    #[inline]
    pub fn viscosity(&self, neck: f64) -> f64 {
        let a2 = neck * neck;
        a2 * a2 * self.eta_per_a4
    }
}

impl ContactLaw for Sintering {
    const NAME: &'static str = "sintering";

    #[inline]
    fn contact_force<const COMMIT: bool>(
        &self,
        g: &PairGeometry,
        k: &ContactKinematics,
        friction: &Friction,
        s: &mut ContactState,
        spring: &mut Vec3,
    ) -> ContactForce {
        let bonded = s.bonded;
        let neck = self.neck_radius(g.overlap, g.r_star, g.r_min);
        let normal = self.normal_force::<COMMIT>(g, s);
        let kt = friction.stiffness_ratio * self.spring_stiffness(g);
        let before = -Friction::turned(*spring, k.normal) * kt;
        let elastic = || before - k.slip * (kt * g.dt);
        let force = if bonded {
            elastic()
        } else {
            let r = 2.0 * g.r_star;
            let eta = friction.neck_viscosity * neck * neck * r * r * self.eta_per_a4;
            if eta.is_infinite() {
                elastic()
            } else if eta > 0.0 && g.dt > 0.0 {
                let em1 = crate::math::expm1(-g.dt * kt / eta);
                before * (1.0 + em1) + k.slip * (eta * em1)
            } else {
                Vec3::zeros()
            }
        };
        if COMMIT {
            *spring = if kt > 0.0 { -force / kt } else { Vec3::zeros() };
        }
        ContactForce {
            normal,
            tangential: TangentialForce {
                force,
                rolling_torque: friction.rolling_torque(normal, g.r_star, k, g.dt),
            },
        }
    }

    fn sintering(&self) -> Option<Sintering> {
        // the vector kernel takes a constant, undamped spring
        (self.hertz_modulus == 0.0 && self.damping == 0.0).then_some(*self)
    }

    fn new(ctx: &LawContext) -> Self {
        let m = ctx.material;
        let half = (m.dihedral_angle / 2.0).to_radians();
        let db = effective_diffusion(m, ctx.temperature);
        Sintering {
            stiffness: m.contact_stiffness,
            pi_gamma: std::f64::consts::PI * m.surface_energy,
            sin_half: half.sin(),
            one_minus_cos_half: 1.0 - half.cos(),
            eta_per_a4: if db > 0.0 {
                std::f64::consts::PI / (8.0 * db)
            } else {
                f64::INFINITY
            },
            min_neck_fraction: m.min_neck_radius,
            hertz_modulus: match (m.hertzian_sintering, m.youngs_modulus, m.poisson_ratio) {
                (true, Some(e), Some(nu)) => 2.0 * e / (2.0 * (1.0 - nu * nu)),
                _ => 0.0,
            },
            damping: 2.0 * m.neck_damping,
        }
    }

    #[inline]
    fn normal_force<const COMMIT: bool>(&self, g: &PairGeometry, s: &mut ContactState) -> f64 {
        let k = self.spring_stiffness(g);
        // the neck's dashpot, c = ζ_s 2 √(m* k) (0 without `neck_damping`, and then no root)
        let c = if self.damping > 0.0 {
            self.damping * g.sqrt_reduced_mass * k.sqrt()
        } else {
            0.0
        };
        if s.bonded {
            if COMMIT {
                s.prev_overlap = g.overlap;
            }
            return k * (g.overlap - s.rest_overlap) + c * g.approach_rate;
        }
        // a contact new in this step starts as a neck of its current overlap
        let prev = if s.touching {
            s.prev_overlap
        } else {
            g.overlap
        };
        let neck = self.neck_radius(g.overlap, g.r_star, g.r_min);
        let eta = self.viscosity(neck);
        let spring_before = k * (prev - s.rest_overlap);
        let du = g.overlap - prev;
        let spring = if g.dt > 0.0 && eta.is_finite() {
            // exact Maxwell update for a constant approach rate over the step (eq. 15)
            let x = g.dt * k / eta;
            // one transcendental a contact: e^{−x} − 1 (exact for small x), and e^{−x} from
            // it to within an ulp of 1; the project's own, which the vector kernel repeats
            let em1 = crate::math::expm1(-x);
            let decay = 1.0 + em1;
            spring_before * decay + eta * (du / g.dt) * (-em1)
        } else {
            spring_before + k * du
        };
        let total = spring - self.driving_force(neck, g.r_star);
        let damped = if c > 0.0 && g.dt > 0.0 {
            total + c * (spring - spring_before) / (k * g.dt)
        } else {
            total
        };
        if COMMIT {
            s.rest_overlap = g.overlap - spring / k;
            s.prev_overlap = g.overlap;
            s.touching = true;
            if neck >= self.equilibrium_neck(g.r_min) {
                // equilibrium shape reached: elastic bond, force continuous
                s.bonded = true;
                s.rest_overlap = g.overlap - total / k;
            }
        }
        damped
    }
}
