//! Micro-benchmarks (criterion), one thread: each contact law's force kernel and the neighbour
//! search. Run with `cargo bench --bench kernels`.

use criterion::{Criterion, criterion_group, criterion_main};
use sinterdem::config::Material;
use sinterdem::contact::kelvin_voigt::KelvinVoigt;
use sinterdem::contact::sintering::Sintering;
use sinterdem::contact::{ContactLaw, ContactState, LawContext, PairGeometry};
use sinterdem::math::Vec3;
use sinterdem::neighbour::{ContactList, VerletList};
use std::hint::black_box;

/// The NiAl material of the embedded pipeline (`pipelines/nial_hot_pressing.ron`).
fn material() -> Material {
    sinterdem::config::default_pipeline(&[])
        .expect("the embedded pipeline parses")
        .pipeline
        .materials()[0]
        .clone()
}

fn geometries() -> Vec<PairGeometry> {
    (0..1024)
        .map(|k| PairGeometry {
            overlap: 1e-8 * (1.0 + (k % 97) as f64),
            approach_rate: 1e-7 * ((k % 13) as f64 - 6.0),
            r_star: 4e-6,
            r_min: 7e-6,
            sqrt_reduced_mass: 3.0,
            dt: 1e-3,
        })
        .collect()
}

fn law<L: ContactLaw>(c: &mut Criterion, name: &str) {
    let m = material();
    let l = L::new(&LawContext {
        material: &m,
        temperature: 1673.15,
    });
    let g = geometries();
    let mut states = vec![
        ContactState {
            touching: true,
            ..Default::default()
        };
        g.len()
    ];
    c.bench_function(&format!("{name}: 1024 contacts"), |b| {
        b.iter(|| {
            let mut sum = 0.0;
            for (gk, s) in g.iter().zip(states.iter_mut()) {
                sum += l.normal_force::<true>(black_box(gk), s);
            }
            black_box(sum)
        })
    });
}

/// The 1751-particle benchmark packing of `bench/CASE.md` and its periodic box side, m.
fn dense_1751() -> (Vec<sinterdem::powder::ParticleInit>, f64) {
    // the directory as of this run (cargo sets it), not as of the build
    let path = std::path::PathBuf::from(
        std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_else(|| env!("CARGO_MANIFEST_DIR").into()),
    )
    .join("bench/data/dense_1751.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let side = sinterdem::powder::periodic_side(&text).expect("the packing states its box");
    let p = sinterdem::powder::parse_packing_csv(&text, &path).unwrap();
    (p, side)
}

fn kernels(c: &mut Criterion) {
    law::<KelvinVoigt>(c, "kelvin_voigt");
    law::<Sintering>(c, "sintering");
    // neighbour search on the benchmark packing
    let (p, side) = dense_1751();
    let x: Vec<Vec3> = p.iter().map(|q| q.position).collect();
    let r: Vec<f64> = p.iter().map(|q| q.radius).collect();
    let m: Vec<f64> = r.iter().map(|r| 5910.0 * 4.19 * r * r * r).collect();
    let mut list = ContactList::default();
    c.bench_function("verlet rebuild: 1751 particles, periodic", |b| {
        b.iter(|| {
            let mut v = VerletList::new(2.8e-6);
            v.rebuild(
                black_box(&x),
                &r,
                &m,
                Some(Vec3::repeat(side)),
                &mut list,
                true,
                1,
            );
            black_box(list.pairs.len())
        })
    });
}

/// What a scene skips when it does not need it: the die wall pass (not run in a periodic box)
/// and the measurement pass (stresses, run only in steps that record), each against the pair
/// loop of the same packing.
fn skipped_work(c: &mut Criterion) {
    use sinterdem::forces::{DieGeometry, PairKernel, PairStep, SolverBodies, pair_forces};
    use sinterdem::neighbour::PeriodicSpace;
    let (p, side) = dense_1751();
    let bodies = SolverBodies::from_packing(&p, 5910.0);
    let mut list = ContactList::default();
    let mut verlet = VerletList::new(2.8e-6);
    let l = Vec3::repeat(side);
    verlet.rebuild(&bodies.x, &bodies.r, &bodies.m, Some(l), &mut list, true, 1);
    let m = material();
    let kv = KelvinVoigt::new(&LawContext {
        material: &m,
        temperature: 293.15,
    });
    let sint = Sintering::new(&LawContext {
        material: &m,
        temperature: 1673.15,
    });
    let space = PeriodicSpace::new(l);
    let mut f = vec![Vec3::zeros(); bodies.x.len()];
    // the pair loop under each law with each kernel the machine runs (the sintering law at
    // the hold's temperature and a thermal phase's step)
    fn pair_loop<L: ContactLaw>(
        c: &mut Criterion,
        law: &L,
        dt: f64,
        space: &PeriodicSpace,
        bodies: &SolverBodies,
        f: &mut [Vec3],
        list: &mut ContactList,
    ) {
        let kernels = [PairKernel::Scalar, PairKernel::Avx2, PairKernel::Avx512];
        for kernel in kernels.into_iter().filter(|k| k.runs_here()) {
            let step = PairStep {
                mass_scaling: 1.0,
                dt,
                defer_cross: false,
                kernel,
                history: true,
                threads: 1,
            };
            c.bench_function(
                &format!("pair loop ({}, {kernel:?}): 1751 particles", L::NAME),
                |b| {
                    b.iter(|| {
                        black_box(pair_forces::<L, PeriodicSpace, true>(
                            law, space, bodies, f, list, &step,
                        ))
                    })
                },
            );
        }
    }
    pair_loop(c, &kv, 3e-9, &space, &bodies, &mut f, &mut list);
    pair_loop(c, &sint, 5e-2, &space, &bodies, &mut f, &mut list);
    // the same particles in a die that just holds them: every particle is checked against
    // the three walls
    let die = DieGeometry {
        radius: side,
        top: side,
        top_velocity: 0.0,
    };
    let mut shifted = bodies.clone();
    for x in shifted.x.iter_mut() {
        *x -= Vec3::new(0.5 * side, 0.5 * side, 0.0);
    }
    let mut scratch = Vec::new();
    // every particle visited, then the particles within the
    // Verlet skin of a wall (as a run's pass visits them)
    let all: Vec<u32> = (0..shifted.x.len() as u32).collect();
    c.bench_function("die wall pass: 1751 particles", |b| {
        b.iter(|| {
            black_box(sinterdem::forces::die_wall_forces(
                &die,
                &kv,
                &shifted,
                &all,
                &mut f,
                1.0,
                &mut scratch,
                1,
            ))
        })
    });
    let mut near = Vec::new();
    c.bench_function("listing the particles near a wall: 1751 particles", |b| {
        b.iter(|| {
            sinterdem::forces::list_near_walls(&die, &shifted, 2.8e-6, &mut near);
            black_box(near.len())
        })
    });
    c.bench_function("die wall pass: the particles near a wall", |b| {
        b.iter(|| {
            black_box(sinterdem::forces::die_wall_forces(
                &die,
                &kv,
                &shifted,
                &near,
                &mut f,
                1.0,
                &mut scratch,
                1,
            ))
        })
    });
    c.bench_function(
        "measurement pass (eq. 23-25, fields): 1751 particles",
        |b| {
            b.iter(|| {
                let res = sinterdem::measure::stresses(
                    &space,
                    &bodies,
                    &list,
                    sinterdem::measure::WallContacts::None,
                    1.0,
                    sinterdem::measure::Stiffness::Uniform(1e4),
                );
                black_box(sinterdem::measure::fields(
                    sinterdem::measure::FieldGeometry::Box { size: l },
                    8,
                    4,
                    &bodies,
                    &res,
                ))
            })
        },
    );
}

/// Every benchmark on one thread: each pass is given a thread count of 1 (from
/// `PairBlocks::SPLIT_FROM` particles two would share the force loop and the wall pass).
fn one_thread(c: &mut Criterion) {
    kernels(c);
    skipped_work(c);
}

criterion_group!(benches, one_thread);
criterion_main!(benches);
