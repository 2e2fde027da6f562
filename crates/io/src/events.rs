//! TensorBoard event files: scalars as `Event` protocol buffers in TFRecord framing, the format
//! TensorBoard (and its `EventAccumulator`) reads, written without TensorFlow.
//!
//! A file is a sequence of records `len: u64 LE · masked_crc32c(len) · data · masked_crc32c(data)`;
//! the first record's event carries `file_version = "brain.Event:2"`, every later one a
//! `Summary` of scalars at a step. Each record is flushed as it is written, so a running job
//! shows in `tensorboard --logdir` while it runs.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::{OutputError, io_err};

/// How the names of TensorBoard event files start.
pub const EVENTS_PREFIX: &str = "events.out.tfevents.";

/// CRC-32C (Castagnoli, reflected polynomial `0x82F63B78`) of `data`.
pub fn crc32c(data: &[u8]) -> u32 {
    const fn table() -> [u32; 256] {
        let mut t = [0u32; 256];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 != 0 { 0x82F6_3B78 ^ (c >> 1) } else { c >> 1 };
                k += 1;
            }
            t[i] = c;
            i += 1;
        }
        t
    }
    const TABLE: [u32; 256] = table();
    !data.iter().fold(!0u32, |c, &b| TABLE[((c ^ b as u32) & 0xff) as usize] ^ (c >> 8))
}

/// TFRecord's masked CRC: `rotate_right(crc, 15) + 0xa282ead8`.
pub fn masked_crc32c(data: &[u8]) -> u32 {
    crc32c(data).rotate_right(15).wrapping_add(0xa282_ead8)
}

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// A length-delimited protobuf field.
fn bytes_field(out: &mut Vec<u8>, field: u32, data: &[u8]) {
    varint(out, u64::from(field << 3 | 2));
    varint(out, data.len() as u64);
    out.extend_from_slice(data);
}

/// An `Event` message: `wall_time` (1, double), `step` (2, int64), then `file_version` (3) or a
/// `Summary` (5) of `Value { tag (1), simple_value (2, float) }`.
fn event(wall_time: f64, step: i64, file_version: Option<&str>, scalars: &[(String, f32)]) -> Vec<u8> {
    let mut e = Vec::new();
    e.push(1 << 3 | 1);
    e.extend_from_slice(&wall_time.to_le_bytes());
    e.push(2 << 3);
    varint(&mut e, step as u64);
    if let Some(v) = file_version {
        bytes_field(&mut e, 3, v.as_bytes());
    }
    if !scalars.is_empty() {
        let mut summary = Vec::new();
        for (tag, value) in scalars {
            let mut v = Vec::new();
            bytes_field(&mut v, 1, tag.as_bytes());
            v.push(2 << 3 | 5);
            v.extend_from_slice(&value.to_le_bytes());
            bytes_field(&mut summary, 1, &v);
        }
        bytes_field(&mut e, 5, &summary);
    }
    e
}

/// One TFRecord around `data`.
fn record(data: &[u8]) -> Vec<u8> {
    let len = (data.len() as u64).to_le_bytes();
    let mut r = Vec::with_capacity(data.len() + 16);
    r.extend_from_slice(&len);
    r.extend_from_slice(&masked_crc32c(&len).to_le_bytes());
    r.extend_from_slice(data);
    r.extend_from_slice(&masked_crc32c(data).to_le_bytes());
    r
}

fn now() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

/// An open event file of one process in a run directory.
pub struct EventWriter {
    file: std::fs::File,
    path: PathBuf,
}

impl EventWriter {
    /// Starts a new event file in `dir`: `events.out.tfevents.<unix seconds>.<host>.<pid>.<n>`,
    /// `n` counting this process's files (a resumed run adds a file of its own; TensorBoard
    /// reads them together).
    pub fn create(dir: &Path) -> Result<Self, OutputError> {
        static FILES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let n = FILES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .map(|h| h.trim().to_string())
            .unwrap_or_else(|_| "localhost".into());
        let name = format!("{}{}.{host}.{}.{n}", EVENTS_PREFIX, now() as u64, std::process::id());
        let path = dir.join(name);
        let file = std::fs::File::create_new(&path).map_err(io_err(&path))?;
        let mut w = Self { file, path };
        w.write(&event(now(), 0, Some("brain.Event:2"), &[]))?;
        Ok(w)
    }

    /// The file written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes `scalars` (tag, value) at `step` and flushes.
    pub fn scalars(&mut self, step: i64, scalars: &[(String, f32)]) -> Result<(), OutputError> {
        self.write(&event(now(), step, None, scalars))
    }

    fn write(&mut self, data: &[u8]) -> Result<(), OutputError> {
        self.file.write_all(&record(data)).and_then(|()| self.file.flush()).map_err(io_err(&self.path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_matches_its_check_value() {
        // The standard check value of CRC-32C over "123456789".
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(crc32c(b""), 0);
    }

    #[test]
    fn varints_and_events_encode_as_protobuf() {
        let mut v = Vec::new();
        varint(&mut v, 300);
        assert_eq!(v, [0xac, 0x02]);
        let e = event(1.5, 7, None, &[("loss".into(), 0.25)]);
        // wall_time, step 7, summary { value { tag "loss", simple_value 0.25 } }.
        let mut want = vec![0x09];
        want.extend_from_slice(&1.5f64.to_le_bytes());
        want.extend_from_slice(&[0x10, 7, 0x2a, 13, 0x0a, 11, 0x0a, 4, b'l', b'o', b's', b's', 0x15]);
        want.extend_from_slice(&0.25f32.to_le_bytes());
        assert_eq!(e, want);
        let r = record(&e);
        assert_eq!(u64::from_le_bytes(r[..8].try_into().unwrap()), e.len() as u64);
        assert_eq!(&r[12..12 + e.len()], &e[..]);
        assert_eq!(u32::from_le_bytes(r[r.len() - 4..].try_into().unwrap()), masked_crc32c(&e));
    }
}
