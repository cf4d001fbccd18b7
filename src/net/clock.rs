//! The host's wall clock as the wire states capture and arrival times: nanoseconds since the
//! Unix epoch (docs/wire.md §3).

use std::time::{SystemTime, UNIX_EPOCH};

/// Now, ns since the Unix epoch (0 for a clock set before the epoch).
pub fn wall_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos().min(u128::from(u64::MAX)) as u64)
}
