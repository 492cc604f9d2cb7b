//! The benchmark's solvers (`fastmpc-bench`), generated into OUT_DIR:
//!
//! - the axis model at the bench-only horizons T = 10, 30, 60: the shipped
//!   `generated/models/ardrone_axis.toml` with another `name` and `horizon`
//!   (derived here, so the horizons cannot drift apart from the shipped
//!   spec), as specs in `OUT_DIR/bench-models/` and Rust modules in OUT_DIR;
//! - the emitted C of every bench problem, compiled twice (gcc -O2 and -O3,
//!   both with -ffp-contract=off) into static libraries whose symbols carry
//!   the prefixes `<name>_o2` and `<name>_o3`, so both link into one binary.

use std::path::{Path, PathBuf};

use fastmpc_codegen::emit::c;
use fastmpc_codegen::pipeline::{self, Accepted};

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
/// gcc optimisation levels of the C rows.
const C_OPT_LEVELS: [u32; 2] = [2, 3];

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

    let axis_spec = models.join("ardrone_axis.toml");
    let spec_dir = out.join("bench-models");
    std::fs::create_dir_all(&spec_dir).map_err(|e| format!("{}: {e}", spec_dir.display()))?;
    let mut specs: Vec<PathBuf> = SHIPPED
        .iter()
        .map(|name| models.join(format!("{name}.toml")))
        .collect();
    let mut builder = fastmpc_codegen::Builder::new();
    for horizon in AXIS_HORIZONS {
        let path = spec_dir.join(format!("ardrone_axis_t{horizon}.toml"));
        write_axis_at_horizon(&axis_spec, horizon, &path)?;
        builder = builder.spec(&path);
        specs.push(path);
    }
    builder.generate().map_err(|e| e.to_string())?;

    for spec in &specs {
        println!("cargo:rerun-if-changed={}", spec.display());
        let model = pipeline::load(spec, Default::default()).map_err(|e| e.to_string())?;
        for opt in C_OPT_LEVELS {
            compile_c(&model, spec, opt, &out)?;
        }
    }
    Ok(())
}

/// The shipped axis spec with `name = "ardrone_axis_t<T>"` and `horizon = T`.
fn write_axis_at_horizon(spec: &Path, horizon: usize, path: &Path) -> Result<(), String> {
    let text = std::fs::read_to_string(spec).map_err(|e| format!("{}: {e}", spec.display()))?;
    let mut table: toml::Table = text
        .parse()
        .map_err(|e| format!("{}: {e}", spec.display()))?;
    table.insert(
        "name".into(),
        toml::Value::String(format!("ardrone_axis_t{horizon}")),
    );
    table.insert("horizon".into(), toml::Value::Integer(horizon as i64));
    let derived = format!(
        "# Derived by runtime/bench/build.rs from {} (only name and horizon differ).\n{}",
        spec.display(),
        toml::to_string(&table).map_err(|e| e.to_string())?
    );
    // Rewriting an unchanged file would make it newer than this run, and
    // its `rerun-if-changed` would rerun the script (and the C compiles) at
    // every build.
    if std::fs::read_to_string(path).is_ok_and(|old| old == derived) {
        return Ok(());
    }
    std::fs::write(path, derived).map_err(|e| format!("{}: {e}", path.display()))
}

/// Emit the C of `model` with the prefix `<name>_o<opt>` and compile it at `-O<opt>`.
fn compile_c(model: &Accepted, spec: &Path, opt: u32, out: &Path) -> Result<(), String> {
    let prefix = format!("{}_o{opt}", model.problem.name);
    let folder = out.join("c").join(&prefix);
    let config = c::Config::new(spec.display().to_string()).with_prefix(&prefix);
    model
        .write_c_folder(&config, &folder)
        .map_err(|e| e.to_string())?;
    // The bench mirrors `<prefix>_status` and reads the params and workspace
    // as doubles; these sizes let it check that layout before the first call
    // (a mirror that drifted from the header would corrupt the stack).
    let layout = folder.join(format!("{prefix}_layout.c"));
    let layout_c = format!(
        "#include \"{prefix}.h\"\n\
         unsigned long {prefix}_status_bytes(void) {{ return sizeof({prefix}_status); }}\n\
         unsigned long {prefix}_params_bytes(void) {{ return sizeof({prefix}_params); }}\n\
         unsigned long {prefix}_workspace_bytes(void) {{ return sizeof({prefix}_workspace); }}\n"
    );
    std::fs::write(&layout, layout_c).map_err(|e| format!("{}: {e}", layout.display()))?;
    cc::Build::new()
        .file(folder.join(format!("{prefix}.c")))
        .file(&layout)
        .include(&folder)
        .opt_level(opt)
        .debug(false)
        .flag("-std=c99")
        .flag("-ffp-contract=off")
        .try_compile(&prefix)
        .map_err(|e| format!("compiling the emitted C of {prefix}: {e}"))
}
