//! The sim's own small MAVLink endpoint (`sim --gcs-listen IP:PORT`): the wind as parameters a
//! ground station reads and sets mid-flight, as ArduPilot SITL users change SIM_WIND_*. SIM_WIND_X,
//! SIM_WIND_Y, SIM_WIND_Z are the force on the airframe [N] along world east, north and up (the
//! paper's frame). Setting one replaces whatever wind was flying (a constant or a schedule) with a
//! constant force; reading gives the force acting now. The truth lives in the sim, so a restarted
//! autopilot cannot disagree with it. System 1, component `SIM_COMPID`, answering whoever sends.
//! `params` and `handle` are pure; `SimGcs` is the socket.

use crate::hilmsg::{AUTOPILOT_SYSID, SIM_COMPID};
use crate::link::{Decoder, Encoder, MAX_DATAGRAM};
use mavlink::dialects::common::*;
use nalgebra::Vector3;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

pub const NAMES: [&str; 3] = ["SIM_WIND_X", "SIM_WIND_Y", "SIM_WIND_Z"];
/// Largest wind force a parameter takes [N] (the CF2X weighs 0.27 N).
pub const MAX_WIND_N: f32 = 1.0;

fn value(i: usize, wind: &Vector3<f64>) -> MavMessage {
    MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
        param_value: wind[i] as f32,
        param_count: NAMES.len() as u16,
        param_index: i as u16,
        param_id: NAMES[i].into(),
        param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
    })
}

fn text(t: &str) -> MavMessage {
    MavMessage::STATUSTEXT(STATUSTEXT_DATA {
        severity: MavSeverity::MAV_SEVERITY_WARNING,
        text: t.into(),
    })
}

fn name_of(id: &mavlink::types::CharArray<16>) -> String {
    let b: &[u8] = &id[..];
    let end = b.iter().position(|&c| c == 0).unwrap_or(b.len());
    String::from_utf8_lossy(&b[..end]).into_owned()
}

fn for_us(sys: u8, comp: u8) -> bool {
    (sys == 0 || sys == AUTOPILOT_SYSID) && (comp == 0 || comp == SIM_COMPID)
}

/// One message in; replies out. `wind` is the force acting now; a set changes it.
pub fn handle(msg: &MavMessage, wind: &mut Vector3<f64>) -> (Vec<MavMessage>, bool) {
    let mut changed = false;
    let out = match msg {
        MavMessage::PARAM_REQUEST_LIST(r) if for_us(r.target_system, r.target_component) => {
            (0..NAMES.len()).map(|i| value(i, wind)).collect()
        }
        MavMessage::PARAM_REQUEST_READ(r) if for_us(r.target_system, r.target_component) => {
            let name = name_of(&r.param_id);
            let i = if r.param_index >= 0 {
                Some(r.param_index as usize).filter(|&i| i < NAMES.len())
            } else {
                NAMES.iter().position(|n| *n == name)
            };
            match i {
                Some(i) => vec![value(i, wind)],
                None => vec![text(&format!("unknown parameter {name}"))],
            }
        }
        MavMessage::PARAM_SET(s) if for_us(s.target_system, s.target_component) => {
            let name = name_of(&s.param_id);
            match NAMES.iter().position(|n| *n == name) {
                None => vec![text(&format!("unknown parameter {name}"))],
                Some(i) if s.param_value.is_nan() || s.param_value.abs() > MAX_WIND_N => vec![
                    text(&format!(
                        "{name} refused: outside [-{MAX_WIND_N}, {MAX_WIND_N}] N"
                    )),
                    value(i, wind),
                ],
                Some(i) => {
                    wind[i] = s.param_value as f64;
                    changed = true;
                    vec![value(i, wind)]
                }
            }
        }
        _ => Vec::new(),
    };
    (out, changed)
}

/// The endpoint's socket.
pub struct SimGcs {
    socket: UdpSocket,
    decoder: Decoder,
    encoder: Encoder,
    peers: Vec<(SocketAddr, Instant)>,
    next_heartbeat: Instant,
    buf: Vec<u8>,
    out: Vec<u8>,
}

const PEER_EXPIRY: Duration = Duration::from_secs(30);

impl SimGcs {
    pub fn bind(addr: SocketAddr) -> std::io::Result<SimGcs> {
        let socket = UdpSocket::bind(addr)?;
        socket.set_nonblocking(true)?;
        Ok(SimGcs {
            socket,
            decoder: Decoder::new(false, None),
            encoder: Encoder::new(AUTOPILOT_SYSID, SIM_COMPID, None),
            peers: Vec::new(),
            next_heartbeat: Instant::now(),
            buf: vec![0u8; MAX_DATAGRAM + 1],
            out: Vec::with_capacity(64),
        })
    }

    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    fn send(&mut self, m: &MavMessage, to: &[SocketAddr]) {
        self.out.clear();
        self.encoder.encode(m, &mut self.out);
        for a in to {
            let _ = self.socket.send_to(&self.out, a);
        }
    }

    /// Answer whatever arrived (never blocks) and heartbeat once a second to recent peers. Returns
    /// the new wind when a ground station set it.
    pub fn service(&mut self, wind_now: Vector3<f64>) -> Option<Vector3<f64>> {
        let mut wind = wind_now;
        let mut changed = false;
        for _ in 0..64 {
            let Ok((n, src)) = self.socket.recv_from(&mut self.buf) else {
                break;
            };
            let Ok(frames) = self.decoder.decode(&self.buf[..n]) else {
                continue;
            };
            let now = Instant::now();
            self.peers
                .retain(|p| now.duration_since(p.1) < PEER_EXPIRY && p.0 != src);
            self.peers.push((src, now));
            for f in frames {
                let Some(m) = &f.message else { continue };
                let (replies, c) = handle(m, &mut wind);
                changed |= c;
                for r in replies {
                    self.send(&r, &[src]);
                }
            }
        }
        if Instant::now() >= self.next_heartbeat {
            self.next_heartbeat = Instant::now() + Duration::from_secs(1);
            let peers: Vec<SocketAddr> = self.peers.iter().map(|p| p.0).collect();
            self.send(
                &MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                    custom_mode: 0,
                    mavtype: MavType::MAV_TYPE_GENERIC,
                    autopilot: MavAutopilot::MAV_AUTOPILOT_GENERIC,
                    base_mode: MavModeFlag::empty(),
                    system_status: MavState::MAV_STATE_ACTIVE,
                    mavlink_version: 3,
                }),
                &peers,
            );
        }
        changed.then_some(wind)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(name: &str, v: f32) -> MavMessage {
        MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: v,
            target_system: 1,
            target_component: 0,
            param_id: name.into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        })
    }

    #[test]
    fn wind_parameters_read_set_and_refuse() {
        let mut wind = Vector3::new(0.01, 0.0, 0.0);
        let (r, changed) = handle(
            &MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
                target_system: 1,
                target_component: 200,
            }),
            &mut wind,
        );
        assert_eq!((r.len(), changed), (3, false));
        assert!(matches!(&r[0], MavMessage::PARAM_VALUE(v) if v.param_value == 0.01));
        let (r, changed) = handle(&set("SIM_WIND_Y", 0.05), &mut wind);
        assert!(changed && wind.y == 0.05f32 as f64);
        assert!(matches!(&r[0], MavMessage::PARAM_VALUE(v) if v.param_index == 1));
        for bad in [set("SIM_WIND_Z", 3.0), set("SIM_WIND_Z", f32::NAN)] {
            let (r, changed) = handle(&bad, &mut wind);
            assert!(!changed && wind.z == 0.0);
            assert!(
                matches!(&r[0], MavMessage::STATUSTEXT(_))
                    && matches!(&r[1], MavMessage::PARAM_VALUE(_))
            );
        }
        let (r, changed) = handle(&set("SIM_BOGUS", 1.0), &mut wind);
        assert!(!changed && r.len() == 1);
        // For another component: not ours.
        let mut other = set("SIM_WIND_X", 0.1);
        if let MavMessage::PARAM_SET(s) = &mut other {
            s.target_component = 1;
        }
        assert!(handle(&other, &mut wind).0.is_empty());
    }
}
