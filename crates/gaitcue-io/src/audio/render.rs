//! The click and the renderer that places clicks at exact frames. Shared by the sound-card callback and
//! the WAV writer: no allocation, no locks, no logging after construction.

/// Frame of the output stream at which a beat at `beat_t_s` starts:
/// `round((beat_t_s − origin_t_s) · rate)`. A pure function of the schedule, so timing is testable offline.
#[inline]
pub fn beat_frame(beat_t_s: f64, origin_t_s: f64, rate_hz: u32) -> i64 {
    let f = ((beat_t_s - origin_t_s) * rate_hz as f64).round();
    if f.is_finite() {
        f.clamp(i64::MIN as f64 / 2.0, i64::MAX as f64 / 2.0) as i64
    } else {
        i64::MIN / 2
    }
}

/// Time of frame `frame` (inverse of [`beat_frame`]).
#[inline]
pub fn frame_time(frame: i64, origin_t_s: f64, rate_hz: u32) -> f64 {
    origin_t_s + frame as f64 / rate_hz as f64
}

/// Parameters of the click.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ClickConfig {
    /// Tone frequency (Hz).
    pub tone_hz: f64,
    /// Length (s).
    pub duration_s: f64,
    /// Peak amplitude (0..1).
    pub amplitude: f32,
}

impl Default for ClickConfig {
    fn default() -> Self {
        ClickConfig {
            tone_hz: 1000.0,
            duration_s: 0.025,
            amplitude: 0.8,
        }
    }
}

/// A precomputed click: a tone under a raised-cosine (Hann) envelope. Sample 0 is non-zero (the envelope
/// and the tone are taken at half-sample offsets), so a click's first frame is its onset.
#[derive(Debug, Clone)]
pub struct Click {
    samples: Box<[f32]>,
}

impl Click {
    pub fn new(cfg: ClickConfig, rate_hz: u32) -> Self {
        let n = ((cfg.duration_s * rate_hz as f64).round() as usize).max(2);
        let samples = (0..n)
            .map(|i| {
                let x = (i as f64 + 0.5) / n as f64;
                let env = 0.5 * (1.0 - (std::f64::consts::TAU * x).cos());
                let tone = (std::f64::consts::TAU * cfg.tone_hz * (i as f64 + 0.5)
                    / rate_hz as f64
                    + std::f64::consts::FRAC_PI_2)
                    .sin();
                (cfg.amplitude as f64 * env * tone) as f32
            })
            .collect();
        Click { samples }
    }

    pub fn samples(&self) -> &[f32] {
        &self.samples
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }
}

/// A beat, named by its train and index in the train.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BeatId {
    pub train: u32,
    pub beat: u32,
}

/// Commands from the loop to the renderer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Play beat `id` starting at frame `frame`.
    Beat { id: BeatId, frame: i64 },
    /// Drop every beat not yet started whose frame is at or after `frame`.
    CancelFrom { frame: i64 },
}

/// What the renderer did with a beat.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RenderEvent {
    /// The beat's first frame was written at `frame` (`frame − scheduled_frame` > 0 if it came late).
    Played {
        id: BeatId,
        frame: i64,
        scheduled_frame: i64,
    },
    Cancelled {
        id: BeatId,
        scheduled_frame: i64,
    },
    /// No free slot for the beat (more than [`SLOTS`] beats pending): dropped.
    Overflow {
        id: BeatId,
        scheduled_frame: i64,
    },
}

/// Beats the renderer can hold at once.
pub const SLOTS: usize = 64;

#[derive(Debug, Clone, Copy)]
struct Slot {
    id: BeatId,
    scheduled: i64,
    onset: i64,
    started: bool,
}

/// Mixes clicks into output buffers at exact frames.
#[derive(Debug, Clone)]
pub struct ClickRenderer {
    click: Click,
    slots: [Option<Slot>; SLOTS],
    /// First frame not yet rendered.
    next_frame: i64,
}

impl ClickRenderer {
    pub fn new(click: Click) -> Self {
        ClickRenderer {
            click,
            slots: [None; SLOTS],
            next_frame: 0,
        }
    }

    /// First frame not yet rendered.
    pub fn next_frame(&self) -> i64 {
        self.next_frame
    }

    /// Continue from frame `frame` (nothing is rendered in between).
    pub fn skip_to(&mut self, frame: i64) {
        self.next_frame = frame;
    }

    /// Beats pending or sounding.
    pub fn active(&self) -> usize {
        self.slots.iter().filter(|s| s.is_some()).count()
    }

    /// Apply one command.
    pub fn apply<F: FnMut(RenderEvent)>(&mut self, cmd: Command, mut events: F) {
        match cmd {
            Command::Beat { id, frame } => match self.slots.iter_mut().find(|s| s.is_none()) {
                Some(slot) => {
                    *slot = Some(Slot {
                        id,
                        scheduled: frame,
                        onset: frame,
                        started: false,
                    })
                }
                None => events(RenderEvent::Overflow {
                    id,
                    scheduled_frame: frame,
                }),
            },
            Command::CancelFrom { frame } => {
                for slot in self.slots.iter_mut() {
                    if let Some(s) = slot {
                        if !s.started && s.scheduled >= frame {
                            events(RenderEvent::Cancelled {
                                id: s.id,
                                scheduled_frame: s.scheduled,
                            });
                            *slot = None;
                        }
                    }
                }
            }
        }
    }

    /// Render `out` (interleaved, `channels` per frame), whose first frame is the renderer's next frame.
    /// A beat whose frame has already passed starts at the buffer's first frame and is reported late.
    pub fn render<F: FnMut(RenderEvent)>(
        &mut self,
        out: &mut [f32],
        channels: usize,
        mut events: F,
    ) {
        let channels = channels.max(1);
        let n = (out.len() / channels) as i64;
        out.fill(0.0);
        let start = self.next_frame;
        let end = start + n;
        let clk = self.click.samples();
        let len = clk.len() as i64;
        for slot in self.slots.iter_mut() {
            let Some(s) = slot else { continue };
            if !s.started {
                if s.onset < start {
                    s.onset = start;
                }
                if s.onset >= end {
                    continue;
                }
                s.started = true;
                events(RenderEvent::Played {
                    id: s.id,
                    frame: s.onset,
                    scheduled_frame: s.scheduled,
                });
            }
            let a = s.onset.max(start);
            let b = (s.onset + len).min(end);
            for f in a..b {
                let v = clk[(f - s.onset) as usize];
                let base = ((f - start) as usize) * channels;
                for c in 0..channels {
                    let o = &mut out[base + c];
                    *o = (*o + v).clamp(-1.0, 1.0);
                }
            }
            if s.onset + len <= end {
                *slot = None;
            }
        }
        self.next_frame = end;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beat_frame_is_rounded_and_inverse() {
        assert_eq!(beat_frame(1.0, 0.5, 48_000), 24_000);
        assert_eq!(beat_frame(0.5 + 1.4 / 48_000.0, 0.5, 48_000), 1);
        assert_eq!(beat_frame(0.5 + 1.6 / 48_000.0, 0.5, 48_000), 2);
        assert!((frame_time(24_000, 0.5, 48_000) - 1.0).abs() < 1e-12);
        let _ = beat_frame(f64::NAN, 0.0, 48_000);
        let _ = beat_frame(1e300, 0.0, 48_000);
    }

    #[test]
    fn click_starts_non_zero_and_is_short() {
        let c = Click::new(ClickConfig::default(), 48_000);
        assert_eq!(c.len(), 1200);
        assert!(c.samples()[0] != 0.0);
        assert!(c.samples().iter().all(|v| v.abs() <= 0.8));
    }

    #[test]
    fn clicks_land_on_their_frames_across_buffers() {
        let click = Click::new(ClickConfig::default(), 8000);
        let mut r = ClickRenderer::new(click.clone());
        let id = |b| BeatId { train: 0, beat: b };
        for (b, f) in [(0, 37i64), (1, 1000), (2, 2501)] {
            r.apply(
                Command::Beat {
                    id: id(b),
                    frame: f,
                },
                |_| {},
            );
        }
        r.apply(
            Command::Beat {
                id: id(3),
                frame: 5000,
            },
            |_| {},
        );
        r.apply(Command::CancelFrom { frame: 4000 }, |e| {
            assert!(matches!(e, RenderEvent::Cancelled { .. }))
        });
        let mut all = Vec::new();
        let mut played = Vec::new();
        for size in [100usize, 333, 1000, 7, 4000].iter().cycle().take(20) {
            let mut buf = vec![0f32; size * 2];
            r.render(&mut buf, 2, |e| played.push(e));
            all.extend(buf.chunks(2).map(|c| c[0]));
        }
        assert_eq!(played.len(), 3);
        for (f, e) in [37i64, 1000, 2501].iter().zip(&played) {
            match e {
                RenderEvent::Played {
                    frame,
                    scheduled_frame,
                    ..
                } => {
                    assert_eq!(frame, f);
                    assert_eq!(scheduled_frame, f);
                }
                _ => panic!(),
            }
            let f = *f as usize;
            assert_eq!(all[f - 1], 0.0);
            assert_eq!(&all[f..f + click.len()], click.samples());
        }
    }

    #[test]
    fn late_beats_start_at_once_and_say_so() {
        let mut r = ClickRenderer::new(Click::new(ClickConfig::default(), 8000));
        let mut buf = vec![0f32; 100];
        r.render(&mut buf, 1, |_| {});
        r.apply(
            Command::Beat {
                id: BeatId { train: 1, beat: 0 },
                frame: 50,
            },
            |_| {},
        );
        let mut ev = None;
        r.render(&mut buf, 1, |e| ev = Some(e));
        assert_eq!(
            ev,
            Some(RenderEvent::Played {
                id: BeatId { train: 1, beat: 0 },
                frame: 100,
                scheduled_frame: 50
            })
        );
    }
}
