//! The rig's wire samples as bytes: what the bridge puts on zenoh (and the bench's socket
//! transports send), a copy of the `#[repr(C)]` struct.

// A byte view of plain-old-data wire types, for the links only.
#![allow(unsafe_code)]

use bus::wire::Sample;

/// The bytes of `value`.
pub fn bytes_of<T: Sample>(value: &T) -> &[u8] {
    // SAFETY: wire types are `#[repr(C)]` structs of integers, floats and arrays of them with
    // no padding (`bus::wire`'s layout test checks the sizes), so every byte is initialised;
    // the slice borrows `value` and has its size.
    unsafe { core::slice::from_raw_parts((value as *const T).cast::<u8>(), size_of::<T>()) }
}

/// A wire sample from bytes made by [`bytes_of`] of the same type; `None` for a wrong size.
pub fn from_bytes<T: Sample>(bytes: &[u8]) -> Option<T> {
    if bytes.len() != size_of::<T>() {
        return None;
    }
    // SAFETY: the length is the type's size, `read_unaligned` needs no alignment, and every
    // bit pattern is a valid value of the wire types' integer and float fields.
    Some(unsafe { core::ptr::read_unaligned(bytes.as_ptr().cast::<T>()) })
}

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
