//! Layer 0: memory. A request whose size the caller chooses (a run's duration, a batch's
//! number of envs) is estimated before anything is allocated, and refused with an error that
//! names the field, its value, the memory it needs and the most that fits, instead of aborting
//! the process on a failed allocation (Rust aborts on out-of-memory; Linux may instead kill the
//! process later).

use crate::error::{Error, Result};

/// Bytes the operating system reports available for new allocations without swapping
/// (Linux: `MemAvailable` in `/proc/meminfo`); None where that is not known, in which case
/// nothing is refused up front.
pub fn available_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb.saturating_mul(1024))
}

/// Refuses `count` items of `per_item` bytes each when they need more than the memory
/// available (see [`available_bytes`]). `field` names what set `count` (`"num_envs"`,
/// `"program.duration_s"`), `value` its value as the caller gave it, `items` what is counted.
pub fn check_fits(field: &str, value: f64, items: &str, count: u64, per_item: u64) -> Result<()> {
    check_fits_in(available_bytes(), field, value, items, count, per_item)
}

/// [`check_fits`] against a given amount of available memory.
pub fn check_fits_in(available: Option<u64>, field: &str, value: f64, items: &str, count: u64, per_item: u64) -> Result<()> {
    let Some(avail) = available else { return Ok(()) };
    let need = (count as f64) * (per_item as f64);
    if need <= avail as f64 {
        return Ok(());
    }
    let most = avail / per_item.max(1);
    Err(Error::Resource {
        resource: "memory".into(),
        reason: format!(
            "`{field}` = {value} needs {} ({count} {items} × {}), but {} is available (at most {most} {items} fit); \
             choose a smaller `{field}`",
            human(need),
            human(per_item as f64),
            human(avail as f64)
        ),
    })
}

/// Bytes in B, kB, MB, GB, TB (powers of 1000).
fn human(b: f64) -> String {
    let units = ["B", "kB", "MB", "GB", "TB", "PB"];
    let mut x = b;
    let mut u = 0;
    while x >= 1000.0 && u + 1 < units.len() {
        x /= 1000.0;
        u += 1;
    }
    if u == 0 {
        format!("{x:.0} {}", units[u])
    } else {
        format!("{x:.1} {}", units[u])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_request_that_does_not_fit_names_the_field_and_the_memory() {
        let e = check_fits_in(Some(8_000_000_000), "num_envs", 1e6, "envs", 1_000_000, 10_000).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("`num_envs` = 1000000"), "{text}");
        assert!(text.contains("needs 10.0 GB"), "{text}");
        assert!(text.contains("8.0 GB is available"), "{text}");
        assert!(text.contains("at most 800000 envs"), "{text}");
        assert!(matches!(e, Error::Resource { .. }));
    }

    #[test]
    fn a_request_that_fits_or_an_unknown_amount_passes() {
        assert!(check_fits_in(Some(8_000_000_000), "num_envs", 1e5, "envs", 100_000, 10_000).is_ok());
        assert!(check_fits_in(None, "num_envs", 1e9, "envs", 1_000_000_000, 1 << 20).is_ok());
    }

    #[test]
    fn this_machine_reports_its_memory() {
        if cfg!(target_os = "linux") {
            let b = available_bytes().expect("Linux has /proc/meminfo");
            assert!(b > 1 << 20, "{b}");
        }
    }
}
