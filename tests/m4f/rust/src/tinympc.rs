//! tinympc-rs 0.2 (ADMM on a cached infinite-horizon Riccati solution, the
//! `no_std` f32 MPC a Rust user of a Cortex-M4F would pick instead of ours)
//! on the Crazyflie problem, counted as the generated solvers are: the
//! SysTick ticks inside `solve` alone. tests/tests/suite/m4f/mod.rs drives it as
//! the model `tinympc` and checks its answers.
//!
//! Set up as runtime/bench/src/solvers/tinympc.rs sets it up on the host:
//! `HX = T + 1` state columns x(0..T) and `HU = T` inputs u(0..T-1); the
//! reference the target state at every stage (the inputs' none, so 0); the
//! boxes hard, on x(1..T) and u(0..T-1); a [`FixedPolicy`]; the duals and
//! slacks shifted one stage between solves (its own warm start). The model,
//! weights, penalty and boxes arrive from the host in `P` (the spec's, so
//! they are the numbers our solver is generated from, rounded once to f32).
//!
//! Commands (numbers as the hex digits of a double's bits, as in the
//! harness protocol):
//!
//! - `P <rho> A B Q R x_lower x_upper u_lower u_upper` (matrices row by
//!   row): the Riccati cache, computed here (`FixedPolicy::new`, its
//!   [`RICCATI_ITERATIONS`] iterations); answers `P <ticks>`, not part of
//!   any solve's count. Computed on the device because tinympc-rs's policy
//!   can only be made by `FixedPolicy::new` (its fields are private to the
//!   crate), so a build script could not hand it over precomputed; at about
//!   28 M instructions it is a fraction of a second of the emulator.
//! - `R default` or `R <n>`: a cold start (duals and slacks zeroed) and the
//!   iteration setting: tinympc-rs's own defaults as `Solver::new` sets them
//!   (at most 50 iterations, tolerances 1e-2 checked every 5), or exactly
//!   `n` iterations (tolerances 0, so it never stops early).
//! - `S <x0> <target>`: one solve; answers
//!   `C <ticks> <iterations> <converged> <violation> <u(0..T-1)> <x(1..T)>`,
//!   the violation being the largest excess of the plan over its boxes
//!   (this device's own check; the host checks the plan against the spec's
//!   rows independently).
//! - `K`: the calibration loop, as for the generated solvers.

use core::fmt::Write;

use cortex_m_semihosting::hio::HostStream;
use nalgebra_tinympc as na;
use tinympc_rs::policy::FixedPolicy;
use tinympc_rs::project::time::Ranged;
use tinympc_rs::{Constraint, ProjectMultiExt, ProjectSingleExt};

use crate::firmware::{Clock, Result, double, two_instruction_loop, word};
use crate::semihosting::{Input, MAX_WORD};

/// The Crazyflie's states and inputs, and T = 10 (generated/models/crazyflie.toml).
const NX: usize = 12;
const NU: usize = 4;
const HU: usize = 10;
const HX: usize = HU + 1;

/// Iterations of the Riccati recursion behind the cache (the host bench's).
const RICCATI_ITERATIONS: usize = 1000;

type Bounds<const N: usize> = tinympc_rs::Box<f32, N>;
type BoxConstraint<const N: usize, const H: usize> = Constraint<f32, Ranged<Bounds<N>>, N, H>;
type Mpc = tinympc_rs::Solver<f32, FixedPolicy<f32, NX, NU>, NX, NU, HX, HU>;

/// `Solver::new`'s configuration, kept to restore after a fixed count.
struct Defaults {
    prim_tol: f32,
    dual_tol: f32,
    max_iter: usize,
}

struct Tiny {
    mpc: Mpc,
    defaults: Defaults,
    states: [BoxConstraint<NX, HX>; 1],
    inputs: [BoxConstraint<NU, HU>; 1],
}

fn real(input: &mut Input) -> Result<f32> {
    Ok(double(input)? as f32)
}

fn matrix<const R: usize, const C: usize>(input: &mut Input) -> Result<na::SMatrix<f32, R, C>> {
    let mut m = na::SMatrix::<f32, R, C>::zeros();
    for i in 0..R {
        for j in 0..C {
            m[(i, j)] = real(input)?;
        }
    }
    Ok(m)
}

fn bounds<const N: usize>(input: &mut Input) -> Result<Bounds<N>> {
    let lower = matrix::<N, 1>(input)?;
    let upper = matrix::<N, 1>(input)?;
    Ok(Bounds { lower, upper })
}

fn set_up(input: &mut Input) -> Result<Tiny> {
    let rho = real(input)?;
    let a = matrix::<NX, NX>(input)?;
    let b = matrix::<NX, NU>(input)?;
    let q = matrix::<NX, NX>(input)?;
    let r = matrix::<NU, NU>(input)?;
    let states = bounds::<NX>(input)?;
    let inputs = bounds::<NU>(input)?;
    let policy = FixedPolicy::new(
        rho,
        RICCATI_ITERATIONS,
        &a,
        &b,
        &q,
        &r,
        &na::SMatrix::zeros(),
    )
    .map_err(|_| "tinympc-rs: FixedPolicy::new failed")?;
    let mpc = Mpc::new(a, b, policy);
    let defaults = Defaults {
        prim_tol: mpc.config.prim_tol,
        dual_tol: mpc.config.dual_tol,
        max_iter: mpc.config.max_iter,
    };
    Ok(Tiny {
        mpc,
        defaults,
        states: [states.time_ranged(1..HX).constraint_owned()],
        inputs: [inputs.time_ranged(0..HU).constraint_owned()],
    })
}

/// How far `v` lies outside `[lower, upper]` (0 inside, infinite for NaN).
fn excess(v: f32, lower: f32, upper: f32) -> f32 {
    if v.is_nan() {
        f32::INFINITY
    } else {
        (v - upper).max(lower - v).max(0.0)
    }
}

fn put(out: &mut HostStream, values: impl IntoIterator<Item = f32>) -> Result<()> {
    for v in values {
        write!(out, " {:016x}", f64::from(v).to_bits()).map_err(|_| "stdout")?;
    }
    Ok(())
}

pub fn serve(input: &mut Input, out: &mut HostStream, clock: &mut Clock) -> Result<()> {
    let mut tiny: Option<Tiny> = None;
    let mut buffer = [0; MAX_WORD];
    while let Some(command) = input.word(&mut buffer) {
        match command {
            "P" => {
                let before = clock.ticks();
                let t = set_up(input)?;
                let after = clock.ticks();
                tiny = Some(t);
                writeln!(out, "P {}", after - before).map_err(|_| "stdout")?;
            }
            "R" => {
                let t = tiny.as_mut().ok_or("R before P")?;
                let mut setting = [0; MAX_WORD];
                let config = &mut t.mpc.config;
                match word(input, &mut setting)? {
                    "default" => {
                        config.prim_tol = t.defaults.prim_tol;
                        config.dual_tol = t.defaults.dual_tol;
                        config.max_iter = t.defaults.max_iter;
                    }
                    n => {
                        config.max_iter = n.parse().map_err(|_| "R takes `default` or a count")?;
                        config.prim_tol = 0.0;
                        config.dual_tol = 0.0;
                    }
                }
                t.states[0].reset();
                t.inputs[0].reset();
            }
            "S" => {
                let t = tiny.as_mut().ok_or("S before P")?;
                let x0 = matrix::<NX, 1>(input)?;
                let target = matrix::<NX, 1>(input)?;
                let reference = na::SMatrix::<f32, NX, HX>::from_fn(|i, _| target[i]);
                let (x_box, u_box) = (
                    t.states[0].projector_mut().projector,
                    t.inputs[0].projector_mut().projector,
                );
                let before = clock.ticks();
                let solution = t
                    .mpc
                    .initial_condition(x0)
                    .x_reference(&reference)
                    .x_constraints(&mut t.states[..])
                    .u_constraints(&mut t.inputs[..])
                    .solve();
                let after = clock.ticks();
                let converged = solution.reason == tinympc_rs::TerminationReason::Converged;
                let mut violation = 0.0f32;
                for k in 0..HU {
                    let u = solution.u_prediction(k);
                    for i in 0..NU {
                        violation = violation.max(excess(u[i], u_box.lower[i], u_box.upper[i]));
                    }
                }
                for k in 1..HX {
                    let x = solution.x_prediction(k);
                    for i in 0..NX {
                        violation = violation.max(excess(x[i], x_box.lower[i], x_box.upper[i]));
                    }
                }
                write!(
                    out,
                    "C {} {} {}",
                    after - before,
                    solution.iterations,
                    u8::from(converged)
                )
                .map_err(|_| "stdout")?;
                put(out, [violation])?;
                for k in 0..HU {
                    put(out, solution.u_prediction(k).iter().copied())?;
                }
                for k in 1..HX {
                    put(out, solution.x_prediction(k).iter().copied())?;
                }
                writeln!(out).map_err(|_| "stdout")?;
            }
            "K" => {
                let before = clock.ticks();
                two_instruction_loop(1_000_000);
                let after = clock.ticks();
                writeln!(out, "K {}", after - before).map_err(|_| "stdout")?;
            }
            _ => return Err("unknown command"),
        }
    }
    Ok(())
}
