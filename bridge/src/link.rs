//! The zenoh side: the session's configuration from the command line, checked before anything
//! opens, and the session itself.

use std::net::ToSocketAddrs;
use std::path::Path;

use zenoh::{Config, Session, Wait};

use crate::BridgeError;

/// The transports built into `rig-bridge` (zenoh without default features).
pub const PROTOCOLS: [&str; 1] = ["tcp"];

/// Checks one endpoint (`tcp/HOST:PORT`, as zenoh writes them): a protocol that is built in
/// and an address that resolves.
pub fn check_endpoint(endpoint: &str) -> Result<(), BridgeError> {
    let bad = |why: String| BridgeError::Endpoint {
        endpoint: endpoint.to_string(),
        why,
    };
    let (protocol, address) = endpoint
        .split_once('/')
        .ok_or_else(|| bad("not PROTOCOL/ADDRESS (e.g. tcp/10.0.0.1:7447)".into()))?;
    if !PROTOCOLS.contains(&protocol) {
        return Err(bad(format!(
            "protocol `{protocol}` is not built in (built in: {})",
            PROTOCOLS.join(", ")
        )));
    }
    // Zenoh's endpoint metadata and configuration follow `?` and `#`.
    let address = address.split(['?', '#']).next().unwrap_or_default();
    let mut resolved = address
        .to_socket_addrs()
        .map_err(|e| bad(format!("address `{address}`: {e}")))?;
    if resolved.next().is_none() {
        return Err(bad(format!("address `{address}` resolves to nothing")));
    }
    Ok(())
}

/// The session's configuration: a zenoh configuration file if given, else peer mode, no
/// multicast scouting (the endpoints are explicit) and the low-latency transport; then the
/// endpoints to listen on and connect to.
pub fn config(
    file: Option<&Path>,
    listen: &[String],
    connect: &[String],
) -> Result<Config, BridgeError> {
    for e in listen.iter().chain(connect) {
        check_endpoint(e)?;
    }
    if listen.is_empty() && connect.is_empty() && file.is_none() {
        return Err(BridgeError::Config(
            "no --listen, --connect or --zenoh-config: the bridge would reach no one".into(),
        ));
    }
    let mut config = match file {
        Some(path) => Config::from_file(path).map_err(|e| {
            BridgeError::Config(format!("{}: {}", path.display(), one_line(&e.to_string())))
        })?,
        None => Config::default(),
    };
    let set = |config: &mut Config, key: &str, value: String| {
        config.insert_json5(key, &value).map_err(|e| {
            BridgeError::Config(format!("{key} = {value}: {}", one_line(&e.to_string())))
        })
    };
    if file.is_none() {
        set(&mut config, "mode", "\"peer\"".into())?;
        set(&mut config, "scouting/multicast/enabled", "false".into())?;
        // zenoh's low-latency transport: a put is written to the socket by the caller, not
        // queued for a transmitting task (half the link's latency across a veth pair). It
        // has no QoS priorities, so QoS is off; both bridges must agree (same build). While
        // the link is down a put waits for the socket, so the states relayed after an outage
        // are stale (see `relay::watch_states`).
        set(&mut config, "transport/unicast/lowlatency", "true".into())?;
        set(&mut config, "transport/unicast/qos/enabled", "false".into())?;
    }
    if !listen.is_empty() {
        set(&mut config, "listen/endpoints", json(listen))?;
    }
    if !connect.is_empty() {
        set(&mut config, "connect/endpoints", json(connect))?;
    }
    Ok(config)
}

/// Opens the session: binds the listening endpoints (a failure is the user's endpoint) and
/// starts connecting to the others (zenoh retries until they answer).
pub fn open(config: Config) -> Result<Session, BridgeError> {
    zenoh::open(config)
        .wait()
        .map_err(|e| BridgeError::Open(one_line(&e.to_string())))
}

fn json(list: &[String]) -> String {
    serde_json::to_string(list).unwrap_or_default()
}

/// Zenoh's errors carry several lines and the source locations of zenoh's code (` at
/// /path/file.rs:61.`), which tell a user nothing: one line without them.
pub fn one_line(text: &str) -> String {
    let words: Vec<&str> = text.split_whitespace().collect();
    let mut out: Vec<&str> = Vec::with_capacity(words.len());
    let mut i = 0;
    while i < words.len() {
        let location = words[i] == "at"
            && words
                .get(i + 1)
                .is_some_and(|w| w.starts_with('/') && w.contains(".rs:"));
        if location {
            i += 2;
        } else {
            out.push(words[i]);
            i += 1;
        }
    }
    out.join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_endpoints_are_named() {
        for bad in [
            "10.0.0.1:7447",
            "udp/127.0.0.1:7447",
            "tcp/127.0.0.1",
            "tcp/no-such-host.invalid:7447",
            "tcp/127.0.0.1:99999",
        ] {
            let e = check_endpoint(bad).unwrap_err().to_string();
            assert!(e.contains(bad) && !e.contains('\n'), "{e}");
        }
        check_endpoint("tcp/127.0.0.1:7447").unwrap();
        check_endpoint("tcp/[::1]:7447").unwrap();
    }

    #[test]
    fn source_locations_are_left_out() {
        let text = "Can not bind tcp/10.77.0.9:7447: [Cannot assign (os error 99) at /root/x/tcp.rs:61.] at /root/y/unicast.rs:338.";
        assert_eq!(
            one_line(text),
            "Can not bind tcp/10.77.0.9:7447: [Cannot assign (os error 99)"
        );
    }

    #[test]
    fn a_bridge_without_endpoints_is_refused() {
        assert!(matches!(
            config(None, &[], &[]),
            Err(BridgeError::Config(_))
        ));
        config(None, &["tcp/127.0.0.1:0".into()], &[]).unwrap();
    }
}
