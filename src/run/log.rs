//! Training logs for other tools (`--log tensorboard,csv`): scalars as TensorBoard event files and as a CSV.
//!
//! TensorBoard: `events.out.tfevents.<unix seconds>.mrs` in the run directory, written by the documented
//! record format (TFRecord framing: little-endian `u64` length, masked CRC-32C of the length, the bytes,
//! masked CRC-32C of the bytes) around `tensorflow.Event` protocol buffers (`wall_time` 1, `step` 2,
//! `file_version` 3, `summary` 5 with `Summary.Value { tag 1, simple_value 2 }`, `session_log` 6), encoded
//! here field by field. A resumed run opens a new file that starts with `SessionLog.START` at the step it
//! resumes from, so TensorBoard drops what the killed process logged after its last checkpoint.
//! CSV: `scalars.csv`, one row per value: `wall_s,step,tag,value`; a resumed run first cuts the rows
//! logged after its checkpoint. The step of every scalar is the run's env-step count.

use anyhow::Context;
use std::io::Write;
use std::path::{Path, PathBuf};

/// A log format of `--log`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LogFormat {
    /// TensorBoard event files (`tensorboard --logdir runs/`).
    Tensorboard,
    /// `scalars.csv` (`wall_s,step,tag,value`).
    Csv,
}

/// The CSV file of [`LogFormat::Csv`].
pub const CSV: &str = "scalars.csv";

/// Scalars written to every requested format.
pub struct ScalarLog {
    tb: Option<EventFile>,
    csv: Option<std::io::BufWriter<std::fs::File>>,
    started: std::time::Instant,
    wall_before: f64,
}

impl ScalarLog {
    /// No formats: every call is a no-op.
    pub fn none() -> ScalarLog {
        ScalarLog { tb: None, csv: None, started: std::time::Instant::now(), wall_before: 0.0 }
    }

    /// Opens the logs of `formats` in `run_dir`. `resumed_at`: the env step a resumed run continues from
    /// (rows and events after it are dropped), with the wall seconds the run had taken by then.
    pub fn open(
        run_dir: &Path,
        formats: &[LogFormat],
        resumed_at: Option<(u64, f64)>,
    ) -> anyhow::Result<Self> {
        let mut log = ScalarLog::none();
        log.wall_before = resumed_at.map_or(0.0, |(_, w)| w);
        if formats.contains(&LogFormat::Tensorboard) {
            log.tb = Some(EventFile::create(run_dir, resumed_at.map(|(s, _)| s))?);
        }
        if formats.contains(&LogFormat::Csv) {
            let path = run_dir.join(CSV);
            if let Some((step, _)) = resumed_at {
                cut_csv(&path, step)?;
            }
            let fresh = !path.exists() || std::fs::metadata(&path).map_or(true, |m| m.len() == 0);
            let file = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(&path)
                .with_context(|| format!("opening {}", path.display()))?;
            let mut w = std::io::BufWriter::new(file);
            if fresh {
                writeln!(w, "wall_s,step,tag,value")?;
            }
            log.csv = Some(w);
        }
        Ok(log)
    }

    /// Whether anything is written.
    pub fn active(&self) -> bool {
        self.tb.is_some() || self.csv.is_some()
    }

    /// One value of `tag` at env step `step`.
    pub fn scalar(&mut self, tag: &str, step: u64, value: f64) -> anyhow::Result<()> {
        let wall = self.wall_before + self.started.elapsed().as_secs_f64();
        if let Some(tb) = &mut self.tb {
            tb.scalar(tag, step, value as f32)?;
        }
        if let Some(w) = &mut self.csv {
            writeln!(w, "{wall:.3},{step},{},{value}", csv_field(tag))?;
        }
        Ok(())
    }

    /// Pushes everything written so far to the files.
    pub fn flush(&mut self) -> anyhow::Result<()> {
        if let Some(tb) = &mut self.tb {
            tb.file.flush()?;
        }
        if let Some(w) = &mut self.csv {
            w.flush()?;
        }
        Ok(())
    }
}

/// A tag as a CSV field (quoted when it holds a comma or a quote).
fn csv_field(tag: &str) -> String {
    if tag.contains([',', '"', '\n']) { format!("\"{}\"", tag.replace('"', "\"\"")) } else { tag.to_string() }
}

/// Keeps the header and the rows of `path` whose step is at most `step` (written atomically).
fn cut_csv(path: &Path, step: u64) -> anyhow::Result<()> {
    let Ok(text) = std::fs::read_to_string(path) else { return Ok(()) };
    let kept: String = text
        .lines()
        .enumerate()
        .filter(|(i, line)| {
            *i == 0 || line.split(',').nth(1).and_then(|s| s.parse::<u64>().ok()).is_some_and(|s| s <= step)
        })
        .map(|(_, line)| format!("{line}\n"))
        .collect();
    super::write_atomic(path, kept.as_bytes())
}

/// One TensorBoard event file.
struct EventFile {
    file: std::io::BufWriter<std::fs::File>,
    started: f64,
}

impl EventFile {
    fn create(run_dir: &Path, resumed_at: Option<u64>) -> anyhow::Result<EventFile> {
        let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
        // Two files opened in the same second (a quick resume) must not collide.
        let mut path: PathBuf;
        let mut k = 0u32;
        loop {
            let suffix = if k == 0 { String::new() } else { format!(".{k}") };
            path = run_dir.join(format!("events.out.tfevents.{}.mrs{suffix}", now.as_secs()));
            if !path.exists() {
                break;
            }
            k += 1;
        }
        let file = std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?;
        let mut ev = EventFile { file: std::io::BufWriter::new(file), started: now.as_secs_f64() };
        let mut first = Vec::new();
        put_double(&mut first, 1, ev.started);
        put_bytes(&mut first, 3, b"brain.Event:2");
        ev.record(&first)?;
        if let Some(step) = resumed_at {
            // SessionLog { status: START (1) }: TensorBoard purges events of a larger step seen before.
            let mut session = Vec::new();
            put_varint_field(&mut session, 1, 1);
            let mut e = Vec::new();
            put_double(&mut e, 1, ev.started);
            put_varint_field(&mut e, 2, step);
            put_bytes(&mut e, 6, &session);
            ev.record(&e)?;
        }
        Ok(ev)
    }

    fn scalar(&mut self, tag: &str, step: u64, value: f32) -> anyhow::Result<()> {
        let mut v = Vec::new();
        put_bytes(&mut v, 1, tag.as_bytes());
        put_key(&mut v, 2, 5);
        v.extend_from_slice(&value.to_le_bytes());
        let mut summary = Vec::new();
        put_bytes(&mut summary, 1, &v);
        let wall = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(self.started, |d| d.as_secs_f64());
        let mut e = Vec::new();
        put_double(&mut e, 1, wall);
        put_varint_field(&mut e, 2, step);
        put_bytes(&mut e, 5, &summary);
        self.record(&e)
    }

    /// One TFRecord: length, its masked CRC, the bytes, their masked CRC.
    fn record(&mut self, data: &[u8]) -> anyhow::Result<()> {
        let len = (data.len() as u64).to_le_bytes();
        self.file.write_all(&len)?;
        self.file.write_all(&masked_crc(&len).to_le_bytes())?;
        self.file.write_all(data)?;
        self.file.write_all(&masked_crc(data).to_le_bytes())?;
        Ok(())
    }
}

/// CRC-32C (Castagnoli), masked as TFRecord does: rotate right by 15, add 0xa282ead8.
pub fn masked_crc(data: &[u8]) -> u32 {
    const CASTAGNOLI: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISCSI);
    let c = CASTAGNOLI.checksum(data);
    c.rotate_right(15).wrapping_add(0xa282_ead8)
}

fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// A protocol-buffer field key: field number and wire type (0 varint, 1 64-bit, 2 bytes, 5 32-bit).
fn put_key(out: &mut Vec<u8>, field: u32, wire: u8) {
    put_varint(out, (u64::from(field) << 3) | u64::from(wire));
}

fn put_varint_field(out: &mut Vec<u8>, field: u32, v: u64) {
    put_key(out, field, 0);
    put_varint(out, v);
}

fn put_double(out: &mut Vec<u8>, field: u32, v: f64) {
    put_key(out, field, 1);
    out.extend_from_slice(&v.to_le_bytes());
}

fn put_bytes(out: &mut Vec<u8>, field: u32, bytes: &[u8]) {
    put_key(out, field, 2);
    put_varint(out, bytes.len() as u64);
    out.extend_from_slice(bytes);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// CRC-32C check value of the standard test string "123456789" is 0xE3069283 (RFC 3720, iSCSI);
    /// masked: rotr(0xE3069283, 15) + 0xa282ead8.
    #[test]
    fn masked_crc_matches_the_castagnoli_check_value() {
        let c: u32 = 0xE306_9283;
        assert_eq!(masked_crc(b"123456789"), c.rotate_right(15).wrapping_add(0xa282_ead8));
    }

    /// A scalar event by hand: tag "a" (field 1, 1 byte), simple_value 0.5 as fixed32 (field 2, wire 5).
    #[test]
    fn a_scalar_value_encodes_as_protobuf() {
        let mut v = Vec::new();
        put_bytes(&mut v, 1, b"a");
        put_key(&mut v, 2, 5);
        v.extend_from_slice(&0.5f32.to_le_bytes());
        assert_eq!(v, [0x0a, 0x01, b'a', 0x15, 0x00, 0x00, 0x00, 0x3f]);
        let mut big = Vec::new();
        put_varint_field(&mut big, 2, 300);
        assert_eq!(big, [0x10, 0xac, 0x02]);
    }
}
