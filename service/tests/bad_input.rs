//! Bad input, property-tested: random and adversarial ESG and aiding samples (NaN, ±inf,
//! subnormals, huge values, non-unit vectors, duplicated or backwards `seq`/`t_ns`, gaps,
//! latitude > 90°, reference headings out of range, unknown flag bits) go through the
//! service's `Pipeline` as the shell gives them from the bus: `validate`, the ESG time base,
//! the aiding sequence and queue, the conversions and the core. Nothing panics, every reject
//! is counted by its reason (tried = accepted + Σ rejected), and, in the core part, the
//! estimate stays finite and P positive definite after every step.
//!
//! Sizes: 1000 cases × 1000 ESG steps (10⁶ ESG samples, plus their aiding and the injected
//! copies) counted; 100 cases × 2000 steps (2·10⁵ ESG steps, of which ≥ 10⁵ pass validation
//! and reach the core) with the core checked after every step.
//! The base samples are a valid run of the simulator; each step may be mutated.

mod common;

use std::cell::RefCell;
use std::f64::consts::{FRAC_PI_2, TAU};

use bus_schema::{AidingSample, AttitudeSolution, EsgSample, RejectReason};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use sensors_sim::payloads::{aiding_sample, esg_sample};
use sensors_sim::scenario::Scenario;
use ssgc_service::core::estimator::{Mode, StartMode, StepError};
use ssgc_service::files::ServiceConfig;
use ssgc_service::pipeline::{Pipeline, Sink, Stepped};

/// A value that breaks things.
fn nasty() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(5e-324),
        Just(-f64::MIN_POSITIVE / 3.0),
        Just(1e300),
        Just(-1e300),
        Just(0.0),
        Just(-0.0),
        any::<f64>(),
        -10.0..10.0f64,
        (FRAC_PI_2 + 1e-6)..20.0f64,
    ]
}

/// What happens to one step of the base run.
#[derive(Debug, Clone)]
enum Mutation {
    /// Sent as is.
    None,
    /// One field of the ESG sample replaced (index into the 11 numbers).
    EsgField(usize, f64),
    /// The pickoff vector scaled (non-unit).
    PickoffScale(f64),
    /// ESG flags with other bits.
    EsgFlags(u32),
    /// One field of the aiding replaced (index into the 6 numbers).
    AidingField(usize, f64),
    /// Aiding flags replaced (unknown, contradictory, or none).
    AidingFlags(u32),
    /// Latitude beyond ±90° (rad).
    Latitude(f64),
    /// Reference heading out of [0, 2π) (rad).
    RefHeading(f64),
    /// The ESG sample sent twice.
    Duplicate,
    /// After it, an old sample again (seq and t_ns `k` steps back).
    Backwards(u64),
    /// Before the next one, a copy with the next seq and the same t_ns.
    TimeRepeated,
    /// The next `k` steps lost.
    Gap(usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        8 => Just(Mutation::None),
        3 => (0..11usize, nasty()).prop_map(|(i, v)| Mutation::EsgField(i, v)),
        1 => prop_oneof![Just(0.0), Just(0.999), Just(1.001), Just(1e10), nasty()]
            .prop_map(Mutation::PickoffScale),
        1 => any::<u32>().prop_map(Mutation::EsgFlags),
        2 => (0..6usize, nasty()).prop_map(|(i, v)| Mutation::AidingField(i, v)),
        1 => any::<u32>().prop_map(Mutation::AidingFlags),
        1 => prop_oneof![(FRAC_PI_2 + 1e-6)..4.0f64, -4.0..-(FRAC_PI_2 + 1e-6)].prop_map(Mutation::Latitude),
        1 => prop_oneof![(TAU + 1e-6)..100.0f64, -100.0..-1e-9f64, nasty()].prop_map(Mutation::RefHeading),
        1 => Just(Mutation::Duplicate),
        1 => (1..50u64).prop_map(Mutation::Backwards),
        1 => Just(Mutation::TimeRepeated),
        1 => (1..30usize).prop_map(Mutation::Gap),
    ]
}

/// The base run: every step's ESG sample and, at measurement steps, its aiding.
fn base_run(steps: usize) -> Vec<(EsgSample, Option<AidingSample>)> {
    let sc = common::load("paper-fig3-calibration.toml");
    common::simulator(&sc)
        .take(steps)
        .enumerate()
        .map(|(i, s)| {
            let mut e = esg_sample(&s.esg);
            e.seq = i as u64;
            let a = s.aiding.as_ref().map(|a| {
                let mut a = aiding_sample(a);
                a.seq = i as u64;
                a
            });
            (e, a)
        })
        .collect()
}

/// Counts of a run.
#[derive(Debug, Default, Clone)]
struct Totals {
    tried: u64,
    accepted: u64,
    rejected: [u64; RejectReason::COUNT],
    core_steps: u64,
    core_headings: u64,
    core_initialising: u64,
    core_no_triad: u64,
    pd_checks: u64,
}

impl Totals {
    fn add(&mut self, o: &Totals) {
        self.tried += o.tried;
        self.accepted += o.accepted;
        for (a, b) in self.rejected.iter_mut().zip(o.rejected) {
            *a += b;
        }
        self.core_steps += o.core_steps;
        self.core_headings += o.core_headings;
        self.core_initialising += o.core_initialising;
        self.core_no_triad += o.core_no_triad;
        self.pd_checks += o.pd_checks;
    }
}

/// The service's pipeline, with what it gave counted (and, with `check_core`, the core checked
/// after every step).
struct Fed {
    pipeline: Pipeline,
    sink: Checks,
    tried: u64,
}

/// Counts the steps by outcome; checks the estimate and P.
struct Checks {
    check_core: bool,
    t: Totals,
}

impl Sink for Checks {
    type Error = TestCaseError;

    fn attitude(&mut self, a: &AttitudeSolution) -> Result<(), TestCaseError> {
        prop_assert!(a.validate().is_ok(), "{a:?}");
        Ok(())
    }

    fn stepped(&mut self, step: &Stepped<'_>) -> Result<(), TestCaseError> {
        self.t.core_steps += 1;
        match step.result {
            Ok(_) => {
                self.t.core_headings += 1;
                let out = step.output().expect("a heading");
                prop_assert!(
                    out.heading.is_finite() && out.heading_sigma.is_finite(),
                    "{out:?}"
                );
            }
            // Counted by the pipeline as a time-backwards reject.
            Err(StepError::TimeNotIncreasing { .. }) => self.t.core_steps -= 1,
            Err(StepError::Initialising) => self.t.core_initialising += 1,
            Err(StepError::Triad(_)) => self.t.core_no_triad += 1,
        }
        if !self.check_core {
            return Ok(());
        }
        let est = step.estimator;
        let snap = est.snapshot();
        let values = snap
            .spin_axis
            .iter()
            .chain(&snap.coefficients)
            .chain(&snap.misalignment);
        prop_assert!(values.chain(&snap.c_enh).all(|v| v.is_finite()), "{snap:?}");
        if est.mode() == Mode::Init {
            return Ok(()); // P is formed when INIT ends
        }
        prop_assert!(
            est.covariance().is_positive_definite(),
            "P lost positive definiteness at t_ns {}: P diagonal {:?}, {:?}",
            step.t_ns,
            est.covariance().matrix().diagonal().as_slice(),
            est.counters()
        );
        self.t.pd_checks += 1;
        Ok(())
    }
}

impl Fed {
    fn new(sc: &Scenario, check_core: bool) -> Fed {
        let mut config = ServiceConfig::default();
        config.noise.pickoff_noise_arcsec = sc.esg.pickoff_noise_arcsec;
        config.noise.roll_pitch_noise_arcsec = sc.imu.roll_pitch_noise_arcsec;
        let pipeline = Pipeline::new(config, common::prior(sc), StartMode::Calibration, 0);
        Fed {
            pipeline,
            sink: Checks {
                check_core,
                t: Totals::default(),
            },
            tried: 0,
        }
    }

    fn aiding(&mut self, s: &AidingSample) {
        self.tried += 1;
        let _ = self.pipeline.aiding(s, 1, s.t_ns);
    }

    fn esg(&mut self, s: &EsgSample) -> Result<(), TestCaseError> {
        self.tried += 1;
        let _ = self.pipeline.esg(s, 1, s.t_ns, &mut self.sink)?;
        Ok(())
    }

    /// The totals, accepted and rejected as the pipeline counted them.
    fn totals(&self) -> Totals {
        let c = self.pipeline.counters();
        Totals {
            tried: self.tried,
            accepted: c.esg_processed + c.aiding_processed,
            rejected: c.rejected,
            ..self.sink.t.clone()
        }
    }
}

fn set_esg_field(e: &mut EsgSample, i: usize, v: f64) {
    match i {
        0..=2 => e.h1_pickoff[i] = v,
        3 => e.case_angle_rad = v,
        4 => e.mount_azimuth_rad = v,
        5 => e.mount_tilt_rad = v,
        6 => e.roll_rad = v,
        7 => e.pitch_rad = v,
        _ => e.specific_force_mps2[i - 8] = v,
    }
}

fn set_aiding_field(a: &mut AidingSample, i: usize, v: f64) {
    match i {
        0 => a.lat_rad = v,
        1 => a.lon_rad = v,
        2 => a.height_m = v,
        3 => a.position_sigma_m = v,
        4 => a.ref_heading_rad = v,
        _ => a.ref_heading_sigma_rad = v,
    }
}

/// Runs the base samples with `muts` (one per step) through `p`.
fn drive(
    p: &mut Fed,
    base: &[(EsgSample, Option<AidingSample>)],
    muts: &[Mutation],
) -> Result<(), TestCaseError> {
    let mut i = 0;
    for m in muts {
        let Some(&(mut e, mut a)) = base.get(i) else {
            break;
        };
        i += 1;
        // At measurement steps the aiding carries the aiding mutations, else the ESG.
        let a_mut = a.as_mut();
        match (m, a_mut) {
            (Mutation::EsgField(f, v), _) => set_esg_field(&mut e, *f, *v),
            (Mutation::PickoffScale(k), _) => e.h1_pickoff.iter_mut().for_each(|c| *c *= k),
            (Mutation::EsgFlags(f), _) => e.flags = *f,
            (Mutation::AidingField(f, v), Some(a)) => set_aiding_field(a, *f, *v),
            (Mutation::AidingFlags(f), Some(a)) => a.flags = *f,
            (Mutation::Latitude(lat), Some(a)) => a.lat_rad = *lat,
            (Mutation::RefHeading(h), Some(a)) => a.ref_heading_rad = *h,
            (Mutation::Gap(k), _) => i += k,
            _ => {}
        }
        if let Some(a) = &a {
            p.aiding(a);
        }
        p.esg(&e)?;
        match m {
            Mutation::Duplicate => p.esg(&e)?,
            Mutation::Backwards(k) => {
                if let Some(&(old, _)) = base.get(i.saturating_sub(1 + *k as usize)) {
                    p.esg(&old)?;
                }
            }
            Mutation::TimeRepeated => {
                let copy = EsgSample {
                    seq: e.seq + 1,
                    ..e
                };
                p.esg(&copy)?;
            }
            _ => {}
        }
    }
    Ok(())
}

fn run(cases: u32, steps: usize, with_core: bool) -> Totals {
    let base = base_run(steps * 2);
    let totals = RefCell::new(Totals::default());
    let mut runner = TestRunner::new(Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    });
    let strategy = proptest::collection::vec(mutation(), steps);
    let sc = common::load("paper-fig3-calibration.toml");
    let result = runner.run(&strategy, |muts| {
        let mut p = Fed::new(&sc, with_core);
        drive(&mut p, &base, &muts)?;
        let t = p.totals();
        prop_assert_eq!(t.tried, t.accepted + t.rejected.iter().sum::<u64>());
        totals.borrow_mut().add(&t);
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    totals.into_inner()
}

fn report(what: &str, t: &Totals) {
    let reasons: Vec<String> = RejectReason::ALL
        .iter()
        .map(|r| format!("{} {}", r.name(), t.rejected[*r as usize]))
        .collect();
    eprintln!(
        "{what}: {} samples tried, {} accepted, {} rejected ({}); core steps {}, headings {}, \
         initialising {}, no triad {}, P checked {} times",
        t.tried,
        t.accepted,
        t.rejected.iter().sum::<u64>(),
        reasons.join(", "),
        t.core_steps,
        t.core_headings,
        t.core_initialising,
        t.core_no_triad,
        t.pd_checks
    );
}

#[test]
fn a_million_bad_samples_through_validation_are_counted_by_reason() {
    let t = run(1000, 1000, false);
    report("validation", &t);
    assert!(t.tried >= 1_000_000, "{}", t.tried);
    for reason in [
        RejectReason::NonFinite,
        RejectReason::NonUnitVector,
        RejectReason::LatitudeOutOfRange,
        RejectReason::AngleOutOfRange,
        RejectReason::HugeValue,
        RejectReason::NegativeSigma,
        RejectReason::TimeBackwards,
        RejectReason::DuplicateSeq,
        RejectReason::UnknownFlags,
    ] {
        assert!(
            t.rejected[reason as usize] > 0,
            "no {} reject: {t:?}",
            reason.name()
        );
    }
}

#[test]
fn bad_samples_through_the_core_keep_the_estimate_finite_and_p_positive_definite() {
    let t = run(100, 2000, true);
    report("core", &t);
    assert!(t.core_steps >= 100_000, "{}", t.core_steps);
    assert!(t.core_headings > t.core_steps / 2, "{t:?}");
    assert!(t.pd_checks > t.core_steps / 2, "{t:?}");
}
