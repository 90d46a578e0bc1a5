//! `gaitcue simulate` (placeholder).
use anyhow::Result;
use clap::Args;
#[derive(Args)]
pub struct SimulateArgs {}
pub fn run(_: SimulateArgs) -> Result<()> {
    Ok(())
}
