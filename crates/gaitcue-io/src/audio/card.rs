//! The sound card through cpal (cargo feature `audio`). The audio callback owns a [`ClickRenderer`]; it
//! takes commands from a lock-free single-producer/single-consumer ring (rtrb) and reports what it
//! rendered through another one. It never allocates, locks, logs or blocks.

use super::render::{BeatId, Click, ClickRenderer, Command, RenderEvent, SLOTS};
use super::{DeviceInfo, MetronomeConfig};
use crate::error::{IoError, Result};
use cpal::traits::{DeviceTrait, HostTrait, StreamTrait};
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering};
use std::sync::Arc;

struct Shared {
    next_frame: AtomicI64,
    failed: AtomicBool,
    lost_events: AtomicU64,
}

pub(super) struct CardOut {
    _stream: cpal::Stream,
    name: String,
    rate_hz: u32,
    cmd_tx: rtrb::Producer<Command>,
    ev_rx: rtrb::Consumer<RenderEvent>,
    shared: Arc<Shared>,
    failure_reported: bool,
    /// Mirror of the beats handed to the callback and not yet reported, to recover them on failure.
    pending: [Option<(BeatId, i64)>; SLOTS],
}

const RING: usize = 1024;
const SCRATCH_FRAMES: usize = 4096;

fn no_card(e: impl std::fmt::Display) -> IoError {
    IoError::Audio(format!(
        "{e} (no usable sound card: check `gaitcue audio devices`; use --audio wav:FILE or none to run without one)"
    ))
}

fn pick_device(name: Option<&str>) -> Result<cpal::Device> {
    let host = cpal::default_host();
    match name {
        None => host
            .default_output_device()
            .ok_or_else(|| no_card("no default output device")),
        Some(n) => host
            .output_devices()
            .map_err(no_card)?
            .find(|d| d.name().ok().as_deref() == Some(n))
            .ok_or_else(|| no_card(format!("no output device named `{n}`"))),
    }
}

impl CardOut {
    pub(super) fn open(name: Option<&str>, cfg: MetronomeConfig) -> Result<Self> {
        let device = pick_device(name)?;
        let dname = device.name().unwrap_or_else(|_| "?".into());
        let supported = device
            .default_output_config()
            .map_err(|e| no_card(format!("{dname}: {e}")))?;
        let rate_hz = supported.sample_rate().0;
        let channels = supported.channels() as usize;
        let config: cpal::StreamConfig = supported.config();
        let (cmd_tx, cmd_rx) = rtrb::RingBuffer::new(RING);
        let (ev_tx, ev_rx) = rtrb::RingBuffer::new(RING);
        let shared = Arc::new(Shared {
            next_frame: AtomicI64::new(0),
            failed: AtomicBool::new(false),
            lost_events: AtomicU64::new(0),
        });
        let renderer = ClickRenderer::new(Click::new(cfg.click, rate_hz));
        let stream = match supported.sample_format() {
            cpal::SampleFormat::F32 => build::<f32>(
                &device,
                &config,
                channels,
                renderer,
                cmd_rx,
                ev_tx,
                shared.clone(),
            ),
            cpal::SampleFormat::I16 => build::<i16>(
                &device,
                &config,
                channels,
                renderer,
                cmd_rx,
                ev_tx,
                shared.clone(),
            ),
            cpal::SampleFormat::U16 => build::<u16>(
                &device,
                &config,
                channels,
                renderer,
                cmd_rx,
                ev_tx,
                shared.clone(),
            ),
            cpal::SampleFormat::I32 => build::<i32>(
                &device,
                &config,
                channels,
                renderer,
                cmd_rx,
                ev_tx,
                shared.clone(),
            ),
            other => {
                return Err(no_card(format!(
                    "{dname}: unsupported sample format {other:?}"
                )))
            }
        }
        .map_err(|e| no_card(format!("{dname}: {e}")))?;
        stream
            .play()
            .map_err(|e| no_card(format!("{dname}: cannot start: {e}")))?;
        Ok(CardOut {
            _stream: stream,
            name: dname,
            rate_hz,
            cmd_tx,
            ev_rx,
            shared,
            failure_reported: false,
            pending: [None; SLOTS],
        })
    }

    pub(super) fn name(&self) -> &str {
        &self.name
    }

    pub(super) fn rate_hz(&self) -> u32 {
        self.rate_hz
    }

    /// First frame the callback has not written yet.
    pub(super) fn next_frame(&self) -> i64 {
        self.shared.next_frame.load(Ordering::Acquire)
    }

    /// Hand a command to the callback; false if the ring is full.
    pub(super) fn send(&mut self, cmd: Command) -> bool {
        match cmd {
            Command::Beat { id, frame } => {
                if let Some(slot) = self.pending.iter_mut().find(|s| s.is_none()) {
                    *slot = Some((id, frame));
                }
            }
            // The callback reports each cancellation; `drain` forgets those beats then.
            Command::CancelFrom { .. } => {}
        }
        self.cmd_tx.push(cmd).is_ok()
    }

    /// No beat handed over and not yet reported.
    pub(super) fn idle(&self) -> bool {
        self.pending.iter().all(|s| s.is_none())
    }

    /// Events the callback reported since the last call.
    pub(super) fn drain<F: FnMut(RenderEvent)>(&mut self, mut f: F) {
        while let Ok(e) = self.ev_rx.pop() {
            let id = match e {
                RenderEvent::Played { id, .. }
                | RenderEvent::Cancelled { id, .. }
                | RenderEvent::Overflow { id, .. } => id,
            };
            for s in self.pending.iter_mut() {
                if matches!(s, Some((i, _)) if *i == id) {
                    *s = None;
                }
            }
            f(e);
        }
    }

    /// Render events the callback could not report (its ring was full).
    #[allow(dead_code)]
    pub(super) fn lost_events(&self) -> u64 {
        self.shared.lost_events.load(Ordering::Relaxed)
    }

    /// A failure the stream reported, once.
    pub(super) fn take_failure(&mut self) -> Option<String> {
        if !self.failure_reported && self.shared.failed.load(Ordering::Acquire) {
            self.failure_reported = true;
            return Some(format!("sound card {} failed", self.name));
        }
        None
    }

    /// Beats handed over and not reported, as commands for a replacement renderer.
    pub(super) fn take_pending(&mut self) -> Vec<Command> {
        self.pending
            .iter_mut()
            .filter_map(|s| s.take())
            .map(|(id, frame)| Command::Beat { id, frame })
            .collect()
    }
}

#[allow(clippy::too_many_arguments)]
fn build<T>(
    device: &cpal::Device,
    config: &cpal::StreamConfig,
    channels: usize,
    mut renderer: ClickRenderer,
    mut cmd_rx: rtrb::Consumer<Command>,
    mut ev_tx: rtrb::Producer<RenderEvent>,
    shared: Arc<Shared>,
) -> std::result::Result<cpal::Stream, cpal::BuildStreamError>
where
    T: cpal::SizedSample + cpal::FromSample<f32>,
{
    let channels = channels.max(1);
    // Allocated here, once; the callback only reuses it.
    let mut scratch = vec![0f32; SCRATCH_FRAMES * channels];
    let err_shared = shared.clone();
    device.build_output_stream(
        config,
        move |data: &mut [T], _info: &cpal::OutputCallbackInfo| {
            let mut report = |e: RenderEvent| {
                if ev_tx.push(e).is_err() {
                    shared.lost_events.fetch_add(1, Ordering::Relaxed);
                }
            };
            while let Ok(cmd) = cmd_rx.pop() {
                renderer.apply(cmd, &mut report);
            }
            for chunk in data.chunks_mut(scratch.len()) {
                let s = &mut scratch[..chunk.len()];
                renderer.render(s, channels, &mut report);
                for (o, v) in chunk.iter_mut().zip(s.iter()) {
                    *o = T::from_sample(*v);
                }
            }
            shared
                .next_frame
                .store(renderer.next_frame(), Ordering::Release);
        },
        move |_err| {
            err_shared.failed.store(true, Ordering::Release);
        },
        None,
    )
}

pub(super) fn list_devices() -> Result<Vec<DeviceInfo>> {
    let host = cpal::default_host();
    let default = host.default_output_device().and_then(|d| d.name().ok());
    let devices = host
        .output_devices()
        .map_err(|e| IoError::Audio(format!("cannot list output devices: {e}")))?;
    let mut out = Vec::new();
    for d in devices {
        let name = d.name().unwrap_or_else(|_| "?".into());
        let config = match d.default_output_config() {
            Ok(c) => format!(
                "{} Hz, {} ch, {:?}",
                c.sample_rate().0,
                c.channels(),
                c.sample_format()
            ),
            Err(e) => format!("unusable: {e}"),
        };
        out.push(DeviceInfo {
            is_default: default.as_deref() == Some(name.as_str()),
            name,
            config,
        });
    }
    Ok(out)
}
