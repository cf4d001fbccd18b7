//! `eagermot fuzz`: a structure-aware mutation fuzzer for every decoder of untrusted input, on
//! stable Rust. Each target's seeds are real inputs of its kind (targets.rs); each input is a
//! seed with one to four mutations (mutate.rs). A panic, an input slower than the hang bound,
//! or a peak memory over the bound is a finding: the input is written to the output folder
//! and the command fails. An input's time is the CPU time of the thread that decodes it, so a
//! loaded machine (a build beside the fuzzer) does not make hangs of inputs that are not.

pub mod mutate;
pub mod targets;

use crate::dataset::sim::rng::Rng;
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use targets::Target;

/// What to run.
#[derive(Debug, Clone)]
pub struct FuzzOptions {
    /// Inputs per target.
    pub inputs: u64,
    pub seed: u64,
    /// Only these targets (all when empty).
    pub only: Vec<String>,
    /// A KITTI tracking folder for the KITTI targets (left out when `None`).
    pub kitti: Option<PathBuf>,
    /// Where the simulated seeds and the findings go.
    pub out: PathBuf,
    /// An input that takes more CPU time than this is a hang.
    pub hang: Duration,
    /// Peak resident memory of the process over this is a finding, bytes.
    pub max_rss: u64,
}

/// One target's run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TargetReport {
    pub name: String,
    pub inputs: u64,
    pub accepted: u64,
    pub rejected: u64,
    pub panics: u64,
    pub hangs: u64,
    /// 1 when the process's peak memory first went over the bound during this target (the
    /// input that took it there is kept; the peak only grows, so later ones are not told).
    pub memory: u64,
    /// The slowest input (CPU time of the decoding thread).
    pub slowest: Duration,
    pub elapsed: Duration,
    /// The process's peak resident memory after this target (it only grows: the first
    /// target after which it jumps is the one that took it), bytes.
    pub peak_rss: Option<u64>,
}

impl TargetReport {
    pub fn findings(&self) -> u64 {
        self.panics + self.hangs + self.memory
    }
}

/// Runs every selected target; the reports, and the peak resident memory (bytes, where the
/// system tells it).
pub fn run(o: &FuzzOptions, mut progress: impl FnMut(&TargetReport)) -> Result<Vec<TargetReport>> {
    std::fs::create_dir_all(&o.out).map_err(|e| Error::io(&o.out, e))?;
    let all = targets::all(o.kitti.as_deref(), &o.out)?;
    let unknown: Vec<&String> = (o.only.iter())
        .filter(|n| !all.iter().any(|t| t.name == n.as_str()))
        .collect();
    if !unknown.is_empty() {
        let names: Vec<&str> = all.iter().map(|t| t.name).collect();
        return Err(Error::Usage(format!(
            "unknown fuzz target(s) {unknown:?}; the targets: {}",
            names.join(", ")
        )));
    }
    let chosen = all
        .iter()
        .filter(|t| o.only.is_empty() || o.only.iter().any(|n| n == t.name));
    let mut out = Vec::new();
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let mut over = false;
    for (k, t) in chosen.enumerate() {
        let mut rng = Rng::stream(o.seed, k as u64, 0);
        let mut r = fuzz_target(t, o, &mut rng, &mut over);
        r.peak_rss = peak_rss();
        progress(&r);
        out.push(r);
    }
    std::panic::set_hook(hook);
    Ok(out)
}

/// `o.inputs` mutated inputs through one target.
/// `over`: the memory bound was passed already (by this target or an earlier one).
fn fuzz_target(t: &Target, o: &FuzzOptions, rng: &mut Rng, over: &mut bool) -> TargetReport {
    let mut r = TargetReport {
        name: t.name.to_string(),
        ..TargetReport::default()
    };
    let t0 = Instant::now();
    for i in 0..o.inputs {
        let input = if t.seeds.is_empty() {
            Vec::new()
        } else if i < t.seeds.len() as u64 {
            t.seeds[i as usize].clone()
        } else {
            let seed = &t.seeds[mutate::below(rng, t.seeds.len())];
            let other = &t.seeds[mutate::below(rng, t.seeds.len())];
            mutate::mutate(rng, t.shape, seed, other)
        };
        let s = cpu_time::ThreadTime::now();
        let result = std::panic::catch_unwind(|| (t.run)(&input));
        let took = s.elapsed();
        r.inputs += 1;
        r.slowest = r.slowest.max(took);
        match result {
            Ok(true) => r.accepted += 1,
            Ok(false) => r.rejected += 1,
            Err(_) => {
                r.panics += 1;
                keep_finding(&o.out, t.name, "panic", r.panics, &input);
            }
        }
        if took > o.hang {
            r.hangs += 1;
            keep_finding(&o.out, t.name, "hang", r.hangs, &input);
        }
        if !*over && peak_rss().is_some_and(|b| b > o.max_rss) {
            *over = true;
            r.memory = 1;
            keep_finding(&o.out, t.name, "memory", 1, &input);
        }
    }
    r.elapsed = t0.elapsed();
    r
}

/// Writes a finding's input to `<out>/<target>-<kind>-<n>.bin` (the first ten of a kind).
fn keep_finding(out: &Path, target: &str, kind: &str, n: u64, input: &[u8]) {
    if n <= 10 {
        let path = out.join(format!("{target}-{kind}-{n}.bin"));
        if let Err(e) = std::fs::write(&path, input) {
            tracing::warn!("{}: {e}", path.display());
        }
    }
}

/// The process's peak resident memory, bytes (`VmHWM` of /proc/self/status), where known.
pub fn peak_rss() -> Option<u64> {
    crate::app::procfs::status_kib("self", "VmHWM").map(|kb| kb * 1024)
}

/// The reports as a Markdown table.
pub fn table(reports: &[TargetReport]) -> String {
    let mut s = String::from(
        "| target | inputs | accepted | rejected | panics | hangs | over memory | slowest | time | peak memory |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in reports {
        let rss = r
            .peak_rss
            .map_or("?".to_string(), |b| format!("{} MiB", b >> 20));
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {:.2} ms | {:.1} s | {rss} |\n",
            r.name,
            r.inputs,
            r.accepted,
            r.rejected,
            r.panics,
            r.hangs,
            r.memory,
            r.slowest.as_secs_f64() * 1e3,
            r.elapsed.as_secs_f64()
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::mutate::Shape;
    use super::*;

    fn options(out: &Path) -> FuzzOptions {
        FuzzOptions {
            inputs: 2000,
            seed: 1,
            only: vec![],
            kitti: None,
            out: out.to_path_buf(),
            hang: Duration::from_secs(1),
            max_rss: 1 << 30,
        }
    }

    /// A decoder that panics on some inputs is caught: counted, its input kept, and the run
    /// goes on to the end.
    #[test]
    fn a_panicking_decoder_is_a_finding_and_the_run_goes_on() {
        let out = std::env::temp_dir().join(format!("eagermot-fuzz-unit-{}", std::process::id()));
        std::fs::create_dir_all(&out).unwrap();
        let t = Target {
            name: "picky",
            shape: Shape::Text,
            seeds: vec![b"1 2 3\n".to_vec()],
            run: |b| {
                assert!(!b.contains(&b'n'), "an n");
                b.starts_with(b"1")
            },
        };
        let hook = std::panic::take_hook();
        std::panic::set_hook(Box::new(|_| {}));
        let r = fuzz_target(&t, &options(&out), &mut Rng::new(5), &mut false);
        std::panic::set_hook(hook);
        assert_eq!(r.inputs, 2000);
        assert!(r.panics > 0 && r.accepted > 0 && r.rejected > 0, "{r:?}");
        assert_eq!(r.accepted + r.rejected + r.panics, 2000);
        let kept = std::fs::read(out.join("picky-panic-1.bin")).unwrap();
        assert!(kept.contains(&b'n'));
        std::fs::remove_dir_all(&out).ok();
    }

    /// A busy input over the hang bound is a hang, counted and kept; the bound is CPU time,
    /// so a decoder that only waits (a sleep, here) is not one.
    #[test]
    fn a_slow_input_is_a_hang_in_cpu_time() {
        let out = std::env::temp_dir().join(format!("eagermot-fuzz-hang-{}", std::process::id()));
        std::fs::create_dir_all(&out).unwrap();
        let t = |run: fn(&[u8]) -> bool| Target {
            name: "slow",
            shape: Shape::Text,
            seeds: vec![b"spin".to_vec()],
            run,
        };
        let o = FuzzOptions {
            inputs: 3,
            hang: Duration::from_millis(20),
            ..options(&out)
        };
        // Busy for 40 ms of this thread's CPU time (not wall-clock time: on a loaded machine
        // 40 ms of wall-clock time can hold less than the 20 ms bound of CPU).
        let busy = t(|b| {
            let s = cpu_time::ThreadTime::now();
            let mut x = 0u64;
            while s.elapsed() < Duration::from_millis(40) {
                x = std::hint::black_box(x.wrapping_add(b.len() as u64));
            }
            x > 0
        });
        let r = fuzz_target(&busy, &o, &mut Rng::new(5), &mut false);
        assert_eq!(r.hangs, 3, "{r:?}");
        assert!(r.slowest >= Duration::from_millis(20), "{r:?}");
        assert!(out.join("slow-hang-1.bin").exists());
        let sleepy = t(|_| {
            std::thread::sleep(Duration::from_millis(40));
            true
        });
        let r = fuzz_target(&sleepy, &o, &mut Rng::new(5), &mut false);
        assert_eq!((r.hangs, r.accepted), (0, 3), "{r:?}");
        std::fs::remove_dir_all(&out).ok();
    }
}
