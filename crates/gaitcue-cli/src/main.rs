//! `gaitcue`: thin command-line glue over the gaitcue libraries.

mod analyze;
mod estimate;
mod live;
mod simulate;
mod study;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "gaitcue",
    version,
    about = "Human-in-the-loop auditory cueing of gait"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one simulated participant through a control walk and one cued trial.
    Simulate(simulate::SimulateArgs),
    /// Run the gait estimator over a recording and write its windows.
    Estimate(estimate::EstimateArgs),
    /// A live cueing session: sensor stream in, metronome out, everything stored.
    Run(live::RunArgs),
    /// Replay a recording as a sensor would (for demos and tests).
    Send(live::SendArgs),
    /// Audio outputs.
    Audio(live::AudioArgs),
    /// Export a stored session as CSV files.
    Export(live::ExportArgs),
    /// The whole study protocol: in silico (`study simulate`) or with a participant (`study run`).
    Study(study::StudyArgs),
    /// Outcomes, mixed models, figures and an HTML report of a study database.
    Analyze(analyze::AnalyzeArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(a) => simulate::run(a),
        Command::Estimate(a) => estimate::run(a),
        Command::Run(a) => live::run(a),
        Command::Send(a) => live::send(a),
        Command::Audio(a) => live::audio(a),
        Command::Export(a) => live::export(a),
        Command::Study(a) => study::run(a),
        Command::Analyze(a) => analyze::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("gaitcue: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
