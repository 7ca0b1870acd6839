//! The round trip over zenoh, as `rig-bridge` configures it (peer mode, TCP, express, priority
//! real-time): a plant state out, a command back, between two zenoh sessions on loopback. What
//! the link adds to a tick across two hosts before the network's own latency.

use std::sync::mpsc;
use std::time::Duration;

use bus::wire::{CommandV3, PlantStateV2};
use runtime::clock::monotonic_ns;
use zenoh::Wait;

use crate::BenchError;
use crate::roundtrip::{Counts, RoundTrip};
use crate::stats::Percentiles;

fn failed(what: &str, e: impl core::fmt::Display) -> BenchError {
    BenchError::Failed(format!("zenoh round trip: {what}: {e}"))
}

/// Times `counts` round trips; the peer answers from zenoh's receiving thread.
pub fn measure(counts: Counts) -> Result<RoundTrip, BenchError> {
    let load = crate::machine::load()[0];
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map_err(|e| BenchError::io("finding a free port", e))?
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let plant = bridge::link::config(None, std::slice::from_ref(&endpoint), &[])
        .map_err(|e| failed("config", e))?;
    let controller =
        bridge::link::config(None, &[], &[endpoint]).map_err(|e| failed("config", e))?;
    let plant = bridge::link::open(plant).map_err(|e| failed("plant side", e))?;
    let controller = bridge::link::open(controller).map_err(|e| failed("controller side", e))?;
    let ns = crate::fresh_namespace("zenoh")?;
    let state_key = format!("rig/{ns}/plant/state");
    let command_key = format!("rig/{ns}/controller/command");
    let answer = bridge::relay::zenoh_publisher(&controller, &command_key, true, true)
        .map_err(|e| failed("publisher", e))?;
    let _echo = controller
        .declare_subscriber(state_key.clone())
        .callback(move |s| {
            let tick = bridge::raw::from_bytes::<PlantStateV2>(&s.payload().to_bytes())
                .map_or(0, |s| s.tick);
            let _ = answer
                .put(bridge::raw::bytes_of(&CommandV3::at(tick, [0.0; 2])).to_vec())
                .wait();
        })
        .wait()
        .map_err(|e| failed("subscriber", e))?;
    let (tx, rx) = mpsc::sync_channel::<u64>(16);
    let _back = plant
        .declare_subscriber(command_key)
        .callback(move |s| {
            if let Some(c) = bridge::raw::from_bytes::<CommandV3>(&s.payload().to_bytes()) {
                let _ = tx.send(c.tick);
            }
        })
        .wait()
        .map_err(|e| failed("subscriber", e))?;
    let out = bridge::relay::zenoh_publisher(&plant, &state_key, true, true)
        .map_err(|e| failed("publisher", e))?;
    let send = |tick: u64| {
        out.put(
            bridge::raw::bytes_of(&PlantStateV2 {
                tick,
                ..PlantStateV2::ZERO
            })
            .to_vec(),
        )
        .wait()
        .map_err(|e| failed("put", e))
    };
    // The first round trip, repeated until it comes back: the sessions connect meanwhile.
    let started = monotonic_ns();
    loop {
        send(0)?;
        if rx.recv_timeout(Duration::from_millis(10)) == Ok(0) {
            break;
        }
        if monotonic_ns() - started > 5_000_000_000 {
            return Err(failed("the peer", "never answered"));
        }
    }
    while rx.try_recv().is_ok() {}
    let mut latency = Vec::with_capacity(counts.round_trips);
    for tick in 1..=(counts.warmup + counts.round_trips) as u64 {
        let sent = monotonic_ns();
        send(tick)?;
        loop {
            match rx.recv_timeout(Duration::from_secs(5)) {
                Ok(t) if t == tick => break,
                Ok(_) => {}
                Err(_) => return Err(failed("round trip", format!("tick {tick} never came back"))),
            }
        }
        if tick as usize > counts.warmup {
            latency.push((monotonic_ns() - sent) as i64);
        }
    }
    Ok(RoundTrip {
        transport: "zenoh-tcp",
        description: "zenoh 1.x peer to peer over TCP on loopback (rig-bridge's settings), answered in its callback",
        latency: Percentiles::of_ns(&mut latency),
        load,
    })
}
