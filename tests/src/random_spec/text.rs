//! A plan written out: its one-line summary and its spec TOML.

use nalgebra::DMatrix;
use toml::{Table, Value};

use super::*;

impl Plan {
    pub(super) fn summary(&self) -> String {
        let n = self.states.len();
        let m = self.inputs.len();
        let zeros = (0..self.q_size())
            .filter(|&i| self.q.diagonal(i) == 0.0)
            .count();
        format!(
            "{:?}{} {} x ({n} states, {m} inputs), T = {}, {}{}, Q {} ({zeros} zero diagonal), {} boxes, {} polytope groups, {} terminal rows",
            self.family,
            self.edge.map(|e| format!(" {e:?}")).unwrap_or_default(),
            self.axes,
            self.horizon,
            if self.dt.is_some() {
                "continuous"
            } else {
                "discrete"
            },
            if self.input_rate { ", input rate" } else { "" },
            match self.q {
                Weight::Diagonal(_) => "diagonal",
                Weight::Full(_) => "full",
            },
            self.boxes.len(),
            self.polytopes.len(),
            self.terminal.len(),
        ) + &self
            .runtime
            .as_ref()
            .map(|rt| {
                format!(
                    ", run time: a {} b {} time-varying {} q {} r {} qf {} per-stage reference {}",
                    rt.a, rt.b, rt.time_varying, rt.q, rt.r, rt.qf, rt.per_stage
                )
            })
            .unwrap_or_default()
    }

    pub(super) fn q_size(&self) -> usize {
        self.states.len()
            + if self.input_rate {
                self.inputs.len()
            } else {
                0
            }
    }

    /// The spec file, written by the toml crate from a table.
    pub(super) fn toml(&self) -> String {
        let mut file = Table::new();
        file.insert("name".into(), self.name.clone().into());
        file.insert("horizon".into(), integer(self.horizon));

        let mut model = Table::new();
        match self.dt {
            Some(dt) => {
                model.insert("kind".into(), "continuous".into());
                model.insert("dt".into(), dt.into());
            }
            None => {
                model.insert("kind".into(), "discrete".into());
            }
        }
        model.insert("a".into(), matrix(&self.a));
        model.insert("b".into(), matrix(&self.b));
        if let Some(c) = &self.c {
            model.insert("c".into(), matrix(c));
        }
        if self.write_names {
            model.insert("states".into(), strings(&self.states));
            model.insert("inputs".into(), strings(&self.inputs));
        }
        if self.input_rate {
            model.insert("input_rate".into(), true.into());
        }
        if self.write_axes {
            model.insert("axes".into(), integer(self.axes));
        }
        if let Some(names) = &self.axis_names {
            model.insert("axis_names".into(), strings(names));
        }
        let rt = self.runtime.clone().unwrap_or_default();
        let keys = |list: &[(bool, &str)]| -> Option<Value> {
            let on: Vec<String> = list
                .iter()
                .filter(|(b, _)| *b)
                .map(|(_, k)| k.to_string())
                .collect();
            (!on.is_empty()).then(|| strings(&on))
        };
        if let Some(v) = keys(&[(rt.a, "a"), (rt.b, "b")]) {
            model.insert("runtime".into(), v);
        }
        if rt.time_varying {
            model.insert("time_varying".into(), true.into());
        }
        for (key, p) in [("pattern_a", &rt.pattern_a), ("pattern_b", &rt.pattern_b)] {
            if let Some(p) = p {
                model.insert(key.into(), matrix(p));
            }
        }
        file.insert("model".into(), model.into());

        let mut cost = Table::new();
        cost.insert("q".into(), self.q.toml());
        cost.insert("r".into(), self.r.toml());
        if let Some(qf) = &self.qf {
            cost.insert("qf".into(), qf.toml());
        }
        if let Some(tracking) = self.tracking {
            cost.insert("tracking".into(), tracking.into());
        }
        if let Some(v) = keys(&[(rt.q, "q"), (rt.r, "r"), (rt.qf, "qf")]) {
            cost.insert("runtime".into(), v);
        }
        if rt.per_stage {
            cost.insert("reference".into(), "per_stage".into());
        }
        file.insert("cost".into(), cost.into());

        let boxes: Vec<Value> = self
            .boxes
            .iter()
            .map(|b| {
                let mut t = Table::new();
                t.insert("on".into(), names(&b.on));
                for (key, bound) in [("lower", b.lower), ("upper", b.upper)] {
                    match bound {
                        Some(Bound::Fixed(x)) => t.insert(key.into(), x.into()),
                        Some(Bound::Runtime) => t.insert(key.into(), "runtime".into()),
                        None => None,
                    };
                }
                if let Some(soft) = b.soft {
                    t.insert("soft".into(), soft_table(soft));
                }
                t.into()
            })
            .collect();
        let polytopes: Vec<Value> = self
            .polytopes
            .iter()
            .map(|p| {
                let mut t = Table::new();
                t.insert("on".into(), names(&p.on));
                t.insert("rows".into(), integer(p.rows));
                if let Some(soft) = p.soft {
                    t.insert("soft".into(), soft_table(soft));
                }
                t.into()
            })
            .collect();
        let terminal: Vec<Value> = self
            .terminal
            .iter()
            .map(|row| {
                let mut t = Table::new();
                t.insert("on".into(), names(&row.on));
                if let Some(v) = row.value {
                    t.insert("value".into(), v.into());
                }
                t.into()
            })
            .collect();
        for (key, list) in [
            ("boxes", boxes),
            ("polytopes", polytopes),
            ("terminal", terminal),
        ] {
            if !list.is_empty() {
                file.insert(key.into(), Value::Array(list));
            }
        }

        if let Some(s) = &self.solver {
            let mut t = Table::new();
            let mut put = |key: &str, v: Option<Value>| {
                if let Some(v) = v {
                    t.insert(key.into(), v);
                }
            };
            put("iterations", s.iterations.map(integer));
            put("kappa", s.kappa.map(Value::from));
            put("alpha", s.alpha.map(Value::from));
            put("beta", s.beta.map(Value::from));
            put("max_backtracks", s.max_backtracks.map(integer));
            put("warm_start", s.warm_start.map(Value::from));
            put("factorization", s.factorization.as_deref().map(Value::from));
            file.insert("solver".into(), t.into());
        }
        toml::to_string(&file).expect("a table of numbers, strings and tables serialises")
    }
}

// ---- TOML values -------------------------------------------------------------

pub(super) fn integer(n: usize) -> Value {
    Value::Integer(n as i64)
}

pub(super) fn numbers(v: &[f64]) -> Value {
    Value::Array(v.iter().map(|&x| x.into()).collect())
}

pub(super) fn matrix(m: &DMatrix<f64>) -> Value {
    Value::Array(
        m.row_iter()
            .map(|r| numbers(&r.iter().copied().collect::<Vec<_>>()))
            .collect(),
    )
}

pub(super) fn strings(v: &[String]) -> Value {
    Value::Array(v.iter().map(|s| s.clone().into()).collect())
}

/// One name as a string, several as an array.
pub(super) fn names(on: &[String]) -> Value {
    match on {
        [one] => one.clone().into(),
        _ => strings(on),
    }
}

pub(super) fn soft_table(s: Soft) -> Value {
    let mut t = Table::new();
    t.insert("rho1".into(), s.rho1.into());
    t.insert("rho2".into(), s.rho2.into());
    t.into()
}
