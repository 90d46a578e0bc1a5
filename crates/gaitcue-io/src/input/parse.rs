//! Text formats of sensor data: the line format of streams, the CSV format of recordings, axis selection
//! and units. Everything here is pure and never panics on any input (property-tested).
//!
//! ## Stream line format (UDP, stdin, serial)
//! One sample per line, fields separated by commas (spaces around them are ignored), lines ended by `\n`
//! (a `\r` before it is dropped; for UDP the end of a datagram also ends a line):
//!
//! ```text
//! t_s,gyr_x,gyr_y,gyr_z        e.g.  12.3400,67.875,-88.375,-25.4375
//! ```
//! `t_s` is the sensor timestamp in seconds (any origin, increasing); `gyr_*` are the three gyroscope
//! axes in the unit chosen with `--units` (deg/s by default). Further fields (accelerometer, ...) are
//! ignored. With `--rate HZ` the stream has no timestamp column (`gyr_x,gyr_y,gyr_z`) and sample n
//! (from 0, counting valid samples) gets `t_s = n / HZ`. Empty lines, lines starting with `#` and a
//! header line (first field `t_s` or `gyr_x`) are skipped. A line `EOF` ends the stream. `nan` and `inf`
//! are accepted as numbers (the estimator reports and skips them); anything else that is not a number
//! is a malformed line: counted, reported and skipped. Lines longer than [`MAX_LINE`] bytes are malformed.

use crate::error::{IoError, Result};
use gaitcue_core::Sample;

/// Longest accepted line (bytes).
pub const MAX_LINE: usize = 4096;

/// Unit of the gyroscope values in an input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Units {
    #[default]
    #[serde(rename = "deg/s")]
    DegPerS,
    #[serde(rename = "rad/s")]
    RadPerS,
}

impl Units {
    /// Factor that turns a value in this unit into deg/s.
    pub fn to_deg_s(self) -> f64 {
        match self {
            Units::DegPerS => 1.0,
            Units::RadPerS => 180.0 / std::f64::consts::PI,
        }
    }
}

impl std::str::FromStr for Units {
    type Err = IoError;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim() {
            "deg/s" | "deg" | "dps" => Ok(Units::DegPerS),
            "rad/s" | "rad" | "rps" => Ok(Units::RadPerS),
            _ => Err(IoError::spec("units", s, "expected deg/s or rad/s")),
        }
    }
}

/// Which combination of the three gyroscope axes is the sagittal-plane rotation.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Axis {
    /// Weights of (x, y, z); a single axis is a unit vector, a projection is normalised to length 1.
    pub weights: [f64; 3],
}

impl Default for Axis {
    fn default() -> Self {
        Axis {
            weights: [1.0, 0.0, 0.0],
        }
    }
}

impl Axis {
    /// Which of (x, y, z) the axis reads.
    pub fn uses(&self) -> [bool; 3] {
        self.weights.map(|w| w != 0.0)
    }

    /// Project one gyroscope reading. Axes with weight 0 are not read (a NaN there does not matter).
    #[inline]
    pub fn project(&self, g: [f64; 3]) -> f64 {
        let mut y = 0.0;
        for (w, v) in self.weights.iter().zip(g) {
            if *w != 0.0 {
                y += w * v;
            }
        }
        y
    }
}

impl std::str::FromStr for Axis {
    type Err = IoError;
    /// `gyr_x`, `gyr_y`, `gyr_z` (also `x`, `y`, `z`), optionally signed (`-gyr_x`), or a projection
    /// vector `a,b,c` or `proj:a,b,c` (normalised).
    fn from_str(s: &str) -> Result<Self> {
        let t = s.trim();
        let t = t.strip_prefix("proj:").unwrap_or(t);
        let (sign, name) = match t.strip_prefix('-') {
            Some(rest) => (-1.0, rest),
            None => (1.0, t.strip_prefix('+').unwrap_or(t)),
        };
        let idx = match name {
            "gyr_x" | "x" => Some(0),
            "gyr_y" | "y" => Some(1),
            "gyr_z" | "z" => Some(2),
            _ => None,
        };
        if let Some(i) = idx {
            let mut weights = [0.0; 3];
            weights[i] = sign;
            return Ok(Axis { weights });
        }
        let parts: Vec<&str> = t.split(',').collect();
        if parts.len() != 3 {
            return Err(IoError::spec(
                "axis",
                s,
                "expected gyr_x, gyr_y, gyr_z (optionally with a sign) or a vector a,b,c",
            ));
        }
        let mut v = [0.0; 3];
        for (i, p) in parts.iter().enumerate() {
            v[i] = p
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| IoError::spec("axis", s, format!("`{p}` is not a number")))?;
        }
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if n < 1e-9 {
            return Err(IoError::spec("axis", s, "the vector has zero length"));
        }
        Ok(Axis {
            weights: [v[0] / n, v[1] / n, v[2] / n],
        })
    }
}

/// How gyroscope readings become the sagittal gyro in deg/s.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Conversion {
    pub axis: Axis,
    pub units: Units,
}

impl Conversion {
    #[inline]
    pub fn gyro_deg_s(&self, g: [f64; 3]) -> f64 {
        self.axis.project(g) * self.units.to_deg_s()
    }
}

/// Column layout of a stream line.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum LineFormat {
    /// `t_s,gyr_x,gyr_y,gyr_z[,...]`.
    Timestamped,
    /// `gyr_x,gyr_y,gyr_z[,...]` at a fixed sample rate (Hz).
    Rate(f64),
}

/// One reading: timestamp if the line had one, and the three gyro axes in the input unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawRecord {
    pub t_s: Option<f64>,
    pub gyr: [f64; 3],
}

/// What one line was.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Line {
    /// Blank, comment or header.
    Skip,
    Record(RawRecord),
    /// The `EOF` marker.
    End,
}

/// Why a line was rejected: the field and the reason.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LineError {
    pub field: &'static str,
    pub reason: String,
}

impl std::fmt::Display for LineError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "field `{}`: {}", self.field, self.reason)
    }
}

impl LineError {
    pub fn new(field: &'static str, reason: impl Into<String>) -> Self {
        LineError {
            field,
            reason: reason.into(),
        }
    }

    /// As an [`IoError::Parse`] naming where the line came from.
    pub fn at(&self, origin: &str, line: u64) -> IoError {
        IoError::Parse {
            origin: origin.to_string(),
            line,
            field: self.field.to_string(),
            reason: self.reason.clone(),
        }
    }
}

const FIELDS_T: [&str; 4] = ["t_s", "gyr_x", "gyr_y", "gyr_z"];
const FIELDS_G: [&str; 3] = ["gyr_x", "gyr_y", "gyr_z"];

fn number(field: &'static str, text: &str) -> std::result::Result<f64, LineError> {
    let t = text.trim();
    t.parse::<f64>().map_err(|_| {
        let shown: String = t.chars().take(24).collect();
        LineError::new(field, format!("`{shown}` is not a number"))
    })
}

/// Parse one stream line (without its line ending).
pub fn parse_line(line: &str, format: LineFormat) -> std::result::Result<Line, LineError> {
    let t = line.trim();
    if t.is_empty() || t.starts_with('#') {
        return Ok(Line::Skip);
    }
    if t == "EOF" {
        return Ok(Line::End);
    }
    let mut it = t.split(',');
    let first = it.next().unwrap_or("").trim();
    if first == "t_s" || first == "gyr_x" {
        return Ok(Line::Skip);
    }
    let names: &[&'static str] = match format {
        LineFormat::Timestamped => &FIELDS_T,
        LineFormat::Rate(_) => &FIELDS_G,
    };
    let mut vals = [0.0f64; 4];
    vals[0] = number(names[0], first)?;
    for (i, name) in names.iter().enumerate().skip(1) {
        let f = it.next().ok_or_else(|| {
            LineError::new(
                name,
                format!(
                    "missing: expected {} fields ({}), got {}",
                    names.len(),
                    names.join(","),
                    i
                ),
            )
        })?;
        vals[i] = number(name, f)?;
    }
    Ok(Line::Record(match format {
        LineFormat::Timestamped => RawRecord {
            t_s: Some(vals[0]),
            gyr: [vals[1], vals[2], vals[3]],
        },
        LineFormat::Rate(_) => RawRecord {
            t_s: None,
            gyr: [vals[0], vals[1], vals[2]],
        },
    }))
}

/// Turns records into samples: converts the gyro and gives rate-based timestamps.
#[derive(Debug, Clone)]
pub struct SampleMaker {
    pub conversion: Conversion,
    pub format: LineFormat,
    n: u64,
}

impl SampleMaker {
    pub fn new(conversion: Conversion, format: LineFormat) -> Self {
        SampleMaker {
            conversion,
            format,
            n: 0,
        }
    }

    #[inline]
    pub fn make(&mut self, r: &RawRecord) -> Sample {
        let t_s = match (r.t_s, self.format) {
            (Some(t), _) => t,
            (None, LineFormat::Rate(hz)) => self.n as f64 / hz,
            (None, LineFormat::Timestamped) => f64::NAN,
        };
        self.n += 1;
        Sample {
            t_s,
            gyro_deg_s: self.conversion.gyro_deg_s(r.gyr),
        }
    }
}

/// Splits a byte stream into lines with a fixed buffer: no line grows past [`MAX_LINE`].
#[derive(Debug)]
pub struct LineSplitter {
    buf: Vec<u8>,
    overflow: bool,
    lines: u64,
}

impl Default for LineSplitter {
    fn default() -> Self {
        Self::new()
    }
}

impl LineSplitter {
    pub fn new() -> Self {
        LineSplitter {
            buf: Vec::with_capacity(MAX_LINE),
            overflow: false,
            lines: 0,
        }
    }

    /// Lines emitted so far (the number of the last line emitted, from 1).
    pub fn lines(&self) -> u64 {
        self.lines
    }

    /// Feed bytes; `emit(line_number, line)` is called for every complete line.
    pub fn feed<F>(&mut self, bytes: &[u8], mut emit: F)
    where
        F: FnMut(u64, std::result::Result<&str, LineError>),
    {
        for &b in bytes {
            if b == b'\n' {
                self.end_line(&mut emit);
            } else if self.buf.len() < MAX_LINE {
                self.buf.push(b);
            } else {
                self.overflow = true;
            }
        }
    }

    /// End the line in progress, if any (end of a datagram or of the stream).
    pub fn flush<F>(&mut self, mut emit: F)
    where
        F: FnMut(u64, std::result::Result<&str, LineError>),
    {
        if !self.buf.is_empty() || self.overflow {
            self.end_line(&mut emit);
        }
    }

    fn end_line<F>(&mut self, emit: &mut F)
    where
        F: FnMut(u64, std::result::Result<&str, LineError>),
    {
        self.lines += 1;
        if self.overflow {
            emit(
                self.lines,
                Err(LineError::new(
                    "line",
                    format!("longer than {MAX_LINE} bytes"),
                )),
            );
        } else {
            let mut s = &self.buf[..];
            if let Some(stripped) = s.strip_suffix(b"\r") {
                s = stripped;
            }
            match std::str::from_utf8(s) {
                Ok(text) => emit(self.lines, Ok(text)),
                Err(_) => emit(self.lines, Err(LineError::new("line", "not UTF-8 text"))),
            }
        }
        self.buf.clear();
        self.overflow = false;
    }
}

/// Column positions of a recording's CSV header. A gyro column the axis does not use may be absent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CsvColumns {
    pub t_s: usize,
    pub gyr: [Option<usize>; 3],
    pub n_columns: usize,
}

impl CsvColumns {
    /// Find `t_s`, `gyr_x`, `gyr_y`, `gyr_z` in a header line; all three gyro columns are required.
    pub fn from_header(header: &str) -> std::result::Result<Self, LineError> {
        Self::from_header_for(header, [true; 3])
    }

    /// Find `t_s` and the gyro columns `needed` (x, y, z) in a header line; the others are read if there.
    pub fn from_header_for(
        header: &str,
        needed: [bool; 3],
    ) -> std::result::Result<Self, LineError> {
        let names: Vec<&str> = header.trim().split(',').map(|s| s.trim()).collect();
        let find = |n: &'static str| {
            names.iter().position(|c| *c == n).ok_or_else(|| {
                LineError::new(
                    n,
                    format!(
                        "missing from the header (expected t_s,gyr_x,gyr_y,gyr_z,...; found {})",
                        names.join(",").chars().take(80).collect::<String>()
                    ),
                )
            })
        };
        let t_s = find("t_s")?;
        let mut gyr = [None; 3];
        for (k, name) in FIELDS_G.iter().enumerate() {
            gyr[k] = match find(name) {
                Ok(i) => Some(i),
                Err(e) if needed[k] => return Err(e),
                Err(_) => None,
            };
        }
        Ok(CsvColumns {
            t_s,
            gyr,
            n_columns: names.len(),
        })
    }

    /// Parse one data line of the recording (`Ok(None)` for a blank line). An absent gyro column reads 0.
    pub fn parse(&self, line: &str) -> std::result::Result<Option<RawRecord>, LineError> {
        let t = line.trim();
        if t.is_empty() {
            return Ok(None);
        }
        let mut fields = [""; 4];
        let wanted = [Some(self.t_s), self.gyr[0], self.gyr[1], self.gyr[2]];
        let mut seen = 0usize;
        for (i, f) in t.split(',').enumerate() {
            for (k, w) in wanted.iter().enumerate() {
                if *w == Some(i) {
                    fields[k] = f;
                    seen |= 1 << k;
                }
            }
        }
        for (k, name) in FIELDS_T.iter().enumerate() {
            if wanted[k].is_some() && seen & (1 << k) == 0 {
                return Err(LineError::new(name, "missing (line has too few fields)"));
            }
        }
        let mut gyr = [0.0; 3];
        for (k, g) in gyr.iter_mut().enumerate() {
            if self.gyr[k].is_some() {
                *g = number(FIELDS_G[k], fields[k + 1])?;
            }
        }
        Ok(Some(RawRecord {
            t_s: Some(number("t_s", fields[0])?),
            gyr,
        }))
    }
}

/// Format one sample line of the stream format (`t_s,gyr_x,gyr_y,gyr_z`), with shortest round-trip
/// numbers so the receiver parses exactly the values sent.
pub fn format_line(out: &mut String, t_s: f64, gyr: [f64; 3]) {
    use std::fmt::Write;
    let _ = writeln!(out, "{},{},{},{}", t_s, gyr[0], gyr[1], gyr[2]);
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn parses_the_stream_format() {
        let l = parse_line("1.5, 10,-2,3.25,9.8", LineFormat::Timestamped).unwrap();
        assert_eq!(
            l,
            Line::Record(RawRecord {
                t_s: Some(1.5),
                gyr: [10.0, -2.0, 3.25]
            })
        );
        assert_eq!(parse_line("", LineFormat::Timestamped).unwrap(), Line::Skip);
        assert_eq!(
            parse_line("# hi", LineFormat::Timestamped).unwrap(),
            Line::Skip
        );
        assert_eq!(
            parse_line("t_s,gyr_x,gyr_y,gyr_z", LineFormat::Timestamped).unwrap(),
            Line::Skip
        );
        assert_eq!(
            parse_line("EOF", LineFormat::Timestamped).unwrap(),
            Line::End
        );
        let e = parse_line("1.0,2.0,abc,3", LineFormat::Timestamped).unwrap_err();
        assert_eq!(e.field, "gyr_y");
        let e = parse_line("1.0,2.0", LineFormat::Timestamped).unwrap_err();
        assert_eq!(e.field, "gyr_y");
        let l = parse_line("1,2,3", LineFormat::Rate(100.0)).unwrap();
        assert_eq!(
            l,
            Line::Record(RawRecord {
                t_s: None,
                gyr: [1.0, 2.0, 3.0]
            })
        );
        match parse_line("1,nan,3,4", LineFormat::Timestamped).unwrap() {
            Line::Record(r) => assert!(r.gyr[0].is_nan()),
            _ => panic!(),
        }
    }

    #[test]
    fn axes_and_units() {
        let a: Axis = "-gyr_y".parse().unwrap();
        assert_eq!(a.project([1.0, 2.0, f64::NAN]), -2.0);
        assert_eq!(
            "proj:3,0,4".parse::<Axis>().unwrap(),
            "3,0,4".parse().unwrap()
        );
        let a: Axis = "3,0,4".parse().unwrap();
        assert!((a.project([5.0, 9.0, 10.0]) - 11.0).abs() < 1e-12);
        assert!("0,0,0".parse::<Axis>().is_err());
        assert!("gyr_w".parse::<Axis>().is_err());
        let c = Conversion {
            axis: Axis::default(),
            units: "rad/s".parse().unwrap(),
        };
        assert!((c.gyro_deg_s([std::f64::consts::PI, 0.0, 0.0]) - 180.0).abs() < 1e-9);
    }

    #[test]
    fn rate_timestamps_count_valid_samples() {
        let mut m = SampleMaker::new(Conversion::default(), LineFormat::Rate(50.0));
        let r = RawRecord {
            t_s: None,
            gyr: [1.0, 0.0, 0.0],
        };
        assert_eq!(m.make(&r).t_s, 0.0);
        assert_eq!(m.make(&r).t_s, 0.02);
    }

    #[test]
    fn a_single_axis_recording_needs_only_its_column() {
        let c = CsvColumns::from_header_for("t_s,gyr_y", [false, true, false]).unwrap();
        let r = c.parse("0.5,12.5").unwrap().unwrap();
        assert_eq!(r.gyr, [0.0, 12.5, 0.0]);
        assert_eq!(
            CsvColumns::from_header_for("t_s,gyr_y", [true, false, false])
                .unwrap_err()
                .field,
            "gyr_x"
        );
        assert_eq!(
            CsvColumns::from_header("t_s,gyr_y").unwrap_err().field,
            "gyr_x"
        );
    }

    #[test]
    fn csv_header_and_lines() {
        let c = CsvColumns::from_header("t_s,gyr_x,gyr_y,gyr_z,acc_x").unwrap();
        let r = c.parse("0.01,1,2,3,4").unwrap().unwrap();
        assert_eq!(r.gyr, [1.0, 2.0, 3.0]);
        assert_eq!(c.parse("0.01,1").unwrap_err().field, "gyr_y");
        assert_eq!(c.parse("x,1,2,3").unwrap_err().field, "t_s");
        assert_eq!(
            CsvColumns::from_header("time,gyr_x").unwrap_err().field,
            "t_s"
        );
    }

    #[test]
    fn splitter_handles_crlf_long_lines_and_datagram_ends() {
        let mut s = LineSplitter::new();
        let mut got = Vec::new();
        s.feed(b"a\r\nb", |n, l| got.push((n, l.map(|x| x.to_string()))));
        s.flush(|n, l| got.push((n, l.map(|x| x.to_string()))));
        assert_eq!(got[0], (1, Ok("a".to_string())));
        assert_eq!(got[1], (2, Ok("b".to_string())));
        let long = vec![b'1'; MAX_LINE + 10];
        let mut errs = 0;
        s.feed(&long, |_, _| {});
        s.feed(b"\n1,2,3,4\n", |_, l| {
            if l.is_err() {
                errs += 1
            }
        });
        assert_eq!(errs, 1);
    }

    #[test]
    fn format_round_trips_exactly() {
        let mut s = String::new();
        format_line(&mut s, 0.01, [67.875, -88.3750, 1.0 / 3.0]);
        match parse_line(s.trim_end(), LineFormat::Timestamped).unwrap() {
            Line::Record(r) => {
                assert_eq!(r.t_s, Some(0.01));
                assert_eq!(r.gyr, [67.875, -88.375, 1.0 / 3.0]);
            }
            _ => panic!(),
        }
    }

    proptest! {
        #[test]
        fn garbage_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..3000),
                                     cut in 0usize..3000, rate in proptest::bool::ANY) {
            let fmt = if rate { LineFormat::Rate(100.0) } else { LineFormat::Timestamped };
            let mut s = LineSplitter::new();
            let mut m = SampleMaker::new(Conversion::default(), fmt);
            let cut = cut.min(bytes.len());
            let mut handle = |_: u64, l: std::result::Result<&str, LineError>| {
                if let Ok(text) = l {
                    if let Ok(Line::Record(r)) = parse_line(text, fmt) {
                        let _ = m.make(&r);
                    }
                }
            };
            s.feed(&bytes[..cut], &mut handle);
            s.feed(&bytes[cut..], &mut handle);
            s.flush(&mut handle);
        }

        #[test]
        fn garbage_text_never_panics(text in "\\PC{0,200}") {
            let _ = parse_line(&text, LineFormat::Timestamped);
            let _ = parse_line(&text, LineFormat::Rate(1.0));
            let _ = text.parse::<Axis>();
            let _ = text.parse::<Units>();
            if let Ok(c) = CsvColumns::from_header(&text) { let _ = c.parse(&text); }
            let c = CsvColumns::from_header("t_s,gyr_x,gyr_y,gyr_z").unwrap();
            let _ = c.parse(&text);
        }

        #[test]
        fn numeric_lines_round_trip(t in -1e6f64..1e6, x in -1e4f64..1e4, y in -1e4f64..1e4, z in -1e4f64..1e4) {
            let mut s = String::new();
            format_line(&mut s, t, [x, y, z]);
            prop_assert_eq!(parse_line(s.trim_end(), LineFormat::Timestamped).unwrap(),
                Line::Record(RawRecord { t_s: Some(t), gyr: [x, y, z] }));
        }
    }
}
