//! Lines: one JSON frame per line in (stdin, a pipe), one JSON line per frame out.

use std::io::{BufRead, ErrorKind, Read, Write};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TryRecvError, sync_channel};
use std::time::{Duration, Instant};

use crate::json::{OutputEncoder, decode_frame, encode_frame};
use crate::message::{DecodeError, MarkerNames, Message};
use crate::replay::{MocapSender, Outgoing};
use crate::transport::{Published, Receipt, Sink, Source, TransportError};

/// The longest line taken (longer ones are malformed).
const MAX_LINE: usize = 1 << 20;

enum Line {
    Text(Vec<u8>, Instant),
    TooLong(usize, Instant),
    End,
    Failed(std::io::Error),
}

/// Reads JSON frames, one per line, from a reader (stdin) on a thread of its own.
pub struct LineSource {
    lines: Receiver<Line>,
    recycle: SyncSender<Vec<u8>>,
    names: MarkerNames,
    what: String,
    ended: bool,
}

impl LineSource {
    /// Frames from standard input.
    #[must_use]
    pub fn stdin(names: MarkerNames) -> LineSource {
        LineSource::new(std::io::BufReader::new(std::io::stdin()), names, "stdin")
    }

    /// Frames from any reader (`what` names it in messages).
    pub fn new<R: BufRead + Send + 'static>(
        reader: R,
        names: MarkerNames,
        what: &str,
    ) -> LineSource {
        let (tx, rx) = sync_channel::<Line>(4096);
        let (recycle, spare) = sync_channel::<Vec<u8>>(4096);
        std::thread::Builder::new()
            .name("fastrod-lines".into())
            .spawn(move || read_lines(reader, &tx, &spare))
            .expect("a thread for the input");
        LineSource {
            lines: rx,
            recycle,
            names,
            what: what.to_string(),
            ended: false,
        }
    }
}

fn read_lines<R: BufRead>(mut reader: R, tx: &SyncSender<Line>, spare: &Receiver<Vec<u8>>) {
    loop {
        let mut buf = spare.try_recv().unwrap_or_default();
        buf.clear();
        let mut limited = reader.by_ref().take(MAX_LINE as u64 + 1);
        let line = match limited.read_until(b'\n', &mut buf) {
            Ok(0) => Line::End,
            Ok(n) if n > MAX_LINE && buf.last() != Some(&b'\n') => {
                // skip the rest of the long line
                let mut rest = Vec::new();
                let more = reader.read_until(b'\n', &mut rest).unwrap_or(0);
                Line::TooLong(n + more, Instant::now())
            }
            Ok(_) => Line::Text(buf, Instant::now()),
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(e) => Line::Failed(e),
        };
        let last = matches!(line, Line::End | Line::Failed(_));
        if tx.send(line).is_err() || last {
            return;
        }
    }
}

impl Source for LineSource {
    fn receive(
        &mut self,
        timeout: Duration,
        into: &mut Message,
    ) -> Result<Receipt, TransportError> {
        if self.ended {
            return Ok(Receipt::Closed);
        }
        let line = if timeout.is_zero() {
            match self.lines.try_recv() {
                Ok(l) => l,
                Err(TryRecvError::Empty) => return Ok(Receipt::Timeout),
                Err(TryRecvError::Disconnected) => Line::End,
            }
        } else {
            match self.lines.recv_timeout(timeout) {
                Ok(l) => l,
                Err(RecvTimeoutError::Timeout) => return Ok(Receipt::Timeout),
                Err(RecvTimeoutError::Disconnected) => Line::End,
            }
        };
        match line {
            Line::Text(bytes, at) => {
                let r = if bytes.iter().all(u8::is_ascii_whitespace) {
                    // blank lines are no frames
                    Ok(Receipt::Timeout)
                } else {
                    match decode_frame(&bytes, &self.names, into) {
                        Ok(()) => Ok(Receipt::Message(at)),
                        Err(e) => Ok(Receipt::Malformed(at, e)),
                    }
                };
                let _ = self.recycle.try_send(bytes);
                r
            }
            Line::TooLong(n, at) => {
                into.clear();
                Ok(Receipt::Malformed(
                    at,
                    DecodeError::TooLarge {
                        got: n,
                        limit: MAX_LINE,
                    },
                ))
            }
            Line::End => {
                self.ended = true;
                Ok(Receipt::Closed)
            }
            Line::Failed(source) => {
                self.ended = true;
                Err(TransportError::Io {
                    what: format!("reading {}", self.what),
                    source,
                })
            }
        }
    }

    fn describe(&self) -> String {
        self.what.clone()
    }
}

/// Writes each reconstructed frame as one JSON line (stdout, a file, a pipe).
pub struct JsonLineSink<W: Write> {
    out: W,
    encoder: OutputEncoder,
    what: String,
}

impl JsonLineSink<std::io::Stdout> {
    /// Lines to standard output.
    #[must_use]
    pub fn stdout() -> JsonLineSink<std::io::Stdout> {
        JsonLineSink::new(std::io::stdout(), "stdout")
    }
}

impl<W: Write> JsonLineSink<W> {
    /// Lines to `out` (`what` names it in messages).
    pub fn new(out: W, what: &str) -> JsonLineSink<W> {
        JsonLineSink {
            out,
            encoder: OutputEncoder::default(),
            what: what.to_string(),
        }
    }
}

impl<W: Write> Sink for JsonLineSink<W> {
    fn publish(&mut self, frame: &Published<'_>) -> Result<(), TransportError> {
        let bytes = self.encoder.encode_line(frame);
        let r = self.out.write_all(bytes).and_then(|()| self.out.flush());
        match r {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == ErrorKind::BrokenPipe => {
                Err(TransportError::Closed(self.what.clone()))
            }
            Err(source) => Err(TransportError::Io {
                what: format!("writing to {}", self.what),
                source,
            }),
        }
    }

    fn describe(&self) -> String {
        self.what.clone()
    }
}

/// Writes frames of marker poses as JSON lines (the replay's stdout side).
pub struct JsonLineSender<W: Write> {
    out: W,
    names: MarkerNames,
    buffer: Vec<u8>,
    what: String,
}

impl<W: Write> JsonLineSender<W> {
    /// Lines to `out` for markers named `names` (`what` names it in messages).
    pub fn new(out: W, names: MarkerNames, what: &str) -> JsonLineSender<W> {
        JsonLineSender {
            out,
            names,
            buffer: Vec::with_capacity(1024),
            what: what.to_string(),
        }
    }
}

impl<W: Write> MocapSender for JsonLineSender<W> {
    fn per_marker(&self) -> bool {
        false
    }

    fn send(&mut self, m: &Outgoing<'_>) -> Result<(), TransportError> {
        encode_frame(
            Some(m.frame),
            m.time,
            &self.names,
            m.poses,
            m.omit,
            &mut self.buffer,
        );
        self.buffer.push(b'\n');
        match self
            .out
            .write_all(&self.buffer)
            .and_then(|()| self.out.flush())
        {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == ErrorKind::BrokenPipe => {
                Err(TransportError::Closed(self.what.clone()))
            }
            Err(source) => Err(TransportError::Io {
                what: format!("writing to {}", self.what),
                source,
            }),
        }
    }
}
