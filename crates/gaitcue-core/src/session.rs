//! The one loop shared by live sessions, replays and simulations: samples in, controller, trains out.

use crate::beats::CueTrain;
use crate::controller::{Controller, Step};

/// One gyroscope sample on the sensor clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Sensor timestamp (s).
    pub t_s: f64,
    /// Sagittal-plane angular velocity (deg/s).
    pub gyro_deg_s: f64,
}

/// Anything that yields samples: a file, a socket, a simulated participant.
pub trait SampleSource {
    /// The next sample, or `None` when the source has ended.
    fn next_sample(&mut self) -> Option<Sample>;
}

/// Anything that plays beat trains: a sound card, a WAV renderer, a simulated participant's ears.
pub trait CueOutput {
    /// Play `train`, first dropping any earlier beat at or after `train.cancels_from_t_s`.
    fn play(&mut self, train: &CueTrain);
}

/// One trial of the protocol: `duration_s` long, cues allowed only before `cue_until_s` (trial time).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrialPlan {
    pub duration_s: f64,
    pub cue_until_s: f64,
}

impl TrialPlan {
    /// The paper's trial: 7 min, cues in the first 6 min.
    pub const PAPER: TrialPlan = TrialPlan {
        duration_s: 420.0,
        cue_until_s: 360.0,
    };

    /// A trial without cues (the control walk).
    pub fn silent(duration_s: f64) -> Self {
        TrialPlan {
            duration_s,
            cue_until_s: 0.0,
        }
    }
}

/// What a trial produced, in sensor time (`t0_s` is the trial's first sample).
#[derive(Debug, Clone, Default)]
pub struct TrialLog {
    pub t0_s: f64,
    pub samples: u64,
    pub strides: u64,
    pub faults: u64,
    pub windows: Vec<crate::controller::WindowReport>,
    pub trains: Vec<CueTrain>,
}

/// Run one trial: drive `controller` from `source` for `plan.duration_s` of sensor time, switching
/// cueing off at `plan.cue_until_s`, sending trains to `output`. `observe` sees every sample and step
/// (a database writer, a status line); the log keeps windows and trains.
pub fn run_trial<S, O, F>(
    controller: &mut Controller,
    source: &mut S,
    output: &mut O,
    plan: TrialPlan,
    mut observe: F,
) -> TrialLog
where
    S: SampleSource + ?Sized,
    O: CueOutput + ?Sized,
    F: FnMut(&Sample, &Step),
{
    let mut log = TrialLog::default();
    let mut t0: Option<f64> = None;
    controller.set_cueing(plan.cue_until_s > 0.0);
    while let Some(sample) = source.next_sample() {
        let start = *t0.get_or_insert(sample.t_s);
        let t = sample.t_s - start;
        if t >= plan.duration_s {
            break;
        }
        let cue_allowed = t < plan.cue_until_s;
        if cue_allowed != controller.cueing() {
            controller.set_cueing(cue_allowed);
        }
        let step = controller.push_sample(sample.t_s, sample.gyro_deg_s);
        if let Some(train) = &step.train {
            output.play(train);
            log.trains.push(*train);
        }
        if step.stride.is_some() {
            log.strides += 1;
        }
        if step.fault.is_some() {
            log.faults += 1;
        }
        if let Some(w) = &step.window {
            log.windows.push(*w);
        }
        observe(&sample, &step);
        log.samples += 1;
    }
    log.t0_s = t0.unwrap_or(0.0);
    log
}
