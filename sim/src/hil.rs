//! The sim's MAVLink HIL server over UDP: one control period (`physics_hz / control_hz` physics
//! steps, 5 at 240/48 Hz) per exchange. Wire convention in `hilmsg` (shared with the autopilot).
//!
//! Lockstep (default): the world advances only when the autopilot answers the current sample with a
//! HIL_ACTUATOR_CONTROLS carrying that sample's `time_usec`; until then the same sample is resent
//! every `resend` without advancing, so a slow or restarting autopilot never loses simulated time.
//! Real time (`--realtime`): the world advances on the wall clock with the latest motor command
//! held, paced by absolute deadlines (`pace`: periods a late wake-up missed are flown at once, each
//! sample still sent, so the vehicle clock keeps the wall clock's on a busy machine), with a line on
//! stderr every ten seconds giving the real-time factor achieved and a warning when the sim falls
//! behind; `--loss`/`--latency` inject faults on both directions of the link. A motor watchdog
//! stops the motors when no actuator command has come for `motor_timeout_s` of vehicle time (a
//! Crazyflie's commander watchdog cuts the motors when its setpoints stop), so a dead autopilot
//! leaves a vehicle on the ground, not one hovering on its last command.
//!
//! The peer is the first sender of a valid HEARTBEAT as the autopilot (system 1, component 1), and
//! it keeps the link while it talks: another one takes over only after the peer has been silent
//! for `peer_silence` (a restarted autopilot), so a stray socket claiming to be 1/1 cannot seize the
//! motors. Other traffic and every malformed datagram is counted and dropped.

use crate::hilmsg::{self, Truth};
use crate::link::{Counters, Decoder, Encoder, MAX_DATAGRAM};
use crate::pace::{Due, Pacer, Window};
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
    /// Real time: stop the motors after this long without an actuator command [s of vehicle time].
    pub motor_timeout_s: f64,
    /// Another autopilot may take the link over once the peer has been silent this long (wall).
    pub peer_silence: Duration,
    /// Real time: report the real-time factor this often (wall).
    pub rate_report_every: Duration,
}

/// How long an RL step lasts for the sim's step-indexed wind schedules [s]: the paper's 2 s
/// closed-loop action (the sim cannot see where the autopilot's actions begin).
pub const RL_STEP_S: f64 = 2.0;

/// The motor watchdog's timeout [s of vehicle time]: well inside the half second a dead autopilot
/// may leave its motors running, and far beyond a lost datagram or two at 240 Hz.
pub const MOTOR_TIMEOUT_S: f64 = 0.3;

/// Real time: a backlog up to this long is flown at once; a longer one (a suspended process) is
/// given up [s].
const MAX_BEHIND_S: f64 = 1.0;

/// Real time: lateness that is worth a warning rather than only the periodic count [s].
const WARN_LATE_S: f64 = 0.05;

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
            motor_timeout_s: MOTOR_TIMEOUT_S,
            peer_silence: Duration::from_secs(1),
            rate_report_every: Duration::from_secs(10),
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
    /// HEARTBEATs as the autopilot from a socket other than the live peer, ignored.
    pub foreign_heartbeats: u64,
    /// Times the motor watchdog stopped the motors.
    pub motor_stops: u64,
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
    /// When the peer was last heard (wall).
    peer_heard: Instant,
    command: Command,
    /// Vehicle time [s] of the last actuator command, and whether the watchdog has stopped the
    /// motors since.
    last_command_t: f64,
    motors_stopped: bool,
    last_foreign_report: Option<Instant>,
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
            peer_heard: Instant::now(),
            command: Command::default(),
            last_command_t: 0.0,
            motors_stopped: true,
            last_foreign_report: None,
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

    /// Wait up to `timeout` for one datagram (lockstep) and return the motor command it carries, if
    /// it is a valid one from the peer.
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
        self.datagram(&buf[..n], src)
    }

    /// Every datagram waiting, without blocking (real time, the socket non-blocking); each command
    /// from the peer is held from now (or after the injected latency).
    fn drain(&mut self, buf: &mut [u8]) {
        self.serve_gcs();
        // Bounded, so a flood cannot stall the clock.
        for _ in 0..256 {
            let (n, src) = match self.socket.recv_from(buf) {
                Ok(x) => x,
                Err(e) if e.kind() == ErrorKind::WouldBlock => return,
                // ECONNREFUSED from an earlier send to a dead peer: not data; look again.
                Err(_) => continue,
            };
            if let Some((_, command)) = self.datagram(&buf[..n], src) {
                if self.cfg.latency.is_zero() {
                    self.hold(command);
                } else {
                    self.in_queue
                        .push_back((Instant::now() + self.cfg.latency, command));
                }
            }
        }
    }

    /// One received datagram: heartbeats as the autopilot latch the peer (or are ignored while
    /// another peer is alive); an actuator command from the peer is returned with the `time_usec`
    /// it answers.
    fn datagram(&mut self, data: &[u8], src: SocketAddr) -> Option<(u64, Command)> {
        self.report_drops();
        let frames = self.decoder.decode(data).ok()?;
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
                Some(MavMessage::HEARTBEAT(_)) => self.heartbeat_from(src),
                Some(MavMessage::HIL_ACTUATOR_CONTROLS(a)) if self.peer == Some(src) => {
                    self.peer_heard = Instant::now();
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

    /// A HEARTBEAT as the autopilot from `src`: the peer's keeps its link alive; another's takes
    /// the link over only when there is no peer or the peer has gone silent.
    fn heartbeat_from(&mut self, src: SocketAddr) {
        let now = Instant::now();
        if self.peer == Some(src) {
            self.peer_heard = now;
            return;
        }
        let silent = now.duration_since(self.peer_heard);
        match self.peer {
            Some(old) if silent < self.cfg.peer_silence => {
                self.stats.foreign_heartbeats += 1;
                if self
                    .last_foreign_report
                    .is_none_or(|t| now.duration_since(t) >= self.cfg.report_every)
                {
                    eprintln!(
                        "sim: a HEARTBEAT as the autopilot from {src} ignored: the autopilot at {old} holds the link (another takes over after {:.1} s of silence)",
                        self.cfg.peer_silence.as_secs_f64()
                    );
                    self.last_foreign_report = Some(now);
                }
                return;
            }
            Some(old) => eprintln!(
                "sim: autopilot at {src} (the one at {old} was silent {:.1} s)",
                silent.as_secs_f64()
            ),
            None => eprintln!("sim: autopilot at {src}"),
        }
        self.peer = Some(src);
        self.peer_heard = now;
        if !self.cfg.realtime {
            // A new (or restarted) autopilot gets the pending sample at once.
            let data = self.sample();
            self.send_now(&data);
        }
    }

    /// Fly `command` from now on (real time).
    fn hold(&mut self, command: Command) {
        self.command = command;
        self.last_command_t = self.world.time();
        if self.motors_stopped {
            self.motors_stopped = false;
            if self.stats.motor_stops > 0 {
                eprintln!("sim: motor commands again at {:.3} s", self.last_command_t);
            }
        }
    }

    /// The motor watchdog (real time): no command for `motor_timeout_s` of vehicle time stops the
    /// motors (the wind still blows).
    fn watchdog(&mut self) {
        let silent = self.world.time() - self.last_command_t;
        if self.motors_stopped || silent < self.cfg.motor_timeout_s {
            return;
        }
        self.command = Command::default();
        self.motors_stopped = true;
        self.stats.motor_stops += 1;
        eprintln!(
            "sim: no motor command for {silent:.3} s of vehicle time (the last at {:.3} s): motors stopped at {:.3} s",
            self.last_command_t,
            self.world.time()
        );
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
        let _ = self.socket.set_nonblocking(false);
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
        if let Err(e) = self.socket.set_nonblocking(true) {
            eprintln!("sim: cannot make the HIL socket non-blocking: {e}");
            return;
        }
        let period = self.period();
        let mut pacer = Pacer::new(period, MAX_BEHIND_S);
        let anchor = Instant::now();
        let (mut window, mut window_start) = (Window::default(), anchor);
        let mut warned: Option<Instant> = None;
        while !stop.load(Ordering::Relaxed) {
            self.drain(buf);
            let now = Instant::now();
            self.release_queued(now);
            let due = pacer.due(now.duration_since(anchor).as_secs_f64());
            window.record(&due, period);
            if due.skipped > 0 || due.late_s > WARN_LATE_S {
                self.warn_late(&due, period, &mut warned, now);
            }
            for _ in 0..due.advance {
                self.watchdog();
                self.advance();
                self.send_sample();
            }
            let wall = now.duration_since(window_start);
            if wall >= self.cfg.rate_report_every {
                eprintln!("sim: {}", window.summary(wall.as_secs_f64()));
                (window, window_start) = (Window::default(), now);
            }
            self.stats.counters = self.decoder.counters;
            // Sleep (a timer, not a socket timeout: those round up to the scheduler tick) until the
            // next deadline or the next delayed datagram; with injected latency, look at the socket
            // every millisecond so a datagram's delay counts from its arrival.
            let mut wake = anchor + Duration::from_secs_f64(pacer.next_deadline_s());
            let queued = self.out_queue.front().map(|x| x.0);
            for t in queued.into_iter().chain(self.in_queue.front().map(|x| x.0)) {
                wake = wake.min(t);
            }
            if !self.cfg.latency.is_zero() {
                wake = wake.min(now + Duration::from_millis(1));
            }
            let left = wake.saturating_duration_since(Instant::now());
            if !left.is_zero() {
                std::thread::sleep(left);
            }
        }
        let wall = Instant::now().duration_since(window_start).as_secs_f64();
        eprintln!("sim: {}", window.summary(wall));
    }

    /// Delayed datagrams whose time has come (real time with `--latency`).
    fn release_queued(&mut self, now: Instant) {
        while self.out_queue.front().is_some_and(|(t, _)| *t <= now) {
            if let Some((_, d)) = self.out_queue.pop_front() {
                self.send_now(&d);
            }
        }
        while self.in_queue.front().is_some_and(|(t, _)| *t <= now) {
            if let Some((_, command)) = self.in_queue.pop_front() {
                self.hold(command);
            }
        }
    }

    /// The sim is behind the wall clock by more than a blink: say so, at most every
    /// `report_every`.
    fn warn_late(&mut self, due: &Due, period: f64, warned: &mut Option<Instant>, now: Instant) {
        if warned.is_some_and(|t| now.duration_since(t) < self.cfg.report_every) {
            return;
        }
        *warned = Some(now);
        if due.skipped > 0 {
            eprintln!(
                "sim: warning: {:.2} s behind the wall clock (suspended, or the machine cannot give the sim its share): {:.2} s of vehicle time given up",
                due.late_s,
                due.skipped as f64 * period
            );
        } else {
            eprintln!(
                "sim: warning: {:.0} ms behind the wall clock (a busy machine): caught up {} periods at once",
                due.late_s * 1000.0,
                due.advance
            );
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
        sample(sock, dec).map(|s| s.time_usec)
    }

    /// The next HIL_SENSOR to arrive (None after the socket's timeout).
    fn sample(sock: &UdpSocket, dec: &mut Decoder) -> Option<HIL_SENSOR_DATA> {
        let mut buf = [0u8; 4096];
        let (n, _) = sock.recv_from(&mut buf).ok()?;
        dec.decode(&buf[..n])
            .ok()?
            .into_iter()
            .find_map(|f| match f.message {
                Some(MavMessage::HIL_SENSOR(s)) => Some(s),
                _ => None,
            })
    }

    /// The newest HIL_SENSOR waiting (blocking for the first).
    fn newest(sock: &UdpSocket, dec: &mut Decoder) -> Option<HIL_SENSOR_DATA> {
        let mut s = sample(sock, dec)?;
        sock.set_nonblocking(true).unwrap();
        while let Some(n) = sample(sock, dec) {
            s = n;
        }
        sock.set_nonblocking(false).unwrap();
        Some(s)
    }

    fn heartbeat() -> MavMessage {
        hilmsg::heartbeat(false, 0)
    }

    /// A socket that speaks as the autopilot (system 1, component 1) to `server`.
    struct Peer {
        sock: UdpSocket,
        enc: Encoder,
        dec: Decoder,
        server: SocketAddr,
    }

    impl Peer {
        fn new(server: SocketAddr) -> Peer {
            let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
            sock.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
            Peer {
                sock,
                enc: Encoder::new(1, 1, None),
                dec: Decoder::new(false, None),
                server,
            }
        }

        fn send(&mut self, m: &MavMessage) {
            let mut out = Vec::new();
            self.enc.encode(m, &mut out);
            self.sock.send_to(&out, self.server).unwrap();
        }
    }

    fn spawn(server: HilServer) -> (Arc<AtomicBool>, std::thread::JoinHandle<HilStats>) {
        let mut server = server;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        (stop, std::thread::spawn(move || server.run(&flag)))
    }

    /// A real-time sim whose autopilot stops answering: the last command is held for the
    /// watchdog's timeout, then the motors stop and the vehicle falls, within half a second of
    /// vehicle time.
    #[test]
    fn the_motor_watchdog_stops_the_motors_when_commands_stop() {
        let mut cfg = HilConfig::new("127.0.0.1:0".parse().unwrap());
        cfg.realtime = true;
        cfg.control_hz = 240.0;
        let params = Params::cf2x();
        let hover = params.hover_rpm();
        let full_scale =
            hilmsg::full_scale_rpm(params.thrust2weight, params.mass, params.g, params.kf);
        let world = World::new(params.clone(), Vector3::new(0.0, 0.0, 20.0), Wind::Calm);
        let server = HilServer::bind(cfg, world).unwrap();
        let mut ap = Peer::new(server.local_addr().unwrap());
        let (stop, handle) = spawn(server);
        ap.send(&heartbeat());
        // Answer the newest sample at hover for half a second of vehicle time.
        let mut last = 0;
        let mut s = newest(&ap.sock, &mut ap.dec).expect("samples in real time");
        while s.time_usec <= 500_000 {
            ap.send(&hilmsg::actuator_message(
                s.time_usec,
                &[hover; 4],
                full_scale,
                true,
            ));
            last = s.time_usec;
            s = newest(&ap.sock, &mut ap.dec).expect("samples in real time");
        }
        // From here on nothing answers: the sim holds the last command, then the watchdog.
        let mut stopped_at = None;
        loop {
            // FRD: hovering, the accelerometer reads −g on z; falling freely, about 0.
            if stopped_at.is_none() && s.zacc > -params.g as f32 / 2.0 {
                stopped_at = Some(s.time_usec);
            }
            if s.time_usec > last + 1_000_000 {
                break;
            }
            s = sample(&ap.sock, &mut ap.dec).expect("samples in real time");
        }
        stop.store(true, Ordering::Relaxed);
        let stats = handle.join().unwrap();
        let stopped_at = stopped_at.expect("the motors never stopped");
        let after = (stopped_at as f64 - last as f64) * 1e-6;
        assert!(
            (MOTOR_TIMEOUT_S - 0.01..=0.5).contains(&after),
            "motors stopped {after:.3} s of vehicle time after the last command"
        );
        assert_eq!(stats.motor_stops, 1);
    }

    /// A second socket that heartbeats as the autopilot gets nothing while the first one talks,
    /// and takes over once the first has been silent for `peer_silence`.
    #[test]
    fn the_link_stays_with_the_live_autopilot() {
        let mut cfg = HilConfig::new("127.0.0.1:0".parse().unwrap());
        cfg.resend = Duration::from_millis(40);
        let world = World::new(Params::cf2x(), Vector3::new(2.0, 0.0, 0.0), Wind::Calm);
        let server = HilServer::bind(cfg, world).unwrap();
        let addr = server.local_addr().unwrap();
        let (stop, handle) = spawn(server);
        let mut ap = Peer::new(addr);
        let mut rogue = Peer::new(addr);
        rogue
            .sock
            .set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        ap.send(&heartbeat());
        assert_eq!(sample_time(&ap.sock, &mut ap.dec), Some(0));
        // While the autopilot answers, the rogue's heartbeats and zero motors change nothing.
        let mut t = 0;
        for _ in 0..5 {
            rogue.send(&heartbeat());
            rogue.send(&hilmsg::actuator_message(t, &[0.0; 4], 21_702.6, false));
            ap.send(&hilmsg::actuator_message(t, &[0.0; 4], 21_702.6, false));
            let mut next = sample_time(&ap.sock, &mut ap.dec);
            while next == Some(t) {
                next = sample_time(&ap.sock, &mut ap.dec);
            }
            t = next.expect("the live autopilot keeps its samples");
        }
        assert_eq!(
            sample_time(&rogue.sock, &mut rogue.dec),
            None,
            "nothing for the rogue"
        );
        // The autopilot goes silent; after the silence the other one is the autopilot.
        std::thread::sleep(Duration::from_millis(1200));
        rogue.send(&heartbeat());
        assert_eq!(sample_time(&rogue.sock, &mut rogue.dec), Some(t));
        stop.store(true, Ordering::Relaxed);
        let stats = handle.join().unwrap();
        assert!(stats.foreign_heartbeats >= 5, "{stats:?}");
        assert_eq!(stats.control_periods, 5);
    }

    #[test]
    fn lockstep_advances_only_on_a_fresh_answer_and_counts_garbage() {
        let mut cfg = HilConfig::new("127.0.0.1:0".parse().unwrap());
        cfg.resend = Duration::from_millis(40);
        let world = World::new(Params::cf2x(), Vector3::new(2.0, 0.0, 0.0), Wind::Calm);
        let server = HilServer::bind(cfg, world).unwrap();
        let mut ap = Peer::new(server.local_addr().unwrap());
        let (stop, handle) = spawn(server);
        ap.send(&heartbeat());
        assert_eq!(
            sample_time(&ap.sock, &mut ap.dec),
            Some(0),
            "the first sample at t = 0"
        );
        // Unanswered: the same sample comes again, time does not move.
        assert_eq!(sample_time(&ap.sock, &mut ap.dec), Some(0));
        let answer = |t: u64| hilmsg::actuator_message(t, &[0.0; 4], 21_702.6, false);
        ap.send(&answer(0));
        let mut next = sample_time(&ap.sock, &mut ap.dec);
        while next == Some(0) {
            next = sample_time(&ap.sock, &mut ap.dec);
        }
        assert_eq!(next, Some(20_833), "one control period = 5 steps at 240 Hz");
        // A stale answer (for t = 0) does not advance; garbage is counted.
        ap.send(&answer(0));
        ap.sock.send_to(b"not mavlink", ap.server).unwrap();
        assert_eq!(sample_time(&ap.sock, &mut ap.dec), Some(20_833));
        stop.store(true, Ordering::Relaxed);
        let stats = handle.join().unwrap();
        assert_eq!(stats.control_periods, 1);
        assert_eq!(stats.counters.garbage, 1);
    }
}
