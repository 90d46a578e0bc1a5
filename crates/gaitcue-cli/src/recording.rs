//! Reading recorded IMU files (CSV with a header, as in shared/data) into samples.

use anyhow::{bail, Context, Result};
use gaitcue_core::Sample;
use std::fmt;
use std::path::Path;
use std::str::FromStr;

/// Which signal is the sagittal gyro.
#[derive(Debug, Clone, PartialEq)]
pub enum AxisSpec {
    /// One column, optionally negated.
    Column { name: String, sign: f64 },
    /// Projection of (gyr_x, gyr_y, gyr_z) onto a unit vector.
    Projection([f64; 3]),
}

impl FromStr for AxisSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if let Some(v) = s.strip_prefix("proj:") {
            let parts: Vec<f64> = v
                .split(',')
                .map(|p| p.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| {
                    format!("axis `{s}`: projection needs three numbers, e.g. proj:0.8,0.5,0.0")
                })?;
            if parts.len() != 3 {
                return Err(format!(
                    "axis `{s}`: projection needs exactly three numbers"
                ));
            }
            let n = (parts[0] * parts[0] + parts[1] * parts[1] + parts[2] * parts[2]).sqrt();
            if !(n > 0.0 && n.is_finite()) {
                return Err(format!("axis `{s}`: projection vector must be non-zero"));
            }
            return Ok(AxisSpec::Projection([
                parts[0] / n,
                parts[1] / n,
                parts[2] / n,
            ]));
        }
        let (sign, name) = match s.strip_prefix('-') {
            Some(rest) => (-1.0, rest),
            None => (1.0, s),
        };
        match name {
            "gyr_x" | "gyr_y" | "gyr_z" => Ok(AxisSpec::Column {
                name: name.to_string(),
                sign,
            }),
            _ => Err(format!(
                "unknown axis `{s}` (expected gyr_x, gyr_y, gyr_z, -gyr_x, … or proj:X,Y,Z)"
            )),
        }
    }
}

impl fmt::Display for AxisSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AxisSpec::Column { name, sign } => {
                write!(f, "{}{}", if *sign < 0.0 { "-" } else { "" }, name)
            }
            AxisSpec::Projection(v) => write!(f, "proj:{},{},{}", v[0], v[1], v[2]),
        }
    }
}

/// Units of the gyro columns; the estimator works in deg/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GyroUnits {
    DegPerS,
    RadPerS,
}

impl GyroUnits {
    pub fn to_deg_s(self, v: f64) -> f64 {
        match self {
            GyroUnits::DegPerS => v,
            GyroUnits::RadPerS => v.to_degrees(),
        }
    }
}

impl FromStr for GyroUnits {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "deg/s" | "dps" => Ok(GyroUnits::DegPerS),
            "rad/s" => Ok(GyroUnits::RadPerS),
            _ => Err(format!("unknown units `{s}` (expected deg/s or rad/s)")),
        }
    }
}

impl fmt::Display for GyroUnits {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            GyroUnits::DegPerS => "deg/s",
            GyroUnits::RadPerS => "rad/s",
        })
    }
}

/// A recording read into memory.
pub struct Recording {
    pub samples: Vec<Sample>,
}

/// Read `path`: header row, then one sample per line. Errors name the file, line and field.
pub fn read_recording(path: &Path, axis: &AxisSpec, units: GyroUnits) -> Result<Recording> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines().enumerate();
    let Some((_, header)) = lines.find(|(_, l)| !l.trim().is_empty()) else {
        bail!(
            "{}: empty file (expected a header such as t_s,gyr_x,gyr_y,gyr_z)",
            path.display()
        );
    };
    let cols: Vec<&str> = header.split(',').map(|c| c.trim()).collect();
    let find = |name: &str| -> Result<usize> {
        cols.iter().position(|c| *c == name).with_context(|| {
            format!(
                "{}:1: missing column `{name}` (header has: {})",
                path.display(),
                cols.join(",")
            )
        })
    };
    let t_col = find("t_s")?;
    let axis_cols: Vec<(usize, &str, f64)> = match axis {
        AxisSpec::Column { name, sign } => vec![(find(name)?, name.as_str(), *sign)],
        AxisSpec::Projection(v) => vec![
            (find("gyr_x")?, "gyr_x", v[0]),
            (find("gyr_y")?, "gyr_y", v[1]),
            (find("gyr_z")?, "gyr_z", v[2]),
        ],
    };
    let mut samples = Vec::with_capacity(text.len() / 40);
    for (i, line) in lines {
        let lineno = i + 1;
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').collect();
        let get = |idx: usize, name: &str| -> Result<f64> {
            let raw = fields.get(idx).map(|s| s.trim()).with_context(|| {
                format!("{}:{lineno}: field `{name}` is missing", path.display())
            })?;
            raw.parse::<f64>().with_context(|| {
                format!(
                    "{}:{lineno}: field `{name}` is not a number: `{raw}`",
                    path.display()
                )
            })
        };
        let t_s = get(t_col, "t_s")?;
        let mut g = 0.0;
        for (idx, name, w) in &axis_cols {
            g += w * get(*idx, name)?;
        }
        samples.push(Sample {
            t_s,
            gyro_deg_s: units.to_deg_s(g),
        });
    }
    if samples.is_empty() {
        bail!("{}: no samples after the header", path.display());
    }
    Ok(Recording { samples })
}
