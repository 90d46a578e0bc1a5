//! `gaitcue study simulate` then `gaitcue analyze`, end to end on a small, shortened in-silico study:
//! same seed → same database, every output file written, the report self-contained with every figure.

use rusqlite::Connection;
use std::path::Path;
use std::process::Command;

fn gaitcue(args: &[&str], dir: &Path) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_gaitcue"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run gaitcue");
    assert!(
        out.status.success(),
        "gaitcue {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Every row of every table, in key order, as text.
fn dump(path: &Path) -> String {
    let c = Connection::open(path).unwrap();
    let mut out = String::new();
    for (table, order) in [
        ("meta", "key"),
        ("participants", "id"),
        ("sessions", "id"),
        ("samples", "session_id, seq"),
        ("strides", "session_id, stride"),
        ("windows", "session_id, window"),
        ("trains", "session_id, train"),
        ("beats", "session_id, train, beat"),
        ("faults", "id"),
        ("tlx", "session_id"),
    ] {
        let mut st = c
            .prepare(&format!("SELECT * FROM {table} ORDER BY {order}"))
            .unwrap();
        let n = st.column_count();
        let rows = st
            .query_map([], |r| {
                (0..n)
                    .map(|i| r.get::<_, rusqlite::types::Value>(i))
                    .collect::<Result<Vec<_>, _>>()
            })
            .unwrap();
        for r in rows {
            out.push_str(&format!("{table} {:?}\n", r.unwrap()));
        }
    }
    out
}

#[test]
fn a_small_study_simulates_reproducibly_and_analyses_into_a_report() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let sim = |db: &str, seed: &str| {
        gaitcue(
            &[
                "study",
                "simulate",
                "--participants",
                "3",
                "--seed",
                seed,
                "--db",
                db,
                "--trial-s",
                "140",
                "--quiet",
            ],
            d,
        )
    };
    let out = sim("a.sqlite", "1");
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["trials"], 21);
    sim("b.sqlite", "1");
    sim("c.sqlite", "2");
    let (a, b, c) = (
        dump(&d.join("a.sqlite")),
        dump(&d.join("b.sqlite")),
        dump(&d.join("c.sqlite")),
    );
    assert!(a.lines().filter(|l| l.starts_with("sessions ")).count() == 21);
    assert!(a.lines().any(|l| l.starts_with("windows ")));
    assert!(a.lines().any(|l| l.starts_with("beats ")));
    assert!(
        !a.lines().any(|l| l.starts_with("samples ")),
        "samples are off by default"
    );
    assert!(a == b, "the same seed must give the same database");
    assert!(a != c, "another seed gives another study");

    // An existing database is not overwritten without --overwrite.
    let again = Command::new(env!("CARGO_BIN_EXE_gaitcue"))
        .args([
            "study",
            "simulate",
            "--participants",
            "1",
            "--db",
            "a.sqlite",
            "--quiet",
        ])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--overwrite"));

    let out = gaitcue(&["analyze", "--db", "a.sqlite", "--out", "r"], d);
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(s["participants"], 3);
    let r = d.join("r");
    let outcomes = std::fs::read_to_string(r.join("outcomes.csv")).unwrap();
    let mut lines = outcomes.lines();
    let header = lines.next().unwrap();
    assert!(header.contains("target_mae_hz") && header.contains("decay_rate_per_s"));
    let cols = header.split(',').count();
    let rows: Vec<&str> = lines.collect();
    // 3 participants × (fixed + proportional + adaptive all/exp/cvg) × 2 directions.
    assert_eq!(rows.len(), 3 * 5 * 2);
    assert!(rows.iter().all(|r| r.split(',').count() == cols));
    let lme = std::fs::read_to_string(r.join("lme.csv")).unwrap();
    assert!(lme.starts_with(
        "outcome,direction,method,lr_stat,p_value,ranef_sd,estimate,se,ci_low,ci_high"
    ));
    // (4 + 4 + 3 + 4 + 3 methods) × 2 directions.
    assert_eq!(lme.lines().count(), 1 + 36);
    let target_up: Vec<&str> = lme
        .lines()
        .filter(|l| l.starts_with("target_mae,up,"))
        .collect();
    assert_eq!(target_up.len(), 4);
    assert!(
        target_up
            .iter()
            .all(|l| !l.split(',').nth(3).unwrap().is_empty()),
        "target MAE UP is fitted: {target_up:?}"
    );
    let html = std::fs::read_to_string(r.join("report.html")).unwrap();
    for name in [
        "sample_session",
        "model_error",
        "box_target_mae",
        "box_percent_on",
        "cue_minus_cadence",
    ] {
        assert!(html.contains(&format!("id=\"{name}\"")), "{name} in report");
        let png = std::fs::read(r.join(format!("{name}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert!(r.join(format!("{name}.svg")).exists());
    }
    assert!(html.matches("<svg").count() >= 6);
    assert!(html.contains("Agreement with the paper") && html.contains("25.8837"));
    // Nothing is loaded from elsewhere (the SVG namespace URI is a name, not a load).
    for needle in [" src=", "href=\"http", "url(http", "<link", "@import"] {
        assert!(
            !html.contains(needle),
            "the report loads nothing: found {needle}"
        );
    }
}
