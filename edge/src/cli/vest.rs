//! `wayfinder-edge vest-emulator --pty`: a vest emulator on a
//! pseudo-terminal for manual testing; prints the path to give `--vest`
//! and the motor states it receives.

use std::time::Instant;

use anyhow::Result;
use clap::Args;

use crate::vest::emulator::{Received, VestEmulator};
use crate::vest::frame::Message;

/// `vest-emulator` arguments.
#[derive(Debug, Args)]
pub struct VestEmulatorArgs {
    /// Run on a new pseudo-terminal (the only transport so far).
    #[arg(long, required = true)]
    pub pty: bool,
    /// Never acknowledge (a hung board: the wearable reports it unresponsive).
    #[arg(long)]
    pub silent: bool,
    /// Battery level the STATUS frames report, percent.
    #[arg(long, default_value_t = 87, value_parser = clap::value_parser!(u8).range(0..=100))]
    pub battery_pct: u8,
    /// Stop after this many seconds (default: run until interrupted).
    #[arg(long)]
    pub seconds: Option<f64>,
}

/// The four motors as a picture: top-left, top-right / bottom-left, bottom-right.
fn motors(mask: u8) -> String {
    let m = |bit: u8| if mask & (1 << bit) != 0 { '#' } else { '.' };
    format!("[{}{} {}{}]", m(0), m(1), m(2), m(3))
}

/// Runs `vest-emulator`.
pub fn run(a: VestEmulatorArgs) -> Result<()> {
    let start = Instant::now();
    let emu = VestEmulator::start(Box::new(move |r: &Received| {
        let t = r.at.duration_since(start).as_secs_f64();
        match r.message {
            Some(Message::Cue {
                cue,
                motors: mask,
                intensity,
            }) => println!(
                "{t:8.3} s  seq {:3}  CUE {:<14} motors {} intensity {intensity}",
                r.frame.seq,
                cue.spoken(),
                motors(mask)
            ),
            Some(Message::Heartbeat) => {}
            other => println!("{t:8.3} s  seq {:3}  {other:?}", r.frame.seq),
        }
    }))?;
    emu.set_silent(a.silent);
    emu.set_status(a.battery_pct, u8::from(a.battery_pct < 20) << 1);
    println!(
        "vest emulator on {} (run the wearable with --vest {}){}",
        emu.path(),
        emu.path(),
        if a.silent { ", silent" } else { "" }
    );
    match a.seconds {
        Some(s) => std::thread::sleep(std::time::Duration::from_secs_f64(s.max(0.0))),
        None => loop {
            std::thread::park();
        },
    }
    Ok(())
}
