//! The paper's mixed models (SPEC §7): per direction and outcome, `sqrt(outcome) ~ method + (1 |
//! participant)` by maximum likelihood (TLX untransformed), with the likelihood-ratio test against the
//! model without method, using [`crate::lme`].

use crate::lme::{likelihood_ratio_test_with_levels, LmeData, LrTest, INTERCEPT};
use crate::outcomes::{Method, Outcome, OutcomeRow};
use gaitcue_core::protocol::Direction;
use serde::Serialize;

/// One fitted model, or why it could not be fitted.
#[derive(Debug, Clone, Serialize)]
pub struct ModelResult {
    pub outcome: Outcome,
    pub direction: Direction,
    /// Method levels, reference first.
    pub methods: Vec<Method>,
    /// Levels left out of the fit because they have no observation (e.g. no silent window at all).
    pub dropped: Vec<Method>,
    pub n_obs: usize,
    pub n_participants: usize,
    pub test: Result<LrTest, String>,
}

/// One row of `lme.csv`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LmeRow {
    pub outcome: &'static str,
    pub direction: &'static str,
    pub method: &'static str,
    pub lr_stat: Option<f64>,
    pub p_value: Option<f64>,
    pub ranef_sd: Option<f64>,
    /// For the reference (`fixed`) the intercept (its mean on the model's scale); for the other methods
    /// the difference to `fixed`.
    pub estimate: Option<f64>,
    pub se: Option<f64>,
    pub ci_low: Option<f64>,
    pub ci_high: Option<f64>,
    pub df: Option<usize>,
    pub n_obs: usize,
    pub n_participants: usize,
    /// `sqrt` or `none`.
    pub transform: &'static str,
    /// `intercept` for the reference row, `contrast` otherwise.
    pub term: &'static str,
    /// Why the model is missing, if it is.
    pub note: String,
}

/// Long-format data of one outcome and direction (transformed as the model needs).
pub fn model_data(rows: &[OutcomeRow], outcome: Outcome, direction: Direction) -> LmeData {
    let methods = outcome.methods();
    let mut d = LmeData::new();
    for r in rows.iter().filter(|r| r.direction == direction) {
        if !methods.contains(&r.method) {
            continue;
        }
        if let Some(v) = outcome.value(r) {
            if !v.is_finite() {
                continue;
            }
            let y = if outcome.sqrt_transformed() {
                v.max(0.0).sqrt()
            } else {
                v
            };
            d.push(r.participant.clone(), r.method.as_str(), y);
        }
    }
    d
}

/// Fit one outcome and direction.
pub fn fit_model(rows: &[OutcomeRow], outcome: Outcome, direction: Direction) -> ModelResult {
    let data = model_data(rows, outcome, direction);
    let methods: Vec<Method> = outcome.methods().to_vec();
    let (present, dropped): (Vec<Method>, Vec<Method>) = methods
        .iter()
        .partition(|m| data.level.iter().any(|l| l == m.as_str()));
    let names: Vec<&str> = present.iter().map(|m| m.as_str()).collect();
    let mut groups: Vec<&str> = data.group.iter().map(String::as_str).collect();
    groups.sort_unstable();
    groups.dedup();
    let test = if data.is_empty() {
        Err("no data".to_string())
    } else if groups.len() < 2 {
        Err(format!(
            "needs at least 2 participants (has {})",
            groups.len()
        ))
    } else if present.first() != methods.first() {
        Err(format!(
            "the reference level {} has no observations",
            methods[0].as_str()
        ))
    } else if present.len() < 2 {
        Err("only one method has observations".to_string())
    } else {
        likelihood_ratio_test_with_levels(&data, &names).map_err(|e| e.to_string())
    };
    ModelResult {
        outcome,
        direction,
        methods,
        dropped,
        n_obs: data.len(),
        n_participants: groups.len(),
        test,
    }
}

/// Every outcome × direction, in [`Outcome::ALL`] then UP, DOWN order.
pub fn fit_all(rows: &[OutcomeRow]) -> Vec<ModelResult> {
    let mut out = Vec::new();
    for o in Outcome::ALL {
        for d in [Direction::Up, Direction::Down] {
            out.push(fit_model(rows, o, d));
        }
    }
    out
}

impl ModelResult {
    /// The rows of `lme.csv` for this model: one per method, the reference first.
    pub fn rows(&self) -> Vec<LmeRow> {
        let transform = if self.outcome.sqrt_transformed() {
            "sqrt"
        } else {
            "none"
        };
        self.methods
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let term = if i == 0 { "intercept" } else { "contrast" };
                let mut row = LmeRow {
                    outcome: self.outcome.as_str(),
                    direction: self.direction.as_str(),
                    method: m.as_str(),
                    lr_stat: None,
                    p_value: None,
                    ranef_sd: None,
                    estimate: None,
                    se: None,
                    ci_low: None,
                    ci_high: None,
                    df: None,
                    n_obs: self.n_obs,
                    n_participants: self.n_participants,
                    transform,
                    term,
                    note: String::new(),
                };
                match &self.test {
                    Ok(t) => {
                        row.lr_stat = Some(t.lr_stat);
                        row.p_value = Some(t.p_value);
                        row.ranef_sd = Some(t.ranef_sd);
                        row.df = Some(t.df);
                        let name = if i == 0 { INTERCEPT } else { m.as_str() };
                        if let Some(e) = t.full.effect(name) {
                            row.estimate = Some(e.estimate);
                            row.se = Some(e.se);
                            row.ci_low = Some(e.ci_low);
                            row.ci_high = Some(e.ci_high);
                        }
                        if self.dropped.contains(m) {
                            row.note = "no observations: left out of the model".into();
                        } else if t.full.on_boundary {
                            row.note = "random-intercept variance on the boundary (0)".into();
                        }
                    }
                    Err(e) => row.note = e.clone(),
                }
                row
            })
            .collect()
    }

    /// The contrast of `method` against fixed, if fitted.
    pub fn contrast(&self, method: Method) -> Option<&crate::lme::FixedEffect> {
        self.test.as_ref().ok()?.effect(method.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::outcomes::Phase;
    use crate::record::Strategy;

    fn row(p: &str, method: Method, mae: f64) -> OutcomeRow {
        let (strategy, phase) = match method {
            Method::Fixed => (Strategy::Fixed, Phase::All),
            Method::Proportional => (Strategy::Proportional, Phase::All),
            Method::Adaptive => (Strategy::Adaptive, Phase::All),
            Method::AdaptiveExp => (Strategy::Adaptive, Phase::Exp),
            Method::AdaptiveCvg => (Strategy::Adaptive, Phase::Cvg),
        };
        OutcomeRow {
            participant: p.into(),
            condition: format!("{}-up", strategy.as_str()),
            strategy,
            direction: Direction::Up,
            phase,
            method,
            position: 1,
            from_s: 0.0,
            to_s: 360.0,
            baseline_hz: 1.0,
            target_hz: 1.2,
            n_windows: 80,
            target_mae_hz: Some(mae),
            n_silent_windows: 0,
            intermediate_mae_hz: None,
            cue_on_s: 100.0,
            percent_on: 100.0 / 360.0,
            n_cues: 10,
            cue_minus_cadence_hz: None,
            model_error_hz: None,
            model_var_hz2: None,
            decay: None,
            tlx_sum: None,
            tlx: None,
        }
    }

    #[test]
    fn target_mae_model_uses_four_methods_on_the_sqrt_scale() {
        let mut rows = Vec::new();
        for (i, p) in ["a", "b", "c", "d", "e"].iter().enumerate() {
            let u = 0.01 * i as f64;
            rows.push(row(p, Method::Fixed, (0.2 + u).powi(2)));
            rows.push(row(
                p,
                Method::Proportional,
                (0.25 + u + 0.003 * i as f64).powi(2),
            ));
            rows.push(row(p, Method::Adaptive, 9.0)); // not a level of this model
            rows.push(row(
                p,
                Method::AdaptiveExp,
                (0.3 + u - 0.002 * i as f64).powi(2),
            ));
            rows.push(row(
                p,
                Method::AdaptiveCvg,
                (0.15 + u + 0.001 * (i % 2) as f64).powi(2),
            ));
        }
        let m = fit_model(&rows, Outcome::TargetMae, Direction::Up);
        assert_eq!(m.n_obs, 20);
        let t = m.test.as_ref().unwrap();
        assert_eq!(t.df, 3);
        let exp = m.contrast(Method::AdaptiveExp).unwrap();
        assert!((exp.estimate - 0.096).abs() < 0.01, "{exp:?}");
        let lme_rows = m.rows();
        assert_eq!(lme_rows.len(), 4);
        assert_eq!(lme_rows[0].term, "intercept");
        assert!((lme_rows[0].estimate.unwrap() - 0.22).abs() < 0.01);
        // A method without observations is left out, the others still fitted.
        let fewer: Vec<OutcomeRow> = rows
            .iter()
            .filter(|r| r.method != Method::AdaptiveCvg)
            .cloned()
            .collect();
        let m = fit_model(&fewer, Outcome::TargetMae, Direction::Up);
        assert_eq!(m.test.as_ref().unwrap().df, 2);
        assert_eq!(m.dropped, vec![Method::AdaptiveCvg]);
        assert!(m.rows()[3].estimate.is_none() && m.rows()[3].lr_stat.is_some());
        let none = fit_model(&rows, Outcome::TargetMae, Direction::Down);
        assert!(none.test.is_err() && none.rows()[2].note == "no data");
    }
}
