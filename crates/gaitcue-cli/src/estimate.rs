//! `gaitcue estimate`: the gait estimator over a recorded file.

use anyhow::{Context, Result};
use clap::Args;
use gaitcue_core::{CadenceMode, EstimatorConfig, GaitEstimator, SampleSource};
use gaitcue_io::input::parse::{Axis, Conversion, Units};
use gaitcue_io::input::{FileSource, Pace, Source, SourceEvent, SourceOptions};
use std::cell::RefCell;
use std::io::Write;
use std::path::PathBuf;
use std::rc::Rc;

#[derive(Args)]
pub struct EstimateArgs {
    /// Recording: CSV with a header naming `t_s` and the gyro columns (as in shared/data).
    #[arg(long)]
    pub input: PathBuf,
    /// Sagittal axis: a column (`gyr_x`, `gyr_y`, `gyr_z`), negated with a leading `-`, or a
    /// projection `proj:X,Y,Z` onto a vector in sensor axes.
    #[arg(long, default_value = "gyr_x", allow_hyphen_values = true)]
    pub axis: String,
    /// Units of the gyro columns: deg/s or rad/s.
    #[arg(long, default_value = "deg/s")]
    pub units: String,
    /// Window cadence: `instant` (the paper) or `window-mean`.
    #[arg(long, default_value = "instant")]
    pub cadence: CadenceMode,
    /// Where to write the windows (`window,t_s,stride_hz,…`); stdout gets the JSON summary.
    #[arg(long, default_value = "windows.csv")]
    pub out: PathBuf,
    /// Windows before this many seconds are left out of `mean_stride_hz` (estimator settling).
    #[arg(long, default_value_t = 15.0)]
    pub settle_s: f64,
}

pub fn run(args: EstimateArgs) -> Result<()> {
    let conversion = Conversion {
        axis: args.axis.parse::<Axis>()?,
        units: args.units.parse::<Units>()?,
    };
    let opts = SourceOptions {
        conversion,
        ..Default::default()
    };
    let mut src = FileSource::open(&args.input, Pace::Fast, opts)?;
    // A malformed line is an error here (a live stream skips it): the first one stops the estimate.
    let bad: Rc<RefCell<Option<anyhow::Error>>> = Rc::default();
    let origin = args.input.display().to_string();
    {
        let bad = bad.clone();
        src.set_event_hook(Box::new(move |e| {
            if let SourceEvent::Malformed { line, error, .. } = e {
                bad.borrow_mut()
                    .get_or_insert_with(|| error.at(&origin, *line).into());
            }
        }));
    }
    let cfg = EstimatorConfig {
        cadence: args.cadence,
        ..Default::default()
    };
    let mut est = GaitEstimator::new(cfg)?;
    let mut out = std::io::BufWriter::new(
        std::fs::File::create(&args.out)
            .with_context(|| format!("cannot create {}", args.out.display()))?,
    );
    writeln!(out, "window,t_s,stride_hz,instant_hz,mean_hz,quality")?;
    let mut t0 = None;
    let (mut n_samples, mut n_strides, mut n_windows, mut faults) = (0u64, 0u64, 0u64, 0u64);
    // Mean stride frequency: ω̂/2π averaged over the time the good windows after `settle_s` span.
    let (mut integral, mut span, mut sum, mut n_mean) = (0.0, 0.0, 0.0, 0u64);
    while let Some(s) = src.next_sample() {
        if let Some(e) = bad.borrow_mut().take() {
            return Err(e);
        }
        n_samples += 1;
        let t0 = *t0.get_or_insert(s.t_s);
        let step = est.push(s.t_s, s.gyro_deg_s);
        n_strides += u64::from(step.stride.is_some());
        faults += u64::from(step.fault.is_some());
        if let Some(w) = step.window {
            n_windows += 1;
            writeln!(
                out,
                "{},{:.4},{:.6},{:.6},{:.6},{}",
                w.index,
                w.t_s,
                w.stride_hz,
                w.instant_hz,
                w.mean_hz,
                w.quality.as_str()
            )?;
            if w.t_s - t0 >= args.settle_s && w.is_good() {
                integral += w.mean_hz * w.duration_s;
                span += w.duration_s;
                sum += w.stride_hz;
                n_mean += 1;
            }
        }
    }
    if let Some(e) = bad.borrow_mut().take() {
        return Err(e);
    }
    anyhow::ensure!(
        n_samples > 0,
        "{}: no samples after the header",
        args.input.display()
    );
    out.flush()?;
    let mean_hz = if span > 0.0 {
        integral / span
    } else {
        f64::NAN
    };
    let summary = serde_json::json!({
        "input": args.input.display().to_string(),
        "axis": args.axis,
        "units": args.units,
        "cadence": match args.cadence { CadenceMode::Instant => "instant", CadenceMode::WindowMean => "window-mean" },
        "n_samples": n_samples,
        "n_strides": n_strides,
        "n_windows": n_windows,
        "n_faults": faults,
        "mean_stride_hz": mean_hz,
        "mean_steps_per_min": gaitcue_core::steps_per_min(mean_hz),
        "mean_window_cadence_hz": if n_mean > 0 { sum / n_mean as f64 } else { f64::NAN },
        "windows_in_mean": n_mean,
        "settle_s": args.settle_s,
        "out": args.out.display().to_string(),
        "version": gaitcue_core::VERSION,
    });
    println!("{}", serde_json::to_string_pretty(&summary)?);
    Ok(())
}
