//! The start handshake at bus level, many times over: no subscriber ever misses tick 0.
//!
//! Each run uses a fresh namespace, two subscribers in threads of their own (each with its
//! own iceoryx2 node, as the controller and the recorder have), and the plant's side of the
//! handshake: wait until both are counted, then `publish_first`, which connects, sends and
//! requires `send` to have reached both (resending otherwise). Half the runs create the
//! publisher first (as the rig does), half the subscribers first; half lockstep, half
//! realtime QoS. `HILRIG_HANDSHAKE_RUNS` sets the number of runs (default 2000).

use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use bus::ports::{self, publish_first};
use bus::wire::PlantStateV2;
use bus::{Namespace, Qos, RigNode};

fn state(tick: u64) -> PlantStateV2 {
    PlantStateV2 {
        tick,
        ..PlantStateV2::ZERO
    }
}

/// A subscriber thread: subscribes, says so, and reports the first tick it receives.
fn subscriber(ns: Namespace, qos: Qos, ready: mpsc::Sender<()>, first: mpsc::Sender<u64>) {
    let node = RigNode::new(&ns, "sub", qos).unwrap();
    let topic = node.topic(bus::PLANT_STATE).unwrap();
    let sub = topic.subscriber(64).unwrap();
    ready.send(()).unwrap();
    let until = Instant::now() + Duration::from_secs(10);
    loop {
        if let Some(s) = ports::take(&sub).unwrap() {
            first.send(s.tick).unwrap();
            // Stay until tick 1 arrived too, so the publisher never outlives a slow reader.
            while Instant::now() < until {
                if ports::take(&sub).unwrap().is_some_and(|s| s.tick == 1) {
                    return;
                }
                std::thread::sleep(Duration::from_micros(100));
            }
            return;
        }
        assert!(Instant::now() < until, "no sample within 10 s");
        std::thread::sleep(Duration::from_micros(50));
    }
}

#[test]
fn no_subscriber_misses_tick_0_over_many_short_runs() {
    let runs: usize = std::env::var("HILRIG_HANDSHAKE_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000);
    let started = Instant::now();
    let mut lost = 0;
    for run in 0..runs {
        let ns = Namespace::new(&format!("t-hs-{}-{run}", std::process::id())).unwrap();
        let qos = if run % 2 == 0 {
            Qos::Lockstep
        } else {
            Qos::Realtime
        };
        let publisher_first = run % 4 < 2;
        let node = RigNode::new(&ns, "pub", qos).unwrap();
        let topic = node.topic(bus::PLANT_STATE).unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let mut publisher = publisher_first.then(|| topic.publisher(stop.clone()).unwrap());
        let (ready_tx, ready_rx) = mpsc::channel();
        let (first_tx, first_rx) = mpsc::channel();
        let threads: Vec<_> = (0..2)
            .map(|_| {
                let (ns, r, f) = (ns.clone(), ready_tx.clone(), first_tx.clone());
                std::thread::spawn(move || subscriber(ns, qos, r, f))
            })
            .collect();
        for _ in 0..2 {
            ready_rx.recv().unwrap();
        }
        let publisher = publisher.get_or_insert_with(|| topic.publisher(stop).unwrap());
        // The plant waits for the subscriber count (the rig also waits for READY heartbeats).
        while topic.subscribers() < 2 {
            std::thread::sleep(Duration::from_micros(50));
        }
        let reached = publish_first(publisher, state(0), 2, 100).unwrap();
        assert_eq!(reached, 2);
        ports::publish(publisher, state(1)).unwrap();
        for _ in 0..2 {
            if first_rx.recv_timeout(Duration::from_secs(10)).unwrap() != 0 {
                lost += 1;
            }
        }
        for t in threads {
            t.join().unwrap();
        }
    }
    eprintln!(
        "handshake: {runs} runs, 2 subscribers each, tick 0 lost {lost} times, {:.1} s",
        started.elapsed().as_secs_f64()
    );
    assert_eq!(lost, 0, "tick 0 lost {lost} times in {runs} runs");
}
