//! Random garbage on every input never crashes `gaitcue run`: stdin, UDP and files (property-tested;
//! the line parser and sources have their own property tests in gaitcue-io).

mod live_common;
use live_common::*;
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use std::net::UdpSocket;
use std::time::Duration;

/// Random bytes with some valid and some almost-valid lines mixed in.
fn garbage() -> impl Strategy<Value = Vec<u8>> {
    let chunk = prop_oneof![
        proptest::collection::vec(any::<u8>(), 0..200),
        "[0-9.,eE+-]{0,40}\n".prop_map(|s| s.into_bytes()),
        (0.0f64..100.0, -3000.0f64..3000.0)
            .prop_map(|(t, g)| format!("{t},{g},0,0\n").into_bytes()),
        Just(b"nan,inf,-inf,1e308\n".to_vec()),
        Just(b"1e999,1,2,3\n-0,0,0,0\n".to_vec()),
        Just(vec![b'9'; 5000]),
        Just(b"t_s,gyr_x\n\r\n\r\r#x\n".to_vec()),
    ];
    proptest::collection::vec(chunk, 0..40).prop_map(|v| v.concat())
}

fn assert_no_crash(code: Option<i32>, stderr: &str) {
    assert!(!stderr.contains("panicked"), "panic: {stderr}");
    assert_eq!(code, Some(0), "{stderr}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    #[test]
    fn garbage_on_stdin_never_crashes(bytes in garbage(), rate in proptest::bool::ANY) {
        let dir = tempfile::tempdir().unwrap();
        let db = dir.path().join("g.sqlite");
        let mut args = vec!["run", "--input", "stdin", "--target-hz", "1", "--status", "off",
            "--audio", "none", "--duration", "60", "--db", db.to_str().unwrap()];
        if rate {
            args.extend(["--rate", "100"]);
        }
        let (code, _out, err) = run_with_stdin(&args, &bytes);
        assert_no_crash(code, &err);
        // The database is intact and the session ended.
        let conn = open_db(&db);
        let reason: String = conn.query_row("SELECT end_reason FROM sessions", [], |r| r.get(0)).unwrap();
        prop_assert!(reason == "eof" || reason == "duration", "{}", reason);
    }

    #[test]
    fn garbage_files_never_crash(bytes in garbage(), header in proptest::bool::ANY) {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("g.csv");
        let mut content = if header { b"t_s,gyr_x,gyr_y,gyr_z\n".to_vec() } else { Vec::new() };
        content.extend(&bytes);
        std::fs::write(&f, content).unwrap();
        let out = std::process::Command::new(BIN)
            .args(["run", "--target-hz", "1", "--status", "off", "--input"])
            .arg(format!("file:{}", f.display()))
            .arg("--db").arg(dir.path().join("g.sqlite"))
            .output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        prop_assert!(!err.contains("panicked"), "{}", err);
        // Either it ran, or it refused the file with a message naming it.
        prop_assert!(out.status.success() || (out.status.code() == Some(1) && err.contains("g.csv")), "{}", err);
    }
}

#[test]
fn garbage_datagrams_never_crash() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("g.sqlite");
    let port = free_udp_port();
    let to = format!("127.0.0.1:{port}");
    let run = spawn(&[
        "run",
        "--input",
        &format!("udp://{to}"),
        "--target-hz",
        "1",
        "--status",
        "off",
        "--db",
        db.to_str().unwrap(),
    ]);
    run.wait_for("listening on udp://", Duration::from_secs(20));
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let strat = garbage();
    for _ in 0..300 {
        let v = strat.new_tree(&mut runner).unwrap().current();
        // Datagrams are at most 64 KiB.
        for chunk in v.chunks(60_000) {
            let _ = sock.send_to(chunk, &to);
        }
    }
    std::thread::sleep(Duration::from_millis(200));
    sock.send_to(b"EOF\n", &to).unwrap();
    let (code, _out, err) = run.finish(Duration::from_secs(20));
    assert_no_crash(code, &err);
    let conn = open_db(&db);
    assert!(
        count(
            &conn,
            "SELECT COUNT(*) FROM faults WHERE kind = 'malformed_line'"
        ) > 0
    );
}
