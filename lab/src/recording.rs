//! Recordings in the lab commands (`docs/recording.md`):
//!
//! - `ssgc experiment --record` runs `ssgc-record` beside the pair (bus) or writes the
//!   recording itself (in-process): `DIR/run.mcap` holds `ssgc/esg`, `ssgc/aiding`,
//!   `ssgc/truth`, `ssgc/attitude` (and `ssgc/status` over the bus), and as attachments the
//!   service's inputs (`service.toml`, `calibration-in.toml`), the scenario and `run.json`.
//! - `ssgc experiment --replay FILE` runs the service on a recording with the inputs it holds
//!   (or those of `--scenario`), so its `estimate.csv` is that of the recorded run byte for
//!   byte; `truth.csv` is written from the recorded `ssgc/truth`.
//! - `ssgc analyze --recording FILE` evaluates the recorded attitude (against the recorded truth
//!   where there is one).

use std::ffi::OsString;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use bus_schema::{
    ports, AidingSample, AttitudeSolution, EsgSample, StatusSample, Topic, TruthSample,
};
use iceoryx2::prelude::*;
use sensors_sim::scenario::Scenario;
use sensors_sim::truth_csv::TRUTH_CSV_COLUMNS;
use sensors_sim::truth_file::T_NS_COLUMN;
use ssgc_recorder::{Kind, Message, Recorded, Recording, RecordingError};

use crate::children::{locate, stop_all, Child, Stopped};
use crate::launch::{self, LaunchError};
use crate::service_inputs::{CALIBRATION, CALIBRATION_IN, SERVICE_CONFIG};

/// The recording an experiment writes with `--record`.
pub const RUN_MCAP: &str = "run.mcap";
/// The recorder's executable.
pub const RECORDER: &str = "ssgc-record";
/// The replayer's executable.
pub const REPLAYER: &str = "ssgc-replay";
/// Attachment: the scenario file as given.
pub const SCENARIO_ATTACHMENT: &str = "scenario.toml";
/// Attachment: [`RunIdentity`] as JSON.
pub const IDENTITY_ATTACHMENT: &str = "run.json";
/// The topics an experiment records over the bus.
pub const RECORDED_SERVICES: &str = "esg,imu,aiding,truth,attitude,status";
/// Topics that must arrive complete (the recorder reports `missed 0`).
const LOSSLESS: [&str; 4] = ["ssgc/esg", "ssgc/aiding", "ssgc/truth", "ssgc/attitude"];
/// How long the recorder may take to finish its file after SIGINT.
pub const RECORDER_EXIT_GRACE: Duration = Duration::from_secs(120);

/// Why a recording could not be made, read or replayed.
#[derive(Debug, thiserror::Error)]
pub enum RecordingRunError {
    /// The recording could not be read or written.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// The recording holds no service inputs and no scenario was given.
    #[error("{}: holds no {name} (not made by `ssgc experiment --record`): give --scenario FILE.toml", path.display())]
    NoInputs {
        /// The recording.
        path: PathBuf,
        /// The missing attachment.
        name: &'static str,
    },
    /// The recording holds no ESG sample.
    #[error("{}: holds no ssgc/esg sample", path.display())]
    NoEsg {
        /// The recording.
        path: PathBuf,
    },
    /// An attachment is not what its name says.
    #[error("{}: attachment {name}: {detail}", path.display())]
    BadAttachment {
        /// The recording.
        path: PathBuf,
        /// The attachment.
        name: &'static str,
        /// What is wrong.
        detail: String,
    },
    /// A file could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Output {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The recorder did not start, failed or lost samples.
    #[error("ssgc-record: {detail}{}", launch::log_hint(log))]
    Recorder {
        /// What happened.
        detail: String,
        /// Its log.
        log: Option<PathBuf>,
    },
    /// A child could not be started.
    #[error(transparent)]
    Launch(#[from] LaunchError),
    /// The in-process replay failed.
    #[error(transparent)]
    InProcess(Box<crate::inprocess::InProcessError>),
}

impl crate::exit::Failure for RecordingRunError {}

fn output(path: &Path) -> impl FnOnce(std::io::Error) -> RecordingRunError + '_ {
    move |source| RecordingRunError::Output {
        path: path.to_path_buf(),
        source,
    }
}

/// What `summary.json` says of the run besides the analysis; `run.json` in a recording.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunIdentity {
    /// The scenario file the run was made from.
    pub scenario: String,
    /// Its seed (after `--seed`).
    pub seed: Option<u64>,
    /// Its duration, h.
    pub duration_h: Option<f64>,
    /// Its working steps.
    pub working_steps: Option<u64>,
}

impl RunIdentity {
    /// The identity of a run of `scenario` (read from `path`).
    pub fn of(path: &Path, scenario: &Scenario) -> Self {
        Self {
            scenario: path.display().to_string(),
            seed: Some(scenario.seed),
            duration_h: Some(scenario.time.duration_h),
            working_steps: Some(scenario.working_steps()),
        }
    }
}

/// The files a recording of the run in `out` carries as attachments: the scenario text and
/// `run.json` (written into `out` now), the service's inputs (already there).
pub fn attachments(
    out: &Path,
    scenario_path: &Path,
    identity: &RunIdentity,
) -> Result<Vec<PathBuf>, RecordingRunError> {
    let text = std::fs::read(scenario_path).map_err(output(scenario_path))?;
    let scenario_copy = out.join(SCENARIO_ATTACHMENT);
    std::fs::write(&scenario_copy, text).map_err(output(&scenario_copy))?;
    let run = out.join(IDENTITY_ATTACHMENT);
    let json = serde_json::to_string_pretty(identity).unwrap_or_default() + "\n";
    std::fs::write(&run, json).map_err(output(&run))?;
    Ok(vec![
        scenario_copy,
        out.join(SERVICE_CONFIG),
        out.join(CALIBRATION_IN),
        run,
    ])
}

/// Number of subscribers of topic `T`, 0 if the service does not exist.
fn subscribers<T: Topic>(node: &Node<ipc::Service>) -> usize {
    ports::open_existing::<_, T>(node)
        .map(|s| s.dynamic_config().number_of_subscribers())
        .unwrap_or(0)
}

/// Starts `ssgc-record` on every topic of an experiment, attaching `attach`, and waits until
/// it subscribes to all of them (before the service and the simulator start, so it misses
/// nothing).
pub fn start_recorder(
    node: &Node<ipc::Service>,
    file: &Path,
    attach: &[PathBuf],
    log: &Path,
) -> Result<Child, RecordingRunError> {
    let mut args: Vec<OsString> = vec![
        "--out".into(),
        file.into(),
        "--services".into(),
        RECORDED_SERVICES.into(),
    ];
    for path in attach {
        args.extend(["--attach".into(), path.into()]);
    }
    let path = locate(RECORDER).map_err(LaunchError::from)?;
    let mut recorder =
        Child::spawn(RECORDER, &path, &args, Some(log)).map_err(LaunchError::from)?;
    let start = Instant::now();
    loop {
        let ready = subscribers::<EsgSample>(node) > 0
            && subscribers::<AidingSample>(node) > 0
            && subscribers::<TruthSample>(node) > 0
            && subscribers::<AttitudeSolution>(node) > 0
            && subscribers::<StatusSample>(node) > 0;
        if ready {
            return Ok(recorder);
        }
        let failed = launch::check_signal()
            .and_then(|()| launch::check_running(&mut recorder))
            .err();
        if failed.is_some() || start.elapsed() > launch::READY_TIMEOUT {
            stop_all(&mut [&mut recorder], launch::STOP_GRACE);
            return Err(match failed {
                Some(e) => e.into(),
                None => RecordingRunError::Recorder {
                    detail: format!("did not subscribe within {:?}", launch::READY_TIMEOUT),
                    log: Some(log.to_path_buf()),
                },
            });
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Stops the recorder (SIGINT: it finishes the file) and checks its report: every sample of
/// the lossless topics and the attitude recorded. Returns the report's per-topic lines.
pub fn stop_recorder(recorder: &mut Child) -> Result<Vec<String>, RecordingRunError> {
    let log = recorder.log().map(Path::to_path_buf);
    let (_, outcome) = stop_all(&mut [recorder], RECORDER_EXIT_GRACE)[0];
    let failed = |detail: String| RecordingRunError::Recorder {
        detail,
        log: log.clone(),
    };
    match outcome {
        Stopped::AlreadyExited(s) | Stopped::Interrupted(s) if s.success() => {}
        Stopped::AlreadyExited(s) | Stopped::Interrupted(s) => return Err(failed(s.to_string())),
        Stopped::Killed => {
            return Err(failed(format!(
                "killed after ignoring SIGINT for {RECORDER_EXIT_GRACE:?}"
            )))
        }
    }
    let text = log
        .as_deref()
        .and_then(|p| std::fs::read_to_string(p).ok())
        .unwrap_or_default();
    let lines: Vec<String> = text
        .lines()
        .filter(|l| {
            (l.starts_with("ssgc/") && l.contains(": received ")) || l.starts_with("recorded ")
        })
        .map(str::to_owned)
        .collect();
    for topic in LOSSLESS {
        let line = lines
            .iter()
            .find(|l| l.starts_with(&format!("{topic}: ")))
            .ok_or_else(|| failed(format!("no report of {topic}")))?;
        if !line.contains(", missed 0,") {
            return Err(failed(format!("samples lost: {line}")));
        }
    }
    Ok(lines)
}

/// The service's inputs and the run's identity, taken from a recording (its attachments) or,
/// without them, derived from `scenario`; written into `out` as an experiment writes them.
pub struct ReplayInputs {
    /// `service.toml`.
    pub config: PathBuf,
    /// `calibration.toml` (the service rewrites it on save).
    pub calibration: PathBuf,
    /// What `summary.json` says of the run.
    pub identity: RunIdentity,
}

/// Writes the service's inputs for a replay of `recording` into `out`: from the recording's
/// attachments, or derived from `scenario` (given with `--scenario`, which wins).
pub fn replay_inputs(
    recording: &Recording,
    scenario: Option<&Path>,
    out: &Path,
) -> Result<ReplayInputs, crate::experiment::ExperimentError> {
    if let Some(path) = scenario {
        let scenario = Scenario::load(path)?;
        let label = path.display().to_string();
        let inputs = crate::service_inputs::write_service_inputs(&scenario, &label, out)?;
        return Ok(ReplayInputs {
            config: inputs.config,
            calibration: inputs.calibration,
            identity: RunIdentity::of(path, &scenario),
        });
    }
    let file = recording.path();
    let take = |name: &'static str| {
        recording
            .attachment(name)
            .ok_or_else(|| RecordingRunError::NoInputs {
                path: file.to_path_buf(),
                name,
            })
    };
    let (config, calibration_in) = (take(SERVICE_CONFIG)?, take(CALIBRATION_IN)?);
    let identity = identity_of(recording)?;
    let mut files = vec![
        (out.join(SERVICE_CONFIG), config),
        (out.join(CALIBRATION_IN), calibration_in.clone()),
        (out.join(CALIBRATION), calibration_in),
    ];
    if let Some(text) = recording.attachment(SCENARIO_ATTACHMENT) {
        files.push((out.join(SCENARIO_ATTACHMENT), text));
    }
    for (path, data) in &files {
        std::fs::write(path, data).map_err(output(path))?;
    }
    Ok(ReplayInputs {
        config: out.join(SERVICE_CONFIG),
        calibration: out.join(CALIBRATION),
        identity,
    })
}

/// The run's identity: the recording's `run.json`, or the file's name alone.
pub fn identity_of(recording: &Recording) -> Result<RunIdentity, RecordingRunError> {
    let file = recording.path();
    match recording.attachment(IDENTITY_ATTACHMENT) {
        Some(json) => serde_json::from_slice(&json).map_err(|e| RecordingRunError::BadAttachment {
            path: file.to_path_buf(),
            name: IDENTITY_ATTACHMENT,
            detail: e.to_string(),
        }),
        None => Ok(RunIdentity {
            scenario: file.display().to_string(),
            seed: None,
            duration_h: None,
            working_steps: None,
        }),
    }
}

/// Columns of `attitude.csv` (`ssgc analyze --recording`): the recorded attitude, t_s from
/// the first ESG sample, `degraded` = 1 with `HEADING_DEGRADED`, 2 with `HEADING_FROM_IMU`.
pub const ATTITUDE_COLUMNS: [&str; 10] = [
    "t_s",
    "t_ns",
    "mode",
    "heading_rad",
    "heading_sigma_rad",
    "pitch_rad",
    "roll_rad",
    "heading_rate_rad_s",
    "flags",
    "degraded",
];

/// Writes the recorded attitude of `recording` to `path` ([`ATTITUDE_COLUMNS`]).
pub fn write_attitude_csv(
    recording: &Recording,
    path: &Path,
    epoch_ns: u64,
) -> Result<u64, RecordingRunError> {
    let file = std::fs::File::create(path).map_err(output(path))?;
    let mut w = std::io::BufWriter::new(file);
    let mut failed = None;
    let mut rows = 0;
    writeln!(w, "{}", ATTITUDE_COLUMNS.join(",")).map_err(output(path))?;
    for_each_entry(recording, &[Kind::Attitude], |sample| {
        if let (Recorded::Attitude(a), None) = (sample, &failed) {
            let degraded = if a.has(AttitudeSolution::HEADING_FROM_IMU) {
                2
            } else {
                u8::from(a.has(AttitudeSolution::HEADING_DEGRADED))
            };
            let line = writeln!(
                w,
                "{:?},{},{},{:?},{:?},{:?},{:?},{:?},{},{degraded}",
                seconds_since(a.t_ns, epoch_ns),
                a.t_ns,
                a.mode,
                a.heading_rad,
                a.heading_sigma_rad,
                a.pitch_rad,
                a.roll_rad,
                a.heading_rate_rad_s,
                a.flags
            );
            rows += 1;
            failed = line.err();
        }
        Ok(())
    })?;
    if let Some(e) = failed {
        return Err(output(path)(e));
    }
    w.flush().map_err(output(path))?;
    Ok(rows)
}

/// What a pass over a recording found.
#[derive(Debug, Clone, Copy, Default)]
pub struct Census {
    /// ESG samples.
    pub esg: u64,
    /// Aiding samples.
    pub aiding: u64,
    /// Truth samples (written to truth.csv).
    pub truth: u64,
    /// Attitude solutions.
    pub attitude: u64,
    /// `t_ns` of the first ESG sample: t_s = 0 of the CSV files.
    pub first_esg_t_ns: u64,
    /// `t_ns` of the last ESG sample.
    pub last_esg_t_ns: u64,
    /// The file ended inside a record after this many messages (a recorder killed).
    pub truncated_after: Option<u64>,
}

impl Census {
    /// Simulated seconds from the first to the last ESG sample.
    pub fn duration_s(&self) -> u64 {
        self.last_esg_t_ns.saturating_sub(self.first_esg_t_ns) / 1_000_000_000
    }
}

/// Every entry of the topics `kinds` of `recording` to `visit`, in file order (the others are
/// not decoded); a torn end stops the pass with a warning (the complete messages count), any
/// other damage is an error.
pub fn for_each_entry(
    recording: &Recording,
    kinds: &[Kind],
    mut visit: impl FnMut(&Recorded) -> Result<(), RecordingRunError>,
) -> Result<Option<u64>, RecordingRunError> {
    for entry in recording.entries_of(kinds) {
        match entry {
            Ok(e) => visit(&e.sample)?,
            Err(RecordingError::Truncated { path, messages }) => {
                tracing::warn!(
                    "{}: truncated after {messages} complete messages; using those",
                    path.display()
                );
                return Ok(Some(messages));
            }
            Err(e) => return Err(e.into()),
        }
    }
    Ok(None)
}

/// Counts the samples of `recording` from the messages' headers (no decoding) and writes its
/// truth, the one topic decoded, to `truth` (truth.csv's columns, t_s from the first ESG
/// sample) if it holds any and `truth` is given. A torn end stops the pass with a warning.
pub fn census(recording: &Recording, truth: Option<&Path>) -> Result<Census, RecordingRunError> {
    let mut c = Census::default();
    let mut truths = Vec::new();
    let decoded: &[Kind] = if truth.is_some() { &[Kind::Truth] } else { &[] };
    // A finished file: the attitudes counted by its statistics, their chunks not read.
    let attitudes = recording.count(Kind::Attitude);
    let read: &[Kind] = match attitudes {
        Some(_) => &[Kind::Esg, Kind::Aiding, Kind::Truth],
        None => &Kind::ALL,
    };
    for message in recording.messages_of(decoded, read) {
        let (kind, t_ns) = match message {
            Ok(Message::Skipped(kind, t_ns)) => (kind, t_ns),
            Ok(Message::Decoded(e)) => {
                if let Recorded::Truth(t) = e.sample {
                    truths.push(t);
                }
                (e.sample.kind(), e.sample.t_ns())
            }
            Err(RecordingError::Truncated { path, messages }) => {
                tracing::warn!(
                    "{}: truncated after {messages} complete messages; using those",
                    path.display()
                );
                c.truncated_after = Some(messages);
                break;
            }
            Err(e) => return Err(e.into()),
        };
        match kind {
            Kind::Esg => {
                if c.esg == 0 {
                    c.first_esg_t_ns = t_ns;
                }
                c.esg += 1;
                c.last_esg_t_ns = t_ns;
            }
            Kind::Aiding => c.aiding += 1,
            Kind::Truth => c.truth += 1,
            Kind::Attitude => c.attitude += 1,
            Kind::Imu | Kind::Status => {}
        }
    }
    if let (Some(n), None) = (attitudes, c.truncated_after) {
        c.attitude = n;
    }
    if c.esg == 0 {
        return Err(RecordingRunError::NoEsg {
            path: recording.path().to_path_buf(),
        });
    }
    if let (Some(path), false) = (truth, truths.is_empty()) {
        write_truth_csv(path, &truths, c.first_esg_t_ns)?;
    }
    Ok(c)
}

/// Seconds of `t_ns` since `epoch_ns` (negative before it).
pub fn seconds_since(t_ns: u64, epoch_ns: u64) -> f64 {
    if t_ns >= epoch_ns {
        (t_ns - epoch_ns) as f64 * 1e-9
    } else {
        -((epoch_ns - t_ns) as f64 * 1e-9)
    }
}

/// truth.csv (the simulator's columns and `t_ns`) from recorded truth samples.
pub fn write_truth_csv(
    path: &Path,
    truths: &[TruthSample],
    epoch_ns: u64,
) -> Result<(), RecordingRunError> {
    let file = std::fs::File::create(path).map_err(output(path))?;
    let mut w = std::io::BufWriter::new(file);
    let mut text = TRUTH_CSV_COLUMNS.join(",");
    text += ",";
    text += T_NS_COLUMN;
    text += "\n";
    for t in truths {
        let mut row: Vec<f64> = vec![
            seconds_since(t.t_ns, epoch_ns),
            t.heading_rad,
            t.pitch_rad,
            t.roll_rad,
            t.lat_rad,
            t.lon_rad,
        ];
        row.extend(t.h1_inertial);
        row.extend(t.coefficients_deg_h);
        row.extend(t.misalignment_rad);
        row.extend(t.c_enh_deg_h);
        for v in row {
            // Debug is the shortest round-trip form, as the simulator writes.
            text += &format!("{v:?},");
        }
        text += &t.t_ns.to_string();
        text += "\n";
    }
    w.write_all(text.as_bytes()).map_err(output(path))?;
    w.flush().map_err(output(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truth_rows_have_the_simulators_columns() {
        assert_eq!(TRUTH_CSV_COLUMNS.len(), 6 + 3 + 12 + 3 + 3);
        let dir = std::env::temp_dir().join(format!("ssgc-rec-truth-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("truth.csv");
        let t = TruthSample {
            t_ns: 3_000_000_000,
            heading_rad: 0.5,
            ..TruthSample::default()
        };
        write_truth_csv(&path, &[t], 1_000_000_000).unwrap();
        let table = crate::columns::Table::load(&path).unwrap();
        assert_eq!(table.column("t_s").unwrap(), &[2.0]);
        assert_eq!(table.column("heading_rad").unwrap(), &[0.5]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn seconds_before_the_epoch_are_negative() {
        assert_eq!(seconds_since(5, 5), 0.0);
        assert!(seconds_since(0, 1_000_000_000) + 1.0 < 1e-12);
    }
}
