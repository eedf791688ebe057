//! The pair loop's vector kernels (AVX2 and AVX-512, chosen at run time) give bitwise the
//! results of the scalar one: forces, each pair's force, the contacts' history and the
//! tallies, for both laws, in a periodic box and in free space, committing and evaluating; and
//! two threads sharing one block of the force loop, or the blocks split between them, or the
//! die wall pass, give bitwise the results of one.

mod common;

use sinterdem::config::Material;
use sinterdem::contact::kelvin_voigt::KelvinVoigt;
use sinterdem::contact::sintering::Sintering;
use sinterdem::contact::{ContactLaw, LawContext};
use sinterdem::forces::{PairKernel, PairStep, PairTally, SolverBodies, SplitRows, pair_forces};
use sinterdem::math::Vec3;
use sinterdem::neighbour::{ContactList, FreeSpace, PeriodicSpace, Space, VerletList};

/// The tests' NiAl-like material (its RON block from `common`).
fn material() -> Material {
    ron::from_str(&common::material(0.2)).expect("the tests' material block parses")
}

/// The benchmark packing of `n` particles with its Verlet list; every third touching pair has
/// a permanent overlap and every seventh is a bond, so that every branch of the laws is taken.
/// From 8192 particles the force loop cuts the particles into blocks, so that pairs across
/// blocks take their second path (a cross slot).
fn packing(n: usize) -> (SolverBodies, ContactList, f64) {
    let path = common::project(format!("bench/data/dense_{n}.csv"));
    let text = std::fs::read_to_string(&path).unwrap();
    let side = sinterdem::powder::periodic_side(&text).unwrap();
    let p = sinterdem::powder::parse_packing_csv(&text, &path).unwrap();
    let bodies = SolverBodies::from_packing(&p, 5910.0);
    let mut list = ContactList::default();
    VerletList::new(2.8e-6).rebuild(
        &bodies.x,
        &bodies.r,
        &bodies.m,
        Some(Vec3::repeat(side)),
        &mut list,
        true,
        1,
    );
    for (k, s) in list.state.iter_mut().enumerate() {
        if k % 2 == 0 {
            s.touching = true;
            s.prev_overlap = 1e-8;
            if k % 3 == 0 {
                s.rest_overlap = 2e-8;
            }
            if k % 7 == 0 {
                s.bonded = true;
            }
        }
    }
    (bodies, list, side)
}

fn run<L: ContactLaw, S: Space, const COMMIT: bool>(
    law: &L,
    space: &S,
    n: usize,
    kernel: PairKernel,
    history: bool,
) -> (Vec<Vec3>, ContactList, PairTally) {
    run_split::<L, S, COMMIT>(law, space, n, kernel, history, SplitRows::default().share)
}

/// [`run`], with `share` of the pairs for the first of two threads that split a single block.
fn run_split<L: ContactLaw, S: Space, const COMMIT: bool>(
    law: &L,
    space: &S,
    n: usize,
    kernel: PairKernel,
    history: bool,
    share: f64,
) -> (Vec<Vec3>, ContactList, PairTally) {
    let (bodies, mut list, _) = packing(n);
    list.blocks.split.share = share;
    let mut f = vec![Vec3::zeros(); bodies.x.len()];
    let step = PairStep {
        mass_scaling: 3.0,
        dt: 1e-6,
        defer_cross: false,
        kernel,
        history,
        // the pool the test runs in
        threads: rayon::current_num_threads(),
    };
    let tally = pair_forces::<L, S, COMMIT>(law, space, &bodies, &mut f, &mut list, &step);
    (f, list, tally)
}

fn bits(v: &[Vec3]) -> Vec<[u64; 3]> {
    v.iter()
        .map(|a| [a.x.to_bits(), a.y.to_bits(), a.z.to_bits()])
        .collect()
}

/// Both kernels on the same packing; `history: false` runs them without the contacts' history
/// (every contact seen in the default state, nothing written to it).
fn agree<L: ContactLaw, S: Space, const COMMIT: bool>(
    law: &L,
    space: &S,
    n: usize,
    what: &str,
    history: bool,
) {
    let vectors: Vec<PairKernel> = [PairKernel::Avx2, PairKernel::Avx512]
        .into_iter()
        .filter(|k| k.runs_here())
        .collect();
    let kernels = if vectors.is_empty() {
        eprintln!("{what}: this machine has no vector kernel; only the scalar one runs");
        vec![PairKernel::Scalar]
    } else {
        vectors
    };
    for vector in kernels {
        agree_with::<L, S, COMMIT>(
            law,
            space,
            n,
            &format!("{what}, {vector:?}"),
            history,
            vector,
        );
    }
}

/// [`agree`] for one vector kernel.
fn agree_with<L: ContactLaw, S: Space, const COMMIT: bool>(
    law: &L,
    space: &S,
    n: usize,
    what: &str,
    history: bool,
    vector: PairKernel,
) {
    let a = run::<L, S, COMMIT>(law, space, n, PairKernel::Scalar, history);
    let b = run::<L, S, COMMIT>(law, space, n, vector, history);
    same(n, what, history, a, b);
}

/// The two passes `a` and `b` over the packing of `n` particles gave bitwise the same forces,
/// pair forces, history and tallies.
fn same(
    n: usize,
    what: &str,
    history: bool,
    (fa, la, ta): (Vec<Vec3>, ContactList, PairTally),
    (fb, lb, tb): (Vec<Vec3>, ContactList, PairTally),
) {
    if !history {
        let before = packing(n).1.state;
        assert!(
            la.state == before && lb.state == before,
            "{what}: the history is left as it was"
        );
    }
    assert!(
        ta.contacts > 1000,
        "{what}: a dense packing ({} contacts)",
        ta.contacts
    );
    assert_eq!(ta.contacts, tb.contacts, "{what}: contacts");
    if n >= 2048 {
        assert!(
            !la.blocks.cross_force.is_empty() && !lb.blocks.cross_force.is_empty(),
            "{what}: pairs across blocks"
        );
    }
    assert_eq!(
        ta.max_relative_overlap.to_bits(),
        tb.max_relative_overlap.to_bits(),
        "{what}: largest overlap"
    );
    let (ba, bb) = (bits(&fa), bits(&fb));
    for p in 0..ba.len() {
        assert_eq!(ba[p], bb[p], "{what}: force on particle {p}");
    }
    for k in 0..la.pairs.len() {
        assert_eq!(
            la.force[k].to_bits(),
            lb.force[k].to_bits(),
            "{what}: normal force of pair {k}"
        );
        let (sa, sb) = (la.state[k], lb.state[k]);
        assert!(
            sa.prev_overlap.to_bits() == sb.prev_overlap.to_bits()
                && sa.rest_overlap.to_bits() == sb.rest_overlap.to_bits()
                && sa.bonded == sb.bonded
                && sa.touching == sb.touching,
            "{what}: history of pair {k}: {sa:?} vs {sb:?}"
        );
    }
}

fn laws(temperature: f64) -> (KelvinVoigt, Sintering) {
    let m = material();
    let ctx = LawContext {
        material: &m,
        temperature,
    };
    (KelvinVoigt::new(&ctx), Sintering::new(&ctx))
}

#[test]
fn vector_and_scalar_pair_loops_agree_bitwise() {
    let (kv, sint) = laws(1673.15);
    let periodic = |n| PeriodicSpace::new(Vec3::repeat(packing(n).2));
    let p1751 = periodic(1751);
    agree::<_, _, true>(&kv, &p1751, 1751, "compaction, periodic, committing", true);
    agree::<_, _, false>(&kv, &p1751, 1751, "compaction, periodic, evaluating", true);
    agree::<_, _, true>(
        &kv,
        &FreeSpace,
        1751,
        "compaction, free space, committing",
        true,
    );
    agree::<_, _, true>(&sint, &p1751, 1751, "sintering, periodic, committing", true);
    agree::<_, _, false>(
        &sint,
        &FreeSpace,
        1751,
        "sintering, free space, evaluating",
        true,
    );
    let p10000 = periodic(10000);
    agree::<_, _, true>(&kv, &p10000, 10000, "compaction, blocks, committing", true);
    agree::<_, _, true>(&sint, &p10000, 10000, "sintering, blocks, committing", true);
    let what = "compaction, blocks, committing without history";
    agree::<_, _, true>(&kv, &p10000, 10000, what, false);
    let what = "compaction, periodic, evaluating without history";
    agree::<_, _, false>(&kv, &p1751, 1751, what, false);
}

/// [`run_split`] of the packing of `n` particles on a pool of `threads` workers.
fn run_on<L: ContactLaw, S: Space + Sync, const COMMIT: bool>(
    threads: usize,
    law: &L,
    space: &S,
    n: usize,
    kernel: PairKernel,
    share: f64,
) -> (Vec<Vec3>, ContactList, PairTally) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| run_split::<L, S, COMMIT>(law, space, n, kernel, true, share))
}

/// One thread against two on the packing of `n` particles, the first of two threads taking
/// each of `shares` of the pairs (the split moves with the tasks' times; any split gives the
/// same result): `check` looks at the one- and two-thread lists, then every result must be
/// the same bits, and the first three shares must split at increasing rows.
fn splits_agree<L: ContactLaw, S: Space + Sync, const COMMIT: bool>(
    (law, space): (&L, &S),
    n: usize,
    shares: &[f64],
    what: &str,
    check: impl Fn(&str, f64, &ContactList, &ContactList),
) {
    for kernel in PairKernel::available() {
        let mut rows = Vec::new();
        for &share in shares {
            let one = run_on::<L, S, COMMIT>(1, law, space, n, kernel, share);
            let two = run_on::<L, S, COMMIT>(2, law, space, n, kernel, share);
            let what = format!("{what}, {kernel:?}, split at {share} of the pairs");
            check(&what, share, &one.1, &two.1);
            rows.push(two.1.blocks.split.row);
            same(n, &what, true, one, two);
        }
        assert!(rows[0] < rows[1] && rows[1] < rows[2], "splits at {rows:?}");
    }
}

/// [`splits_agree`] on the 1751-particle packing, whose force loop is one block: two threads
/// share its pairs (`PairBlocks::SPLIT_FROM`), split at a fifth, half and four fifths of the
/// pairs.
fn split_agrees<L: ContactLaw, S: Space + Sync, const COMMIT: bool>(
    law: &L,
    space: &S,
    what: &str,
) {
    let check = |what: &str, _: f64, one: &ContactList, two: &ContactList| {
        assert!(
            one.blocks.pair_force.is_empty() && two.blocks.pair_force.len() >= two.pairs.len(),
            "{what}: two threads split the block, one does not"
        );
        assert!(
            !two.blocks.split.crossing.is_empty(),
            "{what}: pairs cross the split"
        );
    };
    splits_agree::<L, S, COMMIT>((law, space), 1751, &[0.2, 0.5, 0.8], what, check);
}

#[test]
fn two_threads_sharing_one_block_give_the_one_thread_forces_bitwise() {
    let (kv, sint) = laws(1673.15);
    let periodic = PeriodicSpace::new(Vec3::repeat(packing(1751).2));
    split_agrees::<_, _, true>(&kv, &periodic, "compaction, periodic, committing");
    split_agrees::<_, _, false>(&kv, &FreeSpace, "compaction, free space, evaluating");
    split_agrees::<_, _, false>(&sint, &periodic, "sintering, periodic, evaluating");
    split_agrees::<_, _, true>(&sint, &FreeSpace, "sintering, free space, committing");
}

/// One thread against two on the 10000-particle packing, whose force loop has three blocks: each
/// thread keeps the particles on its side of the split, which falls inside a block (shared
/// between them) at a fifth, half and four fifths of the pairs and in the middle of the last
/// block's, or on a block's first row; each thread adds its particles' cross slots, the second
/// those written by the first last.
fn owned_halves_agree<L: ContactLaw, S: Space + Sync, const COMMIT: bool>(
    law: &L,
    space: &S,
    what: &str,
) {
    let mut list = packing(10000).1;
    list.index_blocks(10000, false);
    let size = list.blocks.size;
    // the target pair is the first of block 1's first row, which holds pairs
    let first = list.row_start[size] as f64;
    assert!(list.row_start[size + 1] as f64 > first);
    let on_boundary = (first + 0.5) / list.pairs.len() as f64;
    // the middle of the last block's pairs
    let total = list.pairs.len() as f64;
    assert_eq!(10000usize.div_ceil(size), 3, "three blocks");
    let in_last = (list.row_start[2 * size] as f64 + total) / 2.0 / total;
    let check = |what: &str, share: f64, one: &ContactList, two: &ContactList| {
        let split = &two.blocks.split;
        assert!(
            !one.blocks.split.built && split.built,
            "{what}: two threads split the rows, one does not"
        );
        assert!(!two.blocks.pending, "{what}: the cross slots are added");
        let last_block = split.row >= (two.row_start.len() - 2) / size * size;
        assert_eq!(
            last_block,
            share == in_last,
            "{what}: only the split at {in_last} falls in the last block"
        );
        if last_block {
            assert!(
                two.blocks.pair_force.len() >= two.pairs.len() - two.row_start[split.row] as usize,
                "{what}: the second task keeps its part's pair forces"
            );
        }
        if share == on_boundary {
            assert_eq!(split.row, size, "{what}: the split on a block's first row");
            assert!(split.crossing.is_empty(), "{what}: nothing crosses inside");
        } else {
            assert!(
                !split.row.is_multiple_of(size),
                "{what}: the split inside a block"
            );
            assert!(!split.crossing.is_empty(), "{what}: pairs cross the split");
        }
        assert!(!split.dependent.is_empty(), "{what}: slots cross the split");
    };
    // in the last block the second task has no block after the split block to compute first,
    // so it keeps its part's pair forces while the first computes
    let shares = [0.2, 0.5, 0.8, in_last, on_boundary];
    splits_agree::<L, S, COMMIT>((law, space), 10000, &shares, what, check);
}

#[test]
fn two_threads_owning_halves_of_the_blocks_give_the_one_thread_forces_bitwise() {
    let (kv, sint) = laws(1673.15);
    let periodic = PeriodicSpace::new(Vec3::repeat(packing(10000).2));
    owned_halves_agree::<_, _, true>(&kv, &periodic, "compaction, periodic, committing");
    owned_halves_agree::<_, _, false>(&kv, &FreeSpace, "compaction, free space, evaluating");
    owned_halves_agree::<_, _, true>(&sint, &periodic, "sintering, periodic, committing");
}

/// `n` rows, row i with up to `i mod 4` pairs `(i, j)`, j = min(i + 1 + (7k + i) mod 40, n − 1)
/// for k < i mod 4 (those with j > i, without repeats), sorted by j; and their row index.
fn rows_of(n: usize) -> (Vec<(u32, u32)>, Vec<u32>) {
    let (mut pairs, mut start) = (Vec::new(), vec![0u32]);
    for i in 0..n {
        let mut row: Vec<u32> = (0..(i % 4) as u32)
            .map(|k| (i as u32 + 1 + (k * 7 + i as u32) % 40).min(n as u32 - 1))
            .filter(|&j| j > i as u32)
            .collect();
        row.sort_unstable();
        row.dedup();
        pairs.extend(row.into_iter().map(|j| (i as u32, j)));
        start.push(pairs.len() as u32);
    }
    (pairs, start)
}

#[test]
fn the_crossing_pairs_of_a_split_are_the_first_rows_pairs_reaching_past_it_in_pair_order() {
    let (pairs, start) = rows_of(400);
    let mut split = SplitRows::default();
    split.build(&pairs, &start, 400);
    let row = split.row;
    let done = start[row] as usize;
    assert!(
        done <= pairs.len() / 2 && start[row + 1] as usize > pairs.len() / 2,
        "the split row {row} holds the middle pair"
    );
    let expected: Vec<u32> = (0..done as u32)
        .filter(|&p| pairs[p as usize].1 as usize >= row)
        .collect();
    assert!(expected.len() > 10, "the rows reach past the split");
    assert_eq!(split.crossing, expected);
    assert!(
        split.dependent.is_empty() && split.cross_before == 0,
        "one block"
    );
}

#[test]
fn a_split_inside_a_block_crosses_within_it_and_lists_the_particles_its_first_rows_reach() {
    // blocks of 96 rows; rows reach up to 40 ahead, so pairs cross the split inside its block
    // and leave the block for the next
    let (pairs, start) = rows_of(1000);
    let size = 96;
    let mut split = SplitRows::default();
    split.share = 0.37;
    split.build(&pairs, &start, size);
    let row = split.row;
    let (lo, hi) = (row / size * size, (row / size * size + size) as u32);
    assert!(
        !row.is_multiple_of(size),
        "the split row {row} inside a block"
    );
    let before = |p: usize| (lo..row).contains(&(pairs[p].0 as usize));
    let crossing: Vec<u32> = (0..pairs.len())
        .filter(|&p| before(p) && (row as u32..hi).contains(&pairs[p].1))
        .map(|p| p as u32)
        .collect();
    assert!(
        crossing.len() > 10,
        "pairs cross the split inside the block"
    );
    assert_eq!(split.crossing, crossing);
    let leaving = (0..pairs.len())
        .filter(|&p| before(p) && pairs[p].1 >= hi)
        .count();
    assert!(leaving > 0, "pairs of the split block leave it");
    assert_eq!(split.cross_before, leaving);
    // brute force: particles from the split on with a slot of a pair from a row before it
    let slotted: std::collections::BTreeSet<u32> = pairs
        .iter()
        .filter(|&&(i, j)| {
            let end = (i as usize / size + 1) * size;
            (i as usize) < row && j as usize >= end.max(row)
        })
        .map(|&(_, j)| j)
        .collect();
    assert!(!slotted.is_empty());
    let runs = &split.dependent;
    assert!(runs[0].0 >= row as u32, "runs from the split on");
    assert_runs_cover(runs, &slotted, "slotted particle");
    // the first task's ghosts: every particle from the split on that a row before it pairs
    // with, in at most `MAX_GHOST_RUNS` runs that begin and end with one
    let ghosts: std::collections::BTreeSet<u32> = pairs
        .iter()
        .filter(|&&(i, j)| (i as usize) < row && j as usize >= row)
        .map(|&(_, j)| j)
        .collect();
    assert!(ghosts.is_superset(&slotted) && ghosts.len() > slotted.len());
    let runs = &split.ghosts;
    assert!(runs.len() <= sinterdem::forces::MAX_GHOST_RUNS, "{runs:?}");
    assert_runs_cover(runs, &ghosts, "ghost");
}

/// `runs` are in increasing order, apart, not empty, hold every particle of `set`, and each
/// begins and ends with one of them (a `what`).
fn assert_runs_cover(runs: &[(u32, u32)], set: &std::collections::BTreeSet<u32>, what: &str) {
    assert!(
        !runs.is_empty()
            && runs.windows(2).all(|w| w[0].1 < w[1].0)
            && runs.iter().all(|r| r.0 < r.1),
        "runs in order, apart: {runs:?}"
    );
    for &j in set {
        assert!(
            runs.iter().any(|r| (r.0..r.1).contains(&j)),
            "{what} {j} in a run"
        );
    }
    for r in runs {
        assert!(
            set.contains(&r.0) && set.contains(&(r.1 - 1)),
            "run {r:?} begins and ends with a {what}"
        );
    }
}

#[test]
fn the_split_moves_to_where_both_threads_compute_equally_long() {
    let (pairs, start) = rows_of(3000);
    let mut split = SplitRows::default();
    split.build(&pairs, &start, 3000);
    // the first task's pairs cost twice the second's: both take as long at a third
    let unit = std::time::Duration::from_nanos(10);
    for _ in 0..40 * 64 {
        let first = start[split.row];
        let second = pairs.len() as u32 - first;
        split.timed(unit * 2 * first, unit * second, &pairs, &start);
        let done = start[split.row] as usize;
        assert!(
            split
                .crossing
                .iter()
                .all(|&p| (p as usize) < done && pairs[p as usize].1 as usize >= split.row),
            "the crossing pairs follow the split"
        );
    }
    assert!(
        (split.share - 1.0 / 3.0).abs() < 0.01,
        "share {} (a third)",
        split.share
    );
    let taken = start[split.row] as f64 / pairs.len() as f64;
    assert!(
        (taken - 1.0 / 3.0).abs() < 0.01,
        "the split row holds {taken} of the pairs"
    );
}

#[test]
fn two_threads_sharing_the_die_wall_pass_give_the_one_thread_forces_and_sums_bitwise() {
    let (kv, _) = laws(1673.15);
    let (mut bodies, _, side) = packing(1751);
    // the box's particles in a die of its width: many touch the cylinder and both punches
    for x in bodies.x.iter_mut() {
        *x -= Vec3::new(0.5 * side, 0.5 * side, 0.0);
    }
    let die = sinterdem::forces::DieGeometry {
        radius: 0.5 * side,
        top: side,
        top_velocity: -1e-3,
    };
    let pass = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut f: Vec<Vec3> = (0..bodies.x.len())
                .map(|i| Vec3::new(1e-3 * i as f64, -2e-3, 0.5))
                .collect();
            let mut scratch = vec![];
            // the particles near a wall, split unevenly between the halves
            let mut near = vec![];
            sinterdem::forces::list_near_walls(&die, &bodies, 2.8e-6, &mut near);
            let t = sinterdem::forces::die_wall_forces(
                &die,
                &kv,
                &bodies,
                &near,
                &mut f,
                3.0,
                &mut scratch,
                rayon::current_num_threads(),
            );
            (f, t, scratch.len())
        })
    };
    let (f1, t1, used1) = pass(1);
    let (f2, t2, used2) = pass(2);
    assert!(
        used1 == 0 && used2 == 1751,
        "two threads share the pass, one does not"
    );
    assert!(
        t1.contacts > 300 && t1.top_contacts > 10 && t1.top_force > 0.0 && t1.bottom_force > 0.0,
        "a pass with contacts on every wall: {t1:?}"
    );
    assert_eq!(t1.contacts, t2.contacts);
    assert_eq!(t1.top_contacts, t2.top_contacts);
    for (a, b, what) in [
        (t1.top_force, t2.top_force, "top punch force"),
        (t1.bottom_force, t2.bottom_force, "bottom punch force"),
        (t1.die_force, t2.die_force, "die wall force"),
        (
            t1.max_relative_overlap,
            t2.max_relative_overlap,
            "largest overlap",
        ),
    ] {
        assert_eq!(a.to_bits(), b.to_bits(), "{what}: {a} against {b}");
    }
    assert!(bits(&f1) == bits(&f2), "the particles' forces differ");
}

#[test]
fn another_kernel_replaces_avx2_only_when_it_times_clearly_faster() {
    use PairKernel::*;
    let pick = |t: &[(PairKernel, f64)]| PairKernel::preferred(t);
    assert_eq!(pick(&[(Scalar, 1.0), (Avx2, 1.05), (Avx512, 0.98)]), Avx2);
    assert_eq!(pick(&[(Scalar, 1.0), (Avx2, 1.2), (Avx512, 0.95)]), Avx512);
    assert_eq!(pick(&[(Scalar, 1.0), (Avx2, 2.0)]), Scalar);
    assert_eq!(pick(&[(Scalar, 1.0), (Avx2, 1.1)]), Avx2);
    assert_eq!(pick(&[(Scalar, 0.0)]), Scalar, "a machine with one kernel");
    assert_eq!(pick(&[]), Scalar);
}

#[test]
fn the_force_loop_takes_the_measured_fastest_kernel_unless_one_is_forced() {
    let fastest = PairKernel::preferred(&PairKernel::time_kernels());
    assert!(PairKernel::available().contains(&fastest), "{fastest:?}");
    let measured: Vec<PairKernel> = PairKernel::time_kernels().iter().map(|t| t.0).collect();
    assert_eq!(
        measured,
        PairKernel::available(),
        "every kernel that runs is timed"
    );
    for k in PairKernel::ALL {
        assert_eq!(PairKernel::from_name(k.name()), Some(k));
    }
    assert_eq!(PairKernel::from_name("avx9"), None);
    let forced = sinterdem::params::Execution {
        kernel: Some(PairKernel::Scalar),
        threads: None,
    };
    assert_eq!(forced.kernel(), PairKernel::Scalar);
    assert_eq!(
        sinterdem::params::Execution::default().kernel(),
        PairKernel::preferred(PairKernel::timed())
    );
    assert!(PairKernel::runnable(PairKernel::Scalar).is_ok());
    let timed: Vec<PairKernel> = PairKernel::timed().iter().map(|t| t.0).collect();
    if timed.len() > 1 {
        assert_eq!(timed, PairKernel::available());
        assert!(
            PairKernel::timed()
                .iter()
                .all(|t| t.1 > 0.0 && t.1.is_finite())
        );
    }
}

/// The law of `contact/mod.rs`'s "Adding a law", defined here, outside every kernel file.
#[derive(Debug, Clone, Copy)]
struct LinearSpring {
    stiffness: f64,
}

impl ContactLaw for LinearSpring {
    const NAME: &'static str = "linear_spring";
    const HISTORY: bool = false;
    fn new(ctx: &LawContext) -> Self {
        LinearSpring {
            stiffness: ctx.material.contact_stiffness,
        }
    }
    fn normal_force<const COMMIT: bool>(
        &self,
        g: &sinterdem::contact::PairGeometry,
        s: &mut sinterdem::contact::ContactState,
    ) -> f64 {
        if COMMIT {
            s.prev_overlap = g.overlap;
            s.touching = true;
        }
        self.stiffness * g.overlap.max(0.0)
    }
}

#[test]
fn a_law_defined_outside_the_kernel_files_runs_in_the_force_loop() {
    let law = LinearSpring { stiffness: 1e5 };
    let (bodies, list, side) = packing(1751);
    let space = PeriodicSpace::new(Vec3::repeat(side));
    // f_i = −Σ_j k u n_ij over the touching pairs, summed here pair by pair
    let mut expected = vec![Vec3::zeros(); bodies.x.len()];
    let mut touching = 0;
    for &(i, j) in &list.pairs {
        let (i, j) = (i as usize, j as usize);
        let d = space.delta(&bodies.x[i], &bodies.x[j]);
        let u = bodies.r[i] + bodies.r[j] - d.norm();
        if u > 0.0 {
            let f = d / d.norm() * (law.stiffness * u);
            expected[i] -= f;
            expected[j] += f;
            touching += 1;
        }
    }
    assert!(touching > 1000, "{touching}");
    let scale = expected.iter().map(|f| f.norm()).fold(0.0, f64::max);
    let mut first: Option<Vec<Vec3>> = None;
    for kernel in PairKernel::available() {
        let (f, _, tally) = run::<LinearSpring, _, true>(&law, &space, 1751, kernel, false);
        assert_eq!(tally.contacts, touching, "{kernel:?}");
        for (a, b) in f.iter().zip(&expected) {
            assert!(
                (a - b).norm() <= 1e-12 * scale,
                "{kernel:?}: {a} against {b}"
            );
        }
        // every kernel runs it on the scalar path: the same bits
        match &first {
            None => first = Some(f),
            Some(g) => assert_eq!(bits(&f), bits(g), "{kernel:?}"),
        }
    }
}
