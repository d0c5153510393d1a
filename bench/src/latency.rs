//! `ssgc-bench latency`: per pattern, the baselines and ssgc-service with each wait strategy,
//! interleaved in rounds (every pipeline measures samples/rounds samples per round, in turn),
//! every pipeline on a bus of its own (`SSGC_IOX2_PREFIX`) and with a fresh second process.
//! Interleaving spreads the noise of the shared machine over all pipelines, so that the ratios
//! of one run compare like with like.

use std::path::{Path, PathBuf};
use std::time::Duration;

use bus_schema::monotonic_ns;
use bus_schema::ports::PREFIX_ENV;
use sensors_sim::scenario::Scenario;

use crate::cli::{LatencyArgs, Pattern, Producer, Strategy};
use crate::driver::{drive, Outcome};
use crate::error::BenchError;
use crate::iox2_pair::Iox2Pair;
use crate::ours::Ours;
use crate::quiet::{self, Watch};
use crate::report::{self, Machine, Row, ServiceCounters, WaitSplit};
use crate::samples::{self, Step};
use crate::uds_pair::UdsPair;

/// One pipeline of the comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pipeline {
    Floor,
    Iox2Event,
    Uds,
    Ours(Strategy),
}

impl Pipeline {
    fn label(self) -> String {
        match self {
            Pipeline::Floor => report::FLOOR.to_string(),
            Pipeline::Iox2Event => report::IOX2_EVENT.to_string(),
            Pipeline::Uds => report::UDS.to_string(),
            Pipeline::Ours(s) => format!("ours/{}", s.name()),
        }
    }

    fn tag(self) -> &'static str {
        match self {
            Pipeline::Floor => "floor",
            Pipeline::Iox2Event => "event",
            Pipeline::Uds => "uds",
            Pipeline::Ours(s) => s.name(),
        }
    }
}

/// What a run needs besides the pattern.
struct Context<'a> {
    exe: &'a Path,
    service_bin: &'a Path,
    scenario: &'a Scenario,
    warmup: u64,
    producer: Producer,
}

/// The accumulated result of one pipeline over the rounds.
#[derive(Default)]
struct Accumulated {
    outcome: Option<Outcome>,
    counters: Option<ServiceCounters>,
    wait_split: Option<WaitSplit>,
    disturbed_by: Vec<String>,
}

/// What one measurement gave.
struct Measured {
    outcome: Outcome,
    counters: Option<ServiceCounters>,
    wait_split: Option<WaitSplit>,
}

/// A fresh bus for the next pipeline: a resource prefix of its own, inherited by the peer.
fn fresh_bus(n: &mut u32) {
    *n += 1;
    let prefix = format!("ssgcb{}n{}_", std::process::id(), n);
    // Single-threaded at this point (no Watch running); the peers inherit it.
    std::env::set_var(PREFIX_ENV, prefix);
}

fn create_dir(d: &Path) -> Result<(), BenchError> {
    std::fs::create_dir_all(d).map_err(BenchError::io(format!("cannot create {}", d.display())))
}

/// One measurement of `pipeline`: start its second process, drive, stop.
fn once(
    ctx: &Context<'_>,
    pipeline: Pipeline,
    pattern: Pattern,
    steps: &[Step],
    dir: &Path,
) -> Result<Measured, BenchError> {
    let warmup = ctx.warmup;
    let plain = |outcome| Measured {
        outcome,
        counters: None,
        wait_split: None,
    };
    match pipeline {
        Pipeline::Floor | Pipeline::Iox2Event => {
            let mut pair = Iox2Pair::start(ctx.exe, pipeline == Pipeline::Floor, dir)?;
            let o = drive(&mut pair, steps, warmup, pattern, ctx.producer)?;
            pair.stop();
            Ok(plain(o))
        }
        Pipeline::Uds => {
            let mut pair = UdsPair::start(ctx.exe, dir)?;
            let o = drive(&mut pair, steps, warmup, pattern, ctx.producer)?;
            pair.stop();
            Ok(plain(o))
        }
        Pipeline::Ours(strategy) => {
            let mut ours = Ours::start(ctx.service_bin, ctx.scenario, pattern, strategy, dir)?;
            let o = drive(&mut ours, steps, warmup, pattern, ctx.producer)?;
            let status = ours.status_after(monotonic_ns(), Duration::from_millis(2_500));
            if !ours.stop() {
                tracing::warn!("{}: the service had to be killed", pipeline.label());
            }
            // The service logs its split at shutdown.
            let wait_split = std::fs::read_to_string(dir.join("service.log"))
                .ok()
                .and_then(|log| WaitSplit::from_log(&log));
            Ok(Measured {
                outcome: o,
                counters: status.as_ref().map(ServiceCounters::from),
                wait_split,
            })
        }
    }
}

/// Runs the benchmark; prints the tables and writes `--json`.
pub fn run(args: &LatencyArgs) -> Result<(), BenchError> {
    let exe = std::env::current_exe().map_err(BenchError::io("cannot find ssgc-bench"))?;
    let service_bin = exe.with_file_name("ssgc-service");
    if !service_bin.is_file() {
        return Err(BenchError::MissingBinary { path: service_bin });
    }
    let scenario = Scenario::load(&args.scenario)?;
    // Before pinning: `available_parallelism` counts only the CPUs of the affinity mask.
    let machine = Machine::here();
    if args.pin {
        crate::peer::pin(0, 1)?;
    }
    let dir: PathBuf = std::env::temp_dir().join(format!("ssgc-bench-{}", std::process::id()));
    create_dir(&dir)?;
    let ctx = Context {
        exe: &exe,
        service_bin: &service_bin,
        scenario: &scenario,
        warmup: args.warmup,
        producer: args.producer,
    };
    let mut pipelines = Vec::new();
    if args.baselines {
        pipelines.extend([Pipeline::Floor, Pipeline::Iox2Event, Pipeline::Uds]);
    }
    pipelines.extend(args.strategies.iter().map(|&s| Pipeline::Ours(s)));
    let rounds = args.rounds.max(1);
    let per_round = args.samples.div_ceil(rounds);
    let mut rows = Vec::new();
    let mut bus_n = 0;
    for &pattern in &args.patterns {
        let steps = samples::record(
            &scenario,
            pattern.working_rate_hz(),
            args.warmup + per_round,
        );
        let mut acc: Vec<Accumulated> = pipelines.iter().map(|_| Accumulated::default()).collect();
        for round in 1..=rounds {
            for (pipeline, acc) in pipelines.iter().zip(acc.iter_mut()) {
                let d = dir.join(format!(
                    "{}-{}-{round}",
                    pattern.to_string().replace(' ', ""),
                    pipeline.tag()
                ));
                create_dir(&d)?;
                if args.quiet_wait_s > 0 {
                    quiet::wait_quiet(Duration::from_secs(args.quiet_wait_s));
                }
                fresh_bus(&mut bus_n);
                let watch = Watch::start();
                let result = once(&ctx, *pipeline, pattern, &steps, &d);
                let seen = watch.finish();
                let Measured {
                    outcome: o,
                    counters,
                    wait_split,
                } = result?;
                tracing::info!(
                    "{pattern} round {round}/{rounds} {:<18} p50 {:>8.1} µs  p99 {:>9.1} µs  lost {}  cpu {:.1} %{}{}",
                    pipeline.label(),
                    o.histogram.value_at_quantile(0.5) as f64 * 1e-3,
                    o.histogram.value_at_quantile(0.99) as f64 * 1e-3,
                    o.lost,
                    o.peer_cpu_percent().unwrap_or(f64::NAN),
                    if seen.is_empty() { String::new() } else { format!("  (noisy: {})", seen.join(", ")) },
                    wait_split.map_or(String::new(), |w| format!(
                        "  taken by poll {} on wake {} after waitset {}",
                        w.by_poll, w.on_waking, w.after_waitset
                    ))
                );
                match (&mut acc.wait_split, wait_split) {
                    (Some(total), Some(w)) => total.merge(&w),
                    (None, w) => acc.wait_split = w,
                    (Some(_), None) => {}
                }
                match &mut acc.outcome {
                    Some(total) => total.merge(&o),
                    None => acc.outcome = Some(o),
                }
                match (&mut acc.counters, counters) {
                    (Some(total), Some(c)) => total.merge(&c),
                    (None, c) => acc.counters = c,
                    (Some(_), None) => {}
                }
                acc.disturbed_by.extend(seen);
            }
        }
        for (pipeline, acc) in pipelines.iter().zip(acc) {
            if let Some(o) = &acc.outcome {
                let mut row = Row::new(&pattern.to_string(), &pipeline.label(), o, acc.counters);
                row.wait_split = acc.wait_split;
                row.disturbed = !acc.disturbed_by.is_empty();
                row.disturbed_by = acc.disturbed_by;
                row.disturbed_by.sort();
                row.disturbed_by.dedup();
                rows.push(row);
            }
        }
    }
    let ratios = report::ratios(&rows);
    println!(
        "ssgc-bench latency: {} · {} CPUs · {} · esg publish → reply receive, µs (HDR), {rounds} rounds, producer {:?}{}",
        machine.date_utc,
        machine.nproc,
        machine.cpu_model,
        args.producer,
        if args.pin { ", bench on CPU 0, peers on CPU 1" } else { "" }
    );
    println!("{}", report::table(&rows));
    println!("{}", report::ratio_table(&ratios));
    println!("service's own counters (sum over the rounds; p99 and max the worst round), µs");
    println!("{}", report::counters_table(&rows));
    if rows.iter().any(|r| r.wait_split.is_some()) {
        println!("hybrid wait: where the service took its ESG samples (sum over the rounds)");
        println!("{}", report::wait_split_table(&rows));
    }
    if let Some(path) = &args.json {
        let json = serde_json::json!({
            "benchmark": "latency",
            "machine": machine,
            "samples_per_pattern": args.samples,
            "rounds": rounds,
            "pinned": args.pin,
            "producer": args.producer,
            "warmup_per_round": args.warmup,
            "scenario": args.scenario,
            "rows": rows,
            "ratios": ratios,
        });
        std::fs::write(path, serde_json::to_string_pretty(&json)?)
            .map_err(BenchError::io(format!("cannot write {}", path.display())))?;
    }
    // SSGC_BENCH_KEEP set: keep the run's directory (the service logs) for a diagnosis.
    if std::env::var_os("SSGC_BENCH_KEEP").is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    }
    remove_shm(&format!("ssgcb{}n", std::process::id()));
    Ok(())
}

/// Removes what iceoryx2 leaves in /dev/shm after a clean exit (a `…global_mgmt` file per
/// resource prefix) for the prefixes of this run, which are never used again.
pub fn remove_shm(prefix: &str) {
    let Ok(dir) = std::fs::read_dir("/dev/shm") else {
        return;
    };
    for entry in dir.flatten() {
        if entry.file_name().to_string_lossy().starts_with(prefix) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}
