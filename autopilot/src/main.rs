//! The `autopilot` process: the marq flight stack flying the `sim` process over the MAVLink HIL
//! link and answering ground control over UDP (`autopilot --sim 127.0.0.1:4560 --gcs
//! udpout:127.0.0.1:14550`).

use autopilot::gcs::Endpoint;
use autopilot::param_file::ParamFile;
use autopilot::runner::{Autopilot, Options};
use clap::Parser;
use flight::{Config, Profile};
use sha2::{Digest, Sha256};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

#[derive(Parser, Debug)]
#[command(
    name = "autopilot",
    version,
    about = "marq flight stack: flies the sim over MAVLink HIL, speaks MAVLink to ground control"
)]
struct Cli {
    /// The sim's HIL server.
    #[arg(long, default_value = "127.0.0.1:4560")]
    sim: SocketAddr,
    /// A ground station link (repeatable): udpout:IP:PORT (or IP:PORT) sends telemetry there, as
    /// to a QGroundControl listening on 14550; udpin:IP:PORT listens there instead (the same as
    /// --gcs-listen) and answers whoever sends.
    #[arg(long, value_name = "udpout:IP:PORT|udpin:IP:PORT")]
    gcs: Vec<Endpoint>,
    /// Local address of the GCS socket; whoever sends here gets answers [default: 127.0.0.1:14580].
    #[arg(long, value_name = "IP:PORT")]
    gcs_listen: Option<SocketAddr>,
    /// Parameter file (MAVProxy .parm: NAME VALUE a line): loaded at start, rewritten whenever a
    /// ground station sets a parameter. A file that does not exist yet is created on the first set.
    #[arg(long, value_name = "FILE")]
    params: Option<PathBuf>,
    /// Planner: a model directory (models/NAME), p-controller, or auto = the shipped default
    /// (models/default; the p-controller if it is missing).
    #[arg(long, default_value = "auto")]
    policy: String,
    /// The profile to fly (physical, flight): picks the p-controller's autopilot, and a model of
    /// another profile is refused. A model flies with the autopilot its card records.
    #[arg(long, value_name = "NAME")]
    profile: Option<Profile>,
    /// Write a .tlog of the GCS link (both directions) into this directory.
    #[arg(long, value_name = "DIR")]
    tlog: Option<PathBuf>,
    /// Write trajectory.csv (control rate, while armed) and actions.csv (every RL step) here.
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
    /// Autopilot configuration (JSON: vehicle, PID gains, executor) instead of the one the
    /// model's card records (or the profile's, for the p-controller).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// MAVLink 2 signing key on the GCS link, 64 hex digits; unsigned frames are then refused.
    #[arg(long, value_name = "HEX", conflicts_with = "signing_passphrase")]
    signing_key: Option<String>,
    /// Signing key from a passphrase, SHA-256 hashed as MAVProxy's `signing setup` does.
    #[arg(long, value_name = "P")]
    signing_passphrase: Option<String>,
    /// Lockstep: fly at most this many times real time (default: as fast as the pair goes).
    #[arg(long, value_name = "X", value_parser = parse_speed)]
    speed: Option<f64>,
    /// Exit when standard input closes (set by `sil` and the tests).
    #[arg(long, hide = true)]
    die_with_parent: bool,
}

fn parse_speed(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!("`{s}` is not a positive speed factor")),
    }
}

fn main() -> ExitCode {
    marq_cli::quiet_on_closed_pipe();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => return marq_cli::exit(e, "autopilot"),
    };
    let config = match &cli.config {
        None => None,
        Some(p) => match std::fs::read_to_string(p)
            .map_err(|e| format!("cannot read {}: {e}", p.display()))
            .and_then(|t| Config::from_json(&t))
        {
            Ok(c) => Some(c),
            Err(e) => return usage(&e),
        },
    };
    let signing_key = match (&cli.signing_key, &cli.signing_passphrase) {
        (Some(hex), _) => match autopilot::link::key_from_hex(hex) {
            Ok(k) => Some(k),
            Err(e) => return usage(&e),
        },
        (None, Some(p)) => Some(Sha256::digest(p.as_bytes()).into()),
        (None, None) => None,
    };
    let hz = match flight::planner::choose(&cli.policy, cli.profile, config.clone()) {
        Ok(c) => c.config.executor.control_hz,
        Err(e) => return usage(&e),
    };
    let (listen, gcs) = match autopilot::gcs::resolve_endpoints(&cli.gcs, cli.gcs_listen) {
        Ok(x) => x,
        Err(e) => return usage(&e),
    };
    let (params, param_file) = match &cli.params {
        None => (flight::params::Params::default(), None),
        Some(path) => match ParamFile::open(path) {
            Ok((file, params, loaded)) => {
                match loaded {
                    Some(n) => eprintln!("autopilot: {n} parameters from {}", path.display()),
                    None => eprintln!(
                        "autopilot: {} does not exist yet: defaults, saved there on the first set",
                        path.display()
                    ),
                }
                (params, Some(file))
            }
            Err(e) => return usage(&e),
        },
    };
    let opts = Options {
        sim: cli.sim,
        gcs_listen: listen,
        gcs,
        policy: cli.policy,
        tlog_dir: cli.tlog,
        record_dir: cli.record,
        config,
        profile: cli.profile,
        signing_key,
        speed: cli.speed,
        params,
        param_file,
    };
    if !(hz.is_finite() && hz > 0.0 && hz <= 1000.0) {
        return usage(&format!(
            "control_hz {hz} in the config is not a control rate"
        ));
    }
    let mut ap = match Autopilot::new(opts) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    // SIGTERM and SIGINT end the flight loop after the current control period, which flushes the
    // tlog and the CSV records: a stopped autopilot keeps every frame it sent or received.
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        // A second signal while stopping exits at once (the usual double Ctrl-C).
        let registered =
            signal_hook::flag::register_conditional_shutdown(sig, 1, Arc::clone(&stop))
                .and_then(|_| signal_hook::flag::register(sig, Arc::clone(&stop)));
        if let Err(e) = registered {
            eprintln!("error: cannot handle signal {sig}: {e}");
            return ExitCode::from(1);
        }
    }
    if cli.die_with_parent {
        let stop = Arc::clone(&stop);
        // Stdin closing is the parent's "stop": finish the control period, flush the logs, exit.
        std::thread::spawn(move || {
            use std::io::Read;
            let mut sink = [0u8; 64];
            let mut stdin = std::io::stdin();
            while matches!(stdin.read(&mut sink), Ok(n) if n > 0) {}
            stop.store(true, Ordering::Relaxed);
            std::thread::sleep(std::time::Duration::from_secs(3));
            std::process::exit(0);
        });
    }
    match ap.run(&stop) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}

fn usage(msg: &str) -> ExitCode {
    eprintln!("error: {msg} (see `autopilot --help`)");
    ExitCode::from(2)
}
