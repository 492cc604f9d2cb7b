//! The generated C as bench rows, through FFI: `runtime/bench/build.rs` emits the
//! C of every bench problem with the prefixes `<name>_o2` and `<name>_o3`
//! and compiles it at gcc -O2 and -O3 (with -ffp-contract=off); the shipped
//! specs' factorisation variants and their single-precision C at -O2 only
//! (`<name>_schur_o2`, ..., `<name>_f32_o2`).
//!
//! The C structs hold one floating-point type only, `double` or `float`
//! (the emitted header says so and `<name>.c` checks the workspace size at
//! compile time), so a workspace is `WORKSPACE_BYTES / size_of::<Real>()`
//! reals and a `<prefix>_params` is its fields' reals in declaration order:
//! `x0`, `w`, `target`, the run-time bounds,
//! then per polytope group its coefficients `[T][rows][states]` and offsets
//! `[T][rows]`. The bench checks the C against the generated Rust on the
//! bench instances before timing it (see `check_against_rust`), which would
//! catch a layout that differs.

use std::ffi::{c_int, c_uint, c_ulong};

use fastmpc_codegen::Problem;
use fastmpc_codegen::spec::problem::Factorization;

use super::{Real, StepSolver};
use crate::instances::Instance;
use crate::problems::ProblemId;

/// `<prefix>_status`, as the emitted header declares it (`R` is the
/// solver's `double` or `float`).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct Status<R> {
    pub iterations: c_uint,
    pub primal_residual: R,
    pub dual_residual: R,
    pub start_residual: R,
    pub line_search_capped: c_int,
    pub gap_bound: R,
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

/// The generated C at -O2 of the factorisation variant `f` of the shipped
/// `problem`.
pub fn factored(problem: ProblemId, f: Factorization) -> Result<Box<dyn StepSolver>, String> {
    use Factorization::{Riccati, Schur};
    Ok(match (problem, f) {
        (ProblemId::AxisT20, Schur) => Box::new(CBench::<axis_t20_schur_o2::Api>::default()),
        (ProblemId::AxisT20, Riccati) => Box::new(CBench::<axis_t20_riccati_o2::Api>::default()),
        (ProblemId::Planar, Schur) => Box::new(CBench::<planar_schur_o2::Api>::default()),
        (ProblemId::Planar, Riccati) => Box::new(CBench::<planar_riccati_o2::Api>::default()),
        (ProblemId::Masses, Schur) => Box::new(CBench::<masses_schur_o2::Api>::default()),
        (ProblemId::Masses, Riccati) => Box::new(CBench::<masses_riccati_o2::Api>::default()),
        (ProblemId::CrazyflieT10, Schur) => {
            Box::new(CBench::<crazyflie_t10_schur_o2::Api>::default())
        }
        (ProblemId::CrazyflieT10, Riccati) => {
            Box::new(CBench::<crazyflie_t10_riccati_o2::Api>::default())
        }
        (ProblemId::CrazyflieT20, Schur) => {
            Box::new(CBench::<crazyflie_t20_schur_o2::Api>::default())
        }
        (ProblemId::CrazyflieT20, Riccati) => {
            Box::new(CBench::<crazyflie_t20_riccati_o2::Api>::default())
        }
        _ => return Err(super::rust::no_variant(problem, f)),
    })
}

/// The single-precision C at -O2 of the shipped `problem`.
pub fn single(problem: ProblemId) -> Result<Box<dyn StepSolver>, String> {
    Ok(match problem {
        ProblemId::AxisT20 => Box::new(CBench::<axis_t20_f32_o2::Api>::default()),
        ProblemId::Planar => Box::new(CBench::<planar_f32_o2::Api>::default()),
        ProblemId::Masses => Box::new(CBench::<masses_f32_o2::Api>::default()),
        ProblemId::CrazyflieT10 => Box::new(CBench::<crazyflie_t10_f32_o2::Api>::default()),
        ProblemId::CrazyflieT20 => Box::new(CBench::<crazyflie_t20_f32_o2::Api>::default()),
        _ => return Err(super::rust::no_f32(problem)),
    })
}

/// One emitted C solver: its sizes and its functions.
pub trait CApi {
    /// The C solver's `double` (f64) or `float` (f32).
    type Real: Real;
    const HORIZON: usize;
    const NX: usize;
    const NU: usize;
    /// Reals in the workspace struct.
    const WORKSPACE_REALS: usize;
    /// Reals in the params struct.
    const PARAMS_REALS: usize;
    /// `<prefix>_init`.
    fn init(workspace: &mut [Self::Real]);
    /// `<prefix>_solve`.
    fn solve(workspace: &mut [Self::Real], params: &[Self::Real]) -> Status<Self::Real>;
    /// `<prefix>_inputs` and `<prefix>_states` into z order.
    fn z(workspace: &[Self::Real]) -> Vec<f64>;
    /// `sizeof` of the C status, params and workspace structs (from the
    /// layout file `runtime/bench/build.rs` compiles beside the solver).
    fn c_sizes() -> [usize; 3];

    /// Whether the mirrors here have the sizes of the C structs; checked
    /// before the first call, since a `Status` that drifted from the header
    /// would have the C write past it.
    fn check_layout() -> Result<(), String> {
        let real = size_of::<Self::Real>();
        let rust = [
            size_of::<Status<Self::Real>>(),
            Self::PARAMS_REALS * real,
            Self::WORKSPACE_REALS * real,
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
        c_api!($name, $prefix, $rust, f64);
    };
    ($name:ident, $prefix:literal, $rust:path, $real:ty) => {
        pub mod $name {
            use $rust as generated;

            use super::{CApi, Real, Status, c_ulong};

            type R = $real;

            unsafe extern "C" {
                #[link_name = concat!($prefix, "_init")]
                fn init(ws: *mut R);
                #[link_name = concat!($prefix, "_solve")]
                fn solve(ws: *mut R, params: *const R) -> Status<R>;
                #[link_name = concat!($prefix, "_inputs")]
                fn inputs(ws: *const R, du: *mut R);
                #[link_name = concat!($prefix, "_states")]
                fn states(ws: *const R, x: *mut R);
                #[link_name = concat!($prefix, "_status_bytes")]
                fn status_bytes() -> c_ulong;
                #[link_name = concat!($prefix, "_params_bytes")]
                fn params_bytes() -> c_ulong;
                #[link_name = concat!($prefix, "_workspace_bytes")]
                fn workspace_bytes() -> c_ulong;
            }

            pub struct Api;

            impl CApi for Api {
                type Real = R;
                const HORIZON: usize = generated::HORIZON;
                const NX: usize = generated::NX;
                const NU: usize = generated::NU;
                const WORKSPACE_REALS: usize = generated::WORKSPACE_BYTES / size_of::<R>();
                const PARAMS_REALS: usize = size_of::<generated::Params>() / size_of::<R>();

                fn init(workspace: &mut [R]) {
                    assert_eq!(workspace.len(), Self::WORKSPACE_REALS);
                    // SAFETY: the workspace has the size of the C struct
                    // (reals only, checked by the emitted C).
                    unsafe { init(workspace.as_mut_ptr()) }
                }

                fn solve(workspace: &mut [R], params: &[R]) -> Status<R> {
                    assert_eq!(workspace.len(), Self::WORKSPACE_REALS);
                    assert_eq!(params.len(), Self::PARAMS_REALS);
                    // SAFETY: both buffers have the sizes of their C structs.
                    unsafe { solve(workspace.as_mut_ptr(), params.as_ptr()) }
                }

                fn c_sizes() -> [usize; 3] {
                    // SAFETY: the layout functions take nothing and return sizeof.
                    let sizes = unsafe { [status_bytes(), params_bytes(), workspace_bytes()] };
                    sizes.map(|bytes| bytes as usize)
                }

                fn z(workspace: &[R]) -> Vec<f64> {
                    assert_eq!(workspace.len(), Self::WORKSPACE_REALS);
                    let (t, nx, nu) = (Self::HORIZON, Self::NX, Self::NU);
                    let mut du: Vec<R> = vec![Real::ZERO; t * nu];
                    let mut x: Vec<R> = vec![Real::ZERO; t * nx];
                    // SAFETY: du holds [T][NU] and x [T][NX] reals, as the
                    // accessors write.
                    unsafe {
                        inputs(workspace.as_ptr(), du.as_mut_ptr());
                        states(workspace.as_ptr(), x.as_mut_ptr());
                    }
                    let mut z = Vec::with_capacity(t * (nx + nu));
                    for k in 0..t {
                        let stage = du[k * nu..][..nu].iter().chain(&x[k * nx..][..nx]);
                        z.extend(stage.map(|v| Real::to_f64(*v)));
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

c_api!(
    axis_t20_schur_o2,
    "ardrone_axis_schur_o2",
    crate::generated::ardrone_axis_schur
);
c_api!(
    axis_t20_riccati_o2,
    "ardrone_axis_riccati_o2",
    crate::generated::ardrone_axis_riccati
);
c_api!(
    planar_schur_o2,
    "ardrone_planar_schur_o2",
    crate::generated::ardrone_planar_schur
);
c_api!(
    planar_riccati_o2,
    "ardrone_planar_riccati_o2",
    crate::generated::ardrone_planar_riccati
);
c_api!(
    masses_schur_o2,
    "masses_schur_o2",
    crate::generated::masses_schur
);
c_api!(
    masses_riccati_o2,
    "masses_riccati_o2",
    crate::generated::masses_riccati
);
c_api!(
    crazyflie_t10_schur_o2,
    "crazyflie_schur_o2",
    crate::generated::crazyflie_schur
);
c_api!(
    crazyflie_t10_riccati_o2,
    "crazyflie_riccati_o2",
    crate::generated::crazyflie_riccati
);
c_api!(
    crazyflie_t20_schur_o2,
    "crazyflie_t20_schur_o2",
    crate::generated::crazyflie_t20_schur
);
c_api!(
    crazyflie_t20_riccati_o2,
    "crazyflie_t20_riccati_o2",
    crate::generated::crazyflie_t20_riccati
);

c_api!(
    axis_t20_f32_o2,
    "ardrone_axis_f32_o2",
    fastmpc_generated::f32::ardrone_axis,
    f32
);
c_api!(
    planar_f32_o2,
    "ardrone_planar_f32_o2",
    fastmpc_generated::f32::ardrone_planar,
    f32
);
c_api!(
    masses_f32_o2,
    "masses_f32_o2",
    fastmpc_generated::f32::masses,
    f32
);
c_api!(
    crazyflie_t10_f32_o2,
    "crazyflie_f32_o2",
    fastmpc_generated::f32::crazyflie,
    f32
);
c_api!(
    crazyflie_t20_f32_o2,
    "crazyflie_t20_f32_o2",
    fastmpc_generated::f32::crazyflie_t20,
    f32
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
    workspace: Vec<A::Real>,
    params: Vec<Vec<A::Real>>,
    _api: std::marker::PhantomData<A>,
}

impl<A: CApi> Default for CBench<A> {
    fn default() -> Self {
        let mut workspace = vec![A::Real::ZERO; A::WORKSPACE_REALS];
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
        if params.len() != A::PARAMS_REALS {
            return Err(format!(
                "the C params of {} hold {} reals, the instance gives {}",
                problem.name,
                A::PARAMS_REALS,
                params.len()
            ));
        }
        self.params
            .push(params.into_iter().map(A::Real::from_f64).collect());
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
            check::<axis_t20_schur_o2::Api>(),
            check::<axis_t20_riccati_o2::Api>(),
            check::<planar_riccati_o2::Api>(),
            check::<masses_riccati_o2::Api>(),
            check::<crazyflie_t20_riccati_o2::Api>(),
            check::<axis_t20_f32_o2::Api>(),
            check::<planar_f32_o2::Api>(),
            check::<masses_f32_o2::Api>(),
            check::<crazyflie_t10_f32_o2::Api>(),
            check::<crazyflie_t20_f32_o2::Api>(),
        ];
        for check in checks {
            assert_eq!(check, Ok(()));
        }
        // The status holds unsigned iterations, four reals and four ints.
        assert_eq!(size_of::<Status<f64>>(), axis_t10_o2::Api::c_sizes()[0]);
        assert_eq!(size_of::<Status<f32>>(), masses_f32_o2::Api::c_sizes()[0]);
    }
}
