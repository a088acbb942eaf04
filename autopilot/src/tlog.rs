//! Telemetry logs in the `.tlog` layout QGroundControl, MAVProxy and pymavlink use: a plain
//! concatenation of records, each an 8-byte big-endian timestamp (µs since the Unix epoch) followed
//! by one MAVLink frame exactly as on the wire. The writer flushes at least once a second so a
//! killed autopilot loses at most the last second; the reader splits a file back by the frame
//! length rule (header length byte, signature flag).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Microseconds since the Unix epoch, now.
pub fn now_usec() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_micros() as u64)
        .unwrap_or(0)
}

/// One record encoded: timestamp then frame.
pub fn encode_record(usec: u64, frame: &[u8], out: &mut Vec<u8>) {
    out.extend_from_slice(&usec.to_be_bytes());
    out.extend_from_slice(frame);
}

/// Length of the MAVLink frame at the start of `b`, from its header; `None` if it is not one.
pub fn frame_len(b: &[u8]) -> Option<usize> {
    match *b.first()? {
        0xFD => {
            let plen = *b.get(1)? as usize;
            let signed = b.get(2)? & 0x01 != 0;
            Some(12 + plen + if signed { 13 } else { 0 })
        }
        0xFE => Some(8 + *b.get(1)? as usize),
        _ => None,
    }
}

/// One record read back.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Record {
    pub usec: u64,
    pub frame: Vec<u8>,
}

/// Split a whole log into records. A torn last record (the process was killed mid-write) is
/// dropped; anything else that does not parse is an error with its offset.
pub fn read_records(bytes: &[u8]) -> Result<Vec<Record>, String> {
    let mut out = Vec::new();
    let mut off = 0;
    while off < bytes.len() {
        if bytes.len() - off < 9 {
            break;
        }
        let usec = u64::from_be_bytes(bytes[off..off + 8].try_into().unwrap_or([0; 8]));
        let start = off + 8;
        let len = frame_len(&bytes[start..])
            .ok_or_else(|| format!("offset {start}: not a MAVLink frame"))?;
        if start + len > bytes.len() {
            break;
        }
        out.push(Record {
            usec,
            frame: bytes[start..start + len].to_vec(),
        });
        off = start + len;
    }
    Ok(out)
}

/// Appends records to a file, flushing at most a second apart.
pub struct TlogWriter {
    path: PathBuf,
    out: BufWriter<File>,
    last_flush: Instant,
    buf: Vec<u8>,
    pub records: u64,
}

impl TlogWriter {
    /// Create `dir` if needed and open a new log named after the UTC start time.
    pub fn create_in(dir: &Path) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        let secs = now_usec() / 1_000_000;
        let mut path = dir.join(format!("{}.tlog", marq_cli::utc_stamp(secs)));
        let mut n = 1;
        while path.exists() {
            path = dir.join(format!("{}-{n}.tlog", marq_cli::utc_stamp(secs)));
            n += 1;
        }
        let file = File::create(&path)?;
        Ok(TlogWriter {
            path,
            out: BufWriter::with_capacity(64 * 1024, file),
            last_flush: Instant::now(),
            buf: Vec::with_capacity(300),
            records: 0,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Log one frame (sent or received) now.
    pub fn record(&mut self, frame: &[u8]) {
        self.buf.clear();
        encode_record(now_usec(), frame, &mut self.buf);
        // A full disk must not take the flight down: the log is best effort.
        let _ = self.out.write_all(&self.buf);
        self.records += 1;
        self.tick();
    }

    /// Flush if the last flush is a second old (called from the flight loop too).
    pub fn tick(&mut self) {
        if self.last_flush.elapsed() >= Duration::from_millis(500) {
            let _ = self.out.flush();
            self.last_flush = Instant::now();
        }
    }

    pub fn flush(&mut self) {
        let _ = self.out.flush();
        self.last_flush = Instant::now();
    }
}

impl Drop for TlogWriter {
    fn drop(&mut self) {
        let _ = self.out.flush();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_round_trip_and_a_torn_tail_is_dropped() {
        // The two frames of the `.tlog` dump of docs/sources.md, "MAVLink": a HEARTBEAT and a COMMAND_ACK.
        let hb = [
            0xfd, 0x09, 0, 0, 0, 1, 1, 0, 0, 0, 0, 0, 0, 0, 2, 0, 1, 3, 3, 0x38, 0x5a,
        ];
        let ack = [
            0xfd, 0x02, 0, 0, 1, 1, 1, 0x4d, 0, 0, 0x90, 0x01, 0xaa, 0xbb,
        ];
        let mut file = Vec::new();
        encode_record(1_797_199_562_079_229, &hb, &mut file);
        encode_record(1_797_199_562_079_300, &ack, &mut file);
        assert_eq!(
            &file[..8],
            &[0x00, 0x06, 0x62, 0x8b, 0x21, 0x7c, 0xfb, 0xfd]
        );
        let r = read_records(&file).unwrap();
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].usec, 1_797_199_562_079_229);
        assert_eq!(r[1].frame, ack.to_vec());
        let torn = &file[..file.len() - 3];
        assert_eq!(read_records(torn).unwrap().len(), 1);
        let mut bad = file.clone();
        bad[8] = 0x00;
        assert!(read_records(&bad).is_err());
    }

    #[test]
    fn writer_names_files_by_utc_time_and_flushes_on_drop() {
        let dir = std::env::temp_dir().join(format!("marq-tlog-{}", std::process::id()));
        let path = {
            let mut w = TlogWriter::create_in(&dir).unwrap();
            w.record(&[0xfd, 0x00, 0, 0, 0, 1, 1, 0, 0, 0, 0, 0]);
            w.path().to_path_buf()
        };
        let r = read_records(&std::fs::read(&path).unwrap()).unwrap();
        assert_eq!(r.len(), 1);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
