//! The `fastmpc-codegen` binary: `inspect`, `solve` and `export-qp` on every
//! shipped model give consistent JSON; errors are one line and a non-zero exit.

use std::path::PathBuf;
use std::process::{Command, Output};

use serde_json::Value;

const MODELS: [&str; 3] = ["ardrone_axis", "ardrone_planar", "masses"];

fn model(name: &str) -> String {
    format!(
        "{}/../generated/models/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    )
}

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fastmpc-codegen"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// Runs, succeeds, prints nothing on stderr, and prints JSON.
fn json(args: &[&str]) -> Value {
    let out = run(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{args:?} failed: {stderr}");
    assert!(stderr.is_empty(), "{args:?} wrote to stderr: {stderr}");
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

/// Runs and fails with one line on stderr and nothing on stdout; returns the line.
fn error(args: &[&str]) -> String {
    let out = run(args);
    assert!(!out.status.success(), "{args:?} should fail");
    assert!(out.stdout.is_empty(), "{args:?} printed to stdout on error");
    let stderr = String::from_utf8(out.stderr).expect("UTF-8");
    assert_eq!(
        stderr.lines().count(),
        1,
        "{args:?}: not one line: {stderr:?}"
    );
    assert!(stderr.starts_with("fastmpc-codegen: "), "{stderr}");
    stderr.trim_end().to_string()
}

/// A file in the temp dir, unique to this test process and `tag`.
fn temp_file(tag: &str, contents: &str) -> PathBuf {
    let path = std::env::temp_dir().join(format!("fastmpc-cli-{}-{tag}", std::process::id()));
    std::fs::write(&path, contents).expect("temp dir is writable");
    path
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn matrix(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .expect("array of rows")
        .iter()
        .map(numbers)
        .collect()
}

fn usize_of(v: &Value) -> usize {
    v.as_u64().expect("whole number") as usize
}

/// Entries (row, column, value) of a CSC object of the export.
fn csc_entries(m: &Value) -> Vec<(usize, usize, f64)> {
    let colptr: Vec<usize> = m["colptr"]
        .as_array()
        .unwrap()
        .iter()
        .map(usize_of)
        .collect();
    let rowval: Vec<usize> = m["rowval"]
        .as_array()
        .unwrap()
        .iter()
        .map(usize_of)
        .collect();
    let nzval = numbers(&m["nzval"]);
    assert_eq!(rowval.len(), nzval.len());
    assert_eq!(*colptr.last().unwrap(), nzval.len());
    let mut out = Vec::new();
    for c in 0..colptr.len() - 1 {
        assert!(colptr[c] <= colptr[c + 1], "colptr is monotone");
        for i in colptr[c]..colptr[c + 1] {
            out.push((rowval[i], c, nzval[i]));
        }
    }
    out
}

/// 1/2 x'Px + q'x with P given by its upper triangle.
fn objective(export: &Value, x: &[f64]) -> f64 {
    let mut j = 0.0;
    for (r, c, v) in csc_entries(&export["P"]) {
        assert!(r <= c, "P holds its upper triangle");
        j += if r == c {
            0.5 * v * x[r] * x[r]
        } else {
            v * x[r] * x[c]
        };
    }
    j + numbers(&export["q"])
        .iter()
        .zip(x)
        .map(|(q, x)| q * x)
        .sum::<f64>()
}

/// `(du(0), x(1), du(1), ..., x(T), slacks)` from a solve's JSON.
fn point(solve: &Value) -> Vec<f64> {
    let xs = matrix(&solve["x"]);
    let dus = matrix(&solve["du"]);
    let mut z = Vec::new();
    for (du, x) in dus.iter().zip(&xs) {
        z.extend(du);
        z.extend(x);
    }
    z.extend(numbers(&solve["slacks"]));
    z
}

fn a_times(export: &Value, x: &[f64]) -> Vec<f64> {
    let mut ax = vec![0.0; usize_of(&export["m"])];
    for (r, c, v) in csc_entries(&export["A"]) {
        ax[r] += v * x[c];
    }
    ax
}

#[test]
fn inspect_reports_every_shipped_model() {
    for name in MODELS {
        let info = json(&["inspect", &model(name)]);
        assert_eq!(info["name"], name);
        let (nx, nu, ny, t) = (
            usize_of(&info["nx"]),
            usize_of(&info["nu"]),
            usize_of(&info["ny"]),
            usize_of(&info["horizon"]),
        );
        let (a, b, c) = (matrix(&info["a"]), matrix(&info["b"]), matrix(&info["c"]));
        assert!(
            a.len() == nx && a.iter().all(|r| r.len() == nx),
            "{name}: a is nx by nx"
        );
        assert!(
            b.len() == nx && b.iter().all(|r| r.len() == nu),
            "{name}: b is nx by nu"
        );
        assert!(
            c.len() == ny && c.iter().all(|r| r.len() == nx),
            "{name}: c is ny by nx"
        );
        let stages = info["stage_rows"].as_array().unwrap();
        assert_eq!(stages.len(), t + 1);
        let hard: usize = stages.iter().map(|s| usize_of(&s["hard"])).sum();
        let soft: usize = stages.iter().map(|s| usize_of(&s["soft"])).sum();
        assert_eq!(usize_of(&info["rows"]["hard"]), hard);
        assert_eq!(usize_of(&info["rows"]["soft"]), soft);
        assert_eq!(usize_of(&info["barrier_terms"]), hard + 2 * soft);
    }
    // What the spec files say.
    let axis = json(&["inspect", &model("ardrone_axis")]);
    assert_eq!(
        (
            axis["nx"].as_u64(),
            axis["nu"].as_u64(),
            axis["horizon"].as_u64()
        ),
        (Some(4), Some(1), Some(20))
    );
    assert_eq!(axis["terminal_rows"], 1);
    assert_eq!(axis["terminal"][0]["state"], "v");
    assert_eq!(axis["bounds"], serde_json::json!(["lower_p", "upper_p"]));
    // stage 0: the du row-less first stage has no state rows; stage k: v (2 soft), p (2 soft), u (2 hard)
    assert_eq!(
        axis["stage_rows"][0],
        serde_json::json!({"stage": 0, "hard": 0, "soft": 0})
    );
    assert_eq!(
        axis["stage_rows"][5],
        serde_json::json!({"stage": 5, "hard": 2, "soft": 4})
    );
    let planar = json(&["inspect", &model("ardrone_planar")]);
    assert_eq!(planar["polytopes"][0]["rows"], 4);
    assert_eq!(
        planar["polytopes"][0]["states"],
        serde_json::json!(["p_x", "p_y"])
    );
    assert_eq!(
        planar["stage_rows"][20],
        serde_json::json!({"stage": 20, "hard": 4, "soft": 8})
    );
    let masses = json(&["inspect", &model("masses")]);
    assert_eq!(
        masses["stage_rows"][0],
        serde_json::json!({"stage": 0, "hard": 6, "soft": 0})
    );
    assert_eq!(
        masses["stage_rows"][1],
        serde_json::json!({"stage": 1, "hard": 30, "soft": 0})
    );
    assert_eq!(
        masses["stage_rows"][30],
        serde_json::json!({"stage": 30, "hard": 24, "soft": 0})
    );
}

/// `--kernels` changes the code's layout only: every shipped model resolves
/// to the same factorisation under every value (issue 17 item 5), while
/// `dense_kernels` follows the setting where Riccati applies.
#[test]
fn inspect_picks_the_same_factorisation_under_every_kernels_value() {
    for name in MODELS {
        let by_kernels: Vec<serde_json::Value> = ["auto", "always", "never"]
            .iter()
            .map(|k| json(&["inspect", &model(name), "--kernels", k]))
            .collect();
        let chosen: Vec<&serde_json::Value> = by_kernels
            .iter()
            .map(|info| &info["settings"]["factorization"])
            .collect();
        assert!(chosen[0].is_string(), "{name}: {}", chosen[0]);
        assert!(
            chosen.iter().all(|f| *f == chosen[0]),
            "{name}: factorisation by --kernels auto/always/never: {chosen:?}"
        );
        let riccati_dense: Vec<&serde_json::Value> = by_kernels
            .iter()
            .map(|info| &info["factorizations"]["riccati"]["dense_kernels"])
            .collect();
        if riccati_dense[0].is_boolean() {
            assert_eq!(riccati_dense[2], &serde_json::json!(false), "{name}: never");
        }
    }
}

#[test]
fn inspect_axis_model_is_the_papers_eq_13_14() {
    let info = json(&["inspect", &model("ardrone_axis")]);
    let paper_a = [
        [1.0, 0.0499, 0.0011, 0.0007],
        [0.0, 0.9967, 0.0434, 0.0390],
        [0.0, -0.1241, 0.7485, 1.4894],
        [0.0, 0.0, 0.0, 1.0],
    ];
    let paper_b = [0.0007, 0.0390, 1.4894, 1.0];
    let (a, b) = (matrix(&info["a"]), matrix(&info["b"]));
    for i in 0..4 {
        for j in 0..4 {
            assert!(
                (a[i][j] - paper_a[i][j]).abs() <= 5e-5,
                "a[{i}][{j}] = {}",
                a[i][j]
            );
        }
        assert!((b[i][0] - paper_b[i]).abs() <= 5e-5, "b[{i}] = {}", b[i][0]);
    }
    assert_eq!(matrix(&info["c"]), vec![vec![1.0, 0.0, 0.0, 0.0]]);
}

#[test]
fn solve_objective_is_the_exported_objective_at_its_trajectory() {
    for name in MODELS {
        let solve = json(&["solve", &model(name)]);
        let export = json(&["export-qp", &model(name)]);
        let x = point(&solve);
        assert_eq!(
            x.len(),
            usize_of(&export["n"]),
            "{name}: solve's point fits the export"
        );
        let j = solve["objective"].as_f64().unwrap();
        let expected = objective(&export, &x);
        assert!(
            (j - expected).abs() <= 1e-9 * (1.0 + expected.abs()),
            "{name}: objective {j} vs export's {expected}"
        );
        // The equality rows' residual is the reported primal residual.
        let ax = a_times(&export, &x);
        let l = numbers(&export["l"]);
        let n_eq = usize_of(&export["n_eq"]);
        let primal = (0..n_eq)
            .map(|r| (ax[r] - l[r]).powi(2))
            .sum::<f64>()
            .sqrt();
        let reported = solve["primal_residual"].as_f64().unwrap();
        assert!(
            (primal - reported).abs() <= 1e-12,
            "{name}: {primal} vs {reported}"
        );
        assert_eq!(solve["status"], "ok", "{name}: {solve}");
        assert_eq!(solve["finite"], true);
    }
}

#[test]
fn export_qp_has_the_documented_shape() {
    for name in MODELS {
        let info = json(&["inspect", &model(name)]);
        let export = json(&["export-qp", &model(name)]);
        let (nx, nu, t) = (
            usize_of(&info["nx"]),
            usize_of(&info["nu"]),
            usize_of(&info["horizon"]),
        );
        let hard = usize_of(&info["rows"]["hard"]);
        let soft = usize_of(&info["rows"]["soft"]);
        let n_eq = t * nx + usize_of(&info["terminal_rows"]);
        let (n, m) = (usize_of(&export["n"]), usize_of(&export["m"]));
        assert_eq!(
            n,
            t * (nx + nu) + soft,
            "{name}: z then one slack per soft row"
        );
        assert_eq!(
            m,
            n_eq + hard + 2 * soft,
            "{name}: equalities, rows, slack signs"
        );
        assert_eq!(usize_of(&export["n_eq"]), n_eq);
        let (l, u) = (numbers(&export["l"]), numbers(&export["u"]));
        assert_eq!((l.len(), u.len(), numbers(&export["q"]).len()), (m, m, n));
        assert!(
            (0..n_eq).all(|r| l[r] == u[r]),
            "{name}: equalities are l = u rows"
        );
        assert!(
            (n_eq..m - soft).all(|r| l[r] == -1e20 && u[r] < 1e20),
            "{name}: a'x <= u rows"
        );
        assert!(
            (m - soft..m).all(|r| l[r] == 0.0 && u[r] == 1e20),
            "{name}: s >= 0 rows"
        );
        assert!(
            csc_entries(&export["A"])
                .iter()
                .all(|&(r, c, _)| r < m && c < n)
        );
        assert!(
            csc_entries(&export["P"])
                .iter()
                .all(|&(r, c, _)| r <= c && c < n)
        );
    }
}

#[test]
fn solve_takes_iterations_kappa_and_a_params_file() {
    let info = json(&["inspect", &model("ardrone_axis")]);
    let p = info["barrier_terms"].as_f64().unwrap();
    let solve = json(&[
        "solve",
        &model("ardrone_axis"),
        "--iterations",
        "3",
        "--kappa",
        "0.05",
    ]);
    assert_eq!(solve["iterations"], 3);
    assert_eq!(solve["kappa"], 0.05);
    assert!((solve["gap_bound"].as_f64().unwrap() - 0.05 * p).abs() < 1e-12);

    // x(1) = A x0 + B du(0) + w, with the file's x0 and w.
    let params = temp_file(
        "axis.json",
        r#"{"x0": [0.5, -0.2, 0.1, 0.05], "w": [0.001, 0.002, 0.0, 0.0], "setpoint": [-1.0],
            "bounds": {"lower_p": -2.0, "upper_p": 2.0}}"#,
    );
    let solve = json(&[
        "solve",
        &model("ardrone_axis"),
        "--params",
        params.to_str().unwrap(),
    ]);
    let (a, b) = (matrix(&info["a"]), matrix(&info["b"]));
    let (x0, w) = ([0.5, -0.2, 0.1, 0.05], [0.001, 0.002, 0.0, 0.0]);
    let du0 = matrix(&solve["du"])[0][0];
    let x1 = &matrix(&solve["x"])[0];
    for i in 0..4 {
        let expected: f64 = (0..4).map(|j| a[i][j] * x0[j]).sum::<f64>() + b[i][0] * du0 + w[i];
        assert!(
            (x1[i] - expected).abs() < 1e-9,
            "x1[{i}] = {} vs {expected}",
            x1[i]
        );
    }
    // Heading for -1 from 0.5 now: the first move is negative.
    assert!(du0 < 0.0, "du0 = {du0}");
    std::fs::remove_file(params).ok();
}

/// With the documented defaults, converged, some inequality row is (nearly) active.
#[test]
fn defaults_make_constraints_active() {
    for name in MODELS {
        let solve = json(&["solve", &model(name), "--iterations", "60"]);
        let export = json(&["export-qp", &model(name)]);
        let x = point(&solve);
        let ax = a_times(&export, &x);
        let (u, n_eq) = (numbers(&export["u"]), usize_of(&export["n_eq"]));
        let soft = numbers(&solve["slacks"]).len();
        let closest = (n_eq..ax.len() - soft)
            .map(|r| (u[r] - ax[r]) / u[r].abs().max(1.0))
            .fold(f64::INFINITY, f64::min);
        assert!(
            closest < 0.02,
            "{name}: the nearest row is {closest} from its bound"
        );
        assert!(closest > 0.0, "{name}: the barrier keeps the point inside");
    }
}

#[test]
fn errors_are_one_line_with_a_non_zero_exit() {
    let missing = error(&["inspect", "/nonexistent/spec.toml"]);
    assert!(missing.contains("/nonexistent/spec.toml"), "{missing}");

    let spec = temp_file(
        "bad.toml",
        &std::fs::read_to_string(model("ardrone_axis"))
            .unwrap()
            .replace("horizon = 20", "horizon = 0"),
    );
    let bad_spec = error(&["solve", spec.to_str().unwrap()]);
    assert!(
        bad_spec.contains("horizon") && bad_spec.contains(spec.to_str().unwrap()),
        "{bad_spec}"
    );
    std::fs::remove_file(spec).ok();

    let no_params = error(&["solve", &model("masses"), "--params", "/nonexistent/p.json"]);
    assert!(no_params.contains("/nonexistent/p.json"), "{no_params}");
    let params = temp_file("bad.json", r#"{"x0": [1, 2, 3]}"#);
    let bad_params = error(&[
        "export-qp",
        &model("masses"),
        "--params",
        params.to_str().unwrap(),
    ]);
    assert!(
        bad_params.contains("field `x0`") && bad_params.contains("expected 12 numbers"),
        "{bad_params}"
    );
    std::fs::remove_file(params).ok();

    for args in [
        vec![],
        vec!["frobnicate"],
        vec!["solve"],
        vec!["solve", "x.toml", "--iterations", "0"],
        vec!["solve", "x.toml", "--kappa", "-1"],
        vec!["solve", "x.toml", "--kappa", "nan"],
        vec!["inspect", "x.toml", "--bogus"],
    ] {
        let line = error(&args);
        assert!(line.contains("--help"), "{args:?}: {line}");
    }
}

/// Every doorway (the four commands and the build-script `Builder`) accepts
/// and refuses the same specs with the same message, because one function
/// decides (`pipeline::load`): a spec error, and a valid spec whose Newton
/// system is structurally singular (no cost and no row on `a`), which only
/// `generate` used to refuse. Nothing is written for a refused spec.
#[test]
fn every_command_refuses_a_bad_spec_with_the_same_message() {
    let axis = std::fs::read_to_string(model("ardrone_axis")).unwrap();
    let cases = [
        (
            // The Schur complement asked for, where only Riccati applies.
            "singular",
            axis.replace("q = [1.0, 0.2, 0.01, 0.05]", "q = [1.0, 0.2, 0.0, 0.05]")
                .replace("[solver]", "[solver]\nfactorization = \"schur\""),
            ":20:16: field `cost.q[2]`: `a` at stage 1 has no cost and no constraint row",
        ),
        (
            // Two terminal rows one input step cannot reach independently.
            "unreachable",
            axis.replace("horizon = 20", "horizon = 1").replace(
                "[solver]",
                "[[terminal]]\non = \"p\"\nvalue = 0.0\n\n[solver]",
            ),
            "field `terminal[1].on`: p(T) cannot be reached within the horizon (1)",
        ),
        (
            // A second run-time bound on p is `upper_p_2`, and so is the
            // run-time bound on a state named `p_2`.
            "bound-names",
            format!(
                "{}\n[[boxes]]\non = \"p\"\nlower = -10.0\nupper = \"runtime\"\n\n[[boxes]]\non = \"p_2\"\nlower = -10.0\nupper = \"runtime\"\n",
                axis.replace(
                    "states = [\"p\", \"v\", \"a\"]",
                    "states = [\"p\", \"v\", \"p_2\"]"
                )
            ),
            "field `boxes`: the run-time upper bound on p_2 and the run-time upper bound on p would both be the parameter `upper_p_2`",
        ),
        (
            "horizon",
            axis.replace("horizon = 20", "horizon = 0"),
            ":4:11: field `horizon`: expected a horizon of 1 to 1000 stages, found 0",
        ),
    ];
    for (tag, text, says) in cases {
        assert_ne!(text, axis, "{tag}: the edit applies");
        let spec = temp_file(&format!("refused-{tag}.toml"), &text);
        let spec = spec.to_str().unwrap();
        let out =
            std::env::temp_dir().join(format!("fastmpc-cli-{}-out-{tag}", std::process::id()));
        let out_str = out.to_str().unwrap();
        let mut messages: Vec<(String, String)> = [
            vec!["inspect", spec],
            vec!["solve", spec],
            vec!["export-qp", spec],
            vec!["generate", spec, "--lang", "c", "--out", out_str],
            vec!["generate", spec, "--lang", "rust", "--out", out_str],
        ]
        .iter()
        .map(|args| {
            let line = error(args);
            let message = line.strip_prefix("fastmpc-codegen: ").unwrap().to_string();
            (args.join(" "), message)
        })
        .collect();
        let built = fastmpc_codegen::Builder::new()
            .spec(spec)
            .out_dir(&out)
            .generate()
            .expect_err("the Builder refuses it too");
        messages.push(("Builder::generate".into(), built.to_string()));
        let (first, expected) = &messages[0];
        assert!(
            expected.starts_with(spec) && expected.contains(says),
            "{tag}: {first}: {expected}"
        );
        for (who, message) in &messages {
            assert_eq!(message, expected, "{tag}: `{who}` and `{first}` differ");
        }
        assert!(!out.exists(), "{tag}: {out_str} written for a refused spec");
        std::fs::remove_file(spec).ok();
    }
}

/// `inspect` reports both factorisations of the Newton step, and the one
/// `auto` chose is Riccati where it runs on dense kernels (the masses), else
/// the one the host's cost model predicts faster among those that apply;
/// the prediction it reports is the model's weights applied to the counts
/// and the workspace it reports. With a state that has no weight and no
/// row, Schur does not apply (it says why) and `auto` takes Riccati.
#[test]
fn inspect_reports_both_factorizations_and_autos_choice() {
    use fastmpc_codegen::describe::cost::HOST;
    fn flops(info: &Value, f: &str) -> Option<u64> {
        info["factorizations"][f]["flops_per_iteration"].as_u64()
    }
    /// The host model on what `inspect` reports of `f` (f64: 8 bytes a value).
    fn predicted(info: &Value, f: &str) -> f64 {
        let side = &info["factorizations"][f];
        let count = |k: &str| side["counts_per_solve"][k].as_f64().expect(k);
        let values = side["workspace_bytes"].as_f64().expect("workspace") / 8.0;
        let unrolled = count("flops") - count("kernel_flops");
        let ours = HOST.unrolled_flop * unrolled
            + HOST.kernel_flop * count("kernel_flops")
            + HOST.division * count("divisions")
            + HOST.square_root * count("square_roots")
            + HOST.load * count("loads")
            + HOST.store * count("stores")
            + HOST.workspace_value * values;
        let reported = side["predicted_solve"]["host_ns"]
            .as_f64()
            .expect("host_ns");
        assert!(
            (ours - reported).abs() <= 1e-9 * ours,
            "{f}: inspect predicts {reported}, its counts give {ours}"
        );
        ours
    }
    for name in MODELS {
        let info = json(&["inspect", &model(name)]);
        assert!(flops(&info, "schur").is_some() && flops(&info, "riccati").is_some());
        let kernels = info["factorizations"]["riccati"]["dense_kernels"] == true;
        assert_eq!(
            kernels,
            name == "masses",
            "{name}: only the masses' A is dense"
        );
        let chosen = if kernels || predicted(&info, "riccati") < predicted(&info, "schur") {
            "riccati"
        } else {
            "schur"
        };
        assert_eq!(info["settings"]["factorization"], chosen, "{name}");
    }
    let axis = std::fs::read_to_string(model("ardrone_axis")).unwrap();
    let semi_definite = axis.replace("q = [1.0, 0.2, 0.01, 0.05]", "q = [1.0, 0.2, 0.0, 0.05]");
    assert_ne!(semi_definite, axis);
    let spec = temp_file("semi-definite.toml", &semi_definite);
    let info = json(&["inspect", spec.to_str().unwrap()]);
    assert_eq!(info["settings"]["factorization"], "riccati");
    assert!(flops(&info, "riccati").is_some());
    let refused = info["factorizations"]["schur"]["refused"].as_str().unwrap();
    assert!(
        refused.contains("`a` at stage 1 has no cost and no constraint row"),
        "{refused}"
    );
}

/// Two run-time bounds on the same side of one variable (a hard and a soft
/// box on `p`, both upper sides at run time) are two parameters with their
/// own names, `upper_p` and `upper_p_2`, in `inspect` and in the emitted
/// solvers alike.
#[test]
fn two_run_time_bounds_on_one_side_have_their_own_names() {
    let axis = std::fs::read_to_string(model("ardrone_axis")).unwrap();
    let text = format!("{axis}\n[[boxes]]\non = \"p\"\nlower = -10.0\nupper = \"runtime\"\n");
    let spec = temp_file("two-runtime.toml", &text);
    let spec = spec.to_str().unwrap();
    let info = json(&["inspect", spec]);
    assert_eq!(
        info["bounds"],
        serde_json::json!(["lower_p", "upper_p", "upper_p_2"])
    );
    let out = std::env::temp_dir().join(format!("fastmpc-cli-{}-two-runtime", std::process::id()));
    json(&[
        "generate",
        spec,
        "--lang",
        "rust",
        "--out",
        out.to_str().unwrap(),
    ]);
    let source = std::fs::read_to_string(out.join("src/lib.rs")).unwrap();
    assert!(source.contains("pub upper_p: f64") && source.contains("pub upper_p_2: f64"));
}
