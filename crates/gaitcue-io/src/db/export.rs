//! CSV export of one session: one file per table, plus `session.json`.

use super::{SessionId, StudyDb};
use crate::error::{IoError, Result};
use rusqlite::types::ValueRef;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Tables exported, with their order.
pub const EXPORT_TABLES: [(&str, &str); 7] = [
    ("samples", "seq"),
    ("strides", "stride"),
    ("windows", "window"),
    ("trains", "train"),
    ("beats", "train, beat"),
    ("faults", "id"),
    ("tlx", "session_id"),
];

fn csv_field(out: &mut String, v: ValueRef<'_>) {
    use std::fmt::Write as _;
    match v {
        ValueRef::Null => {}
        ValueRef::Integer(i) => {
            let _ = write!(out, "{i}");
        }
        ValueRef::Real(f) => {
            let _ = write!(out, "{f}");
        }
        ValueRef::Text(t) | ValueRef::Blob(t) => {
            let s = String::from_utf8_lossy(t);
            if s.contains([',', '"', '\n', '\r']) {
                out.push('"');
                out.push_str(&s.replace('"', "\"\""));
                out.push('"');
            } else {
                out.push_str(&s);
            }
        }
    }
}

/// Write session `id` of `db` as CSV files in `dir` (created if needed).
pub fn export_session(db: &StudyDb, id: SessionId, dir: &Path) -> Result<Vec<PathBuf>> {
    if !db.has_session(id)? {
        return Err(IoError::DbContent(format!(
            "{} has no session {id} (sessions: {})",
            db.path().display(),
            db.sessions()?
                .iter()
                .map(|s| s.id.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    std::fs::create_dir_all(dir).map_err(|e| IoError::file(dir, e))?;
    let conn = db.connection();
    let dberr = |e| IoError::Db {
        path: db.path().to_path_buf(),
        source: e,
    };
    let mut files = Vec::new();

    // session.json: the session row (configuration parsed) and its participant.
    let mut st = conn
        .prepare("SELECT * FROM sessions WHERE id = ?1")
        .map_err(dberr)?;
    let names: Vec<String> = st.column_names().iter().map(|s| s.to_string()).collect();
    let session: serde_json::Map<String, serde_json::Value> = st
        .query_row([id], |r| {
            let mut m = serde_json::Map::new();
            for (i, n) in names.iter().enumerate() {
                let v = match r.get_ref(i)? {
                    ValueRef::Null => serde_json::Value::Null,
                    ValueRef::Integer(x) => x.into(),
                    ValueRef::Real(x) => x.into(),
                    ValueRef::Text(t) | ValueRef::Blob(t) => {
                        let s = String::from_utf8_lossy(t).to_string();
                        if n.ends_with("_json") {
                            serde_json::from_str(&s).unwrap_or(serde_json::Value::String(s))
                        } else {
                            serde_json::Value::String(s)
                        }
                    }
                };
                m.insert(n.clone(), v);
            }
            Ok(m)
        })
        .map_err(dberr)?;
    let participant = match session.get("participant_id").and_then(|v| v.as_str()) {
        Some(p) => serde_json::to_value(db.participant(p)?).unwrap_or_default(),
        None => serde_json::Value::Null,
    };
    let doc = serde_json::json!({ "session": session, "participant": participant });
    let p = dir.join("session.json");
    std::fs::write(&p, serde_json::to_string_pretty(&doc).unwrap_or_default())
        .map_err(|e| IoError::file(&p, e))?;
    files.push(p);

    for (table, order) in EXPORT_TABLES {
        let mut st = conn
            .prepare(&format!(
                "SELECT * FROM {table} WHERE session_id = ?1 ORDER BY {order}"
            ))
            .map_err(dberr)?;
        let names: Vec<String> = st
            .column_names()
            .iter()
            .filter(|n| **n != "session_id" || table == "tlx")
            .map(|s| s.to_string())
            .collect();
        let all: Vec<String> = st.column_names().iter().map(|s| s.to_string()).collect();
        let keep: Vec<usize> = all
            .iter()
            .enumerate()
            .filter(|(_, n)| names.contains(n))
            .map(|(i, _)| i)
            .collect();
        let p = dir.join(format!("{table}.csv"));
        let f = std::fs::File::create(&p).map_err(|e| IoError::file(&p, e))?;
        let mut w = std::io::BufWriter::new(f);
        let mut line = names.join(",");
        line.push('\n');
        w.write_all(line.as_bytes())
            .map_err(|e| IoError::file(&p, e))?;
        let mut rows = st.query([id]).map_err(dberr)?;
        while let Some(r) = rows.next().map_err(dberr)? {
            line.clear();
            for (k, i) in keep.iter().enumerate() {
                if k > 0 {
                    line.push(',');
                }
                csv_field(&mut line, r.get_ref(*i).map_err(dberr)?);
            }
            line.push('\n');
            w.write_all(line.as_bytes())
                .map_err(|e| IoError::file(&p, e))?;
        }
        w.flush().map_err(|e| IoError::file(&p, e))?;
        files.push(p);
    }
    Ok(files)
}
