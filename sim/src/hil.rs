//! The sim's MAVLink HIL server over UDP: one control period (`physics_hz / control_hz` physics
//! steps, 5 at 240/48 Hz) per exchange. Wire convention in `hilmsg` (shared with the autopilot).
//!
//! Lockstep (default): the world advances only when the autopilot answers the current sample with a
//! HIL_ACTUATOR_CONTROLS carrying that sample's `time_usec`; until then the same sample is resent
//! every `resend` without advancing, so a slow or restarting autopilot never loses simulated time.
//! Real time (`--realtime`): the world advances on the wall clock with the latest motor command
//! held, and `--loss`/`--latency` inject faults on both directions of the link.
//!
//! The peer is whoever last sent a valid HEARTBEAT as the autopilot (system 1, component 1); other
//! traffic and every malformed datagram is counted and dropped.

use crate::hilmsg::{self, Truth};
use crate::link::{Counters, Decoder, Encoder, MAX_DATAGRAM};
use crate::World;
use mavlink::dialects::common::MavMessage;
use nalgebra::Vector3;
use std::collections::VecDeque;
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How the server runs.
#[derive(Clone, Debug)]
pub struct HilConfig {
    pub listen: SocketAddr,
    pub realtime: bool,
    /// Probability of dropping each datagram, each way (real-time mode).
    pub loss: f64,
    /// One-way delay added to each datagram, each way (real-time mode).
    pub latency: Duration,
    pub seed: u64,
    /// Control rate [Hz]; the physics rate must be a whole multiple.
    pub control_hz: f64,
    /// Lockstep: resend the pending sample after this long without an answer.
    pub resend: Duration,
    /// Report dropped-datagram counts on stderr at most this often.
    pub report_every: Duration,
    /// Control periods per RL step, for step-indexed wind schedules (`RL_STEP_S` of control).
    pub periods_per_rl_step: u64,
}

/// How long an RL step lasts for the sim's step-indexed wind schedules [s]: the paper's 2 s
/// closed-loop action (the sim cannot see where the autopilot's actions begin).
pub const RL_STEP_S: f64 = 2.0;

impl HilConfig {
    pub fn new(listen: SocketAddr) -> Self {
        HilConfig {
            listen,
            realtime: false,
            loss: 0.0,
            latency: Duration::ZERO,
            seed: 0,
            control_hz: 48.0,
            resend: Duration::from_millis(250),
            report_every: Duration::from_secs(2),
            periods_per_rl_step: 96,
        }
    }
}

/// What the server did, for its exit report and tests.
#[derive(Clone, Copy, Debug, Default)]
pub struct HilStats {
    pub control_periods: u64,
    pub samples_sent: u64,
    pub counters: Counters,
    pub lost_out: u64,
    pub lost_in: u64,
}

/// splitmix64: a tiny deterministic generator for the loss injection (no dependency needed).
struct Rng(u64);

impl Rng {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// What the autopilot asked for, held until its next answer.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Command {
    rpm: [f64; 4],
    /// No applied force at all this period, the wind included (`hilmsg::is_force_free`).
    force_free: bool,
}

/// The HIL server around one world.
pub struct HilServer {
    cfg: HilConfig,
    socket: UdpSocket,
    pub world: World,
    steps_per_control: u32,
    full_scale: f64,
    decoder: Decoder,
    encoder: Encoder,
    peer: Option<SocketAddr>,
    command: Command,
    prev_vel: Vector3<f64>,
    rng: Rng,
    out_queue: VecDeque<(Instant, Vec<u8>)>,
    in_queue: VecDeque<(Instant, Command)>,
    pub stats: HilStats,
    last_report: Instant,
    reported_drops: u64,
    timeout_set: Option<Duration>,
    /// The wind-parameter endpoint, served between HIL datagrams (`sim --gcs-listen`).
    pub gcs: Option<crate::gcs::SimGcs>,
}

impl HilServer {
    /// Bind the socket; fails if the address is taken or not local.
    pub fn bind(cfg: HilConfig, world: World) -> std::io::Result<Self> {
        let socket = UdpSocket::bind(cfg.listen)?;
        let ratio = world.params.physics_hz / cfg.control_hz;
        if (ratio - ratio.round()).abs() > 1e-9 || ratio < 1.0 {
            return Err(std::io::Error::new(
                ErrorKind::InvalidInput,
                "physics rate must be a whole multiple of the control rate",
            ));
        }
        let full_scale = hilmsg::full_scale_rpm(
            world.params.thrust2weight,
            world.params.mass,
            world.params.g,
            world.params.kf,
        );
        let rng = Rng(cfg.seed ^ 0x5eed);
        Ok(HilServer {
            socket,
            steps_per_control: ratio.round() as u32,
            full_scale,
            decoder: Decoder::new(false, None),
            encoder: Encoder::new(hilmsg::AUTOPILOT_SYSID, hilmsg::SIM_COMPID, None),
            peer: None,
            command: Command::default(),
            prev_vel: world.state.vel,
            rng,
            out_queue: VecDeque::new(),
            in_queue: VecDeque::new(),
            stats: HilStats::default(),
            // The first drop is reported at once.
            last_report: Instant::now()
                .checked_sub(cfg.report_every)
                .unwrap_or_else(Instant::now),
            reported_drops: 0,
            timeout_set: None,
            gcs: None,
            world,
            cfg,
        })
    }

    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    fn time_usec(&self) -> u64 {
        (self.world.time() * 1e6).round() as u64
    }

    fn period(&self) -> f64 {
        self.steps_per_control as f64 * self.world.params.dt()
    }

    /// Encode the current sample (ODOMETRY + HIL_SENSOR in one datagram).
    fn sample(&mut self) -> Vec<u8> {
        let s = &self.world.state;
        let g = Vector3::new(0.0, 0.0, -self.world.params.g);
        let accel = (s.vel - self.prev_vel) / self.period();
        let truth = Truth {
            time_usec: self.time_usec(),
            pos: s.pos,
            att: s.att,
            vel: s.vel,
            body_rates: s.body_rates,
            specific_force: s.att.inverse() * (accel - g),
        };
        let mut out = Vec::with_capacity(400);
        for m in hilmsg::sensor_messages(&truth) {
            self.encoder.encode(&m, &mut out);
        }
        out
    }

    /// One control period with the motors at the commanded speeds (or no force at all).
    fn advance(&mut self) {
        self.prev_vel = self.world.state.vel;
        for _ in 0..self.steps_per_control {
            if self.command.force_free {
                self.world.step_force_free();
            } else {
                self.world.step(&self.command.rpm);
            }
        }
        self.stats.control_periods += 1;
        // The sim cannot see RL steps; step-indexed schedules advance with simulated time.
        self.world.rl_step = self.stats.control_periods / self.cfg.periods_per_rl_step.max(1);
    }

    fn send_now(&mut self, data: &[u8]) {
        if let Some(peer) = self.peer {
            // A vanished peer (ICMP unreachable) is the autopilot's problem; keep serving.
            let _ = self.socket.send_to(data, peer);
            self.stats.samples_sent += 1;
        }
    }

    /// Send through the fault injector (real time) or straight away (lockstep).
    fn send_sample(&mut self) {
        let data = self.sample();
        if !self.cfg.realtime {
            self.send_now(&data);
            return;
        }
        if self.cfg.loss > 0.0 && self.rng.next_f64() < self.cfg.loss {
            self.stats.lost_out += 1;
            return;
        }
        if self.cfg.latency.is_zero() {
            self.send_now(&data);
        } else {
            self.out_queue
                .push_back((Instant::now() + self.cfg.latency, data));
        }
    }

    fn set_timeout(&mut self, d: Duration) {
        // A zero timeout means "block forever" to the OS; never ask for that.
        let d = d.max(Duration::from_micros(100));
        if self.timeout_set != Some(d) {
            let _ = self.socket.set_read_timeout(Some(d));
            self.timeout_set = Some(d);
        }
    }

    /// Wait up to `timeout` for one datagram and return the motor command it carries, if it is a
    /// valid one from the peer. Heartbeats latch the peer.
    fn receive(&mut self, timeout: Duration, buf: &mut [u8]) -> Option<(u64, Command)> {
        self.serve_gcs();
        self.set_timeout(timeout);
        let (n, src) = match self.socket.recv_from(buf) {
            Ok(x) => x,
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                return None
            }
            Err(_) => {
                // e.g. ECONNREFUSED from an earlier send to a dead peer: not data, but do not spin.
                std::thread::sleep(Duration::from_millis(1));
                return None;
            }
        };
        self.report_drops();
        let frames = self.decoder.decode(&buf[..n]).ok()?;
        if self.cfg.realtime && self.cfg.loss > 0.0 && self.rng.next_f64() < self.cfg.loss {
            self.stats.lost_in += 1;
            return None;
        }
        let mut command = None;
        for f in frames {
            if f.header.system_id != hilmsg::AUTOPILOT_SYSID as u32
                || f.header.component_id != hilmsg::AUTOPILOT_COMPID
            {
                continue;
            }
            match f.message {
                Some(MavMessage::HEARTBEAT(_)) if self.peer != Some(src) => {
                    eprintln!("sim: autopilot at {src}");
                    self.peer = Some(src);
                    if !self.cfg.realtime {
                        // A new (or restarted) autopilot gets the pending sample at once.
                        let data = self.sample();
                        self.send_now(&data);
                    }
                }
                Some(MavMessage::HIL_ACTUATOR_CONTROLS(a)) if self.peer == Some(src) => {
                    command = Some((
                        a.time_usec,
                        Command {
                            rpm: hilmsg::rpm_from_controls(&a.controls, self.full_scale),
                            force_free: hilmsg::is_force_free(&a.controls),
                        },
                    ));
                }
                _ => {}
            }
        }
        command
    }

    /// A ground station's wind set replaces the wind with that constant force from now on.
    fn serve_gcs(&mut self) {
        let Some(g) = &mut self.gcs else { return };
        if let Some(w) = g.service(self.world.wind_force()) {
            eprintln!(
                "sim: wind set by a ground station: ({:.3}, {:.3}, {:.3}) N",
                w.x, w.y, w.z
            );
            self.world.wind = crate::Wind::Constant(w);
        }
    }

    fn report_drops(&mut self) {
        let d = self.decoder.counters.dropped();
        if d != self.reported_drops && self.last_report.elapsed() >= self.cfg.report_every {
            eprintln!("sim: HIL {}", self.decoder.counters.summary());
            self.reported_drops = d;
            self.last_report = Instant::now();
        }
    }

    /// Serve until `stop` is set (or forever).
    pub fn run(&mut self, stop: &AtomicBool) -> HilStats {
        let mut buf = vec![0u8; MAX_DATAGRAM + 1];
        if self.cfg.realtime {
            self.run_realtime(stop, &mut buf);
        } else {
            self.run_lockstep(stop, &mut buf);
        }
        self.stats.counters = self.decoder.counters;
        self.stats
    }

    fn run_lockstep(&mut self, stop: &AtomicBool, buf: &mut [u8]) {
        let mut last_sent = Instant::now();
        while !stop.load(Ordering::Relaxed) {
            let wait = self.cfg.resend.saturating_sub(last_sent.elapsed());
            match self.receive(wait, buf) {
                Some((t, command)) if t == self.time_usec() => {
                    self.command = command;
                    self.advance();
                    let data = self.sample();
                    self.send_now(&data);
                    last_sent = Instant::now();
                }
                // A stale answer (a duplicate for a sample already advanced past): ignore.
                Some(_) => {}
                None => {
                    if last_sent.elapsed() >= self.cfg.resend {
                        // Freewheel: the same sample again, time does not move.
                        let data = self.sample();
                        self.send_now(&data);
                        last_sent = Instant::now();
                    }
                }
            }
            self.stats.counters = self.decoder.counters;
        }
    }

    fn run_realtime(&mut self, stop: &AtomicBool, buf: &mut [u8]) {
        let period = Duration::from_secs_f64(self.period());
        let mut next = Instant::now() + period;
        while !stop.load(Ordering::Relaxed) {
            let now = Instant::now();
            while self.out_queue.front().is_some_and(|(t, _)| *t <= now) {
                if let Some((_, d)) = self.out_queue.pop_front() {
                    self.send_now(&d);
                }
            }
            while self.in_queue.front().is_some_and(|(t, _)| *t <= now) {
                if let Some((_, command)) = self.in_queue.pop_front() {
                    self.command = command;
                }
            }
            if now >= next {
                self.advance();
                self.send_sample();
                next += period;
                if next < now {
                    // Fell behind (suspended, overloaded): do not try to catch up in a burst.
                    next = now + period;
                }
                continue;
            }
            let mut wake = next;
            for t in self
                .out_queue
                .front()
                .map(|x| x.0)
                .into_iter()
                .chain(self.in_queue.front().map(|x| x.0))
            {
                wake = wake.min(t);
            }
            if let Some((_, command)) = self.receive(wake.saturating_duration_since(now), buf) {
                if self.cfg.latency.is_zero() {
                    self.command = command;
                } else {
                    self.in_queue
                        .push_back((Instant::now() + self.cfg.latency, command));
                }
            }
            self.stats.counters = self.decoder.counters;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Params, Wind};
    use mavlink::dialects::common::*;
    use std::sync::Arc;

    fn sample_time(sock: &UdpSocket, dec: &mut Decoder) -> Option<u64> {
        let mut buf = [0u8; 4096];
        let (n, _) = sock.recv_from(&mut buf).ok()?;
        dec.decode(&buf[..n])
            .ok()?
            .into_iter()
            .find_map(|f| match f.message {
                Some(MavMessage::HIL_SENSOR(s)) => Some(s.time_usec),
                _ => None,
            })
    }

    #[test]
    fn lockstep_advances_only_on_a_fresh_answer_and_counts_garbage() {
        let mut cfg = HilConfig::new("127.0.0.1:0".parse().unwrap());
        cfg.resend = Duration::from_millis(40);
        let world = World::new(Params::cf2x(), Vector3::new(2.0, 0.0, 0.0), Wind::Calm);
        let mut server = HilServer::bind(cfg, world).unwrap();
        let addr = server.local_addr().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let handle = std::thread::spawn(move || server.run(&flag));

        let ap = UdpSocket::bind("127.0.0.1:0").unwrap();
        ap.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        let mut enc = Encoder::new(1, 1, None);
        let mut dec = Decoder::new(false, None);
        let send = |enc: &mut Encoder, m: MavMessage| {
            let mut out = Vec::new();
            enc.encode(&m, &mut out);
            ap.send_to(&out, addr).unwrap();
        };
        let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_GENERIC,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        });
        send(&mut enc, hb);
        assert_eq!(
            sample_time(&ap, &mut dec),
            Some(0),
            "the first sample at t = 0"
        );
        // Unanswered: the same sample comes again, time does not move.
        assert_eq!(sample_time(&ap, &mut dec), Some(0));
        let answer = |t: u64| hilmsg::actuator_message(t, &[0.0; 4], 21_702.6, false);
        send(&mut enc, answer(0));
        let mut next = sample_time(&ap, &mut dec);
        while next == Some(0) {
            next = sample_time(&ap, &mut dec);
        }
        assert_eq!(next, Some(20_833), "one control period = 5 steps at 240 Hz");
        // A stale answer (for t = 0) does not advance; garbage is counted.
        send(&mut enc, answer(0));
        ap.send_to(b"not mavlink", addr).unwrap();
        assert_eq!(sample_time(&ap, &mut dec), Some(20_833));
        stop.store(true, Ordering::Relaxed);
        let stats = handle.join().unwrap();
        assert_eq!(stats.control_periods, 1);
        assert_eq!(stats.counters.garbage, 1);
    }
}
