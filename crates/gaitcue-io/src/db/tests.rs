use super::*;
use crate::audio::BeatStatus;

fn tmpdb() -> (tempfile::TempDir, StudyDb) {
    let d = tempfile::tempdir().unwrap();
    let db = StudyDb::open(d.path().join("study.sqlite")).unwrap();
    (d, db)
}

#[test]
fn iso_dates() {
    assert_eq!(iso_utc(0.0), "1970-01-01T00:00:00.000Z");
    assert_eq!(iso_utc(951_782_400.5), "2000-02-29T00:00:00.500Z");
    assert_eq!(iso_utc(1_700_000_000.0), "2023-11-14T22:13:20.000Z");
}

#[test]
fn participants_sessions_tlx() {
    let (_d, db) = tmpdb();
    let p = Participant {
        id: "P01".into(),
        age: Some(31),
        sex: Some("f".into()),
        height_m: Some(1.68),
        mass_kg: Some(61.0),
        dominant_leg: Some("right".into()),
        notes: None,
    };
    db.add_participant(&p).unwrap();
    assert_eq!(db.participant("P01").unwrap(), Some(p));
    assert!(db.add_participant(&Participant::default()).is_err());
    let mut meta = SessionMeta::new(SessionKind::Trial, serde_json::json!({"a": 1}));
    meta.participant_id = Some("P02".into());
    meta.seed = Some(7);
    let s = db.start_session(&meta).unwrap();
    assert!(db.participant("P02").unwrap().is_some());
    let tlx = Tlx {
        mental: 10.0,
        physical: 20.0,
        temporal: 30.0,
        performance: 40.0,
        effort: 50.0,
        frustration: 60.0,
    };
    db.record_tlx(s, &tlx).unwrap();
    assert_eq!(db.tlx(s).unwrap(), Some(tlx));
    assert!((tlx.raw_score() - 35.0).abs() < 1e-12);
    assert!(db
        .record_tlx(
            s,
            &Tlx {
                mental: 101.0,
                ..tlx
            }
        )
        .is_err());
    let v: String = db
        .connection()
        .query_row(
            "SELECT software_version FROM sessions WHERE id=?1",
            [s],
            |r| r.get(0),
        )
        .unwrap();
    assert_eq!(v, gaitcue_core::VERSION);
    let mode: String = db
        .connection()
        .query_row("PRAGMA journal_mode", [], |r| r.get(0))
        .unwrap();
    assert_eq!(mode, "wal");
}

#[test]
fn the_writer_stores_everything_and_commits_while_running() {
    let (d, db) = tmpdb();
    let s = db
        .start_session(&SessionMeta::new(SessionKind::Live, serde_json::json!({})))
        .unwrap();
    let w = db.writer(s, WriterOptions::default()).unwrap();
    for i in 0..500 {
        w.record_sample(&Sample {
            t_s: i as f64 * 0.01,
            gyro_deg_s: i as f64,
        });
    }
    let train = CueTrain {
        train: 0,
        cue_hz: 1.0,
        first_beat_t_s: 5.0,
        interval_s: 0.5,
        n_beats: 8,
        cancels_from_t_s: 5.0,
    };
    w.record(
        &Sample {
            t_s: 5.0,
            gyro_deg_s: 0.0,
        },
        &Step {
            train: Some(train),
            fault: Some(SampleFault::Gap {
                t_s: 5.0,
                gap_s: 0.3,
            }),
            ..Default::default()
        },
    );
    let mut log = w.log();
    log.beat(&BeatRecord {
        train: 0,
        beat: 0,
        scheduled_t_s: 5.0,
        frame: Some(240_000),
        rendered_t_s: Some(5.0),
        status: BeatStatus::Played,
    });
    log.record_fault(Some(1.0), "malformed_line", "line 3, field `t_s`: bad");
    // Another connection sees the data before the session ends (committed within ~200 ms).
    std::thread::sleep(Duration::from_millis(600));
    let other = Connection::open(d.path().join("study.sqlite")).unwrap();
    let n: i64 = other
        .query_row(
            "SELECT COUNT(*) FROM samples WHERE session_id=?1",
            [s],
            |r| r.get(0),
        )
        .unwrap();
    assert_eq!(n, 501);
    let stats = w
        .finish(SessionEnd {
            reason: "eof".into(),
            t0_s: Some(0.0),
            end_t_s: Some(5.0),
            summary: serde_json::json!({"ok": true}),
        })
        .unwrap();
    assert_eq!(stats.samples, 501);
    assert_eq!(stats.dropped, 0);
    let (status, frame): (String, i64) = other
        .query_row(
            "SELECT status, frame FROM beats WHERE session_id=?1 AND train=0 AND beat=0",
            [s],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .unwrap();
    assert_eq!((status.as_str(), frame), ("played", 240_000));
    let scheduled: i64 = other
        .query_row(
            "SELECT COUNT(*) FROM beats WHERE session_id=?1 AND status='scheduled'",
            [s],
            |r| r.get(0),
        )
        .unwrap();
    assert_eq!(scheduled, 7);
    let kinds: Vec<String> = other
        .prepare("SELECT kind FROM faults WHERE session_id=?1 ORDER BY id")
        .unwrap()
        .query_map([s], |r| r.get(0))
        .unwrap()
        .map(|r| r.unwrap())
        .collect();
    assert_eq!(kinds, ["timestamp_gap", "malformed_line"]);
    let reason: String = other
        .query_row("SELECT end_reason FROM sessions WHERE id=?1", [s], |r| {
            r.get(0)
        })
        .unwrap();
    assert_eq!(reason, "eof");

    let out = d.path().join("export");
    let files = db.export_session(s, &out).unwrap();
    assert_eq!(files.len(), 8);
    let samples = std::fs::read_to_string(out.join("samples.csv")).unwrap();
    assert!(
        samples.starts_with("seq,t_s,gyro_deg_s\n0,0,0\n1,0.01,1\n"),
        "{}",
        &samples[..60]
    );
    let faults = std::fs::read_to_string(out.join("faults.csv")).unwrap();
    assert!(faults.contains("\"line 3, field `t_s`: bad\""), "{faults}");
    let session = std::fs::read_to_string(out.join("session.json")).unwrap();
    assert!(session.contains("\"end_reason\": \"eof\""));
    assert!(db.export_session(99, &out).is_err());
}

#[test]
fn a_full_channel_counts_drops_and_never_blocks() {
    let (_d, db) = tmpdb();
    let s = db
        .start_session(&SessionMeta::new(SessionKind::Sim, serde_json::json!({})))
        .unwrap();
    let w = db
        .writer(
            s,
            WriterOptions {
                capacity: 16,
                commit_interval: Duration::from_millis(50),
            },
        )
        .unwrap();
    let t = Instant::now();
    for i in 0..200_000 {
        w.record_sample(&Sample {
            t_s: i as f64,
            gyro_deg_s: 0.0,
        });
    }
    assert!(t.elapsed() < Duration::from_secs(2));
    let dropped = w.dropped();
    let stats = w.finish(SessionEnd::default()).unwrap();
    assert!(dropped > 0);
    assert_eq!(stats.samples + dropped, 200_000);
    let n: i64 = db
        .connection()
        .query_row(
            "SELECT COUNT(*) FROM faults WHERE session_id=?1 AND kind='db_queue_full'",
            [s],
            |r| r.get(0),
        )
        .unwrap();
    assert!(n >= 1);
}
