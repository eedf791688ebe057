//! The pipeline file format (`docs/model.md`, Pipeline files): RON, SI units everywhere.
//!
//! Every struct here is plain `serde` data; every field's doc states its unit and default.
//! [`load_pipeline`] reads a file, applies `--set` overrides and validates the result, turning
//! any problem into an [`InputError`] that names the file, line, column and field.

use crate::error::{InputError, locate_field};
use crate::ron_edit;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The embedded default pipeline (`pipelines/nial_hot_pressing.ron`).
pub const DEFAULT_PIPELINE: &str = include_str!("../pipelines/nial_hot_pressing.ron");
/// The name under which the embedded default is reported in messages.
pub const DEFAULT_PIPELINE_PATH: &str = "pipelines/nial_hot_pressing.ron";

/// A whole process: material, powder, container, integrator, phases and what to record.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pipeline {
    /// Name of the run; the file stem of every output.
    pub name: String,
    /// Free text shown by `sinterdem check`. Default: empty.
    #[serde(default)]
    pub description: String,
    /// Seed of the random generator (powder radii and positions). Default 1.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Specimen temperature before the first phase, K. Default 293.15 K.
    #[serde(default = "default_temperature")]
    pub initial_temperature: f64,
    /// Pressure on the top punch before the first phase, Pa. Default 0.
    #[serde(default)]
    pub initial_pressure: f64,
    /// The powder's material (`material: (...)`), or none when `materials` lists several.
    #[serde(
        default,
        deserialize_with = "present",
        serialize_with = "inner",
        skip_serializing_if = "Option::is_none"
    )]
    pub material: Option<Material>,
    /// The materials of a mixed powder (`materials: [(...), (...)]`), instead of `material`: a
    /// particle's material id is its material's index here. Default: empty.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub materials: Vec<Material>,
    /// The particles: generated or given.
    pub powder: Powder,
    /// What holds the particles.
    pub container: Container,
    /// Time integration shared by all phases (each phase may override it).
    pub integrator: Integrator,
    /// The process, in order.
    pub phases: Vec<Phase>,
    /// What is written, and how often. Default: every 10 s, CSV only.
    #[serde(default)]
    pub record: Record,
}

fn default_seed() -> u64 {
    1
}

/// A field written as its value (`material: (...)`, not `Some(...)`) that may be absent.
fn present<'de, D: serde::Deserializer<'de>, T: Deserialize<'de>>(
    d: D,
) -> Result<Option<T>, D::Error> {
    T::deserialize(d).map(Some)
}

/// The value of a present field (see [`present`]).
fn inner<S: serde::Serializer, T: Serialize>(v: &Option<T>, s: S) -> Result<S::Ok, S::Error> {
    match v {
        Some(v) => v.serialize(s),
        None => s.serialize_none(),
    }
}

impl Pipeline {
    /// The pipeline's materials: its `material`, or its `materials` (a particle's material id
    /// indexes this slice). Validation makes sure there is at least one.
    pub fn materials(&self) -> &[Material] {
        match &self.material {
            Some(m) => std::slice::from_ref(m),
            None => &self.materials,
        }
    }

    /// The materials as people read them: `NAME (k_n = … N/m, ζ = …)`, comma-separated.
    pub fn materials_summary(&self) -> String {
        let one = |m: &Material| {
            format!(
                "{} (k_n = {:.3e} N/m, ζ = {})",
                m.name, m.contact_stiffness, m.damping_ratio
            )
        };
        self.materials()
            .iter()
            .map(one)
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The field path of material `k` in the pipeline file (`material` or `materials.k`).
    pub fn material_field(&self, k: usize) -> String {
        if self.material.is_some() {
            "material".into()
        } else {
            format!("materials.{k}")
        }
    }
}
fn default_temperature() -> f64 {
    293.15
}

/// Material constants (the seed's Table 1 and the contact parameters of eq. 3–18).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Name shown in reports.
    pub name: String,
    /// Density ρ, kg/m³.
    pub density: f64,
    /// Normal contact stiffness k_n (eq. 4, 13), N/m.
    pub contact_stiffness: f64,
    /// Damping ratio ζ of the compaction dashpot (eq. 9), dimensionless, ≥ 0.
    pub damping_ratio: f64,
    /// Surface energy γ_s (eq. 16), J/m². Default 0 (no sintering driving force).
    #[serde(default)]
    pub surface_energy: f64,
    /// Dihedral angle Ψ (eq. 16), degrees, in (0, 180]. Default 180.
    #[serde(default = "default_dihedral")]
    pub dihedral_angle: f64,
    /// Atomic volume Ω (eq. 18), m³. Default 1e-29.
    #[serde(default = "default_atomic_volume")]
    pub atomic_volume: f64,
    /// Grain-boundary diffusion D_g δ_g (eq. 18), m³/s. Default: constant 0 (no flow).
    #[serde(default)]
    pub boundary_diffusion: Diffusion,
    /// Temperature at and above which particle contacts use the sintering law, K. Default 1000 K.
    #[serde(default = "default_onset")]
    pub sintering_onset: f64,
    /// Floor a_min of the neck radius as a fraction of R* (keeps η > 0 at first touch).
    /// Default 0.01.
    #[serde(default = "default_min_neck")]
    pub min_neck_radius: f64,
    /// Plastic fraction p of the compaction law (Walton & Braun 1986): loading follows the
    /// softer `k_n (1 − p)`, unloading the elastic `k_n`, so a contact keeps `p` of its
    /// largest overlap as a permanent one; in [0, 1). Default 0 (elastic, the paper's law).
    #[serde(default)]
    pub plasticity: f64,
    /// Coulomb friction coefficient μ of particle–particle contacts, ≥ 0. Default 0
    /// (frictionless, the paper's model).
    #[serde(default)]
    pub friction: f64,
    /// Coulomb friction coefficient μ_w of particle–wall contacts (die wall, punches, floor),
    /// ≥ 0. Default 0.
    #[serde(default)]
    pub wall_friction: f64,
    /// Rolling resistance coefficient μ_r (a length fraction of R*: the resisting torque is
    /// μ_r R* F_n), ≥ 0. Default 0.
    #[serde(default)]
    pub rolling_friction: f64,
    /// Tangential over normal stiffness k_t / k_n of the tangential spring, > 0. Default 2/7,
    /// at which a linear contact's tangential and normal oscillations of a sphere have the same
    /// period.
    #[serde(default = "default_tangential_stiffness")]
    pub tangential_stiffness: f64,
    /// Linear thermal expansion coefficient α of the particles, 1/K: `r(T) = r₀ [1 + α (T − T₀)]`,
    /// `T₀` the pipeline's `initial_temperature`, masses unchanged. Default 0.
    #[serde(default)]
    pub thermal_expansion: f64,
    /// Tangential viscosity of a sintering neck as a multiple η_t of Bouvard & McMeeking's
    /// coefficient `π a² R² / (8 D_b)` (the neck's resistance to sliding), ≥ 0. Default 0 (a
    /// neck slides freely, the paper's model).
    #[serde(default)]
    pub neck_viscosity: f64,
    /// Damping ratio ζ_s of a sintering neck's Maxwell spring: a dashpot
    /// `c = ζ_s · 2 √(m* k_n)` on the spring's rate alone, `c (u̇ − u̇_v)`, so it damps the
    /// neck's elastic ringing and leaves its creep alone (as the Kratos implementation of the
    /// law by Nosewicz and Celigueta does, with the compaction's ζ), ≥ 0. Default 0 (the
    /// paper's undamped neck).
    #[serde(default)]
    pub neck_damping: f64,
    /// Take the sintering law's Maxwell spring from the Hertz stiffness `2 E* √(R* u)` of each
    /// contact instead of the constant `contact_stiffness` (as the Kratos implementation of the
    /// law does); needs `youngs_modulus` and `poisson_ratio`. Default false.
    #[serde(default)]
    pub hertzian_sintering: bool,
    /// A neck stays a solid bridge when the temperature falls below the onset: every touching
    /// neck becomes an elastic bond at its force, the driving force taken into its rest overlap
    /// (`crate::contact::bonding`). Default false (the paper's model: the driving force stops
    /// and a neck holds no tension).
    #[serde(default)]
    pub bond_on_cooling: bool,
    /// Young's modulus E of the particles, Pa (for `contact: "hertz_mindlin"`).
    #[serde(default)]
    pub youngs_modulus: Option<f64>,
    /// Poisson's ratio ν of the particles, in [0, 0.5) (for `contact: "hertz_mindlin"`).
    #[serde(default)]
    pub poisson_ratio: Option<f64>,
}

impl Material {
    /// Any contact carries tangential forces (μ, μ_w, μ_r or η_t above 0): particles then rotate.
    pub fn has_tangential(&self) -> bool {
        self.friction > 0.0
            || self.wall_friction > 0.0
            || self.rolling_friction > 0.0
            || self.neck_viscosity > 0.0
    }
}

fn default_tangential_stiffness() -> f64 {
    2.0 / 7.0
}

fn default_dihedral() -> f64 {
    180.0
}
fn default_atomic_volume() -> f64 {
    1e-29
}
fn default_onset() -> f64 {
    1000.0
}
fn default_min_neck() -> f64 {
    0.01
}

/// Grain-boundary diffusion `D_g δ_g(T)`, m³/s.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Diffusion {
    /// The same value at every temperature, m³/s.
    Constant(f64),
    /// `value · exp(−Q/R · (1/T − 1/at))`: `value` (m³/s) at the reference temperature `at` (K),
    /// activation energy `activation_energy` Q (J/mol).
    Arrhenius {
        /// D_g δ_g at the reference temperature, m³/s.
        value: f64,
        /// Reference temperature, K.
        at: f64,
        /// Activation energy Q, J/mol.
        activation_energy: f64,
    },
}

impl Default for Diffusion {
    fn default() -> Self {
        Diffusion::Constant(0.0)
    }
}

/// The molar gas constant, J/(mol K).
pub const GAS_CONSTANT: f64 = 8.314_462_618;

impl Diffusion {
    /// `D_g δ_g` at temperature `t` (K), m³/s.
    pub fn at(&self, t: f64) -> f64 {
        match *self {
            Diffusion::Constant(v) => v,
            Diffusion::Arrhenius {
                value,
                at,
                activation_energy,
            } => value * (-activation_energy / GAS_CONSTANT * (1.0 / t - 1.0 / at)).exp(),
        }
    }
}

/// The particles of the run.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Powder {
    /// `count` particles with radii drawn from `radius`, placed as a random loose cloud.
    Powder {
        /// Number of particles, ≥ 1.
        count: usize,
        /// Radius distribution, m.
        radius: RadiusDistribution,
    },
    /// Particles read from a CSV file (`x,y,z,r` and optionally `vx,vy,vz`, SI, header line,
    /// `#` comments); a relative path is relative to the pipeline file.
    File(PathBuf),
    /// Particles given inline: `(x, y, z, r)`, `(x, y, z, r, vx, vy, vz)` or
    /// `(x, y, z, r, vx, vy, vz, wx, wy, wz)`, SI (angular velocity in rad/s); all of the first
    /// material.
    Particles(Vec<ParticleRow>),
    /// A mixed powder: `count` particles of several components, placed as a random loose cloud
    /// like `Powder`.
    Mixture {
        /// Number of particles, ≥ 1.
        count: usize,
        /// The components; their volume fractions are normalised.
        components: Vec<MixtureComponent>,
    },
}

/// One component of a [`Powder::Mixture`].
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MixtureComponent {
    /// The name of its material (one of the pipeline's `materials`).
    pub material: String,
    /// Radius distribution, m.
    pub radius: RadiusDistribution,
    /// Share of the powder's solid volume, > 0.
    pub volume_fraction: f64,
}

/// One explicit particle: position, radius, optional velocity (SI).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ParticleRow {
    /// Position (m) and radius (m), at rest.
    AtRest(f64, f64, f64, f64),
    /// Position (m), radius (m) and velocity (m/s).
    Moving(f64, f64, f64, f64, f64, f64, f64),
    /// Position (m), radius (m), velocity (m/s) and angular velocity (rad/s).
    Spinning(f64, f64, f64, f64, f64, f64, f64, f64, f64, f64),
}

/// Particle radius distributions, all in metres.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum RadiusDistribution {
    /// Every particle has radius `r`.
    Constant(f64),
    /// Uniform between `min` and `max`.
    Uniform { min: f64, max: f64 },
    /// Normal with `mean` and `std_dev`, truncated to [`min`, `max`].
    Normal {
        mean: f64,
        std_dev: f64,
        min: f64,
        max: f64,
    },
    /// Log-normal with `median` and log-space `sigma`, truncated to [`min`, `max`].
    LogNormal {
        median: f64,
        sigma: f64,
        min: f64,
        max: f64,
    },
    /// Sieve classes `(radius, volume_fraction)`; fractions are normalised.
    Sieve(Vec<(f64, f64)>),
}

/// What holds the particles.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Container {
    /// Rigid frictionless cylinder along z through the origin, bottom punch at z = 0,
    /// pressure-controlled top punch. `diameter` in m.
    Die {
        /// Diameter at the initial temperature, m.
        diameter: f64,
        /// Linear thermal expansion coefficient of the die, 1/K (0: a die that keeps its size).
        #[serde(default)]
        thermal_expansion: f64,
    },
    /// Periodic box spanning [0, lx) × [0, ly) × [0, lz), m.
    PeriodicBox { size: (f64, f64, f64) },
    /// No walls (`Open`), or open space above a rigid plate at z = 0 (`Open(floor: true)`)
    /// with the punches' contact law and `wall_friction`.
    Open {
        /// A rigid plate at z = 0. Default false.
        #[serde(default)]
        floor: bool,
    },
}

/// Time integration (central differences with mass scaling).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Integrator {
    /// How the time step is chosen.
    pub time_step: TimeStep,
    /// Mass (density) scaling factor S: inertia m·S, gravity unscaled: a number, or
    /// `Auto(period_fraction: f)` to choose it per phase (see [`MassScaling`]). Default 1.
    #[serde(default = "default_mass_scaling")]
    pub mass_scaling: MassScaling,
}

fn default_mass_scaling() -> MassScaling {
    MassScaling::Fixed(1.0)
}

/// The mass scaling factor S of a phase: given, or chosen from the phase's time scale.
///
/// `Auto(period_fraction: f)` picks, for each phase with a duration D, the largest S at which
/// the specimen's lowest natural period (the axial mode of the die column, or across a periodic
/// box; [`crate::params::axial_period`], ∝ √S) is `f·D`:
/// `S = max(1, (f D / T₁)²)` with `T₁` the period at S = 1. A quasi-static phase needs
/// `f ≪ 1`; inertia errors scale as f². The fill's packing does not depend on S (its time
/// scale follows the contact time, see `phases::filling`), so a `Filling` phase resolves
/// `Auto` to S = 1; a phase of duration 0 uses S = 1 too. In RON: `mass_scaling: 1.0e11` or
/// `mass_scaling: Auto(period_fraction: 0.004)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MassScaling {
    /// This factor (≥ 1).
    Fixed(f64),
    /// The specimen's natural period is `period_fraction` of the phase duration.
    Auto {
        /// f, in (0, 1).
        period_fraction: f64,
    },
}

impl MassScaling {
    /// The factor, for a given value; `None` for `Auto`.
    pub fn fixed(self) -> Option<f64> {
        match self {
            MassScaling::Fixed(s) => Some(s),
            MassScaling::Auto { .. } => None,
        }
    }
    /// The factor for a phase of `duration` whose specimen has period `period_at_one` (s) at
    /// S = 1.
    pub fn resolve(self, duration: f64, period_at_one: f64) -> f64 {
        match self {
            MassScaling::Fixed(s) => s,
            MassScaling::Auto { period_fraction } => {
                if duration > 0.0 && period_at_one > 0.0 {
                    (period_fraction * duration / period_at_one)
                        .powi(2)
                        .max(1.0)
                } else {
                    1.0
                }
            }
        }
    }
}

impl Serialize for MassScaling {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        match self {
            MassScaling::Fixed(v) => s.serialize_f64(*v),
            MassScaling::Auto { period_fraction } => {
                let mut st = s.serialize_struct("Auto", 1)?;
                st.serialize_field("period_fraction", period_fraction)?;
                st.end()
            }
        }
    }
}

impl<'de> Deserialize<'de> for MassScaling {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::{self, MapAccess, Visitor};
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Auto {
            period_fraction: f64,
        }
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = MassScaling;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number ≥ 1 or Auto(period_fraction: …)")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<MassScaling, E> {
                Ok(MassScaling::Fixed(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<MassScaling, E> {
                Ok(MassScaling::Fixed(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<MassScaling, E> {
                Ok(MassScaling::Fixed(v as f64))
            }
            fn visit_map<A: MapAccess<'de>>(self, m: A) -> Result<MassScaling, A::Error> {
                let a = Auto::deserialize(de::value::MapAccessDeserializer::new(m))?;
                Ok(MassScaling::Auto {
                    period_fraction: a.period_fraction,
                })
            }
        }
        d.deserialize_any(V)
    }
}

/// Time-step choice.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum TimeStep {
    /// `safety` × the critical step of the mass-scaled system (0 < safety ≤ 1).
    Auto { safety: f64 },
    /// A fixed step, s; refused when above the critical step.
    Fixed(f64),
}

/// A process phase. `pressure` (Pa) and `temperature` (K) are the values reached linearly at
/// the phase's end, starting from the current values; absent means hold.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Phase {
    /// Fill the container with the powder and let it settle.
    Filling {
        /// `Pour` or `Contract(target_density: …)`.
        method: FillMethod,
        /// Integrator override for this phase.
        #[serde(default)]
        integrator: Option<Integrator>,
        /// Final pressure, Pa (ignored while filling; kept for a uniform format).
        #[serde(default)]
        pressure: Option<f64>,
        /// Final temperature, K.
        #[serde(default)]
        temperature: Option<f64>,
        /// Deposition gravity of a `Pour` (its magnitude is chosen automatically, see
        /// `phases::filling`). `false` is refused for a pour — without gravity the loose cloud
        /// never settles — and changes nothing for `Contract`, which never uses gravity.
        /// Default true.
        #[serde(default = "default_true")]
        gravity: bool,
    },
    /// Cold compaction by the top punch.
    Compaction(PhaseSpec),
    /// Temperature ramp.
    Heating(PhaseSpec),
    /// Hold at temperature: neck growth and densification.
    Sintering(PhaseSpec),
    /// Temperature ramp down.
    Cooling(PhaseSpec),
    /// Pressure release.
    Unloading(PhaseSpec),
    /// Removes the die wall and the top punch: the compact stands on the bottom punch as on a
    /// plate (`Open(floor: true)`) for the phases that follow. Needs a die at zero pressure.
    Ejection(PhaseSpec),
}

/// The common settings of every phase except `Filling`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseSpec {
    /// Process time of the phase, s (0 evaluates and records the state without stepping).
    pub duration: f64,
    /// Applied pressure reached at the phase's end, Pa. Absent: hold.
    #[serde(default)]
    pub pressure: Option<f64>,
    /// Temperature reached at the phase's end, K. Absent: hold.
    #[serde(default)]
    pub temperature: Option<f64>,
    /// Force one contact law (`"kelvin_voigt"` or `"sintering"`) instead of the
    /// temperature rule. Absent: sintering law at or above `sintering_onset`.
    #[serde(default)]
    pub contact: Option<String>,
    /// Integrator override for this phase.
    #[serde(default)]
    pub integrator: Option<Integrator>,
    /// Gravity along −z, m/s² (acting on the unscaled mass). Absent: no gravity.
    #[serde(default)]
    pub gravity: Option<f64>,
}

/// How a `Filling` phase fills the container.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum FillMethod {
    /// Random loose cloud above the die bottom, settled under gravity.
    Pour,
    /// Random loose cloud, walls contracted until the relative density reaches `target_density`.
    Contract { target_density: f64 },
}

/// What is recorded and how often.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Record {
    /// Process-time interval between `/process` samples, s. Default 10 s.
    #[serde(default = "default_every")]
    pub every: f64,
    /// Process-time interval between particle snapshots, s. Default 60 s.
    #[serde(default = "default_particles_every")]
    pub particles_every: f64,
    /// Write `NAME.rrd` (needs the Rerun recorder plugin). Default false.
    #[serde(default)]
    pub rerun: bool,
    /// Write `NAME.mcap` (needs the MCAP recorder plugin). Default false.
    #[serde(default)]
    pub mcap: bool,
    /// Write `NAME.csv`. Default true.
    #[serde(default = "default_true")]
    pub csv: bool,
    /// Write PNG and SVG plots at the end of the run. Default true.
    #[serde(default = "default_true")]
    pub plots: bool,
    /// Write the particles at the end of the run to `NAME_packing.csv` (columns
    /// `x,y,z,r,vx,vy,vz` in m and m/s, numbers that read back to the same bits), readable as
    /// `powder: File(...)`. Default false.
    #[serde(default)]
    pub packing: bool,
    /// With `packing`, also write them at the end of each phase to `NAME_packing_PHASE.csv`
    /// (`NAME_packing_PHASE_2.csv` for a second phase of the same kind, and so on). Default
    /// false.
    #[serde(default)]
    pub packing_phases: bool,
    /// Write a ParaView series of the particle snapshots, `NAME.pvd` with the snapshots in
    /// `NAME_vtk/` (every `particles_every`). Default false.
    #[serde(default)]
    pub vtk: bool,
    /// Number of layers along the die axis for the stress fields. Default 8.
    #[serde(default = "default_layers")]
    pub layers: usize,
    /// Number of rings across the die radius for the stress fields. Default 4.
    #[serde(default = "default_rings")]
    pub rings: usize,
    /// How often the full state is saved to `NAME.checkpoint` for `sinterdem run --resume`:
    /// `Steps(n)` every n steps, `Minutes(m)` every m minutes of wall-clock time, `None` only
    /// on interrupt. A checkpoint is always written when SIGINT or SIGTERM stops a run.
    /// Default `Minutes(10.0)`.
    #[serde(default = "default_checkpoint")]
    pub checkpoint_every: Option<Cadence>,
}

/// How often a checkpoint is written.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Cadence {
    /// Every n steps (counted over all phases, filling included).
    Steps(u64),
    /// Every m minutes of wall-clock time.
    Minutes(f64),
}

fn default_checkpoint() -> Option<Cadence> {
    Some(Cadence::Minutes(10.0))
}

fn default_every() -> f64 {
    10.0
}
fn default_particles_every() -> f64 {
    60.0
}
fn default_true() -> bool {
    true
}
fn default_layers() -> usize {
    8
}
fn default_rings() -> usize {
    4
}

impl Default for Record {
    fn default() -> Self {
        Record {
            every: default_every(),
            particles_every: default_particles_every(),
            rerun: false,
            mcap: false,
            csv: true,
            plots: true,
            packing: false,
            packing_phases: false,
            vtk: false,
            layers: default_layers(),
            rings: default_rings(),
            checkpoint_every: default_checkpoint(),
        }
    }
}

impl Phase {
    /// The phase kind (its lower-case name is the one recordings use).
    pub fn kind(&self) -> crate::phases::ProcessPhase {
        crate::phases::ProcessPhase::of(self)
    }
    /// The phase's common settings (`None` for `Filling`).
    pub fn spec(&self) -> Option<&PhaseSpec> {
        match self {
            Phase::Filling { .. } => None,
            Phase::Compaction(s)
            | Phase::Heating(s)
            | Phase::Sintering(s)
            | Phase::Cooling(s)
            | Phase::Unloading(s)
            | Phase::Ejection(s) => Some(s),
        }
    }
    /// The phase's integrator override, if any.
    pub fn integrator(&self) -> Option<Integrator> {
        match self {
            Phase::Filling { integrator, .. } => *integrator,
            _ => self.spec().and_then(|s| s.integrator),
        }
    }
}

/// A pipeline with where it came from (for resolving relative paths and for messages).
#[derive(Debug, Clone)]
pub struct LoadedPipeline {
    /// The validated pipeline.
    pub pipeline: Pipeline,
    /// The file it was read from (or the embedded default's name).
    pub path: PathBuf,
    /// The source text after `--set` overrides.
    pub source: String,
    /// The `--set` overrides applied, in order (`PATH=VALUE`).
    pub overrides: Vec<String>,
}

/// Read, override and validate a pipeline file.
pub fn load_pipeline(path: &Path, overrides: &[String]) -> Result<LoadedPipeline, InputError> {
    let text = std::fs::read(path).map_err(|e| {
        InputError::new(
            path,
            0,
            0,
            "",
            format!("cannot read the pipeline file: {e}"),
        )
    })?;
    let text = String::from_utf8(text).map_err(|e| {
        let (line, col) = crate::error::line_col(
            &String::from_utf8_lossy(&e.as_bytes()[..e.utf8_error().valid_up_to()]),
            e.utf8_error().valid_up_to(),
        );
        InputError::new(
            path,
            line,
            col,
            "",
            "the file is not valid UTF-8".to_string(),
        )
    })?;
    parse_pipeline(&text, path, overrides)
}

/// The embedded default pipeline with `--set` overrides.
pub fn default_pipeline(overrides: &[String]) -> Result<LoadedPipeline, InputError> {
    parse_pipeline(
        DEFAULT_PIPELINE,
        Path::new(DEFAULT_PIPELINE_PATH),
        overrides,
    )
}

/// Parse pipeline text (from `path`, used in messages and to resolve relative files).
pub fn parse_pipeline(
    text: &str,
    path: &Path,
    overrides: &[String],
) -> Result<LoadedPipeline, InputError> {
    let mut source = text.to_string();
    for o in overrides {
        source = ron_edit::apply_override(&source, o).map_err(|m| {
            InputError::new(
                path,
                0,
                0,
                o.split('=').next().unwrap_or(""),
                format!("--set {o}: {m}"),
            )
        })?;
    }
    let options = ron::Options::default()
        .with_default_extension(ron::extensions::Extensions::UNWRAP_VARIANT_NEWTYPES)
        .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
    let (parsed, inserted) = open_with_parentheses(&source);
    let pipeline: Pipeline = options.from_str(&parsed).map_err(|e| {
        let mut field = crate::error::field_from_ron_message(&e.code.to_string());
        let (line, mut col) = (e.span.start.line, e.span.start.col);
        if inserted.is_some_and(|(l, c)| l == line && col > c) {
            // a column of the text as written
            col -= 2;
        }
        if field.is_empty() {
            field = crate::error::field_before(&source, line, col);
        }
        InputError::new(path, line, col, &field, e.code.to_string())
    })?;
    let loaded = LoadedPipeline {
        pipeline,
        path: path.to_path_buf(),
        source,
        overrides: overrides.to_vec(),
    };
    validate(&loaded)?;
    Ok(loaded)
}

/// `container: Open` written as `container: Open()`, so that the container's struct variant
/// `Open(floor: ...)` also reads the bare name; and where `()` was inserted (line and column,
/// 1-based, of the character after `Open`), for the columns of error messages.
fn open_with_parentheses(source: &str) -> (std::borrow::Cow<'_, str>, Option<(usize, usize)>) {
    let bytes = source.as_bytes();
    let mut from = 0;
    while let Some(k) = source[from..].find("container") {
        let start = from + k;
        from = start + "container".len();
        let before_ok =
            start == 0 || !(bytes[start - 1].is_ascii_alphanumeric() || bytes[start - 1] == b'_');
        let mut at = from;
        let skip = |mut at: usize| {
            while at < bytes.len() && bytes[at].is_ascii_whitespace() {
                at += 1;
            }
            at
        };
        at = skip(at);
        if !before_ok || at >= bytes.len() || bytes[at] != b':' {
            continue;
        }
        at = skip(at + 1);
        if !source[at..].starts_with("Open") {
            continue;
        }
        let end = at + "Open".len();
        if end < bytes.len() && (bytes[end].is_ascii_alphanumeric() || bytes[end] == b'_') {
            continue;
        }
        if skip(end) < bytes.len() && bytes[skip(end)] == b'(' {
            return (source.into(), None);
        }
        let line = source[..end].matches('\n').count() + 1;
        let col = end - source[..end].rfind('\n').map_or(0, |p| p + 1) + 1;
        let mut out = String::with_capacity(source.len() + 2);
        out.push_str(&source[..end]);
        out.push_str("()");
        out.push_str(&source[end..]);
        return (out.into(), Some((line, col)));
    }
    (source.into(), None)
}

/// Semantic checks (`docs/model.md`, Pipeline files): sizes and durations positive, temperatures above 0 K, ...
fn validate(l: &LoadedPipeline) -> Result<(), InputError> {
    let p = &l.pipeline;
    let err = |field: &str, msg: String| -> InputError {
        let (line, col) = locate_field(&l.source, field);
        InputError::new(&l.path, line, col, field, msg)
    };
    let positive = |field: &str, v: f64| -> Result<(), InputError> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(err(
                field,
                format!("must be a positive finite number, got {v}"),
            ))
        }
    };
    let non_negative = |field: &str, v: f64| -> Result<(), InputError> {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(err(field, format!("must be a finite number ≥ 0, got {v}")))
        }
    };
    if p.name.trim().is_empty() || p.name.contains(['/', '\\']) || p.name.starts_with('.') {
        return Err(err(
            "name",
            format!("must be a plain file stem, got {:?}", p.name),
        ));
    }
    positive("initial_temperature", p.initial_temperature)?;
    non_negative("initial_pressure", p.initial_pressure)?;
    if p.material.is_some() != p.materials.is_empty() {
        return Err(err(
            if p.material.is_some() {
                "materials"
            } else {
                "material"
            },
            "give either `material: (...)` or `materials: [(...), ...]`, one of the two".into(),
        ));
    }
    if p.materials().len() > usize::from(u16::MAX) {
        return Err(err("materials", format!("at most {} materials", u16::MAX)));
    }
    for (k, m) in p.materials().iter().enumerate() {
        let pre = p.material_field(k);
        if p.materials()[..k].iter().any(|o| o.name == m.name) {
            return Err(err(
                &format!("{pre}.name"),
                format!("two materials are named {:?}", m.name),
            ));
        }
        positive(&format!("{pre}.density"), m.density)?;
        positive(&format!("{pre}.contact_stiffness"), m.contact_stiffness)?;
        non_negative(&format!("{pre}.damping_ratio"), m.damping_ratio)?;
        if m.damping_ratio >= 1.0 {
            return Err(err(
                &format!("{pre}.damping_ratio"),
                format!(
                    "must be below 1 (critical damping), got {}",
                    m.damping_ratio
                ),
            ));
        }
        non_negative(&format!("{pre}.surface_energy"), m.surface_energy)?;
        positive(&format!("{pre}.dihedral_angle"), m.dihedral_angle)?;
        if m.dihedral_angle > 180.0 {
            return Err(err(
                &format!("{pre}.dihedral_angle"),
                format!("must be in (0, 180] degrees, got {}", m.dihedral_angle),
            ));
        }
        positive(&format!("{pre}.atomic_volume"), m.atomic_volume)?;
        match m.boundary_diffusion {
            Diffusion::Constant(v) => non_negative(&format!("{pre}.boundary_diffusion"), v)?,
            Diffusion::Arrhenius {
                value,
                at,
                activation_energy,
            } => {
                non_negative(&format!("{pre}.boundary_diffusion.value"), value)?;
                positive(&format!("{pre}.boundary_diffusion.at"), at)?;
                non_negative(
                    &format!("{pre}.boundary_diffusion.activation_energy"),
                    activation_energy,
                )?;
            }
        }
        positive(&format!("{pre}.sintering_onset"), m.sintering_onset)?;
        positive(&format!("{pre}.min_neck_radius"), m.min_neck_radius)?;
        if m.min_neck_radius >= 1.0 {
            return Err(err(
                &format!("{pre}.min_neck_radius"),
                format!(
                    "is a fraction of R* and must be below 1, got {}",
                    m.min_neck_radius
                ),
            ));
        }
        non_negative(&format!("{pre}.friction"), m.friction)?;
        non_negative(&format!("{pre}.wall_friction"), m.wall_friction)?;
        non_negative(&format!("{pre}.rolling_friction"), m.rolling_friction)?;
        non_negative(&format!("{pre}.neck_viscosity"), m.neck_viscosity)?;
        non_negative(&format!("{pre}.neck_damping"), m.neck_damping)?;
        if !(m.plasticity.is_finite() && (0.0..1.0).contains(&m.plasticity)) {
            return Err(err(
                &format!("{pre}.plasticity"),
                format!("must be in [0, 1), got {}", m.plasticity),
            ));
        }
        if !m.thermal_expansion.is_finite() || m.thermal_expansion.abs() >= 1e-3 {
            return Err(err(
                &format!("{pre}.thermal_expansion"),
                format!(
                    "must be a finite coefficient below 1e-3 1/K in size, got {}",
                    m.thermal_expansion
                ),
            ));
        }
        positive(
            &format!("{pre}.tangential_stiffness"),
            m.tangential_stiffness,
        )?;
        if let Some(e) = m.youngs_modulus {
            positive(&format!("{pre}.youngs_modulus"), e)?;
        }
        if m.hertzian_sintering && (m.youngs_modulus.is_none() || m.poisson_ratio.is_none()) {
            return Err(err(
                &format!("{pre}.hertzian_sintering"),
                format!(
                    "a Hertzian Maxwell spring needs {pre}.youngs_modulus and {pre}.poisson_ratio"
                ),
            ));
        }
        if let Some(nu) = m.poisson_ratio
            && !(nu.is_finite() && (0.0..0.5).contains(&nu))
        {
            return Err(err(
                &format!("{pre}.poisson_ratio"),
                format!("must be in [0, 0.5), got {nu}"),
            ));
        }
    }
    match &p.powder {
        Powder::Powder { count, radius } => {
            if *count == 0 {
                return Err(err("powder.count", "must be at least 1".into()));
            }
            if *count > crate::powder::MAX_PARTICLES {
                return Err(err(
                    "powder.count",
                    format!(
                        "{count} particles exceed this build's limit of {}",
                        crate::powder::MAX_PARTICLES
                    ),
                ));
            }
            validate_radius(radius, &err)?;
            if let Some(available) = crate::powder::available_memory() {
                let need = *count as f64 * crate::powder::BYTES_PER_PARTICLE;
                if need > available as f64 {
                    return Err(err(
                        "powder.count",
                        format!(
                            "{count} particles need about {:.1} GiB, more than the {:.1} GiB this machine has available",
                            need / 1073741824.0,
                            available as f64 / 1073741824.0
                        ),
                    ));
                }
            }
        }
        Powder::Particles(rows) => {
            let v = crate::powder::from_rows(rows);
            if v.is_empty() {
                return Err(err("powder", "Particles([...]) holds no particle".into()));
            }
            if let Some(k) = v
                .iter()
                .position(|q| !(q.radius > 0.0 && q.radius.is_finite()))
            {
                return Err(err(
                    "powder",
                    format!("particle {k} needs a positive radius"),
                ));
            }
        }
        Powder::File(_) => {}
        Powder::Mixture { count, components } => {
            if *count == 0 {
                return Err(err("powder.count", "must be at least 1".into()));
            }
            if *count > crate::powder::MAX_PARTICLES {
                return Err(err(
                    "powder.count",
                    format!(
                        "{count} particles exceed this build's limit of {}",
                        crate::powder::MAX_PARTICLES
                    ),
                ));
            }
            if components.is_empty() {
                return Err(err("powder.components", "lists no component".into()));
            }
            for (k, c) in components.iter().enumerate() {
                if !p.materials().iter().any(|m| m.name == c.material) {
                    let names: Vec<&str> = p.materials().iter().map(|m| m.name.as_str()).collect();
                    return Err(err(
                        &format!("powder.components.{k}.material"),
                        format!(
                            "no material is named {:?} (the pipeline has {names:?})",
                            c.material
                        ),
                    ));
                }
                positive(
                    &format!("powder.components.{k}.volume_fraction"),
                    c.volume_fraction,
                )?;
                validate_radius(&c.radius, &|f: &str, m: String| {
                    err(
                        &format!(
                            "powder.components.{k}.{}",
                            f.trim_start_matches("powder.radius.")
                                .trim_start_matches("powder.")
                        ),
                        m,
                    )
                })?;
            }
        }
    }
    match &p.container {
        Container::Die {
            diameter,
            thermal_expansion,
        } => {
            positive("container.diameter", *diameter)?;
            if !thermal_expansion.is_finite() || thermal_expansion.abs() >= 1e-3 {
                return Err(err(
                    "container.thermal_expansion",
                    format!(
                        "must be a finite coefficient below 1e-3 1/K in size, got {thermal_expansion}"
                    ),
                ));
            }
        }
        Container::PeriodicBox { size } => {
            for v in [size.0, size.1, size.2] {
                positive("container.size", v)?;
            }
        }
        Container::Open { .. } => {}
    }
    validate_integrator(&p.integrator, "integrator", &err)?;
    match p.record.checkpoint_every {
        Some(Cadence::Steps(0)) => {
            return Err(err(
                "record.checkpoint_every",
                "Steps(n) needs n ≥ 1 (use None to write checkpoints only on interrupt)".into(),
            ));
        }
        Some(Cadence::Minutes(m)) => positive("record.checkpoint_every", m)?,
        _ => {}
    }
    if p.phases.is_empty() {
        return Err(err("phases", "needs at least one phase".into()));
    }
    // the applied pressure as the phases leave it, and whether the die is still there
    let mut pressure = p.initial_pressure;
    let mut ejected = false;
    for (k, ph) in p.phases.iter().enumerate() {
        let base = format!("phases.{k}");
        if let Phase::Ejection(_) = ph {
            if !matches!(p.container, Container::Die { .. }) {
                return Err(err(&base, "Ejection needs a Die container".into()));
            }
            if ejected {
                return Err(err(&base, "the die is already ejected".into()));
            }
            if pressure > 0.0 {
                return Err(err(
                    &base,
                    format!(
                        "the punch still presses at {pressure} Pa: unload to 0 (Unloading(…, pressure: 0.0)) before the ejection"
                    ),
                ));
            }
        }
        if let Some(pr) = ph.spec().and_then(|s| s.pressure) {
            if (ejected || matches!(ph, Phase::Ejection(_))) && pr > 0.0 {
                return Err(err(
                    &format!("{base}.pressure"),
                    "there is no punch after the ejection".into(),
                ));
            }
            pressure = pr;
        }
        ejected |= matches!(ph, Phase::Ejection(_));
        if let Some(i) = ph.integrator() {
            validate_integrator(&i, &format!("{base}.integrator"), &err)?;
        }
        match ph {
            Phase::Filling {
                method, gravity, ..
            } => {
                if matches!(method, FillMethod::Pour) && !gravity {
                    return Err(err(
                        &format!("{base}.gravity"),
                        "a pour without gravity never settles: the particles would stay where \
                         the loose cloud put them; use method: Contract(target_density: …) to \
                         fill without gravity"
                            .into(),
                    ));
                }
                if k != 0 {
                    return Err(err(&base, "Filling must be the first phase".into()));
                }
                if let FillMethod::Contract { target_density } = method {
                    if !(target_density.is_finite()
                        && *target_density > 0.0
                        && *target_density < 0.74)
                    {
                        return Err(err(
                            &format!("{base}.method.target_density"),
                            format!("must be in (0, 0.74), got {target_density}"),
                        ));
                    }
                    if matches!(p.container, Container::Open { .. }) {
                        return Err(err(
                            &format!("{base}.method"),
                            "Contract needs walls: use a Die or a PeriodicBox container".into(),
                        ));
                    }
                } else if !matches!(p.container, Container::Die { .. }) {
                    return Err(err(
                        &format!("{base}.method"),
                        "Pour needs a Die container (a floor to pour onto)".into(),
                    ));
                }
                if matches!(p.powder, Powder::File(_) | Powder::Particles(_)) {
                    return Err(err(
                        &base.to_string(),
                        "Filling generates the packing: it needs a generated Powder(count:, radius:)"
                            .into(),
                    ));
                }
            }
            _ => {
                let s = ph.spec().expect("non-filling phase has a spec");
                non_negative(&format!("{base}.duration"), s.duration)?;
                if let Some(pr) = s.pressure {
                    non_negative(&format!("{base}.pressure"), pr)?;
                    if pr > 0.0 && !matches!(p.container, Container::Die { .. }) {
                        return Err(err(
                            &format!("{base}.pressure"),
                            "a punch pressure needs a Die container".into(),
                        ));
                    }
                }
                if let Some(t) = s.temperature {
                    positive(&format!("{base}.temperature"), t)?;
                }
                if let Some(g) = s.gravity {
                    positive(&format!("{base}.gravity"), g)?;
                }
                if let Some(c) = &s.contact
                    && crate::contact::LawChoice::from_name(c).is_none()
                {
                    return Err(err(
                        &format!("{base}.contact"),
                        format!(
                            "unknown contact law {c:?}; registered laws: {}",
                            crate::contact::LAW_NAMES.join(", ")
                        ),
                    ));
                }
                if s.contact.as_deref() == Some(crate::contact::LawChoice::HertzMindlin.name()) {
                    let lacking = |k: usize, m: &Material| {
                        let pre = p.material_field(k);
                        if m.youngs_modulus.is_none() {
                            Some(format!("{pre}.youngs_modulus"))
                        } else if m.poisson_ratio.is_none() {
                            Some(format!("{pre}.poisson_ratio"))
                        } else {
                            None
                        }
                    };
                    let field = p
                        .materials()
                        .iter()
                        .enumerate()
                        .find_map(|(k, m)| lacking(k, m));
                    if let Some(field) = field {
                        // named where the law is chosen: the material lacks the field
                        return Err(err(
                            &format!("{base}.contact"),
                            format!("the hertz_mindlin law needs {field} in the material"),
                        ));
                    }
                }
            }
        }
    }
    positive("record.every", p.record.every)?;
    positive("record.particles_every", p.record.particles_every)?;
    if p.record.layers == 0 || p.record.rings == 0 {
        return Err(err(
            "record.layers",
            "layers and rings must be at least 1".into(),
        ));
    }
    Ok(())
}

fn validate_radius(
    r: &RadiusDistribution,
    err: &dyn Fn(&str, String) -> InputError,
) -> Result<(), InputError> {
    let ok = |v: f64| v.is_finite() && v > 0.0;
    let bad = |field: &str, msg: &str| Err(err(field, msg.to_string()));
    match r {
        RadiusDistribution::Constant(v) if !ok(*v) => bad("powder.radius", "must be positive"),
        RadiusDistribution::Uniform { min, max } if !(ok(*min) && ok(*max) && min <= max) => {
            bad("powder.radius", "needs 0 < min ≤ max")
        }
        RadiusDistribution::Normal {
            mean,
            std_dev,
            min,
            max,
        } if !(ok(*mean)
            && std_dev.is_finite()
            && *std_dev >= 0.0
            && ok(*min)
            && ok(*max)
            && min <= max) =>
        {
            bad(
                "powder.radius",
                "needs mean > 0, std_dev ≥ 0 and 0 < min ≤ max",
            )
        }
        RadiusDistribution::LogNormal {
            median,
            sigma,
            min,
            max,
        } if !(ok(*median)
            && sigma.is_finite()
            && *sigma >= 0.0
            && ok(*min)
            && ok(*max)
            && min <= max) =>
        {
            bad(
                "powder.radius",
                "needs median > 0, sigma ≥ 0 and 0 < min ≤ max",
            )
        }
        RadiusDistribution::Sieve(classes)
            if classes.is_empty()
                || classes
                    .iter()
                    .any(|(r, f)| !(ok(*r) && f.is_finite() && *f >= 0.0))
                || classes.iter().map(|c| c.1).sum::<f64>() <= 0.0 =>
        {
            bad(
                "powder.radius",
                "needs classes of positive radius with fractions ≥ 0 summing above 0",
            )
        }
        _ => Ok(()),
    }
}

fn validate_integrator(
    i: &Integrator,
    base: &str,
    err: &dyn Fn(&str, String) -> InputError,
) -> Result<(), InputError> {
    match i.mass_scaling {
        MassScaling::Fixed(s) if !(s.is_finite() && s >= 1.0) => {
            return Err(err(
                &format!("{base}.mass_scaling"),
                format!("must be a finite number ≥ 1, got {s}"),
            ));
        }
        MassScaling::Auto { period_fraction: f } if !(f.is_finite() && f > 0.0 && f < 1.0) => {
            return Err(err(
                &format!("{base}.mass_scaling.period_fraction"),
                format!("must be in (0, 1), got {f}"),
            ));
        }
        _ => {}
    }
    match i.time_step {
        TimeStep::Auto { safety } if !(safety.is_finite() && safety > 0.0 && safety <= 1.0) => {
            Err(err(
                &format!("{base}.time_step.safety"),
                format!("must be in (0, 1], got {safety}"),
            ))
        }
        TimeStep::Fixed(dt) if !(dt.is_finite() && dt > 0.0) => Err(err(
            &format!("{base}.time_step"),
            format!("a fixed step must be positive, got {dt}"),
        )),
        _ => Ok(()),
    }
}
