//! A work queue: a few threads take the items of a list in order, each running a job to the
//! end; one failure stops new items from starting. Used where jobs are few and long and a
//! static split would leave a thread idle (the generator's episode groups, the predictions of
//! `evr reproduce`).
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Runs `job` on the items of `items` on `workers` threads (at least one, at most one per
/// item), each thread running `setup` once and then taking the next item not yet taken, so the
/// items start in list order. Returns the results in item order up to the first item that
/// never started: after a job fails no new item starts, so collecting the list into a
/// `Result` gives the first failure in list order.
pub fn run_in_order<T, R, E>(
    items: &[T],
    workers: usize,
    setup: impl Fn() + Sync,
    job: impl Fn(&T) -> Result<R, E> + Sync,
) -> Vec<Result<R, E>>
where
    T: Sync,
    R: Send,
    E: Send,
{
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let slots: Vec<Mutex<Option<Result<R, E>>>> = items.iter().map(|_| Mutex::new(None)).collect();
    std::thread::scope(|s| {
        for _ in 0..workers.clamp(1, items.len().max(1)) {
            s.spawn(|| {
                setup();
                while !failed.load(Ordering::Relaxed) {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(item) = items.get(i) else { break };
                    let r = job(item);
                    failed.fetch_or(r.is_err(), Ordering::Relaxed);
                    // A slot is only ever locked here, once: it cannot be poisoned.
                    *slots[i].lock().unwrap_or_else(|p| p.into_inner()) = Some(r);
                }
            });
        }
    });
    slots
        .into_iter()
        .map_while(|s| s.into_inner().unwrap_or_else(|p| p.into_inner()))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_item_in_order_with_setup_once_per_thread() {
        let items: Vec<u64> = (0..50).collect();
        let setups = AtomicUsize::new(0);
        let r = run_in_order(
            &items,
            3,
            || {
                setups.fetch_add(1, Ordering::Relaxed);
            },
            |&x| Ok::<u64, String>(x * x),
        );
        let got: Vec<u64> = r.into_iter().map(Result::unwrap).collect();
        assert_eq!(got, items.iter().map(|x| x * x).collect::<Vec<_>>());
        assert_eq!(setups.load(Ordering::Relaxed), 3);
        // No more threads than items, and at least one.
        let setups = AtomicUsize::new(0);
        let one = run_in_order(
            &[7u8],
            0,
            || {
                setups.fetch_add(1, Ordering::Relaxed);
            },
            |&x| Ok::<u8, ()>(x),
        );
        assert_eq!((one.len(), setups.load(Ordering::Relaxed)), (1, 1));
        assert!(run_in_order(&[] as &[u8], 4, || {}, |&x| Ok::<u8, ()>(x)).is_empty());
    }

    #[test]
    fn a_failure_stops_new_items_and_is_the_first_error_in_order() {
        let items: Vec<u32> = (0..1000).collect();
        let started = AtomicUsize::new(0);
        let r = run_in_order(
            &items,
            2,
            || {},
            |&x| {
                started.fetch_add(1, Ordering::Relaxed);
                if x == 5 {
                    Err(format!("item {x}"))
                } else {
                    Ok(x)
                }
            },
        );
        assert!(
            started.load(Ordering::Relaxed) < 100,
            "items kept starting after the failure"
        );
        assert!(r.len() >= 6 && r.len() < 100);
        assert_eq!(
            r.into_iter().collect::<Result<Vec<_>, _>>(),
            Err("item 5".to_string())
        );
    }
}
