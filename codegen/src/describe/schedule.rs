//! Statement order for short live ranges: every pure operation moves down
//! to just before the first statement that needs it, operands first.
//!
//! The tracer writes a matrix operation's values all at once (a stage's 32
//! row weights, then their sums, then the products that read them), so in
//! straight-line code hundreds of temporaries are live at a time. A chip
//! with 32 single-precision registers (the Cortex-M4F) spills most of them
//! to the stack and loads them back, and the compilers' schedulers do not
//! undo an order this long. This pass reorders each statement list so that
//! a value is computed where it is first used: the statements that stay
//! put (stores, loops, branches, comments, accumulations, reads of what
//! may change) keep their order, and before each of them come, depth
//! first in operand order, the pure operations it needs that no earlier
//! one needed. A load of a workspace array or a scalar moves too when no
//! statement it would move past writes that array or scalar, and nothing
//! moves past a statement that defines one of its operands again.
//!
//! Every operation reads the same operands as before and nothing it moves
//! past writes them, so every value, and every bit of every answer, is the
//! same; only the order of independent statements changes.

use std::collections::HashMap;

use super::ir::*;
use super::prune::stmt_atoms;

/// Reorder every statement list of `program` (see the module's comment).
pub fn schedule(program: &mut Program) {
    for function in &mut program.functions {
        schedule_body(&mut function.body);
    }
}

/// What a statement reads and may write: a workspace array, a scalar, or
/// a temporary (a temporary defined twice in one list is written twice).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Location {
    Array(ArrayId),
    Scalar(ScalarId),
    Temp(TempId),
}

/// What a statement writes, nested statements included; `None` for a
/// call, which may write anything.
fn writes(s: &Stmt) -> Option<Vec<Location>> {
    let mut out = Vec::new();
    let mut any = false;
    walk(std::slice::from_ref(s), &mut |s| match s {
        Stmt::Store(p, _) => out.push(Location::Array(p.array)),
        Stmt::SetScalar(id, _) => out.push(Location::Scalar(*id)),
        Stmt::Let(t, _) => out.push(Location::Temp(*t)),
        Stmt::Call(_) => any = true,
        _ => {}
    });
    (!any).then_some(out)
}

/// Whether a `Let` may move, and what it reads that may change.
enum Mobility {
    /// Reads only temporaries, constants and parameters.
    Pure,
    /// Reads a workspace array or a scalar: moves unless something writes it
    /// on the way.
    Reads(Location),
    /// Reads an accumulator's current value: stays put.
    Never,
}

fn mobility(op: &Op) -> Mobility {
    match op {
        Op::Load(p) => Mobility::Reads(Location::Array(p.array)),
        Op::LoadScalar(id) => Mobility::Reads(Location::Scalar(*id)),
        Op::LoadAcc(_) => Mobility::Never,
        _ => Mobility::Pure,
    }
}

/// The temporaries a statement reads, nested statements included.
fn reads_temps(s: &Stmt, out: &mut Vec<TempId>) {
    walk(std::slice::from_ref(s), &mut |s| {
        for a in stmt_atoms(s) {
            if let Atom::Temp(t) = a {
                out.push(t);
            }
        }
    });
}

fn schedule_body(body: &mut Vec<Stmt>) {
    for s in body.iter_mut() {
        match s {
            Stmt::For { body, .. }
            | Stmt::Loop { body, .. }
            | Stmt::Repeat { body, .. }
            | Stmt::Block { body, .. } => schedule_body(body),
            Stmt::If {
                then, otherwise, ..
            } => {
                schedule_body(then);
                schedule_body(otherwise);
            }
            _ => {}
        }
    }
    let n = body.len();
    // Where each temporary of this list is defined: the last `let` of one
    // defined twice, so an earlier one has no users here and stays put, and
    // what reads its value cannot pass the next (a write of `Location::Temp`).
    let mut defined: HashMap<TempId, usize> = HashMap::new();
    for (i, s) in body.iter().enumerate() {
        if let Stmt::Let(t, _) = s {
            defined.insert(*t, i);
        }
    }
    let mut users: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut temps = Vec::new();
    for (i, s) in body.iter().enumerate() {
        temps.clear();
        reads_temps(s, &mut temps);
        for t in &temps {
            if let Some(&d) = defined.get(t)
                && d < i
            {
                users[d].push(i);
            }
        }
    }
    // Where each location is written, in order.
    let mut written: HashMap<Location, Vec<usize>> = HashMap::new();
    let mut calls: Vec<usize> = Vec::new();
    for (i, s) in body.iter().enumerate() {
        match writes(s) {
            Some(locations) => {
                for l in locations {
                    written.entry(l).or_default().push(i);
                }
            }
            None => calls.push(i),
        }
    }
    let written_between = |l: Location, from: usize, to: usize| {
        let hit = |positions: &[usize]| {
            let k = positions.partition_point(|&p| p <= from);
            k < positions.len() && positions[k] < to
        };
        hit(&calls) || written.get(&l).is_some_and(|p| hit(p))
    };
    // The statement each one is emitted before (its anchor): itself when it
    // stays put, else the earliest anchor of its users. Users come later,
    // so a backward pass sees every user's anchor first.
    let mut anchor: Vec<usize> = (0..n).collect();
    let mut movable = vec![false; n];
    for i in (0..n).rev() {
        let Stmt::Let(_, op) = &body[i] else {
            continue;
        };
        let location = match mobility(op) {
            Mobility::Never => continue,
            Mobility::Pure => None,
            Mobility::Reads(l) => Some(l),
        };
        let Some(first) = users[i].iter().map(|&u| anchor[u]).min() else {
            continue;
        };
        // Nothing it reads may change on the way: the array or scalar it
        // loads, nor an operand defined again further down.
        let mut operands = Vec::new();
        reads_temps(&body[i], &mut operands);
        if location
            .into_iter()
            .chain(operands.into_iter().map(Location::Temp))
            .any(|l| written_between(l, i, first))
        {
            continue;
        }
        movable[i] = true;
        anchor[i] = first;
    }
    // Emit the anchors in order, each after the movable statements it needs
    // that nothing earlier needed, depth first in operand order.
    let mut emitted = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut operands = Vec::new();
    for a in 0..n {
        if movable[a] {
            continue;
        }
        // (statement, whether its operands are already pushed)
        let mut stack = vec![(a, false)];
        while let Some((i, expanded)) = stack.pop() {
            if emitted[i] {
                // Pushed twice, as the operand of two statements.
                continue;
            }
            if expanded {
                emitted[i] = true;
                order.push(i);
                continue;
            }
            stack.push((i, true));
            operands.clear();
            reads_temps(&body[i], &mut operands);
            // Pushed in reverse so that the first operand comes out first.
            for t in operands.iter().rev() {
                if let Some(&d) = defined.get(t)
                    && d < i
                    && movable[d]
                    && !emitted[d]
                {
                    stack.push((d, false));
                }
            }
        }
    }
    debug_assert_eq!(order.len(), n, "every statement emitted once");
    let mut slots: Vec<Option<Stmt>> = std::mem::take(body).into_iter().map(Some).collect();
    *body = order.into_iter().filter_map(|i| slots[i].take()).collect();
}
