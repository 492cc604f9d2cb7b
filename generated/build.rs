//! Generates one solver module per vehicle model into OUT_DIR.
fn main() {
    let result = fastmpc_codegen::Builder::new()
        .spec("models/ardrone_axis.toml")
        .spec("models/ardrone_planar.toml")
        .spec("models/masses.toml")
        .generate();
    if let Err(e) = result {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
