//! Row encoding of the study database, shared by the live session writer (its thread) and by bulk
//! storage of finished sessions (in-silico studies, `simulate --db`), so both store the same columns the
//! same way.

use super::SessionId;
use crate::audio::BeatRecord;
use gaitcue_core::{CueDecision, CueTrain, Sample, StrideEvent, WindowReport};
use rusqlite::{params, Connection};

/// Inserts one session's rows through `conn` (usually a transaction).
pub struct Rows<'a> {
    conn: &'a Connection,
    session: SessionId,
}

impl<'a> Rows<'a> {
    pub fn new(conn: &'a Connection, session: SessionId) -> Self {
        Rows { conn, session }
    }

    /// A raw sample with its sequence number in the session.
    pub fn sample(&self, seq: u64, sample: &Sample) -> rusqlite::Result<()> {
        self.conn
            .prepare_cached(
                "INSERT OR REPLACE INTO samples(session_id, seq, t_s, gyro_deg_s) VALUES (?1, ?2, ?3, ?4)",
            )?
            .execute(params![self.session, seq as i64, sample.t_s, sample.gyro_deg_s])?;
        Ok(())
    }

    /// A completed stride.
    pub fn stride(&self, s: &StrideEvent) -> rusqlite::Result<()> {
        self.conn
            .prepare_cached(
                "INSERT OR REPLACE INTO strides(session_id, stride, t_s, stride_hz) VALUES (?1, ?2, ?3, ?4)",
            )?
            .execute(params![self.session, s.index as i64, s.t_s, s.stride_hz])?;
        Ok(())
    }

    /// A beat train started at `window`, with each of its beats as `scheduled`.
    pub fn train(&self, train: &CueTrain, window: Option<u64>) -> rusqlite::Result<()> {
        self.conn
            .prepare_cached(
                "INSERT OR REPLACE INTO trains(session_id, train, window, cue_hz, first_beat_t_s, interval_s,
                   n_beats, cancels_from_t_s) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
            )?
            .execute(params![
                self.session,
                train.train,
                window.map(|w| w as i64),
                train.cue_hz,
                train.first_beat_t_s,
                train.interval_s,
                train.n_beats,
                train.cancels_from_t_s
            ])?;
        let mut st = self.conn.prepare_cached(
            "INSERT INTO beats(session_id, train, beat, scheduled_t_s, status) VALUES (?1, ?2, ?3, ?4, 'scheduled')
             ON CONFLICT(session_id, train, beat) DO UPDATE SET scheduled_t_s = excluded.scheduled_t_s",
        )?;
        for b in 0..train.n_beats {
            st.execute(params![self.session, train.train, b, train.beat_t_s(b)])?;
        }
        Ok(())
    }

    /// What became of a beat (played, late, cancelled, ...), inserted or updated.
    pub fn beat(&self, b: &BeatRecord) -> rusqlite::Result<()> {
        self.conn
            .prepare_cached(
                "INSERT INTO beats(session_id, train, beat, scheduled_t_s, frame, rendered_t_s, status)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)
                 ON CONFLICT(session_id, train, beat) DO UPDATE SET
                   scheduled_t_s = COALESCE(excluded.scheduled_t_s, beats.scheduled_t_s),
                   frame = excluded.frame, rendered_t_s = excluded.rendered_t_s, status = excluded.status",
            )?
            .execute(params![
                self.session,
                b.train,
                b.beat,
                Some(b.scheduled_t_s).filter(|t| t.is_finite()),
                b.frame,
                b.rendered_t_s,
                b.status.as_str()
            ])?;
        Ok(())
    }

    /// A fault or notable event; `seq` is the sample it belongs to, `wall_s` the session's wall time.
    pub fn fault(
        &self,
        seq: Option<u64>,
        t_s: Option<f64>,
        wall_s: f64,
        kind: &str,
        detail: &str,
    ) -> rusqlite::Result<()> {
        self.conn
            .prepare_cached(
                "INSERT INTO faults(session_id, sample_seq, t_s, wall_s, kind, detail) VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
            )?
            .execute(params![self.session, seq.map(|s| s as i64), t_s, wall_s, kind, detail])?;
        Ok(())
    }

    /// A window: estimator output, band check, decision and model update.
    pub fn window(&self, r: &WindowReport) -> rusqlite::Result<()> {
        let w = &r.window;
        let (decision, reason, cue, proposed, phase, start, iters) = match r.decision {
            CueDecision::NoCue { reason } => (
                "no_cue",
                Some(reason.as_str().to_string()),
                None,
                None,
                None,
                None,
                None,
            ),
            CueDecision::Cue {
                cue_hz,
                proposed_hz,
                phase,
                start_hz,
                optimiser_iterations,
            } => (
                "cue",
                None,
                Some(cue_hz),
                Some(proposed_hz),
                phase.map(|p| p.as_str()),
                start_hz,
                Some(optimiser_iterations),
            ),
        };
        let m = r.model.as_ref();
        self.conn.prepare_cached(
            "INSERT OR REPLACE INTO windows(session_id, window, t_s, stride_hz, instant_hz, mean_hz, duration_s,
               quality, contiguous, target_hz, in_band, decision, no_cue_reason, cue_hz, proposed_hz,
               adaptive_phase, start_hz, optimiser_iterations, model_n, model_beta, model_sigma_f,
               model_length_scale, model_sigma_n, model_log_likelihood, model_pred_hz, model_pred_sd,
               model_pred_error_hz, model_fit_iterations)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, ?18, ?19, ?20,
               ?21, ?22, ?23, ?24, ?25, ?26, ?27, ?28)",
        )?
        .execute(params![
            self.session,
            w.index as i64,
            w.t_s,
            w.stride_hz,
            w.instant_hz,
            w.mean_hz,
            w.duration_s,
            w.quality.as_str(),
            w.contiguous,
            r.target_hz,
            r.in_band,
            decision,
            reason,
            cue,
            proposed,
            phase,
            start,
            iters,
            m.map(|m| m.n as i64),
            m.map(|m| m.beta),
            m.map(|m| m.sigma_f),
            m.map(|m| m.length_scale),
            m.map(|m| m.sigma_n),
            m.map(|m| m.log_likelihood),
            m.map(|m| m.pred_hz),
            m.map(|m| m.pred_sd),
            m.map(|m| w.stride_hz - m.pred_hz),
            m.map(|m| m.fit_iterations),
        ])?;
        Ok(())
    }
}
