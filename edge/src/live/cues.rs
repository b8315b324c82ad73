//! Between the pipeline and the user: cues go out in real time (the
//! source's clock mapped to the wall clock, optionally faster), through the
//! vest when there is one. While the vest is not connected the user is
//! taken to feel Stop & Scan (the vest's own link-lost pattern), never the
//! cue the pipeline gave.

use std::sync::Arc;
use std::time::{Duration, Instant};

use wayfinder_api::Cue;

use crate::sim::closed_loop::CueOutput;
use crate::vest::link::{Vest, VestState};

/// Real-time cue delivery, optionally through a vest.
pub struct LiveCues {
    vest: Option<Arc<Vest>>,
    /// Source seconds per wall-clock second (1: real time).
    speed: f64,
    origin: Option<(Instant, f64)>,
    /// Cues withheld (Stop & Scan felt instead) because the vest was not
    /// connected.
    pub withheld: usize,
}

impl LiveCues {
    /// Cues through `vest` (if any) at `speed` times real time.
    pub fn new(vest: Option<Arc<Vest>>, speed: f64) -> LiveCues {
        LiveCues {
            vest,
            speed: speed.max(1e-3),
            origin: None,
            withheld: 0,
        }
    }

    /// The vest.
    pub fn vest(&self) -> Option<&Vest> {
        self.vest.as_deref()
    }

    /// Sleeps until source time `t_s` is due on the wall clock.
    pub fn pace(&mut self, t_s: f64) {
        let (start, t0) = *self.origin.get_or_insert((Instant::now(), t_s));
        let due = start + Duration::from_secs_f64(((t_s - t0) / self.speed).max(0.0));
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
}

impl CueOutput for LiveCues {
    fn deliver(&mut self, t_s: f64, cue: Cue) -> Cue {
        self.pace(t_s);
        match &self.vest {
            None => cue,
            Some(vest) => {
                vest.set_cue(cue);
                if vest.state() == VestState::Connected {
                    cue
                } else {
                    self.withheld += 1;
                    Cue::StopScan
                }
            }
        }
    }
}
