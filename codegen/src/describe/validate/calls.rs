//! Calls: only to functions that exist and are not solve, and never in a
//! cycle (an emitted function calling itself would recurse for ever).

use super::invalid;
use crate::describe::ir::*;
use crate::describe::validate::Invalid;

impl Program {
    /// Calls to existing functions other than solve, without a cycle.
    pub(super) fn check_calls(&self) -> Result<(), Invalid> {
        let n = self.functions.len();
        let mut callees = vec![Vec::new(); n];
        for (i, f) in self.functions.iter().enumerate() {
            let mut bad = None;
            walk(&f.body, &mut |s| {
                if let Stmt::Call(g) = s {
                    if g.0 >= n || *g == self.layout.solve {
                        bad = Some(g.0);
                    } else {
                        callees[i].push(g.0);
                    }
                }
            });
            if let Some(g) = bad {
                return invalid(format!(
                    "`{}` calls function {g}: it does not exist or is solve",
                    f.name
                ));
            }
        }
        // Depth-first search for a cycle: 0 unvisited, 1 on the path, 2 done.
        fn visit(f: usize, callees: &[Vec<usize>], state: &mut [u8]) -> bool {
            match state[f] {
                1 => return false,
                2 => return true,
                _ => {}
            }
            state[f] = 1;
            let acyclic = callees[f].iter().all(|&g| visit(g, callees, state));
            state[f] = 2;
            acyclic
        }
        let mut state = vec![0u8; n];
        if !(0..n).all(|f| visit(f, &callees, &mut state)) {
            return invalid("the functions call each other in a cycle".into());
        }
        Ok(())
    }
}
