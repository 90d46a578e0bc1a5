//! `gaitcue study run` end to end with a simulated participant: the operator's TLX answers come on
//! standard input; an interrupted protocol (stdin closes during a TLX) resumes without repeating a
//! completed trial, and the study then analyses.

use rusqlite::Connection;
use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};

fn study_run(dir: &Path, stdin: &str) -> std::process::Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_gaitcue"))
        .args([
            "study",
            "run",
            "--participant",
            "P01",
            "--db",
            "live.sqlite",
            "--input",
            "sim:4",
            "--trial-duration",
            "30",
            "--speed",
            "1000",
            "--no-wait",
            "--countdown-s",
            "0",
            "--status",
            "off",
            "--age",
            "27",
            "--sex",
            "female",
        ])
        .current_dir(dir)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run gaitcue");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(stdin.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

fn sessions(db: &Path) -> Vec<(i64, String, String, Option<f64>)> {
    let c = Connection::open(db).unwrap();
    let mut st = c
        .prepare(
            "SELECT s.id, s.condition, s.end_reason, t.mental FROM sessions s
             LEFT JOIN tlx t ON t.session_id = s.id ORDER BY s.id",
        )
        .unwrap();
    st.query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap()
}

#[test]
fn the_protocol_runs_with_tlx_on_stdin_and_resumes_after_an_interruption() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let db = d.join("live.sqlite");

    // Two TLX answers (one line each, six numbers), then stdin closes while the third is asked.
    let out = study_run(d, "10 20 30 40 50 60\n11,21,31,41,51,61\n");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "stops when stdin closes: {err}");
    assert!(
        err.contains("NASA-TLX") && err.contains("run the same command again"),
        "{err}"
    );
    let s = sessions(&db);
    assert_eq!(s.len(), 4, "control + 3 trials walked: {s:?}");
    assert!(s.iter().all(|x| x.2 == "duration"));
    assert_eq!(s[0].1, "control");
    assert_eq!((s[1].3, s[2].3, s[3].3), (Some(10.0), Some(11.0), None));

    // Resume: the missing TLX first (one subscale a line, with a wrong answer re-asked), then the rest.
    let out = study_run(
        d,
        "1\n2\n300\n3\n4\n5\n6\n7 8 9 10 11 12\n13 14 15 16 17 18\n19 20 21 22 23 24\n",
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("TLX missing") && err.contains("completed the protocol"),
        "{err}"
    );
    assert!(err.contains("not within 0–100"), "{err}");
    let s = sessions(&db);
    assert_eq!(s.len(), 7, "no trial repeated: {s:?}");
    let mut conditions: Vec<&str> = s[1..].iter().map(|x| x.1.as_str()).collect();
    conditions.sort_unstable();
    assert_eq!(
        conditions,
        [
            "adaptive-down",
            "adaptive-up",
            "fixed-down",
            "fixed-up",
            "proportional-down",
            "proportional-up"
        ]
    );
    assert_eq!(
        s[1..].iter().map(|x| x.3).collect::<Vec<_>>(),
        [
            Some(10.0),
            Some(11.0),
            Some(1.0),
            Some(7.0),
            Some(13.0),
            Some(19.0)
        ]
    );
    let c = Connection::open(&db).unwrap();
    let (age, sex): (Option<i64>, Option<String>) = c
        .query_row(
            "SELECT age, sex FROM participants WHERE id = 'P01'",
            [],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .unwrap();
    assert_eq!((age, sex.as_deref()), (Some(27), Some("female")));

    // A third run has nothing left to do.
    let out = study_run(d, "");
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("Every trial is done"));
    assert_eq!(sessions(&db).len(), 7);

    // The study analyses: the outcomes carry the TLX sums.
    let out = Command::new(env!("CARGO_BIN_EXE_gaitcue"))
        .args(["analyze", "--db", "live.sqlite", "--out", "r"])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(d.join("r/outcomes.csv")).unwrap();
    assert!(
        csv.lines().any(|l| l.contains(",210,10,20,30,40,50,60")),
        "{csv}"
    );
    assert!(d.join("r/report.html").exists());
}
