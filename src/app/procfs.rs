//! A process's memory and CPU time as Linux reports them in `/proc/<pid>/status` and
//! `/proc/<pid>/stat` (the fuzzer's bound, the soak's samples, the scale run's table).

/// A `kB` field of `/proc/<process>/status` (`process`: a pid or `self`), KiB, where readable.
pub fn status_kib(process: &str, field: &str) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{process}/status")).ok()?;
    let line = s.lines().find(|l| l.split(':').next() == Some(field))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Clock ticks per second of `/proc/<pid>/stat`'s times (`USER_HZ`, fixed at 100 in the Linux
/// ABI).
pub const TICKS_PER_S: f64 = 100.0;

/// The CPU time a process (a pid or `self`) has used, user and system, in clock ticks.
pub fn cpu_ticks(process: &str) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{process}/stat")).ok()?;
    stat_cpu_ticks(&s)
}

/// `utime + stime` of a `/proc/<pid>/stat` line: fields 14 and 15, counted after the command
/// name's closing parenthesis (the name may hold spaces and parentheses).
fn stat_cpu_ticks(stat: &str) -> Option<u64> {
    let rest = &stat[stat.rfind(')')? + 1..];
    let mut f = rest.split_whitespace().skip(11);
    let utime: u64 = f.next()?.parse().ok()?;
    let stime: u64 = f.next()?.parse().ok()?;
    Some(utime + stime)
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

    #[test]
    fn cpu_ticks_are_read_after_the_command_name() {
        let line = "42 (a (b) c) S 1 42 42 0 -1 4194304 100 0 0 0 17 5 0 0 20 0 1 0 9 1000 50";
        assert_eq!(stat_cpu_ticks(line), Some(22));
        assert_eq!(stat_cpu_ticks("42 (x) S 1"), None);
        let before = cpu_ticks("self").unwrap();
        let t0 = std::time::Instant::now();
        let mut x = 0u64;
        while t0.elapsed() < std::time::Duration::from_millis(200) {
            x = std::hint::black_box(x.wrapping_add(1));
        }
        assert!(cpu_ticks("self").unwrap() > before, "CPU time counted");
    }
}
