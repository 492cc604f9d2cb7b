//! The generated `no_std` Rust solvers bare metal on a Cortex-M4F
//! (thumbv7em-none-eabihf) under `qemu-system-arm -M mps2-an386`, speaking
//! the C tests' harness protocol (tests/c/harness.c) over semihosting, so
//! tests/tests/suite/m4f/mod.rs can compare its answers with the host's build bit for
//! bit and count the instructions of its solves.
//!
//! ```text
//! qemu-system-arm -M mps2-an386 -icount shift=0 -kernel fastmpc-m4f \
//!     -semihosting-config enable=on,target=native,arg=m4f,arg=MODEL,arg=FILE[,arg=count]
//! ```
//!
//! FILE holds the commands `R`, `S <k> <params>`, `I <k> <params>` and
//! `T <setpoint> <w>` (every number as the hex digits of its bits), answered
//! as the harness answers them. With `count`, each `S` answers
//! `C <ticks> <code>` (the SysTick ticks inside `solve_with_iterations`
//! alone) and `K` answers the ticks of a loop of exactly 2 000 000
//! instructions, the calibration (tests/m4f/startup.c says why one tick is
//! 40 instructions under `-icount shift=0`).
//!
//! MODEL `tinympc` is tinympc-rs 0.2 on the Crazyflie instead, counted the
//! same way beside our solvers (src/tinympc.rs has its commands; it always
//! counts).

#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(target_os = "none")]
mod firmware;
#[cfg(target_os = "none")]
mod semihosting;
#[cfg(target_os = "none")]
mod tinympc;

#[cfg(not(target_os = "none"))]
fn main() {
    eprintln!(
        "fastmpc-m4f is firmware: build it with --target thumbv7em-none-eabihf and run it \
         under qemu-system-arm (tests/tests/suite/m4f/mod.rs)"
    );
    std::process::exit(2);
}
