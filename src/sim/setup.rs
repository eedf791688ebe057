//! The specimen before the run: its particles (generated, read from a packing file or given in
//! the pipeline) and the container they fill, checked against each other.

use crate::config::{Container, FillMethod, LoadedPipeline, Phase, Powder};
use crate::container::{DieState, PunchServo, Walls};
use crate::error::{Error, InputError, locate_field};
use crate::forces::DieGeometry;
use crate::math::Vec3;
use crate::neighbour::PeriodicSpace;
use crate::powder::{
    MixturePart, ParticleInit, Region, random_loose_cloud, rng, sample_mixture, sample_radii,
};
use crate::step::solid_volume;

/// Solid fraction of the random loose cloud a generated powder starts from.
pub const CLOUD_DENSITY: f64 = 0.30;

/// How far a given particle may reach into the die wall or the bottom punch, as a fraction of
/// its radius: a packing written at the end of a phase (`record.packing`) holds the wall
/// overlaps of its contacts, which stay well below this.
pub const WALL_OVERLAP_ALLOWED: f64 = 0.05;

/// The particles and their container, resolved from a pipeline.
#[derive(Debug, Clone)]
pub struct Specimen {
    /// The particles, in the solver's order.
    pub particles: Vec<ParticleInit>,
    /// The container.
    pub walls: Walls,
    /// Σ V_p, m³.
    pub solid_volume: f64,
    /// Σ V_p of each material id, m³.
    pub solid_volumes: Vec<f64>,
    /// Smallest radius, m.
    pub r_min: f64,
    /// Largest radius, m.
    pub r_max: f64,
    /// Mean radius, m.
    pub mean_radius: f64,
    /// The method of the first phase if it is a filling.
    pub filling: Option<FillMethod>,
}

/// An input error on `field` of the pipeline file, located at its line and column.
pub fn field_error(loaded: &LoadedPipeline, field: &str, msg: String) -> InputError {
    let (line, col) = locate_field(&loaded.source, field);
    InputError::new(&loaded.path, line, col, field, msg)
}

/// The region a loose cloud of `radii` (largest first) is placed in: the die up to the height
/// at the cloud's density, a periodic box (enlarged for a contracting fill), or a cube in open
/// space. Refused (a message on `container.size`) when a box is too small for the largest
/// particle.
fn cloud_region(
    container: &Container,
    radii: &[f64],
    filling: Option<FillMethod>,
) -> Result<Region, String> {
    let vs: f64 = solid_volume(radii);
    let region = match container {
        Container::Die { diameter, .. } => {
            let area = std::f64::consts::PI * diameter * diameter / 4.0;
            Region::Cylinder {
                radius: diameter / 2.0,
                z0: 0.0,
                // at least a few of the largest diameters, for tiny counts and wide size ratios
                z1: (vs / (area * CLOUD_DENSITY)).max(3.0 * radii[0]),
            }
        }
        Container::PeriodicBox { size } => {
            let mut l = Vec3::new(size.0, size.1, size.2);
            let phi = vs / (l.x * l.y * l.z);
            if matches!(filling, Some(FillMethod::Contract { .. })) && phi > CLOUD_DENSITY {
                l *= (phi / CLOUD_DENSITY).cbrt();
            }
            Region::PeriodicBox { size: l }
        }
        Container::Open { .. } => Region::Cube {
            side: (vs / CLOUD_DENSITY).cbrt(),
        },
    };
    if let Region::PeriodicBox { size } = region {
        let r_max = radii[0];
        if size.min() < 2.0 * (2.0 * r_max) * 1.2 {
            return Err(format!(
                "the box must be larger than 5 diameters of the largest particle ({:.3e} m)",
                2.0 * r_max
            ));
        }
    }
    Ok(region)
}

/// Build the specimen of a pipeline: the particles and the container, with the checks that
/// need both (a box large enough for the particles, particles inside the die).
pub fn specimen(loaded: &LoadedPipeline) -> Result<Specimen, Error> {
    let p = &loaded.pipeline;
    let field_err = |field: &str, msg: String| field_error(loaded, field, msg);
    let mut g = rng(p.seed);
    let filling = match p.phases.first() {
        Some(Phase::Filling { method, .. }) => Some(*method),
        _ => None,
    };
    let no_room = |placed: usize, count: usize| {
        field_err(
            "powder.count",
            format!(
                "the powder cannot fit the container: only {placed} of {count} particles found \
                 room in a loose cloud (solid fraction {CLOUD_DENSITY}); use a larger container, \
                 fewer particles or Filling(method: Contract(…))"
            ),
        )
    };
    let mut particles: Vec<ParticleInit> = match &p.powder {
        Powder::Powder { count, radius } => {
            let radii = sample_radii(radius, *count, &mut g);
            let region = cloud_region(&p.container, &radii, filling)
                .map_err(|msg| field_err("container.size", msg))?;
            random_loose_cloud(&radii, region, &mut g).map_err(|placed| no_room(placed, *count))?
        }
        Powder::File(file) => {
            let path = if file.is_relative() {
                loaded
                    .path
                    .parent()
                    .unwrap_or(std::path::Path::new("."))
                    .join(file)
            } else {
                file.clone()
            };
            if !path.is_file() {
                return Err(field_err(
                    "powder",
                    format!(
                        "cannot read the packing file {}: no such file",
                        path.display()
                    ),
                )
                .into());
            }
            crate::powder::read_packing_csv(&path)?
        }
        // checked by the pipeline's validation (`config::validate`): not empty, radii positive
        Powder::Particles(rows) => crate::powder::from_rows(rows),
        Powder::Mixture { count, components } => {
            let parts: Vec<MixturePart> = components
                .iter()
                .map(|c| MixturePart {
                    // checked by the validation: the name is one of the materials'
                    material: p
                        .materials()
                        .iter()
                        .position(|m| m.name == c.material)
                        .unwrap_or(0) as u16,
                    radius: &c.radius,
                    volume_fraction: c.volume_fraction,
                })
                .collect();
            let drawn = sample_mixture(&parts, *count, &mut g);
            let radii: Vec<f64> = drawn.iter().map(|d| d.0).collect();
            let region = cloud_region(&p.container, &radii, filling)
                .map_err(|msg| field_err("container.size", msg))?;
            let mut cloud = random_loose_cloud(&radii, region, &mut g)
                .map_err(|placed| no_room(placed, *count))?;
            for (q, d) in cloud.iter_mut().zip(&drawn) {
                q.material = d.1;
            }
            cloud
        }
    };
    if let Some((k, q)) = particles
        .iter()
        .enumerate()
        .find(|(_, q)| q.material as usize >= p.materials().len())
    {
        return Err(field_err(
            "powder",
            format!(
                "particle {k} is of material {}, but the pipeline has {} material(s)",
                q.material,
                p.materials().len()
            ),
        )
        .into());
    }
    if !matches!(p.powder, Powder::Particles(_)) {
        spatial_order(&mut particles);
    }
    let n = particles.len();
    let radii: Vec<f64> = particles.iter().map(|q| q.radius).collect();
    let vs = solid_volume(&radii);
    let mut solid_volumes = vec![0.0; p.materials().len()];
    if let [v] = &mut solid_volumes[..] {
        *v = vs;
    } else {
        for q in &particles {
            solid_volumes[q.material as usize] += solid_volume(&[q.radius]);
        }
    }
    let r_min = radii.iter().cloned().fold(f64::INFINITY, f64::min);
    let r_max = radii.iter().cloned().fold(0.0, f64::max);
    let mean_radius = radii.iter().sum::<f64>() / n as f64;
    // container
    let walls = match &p.container {
        Container::Die { diameter, .. } => {
            let radius = diameter / 2.0;
            for (k, q) in particles.iter().enumerate() {
                let rho = (q.position.x.powi(2) + q.position.y.powi(2)).sqrt();
                if rho + q.radius > radius * (1.0 + 1e-9)
                    || q.position.z - q.radius < -1e-9 * radius
                {
                    return Err(field_err(
                        "powder",
                        format!(
                            "particle {k} at {:?} lies outside the die",
                            q.position.as_slice()
                        ),
                    )
                    .into());
                }
            }
            let top = particles
                .iter()
                .map(|q| q.position.z + q.radius)
                .fold(0.0, f64::max);
            Walls::Die(DieState {
                geometry: DieGeometry {
                    radius,
                    top,
                    top_velocity: 0.0,
                },
                servo: PunchServo::default(),
                last: Default::default(),
                springs: Default::default(),
            })
        }
        Container::PeriodicBox { size } => {
            let mut l = Vec3::new(size.0, size.1, size.2);
            if matches!(filling, Some(FillMethod::Contract { .. })) {
                let phi = vs / (l.x * l.y * l.z);
                if phi > CLOUD_DENSITY {
                    l *= (phi / CLOUD_DENSITY).cbrt();
                }
            }
            if l.min() < 5.0 * r_max {
                return Err(field_err(
                    "container.size",
                    format!(
                        "the box must be larger than 5 radii of the largest particle ({:.3e} m)",
                        r_max
                    ),
                )
                .into());
            }
            for q in particles.iter_mut() {
                for k in 0..3 {
                    q.position[k] = q.position[k].rem_euclid(l[k]);
                }
            }
            Walls::Periodic(PeriodicSpace::new(l))
        }
        Container::Open { floor: false } => Walls::Open,
        Container::Open { floor: true } => Walls::Floor(Default::default()),
    };
    Ok(Specimen {
        particles,
        walls,
        solid_volume: vs,
        solid_volumes,
        r_min,
        r_max,
        mean_radius,
        filling,
    })
}

/// Number generated and file powders in a spatial order (cells of two largest diameters,
/// lexicographic in z, y, x), so that neighbours sit close in memory and the force loop stays in
/// cache; explicit `Particles([…])` keep the order the user gave.
pub fn spatial_order(particles: &mut [ParticleInit]) {
    if particles.len() < 2 {
        return;
    }
    let r_max = particles.iter().map(|q| q.radius).fold(0.0, f64::max);
    let cell = 4.0 * r_max;
    let mut lo = particles[0].position;
    for q in particles.iter() {
        lo = lo.inf(&q.position);
    }
    let key = |q: &ParticleInit| {
        let c = (q.position - lo) / cell;
        (c.z.floor() as i64, c.y.floor() as i64, c.x.floor() as i64)
    };
    particles.sort_by(|a, b| {
        key(a)
            .cmp(&key(b))
            .then(a.position.x.total_cmp(&b.position.x))
    });
}
