//! # gaitcue-io
//!
//! The edges of gaitcue around the pure loop of `gaitcue-core`:
//! - [`input`]: sensor sources (recordings, UDP, stdin, serial) with axis selection, units, malformed-line
//!   handling and silence detection, all yielding [`gaitcue_core::Sample`]s on the sensor clock;
//! - [`audio`]: the sample-accurate metronome (beats placed at frame positions by a pure function) with
//!   WAV, sound-card (feature `audio`) and null outputs;
//! - [`db`]: the study database (SQLite, WAL, batched commits from a writer thread) and CSV export;
//! - [`send`]: a streamer that replays a recording over UDP as a sensor would.

pub mod audio;
pub mod db;
pub mod error;
pub mod input;
pub mod send;

pub use error::{IoError, Result};
