//! A process's memory as Linux reports it in `/proc/<pid>/status` (the fuzzer's bound, the
//! soak's samples).

/// A `kB` field of `/proc/<process>/status` (`process`: a pid or `self`), KiB, where readable.
pub fn status_kib(process: &str, field: &str) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{process}/status")).ok()?;
    let line = s.lines().find(|l| l.split(':').next() == Some(field))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_own_memory_is_readable() {
        let me = std::process::id().to_string();
        let rss = status_kib(&me, "VmRSS").unwrap();
        let peak = status_kib("self", "VmHWM").unwrap();
        assert!(rss > 0 && peak >= rss, "{rss} {peak}");
        assert_eq!(status_kib(&u32::MAX.to_string(), "VmRSS"), None);
        assert_eq!(status_kib("self", "NoSuchField"), None);
    }
}
