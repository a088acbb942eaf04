//! The autopilot's end of the HIL link: a UDP socket connected to the `sim` process that turns its
//! samples into `Estimate`s and motor commands into HIL_ACTUATOR_CONTROLS, one control period per
//! exchange (wire convention in `hilmsg`). `step` is the `Plant::actuate` of a flight: send the
//! command answering the current sample, return when the next sample has arrived.
//!
//! A real-time sim sends a sample every period whether answered or not, so when the autopilot was
//! slower than a period (a busy machine) several wait in the socket: all are read and the newest is
//! flown, so the estimate is never older than the last sample that arrived.
//!
//! Faults: a sample that repeats (the lockstep sim resending because our answer was lost) is
//! answered again; a sample older than the last one means the sim restarted; no new sample within
//! the timeout means the link is lost. The socket is connected, so the kernel drops datagrams from
//! anyone but the sim; malformed ones from the sim are counted.

use crate::hilmsg::{self, AUTOPILOT_COMPID, AUTOPILOT_SYSID};
use crate::link::{Counters, Decoder, Encoder, MAX_DATAGRAM};
use flight::plant::Estimate;
use mavlink::dialects::common::*;
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

/// How an exchange with the sim ended badly.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HilError {
    /// No new sample within the timeout.
    Lost,
    /// The sim's clock went backwards: a new sim process (the vehicle is back at its start).
    Restarted,
    /// The sim advanced this many µs for one control period, not the autopilot's period: the two
    /// run at different control rates, and flying on would fly the wrong vehicle model.
    Period(u64),
}

/// The link to the sim.
pub struct HilLink {
    socket: UdpSocket,
    sim: SocketAddr,
    decoder: Decoder,
    encoder: Encoder,
    full_scale: f64,
    estimate: Option<Estimate>,
    time_usec: u64,
    last_heartbeat: Option<Instant>,
    timeout_set: Option<Duration>,
    buf: Vec<u8>,
    out: Vec<u8>,
    /// Heartbeat fields the sim sees.
    pub armed: bool,
    pub custom_mode: u32,
    /// Samples received (new ones).
    pub samples: u64,
    /// The control period this autopilot runs [µs]; each exchange must advance the sim by it.
    period_us: Option<f64>,
    /// The smallest sim step seen between consecutive samples, and how many were seen (a lost
    /// datagram in real time makes one step a multiple of the period; a sim at another rate makes
    /// every step one).
    min_step_us: u64,
    steps_seen: u32,
}

/// Samples after which a sim that never stepped by one period is at another rate.
const RATE_SAMPLES: u32 = 24;

/// Resend the answer (and a heartbeat) when the sim has been silent this long.
const NUDGE: Duration = Duration::from_millis(100);

impl HilLink {
    /// Bind an ephemeral port on the sim's side of the network (loopback for a loopback sim) and
    /// connect it to the sim.
    pub fn connect(sim: SocketAddr, full_scale_rpm: f64) -> std::io::Result<Self> {
        let local: SocketAddr = if sim.ip().is_loopback() {
            "127.0.0.1:0".parse().expect("literal address")
        } else {
            "0.0.0.0:0".parse().expect("literal address")
        };
        let socket = UdpSocket::bind(local)?;
        socket.connect(sim)?;
        Ok(HilLink {
            socket,
            sim,
            decoder: Decoder::new(false, None),
            encoder: Encoder::new(AUTOPILOT_SYSID, AUTOPILOT_COMPID, None),
            full_scale: full_scale_rpm,
            estimate: None,
            time_usec: 0,
            last_heartbeat: None,
            timeout_set: None,
            buf: vec![0u8; MAX_DATAGRAM + 1],
            out: Vec::with_capacity(128),
            armed: false,
            custom_mode: 0,
            samples: 0,
            period_us: None,
            min_step_us: u64::MAX,
            steps_seen: 0,
        })
    }

    /// Check that every exchange advances the sim by `period_s` (the sim's `--control-hz` must be
    /// this autopilot's rate).
    pub fn expect_period(&mut self, period_s: f64) {
        self.period_us = Some(period_s * 1e6);
    }

    pub fn sim_addr(&self) -> SocketAddr {
        self.sim
    }

    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// The latest sample, once one has arrived.
    pub fn estimate(&self) -> Option<Estimate> {
        self.estimate
    }

    /// Datagram counters of the link (what the sim sent us that we dropped).
    pub fn counters(&self) -> Counters {
        self.decoder.counters
    }

    fn send(&mut self, msg: &MavMessage) {
        self.out.clear();
        self.encoder.encode(msg, &mut self.out);
        // ECONNREFUSED while the sim is down is expected; the receive side reports the loss.
        let _ = self.socket.send(&self.out);
    }

    /// HEARTBEAT to the sim (it latches us as its peer); sent at most once a second unless `force`.
    pub fn heartbeat(&mut self, force: bool) {
        if !force
            && self
                .last_heartbeat
                .is_some_and(|t| t.elapsed() < Duration::from_secs(1))
        {
            return;
        }
        self.last_heartbeat = Some(Instant::now());
        self.send(&hilmsg::heartbeat(self.armed, self.custom_mode));
    }

    fn set_timeout(&mut self, d: Duration) {
        let d = d.max(Duration::from_micros(100));
        if self.timeout_set != Some(d) {
            let _ = self.socket.set_read_timeout(Some(d));
            self.timeout_set = Some(d);
        }
    }

    /// Wait up to `timeout` for one datagram; return the sample it carries, if any.
    fn receive(&mut self, timeout: Duration) -> Option<hilmsg::Truth> {
        self.set_timeout(timeout);
        match self.socket.recv(&mut self.buf) {
            Ok(n) => self.truth(n),
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => None,
            Err(_) => {
                // ECONNREFUSED: the sim is not (yet) there. Not data; wait instead of spinning.
                std::thread::sleep(timeout.min(Duration::from_millis(20)));
                None
            }
        }
    }

    /// One datagram already waiting (the socket non-blocking): `None` when there is none,
    /// `Some(None)` for one that carries no sample.
    fn receive_waiting(&mut self) -> Option<Option<hilmsg::Truth>> {
        match self.socket.recv(&mut self.buf) {
            Ok(n) => Some(self.truth(n)),
            Err(e) if e.kind() == ErrorKind::WouldBlock => None,
            Err(_) => Some(None),
        }
    }

    /// The sample in the `n` bytes received, if they are one.
    fn truth(&mut self, n: usize) -> Option<hilmsg::Truth> {
        let frames = self.decoder.decode(&self.buf[..n]).ok()?;
        let mut truth = None;
        for f in frames {
            if let Some(MavMessage::ODOMETRY(o)) = &f.message {
                truth = hilmsg::truth_from_odometry(o);
            }
        }
        truth
    }

    fn accept(&mut self, t: &hilmsg::Truth) {
        self.time_usec = t.time_usec;
        self.samples += 1;
        self.estimate = Some(Estimate {
            pos: t.pos,
            att: t.att,
            vel: t.vel,
            body_rates: t.body_rates,
            time: t.time_usec as f64 * 1e-6,
        });
    }

    /// Wait for a first (or a fresh) sample, up to `timeout`. Used at start and to reconnect.
    pub fn wait_sample(&mut self, timeout: Duration) -> Result<(), HilError> {
        let start = Instant::now();
        self.min_step_us = u64::MAX;
        self.steps_seen = 0;
        self.heartbeat(true);
        loop {
            let left = timeout.saturating_sub(start.elapsed());
            if left.is_zero() {
                return Err(HilError::Lost);
            }
            if let Some(t) = self.receive(left.min(NUDGE)) {
                let restarted = self.estimate.is_some() && t.time_usec < self.time_usec;
                let (t, _) = self.newest_after(t);
                self.accept(&t);
                return if restarted {
                    Err(HilError::Restarted)
                } else {
                    Ok(())
                };
            }
            self.heartbeat(true);
        }
    }

    /// `first` and whatever samples are already waiting behind it, without blocking: the newest
    /// of them. Each step between consecutive samples is checked against the control period; a
    /// sample older than its predecessor (a sim restarted meanwhile) ends the reading with that
    /// sample and `Restarted`.
    fn newest_after(&mut self, first: hilmsg::Truth) -> (hilmsg::Truth, Option<HilError>) {
        let mut newest = first;
        if self.socket.set_nonblocking(true).is_err() {
            return (newest, None);
        }
        let mut result = None;
        // Bounded: a second of samples at 240 Hz is more than a socket buffer holds.
        for _ in 0..256 {
            let Some(datagram) = self.receive_waiting() else {
                break;
            };
            let Some(t) = datagram else { continue };
            if t.time_usec < newest.time_usec {
                newest = t;
                result = Some(HilError::Restarted);
                break;
            }
            if t.time_usec > newest.time_usec {
                result = self.check_rate(t.time_usec - newest.time_usec).err();
                newest = t;
                if result.is_some() {
                    break;
                }
            }
        }
        let _ = self.socket.set_nonblocking(false);
        (newest, result)
    }

    /// A sim step shorter than the period, or no step of one period in `RATE_SAMPLES`, is a sim at
    /// another control rate (time_usec is whole µs: 1/240 s alternates 4166 and 4167).
    fn check_rate(&mut self, step: u64) -> Result<(), HilError> {
        let Some(p) = self.period_us else {
            return Ok(());
        };
        self.min_step_us = self.min_step_us.min(step);
        self.steps_seen += 1;
        let short = (step as f64) < p - 1.5;
        let never_one = self.steps_seen >= RATE_SAMPLES && self.min_step_us as f64 > p + 1.5;
        if short || never_one {
            return Err(HilError::Period(self.min_step_us));
        }
        Ok(())
    }

    /// Hold `rpm` for one control period: answer the current sample, wait for the next one.
    pub fn step(&mut self, rpm: &[f64; 4], timeout: Duration) -> Result<(), HilError> {
        let cmd = hilmsg::actuator_message(self.time_usec, rpm, self.full_scale, self.armed);
        self.exchange(cmd, timeout)
    }

    /// One control period with no applied force (motors off, no wind): the paper-code profile's
    /// force-free step.
    pub fn step_force_free(&mut self, timeout: Duration) -> Result<(), HilError> {
        let cmd = hilmsg::force_free_message(self.time_usec, self.armed);
        self.exchange(cmd, timeout)
    }

    /// Send `cmd` answering the current sample and wait for the next one.
    fn exchange(&mut self, cmd: MavMessage, timeout: Duration) -> Result<(), HilError> {
        self.send(&cmd);
        self.heartbeat(false);
        let start = Instant::now();
        let mut last_send = start;
        loop {
            let left = timeout.saturating_sub(start.elapsed());
            if left.is_zero() {
                return Err(HilError::Lost);
            }
            match self.receive(left.min(NUDGE)) {
                Some(t) if t.time_usec > self.time_usec => {
                    self.check_rate(t.time_usec - self.time_usec)?;
                    let (t, failed) = self.newest_after(t);
                    self.accept(&t);
                    return failed.map_or(Ok(()), Err);
                }
                Some(t) if t.time_usec < self.time_usec => {
                    self.accept(&t);
                    return Err(HilError::Restarted);
                }
                // The same sample again: our answer was lost, say it again.
                Some(_) => {
                    self.send(&cmd);
                    last_send = Instant::now();
                }
                None => {
                    if last_send.elapsed() >= NUDGE {
                        self.send(&cmd);
                        self.heartbeat(true);
                        last_send = Instant::now();
                    }
                }
            }
        }
    }
}
