//! Compare cue strategies on the same simulated cohort: every participant walks a control walk, then
//! one trial per strategy and direction (fresh model each), with rests between them.
//!
//! `cargo run --release -p gaitcue-sim --example compare_strategies -- [PARTICIPANTS] [SEED]`

use gaitcue_core::beats::cue_on_time_s;
use gaitcue_core::protocol::{Direction, Protocol};
use gaitcue_core::{ControllerConfig, StrategyKind};
use gaitcue_sim::protocol::{control_walk, simulate_trial};
use gaitcue_sim::{CohortDistribution, SimulatedParticipant};
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::cell::RefCell;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(25);
    let seed: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let strategies = ["fixed", "proportional", "adaptive", "adaptive-plus"];
    let protocol = Protocol::default();
    // [strategy][direction] → (sum mae, sum mae_cvg, sum percent on, count)
    let mut acc = vec![[(0.0, 0.0, 0.0, 0u32); 2]; strategies.len()];
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for p in 0..n {
        let traits =
            CohortDistribution::default().draw(&mut ChaCha8Rng::seed_from_u64(rng.next_u64()));
        let person_seed = rng.next_u64();
        for (si, s) in strategies.iter().enumerate() {
            for (di, d) in [Direction::Up, Direction::Down].iter().enumerate() {
                // The same person, the same noise, for every condition.
                let person = RefCell::new(SimulatedParticipant::new(traits, person_seed).unwrap());
                let kind = StrategyKind::from_name(s, person_seed ^ 0x5eed).unwrap();
                let template = ControllerConfig::paper(kind, 1.0, 1.0);
                let (_, baseline) = control_walk(&person, &protocol, template).unwrap();
                person.borrow_mut().rest(protocol.rest_s).unwrap();
                let cfg = ControllerConfig {
                    target_hz: baseline * d.target_factor(),
                    baseline_hz: baseline,
                    ..template
                };
                let tr = simulate_trial(&person, cfg, protocol.trial).unwrap();
                let t0 = tr.log.t0_s;
                let errs = |a: f64, b: f64| {
                    let v: Vec<f64> = tr
                        .log
                        .windows
                        .iter()
                        .filter(|w| {
                            w.window.is_good() && w.window.t_s - t0 >= a && w.window.t_s - t0 < b
                        })
                        .map(|w| (w.window.stride_hz - w.target_hz).abs())
                        .collect();
                    v.iter().sum::<f64>() / v.len().max(1) as f64
                };
                let on = 100.0 * cue_on_time_s(&tr.log.trains, t0 + 360.0) / 360.0;
                let a = &mut acc[si][di];
                a.0 += errs(0.0, 360.0);
                a.1 += errs(70.0, 360.0);
                a.2 += on;
                a.3 += 1;
            }
        }
        eprint!("\r{}/{n} participants", p + 1);
    }
    eprintln!();
    println!("strategy        dir   target_MAE_Hz  converged_MAE_Hz  percent_on");
    for (si, s) in strategies.iter().enumerate() {
        for (di, d) in ["up", "down"].iter().enumerate() {
            let a = acc[si][di];
            let k = a.3 as f64;
            println!(
                "{s:<15} {d:<5} {:>13.4}  {:>16.4}  {:>10.1}",
                a.0 / k,
                a.1 / k,
                a.2 / k
            );
        }
    }
}
