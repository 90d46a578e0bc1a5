//! `gaitcue estimate` (placeholder).
use anyhow::Result;
use clap::Args;
#[derive(Args)]
pub struct EstimateArgs {}
pub fn run(_: EstimateArgs) -> Result<()> {
    Ok(())
}
