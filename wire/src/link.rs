//! MAVLink over UDP, one datagram at a time, for both of marq's links (the sim compiles this file
//! too, by path). A datagram is accepted only if it is nothing but whole, CRC-valid frames: garbage,
//! truncated, oversized, MAVLink 1 (unless allowed) and, with signing on, unsigned or badly signed
//! datagrams are counted by kind and dropped whole, so a valid frame followed by junk can never
//! smuggle a command in. Encoding writes MAVLink 2 frames with our own sequence counter and, with a
//! key, the 13-byte signature.

use mavlink::dialects::common::MavMessage;
use mavlink::{
    MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, Message, SigningConfig, SigningData,
};

/// Longest datagram we look at; MAVLink frames are at most 280 bytes, so anything this long is
/// not a few frames but an attack or a bug.
pub const MAX_DATAGRAM: usize = 2048;

const STX_V1: u8 = 0xFE;
const STX_V2: u8 = 0xFD;
const IFLAG_SIGNED: u8 = 0x01;
const SIGNATURE_LEN: usize = 13;

/// Why a datagram was dropped, and how many were, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Datagrams accepted.
    pub accepted: u64,
    /// Frames in accepted datagrams.
    pub frames: u64,
    /// Not starting with a MAVLink magic byte, or unknown incompatibility flags.
    pub garbage: u64,
    /// A header promised more bytes than the datagram holds.
    pub truncated: u64,
    /// Longer than `MAX_DATAGRAM`.
    pub oversized: u64,
    /// Checksum wrong (corrupted, or a message this dialect does not know).
    pub bad_crc: u64,
    /// MAVLink 1 where only MAVLink 2 is accepted.
    pub mavlink1: u64,
    /// Signing is on and the frame was unsigned or its signature did not verify.
    pub unsigned: u64,
    /// Empty datagrams.
    pub empty: u64,
}

impl Counters {
    /// Everything dropped.
    pub fn dropped(&self) -> u64 {
        self.garbage
            + self.truncated
            + self.oversized
            + self.bad_crc
            + self.mavlink1
            + self.unsigned
            + self.empty
    }

    /// One-line summary for STATUSTEXT and logs ("drop N: g… t… o… c… v… u…", under 50
    /// characters with a four-letter prefix for counts up to six digits): garbage (incl. empty),
    /// truncated, oversized, bad CRC, MAVLink 1, unsigned.
    pub fn summary(&self) -> String {
        format!(
            "drop {}: g{} t{} o{} c{} v{} u{}",
            self.dropped(),
            self.garbage + self.empty,
            self.truncated,
            self.oversized,
            self.bad_crc,
            self.mavlink1,
            self.unsigned
        )
    }
}

/// Why one datagram was dropped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reject {
    Empty,
    Oversized,
    Garbage,
    Truncated,
    BadCrc,
    Mavlink1,
    Unsigned,
}

/// One valid frame.
#[derive(Clone, Debug)]
pub struct Frame {
    pub version: MavlinkVersion,
    pub header: MavHeader,
    pub msgid: u32,
    pub signed: bool,
    /// The frame exactly as on the wire (for the tlog).
    pub raw: Vec<u8>,
    /// The payload, zero-extended by nothing: as received.
    pub payload: Vec<u8>,
    /// Decoded message; `None` when the CRC was right but a field did not decode (e.g. a command id
    /// from another dialect), so the caller can still answer it.
    pub message: Option<MavMessage>,
}

/// Splits and validates datagrams.
pub struct Decoder {
    /// Accept MAVLink 1 frames (ground-control link without signing: pymavlink starts in v1).
    pub accept_v1: bool,
    signing: Option<SigningData>,
    pub counters: Counters,
}

impl Decoder {
    pub fn new(accept_v1: bool, signing_key: Option<[u8; 32]>) -> Self {
        Decoder {
            accept_v1,
            signing: signing_key
                .map(|k| SigningData::from_config(SigningConfig::new(k, 0, true, false))),
            counters: Counters::default(),
        }
    }

    pub fn signing(&self) -> bool {
        self.signing.is_some()
    }

    /// Decode one datagram into its frames, or count and drop it whole.
    pub fn decode(&mut self, data: &[u8]) -> Result<Vec<Frame>, Reject> {
        let r = self.decode_inner(data);
        let c = &mut self.counters;
        match &r {
            Ok(frames) => {
                c.accepted += 1;
                c.frames += frames.len() as u64;
            }
            Err(Reject::Empty) => c.empty += 1,
            Err(Reject::Oversized) => c.oversized += 1,
            Err(Reject::Garbage) => c.garbage += 1,
            Err(Reject::Truncated) => c.truncated += 1,
            Err(Reject::BadCrc) => c.bad_crc += 1,
            Err(Reject::Mavlink1) => c.mavlink1 += 1,
            Err(Reject::Unsigned) => c.unsigned += 1,
        }
        r
    }

    fn decode_inner(&self, data: &[u8]) -> Result<Vec<Frame>, Reject> {
        if data.is_empty() {
            return Err(Reject::Empty);
        }
        if data.len() > MAX_DATAGRAM {
            return Err(Reject::Oversized);
        }
        let mut frames = Vec::new();
        let mut off = 0;
        while off < data.len() {
            let rest = &data[off..];
            let (frame, len) = match rest[0] {
                STX_V2 => self.decode_v2(rest)?,
                STX_V1 => self.decode_v1(rest)?,
                _ => return Err(Reject::Garbage),
            };
            frames.push(frame);
            off += len;
        }
        Ok(frames)
    }

    fn decode_v2(&self, b: &[u8]) -> Result<(Frame, usize), Reject> {
        if b.len() < 12 {
            return Err(Reject::Truncated);
        }
        let plen = b[1] as usize;
        let incompat = b[2];
        // Only the signing flag is understood (32-bit system ids are refused: we are system 1).
        if incompat & !IFLAG_SIGNED != 0 {
            return Err(Reject::Garbage);
        }
        let signed = incompat & IFLAG_SIGNED != 0;
        let len = 10 + plen + 2 + if signed { SIGNATURE_LEN } else { 0 };
        if b.len() < len {
            return Err(Reject::Truncated);
        }
        let mut buf = [0u8; mavlink::consts::MAX_FRAME_SIZE];
        buf[..len].copy_from_slice(&b[..len]);
        let raw = MAVLinkV2MessageRaw::from_bytes_unparsed(buf);
        if !raw.has_valid_crc::<MavMessage>() {
            return Err(Reject::BadCrc);
        }
        if let Some(sd) = &self.signing {
            if !sd.verify_signature(&raw) {
                return Err(Reject::Unsigned);
            }
        }
        let msgid = raw.message_id();
        let payload = raw.payload().to_vec();
        let message = MavMessage::parse(MavlinkVersion::V2, msgid, &payload).ok();
        let header = MavHeader {
            system_id: raw.system_id(),
            component_id: raw.component_id(),
            sequence: raw.sequence(),
        };
        Ok((
            Frame {
                version: MavlinkVersion::V2,
                header,
                msgid,
                signed,
                raw: b[..len].to_vec(),
                payload,
                message,
            },
            len,
        ))
    }

    fn decode_v1(&self, b: &[u8]) -> Result<(Frame, usize), Reject> {
        if !self.accept_v1 || self.signing.is_some() {
            return Err(Reject::Mavlink1);
        }
        if b.len() < 8 {
            return Err(Reject::Truncated);
        }
        let plen = b[1] as usize;
        let len = 6 + plen + 2;
        if b.len() < len {
            return Err(Reject::Truncated);
        }
        let msgid = b[5] as u32;
        let crc = mavlink::calculate_crc(&b[1..6 + plen], MavMessage::extra_crc(msgid));
        if crc != u16::from_le_bytes([b[6 + plen], b[7 + plen]]) {
            return Err(Reject::BadCrc);
        }
        let payload = b[6..6 + plen].to_vec();
        let message = MavMessage::parse(MavlinkVersion::V1, msgid, &payload).ok();
        Ok((
            Frame {
                version: MavlinkVersion::V1,
                header: MavHeader {
                    system_id: b[3] as u32,
                    component_id: b[4],
                    sequence: b[2],
                },
                msgid,
                signed: false,
                raw: b[..len].to_vec(),
                payload,
                message,
            },
            len,
        ))
    }
}

/// Writes MAVLink 2 frames as one system/component.
pub struct Encoder {
    pub system_id: u8,
    pub component_id: u8,
    sequence: u8,
    signing: Option<SigningData>,
}

impl Encoder {
    pub fn new(system_id: u8, component_id: u8, signing_key: Option<[u8; 32]>) -> Self {
        Encoder {
            system_id,
            component_id,
            sequence: 0,
            signing: signing_key
                .map(|k| SigningData::from_config(SigningConfig::new(k, 0, true, false))),
        }
    }

    /// Append one frame carrying `msg` to `out`.
    pub fn encode(&mut self, msg: &MavMessage, out: &mut Vec<u8>) {
        let mut payload = [0u8; 255];
        let n = msg.ser(MavlinkVersion::V2, &mut payload);
        let id = msg.message_id();
        self.encode_payload(id, MavMessage::extra_crc(id), &payload[..n], out);
    }

    /// Append a frame from a raw payload (for answers the typed dialect cannot express, such as the
    /// COMMAND_ACK of a command id it does not know). Trailing zeros are truncated as MAVLink 2 does.
    pub fn encode_payload(&mut self, msgid: u32, extra_crc: u8, payload: &[u8], out: &mut Vec<u8>) {
        let mut n = payload.len().min(255);
        while n > 1 && payload[n - 1] == 0 {
            n -= 1;
        }
        let signed = self.signing.is_some();
        let mut buf = [0u8; mavlink::consts::MAX_FRAME_SIZE];
        let id = msgid.to_le_bytes();
        buf[..10].copy_from_slice(&[
            STX_V2,
            n as u8,
            if signed { IFLAG_SIGNED } else { 0 },
            0,
            self.sequence,
            self.system_id,
            self.component_id,
            id[0],
            id[1],
            id[2],
        ]);
        self.sequence = self.sequence.wrapping_add(1);
        buf[10..10 + n].copy_from_slice(&payload[..n]);
        let crc = mavlink::calculate_crc(&buf[1..10 + n], extra_crc);
        buf[10 + n..12 + n].copy_from_slice(&crc.to_le_bytes());
        let mut len = 12 + n;
        if let Some(sd) = &self.signing {
            let mut raw = MAVLinkV2MessageRaw::from_bytes_unparsed(buf);
            sd.sign_message(&mut raw);
            buf = raw.into_inner();
            len += SIGNATURE_LEN;
        }
        out.extend_from_slice(&buf[..len]);
    }
}

/// Parse a 32-byte signing key from 64 hex digits.
pub fn key_from_hex(s: &str) -> Result<[u8; 32], String> {
    let s = s.trim();
    if s.len() != 64 || !s.bytes().all(|c| c.is_ascii_hexdigit()) {
        return Err("a signing key is 64 hex digits (32 bytes)".into());
    }
    let mut k = [0u8; 32];
    for (i, byte) in k.iter_mut().enumerate() {
        *byte = u8::from_str_radix(&s[2 * i..2 * i + 2], 16).map_err(|e| e.to_string())?;
    }
    Ok(k)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::*;

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 4,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_GENERIC,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        })
    }

    #[test]
    fn frames_round_trip_and_several_fit_in_one_datagram() {
        let mut enc = Encoder::new(1, 1, None);
        let mut out = Vec::new();
        enc.encode(&heartbeat(), &mut out);
        enc.encode(&heartbeat(), &mut out);
        let mut dec = Decoder::new(false, None);
        let frames = dec.decode(&out).unwrap();
        assert_eq!(frames.len(), 2);
        assert_eq!(frames[1].header.sequence, 1);
        assert_eq!(frames[0].header.system_id, 1);
        assert!(matches!(frames[0].message, Some(MavMessage::HEARTBEAT(_))));
        assert_eq!(frames[0].raw.len() + frames[1].raw.len(), out.len());
        // The same bytes through rust-mavlink's own reader.
        let mut r = mavlink::MavlinkReader::new(&out[..]);
        let (_, m) = r.read_message::<MavMessage>(MavlinkVersion::V2).unwrap();
        assert!(matches!(m, MavMessage::HEARTBEAT(_)));
    }

    #[test]
    fn junk_after_a_valid_frame_drops_the_whole_datagram() {
        let mut enc = Encoder::new(1, 1, None);
        let mut out = Vec::new();
        enc.encode(&heartbeat(), &mut out);
        let mut dec = Decoder::new(false, None);
        let mut bad = out.clone();
        bad.push(0x42);
        assert_eq!(dec.decode(&bad).unwrap_err(), Reject::Garbage);
        let mut flipped = out.clone();
        flipped[12] ^= 0x10;
        assert_eq!(dec.decode(&flipped).unwrap_err(), Reject::BadCrc);
        assert_eq!(
            dec.decode(&out[..out.len() - 1]).unwrap_err(),
            Reject::Truncated
        );
        assert_eq!(dec.decode(&[]).unwrap_err(), Reject::Empty);
        assert_eq!(
            dec.decode(&vec![0xFD; MAX_DATAGRAM + 1]).unwrap_err(),
            Reject::Oversized
        );
        assert_eq!(dec.counters.dropped(), 5);
        assert_eq!(dec.counters.accepted, 0);
    }

    #[test]
    fn mavlink1_only_where_allowed() {
        let mut v1 = Vec::new();
        mavlink::write_v1_msg(
            &mut v1,
            MavHeader {
                system_id: 255,
                component_id: 0,
                sequence: 3,
            },
            &heartbeat(),
        )
        .unwrap();
        assert_eq!(
            Decoder::new(false, None).decode(&v1).unwrap_err(),
            Reject::Mavlink1
        );
        let f = Decoder::new(true, None).decode(&v1).unwrap();
        assert_eq!(f[0].version, MavlinkVersion::V1);
        assert_eq!(f[0].header.system_id, 255);
        assert!(matches!(f[0].message, Some(MavMessage::HEARTBEAT(_))));
    }

    #[test]
    fn signing_rejects_unsigned_and_wrong_keys() {
        let key = [7u8; 32];
        let mut signed = Vec::new();
        Encoder::new(255, 190, Some(key)).encode(&heartbeat(), &mut signed);
        let mut plain = Vec::new();
        Encoder::new(255, 190, None).encode(&heartbeat(), &mut plain);
        let mut other = Vec::new();
        Encoder::new(255, 190, Some([8u8; 32])).encode(&heartbeat(), &mut other);
        let mut dec = Decoder::new(true, Some(key));
        let f = dec.decode(&signed).unwrap();
        assert!(f[0].signed);
        assert_eq!(dec.decode(&plain).unwrap_err(), Reject::Unsigned);
        assert_eq!(dec.decode(&other).unwrap_err(), Reject::Unsigned);
        // Replaying the same signed frame is refused (timestamps must increase).
        assert_eq!(dec.decode(&signed).unwrap_err(), Reject::Unsigned);
        // A decoder without a key still reads signed frames.
        assert!(Decoder::new(false, None).decode(&signed).is_ok());
        assert!(key_from_hex(&"ab".repeat(32)).is_ok());
        assert!(key_from_hex("abc").is_err());
    }

    #[test]
    fn unknown_command_ids_still_come_through_as_frames() {
        // COMMAND_LONG with command 31999 (not in common.xml): CRC valid, message not decodable.
        let mut payload = [0u8; 33];
        payload[28..30].copy_from_slice(&31999u16.to_le_bytes());
        payload[30] = 1;
        let mut out = Vec::new();
        Encoder::new(255, 190, None).encode_payload(
            76,
            MavMessage::extra_crc(76),
            &payload,
            &mut out,
        );
        let f = Decoder::new(false, None).decode(&out).unwrap();
        assert_eq!(f[0].msgid, 76);
        assert!(f[0].message.is_none());
        assert_eq!(
            u16::from_le_bytes([f[0].payload[28], f[0].payload[29]]),
            31999
        );
    }
}
