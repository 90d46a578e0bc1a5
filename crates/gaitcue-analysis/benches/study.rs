//! The paper's 25-participant in-silico study (control + 6 conditions × 7 min each, all cores) and its
//! analysis. Run with `cargo bench -p gaitcue-analysis`.
//!
//! - `study_25_end_to_end`: what `gaitcue study simulate --participants 25 --seed 1 --db s.sqlite &&
//!   gaitcue analyze --db s.sqlite --out r` does: simulate, store in a fresh study database, load it
//!   back, outcomes, the 10 mixed models, every figure (SVG + PNG) and the report.
//! - `study_25_in_memory`: simulation, outcomes and models only.
//! - `analysis_only`: outcomes and models of an already simulated study.

use gaitcue_analysis::insilico::{simulate_all, simulate_study, InSilicoConfig, SimulatedRun};
use gaitcue_analysis::models::fit_all;
use gaitcue_analysis::outcomes::outcomes;
use gaitcue_analysis::report::{analyze, ReportMeta};
use gaitcue_analysis::studydb::{load_study, store_simulated_run, StudyInfo};
use gaitcue_analysis::TrialRecord;
use gaitcue_io::db::StudyDb;

fn main() {
    divan::main();
}

fn records(runs: &[SimulatedRun]) -> Vec<TrialRecord> {
    runs.iter()
        .flat_map(|r| r.trials.iter().map(|t| t.record.clone()))
        .collect()
}

#[divan::bench(sample_count = 3, sample_size = 1)]
fn study_25_end_to_end() -> usize {
    let dir = std::env::temp_dir().join(format!("gaitcue-bench-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = InSilicoConfig::paper(25, 1);
    let info = StudyInfo {
        study_seed: 1,
        participants: 25,
        cohort: cfg.cohort.name.clone(),
        protocol: cfg.protocol,
    };
    let db = StudyDb::open(dir.join("s.sqlite")).unwrap();
    simulate_study(&cfg, &|| {}, |run| {
        store_simulated_run(&db, &run, &info, false)
    })
    .unwrap();
    let study = load_study(&db).unwrap();
    let a = analyze(&study.trials, &ReportMeta::default(), &dir.join("r")).unwrap();
    drop(db);
    let _ = std::fs::remove_dir_all(&dir);
    divan::black_box(a.models.len())
}

#[divan::bench(sample_count = 3, sample_size = 1)]
fn study_25_in_memory() -> usize {
    let runs = simulate_all(&InSilicoConfig::paper(25, 1)).unwrap();
    let rows = outcomes(&records(&runs));
    divan::black_box(fit_all(&rows).len())
}

#[divan::bench(sample_count = 10)]
fn analysis_only(bencher: divan::Bencher) {
    let runs = simulate_all(&InSilicoConfig::paper(25, 1)).unwrap();
    let trials = records(&runs);
    bencher.bench_local(|| {
        let rows = outcomes(&trials);
        divan::black_box(fit_all(&rows).len())
    });
}
