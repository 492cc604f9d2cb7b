//! Sizes of the solver descriptions of the shipped models: flops per Newton
//! iteration and per solve, workspace, divisions, and with `--sections` the
//! flops of one iteration by section (the comment heading each loop or
//! block), which is where the time goes. A few interpreted solves check the
//! descriptions run.
//!
//!     cargo run --release -p fastmpc-codegen --example describe_stats -- --sections

use std::collections::BTreeMap;

use fastmpc_codegen::describe::ir::{Count, Op, Program, Stmt};
use fastmpc_codegen::describe::{self, interp::Machine};
use fastmpc_codegen::spec::problem::Factorization;

/// Flops and divisions of `body` by section, loops multiplied out.
fn tally(
    prog: &Program,
    body: &[Stmt],
    times: usize,
    section: &str,
    out: &mut BTreeMap<String, (usize, usize)>,
) {
    let mut section = section.to_string();
    for s in body {
        match s {
            Stmt::Comment(c) => section = c.chars().take(70).collect(),
            Stmt::Let(_, op) => {
                let e = out.entry(section.clone()).or_default();
                e.0 += times * op.flops();
                e.1 += times * usize::from(matches!(op, Op::Div(..)));
            }
            Stmt::For {
                start, end, body, ..
            } => tally(prog, body, times * (end - start), &section, out),
            Stmt::Repeat { count, body } => {
                let n = match count {
                    Count::Fixed(_) => 1,
                    Count::Iterations { .. } => prog.iterations,
                };
                tally(prog, body, times * n, &section, out)
            }
            Stmt::If {
                then, otherwise, ..
            } => {
                tally(prog, then, times, &section, out);
                tally(prog, otherwise, times, &section, out);
            }
            Stmt::Call(f) => tally(prog, &prog.function(*f).body, times, &section, out),
            Stmt::Block { comment, body } => {
                let c: String = comment.chars().take(70).collect();
                tally(prog, body, times, &c, out)
            }
            _ => {}
        }
    }
}

fn main() {
    let sections = std::env::args().any(|a| a == "--sections");
    let models = ["ardrone_axis", "ardrone_planar", "masses"];
    let factorizations = [Factorization::Schur, Factorization::Riccati];
    for (model, fact) in models
        .iter()
        .flat_map(|m| factorizations.iter().map(move |f| (m, *f)))
    {
        let mut p = fastmpc_codegen::spec::load(format!("generated/models/{model}.toml")).unwrap();
        p.settings.factorization = fact;
        let f = format!("{model} ({})", fact.name());
        let t0 = std::time::Instant::now();
        let prog = describe::describe(&p, Default::default()).expect("describes");
        let el = t0.elapsed();
        let mut per_solve = BTreeMap::new();
        tally(
            &prog,
            &prog.function(prog.layout.solve).body,
            1,
            "",
            &mut per_solve,
        );
        println!(
            "{f}: describe {:?}, flops/iter {}, flops/solve {}, divisions/solve {}, ws bytes {}",
            el,
            prog.flops(prog.layout.iterate),
            prog.flops(prog.layout.solve),
            per_solve.values().map(|v| v.1).sum::<usize>(),
            prog.workspace_bytes()
        );
        if sections {
            let mut per_iteration = BTreeMap::new();
            tally(
                &prog,
                &prog.function(prog.layout.iterate).body,
                1,
                "",
                &mut per_iteration,
            );
            for (section, (flops, _)) in per_iteration {
                println!("  {flops:7}  {section}");
            }
        }
        let mut params = fastmpc_codegen::Params::zeros(&p);
        params.x0[0] = 1.0;
        let pv = describe::interp::param_values(&p, &params);
        let mut m = Machine::new(&prog).expect("a valid description");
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
        }
    }
}
