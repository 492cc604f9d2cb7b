//! Markdown tables from the JSON the measuring commands print: `inspect`
//! of `fastmpc-codegen`, `fly --json` of `fastmpc`, `fastmpc-bench --json`.
//! Each function reads only fields those commands document and fails,
//! naming the field, when one is missing.

use std::collections::BTreeMap;

use serde_json::Value;

/// A Markdown table: a header, its alignment (`-` left, `:` right) and rows.
pub struct Table {
    header: Vec<String>,
    right: Vec<bool>,
    rows: Vec<Vec<String>>,
}

impl Table {
    pub(crate) fn new(columns: &[(&str, bool)]) -> Table {
        Table {
            header: columns.iter().map(|c| c.0.to_string()).collect(),
            right: columns.iter().map(|c| c.1).collect(),
            rows: Vec::new(),
        }
    }

    pub(crate) fn push(&mut self, row: Vec<String>) {
        debug_assert_eq!(row.len(), self.header.len());
        self.rows.push(row);
    }

    pub fn render(&self) -> String {
        let line = |cells: &[String]| format!("| {} |\n", cells.join(" | "));
        let mut out = line(&self.header);
        let rule: Vec<String> = self
            .right
            .iter()
            .map(|&r| if r { "---:" } else { "---" }.to_string())
            .collect();
        out.push_str(&line(&rule));
        for row in &self.rows {
            out.push_str(&line(row));
        }
        out
    }
}

pub(crate) fn field<'a>(v: &'a Value, path: &str) -> Result<&'a Value, String> {
    path.split('.')
        .try_fold(v, |v, key| v.get(key))
        .ok_or_else(|| format!("the JSON has no field `{path}`"))
}

pub(crate) fn num(v: &Value, path: &str) -> Result<f64, String> {
    field(v, path)?
        .as_f64()
        .ok_or_else(|| format!("field `{path}`: expected a number"))
}

pub(crate) fn text(v: &Value, path: &str) -> Result<String, String> {
    field(v, path)?
        .as_str()
        .map(str::to_string)
        .ok_or_else(|| format!("field `{path}`: expected a string"))
}

pub(crate) fn list<'a>(v: &'a Value, path: &str) -> Result<&'a Vec<Value>, String> {
    field(v, path)?
        .as_array()
        .ok_or_else(|| format!("field `{path}`: expected an array"))
}

/// A number or `null` (`-`).
pub(crate) fn opt(v: &Value, path: &str, show: impl Fn(f64) -> String) -> Result<String, String> {
    match field(v, path)? {
        Value::Null => Ok("-".into()),
        x => x
            .as_f64()
            .map(show)
            .ok_or_else(|| format!("field `{path}`: expected a number or null")),
    }
}

/// An integer with thin groups of three (`304 483`), as the docs write them.
pub fn grouped(x: f64) -> String {
    let digits = format!("{:.0}", x.abs());
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(' ');
        }
        out.push(c);
    }
    if x < 0.0 { format!("-{out}") } else { out }
}

/// A time in microseconds as the bench prints it: two decimals below 100.
pub(crate) fn micros(x: f64) -> String {
    if x < 100.0 {
        format!("{x:.2}")
    } else {
        format!("{x:.0}")
    }
}

/// A violation or residual: `0`, or one significant decimal.
fn small(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else {
        format!("{x:.1e}")
    }
}

/// `inspect` of each shipped spec: `(file name, JSON)`.
pub fn factorisations(specs: &[(String, Value)]) -> Result<String, String> {
    let mut t = Table::new(&[
        ("model", false),
        ("n, m, T", false),
        ("Schur flops/iteration", true),
        ("Riccati flops/iteration", true),
        ("Schur workspace (B)", true),
        ("Riccati workspace (B)", true),
        ("auto takes", false),
    ]);
    for (_, v) in specs {
        let side = |f: &str, key: &str| -> Result<String, String> {
            let s = field(v, &format!("factorizations.{f}"))?;
            if let Some(reason) = s.get("refused").and_then(Value::as_str) {
                return Ok(format!("refused: {reason}"));
            }
            let n = grouped(num(s, key)?);
            let kernels = s.get("dense_kernels").and_then(Value::as_bool) == Some(true);
            Ok(if kernels && key == "flops_per_iteration" {
                format!("{n} (kernels)")
            } else {
                n
            })
        };
        t.push(vec![
            format!("`{}`", text(v, "name")?),
            format!(
                "{}, {}, {}",
                num(v, "nx")?,
                num(v, "nu")?,
                num(v, "horizon")?
            ),
            side("schur", "flops_per_iteration")?,
            side("riccati", "flops_per_iteration")?,
            side("schur", "workspace_bytes")?,
            side("riccati", "workspace_bytes")?,
            text(v, "settings.factorization")?,
        ]);
    }
    Ok(t.render())
}

/// The flights of `fly --json` runs: `(precision, JSON)` per run.
pub fn flights(runs: &[(&str, Value)]) -> Result<String, String> {
    let mut t = Table::new(&[
        ("precision", false),
        ("planner", false),
        ("convexifier", false),
        ("reached (s)", true),
        ("collisions", true),
        ("min clearance (m)", true),
        ("max speed (m/s)", true),
        ("bad statuses", true),
        ("braked steps", true),
        ("solve mean (us)", true),
        ("solve peak (us)", true),
    ]);
    for (precision, v) in runs {
        for f in list(v, "flights")? {
            t.push(vec![
                precision.to_string(),
                text(f, "planner")?,
                text(f, "convexifier")?,
                match field(f, "time_to_target_s")?.as_f64() {
                    Some(s) => format!("{s:.2}"),
                    None => "not reached".into(),
                },
                num(f, "collisions")?.to_string(),
                format!("{:.3}", num(f, "min_clearance_m")?),
                format!("{:.3}", num(f, "max_speed_mps")?),
                num(f, "bad_statuses")?.to_string(),
                num(f, "braked_steps")?.to_string(),
                micros(num(f, "solve_us_mean")?),
                micros(num(f, "solve_us_peak")?),
            ]);
        }
    }
    Ok(t.render())
}

/// The summary rows of `sweep --json` runs: `(air, JSON)` per run.
pub fn sweeps(runs: &[(&str, Value)]) -> Result<String, String> {
    let mut t = Table::new(&[
        ("air", false),
        ("fields", false),
        ("convexifier", false),
        ("planner", false),
        ("flights", true),
        ("reached", true),
        ("collisions", true),
        ("panics", true),
        ("bad statuses", true),
        ("time ratio: median", true),
        ("p90", true),
        ("worst", true),
    ]);
    let ratio = |x: f64| format!("{x:.2}");
    for (air, v) in runs {
        // Runs from before dense fields existed have no `density`: sparse.
        let density = v.get("density").and_then(Value::as_str).unwrap_or("sparse");
        for r in list(v, "rows")? {
            t.push(vec![
                air.to_string(),
                density.to_string(),
                text(r, "convexifier")?,
                text(r, "planner")?,
                num(r, "flights")?.to_string(),
                format!("{:.1} %", 100.0 * num(r, "reached_share")?),
                num(r, "collisions")?.to_string(),
                num(r, "panics")?.to_string(),
                num(r, "bad_statuses")?.to_string(),
                opt(r, "median_time_ratio", ratio)?,
                opt(r, "p90_time_ratio", ratio)?,
                opt(r, "worst_time_ratio", ratio)?,
            ]);
        }
    }
    Ok(t.render())
}

/// The `fastmpc sweep` command that made a `sweep.json` (its campaign:
/// seed, field count, density, disturbance, shard, planners, convexifiers).
pub fn sweep_command(v: &Value) -> Result<String, String> {
    let mut out = String::from("fastmpc sweep");
    if v.get("density").and_then(Value::as_str) == Some("dense") {
        out.push_str(" --dense");
    }
    out.push_str(&format!(
        " --fields {} --seed {}",
        num(v, "fields")?,
        num(v, "seed")?
    ));
    let choice = |key: &str, all: usize| -> Result<Option<String>, String> {
        let names: Vec<String> = match v.get(key) {
            None => return Ok(None),
            Some(_) => list(v, key)?
                .iter()
                .map(|n| n.as_str().map(str::to_string))
                .collect::<Option<_>>()
                .ok_or(format!("`{key}`: expected names"))?,
        };
        Ok((names.len() < all).then(|| names.join(",")))
    };
    if let Some(p) = choice("planners", 2)? {
        out.push_str(&format!(" --planner {p}"));
    }
    if let Some(c) = choice("convexifiers", 2)? {
        out.push_str(&format!(" --convexifier {c}"));
    }
    if v.get("disturbed").and_then(Value::as_bool) == Some(true) {
        out.push_str(" --disturb");
    }
    if let Some(shard) = v.get("shard").filter(|s| !s.is_null()) {
        out.push_str(&format!(
            " --shard {}/{}",
            num(shard, "index")?,
            num(shard, "count")?
        ));
    }
    Ok(out)
}

/// The timing table of `fastmpc-bench --json` (`rows`).
pub fn bench_timing(v: &Value) -> Result<String, String> {
    let mut t = Table::new(&[
        ("problem", false),
        ("T", true),
        ("solver", false),
        ("median us", true),
        ("x Clarabel", true),
        ("max viol", true),
        ("hard viol", true),
        ("eq resid", true),
        ("instr/step", true),
    ]);
    for r in list(v, "rows")? {
        t.push(vec![
            text(r, "problem")?,
            num(r, "horizon")?.to_string(),
            text(r, "solver")?,
            micros(num(r, "median_us")?),
            format!("{:.1}x", num(r, "speedup_vs_clarabel")?),
            small(num(r, "max_violation")?),
            small(num(r, "hard_violation")?),
            small(num(r, "equality_residual")?),
            opt(r, "instructions_per_solve", grouped)?,
        ]);
    }
    Ok(t.render())
}

/// The README's headline: per problem of the bench, the median step of the
/// generated Rust and C, of Clarabel solve-only and of the other solvers
/// the run had (OSQP, tinympc-rs at its defaults), and the Rust's ratio.
pub fn bench_headline(v: &Value) -> Result<String, String> {
    let rows = list(v, "rows")?;
    let mut t = Table::new(&[
        ("problem", false),
        ("T", true),
        ("generated Rust (us)", true),
        ("generated C -O2 (us)", true),
        ("Clarabel (us)", true),
        ("Rust x Clarabel", true),
        ("OSQP (us)", true),
        ("tinympc-rs (us)", true),
    ]);
    let mut problems: Vec<(String, f64)> = Vec::new();
    for r in rows {
        let key = (text(r, "problem")?, num(r, "horizon")?);
        if !problems.contains(&key) {
            problems.push(key);
        }
    }
    for (problem, horizon) in problems {
        let find = |solver: &str| -> Result<Option<&Value>, String> {
            for r in rows {
                if text(r, "problem")? == problem
                    && num(r, "horizon")? == horizon
                    && text(r, "solver")? == solver
                {
                    return Ok(Some(r));
                }
            }
            Ok(None)
        };
        let median = |solver: &str| -> Result<String, String> {
            Ok(match find(solver)? {
                Some(r) => micros(num(r, "median_us")?),
                None => "-".into(),
            })
        };
        let Some(rust) = find("generated-rust")? else {
            continue;
        };
        t.push(vec![
            problem.clone(),
            horizon.to_string(),
            micros(num(rust, "median_us")?),
            median("generated-c-O2")?,
            median("clarabel")?,
            format!("{:.1}x", num(rust, "speedup_vs_clarabel")?),
            median("osqp")?,
            median("tinympc-default")?,
        ]);
    }
    Ok(t.render())
}

/// Schur against Riccati from `fastmpc-bench --json` (`factorizations`).
pub fn bench_factorisations(v: &Value) -> Result<String, String> {
    let mut t = Table::new(&[
        ("problem", false),
        ("T", true),
        ("factorisation", false),
        ("flops/iteration", true),
        ("divisions/iteration", true),
        ("predicted us", true),
        ("Rust us", true),
        ("C -O2 us", true),
        ("auto", false),
        ("faster in Rust", false),
    ]);
    for r in list(v, "factorizations")? {
        let auto = text(r, "auto")?;
        let rust = |side: &str| field(r, &format!("{side}.rust_us")).map(|x| x.as_f64());
        let faster = match (rust("schur")?, rust("riccati")?) {
            (Some(s), Some(r)) if r < s => "riccati",
            (Some(_), Some(_)) => "schur",
            _ => "",
        };
        for side in ["schur", "riccati"] {
            t.push(vec![
                text(r, "problem")?,
                num(r, "horizon")?.to_string(),
                side.to_string(),
                grouped(num(r, &format!("{side}.flops_per_iteration"))?),
                grouped(num(r, &format!("{side}.divisions_per_iteration"))?),
                micros(num(r, &format!("{side}.predicted_us"))?),
                opt(r, &format!("{side}.rust_us"), micros)?,
                opt(r, &format!("{side}.c_o2_us"), micros)?,
                if auto == side {
                    "<- auto".into()
                } else {
                    String::new()
                },
                if faster == side {
                    "<- faster".into()
                } else {
                    String::new()
                },
            ]);
        }
    }
    Ok(t.render())
}

/// The closed-loop table of `fastmpc-bench --json` (`closed_loop` rows at
/// the spec's own iteration count), then the K sweep as one row per problem.
pub fn bench_closed_loop(v: &Value) -> Result<String, String> {
    let rows = list(v, "closed_loop")?;
    let mut t = Table::new(&[
        ("problem", false),
        ("T", true),
        ("solver", false),
        ("cost/exact", true),
        ("soft %", true),
        ("hard u viol", true),
        ("hard x viol", true),
        ("median us", true),
    ]);
    let mut sweep: Vec<(String, Vec<(usize, f64)>)> = Vec::new();
    for r in rows {
        let problem = format!("{} (T = {})", text(r, "problem")?, num(r, "horizon")?);
        match field(r, "iterations")?.as_u64() {
            Some(k) => {
                let cost = num(r, "cost_over_exact")?;
                match sweep.iter_mut().find(|(p, _)| *p == problem) {
                    Some((_, ks)) => ks.push((k as usize, cost)),
                    None => sweep.push((problem, vec![(k as usize, cost)])),
                }
            }
            None => t.push(vec![
                text(r, "problem")?,
                num(r, "horizon")?.to_string(),
                text(r, "solver")?,
                format!("{:.4}", num(r, "cost_over_exact")?),
                format!("{:.1}", 100.0 * num(r, "soft_penalty_share")?),
                opt(r, "hard_input_violation", small)?,
                opt(r, "hard_state_violation", small)?,
                micros(num(r, "median_us")?),
            ]),
        }
    }
    let mut out = t.render();
    if let Some((_, first)) = sweep.first() {
        let ks: Vec<usize> = first.iter().map(|(k, _)| *k).collect();
        out.push_str("\nClosed-loop cost over exact MPC's, generated Rust at K Newton iterations per step:\n\n");
        let mut header = vec!["problem".to_string()];
        header.extend(ks.iter().map(|k| format!("K = {k}")));
        out.push_str(&format!("| {} |\n", header.join(" | ")));
        out.push_str(&format!("|---|{}\n", "---:|".repeat(ks.len())));
        for (problem, costs) in &sweep {
            let cells: Vec<String> = costs.iter().map(|(_, c)| format!("{c:.3}")).collect();
            out.push_str(&format!("| {problem} | {} |\n", cells.join(" | ")));
        }
    }
    Ok(out)
}

/// f32 against f64 on the closed loops (`f32-accuracy.json` of `f32_accuracy`).
pub fn f32_accuracy(v: &Value) -> Result<String, String> {
    let mut t = Table::new(&[
        ("model", false),
        ("T", true),
        ("kappa", true),
        ("K", true),
        ("first input / range: median, max", false),
        ("f64 on f32 data: max", true),
        ("plan: median, max", false),
        ("residual f64: median, max", false),
        ("f32 point: median, max", false),
        ("f64 point in f32: median", true),
        ("status differs", true),
        ("capped f32, f64", false),
        ("> 1e-4 (f64 unconverged)", false),
    ]);
    let e = |r: &Value, path: &str| num(r, path).map(|x| format!("{x:.1e}"));
    let n = |r: &Value, path: &str| num(r, path).map(|x| format!("{x:.0}"));
    for r in list(v, "rows")? {
        t.push(vec![
            format!("`{}`", text(r, "model")?),
            n(r, "horizon")?,
            format!("{:.0e}", num(r, "kappa")?),
            n(r, "iterations")?,
            format!(
                "{}, {}",
                e(r, "first_input_median")?,
                e(r, "first_input_max")?
            ),
            e(r, "data_only_max")?,
            format!("{}, {}", e(r, "plan_median")?, e(r, "plan_max")?),
            format!(
                "{}, {}",
                e(r, "residual_f64_median")?,
                e(r, "residual_f64_max")?
            ),
            format!(
                "{}, {}",
                e(r, "residual_f32_median")?,
                e(r, "residual_f32_max")?
            ),
            e(r, "residual_rounded_f64_median")?,
            format!("{} of {}", n(r, "status_differs")?, n(r, "solves")?),
            format!("{}, {}", n(r, "capped_f32")?, n(r, "capped_f64")?),
            format!("{} ({})", n(r, "far")?, n(r, "far_f64_unconverged")?),
        ]);
    }
    Ok(format!(
        "Closed loops of {} steps per model.\n\n{}",
        n(v, "steps")?,
        t.render()
    ))
}

/// The Cortex-M4F code and data sizes (`m4f-sizes.json` of `c_cross`).
pub fn m4f_sizes(v: &Value) -> Result<String, String> {
    let mut t = Table::new(&[
        ("solver", false),
        ("precision", false),
        (".text (bytes)", true),
        (".rodata (bytes)", true),
        ("workspace (bytes)", true),
    ]);
    for r in list(v, "rows")? {
        t.push(vec![
            format!("`{}`", text(r, "solver")?),
            text(r, "precision")?,
            grouped(num(r, "text_bytes")?),
            grouped(num(r, "rodata_bytes")?),
            grouped(num(r, "workspace_bytes")?),
        ]);
    }
    Ok(format!(
        "Compiled with `{}` (`-c`, one object per solver).\n\n{}",
        text(v, "compiler")?,
        t.render()
    ))
}

/// The hard-row families (`hard-rows-<seed>.json` of `tests/tests/suite/hard_rows.rs`).
pub fn hard_rows(runs: &[Value]) -> Result<String, String> {
    if runs.is_empty() {
        return Err("no hard-rows-<seed>.json among the files".into());
    }
    let mut t = Table::new(&[
        ("family", false),
        ("cases", true),
        ("feasible (Clarabel)", true),
        ("spec's iterations `ok`", true),
        ("long solve `ok`", true),
        ("long `ok` at Clarabel's optimum (1e-3)", true),
        ("continuation at the optimum", true),
    ]);
    for v in runs {
        let count = |path: &str| num(v, path).map(|x| format!("{x:.0}"));
        t.push(vec![
            format!("{} (seed {})", text(v, "family")?, count("seed")?),
            count("cases")?,
            count("feasible")?,
            count("short_ok")?,
            count("long_ok")?,
            count("long_ok_at_optimum")?,
            count("continuation_at_optimum")?,
        ]);
    }
    Ok(t.render())
}

/// What folding the model buys (`runtime_cost --json`): flops, host
/// instructions and host time per solve of each solver folded and with its
/// A and B at run time, each beside the folded one's.
pub fn runtime_cost(v: &Value) -> Result<String, String> {
    let rows = list(v, "rows")?;
    let mut t = Table::new(&[
        ("solver", false),
        ("A, B", false),
        ("factorisation", false),
        ("flops per solve", true),
        ("x folded", true),
        ("host instructions per solve", true),
        ("x folded", true),
        ("host time per solve (us)", true),
    ]);
    let ratio = |x: Option<f64>, folded: Option<f64>| match (x, folded) {
        (Some(x), Some(f)) if f > 0.0 => format!("{:.3}", x / f),
        _ => "-".into(),
    };
    for r in rows {
        let solver = text(r, "solver")?;
        let folded = rows
            .iter()
            .find(|f| {
                f.get("solver").and_then(Value::as_str) == Some(solver.as_str())
                    && f.get("model").and_then(Value::as_str) == Some("folded")
            })
            .ok_or_else(|| format!("no folded row for `{solver}`"))?;
        let flops = num(r, "flops_per_solve")?;
        let instructions = field(r, "host_instructions_per_solve")?.as_f64();
        t.push(vec![
            format!("`{solver}`"),
            text(r, "model")?,
            text(r, "factorization")?,
            grouped(flops),
            ratio(Some(flops), Some(num(folded, "flops_per_solve")?)),
            opt(r, "host_instructions_per_solve", grouped)?,
            ratio(
                instructions,
                field(folded, "host_instructions_per_solve")?.as_f64(),
            ),
            micros(num(r, "host_micros_per_solve")?),
        ]);
    }
    Ok(t.render())
}

/// Whether a run of the M4F test is of the fused C (`m4f-c-f32-fma.json`;
/// files without the field are unfused).
fn fused(v: &Value) -> bool {
    v.get("fma").and_then(Value::as_bool).unwrap_or(false)
}

/// The Cortex-M4F counts of `tests/tests/suite/m4f/mod.rs` (its `m4f-<build>.json`
/// files): one row per solver, one column pair per build (C and Rust, f64
/// and f32, and the fused f32 C) with the mean and largest instructions per
/// warm-started solve, and the 168 MHz estimate of each f32 build; below
/// it, where a warm solve's instructions go ([`m4f_phases`]).
pub fn m4f(runs: &[Value]) -> Result<String, String> {
    // The builds in a fixed order, whichever files were given.
    let order = [
        ("c", "f64", false),
        ("rust", "f64", false),
        ("c", "f32", false),
        ("c", "f32", true),
        ("rust", "f32", false),
    ];
    let mut builds = Vec::new();
    for (language, precision, fma) in order {
        if let Some(v) = runs.iter().find(|v| {
            v.get("language").and_then(Value::as_str) == Some(language)
                && v.get("precision").and_then(Value::as_str) == Some(precision)
                && fused(v) == fma
        }) {
            builds.push((language, precision, v));
        }
    }
    if builds.is_empty() {
        return Err("no m4f-<language>-<precision>.json among the files".into());
    }
    let mut solvers: Vec<String> = Vec::new();
    for (_, _, v) in &builds {
        for row in list(v, "rows")? {
            let name = text(row, "solver")?;
            if !solvers.contains(&name) {
                solvers.push(name);
            }
        }
    }
    let mut header = vec![("solver".to_string(), false)];
    for (language, precision, v) in &builds {
        let lang = match (*language, fused(v)) {
            ("c", true) => "C fused",
            ("c", false) => "C",
            _ => "Rust",
        };
        header.push((
            format!(
                "{lang} {precision} (`{}`): instructions, mean and max",
                text(v, "options")?
            ),
            true,
        ));
        if *precision == "f32" {
            header.push((format!("{lang} f32 at 168 MHz (ms)"), true));
        }
    }
    let columns: Vec<(&str, bool)> = header.iter().map(|(h, r)| (h.as_str(), *r)).collect();
    let mut t = Table::new(&columns);
    for solver in &solvers {
        let mut row = vec![format!("`{solver}`")];
        for (_, precision, v) in &builds {
            let found = list(v, "rows")?
                .iter()
                .find(|r| r.get("solver").and_then(Value::as_str) == Some(solver.as_str()));
            match found {
                Some(r) => {
                    row.push(format!(
                        "{}, {}",
                        grouped(num(r, "mean_instructions")?),
                        grouped(num(r, "max_instructions")?)
                    ));
                    if *precision == "f32" {
                        row.push(format!("{:.2}", num(r, "estimate_ms_at_168_mhz")?));
                    }
                }
                None => {
                    row.push("not run".into());
                    if *precision == "f32" {
                        row.push(String::new());
                    }
                }
            }
        }
        t.push(row);
    }
    let mut out = t.render();
    out.push_str(&m4f_phases(&builds)?);
    if let Some(v) = runs
        .iter()
        .find(|v| v.get("comparison").and_then(Value::as_str) == Some("tinympc-rs"))
    {
        out.push('\n');
        out.push_str(&m4f_tinympc(v)?);
    }
    Ok(out)
}

/// The phases of the f32 builds' solvers the test traced (rows with a
/// `phases` field): per solver, a table of instructions per warm solve by
/// phase (start, the iteration's Newton system and factorisation, step
/// and line search, finish; what is no line of the solver's last) and one
/// by instruction class over the whole solve, a column per build.
fn m4f_phases(builds: &[(&str, &str, &Value)]) -> Result<String, String> {
    // (column title, the row's `phases`) per solver, in the builds' order.
    let mut solvers: Vec<(String, Vec<(String, &Value)>)> = Vec::new();
    for (language, precision, v) in builds {
        let title = match (*language, fused(v)) {
            ("c", true) => "C, fused",
            ("c", false) => "C",
            _ => "Rust",
        };
        for row in list(v, "rows")? {
            let Some(phases) = row.get("phases") else {
                continue;
            };
            let name = format!("{} ({precision})", text(row, "solver")?);
            let column = (title.to_string(), phases);
            match solvers.iter_mut().find(|(n, _)| *n == name) {
                Some((_, columns)) => columns.push(column),
                None => solvers.push((name, vec![column])),
            }
        }
    }
    let mut out = String::new();
    for (name, columns) in &solvers {
        let traced = num(columns[0].1, "traced_solves")?;
        let iterations = num(columns[0].1, "iterations")?;
        out.push_str(&format!(
            "\nWhere a warm solve of `{name}` goes: instructions per phase ({} solves of the \
             loop traced instruction by instruction, `-singlestep -d exec,nochain`, each \
             address mapped through the line table to the description's section it was \
             compiled from; {} Newton iterations).\n\n",
            grouped(traced),
            grouped(iterations)
        ));
        let mut header = vec![("phase".to_string(), false)];
        header.extend(columns.iter().map(|(title, _)| (title.clone(), true)));
        let cols: Vec<(&str, bool)> = header.iter().map(|(h, r)| (h.as_str(), *r)).collect();
        let mut t = Table::new(&cols);
        let mut phase_names: Vec<String> = Vec::new();
        for (_, phases) in columns {
            for p in list(phases, "phases")? {
                let phase = text(p, "phase")?;
                if !phase_names.contains(&phase) {
                    phase_names.push(phase);
                }
            }
        }
        let share = |n: f64, phases: &Value| -> Result<String, String> {
            let total = num(phases, "counted_mean")?;
            Ok(format!("{} ({:.1}%)", grouped(n), 100.0 * n / total))
        };
        for phase in &phase_names {
            let mut row = vec![phase.clone()];
            for (_, phases) in columns {
                let found = list(phases, "phases")?
                    .iter()
                    .find(|p| p.get("phase").and_then(Value::as_str) == Some(phase.as_str()));
                row.push(match found {
                    Some(p) => share(num(p, "instructions")?, phases)?,
                    None => String::new(),
                });
            }
            t.push(row);
        }
        let mut row = vec!["not the solver's lines (calls, clock reads)".to_string()];
        for (_, phases) in columns {
            row.push(share(num(phases, "not_solver_lines")?, phases)?);
        }
        t.push(row);
        let mut row = vec!["counted".to_string()];
        for (_, phases) in columns {
            row.push(grouped(num(phases, "counted_mean")?));
        }
        t.push(row);
        out.push_str(&t.render());

        // The classes over the whole solve.
        out.push_str(&format!("\nThe same instructions of `{name}` by kind:\n\n"));
        let mut header = vec![("instructions".to_string(), false)];
        header.extend(columns.iter().map(|(title, _)| (title.clone(), true)));
        let cols: Vec<(&str, bool)> = header.iter().map(|(h, r)| (h.as_str(), *r)).collect();
        let mut t = Table::new(&cols);
        let mut classes: Vec<String> = Vec::new();
        let mut totals: Vec<BTreeMap<String, f64>> = Vec::new();
        for (_, phases) in columns {
            let mut sums = BTreeMap::new();
            for p in list(phases, "phases")? {
                let Some(map) = p.get("classes").and_then(Value::as_object) else {
                    return Err("a phase without its classes".into());
                };
                for (class, n) in map {
                    if !classes.contains(class) {
                        classes.push(class.clone());
                    }
                    *sums.entry(class.clone()).or_insert(0.0) += n.as_f64().unwrap_or(0.0);
                }
            }
            totals.push(sums);
        }
        classes.sort_by(|a, b| {
            let size = |c: &String| totals[0].get(c).copied().unwrap_or(0.0);
            size(b).total_cmp(&size(a))
        });
        for class in &classes {
            let mut row = vec![class.clone()];
            for ((_, phases), sums) in columns.iter().zip(&totals) {
                row.push(share(sums.get(class).copied().unwrap_or(0.0), phases)?);
            }
            t.push(row);
        }
        out.push_str(&t.render());
    }
    Ok(out)
}

/// tinympc-rs beside our f32 Rust solver of the same problem
/// (`m4f-tinympc.json`): the same firmware build, the same closed loop and
/// the same counting; each setting's iterations, instructions, their ratio
/// to ours, and its plans' largest violation of the spec's hard rows.
fn m4f_tinympc(v: &Value) -> Result<String, String> {
    let mut t = Table::new(&[
        ("solver", false),
        ("iterations per solve, mean and max", true),
        ("instructions per solve, mean and max", true),
        ("over ours", true),
        ("largest hard-row violation", true),
    ]);
    let ours = field(v, "ours")?;
    let base = num(ours, "mean_instructions")?;
    let iterations = grouped(num(ours, "iterations")?);
    t.push(vec![
        format!("`{}` (ours, Rust f32)", text(ours, "solver")?),
        format!("{iterations}, {iterations}"),
        format!(
            "{}, {}",
            grouped(base),
            grouped(num(ours, "max_instructions")?)
        ),
        "1.00".into(),
        small(num(ours, "max_hard_row_violation")?),
    ]);
    for r in list(v, "rows")? {
        t.push(vec![
            text(r, "solver")?,
            format!(
                "{:.1}, {}",
                num(r, "mean_iterations")?,
                grouped(num(r, "max_iterations_run")?)
            ),
            format!(
                "{}, {}",
                grouped(num(r, "mean_instructions")?),
                grouped(num(r, "max_instructions")?)
            ),
            format!("{:.2}", num(r, "mean_instructions")? / base),
            small(num(r, "max_hard_row_violation")?),
        ]);
    }
    Ok(format!(
        "tinympc-rs 0.2 on `{}` in the same firmware (`{}`), on the same loop, counted the same way: rho = {}, its Riccati cache computed on the device at boot ({} instructions, not counted).\n\n{}",
        text(v, "model")?,
        text(v, "options")?,
        num(v, "rho")?,
        grouped(num(v, "riccati_cache_instructions")?),
        t.render()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn groups_digits_in_threes() {
        assert_eq!(grouped(304483.0), "304 483");
        assert_eq!(grouped(1728.0), "1 728");
        assert_eq!(grouped(999.0), "999");
        assert_eq!(grouped(-1000.0), "-1 000");
    }

    #[test]
    fn factorisation_rows_come_from_inspect() {
        let v = json!({
            "name": "axis", "nx": 4, "nu": 1, "horizon": 20,
            "settings": { "factorization": "schur" },
            "factorizations": {
                "schur": { "flops_per_iteration": 10928, "workspace_bytes": 26888, "dense_kernels": false },
                "riccati": { "refused": "no" },
            }
        });
        let table = factorisations(&[("axis.toml".into(), v)]).unwrap();
        assert_eq!(
            table.lines().nth(2).unwrap(),
            "| `axis` | 4, 1, 20 | 10 928 | refused: no | 26 888 | refused: no | schur |"
        );
    }

    #[test]
    fn a_sweep_json_gives_back_its_command_and_rows() {
        let v = json!({
            "seed": 2102, "fields": 1000, "disturbed": true, "density": "dense",
            "shard": null, "convexifiers": ["orthogonal", "polygon"], "planners": ["route"],
            "rows": [{
                "convexifier": "polygon", "planner": "route", "flights": 1000,
                "reached_share": 0.999, "collisions": 0, "panics": 0, "bad_statuses": 0,
                "median_time_ratio": 1.3051, "p90_time_ratio": 1.949, "worst_time_ratio": 4.354
            }]
        });
        assert_eq!(
            sweep_command(&v).unwrap(),
            "fastmpc sweep --dense --fields 1000 --seed 2102 --planner route --disturb"
        );
        let table = sweeps(&[("disturbed", v)]).unwrap();
        assert_eq!(
            table.lines().nth(2).unwrap(),
            "| disturbed | dense | polygon | route | 1000 | 99.9 % | 0 | 0 | 0 | 1.31 | 1.95 | 4.35 |"
        );
    }

    #[test]
    fn a_missing_field_is_named() {
        let err = bench_timing(&json!({ "rows": [{ "problem": "p" }] })).unwrap_err();
        assert!(err.contains("`horizon`"), "{err}");
    }

    #[test]
    fn f32_accuracy_rows_show_every_column() {
        let v = serde_json::json!({"steps": 500, "rows": [{
            "model": "axis", "horizon": 20, "kappa": 0.01, "iterations": 6,
            "first_input_median": 1e-6, "first_input_max": 2e-5, "data_only_max": 3e-6,
            "plan_median": 1e-6, "plan_max": 1e-4, "residual_f64_median": 1e-9,
            "residual_f64_max": 2e-8, "residual_f32_median": 1e-5, "residual_f32_max": 4e-5,
            "residual_rounded_f64_median": 2e-5, "status_differs": 0, "solves": 500,
            "capped_f32": 1, "capped_f64": 2, "far": 0, "far_f64_unconverged": 0,
        }]});
        let table = f32_accuracy(&v).unwrap();
        assert!(table.starts_with("Closed loops of 500 steps"), "{table}");
        assert!(
            table.contains("| `axis` | 20 | 1e-2 | 6 | 1.0e-6, 2.0e-5 | 3.0e-6 | 1.0e-6, 1.0e-4 | 1.0e-9, 2.0e-8 | 1.0e-5, 4.0e-5 | 2.0e-5 | 0 of 500 | 1, 2 | 0 (0) |"),
            "{table}"
        );
    }

    #[test]
    fn m4f_sizes_rows_follow_the_file() {
        let v = serde_json::json!({"compiler": "gcc -Os", "rows": [
            {"solver": "axis", "precision": "f32", "text_bytes": 12345,
             "rodata_bytes": 80, "workspace_bytes": 13456},
        ]});
        let table = m4f_sizes(&v).unwrap();
        assert!(table.starts_with("Compiled with `gcc -Os`"), "{table}");
        assert!(
            table.contains("| `axis` | f32 | 12 345 | 80 | 13 456 |"),
            "{table}"
        );
        assert!(m4f_sizes(&serde_json::json!({"rows": []})).is_err());
    }

    #[test]
    fn hard_rows_rows_name_their_family_and_seed() {
        let v = serde_json::json!({
            "family": "hard polytopes", "seed": 17, "cases": 40, "feasible": 21,
            "short_ok": 4, "long_ok": 17, "long_ok_at_optimum": 17,
            "continuation_at_optimum": 21,
        });
        let table = hard_rows(&[v]).unwrap();
        assert_eq!(
            table.lines().nth(2),
            Some("| hard polytopes (seed 17) | 40 | 21 | 4 | 17 | 17 | 21 |")
        );
        assert!(hard_rows(&[]).is_err());
        assert!(hard_rows(&[serde_json::json!({"family": "x"})]).is_err());
    }

    #[test]
    fn runtime_cost_rows_stand_beside_their_folded_solver() {
        let row = |model: &str, flops: f64, instructions: Value| {
            serde_json::json!({
                "solver": "axis", "model": model, "factorization": "schur",
                "flops_per_solve": flops, "host_instructions_per_solve": instructions,
                "host_micros_per_solve": 150.5,
            })
        };
        let v = serde_json::json!({"rows": [
            row("folded", 1000.0, serde_json::json!(2000.0)),
            row("run time, per stage", 1050.0, Value::Null),
        ]});
        let table = runtime_cost(&v).unwrap();
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(
            lines[2],
            "| `axis` | folded | schur | 1 000 | 1.000 | 2 000 | 1.000 | 150 |"
        );
        assert_eq!(
            lines[3],
            "| `axis` | run time, per stage | schur | 1 050 | 1.050 | - | - | 150 |"
        );
        let orphan = serde_json::json!({"rows": [row("run time, per solve", 1.0, Value::Null)]});
        assert!(runtime_cost(&orphan).is_err());
    }

    #[test]
    fn m4f_rows_follow_the_builds_and_say_what_did_not_run() {
        let run = |language: &str, precision: &str, rows: Value| {
            serde_json::json!({
                "language": language, "precision": precision, "options": "-O2", "rows": rows,
            })
        };
        let row = |solver: &str, mean: f64| {
            serde_json::json!({
                "solver": solver, "mean_instructions": mean, "max_instructions": mean + 1.0,
                "divisions_and_roots": 10.0, "estimate_ms_at_168_mhz": mean / 168e3,
            })
        };
        let runs = [
            run("c", "f32", serde_json::json!([row("axis", 146000.0)])),
            run(
                "c",
                "f64",
                serde_json::json!([row("axis", 4000000.0), row("masses", 9000000.0)]),
            ),
        ];
        let table = m4f(&runs).unwrap();
        let lines: Vec<&str> = table.lines().collect();
        assert!(lines[0].starts_with("| solver | C f64"), "{table}");
        assert!(lines[0].contains("| C f32"), "{table}");
        assert_eq!(
            lines[2],
            "| `axis` | 4 000 000, 4 000 001 | 146 000, 146 001 | 0.87 |"
        );
        assert_eq!(lines[3], "| `masses` | 9 000 000, 9 000 001 | not run |  |");
        assert!(!table.contains("tinympc-rs"), "{table}");
        assert!(m4f(&[]).is_err());
    }

    #[test]
    fn m4f_fused_c_is_its_own_column_and_phases_follow_the_table() {
        let phases = |start: f64| {
            serde_json::json!({
                "build": "C", "traced_solves": 12, "iterations": 5,
                "counted_mean": 1000.0, "not_solver_lines": 10.0,
                "phases": [
                    {"phase": "start", "instructions": start,
                     "classes": {"FP load": start / 2.0, "branch": start / 2.0}},
                    {"phase": "line search", "instructions": 990.0 - start,
                     "classes": {"FP load": 990.0 - start}},
                ],
            })
        };
        let run = |fma: bool, start: f64| {
            serde_json::json!({
                "language": "c", "fma": fma, "precision": "f32", "options": "-O2",
                "rows": [{
                    "solver": "quad", "mean_instructions": 1000.0, "max_instructions": 1001.0,
                    "divisions_and_roots": 1.0, "estimate_ms_at_168_mhz": 0.01,
                    "phases": phases(start),
                }],
            })
        };
        let table = m4f(&[run(true, 100.0), run(false, 200.0)]).unwrap();
        let header = table.lines().next().unwrap();
        let (plain, fused) = (
            header.find("| C f32").unwrap(),
            header.find("| C fused f32").unwrap(),
        );
        assert!(plain < fused, "{table}");
        assert!(
            table.contains("Where a warm solve of `quad (f32)` goes"),
            "{table}"
        );
        assert!(table.contains("| phase | C | C, fused |"), "{table}");
        assert!(
            table.contains("| start | 200 (20.0%) | 100 (10.0%) |"),
            "{table}"
        );
        assert!(table.contains("| counted | 1 000 | 1 000 |"), "{table}");
        assert!(
            table.contains("| FP load | 890 (89.0%) | 940 (94.0%) |"),
            "{table}"
        );
    }

    #[test]
    fn m4f_tinympc_rows_follow_ours_with_the_ratio() {
        let tiny = serde_json::json!({
            "comparison": "tinympc-rs", "model": "crazyflie", "precision": "f32",
            "options": "cargo build --release (opt-level 3)", "rho": 100.0,
            "riccati_cache_instructions": 28_479_440,
            "ours": {
                "solver": "crazyflie_f32", "iterations": 5, "mean_instructions": 400000.0,
                "max_instructions": 410000, "max_hard_row_violation": 0.0,
            },
            "rows": [{
                "solver": "tinympc-rs 0.2 (defaults)", "mean_iterations": 50.0,
                "max_iterations_run": 50, "mean_instructions": 1_300_000.0,
                "max_instructions": 1_300_100, "max_hard_row_violation": 0.061,
            }],
        });
        let build = serde_json::json!({
            "language": "rust", "precision": "f32", "options": "-O3",
            "rows": [{
                "solver": "crazyflie", "mean_instructions": 400000.0,
                "max_instructions": 410000, "estimate_ms_at_168_mhz": 2.5,
            }],
        });
        // The comparison's file is not a build: the build's table is unchanged.
        let table = m4f(&[tiny.clone(), build.clone()]).unwrap();
        let lines: Vec<&str> = table.lines().collect();
        assert!(
            lines[0].starts_with("| solver | Rust f32 (`-O3`)"),
            "{table}"
        );
        assert_eq!(lines[2], "| `crazyflie` | 400 000, 410 000 | 2.50 |");
        assert!(
            table.contains("its Riccati cache computed on the device at boot (28 479 440 instructions, not counted)"),
            "{table}"
        );
        assert!(
            table.contains(
                "| `crazyflie_f32` (ours, Rust f32) | 5, 5 | 400 000, 410 000 | 1.00 | 0 |"
            ),
            "{table}"
        );
        assert!(
            table.contains(
                "| tinympc-rs 0.2 (defaults) | 50.0, 50 | 1 300 000, 1 300 100 | 3.25 | 6.1e-2 |"
            ),
            "{table}"
        );
        let mut broken = tiny;
        broken["ours"] = serde_json::Value::Null;
        assert!(m4f(&[broken, build]).is_err());
    }
}
