//! SPEC §8 faults end to end through `gaitcue run`: bad timestamps and samples, malformed lines, jitter,
//! a stream that stops and comes back, an audio output that fails, and bad files.

mod live_common;
use gaitcue_core::{Controller, ControllerConfig, StrategyKind};
use live_common::*;
use std::net::UdpSocket;
use std::time::{Duration, Instant};

fn line(t: f64) -> String {
    format!("{t},{},1,2\n", walking(t, 0.9))
}

#[test]
fn bad_timestamps_samples_and_lines_are_reported_stored_and_skipped() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("s.sqlite");
    let mut input = String::from("t_s,gyr_x,gyr_y,gyr_z\n");
    let mut records = 0;
    for i in 0..2500 {
        let t = i as f64 / 100.0;
        if (5.01..5.5).contains(&t) {
            continue; // a 0.5 s gap
        }
        input.push_str(&line(t));
        records += 1;
        match i {
            200 => input.push_str(&line(t)),           // repeated timestamp
            300 => input.push_str(&line(2.5)),         // backwards
            600 => input.push_str("6.005,nan,0,0\n"),  // NaN sample
            700 => input.push_str("7.005,5000,0,0\n"), // saturated
            750 => input.push_str("7.505,abc,0,0\n"),  // malformed: not a number
            760 => input.push_str("garbage\n"),        // malformed
            770 => input.push_str("7.705,1\n"),        // malformed: too few fields
            780 => input.push_str("nan,1,2,3\n"),      // non-finite timestamp
            _ => continue,
        }
        if !(750..=770).contains(&i) {
            records += 1;
        }
    }
    let (code, stdout, stderr) = run_with_stdin(
        &[
            "run",
            "--input",
            "stdin",
            "--target-hz",
            "1.0",
            "--status",
            "off",
            "--db",
            db.to_str().unwrap(),
        ],
        input.as_bytes(),
    );
    assert_eq!(code, Some(0), "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(summary["malformed_lines"], 3);
    assert_eq!(summary["samples"], records);
    let conn = open_db(&db);
    assert_eq!(count(&conn, "SELECT COUNT(*) FROM samples"), records);
    let kinds = fault_kinds(&conn);
    for k in [
        "timestamp_repeated",
        "timestamp_backwards",
        "timestamp_gap",
        "sample_not_finite",
        "sample_saturated",
        "timestamp_not_finite",
        "malformed_line",
    ] {
        assert!(kinds.iter().any(|x| x == k), "no {k} in {kinds:?}");
        assert!(
            stderr.contains(k) || k == "malformed_line",
            "no message for {k}: {stderr}"
        );
    }
    assert_eq!(kinds.iter().filter(|k| *k == "malformed_line").count(), 3);
    // Malformed lines are reported with their source, line and field.
    let details: Vec<String> = conn
        .prepare("SELECT detail FROM faults WHERE kind = 'malformed_line' ORDER BY id")
        .unwrap()
        .query_map([], |r| r.get(0))
        .unwrap()
        .map(|r| r.unwrap())
        .collect();
    assert!(details[0].starts_with("stdin, line "), "{details:?}");
    assert!(details[0].contains("field `gyr_x`"), "{details:?}");
    assert!(details[1].contains("field `t_s`"), "{details:?}");
    assert!(
        details[2].contains("field `gyr_y`") && details[2].contains("missing"),
        "{details:?}"
    );
    assert!(
        stderr.contains("malformed line #1: stdin, line "),
        "{stderr}"
    );
    // The session went on: windows after the faults.
    assert!(count(&conn, "SELECT COUNT(*) FROM windows WHERE t_s > 12.0") >= 1);
}

#[test]
fn jittery_timestamps_give_the_estimators_windows_and_no_faults() {
    let dir = tempfile::tempdir().unwrap();
    let rec = data("tum_thigh_shank_foot/raw_timestamps/walk_4_left_thigh_imu_rawtime.csv");
    let db = dir.path().join("s.sqlite");
    let out = std::process::Command::new(BIN)
        .args(["run", "--input"])
        .arg(format!("file:{}", rec.display()))
        .args(["--target-hz", "0.86", "--status", "off", "--db"])
        .arg(&db)
        .output()
        .unwrap();
    assert_ok(&out);
    let conn = open_db(&db);
    assert_eq!(count(&conn, "SELECT COUNT(*) FROM faults"), 0);
    let est_csv = dir.path().join("e.csv");
    let est = std::process::Command::new(BIN)
        .args(["estimate", "--input"])
        .arg(&rec)
        .arg("--out")
        .arg(&est_csv)
        .output()
        .unwrap();
    assert_ok(&est);
    let offline = read_csv(&est_csv);
    let live: Vec<(i64, f64)> = conn
        .prepare("SELECT window, stride_hz FROM windows ORDER BY window")
        .unwrap()
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
        .unwrap()
        .map(|r| r.unwrap())
        .collect();
    assert!(live.len() >= 10);
    assert_eq!(live.len(), offline.len());
    for ((k, f), o) in live.iter().zip(&offline) {
        assert_eq!(k.to_string(), o["window"]);
        assert!((f - o["stride_hz"].parse::<f64>().unwrap()).abs() <= 0.5e-6);
    }
}

#[test]
fn a_silent_stream_stops_cueing_cancels_pending_beats_and_resumes() {
    // Find, offline with the same controller, when the first train starts.
    let mut c = Controller::new(ControllerConfig::paper(StrategyKind::Fixed, 1.2, 1.0)).unwrap();
    let mut first_train = None;
    for i in 0..3000 {
        let t = i as f64 / 100.0;
        if let Some(tr) = c.push_sample(t, walking(t, 0.9) * 1.0).train {
            first_train = Some(tr);
            break;
        }
    }
    let tr = first_train.expect("the offline controller cues");
    let stop_at = tr.first_beat_t_s + 1.0; // beats 3..7 of the train are still to come
    let resume_at = stop_at + 3.0;

    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("s.sqlite");
    let port = free_udp_port();
    let to = format!("127.0.0.1:{port}");
    let run = spawn(&[
        "run",
        "--input",
        &format!("udp://{to}"),
        "--strategy",
        "fixed",
        "--target-hz",
        "1.2",
        "--baseline-hz",
        "1.0",
        "--silence-timeout-s",
        "0.5",
        "--audio",
        &format!("wav:{}", dir.path().join("b.wav").display()),
        "--status",
        "off",
        "--db",
        db.to_str().unwrap(),
    ]);
    run.wait_for("listening on udp://", Duration::from_secs(20));
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    // 5× real time, so the loop never waits 0.5 s for data except in the pause.
    let send_range = |from: f64, to_t: f64| {
        let start = Instant::now();
        let mut i = 0;
        loop {
            let t = from + i as f64 / 100.0;
            if t >= to_t {
                break;
            }
            let due = start + Duration::from_secs_f64(i as f64 / 500.0);
            if let Some(d) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(d);
            }
            sock.send_to(line(t).as_bytes(), &to).unwrap();
            i += 1;
        }
    };
    send_range(0.0, stop_at);
    run.wait_for("no data for", Duration::from_secs(5));
    std::thread::sleep(Duration::from_millis(500));
    send_range(resume_at, resume_at + 15.0);
    sock.send_to(b"EOF\n", &to).unwrap();
    let (code, _stdout, stderr) = run.finish(Duration::from_secs(20));
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stderr.contains("data is back"), "{stderr}");

    let conn = open_db(&db);
    let kinds = fault_kinds(&conn);
    let silent = kinds
        .iter()
        .position(|k| k == "stream_silent")
        .expect("silent");
    let resumed = kinds
        .iter()
        .position(|k| k == "stream_resumed")
        .expect("resumed");
    assert!(silent < resumed);
    assert!(kinds.iter().any(|k| k == "timestamp_gap"), "{kinds:?}");
    // The first train's beats after the stop were cancelled; none sounded in the silence.
    let beats: Vec<(f64, String, Option<f64>)> = conn
        .prepare(
            "SELECT scheduled_t_s, status, rendered_t_s FROM beats WHERE train = 0 ORDER BY beat",
        )
        .unwrap()
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))
        .unwrap()
        .map(|r| r.unwrap())
        .collect();
    assert_eq!(beats.len(), 8);
    for (sched, status, _) in &beats {
        if *sched < stop_at - 0.02 {
            assert_eq!(status, "played", "{beats:?}");
        } else {
            assert_eq!(status, "cancelled", "{beats:?}");
        }
    }
    let in_silence = count(
        &conn,
        &format!(
            "SELECT COUNT(*) FROM beats WHERE rendered_t_s >= {} AND rendered_t_s < {resume_at}",
            stop_at
        ),
    );
    assert_eq!(in_silence, 0);
    // Cueing resumed with the data.
    assert!(
        count(
            &conn,
            &format!("SELECT COUNT(*) FROM trains WHERE first_beat_t_s > {resume_at}")
        ) >= 1,
        "no train after the stream came back"
    );
}

#[test]
fn a_failing_audio_output_is_a_fault_and_recording_goes_on() {
    // /dev/full accepts the WAV file, then every write fails: the output dies mid-session.
    for audio in ["wav:/dev/full", "card"] {
        let dir = tempfile::tempdir().unwrap();
        let db = dir.path().join("s.sqlite");
        let out = std::process::Command::new(BIN)
            .args(["run", "--input"])
            .arg(format!("file:{}", data(WALK4_LEFT_THIGH).display()))
            .args([
                "--target-hz",
                "1.0",
                "--status",
                "off",
                "--audio",
                audio,
                "--db",
            ])
            .arg(&db)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{audio}: {stderr}");
        let conn = open_db(&db);
        assert_eq!(
            count(&conn, "SELECT COUNT(*) FROM samples"),
            6562,
            "{audio}"
        );
        let kinds = fault_kinds(&conn);
        let beats = count(&conn, "SELECT COUNT(*) FROM beats");
        assert!(beats > 0);
        if audio == "card" {
            // No sound card here (or a build without the `audio` feature).
            assert!(kinds.iter().any(|k| k == "audio_unavailable"), "{kinds:?}");
            assert!(stderr.contains("audio output unavailable"), "{stderr}");
        } else {
            assert!(kinds.iter().any(|k| k == "audio_failed"), "{kinds:?}");
            assert!(count(&conn, "SELECT COUNT(*) FROM beats WHERE status = 'unheard'") > 0);
            let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            assert_eq!(summary["audio_failed"], true);
        }
    }
}

#[test]
fn bad_files_name_file_line_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "time,gx,gy\n0,1,2\n").unwrap();
    let out = std::process::Command::new(BIN)
        .args(["run", "--target-hz", "1", "--input"])
        .arg(format!("file:{}", bad.display()))
        .arg("--db")
        .arg(dir.path().join("s.sqlite"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains(&bad.display().to_string()) && e.contains("line 1") && e.contains("`t_s`"),
        "{e}"
    );

    // Malformed data lines in a recording are counted, stored and skipped.
    let rec = dir.path().join("rec.csv");
    let mut text = String::from("t_s,gyr_x,gyr_y,gyr_z\n");
    for i in 0..600 {
        let t = i as f64 / 100.0;
        text.push_str(&line(t));
        if i == 100 {
            text.push_str("1.005,1,2,x\n");
        }
    }
    std::fs::write(&rec, text).unwrap();
    let db = dir.path().join("t.sqlite");
    let out = std::process::Command::new(BIN)
        .args(["run", "--target-hz", "1", "--status", "off", "--input"])
        .arg(format!("file:{}", rec.display()))
        .arg("--db")
        .arg(&db)
        .output()
        .unwrap();
    assert!(out.status.success());
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["malformed_lines"], 1);
    let conn = open_db(&db);
    let d: String = conn
        .query_row(
            "SELECT detail FROM faults WHERE kind='malformed_line'",
            [],
            |r| r.get(0),
        )
        .unwrap();
    assert!(d.contains("line 103") && d.contains("field `gyr_z`"), "{d}");

    // Wrong options are clear errors too.
    for args in [
        vec!["run", "--input", "bogus", "--target-hz", "1"],
        vec!["run", "--input", "stdin"],
        vec![
            "run",
            "--input",
            "stdin",
            "--target-hz",
            "1",
            "--axis",
            "gyr_w",
        ],
        vec![
            "run",
            "--input",
            "stdin",
            "--target-hz",
            "1",
            "--audio",
            "mp3:x",
        ],
    ] {
        let out = std::process::Command::new(BIN)
            .args(&args)
            .arg("--db")
            .arg(dir.path().join("u.sqlite"))
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        assert!(String::from_utf8_lossy(&out.stderr).contains("gaitcue: error:"));
    }
}
