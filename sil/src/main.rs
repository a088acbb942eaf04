//! `sil`: the SIL in one command. Starts `sim` and `autopilot` (found next to this executable) as
//! two processes wired over loopback UDP. Without `--demo` it brings them up and says where a
//! ground station connects; with `--demo` it flies the paper's evaluation itself as a ground
//! station (arm, GUIDED, (2,0,0) → (0,0,1) under the wind, SER_W changed mid-flight, land) and
//! writes the tlog, the trajectory CSVs and a summary under `runs/demo-<UTC time>/`.
//! `sil bench` measures the lockstep real-time factor of the pair.
//!
//! Children get a piped stdin and `--die-with-parent`, so whatever ends `sil` (Ctrl-C reaches the
//! whole process group anyway, SIGTERM or SIGKILL does not) ends them too.

use clap::{Parser, Subcommand};
use mavlink::dialects::common::*;
use nalgebra::Vector3;
use station::Station;
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(
    name = "sil",
    version,
    about = "Start sim + autopilot as two processes wired over UDP (--demo flies the paper's evaluation)"
)]
struct Cli {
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
    /// The profile to fly (physical, flight): the p-controller's autopilot; a model flies the
    /// profile its card records. The sim runs at the chosen autopilot's control rate.
    #[arg(long, value_name = "NAME")]
    profile: Option<autopilot::Profile>,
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
    if let Some(w) = &cli.wind {
        if let Err(e) = w.parse::<sim_wind::Spec>() {
            eprintln!("error: {e} (see `sil --help`)");
            return ExitCode::from(2);
        }
    }
    let result = match cli.command {
        Some(Cmd::Bench { json, seconds }) => bench(&cli, json, seconds),
        None if cli.demo => demo(&cli),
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
fn resolved_policy(policy: &str) -> String {
    match policy {
        "auto" => autopilot::planner::default_model_dir()
            .map_or("p-controller".into(), |d| d.display().to_string()),
        other => other.into(),
    }
}

/// What `--policy` flies, in words for the summary line.
fn planner_line(policy: &str) -> String {
    match (policy, autopilot::planner::default_model_dir()) {
        ("auto", Some(d)) => format!("{} (the shipped default)", d.display()),
        ("auto", None) => "p-controller (no models/default found)".into(),
        (other, _) => other.to_string(),
    }
}

/// The control rate the chosen planner's autopilot runs at, for `sim --control-hz`.
fn control_hz(cli: &Cli) -> Result<f64, String> {
    autopilot::planner::choose(&resolved_policy(&cli.policy), cli.profile, None)
        .map(|c| c.config.executor.control_hz)
}

/// A child process, killed and reaped when dropped, with the last lines it wrote to stderr (so
/// one that exits early is reported with its own reason).
struct Kid {
    child: Child,
    name: &'static str,
    tail: std::sync::Arc<std::sync::Mutex<std::collections::VecDeque<String>>>,
}

impl Drop for Kid {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Kid {
    /// `Some(why)` once the child has exited: its status and its last words.
    fn exited(&mut self) -> Option<String> {
        let status = self.child.try_wait().ok().flatten()?;
        // Give the reader thread a moment to collect what the child wrote before it went.
        std::thread::sleep(Duration::from_millis(50));
        let tail = self.tail.lock().map(|t| t.clone()).unwrap_or_default();
        let last = tail
            .iter()
            .rev()
            .find(|l| l.contains("error"))
            .or(tail.back())
            .cloned()
            .unwrap_or_default();
        Some(if last.is_empty() {
            format!("{} exited ({status})", self.name)
        } else {
            format!("{} exited ({status}): {}", self.name, last.trim())
        })
    }
}

/// The first child of `kids` that has exited, with its reason.
fn any_exited(kids: &mut [Kid]) -> Option<String> {
    kids.iter_mut().find_map(Kid::exited)
}

/// Under `cargo run --bin sil` only `sil` itself is built; build (or refresh) the `sim` and
/// `autopilot` binaries of the same profile once, so the README's first command works from a
/// fresh clone.
fn build_children_under_cargo(dir: &Path) {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let Ok(cargo) = std::env::var("CARGO") else {
            return;
        };
        let mut cmd = Command::new(cargo);
        cmd.args(["build", "-q", "-p", "sim", "--bin", "sim"]);
        cmd.args(["-p", "autopilot", "--bin", "autopilot"]);
        if dir.file_name().is_some_and(|n| n == "release") {
            cmd.arg("--release");
        }
        let _ = cmd.stdin(Stdio::null()).status();
    });
}

fn spawn(name: &'static str, args: &[String], quiet: bool) -> Result<Kid, String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let dir = exe.parent().ok_or("no directory for the sil executable")?;
    build_children_under_cargo(dir);
    let path = dir.join(name);
    if !path.exists() {
        return Err(format!(
            "{} not found next to sil (build with `cargo build --release --bins`)",
            path.display()
        ));
    }
    let mut child = Command::new(&path)
        .args(args)
        .arg("--die-with-parent")
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start {}: {e}", path.display()))?;
    let tail = std::sync::Arc::new(std::sync::Mutex::new(std::collections::VecDeque::new()));
    if let Some(err) = child.stderr.take() {
        let tail = std::sync::Arc::clone(&tail);
        std::thread::spawn(move || {
            use std::io::BufRead;
            for line in std::io::BufReader::new(err).lines().map_while(Result::ok) {
                if !quiet {
                    eprintln!("{line}");
                }
                if let Ok(mut t) = tail.lock() {
                    if t.len() == 20 {
                        t.pop_front();
                    }
                    t.push_back(line);
                }
            }
        });
    }
    Ok(Kid { child, name, tail })
}

/// Close the child's stdin (its `--die-with-parent` stop: it flushes its logs and exits), then
/// kill it if it has not gone within three seconds.
fn stop_gracefully(kid: &mut Kid) {
    drop(kid.child.stdin.take());
    let end = Instant::now() + Duration::from_secs(3);
    while Instant::now() < end {
        if let Ok(Some(_)) = kid.child.try_wait() {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = kid.child.kill();
    let _ = kid.child.wait();
}

fn free_port() -> Result<u16, String> {
    UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .map_err(|e| format!("no free loopback port: {e}"))
}

/// Bring the pair up for a ground station and wait.
fn up(cli: &Cli) -> Result<(), String> {
    let stamp = autopilot::tlog::utc_stamp(autopilot::tlog::now_usec() / 1_000_000);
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
    sim_args.extend(["--control-hz".into(), control_hz(cli)?.to_string()]);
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
    if let Some(p) = cli.profile {
        ap_args.extend(["--profile".into(), p.name().into()]);
    }
    ap_args.extend([
        "--policy".into(),
        cli.policy.clone(),
        "--tlog".into(),
        run.display().to_string(),
        "--record".into(),
        run.display().to_string(),
    ]);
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

/// The demo's and the bench's ground station (`marq-station`, the one the end-to-end tests use)
/// and the two children it flies, which it watches: a child that exits ends every wait with
/// its reason.
struct Flight {
    gcs: Station,
    kids: Arc<Mutex<Vec<Kid>>>,
}

impl Flight {
    fn command(&mut self, command: MavCmd, p: [f32; 7]) -> Result<(), String> {
        match self.gcs.command(command, p, 1) {
            Some(MavResult::MAV_RESULT_ACCEPTED) => Ok(()),
            Some(r) => Err(format!("{command:?} answered {r:?}")),
            None => Err(self.gcs.failure(format!("{command:?}: no COMMAND_ACK"))),
        }
    }

    fn param_set(&mut self, name: &str, v: f32) -> Result<f32, String> {
        self.gcs
            .param_set(name, v)
            .ok_or_else(|| self.gcs.failure(format!("no PARAM_VALUE echo for {name}")))
    }

    /// Stop the autopilot gracefully (it flushes its logs).
    fn stop_autopilot(&mut self) {
        if let Some(ap) = self.kids.lock().ok().as_mut().and_then(|k| k.get_mut(1)) {
            stop_gracefully(ap);
        }
    }
}

/// Start sim + autopilot for a scripted flight; the station is the autopilot's only GCS and holds
/// the two children (sim first).
fn pair(
    cli: &Cli,
    run: &Path,
    wind: &str,
    quiet: bool,
    speed: Option<f64>,
) -> Result<Flight, String> {
    let port = free_port()?;
    let sim_addr = format!("127.0.0.1:{port}");
    let sim = spawn(
        "sim",
        &[
            "--listen".into(),
            sim_addr.clone(),
            "--wind".into(),
            wind.into(),
            "--start".into(),
            "2,0,0".into(),
            "--control-hz".into(),
            control_hz(cli)?.to_string(),
        ],
        quiet,
    )?;
    let mut station = Station::bind_loopback(None).map_err(|e| e.to_string())?;
    station.echo = true;
    let mut args: Vec<String> = speed
        .map(|s| vec!["--speed".to_string(), s.to_string()])
        .unwrap_or_default();
    args.extend([
        "--sim".into(),
        sim_addr,
        "--gcs".into(),
        format!("udpout:{}", station.addr()),
        "--gcs-listen".into(),
        "127.0.0.1:0".into(),
        "--policy".into(),
        cli.policy.clone(),
        "--tlog".into(),
        run.display().to_string(),
        "--record".into(),
        run.display().to_string(),
    ]);
    if let Some(p) = cli.profile {
        args.extend(["--profile".into(), p.name().into()]);
    }
    let ap = spawn("autopilot", &args, quiet)?;
    let kids = Arc::new(Mutex::new(vec![sim, ap]));
    let watched = Arc::clone(&kids);
    station.watch = Some(Box::new(move || {
        watched.lock().ok().and_then(|mut k| any_exited(&mut k))
    }));
    Ok(Flight { gcs: station, kids })
}

const GOAL: Vector3<f64> = Vector3::new(0.0, 0.0, 1.0);

/// An arrival is HOLD_S of sim time within 5 cm, as `policy arrival` judges it [s]; the demo
/// holds the goal twice that long after the autopilot first reports it reached.
const HOLD_S: f64 = 10.0;

fn demo(cli: &Cli) -> Result<(), String> {
    let wind = cli.wind.clone().unwrap_or_else(|| "0.075,xyz".into());
    let stamp = autopilot::tlog::utc_stamp(autopilot::tlog::now_usec() / 1_000_000);
    let run = cli.runs.join(format!("demo-{stamp}"));
    std::fs::create_dir_all(&run).map_err(|e| format!("cannot create {}: {e}", run.display()))?;
    println!(
        "sil demo: wind {wind}, start (2,0,0) on the floor, goal (0,0,1), planner {}",
        planner_line(&cli.policy)
    );
    // 25× real time: quick, yet slow enough for a ground station to act mid-flight.
    let mut f = pair(cli, &run, &wind, true, Some(25.0))?;
    f.gcs.ready(Duration::from_secs(20))?;
    let t0 = Instant::now();
    // From the floor: the planner takes off and flies, as the paper's evaluation episode.
    f.gcs.fly_to(GOAL)?;
    let w0 = f.param_set("SER_W", 0.5)?;
    // Change the preference halfway along.
    let halfway = f.gcs.wait_for(
        Duration::from_secs(60),
        |m| matches!(m, MavMessage::LOCAL_POSITION_NED(p) if p.y < 1.0),
    );
    if halfway.is_none() {
        return Err(f.gcs.failure("the flight never got halfway"));
    }
    let w1 = f.param_set("SER_W", 0.9)?;
    println!("  SER_W {w0} → {w1} halfway");
    // Until the autopilot reports arrival (within ARR_TOL), or 150 s of simulated flight.
    let reached = |g: &Station| g.statustexts.iter().any(|t| t.contains("goal reached"));
    let t_goal = f.gcs.sim_ms().unwrap_or(0);
    let end = Instant::now() + Duration::from_secs(60);
    while !reached(&f.gcs)
        && f.gcs.dead.is_none()
        && Instant::now() < end
        && f.gcs.sim_ms().is_none_or(|t| t < t_goal + 150_000)
    {
        f.gcs.idle(Duration::from_millis(20));
    }
    if let Some(why) = f.gcs.dead.clone() {
        return Err(why);
    }
    if reached(&f.gcs) {
        // Hold the goal as the arrival test does, then land.
        let t_hold = f.gcs.sim_ms().unwrap_or(0) + (2.0 * HOLD_S * 1000.0) as u32;
        println!("  holding the goal for {} s", 2.0 * HOLD_S);
        let _ = f.gcs.wait_for(
            Duration::from_secs(30),
            |m| matches!(m, MavMessage::LOCAL_POSITION_NED(p) if p.time_boot_ms >= t_hold),
        );
    } else {
        println!("  not within the arrival tolerance after 150 s of flight: landing anyway");
    }
    let t_land = f.gcs.sim_ms().unwrap_or(0) as f64 / 1000.0;
    f.command(MavCmd::MAV_CMD_NAV_LAND, [0.0; 7])?;
    let disarmed = f
        .gcs
        .wait_heartbeat(Duration::from_secs(60), |h| !station::armed(h));
    if disarmed.is_none() {
        return Err(f.gcs.failure("never landed and disarmed"));
    }
    // A last look at the ground, then stop the autopilot (it flushes its logs on the way out).
    f.gcs.idle(Duration::from_millis(300));
    let wall = t0.elapsed().as_secs_f64();
    f.stop_autopilot();
    let outcome = summary(&run, wall, w0 as f64, w1 as f64, t_land)?;
    write_trajectory_png(&run);
    write_action_error_png(&run, w0 as f64, w1 as f64);
    match outcome {
        Arrival::Held { .. } => Ok(()),
        Arrival::NotHeld { error_m } => Err(format!(
            "did not stay within 5 cm for {HOLD_S} s (final error {:.1} cm)",
            error_m * 100.0
        )),
        Arrival::Never { final_m } => Err(format!(
            "did not arrive within 5 cm (final error {:.1} cm)",
            final_m * 100.0
        )),
    }
}

/// The SER_W change as the RL steps saw it: per step (flight time [s], action error [m], largest
/// per-axis change of the commanded Δ from the step before [m], SER_W), from `actions.csv` rows
/// (columns as `runner::Recorder` writes them) of the flight to `GOAL`.
fn switch_trace(rows: &[Vec<f64>]) -> Vec<(f64, f64, f64, f64)> {
    let flight: Vec<&Vec<f64>> = rows
        .iter()
        .filter(|r| r.len() >= 27 && (Vector3::new(r[3], r[4], r[5]) - GOAL).norm() < 1e-6)
        .collect();
    let t0 = flight.first().map_or(0.0, |r| r[1]);
    let delta = |r: &Vec<f64>| Vector3::new(r[13], r[14], r[15]);
    flight
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let jump = if i == 0 {
                0.0
            } else {
                (delta(r) - delta(flight[i - 1])).amax()
            };
            let err = Vector3::new(r[20], r[21], r[22]).norm();
            (r[1] - t0, err, jump, r[26])
        })
        .collect()
}

/// Largest commanded-Δ change per axis at the first step flown with `after` and elsewhere, and
/// the largest |Δ| component anywhere (the action limit bounds it; one step may change a component
/// by at most twice the limit).
fn switch_jumps(trace: &[(f64, f64, f64, f64)], after: f64) -> (f64, f64) {
    let at = trace.iter().position(|s| s.3 == after);
    let at_switch = at.map_or(f64::NAN, |i| trace[i].2);
    let elsewhere = trace
        .iter()
        .enumerate()
        .filter(|(i, _)| Some(*i) != at)
        .map(|(_, s)| s.2)
        .fold(0.0, f64::max);
    (at_switch, elsewhere)
}

/// `action_error.png`: action error against flight time across the SER_W change, with the
/// commanded action's step-to-step change and the moment of the switch.
fn write_action_error_png(run: &Path, before: f64, after: f64) {
    let trace = switch_trace(&read_rows(&run.join("actions.csv")));
    let Some(switch) = trace.iter().find(|s| s.3 == after).map(|s| s.0) else {
        println!("  action-error plot: not written (no step flown with SER_W {after})");
        return;
    };
    let err: Vec<(f64, f64)> = trace.iter().map(|s| (s.0, s.1 * 1e3)).collect();
    let jump: Vec<(f64, f64)> = trace.iter().map(|s| (s.0, s.2 * 1e3)).collect();
    let top = err.iter().chain(&jump).map(|p| p.1).fold(10.0, f64::max) * 1.1;
    let series = [
        marq_plot::Series::line_dots("action error |p_t+1 − (p_t + Δ)| [mm]", err),
        marq_plot::Series::line("largest change of the commanded Δ per axis [mm]", jump),
        marq_plot::Series::line(
            format!("SER_W {before:.2} → {after:.2}"),
            vec![(switch, 0.0), (switch, top)],
        ),
    ];
    let labels = marq_plot::Labels {
        title: "sil demo: action error across the SER_W change",
        x: "flight time [s]",
        y: "[mm]",
    };
    let t_end = trace.last().map_or(1.0, |s| s.0 + 2.0);
    let path = run.join("action_error.png");
    match marq_plot::chart_in(&path, &labels, &series, Some(((0.0, t_end), (0.0, top)))) {
        Ok(()) => println!("  action-error plot: {}", path.display()),
        Err(e) => println!("  action-error plot: not written ({e})"),
    }
}

/// `trajectory.png`: the flight seen from the side (z over x) and from above (y over x), with the
/// start and the goal, from `trajectory.csv`.
fn write_trajectory_png(run: &Path) {
    let rows = read_rows(&run.join("trajectory.csv"));
    let side: Vec<(f64, f64)> = rows.iter().map(|r| (r[1], r[3])).collect();
    let top: Vec<(f64, f64)> = rows.iter().map(|r| (r[1], r[2])).collect();
    let series = [
        marq_plot::Series::line("z (side view)", side),
        marq_plot::Series::line("y (top view)", top),
        marq_plot::Series::dots("start (2, 0, 0)", vec![(2.0, 0.0)]),
        marq_plot::Series::dots("goal (0, 0, 1)", vec![(GOAL.x, GOAL.z)]),
    ];
    let labels = marq_plot::Labels {
        title: "sil demo: flight from (2,0,0) to (0,0,1)",
        x: "x [m]",
        y: "z or y [m]",
    };
    let path = run.join("trajectory.png");
    match marq_plot::chart_in(&path, &labels, &series, Some(((-0.5, 2.5), (-0.5, 1.6)))) {
        Ok(()) => println!("  trajectory plot: {}", path.display()),
        Err(e) => println!("  trajectory plot: not written ({e})"),
    }
}

/// Numeric rows of a CSV (only whole lines with the header's width).
fn read_rows(path: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let width = text.lines().next().map_or(0, |h| h.split(',').count());
    // Only whole lines of the header's width: a line cut mid-number would still parse.
    let whole = &text[..text.rfind('\n').map_or(0, |i| i + 1)];
    whole
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|c| c.parse().unwrap_or(f64::NAN))
                .collect::<Vec<f64>>()
        })
        .filter(|r| r.len() == width)
        .collect()
}

/// How the demo's flight ended, judged on the trajectory (every control period).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Arrival {
    /// From `at_s` of flight within 5 cm for `HOLD_S`; `held_m` is the largest error over the
    /// last `HOLD_S` before the land command (the hold as it settled).
    Held {
        at_s: f64,
        held_m: f64,
    },
    /// Within 5 cm at times, never for `HOLD_S` on end; `error_m` is the final error.
    NotHeld {
        error_m: f64,
    },
    Never {
        final_m: f64,
    },
}

/// The arrival on `(t, position)` samples of the flight from `t_start` until `t_end` (the land
/// command), as `policy arrival` judges it: the first moment from which the vehicle stays within
/// 5 cm for `HOLD_S`; and the largest error over the last `HOLD_S` before `t_end`.
fn arrival(traj: &[(f64, Vector3<f64>)], t_start: f64, t_end: f64) -> Arrival {
    let flight: Vec<(f64, f64)> = traj
        .iter()
        .filter(|(t, _)| *t >= t_start && *t <= t_end)
        .map(|(t, p)| (*t, (p - GOAL).norm()))
        .collect();
    let mut since: Option<usize> = None;
    for (i, &(t, e)) in flight.iter().enumerate() {
        if e.is_nan() || e > 0.05 {
            since = None;
            continue;
        }
        let s = *since.get_or_insert(i);
        if t - flight[s].0 >= HOLD_S {
            let from = (t_end - HOLD_S).max(flight[s].0);
            let held_m = flight[s..]
                .iter()
                .filter(|x| x.0 >= from)
                .map(|x| x.1)
                .fold(0.0, f64::max);
            return Arrival::Held {
                at_s: flight[s].0 - t_start,
                held_m,
            };
        }
    }
    let final_m = flight.last().map_or(f64::NAN, |s| s.1);
    if flight.iter().any(|s| s.1 <= 0.05) {
        Arrival::NotHeld { error_m: final_m }
    } else {
        Arrival::Never { final_m }
    }
}

fn summary(
    run: &Path,
    wall_s: f64,
    ser_w_before: f64,
    ser_w_after: f64,
    t_land: f64,
) -> Result<Arrival, String> {
    let rows = read_rows(&run.join("actions.csv"));
    if rows.is_empty() || rows[0].len() < 27 {
        return Err("no RL steps were recorded".into());
    }
    let end = |r: &Vec<f64>| Vector3::new(r[17], r[18], r[19]);
    let err = |r: &Vec<f64>| Vector3::new(r[20], r[21], r[22]).norm();
    let flight: Vec<&Vec<f64>> = rows
        .iter()
        .filter(|r| (Vector3::new(r[3], r[4], r[5]) - GOAL).norm() < 1e-6)
        .collect();
    let t_start = flight.first().map_or(0.0, |r| r[1]);
    let last_step = flight.last().copied().unwrap_or(&rows[rows.len() - 1]);
    let traj: Vec<(f64, Vector3<f64>)> = read_rows(&run.join("trajectory.csv"))
        .iter()
        .map(|r| (r[0], Vector3::new(r[1], r[2], r[3])))
        .collect();
    let outcome = arrival(&traj, t_start, t_land);
    let before: Vec<f64> = flight
        .iter()
        .filter(|r| r[26] != ser_w_after)
        .map(|r| err(r))
        .collect();
    let after: Vec<f64> = flight
        .iter()
        .filter(|r| r[26] == ser_w_after)
        .map(|r| err(r))
        .collect();
    let mean = |v: &[f64]| {
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let max = |v: &[f64]| v.iter().cloned().fold(f64::NAN, f64::max);
    let tlog = std::fs::read_dir(run)
        .map_err(|e| e.to_string())?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|x| x == "tlog"));
    let records = tlog
        .as_ref()
        .and_then(|p| std::fs::read(p).ok())
        .and_then(|b| autopilot::tlog::read_records(&b).ok())
        .map_or(0, |r| r.len());
    println!("sil demo summary ({})", run.display());
    let handover = (end(last_step) - GOAL).norm();
    match outcome {
        Arrival::Held { at_s, held_m } => println!(
            "  arrived: within 5 cm after {at_s:.1} s of flight and held there (error at most {:.1} cm over the last {HOLD_S} s before landing)",
            held_m * 100.0
        ),
        Arrival::NotHeld { error_m } => println!(
            "  within 5 cm at times but never for {HOLD_S} s on end (final error {:.1} cm)",
            error_m * 100.0
        ),
        Arrival::Never { final_m } => println!(
            "  did not arrive within 5 cm; final error {:.1} cm",
            final_m * 100.0
        ),
    }
    println!(
        "  the planner flew {} RL steps, to {:.1} cm from the goal at {:.1} s; the PID hold did the rest",
        flight.len(),
        handover * 100.0,
        last_step[2] - t_start,
    );
    println!(
        "  action errors |p_t+1 − (p_t + Δ)|: mean {:.1} mm, max {:.1} mm with SER_W {ser_w_before:.2}; mean {:.1} mm, max {:.1} mm with SER_W {ser_w_after:.2}",
        mean(&before) * 1e3,
        max(&before) * 1e3,
        mean(&after) * 1e3,
        max(&after) * 1e3,
    );
    let (at_switch, elsewhere) = switch_jumps(&switch_trace(&rows), ser_w_after);
    println!(
        "  commanded Δ: largest per-axis change {:.1} mm at the SER_W change, {:.1} mm at any other step (|Δ| ≤ 50 mm per axis, so one step allows 100 mm)",
        at_switch * 1e3,
        elsewhere * 1e3,
    );
    println!(
        "  {:.0} s simulated in {:.1} s wall",
        t_land - t_start,
        wall_s,
    );
    println!(
        "  tlog: {} ({records} frames), trajectory: {}, actions: {}",
        tlog.map_or("none".into(), |p| p.display().to_string()),
        run.join("trajectory.csv").display(),
        run.join("actions.csv").display()
    );
    Ok(outcome)
}

fn bench(cli: &Cli, json: bool, seconds: f64) -> Result<(), String> {
    if !(seconds.is_finite() && seconds > 0.5 && seconds <= 600.0) {
        return Err("--seconds must be in (0.5, 600]".into());
    }
    let wind = cli.wind.clone().unwrap_or_else(|| "0.075,xyz".into());
    let run = std::env::temp_dir().join(format!("marq-sil-bench-{}", std::process::id()));
    let mut f = pair(cli, &run, &wind, true, None)?;
    f.gcs.echo = false;
    f.gcs.ready(Duration::from_secs(20))?;
    f.gcs.fly_to(GOAL)?;
    let gcs = &mut f.gcs;
    let sim_ms = |m: &MavMessage| match m {
        MavMessage::LOCAL_POSITION_NED(p) => Some(p.time_boot_ms),
        _ => None,
    };
    let first = gcs
        .wait_for(Duration::from_secs(10), |m| {
            sim_ms(m).is_some_and(|t| t > 0)
        })
        .and_then(|m| sim_ms(&m))
        .ok_or("no telemetry")?;
    let mark = gcs.history.len();
    let w0 = Instant::now();
    gcs.idle(Duration::from_secs_f64(seconds));
    let window = &gcs.history[mark..];
    let last = window
        .iter()
        .rev()
        .find_map(|(t, m)| sim_ms(m).map(|s| (*t, s)))
        .ok_or("no telemetry in the window")?;
    let wall = last.0.duration_since(w0).as_secs_f64().max(1e-3);
    let sim_s = (last.1.saturating_sub(first)) as f64 / 1000.0;
    let rtf = sim_s / wall;
    let span = w0.elapsed().as_secs_f64();
    let rate = |id: u32| {
        window
            .iter()
            .filter(|(_, m)| mavlink::Message::message_id(m) == id)
            .count() as f64
            / span
    };
    let names = [
        ("HEARTBEAT", 0u32),
        ("SYS_STATUS", 1),
        ("ATTITUDE", 30),
        ("LOCAL_POSITION_NED", 32),
        ("GLOBAL_POSITION_INT", 33),
        ("POSITION_TARGET_LOCAL_NED", 85),
        ("EXTENDED_SYS_STATE", 245),
        ("HOME_POSITION", 242),
    ];
    let _ = std::fs::remove_dir_all(&run);
    if json {
        let rates: serde_json::Map<String, serde_json::Value> = names
            .iter()
            .map(|(n, id)| {
                (
                    n.to_string(),
                    serde_json::json!((rate(*id) * 10.0).round() / 10.0),
                )
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({
                "real_time_factor": (rtf * 10.0).round() / 10.0,
                "sim_s": sim_s,
                "wall_s": (wall * 1000.0).round() / 1000.0,
                "mode": "lockstep",
                "control_hz": control_hz(cli)?,
                "physics_hz": 240,
                "planner": resolved_policy(&cli.policy),
                "wind": wind,
                "telemetry_hz": rates,
            })
        );
    } else {
        println!(
            "lockstep sim + autopilot over loopback UDP: {rtf:.0}× real time ({sim_s:.1} s simulated in {wall:.2} s)"
        );
        for (n, id) in names {
            println!("  {n}: {:.1} Hz", rate(id));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An `actions.csv` row: step, t_start, goal, commanded Δ, action error, SER_W.
    fn row(step: f64, t: f64, goal_z: f64, d: [f64; 3], err: [f64; 3], w: f64) -> Vec<f64> {
        let mut r = vec![0.0; 27];
        r[0] = step;
        r[1] = t;
        r[5] = goal_z;
        r[13..16].copy_from_slice(&d);
        r[20..23].copy_from_slice(&err);
        r[26] = w;
        r
    }

    #[test]
    fn switch_trace_measures_the_flight_to_the_goal_and_the_jump_at_the_change() {
        let rows = vec![
            // A step towards another goal (before the demo's goal was set) is not part of the flight.
            row(0.0, 1.0, 0.5, [0.05, 0.0, 0.0], [0.0; 3], 0.5),
            row(1.0, 3.0, 1.0, [0.01, 0.0, 0.02], [0.003, 0.004, 0.0], 0.5),
            row(2.0, 5.0, 1.0, [0.03, -0.01, 0.02], [0.0; 3], 0.5),
            row(3.0, 7.0, 1.0, [-0.01, -0.01, 0.0], [0.0, 0.0, 0.01], 0.9),
            row(4.0, 9.0, 1.0, [0.0, -0.01, 0.0], [0.0; 3], 0.9),
        ];
        let trace = switch_trace(&rows);
        assert_eq!(trace.len(), 4);
        assert_eq!(trace[0].0, 0.0);
        assert!((trace[0].1 - 0.005).abs() < 1e-12);
        assert_eq!(trace[0].2, 0.0);
        assert!((trace[1].2 - 0.02).abs() < 1e-12);
        assert!((trace[2].2 - 0.04).abs() < 1e-12);
        assert_eq!(trace[2].0, 4.0);
        let (at, elsewhere) = switch_jumps(&trace, 0.9);
        assert!((at - 0.04).abs() < 1e-12);
        assert!((elsewhere - 0.02).abs() < 1e-12);
        // A preference never flown gives no switch figure rather than a made-up one.
        assert!(switch_jumps(&trace, 0.7).0.is_nan());
    }

    #[test]
    fn arrival_needs_five_centimetres_held_for_the_hold_time() {
        let at = |t: f64, d: f64| (t, GOAL + Vector3::new(d, 0.0, 0.0));
        // 2 m away, closing in, then within 3 cm from t = 5 s for 11 s.
        let mut traj: Vec<_> = (0..50)
            .map(|k| at(k as f64 * 0.1, 2.0 - k as f64 * 0.039))
            .collect();
        traj.extend((0..=110).map(|k| at(5.0 + k as f64 * 0.1, 0.03)));
        let Arrival::Held { at_s, held_m } = arrival(&traj, 0.0, 16.0) else {
            panic!("{:?}", arrival(&traj, 0.0, 16.0))
        };
        assert!((at_s - 5.0).abs() < 1e-9, "{at_s}");
        assert!((held_m - 0.03).abs() < 1e-12, "{held_m}");
        // A 4.5 cm wobble early in the window is not what the settled hold holds.
        let mut settling = traj.clone();
        settling[55] = at(5.5, 0.045);
        let Arrival::Held { held_m, .. } = arrival(&settling, 0.0, 16.0) else {
            panic!("held")
        };
        assert!((held_m - 0.03).abs() < 1e-12, "{held_m}");
        // Landing 3 s after arriving is not a hold.
        assert!(matches!(arrival(&traj, 0.0, 8.0), Arrival::NotHeld { .. }));
        // Pushed out to 8 cm at 10 s: the 10 s on end start again after it.
        let mut bumped = traj.clone();
        bumped[100] = at(10.0, 0.08);
        assert!(matches!(
            arrival(&bumped, 0.0, 16.0),
            Arrival::NotHeld { .. }
        ));
        bumped.extend((1..=60).map(|k| at(16.0 + k as f64 * 0.1, 0.02)));
        let Arrival::Held { at_s, held_m } = arrival(&bumped, 0.0, 22.0) else {
            panic!("held after the bump")
        };
        assert!((at_s - 10.1).abs() < 1e-9, "{at_s}");
        assert!((held_m - 0.03).abs() < 1e-12, "{held_m}");
        // Never closer than 10 cm.
        let far: Vec<_> = (0..100).map(|k| at(k as f64 * 0.1, 0.1)).collect();
        assert!(
            matches!(arrival(&far, 0.0, 10.0), Arrival::Never { final_m } if (final_m - 0.1).abs() < 1e-12)
        );
    }
}
