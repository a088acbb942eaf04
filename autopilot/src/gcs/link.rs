//! The ground-control socket: sends to the configured endpoints and answers whoever talks to it
//! (a peer is kept while it keeps talking), logs every frame both ways to the tlog, and encodes
//! `Reply`s, including the raw forms the dialect cannot name (chunked STATUSTEXT, extension fields).

use super::telemetry::statustext_payloads;
use super::Reply;
use crate::hilmsg::{AUTOPILOT_COMPID, AUTOPILOT_SYSID};
use crate::link::{Decoder, Encoder, Frame, MAX_DATAGRAM};
use crate::tlog::TlogWriter;
use flight::fsm::Notice;
use mavlink::dialects::common::*;
use mavlink::MessageData;
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

/// The GCS socket: telemetry out to configured endpoints and to every peer that has spoken to us.
pub struct GcsLink {
    socket: UdpSocket,
    endpoints: Vec<SocketAddr>,
    peers: Vec<(SocketAddr, Instant)>,
    pub decoder: Decoder,
    encoder: Encoder,
    pub tlog: Option<TlogWriter>,
    buf: Vec<u8>,
    out: Vec<u8>,
    /// Id of the last chunked STATUSTEXT.
    text_id: u16,
}

/// One ground-station link as the command lines name it (MAVProxy's convention): `udpout:IP:PORT`
/// (or a bare IP:PORT) sends telemetry there; `udpin:IP:PORT` listens there and answers whoever
/// sends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Endpoint {
    Out(SocketAddr),
    In(SocketAddr),
}

impl std::str::FromStr for Endpoint {
    type Err = String;
    fn from_str(s: &str) -> Result<Endpoint, String> {
        let (make, addr): (fn(SocketAddr) -> Endpoint, &str) = match s.strip_prefix("udpin:") {
            Some(a) => (Endpoint::In, a),
            None => (Endpoint::Out, s.strip_prefix("udpout:").unwrap_or(s)),
        };
        addr.parse()
            .map(make)
            .map_err(|_| format!("`{s}` is not udpout:IP:PORT or udpin:IP:PORT"))
    }
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Endpoint::Out(a) => write!(f, "udpout:{a}"),
            Endpoint::In(a) => write!(f, "udpin:{a}"),
        }
    }
}

/// The endpoints `--gcs` and `--gcs-listen` name → (the socket's address, where to send). With
/// no udpout the telemetry goes to QGroundControl's default, 127.0.0.1:14550, unless a udpin was
/// given (then whoever talks to it is answered). At most one address to listen on.
pub fn resolve_endpoints(
    gcs: &[Endpoint],
    listen: Option<SocketAddr>,
) -> Result<(SocketAddr, Vec<SocketAddr>), String> {
    let mut listen = listen;
    let mut out = Vec::new();
    for g in gcs {
        match *g {
            Endpoint::Out(a) => out.push(a),
            Endpoint::In(a) => {
                if let Some(l) = listen.filter(|&l| l != a) {
                    return Err(format!(
                        "one GCS socket only: udpin:{a} and {l} both ask to listen"
                    ));
                }
                listen = Some(a);
            }
        }
    }
    if out.is_empty() && !gcs.iter().any(|g| matches!(g, Endpoint::In(_))) {
        out.push(SocketAddr::from(([127, 0, 0, 1], 14550)));
    }
    Ok((
        listen.unwrap_or(SocketAddr::from(([127, 0, 0, 1], 14580))),
        out,
    ))
}

/// The longest sleep of a wait for the ground station (its answer latency while waiting).
const POLL_STEP: Duration = Duration::from_millis(1);

/// Peers silent this long stop getting telemetry.
const PEER_EXPIRY: Duration = Duration::from_secs(30);
const MAX_PEERS: usize = 16;

impl GcsLink {
    pub fn bind(
        listen: SocketAddr,
        endpoints: Vec<SocketAddr>,
        signing_key: Option<[u8; 32]>,
        tlog: Option<TlogWriter>,
    ) -> std::io::Result<Self> {
        let socket = UdpSocket::bind(listen)?;
        socket.set_nonblocking(true)?;
        Ok(GcsLink {
            socket,
            endpoints,
            peers: Vec::new(),
            decoder: Decoder::new(true, signing_key),
            encoder: Encoder::new(AUTOPILOT_SYSID, AUTOPILOT_COMPID, signing_key),
            tlog,
            buf: vec![0u8; MAX_DATAGRAM + 1],
            out: Vec::with_capacity(300),
            text_id: 0,
        })
    }

    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    fn transmit(&mut self) {
        if let Some(t) = &mut self.tlog {
            t.record(&self.out);
        }
        let now = Instant::now();
        self.peers
            .retain(|(_, t)| now.duration_since(*t) < PEER_EXPIRY);
        for a in self.endpoints.iter().chain(self.peers.iter().map(|p| &p.0)) {
            // A GCS that is not listening yet (ECONNREFUSED) is normal.
            let _ = self.socket.send_to(&self.out, a);
        }
    }

    pub fn send(&mut self, msg: &MavMessage) {
        self.out.clear();
        self.encoder.encode(msg, &mut self.out);
        self.transmit();
    }

    fn send_raw(&mut self, msgid: u32, extra_crc: u8, payload: &[u8]) {
        self.out.clear();
        self.encoder
            .encode_payload(msgid, extra_crc, payload, &mut self.out);
        self.transmit();
    }

    pub fn send_reply(&mut self, r: &Reply) {
        match r {
            Reply::Msg(m) => self.send(m),
            Reply::Ack {
                command,
                result,
                to,
            } => {
                let payload = super::ack_payload(*command, *result, *to);
                self.send_raw(COMMAND_ACK_DATA::ID, COMMAND_ACK_DATA::EXTRA_CRC, &payload);
            }
            Reply::Raw(id, crc, payload) => self.send_raw(*id, *crc, payload),
            Reply::Text(severity, text) => {
                let payloads = statustext_payloads(*severity, text, self.text_id.wrapping_add(1));
                if payloads.len() > 1 {
                    self.text_id = self.text_id.wrapping_add(1).max(1);
                }
                for p in payloads {
                    self.send_raw(STATUSTEXT_DATA::ID, STATUSTEXT_DATA::EXTRA_CRC, &p);
                }
            }
        }
    }

    pub fn send_notice(&mut self, n: &Notice) {
        self.send_reply(&Reply::Text(n.severity, n.text.clone()));
    }

    /// Every valid frame waiting; with `wait`, wait up to that long for the first one. The wait is
    /// slept in steps of at most a millisecond, not a socket timeout: those round up to the
    /// scheduler's tick (some 10 ms here), which made every wait of the flight loop's pacing
    /// (the idle SIL, `--speed`) two to ten times too long.
    pub fn poll(&mut self, wait: Option<Duration>) -> Vec<Frame> {
        let mut frames = self.drain();
        let Some(wait) = wait else { return frames };
        let end = Instant::now() + wait;
        while frames.is_empty() {
            let left = end.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            std::thread::sleep(left.min(POLL_STEP));
            frames = self.drain();
        }
        frames
    }

    /// Every valid frame waiting now (the socket is non-blocking).
    fn drain(&mut self) -> Vec<Frame> {
        let mut frames = Vec::new();
        // Bounded so a flood cannot starve the flight loop.
        for _ in 0..256 {
            let (n, src) = match self.socket.recv_from(&mut self.buf) {
                Ok(x) => x,
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                // ECONNREFUSED from an endpoint nobody listens on: not data.
                Err(_) => continue,
            };
            let Ok(fs) = self.decoder.decode(&self.buf[..n]) else {
                continue;
            };
            let now = Instant::now();
            if !self.endpoints.contains(&src) {
                if let Some(p) = self.peers.iter_mut().find(|p| p.0 == src) {
                    p.1 = now;
                } else if self.peers.len() < MAX_PEERS {
                    self.peers.push((src, now));
                }
            }
            if let Some(t) = &mut self.tlog {
                for f in &fs {
                    t.record(&f.raw);
                }
            }
            frames.extend(fs);
        }
        frames
    }

    /// Flush the tlog if due.
    pub fn tick(&mut self) {
        if let Some(t) = &mut self.tlog {
            t.tick();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_parse_as_mavproxy_names_them_and_resolve_to_one_socket() {
        let e = |s: &str| s.parse::<Endpoint>();
        assert_eq!(
            e("udpout:127.0.0.1:14550"),
            Ok(Endpoint::Out("127.0.0.1:14550".parse().unwrap()))
        );
        assert_eq!(
            e("10.0.0.2:14550").unwrap().to_string(),
            "udpout:10.0.0.2:14550"
        );
        assert_eq!(
            e("udpin:0.0.0.0:14580"),
            Ok(Endpoint::In("0.0.0.0:14580".parse().unwrap()))
        );
        assert!(e("tcp:1.2.3.4:5")
            .unwrap_err()
            .contains("udpout:IP:PORT or udpin:IP:PORT"));
        let (listen, out) = resolve_endpoints(&[], None).unwrap();
        assert_eq!((listen.port(), out.len(), out[0].port()), (14580, 1, 14550));
        let both = [
            e("udpin:0.0.0.0:15000").unwrap(),
            e("udpout:127.0.0.1:14551").unwrap(),
        ];
        let (listen, out) = resolve_endpoints(&both, None).unwrap();
        assert_eq!((listen.port(), out.len()), (15000, 1));
        let (_, out) = resolve_endpoints(&both[..1], None).unwrap();
        assert!(out.is_empty(), "a udpin alone answers whoever talks");
        assert!(resolve_endpoints(&both, Some("127.0.0.1:1".parse().unwrap())).is_err());
    }
}
