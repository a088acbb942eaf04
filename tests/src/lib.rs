//! End-to-end test harness for marq: starts the real `sim` and `autopilot` binaries on free
//! loopback ports and speaks MAVLink to them as a ground station would. The tests live in
//! `tests/tests/*.rs`.
//!
//! Finding the binaries: `env!("CARGO_BIN_EXE_…")` only exists for a package's own binaries, and
//! `sim`/`autopilot` belong to other workspace members, so the harness looks next to the test
//! executable (`target/<profile>/deps/..` = `target/<profile>/`) and, once per test binary, runs
//! `$CARGO build --bins -p sim -p autopilot -p marq-sil -p policy` in the same profile first, so a fresh clone's
//! `cargo test --workspace --release` tests the current sources. Every child gets `--die-with-parent`
//! and a piped stdin, so a test that dies (even killed) leaves no processes behind; every wait is
//! bounded.

pub use station::{armed, Station as Gcs};
use std::io::Read;
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex, Once};
use std::time::{Duration, Instant};

/// `target/<profile>/`, the directory holding the workspace binaries.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let deps = exe.parent().expect("deps dir");
    deps.parent().expect("profile dir").to_path_buf()
}

static BUILD: Once = Once::new();

/// Build the binaries under test (no-op when fresh), then return the path of `name`.
pub fn bin(name: &str) -> PathBuf {
    BUILD.call_once(|| {
        let dir = bin_dir();
        let release = dir.file_name().is_some_and(|n| n == "release");
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.args([
            "build",
            "--bins",
            "-p",
            "sim",
            "-p",
            "autopilot",
            "-p",
            "marq-sil",
            "-p",
            "policy",
        ]);
        if release {
            cmd.arg("--release");
        }
        cmd.current_dir(env!("CARGO_MANIFEST_DIR"));
        cmd.stdout(Stdio::null());
        let status = cmd.status().expect("running cargo build for the binaries");
        assert!(status.success(), "building the workspace binaries failed");
    });
    let p = bin_dir().join(name);
    assert!(p.exists(), "{} missing", p.display());
    p
}

/// A loopback UDP port nobody uses right now.
pub fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .expect("a free loopback port")
}

/// A child process whose stderr is collected; killed on drop.
pub struct Proc {
    pub child: Child,
    pub stderr: Arc<Mutex<String>>,
    pub name: String,
}

impl Proc {
    pub fn spawn(name: &str, args: &[String]) -> Proc {
        let mut child = Command::new(bin(name))
            .args(args)
            .arg("--die-with-parent")
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("starting {name}: {e}"));
        let stderr = Arc::new(Mutex::new(String::new()));
        let mut pipe = child.stderr.take().expect("piped stderr");
        let sink = stderr.clone();
        std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            while let Ok(n) = pipe.read(&mut buf) {
                if n == 0 {
                    break;
                }
                if let Ok(mut s) = sink.lock() {
                    s.push_str(&String::from_utf8_lossy(&buf[..n]));
                }
            }
        });
        Proc {
            child,
            stderr,
            name: name.into(),
        }
    }

    pub fn alive(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }

    pub fn stderr(&self) -> String {
        self.stderr.lock().map(|s| s.clone()).unwrap_or_default()
    }

    /// Close stdin (the `--die-with-parent` stop: the process flushes its logs and exits), then
    /// kill it if it is still there after three seconds.
    pub fn stop(&mut self) {
        drop(self.child.stdin.take());
        let end = Instant::now() + Duration::from_secs(3);
        while Instant::now() < end {
            if !self.alive() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        self.kill();
    }

    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill();
    }
}

/// How to start a SIL pair.
#[derive(Clone, Debug, Default)]
pub struct SilOpts {
    pub wind: Option<String>,
    pub start: Option<String>,
    pub realtime: bool,
    pub loss: Option<f64>,
    pub latency_ms: Option<u64>,
    pub signing_key: Option<[u8; 32]>,
    /// `--policy` for the autopilot; the p-controller unless a test says otherwise.
    pub policy: Option<String>,
    pub sim_args: Vec<String>,
    pub autopilot_args: Vec<String>,
}

/// A fresh scratch directory under the system temp dir.
pub fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "marq-e2e-{tag}-{}-{}",
        std::process::id(),
        free_port()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

/// `sim` + `autopilot` wired over loopback, and a ground station talking to the autopilot.
pub struct Sil {
    pub sim: Proc,
    pub autopilot: Proc,
    pub gcs: Gcs,
    pub sim_addr: SocketAddr,
    pub dir: PathBuf,
}

impl Sil {
    pub fn start(tag: &str, o: SilOpts) -> Sil {
        let dir = scratch(tag);
        let sim_port = free_port();
        let sim_addr: SocketAddr = format!("127.0.0.1:{sim_port}").parse().unwrap();
        let mut sim_args = vec!["--listen".to_string(), sim_addr.to_string()];
        if let Some(w) = &o.wind {
            sim_args.extend(["--wind".into(), w.clone()]);
        }
        if let Some(s) = &o.start {
            sim_args.extend(["--start".into(), s.clone()]);
        }
        if o.realtime {
            sim_args.push("--realtime".into());
        }
        if let Some(l) = o.loss {
            sim_args.extend(["--loss".into(), l.to_string()]);
        }
        if let Some(l) = o.latency_ms {
            sim_args.extend(["--latency".into(), l.to_string()]);
        }
        sim_args.extend(o.sim_args.iter().cloned());
        let sim = Proc::spawn("sim", &sim_args);
        let gcs_socket = UdpSocket::bind("127.0.0.1:0").expect("GCS socket");
        let gcs_addr = gcs_socket.local_addr().unwrap();
        let mut ap_args = vec![
            "--sim".to_string(),
            sim_addr.to_string(),
            "--gcs".into(),
            format!("udpout:{gcs_addr}"),
            "--gcs-listen".into(),
            "127.0.0.1:0".into(),
            "--tlog".into(),
            dir.join("tlog").display().to_string(),
            "--record".into(),
            dir.display().to_string(),
        ];
        ap_args.push("--policy".into());
        ap_args.push(o.policy.clone().unwrap_or_else(|| "p-controller".into()));
        if let Some(k) = o.signing_key {
            ap_args.push("--signing-key".into());
            ap_args.push(k.iter().map(|b| format!("{b:02x}")).collect());
        }
        ap_args.extend(o.autopilot_args.iter().cloned());
        let autopilot = Proc::spawn("autopilot", &ap_args);
        let gcs = Gcs::new(gcs_socket, o.signing_key);
        Sil {
            sim,
            autopilot,
            gcs,
            sim_addr,
            dir,
        }
    }

    /// Both processes still running.
    pub fn alive(&mut self) -> bool {
        self.sim.alive() && self.autopilot.alive()
    }

    /// Diagnostics for a failed assertion.
    pub fn logs(&self) -> String {
        format!(
            "--- sim stderr\n{}\n--- autopilot stderr\n{}",
            self.sim.stderr(),
            self.autopilot.stderr()
        )
    }

    /// The RL steps recorded so far (actions.csv), as rows of numbers.
    pub fn actions(&self) -> Vec<Vec<f64>> {
        read_csv(&self.dir.join("actions.csv"))
    }
}

/// Numeric CSV rows (header skipped; unparsable cells become NaN; a torn last line is skipped).
pub fn read_csv(path: &Path) -> Vec<Vec<f64>> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Vec::new();
    };
    // Only whole lines: the writer may be mid-line (a cut "0.8" would still parse, as 0).
    let whole = &text[..text.rfind('\n').map_or(0, |i| i + 1)];
    let lines: Vec<&str> = whole.lines().skip(1).collect();
    let width = text.lines().next().map_or(0, |h| h.split(',').count());
    lines
        .iter()
        .map(|l| {
            l.split(',')
                .map(|c| c.parse::<f64>().unwrap_or(f64::NAN))
                .collect::<Vec<_>>()
        })
        .filter(|r| r.len() == width)
        .collect()
}
