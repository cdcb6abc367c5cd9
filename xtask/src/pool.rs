//! A fixed pool of worker threads over a task list, for the tasks that run many
//! `magloc` processes (`cv`, `synth`).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{bail, Context, Result};

/// The configurations of a comparison: the defaults (`None`, named "defaults") first, then
/// every `--config FILE` (made absolute, checked to exist), with their display names.
pub(crate) fn configs_with_defaults(
    files: &[PathBuf],
) -> Result<(Vec<Option<PathBuf>>, Vec<String>)> {
    let mut configs: Vec<Option<PathBuf>> = vec![None];
    for c in files {
        if !c.is_file() {
            bail!("{}: no such config file", c.display());
        }
        configs.push(Some(std::path::absolute(c)?));
    }
    let names = std::iter::once("defaults".to_string())
        .chain(files.iter().map(|c| c.display().to_string()))
        .collect();
    Ok((configs, names))
}

/// `--pf-seeds` values: seeds, or `none` for none.
pub(crate) fn parse_seeds(values: &[String]) -> Result<Vec<u64>> {
    values
        .iter()
        .filter(|x| *x != "none")
        .map(|x| {
            x.parse()
                .with_context(|| format!("--pf-seeds: {x:?} is not a seed"))
        })
        .collect()
}

/// The end of a comparison: the time taken (stderr, prefixed `task`), the markdown on
/// stdout, and the report as JSON into `json` when given.
pub(crate) fn finish<T: serde::Serialize>(
    task: &str,
    start: Instant,
    markdown: &str,
    report: &T,
    json: Option<&Path>,
) -> Result<()> {
    eprintln!("{task}: done in {:.0} s", start.elapsed().as_secs_f64());
    print!("{markdown}");
    if let Some(out) = json {
        std::fs::write(out, serde_json::to_string_pretty(report)?)
            .with_context(|| format!("{}: cannot write", out.display()))?;
        eprintln!("{task}: wrote {}", out.display());
    }
    Ok(())
}

/// Runs `run(i, &tasks[i])` for every task on `jobs` threads (at least one), in task
/// order as far as each thread takes the next one. After the first error no new task is
/// started and that error is returned; else the results, in task order.
pub(crate) fn run_all<T: Sync, R: Send>(
    tasks: &[T],
    jobs: usize,
    run: impl Fn(usize, &T) -> Result<R> + Sync,
) -> Result<Vec<R>> {
    let results: Mutex<Vec<Option<Result<R>>>> =
        Mutex::new((0..tasks.len()).map(|_| None).collect());
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1) {
            scope.spawn(|| loop {
                if failed.load(Ordering::Relaxed) {
                    break;
                }
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(t) = tasks.get(i) else { break };
                let r = run(i, t);
                if r.is_err() {
                    failed.store(true, Ordering::Relaxed);
                }
                if let Ok(mut v) = results.lock() {
                    v[i] = Some(r);
                }
            });
        }
    });
    let results = results
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a worker thread panicked"))?;
    let mut out = Vec::with_capacity(tasks.len());
    for r in results {
        match r {
            Some(Ok(v)) => out.push(v),
            Some(Err(e)) => return Err(e),
            None => bail!("a run was not done (an earlier run failed)"),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_in_task_order_and_the_first_error_stops_the_rest() {
        let tasks: Vec<u32> = (0..40).collect();
        let squares = run_all(&tasks, 3, |i, &t| {
            assert_eq!(i as u32, t);
            Ok(t * t)
        })
        .unwrap();
        assert_eq!(squares, tasks.iter().map(|t| t * t).collect::<Vec<_>>());
        let started = AtomicUsize::new(0);
        let err = run_all(&tasks, 1, |_, &t| {
            started.fetch_add(1, Ordering::Relaxed);
            if t == 5 {
                bail!("task {t} failed")
            }
            Ok(t)
        })
        .unwrap_err();
        assert_eq!(err.to_string(), "task 5 failed");
        assert_eq!(
            started.load(Ordering::Relaxed),
            6,
            "no task after the failure"
        );
    }
}
