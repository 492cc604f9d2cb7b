//! A cost model of a generated solver: what one solve executes
//! ([`Counts`]: flops in unrolled code and in dense kernels, divisions,
//! square roots, loads and stores) and the workspace it works through,
//! weighted by what each costs on a kind of machine.
//! `[solver] factorization = "auto"` takes the factorisation [`HOST`]
//! predicts faster.
//!
//! Counted flops alone do not predict time: on every shipped spec the
//! Riccati recursion is faster than the Schur complement in generated Rust
//! (1.26x to 2.06x in the bench) although it has up to 19 % more flops on
//! the quadrotor. What its flops do not show is the workspace: Riccati's is
//! about half of Schur's (no Phi and Y blocks kept per stage), and every
//! value of it is written and read back each iteration, in caches the
//! unrolled code competes for.
//!
//! The weights are non-negative least squares (relative errors) over the
//! shipped specs' measured solves of both factorisations, divisions, square
//! roots, loads and stores offered as well: given the flops and the
//! workspace, the fit gives them no weight (a division costs no more than
//! a flop once the workspace is counted; the description's loads and
//! stores follow the workspace). [`HOST`] is fitted on the bench's
//! generated Rust (`fastmpc-bench --json --only timing --no-callgrind
//! --steps 100 --rounds 3`, 2026-12-25, a 2-core AMD EPYC: 10 solves of 5
//! specs), [`CORTEX_M4F`] on the emulated chip's instruction counts of the
//! f32 Rust (`m4f::f32_rust_on_cortex_m4f_equals_the_host_and_is_counted`,
//! 12 solves of 6 specs). docs/measurements.md ("Schur against Riccati")
//! shows predicted against measured.

use super::ir::{Counts, FunctionId, Program};

/// The cost of each kind of operation, in a machine's unit of time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CostModel {
    /// What the unit is (`"ns"`, `"instructions"`).
    pub unit: &'static str,
    /// A flop of unrolled code (a division and a square root count one).
    pub unrolled_flop: f64,
    /// A flop inside a dense kernel's element loop.
    pub kernel_flop: f64,
    /// What a division and a square root cost beyond their flop.
    pub division: f64,
    pub square_root: f64,
    pub load: f64,
    pub store: f64,
    /// A value of the workspace (arrays and scalars).
    pub workspace_value: f64,
}

/// An x86-64 core of the bench's machine (AMD EPYC), generated Rust at
/// `--release`, in nanoseconds per solve. Predicted over measured on the
/// calibration: 0.83 to 1.24 on the Riccati rows, 0.74 to 1.09 on Schur's
/// but the masses' (1.4 M flops of straight-line code, 0.60: the
/// instruction cache it overflows is not in the model).
pub const HOST: CostModel = CostModel {
    unit: "ns",
    unrolled_flop: 0.1027,
    kernel_flop: 0.1027,
    division: 0.0,
    square_root: 0.0,
    load: 0.0,
    store: 0.0,
    workspace_value: 2.610,
};

/// The Cortex-M4F (thumbv7em-none-eabihf, the no_std Rust at opt-level 3),
/// in instructions per solve. A division or a square root also stalls 13
/// cycles beyond its instruction, which an estimate in cycles adds.
/// Predicted over measured on the calibration: 0.86 to 1.15 (the
/// quadrotor's two within 0.1 % of each other: a near tie it gets right).
pub const CORTEX_M4F: CostModel = CostModel {
    unit: "instructions",
    unrolled_flop: 1.468,
    kernel_flop: 1.157,
    division: 0.0,
    square_root: 0.0,
    load: 0.0,
    store: 0.0,
    workspace_value: 14.35,
};

impl CostModel {
    /// The predicted cost of one run of `id` of `program`.
    pub fn predict(&self, program: &Program, id: FunctionId) -> f64 {
        let values = program.workspace_bytes() / program.precision.bytes();
        self.predict_counts(&program.counts(id), values)
    }

    /// The predicted cost of what `counts` executes over a workspace of
    /// `workspace_values` values.
    pub fn predict_counts(&self, counts: &Counts, workspace_values: usize) -> f64 {
        let unrolled = counts.flops - counts.kernel_flops;
        self.unrolled_flop * unrolled as f64
            + self.kernel_flop * counts.kernel_flops as f64
            + self.division * counts.divisions as f64
            + self.square_root * counts.square_roots as f64
            + self.load * counts.loads as f64
            + self.store * counts.stores as f64
            + self.workspace_value * workspace_values as f64
    }
}
