//! Simulate an in-silico study in memory and write its analysis:
//! `cargo run --release -p gaitcue-analysis --example insilico_report -- N SEED OUT_DIR`.

use gaitcue_analysis::insilico::{simulate_all, InSilicoConfig};
use gaitcue_analysis::report::{analyze, ReportMeta};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(5);
    let seed: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let out = args
        .get(3)
        .cloned()
        .unwrap_or_else(|| "insilico-report".into());
    let t = std::time::Instant::now();
    let runs = simulate_all(&InSilicoConfig::paper(n, seed)).expect("simulation");
    let sim_s = t.elapsed().as_secs_f64();
    let trials: Vec<_> = runs
        .iter()
        .flat_map(|r| r.trials.iter().map(|t| t.record.clone()))
        .collect();
    let meta = ReportMeta {
        title: format!("In-silico study: {n} simulated participants, seed {seed}"),
        data_notes: vec!["Simulated in memory (example insilico_report).".into()],
        sample_participant: None,
    };
    let t = std::time::Instant::now();
    analyze(&trials, &meta, std::path::Path::new(&out)).expect("analysis");
    eprintln!(
        "simulated in {sim_s:.2} s, analysed in {:.2} s -> {out}/report.html",
        t.elapsed().as_secs_f64()
    );
}
