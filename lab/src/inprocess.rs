//! An experiment in one process: the simulator library feeds the service's
//! [`Pipeline`] directly with the payloads it would publish (validation, time base, aiding
//! queue, timed mode switch, estimate rows: the service's own code, without the bus and the
//! clock), and the same CSV writers, so it writes the same `truth.csv` and `estimate.csv` as
//! the two processes over the bus (a multi-process test checks this byte for byte). Used for
//! long multi-seed experiments, where the bus only costs time.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use bus_schema::{
    AidingSample, AttitudeSolution, EsgSample, ImuSample, TruthSample, ValidationError,
};
use indicatif::{ProgressBar, ProgressStyle};
use sensors_sim::imu::ImuReading;
use sensors_sim::payloads::{aiding_sample, esg_sample, imu_sample, truth_sample};
use sensors_sim::scenario::Scenario;
use sensors_sim::sensors::{AidingReading, EsgReading};
use sensors_sim::simulator::Simulator;
use sensors_sim::truth::TruthEpoch;
use sensors_sim::truth_file::{TruthFile, TruthFileError};
use ssgc_recorder::{Compression, Recorded, RecordingError, RecordingWriter};
use ssgc_service::core::estimator::{Estimator, SigmaDeferred, StepError, StepOutput};
use ssgc_service::files::estimate_csv::{EstimateCsv, EstimateCsvError, EstimateRow};
use ssgc_service::files::{Calibration, CalibrationError, ServiceConfig};
use ssgc_service::pipeline::settings::{calibration_from_snapshot, prior_from_calibration};
use ssgc_service::pipeline::{Pipeline, Sink, Stepped};

pub mod pipelined;
pub mod replay;

/// Why an in-process run failed.
#[derive(Debug, thiserror::Error)]
pub enum InProcessError {
    /// The truth CSV could not be written.
    #[error(transparent)]
    Truth(#[from] TruthFileError),
    /// The estimate CSV could not be written.
    #[error(transparent)]
    Estimate(#[from] EstimateCsvError),
    /// The final calibration could not be saved.
    #[error(transparent)]
    Calibration(#[from] CalibrationError),
    /// Stopped by SIGINT or SIGTERM; the files hold the run so far.
    #[error("stopped by {signal} after {steps} working steps")]
    Stopped {
        /// The signal's name.
        signal: &'static str,
        /// Steps processed.
        steps: u64,
    },
    /// An output file could not be written.
    #[error("{}: cannot write: {source}", path.display())]
    Output {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The recording (`--record`) could not be written, or one to replay not read.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// A sample failed validation: the simulator and the schema disagree (a bug).
    #[error("sample of step {step} failed validation: {message}")]
    Invalid {
        /// Step index.
        step: u64,
        /// The validation error.
        message: String,
    },
}

/// What an in-process run measured.
#[derive(Debug, Clone, Copy)]
pub struct InProcessFacts {
    /// Working steps processed.
    pub processed: u64,
    /// Wall time.
    pub wall: Duration,
}

/// One working step as the observer of [`drive`] sees it, after the core has processed it.
pub struct StepView<'a> {
    /// Working-step index, 0 at the scenario epoch.
    pub index: u64,
    /// Sample time, s since the first ESG sample.
    pub t_s: f64,
    /// Sample time, UTC ns.
    pub t_ns: u64,
    /// The truth at a measurement instant (a truth row; evaluation only: the core never sees
    /// it), `None` between them.
    pub truth: Option<&'a TruthEpoch>,
    /// The core after the step.
    pub estimator: &'a Estimator,
    /// What the step returned, without the heading σ (see [`StepView::output`]).
    pub result: &'a Result<StepOutput<SigmaDeferred>, StepError>,
    /// An aiding message came with this step (a measurement instant, a truth row).
    pub aiding: bool,
}

impl StepView<'_> {
    /// The step's output with its heading σ, computed now (a quadratic form in P: the drive
    /// leaves it to the steps that are looked at); `None` if the step failed.
    pub fn output(&self) -> Option<StepOutput> {
        let out = self.result.as_ref().ok()?;
        Some(out.with_sigma(self.estimator.heading_sigma()?))
    }
}

/// The end of a [`drive`].
pub struct Driven {
    /// The core after the last step.
    pub estimator: Estimator,
    /// Working steps processed.
    pub processed: u64,
    /// Time of the last sample, UTC ns.
    pub last_t_ns: u64,
}

/// Steps between two calls of the progress callback of [`drive`] (6 min at 100 Hz).
pub const PROGRESS_EVERY: u64 = 36_000;

/// One working step of the simulator as the core's side takes it: the payloads it would
/// publish, `seq` numbered by the consumer. (The truth travels apart: the core never sees it,
/// and the observer only at measurement instants.)
#[derive(Debug, Clone, Copy)]
pub struct Produced {
    /// The ESG sample.
    pub esg: EsgSample,
    /// The aiding message of this step (a measurement instant), if any.
    pub aiding: Option<AidingSample>,
    /// The IMU increments ending at this step (`[imu]` grades `mems`, `fog`), if any.
    pub imu: Option<ImuSample>,
}

impl Produced {
    /// The payloads of one step's readings.
    pub fn from_readings(
        esg: &EsgReading,
        aiding: Option<&AidingReading>,
        imu: Option<&ImuReading>,
    ) -> Self {
        Self {
            esg: esg_sample(esg),
            aiding: aiding.map(aiding_sample),
            imu: imu.map(imu_sample),
        }
    }
}

/// The core's side of a drive: the service's pipeline (σ deferred to the steps looked at),
/// fed one [`Produced`] step after the other as a producer publishes them.
struct Consumer {
    pipeline: Pipeline,
    aiding_seq: u64,
    imu_seq: u64,
    processed: u64,
    last_t_ns: u64,
}

/// The publisher id of the simulator in a drive (one producer, never restarted).
const ORIGIN: u128 = 1;

/// A recording written by an in-process run (`ssgc experiment --in-process --record`): the
/// samples the simulator would publish and the attitudes, `log_time` = their `t_ns` (there is
/// no receive time in a drive).
pub struct RecordTap {
    writer: RecordingWriter,
    truth_seq: u64,
}

impl RecordTap {
    /// Creates `path` with the files `attach` attached (by file name).
    pub fn create(path: &Path, attach: &[PathBuf]) -> Result<RecordTap, InProcessError> {
        let mut writer =
            RecordingWriter::create(path, Compression::Zstd, "ssgc experiment --in-process")?;
        for file in attach {
            let data = std::fs::read(file).map_err(|source| InProcessError::Output {
                path: file.clone(),
                source,
            })?;
            let name = file
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
            writer.attach(&name, &data, 0)?;
        }
        Ok(RecordTap {
            writer,
            truth_seq: 0,
        })
    }

    fn write(&mut self, sample: &Recorded) -> Result<(), InProcessError> {
        Ok(self.writer.write(sample, sample.t_ns())?)
    }

    fn truth(&mut self, epoch: &TruthEpoch) -> Result<(), InProcessError> {
        let t = TruthSample {
            seq: self.truth_seq,
            ..truth_sample(epoch)
        };
        self.truth_seq += 1;
        self.write(&Recorded::Truth(t))
    }

    /// Finishes the file; returns its size in bytes.
    pub fn finish(self) -> Result<u64, InProcessError> {
        Ok(self.writer.finish()?)
    }
}

/// Where a drive's results go besides the observer: the estimate rows, a recording.
#[derive(Default)]
struct Outputs<'a> {
    estimate: Option<&'a mut EstimateCsv>,
    record: Option<&'a mut RecordTap>,
}

impl Outputs<'_> {
    fn reborrow(&mut self) -> Outputs<'_> {
        Outputs {
            estimate: self.estimate.as_deref_mut(),
            record: self.record.as_deref_mut(),
        }
    }
}

/// The pipeline's results during a drive: every step to the observer, the rows to the
/// estimate file if there is one, the attitudes to the recording if there is one.
struct DriveSink<'a, O> {
    index: u64,
    truth: Option<&'a TruthEpoch>,
    aiding: bool,
    observe: &'a mut O,
    outputs: Outputs<'a>,
}

impl<O: FnMut(&StepView) -> Result<(), InProcessError>> Sink for DriveSink<'_, O> {
    type Error = InProcessError;

    fn attitude(&mut self, a: &AttitudeSolution) -> Result<(), InProcessError> {
        match self.outputs.record.as_deref_mut() {
            Some(tap) => tap.write(&Recorded::Attitude(*a)),
            None => Ok(()),
        }
    }

    fn estimate(&mut self, row: &EstimateRow<'_>) -> Result<(), InProcessError> {
        if let Some(csv) = self.outputs.estimate.as_deref_mut() {
            csv.write(row)?;
        }
        Ok(())
    }

    fn stepped(&mut self, step: &Stepped<'_>) -> Result<(), InProcessError> {
        (self.observe)(&StepView {
            index: self.index,
            t_s: step.t_s,
            t_ns: step.t_ns,
            truth: self.truth,
            estimator: step.estimator,
            result: step.result,
            aiding: self.aiding,
        })
    }
}

impl Consumer {
    fn new(config: &ServiceConfig, calibration: &Calibration) -> Self {
        let mut pipeline = Pipeline::new(
            config.clone(),
            prior_from_calibration(calibration),
            config.filter.start_mode,
            0,
        );
        pipeline.defer_sigma(true);
        Self {
            pipeline,
            aiding_seq: 0,
            imu_seq: 0,
            processed: 0,
            last_t_ns: 0,
        }
    }

    /// Working step `i`: its aiding and ESG sample through the pipeline, the observer, the
    /// rows into `estimate`; signals every 1000 steps, progress every [`PROGRESS_EVERY`]. A
    /// sample the pipeline rejects is an error (the simulator and the schema disagree).
    fn step(
        &mut self,
        i: u64,
        step: &Produced,
        truth: Option<&TruthEpoch>,
        observe: &mut impl FnMut(&StepView) -> Result<(), InProcessError>,
        mut outputs: Outputs<'_>,
        progress: &mut impl FnMut(u64),
    ) -> Result<(), InProcessError> {
        let invalid = |e: ValidationError| InProcessError::Invalid {
            step: i,
            message: e.to_string(),
        };
        // The sample time stands for the arrival time: nothing is late in a drive.
        let now_ns = step.esg.t_ns;
        if let Some(a) = &step.aiding {
            let a = AidingSample {
                seq: self.aiding_seq,
                ..*a
            };
            self.aiding_seq += 1;
            if let Some(tap) = outputs.record.as_deref_mut() {
                tap.write(&Recorded::Aiding(a))?;
            }
            self.pipeline.aiding(&a, ORIGIN, now_ns).map_err(invalid)?;
        }
        // Published before its ESG sample, as the simulator does.
        if let Some(m) = &step.imu {
            let m = ImuSample {
                seq: self.imu_seq,
                ..*m
            };
            self.imu_seq += 1;
            if let Some(tap) = outputs.record.as_deref_mut() {
                tap.write(&Recorded::Imu(m))?;
            }
            self.pipeline.imu(&m, ORIGIN, now_ns).map_err(invalid)?;
        }
        let esg = EsgSample { seq: i, ..step.esg };
        if let Some(tap) = outputs.record.as_deref_mut() {
            tap.write(&Recorded::Esg(esg))?;
            if let Some(t) = truth {
                tap.truth(t)?;
            }
        }
        let mut sink = DriveSink {
            index: i,
            truth,
            aiding: step.aiding.is_some(),
            observe,
            outputs,
        };
        self.pipeline
            .esg(&esg, ORIGIN, now_ns, &mut sink)?
            .map_err(invalid)?;
        self.processed += 1;
        self.last_t_ns = esg.t_ns;
        if i.is_multiple_of(1000) && crate::signals::requested() {
            return Err(InProcessError::Stopped {
                signal: crate::signals::received_name().unwrap_or("a signal"),
                steps: self.processed,
            });
        }
        if i.is_multiple_of(PROGRESS_EVERY) {
            progress(i);
        }
        Ok(())
    }

    fn finish(self) -> Driven {
        Driven {
            estimator: self.pipeline.into_estimator(),
            processed: self.processed,
            last_t_ns: self.last_t_ns,
        }
    }
}

/// The simulator feeding the service's pipeline with the settings `config` and a-priori
/// `calibration`, as the two processes do over the bus; `observe` sees every step,
/// `progress` gets the step index every [`PROGRESS_EVERY`] steps. Stops with
/// [`InProcessError::Stopped`] on SIGINT/SIGTERM (when [`crate::signals::install`] was
/// called). One thread; [`drive_pipelined`] gives the same results on two.
pub fn drive(
    scenario: &Scenario,
    config: &ServiceConfig,
    calibration: &Calibration,
    observe: impl FnMut(&StepView) -> Result<(), InProcessError>,
    progress: impl FnMut(u64),
) -> Result<Driven, InProcessError> {
    drive_into(
        scenario,
        config,
        calibration,
        Outputs::default(),
        observe,
        progress,
    )
}

/// [`drive`] with the simulator on a thread of its own, [`pipelined::BATCH`] steps ahead at
/// most a few batches: the core's thread sees the same steps in the same order, so the
/// results are the same bit for bit; the wall time is that of the slower of the two.
pub fn drive_pipelined(
    scenario: &Scenario,
    config: &ServiceConfig,
    calibration: &Calibration,
    observe: impl FnMut(&StepView) -> Result<(), InProcessError>,
    progress: impl FnMut(u64),
) -> Result<Driven, InProcessError> {
    drive_pipelined_into(
        scenario,
        config,
        calibration,
        Outputs::default(),
        observe,
        progress,
    )
}

/// [`drive`], the pipeline's estimate rows and a recording written into `outputs`.
fn drive_into(
    scenario: &Scenario,
    config: &ServiceConfig,
    calibration: &Calibration,
    mut outputs: Outputs<'_>,
    mut observe: impl FnMut(&StepView) -> Result<(), InProcessError>,
    mut progress: impl FnMut(u64),
) -> Result<Driven, InProcessError> {
    let mut consumer = Consumer::new(config, calibration);
    let mut sim = Simulator::new(scenario);
    let mut i = 0;
    while let Some((truth, esg, aiding)) = sim.advance() {
        // Copied at the measurement instants only, so that the IMU reading can be read.
        let truth = aiding.as_ref().map(|_| *truth);
        let produced = Produced::from_readings(&esg, aiding.as_ref(), sim.imu());
        let rows = outputs.reborrow();
        consumer.step(
            i,
            &produced,
            truth.as_ref(),
            &mut observe,
            rows,
            &mut progress,
        )?;
        i += 1;
    }
    Ok(consumer.finish())
}

/// [`drive_pipelined`], the pipeline's estimate rows and a recording written into `outputs`.
fn drive_pipelined_into(
    scenario: &Scenario,
    config: &ServiceConfig,
    calibration: &Calibration,
    mut outputs: Outputs<'_>,
    mut observe: impl FnMut(&StepView) -> Result<(), InProcessError>,
    mut progress: impl FnMut(u64),
) -> Result<Driven, InProcessError> {
    let mut consumer = Consumer::new(config, calibration);
    pipelined::run(scenario, |i, step, truth| {
        let rows = outputs.reborrow();
        consumer.step(i, step, truth, &mut observe, rows, &mut progress)
    })?;
    Ok(consumer.finish())
}

/// Runs `scenario` with the service settings `config` and a-priori `calibration`; writes
/// `truth.csv`, `estimate.csv` and the final `calibration.toml` into `out`, and with `record`
/// (the files to attach) the recording `out/run.mcap`.
pub fn run(
    scenario: &Scenario,
    config: &ServiceConfig,
    calibration: &Calibration,
    out: &Path,
    progress: bool,
    record: Option<&[PathBuf]>,
) -> Result<InProcessFacts, InProcessError> {
    let started = Instant::now();
    let mut tap = match record {
        Some(attach) => Some(RecordTap::create(
            &out.join(crate::recording::RUN_MCAP),
            attach,
        )?),
        None => None,
    };
    let mut truth = TruthFile::create(&out.join("truth.csv"))?;
    let mut estimate = EstimateCsv::create(&out.join("estimate.csv"), 0)?;
    let total = scenario.working_steps();
    let bar = progress.then(|| {
        let bar = ProgressBar::new(total);
        bar.set_style(
            ProgressStyle::with_template("{bar:40} {percent:>3}% simulated {msg} eta {eta}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar
    });
    let write_truth = |v: &StepView| {
        if let Some(t) = v.truth {
            truth.write(t)?;
        }
        Ok(())
    };
    let show = |i: u64| {
        if let Some(bar) = &bar {
            bar.set_position(i);
            bar.set_message(format!(
                "{:.1} h",
                i as f64 * scenario.working_period_ns() as f64 * 1e-9 / 3600.0
            ));
        }
    };
    // Two threads when there are two CPUs: the same rows either way.
    let two_cpus = std::thread::available_parallelism().is_ok_and(|n| n.get() >= 2);
    let rows = Outputs {
        estimate: Some(&mut estimate),
        record: tap.as_mut(),
    };
    let driven = if two_cpus {
        drive_pipelined_into(scenario, config, calibration, rows, write_truth, show)
    } else {
        drive_into(scenario, config, calibration, rows, write_truth, show)
    };
    // The files hold the run so far, also when it was stopped.
    truth.flush()?;
    estimate.flush()?;
    if let Some(tap) = tap {
        tap.finish()?;
    }
    let driven = driven?;
    if let Some(bar) = bar {
        bar.finish_and_clear();
    }
    let final_calibration = calibration_from_snapshot(
        &driven.estimator.snapshot(),
        driven.last_t_ns,
        "ssgc experiment --in-process",
    );
    final_calibration.save(out.join("calibration.toml"))?;
    write_covariance(&driven.estimator, &out.join("final_covariance.json"))?;
    Ok(InProcessFacts {
        processed: driven.processed,
        wall: started.elapsed(),
    })
}

/// The files an in-process run reads, as the bus experiment writes them.
pub fn inputs(out: &Path) -> (PathBuf, PathBuf) {
    (
        out.join(crate::service_inputs::SERVICE_CONFIG),
        out.join(crate::service_inputs::CALIBRATION_IN),
    )
}

/// The final P as correlations and σ, for the observability evidence of the reports.
fn write_covariance(est: &Estimator, path: &Path) -> Result<(), InProcessError> {
    let p = est.covariance().matrix();
    let n = ssgc_service::core::state::N;
    let sigma: Vec<f64> = (0..n).map(|i| p[(i, i)].max(0.0).sqrt()).collect();
    let corr: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| p[(i, j)] / (sigma[i] * sigma[j]).max(1e-300))
                .collect()
        })
        .collect();
    let doc = serde_json::json!({
        "states": ssgc_service::core::state::STATE_NAMES,
        "sigma": sigma,
        "correlation": corr,
    });
    std::fs::write(path, serde_json::to_string(&doc).unwrap_or_default()).map_err(|source| {
        InProcessError::Output {
            path: path.to_path_buf(),
            source,
        }
    })
}
