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
    /// Print what is available so far.
    Status,
    /// Backward reachable tube of the paper's model (HJ reachability), its volume and z-slice.
    Reach(Box<policy::reach::cli::ReachArgs>),
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return cli_error(e),
    };
    match cli.command {
        Command::Status => {
            println!("policy: subcommands land with their issues (train, eval, random-walk, reach, pareto, bench, report)");
            ExitCode::SUCCESS
        }
        Command::Reach(args) => match policy::reach::cli::run(&args) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("policy reach: {}", e.message);
                ExitCode::from(e.code)
            }
        },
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
