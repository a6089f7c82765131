//! Deterministic data parallelism on scoped threads: results in item order, whatever the
//! thread count.

/// `f` over `items` on `threads` workers, results in item order.
pub fn parallel_map<T: Sync, R: Send + Default + Clone>(
    items: &[T],
    threads: usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    parallel_map_with(items, threads, || (), |_, a| f(a))
}

/// [`parallel_map`] with per-worker scratch made by `init` (e.g. a traversal stack).
pub fn parallel_map_with<T: Sync, S, R: Send + Default + Clone>(
    items: &[T],
    threads: usize,
    init: impl Fn() -> S + Sync,
    f: impl Fn(&mut S, &T) -> R + Sync,
) -> Vec<R> {
    let mut out = vec![R::default(); items.len()];
    let chunk = items.len().div_ceil(threads.max(1)).max(1);
    std::thread::scope(|s| {
        for (src, dst) in items.chunks(chunk).zip(out.chunks_mut(chunk)) {
            let (f, init) = (&f, &init);
            s.spawn(move || {
                let mut scratch = init();
                for (a, b) in src.iter().zip(dst) {
                    *b = f(&mut scratch, a);
                }
            });
        }
    });
    out
}
