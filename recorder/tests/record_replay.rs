//! `ssgc-record`, `ssgc-replay` and `ssgc-import` with the real `ssgc-sim` and `ssgc-service`
//! (release binaries: `cargo build --release --workspace` first), each test on a bus of its own
//! (`SSGC_IOX2_PREFIX`):
//!
//! - a lockstep run recorded: every published ESG, aiding and truth sample recorded; the replay
//!   of the file into a fresh service writes an `estimate.csv` byte-identical to the live one;
//!   the Python `mcap` package (when installed) reads the same counts and first/last `t_ns`;
//! - files that are not MCAP, cut in the header, damaged, or not ours: exit 2 and one line; a
//!   file cut inside its last chunk replays up to its last complete message;
//! - a CSV instrument log imported and replayed: the service processes every sample.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use bus_schema::{lockstep, ports, EsgSample, StatusSample};
use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use sensors_sim::payloads::{aiding_sample, esg_sample};
use sensors_sim::scenario::Scenario;
use sensors_sim::simulator::Simulator;
use ssgc_recorder::{Kind, Recorded, Recording, RecordingError};

/// The 3-minute scenario of the simulator's process tests: 18 000 ESG, 180 aiding and truth.
const SCENARIO: &str = "sensors-sim/tests/data/short.toml";
const STEPS: u64 = 18_000;
const MEASUREMENTS: u64 = 180;

/// Runs at `--speed max` one at a time: two would starve each other on a small machine.
static LOCKSTEP: Mutex<()> = Mutex::new(());

fn workspace(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(path)
}

/// A release binary of another package, next to this test's `deps/` folder.
fn sibling_binary(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable");
    let dir = exe.parent().and_then(Path::parent).expect("target/release");
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} missing: run `cargo build --release --workspace` first",
        path.display()
    );
    path
}

fn temp_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ssgc-recorder-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn prefix(test: &str) -> String {
    format!("rec{test}{}_", std::process::id())
}

/// A node on the test's own bus (the prefix set in the config, not in this process's env).
fn node_on(prefix: &str) -> Node<ipc::Service> {
    ports::init_logging();
    let mut config = Config::global_config().clone();
    config.global.prefix = FileName::new(prefix.as_bytes()).expect("prefix");
    NodeBuilder::new()
        .config(&config)
        .create::<ipc::Service>()
        .expect("node")
}

fn spawn(program: &Path, args: &[&str], prefix: &str, dir: &Path, log: &str) -> Child {
    Command::new(program)
        .args(args)
        .env(ports::PREFIX_ENV, prefix)
        .current_dir(dir)
        .stdout(std::fs::File::create(dir.join(format!("{log}.out"))).unwrap())
        .stderr(std::fs::File::create(dir.join(format!("{log}.err"))).unwrap())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {}: {e}", program.display()))
}

fn read(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap_or_default()
}

fn wait(child: &mut Child, limit: Duration) -> std::process::ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            return status;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("a process did not end within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn interrupt(child: &mut Child) -> std::process::ExitStatus {
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    wait(child, Duration::from_secs(20))
}

/// Waits until `count` subscribers are on `ssgc/esg`.
fn wait_for_esg_subscribers(node: &Node<ipc::Service>, count: usize) {
    let esg = ports::open::<_, EsgSample>(node).expect("ssgc/esg");
    assert!(
        lockstep::wait_for_subscribers(&esg, count, Duration::from_secs(20)),
        "{count} subscribers expected on ssgc/esg"
    );
}

/// Waits for a status reporting `esg` and `aiding` processed.
fn wait_for_processed(node: &Node<ipc::Service>, esg: u64, aiding: u64) -> StatusSample {
    let status = ports::open::<_, StatusSample>(node).expect("ssgc/status");
    let subscriber = ports::subscriber(&status).expect("status subscriber");
    let start = Instant::now();
    let mut last = None;
    while start.elapsed() < Duration::from_secs(60) {
        while let Ok(Some(s)) = subscriber.receive() {
            last = Some(*s);
        }
        if let Some(s) = last {
            if s.esg_processed >= esg && s.aiding_processed >= aiding {
                return s;
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    panic!("the service did not report {esg} ESG / {aiding} aiding processed: {last:?}");
}

/// Per topic: samples, first and last `t_ns`.
type Census = Vec<(Kind, u64, u64, u64)>;

/// The census of the complete messages of a recording, and the error that ended it.
fn census(path: &Path) -> (Census, Option<RecordingError>) {
    let recording = Recording::open(path).expect("recording");
    let mut out: Vec<(Kind, u64, u64, u64)> = Vec::new();
    for entry in recording.entries() {
        let e = match entry {
            Ok(e) => e,
            Err(err) => return (out, Some(err)),
        };
        let (kind, t) = (e.sample.kind(), e.sample.t_ns());
        assert_eq!(e.publish_time_ns, t, "publish_time is t_ns");
        match out.iter_mut().find(|c| c.0 == kind) {
            Some(c) => {
                c.1 += 1;
                c.3 = t;
            }
            None => out.push((kind, 1, t, t)),
        }
    }
    (out, None)
}

fn count_of(census: &[(Kind, u64, u64, u64)], kind: Kind) -> u64 {
    census.iter().find(|c| c.0 == kind).map_or(0, |c| c.1)
}

#[test]
fn a_lockstep_recording_is_lossless_and_its_replay_reproduces_the_estimates() {
    let _serial = LOCKSTEP.lock().unwrap_or_else(|p| p.into_inner());
    let dir = temp_dir("lockstep");
    let scenario = workspace(SCENARIO);
    let (record, replay) = (
        Path::new(env!("CARGO_BIN_EXE_ssgc-record")),
        Path::new(env!("CARGO_BIN_EXE_ssgc-replay")),
    );
    let (sim, service) = (sibling_binary("ssgc-sim"), sibling_binary("ssgc-service"));

    // Live: recorder, service, then the simulator in lockstep with both.
    let live = prefix("live");
    let node = node_on(&live);
    let mut recorder = spawn(
        record,
        &[
            "--out",
            "run.mcap",
            "--services",
            "esg,aiding,truth,attitude,status",
        ],
        &live,
        &dir,
        "record",
    );
    wait_for_esg_subscribers(&node, 1);
    let mut svc = spawn(
        &service,
        &["--estimate-csv", "A.csv"],
        &live,
        &dir,
        "service-a",
    );
    wait_for_esg_subscribers(&node, 2);
    let wall = Instant::now();
    let mut simulator = spawn(
        &sim,
        &["--scenario", scenario.to_str().unwrap(), "--speed", "max"],
        &live,
        &dir,
        "sim",
    );
    assert!(
        wait(&mut simulator, Duration::from_secs(300)).success(),
        "{}",
        read(&dir, "sim.err")
    );
    let sim_wall = wall.elapsed();
    wait_for_processed(&node, STEPS, MEASUREMENTS);
    assert!(
        interrupt(&mut svc).success(),
        "{}",
        read(&dir, "service-a.err")
    );
    assert!(
        interrupt(&mut recorder).success(),
        "{}",
        read(&dir, "record.err")
    );
    let report = read(&dir, "record.out");
    println!("{report}");

    // Lossless: what the simulator published, the recorder has, and says so.
    let recording = dir.join("run.mcap");
    let (counts, error) = census(&recording);
    assert!(error.is_none(), "{error:?}");
    assert_eq!(count_of(&counts, Kind::Esg), STEPS);
    assert_eq!(count_of(&counts, Kind::Aiding), MEASUREMENTS);
    assert_eq!(count_of(&counts, Kind::Truth), MEASUREMENTS);
    assert!(count_of(&counts, Kind::Attitude) > 0 && count_of(&counts, Kind::Status) > 0);
    assert!(
        report.contains("ssgc/esg: received 18000 (seq 0..17999), missed 0"),
        "{report}"
    );
    assert!(
        report.contains("ssgc/aiding: received 180 (seq 0..179), missed 0"),
        "{report}"
    );
    assert!(
        report.contains("ssgc/truth: received 180 (seq 0..179), missed 0"),
        "{report}"
    );
    // The attitude too: a lockstep recorder is at most an ESG buffer behind the service.
    let attitude = report
        .lines()
        .find(|l| l.starts_with("ssgc/attitude: received"))
        .unwrap_or_else(|| panic!("no attitude line in {report}"));
    assert!(attitude.contains(", missed 0,"), "{attitude}");
    // In log order the aiding of a step comes right before its ESG sample.
    let rec = Recording::open(&recording).unwrap();
    let mut pending_aiding: Option<u64> = None;
    for e in rec.entries().map(Result::unwrap) {
        match e.sample {
            Recorded::Aiding(a) => pending_aiding = Some(a.t_ns),
            Recorded::Esg(s) => {
                if let Some(t) = pending_aiding.take() {
                    assert_eq!(t, s.t_ns, "an aiding sample not followed by its ESG sample");
                }
            }
            _ => {}
        }
    }

    // Replay into a fresh service on another bus.
    let again = prefix("replay");
    let node_b = node_on(&again);
    let mut svc_b = spawn(
        &service,
        &["--estimate-csv", "B.csv"],
        &again,
        &dir,
        "service-b",
    );
    wait_for_esg_subscribers(&node_b, 1);
    let wall = Instant::now();
    let mut replayer = spawn(
        replay,
        &["run.mcap", "--speed", "max"],
        &again,
        &dir,
        "replay",
    );
    assert!(
        wait(&mut replayer, Duration::from_secs(300)).success(),
        "{}",
        read(&dir, "replay.err")
    );
    let replay_wall = wall.elapsed();
    let status = wait_for_processed(&node_b, STEPS, MEASUREMENTS);
    assert!(
        interrupt(&mut svc_b).success(),
        "{}",
        read(&dir, "service-b.err")
    );
    assert_eq!(status.rejected_total(), 0, "{status:?}");
    println!(
        "{}lockstep wall: simulator {:.2} s (with the recorder), replay {:.2} s",
        read(&dir, "replay.out"),
        sim_wall.as_secs_f64(),
        replay_wall.as_secs_f64()
    );
    let (a, b) = (
        std::fs::read(dir.join("A.csv")).unwrap(),
        std::fs::read(dir.join("B.csv")).unwrap(),
    );
    assert_eq!(
        a.iter().filter(|&&c| c == b'\n').count() as u64,
        MEASUREMENTS + 1
    );
    assert!(
        a == b,
        "estimate.csv of the replay differs from the live run's"
    );

    // The independent reader finds the same counts and first/last t_ns.
    let python = Command::new("python3")
        .args(["-c", "import mcap, mcap_protobuf"])
        .output();
    if python.is_ok_and(|o| o.status.success()) {
        let out = Command::new("python3")
            .arg(workspace("scripts/check_mcap.py"))
            .arg(&recording)
            .output()
            .expect("python3");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = String::from_utf8_lossy(&out.stdout);
        for (kind, n, first, last) in &counts {
            let line = format!(
                "{} count={n} first_t_ns={first} last_t_ns={last}",
                kind.service()
            );
            assert!(text.lines().any(|l| l == line), "{line} not in:\n{text}");
        }
    } else {
        println!(
            "python3 -c 'import mcap, mcap_protobuf' fails: the independent reader was not run"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn replay_output(file: &Path, args: &[&str], prefix: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ssgc-replay"))
        .arg(file)
        .args(args)
        .env(ports::PREFIX_ENV, prefix)
        .stdin(Stdio::null())
        .output()
        .expect("ssgc-replay")
}

fn assert_refused(out: &Output, words: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.contains(words), "{words:?} not in {err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// A small recording written through the library: `n` steps of the scenario.
fn small_recording(path: &Path, n: usize) {
    let scenario = Scenario::load(workspace(SCENARIO)).unwrap();
    let mut w =
        ssgc_recorder::RecordingWriter::create(path, ssgc_recorder::Compression::Zstd, "test")
            .unwrap();
    for (k, step) in Simulator::new(&scenario).take(n).enumerate() {
        if let Some(a) = &step.aiding {
            let mut s = aiding_sample(a);
            s.seq = k as u64 / 100;
            w.write(&Recorded::Aiding(s), s.t_ns).unwrap();
        }
        let mut s = esg_sample(&step.esg);
        s.seq = k as u64;
        w.write(&Recorded::Esg(s), s.t_ns).unwrap();
        if k % 500 == 499 {
            w.flush().unwrap();
        }
    }
    w.finish().unwrap();
}

fn foreign_recording(path: &Path, topic: &str, schema: &str) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::Writer::new(file).unwrap();
    let schema = w.add_schema(schema, "jsonschema", b"{}").unwrap();
    let channel = w
        .add_channel(schema, topic, "json", &Default::default())
        .unwrap();
    let header = mcap::records::MessageHeader {
        channel_id: channel,
        sequence: 0,
        log_time: 1,
        publish_time: 1,
    };
    w.write_to_known_channel(&header, b"{}").unwrap();
    w.finish().unwrap();
}

#[test]
fn bad_files_are_refused_with_one_line_and_a_torn_one_replays_its_complete_messages() {
    let dir = temp_dir("refused");
    let bus = prefix("refused");
    let good = dir.join("good.mcap");
    small_recording(&good, 3000);
    let bytes = std::fs::read(&good).unwrap();

    let text = dir.join("text.mcap");
    std::fs::write(&text, "t_ns,h1_x\n1,2\n").unwrap();
    assert_refused(&replay_output(&text, &[], &bus), "not an MCAP file");

    let missing = dir.join("missing.mcap");
    assert_refused(&replay_output(&missing, &[], &bus), "missing.mcap");

    let header_only = dir.join("header.mcap");
    std::fs::write(&header_only, &bytes[..40]).unwrap();
    assert_refused(
        &replay_output(&header_only, &[], &bus),
        "truncated after 0 complete messages",
    );

    // A flipped byte in the middle: a chunk that fails its CRC or does not decompress.
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    let chunk = &summary.chunk_indexes[summary.chunk_indexes.len() / 2];
    let mut damaged = bytes.clone();
    damaged[(chunk.chunk_start_offset + chunk.chunk_length / 2) as usize] ^= 0x5A;
    let damaged_path = dir.join("damaged.mcap");
    std::fs::write(&damaged_path, &damaged).unwrap();
    let out = replay_output(&damaged_path, &[], &bus);
    assert_refused(&out, "damaged.mcap");

    let foreign = dir.join("foreign.mcap");
    foreign_recording(&foreign, "/camera/image", "sensor_msgs/Image");
    assert_refused(&replay_output(&foreign, &[], &bus), "not an SSGC topic");
    let other_schema = dir.join("schema.mcap");
    foreign_recording(&other_schema, "ssgc/esg", "ssgc.EsgSample.v0");
    assert_refused(
        &replay_output(&other_schema, &[], &bus),
        "has schema \"ssgc.EsgSample.v0",
    );

    let out = replay_output(&good, &["--services", "esg,attitude"], &bus);
    assert_eq!(out.status.code(), Some(2));

    // Cut inside the last chunk, as a recorder killed while writing leaves it: the complete
    // messages replay (fast paced, no subscriber needed), with a warning.
    let torn = dir.join("torn.mcap");
    std::fs::write(&torn, &bytes[..bytes.len() * 3 / 4]).unwrap();
    let (counts, error) = census(&torn);
    assert!(
        matches!(error, Some(RecordingError::Truncated { messages, .. }) if messages > 0),
        "{error:?}"
    );
    let esg = count_of(&counts, Kind::Esg);
    assert!((1500..3000).contains(&esg), "{esg}");
    let out = replay_output(&torn, &["--speed", "1000"], &bus);
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("truncated after"), "{stderr}");
    assert!(stdout.contains(&format!("replayed {esg} esg")), "{stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_csv_log_imported_is_replayed_into_the_service() {
    let _serial = LOCKSTEP.lock().unwrap_or_else(|p| p.into_inner());
    let dir = temp_dir("import");
    let scenario = Scenario::load(workspace(SCENARIO)).unwrap();
    let steps = 6000usize;
    let mut esg_csv = String::from(
        "# ESG log\nt_ns,h1_x,h1_y,h1_z,case_angle_rad,mount_azimuth_rad,mount_tilt_rad,roll_rad,pitch_rad,f_x,f_y,f_z\n",
    );
    let mut aiding_csv = String::from(
        "t_ns,lat_rad,lon_rad,height_m,position_sigma_m,heading_rad,heading_sigma_rad,heading_kind\n",
    );
    let mut aiding = 0u64;
    for step in Simulator::new(&scenario).take(steps) {
        let e = esg_sample(&step.esg);
        let [x, y, z] = e.h1_pickoff;
        let [fx, fy, fz] = e.specific_force_mps2;
        esg_csv += &format!(
            "{},{x},{y},{z},{},{},{},{},{},{fx},{fy},{fz}\n",
            e.t_ns,
            e.case_angle_rad,
            e.mount_azimuth_rad,
            e.mount_tilt_rad,
            e.roll_rad,
            e.pitch_rad
        );
        if let Some(a) = &step.aiding {
            let a = aiding_sample(a);
            aiding_csv += &format!(
                "{},{},{},{},{},{},{},reference\n",
                a.t_ns,
                a.lat_rad,
                a.lon_rad,
                a.height_m,
                a.position_sigma_m,
                a.ref_heading_rad,
                a.ref_heading_sigma_rad
            );
            aiding += 1;
        }
    }
    std::fs::write(dir.join("esg.csv"), &esg_csv).unwrap();
    std::fs::write(dir.join("aiding.csv"), &aiding_csv).unwrap();
    let import = Command::new(env!("CARGO_BIN_EXE_ssgc-import"))
        .args(["--csv", ".", "--out", "log.mcap"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(
        import.status.success(),
        "{}",
        String::from_utf8_lossy(&import.stderr)
    );
    let (counts, error) = census(&dir.join("log.mcap"));
    assert!(error.is_none());
    assert_eq!(count_of(&counts, Kind::Esg), steps as u64);
    assert_eq!(count_of(&counts, Kind::Aiding), aiding);

    // A malformed row: named by file, line and column; exit 2.
    let bad = esg_csv.replacen("\n1", "\nx1", 1);
    std::fs::write(dir.join("bad.csv"), bad).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_ssgc-import"))
        .args([
            "--esg",
            "bad.csv",
            "--aiding",
            "aiding.csv",
            "--out",
            "bad.mcap",
        ])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with("ssgc-import: bad.csv:3: column 1 (t_ns): \"x1"),
        "{err}"
    );

    let bus = prefix("import");
    let node = node_on(&bus);
    let service = sibling_binary("ssgc-service");
    let mut svc = spawn(&service, &[], &bus, &dir, "service");
    wait_for_esg_subscribers(&node, 1);
    let mut replayer = spawn(
        Path::new(env!("CARGO_BIN_EXE_ssgc-replay")),
        &["log.mcap", "--speed", "max"],
        &bus,
        &dir,
        "replay",
    );
    assert!(
        wait(&mut replayer, Duration::from_secs(120)).success(),
        "{}",
        read(&dir, "replay.err")
    );
    let status = wait_for_processed(&node, steps as u64, aiding);
    assert!(interrupt(&mut svc).success());
    assert_eq!(status.rejected_total(), 0, "{status:?}");
    assert_eq!((status.esg_missed, status.aiding_missed), (0, 0));
    let _ = std::fs::remove_dir_all(&dir);
}
