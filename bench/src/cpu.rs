//! CPU time of a process from `/proc/<pid>/stat` (utime + stime, all threads).

/// CPU seconds (user + system) used so far by `pid`, or `None` if it is gone.
pub fn cpu_seconds(pid: u32) -> Option<f64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) may hold spaces: the fields after it follow the last ')'.
    let rest = &text[text.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // utime and stime are fields 14 and 15 of the whole line, so 11 and 12 after field 3.
    let utime: u64 = fields.get(11)?.parse().ok()?;
    let stime: u64 = fields.get(12)?.parse().ok()?;
    // SAFETY: sysconf only reads a configuration value.
    let ticks = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
    Some((utime + stime) as f64 / ticks)
}

/// CPU use of a process over a window: `(cpu seconds at start, wall ns at start)`.
#[derive(Debug, Clone, Copy)]
pub struct CpuWindow {
    pid: u32,
    cpu_s: f64,
    wall_ns: u64,
}

impl CpuWindow {
    /// Starts a window now.
    pub fn start(pid: u32) -> Self {
        Self {
            pid,
            cpu_s: cpu_seconds(pid).unwrap_or(0.0),
            wall_ns: bus_schema::monotonic_ns(),
        }
    }

    /// CPU seconds used since the start (`None` if the process is gone).
    pub fn cpu_s(&self) -> Option<f64> {
        Some(cpu_seconds(self.pid)? - self.cpu_s)
    }

    /// Wall seconds since the start.
    pub fn elapsed_s(&self) -> f64 {
        (bus_schema::monotonic_ns() - self.wall_ns) as f64 * 1e-9
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn own_cpu_time_is_readable() {
        let t = cpu_seconds(std::process::id()).expect("own /proc/<pid>/stat");
        assert!(t >= 0.0);
        assert!(cpu_seconds(u32::MAX).is_none());
    }
}
