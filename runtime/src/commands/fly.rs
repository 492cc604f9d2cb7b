//! `fastmpc fly`: fly a scenario with one or both convexifiers, report, plot.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use fastmpc::flight::{self, Convexifier, FlightLog, FlightOptions};
use fastmpc::scenario::Scenario;
use fastmpc::solvers::SolverKind;
use fastmpc::{plots, reference_adapter, report, solvers};
use fastmpc_control::Formulation;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Which {
    Orthogonal,
    Polygon,
    Both,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SolverChoice {
    Generated,
    Reference,
}

#[derive(Debug, Args)]
pub struct FlyArgs {
    /// Scenario file (TOML); the shipped default when absent.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Which convexifier(s) to fly.
    #[arg(long, value_enum, default_value = "both")]
    convexifier: Which,
    /// Where the plots go.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Print `{"flights": [...]}` instead of the table.
    #[arg(long)]
    json: bool,
    /// Solver implementation: the generated modules, or the reference solver for a cross-check.
    #[arg(long, value_enum, default_value = "generated")]
    solver: SolverChoice,
    /// Skip the plots (and the extra flights for Fig. 6 and 7).
    #[arg(long)]
    no_plots: bool,
}

pub fn run(args: &FlyArgs) -> Result<(), String> {
    let scenario = match &args.scenario {
        Some(path) => Scenario::load(path).map_err(|e| e.to_string())?,
        None => Scenario::default_scenario(),
    };
    let solver_limit = reference_adapter::velocity_limit(&reference_adapter::axis_problem());
    if let Some(limit) = solver_limit
        && (limit - scenario.velocity_limit_mps).abs() > 1e-12
    {
        return Err(format!(
            "{}: field `velocity_limit_mps`: expected {limit} (the solvers' compiled |v| bound in {}), found {}",
            args.scenario
                .as_ref()
                .map_or(fastmpc::scenario::DEFAULT_SCENARIO_NAME.to_string(), |p| p
                    .display()
                    .to_string()),
            reference_adapter::AXIS_SPEC_NAME,
            scenario.velocity_limit_mps
        ));
    }
    let kinds: &[Convexifier] = match args.convexifier {
        Which::Orthogonal => &[Convexifier::Orthogonal],
        Which::Polygon => &[Convexifier::Polygon],
        Which::Both => &[Convexifier::Orthogonal, Convexifier::Polygon],
    };
    let flights: Vec<FlightLog> = kinds
        .iter()
        .map(|&k| flight::fly(&scenario, &options(args, k)))
        .collect();
    let summaries: Vec<_> = flights.iter().map(|f| f.summary.clone()).collect();
    if args.json {
        println!("{}", report::json(&summaries));
    } else {
        println!(
            "scenario {:?}, solvers: {}",
            scenario.name,
            solver_kind(args).name()
        );
        print!("{}", report::table(&summaries));
    }
    if !args.no_plots {
        write_plots(args, &scenario, &flights)?;
    }
    Ok(())
}

fn solver_kind(args: &FlyArgs) -> SolverKind {
    match args.solver {
        SolverChoice::Generated => SolverKind::Generated,
        SolverChoice::Reference => SolverKind::Reference,
    }
}

fn options(args: &FlyArgs, convexifier: Convexifier) -> FlightOptions {
    FlightOptions {
        solver: solver_kind(args),
        ..FlightOptions::new(convexifier)
    }
}

fn write_plots(args: &FlyArgs, scenario: &Scenario, flights: &[FlightLog]) -> Result<(), String> {
    let out = &args.out;
    std::fs::create_dir_all(out)
        .map_err(|e| format!("{}: cannot create the plot directory: {e}", out.display()))?;
    plots::route(out, scenario, flights, 2.0)?;
    plots::velocity(out, flights, scenario.velocity_limit_mps)?;

    // Fig. 6: the orthogonal flight, tracking against regulation.
    let tracking = flights
        .iter()
        .find(|f| f.convexifier == Convexifier::Orthogonal)
        .cloned()
        .unwrap_or_else(|| flight::fly(scenario, &options(args, Convexifier::Orthogonal)));
    let mut regulation_options = options(args, Convexifier::Orthogonal);
    regulation_options.controller.formulation = Formulation::Regulation;
    let regulation = flight::fly(scenario, &regulation_options);
    plots::prediction_error(out, &tracking, &regulation)?;

    // Fig. 7: Newton iterations 4..=20.
    let mut times = Vec::new();
    let mut profiles = Vec::new();
    for n in 4..=20 {
        let log = flight::fly_orthogonal(
            scenario,
            [
                solvers::axis_solver_with_iterations(n),
                solvers::axis_solver_with_iterations(n),
            ],
            &FlightOptions::new(Convexifier::Orthogonal),
        );
        times.push((n, log.summary.solve_us_mean));
        if [4, 10, 20].contains(&n) {
            profiles.push((n, log));
        }
    }
    plots::newton_time(out, &times, "generated solver")?;
    plots::newton_velocity(out, &profiles, scenario.velocity_limit_mps)?;
    if !args.json {
        println!(
            "plots written to {}/ (route, velocity, prediction_error, newton_time, newton_velocity; .svg and .png)",
            out.display()
        );
    }
    Ok(())
}
