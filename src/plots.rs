//! Plots of a run, PNG and SVG, drawn with plotters and the DejaVu Sans font shipped in
//! `assets/fonts` (no system font needed): the paper's figures 7 (temperature and pressure),
//! 10 (relative density), 11 (axial stress against the applied pressure) and 12 (principal
//! stresses) for every run, and the stress and density fields of the last sample. Phases are
//! shaded and labelled; axes are in minutes, °C, MPa and µm.

use crate::measure::{FieldCell, Sample};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

static FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

fn register_font() -> Result<(), String> {
    static ONCE: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    ONCE.get_or_init(|| {
        plotters::style::register_font(FAMILY, FontStyle::Normal, FONT)
            .map_err(|_| "the shipped font cannot be read".to_string())
    })
    .clone()
}

/// One curve.
pub struct Series {
    /// Legend text.
    pub label: String,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
    /// Colour.
    pub colour: RGBColor,
}

/// One chart.
#[derive(Default)]
pub struct Chart {
    /// Title.
    pub title: String,
    /// x-axis label with unit.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// The curves.
    pub series: Vec<Series>,
    /// Shaded x intervals with labels (phases).
    pub bands: Vec<(String, f64, f64)>,
    /// Vertical lines at measured x values with their labels; a strong one is drawn dark (the
    /// setting chosen as the default), the others light.
    pub marks: Vec<Mark>,
    /// Each point drawn as a dot too (a few measured points rather than a sampled curve).
    pub dots: bool,
    /// Where the legend goes (lower right when `None`).
    pub legend: Option<SeriesLabelPosition>,
}

/// A vertical line of a [`Chart`] at `x`, labelled at the top.
pub struct Mark {
    /// Label text.
    pub label: String,
    /// Position on the x axis.
    pub x: f64,
    /// Drawn dark and thick (else light).
    pub strong: bool,
}

const COLOURS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];
/// Rows of the strip of phase names above a chart with phases.
const LABEL_ROWS: i32 = 2;

/// The row and left edge (px) of each label `(start, width)`, in order: the first row where it
/// clears the labels before it by 6 px, else the last row, pushed right of its last label.
fn place_labels(labels: &[(i32, i32)]) -> Vec<(usize, i32)> {
    let mut row_end = [i32::MIN / 2; LABEL_ROWS as usize];
    labels
        .iter()
        .map(|&(x, w)| {
            let row = row_end
                .iter()
                .position(|&e| x >= e + 6)
                .unwrap_or(LABEL_ROWS as usize - 1);
            let x = x.max(row_end[row] + 6);
            row_end[row] = x + w;
            (row, x)
        })
        .collect()
}
const BAND_COLOURS: [RGBColor; 2] = [RGBColor(230, 230, 240), RGBColor(245, 245, 250)];

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.05 * hi.abs().max(1.0)
    };
    (lo - pad, hi + pad)
}

/// The place for the legend where the curves pass least: of the four corners, then the middles
/// of the left and right sides and of the top and bottom, a box of 35 % of the width and 30 %
/// of the height each, the one that the fewest curve points (each segment sampled, so that a
/// curve of a few points counts where it runs) and, in the lower places, mark labels fall in.
/// Ties go to the lower right, then the upper right, upper left, lower left.
fn emptiest_corner(
    chart: &Chart,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> SeriesLabelPosition {
    use SeriesLabelPosition::*;
    let (wx, wy) = (0.35 * (x1 - x0), 0.30 * (y1 - y0));
    let mut points = Vec::new();
    for s in &chart.series {
        for w in s.points.windows(2) {
            for k in 0..8 {
                let f = k as f64 / 8.0;
                points.push((
                    w[0].0 + f * (w[1].0 - w[0].0),
                    w[0].1 + f * (w[1].1 - w[0].1),
                ));
            }
        }
        points.extend(s.points.last().copied());
    }
    // x: 0 left, 1 middle, 2 right; y: 0 lower, 1 middle, 2 upper
    let count = |hx: usize, vy: usize| {
        let xs = [x0, 0.5 * (x0 + x1) - 0.5 * wx, x1 - wx][hx];
        let ys = [y0, 0.5 * (y0 + y1) - 0.5 * wy, y1 - wy][vy];
        let inside = |x: f64, y: f64| x >= xs && x <= xs + wx && y >= ys && y <= ys + wy;
        let marks = if vy == 0 {
            chart
                .marks
                .iter()
                .filter(|m| m.x >= xs && m.x <= xs + wx)
                .count()
        } else {
            0
        };
        points.iter().filter(|&&(x, y)| inside(x, y)).count() + marks
    };
    [
        (LowerRight, count(2, 0)),
        (UpperRight, count(2, 2)),
        (UpperLeft, count(0, 2)),
        (LowerLeft, count(0, 0)),
        (MiddleRight, count(2, 1)),
        (MiddleLeft, count(0, 1)),
        (UpperMiddle, count(1, 2)),
        (LowerMiddle, count(1, 0)),
    ]
    .into_iter()
    .min_by_key(|&(_, n)| n)
    .map_or(LowerRight, |(p, _)| p)
}

/// Draw `chart` into `area`.
pub fn draw<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    chart: &Chart,
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let (x0, x1) = range(
        chart
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.0))
            .chain(chart.marks.iter().map(|m| m.x)),
    );
    let (y0, y1) = range(
        chart
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1)),
    );
    let font: TextStyle = (FAMILY, 13).into_font().into();
    let (_, label_h) = area.estimate_text_size("phase", &font).map_err(err)?;
    let row_h = label_h as i32 + 4;
    // the phases' names go in a strip above the plot, in as many rows as keep them apart
    let strip = if chart.bands.is_empty() {
        0
    } else {
        LABEL_ROWS * row_h + 2
    };
    let mut builder = ChartBuilder::on(area);
    builder
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70);
    if strip == 0 {
        builder.caption(&chart.title, (FAMILY, 22));
    } else {
        // the title at the top, the strip of phase names between it and the plot
        let title: TextStyle = (FAMILY, 22).into_font().into();
        let (tw, th) = area.estimate_text_size(&chart.title, &title).map_err(err)?;
        let width = area.dim_in_pixel().0 as i32;
        area.draw(&Text::new(
            chart.title.clone(),
            ((width - tw as i32) / 2, 8),
            title,
        ))
        .map_err(err)?;
        builder.margin_top(16 + th as i32 + strip);
    }
    let mut c = builder.build_cartesian_2d(x0..x1, y0..y1).map_err(err)?;
    // the phases within the x range, clipped to it, with their index (for the alternation)
    let bands = || {
        chart
            .bands
            .iter()
            .enumerate()
            .map(|(k, (name, a, b))| (k, name, a.max(x0), b.min(x1)))
            .filter(|&(_, _, a, b)| b > a)
    };
    for (k, _, a, b) in bands() {
        c.draw_series(std::iter::once(Rectangle::new(
            [(a, y0), (b, y1)],
            BAND_COLOURS[k % 2].filled(),
        )))
        .map_err(err)?;
    }
    c.configure_mesh()
        .x_desc(&chart.x_label)
        .y_desc(&chart.y_label)
        .label_style((FAMILY, 14))
        .axis_desc_style((FAMILY, 16))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(err)?;
    // the marks' labels just above the x axis, centred on their line but kept inside the plot
    let px = c.plotting_area().get_pixel_range().0;
    for m in &chart.marks {
        let style = if m.strong {
            RGBColor(60, 60, 60).stroke_width(2)
        } else {
            RGBColor(150, 150, 150).stroke_width(1)
        };
        c.draw_series(std::iter::once(PathElement::new(
            vec![(m.x, y0), (m.x, y1)],
            style,
        )))
        .map_err(err)?;
        let (w, h) = area.estimate_text_size(&m.label, &font).map_err(err)?;
        let (w, h) = (w as i32, h as i32);
        let at = c.backend_coord(&(m.x, y0)).0;
        let left = (at - w / 2).clamp(px.start + 3, (px.end - w - 3).max(px.start + 3)) - at;
        c.draw_series(std::iter::once(
            EmptyElement::at((m.x, y0))
                + Rectangle::new(
                    [(left - 2, -h - 6), (left + w + 2, -4)],
                    WHITE.mix(0.85).filled(),
                )
                + Text::new(m.label.clone(), (left, -h - 5), font.clone()),
        ))
        .map_err(err)?;
    }
    for s in &chart.series {
        let colour = s.colour;
        c.draw_series(LineSeries::new(
            s.points.iter().copied(),
            colour.stroke_width(2),
        ))
        .map_err(err)?
        .label(&s.label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
        if chart.dots {
            c.draw_series(s.points.iter().map(|&p| Circle::new(p, 4, colour.filled())))
                .map_err(err)?;
        }
    }
    // the phases' names in the strip above the plot, each at its phase's start, in the first
    // row where it clears the names before it (the last row otherwise)
    let base = area.get_base_pixel();
    let top = c.backend_coord(&(x0, y1)).1;
    let mut labels = Vec::new();
    for (_, name, a, _) in bands() {
        let (w, _) = area.estimate_text_size(name, &font).map_err(err)?;
        labels.push((name, c.backend_coord(&(a, y1)).0 + 2, w as i32));
    }
    let spans: Vec<(i32, i32)> = labels.iter().map(|&(_, x, w)| (x, w)).collect();
    for ((name, _, _), (row, x)) in labels.iter().zip(place_labels(&spans)) {
        let y = top - strip + 1 + row as i32 * row_h;
        area.draw(&Text::new(
            (*name).clone(),
            (x - base.0, y - base.1),
            font.clone(),
        ))
        .map_err(err)?;
    }
    if chart.series.len() > 1 {
        c.configure_series_labels()
            .label_font((FAMILY, 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(
                chart
                    .legend
                    .clone()
                    .unwrap_or_else(|| emptiest_corner(chart, (x0, x1), (y0, y1))),
            )
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

/// Write one figure made of `charts` laid out in `grid` (rows, columns) as `stem.png` and
/// `stem.svg`; returns the two paths.
pub fn write_figure(
    stem: &Path,
    charts: &[Chart],
    grid: (usize, usize),
    size: (u32, u32),
) -> Result<Vec<PathBuf>, String> {
    register_font()?;
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    {
        // drawn into memory and encoded here (the png crate, which Rerun also builds): plotters'
        // own file output would compile a second image library
        let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
            root.fill(&WHITE).map_err(|e| e.to_string())?;
            for (area, chart) in root.split_evenly(grid).iter().zip(charts) {
                draw(area, chart)?;
            }
            root.present().map_err(|e| e.to_string())?;
        }
        write_png(&png, size, &rgb)?;
    }
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        for (area, chart) in root.split_evenly(grid).iter().zip(charts) {
            draw(area, chart)?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(vec![png, svg])
}

/// Write 8-bit RGB pixels (`size` = width, height) as a PNG file.
fn write_png(path: &Path, size: (u32, u32), rgb: &[u8]) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let file = std::fs::File::create(path).map_err(|e| err(&e))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), size.0, size.1);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(|e| err(&e))?;
    w.write_image_data(rgb).map_err(|e| err(&e))?;
    w.finish().map_err(|e| err(&e))
}

/// Phase intervals in minutes from the samples (consecutive samples of one phase).
fn phase_bands(samples: &[Sample]) -> Vec<(String, f64, f64)> {
    let mut out: Vec<(String, f64, f64)> = Vec::new();
    for s in samples.iter().filter(|s| s.phase.is_timed()) {
        let t = s.time / 60.0;
        match out.last_mut() {
            Some(last) if last.0 == s.phase.name() => last.2 = t,
            _ => {
                let start = out.last().map_or(0.0, |l| l.2);
                out.push((s.phase.to_string(), start, t));
            }
        }
    }
    out
}

fn series(label: &str, k: usize, samples: &[Sample], f: impl Fn(&Sample) -> f64) -> Series {
    Series {
        label: label.to_string(),
        // the filling phase records one sample, its settled end state at process time 0
        points: samples.iter().map(|s| (s.time / 60.0, f(s))).collect(),
        colour: COLOURS[k],
    }
}

/// Write every plot of a run into `dir` with file stem `name`; returns the written files.
pub fn write_run_plots(dir: &Path, name: &str, samples: &[Sample]) -> Result<Vec<PathBuf>, String> {
    let bands = phase_bands(samples);
    let time = "process time [min]".to_string();
    let mut files = Vec::new();
    let mpa = 1e-6;
    files.extend(write_figure(
        &dir.join(format!("{name}_profile")),
        &[
            Chart {
                title: "Temperature".into(),
                x_label: time.clone(),
                y_label: "temperature [°C]".into(),
                series: vec![series("temperature", 1, samples, |s| {
                    s.temperature - 273.15
                })],
                bands: bands.clone(),
                ..Default::default()
            },
            Chart {
                title: "Applied pressure".into(),
                x_label: time.clone(),
                y_label: "pressure [MPa]".into(),
                series: vec![series("pressure", 0, samples, |s| s.pressure * mpa)],
                bands: bands.clone(),
                ..Default::default()
            },
        ],
        (2, 1),
        (1000, 800),
    )?);
    files.extend(write_figure(
        &dir.join(format!("{name}_density")),
        &[Chart {
            title: "Relative density".into(),
            x_label: time.clone(),
            y_label: "relative density [-]".into(),
            series: vec![
                series("relative density", 2, samples, |s| s.relative_density),
                series("core (0.6 of radius and height)", 0, samples, |s| {
                    s.core_density
                }),
            ],
            bands: bands.clone(),
            ..Default::default()
        }],
        (1, 1),
        (1000, 600),
    )?);
    files.extend(write_figure(
        &dir.join(format!("{name}_axial")),
        &[Chart {
            title: "Axial stress and applied pressure".into(),
            x_label: time.clone(),
            y_label: "compression [MPa]".into(),
            series: vec![
                series("applied pressure", 0, samples, |s| s.pressure * mpa),
                series("−σzz (eq. 25)", 1, samples, |s| -s.axial() * mpa),
                series("−σrr", 2, samples, |s| -s.radial() * mpa),
            ],
            bands: bands.clone(),
            ..Default::default()
        }],
        (1, 1),
        (1000, 600),
    )?);
    files.extend(write_figure(
        &dir.join(format!("{name}_principal")),
        &[Chart {
            title: "Principal stresses".into(),
            x_label: time,
            y_label: "principal stress [MPa]".into(),
            series: (0..3)
                .map(|k| {
                    series(&format!("σ{}", k + 1), k, samples, |s| {
                        s.principal_stress[k] * mpa
                    })
                })
                .collect(),
            bands,
            ..Default::default()
        }],
        (1, 1),
        (1000, 600),
    )?);
    // the fields where the paper's figures look (the end of the sintering hold) and at the
    // end of the run
    let hold_end = samples
        .iter()
        .rposition(|s| s.phase == crate::phases::ProcessPhase::Sintering);
    if let Some(k) = hold_end {
        let at = "at the end of the hold";
        files.extend(field_plots(
            dir,
            &format!("{name}_fields_sintering"),
            &samples[k],
            at,
        )?);
    }
    if let Some(last) = samples.last() {
        files.extend(field_plots(
            dir,
            &format!("{name}_fields"),
            last,
            "at the end",
        )?);
    }
    Ok(files)
}

/// The stress and the density chart of the field `cells`, each cell at `x(k)` µm along the
/// axis named `x_label`.
fn cell_charts(
    (stress_title, density_title): (String, &str),
    x_label: &str,
    cells: &[FieldCell],
    x: impl Fn(usize) -> f64,
) -> [Chart; 2] {
    let series = |label: &str, colour, y: &dyn Fn(&FieldCell) -> f64| Series {
        label: label.into(),
        points: cells
            .iter()
            .enumerate()
            .map(|(k, c)| (x(k), y(c)))
            .collect(),
        colour,
    };
    let mpa = 1e-6;
    [
        Chart {
            title: stress_title,
            x_label: x_label.into(),
            y_label: "stress [MPa]".into(),
            series: vec![
                series("σzz", COLOURS[1], &|c| c.axial() * mpa),
                series("σrr", COLOURS[2], &|c| c.radial() * mpa),
            ],
            bands: vec![],
            ..Default::default()
        },
        Chart {
            title: density_title.into(),
            x_label: x_label.into(),
            y_label: "relative density [-]".into(),
            series: vec![series("density", COLOURS[2], &|c| c.relative_density)],
            bands: vec![],
            ..Default::default()
        },
    ]
}

/// The layer and ring fields of `last` (stresses and density; `when` says which instant, in the
/// title) as `stem.png`/`.svg` in `dir`; nothing without fields.
fn field_plots(dir: &Path, stem: &str, last: &Sample, when: &str) -> Result<Vec<PathBuf>, String> {
    let f = &last.fields;
    if f.layers.is_empty() {
        return Ok(Vec::new());
    }
    // the die's height between the punches, or a free compact's own (its fields are cells of
    // the cylinder of its extent, from its lowest point)
    let h = last.shown_height().max(f64::MIN_POSITIVE);
    let n = f.layers.len() as f64;
    let mut charts = Vec::from(cell_charts(
        (
            format!("Layer stresses {when}, t = {:.1} min", last.time / 60.0),
            "Layer density",
        ),
        "height [µm]",
        &f.layers,
        |k| (k as f64 + 0.5) / n * h * 1e6,
    ));
    if !f.rings.is_empty() {
        // ring k spans r²/R² in [k/n, (k+1)/n]: plot at its mid-area radius
        let n = f.rings.len() as f64;
        let radius = (f.rings[0].volume * n / (std::f64::consts::PI * h)).sqrt();
        charts.extend(cell_charts(
            ("Ring stresses".into(), "Ring density"),
            "radius [µm]",
            &f.rings,
            |k| ((k as f64 + 0.5) / n).sqrt() * radius * 1e6,
        ));
    }
    let rows = charts.len().div_ceil(2);
    write_figure(
        &dir.join(stem),
        &charts,
        (rows, 2),
        (1200, 450 * rows as u32),
    )
}

/// The run's plots as a recorder plugin: it keeps every sample and writes the plots when the
/// run ends (a failure to write them is a warning, never a failed run). The files written are
/// in [`PlotRecorder::files`] afterwards.
pub struct PlotsPlugin {
    /// Output directory.
    pub dir: PathBuf,
    /// Pipeline name (the file stem).
    pub name: String,
}

/// The samples the plots are drawn from, and the files written.
#[derive(bevy_ecs::prelude::Resource, Debug, Clone, Default)]
pub struct PlotRecorder {
    /// Output directory.
    pub dir: PathBuf,
    /// Pipeline name.
    pub name: String,
    /// Every sample so far.
    pub samples: Vec<Sample>,
    /// Files written at the end of the run.
    pub files: Vec<PathBuf>,
}

impl bevy_app::Plugin for PlotsPlugin {
    fn build(&self, app: &mut bevy_app::App) {
        use bevy_ecs::prelude::*;
        app.insert_resource(PlotRecorder {
            dir: self.dir.clone(),
            name: self.name.clone(),
            ..Default::default()
        });
        app.add_systems(
            crate::record::Record,
            plot_tick.in_set(crate::record::RecordSet::Write),
        );
    }
}

fn plot_tick(
    mut rec: bevy_ecs::prelude::ResMut<PlotRecorder>,
    tick: bevy_ecs::prelude::Res<crate::record::RecordTick>,
    sample: bevy_ecs::prelude::Res<Sample>,
) {
    use crate::record::RecordEvent;
    match tick.0 {
        RecordEvent::Sample { .. } => rec.samples.push(sample.clone()),
        RecordEvent::Finished if !rec.samples.is_empty() => {
            match write_run_plots(&rec.dir, &rec.name, &rec.samples) {
                Ok(files) => rec.files = files,
                Err(e) => eprintln!("warning: the plots were not written: {e}"),
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phase_names_of_short_phases_go_to_another_row_and_never_overlap() {
        // compaction and heating a few pixels apart, then three close together
        let spans = [(0, 70), (8, 50), (300, 60), (310, 40), (315, 40)];
        let placed = place_labels(&spans);
        assert_eq!(placed[0], (0, 0));
        assert_eq!(placed[1].0, 1);
        assert_eq!(placed[2].0, 0);
        for a in 0..spans.len() {
            for b in a + 1..spans.len() {
                let ((ra, xa), (rb, xb)) = (placed[a], placed[b]);
                let apart = xa + spans[a].1 <= xb || xb + spans[b].1 <= xa;
                assert!(ra != rb || apart, "{a} and {b} overlap: {placed:?}");
            }
        }
    }
}
