use fastmpc_codegen::describe::{self, interp::Machine};
use fastmpc_codegen::reference::ReferenceSolver;
fn main() {
    let f = std::env::args().nth(1).unwrap_or("ardrone_axis".into());
    let p = fastmpc_codegen::load(format!("generated/models/{f}.toml")).unwrap();
    let prog = describe::describe(&p, Default::default()).expect("describes");
    let mut params = fastmpc_codegen::Params::zeros(&p);
    params.x0[0] = 1.0;
    let pv = describe::interp::param_values(&p, &params);
    let mut m = Machine::new(&prog);
    let mut r = ReferenceSolver::new(&p);
    for _ in 0..3 {
        m.run(&prog, prog.layout.solve, &pv, 6);
        let st = r.solve(&params);
        let s = &m.scalars; let l = &prog.layout;
        println!("interp: primal {:.6e} dual {:.6e} start {:.6e} capped {}", s[l.status_primal.0], s[l.status_dual.0], s[l.status_start.0], s[l.status_capped.0]);
        println!("ref:    primal {:.6e} dual {:.6e} start {:.6e} capped {}", st.primal_residual, st.dual_residual, st.start_residual, st.line_search_capped);
    }
}
