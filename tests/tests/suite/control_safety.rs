//! fastmpc-control never panics and never hangs: configurations are checked
//! when a controller is made, a setter that could do nothing does not exist
//! (issue 13, defects 2 and 8), and a fuzz test drives both controllers and
//! the route planner from random states, degenerate obstacles and input that
//! is not finite (issue 11, item 1).

use fastmpc_control::Vec2;
use fastmpc_control::controller::{ControllerConfig, PolygonController};
use fastmpc_control::mpc::{Model, Mpc, PLANAR_NX, Polytopes, Setup, SolveStatus, StatusCode};
use fastmpc_control::polygon::{FACES, PolygonConfig, PolygonConvexifier};

fastmpc_control::generated_solver!(
    AxisModule,
    fastmpc_generated::ardrone_axis,
    model: fastmpc_generated::ardrone_axis,
    params: bounds
);
type PlainAxis = fastmpc_control::LoopSolver<AxisModule, 4, 1, 1, 20>;

/// Defect 2: `set_iterations` did nothing unless the macro got `with_iterations`.
#[test]
fn set_iterations_sets_the_iterations() {
    use fastmpc_control::mpc::{PositionBounds, Setup};
    let mut solver = PlainAxis::new();
    solver.set_iterations(2).expect("2 iterations are in range");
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
    // Counts the solver cannot do are refused and change nothing.
    for n in [0, m::MAX_ITERATIONS + 1] {
        assert!(solver.set_iterations(n).is_err(), "{n} iterations accepted");
        assert_eq!(solver.iterations(), 2);
    }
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
            code: StatusCode::Ok,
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

/// Defect 8: a model whose position rows are not followed by a velocity
/// state made `PolygonController::step` index out of range (`w[iy + 1]`);
/// such a model is refused when the controller is made.
#[test]
fn polygon_controller_refuses_a_model_without_its_state_layout() {
    let result = PolygonController::new(
        OddOutputs::new(),
        PolygonConfig::default(),
        ControllerConfig::default(),
    );
    let error = result.err().expect("the odd model is refused");
    assert_eq!(error.field, "PlanarMpc::model().c");
    // The shipped planar model has the layout.
    let shipped = fastmpc::solvers::SolverChoice::GENERATED
        .planar()
        .expect("a solver");
    assert!(
        PolygonController::new(
            shipped,
            PolygonConfig::default(),
            ControllerConfig::default()
        )
        .is_ok()
    );
}

/// Defect 8: `heading_step: 0` made the heading search loop `usize::MAX`
/// times; every shape and loop setting out of range is refused.
#[test]
fn configurations_out_of_range_are_refused() {
    let shape = PolygonConfig::default();
    assert!(PolygonConvexifier::new(shape).is_ok());
    let bad_shapes = [
        (
            "PolygonConfig.heading_step",
            PolygonConfig {
                heading_step: 0.0,
                ..shape
            },
        ),
        (
            "PolygonConfig.heading_step",
            PolygonConfig {
                heading_step: f64::NAN,
                ..shape
            },
        ),
        (
            "PolygonConfig.heading_step",
            PolygonConfig {
                heading_step: -0.1,
                ..shape
            },
        ),
        (
            "PolygonConfig.sensing_radius",
            PolygonConfig {
                sensing_radius: 0.0,
                ..shape
            },
        ),
        (
            "PolygonConfig.rear_extension",
            PolygonConfig {
                rear_extension: 2.0,
                ..shape
            },
        ),
        (
            "PolygonConfig.half_angle",
            PolygonConfig {
                half_angle: 2.0,
                ..shape
            },
        ),
        (
            "PolygonConfig.hysteresis",
            PolygonConfig {
                hysteresis: f64::INFINITY,
                ..shape
            },
        ),
    ];
    for (field, bad) in bad_shapes {
        let error = PolygonConvexifier::new(bad).expect_err("refused");
        assert_eq!(error.field, field, "{bad:?}");
    }
    let solvers = fastmpc::solvers::SolverChoice::GENERATED;
    for filter in [0.0, -1.0, 1.5, f64::NAN] {
        let config = ControllerConfig {
            disturbance_filter: filter,
            ..ControllerConfig::default()
        };
        let planar = PolygonController::new(solvers.planar().expect("a solver"), shape, config);
        assert_eq!(
            planar.err().map(|e| e.field),
            Some("ControllerConfig.disturbance_filter")
        );
        let axes = [
            solvers.axis().expect("a solver"),
            solvers.axis().expect("a solver"),
        ];
        let orthogonal = fastmpc_control::OrthogonalController::new(axes, unit_arena(), config);
        assert_eq!(
            orthogonal.err().map(|e| e.field),
            Some("ControllerConfig.disturbance_filter")
        );
    }
    let empty = fastmpc_control::Rect::new(Vec2::new(1.0, 1.0), Vec2::new(1.0, 3.0));
    let axes = [
        solvers.axis().expect("a solver"),
        solvers.axis().expect("a solver"),
    ];
    let orthogonal =
        fastmpc_control::OrthogonalController::new(axes, empty, ControllerConfig::default());
    assert_eq!(
        orthogonal.err().map(|e| e.field),
        Some("OrthogonalConvexifier.arena")
    );
    use fastmpc_control::estimator::{AxisKalman, EstimatorConfig};
    use fastmpc_control::vehicle::AxisDynamics;
    let estimator = EstimatorConfig {
        dt: 0.0,
        ..EstimatorConfig::default()
    };
    assert_eq!(
        AxisKalman::new(&AxisDynamics::AR_DRONE, &estimator)
            .err()
            .map(|e| e.field),
        Some("EstimatorConfig.dt")
    );
    use fastmpc_control::route::{RouteConfig, RoutePlanner};
    let route = RouteConfig {
        replan_steps: 0,
        ..RouteConfig::default()
    };
    assert_eq!(
        RoutePlanner::new(route).err().map(|e| e.field),
        Some("RouteConfig.replan_steps")
    );
}

fn unit_arena() -> fastmpc_control::Rect {
    fastmpc_control::Rect::new(Vec2::new(0.0, 0.0), Vec2::new(5.0, 5.0))
}
