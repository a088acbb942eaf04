//! `sil`: the SIL in one command. Starts `sim` and `autopilot` (found next to this executable) as
//! two processes wired over loopback UDP. Without `--demo` it brings them up and says where a
//! ground station connects; with `--demo` it flies the paper's evaluation itself as a ground
//! station (arm, GUIDED, (2,0,0) → (0,0,1) under the wind, SER_W changed mid-flight, land) and
//! writes the tlog, the trajectory CSVs and a summary under `runs/demo-<UTC time>/`.
//! `sil bench` measures the lockstep real-time factor of the pair.
//!
//! Children get a piped stdin and `--die-with-parent`, so whatever ends `sil` (Ctrl-C reaches the
//! whole process group anyway, SIGTERM or SIGKILL does not) ends them too.

mod bench;
mod children;
mod demo;

use children::{any_exited, spawn};
use clap::{Parser, Subcommand};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Parser, Debug)]
#[command(
    name = "sil",
    version,
    about = "Start sim + autopilot as two processes wired over UDP (--demo flies the paper's evaluation)"
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
    /// Constant wind MAG,AXES in newtons, e.g. 0.075,xyz.
    #[arg(long, value_name = "MAG,AXES", allow_hyphen_values = true)]
    wind: Option<String>,
    /// Fly the demo and exit.
    #[arg(long)]
    demo: bool,
    /// Planner: a model directory (models/NAME), p-controller, or auto = the shipped default
    /// (models/default; the p-controller if it is missing).
    #[arg(long, default_value = "auto")]
    policy: String,
    /// The profile to fly (physical, paper-code, flight): the p-controller's autopilot; a model
    /// flies the profile its card records. The sim runs at the chosen autopilot's control rate,
    /// with the profile's vehicle (`sim --physics`).
    #[arg(long, value_name = "NAME")]
    profile: Option<flight::Profile>,
    /// Where run directories go.
    #[arg(long, default_value = "runs")]
    runs: PathBuf,
    /// Without --demo: run the pair in lockstep (as fast as it goes) instead of real time.
    #[arg(long)]
    lockstep: bool,
    /// Without --demo: fly at most this many times real time, in lockstep (e.g. 10).
    #[arg(long, value_name = "X", value_parser = parse_speed, conflicts_with = "lockstep")]
    speed: Option<f64>,
    /// Without --demo: a ground-station link, passed to the autopilot (repeatable):
    /// udpout:IP:PORT sends telemetry there (default udpout:127.0.0.1:14550, where
    /// QGroundControl listens); udpin:IP:PORT listens there instead.
    #[arg(long, value_name = "udpout:IP:PORT|udpin:IP:PORT")]
    gcs: Vec<autopilot::gcs::Endpoint>,
    /// Without --demo: the autopilot's GCS socket [default: 127.0.0.1:14580]; 0.0.0.0:14580 lets a
    /// ground station on another machine connect.
    #[arg(long, value_name = "IP:PORT")]
    gcs_listen: Option<SocketAddr>,
    /// Without --demo: the autopilot's parameter file (MAVProxy .parm), loaded and saved on set.
    #[arg(long, value_name = "FILE")]
    params: Option<PathBuf>,
    /// Without --demo: the sim's HIL address, which the autopilot flies.
    #[arg(long, value_name = "IP:PORT", default_value = "127.0.0.1:4560")]
    sim: SocketAddr,
    /// Without --demo: the sim's own MAVLink endpoint for the wind parameters (SIM_WIND_X/Y/Z).
    #[arg(long, value_name = "IP:PORT", default_value = "127.0.0.1:14590")]
    sim_gcs_listen: SocketAddr,
    /// Exit when standard input closes (set by the tests, so no `sil` outlives its parent; its
    /// children follow it).
    #[arg(long, hide = true)]
    die_with_parent: bool,
}

fn parse_speed(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!("`{s}` is not a positive speed factor")),
    }
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Lockstep real-time factor of sim + autopilot over loopback UDP.
    Bench {
        #[arg(long)]
        json: bool,
        /// Wall-clock seconds to measure over.
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
    },
}

fn main() -> ExitCode {
    marq_cli::quiet_on_closed_pipe();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => return marq_cli::exit(e, "sil"),
    };
    if cli.die_with_parent {
        std::thread::spawn(|| {
            use std::io::Read;
            let mut sink = [0u8; 64];
            let mut stdin = std::io::stdin();
            while matches!(stdin.read(&mut sink), Ok(n) if n > 0) {}
            // The children's stdin pipes close with this process: they stop too.
            std::process::exit(0);
        });
    }
    if let Some(w) = &cli.wind {
        if let Err(e) = w.parse::<sim_wind::Spec>() {
            eprintln!("error: {e} (see `sil --help`)");
            return ExitCode::from(2);
        }
    }
    let result = match cli.command {
        Some(Cmd::Bench { json, seconds }) => bench::bench(&cli, json, seconds),
        None if cli.demo => demo::demo(&cli),
        None => up(&cli),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("sil: {e}");
            ExitCode::from(1)
        }
    }
}

/// The wind spec is checked here only for its shape (the sim owns its meaning and says more).
mod sim_wind {
    pub struct Spec;
    impl std::str::FromStr for Spec {
        type Err = String;
        fn from_str(s: &str) -> Result<Self, String> {
            let bad = || format!("--wind wants MAG,AXES such as 0.075,xyz, got `{s}`");
            let (mag, axes) = s.split_once(',').ok_or_else(bad)?;
            let m: f64 = mag.trim().parse().map_err(|_| bad())?;
            let axes = axes.trim();
            if !m.is_finite() || axes.is_empty() || !axes.chars().all(|c| "xyz".contains(c)) {
                return Err(bad());
            }
            Ok(Spec)
        }
    }
}

/// What `auto` resolves to: the shipped default's directory, or the p-controller without one.
pub(crate) fn resolved_policy(policy: &str) -> String {
    match policy {
        "auto" => flight::planner::default_model_dir()
            .map_or("p-controller".into(), |d| d.display().to_string()),
        other => other.into(),
    }
}

/// What `--policy` flies, in words for the summary line.
pub(crate) fn planner_line(policy: &str) -> String {
    match (policy, flight::planner::default_model_dir()) {
        ("auto", Some(d)) => format!("{} (the shipped default)", d.display()),
        ("auto", None) => "p-controller (no models/default found)".into(),
        (other, _) => other.to_string(),
    }
}

/// The control rate the chosen planner's autopilot runs at, for `sim --control-hz`.
pub(crate) fn control_hz(cli: &Cli) -> Result<f64, String> {
    flight::planner::choose(&resolved_policy(&cli.policy), cli.profile, None)
        .map(|c| c.config.executor.control_hz)
}

/// The physics rate the chosen planner's profile simulates [Hz].
pub(crate) fn physics_hz(cli: &Cli) -> Result<f64, String> {
    flight::planner::choose(&resolved_policy(&cli.policy), cli.profile, None)
        .map(|c| c.profile.physics_hz())
}

/// The sim's rate and vehicle for the chosen planner: `--control-hz` and `--physics` (the
/// paper-code profile flies PyBullet's rigid body at 50 Hz).
pub(crate) fn sim_rate_args(cli: &Cli) -> Result<Vec<String>, String> {
    let choice = flight::planner::choose(&resolved_policy(&cli.policy), cli.profile, None)?;
    let physics = if choice.profile.pybullet_body() {
        "paper-code"
    } else {
        "marq"
    };
    Ok(vec![
        "--control-hz".into(),
        choice.config.executor.control_hz.to_string(),
        "--physics".into(),
        physics.into(),
    ])
}

/// Bring the pair up for a ground station and wait.
fn up(cli: &Cli) -> Result<(), String> {
    let stamp = marq_cli::utc_stamp_now();
    let run = cli.runs.join(format!("sil-{stamp}"));
    let (listen, outs) = autopilot::gcs::resolve_endpoints(&cli.gcs, cli.gcs_listen)?;
    let lockstep = cli.lockstep || cli.speed.is_some();
    let mut sim_args = vec![
        "--listen".to_string(),
        cli.sim.to_string(),
        "--start".into(),
        "0,0,0".into(),
        "--gcs-listen".into(),
        cli.sim_gcs_listen.to_string(),
    ];
    if let Some(w) = &cli.wind {
        sim_args.extend(["--wind".into(), w.clone()]);
    }
    if !lockstep {
        sim_args.push("--realtime".into());
    }
    sim_args.extend(sim_rate_args(cli)?);
    let sim = spawn("sim", &sim_args, false)?;
    let mut ap_args = vec![
        "--sim".to_string(),
        cli.sim.to_string(),
        "--gcs-listen".into(),
        listen.to_string(),
    ];
    for a in &outs {
        ap_args.extend(["--gcs".into(), format!("udpout:{a}")]);
    }
    if let Some(x) = cli.speed {
        ap_args.extend(["--speed".into(), x.to_string()]);
    }
    if let Some(p) = &cli.params {
        ap_args.extend(["--params".into(), p.display().to_string()]);
    }
    ap_args.extend(children::flight_args(cli, &run));
    let ap = spawn("autopilot", &ap_args, false)?;
    let mut kids = [sim, ap];
    let first = outs.first().map(|a| a.to_string());
    let sends = if outs.is_empty() {
        "sends MAVLink to whoever talks to it".to_string()
    } else {
        format!(
            "sends MAVLink to udp {}",
            outs.iter()
                .map(|a| a.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    let connect = match &first {
        Some(a) => format!(
            "QGroundControl: listens on 14550 by default, nothing to set up. MAVProxy: mavproxy.py --master=udpin:{a}\n\
             pymavlink: mavutil.mavlink_connection('udpin:{a}')"
        ),
        None => format!("MAVProxy: mavproxy.py --master=udpout:{listen}; pymavlink: mavutil.mavlink_connection('udpout:{listen}')"),
    };
    println!(
        "SIL up ({}): sim on udp {} (wind parameters on udp {}), autopilot {sends} and answers on udp {listen}.\n\
         {connect}. Logs in {}. Planner: {}. Ctrl-C stops both.",
        match cli.speed {
            Some(x) => format!("lockstep, at most {x}x real time"),
            None if lockstep => "lockstep".into(),
            None => "real time".into(),
        },
        cli.sim,
        cli.sim_gcs_listen,
        run.display(),
        planner_line(&cli.policy),
    );
    loop {
        if let Some(why) = any_exited(&mut kids) {
            return Err(format!("{why}; stopping"));
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}
