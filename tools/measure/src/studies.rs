//! The studies that once printed only text: the generator's budgets
//! (`codegen/examples/budgets.rs`), f32 at small kappa
//! (`f32_at_small_kappa_is_as_close_to_the_optimum_as_f64` of
//! `tests/tests/suite/f32_accuracy.rs`) and the flops of one Newton iteration by
//! section (`codegen/examples/describe_stats.rs`). Each writes
//! `measurements/<name>.json` into cargo's target folder beside its text;
//! the sources here run it, read the file and render its tables.

use std::path::PathBuf;

use serde_json::Value;

use crate::provenance::Provenance;
use crate::run_for_json;
use crate::tables::{Table, field, grouped, list, micros, num, opt, text};

/// The generator's budgets: the masses family at N = 6, 12, 24 and the axis model.
pub const BUDGETS_COMMAND: &str =
    "cargo run --release -p fastmpc-codegen --features clarabel --example budgets";
/// The kernel thresholds: small masses with every block on loop kernels,
/// as `auto` decides and unrolled, C only.
pub const BUDGETS_KERNELS_COMMAND: &str = "cargo run --release -p fastmpc-codegen --features clarabel --example budgets -- --masses 4,6,8 --kernels always,auto,never --no-rust";
/// f32 at small kappa on 500-step closed loops (`FASTMPC_FULL_TESTS=1`).
pub const F32_SMALL_KAPPA_COMMAND: &str = "FASTMPC_FULL_TESTS=1 cargo test --release -p fastmpc-tests --test suite -- --ignored f32_at_small_kappa";
/// The same on 100-step loops (`--quick`).
pub const F32_SMALL_KAPPA_QUICK_COMMAND: &str =
    "cargo test --release -p fastmpc-tests --test suite -- --ignored f32_at_small_kappa";
/// The flops of one iteration by section, for the shipped models with both factorisations.
pub const FLOPS_BY_SECTION_COMMAND: &str =
    "cargo run --release -p fastmpc-codegen --example describe_stats -- --sections";

/// The budgets the generator was held to (issue 9): generate time, `gcc
/// -O2` time and peak memory, Cortex-M4F `.text`, and the least speed-up
/// over Clarabel's solve-only time.
const GENERATE_SECONDS: f64 = 5.0;
const GCC_SECONDS: f64 = 30.0;
const GCC_GIGABYTES: f64 = 1.0;
const TEXT_KILOBYTES: f64 = 400.0;
const CLARABEL_RATIO: f64 = 10.0;

/// Where the studies write their JSON: `measurements/` in cargo's target
/// folder, `CARGO_TARGET_DIR` when it is set (the commands run with this
/// environment, from the workspace root), else `target`.
pub fn measurements_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .filter(|d| !d.is_empty())
        .map_or_else(|| PathBuf::from("target"), PathBuf::from)
        .join("measurements")
}

/// Runs `command` for the one JSON file `name` it writes into [`measurements_dir`].
fn run_study(p: &mut Provenance, command: &str, name: &str) -> Result<Value, String> {
    let file = measurements_dir().join(name);
    let mut files = run_for_json(p, command, &[file])?;
    Ok(files.remove(0))
}

/// HPIPM on the budgets' problems, by hand (`tools/peers/hpipm/README.md`):
/// run when `PEERS` names the folder with its checkouts.
pub const HPIPM_COMMAND: &str = "sh tools/peers/hpipm/run.sh";

/// The `budgets` and `budgets-kernels` blocks, each from its own run, and
/// between them, when `PEERS` is set, HPIPM on the same problems
/// (`budgets-hpipm`), so that it runs in the budgets' window.
pub fn measure_budgets() -> Result<Vec<(&'static str, String)>, String> {
    let mut blocks = Vec::new();
    let mut p = Provenance::start();
    let main = run_study(&mut p, BUDGETS_COMMAND, "budgets.json")?;
    blocks.push(("budgets", format!("{}\n{}", p.header(), budgets(&main)?)));
    if std::env::var_os("PEERS").is_some_and(|d| !d.is_empty()) {
        let started = p.started.clone();
        let mut q = Provenance::start();
        let args: Vec<&str> = HPIPM_COMMAND.split_whitespace().collect();
        let lines = q.run_json_lines(&args)?;
        let body = hpipm_beside_budgets(&main, &lines, &started)?;
        blocks.push(("budgets-hpipm", format!("{}\n{body}", q.header())));
    } else {
        eprintln!(
            "fastmpc-measure: PEERS is not set, so HPIPM is not run and its block is left as it is (tools/peers/hpipm/README.md)"
        );
    }
    let mut p = Provenance::start();
    let v = run_study(&mut p, BUDGETS_KERNELS_COMMAND, "budgets.json")?;
    blocks.push((
        "budgets-kernels",
        format!("{}\n{}", p.header(), budgets(&v)?),
    ));
    Ok(blocks)
}

/// HPIPM's solve times (`run.sh`'s lines) beside the budgets run `budgets`
/// (started at `started`) on the same problems: per problem HPIPM's
/// SPEED_ABS, SPEED and BALANCE (minimum and median of its solve call, its
/// iterations) and our Rust and C per solve as a share of SPEED_ABS.
pub fn hpipm_beside_budgets(
    budgets: &Value,
    lines: &[Value],
    started: &str,
) -> Result<String, String> {
    let mut t = Table::new(&[
        ("problem", false),
        ("n, m, T", false),
        ("HPIPM SPEED_ABS (us)", true),
        ("SPEED (us)", true),
        ("BALANCE (us)", true),
        ("HPIPM iterations", true),
        ("generated Rust (us)", true),
        ("Rust / SPEED_ABS", true),
        ("generated C (us)", true),
        ("C / SPEED_ABS", true),
    ]);
    let ours = list(budgets, "rows")?;
    let mut problems: Vec<String> = Vec::new();
    for l in lines {
        let name = text(l, "problem")?;
        if !problems.contains(&name) {
            problems.push(name);
        }
    }
    for name in problems {
        let of = |mode: &str| {
            lines.iter().find(|l| {
                text(l, "problem").ok().as_deref() == Some(name.as_str())
                    && text(l, "mode").ok().as_deref() == Some(mode)
            })
        };
        let time = |mode: &str| -> Result<String, String> {
            match of(mode) {
                Some(l) => Ok(format!(
                    "{} ({})",
                    micros(num(l, "min_us")?),
                    micros(num(l, "median_us")?)
                )),
                None => Ok("-".into()),
            }
        };
        let Some(abs) = of("SPEED_ABS") else {
            return Err(format!("run.sh printed no SPEED_ABS line for {name}"));
        };
        if num(abs, "status")? != 0.0 {
            return Err(format!("HPIPM's status on {name} is not 0: {abs}"));
        }
        let hpipm = num(abs, "min_us")?;
        let row = ours.iter().find(|r| {
            text(r, "model").ok().as_deref() == Some(name.as_str())
                && text(r, "kernels").ok().as_deref() == Some("auto")
        });
        let share = |key: &str| -> Result<(String, String), String> {
            match row
                .map(|r| field(r, key))
                .transpose()?
                .and_then(Value::as_f64)
            {
                Some(x) => Ok((micros(x), format!("{:.2}", x / hpipm))),
                None => Ok(("-".into(), "-".into())),
            }
        };
        let (rust, rust_share) = share("rust_micros_per_solve")?;
        let (c, c_share) = share("c_micros_per_solve")?;
        let iterations = ["SPEED_ABS", "SPEED", "BALANCE"]
            .iter()
            .filter_map(|m| {
                of(m)
                    .and_then(|l| l.get("iterations"))
                    .and_then(Value::as_f64)
            })
            .map(|i| format!("{i:.0}"))
            .collect::<Vec<_>>()
            .join(", ");
        t.push(vec![
            format!("`{name}`"),
            format!(
                "{}, {}, {}",
                count(abs, "n")?,
                count(abs, "m")?,
                count(abs, "T")?
            ),
            time("SPEED_ABS")?,
            time("SPEED")?,
            time("BALANCE")?,
            iterations,
            rust,
            rust_share,
            c,
            c_share,
        ]);
    }
    Ok(format!(
        "HPIPM's solve call alone, a cold start each, minimum (median) over about 1.5 s of calls, its modes' defaults; beside it the generated solvers' times per solve of the budgets run that started at {started} (the table above: cold starts, the spec's K Newton steps), as a share of HPIPM's SPEED_ABS minimum. HPIPM solves each QP to convergence (status 0 on every call); ours take K barrier steps, so this compares the work of one MPC step, not one answer.\n\n{}",
        t.render()
    ))
}

/// The `f32-small-kappa` block (100-step loops with `quick`).
pub fn measure_f32_small_kappa(quick: bool) -> Result<Vec<(&'static str, String)>, String> {
    let command = if quick {
        F32_SMALL_KAPPA_QUICK_COMMAND
    } else {
        F32_SMALL_KAPPA_COMMAND
    };
    let mut p = Provenance::start();
    let v = run_study(&mut p, command, "f32-small-kappa.json")?;
    Ok(vec![(
        "f32-small-kappa",
        format!("{}\n{}", p.header(), f32_small_kappa(&v)?),
    )])
}

/// The `flops-by-section` block.
pub fn measure_flops_by_section() -> Result<Vec<(&'static str, String)>, String> {
    let mut p = Provenance::start();
    let v = run_study(&mut p, FLOPS_BY_SECTION_COMMAND, "flops-by-section.json")?;
    Ok(vec![(
        "flops-by-section",
        format!("{}\n{}", p.header(), flops_by_section(&v)?),
    )])
}

/// A whole number of a JSON field, as text.
fn count(v: &Value, path: &str) -> Result<String, String> {
    num(v, path).map(|x| format!("{x:.0}"))
}

/// `budgets.json` of `codegen/examples/budgets.rs`: one row per solver,
/// each solve time beside Clarabel's on the same QP as a speed-up, then
/// which rows are outside the budgets.
pub fn budgets(v: &Value) -> Result<String, String> {
    let rows = list(v, "rows")?;
    if rows.is_empty() {
        return Err("budgets.json has no rows".into());
    }
    let mut t = Table::new(&[
        ("model", false),
        ("n, m, T", false),
        ("kernels", false),
        ("factorisation", false),
        ("generate (s)", true),
        ("C (KB)", true),
        ("gcc -O2 (s)", true),
        ("gcc peak (MB)", true),
        ("M4F .text (KB)", true),
        ("Rust crate build (s)", true),
        ("flops/solve", true),
        ("C (us/solve)", true),
        ("Clarabel solve-only (us)", true),
        ("C x Clarabel", true),
        ("Rust (us/solve)", true),
        ("Rust x Clarabel", true),
        ("C GFlop/s", true),
        ("Rust GFlop/s", true),
    ]);
    // The solves' flop rates against the core's peak of the same build.
    let peak = field(v, "peak")
        .ok()
        .and_then(|p| p.get("multiply_add_gflops"))
        .and_then(Value::as_f64);
    let rate = |flops: f64, micros: f64| {
        let g = flops / micros / 1e3;
        match peak {
            Some(p) => format!("{g:.1} ({:.0} %)", 100.0 * g / p),
            None => format!("{g:.1}"),
        }
    };
    let mut outside = Vec::new();
    for r in rows {
        let name = format!("`{}` ({})", text(r, "model")?, text(r, "kernels")?);
        let clarabel = num(r, "clarabel_micros_per_solve")?;
        let c = num(r, "c_micros_per_solve")?;
        let rust = field(r, "rust_micros_per_solve")?.as_f64();
        let ratio = |x: f64| format!("{:.1}x", clarabel / x);
        let (generate, gcc, peak) = (
            num(r, "generate_seconds")?,
            num(r, "gcc_o2_seconds")?,
            num(r, "gcc_o2_peak_mb")?,
        );
        let text_kb = num(r, "m4f_text_bytes")? / 1e3;
        let flops = num(r, "flops_per_solve")?;
        let mut over = Vec::new();
        if generate > GENERATE_SECONDS {
            over.push(format!("generate {generate:.2} s"));
        }
        if gcc > GCC_SECONDS {
            over.push(format!("gcc -O2 {gcc:.1} s"));
        }
        if peak > 1e3 * GCC_GIGABYTES {
            over.push(format!("gcc -O2 {peak:.0} MB"));
        }
        if text_kb > TEXT_KILOBYTES {
            over.push(format!(".text {text_kb:.0} KB"));
        }
        if clarabel / c < CLARABEL_RATIO {
            over.push(format!("C {:.1}x Clarabel", clarabel / c));
        }
        if let Some(rust) = rust.filter(|&x| clarabel / x < CLARABEL_RATIO) {
            over.push(format!("Rust {:.1}x Clarabel", clarabel / rust));
        }
        if !over.is_empty() {
            outside.push(format!("{name}: {}", over.join(", ")));
        }
        t.push(vec![
            format!("`{}`", text(r, "model")?),
            format!(
                "{}, {}, {}",
                count(r, "nx")?,
                count(r, "nu")?,
                count(r, "horizon")?
            ),
            text(r, "kernels")?,
            text(r, "factorization")?,
            format!("{generate:.2}"),
            format!("{:.0}", num(r, "c_bytes")? / 1e3),
            format!("{gcc:.1}"),
            format!("{peak:.0}"),
            format!("{text_kb:.0}"),
            opt(r, "rust_build_seconds", |x| format!("{x:.1}"))?,
            grouped(flops),
            micros(c),
            micros(clarabel),
            ratio(c),
            opt(r, "rust_micros_per_solve", micros)?,
            rust.map_or("-".into(), ratio),
            rate(flops, c),
            rust.map_or("-".into(), |x| rate(flops, x)),
        ]);
    }
    let verdict = if outside.is_empty() {
        "Every row is within the budgets.".to_string()
    } else {
        format!("Outside the budgets: {}.", outside.join("; "))
    };
    let peak_line = match field(v, "peak") {
        Ok(p) => format!(
            " This core's peak on the build's vector features ({}; generated Rust built with `RUSTFLAGS=\"{}\"`), {} chains of {} doubles of independent multiply-adds: {:.1} GFlop/s as a multiplication and an addition, {}; GFlop/s below are flops per solve over time per solve, with their share of the first.",
            text(p, "vector_features")?,
            text(p, "rust_flags")?,
            count(p, "chains")?,
            count(p, "lanes")?,
            num(p, "multiply_add_gflops")?,
            p.get("fused_gflops")
                .and_then(Value::as_f64)
                .map_or("the build has no FMA".to_string(), |f| format!(
                    "{f:.1} GFlop/s fused"
                )),
        ),
        Err(_) => String::new(),
    };
    Ok(format!(
        "Each solve a cold start (`reset`, `solve`) on the default parameters, the fastest of {} batches of about {} s; host C `{}`, Cortex-M4F `{}`.{peak_line}\n\n{}\nBudgets: generate <= {GENERATE_SECONDS} s, gcc -O2 <= {GCC_SECONDS} s and {GCC_GIGABYTES} GB, M4F .text <= {TEXT_KILOBYTES} KB, >= {CLARABEL_RATIO}x Clarabel solve-only. {verdict}\n",
        count(v, "batches")?,
        num(v, "batch_seconds")?,
        text(v, "host_compiler")?,
        text(v, "m4f_compiler")?,
        t.render(),
    ))
}

/// `f32-small-kappa.json` of `f32_accuracy`: per model, kappa and K the
/// largest first-input error (relative to its range) of f32 against f64, of
/// f64 with its warm start rounded to f32 against f64, and of each against
/// the optimum, with how many f64 solves had not converged.
pub fn f32_small_kappa(v: &Value) -> Result<String, String> {
    let rows = list(v, "rows")?;
    if rows.is_empty() {
        return Err("f32-small-kappa.json has no rows".into());
    }
    let mut t = Table::new(&[
        ("model", false),
        ("kappa", true),
        ("K", true),
        ("f32 vs f64", true),
        ("f64 with f32 warm start vs f64", true),
        ("f64 vs optimum", true),
        ("f32 vs optimum", true),
        ("f64 residual > 1", true),
    ]);
    let e = |r: &Value, path: &str| num(r, path).map(|x| format!("{x:.1e}"));
    let mut optimum_residual = 0.0f64;
    for r in rows {
        optimum_residual = optimum_residual.max(num(r, "optimum_residual_max")?);
        t.push(vec![
            format!("`{}`", text(r, "model")?),
            format!("{:.0e}", num(r, "kappa")?),
            count(r, "iterations")?,
            e(r, "f32_vs_f64_max")?,
            e(r, "f64_rounded_warm_start_vs_f64_max")?,
            e(r, "f64_vs_optimum_max")?,
            e(r, "f32_vs_optimum_max")?,
            format!(
                "{} of {}",
                count(r, "f64_unconverged")?,
                count(r, "solves")?
            ),
        ]);
    }
    Ok(format!(
        "Closed loops of {} steps per model; the largest first-input error over the loop, relative to the input's range. The optimum: f64 at {} iterations (residual at most {:.1e} on every solve).\n\n{}",
        count(v, "steps")?,
        count(v, "optimum_iterations")?,
        optimum_residual,
        t.render()
    ))
}

/// A section's heading without the stage group the description split it
/// into (`...: stage 0`, `...: stages 1..19`).
fn without_stages(section: &str) -> &str {
    if let Some((head, tail)) = section.rsplit_once(": stage") {
        let rest = tail.strip_prefix('s').unwrap_or(tail).trim_start();
        if !rest.is_empty() && rest.chars().all(|c| c.is_ascii_digit() || c == '.') {
            return head;
        }
    }
    section
}

/// Sections under this share of the iteration are summed into one row.
const SMALL_SHARE: f64 = 0.01;

/// `flops-by-section.json` of `describe_stats`: per model and
/// factorisation, the flops of one Newton iteration by section (the stage
/// groups of a section summed), the largest first, those under 1 % in one
/// row; fails when the sections do not add up to the iteration.
pub fn flops_by_section(v: &Value) -> Result<String, String> {
    let rows = list(v, "rows")?;
    if rows.is_empty() {
        return Err("flops-by-section.json has no rows".into());
    }
    let mut t = Table::new(&[
        ("model", false),
        ("n, m, T", false),
        ("factorisation", false),
        ("section of one Newton iteration", false),
        ("flops", true),
        ("share", true),
    ]);
    for r in rows {
        let (model, factorization) = (text(r, "model")?, text(r, "factorization")?);
        let case = format!("{model} ({factorization})");
        let total = num(r, "flops_per_iteration")?;
        let mut groups: Vec<(String, f64)> = Vec::new();
        for s in list(r, "sections")? {
            let name = without_stages(&text(s, "section")?).to_string();
            let flops = num(s, "flops")?;
            match groups.iter_mut().find(|(g, _)| *g == name) {
                Some((_, f)) => *f += flops,
                None => groups.push((name, flops)),
            }
        }
        let sum: f64 = groups.iter().map(|g| g.1).sum();
        if sum != total || total <= 0.0 {
            return Err(format!(
                "{case}: the sections add up to {sum} flops, the iteration has {total}"
            ));
        }
        // The largest first; a stable sort keeps the description's order on ties.
        groups.sort_by(|a, b| b.1.total_cmp(&a.1));
        let dims = format!(
            "{}, {}, {}",
            count(r, "nx")?,
            count(r, "nu")?,
            count(r, "horizon")?
        );
        let share = |f: f64| format!("{:.1} %", 100.0 * f / total);
        let mut row = |section: String, flops: f64| {
            t.push(vec![
                format!("`{model}`"),
                dims.clone(),
                factorization.clone(),
                section,
                grouped(flops),
                share(flops),
            ])
        };
        let (large, small): (Vec<_>, Vec<_>) =
            groups.into_iter().partition(|g| g.1 / total >= SMALL_SHARE);
        for (name, flops) in large {
            // `|` would end the cell (`||r||`).
            row(name.replace('|', "\\|"), flops);
        }
        if !small.is_empty() {
            let flops = small.iter().map(|g| g.1).sum();
            row(format!("{} sections under 1 % each", small.len()), flops);
        }
        row("**one iteration**".into(), total);
    }
    Ok(t.render())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn budgets_json(rows: Value) -> Value {
        json!({
            "options": {"masses": [6], "kernels": ["auto"], "axis": true, "rust": true},
            "batches": 5, "batch_seconds": 0.3,
            "host_compiler": "gcc -O2", "m4f_compiler": "arm-none-eabi-gcc -Os",
            "rows": rows,
        })
    }

    fn budgets_row(model: &str, gcc: f64, rust: Value) -> Value {
        json!({
            "model": model, "nx": 12, "nu": 3, "horizon": 30, "kernels": "auto",
            "factorization": "riccati", "generate_seconds": 0.034, "c_bytes": 374_400,
            "gcc_o2_seconds": gcc, "gcc_o2_peak_mb": 86.2, "m4f_text_bytes": 93_100,
            "rust_build_seconds": if rust.is_null() { Value::Null } else { json!(1.26) },
            "flops_per_solve": 1_561_389, "c_micros_per_solve": 142.0,
            "clarabel_micros_per_solve": 3017.0, "rust_micros_per_solve": rust,
        })
    }

    #[test]
    fn budgets_rows_show_the_speed_ups_and_the_budgets_kept() {
        let v = budgets_json(json!([budgets_row("masses6", 1.5, json!(121.0))]));
        let table = budgets(&v).unwrap();
        assert!(
            table.starts_with("Each solve a cold start (`reset`, `solve`) on the default parameters, the fastest of 5 batches of about 0.3 s; host C `gcc -O2`, Cortex-M4F `arm-none-eabi-gcc -Os`."),
            "{table}"
        );
        assert!(
            table.contains("| `masses6` | 12, 3, 30 | auto | riccati | 0.03 | 374 | 1.5 | 86 | 93 | 1.3 | 1 561 389 | 142 | 3017 | 21.2x | 121 | 24.9x |"),
            "{table}"
        );
        assert!(
            table.contains("Every row is within the budgets."),
            "{table}"
        );
    }

    #[test]
    fn budgets_give_each_solves_flop_rate_as_a_share_of_the_peak() {
        let mut v = budgets_json(json!([budgets_row("masses6", 1.5, json!(121.0))]));
        // Without a peak (older runs) the rates stand alone.
        let table = budgets(&v).unwrap();
        assert!(table.contains("| 24.9x | 11.0 | 12.9 |"), "{table}");
        v["peak"] = json!({
            "vector_features": "AVX2 and FMA", "rust_flags": "-C target-feature=+avx2,+fma",
            "chains": 12, "lanes": 4, "multiply_add_gflops": 44.0, "fused_gflops": null,
        });
        let table = budgets(&v).unwrap();
        // 1 561 389 flops in 142 us: 11.0 GFlop/s, 25 % of 44; in 121 us: 12.9, 29 %.
        assert!(
            table.contains("| 24.9x | 11.0 (25 %) | 12.9 (29 %) |"),
            "{table}"
        );
        assert!(
            table.contains(
                "44.0 GFlop/s as a multiplication and an addition, the build has no FMA;"
            ),
            "{table}"
        );
    }

    #[test]
    fn hpipm_stands_beside_the_budgets_rows_of_its_problems() {
        let v = budgets_json(json!([budgets_row("masses6", 1.5, json!(121.0))]));
        let line = |mode: &str, min: f64| {
            json!({"problem": "masses6", "n": 12, "m": 3, "T": 30, "mode": mode,
                   "min_us": min, "median_us": min + 10.0, "iterations": 6, "status": 0, "cost": 9.25})
        };
        let lines = [
            line("SPEED_ABS", 242.0),
            line("SPEED", 350.0),
            line("BALANCE", 450.0),
        ];
        let table = hpipm_beside_budgets(&v, &lines, "then").unwrap();
        // ours 121 and 142 us against 242: 0.50 and 0.59.
        assert!(
            table.contains("| `masses6` | 12, 3, 30 | 242 (252) | 350 (360) | 450 (460) | 6, 6, 6 | 121 | 0.50 | 142 | 0.59 |"),
            "{table}"
        );
        let mut broken = lines.clone();
        broken[0]["status"] = json!(3);
        assert!(
            hpipm_beside_budgets(&v, &broken, "then")
                .unwrap_err()
                .contains("status")
        );
        assert!(
            hpipm_beside_budgets(&v, &lines[1..], "then")
                .unwrap_err()
                .contains("SPEED_ABS")
        );
    }

    #[test]
    fn budgets_name_the_rows_outside_them() {
        let v = budgets_json(json!([
            budgets_row("masses8", 97.7, Value::Null),
            budgets_row("masses6", 1.5, json!(400.0)),
        ]));
        let table = budgets(&v).unwrap();
        assert!(
            table.contains("| `masses8` | 12, 3, 30 | auto | riccati | 0.03 | 374 | 97.7 | 86 | 93 | - | 1 561 389 | 142 | 3017 | 21.2x | - | - |"),
            "{table}"
        );
        assert!(
            table.contains("Outside the budgets: `masses8` (auto): gcc -O2 97.7 s; `masses6` (auto): Rust 7.5x Clarabel."),
            "{table}"
        );
        let mut big = budgets_row("masses6", 10.3, Value::Null);
        big["kernels"] = json!("never");
        big["gcc_o2_peak_mb"] = json!(1200.0);
        big["m4f_text_bytes"] = json!(411_000);
        big["c_micros_per_solve"] = json!(550.0);
        let table = budgets(&budgets_json(json!([big]))).unwrap();
        assert!(
            table.contains("Outside the budgets: `masses6` (never): gcc -O2 1200 MB, .text 411 KB, C 5.5x Clarabel."),
            "{table}"
        );
        assert!(budgets(&budgets_json(json!([]))).is_err());
        let err = budgets(&budgets_json(json!([{"model": "m"}]))).unwrap_err();
        assert!(err.contains("`kernels`"), "{err}");
    }

    #[test]
    fn f32_small_kappa_rows_and_the_optimum_checked() {
        let row = |kappa: f64, k: u32, residual: f64| {
            json!({
                "model": "ardrone_axis", "kappa": kappa, "iterations": k,
                "f32_vs_f64_max": 2.1e-2, "f64_rounded_warm_start_vs_f64_max": 1.23e-6,
                "f64_vs_optimum_max": 9.4e-2, "f32_vs_optimum_max": 9.36e-2,
                "f64_unconverged": 233, "solves": 500, "optimum_residual_max": residual,
            })
        };
        let v = json!({"steps": 500, "optimum_iterations": 60, "rows": [
            row(1e-4, 6, 3e-9), row(1e-5, 25, 4e-8),
        ]});
        let table = f32_small_kappa(&v).unwrap();
        assert!(
            table.starts_with("Closed loops of 500 steps per model;"),
            "{table}"
        );
        assert!(
            table.contains("f64 at 60 iterations (residual at most 4.0e-8 on every solve)"),
            "{table}"
        );
        assert!(
            table.contains(
                "| `ardrone_axis` | 1e-4 | 6 | 2.1e-2 | 1.2e-6 | 9.4e-2 | 9.4e-2 | 233 of 500 |"
            ),
            "{table}"
        );
        assert!(table.contains("| `ardrone_axis` | 1e-5 | 25 |"), "{table}");
        assert!(f32_small_kappa(&json!({"steps": 500, "rows": []})).is_err());
    }

    #[test]
    fn stage_groups_are_one_section() {
        assert_eq!(
            without_stages("move to the trial point: stage 0"),
            "move to the trial point"
        );
        assert_eq!(
            without_stages("back substitution for dnu: stages 1..19"),
            "back substitution for dnu"
        );
        assert_eq!(
            without_stages("Riccati, stage T: P_T = Qt_T"),
            "Riccati, stage T: P_T = Qt_T"
        );
        assert_eq!(
            without_stages("stage k+1: soft rows"),
            "stage k+1: soft rows"
        );
    }

    fn sections_json(total: u64) -> Value {
        let s =
            |section: &str, flops: u64| json!({"section": section, "flops": flops, "divisions": 0});
        json!({"rows": [{
            "model": "axis", "factorization": "schur", "nx": 4, "nu": 1, "horizon": 20,
            "flops_per_iteration": total,
            "sections": [
                s("residual at the trial step: stage 0", 4),
                s("residual at the trial step: stages 1..20", 1716),
                s("line search, phase 2: shrink until ||r|| decreases", 3),
                s("count the iteration", 1),
                s("stage k+1: the forward solve: stages 1..19", 5886),
                s("residual norms at the new point", 3),
            ],
        }]})
    }

    #[test]
    fn sections_are_summed_sorted_and_the_small_ones_folded() {
        let table = flops_by_section(&sections_json(7613)).unwrap();
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(
            lines[2],
            "| `axis` | 4, 1, 20 | schur | stage k+1: the forward solve | 5 886 | 77.3 % |"
        );
        assert_eq!(
            lines[3],
            "| `axis` | 4, 1, 20 | schur | residual at the trial step | 1 720 | 22.6 % |"
        );
        assert_eq!(
            lines[4],
            "| `axis` | 4, 1, 20 | schur | 3 sections under 1 % each | 7 | 0.1 % |"
        );
        assert_eq!(
            lines[5],
            "| `axis` | 4, 1, 20 | schur | **one iteration** | 7 613 | 100.0 % |"
        );
        assert_eq!(lines.len(), 6, "{table}");
    }

    #[test]
    fn sections_that_do_not_add_up_are_refused() {
        let err = flops_by_section(&sections_json(7614)).unwrap_err();
        assert!(err.contains("add up to 7613 flops"), "{err}");
        assert!(flops_by_section(&json!({"rows": []})).is_err());
        let err = flops_by_section(&json!({"rows": [{"model": "axis"}]})).unwrap_err();
        assert!(err.contains("`factorization`"), "{err}");
    }

    #[test]
    fn a_pipe_in_a_heading_does_not_end_the_cell() {
        let v = json!({"rows": [{
            "model": "m", "factorization": "riccati", "nx": 1, "nu": 1, "horizon": 1,
            "flops_per_iteration": 10,
            "sections": [{"section": "shrink until ||r|| decreases", "flops": 10, "divisions": 0}],
        }]});
        let table = flops_by_section(&v).unwrap();
        assert!(
            table.contains("| shrink until \\|\\|r\\|\\| decreases | 10 | 100.0 % |"),
            "{table}"
        );
    }
}
