//! The tangential part of a contact: a Cundall–Strack spring with history and a dashpot,
//! bounded by Coulomb's limit, and a rolling resistance torque.
//!
//! Conventions (`docs/model.md`, Tangential contact): `n` is the unit normal from i to j
//! (from the particle to the wall for a wall contact), the contact point lies at
//! `a_i = r_i − u/2` from i's centre along `n` (and `a_j = r_j − u/2` from j's along `−n`), and
//! the slip velocity is i's velocity relative to j at that point, projected on the contact plane:
//! `v_c = v_i − v_j + (a_i ω_i + a_j ω_j) × n`, `v_t = v_c − (v_c·n) n`. The tangential force
//! `F_t` is the force on i (j receives `−F_t`); its torques are `a_i n × F_t` on i and
//! `a_j n × F_t` on j.

use crate::math::Vec3;

/// The relative motion at one contact that the tangential part reads.
#[derive(Debug, Clone, Copy)]
pub struct ContactKinematics {
    /// Unit normal from i to j (or to the wall).
    pub normal: Vec3,
    /// Tangential slip velocity `v_t` of i relative to j at the contact point, m/s.
    pub slip: Vec3,
    /// Relative angular velocity `ω_i − ω_j`, rad/s (for a wall: `ω_i`).
    pub relative_spin: Vec3,
    /// Effective moment of inertia of the pair `I_i I_j / (I_i + I_j)` with the scaled masses
    /// (for a wall: `I_i S`), kg m²: bounds the rolling torque so that it cannot reverse the
    /// relative spin within one step (computed only with rolling resistance; 0 without).
    pub reduced_inertia: f64,
}

/// The tangential spring and dashpot of one contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TangentialSpring {
    /// k_t, N/m.
    pub stiffness: f64,
    /// c_t, kg/s.
    pub damping: f64,
}

/// Friction parameters of one class of contacts (particle pairs, or particle–wall).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Friction {
    /// Coulomb coefficient μ.
    pub coefficient: f64,
    /// Rolling resistance coefficient μ_r (the torque is μ_r R* F_n).
    pub rolling: f64,
    /// k_t / k_n of a linear tangential spring.
    pub stiffness_ratio: f64,
    /// k_n of the material, N/m (for the linear spring).
    pub normal_stiffness: f64,
    /// ζ of the material (for the linear spring's dashpot).
    pub damping_ratio: f64,
    /// η_t, the neck's tangential viscosity over Bouvard & McMeeking's coefficient (particle
    /// pairs under the sintering law).
    pub neck_viscosity: f64,
}

/// What the tangential part of a contact gives: its force on i and the rolling torque on i
/// (j receives the opposite of both; the torques of the force itself follow from the lever
/// arms, see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TangentialForce {
    /// `F_t` on i, N.
    pub force: Vec3,
    /// Rolling resistance torque on i, N m.
    pub rolling_torque: Vec3,
}

impl Friction {
    /// The particle–particle friction of `material`.
    pub fn between_particles(material: &crate::config::Material) -> Self {
        Friction {
            coefficient: material.friction,
            rolling: material.rolling_friction,
            stiffness_ratio: material.tangential_stiffness,
            normal_stiffness: material.contact_stiffness,
            damping_ratio: material.damping_ratio,
            neck_viscosity: material.neck_viscosity,
        }
    }

    /// The particle–wall friction of `material` (the rolling resistance is the particles';
    /// walls have no necks).
    pub fn at_walls(material: &crate::config::Material) -> Self {
        Friction {
            coefficient: material.wall_friction,
            neck_viscosity: 0.0,
            ..Self::between_particles(material)
        }
    }

    /// The linear tangential spring of a contact (Cundall & Strack 1979): `k_t = ratio · k_n`
    /// and the normal dashpot's coefficient `c_t = c_n = ζ 2 √(m* k_n)` (eq. 9, 10; LAMMPS's
    /// `x_gamma_t = 1`).
    #[inline]
    pub fn linear_spring(&self, g: &super::PairGeometry) -> TangentialSpring {
        TangentialSpring {
            stiffness: self.stiffness_ratio * self.normal_stiffness,
            damping: self.damping_ratio * 2.0 * self.normal_stiffness.sqrt() * g.sqrt_reduced_mass,
        }
    }

    /// No tangential force of any kind.
    pub fn is_none(&self) -> bool {
        self.coefficient == 0.0 && self.rolling == 0.0 && self.neck_viscosity == 0.0
    }

    /// The spring `ξ` of the last step turned into the contact plane of normal `n` at its
    /// length, `|ξ| (ξ − (ξ·n) n) / |ξ − (ξ·n) n|` (LAMMPS's `linear_history`).
    #[inline(always)]
    pub fn turned(spring: Vec3, n: Vec3) -> Vec3 {
        let turned = spring - n * spring.dot(&n);
        let len2 = turned.norm_squared();
        if len2 > 0.0 {
            turned * (spring.norm_squared() / len2).sqrt()
        } else {
            turned
        }
    }

    /// The tangential force of a contact with normal force `normal` (N, repulsive positive)
    /// and `spring` its tangential history ξ (m), over a step `dt` (s); with `COMMIT` the
    /// history advances.
    ///
    /// Cundall & Strack (1979), eq. 4 and 7 with the slip limit of eq. 10, in the incremental
    /// form of LAMMPS's `tangential linear_history` (Luding 2008, eq. 19–21):
    /// 1. the spring of the last step is turned into the current contact plane at its length,
    ///    `ξ ← |ξ| (ξ − (ξ·n) n) / |ξ − (ξ·n) n|`;
    /// 2. it stretches with the slip, `ξ ← ξ + v_t Δt`;
    /// 3. the trial force is `F_t = −k_t ξ − c_t v_t`;
    /// 4. Coulomb: if `|F_t| > μ F_n` the force is `μ F_n F_t / |F_t|` and the spring is the
    ///    length that gives it, `ξ = −(F_t + c_t v_t) / k_t` (the contact slides).
    ///
    /// A contact in tension or without normal force (`F_n ≤ 0`) carries no friction.
    #[inline(always)]
    pub fn sliding<const COMMIT: bool>(
        &self,
        spring_law: TangentialSpring,
        normal: f64,
        k: &ContactKinematics,
        dt: f64,
        spring: &mut Vec3,
    ) -> Vec3 {
        if self.coefficient == 0.0 {
            return Vec3::zeros();
        }
        let mut xi = Self::turned(*spring, k.normal);
        xi += k.slip * dt;
        let (kt, ct) = (spring_law.stiffness, spring_law.damping);
        let trial = -(xi * kt) - k.slip * ct;
        let limit = self.coefficient * normal.max(0.0);
        let size2 = trial.norm_squared();
        // sliding: the force at the limit, and the spring that gives it (selects, not branches:
        // whether a contact slides changes from step to step)
        let slides = size2 > limit * limit;
        let scale = if slides { limit / size2.sqrt() } else { 1.0 };
        let f = trial * scale;
        if COMMIT {
            let held = if kt > 0.0 {
                -(f + k.slip * ct) / kt
            } else {
                Vec3::zeros()
            };
            *spring = if slides { held } else { xi };
        }
        f
    }

    /// The rolling resistance torque on i of a contact with normal force `normal` (N) and
    /// effective radius `r_star` (m): the constant directional torque of Ai, Chen, Rotter &
    /// Ooi (2011, model A, eq. 11), `M_r = −μ_r R* F_n ω_r / |ω_r|` with `ω_r = ω_i − ω_j`,
    /// bounded by the torque that would stop `ω_r` within the step `dt`, `|ω_r| I* / Δt`
    /// (so it cannot reverse the spin, the model's known chatter at rest).
    #[inline]
    pub fn rolling_torque(&self, normal: f64, r_star: f64, k: &ContactKinematics, dt: f64) -> Vec3 {
        if self.rolling == 0.0 || normal <= 0.0 {
            return Vec3::zeros();
        }
        let w = k.relative_spin;
        let spin = w.norm();
        if spin == 0.0 {
            return Vec3::zeros();
        }
        let mut torque = self.rolling * r_star * normal;
        if dt > 0.0 {
            torque = torque.min(spin * k.reduced_inertia / dt);
        }
        -w * (torque / spin)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kin(slip: Vec3) -> ContactKinematics {
        ContactKinematics {
            normal: Vec3::z(),
            slip,
            relative_spin: Vec3::zeros(),
            reduced_inertia: 1.0,
        }
    }

    const NONE: Friction = Friction {
        coefficient: 0.0,
        rolling: 0.0,
        stiffness_ratio: 1.0,
        normal_stiffness: 1.0,
        damping_ratio: 0.0,
        neck_viscosity: 0.0,
    };

    const SPRING: TangentialSpring = TangentialSpring {
        stiffness: 100.0,
        damping: 0.0,
    };

    #[test]
    fn a_sticking_contact_stretches_its_spring_by_the_slip() {
        let fr = Friction {
            coefficient: 0.5,
            ..NONE
        };
        let mut xi = Vec3::zeros();
        let f = fr.sliding::<true>(SPRING, 10.0, &kin(Vec3::x()), 0.01, &mut xi);
        assert_eq!(xi, Vec3::new(0.01, 0.0, 0.0));
        assert_eq!(f, Vec3::new(-1.0, 0.0, 0.0));
    }

    #[test]
    fn a_sliding_contact_carries_mu_times_the_normal_force() {
        let fr = Friction {
            coefficient: 0.3,
            ..NONE
        };
        let mut xi = Vec3::zeros();
        for _ in 0..100 {
            let f = fr.sliding::<true>(SPRING, 2.0, &kin(Vec3::y()), 0.01, &mut xi);
            assert!(f.norm() <= 0.3 * 2.0 * (1.0 + 1e-15));
        }
        let f = fr.sliding::<true>(SPRING, 2.0, &kin(Vec3::y()), 0.01, &mut xi);
        assert!((f.y + 0.6).abs() < 1e-15 && f.x == 0.0);
        // the spring holds exactly the length of the limit force
        assert!((xi.y * 100.0 - 0.6).abs() < 1e-15);
    }

    #[test]
    fn the_spring_turns_with_the_contact_plane_at_its_length() {
        let fr = Friction {
            coefficient: 10.0,
            ..NONE
        };
        // a spring along x; the normal tilts to (1, 0, 1)/√2
        let mut xi = Vec3::new(1e-3, 0.0, 0.0);
        let mut k = kin(Vec3::zeros());
        k.normal = Vec3::new(1.0, 0.0, 1.0).normalize();
        fr.sliding::<true>(SPRING, 1e3, &k, 0.01, &mut xi);
        assert!(xi.dot(&k.normal).abs() < 1e-18);
        assert!((xi.norm() - 1e-3).abs() < 1e-18);
    }

    #[test]
    fn the_rolling_torque_opposes_the_spin_and_never_reverses_it() {
        let fr = Friction {
            rolling: 0.1,
            ..NONE
        };
        let mut k = kin(Vec3::zeros());
        k.relative_spin = Vec3::new(0.0, 2.0, 0.0);
        let m = fr.rolling_torque(5.0, 1e-3, &k, 1e-9);
        assert_eq!(m, Vec3::new(0.0, -0.1 * 1e-3 * 5.0, 0.0));
        // a spin the full torque would overturn within the step: only what stops it
        k.relative_spin = Vec3::new(0.0, 1e-12, 0.0);
        let m = fr.rolling_torque(5.0, 1e-3, &k, 1.0);
        assert_eq!(m.y, -1e-12);
    }
}
