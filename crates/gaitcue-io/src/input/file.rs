//! Recordings: CSV files with the header `t_s,gyr_x,gyr_y,gyr_z,...`, replayed fast or at real-time pace.

use super::stream::{Decoder, Item, Pacer};
use super::{EventHook, Pace, Source, SourceEvent, SourceOptions};
use crate::error::{IoError, Result};
use gaitcue_core::{Sample, SampleSource};
use std::collections::VecDeque;
use std::io::Read;
use std::path::{Path, PathBuf};

/// A recording replayed sample by sample. Malformed lines are reported (with their line number) and
/// skipped; a missing or wrong header is an error when the file is opened.
pub struct FileSource {
    path: PathBuf,
    file: std::fs::File,
    dec: Decoder,
    queue: VecDeque<Item>,
    buf: Box<[u8]>,
    pacer: Option<Pacer>,
    opts: SourceOptions,
    hook: Option<EventHook>,
    malformed: u64,
    eof: bool,
    ended: bool,
}

impl FileSource {
    pub fn open(path: &Path, pace: Pace, opts: SourceOptions) -> Result<Self> {
        let file = std::fs::File::open(path).map_err(|e| IoError::file(path, e))?;
        let mut src = FileSource {
            path: path.to_path_buf(),
            file,
            dec: Decoder::csv(&opts),
            queue: VecDeque::with_capacity(8192),
            buf: vec![0u8; 32_768].into_boxed_slice(),
            pacer: match pace {
                Pace::Fast => None,
                Pace::Realtime { speed } => Some(Pacer::new(speed)),
            },
            opts,
            hook: None,
            malformed: 0,
            eof: false,
            ended: false,
        };
        // Read until the header is known, so a bad file fails here, naming file, line and field.
        while !src.dec.has_header() && src.dec.header_error().is_none() && !src.eof {
            src.fill()?;
        }
        if let Some((line, e)) = src.dec.header_error() {
            return Err(e.at(&path.display().to_string(), *line));
        }
        if !src.dec.has_header() {
            return Err(IoError::Parse {
                origin: path.display().to_string(),
                line: 1,
                field: "t_s".into(),
                reason: "the file is empty (expected the header t_s,gyr_x,gyr_y,gyr_z,...)".into(),
            });
        }
        Ok(src)
    }

    /// Path of the recording.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn fill(&mut self) -> Result<()> {
        let n = match self.file.read(&mut self.buf) {
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => return Ok(()),
            Err(e) => return Err(IoError::file(&self.path, e)),
        };
        let q = &mut self.queue;
        if n == 0 {
            self.eof = true;
            self.dec.flush(&mut |it| q.push_back(it));
        } else {
            self.dec.feed(&self.buf[..n], &mut |it| q.push_back(it));
        }
        Ok(())
    }

    fn emit(&mut self, e: SourceEvent) {
        if let Some(h) = &mut self.hook {
            h(&e);
        }
    }
}

impl SampleSource for FileSource {
    fn next_sample(&mut self) -> Option<Sample> {
        loop {
            if self.ended {
                return None;
            }
            if self.opts.stopped() {
                self.ended = true;
                self.emit(SourceEvent::Ended { reason: "stopped" });
                return None;
            }
            match self.queue.pop_front() {
                Some(Item::Sample(s)) => {
                    if let Some(p) = &mut self.pacer {
                        if !p.wait(s.t_s, &self.opts.stop) {
                            continue;
                        }
                    }
                    return Some(s);
                }
                Some(Item::Malformed { line, error }) => {
                    self.malformed += 1;
                    let total = self.malformed;
                    self.emit(SourceEvent::Malformed { line, error, total });
                }
                Some(Item::End) => {}
                None => {
                    if self.eof {
                        self.ended = true;
                        self.emit(SourceEvent::Ended { reason: "eof" });
                        return None;
                    }
                    if let Err(e) = self.fill() {
                        self.ended = true;
                        self.emit(SourceEvent::Error {
                            message: e.to_string(),
                        });
                        return None;
                    }
                }
            }
        }
    }
}

impl Source for FileSource {
    fn set_event_hook(&mut self, hook: EventHook) {
        self.hook = Some(hook);
    }
    fn malformed(&self) -> u64 {
        self.malformed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn write(text: &str) -> tempfile::NamedTempFile {
        let mut f = tempfile::Builder::new().suffix(".csv").tempfile().unwrap();
        f.write_all(text.as_bytes()).unwrap();
        f
    }

    #[test]
    fn reads_a_recording_and_skips_malformed_lines() {
        let f = write(
            "t_s,gyr_x,gyr_y,gyr_z,acc_x\n0,1,2,3,4\n0.01,bad,2,3,4\n\n0.02,5,6,7,8\n0.03,9,9,9",
        );
        let mut src = FileSource::open(f.path(), Pace::Fast, SourceOptions::default()).unwrap();
        let events = std::rc::Rc::new(std::cell::RefCell::new(Vec::new()));
        let ev = events.clone();
        src.set_event_hook(Box::new(move |e| ev.borrow_mut().push(e.clone())));
        let got = super::super::collect(&mut src);
        assert_eq!(got.len(), 3);
        assert_eq!(
            got[1],
            Sample {
                t_s: 0.02,
                gyro_deg_s: 5.0
            }
        );
        assert_eq!(src.malformed(), 1);
        let ev = events.borrow();
        match &ev[0] {
            SourceEvent::Malformed { line, error, .. } => {
                assert_eq!(*line, 3);
                assert_eq!(error.field, "gyr_x");
            }
            e => panic!("{e:?}"),
        }
        assert_eq!(ev.last(), Some(&SourceEvent::Ended { reason: "eof" }));
    }

    #[test]
    fn a_bad_header_names_file_line_and_field() {
        let f = write("time,gx\n1,2\n");
        let e = FileSource::open(f.path(), Pace::Fast, SourceOptions::default())
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains(&f.path().display().to_string()), "{e}");
        assert!(e.contains("line 1"), "{e}");
        assert!(e.contains("`t_s`"), "{e}");
        let f = write("");
        assert!(FileSource::open(f.path(), Pace::Fast, SourceOptions::default()).is_err());
        assert!(FileSource::open(
            Path::new("/nonexistent/x.csv"),
            Pace::Fast,
            SourceOptions::default()
        )
        .is_err());
    }

    #[test]
    fn realtime_pace_follows_the_timestamps() {
        let f = write("t_s,gyr_x,gyr_y,gyr_z\n0,1,0,0\n0.1,1,0,0\n0.2,1,0,0\n");
        let mut src = FileSource::open(
            f.path(),
            Pace::Realtime { speed: 1.0 },
            SourceOptions::default(),
        )
        .unwrap();
        let t = std::time::Instant::now();
        assert_eq!(super::super::collect(&mut src).len(), 3);
        let el = t.elapsed().as_secs_f64();
        assert!((0.18..0.5).contains(&el), "{el}");
    }

    #[test]
    fn the_shared_recording_reads_whole() {
        let p = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../../shared/data/tum_thigh_shank_foot/walk_4_left_thigh_imu_100hz.csv"
        );
        if !Path::new(p).exists() {
            return;
        }
        let mut src = FileSource::open(Path::new(p), Pace::Fast, SourceOptions::default()).unwrap();
        let v = super::super::collect(&mut src);
        assert_eq!(v.len(), 6562);
        assert_eq!(
            v[0],
            Sample {
                t_s: 0.0,
                gyro_deg_s: 67.875
            }
        );
        assert_eq!(src.malformed(), 0);
    }
}
