//! The vest driver: one thread owning the serial port
//! (`shared/spec/vest-protocol.md`: 115200 baud, 8N1, no flow control).
//!
//! It sends a CUE whenever the wanted cue changes and a HEARTBEAT when
//! nothing was sent for [`HEARTBEAT_AFTER`] (the spec asks for one at least
//! every 100 ms, so that silence is never taken for Straight); resends an
//! unacknowledged CUE byte for byte every [`RESEND_EVERY`], up to
//! [`MAX_RESENDS`] times, then reports the vest unresponsive and stops
//! resending that frame (a newer CUE replaces it); takes ACK and STATUS
//! (battery, faults); and when the port vanishes (cable pulled, Bluetooth
//! dropped) reports the vest gone and reopens the path every
//! [`REOPEN_EVERY`] until it returns, then sends the current cue again.
//!
//! A Straight the pipeline has not refreshed for 150 ms (its frames
//! stopped) is played as Stop & Scan ([`crate::guidance::watchdog`]):
//! silence upstream is never Straight either.
//!
//! Nothing here allocates per frame: frames are encoded into a fixed
//! buffer and decoded by [`Decoder`].

use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde::Serialize;
use wayfinder_api::Cue;

use super::frame::{Decoder, Frame, MAX_FRAME, Message};

/// Line speed.
pub const BAUD: u32 = 115_200;
/// A HEARTBEAT goes out when nothing was sent for this long (the spec's
/// limit is 100 ms).
pub const HEARTBEAT_AFTER: Duration = Duration::from_millis(80);
/// An unacknowledged CUE is resent this often.
pub const RESEND_EVERY: Duration = Duration::from_millis(50);
/// Resends of one CUE before the vest is taken as unresponsive.
pub const MAX_RESENDS: u32 = 5;
/// A vanished port is tried again this often.
pub const REOPEN_EVERY: Duration = Duration::from_millis(250);
/// Longest wait for bytes in one turn of the driver's loop.
const READ_TIMEOUT: Duration = Duration::from_millis(5);

/// What the wearable knows of its vest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum VestState {
    /// The port is open and the vest answered (ACK or STATUS).
    Connected,
    /// The port is open but the vest has not acknowledged a CUE after
    /// every resend, or has not answered since the port opened.
    Unresponsive,
    /// The port cannot be opened (unplugged, not there yet).
    Gone,
}

/// The driver's view of the vest, with counters.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VestStatus {
    /// The port's path.
    pub path: String,
    /// Connected, unresponsive or gone.
    pub state: VestState,
    /// The cue the vest last acknowledged.
    pub acked_cue: Option<Cue>,
    /// Battery, percent (last STATUS).
    pub battery_pct: Option<u8>,
    /// Motor fault (last STATUS, flag bit 0).
    pub motor_fault: bool,
    /// Low battery (last STATUS, flag bit 1).
    pub low_battery: bool,
    /// CUE frames sent (not counting resends).
    pub cues_sent: u64,
    /// CUEs acknowledged.
    pub cues_acked: u64,
    /// Resends.
    pub resends: u64,
    /// HEARTBEATs sent.
    pub heartbeats: u64,
    /// Times the port was opened (1 + reopenings after it vanished).
    pub openings: u64,
    /// Frames from the vest dropped for a bad length or CRC.
    pub bad_frames: u64,
    /// The last error the port gave.
    pub last_error: Option<String>,
}

struct Shared {
    /// The wanted cue and when it was last set.
    wanted: Mutex<(Cue, Instant)>,
    status: Mutex<VestStatus>,
    stop: AtomicBool,
}

/// The running driver (module docs). Dropping it stops the thread.
pub struct Vest {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl Vest {
    /// Starts the driver for the port at `path`, wanting Stop & Scan
    /// until told otherwise. Never fails: a port that cannot be opened
    /// yet is [`VestState::Gone`] and tried again.
    pub fn open(path: &str) -> Vest {
        let shared = Arc::new(Shared {
            wanted: Mutex::new((Cue::StopScan, Instant::now())),
            status: Mutex::new(VestStatus {
                path: path.to_string(),
                state: VestState::Gone,
                acked_cue: None,
                battery_pct: None,
                motor_fault: false,
                low_battery: false,
                cues_sent: 0,
                cues_acked: 0,
                resends: 0,
                heartbeats: 0,
                openings: 0,
                bad_frames: 0,
                last_error: None,
            }),
            stop: AtomicBool::new(false),
        });
        let s = shared.clone();
        let path = path.to_string();
        let thread = std::thread::Builder::new()
            .name("vest".into())
            .spawn(move || Driver::new(path, s).run())
            .expect("the vest thread starts");
        Vest {
            shared,
            thread: Some(thread),
        }
    }

    /// The cue the vest should play from now on. The pipeline calls this
    /// on every frame: a Straight not refreshed for
    /// [`CUE_TIMEOUT_S`](crate::guidance::CUE_TIMEOUT_S) (frames stopped) is
    /// played as Stop & Scan.
    pub fn set_cue(&self, cue: Cue) {
        *self.shared.wanted.lock().expect("cue lock") = (cue, Instant::now());
    }

    /// The vest as last seen.
    pub fn status(&self) -> VestStatus {
        self.shared.status.lock().expect("status lock").clone()
    }

    /// Connected, unresponsive or gone.
    pub fn state(&self) -> VestState {
        self.shared.status.lock().expect("status lock").state
    }
}

impl Drop for Vest {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A CUE waiting for its ACK.
struct Pending {
    bytes: [u8; MAX_FRAME],
    len: usize,
    seq: u8,
    cue: Cue,
    sent_at: Instant,
    resends: u32,
}

/// The driver thread's state.
struct Driver {
    path: String,
    shared: Arc<Shared>,
    port: Option<Box<dyn serialport::SerialPort>>,
    decoder: Decoder,
    next_seq: u8,
    /// The cue last put on the line (None: send the wanted one).
    sent: Option<Cue>,
    pending: Option<Pending>,
    last_tx: Instant,
    tx: [u8; MAX_FRAME],
    rx: [u8; 64],
}

impl Driver {
    fn new(path: String, shared: Arc<Shared>) -> Driver {
        Driver {
            path,
            shared,
            port: None,
            decoder: Decoder::new(),
            next_seq: 0,
            sent: None,
            pending: None,
            last_tx: Instant::now(),
            tx: [0; MAX_FRAME],
            rx: [0; 64],
        }
    }

    fn status(&self) -> std::sync::MutexGuard<'_, VestStatus> {
        self.shared.status.lock().expect("status lock")
    }

    fn run(mut self) {
        while !self.shared.stop.load(Ordering::Relaxed) {
            if self.port.is_none() && !self.open() {
                std::thread::sleep(REOPEN_EVERY);
                continue;
            }
            if let Err(e) = self.turn() {
                self.gone(e);
            }
        }
    }

    /// Tries to open the port; whether it is open.
    fn open(&mut self) -> bool {
        match serialport::new(&self.path, BAUD)
            .data_bits(serialport::DataBits::Eight)
            .parity(serialport::Parity::None)
            .stop_bits(serialport::StopBits::One)
            .flow_control(serialport::FlowControl::None)
            .timeout(READ_TIMEOUT)
            .open()
        {
            Ok(port) => {
                self.port = Some(port);
                self.decoder = Decoder::new();
                // The vest may have lost everything: send the cue again.
                self.sent = None;
                self.pending = None;
                let mut s = self.status();
                s.openings += 1;
                s.state = VestState::Unresponsive;
                tracing::info!(path = %s.path, "vest port open");
                true
            }
            Err(e) => {
                let mut s = self.status();
                if s.state != VestState::Gone || s.last_error.is_none() {
                    tracing::warn!(path = %s.path, error = %e, "vest port cannot be opened");
                }
                s.state = VestState::Gone;
                s.last_error = Some(e.to_string());
                false
            }
        }
    }

    fn gone(&mut self, e: std::io::Error) {
        self.port = None;
        self.pending = None;
        let mut s = self.status();
        tracing::warn!(path = %s.path, error = %e, "vest port lost; reopening");
        s.state = VestState::Gone;
        s.last_error = Some(e.to_string());
    }

    /// One turn: read what came, then send what is due.
    fn turn(&mut self) -> std::io::Result<()> {
        let port = self.port.as_mut().expect("open");
        match port.read(&mut self.rx) {
            Ok(0) => {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::UnexpectedEof,
                    "the port closed",
                ));
            }
            Ok(n) => {
                let (rx, decoder) = (self.rx, &mut self.decoder);
                let mut frames = [None; 16];
                let mut count = 0;
                decoder.feed(&rx[..n], &mut |f| {
                    if count < frames.len() {
                        frames[count] = Some(f);
                        count += 1;
                    }
                });
                for f in frames.iter().take(count).flatten() {
                    self.received(f);
                }
                self.status().bad_frames = self.decoder.dropped();
            }
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
        let now = Instant::now();
        let (wanted, set_at) = *self.shared.wanted.lock().expect("cue lock");
        let wanted = crate::guidance::watchdog(wanted, (now - set_at).as_secs_f64());
        if self.sent != Some(wanted) {
            let seq = self.take_seq();
            let frame = Message::cue(wanted).frame(seq);
            let len = frame.encode(&mut self.tx);
            let mut p = Pending {
                bytes: [0; MAX_FRAME],
                len,
                seq,
                cue: wanted,
                sent_at: now,
                resends: 0,
            };
            p.bytes[..len].copy_from_slice(&self.tx[..len]);
            self.write_tx(len)?;
            self.pending = Some(p);
            self.sent = Some(wanted);
            self.status().cues_sent += 1;
        } else if let Some(p) = &mut self.pending
            && now.duration_since(p.sent_at) >= RESEND_EVERY
        {
            if p.resends < MAX_RESENDS {
                p.resends += 1;
                p.sent_at = now;
                let (bytes, len) = (p.bytes, p.len);
                self.port.as_mut().expect("open").write_all(&bytes[..len])?;
                self.last_tx = now;
                self.status().resends += 1;
            } else {
                self.pending = None;
                let mut s = self.status();
                if s.state == VestState::Connected {
                    tracing::warn!(path = %s.path, "vest unresponsive: a cue went unacknowledged");
                }
                s.state = VestState::Unresponsive;
            }
        }
        if now.duration_since(self.last_tx) >= HEARTBEAT_AFTER {
            let seq = self.take_seq();
            let len = Message::Heartbeat.frame(seq).encode(&mut self.tx);
            self.write_tx(len)?;
            self.status().heartbeats += 1;
        }
        Ok(())
    }

    fn take_seq(&mut self) -> u8 {
        let s = self.next_seq;
        self.next_seq = self.next_seq.wrapping_add(1);
        s
    }

    fn write_tx(&mut self, len: usize) -> std::io::Result<()> {
        let port = self.port.as_mut().expect("open");
        port.write_all(&self.tx[..len])?;
        port.flush()?;
        self.last_tx = Instant::now();
        Ok(())
    }

    fn received(&mut self, f: &Frame) {
        match Message::of(f) {
            Ok(Message::Ack { acked_seq }) => {
                let acked = self
                    .pending
                    .as_ref()
                    .filter(|p| p.seq == acked_seq)
                    .map(|p| p.cue);
                let mut s = self.shared.status.lock().expect("status lock");
                if let Some(cue) = acked {
                    self.pending = None;
                    s.cues_acked += 1;
                    s.acked_cue = Some(cue);
                }
                s.state = VestState::Connected;
            }
            Ok(Message::Status { battery_pct, flags }) => {
                let mut s = self.status();
                s.battery_pct = Some(battery_pct);
                s.motor_fault = flags & 1 != 0;
                s.low_battery = flags & 2 != 0;
                s.state = VestState::Connected;
            }
            Ok(other) => tracing::debug!(?other, "ignored a wearable-side frame from the vest"),
            Err(e) => tracing::debug!(error = %e, "ignored a frame from the vest"),
        }
    }
}
