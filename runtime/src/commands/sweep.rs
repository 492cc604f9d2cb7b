//! `fastmpc sweep`: fly many seeded random fields, print the summary (or
//! JSON), and with `--out` write the JSON, a histogram of the time ratio
//! and the routes (and scenario files) of the worst flights.

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use fastmpc::flight::{self, Planner};
use fastmpc::sweep::{self, SweepFlight, SweepOptions, SweepResult};
use fastmpc::{fields, plots};
use indicatif::{ProgressBar, ProgressStyle};

use super::fly::Which;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Planners {
    Route,
    None,
    Both,
}

#[derive(Debug, Args)]
pub struct SweepArgs {
    /// How many random fields.
    #[arg(long, default_value_t = 100)]
    fields: usize,
    /// Seed of the field generator (field i is stream i of it).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Disturbed fields (wind, push, gain error) instead of calm ones.
    #[arg(long)]
    disturb: bool,
    /// Fly with the route planner, without it, or both.
    #[arg(long, value_enum, default_value = "both")]
    planner: Planners,
    /// Which convexifier(s) to fly.
    #[arg(long, value_enum, default_value = "both")]
    convexifier: Which,
    /// Print the result as JSON instead of the table.
    #[arg(long)]
    json: bool,
    /// Write sweep.json, the time-ratio histogram and the worst flights here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// How many of the worst flights to plot (with --out).
    #[arg(long, default_value_t = 4)]
    worst: usize,
}

pub fn run(args: &SweepArgs) -> Result<(), String> {
    if args.fields == 0 {
        return Err("--fields: expected at least 1 field".into());
    }
    let options = SweepOptions {
        fields: args.fields,
        seed: args.seed,
        disturbed: args.disturb,
        convexifiers: args.convexifier.convexifiers().to_vec(),
        planners: match args.planner {
            Planners::Route => vec![Planner::Route],
            Planners::None => vec![Planner::None],
            Planners::Both => vec![Planner::None, Planner::Route],
        },
    };
    let fields = sweep::make_fields(&options)?;
    let flights = fields.len() * options.convexifiers.len() * options.planners.len();
    let bar = ProgressBar::new(flights as u64).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} flights, {elapsed} ({eta} left)")
            .map_err(|e| e.to_string())?,
    );
    let result = sweep::run(&options, &fields, &|| bar.inc(1));
    bar.finish_and_clear();
    let json = serde_json::to_string_pretty(&result).map_err(|e| e.to_string())?;
    if args.json {
        println!("{json}");
    } else {
        print!("{}", sweep::table(&result));
    }
    if let Some(out) = &args.out {
        write_out(out, args.worst, &fields, &result, &json)?;
    }
    Ok(())
}

fn write_out(
    out: &Path,
    worst: usize,
    fields: &[fields::Field],
    result: &SweepResult,
    json: &str,
) -> Result<(), String> {
    std::fs::create_dir_all(out)
        .map_err(|e| format!("{}: cannot create the output directory: {e}", out.display()))?;
    let write = |name: &str, text: &str| {
        let path = out.join(name);
        std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))
    };
    write("sweep.json", json)?;
    let series: Vec<(String, Vec<f64>)> = result
        .rows
        .iter()
        .map(|r| {
            let ratios = result
                .flights
                .iter()
                .filter(|f| f.convexifier == r.convexifier && f.planner == r.planner)
                .filter_map(|f| f.time_ratio)
                .collect();
            (format!("{} / {}", r.convexifier, r.planner), ratios)
        })
        .collect();
    plots::ratio_histogram(out, "time_ratio", &series)?;
    let mut ranked: Vec<&SweepFlight> = result.flights.iter().collect();
    ranked.sort_by(|a, b| {
        let (ka, kb) = (a.badness(), b.badness());
        (kb.0, kb.1).cmp(&(ka.0, ka.1)).then(kb.2.total_cmp(&ka.2))
    });
    for (k, f) in ranked.iter().take(worst).enumerate() {
        let field = &fields[f.field];
        let stem = format!(
            "worst_{}_field_{}_{}_{}",
            k + 1,
            f.field,
            f.convexifier,
            f.planner
        );
        write(&format!("{stem}.toml"), &field.toml)?;
        let convexifier = result_convexifier(f)?;
        let planner = if f.planner == "route" {
            Planner::Route
        } else {
            Planner::None
        };
        // A flight that panicked has no log to plot; its scenario file is written.
        if let Ok(Ok(log)) = std::panic::catch_unwind(|| {
            flight::fly(
                &field.scenario,
                &sweep::flight_options(convexifier, planner),
            )
        }) {
            plots::route_named(out, &format!("{stem}_route"), &field.scenario, &[log], 2.0)?;
        }
    }
    Ok(())
}

fn result_convexifier(f: &SweepFlight) -> Result<flight::Convexifier, String> {
    match f.convexifier.as_str() {
        "orthogonal" => Ok(flight::Convexifier::Orthogonal),
        "polygon" => Ok(flight::Convexifier::Polygon),
        other => Err(format!("unknown convexifier {other}")),
    }
}
