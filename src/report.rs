//! `NAME.md`: the run report beside the recordings — the resolved pipeline, the per-phase
//! summary, the final state, warnings, the plots and how to replay.

use crate::config::LoadedPipeline;
use crate::run::summary_table;
use crate::sim::{PhasePlan, RunSummary};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Write the report of a run (complete or not) to `dir/NAME.md`.
pub fn write_report(
    dir: &Path,
    loaded: &LoadedPipeline,
    particles: usize,
    plans: &[PhasePlan],
    summary: &RunSummary,
    error: Option<&str>,
    plots: &[PathBuf],
) -> std::io::Result<PathBuf> {
    let p = &loaded.pipeline;
    let mut s = String::new();
    let _ = writeln!(s, "# Run report: {}\n", p.name);
    if !p.description.is_empty() {
        let _ = writeln!(s, "{}\n", p.description);
    }
    match error {
        None => {
            let _ = writeln!(s, "The run completed all {} phases.\n", p.phases.len());
        }
        Some(e) => {
            let _ = writeln!(s, "**The run did not complete:** {e}\n");
        }
    }
    let _ = writeln!(s, "## Resolved run\n");
    let _ = writeln!(s, "- pipeline file: `{}`", loaded.path.display());
    let _ = writeln!(
        s,
        "- particles: {particles}, material {}",
        p.materials_summary()
    );
    let _ = writeln!(s, "- seed: {}\n", p.seed);
    let _ = writeln!(
        s,
        "| phase | time step [s] | critical step [s] | mass scaling | duration [s] | steps |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for plan in plans {
        let _ = writeln!(
            s,
            "| {} | {:.4e} | {:.4e} | {:.1e} | {} | {}{} |",
            plan.name,
            plan.dt,
            plan.critical_dt,
            plan.mass_scaling,
            plan.duration,
            plan.steps,
            if !plan.name.is_timed() {
                " (budget)"
            } else {
                ""
            }
        );
    }
    let _ = writeln!(
        s,
        "\n## Per-phase summary\n\n```text\n{}```\n",
        summary_table(&summary.phases)
    );
    if let Some(last) = summary.samples.last() {
        let _ = writeln!(s, "## Final state\n");
        let _ = writeln!(
            s,
            "- process time {:.1} s ({:.1} min), phase {}",
            last.time,
            last.time / 60.0,
            last.phase
        );
        let _ = writeln!(
            s,
            "- relative density {:.4}, height {:.2} µm",
            last.relative_density,
            last.shown_height() * 1e6
        );
        let _ = writeln!(
            s,
            "- temperature {:.1} °C, applied pressure {:.3} MPa, punch stress {:.3} MPa",
            last.temperature - 273.15,
            last.pressure * 1e-6,
            last.punch_stress * 1e-6
        );
        let _ = writeln!(
            s,
            "- σ_zz {:.3} MPa, σ_rr {:.3} MPa, principal stresses {:.3} / {:.3} / {:.3} MPa",
            last.axial() * 1e-6,
            last.radial() * 1e-6,
            last.principal_stress[0] * 1e-6,
            last.principal_stress[1] * 1e-6,
            last.principal_stress[2] * 1e-6
        );
        let _ = writeln!(
            s,
            "- coordination {:.2}, {} contacts\n",
            last.coordination, last.contacts
        );
    }
    let warnings: Vec<String> = summary
        .phases
        .iter()
        .flat_map(|ph| ph.warnings.iter().map(move |w| format!("{}: {w}", ph.name)))
        .collect();
    let _ = writeln!(s, "## Warnings\n");
    if warnings.is_empty() {
        let _ = writeln!(
            s,
            "None: every phase was quasi-static by the run's criteria.\n"
        );
    } else {
        for w in &warnings {
            let _ = writeln!(s, "- {w}");
        }
        let _ = writeln!(s);
    }
    let pngs: Vec<&PathBuf> = plots
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "png"))
        .collect();
    if !pngs.is_empty() {
        let _ = writeln!(s, "## Plots\n");
        for f in pngs {
            let file = f
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let _ = writeln!(s, "![{file}]({file})\n");
        }
    }
    let _ = writeln!(s, "## Replay\n");
    let n = &p.name;
    if p.record.rerun {
        let _ = writeln!(
            s,
            "- Rerun: `pip install \"rerun-sdk==0.36.3\"`, then `rerun {n}.rrd`"
        );
    }
    if p.record.mcap {
        let _ = writeln!(
            s,
            "- MCAP: open `{n}.mcap` in Foxglove, or `sinterdem inspect {n}.mcap`"
        );
    }
    if p.record.csv {
        let _ = writeln!(s, "- CSV: `{n}.csv` (pandas: `pd.read_csv(\"{n}.csv\")`)");
    }
    let _ = writeln!(
        s,
        "\n## Pipeline (after `--set` overrides)\n\n```ron\n{}\n```",
        loaded.source.trim_end()
    );
    let path = dir.join(format!("{n}.md"));
    std::fs::write(&path, s)?;
    Ok(path)
}
