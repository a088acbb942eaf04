//! Bounded fuzz over real UDP: at least 100,000 random and mutated datagrams to each of the two
//! listening ports (the sim's HIL port and the autopilot's GCS port) while the drone flies; then
//! both processes are alive, the drops were counted, and the drone still reaches its goal.
//!
//! Mutations start from valid frames of harmless kinds (a mutated frame that happened to pass the
//! CRC, about one in 65,536 of the multi-byte ones, must not be able to land or disarm the drone):
//! bit flips, byte overwrites, truncation, extension, length-byte changes, a valid frame with a
//! junk tail, MAVLink 1 re-framing, and plain random bytes of random length.

use marq_e2e::*;
use mavlink::dialects::common::*;
use nalgebra::Vector3;
use std::net::UdpSocket;
use std::time::{Duration, Instant};

const PER_PORT: usize = 100_000;

/// xorshift64*: deterministic and dependency-free.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

fn templates(for_sim: bool) -> Vec<Vec<u8>> {
    let mut enc = autopilot::link::Encoder::new(if for_sim { 9 } else { 255 }, 190, None);
    let mut out = Vec::new();
    let msgs = if for_sim {
        vec![
            MavMessage::HIL_ACTUATOR_CONTROLS(HIL_ACTUATOR_CONTROLS_DATA {
                time_usec: 0,
                flags: HilActuatorControlsFlags::empty(),
                controls: [0.9; 16],
                mode: MavModeFlag::empty(),
            }),
            MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                custom_mode: 0,
                mavtype: MavType::MAV_TYPE_GCS,
                autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
                base_mode: MavModeFlag::empty(),
                system_status: MavState::MAV_STATE_ACTIVE,
                mavlink_version: 3,
            }),
        ]
    } else {
        vec![
            MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
                target_system: 1,
                target_component: 1,
            }),
            MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                param1: 148.0,
                command: MavCmd::MAV_CMD_REQUEST_MESSAGE,
                target_system: 1,
                target_component: 1,
                ..Default::default()
            }),
            MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
                param_index: -1,
                target_system: 1,
                target_component: 1,
                param_id: "V_MAX".into(),
            }),
        ]
    };
    for m in msgs {
        let mut b = Vec::new();
        enc.encode(&m, &mut b);
        out.push(b);
    }
    out
}

fn mutate(rng: &mut Rng, templates: &[Vec<u8>]) -> Vec<u8> {
    let mut d = templates[rng.below(templates.len())].clone();
    match rng.below(9) {
        0 => {
            let i = rng.below(d.len());
            d[i] ^= 1 << rng.below(8);
        }
        1 => {
            for _ in 0..1 + rng.below(4) {
                let i = rng.below(d.len());
                d[i] = d[i].wrapping_add(1 + rng.below(255) as u8);
            }
        }
        2 => d.truncate(rng.below(d.len())),
        3 => {
            for _ in 0..1 + rng.below(40) {
                d.push(rng.next() as u8);
            }
        }
        4 => d[1] = d[1].wrapping_add(1 + rng.below(255) as u8),
        5 => d.extend_from_slice(b"\x00junk"),
        6 => d[0] = 0xFE,
        7 => {
            d = (0..rng.below(3000)).map(|_| rng.next() as u8).collect();
        }
        _ => {
            // Two frames glued, the second cut short.
            let t = templates[rng.below(templates.len())].clone();
            let cut = rng.below(t.len());
            d.extend_from_slice(&t[..cut]);
        }
    }
    if d == templates
        .iter()
        .find(|t| **t == d)
        .cloned()
        .unwrap_or_default()
        && !d.is_empty()
    {
        d.push(0);
    }
    d
}

/// Send `n` datagrams to `to`, paced in bursts so the receiver sees them instead of the kernel
/// dropping them unseen.
fn blast(to: std::net::SocketAddr, for_sim: bool, n: usize, seed: u64) -> usize {
    let sock = UdpSocket::bind("127.0.0.1:0").expect("fuzz socket");
    let t = templates(for_sim);
    let mut rng = Rng(seed);
    let end = Instant::now() + Duration::from_secs(60);
    let mut sent = 0;
    while sent < n && Instant::now() < end {
        for _ in 0..100 {
            let d = mutate(&mut rng, &t);
            if !d.is_empty() && sock.send_to(&d, to).is_ok() {
                sent += 1;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    sent
}

#[test]
fn a_hundred_thousand_bad_datagrams_per_port_and_the_drone_still_reaches_its_goal() {
    let mut sil = Sil::start(
        "fuzz",
        SilOpts {
            start: Some("0,0,0".into()),
            ..Default::default()
        },
    );
    let g = &mut sil.gcs;
    g.connect(Duration::from_secs(20));
    let ap = g.autopilot.expect("autopilot address");
    assert_eq!(g.arm(), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(g.set_mode(4), Some(MavResult::MAV_RESULT_ACCEPTED));
    g.goal(Vector3::new(0.0, 0.0, 1.0));
    let sim = sil.sim_addr;
    let a = std::thread::spawn(move || blast(ap, false, PER_PORT, 1));
    let b = std::thread::spawn(move || blast(sim, true, PER_PORT, 2));
    // Keep the ground station alive meanwhile.
    while !a.is_finished() || !b.is_finished() {
        sil.gcs.pump();
    }
    let (sent_ap, sent_sim) = (a.join().unwrap(), b.join().unwrap());
    assert!(
        sent_ap >= PER_PORT && sent_sim >= PER_PORT,
        "{sent_ap} / {sent_sim}"
    );
    assert!(sil.alive(), "a process died\n{}", sil.logs());
    // Counted: SYS_STATUS errors_comm (GCS link, saturating u16) and the sim's own report.
    let s = match sil.gcs.wait_for(
        Duration::from_secs(10),
        |m| matches!(m, MavMessage::SYS_STATUS(s) if s.errors_comm > 1000),
    ) {
        Some(MavMessage::SYS_STATUS(s)) => s,
        _ => panic!("GCS drops not counted\n{}", sil.logs()),
    };
    eprintln!(
        "fuzz: sent {sent_ap} to the autopilot, {sent_sim} to the sim; errors_comm {}",
        s.errors_comm
    );
    // A new goal after the storm, reached.
    let goal = Vector3::new(0.5, -0.3, 0.8);
    sil.gcs.goal(goal);
    let hit = sil
        .gcs
        .wait_position(Duration::from_secs(60), |p| (p - goal).norm() < 0.1);
    assert!(
        hit.is_some(),
        "goal not reached after the fuzz\n{}",
        sil.logs()
    );
    assert!(sil.alive());
    // The exact counts, as the processes last reported them (at most every two seconds, and only
    // while they change: the storm's last report may have come before the goal, so look at every
    // report, not only at one still to come).
    let _ = sil.gcs.wait_text(Duration::from_secs(5), "GCS drop");
    let gcs_report = sil
        .gcs
        .statustexts
        .iter()
        .rev()
        .find(|t| t.contains("GCS drop"))
        .cloned();
    let sim_report = sil
        .sim
        .stderr()
        .lines()
        .rev()
        .find(|l| l.contains("HIL drop"))
        .map(str::to_string);
    eprintln!("fuzz: autopilot says {gcs_report:?}; sim says {sim_report:?}");
    assert!(
        gcs_report.is_some() && sim_report.is_some(),
        "{}",
        sil.logs()
    );
}
