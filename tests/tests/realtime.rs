//! `sil` in real time keeps the wall clock's time: over a minute of wall clock the vehicle's clock
//! (telemetry's `time_boot_ms`, the sim's clock) advances a minute, within 1 %, hovering, on its
//! own and with two processes spinning beside it on the cores; and the lockstep pair, disarmed,
//! paces itself to real time too. Its own test binary, and its two tests one after the other
//! (`ONE_AT_A_TIME`), so no other end-to-end test runs beside either.

use marq_e2e::*;
use mavlink::dialects::common::*;
use std::io::BufRead;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Held by each test for its whole run: the cores are the measurement's.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// Processes killed (by their own id) when dropped, so a failed assertion leaves none behind.
struct Kids(Vec<Child>);

impl Drop for Kids {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// A shell spinning on a core until it is killed.
fn spinner() -> Child {
    Command::new("sh")
        .args(["-c", "while :; do :; done"])
        .stdin(Stdio::null())
        .spawn()
        .expect("a spinning shell")
}

/// Over `window` of wall clock from now: (wall seconds, vehicle seconds) between the first and
/// the last LOCAL_POSITION_NED the station received.
fn clocks(gcs: &mut Gcs, window: Duration) -> (f64, f64) {
    let mark = gcs.history.len();
    gcs.idle(window);
    let stamps: Vec<(Instant, u32)> = gcs.history[mark..]
        .iter()
        .filter_map(|(t, m)| match m {
            MavMessage::LOCAL_POSITION_NED(p) => Some((*t, p.time_boot_ms)),
            _ => None,
        })
        .collect();
    let (first, last) = (stamps.first().expect("telemetry"), stamps.last().unwrap());
    let wall = last.0.duration_since(first.0).as_secs_f64();
    let vehicle = last.1.saturating_sub(first.1) as f64 / 1000.0;
    (wall, vehicle)
}

/// `sil` started with `args` on free ports, its stderr collected, flown by `gcs`'s socket.
fn start_sil(
    args: &[&str],
    gcs: std::net::SocketAddr,
    dir: &std::path::Path,
) -> (Kids, Arc<Mutex<String>>) {
    let mut sil = Command::new(bin("sil"));
    sil.args(args)
        .args(["--policy", "p-controller", "--gcs"])
        .arg(format!("udpout:{gcs}"))
        .args(["--gcs-listen", "127.0.0.1:0", "--sim"])
        .arg(format!("127.0.0.1:{}", free_port()))
        .arg("--sim-gcs-listen")
        .arg(format!("127.0.0.1:{}", free_port()))
        .arg("--runs")
        .arg(dir)
        .arg("--die-with-parent")
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let mut child = sil.spawn().expect("starting sil");
    let said = Arc::new(Mutex::new(String::new()));
    let pipe = child.stderr.take().unwrap();
    let sink = Arc::clone(&said);
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(pipe).lines().map_while(Result::ok) {
            if let Ok(mut s) = sink.lock() {
                s.push_str(&line);
                s.push('\n');
            }
        }
    });
    (Kids(vec![child]), said)
}

fn logs(said: &Arc<Mutex<String>>) -> String {
    said.lock().map(|s| s.clone()).unwrap_or_default()
}

/// The lockstep pair, disarmed, follows the wall clock (so an idle SIL burns no cores and the
/// ground station's timers agree with the vehicle's).
#[test]
fn an_idle_lockstep_sil_paces_itself_to_real_time() {
    let _alone = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("idle-lockstep");
    let gcs_socket = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let (kids, said) = start_sil(&["--lockstep"], gcs_socket.local_addr().unwrap(), &dir);
    let mut gcs = Gcs::new(gcs_socket, None);
    gcs.ready(Duration::from_secs(30))
        .unwrap_or_else(|e| panic!("{e}\n{}", logs(&said)));
    let (wall, vehicle) = clocks(&mut gcs, Duration::from_secs(20));
    println!("idle lockstep: {vehicle:.3} s of vehicle time in {wall:.3} s of wall time");
    assert!(
        (vehicle - wall).abs() <= 0.02 * wall,
        "{vehicle:.3} s of vehicle time in {wall:.3} s of wall time"
    );
    drop(kids);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sil_in_real_time_keeps_the_wall_clock_with_and_without_two_busy_processes() {
    let _alone = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("realtime");
    let gcs_socket = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let (mut kids, said) = start_sil(&[], gcs_socket.local_addr().unwrap(), &dir);
    let mut gcs = Gcs::new(gcs_socket, None);
    gcs.ready(Duration::from_secs(30))
        .unwrap_or_else(|e| panic!("{e}\n{}", logs(&said)));
    // Hovering: every period an exchange both ways, as in flight.
    assert_eq!(gcs.arm(), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(gcs.takeoff(1.0), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert!(
        gcs.wait_position(Duration::from_secs(60), |p| p.z > 0.9)
            .is_some(),
        "never took off\n{}",
        logs(&said)
    );
    let minute = Duration::from_secs(60);
    let alone = clocks(&mut gcs, minute);
    kids.0.push(spinner());
    kids.0.push(spinner());
    let busy = clocks(&mut gcs, minute);
    for (what, (wall, vehicle)) in [("alone", alone), ("two busy processes", busy)] {
        println!("{what}: {vehicle:.3} s of vehicle time in {wall:.3} s of wall time");
        assert!(wall > 59.0, "{what}: telemetry covered only {wall} s");
        assert!(
            (vehicle - wall).abs() <= 0.01 * wall,
            "{what}: {vehicle:.3} s of vehicle time in {wall:.3} s of wall time\n{}",
            logs(&said)
        );
    }
    // The sim reports what it achieved, through sil's output.
    assert!(
        logs(&said).contains("sim: real-time factor"),
        "{}",
        logs(&said)
    );
    drop(kids);
    let _ = std::fs::remove_dir_all(&dir);
}
