//! Where a warm solve's instructions go on the emulated Cortex-M4F: the
//! phases and the kinds of instruction of the traced builds (the parent
//! module's doc says how).

use super::*;

/// The solvers counted per phase, in f32 (the C, the fused C, the Rust): the
/// Crazyflie, whose f32 Rust is the one compared with tinympc-rs. A trace
/// is about 6 M lines of qemu's log per build (13 solves); every model
/// would be about ten times that.
pub(super) const PHASE_MODELS: &[&str] = &["crazyflie"];

/// Which source file is the solver's in a line table, and where to read it.
pub(super) enum Source<'a> {
    /// The emitted C file: its name (the cached object may have been
    /// compiled in another folder with the same contents), read here.
    C(&'a Path),
    /// The generated Rust module: the path in the line table ends so.
    Rust(String),
}

impl Source<'_> {
    fn matches(&self, file: &str) -> bool {
        match self {
            Source::C(path) => Path::new(file).file_name() == path.file_name(),
            Source::Rust(tail) => file.ends_with(tail.as_str()),
        }
    }
}

/// Each line's function and section in the solver's source: the function
/// the line is in and the last section comment before it in that function
/// (the description's comments, which name each equation: `/* ... */` in C,
/// `// ...` in Rust; doc comments are not sections).
pub(super) fn source_sections(text: &str) -> Vec<(String, String)> {
    let mut function = String::new();
    let mut section = String::new();
    let mut lines = vec![(String::new(), String::new())];
    for line in text.lines() {
        let trimmed = line.trim_start();
        let rust_fn = ["pub fn ", "fn ", "pub const fn ", "const fn "]
            .iter()
            .find_map(|p| trimmed.strip_prefix(p));
        let c_fn = (!line.starts_with([' ', '\t', '/', '#', '{', '}', '*'])
            && line.contains('(')
            && !line.trim_end().ends_with(';'))
        .then(|| {
            line.split('(')
                .next()
                .and_then(|head| head.split_whitespace().last())
        })
        .flatten();
        if let Some(name) = rust_fn
            .map(|r| r.split(['(', '<']).next().unwrap_or(r))
            .or(c_fn)
        {
            function = name.trim_start_matches('*').to_string();
            section.clear();
        } else if let Some(comment) = trimmed.strip_prefix("/*") {
            section = comment.trim_end().trim_end_matches("*/").trim().to_string();
        } else if let Some(comment) = trimmed.strip_prefix("//")
            && !comment.starts_with(['/', '!'])
        {
            section = comment.trim().to_string();
        }
        lines.push((function.clone(), section.clone()));
    }
    lines
}

/// The functions of a solve (`solve_with_iterations`/`<prefix>_solve_iterations`
/// and what it calls); instructions in the solver's other functions (the
/// firmware's `Params::zeroed`, the harness's parameter setters) run
/// outside the counted window.
pub(super) const SOLVE_FUNCTIONS: [&str; 8] = [
    "solve_with_iterations",
    "solve_iterations",
    "check_params",
    "status",
    "last_status",
    "start",
    "iterate",
    "finish",
];

/// The phase of a line of `function` in `section`. The iteration's sections
/// are the description's: the stage terms of the Newton system (Phi_k,
/// the stage's pieces of Y and beta) are computed stage by stage inside
/// the factorisation (Schur: one section, "stage k+1: soft rows
/// eliminated, Phi = L D L', its pieces of Y and beta; then block k of Y's
/// L D L' and the forward solve"; Riccati: its backward recursion, whose
/// stage system is those terms), so those are one phase; Riccati's forward
/// pass is the step; the residual is the line search's, measured at the
/// trial point it moves to.
pub(super) fn phase_of(function: &str, section: &str) -> &'static str {
    let is = |f: &str| function == f || function.ends_with(&format!("_{f}"));
    let starts = |prefixes: &[&str]| prefixes.iter().any(|p| section.starts_with(p));
    if is("iterate") {
        if starts(&[
            "soft rows eliminated",
            "stage k+1",
            "Riccati, backward",
            "Riccati, stage T",
        ]) {
            "Newton system and factorisation"
        } else if starts(&[
            "back substitution",
            "Newton step",
            "Riccati, forward",
            "stage T's ds, dt",
        ]) {
            "step"
        } else if starts(&[
            "line search",
            "residual at the trial step",
            "move to the trial point",
            "residual norms at the new point",
        ]) {
            "line search"
        } else {
            "iteration, other"
        }
    } else if is("start") {
        "start"
    } else if is("finish") {
        "finish"
    } else if SOLVE_FUNCTIONS.iter().any(|f| is(f)) {
        "check and call"
    } else {
        "outside the solve"
    }
}

/// The phases in the order of a solve, as printed and written.
pub(super) const PHASES: [&str; 6] = [
    "check and call",
    "start",
    "Newton system and factorisation",
    "step",
    "line search",
    "finish",
];

/// The class of an instruction by its mnemonic: what the instructions of a
/// phase are spent on.
pub(super) fn class_of(mnemonic: &str) -> &'static str {
    let m = mnemonic.split('.').next().unwrap_or(mnemonic);
    match m {
        "vldr" | "vldmia" | "vldmdb" | "vpop" => "FP load",
        "vstr" | "vstmia" | "vstmdb" | "vpush" => "FP store",
        "vadd" | "vsub" | "vmul" | "vnmul" | "vmla" | "vmls" | "vnmla" | "vnmls" | "vfma"
        | "vfms" | "vfnma" | "vfnms" | "vneg" | "vabs" | "vdiv" | "vsqrt" => "FP arithmetic",
        _ if m.starts_with('v') => "FP move, compare, convert",
        "ldr" | "ldrb" | "ldrh" | "ldrd" | "ldrsb" | "ldrsh" | "ldm" | "ldmia" | "ldmdb"
        | "pop" => "integer load",
        "str" | "strb" | "strh" | "strd" | "stm" | "stmia" | "stmdb" | "push" => "integer store",
        "b" | "bl" | "bx" | "blx" | "cbz" | "cbnz" | "tbb" | "tbh" | "beq" | "bne" | "bcs"
        | "bcc" | "bhs" | "blo" | "bmi" | "bpl" | "bvs" | "bvc" | "bhi" | "bls" | "bge" | "blt"
        | "bgt" | "ble" => "branch",
        _ if m.starts_with("it") => "branch",
        _ => "integer arithmetic (addresses, counters)",
    }
}

/// The instruction classes in the order printed.
pub(super) const CLASSES: [&str; 8] = [
    "FP load",
    "FP store",
    "FP arithmetic",
    "FP move, compare, convert",
    "integer load",
    "integer store",
    "integer arithmetic (addresses, counters)",
    "branch",
];

/// Instructions executed per address by `firmware` counting the commands of
/// `file`, and the SysTick ticks of each solve: qemu's log of every
/// translation block it runs (`-d exec,nochain`) with one instruction per
/// block (`-singlestep`), read as it comes. The guest and its `-icount`
/// clock are the counting run's, so its ticks must be the counted ones.
pub(super) fn trace(firmware: Firmware, name: &str, file: &str) -> (Vec<u64>, HashMap<u32, u64>) {
    let args = firmware.args(name, file, true);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let extra = ["-singlestep", "-d", "exec,nochain"];
    let (stdout, (pcs, unexpected), status) = qemu_run(firmware.elf(), &args, &extra, |stderr| {
        let mut pcs: HashMap<u32, u64> = HashMap::new();
        let mut unexpected = String::new();
        for line in BufReader::new(stderr).lines() {
            let line = line?;
            // `Trace 0: <host code> [<cs base>/<pc>/<flags>/<cflags>] <symbol>`
            let pc = line
                .strip_prefix("Trace ")
                .and_then(|rest| rest.split_once('['))
                .and_then(|(_, fields)| fields.split('/').nth(1))
                .and_then(|pc| u32::from_str_radix(pc, 16).ok());
            match pc {
                Some(pc) => *pcs.entry(pc).or_insert(0) += 1,
                // A chain left before a block runs (an interrupt or the
                // clock): the block is logged when it does run.
                None if line.starts_with("Stopped execution of TB chain") => {}
                // A block redone after it read the SysTick's registers
                // (-icount's I/O): only the clock reads around a solve.
                None if line.starts_with("cpu_io_recompile: rewound") => {}
                None if unexpected.len() < 4096 => {
                    unexpected.push_str(&line);
                    unexpected.push('\n');
                }
                None => {}
            }
        }
        Ok((pcs, unexpected))
    })
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        status.success() && unexpected.is_empty(),
        "{name}: the traced run exited with {status}:\n{unexpected}"
    );
    let ticks = stdout
        .lines()
        .map(
            |line| match line.split_whitespace().collect::<Vec<_>>()[..] {
                ["C", ticks, _] => ticks.parse().expect("C ticks"),
                _ => panic!("{name}: unexpected line {line:?} of the traced run"),
            },
        )
        .collect();
    (ticks, pcs)
}

/// `(address, frames)` of each of `addresses` in `elf`'s line table
/// (`arm-none-eabi-addr2line -a -i`: the innermost frame first, then the
/// functions it is inlined into), each frame `(file, line)`.
pub(super) fn line_table(elf: &Path, addresses: &[u32]) -> HashMap<u32, Vec<(String, usize)>> {
    let mut child = Command::new("arm-none-eabi-addr2line")
        .args(["-a", "-i", "-e"])
        .arg(elf)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("run arm-none-eabi-addr2line");
    let mut stdin = child.stdin.take().expect("piped stdin");
    let input: String = addresses.iter().map(|a| format!("{a:#x}\n")).collect();
    let writer = std::thread::spawn(move || stdin.write_all(input.as_bytes()));
    let output = child.wait_with_output().expect("addr2line's output");
    writer.join().expect("the writer").expect("write addresses");
    let mut table: HashMap<u32, Vec<(String, usize)>> = HashMap::new();
    let mut current = None;
    for line in String::from_utf8_lossy(&output.stdout).lines() {
        if let Some(hex) = line.strip_prefix("0x") {
            current = u32::from_str_radix(hex, 16).ok();
            table.entry(current.expect("an address")).or_default();
        } else if let (Some(address), Some((file, rest))) = (current, line.rsplit_once(':')) {
            let number = rest.split_whitespace().next().and_then(|n| n.parse().ok());
            if let Some(number) = number {
                table
                    .get_mut(&address)
                    .expect("an address line first")
                    .push((file.to_string(), number));
            }
        }
    }
    table
}

/// Where a warm solve's instructions go, per phase and per section of the
/// description, with the classes of the instructions (loads, stores,
/// arithmetic...), printed and returned as the row's `phases`.
///
/// How: `firmware` is a build of the same code with a line table (the C
/// with `-g`, the Rust with `line-tables-only`; neither changes the code,
/// and every traced solve must take the counted build's instructions,
/// `count.warm`, to the tick). qemu counts the instructions run at each
/// address ([`trace`]) on the counting run's closed loop, once whole (a
/// cold solve and the warm ones) and once the cold solve alone: the
/// difference over the warm solves is per warm solve, the firmware's own
/// parsing and printing included. Each address is then the line of the
/// solver it was compiled from (the innermost frame in the solver's
/// source, addr2line), each line its function and section (the last
/// section comment before it, [`source_sections`]), each section its
/// phase ([`phase_of`]); the instructions that are no line of the solver's
/// (the firmware's parsing, library calls, the SysTick reads around the
/// solve) are left out, and the count's mean less the phases is printed as
/// "not the solver's lines" (memcpy, the clock reads, calls). With -O2
/// code moves between neighbouring lines, so a section's count is right to
/// the instructions scheduled across its border.
///
/// This leaves the solver's code and bits alone (another build only adds
/// a line table), and maps every instruction to the description's sections
/// rather than only to functions (the emitted C and Rust keep `start`,
/// `iterate` and `finish`, but the iteration is one function).
pub(super) fn phase_study(
    firmware: Firmware,
    dir: &Path,
    name: &str,
    label: &str,
    count: &Count,
    source: Source,
) -> serde_json::Value {
    let problem = load_model(name);
    let iterations = problem.settings.iterations as u32;
    let steps: Vec<Step> = counted_loop(&problem)
        .into_iter()
        .map(|params| Step::Solve {
            params,
            iterations,
            step_by_step: false,
        })
        .collect();
    let tag = label.replace([',', ' '], "");
    let all = input_file(
        dir,
        &format!("{name}-{tag}-trace.txt"),
        &stdin_text(&problem, &steps),
    );
    let cold = input_file(
        dir,
        &format!("{name}-{tag}-trace-cold.txt"),
        &stdin_text(&problem, &steps[..1]),
    );
    let started = Instant::now();
    let (ticks, whole) = trace(firmware, name, &all);
    let (cold_ticks, first) = trace(firmware, name, &cold);
    let traced: Vec<u64> = ticks[1..]
        .iter()
        .map(|t| t * INSTRUCTIONS_PER_TICK)
        .collect();
    // One tick either way: single-stepping moves the clock's phase
    // against the solve's start (the SysTick reads are redone).
    assert!(
        traced.len() == count.warm.len()
            && traced
                .iter()
                .zip(&count.warm)
                .all(|(a, b)| a.abs_diff(*b) <= INSTRUCTIONS_PER_TICK),
        "{name} ({label}): the build with a line table runs other instructions than the \
         counted one: {traced:?} against {:?}",
        count.warm
    );
    assert!(
        cold_ticks.len() == 1 && cold_ticks[0].abs_diff(ticks[0]) <= 1,
        "{name} ({label}): the cold solve"
    );
    let solves = traced.len() as f64;
    let per_solve: HashMap<u32, f64> = whole
        .iter()
        .map(|(pc, n)| {
            let warm = n.saturating_sub(first.get(pc).copied().unwrap_or(0));
            (*pc, warm as f64 / solves)
        })
        .filter(|(_, n)| *n > 0.0)
        .collect();
    let mut addresses: Vec<u32> = per_solve.keys().copied().collect();
    addresses.sort_unstable();
    let table = line_table(firmware.elf(), &addresses);
    // The solver's source, named by the line table.
    let path = match &source {
        Source::C(path) => path.to_path_buf(),
        Source::Rust(_) => table
            .values()
            .flatten()
            .find(|(file, _)| source.matches(file))
            .map(|(file, _)| PathBuf::from(file))
            .unwrap_or_else(|| panic!("{name} ({label}): no line of the solver in the trace")),
    };
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let lines = source_sections(&text);
    // The mnemonic of each traced address, from the same ELF.
    let (low, high) = (addresses[0], addresses[addresses.len() - 1]);
    let output = Command::new(OBJDUMP)
        .args(["-d", "--no-show-raw-insn"])
        .arg(format!("--start-address={low:#x}"))
        .arg(format!("--stop-address={:#x}", high + 4))
        .arg(firmware.elf())
        .output()
        .expect("run arm-none-eabi-objdump");
    let listing = String::from_utf8_lossy(&output.stdout);
    let mnemonics: HashMap<u32, &str> = instructions(&listing).collect();

    let mut phases: BTreeMap<&str, (f64, BTreeMap<&str, f64>)> = BTreeMap::new();
    let mut sections: BTreeMap<(String, String), f64> = BTreeMap::new();
    for (pc, n) in &per_solve {
        let frame = table
            .get(pc)
            .into_iter()
            .flatten()
            .find(|(file, _)| source.matches(file));
        let Some((_, line)) = frame else { continue };
        let (function, section) = &lines[(*line).min(lines.len() - 1)];
        let phase = phase_of(function, section);
        if phase == "outside the solve" {
            continue;
        }
        let class = class_of(mnemonics.get(pc).copied().unwrap_or("?"));
        let entry = phases.entry(phase).or_default();
        entry.0 += n;
        *entry.1.entry(class).or_default() += n;
        // A section's stages are one row: "...: stage 0", "...: stages 1..9".
        let section = section
            .rsplit_once(": stage")
            .map_or(section.as_str(), |(head, _)| head);
        *sections
            .entry((function.clone(), section.to_string()))
            .or_default() += n;
    }
    let attributed: f64 = phases.values().map(|(n, _)| n).sum();
    let rest = count.mean - attributed;

    println!(
        "\n{name} ({label}, f32) per warm solve ({solves} solves traced in {:.0?}): \
         {:.0} instructions counted",
        started.elapsed(),
        count.mean
    );
    let short = |c: &str| c.split(" (").next().unwrap_or(c).to_string();
    println!(
        "| phase | instructions | share | {} |",
        CLASSES.map(short).join(" | ")
    );
    println!("|---|---:|---:|{}", "---:|".repeat(CLASSES.len()));
    let mut rows = Vec::new();
    for phase in PHASES.iter().chain(["iteration, other"].iter()) {
        let Some((n, classes)) = phases.get(phase) else {
            continue;
        };
        let cells: Vec<String> = CLASSES
            .iter()
            .map(|c| format!("{:.0}", classes.get(c).copied().unwrap_or(0.0)))
            .collect();
        println!(
            "| {phase} | {n:.0} | {:.1}% | {} |",
            100.0 * n / count.mean,
            cells.join(" | ")
        );
        rows.push(serde_json::json!({
            "phase": phase,
            "instructions": n,
            "per_iteration": matches!(
                *phase,
                "Newton system and factorisation" | "step" | "line search" | "iteration, other"
            ).then(|| n / f64::from(iterations)),
            "classes": classes,
        }));
    }
    println!(
        "| not the solver's lines | {rest:.0} | {:.1}% |{}",
        100.0 * rest / count.mean,
        " |".repeat(CLASSES.len())
    );
    println!("| section (function: comment) | instructions per warm solve |");
    println!("|---|---:|");
    let mut by_size: Vec<(&(String, String), &f64)> = sections.iter().collect();
    by_size.sort_by(|a, b| b.1.total_cmp(a.1));
    let mut section_rows = Vec::new();
    for ((function, section), n) in by_size {
        if *n >= 0.005 * count.mean {
            println!("| {function}: {section} | {n:.0} |");
        }
        section_rows.push(serde_json::json!({
            "function": function,
            "section": section,
            "instructions": n,
        }));
    }
    serde_json::json!({
        "build": label,
        "traced_solves": traced.len(),
        "iterations": iterations,
        "counted_mean": count.mean,
        "not_solver_lines": rest,
        "phases": rows,
        "sections": section_rows,
    })
}

/// The object compiled with `-g` has the same code as the one without:
/// the same disassembly, relocations included.
pub(super) fn same_code(plain: &Path, lines: &Path) {
    let code = |object: &Path| {
        let text = disassembly(object);
        let start = text.find("Disassembly of section").expect("a disassembly");
        text[start..].to_string()
    };
    assert!(
        code(plain) == code(lines),
        "{} and {}: -g changed the code",
        plain.display(),
        lines.display()
    );
}
