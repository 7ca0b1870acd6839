//! The emulated drives: one CiA 402 state machine per axis, in cyclic synchronous torque mode
//! (CST), and the sync manager's watchdog shared by both axes. Pure: no I/O, no clock, no
//! allocation; [`Drives::cycle`] is called once per tick with the command received for it.
//!
//! Mapping to CiA 402 (IEC 61800-7-201), as far as the rig emulates it:
//!
//! | CiA 402 | here |
//! |---|---|
//! | controlword 0x6040 | `CommandV3::controlword[axis]`, decoded with the standard's masks ([`Command`]) |
//! | statusword 0x6041 | `PlantStateV2::statusword[axis]`: the state bits of [`DriveState::statusword`], bit 11 *internal limit active* when the target was clamped, bit 12 *target ignored* in every state but operation-enabled |
//! | error code 0x603F | `PlantStateV2::error_code[axis]` ([`bus::cia402::error_code`]) |
//! | target torque 0x6071 | `CommandV3::force[axis]` [N m, N], applied only in operation-enabled |
//! | max torque 0x6072 | `plant.force-limit`: clamps the target, or faults (`drive.over-limit`) |
//! | fault reaction option code 0x605E | `drive.fault-reaction`: zero torque, or a braking torque `-brake-gain * qd` for `drive.reaction-time` |
//! | quick stop option code 0x605A | as the fault reaction, then switch-on-disabled |
//! | transitions 2-12, 13-15 | [`AxisDrive::apply`]; one transition per cycle; "not ready to switch on" (0, 1) is passed before tick 0 |
//! | SM watchdog (EtherCAT) | [`Drives::cycle`] with `None`: the last command is held (outputs keep their values); after `drive.watchdog` consecutive missed cycles both axes fault with 0x8130 |
//!
//! A fault (transition 13) is raised, whatever the state, by the watchdog, by a NaN or infinite
//! target (0x6320) and, with `over-limit = "fault"`, by a target beyond the limit (0x8612); the
//! offending target is never applied. The axis stays in fault-reaction-active for the reaction,
//! then in fault (zero torque) until a rising edge of controlword bit 7 (transition 15) takes
//! it to switch-on-disabled, from where the enable sequence (shutdown, switch on, enable
//! operation) starts again.

use bus::cia402::{DriveState, controlword as cw, error_code, statusword as sw};
use scenario::{FaultReaction, OverLimit, Scenario};

/// A controlword decoded into the command it gives (CiA 402 table "device control commands").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    Shutdown,
    /// Switch on; from operation-enabled it is "disable operation".
    SwitchOn,
    /// Switch on + enable operation.
    EnableOperation,
    DisableVoltage,
    QuickStop,
    /// Bit 7 set: fault reset on its rising edge, no other command.
    FaultReset,
    /// A bit pattern that is no command: the state is kept.
    None,
}

impl Command {
    pub fn decode(word: u16) -> Self {
        if word & cw::FAULT_RESET != 0 {
            Command::FaultReset
        } else if word & 0x82 == 0x00 {
            Command::DisableVoltage
        } else if word & 0x86 == 0x02 {
            Command::QuickStop
        } else if word & 0x87 == 0x06 {
            Command::Shutdown
        } else if word & 0x8F == 0x07 {
            Command::SwitchOn
        } else if word & 0x8F == 0x0F {
            Command::EnableOperation
        } else {
            Command::None
        }
    }
}

/// One axis's drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisDrive {
    state: DriveState,
    /// The previous cycle's controlword, for the fault reset's rising edge.
    last_word: u16,
    error_code: u16,
    /// Cycles of fault reaction or quick stop still to run.
    reaction_left: u32,
    /// The target was clamped this cycle.
    limited: bool,
}

impl AxisDrive {
    pub fn new(state: DriveState) -> Self {
        Self {
            state,
            last_word: 0,
            error_code: 0,
            reaction_left: 0,
            limited: false,
        }
    }

    pub fn state(&self) -> DriveState {
        self.state
    }

    pub fn error_code(&self) -> u16 {
        self.error_code
    }

    pub fn statusword(&self) -> u16 {
        let mut word = self.state.statusword();
        if self.state != DriveState::OperationEnabled {
            word |= sw::TARGET_IGNORED;
        }
        if self.limited {
            word |= sw::INTERNAL_LIMIT_ACTIVE;
        }
        word
    }

    /// Transition 13: a fault, whatever the state (a second fault keeps the first's code).
    pub fn fault(&mut self, code: u16, reaction_ticks: u32) {
        if self.state.is_fault() {
            return;
        }
        self.state = DriveState::FaultReactionActive;
        self.error_code = code;
        self.reaction_left = reaction_ticks.max(1);
    }

    /// Applies this cycle's controlword: one transition at most; a running reaction keeps its
    /// state until it has run out.
    fn apply(&mut self, word: u16, reaction_ticks: u32) {
        let rising_reset = word & cw::FAULT_RESET != 0 && self.last_word & cw::FAULT_RESET == 0;
        self.last_word = word;
        use DriveState::*;
        let command = Command::decode(word);
        self.state = match (self.state, command) {
            (FaultReactionActive, _) | (QuickStopActive, _) if self.reaction_left > 0 => {
                // Still reacting: a disable voltage ends a quick stop at once (transition 12).
                if self.state == QuickStopActive && command == Command::DisableVoltage {
                    self.reaction_left = 0;
                    SwitchOnDisabled
                } else {
                    self.state
                }
            }
            (FaultReactionActive, _) => Fault,        // 14
            (QuickStopActive, _) => SwitchOnDisabled, // 12
            (Fault, Command::FaultReset) if rising_reset => {
                self.error_code = 0;
                SwitchOnDisabled // 15
            }
            (Fault, _) => Fault,
            (SwitchOnDisabled, Command::Shutdown) => ReadyToSwitchOn, // 2
            (ReadyToSwitchOn, Command::SwitchOn | Command::EnableOperation) => SwitchedOn, // 3
            (ReadyToSwitchOn, Command::DisableVoltage | Command::QuickStop) => SwitchOnDisabled, // 7
            (SwitchedOn, Command::EnableOperation) => OperationEnabled, // 4
            (SwitchedOn, Command::Shutdown) => ReadyToSwitchOn,         // 6
            (SwitchedOn, Command::DisableVoltage | Command::QuickStop) => SwitchOnDisabled, // 10
            (OperationEnabled, Command::SwitchOn) => SwitchedOn,        // 5
            (OperationEnabled, Command::Shutdown) => ReadyToSwitchOn,   // 8
            (OperationEnabled, Command::DisableVoltage) => SwitchOnDisabled, // 9
            (OperationEnabled, Command::QuickStop) => {
                self.reaction_left = reaction_ticks.max(1);
                QuickStopActive // 11
            }
            (state, _) => state,
        };
    }
}

/// What the drives applied over one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Applied {
    /// Torque / force per axis [N m, N].
    pub force: [f64; 2],
    /// A target was clamped to the force limit.
    pub saturated: bool,
}

/// Both axes' drives and the watchdog of the bus frame that feeds them.
#[derive(Debug, Clone)]
pub struct Drives {
    axes: [AxisDrive; 2],
    force_limit: Option<[f64; 2]>,
    over_limit: OverLimit,
    reaction: FaultReaction,
    brake_gain: [f64; 2],
    reaction_ticks: u32,
    watchdog_ticks: u32,
    /// Consecutive cycles without a command.
    missed: u32,
    /// The last command received: held while commands are missing.
    held: Option<([u16; 2], [f64; 2])>,
}

impl Drives {
    pub fn new(scenario: &Scenario) -> Self {
        let start = if scenario.drive.enable_sequence {
            DriveState::SwitchOnDisabled
        } else {
            DriveState::OperationEnabled
        };
        Self {
            axes: [AxisDrive::new(start); 2],
            force_limit: scenario.plant.force_limit,
            over_limit: scenario.drive.over_limit,
            reaction: scenario.drive.fault_reaction,
            brake_gain: scenario.drive.brake_gain,
            reaction_ticks: scenario.reaction_ticks(),
            watchdog_ticks: scenario.watchdog_ticks(),
            missed: 0,
            held: None,
        }
    }

    pub fn axis(&self, i: usize) -> &AxisDrive {
        &self.axes[i]
    }

    /// The watchdog's count: consecutive cycles without a command.
    pub fn missed(&self) -> u32 {
        self.missed
    }

    pub fn statuswords(&self) -> [u16; 2] {
        [self.axes[0].statusword(), self.axes[1].statusword()]
    }

    pub fn states(&self) -> [DriveState; 2] {
        [self.axes[0].state, self.axes[1].state]
    }

    pub fn error_codes(&self) -> [u16; 2] {
        [self.axes[0].error_code, self.axes[1].error_code]
    }

    /// One cycle: `command` is `(controlword, target)` per axis as received for this cycle,
    /// `None` when it missed; `qd` is the plant's velocity now (for the braking torque).
    pub fn cycle(&mut self, command: Option<([u16; 2], [f64; 2])>, qd: [f64; 2]) -> Applied {
        match command {
            Some(c) => {
                self.missed = 0;
                self.held = Some(c);
            }
            None => {
                self.missed = self.missed.saturating_add(1);
                if self.missed >= self.watchdog_ticks {
                    for axis in &mut self.axes {
                        axis.fault(error_code::WATCHDOG, self.reaction_ticks);
                    }
                }
            }
        }
        // Without any command yet, an enabled drive keeps zero torque.
        let (words, targets) = self.held.unwrap_or((self.initial_words(), [0.0; 2]));
        let mut applied = Applied {
            force: [0.0; 2],
            saturated: false,
        };
        for i in 0..2 {
            let axis = &mut self.axes[i];
            axis.limited = false;
            let target = targets[i];
            // A target that must never be applied faults the drive before anything else.
            if !target.is_finite() {
                axis.fault(error_code::NON_FINITE_COMMAND, self.reaction_ticks);
            } else if let (Some(limit), OverLimit::Fault) = (self.force_limit, self.over_limit)
                && target.abs() > limit[i]
            {
                axis.fault(error_code::REFERENCE_LIMIT, self.reaction_ticks);
            }
            let reacting = axis.reaction_left > 0;
            axis.apply(words[i], self.reaction_ticks);
            applied.force[i] = match axis.state {
                DriveState::OperationEnabled => {
                    let (f, limited) = clamp(target, self.force_limit.map(|l| l[i]));
                    axis.limited = limited;
                    applied.saturated |= limited;
                    f
                }
                DriveState::FaultReactionActive | DriveState::QuickStopActive
                    if reacting || axis.reaction_left > 0 =>
                {
                    axis.reaction_left = axis.reaction_left.saturating_sub(1);
                    match self.reaction {
                        FaultReaction::ZeroTorque => 0.0,
                        FaultReaction::Brake => {
                            clamp(-self.brake_gain[i] * qd[i], self.force_limit.map(|l| l[i])).0
                        }
                    }
                }
                _ => 0.0,
            };
        }
        applied
    }

    /// The controlwords an already enabled drive would have seen: enable operation.
    fn initial_words(&self) -> [u16; 2] {
        [cw::ENABLE_OPERATION_CMD; 2]
    }
}

fn clamp(x: f64, limit: Option<f64>) -> (f64, bool) {
    match limit {
        Some(l) => {
            let y = x.clamp(-l, l);
            (y, y != x)
        }
        None => (x, false),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use DriveState::*;

    const ENABLE: u16 = cw::ENABLE_OPERATION_CMD;

    fn scenario(enable_sequence: bool) -> Scenario {
        let mut s = Scenario::default();
        s.drive.enable_sequence = enable_sequence;
        s
    }

    fn both(word: u16, force: f64) -> Option<([u16; 2], [f64; 2])> {
        Some(([word; 2], [force; 2]))
    }

    #[test]
    fn controlwords_decode_as_the_standard_tables_say() {
        assert_eq!(Command::decode(0x0006), Command::Shutdown);
        assert_eq!(Command::decode(0x0007), Command::SwitchOn);
        assert_eq!(Command::decode(0x000F), Command::EnableOperation);
        assert_eq!(Command::decode(0x0000), Command::DisableVoltage);
        assert_eq!(Command::decode(0x000D), Command::DisableVoltage);
        assert_eq!(Command::decode(0x0002), Command::QuickStop);
        assert_eq!(Command::decode(0x000B), Command::QuickStop);
        assert_eq!(Command::decode(0x0080), Command::FaultReset);
        assert_eq!(Command::decode(0x008F), Command::FaultReset);
    }

    /// Shutdown, switch on, enable operation: three cycles without torque, then the target.
    #[test]
    fn the_enable_sequence_takes_three_cycles_and_only_then_torque_is_applied() {
        let mut d = Drives::new(&scenario(true));
        assert_eq!(d.states(), [SwitchOnDisabled; 2]);
        assert_ne!(d.statuswords()[0] & sw::TARGET_IGNORED, 0);
        let steps = [
            (cw::SHUTDOWN, ReadyToSwitchOn, 0.0),
            (cw::SWITCH_ON_CMD, SwitchedOn, 0.0),
            (ENABLE, OperationEnabled, 5.0),
            (ENABLE, OperationEnabled, 5.0),
        ];
        for (word, state, torque) in steps {
            let a = d.cycle(both(word, 5.0), [0.0; 2]);
            assert_eq!(d.states(), [state; 2], "after {word:#x}");
            assert_eq!(a.force, [torque; 2], "after {word:#x}");
        }
        assert_eq!(d.statuswords()[0], OperationEnabled.statusword());
        // Enable operation straight from switch-on-disabled is no command for that state.
        let mut d = Drives::new(&scenario(true));
        assert_eq!(d.cycle(both(ENABLE, 5.0), [0.0; 2]).force, [0.0; 2]);
        assert_eq!(d.states(), [SwitchOnDisabled; 2]);
    }

    #[test]
    fn without_the_sequence_the_drives_start_enabled() {
        let mut d = Drives::new(&scenario(false));
        assert_eq!(d.states(), [OperationEnabled; 2]);
        assert_eq!(d.cycle(both(ENABLE, 3.0), [0.0; 2]).force, [3.0; 2]);
    }

    /// N consecutive missed cycles fault both axes with 0x8130; the last command is held until
    /// then; only a rising edge of bit 7 resets, and the enable sequence must follow.
    #[test]
    fn the_watchdog_faults_after_n_missed_cycles_and_needs_reset_and_re_enable() {
        let s = scenario(false);
        let n = s.watchdog_ticks();
        assert_eq!(n, 10);
        let mut d = Drives::new(&s);
        d.cycle(both(ENABLE, 7.0), [0.0; 2]);
        for k in 1..n {
            let a = d.cycle(None, [0.0; 2]);
            assert_eq!(a.force, [7.0; 2], "held at missed cycle {k}");
            assert_eq!(d.missed(), k);
        }
        let a = d.cycle(None, [0.0; 2]);
        assert_eq!(a.force, [0.0; 2]);
        assert_eq!(d.states(), [FaultReactionActive; 2]);
        assert_eq!(d.error_codes(), [error_code::WATCHDOG; 2]);
        // Commands again, still enable operation: the drive stays in fault.
        d.cycle(both(ENABLE, 7.0), [0.0; 2]);
        assert_eq!(d.states(), [Fault; 2]);
        assert_eq!(d.cycle(both(ENABLE, 7.0), [0.0; 2]).force, [0.0; 2]);
        assert_eq!(d.states(), [Fault; 2]);
        // Fault reset (rising edge), then the sequence.
        d.cycle(both(cw::FAULT_RESET_CMD, 0.0), [0.0; 2]);
        assert_eq!(d.states(), [SwitchOnDisabled; 2]);
        assert_eq!(d.error_codes(), [0; 2]);
        for word in [cw::SHUTDOWN, cw::SWITCH_ON_CMD, ENABLE] {
            d.cycle(both(word, 0.0), [0.0; 2]);
        }
        assert_eq!(d.states(), [OperationEnabled; 2]);
        assert_eq!(d.cycle(both(ENABLE, 2.0), [0.0; 2]).force, [2.0; 2]);
    }

    #[test]
    fn a_held_reset_bit_is_no_second_edge() {
        let mut d = Drives::new(&scenario(false));
        d.cycle(both(ENABLE, f64::NAN), [0.0; 2]);
        d.cycle(both(cw::FAULT_RESET_CMD, 0.0), [0.0; 2]); // FRA -> fault; edge consumed
        assert_eq!(d.states(), [Fault; 2]);
        d.cycle(both(cw::FAULT_RESET_CMD, 0.0), [0.0; 2]);
        assert_eq!(d.states(), [Fault; 2], "bit 7 held high is no rising edge");
        d.cycle(both(0, 0.0), [0.0; 2]);
        d.cycle(both(cw::FAULT_RESET_CMD, 0.0), [0.0; 2]);
        assert_eq!(d.states(), [SwitchOnDisabled; 2]);
    }

    /// A NaN or infinite target is never applied: that axis faults with 0x6320 in the same
    /// cycle; the other axis goes on.
    #[test]
    fn a_non_finite_target_faults_its_axis_and_is_not_applied() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut d = Drives::new(&scenario(false));
            let a = d.cycle(Some(([ENABLE; 2], [bad, 4.0])), [0.0; 2]);
            assert_eq!(a.force, [0.0, 4.0]);
            assert_eq!(d.states(), [FaultReactionActive, OperationEnabled]);
            assert_eq!(d.error_codes(), [error_code::NON_FINITE_COMMAND, 0]);
        }
    }

    #[test]
    fn over_limit_saturates_or_faults_as_configured() {
        let mut s = scenario(false);
        s.plant.force_limit = Some([10.0, 5.0]);
        let mut d = Drives::new(&s);
        let a = d.cycle(Some(([ENABLE; 2], [100.0, -1.0])), [0.0; 2]);
        assert_eq!((a.force, a.saturated), ([10.0, -1.0], true));
        assert_ne!(d.statuswords()[0] & sw::INTERNAL_LIMIT_ACTIVE, 0);
        assert_eq!(d.statuswords()[1] & sw::INTERNAL_LIMIT_ACTIVE, 0);
        s.drive.over_limit = OverLimit::Fault;
        let mut d = Drives::new(&s);
        let a = d.cycle(Some(([ENABLE; 2], [100.0, -1.0])), [0.0; 2]);
        assert_eq!(a.force, [0.0, -1.0]);
        assert_eq!(d.error_codes(), [error_code::REFERENCE_LIMIT, 0]);
    }

    /// The braking reaction opposes the velocity, within the limit, for the reaction time, then
    /// the axis is in fault without torque.
    #[test]
    fn the_braking_fault_reaction_opposes_the_motion_for_the_reaction_time() {
        let mut s = scenario(false);
        s.drive.fault_reaction = FaultReaction::Brake;
        s.drive.brake_gain = [100.0, 10.0];
        s.drive.reaction_time = 0.003;
        s.plant.force_limit = Some([50.0, 50.0]);
        let mut d = Drives::new(&s);
        let mut forces = Vec::new();
        for _ in 0..5 {
            forces.push(d.cycle(both(ENABLE, f64::NAN), [1.0, -2.0]).force);
        }
        assert_eq!(
            forces,
            [
                [-50.0, 20.0],
                [-50.0, 20.0],
                [-50.0, 20.0],
                [0.0, 0.0],
                [0.0, 0.0]
            ]
        );
        assert_eq!(d.states(), [Fault; 2]);
    }

    #[test]
    fn quick_stop_brakes_and_ends_switch_on_disabled() {
        let mut s = scenario(false);
        s.drive.fault_reaction = FaultReaction::Brake;
        s.drive.reaction_time = 0.002;
        let mut d = Drives::new(&s);
        let a = d.cycle(both(cw::QUICK_STOP_CMD, 9.0), [1.0, 1.0]);
        assert_eq!(d.states(), [QuickStopActive; 2]);
        assert_eq!(a.force, [-500.0, -50.0]);
        d.cycle(both(cw::QUICK_STOP_CMD, 9.0), [1.0, 1.0]);
        d.cycle(both(cw::QUICK_STOP_CMD, 9.0), [1.0, 1.0]);
        assert_eq!(d.states(), [SwitchOnDisabled; 2]);
        assert_eq!(
            d.statuswords()[0] & sw::QUICK_STOP,
            0,
            "active low, 0 in SOD"
        );
    }

    #[test]
    fn disabling_steps_back_down() {
        let mut d = Drives::new(&scenario(false));
        d.cycle(both(cw::SWITCH_ON_CMD, 1.0), [0.0; 2]);
        assert_eq!(d.states(), [SwitchedOn; 2]);
        d.cycle(both(cw::SHUTDOWN, 1.0), [0.0; 2]);
        assert_eq!(d.states(), [ReadyToSwitchOn; 2]);
        d.cycle(both(cw::DISABLE_VOLTAGE, 1.0), [0.0; 2]);
        assert_eq!(d.states(), [SwitchOnDisabled; 2]);
    }
}
