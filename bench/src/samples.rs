//! The samples the latency benchmark publishes: generated beforehand by the simulator library
//! (so that its cost stays out of the measurement), mapped to bus payloads as `ssgc-sim` does
//! (sensors-sim/src/publish.rs), numbered from 0.

use bus_schema::{AidingSample, EsgSample};
pub use sensors_sim::payloads::{aiding_sample, esg_sample};
use sensors_sim::scenario::Scenario;
use sensors_sim::simulator::Simulator;

/// One working step: the aiding (at the measurement rate) is published before the ESG sample.
#[derive(Debug, Clone, Copy)]
pub struct Step {
    pub esg: EsgSample,
    pub aiding: Option<AidingSample>,
}

/// The first `n` steps of `scenario` at `working_rate_hz`, numbered.
pub fn record(scenario: &Scenario, working_rate_hz: f64, n: u64) -> Vec<Step> {
    let mut scenario = scenario.clone();
    scenario.time.working_rate_hz = working_rate_hz;
    let hours_needed = n as f64 / working_rate_hz / 3600.0 * 1.01 + 1e-3;
    scenario.time.duration_h = scenario.time.duration_h.max(hours_needed);
    let mut aiding_seq = 0;
    Simulator::new(&scenario)
        .take(n as usize)
        .enumerate()
        .map(|(k, s)| Step {
            esg: EsgSample {
                seq: k as u64,
                ..esg_sample(&s.esg)
            },
            aiding: s.aiding.map(|a| {
                aiding_seq += 1;
                AidingSample {
                    seq: aiding_seq - 1,
                    ..aiding_sample(&a)
                }
            }),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const SCENARIO: &str = include_str!("../../scenarios/paper-fig3-correction.toml");

    #[test]
    fn recorded_steps_are_numbered_valid_and_aided_once_per_second() {
        let scenario = Scenario::from_toml_str(SCENARIO).unwrap();
        for rate in [100.0, 1000.0] {
            let steps = record(&scenario, rate, 2_500);
            assert_eq!(steps.len(), 2_500);
            for (k, s) in steps.iter().enumerate() {
                assert_eq!(s.esg.seq, k as u64);
                s.esg.validate().unwrap();
                if let Some(a) = s.aiding {
                    a.validate().unwrap();
                    assert!(a.has(AidingSample::COARSE_HEADING_VALID));
                }
            }
            let aided = steps.iter().filter(|s| s.aiding.is_some()).count();
            assert_eq!(aided, (2_500.0 / rate).ceil() as usize, "{rate}");
            let dt = steps[1].esg.t_ns - steps[0].esg.t_ns;
            assert_eq!(dt, (1e9 / rate) as u64);
        }
    }
}
