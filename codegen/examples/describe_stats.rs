//! Sizes of the solver descriptions of the shipped models: flops per Newton
//! iteration and per solve, workspace, divisions, and with `--sections` the
//! flops of one iteration by section (the comment heading each loop or
//! block), which is where the time goes. A few interpreted solves check the
//! descriptions run.
//!
//!     cargo run --release -p fastmpc-codegen --example describe_stats -- --sections
//!
//! Besides the text it writes every number (the sections always) to
//! `target/measurements/flops-by-section.json`, from which
//! `fastmpc-measure flops-by-section` writes the table of docs/measurements.md.
//! The sections are counted as `Program::flops` counts (element loops
//! multiplied out, the longer branch of a test, a backtracking loop once),
//! so they add up to the iteration's flops; the example fails if they do not.

use std::path::PathBuf;

use fastmpc_codegen::describe::ir::{Operation, Site, Tally};
use fastmpc_codegen::describe::{self, interp::Machine};
use fastmpc_codegen::spec::problem::Factorization;

/// Flops and divisions per section, in the order the sections come.
#[derive(Default, Clone)]
struct Sections(Vec<(String, usize, usize)>);

impl Sections {
    fn add_section(&mut self, section: &str, flops: usize, divisions: usize) {
        match self.0.iter_mut().find(|(s, _, _)| s == section) {
            Some((_, f, d)) => {
                *f += flops;
                *d += divisions;
            }
            None => self.0.push((section.to_string(), flops, divisions)),
        }
    }

    fn divisions(&self) -> usize {
        self.0.iter().map(|s| s.2).sum()
    }
}

/// Flops and divisions by section: the description's own counting walk
/// ([`Program::tally`]), so the sections add up to `Program::flops`.
impl Tally for Sections {
    fn add(&mut self, site: &Site, what: Operation, times: usize) {
        if what.is_flop() {
            let divisions = usize::from(what == Operation::Division);
            self.add_section(&site.section, times * what.flops(), times * divisions);
        }
    }

    fn merge(&mut self, other: &Sections) {
        for (s, f, d) in &other.0 {
            self.add_section(s, *f, *d);
        }
    }

    fn flops(&self) -> usize {
        self.0.iter().map(|s| s.1).sum()
    }
}

/// `target/measurements/` of the target folder this example was built in
/// (`<target>/release/examples/describe_stats`), for `fastmpc-measure`.
fn measurements_dir() -> Result<PathBuf, String> {
    let exe = std::env::current_exe().map_err(|e| format!("where this example is: {e}"))?;
    let target = exe
        .ancestors()
        .nth(3)
        .ok_or_else(|| format!("{} is not in a cargo target folder", exe.display()))?;
    Ok(target.join("measurements"))
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let sections = std::env::args().any(|a| a == "--sections");
    let models = ["ardrone_axis", "ardrone_planar", "masses"];
    let factorizations = [Factorization::Schur, Factorization::Riccati];
    let mut rows = Vec::new();
    for (model, fact) in models
        .iter()
        .flat_map(|m| factorizations.iter().map(move |f| (m, *f)))
    {
        let path = format!("generated/models/{model}.toml");
        let mut p = fastmpc_codegen::spec::load(&path).map_err(|e| e.to_string())?;
        p.settings.factorization = fact;
        let f = format!("{model} ({})", fact.name());
        let t0 = std::time::Instant::now();
        let prog = describe::describe(&p, Default::default()).map_err(|e| format!("{f}: {e}"))?;
        let el = t0.elapsed();
        let per_solve: Sections = prog.tally(prog.layout.solve);
        let per_iteration: Sections = prog.tally(prog.layout.iterate);
        let flops_per_iteration = prog.flops(prog.layout.iterate);
        if per_iteration.flops() != flops_per_iteration {
            return Err(format!(
                "{f}: the sections add up to {} flops, the iteration has {flops_per_iteration}",
                per_iteration.flops()
            ));
        }
        println!(
            "{f}: describe {:?}, flops/iter {flops_per_iteration}, flops/solve {}, divisions/solve {}, ws bytes {}",
            el,
            prog.flops(prog.layout.solve),
            per_solve.divisions(),
            prog.workspace_bytes()
        );
        if sections {
            for (section, flops, _) in &per_iteration.0 {
                println!("  {flops:7}  {section}");
            }
        }
        let mut params = fastmpc_codegen::Params::zeros(&p);
        params.x0[0] = 1.0;
        let pv = describe::interp::param_values(&p, &params);
        let mut m = Machine::new(&prog).map_err(|e| format!("{f}: {e}"))?;
        let mut checks = Vec::new();
        for it in [6, 6, 30] {
            m.run(&prog, prog.layout.solve, &pv, it);
            let s = &m.scalars;
            let l = &prog.layout;
            println!(
                "  it {it}: primal {:.3e} dual {:.3e} start {:.3e} capped {} finite {} du0 {:?}",
                s[l.status_primal.0],
                s[l.status_dual.0],
                s[l.status_start.0],
                s[l.status_capped.0],
                s[l.status_finite.0],
                &m.arrays[l.du.0][0]
            );
            checks.push(serde_json::json!({
                "iterations": it,
                "primal_residual": s[l.status_primal.0],
                "dual_residual": s[l.status_dual.0],
                "finite": s[l.status_finite.0] != 0.0,
            }));
        }
        rows.push(serde_json::json!({
            "model": model,
            "factorization": fact.name(),
            "nx": p.nx(),
            "nu": p.nu(),
            "horizon": p.horizon,
            "iterations": prog.iterations,
            "describe_seconds": el.as_secs_f64(),
            "flops_per_iteration": flops_per_iteration,
            "flops_per_solve": prog.flops(prog.layout.solve),
            "divisions_per_solve": per_solve.divisions(),
            "workspace_bytes": prog.workspace_bytes(),
            "sections": per_iteration.0.iter().map(|(section, flops, divisions)| {
                serde_json::json!({"section": section, "flops": flops, "divisions": divisions})
            }).collect::<Vec<_>>(),
            "interpreted_solves": checks,
        }));
    }
    let dir = measurements_dir()?;
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let file = dir.join("flops-by-section.json");
    let json = serde_json::json!({ "rows": rows });
    std::fs::write(&file, format!("{json:#}\n")).map_err(|e| format!("{}: {e}", file.display()))?;
    eprintln!("describe_stats: wrote {}", file.display());
    Ok(())
}
