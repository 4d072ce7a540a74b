//! The study runner: a list of independent jobs (a sampled plant, a point of a sweep) run on a
//! pool of threads, their results in the order of the list whatever the thread count, and the
//! one virtual-time run every study job makes.

use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicBool, Ordering};

use platform_ctl::{RunOptions, Trajectory};
use rayon::prelude::*;
use thiserror::Error;

use sim_rig::{LinkOptions, Rig, ScenarioError, Setup, VirtualRun};

/// Why a list of jobs did not give every result.
#[derive(Debug, Error)]
pub enum StudyError<E> {
    /// A job failed: the first failure in list order.
    #[error(transparent)]
    Job(E),
    /// A job panicked.
    #[error("a worker thread panicked")]
    Panicked,
    /// The thread pool could not be made.
    #[error("thread pool: {0}")]
    Pool(#[from] rayon::ThreadPoolBuildError),
}

/// Every core of the host: the default thread count.
pub fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
}

/// Runs `job` on every entry of `jobs` on `threads` threads (at least one, at most one per
/// job) and returns the results in `jobs`' order; `on_done` is called as each job finishes.
/// After a failure no further job starts.
pub fn run_jobs<J, R, E>(
    jobs: &[J],
    threads: usize,
    job: impl Fn(&J) -> Result<R, E> + Sync,
    on_done: &(dyn Fn() + Sync),
) -> Result<Vec<R>, StudyError<E>>
where
    J: Sync,
    R: Send,
    E: Send,
{
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.clamp(1, jobs.len().max(1)))
        .build()?;
    let failed = AtomicBool::new(false);
    let results: Vec<Option<Result<R, E>>> = std::panic::catch_unwind(AssertUnwindSafe(|| {
        pool.install(|| {
            jobs.par_iter()
                .map(|j| {
                    if failed.load(Ordering::Relaxed) {
                        return None;
                    }
                    let result = job(j);
                    if result.is_err() {
                        failed.store(true, Ordering::Relaxed);
                    }
                    on_done();
                    Some(result)
                })
                .collect()
        })
    }))
    .map_err(|_| StudyError::Panicked)?;
    let mut out = Vec::with_capacity(results.len());
    for result in results.into_iter().flatten() {
        out.push(result.map_err(StudyError::Job)?);
    }
    Ok(out)
}

/// Runs `trajectory` with `options` on the in-memory bus over `link` in virtual time: the run
/// every study job makes.
pub fn virtual_run(
    setup: &Setup,
    trajectory: &dyn Trajectory,
    options: &RunOptions,
    link: &LinkOptions,
) -> Result<VirtualRun, ScenarioError> {
    Rig::new(setup).link(link.clone()).run(trajectory, options)
}

/// The shipped config's setup, for the studies' tests.
#[cfg(test)]
pub(crate) fn shipped_setup() -> Setup {
    Setup::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/platform.toml"
    )))
    .expect("shipped config")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_keep_the_order_of_the_jobs_whatever_the_threads() {
        let jobs: Vec<u64> = (0..64).collect();
        let square = |&j: &u64| Ok::<u64, String>(j * j);
        let one = run_jobs(&jobs, 1, square, &|| {}).unwrap();
        let four = run_jobs(&jobs, 4, square, &|| {}).unwrap();
        assert_eq!(one, four);
        assert_eq!(one[7], 49);
        let failing = |&j: &u64| if j == 3 { Err(j) } else { Ok(j) };
        assert!(matches!(
            run_jobs(&jobs, 1, failing, &|| {}),
            Err(StudyError::Job(3))
        ));
        let panicking = |&j: &u64| -> Result<u64, String> {
            assert!(j != 5, "job 5");
            Ok(j)
        };
        assert!(matches!(
            run_jobs(&jobs, 2, panicking, &|| {}),
            Err(StudyError::Panicked)
        ));
        assert!(run_jobs(&[] as &[u64], 0, square, &|| {})
            .unwrap()
            .is_empty());
    }
}
