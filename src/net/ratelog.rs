//! Counted, rate-limited log lines for bad network input: the first occurrence of a kind is
//! logged at once, later ones at most once per interval with the count since the last line.

use std::collections::HashMap;
use std::time::{Duration, Instant};

/// A configured `log_interval_s` as the limiter's interval: clamped to 0.01…3600 s, not a
/// number read as 0.01 s.
pub fn interval(seconds: f64) -> Duration {
    Duration::from_secs_f64(if seconds.is_nan() {
        0.01
    } else {
        seconds.clamp(0.01, 3600.0)
    })
}

#[derive(Debug)]
pub struct RateLimitedLog {
    interval: Duration,
    kinds: HashMap<String, (Instant, u64, bool)>,
}

impl RateLimitedLog {
    pub fn new(interval: Duration) -> Self {
        Self {
            interval,
            kinds: HashMap::new(),
        }
    }

    /// The least time between two lines of one kind.
    pub fn interval(&self) -> Duration {
        self.interval
    }

    /// Records one occurrence; returns the line to log now, if any.
    pub fn record(&mut self, kind: &str, detail: &str, now: Instant) -> Option<String> {
        let e = self
            .kinds
            .entry(kind.to_string())
            .or_insert((now, 0, false));
        e.1 += 1;
        if !e.2 {
            e.2 = true;
            e.0 = now;
            let n = e.1;
            e.1 = 0;
            return Some(format!("{kind}: {detail} (1st; {n} so far)"));
        }
        if now.saturating_duration_since(e.0) >= self.interval {
            let n = e.1;
            e.0 = now;
            e.1 = 0;
            return Some(format!(
                "{kind}: {n} more in the last {:.0?}; latest: {detail}",
                self.interval
            ));
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn logs_first_then_at_most_once_per_interval() {
        let t0 = Instant::now();
        let mut l = RateLimitedLog::new(Duration::from_secs(1));
        assert!(l.record("bad", "x", t0).is_some());
        let lines = (1..1000)
            .filter_map(|i| l.record("bad", "x", t0 + Duration::from_millis(i)))
            .count();
        assert_eq!(lines, 0);
        let line = l
            .record("bad", "x", t0 + Duration::from_millis(1001))
            .unwrap();
        assert!(line.contains("1000 more"), "{line}");
        assert!(l.record("other", "y", t0).is_some());
    }
}
