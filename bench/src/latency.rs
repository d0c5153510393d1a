//! `ssgc-bench latency`: per pattern, the baselines then ssgc-service with each wait strategy,
//! every pipeline on a bus of its own (`SSGC_IOX2_PREFIX`), one after the other.

use std::path::{Path, PathBuf};
use std::time::Duration;

use bus_schema::monotonic_ns;
use bus_schema::ports::PREFIX_ENV;
use sensors_sim::scenario::Scenario;

use crate::cli::{LatencyArgs, Pattern};
use crate::driver::{drive, Outcome};
use crate::error::BenchError;
use crate::iox2_pair::Iox2Pair;
use crate::ours::Ours;
use crate::quiet::{self, Watch};
use crate::report::{self, Machine, Row, ServiceCounters};
use crate::samples::{self, Step};
use crate::transport::Transport;
use crate::uds_pair::UdsPair;

/// A fresh bus for the next pipeline: a resource prefix of its own, inherited by the peer.
fn fresh_bus(n: &mut u32) {
    *n += 1;
    let prefix = format!("ssgcb{}n{}_", std::process::id(), n);
    // Single-threaded here; the peers inherit it.
    std::env::set_var(PREFIX_ENV, prefix);
}

/// Directory of the run's files (configs, logs).
fn run_dir() -> Result<PathBuf, BenchError> {
    let dir = std::env::temp_dir().join(format!("ssgc-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)
        .map_err(BenchError::io(format!("cannot create {}", dir.display())))?;
    Ok(dir)
}

fn sub_dir(dir: &Path, name: &str) -> Result<PathBuf, BenchError> {
    let d = dir.join(name);
    std::fs::create_dir_all(&d).map_err(BenchError::io(format!("cannot create {}", d.display())))?;
    Ok(d)
}

fn measure(
    label: &str,
    pattern: Pattern,
    transport: &mut dyn Transport,
    steps: &[Step],
    warmup: u64,
) -> Result<Outcome, BenchError> {
    tracing::info!("{pattern}: {label}: {} samples", steps.len());
    let outcome = drive(transport, steps, warmup, pattern)?;
    tracing::info!(
        "{pattern}: {label}: p50 {:.1} µs, p99 {:.1} µs, lost {}, cpu {:.1} %",
        outcome.histogram.value_at_quantile(0.5) as f64 * 1e-3,
        outcome.histogram.value_at_quantile(0.99) as f64 * 1e-3,
        outcome.lost,
        outcome.peer_cpu_percent.unwrap_or(f64::NAN)
    );
    Ok(outcome)
}

/// Measures one pipeline on a fresh bus, again (up to `--attempts`) while a compiler or a
/// stress test disturbed it; waits for a quiet machine first.
fn attempts(
    args: &LatencyArgs,
    bus_n: &mut u32,
    label: &str,
    pattern: Pattern,
    mut once: impl FnMut() -> Result<Row, BenchError>,
) -> Result<Row, BenchError> {
    let attempts = args.attempts.max(1);
    for attempt in 1.. {
        if args.quiet_wait_s > 0 {
            quiet::wait_quiet(Duration::from_secs(args.quiet_wait_s));
        }
        fresh_bus(bus_n);
        let watch = Watch::start();
        let result = once();
        let disturbed = watch.finish();
        let mut row = result?;
        row.disturbed = disturbed;
        if !disturbed || attempt >= attempts {
            return Ok(row);
        }
        tracing::warn!(
            "{pattern}: {label}: a compiler or stress test ran meanwhile: measuring again ({attempt}/{attempts})"
        );
    }
    unreachable!("the loop returns")
}

/// Runs the benchmark; prints the tables and writes `--json`.
pub fn run(args: &LatencyArgs) -> Result<(), BenchError> {
    let exe = std::env::current_exe().map_err(BenchError::io("cannot find ssgc-bench"))?;
    let bin_dir = exe.parent().map(Path::to_path_buf).unwrap_or_default();
    let service_bin = bin_dir.join("ssgc-service");
    if !service_bin.is_file() {
        return Err(BenchError::MissingBinary { path: service_bin });
    }
    let scenario = Scenario::load(&args.scenario)?;
    let dir = run_dir()?;
    let machine = Machine::here();
    let mut rows = Vec::new();
    let mut bus_n = 0;
    let n = args.warmup + args.samples;
    for &pattern in &args.patterns {
        let steps = samples::record(&scenario, pattern.working_rate_hz(), n);
        let tag = pattern.to_string().replace(' ', "");
        let p = pattern.to_string();
        let warmup = args.warmup;
        if args.baselines {
            let d = sub_dir(&dir, &format!("{tag}-floor"))?;
            rows.push(attempts(args, &mut bus_n, report::FLOOR, pattern, || {
                let mut floor = Iox2Pair::start(&exe, true, &d)?;
                let o = measure(report::FLOOR, pattern, &mut floor, &steps, warmup)?;
                floor.stop();
                Ok(Row::new(&p, report::FLOOR, &o, None))
            })?);
            let d = sub_dir(&dir, &format!("{tag}-event"))?;
            rows.push(attempts(args, &mut bus_n, report::IOX2_EVENT, pattern, || {
                let mut event = Iox2Pair::start(&exe, false, &d)?;
                let o = measure(report::IOX2_EVENT, pattern, &mut event, &steps, warmup)?;
                event.stop();
                Ok(Row::new(&p, report::IOX2_EVENT, &o, None))
            })?);
            let d = sub_dir(&dir, &format!("{tag}-uds"))?;
            rows.push(attempts(args, &mut bus_n, report::UDS, pattern, || {
                let mut uds = UdsPair::start(&exe, &d)?;
                let o = measure(report::UDS, pattern, &mut uds, &steps, warmup)?;
                uds.stop();
                Ok(Row::new(&p, report::UDS, &o, None))
            })?);
        }
        for &strategy in &args.strategies {
            let label = format!("ours/{}", strategy.name());
            let d = sub_dir(&dir, &format!("{tag}-{}", strategy.name()))?;
            rows.push(attempts(args, &mut bus_n, &label, pattern, || {
                let mut ours = Ours::start(&service_bin, &scenario, pattern, strategy, &d)?;
                let o = measure(&label, pattern, &mut ours, &steps, warmup)?;
                let status = ours.status_after(monotonic_ns(), Duration::from_millis(2_500));
                if !ours.stop() {
                    tracing::warn!("{label}: the service had to be killed");
                }
                let counters = status.as_ref().map(ServiceCounters::from);
                Ok(Row::new(&p, &label, &o, counters))
            })?);
        }
    }
    let ratios = report::ratios(&rows);
    println!(
        "ssgc-bench latency: {} · {} CPUs · {} · esg publish → reply receive, µs (HDR)",
        machine.date_utc, machine.nproc, machine.cpu_model
    );
    println!("{}", report::table(&rows));
    println!("{}", report::ratio_table(&ratios));
    println!("service's own counters (last status of each run), µs");
    println!("{}", report::counters_table(&rows));
    if let Some(path) = &args.json {
        let json = serde_json::json!({
            "benchmark": "latency",
            "machine": machine,
            "samples_per_pattern": args.samples,
            "warmup": args.warmup,
            "scenario": args.scenario,
            "rows": rows,
            "ratios": ratios,
        });
        let text = serde_json::to_string_pretty(&json)?;
        std::fs::write(path, text)
            .map_err(BenchError::io(format!("cannot write {}", path.display())))?;
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
