//! Bounds on what a file's header or an option may make iblbake allocate or run, checked
//! before the work starts: a memory budget (`--max-memory`; by default half the machine's
//! memory) and the ranges of the options a bake takes.

use std::sync::atomic::{AtomicU64, Ordering};

/// The budget set by [`set_max_memory`] (0: the default).
static MAX_MEMORY: AtomicU64 = AtomicU64::new(0);

/// The default budget's share of the machine's memory.
pub const DEFAULT_MEMORY_SHARE: f64 = 0.5;

/// Sets the memory budget in bytes for this process (0: back to the default).
pub fn set_max_memory(bytes: u64) {
    MAX_MEMORY.store(bytes, Ordering::SeqCst);
}

/// The machine's memory in bytes (`/proc/meminfo`'s MemTotal; 8 GiB where it cannot be read).
pub fn machine_memory() -> u64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| {
            let line = t.lines().find(|l| l.starts_with("MemTotal:"))?;
            let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
            Some(kib * 1024)
        })
        .unwrap_or(8 << 30)
}

/// The memory budget in bytes: what [`set_max_memory`] set, else half the machine's memory.
pub fn max_memory() -> u64 {
    match MAX_MEMORY.load(Ordering::SeqCst) {
        0 => (machine_memory() as f64 * DEFAULT_MEMORY_SHARE) as u64,
        b => b,
    }
}

/// Bytes as GiB, MiB or bytes, for messages.
pub fn human(bytes: u64) -> String {
    if bytes >= 1 << 30 {
        format!("{:.1} GiB", bytes as f64 / (1u64 << 30) as f64)
    } else if bytes >= 1 << 20 {
        format!("{:.1} MiB", bytes as f64 / (1u64 << 20) as f64)
    } else {
        format!("{bytes} bytes")
    }
}

/// `Err` naming `what`, its size and the budget when `bytes` (`None`: beyond counting) is
/// over the memory budget.
pub fn check_memory(what: &str, bytes: Option<u64>) -> Result<u64, String> {
    let budget = max_memory();
    match bytes {
        Some(b) if b <= budget => Ok(b),
        Some(b) => Err(format!(
            "{what} needs {}, more than the memory budget of {} (--max-memory)",
            human(b),
            human(budget)
        )),
        None => Err(format!(
            "{what} is beyond counting: more than the memory budget of {} (--max-memory)",
            human(budget)
        )),
    }
}

/// The product of `factors`, `None` on overflow.
pub fn product(factors: &[u64]) -> Option<u64> {
    factors.iter().try_fold(1u64, |a, &b| a.checked_mul(b))
}

/// The most threads a bake takes (`--threads`).
pub const MAX_THREADS: usize = 256;
/// The most samples a texel takes (`--samples`, `lut --samples`): the cap of the error targets.
pub const MAX_SAMPLES: u32 = 1 << 16;
/// The fewest samples a filtered level takes: its error estimate compares `N` with `N/2`.
pub const MIN_SAMPLES: u32 = 16;
/// The largest LUT side (`--lut-size`, `lut --size`).
pub const MAX_LUT_SIZE: usize = 4096;
/// The largest cube face (`--size`, `--irradiance-size`).
pub const MAX_FACE: usize = 8192;
/// The smallest error target `--max-error` takes (below it the sample cap decides).
pub const MIN_MAX_ERROR: f64 = 1e-4;
/// The largest input value: 16 of them times 4 pi, summed in f32, stay below f32's largest.
pub const MAX_INPUT_VALUE: f32 = 1e30;

/// The most LUT texel samples one LUT takes (`size^2 x samples`): about a minute on two cores.
pub const MAX_LUT_WORK: u64 = 1 << 31;

/// Checks a LUT's side and its sampled estimator's count (`None`: the quadrature).
pub fn check_lut(
    size: usize,
    samples: Option<u32>,
    (size_flag, samples_flag): (&str, &str),
) -> Result<(), String> {
    if size == 0 || size > MAX_LUT_SIZE {
        return Err(format!("{size_flag} {size} is outside 1..={MAX_LUT_SIZE}"));
    }
    if let Some(n) = samples {
        let work = (size as u64).pow(2) * n as u64;
        if n == 0 || work > MAX_LUT_WORK {
            return Err(format!(
                "{samples_flag} {n} at {size_flag} {size} asks for {work} samples; 1 to {} fit ({} at this size)",
                MAX_LUT_WORK,
                MAX_LUT_WORK / (size as u64).pow(2)
            ));
        }
    }
    Ok(())
}

/// Checks `--threads`.
pub fn check_threads(threads: Option<usize>) -> Result<(), String> {
    match threads {
        Some(t) if t == 0 || t > MAX_THREADS => {
            Err(format!("--threads {t} is outside 1..={MAX_THREADS}"))
        }
        _ => Ok(()),
    }
}

/// Parses a byte count: digits, optionally followed by K, M, G or T (powers of 1024).
pub fn parse_bytes(text: &str) -> Result<u64, String> {
    let t = text.trim();
    let (digits, shift) = match t.char_indices().last() {
        Some((i, c)) if c.is_ascii_alphabetic() => {
            let shift = match c.to_ascii_uppercase() {
                'K' => 10,
                'M' => 20,
                'G' => 30,
                'T' => 40,
                _ => return Err(format!("{text:?}: the unit is none of K, M, G, T")),
            };
            (&t[..i], shift)
        }
        _ => (t, 0),
    };
    let n: u64 = digits
        .parse()
        .map_err(|_| format!("{text:?} is not a byte count (digits, then K, M, G or T)"))?;
    n.checked_mul(1 << shift)
        .filter(|&b| b > 0)
        .ok_or_else(|| format!("{text:?} is not a byte count between 1 and 2^64"))
}
