//! How the service waits for samples: the service config's `runtime.wait_strategy` and the
//! scenario's `[service] wait_strategy`.

use serde::{Deserialize, Serialize};

/// How the service waits for samples.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WaitStrategy {
    /// Sleep on iceoryx2 events: no CPU when idle.
    #[default]
    Event,
    /// Sleep until shortly before the next sample is due (the working rate is known), warm
    /// the core's caches, poll a bounded window, else wait for the event: near the busy
    /// strategy's latency for a few per cent of a core at 100 Hz (BENCHMARKS.md).
    Hybrid,
    /// Poll continuously: lowest latency, one core busy.
    Busy,
}

impl WaitStrategy {
    /// Every strategy, in the order of the docs.
    pub const ALL: [WaitStrategy; 3] = [
        WaitStrategy::Event,
        WaitStrategy::Hybrid,
        WaitStrategy::Busy,
    ];

    /// The spelling in TOML files and on command lines.
    pub fn as_str(self) -> &'static str {
        match self {
            WaitStrategy::Event => "event",
            WaitStrategy::Hybrid => "hybrid",
            WaitStrategy::Busy => "busy",
        }
    }

    /// The same as [`as_str`](Self::as_str).
    pub fn name(self) -> &'static str {
        self.as_str()
    }
}

impl std::fmt::Display for WaitStrategy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for WaitStrategy {
    type Err = String;

    /// The TOML spelling, e.g. `"hybrid"`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        WaitStrategy::ALL
            .into_iter()
            .find(|w| w.as_str() == s)
            .ok_or_else(|| format!("`{s}` is not a wait strategy (event, hybrid, busy)"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spellings_round_trip() {
        for w in WaitStrategy::ALL {
            assert_eq!(w.as_str().parse::<WaitStrategy>(), Ok(w));
            let text = toml::to_string(&std::collections::BTreeMap::from([("w", w)])).unwrap();
            assert_eq!(text.trim(), format!("w = \"{w}\""));
        }
        assert!("spin".parse::<WaitStrategy>().is_err());
    }
}
