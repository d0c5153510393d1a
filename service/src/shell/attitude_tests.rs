//! Without a subscriber on `ssgc/attitude` a batch publishes only its last attitude, with the
//! heading σ the step gave: the same value a subscriber of every attitude receives last.

use bus_schema::{ports, AidingSample, AttitudeSolution, EsgSample};
use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use sensors_sim::payloads;
use sensors_sim::scenario::Scenario;
use sensors_sim::simulator::Simulator;

use crate::core::estimator::{Prior, StartMode};
use crate::files::ServiceConfig;
use crate::shell::bus::Bus;
use crate::shell::processor::{Processor, Wake, MAX_BATCH};

/// Batches of samples through a processor on a bus of its own; the attitudes received by a
/// subscriber made before (`early`) or after the last batch.
fn one_batch(tag: &str, early: bool) -> Vec<AttitudeSolution> {
    let mut config = Config::global_config().clone();
    config.global.prefix =
        FileName::new(format!("ssgcat{tag}{}_", std::process::id()).as_bytes()).expect("prefix");
    ports::init_logging();
    let node = NodeBuilder::new()
        .name(&NodeName::new("attitude-test").unwrap())
        .config(&config)
        .create::<ipc::Service>()
        .expect("node");
    let bus = Bus::on_node(node).expect("bus");
    let esg_out = ports::publisher(&ports::open::<_, EsgSample>(bus.node()).unwrap()).unwrap();
    let aiding_out =
        ports::publisher(&ports::open::<_, AidingSample>(bus.node()).unwrap()).unwrap();
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/noise-free-correction.toml"
    );
    let scenario = Scenario::load(path).unwrap();
    let mut processor = Processor::new(
        ServiceConfig::default(),
        Prior {
            coefficients: scenario.coefficients_deg_h(),
            misalignment: scenario.misalignment_rad(),
            c_enh: scenario.c_enh_deg_h(),
            ..Prior::default()
        },
        StartMode::Correction,
        std::env::temp_dir().join("unused-calibration.toml"),
        None,
    );
    let subscribe = || ports::subscriber(&bus.attitude_service).unwrap();
    let early_sub = early.then(subscribe);
    let batches = 8;
    for (k, step) in Simulator::new(&scenario)
        .take((batches * MAX_BATCH) as usize)
        .enumerate()
    {
        let k = k as u64;
        if let Some(a) = &step.aiding {
            let sample = AidingSample {
                seq: k / 100,
                ..payloads::aiding_sample(a)
            };
            aiding_out.send_copy(sample).unwrap();
        }
        let sample = EsgSample {
            seq: k,
            ..payloads::esg_sample(&step.esg)
        };
        esg_out.send_copy(sample).unwrap();
        if (k + 1).is_multiple_of(MAX_BATCH) {
            assert_eq!(processor.poll_inputs(&bus).unwrap(), MAX_BATCH);
        }
    }
    let sub = early_sub.unwrap_or_else(subscribe);
    // No sample: the housekeeping connects a late subscriber, which gets the history.
    assert_eq!(processor.cycle(&bus, Wake::default()).unwrap(), 0);
    let mut got = Vec::new();
    while let Some(a) = sub.receive().unwrap() {
        got.push(*a.payload());
    }
    got
}

#[test]
fn without_a_subscriber_the_batch_publishes_its_last_attitude_with_its_sigma() {
    let all = one_batch("a", true);
    let seqs: Vec<u64> = all.iter().map(|a| a.seq).collect();
    let last4: Vec<u64> = (8 * MAX_BATCH - 4..8 * MAX_BATCH).collect();
    assert_eq!(
        seqs, last4,
        "every attitude sent; the client's buffer keeps the latest 4"
    );
    let latest = one_batch("l", false);
    assert_eq!(latest.len(), 1, "the history: the latest attitude only");
    let (a, b) = (all.last().unwrap(), &latest[0]);
    assert_eq!(b.seq, 8 * MAX_BATCH - 1, "every attitude numbered");
    assert_eq!(a.seq, b.seq);
    assert!(
        b.heading_sigma_rad.is_finite() && b.heading_sigma_rad > 0.0,
        "{b:?}"
    );
    assert_eq!(a.heading_sigma_rad.to_bits(), b.heading_sigma_rad.to_bits());
    assert_eq!(a.heading_rad.to_bits(), b.heading_rad.to_bits());
    assert_eq!(a.flags, b.flags);
}
