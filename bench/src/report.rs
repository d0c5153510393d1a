//! The latency table, the ratios against the targets of issue 4, and the JSON report.

use serde::Serialize;

use bus_schema::StatusSample;

use crate::driver::Outcome;

/// Name of the floor baseline (a).
pub const FLOOR: &str = "iox2 busy (floor)";
/// Name of the event baseline (b).
pub const IOX2_EVENT: &str = "iox2 event";
/// Name of the socket baseline (c).
pub const UDS: &str = "uds + bincode";

/// Target: ours p50 ≤ this × the floor's p50 (at 100 Hz).
pub const TARGET_P50_OVER_FLOOR: f64 = 3.0;
/// Target: ours p99 ≤ this × the UDS pipeline's p99 (at 100 Hz).
pub const TARGET_P99_OVER_UDS: f64 = 0.5;
/// Target: service CPU ≤ this % of one core (at 100 Hz).
pub const TARGET_CPU_PERCENT: f64 = 5.0;

/// The service's own counters (its last status of the pattern), µs.
#[derive(Debug, Clone, Serialize)]
pub struct ServiceCounters {
    pub esg_processed: u64,
    pub deadline_misses: u64,
    pub step_p50_us: f64,
    pub step_p99_us: f64,
    pub step_max_us: f64,
    pub update_p50_us: f64,
    pub update_p99_us: f64,
    pub update_max_us: f64,
}

impl From<&StatusSample> for ServiceCounters {
    fn from(s: &StatusSample) -> Self {
        let us = |ns: u64| ns as f64 * 1e-3;
        ServiceCounters {
            esg_processed: s.esg_processed,
            deadline_misses: s.deadline_misses,
            step_p50_us: us(s.step_p50_ns),
            step_p99_us: us(s.step_p99_ns),
            step_max_us: us(s.step_max_ns),
            update_p50_us: us(s.update_p50_ns),
            update_p99_us: us(s.update_p99_ns),
            update_max_us: us(s.update_max_ns),
        }
    }
}

impl ServiceCounters {
    /// The counters of two service runs: counts added, p50 of the later, p99 and max the worst.
    pub fn merge(&mut self, later: &ServiceCounters) {
        self.esg_processed += later.esg_processed;
        self.deadline_misses += later.deadline_misses;
        self.step_p50_us = later.step_p50_us;
        self.update_p50_us = later.update_p50_us;
        self.step_p99_us = self.step_p99_us.max(later.step_p99_us);
        self.step_max_us = self.step_max_us.max(later.step_max_us);
        self.update_p99_us = self.update_p99_us.max(later.update_p99_us);
        self.update_max_us = self.update_max_us.max(later.update_max_us);
    }
}

/// One pipeline in one pattern.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub pattern: String,
    pub pipeline: String,
    /// Latencies recorded.
    pub samples: u64,
    /// Samples sent in the measured window.
    pub sent: u64,
    pub lost: u64,
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    /// CPU of the second process (the service or the relay), % of one core.
    pub cpu_percent: Option<f64>,
    pub wall_s: f64,
    pub service: Option<ServiceCounters>,
    /// Hybrid strategy only: where the service took its ESG samples (summed over the rounds).
    pub wait_split: Option<WaitSplit>,
    /// A compiler or stress test ran during the measurement (after every attempt).
    pub disturbed: bool,
    /// The processes that disturbed it (`pid name (CPU)`).
    pub disturbed_by: Vec<String>,
    /// 1-minute load average at the end.
    pub loadavg: Option<f64>,
}

impl Row {
    pub fn new(
        pattern: &str,
        pipeline: &str,
        o: &Outcome,
        service: Option<ServiceCounters>,
    ) -> Row {
        let q = |p: f64| o.histogram.value_at_quantile(p) as f64 * 1e-3;
        Row {
            pattern: pattern.to_string(),
            pipeline: pipeline.to_string(),
            samples: o.histogram.len(),
            sent: o.measured,
            lost: o.lost,
            p50_us: q(0.5),
            p90_us: q(0.9),
            p99_us: q(0.99),
            p999_us: q(0.999),
            max_us: o.histogram.max() as f64 * 1e-3,
            cpu_percent: o.peer_cpu_percent(),
            wall_s: o.wall_s,
            service,
            wait_split: None,
            disturbed: false,
            disturbed_by: Vec::new(),
            loadavg: std::fs::read_to_string("/proc/loadavg")
                .ok()
                .and_then(|t| t.split_whitespace().next()?.parse().ok()),
        }
    }
}

/// Ours against the baselines of the same pattern.
#[derive(Debug, Clone, Serialize)]
pub struct Ratio {
    pub pattern: String,
    pub pipeline: String,
    pub p50_over_floor: Option<f64>,
    pub p99_over_uds: Option<f64>,
    pub cpu_percent: Option<f64>,
    pub lost: u64,
    /// Only at 100 Hz, where issue 4 sets the targets.
    pub targets_apply: bool,
    pub p50_target_met: Option<bool>,
    pub p99_target_met: Option<bool>,
    pub cpu_target_met: Option<bool>,
}

/// The ratios of every `ours/…` row.
pub fn ratios(rows: &[Row]) -> Vec<Ratio> {
    let find = |pattern: &str, name: &str| {
        rows.iter()
            .find(|r| r.pattern == pattern && r.pipeline == name)
    };
    rows.iter()
        .filter(|r| r.pipeline.starts_with("ours/"))
        .map(|r| {
            let p50_over_floor = find(&r.pattern, FLOOR).map(|f| r.p50_us / f.p50_us);
            let p99_over_uds = find(&r.pattern, UDS).map(|u| r.p99_us / u.p99_us);
            let targets_apply = r.pattern == "100 Hz";
            let when = |b: Option<bool>| b.filter(|_| targets_apply);
            Ratio {
                pattern: r.pattern.clone(),
                pipeline: r.pipeline.clone(),
                p50_over_floor,
                p99_over_uds,
                cpu_percent: r.cpu_percent,
                lost: r.lost,
                targets_apply,
                p50_target_met: when(p50_over_floor.map(|x| x <= TARGET_P50_OVER_FLOOR)),
                p99_target_met: when(p99_over_uds.map(|x| x <= TARGET_P99_OVER_UDS)),
                cpu_target_met: when(r.cpu_percent.map(|c| c <= TARGET_CPU_PERCENT)),
            }
        })
        .collect()
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".to_string(), |x| format!("{x:.digits$}"))
}

/// The latency table (µs).
pub fn table(rows: &[Row]) -> String {
    let mut out = format!(
        "{:<8} {:<18} {:>8} {:>8} {:>8} {:>8} {:>9} {:>10} {:>7} {:>5} {:>6}\n",
        "pattern",
        "pipeline",
        "p50",
        "p90",
        "p99",
        "p99.9",
        "max",
        "samples",
        "lost",
        "cpu%",
        "note"
    );
    for r in rows {
        out += &format!(
            "{:<8} {:<18} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>9.1} {:>10} {:>7} {:>5} {:>6}\n",
            r.pattern,
            r.pipeline,
            r.p50_us,
            r.p90_us,
            r.p99_us,
            r.p999_us,
            r.max_us,
            r.samples,
            r.lost,
            opt(r.cpu_percent, 1),
            if r.disturbed { "noisy" } else { "" },
        );
    }
    out
}

/// The ratio table with the 100 Hz targets.
pub fn ratio_table(ratios: &[Ratio]) -> String {
    let verdict = |met: Option<bool>| match met {
        Some(true) => "met",
        Some(false) => "MISSED",
        None => "",
    };
    let mut out = format!(
        "{:<8} {:<14} {:>13} {:>7} {:>11} {:>7} {:>6} {:>7}\n",
        "pattern", "pipeline", "p50/floor", "(≤3)", "p99/uds", "(≤0.5)", "cpu%", "(≤5)"
    );
    for r in ratios {
        out += &format!(
            "{:<8} {:<14} {:>13} {:>7} {:>11} {:>7} {:>6} {:>7}\n",
            r.pattern,
            r.pipeline,
            opt(r.p50_over_floor, 2),
            verdict(r.p50_target_met),
            opt(r.p99_over_uds, 2),
            verdict(r.p99_target_met),
            opt(r.cpu_percent, 1),
            verdict(r.cpu_target_met),
        );
    }
    out
}

/// The service's own cycle-time counters per `ours/…` row.
pub fn counters_table(rows: &[Row]) -> String {
    let mut out = format!(
        "{:<8} {:<14} {:>9} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}\n",
        "pattern",
        "pipeline",
        "processed",
        "misses",
        "step50",
        "step99",
        "stepmax",
        "upd50",
        "upd99",
        "updmax"
    );
    for r in rows {
        if let Some(s) = &r.service {
            out += &format!(
                "{:<8} {:<14} {:>9} {:>8} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>8.1}\n",
                r.pattern,
                r.pipeline,
                s.esg_processed,
                s.deadline_misses,
                s.step_p50_us,
                s.step_p99_us,
                s.step_max_us,
                s.update_p50_us,
                s.update_p99_us,
                s.update_max_us
            );
        }
    }
    out
}

/// Where the hybrid wait strategy took its ESG samples, from the line it logs at shutdown.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct WaitSplit {
    /// Found by polling the window around the predicted time.
    pub by_poll: u64,
    /// Taken on a wake-up of the sleep before the window (an event came first).
    pub on_waking: u64,
    /// Taken after the WaitSet fallback (the sample came after the window).
    pub after_waitset: u64,
}

impl WaitSplit {
    /// Parses `hybrid wait: ESG samples taken A by polling, B on waking from the sleep, C
    /// after the WaitSet` out of a service log.
    pub fn from_log(log: &str) -> Option<WaitSplit> {
        let line = log
            .lines()
            .rev()
            .find(|l| l.contains("hybrid wait: ESG samples taken"))?;
        let after = line.split("taken").nth(1)?;
        let numbers: Vec<u64> = after
            .split(|c: char| !c.is_ascii_digit())
            .filter_map(|t| t.parse().ok())
            .collect();
        match numbers[..] {
            [by_poll, on_waking, after_waitset, ..] => Some(WaitSplit {
                by_poll,
                on_waking,
                after_waitset,
            }),
            _ => None,
        }
    }

    pub fn merge(&mut self, o: &WaitSplit) {
        self.by_poll += o.by_poll;
        self.on_waking += o.on_waking;
        self.after_waitset += o.after_waitset;
    }
}

/// The hybrid rows' [`WaitSplit`].
pub fn wait_split_table(rows: &[Row]) -> String {
    let mut out = format!(
        "{:<8} {:<14} {:>9} {:>9} {:>9}\n",
        "pattern", "pipeline", "by poll", "on wake", "waitset"
    );
    for r in rows {
        if let Some(s) = &r.wait_split {
            out += &format!(
                "{:<8} {:<14} {:>9} {:>9} {:>9}\n",
                r.pattern, r.pipeline, s.by_poll, s.on_waking, s.after_waitset
            );
        }
    }
    out
}

/// The machine: `nproc`, the CPU model, the date.
#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    pub nproc: usize,
    pub cpu_model: String,
    pub date_utc: String,
}

impl Machine {
    pub fn here() -> Machine {
        let cpu_model = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|t| {
                t.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split(':').nth(1))
                    .map(|m| m.trim().to_string())
            })
            .unwrap_or_else(|| "unknown".to_string());
        Machine {
            nproc: std::thread::available_parallelism().map_or(0, |n| n.get()),
            cpu_model,
            date_utc: ssgc_service::files::format_utc(bus_schema::utc_now_ns()),
        }
    }
}
