//! Register allocation for the Rust emitter. One `let` per temporary makes
//! one nested scope each, and rustc's debug info recurses once per scope: a
//! kernel of thousands of temporaries overflows its stack. So temporaries
//! share a few mutable locals (`r0`, `r1`, ...) by linear scan over their
//! live ranges; LLVM turns them back into SSA values, so nothing is lost.

use std::collections::HashMap;

use crate::describe::ir::*;
use crate::describe::prune::uses;

/// Register of each temporary of one function body, and how many there are.
pub struct Registers {
    pub of: HashMap<TempId, usize>,
    pub count: usize,
    /// Per register: whether it is assigned more than once (several
    /// temporaries, or one defined inside a loop), so it must be `mut`.
    pub reassigned: Vec<bool>,
    /// Temporaries alone in their register and defined at the top level of
    /// the body: declared where they are defined (`let r = ...;`), since a
    /// declaration up front would be a needless late initialisation.
    pub inline: std::collections::HashSet<TempId>,
}

struct Ranges {
    pos: usize,
    def: HashMap<TempId, usize>,
    last: HashMap<TempId, usize>,
    /// Open loops: (start position).
    loops: Vec<usize>,
    /// Uses inside a loop of a temporary defined before it: extended at the loop's end.
    pending: Vec<Vec<TempId>>,
    /// Temporaries defined inside a loop.
    in_loop: std::collections::HashSet<TempId>,
    /// Temporaries defined at the top level of the body.
    top: std::collections::HashSet<TempId>,
    depth: usize,
}

impl Ranges {
    fn visit(&mut self, body: &[Stmt]) {
        for s in body {
            self.pos += 1;
            let p = self.pos;
            let mut used = std::collections::HashSet::new();
            uses(s, &mut used);
            for t in used {
                self.last.insert(t, p);
                if let (Some(&d), Some(&ls)) = (self.def.get(&t), self.loops.last())
                    && d < ls
                {
                    self.pending.last_mut().expect("open loop").push(t);
                }
            }
            if let Stmt::Let(t, _) = s {
                self.def.insert(*t, p);
                self.last.entry(*t).or_insert(p);
                if !self.loops.is_empty() {
                    self.in_loop.insert(*t);
                }
                if self.depth == 0 {
                    self.top.insert(*t);
                }
            }
            self.depth += 1;
            match s {
                Stmt::For { body, .. } | Stmt::Loop { body, .. } | Stmt::Repeat { body, .. } => {
                    self.loops.push(p);
                    self.pending.push(Vec::new());
                    self.visit(body);
                    self.loops.pop();
                    let end = self.pos;
                    for t in self.pending.pop().expect("open loop") {
                        self.last.insert(t, end);
                        // Still live across an enclosing loop if defined before it too.
                        if let (Some(&d), Some(&ls)) = (self.def.get(&t), self.loops.last())
                            && d < ls
                        {
                            self.pending.last_mut().expect("open loop").push(t);
                        }
                    }
                }
                Stmt::Block { body, .. } => self.visit(body),
                Stmt::If {
                    then, otherwise, ..
                } => {
                    self.visit(then);
                    self.visit(otherwise);
                }
                _ => {}
            }
            self.depth -= 1;
        }
    }
}

/// Allocate registers for the temporaries of `body`.
pub fn allocate(body: &[Stmt]) -> Registers {
    let mut r = Ranges {
        pos: 0,
        def: HashMap::new(),
        last: HashMap::new(),
        loops: Vec::new(),
        pending: Vec::new(),
        in_loop: std::collections::HashSet::new(),
        top: std::collections::HashSet::new(),
        depth: 0,
    };
    r.visit(body);
    let mut defs: Vec<(usize, TempId)> = r.def.iter().map(|(&t, &p)| (p, t)).collect();
    defs.sort();
    let mut of = HashMap::new();
    let mut free: Vec<usize> = Vec::new();
    // (last use, register) of the temporaries holding a register
    let mut active: Vec<(usize, usize)> = Vec::new();
    let mut count = 0;
    let mut temps_of: Vec<usize> = Vec::new();
    let mut reassigned: Vec<bool> = Vec::new();
    for (p, t) in defs {
        active.retain(|&(last, reg)| {
            if last <= p {
                free.push(reg);
                false
            } else {
                true
            }
        });
        free.sort_unstable_by(|a, b| b.cmp(a));
        let reg = free.pop().unwrap_or_else(|| {
            count += 1;
            temps_of.push(0);
            reassigned.push(false);
            count - 1
        });
        temps_of[reg] += 1;
        reassigned[reg] |= temps_of[reg] > 1 || r.in_loop.contains(&t);
        of.insert(t, reg);
        active.push((r.last[&t], reg));
    }
    let inline = of
        .iter()
        .filter(|(t, reg)| !reassigned[**reg] && r.top.contains(t))
        .map(|(t, _)| *t)
        .collect();
    Registers {
        of,
        count,
        reassigned,
        inline,
    }
}
