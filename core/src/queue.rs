//! A work queue: a few threads take the items of a list in order, each running a job to the
//! end; one failure stops new items from starting. Used where jobs are few and long and a
//! static split would leave a thread idle (the generator's episode groups); [`run_graph`] does
//! the same for jobs that wait for others (the training runs, rollouts and predictions of
//! `evr reproduce`).
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Condvar, Mutex};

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

/// A job of [`run_graph`] and the jobs it waits for.
#[derive(Debug, Clone, PartialEq)]
pub struct Node<T> {
    /// What the job works on.
    pub item: T,
    /// Indices of the earlier nodes that must have finished (successfully) before it starts.
    pub after: Vec<usize>,
}

/// Which nodes have started and finished, and whether one failed.
struct Board {
    started: Vec<bool>,
    done: Vec<bool>,
    running: usize,
    failed: bool,
}

impl Board {
    /// The first node in list order that has not started and whose dependencies are done.
    fn next_ready<T>(&self, nodes: &[Node<T>]) -> Option<usize> {
        (0..nodes.len()).find(|&i| !self.started[i] && nodes[i].after.iter().all(|&d| self.done[d]))
    }
}

/// Runs `job` on every node of `nodes` on `workers` threads (at least one), a node starting
/// when every node of its `after` has finished: a free thread takes the first ready node in
/// list order (so the list order is the priority), and waits while none is ready but some are
/// running. After a job fails no new node starts. Returns each node's result in node order,
/// `None` for the nodes that never started.
///
/// # Panics
/// When a node waits for itself or a later node (the list must be in dependency order).
pub fn run_graph<T, R, E>(
    nodes: &[Node<T>],
    workers: usize,
    job: impl Fn(&T) -> Result<R, E> + Sync,
) -> Vec<Option<Result<R, E>>>
where
    T: Sync,
    R: Send,
    E: Send,
{
    for (i, n) in nodes.iter().enumerate() {
        assert!(
            n.after.iter().all(|&d| d < i),
            "node {i} waits for a node that is not before it: {:?}",
            n.after
        );
    }
    let board = Mutex::new(Board {
        started: vec![false; nodes.len()],
        done: vec![false; nodes.len()],
        running: 0,
        failed: false,
    });
    let changed = Condvar::new();
    let slots: Vec<Mutex<Option<Result<R, E>>>> = nodes.iter().map(|_| Mutex::new(None)).collect();
    // The board's lock is never held while a job runs, so a panicking job cannot poison it.
    let lock = || board.lock().unwrap_or_else(|p| p.into_inner());
    std::thread::scope(|s| {
        for _ in 0..workers.clamp(1, nodes.len().max(1)) {
            s.spawn(|| {
                let mut b = lock();
                loop {
                    if b.failed {
                        break;
                    }
                    let Some(i) = b.next_ready(nodes) else {
                        if b.running == 0 {
                            break; // every node started (or none can start)
                        }
                        b = changed.wait(b).unwrap_or_else(|p| p.into_inner());
                        continue;
                    };
                    b.started[i] = true;
                    b.running += 1;
                    drop(b);
                    let r = job(&nodes[i].item);
                    let ok = r.is_ok();
                    *slots[i].lock().unwrap_or_else(|p| p.into_inner()) = Some(r);
                    b = lock();
                    b.running -= 1;
                    b.done[i] = ok;
                    b.failed |= !ok;
                    changed.notify_all();
                }
            });
        }
    });
    slots
        .into_iter()
        .map(|s| s.into_inner().unwrap_or_else(|p| p.into_inner()))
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

    fn node(item: u32, after: &[usize]) -> Node<u32> {
        Node {
            item,
            after: after.to_vec(),
        }
    }

    #[test]
    fn a_node_starts_only_after_the_nodes_it_waits_for() {
        // A diamond and a chain: 0 → {1, 2} → 3 → 4, and 5 free.
        let nodes = vec![
            node(0, &[]),
            node(1, &[0]),
            node(2, &[0]),
            node(3, &[1, 2]),
            node(4, &[3]),
            node(5, &[]),
        ];
        for workers in [1, 2, 3, 8] {
            let log = Mutex::new(Vec::new());
            let r = run_graph(&nodes, workers, |&x| {
                log.lock().unwrap().push(("start", x));
                std::thread::sleep(std::time::Duration::from_millis(2));
                log.lock().unwrap().push(("end", x));
                Ok::<u32, String>(x * 10)
            });
            let got: Vec<u32> = r.into_iter().map(|x| x.unwrap().unwrap()).collect();
            assert_eq!(got, vec![0, 10, 20, 30, 40, 50]);
            let log = log.into_inner().unwrap();
            let at = |what: &str, x: u32| log.iter().position(|e| *e == (what, x)).unwrap();
            for (i, n) in nodes.iter().enumerate() {
                for &d in &n.after {
                    assert!(
                        at("end", d as u32) < at("start", i as u32),
                        "{workers} workers: node {i} started before node {d} ended: {log:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_failure_starts_nothing_new_and_leaves_the_dependents_unstarted() {
        let nodes = vec![node(0, &[]), node(1, &[0]), node(2, &[1]), node(3, &[])];
        let r = run_graph(&nodes, 1, |&x| {
            if x == 1 {
                Err(format!("node {x}"))
            } else {
                Ok(x)
            }
        });
        assert_eq!(r[0], Some(Ok(0)));
        assert_eq!(r[1], Some(Err("node 1".to_string())));
        // One worker takes the first ready node in list order: 3 would come after 2.
        assert_eq!((r[2].clone(), r[3].clone()), (None, None));
        assert!(run_graph(&[] as &[Node<u8>], 2, |&x| Ok::<u8, ()>(x)).is_empty());
    }

    #[test]
    #[should_panic(expected = "waits for a node that is not before it")]
    fn a_node_that_waits_for_a_later_one_is_refused() {
        let _ = run_graph(&[node(0, &[1]), node(1, &[])], 2, |&x| Ok::<u32, ()>(x));
    }
}
