//! The bridge's status poller (`fleet::watched::ask_all`) asks every machine before it
//! waits on any: a detector that never answers (stopped, hung) costs its own machine the
//! request timeout, once per round, and delays no other machine's state.
//!
//! In one process, under its own iceoryx2 prefix: three detector status servers that
//! answer (from a thread) and five that never read their requests. One round must
//! deliver the three answered machines, with their status, before any of the five, and
//! the five without a status. The five are listed first: a poller that asked one machine
//! after another would wait out each one's timeout before it reached the three, and
//! deliver a hung machine first. The round's duration is printed, not checked (about one
//! timeout when asked together).

mod common;

use gearwatch::detect::Monitor;
use gearwatch::fleet::watched::{Clients, ask_all};
use gearwatch::ipc::{self, detector};
use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

#[test]
fn a_hung_detector_delays_only_its_own_machine() {
    // Declared first, so dropped last: after the nodes, it clears the prefix from /dev/shm.
    let px = common::procs::prefix();
    ipc::set_prefix(Some(&px), "test prefix").unwrap();
    let answering = ["up0", "up1", "up2"];
    let hung = ["hung0", "hung1", "hung2", "hung3", "hung4"];
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let server_stop = Arc::clone(&stop);
    let servers = std::thread::spawn(move || {
        let node = ipc::node("test-detectors").unwrap();
        let cfg = gearwatch::config::Config::embedded().detector;
        let up: Vec<_> = answering
            .iter()
            .map(|m| {
                let status = detector::DetectorStatus::fresh(Monitor::new(m, cfg.clone()).status());
                (
                    detector::server(&node, m).unwrap(),
                    detector::JsonMessage::of(true, &status).unwrap(),
                )
            })
            .collect();
        // Servers that exist (so requests can be sent) but never read them.
        let _down: Vec<_> = hung
            .iter()
            .map(|m| detector::server(&node, m).unwrap())
            .collect();
        ready_tx.send(()).unwrap();
        while !server_stop.load(Ordering::Relaxed) {
            for (s, reply) in &up {
                while let Ok(Some(req)) = s.receive() {
                    let _ = req.send_copy(*reply);
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    });
    ready_rx.recv().unwrap();

    let node = ipc::node("test-poller").unwrap();
    let mut clients: BTreeMap<String, Clients> = BTreeMap::new();
    let machines: Vec<(String, bool)> = hung
        .iter()
        .chain(&answering)
        .map(|m| (m.to_string(), false))
        .collect();
    let t0 = Instant::now();
    let mut order = Vec::new();
    let finished = ask_all(&node, &mut clients, &machines, |a| {
        order.push((a.machine.clone(), a.detector.is_some(), t0.elapsed()));
        true
    });
    let round = t0.elapsed();
    stop.store(true, Ordering::Relaxed);
    servers.join().unwrap();

    println!("round {round:?}; delivered {order:?}");
    assert!(finished);
    assert_eq!(order.len(), machines.len(), "{order:?}");
    for (i, (m, answered, _)) in order.iter().enumerate() {
        let up = answering.contains(&m.as_str());
        assert_eq!(*answered, up, "{m}: status {answered}, expected {up}");
        assert_eq!(
            i < answering.len(),
            up,
            "{m} delivered at place {i}: {order:?}"
        );
    }
}
