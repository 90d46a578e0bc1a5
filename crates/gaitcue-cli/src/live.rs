//! Live sessions (`gaitcue run`), the sensor streamer (`gaitcue send`), audio devices (`gaitcue audio`)
//! and CSV exports (`gaitcue export`). The session drives the core's one loop
//! ([`gaitcue_core::run_trial`]) from any source into the metronome, storing everything as it goes.

mod status;

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use gaitcue_core::protocol::Direction;
use gaitcue_core::{
    run_trial, CadenceMode, Controller, ControllerConfig, CueOutput, CueTrain, Sample,
    SampleSource, Step, StrategyKind, TrialPlan,
};
use gaitcue_io::audio::{AudioSpec, Metronome, MetronomeConfig, Shared, Tee};
use gaitcue_io::db::{
    sample_fault_text, SessionEnd, SessionKind, SessionLog, SessionMeta, StudyDb, WriterOptions,
};
use gaitcue_io::input::{self, Axis, InputSpec, Paced, SourceEvent, SourceOptions, Units};
use rand::SeedableRng;
use status::{Status, StatusMode};
use std::cell::{Cell, RefCell};
use std::path::PathBuf;
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Kind of session stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum KindArg {
    Live,
    Trial,
    Control,
    Training,
}

#[derive(Args)]
pub struct RunArgs {
    /// Sensor input: file:REC.csv[?pace=realtime&speed=X], udp://HOST:PORT, stdin,
    /// serial:///dev/ttyX?baud=N (feature `serial`) or sim[:SEED].
    #[arg(long)]
    pub input: String,
    /// Sagittal axis: gyr_x, gyr_y or gyr_z, optionally signed (-gyr_x), or a projection a,b,c / proj:a,b,c.
    #[arg(long, default_value = "gyr_x", allow_hyphen_values = true)]
    pub axis: String,
    /// Unit of the gyro values: deg/s or rad/s.
    #[arg(long, default_value = "deg/s")]
    pub units: String,
    /// Sample rate (Hz) of a stream without timestamps (lines gyr_x,gyr_y,gyr_z).
    #[arg(long)]
    pub rate: Option<f64>,
    /// Cue strategy.
    #[arg(long, default_value = "fixed", value_parser = ["fixed", "proportional", "adaptive", "adaptive-plus"])]
    pub strategy: String,
    /// Target cadence (stride Hz). Or give --baseline-hz and --direction.
    #[arg(long)]
    pub target_hz: Option<f64>,
    /// Baseline cadence from the control walk (stride Hz); sets the safety bounds (±35 %).
    #[arg(long)]
    pub baseline_hz: Option<f64>,
    /// Target = baseline × 1.2 (up) or × 0.8 (down).
    #[arg(long)]
    pub direction: Option<Direction>,
    /// Window cadence: instant (the paper) or window-mean.
    #[arg(long, default_value = "instant")]
    pub cadence: CadenceMode,
    /// Metronome output: none, wav:FILE[?rate=HZ&format=i16|f32], card or card:NAME (feature `audio`).
    #[arg(long, default_value = "none")]
    pub audio: String,
    /// Output latency to compensate (ms): from writing a frame to hearing it. No beat is scheduled earlier
    /// than this after a decision. Default 0 for wav/none, 100 for a sound card.
    #[arg(long)]
    pub output_latency_ms: Option<f64>,
    /// Study database (created if missing).
    #[arg(long, default_value = "gaitcue-out/study.sqlite")]
    pub db: PathBuf,
    /// Participant id (a bare participant row is created if new).
    #[arg(long)]
    pub participant: Option<String>,
    /// Condition label stored with the session (e.g. adaptive-up).
    #[arg(long)]
    pub condition: Option<String>,
    /// Kind of session stored.
    #[arg(long, value_enum, default_value = "live")]
    pub kind: KindArg,
    /// Session length (s of sensor time).
    #[arg(long, default_value_t = 420.0)]
    pub duration: f64,
    /// Cues are allowed in the first this many seconds (the paper: 360 of 420).
    #[arg(long, default_value_t = 360.0)]
    pub cue_window: f64,
    /// Seed of the adaptive strategy's random starts (and of sim when no SEED is given).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Wall time without data after which the stream counts as stopped (s): cueing stops and pending
    /// beats are cancelled until data returns.
    #[arg(long, default_value_t = 1.0)]
    pub silence_timeout_s: f64,
    /// Beats per train.
    #[arg(long, default_value_t = 8)]
    pub beats_per_train: u32,
    /// Pace of the simulated participant (1 = real time).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Status display.
    #[arg(long, value_enum, default_value = "auto")]
    pub status: StatusMode,
}

#[derive(Args)]
pub struct SendArgs {
    /// Recording to replay: file:REC.csv (or a path to a .csv).
    #[arg(long)]
    pub input: String,
    /// Destination: udp://HOST:PORT.
    #[arg(long)]
    pub to: String,
    /// realtime (the pace of the timestamps) or fast.
    #[arg(long, default_value = "realtime", value_parser = ["realtime", "fast"])]
    pub pace: String,
    /// Speed-up of the real-time pace.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Samples per datagram.
    #[arg(long, default_value_t = 1)]
    pub batch: usize,
    /// Leave out the timestamp column (the receiver then needs --rate).
    #[arg(long)]
    pub no_timestamps: bool,
    /// Do not send the EOF line at the end.
    #[arg(long)]
    pub no_eof: bool,
    /// Send only the first this many seconds.
    #[arg(long)]
    pub duration: Option<f64>,
}

#[derive(Subcommand)]
pub enum AudioCommand {
    /// List sound-card outputs.
    Devices,
}

#[derive(Args)]
pub struct AudioArgs {
    #[command(subcommand)]
    pub command: AudioCommand,
}

#[derive(Args)]
pub struct ExportArgs {
    /// Study database.
    #[arg(long)]
    pub db: PathBuf,
    /// Session id (default: the latest).
    #[arg(long)]
    pub session: Option<i64>,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
}

/// Target and baseline from the options (and, for a simulated participant, their preferred cadence).
fn targets(a: &RunArgs, sim_pref_hz: Option<f64>) -> Result<(f64, f64)> {
    let check = |name: &str, v: f64| -> Result<f64> {
        if v.is_finite() && v > 0.0 && v < 10.0 {
            Ok(v)
        } else {
            bail!("--{name} {v}: expected a stride frequency in Hz (0 < f < 10)")
        }
    };
    let baseline = a.baseline_hz.map(|b| check("baseline-hz", b)).transpose()?;
    if let Some(t) = a.target_hz {
        let t = check("target-hz", t)?;
        return Ok((t, baseline.unwrap_or(t)));
    }
    let baseline = match (baseline, sim_pref_hz) {
        (Some(b), _) => b,
        (None, Some(p)) => p,
        (None, None) if a.kind == KindArg::Control || a.cue_window <= 0.0 => return Ok((1.0, 1.0)),
        (None, None) => {
            bail!("give --target-hz F, or --baseline-hz F with --direction up|down")
        }
    };
    let dir = match (a.direction, sim_pref_hz) {
        (Some(d), _) => d,
        (None, Some(_)) => Direction::Up,
        (None, None) => bail!("--baseline-hz needs --direction up|down (or give --target-hz)"),
    };
    Ok((baseline * dir.target_factor(), baseline))
}

/// Rate-limits operator messages per kind: the first few, then every 100th.
struct Throttle([u64; 16]);

impl Throttle {
    fn show(&mut self, k: usize) -> Option<u64> {
        let c = &mut self.0[k % 16];
        *c += 1;
        (*c <= 3 || (*c).is_multiple_of(100)).then_some(*c)
    }
}

fn fault_index(kind: &str) -> usize {
    kind.bytes()
        .fold(0usize, |h, b| h.wrapping_mul(31).wrapping_add(b as usize))
        % 16
}

/// Everything the loop's observer touches.
struct Observer {
    log: SessionLog,
    metronome: Rc<RefCell<Metronome>>,
    status: Arc<Status>,
    t0: Option<f64>,
    last_t: f64,
    cue_until_s: f64,
    throttle: Throttle,
}

impl Observer {
    #[inline]
    fn observe(&mut self, s: &Sample, step: &Step) {
        self.log.record(s, step);
        if s.t_s.is_finite() {
            let t0 = *self.t0.get_or_insert(s.t_s);
            if s.t_s > self.last_t || !self.last_t.is_finite() {
                self.last_t = s.t_s;
            }
            self.metronome.borrow_mut().advance(s.t_s);
            self.status
                .on_step(s.t_s - t0, s.t_s, step, s.t_s - t0 < self.cue_until_s);
        }
        if let Some(f) = &step.fault {
            let (kind, detail) = sample_fault_text(f);
            if let Some(n) = self.throttle.show(fault_index(kind)) {
                self.status.message(format!("{kind} (#{n}): {detail}"));
            }
        }
        if let Some(w) = step.walking_changed {
            self.status.message(if w {
                "walking detected".to_string()
            } else {
                "walking stopped: no strides, cues or model updates until it resumes".to_string()
            });
        }
    }
}

/// Shared ears of a simulated participant as a cue output.
struct Ears<'a, T>(&'a RefCell<T>);

impl<T: CueOutput> CueOutput for Ears<'_, T> {
    fn play(&mut self, train: &CueTrain) {
        self.0.borrow_mut().play(train);
    }
}

struct SimSource<'a, T>(&'a RefCell<T>);

impl<T: SampleSource> SampleSource for SimSource<'_, T> {
    fn next_sample(&mut self) -> Option<Sample> {
        self.0.borrow_mut().next_sample()
    }
}

/// The Ctrl-C / SIGTERM flag, cleared for the caller. There is one handler per process (ctrlc allows no
/// more), installed on first use, so every session of a study run gets a working Ctrl-C; a second
/// Ctrl-C during a session leaves at once (the database holds everything up to the last commit).
fn stop_flag() -> Arc<AtomicBool> {
    static STOP: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();
    let flag = STOP.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let f = flag.clone();
        let _ = ctrlc::set_handler(move || {
            if f.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
        });
        flag
    });
    flag.store(false, Ordering::SeqCst);
    flag.clone()
}

pub fn run(a: RunArgs) -> Result<()> {
    let input_spec: InputSpec = a.input.parse()?;
    let audio_spec: AudioSpec = a.audio.parse()?;
    let axis: Axis = a.axis.parse()?;
    let units: Units = a.units.parse()?;
    if !(a.duration.is_finite() && a.duration > 0.0) {
        bail!(
            "--duration {}: must be a positive number of seconds",
            a.duration
        );
    }
    if !(a.silence_timeout_s.is_finite() && a.silence_timeout_s > 0.0) {
        bail!(
            "--silence-timeout-s {}: must be positive",
            a.silence_timeout_s
        );
    }
    if !(a.speed.is_finite() && a.speed > 0.0) {
        bail!("--speed {}: must be positive", a.speed);
    }

    // A simulated participant, if asked for.
    let sim = match &input_spec {
        InputSpec::Sim { seed } => {
            let seed = seed.unwrap_or(a.seed);
            let traits = gaitcue_sim::CohortDistribution::default()
                .draw(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed));
            let person = gaitcue_sim::SimulatedParticipant::new(traits, seed.wrapping_add(1))
                .context("simulated participant")?
                .with_beats_per_stride(2)
                .context("simulated participant")?;
            Some((seed, RefCell::new(person)))
        }
        _ => None,
    };
    let sim_pref = sim
        .as_ref()
        .map(|(_, p)| p.borrow().traits().preferred_stride_hz);
    let (target_hz, baseline_hz) = targets(&a, sim_pref)?;

    let is_card = matches!(audio_spec, AudioSpec::Card { .. });
    let latency_ms = a
        .output_latency_ms
        .unwrap_or(if is_card { 100.0 } else { 0.0 });
    if !(latency_ms.is_finite() && (0.0..=2000.0).contains(&latency_ms)) {
        bail!("--output-latency-ms {latency_ms}: expected 0..2000");
    }
    let strategy = StrategyKind::from_name(&a.strategy, a.seed)?;
    let mut cfg = ControllerConfig::paper(strategy, target_hz, baseline_hz);
    cfg.estimator.cadence = a.cadence;
    cfg.beats.output_latency_s = latency_ms / 1000.0;
    cfg.beats.beats_per_train = a.beats_per_train;
    let mut controller = Controller::new(cfg)?;
    let cue_until_s = if a.kind == KindArg::Control {
        0.0
    } else {
        a.cue_window.clamp(0.0, a.duration)
    };
    let plan = TrialPlan {
        duration_s: a.duration,
        cue_until_s,
    };

    // The metronome first: a WAV that cannot be created is an error before anything is stored; a sound
    // card that cannot be opened is a fault, and the session runs on a silent stream.
    let mcfg = MetronomeConfig {
        output_latency_s: latency_ms / 1000.0,
        ..Default::default()
    };
    let (metronome, audio_problem) = match Metronome::open(&audio_spec, mcfg) {
        Ok(m) => (m, None),
        Err(e) if is_card => (
            Metronome::virtual_stream(mcfg, 48_000, "none (sound card unavailable)"),
            Some(e.to_string()),
        ),
        Err(e) => return Err(e).context("opening the audio output"),
    };

    // The source.
    let stop = stop_flag();
    let opts = SourceOptions {
        conversion: input::Conversion { axis, units },
        rate_hz: a.rate,
        silence_timeout_s: a.silence_timeout_s,
        stop: stop.clone(),
    };
    let mut io_source = match &input_spec {
        InputSpec::Sim { .. } => None,
        spec => {
            Some(input::open(spec, &opts).with_context(|| format!("opening --input {}", a.input))?)
        }
    };

    // The database.
    if let Some(dir) = a.db.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
    }
    let db = StudyDb::open(&a.db)?;
    let kind = match a.kind {
        KindArg::Live => SessionKind::Live,
        KindArg::Trial => SessionKind::Trial,
        KindArg::Control => SessionKind::Control,
        KindArg::Training => SessionKind::Training,
    };
    let kind = if sim.is_some() && kind == SessionKind::Live {
        SessionKind::Sim
    } else {
        kind
    };
    let config_json = serde_json::json!({
        "controller": cfg,
        "plan": plan,
        "input": a.input,
        "input_spec": input_spec,
        "axis": axis,
        "units": units,
        "rate_hz": a.rate,
        "audio": a.audio,
        "audio_spec": audio_spec,
        "metronome": mcfg,
        "audio_rate_hz": metronome.rate_hz(),
        "silence_timeout_s": a.silence_timeout_s,
        "sim_seed": sim.as_ref().map(|(s, _)| *s),
        "sim_traits": sim.as_ref().map(|(_, p)| *p.borrow().traits()),
        "command": std::env::args().collect::<Vec<_>>(),
    });
    let meta = SessionMeta {
        participant_id: a.participant.clone(),
        kind,
        condition: a.condition.clone(),
        strategy: Some(a.strategy.clone()),
        direction: a.direction.map(|d| d.as_str().to_string()),
        target_hz: Some(target_hz),
        baseline_hz: Some(baseline_hz),
        seed: Some(a.seed),
        config: config_json,
        input: Some(a.input.clone()),
        audio: Some(a.audio.clone()),
    };
    let session = db.start_session(&meta)?;
    let writer = db.writer(session, WriterOptions::default())?;
    let log = writer.log();

    let metronome = Rc::new(RefCell::new(metronome));
    metronome.borrow_mut().set_log(Box::new(log.clone()));

    // Operator view.
    let (status, messages) = Status::new(target_hz, controller.config().band_hz());
    let done = Arc::new(AtomicBool::new(false));
    let status_done = status::spawn(status.clone(), messages, a.status, done.clone());
    status.message(format!(
        "session {session} → {} | input {} | audio {} | strategy {} | target {target_hz:.4} Hz ({:.1} steps/min), baseline {baseline_hz:.4} Hz | Ctrl-C ends the session",
        a.db.display(),
        a.input,
        metronome.borrow().description(),
        a.strategy,
        gaitcue_core::steps_per_min(target_hz),
    ));
    if let Some(msg) = &audio_problem {
        log.record_fault(None, "audio_unavailable", msg);
        status.add_fault();
        status.message(format!(
            "audio output unavailable, the session runs and records without sound: {msg}"
        ));
    }

    // Source events: malformed lines, silence, end.
    let end_reason: Rc<Cell<&'static str>> = Rc::new(Cell::new("duration"));
    if let Some(src) = &mut io_source {
        let log = log.clone();
        let status = status.clone();
        let met = metronome.clone();
        let end = end_reason.clone();
        let origin = a.input.clone();
        src.set_event_hook(Box::new(move |e: &SourceEvent| match e {
            SourceEvent::Ready { detail } => status.message(detail.clone()),
            SourceEvent::Malformed { line, error, total } => {
                let d = format!("{origin}, line {line}, {error}; skipped");
                log.record_fault(None, "malformed_line", &d);
                status.add_fault();
                if *total <= 3 || total.is_multiple_of(100) {
                    status.message(format!("malformed line #{total}: {d}"));
                }
            }
            SourceEvent::Silent { after_s, last_t_s } => {
                met.borrow_mut().cancel_from(*last_t_s);
                status.set_silent(true);
                status.add_fault();
                let d = format!(
                    "no data for {after_s:.1} s after t_s {last_t_s}: cueing stopped and pending beats cancelled until data returns"
                );
                log.record_fault(Some(*last_t_s).filter(|t| t.is_finite()), "stream_silent", &d);
                status.message(d);
            }
            SourceEvent::Resumed { silent_for_s } => {
                status.set_silent(false);
                let d = format!("data is back after {silent_for_s:.1} s; cueing resumes");
                log.record_fault(None, "stream_resumed", &d);
                status.message(d);
            }
            SourceEvent::Error { message } => {
                log.record_fault(None, "input_error", message);
                status.message(format!("input failed: {message}"));
                end.set("input_error");
            }
            SourceEvent::Ended { reason } => {
                if end.get() != "input_error" {
                    end.set(reason);
                }
            }
        }));
    }

    let mut observer = Observer {
        log: log.clone(),
        metronome: metronome.clone(),
        status: status.clone(),
        t0: None,
        last_t: f64::NAN,
        cue_until_s,
        throttle: Throttle([0; 16]),
    };
    let trial = match (&mut io_source, &sim) {
        (Some(src), _) => {
            let mut out = Shared(metronome.clone());
            run_trial(&mut controller, &mut **src, &mut out, plan, |s, st| {
                observer.observe(s, st)
            })
        }
        (None, Some((_, person))) => {
            let mut src = Paced::new(SimSource(person), a.speed, stop.clone());
            let mut out = Tee(Shared(metronome.clone()), Ears(person));
            let t = run_trial(&mut controller, &mut src, &mut out, plan, |s, st| {
                observer.observe(s, st)
            });
            if stop.load(Ordering::Relaxed) {
                end_reason.set("stopped");
            }
            t
        }
        (None, None) => unreachable!("a source was opened"),
    };
    let stopped = stop.load(Ordering::Relaxed);
    if stopped && end_reason.get() == "duration" {
        end_reason.set("stopped");
    }

    let end_t = observer.last_t;
    let met_result = metronome.borrow_mut().finish(end_t);
    let met_stats = metronome.borrow().stats();
    let malformed = io_source.as_ref().map(|s| s.malformed()).unwrap_or(0);
    let cue_on_s = gaitcue_core::beats::cue_on_time_s(&trial.trains, end_t);
    let summary = serde_json::json!({
        "session": session,
        "db": a.db.display().to_string(),
        "end_reason": end_reason.get(),
        "samples": trial.samples,
        "strides": trial.strides,
        "windows": trial.windows.len(),
        "trains": trial.trains.len(),
        "sample_faults": trial.faults,
        "malformed_lines": malformed,
        "cue_on_s": cue_on_s,
        "beats": met_stats,
        "audio": metronome.borrow().description(),
        "audio_failed": metronome.borrow().failed(),
        "audio_origin_t_s": metronome.borrow().origin_t_s(),
        "audio_rate_hz": metronome.borrow().rate_hz(),
        "t0_s": observer.t0,
        "end_t_s": Some(end_t).filter(|t| t.is_finite()),
        "db_dropped_records": log.dropped(),
    });
    drop(observer);
    let stats = writer.finish(SessionEnd {
        reason: end_reason.get().to_string(),
        t0_s: Some(trial.t0_s).filter(|_| trial.samples > 0),
        end_t_s: Some(end_t).filter(|t| t.is_finite()),
        summary: summary.clone(),
    });
    done.store(true, Ordering::Relaxed);
    let _ = status_done.recv_timeout(std::time::Duration::from_millis(1000));
    let stats = stats.context("storing the session")?;
    println!("{}", serde_json::to_string_pretty(&summary)?);
    eprintln!(
        "gaitcue: session {session} ended ({}): {} samples, {} windows, {} trains, {} beats played, {} faults stored in {}",
        end_reason.get(),
        stats.samples,
        trial.windows.len(),
        trial.trains.len(),
        met_stats.played + met_stats.late,
        log.faults(),
        a.db.display()
    );
    eprintln!(
        "gaitcue: export it with: gaitcue export --db {} --session {session} --out DIR",
        a.db.display()
    );
    if let Err(e) = met_result {
        eprintln!("gaitcue: audio output: {e}");
    }
    Ok(())
}

pub fn send(a: SendArgs) -> Result<()> {
    let (path, spec_pace) = match a.input.parse::<InputSpec>()? {
        InputSpec::File { path, pace } => (path, pace),
        _ => bail!(
            "--input {}: gaitcue send replays a recording (file:REC.csv)",
            a.input
        ),
    };
    let Some(to) = a.to.strip_prefix("udp://") else {
        bail!("--to {}: expected udp://HOST:PORT", a.to);
    };
    if !(a.speed.is_finite() && a.speed > 0.0) {
        bail!("--speed {}: must be positive", a.speed);
    }
    let realtime = match (a.pace.as_str(), spec_pace) {
        ("fast", _) => None,
        (_, input::Pace::Realtime { speed }) => Some(speed * a.speed),
        _ => Some(a.speed),
    };
    let stop = stop_flag();
    let stats = gaitcue_io::send::send_file(
        &path,
        to,
        gaitcue_io::send::SendOptions {
            realtime_speed: realtime,
            lines_per_datagram: a.batch.max(1),
            without_timestamps: a.no_timestamps,
            send_eof: !a.no_eof,
            max_duration_s: a.duration,
        },
        &stop,
    )?;
    eprintln!(
        "gaitcue: sent {} samples in {} datagrams to udp://{to} ({} malformed lines skipped)",
        stats.samples, stats.datagrams, stats.skipped_lines
    );
    Ok(())
}

pub fn audio(a: AudioArgs) -> Result<()> {
    match a.command {
        AudioCommand::Devices => {
            let devices = gaitcue_io::audio::list_devices()?;
            let usable: Vec<_> = devices
                .iter()
                .filter(|d| !d.config.starts_with("unusable"))
                .collect();
            if usable.is_empty() {
                println!(
                    "no usable audio output device found (this machine has no sound card?); \
                     run sessions with --audio wav:FILE or --audio none"
                );
                for d in &devices {
                    println!("  (listed but unusable) {}: {}", d.name, d.config);
                }
                return Ok(());
            }
            for d in &devices {
                println!(
                    "{} {}: {}",
                    if d.is_default { "*" } else { " " },
                    d.name,
                    d.config
                );
            }
            println!("(* = default; use --audio card or --audio card:NAME)");
            Ok(())
        }
    }
}

pub fn export(a: ExportArgs) -> Result<()> {
    if !a.db.exists() {
        bail!("{}: no such database", a.db.display());
    }
    let db = StudyDb::open(&a.db)?;
    let id = match a.session {
        Some(id) => id,
        None => match db.sessions()?.last() {
            Some(s) => s.id,
            None => bail!("{} holds no session", a.db.display()),
        },
    };
    let files = db.export_session(id, &a.out)?;
    for f in &files {
        println!("{}", f.display());
    }
    eprintln!(
        "gaitcue: session {id} exported to {} ({} files)",
        a.out.display(),
        files.len()
    );
    Ok(())
}
