//! The haptic vest (issue 7): the serial protocol of
//! `shared/spec/vest-protocol.md` ([`frame`]), the driver that keeps the
//! vest playing the current cue over a serial port ([`link`]), and an
//! emulator on a pseudo-terminal for tests and desks ([`emulator`]).

pub mod emulator;
pub mod frame;
pub mod link;
