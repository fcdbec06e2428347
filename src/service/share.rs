//! Bounded shares of the server's heavy synchronous work. Renders (and drawings) take render
//! slots; camera fits, model imports and training-job cost estimates, which take seconds,
//! take slots of their own ([`WorkShare`]), so that however many of them arrive, renders
//! keep their slots. A request that would wait longer than the request timeout for its
//! share is refused at once (`429` with `Retry-After`) instead of timing out in the queue.
//! Raster sketches are vectorized under a [`RasterShare`]: slots, and a memory budget each
//! picture reserves its bound from.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::sync::{OwnedSemaphorePermit, Semaphore, TryAcquireError};
use tokio::time::Instant;

/// How often a waiting request checks whether it can still finish in time.
const RECHECK: Duration = Duration::from_millis(200);

/// How much a new duration moves the running mean (an exponential moving average).
const MEAN_WEIGHT: f64 = 0.3;

/// A share of `permits` pieces of work at once, with the mean duration of recent ones.
pub struct WorkShare {
    permits: usize,
    semaphore: Arc<Semaphore>,
    waiting: AtomicUsize,
    mean_secs: Mutex<f64>,
}

/// Why a piece of work could not have its share.
#[derive(Debug, PartialEq)]
pub enum ShareRefused {
    /// The wait and the work together would pass the timeout.
    TooLong {
        /// The expected wait, seconds.
        wait_secs: f64,
        /// The expected work, seconds (the recent mean).
        run_secs: f64,
    },
    /// The server is shutting down.
    Closed,
}

impl WorkShare {
    /// A share of `permits` (at least 1) whose work takes about `typical` until measured.
    pub fn new(permits: usize, typical: Duration) -> Self {
        let permits = permits.max(1);
        Self {
            permits,
            semaphore: Arc::new(Semaphore::new(permits)),
            waiting: AtomicUsize::new(0),
            mean_secs: Mutex::new(typical.as_secs_f64()),
        }
    }

    /// The mean duration of its recent work, seconds.
    pub fn mean_secs(&self) -> f64 {
        *self.mean_secs.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// How long a newcomer would wait for a permit, seconds: nothing while one is free, else
    /// a round of the mean duration for every `permits` already waiting, and one for those
    /// running.
    pub fn expected_wait_secs(&self) -> f64 {
        if self.semaphore.available_permits() > 0 {
            return 0.0;
        }
        let rounds = self.waiting.load(Ordering::SeqCst) / self.permits + 1;
        rounds as f64 * self.mean_secs()
    }

    /// A permit, for work that must end by `deadline`: refused at once when the expected
    /// wait and the work together would pass it, and given up while waiting once the time
    /// left is shorter than the work's (its mean measured meanwhile).
    pub async fn acquire(&self, deadline: Instant) -> Result<OwnedSemaphorePermit, ShareRefused> {
        let left = || deadline.saturating_duration_since(Instant::now()).as_secs_f64();
        let (wait_secs, run_secs) = (self.expected_wait_secs(), self.mean_secs());
        if wait_secs > 0.0 && wait_secs + run_secs > left() {
            return Err(ShareRefused::TooLong { wait_secs, run_secs });
        }
        let _waiting = Waiting::count(&self.waiting);
        let mut permit = std::pin::pin!(self.semaphore.clone().acquire_owned());
        loop {
            tokio::select! {
                acquired = &mut permit => return acquired.map_err(|_| ShareRefused::Closed),
                () = tokio::time::sleep(RECHECK) => {
                    let run_secs = self.mean_secs();
                    if run_secs > left() {
                        let wait_secs = self.expected_wait_secs();
                        return Err(ShareRefused::TooLong { wait_secs, run_secs });
                    }
                }
            }
        }
    }

    /// Records how long a piece of work took.
    pub fn record(&self, took: Duration) {
        let mut mean = self.mean_secs.lock().unwrap_or_else(|p| p.into_inner());
        *mean += MEAN_WEIGHT * (took.as_secs_f64() - *mean);
    }

    /// Pieces running now.
    pub fn in_use(&self) -> usize {
        self.permits.saturating_sub(self.semaphore.available_permits())
    }

    /// Stops handing out permits (shutdown): waiters get [`ShareRefused::Closed`].
    pub fn close(&self) {
        self.semaphore.close();
    }
}

/// One request counted among the waiting while it lives (a dropped future too).
struct Waiting<'a>(&'a AtomicUsize);

impl<'a> Waiting<'a> {
    fn count(waiting: &'a AtomicUsize) -> Self {
        waiting.fetch_add(1, Ordering::SeqCst);
        Waiting(waiting)
    }
}

impl Drop for Waiting<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Raster sketches (PNG, JPEG) vectorized at once, and the memory they may hold together:
/// a picture takes a slot of its own [`WorkShare`] (waited for while it can still finish in
/// time) and reserves its bound (`io::sketch::raster_work_bytes`) from the total, which is
/// refused at once when it is not free now: only pictures holding a slot hold memory, so a
/// full budget is a full pool.
pub struct RasterShare {
    slots: Arc<WorkShare>,
    memory_mib: Arc<Semaphore>,
    total_mib: u32,
}

/// A picture's slot and memory, held by its vectorizing until that has stopped; records the
/// duration when dropped.
pub struct RasterPermit {
    _slot: OwnedSemaphorePermit,
    _memory: OwnedSemaphorePermit,
    slots: Arc<WorkShare>,
    started: std::time::Instant,
}

impl Drop for RasterPermit {
    fn drop(&mut self) {
        self.slots.record(self.started.elapsed());
    }
}

/// Why a picture could not be vectorized now.
#[derive(Debug, PartialEq)]
pub enum RasterRefused {
    /// No slot in time, or a shutdown.
    Share(ShareRefused),
    /// The budget does not have the picture's bound free.
    Memory {
        /// The picture's bound, MiB.
        needed_mib: u32,
        /// Free now, MiB.
        free_mib: u32,
        /// The recent mean vectorizing time, seconds: when to try again.
        run_secs: f64,
    },
}

/// Bytes to whole MiB, rounded up (the budget's unit: a semaphore's permits are counted in
/// `u32` chunks).
fn mib(bytes: u64) -> u32 {
    bytes.div_ceil(1 << 20).min(u32::MAX as u64) as u32
}

impl RasterShare {
    /// `permits` pictures at once (at least 1), holding at most `total_bytes` together.
    pub fn new(permits: usize, total_bytes: u64, typical: Duration) -> Self {
        let total_mib = mib(total_bytes).max(1);
        Self {
            slots: Arc::new(WorkShare::new(permits, typical)),
            memory_mib: Arc::new(Semaphore::new(total_mib as usize)),
            total_mib,
        }
    }

    /// A slot and `bytes` of the budget for a picture to be vectorized by `deadline`.
    pub async fn acquire(
        &self,
        bytes: u64,
        deadline: Instant,
    ) -> Result<RasterPermit, RasterRefused> {
        let slot = self.slots.acquire(deadline).await.map_err(RasterRefused::Share)?;
        let needed_mib = mib(bytes).min(self.total_mib);
        let memory =
            self.memory_mib.clone().try_acquire_many_owned(needed_mib).map_err(|e| match e {
                TryAcquireError::Closed => RasterRefused::Share(ShareRefused::Closed),
                TryAcquireError::NoPermits => RasterRefused::Memory {
                    needed_mib,
                    free_mib: self.memory_mib.available_permits() as u32,
                    run_secs: self.slots.mean_secs(),
                },
            })?;
        Ok(RasterPermit {
            _slot: slot,
            _memory: memory,
            slots: self.slots.clone(),
            started: std::time::Instant::now(),
        })
    }

    /// Bytes of the budget reserved now.
    pub fn reserved_bytes(&self) -> u64 {
        let free = self.memory_mib.available_permits() as u64;
        (self.total_mib as u64).saturating_sub(free) << 20
    }

    /// Pictures being vectorized now.
    pub fn in_use(&self) -> usize {
        self.slots.in_use()
    }

    /// Stops handing out permits (shutdown).
    pub fn close(&self) {
        self.slots.close();
        self.memory_mib.close();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn a_newcomer_is_refused_when_its_wait_would_pass_the_timeout() {
        let share = WorkShare::new(2, Duration::from_secs(4));
        let timeout = Instant::now() + Duration::from_secs(10);
        let first = share.acquire(timeout).await.unwrap();
        assert_eq!(share.expected_wait_secs(), 0.0, "one permit is free");
        let second = share.acquire(timeout).await.unwrap();
        assert_eq!(share.in_use(), 2);
        // Both busy, nobody waiting: one round of 4 s, then 4 s of its own work.
        assert_eq!(share.expected_wait_secs(), 4.0);
        share.record(Duration::from_secs(8));
        // The mean moved toward 8 s: 4 + 0.3 · 4 = 5.2 s; 5.2 + 5.2 > 10.
        assert!((share.mean_secs() - 5.2).abs() < 1e-9);
        let refused = share.acquire(timeout).await.unwrap_err();
        assert!(matches!(refused, ShareRefused::TooLong { wait_secs, run_secs }
            if (wait_secs - 5.2).abs() < 1e-9 && (run_secs - 5.2).abs() < 1e-9));
        drop(first);
        assert!(share.acquire(timeout).await.is_ok(), "a free permit is never refused");
        drop(second);
        share.close();
        assert_eq!(share.acquire(timeout).await.unwrap_err(), ShareRefused::Closed);
    }

    #[tokio::test]
    async fn a_waiting_request_gives_up_once_its_work_no_longer_fits() {
        let share = WorkShare::new(1, Duration::from_millis(400));
        let _busy = share.acquire(Instant::now() + Duration::from_secs(10)).await.unwrap();
        // 0.4 s of wait and 0.4 s of work fit in 1 s: it waits, and gives up once less than
        // 0.4 s is left, before its deadline.
        let started = Instant::now();
        let deadline = started + Duration::from_secs(1);
        assert!(matches!(share.acquire(deadline).await, Err(ShareRefused::TooLong { .. })));
        let gave_up = started.elapsed();
        assert!(gave_up >= Duration::from_millis(550), "it waited: {gave_up:?}");
        assert!(gave_up < Duration::from_secs(1), "before the deadline: {gave_up:?}");
        assert_eq!(share.waiting.load(Ordering::SeqCst), 0, "no longer counted as waiting");
    }

    #[tokio::test]
    async fn a_picture_is_refused_at_once_when_its_memory_is_not_free() {
        let share = RasterShare::new(3, 100 << 20, Duration::from_secs(2));
        let deadline = Instant::now() + Duration::from_secs(10);
        let big = share.acquire(70 << 20, deadline).await.unwrap();
        assert_eq!(share.reserved_bytes(), 70 << 20);
        // A slot is free, 30 MiB are not enough for 40: refused now, not queued.
        let started = Instant::now();
        let refused = share.acquire(40 << 20, deadline).await.err();
        assert!(started.elapsed() < Duration::from_millis(100));
        assert!(matches!(
            refused,
            Some(RasterRefused::Memory { needed_mib: 40, free_mib: 30, .. })
        ));
        assert_eq!(share.in_use(), 1, "the refused picture's slot went back");
        let small = share.acquire(30 << 20, deadline).await.unwrap();
        drop(big);
        assert_eq!(share.reserved_bytes(), 30 << 20, "a permit's memory returns when dropped");
        // A bound over the whole budget takes all of it (the limits keep it from happening).
        drop(small);
        let all = share.acquire(1 << 40, deadline).await.unwrap();
        assert_eq!(share.reserved_bytes(), 100 << 20);
        drop(all);
        share.close();
        assert!(matches!(
            share.acquire(1, deadline).await.err(),
            Some(RasterRefused::Share(ShareRefused::Closed))
        ));
    }
}
