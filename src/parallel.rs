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
    let t = threads().min(chunks.len());
    if t <= 1 {
        return chunks.iter().map(|c| work(c.clone())).collect();
    }
    let next = std::sync::atomic::AtomicUsize::new(0);
    let slots: Vec<std::sync::Mutex<Option<Result<T, E>>>> =
        chunks.iter().map(|_| std::sync::Mutex::new(None)).collect();
    std::thread::scope(|s| {
        for _ in 0..t {
            s.spawn(|| loop {
                let c = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                if c >= chunks.len() {
                    break;
                }
                let r = work(chunks[c].clone());
                *slots[c].lock().expect("no thread panics holding a slot") = Some(r);
            });
        }
    });
    slots
        .into_iter()
        .map(|m| {
            m.into_inner()
                .expect("no thread panics holding a slot")
                .expect("every chunk ran")
        })
        .collect()
}
