//! End-to-end test harness for marq: starts the real `sim` and `autopilot` binaries on free
//! loopback ports and speaks MAVLink to them as a ground station would. The tests live in
//! `tests/tests/*.rs`.
//!
//! Finding the binaries: `env!("CARGO_BIN_EXE_…")` only exists for a package's own binaries, and
//! `sim`/`autopilot` belong to other workspace members, so the harness looks next to the test
//! executable (`target/<profile>/deps/..` = `target/<profile>/`) and, once per test binary, runs
//! `$CARGO build --bins -p sim -p autopilot` in the same profile first, so a fresh clone's
//! `cargo test --workspace --release` tests the current sources. Every child gets `--die-with-parent`
//! and a piped stdin, so a test that dies (even killed) leaves no processes behind; every wait is
//! bounded.

use autopilot::link::{Decoder, Encoder};
use mavlink::dialects::common::*;
use nalgebra::Vector3;
use std::collections::VecDeque;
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
        cmd.args(["build", "--bins", "-p", "sim", "-p", "autopilot"]);
        if release {
            cmd.arg("--release");
        }
        cmd.current_dir(env!("CARGO_MANIFEST_DIR"));
        cmd.stdout(Stdio::null());
        let status = cmd.status().expect("running cargo build for the binaries");
        assert!(status.success(), "building sim and autopilot failed");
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

/// A ground station: MAVLink 2 as system 255 / component 190, heartbeats once a second while it
/// waits, and an inbox of everything the autopilot said.
pub struct Gcs {
    pub socket: UdpSocket,
    pub autopilot: Option<SocketAddr>,
    enc: Encoder,
    dec: Decoder,
    pub inbox: VecDeque<MavMessage>,
    last_heartbeat: Option<Instant>,
    /// Send heartbeats while waiting (turn off to trigger the GCS-loss failsafe).
    pub heartbeats: bool,
    /// Whole STATUSTEXTs (MAVLink 2 chunks reassembled, as ground stations do).
    pub statustexts: Vec<String>,
    /// Chunks of long STATUSTEXTs by id, until the last one comes: (chunk_seq, text).
    chunks: std::collections::HashMap<u16, Vec<(u8, String)>>,
    /// COMMAND_ACKs whose command id the dialect cannot name: (command, result).
    pub raw_acks: Vec<(u16, u8)>,
}

impl Gcs {
    pub fn new(socket: UdpSocket, key: Option<[u8; 32]>) -> Gcs {
        socket
            .set_read_timeout(Some(Duration::from_millis(20)))
            .expect("read timeout");
        Gcs {
            socket,
            autopilot: None,
            enc: Encoder::new(255, 190, key),
            dec: Decoder::new(false, key),
            inbox: VecDeque::new(),
            last_heartbeat: None,
            heartbeats: true,
            statustexts: Vec::new(),
            chunks: Default::default(),
            raw_acks: Vec::new(),
        }
    }

    /// Send one message to the autopilot (once its address is known).
    pub fn send(&mut self, msg: &MavMessage) {
        let mut out = Vec::new();
        self.enc.encode(msg, &mut out);
        self.send_bytes(&out);
    }

    pub fn send_bytes(&mut self, bytes: &[u8]) {
        if let Some(a) = self.autopilot {
            let _ = self.socket.send_to(bytes, a);
        }
    }

    fn heartbeat(&mut self) {
        if !self.heartbeats
            || self
                .last_heartbeat
                .is_some_and(|t| t.elapsed() < Duration::from_millis(500))
        {
            return;
        }
        self.last_heartbeat = Some(Instant::now());
        self.send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_GCS,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        }));
    }

    /// Receive for up to 20 ms, appending to the inbox.
    pub fn pump(&mut self) {
        self.heartbeat();
        let mut buf = [0u8; 4096];
        while let Ok((n, src)) = self.socket.recv_from(&mut buf) {
            if let Ok(frames) = self.dec.decode(&buf[..n]) {
                for f in frames {
                    if f.header.system_id == 1 && f.header.component_id == 1 {
                        self.autopilot = Some(src);
                    }
                    if f.msgid == 77 && f.message.is_none() && f.payload.len() >= 3 {
                        let cmd = u16::from_le_bytes([f.payload[0], f.payload[1]]);
                        self.raw_acks.push((cmd, f.payload[2]));
                    }
                    if let Some(m) = f.message {
                        if let MavMessage::STATUSTEXT(t) = &m {
                            let text = t.text.to_str().unwrap_or("").to_string();
                            // The id/chunk_seq extensions, which the dialect's struct drops
                            // (MAVLink 2 trims trailing zero bytes: a missing byte is 0).
                            let byte = |i: usize| f.payload.get(i).copied().unwrap_or(0);
                            let id = u16::from_le_bytes([byte(51), byte(52)]);
                            self.statustext(id, byte(53), text);
                        }
                        self.inbox.push_back(m);
                    }
                }
            }
            if self.inbox.len() > 100_000 {
                self.inbox.drain(..50_000);
            }
        }
    }

    /// Wait up to `timeout` for a message satisfying `pred` (removing everything up to it).
    pub fn wait_for<F: FnMut(&MavMessage) -> bool>(
        &mut self,
        timeout: Duration,
        mut pred: F,
    ) -> Option<MavMessage> {
        let end = Instant::now() + timeout;
        loop {
            while let Some(m) = self.inbox.pop_front() {
                if pred(&m) {
                    return Some(m);
                }
            }
            if Instant::now() >= end {
                return None;
            }
            self.pump();
        }
    }

    /// Wait for the autopilot's first heartbeat after it has found the sim (no longer BOOT).
    pub fn connect(&mut self, timeout: Duration) -> HEARTBEAT_DATA {
        let ready = |m: &MavMessage| matches!(m, MavMessage::HEARTBEAT(h) if h.system_status != MavState::MAV_STATE_BOOT);
        match self.wait_for(timeout, ready) {
            Some(MavMessage::HEARTBEAT(h)) => h,
            _ => panic!("no heartbeat from the autopilot within {timeout:?}"),
        }
    }

    /// Latest heartbeat (waits for the next one).
    pub fn next_heartbeat(&mut self, timeout: Duration) -> Option<HEARTBEAT_DATA> {
        match self.wait_for(timeout, |m| matches!(m, MavMessage::HEARTBEAT(_))) {
            Some(MavMessage::HEARTBEAT(h)) => Some(h),
            _ => None,
        }
    }

    /// COMMAND_LONG, retried until its COMMAND_ACK arrives; returns the result.
    pub fn command(&mut self, command: MavCmd, p: [f32; 7], target: u8) -> Option<MavResult> {
        for attempt in 0..5u8 {
            self.send(&MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                param1: p[0],
                param2: p[1],
                param3: p[2],
                param4: p[3],
                param5: p[4],
                param6: p[5],
                param7: p[6],
                command,
                target_system: target,
                target_component: 0,
                confirmation: attempt,
            }));
            let ack = self.wait_for(
                Duration::from_millis(1500),
                |m| matches!(m, MavMessage::COMMAND_ACK(a) if a.command == command),
            );
            if let Some(MavMessage::COMMAND_ACK(a)) = ack {
                return Some(a.result);
            }
        }
        None
    }

    pub fn arm(&mut self) -> Option<MavResult> {
        self.command(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            1,
        )
    }

    pub fn set_mode(&mut self, custom: u32) -> Option<MavResult> {
        self.command(
            MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, custom as f32, 0.0, 0.0, 0.0, 0.0, 0.0],
            1,
        )
    }

    pub fn takeoff(&mut self, alt: f32) -> Option<MavResult> {
        self.command(
            MavCmd::MAV_CMD_NAV_TAKEOFF,
            [0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0, alt],
            1,
        )
    }

    /// A position goal in marq's frame (ENU), sent as SET_POSITION_TARGET_LOCAL_NED.
    pub fn goal(&mut self, enu: Vector3<f64>) {
        let ned = autopilot::frames::enu_to_ned(&enu);
        self.setpoint(ned.x as f32, ned.y as f32, ned.z as f32, 3576, 1);
    }

    pub fn setpoint(&mut self, x: f32, y: f32, z: f32, mask: u16, target: u8) {
        self.send(&MavMessage::SET_POSITION_TARGET_LOCAL_NED(
            SET_POSITION_TARGET_LOCAL_NED_DATA {
                time_boot_ms: 0,
                x,
                y,
                z,
                vx: 0.0,
                vy: 0.0,
                vz: 0.0,
                afx: 0.0,
                afy: 0.0,
                afz: 0.0,
                yaw: 0.0,
                yaw_rate: 0.0,
                type_mask: PositionTargetTypemask::from_bits_truncate(mask),
                target_system: target,
                target_component: 1,
                coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            },
        ));
    }

    /// PARAM_SET, returning the echoed value.
    pub fn param_set(&mut self, name: &str, value: f32) -> Option<f32> {
        for _ in 0..3 {
            self.send(&MavMessage::PARAM_SET(PARAM_SET_DATA {
                param_value: value,
                target_system: 1,
                target_component: 1,
                param_id: name.into(),
                param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
            }));
            let echo = self.wait_for(Duration::from_millis(1500), |m| {
                matches!(m, MavMessage::PARAM_VALUE(v) if v.param_id.to_str().unwrap_or("") == name)
            });
            if let Some(MavMessage::PARAM_VALUE(v)) = echo {
                return Some(v.param_value);
            }
        }
        None
    }

    /// Wait until LOCAL_POSITION_NED (converted to ENU) satisfies `pred`; returns that position.
    pub fn wait_position<F: FnMut(&Vector3<f64>) -> bool>(
        &mut self,
        timeout: Duration,
        mut pred: F,
    ) -> Option<Vector3<f64>> {
        let mut found = None;
        self.wait_for(timeout, |m| {
            if let MavMessage::LOCAL_POSITION_NED(p) = m {
                let enu = autopilot::frames::ned_to_enu(&Vector3::new(
                    p.x as f64, p.y as f64, p.z as f64,
                ));
                if pred(&enu) {
                    found = Some(enu);
                    return true;
                }
            }
            false
        })?;
        found
    }

    /// Wait until a heartbeat satisfies `pred`.
    pub fn wait_heartbeat<F: FnMut(&HEARTBEAT_DATA) -> bool>(
        &mut self,
        timeout: Duration,
        mut pred: F,
    ) -> Option<HEARTBEAT_DATA> {
        match self.wait_for(
            timeout,
            |m| matches!(m, MavMessage::HEARTBEAT(h) if pred(h)),
        ) {
            Some(MavMessage::HEARTBEAT(h)) => Some(h),
            _ => None,
        }
    }

    fn statustext(&mut self, id: u16, seq: u8, text: String) {
        if id == 0 {
            self.statustexts.push(text);
            return;
        }
        let last = text.len() < 50;
        let parts = self.chunks.entry(id).or_default();
        parts.push((seq, text));
        if last {
            let mut parts = self.chunks.remove(&id).unwrap_or_default();
            parts.sort();
            self.statustexts
                .push(parts.into_iter().map(|p| p.1).collect::<String>());
        }
    }

    /// Wait for a (whole) STATUSTEXT containing `needle`.
    pub fn wait_text(&mut self, timeout: Duration, needle: &str) -> Option<String> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(t) = self.statustexts.iter().find(|t| t.contains(needle)) {
                return Some(t.clone());
            }
            if Instant::now() >= deadline {
                return None;
            }
            self.pump();
        }
    }
}

/// Is the vehicle armed according to a heartbeat.
pub fn armed(h: &HEARTBEAT_DATA) -> bool {
    h.base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
}
