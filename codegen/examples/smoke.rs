fn main() {
    for f in ["ardrone_axis", "ardrone_planar", "masses"] {
        let p = fastmpc_codegen::load(format!("generated/models/{f}.toml")).unwrap();
        println!(
            "{f}: nx {} nu {} rows {:?} slots {}",
            p.nx(),
            p.nu(),
            p.row_counts(),
            p.bound_slots.len()
        );
        if f == "ardrone_axis" {
            println!("{:.4}{:.4}", p.model.a, p.model.b);
        }
    }
}
