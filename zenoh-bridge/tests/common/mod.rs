//! Shared helpers of the bridge's integration tests.
#![allow(dead_code)]

use std::sync::mpsc;
use std::time::Duration;

/// A loopback TCP port that was free a moment ago (the OS picks it and the probe closes again),
/// so parallel tests and other programs on the machine do not collide on fixed ports.
pub fn free_port() -> u16 {
    free_ports::<1>()[0]
}

/// `N` distinct free loopback ports (every probe stays open until all are picked, so the OS
/// cannot hand out one port twice).
pub fn free_ports<const N: usize>() -> [u16; N] {
    let probes: Vec<std::net::TcpListener> = (0..N)
        .map(|_| std::net::TcpListener::bind("127.0.0.1:0").expect("a free port"))
        .collect();
    core::array::from_fn(|i| probes[i].local_addr().expect("a bound port").port())
}

/// Runs `f` on a thread of its own and waits for its result, at most `limit`: the test fails
/// when the awaited event (`what`) does not come, never because it came slowly. Pick `limit`
/// far above the normal time and far below the timeouts the code under test could wait out
/// instead of noticing the event.
pub fn await_event<T: Send + 'static>(
    what: &str,
    limit: Duration,
    f: impl FnOnce() -> T + Send + 'static,
) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(limit)
        .unwrap_or_else(|e| panic!("{what}: nothing after {limit:?} ({e})"))
}
