//! The CiA 402 words on the wire: the controlword the controller sends per axis (object 0x6040),
//! the statusword the drive reports (0x6041), the drive states they encode, and the error codes
//! (0x603F) the emulated drives raise.
//!
//! Both sides need these, so they are part of the contract; the state machine that acts on them
//! is the plant's (`plant::drive`), the enable sequence the controller's.
//!
//! Only what the rig uses is defined: cyclic synchronous torque mode (CST), no halt, no
//! manufacturer bits. Statusword bit 5 (quick stop) is active low, as in the standard.

/// Controlword bits (0x6040).
pub mod controlword {
    pub const SWITCH_ON: u16 = 1 << 0;
    pub const ENABLE_VOLTAGE: u16 = 1 << 1;
    /// Active low: 0 requests a quick stop.
    pub const QUICK_STOP: u16 = 1 << 2;
    pub const ENABLE_OPERATION: u16 = 1 << 3;
    /// A rising edge (0 in the previous cycle, 1 now) resets a fault.
    pub const FAULT_RESET: u16 = 1 << 7;

    /// Command "shutdown" (`0xxx x110`): to ready-to-switch-on.
    pub const SHUTDOWN: u16 = ENABLE_VOLTAGE | QUICK_STOP;
    /// Command "switch on" (`0xxx 0111`): to switched-on; from operation-enabled it is
    /// "disable operation".
    pub const SWITCH_ON_CMD: u16 = SWITCH_ON | ENABLE_VOLTAGE | QUICK_STOP;
    /// Command "enable operation" (`0xxx 1111`): to operation-enabled.
    pub const ENABLE_OPERATION_CMD: u16 = SWITCH_ON_CMD | ENABLE_OPERATION;
    /// Command "disable voltage" (`0xxx xx0x`): to switch-on-disabled.
    pub const DISABLE_VOLTAGE: u16 = 0;
    /// Command "quick stop" (`0xxx x01x`): from operation-enabled to quick-stop-active.
    pub const QUICK_STOP_CMD: u16 = ENABLE_VOLTAGE;
    /// Command "fault reset": bit 7 (acts on its rising edge).
    pub const FAULT_RESET_CMD: u16 = FAULT_RESET;
}

/// Statusword bits (0x6041).
pub mod statusword {
    pub const READY_TO_SWITCH_ON: u16 = 1 << 0;
    pub const SWITCHED_ON: u16 = 1 << 1;
    pub const OPERATION_ENABLED: u16 = 1 << 2;
    pub const FAULT: u16 = 1 << 3;
    pub const VOLTAGE_ENABLED: u16 = 1 << 4;
    /// Active low: 0 while a quick stop is active.
    pub const QUICK_STOP: u16 = 1 << 5;
    pub const SWITCH_ON_DISABLED: u16 = 1 << 6;
    /// The last command was clamped to the force limit.
    pub const INTERNAL_LIMIT_ACTIVE: u16 = 1 << 11;
    /// CST: the target torque is not applied (any state but operation-enabled).
    pub const TARGET_IGNORED: u16 = 1 << 12;
}

/// Error codes (0x603F) the emulated drives raise; 0 is none.
pub mod error_code {
    /// CiA 301 "life guard error or heartbeat error": the watchdog tripped.
    pub const WATCHDOG: u16 = 0x8130;
    /// CiA 301 "software: parameter error": a NaN or infinite command.
    pub const NON_FINITE_COMMAND: u16 = 0x6320;
    /// CiA 402 "reference limit": a command beyond the force limit (`over-limit = "fault"`).
    pub const REFERENCE_LIMIT: u16 = 0x8612;

    /// The reason an error code stands for, in words.
    pub fn describe(code: u16) -> &'static str {
        match code {
            0 => "no error",
            WATCHDOG => "watchdog: consecutive cycles without a command",
            NON_FINITE_COMMAND => "a NaN or infinite command",
            REFERENCE_LIMIT => "a command beyond the force limit",
            _ => "unknown error",
        }
    }
}

/// The states of the CiA 402 drive state machine (power drive system), as the statusword
/// encodes them. "Not ready to switch on" is passed before tick 0 and never reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum DriveState {
    SwitchOnDisabled = 1,
    ReadyToSwitchOn = 2,
    SwitchedOn = 3,
    OperationEnabled = 4,
    QuickStopActive = 5,
    FaultReactionActive = 6,
    Fault = 7,
}

impl DriveState {
    pub const ALL: [DriveState; 7] = [
        DriveState::SwitchOnDisabled,
        DriveState::ReadyToSwitchOn,
        DriveState::SwitchedOn,
        DriveState::OperationEnabled,
        DriveState::QuickStopActive,
        DriveState::FaultReactionActive,
        DriveState::Fault,
    ];

    /// The state's name in the recording, as CiA 402 calls it.
    pub fn as_str(self) -> &'static str {
        match self {
            DriveState::SwitchOnDisabled => "switch-on-disabled",
            DriveState::ReadyToSwitchOn => "ready-to-switch-on",
            DriveState::SwitchedOn => "switched-on",
            DriveState::OperationEnabled => "operation-enabled",
            DriveState::QuickStopActive => "quick-stop-active",
            DriveState::FaultReactionActive => "fault-reaction-active",
            DriveState::Fault => "fault",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.as_str() == name)
    }

    pub fn from_u8(x: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|s| *s as u8 == x)
    }

    /// The state bits of the statusword (bits 0-3, 5, 6; voltage-enabled bit 4 as a drive
    /// with its DC link on reports it).
    pub fn statusword(self) -> u16 {
        use statusword::*;
        match self {
            DriveState::SwitchOnDisabled => SWITCH_ON_DISABLED,
            DriveState::ReadyToSwitchOn => QUICK_STOP | READY_TO_SWITCH_ON | VOLTAGE_ENABLED,
            DriveState::SwitchedOn => {
                QUICK_STOP | READY_TO_SWITCH_ON | SWITCHED_ON | VOLTAGE_ENABLED
            }
            DriveState::OperationEnabled => {
                QUICK_STOP | READY_TO_SWITCH_ON | SWITCHED_ON | OPERATION_ENABLED | VOLTAGE_ENABLED
            }
            DriveState::QuickStopActive => {
                READY_TO_SWITCH_ON | SWITCHED_ON | OPERATION_ENABLED | VOLTAGE_ENABLED
            }
            DriveState::FaultReactionActive => {
                READY_TO_SWITCH_ON | SWITCHED_ON | OPERATION_ENABLED | FAULT | VOLTAGE_ENABLED
            }
            DriveState::Fault => FAULT,
        }
    }

    /// Decodes a statusword with the masks of CiA 402 (`xxxx xxxx x0xx 1000` is fault, ...).
    pub fn from_statusword(word: u16) -> Option<Self> {
        let (m4f, m6f) = (word & 0x4F, word & 0x6F);
        Some(match (m4f, m6f) {
            (0x40, _) => DriveState::SwitchOnDisabled,
            (0x0F, _) => DriveState::FaultReactionActive,
            (0x08, _) => DriveState::Fault,
            (_, 0x21) => DriveState::ReadyToSwitchOn,
            (_, 0x23) => DriveState::SwitchedOn,
            (_, 0x27) => DriveState::OperationEnabled,
            (_, 0x07) => DriveState::QuickStopActive,
            _ => return None,
        })
    }

    pub fn is_fault(self) -> bool {
        matches!(self, DriveState::Fault | DriveState::FaultReactionActive)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_state_decodes_from_its_own_statusword_with_extra_bits() {
        for s in DriveState::ALL {
            let word = s.statusword();
            assert_eq!(DriveState::from_statusword(word), Some(s), "{s:?}");
            // Bits outside the state masks do not change the state.
            let noisy = word | statusword::TARGET_IGNORED | statusword::INTERNAL_LIMIT_ACTIVE;
            assert_eq!(DriveState::from_statusword(noisy), Some(s), "{s:?}");
            assert_eq!(DriveState::from_name(s.as_str()), Some(s));
            assert_eq!(DriveState::from_u8(s as u8), Some(s));
        }
        assert_eq!(DriveState::from_statusword(0), None);
    }
}
