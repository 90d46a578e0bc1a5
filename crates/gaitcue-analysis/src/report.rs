//! The analysis outputs: `outcomes.csv`, `lme.csv`, the figures and one self-contained `report.html`
//! (inline CSS and inline SVG figures, no network) that sets our mixed-model results beside the paper's.

use crate::figures::{render, CueDifference, ModelByWindow, OutcomeBoxes, Rendered, SampleSession};
use crate::models::{fit_all, LmeRow, ModelResult};
use crate::outcomes::{outcomes, Method, Outcome, OutcomeRow};
use crate::paper::{paper_model, PaperModel, CITATION};
use crate::record::{TrialKind, TrialRecord};
use gaitcue_core::protocol::Direction;
use std::fmt::Write as _;
use std::path::Path;

/// Significance level used for every "significant" in the report.
pub const ALPHA: f64 = 0.05;

/// What the report says about where the data came from.
#[derive(Debug, Clone, Default)]
pub struct ReportMeta {
    pub title: String,
    /// One line each, shown under "Data".
    pub data_notes: Vec<String>,
    /// Participant whose session is drawn (default: the first with all six conditions).
    pub sample_participant: Option<String>,
}

/// Everything `analyze` produced.
#[derive(Debug)]
pub struct Analysis {
    pub rows: Vec<OutcomeRow>,
    pub models: Vec<ModelResult>,
    pub figures: Vec<Rendered>,
}

/// A number for CSV: shortest round-trip text, in exponent form when tiny (p-values).
fn num(x: f64) -> String {
    if x != 0.0 && x.abs() < 1e-5 {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

fn opt(v: Option<f64>) -> String {
    v.map(num).unwrap_or_default()
}

/// Header of `outcomes.csv` (units in the names).
pub const OUTCOMES_HEADER: &str = "participant,condition,strategy,direction,phase,method,position,\
from_s,to_s,baseline_hz,target_hz,n_windows,target_mae_hz,n_silent_windows,intermediate_mae_hz,\
cue_on_s,percent_on_frac,n_cues,cue_minus_cadence_hz,model_error_hz,model_var_hz2,\
decay_rate_per_s,decay_r2,decay_rmse_hz,decay_f0_hz,decay_f_inf_hz,decay_n_windows,decay_at_bound,\
tlx_sum,tlx_mental,tlx_physical,tlx_temporal,tlx_performance,tlx_effort,tlx_frustration";

/// `outcomes.csv` text.
pub fn outcomes_csv(rows: &[OutcomeRow]) -> String {
    let mut s = String::from(OUTCOMES_HEADER);
    s.push('\n');
    for r in rows {
        let d = r.decay;
        let tlx = r.tlx.map(|t| t.to_array());
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.participant,
            r.condition,
            r.strategy.as_str(),
            r.direction.as_str(),
            r.phase.as_str(),
            r.method.as_str(),
            r.position,
            r.from_s,
            r.to_s,
            r.baseline_hz,
            r.target_hz,
            r.n_windows,
            opt(r.target_mae_hz),
            r.n_silent_windows,
            opt(r.intermediate_mae_hz),
            r.cue_on_s,
            r.percent_on,
            r.n_cues,
            opt(r.cue_minus_cadence_hz),
            opt(r.model_error_hz),
            opt(r.model_var_hz2),
            opt(d.map(|d| d.k_per_s)),
            opt(d.map(|d| d.r_squared)),
            opt(d.map(|d| d.rmse_hz)),
            opt(d.map(|d| d.f0_hz)),
            opt(d.map(|d| d.f_inf_hz)),
            d.map(|d| d.n.to_string()).unwrap_or_default(),
            d.map(|d| d.at_bound.to_string()).unwrap_or_default(),
            opt(r.tlx_sum),
            match tlx {
                Some(a) => a.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(","),
                None => ",,,,,".into(),
            }
        );
    }
    s
}

/// Header of `lme.csv`: the ten named columns first, then extras.
pub const LME_HEADER: &str =
    "outcome,direction,method,lr_stat,p_value,ranef_sd,estimate,se,ci_low,\
ci_high,df,n_obs,n_participants,transform,term,note";

/// `lme.csv` text: one row per outcome × direction × method.
pub fn lme_csv(models: &[ModelResult]) -> String {
    let mut s = String::from(LME_HEADER);
    s.push('\n');
    for m in models {
        for r in m.rows() {
            let LmeRow {
                outcome,
                direction,
                method,
                lr_stat,
                p_value,
                ranef_sd,
                estimate,
                se,
                ci_low,
                ci_high,
                df,
                n_obs,
                n_participants,
                transform,
                term,
                note,
            } = r;
            let _ = writeln!(
                s,
                "{outcome},{direction},{method},{},{},{},{},{},{},{},{},{n_obs},{n_participants},{transform},{term},{}",
                opt(lr_stat),
                opt(p_value),
                opt(ranef_sd),
                opt(estimate),
                opt(se),
                opt(ci_low),
                opt(ci_high),
                df.map(|d| d.to_string()).unwrap_or_default(),
                csv_field(&note)
            );
        }
    }
    s
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn f4(x: f64) -> String {
    if x.abs() >= 1000.0 {
        format!("{x:.1}")
    } else {
        format!("{x:.4}")
    }
}

fn p_fmt(p: Option<f64>) -> String {
    match p {
        None => "≪ 0.05".into(),
        Some(p) if p < 1e-4 => format!("{p:.1e}"),
        Some(p) => format!("{p:.4}"),
    }
}

/// Whether a confidence interval excludes 0.
fn ci_significant(lo: f64, hi: f64) -> bool {
    lo > 0.0 || hi < 0.0
}

fn sign(x: f64) -> &'static str {
    if x > 0.0 {
        "+"
    } else if x < 0.0 {
        "−"
    } else {
        "0"
    }
}

fn verdict(ok: bool) -> &'static str {
    if ok {
        "<td class=\"agree\">agree</td>"
    } else {
        "<td class=\"differ\">differ</td>"
    }
}

/// Counts of the comparison with the paper.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Agreement {
    /// Outcome × direction tests compared / agreeing on significance of the method effect.
    pub tests: usize,
    pub tests_agree: usize,
    /// Contrasts compared / agreeing in sign / agreeing in significance (CI excludes 0).
    pub contrasts: usize,
    pub sign_agree: usize,
    pub significance_agree: usize,
}

/// Compare our models with the paper's.
pub fn agreement(models: &[ModelResult]) -> Agreement {
    let mut a = Agreement::default();
    for m in models {
        let (Some(p), Ok(t)) = (paper_model(m.outcome, m.direction), &m.test) else {
            continue;
        };
        a.tests += 1;
        if p.significant() == (t.p_value < ALPHA) {
            a.tests_agree += 1;
        }
        for pe in &p.effects {
            if let Some(e) = t.effect(pe.method.as_str()) {
                a.contrasts += 1;
                if sign(pe.estimate) == sign(e.estimate) {
                    a.sign_agree += 1;
                }
                if ci_significant(pe.ci_low, pe.ci_high) == ci_significant(e.ci_low, e.ci_high) {
                    a.significance_agree += 1;
                }
            }
        }
    }
    a
}

fn test_table(models: &[ModelResult], out: &mut String) {
    out.push_str(
        "<table><thead><tr><th>outcome</th><th>direction</th>\
         <th>paper λ<sub>LR</sub></th><th>paper p</th><th>paper SD (R.N.)</th>\
         <th>ours λ<sub>LR</sub></th><th>ours p</th><th>ours SD (R.N.)</th><th>df</th><th>n</th>\
         <th>method effect significant (paper / ours)</th><th></th><th>source in paper</th></tr></thead><tbody>",
    );
    for m in models {
        let p = paper_model(m.outcome, m.direction);
        let _ = write!(
            out,
            "<tr><td>{}</td><td>{}</td>",
            esc(m.outcome.label()),
            m.direction.as_str().to_uppercase()
        );
        match &p {
            Some(p) => {
                let _ = write!(
                    out,
                    "<td>{}</td><td>{}</td><td>{}</td>",
                    f4(p.lr_stat),
                    p_fmt(p.p_value),
                    f4(p.ranef_sd)
                );
            }
            None => out.push_str("<td colspan=3>not reported</td>"),
        }
        match &m.test {
            Ok(t) => {
                let _ = write!(
                    out,
                    "<td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>",
                    f4(t.lr_stat),
                    p_fmt(Some(t.p_value)),
                    f4(t.ranef_sd),
                    t.df,
                    m.n_obs
                );
                match &p {
                    Some(p) => {
                        let ours = t.p_value < ALPHA;
                        let _ = write!(
                            out,
                            "<td>{} / {}</td>{}",
                            yes_no(p.significant()),
                            yes_no(ours),
                            verdict(p.significant() == ours)
                        );
                    }
                    None => out.push_str("<td></td><td></td>"),
                }
            }
            Err(e) => {
                let _ = write!(
                    out,
                    "<td colspan=5 class=\"na\">not fitted: {}</td><td></td><td></td>",
                    esc(e)
                );
            }
        }
        let _ = writeln!(
            out,
            "<td class=\"src\">{}</td></tr>",
            p.map(|p| esc(p.source)).unwrap_or_default()
        );
    }
    out.push_str("</tbody></table>\n");
}

fn yes_no(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "no"
    }
}

fn contrast_table(models: &[ModelResult], out: &mut String) {
    out.push_str(
        "<table><thead><tr><th>outcome</th><th>direction</th><th>method vs fixed</th>\
         <th>paper estimate [95 % CI] (SE)</th><th>ours estimate [95 % CI] (SE)</th>\
         <th>sign</th><th>CI excludes 0 (paper / ours)</th><th></th></tr></thead><tbody>",
    );
    for m in models {
        let p: Option<PaperModel> = paper_model(m.outcome, m.direction);
        for &method in &m.methods[1..] {
            let pe = p.as_ref().and_then(|p| p.effect(method));
            let ours = m.contrast(method);
            let _ = write!(
                out,
                "<tr><td>{}</td><td>{}</td><td>{}</td>",
                esc(m.outcome.label()),
                m.direction.as_str().to_uppercase(),
                method.as_str()
            );
            match pe {
                Some(e) => {
                    let _ = write!(
                        out,
                        "<td>{} [{}, {}] ({})</td>",
                        f4(e.estimate),
                        f4(e.ci_low),
                        f4(e.ci_high),
                        f4(e.se)
                    );
                }
                None => out.push_str("<td class=\"na\">not reported</td>"),
            }
            match ours {
                Some(e) => {
                    let _ = write!(
                        out,
                        "<td>{} [{}, {}] ({})</td>",
                        f4(e.estimate),
                        f4(e.ci_low),
                        f4(e.ci_high),
                        f4(e.se)
                    );
                }
                None => out.push_str("<td class=\"na\">not fitted</td>"),
            }
            match (pe, ours) {
                (Some(a), Some(b)) => {
                    let sa = ci_significant(a.ci_low, a.ci_high);
                    let sb = ci_significant(b.ci_low, b.ci_high);
                    let _ = write!(
                        out,
                        "<td>{} / {} {}</td><td>{} / {}</td>{}",
                        sign(a.estimate),
                        sign(b.estimate),
                        if sign(a.estimate) == sign(b.estimate) {
                            "<span class=\"agree\">✓</span>"
                        } else {
                            "<span class=\"differ\">✗</span>"
                        },
                        yes_no(sa),
                        yes_no(sb),
                        verdict(sa == sb && sign(a.estimate) == sign(b.estimate))
                    );
                }
                _ => out.push_str("<td></td><td></td><td></td>"),
            }
            out.push_str("</tr>\n");
        }
    }
    out.push_str("</tbody></table>\n");
}

fn descriptive_table(rows: &[OutcomeRow], out: &mut String) {
    out.push_str("<table><thead><tr><th>outcome</th><th>direction</th>");
    let methods = [
        Method::Fixed,
        Method::Proportional,
        Method::Adaptive,
        Method::AdaptiveExp,
        Method::AdaptiveCvg,
    ];
    for m in methods {
        let _ = write!(out, "<th>{}</th>", m.as_str());
    }
    out.push_str("</tr></thead><tbody>");
    for o in Outcome::ALL {
        for d in [Direction::Up, Direction::Down] {
            let _ = write!(
                out,
                "<tr><td>{}</td><td>{}</td>",
                esc(o.label()),
                d.as_str().to_uppercase()
            );
            for m in methods {
                let v: Vec<f64> = rows
                    .iter()
                    .filter(|r| r.direction == d && r.method == m)
                    .filter_map(|r| o.value(r))
                    .filter(|v| v.is_finite())
                    .collect();
                if v.is_empty() || !o.methods().contains(&m) {
                    out.push_str("<td class=\"na\">–</td>");
                } else {
                    let n = v.len() as f64;
                    let mean = v.iter().sum::<f64>() / n;
                    let sd = if v.len() > 1 {
                        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
                    } else {
                        0.0
                    };
                    let _ = write!(out, "<td>{} ± {} (n={})</td>", f4(mean), f4(sd), v.len());
                }
            }
            out.push_str("</tr>\n");
        }
    }
    out.push_str("</tbody></table>\n");
}

/// The prose summary of agreement, one bullet per point.
pub fn summary_points(models: &[ModelResult]) -> Vec<String> {
    let mut out = Vec::new();
    let a = agreement(models);
    out.push(format!(
        "Significance of the method effect (LR test, α = {ALPHA}): {} of {} outcome × direction tests \
         agree with the paper.",
        a.tests_agree, a.tests
    ));
    out.push(format!(
        "Per-method contrasts against fixed: {} of {} have the paper's sign, and {} of {} agree on \
         whether the 95 % CI excludes 0.",
        a.sign_agree, a.contrasts, a.significance_agree, a.contrasts
    ));
    for m in models {
        let (Some(p), Ok(t)) = (paper_model(m.outcome, m.direction), &m.test) else {
            if let (Some(_), Err(e)) = (paper_model(m.outcome, m.direction), &m.test) {
                out.push(format!(
                    "{} {}: not compared ({e}).",
                    m.outcome.label(),
                    m.direction.as_str().to_uppercase()
                ));
            }
            continue;
        };
        let ours = t.p_value < ALPHA;
        let mut s = format!(
            "{} {}: the paper finds the method effect {}significant (λ = {}), we find it {}significant \
             (λ = {}, p = {})",
            m.outcome.label(),
            m.direction.as_str().to_uppercase(),
            if p.significant() { "" } else { "not " },
            f4(p.lr_stat),
            if ours { "" } else { "not " },
            f4(t.lr_stat),
            p_fmt(Some(t.p_value)),
        );
        let differing: Vec<String> = p
            .effects
            .iter()
            .filter_map(|pe| {
                let e = t.effect(pe.method.as_str())?;
                (sign(pe.estimate) != sign(e.estimate)).then(|| {
                    format!(
                        "{} (paper {}, ours {})",
                        pe.method.as_str(),
                        f4(pe.estimate),
                        f4(e.estimate)
                    )
                })
            })
            .collect();
        if p.effects.is_empty() {
            s.push('.');
        } else if differing.is_empty() {
            s.push_str("; every contrast has the paper's sign.");
        } else {
            let _ = write!(s, "; opposite sign for {}.", differing.join(", "));
        }
        out.push(s);
    }
    out
}

const CSS: &str = "body{font-family:sans-serif;max-width:1250px;margin:2em auto;padding:0 1em;color:#222}\
table{border-collapse:collapse;margin:1em 0;font-size:13px}th,td{border:1px solid #ccc;padding:3px 6px;\
text-align:left;vertical-align:top}th{background:#f3f3f3}.agree{color:#1a7f37;font-weight:bold}\
.differ{color:#c62828;font-weight:bold}.na{color:#888}.src{font-size:11px;color:#555}\
figure{margin:1.5em 0;border-top:1px solid #ddd;padding-top:1em}figcaption{font-size:14px;color:#333;\
margin-top:.4em}svg{max-width:100%;height:auto}code{background:#f3f3f3;padding:0 3px}";

/// Compute everything and write `outcomes.csv`, `lme.csv`, the figures (SVG + PNG) and `report.html`
/// into `dir` (created if needed).
pub fn analyze(trials: &[TrialRecord], meta: &ReportMeta, dir: &Path) -> Result<Analysis, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let rows = outcomes(trials);
    let models = fit_all(&rows);
    let write = |name: &str, text: &str| {
        std::fs::write(dir.join(name), text).map_err(|e| format!("{name}: {e}"))
    };
    write("outcomes.csv", &outcomes_csv(&rows))?;
    write("lme.csv", &lme_csv(&models))?;

    let sample = meta.sample_participant.clone().or_else(|| {
        let mut ids: Vec<&str> = trials.iter().map(|t| t.participant.as_str()).collect();
        ids.sort_unstable();
        ids.dedup();
        ids.into_iter()
            .find(|id| {
                trials
                    .iter()
                    .filter(|t| t.participant == *id && t.kind != TrialKind::Control)
                    .count()
                    >= 6
            })
            .or_else(|| trials.first().map(|t| t.participant.as_str()))
            .map(str::to_string)
    });
    let mut figures = Vec::new();
    if let Some(p) = &sample {
        figures.push(render(
            &SampleSession {
                participant: p,
                trials,
            },
            dir,
        )?);
    }
    figures.push(render(&ModelByWindow { trials }, dir)?);
    for o in Outcome::ALL {
        if rows.iter().any(|r| o.value(r).is_some()) {
            figures.push(render(
                &OutcomeBoxes {
                    outcome: o,
                    rows: &rows,
                },
                dir,
            )?);
        }
    }
    figures.push(render(&CueDifference { trials }, dir)?);

    let html = report_html(meta, trials, &rows, &models, &figures);
    write("report.html", &html)?;
    Ok(Analysis {
        rows,
        models,
        figures,
    })
}

/// The report's HTML text.
pub fn report_html(
    meta: &ReportMeta,
    trials: &[TrialRecord],
    rows: &[OutcomeRow],
    models: &[ModelResult],
    figures: &[Rendered],
) -> String {
    let mut h = String::new();
    let title = if meta.title.is_empty() {
        "gaitcue study report"
    } else {
        &meta.title
    };
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title>\
         <style>{CSS}</style></head><body>\n<h1>{}</h1>\n",
        esc(title),
        esc(title)
    );
    let mut participants: Vec<&str> = trials.iter().map(|t| t.participant.as_str()).collect();
    participants.sort_unstable();
    participants.dedup();
    let cued = trials
        .iter()
        .filter(|t| t.kind != TrialKind::Control)
        .count();
    let with_tlx = trials.iter().filter(|t| t.tlx.is_some()).count();
    h.push_str("<h2>Data</h2><ul>");
    let _ = write!(
        h,
        "<li>{} participants, {} cued trials ({} with a NASA-TLX), {} outcome rows.</li>",
        participants.len(),
        cued,
        with_tlx,
        rows.len()
    );
    for n in &meta.data_notes {
        let _ = write!(h, "<li>{}</li>", esc(n));
    }
    let _ = write!(
        h,
        "<li>gaitcue {}. Outcome definitions: <code>gaitcue_analysis::outcomes</code>; models: \
         <code>sqrt(outcome) ~ method + (1 | participant)</code> by maximum likelihood (TLX \
         untransformed), likelihood-ratio test against the model without method, per direction.</li></ul>",
        gaitcue_core::VERSION
    );

    h.push_str("<h2>Agreement with the paper</h2><ul>");
    for s in summary_points(models) {
        let _ = write!(h, "<li>{}</li>", esc(&s));
    }
    h.push_str("</ul><p>Paper values are copied from the text of ");
    let _ = write!(
        h,
        "{} (each row names its paragraph). Where the paper prints p ≪ 0.05 it is shown as such. \
         Estimates are on the model's scale (square root of the outcome, TLX raw); contrasts are \
         against the fixed approach. Note that some of the paper's intervals are not centred on their \
         estimates (e.g. target MAE UP, adaptive-exp: 0.0671 [0.0266, 0.0756]); we compare the printed \
         intervals as they are.</p>",
        esc(CITATION)
    );
    h.push_str("<h3>Method effect per outcome and direction</h3>");
    test_table(models, &mut h);
    h.push_str("<h3>Contrasts against fixed</h3>");
    contrast_table(models, &mut h);
    h.push_str("<h3>Outcomes by method (untransformed mean ± SD)</h3>");
    descriptive_table(rows, &mut h);

    h.push_str("<h2>Figures</h2>");
    for f in figures {
        let _ = writeln!(
            h,
            "<figure id=\"{}\">{}<figcaption>{} (also <code>{}.png</code>, <code>{}.svg</code>)</figcaption></figure>",
            esc(&f.name),
            strip_xml_prolog(&f.svg),
            esc(&f.caption),
            esc(&f.name),
            esc(&f.name)
        );
    }
    h.push_str("<h2>Files</h2><ul><li><code>outcomes.csv</code>: one row per participant × condition × phase (units in the column names).</li>\
        <li><code>lme.csv</code>: one row per outcome × direction × method; for <code>fixed</code> (term <code>intercept</code>) the estimate is the fixed method's mean on the model scale, for the others the difference to fixed.</li></ul>");
    h.push_str("</body></html>\n");
    h
}

fn strip_xml_prolog(svg: &str) -> &str {
    match svg.find("<svg") {
        Some(i) => &svg[i..],
        None => svg,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_headers_have_the_named_columns() {
        assert!(LME_HEADER.starts_with(
            "outcome,direction,method,lr_stat,p_value,ranef_sd,estimate,se,ci_low,ci_high"
        ));
        assert_eq!(OUTCOMES_HEADER.split(',').count(), 35);
        assert_eq!(outcomes_csv(&[]).lines().count(), 1);
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(esc("<a&b>"), "&lt;a&amp;b&gt;");
    }
}
