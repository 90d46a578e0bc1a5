//! Live streams (UDP, stdin, serial), read on their own thread and handed to the loop through a bounded
//! channel; silence detection; real-time pacing.

use super::parse::{self, CsvColumns, Line, LineError, LineFormat, LineSplitter, SampleMaker};
use super::{sleep_unless_stopped, EventHook, Source, SourceEvent, SourceOptions};
use crate::error::{IoError, Result};
use gaitcue_core::{Sample, SampleSource};
use std::sync::atomic::Ordering;
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender};
use std::time::{Duration, Instant};

/// What a reader produces.
#[derive(Debug, Clone, PartialEq)]
pub enum Item {
    Sample(Sample),
    Malformed { line: u64, error: LineError },
    End,
}

/// How the decoder reads lines.
#[derive(Debug, Clone)]
enum Mode {
    /// A recording: the first line is a header naming the columns.
    Csv(Option<CsvColumns>),
    /// The stream line format.
    Stream(LineFormat),
}

/// Bytes in, [`Item`]s out: line splitting, parsing and conversion in one place.
#[derive(Debug)]
pub struct Decoder {
    splitter: LineSplitter,
    state: DecState,
}

#[derive(Debug)]
struct DecState {
    maker: SampleMaker,
    mode: Mode,
    ended: bool,
    header_error: Option<(u64, LineError)>,
}

impl Decoder {
    /// Decoder for the stream line format.
    pub fn stream(opts: &SourceOptions) -> Self {
        let fmt = opts.line_format();
        Decoder {
            splitter: LineSplitter::new(),
            state: DecState {
                maker: SampleMaker::new(opts.conversion, fmt),
                mode: Mode::Stream(fmt),
                ended: false,
                header_error: None,
            },
        }
    }

    /// Decoder for a recording with a header.
    pub fn csv(opts: &SourceOptions) -> Self {
        Decoder {
            splitter: LineSplitter::new(),
            state: DecState {
                maker: SampleMaker::new(opts.conversion, LineFormat::Timestamped),
                mode: Mode::Csv(None),
                ended: false,
                header_error: None,
            },
        }
    }

    /// Whether the `EOF` line was seen.
    pub fn ended(&self) -> bool {
        self.state.ended
    }

    /// A recording's header problem (fatal): line and error.
    pub fn header_error(&self) -> Option<&(u64, LineError)> {
        self.state.header_error.as_ref()
    }

    /// Whether a recording's header was read.
    pub fn has_header(&self) -> bool {
        !matches!(self.state.mode, Mode::Csv(None))
    }

    /// Feed bytes; complete lines become items.
    pub fn feed(&mut self, bytes: &[u8], out: &mut dyn FnMut(Item)) {
        let state = &mut self.state;
        self.splitter.feed(bytes, |n, l| state.line(n, l, out));
    }

    /// End the current line (end of a datagram or of the input).
    pub fn flush(&mut self, out: &mut dyn FnMut(Item)) {
        let state = &mut self.state;
        self.splitter.flush(|n, l| state.line(n, l, out));
    }
}

impl DecState {
    fn line(&mut self, n: u64, l: std::result::Result<&str, LineError>, out: &mut dyn FnMut(Item)) {
        if self.ended || self.header_error.is_some() {
            return;
        }
        let text = match l {
            Ok(t) => t,
            Err(error) => {
                if matches!(self.mode, Mode::Csv(None)) {
                    self.header_error = Some((n, error));
                } else {
                    out(Item::Malformed { line: n, error });
                }
                return;
            }
        };
        match &mut self.mode {
            Mode::Csv(cols @ None) => {
                match CsvColumns::from_header_for(text, self.maker.conversion.axis.uses()) {
                    Ok(c) => *cols = Some(c),
                    Err(e) => self.header_error = Some((n, e)),
                }
            }
            Mode::Csv(Some(c)) => match c.parse(text) {
                Ok(None) => {}
                Ok(Some(r)) => out(Item::Sample(self.maker.make(&r))),
                Err(error) => out(Item::Malformed { line: n, error }),
            },
            Mode::Stream(fmt) => match parse::parse_line(text, *fmt) {
                Ok(Line::Skip) => {}
                Ok(Line::Record(r)) => out(Item::Sample(self.maker.make(&r))),
                Ok(Line::End) => {
                    self.ended = true;
                    out(Item::End);
                }
                Err(error) => out(Item::Malformed { line: n, error }),
            },
        }
    }
}

/// Holds a source to the pace of its timestamps (sleeping on the *source* side, never in the audio path).
#[derive(Debug, Clone)]
pub struct Pacer {
    speed: f64,
    anchor: Option<(Instant, f64)>,
}

impl Pacer {
    /// Longest single wait; a longer jump in the timestamps re-anchors the clock.
    pub const MAX_WAIT: Duration = Duration::from_secs(10);

    pub fn new(speed: f64) -> Self {
        Pacer {
            speed,
            anchor: None,
        }
    }

    /// Wait until sample time `t_s` is due. Returns false if `stop` was set meanwhile.
    pub fn wait(&mut self, t_s: f64, stop: &std::sync::atomic::AtomicBool) -> bool {
        if !t_s.is_finite() {
            return true;
        }
        let now = Instant::now();
        let (w0, t0) = *self.anchor.get_or_insert((now, t_s));
        let due_s = (t_s - t0) / self.speed;
        if due_s <= 0.0 {
            return true;
        }
        let due = w0 + Duration::from_secs_f64(due_s.min(1e6));
        if due <= now {
            return true;
        }
        let wait = due - now;
        if wait > Self::MAX_WAIT {
            self.anchor = Some((now + Self::MAX_WAIT, t_s));
            return sleep_unless_stopped(Self::MAX_WAIT, stop);
        }
        sleep_unless_stopped(wait, stop)
    }
}

/// Wraps any source (e.g. a simulated participant) to yield its samples at real-time pace.
pub struct Paced<S> {
    pub inner: S,
    pacer: Pacer,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl<S> Paced<S> {
    pub fn new(inner: S, speed: f64, stop: std::sync::Arc<std::sync::atomic::AtomicBool>) -> Self {
        Paced {
            inner,
            pacer: Pacer::new(speed),
            stop,
        }
    }
}

impl<S: SampleSource> SampleSource for Paced<S> {
    fn next_sample(&mut self) -> Option<Sample> {
        if self.stop.load(Ordering::Relaxed) {
            return None;
        }
        let s = self.inner.next_sample()?;
        if !self.pacer.wait(s.t_s, &self.stop) {
            return None;
        }
        Some(s)
    }
}

/// Capacity of the reader → loop channel (items). At 1 kHz this is 16 s of samples.
pub const CHANNEL_CAPACITY: usize = 16_384;

/// A stream read by a thread: UDP, stdin or serial. Reports silence, malformed lines and its end.
pub struct LiveSource {
    rx: Receiver<Item>,
    opts: SourceOptions,
    hook: Option<EventHook>,
    malformed: u64,
    last_rx: Option<Instant>,
    last_t_s: f64,
    silent_since: Option<Instant>,
    ended: bool,
    pending_ready: Option<String>,
}

impl LiveSource {
    fn new(rx: Receiver<Item>, opts: SourceOptions) -> Self {
        LiveSource {
            rx,
            opts,
            hook: None,
            malformed: 0,
            last_rx: None,
            last_t_s: f64::NAN,
            silent_since: None,
            ended: false,
            pending_ready: None,
        }
    }

    fn emit(&mut self, e: SourceEvent) {
        if let Some(h) = &mut self.hook {
            h(&e);
        }
    }

    /// A source fed by the caller's own reader (tests, custom transports).
    pub fn from_channel(opts: SourceOptions) -> (SyncSender<Item>, Self) {
        let (tx, rx) = sync_channel(CHANNEL_CAPACITY);
        (tx, LiveSource::new(rx, opts))
    }

    /// Listen for datagrams on `addr` (`HOST:PORT`).
    pub fn udp(addr: &str, opts: SourceOptions) -> Result<Self> {
        let sock = std::net::UdpSocket::bind(addr)
            .map_err(|e| IoError::io(format!("cannot listen on udp://{addr}"), e))?;
        sock.set_read_timeout(Some(Duration::from_millis(100)))
            .map_err(|e| IoError::io("udp socket", e))?;
        let local = sock
            .local_addr()
            .map(|a| a.to_string())
            .unwrap_or_else(|_| addr.to_string());
        let (tx, mut src) = Self::from_channel(opts.clone());
        let stop = opts.stop.clone();
        std::thread::Builder::new()
            .name("gaitcue-udp".into())
            .spawn(move || {
                let mut dec = Decoder::stream(&opts);
                let mut buf = vec![0u8; 65_536];
                let mut alive = true;
                while alive && !stop.load(Ordering::Relaxed) {
                    match sock.recv(&mut buf) {
                        Ok(n) => {
                            let mut out = |it: Item| {
                                if tx.send(it).is_err() {
                                    alive = false;
                                }
                            };
                            dec.feed(&buf[..n], &mut out);
                            dec.flush(&mut out);
                        }
                        Err(e)
                            if matches!(
                                e.kind(),
                                std::io::ErrorKind::WouldBlock
                                    | std::io::ErrorKind::TimedOut
                                    | std::io::ErrorKind::Interrupted
                                    | std::io::ErrorKind::ConnectionRefused
                            ) => {}
                        Err(_) => break,
                    }
                    if dec.ended() {
                        break;
                    }
                }
                let _ = tx.send(Item::End);
            })
            .map_err(|e| IoError::io("cannot start the udp reader", e))?;
        src.pending_ready = Some(format!("listening on udp://{local}"));
        Ok(src)
    }

    /// Read lines from standard input.
    pub fn stdin(opts: SourceOptions) -> Self {
        let (tx, src) = Self::from_channel(opts.clone());
        let _ = std::thread::Builder::new()
            .name("gaitcue-stdin".into())
            .spawn(move || {
                use std::io::Read;
                let mut dec = Decoder::stream(&opts);
                let stdin = std::io::stdin();
                let mut lock = stdin.lock();
                let mut buf = vec![0u8; 16_384];
                let mut alive = true;
                while alive {
                    match lock.read(&mut buf) {
                        Ok(0) => break,
                        Ok(n) => dec.feed(&buf[..n], &mut |it| {
                            if tx.send(it).is_err() {
                                alive = false;
                            }
                        }),
                        Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                        Err(_) => break,
                    }
                    if dec.ended() {
                        return;
                    }
                }
                dec.flush(&mut |it| {
                    let _ = tx.send(it);
                });
                let _ = tx.send(Item::End);
            });
        src
    }

    /// Read lines from a serial port (cargo feature `serial`).
    #[cfg(feature = "serial")]
    pub fn serial(path: &str, baud: u32, opts: SourceOptions) -> Result<Self> {
        let mut port = serialport::new(path, baud)
            .timeout(Duration::from_millis(100))
            .open()
            .map_err(|e| IoError::Io {
                what: format!("cannot open serial port {path} at {baud} baud"),
                source: std::io::Error::other(e.to_string()),
            })?;
        let (tx, mut src) = Self::from_channel(opts.clone());
        let stop = opts.stop.clone();
        std::thread::Builder::new()
            .name("gaitcue-serial".into())
            .spawn(move || {
                use std::io::Read;
                let mut dec = Decoder::stream(&opts);
                let mut buf = vec![0u8; 4096];
                let mut alive = true;
                while alive && !stop.load(Ordering::Relaxed) && !dec.ended() {
                    match port.read(&mut buf) {
                        Ok(0) => std::thread::sleep(Duration::from_millis(5)),
                        Ok(n) => dec.feed(&buf[..n], &mut |it| {
                            if tx.send(it).is_err() {
                                alive = false;
                            }
                        }),
                        Err(e)
                            if matches!(
                                e.kind(),
                                std::io::ErrorKind::TimedOut
                                    | std::io::ErrorKind::WouldBlock
                                    | std::io::ErrorKind::Interrupted
                            ) => {}
                        Err(_) => break,
                    }
                }
                let _ = tx.send(Item::End);
            })
            .map_err(|e| IoError::io("cannot start the serial reader", e))?;
        src.pending_ready = Some(format!("reading serial {path} at {baud} baud"));
        Ok(src)
    }

    /// Without the `serial` feature: a clear error.
    #[cfg(not(feature = "serial"))]
    pub fn serial(_path: &str, _baud: u32, _opts: SourceOptions) -> Result<Self> {
        Err(IoError::FeatureMissing {
            what: "serial input",
            feature: "serial",
        })
    }
}

impl SampleSource for LiveSource {
    fn next_sample(&mut self) -> Option<Sample> {
        if let Some(detail) = self.pending_ready.take() {
            self.emit(SourceEvent::Ready { detail });
        }
        if self.ended {
            return None;
        }
        let poll = Duration::from_millis(50);
        let timeout = Duration::from_secs_f64(self.opts.silence_timeout_s.clamp(0.01, 1e6));
        loop {
            if self.opts.stopped() {
                self.ended = true;
                self.emit(SourceEvent::Ended { reason: "stopped" });
                return None;
            }
            match self.rx.recv_timeout(poll) {
                Ok(Item::Sample(s)) => {
                    let now = Instant::now();
                    if let Some(since) = self.silent_since.take() {
                        let silent_for_s = (now - since).as_secs_f64() + timeout.as_secs_f64();
                        self.emit(SourceEvent::Resumed { silent_for_s });
                    }
                    self.last_rx = Some(now);
                    self.last_t_s = s.t_s;
                    return Some(s);
                }
                Ok(Item::Malformed { line, error }) => {
                    self.malformed += 1;
                    let total = self.malformed;
                    self.emit(SourceEvent::Malformed { line, error, total });
                }
                Ok(Item::End) => {
                    self.ended = true;
                    self.emit(SourceEvent::Ended { reason: "eof" });
                    return None;
                }
                Err(RecvTimeoutError::Disconnected) => {
                    self.ended = true;
                    self.emit(SourceEvent::Ended { reason: "closed" });
                    return None;
                }
                Err(RecvTimeoutError::Timeout) => {
                    if let (Some(last), None) = (self.last_rx, self.silent_since) {
                        let now = Instant::now();
                        if now - last >= timeout {
                            self.silent_since = Some(now);
                            let after_s = (now - last).as_secs_f64();
                            let last_t_s = self.last_t_s;
                            self.emit(SourceEvent::Silent { after_s, last_t_s });
                        }
                    }
                }
            }
        }
    }
}

impl Source for LiveSource {
    fn set_event_hook(&mut self, hook: EventHook) {
        self.hook = Some(hook);
    }
    fn malformed(&self) -> u64 {
        self.malformed
    }
}
