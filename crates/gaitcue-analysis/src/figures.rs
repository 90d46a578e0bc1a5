//! Figures like the paper's (SPEC §7), drawn with plotters once per backend: an SVG (embedded inline in
//! the report) and a PNG. Text is laid out with the DejaVu Sans font compiled into the binary (the
//! `dejavu` crate), so no system font is needed.

use crate::outcomes::{
    cue_minus_cadence, decay_after_last_cue, exploration_s, model_by_window, Method, Outcome,
    OutcomeRow,
};
use crate::record::{sounded_beat_times, Strategy, TrialKind, TrialRecord};
use gaitcue_core::protocol::Direction;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

type DrawResult = Result<(), Box<dyn std::error::Error>>;

/// A figure that can draw itself on any plotters backend.
pub trait Figure {
    /// File stem, e.g. `sample_session`.
    fn name(&self) -> String;
    /// Caption shown in the report.
    fn caption(&self) -> String;
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static;
}

/// A rendered figure: the SVG text and where its files went.
#[derive(Debug, Clone)]
pub struct Rendered {
    pub name: String,
    pub caption: String,
    pub svg: String,
}

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        for style in [FontStyle::Normal, FontStyle::Bold] {
            let bytes = match style {
                FontStyle::Bold => dejavu::sans::bold(),
                _ => dejavu::sans::regular(),
            };
            // The bundled font is valid; a failure would only lose text, not the figure.
            let _ = plotters::style::register_font("sans-serif", style, bytes);
        }
    });
}

/// Draw `fig` as `dir/NAME.svg` and `dir/NAME.png` and return the SVG text.
pub fn render<F: Figure>(fig: &F, dir: &Path) -> Result<Rendered, String> {
    register_font();
    let name = fig.name();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, fig.size()).into_drawing_area();
        fig.draw(&root).map_err(|e| format!("{name}.svg: {e}"))?;
        root.present().map_err(|e| format!("{name}.svg: {e}"))?;
    }
    std::fs::write(dir.join(format!("{name}.svg")), &svg)
        .map_err(|e| format!("{name}.svg: {e}"))?;
    let png = dir.join(format!("{name}.png"));
    {
        let root = BitMapBackend::new(&png, fig.size()).into_drawing_area();
        fig.draw(&root).map_err(|e| format!("{name}.png: {e}"))?;
        root.present().map_err(|e| format!("{name}.png: {e}"))?;
    }
    Ok(Rendered {
        name,
        caption: fig.caption(),
        svg,
    })
}

/// Colour of a method in every figure.
pub fn method_color(m: Method) -> RGBColor {
    match m {
        Method::Fixed => RGBColor(31, 119, 180),
        Method::Proportional => RGBColor(255, 127, 14),
        Method::Adaptive => RGBColor(23, 150, 120),
        Method::AdaptiveExp => RGBColor(148, 103, 189),
        Method::AdaptiveCvg => RGBColor(44, 160, 44),
    }
}

fn dir_title(d: Direction) -> &'static str {
    match d {
        Direction::Up => "UP (target 1.2 × baseline)",
        Direction::Down => "DOWN (target 0.8 × baseline)",
    }
}

/// Tukey box-plot statistics: quartiles and whiskers at the most extreme data within 1.5 IQR.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxStats {
    pub n: usize,
    pub lo_whisker: f64,
    pub q1: f64,
    pub median: f64,
    pub q3: f64,
    pub hi_whisker: f64,
}

fn quantile_sorted(v: &[f64], q: f64) -> f64 {
    let pos = q * (v.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos - pos.floor());
    if i + 1 < v.len() {
        v[i] * (1.0 - f) + v[i + 1] * f
    } else {
        v[i]
    }
}

impl BoxStats {
    pub fn of(values: &[f64]) -> Option<Self> {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(|a, b| a.total_cmp(b));
        let (q1, median, q3) = (
            quantile_sorted(&v, 0.25),
            quantile_sorted(&v, 0.5),
            quantile_sorted(&v, 0.75),
        );
        let iqr = q3 - q1;
        let lo = v
            .iter()
            .copied()
            .find(|&x| x >= q1 - 1.5 * iqr)
            .unwrap_or(q1);
        let hi = v
            .iter()
            .rev()
            .copied()
            .find(|&x| x <= q3 + 1.5 * iqr)
            .unwrap_or(q3);
        Some(BoxStats {
            n: v.len(),
            lo_whisker: lo,
            q1,
            median,
            q3,
            hi_whisker: hi,
        })
    }
}

fn padded_range(values: impl Iterator<Item = f64>, floor_zero: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if floor_zero {
        lo = lo.min(0.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-6);
    let lo = if floor_zero && lo >= 0.0 {
        0.0
    } else {
        lo - pad
    };
    (lo, hi + pad)
}

/// Most points drawn over a box before only its outliers are.
const MAX_POINTS: usize = 150;

/// Deterministic jitter in [−0.5, 0.5) for point `i`.
fn jitter(i: usize) -> f64 {
    ((i as f64 * 0.618_033_988_749_895).fract()) - 0.5
}

/// Grouped values for a box plot panel: one box per method.
/// UP (left) and DOWN (right) box panels on one shared value axis.
fn draw_up_down_boxes<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    up: &[(Method, Vec<f64>)],
    down: &[(Method, Vec<f64>)],
    y_label: &str,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let range = padded_range(
        up.iter().chain(down).flat_map(|g| g.1.iter().copied()),
        true,
    );
    let panels = root.split_evenly((1, 2));
    draw_box_panel(&panels[0], dir_title(Direction::Up), y_label, up, range)?;
    draw_box_panel(&panels[1], dir_title(Direction::Down), y_label, down, range)?;
    Ok(())
}

fn draw_box_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    y_label: &str,
    groups: &[(Method, Vec<f64>)],
    y_range: (f64, f64),
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let n = groups.len().max(1);
    let names: Vec<&'static str> = groups.iter().map(|g| g.0.as_str()).collect();
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), y_range.0..y_range.1)?;
    let fmt = |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
            names[i as usize].to_string()
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(2 * n + 1)
        .x_label_formatter(&fmt)
        .y_desc(y_label)
        .label_style(("sans-serif", 13))
        .light_line_style(RGBColor(238, 238, 238))
        .draw()?;
    for (i, (m, vals)) in groups.iter().enumerate() {
        let x = i as f64;
        let color = method_color(*m);
        let Some(b) = BoxStats::of(vals) else {
            continue;
        };
        let w = 0.3;
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x - w, b.q1), (x + w, b.q3)],
            color.mix(0.25).filled(),
        )))?;
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x - w, b.q1), (x + w, b.q3)],
            color.stroke_width(2),
        )))?;
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(x - w, b.median), (x + w, b.median)],
            BLACK.stroke_width(2),
        )))?;
        for (a, c) in [(b.lo_whisker, b.q1), (b.q3, b.hi_whisker)] {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(x, a), (x, c)],
                color.stroke_width(1),
            )))?;
        }
        for y in [b.lo_whisker, b.hi_whisker] {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(x - w / 2.0, y), (x + w / 2.0, y)],
                color.stroke_width(1),
            )))?;
        }
        // Every point while there are few (participants); only the outliers when there are many (cues).
        let many = b.n > MAX_POINTS;
        chart.draw_series(
            vals.iter()
                .filter(|v| v.is_finite())
                .filter(|&&v| !many || v < b.lo_whisker || v > b.hi_whisker)
                .enumerate()
                .map(|(j, &v)| {
                    Circle::new((x + 0.45 * w * jitter(j), v), 2, BLACK.mix(0.45).filled())
                }),
        )?;
    }
    Ok(())
}

/// Box plots of one outcome by method, UP and DOWN side by side.
pub struct OutcomeBoxes<'a> {
    pub outcome: Outcome,
    pub rows: &'a [OutcomeRow],
}

impl OutcomeBoxes<'_> {
    fn groups(&self, d: Direction) -> Vec<(Method, Vec<f64>)> {
        self.outcome
            .methods()
            .iter()
            .map(|&m| {
                let v = self
                    .rows
                    .iter()
                    .filter(|r| r.direction == d && r.method == m)
                    .filter_map(|r| self.outcome.value(r))
                    .collect();
                (m, v)
            })
            .collect()
    }
}

impl Figure for OutcomeBoxes<'_> {
    fn name(&self) -> String {
        format!("box_{}", self.outcome.as_str())
    }
    fn caption(&self) -> String {
        format!(
            "{} by method, UP (left) and DOWN (right); untransformed values, one point per participant{}.",
            self.outcome.label(),
            if self.outcome.trial_level() {
                " and trial"
            } else {
                " and phase"
            }
        )
    }
    fn size(&self) -> (u32, u32) {
        (1000, 420)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        draw_up_down_boxes(
            root,
            &self.groups(Direction::Up),
            &self.groups(Direction::Down),
            self.outcome.label(),
        )
    }
}

/// |cue − cadence| of every cue, by method and direction.
pub struct CueDifference<'a> {
    pub trials: &'a [TrialRecord],
}

impl CueDifference<'_> {
    fn groups(&self, d: Direction) -> Vec<(Method, Vec<f64>)> {
        let methods = [
            Method::Fixed,
            Method::Proportional,
            Method::AdaptiveExp,
            Method::AdaptiveCvg,
        ];
        let mut out: Vec<(Method, Vec<f64>)> = methods.iter().map(|&m| (m, Vec::new())).collect();
        for t in self.trials.iter().filter(|t| t.kind.direction() == Some(d)) {
            for (m, v) in cue_minus_cadence(t) {
                if let Some(g) = out.iter_mut().find(|g| g.0 == m) {
                    g.1.push(v);
                }
            }
        }
        out
    }
}

impl Figure for CueDifference<'_> {
    fn name(&self) -> String {
        "cue_minus_cadence".into()
    }
    fn caption(&self) -> String {
        "|cue − current cadence| of every cue played (stride Hz), by method, UP (left) and DOWN \
         (right): how far from the walker's current state each strategy cues."
            .into()
    }
    fn size(&self) -> (u32, u32) {
        (1000, 420)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        draw_up_down_boxes(
            root,
            &self.groups(Direction::Up),
            &self.groups(Direction::Down),
            "|cue − cadence| (Hz)",
        )
    }
}

/// GP one-step prediction error and predictive variance by window, averaged over the adaptive trials.
pub struct ModelByWindow<'a> {
    pub trials: &'a [TrialRecord],
}

/// One point of the model curve: (window number from 1, mean |error| (Hz), mean variance (Hz²), trials).
pub type ModelPoint = (usize, f64, f64, usize);

/// Per window position: (mean |error|, mean variance, trials contributing) and the mean window position
/// at the end of exploration.
pub fn model_curve(trials: &[TrialRecord]) -> (Vec<ModelPoint>, Option<f64>) {
    let mut acc: Vec<(f64, f64, usize)> = Vec::new();
    let mut exp_idx = Vec::new();
    for t in trials
        .iter()
        .filter(|t| t.kind.strategy() == Some(Strategy::Adaptive))
    {
        let series = model_by_window(t);
        let exp_s = exploration_s(&t.plan);
        if let Some(last_exp) = series.iter().rposition(|p| p.1 < exp_s) {
            exp_idx.push(last_exp as f64 + 0.5);
        }
        for (i, _, e, v) in series {
            if acc.len() <= i {
                acc.resize(i + 1, (0.0, 0.0, 0));
            }
            acc[i].0 += e;
            acc[i].1 += v;
            acc[i].2 += 1;
        }
    }
    // Leave out the last windows only a few long trials reach: their mean is noise.
    let most = acc.iter().map(|a| a.2).max().unwrap_or(0);
    let curve = acc
        .into_iter()
        .enumerate()
        .filter(|(_, a)| a.2 > 0 && 4 * a.2 >= most)
        .map(|(i, a)| (i + 1, a.0 / a.2 as f64, a.1 / a.2 as f64, a.2))
        .collect();
    let exp =
        (!exp_idx.is_empty()).then(|| exp_idx.iter().sum::<f64>() / exp_idx.len() as f64 + 1.0);
    (curve, exp)
}

impl Figure for ModelByWindow<'_> {
    fn name(&self) -> String {
        "model_error".into()
    }
    fn caption(&self) -> String {
        "Response-model (GP) one-step prediction error |ŷ − f| (top) and predictive variance (bottom) \
         by window, averaged over every adaptive trial (UP and DOWN). The dashed line marks the mean \
         window at which the 70 s exploration phase ends."
            .into()
    }
    fn size(&self) -> (u32, u32) {
        (1000, 600)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let (curve, exp) = model_curve(self.trials);
        let panels = root.split_evenly((2, 1));
        let n = curve.last().map(|c| c.0).unwrap_or(1) as f64;
        for (k, (title, y_label)) in [
            ("Prediction error", "mean |ŷ − f| (Hz)"),
            ("Predictive variance", "mean variance (Hz²)"),
        ]
        .iter()
        .enumerate()
        {
            let ys: Vec<(f64, f64)> = curve
                .iter()
                .map(|c| (c.0 as f64, if k == 0 { c.1 } else { c.2 }))
                .collect();
            let range = padded_range(ys.iter().map(|p| p.1), true);
            let mut chart = ChartBuilder::on(&panels[k])
                .caption(*title, ("sans-serif", 18))
                .margin(8)
                .x_label_area_size(36)
                .y_label_area_size(80)
                .build_cartesian_2d(0.0..n + 1.0, range.0..range.1)?;
            chart
                .configure_mesh()
                .x_desc("window index k (every 4 strides)")
                .y_desc(*y_label)
                .x_label_formatter(&|x| format!("{x:.0}"))
                .label_style(("sans-serif", 13))
                .light_line_style(RGBColor(238, 238, 238))
                .draw()?;
            let color = method_color(Method::Adaptive);
            chart.draw_series(LineSeries::new(ys.iter().copied(), color.stroke_width(2)))?;
            chart.draw_series(ys.iter().map(|&p| Circle::new(p, 2, color.filled())))?;
            if let Some(x) = exp {
                chart.draw_series(DashedLineSeries::new(
                    vec![(x, range.0), (x, range.1)],
                    6,
                    4,
                    BLACK.stroke_width(1),
                ))?;
            }
        }
        Ok(())
    }
}

/// One participant's six cued trials: cadence, target, band, beats (at their cue frequency) and the
/// decay fit after the last cue.
pub struct SampleSession<'a> {
    pub participant: &'a str,
    pub trials: &'a [TrialRecord],
}

impl Figure for SampleSession<'_> {
    fn name(&self) -> String {
        "sample_session".into()
    }
    fn caption(&self) -> String {
        format!(
            "Sample session of participant {}: window cadence (blue), target (red) and its ±1 % band \
             (pink), every beat played drawn at its cue frequency (orange dots), the silent last minute \
             (grey), the end of the adaptive exploration phase at 70 s (dashed) and the exponential fit \
             of the decay after the last cue (green). Rows: fixed, proportional, adaptive; columns: UP, DOWN.",
            self.participant
        )
    }
    fn size(&self) -> (u32, u32) {
        (1200, 1000)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let panels = root.split_evenly((3, 2));
        for (row, strategy) in Strategy::ALL.iter().enumerate() {
            for (col, direction) in [Direction::Up, Direction::Down].iter().enumerate() {
                let area = &panels[row * 2 + col];
                let kind = TrialKind::Cued {
                    strategy: *strategy,
                    direction: *direction,
                };
                let Some(t) = self
                    .trials
                    .iter()
                    .find(|t| t.participant == self.participant && t.kind == kind)
                else {
                    continue;
                };
                draw_session_panel(area, t)?;
            }
        }
        Ok(())
    }
}

fn draw_session_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    t: &TrialRecord,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let beats = sounded_beat_times(&t.trains, t.cue_end_s());
    let wins: Vec<(f64, f64)> = t
        .windows
        .iter()
        .filter(|w| w.good)
        .map(|w| (w.t_s - t.t0_s, w.stride_hz))
        .collect();
    let band = t.band_fraction * t.target_hz;
    let range = padded_range(
        wins.iter()
            .map(|p| p.1)
            .chain(beats.iter().map(|b| b.1))
            .chain([t.target_hz + band, t.target_hz - band, t.baseline_hz]),
        false,
    );
    let dur = t.plan.duration_s;
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("{} (trial {})", t.kind.name(), t.position),
            ("sans-serif", 16),
        )
        .margin(6)
        .x_label_area_size(30)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..dur, range.0..range.1)?;
    chart
        .configure_mesh()
        .x_desc("trial time (s)")
        .y_desc("stride Hz")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .label_style(("sans-serif", 12))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()?;
    chart.draw_series(std::iter::once(Rectangle::new(
        [(t.plan.cue_until_s, range.0), (dur, range.1)],
        RGBColor(220, 220, 220).mix(0.5).filled(),
    )))?;
    chart.draw_series(std::iter::once(Rectangle::new(
        [(0.0, t.target_hz - band), (dur, t.target_hz + band)],
        RGBColor(255, 150, 150).mix(0.35).filled(),
    )))?;
    chart.draw_series(LineSeries::new(
        vec![(0.0, t.target_hz), (dur, t.target_hz)],
        RED.stroke_width(1),
    ))?;
    if t.kind.strategy() == Some(Strategy::Adaptive) {
        chart.draw_series(DashedLineSeries::new(
            vec![
                (exploration_s(&t.plan), range.0),
                (exploration_s(&t.plan), range.1),
            ],
            5,
            4,
            BLACK.stroke_width(1),
        ))?;
    }
    let orange = RGBColor(255, 127, 14);
    chart.draw_series(
        beats
            .iter()
            .map(|&(bt, c)| Circle::new((bt - t.t0_s, c), 2, orange.filled())),
    )?;
    chart.draw_series(LineSeries::new(wins.iter().copied(), BLUE.stroke_width(2)))?;
    if let Some(d) = decay_after_last_cue(t) {
        // From the first fitted window on, inside the panel.
        let a = d.from_t_s - t.t0_s;
        let first = wins.iter().map(|p| p.0).find(|&x| x > a).unwrap_or(a);
        let pts: Vec<(f64, f64)> = (0..=100)
            .map(|i| {
                let x = first + (dur - first) * i as f64 / 100.0;
                (x, d.eval(x - a).clamp(range.0, range.1))
            })
            .collect();
        chart.draw_series(LineSeries::new(pts, RGBColor(0, 140, 0).stroke_width(2)))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_stats_use_tukey_whiskers() {
        let v = [1.0, 2.0, 3.0, 4.0, 100.0];
        let b = BoxStats::of(&v).unwrap();
        assert_eq!((b.q1, b.median, b.q3), (2.0, 3.0, 4.0));
        assert_eq!((b.lo_whisker, b.hi_whisker), (1.0, 4.0));
        assert!(BoxStats::of(&[]).is_none());
    }
}
