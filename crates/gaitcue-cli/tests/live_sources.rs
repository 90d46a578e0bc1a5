//! The other sources and commands end to end: the simulated participant, the no-timestamp variant with
//! --rate, rad/s and axis projection, `gaitcue audio devices`, and the serial port (feature `serial`).

mod live_common;
use live_common::*;
use std::time::Duration;

#[test]
fn a_simulated_participant_walks_hears_the_beats_and_is_stored() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("s.sqlite");
    let t = std::time::Instant::now();
    let out = std::process::Command::new(BIN)
        .args([
            "run",
            "--input",
            "sim:4",
            "--speed",
            "25",
            "--duration",
            "60",
            "--cue-window",
            "50",
            "--strategy",
            "adaptive",
            "--direction",
            "up",
            "--status",
            "off",
            "--participant",
            "SIM4",
            "--db",
        ])
        .arg(&db)
        .output()
        .unwrap();
    let took = t.elapsed().as_secs_f64();
    assert_ok(&out);
    // Paced: 60 s at 25× real time takes about 2.4 s.
    assert!((2.0..10.0).contains(&took), "took {took} s");
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["end_reason"], "duration");
    let conn = open_db(&db);
    let kind: String = conn
        .query_row("SELECT kind FROM sessions", [], |r| r.get(0))
        .unwrap();
    assert_eq!(kind, "sim");
    // 285 Hz for 60 s.
    assert_eq!(count(&conn, "SELECT COUNT(*) FROM samples"), 285 * 60);
    assert!(count(&conn, "SELECT COUNT(*) FROM windows") >= 8);
    assert!(count(&conn, "SELECT COUNT(*) FROM trains") >= 1);
    assert!(
        count(
            &conn,
            "SELECT COUNT(*) FROM windows WHERE model_n IS NOT NULL"
        ) >= 1
    );
    let cfg: String = conn
        .query_row("SELECT config_json FROM sessions", [], |r| r.get(0))
        .unwrap();
    assert!(cfg.contains("sim_traits"));
}

#[test]
fn rate_variant_rad_s_and_projection() {
    // Lines without timestamps at 100 Hz, gyro in rad/s on the -y axis.
    let mut input = String::new();
    for i in 0..2000 {
        let t = i as f64 / 100.0;
        let g = walking(t, 0.9).to_radians();
        input.push_str(&format!("0,{},0\n", -g));
    }
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("s.sqlite");
    let (code, out, err) = run_with_stdin(
        &[
            "run",
            "--input",
            "stdin",
            "--rate",
            "100",
            "--units",
            "rad/s",
            "--axis",
            "-gyr_y",
            "--target-hz",
            "0.9",
            "--status",
            "off",
            "--db",
            db.to_str().unwrap(),
        ],
        input.as_bytes(),
    );
    assert_eq!(code, Some(0), "{err}");
    let summary: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(summary["samples"], 2000);
    let conn = open_db(&db);
    let (t, g): (f64, f64) = conn
        .query_row(
            "SELECT t_s, gyro_deg_s FROM samples WHERE seq = 150",
            [],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .unwrap();
    assert!((t - 1.5).abs() < 1e-12);
    assert!((g - walking(1.5, 0.9)).abs() < 1e-9, "{g}");
    // The estimator locks on the converted signal.
    let f: f64 = conn
        .query_row(
            "SELECT stride_hz FROM windows ORDER BY window DESC LIMIT 1",
            [],
            |r| r.get(0),
        )
        .unwrap();
    assert!((f - 0.9).abs() < 0.02, "{f}");

    // A projection vector picks the same signal out of two axes.
    let mut input = String::from("t_s,gyr_x,gyr_y,gyr_z\n");
    for i in 0..300 {
        let t = i as f64 / 100.0;
        let g = walking(t, 0.9);
        input.push_str(&format!("{t},{},{},7\n", 0.6 * g, 0.8 * g));
    }
    let db2 = dir.path().join("p.sqlite");
    let (code, _out, err) = run_with_stdin(
        &[
            "run",
            "--input",
            "stdin",
            "--axis",
            "proj:0.6,0.8,0",
            "--target-hz",
            "0.9",
            "--status",
            "off",
            "--db",
            db2.to_str().unwrap(),
        ],
        input.as_bytes(),
    );
    assert_eq!(code, Some(0), "{err}");
    let conn = open_db(&db2);
    let g: f64 = conn
        .query_row("SELECT gyro_deg_s FROM samples WHERE seq = 37", [], |r| {
            r.get(0)
        })
        .unwrap();
    assert!((g - walking(0.37, 0.9)).abs() < 1e-9);
}

#[test]
fn send_without_timestamps_and_in_batches() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("r.csv");
    excerpt(&data(WALK4_LEFT_THIGH), 10.0, &rec);
    let db = dir.path().join("s.sqlite");
    let port = free_udp_port();
    let to = format!("127.0.0.1:{port}");
    let run = spawn(&[
        "run",
        "--input",
        &format!("udp://{to}"),
        "--rate",
        "100",
        "--target-hz",
        "1",
        "--status",
        "off",
        "--db",
        db.to_str().unwrap(),
    ]);
    run.wait_for("listening on udp://", Duration::from_secs(20));
    let s = std::process::Command::new(BIN)
        .args(["send", "--input"])
        .arg(format!("file:{}", rec.display()))
        .args([
            "--to",
            &format!("udp://{to}"),
            "--no-timestamps",
            "--batch",
            "10",
            "--speed",
            "5",
        ])
        .output()
        .unwrap();
    assert_ok(&s);
    assert!(String::from_utf8_lossy(&s.stderr).contains("sent 1000 samples in 101 datagrams"));
    let (code, _o, err) = run.finish(Duration::from_secs(20));
    assert_eq!(code, Some(0), "{err}");
    let conn = open_db(&db);
    assert_eq!(count(&conn, "SELECT COUNT(*) FROM samples"), 1000);
    let t: f64 = conn
        .query_row("SELECT t_s FROM samples WHERE seq = 999", [], |r| r.get(0))
        .unwrap();
    assert!((t - 9.99).abs() < 1e-12);
}

#[test]
fn audio_devices_says_what_there_is() {
    let out = std::process::Command::new(BIN)
        .args(["audio", "devices"])
        .output()
        .unwrap();
    let so = String::from_utf8_lossy(&out.stdout);
    let se = String::from_utf8_lossy(&out.stderr);
    if out.status.success() {
        // Built with `audio`: either devices or the clear no-card message.
        assert!(
            so.contains("no usable audio output device") || so.contains("default"),
            "{so}"
        );
    } else {
        assert!(se.contains("cargo feature `audio`"), "{se}");
    }
}

#[cfg(feature = "serial")]
#[test]
fn a_serial_port_streams_lines() {
    use std::io::Write;
    use std::os::fd::FromRawFd;
    // A pseudo-terminal pair: gaitcue reads the slave as a serial port, the test writes the master.
    let (mut master, slave) = unsafe {
        let mut m = 0;
        let mut s = 0;
        let mut name = [0 as libc::c_char; 128];
        assert_eq!(
            libc::openpty(
                &mut m,
                &mut s,
                name.as_mut_ptr(),
                std::ptr::null(),
                std::ptr::null()
            ),
            0
        );
        let path = std::ffi::CStr::from_ptr(name.as_ptr())
            .to_string_lossy()
            .to_string();
        (std::fs::File::from_raw_fd(m), (s, path))
    };
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("s.sqlite");
    let run = spawn(&[
        "run",
        "--input",
        &format!("serial://{}?baud=115200", slave.1),
        "--target-hz",
        "1",
        "--status",
        "off",
        "--db",
        db.to_str().unwrap(),
    ]);
    run.wait_for("reading serial", Duration::from_secs(20));
    std::thread::sleep(Duration::from_millis(200));
    let mut text = String::new();
    for i in 0..1500 {
        let t = i as f64 / 100.0;
        text.push_str(&format!("{t},{},0,0\r\n", walking(t, 0.9)));
    }
    text.push_str("not,a,line\r\nEOF\r\n");
    for chunk in text.as_bytes().chunks(997) {
        master.write_all(chunk).unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
    let (code, _o, err) = run.finish(Duration::from_secs(20));
    unsafe { libc::close(slave.0) };
    assert_eq!(code, Some(0), "{err}");
    let conn = open_db(&db);
    assert_eq!(count(&conn, "SELECT COUNT(*) FROM samples"), 1500);
    assert_eq!(
        count(
            &conn,
            "SELECT COUNT(*) FROM faults WHERE kind = 'malformed_line'"
        ),
        1
    );
    assert!(count(&conn, "SELECT COUNT(*) FROM windows") >= 2);
}

/// Lab Streaming Layer through the Python bridge (crates/gaitcue-io/tools/lsl_bridge.py). Runs where
/// `pylsl` is importable by `$GAITCUE_PYTHON` (default python3); elsewhere it says so and passes.
#[test]
fn lsl_through_the_bridge_when_pylsl_is_there() {
    let py = std::env::var("GAITCUE_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = std::process::Command::new(&py)
        .args(["-c", "import pylsl"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !ok {
        eprintln!("skipped: {py} cannot import pylsl (pip install pylsl; set GAITCUE_PYTHON)");
        return;
    }
    let bridge = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../gaitcue-io/tools/lsl_bridge.py"
    );
    let mut outlet = std::process::Command::new(&py)
        .args([bridge, "--fake", "8"])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("lsl.sqlite");
    let shell = format!(
        "{py} {bridge} --timeout 2 2>/dev/null | {BIN} run --input stdin --target-hz 1 --status off --db {}",
        db.display()
    );
    let out = std::process::Command::new("sh")
        .args(["-c", &shell])
        .output()
        .unwrap();
    let _ = outlet.wait();
    assert_ok(&out);
    let conn = open_db(&db);
    assert!(count(&conn, "SELECT COUNT(*) FROM samples") > 500);
    assert!(count(&conn, "SELECT COUNT(*) FROM windows") >= 1);
}
