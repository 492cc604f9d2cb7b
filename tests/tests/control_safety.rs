//! fastmpc-control never panics and never hangs: configurations are checked
//! when a controller is made, and a setter that could do nothing does not
//! exist (issue 13, defects 2 and 8).

use fastmpc_control::controller::{ControllerConfig, PolygonController};
use fastmpc_control::estimator::AxisEstimate;
use fastmpc_control::mpc::{Model, Mpc, PLANAR_NX, Polytopes, Setup, SolveStatus};
use fastmpc_control::polygon::{FACES, PolygonConfig, PolygonConvexifier};
use fastmpc_control::{Segment, Vec2};

fastmpc_control::generated_axis_mpc!(PlainAxis, fastmpc_generated::ardrone_axis);

/// Defect 2: `set_iterations` did nothing unless the macro got `with_iterations`.
#[test]
fn set_iterations_sets_the_iterations() {
    use fastmpc_control::mpc::{PositionBounds, Setup};
    let mut solver = PlainAxis::new();
    solver.set_iterations(2);
    let setup = Setup {
        x0: [0.0; 4],
        w: [0.0; 4],
        target: [1.0, 0.0, 0.0, 0.0],
    };
    let bounds = PositionBounds {
        lower: -2.0,
        upper: 2.0,
    };
    let status = solver.solve(&setup, &bounds);
    assert_eq!(status.iterations, 2);
    // The same as the module's own call with that many iterations.
    use fastmpc_generated::ardrone_axis as m;
    let mut direct = m::Solver::new();
    let mut p = m::Params::zeroed();
    p.target = setup.target;
    p.lower_p = -2.0;
    p.upper_p = 2.0;
    let s = direct.solve_with_iterations(&p, 2);
    assert_eq!(s.iterations, 2);
    assert_eq!(solver.inputs()[0][0], direct.inputs()[0][0]);
}

/// A planar solver whose outputs are the last two states: the controller
/// read the velocity beside each position at `w[ix + 1]`, out of range.
struct OddOutputs {
    model: Model<PLANAR_NX, 2, 2>,
    inputs: [[f64; 2]; 20],
    states: [[f64; PLANAR_NX]; 20],
}

impl OddOutputs {
    fn new() -> Self {
        let mut c = [[0.0; PLANAR_NX]; 2];
        c[0][6] = 1.0;
        c[1][7] = 1.0;
        OddOutputs {
            model: Model {
                a: std::array::from_fn(|i| std::array::from_fn(|j| f64::from(u8::from(i == j)))),
                b: [[0.0; 2]; PLANAR_NX],
                c,
            },
            inputs: [[0.0; 2]; 20],
            states: [[0.0; PLANAR_NX]; 20],
        }
    }
}

impl Mpc<PLANAR_NX, 2, 2, 20> for OddOutputs {
    type Constraints = Polytopes<FACES, 20>;
    fn model(&self) -> &Model<PLANAR_NX, 2, 2> {
        &self.model
    }
    fn target_state(&self, _: &[f64; 2], _: &[f64; PLANAR_NX]) -> [f64; PLANAR_NX] {
        [0.0; PLANAR_NX]
    }
    fn solve(&mut self, _: &Setup<PLANAR_NX>, _: &Self::Constraints) -> SolveStatus {
        SolveStatus {
            good: true,
            finite: true,
            iterations: 1,
            primal_residual: 0.0,
            dual_residual: 0.0,
            start_residual: 0.0,
        }
    }
    fn inputs(&self) -> &[[f64; 2]; 20] {
        &self.inputs
    }
    fn states(&self) -> &[[f64; PLANAR_NX]; 20] {
        &self.states
    }
    fn reset(&mut self) {}
}

fn at_rest(p: f64) -> AxisEstimate {
    AxisEstimate { p, v: 0.0, a: 0.0 }
}

/// Defect 8: a model whose position rows are not followed by a velocity
/// state made `PolygonController::step` index out of range.
#[test]
fn polygon_controller_with_odd_outputs_does_not_panic() {
    let result = std::panic::catch_unwind(|| {
        let mut c = PolygonController::new(
            OddOutputs::new(),
            PolygonConfig::default(),
            ControllerConfig::default(),
        );
        let faces: [Segment; 0] = [];
        c.step([at_rest(1.0), at_rest(1.0)], Vec2::new(2.0, 2.0), &faces)
            .0
            .u
    });
    assert!(result.is_ok(), "the controller panicked");
}

/// Defect 8: `heading_step: 0` made the heading search loop `usize::MAX` times.
#[test]
fn zero_heading_step_does_not_hang() {
    let (done, finished) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut c = PolygonConvexifier::new(PolygonConfig {
            heading_step: 0.0,
            ..PolygonConfig::default()
        });
        let faces: [Segment; 0] = [];
        let r = c.regions::<20>(Vec2::new(1.0, 1.0), Vec2::new(2.0, 2.0), None, &faces);
        let _ = done.send(r.setpoint);
    });
    assert!(
        finished
            .recv_timeout(std::time::Duration::from_secs(60))
            .is_ok(),
        "the heading search did not finish in a minute"
    );
}
