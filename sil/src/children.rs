//! The two children `sil` runs: building them when `sil` itself runs under cargo, spawning them
//! with `--die-with-parent` and their stderr captured (so an early exit is reported with its
//! reason), stopping them gracefully, and the ground station that flies the pair and watches them.

use crate::{sim_rate_args, Cli};
use mavlink::dialects::common::*;
use station::Station;
use std::net::UdpSocket;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A child process, killed and reaped when dropped, with the last lines it wrote to stderr (so
/// one that exits early is reported with its own reason).
pub(crate) struct Kid {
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
pub(crate) fn any_exited(kids: &mut [Kid]) -> Option<String> {
    kids.iter_mut().find_map(Kid::exited)
}

/// Under `cargo run --bin sil` only `sil` itself is built; build (or refresh) the `sim` and
/// `autopilot` binaries of the same profile once, so the README's first command works from a
/// fresh clone.
pub(crate) fn build_children_under_cargo(dir: &Path) {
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

pub(crate) fn spawn(name: &'static str, args: &[String], quiet: bool) -> Result<Kid, String> {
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
pub(crate) fn stop_gracefully(kid: &mut Kid) {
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

pub(crate) fn free_port() -> Result<u16, String> {
    UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .map_err(|e| format!("no free loopback port: {e}"))
}

/// The demo's and the bench's ground station (`marq-station`, the one the end-to-end tests use)
/// and the two children it flies, which it watches: a child that exits ends every wait with
/// its reason.
pub(crate) struct Flight {
    pub gcs: Station,
    pub kids: Arc<Mutex<Vec<Kid>>>,
}

impl Flight {
    pub(crate) fn command(&mut self, command: MavCmd, p: [f32; 7]) -> Result<(), String> {
        match self.gcs.command(command, p, 1) {
            Some(MavResult::MAV_RESULT_ACCEPTED) => Ok(()),
            Some(r) => Err(format!("{command:?} answered {r:?}")),
            None => Err(self.gcs.failure(format!("{command:?}: no COMMAND_ACK"))),
        }
    }

    pub(crate) fn param_set(&mut self, name: &str, v: f32) -> Result<f32, String> {
        self.gcs
            .param_set(name, v)
            .ok_or_else(|| self.gcs.failure(format!("no PARAM_VALUE echo for {name}")))
    }

    /// Stop the autopilot gracefully (it flushes its logs).
    pub(crate) fn stop_autopilot(&mut self) {
        if let Some(ap) = self.kids.lock().ok().as_mut().and_then(|k| k.get_mut(1)) {
            stop_gracefully(ap);
        }
    }
}

/// Start sim + autopilot for a scripted flight; the station is the autopilot's only GCS and holds
/// the two children (sim first).
pub(crate) fn pair(
    cli: &Cli,
    run: &Path,
    wind: &str,
    quiet: bool,
    speed: Option<f64>,
) -> Result<Flight, String> {
    let port = free_port()?;
    let sim_addr = format!("127.0.0.1:{port}");
    let mut sim_args = vec![
        "--listen".into(),
        sim_addr.clone(),
        "--wind".into(),
        wind.into(),
        "--start".into(),
        "2,0,0".into(),
    ];
    sim_args.extend(sim_rate_args(cli)?);
    let sim = spawn("sim", &sim_args, quiet)?;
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
    ]);
    args.extend(flight_args(cli, run));
    let ap = spawn("autopilot", &args, quiet)?;
    let kids = Arc::new(Mutex::new(vec![sim, ap]));
    let watched = Arc::clone(&kids);
    station.watch = Some(Box::new(move || {
        watched.lock().ok().and_then(|mut k| any_exited(&mut k))
    }));
    Ok(Flight { gcs: station, kids })
}

/// The autopilot's arguments every `sil` run passes: the planner, the profile, and where the tlog
/// and the trajectory records go.
pub(crate) fn flight_args(cli: &Cli, run: &Path) -> Vec<String> {
    let mut args = vec![
        "--policy".into(),
        cli.policy.clone(),
        "--tlog".into(),
        run.display().to_string(),
        "--record".into(),
        run.display().to_string(),
    ];
    if let Some(p) = cli.profile {
        args.extend(["--profile".into(), p.name().into()]);
    }
    args
}
