//! `gaitcue study`: the paper's whole protocol (SPEC §6).
//!
//! - `study simulate`: an in-silico study, every simulated participant walking the control and the six
//!   conditions in their own random order, on all cores, into the study database.
//! - `study run`: the protocol with a real person, the operator guided trial by trial, each trial a
//!   `gaitcue run` session (the live loop of `crate::live`), a raw NASA-TLX after each cued trial, and
//!   resumable: completed trials are found in the database and never run again.

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use gaitcue_analysis::insilico::{short_protocol, simulate_study, InSilicoConfig, SimulatedRun};
use gaitcue_analysis::studydb::{load_windows, meta_get, meta_set, store_simulated_run, StudyInfo};
use gaitcue_core::protocol::{condition_order, Condition, Protocol};
use gaitcue_io::db::Tlx;
use gaitcue_io::db::{Participant, StudyDb};
use gaitcue_sim::CohortDistribution;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args)]
pub struct StudyArgs {
    #[command(subcommand)]
    pub command: StudyCommand,
}

#[derive(Subcommand)]
pub enum StudyCommand {
    /// An in-silico study: simulated participants walk the whole protocol (all cores).
    Simulate(SimulateStudyArgs),
    /// The protocol with a real participant, guided trial by trial, resumable.
    Run(Box<RunStudyArgs>),
}

#[derive(Args)]
pub struct SimulateStudyArgs {
    /// Simulated participants.
    #[arg(long, default_value_t = 25)]
    pub participants: usize,
    /// Study seed: the same seed gives the same database contents.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Study database to create.
    #[arg(long)]
    pub db: PathBuf,
    /// Length of the control walk and of each trial (s; the paper: 420). Shorter trials scale the cue
    /// period (6/7 of the trial), the rest and the baseline settling alike.
    #[arg(long, default_value_t = 420.0)]
    pub trial_s: f64,
    /// Cohort the participants are drawn from.
    #[arg(long, default_value = "healthy-young", value_parser = ["healthy-young", "slower-variable"])]
    pub cohort: String,
    /// Also store every raw gyro sample (about 120 000 per trial; slower, larger file).
    #[arg(long)]
    pub store_samples: bool,
    /// Worker threads (default: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Replace the database file if it exists.
    #[arg(long)]
    pub overwrite: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Args)]
pub struct RunStudyArgs {
    /// Participant id.
    #[arg(long)]
    pub participant: String,
    /// Study database (created if missing).
    #[arg(long)]
    pub db: PathBuf,
    /// Sensor input, as for `gaitcue run`: file:REC.csv, udp://HOST:PORT, stdin, serial://..., sim[:SEED].
    #[arg(long, default_value = "sim")]
    pub input: String,
    /// Metronome output, as for `gaitcue run`: none, wav:FILE, card, card:NAME.
    #[arg(long, default_value = "none")]
    pub audio: String,
    /// Sagittal axis (as for `gaitcue run`).
    #[arg(long, default_value = "gyr_x", allow_hyphen_values = true)]
    pub axis: String,
    /// Gyro units: deg/s or rad/s.
    #[arg(long, default_value = "deg/s")]
    pub units: String,
    /// Sample rate of a stream without timestamps (Hz).
    #[arg(long)]
    pub rate: Option<f64>,
    /// Length of each trial and of the control walk (s; the paper: 420).
    #[arg(long, default_value_t = 420.0)]
    pub trial_duration: f64,
    /// Cues only in the first this many seconds of a trial (default: 6/7 of the trial, the paper's 360 of 420).
    #[arg(long)]
    pub cue_window: Option<f64>,
    /// Control windows before this many seconds are left out of the baseline (default: 30 s, at most a
    /// quarter of the control walk).
    #[arg(long)]
    pub baseline_settle_s: Option<f64>,
    /// Seed of the condition order (default: derived from the participant id). Fixed at the first run.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Pace of a simulated participant (1 = real time).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Countdown before each trial (s).
    #[arg(long, default_value_t = 5)]
    pub countdown_s: u64,
    /// Do not wait for Enter before each trial (the TLX is still asked).
    #[arg(long)]
    pub no_wait: bool,
    /// Demographics (the paper's survey), stored with the participant.
    #[arg(long)]
    pub age: Option<u32>,
    #[arg(long)]
    pub sex: Option<String>,
    #[arg(long)]
    pub height_m: Option<f64>,
    #[arg(long)]
    pub mass_kg: Option<f64>,
    #[arg(long, value_parser = ["left", "right"])]
    pub dominant_leg: Option<String>,
    /// Status display of each trial (as for `gaitcue run`): auto, lines, off.
    #[arg(long, default_value = "auto", value_parser = ["auto", "lines", "off"])]
    pub status: String,
}

pub fn run(a: StudyArgs) -> Result<()> {
    match a.command {
        StudyCommand::Simulate(s) => simulate(s),
        StudyCommand::Run(r) => run_protocol(*r),
    }
}

fn remove_db(path: &Path) -> Result<()> {
    for suffix in ["", "-wal", "-shm"] {
        let mut p = path.as_os_str().to_owned();
        p.push(suffix);
        let p = PathBuf::from(p);
        if p.exists() {
            std::fs::remove_file(&p).with_context(|| format!("cannot remove {}", p.display()))?;
        }
    }
    Ok(())
}

fn simulate(a: SimulateStudyArgs) -> Result<()> {
    if a.participants == 0 {
        bail!("--participants must be at least 1");
    }
    if !(a.trial_s.is_finite() && a.trial_s >= 20.0) {
        bail!("--trial-s {}: must be at least 20 s", a.trial_s);
    }
    if a.db.exists() {
        if !a.overwrite {
            bail!(
                "{} exists: an in-silico study writes a fresh database (use --overwrite to replace it)",
                a.db.display()
            );
        }
        remove_db(&a.db)?;
    }
    if let Some(dir) = a.db.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let cohort = match a.cohort.as_str() {
        "slower-variable" => CohortDistribution::slower_variable(),
        _ => CohortDistribution::healthy_young(),
    };
    let protocol = if (a.trial_s - 420.0).abs() < 1e-9 {
        Protocol::default()
    } else {
        short_protocol(a.trial_s)
    };
    let cfg = InSilicoConfig {
        participants: a.participants,
        seed: a.seed,
        protocol,
        cohort,
        store_samples: a.store_samples,
        threads: a.threads,
    };
    let info = StudyInfo {
        study_seed: a.seed,
        participants: a.participants,
        cohort: cfg.cohort.name.clone(),
        protocol,
    };
    let db = StudyDb::open(&a.db)?;
    meta_set(
        &db,
        "in_silico_study",
        &serde_json::json!({ "study": info, "store_samples": a.store_samples }).to_string(),
    )
    .map_err(anyhow::Error::msg)?;

    let trials = (a.participants * 7) as u64;
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::with_draw_target(
            Some(trials),
            indicatif::ProgressDrawTarget::stderr(),
        );
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} trials ({msg}) eta {eta}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    };
    bar.set_message(format!("0/{} participants stored", a.participants));
    let started = Instant::now();
    let mut stored = 0usize;
    let threads = if a.threads == 0 {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    } else {
        a.threads
    };
    let tick = bar.clone();
    let result = simulate_study(
        &cfg,
        &move || tick.inc(1),
        |run: SimulatedRun| -> Result<(), String> {
            store_simulated_run(&db, &run, &info, a.store_samples)?;
            stored += 1;
            bar.set_message(format!("{stored}/{} participants stored", a.participants));
            Ok(())
        },
    );
    bar.finish_and_clear();
    result.map_err(anyhow::Error::msg)?;
    let secs = started.elapsed().as_secs_f64();
    let summary = serde_json::json!({
        "db": a.db.display().to_string(),
        "participants": a.participants,
        "seed": a.seed,
        "trials": trials,
        "trial_s": a.trial_s,
        "cohort": cfg.cohort.name,
        "samples_stored": a.store_samples,
        "threads": threads.min(a.participants),
        "seconds": secs,
    });
    println!("{}", serde_json::to_string_pretty(&summary)?);
    eprintln!(
        "gaitcue: {} simulated participants × 7 trials in {secs:.1} s → {} (analyse with: gaitcue analyze --db {} --out DIR)",
        a.participants,
        a.db.display(),
        a.db.display()
    );
    Ok(())
}

// ---------------------------------------------------------------------------------------------------
// The live protocol.

/// The participant's protocol as fixed at the first run (stored in the database's `meta` table).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct StudyPlan {
    participant: String,
    seed: u64,
    /// Condition names in the order they are walked.
    order: Vec<String>,
}

fn plan_key(participant: &str) -> String {
    format!("study_run:{participant}")
}

fn id_seed(id: &str) -> u64 {
    // FNV-1a: a stable hash of the participant id.
    id.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

/// One completed session of the participant.
struct Done {
    session: i64,
    has_tlx: bool,
    t0_s: Option<f64>,
    baseline_hz: Option<f64>,
}

/// The latest completed session (end reason `duration`) of `participant` for `condition`.
fn completed(db: &StudyDb, participant: &str, condition: &str) -> Result<Option<Done>> {
    use rusqlite::OptionalExtension;
    let row: Option<(i64, Option<f64>, Option<f64>)> = db
        .connection()
        .query_row(
            "SELECT id, t0_s, baseline_hz FROM sessions
             WHERE participant_id = ?1 AND condition = ?2 AND end_reason = 'duration'
               AND kind IN ('control', 'trial')
             ORDER BY id DESC LIMIT 1",
            rusqlite::params![participant, condition],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
        )
        .optional()?;
    Ok(match row {
        None => None,
        Some((session, t0_s, baseline_hz)) => Some(Done {
            session,
            has_tlx: db.tlx(session)?.is_some(),
            t0_s,
            baseline_hz,
        }),
    })
}

/// Median window cadence of the control walk after `settle_s` (good windows only).
fn baseline_of(db: &StudyDb, d: &Done, settle_s: f64) -> Result<f64> {
    let t0 = d.t0_s.unwrap_or(0.0);
    let mut v: Vec<f64> = load_windows(db, d.session)
        .map_err(anyhow::Error::msg)?
        .into_iter()
        .filter(|w| w.good && w.t_s - t0 >= settle_s && w.stride_hz.is_finite())
        .map(|w| w.stride_hz)
        .collect();
    if v.is_empty() {
        bail!(
            "the control walk (session {}) has no good window after {settle_s} s: walk it again",
            d.session
        );
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    Ok(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// The operator's terminal: messages on stderr, answers from stdin.
struct Operator<R: BufRead> {
    input: R,
}

impl<R: BufRead> Operator<R> {
    fn say(&self, msg: impl AsRef<str>) {
        eprintln!("{}", msg.as_ref());
    }

    fn line(&mut self, prompt: &str) -> Result<Option<String>> {
        eprint!("{prompt}");
        let _ = std::io::stderr().flush();
        let mut s = String::new();
        if self.input.read_line(&mut s)? == 0 {
            eprintln!();
            return Ok(None);
        }
        Ok(Some(s.trim().to_string()))
    }

    fn wait_enter(&mut self, prompt: &str) -> Result<bool> {
        Ok(self.line(prompt)?.map(|s| s != "q").unwrap_or(false))
    }

    /// Ask the six raw TLX subscales (0–100); all six on one line also works.
    fn tlx(&mut self, what: &str) -> Result<Tlx> {
        self.say(format!(
            "NASA-TLX for {what}: rate each subscale 0–100 (or type all six on one line)."
        ));
        let mut v: Vec<f64> = Vec::with_capacity(6);
        while v.len() < 6 {
            let name = Tlx::SUBSCALES[v.len()];
            let Some(line) = self.line(&format!("  {name} (0–100): "))? else {
                bail!("standard input closed while asking the TLX of {what}; the trial is stored, run the same command again to give its TLX and go on");
            };
            let nums: Result<Vec<f64>, _> = line
                .split(|c: char| c == ',' || c.is_whitespace())
                .filter(|s| !s.is_empty())
                .map(str::parse::<f64>)
                .collect();
            match nums {
                Ok(n) if n.len() == 1 || (v.is_empty() && n.len() == 6) => {
                    if let Some(bad) = n
                        .iter()
                        .find(|x| !(x.is_finite() && (0.0..=100.0).contains(*x)))
                    {
                        self.say(format!("  {bad} is not within 0–100; again."));
                        continue;
                    }
                    v.extend(n);
                }
                _ => self.say("  expected one number 0–100 (or six at the first question); again."),
            }
        }
        Tlx::from_array([v[0], v[1], v[2], v[3], v[4], v[5]]).map_err(anyhow::Error::msg)
    }
}

/// Run one trial through `gaitcue run`'s live loop; returns nothing (the session is looked up after).
fn live_trial(a: &RunStudyArgs, extra: &[String]) -> Result<()> {
    #[derive(Parser)]
    struct Wrap {
        #[command(flatten)]
        run: crate::live::RunArgs,
    }
    let mut argv: Vec<String> = vec![
        "gaitcue-run".into(),
        "--input".into(),
        a.input.clone(),
        "--audio".into(),
        a.audio.clone(),
        "--axis".into(),
        a.axis.clone(),
        "--units".into(),
        a.units.clone(),
        "--db".into(),
        a.db.display().to_string(),
        "--participant".into(),
        a.participant.clone(),
        "--speed".into(),
        a.speed.to_string(),
        "--status".into(),
        a.status.clone(),
    ];
    if let Some(r) = a.rate {
        argv.extend(["--rate".into(), r.to_string()]);
    }
    argv.extend(extra.iter().cloned());
    let w = Wrap::try_parse_from(&argv).context("building the trial's `gaitcue run` options")?;
    crate::live::run(w.run)
}

fn latest_session(db: &StudyDb, participant: &str) -> Result<Option<(i64, Option<String>)>> {
    use rusqlite::OptionalExtension;
    Ok(db
        .connection()
        .query_row(
            "SELECT id, end_reason FROM sessions WHERE participant_id = ?1 ORDER BY id DESC LIMIT 1",
            [participant],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .optional()?)
}

fn countdown(op: &Operator<impl BufRead>, secs: u64) {
    for s in (1..=secs).rev() {
        op.say(format!("  starting in {s} …"));
        std::thread::sleep(std::time::Duration::from_secs(1));
    }
}

fn run_protocol(a: RunStudyArgs) -> Result<()> {
    let stdin = std::io::stdin();
    let mut op = Operator {
        input: stdin.lock(),
    };
    run_protocol_with(&a, &mut op)
}

fn run_protocol_with<R: BufRead>(a: &RunStudyArgs, op: &mut Operator<R>) -> Result<()> {
    if a.participant.trim().is_empty() {
        bail!("--participant must not be empty");
    }
    if !(a.trial_duration.is_finite() && a.trial_duration >= 10.0) {
        bail!(
            "--trial-duration {}: must be at least 10 s",
            a.trial_duration
        );
    }
    let cue_window = a.cue_window.unwrap_or(a.trial_duration * 6.0 / 7.0);
    if !(cue_window.is_finite() && (0.0..=a.trial_duration).contains(&cue_window)) {
        bail!("--cue-window {cue_window}: must be within 0..=--trial-duration");
    }
    let settle = a
        .baseline_settle_s
        .unwrap_or_else(|| 30f64.min(a.trial_duration / 4.0));
    if let Some(dir) = a.db.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let db = StudyDb::open(&a.db)?;

    // The participant and their demographics.
    let mut p = db
        .participant(&a.participant)?
        .unwrap_or_else(|| Participant {
            id: a.participant.clone(),
            ..Default::default()
        });
    let new_demo = a.age.is_some()
        || a.sex.is_some()
        || a.height_m.is_some()
        || a.mass_kg.is_some()
        || a.dominant_leg.is_some();
    p.age = a.age.or(p.age);
    p.sex = a.sex.clone().or(p.sex);
    p.height_m = a.height_m.or(p.height_m);
    p.mass_kg = a.mass_kg.or(p.mass_kg);
    p.dominant_leg = a.dominant_leg.clone().or(p.dominant_leg);
    if new_demo || db.participant(&a.participant)?.is_none() {
        db.add_participant(&p)?;
    }

    // The order of the conditions: fixed at the first run, read back on every later one.
    let key = plan_key(&a.participant);
    let plan: StudyPlan = match meta_get(&db, &key).map_err(anyhow::Error::msg)? {
        Some(text) => {
            let plan: StudyPlan = serde_json::from_str(&text).with_context(|| {
                format!("the stored protocol of {} is unreadable", a.participant)
            })?;
            if a.seed.is_some_and(|s| s != plan.seed) {
                op.say(format!(
                    "note: --seed is ignored: {}'s order was fixed at the first run (seed {})",
                    a.participant, plan.seed
                ));
            }
            plan
        }
        None => {
            let seed = a.seed.unwrap_or_else(|| id_seed(&a.participant));
            let plan = StudyPlan {
                participant: a.participant.clone(),
                seed,
                order: condition_order(seed).iter().map(Condition::name).collect(),
            };
            meta_set(&db, &key, &serde_json::to_string(&plan)?).map_err(anyhow::Error::msg)?;
            plan
        }
    };
    let conditions: Vec<Condition> = plan
        .order
        .iter()
        .map(|name| {
            gaitcue_core::protocol::all_conditions()
                .into_iter()
                .find(|c| &c.name() == name)
                .with_context(|| format!("unknown condition {name} in the stored protocol"))
        })
        .collect::<Result<_>>()?;

    // Where the participant stands.
    let mut steps: Vec<(String, Option<Done>)> = vec![(
        "control".to_string(),
        completed(&db, &a.participant, "control")?,
    )];
    for c in &conditions {
        steps.push((c.name(), completed(&db, &a.participant, &c.name())?));
    }
    op.say(format!(
        "Study protocol for participant {} in {} (trials of {} s, cues in the first {:.1} s):",
        a.participant,
        a.db.display(),
        a.trial_duration,
        cue_window
    ));
    for (i, (name, done)) in steps.iter().enumerate() {
        let state = match done {
            Some(d) if i == 0 || d.has_tlx => format!("done (session {})", d.session),
            Some(d) => format!("walked (session {}), TLX missing", d.session),
            None => "to do".into(),
        };
        op.say(format!("  {i}. {name:<18} {state}"));
    }
    if steps
        .iter()
        .enumerate()
        .all(|(i, (_, d))| d.as_ref().is_some_and(|d| i == 0 || d.has_tlx))
    {
        op.say("Every trial is done. Analyse with: gaitcue analyze --db DB --out DIR");
        return Ok(());
    }
    op.say("The paper's short training (< 1 min walking to a 1.3 beats/s metronome) is done beforehand, outside this program.");

    // 0: the control walk.
    let control = match steps[0].1.take() {
        Some(d) => d,
        None => loop {
            op.say(format!(
                "\nNext: trial 0 of 6, the CONTROL walk: {} s walking naturally, no cues.",
                a.trial_duration
            ));
            if !a.no_wait
                && !op.wait_enter("Press Enter when the participant is ready (q to stop): ")?
            {
                op.say("Stopped. Run the same command again to go on.");
                return Ok(());
            }
            countdown(op, a.countdown_s);
            live_trial(
                a,
                &[
                    "--kind".into(),
                    "control".into(),
                    "--condition".into(),
                    "control".into(),
                    "--duration".into(),
                    a.trial_duration.to_string(),
                    "--cue-window".into(),
                    "0".into(),
                ],
            )?;
            match completed(&db, &a.participant, "control")? {
                Some(d) => break d,
                None => {
                    let why = latest_session(&db, &a.participant)?
                        .and_then(|s| s.1)
                        .unwrap_or_else(|| "interrupted".into());
                    op.say(format!(
                        "The control walk did not complete ({why}); it has to be walked again."
                    ));
                    if a.no_wait || !op.wait_enter("Press Enter to walk it again (q to stop): ")? {
                        bail!("the control walk did not complete ({why}); run the same command again to redo it");
                    }
                }
            }
        },
    };
    let baseline = baseline_of(&db, &control, settle)?;
    if control
        .baseline_hz
        .is_none_or(|b| (b - baseline).abs() > 1e-12)
    {
        db.connection().execute(
            "UPDATE sessions SET baseline_hz = ?2 WHERE id = ?1",
            rusqlite::params![control.session, baseline],
        )?;
    }
    op.say(format!(
        "Baseline cadence {baseline:.4} Hz ({:.1} steps/min) from the control walk (session {}).",
        gaitcue_core::steps_per_min(baseline),
        control.session
    ));

    // 1–6: the conditions.
    for (i, c) in conditions.iter().enumerate() {
        let n = i + 1;
        let name = c.name();
        let target = baseline * c.direction.target_factor();
        let walked_now = steps[n].1.is_none();
        let done = match steps[n].1.take() {
            Some(d) => Some(d),
            None => loop {
                op.say(format!(
                    "\nNext: trial {n} of 6: {name} (operator only: the participant is blinded), target {target:.4} Hz ({:.1} steps/min), {} s with cues in the first {cue_window:.1} s.",
                    gaitcue_core::steps_per_min(target),
                    a.trial_duration
                ));
                if !a.no_wait
                    && !op.wait_enter(
                        "Rest is over? Press Enter when the participant is ready (q to stop): ",
                    )?
                {
                    op.say("Stopped. Run the same command again to go on.");
                    return Ok(());
                }
                countdown(op, a.countdown_s);
                live_trial(
                    a,
                    &[
                        "--kind".into(),
                        "trial".into(),
                        "--condition".into(),
                        name.clone(),
                        "--strategy".into(),
                        c.strategy.to_string(),
                        "--baseline-hz".into(),
                        baseline.to_string(),
                        "--direction".into(),
                        c.direction.as_str().into(),
                        "--duration".into(),
                        a.trial_duration.to_string(),
                        "--cue-window".into(),
                        cue_window.to_string(),
                        "--seed".into(),
                        (plan.seed ^ (n as u64 * 0x9E37_79B9)).to_string(),
                    ],
                )?;
                match completed(&db, &a.participant, &name)? {
                    Some(d) => break Some(d),
                    None => {
                        let why = latest_session(&db, &a.participant)?
                            .and_then(|s| s.1)
                            .unwrap_or_else(|| "interrupted".into());
                        op.say(format!("Trial {n} ({name}) did not complete ({why}); it has to be walked again."));
                        if a.no_wait
                            || !op.wait_enter("Press Enter to walk it again (q to stop): ")?
                        {
                            bail!("trial {n} ({name}) did not complete ({why}); run the same command again to redo it");
                        }
                    }
                }
            },
        };
        let Some(d) = done else { continue };
        if !d.has_tlx {
            let tlx = op.tlx(&format!("trial {n}"))?;
            db.record_tlx(d.session, &tlx)?;
            op.say(format!(
                "TLX stored (session {}, sum {:.0} of 600).",
                d.session,
                tlx.sum()
            ));
        }
        if n < 6 && walked_now {
            op.say("Rest before the next trial.");
        }
    }
    op.say(format!(
        "\nParticipant {} has completed the protocol. Analyse with: gaitcue analyze --db {} --out DIR",
        a.participant,
        a.db.display()
    ));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tlx_answers_are_read_one_per_line_or_six_on_one() {
        let mut op = Operator {
            input: std::io::Cursor::new("10 20 30 40 50 60\n101\n5\n6\nx\n7\n8\n9\n10\n"),
        };
        let t = op.tlx("a").unwrap();
        assert_eq!(t.to_array(), [10.0, 20.0, 30.0, 40.0, 50.0, 60.0]);
        let t = op.tlx("b").unwrap();
        assert_eq!(t.to_array(), [5.0, 6.0, 7.0, 8.0, 9.0, 10.0]);
        assert!(op.tlx("c").is_err());
    }

    #[test]
    fn the_order_seed_is_stable() {
        assert_eq!(id_seed("P01"), id_seed("P01"));
        assert_ne!(id_seed("P01"), id_seed("P02"));
    }
}
