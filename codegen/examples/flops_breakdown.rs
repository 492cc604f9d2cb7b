use fastmpc_codegen::describe::{self, ir::*};
fn walk(
    p: &Program,
    body: &[Stmt],
    mult: usize,
    last_comment: &mut String,
    out: &mut Vec<(String, usize)>,
) {
    for s in body {
        match s {
            Stmt::Comment(c) => *last_comment = c.clone(),
            Stmt::For {
                start, end, body, ..
            } => {
                let f = flops(body) * (end - start) * mult;
                out.push((format!("{} [{}x]", last_comment, end - start), f));
            }
            Stmt::Block { comment, body } => out.push((comment.clone(), flops(body) * mult)),
            Stmt::Let(_, op) => out.push(("(top)".into(), op.flops() * mult)),
            Stmt::Repeat { body, .. } => walk(p, body, mult, last_comment, out),
            Stmt::If {
                then, otherwise, ..
            } => {
                walk(p, then, mult, last_comment, out);
                walk(p, otherwise, mult, last_comment, out);
            }
            _ => {}
        }
    }
}
fn flops(body: &[Stmt]) -> usize {
    body.iter()
        .map(|s| match s {
            Stmt::Let(_, op) => op.flops(),
            Stmt::For {
                start, end, body, ..
            } => (end - start) * flops(body),
            Stmt::Block { body, .. } | Stmt::Repeat { body, .. } => flops(body),
            Stmt::If {
                then, otherwise, ..
            } => flops(then).max(flops(otherwise)),
            _ => 0,
        })
        .sum()
}
fn main() {
    let f = std::env::args().nth(1).unwrap_or("ardrone_axis".into());
    let p = fastmpc_codegen::load(format!("generated/models/{f}.toml")).unwrap();
    let prog = describe::describe(&p, Default::default()).expect("describes");
    let mut out = Vec::new();
    let mut c = String::new();
    walk(
        &prog,
        &prog.function(prog.layout.iterate).body,
        1,
        &mut c,
        &mut out,
    );
    let mut agg: Vec<(String, usize)> = Vec::new();
    for (k, v) in out {
        if let Some(e) = agg.iter_mut().find(|e| e.0 == k) {
            e.1 += v
        } else {
            agg.push((k, v))
        }
    }
    for (k, v) in agg {
        if v > 0 {
            println!("{v:7} {k}");
        }
    }
}
#[allow(dead_code)]
pub fn count_ops(body: &[Stmt], mult: usize, acc: &mut std::collections::BTreeMap<&'static str, usize>) {
    for s in body {
        match s {
            Stmt::Let(_, op) => { let n = match op { Op::Add(..) => "add", Op::Sub(..) => "sub", Op::Mul(..) => "mul", Op::Div(..) => "div", Op::Neg(_) => "neg", Op::Min(..) | Op::Max(..) => "minmax", Op::Sqrt(_) => "sqrt", Op::Load(_) => "load", Op::LoadParam(_) => "param", Op::LoadScalar(_) => "scalar" }; *acc.entry(n).or_default() += mult; }
            Stmt::Store(..) => *acc.entry("store").or_default() += mult,
            Stmt::For { start, end, body, .. } => count_ops(body, mult * (end - start), acc),
            Stmt::Block { body, .. } | Stmt::Repeat { body, .. } => count_ops(body, mult, acc),
            Stmt::If { then, otherwise, .. } => { count_ops(then, mult, acc); count_ops(otherwise, mult, acc); }
            _ => {}
        }
    }
}
