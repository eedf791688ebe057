//! One simulation step: the [`PhysicsStep`] schedule and its chain of [`StepSet`]s.

use crate::components::*;
use crate::config::Material;
use crate::contact::friction::Friction;
use crate::contact::kelvin_voigt::KelvinVoigt;
use crate::contact::{ContactLaw, LawContext, LawVisitor};
use crate::container::Walls;
use crate::forces::frictional::{ByMaterial, PairLaws, Uniform};
use crate::forces::{
    NearWalls, PairStep, PairTally, SolverBodies, WallMaterials, WallSet, WallStep, WallTally,
    die_wall_forces, floor_contacts_of, frictional_wall_forces, pair_forces,
};
use crate::materials::{MaterialLaws, Materials};
use crate::math::{Mat3, Vec3, principal_values};
use crate::measure::{
    FieldGeometry, Sample, Stiffness, WallContacts, fields, kinetic_energy_at,
    rotational_energy_at, sphere_volume, stresses,
};
use crate::neighbour::{ContactList, FreeSpace, PeriodicSpace, Space, VerletList};
use crate::params::StepParams;
use crate::process::{Process, StepMode};
use bevy_app::prelude::*;
use bevy_ecs::change_detection::{ContiguousComponentTicksRef, ContiguousRef};
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{ScheduleLabel, SingleThreadedExecutor};

/// The schedule that advances the simulation by one time step (or evaluates it).
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct PhysicsStep;

/// The stages of a step, run in this order:
///
/// 1. `Prepare` — temperature and pressure profiles, contact-law choice, copy the particles
///    into the solver's structure-of-arrays view.
/// 2. `Neighbours` — rebuild the Verlet list if some particle moved more than half the skin.
/// 3. `ContactForces` — particle–particle forces with the step's contact law.
/// 4. `WallForces` — die and punch contacts (die only).
/// 5. `BodyForces` — gravity and external forces (only where a phase asks for them).
/// 6. `Measure` — stresses, density, energies (only when the step evaluates for a record).
/// 7. `Integrate` — central differences with mass scaling, positions wrapped into a periodic box
///    (not when evaluating).
/// 8. `Control` — punch servo, moving walls (not when evaluating).
/// 9. `Clock` — process time and step count (not when evaluating).
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StepSet {
    /// Profiles and the solver view.
    Prepare,
    /// Verlet list.
    Neighbours,
    /// Pair forces.
    ContactForces,
    /// Wall forces.
    WallForces,
    /// Gravity, external forces, phase-specific body forces.
    BodyForces,
    /// Measurement for records.
    Measure,
    /// Time integration.
    Integrate,
    /// Walls and punch.
    Control,
    /// The clock.
    Clock,
}

impl StepSet {
    /// How many sets a step has.
    pub const COUNT: usize = 9;

    /// The sets in the order a step runs them.
    pub const ALL: [StepSet; StepSet::COUNT] = [
        StepSet::Prepare,
        StepSet::Neighbours,
        StepSet::ContactForces,
        StepSet::WallForces,
        StepSet::BodyForces,
        StepSet::Measure,
        StepSet::Integrate,
        StepSet::Control,
        StepSet::Clock,
    ];

    /// A short name for people.
    pub fn name(self) -> &'static str {
        match self {
            StepSet::Prepare => "prepare",
            StepSet::Neighbours => "neighbours",
            StepSet::ContactForces => "contact forces",
            StepSet::WallForces => "wall forces",
            StepSet::BodyForces => "body forces",
            StepSet::Measure => "measure",
            StepSet::Integrate => "integrate",
            StepSet::Control => "control",
            StepSet::Clock => "clock",
        }
    }
}

/// Wall time of each [`StepSet`] summed over the steps run since [`clock_stages`] (the kernel
/// benchmark calls it; a simulation without it has no clock in its step): `seconds[k]` belongs
/// to `StepSet::ALL[k]`.
#[derive(Resource, Debug, Clone, Default)]
pub struct StageTimes {
    /// Seconds per set.
    pub seconds: [f64; StepSet::COUNT],
    last: Option<std::time::Instant>,
}

/// The system that stands between set `k - 1` and set `k` (`k = 9`: after the last): it charges
/// the time since the previous mark to set `k - 1`.
fn stage_mark(k: usize) -> impl FnMut(ResMut<StageTimes>) {
    move |mut t: ResMut<StageTimes>| {
        let now = std::time::Instant::now();
        if let (Some(last), true) = (t.last, k > 0) {
            t.seconds[k - 1] += (now - last).as_secs_f64();
        }
        t.last = Some(now);
    }
}

/// Time the stages of every following step into a [`StageTimes`] resource, reset here: the
/// first call puts a clock system between each two sets of the step schedule.
pub fn clock_stages(app: &mut App) {
    if !app.world().contains_resource::<StageTimes>() {
        for k in 0..=StepSet::ALL.len() {
            let mut mark = stage_mark(k).into_configs();
            if k > 0 {
                mark = mark.after(StepSet::ALL[k - 1]);
            }
            if k < StepSet::ALL.len() {
                mark = mark.before(StepSet::ALL[k]);
            }
            app.add_systems(PhysicsStep, mark);
        }
        app.world_mut().insert_resource(StageTimes::default());
        // build the schedule now rather than inside the first timed step
        app.world_mut()
            .schedule_scope(PhysicsStep, |world, schedule| {
                schedule
                    .initialize(world)
                    .expect("clock systems touch only their own resource")
            });
    }
    app.world_mut().insert_resource(StageTimes::default());
}

/// The material, as a resource.
#[derive(Resource, Debug, Clone)]
pub struct MaterialRes(pub Material);

/// What the force passes of the last step found.
#[derive(Resource, Debug, Clone, Default)]
pub struct StepTally {
    /// Pair loop counts.
    pub pairs: PairTally,
    /// Wall sums.
    pub walls: WallTally,
    /// A non-finite position or velocity appeared: (particle index).
    pub non_finite: Option<usize>,
}

/// Fixed per-run quantities the systems need.
#[derive(Resource, Debug, Clone)]
pub struct SpecimenInfo {
    /// Σ V_p, m³.
    pub solid_volume: f64,
    /// Σ V_p of the particles of each material id, m³ (at the reference temperature).
    pub solid_volumes: Vec<f64>,
    /// Mean radius, m.
    pub mean_radius: f64,
    /// Smallest and largest radius, m.
    pub radii: (f64, f64),
    /// Number of stress-field layers and rings.
    pub fields: (usize, usize),
}

/// Whether the step evaluates (for a record) rather than advances.
pub fn evaluating(p: Res<Process>) -> bool {
    p.mode == StepMode::Evaluate
}
/// Whether the step advances the state.
pub fn advancing(p: Res<Process>) -> bool {
    p.mode == StepMode::Advance
}
/// Whether the container is a die.
/// The container has walls (a die, or a floor).
pub fn has_walls(w: Res<Walls>) -> bool {
    matches!(*w, Walls::Die(_) | Walls::Floor(_))
}

pub fn in_die(w: Res<Walls>) -> bool {
    w.is_die()
}
/// Whether gravity is on in this phase.
pub fn gravity_on(p: Res<StepParams>) -> bool {
    p.gravity.is_some()
}

/// A schedule whose systems run one after the other on the calling thread, as every schedule
/// of the simulation does: the parallelism lives inside the systems (rayon over chunks).
pub fn serial_schedule(label: impl ScheduleLabel) -> Schedule {
    let mut schedule = Schedule::new(label);
    schedule.set_executor(SingleThreadedExecutor::new());
    schedule
}

/// The core step: sets, solver view, forces, integration, measurement.
pub struct StepPlugin;

impl Plugin for StepPlugin {
    fn build(&self, app: &mut App) {
        let mut schedule = serial_schedule(PhysicsStep);
        schedule.set_build_settings(bevy_ecs::schedule::ScheduleBuildSettings {
            ambiguity_detection: bevy_ecs::schedule::LogLevel::Error,
            ..Default::default()
        });
        app.add_schedule(schedule);
        // the sets run one after the other, in the order of `StepSet::ALL`
        for pair in StepSet::ALL.windows(2) {
            app.configure_sets(PhysicsStep, pair[1].after(pair[0]));
        }
        app.init_resource::<StepTally>()
            .init_resource::<StepParams>()
            .init_resource::<ComponentsStale>()
            .init_resource::<Sample>()
            .init_resource::<SolverBodies>()
            .init_resource::<NearWalls>()
            .init_resource::<ContactList>();
        app.add_systems(
            PhysicsStep,
            (
                (
                    update_profiles,
                    gather_bodies,
                    crate::thermal::expand,
                    crate::contact::bonding::bond_necks_on_cooling.run_if(advancing),
                )
                    .chain()
                    .in_set(StepSet::Prepare),
                update_neighbours.in_set(StepSet::Neighbours),
                contact_forces.in_set(StepSet::ContactForces),
                wall_forces.run_if(has_walls).in_set(StepSet::WallForces),
                (
                    gravity.run_if(gravity_on),
                    external_forces.run_if(any_with_component::<ExternalForce>),
                )
                    .chain()
                    .in_set(StepSet::BodyForces),
                measure.run_if(evaluating).in_set(StepSet::Measure),
                integrate.run_if(advancing).in_set(StepSet::Integrate),
                advance_clock.run_if(advancing).in_set(StepSet::Clock),
                write_back.run_if(evaluating).after(StepSet::Clock),
            ),
        );
    }
}

fn update_profiles(mut process: ResMut<Process>, material: Res<MaterialRes>) {
    process.update_profiles(&material.0);
}

/// Whether the particles' components lag behind the solver view (the solver advanced since the
/// last [`write_back`]).
#[derive(Resource, Debug, Clone, Copy, Default)]
pub struct ComponentsStale(pub bool);

/// What [`gather_bodies`] copies of a particle into the solver view.
type ParticleState = (
    &'static ParticleIndex,
    &'static Position,
    &'static Velocity,
    &'static Radius,
    &'static Mass,
);

/// Particles with a component changed since the solver last gathered them.
type EditedParticle = Or<(
    Changed<Position>,
    Changed<Velocity>,
    Changed<Radius>,
    Changed<Mass>,
)>;

/// What [`gather_bodies`] reads table by table: the components with their change ticks.
type TrackedParticle = (
    &'static ParticleIndex,
    Ref<'static, Position>,
    Ref<'static, Velocity>,
    Ref<'static, Radius>,
    Ref<'static, Mass>,
);

/// Bring the solver view up to date with the particles' components: all of them when the
/// particle count changed, else the particles whose components something outside the solver
/// changed (spawned, moved by hand, restored). The solver's own [`write_back`] bypasses change
/// detection, so a plain run of steps copies nothing here.
///
/// The four components keep a summary tick per table (`#[component(summary_tick)]`: the last
/// change of any row), so a table in which nothing changed since the last gather is skipped
/// whole, without reading its rows' ticks; in a table with a change, the rows changed since then
/// are copied (the same rows as the filter [`EditedParticle`], which is used where the query
/// cannot be iterated table by table).
// a system takes what it reads as parameters (bevy's idiom)
#[allow(clippy::too_many_arguments)]
pub fn gather_bodies(
    mut bodies: ResMut<SolverBodies>,
    mut verlet: ResMut<VerletList>,
    count: Query<&ParticleIndex>,
    all: Query<ParticleState>,
    tracked: Query<TrackedParticle>,
    edited: Query<ParticleState, EditedParticle>,
    spins: Query<(&ParticleIndex, Ref<AngularVelocity>)>,
    references: Query<(&ParticleIndex, &ReferenceRadius)>,
    materials: Query<(&ParticleIndex, &MaterialId)>,
) {
    let n = count.iter().len();
    let b = &mut *bodies;
    let resized = b.x.len() != n;
    if resized {
        b.x.resize(n, Vec3::zeros());
        b.v.resize(n, Vec3::zeros());
        b.f.resize(n, Vec3::zeros());
        b.r.resize(n, 0.0);
        b.m.resize(n, 0.0);
        b.w.resize(n, Vec3::zeros());
        // the reference radii of thermal expansion (every particle of a pipeline has one)
        b.r0.clear();
        if references.iter().len() == n {
            b.r0.resize(n, 0.0);
            for (i, r0) in &references {
                b.r0[i.0 as usize] = r0.0;
            }
        }
        // the material ids of a mixed powder (none when all are the first material's)
        b.material.clear();
        if materials.iter().any(|(_, m)| m.0 != 0) {
            b.material.resize(n, 0);
            for (i, m) in &materials {
                b.material[i.0 as usize] = m.0;
            }
        }
    }
    // angular velocities: the tables with a change since the last gather (all when resized)
    let mut spin = |i: &ParticleIndex, w: &AngularVelocity| b.w[i.0 as usize] = w.0;
    match spins.contiguous_iter() {
        Ok(tables) => {
            for (idx, w) in tables {
                let (w, wt) = ContiguousRef::split(w);
                if !resized && wt.summary_tick_is_changed() == Some(false) {
                    continue;
                }
                for k in 0..idx.len() {
                    if resized || wt.changed()[k].is_newer_than(wt.last_run(), wt.this_run()) {
                        spin(&idx[k], &w[k]);
                    }
                }
            }
        }
        Err(_) => {
            for (i, w) in &spins {
                if resized || w.is_changed() {
                    spin(i, &w);
                }
            }
        }
    }
    let mut copy = |(idx, x, v, r, m): (&ParticleIndex, &Position, &Velocity, &Radius, &Mass)| {
        // edited by hand: measure the displacements again before trusting the list
        verlet.moved = None;
        let i = idx.0 as usize;
        b.x[i] = x.0;
        b.v[i] = v.0;
        b.r[i] = r.0;
        b.m[i] = m.0;
    };
    if resized {
        all.iter().for_each(&mut copy);
        return;
    }
    let Ok(tables) = tracked.contiguous_iter() else {
        edited.iter().for_each(&mut copy);
        return;
    };
    for (idx, x, v, r, m) in tables {
        let (x, xt) = ContiguousRef::split(x);
        let (v, vt) = ContiguousRef::split(v);
        let (r, rt) = ContiguousRef::split(r);
        let (m, mt) = ContiguousRef::split(m);
        // `None` (no summary tick) reads the rows
        if [&xt, &vt, &rt, &mt]
            .iter()
            .all(|t| t.summary_tick_is_changed() == Some(false))
        {
            continue;
        }
        let changed = |t: &ContiguousComponentTicksRef, k: usize| {
            t.changed()[k].is_newer_than(t.last_run(), t.this_run())
        };
        for k in 0..idx.len() {
            if changed(&xt, k) || changed(&vt, k) || changed(&rt, k) || changed(&mt, k) {
                copy((&idx[k], &x[k], &v[k], &r[k], &m[k]));
            }
        }
    }
}

/// Copy the solver's state into the particles' components, without marking them changed (so
/// the next [`gather_bodies`] does not copy them back). Runs at the end of an evaluating step
/// and whenever [`crate::sim::Simulation`] is about to read or edit the components.
pub fn write_back(
    bodies: Res<SolverBodies>,
    mut stale: ResMut<ComponentsStale>,
    mut q: Query<(&ParticleIndex, &mut Position, &mut Velocity, &mut Force)>,
    mut spins: Query<(&ParticleIndex, &mut AngularVelocity)>,
    mut radii: Query<(&ParticleIndex, &mut Radius)>,
) {
    if !stale.0 {
        return;
    }
    for (idx, mut x, mut v, mut f) in &mut q {
        let i = idx.0 as usize;
        x.bypass_change_detection().0 = bodies.x[i];
        v.bypass_change_detection().0 = bodies.v[i];
        f.bypass_change_detection().0 = bodies.f[i];
    }
    for (idx, mut w) in &mut spins {
        w.bypass_change_detection().0 = bodies.w[idx.0 as usize];
    }
    if !bodies.rdot.is_empty() {
        // thermal expansion changed the radii
        for (idx, mut r) in &mut radii {
            r.bypass_change_detection().0 = bodies.r[idx.0 as usize];
        }
    }
    stale.0 = false;
}

fn update_neighbours(
    bodies: Res<SolverBodies>,
    mut verlet: ResMut<VerletList>,
    mut contacts: ResMut<ContactList>,
    walls: Res<Walls>,
    params: Res<StepParams>,
) {
    let periodic = match &*walls {
        Walls::Periodic(p) => Some(p),
        _ => None,
    };
    if verlet.needs_rebuild(&bodies.x, periodic, params.threads) {
        verlet.rebuild(
            &bodies.x,
            &bodies.r,
            &bodies.m,
            periodic.map(|p| p.size),
            &mut contacts,
            params.history,
            params.threads,
        );
    }
}

struct PairPass<'a> {
    bodies: &'a SolverBodies,
    f: &'a mut [Vec3],
    /// The torques and the tangential model, in a step with tangential pair forces.
    tangential: Option<(&'a mut [Vec3], Friction)>,
    contacts: &'a mut ContactList,
    walls: &'a Walls,
    params: &'a StepParams,
    commit: bool,
}

impl LawVisitor for PairPass<'_> {
    type Output = PairTally;
    fn visit<L: ContactLaw>(self, law: L) -> PairTally {
        let PairPass {
            bodies,
            f,
            tangential,
            contacts,
            walls,
            params,
            commit,
        } = self;
        let step = pair_step(params, commit, L::HISTORY);
        if let Some((t, fr)) = tangential {
            let laws = Uniform {
                law: &law,
                friction: &fr,
            };
            return general_pass(&laws, walls, commit, bodies, f, t, contacts, &step);
        }
        match (walls, commit) {
            (Walls::Periodic(p), true) => {
                pair_forces::<L, PeriodicSpace, true>(&law, p, bodies, f, contacts, &step)
            }
            (Walls::Periodic(p), false) => {
                pair_forces::<L, PeriodicSpace, false>(&law, p, bodies, f, contacts, &step)
            }
            (_, true) => {
                pair_forces::<L, FreeSpace, true>(&law, &FreeSpace, bodies, f, contacts, &step)
            }
            (_, false) => {
                pair_forces::<L, FreeSpace, false>(&law, &FreeSpace, bodies, f, contacts, &step)
            }
        }
    }
}

/// The pair pass's constants of a step with `params`, advancing (`commit`) or evaluating, for a
/// law whose [`ContactLaw::HISTORY`] is `law_history`.
fn pair_step(params: &StepParams, commit: bool, law_history: bool) -> PairStep {
    PairStep {
        mass_scaling: params.mass_scaling,
        dt: params.dt,
        // advancing steps leave the pairs across blocks to the integration pass
        defer_cross: commit,
        kernel: params.kernel,
        history: params.history || law_history,
        threads: params.threads,
    }
}

/// The general pair pass ([`crate::forces::frictional`]) in the walls' space.
#[allow(clippy::too_many_arguments)]
fn general_pass<M: PairLaws>(
    laws: &M,
    walls: &Walls,
    commit: bool,
    bodies: &SolverBodies,
    f: &mut [Vec3],
    t: &mut [Vec3],
    contacts: &mut ContactList,
    step: &PairStep,
) -> PairTally {
    use crate::forces::frictional::frictional_pair_forces as pass;
    match (walls, commit) {
        (Walls::Periodic(p), true) => {
            pass::<M, PeriodicSpace, true>(laws, p, bodies, f, t, contacts, step)
        }
        (Walls::Periodic(p), false) => {
            pass::<M, PeriodicSpace, false>(laws, p, bodies, f, t, contacts, step)
        }
        (_, true) => pass::<M, FreeSpace, true>(laws, &FreeSpace, bodies, f, t, contacts, step),
        (_, false) => pass::<M, FreeSpace, false>(laws, &FreeSpace, bodies, f, t, contacts, step),
    }
}

/// The pair pass of a mixed powder: every pair with its materials' law and friction
/// ([`crate::materials`]), through the general pass (torques, tangential forces).
fn mixed_pair_forces(
    bodies: &mut SolverBodies,
    contacts: &mut ContactList,
    walls: &Walls,
    params: &StepParams,
    laws: &MaterialLaws,
    count: usize,
    commit: bool,
) -> PairTally {
    let mut f = std::mem::take(&mut bodies.f);
    let mut t = std::mem::take(&mut bodies.t);
    t.resize(bodies.x.len(), Vec3::zeros());
    let step = pair_step(
        params,
        commit,
        <crate::contact::AnyLaw as ContactLaw>::HISTORY,
    );
    let table = ByMaterial {
        laws: &laws.pair,
        friction: &laws.pair_friction,
        material: &bodies.material,
        count,
    };
    let tally = general_pass(
        &table, walls, commit, bodies, &mut f, &mut t, contacts, &step,
    );
    bodies.f = f;
    bodies.t = t;
    tally
}

// a system takes what it reads as parameters (bevy's idiom)
#[allow(clippy::too_many_arguments)]
fn contact_forces(
    mut bodies: ResMut<SolverBodies>,
    mut contacts: ResMut<ContactList>,
    mut tally: ResMut<StepTally>,
    process: Res<Process>,
    material: Res<MaterialRes>,
    walls: Res<Walls>,
    params: Res<StepParams>,
    (mut materials, mut laws): (ResMut<Materials>, ResMut<MaterialLaws>),
) {
    if !bodies.material.is_empty() {
        let t = process.temperature;
        laws.update(&mut materials, t, process.forced_law());
        let commit = process.is_advancing();
        let count = materials.count();
        tally.pairs = mixed_pair_forces(
            &mut bodies,
            &mut contacts,
            &walls,
            &params,
            &laws,
            count,
            commit,
        );
        return;
    }
    // the force loop replaces every force (each block zeroes its own, in parallel)
    let mut f = std::mem::take(&mut bodies.f);
    let mut t = std::mem::take(&mut bodies.t);
    let ctx = LawContext {
        material: &material.0,
        temperature: process.temperature,
    };
    let n = bodies.x.len();
    let friction = Friction::between_particles(&material.0);
    // expanding radii: the general pass, whose geometry takes the radii's rates
    let expanding = !bodies.rdot.is_empty();
    let tangential = if material.0.has_tangential() || expanding {
        // torques in this step: the pair pass replaces them, or they start at zero
        t.resize(n, Vec3::zeros());
        if friction.is_none() && !expanding {
            t.fill(Vec3::zeros());
            None
        } else {
            Some((&mut t[..], friction))
        }
    } else {
        t.clear();
        None
    };
    let pass = PairPass {
        bodies: &bodies,
        f: &mut f,
        tangential,
        contacts: &mut contacts,
        walls: &walls,
        params: &params,
        commit: process.is_advancing(),
    };
    tally.pairs = process.law.visit(&ctx, pass);
    bodies.f = f;
    bodies.t = t;
}

// a system takes what it reads as parameters (bevy's idiom)
#[allow(clippy::too_many_arguments)]
fn wall_forces(
    mut bodies: ResMut<SolverBodies>,
    mut walls: ResMut<Walls>,
    mut tally: ResMut<StepTally>,
    process: Res<Process>,
    (material, params, laws): (Res<MaterialRes>, Res<StepParams>, Res<MaterialLaws>),
    // the Verlet list's displacements bound when the particles near a wall are listed again
    (verlet, mut near): (Res<VerletList>, ResMut<NearWalls>),
    mut scratch: Local<Vec<[f64; 3]>>,
    mut every: Local<Vec<u32>>,
) {
    let law = KelvinVoigt::new(&LawContext {
        material: &material.0,
        temperature: process.temperature,
    });
    let friction = Friction::at_walls(&material.0);
    let mut f = std::mem::take(&mut bodies.f);
    let mut t = std::mem::take(&mut bodies.t);
    // a mixed powder: each particle's own wall law and friction (`contact_forces` made them)
    let mixed = !bodies.material.is_empty();
    let wall_step = WallStep {
        law: &law,
        friction,
        materials: mixed.then(|| WallMaterials {
            laws: &laws.wall,
            friction: &laws.wall_friction,
            material: &bodies.material,
        }),
        mass_scaling: params.mass_scaling,
        dt: params.dt,
        commit: process.is_advancing(),
    };
    // a step with torques (`contact_forces` sized them) and wall friction or rolling
    // resistance, or a mixed powder (the general wall pass takes per-particle laws)
    let tangential = !t.is_empty() && (!friction.is_none() || mixed);
    match &mut *walls {
        Walls::Die(die) => {
            let near = near.update(&die.geometry, &bodies, &verlet);
            let sums = if tangential {
                let set = WallSet::Die(&die.geometry);
                frictional_wall_forces(
                    set,
                    &wall_step,
                    &bodies,
                    near,
                    &mut f,
                    &mut t,
                    &mut die.springs,
                )
            } else {
                die_wall_forces(
                    &die.geometry,
                    &law,
                    &bodies,
                    near,
                    &mut f,
                    params.mass_scaling,
                    &mut scratch,
                    params.threads,
                )
            };
            die.last = sums;
            tally.walls = sums;
        }
        Walls::Floor(floor) => {
            // an open container's floor: every particle is a candidate (small scenes)
            let n = bodies.x.len() as u32;
            if every.len() != n as usize {
                *every = (0..n).collect();
            }
            let sums = if tangential {
                frictional_wall_forces(
                    WallSet::Floor,
                    &wall_step,
                    &bodies,
                    &every,
                    &mut f,
                    &mut t,
                    &mut floor.springs,
                )
            } else {
                let mut sums = WallTally::default();
                floor_contacts_of(
                    &law,
                    &bodies,
                    0..n as usize,
                    params.mass_scaling,
                    |i, _, _, fv, u| {
                        f[i] += fv;
                        sums.contacts += 1;
                        sums.bottom_force += fv.z;
                        sums.max_relative_overlap = sums.max_relative_overlap.max(u / bodies.r[i]);
                    },
                );
                sums
            };
            floor.last = sums;
            tally.walls = sums;
        }
        Walls::Periodic(_) | Walls::Open => {}
    }
    bodies.f = f;
    bodies.t = t;
}

pub fn gravity(mut bodies: ResMut<SolverBodies>, params: Res<StepParams>) {
    let g = params.gravity.unwrap_or(0.0);
    let b = &mut *bodies;
    for (f, m) in b.f.iter_mut().zip(&b.m) {
        f.z -= m * g;
    }
}

pub fn external_forces(
    mut bodies: ResMut<SolverBodies>,
    q: Query<(&ParticleIndex, &ExternalForce)>,
) {
    for (i, e) in &q {
        bodies.f[i.0 as usize] += e.0;
    }
}

/// Central differences: `v ← v + F/(m S) Δt`, `x ← x + v Δt`, in the solver view (eq. 1, 2);
/// the particles' components follow at the next [`write_back`]. The same pass measures how far
/// the particles moved since the Verlet list was built (for the next step's rebuild check). With
/// threads the particles are updated in parallel chunks: the same arithmetic, so the same bits.
fn integrate(
    mut bodies: ResMut<SolverBodies>,
    params: Res<StepParams>,
    walls: Res<Walls>,
    mut verlet: ResMut<VerletList>,
    mut contacts: ResMut<ContactList>,
    mut tally: ResMut<StepTally>,
    mut stale: ResMut<ComponentsStale>,
) {
    let blocks = &contacts.blocks;
    let (bad, moved) = match &*walls {
        Walls::Periodic(p) => integrate_in(p, &mut bodies, &params, &verlet.reference, blocks),
        _ => integrate_in(&FreeSpace, &mut bodies, &params, &verlet.reference, blocks),
    };
    contacts.blocks.pending = false;
    verlet.moved = moved;
    let bad = bad.or_else(|| rotate(&mut bodies, &params));
    if bad.is_some() {
        tally.non_finite = bad;
    }
    stale.0 = true;
}

/// The rotation of a step with torques: `ω ← ω + T/(I S) Δt`, `I = 2/5 m r²` (eq. 1 and 2's
/// rotational counterparts, e.g. Cundall & Strack 1979, eq. 6); the first particle whose
/// angular velocity is not finite. Orientations are not tracked (spheres).
fn rotate(bodies: &mut SolverBodies, params: &StepParams) -> Option<usize> {
    let b = bodies;
    if b.t.is_empty() {
        return None;
    }
    let mut bad = None;
    for (k, (((w, t), m), r)) in b.w.iter_mut().zip(&b.t).zip(&b.m).zip(&b.r).enumerate() {
        let inertia = crate::measure::moment_of_inertia(*m, *r) * params.mass_scaling;
        *w += t * (params.dt / inertia);
        if bad.is_none() && !(w.x.is_finite() && w.y.is_finite() && w.z.is_finite()) {
            bad = Some(k);
        }
    }
    bad
}

/// The integration of [`integrate`] in `space`: first the forces of the pairs across force-loop
/// blocks if the force loop left them to it, then the update; returns the first particle with a
/// non-finite position and the largest squared displacement from `reference` (`None` if it has
/// another length).
fn integrate_in<S: Space>(
    space: &S,
    bodies: &mut SolverBodies,
    params: &StepParams,
    reference: &[Vec3],
    blocks: &crate::neighbour::PairBlocks,
) -> (Option<usize>, Option<f64>) {
    let u = crate::integrate::Update {
        dt: params.dt,
        mass_scaling: params.mass_scaling,
        vector: params.vector_update(),
    };
    let SolverBodies { x, v, f, m, .. } = bodies;
    let measured = reference.len() == x.len();
    // particles first..first + x.len(): the first non-finite one and the largest displacement
    let run = |first: usize, x: &mut [Vec3], v: &mut [Vec3], f: &mut [Vec3], m: &[f64]| {
        blocks.add_pending(first, f);
        let reference = measured.then(|| &reference[first..first + x.len()]);
        let run = crate::integrate::Run::new(x, v, f, m, reference);
        let (bad, most) = crate::integrate::update_range(space, &u, run);
        (bad.map(|q| first + q), most)
    };
    let threads = params.threads;
    let (bad, moved) =
        if crate::workers::owns_halves(threads, x.len()) && blocks.split.falls_inside(x.len()) {
            // each thread the particles whose forces it summed (`forces::owned_halves`)
            let halves = Piece {
                first: 0,
                x,
                v,
                f,
                m,
            };
            update_owned_halves(&run, halves, &blocks.split)
        } else if crate::workers::shares_one_block(threads, x.len()) {
            use rayon::prelude::*;
            // in the force loop's blocks, so that a thread updates the particles it summed; a
            // single block (which two threads share, `PairBlocks::SPLIT_FROM`) in two halves
            let n = x.len();
            let size = if n < crate::neighbour::PairBlocks::SEVERAL_FROM {
                n.div_ceil(2)
            } else {
                crate::neighbour::PairBlocks::size_for(n)
            };
            x.par_chunks_mut(size)
                .zip(v.par_chunks_mut(size))
                .zip(f.par_chunks_mut(size))
                .zip(m.par_chunks(size))
                .enumerate()
                .map(|(b, (((x, v), f), m))| run(b * size, x, v, f, m))
                // rayon keeps the chunks' order in a reduction: the first non-finite one wins
                .reduce(|| (None, 0.0), |a, b| (a.0.or(b.0), a.1.max(b.1)))
        } else {
            run(0, x, v, f, m)
        };
    // a NaN displacement does not compare: the non-finite check reports it
    (bad, measured.then_some(moved))
}

/// A run of particles of the update: `first..first + x.len()`, and their slices.
struct Piece<'a> {
    first: usize,
    x: &'a mut [Vec3],
    v: &'a mut [Vec3],
    f: &'a mut [Vec3],
    m: &'a [f64],
}

impl<'a> Piece<'a> {
    /// The particles before `at` and those from it on.
    fn cut(self, at: usize) -> (Piece<'a>, Piece<'a>) {
        let k = at - self.first;
        let (xa, xb) = self.x.split_at_mut(k);
        let (va, vb) = self.v.split_at_mut(k);
        let (fa, fb) = self.f.split_at_mut(k);
        let (ma, mb) = self.m.split_at(k);
        let before = Piece {
            first: self.first,
            x: xa,
            v: va,
            f: fa,
            m: ma,
        };
        let after = Piece {
            first: at,
            x: xb,
            v: vb,
            f: fb,
            m: mb,
        };
        (before, after)
    }
}

/// The first non-finite particle and the largest displacement of two runs of the update.
fn either(a: (Option<usize>, f64), b: (Option<usize>, f64)) -> (Option<usize>, f64) {
    let bad = match (a.0, b.0) {
        (Some(p), Some(q)) => Some(p.min(q)),
        (p, q) => p.or(q),
    };
    (bad, a.1.max(b.1))
}

/// The positions and velocities of the first thread's ghosts, as the second hands them over.
type Ghosts<'a> = [(&'a [Vec3], &'a [Vec3]); crate::forces::MAX_GHOST_RUNS];

/// Hands the ghosts updated so far over when dropped, even if the update panics (the first
/// thread waits for them).
struct Handoff<'h, 'a> {
    to: &'h std::sync::OnceLock<Ghosts<'a>>,
    ghosts: Ghosts<'a>,
}

impl Drop for Handoff<'_, '_> {
    fn drop(&mut self) {
        let _ = self.to.set(std::mem::take(&mut self.ghosts));
    }
}

/// The update of `all` particles with two threads that own halves (`forces::owned_halves`):
/// each updates the particles whose forces it summed. The first thread's next force pass
/// reads its ghosts (`SplitRows::ghosts`: the second's particles its pairs reach), lines the
/// other core holds; far apart cores (a round trip of 400 ns) then wait for each in the
/// pass's first rows. So the second thread updates the ghosts first and hands them over, and
/// the first, done with its own particles, reads them while the second updates the rest.
/// The first does that only if the second has started: it does not wait for a task that it
/// may have to run itself. (The cross slots the first writes for the second's particles stay
/// in its cache: it sums them itself, `SplitRows::begun`.)
fn update_owned_halves<R>(
    run: &R,
    all: Piece,
    split: &crate::forces::SplitRows,
) -> (Option<usize>, f64)
where
    R: Fn(usize, &mut [Vec3], &mut [Vec3], &mut [Vec3], &[f64]) -> (Option<usize>, f64) + Sync,
{
    use std::sync::atomic::{AtomicBool, Ordering};
    const RUNS: usize = crate::forces::MAX_GHOST_RUNS;
    let (own, mut rest) = all.cut(split.row);
    let mut ghosts: [Option<Piece>; RUNS] = std::array::from_fn(|_| None);
    let mut gaps: [Option<Piece>; RUNS + 1] = std::array::from_fn(|_| None);
    for (k, &(g0, g1)) in split.ghosts.iter().enumerate() {
        let (gap, from_ghost) = rest.cut(g0 as usize);
        let (ghost, after) = from_ghost.cut(g1 as usize);
        (gaps[k], ghosts[k], rest) = (Some(gap), Some(ghost), after);
    }
    gaps[split.ghosts.len()] = Some(rest);
    let started = AtomicBool::new(false);
    let handed = std::sync::OnceLock::new();
    let first = || {
        let updated = run(own.first, own.x, own.v, own.f, own.m);
        if started.load(Ordering::Acquire) {
            let ghosts: &Ghosts = crate::workers::wait_until(|| handed.get());
            // one read a cache line (two particles are 48 bytes)
            let mut sum = 0.0;
            for (x, v) in ghosts {
                sum += x
                    .iter()
                    .zip(*v)
                    .step_by(2)
                    .map(|(x, v)| x.x + v.x)
                    .sum::<f64>();
            }
            std::hint::black_box(sum);
        }
        updated
    };
    let second = || {
        started.store(true, Ordering::Release);
        let mut hand = Handoff {
            to: &handed,
            ghosts: Default::default(),
        };
        let mut updated = (None, 0.0);
        for (k, g) in ghosts.into_iter().enumerate() {
            if let Some(g) = g {
                updated = either(updated, run(g.first, &mut *g.x, &mut *g.v, g.f, g.m));
                hand.ghosts[k] = (g.x, g.v);
            }
        }
        drop(hand);
        for g in gaps.into_iter().flatten() {
            updated = either(updated, run(g.first, g.x, g.v, g.f, g.m));
        }
        updated
    };
    let (a, b) = rayon::join(first, second);
    either(a, b)
}

fn advance_clock(mut process: ResMut<Process>, params: Res<StepParams>) {
    let dt = params.dt;
    if process
        .phase
        .as_ref()
        .is_some_and(|p| p.name == crate::phases::ProcessPhase::Filling)
    {
        process.filling_time += dt;
    } else {
        process.time += dt;
    }
    process.step += 1;
}

/// The start of the warning that the powder left the bottom punch in a pressed phase.
const LIFTED: &str = "the powder left the bottom punch";

/// Measure the state into the [`Sample`] resource and the particles' [`ParticleStress`].
// a system takes what it reads as parameters (bevy's idiom): one per resource
#[allow(clippy::too_many_arguments)]
fn measure(
    bodies: Res<SolverBodies>,
    contacts: Res<ContactList>,
    walls: Res<Walls>,
    process: Res<Process>,
    material: Res<MaterialRes>,
    info: Res<SpecimenInfo>,
    tally: Res<StepTally>,
    params: Res<StepParams>,
    mut sample: ResMut<Sample>,
    mut q: Query<(&ParticleIndex, &mut ParticleStress)>,
    (expansion, mut clock, materials): (
        Res<crate::thermal::ThermalExpansion>,
        Option<ResMut<crate::phases::PhaseClock>>,
        Res<Materials>,
    ),
) {
    let law = KelvinVoigt::new(&LawContext {
        material: &material.0,
        temperature: process.temperature,
    });
    let s = params.mass_scaling;
    // a mixed powder's wall contacts are listed by the general wall pass
    let mixed = !bodies.material.is_empty();
    let k = if mixed {
        Stiffness::ByMaterial {
            materials: &materials,
            material: &bodies.material,
        }
    } else {
        Stiffness::Uniform(material.0.contact_stiffness)
    };
    let tangential_walls =
        !bodies.t.is_empty() && (mixed || !Friction::at_walls(&material.0).is_none());
    let walls_measured = match &*walls {
        Walls::Die(d) if tangential_walls => WallContacts::Listed(&d.springs.evaluated),
        Walls::Die(d) => WallContacts::Die(&d.geometry, &law),
        Walls::Floor(fl) if tangential_walls => WallContacts::Listed(&fl.springs.evaluated),
        Walls::Floor(_) => WallContacts::Floor(&law),
        Walls::Periodic(_) | Walls::Open => WallContacts::None,
    };
    let res = match &*walls {
        Walls::Periodic(p) => stresses(p, &bodies, &contacts, walls_measured, s, k),
        _ => stresses(&FreeSpace, &bodies, &contacts, walls_measured, s, k),
    };
    // without a die or a box the specimen is the particles that touch another (when some do):
    // a loose particle that left a free compact (none damps it under mass scaling) is not part
    // of it
    let free = matches!(&*walls, Walls::Floor(_) | Walls::Open);
    let body = Some(&res.contact_count[..]).filter(|c| free && c.iter().any(|&n| n > 0));
    let axis = match &*walls {
        Walls::Die(_) => (0.0, 0.0),
        _ => crate::measure::centroid_axis(&bodies, body),
    };
    let extent = crate::measure::Extent::of(&bodies, axis, body);
    let (specimen_height, specimen_diameter) = extent.size();
    let core_density = match &*walls {
        Walls::Periodic(_) => None,
        _ => Some(extent.core_density(&bodies, axis)),
    };
    // in a die, the powder between the punches — or, in a pressed phase where it has left the
    // bottom punch by more than a tenth of the smallest radius (a pair kicked off it by a
    // compressed neck), between its own lowest point and the top punch: a floating specimen does
    // not fill the die below it (a fill's volume is the container's)
    let pressed = process.phase.as_ref().is_some_and(|p| p.name.is_timed());
    let die_span = match &*walls {
        Walls::Die(d) if pressed => {
            let (lo, _) = crate::measure::z_extent(&bodies);
            let lifted = lo > 0.1 * info.radii.0;
            let bottom = if lifted { lo } else { 0.0 };
            Some((d.area() * (d.geometry.top - bottom), lifted))
        }
        _ => None,
    };
    if let (Some((_, true)), Some(clock)) = (die_span, clock.as_mut())
        && process.pressure > 0.0
        && !clock.warnings.iter().any(|w| w.starts_with(LIFTED))
    {
        clock.warnings.push(format!(
            "{LIFTED} at t = {:.3} s (the overlaps of the start are compressed springs that \
             push the powder apart): the density and stresses are taken over the particles' own \
             extent",
            process.time
        ));
    }
    // without a die or a box, the volume of the particles' extent: the cylinder that holds them
    let volume = die_span
        .map(|(v, _)| v)
        .or_else(|| walls.volume())
        .unwrap_or_else(|| {
            let v = std::f64::consts::PI / 4.0
                * specimen_diameter
                * specimen_diameter
                * specimen_height;
            if v > 0.0 { v } else { info.solid_volume }
        });
    // the particles' volume at this temperature (their masses do not change): in a free
    // compact, of the particles within its extent
    let solid = match body {
        Some(_) => extent.solid_volume(&bodies, axis),
        None => expansion.solid_volume(&info.solid_volumes, process.temperature),
    };
    for (idx, mut ps) in &mut q {
        ps.0 = res.particle[idx.0 as usize];
    }
    let stress: Mat3 = res.branch_sum / volume;
    let (punch_stress, bottom_punch_stress, height, wall_traction) = match &*walls {
        Walls::Die(d) => {
            let h = d.geometry.top;
            let side = 2.0 * std::f64::consts::PI * d.geometry.radius * h;
            let area = d.area();
            (
                d.last.top_force / area,
                d.last.bottom_force / area,
                h,
                res.die_force / side,
            )
        }
        _ => (0.0, 0.0, 0.0, 0.0),
    };
    let n = bodies.x.len().max(1) as f64;
    let field_geometry = match &*walls {
        Walls::Die(d) => FieldGeometry::Die {
            radius: d.geometry.radius,
            height: d.geometry.top,
        },
        Walls::Periodic(p) => FieldGeometry::Box { size: p.size },
        Walls::Open | Walls::Floor(_) => FieldGeometry::Compact { axis, extent },
    };
    *sample = Sample {
        time: process.time,
        step: process.step,
        phase: process
            .phase
            .as_ref()
            .map_or(crate::phases::ProcessPhase::Setup, |p| p.name),
        temperature: process.temperature,
        pressure: process.pressure,
        punch_stress,
        height,
        relative_density: solid / volume,
        stress,
        stress_by_particles: res.particle_sum / volume,
        principal_stress: principal_values(&stress),
        coordination: 2.0 * tally.pairs.contacts as f64 / n,
        contacts: tally.pairs.contacts,
        kinetic_energy: kinetic_energy_at(&bodies, s, params.dt),
        rotational_energy: rotational_energy_at(&bodies, s, params.dt),
        elastic_energy: res.elastic_energy,
        wall_traction,
        bottom_punch_stress,
        stress_asymmetry: crate::measure::asymmetry(&stress),
        specimen_height,
        specimen_diameter,
        core_density: core_density.unwrap_or(solid / volume),
        max_relative_overlap: tally
            .pairs
            .max_relative_overlap
            .max(tally.walls.max_relative_overlap),
        fields: fields(field_geometry, info.fields.0, info.fields.1, &bodies, &res),
        extra: Vec::new(),
    };
}

/// Σ V_p of radii, m³.
pub fn solid_volume(r: &[f64]) -> f64 {
    r.iter().map(|&r| sphere_volume(r)).sum()
}
