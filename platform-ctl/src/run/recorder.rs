//! A byte sink the control loop writes to without ever waiting on the file, pipe or socket
//! behind it (docs/architecture.md, "Recorders off the loop").
//!
//! The loop copies its bytes into a buffer reserved up front and returns; a thread of its own
//! moves them to the real sink, where a slow disk or a paused pipe reader may block it as long
//! as it likes. A buffer that fills up means the sink has been blocked for longer than the
//! buffer holds: the write that finds it full fails, naming the sink, and the loop's safety
//! rules stop the run. Nothing is dropped without an error saying so.

use std::collections::VecDeque;
use std::io;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread;
use std::time::{Duration, Instant};

/// Most bytes the writer thread takes out of the buffer at a time.
const CHUNK: usize = 64 * 1024;

/// Bytes reserved per telemetry row: 40 fields in Rust's shortest float form stay below it.
pub const ROW_BYTES: usize = 1024;

/// Seconds of rows the telemetry buffer holds while its sink is blocked.
pub const BUFFERED_S: f64 = 10.0;

/// Longest [`OffLoopWriter::flush`] waits for the sink to take what is buffered.
pub const FLUSH_WAIT: Duration = Duration::from_secs(5);

/// The buffer a recorder needs for [`BUFFERED_S`] of rows at `rate_hz`, bytes.
pub fn buffer_for_rate(rate_hz: f64) -> usize {
    let rows = (rate_hz.max(1.0) * BUFFERED_S).ceil();
    // Rates are bounded by the config; the cap only keeps a wild one from asking for more
    // memory than any run needs.
    (rows.min(1e6) as usize).max(1) * ROW_BYTES
}

#[derive(Debug, Default)]
struct State {
    buffer: VecDeque<u8>,
    /// Bytes the writer thread has taken and not yet written.
    in_flight: usize,
    /// The sink's first failure; every later write reports it.
    failed: Option<(io::ErrorKind, String)>,
    /// Flushes asked for, and done by the writer thread.
    flushes_asked: u64,
    flushes_done: u64,
    closing: bool,
}

#[derive(Debug, Default)]
struct Shared {
    state: Mutex<State>,
    /// Bytes to write, a flush to do, or the end.
    work: Condvar,
    /// A flush done, or the sink failed.
    done: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        // A panic on the writer thread cannot leave the state half-changed: every change is
        // one assignment. Poisoning is therefore no reason to stop recording.
        self.state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

/// An `io::Write` whose writes copy into a bounded buffer and return at once; a thread of its
/// own writes the buffer to the real sink.
#[derive(Debug)]
pub struct OffLoopWriter {
    shared: Arc<Shared>,
    name: String,
    capacity: usize,
    flush_wait: Duration,
}

impl OffLoopWriter {
    /// Starts the writer thread for `sink`, named `name` in errors, with a buffer of
    /// `capacity` bytes reserved now (the loop's writes never allocate).
    pub fn spawn<W: io::Write + Send + 'static>(
        name: impl Into<String>,
        sink: W,
        capacity: usize,
    ) -> io::Result<Self> {
        let capacity = capacity.max(1);
        let shared = Arc::new(Shared {
            state: Mutex::new(State {
                buffer: VecDeque::with_capacity(capacity),
                ..State::default()
            }),
            ..Shared::default()
        });
        let name = name.into();
        let for_thread = Arc::clone(&shared);
        thread::Builder::new()
            .name("recorder".to_owned())
            .spawn(move || write_out(&for_thread, sink))?;
        Ok(Self {
            shared,
            name,
            capacity,
            flush_wait: FLUSH_WAIT,
        })
    }

    /// The same writer, its [`io::Write::flush`] waiting at most `wait` instead of
    /// [`FLUSH_WAIT`].
    pub fn with_flush_wait(mut self, wait: Duration) -> Self {
        self.flush_wait = wait;
        self
    }

    /// The sink's name, as errors give it.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Bytes the buffer holds at most.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    fn failure(&self, state: &State) -> Option<io::Error> {
        state
            .failed
            .as_ref()
            .map(|(kind, text)| io::Error::new(*kind, format!("{}: {text}", self.name)))
    }
}

impl io::Write for OffLoopWriter {
    fn write(&mut self, bytes: &[u8]) -> io::Result<usize> {
        let mut state = self.shared.lock();
        if let Some(e) = self.failure(&state) {
            return Err(e);
        }
        let held = state.buffer.len();
        if held + bytes.len() > self.capacity {
            return Err(io::Error::new(
                io::ErrorKind::WouldBlock,
                format!(
                    "{} is blocked: its buffer of {} bytes is full ({} bytes not yet taken)",
                    self.name,
                    self.capacity,
                    held + state.in_flight
                ),
            ));
        }
        // Within the capacity reserved at the start: no allocation.
        state.buffer.extend(bytes);
        drop(state);
        self.shared.work.notify_one();
        Ok(bytes.len())
    }

    /// Waits, at most [`FLUSH_WAIT`] (or [`OffLoopWriter::with_flush_wait`]'s), until the sink has taken and flushed every byte written
    /// so far; a sink still blocked then is an error saying how many bytes it has not taken.
    /// Called after the loop, never in it.
    fn flush(&mut self) -> io::Result<()> {
        let mut state = self.shared.lock();
        state.flushes_asked += 1;
        let ticket = state.flushes_asked;
        self.shared.work.notify_one();
        let until = Instant::now() + self.flush_wait;
        loop {
            if let Some(e) = self.failure(&state) {
                return Err(e);
            }
            if state.flushes_done >= ticket {
                return Ok(());
            }
            let left = until.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(io::Error::new(
                    io::ErrorKind::TimedOut,
                    format!(
                        "{} is still blocked after {:.1} s: {} bytes not written",
                        self.name,
                        self.flush_wait.as_secs_f64(),
                        state.buffer.len() + state.in_flight
                    ),
                ));
            }
            state = self
                .shared
                .done
                .wait_timeout(state, left)
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .0;
        }
    }
}

impl Drop for OffLoopWriter {
    fn drop(&mut self) {
        // The thread writes what is left and ends; a sink blocked for good keeps it, and
        // the process ends it on exit.
        self.shared.lock().closing = true;
        self.shared.work.notify_one();
    }
}

/// The writer thread: moves the buffer to `sink` until the writer is dropped and the buffer
/// is empty, or the sink fails.
fn write_out<W: io::Write>(shared: &Shared, mut sink: W) {
    let mut chunk = Vec::with_capacity(CHUNK);
    loop {
        let mut state = shared.lock();
        while state.buffer.is_empty() && state.flushes_done == state.flushes_asked && !state.closing
        {
            state = shared
                .work
                .wait(state)
                .unwrap_or_else(std::sync::PoisonError::into_inner);
        }
        if state.buffer.is_empty() && state.closing {
            // Best effort: nobody waits for this flush.
            let _ = sink.flush();
            return;
        }
        let n = state.buffer.len().min(CHUNK);
        chunk.clear();
        chunk.extend(state.buffer.drain(..n));
        state.in_flight = n;
        // A flush asked before these bytes were taken covers them once they are written and
        // nothing more is buffered.
        let flush_ticket = state.flushes_asked;
        let flush_asked = flush_ticket > state.flushes_done;
        drop(state);

        let result = sink.write_all(&chunk).and_then(|()| {
            let empty = shared.lock().buffer.is_empty();
            if empty && flush_asked {
                sink.flush()
            } else {
                Ok(())
            }
        });
        let mut state = shared.lock();
        state.in_flight = 0;
        match result {
            Ok(()) => {
                if state.buffer.is_empty() {
                    state.flushes_done = state.flushes_done.max(flush_ticket);
                }
            }
            Err(e) => {
                state.failed = Some((e.kind(), e.to_string()));
                drop(state);
                shared.done.notify_all();
                return;
            }
        }
        drop(state);
        shared.done.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write as _;
    use std::sync::mpsc;

    /// A sink that holds every write until the test lets it go, and keeps what it got.
    struct GatedSink {
        gate: mpsc::Receiver<()>,
        got: Arc<Mutex<Vec<u8>>>,
    }

    impl io::Write for GatedSink {
        fn write(&mut self, bytes: &[u8]) -> io::Result<usize> {
            self.gate
                .recv()
                .map_err(|_| io::Error::new(io::ErrorKind::BrokenPipe, "gate closed"))?;
            self.got.lock().unwrap().extend_from_slice(bytes);
            Ok(bytes.len())
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    fn gated(capacity: usize) -> (OffLoopWriter, mpsc::Sender<()>, Arc<Mutex<Vec<u8>>>) {
        let (open, gate) = mpsc::channel();
        let got = Arc::new(Mutex::new(Vec::new()));
        let sink = GatedSink {
            gate,
            got: Arc::clone(&got),
        };
        (
            OffLoopWriter::spawn("test sink", sink, capacity).unwrap(),
            open,
            got,
        )
    }

    #[test]
    fn writes_return_while_the_sink_is_blocked_and_all_arrive_once_it_takes_them() {
        let (mut w, open, got) = gated(1000);
        for k in 0..10u8 {
            w.write_all(&[k; 50]).unwrap();
        }
        assert!(
            got.lock().unwrap().is_empty(),
            "the sink has taken nothing yet"
        );
        for _ in 0..100 {
            let _ = open.send(());
        }
        w.flush().unwrap();
        let want: Vec<u8> = (0..10u8).flat_map(|k| [k; 50]).collect();
        assert_eq!(*got.lock().unwrap(), want);
    }

    #[test]
    fn a_full_buffer_fails_the_write_naming_the_sink_and_keeps_what_it_held() {
        let (mut w, open, got) = gated(100);
        w.write_all(&[1; 60]).unwrap();
        // The thread may have taken the first 60 into flight; either way 60 + 60 > 100 is
        // more than the buffer and the flight together can have made room for.
        let mut full = None;
        for _ in 0..3 {
            if let Err(e) = w.write(&[2; 60]) {
                full = Some(e);
                break;
            }
        }
        let e = full.expect("a write finds the buffer full");
        assert_eq!(e.kind(), io::ErrorKind::WouldBlock);
        assert!(e.to_string().contains("test sink is blocked"), "{e}");
        for _ in 0..10 {
            let _ = open.send(());
        }
        w.flush().unwrap();
        let got = got.lock().unwrap();
        assert_eq!(&got[..60], &[1; 60][..], "what was accepted arrived");
    }

    #[test]
    fn a_flush_on_a_sink_blocked_for_good_gives_up_saying_what_it_holds() {
        let (w, _open, _got) = gated(1000);
        let wait = Duration::from_millis(100);
        let mut w = w.with_flush_wait(wait);
        w.write_all(&[7; 30]).unwrap();
        let t = Instant::now();
        let e = w.flush().unwrap_err();
        assert!(t.elapsed() >= wait, "it waited its bound");
        assert_eq!(e.kind(), io::ErrorKind::TimedOut);
        assert!(e.to_string().contains("30 bytes not written"), "{e}");
    }

    #[test]
    fn a_failing_sink_fails_every_later_write() {
        let (mut w, open, _got) = gated(1000);
        drop(open);
        w.write_all(b"row\n").unwrap();
        let e = w.flush().unwrap_err();
        assert!(e.to_string().contains("test sink: gate closed"), "{e}");
        let again = w.write(b"row\n").unwrap_err();
        assert_eq!(again.kind(), io::ErrorKind::BrokenPipe);
    }

    #[test]
    fn the_buffer_holds_ten_seconds_of_rows() {
        assert_eq!(buffer_for_rate(100.0), 1000 * ROW_BYTES);
        assert_eq!(buffer_for_rate(0.0), 10 * ROW_BYTES);
        assert!(buffer_for_rate(f64::INFINITY) <= 1_000_000 * ROW_BYTES);
    }
}
