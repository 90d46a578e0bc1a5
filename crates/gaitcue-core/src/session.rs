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

/// Drive `controller` with every sample of `source` until it ends or `until_t_s` is reached, sending every
/// train to `output` and every step to `observe`. Returns the number of samples processed.
pub fn run<S, O, F>(
    controller: &mut Controller,
    source: &mut S,
    output: &mut O,
    until_t_s: f64,
    mut observe: F,
) -> u64
where
    S: SampleSource + ?Sized,
    O: CueOutput + ?Sized,
    F: FnMut(&Sample, &Step),
{
    let mut n = 0u64;
    while let Some(sample) = source.next_sample() {
        if sample.t_s >= until_t_s {
            break;
        }
        let step = controller.push_sample(sample.t_s, sample.gyro_deg_s);
        if let Some(train) = &step.train {
            output.play(train);
        }
        observe(&sample, &step);
        n += 1;
    }
    n
}
