//! Live sessions, the sensor streamer, audio devices and exports (placeholder until gaitcue-io lands).

use anyhow::{bail, Result};
use clap::Args;

#[derive(Args)]
pub struct RunArgs {}
#[derive(Args)]
pub struct SendArgs {}
#[derive(Args)]
pub struct AudioArgs {}
#[derive(Args)]
pub struct ExportArgs {}

pub fn run(_: RunArgs) -> Result<()> {
    bail!("`gaitcue run` is not built yet")
}
pub fn send(_: SendArgs) -> Result<()> {
    bail!("`gaitcue send` is not built yet")
}
pub fn audio(_: AudioArgs) -> Result<()> {
    bail!("`gaitcue audio` is not built yet")
}
pub fn export(_: ExportArgs) -> Result<()> {
    bail!("`gaitcue export` is not built yet")
}
