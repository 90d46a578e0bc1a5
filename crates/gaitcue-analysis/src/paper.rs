//! The paper's reported mixed-model results, copied from its Results section (Wu, Murphy, Chen, Kulić,
//! "Human-in-the-loop Auditory Cueing Strategy for Gait Modification", Section "Results"; paragraphs
//! "Target mean absolute error (MAE)", "Intermediate MAE and Decay Rate", "Percent On" and
//! "Participant Perception: NASA-Task Load Index (TLX)"). Where the paper writes p ≪ 0.05 we store
//! `None` and compare against 0.05. Estimates are on the model's scale (square root of the outcome; TLX
//! untransformed), contrasts against the fixed approach.

use crate::outcomes::{Method, Outcome};
use gaitcue_core::protocol::Direction;

/// One method's contrast against fixed as the paper reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperEffect {
    pub method: Method,
    pub estimate: f64,
    pub ci_low: f64,
    pub ci_high: f64,
    pub se: f64,
}

/// One outcome × direction as the paper reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperModel {
    pub outcome: Outcome,
    pub direction: Direction,
    pub lr_stat: f64,
    /// The p-value as printed; `None` where the paper writes "p ≪ 0.05".
    pub p_value: Option<f64>,
    /// "StdDev R.N.": SD of the random intercept.
    pub ranef_sd: f64,
    /// Per-method contrasts (empty where the paper reports none).
    pub effects: Vec<PaperEffect>,
    /// Where in the paper.
    pub source: &'static str,
}

impl PaperModel {
    /// Significant at 0.05 as the paper states it.
    pub fn significant(&self) -> bool {
        self.p_value.map(|p| p < 0.05).unwrap_or(true)
    }

    pub fn effect(&self, m: Method) -> Option<&PaperEffect> {
        self.effects.iter().find(|e| e.method == m)
    }
}

const fn e(method: Method, estimate: f64, ci_low: f64, ci_high: f64, se: f64) -> PaperEffect {
    PaperEffect {
        method,
        estimate,
        ci_low,
        ci_high,
        se,
    }
}

/// Citation of the paper used in the report.
pub const CITATION: &str =
    "Wu, Murphy, Chen, Kulić: Human-in-the-loop Auditory Cueing Strategy for \
Gait Modification, Section \"Results\"";

/// All of the paper's mixed-model results.
pub fn paper_models() -> Vec<PaperModel> {
    use Direction::{Down, Up};
    use Method::{AdaptiveCvg as Cvg, AdaptiveExp as Exp, Proportional as Prop};
    vec![
        PaperModel {
            outcome: Outcome::TargetMae,
            direction: Up,
            lr_stat: 25.8837,
            p_value: None,
            ranef_sd: 0.0164,
            effects: vec![
                e(Prop, 0.0159, -0.0147, 0.0338, 0.016),
                e(Exp, 0.0671, 0.0266, 0.0756, 0.0162),
                e(Cvg, -0.0216, -0.038, 0.0137, 0.017),
            ],
            source: "Results, \"Target mean absolute error (MAE)\", 1st paragraph",
        },
        PaperModel {
            outcome: Outcome::TargetMae,
            direction: Down,
            lr_stat: 56.3132,
            p_value: None,
            ranef_sd: 0.0276,
            effects: vec![
                e(Prop, 0.0383, 0.0135, 0.0631, 0.0127),
                e(Exp, 0.0975, 0.0724, 0.1227, 0.0129),
                e(Cvg, -0.0076, -0.0338, 0.0185, 0.0134),
            ],
            source: "Results, \"Target mean absolute error (MAE)\", 2nd paragraph",
        },
        PaperModel {
            outcome: Outcome::IntermediateMae,
            direction: Up,
            lr_stat: 5.9734,
            p_value: Some(0.1129),
            ranef_sd: 0.0115,
            effects: vec![],
            source: "Results, \"Intermediate MAE and Decay Rate\", 2nd paragraph",
        },
        PaperModel {
            outcome: Outcome::IntermediateMae,
            direction: Down,
            lr_stat: 35.9315,
            p_value: None,
            ranef_sd: 0.0235,
            effects: vec![
                e(Prop, 0.0512, 0.0302, 0.0721, 0.0107),
                e(Exp, 0.0434, 0.0217, 0.0653, 0.0111),
                e(Cvg, -0.007, -0.0285, 0.0144, 0.011),
            ],
            source: "Results, \"Intermediate MAE and Decay Rate\", 2nd paragraph",
        },
        PaperModel {
            outcome: Outcome::DecayRate,
            direction: Up,
            lr_stat: 5.3566,
            p_value: Some(0.0687),
            ranef_sd: 0.1505,
            effects: vec![],
            source: "Results, \"Intermediate MAE and Decay Rate\", 3rd paragraph",
        },
        PaperModel {
            outcome: Outcome::DecayRate,
            direction: Down,
            lr_stat: 3.8148,
            p_value: Some(0.1485),
            ranef_sd: 0.0756,
            effects: vec![],
            source: "Results, \"Intermediate MAE and Decay Rate\", 3rd paragraph",
        },
        PaperModel {
            outcome: Outcome::PercentOn,
            direction: Up,
            lr_stat: 43.2037,
            p_value: None,
            ranef_sd: 0.141,
            effects: vec![
                e(Prop, 0.1625, 0.0679, 0.257, 0.0484),
                e(Exp, 0.2507, 0.1562, 0.3453, 0.0484),
                e(Cvg, -0.0731, -0.1676, 0.0214, 0.0484),
            ],
            source: "Results, \"Percent On\", 2nd paragraph",
        },
        PaperModel {
            outcome: Outcome::PercentOn,
            direction: Down,
            lr_stat: 44.7463,
            p_value: None,
            ranef_sd: 0.1644,
            effects: vec![
                e(Prop, 0.1517, 0.0596, 0.2436, 0.0471),
                e(Exp, 0.3164, 0.2244, 0.4085, 0.0471),
                e(Cvg, 0.014, -0.0779, 0.1061, 0.0471),
            ],
            source: "Results, \"Percent On\", 3rd paragraph",
        },
        PaperModel {
            outcome: Outcome::Tlx,
            direction: Up,
            lr_stat: 1.2837,
            p_value: Some(0.5263),
            ranef_sd: 4.7480,
            effects: vec![],
            source: "Results, \"Participant Perception: NASA-Task Load Index (TLX)\"",
        },
        PaperModel {
            outcome: Outcome::Tlx,
            direction: Down,
            lr_stat: 5.0589,
            p_value: Some(0.0797),
            ranef_sd: 3.4140,
            effects: vec![],
            source: "Results, \"Participant Perception: NASA-Task Load Index (TLX)\"",
        },
    ]
}

/// The paper's model for one outcome and direction.
pub fn paper_model(outcome: Outcome, direction: Direction) -> Option<PaperModel> {
    paper_models()
        .into_iter()
        .find(|m| m.outcome == outcome && m.direction == direction)
}

#[cfg(test)]
mod tests {
    use super::*;
    use statrs::distribution::{ChiSquared, ContinuousCDF};

    /// The printed p-values are the χ² upper tails of the printed statistics with df = methods − 1,
    /// which fixes the number of levels each model had (3 for decay rate and TLX, 4 otherwise).
    #[test]
    fn printed_p_values_match_the_statistics_and_level_counts() {
        for m in paper_models() {
            let df = (m.outcome.methods().len() - 1) as f64;
            let p = ChiSquared::new(df).unwrap().sf(m.lr_stat);
            match m.p_value {
                Some(printed) => assert!((p - printed).abs() < 5e-4, "{m:?}: {p}"),
                None => assert!(p < 1e-3, "{m:?}: {p}"),
            }
        }
    }
}
