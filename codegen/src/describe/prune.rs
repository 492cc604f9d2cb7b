//! Dead-code removal on a traced program: stores into arrays nothing reads,
//! temporaries nothing uses, empty scopes, and arrays left unreferenced.

use std::collections::HashSet;

use super::ir::*;

/// Prune `program` in place.
pub fn prune(program: &mut Program) {
    let l = &program.layout;
    let mut keep: HashSet<ArrayId> = [Some(l.x), Some(l.du), Some(l.nu), l.nu_terminal, l.slack]
        .into_iter()
        .flatten()
        .collect();
    for f in &program.functions {
        walk(&f.body, &mut |s| {
            if let Stmt::Let(_, Op::Load(p)) = s {
                keep.insert(p.array);
            }
        });
    }
    for f in &mut program.functions {
        f.body = retain_stores(std::mem::take(&mut f.body), &keep);
    }
    loop {
        let mut used = HashSet::new();
        for f in &program.functions {
            walk(&f.body, &mut |s| uses(s, &mut used));
        }
        let mut removed = false;
        for f in &mut program.functions {
            f.body = retain_lets(std::mem::take(&mut f.body), &used, &mut removed);
        }
        if !removed {
            break;
        }
    }
    for f in &mut program.functions {
        f.body = drop_empty(std::mem::take(&mut f.body));
    }
    renumber_arrays(program);
}

fn walk_mut(body: &mut [Stmt], f: &mut dyn FnMut(&mut Stmt)) {
    for s in body {
        f(s);
        match s {
            Stmt::For { body, .. }
            | Stmt::Loop { body, .. }
            | Stmt::Repeat { body, .. }
            | Stmt::Block { body, .. } => walk_mut(body, f),
            Stmt::If {
                then, otherwise, ..
            } => {
                walk_mut(then, f);
                walk_mut(otherwise, f);
            }
            _ => {}
        }
    }
}

/// The temporaries a statement reads (not those of nested statements).
pub fn uses(s: &Stmt, used: &mut HashSet<TempId>) {
    for a in stmt_atoms(s) {
        if let Atom::Temp(t) = a {
            used.insert(t);
        }
    }
}

/// The operands a statement reads (not those of nested statements).
pub fn stmt_atoms(s: &Stmt) -> Vec<Atom> {
    match s {
        Stmt::Let(_, op) => op_atoms(op),
        Stmt::Store(_, a) | Stmt::SetScalar(_, a) | Stmt::Acc(_, a) => vec![*a],
        Stmt::Accumulate { value, times, .. } => {
            [Some(*value), *times].into_iter().flatten().collect()
        }
        Stmt::If { cond, .. } => {
            let (Cond::Lt(a, b) | Cond::Le(a, b) | Cond::Gt(a, b)) = cond;
            vec![*a, *b]
        }
        _ => vec![],
    }
}

/// The operands of an op.
pub fn op_atoms(op: &Op) -> Vec<Atom> {
    match op {
        Op::Add(a, b)
        | Op::Sub(a, b)
        | Op::Mul(a, b)
        | Op::Div(a, b)
        | Op::Min(a, b)
        | Op::Max(a, b) => vec![*a, *b],
        Op::Neg(a) | Op::Sqrt(a) => vec![*a],
        Op::MulAdd { a, b, c, .. } => vec![*a, *b, *c],
        Op::Load(_)
        | Op::LoadParam(_)
        | Op::LoadScalar(_)
        | Op::LoadAcc(_)
        | Op::LoadConst { .. } => vec![],
    }
}

fn map_bodies(s: Stmt, f: &mut dyn FnMut(Vec<Stmt>) -> Vec<Stmt>) -> Stmt {
    match s {
        Stmt::For {
            var,
            start,
            end,
            reverse,
            body,
        } => Stmt::For {
            var,
            start,
            end,
            reverse,
            body: f(body),
        },
        Stmt::Loop {
            var,
            start,
            end,
            reverse,
            body,
        } => Stmt::Loop {
            var,
            start,
            end,
            reverse,
            body: f(body),
        },
        Stmt::Repeat { count, body } => Stmt::Repeat {
            count,
            body: f(body),
        },
        Stmt::Block { comment, body } => Stmt::Block {
            comment,
            body: f(body),
        },
        Stmt::If {
            cond,
            then,
            otherwise,
        } => Stmt::If {
            cond,
            then: f(then),
            otherwise: f(otherwise),
        },
        other => other,
    }
}

fn retain_stores(body: Vec<Stmt>, keep: &HashSet<ArrayId>) -> Vec<Stmt> {
    body.into_iter()
        .filter(|s| !matches!(s, Stmt::Store(p, _) if !keep.contains(&p.array)))
        .map(|s| map_bodies(s, &mut |b| retain_stores(b, keep)))
        .collect()
}

fn retain_lets(body: Vec<Stmt>, used: &HashSet<TempId>, removed: &mut bool) -> Vec<Stmt> {
    let mut out = Vec::with_capacity(body.len());
    for s in body {
        if matches!(&s, Stmt::Let(t, _) if !used.contains(t)) {
            *removed = true;
            continue;
        }
        out.push(map_bodies(s, &mut |b| retain_lets(b, used, removed)));
    }
    out
}

fn is_empty(s: &Stmt) -> bool {
    match s {
        Stmt::For { body, .. }
        | Stmt::Loop { body, .. }
        | Stmt::Block { body, .. }
        | Stmt::Repeat { body, .. } => body.iter().all(|x| matches!(x, Stmt::Comment(_))),
        _ => false,
    }
}

fn drop_empty(body: Vec<Stmt>) -> Vec<Stmt> {
    let body: Vec<Stmt> = body
        .into_iter()
        .map(|s| map_bodies(s, &mut drop_empty))
        .collect();
    let mut out: Vec<Stmt> = Vec::with_capacity(body.len());
    for s in body {
        if is_empty(&s) {
            // A loop's heading comment goes with it.
            if matches!(s, Stmt::For { .. } | Stmt::Loop { .. })
                && matches!(out.last(), Some(Stmt::Comment(_)))
            {
                out.pop();
            }
            continue;
        }
        out.push(s);
    }
    out
}

fn renumber_arrays(program: &mut Program) {
    let mut referenced = HashSet::new();
    let l = &program.layout;
    referenced.extend(
        [Some(l.x), Some(l.du), Some(l.nu), l.nu_terminal, l.slack]
            .into_iter()
            .flatten(),
    );
    for f in &program.functions {
        walk(&f.body, &mut |s| match s {
            Stmt::Let(_, Op::Load(p)) | Stmt::Store(p, _) => {
                referenced.insert(p.array);
            }
            _ => {}
        });
    }
    let mut map = vec![None; program.arrays.len()];
    let mut arrays = Vec::new();
    for (i, a) in program.arrays.iter().enumerate() {
        if referenced.contains(&ArrayId(i)) {
            map[i] = Some(ArrayId(arrays.len()));
            arrays.push(a.clone());
        }
    }
    program.arrays = arrays;
    let m = |a: ArrayId| map[a.0].expect("a referenced array");
    for f in &mut program.functions {
        walk_mut(&mut f.body, &mut |s| match s {
            Stmt::Let(_, Op::Load(p)) | Stmt::Store(p, _) => p.array = m(p.array),
            _ => {}
        });
    }
    let l = &mut program.layout;
    l.x = m(l.x);
    l.du = m(l.du);
    l.nu = m(l.nu);
    l.nu_terminal = l.nu_terminal.map(m);
    l.slack = l.slack.map(m);
}
