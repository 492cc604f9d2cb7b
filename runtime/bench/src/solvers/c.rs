//! The generated C as bench rows, through FFI: `runtime/bench/build.rs` emits the
//! C of every bench problem with the prefixes `<name>_o2` and `<name>_o3`
//! and compiles it at gcc -O2 and -O3 (with -ffp-contract=off).
//!
//! The C structs hold doubles only (the emitted header says so and
//! `<name>.c` checks the workspace size at compile time), so a workspace is
//! `WORKSPACE_BYTES / 8` doubles and a `<prefix>_params` is its fields'
//! doubles in declaration order: `x0`, `w`, `target`, the run-time bounds,
//! then per polytope group its coefficients `[T][rows][states]` and offsets
//! `[T][rows]`. The bench checks the C against the generated Rust on the
//! bench instances before timing it (see `check_against_rust`), which would
//! catch a layout that differs.

use std::ffi::{c_int, c_uint, c_ulong};

use fastmpc_codegen::Problem;

use super::StepSolver;
use crate::instances::Instance;
use crate::problems::ProblemId;

/// `<prefix>_status`, as the emitted header declares it.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct Status {
    pub iterations: c_uint,
    pub primal_residual: f64,
    pub dual_residual: f64,
    pub start_residual: f64,
    pub line_search_capped: c_int,
    pub gap_bound: f64,
    pub finite: c_int,
    pub factored: c_int,
    pub code: c_int,
}

/// The generated C solver of `problem` at `gcc -O<level>` (2 or 3).
pub fn solver(problem: ProblemId, level: u32) -> Result<Box<dyn StepSolver>, String> {
    Ok(match (problem, level) {
        (ProblemId::AxisT10, 2) => Box::new(CBench::<axis_t10_o2::Api>::default()),
        (ProblemId::AxisT10, 3) => Box::new(CBench::<axis_t10_o3::Api>::default()),
        (ProblemId::AxisT20, 2) => Box::new(CBench::<axis_t20_o2::Api>::default()),
        (ProblemId::AxisT20, 3) => Box::new(CBench::<axis_t20_o3::Api>::default()),
        (ProblemId::AxisT30, 2) => Box::new(CBench::<axis_t30_o2::Api>::default()),
        (ProblemId::AxisT30, 3) => Box::new(CBench::<axis_t30_o3::Api>::default()),
        (ProblemId::AxisT60, 2) => Box::new(CBench::<axis_t60_o2::Api>::default()),
        (ProblemId::AxisT60, 3) => Box::new(CBench::<axis_t60_o3::Api>::default()),
        (ProblemId::Planar, 2) => Box::new(CBench::<planar_o2::Api>::default()),
        (ProblemId::Planar, 3) => Box::new(CBench::<planar_o3::Api>::default()),
        (ProblemId::Masses, 2) => Box::new(CBench::<masses_o2::Api>::default()),
        (ProblemId::Masses, 3) => Box::new(CBench::<masses_o3::Api>::default()),
        (ProblemId::CrazyflieT10, 2) => Box::new(CBench::<crazyflie_t10_o2::Api>::default()),
        (ProblemId::CrazyflieT10, 3) => Box::new(CBench::<crazyflie_t10_o3::Api>::default()),
        (ProblemId::CrazyflieT20, 2) => Box::new(CBench::<crazyflie_t20_o2::Api>::default()),
        (ProblemId::CrazyflieT20, 3) => Box::new(CBench::<crazyflie_t20_o3::Api>::default()),
        _ => return Err(format!("no generated C at -O{level} (built: -O2, -O3)")),
    })
}

/// One emitted C solver: its sizes and its functions.
pub trait CApi {
    const HORIZON: usize;
    const NX: usize;
    const NU: usize;
    /// Doubles in the workspace struct.
    const WORKSPACE_DOUBLES: usize;
    /// Doubles in the params struct.
    const PARAMS_DOUBLES: usize;
    /// `<prefix>_init`.
    fn init(workspace: &mut [f64]);
    /// `<prefix>_solve`.
    fn solve(workspace: &mut [f64], params: &[f64]) -> Status;
    /// `<prefix>_inputs` and `<prefix>_states` into z order.
    fn z(workspace: &[f64]) -> Vec<f64>;
    /// `sizeof` of the C status, params and workspace structs (from the
    /// layout file `runtime/bench/build.rs` compiles beside the solver).
    fn c_sizes() -> [usize; 3];

    /// Whether the mirrors here have the sizes of the C structs; checked
    /// before the first call, since a `Status` that drifted from the header
    /// would have the C write past it.
    fn check_layout() -> Result<(), String> {
        let rust = [
            size_of::<Status>(),
            Self::PARAMS_DOUBLES * 8,
            Self::WORKSPACE_DOUBLES * 8,
        ];
        let c = Self::c_sizes();
        if rust == c {
            Ok(())
        } else {
            Err(format!(
                "the bench's mirrors of the C structs (status, params, workspace) \
                 are {rust:?} bytes, the emitted header's {c:?}"
            ))
        }
    }
}

/// The FFI of one prefix; the sizes come from the generated Rust module of
/// the same spec (one solver description, so the same sizes).
macro_rules! c_api {
    ($name:ident, $prefix:literal, $rust:path) => {
        pub mod $name {
            use $rust as generated;

            use super::{CApi, Status, c_ulong};

            unsafe extern "C" {
                #[link_name = concat!($prefix, "_init")]
                fn init(ws: *mut f64);
                #[link_name = concat!($prefix, "_solve")]
                fn solve(ws: *mut f64, params: *const f64) -> Status;
                #[link_name = concat!($prefix, "_inputs")]
                fn inputs(ws: *const f64, du: *mut f64);
                #[link_name = concat!($prefix, "_states")]
                fn states(ws: *const f64, x: *mut f64);
                #[link_name = concat!($prefix, "_status_bytes")]
                fn status_bytes() -> c_ulong;
                #[link_name = concat!($prefix, "_params_bytes")]
                fn params_bytes() -> c_ulong;
                #[link_name = concat!($prefix, "_workspace_bytes")]
                fn workspace_bytes() -> c_ulong;
            }

            pub struct Api;

            impl CApi for Api {
                const HORIZON: usize = generated::HORIZON;
                const NX: usize = generated::NX;
                const NU: usize = generated::NU;
                const WORKSPACE_DOUBLES: usize = generated::WORKSPACE_BYTES / 8;
                const PARAMS_DOUBLES: usize = size_of::<generated::Params>() / 8;

                fn init(workspace: &mut [f64]) {
                    assert_eq!(workspace.len(), Self::WORKSPACE_DOUBLES);
                    // SAFETY: the workspace has the size of the C struct
                    // (doubles only, checked by the emitted C).
                    unsafe { init(workspace.as_mut_ptr()) }
                }

                fn solve(workspace: &mut [f64], params: &[f64]) -> Status {
                    assert_eq!(workspace.len(), Self::WORKSPACE_DOUBLES);
                    assert_eq!(params.len(), Self::PARAMS_DOUBLES);
                    // SAFETY: both buffers have the sizes of their C structs.
                    unsafe { solve(workspace.as_mut_ptr(), params.as_ptr()) }
                }

                fn c_sizes() -> [usize; 3] {
                    // SAFETY: the layout functions take nothing and return sizeof.
                    let sizes = unsafe { [status_bytes(), params_bytes(), workspace_bytes()] };
                    sizes.map(|bytes| bytes as usize)
                }

                fn z(workspace: &[f64]) -> Vec<f64> {
                    assert_eq!(workspace.len(), Self::WORKSPACE_DOUBLES);
                    let (t, nx, nu) = (Self::HORIZON, Self::NX, Self::NU);
                    let mut du = vec![0.0; t * nu];
                    let mut x = vec![0.0; t * nx];
                    // SAFETY: du holds [T][NU] and x [T][NX] doubles, as the
                    // accessors write.
                    unsafe {
                        inputs(workspace.as_ptr(), du.as_mut_ptr());
                        states(workspace.as_ptr(), x.as_mut_ptr());
                    }
                    let mut z = Vec::with_capacity(t * (nx + nu));
                    for k in 0..t {
                        z.extend_from_slice(&du[k * nu..][..nu]);
                        z.extend_from_slice(&x[k * nx..][..nx]);
                    }
                    z
                }
            }
        }
    };
}

c_api!(
    axis_t10_o2,
    "ardrone_axis_t10_o2",
    crate::generated::ardrone_axis_t10
);
c_api!(
    axis_t10_o3,
    "ardrone_axis_t10_o3",
    crate::generated::ardrone_axis_t10
);
c_api!(
    axis_t20_o2,
    "ardrone_axis_o2",
    fastmpc_generated::ardrone_axis
);
c_api!(
    axis_t20_o3,
    "ardrone_axis_o3",
    fastmpc_generated::ardrone_axis
);
c_api!(
    axis_t30_o2,
    "ardrone_axis_t30_o2",
    crate::generated::ardrone_axis_t30
);
c_api!(
    axis_t30_o3,
    "ardrone_axis_t30_o3",
    crate::generated::ardrone_axis_t30
);
c_api!(
    axis_t60_o2,
    "ardrone_axis_t60_o2",
    crate::generated::ardrone_axis_t60
);
c_api!(
    axis_t60_o3,
    "ardrone_axis_t60_o3",
    crate::generated::ardrone_axis_t60
);
c_api!(
    planar_o2,
    "ardrone_planar_o2",
    fastmpc_generated::ardrone_planar
);
c_api!(
    planar_o3,
    "ardrone_planar_o3",
    fastmpc_generated::ardrone_planar
);
c_api!(masses_o2, "masses_o2", fastmpc_generated::masses);
c_api!(masses_o3, "masses_o3", fastmpc_generated::masses);
c_api!(
    crazyflie_t10_o2,
    "crazyflie_o2",
    fastmpc_generated::crazyflie
);
c_api!(
    crazyflie_t10_o3,
    "crazyflie_o3",
    fastmpc_generated::crazyflie
);
c_api!(
    crazyflie_t20_o2,
    "crazyflie_t20_o2",
    fastmpc_generated::crazyflie_t20
);
c_api!(
    crazyflie_t20_o3,
    "crazyflie_t20_o3",
    fastmpc_generated::crazyflie_t20
);

/// The doubles of a `<prefix>_params` for one instance (see the module doc).
pub fn flat_params(problem: &Problem, params: &fastmpc_codegen::Params) -> Vec<f64> {
    let mut flat: Vec<f64> = params
        .x0
        .iter()
        .chain(params.w.iter())
        .chain(params.target.iter())
        .chain(params.bounds.iter())
        .copied()
        .collect();
    for (group, stages) in problem.polytopes.iter().zip(&params.polytopes) {
        for stage in stages {
            for r in 0..group.rows {
                flat.extend((0..group.states.len()).map(|c| stage.a[(r, c)]));
            }
        }
        for stage in stages {
            flat.extend(stage.b.iter().copied());
        }
    }
    flat
}

/// A C solver with its workspace and the prepared params.
pub struct CBench<A: CApi> {
    workspace: Vec<f64>,
    params: Vec<Vec<f64>>,
    _api: std::marker::PhantomData<A>,
}

impl<A: CApi> Default for CBench<A> {
    fn default() -> Self {
        let mut workspace = vec![0.0; A::WORKSPACE_DOUBLES];
        A::init(&mut workspace);
        CBench {
            workspace,
            params: Vec::new(),
            _api: std::marker::PhantomData,
        }
    }
}

impl<A: CApi> StepSolver for CBench<A> {
    fn clear(&mut self) {
        self.params.clear();
        A::init(&mut self.workspace);
    }

    fn push(&mut self, problem: &Problem, instance: &Instance) -> Result<usize, String> {
        A::check_layout()?;
        let params = flat_params(problem, &instance.params);
        if params.len() != A::PARAMS_DOUBLES {
            return Err(format!(
                "the C params of {} hold {} doubles, the instance gives {}",
                problem.name,
                A::PARAMS_DOUBLES,
                params.len()
            ));
        }
        self.params.push(params);
        Ok(self.params.len() - 1)
    }

    fn reset(&mut self) {
        A::init(&mut self.workspace);
    }

    fn step(&mut self, index: usize) {
        let status = A::solve(&mut self.workspace, &self.params[index]);
        std::hint::black_box(status);
    }

    fn z(&self) -> Vec<f64> {
        A::z(&self.workspace)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every C row's mirrors have the sizes of the emitted structs.
    #[test]
    fn mirrors_have_the_sizes_of_the_emitted_structs() {
        fn check<A: CApi>() -> Result<(), String> {
            A::check_layout()
        }
        let checks = [
            check::<axis_t10_o2::Api>(),
            check::<axis_t20_o3::Api>(),
            check::<axis_t30_o2::Api>(),
            check::<axis_t60_o3::Api>(),
            check::<planar_o2::Api>(),
            check::<masses_o3::Api>(),
            check::<crazyflie_t10_o2::Api>(),
            check::<crazyflie_t20_o3::Api>(),
        ];
        for check in checks {
            assert_eq!(check, Ok(()));
        }
        // The status holds unsigned iterations, four doubles and four ints.
        assert_eq!(size_of::<Status>(), axis_t10_o2::Api::c_sizes()[0]);
    }
}
