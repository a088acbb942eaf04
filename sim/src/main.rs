//! The `sim` process: the CF2X world behind a MAVLink HIL link (`sim --wind 0.075,xyz`), and
//! `sim bench` for the physics throughput.

use clap::{Parser, Subcommand};
use nalgebra::Vector3;
use sim::hil::{HilConfig, HilServer};
use sim::{Params, Wind, WindSpec, World};
use std::net::SocketAddr;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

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
    /// A wind schedule instead of a constant wind: paper-training (the training cycle, every 20 RL
    /// steps), paper-shuffled (the same vectors in seeded random order), random-steps[:PERIOD]
    /// (a new seeded random force up to 0.05 N per axis every PERIOD s, default 2). RL steps count
    /// as 2 s of simulated time each, the paper's closed-loop action.
    #[arg(long, value_name = "NAME", conflicts_with = "wind", value_parser = parse_wind_model)]
    wind_model: Option<String>,
    /// UDP address the HIL server binds (loopback unless told otherwise).
    #[arg(long, default_value = "127.0.0.1:4560")]
    listen: SocketAddr,
    /// Pace the simulation to the wall clock instead of lockstep: by absolute deadlines (a late
    /// wake-up flies the periods it missed), with the real-time factor on stderr every 10 s, and
    /// the motors stopped 0.3 s of vehicle time after the autopilot's last command.
    #[arg(long)]
    realtime: bool,
    /// Start position X,Y,Z in metres (paper frame, z up).
    #[arg(long, default_value = "0,0,0", allow_hyphen_values = true)]
    start: String,
    /// Seed for random wind schedules and the fault injector.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Drop each HIL datagram, each way, with this probability (real-time mode only).
    #[arg(long, value_name = "P", default_value_t = 0.0, requires = "realtime", value_parser = parse_probability)]
    loss: f64,
    /// Delay each HIL datagram, each way, by this many milliseconds (real-time mode only).
    #[arg(long, value_name = "MS", default_value_t = 0, requires = "realtime", value_parser = clap::value_parser!(u64).range(0..=10_000))]
    latency: u64,
    /// Control rate of the autopilot flying it [Hz]: one HIL exchange is physics_hz / control_hz
    /// physics steps. 240 for the flight profile (the default planner), 48 for the physical
    /// profile's DSL PID, 50 for the paper-code profile's; `sil` picks it from the planner. The
    /// autopilot refuses a mismatch.
    #[arg(long, default_value_t = 240.0, value_parser = parse_positive_hz)]
    control_hz: f64,
    /// The vehicle simulated: marq (the CF2X at 240 Hz with drag and ground effect, world-frame
    /// wind) or paper-code (PyBullet's rigid body at 50 Hz as the paper's code stepped it, Bullet's
    /// damping, body-frame wind); `sil` picks it from the planner's profile.
    #[arg(long, default_value = "marq", value_parser = ["marq", "paper-code"])]
    physics: String,
    /// Serve the wind as MAVLink parameters (SIM_WIND_X/Y/Z [N], ENU) on this UDP address, so a
    /// ground station can change it mid-flight.
    #[arg(long, value_name = "IP:PORT")]
    gcs_listen: Option<SocketAddr>,
    /// Exit when standard input closes (set by `sil` and the tests so no sim outlives its parent).
    #[arg(long, hide = true)]
    die_with_parent: bool,
}

fn parse_wind_model(s: &str) -> Result<String, String> {
    let ok = match s.split_once(':') {
        None => matches!(s, "paper-training" | "paper-shuffled" | "random-steps"),
        Some(("random-steps", p)) => p.parse::<f64>().is_ok_and(|x| x.is_finite() && x > 0.0),
        Some(_) => false,
    };
    if ok {
        Ok(s.to_string())
    } else {
        Err(format!(
            "unknown wind model `{s}`: paper-training, paper-shuffled or random-steps[:PERIOD]"
        ))
    }
}

fn wind_model(name: &str, seed: u64) -> Wind {
    match name.split_once(':') {
        Some((_, p)) => Wind::random_steps(seed, p.parse().unwrap_or(2.0)),
        None => match name {
            "paper-training" => Wind::paper_training(),
            "paper-shuffled" => Wind::paper_training_shuffled(seed),
            _ => Wind::random_steps(seed, 2.0),
        },
    }
}

fn parse_positive_hz(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(hz) if hz.is_finite() && hz > 0.0 => Ok(hz),
        _ => Err(format!("`{s}` is not a rate in Hz")),
    }
}

/// The simulated vehicle `--physics` names, and the frame its wind acts in.
fn physics(name: &str) -> (Params, sim::Frame) {
    match name {
        // The paper's scripts ran PyBullet at `freq = 50`, the wind applied in LINK_FRAME.
        "paper-code" => (Params::cf2x_pybullet(50.0), sim::Frame::Body),
        _ => (Params::cf2x(), sim::Frame::World),
    }
}

/// `--control-hz` against the physics rate: one control period is a whole number of steps.
fn check_control_hz(hz: f64, params: &Params) -> Result<(), String> {
    let physics = params.physics_hz;
    if (physics / hz).fract() == 0.0 {
        Ok(())
    } else {
        Err(format!(
            "--control-hz {hz}: the {physics} Hz physics must be a whole multiple of it (at 240 Hz: 240, 120, 80, 60, 48, …; at 50 Hz: 50, 25, …)"
        ))
    }
}

fn parse_probability(s: &str) -> Result<f64, String> {
    let p: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if (0.0..=1.0).contains(&p) {
        Ok(p)
    } else {
        Err(format!("loss must be in [0, 1], got {s}"))
    }
}

fn parse_start(s: &str) -> Result<Vector3<f64>, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("--start wants X,Y,Z in metres, got `{s}`"))?;
    if v.len() != 3 || !v.iter().all(|x| x.is_finite()) {
        return Err(format!("--start wants X,Y,Z in metres, got `{s}`"));
    }
    if v[2] < 0.0 {
        return Err(format!("--start is below the floor (z = {})", v[2]));
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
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
        /// Also time the batched physics (`sim::batch`) for 4, 8, 16 and 256 drones, with libm's
        /// sin and cos (the bits of the scalar path) written out and called per drone, and with
        /// the polynomial ones.
        #[arg(long)]
        batch: bool,
    },
}

fn main() -> ExitCode {
    marq_cli::quiet_on_closed_pipe();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return marq_cli::exit(e, "sim"),
    };
    match cli.command {
        Some(Command::Bench { json, steps, batch }) => {
            let rate = sim::bench::physics_steps_per_second(steps);
            let batched = if batch {
                sim::bench::batch_rates(steps)
            } else {
                Vec::new()
            };
            if json {
                let mut v = serde_json::json!({
                    "physics_steps_per_s": rate.round(),
                    "steps": steps,
                    "threads": 1,
                    "drag": true,
                    "ground_effect": true,
                    "physics_hz": Params::cf2x().physics_hz,
                });
                if batch {
                    v["batched"] = batched
                        .iter()
                        .map(|r| {
                            serde_json::json!({"drones": r.drones, "trig": r.trig, "drone_steps_per_s": r.drone_steps_per_s.round()})
                        })
                        .collect();
                    v["libm_written_out"] = sim::trig::matches_libm().into();
                }
                println!("{v}");
            } else {
                println!("physics: {:.0} steps/s on one thread ({steps} steps)", rate);
                for r in &batched {
                    println!(
                        "batched, {:>3} drones, {} sin/cos: {:.0} drone-steps/s on one thread",
                        r.drones, r.trig, r.drone_steps_per_s
                    );
                }
                if batch {
                    println!(
                        "libm's sin and cos {} in the lanes (sim::trig)",
                        if sim::trig::matches_libm() {
                            "written out"
                        } else {
                            "called per drone"
                        }
                    );
                }
            }
            ExitCode::SUCCESS
        }
        None => serve(cli),
    }
}

fn serve(cli: Cli) -> ExitCode {
    let (params, wind_frame) = physics(&cli.physics);
    if let Err(e) = check_control_hz(cli.control_hz, &params) {
        eprintln!("error: {e}");
        return ExitCode::from(2);
    }
    let start = match parse_start(&cli.start) {
        Ok(v) => v,
        Err(e) => {
            eprintln!("error: {e} (see `sim --help`)");
            return ExitCode::from(2);
        }
    };
    let wind = match cli.wind {
        Some(w) => {
            if let Some(warning) = w.beyond_spare_thrust(&params) {
                eprintln!("{warning}");
            }
            Wind::Constant(w.force())
        }
        None => match &cli.wind_model {
            Some(m) => wind_model(m, cli.seed),
            None => Wind::Calm,
        },
    };
    let mut cfg = HilConfig::new(cli.listen);
    cfg.realtime = cli.realtime;
    cfg.loss = cli.loss;
    cfg.latency = Duration::from_millis(cli.latency);
    cfg.seed = cli.seed;
    cfg.control_hz = cli.control_hz;
    cfg.periods_per_rl_step = (sim::hil::RL_STEP_S * cli.control_hz).round() as u64;
    let mut world = World::new(params, start, wind);
    world.wind_frame = wind_frame;
    let mut server = match HilServer::bind(cfg, world) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: cannot bind the HIL server on {}: {e}", cli.listen);
            return ExitCode::from(1);
        }
    };
    if let Some(addr) = cli.gcs_listen {
        match sim::gcs::SimGcs::bind(addr) {
            Ok(g) => {
                eprintln!("sim: wind parameters (SIM_WIND_X/Y/Z) on udp {addr}");
                server.gcs = Some(g);
            }
            Err(e) => {
                eprintln!("error: cannot bind the wind-parameter port {addr}: {e} (pick another with --gcs-listen)");
                return ExitCode::from(1);
            }
        }
    }
    if cli.die_with_parent {
        exit_when_stdin_closes();
    }
    eprintln!(
        "sim: HIL server on udp {} ({}, {} physics, control {} Hz), start {:?}",
        cli.listen,
        if cli.realtime {
            "real time"
        } else {
            "lockstep"
        },
        cli.physics,
        cli.control_hz,
        [start.x, start.y, start.z]
    );
    let stop = AtomicBool::new(false);
    let stats = server.run(&stop);
    eprintln!(
        "sim: stopped after {} control periods",
        stats.control_periods
    );
    ExitCode::SUCCESS
}

/// A parent that dies (even by SIGKILL) closes our stdin; follow it.
fn exit_when_stdin_closes() {
    std::thread::spawn(|| {
        let mut sink = [0u8; 64];
        use std::io::Read;
        let mut stdin = std::io::stdin();
        while matches!(stdin.read(&mut sink), Ok(n) if n > 0) {}
        std::process::exit(0);
    });
}
