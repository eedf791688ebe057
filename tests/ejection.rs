//! Press-and-sinter's ejection: the die wall and the top punch go, the compact stands on the
//! bottom punch as on a plate, at rest; the specimen's extent comes from its particles.

mod common;

/// The CSV rows of the small press-and-sinter pipeline run up to the end of its ejection.
/// `label` names the run's folder (tests run in parallel).
fn pressed_and_ejected(label: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let out = common::run_into(
        label,
        "small_press_and_sinter.ron",
        &[
            "phases=[Filling(method: Pour), Compaction(duration: 20.0, pressure: 30.0e6), \
             Unloading(duration: 10.0, pressure: 0.0), Ejection(duration: 5.0)]",
            "record.plots=false",
        ],
    );
    let report = std::fs::read_to_string(out.join("small_press_and_sinter.md")).unwrap();
    // at rest and unloaded, its kinetic over elastic energy means nothing: no warning of it
    assert!(!report.contains("ejection: not quasi-static"), "{report}");
    let text = std::fs::read_to_string(out.join("small_press_and_sinter.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

#[test]
fn an_ejected_compact_stands_at_rest_on_the_bottom_punch_within_the_die_it_left() {
    let (header, rows) = pressed_and_ejected("ejection");
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let get = |r: &Vec<String>, name: &str| r[col(name)].parse::<f64>().unwrap();
    let pressed = rows
        .iter()
        .rfind(|r| r[col("phase")] == "compaction")
        .unwrap();
    let ejected = rows.last().unwrap();
    assert_eq!(ejected[col("phase")], "ejection");
    // in the die: the particles' extent lies within the die and under the punch
    let (d, h) = (
        get(pressed, "specimen_diameter"),
        get(pressed, "specimen_height"),
    );
    assert!(
        d <= 100e-6 * 1.02 && d > 0.9 * 100e-6,
        "diameter in the die {d:e} m"
    );
    // (the particles overlap the punches by a fraction of a per cent of their radius)
    assert!(
        h <= get(pressed, "height") * 1.01,
        "height {h:e} m under the punch"
    );
    // ejected: no punch, at rest, and it sprang back only a little
    assert_eq!(get(ejected, "punch_stress"), 0.0);
    assert!(get(ejected, "kinetic_energy") <= 1e-6 * get(pressed, "elastic_energy"));
    let d_out = get(ejected, "specimen_diameter");
    assert!(
        d_out >= d && d_out < 1.05 * d,
        "ejected diameter {d_out:e} m, in the die {d:e} m"
    );
    // the density from the particles' own extent
    let rho = get(ejected, "relative_density");
    assert!(
        rho > 0.45 && rho < get(pressed, "relative_density"),
        "density {rho}"
    );
}

#[test]
fn after_the_ejection_the_layers_and_rings_are_the_free_compacts_own() {
    let (header, rows) = pressed_and_ejected("ejection_fields");
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    for r in &rows {
        assert_eq!(r.len(), header.len(), "row at t = {} s", r[0]);
    }
    let ejected = rows.last().unwrap();
    let get = |name: &str| ejected[col(name)].parse::<f64>().unwrap();
    // equal volumes of the compact's cylinder, the same particles as its density: the cells'
    // mean density is the compact's
    let cells = |kind: &str| {
        (0..)
            .map_while(|k| {
                header
                    .iter()
                    .position(|h| *h == format!("{kind}{k}_density"))
            })
            .map(|c| ejected[c].parse::<f64>().unwrap())
            .collect::<Vec<f64>>()
    };
    let rho = get("relative_density");
    for kind in ["layer", "ring"] {
        let d = cells(kind);
        assert!(d.len() > 1, "{kind}s: {d:?}");
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        assert!(
            (mean / rho - 1.0).abs() < 1e-9,
            "{kind}s {d:?}, density {rho}"
        );
    }
    // (the outer ring holds the free surface's roughness, from the outermost particle's reach
    // in: its density is the surface's, lower)
    let layers = cells("layer");
    assert!(
        layers.iter().all(|&x| x > 0.4 && x < 0.75),
        "layers {layers:?}"
    );
}

#[test]
fn a_free_compact_with_damped_viscous_necks_densifies_in_its_core_without_growing() {
    // the small pipeline with the shipped press-and-sinter's contact settings and a thousand
    // times the NiAl diffusivity, so that a 30 s hold sinters measurably
    let out = common::run_into(
        "free_sintering",
        "small_press_and_sinter.ron",
        &[
            "material.plasticity=0.5",
            "material.neck_damping=0.1",
            "material.neck_viscosity=1.0",
            "material.boundary_diffusion=Arrhenius(value: 1.85e-17, at: 1673.15, \
             activation_energy: 3.0e5)",
            "record.plots=false",
        ],
    );
    let text = std::fs::read_to_string(out.join("small_press_and_sinter.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let last = |phase: &str| rows.iter().rfind(|r| r[col("phase")] == phase).unwrap();
    let get = |r: &Vec<&str>, name: &str| r[col(name)].parse::<f64>().unwrap();
    let (ejected, held) = (last("ejection"), last("sintering"));
    let core = (get(ejected, "core_density"), get(held, "core_density"));
    assert!(core.1 > core.0 + 0.01, "core density {core:?}");
    // its extent shrinks (by 2 µm of 100; undamped necks make it grow)
    let d = (
        get(ejected, "specimen_diameter"),
        get(held, "specimen_diameter"),
    );
    assert!(d.1 < d.0 + 0.3e-6, "diameter {d:?} m");
    // quasi-static (undamped necks ring at half the elastic energy)
    assert!(get(held, "kinetic_energy") < 0.1 * get(held, "elastic_energy"));
}
