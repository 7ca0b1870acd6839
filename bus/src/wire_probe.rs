// Test types: three layouts of one wire type, as three builds of the rig could have them. Same
// name and version, same size and alignment; only the fields differ (order, or type). Included
// by the tests in `ports.rs` after bus/build.rs completed each `type_name` with its layout hash.

/// The layout of one build.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("hilrig::ProbeV1")]
pub struct ProbeA {
    pub tick: u64,
    pub force: f64,
    pub count: u32,
    pub flags: u32,
}

/// Two fields swapped.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("hilrig::ProbeV1")]
pub struct ProbeB {
    pub tick: u64,
    pub force: f64,
    pub flags: u32,
    pub count: u32,
}

/// A field of the same size but another type.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("hilrig::ProbeV1")]
pub struct ProbeC {
    pub tick: u64,
    pub force: u64,
    pub count: u32,
    pub flags: u32,
}
