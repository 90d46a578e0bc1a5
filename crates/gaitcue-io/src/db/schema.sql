-- gaitcue study database. One file holds every participant and session of a study.
-- Times: t_s columns are on the sensor clock (s); *_unix_s are wall-clock Unix seconds; *_at are UTC ISO 8601.
CREATE TABLE IF NOT EXISTS meta (
    key TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS participants (
    id TEXT PRIMARY KEY,
    age INTEGER,
    sex TEXT,
    height_m REAL,
    mass_kg REAL,
    dominant_leg TEXT,
    notes TEXT,
    created_at TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS sessions (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    participant_id TEXT REFERENCES participants(id),
    kind TEXT NOT NULL CHECK (kind IN ('control', 'trial', 'live', 'sim', 'training')),
    condition TEXT,
    strategy TEXT,
    direction TEXT,
    target_hz REAL,
    baseline_hz REAL,
    seed INTEGER,
    software_version TEXT NOT NULL,
    config_json TEXT NOT NULL,
    input TEXT,
    audio TEXT,
    started_at TEXT NOT NULL,
    started_unix_s REAL NOT NULL,
    t0_s REAL,
    ended_at TEXT,
    ended_unix_s REAL,
    end_reason TEXT,
    end_t_s REAL,
    n_samples INTEGER,
    n_windows INTEGER,
    n_trains INTEGER,
    n_faults INTEGER,
    summary_json TEXT
);
CREATE TABLE IF NOT EXISTS samples (
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    seq INTEGER NOT NULL,
    t_s REAL,
    gyro_deg_s REAL,
    PRIMARY KEY (session_id, seq)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS strides (
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    stride INTEGER NOT NULL,
    t_s REAL NOT NULL,
    stride_hz REAL,
    PRIMARY KEY (session_id, stride)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS windows (
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    window INTEGER NOT NULL,
    t_s REAL NOT NULL,
    stride_hz REAL,
    instant_hz REAL,
    mean_hz REAL,
    duration_s REAL,
    quality TEXT NOT NULL,
    contiguous INTEGER NOT NULL,
    target_hz REAL,
    in_band INTEGER NOT NULL,
    decision TEXT NOT NULL,
    no_cue_reason TEXT,
    cue_hz REAL,
    proposed_hz REAL,
    adaptive_phase TEXT,
    start_hz REAL,
    optimiser_iterations INTEGER,
    model_n INTEGER,
    model_beta REAL,
    model_sigma_f REAL,
    model_length_scale REAL,
    model_sigma_n REAL,
    model_log_likelihood REAL,
    model_pred_hz REAL,
    model_pred_sd REAL,
    model_pred_error_hz REAL,
    model_fit_iterations INTEGER,
    PRIMARY KEY (session_id, window)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS trains (
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    train INTEGER NOT NULL,
    window INTEGER,
    cue_hz REAL NOT NULL,
    first_beat_t_s REAL NOT NULL,
    interval_s REAL NOT NULL,
    n_beats INTEGER NOT NULL,
    cancels_from_t_s REAL NOT NULL,
    PRIMARY KEY (session_id, train)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS beats (
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    train INTEGER NOT NULL,
    beat INTEGER NOT NULL,
    scheduled_t_s REAL,
    frame INTEGER,
    rendered_t_s REAL,
    status TEXT NOT NULL,
    PRIMARY KEY (session_id, train, beat)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS faults (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    sample_seq INTEGER,
    t_s REAL,
    wall_s REAL NOT NULL,
    kind TEXT NOT NULL,
    detail TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS faults_by_session ON faults(session_id, kind);
CREATE TABLE IF NOT EXISTS tlx (
    session_id INTEGER PRIMARY KEY REFERENCES sessions(id),
    mental REAL NOT NULL CHECK (mental BETWEEN 0 AND 100),
    physical REAL NOT NULL CHECK (physical BETWEEN 0 AND 100),
    temporal REAL NOT NULL CHECK (temporal BETWEEN 0 AND 100),
    performance REAL NOT NULL CHECK (performance BETWEEN 0 AND 100),
    effort REAL NOT NULL CHECK (effort BETWEEN 0 AND 100),
    frustration REAL NOT NULL CHECK (frustration BETWEEN 0 AND 100),
    recorded_at TEXT NOT NULL
);
