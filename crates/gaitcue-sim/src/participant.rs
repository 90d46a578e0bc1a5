//! A simulated participant: a cadence that responds to the beats it hears, and the thigh gyroscope signal
//! of that cadence, sample by sample on a 285 Hz clock.
//!
//! # The model (one sample of dt = 1/285 s at a time)
//! 1. **Hearing.** Every beat of every train given to [`CueOutput::play`] whose time has come (beat time
//!    ≤ the sample's time) is heard, unless a later train cancelled it first. The person is never told a
//!    cue frequency: the tempo is inferred from the interval between consecutive heard beats
//!    (`c = 1 / (beats_per_stride · interval)`, one beat per step), the interval being the median of the
//!    last three intervals of the rhythm (the latest while there are fewer), so a single odd gap, such as
//!    the pause between two trains, does not change the tempo. A beat that comes more than
//!    [`MISSING_BEAT_FACTOR`] intervals (or [`MAX_BEAT_INTERVAL_S`]) after the previous one starts a new
//!    rhythm; beats closer than [`MIN_BEAT_INTERVAL_S`] merge into one. The person counts as *entrained*
//!    from the second beat of a rhythm until [`MISSING_BEAT_FACTOR`] intervals pass without a beat.
//! 2. **Goal.** At each beat of a rhythm the goal cadence becomes
//!    `f_goal = f_pref + h · D·f_pref · tanh(ρ (c − f_pref) / (D·f_pref))`: partial following ρ < 1 for
//!    small offsets, saturation at a maximum deviation D (`max_speedup_frac` above, `max_slowdown_frac`
//!    below), scaled by the habituation factor `h = floor + (1 − floor)·exp(−E / E_h)`, where E is the
//!    cumulative entrained time (s). f_pref is the preferred cadence of the current walking bout.
//! 3. **Cadence.** While entrained the cadence relaxes towards f_goal with time constant `entrain_tau_s`
//!    and E grows by dt; otherwise it relaxes back to f_pref with `drift_tau_s` (forgetting the pace)
//!    and E decays with `habituation_recovery_tau_s`. Both relaxations are exact exponentials per sample.
//! 4. **Strides.** Stride phase runs linearly through each stride. A stride's duration is fixed when it
//!    starts: `(1 / cadence) · (1 + ε)`, ε an AR(1) noise with stationary SD `stride_cv` and lag-one
//!    correlation `stride_ar1`. [`SimulatedParticipant::true_stride_hz`] is 1 / that duration.
//! 5. **Signal.** The fitted thigh Fourier series ([`crate::waveform`]) at the stride phase, its
//!    coefficients scaled by the fundamental amplitude of the stride's frequency and jittered per stride
//!    (linearly interpolated across the stride, so the signal is continuous), plus the motion-noise
//!    resonance (proportional to the amplitude), a constant bias and white sensor noise.
//!
//! Everything random comes from three ChaCha8 streams of the seed (gait, signal, walking bouts), so the
//! same traits and seed give the same samples, and the cadence does not depend on the sensor noise.

use crate::error::SimError;
use crate::traits::ParticipantTraits;
use crate::waveform::{
    fundamental_amplitude_deg_s, MotionNoise, HARMONICS, SAMPLE_RATE_HZ, THIGH_COS, THIGH_OFFSET,
    THIGH_SIN,
};
use gaitcue_core::{CueOutput, CueTrain, Sample, SampleSource};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use std::collections::VecDeque;
use std::f64::consts::TAU;

/// Longest interval between beats still heard as a rhythm (s). Beyond about 2 s people no longer hear
/// successive clicks as a pulse (the upper limit of beat perception, ~1.5–2 s); the slowest cue the
/// protocol plays (0.65 · 0.82 Hz stride, one beat per step) is 0.94 s apart.
pub const MAX_BEAT_INTERVAL_S: f64 = 2.0;

/// Beats closer than this (s) are heard as one click: nobody steps at more than 5 steps/s.
pub const MIN_BEAT_INTERVAL_S: f64 = 0.2;

/// The person notices the beats have stopped when this many intervals pass without one.
pub const MISSING_BEAT_FACTOR: f64 = 1.5;

/// A train as the participant's ears hold it: beats `next..end` are still to come.
#[derive(Debug, Clone, Copy)]
struct PendingTrain {
    train: CueTrain,
    next: u32,
    end: u32,
}

/// Fourier coefficients of one stride end (deg/s).
#[derive(Debug, Clone, Copy)]
struct Shape {
    sin: [f64; HARMONICS + 1],
    cos: [f64; HARMONICS + 1],
    offset: f64,
    /// Fundamental amplitude before jitter (deg/s): scales the motion noise.
    amplitude_deg_s: f64,
}

/// A virtual person who walks, hears beats and wears a thigh gyroscope. See the module doc for the model.
///
/// Use it as the [`SampleSource`] *and* the [`CueOutput`] of a session; call [`Self::rest`] between
/// trials. The sample stream never ends.
#[derive(Debug, Clone)]
pub struct SimulatedParticipant {
    traits: ParticipantTraits,
    beats_per_stride: u32,
    dt_s: f64,
    gait_rng: ChaCha8Rng,
    signal_rng: ChaCha8Rng,
    bout_rng: ChaCha8Rng,

    /// Index of the next sample; its time is `next_index / 285`.
    next_index: u64,
    /// The next sample starts a walking bout: do not integrate the dynamics before it.
    starting: bool,

    // Per-sample relaxation factors (1 − exp(−dt/τ)) and recovery decay exp(−dt/τ_rec).
    k_entrain: f64,
    k_drift: f64,
    recovery_decay: f64,

    bout_pref_hz: f64,
    cadence_hz: f64,
    goal_hz: f64,
    exposure_s: f64,

    stride_phase: f64,
    stride_duration_s: f64,
    stride_noise: f64,
    strides: u64,
    shape_start: Shape,
    shape_end: Shape,
    motion: MotionNoise,

    pending: VecDeque<PendingTrain>,
    last_beat_t_s: Option<f64>,
    /// The last (up to) three beat intervals of the current rhythm, oldest first (s).
    intervals_s: [f64; 3],
    /// How many of `intervals_s` belong to the current rhythm (0 = no rhythm).
    n_intervals: usize,
    heard_tempo_hz: Option<f64>,
    beats_heard: u64,
    entrained: bool,
}

impl SimulatedParticipant {
    /// A person with `traits` (validated), all randomness from `seed`. They start walking at their
    /// preferred cadence, at a random stride phase, with no habituation, at t = 0. One beat per step
    /// (2 per stride) unless [`Self::with_beats_per_stride`] says otherwise.
    pub fn new(traits: ParticipantTraits, seed: u64) -> Result<Self, SimError> {
        traits.validate()?;
        let stream = |k: u64| {
            let mut r = ChaCha8Rng::seed_from_u64(seed);
            r.set_stream(k);
            r
        };
        let dt_s = 1.0 / SAMPLE_RATE_HZ;
        let zero_shape = Shape {
            sin: [0.0; HARMONICS + 1],
            cos: [0.0; HARMONICS + 1],
            offset: 0.0,
            amplitude_deg_s: 0.0,
        };
        let mut p = SimulatedParticipant {
            traits,
            beats_per_stride: 2,
            dt_s,
            gait_rng: stream(1),
            signal_rng: stream(2),
            bout_rng: stream(3),
            next_index: 0,
            starting: true,
            k_entrain: -(-dt_s / traits.entrain_tau_s).exp_m1(),
            k_drift: -(-dt_s / traits.drift_tau_s).exp_m1(),
            recovery_decay: (-dt_s / traits.habituation_recovery_tau_s).exp(),
            bout_pref_hz: traits.preferred_stride_hz,
            cadence_hz: traits.preferred_stride_hz,
            goal_hz: traits.preferred_stride_hz,
            exposure_s: 0.0,
            stride_phase: 0.0,
            stride_duration_s: 1.0 / traits.preferred_stride_hz,
            stride_noise: 0.0,
            strides: 0,
            shape_start: zero_shape,
            shape_end: zero_shape,
            motion: MotionNoise::fitted(),
            pending: VecDeque::with_capacity(4),
            last_beat_t_s: None,
            intervals_s: [0.0; 3],
            n_intervals: 0,
            heard_tempo_hz: None,
            beats_heard: 0,
            entrained: false,
        };
        let phase = p.gait_rng.gen_range(0.0..1.0);
        p.start_bout(phase);
        Ok(p)
    }

    /// Change how many beats the person takes per stride (the protocol's `beats_per_stride`, 2 = one per
    /// step). This is what they were told in training, not the cue frequency.
    pub fn with_beats_per_stride(mut self, beats_per_stride: u32) -> Result<Self, SimError> {
        if beats_per_stride == 0 {
            return Err(SimError::InvalidArgument {
                name: "beats_per_stride",
                value: 0.0,
                why: "must be >= 1",
            });
        }
        self.beats_per_stride = beats_per_stride;
        Ok(self)
    }

    /// The person's traits.
    pub fn traits(&self) -> &ParticipantTraits {
        &self.traits
    }

    /// Simulation time (s): the timestamp of the next sample. Beats up to this time are heard when that
    /// sample is produced.
    pub fn time_s(&self) -> f64 {
        self.next_index as f64 / SAMPLE_RATE_HZ
    }

    /// Sampling rate of the simulated sensor (Hz).
    pub fn sample_rate_hz(&self) -> f64 {
        SAMPLE_RATE_HZ
    }

    /// Stride frequency the person is actually walking at now: 1 / the current stride's duration (Hz).
    pub fn true_stride_hz(&self) -> f64 {
        1.0 / self.stride_duration_s
    }

    /// Duration of the current stride (s).
    pub fn stride_duration_s(&self) -> f64 {
        self.stride_duration_s
    }

    /// The cadence state the strides are drawn around, before stride-to-stride noise (Hz).
    pub fn cadence_hz(&self) -> f64 {
        self.cadence_hz
    }

    /// Preferred cadence of the current walking bout (Hz): where the cadence drifts in silence.
    pub fn bout_preferred_hz(&self) -> f64 {
        self.bout_pref_hz
    }

    /// Strides completed since t = 0.
    pub fn strides(&self) -> u64 {
        self.strides
    }

    /// Beats heard since t = 0.
    pub fn beats_heard(&self) -> u64 {
        self.beats_heard
    }

    /// The tempo of the rhythm being heard (stride Hz), or `None` in silence.
    pub fn heard_tempo_hz(&self) -> Option<f64> {
        if self.entrained {
            self.heard_tempo_hz
        } else {
            None
        }
    }

    /// Whether the person is following beats right now.
    pub fn is_entrained(&self) -> bool {
        self.entrained
    }

    /// Cumulative entrained time, decayed by recovery (s).
    pub fn exposure_s(&self) -> f64 {
        self.exposure_s
    }

    /// Current habituation factor h in `[habituation_floor, 1]` (1 = beats fully effective).
    pub fn habituation_factor(&self) -> f64 {
        let t = &self.traits;
        t.habituation_floor
            + (1.0 - t.habituation_floor) * (-self.exposure_s / t.habituation_exposure_s).exp()
    }

    /// Where the person would settle now under continuous beats at `cue_hz` (stride Hz), at the current
    /// habituation (an oracle for analysis; the controller never sees it).
    pub fn steady_state_hz(&self, cue_hz: f64) -> f64 {
        self.traits
            .steady_state_hz(self.bout_pref_hz, cue_hz, self.habituation_factor())
    }

    /// Stop walking for `seconds` between trials: silence (every pending beat is dropped and the rhythm
    /// is forgotten), the clock advances by `seconds` (rounded to the sample grid), accumulated exposure
    /// decays with `habituation_recovery_tau_s` (partial recovery from habituation), and the person sets
    /// off again at a freshly drawn bout preferred cadence f_pref·(1 + N(0, rest_cadence_sd_frac)),
    /// from mid-swing (stride phase 0). No samples are produced for the rest.
    pub fn rest(&mut self, seconds: f64) -> Result<(), SimError> {
        if !(seconds.is_finite() && seconds >= 0.0) {
            return Err(SimError::InvalidArgument {
                name: "seconds",
                value: seconds,
                why: "must be finite and >= 0",
            });
        }
        let n = (seconds * SAMPLE_RATE_HZ).round();
        self.next_index += n as u64;
        self.exposure_s *= (-(n / SAMPLE_RATE_HZ) / self.traits.habituation_recovery_tau_s).exp();
        self.pending.clear();
        self.last_beat_t_s = None;
        self.n_intervals = 0;
        self.heard_tempo_hz = None;
        self.entrained = false;
        let sd = self.traits.rest_cadence_sd_frac;
        let z: f64 = self
            .bout_rng
            .sample::<f64, _>(StandardNormal)
            .clamp(-3.0, 3.0);
        self.bout_pref_hz = self.traits.preferred_stride_hz * (1.0 + sd * z);
        self.cadence_hz = self.bout_pref_hz;
        self.goal_hz = self.bout_pref_hz;
        self.starting = true;
        self.start_bout(0.0);
        Ok(())
    }

    /// Begin walking at the current cadence from stride phase `phase`.
    fn start_bout(&mut self, phase: f64) {
        let cv = self.traits.stride_cv;
        self.stride_noise = cv * self.gait_rng.sample::<f64, _>(StandardNormal);
        self.stride_duration_s = self.draw_duration();
        self.stride_phase = phase;
        let freq = 1.0 / self.stride_duration_s;
        self.shape_start = self.draw_shape(freq);
        self.shape_end = self.draw_shape(freq);
        let (z1, z2) = (
            self.signal_rng.sample(StandardNormal),
            self.signal_rng.sample(StandardNormal),
        );
        self.motion.start(z1, z2);
    }

    /// Duration of a stride starting now: (1 / cadence)·(1 + ε), ε kept above −0.5.
    fn draw_duration(&self) -> f64 {
        (1.0 + self.stride_noise.max(-0.5)) / self.cadence_hz
    }

    /// Advance the AR(1) stride noise by one stride.
    fn step_stride_noise(&mut self) {
        let t = &self.traits;
        let z: f64 = self.gait_rng.sample(StandardNormal);
        self.stride_noise = t.stride_ar1 * self.stride_noise
            + t.stride_cv * (1.0 - t.stride_ar1 * t.stride_ar1).sqrt() * z;
    }

    /// The waveform coefficients at the end of a stride of frequency `stride_hz`.
    fn draw_shape(&mut self, stride_hz: f64) -> Shape {
        let t = &self.traits;
        let amp = fundamental_amplitude_deg_s(
            stride_hz,
            t.gyro_amplitude_scale,
            t.amplitude_cadence_exponent,
        );
        let jitter = t.stride_shape_jitter_frac;
        let mut s = Shape {
            sin: [0.0; HARMONICS + 1],
            cos: [0.0; HARMONICS + 1],
            offset: amp * THIGH_OFFSET,
            amplitude_deg_s: amp,
        };
        for m in 1..=HARMONICS {
            let zs: f64 = self.signal_rng.sample(StandardNormal);
            let zc: f64 = self.signal_rng.sample(StandardNormal);
            s.sin[m] = amp * (THIGH_SIN[m] + jitter * zs);
            s.cos[m] = amp * (THIGH_COS[m] + jitter * zc);
        }
        s
    }

    /// Hear every beat due by `t_s`, earliest first.
    fn hear_until(&mut self, t_s: f64) {
        loop {
            // Drop finished trains, then find the earliest due beat among the rest (trains rarely overlap;
            // there are at most a few).
            self.pending.retain(|p| p.next < p.end);
            let mut best: Option<(usize, f64)> = None;
            for (i, p) in self.pending.iter().enumerate() {
                let tb = p.train.beat_t_s(p.next);
                let earlier = match best {
                    None => true,
                    Some((_, b)) => tb < b,
                };
                if tb <= t_s && earlier {
                    best = Some((i, tb));
                }
            }
            let Some((i, tb)) = best else { break };
            self.pending[i].next += 1;
            self.hear_beat(tb);
        }
    }

    /// The interval the person takes as the beat of the current rhythm (s): the median of the last three
    /// intervals once there are three (so one odd gap, e.g. between two trains, does not change the
    /// tempo), else the latest.
    fn perceived_interval_s(&self) -> Option<f64> {
        let [a, b, c] = self.intervals_s;
        match self.n_intervals {
            0 => None,
            1 | 2 => Some(c),
            _ => Some(a.min(b).max(a.max(b).min(c))),
        }
    }

    fn hear_beat(&mut self, beat_t_s: f64) {
        if let Some(prev) = self.last_beat_t_s {
            let interval = beat_t_s - prev;
            if interval < MIN_BEAT_INTERVAL_S {
                // One click with the previous one.
                return;
            }
            let stopped = self
                .perceived_interval_s()
                .is_some_and(|l| interval > MISSING_BEAT_FACTOR * l);
            if stopped || interval > MAX_BEAT_INTERVAL_S {
                // The rhythm had stopped (or never was one): this beat starts a new one.
                self.n_intervals = 0;
                self.heard_tempo_hz = None;
            } else {
                self.intervals_s = [self.intervals_s[1], self.intervals_s[2], interval];
                self.n_intervals = (self.n_intervals + 1).min(3);
                let l = self.perceived_interval_s().unwrap_or(interval);
                let tempo = 1.0 / (self.beats_per_stride as f64 * l);
                self.heard_tempo_hz = Some(tempo);
                self.goal_hz = self.steady_state_hz(tempo);
            }
        }
        self.last_beat_t_s = Some(beat_t_s);
        self.beats_heard += 1;
    }

    /// Integrate the cadence, exposure and stride phase over one sample ending at `t_s`.
    fn advance(&mut self, t_s: f64) {
        self.entrained = match (self.last_beat_t_s, self.perceived_interval_s()) {
            (Some(b), Some(iv)) => t_s - b <= MISSING_BEAT_FACTOR * iv,
            _ => false,
        };
        if self.entrained {
            self.cadence_hz += (self.goal_hz - self.cadence_hz) * self.k_entrain;
            self.exposure_s += self.dt_s;
        } else {
            self.cadence_hz += (self.bout_pref_hz - self.cadence_hz) * self.k_drift;
            self.exposure_s *= self.recovery_decay;
        }
        self.stride_phase += self.dt_s / self.stride_duration_s;
        if self.stride_phase >= 1.0 {
            let carry_s = (self.stride_phase - 1.0) * self.stride_duration_s;
            self.strides += 1;
            self.step_stride_noise();
            self.stride_duration_s = self.draw_duration();
            self.stride_phase = (carry_s / self.stride_duration_s).min(0.999_999);
            self.shape_start = self.shape_end;
            self.shape_end = self.draw_shape(1.0 / self.stride_duration_s);
        }
    }

    /// The gyroscope value at the current state (deg/s).
    fn signal_deg_s(&mut self) -> f64 {
        let w = self.stride_phase;
        let phi = w * TAU;
        let (s1, c1) = phi.sin_cos();
        let (a, b) = (&self.shape_start, &self.shape_end);
        let mut ya = a.offset;
        let mut yb = b.offset;
        let (mut s, mut c) = (s1, c1);
        for m in 1..=HARMONICS {
            if m > 1 {
                let s_next = s * c1 + c * s1;
                c = c * c1 - s * s1;
                s = s_next;
            }
            ya += a.sin[m] * s + a.cos[m] * c;
            yb += b.sin[m] * s + b.cos[m] * c;
        }
        let amp = a.amplitude_deg_s + (b.amplitude_deg_s - a.amplitude_deg_s) * w;
        let shape = ya + (yb - ya) * w;
        let t = &self.traits;
        let motion =
            t.motion_noise_frac * amp * self.motion.step(self.signal_rng.sample(StandardNormal));
        let sensor: f64 = t.sensor_noise_deg_s * self.signal_rng.sample::<f64, _>(StandardNormal);
        shape + motion + sensor + t.gyro_bias_deg_s
    }
}

impl SampleSource for SimulatedParticipant {
    /// The next thigh sample, every 1/285 s from t = 0. Never `None`.
    fn next_sample(&mut self) -> Option<Sample> {
        let t_s = self.next_index as f64 / SAMPLE_RATE_HZ;
        self.hear_until(t_s);
        if self.starting {
            self.starting = false;
            self.entrained = false;
        } else {
            self.advance(t_s);
        }
        let gyro_deg_s = self.signal_deg_s();
        self.next_index += 1;
        Some(Sample { t_s, gyro_deg_s })
    }
}

impl CueOutput for SimulatedParticipant {
    /// Queue `train` for the person's ears, first dropping every not-yet-heard beat of earlier trains at
    /// or after `train.cancels_from_t_s` (a NaN cancels nothing). Only beat times are used, never
    /// `train.cue_hz`. A train with a non-finite or non-positive interval or start only cancels.
    fn play(&mut self, train: &CueTrain) {
        let cut = train.cancels_from_t_s;
        if !cut.is_nan() {
            for p in self.pending.iter_mut() {
                while p.end > p.next && p.train.beat_t_s(p.end - 1) >= cut {
                    p.end -= 1;
                }
            }
        }
        self.pending.retain(|p| p.next < p.end);
        let usable = train.interval_s.is_finite()
            && train.interval_s > 0.0
            && train.first_beat_t_s.is_finite()
            && train.n_beats > 0;
        if usable {
            self.pending.push_back(PendingTrain {
                train: *train,
                next: 0,
                end: train.n_beats,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::traits::CohortDistribution;

    /// The default cohort's typical person.
    fn typical() -> ParticipantTraits {
        CohortDistribution::default().typical()
    }

    /// The typical person without habituation, so steady states stay put during long tests.
    fn fresh_forever() -> ParticipantTraits {
        ParticipantTraits {
            habituation_floor: 1.0,
            ..typical()
        }
    }

    /// A continuous metronome at `cue_hz` from `from_t_s` for `duration_s` (one long train).
    fn metronome(cue_hz: f64, from_t_s: f64, duration_s: f64) -> CueTrain {
        let interval_s = 1.0 / (2.0 * cue_hz);
        CueTrain {
            train: 0,
            cue_hz,
            first_beat_t_s: from_t_s,
            interval_s,
            n_beats: (duration_s / interval_s).floor() as u32,
            cancels_from_t_s: from_t_s,
        }
    }

    /// Run until `t_s`; durations (s) of the strides completed after `record_from_s`.
    fn run(p: &mut SimulatedParticipant, t_s: f64, record_from_s: f64) -> Vec<f64> {
        let mut out = Vec::new();
        while p.time_s() < t_s {
            let before = (p.strides(), p.stride_duration_s());
            let s = p.next_sample().unwrap();
            assert!(s.gyro_deg_s.is_finite());
            if p.strides() != before.0 && s.t_s >= record_from_s {
                out.push(before.1);
            }
        }
        out
    }

    fn mean_hz(durations: &[f64]) -> f64 {
        durations.len() as f64 / durations.iter().sum::<f64>()
    }

    #[test]
    fn same_seed_same_samples_other_seed_other_samples() {
        let t = CohortDistribution::default().draw(&mut ChaCha8Rng::seed_from_u64(11));
        let mut a = SimulatedParticipant::new(t, 5).unwrap();
        let mut b = SimulatedParticipant::new(t, 5).unwrap();
        let mut c = SimulatedParticipant::new(t, 6).unwrap();
        let train = metronome(1.1, 3.0, 10.0);
        a.play(&train);
        b.play(&train);
        c.play(&train);
        let mut differ = false;
        for i in 0..(285 * 20) {
            let (sa, sb, sc) = (
                a.next_sample().unwrap(),
                b.next_sample().unwrap(),
                c.next_sample().unwrap(),
            );
            assert_eq!(sa, sb, "sample {i}");
            differ |= sa.gyro_deg_s != sc.gyro_deg_s;
        }
        assert!(differ);
        assert_eq!(a.strides(), b.strides());
    }

    #[test]
    fn samples_are_on_the_285_hz_grid_from_zero() {
        let mut p = SimulatedParticipant::new(typical(), 1).unwrap();
        for n in 0..1000u64 {
            let s = p.next_sample().unwrap();
            assert_eq!(s.t_s, n as f64 / 285.0);
        }
        assert!((p.time_s() - 1000.0 / 285.0).abs() < 1e-12);
    }

    #[test]
    fn follows_partially_and_falls_short_of_a_cue_at_the_target() {
        let traits = fresh_forever();
        let f_pref = traits.preferred_stride_hz;
        for factor in [1.2, 0.8] {
            let target = factor * f_pref;
            let mut p = SimulatedParticipant::new(traits, 2).unwrap();
            p.play(&metronome(target, 5.0, 120.0));
            let d = run(&mut p, 120.0, 40.0);
            let settled = mean_hz(&d);
            let expected = traits.steady_state_hz(f_pref, target, 1.0);
            // Settles at the model's steady state (stride noise averages out over ~75 strides)...
            assert!(
                (settled - expected).abs() < 0.01 * expected,
                "{factor}: settled {settled} expected {expected}"
            );
            // ...which is partial following: moved towards the cue but short of the ±1 % band.
            let moved = (settled - f_pref) / (target - f_pref);
            assert!(moved > 0.6 && moved < 0.95, "{factor}: moved {moved}");
            assert!(
                (settled - target).abs() > 0.01 * target,
                "{factor}: {settled}"
            );
        }
    }

    #[test]
    fn a_cue_beyond_the_target_brings_the_typical_person_into_the_band() {
        let traits = fresh_forever();
        let f_pref = traits.preferred_stride_hz;
        for factor in [1.2, 0.8] {
            let target = factor * f_pref;
            let cue = traits.cue_for_steady_state_hz(f_pref, target, 1.0).unwrap();
            assert!(cue > 0.65 * f_pref && cue < 1.35 * f_pref, "cue {cue}");
            assert!((cue - f_pref).abs() > (target - f_pref).abs());
            let mut p = SimulatedParticipant::new(traits, 3).unwrap();
            p.play(&metronome(cue, 5.0, 120.0));
            let settled = mean_hz(&run(&mut p, 120.0, 40.0));
            assert!(
                (settled - target).abs() < 0.01 * target,
                "{factor}: settled {settled} target {target}"
            );
        }
    }

    #[test]
    fn entrains_within_a_few_strides() {
        let traits = fresh_forever();
        let f_pref = traits.preferred_stride_hz;
        let mut p = SimulatedParticipant::new(traits, 4).unwrap();
        p.play(&metronome(1.2 * f_pref, 10.0, 8.0 / (2.0 * 1.2 * f_pref)));
        run(&mut p, 10.0, 0.0);
        let goal = traits.steady_state_hz(f_pref, 1.2 * f_pref, 1.0);
        // Tempo known from the second beat; after 8 beats (4 strides) most of the way there.
        run(&mut p, 10.0 + 7.5 / (2.0 * 1.2 * f_pref), 0.0);
        let frac = (p.cadence_hz() - f_pref) / (goal - f_pref);
        assert!(frac > 0.8 && frac < 1.0, "reached {frac} of the way");
    }

    #[test]
    fn drifts_back_to_its_own_cadence_in_silence() {
        let traits = ParticipantTraits {
            drift_tau_s: 8.0,
            ..fresh_forever()
        };
        let f_pref = traits.preferred_stride_hz;
        let mut p = SimulatedParticipant::new(traits, 5).unwrap();
        let train = metronome(1.3 * f_pref, 2.0, 30.0);
        let last_beat = train.last_beat_t_s();
        p.play(&train);
        run(&mut p, last_beat + 0.001, 0.0);
        let dev0 = p.cadence_hz() - f_pref;
        assert!(dev0 > 0.15 * f_pref);
        // Entrainment ends 1.5 intervals after the last beat; then an exponential with τ = 8 s.
        let quiet_from = last_beat + MISSING_BEAT_FACTOR * train.interval_s;
        run(&mut p, quiet_from, 0.0);
        let dev1 = p.cadence_hz() - f_pref;
        run(&mut p, quiet_from + 8.0, 0.0);
        let ratio = (p.cadence_hz() - f_pref) / dev1;
        assert!(
            (ratio - (-1.0f64).exp()).abs() < 0.01,
            "after one τ: {ratio}"
        );
        run(&mut p, quiet_from + 40.0, 0.0);
        assert!((p.cadence_hz() - f_pref).abs() < 0.01 * dev0);
        assert!(!p.is_entrained());
        assert_eq!(p.heard_tempo_hz(), None);
    }

    #[test]
    fn some_forget_at_once_and_some_hold_the_pace() {
        let run_for = |tau: f64| {
            let traits = ParticipantTraits {
                drift_tau_s: tau,
                ..fresh_forever()
            };
            let f_pref = traits.preferred_stride_hz;
            let mut p = SimulatedParticipant::new(traits, 6).unwrap();
            let train = metronome(1.25 * f_pref, 1.0, 20.0);
            p.play(&train);
            run(&mut p, train.last_beat_t_s(), 0.0);
            let dev0 = p.cadence_hz() - f_pref;
            run(&mut p, train.last_beat_t_s() + 10.0, 0.0);
            (p.cadence_hz() - f_pref) / dev0
        };
        assert!(run_for(1.0) < 0.001);
        assert!(run_for(200.0) > 0.9);
    }

    #[test]
    fn habituation_reduces_the_effect_and_rest_partly_restores_it() {
        let traits = ParticipantTraits {
            habituation_exposure_s: 300.0,
            habituation_floor: 0.5,
            habituation_recovery_tau_s: 600.0,
            ..typical()
        };
        let f_pref = traits.preferred_stride_hz;
        let cue = 1.2 * f_pref;
        let mut p = SimulatedParticipant::new(traits, 7).unwrap();
        let effect0 = p.steady_state_hz(cue) - f_pref;
        p.play(&metronome(cue, 1.0, 600.0));
        let early = mean_hz(&run(&mut p, 60.0, 20.0)) - f_pref;
        let _ = run(&mut p, 540.0, 600.0);
        let late = mean_hz(&run(&mut p, 600.0, 560.0)) - f_pref;
        // Exposure ≈ 600 s = 2 scales: h ≈ 0.5 + 0.5·e⁻² ≈ 0.57.
        let h = p.habituation_factor();
        assert!((h - (0.5 + 0.5 * (-2.0f64).exp())).abs() < 0.01, "h {h}");
        assert!(late < 0.75 * early, "early {early} late {late}");
        assert!(late > 0.45 * effect0, "the floor keeps some effect: {late}");
        assert!((late - h * effect0).abs() < 0.1 * effect0);
        // A 10-minute rest recovers part of it, not all.
        p.rest(600.0).unwrap();
        let h_rest = p.habituation_factor();
        assert!(h_rest > h && h_rest < 1.0, "after rest {h_rest}");
        let e_expected = 600.0 * (-1.0f64).exp();
        assert!(
            (p.exposure_s() - e_expected).abs() < 5.0,
            "{}",
            p.exposure_s()
        );
    }

    #[test]
    fn large_jumps_saturate() {
        let traits = fresh_forever();
        let f = traits.preferred_stride_hz;
        let ceiling = f * (1.0 + traits.max_speedup_frac);
        let floor = f * (1.0 - traits.max_slowdown_frac);
        let s135 = traits.steady_state_hz(f, 1.35 * f, 1.0);
        let s200 = traits.steady_state_hz(f, 2.0 * f, 1.0);
        let s300 = traits.steady_state_hz(f, 3.0 * f, 1.0);
        assert!(s135 < s200 && s200 < s300 && s300 < ceiling);
        // Diminishing returns: per Hz of cue, going from 1.35·f to 2·f buys under 40 % of what the
        // first 0.35·f bought.
        let first_slope = (s135 - f) / (0.35 * f);
        let second_slope = (s200 - s135) / (0.65 * f);
        assert!(
            second_slope < 0.4 * first_slope,
            "{first_slope} {second_slope}"
        );
        assert!(traits.steady_state_hz(f, 0.2 * f, 1.0) > floor);
        // And the simulated person agrees: a cue at 2·f settles near s200, well below the cue.
        let mut p = SimulatedParticipant::new(traits, 8).unwrap();
        p.play(&metronome(1.9 * f, 1.0, 60.0));
        let settled = mean_hz(&run(&mut p, 60.0, 25.0));
        let expected = traits.steady_state_hz(f, 1.9 * f, 1.0);
        assert!(
            (settled - expected).abs() < 0.015 * expected,
            "{settled} vs {expected}"
        );
        assert!(settled < ceiling);
        assert!(traits
            .cue_for_steady_state_hz(f, 1.01 * ceiling, 1.0)
            .is_none());
    }

    #[test]
    fn stride_durations_vary_by_about_two_percent() {
        let traits = ParticipantTraits {
            stride_cv: 0.02,
            stride_ar1: 0.5,
            ..typical()
        };
        let mut p = SimulatedParticipant::new(traits, 9).unwrap();
        let d = run(&mut p, 1200.0, 0.0);
        assert!(d.len() > 1000);
        let n = d.len() as f64;
        let m = d.iter().sum::<f64>() / n;
        let var = d.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
        let cv = var.sqrt() / m;
        assert!((cv - 0.02).abs() < 0.002, "CV {cv}");
        let r1 = d.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum::<f64>() / (n - 1.0) / var;
        assert!((r1 - 0.5).abs() < 0.1, "lag-1 autocorrelation {r1}");
        // Mean cadence stays at the preferred one (no random walk).
        assert!((1.0 / m - traits.preferred_stride_hz).abs() < 0.005 * traits.preferred_stride_hz);
    }

    #[test]
    fn infers_the_tempo_from_intervals_not_from_cue_hz() {
        let traits = fresh_forever();
        let mut p = SimulatedParticipant::new(traits, 10).unwrap();
        let mut train = metronome(1.1, 1.0, 10.0);
        train.cue_hz = 99.0; // a lie the person cannot hear
        p.play(&train);
        run(&mut p, 1.0 + 0.5 * train.interval_s, 0.0);
        assert_eq!(p.beats_heard(), 1);
        assert!(!p.is_entrained(), "one beat is not a rhythm");
        run(&mut p, 1.0 + 1.5 * train.interval_s, 0.0);
        assert_eq!(p.beats_heard(), 2);
        let heard = p.heard_tempo_hz().unwrap();
        assert!((heard - 1.1).abs() < 1e-9, "heard {heard}");
    }

    #[test]
    fn beats_cancelled_by_a_later_train_are_not_heard() {
        let mut p = SimulatedParticipant::new(fresh_forever(), 11).unwrap();
        let a = CueTrain {
            train: 0,
            cue_hz: 1.0,
            first_beat_t_s: 1.0,
            interval_s: 0.5,
            n_beats: 8, // 1.0 .. 4.5
            cancels_from_t_s: 1.0,
        };
        p.play(&a);
        run(&mut p, 2.2, 0.0);
        assert_eq!(p.beats_heard(), 3); // 1.0, 1.5, 2.0
        let b = CueTrain {
            train: 1,
            cue_hz: 1.25,
            first_beat_t_s: 2.4,
            interval_s: 0.4,
            n_beats: 8, // 2.4 .. 5.2
            cancels_from_t_s: 2.2,
        };
        p.play(&b);
        run(&mut p, 10.0, 0.0);
        assert_eq!(
            p.beats_heard(),
            3 + 8,
            "a's beats from 2.5 on were cancelled"
        );
        // The last rhythm heard is b's.
        assert!(!p.is_entrained());
        let mut q = SimulatedParticipant::new(fresh_forever(), 11).unwrap();
        q.play(&a);
        q.play(&CueTrain {
            n_beats: 0,
            cancels_from_t_s: 0.0,
            ..b
        });
        run(&mut q, 10.0, 0.0);
        assert_eq!(q.beats_heard(), 0, "an empty train can cancel everything");
    }

    #[test]
    fn back_to_back_trains_keep_the_person_entrained() {
        let traits = fresh_forever();
        let f = traits.preferred_stride_hz;
        let mut p = SimulatedParticipant::new(traits, 12).unwrap();
        let iv1 = 1.0 / (2.0 * 1.1 * f);
        let a = CueTrain {
            train: 0,
            cue_hz: 1.1 * f,
            first_beat_t_s: 1.0,
            interval_s: iv1,
            n_beats: 8,
            cancels_from_t_s: 1.0,
        };
        // As the scheduler does: the next train one new interval after the last beat played.
        let iv2 = 1.0 / (2.0 * 1.2 * f);
        let b = CueTrain {
            train: 1,
            cue_hz: 1.2 * f,
            first_beat_t_s: a.last_beat_t_s() + iv2,
            interval_s: iv2,
            n_beats: 8,
            cancels_from_t_s: a.last_beat_t_s() + 0.01,
        };
        p.play(&a);
        p.play(&b);
        let mut always = true;
        while p.time_s() < b.last_beat_t_s() + 0.01 {
            p.next_sample();
            if p.time_s() > 1.0 + iv1 + 0.01 {
                always &= p.is_entrained();
            }
        }
        assert!(always);
        assert_eq!(p.beats_heard(), 16);
        assert!((p.heard_tempo_hz().unwrap() - 1.2 * f).abs() < 1e-9);
    }

    #[test]
    fn rest_is_silent_advances_the_clock_and_resets_the_pace() {
        let traits = fresh_forever();
        let f = traits.preferred_stride_hz;
        let mut p = SimulatedParticipant::new(traits, 13).unwrap();
        p.play(&metronome(1.3 * f, 1.0, 100.0));
        run(&mut p, 30.0, 0.0);
        assert!(p.cadence_hz() > 1.15 * f);
        let beats = p.beats_heard();
        let t0 = p.time_s();
        p.rest(120.0).unwrap();
        assert!((p.time_s() - (t0 + 120.0)).abs() < 0.5 / 285.0);
        // Back near the preferred cadence (within the bout-to-bout spread), silence, from mid-swing.
        assert!((p.cadence_hz() - f).abs() < 3.0 * traits.rest_cadence_sd_frac * f + 1e-12);
        assert_eq!(p.cadence_hz(), p.bout_preferred_hz());
        assert!(!p.is_entrained());
        let s = p.next_sample().unwrap();
        assert!((s.t_s - (t0 + 120.0)).abs() < 0.5 / 285.0);
        run(&mut p, t0 + 200.0, 0.0);
        assert_eq!(p.beats_heard(), beats, "the metronome stopped at the rest");
        let s2 = p.next_sample().unwrap();
        assert!((s2.t_s * 285.0 - (s2.t_s * 285.0).round()).abs() < 1e-6);
        assert!(p.rest(-1.0).is_err());
        assert!(p.rest(f64::NAN).is_err());
        // rest(0) does not repeat a timestamp.
        let before = p.next_sample().unwrap().t_s;
        p.rest(0.0).unwrap();
        assert!(p.next_sample().unwrap().t_s > before);
    }

    #[test]
    fn invalid_traits_are_rejected() {
        let ok = typical();
        assert!(SimulatedParticipant::new(ok, 0).is_ok());
        let bad = [
            ParticipantTraits {
                preferred_stride_hz: f64::NAN,
                ..ok
            },
            ParticipantTraits {
                preferred_stride_hz: 0.0,
                ..ok
            },
            ParticipantTraits {
                follow_fraction: 1.2,
                ..ok
            },
            ParticipantTraits {
                follow_fraction: 0.0,
                ..ok
            },
            ParticipantTraits {
                max_slowdown_frac: 1.0,
                ..ok
            },
            ParticipantTraits {
                entrain_tau_s: -1.0,
                ..ok
            },
            ParticipantTraits {
                drift_tau_s: f64::INFINITY,
                ..ok
            },
            ParticipantTraits {
                habituation_floor: 0.0,
                ..ok
            },
            ParticipantTraits {
                stride_cv: -0.01,
                ..ok
            },
            ParticipantTraits {
                stride_ar1: 1.0,
                ..ok
            },
            ParticipantTraits {
                sensor_noise_deg_s: -2.0,
                ..ok
            },
        ];
        for t in bad {
            match SimulatedParticipant::new(t, 0) {
                Err(SimError::InvalidTrait { .. }) => {}
                other => panic!("{t:?} accepted: {other:?}"),
            }
        }
        assert!(SimulatedParticipant::new(ok, 0)
            .unwrap()
            .with_beats_per_stride(0)
            .is_err());
    }

    #[test]
    fn beats_per_stride_changes_the_heard_tempo() {
        let mut p = SimulatedParticipant::new(fresh_forever(), 14)
            .unwrap()
            .with_beats_per_stride(1)
            .unwrap();
        p.play(&metronome(0.5, 1.0, 10.0)); // interval 1.0 s
        run(&mut p, 3.5, 0.0);
        assert!((p.heard_tempo_hz().unwrap() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn signal_amplitude_follows_the_cadence_law() {
        let rms_at = |stride_hz: f64| {
            let traits = ParticipantTraits {
                preferred_stride_hz: stride_hz,
                amplitude_cadence_exponent: 2.0,
                stride_shape_jitter_frac: 0.0,
                motion_noise_frac: 0.0,
                sensor_noise_deg_s: 0.0,
                gyro_bias_deg_s: 0.0,
                stride_cv: 0.0,
                ..typical()
            };
            let mut p = SimulatedParticipant::new(traits, 15).unwrap();
            let n = 285 * 60;
            (0..n)
                .map(|_| p.next_sample().unwrap().gyro_deg_s.powi(2))
                .sum::<f64>()
                .sqrt()
                / (n as f64).sqrt()
        };
        let ratio = rms_at(1.1) / rms_at(0.88);
        assert!((ratio - 1.25f64.powi(2)).abs() < 0.01, "ratio {ratio}");
    }

    #[test]
    fn the_clean_signal_is_the_fitted_waveform() {
        let traits = ParticipantTraits {
            stride_shape_jitter_frac: 0.0,
            motion_noise_frac: 0.0,
            sensor_noise_deg_s: 0.0,
            gyro_bias_deg_s: 0.0,
            stride_cv: 0.0,
            ..typical()
        };
        let mut p = SimulatedParticipant::new(traits, 16).unwrap();
        let amp = fundamental_amplitude_deg_s(
            traits.preferred_stride_hz,
            traits.gyro_amplitude_scale,
            traits.amplitude_cadence_exponent,
        );
        for _ in 0..2000 {
            p.next_sample();
            let y = p.signal_deg_s();
            let expect = amp * crate::waveform::thigh_shape(p.stride_phase);
            assert!((y - expect).abs() < 1e-9 * amp);
        }
    }

    #[test]
    fn the_signal_drives_the_papers_oscillator() {
        use gaitcue_core::{AdaptiveOscillator, OscillatorParams};
        let cohort = CohortDistribution::default();
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        for person in 0..6 {
            let traits = cohort.draw(&mut rng);
            let mut p = SimulatedParticipant::new(traits, 100 + person).unwrap();
            let mut osc = AdaptiveOscillator::new(OscillatorParams::default()).unwrap();
            let (mut sum_hz, mut n) = (0.0, 0u64);
            let mut durations = Vec::new();
            let mut last_t: Option<f64> = None;
            while p.time_s() < 90.0 {
                let before = (p.strides(), p.stride_duration_s());
                let s = p.next_sample().unwrap();
                let dt = last_t.map_or(1.0 / 285.0, |l| s.t_s - l);
                last_t = Some(s.t_s);
                osc.step(s.gyro_deg_s, dt);
                if s.t_s >= 20.0 {
                    sum_hz += osc.stride_hz();
                    n += 1;
                    if p.strides() != before.0 {
                        durations.push(before.1);
                    }
                }
            }
            let est = sum_hz / n as f64;
            let truth = mean_hz(&durations);
            assert!(
                (est - truth).abs() < 0.01 * truth,
                "person {person}: estimated {est} true {truth}"
            );
        }
    }

    /// The simulated signal should be as hard for the estimator as real thigh data: on the TUM
    /// recordings the paper's per-window value is off by 1–3 % and the window mean by 0.2–0.8 %
    /// (`shared/data/README.md`).
    #[test]
    fn estimator_errors_match_those_on_real_thigh_data() {
        use gaitcue_core::{Controller, ControllerConfig, StrategyKind};
        let cohort = CohortDistribution::default();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (mut inst_all, mut mean_all) = (0.0, 0.0);
        let people = 4;
        for id in 0..people {
            let mut p = SimulatedParticipant::new(cohort.draw(&mut rng), id).unwrap();
            let cfg = ControllerConfig::paper(StrategyKind::Fixed, 1.0, 1.0);
            let mut c = Controller::new(cfg).unwrap();
            c.set_cueing(false);
            let mut strides: Vec<(f64, f64)> = Vec::new(); // (end time, duration)
            let mut windows = Vec::new();
            while p.time_s() < 240.0 {
                let before = (p.strides(), p.stride_duration_s());
                let s = p.next_sample().unwrap();
                if p.strides() != before.0 {
                    strides.push((s.t_s, before.1));
                }
                if let Some(w) = c.push_sample(s.t_s, s.gyro_deg_s).window {
                    if s.t_s > 20.0 {
                        windows.push(w.window);
                    }
                }
            }
            let (mut inst, mut mean, mut n) = (0.0, 0.0, 0.0);
            for w in &windows {
                let from = w.t_s - w.duration_s;
                let d: Vec<f64> = strides
                    .iter()
                    .filter(|(t, _)| *t > from && *t <= w.t_s)
                    .map(|x| x.1)
                    .collect();
                if d.is_empty() {
                    continue;
                }
                let truth = mean_hz(&d);
                inst += (w.instant_hz - truth).abs() / truth;
                mean += (w.mean_hz - truth).abs() / truth;
                n += 1.0;
            }
            assert!(n > 40.0, "person {id}: {n} windows");
            inst_all += inst / n / people as f64;
            mean_all += mean / n / people as f64;
        }
        assert!(
            (0.008..0.035).contains(&inst_all),
            "per-window instant error {inst_all}"
        );
        assert!(
            (0.001..0.008).contains(&mean_all),
            "window-mean error {mean_all}"
        );
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
        /// Whatever trains arrive (overlapping, cancelling, odd intervals) and whenever rests come, the
        /// stream stays on the 285 Hz grid, finite, and the cadence within the person's reach.
        #[test]
        fn any_beat_schedule_keeps_the_stream_sane(
            seed in 0u64..1000,
            plays in proptest::collection::vec(
                (0.0f64..20.0, 0.05f64..2.5, 0u32..20, -1.0f64..1.0, proptest::bool::weighted(0.1)),
                0..12,
            ),
        ) {
            let traits = CohortDistribution::default().draw(&mut ChaCha8Rng::seed_from_u64(seed));
            let f = traits.preferred_stride_hz;
            let lo = f * (1.0 - traits.max_slowdown_frac) * (1.0 - 3.0 * traits.rest_cadence_sd_frac);
            let hi = f * (1.0 + traits.max_speedup_frac) * (1.0 + 3.0 * traits.rest_cadence_sd_frac);
            let mut p = SimulatedParticipant::new(traits, seed).unwrap();
            let mut last_t = -1.0;
            for (i, (at, interval_s, n_beats, cancel_shift, rest)) in plays.into_iter().enumerate() {
                if rest {
                    p.rest(at).unwrap();
                }
                let now = p.time_s();
                p.play(&CueTrain {
                    train: i as u32,
                    cue_hz: 1.0,
                    first_beat_t_s: now + 0.01 * at,
                    interval_s,
                    n_beats,
                    cancels_from_t_s: now + cancel_shift,
                });
                let until = now + at;
                while p.time_s() < until {
                    let s = p.next_sample().unwrap();
                    proptest::prop_assert!(s.t_s > last_t);
                    proptest::prop_assert!(s.gyro_deg_s.is_finite());
                    proptest::prop_assert!((s.t_s * 285.0 - (s.t_s * 285.0).round()).abs() < 1e-6);
                    last_t = s.t_s;
                    proptest::prop_assert!(p.cadence_hz() >= lo - 1e-9 && p.cadence_hz() <= hi + 1e-9);
                    let h = p.habituation_factor();
                    proptest::prop_assert!(h >= traits.habituation_floor - 1e-12 && h <= 1.0);
                }
            }
        }
    }
}
