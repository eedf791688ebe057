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
fn rows_after_the_ejection_keep_the_header_width_with_the_die_fields_left_empty() {
    let (header, rows) = pressed_and_ejected("ejection_columns");
    let layer = header.iter().position(|h| h == "layer0_axial").unwrap();
    for r in &rows {
        assert_eq!(r.len(), header.len(), "row at t = {} s", r[0]);
    }
    let pressed = rows.iter().rfind(|r| r[2] == "compaction").unwrap();
    assert!(pressed[layer].parse::<f64>().is_ok());
    assert_eq!(rows.last().unwrap()[layer], "");
}
