//! A vest emulator on a pseudo-terminal, standing in for the real board in
//! tests and on a desk (`wayfinder-edge vest-emulator --pty`): the driver
//! opens the pty's path as it would `/dev/ttyACM0`.
//!
//! It decodes what the wearable sends, ACKs every CUE (by its SEQ), sends a
//! STATUS every second, and can be told to go silent (no ACK, no STATUS:
//! a hung board) or to disappear (the pty closes: the cable is pulled).

use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use serialport::{SerialPort, TTYPort};

use super::frame::{Decoder, Frame, MAX_FRAME, Message};

/// How often the emulator reports its battery.
pub const STATUS_EVERY: Duration = Duration::from_secs(1);

/// One frame the emulator received.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Received {
    /// When.
    pub at: Instant,
    /// The frame.
    pub frame: Frame,
    /// Its meaning, if it has one.
    pub message: Option<Message>,
}

struct Shared {
    silent: AtomicBool,
    stop: AtomicBool,
    battery_pct: AtomicU8,
    flags: AtomicU8,
    received: Mutex<Vec<Received>>,
}

/// A running emulator (module docs). Dropping it closes the pty: the
/// port disappears.
pub struct VestEmulator {
    path: String,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

/// `TTYPort::pair` is not thread safe (serialport's own tests serialise it).
static PAIR: Mutex<()> = Mutex::new(());

impl VestEmulator {
    /// Starts an emulator on a new pty pair; `on_frame` sees every frame
    /// received (the CLI prints motor states with it).
    pub fn start(on_frame: Box<dyn FnMut(&Received) + Send>) -> Result<VestEmulator> {
        let (master, slave) = {
            let _one = PAIR.lock().unwrap_or_else(|e| e.into_inner());
            TTYPort::pair().context("cannot create a pseudo-terminal pair")?
        };
        let path = slave.name().context("the pseudo-terminal has no path")?;
        let shared = Arc::new(Shared {
            silent: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            battery_pct: AtomicU8::new(87),
            flags: AtomicU8::new(0),
            received: Mutex::new(Vec::new()),
        });
        let s = shared.clone();
        let thread = std::thread::Builder::new()
            .name("vest-emulator".into())
            .spawn(move || run(master, slave, s, on_frame))
            .context("cannot start the emulator thread")?;
        Ok(VestEmulator {
            path,
            shared,
            thread: Some(thread),
        })
    }

    /// The path the wearable opens.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// Goes silent (true: no ACK, no STATUS) or answers again.
    pub fn set_silent(&self, silent: bool) {
        self.shared.silent.store(silent, Ordering::Relaxed);
    }

    /// Sets what STATUS reports.
    pub fn set_status(&self, battery_pct: u8, flags: u8) {
        self.shared
            .battery_pct
            .store(battery_pct, Ordering::Relaxed);
        self.shared.flags.store(flags, Ordering::Relaxed);
    }

    /// Every frame received so far.
    pub fn received(&self) -> Vec<Received> {
        self.shared.received.lock().expect("received lock").clone()
    }
}

impl Drop for VestEmulator {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn run(
    mut master: TTYPort,
    // Held open so that the master reads no hang-up before the wearable
    // opens the path.
    _slave: TTYPort,
    s: Arc<Shared>,
    mut on_frame: Box<dyn FnMut(&Received) + Send>,
) {
    let _ = master.set_timeout(Duration::from_millis(5));
    let mut decoder = Decoder::new();
    let mut rx = [0u8; 256];
    let mut tx = [0u8; MAX_FRAME];
    let mut seq: u8 = 0;
    let mut last_status = Instant::now() - STATUS_EVERY;
    while !s.stop.load(Ordering::Relaxed) {
        let n = match master.read(&mut rx) {
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => 0,
            Err(_) => {
                std::thread::sleep(Duration::from_millis(5));
                0
            }
        };
        let mut acks = [0u8; 64];
        let mut n_acks = 0;
        decoder.feed(&rx[..n], &mut |frame| {
            let message = Message::of(&frame).ok();
            let r = Received {
                at: Instant::now(),
                frame,
                message,
            };
            on_frame(&r);
            if matches!(message, Some(Message::Cue { .. })) && n_acks < acks.len() {
                acks[n_acks] = frame.seq;
                n_acks += 1;
            }
            s.received.lock().expect("received lock").push(r);
        });
        if s.silent.load(Ordering::Relaxed) {
            continue;
        }
        for &acked_seq in &acks[..n_acks] {
            let len = Message::Ack { acked_seq }.frame(seq).encode(&mut tx);
            seq = seq.wrapping_add(1);
            let _ = master.write_all(&tx[..len]);
        }
        if last_status.elapsed() >= STATUS_EVERY {
            last_status = Instant::now();
            let status = Message::Status {
                battery_pct: s.battery_pct.load(Ordering::Relaxed),
                flags: s.flags.load(Ordering::Relaxed),
            };
            let len = status.frame(seq).encode(&mut tx);
            seq = seq.wrapping_add(1);
            let _ = master.write_all(&tx[..len]);
        }
    }
}
