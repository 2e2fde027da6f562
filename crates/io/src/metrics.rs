//! A run's metrics log, the one home of every training command's numbers: `metrics.jsonl` (one
//! JSON object a line, what `wiresort report` plots) and, beside it, TensorBoard event files
//! with every number of every record as a scalar (`tensorboard --logdir runs/`), both written
//! as each record arrives.
//!
//! Scalars are named after the record's keys (nested objects joined with `/`), under the
//! record's `kind` where it has one (`train/critic_loss`, `eval/success_rate`); booleans count
//! as 0/1, strings and arrays are left to the JSON.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use serde_json::Value;

pub use crate::events::EVENTS_PREFIX;
use crate::events::EventWriter;
use crate::{OutputError, io_err};

/// The metrics file of a run directory.
pub const METRICS_JSONL: &str = "metrics.jsonl";

static TENSORBOARD: AtomicBool = AtomicBool::new(true);

/// Whether training commands of this process write TensorBoard event files (default: yes;
/// `wiresort --no-tensorboard` turns them off).
pub fn set_tensorboard(on: bool) {
    TENSORBOARD.store(on, Ordering::Relaxed);
}

/// Whether training commands of this process write TensorBoard event files.
pub fn tensorboard() -> bool {
    TENSORBOARD.load(Ordering::Relaxed)
}

/// What of an existing `metrics.jsonl` a run keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kept {
    /// Nothing: a new run.
    Nothing,
    /// The first `n` lines (a resumed run that logs once per epoch).
    Lines(usize),
    /// The first `n` bytes (a resumed run that recorded the file's length at its checkpoint).
    Bytes(u64),
}

/// An open metrics log.
pub struct MetricsLog {
    jsonl: std::fs::File,
    path: PathBuf,
    events: Option<EventWriter>,
}

impl MetricsLog {
    /// Opens `run_dir/metrics.jsonl`, keeping `kept` of what is there (records written after a
    /// resumed run's checkpoint are dropped: the continuation writes them again), and starts an
    /// event file unless TensorBoard output is off.
    pub fn open(run_dir: &Path, kept: Kept) -> Result<Self, OutputError> {
        let path = run_dir.join(METRICS_JSONL);
        match kept {
            Kept::Nothing => {
                std::fs::write(&path, "").map_err(io_err(&path))?;
                // A run started over (`--force`) shows none of the old run's curves.
                for e in std::fs::read_dir(run_dir).map_err(io_err(run_dir))?.flatten() {
                    if e.file_name().to_string_lossy().starts_with(EVENTS_PREFIX) {
                        std::fs::remove_file(e.path()).map_err(io_err(&e.path()))?;
                    }
                }
            }
            Kept::Lines(n) => {
                let text = std::fs::read_to_string(&path).unwrap_or_default();
                let head: String = text.lines().take(n).map(|l| format!("{l}\n")).collect();
                std::fs::write(&path, head).map_err(io_err(&path))?;
            }
            Kept::Bytes(n) => {
                let f = std::fs::OpenOptions::new().write(true).open(&path).map_err(io_err(&path))?;
                f.set_len(n).map_err(io_err(&path))?;
            }
        }
        let jsonl = std::fs::OpenOptions::new().append(true).open(&path).map_err(io_err(&path))?;
        let events =
            if TENSORBOARD.load(Ordering::Relaxed) { Some(EventWriter::create(run_dir)?) } else { None };
        Ok(Self { jsonl, path, events })
    }

    /// Appends `record` (a JSON object) as a line, and its numbers as scalars at `step`.
    pub fn append(&mut self, record: &Value, step: u64) -> Result<(), OutputError> {
        writeln!(self.jsonl, "{record}").map_err(io_err(&self.path))?;
        if let Some(ev) = &mut self.events {
            let prefix = record.get("kind").and_then(Value::as_str).unwrap_or("");
            let mut scalars = Vec::new();
            flatten(prefix, record, &mut scalars);
            if !scalars.is_empty() {
                ev.scalars(step as i64, &scalars)?;
            }
        }
        Ok(())
    }

    /// Bytes of `metrics.jsonl` so far (what a checkpoint records to resume with
    /// [`Kept::Bytes`]).
    pub fn len(&self) -> Result<u64, OutputError> {
        Ok(std::fs::metadata(&self.path).map_err(io_err(&self.path))?.len())
    }

    /// Whether nothing was logged yet.
    pub fn is_empty(&self) -> Result<bool, OutputError> {
        Ok(self.len()? == 0)
    }

    /// The event file written, if any.
    pub fn event_file(&self) -> Option<&Path> {
        self.events.as_ref().map(EventWriter::path)
    }
}

/// The numbers of `v` as `(tag, value)`, tags `prefix/key/…`.
fn flatten(prefix: &str, v: &Value, out: &mut Vec<(String, f32)>) {
    let tag = |k: &str| if prefix.is_empty() { k.to_string() } else { format!("{prefix}/{k}") };
    if let Value::Object(m) = v {
        for (k, x) in m {
            match x {
                Value::Number(n) => {
                    if let Some(f) = n.as_f64() {
                        out.push((tag(k), f as f32));
                    }
                }
                Value::Bool(b) => out.push((tag(k), f32::from(u8::from(*b)))),
                Value::Object(_) => flatten(&tag(k), x, out),
                _ => {}
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reads back the (step, tag, value) scalars of an event file: TFRecord framing with both
    /// CRCs checked, then the protobuf fields [`crate::events`] writes.
    fn read_scalars(path: &Path) -> Vec<(i64, String, f32)> {
        use crate::events::masked_crc32c;
        fn varint(b: &[u8], i: &mut usize) -> u64 {
            let (mut v, mut s) = (0u64, 0);
            loop {
                let x = b[*i];
                *i += 1;
                v |= u64::from(x & 0x7f) << s;
                s += 7;
                if x < 0x80 {
                    return v;
                }
            }
        }
        let bytes = std::fs::read(path).unwrap();
        let (mut out, mut at) = (Vec::new(), 0);
        while at < bytes.len() {
            let len = u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap()) as usize;
            assert_eq!(
                u32::from_le_bytes(bytes[at + 8..at + 12].try_into().unwrap()),
                masked_crc32c(&bytes[at..at + 8])
            );
            let data = &bytes[at + 12..at + 12 + len];
            assert_eq!(
                u32::from_le_bytes(bytes[at + 12 + len..at + 16 + len].try_into().unwrap()),
                masked_crc32c(data)
            );
            at += 16 + len;
            let (mut i, mut step) = (0, 0i64);
            while i < data.len() {
                let key = varint(data, &mut i);
                match key {
                    0x09 => i += 8,
                    0x10 => step = varint(data, &mut i) as i64,
                    0x1a | 0x2a => {
                        let n = varint(data, &mut i) as usize;
                        if key == 0x2a {
                            let s = &data[i..i + n];
                            let mut j = 0;
                            while j < s.len() {
                                assert_eq!(varint(s, &mut j), 0x0a);
                                let m = varint(s, &mut j) as usize;
                                let v = &s[j..j + m];
                                let tl = v[1] as usize;
                                let tag = String::from_utf8(v[2..2 + tl].to_vec()).unwrap();
                                assert_eq!(v[2 + tl], 0x15);
                                let val = f32::from_le_bytes(v[3 + tl..7 + tl].try_into().unwrap());
                                out.push((step, tag, val));
                                j += m;
                            }
                        }
                        i += n;
                    }
                    k => panic!("unexpected field key {k}"),
                }
            }
        }
        out
    }

    #[test]
    fn records_go_to_the_jsonl_and_as_scalars_to_an_event_file() {
        let d = crate::scratch("metrics");
        let mut log = MetricsLog::open(&d, Kept::Nothing).unwrap();
        log.append(&serde_json::json!({"epoch": 1, "train_loss": 0.5, "best": true, "name": "x"}), 1)
            .unwrap();
        log.append(&serde_json::json!({"kind": "eval", "success_rate": 0.75, "q": {"mean": 2.0}}), 500)
            .unwrap();
        let text = std::fs::read_to_string(d.join(METRICS_JSONL)).unwrap();
        assert_eq!(text.lines().count(), 2);
        let s = read_scalars(log.event_file().unwrap());
        let want = [
            (1, "epoch", 1.0),
            (1, "train_loss", 0.5),
            (1, "best", 1.0),
            (500, "eval/success_rate", 0.75),
            (500, "eval/q/mean", 2.0),
        ];
        assert_eq!(s.len(), want.len(), "{s:?}");
        for ((step, tag, v), (ws, wt, wv)) in s.iter().zip(want) {
            assert_eq!((*step, tag.as_str(), *v), (ws, wt, wv));
        }
        // Resuming keeps what the checkpoint had and starts an event file of its own.
        let len = log.len().unwrap();
        drop(log);
        let mut again = MetricsLog::open(&d, Kept::Lines(1)).unwrap();
        assert_eq!(std::fs::read_to_string(d.join(METRICS_JSONL)).unwrap().lines().count(), 1);
        again.append(&serde_json::json!({"epoch": 2}), 2).unwrap();
        drop(again);
        let again = MetricsLog::open(&d, Kept::Bytes(len / 2)).unwrap();
        assert_eq!(again.len().unwrap(), len / 2);
        drop(again);
        let events = |d: &Path| {
            std::fs::read_dir(d)
                .unwrap()
                .flatten()
                .filter(|e| e.file_name().to_string_lossy().starts_with(EVENTS_PREFIX))
                .count()
        };
        assert_eq!(events(&d), 3, "one event file per process that logged");
        let _fresh = MetricsLog::open(&d, Kept::Nothing).unwrap();
        assert_eq!(events(&d), 1, "a run started over keeps none of the old curves");
        std::fs::remove_dir_all(d).ok();
    }
}
