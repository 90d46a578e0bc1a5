//! Studies in the study database (`gaitcue_io::db`, schema in `crates/gaitcue-io/src/db/schema.sql`):
//! storing an in-silico participant's whole protocol, and loading every completed trial back as
//! [`TrialRecord`]s for the analysis, whether it was simulated or walked by a person (`gaitcue run`,
//! `gaitcue study run`).
//!
//! Simulated participants are written in one transaction each, straight through the database connection
//! and with the same column conventions as the live session writer (`gaitcue_io::db::SessionWriter`),
//! whose bounded, never-blocking channel is made for a paced live stream, not for replaying a finished
//! simulation at full speed. Their wall-clock columns (`created_at`, `started_at`, ...) carry the
//! *simulated* clock (seconds since the participant's simulation started, as a UTC time from 1970), so
//! the same seed gives a byte-for-byte identical set of rows.

use crate::insilico::{SimulatedRun, SimulatedTrial};
use crate::record::{Tlx, TrialKind, TrialRecord, WindowRecord};
use gaitcue_core::beats::CueTrain;
use gaitcue_core::{AdaptivePhase, ModelReport, TrialPlan};
use gaitcue_io::audio::BeatRecord;
use gaitcue_io::db::{iso_utc, sample_fault_text, Participant, Rows, SessionKind, StudyDb};
use rusqlite::{params, OptionalExtension};

/// The in-silico study a participant belongs to (stored in each session's configuration).
#[derive(Debug, Clone, serde::Serialize)]
pub struct StudyInfo {
    pub study_seed: u64,
    pub participants: usize,
    pub cohort: String,
    pub protocol: gaitcue_core::protocol::Protocol,
}

fn sql<E: std::fmt::Display>(what: &str) -> impl FnOnce(E) -> String + '_ {
    move |e| format!("study database, {what}: {e}")
}

/// Store one simulated participant (demographics, then the control walk and six trials as sessions with
/// their windows, trains, beats, strides, sample faults and, if kept, raw samples) in one transaction.
pub fn store_simulated_run(
    db: &StudyDb,
    run: &SimulatedRun,
    study: &StudyInfo,
    store_samples: bool,
) -> Result<(), String> {
    let conn = db.connection();
    let tx = conn.unchecked_transaction().map_err(sql("begin"))?;
    let d = &run.demographics;
    let enum_str = |v: serde_json::Value| v.as_str().map(str::to_string);
    db.add_participant(&Participant {
        id: run.id.clone(),
        age: Some(d.age_years.round().max(0.0) as u32),
        sex: enum_str(serde_json::to_value(d.sex).unwrap_or_default()),
        height_m: Some(d.height_cm / 100.0),
        mass_kg: Some(d.mass_kg),
        dominant_leg: enum_str(serde_json::to_value(d.dominant_leg).unwrap_or_default()),
        notes: Some(format!(
            "simulated participant {} of {} (cohort {}, study seed {}, participant seed {})",
            run.index + 1,
            study.participants,
            study.cohort,
            study.study_seed,
            run.seed
        )),
    })
    .map_err(|e| e.to_string())?;
    tx.execute(
        "UPDATE participants SET created_at = ?2 WHERE id = ?1",
        params![run.id, iso_utc(0.0)],
    )
    .map_err(sql("participant"))?;
    for t in &run.trials {
        store_trial(&tx, db, run, study, t, store_samples)?;
    }
    tx.commit().map_err(sql("commit"))?;
    Ok(())
}

fn store_trial(
    tx: &rusqlite::Transaction<'_>,
    db: &StudyDb,
    run: &SimulatedRun,
    study: &StudyInfo,
    t: &SimulatedTrial,
    store_samples: bool,
) -> Result<(), String> {
    let r = &t.record;
    let (kind, condition, strategy, direction) = match r.kind {
        TrialKind::Control => (SessionKind::Control, "control".to_string(), None, None),
        TrialKind::Cued {
            strategy,
            direction,
        } => (
            SessionKind::Trial,
            r.kind.name(),
            Some(strategy.as_str().to_string()),
            Some(direction.as_str().to_string()),
        ),
    };
    let trial_seed = match t.config.strategy {
        gaitcue_core::StrategyKind::Adaptive { seed, .. } => Some(seed),
        _ => None,
    };
    let config = serde_json::json!({
        "source": "in_silico",
        "study": study,
        "participant_index": run.index,
        "participant_seed": run.seed,
        "position": r.position,
        "order": run.order.iter().map(|c| c.name()).collect::<Vec<_>>(),
        "controller": t.config,
        "plan": r.plan,
        "rest_before_s": r.t0_s - t.rest_from_s,
        "sim_traits": run.traits,
        "sim_demographics": run.demographics,
        "input": "sim",
    });
    let meta = gaitcue_io::db::SessionMeta {
        participant_id: Some(run.id.clone()),
        kind,
        condition: Some(condition),
        strategy,
        direction,
        target_hz: Some(r.target_hz),
        baseline_hz: Some(r.baseline_hz),
        seed: Some(trial_seed.unwrap_or(run.seed)),
        config,
        input: Some("sim".into()),
        audio: Some("none".into()),
    };
    let session = db.start_session(&meta).map_err(|e| e.to_string())?;
    let end_t = r.end_s();
    let cue_on = gaitcue_core::beats::cue_on_time_s(&r.trains, r.cue_end_s());
    let summary = serde_json::json!({
        "samples": t.log.samples,
        "strides": t.log.strides,
        "windows": t.log.windows.len(),
        "trains": t.log.trains.len(),
        "sample_faults": t.log.faults,
        "cue_on_s": cue_on,
        "samples_stored": store_samples,
    });
    tx.execute(
        "UPDATE sessions SET started_at = ?2, started_unix_s = ?3, t0_s = ?4, ended_at = ?5,
           ended_unix_s = ?6, end_reason = 'duration', end_t_s = ?7, n_samples = ?8, n_windows = ?9,
           n_trains = ?10, n_faults = ?11, summary_json = ?12 WHERE id = ?1",
        params![
            session,
            iso_utc(r.t0_s),
            r.t0_s,
            r.t0_s,
            iso_utc(end_t),
            end_t,
            end_t,
            t.log.samples as i64,
            t.log.windows.len() as i64,
            t.log.trains.len() as i64,
            t.faults.len() as i64,
            summary.to_string()
        ],
    )
    .map_err(sql("session"))?;

    let rows = Rows::new(tx, session);
    if store_samples {
        for (seq, smp) in t.samples.iter().enumerate() {
            rows.sample(seq as u64, smp).map_err(sql("samples"))?;
        }
    }
    for st in &t.strides {
        rows.stride(st).map_err(sql("strides"))?;
    }
    for (seq, f) in &t.faults {
        let (kind, detail) = sample_fault_text(f);
        let ts = t.samples.get(*seq as usize).map(|s| s.t_s);
        rows.fault(Some(*seq), ts, ts.unwrap_or(0.0), kind, &detail)
            .map_err(sql("faults"))?;
    }
    for w in &t.log.windows {
        rows.window(w).map_err(sql("windows"))?;
    }
    store_trains(&rows, &t.log.windows, &r.trains, end_t)?;
    Ok(())
}

/// Trains, each started at the window that called for it, and what became of each beat: played if it
/// sounded before the next train cancelled it and before the session ended, cancelled otherwise.
fn store_trains(
    rows: &Rows<'_>,
    windows: &[gaitcue_core::WindowReport],
    trains: &[CueTrain],
    end_t_s: f64,
) -> Result<(), String> {
    let mut wi = windows.iter().filter(|w| w.decision.is_cue());
    for tr in trains {
        rows.train(tr, wi.next().map(|w| w.window.index))
            .map_err(sql("trains"))?;
    }
    for f in gaitcue_core::beat_fates(trains, end_t_s) {
        rows.beat(&BeatRecord::from_fate(&f))
            .map_err(sql("beats"))?;
    }
    Ok(())
}

/// Every completed trial in the database, and what was left out.
#[derive(Debug, Clone, Default)]
pub struct LoadedStudy {
    pub trials: Vec<TrialRecord>,
    /// Participants with at least one completed trial.
    pub participants: Vec<String>,
    /// Sessions stored by the in-silico study runner.
    pub simulated_sessions: usize,
    /// One line per session left out (incomplete, unknown condition, superseded).
    pub skipped: Vec<String>,
}

struct SessionHead {
    id: i64,
    participant: String,
    kind: String,
    condition: Option<String>,
    target_hz: Option<f64>,
    baseline_hz: Option<f64>,
    config: serde_json::Value,
    t0_s: Option<f64>,
    end_reason: Option<String>,
}

/// Load every completed protocol trial: sessions of kind control, trial, sim or live with a participant,
/// a condition (`control`, `fixed-up`, ...) and end reason `duration` (the trial ran its full length).
/// When a participant completed a condition twice, the later session counts. Positions are renumbered in
/// session order (0 = control).
pub fn load_study(db: &StudyDb) -> Result<LoadedStudy, String> {
    let conn = db.connection();
    let mut st = conn
        .prepare(
            "SELECT id, participant_id, kind, condition, target_hz, baseline_hz, config_json, t0_s, end_reason
             FROM sessions WHERE participant_id IS NOT NULL ORDER BY participant_id, id",
        )
        .map_err(sql("sessions"))?;
    let heads: Vec<SessionHead> = st
        .query_map([], |r| {
            let cfg: String = r.get(6)?;
            Ok(SessionHead {
                id: r.get(0)?,
                participant: r.get(1)?,
                kind: r.get(2)?,
                condition: r.get(3)?,
                target_hz: r.get(4)?,
                baseline_hz: r.get(5)?,
                config: serde_json::from_str(&cfg).unwrap_or(serde_json::Value::Null),
                t0_s: r.get(7)?,
                end_reason: r.get(8)?,
            })
        })
        .map_err(sql("sessions"))?
        .collect::<Result<_, _>>()
        .map_err(sql("sessions"))?;
    let mut out = LoadedStudy::default();
    // Latest complete session per participant and condition.
    let mut chosen: Vec<(SessionHead, TrialKind)> = Vec::new();
    for h in heads {
        let label = format!(
            "session {} ({}, {})",
            h.id,
            h.participant,
            h.condition.as_deref().unwrap_or(&h.kind)
        );
        if !matches!(h.kind.as_str(), "control" | "trial" | "sim" | "live") {
            continue;
        }
        let kind = if h.kind == "control" {
            Some(TrialKind::Control)
        } else {
            h.condition.as_deref().and_then(TrialKind::parse)
        };
        let Some(kind) = kind else {
            out.skipped.push(format!(
                "{label}: no protocol condition (control, fixed-up, ...)"
            ));
            continue;
        };
        if h.end_reason.as_deref() != Some("duration") {
            out.skipped.push(format!(
                "{label}: incomplete (ended: {})",
                h.end_reason.as_deref().unwrap_or("never, interrupted")
            ));
            continue;
        }
        if h.t0_s.is_none() {
            out.skipped.push(format!("{label}: no samples"));
            continue;
        }
        if let Some(i) = chosen
            .iter()
            .position(|(c, k)| c.participant == h.participant && *k == kind)
        {
            out.skipped.push(format!(
                "session {} ({}, {}): superseded by session {}",
                chosen[i].0.id,
                h.participant,
                kind.name(),
                h.id
            ));
            chosen.remove(i);
        }
        chosen.push((h, kind));
    }
    chosen.sort_by(|a, b| (&a.0.participant, a.0.id).cmp(&(&b.0.participant, b.0.id)));
    let mut position = 0u32;
    let mut last_participant = String::new();
    for (h, kind) in chosen {
        if h.participant != last_participant {
            last_participant = h.participant.clone();
            out.participants.push(h.participant.clone());
            position = 0;
        }
        if h.config.get("source").and_then(|s| s.as_str()) == Some("in_silico") {
            out.simulated_sessions += 1;
        }
        let plan: TrialPlan = h
            .config
            .get("plan")
            .and_then(|p| serde_json::from_value(p.clone()).ok())
            .unwrap_or(TrialPlan::PAPER);
        let band_fraction = h
            .config
            .pointer("/controller/band_fraction")
            .and_then(|v| v.as_f64())
            .unwrap_or(0.01);
        let windows = load_windows(db, h.id)?;
        let trains = load_trains(db, h.id)?;
        let tlx = db.tlx(h.id).map_err(|e| e.to_string())?.and_then(|t| {
            Tlx::from_array([
                t.mental,
                t.physical,
                t.temporal,
                t.performance,
                t.effort,
                t.frustration,
            ])
            .ok()
        });
        let pos = if kind == TrialKind::Control {
            0
        } else {
            position += 1;
            position
        };
        out.trials.push(TrialRecord {
            participant: h.participant,
            position: pos,
            kind,
            target_hz: h.target_hz.unwrap_or(f64::NAN),
            baseline_hz: h.baseline_hz.unwrap_or(f64::NAN),
            band_fraction,
            plan,
            t0_s: h.t0_s.unwrap_or(0.0),
            windows,
            trains,
            tlx,
        });
    }
    Ok(out)
}

fn nan(v: Option<f64>) -> f64 {
    v.unwrap_or(f64::NAN)
}

/// The windows of session `id` in order.
pub fn load_windows(db: &StudyDb, id: i64) -> Result<Vec<WindowRecord>, String> {
    let mut st = db
        .connection()
        .prepare_cached(
            "SELECT window, t_s, duration_s, stride_hz, quality, in_band, decision, cue_hz, adaptive_phase,
               model_n, model_beta, model_sigma_f, model_length_scale, model_sigma_n, model_log_likelihood,
               model_pred_hz, model_pred_sd, model_fit_iterations
             FROM windows WHERE session_id = ?1 ORDER BY window",
        )
        .map_err(sql("windows"))?;
    let rows = st
        .query_map([id], |r| {
            let quality: String = r.get(4)?;
            let decision: String = r.get(6)?;
            let phase: Option<String> = r.get(8)?;
            let model_n: Option<i64> = r.get(9)?;
            let model = model_n.map(|n| -> rusqlite::Result<ModelReport> {
                Ok(ModelReport {
                    n: n.max(0) as usize,
                    beta: nan(r.get(10)?),
                    sigma_f: nan(r.get(11)?),
                    length_scale: nan(r.get(12)?),
                    sigma_n: nan(r.get(13)?),
                    log_likelihood: nan(r.get(14)?),
                    pred_hz: nan(r.get(15)?),
                    pred_sd: nan(r.get(16)?),
                    fit_iterations: r.get::<_, Option<u32>>(17)?.unwrap_or(0),
                })
            });
            Ok(WindowRecord {
                index: r.get::<_, i64>(0)?.max(0) as u64,
                t_s: r.get(1)?,
                duration_s: nan(r.get(2)?),
                stride_hz: nan(r.get(3)?),
                good: quality == "good",
                in_band: r.get(5)?,
                cue_hz: if decision == "cue" { r.get(7)? } else { None },
                phase: phase.as_deref().and_then(AdaptivePhase::from_name),
                model: model.transpose()?,
            })
        })
        .map_err(sql("windows"))?;
    rows.collect::<Result<_, _>>().map_err(sql("windows"))
}

/// The beat trains of session `id` in order.
pub fn load_trains(db: &StudyDb, id: i64) -> Result<Vec<CueTrain>, String> {
    let mut st = db
        .connection()
        .prepare_cached(
            "SELECT train, cue_hz, first_beat_t_s, interval_s, n_beats, cancels_from_t_s
             FROM trains WHERE session_id = ?1 ORDER BY train",
        )
        .map_err(sql("trains"))?;
    let rows = st
        .query_map([id], |r| {
            Ok(CueTrain {
                train: r.get(0)?,
                cue_hz: r.get(1)?,
                first_beat_t_s: r.get(2)?,
                interval_s: r.get(3)?,
                n_beats: r.get(4)?,
                cancels_from_t_s: r.get(5)?,
            })
        })
        .map_err(sql("trains"))?;
    rows.collect::<Result<_, _>>().map_err(sql("trains"))
}

/// Value of `key` in the database's `meta` table.
pub fn meta_get(db: &StudyDb, key: &str) -> Result<Option<String>, String> {
    db.connection()
        .query_row("SELECT value FROM meta WHERE key = ?1", [key], |r| r.get(0))
        .optional()
        .map_err(sql("meta"))
}

/// Set `key` in the database's `meta` table.
pub fn meta_set(db: &StudyDb, key: &str, value: &str) -> Result<(), String> {
    db.connection()
        .execute(
            "INSERT INTO meta(key, value) VALUES (?1, ?2) ON CONFLICT(key) DO UPDATE SET value = excluded.value",
            params![key, value],
        )
        .map(|_| ())
        .map_err(sql("meta"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::insilico::{short_protocol, simulate_all, InSilicoConfig};

    #[test]
    fn a_stored_simulation_loads_back_as_the_same_records() {
        let dir = std::env::temp_dir().join(format!("gaitcue-studydb-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("s.sqlite");
        let _ = std::fs::remove_file(&path);
        let mut cfg = InSilicoConfig::paper(2, 3);
        cfg.protocol = short_protocol(50.0);
        cfg.store_samples = true;
        let runs = simulate_all(&cfg).unwrap();
        let db = StudyDb::open(&path).unwrap();
        let info = StudyInfo {
            study_seed: 3,
            participants: 2,
            cohort: cfg.cohort.name.clone(),
            protocol: cfg.protocol,
        };
        for r in &runs {
            store_simulated_run(&db, r, &info, true).unwrap();
        }
        let loaded = load_study(&db).unwrap();
        assert_eq!(loaded.participants, vec!["sim-001", "sim-002"]);
        assert_eq!(loaded.simulated_sessions, 14);
        assert!(loaded.skipped.is_empty(), "{:?}", loaded.skipped);
        let original: Vec<&TrialRecord> = runs
            .iter()
            .flat_map(|r| r.trials.iter().map(|t| &t.record))
            .collect();
        assert_eq!(loaded.trials.len(), original.len());
        for (a, b) in loaded.trials.iter().zip(original) {
            assert_eq!(format!("{a:?}"), format!("{b:?}"));
        }
        let n: i64 = db
            .connection()
            .query_row("SELECT COUNT(*) FROM samples", [], |r| r.get(0))
            .unwrap();
        assert!(n > 2 * 7 * 40 * 285);
        drop(db);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
