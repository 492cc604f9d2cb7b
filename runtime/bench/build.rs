//! The benchmark's solvers (`fastmpc-bench`), generated into OUT_DIR:
//!
//! - the axis model at the bench-only horizons T = 10, 30, 60: the shipped
//!   `generated/models/ardrone_axis.toml` with another `name` and `horizon`;
//! - every shipped spec with each factorisation named instead of `auto`:
//!   `<name>_schur` and `<name>_riccati` (`[solver] factorization`), so the
//!   bench times both side by side (auto's pick is one of them);
//!
//! - every shipped spec's C in single precision (`solver.precision = "f32"`,
//!   the prefix `<name>_f32_o2`, gcc -O2 only); its Rust is
//!   `fastmpc_generated::f32::<name>`;
//!
//!   all derived here, so they cannot drift apart from the shipped specs,
//!   as specs in `OUT_DIR/bench-models/` and Rust modules in OUT_DIR (what
//!   `fastmpc_codegen::Builder` writes: `pipeline::load` and `rust_module`);
//! - the emitted C of every bench problem, compiled with gcc -O2 and -O3
//!   (as many at once as cargo gives the script jobs)
//!   (in a release build; -O0 in the dev profile, see `gcc_opt_level`)
//!   (the factorisation variants at -O2 only), all with -ffp-contract=off,
//!   into static libraries whose symbols carry the prefixes `<name>_o2` and
//!   `<name>_o3`, so all of them link into one binary.

use std::path::{Path, PathBuf};

use fastmpc_codegen::describe::Options;
use fastmpc_codegen::emit::c;
use fastmpc_codegen::pipeline::{self, Accepted};
use fastmpc_codegen::spec::problem::Precision;

/// Horizons of the axis model the bench adds to the shipped T = 20.
const AXIS_HORIZONS: [usize; 3] = [10, 30, 60];
/// The shipped specs the bench runs as they are.
const SHIPPED: [&str; 5] = [
    "ardrone_axis",
    "ardrone_planar",
    "masses",
    "crazyflie",
    "crazyflie_t20",
];
/// The factorisations every shipped spec is derived with (`auto` picks one).
const FACTORIZATIONS: [&str; 2] = ["schur", "riccati"];
/// gcc optimisation levels of the C rows of the specs as they are.
const C_OPT_LEVELS: [u32; 2] = [2, 3];
/// The same for the factorisation variants (what the Schur/Riccati rows need).
const VARIANT_C_OPT_LEVELS: [u32; 1] = [2];

fn main() {
    if let Err(message) = run() {
        eprintln!("error: {message}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let out = PathBuf::from(std::env::var_os("OUT_DIR").ok_or("OUT_DIR is not set")?);
    let models = Path::new("../../generated/models");
    println!("cargo:rerun-if-changed=build.rs");
    let spec_dir = out.join("bench-models");
    std::fs::create_dir_all(&spec_dir).map_err(|e| format!("{}: {e}", spec_dir.display()))?;
    let mut compiles = Compiles::new();

    for name in SHIPPED {
        let spec = models.join(format!("{name}.toml"));
        println!("cargo:rerun-if-changed={}", spec.display());
        // The shipped modules are `fastmpc_generated`'s; only their C is built here.
        let model = load(&spec)?;
        for opt in C_OPT_LEVELS {
            compile_c(&model, &spec, opt, &out, &mut compiles)?;
        }
        let single = pipeline::load(
            &spec,
            Options {
                precision: Some(Precision::F32),
                ..Options::default()
            },
        )
        .map_err(|e| e.to_string())?;
        compile_c_as(
            &single,
            &spec,
            &format!("{name}_f32_o2"),
            2,
            &out,
            &mut compiles,
        )?;
        for factorization in FACTORIZATIONS {
            let variant = format!("{name}_{factorization}");
            let path = spec_dir.join(format!("{variant}.toml"));
            let what = format!("name and `solver.factorization = \"{factorization}\"`");
            write_derived(&spec, &path, &what, |table| {
                table.insert("name".into(), variant.clone().into());
                solver_table(table)?.insert("factorization".into(), factorization.into());
                Ok(())
            })?;
            generate(&path, &VARIANT_C_OPT_LEVELS, &out, &mut compiles)?;
        }
    }

    let axis_spec = models.join("ardrone_axis.toml");
    for horizon in AXIS_HORIZONS {
        let path = spec_dir.join(format!("ardrone_axis_t{horizon}.toml"));
        write_derived(&axis_spec, &path, "name and horizon", |table| {
            table.insert("name".into(), format!("ardrone_axis_t{horizon}").into());
            table.insert("horizon".into(), (horizon as i64).into());
            Ok(())
        })?;
        generate(&path, &C_OPT_LEVELS, &out, &mut compiles)?;
    }
    compile_all(compiles)
}

/// Validate and describe `spec` (the message names the file and field).
fn load(spec: &Path) -> Result<Accepted, String> {
    pipeline::load(spec, Options::default()).map_err(|e| e.to_string())
}

/// The Rust module `OUT_DIR/<name>.rs` of the derived `spec` and its C at `levels`.
fn generate(
    spec: &Path,
    levels: &[u32],
    out: &Path,
    compiles: &mut Compiles,
) -> Result<(), String> {
    println!("cargo:rerun-if-changed={}", spec.display());
    let model = load(spec)?;
    let module = model
        .rust_module(&spec.display().to_string())
        .map_err(|e| e.to_string())?;
    let path = out.join(format!("{}.rs", model.problem.name));
    std::fs::write(&path, module).map_err(|e| format!("{}: {e}", path.display()))?;
    for &opt in levels {
        compile_c(&model, spec, opt, out, compiles)?;
    }
    Ok(())
}

/// The `[solver]` table of a spec, created when the spec has none.
fn solver_table(table: &mut toml::Table) -> Result<&mut toml::Table, String> {
    table
        .entry("solver")
        .or_insert_with(|| toml::Table::new().into())
        .as_table_mut()
        .ok_or_else(|| "field `solver`: expected a table".to_string())
}

/// `spec` with the edits of `edit` (which change only `what`) at `path`.
fn write_derived(
    spec: &Path,
    path: &Path,
    what: &str,
    edit: impl FnOnce(&mut toml::Table) -> Result<(), String>,
) -> Result<(), String> {
    let text = std::fs::read_to_string(spec).map_err(|e| format!("{}: {e}", spec.display()))?;
    let mut table: toml::Table = text
        .parse()
        .map_err(|e| format!("{}: {e}", spec.display()))?;
    edit(&mut table).map_err(|e| format!("{}: {e}", spec.display()))?;
    let derived = format!(
        "# Derived by runtime/bench/build.rs from {} (only {what} differ).\n{}",
        spec.display(),
        toml::to_string(&table).map_err(|e| e.to_string())?
    );
    // Unchanged, it keeps the spec's mtime, so that the script does not
    // run again (31 C compiles) at the next build.
    fastmpc_codegen::builder::write_derived_spec(path, &derived, spec).map_err(|e| e.to_string())
}
/// Emit the C of `model` with the prefix `<name>_o<opt>` and compile it at `-O<opt>`.
fn compile_c(
    model: &Accepted,
    spec: &Path,
    opt: u32,
    out: &Path,
    compiles: &mut Compiles,
) -> Result<(), String> {
    compile_c_as(
        model,
        spec,
        &format!("{}_o{opt}", model.problem.name),
        opt,
        out,
        compiles,
    )
}

/// Emit the C of `model` with `prefix`, to be compiled at `-O<opt>` by
/// [`compile_all`].
fn compile_c_as(
    model: &Accepted,
    spec: &Path,
    prefix: &str,
    opt: u32,
    out: &Path,
    compiles: &mut Compiles,
) -> Result<(), String> {
    let folder = out.join("c").join(prefix);
    let config = c::Config::new(spec.display().to_string()).with_prefix(prefix);
    model
        .write_c_folder(&config, &folder)
        .map_err(|e| e.to_string())?;
    // The bench mirrors `<prefix>_status` and reads the params and workspace
    // as reals; these sizes let it check that layout before the first call
    // (a mirror that drifted from the header would corrupt the stack).
    let layout = folder.join(format!("{prefix}_layout.c"));
    let layout_c = format!(
        "#include \"{prefix}.h\"\n\
         unsigned long {prefix}_status_bytes(void) {{ return sizeof({prefix}_status); }}\n\
         unsigned long {prefix}_params_bytes(void) {{ return sizeof({prefix}_params); }}\n\
         unsigned long {prefix}_workspace_bytes(void) {{ return sizeof({prefix}_workspace); }}\n"
    );
    std::fs::write(&layout, layout_c).map_err(|e| format!("{}: {e}", layout.display()))?;
    let mut build = cc::Build::new();
    build
        .file(folder.join(format!("{prefix}.c")))
        .file(&layout)
        .include(&folder)
        .opt_level(gcc_opt_level(opt))
        .debug(false)
        .flag("-std=c99")
        .flag("-ffp-contract=off");
    compiles.push((prefix.to_string(), build));
    Ok(())
}

/// The C libraries emitted so far (prefix and its build), compiled by
/// [`compile_all`] once all are written.
type Compiles = Vec<(String, cc::Build)>;

/// Compile the emitted C libraries, as many at a time as cargo gives this
/// script jobs (`NUM_JOBS`): 31 gcc runs of unrolled solvers, the longest
/// step of a fresh build when run one after another.
fn compile_all(jobs: Compiles) -> Result<(), String> {
    let threads = std::env::var("NUM_JOBS")
        .ok()
        .and_then(|n| n.parse::<usize>().ok())
        .unwrap_or(1)
        .clamp(1, jobs.len().max(1));
    let next = std::sync::atomic::AtomicUsize::new(0);
    let failures: Vec<String> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| {
                    let mut failed = Vec::new();
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        let Some((prefix, build)) = jobs.get(i) else {
                            return failed;
                        };
                        if let Err(e) = build.try_compile(prefix) {
                            failed.push(format!("compiling the emitted C of {prefix}: {e}"));
                        }
                    }
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| {
                w.join()
                    .unwrap_or_else(|_| vec!["a compile thread panicked".into()])
            })
            .collect()
    });
    if failures.is_empty() {
        Ok(())
    } else {
        Err(failures.join("\n"))
    }
}

/// gcc's optimisation level for the rows named `-O<opt>`: that level in a
/// release build. In the dev profile (`cargo check`, `clippy`, `doc`, a
/// debug build) it is -O0: nothing measured there means anything, the
/// symbols and the results (no contraction either way) are the same, and
/// CI's lint and docs steps would otherwise run gcc's optimiser on every
/// bench solver twice more.
fn gcc_opt_level(opt: u32) -> u32 {
    if std::env::var("PROFILE").as_deref() == Ok("release") {
        opt
    } else {
        0
    }
}
