//! The operator's status line: the loop stores numbers in atomics (no locks, no I/O); a separate thread
//! prints them to stderr a few times a second, with the session's messages. The loop never waits for the
//! terminal: messages go through a bounded channel with `try_send`.

use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Default)]
struct F64(AtomicU64);

impl F64 {
    fn set(&self, v: f64) {
        self.0.store(v.to_bits(), Ordering::Relaxed);
    }
    fn get(&self) -> f64 {
        f64::from_bits(self.0.load(Ordering::Relaxed))
    }
}

/// What the status line shows, written by the loop.
pub struct Status {
    elapsed_s: F64,
    stride_hz: F64,
    window_hz: F64,
    cue_hz: F64,
    cue_until_t_s: F64,
    now_t_s: F64,
    window: AtomicU64,
    model_n: AtomicU64,
    samples: AtomicU64,
    faults: AtomicU64,
    silent: AtomicBool,
    waiting: AtomicBool,
    cueing: AtomicBool,
    target_hz: f64,
    band: (f64, f64),
    messages: SyncSender<String>,
    dropped_messages: AtomicU64,
}

impl Status {
    pub fn new(target_hz: f64, band: (f64, f64)) -> (Arc<Self>, Receiver<String>) {
        let (tx, rx) = sync_channel(256);
        let s = Status {
            elapsed_s: F64::default(),
            stride_hz: F64::default(),
            window_hz: F64::default(),
            cue_hz: F64::default(),
            cue_until_t_s: F64::default(),
            now_t_s: F64::default(),
            window: AtomicU64::new(u64::MAX),
            model_n: AtomicU64::new(0),
            samples: AtomicU64::new(0),
            faults: AtomicU64::new(0),
            silent: AtomicBool::new(false),
            waiting: AtomicBool::new(true),
            cueing: AtomicBool::new(true),
            target_hz,
            band,
            messages: tx,
            dropped_messages: AtomicU64::new(0),
        };
        s.stride_hz.set(f64::NAN);
        s.window_hz.set(f64::NAN);
        (Arc::new(s), rx)
    }

    /// A message for the operator (printed on its own line by the status thread).
    pub fn message(&self, m: String) {
        if self.messages.try_send(m).is_err() {
            self.dropped_messages.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// One sample went through the loop.
    #[inline]
    pub fn on_step(&self, elapsed_s: f64, t_s: f64, step: &gaitcue_core::Step, cueing: bool) {
        self.elapsed_s.set(elapsed_s);
        self.now_t_s.set(t_s);
        self.samples.fetch_add(1, Ordering::Relaxed);
        self.waiting.store(false, Ordering::Relaxed);
        self.cueing.store(cueing, Ordering::Relaxed);
        if let Some(s) = step.stride {
            self.stride_hz.set(s.stride_hz);
        }
        if step.fault.is_some() {
            self.faults.fetch_add(1, Ordering::Relaxed);
        }
        if let Some(w) = &step.window {
            self.window.store(w.window.index, Ordering::Relaxed);
            self.window_hz.set(w.window.stride_hz);
            if let Some(m) = &w.model {
                self.model_n.store(m.n as u64, Ordering::Relaxed);
            }
        }
        if let Some(tr) = &step.train {
            self.cue_hz.set(tr.cue_hz);
            self.cue_until_t_s.set(tr.last_beat_t_s() + tr.interval_s);
        }
    }

    pub fn add_fault(&self) {
        self.faults.fetch_add(1, Ordering::Relaxed);
    }

    pub fn set_silent(&self, silent: bool) {
        self.silent.store(silent, Ordering::Relaxed);
        if silent {
            // Pending beats were cancelled.
            self.cue_until_t_s.set(f64::NEG_INFINITY);
        }
    }

    /// The status line.
    pub fn line(&self) -> String {
        if self.waiting.load(Ordering::Relaxed) {
            return "waiting for sensor data…".to_string();
        }
        let f = self.stride_hz.get();
        let wf = self.window_hz.get();
        let (lo, hi) = self.band;
        let cue_on = self.now_t_s.get() < self.cue_until_t_s.get();
        let w = self.window.load(Ordering::Relaxed);
        let mut s = format!(
            "{:7.1} s | cadence {} | window {} {} | target {:.3} Hz [{:.3}–{:.3}] | cue {} | model {} | faults {}",
            self.elapsed_s.get(),
            if f.is_finite() {
                format!("{f:.3} Hz ({:.1} steps/min)", gaitcue_core::steps_per_min(f))
            } else {
                "–".into()
            },
            if w == u64::MAX { "–".to_string() } else { w.to_string() },
            if wf.is_finite() { format!("{wf:.3} Hz") } else { String::new() },
            self.target_hz,
            lo,
            hi,
            if cue_on {
                format!("ON {:.3} Hz", self.cue_hz.get())
            } else if self.cueing.load(Ordering::Relaxed) {
                "off".to_string()
            } else {
                "off (silent period)".to_string()
            },
            self.model_n.load(Ordering::Relaxed),
            self.faults.load(Ordering::Relaxed),
        );
        if self.silent.load(Ordering::Relaxed) {
            s.push_str(" | NO DATA: cueing stopped");
        }
        s
    }
}

/// How the status is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum StatusMode {
    /// A refreshed line on a terminal, a line every 5 s otherwise.
    Auto,
    /// A line every second (logs).
    Lines,
    /// Messages only.
    Off,
}

/// Print the status and messages until `done` is set; returns when everything queued was printed.
pub fn spawn(
    status: Arc<Status>,
    messages: Receiver<String>,
    mode: StatusMode,
    done: Arc<AtomicBool>,
) -> std::sync::mpsc::Receiver<()> {
    let (fin_tx, fin_rx) = sync_channel(1);
    let _ = std::thread::Builder::new()
        .name("gaitcue-status".into())
        .spawn(move || {
            let tty = std::io::stderr().is_terminal();
            let (period, refresh) = match (mode, tty) {
                (StatusMode::Auto, true) => (Duration::from_millis(250), true),
                (StatusMode::Auto, false) => (Duration::from_secs(5), false),
                (StatusMode::Lines, _) => (Duration::from_secs(1), false),
                (StatusMode::Off, _) => (Duration::from_secs(3600), false),
            };
            let mut last = Instant::now();
            let mut shown = false;
            loop {
                let finished = done.load(Ordering::Relaxed);
                let mut err = std::io::stderr().lock();
                while let Ok(m) = messages.try_recv() {
                    if shown && refresh {
                        let _ = write!(err, "\r\x1b[2K");
                        shown = false;
                    }
                    let _ = writeln!(err, "gaitcue: {m}");
                }
                let d = status.dropped_messages.swap(0, Ordering::Relaxed);
                if d > 0 {
                    let _ = writeln!(err, "gaitcue: ({d} more messages not shown)");
                }
                if finished {
                    if shown && refresh {
                        let _ = writeln!(err);
                    }
                    break;
                }
                if mode != StatusMode::Off && last.elapsed() >= period {
                    last = Instant::now();
                    if refresh {
                        let _ = write!(err, "\r\x1b[2K{}", status.line());
                        shown = true;
                    } else {
                        let _ = writeln!(err, "status: {}", status.line());
                    }
                    let _ = err.flush();
                }
                drop(err);
                std::thread::sleep(Duration::from_millis(50));
            }
            let _ = fin_tx.send(());
        });
    fin_rx
}
