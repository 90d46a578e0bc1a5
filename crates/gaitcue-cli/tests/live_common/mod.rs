//! Helpers shared by the live_* end-to-end tests of the `gaitcue` binary.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Write};
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

pub const BIN: &str = env!("CARGO_BIN_EXE_gaitcue");
pub const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data");

pub fn data(rel: &str) -> PathBuf {
    Path::new(DATA).join(rel)
}

pub const WALK4_LEFT_THIGH: &str = "tum_thigh_shank_foot/walk_4_left_thigh_imu_100hz.csv";

/// The first `seconds` of a recording, as a new CSV file.
pub fn excerpt(src: &Path, seconds: f64, dst: &Path) {
    let text = std::fs::read_to_string(src).unwrap();
    let mut out = String::new();
    for (i, line) in text.lines().enumerate() {
        if i > 0 {
            let t: f64 = line.split(',').next().unwrap().parse().unwrap();
            if t >= seconds {
                break;
            }
        }
        out.push_str(line);
        out.push('\n');
    }
    std::fs::write(dst, out).unwrap();
}

/// Assert that a finished `gaitcue` run succeeded, showing its stderr if not.
pub fn assert_ok(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

pub fn free_udp_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A running `gaitcue` whose stderr is collected line by line.
pub struct Running {
    pub child: Child,
    pub stderr: Arc<Mutex<Vec<String>>>,
    lines: Receiver<String>,
    stdout: Option<std::thread::JoinHandle<String>>,
}

impl Running {
    /// Wait until a stderr line contains `pat` (panics after `timeout`).
    pub fn wait_for(&self, pat: &str, timeout: Duration) -> String {
        let end = Instant::now() + timeout;
        loop {
            let left = end.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(l) if l.contains(pat) => return l,
                Ok(_) => {}
                Err(_) => panic!(
                    "no stderr line with `{pat}` within {timeout:?}; stderr so far:\n{}",
                    self.stderr.lock().unwrap().join("\n")
                ),
            }
        }
    }

    /// Wait for the process to end (panics after `timeout`); returns (exit code, stdout, stderr).
    pub fn finish(mut self, timeout: Duration) -> (Option<i32>, String, String) {
        let end = Instant::now() + timeout;
        let status = loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                break s;
            }
            if Instant::now() > end {
                let _ = self.child.kill();
                panic!(
                    "gaitcue did not end within {timeout:?}; stderr:\n{}",
                    self.stderr.lock().unwrap().join("\n")
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let out = self.stdout.take().unwrap().join().unwrap();
        // Let the stderr reader drain.
        std::thread::sleep(Duration::from_millis(50));
        let err = self.stderr.lock().unwrap().join("\n");
        (status.code(), out, err)
    }

    pub fn stderr_text(&self) -> String {
        self.stderr.lock().unwrap().join("\n")
    }
}

/// Start `gaitcue ARGS` with piped stdin/stdout/stderr.
pub fn spawn(args: &[&str]) -> Running {
    let mut child = Command::new(BIN)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = Arc::new(Mutex::new(Vec::new()));
    let (tx, rx) = channel();
    let err = child.stderr.take().unwrap();
    let store = stderr.clone();
    std::thread::spawn(move || {
        for line in BufReader::new(err).lines() {
            let Ok(line) = line else { break };
            store.lock().unwrap().push(line.clone());
            let _ = tx.send(line);
        }
    });
    let mut out = child.stdout.take().unwrap();
    let stdout = Some(std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut out, &mut s);
        s
    }));
    Running {
        child,
        stderr,
        lines: rx,
        stdout,
    }
}

/// Run `gaitcue ARGS` to the end with `stdin` as input.
pub fn run_with_stdin(args: &[&str], stdin: &[u8]) -> (Option<i32>, String, String) {
    let mut r = spawn(args);
    {
        let mut si = r.child.stdin.take().unwrap();
        let _ = si.write_all(stdin);
    }
    r.finish(Duration::from_secs(60))
}

/// A synthetic thigh gyro: stride frequency `f` Hz, two harmonics (deg/s).
pub fn walking(t: f64, f: f64) -> f64 {
    let w = std::f64::consts::TAU * f * t;
    120.0 * w.sin() + 35.0 * (2.0 * w + 1.0).sin()
}

pub fn open_db(path: &Path) -> rusqlite::Connection {
    rusqlite::Connection::open(path).unwrap()
}

pub fn count(db: &rusqlite::Connection, sql: &str) -> i64 {
    db.query_row(sql, [], |r| r.get(0)).unwrap()
}

pub fn fault_kinds(db: &rusqlite::Connection) -> Vec<String> {
    db.prepare("SELECT kind FROM faults ORDER BY id")
        .unwrap()
        .query_map([], |r| r.get(0))
        .unwrap()
        .map(|r| r.unwrap())
        .collect()
}

/// Parse a CSV file with a header into rows of named fields.
pub fn read_csv(path: &Path) -> Vec<std::collections::HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(|s| s.to_string())
        .collect();
    lines
        .filter(|l| !l.is_empty())
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(l.split(',').map(|s| s.to_string()))
                .collect()
        })
        .collect()
}

/// Send lines over UDP, one datagram each.
pub fn send_lines(sock: &UdpSocket, to: &str, lines: &[String]) {
    for l in lines {
        let _ = sock.send_to(l.as_bytes(), to);
    }
}
