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
}

struct Ranges {
    pos: usize,
    def: HashMap<TempId, usize>,
    last: HashMap<TempId, usize>,
    /// Open loops: (start position).
    loops: Vec<usize>,
    /// Uses inside a loop of a temporary defined before it: extended at the loop's end.
    pending: Vec<Vec<TempId>>,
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
            }
            match s {
                Stmt::For { body, .. } | Stmt::Repeat { body, .. } => {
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
    };
    r.visit(body);
    let mut defs: Vec<(usize, TempId)> = r.def.iter().map(|(&t, &p)| (p, t)).collect();
    defs.sort();
    let mut of = HashMap::new();
    let mut free: Vec<usize> = Vec::new();
    // (last use, register) of the temporaries holding a register
    let mut active: Vec<(usize, usize)> = Vec::new();
    let mut count = 0;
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
            count - 1
        });
        of.insert(t, reg);
        active.push((r.last[&t], reg));
    }
    Registers { of, count }
}
