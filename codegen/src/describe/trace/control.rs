//! The nesting of statements: scopes, stage loops, repeats, conditionals,
//! calls and out-of-line functions. Each scope is a frame; closing one (or a
//! call) forgets what the outer scope loaded, since it may have changed.

use super::{Frame, Stage, Sym, Tracer};
use crate::describe::ir::*;

impl Tracer {
    pub(super) fn open(&mut self) {
        self.frames.push(Frame::default());
    }

    pub(super) fn close(&mut self) -> Vec<Stmt> {
        let f = self.frames.pop().expect("an open frame");
        // What the inner frame stored may change what the outer one loaded.
        let outer = self.frame();
        outer.loads.clear();
        outer.scalars.clear();
        f.stmts
    }

    /// A scope for temporaries with a heading comment.
    pub fn block<R>(&mut self, comment: impl Into<String>, f: impl FnOnce(&mut Tracer) -> R) -> R {
        self.open();
        let r = f(self);
        let body = self.close();
        if !body.is_empty() {
            self.push(Stmt::Block {
                comment: comment.into(),
                body,
            });
        }
        r
    }

    /// `for k in start..end` (or reversed): `f` traces the body once with the
    /// symbolic stage `k`; an empty range emits nothing, one stage is traced
    /// concretely (no loop).
    pub fn for_stages(
        &mut self,
        comment: impl Into<String>,
        start: usize,
        end: usize,
        reverse: bool,
        mut f: impl FnMut(&mut Tracer, Stage),
    ) {
        if end <= start {
            return;
        }
        let comment = comment.into();
        if end - start == 1 {
            self.block(comment, |t| f(t, Stage::Fixed(start)));
            return;
        }
        let var = LoopId(self.next_loop);
        self.next_loop += 1;
        self.loops.insert(var, (start, end));
        self.open();
        f(
            self,
            Stage::Loop {
                var,
                start,
                end,
                shift: 0,
            },
        );
        let body = self.close();
        self.push(Stmt::Comment(comment));
        self.push(Stmt::For {
            var,
            start,
            end,
            reverse,
            body,
        });
    }

    pub fn repeat(&mut self, count: Count, f: impl FnOnce(&mut Tracer)) {
        self.open();
        f(self);
        let body = self.close();
        self.push(Stmt::Repeat { count, body });
    }

    pub fn if_then(
        &mut self,
        cond: impl FnOnce(&mut Tracer) -> (Sym, CondKind, Sym),
        then: impl FnOnce(&mut Tracer),
        otherwise: impl FnOnce(&mut Tracer),
    ) {
        let (a, k, b) = cond(self);
        let cond = k.with(a.atom(), b.atom());
        self.open();
        then(self);
        let then = self.close();
        self.open();
        otherwise(self);
        let otherwise = self.close();
        self.push(Stmt::If {
            cond,
            then,
            otherwise,
        });
    }

    /// `if !(q > 0) { flag = 0 }` in place (NaN clears it too).
    pub fn clear_unless_positive(&mut self, q: Sym, flag: ScalarId) {
        self.clear_unless(q, CondKind::Gt, Sym::ZERO, flag);
    }

    /// `if !(a op b) { flag = 0 }` in place: a check that only clears a
    /// scalar flag, so what the scope has loaded stays valid (no new scope).
    pub fn clear_unless(&mut self, a: Sym, op: CondKind, b: Sym, flag: ScalarId) {
        self.push(Stmt::If {
            cond: op.with(a.atom(), b.atom()),
            then: Vec::new(),
            otherwise: vec![Stmt::SetScalar(flag, Atom::Num(0.0))],
        });
        self.frame().scalars.remove(&flag);
    }

    pub fn break_loop(&mut self) {
        self.push(Stmt::Break);
    }

    pub fn call(&mut self, f: FunctionId) {
        self.push(Stmt::Call(f));
        let fr = self.frame();
        fr.loads.clear();
        fr.scalars.clear();
    }

    /// Trace `f` as the body of a private function of its own and call it
    /// here: what it computes goes through the workspace, as after any call.
    /// For a compiler, whose time grows faster than a function's length.
    pub fn out_of_line(&mut self, doc: String, f: impl FnOnce(&mut Tracer)) {
        assert!(self.elements.is_empty(), "not inside an element loop");
        let saved = std::mem::replace(&mut self.frames, vec![Frame::default()]);
        f(self);
        let body = self.take_body();
        self.frames = saved;
        let n = self.extra_functions.len();
        self.extra_functions.push(Function {
            name: format!("stage_block_{n}"),
            doc,
            body,
            public: false,
        });
        self.call(FunctionId(self.first_extra + n));
    }

    /// Take the statements traced at the top level so far (a function body).
    pub fn take_body(&mut self) -> Vec<Stmt> {
        assert_eq!(self.frames.len(), 1, "all scopes closed");
        std::mem::take(&mut self.frames[0]).stmts
    }
}

/// A comparison operator for [`Tracer::if_then`].
#[derive(Debug, Clone, Copy)]
pub enum CondKind {
    Lt,
    Le,
    Gt,
}

impl CondKind {
    fn with(self, a: Atom, b: Atom) -> Cond {
        match self {
            CondKind::Lt => Cond::Lt(a, b),
            CondKind::Le => Cond::Le(a, b),
            CondKind::Gt => Cond::Gt(a, b),
        }
    }
}
