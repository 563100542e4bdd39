//! Background jobs: named tasks on their own threads, each with a [`Control`] (progress + cancel flag), a
//! progress bar and a cancel button in the status bar, and an error list.
//!
//! A job is a closure `FnOnce(Control) -> anyhow::Result<Apply<S>>` run on a worker thread; its result is
//! an [`Apply`] — a small closure run later on the UI thread that moves the computed value into the app
//! state `S`. The UI thread calls [`Jobs::drain`] once per frame with a time budget: finished jobs are
//! applied until the budget is spent, the rest wait for the next frame. Nothing blocks the UI thread, and a
//! job that fails, is cancelled or panics becomes an entry in [`Jobs::errors`] (or a quiet "cancelled"
//! note), never a panic of the app. Workers call `request_repaint` (throttled) when they report progress
//! and when they finish, so the UI wakes up without polling.
//!
//! Jobs have a *key*: starting a job whose key is already running cancels the older one (its result is
//! dropped), so "retrain with M = 7" while "retrain with M = 6" still runs does the right thing.
//!
//! A job that writes files the app state must then record ([`Jobs::spawn_keeping`]) has its result
//! applied even when it was cancelled (by its Cancel button or a newer job with its key) and still
//! returned one: what it wrote before it stopped is recorded, not forgotten. Only [`Jobs::cancel_all`]
//! (quit, or another workspace opening) drops it, since it belongs to what is being left.

use std::any::Any;
use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, TryRecvError, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::progress::{Cancelled, Control, Progress};

/// Applies a finished job's result to the app state (runs on the UI thread; keep it cheap).
pub type Apply<S> = Box<dyn FnOnce(&mut S) -> anyhow::Result<()> + Send>;

/// Something that wants to be woken when a job reports (egui's `Context::request_repaint` in the app).
pub type Waker = Arc<dyn Fn() + Send + Sync>;

/// A job that failed (or whose result could not be applied).
#[derive(Debug, Clone)]
pub struct JobError {
    pub job: String,
    pub message: String,
    pub at: Instant,
}

/// A job's state as the status bar shows it.
#[derive(Debug, Clone)]
pub struct JobStatus {
    pub id: u64,
    pub key: String,
    pub name: String,
    pub progress: Option<Progress>,
    pub elapsed: Duration,
    pub cancelling: bool,
}

enum Outcome<S> {
    Done(Apply<S>),
    Failed(String),
    Cancelled,
}

struct Running<S> {
    id: u64,
    key: String,
    name: String,
    started: Instant,
    progress: Arc<Mutex<Option<Progress>>>,
    cancel: Arc<AtomicBool>,
    /// Apply a result returned despite a cancel ([`Jobs::spawn_keeping`]).
    keep: bool,
    /// Left by [`Jobs::cancel_all`]: the result is dropped, kept or not.
    abandoned: bool,
    /// Cancelled by its own Cancel button ([`Jobs::cancel`]), not replaced by a newer job.
    by_user: bool,
    rx: Receiver<Outcome<S>>,
}

/// The job list of one app.
pub struct Jobs<S> {
    running: Vec<Running<S>>,
    ready: Vec<(String, String, Outcome<S>)>,
    errors: Vec<JobError>,
    /// Names of jobs that finished, most recent last (for the status bar and tests).
    finished: Vec<(String, Duration)>,
    /// What the user's Cancel stopped, a line each, until [`Jobs::take_stopped`].
    stopped: Vec<String>,
    waker: Waker,
    next_id: u64,
}

impl<S: 'static> Jobs<S> {
    pub fn new(waker: Waker) -> Self {
        Self {
            running: Vec::new(),
            ready: Vec::new(),
            errors: Vec::new(),
            finished: Vec::new(),
            stopped: Vec::new(),
            waker,
            next_id: 1,
        }
    }

    /// Starts `work` on a new thread. A running job with the same `key` is cancelled first.
    pub fn spawn<F>(&mut self, key: &str, name: impl Into<String>, work: F) -> u64
    where
        F: FnOnce(Control) -> anyhow::Result<Apply<S>> + Send + 'static,
        S: 'static,
    {
        self.start(key, name.into(), false, work)
    }

    /// As [`Self::spawn`], for a job whose result records what it wrote: when the job is cancelled
    /// (its Cancel button, or a newer job with its key) and still returns a result rather than an
    /// error, the result is applied. [`Self::cancel_all`] drops it as any other.
    pub fn spawn_keeping<F>(&mut self, key: &str, name: impl Into<String>, work: F) -> u64
    where
        F: FnOnce(Control) -> anyhow::Result<Apply<S>> + Send + 'static,
        S: 'static,
    {
        self.start(key, name.into(), true, work)
    }

    fn start<F>(&mut self, key: &str, name: String, keep: bool, work: F) -> u64
    where
        F: FnOnce(Control) -> anyhow::Result<Apply<S>> + Send + 'static,
        S: 'static,
    {
        self.cancel_key(key);
        let id = self.next_id;
        self.next_id += 1;
        let progress = Arc::new(Mutex::new(None::<Progress>));
        let cancel = Arc::new(AtomicBool::new(false));
        let (tx, rx) = channel();
        let waker = self.waker.clone();
        let (p2, c2) = (progress.clone(), cancel.clone());
        let spawned = std::thread::Builder::new()
            .name(format!("job: {name}"))
            .spawn(move || {
                let last_wake = Mutex::new(Instant::now() - Duration::from_secs(1));
                let sink = |p: Progress| {
                    if let Ok(mut slot) = p2.lock() {
                        *slot = Some(p);
                    }
                    // At most four wake-ups a second from progress reports (a redraw is not free on a software rasteriser).
                    if let Ok(mut last) = last_wake.lock()
                        && last.elapsed() >= Duration::from_millis(250)
                    {
                        *last = Instant::now();
                        waker();
                    }
                };
                let ctl = Control::new(&sink, &c2);
                let result = std::panic::catch_unwind(AssertUnwindSafe(|| work(ctl)));
                let outcome = match result {
                    Ok(Ok(apply)) => Outcome::Done(apply),
                    Ok(Err(e)) if is_cancellation(&e) || c2.load(Ordering::Relaxed) => {
                        Outcome::Cancelled
                    }
                    Ok(Err(e)) => Outcome::Failed(format!("{e:#}")),
                    Err(panic) => Outcome::Failed(format!(
                        "internal error (the job panicked): {}",
                        panic_message(&panic)
                    )),
                };
                // The receiver is gone when the app quit; nothing to report to then.
                let _ = tx.send(outcome);
                waker();
            });
        match spawned {
            Ok(_) => self.running.push(Running {
                id,
                key: key.to_owned(),
                name,
                started: Instant::now(),
                progress,
                cancel,
                keep,
                abandoned: false,
                by_user: false,
                rx,
            }),
            Err(e) => self.errors.push(JobError {
                job: name,
                message: format!("cannot start a thread: {e}"),
                at: Instant::now(),
            }),
        }
        id
    }

    /// Asks the job to stop (it stops at its next `ctl.check()`); its result will be dropped (unless
    /// it was started by [`Self::spawn_keeping`] and returns one).
    pub fn cancel(&mut self, id: u64) {
        for r in &mut self.running {
            if r.id == id {
                r.cancel.store(true, Ordering::Relaxed);
                r.by_user = true;
            }
        }
    }

    /// What the user's Cancel buttons stopped since the last call, a line each ("Tracking story1:
    /// cancelled"), for the status line: a cancelled job has no result and no error to show.
    pub fn take_stopped(&mut self) -> Vec<String> {
        std::mem::take(&mut self.stopped)
    }

    /// Cancels every running job with this key.
    pub fn cancel_key(&mut self, key: &str) {
        for r in &self.running {
            if r.key == key {
                r.cancel.store(true, Ordering::Relaxed);
            }
        }
    }

    /// Cancels everything (on quit, and before another workspace opens): the running jobs, and the
    /// results that finished but wait to be applied, which belong to what is being left.
    pub fn cancel_all(&mut self) {
        for r in &mut self.running {
            r.cancel.store(true, Ordering::Relaxed);
            r.abandoned = true;
        }
        for (_, _, outcome) in &mut self.ready {
            *outcome = Outcome::Cancelled;
        }
    }

    /// True while a job with this key runs (or waits to be applied).
    pub fn is_busy(&self, key: &str) -> bool {
        self.running
            .iter()
            .any(|r| r.key == key && !r.cancel.load(Ordering::Relaxed))
            || self.ready.iter().any(|(k, _, _)| k == key)
    }

    /// Number of jobs running or waiting to be applied.
    pub fn pending(&self) -> usize {
        self.running.len() + self.ready.len()
    }

    pub fn status(&self) -> Vec<JobStatus> {
        self.running
            .iter()
            .map(|r| JobStatus {
                id: r.id,
                key: r.key.clone(),
                name: r.name.clone(),
                progress: r.progress.lock().ok().and_then(|p| p.clone()),
                elapsed: r.started.elapsed(),
                cancelling: r.cancel.load(Ordering::Relaxed),
            })
            .collect()
    }

    pub fn errors(&self) -> &[JobError] {
        &self.errors
    }

    pub fn clear_errors(&mut self) {
        self.errors.clear();
    }

    pub fn dismiss_error(&mut self, index: usize) {
        if index < self.errors.len() {
            self.errors.remove(index);
        }
    }

    /// Records an error that did not come from a job (e.g. a failed save), for the same error list.
    pub fn report_error(&mut self, job: impl Into<String>, message: impl Into<String>) {
        self.errors.push(JobError {
            job: job.into(),
            message: message.into(),
            at: Instant::now(),
        });
    }

    pub fn finished(&self) -> &[(String, Duration)] {
        &self.finished
    }

    /// Collects finished jobs and applies their results to `state` until `budget` is spent (at least one
    /// result is applied per call when any is ready). Returns how many were applied.
    pub fn drain(&mut self, state: &mut S, budget: Duration) -> usize {
        let t0 = Instant::now();
        let mut i = 0;
        while i < self.running.len() {
            match self.running[i].rx.try_recv() {
                Ok(outcome) => {
                    let r = self.running.remove(i);
                    let kept = r.keep && !r.abandoned && matches!(outcome, Outcome::Done(_));
                    let outcome = if r.cancel.load(Ordering::Relaxed) && !kept {
                        Outcome::Cancelled
                    } else {
                        outcome
                    };
                    self.finished.push((r.name.clone(), r.started.elapsed()));
                    if r.by_user && !r.abandoned {
                        self.stopped.push(if kept {
                            format!("{}: stopped; what it finished is kept", r.name)
                        } else {
                            format!("{}: cancelled", r.name)
                        });
                    }
                    self.ready.push((r.key, r.name, outcome));
                }
                Err(TryRecvError::Empty) => i += 1,
                Err(TryRecvError::Disconnected) => {
                    let r = self.running.remove(i);
                    self.errors.push(JobError {
                        job: r.name,
                        message: "the job ended without a result".into(),
                        at: Instant::now(),
                    });
                }
            }
        }
        let mut applied = 0;
        while !self.ready.is_empty() {
            if applied > 0 && t0.elapsed() >= budget {
                (self.waker)();
                break;
            }
            let (_, name, outcome) = self.ready.remove(0);
            match outcome {
                Outcome::Done(apply) => {
                    let r = std::panic::catch_unwind(AssertUnwindSafe(|| apply(state)));
                    match r {
                        Ok(Ok(())) => {}
                        Ok(Err(e)) => self.report_error(name, format!("{e:#}")),
                        Err(p) => self.report_error(
                            name,
                            format!("internal error while applying: {}", panic_message(&p)),
                        ),
                    }
                    applied += 1;
                }
                Outcome::Failed(message) => self.report_error(name, message),
                Outcome::Cancelled => {}
            }
        }
        applied
    }

    /// Blocks until no job is running or `timeout` passed, draining results into `state` (tests, bench).
    pub fn wait_all(&mut self, state: &mut S, timeout: Duration) -> bool {
        let t0 = Instant::now();
        loop {
            self.drain(state, Duration::from_secs(1));
            if self.pending() == 0 {
                return true;
            }
            if t0.elapsed() > timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

/// Whether a job's error is a cancel (the `Cancelled` of `ctl.check()`, or an error that says so).
pub(crate) fn is_cancellation(e: &anyhow::Error) -> bool {
    e.chain().any(|c| c.downcast_ref::<Cancelled>().is_some())
        || format!("{e:#}").contains("cancelled by the user")
}

fn panic_message(p: &Box<dyn Any + Send>) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_owned()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".into()
    }
}

/// Wraps a value-producing closure as an [`Apply`].
pub fn apply<S, F>(f: F) -> Apply<S>
where
    F: FnOnce(&mut S) -> anyhow::Result<()> + Send + 'static,
{
    Box::new(f)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn jobs() -> Jobs<Vec<i32>> {
        Jobs::new(Arc::new(|| {}))
    }

    #[test]
    fn results_are_applied_on_drain() {
        let mut j = jobs();
        let mut state = Vec::new();
        j.spawn("a", "add one", |ctl| {
            ctl.report("adding", 1, 1);
            Ok(apply(|s: &mut Vec<i32>| {
                s.push(1);
                Ok(())
            }))
        });
        assert!(j.wait_all(&mut state, Duration::from_secs(10)));
        assert_eq!(state, vec![1]);
        assert!(j.errors().is_empty());
        assert_eq!(j.finished().len(), 1);
    }

    /// A result that finished but was not applied yet (the drain's time budget ran out) is dropped
    /// by `cancel_all`, as a running job's is: after a switch it would land in the next workspace.
    #[test]
    fn cancel_all_drops_results_waiting_to_be_applied() {
        let mut j = jobs();
        let mut state = Vec::new();
        for v in [1, 2] {
            j.ready.push((
                format!("k{v}"),
                format!("job {v}"),
                Outcome::Done(apply(move |s: &mut Vec<i32>| {
                    s.push(v);
                    Ok(())
                })),
            ));
        }
        assert_eq!(
            j.drain(&mut state, Duration::ZERO),
            1,
            "one per call at least"
        );
        assert!(j.is_busy("k2"));
        j.cancel_all();
        assert_eq!(j.drain(&mut state, Duration::from_secs(1)), 0);
        assert_eq!(state, vec![1]);
        assert!(j.errors().is_empty());
        assert_eq!(j.pending(), 0);
    }

    /// A job that runs until it is cancelled, then returns a result that pushes `v`.
    fn until_cancelled(v: i32) -> impl FnOnce(Control) -> anyhow::Result<Apply<Vec<i32>>> {
        move |ctl| {
            while ctl.check().is_ok() {
                std::thread::sleep(Duration::from_millis(1));
            }
            Ok(apply(move |s: &mut Vec<i32>| {
                s.push(v);
                Ok(())
            }))
        }
    }

    #[test]
    fn a_kept_result_is_applied_after_a_cancel_but_not_after_cancel_all() {
        let mut j = jobs();
        let mut state = Vec::new();
        // Cancelled by its button: a kept job's result is applied, a plain job's dropped.
        let kept = j.spawn_keeping("k", "kept", until_cancelled(1));
        let plain = j.spawn("p", "plain", until_cancelled(2));
        j.cancel(kept);
        j.cancel(plain);
        assert!(j.wait_all(&mut state, Duration::from_secs(10)));
        assert_eq!(state, vec![1]);
        // The status line says what each Cancel did.
        let mut stopped = j.take_stopped();
        stopped.sort();
        assert_eq!(
            stopped,
            [
                "kept: stopped; what it finished is kept",
                "plain: cancelled"
            ]
        );
        // Superseded by a newer job with its key: both results are applied.
        j.spawn_keeping("k", "older", until_cancelled(3));
        let newer = j.spawn_keeping("k", "newer", until_cancelled(4));
        j.cancel(newer);
        assert!(j.wait_all(&mut state, Duration::from_secs(10)));
        state[1..].sort();
        assert_eq!(state, vec![1, 3, 4]);
        // Only the one the user cancelled is named (the older was replaced, not cancelled by them).
        assert_eq!(
            j.take_stopped(),
            ["newer: stopped; what it finished is kept"]
        );
        // Left by cancel_all (quit, another workspace): dropped, kept or not.
        j.spawn_keeping("k", "left", until_cancelled(5));
        j.cancel_all();
        assert!(j.wait_all(&mut state, Duration::from_secs(10)));
        assert_eq!(state, vec![1, 3, 4]);
        assert!(j.take_stopped().is_empty());
        assert!(j.errors().is_empty(), "{:?}", j.errors());
    }

    #[test]
    fn failures_and_panics_become_errors() {
        let mut j = jobs();
        let mut state = Vec::new();
        j.spawn("f", "failing", |_| Err(anyhow::anyhow!("disk full")));
        j.spawn("p", "panicking", |_| -> anyhow::Result<Apply<Vec<i32>>> {
            panic!("boom")
        });
        j.spawn("x", "bad apply", |_| {
            Ok(apply(|_: &mut Vec<i32>| Err(anyhow::anyhow!("no story"))))
        });
        assert!(j.wait_all(&mut state, Duration::from_secs(10)));
        let mut msgs: Vec<String> = j
            .errors()
            .iter()
            .map(|e| format!("{}: {}", e.job, e.message))
            .collect();
        msgs.sort();
        assert_eq!(msgs.len(), 3, "{msgs:?}");
        assert!(msgs[0].contains("bad apply: no story"));
        assert!(msgs[1].contains("failing: disk full"));
        assert!(msgs[2].contains("panicking") && msgs[2].contains("boom"));
    }

    #[test]
    fn cancel_stops_a_job_and_drops_its_result() {
        let mut j = jobs();
        let mut state = Vec::new();
        let id = j.spawn("c", "long", |ctl| {
            for k in 0..10_000 {
                ctl.report("waiting", k, 10_000);
                ctl.check()?;
                std::thread::sleep(Duration::from_millis(1));
            }
            Ok(apply(|s: &mut Vec<i32>| {
                s.push(9);
                Ok(())
            }))
        });
        assert!(j.is_busy("c"));
        j.cancel(id);
        assert!(j.wait_all(&mut state, Duration::from_secs(10)));
        assert!(state.is_empty());
        assert!(j.errors().is_empty(), "cancellation is not an error");
        assert_eq!(j.take_stopped(), ["long: cancelled"]);
        assert!(j.take_stopped().is_empty(), "said once");
    }

    #[test]
    fn same_key_replaces_the_older_job() {
        let mut j = jobs();
        let mut state = Vec::new();
        j.spawn("train", "M = 6", |ctl| {
            while !ctl.is_cancelled() {
                std::thread::sleep(Duration::from_millis(1));
            }
            Ok(apply(|s: &mut Vec<i32>| {
                s.push(6);
                Ok(())
            }))
        });
        j.spawn("train", "M = 7", |_| {
            Ok(apply(|s: &mut Vec<i32>| {
                s.push(7);
                Ok(())
            }))
        });
        assert!(j.wait_all(&mut state, Duration::from_secs(10)));
        assert_eq!(state, vec![7]);
    }

    #[test]
    fn drain_respects_the_budget() {
        use std::sync::atomic::AtomicUsize;
        let mut j = jobs();
        let mut state = Vec::new();
        let done = Arc::new(AtomicUsize::new(0));
        for k in 0..3 {
            let done = done.clone();
            j.spawn(&format!("k{k}"), "slow apply", move |_| {
                done.fetch_add(1, Ordering::SeqCst);
                Ok(apply(move |s: &mut Vec<i32>| {
                    std::thread::sleep(Duration::from_millis(20));
                    s.push(k);
                    Ok(())
                }))
            });
        }
        let t0 = Instant::now();
        while done.load(Ordering::SeqCst) < 3 && t0.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(5));
        }
        // The results are sent right after the counter moves.
        std::thread::sleep(Duration::from_millis(50));
        let n = j.drain(&mut state, Duration::from_millis(1));
        assert_eq!(n, 1, "one slow result per tiny budget");
        assert!(j.wait_all(&mut state, Duration::from_secs(5)));
        assert_eq!(state.len(), 3);
    }
}
