//! The vest's serial frame (`shared/spec/vest-protocol.md`, version 1),
//! encoded into and decoded from fixed buffers: nothing here allocates.
//!
//! ```text
//! +------+-----+------+-----+-------------+------+
//! | 0xA5 | LEN | TYPE | SEQ | PAYLOAD ... | CRC8 |
//! +------+-----+------+-----+-------------+------+
//! ```
//! `LEN` counts `TYPE`, `SEQ` and `PAYLOAD` (2..=34); the CRC-8/SMBUS
//! (polynomial 0x07, init 0, no reflection, no final XOR) covers `LEN`
//! through the payload. The [`Decoder`] hunts for `0xA5`, drops a frame
//! whose `LEN` is out of range or whose CRC does not match, and looks for
//! the next `0xA5` inside the dropped bytes too, so a false start in
//! garbage never loses a real frame; it delays it until the false start's
//! `LEN` worth of bytes has arrived (at most 36 bytes: on the vest's line,
//! the next heartbeat).

use wayfinder_api::Cue;

/// Start of every frame.
pub const SYNC: u8 = 0xA5;
/// Smallest `LEN` (TYPE and SEQ, no payload).
pub const MIN_LEN: u8 = 2;
/// Largest `LEN`.
pub const MAX_LEN: u8 = 34;
/// Largest payload, bytes.
pub const MAX_PAYLOAD: usize = MAX_LEN as usize - 2;
/// Largest frame on the wire, bytes.
pub const MAX_FRAME: usize = MAX_LEN as usize + 3;

/// TYPE of a CUE (wearable to vest).
pub const TYPE_CUE: u8 = 0x01;
/// TYPE of a HEARTBEAT (wearable to vest).
pub const TYPE_HEARTBEAT: u8 = 0x02;
/// TYPE of an ACK (vest to wearable).
pub const TYPE_ACK: u8 = 0x81;
/// TYPE of a STATUS (vest to wearable).
pub const TYPE_STATUS: u8 = 0x82;

/// CRC-8/SMBUS of `bytes`.
pub fn crc8(bytes: &[u8]) -> u8 {
    let mut crc = 0u8;
    for &b in bytes {
        crc ^= b;
        for _ in 0..8 {
            crc = if crc & 0x80 != 0 {
                (crc << 1) ^ 0x07
            } else {
                crc << 1
            };
        }
    }
    crc
}

/// One frame: its type, sequence number and payload.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Frame {
    /// TYPE.
    pub kind: u8,
    /// SEQ.
    pub seq: u8,
    payload: [u8; MAX_PAYLOAD],
    payload_len: u8,
}

impl std::fmt::Debug for Frame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Frame")
            .field("kind", &format_args!("{:#04x}", self.kind))
            .field("seq", &self.seq)
            .field("payload", &self.payload())
            .finish()
    }
}

impl Frame {
    /// A frame; None if the payload is longer than [`MAX_PAYLOAD`].
    pub fn new(kind: u8, seq: u8, payload: &[u8]) -> Option<Frame> {
        if payload.len() > MAX_PAYLOAD {
            return None;
        }
        let mut p = [0u8; MAX_PAYLOAD];
        p[..payload.len()].copy_from_slice(payload);
        Some(Frame {
            kind,
            seq,
            payload: p,
            payload_len: payload.len() as u8,
        })
    }

    /// The payload.
    pub fn payload(&self) -> &[u8] {
        &self.payload[..self.payload_len as usize]
    }

    /// Writes the frame into `out`; the number of bytes written.
    pub fn encode(&self, out: &mut [u8; MAX_FRAME]) -> usize {
        let n = self.payload_len as usize;
        out[0] = SYNC;
        out[1] = 2 + n as u8;
        out[2] = self.kind;
        out[3] = self.seq;
        out[4..4 + n].copy_from_slice(self.payload());
        out[4 + n] = crc8(&out[1..4 + n]);
        5 + n
    }
}

/// A frame's meaning.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Message {
    /// Play a cue: the cue byte, the motor mask and the intensity.
    Cue {
        /// The cue.
        cue: Cue,
        /// Motor bit mask.
        motors: u8,
        /// 0..=255.
        intensity: u8,
    },
    /// The wearable is alive, nothing changed.
    Heartbeat,
    /// The vest acknowledges the CUE of this SEQ.
    Ack {
        /// The acknowledged SEQ.
        acked_seq: u8,
    },
    /// The vest's battery and faults.
    Status {
        /// Battery, percent.
        battery_pct: u8,
        /// Bit 0 motor fault, bit 1 low battery.
        flags: u8,
    },
}

/// Why a valid frame is not a message this version knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum MessageError {
    /// A TYPE the protocol does not define.
    #[error("unknown frame type {0:#04x}")]
    UnknownType(u8),
    /// The payload's length is wrong for its type.
    #[error("frame type {kind:#04x} needs {want} payload bytes, got {got}")]
    PayloadLength {
        /// The type.
        kind: u8,
        /// Bytes it needs.
        want: usize,
        /// Bytes it has.
        got: usize,
    },
    /// A CUE whose cue byte is not a cue.
    #[error("cue value {0} is not a cue")]
    UnknownCue(u8),
}

impl Message {
    /// The CUE for `cue` at full intensity, motors as the spec's table.
    pub fn cue(cue: Cue) -> Message {
        Message::Cue {
            cue,
            motors: cue.motors(),
            intensity: 255,
        }
    }

    /// The frame of this message with sequence number `seq`.
    pub fn frame(&self, seq: u8) -> Frame {
        let (kind, bytes, n): (u8, [u8; 3], usize) = match *self {
            Message::Cue {
                cue,
                motors,
                intensity,
            } => (TYPE_CUE, [cue.wire_value(), motors, intensity], 3),
            Message::Heartbeat => (TYPE_HEARTBEAT, [0; 3], 0),
            Message::Ack { acked_seq } => (TYPE_ACK, [acked_seq, 0, 0], 1),
            Message::Status { battery_pct, flags } => (TYPE_STATUS, [battery_pct, flags, 0], 2),
        };
        Frame::new(kind, seq, &bytes[..n]).expect("payloads are short")
    }

    /// The message a frame carries.
    pub fn of(frame: &Frame) -> Result<Message, MessageError> {
        let p = frame.payload();
        let want = |want: usize| {
            if p.len() == want {
                Ok(())
            } else {
                Err(MessageError::PayloadLength {
                    kind: frame.kind,
                    want,
                    got: p.len(),
                })
            }
        };
        match frame.kind {
            TYPE_CUE => {
                want(3)?;
                Ok(Message::Cue {
                    cue: Cue::from_wire(p[0]).ok_or(MessageError::UnknownCue(p[0]))?,
                    motors: p[1],
                    intensity: p[2],
                })
            }
            TYPE_HEARTBEAT => want(0).map(|_| Message::Heartbeat),
            TYPE_ACK => want(1).map(|_| Message::Ack { acked_seq: p[0] }),
            TYPE_STATUS => want(2).map(|_| Message::Status {
                battery_pct: p[0],
                flags: p[1],
            }),
            other => Err(MessageError::UnknownType(other)),
        }
    }
}

/// A streaming frame decoder over a fixed buffer.
#[derive(Debug, Clone)]
pub struct Decoder {
    buf: [u8; MAX_FRAME],
    len: usize,
    /// Frames dropped (bad LEN or CRC) so far.
    dropped: u64,
}

impl Default for Decoder {
    fn default() -> Self {
        Decoder {
            buf: [0; MAX_FRAME],
            len: 0,
            dropped: 0,
        }
    }
}

impl Decoder {
    /// A decoder hunting for a frame.
    pub fn new() -> Decoder {
        Decoder::default()
    }

    /// Frames dropped so far (bad LEN or CRC).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Feeds bytes; calls `on_frame` for every valid frame, in order.
    pub fn feed(&mut self, bytes: &[u8], on_frame: &mut dyn FnMut(Frame)) {
        for &b in bytes {
            self.push(b, on_frame);
        }
    }

    fn push(&mut self, b: u8, on_frame: &mut dyn FnMut(Frame)) {
        if self.len == 0 {
            if b == SYNC {
                self.buf[0] = b;
                self.len = 1;
            }
            return;
        }
        self.buf[self.len] = b;
        self.len += 1;
        if self.len == 2 && !(MIN_LEN..=MAX_LEN).contains(&b) {
            self.reject(on_frame);
            return;
        }
        if self.len < 2 {
            return;
        }
        let total = self.buf[1] as usize + 3;
        if self.len < total {
            return;
        }
        let crc = crc8(&self.buf[1..total - 1]);
        if crc != self.buf[total - 1] {
            self.reject(on_frame);
            return;
        }
        let frame = Frame::new(self.buf[2], self.buf[3], &self.buf[4..total - 1])
            .expect("LEN bounds the payload");
        self.len = 0;
        on_frame(frame);
    }

    /// Drops the frame being read and hunts again from the byte after its
    /// `0xA5`, through the bytes already read.
    fn reject(&mut self, on_frame: &mut dyn FnMut(Frame)) {
        self.dropped += 1;
        let mut rest = [0u8; MAX_FRAME];
        let n = self.len - 1;
        rest[..n].copy_from_slice(&self.buf[1..self.len]);
        self.len = 0;
        for &b in &rest[..n] {
            self.push(b, on_frame);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn frames_of(bytes: &[u8]) -> Vec<Frame> {
        let mut d = Decoder::new();
        let mut out = Vec::new();
        d.feed(bytes, &mut |f| out.push(f));
        out
    }

    fn wire(f: &Frame) -> Vec<u8> {
        let mut buf = [0u8; MAX_FRAME];
        let n = f.encode(&mut buf);
        buf[..n].to_vec()
    }

    #[test]
    fn the_crc_check_value_and_the_spec_frames() {
        assert_eq!(crc8(b"123456789"), 0xF4);
        let cue = wire(&Message::cue(Cue::TurnLeft).frame(7));
        assert_eq!(&cue[..7], &[0xA5, 5, 0x01, 7, 2, 0x01, 255]);
        assert_eq!(cue[7], crc8(&cue[1..7]));
        assert_eq!(wire(&Message::Heartbeat.frame(8)).len(), 5);
        for m in [
            Message::cue(Cue::Arrived),
            Message::Heartbeat,
            Message::Ack { acked_seq: 200 },
            Message::Status {
                battery_pct: 80,
                flags: 2,
            },
        ] {
            let f = m.frame(3);
            assert_eq!(frames_of(&wire(&f)), [f]);
            assert_eq!(Message::of(&f), Ok(m));
        }
        let odd = Frame::new(0x7E, 1, &[]).expect("frame");
        assert_eq!(Message::of(&odd), Err(MessageError::UnknownType(0x7E)));
        let short = Frame::new(TYPE_CUE, 1, &[1]).expect("frame");
        assert!(matches!(
            Message::of(&short),
            Err(MessageError::PayloadLength {
                want: 3,
                got: 1,
                ..
            })
        ));
    }

    #[test]
    fn a_bad_len_and_a_false_start_are_skipped() {
        let good = wire(&Message::cue(Cue::StopScan).frame(1));
        // 0xA5 then LEN 200 (out of range), then the frame.
        let mut bytes = vec![0xA5, 200];
        bytes.extend(&good);
        assert_eq!(frames_of(&bytes).len(), 1);
        // A false start whose LEN swallows the real frame's start.
        let mut bytes = vec![0xA5, 6, 0x00];
        bytes.extend(&good);
        let got = frames_of(&bytes);
        assert_eq!(got, [Message::cue(Cue::StopScan).frame(1)]);
    }

    #[test]
    fn a_false_start_holds_a_frame_only_until_its_length_has_passed() {
        // Found by the property test: 0xA5, LEN 12, then a whole frame.
        let f = Frame::new(0, 0, &[]).expect("frame");
        let mut bytes = vec![0xA5, 12];
        bytes.extend(wire(&f));
        assert!(
            frames_of(&bytes).is_empty(),
            "the false frame is incomplete"
        );
        bytes.extend([0u8; 10]);
        assert_eq!(frames_of(&bytes), [f]);
    }

    fn any_message() -> impl Strategy<Value = Message> {
        prop_oneof![
            (0usize..5, any::<u8>(), any::<u8>()).prop_map(|(c, motors, intensity)| {
                Message::Cue {
                    cue: Cue::ALL[c],
                    motors,
                    intensity,
                }
            }),
            Just(Message::Heartbeat),
            any::<u8>().prop_map(|acked_seq| Message::Ack { acked_seq }),
            (any::<u8>(), any::<u8>())
                .prop_map(|(battery_pct, flags)| Message::Status { battery_pct, flags }),
        ]
    }

    fn any_frame() -> impl Strategy<Value = Frame> {
        (
            any::<u8>(),
            any::<u8>(),
            proptest::collection::vec(any::<u8>(), 0..=MAX_PAYLOAD),
        )
            .prop_map(|(k, s, p)| Frame::new(k, s, &p).expect("short payload"))
    }

    proptest! {
        #[test]
        fn frames_round_trip(frames in proptest::collection::vec(any_frame(), 1..8)) {
            let bytes: Vec<u8> = frames.iter().flat_map(wire).collect();
            prop_assert_eq!(frames_of(&bytes), frames);
        }

        #[test]
        fn any_single_corrupted_byte_of_a_message_is_rejected(
            m in any_message(), seq in any::<u8>(),
            at in any::<prop::sample::Index>(), flip in 1u8..=255,
        ) {
            let mut bytes = wire(&m.frame(seq));
            let k = at.index(bytes.len());
            bytes[k] ^= flip;
            // CRC-8 catches every single-byte error at a fixed length; a
            // corrupted LEN that happens to meet a matching CRC (1 in 256)
            // leaves a payload of the wrong length for its TYPE.
            let got = frames_of(&bytes);
            prop_assert!(
                got.iter().all(|g| Message::of(g).is_err()),
                "{:?} from {:?}", got, bytes
            );
        }

        #[test]
        fn any_single_corrupted_byte_but_len_of_any_frame_is_rejected(
            f in any_frame(), at in any::<prop::sample::Index>(), flip in 1u8..=255,
        ) {
            let mut bytes = wire(&f);
            // Any position but LEN's (index 1).
            let k = match at.index(bytes.len() - 1) {
                0 => 0,
                k => k + 1,
            };
            bytes[k] ^= flip;
            let got = frames_of(&bytes);
            prop_assert!(!got.contains(&f), "{:?} from {:?}", got, bytes);
            prop_assert!(
                got.iter().all(|g| !bytes.starts_with(&wire(g))),
                "{:?} from {:?}", got, bytes
            );
        }

        #[test]
        fn it_resynchronises_after_garbage(
            garbage in proptest::collection::vec(any::<u8>().prop_filter("no SYNC", |b| *b != SYNC), 0..64),
            f in any_frame(),
        ) {
            // Garbage without a false start (one with 0xA5 and a LEN is
            // the unit test above; its false frame passes its CRC 1 time
            // in 256 and then hides the next frame, which the driver's
            // resend covers).
            let mut bytes = garbage.clone();
            bytes.extend(wire(&f));
            let got = frames_of(&bytes);
            prop_assert_eq!(got, vec![f]);
        }
    }
}
