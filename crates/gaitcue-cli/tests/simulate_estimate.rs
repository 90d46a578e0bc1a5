//! `gaitcue simulate` and `gaitcue estimate` end to end.

use std::path::{Path, PathBuf};
use std::process::Command;

fn gaitcue() -> Command {
    Command::new(env!("CARGO_BIN_EXE_gaitcue"))
}

fn data(rel: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data")).join(rel)
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gaitcue-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn simulate(out: &Path, extra: &[&str]) -> serde_json::Value {
    let st = gaitcue()
        .args(["simulate", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn simulate_writes_the_promised_files_and_is_reproducible() {
    let a = tmp("sim-a");
    let b = tmp("sim-b");
    let s = simulate(&a, &[]);
    simulate(&b, &[]);
    for f in ["windows.csv", "beats.csv", "summary.json"] {
        let x = std::fs::read(a.join(f)).unwrap();
        let y = std::fs::read(b.join(f)).unwrap();
        assert!(x == y, "{f} differs between two runs with the same seed");
    }
    let windows = std::fs::read_to_string(a.join("windows.csv")).unwrap();
    let header = windows.lines().next().unwrap();
    assert!(header.starts_with(
        "window,t_s,stride_hz,target_hz,cue_hz,cued,gp_n,gp_beta,gp_sigma_f,gp_length_scale,gp_sigma_n,gp_log_likelihood,gp_pred_hz,gp_pred_sd"
    ));
    for key in [
        "baseline_hz",
        "target_hz",
        "target_mae_hz",
        "target_mae_exploration_hz",
        "target_mae_converged_hz",
        "percent_on",
        "n_cues",
        "seed",
        "version",
    ] {
        assert!(!s[key].is_null(), "summary lacks {key}");
    }
    let baseline = s["baseline_hz"].as_f64().unwrap();
    let target = s["target_hz"].as_f64().unwrap();
    assert!((target / baseline - 1.2).abs() < 1e-9);
    assert!((0.8..1.1).contains(&baseline), "baseline {baseline}");
    // Every cue within the safety bounds; uncued windows have cue 0; the model grows on adaptive runs.
    let rows: Vec<Vec<&str>> = windows
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert!(rows.len() > 90, "{} windows in 7 min", rows.len());
    let mut cued = 0;
    let mut last_t = f64::NEG_INFINITY;
    for r in &rows {
        let t: f64 = r[1].parse().unwrap();
        assert!(t > last_t && t < 420.0);
        last_t = t;
        let cue: f64 = r[4].parse().unwrap();
        if r[5] == "1" {
            cued += 1;
            assert!(
                cue >= 0.65 * baseline - 1e-6 && cue <= 1.35 * baseline + 1e-6,
                "cue {cue}"
            );
            assert!(t < 360.0, "cue in the silent last minute at {t}");
        } else {
            assert_eq!(cue, 0.0);
        }
    }
    assert_eq!(cued, s["n_cues"].as_u64().unwrap());
    let gp_n: Vec<usize> = rows.iter().filter_map(|r| r[6].parse().ok()).collect();
    assert!(
        gp_n.last().copied().unwrap_or(0) > 50,
        "model should hold most windows"
    );
    // Beats: 2 per stride at the cue, none after the cue period has ended (a train may run over 360 s).
    let beats = std::fs::read_to_string(a.join("beats.csv")).unwrap();
    let n_beats = beats.lines().skip(1).count();
    assert!(
        n_beats >= 8 && n_beats <= 8 * cued as usize,
        "{n_beats} beats for {cued} cues"
    );
    for l in beats.lines().skip(1) {
        let t: f64 = l.split(',').next().unwrap().parse().unwrap();
        assert!(t < 366.0, "beat at {t}");
    }
    // Another seed, another person.
    let c = tmp("sim-c");
    let s2 = simulate(&c, &["--seed", "2"]);
    assert_ne!(s2["baseline_hz"], s["baseline_hz"]);
}

#[test]
fn simulate_runs_every_strategy_and_direction() {
    for (strategy, dir) in [("fixed", "down"), ("proportional", "up")] {
        let d = tmp(&format!("sim-{strategy}"));
        let s = simulate(
            &d,
            &["--strategy", strategy, "--direction", dir, "--seed", "3"],
        );
        let ratio = s["target_hz"].as_f64().unwrap() / s["baseline_hz"].as_f64().unwrap();
        let want = if dir == "up" { 1.2 } else { 0.8 };
        assert!((ratio - want).abs() < 1e-9);
        let windows = std::fs::read_to_string(d.join("windows.csv")).unwrap();
        // Non-adaptive strategies leave the model columns empty.
        let first = windows.lines().nth(5).unwrap();
        let f: Vec<&str> = first.split(',').collect();
        assert!(f[6..14].iter().all(|x| x.is_empty()), "{first}");
    }
}

/// Run `gaitcue estimate` on `input` with `args`, windows to `out`; the JSON summary it prints.
fn estimate(input: &Path, out: &Path, args: &[&str]) -> serde_json::Value {
    let o = gaitcue()
        .arg("estimate")
        .args(args)
        .arg("--input")
        .arg(input)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn estimate_on_real_thigh_data_matches_the_reference() {
    let gt = [("walk_4_left", 0.8546), ("walk_6_right", 1.0094)];
    for (rec, truth) in gt {
        let d = tmp(&format!("est-{rec}"));
        let input = data(&format!("tum_thigh_shank_foot/{rec}_thigh_imu_100hz.csv"));
        let s = estimate(&input, &d.join("w.csv"), &["--axis", "gyr_x"]);
        let mean = s["mean_stride_hz"].as_f64().unwrap();
        let n = s["n_strides"].as_u64().unwrap();
        assert!(
            ((mean - truth) / truth).abs() < 0.005,
            "{rec}: {mean} vs {truth}"
        );
        assert!((45..70).contains(&n), "{rec}: {n} strides");
        let w = std::fs::read_to_string(d.join("w.csv")).unwrap();
        assert!(w.starts_with("window,t_s,stride_hz"));
        assert!(w.lines().count() > 10);
    }
}

#[test]
fn estimate_accepts_projection_units_and_modes() {
    let d = tmp("est-proj");
    let input = data("tum_thigh_shank_foot/walk_4_right_thigh_imu_100hz.csv");
    let proj = [
        "--axis",
        "proj:0.84,0.543,0.015",
        "--cadence",
        "window-mean",
    ];
    let s = estimate(&input, &d.join("w.csv"), &proj);
    let mean = s["mean_stride_hz"].as_f64().unwrap();
    assert!(((mean - 0.8545) / 0.8545).abs() < 0.005, "{mean}");
    // The same data in rad/s, declared as such, gives the same answer.
    let text = std::fs::read_to_string(&input).unwrap();
    let mut rad = String::new();
    for (i, l) in text.lines().enumerate() {
        if i == 0 {
            rad.push_str(l);
        } else {
            let mut f: Vec<String> = l.split(',').map(String::from).collect();
            for field in f.iter_mut().skip(1).take(3) {
                let v: f64 = field.parse().unwrap();
                *field = format!("{:.9}", v.to_radians());
            }
            rad.push_str(&f.join(","));
        }
        rad.push('\n');
    }
    let rad_path = d.join("rad.csv");
    std::fs::write(&rad_path, rad).unwrap();
    let rad_args = [&proj[..], &["--units", "rad/s"]].concat();
    let s2 = estimate(&rad_path, &d.join("w2.csv"), &rad_args);
    assert!((s2["mean_stride_hz"].as_f64().unwrap() - mean).abs() < 1e-4);
}

fn estimate_error(content: &str, axis: &str) -> String {
    let d = tmp(&format!("bad-{}", content.len()));
    let p = d.join("bad.csv");
    std::fs::write(&p, content).unwrap();
    let out = gaitcue()
        .args(["estimate", "--axis", axis, "--input"])
        .arg(&p)
        .arg("--out")
        .arg(d.join("w.csv"))
        .output()
        .unwrap();
    assert!(!out.status.success(), "bad input accepted: {content:?}");
    String::from_utf8_lossy(&out.stderr).to_string()
}

#[test]
fn bad_input_names_the_file_line_and_field() {
    let e = estimate_error("t_s,gyr_y,gyr_z\n0,1,2\n", "gyr_x");
    assert!(e.contains("bad.csv, line 1") && e.contains("gyr_x"), "{e}");
    let e = estimate_error("t_s,gyr_x,gyr_y,gyr_z\n0,1,2,3\n0.01,abc,2,3\n", "gyr_x");
    assert!(
        e.contains("bad.csv, line 3") && e.contains("gyr_x") && e.contains("abc"),
        "{e}"
    );
    let e = estimate_error("", "gyr_x");
    assert!(e.contains("bad.csv") && e.contains("empty"), "{e}");
    let e = estimate_error("t_s,gyr_x\n0,1\n0.01\n", "gyr_x");
    assert!(e.contains("bad.csv, line 3") && e.contains("gyr_x"), "{e}");
    let e = estimate_error("t_s,gyr_x,gyr_y,gyr_z\n0,1,2,3\n", "gyr_w");
    assert!(e.contains("gyr_w"), "{e}");
    // A single-axis recording needs only the column it uses.
    let d = tmp("one-axis");
    let p = d.join("one.csv");
    let text =
        std::fs::read_to_string(data("tum_thigh_shank_foot/walk_4_left_thigh_imu_100hz.csv"))
            .unwrap();
    let one: String = text
        .lines()
        .map(|l| l.split(',').take(2).collect::<Vec<_>>().join(",") + "\n")
        .collect();
    std::fs::write(&p, one).unwrap();
    let s = estimate(&p, &d.join("w.csv"), &["--axis", "gyr_x"]);
    assert!(s["n_strides"].as_u64().unwrap() > 40);
    let e = estimate_error("t_s,gyr_x,gyr_y,gyr_z\n", "gyr_x");
    assert!(e.contains("no samples"), "{e}");
}

#[test]
fn simulate_stores_its_sessions_in_the_study_database() {
    let d = tmp("sim-db");
    let db = d.join("study.sqlite");
    let s = simulate(&d, &["--db", db.to_str().unwrap(), "--strategy", "fixed"]);
    let conn = rusqlite::Connection::open(&db).unwrap();
    let sessions: Vec<(String, Option<String>, i64, i64)> = conn
        .prepare("SELECT kind, condition, n_windows, n_trains FROM sessions ORDER BY id")
        .unwrap()
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))
        .unwrap()
        .map(|r| r.unwrap())
        .collect();
    assert_eq!(sessions.len(), 2, "{sessions:?}");
    assert_eq!(sessions[0].0, "control");
    assert_eq!(sessions[0].3, 0, "no trains in the control walk");
    assert_eq!(sessions[1].1.as_deref(), Some("fixed-up"));
    let csv_windows = std::fs::read_to_string(d.join("windows.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert_eq!(sessions[1].2 as usize, csv_windows);
    let cued: i64 = conn
        .query_row(
            "SELECT COUNT(*) FROM windows WHERE session_id = 2 AND decision = 'cue'",
            [],
            |r| r.get(0),
        )
        .unwrap();
    assert_eq!(cued as u64, s["n_cues"].as_u64().unwrap());
    let played: i64 = conn
        .query_row(
            "SELECT COUNT(*) FROM beats WHERE session_id = 2 AND status = 'played'",
            [],
            |r| r.get(0),
        )
        .unwrap();
    let csv_beats = std::fs::read_to_string(d.join("beats.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert_eq!(played as usize, csv_beats);
    let (version, seed): (String, i64) = conn
        .query_row(
            "SELECT software_version, seed FROM sessions WHERE id = 2",
            [],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .unwrap();
    assert_eq!(version, s["version"].as_str().unwrap());
    assert_eq!(seed, 1);
}
