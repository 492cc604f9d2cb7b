use fastmpc_codegen::describe::{self, ir::Stmt};
fn block_flops(
    prog: &describe::ir::Program,
    body: &[Stmt],
    mult: usize,
    path: &str,
    out: &mut Vec<(String, usize)>,
) {
    let mut path = path.to_string();
    let base = path.clone();
    for s in body {
        match s {
            Stmt::Comment(c) => {
                path = format!(
                    "{base}/<{}>",
                    c.lines()
                        .next()
                        .unwrap_or("")
                        .chars()
                        .take(60)
                        .collect::<String>()
                )
            }
            Stmt::Let(_, op) => out.push((path.clone(), mult * op.flops())),
            Stmt::For {
                start, end, body, ..
            } => block_flops(prog, body, mult * (end - start), &path, out),
            Stmt::Repeat { body, .. } => block_flops(prog, body, mult, &path, out),
            Stmt::If {
                then, otherwise, ..
            } => {
                block_flops(prog, then, mult, &path, out);
                block_flops(prog, otherwise, mult, &path, out);
            }
            Stmt::Call(f) => {
                let fun = prog.function(*f);
                block_flops(prog, &fun.body, mult, &format!("{path}/{}", fun.name), out)
            }
            Stmt::Block { comment, body } => block_flops(
                prog,
                body,
                mult,
                &format!(
                    "{path}/[{}]",
                    comment
                        .lines()
                        .next()
                        .unwrap_or("")
                        .chars()
                        .take(50)
                        .collect::<String>()
                ),
                out,
            ),
            _ => {}
        }
    }
}
fn main() {
    for f in ["ardrone_axis", "ardrone_planar"] {
        let p = fastmpc_codegen::load(format!("generated/models/{f}.toml")).unwrap();
        let prog = describe::describe(&p, Default::default()).expect("describes");
        let mut out = Vec::new();
        block_flops(
            &prog,
            &prog.function(prog.layout.iterate).body,
            1,
            "",
            &mut out,
        );
        let mut agg: std::collections::BTreeMap<String, usize> = Default::default();
        for (k, v) in out {
            *agg.entry(k).or_default() += v;
        }
        println!("== {f}: {}", prog.flops(prog.layout.iterate));
        for (k, v) in agg {
            println!("{v:8} {k}");
        }
    }
}
