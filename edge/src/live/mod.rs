//! The live wearable (issue 7): frames from a source at its real rate,
//! navigations asked for by the phone, cues to the vest, status and spoken
//! messages back to the phone.
//!
//! - [`engine`]: the [`Wearable`](engine::Wearable): one navigation at a
//!   time on a worker thread, its status and events.
//! - [`source`]: where frames come from ([`Source`](source::Source)): the
//!   simulator (a walker who follows the cues) or a recorded TUM sequence;
//!   a camera driver plugs in behind the same trait.
//! - [`catalogue`]: buildings and POIs from the servers, the offline cache,
//!   or a local building file.
//! - [`cues`]: real-time pacing and the vest between the pipeline and the
//!   user.
//! - [`speech`]: the words the phone speaks; [`status`]: the phone's view.
//! - [`phone`]: the local HTTP API (axum) and the accessible web page.
//!
//! Times are seconds of the source's clock (walk time for the simulator,
//! the recording's timestamps for TUM); positions metres in the building
//! frame.

pub mod catalogue;
pub mod cues;
pub mod engine;
pub mod phone;
pub mod source;
pub mod speech;
pub mod status;

/// A request the wearable refuses, with an HTTP status and words fit to
/// be read aloud.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct Refused {
    /// HTTP status (4xx, or 503 when the servers cannot be reached).
    pub status: u16,
    /// The message.
    pub message: String,
}

impl Refused {
    /// 400.
    pub fn bad(message: impl Into<String>) -> Refused {
        Refused {
            status: 400,
            message: message.into(),
        }
    }
    /// 404.
    pub fn not_found(message: impl Into<String>) -> Refused {
        Refused {
            status: 404,
            message: message.into(),
        }
    }
    /// 409.
    pub fn conflict(message: impl Into<String>) -> Refused {
        Refused {
            status: 409,
            message: message.into(),
        }
    }
    /// 422.
    pub fn unprocessable(message: impl Into<String>) -> Refused {
        Refused {
            status: 422,
            message: message.into(),
        }
    }
    /// 503.
    pub fn unavailable(message: impl Into<String>) -> Refused {
        Refused {
            status: 503,
            message: message.into(),
        }
    }
}
