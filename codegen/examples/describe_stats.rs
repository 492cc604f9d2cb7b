use fastmpc_codegen::describe::{self, interp::Machine};
fn main() {
    for f in ["ardrone_axis", "ardrone_planar", "masses"] {
        let p = fastmpc_codegen::load(format!("generated/models/{f}.toml")).unwrap();
        let t0 = std::time::Instant::now();
        let prog = describe::describe(&p, Default::default()).expect("describes");
        let el = t0.elapsed();
        println!(
            "{f}: describe {:?}, flops/iter {}, flops/solve {}, ws bytes {}",
            el,
            prog.flops(prog.layout.iterate),
            prog.flops(prog.layout.solve),
            prog.workspace_bytes()
        );
        let mut params = fastmpc_codegen::Params::zeros(&p);
        params.x0[0] = 1.0;
        if f != "masses" {
            params.target[0] = 0.0;
        }
        let pv = describe::interp::param_values(&p, &params);
        let mut m = Machine::new(&prog);
        for it in [6, 6, 30] {
            m.run(&prog, prog.layout.solve, &pv, it);
            let s = &m.scalars;
            let l = &prog.layout;
            println!(
                "  it {it}: primal {:.3e} dual {:.3e} start {:.3e} capped {} finite {} du0 {:?}",
                s[l.status_primal.0],
                s[l.status_dual.0],
                s[l.status_start.0],
                s[l.status_capped.0],
                s[l.status_finite.0],
                &m.arrays[l.du.0][0]
            );
        }
    }
}
