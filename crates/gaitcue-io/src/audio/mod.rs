//! The metronome (SPEC §5): beat trains from the controller become clicks at exact frames of an audio
//! stream. The frame of a beat is the pure function [`beat_frame`] of its scheduled time, the stream's
//! origin (the sensor time of frame 0) and the sample rate, so timing is testable offline by rendering the
//! same stream to a WAV file.
//!
//! Outputs ([`AudioSpec`]): `none` (a silent virtual stream: beats are still placed and recorded),
//! `wav:FILE[?rate=48000&format=i16|f32]` (the stream rendered to a file as sensor time advances; the
//! origin is the session's first sample) and `card[:NAME]` (the sound card through cpal, cargo feature
//! `audio`). For the card, the origin is set so that sensor time *now* maps to the frame being written
//! now plus the configured output latency: a beat scheduled at `t` is written where it will be *heard* at
//! `t`; the controller schedules no beat earlier than the latency after its decision
//! (`BeatConfig::output_latency_s`), so beats are never written late unless the latency is set too low (a
//! late beat is played at once and recorded as `late`, with the frame it really got).
//!
//! Every beat's scheduled time and rendered frame/time are reported to a [`BeatLog`]. If the output fails
//! (device unplugged, disk full), a fault is logged, the metronome continues on a virtual stream (beats
//! recorded as `unheard`) and the session goes on.

#[cfg(feature = "audio")]
mod card;
mod render;

pub use render::{
    beat_frame, frame_time, BeatId, Click, ClickConfig, ClickRenderer, Command, RenderEvent, SLOTS,
};

use crate::error::{IoError, Result};
use gaitcue_core::{CueOutput, CueTrain};
use std::path::PathBuf;

/// Sample format of a WAV rendering.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum WavFormat {
    I16,
    F32,
}

/// A parsed `--audio`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum AudioSpec {
    None,
    Wav {
        path: PathBuf,
        rate_hz: u32,
        format: WavFormat,
    },
    Card {
        device: Option<String>,
    },
}

impl std::str::FromStr for AudioSpec {
    type Err = IoError;
    fn from_str(s: &str) -> Result<Self> {
        let t = s.trim();
        if t == "none" {
            return Ok(AudioSpec::None);
        }
        if t == "card" || t == "default" {
            return Ok(AudioSpec::Card { device: None });
        }
        if let Some(name) = t.strip_prefix("card:") {
            return Ok(AudioSpec::Card {
                device: Some(name.to_string()).filter(|n| !n.is_empty()),
            });
        }
        if let Some(rest) = t.strip_prefix("wav:") {
            let (path, q) = rest.split_once('?').unwrap_or((rest, ""));
            if path.is_empty() {
                return Err(IoError::spec("audio", s, "expected wav:FILE"));
            }
            let mut rate_hz = 48_000;
            let mut format = WavFormat::I16;
            for kv in q.split('&').filter(|p| !p.is_empty()) {
                match kv.split_once('=').unwrap_or((kv, "")) {
                    ("rate", v) => {
                        rate_hz = v
                            .parse()
                            .ok()
                            .filter(|r| (1000..=384_000).contains(r))
                            .ok_or_else(|| {
                                IoError::spec("audio", s, "rate must be 1000..384000 Hz")
                            })?
                    }
                    ("format", "i16") => format = WavFormat::I16,
                    ("format", "f32") => format = WavFormat::F32,
                    (k, _) => {
                        return Err(IoError::spec(
                            "audio",
                            s,
                            format!("unknown option `{k}` (rate=HZ, format=i16|f32)"),
                        ))
                    }
                }
            }
            return Ok(AudioSpec::Wav {
                path: PathBuf::from(path),
                rate_hz,
                format,
            });
        }
        Err(IoError::spec(
            "audio",
            s,
            "expected none, wav:FILE[?rate=HZ&format=i16|f32], card or card:NAME",
        ))
    }
}

/// What became of a beat.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BeatStatus {
    /// Scheduled by the controller, not rendered yet.
    Scheduled,
    /// Rendered at its scheduled frame.
    Played,
    /// Rendered, but after its scheduled frame (the output latency was set too low).
    Late,
    /// Dropped before it sounded (a new train, a silent stream, the session's end).
    Cancelled,
    /// Dropped: too many beats pending.
    Overflow,
    /// Rendered to a virtual stream after the output device failed: nobody heard it.
    Unheard,
}

impl BeatStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            BeatStatus::Scheduled => "scheduled",
            BeatStatus::Played => "played",
            BeatStatus::Late => "late",
            BeatStatus::Cancelled => "cancelled",
            BeatStatus::Overflow => "overflow",
            BeatStatus::Unheard => "unheard",
        }
    }
}

/// One beat's record: scheduled on the sensor clock, rendered at a frame of the output stream.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeatRecord {
    pub train: u32,
    pub beat: u32,
    pub scheduled_t_s: f64,
    /// Frame the beat was (to be) rendered at.
    pub frame: Option<i64>,
    /// Time the beat sounds, on the sensor clock (`origin + frame / rate`).
    pub rendered_t_s: Option<f64>,
    pub status: BeatStatus,
}

impl BeatRecord {
    /// A beat of a simulated or replayed session, which sounds exactly when scheduled if it sounds.
    pub fn from_fate(f: &gaitcue_core::BeatFate) -> Self {
        BeatRecord {
            train: f.train,
            beat: f.beat,
            scheduled_t_s: f.t_s,
            frame: None,
            rendered_t_s: f.sounded.then_some(f.t_s),
            status: if f.sounded {
                BeatStatus::Played
            } else {
                BeatStatus::Cancelled
            },
        }
    }
}

/// Where the metronome reports beats and output faults (the study database's session writer).
pub trait BeatLog {
    fn beat(&mut self, beat: &BeatRecord);
    fn fault(&mut self, t_s: f64, kind: &'static str, detail: &str);
}

/// Metronome settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MetronomeConfig {
    pub click: ClickConfig,
    /// Sound-card path latency to compensate (s): from writing a frame to hearing it.
    pub output_latency_s: f64,
}

impl Default for MetronomeConfig {
    fn default() -> Self {
        MetronomeConfig {
            click: ClickConfig::default(),
            output_latency_s: 0.0,
        }
    }
}

/// Counts of what the metronome did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct MetronomeStats {
    pub scheduled: u64,
    pub played: u64,
    pub late: u64,
    pub cancelled: u64,
    pub overflow: u64,
    pub unheard: u64,
    pub faults: u64,
}

struct WavOut {
    path: PathBuf,
    format: WavFormat,
    writer: Option<hound::WavWriter<std::io::BufWriter<std::fs::File>>>,
}

enum Backend {
    /// A renderer driven by sensor time, optionally writing a WAV file.
    Virtual {
        renderer: Box<ClickRenderer>,
        buf: Box<[f32]>,
        wav: Option<WavOut>,
    },
    #[cfg(feature = "audio")]
    Card(Box<card::CardOut>),
}

/// Turns trains into clicks at exact frames; implements [`CueOutput`].
pub struct Metronome {
    backend: Backend,
    cfg: MetronomeConfig,
    rate_hz: u32,
    origin_t_s: Option<f64>,
    /// Sound card: smoothed estimate of the origin from recent samples, and when it was last updated.
    #[cfg_attr(not(feature = "audio"), allow(dead_code))]
    clock_estimate: Option<(f64, f64)>,
    last_t_s: f64,
    failed: bool,
    log: Option<Box<dyn BeatLog>>,
    /// Scheduled time of each beat of the trains still pending: (train, first_beat_t_s, interval_s).
    trains: [(u32, f64, f64); 8],
    stats: MetronomeStats,
    description: String,
}

const RENDER_CHUNK: usize = 2048;

impl Metronome {
    /// Open the output described by `spec`. A sound card that cannot be opened is an error (the caller
    /// may fall back to [`Metronome::virtual_stream`] and record a fault).
    pub fn open(spec: &AudioSpec, cfg: MetronomeConfig) -> Result<Self> {
        match spec {
            AudioSpec::None => Ok(Self::virtual_stream(cfg, 48_000, "none")),
            AudioSpec::Wav {
                path,
                rate_hz,
                format,
            } => {
                let wspec = hound::WavSpec {
                    channels: 1,
                    sample_rate: *rate_hz,
                    bits_per_sample: match format {
                        WavFormat::I16 => 16,
                        WavFormat::F32 => 32,
                    },
                    sample_format: match format {
                        WavFormat::I16 => hound::SampleFormat::Int,
                        WavFormat::F32 => hound::SampleFormat::Float,
                    },
                };
                let writer = hound::WavWriter::create(path, wspec).map_err(|e| IoError::Wav {
                    path: path.clone(),
                    source: e,
                })?;
                let mut m = Self::virtual_stream(cfg, *rate_hz, &format!("wav:{}", path.display()));
                #[allow(irrefutable_let_patterns)]
                if let Backend::Virtual { wav, .. } = &mut m.backend {
                    *wav = Some(WavOut {
                        path: path.clone(),
                        format: *format,
                        writer: Some(writer),
                    });
                }
                Ok(m)
            }
            #[cfg(feature = "audio")]
            AudioSpec::Card { device } => {
                let out = card::CardOut::open(device.as_deref(), cfg)?;
                let rate = out.rate_hz();
                let description = format!("card:{}", out.name());
                Ok(Metronome {
                    backend: Backend::Card(Box::new(out)),
                    ..Self::virtual_stream(cfg, rate, &description)
                })
            }
            #[cfg(not(feature = "audio"))]
            AudioSpec::Card { .. } => Err(IoError::FeatureMissing {
                what: "sound-card output",
                feature: "audio",
            }),
        }
    }

    /// A silent stream at `rate_hz`: beats are placed and recorded but not heard.
    pub fn virtual_stream(cfg: MetronomeConfig, rate_hz: u32, description: &str) -> Self {
        Metronome {
            backend: Backend::Virtual {
                renderer: Box::new(ClickRenderer::new(Click::new(cfg.click, rate_hz))),
                buf: vec![0f32; RENDER_CHUNK].into_boxed_slice(),
                wav: None,
            },
            cfg,
            rate_hz,
            origin_t_s: None,
            clock_estimate: None,
            last_t_s: f64::NAN,
            failed: false,
            log: None,
            trains: [(u32::MAX, 0.0, 0.0); 8],
            stats: MetronomeStats::default(),
            description: description.to_string(),
        }
    }

    /// Send beat records and faults to `log`.
    pub fn set_log(&mut self, log: Box<dyn BeatLog>) {
        self.log = Some(log);
    }

    /// Output sample rate (Hz).
    pub fn rate_hz(&self) -> u32 {
        self.rate_hz
    }

    /// Sensor time of frame 0, once known (the first sample).
    pub fn origin_t_s(&self) -> Option<f64> {
        self.origin_t_s
    }

    pub fn description(&self) -> &str {
        &self.description
    }

    pub fn stats(&self) -> MetronomeStats {
        self.stats
    }

    /// Whether the output failed during the session.
    pub fn failed(&self) -> bool {
        self.failed
    }

    /// The configured path latency (s).
    pub fn output_latency_s(&self) -> f64 {
        self.cfg.output_latency_s
    }

    fn origin_for(&mut self, now_t_s: f64) -> f64 {
        if let Some(o) = self.origin_t_s {
            return o;
        }
        let o = match &self.backend {
            Backend::Virtual { renderer, .. } => {
                now_t_s - renderer.next_frame() as f64 / self.rate_hz as f64
            }
            #[cfg(feature = "audio")]
            Backend::Card(c) => {
                now_t_s + self.cfg.output_latency_s - c.next_frame() as f64 / self.rate_hz as f64
            }
        };
        self.origin_t_s = Some(o);
        o
    }

    fn scheduled_t(&self, id: BeatId) -> f64 {
        for (train, first, interval) in self.trains {
            if train == id.train {
                return first + id.beat as f64 * interval;
            }
        }
        f64::NAN
    }

    fn on_event(&mut self, e: RenderEvent) {
        let origin = self.origin_t_s.unwrap_or(0.0);
        let rate = self.rate_hz;
        let (id, frame, status) = match e {
            RenderEvent::Played {
                id,
                frame,
                scheduled_frame,
            } => {
                let st = if self.failed {
                    self.stats.unheard += 1;
                    BeatStatus::Unheard
                } else if frame != scheduled_frame {
                    self.stats.late += 1;
                    BeatStatus::Late
                } else {
                    self.stats.played += 1;
                    BeatStatus::Played
                };
                (id, Some(frame), st)
            }
            RenderEvent::Cancelled { id, .. } => {
                self.stats.cancelled += 1;
                (id, None, BeatStatus::Cancelled)
            }
            RenderEvent::Overflow { id, .. } => {
                self.stats.overflow += 1;
                (id, None, BeatStatus::Overflow)
            }
        };
        let rec = BeatRecord {
            train: id.train,
            beat: id.beat,
            scheduled_t_s: self.scheduled_t(id),
            frame,
            rendered_t_s: frame.map(|f| frame_time(f, origin, rate)),
            status,
        };
        if let Some(log) = &mut self.log {
            log.beat(&rec);
        }
    }

    fn fault(&mut self, kind: &'static str, detail: &str) {
        self.stats.faults += 1;
        let t = self.last_t_s;
        if let Some(log) = &mut self.log {
            log.fault(t, kind, detail);
        }
    }

    fn send(&mut self, cmd: Command) {
        let mut events: [Option<RenderEvent>; SLOTS] = [None; SLOTS];
        let mut n = 0;
        match &mut self.backend {
            Backend::Virtual { renderer, .. } => renderer.apply(cmd, |e| {
                if n < SLOTS {
                    events[n] = Some(e);
                    n += 1;
                }
            }),
            #[cfg(feature = "audio")]
            Backend::Card(c) => {
                if !c.send(cmd) {
                    if let Command::Beat { id, frame } = cmd {
                        events[0] = Some(RenderEvent::Overflow {
                            id,
                            scheduled_frame: frame,
                        });
                        n = 1;
                    }
                }
            }
        }
        for e in events.iter().take(n).flatten() {
            self.on_event(*e);
        }
    }

    /// Drop every pending beat scheduled at or after `t_s` (a silent stream).
    pub fn cancel_from(&mut self, t_s: f64) {
        if let Some(origin) = self.origin_t_s {
            let frame = beat_frame(t_s, origin, self.rate_hz);
            self.send(Command::CancelFrom { frame });
        }
    }

    /// Drop every beat that has not started.
    pub fn cancel_all(&mut self) {
        self.send(Command::CancelFrom { frame: i64::MIN });
    }

    /// Sensor time advanced to `now_t_s`: a virtual stream renders up to it (beats before it can no longer
    /// be cancelled, so they are final); a sound card reports what it played and any failure.
    pub fn advance(&mut self, now_t_s: f64) {
        if !now_t_s.is_finite() || now_t_s <= self.last_t_s {
            return;
        }
        self.last_t_s = now_t_s;
        let origin = self.origin_for(now_t_s);
        let rate = self.rate_hz;
        let mut write_error: Option<String> = None;
        let mut events: [Option<RenderEvent>; SLOTS] = [None; SLOTS];
        let mut n_ev = 0usize;
        match &mut self.backend {
            Backend::Virtual { renderer, buf, wav } => {
                let target = beat_frame(now_t_s, origin, rate);
                // At most ~2 s of audio per call keeps the event buffer from overflowing; a bigger jump
                // (a gap in the stream) is rendered over the following calls' budget too.
                let mut budget = 2 * rate as i64;
                while renderer.next_frame() < target && budget > 0 {
                    let n = ((target - renderer.next_frame()) as usize).min(buf.len());
                    budget -= n as i64;
                    let chunk = &mut buf[..n];
                    renderer.render(chunk, 1, |e| {
                        if n_ev < SLOTS {
                            events[n_ev] = Some(e);
                            n_ev += 1;
                        }
                    });
                    if let Some(w) = wav {
                        if let Some(writer) = &mut w.writer {
                            let res = match w.format {
                                WavFormat::F32 => {
                                    chunk.iter().try_for_each(|v| writer.write_sample(*v))
                                }
                                WavFormat::I16 => chunk.iter().try_for_each(|v| {
                                    writer.write_sample((v * 32767.0).round() as i16)
                                }),
                            };
                            if let Err(e) = res {
                                write_error = Some(format!("{}: {e}", w.path.display()));
                                w.writer = None;
                            }
                        }
                    }
                    if n_ev >= SLOTS / 2 {
                        break;
                    }
                }
            }
            #[cfg(feature = "audio")]
            Backend::Card(c) => {
                c.drain(|e| {
                    if n_ev < SLOTS {
                        events[n_ev] = Some(e);
                        n_ev += 1;
                    }
                });
                if let Some(msg) = c.take_failure() {
                    write_error = Some(msg);
                }
                // Follow the drift between the sensor clock and the sound card's clock: a smoothed
                // estimate of the origin (10 updates per second of sensor time), adopted only while no beat
                // is in flight, so a train is always placed and reported with one origin.
                let cand =
                    now_t_s + self.cfg.output_latency_s - c.next_frame() as f64 / rate as f64;
                let est = match self.clock_estimate {
                    None => (cand, now_t_s),
                    Some((e, last)) if now_t_s - last >= 0.1 => (e + 0.05 * (cand - e), now_t_s),
                    Some(e) => e,
                };
                self.clock_estimate = Some(est);
                if c.idle() && (est.0 - origin).abs() > 0.002 {
                    self.origin_t_s = Some(est.0);
                }
            }
        }
        for e in events.iter().take(n_ev).flatten() {
            self.on_event(*e);
        }
        if let Some(msg) = write_error {
            self.fail(&msg);
        }
    }

    /// The output failed: record it and go on with a virtual stream from the same frame.
    fn fail(&mut self, msg: &str) {
        self.failed = true;
        self.fault(
            "audio_failed",
            &format!("{msg}; beats are still scheduled and recorded, but not heard"),
        );
        #[cfg(feature = "audio")]
        if let Backend::Card(c) = &mut self.backend {
            let next = c.next_frame();
            let pending = c.take_pending();
            let mut renderer =
                Box::new(ClickRenderer::new(Click::new(self.cfg.click, self.rate_hz)));
            // Continue the frame count where the card stopped.
            renderer.skip_to(next);
            for cmd in pending {
                renderer.apply(cmd, |_| {});
            }
            self.backend = Backend::Virtual {
                renderer,
                buf: vec![0f32; RENDER_CHUNK].into_boxed_slice(),
                wav: None,
            };
        }
    }

    /// End of the session at sensor time `end_t_s`: render up to it, cancel what is left, close files.
    pub fn finish(&mut self, end_t_s: f64) -> Result<MetronomeStats> {
        if end_t_s.is_finite() && self.last_t_s.is_finite() {
            // Render in steps so every event is reported.
            let mut t = self.last_t_s;
            while t < end_t_s {
                t = (t + 0.5).min(end_t_s);
                self.advance(t);
            }
        }
        self.cancel_all();
        let mut result = Ok(self.stats);
        if let Backend::Virtual { wav: Some(w), .. } = &mut self.backend {
            if let Some(writer) = w.writer.take() {
                if let Err(e) = writer.finalize() {
                    let msg = format!("{}: {e}", w.path.display());
                    result = Err(IoError::Audio(msg.clone()));
                    self.fail(&msg);
                }
            }
        }
        result.map(|_| self.stats)
    }

    /// Report a failure of the output from outside (tests, a watchdog).
    pub fn report_failure(&mut self, msg: &str) {
        self.fail(msg);
    }
}

impl CueOutput for Metronome {
    fn play(&mut self, train: &CueTrain) {
        let origin = self.origin_for(train.cancels_from_t_s);
        let rate = self.rate_hz;
        self.trains[train.train as usize % self.trains.len()] =
            (train.train, train.first_beat_t_s, train.interval_s);
        self.send(Command::CancelFrom {
            frame: beat_frame(train.cancels_from_t_s, origin, rate),
        });
        for b in 0..train.n_beats {
            self.stats.scheduled += 1;
            let frame = beat_frame(train.beat_t_s(b), origin, rate);
            self.send(Command::Beat {
                id: BeatId {
                    train: train.train,
                    beat: b,
                },
                frame,
            });
        }
    }
}

/// A sound-card output as `gaitcue audio devices` shows it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviceInfo {
    pub name: String,
    pub is_default: bool,
    /// Default configuration, e.g. `48000 Hz, 2 ch, f32`, or why it could not be read.
    pub config: String,
}

/// List sound-card outputs. Without the `audio` feature this is an error saying so.
pub fn list_devices() -> Result<Vec<DeviceInfo>> {
    #[cfg(feature = "audio")]
    {
        card::list_devices()
    }
    #[cfg(not(feature = "audio"))]
    {
        Err(IoError::FeatureMissing {
            what: "listing sound-card outputs",
            feature: "audio",
        })
    }
}

/// Chains two outputs: every train goes to both (e.g. the metronome and a simulated participant's ears).
pub struct Tee<A, B>(pub A, pub B);

impl<A: CueOutput, B: CueOutput> CueOutput for Tee<A, B> {
    fn play(&mut self, train: &CueTrain) {
        self.0.play(train);
        self.1.play(train);
    }
}

/// A shared output: the loop plays into it while the caller also advances it between samples.
pub struct Shared<T: ?Sized>(pub std::rc::Rc<std::cell::RefCell<T>>);

impl<T: CueOutput + ?Sized> CueOutput for Shared<T> {
    fn play(&mut self, train: &CueTrain) {
        self.0.borrow_mut().play(train);
    }
}
