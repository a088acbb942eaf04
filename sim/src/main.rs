//! The `sim` process: the CF2X world behind a MAVLink HIL link (`sim --wind 0.075,xyz`), and
//! `sim bench` for the physics throughput.

use clap::{Parser, Subcommand};
use sim::{Params, WindSpec};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "sim",
    version,
    about = "CF2X physics process for the marq SIL (MAVLink HIL over UDP)"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Constant wind MAG,AXES in newtons, e.g. 0.075,xyz (0.075 N along x, y and z).
    #[arg(long, value_name = "MAG,AXES", allow_hyphen_values = true)]
    wind: Option<WindSpec>,
    /// UDP address the HIL server binds.
    #[arg(long, default_value = "127.0.0.1:4560")]
    listen: String,
    /// Pace the simulation to the wall clock instead of lockstep.
    #[arg(long)]
    realtime: bool,
    /// Start position X,Y,Z in metres (paper frame, z up).
    #[arg(long, default_value = "0,0,0", allow_hyphen_values = true)]
    start: String,
    /// Seed for random wind schedules.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Measure physics steps per second on one core.
    Bench {
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
        /// Physics steps to time.
        #[arg(long, default_value_t = 20_000_000)]
        steps: u64,
    },
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return cli_error(e),
    };
    match cli.command {
        Some(Command::Bench { json, steps }) => {
            let rate = sim::bench::physics_steps_per_second(steps);
            if json {
                println!(
                    "{}",
                    serde_json::json!({
                        "physics_steps_per_s": rate.round(),
                        "steps": steps,
                        "threads": 1,
                        "drag": true,
                        "ground_effect": true,
                        "physics_hz": Params::cf2x().physics_hz,
                    })
                );
            } else {
                println!("physics: {:.0} steps/s on one thread ({steps} steps)", rate);
            }
            ExitCode::SUCCESS
        }
        None => {
            if let Some(w) = cli.wind {
                if let Some(warning) = w.beyond_spare_thrust(&Params::cf2x()) {
                    eprintln!("{warning}");
                }
            }
            eprintln!(
                "sim: the MAVLink HIL server is not available yet (SIL issue); `sim bench` measures the physics"
            );
            ExitCode::from(1)
        }
    }
}

/// clap's own errors are several lines; users get one that says what is wrong and where to look.
fn cli_error(e: clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
        print!("{e}");
        return ExitCode::SUCCESS;
    }
    let rendered = e.to_string();
    let first = rendered.lines().next().unwrap_or("error: bad arguments");
    eprintln!("{first} (see `sim --help`)");
    ExitCode::from(2)
}
