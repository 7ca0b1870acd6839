//! The live view: the recording's channels served over the Foxglove WebSocket protocol by the
//! `foxglove` crate's server, for Foxglove and Lichtblick to connect to while the rig runs.
//!
//! It is a [`Mirror`] of the [`RecordingWriter`](recording::RecordingWriter): every channel of
//! [`CHANNELS`] with the recorded messages, byte for byte, the 1 kHz channels thinned to the
//! scenario's `viewer.rate` (the ticks the 3D channels take) and every event. It runs in the
//! recorder, never in the control loops: the server writes on the caller's thread (a queue per
//! client; a slow client loses messages, the rig never waits for it), and its own runtime
//! threads do the network.
//!
//! A client that subscribes to a channel gets that channel's latest message at once, as a
//! latched topic: a viewer that connects mid-run (or after the run, while the recorder
//! lingers) shows the current state and the last event instead of waiting for the next one.
//!
//! The server (`foxglove` 0.30) speaks the subprotocol `foxglove.sdk.v1` only, which is the
//! `foxglove.websocket.v1` protocol under a new name: current Foxglove and Lichtblick 1.28
//! connect; clients that offer only the old name (Lichtblick 1.10, `@foxglove/ws-protocol`'s
//! client by default) are refused.

use std::net::SocketAddr;
use std::sync::{Arc, Mutex, MutexGuard};

use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{
    ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer,
    WebSocketServerHandle,
};
use scenario::Scenario;

use recording::channels::{CHANNELS, Format};
use recording::writer::Mirror;

use crate::RecorderError;

/// Where `--live` serves without an address.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// The channels, per row of [`CHANNELS`], and the latest message of each.
#[derive(Default)]
struct Latched {
    channels: Vec<Arc<RawChannel>>,
    latest: Vec<Option<(u64, Vec<u8>)>>,
}

#[derive(Clone, Default)]
struct Shared(Arc<Mutex<Latched>>);

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Latched> {
        // A panic elsewhere cannot leave the latched messages half-written: keep serving them.
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Mirror for Shared {
    fn message(&mut self, channel: usize, log_time: u64, data: &[u8]) {
        let mut latched = self.lock();
        let Some(chan) = latched.channels.get(channel).cloned() else {
            return;
        };
        // Under the lock, so a new subscriber gets the latest message before any newer one.
        chan.log_with_meta(data, PartialMetadata::with_log_time(log_time));
        match &mut latched.latest[channel] {
            Some((t, bytes)) => {
                *t = log_time;
                bytes.clear();
                bytes.extend_from_slice(data);
            }
            slot => *slot = Some((log_time, data.to_vec())),
        }
    }
}

/// Sends a new subscriber the channel's latest message.
struct Latch(Shared);

impl ServerListener for Latch {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        let latched = self.0.lock();
        let row = latched.channels.iter().position(|c| c.id() == channel.id());
        if let Some(i) = row
            && let Some((log_time, data)) = &latched.latest[i]
        {
            latched.channels[i].log_with_meta_to_sink(
                data,
                PartialMetadata::with_log_time(*log_time),
                client.sink_id(),
            );
        }
    }
}

/// A running live view.
pub struct LiveView {
    server: WebSocketServerHandle,
    shared: Shared,
    addr: SocketAddr,
    /// The server and the channels know their context only weakly: it must live as long as
    /// they serve, or the channels are never advertised.
    _context: Arc<Context>,
}

impl core::fmt::Debug for LiveView {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("LiveView")
            .field("url", &self.url())
            .finish_non_exhaustive()
    }
}

impl LiveView {
    /// Serves every channel of [`CHANNELS`] for a run of `scenario` on `addr` (port 0: any free
    /// port, see [`LiveView::url`]).
    pub fn start(
        addr: SocketAddr,
        scenario: &Scenario,
        name: &str,
        format: Format,
    ) -> Result<Self, RecorderError> {
        let shared = Shared::default();
        let ctx = Context::new();
        let server = WebSocketServer::new()
            .name(name)
            .bind(addr.ip().to_string(), addr.port())
            .context(&ctx)
            .listener(Arc::new(Latch(shared.clone())))
            .start_blocking()
            .map_err(|cause| RecorderError::LiveStart { addr, cause })?;
        let addr = SocketAddr::new(addr.ip(), server.port());
        let mut channels = Vec::with_capacity(CHANNELS.len());
        for c in &CHANNELS {
            let declared = c.declared(format);
            let chan = ChannelBuilder::new(c.name)
                .context(&ctx)
                .message_encoding(declared.message_encoding)
                .schema(Schema::new(
                    declared.schema_name,
                    declared.schema_encoding,
                    c.schema_in(format, scenario),
                ))
                .build_raw()
                .map_err(|cause| RecorderError::LiveChannel {
                    channel: c.name,
                    cause,
                })?;
            channels.push(chan);
        }
        {
            let mut latched = shared.lock();
            latched.latest = vec![None; channels.len()];
            latched.channels = channels;
        }
        Ok(Self {
            server,
            shared,
            addr,
            _context: ctx,
        })
    }

    /// Where viewers connect: `ws://IP:PORT`.
    pub fn url(&self) -> String {
        format!("ws://{}", self.addr)
    }

    /// The mirror to give the [`RecordingWriter`](recording::RecordingWriter).
    pub fn mirror(&self) -> Box<dyn Mirror> {
        Box::new(self.shared.clone())
    }

    /// Closes the channels and stops the server, disconnecting its clients.
    pub fn stop(self) {
        for c in &self.shared.lock().channels {
            c.close();
        }
        self.server.stop().wait_blocking();
    }
}
