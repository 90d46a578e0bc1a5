//! Sensor sources. Every source yields [`gaitcue_core::Sample`]s with the sensor's own timestamps and the
//! sagittal gyro in deg/s (after axis selection and unit conversion, see [`parse`]).
//!
//! Input specifications (`--input`):
//! - `file:REC.csv` — a recording with the header `t_s,gyr_x,gyr_y,gyr_z,...`, as fast as possible;
//!   `file:REC.csv?pace=realtime` (optionally `&speed=2`) replays it at the pace of its timestamps.
//! - `udp://HOST:PORT` — listen on HOST:PORT for datagrams of one or more lines (format in [`parse`]).
//! - `stdin` — the same lines on standard input.
//! - `serial:///dev/ttyX?baud=N` — the same lines from a serial port (cargo feature `serial`).
//! - `sim[:SEED]` — a simulated participant (wired by the command-line program).

pub mod file;
pub mod parse;
pub mod stream;

pub use file::FileSource;
pub use parse::{Axis, Conversion, LineFormat, Units};
pub use stream::{LiveSource, Paced};

use crate::error::{IoError, Result};
use gaitcue_core::{Sample, SampleSource};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// How a file is replayed.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Pace {
    /// As fast as the loop takes the samples.
    Fast,
    /// At the pace of the timestamps, `speed` times real time.
    Realtime { speed: f64 },
}

/// A parsed `--input`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum InputSpec {
    File { path: PathBuf, pace: Pace },
    Udp { addr: String },
    Stdin,
    Serial { path: String, baud: u32 },
    Sim { seed: Option<u64> },
}

fn split_query(s: &str) -> (&str, Vec<(&str, &str)>) {
    match s.split_once('?') {
        None => (s, Vec::new()),
        Some((base, q)) => (
            base,
            q.split('&')
                .filter(|p| !p.is_empty())
                .map(|p| p.split_once('=').unwrap_or((p, "")))
                .collect(),
        ),
    }
}

impl std::str::FromStr for InputSpec {
    type Err = IoError;
    fn from_str(s: &str) -> Result<Self> {
        let spec = s.trim();
        if spec == "stdin" || spec == "-" {
            return Ok(InputSpec::Stdin);
        }
        if spec == "sim" {
            return Ok(InputSpec::Sim { seed: None });
        }
        if let Some(seed) = spec.strip_prefix("sim:") {
            let seed = seed
                .parse::<u64>()
                .map_err(|_| IoError::spec("input", s, "the seed after sim: must be an integer"))?;
            return Ok(InputSpec::Sim { seed: Some(seed) });
        }
        if let Some(addr) = spec.strip_prefix("udp://") {
            if addr
                .rsplit_once(':')
                .and_then(|(_, p)| p.parse::<u16>().ok())
                .is_none()
            {
                return Err(IoError::spec("input", s, "expected udp://HOST:PORT"));
            }
            return Ok(InputSpec::Udp {
                addr: addr.to_string(),
            });
        }
        if let Some(rest) = spec.strip_prefix("serial://") {
            let (path, q) = split_query(rest);
            if path.is_empty() {
                return Err(IoError::spec(
                    "input",
                    s,
                    "expected serial:///dev/ttyX?baud=N",
                ));
            }
            let mut baud = 115_200;
            for (k, v) in q {
                match k {
                    "baud" => {
                        baud = v.parse().map_err(|_| {
                            IoError::spec("input", s, "baud must be a positive integer")
                        })?
                    }
                    _ => return Err(IoError::spec("input", s, format!("unknown option `{k}`"))),
                }
            }
            return Ok(InputSpec::Serial {
                path: path.to_string(),
                baud,
            });
        }
        let rest = spec.strip_prefix("file:").unwrap_or(spec);
        let rest = rest.strip_prefix("//").unwrap_or(rest);
        if !spec.starts_with("file:") && !rest.ends_with(".csv") && !rest.contains(".csv?") {
            return Err(IoError::spec(
                "input",
                s,
                "expected file:REC.csv[?pace=realtime], udp://HOST:PORT, stdin, serial:///dev/ttyX?baud=N or sim[:SEED]",
            ));
        }
        let (path, q) = split_query(rest);
        if path.is_empty() {
            return Err(IoError::spec("input", s, "no file name"));
        }
        let mut realtime = false;
        let mut speed = 1.0;
        for (k, v) in q {
            match k {
                "pace" => match v {
                    "realtime" => realtime = true,
                    "fast" => realtime = false,
                    _ => return Err(IoError::spec("input", s, "pace must be realtime or fast")),
                },
                "speed" => {
                    speed = v
                        .parse::<f64>()
                        .ok()
                        .filter(|x| x.is_finite() && *x > 0.0)
                        .ok_or_else(|| {
                            IoError::spec("input", s, "speed must be a positive number")
                        })?;
                    realtime = true;
                }
                _ => return Err(IoError::spec("input", s, format!("unknown option `{k}`"))),
            }
        }
        Ok(InputSpec::File {
            path: PathBuf::from(path),
            pace: if realtime {
                Pace::Realtime { speed }
            } else {
                Pace::Fast
            },
        })
    }
}

/// Something a source noticed that is not a sample.
#[derive(Debug, Clone, PartialEq)]
pub enum SourceEvent {
    /// The source is ready (e.g. the socket is bound); `detail` says where it listens.
    Ready { detail: String },
    /// A line was malformed and skipped; `total` counts them so far.
    Malformed {
        line: u64,
        error: parse::LineError,
        total: u64,
    },
    /// No data for `after_s` seconds of wall time; the last sample had sensor time `last_t_s`.
    Silent { after_s: f64, last_t_s: f64 },
    /// Data came back after `silent_for_s` seconds without.
    Resumed { silent_for_s: f64 },
    /// The source failed to read (the session ends).
    Error { message: String },
    /// The source ended: `eof`, `stopped` (Ctrl-C) or `closed`.
    Ended { reason: &'static str },
}

/// Receives a source's events (called on the loop's thread; keep it cheap).
pub type EventHook = Box<dyn FnMut(&SourceEvent)>;

/// Options common to every source.
#[derive(Clone)]
pub struct SourceOptions {
    pub conversion: Conversion,
    /// Sample rate (Hz) for streams without a timestamp column.
    pub rate_hz: Option<f64>,
    /// Wall time without data after which the stream is reported silent (s).
    pub silence_timeout_s: f64,
    /// Set to end the source (Ctrl-C).
    pub stop: Arc<AtomicBool>,
}

impl Default for SourceOptions {
    fn default() -> Self {
        SourceOptions {
            conversion: Conversion::default(),
            rate_hz: None,
            silence_timeout_s: 1.0,
            stop: Arc::new(AtomicBool::new(false)),
        }
    }
}

impl SourceOptions {
    pub fn line_format(&self) -> LineFormat {
        match self.rate_hz {
            Some(hz) => LineFormat::Rate(hz),
            None => LineFormat::Timestamped,
        }
    }

    pub(crate) fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

/// A source of samples with its events; what [`open`] returns.
pub trait Source: SampleSource {
    /// Install the hook that receives [`SourceEvent`]s.
    fn set_event_hook(&mut self, hook: EventHook);
    /// Malformed lines so far.
    fn malformed(&self) -> u64;
}

/// Open an input other than `sim` (which needs the simulator; see the command-line program).
pub fn open(spec: &InputSpec, opts: &SourceOptions) -> Result<Box<dyn Source>> {
    if let Some(hz) = opts.rate_hz {
        if !(hz.is_finite() && hz > 0.0) {
            return Err(IoError::spec(
                "rate",
                &hz.to_string(),
                "must be a positive number",
            ));
        }
    }
    Ok(match spec {
        InputSpec::File { path, pace } => Box::new(FileSource::open(path, *pace, opts.clone())?),
        InputSpec::Udp { addr } => Box::new(LiveSource::udp(addr, opts.clone())?),
        InputSpec::Stdin => Box::new(LiveSource::stdin(opts.clone())),
        InputSpec::Serial { path, baud } => {
            Box::new(LiveSource::serial(path, *baud, opts.clone())?)
        }
        InputSpec::Sim { .. } => {
            return Err(IoError::spec(
                "input",
                "sim",
                "the simulated participant is opened by the command-line program",
            ))
        }
    })
}

/// Sleep up to `d`, in short steps, returning early when `stop` is set. Returns false if stopped.
pub(crate) fn sleep_unless_stopped(d: Duration, stop: &AtomicBool) -> bool {
    let step = Duration::from_millis(50);
    let mut left = d;
    while left > Duration::ZERO {
        if stop.load(Ordering::Relaxed) {
            return false;
        }
        let s = left.min(step);
        std::thread::sleep(s);
        left = left.saturating_sub(s);
    }
    !stop.load(Ordering::Relaxed)
}

/// Collects a source into a vector (tests, tools).
pub fn collect<S: SampleSource + ?Sized>(src: &mut S) -> Vec<Sample> {
    let mut v = Vec::new();
    while let Some(s) = src.next_sample() {
        v.push(s);
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn input_specs() {
        assert_eq!(
            "file:a/b.csv".parse::<InputSpec>().unwrap(),
            InputSpec::File {
                path: "a/b.csv".into(),
                pace: Pace::Fast
            }
        );
        assert_eq!(
            "file:x.csv?pace=realtime".parse::<InputSpec>().unwrap(),
            InputSpec::File {
                path: "x.csv".into(),
                pace: Pace::Realtime { speed: 1.0 }
            }
        );
        assert_eq!(
            "udp://127.0.0.1:9000".parse::<InputSpec>().unwrap(),
            InputSpec::Udp {
                addr: "127.0.0.1:9000".into()
            }
        );
        assert_eq!(
            "serial:///dev/ttyUSB0?baud=9600"
                .parse::<InputSpec>()
                .unwrap(),
            InputSpec::Serial {
                path: "/dev/ttyUSB0".into(),
                baud: 9600
            }
        );
        assert_eq!(
            "sim:7".parse::<InputSpec>().unwrap(),
            InputSpec::Sim { seed: Some(7) }
        );
        assert_eq!("stdin".parse::<InputSpec>().unwrap(), InputSpec::Stdin);
        assert!("udp://nohost".parse::<InputSpec>().is_err());
        assert!("file:x.csv?pace=slow".parse::<InputSpec>().is_err());
        assert!("bogus".parse::<InputSpec>().is_err());
    }
}
