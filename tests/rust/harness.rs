//! Drives one emitted Rust solver for the tests, in the protocol of
//! `tests/c/harness.c` (commands on stdin, answers on stdout, every double as
//! the 16 hex digits of its bits), so the C harness's driver and answer
//! parser serve both languages.
//!
//! The test writes `model.rs` beside this file: the emitted module
//! (`include!`d), `use <module> as solver;`, `type R` (the solver's real)
//! and `fill_params`, which fills each field of `solver::Params` in the
//! order of the description's parameters (the order `params_from_values`
//! reads in C). Built with plain rustc: the module depends on nothing.
//!
//!   R                  reset the workspace (no answer)
//!   S <k> <params>     solve_with_iterations(k) -> result line
//!   I <k> <params>     start, k x iterate, finish -> result line
//!   T <rS> <w>         target_state -> "T <xS>"

include!("model.rs");

use std::io::{Read, Write};

/// The words on stdin, read as the protocol's numbers.
struct Words<'a>(std::str::SplitWhitespace<'a>);

impl Words<'_> {
    fn real(&mut self) -> R {
        let word = self.0.next().expect("harness: input ended inside a command");
        let bits = u64::from_str_radix(word, 16).expect("harness: a 16-digit hex double");
        // Rounded once to the solver's real, as the C harness does.
        f64::from_bits(bits) as R
    }

    fn count(&mut self) -> usize {
        let word = self.0.next().expect("harness: input ended inside a command");
        word.parse().expect("harness: an iteration count")
    }
}

/// A field of `Params` (a real, or nested arrays of them), filled in order.
trait Fill {
    fn fill(&mut self, words: &mut Words);
}

impl Fill for R {
    fn fill(&mut self, words: &mut Words) {
        *self = words.real();
    }
}

impl<T: Fill, const N: usize> Fill for [T; N] {
    fn fill(&mut self, words: &mut Words) {
        for slot in self.iter_mut() {
            slot.fill(words);
        }
    }
}

fn put(out: &mut String, x: R) {
    out.push_str(&format!(" {:016x}", (x as f64).to_bits()));
}

fn put_all(out: &mut String, values: impl IntoIterator<Item = R>) {
    for x in values {
        put(out, x);
    }
}

fn put_result(out: &mut String, s: &solver::Solver, status: solver::Status) {
    out.push_str(&format!(
        "X {} {} {} {}",
        status.iterations,
        status.code as i32,
        u8::from(status.line_search_capped),
        u8::from(status.finite)
    ));
    put_all(
        out,
        [
            status.primal_residual,
            status.dual_residual,
            status.start_residual,
            status.gap_bound,
        ],
    );
    put_all(out, s.first_input());
    put_all(out, s.inputs().into_iter().flatten());
    put_all(out, s.states().into_iter().flatten());
    put_all(out, s.multipliers().into_iter().flatten());
    put_all(out, s.terminal_multipliers());
    put_all(out, s.slacks().into_iter().flatten());
    out.push('\n');
}

fn main() {
    let mut input = String::new();
    std::io::stdin()
        .read_to_string(&mut input)
        .expect("harness: stdin");
    let mut words = Words(input.split_whitespace());
    // The workspace is large: on the heap, as a user's firmware keeps it static.
    let mut s = Box::new(solver::Solver::new());
    let mut p = solver::Params::zeroed();
    let mut out = String::new();
    while let Some(command) = words.0.next() {
        match command {
            "R" => s.reset(),
            "S" => {
                let k = words.count();
                fill_params(&mut p, &mut words);
                let status = s.solve_with_iterations(&p, k);
                put_result(&mut out, &s, status);
            }
            "I" => {
                let k = words.count();
                fill_params(&mut p, &mut words);
                s.start(&p);
                for _ in 0..k {
                    s.iterate(&p);
                }
                s.finish(&p);
                let status = s.status();
                put_result(&mut out, &s, status);
            }
            "T" => {
                let mut setpoint = [0.0 as R; solver::NY];
                let mut w = [0.0 as R; solver::NX];
                setpoint.fill(&mut words);
                w.fill(&mut words);
                out.push('T');
                put_all(&mut out, solver::target_state(&setpoint, &w));
                out.push('\n');
            }
            other => panic!("harness: unknown command {other}"),
        }
    }
    std::io::stdout()
        .write_all(out.as_bytes())
        .expect("harness: stdout");
}
