//! Building an emitted C folder with its `Makefile`, and counting the
//! instructions of one solve with valgrind's callgrind: what the benchmark
//! links and reports beside the generated Rust.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::error::Error;

/// A static library and the example built from an emitted folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Built {
    /// `<build>/lib<prefix>.a`.
    pub library: PathBuf,
    /// `<build>/example`.
    pub example: PathBuf,
}

/// `make -C folder OPT=<opt> BUILD=<build>`: the library and the example,
/// with the emitted Makefile's flags (`-ffp-contract=off` among them) and
/// `opt` (e.g. `-O2`, `-O3`). `prefix` is the one the folder was emitted with.
pub fn make(folder: &Path, build: &Path, prefix: &str, opt: &str) -> Result<Built, Error> {
    let build = absolute(build)?;
    let mut command = Command::new("make");
    command
        .arg("-s")
        .arg("-C")
        .arg(folder)
        .arg(format!("OPT={opt}"))
        .arg(format!("BUILD={}", build.display()));
    run(&mut command, "make")?;
    Ok(Built {
        library: build.join(format!("lib{prefix}.a")),
        example: build.join("example"),
    })
}

/// Instructions per solve of the emitted example on the spec's default
/// parameters: `solves` warm-started solves under
/// `valgrind --tool=callgrind --toggle-collect=<prefix>_solve`, so only what
/// runs inside `<prefix>_solve` counts, divided by `solves`.
pub fn callgrind_instructions_per_solve(
    built: &Built,
    prefix: &str,
    solves: u32,
) -> Result<f64, Error> {
    if solves == 0 {
        return Err(Error::Usage(
            "callgrind: expected at least one solve".into(),
        ));
    }
    let out = built.example.with_file_name("callgrind.out");
    let mut command = Command::new("valgrind");
    command
        .arg("--tool=callgrind")
        .arg(format!("--toggle-collect={prefix}_solve"))
        .arg(format!("--callgrind-out-file={}", out.display()))
        .arg(&built.example)
        .arg(solves.to_string());
    run(&mut command, "valgrind")?;
    let text = std::fs::read_to_string(&out).map_err(Error::io(&out))?;
    let total = callgrind_total(&text).ok_or_else(|| Error::Tool {
        tool: "valgrind".into(),
        message: format!(
            "{}: no `summary:` or `totals:` line of instructions",
            out.display()
        ),
    })?;
    Ok(total as f64 / f64::from(solves))
}

/// Whether `valgrind` can be run.
pub fn valgrind_available() -> bool {
    Command::new("valgrind")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// The instruction total of a callgrind output file (first event: Ir).
fn callgrind_total(text: &str) -> Option<u64> {
    let line = text
        .lines()
        .find(|l| l.starts_with("summary:"))
        .or_else(|| text.lines().find(|l| l.starts_with("totals:")))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn absolute(path: &Path) -> Result<PathBuf, Error> {
    std::path::absolute(path).map_err(Error::io(path))
}

fn run(command: &mut Command, what: &str) -> Result<(), Error> {
    let output = command.output().map_err(|e| Error::Tool {
        tool: what.to_string(),
        message: format!("cannot run it: {e}"),
    })?;
    if output.status.success() {
        return Ok(());
    }
    Err(Error::Tool {
        tool: what.to_string(),
        message: format!(
            "failed ({}): {}",
            output.status,
            String::from_utf8_lossy(&output.stderr).trim()
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_summary_line() {
        let text = "events: Ir\nfl=x\n0 5\nsummary: 123456\ntotals: 123456\n";
        assert_eq!(callgrind_total(text), Some(123456));
        assert_eq!(callgrind_total("events: Ir\n"), None);
    }
}
