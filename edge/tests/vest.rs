//! The vest driver against the vest emulator on real pseudo-terminals
//! (`shared/spec/vest-protocol.md`): cues are sent and acknowledged,
//! heartbeats keep the line alive, a silent vest is reported unresponsive
//! after five byte-identical resends, and a port that vanishes is reported
//! gone and reopened when it returns. No timing is asserted beyond
//! "eventually": these machines are noisy.

use std::time::{Duration, Instant};

use wayfinder_api::Cue;
use wayfinder_edge::vest::emulator::{Received, VestEmulator};
use wayfinder_edge::vest::frame::{MAX_FRAME, Message, TYPE_CUE};
use wayfinder_edge::vest::link::{MAX_RESENDS, Vest, VestState};

fn eventually(limit: Duration, mut check: impl FnMut() -> bool) -> bool {
    let start = Instant::now();
    while start.elapsed() < limit {
        if check() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    check()
}

fn emulator() -> VestEmulator {
    VestEmulator::start(Box::new(|_: &Received| {})).expect("emulator on a pty")
}

fn cues(received: &[Received]) -> Vec<(u8, Cue, u8)> {
    received
        .iter()
        .filter_map(|r| match r.message {
            Some(Message::Cue { cue, motors, .. }) => Some((r.frame.seq, cue, motors)),
            _ => None,
        })
        .collect()
}

#[test]
fn cues_are_sent_acknowledged_and_heartbeats_fill_the_silence() {
    let emu = emulator();
    emu.set_status(42, 0b10);
    let vest = Vest::open(emu.path());
    assert!(
        eventually(Duration::from_secs(5), || vest.state()
            == VestState::Connected),
        "{:?}",
        vest.status()
    );
    // Stop & Scan first (nothing is known), then Turn left.
    vest.set_cue(Cue::TurnLeft);
    assert!(eventually(Duration::from_secs(5), || vest
        .status()
        .acked_cue
        == Some(Cue::TurnLeft)));
    let got = cues(&emu.received());
    let kinds: Vec<(Cue, u8)> = got.iter().map(|&(_, c, m)| (c, m)).collect();
    assert_eq!(kinds, [(Cue::StopScan, 0x0F), (Cue::TurnLeft, 0x01)]);
    // Heartbeats arrive while the cue stays; every frame takes the next SEQ.
    assert!(eventually(Duration::from_secs(5), || {
        emu.received()
            .iter()
            .filter(|r| r.message == Some(Message::Heartbeat))
            .count()
            >= 3
    }));
    let seqs: Vec<u8> = emu.received().iter().map(|r| r.frame.seq).collect();
    assert!(
        seqs.windows(2).all(|w| w[1] == w[0].wrapping_add(1)),
        "{seqs:?}"
    );
    let s = vest.status();
    assert_eq!(
        (s.battery_pct, s.low_battery, s.motor_fault),
        (Some(42), true, false)
    );
    assert_eq!(s.cues_sent, 2);
    assert_eq!(s.bad_frames, 0);
}

#[test]
fn a_silent_vest_gets_five_identical_resends_then_is_unresponsive() {
    let emu = emulator();
    let vest = Vest::open(emu.path());
    assert!(eventually(Duration::from_secs(5), || vest.state()
        == VestState::Connected));
    emu.set_silent(true);
    vest.set_cue(Cue::TurnRight);
    assert!(
        eventually(Duration::from_secs(5), || vest.state()
            == VestState::Unresponsive),
        "{:?}",
        vest.status()
    );
    // The TurnRight frame went out 1 + 5 times, byte for byte.
    let right: Vec<[u8; MAX_FRAME]> = emu
        .received()
        .iter()
        .filter(|r| r.frame.kind == TYPE_CUE && r.message == Some(Message::cue(Cue::TurnRight)))
        .map(|r| {
            let mut b = [0u8; MAX_FRAME];
            r.frame.encode(&mut b);
            b
        })
        .collect();
    assert_eq!(right.len(), 1 + MAX_RESENDS as usize);
    assert!(right.windows(2).all(|w| w[0] == w[1]));
    // Heartbeats go on; the next answer makes the vest responsive again,
    // and a newer cue is sent (and acknowledged).
    emu.set_silent(false);
    vest.set_cue(Cue::Straight);
    assert!(eventually(Duration::from_secs(5), || {
        let s = vest.status();
        s.state == VestState::Connected && s.acked_cue == Some(Cue::Straight)
    }));
}

#[test]
fn a_vanished_port_is_reported_gone_and_reopened_when_it_returns() {
    let dir = tempfile::tempdir().expect("tempdir");
    let link = dir.path().join("vest");
    let first = emulator();
    std::os::unix::fs::symlink(first.path(), &link).expect("symlink");
    let vest = Vest::open(link.to_str().expect("utf-8 path"));
    vest.set_cue(Cue::TurnLeft);
    assert!(eventually(Duration::from_secs(5), || vest
        .status()
        .acked_cue
        == Some(Cue::TurnLeft)));

    // Unplugged: the pty closes and its path goes away.
    drop(first);
    std::fs::remove_file(&link).expect("unlink");
    assert!(
        eventually(Duration::from_secs(5), || vest.state() == VestState::Gone),
        "{:?}",
        vest.status()
    );
    // Plugged back in (a new device behind the same path): the driver
    // reopens it and the vest gets the current cue again.
    let second = emulator();
    std::os::unix::fs::symlink(second.path(), &link).expect("symlink");
    assert!(
        eventually(Duration::from_secs(10), || vest.state()
            == VestState::Connected),
        "{:?}",
        vest.status()
    );
    assert!(eventually(Duration::from_secs(5), || cues(
        &second.received()
    )
    .iter()
    .any(|&(_, c, _)| c == Cue::TurnLeft)));
    assert!(vest.status().openings >= 2);
}

#[test]
fn a_straight_the_pipeline_stops_refreshing_becomes_stop_and_scan() {
    let emu = emulator();
    let vest = Vest::open(emu.path());
    assert!(eventually(Duration::from_secs(5), || vest.state()
        == VestState::Connected));
    // Refreshed every frame: Straight stays.
    let start = Instant::now();
    while start.elapsed() < Duration::from_millis(600) {
        vest.set_cue(Cue::Straight);
        std::thread::sleep(Duration::from_millis(30));
    }
    let kinds =
        |emu: &VestEmulator| -> Vec<Cue> { cues(&emu.received()).iter().map(|c| c.1).collect() };
    assert_eq!(kinds(&emu), [Cue::StopScan, Cue::Straight]);
    // The frames stop: the vest is told to stop within the timeout.
    assert!(
        eventually(Duration::from_secs(5), || kinds(&emu)
            == [Cue::StopScan, Cue::Straight, Cue::StopScan]),
        "{:?}",
        kinds(&emu)
    );
    // A turn is not withdrawn (it does not walk the user on).
    vest.set_cue(Cue::TurnLeft);
    std::thread::sleep(Duration::from_millis(600));
    assert_eq!(kinds(&emu).last(), Some(&Cue::TurnLeft));
}
