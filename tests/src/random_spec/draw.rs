//! Drawing a plan: the family, the edge case, the axes and sizes, then each
//! part in its module; the variables and their names.

use rand::Rng;

use super::*;

impl Plan {
    pub(super) fn draw(
        rng: &mut impl Rng,
        seed: u64,
        family: Family,
        options: &SpecOptions,
    ) -> Plan {
        let edge = match rng.random_range(0..16) {
            0 => Some(Edge::HorizonOne),
            1 => Some(Edge::OneState),
            2 => Some(Edge::ManyTerminalRows),
            3 => Some(Edge::UnweightedFreeState),
            _ => None,
        };
        let one_state = edge == Some(Edge::OneState);
        let axes = if one_state {
            1
        } else {
            match rng.random_range(0..20) {
                0..12 => 1,
                12..17 => 2,
                _ => 3,
            }
        };
        let n = if one_state {
            1
        } else {
            rng.random_range(1..=8)
        };
        let m = rng.random_range(1..=4);
        let input_rate = !one_state && rng.random_bool(0.5);
        // Most wide problems are narrowed: the cost of describing one grows
        // with the cube of its stage width (seconds for 3 x 12 states).
        let width = |n: usize| axes * (n + if input_rate { m } else { 0 });
        let n = if width(n) > WIDE && rng.random_bool(0.75) {
            let room = (WIDE / axes).saturating_sub(if input_rate { m } else { 0 });
            rng.random_range(1..=room.clamp(1, n))
        } else {
            n
        };
        let horizon = if edge == Some(Edge::HorizonOne) {
            1
        } else {
            // Skewed towards short horizons (cost), T = 60 still drawn.
            1 + (59.0 * rng.random::<f64>().powi(2)).round() as usize
        };
        // A run-time model is discrete (the user discretises).
        let continuous = !options.runtime && rng.random_bool(0.5);
        let (a, b, dt) = if continuous {
            let dt = uniform(rng, 0.01, 0.2);
            let (a, b) = continuous_model(rng, n, m);
            (a, b, Some(dt))
        } else {
            let (a, b) = discrete_model(rng, n, m);
            (a, b, None)
        };
        let (a, b) = bounded_growth(a, b, dt, horizon);
        let c = rng.random_bool(0.4).then(|| output_rows(rng, n));

        let write_names = rng.random_bool(0.7);
        let (states, inputs): (Vec<String>, Vec<String>) = if write_names {
            (
                (0..n).map(|i| format!("s{i}")).collect(),
                (0..m).map(|j| format!("i{j}")).collect(),
            )
        } else {
            (
                (0..n).map(|i| format!("x{}", i + 1)).collect(),
                (0..m).map(|j| format!("u{}", j + 1)).collect(),
            )
        };
        // Suffixes of their own now and then, also for one axis (which
        // then suffixes its names).
        let axis_names = rng.random_bool(0.2).then(|| {
            ["n", "e", "d"][..axes]
                .iter()
                .map(|s| s.to_string())
                .collect()
        });
        let write_axes = axes > 1 || rng.random_bool(0.1);

        let free_state = (edge == Some(Edge::UnweightedFreeState)).then(|| rng.random_range(0..n));
        let nxa = n + if input_rate { m } else { 0 };
        let q = state_weight(rng, nxa, free_state);
        let qf = match rng.random_range(0..10) {
            0..4 => None,
            4..7 => Some(state_weight(rng, nxa, free_state)),
            _ => Some(q_plus_rank_one(rng, &q, free_state)),
        };
        let r = input_weight(rng, m);
        let tracking = match rng.random_range(0..10) {
            0..2 => None,
            2..8 => Some(true),
            _ => Some(false),
        };
        let solver = rng.random_bool(0.85).then(|| solver_settings(rng, options));

        let mut plan = Plan {
            family,
            edge,
            name: format!("random_{seed}"),
            horizon,
            dt,
            a,
            b,
            c,
            input_rate,
            axes,
            write_axes,
            axis_names,
            write_names,
            states,
            inputs,
            q,
            qf,
            r,
            tracking,
            boxes: Vec::new(),
            polytopes: Vec::new(),
            terminal: Vec::new(),
            solver: solver.or_else(|| {
                options.factorization.as_ref().map(|f| SolverPlan {
                    factorization: Some(f.clone()),
                    ..SolverPlan::default()
                })
            }),
            free_state,
            runtime: None,
        };
        if options.runtime {
            plan.runtime = Some(RuntimePlan::draw(rng, &plan));
        }
        let mut bounded = vec![vec![Bounded::default(); plan.axis_vars().len()]; axes];
        plan.draw_boxes(rng, &mut bounded);
        plan.draw_polytopes(rng, &mut bounded);
        plan.draw_terminal(rng, &bounded);
        plan
    }

    /// Axis-level variables: plant states, remembered inputs, decisions.
    pub(super) fn axis_vars(&self) -> Vec<(String, Kind)> {
        let mut vars: Vec<(String, Kind)> = self
            .states
            .iter()
            .map(|s| (s.clone(), Kind::Plant))
            .collect();
        if self.input_rate {
            vars.extend(self.inputs.iter().map(|u| (u.clone(), Kind::Remembered)));
            vars.extend(
                self.inputs
                    .iter()
                    .map(|u| (format!("d{u}"), Kind::Decision)),
            );
        } else {
            vars.extend(self.inputs.iter().map(|u| (u.clone(), Kind::Decision)));
        }
        vars
    }

    /// Whether names carry an axis suffix.
    pub(super) fn suffixed(&self) -> bool {
        self.axes > 1 || self.axis_names.is_some()
    }

    pub(super) fn axis_suffix(&self, axis: usize) -> String {
        match &self.axis_names {
            Some(names) => names[axis].clone(),
            None => ["x", "y", "z"][axis].to_string(),
        }
    }

    /// The name of axis-level variable `name` on `axis` (None: every axis).
    pub(super) fn full_name(&self, name: &str, axis: Option<usize>) -> String {
        match axis {
            Some(ax) if self.suffixed() => format!("{name}_{}", self.axis_suffix(ax)),
            _ => name.to_string(),
        }
    }

    /// Which axes a box, polytope or terminal row goes on: all (one
    /// unsuffixed name), or one.
    pub(super) fn draw_axes(&self, rng: &mut impl Rng) -> Option<usize> {
        (self.axes > 1 && rng.random_bool(0.3)).then(|| rng.random_range(0..self.axes))
    }

    pub(super) fn soft(rng: &mut impl Rng) -> Soft {
        match rng.random_range(0..4) {
            0 => Soft {
                rho1: uniform(rng, 1.0, 100.0),
                rho2: 0.0,
            },
            1 => Soft {
                rho1: 0.0,
                rho2: uniform(rng, 1.0, 1000.0),
            },
            _ => Soft {
                rho1: uniform(rng, 1.0, 100.0),
                rho2: uniform(rng, 1.0, 1000.0),
            },
        }
    }
}
