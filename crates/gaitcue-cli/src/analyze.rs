//! `gaitcue analyze`: outcomes, mixed models, figures and the report of a study database.

use anyhow::{bail, Result};
use clap::Args;
use gaitcue_analysis::report::{agreement, analyze, ReportMeta};
use gaitcue_analysis::studydb::{load_study, meta_get};
use gaitcue_io::db::StudyDb;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args)]
pub struct AnalyzeArgs {
    /// Study database.
    #[arg(long)]
    pub db: PathBuf,
    /// Output folder (created): outcomes.csv, lme.csv, figures (SVG and PNG) and report.html.
    #[arg(long)]
    pub out: PathBuf,
    /// Participant whose session is drawn (default: the first with all six conditions).
    #[arg(long)]
    pub sample_participant: Option<String>,
    /// Report title.
    #[arg(long)]
    pub title: Option<String>,
}

pub fn run(a: AnalyzeArgs) -> Result<()> {
    if !a.db.exists() {
        bail!("{}: no such database", a.db.display());
    }
    let started = Instant::now();
    let db = StudyDb::open(&a.db)?;
    let study = load_study(&db).map_err(anyhow::Error::msg)?;
    if study.trials.is_empty() {
        bail!(
            "{} holds no completed protocol trial (sessions with a condition that ran their full length)",
            a.db.display()
        );
    }
    let mut notes = vec![format!(
        "Database {}: {} completed sessions ({} from the in-silico study runner).",
        a.db.display(),
        study.trials.len(),
        study.simulated_sessions
    )];
    if let Some(text) = meta_get(&db, "in_silico_study").map_err(anyhow::Error::msg)? {
        if let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) {
            notes.push(format!(
                "In-silico study: seed {}, {} participants from cohort {}, protocol {}. Simulated \
                 participants fill in no NASA-TLX, so the TLX models are not fitted.",
                v.pointer("/study/study_seed")
                    .unwrap_or(&serde_json::Value::Null),
                v.pointer("/study/participants")
                    .unwrap_or(&serde_json::Value::Null),
                v.pointer("/study/cohort")
                    .and_then(|c| c.as_str())
                    .unwrap_or("?"),
                v.pointer("/study/protocol")
                    .unwrap_or(&serde_json::Value::Null),
            ));
        }
    }
    if !study.skipped.is_empty() {
        notes.push(format!(
            "{} sessions left out: {}",
            study.skipped.len(),
            study.skipped.join("; ")
        ));
    }
    let title = a.title.clone().unwrap_or_else(|| {
        format!(
            "gaitcue study report: {} participants ({})",
            study.participants.len(),
            a.db.display()
        )
    });
    let meta = ReportMeta {
        title,
        data_notes: notes,
        sample_participant: a.sample_participant.clone(),
    };
    let result = analyze(&study.trials, &meta, &a.out).map_err(anyhow::Error::msg)?;
    let ag = agreement(&result.models);
    let fitted = result.models.iter().filter(|m| m.test.is_ok()).count();
    let summary = serde_json::json!({
        "out": a.out.display().to_string(),
        "participants": study.participants.len(),
        "trials": study.trials.len(),
        "outcome_rows": result.rows.len(),
        "models_fitted": fitted,
        "models": result.models.len(),
        "figures": result.figures.iter().map(|f| f.name.clone()).collect::<Vec<_>>(),
        "paper_agreement": {
            "tests": ag.tests,
            "significance_agrees": ag.tests_agree,
            "contrasts": ag.contrasts,
            "sign_agrees": ag.sign_agree,
            "contrast_significance_agrees": ag.significance_agree,
        },
        "skipped_sessions": study.skipped.len(),
        "seconds": started.elapsed().as_secs_f64(),
    });
    println!("{}", serde_json::to_string_pretty(&summary)?);
    eprintln!(
        "gaitcue: {} participants, {} trials analysed → {}/report.html ({} of {} method effects and {} of {} contrast signs agree with the paper)",
        study.participants.len(),
        study.trials.len(),
        a.out.display(),
        ag.tests_agree,
        ag.tests,
        ag.sign_agree,
        ag.contrasts
    );
    Ok(())
}
