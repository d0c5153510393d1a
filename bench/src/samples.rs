//! The samples the latency benchmark publishes: generated beforehand by the simulator library
//! (so that its cost stays out of the measurement), mapped to bus payloads as `ssgc-sim` does
//! (sensors-sim/src/publish.rs), numbered from 0.

use bus_schema::{wrap_two_pi, AidingSample, EsgSample};
use esg_model::earth::wrap_pi;
use sensors_sim::scenario::Scenario;
use sensors_sim::sensors::{AidingReading, EsgReading, HeadingKind};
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

/// The ESG payload of a reading (as `ssgc-sim`).
pub fn esg_sample(r: &EsgReading) -> EsgSample {
    EsgSample {
        t_ns: r.t_ns,
        h1_pickoff: r.h1_pickoff.to_array(),
        case_angle_rad: wrap_two_pi(r.case_angle),
        mount_azimuth_rad: wrap_two_pi(r.mount_azimuth),
        mount_tilt_rad: r.mount_tilt,
        roll_rad: wrap_pi(r.roll),
        pitch_rad: r.pitch,
        specific_force_mps2: r.specific_force.to_array(),
        ..EsgSample::default()
    }
}

/// The aiding payload of a reading (as `ssgc-sim`).
pub fn aiding_sample(r: &AidingReading) -> AidingSample {
    let heading_flag = match r.heading_kind {
        HeadingKind::Reference => AidingSample::REF_HEADING_VALID,
        HeadingKind::Coarse => AidingSample::COARSE_HEADING_VALID,
        HeadingKind::Unavailable => 0,
    };
    AidingSample {
        t_ns: r.t_ns,
        lat_rad: r.lat,
        lon_rad: wrap_pi(r.lon),
        height_m: r.height,
        position_sigma_m: r.position_sigma_m,
        ref_heading_rad: wrap_two_pi(r.heading),
        ref_heading_sigma_rad: r.heading_sigma,
        flags: AidingSample::POSITION_VALID | heading_flag,
        ..AidingSample::default()
    }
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
