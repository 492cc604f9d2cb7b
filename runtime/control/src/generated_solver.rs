//! The macros that adapt generated modules to
//! [`crate::adapter::GeneratedSolver`].

/// Wraps a generated module in a new type `$name` implementing
/// [`crate::adapter::GeneratedSolver`]. Assumes only the generator's module
/// API: `Params` (`zeroed()`, the fields `x0`, `w`, `target`, `bounds_mut()`,
/// and with `params: polytope` the fields `polytope0_a`, `polytope0_b`),
/// `Solver` (`new`, `reset`, `solve_with_iterations`, `inputs`, `states`),
/// `Status` (`is_good()` and its fields), `StatusCode`, `target_state`, and
/// the constants `A`, `B`, `C`, `NX`, `NU`, `NY`, `HORIZON`, `ITERATIONS`,
/// `MAX_ITERATIONS`, `FLOPS_PER_ITERATION`, `FLOPS_PER_SOLVE`, `BOUND_NAMES`.
///
/// `params:` is the kind `fastmpc_generated::for_each_model!` gives the
/// module (`bounds` or `polytope`). `model:` names the module whose `A`,
/// `B`, `C` are the loop's model: the module itself for an f64 module, the
/// f64 module of the same spec for an f32 one.
///
/// `fastmpc_control::generated_solver!(pub Axis, fastmpc_generated::ardrone_axis, model: fastmpc_generated::ardrone_axis, params: bounds);`
#[macro_export]
macro_rules! generated_solver {
    ($vis:vis $name:ident, $($m:ident)::+, model: $($f:ident)::+, params: $kind:ident) => {
        /// A generated solver behind [`fastmpc_control::adapter::GeneratedSolver`].
        #[derive(Clone, Debug)]
        $vis struct $name($($m)::+::Solver);

        impl $crate::adapter::GeneratedSolver<
            { $($m)::+::NX }, { $($m)::+::NU }, { $($m)::+::NY }, { $($m)::+::HORIZON },
        > for $name {
            const ITERATIONS: usize = $($m)::+::ITERATIONS;
            const MAX_ITERATIONS: usize = $($m)::+::MAX_ITERATIONS;
            const FLOPS_PER_ITERATION: usize = $($m)::+::FLOPS_PER_ITERATION;
            const FLOPS_PER_SOLVE: usize = $($m)::+::FLOPS_PER_SOLVE;
            const BOUND_NAMES: &'static [&'static str] = &$($m)::+::BOUND_NAMES;

            type Params = $($m)::+::Params;
            type Status = $($m)::+::Status;

            fn new() -> Self {
                $name($($m)::+::Solver::new())
            }

            fn reset(&mut self) {
                self.0.reset()
            }

            fn model() -> &'static $crate::mpc::Model<
                { $($m)::+::NX }, { $($m)::+::NU }, { $($m)::+::NY },
            > {
                const MODEL: $crate::mpc::Model<
                    { $($m)::+::NX }, { $($m)::+::NU }, { $($m)::+::NY },
                > = $crate::mpc::Model { a: $($f)::+::A, b: $($f)::+::B, c: $($f)::+::C };
                &MODEL
            }

            fn target_state(
                setpoint: &[f64; $($m)::+::NY],
                w: &[f64; $($m)::+::NX],
            ) -> [f64; $($m)::+::NX] {
                use $crate::adapter::Convert as _;
                $($m)::+::target_state(&setpoint.convert(), &w.convert()).convert()
            }

            fn params(
                x0: &[f64; $($m)::+::NX],
                w: &[f64; $($m)::+::NX],
                target: &[f64; $($m)::+::NX],
            ) -> Self::Params {
                use $crate::adapter::Convert as _;
                let mut params = $($m)::+::Params::zeroed();
                params.x0 = x0.convert();
                params.w = w.convert();
                params.target = target.convert();
                params
            }

            fn set_bound(params: &mut Self::Params, slot: usize, value: f64) -> bool {
                match params.bounds_mut().into_iter().nth(slot) {
                    ::core::option::Option::Some(field) => {
                        *field = $crate::adapter::Convert::convert(&value);
                        true
                    }
                    ::core::option::Option::None => false,
                }
            }

            $crate::generated_solver!(@polytope $kind);

            fn solve(&mut self, params: &Self::Params, iterations: usize) -> Self::Status {
                self.0.solve_with_iterations(params, iterations)
            }

            fn status(status: &Self::Status) -> $crate::mpc::SolveStatus {
                use $crate::adapter::Convert as _;
                use $($m)::+::StatusCode as G;
                use $crate::mpc::StatusCode as C;
                // By name, so a new code fails to compile until it is added.
                let code = match status.code {
                    G::Ok => C::Ok,
                    G::PrimalResidual => C::PrimalResidual,
                    G::ResidualGrew => C::ResidualGrew,
                    G::Stalled => C::Stalled,
                    G::NotFinite => C::NotFinite,
                    G::InvalidParams => C::InvalidParams,
                    G::HardRowBroken => C::HardRowBroken,
                };
                $crate::mpc::SolveStatus {
                    code,
                    good: status.is_good(),
                    finite: status.finite,
                    iterations: status.iterations,
                    primal_residual: status.primal_residual.convert(),
                    dual_residual: status.dual_residual.convert(),
                    start_residual: status.start_residual.convert(),
                }
            }

            fn inputs(&self) -> [[f64; $($m)::+::NU]; $($m)::+::HORIZON] {
                $crate::adapter::Convert::convert(&self.0.inputs())
            }

            fn states(&self) -> [[f64; $($m)::+::NX]; $($m)::+::HORIZON] {
                $crate::adapter::Convert::convert(&self.0.states())
            }
        }
    };
    (@polytope bounds) => {
        fn set_polytope_row(_: &mut Self::Params, _: usize, _: usize, _: &[f64], _: f64) -> bool {
            false
        }
    };
    (@polytope polytope) => {
        fn set_polytope_row(
            params: &mut Self::Params,
            stage: usize,
            row: usize,
            a: &[f64],
            b: f64,
        ) -> bool {
            let to_a = params.polytope0_a.get_mut(stage).and_then(|s| s.get_mut(row));
            let to_b = params.polytope0_b.get_mut(stage).and_then(|s| s.get_mut(row));
            match (to_a, to_b) {
                (::core::option::Option::Some(to_a), ::core::option::Option::Some(to_b))
                    if to_a.len() == a.len() =>
                {
                    for (to, from) in to_a.iter_mut().zip(a) {
                        *to = $crate::adapter::Convert::convert(from);
                    }
                    *to_b = $crate::adapter::Convert::convert(&b);
                    true
                }
                _ => false,
            }
        }
    };
}

/// The callback of `fastmpc_generated::for_each_model!`: a module `name`
/// with the adapters `name::F64` (the f64 module) and `name::F32` (the
/// same spec in f32, the loop's model still the f64 module's) for every
/// module with fixed target; the modules of kind `other` are left out.
///
/// `fastmpc_generated::for_each_model!(fastmpc_control::generated_solvers);`
#[macro_export]
macro_rules! generated_solvers {
    ($($name:ident { f64: $($f64:ident)::+, f32: $($f32:ident)::+, params: $kind:ident })*) => {
        $($crate::generated_solvers!(@one $name, [$($f64)::+], [$($f32)::+], $kind);)*
    };
    (@one $name:ident, [$($f64:ident)::+], [$($f32:ident)::+], other) => {};
    (@one $name:ident, [$($f64:ident)::+], [$($f32:ident)::+], $kind:ident) => {
        #[doc = ::core::concat!("The adapters of `", ::core::stringify!($name), "`.")]
        pub mod $name {
            $crate::generated_solver!(pub F64, $($f64)::+, model: $($f64)::+, params: $kind);
            $crate::generated_solver!(pub F32, $($f32)::+, model: $($f64)::+, params: $kind);
        }
    };
}
