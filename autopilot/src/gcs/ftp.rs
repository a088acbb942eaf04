//! MAVLink FTP (FILE_TRANSFER_PROTOCOL), answered with a NAK: marq serves no files. Ground
//! stations try FTP first for the parameter file (QGroundControl asks for `@PARAM/param.pck`) and
//! fall back to PARAM_REQUEST_LIST when the vehicle says no; without an answer each try waits out
//! its timeout (about 12 s on QGroundControl). Every request gets the NAK at once: FileNotFound
//! for an open, UnknownCommand for the rest, as ArduPilot's own FTP server words them.

use super::{for_us, Reply};
use mavlink::dialects::common::*;

/// The FTP payload's header (the `payload` field of FILE_TRANSFER_PROTOCOL): seq (u16 LE),
/// session, opcode, size, req_opcode, burst_complete, padding, offset (u32 LE), then data.
const OPCODE: usize = 3;
const SIZE: usize = 4;
const REQ_OPCODE: usize = 5;
const DATA: usize = 12;

/// Opcodes: the NAK reply; the requests that open a file (read, write, create).
const RSP_NAK: u8 = 129;
const OPEN_FILE_RO: u8 = 4;
const CREATE_FILE: u8 = 6;
const OPEN_FILE_WO: u8 = 11;
/// A NAK's error codes.
const ERR_UNKNOWN_COMMAND: u8 = 7;
const ERR_FILE_NOT_FOUND: u8 = 10;

/// Answer one FTP request from `from` (system, component) with a NAK.
pub(super) fn answer(m: &FILE_TRANSFER_PROTOCOL_DATA, from: (u8, u8), out: &mut Vec<Reply>) {
    if !for_us(m.target_system, m.target_component) {
        return;
    }
    let req = &m.payload;
    let opcode = req[OPCODE];
    if opcode == RSP_NAK {
        return;
    }
    let mut p = [0u8; 251];
    let seq = u16::from_le_bytes([req[0], req[1]]).wrapping_add(1);
    p[..2].copy_from_slice(&seq.to_le_bytes());
    p[2] = req[2];
    p[OPCODE] = RSP_NAK;
    p[SIZE] = 1;
    p[REQ_OPCODE] = opcode;
    p[DATA] = match opcode {
        OPEN_FILE_RO | CREATE_FILE | OPEN_FILE_WO => ERR_FILE_NOT_FOUND,
        _ => ERR_UNKNOWN_COMMAND,
    };
    out.push(Reply::Msg(MavMessage::FILE_TRANSFER_PROTOCOL(
        FILE_TRANSFER_PROTOCOL_DATA {
            target_network: 0,
            target_system: from.0,
            target_component: from.1,
            payload: p,
        },
    )));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(seq: u16, session: u8, opcode: u8, target: (u8, u8)) -> FILE_TRANSFER_PROTOCOL_DATA {
        let mut payload = [0u8; 251];
        payload[..2].copy_from_slice(&seq.to_le_bytes());
        payload[2] = session;
        payload[OPCODE] = opcode;
        let path = b"@PARAM/param.pck";
        payload[SIZE] = path.len() as u8;
        payload[DATA..DATA + path.len()].copy_from_slice(path);
        FILE_TRANSFER_PROTOCOL_DATA {
            target_network: 0,
            target_system: target.0,
            target_component: target.1,
            payload,
        }
    }

    fn nak(out: &[Reply]) -> (u16, u8, u8, u8, u8, (u8, u8)) {
        let [Reply::Msg(MavMessage::FILE_TRANSFER_PROTOCOL(r))] = out else {
            panic!("one FTP reply: {out:?}")
        };
        let p = &r.payload;
        (
            u16::from_le_bytes([p[0], p[1]]),
            p[OPCODE],
            p[SIZE],
            p[REQ_OPCODE],
            p[DATA],
            (r.target_system, r.target_component),
        )
    }

    #[test]
    fn an_open_of_the_parameter_file_gets_file_not_found_to_its_sender() {
        let mut out = Vec::new();
        answer(&request(41, 0, OPEN_FILE_RO, (1, 1)), (255, 190), &mut out);
        assert_eq!(
            nak(&out),
            (42, RSP_NAK, 1, OPEN_FILE_RO, ERR_FILE_NOT_FOUND, (255, 190))
        );
    }

    #[test]
    fn other_requests_are_unknown_and_other_vehicles_and_naks_get_nothing() {
        let mut out = Vec::new();
        // ListDirectory (3), seq wrapping.
        answer(&request(u16::MAX, 2, 3, (0, 0)), (255, 0), &mut out);
        assert_eq!(nak(&out), (0, RSP_NAK, 1, 3, ERR_UNKNOWN_COMMAND, (255, 0)));
        out.clear();
        answer(&request(1, 0, OPEN_FILE_RO, (2, 1)), (255, 190), &mut out);
        answer(&request(1, 0, RSP_NAK, (1, 1)), (255, 190), &mut out);
        assert!(out.is_empty(), "{out:?}");
    }
}
