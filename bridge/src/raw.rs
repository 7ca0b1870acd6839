//! The rig's wire samples as bytes: what the bridge puts on zenoh (and the bench's socket
//! transports send), a copy of the `#[repr(C)]` struct, exactly as it is on the bus.

pub use bus::wire::{bytes_of, from_bytes};

#[cfg(test)]
mod tests {
    use super::*;
    use bus::wire::{CommandV3, PlantStateV2};

    #[test]
    fn samples_survive_their_bytes() {
        let s = PlantStateV2 {
            tick: 7,
            q: [1.5, -2.0],
            status: 3,
            ..PlantStateV2::ZERO
        };
        assert_eq!(from_bytes::<PlantStateV2>(bytes_of(&s)), Some(s));
        let c = CommandV3::enabled(9, [0.1, 0.2]);
        assert_eq!(from_bytes::<CommandV3>(bytes_of(&c)), Some(c));
        assert_eq!(from_bytes::<CommandV3>(&[0u8; 3]), None);
    }
}
