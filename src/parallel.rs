//! The parallel machinery of `softpneu reproduce`: the thread pool `--num-threads` asks for, and
//! the independent units (trials, sweep points, folds, study points) run on it in a fixed order.
//!
//! Determinism does not rest on the scheduling: every unit is a function of its index alone
//! (its seed is derived from the experiment's seed and the unit's index, as the experiments'
//! own code does), and [`units`] returns the results in index order whichever thread ran
//! which unit. So the numbers, CSVs and figures are bit-identical for any thread count.

use anyhow::Result;
use rayon::prelude::*;
use softpneu::envs::MAX_THREADS;
use softpneu::error::{ArgumentError, Error};

/// Runs `work` on a pool of `num_threads` threads (`None`: rayon's global pool, one thread per
/// core), so that every `rayon::join` and parallel iterator under it, the experiments' own
/// included, uses that pool. `Some(1)` runs everything on one worker thread, in order.
/// A count outside 1..=[`MAX_THREADS`] is an out-of-range error on `num_threads`.
pub fn with_threads<R: Send>(num_threads: Option<usize>, work: impl FnOnce() -> R + Send) -> Result<R> {
    let Some(k) = num_threads else {
        return Ok(work());
    };
    if !(1..=MAX_THREADS).contains(&k) {
        return Err(Error::Argument(ArgumentError::out_of_range("reproduce", "num_threads", k as f64, 1.0, MAX_THREADS as f64, "")).into());
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(k)
        .thread_name(|i| format!("softpneu-reproduce-{i}"))
        .build()
        .map_err(|e| Error::Resource { resource: format!("thread pool of {k} threads"), reason: e.to_string() })?;
    Ok(pool.install(work))
}

/// `unit(0)`, …, `unit(n − 1)` on the current pool, the results in index order (the first
/// error, by index, wins: the same one whatever the thread count).
pub fn units<T: Send>(n: usize, unit: impl Fn(usize) -> Result<T> + Sync + Send) -> Result<Vec<T>> {
    let all: Vec<Result<T>> = (0..n).into_par_iter().map(unit).collect();
    all.into_iter().collect()
}

/// The units of a `rows × cols` grid (row-major: unit `r * cols + c`), regrouped into rows.
pub fn grid<T: Send>(rows: usize, cols: usize, unit: impl Fn(usize, usize) -> Result<T> + Sync + Send) -> Result<Vec<Vec<T>>> {
    let flat = units(rows * cols, |i| unit(i / cols, i % cols))?;
    let mut it = flat.into_iter();
    Ok((0..rows).map(|_| it.by_ref().take(cols).collect()).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::bail;

    #[test]
    fn units_come_back_in_index_order_on_any_pool() {
        let square = |i: usize| -> Result<usize> { Ok(i * i) };
        let one = with_threads(Some(1), || units(50, square)).unwrap().unwrap();
        let four = with_threads(Some(4), || units(50, square)).unwrap().unwrap();
        assert_eq!(one, (0..50).map(|i| i * i).collect::<Vec<_>>());
        assert_eq!(one, four);
    }

    #[test]
    fn the_first_error_by_index_wins() {
        let unit = |i: usize| -> Result<usize> {
            if i % 7 == 3 {
                bail!("unit {i}")
            }
            Ok(i)
        };
        for k in [1, 3] {
            let e = with_threads(Some(k), || units(40, unit)).unwrap().unwrap_err();
            assert_eq!(e.to_string(), "unit 3");
        }
    }

    #[test]
    fn grid_regroups_row_major() {
        let g = with_threads(Some(2), || grid(3, 4, |r, c| Ok(10 * r + c))).unwrap().unwrap();
        assert_eq!(g, vec![vec![0, 1, 2, 3], vec![10, 11, 12, 13], vec![20, 21, 22, 23]]);
        assert_eq!(grid(0, 4, |r, c| Ok(r + c)).unwrap(), Vec::<Vec<usize>>::new());
    }

    #[test]
    fn a_pool_runs_on_as_many_threads_as_asked() {
        assert_eq!(with_threads(Some(3), rayon::current_num_threads).unwrap(), 3);
        assert_eq!(with_threads(Some(1), rayon::current_num_threads).unwrap(), 1);
    }

    #[test]
    fn a_bad_thread_count_names_the_option_and_its_range() {
        for k in [0, MAX_THREADS + 1] {
            let e = with_threads(Some(k), || ()).unwrap_err().to_string();
            assert!(e.contains("num_threads") && e.contains("1024"), "{e}");
        }
    }
}
