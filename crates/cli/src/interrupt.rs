//! SIGINT and SIGTERM during a run: the signal is noted (through `signal-hook`'s flags, which
//! are async-signal-safe), and the run checks for it between batches of simulation steps, every
//! few thousand CSV rows and between plots. It then removes its temporary output folder and
//! its lock ([`crate::rundir::RunDir`]) and exits with 128 + the signal's number: **130** for
//! SIGINT (Ctrl-C), **143** for SIGTERM.
//!
//! A second signal of the same kind while the first is being handled ends the process at once
//! with the same code; what it leaves behind (a `.<name>.tmp-<pid>` folder beside the output
//! folder) is removed by the next run into that folder.

use std::io;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use signal_hook::consts::{SIGINT, SIGTERM};

/// The signals a run stops on, with the exit code of each.
const SIGNALS: [(i32, u8, &str); 2] = [(SIGINT, 130, "SIGINT"), (SIGTERM, 143, "SIGTERM")];

/// Which signals arrived since [`Interrupt::install`].
#[derive(Debug)]
pub struct Interrupt {
    flags: [Arc<AtomicBool>; 2],
}

/// A signal that stopped a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Signal {
    /// The exit code the run ends with (130 or 143).
    pub exit_code: u8,
    /// `SIGINT` or `SIGTERM`.
    pub name: &'static str,
}

impl Interrupt {
    /// Installs the handlers of SIGINT and SIGTERM for the rest of the process.
    ///
    /// # Errors
    ///
    /// The operating system's, if a handler cannot be registered.
    pub fn install() -> io::Result<Self> {
        let flags = [
            Arc::new(AtomicBool::new(false)),
            Arc::new(AtomicBool::new(false)),
        ];
        for ((signal, code, _), flag) in SIGNALS.iter().zip(&flags) {
            // Registered first, so it sees the flag before this signal sets it: only a second
            // signal exits at once.
            signal_hook::flag::register_conditional_shutdown(
                *signal,
                i32::from(*code),
                Arc::clone(flag),
            )?;
            signal_hook::flag::register(*signal, Arc::clone(flag))?;
        }
        Ok(Self { flags })
    }

    /// The first signal (SIGINT before SIGTERM) that arrived, if any. Cheap: two atomic loads.
    pub fn pending(&self) -> Option<Signal> {
        SIGNALS
            .iter()
            .zip(&self.flags)
            .find(|(_, flag)| flag.load(Ordering::Relaxed))
            .map(|(&(_, exit_code, name), _)| Signal { exit_code, name })
    }

    /// `Err` of kind [`io::ErrorKind::Interrupted`] if a signal arrived: for writers to stop.
    ///
    /// # Errors
    ///
    /// When a signal is pending.
    pub fn check(&self) -> io::Result<()> {
        match self.pending() {
            Some(s) => Err(io::Error::new(
                io::ErrorKind::Interrupted,
                format!("interrupted by {}", s.name),
            )),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_signal_is_pending_after_install() {
        let interrupt = Interrupt::install().expect("install");
        assert_eq!(interrupt.pending(), None);
        assert!(interrupt.check().is_ok());
        interrupt.flags[1].store(true, Ordering::Relaxed);
        assert_eq!(
            interrupt.pending(),
            Some(Signal {
                exit_code: 143,
                name: "SIGTERM"
            })
        );
        let err = interrupt.check().expect_err("pending");
        assert_eq!(err.kind(), io::ErrorKind::Interrupted);
        assert!(err.to_string().contains("SIGTERM"));
    }
}
