//! SIGKILL in the middle of a session leaves a database that opens and holds every sample up to at most
//! one second before the kill; Ctrl-C (SIGINT) ends a session cleanly and says where the data is.

mod live_common;
use live_common::*;
use std::net::UdpSocket;
use std::time::{Duration, Instant};

/// Stream synthetic walking at real-time pace for `seconds`; returns the timestamps sent.
fn stream_for(sock: &UdpSocket, to: &str, seconds: f64) -> Vec<f64> {
    let start = Instant::now();
    let mut sent = Vec::new();
    let mut n = 0u64;
    loop {
        let t = n as f64 / 100.0;
        let due = start + Duration::from_secs_f64(t);
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
        if t >= seconds {
            break;
        }
        let line = format!("{t},{},0,0\n", walking(t, 0.9));
        sock.send_to(line.as_bytes(), to).unwrap();
        sent.push(t);
        n += 1;
    }
    sent
}

#[test]
fn sigkill_mid_session_loses_at_most_the_last_second() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("study.sqlite");
    let port = free_udp_port();
    let to = format!("127.0.0.1:{port}");
    let mut run = spawn(&[
        "run",
        "--input",
        &format!("udp://{to}"),
        "--target-hz",
        "1.1",
        "--audio",
        &format!("wav:{}", dir.path().join("b.wav").display()),
        "--db",
        db.to_str().unwrap(),
        "--status",
        "off",
    ]);
    run.wait_for("listening on udp://", Duration::from_secs(20));
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let sent = stream_for(&sock, &to, 6.0);
    let last_sent = *sent.last().unwrap();
    run.child.kill().unwrap(); // SIGKILL
    let status = run.child.wait().unwrap();
    assert!(!status.success());
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(status.signal(), Some(9));

    let conn = open_db(&db);
    let ok: String = conn
        .query_row("PRAGMA integrity_check", [], |r| r.get(0))
        .unwrap();
    assert_eq!(ok, "ok");
    let ts: Vec<f64> = conn
        .prepare("SELECT t_s FROM samples ORDER BY seq")
        .unwrap()
        .query_map([], |r| r.get(0))
        .unwrap()
        .map(|r| r.unwrap())
        .collect();
    let stored_to = *ts.last().unwrap();
    eprintln!(
        "sent up to t = {last_sent} s, stored up to t = {stored_to} s ({} of {} samples)",
        ts.len(),
        sent.len()
    );
    assert!(
        stored_to >= last_sent - 1.0,
        "stored up to {stored_to}, killed at {last_sent}"
    );
    // Every sample up to there, in order, nothing missing.
    assert_eq!(&ts[..], &sent[..ts.len()]);
    // The session row is there, not marked as ended.
    let ended: Option<String> = conn
        .query_row("SELECT ended_at FROM sessions WHERE id = 1", [], |r| {
            r.get(0)
        })
        .unwrap();
    assert_eq!(ended, None);
    // The export still works on the killed session.
    let out = std::process::Command::new(BIN)
        .args(["export", "--db", db.to_str().unwrap(), "--out"])
        .arg(dir.path().join("export"))
        .output()
        .unwrap();
    assert_ok(&out);
}

#[test]
fn ctrl_c_ends_cleanly_and_says_where_the_data_is() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("study.sqlite");
    let port = free_udp_port();
    let to = format!("127.0.0.1:{port}");
    let run = spawn(&[
        "run",
        "--input",
        &format!("udp://{to}"),
        "--target-hz",
        "1.1",
        "--db",
        db.to_str().unwrap(),
        "--status",
        "off",
    ]);
    run.wait_for("listening on udp://", Duration::from_secs(20));
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let sent = stream_for(&sock, &to, 1.5);
    std::thread::sleep(Duration::from_millis(200));
    unsafe {
        libc::kill(run.child.id() as i32, libc::SIGINT);
    }
    let (code, stdout, stderr) = run.finish(Duration::from_secs(10));
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stderr.contains("gaitcue export --db"), "{stderr}");
    assert!(stderr.contains(db.to_str().unwrap()), "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(summary["end_reason"], "stopped");
    let conn = open_db(&db);
    assert_eq!(
        count(&conn, "SELECT COUNT(*) FROM samples"),
        sent.len() as i64
    );
    let reason: String = conn
        .query_row("SELECT end_reason FROM sessions WHERE id = 1", [], |r| {
            r.get(0)
        })
        .unwrap();
    assert_eq!(reason, "stopped");
}
