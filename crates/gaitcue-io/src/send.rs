//! `gaitcue send`: replay a recording over UDP as a sensor would, in the stream line format
//! (see [`crate::input::parse`]), optionally at the pace of its timestamps.

use crate::error::{IoError, Result};
use crate::input::parse::{format_line, CsvColumns};
use crate::input::stream::Pacer;
use std::io::BufRead;
use std::net::UdpSocket;
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// Streamer settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SendOptions {
    /// Replay at the pace of the timestamps (`Some(speed)`), or as fast as possible.
    pub realtime_speed: Option<f64>,
    /// Samples per datagram.
    pub lines_per_datagram: usize,
    /// Leave out the timestamp column (the receiver then needs `--rate`).
    pub without_timestamps: bool,
    /// Send an `EOF` line at the end.
    pub send_eof: bool,
    /// Stop after this many seconds of recording (from its first sample).
    pub max_duration_s: Option<f64>,
}

impl Default for SendOptions {
    fn default() -> Self {
        SendOptions {
            realtime_speed: Some(1.0),
            lines_per_datagram: 1,
            without_timestamps: false,
            send_eof: true,
            max_duration_s: None,
        }
    }
}

/// What was sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SendStats {
    pub samples: u64,
    pub datagrams: u64,
    pub skipped_lines: u64,
}

/// Send the recording at `path` to `to` (`HOST:PORT`).
pub fn send_file(path: &Path, to: &str, opts: SendOptions, stop: &AtomicBool) -> Result<SendStats> {
    let f = std::fs::File::open(path).map_err(|e| IoError::file(path, e))?;
    let mut lines = std::io::BufReader::new(f).lines();
    let origin = path.display().to_string();
    let header = match lines.next() {
        Some(Ok(h)) => h,
        Some(Err(e)) => return Err(IoError::file(path, e)),
        None => {
            return Err(IoError::Parse {
                origin,
                line: 1,
                field: "t_s".into(),
                reason: "the file is empty".into(),
            })
        }
    };
    let cols = CsvColumns::from_header(&header).map_err(|e| e.at(&origin, 1))?;
    let sock = UdpSocket::bind("0.0.0.0:0").map_err(|e| IoError::io("udp socket", e))?;
    sock.connect(to)
        .map_err(|e| IoError::io(format!("cannot send to udp://{to}"), e))?;
    let mut pacer = opts.realtime_speed.map(Pacer::new);
    let mut stats = SendStats::default();
    let mut buf = String::with_capacity(256 * opts.lines_per_datagram.max(1));
    let mut in_buf = 0usize;
    let mut t0: Option<f64> = None;
    let flush = |buf: &mut String, stats: &mut SendStats| -> Result<()> {
        if !buf.is_empty() {
            // A receiver that is not up yet refuses; that datagram is lost, as with a real sensor.
            match sock.send(buf.as_bytes()) {
                Ok(_) => {}
                Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => {}
                Err(e) => return Err(IoError::io(format!("sending to udp://{to}"), e)),
            }
            stats.datagrams += 1;
            buf.clear();
        }
        Ok(())
    };
    for (i, line) in lines.enumerate() {
        let line = line.map_err(|e| IoError::file(path, e))?;
        let rec = match cols.parse(&line) {
            Ok(Some(r)) => r,
            Ok(None) => continue,
            Err(_) => {
                stats.skipped_lines += 1;
                let _ = i;
                continue;
            }
        };
        let t = rec.t_s.unwrap_or(f64::NAN);
        let start = *t0.get_or_insert(t);
        if let Some(max) = opts.max_duration_s {
            if t - start >= max {
                break;
            }
        }
        if let Some(p) = &mut pacer {
            if !p.wait(t, stop) {
                break;
            }
        }
        if opts.without_timestamps {
            use std::fmt::Write;
            let _ = writeln!(buf, "{},{},{}", rec.gyr[0], rec.gyr[1], rec.gyr[2]);
        } else {
            format_line(&mut buf, t, rec.gyr);
        }
        stats.samples += 1;
        in_buf += 1;
        if in_buf >= opts.lines_per_datagram.max(1) {
            flush(&mut buf, &mut stats)?;
            in_buf = 0;
        }
    }
    flush(&mut buf, &mut stats)?;
    if opts.send_eof {
        buf.push_str("EOF\n");
        flush(&mut buf, &mut stats)?;
    }
    Ok(stats)
}
