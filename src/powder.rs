//! Powders: radius distributions, random loose clouds, and particles read from files.

use crate::config::{ParticleRow, RadiusDistribution};
use crate::error::InputError;
use crate::math::Vec3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// Largest particle count a pipeline may ask for (memory is estimated before allocation).
pub const MAX_PARTICLES: usize = 20_000_000;

/// Memory a particle needs, bytes, all included (components, solver view, Verlet list with
/// about 7 candidate pairs and their history, measurement buffers): an upper estimate used to
/// refuse a run before allocating it.
pub const BYTES_PER_PARTICLE: f64 = 2048.0;

/// Memory available to this process, bytes (Linux `MemAvailable`), if known.
pub fn available_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// One particle before it enters the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParticleInit {
    /// Position, m.
    pub position: Vec3,
    /// Radius, m.
    pub radius: f64,
    /// Velocity, m/s.
    pub velocity: Vec3,
    /// Angular velocity, rad/s.
    pub angular_velocity: Vec3,
    /// Material id: the index of the particle's material in the pipeline's `materials` (0 with
    /// a single `material`).
    pub material: u16,
}

impl ParticleInit {
    /// A particle at `position` with `radius` and `velocity`, not spinning.
    pub fn moving(position: Vec3, radius: f64, velocity: Vec3) -> Self {
        ParticleInit {
            position,
            radius,
            velocity,
            angular_velocity: Vec3::zeros(),
            material: 0,
        }
    }
}

/// The random generator of a run: ChaCha8 seeded from the pipeline's `seed`.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    // Box–Muller; one of the pair is enough here
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Draw `count` radii (m) from `dist`, sorted from largest to smallest.
pub fn sample_radii(dist: &RadiusDistribution, count: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let truncated =
        |rng: &mut ChaCha8Rng, draw: &dyn Fn(&mut ChaCha8Rng) -> f64, min: f64, max: f64| {
            for _ in 0..1000 {
                let r = draw(rng);
                if r >= min && r <= max {
                    return r;
                }
            }
            // the distribution's mass lies outside [min, max]: fall back to uniform inside it
            min + (max - min) * rng.random::<f64>()
        };
    let mut radii: Vec<f64> = match dist {
        RadiusDistribution::Constant(r) => vec![*r; count],
        RadiusDistribution::Uniform { min, max } => (0..count)
            .map(|_| min + (max - min) * rng.random::<f64>())
            .collect(),
        RadiusDistribution::Normal {
            mean,
            std_dev,
            min,
            max,
        } => (0..count)
            .map(|_| truncated(rng, &|g| mean + std_dev * standard_normal(g), *min, *max))
            .collect(),
        RadiusDistribution::LogNormal {
            median,
            sigma,
            min,
            max,
        } => (0..count)
            .map(|_| {
                truncated(
                    rng,
                    &|g| median * (sigma * standard_normal(g)).exp(),
                    *min,
                    *max,
                )
            })
            .collect(),
        RadiusDistribution::Sieve(classes) => {
            // volume fractions → number fractions ∝ fraction / r³
            let weights: Vec<f64> = classes.iter().map(|(r, f)| f / r.powi(3)).collect();
            let total: f64 = weights.iter().sum();
            (0..count)
                .map(|_| {
                    let mut x = rng.random::<f64>() * total;
                    for (k, w) in weights.iter().enumerate() {
                        if x < *w {
                            return classes[k].0;
                        }
                        x -= w;
                    }
                    classes[classes.len() - 1].0
                })
                .collect()
        }
    };
    radii.sort_by(|a, b| b.total_cmp(a));
    radii
}

/// One component of a mixed powder: its material id, radius distribution and volume fraction.
#[derive(Debug, Clone, Copy)]
pub struct MixturePart<'a> {
    /// Material id.
    pub material: u16,
    /// Radius distribution, m.
    pub radius: &'a RadiusDistribution,
    /// Share of the solid volume (normalised over the parts).
    pub volume_fraction: f64,
}

/// Draw `count` particles of a mixture: each particle joins the part furthest below its share
/// of the volume drawn so far (the smallest `V_c / f_c`, the first part on a tie) and takes a
/// radius from that part's distribution, so every part's volume is its fraction of the whole
/// to within one particle. Returned as `(radius, material)` from the largest radius to the
/// smallest (the order [`random_loose_cloud`] places them in).
pub fn sample_mixture(
    parts: &[MixturePart],
    count: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<(f64, u16)> {
    let total: f64 = parts.iter().map(|p| p.volume_fraction).sum();
    let mut volume = vec![0.0f64; parts.len()];
    let mut out = Vec::with_capacity(count);
    for _ in 0..count {
        let mut pick = 0;
        let mut behind = f64::INFINITY;
        for (c, p) in parts.iter().enumerate() {
            let ratio = volume[c] / (p.volume_fraction / total);
            if ratio < behind {
                (pick, behind) = (c, ratio);
            }
        }
        let r = sample_radii(parts[pick].radius, 1, rng)[0];
        volume[pick] += r * r * r;
        out.push((r, parts[pick].material));
    }
    out.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    out
}

/// Region in which a loose cloud is placed.
#[derive(Debug, Clone, Copy)]
pub enum Region {
    /// Cylinder about the z axis: radius, z from `z0` to `z1` (particle centres kept inside).
    Cylinder { radius: f64, z0: f64, z1: f64 },
    /// Periodic box [0, l): particles may cross faces (minimum image).
    PeriodicBox { size: Vec3 },
    /// Cube of side `side` centred on the origin, no periodicity.
    Cube { side: f64 },
}

/// Random sequential addition of non-overlapping spheres in `region`.
/// Fails (with the number placed) when a sphere finds no place after many attempts.
pub fn random_loose_cloud(
    radii: &[f64],
    region: Region,
    rng: &mut ChaCha8Rng,
) -> Result<Vec<ParticleInit>, usize> {
    let max_cells = crate::neighbour::max_grid_cells(radii.len());
    cloud_with_cells(radii, region, rng, max_cells)
}

/// [`random_loose_cloud`] with a grid of at most `max_cells` cells.
fn cloud_with_cells(
    radii: &[f64],
    region: Region,
    rng: &mut ChaCha8Rng,
    max_cells: f64,
) -> Result<Vec<ParticleInit>, usize> {
    let r_max = radii.iter().cloned().fold(0.0, f64::max);
    let cell = 2.0 * r_max;
    let (lo, hi, periodic) = match region {
        Region::Cylinder { radius, z0, z1 } => (
            Vec3::new(-radius, -radius, z0),
            Vec3::new(radius, radius, z1),
            None,
        ),
        Region::PeriodicBox { size } => (Vec3::zeros(), size, Some(size)),
        Region::Cube { side } => (Vec3::repeat(-side / 2.0), Vec3::repeat(side / 2.0), None),
    };
    let ext = hi - lo;
    if !(ext.iter().all(|e| e.is_finite()) && cell > 0.0 && cell.is_finite()) {
        // a region or a particle no float can describe (a die of zero area, say): nothing is
        // placed
        return Err(0);
    }
    // the grid only finds a candidate's neighbours (the overlap test is exact): cells of at
    // least a diameter, coarser where the region is much larger than the powder (the same
    // cloud either way)
    let dims = crate::neighbour::grid_dims(&ext, cell, max_cells);
    let mut cells: Vec<Vec<u32>> = vec![Vec::new(); dims[0] * dims[1] * dims[2]];
    let cell_of = |p: &Vec3| -> [usize; 3] {
        [0, 1, 2].map(|k| {
            let c = ((p[k] - lo[k]) / ext[k] * dims[k] as f64).floor() as isize;
            c.clamp(0, dims[k] as isize - 1) as usize
        })
    };
    let mut out: Vec<ParticleInit> = Vec::with_capacity(radii.len());
    for (n, &r) in radii.iter().enumerate() {
        let mut placed = false;
        for _ in 0..5000 {
            let u = Vec3::new(
                rng.random::<f64>(),
                rng.random::<f64>(),
                rng.random::<f64>(),
            );
            let p = match region {
                Region::Cylinder { radius, z0, z1 } => {
                    let rr = radius - r;
                    if rr <= 0.0 || z1 - z0 < 2.0 * r {
                        return Err(n);
                    }
                    let rho = rr * u.x.sqrt();
                    let phi = std::f64::consts::TAU * u.y;
                    Vec3::new(
                        rho * phi.cos(),
                        rho * phi.sin(),
                        z0 + r + (z1 - z0 - 2.0 * r) * u.z,
                    )
                }
                Region::PeriodicBox { size } => size.component_mul(&u),
                Region::Cube { side } => (u - Vec3::repeat(0.5)) * (side - 2.0 * r),
            };
            let c = cell_of(&p);
            let mut ok = true;
            'search: for dx in -1isize..=1 {
                for dy in -1isize..=1 {
                    for dz in -1isize..=1 {
                        let mut q = [c[0] as isize + dx, c[1] as isize + dy, c[2] as isize + dz];
                        for k in 0..3 {
                            if q[k] < 0 || q[k] >= dims[k] as isize {
                                if periodic.is_some() {
                                    q[k] = q[k].rem_euclid(dims[k] as isize);
                                } else {
                                    continue;
                                }
                            }
                        }
                        if q.iter().zip(dims).any(|(&a, d)| a < 0 || a >= d as isize) {
                            continue;
                        }
                        let idx =
                            (q[0] as usize * dims[1] + q[1] as usize) * dims[2] + q[2] as usize;
                        for &j in &cells[idx] {
                            let o = &out[j as usize];
                            let mut d = o.position - p;
                            if let Some(l) = periodic {
                                for k in 0..3 {
                                    d[k] -= l[k] * (d[k] / l[k]).round();
                                }
                            }
                            if d.norm_squared() < (o.radius + r).powi(2) {
                                ok = false;
                                break 'search;
                            }
                        }
                    }
                }
            }
            if ok {
                let idx = (c[0] * dims[1] + c[1]) * dims[2] + c[2];
                cells[idx].push(out.len() as u32);
                out.push(ParticleInit::moving(p, r, Vec3::zeros()));
                placed = true;
                break;
            }
        }
        if !placed {
            return Err(n);
        }
    }
    Ok(out)
}

/// Particles given inline in the pipeline.
pub fn from_rows(rows: &[ParticleRow]) -> Vec<ParticleInit> {
    rows.iter()
        .map(|row| match *row {
            ParticleRow::AtRest(x, y, z, r) => {
                ParticleInit::moving(Vec3::new(x, y, z), r, Vec3::zeros())
            }
            ParticleRow::Moving(x, y, z, r, vx, vy, vz) => {
                ParticleInit::moving(Vec3::new(x, y, z), r, Vec3::new(vx, vy, vz))
            }
            ParticleRow::Spinning(x, y, z, r, vx, vy, vz, wx, wy, wz) => ParticleInit {
                position: Vec3::new(x, y, z),
                radius: r,
                velocity: Vec3::new(vx, vy, vz),
                angular_velocity: Vec3::new(wx, wy, wz),
                material: 0,
            },
        })
        .collect()
}

/// Read a packing CSV: a header naming `x,y,z,r` and optionally `vx,vy,vz`, `wx,wy,wz` and
/// `material` (the material id, an index into the pipeline's `materials`; any order), `#` lines
/// are comments, SI units.
pub fn read_packing_csv(path: &Path) -> Result<Vec<ParticleInit>, InputError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        InputError::new(
            path,
            0,
            0,
            "powder",
            format!("cannot read the packing file: {e}"),
        )
    })?;
    parse_packing_csv(&text, path)
}

/// The periodic cube side stated in a packing's first comment line, as the benchmark packings
/// of `bench/CASE.md` write it (`# periodic cube side 0.000175 m, …`), m.
pub fn periodic_side(text: &str) -> Option<f64> {
    let first = text.lines().next()?;
    let rest = first.strip_prefix('#')?.trim();
    let rest = rest.strip_prefix("periodic cube side")?;
    rest.split_whitespace().next()?.parse().ok()
}

/// Parse packing CSV text (see [`read_packing_csv`]); `path` names it in messages.
pub fn parse_packing_csv(text: &str, path: &Path) -> Result<Vec<ParticleInit>, InputError> {
    let mut header: Option<Vec<String>> = None;
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line_no = n + 1;
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let cols: Vec<&str> = t.split(',').map(|c| c.trim()).collect();
        let Some(h) = &header else {
            let names: Vec<String> = cols.iter().map(|c| c.to_ascii_lowercase()).collect();
            for need in ["x", "y", "z", "r"] {
                if !names.iter().any(|c| c == need) {
                    return Err(InputError::new(
                        path,
                        line_no,
                        1,
                        need,
                        format!("the header line must name the columns x,y,z,r (found {t:?})"),
                    ));
                }
            }
            header = Some(names);
            continue;
        };
        if cols.len() != h.len() {
            return Err(InputError::new(
                path,
                line_no,
                1,
                "",
                format!(
                    "expected {} columns as in the header, found {}",
                    h.len(),
                    cols.len()
                ),
            ));
        }
        let mut vals = [0.0f64; 11];
        let names = [
            "x", "y", "z", "r", "vx", "vy", "vz", "wx", "wy", "wz", "material",
        ];
        let mut col_start = 1;
        for (name, cell) in h.iter().zip(&cols) {
            let v: f64 = cell.parse().map_err(|_| {
                InputError::new(
                    path,
                    line_no,
                    col_start,
                    name,
                    format!("{cell:?} is not a number"),
                )
            })?;
            if !v.is_finite() {
                return Err(InputError::new(
                    path,
                    line_no,
                    col_start,
                    name,
                    "must be finite".into(),
                ));
            }
            if let Some(k) = names.iter().position(|x| x == name) {
                vals[k] = v;
            }
            col_start += cell.len() + 1;
        }
        let material = vals[10];
        if material < 0.0 || material.fract() != 0.0 || material > f64::from(u16::MAX) {
            let col = h.iter().position(|c| c == "material").unwrap_or(0);
            let start = 1 + cols[..col].iter().map(|c| c.len() + 1).sum::<usize>();
            return Err(InputError::new(
                path,
                line_no,
                start,
                "material",
                format!("the material id must be a whole number ≥ 0, found {material}"),
            ));
        }
        if vals[3] <= 0.0 {
            return Err(InputError::new(
                path,
                line_no,
                1,
                "r",
                "the radius must be positive".into(),
            ));
        }
        out.push(ParticleInit {
            position: Vec3::new(vals[0], vals[1], vals[2]),
            radius: vals[3],
            velocity: Vec3::new(vals[4], vals[5], vals[6]),
            angular_velocity: Vec3::new(vals[7], vals[8], vals[9]),
            material: material as u16,
        });
    }
    if out.is_empty() {
        return Err(InputError::new(
            path,
            1,
            1,
            "powder",
            "the packing file holds no particles".into(),
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_radii_stay_in_their_bounds_and_are_reproducible() {
        let d = RadiusDistribution::Uniform {
            min: 6e-6,
            max: 10e-6,
        };
        let a = sample_radii(&d, 500, &mut rng(3));
        let b = sample_radii(&d, 500, &mut rng(3));
        assert_eq!(a, b);
        assert!(a.iter().all(|&r| (6e-6..=10e-6).contains(&r)));
        let mean = a.iter().sum::<f64>() / a.len() as f64;
        assert!((mean - 8e-6).abs() < 0.3e-6, "mean {mean}");
    }

    #[test]
    fn sieve_volume_fractions_are_respected() {
        let d = RadiusDistribution::Sieve(vec![(5e-6, 0.5), (10e-6, 0.5)]);
        let r = sample_radii(&d, 20000, &mut rng(1));
        let vol = |x: f64| x.powi(3);
        let big: f64 = r.iter().filter(|&&x| x > 7e-6).map(|&x| vol(x)).sum();
        let all: f64 = r.iter().map(|&x| vol(x)).sum();
        assert!((big / all - 0.5).abs() < 0.03, "{}", big / all);
    }

    #[test]
    fn loose_cloud_has_no_overlaps() {
        let radii = sample_radii(
            &RadiusDistribution::Uniform { min: 1.0, max: 2.0 },
            200,
            &mut rng(2),
        );
        let cloud = random_loose_cloud(
            &radii,
            Region::PeriodicBox {
                size: Vec3::new(30.0, 30.0, 30.0),
            },
            &mut rng(2),
        )
        .unwrap();
        for i in 0..cloud.len() {
            for j in i + 1..cloud.len() {
                let mut d = cloud[j].position - cloud[i].position;
                for k in 0..3 {
                    d[k] -= 30.0 * (d[k] / 30.0).round();
                }
                assert!(d.norm() >= cloud[i].radius + cloud[j].radius);
            }
        }
    }

    #[test]
    fn a_die_far_wider_than_its_powder_places_it_instead_of_panicking_on_a_grid_of_its_size() {
        // a cell list of the region at two diameters a cell would have 5e13 cells
        let radii = vec![1e-5; 10];
        let wide = Region::Cylinder {
            radius: 10.0,
            z0: 0.0,
            z1: 1e-3,
        };
        let cloud = random_loose_cloud(&radii, wide, &mut rng(3)).unwrap();
        assert_eq!(cloud.len(), 10);
        // the same cloud bit for bit as with the grid of two diameters a cell: the grid only
        // finds neighbours (50 spheres in a box of 20³ such cells, capped at 400)
        let boxed = |max_cells: f64| {
            let region = Region::PeriodicBox {
                size: Vec3::repeat(40.0),
            };
            let c = cloud_with_cells(&[1.0; 50], region, &mut rng(4), max_cells).unwrap();
            c.iter()
                .flat_map(|p| p.position.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
                .collect::<Vec<_>>()
        };
        assert_eq!(boxed(400.0), boxed(1e9));
        // and a region no float can describe places nothing
        let flat = Region::Cylinder {
            radius: 1.0,
            z0: 0.0,
            z1: f64::INFINITY,
        };
        assert_eq!(
            random_loose_cloud(&radii, flat, &mut rng(3)).unwrap_err(),
            0
        );
    }

    #[test]
    fn bad_csv_rows_name_line_and_column() {
        let e =
            parse_packing_csv("x,y,z,r\n1,2,3,1\n1,2,oops,1\n", Path::new("p.csv")).unwrap_err();
        assert_eq!((e.line, e.field.as_str()), (3, "z"));
        let e = parse_packing_csv("a,b\n", Path::new("p.csv")).unwrap_err();
        assert_eq!(e.line, 1);
    }
}
