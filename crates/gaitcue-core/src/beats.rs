//! The beat-train scheduler (SPEC §5): a pure function of decision times and cue frequencies that says
//! when every metronome beat sounds. It works in session time (seconds on the sensor clock); an audio
//! backend turns those times into sample positions.
//!
//! Rules: a train is `beats_per_train` beats, `1 / (beats_per_stride · c)` seconds apart. Its first beat
//! sounds as soon as the output allows (`decision time + output latency`). When a new train is started
//! while an older one is still playing, the older one's beats not yet sounded are dropped and the new train
//! starts one *new* interval after the last beat already sounded, so no two beats are ever closer than the
//! shorter of the two intervals.

use crate::error::{non_negative, ConfigError};
use serde::{Deserialize, Serialize};

/// Metronome parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BeatConfig {
    /// Beats in one train (the paper: 8, one per step).
    pub beats_per_train: u32,
    /// Beats per stride (2: one per step).
    pub beats_per_stride: u32,
    /// Time from a decision until a new beat can be heard (s): output latency of the audio path.
    pub output_latency_s: f64,
}

impl Default for BeatConfig {
    fn default() -> Self {
        BeatConfig {
            beats_per_train: 8,
            beats_per_stride: 2,
            output_latency_s: 0.0,
        }
    }
}

impl BeatConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.beats_per_train == 0 {
            return Err(ConfigError::invalid(
                "beats.beats_per_train",
                self.beats_per_train,
                "must be >= 1",
            ));
        }
        if self.beats_per_stride == 0 {
            return Err(ConfigError::invalid(
                "beats.beats_per_stride",
                self.beats_per_stride,
                "must be >= 1",
            ));
        }
        non_negative("beats.output_latency_s", self.output_latency_s)
    }
}

/// One train of beats: beat i sounds at `first_beat_t_s + i · interval_s`, i < `n_beats`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CueTrain {
    /// Sequence number of the train in the session, from 0.
    pub train: u32,
    /// Cue frequency (stride Hz).
    pub cue_hz: f64,
    pub first_beat_t_s: f64,
    pub interval_s: f64,
    pub n_beats: u32,
    /// Beats of earlier trains scheduled at or after this time are cancelled (they had not sounded).
    pub cancels_from_t_s: f64,
}

impl CueTrain {
    /// Time of beat `i` (s).
    pub fn beat_t_s(&self, i: u32) -> f64 {
        self.first_beat_t_s + i as f64 * self.interval_s
    }

    /// Time of the last beat (s).
    pub fn last_beat_t_s(&self) -> f64 {
        self.beat_t_s(self.n_beats - 1)
    }
}

/// Keeps the current train and knows which of its beats have sounded by a given time.
#[derive(Debug, Clone)]
pub struct BeatScheduler {
    config: BeatConfig,
    current: Option<CueTrain>,
    /// Time of the last beat known to have sounded, from any earlier train.
    last_sounded_t_s: Option<f64>,
    next_train: u32,
}

impl BeatScheduler {
    pub fn new(config: BeatConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(BeatScheduler {
            config,
            current: None,
            last_sounded_t_s: None,
            next_train: 0,
        })
    }

    pub fn config(&self) -> &BeatConfig {
        &self.config
    }

    /// Interval between beats for cue frequency `cue_hz` (s).
    pub fn interval_s(&self, cue_hz: f64) -> f64 {
        1.0 / (self.config.beats_per_stride as f64 * cue_hz)
    }

    /// The train now scheduled, if any (it may have finished).
    pub fn current(&self) -> Option<&CueTrain> {
        self.current.as_ref()
    }

    /// Number of beats of the current train that have sounded strictly before `t_s`.
    pub fn beats_sounded_before(&self, t_s: f64) -> u32 {
        match &self.current {
            None => 0,
            Some(tr) => {
                if t_s <= tr.first_beat_t_s {
                    0
                } else {
                    let k = ((t_s - tr.first_beat_t_s) / tr.interval_s).ceil();
                    (k.max(0.0) as u32).min(tr.n_beats)
                }
            }
        }
    }

    /// Whether a train is still sounding at `t_s` (beats left, or within one interval of the last beat).
    pub fn is_playing(&self, t_s: f64) -> bool {
        self.current
            .map(|tr| t_s < tr.last_beat_t_s() + tr.interval_s)
            .unwrap_or(false)
    }

    /// Start a train at cue frequency `cue_hz` (must be > 0) for a decision made at `now_s`.
    /// Returns the train; `cancels_from_t_s` tells the output which earlier beats to drop.
    pub fn start_train(&mut self, now_s: f64, cue_hz: f64) -> CueTrain {
        let ready = now_s + self.config.output_latency_s;
        let interval = self.interval_s(cue_hz);
        if let Some(prev) = self.current {
            let sounded = self.beats_sounded_before(ready);
            if sounded > 0 {
                self.last_sounded_t_s = Some(prev.beat_t_s(sounded - 1));
            }
        }
        // A train replaced before its first beat sounded leaves the last beat of the one before it.
        let first = match self.last_sounded_t_s {
            Some(last) => ready.max(last + interval),
            None => ready,
        };
        let train = CueTrain {
            train: self.next_train,
            cue_hz,
            first_beat_t_s: first,
            interval_s: interval,
            n_beats: self.config.beats_per_train,
            cancels_from_t_s: ready,
        };
        self.next_train += 1;
        self.current = Some(train);
        train
    }
}

/// One scheduled beat and whether it sounded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeatFate {
    pub train: u32,
    pub beat: u32,
    pub t_s: f64,
    pub cue_hz: f64,
    /// Sounded: before the next train cancelled it and before `end_t_s`.
    pub sounded: bool,
}

/// Every beat of `trains` (in order) with whether it sounded before the next train's
/// `cancels_from_t_s` and before `end_t_s`.
pub fn beat_fates(trains: &[CueTrain], end_t_s: f64) -> impl Iterator<Item = BeatFate> + '_ {
    trains.iter().enumerate().flat_map(move |(i, tr)| {
        let stop = trains
            .get(i + 1)
            .map(|n| n.cancels_from_t_s)
            .unwrap_or(f64::INFINITY)
            .min(end_t_s);
        (0..tr.n_beats).map(move |b| {
            let t = tr.beat_t_s(b);
            BeatFate {
                train: tr.train,
                beat: b,
                t_s: t,
                cue_hz: tr.cue_hz,
                sounded: t < stop,
            }
        })
    })
}

/// Time with beats playing: each train from its first beat to one interval after its last sounded beat
/// (before `end_t_s`), clipped to `end_t_s`. `trains` in order.
pub fn cue_on_time_s(trains: &[CueTrain], end_t_s: f64) -> f64 {
    let mut fates = beat_fates(trains, end_t_s);
    let mut total = 0.0;
    for tr in trains {
        // A train's beats come in time order, so the sounded ones are its first few.
        let last = fates
            .by_ref()
            .take(tr.n_beats as usize)
            .filter(|f| f.sounded)
            .map(|f| f.t_s)
            .last();
        if let Some(last) = last {
            let span = last + tr.interval_s - tr.first_beat_t_s;
            total += span.min(end_t_s - tr.first_beat_t_s).max(0.0);
        }
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_train_is_eight_beats_at_two_per_stride() {
        let mut s = BeatScheduler::new(BeatConfig::default()).unwrap();
        let tr = s.start_train(10.0, 1.0);
        assert_eq!(tr.n_beats, 8);
        assert!((tr.interval_s - 0.5).abs() < 1e-12);
        assert!((tr.first_beat_t_s - 10.0).abs() < 1e-12);
        assert!((tr.last_beat_t_s() - 13.5).abs() < 1e-12);
    }

    #[test]
    fn latency_delays_the_first_beat() {
        let cfg = BeatConfig {
            output_latency_s: 0.05,
            ..Default::default()
        };
        let mut s = BeatScheduler::new(cfg).unwrap();
        let tr = s.start_train(1.0, 1.0);
        assert!((tr.first_beat_t_s - 1.05).abs() < 1e-12);
    }

    #[test]
    fn an_overlapping_train_drops_unplayed_beats_and_keeps_spacing() {
        let mut s = BeatScheduler::new(BeatConfig::default()).unwrap();
        let a = s.start_train(0.0, 1.0); // beats at 0, .5, 1.0, ...
        let b = s.start_train(1.2, 1.25); // last sounded 1.0; new interval 0.4 → 1.4
        assert!((b.first_beat_t_s - 1.4).abs() < 1e-12);
        assert!((b.cancels_from_t_s - 1.2).abs() < 1e-12);
        // Gap between the last sounded beat of `a` and the first of `b` is no shorter than min interval.
        assert!(b.first_beat_t_s - a.beat_t_s(2) >= a.interval_s.min(b.interval_s) - 1e-12);
        let on = cue_on_time_s(&[a, b], 100.0);
        // a: 0 → 1.0 + 0.5 = 1.5; b: 1.4 → 1.4 + 7·0.4 + 0.4 = 4.6.
        assert!((on - (1.5 + 3.2)).abs() < 1e-9, "{on}");
    }

    #[test]
    fn a_train_replaced_before_it_sounded_keeps_spacing_from_the_one_before() {
        let cfg = BeatConfig {
            output_latency_s: 0.1,
            ..Default::default()
        };
        let mut s = BeatScheduler::new(cfg).unwrap();
        let a = s.start_train(0.0, 1.0); // 0.1, 0.6, 1.1, …
        let _b = s.start_train(1.2, 2.0); // a sounded to 1.1; b would start at 1.35
        let c = s.start_train(1.21, 0.5); // b never sounded; c keeps 1 s from a's 1.1
        assert!(
            (c.first_beat_t_s - (a.beat_t_s(2) + c.interval_s)).abs() < 1e-12,
            "{c:?}"
        );
    }

    #[test]
    fn a_new_train_after_a_finished_one_still_keeps_spacing() {
        let mut s = BeatScheduler::new(BeatConfig::default()).unwrap();
        let a = s.start_train(0.0, 1.0); // last beat 3.5
        let b = s.start_train(3.6, 1.0);
        assert!(
            (b.first_beat_t_s - 4.0).abs() < 1e-12,
            "{}",
            b.first_beat_t_s
        );
        assert_eq!(a.train + 1, b.train);
        let c = s.start_train(100.0, 1.0);
        assert!((c.first_beat_t_s - 100.0).abs() < 1e-12);
    }
}
