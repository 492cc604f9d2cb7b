//! An interpreter of the solver description: runs a [`Program`] directly, so
//! the description can be checked against the reference solver without
//! compiling the emitted code (and the emitted code against both).

use super::ir::*;

/// The state of an interpreted solver: workspace arrays and scalars.
#[derive(Debug, Clone, PartialEq)]
pub struct Machine {
    pub arrays: Vec<Vec<Vec<f64>>>,
    pub scalars: Vec<f64>,
}

/// Flat parameter values, one `Vec<f64>` per [`Param`] (staged ones stage-major).
pub type ParamValues = Vec<Vec<f64>>;

enum Flow {
    Next,
    Break,
}

impl Machine {
    /// A zeroed workspace, as the emitted `new()` makes.
    pub fn new(p: &Program) -> Machine {
        Machine {
            arrays: p
                .arrays
                .iter()
                .map(|a| vec![vec![0.0; a.width]; a.stages])
                .collect(),
            scalars: vec![0.0; p.scalars.len()],
        }
    }

    /// Run function `f` with `iterations` Newton iterations where the program asks for them.
    pub fn run(&mut self, p: &Program, f: FunctionId, params: &ParamValues, iterations: usize) {
        let mut temps = vec![0.0; 1 + max_temp(&p.function(f).body, p) as usize];
        let mut loops = Vec::new();
        self.exec(
            p,
            &p.function(f).body,
            params,
            iterations,
            &mut temps,
            &mut loops,
        );
    }

    fn exec(
        &mut self,
        p: &Program,
        body: &[Stmt],
        params: &ParamValues,
        iters: usize,
        temps: &mut Vec<f64>,
        loops: &mut Vec<(LoopId, usize)>,
    ) -> Flow {
        for s in body {
            match s {
                Stmt::Comment(_) => {}
                Stmt::Let(t, op) => {
                    let v = self.op(op, params, temps, loops, p);
                    if temps.len() <= *t as usize {
                        temps.resize(*t as usize + 1, 0.0);
                    }
                    temps[*t as usize] = v;
                }
                Stmt::Store(pl, a) => {
                    let v = atom(*a, temps);
                    let k = stage(pl.stage, loops);
                    self.arrays[pl.array.0][k][col(pl.col, loops)] = v;
                }
                Stmt::SetScalar(sc, a) => self.scalars[sc.0] = atom(*a, temps),
                Stmt::For {
                    var,
                    start,
                    end,
                    reverse,
                    body,
                } => {
                    let ks: Vec<usize> = if *reverse {
                        (*start..*end).rev().collect()
                    } else {
                        (*start..*end).collect()
                    };
                    for k in ks {
                        loops.push((*var, k));
                        let flow = self.exec(p, body, params, iters, temps, loops);
                        loops.pop();
                        if let Flow::Break = flow {
                            return Flow::Break;
                        }
                    }
                }
                Stmt::Loop {
                    var,
                    start,
                    end,
                    reverse,
                    body,
                } => {
                    let (a, b) = (
                        start.eval(|v| value(v, loops)),
                        end.eval(|v| value(v, loops)),
                    );
                    let xs: Vec<usize> = if *reverse {
                        (a..b).rev().collect()
                    } else {
                        (a..b).collect()
                    };
                    for x in xs {
                        loops.push((*var, x));
                        let flow = self.exec(p, body, params, iters, temps, loops);
                        loops.pop();
                        if let Flow::Break = flow {
                            return Flow::Break;
                        }
                    }
                }
                Stmt::Repeat { count, body } => {
                    let n = match count {
                        Count::Fixed(n) => *n,
                        Count::Iterations { max } => iters.min(*max),
                    };
                    for _ in 0..n {
                        if let Flow::Break = self.exec(p, body, params, iters, temps, loops) {
                            break;
                        }
                    }
                }
                Stmt::If {
                    cond,
                    then,
                    otherwise,
                } => {
                    let c = match cond {
                        Cond::Lt(a, b) => atom(*a, temps) < atom(*b, temps),
                        Cond::Le(a, b) => atom(*a, temps) <= atom(*b, temps),
                        Cond::Gt(a, b) => atom(*a, temps) > atom(*b, temps),
                    };
                    let flow = self.exec(
                        p,
                        if c { then } else { otherwise },
                        params,
                        iters,
                        temps,
                        loops,
                    );
                    if let Flow::Break = flow {
                        return Flow::Break;
                    }
                }
                Stmt::Break => return Flow::Break,
                Stmt::Call(f) => {
                    let mut inner = vec![0.0; 1 + max_temp(&p.function(*f).body, p) as usize];
                    let mut inner_loops = Vec::new();
                    self.exec(
                        p,
                        &p.function(*f).body,
                        params,
                        iters,
                        &mut inner,
                        &mut inner_loops,
                    );
                }
                Stmt::Block { body, .. } => {
                    if let Flow::Break = self.exec(p, body, params, iters, temps, loops) {
                        return Flow::Break;
                    }
                }
            }
        }
        Flow::Next
    }

    fn op(
        &self,
        op: &Op,
        params: &ParamValues,
        temps: &[f64],
        loops: &[(LoopId, usize)],
        p: &Program,
    ) -> f64 {
        let a = |x: &Atom| atom(*x, temps);
        match op {
            Op::Add(x, y) => a(x) + a(y),
            Op::Sub(x, y) => a(x) - a(y),
            Op::Mul(x, y) => a(x) * a(y),
            Op::Div(x, y) => a(x) / a(y),
            Op::Neg(x) => -a(x),
            Op::Min(x, y) => min(a(x), a(y)),
            Op::Max(x, y) => max(a(x), a(y)),
            Op::Sqrt(x) => a(x).sqrt(),
            Op::Load(pl) => self.arrays[pl.array.0][stage(pl.stage, loops)][col(pl.col, loops)],
            Op::LoadConst {
                matrix,
                row,
                col: c,
            } => p.consts[matrix.0].rows[col(*row, loops)][col(*c, loops)],
            Op::LoadParam(pp) => {
                let inner = p.params[pp.param.0].shape.inner_len();
                let k = pp.stage.map_or(0, |s| stage(s, loops));
                params[pp.param.0][k * inner + pp.col]
            }
            Op::LoadScalar(s) => self.scalars[s.0],
        }
    }
}

/// `min` as the emitted code writes it: `if a < b { a } else { b }`.
pub fn min(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// `max` as the emitted code writes it: `if a > b { a } else { b }`.
pub fn max(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

fn atom(a: Atom, temps: &[f64]) -> f64 {
    match a {
        Atom::Num(x) => x,
        Atom::Temp(t) => temps[t as usize],
    }
}

/// The value of loop variable `var`, innermost first.
fn value(var: LoopId, loops: &[(LoopId, usize)]) -> usize {
    loops
        .iter()
        .rev()
        .find(|(v, _)| *v == var)
        .map(|&(_, k)| k)
        .expect("loop variable in scope")
}

fn stage(s: StageIndex, loops: &[(LoopId, usize)]) -> usize {
    match s {
        StageIndex::Fixed(k) => k,
        StageIndex::Loop { var, offset } => (value(var, loops) as isize + offset) as usize,
    }
}

fn col(c: Col, loops: &[(LoopId, usize)]) -> usize {
    c.eval(|v| value(v, loops))
}

fn max_temp(body: &[Stmt], p: &Program) -> u32 {
    let _ = p;
    body.iter()
        .map(|s| match s {
            Stmt::Let(t, _) => *t,
            Stmt::For { body, .. }
            | Stmt::Loop { body, .. }
            | Stmt::Repeat { body, .. }
            | Stmt::Block { body, .. } => max_temp(body, p),
            Stmt::If {
                then, otherwise, ..
            } => max_temp(then, p).max(max_temp(otherwise, p)),
            _ => 0,
        })
        .max()
        .unwrap_or(0)
}

/// The parameters of a solve in the order of the program's fields:
/// x0, w, target, the run-time bounds, then per polytope group its
/// coefficients and offsets (stage-major).
pub fn param_values(problem: &crate::Problem, params: &crate::Params) -> ParamValues {
    let mut out = vec![
        params.x0.as_slice().to_vec(),
        params.w.as_slice().to_vec(),
        params.target.as_slice().to_vec(),
    ];
    for &b in &params.bounds {
        out.push(vec![b]);
    }
    for (g, grp) in problem.polytopes.iter().enumerate() {
        let stages = &params.polytopes[g];
        out.push(
            stages
                .iter()
                .flat_map(|st| {
                    (0..grp.rows)
                        .flat_map(move |r| (0..grp.states.len()).map(move |c| st.a[(r, c)]))
                })
                .collect(),
        );
        out.push(stages.iter().flat_map(|st| st.b.iter().copied()).collect());
    }
    out
}
