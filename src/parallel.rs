//! Deterministic parallel work over chunks: each chunk's result lands in its
//! own slot, so the output (and any sum taken over it in chunk order) does
//! not depend on which thread ran what.

/// Threads to use (`HEXCAL_THREADS`, else the available cores, at most 8),
/// read once per process (the standard library reads cgroup files for it).
pub fn threads() -> usize {
    if let Some(t) = LOCAL_THREADS.with(|c| c.get()) {
        return t;
    }
    static THREADS: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *THREADS.get_or_init(|| {
        std::env::var("HEXCAL_THREADS")
            .ok()
            .and_then(|v| v.parse::<usize>().ok())
            .filter(|&t| t > 0)
            .unwrap_or_else(|| {
                std::thread::available_parallelism()
                    .map_or(1, |n| n.get())
                    .min(8)
            })
    })
}

thread_local! {
    static LOCAL_THREADS: std::cell::Cell<Option<usize>> = const { std::cell::Cell::new(None) };
}

/// Run `f` with [`threads`] returning `n` (at least 1) on this thread, e.g.
/// one thread per call when a caller runs several calls side by side.
pub fn with_threads<R>(n: usize, f: impl FnOnce() -> R) -> R {
    let prev = LOCAL_THREADS.with(|c| c.replace(Some(n.max(1))));
    let r = f();
    LOCAL_THREADS.with(|c| c.set(prev));
    r
}

/// The ranges of `n` items in chunks of `size` (the last one shorter).
pub fn chunks(n: usize, size: usize) -> Vec<std::ops::Range<usize>> {
    let size = size.max(1);
    (0..n.div_ceil(size))
        .map(|c| c * size..((c + 1) * size).min(n))
        .collect()
}

thread_local! {
    static WAITING: std::cell::RefCell<Option<std::rc::Rc<rayon::ThreadPool>>> =
        const { std::cell::RefCell::new(None) };
}

/// Run `f` with [`threads`]` - 1` threads kept for it: each [`run_chunks`]
/// of `f` on this thread hands its chunks to them instead of starting
/// threads. For work of many short rounds (DETMAX scores its candidates
/// in about 320): a thread's start and join cost 47 to 88 us on the
/// project's VM. The kept threads spin for a while after each round, which
/// slows other work on the cores, so they stop when `f` returns. The
/// results are the same as without them.
pub fn with_waiting_threads<R>(f: impl FnOnce() -> R) -> R {
    let t = threads();
    if t <= 1 {
        return f();
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(t - 1)
        .thread_name(|i| format!("hexcal-{i}"))
        .build()
        .expect("the system starts the threads");
    /// Restores the previous pool, also when `f` panics.
    struct Restore(Option<std::rc::Rc<rayon::ThreadPool>>);
    impl Drop for Restore {
        fn drop(&mut self) {
            WAITING.with(|w| *w.borrow_mut() = self.0.take());
        }
    }
    let _restore = Restore(WAITING.with(|w| w.replace(Some(std::rc::Rc::new(pool)))));
    f()
}

/// [`run_chunks`] for work that cannot fail.
pub fn map_chunks<T: Send>(
    chunks: &[std::ops::Range<usize>],
    work: impl Fn(std::ops::Range<usize>) -> T + Sync,
) -> Vec<T> {
    run_chunks(chunks, |r| Ok::<_, std::convert::Infallible>(work(r)))
        .unwrap_or_else(|e| match e {})
}

/// Run `work` on every chunk, on up to [`threads`] threads (none started
/// for a single chunk); the results come back in chunk order.
pub fn run_chunks<T: Send, E: Send>(
    chunks: &[std::ops::Range<usize>],
    work: impl Fn(std::ops::Range<usize>) -> Result<T, E> + Sync,
) -> Result<Vec<T>, E> {
    // One chunk never asks for the thread count (the first call reads
    // cgroup files).
    let t = if chunks.len() <= 1 {
        1
    } else {
        threads().min(chunks.len())
    };
    if t <= 1 {
        return chunks.iter().map(|c| work(c.clone())).collect();
    }
    let next = std::sync::atomic::AtomicUsize::new(0);
    let slots: Vec<std::sync::Mutex<Option<Result<T, E>>>> =
        chunks.iter().map(|_| std::sync::Mutex::new(None)).collect();
    let worker = || loop {
        let c = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        if c >= chunks.len() {
            break;
        }
        let r = work(chunks[c].clone());
        *slots[c].lock().expect("no thread panics holding a slot") = Some(r);
    };
    // The calling thread works too: one thread fewer to start, or to wake
    // within `with_waiting_threads`.
    match WAITING.with(|w| w.borrow().clone()) {
        Some(pool) if pool.current_num_threads() >= t - 1 => pool.in_place_scope(|s| {
            for _ in 1..t {
                s.spawn(|_| worker());
            }
            worker();
        }),
        _ => std::thread::scope(|s| {
            for _ in 1..t {
                s.spawn(worker);
            }
            worker();
        }),
    }
    slots
        .into_iter()
        .map(|m| {
            m.into_inner()
                .expect("no thread panics holding a slot")
                .expect("every chunk ran")
        })
        .collect()
}

/// Fill `data` in chunks of `size` values on the threads: `work(i, chunk)`
/// writes chunk `i` and returns its result, by [`run_chunks`]. The results
/// come in chunk order, and the first error in chunk order is returned, so
/// the outcome does not depend on the threads either.
pub fn fill_chunks<T: Send, R: Send, E: Send>(
    data: &mut [T],
    size: usize,
    work: impl Fn(usize, &mut [T]) -> Result<R, E> + Sync,
) -> Result<Vec<R>, E> {
    let parts: Vec<std::sync::Mutex<&mut [T]>> = data
        .chunks_mut(size.max(1))
        .map(std::sync::Mutex::new)
        .collect();
    let index: Vec<std::ops::Range<usize>> = (0..parts.len()).map(|k| k..k + 1).collect();
    run_chunks(&index, |r| {
        let mut chunk = parts[r.start]
            .lock()
            .expect("no thread panics holding a chunk");
        work(r.start, &mut chunk)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Within `with_waiting_threads`, the chunks run on the caller and the
    /// kept threads only (no thread started), with the results of one
    /// thread; afterwards the kept threads are gone from the caller.
    #[test]
    fn waiting_threads_run_the_chunks_with_the_same_results() {
        let chunks = chunks(200, 4);
        let work = |r: std::ops::Range<usize>| {
            std::thread::sleep(std::time::Duration::from_micros(200));
            let name = std::thread::current().name().unwrap_or("").to_string();
            (r.map(|k| k * k).sum::<usize>(), name)
        };
        let one = with_threads(1, || map_chunks(&chunks, work));
        let me = std::thread::current().name().unwrap_or("").to_string();
        let kept = with_threads(3, || with_waiting_threads(|| map_chunks(&chunks, work)));
        assert_eq!(kept.len(), 50);
        for ((a, _), (b, name)) in one.iter().zip(&kept) {
            assert_eq!(a, b);
            assert!(*name == me || name.starts_with("hexcal-"), "{name}");
        }
        // 50 chunks of 0.2 ms: the two kept threads take some of them.
        assert!(kept.iter().any(|(_, n)| n.starts_with("hexcal-")));
        assert!(WAITING.with(|w| w.borrow().is_none()));
    }

    /// Every value written by its chunk, the chunks' results in order, and
    /// the first failing chunk's error whatever the threads.
    #[test]
    fn fill_chunks_writes_every_chunk_and_reports_the_first_error() {
        for t in [1, 3] {
            with_threads(t, || {
                let mut data = vec![0usize; 1000];
                let lens = fill_chunks(&mut data, 64, |i, chunk| {
                    for (j, x) in chunk.iter_mut().enumerate() {
                        *x = i * 64 + j;
                    }
                    Ok::<_, usize>(chunk.len())
                })
                .unwrap();
                assert!(data.iter().enumerate().all(|(k, &x)| k == x));
                // The chunks' results in chunk order: 15 of 64, then 40.
                assert_eq!(lens.len(), 16);
                assert!(lens[..15].iter().all(|&l| l == 64) && lens[15] == 40);
                let err = fill_chunks(
                    &mut data,
                    64,
                    |i, _| if i % 5 == 3 { Err(i) } else { Ok(()) },
                );
                assert_eq!(err, Err(3));
            });
        }
    }
}
