//! The minimal program behind the README's note on allocations: iceoryx2 0.10 allocates once per
//! published sample, whatever the publish call, and nothing per received sample.
//!
//! `cargo run --release -p hilrig-bench --example iceoryx2_publish_allocates`
//!
//! Every loan (`loan_uninit`, `loan`, `send_copy`, which calls `loan_uninit`) builds a
//! `SampleMutUninit`, whose `ChunkMutSharedState::new` wraps its state in
//! `Service::ArcThreadSafetyPolicy::new(..)`: an `Rc::new` (48 bytes) for `ipc::Service`
//! (iceoryx2-0.10.0/src/port/details/chunk_mut_shared_state.rs:102,
//! iceoryx2-cal-0.10.0/src/arc_sync_policy/single_threaded.rs). A sample is consumed by `send`,
//! so a loan cannot be kept and reused, and no publisher or service option changes this. The
//! blackboard pattern (`EntryHandleMut::update_with_copy`) writes without allocating, but it
//! holds one value per key, with no queue, no backpressure and no history: the recorder must
//! see every sample and a lockstep plant must block on a full queue, so the rig cannot use it.

use std::hint::black_box;

use bench::alloc::{self, Counting};
use iceoryx2::prelude::*;

#[global_allocator]
static A: Counting = Counting;

const N: u64 = 100_000;

#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
struct Sample {
    tick: u64,
    q: [f64; 2],
}

fn main() -> Result<(), Box<dyn core::error::Error>> {
    let node = NodeBuilder::new().create::<ipc::Service>()?;
    let name = format!("hilrig-example-{}", std::process::id());
    let service = node
        .service_builder(&ServiceName::new(&name)?)
        .publish_subscribe::<Sample>()
        .subscriber_max_buffer_size(4)
        .history_size(0)
        .open_or_create()?;
    let publisher = service.publisher_builder().create()?;
    let subscriber = service.subscriber_builder().create()?;

    let count = |f: &mut dyn FnMut(u64) -> Result<(), Box<dyn core::error::Error>>| {
        // Warm up: connections are set up (and allocate) on the first sends.
        for k in 0..100 {
            f(k)?;
        }
        let before = alloc::now();
        for k in 0..N {
            f(k)?;
        }
        let d = alloc::now() - before;
        Ok::<_, Box<dyn core::error::Error>>((d.count, d.bytes))
    };
    let drain = |s: &iceoryx2::port::subscriber::Subscriber<ipc::Service, Sample, ()>| {
        while let Ok(Some(sample)) = s.receive() {
            black_box(sample.payload().tick);
        }
    };

    let (n, bytes) = count(&mut |k| {
        let sample = publisher.loan_uninit()?;
        sample
            .write_payload(Sample {
                tick: k,
                q: [0.0; 2],
            })
            .send()?;
        drain(&subscriber);
        Ok(())
    })?;
    // The receive side alone, for comparison.
    let mut received = 0;
    let before_publish = alloc::now();
    for k in 0..N {
        publisher.send_copy(Sample {
            tick: k,
            q: [0.0; 2],
        })?;
        let before = alloc::now();
        drain(&subscriber);
        received += (alloc::now() - before).count;
    }
    let send_copy = (alloc::now() - before_publish).count - received;
    let (loan, _) = count(&mut |k| {
        let mut sample = publisher.loan()?;
        sample.payload_mut().tick = k;
        sample.send()?;
        drain(&subscriber);
        Ok(())
    })?;
    println!("publish/subscribe, {N} samples each:");
    println!(
        "  loan_uninit + send: {n} allocations ({:.0} bytes per publish)",
        bytes as f64 / N as f64
    );
    println!("  loan + send:        {loan} allocations");
    println!("  send_copy:          {send_copy} allocations");
    println!("  receive:            {received} allocations");

    let board = node
        .service_builder(&ServiceName::new(&format!("{name}-board"))?)
        .blackboard_creator::<u64>()
        .add::<Sample>(0, Sample::default())
        .create()?;
    let writer = board.writer_builder().create()?;
    let entry = writer.entry::<Sample>(&0)?;
    let reader = board.reader_builder().create()?;
    let read = reader.entry::<Sample>(&0)?;
    let (board_writes, _) = count(&mut |k| {
        entry.update_with_copy(Sample {
            tick: k,
            q: [0.0; 2],
        });
        black_box(read.get());
        Ok(())
    })?;
    println!("blackboard, {N} updates: update_with_copy + get: {board_writes} allocations");
    Ok(())
}
