//! Contact detection: a cell list builds a Verlet list of candidate pairs within
//! `r_i + r_j + skin`; it is rebuilt only when some particle has moved more than half the skin
//! since the last build. Pairs are kept sorted by `(i, j)`, so that the force loop sums in an
//! order independent of how the cells were scanned, and contact history carries over a rebuild
//! row by row, without hashing.
//!
//! | file | what |
//! |---|---|
//! | [`space`] | free space and the periodic box (minimum image) |
//! | [`grid`] | the cell grid and its scan for candidate pairs |
//! | [`verlet`] | the Verlet list: the rebuild check and the rebuild |
//! | [`rows`] | the rows of a rebuilt list: sorting, finishing, root reduced masses |
//! | [`contacts`] | the contact list with each pair's history |
//! | [`blocks`] | the force loop's fixed blocks of particles and their cross pairs |

pub mod blocks;
pub mod contacts;
pub mod grid;
pub mod rows;
pub mod space;
pub mod verlet;

pub use blocks::*;
pub use contacts::*;
pub(crate) use grid::*;
use rows::*;
pub use space::*;
pub use verlet::*;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::ContactState;
    use crate::math::Vec3;

    fn brute(x: &[Vec3], r: &[f64], skin: f64, l: Option<Vec3>) -> Vec<(u32, u32)> {
        let mut out = vec![];
        for i in 0..x.len() {
            for j in i + 1..x.len() {
                let d = match l {
                    Some(l) => PeriodicSpace::new(l).delta(&x[i], &x[j]),
                    None => x[j] - x[i],
                };
                if d.norm() < r[i] + r[j] + skin {
                    out.push((i as u32, j as u32));
                }
            }
        }
        out
    }

    #[test]
    fn rows_of_any_length_are_sorted_by_j_as_the_standard_sort_sorts_them() {
        // every permutation of rows up to eight pairs (the networks' sizes), and shuffled rows
        // up to twelve
        let mut seed = 12345u64;
        let mut next = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as u32
        };
        fn permutations(
            k: usize,
            row: &mut Vec<(u32, u32)>,
            check: &mut impl FnMut(&[(u32, u32)]),
        ) {
            if k == row.len() {
                return check(row);
            }
            for m in k..row.len() {
                row.swap(k, m);
                permutations(k + 1, row, check);
                row.swap(k, m);
            }
        }
        let mut check = |row: &[(u32, u32)]| {
            let mut ours = row.to_vec();
            sort_row(&mut ours);
            let mut standard = row.to_vec();
            standard.sort_by_key(|q| q.1);
            assert_eq!(ours, standard, "{row:?}");
        };
        for len in 0..=8 {
            let mut row: Vec<(u32, u32)> = (0..len).map(|k| (7, 8 + 3 * k as u32)).collect();
            permutations(0, &mut row, &mut check);
        }
        for len in 0..=12 {
            for _ in 0..200 {
                let i = next() % 1000;
                let mut js: Vec<u32> = (0..len).map(|_| i + 1 + next() % 5000).collect();
                js.sort_unstable();
                js.dedup();
                let mut row: Vec<(u32, u32)> = js.iter().map(|&j| (i, j)).collect();
                for k in (1..row.len()).rev() {
                    row.swap(k, next() as usize % (k + 1));
                }
                check(&row);
            }
        }
    }

    #[test]
    fn root_reduced_masses_four_at_a_time_are_the_scalar_ones_bitwise() {
        let m: Vec<f64> = (0..97)
            .map(|k| 1e-12 * (1.0 + (k as f64 * 0.37).sin().abs()))
            .collect();
        let pairs: Vec<(u32, u32)> = (0..95u32).flat_map(|i| [(i, i + 1), (i, i + 2)]).collect();
        for len in [0, 1, 3, 4, 5, 8, 11, pairs.len()] {
            let (mut vector, mut scalar) = (vec![0.0; len], vec![0.0; len]);
            root_reduced_masses(
                &pairs[..len],
                &m,
                &mut vector,
                cfg!(target_arch = "x86_64") && std::arch::is_x86_feature_detected!("avx2"),
            );
            root_reduced_masses(&pairs[..len], &m, &mut scalar, false);
            for (p, (&a, &b)) in vector.iter().zip(&scalar).enumerate() {
                let (mi, mj) = (m[pairs[p].0 as usize], m[pairs[p].1 as usize]);
                assert_eq!(a.to_bits(), b.to_bits());
                assert!((b * b - mi * mj / (mi + mj)).abs() < 1e-15 * mi);
            }
        }
    }

    #[test]
    fn a_particle_started_from_the_sum_of_its_first_cross_slots_gets_the_whole_sum_bitwise() {
        use rand::RngExt;
        let mut g = crate::powder::rng(7);
        let counts = [0u32, 3, 1, 4, 0, 2, 5];
        let mut col_start = vec![0u32];
        let mut owner = Vec::new();
        for (p, &c) in counts.iter().enumerate() {
            col_start.push(col_start[p] + c);
            owner.extend(std::iter::repeat_n(p as u32, c as usize));
        }
        let mut draw = || Vec3::from_fn(|_, _| g.random_range(-1.0..1.0) * 1e-3);
        let cross_force: Vec<Vec3> = owner.iter().map(|_| draw()).collect();
        let start: Vec<Vec3> = counts.iter().map(|_| draw()).collect();
        let blocks = PairBlocks {
            col_start: col_start.clone(),
            owner,
            cross_force,
            ..Default::default()
        };
        // each particle's slots summed from zero in slot order, then added to it
        let expected: Vec<Vec3> = (0..counts.len())
            .map(|p| {
                let slots = col_start[p] as usize..col_start[p + 1] as usize;
                if slots.is_empty() {
                    return start[p];
                }
                let sum = blocks.cross_force[slots]
                    .iter()
                    .fold(Vec3::zeros(), |acc, c| acc + c);
                start[p] + sum
            })
            .collect();
        let bits = |v: &[Vec3]| -> Vec<[u64; 3]> {
            v.iter()
                .map(|f| [f.x.to_bits(), f.y.to_bits(), f.z.to_bits()])
                .collect()
        };
        let mut whole = start.clone();
        blocks.add_cross(0, &mut whole);
        assert_eq!(bits(&whole), bits(&expected));
        let cross = crate::forces::SharedForces {
            ptr: blocks.cross_force.as_ptr().cast_mut(),
            len: blocks.cross_force.len(),
        };
        // some of a particle's slots, all of them, one; then particles from 2 on only
        for (first, begun) in [
            (0, vec![(1u32, 2u32), (3, 4), (5, 1), (6, 3)]),
            (2, vec![(2, 1), (6, 5)]),
        ] {
            let mut sums = vec![Vec3::zeros(); begun.len()];
            let mut from_sums = start[first..].to_vec();
            // SAFETY: the array is borrowed, read only, for the whole test
            unsafe {
                blocks.sum_first_slots(cross, &begun, &mut sums);
                blocks.add_cross_begun(cross, first, &mut from_sums, &begun, &sums);
            }
            assert_eq!(bits(&from_sums), bits(&expected[first..]), "from {first}");
        }
    }

    #[test]
    fn force_loop_blocks_are_four_until_they_hold_12500_particles_and_at_most_sixteen() {
        let blocks = |n: usize| n.div_ceil(PairBlocks::size_for(n));
        assert_eq!(blocks(1751), 1);
        assert_eq!(blocks(8191), 1);
        assert_eq!(blocks(10_000), 3); // blocks of 4096
        assert_eq!(blocks(16_384), 4);
        assert_eq!(blocks(50_000), 4);
        assert_eq!(blocks(100_000), 8); // blocks of 12500
        assert_eq!(blocks(200_000), 16);
        assert_eq!(blocks(1_000_000), 16);
        for n in [8192, 9999, 30_001, 77_777, 333_333] {
            let size = PairBlocks::size_for(n);
            assert!(
                (2..=16).contains(&blocks(n)) && size >= PairBlocks::MIN_SIZE,
                "{n}"
            );
        }
    }

    #[test]
    fn cell_list_finds_the_same_pairs_as_brute_force() {
        let mut g = crate::powder::rng(5);
        use rand::RngExt;
        let n = 400;
        // 8 × 6 × 3 cells, then periodic axes of two cells and of one (the half stencil must
        // still visit every pair of cells once)
        for l in [
            // about 15 particles a cell: several groups of four in the vector scan
            Vec3::new(7.0, 7.0, 7.0),
            Vec3::new(20.0, 14.0, 9.0),
            Vec3::new(20.0, 14.0, 5.0),
            Vec3::new(20.0, 4.0, 5.0),
        ] {
            let x: Vec<Vec3> = (0..n)
                .map(|_| {
                    Vec3::new(
                        g.random::<f64>() * l.x,
                        g.random::<f64>() * l.y,
                        g.random::<f64>() * l.z,
                    )
                })
                .collect();
            let r: Vec<f64> = (0..n).map(|_| 0.5 + 0.5 * g.random::<f64>()).collect();
            for periodic in [None, Some(l)] {
                // the vector scan where the machine has it, and the scalar one
                for scalar_scan in [false, true] {
                    let mut v = VerletList::new(0.3);
                    v.scalar_scan = scalar_scan;
                    let mut c = ContactList::default();
                    v.rebuild(
                        &x,
                        &r,
                        &r,
                        periodic,
                        &mut c,
                        true,
                        rayon::current_num_threads(),
                    );
                    assert_eq!(
                        c.pairs,
                        brute(&x, &r, 0.3, periodic),
                        "box {l:?}, periodic: {}, scalar scan: {scalar_scan}",
                        periodic.is_some()
                    );
                }
            }
        }
    }

    #[test]
    fn default_states_are_the_default_state() {
        // below and above the size the allocator takes straight from the system
        for len in [0, 3, 1 << 20] {
            let s = default_states(len);
            assert_eq!(s.len(), len);
            assert!(
                s.iter().all(|s| *s == ContactState::default()),
                "{len} states"
            );
        }
    }

    #[test]
    fn rebuild_keeps_the_history_of_surviving_pairs() {
        let x = vec![
            Vec3::zeros(),
            Vec3::new(1.9, 0.0, 0.0),
            Vec3::new(10.0, 0.0, 0.0),
        ];
        let r = vec![1.0; 3];
        let mut v = VerletList::new(0.2);
        let mut c = ContactList::default();
        v.rebuild(&x, &r, &r, None, &mut c, true, 1);
        assert_eq!(c.pairs, vec![(0, 1)]);
        c.state[0].rest_overlap = 0.05;
        let x2 = vec![
            Vec3::zeros(),
            Vec3::new(1.9, 0.0, 0.0),
            Vec3::new(3.5, 0.0, 0.0),
        ];
        v.rebuild(&x2, &r, &r, None, &mut c, true, 1);
        assert_eq!(c.pairs, vec![(0, 1), (1, 2)]);
        assert_eq!(c.state[0].rest_overlap, 0.05);
        assert_eq!(c.state[1], ContactState::default());
        // without carrying the history every pair starts from the default state
        v.rebuild(&x2, &r, &r, None, &mut c, false, 1);
        assert_eq!(c.pairs, vec![(0, 1), (1, 2)]);
        assert!(c.state.iter().all(|s| *s == ContactState::default()));
    }
}
