//! One Rust ground station for marq: the MAVLink 2 client that `sil --demo`, `sil bench` and the
//! end-to-end tests fly the autopilot with. Heartbeats, commands with their COMMAND_ACK (retried;
//! an ack addressed to another station is not ours and is set aside, as MAVSDK does),
//! goals in marq's ENU frame, parameters with their echo, STATUSTEXT reassembled from MAVLink 2
//! chunks, and waits that end early when a supervisor says the vehicle died.

use mavlink::dialects::common::*;
use nalgebra::Vector3;
use std::collections::VecDeque;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};
use wire::link::{Decoder, Encoder};

/// A ground station: MAVLink 2 as system 255 / component 190 (or another identity), heartbeats
/// twice a second while it waits, an inbox of what the autopilot said and not yet waited past, and
/// a history of all of it.
pub struct Station {
    pub socket: UdpSocket,
    pub autopilot: Option<SocketAddr>,
    /// This station's (system, component).
    pub id: (u8, u8),
    /// COMMAND_ACKs addressed to another station, set aside: (command, result, target).
    pub foreign_acks: Vec<(u16, u8, (u8, u8))>,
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
    /// Every message received, with its arrival time (capped at the most recent 100 000).
    pub history: Vec<(Instant, MavMessage)>,
    /// Print each whole STATUSTEXT as it arrives, as `  autopilot: TEXT`.
    pub echo: bool,
    /// Asked before every receive: `Some(why)` ends every wait at once (a supervisor that sees
    /// the vehicle's processes die), and `dead` keeps the reason.
    pub watch: Option<Box<dyn FnMut() -> Option<String> + Send>>,
    pub dead: Option<String>,
}

impl Station {
    pub fn new(socket: UdpSocket, key: Option<[u8; 32]>) -> Station {
        Station::with_id(socket, key, (255, 190))
    }

    /// A station speaking as `id` (system, component): two stations on one link need two.
    pub fn with_id(socket: UdpSocket, key: Option<[u8; 32]>, id: (u8, u8)) -> Station {
        socket
            .set_read_timeout(Some(Duration::from_millis(20)))
            .expect("read timeout");
        Station {
            socket,
            autopilot: None,
            id,
            foreign_acks: Vec::new(),
            enc: Encoder::new(id.0, id.1, key),
            dec: Decoder::new(false, key),
            inbox: VecDeque::new(),
            last_heartbeat: None,
            heartbeats: true,
            statustexts: Vec::new(),
            chunks: Default::default(),
            raw_acks: Vec::new(),
            history: Vec::new(),
            echo: false,
            watch: None,
            dead: None,
        }
    }

    /// A station on a fresh loopback socket.
    pub fn bind_loopback(key: Option<[u8; 32]>) -> std::io::Result<Station> {
        Ok(Station::new(UdpSocket::bind("127.0.0.1:0")?, key))
    }

    /// The station's own address (where the autopilot's `--gcs udpout:` should point).
    pub fn addr(&self) -> SocketAddr {
        self.socket
            .local_addr()
            .unwrap_or_else(|_| SocketAddr::from(([127, 0, 0, 1], 0)))
    }

    /// `why`, unless the watch has seen the vehicle die, whose reason says more.
    pub fn failure(&self, why: impl Into<String>) -> String {
        self.dead.clone().unwrap_or_else(|| why.into())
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

    /// Receive for up to 20 ms, appending to the inbox and the history.
    pub fn pump(&mut self) {
        if self.dead.is_none() {
            if let Some(w) = &mut self.watch {
                self.dead = w();
            }
        }
        self.heartbeat();
        let mut buf = [0u8; 4096];
        while let Ok((n, src)) = self.socket.recv_from(&mut buf) {
            if let Ok(frames) = self.dec.decode(&buf[..n]) {
                for f in frames {
                    if f.header.system_id == 1 && f.header.component_id == 1 {
                        self.autopilot = Some(src);
                    }
                    if f.msgid == 77 {
                        // The extension bytes the dialect's struct drops: whom the ack is for
                        // (MAVLink 2 trims trailing zeros: a missing byte is 0, "anyone").
                        let byte = |i: usize| f.payload.get(i).copied().unwrap_or(0);
                        let cmd = u16::from_le_bytes([byte(0), byte(1)]);
                        let to = (byte(8), byte(9));
                        if to.0 != 0 && (to.0 != self.id.0 || (to.1 != 0 && to.1 != self.id.1)) {
                            self.foreign_acks.push((cmd, byte(2), to));
                            continue;
                        }
                        if f.message.is_none() {
                            self.raw_acks.push((cmd, byte(2)));
                        }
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
                        self.history.push((Instant::now(), m.clone()));
                        self.inbox.push_back(m);
                    }
                }
            }
            if self.inbox.len() > 100_000 {
                self.inbox.drain(..50_000);
            }
            if self.history.len() > 100_000 {
                self.history.drain(..50_000);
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
            if Instant::now() >= end || self.dead.is_some() {
                return None;
            }
            self.pump();
        }
    }

    /// Wait for the autopilot's first heartbeat after it has found the sim (no longer BOOT).
    pub fn ready(&mut self, timeout: Duration) -> Result<HEARTBEAT_DATA, String> {
        let ready = |m: &MavMessage| matches!(m, MavMessage::HEARTBEAT(h) if h.system_status != MavState::MAV_STATE_BOOT);
        match self.wait_for(timeout, ready) {
            Some(MavMessage::HEARTBEAT(h)) => Ok(h),
            _ => Err(self.failure(format!(
                "no heartbeat from the autopilot within {timeout:?}"
            ))),
        }
    }

    /// `ready`, for tests: panics with the reason.
    pub fn connect(&mut self, timeout: Duration) -> HEARTBEAT_DATA {
        self.ready(timeout).unwrap_or_else(|e| panic!("{e}"))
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

    /// Arm, switch to GUIDED (custom mode 4) and send the goal: the planner lifts off toward it.
    pub fn fly_to(&mut self, goal: Vector3<f64>) -> Result<(), String> {
        for (what, result) in [("arming", self.arm()), ("GUIDED", self.set_mode(4))] {
            match result {
                Some(MavResult::MAV_RESULT_ACCEPTED) => {}
                Some(r) => return Err(format!("{what} refused: {r:?}")),
                None => return Err(self.failure(format!("{what}: no COMMAND_ACK"))),
            }
        }
        self.goal(goal);
        Ok(())
    }

    /// A position goal in marq's frame (ENU), sent as SET_POSITION_TARGET_LOCAL_NED.
    pub fn goal(&mut self, enu: Vector3<f64>) {
        let ned = wire::frames::enu_to_ned(&enu);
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

    /// PARAM_SET to the autopilot, returning the echoed value.
    pub fn param_set(&mut self, name: &str, value: f32) -> Option<f32> {
        self.param_set_to(name, value, (1, 1))
    }

    /// PARAM_SET to `target` (system, component; the sim's wind endpoint is 1/200), returning
    /// the echoed value.
    pub fn param_set_to(&mut self, name: &str, value: f32, target: (u8, u8)) -> Option<f32> {
        for _ in 0..3 {
            self.send(&MavMessage::PARAM_SET(PARAM_SET_DATA {
                param_value: value,
                target_system: target.0,
                target_component: target.1,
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
                let enu =
                    wire::frames::ned_to_enu(&Vector3::new(p.x as f64, p.y as f64, p.z as f64));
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
        let whole = if id == 0 {
            Some(text)
        } else {
            let last = text.len() < 50;
            let parts = self.chunks.entry(id).or_default();
            parts.push((seq, text));
            last.then(|| {
                let mut parts = self.chunks.remove(&id).unwrap_or_default();
                parts.sort();
                parts.into_iter().map(|p| p.1).collect::<String>()
            })
        };
        if let Some(t) = whole {
            if self.echo {
                println!("  autopilot: {t}");
            }
            self.statustexts.push(t);
        }
    }

    /// Wait for a (whole) STATUSTEXT containing `needle`.
    pub fn wait_text(&mut self, timeout: Duration, needle: &str) -> Option<String> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(t) = self.statustexts.iter().find(|t| t.contains(needle)) {
                return Some(t.clone());
            }
            if Instant::now() >= deadline || self.dead.is_some() {
                return None;
            }
            self.pump();
        }
    }

    /// Receive for `d` without waiting for anything in particular.
    pub fn idle(&mut self, d: Duration) {
        let end = Instant::now() + d;
        while Instant::now() < end && self.dead.is_none() {
            self.pump();
        }
    }

    /// The simulation clock of the latest LOCAL_POSITION_NED [ms] (telemetry carries it).
    pub fn sim_ms(&self) -> Option<u32> {
        self.history.iter().rev().find_map(|(_, m)| match m {
            MavMessage::LOCAL_POSITION_NED(p) => Some(p.time_boot_ms),
            _ => None,
        })
    }
}

/// Is the vehicle armed according to a heartbeat.
pub fn armed(h: &HEARTBEAT_DATA) -> bool {
    h.base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
}
