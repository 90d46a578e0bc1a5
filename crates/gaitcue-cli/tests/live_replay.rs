//! A recording replayed over UDP at real-time pace into `gaitcue run` gives the same windows as
//! `gaitcue estimate` on the file, and the rendered WAV has every beat on its scheduled sample.

mod live_common;
use live_common::*;
use std::time::Duration;

#[test]
fn udp_realtime_replay_matches_estimate_and_beats_sit_on_their_samples() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("walk4_22s.csv");
    excerpt(&data(WALK4_LEFT_THIGH), 22.0, &rec);
    let db = dir.path().join("study.sqlite");
    let wav = dir.path().join("beats.wav");
    let port = free_udp_port();
    let addr = format!("127.0.0.1:{port}");
    let run = spawn(&[
        "run",
        "--input",
        &format!("udp://{addr}"),
        "--axis",
        "gyr_x",
        "--strategy",
        "fixed",
        "--target-hz",
        "1.0",
        "--audio",
        &format!("wav:{}", wav.display()),
        "--db",
        db.to_str().unwrap(),
        "--participant",
        "T01",
        "--status",
        "lines",
    ]);
    run.wait_for("listening on udp://", Duration::from_secs(20));
    let t = std::time::Instant::now();
    let send = std::process::Command::new(BIN)
        .args([
            "send",
            "--input",
            &format!("file:{}", rec.display()),
            "--to",
            &format!("udp://{addr}"),
            "--pace",
            "realtime",
        ])
        .output()
        .unwrap();
    assert_ok(&send);
    let took = t.elapsed().as_secs_f64();
    assert!(took > 21.0, "the replay took {took} s: not real time");
    let (code, stdout, stderr) = run.finish(Duration::from_secs(30));
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stderr.contains("status:"), "no status line: {stderr}");
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(summary["end_reason"], "eof");
    assert_eq!(summary["samples"], 2200);

    // Windows from the live session, via `gaitcue export`.
    let out = dir.path().join("export");
    let ex = std::process::Command::new(BIN)
        .args([
            "export",
            "--db",
            db.to_str().unwrap(),
            "--session",
            "1",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert_ok(&ex);
    let live = read_csv(&out.join("windows.csv"));

    // Windows from `gaitcue estimate` on the same file.
    let est_csv = dir.path().join("estimate.csv");
    let est = std::process::Command::new(BIN)
        .args(["estimate", "--input"])
        .arg(&rec)
        .args(["--axis", "gyr_x", "--out"])
        .arg(&est_csv)
        .output()
        .unwrap();
    assert_ok(&est);
    let offline = read_csv(&est_csv);
    assert!(offline.len() >= 3, "only {} windows", offline.len());
    assert_eq!(
        live.len(),
        offline.len(),
        "live {live:?}\noffline {offline:?}"
    );
    eprintln!("{} windows identical (replay took {took:.2} s)", live.len());
    for (a, b) in live.iter().zip(&offline) {
        assert_eq!(a["window"], b["window"]);
        let f =
            |m: &std::collections::HashMap<String, String>, k: &str| m[k].parse::<f64>().unwrap();
        // estimate prints t_s with 4 decimals and stride_hz with 6; the database keeps full precision.
        assert!((f(a, "t_s") - f(b, "t_s")).abs() <= 0.5e-4, "{a:?} {b:?}");
        assert!(
            (f(a, "stride_hz") - f(b, "stride_hz")).abs() <= 0.5e-6,
            "{a:?} {b:?}"
        );
    }

    // Every sample arrived, in order.
    let conn = open_db(&db);
    assert_eq!(count(&conn, "SELECT COUNT(*) FROM samples"), 2200);
    assert_eq!(count(&conn, "SELECT COUNT(*) FROM faults"), 0);

    // Beats: each played beat's first sample is at round((scheduled - origin) * rate), and the WAV holds
    // exactly the clicks (nothing else is non-zero).
    check_wav_against_db(&wav, &conn, summary["audio_origin_t_s"].as_f64().unwrap());
}

/// Every beat the database says was played starts exactly at its scheduled frame in the WAV.
fn check_wav_against_db(wav: &std::path::Path, conn: &rusqlite::Connection, origin: f64) -> usize {
    use gaitcue_io::audio::{beat_frame, Click, ClickConfig};
    let mut r = hound::WavReader::open(wav).unwrap();
    let spec = r.spec();
    let rate = spec.sample_rate;
    let samples: Vec<f32> = match spec.sample_format {
        hound::SampleFormat::Int => r
            .samples::<i16>()
            .map(|s| s.unwrap() as f32 / 32767.0)
            .collect(),
        hound::SampleFormat::Float => r.samples::<f32>().map(|s| s.unwrap()).collect(),
    };
    let click = Click::new(ClickConfig::default(), rate);
    let q = |v: f32| match spec.sample_format {
        hound::SampleFormat::Int => (v * 32767.0).round() / 32767.0,
        hound::SampleFormat::Float => v,
    };
    let mut st = conn
        .prepare("SELECT scheduled_t_s, frame, status FROM beats ORDER BY train, beat")
        .unwrap();
    let beats: Vec<(f64, Option<i64>, String)> = st
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))
        .unwrap()
        .map(|r| r.unwrap())
        .collect();
    let played: Vec<_> = beats.iter().filter(|b| b.2 == "played").collect();
    assert!(
        played.len() >= 8,
        "only {} beats played: {beats:?}",
        played.len()
    );
    assert!(
        beats.iter().all(|b| b.2 != "late" && b.2 != "scheduled"),
        "{beats:?}"
    );
    let mut covered = vec![false; samples.len()];
    for (sched, frame, _) in &played {
        let expect = beat_frame(*sched, origin, rate);
        assert_eq!(
            frame.unwrap(),
            expect,
            "beat at {sched} s recorded at another frame"
        );
        let f = expect as usize;
        assert!(f + click.len() <= samples.len());
        assert_eq!(
            samples[f - 1],
            0.0,
            "sound before the onset of the beat at {sched} s"
        );
        for (i, v) in click.samples().iter().enumerate() {
            assert_eq!(samples[f + i], q(*v), "beat at {sched} s, sample {i}");
            covered[f + i] = true;
        }
    }
    eprintln!(
        "{} beats played, each on its scheduled sample of {}",
        played.len(),
        wav.display()
    );
    let stray = samples
        .iter()
        .zip(&covered)
        .filter(|(v, c)| **v != 0.0 && !**c)
        .count();
    assert_eq!(stray, 0, "non-zero samples outside the beats");
    played.len()
}

#[test]
fn fast_file_replay_renders_every_beat_on_its_sample_in_i16_and_f32() {
    for format in ["i16", "f32"] {
        let dir = tempfile::tempdir().unwrap();
        let db = dir.path().join("s.sqlite");
        let wav = dir.path().join("b.wav");
        let out = std::process::Command::new(BIN)
            .args(["run", "--input"])
            .arg(format!("file:{}", data(WALK4_LEFT_THIGH).display()))
            .args([
                "--strategy",
                "proportional",
                "--baseline-hz",
                "0.85",
                "--direction",
                "up",
            ])
            .arg("--audio")
            .arg(format!("wav:{}?rate=44100&format={format}", wav.display()))
            .args(["--status", "off", "--db"])
            .arg(&db)
            .output()
            .unwrap();
        assert_ok(&out);
        let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let conn = open_db(&db);
        let n = check_wav_against_db(&wav, &conn, summary["audio_origin_t_s"].as_f64().unwrap());
        assert_eq!(n as u64, summary["beats"]["played"].as_u64().unwrap());
        if format == "f32" {
            // In float, the first non-zero sample of each click is its onset.
            let mut r = hound::WavReader::open(&wav).unwrap();
            let s: Vec<f32> = r.samples::<f32>().map(|x| x.unwrap()).collect();
            let onsets: Vec<i64> = (0..s.len())
                .filter(|&i| s[i] != 0.0 && (i == 0 || s[i - 1] == 0.0))
                .map(|i| i as i64)
                .collect();
            let frames: Vec<i64> = conn
                .prepare("SELECT frame FROM beats WHERE status='played' ORDER BY frame")
                .unwrap()
                .query_map([], |r| r.get(0))
                .unwrap()
                .map(|r| r.unwrap())
                .collect();
            assert_eq!(onsets, frames);
        }
    }
}
