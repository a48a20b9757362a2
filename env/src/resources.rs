//! Layer 0: memory. A request whose size the caller chooses (a run's duration, a batch's
//! number of envs) is estimated before anything is allocated, and refused with an error that
//! names the field, its value, the memory it needs and the most that fits, instead of aborting
//! the process on a failed allocation (Rust aborts on out-of-memory; Linux may instead kill the
//! process later).

use crate::error::{Error, Result};

/// Bytes this process can still allocate, the least of what the operating system and the
/// limits set on the process allow; None where none of them is known, in which case nothing is
/// refused up front. On Linux: `MemAvailable` (`/proc/meminfo`); the address-space limit
/// (`RLIMIT_AS`, as `prlimit --as` sets it: `/proc/self/limits`) less the address space already
/// mapped (`VmSize`, `/proc/self/status`); and each memory cgroup the process is in, its own and
/// its ancestors' (`memory.max` less `memory.current` under cgroup v2, `memory.limit_in_bytes`
/// less `memory.usage_in_bytes` under v1).
pub fn available_bytes() -> Option<u64> {
    let read = |p: &str| std::fs::read_to_string(p).ok();
    let meminfo = read("/proc/meminfo").and_then(|t| mem_available(&t));
    let address_space =
        match (read("/proc/self/limits").and_then(|t| address_space_limit(&t)), read("/proc/self/status").and_then(|t| vm_size(&t))) {
            (Some(limit), Some(used)) => Some(limit.saturating_sub(used)),
            (Some(limit), None) => Some(limit),
            _ => None,
        };
    let cgroup = read("/proc/self/cgroup").and_then(|t| cgroup_headroom(&t, &|p| std::fs::read_to_string(p).ok()));
    [meminfo, address_space, cgroup].into_iter().flatten().min()
}

/// `MemAvailable` of a `/proc/meminfo` text, bytes.
fn mem_available(meminfo: &str) -> Option<u64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb.saturating_mul(1024))
}

/// The soft address-space limit of a `/proc/self/limits` text, bytes (None: unlimited).
fn address_space_limit(limits: &str) -> Option<u64> {
    let line = limits.lines().find(|l| l.starts_with("Max address space"))?;
    line["Max address space".len()..].split_whitespace().next()?.parse().ok()
}

/// `VmSize` of a `/proc/self/status` text, bytes.
fn vm_size(status: &str) -> Option<u64> {
    let line = status.lines().find(|l| l.starts_with("VmSize:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb.saturating_mul(1024))
}

/// The least headroom (limit less usage) of the memory cgroups of a `/proc/self/cgroup` text and
/// their ancestors, read through `read`; None when no limit is set.
fn cgroup_headroom(cgroups: &str, read: &dyn Fn(&str) -> Option<String>) -> Option<u64> {
    let number = |p: String| -> Option<u64> { p.trim().parse().ok() };
    let mut least: Option<u64> = None;
    for line in cgroups.lines() {
        let mut parts = line.splitn(3, ':');
        let (_, controllers, path) = (parts.next()?, parts.next()?, parts.next()?);
        let (roots, limit_file, usage_file): (&[&str], &str, &str) = if controllers.is_empty() {
            (&["/sys/fs/cgroup", "/sys/fs/cgroup/unified"], "memory.max", "memory.current")
        } else if controllers.split(',').any(|c| c == "memory") {
            (&["/sys/fs/cgroup/memory"], "memory.limit_in_bytes", "memory.usage_in_bytes")
        } else {
            continue;
        };
        for root in roots {
            let mut dir = std::path::PathBuf::from(format!("{root}{path}"));
            loop {
                let file = |f: &str| dir.join(f).to_string_lossy().into_owned();
                // "max" (v2) or a value near 2^63 (v1) is no limit.
                if let (Some(limit), Some(usage)) = (read(&file(limit_file)).and_then(number), read(&file(usage_file)).and_then(number)) {
                    if limit < 1 << 62 {
                        let room = limit.saturating_sub(usage);
                        least = Some(least.map_or(room, |l| l.min(room)));
                    }
                }
                if dir.as_os_str().len() <= root.len() || !dir.pop() {
                    break;
                }
            }
        }
    }
    least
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

    #[test]
    fn the_address_space_limit_and_the_cgroups_bound_what_is_available() {
        let limits = "Limit                     Soft Limit           Hard Limit           Units\n\
                      Max address space         2147483648           unlimited            bytes\n";
        assert_eq!(address_space_limit(limits), Some(2_147_483_648));
        assert_eq!(address_space_limit("Max address space         unlimited            unlimited            bytes"), None);
        assert_eq!(vm_size("Name:\tx\nVmSize:\t  3892 kB\n"), Some(3892 * 1024));
        let files: std::collections::HashMap<&str, &str> = [
            ("/sys/fs/cgroup/a/b/memory.max", "max\n"),
            ("/sys/fs/cgroup/a/b/memory.current", "100\n"),
            ("/sys/fs/cgroup/a/memory.max", "1000000\n"),
            ("/sys/fs/cgroup/a/memory.current", "400000\n"),
            ("/sys/fs/cgroup/memory/job/memory.limit_in_bytes", "9223372036854771712\n"),
            ("/sys/fs/cgroup/memory/job/memory.usage_in_bytes", "5\n"),
        ]
        .into_iter()
        .collect();
        let read = |p: &str| files.get(p).map(|s| s.to_string());
        // v2: the parent's limit binds (the child has none).
        assert_eq!(cgroup_headroom("0::/a/b\n", &read), Some(600_000));
        // v1 without a limit (2^63 rounded to pages), and no memory controller at all.
        assert_eq!(cgroup_headroom("4:memory:/job\n3:cpu:/\n", &read), None);
        assert_eq!(cgroup_headroom("3:cpu:/\n", &read), None);
    }
}
