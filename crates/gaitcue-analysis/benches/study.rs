//! The 25-participant in-silico study of the paper (control + 6 conditions × 7 min each, all cores)
//! plus its whole analysis (outcomes and the 10 mixed models). Run with `cargo bench -p gaitcue-analysis`.

use gaitcue_analysis::insilico::{simulate_all, InSilicoConfig};
use gaitcue_analysis::models::fit_all;
use gaitcue_analysis::outcomes::outcomes;

fn main() {
    divan::main();
}

fn records(
    runs: &[gaitcue_analysis::insilico::SimulatedRun],
) -> Vec<gaitcue_analysis::TrialRecord> {
    runs.iter()
        .flat_map(|r| r.trials.iter().map(|t| t.record.clone()))
        .collect()
}

/// Simulation and analysis together, as `gaitcue study simulate` + `gaitcue analyze` compute them
/// (without the database and the figures).
#[divan::bench(sample_count = 3, sample_size = 1)]
fn study_25_participants_and_analysis() -> usize {
    let runs = simulate_all(&InSilicoConfig::paper(25, 1)).unwrap();
    let rows = outcomes(&records(&runs));
    let models = fit_all(&rows);
    divan::black_box(models.len())
}

/// The analysis alone (outcomes + mixed models) of a 25-participant study.
#[divan::bench(sample_count = 10)]
fn analysis_only(bencher: divan::Bencher) {
    let runs = simulate_all(&InSilicoConfig::paper(25, 1)).unwrap();
    let trials = records(&runs);
    bencher.bench_local(|| {
        let rows = outcomes(&trials);
        divan::black_box(fit_all(&rows).len())
    });
}
