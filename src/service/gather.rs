//! Collective calls of partitioned participants: the rendezvous where the
//! parts of one registration, step, commit or rollback wait for each other
//! (docs/coupling.md, "Partitioned interfaces").
//!
//! Each domain has one [`Gatherer`]. A part's call joins the open gathering
//! of its key (the verb and, for a step, its request id; for a
//! registration, the boundary); the part that completes the set runs the
//! work once, on a blocking thread, with every part's input in part order,
//! and each part is answered its own result. Nothing runs before every part
//! has arrived, so a gathering that fails applies nothing:
//! - a part that does not arrive within the wait (the daemon's
//!   `--part-wait`, or a waiting part's own deadline when shorter) fails
//!   the call for every part, ABORTED, naming the missing parts;
//! - a part whose call ends while it waits (its connection closed, a rank
//!   killed) fails the call for the others the same way;
//! - a part whose call ends while the work runs cancels the work, which the
//!   work undoes; the others get the same error;
//! - a part that arrives twice (a retry while its first attempt waits)
//!   takes its first attempt's place, which is answered ABORTED.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tokio::sync::oneshot;

use crate::backend::Cancel;
use crate::coupling::Part;
use crate::error::{CalorError, Result};

/// What a collective call is, as the parts name it: they gather by it.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub(crate) enum Key {
    /// RegisterInterface of a boundary.
    Register(String),
    /// Step, by its request id ("" for steps without one).
    Step(String),
    /// Commit.
    Commit,
    /// Rollback.
    Rollback,
}

impl Key {
    fn what(&self) -> String {
        match self {
            Key::Register(b) => format!("the registration of `{b}`"),
            Key::Step(id) if id.is_empty() => "the step".into(),
            Key::Step(id) => format!("the step `{id}`"),
            Key::Commit => "the commit".into(),
            Key::Rollback => "the rollback".into(),
        }
    }
}

type Reply<A> = oneshot::Sender<Result<A>>;

enum Phase<W, A> {
    /// Parts arriving: per part, its input, its reply and its attempt.
    Gathering(Vec<Option<(W, Reply<A>, u64)>>),
    /// Every part arrived; the work runs. Set when a part leaves.
    Running { cancel: Cancel, gone: Vec<usize> },
    /// Answered or failed.
    Done,
}

struct Shared<W, A> {
    key: Key,
    count: usize,
    started: Instant,
    phase: Mutex<Phase<W, A>>,
}

impl<W, A> Shared<W, A> {
    fn phase(&self) -> std::sync::MutexGuard<'_, Phase<W, A>> {
        self.phase.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn failure(&self, missing: Vec<usize>, reason: String) -> CalorError {
        CalorError::PartsMissing {
            what: self.key.what(),
            parts: self.count,
            missing,
            reason,
            waited_seconds: self.started.elapsed().as_secs_f64(),
        }
    }
}

/// The open gatherings of one domain (see the module docs), for inputs `W`
/// and per-part answers `A`.
pub(crate) struct Gatherer<W, A> {
    open: Mutex<HashMap<Key, Arc<Shared<W, A>>>>,
    attempts: std::sync::atomic::AtomicU64,
}

impl<W, A> Default for Gatherer<W, A> {
    fn default() -> Self {
        Gatherer { open: Mutex::new(HashMap::new()), attempts: Default::default() }
    }
}

/// A part's place in a gathering: dropped before its answer (the call
/// gone), it fails the gathering or cancels the running work.
struct Leave<'a, W, A> {
    gatherer: &'a Gatherer<W, A>,
    shared: Arc<Shared<W, A>>,
    index: usize,
    attempt: u64,
    armed: bool,
}

impl<W, A> Drop for Leave<'_, W, A> {
    fn drop(&mut self) {
        if self.armed {
            let reason = format!("part {}'s call ended (its connection closed or its deadline passed)", self.index);
            self.gatherer.leave(&self.shared, self.index, self.attempt, reason);
        }
    }
}

impl<W, A> Gatherer<W, A> {
    fn remove(&self, shared: &Arc<Shared<W, A>>) {
        let mut open = self.open.lock().unwrap_or_else(|p| p.into_inner());
        if open.get(&shared.key).is_some_and(|s| Arc::ptr_eq(s, shared)) {
            open.remove(&shared.key);
        }
    }

    /// Part `index` (attempt `attempt`) leaves `shared`: while gathering,
    /// the others fail; while running, the work is cancelled.
    fn leave(&self, shared: &Arc<Shared<W, A>>, index: usize, attempt: u64, reason: String) {
        let mut phase = shared.phase();
        match &mut *phase {
            Phase::Gathering(slots) => {
                if !matches!(&slots[index], Some((_, _, a)) if *a == attempt) {
                    return; // superseded by a retry of the same part
                }
                let taken = std::mem::take(slots);
                let missing: Vec<usize> = (0..shared.count).filter(|&k| k == index || taken[k].is_none()).collect();
                *phase = Phase::Done;
                drop(phase);
                self.remove(shared);
                for (_, reply, _) in taken.into_iter().flatten() {
                    let _ = reply.send(Err(shared.failure(missing.clone(), reason.clone())));
                }
            }
            Phase::Running { cancel, gone } => {
                gone.push(index);
                cancel.cancel();
            }
            Phase::Done => {}
        }
    }

    /// The wait passed while gathering: every part that arrived fails,
    /// naming the missing ones. False when the gathering had completed.
    fn fail_waiting(&self, shared: &Arc<Shared<W, A>>, reason: String) -> bool {
        let mut phase = shared.phase();
        let Phase::Gathering(slots) = &mut *phase else { return false };
        let taken = std::mem::take(slots);
        let missing: Vec<usize> = (0..shared.count).filter(|&k| taken[k].is_none()).collect();
        *phase = Phase::Done;
        drop(phase);
        self.remove(shared);
        for (_, reply, _) in taken.into_iter().flatten() {
            let _ = reply.send(Err(shared.failure(missing.clone(), reason.clone())));
        }
        true
    }
}

impl<W: Send + 'static, A: Send + 'static> Gatherer<W, A> {
    /// Joins part `part` of the collective call `key` with `input`, waits
    /// at most `wait` for the other parts, and answers this part's result.
    /// The part that completes the set runs `work` (every part's input, in
    /// part order, and the cancellation that a leaving part sets), which
    /// answers one result per part; `work` must undo what it did when it
    /// sees the cancellation set at its end.
    pub(crate) async fn join(
        &self,
        key: Key,
        part: Part,
        input: W,
        wait: Duration,
        work: impl FnOnce(Vec<W>, &Cancel) -> Result<Vec<A>> + Send + 'static,
    ) -> Result<A> {
        let (tx, rx) = oneshot::channel();
        let attempt = self.attempts.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let (shared, complete) = loop {
            let shared = {
                let mut open = self.open.lock().unwrap_or_else(|p| p.into_inner());
                open.entry(key.clone())
                    .or_insert_with(|| {
                        Arc::new(Shared {
                            key: key.clone(),
                            count: part.count,
                            started: Instant::now(),
                            phase: Mutex::new(Phase::Gathering((0..part.count).map(|_| None).collect())),
                        })
                    })
                    .clone()
            };
            if shared.count != part.count {
                return Err(CalorError::InvalidArgument {
                    field: "part.count".into(),
                    reason: format!("{} parts, but {} gathers {}", part.count, key.what(), shared.count),
                });
            }
            let mut phase = shared.phase();
            let Phase::Gathering(slots) = &mut *phase else {
                // Completed or failed a moment ago, and not yet out of the
                // map: take it out and gather anew.
                drop(phase);
                self.remove(&shared);
                continue;
            };
            if let Some((_, earlier, _)) = slots[part.index].take() {
                let _ = earlier.send(Err(CalorError::PartsMissing {
                    what: key.what(),
                    parts: part.count,
                    missing: vec![],
                    reason: format!("part {} sent it again (a retry takes this attempt's place)", part.index),
                    waited_seconds: shared.started.elapsed().as_secs_f64(),
                }));
            }
            slots[part.index] = Some((input, tx, attempt));
            let complete = if slots.iter().all(Option::is_some) {
                let taken = std::mem::take(slots);
                let cancel = Cancel::default();
                *phase = Phase::Running { cancel: cancel.clone(), gone: Vec::new() };
                Some((taken, cancel))
            } else {
                None
            };
            drop(phase);
            break (shared, complete);
        };
        let mut leave = Leave { gatherer: self, shared: shared.clone(), index: part.index, attempt, armed: true };
        if let Some((taken, cancel)) = complete {
            self.remove(&shared);
            let (inputs, replies): (Vec<W>, Vec<Reply<A>>) =
                taken.into_iter().flatten().map(|(w, r, _)| (w, r)).unzip();
            let s = shared.clone();
            tokio::task::spawn_blocking(move || {
                let r = work(inputs, &cancel);
                let gone = match std::mem::replace(&mut *s.phase(), Phase::Done) {
                    Phase::Running { gone, .. } => gone,
                    _ => Vec::new(),
                };
                let r = match r {
                    _ if !gone.is_empty() => {
                        let reason = format!("part(s) left while {} ran; it was undone", s.key.what());
                        Err(s.failure(gone, reason))
                    }
                    r => r,
                };
                match r {
                    Ok(answers) => {
                        for (reply, a) in replies.into_iter().zip(answers) {
                            let _ = reply.send(Ok(a));
                        }
                    }
                    Err(e) => {
                        for reply in replies {
                            let _ = reply.send(Err(e.duplicate()));
                        }
                    }
                }
            });
        }
        let mut rx = rx;
        let r = match tokio::time::timeout(wait, &mut rx).await {
            Ok(r) => r,
            Err(_) => {
                let waited = shared.started.elapsed().as_secs_f64();
                let reason = format!("not every part arrived within {waited:.3} s (--part-wait or a part's deadline)");
                if self.fail_waiting(&shared, reason) {
                    leave.armed = false;
                }
                rx.await
            }
        };
        leave.armed = false;
        r.unwrap_or_else(|_| Err(CalorError::Internal { reason: format!("{} ended without an answer", key.what()) }))
    }
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::{AtomicUsize, Ordering};

    use super::*;

    #[tokio::test(flavor = "multi_thread")]
    async fn the_work_runs_once_for_every_part_and_a_missing_part_is_named() {
        let g: Gatherer<u32, u32> = Gatherer::default();
        let runs = Arc::new(AtomicUsize::new(0));
        let part = |index| Part { index, count: 2 };
        let join = |k: usize| {
            let runs = runs.clone();
            g.join(Key::Commit, part(k), 10 * k as u32, Duration::from_secs(5), move |inputs, _| {
                runs.fetch_add(1, Ordering::SeqCst);
                Ok(inputs.iter().map(|x| x + 1).collect())
            })
        };
        // The inputs in part order, each part its own answer, the work once.
        let (b, a) = tokio::join!(join(1), join(0));
        assert_eq!((a.unwrap(), b.unwrap()), (1, 11));
        assert_eq!(runs.load(Ordering::SeqCst), 1);
        // Part 1 of 3 alone: refused after the wait, naming parts 0 and 2.
        let t = Instant::now();
        let e = g
            .join(Key::Rollback, Part { index: 1, count: 3 }, 0, Duration::from_millis(50), |_, _| {
                panic!("the work must not run")
            })
            .await
            .unwrap_err();
        assert!(t.elapsed() >= Duration::from_millis(50));
        assert!(matches!(e, CalorError::PartsMissing { ref missing, parts: 3, .. } if missing == &[0, 2]), "{e}");
        assert!(g.open.lock().unwrap().is_empty(), "a failed gathering is gone");
        // Another part count than the open gathering's is refused.
        let waiting = g.join(Key::Commit, part(0), 0, Duration::from_millis(200), |_, _| Ok(vec![0, 0]));
        let other = async {
            tokio::time::sleep(Duration::from_millis(20)).await;
            g.join(Key::Commit, Part { index: 0, count: 3 }, 0, Duration::from_millis(10), |_, _| Ok(vec![0; 3])).await
        };
        let (w, o) = tokio::join!(waiting, other);
        assert!(matches!(o, Err(CalorError::InvalidArgument { ref field, .. }) if field == "part.count"));
        assert!(matches!(w, Err(CalorError::PartsMissing { ref missing, .. }) if missing == &[1]));
    }
}
