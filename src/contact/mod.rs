//! Contact laws: the normal force between two particles (and a particle and a wall).
//!
//! A contact law is one file implementing [`ContactLaw`] and one line in `contact_laws!`
//! below, which registers it under the name pipelines use (`contact: "kelvin_voigt"`).
//! The force loop is generic over the law, so there is no dynamic dispatch per contact.
//! Three optional items make a law faster without changing its results: `BRANCHLESS` (cheap
//! arithmetic: evaluated on every candidate pair and kept by a mask), `spring_dashpot` (a
//! law of that form is evaluated four contacts at a time by the AVX2 kernel,
//! `forces/avx2.rs`) and `sintering` (the sintering law, four contacts at a time in
//! `forces/avx2.rs` too); the test `vector_and_scalar_pair_loops_agree_bitwise` holds a law
//! to them.
//!
//! | name | file | model |
//! |---|---|---|
//! | `kelvin_voigt` | [`kelvin_voigt`] | compaction: spring + dashpot, no tension (eq. 3–10) |
//! | `sintering` | [`sintering`] | driving force ∥ Maxwell element, neck growth (eq. 11–18) |
//! | `hertz_mindlin` | [`hertz_mindlin`] | Hertz normal force, Mindlin tangential stiffness, Tsuji dashpots |
//!
//! In a step with tangential forces (`friction`, `rolling_friction` or `neck_viscosity` above
//! zero, or particles that expand with the temperature) every law
//! also gives a tangential part through [`ContactLaw::contact_force`]: by default the
//! Cundall–Strack spring of [`friction`] on the law's normal force, with the law's own
//! tangential spring where it has one ([`ContactLaw::tangential_spring`]).
//!
//! Sign conventions: the overlap `u = r_i + r_j − d_ij` is positive when the spheres overlap
//! (the paper's `u_rn` of eq. 5 is `−u`), the approach rate `u̇` is positive when they move
//! together (the paper's `v_rn` of eq. 8 with its sign reversed) and the normal force is
//! positive when it pushes the spheres apart.
//!
//! # Adding a law
//!
//! One file, `src/contact/my_law.rs`, with the law's parameters and its force, its source cited
//! in the doc comment:
//!
//! ```
//! use sinterdem::contact::{ContactLaw, ContactState, LawContext, PairGeometry};
//!
//! /// A linear spring without damping or tension, `f = k_n u` for `u > 0` (Cundall & Strack
//! /// 1979, eq. 1, without its dashpot).
//! #[derive(Debug, Clone, Copy)]
//! pub struct LinearSpring {
//!     stiffness: f64,
//! }
//!
//! impl ContactLaw for LinearSpring {
//!     const NAME: &'static str = "linear_spring";
//!     // it reads no history, and leaves none that a later law reads
//!     const HISTORY: bool = false;
//!     fn new(ctx: &LawContext) -> Self {
//!         LinearSpring { stiffness: ctx.material.contact_stiffness }
//!     }
//!     fn normal_force<const COMMIT: bool>(&self, g: &PairGeometry, s: &mut ContactState) -> f64 {
//!         if COMMIT {
//!             s.prev_overlap = g.overlap;
//!             s.touching = true;
//!         }
//!         self.stiffness * g.overlap.max(0.0)
//!     }
//! }
//! ```
//!
//! and one line in the `contact_laws!` list at the end of this file,
//! `LinearSpring => my_law::LinearSpring,` (with `pub mod my_law;` beside the others). Pipelines
//! then name it (`contact: "linear_spring"`), `LAW_NAMES` lists it in the error for a misspelt
//! name, and the force loop runs it generic over the law: no kernel file changes. The law runs
//! on the scalar path of every kernel; `spring_dashpot` or `sintering` let the vector kernels
//! take it four (eight) contacts at a time when it is one of those forms. The test
//! `a_law_defined_outside_the_kernel_files_runs_in_the_force_loop` (`tests/pair_kernels.rs`)
//! runs this law through the force loop.
//!
//! Switching laws (the temperature crosses `sintering_onset`): every law reads the same
//! [`ContactState`], so a contact keeps its history.
//! * Compaction → sintering: the Kelvin–Voigt spring force `k_n (u − u_0)` becomes the Maxwell
//!   spring's initial force (the dashpot's transient part is dropped) and the driving force
//!   switches on: the total force changes by −F_sint, the physical onset of diffusion.
//! * Sintering → compaction: the viscous overlap accumulated by the Maxwell element becomes the
//!   rest overlap `u_0` of the Kelvin–Voigt spring, so the elastic force is continuous and the
//!   sintered shape is kept; the driving force stops.
//! * A neck that reached its equilibrium size is an elastic bond under either law.
//! * A contact that forms at or above the onset starts as a neck of its current overlap (its
//!   Maxwell spring starts at `k_n u`).

pub mod bonding;
pub mod entities;
pub mod friction;
pub mod hertz_mindlin;
pub mod kelvin_voigt;
pub mod sintering;

use crate::config::Material;
use friction::{ContactKinematics, Friction, TangentialForce, TangentialSpring};

/// History of one contact, shared by all laws so a contact can change law without losing it.
///
/// Every law sets `touching` when it commits a step of a contact, and a contact that comes
/// apart is reset to the default state: `touching` is false only in the default state.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct ContactState {
    /// Overlap at the previous committed step, m (for the Maxwell update).
    pub prev_overlap: f64,
    /// Permanent (viscous) overlap accumulated by sintering, m: the spring of either law acts
    /// on `u − rest_overlap`.
    pub rest_overlap: f64,
    /// The neck reached its equilibrium size and is now an elastic bond (carries tension).
    pub bonded: bool,
    /// The contact existed at the previous committed step.
    pub touching: bool,
}

/// What a law needs to know about one contact in one step.
#[derive(Debug, Clone, Copy)]
pub struct PairGeometry {
    /// Overlap u, m (positive when overlapping).
    pub overlap: f64,
    /// Approach rate u̇, m/s (positive when closing).
    pub approach_rate: f64,
    /// Effective radius R* = r_i r_j / (r_i + r_j), m (for a wall: the particle radius).
    pub r_star: f64,
    /// Smaller radius, m.
    pub r_min: f64,
    /// Square root of the reduced scaled mass √(m_i m_j / (m_i + m_j) × S), √kg (for a wall:
    /// √(m_i S)); the force loop keeps the unscaled root per pair.
    pub sqrt_reduced_mass: f64,
    /// Step over which the history advances, s.
    pub dt: f64,
}

/// Conditions shared by every contact in a step.
#[derive(Debug, Clone, Copy)]
pub struct LawContext<'a> {
    /// The material.
    pub material: &'a Material,
    /// Specimen temperature, K.
    pub temperature: f64,
}

/// A normal contact law.
pub trait ContactLaw: Sync + Send + Sized {
    /// The name pipelines use.
    const NAME: &'static str;
    /// Evaluating the law costs less than a mispredicted branch, and it is plain arithmetic on
    /// any geometry: the force loop then evaluates it for every candidate pair, touching or
    /// not, and keeps the result only for those touching (no data-dependent branch per pair).
    const BRANCHLESS: bool = false;
    /// The law's force depends on what earlier steps committed to the history
    /// (`prev_overlap`, `touching`), or its steps leave a history that changes later forces (a
    /// permanent overlap, a bond). A law without it (the compaction law, which reads only the
    /// permanent overlap and bond that sintering leaves) runs, in a phase after which no step
    /// can use a law with it and in which no contact has a permanent overlap or bond, without
    /// reading or writing the contacts' history (see [`crate::params::StepParams::history`]).
    const HISTORY: bool = true;
    /// The law's parameters for this step.
    fn new(ctx: &LawContext) -> Self;
    /// The law as a [`SpringDashpot`], if it is one: the force loop's vector kernel then
    /// evaluates four contacts at once with exactly the arithmetic of [`Self::normal_force`].
    fn spring_dashpot(&self) -> Option<SpringDashpot> {
        None
    }
    /// The law as the [`sintering::Sintering`] law, if it is that one: the force loop's AVX2
    /// kernel then evaluates four contacts at once with exactly its arithmetic.
    fn sintering(&self) -> Option<sintering::Sintering> {
        None
    }
    /// Normal force (positive = repulsive), N. With `COMMIT` the contact's history advances
    /// over `g.dt`; without it the call only evaluates the force the next step would produce.
    fn normal_force<const COMMIT: bool>(&self, g: &PairGeometry, s: &mut ContactState) -> f64;
    /// The contact's own tangential spring and dashpot (Hertz–Mindlin's, which grow with the
    /// contact), or `None` for the linear one of [`Friction::linear_spring`].
    fn tangential_spring(&self, _g: &PairGeometry, _s: &ContactState) -> Option<TangentialSpring> {
        None
    }
    /// The whole force of a contact in a step with tangential forces: the normal force and the
    /// tangential part (its force on i and the rolling torque on i), `spring` being the
    /// contact's tangential history. By default [`Self::normal_force`] and, on it,
    /// [`Friction::sliding`] (with [`Self::tangential_spring`]) and
    /// [`Friction::rolling_torque`]; a law with another tangential model overrides this.
    #[inline(always)]
    fn contact_force<const COMMIT: bool>(
        &self,
        g: &PairGeometry,
        k: &ContactKinematics,
        friction: &Friction,
        s: &mut ContactState,
        spring: &mut crate::math::Vec3,
    ) -> ContactForce {
        let spring_law = self
            .tangential_spring(g, s)
            .unwrap_or_else(|| friction.linear_spring(g));
        let normal = self.normal_force::<COMMIT>(g, s);
        ContactForce {
            normal,
            tangential: TangentialForce {
                force: friction.sliding::<COMMIT>(spring_law, normal, k, g.dt, spring),
                rolling_torque: friction.rolling_torque(normal, g.r_star, k, g.dt),
            },
        }
    }
}

/// What a law gives for one contact in a step with tangential forces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactForce {
    /// Normal force, N (positive = repulsive).
    pub normal: f64,
    /// The tangential force on i and the rolling torque on i.
    pub tangential: TangentialForce,
}

/// A law whose force is `F = k (u − u₀) + c₀ √m* u̇` clamped at zero, or the elastic part
/// alone for a bonded contact, and whose committed step sets `prev_overlap = u` and `touching`
/// and changes nothing else (the compaction law, eq. 3–10).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringDashpot {
    /// k, N/m.
    pub stiffness: f64,
    /// c₀ = ζ · 2 √k, so that the dashpot is c₀ √m*, √(N/m).
    pub damping_per_root_mass: f64,
}

/// Something to do with whichever law is selected (monomorphised per law).
pub trait LawVisitor {
    /// The result.
    type Output;
    /// Called with the selected law.
    fn visit<L: ContactLaw>(self, law: L) -> Self::Output;
}

macro_rules! contact_laws {
    ($($variant:ident => $ty:ty),* $(,)?) => {
        /// The registered contact laws.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
        pub enum LawChoice { $(#[doc = concat!("`", stringify!($ty), "`")] $variant),* }

        /// Names of the registered laws, as pipelines spell them.
        pub const LAW_NAMES: &[&str] = &[$(<$ty as ContactLaw>::NAME),*];

        impl LawChoice {
            /// The law registered under `name`.
            pub fn from_name(name: &str) -> Option<Self> {
                $(if name == <$ty as ContactLaw>::NAME { return Some(LawChoice::$variant); })*
                None
            }
            /// The law's registered name.
            pub fn name(self) -> &'static str {
                match self { $(LawChoice::$variant => <$ty as ContactLaw>::NAME),* }
            }
            /// The law's [`ContactLaw::HISTORY`].
            pub fn history(self) -> bool {
                match self { $(LawChoice::$variant => <$ty as ContactLaw>::HISTORY),* }
            }
            /// Build the selected law for this step and hand it to `visitor`.
            pub fn visit<V: LawVisitor>(self, ctx: &LawContext, visitor: V) -> V::Output {
                match self { $(LawChoice::$variant => visitor.visit(<$ty>::new(ctx))),* }
            }
            /// Build the selected law for this step as an [`AnyLaw`].
            pub fn build(self, ctx: &LawContext) -> AnyLaw {
                match self { $(LawChoice::$variant => AnyLaw::$variant(<$ty>::new(ctx))),* }
            }
        }

        /// One of the registered laws, chosen per contact: the pairs of a mixed powder, whose
        /// materials (and so laws) differ from pair to pair ([`crate::materials`]). A match per
        /// contact, no dynamic dispatch.
        #[derive(Debug, Clone, Copy)]
        pub enum AnyLaw { $(#[doc = concat!("`", stringify!($ty), "`")] $variant($ty)),* }

        impl ContactLaw for AnyLaw {
            const NAME: &'static str = "any";
            // some pair's law may read or leave a history
            const HISTORY: bool = true;
            fn new(ctx: &LawContext) -> Self {
                LawChoice::for_temperature(ctx.material, ctx.temperature).build(ctx)
            }
            #[inline]
            fn normal_force<const COMMIT: bool>(&self, g: &PairGeometry, s: &mut ContactState) -> f64 {
                match self { $(AnyLaw::$variant(l) => l.normal_force::<COMMIT>(g, s)),* }
            }
            #[inline]
            fn tangential_spring(&self, g: &PairGeometry, s: &ContactState) -> Option<TangentialSpring> {
                match self { $(AnyLaw::$variant(l) => l.tangential_spring(g, s)),* }
            }
            #[inline]
            fn contact_force<const COMMIT: bool>(
                &self,
                g: &PairGeometry,
                k: &ContactKinematics,
                friction: &Friction,
                s: &mut ContactState,
                spring: &mut crate::math::Vec3,
            ) -> ContactForce {
                match self { $(AnyLaw::$variant(l) => l.contact_force::<COMMIT>(g, k, friction, s, spring)),* }
            }
        }
    };
}

contact_laws! {
    KelvinVoigt => kelvin_voigt::KelvinVoigt,
    Sintering => sintering::Sintering,
    HertzMindlin => hertz_mindlin::HertzMindlin,
}

impl LawChoice {
    /// The default rule (`docs/model.md`): sintering at or above the onset temperature, compaction below.
    pub fn for_temperature(material: &Material, temperature: f64) -> Self {
        if temperature >= material.sintering_onset {
            LawChoice::Sintering
        } else {
            LawChoice::KelvinVoigt
        }
    }
}
