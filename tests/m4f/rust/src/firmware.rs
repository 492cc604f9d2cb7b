//! The firmware: start-up (cortex-m-rt), the SysTick as an instruction
//! counter, and the harness protocol for each generated solver.

use core::fmt::Write;
use core::sync::atomic::{AtomicU32, Ordering};

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::{entry, exception};
use cortex_m_semihosting::debug::{self, EXIT_FAILURE, EXIT_SUCCESS};
use cortex_m_semihosting::hio::{self, HostStream};

use crate::semihosting::{CommandLine, Input, MAX_WORD};

#[entry]
fn main() -> ! {
    let status = match run() {
        Ok(()) => EXIT_SUCCESS,
        Err(message) => {
            if let Ok(mut err) = hio::hstderr() {
                let _ = writeln!(err, "m4f: {message}");
            }
            EXIT_FAILURE
        }
    };
    debug::exit(status);
    loop {
        cortex_m::asm::wfi();
    }
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    if let Ok(mut err) = hio::hstderr() {
        let _ = writeln!(err, "m4f: panic: {info}");
    }
    debug::exit(EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}

pub(crate) type Result<T> = core::result::Result<T, &'static str>;

fn run() -> Result<()> {
    let line = CommandLine::get()?;
    let mut words = line.words().skip(1);
    let (model, path) = match (words.next(), words.next()) {
        (Some(m), Some(p)) => (m, p),
        _ => return Err("usage: m4f MODEL FILE [count]"),
    };
    let count = match words.next() {
        None => false,
        Some("count") => true,
        Some(_) => return Err("the third argument must be `count`"),
    };
    let mut input = Input::open(path)?;
    let mut out = hio::hstdout().map_err(|_| "no semihosting stdout")?;
    let mut clock = Clock::start();
    serve(model, &mut input, &mut out, &mut clock, count)
}

// ---- the clock ----------------------------------------------------------------

/// SysTick wraps since the clock started (the counter is 24 bits wide).
static WRAPS: AtomicU32 = AtomicU32::new(0);

#[exception]
fn SysTick() {
    WRAPS.fetch_add(1, Ordering::Relaxed);
}

/// The SysTick counting processor clock ticks down from 2^24 - 1, with the
/// wrap interrupt extending it (tests/m4f/startup.c does the same in C).
pub struct Clock {
    syst: SYST,
}

impl Clock {
    fn start() -> Clock {
        let mut syst = cortex_m::Peripherals::take()
            .expect("the peripherals, taken once")
            .SYST;
        syst.disable_counter();
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(0x00FF_FFFF);
        syst.clear_current();
        WRAPS.store(0, Ordering::Relaxed);
        syst.enable_interrupt();
        syst.enable_counter();
        // Clearing the counter set it to 0; the next tick reloads it
        // without a wrap interrupt. Count from that reload on.
        while SYST::get_current() == 0 {}
        Clock { syst }
    }

    pub(crate) fn ticks(&self) -> u64 {
        let _ = &self.syst;
        loop {
            let before = WRAPS.load(Ordering::SeqCst);
            let value = SYST::get_current();
            let after = WRAPS.load(Ordering::SeqCst);
            if before == after {
                return u64::from(before) * 0x0100_0000 + u64::from(0x00FF_FFFF - value);
            }
        }
    }
}

/// `subs; bne` n times: 2 n instructions.
pub(crate) fn two_instruction_loop(n: u32) {
    // SAFETY: a register-only loop.
    unsafe {
        core::arch::asm!("1:", "subs {0}, {0}, #1", "bne 1b", inout(reg) n => _);
    }
}

// ---- the protocol ---------------------------------------------------------------

pub(crate) fn word<'a>(input: &mut Input, buffer: &'a mut [u8; MAX_WORD]) -> Result<&'a str> {
    input.word(buffer).ok_or("the input ended inside a command")
}

fn number(input: &mut Input) -> Result<u32> {
    let mut buffer = [0; MAX_WORD];
    word(input, &mut buffer)?
        .parse()
        .map_err(|_| "expected a decimal number")
}

pub(crate) fn double(input: &mut Input) -> Result<f64> {
    let mut buffer = [0; MAX_WORD];
    let bits = u64::from_str_radix(word(input, &mut buffer)?, 16)
        .map_err(|_| "expected the 16 hex digits of a double")?;
    Ok(f64::from_bits(bits))
}

/// A generated solver's reals and the protocol's doubles (as tests/c/harness.c
/// with -DREAL: an input rounded once, an output widened exactly). Its own
/// trait: this no_std firmware does not link fastmpc-codegen, whose
/// `interp::Float` the host's side of the protocol uses.
trait Real: Copy + 'static {
    fn from_f64(x: f64) -> Self;
    fn to_f64(self) -> f64;
}

impl Real for f64 {
    fn from_f64(x: f64) -> f64 {
        x
    }
    fn to_f64(self) -> f64 {
        self
    }
}

impl Real for f32 {
    fn from_f64(x: f64) -> f32 {
        x as f32
    }
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
}

fn fill<'a, R: Real>(slots: impl IntoIterator<Item = &'a mut R>, input: &mut Input) -> Result<()> {
    for slot in slots {
        *slot = R::from_f64(double(input)?);
    }
    Ok(())
}

fn put<R: Real>(out: &mut HostStream, values: impl IntoIterator<Item = R>) -> Result<()> {
    for v in values {
        write!(out, " {:016x}", v.to_f64().to_bits()).map_err(|_| "stdout")?;
    }
    Ok(())
}

/// A generated field as its reals in order: a vector, or one per stage
/// (a per-stage target).
trait Slots<R> {
    fn slots(&mut self) -> &mut [R];
}

macro_rules! slots {
    ($($real:ty),*) => {
        $(
            impl<const N: usize> Slots<$real> for [$real; N] {
                fn slots(&mut self) -> &mut [$real] {
                    self
                }
            }
            impl<const N: usize, const T: usize> Slots<$real> for [[$real; N]; T] {
                fn slots(&mut self) -> &mut [$real] {
                    self.as_flattened_mut()
                }
            }
        )*
    };
}
slots!(f32, f64);

/// `serve` for one generated module: the harness's commands on `input`,
/// its answers on `out`. `$polytopes` fills the module's staged polytope
/// fields from the input, in the order of the C's flat parameter values.
macro_rules! model {
    ($m:ident, $generated:path, |$g:ident, $input:ident| $polytopes:block) => {
        mod $m {
            use $generated as generated;

            use super::*;

            fn params($input: &mut Input) -> Result<generated::Params> {
                let mut $g = generated::Params::zeroed();
                fill(&mut $g.x0, $input)?;
                fill(&mut $g.w, $input)?;
                fill(Slots::slots(&mut $g.target), $input)?;
                fill($g.bounds_mut(), $input)?;
                $polytopes
                Ok($g)
            }

            fn result(
                out: &mut HostStream,
                s: &generated::Solver,
                status: generated::Status,
            ) -> Result<()> {
                write!(
                    out,
                    "X {} {} {} {}",
                    status.iterations,
                    status.code as i32,
                    u8::from(status.line_search_capped),
                    u8::from(status.finite)
                )
                .map_err(|_| "stdout")?;
                put(
                    out,
                    [
                        status.primal_residual,
                        status.dual_residual,
                        status.start_residual,
                        status.gap_bound,
                    ],
                )?;
                put(out, s.first_input())?;
                put(out, s.inputs().into_iter().flatten())?;
                put(out, s.states().into_iter().flatten())?;
                put(out, s.multipliers().into_iter().flatten())?;
                put(out, s.terminal_multipliers())?;
                put(out, s.slacks().into_iter().flatten())?;
                writeln!(out).map_err(|_| "stdout")
            }

            pub fn serve(
                input: &mut Input,
                out: &mut HostStream,
                clock: &mut Clock,
                count: bool,
            ) -> Result<()> {
                let mut s = generated::Solver::new();
                let mut buffer = [0; MAX_WORD];
                while let Some(command) = input.word(&mut buffer) {
                    match command {
                        "R" => s.reset(),
                        "S" => {
                            let k = number(input)? as usize;
                            let p = params(input)?;
                            let before = clock.ticks();
                            let status = s.solve_with_iterations(&p, k);
                            let after = clock.ticks();
                            if count {
                                let code = status.code as i32;
                                writeln!(out, "C {} {code}", after - before)
                                    .map_err(|_| "stdout")?;
                            } else {
                                result(out, &s, status)?;
                            }
                        }
                        "I" => {
                            let k = number(input)?;
                            let p = params(input)?;
                            s.start(&p);
                            for _ in 0..k {
                                s.iterate(&p);
                            }
                            s.finish(&p);
                            result(out, &s, s.status())?;
                        }
                        "T" => {
                            let mut setpoint = [0.0; generated::NY];
                            let mut w = [0.0; generated::NX];
                            fill(&mut setpoint, input)?;
                            fill(&mut w, input)?;
                            write!(out, "T").map_err(|_| "stdout")?;
                            put(out, generated::target_state(&setpoint, &w))?;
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
        }
    };
}

/// Every shipped model in f64 (named as its spec) and in f32 (`<name>_f32`).
macro_rules! models {
    ($($name:ident, $f32:ident, |$g:ident, $input:ident| $polytopes:block)*) => {
        $(
            model!($name, fastmpc_generated::$name, |$g, $input| $polytopes);
            model!($f32, fastmpc_generated::f32::$name, |$g, $input| $polytopes);
        )*

        fn serve(
            model: &str,
            input: &mut Input,
            out: &mut HostStream,
            clock: &mut Clock,
            count: bool,
        ) -> Result<()> {
            match model {
                "tinympc" => crate::tinympc::serve(input, out, clock),
                $(
                    stringify!($name) => $name::serve(input, out, clock, count),
                    stringify!($f32) => $f32::serve(input, out, clock, count),
                )*
                _ => Err("unknown model"),
            }
        }
    };
}

models! {
    ardrone_axis, ardrone_axis_f32, |g, input| {}
    masses, masses_f32, |g, input| {}
    crazyflie, crazyflie_f32, |g, input| {}
    crazyflie_t20, crazyflie_t20_f32, |g, input| {}
    axis_track, axis_track_f32, |g, input| {
        fill(&mut g.q, input)?;
        fill(&mut g.r, input)?;
    }
    crazyflie_ltv, crazyflie_ltv_f32, |g, input| {
        fill(g.a.as_flattened_mut().as_flattened_mut(), input)?;
        fill(g.b.as_flattened_mut().as_flattened_mut(), input)?;
    }
    ardrone_planar, ardrone_planar_f32, |g, input| {
        fill(g.polytope0_a.as_flattened_mut().as_flattened_mut(), input)?;
        fill(g.polytope0_b.as_flattened_mut(), input)?;
    }
}
