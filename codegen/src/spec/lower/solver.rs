//! The `[solver]` section: the barrier and Newton settings, each in its range.

use crate::error::SpecError;
use crate::spec::file::SolverSpec;
use crate::spec::problem::Settings;

use super::Source;

/// Most Newton iterations per solve: the spec's `solver.iterations`, and the cap of
/// the generated solvers' run-time iteration count (`MAX_ITERATIONS`).
pub const MAX_ITERATIONS: usize = 100;
const MAX_BACKTRACKS: usize = 200;

impl Source<'_> {
    pub(super) fn settings(&self, s: &SolverSpec) -> Result<Settings, SpecError> {
        let settings = Settings {
            iterations: *s.iterations.get_ref(),
            kappa: *s.kappa.get_ref(),
            alpha: *s.alpha.get_ref(),
            beta: *s.beta.get_ref(),
            max_backtracks: *s.max_backtracks.get_ref(),
            warm_start: s.warm_start,
            factorization: *s.factorization.get_ref(),
            primal_tolerance: *s.primal_tolerance.get_ref(),
            precision: *s.precision.get_ref(),
            fma: s.fma,
        };
        let checks = [
            (
                (1..=MAX_ITERATIONS).contains(&settings.iterations),
                "solver.iterations",
                s.iterations.span(),
                format!(
                    "expected 1 to {MAX_ITERATIONS} Newton iterations, found {}",
                    settings.iterations
                ),
            ),
            (
                settings.kappa.is_finite() && settings.kappa > 0.0,
                "solver.kappa",
                s.kappa.span(),
                format!(
                    "expected a positive, finite barrier weight, found {}",
                    settings.kappa
                ),
            ),
            (
                settings.primal_tolerance.is_finite() && settings.primal_tolerance > 0.0,
                "solver.primal_tolerance",
                s.primal_tolerance.span(),
                format!(
                    "expected a positive, finite tolerance, found {}",
                    settings.primal_tolerance
                ),
            ),
            (
                settings.alpha > 0.0 && settings.alpha < 0.5,
                "solver.alpha",
                s.alpha.span(),
                format!("expected 0 < alpha < 0.5, found {}", settings.alpha),
            ),
            (
                settings.beta > 0.0 && settings.beta < 1.0,
                "solver.beta",
                s.beta.span(),
                format!("expected 0 < beta < 1, found {}", settings.beta),
            ),
            (
                (1..=MAX_BACKTRACKS).contains(&settings.max_backtracks),
                "solver.max_backtracks",
                s.max_backtracks.span(),
                format!(
                    "expected 1 to {MAX_BACKTRACKS} backtracking steps, found {}",
                    settings.max_backtracks
                ),
            ),
        ];
        for (ok, field, span, message) in checks {
            if !ok {
                return Err(self.error_at(field, span, message));
            }
        }
        Ok(settings)
    }
}
