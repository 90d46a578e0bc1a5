//! # gaitcue-sim
//!
//! Simulated participants for gaitcue (SPEC §6): virtual people whose cadence responds to metronome beats
//! the way the paper's participants did, wearing a synthetic thigh gyroscope whose waveform is fitted to
//! real recordings. A [`SimulatedParticipant`] is both the [`gaitcue_core::SampleSource`] and the
//! [`gaitcue_core::CueOutput`] of a session, so the whole loop and whole studies run without people, and
//! reproducibly from a seed.
//!
//! - [`participant`]: the person (hearing, cadence response, strides, signal).
//! - [`traits`]: [`ParticipantTraits`] and the cohorts they are drawn from ([`CohortDistribution`]).
//! - [`waveform`]: the fitted thigh waveform, amplitude law and motion noise.
//! - [`protocol`]: the control walk and cued trials through the core's trial loop, with the true
//!   cadence beside every window.
//! - [`shared`]: [`Shared`], to pass one participant as both the source and the output of
//!   `gaitcue_core::run_trial`.
//! - [`fit`]: the least-squares fit behind the waveform constants (pure; the example reads the files).
//!
//! No I/O, no clocks, no allocation per sample. The crate README documents every parameter.

pub mod error;
pub mod fit;
pub mod participant;
pub mod protocol;
pub mod shared;
pub mod traits;
pub mod waveform;

pub use error::SimError;
pub use participant::SimulatedParticipant;
pub use shared::Shared;
pub use traits::{
    CohortDistribution, Demographics, DemographicsDistribution, Dist, DominantLeg,
    ParticipantTraits, Sex,
};
