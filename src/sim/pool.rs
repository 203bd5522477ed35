//! A persistent pool of worker threads for stepping shards: started once with the [`super::SimEnv`],
//! parked on a condition variable between steps, woken for each [`Pool::run`] (no thread start per step).

use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;

/// The job of one [`Pool::run`] call, with its lifetime erased (see the proof in [`Pool::run`]).
type Job = &'static (dyn Fn() + Sync);

#[derive(Default)]
struct State {
    /// The job of the current round, `None` between rounds.
    job: Option<Job>,
    /// Bumped by every round, so that a worker runs each round's job once.
    round: u64,
    /// Workers that have not finished the current round.
    running: usize,
    /// A worker's job panicked during the current round.
    panicked: bool,
    shutdown: bool,
}

#[derive(Default)]
struct Shared {
    state: Mutex<State>,
    /// Signalled when a round starts (or on shutdown).
    start: Condvar,
    /// Signalled when the last worker of a round finishes.
    done: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// `workers` threads besides the caller's: [`Pool::run`] runs a job on all of them and on the calling
/// thread, and returns once every one has finished it.
pub struct Pool {
    shared: Arc<Shared>,
    handles: Vec<JoinHandle<()>>,
}

impl Pool {
    /// Starts `workers` parked threads (0: [`Pool::run`] runs the job on the calling thread only).
    pub fn new(workers: usize) -> Pool {
        let shared = Arc::new(Shared::default());
        let handles = (0..workers)
            .map(|k| {
                let shared = shared.clone();
                std::thread::Builder::new()
                    .name(format!("mrs-sim-{k}"))
                    .spawn(move || worker(&shared))
                    .expect("the simulator's worker threads start")
            })
            .collect();
        Pool { shared, handles }
    }

    /// Runs `job` once on every worker and once on the calling thread, and returns when all have
    /// finished (a job typically takes work items from a shared counter until none is left). A panic
    /// in a worker's call is raised again here.
    pub fn run(&self, job: &(dyn Fn() + Sync)) {
        if self.handles.is_empty() {
            job();
            return;
        }
        // SAFETY: only the lifetime is changed. The erased reference is stored in `State::job` and
        // read by workers only while `State::running > 0` for this round: a worker copies it out under
        // the lock after seeing the new round, calls it, and then decrements `running` under the lock,
        // never touching it afterwards. `Wait` (below) takes the job out of the state and blocks until
        // `running == 0` before this function returns, also when the caller's own `job()` panics (its
        // `Drop` runs during unwinding). So every use of the reference happens while `job` is
        // borrowed by this call.
        let erased: Job = unsafe { std::mem::transmute::<&(dyn Fn() + Sync), Job>(job) };
        {
            let mut st = self.shared.lock();
            st.job = Some(erased);
            st.round += 1;
            st.running = self.handles.len();
            st.panicked = false;
        }
        self.shared.start.notify_all();
        let wait = Wait(&self.shared);
        job();
        drop(wait);
        if std::mem::take(&mut self.shared.lock().panicked) {
            panic!("a simulator worker thread panicked");
        }
    }
}

/// Blocks, when dropped, until the current round's workers have all finished, then clears its job.
struct Wait<'a>(&'a Shared);

impl Drop for Wait<'_> {
    fn drop(&mut self) {
        let mut st = self.0.lock();
        while st.running > 0 {
            st = self.0.done.wait(st).unwrap_or_else(PoisonError::into_inner);
        }
        st.job = None;
    }
}

fn worker(shared: &Shared) {
    let mut seen = 0u64;
    loop {
        let job = {
            let mut st = shared.lock();
            while st.round == seen && !st.shutdown {
                st = shared.start.wait(st).unwrap_or_else(PoisonError::into_inner);
            }
            if st.shutdown {
                return;
            }
            seen = st.round;
            st.job
        };
        let ok = match job {
            Some(job) => std::panic::catch_unwind(std::panic::AssertUnwindSafe(job)).is_ok(),
            None => true,
        };
        let mut st = shared.lock();
        st.panicked |= !ok;
        st.running -= 1;
        if st.running == 0 {
            shared.done.notify_all();
        }
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        self.shared.lock().shutdown = true;
        self.shared.start.notify_all();
        for h in self.handles.drain(..) {
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Pool;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn every_thread_runs_each_round_once() {
        let pool = Pool::new(3);
        for round in 1..=50 {
            let calls = AtomicUsize::new(0);
            pool.run(&|| {
                calls.fetch_add(1, Ordering::Relaxed);
            });
            assert_eq!(calls.load(Ordering::Relaxed), 4, "round {round}");
        }
    }

    #[test]
    fn a_worker_panic_is_raised_in_the_caller_and_the_pool_goes_on() {
        let pool = Pool::new(1);
        let main = std::thread::current().id();
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            pool.run(&|| assert_eq!(std::thread::current().id(), main, "worker fails"));
        }));
        assert!(r.is_err());
        let calls = AtomicUsize::new(0);
        pool.run(&|| {
            calls.fetch_add(1, Ordering::Relaxed);
        });
        assert_eq!(calls.load(Ordering::Relaxed), 2);
    }
}
