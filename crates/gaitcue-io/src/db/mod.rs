//! The study database (SQLite, one file per study): participants, sessions with their configuration, seed
//! and software version, raw samples, strides, windows (estimator output, decision and model), beat
//! trains, beats (scheduled and rendered), faults, and NASA-TLX answers.
//!
//! Durability: the file is in WAL mode; a [`SessionWriter`] owns a writer thread with its own connection
//! that commits at least every [`WriterOptions::commit_interval`] (200 ms by default), so a crash or kill
//! leaves every sample up to the last commit readable. The loop hands records over through a bounded
//! channel with `try_send`: it never waits for the disk. If the channel is ever full the record is
//! dropped and counted, and the count is stored as a `db_queue_full` fault (the channel holds
//! [`WriterOptions::capacity`] records, minutes of data at any sensor rate, so it does not fill in practice).

mod export;
mod rows;

pub use export::export_session;
pub use rows::Rows;

use crate::audio::{BeatLog, BeatRecord};
use crate::error::{IoError, Result};
use gaitcue_core::{CueTrain, Sample, SampleFault, Step, StrideEvent, WindowReport};
use rusqlite::{params, Connection, OptionalExtension};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Schema version stored in `meta`.
pub const SCHEMA_VERSION: &str = "1";
const SCHEMA: &str = include_str!("schema.sql");

/// A session's row id.
pub type SessionId = i64;

/// A participant (the paper's demographic survey).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Participant {
    pub id: String,
    pub age: Option<u32>,
    pub sex: Option<String>,
    pub height_m: Option<f64>,
    pub mass_kg: Option<f64>,
    /// `left` or `right`.
    pub dominant_leg: Option<String>,
    pub notes: Option<String>,
}

/// Kind of session.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SessionKind {
    Control,
    Trial,
    Live,
    Sim,
    Training,
}

impl SessionKind {
    pub fn as_str(self) -> &'static str {
        match self {
            SessionKind::Control => "control",
            SessionKind::Trial => "trial",
            SessionKind::Live => "live",
            SessionKind::Sim => "sim",
            SessionKind::Training => "training",
        }
    }
}

/// What is known about a session when it starts.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SessionMeta {
    pub participant_id: Option<String>,
    pub kind: SessionKind,
    /// E.g. `adaptive-up`.
    pub condition: Option<String>,
    pub strategy: Option<String>,
    /// `up` or `down`.
    pub direction: Option<String>,
    pub target_hz: Option<f64>,
    pub baseline_hz: Option<f64>,
    pub seed: Option<u64>,
    /// The whole configuration (controller, plan, input, audio, ...).
    pub config: serde_json::Value,
    pub input: Option<String>,
    pub audio: Option<String>,
}

impl SessionMeta {
    pub fn new(kind: SessionKind, config: serde_json::Value) -> Self {
        SessionMeta {
            participant_id: None,
            kind,
            condition: None,
            strategy: None,
            direction: None,
            target_hz: None,
            baseline_hz: None,
            seed: None,
            config,
            input: None,
            audio: None,
        }
    }
}

/// Raw NASA-TLX answers (0–100 each).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Tlx {
    pub mental: f64,
    pub physical: f64,
    pub temporal: f64,
    pub performance: f64,
    pub effort: f64,
    pub frustration: f64,
}

impl Tlx {
    /// Subscale names in the order of the questionnaire.
    pub const SUBSCALES: [&'static str; 6] = [
        "mental",
        "physical",
        "temporal",
        "performance",
        "effort",
        "frustration",
    ];

    /// From the six subscales in [`Self::SUBSCALES`] order; each must be within 0–100.
    pub fn from_array(v: [f64; 6]) -> Result<Self, String> {
        for (name, x) in Self::SUBSCALES.iter().zip(v) {
            if !(x.is_finite() && (0.0..=100.0).contains(&x)) {
                return Err(format!("TLX {name} must be within 0–100, got {x}"));
            }
        }
        Ok(Tlx {
            mental: v[0],
            physical: v[1],
            temporal: v[2],
            performance: v[3],
            effort: v[4],
            frustration: v[5],
        })
    }

    pub fn to_array(&self) -> [f64; 6] {
        [
            self.mental,
            self.physical,
            self.temporal,
            self.performance,
            self.effort,
            self.frustration,
        ]
    }

    /// The paper's score: the sum of the six raw subscales (0–600).
    pub fn sum(&self) -> f64 {
        self.to_array().iter().sum()
    }

    /// Raw TLX: the mean of the six subscales.
    pub fn raw_score(&self) -> f64 {
        (self.mental
            + self.physical
            + self.temporal
            + self.performance
            + self.effort
            + self.frustration)
            / 6.0
    }
}

/// How a session ended, written by [`SessionWriter::finish`].
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct SessionEnd {
    /// E.g. `duration`, `eof`, `stopped`, `error`.
    pub reason: String,
    pub t0_s: Option<f64>,
    pub end_t_s: Option<f64>,
    /// Anything else worth keeping (counts, output statistics).
    pub summary: serde_json::Value,
}

/// One session as listed from the database.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SessionRow {
    pub id: SessionId,
    pub participant_id: Option<String>,
    pub kind: String,
    pub condition: Option<String>,
    pub strategy: Option<String>,
    pub started_at: String,
    pub end_reason: Option<String>,
    pub n_samples: Option<i64>,
}

/// Writer thread settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WriterOptions {
    /// Records the channel holds.
    pub capacity: usize,
    /// Longest time between commits.
    pub commit_interval: Duration,
}

impl Default for WriterOptions {
    fn default() -> Self {
        WriterOptions {
            capacity: 1 << 16,
            commit_interval: Duration::from_millis(200),
        }
    }
}

/// UTC ISO 8601 of a Unix time (s).
pub fn iso_utc(unix_s: f64) -> String {
    let secs = unix_s.floor() as i64;
    let ms = ((unix_s - secs as f64) * 1000.0).floor() as i64;
    let days = secs.div_euclid(86_400);
    let sod = secs.rem_euclid(86_400);
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = if m <= 2 { y + 1 } else { y };
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}.{ms:03}Z",
        sod / 3600,
        (sod / 60) % 60,
        sod % 60
    )
}

fn unix_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// The study database.
pub struct StudyDb {
    conn: Connection,
    path: PathBuf,
}

impl StudyDb {
    /// Open (creating if needed) the database at `path`, in WAL mode, with the schema in place.
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let conn = open_conn(&path)?;
        let db = StudyDb { conn, path };
        db.conn.execute_batch(SCHEMA).map_err(|e| db.err(e))?;
        db.conn
            .execute(
                "INSERT OR IGNORE INTO meta(key, value) VALUES ('schema_version', ?1)",
                [SCHEMA_VERSION],
            )
            .map_err(|e| db.err(e))?;
        Ok(db)
    }

    fn err(&self, e: rusqlite::Error) -> IoError {
        IoError::Db {
            path: self.path.clone(),
            source: e,
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The underlying connection (queries by analysis code).
    pub fn connection(&self) -> &Connection {
        &self.conn
    }

    /// Insert or update a participant.
    pub fn add_participant(&self, p: &Participant) -> Result<()> {
        if p.id.trim().is_empty() {
            return Err(IoError::DbContent(
                "a participant needs a non-empty id".into(),
            ));
        }
        self.conn
            .execute(
                "INSERT INTO participants(id, age, sex, height_m, mass_kg, dominant_leg, notes, created_at)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)
                 ON CONFLICT(id) DO UPDATE SET age = excluded.age, sex = excluded.sex,
                   height_m = excluded.height_m, mass_kg = excluded.mass_kg,
                   dominant_leg = excluded.dominant_leg, notes = excluded.notes",
                params![
                    p.id,
                    p.age,
                    p.sex,
                    p.height_m,
                    p.mass_kg,
                    p.dominant_leg,
                    p.notes,
                    iso_utc(unix_now())
                ],
            )
            .map_err(|e| self.err(e))?;
        Ok(())
    }

    /// Make sure a participant row exists (with only its id if it is new).
    pub fn ensure_participant(&self, id: &str) -> Result<bool> {
        if self.participant(id)?.is_some() {
            return Ok(false);
        }
        self.add_participant(&Participant {
            id: id.to_string(),
            ..Default::default()
        })?;
        Ok(true)
    }

    pub fn participant(&self, id: &str) -> Result<Option<Participant>> {
        self.conn
            .query_row(
                "SELECT id, age, sex, height_m, mass_kg, dominant_leg, notes FROM participants WHERE id = ?1",
                [id],
                |r| {
                    Ok(Participant {
                        id: r.get(0)?,
                        age: r.get(1)?,
                        sex: r.get(2)?,
                        height_m: r.get(3)?,
                        mass_kg: r.get(4)?,
                        dominant_leg: r.get(5)?,
                        notes: r.get(6)?,
                    })
                },
            )
            .optional()
            .map_err(|e| self.err(e))
    }

    /// Create a session row; returns its id. The software version and start time are filled in here.
    pub fn start_session(&self, meta: &SessionMeta) -> Result<SessionId> {
        if let Some(p) = &meta.participant_id {
            self.ensure_participant(p)?;
        }
        let now = unix_now();
        self.conn
            .execute(
                "INSERT INTO sessions(participant_id, kind, condition, strategy, direction, target_hz,
                   baseline_hz, seed, software_version, config_json, input, audio, started_at, started_unix_s)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14)",
                params![
                    meta.participant_id,
                    meta.kind.as_str(),
                    meta.condition,
                    meta.strategy,
                    meta.direction,
                    meta.target_hz,
                    meta.baseline_hz,
                    meta.seed.map(|s| s as i64),
                    gaitcue_core::VERSION,
                    meta.config.to_string(),
                    meta.input,
                    meta.audio,
                    iso_utc(now),
                    now
                ],
            )
            .map_err(|e| self.err(e))?;
        Ok(self.conn.last_insert_rowid())
    }

    /// Start the writer thread of `session`.
    pub fn writer(&self, session: SessionId, opts: WriterOptions) -> Result<SessionWriter> {
        SessionWriter::spawn(&self.path, session, opts)
    }

    /// Store the TLX answers of a session (replacing earlier ones).
    pub fn record_tlx(&self, session: SessionId, tlx: &Tlx) -> Result<()> {
        for (name, v) in [
            ("mental", tlx.mental),
            ("physical", tlx.physical),
            ("temporal", tlx.temporal),
            ("performance", tlx.performance),
            ("effort", tlx.effort),
            ("frustration", tlx.frustration),
        ] {
            if !(0.0..=100.0).contains(&v) {
                return Err(IoError::DbContent(format!(
                    "TLX {name} = {v} is outside 0..100"
                )));
            }
        }
        self.conn
            .execute(
                "INSERT OR REPLACE INTO tlx(session_id, mental, physical, temporal, performance, effort,
                   frustration, recorded_at) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
                params![
                    session,
                    tlx.mental,
                    tlx.physical,
                    tlx.temporal,
                    tlx.performance,
                    tlx.effort,
                    tlx.frustration,
                    iso_utc(unix_now())
                ],
            )
            .map_err(|e| self.err(e))?;
        Ok(())
    }

    pub fn tlx(&self, session: SessionId) -> Result<Option<Tlx>> {
        self.conn
            .query_row(
                "SELECT mental, physical, temporal, performance, effort, frustration FROM tlx WHERE session_id = ?1",
                [session],
                |r| {
                    Ok(Tlx {
                        mental: r.get(0)?,
                        physical: r.get(1)?,
                        temporal: r.get(2)?,
                        performance: r.get(3)?,
                        effort: r.get(4)?,
                        frustration: r.get(5)?,
                    })
                },
            )
            .optional()
            .map_err(|e| self.err(e))
    }

    /// Every session, oldest first.
    pub fn sessions(&self) -> Result<Vec<SessionRow>> {
        let mut st = self
            .conn
            .prepare(
                "SELECT id, participant_id, kind, condition, strategy, started_at, end_reason, n_samples
                 FROM sessions ORDER BY id",
            )
            .map_err(|e| self.err(e))?;
        let rows = st
            .query_map([], |r| {
                Ok(SessionRow {
                    id: r.get(0)?,
                    participant_id: r.get(1)?,
                    kind: r.get(2)?,
                    condition: r.get(3)?,
                    strategy: r.get(4)?,
                    started_at: r.get(5)?,
                    end_reason: r.get(6)?,
                    n_samples: r.get(7)?,
                })
            })
            .map_err(|e| self.err(e))?;
        rows.collect::<std::result::Result<_, _>>()
            .map_err(|e| self.err(e))
    }

    /// Whether session `id` exists.
    pub fn has_session(&self, id: SessionId) -> Result<bool> {
        self.conn
            .query_row("SELECT 1 FROM sessions WHERE id = ?1", [id], |_| Ok(()))
            .optional()
            .map(|o| o.is_some())
            .map_err(|e| self.err(e))
    }

    /// Write session `id` as CSV files into `dir`; returns the files written.
    pub fn export_session(&self, id: SessionId, dir: &Path) -> Result<Vec<PathBuf>> {
        export_session(self, id, dir)
    }
}

fn open_conn(path: &Path) -> Result<Connection> {
    let e = |source| IoError::Db {
        path: path.to_path_buf(),
        source,
    };
    let conn = Connection::open(path).map_err(e)?;
    conn.busy_timeout(Duration::from_secs(5)).map_err(e)?;
    conn.pragma_update(None, "journal_mode", "WAL").map_err(e)?;
    conn.pragma_update(None, "synchronous", "NORMAL")
        .map_err(e)?;
    conn.pragma_update(None, "foreign_keys", "ON").map_err(e)?;
    Ok(conn)
}

/// A record handed to the writer thread. Small and heap-free except for faults' text.
#[derive(Debug)]
enum Msg {
    Sample {
        seq: u64,
        sample: Sample,
    },
    SampleFault {
        seq: u64,
        fault: SampleFault,
    },
    Stride(StrideEvent),
    Window(WindowReport),
    Train {
        train: CueTrain,
        window: Option<u64>,
    },
    Beat(BeatRecord),
    Fault {
        t_s: Option<f64>,
        kind: String,
        detail: String,
    },
    Finish(Box<SessionEnd>),
}

struct WriterShared {
    seq: AtomicU64,
    dropped: AtomicU64,
    faults: AtomicU64,
    t0_wall: Instant,
    error: Mutex<Option<String>>,
}

/// A cloneable handle that sends one session's records to its writer thread. Every method returns at
/// once; none allocates except those that carry text (faults).
#[derive(Clone)]
pub struct SessionLog {
    tx: SyncSender<Msg>,
    shared: Arc<WriterShared>,
    session: SessionId,
}

impl SessionLog {
    pub fn session(&self) -> SessionId {
        self.session
    }

    #[inline]
    fn send(&self, m: Msg) {
        match self.tx.try_send(m) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                self.shared.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Record one sample and everything its step produced (stride, window, train, sample fault).
    #[inline]
    pub fn record(&self, sample: &Sample, step: &Step) {
        let seq = self.shared.seq.fetch_add(1, Ordering::Relaxed);
        self.send(Msg::Sample {
            seq,
            sample: *sample,
        });
        self.send_events(seq, step);
    }

    /// Record what a step produced without its raw sample (a simulation, whose samples follow from its
    /// seed and configuration).
    #[inline]
    pub fn record_events(&self, step: &Step) {
        let seq = self.shared.seq.fetch_add(1, Ordering::Relaxed);
        self.send_events(seq, step);
    }

    #[inline]
    fn send_events(&self, seq: u64, step: &Step) {
        if let Some(fault) = step.fault {
            self.shared.faults.fetch_add(1, Ordering::Relaxed);
            self.send(Msg::SampleFault { seq, fault });
        }
        if let Some(s) = step.stride {
            self.send(Msg::Stride(s));
        }
        if let Some(w) = step.window {
            self.send(Msg::Window(w));
        }
        if let Some(train) = step.train {
            self.send(Msg::Train {
                train,
                window: step.window.map(|w| w.window.index),
            });
        }
    }

    /// Record a sample alone (no controller step).
    pub fn record_sample(&self, sample: &Sample) {
        self.record(sample, &Step::default());
    }

    /// Record (or update) a beat.
    pub fn record_beat(&self, beat: &BeatRecord) {
        self.send(Msg::Beat(*beat));
    }

    /// Record a fault or notable event (`kind` is a short snake_case name).
    pub fn record_fault(&self, t_s: Option<f64>, kind: &str, detail: &str) {
        self.shared.faults.fetch_add(1, Ordering::Relaxed);
        self.send(Msg::Fault {
            t_s,
            kind: kind.to_string(),
            detail: detail.to_string(),
        });
    }

    /// Samples handed over so far.
    pub fn samples(&self) -> u64 {
        self.shared.seq.load(Ordering::Relaxed)
    }

    /// Records dropped because the channel was full (or the writer had stopped).
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// Faults recorded so far (sample faults included).
    pub fn faults(&self) -> u64 {
        self.shared.faults.load(Ordering::Relaxed)
    }

    /// The writer thread's error, if it failed.
    pub fn error(&self) -> Option<String> {
        self.shared.error.lock().ok().and_then(|e| e.clone())
    }
}

impl BeatLog for SessionLog {
    fn beat(&mut self, beat: &BeatRecord) {
        self.record_beat(beat);
    }
    fn fault(&mut self, t_s: f64, kind: &'static str, detail: &str) {
        self.record_fault(Some(t_s).filter(|t| t.is_finite()), kind, detail);
    }
}

/// What the writer stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct WriterStats {
    pub samples: u64,
    pub dropped: u64,
    pub commits: u64,
}

/// Owns the writer thread of one session; derefs to its [`SessionLog`].
pub struct SessionWriter {
    log: SessionLog,
    join: Option<std::thread::JoinHandle<Result<WriterStats>>>,
    path: PathBuf,
}

impl std::ops::Deref for SessionWriter {
    type Target = SessionLog;
    fn deref(&self) -> &SessionLog {
        &self.log
    }
}

impl SessionWriter {
    fn spawn(path: &Path, session: SessionId, opts: WriterOptions) -> Result<Self> {
        let conn = open_conn(path)?;
        let (tx, rx) = sync_channel(opts.capacity.max(16));
        let shared = Arc::new(WriterShared {
            seq: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            faults: AtomicU64::new(0),
            t0_wall: Instant::now(),
            error: Mutex::new(None),
        });
        let sh = shared.clone();
        let p = path.to_path_buf();
        let join = std::thread::Builder::new()
            .name("gaitcue-db".into())
            .spawn(move || {
                let r = writer_loop(conn, rx, session, opts, &sh)
                    .map_err(|e| IoError::Db { path: p, source: e });
                if let Err(e) = &r {
                    if let Ok(mut g) = sh.error.lock() {
                        *g = Some(e.to_string());
                    }
                }
                r
            })
            .map_err(|e| IoError::io("cannot start the database writer", e))?;
        Ok(SessionWriter {
            log: SessionLog {
                tx,
                shared,
                session,
            },
            join: Some(join),
            path: path.to_path_buf(),
        })
    }

    /// A cloneable handle for other parts of the session (metronome, sources).
    pub fn log(&self) -> SessionLog {
        self.log.clone()
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Store how the session ended, commit everything and stop the thread.
    pub fn finish(mut self, end: SessionEnd) -> Result<WriterStats> {
        // Blocking send: the end must not be dropped.
        let _ = self.log.tx.send(Msg::Finish(Box::new(end)));
        self.join_thread()
    }

    fn join_thread(&mut self) -> Result<WriterStats> {
        match self.join.take() {
            None => Ok(WriterStats::default()),
            Some(j) => {
                // The thread ends when every sender is gone or it got Finish.
                match j.join() {
                    Ok(r) => r,
                    Err(_) => Err(IoError::DbContent("the database writer panicked".into())),
                }
            }
        }
    }
}

impl Drop for SessionWriter {
    fn drop(&mut self) {
        if self.join.is_some() {
            let _ = self.log.tx.send(Msg::Finish(Box::new(SessionEnd {
                reason: "aborted".into(),
                ..Default::default()
            })));
            let _ = self.join_thread();
        }
    }
}

/// Kind name and detail of a sample fault, as stored.
pub fn sample_fault_text(f: &SampleFault) -> (&'static str, String) {
    match *f {
        SampleFault::NonFiniteTimestamp => ("timestamp_not_finite", "sample skipped".into()),
        SampleFault::RepeatedTimestamp { t_s } => (
            "timestamp_repeated",
            format!("t_s {t_s} repeats the previous timestamp; sample skipped"),
        ),
        SampleFault::BackwardsTimestamp { t_s, previous_t_s } => (
            "timestamp_backwards",
            format!("t_s {t_s} is before the previous {previous_t_s}; sample skipped"),
        ),
        SampleFault::Gap { t_s, gap_s } => (
            "timestamp_gap",
            format!("{gap_s:.3} s without samples before t_s {t_s}; the window in progress is discarded"),
        ),
        SampleFault::NonFiniteSample { t_s } => (
            "sample_not_finite",
            format!("gyro value at t_s {t_s} is NaN or infinite; sample skipped"),
        ),
        SampleFault::Saturated { t_s, gyro_deg_s } => (
            "sample_saturated",
            format!("gyro {gyro_deg_s} deg/s at t_s {t_s} is at the saturation limit; clipped"),
        ),
    }
}

fn fault_t(f: &SampleFault) -> Option<f64> {
    match *f {
        SampleFault::NonFiniteTimestamp => None,
        SampleFault::RepeatedTimestamp { t_s }
        | SampleFault::BackwardsTimestamp { t_s, .. }
        | SampleFault::Gap { t_s, .. }
        | SampleFault::NonFiniteSample { t_s }
        | SampleFault::Saturated { t_s, .. } => Some(t_s),
    }
}

fn writer_loop(
    mut conn: Connection,
    rx: Receiver<Msg>,
    session: SessionId,
    opts: WriterOptions,
    shared: &WriterShared,
) -> rusqlite::Result<WriterStats> {
    let mut stats = WriterStats::default();
    let mut reported_dropped = 0u64;
    let mut tx = conn.transaction()?;
    let mut deadline = Instant::now() + opts.commit_interval;
    let mut end: Option<Box<SessionEnd>> = None;
    loop {
        let now = Instant::now();
        let wait = deadline.saturating_duration_since(now);
        match rx.recv_timeout(wait) {
            Ok(Msg::Finish(e)) => {
                end = Some(e);
                // Take what is still queued (other handles may still hold senders).
                while let Ok(m) = rx.try_recv() {
                    if !matches!(m, Msg::Finish(_)) {
                        write(&tx, session, m, shared, &mut stats)?;
                    }
                }
                break;
            }
            Ok(m) => write(&tx, session, m, shared, &mut stats)?,
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
        if Instant::now() >= deadline {
            let d = shared.dropped.load(Ordering::Relaxed);
            if d > reported_dropped {
                insert_fault(
                    &tx,
                    session,
                    None,
                    None,
                    shared,
                    "db_queue_full",
                    &format!(
                        "{} records dropped because the database writer fell behind ({d} so far)",
                        d - reported_dropped
                    ),
                )?;
                reported_dropped = d;
            }
            tx.commit()?;
            stats.commits += 1;
            tx = conn.transaction()?;
            deadline = Instant::now() + opts.commit_interval;
        }
    }
    let d = shared.dropped.load(Ordering::Relaxed);
    if d > reported_dropped {
        insert_fault(
            &tx,
            session,
            None,
            None,
            shared,
            "db_queue_full",
            &format!("{} records dropped ({d} in all)", d - reported_dropped),
        )?;
    }
    stats.dropped = d;
    if let Some(e) = end {
        let now = unix_now();
        let count = |table: &str| -> rusqlite::Result<i64> {
            tx.query_row(
                &format!("SELECT COUNT(*) FROM {table} WHERE session_id = ?1"),
                [session],
                |r| r.get(0),
            )
        };
        let (n_windows, n_trains, n_faults) =
            (count("windows")?, count("trains")?, count("faults")?);
        tx.execute(
            "UPDATE sessions SET ended_at = ?2, ended_unix_s = ?3, end_reason = ?4, t0_s = ?5, end_t_s = ?6,
               n_samples = ?7, n_windows = ?8, n_trains = ?9, n_faults = ?10, summary_json = ?11
             WHERE id = ?1",
            params![
                session,
                iso_utc(now),
                now,
                e.reason,
                e.t0_s,
                e.end_t_s,
                stats.samples as i64,
                n_windows,
                n_trains,
                n_faults,
                e.summary.to_string()
            ],
        )?;
    }
    tx.commit()?;
    stats.commits += 1;
    Ok(stats)
}

fn insert_fault(
    tx: &rusqlite::Transaction<'_>,
    session: SessionId,
    seq: Option<u64>,
    t_s: Option<f64>,
    shared: &WriterShared,
    kind: &str,
    detail: &str,
) -> rusqlite::Result<()> {
    let wall_s = shared.t0_wall.elapsed().as_secs_f64();
    Rows::new(tx, session).fault(seq, t_s, wall_s, kind, detail)
}

fn write(
    tx: &rusqlite::Transaction<'_>,
    session: SessionId,
    m: Msg,
    shared: &WriterShared,
    stats: &mut WriterStats,
) -> rusqlite::Result<()> {
    let rows = Rows::new(tx, session);
    match m {
        Msg::Sample { seq, sample } => {
            rows.sample(seq, &sample)?;
            stats.samples += 1;
        }
        Msg::SampleFault { seq, fault } => {
            let (kind, detail) = sample_fault_text(&fault);
            insert_fault(
                tx,
                session,
                Some(seq),
                fault_t(&fault),
                shared,
                kind,
                &detail,
            )?;
        }
        Msg::Stride(s) => rows.stride(&s)?,
        Msg::Window(w) => rows.window(&w)?,
        Msg::Train { train, window } => rows.train(&train, window)?,
        Msg::Beat(b) => rows.beat(&b)?,
        Msg::Fault { t_s, kind, detail } => {
            insert_fault(tx, session, None, t_s, shared, &kind, &detail)?;
        }
        Msg::Finish(_) => {}
    }
    Ok(())
}

#[cfg(test)]
mod tests;
