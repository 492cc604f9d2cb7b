//! `fastmpc fly`: fly a scenario with one or both convexifiers, report, plot.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use fastmpc::flight::{self, Convexifier, FlightLog, FlightOptions, Planner};
use fastmpc::scenario::Scenario;
use fastmpc::solvers::{SolverKind, reference};
use fastmpc::{plots, report};
use fastmpc_control::Formulation;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Which {
    Orthogonal,
    Polygon,
    Both,
}

impl Which {
    pub fn convexifiers(self) -> &'static [Convexifier] {
        match self {
            Which::Orthogonal => &[Convexifier::Orthogonal],
            Which::Polygon => &[Convexifier::Polygon],
            Which::Both => &[Convexifier::Orthogonal, Convexifier::Polygon],
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SolverChoice {
    Generated,
    Reference,
}

impl SolverChoice {
    fn kind(self) -> SolverKind {
        match self {
            SolverChoice::Generated => SolverKind::Generated,
            SolverChoice::Reference => SolverKind::Reference,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PlannerChoice {
    Route,
    None,
}

impl PlannerChoice {
    pub fn planner(self) -> Planner {
        match self {
            PlannerChoice::Route => Planner::Route,
            PlannerChoice::None => Planner::None,
        }
    }
}

#[derive(Debug, Args)]
pub struct FlyArgs {
    /// Scenario file (TOML); the shipped default when absent.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Which convexifier(s) to fly.
    #[arg(long, value_enum, default_value = "both")]
    convexifier: Which,
    /// The route planner above the convexifier (`none`: the paper's behaviour).
    #[arg(long, value_enum, default_value = "route")]
    planner: PlannerChoice,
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

/// The scenario's velocity limit must be the solvers' compiled |v| bound.
pub fn check_velocity_limit(scenario: &Scenario, file: &str) -> Result<(), String> {
    let solver_limit = reference::velocity_limit(&reference::axis_problem());
    match solver_limit {
        Some(limit) if (limit - scenario.velocity_limit_mps).abs() > 1e-12 => Err(format!(
            "{file}: field `velocity_limit_mps`: expected {limit} (the solvers' compiled |v| bound in {}), found {}",
            reference::AXIS_SPEC_NAME,
            scenario.velocity_limit_mps
        )),
        _ => Ok(()),
    }
}

pub fn run(args: &FlyArgs) -> Result<(), String> {
    let scenario = match &args.scenario {
        Some(path) => Scenario::load(path).map_err(|e| e.to_string())?,
        None => Scenario::default_scenario(),
    };
    let file = args
        .scenario
        .as_ref()
        .map_or(fastmpc::scenario::DEFAULT_SCENARIO_NAME.to_string(), |p| {
            p.display().to_string()
        });
    check_velocity_limit(&scenario, &file)?;
    let flights = args
        .convexifier
        .convexifiers()
        .iter()
        .map(|&k| flight::fly(&scenario, &options(args, k)))
        .collect::<Result<Vec<FlightLog>, String>>()?;
    let summaries: Vec<_> = flights.iter().map(|f| f.summary.clone()).collect();
    if args.json {
        println!("{}", report::json(&summaries));
    } else {
        println!(
            "scenario {:?}, solvers: {}, planner: {}",
            scenario.name,
            args.solver.kind().describe(),
            args.planner.planner().name()
        );
        print!("{}", report::table(&summaries));
    }
    if !args.no_plots {
        write_plots(args, &scenario, &flights)?;
    }
    Ok(())
}

fn options(args: &FlyArgs, convexifier: Convexifier) -> FlightOptions {
    FlightOptions {
        solver: args.solver.kind(),
        planner: args.planner.planner(),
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
    let tracking = match flights
        .iter()
        .find(|f| f.convexifier == Convexifier::Orthogonal)
    {
        Some(f) => f.clone(),
        None => flight::fly(scenario, &options(args, Convexifier::Orthogonal))?,
    };
    let mut regulation_options = options(args, Convexifier::Orthogonal);
    regulation_options.controller.formulation = Formulation::Regulation;
    let regulation = flight::fly(scenario, &regulation_options)?;
    plots::prediction_error(out, &tracking, &regulation)?;

    // Fig. 7: Newton iterations 4..=20.
    let mut times = Vec::new();
    let mut profiles = Vec::new();
    for n in 4..=20 {
        let log = flight::fly(
            scenario,
            &FlightOptions {
                iterations: Some(n),
                ..options(args, Convexifier::Orthogonal)
            },
        )?;
        times.push((n, log.summary.solve_us_mean));
        if [4, 10, 20].contains(&n) {
            profiles.push((n, log));
        }
    }
    plots::newton_time(out, &times, &format!("{} solver", args.solver.kind().key()))?;
    plots::newton_velocity(out, &profiles, scenario.velocity_limit_mps)?;
    if !args.json {
        println!(
            "plots written to {}/ (route, velocity, prediction_error, newton_time, newton_velocity; .svg and .png)",
            out.display()
        );
    }
    Ok(())
}
