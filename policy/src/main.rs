//! The `policy` command: training, the paper's experiments, reachability and the report.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "policy",
    version,
    about = "Train and evaluate marq's RL planners; reproduce the paper"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Measure throughput: physics steps/s, closed-loop actions/s, env steps/s (one thread each).
    Bench {
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// RL actions per measurement.
        #[arg(long, default_value_t = 20_000)]
        actions: u64,
    },
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return cli_error(e),
    };
    match cli.command {
        Command::Bench { json, actions } => {
            let t = policy::throughput::measure(actions);
            if json {
                println!(
                    "{}",
                    serde_json::to_string(&t).expect("plain numbers serialise")
                );
            } else {
                println!("physics            {:>12.0} steps/s", t.physics_steps_per_s);
                println!("actions (2 s)      {:>12.0} /s", t.actions_per_s_full);
                println!(
                    "actions (1 cm exit){:>12.0} /s ({:.1} control steps each)",
                    t.actions_per_s_early_exit, t.early_exit_mean_control_steps
                );
                println!("env steps          {:>12.0} /s", t.env_steps_per_s);
            }
            ExitCode::SUCCESS
        }
    }
}

/// clap's own errors are several lines; users get one that says what is wrong and where to look.
fn cli_error(e: clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        print!("{e}");
        return ExitCode::from(
            if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                2
            } else {
                0
            },
        );
    }
    let rendered = e.to_string();
    let first = rendered.lines().next().unwrap_or("error: bad arguments");
    eprintln!("{first} (see `policy --help`)");
    ExitCode::from(2)
}
