//! Shared machinery of the readers: a bounded line reader and the per-file state.

use std::io::{BufRead, ErrorKind};

use crate::report::{ReadReport, SkipReason};
use crate::{Error, Format, ReadOptions, Record};

/// Bytes of the file kept for format detection in error messages.
const HEAD_BYTES: usize = 4096;

/// Reads lines of at most `max` bytes into an internal buffer, never allocating more
/// than the limit whatever the input: `read_line` on untrusted input would.
#[derive(Debug)]
pub(crate) struct LineReader<R> {
    inner: R,
    buf: Vec<u8>,
    line_no: u64,
    max: usize,
    head: Vec<u8>,
    /// The line in the buffer was ended by the end of input, not by `\n`.
    unterminated: bool,
}

/// Result of one [`LineReader::next_line`].
pub(crate) enum Line {
    /// A line is in the buffer (without `\n` / `\r\n`).
    Got,
    /// End of input.
    Eof,
    /// The line exceeds the limit.
    TooLong,
}

impl<R: BufRead> LineReader<R> {
    pub(crate) fn new(inner: R, max: usize) -> Self {
        LineReader {
            inner,
            buf: Vec::new(),
            line_no: 0,
            max,
            head: Vec::new(),
            unterminated: false,
        }
    }

    /// 1-based number of the line in the buffer.
    pub(crate) fn line_no(&self) -> u64 {
        self.line_no
    }

    pub(crate) fn bytes(&self) -> &[u8] {
        &self.buf
    }

    /// Moves the line buffer out (to parse it while mutating the reader); give it back
    /// with [`LineReader::restore_buf`] before reading the next line.
    pub(crate) fn take_buf(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.buf)
    }

    pub(crate) fn restore_buf(&mut self, buf: Vec<u8>) {
        self.buf = buf;
    }

    /// First bytes of the input.
    pub(crate) fn head(&self) -> &[u8] {
        &self.head
    }

    /// Whether the last line read was ended by the end of input rather than a line
    /// break (a file cut off mid-line, or one whose writer left out the final `\n`);
    /// still so after the [`Line::Eof`] that follows it.
    pub(crate) fn unterminated(&self) -> bool {
        self.unterminated
    }

    pub(crate) fn next_line(&mut self) -> std::io::Result<Line> {
        self.buf.clear();
        let mut got_any = false;
        loop {
            let avail = match self.inner.fill_buf() {
                Ok(b) => b,
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(e) => return Err(e),
            };
            if avail.is_empty() {
                if !got_any {
                    return Ok(Line::Eof);
                }
                self.unterminated = true;
                break;
            }
            got_any = true;
            if self.head.len() < HEAD_BYTES {
                let n = (HEAD_BYTES - self.head.len()).min(avail.len());
                self.head.extend_from_slice(&avail[..n]);
            }
            match avail.iter().position(|&b| b == b'\n') {
                Some(i) => {
                    if self.buf.len() + i > self.max {
                        self.line_no += 1;
                        return Ok(Line::TooLong);
                    }
                    self.buf.extend_from_slice(&avail[..i]);
                    self.inner.consume(i + 1);
                    self.unterminated = false;
                    break;
                }
                None => {
                    let n = avail.len();
                    if self.buf.len() + n > self.max {
                        self.line_no += 1;
                        return Ok(Line::TooLong);
                    }
                    self.buf.extend_from_slice(avail);
                    self.inner.consume(n);
                }
            }
        }
        self.line_no += 1;
        if self.buf.last() == Some(&b'\r') {
            self.buf.pop();
        }
        if self.line_no == 1 && self.buf.starts_with(b"\xEF\xBB\xBF") {
            self.buf.drain(..3);
        }
        Ok(Line::Got)
    }
}

/// What every reader keeps: the lines, the options, the report, records waiting to be
/// delivered, and whether it has finished.
#[derive(Debug)]
pub(crate) struct Core<R> {
    pub lines: LineReader<R>,
    pub opts: ReadOptions,
    pub report: ReadReport,
    pub pending: std::collections::VecDeque<Record>,
    pub done: bool,
    /// Data lines read before the first record (for the wrong-format check).
    pub leading_bad: u64,
    pub delivered: u64,
    last_t: [f64; 6],
    /// Line number of the last line skipped (0: none).
    last_skipped_line: u64,
}

/// Result of reading one line through [`Core::read_line`].
pub(crate) enum Next {
    /// `core.text()` holds a valid UTF-8 line.
    Line,
    /// The line was skipped (invalid UTF-8); read the next.
    Skipped,
    /// End of input.
    Eof,
}

impl<R: BufRead> Core<R> {
    pub(crate) fn new(inner: R, format: Format, opts: ReadOptions) -> Self {
        let report = ReadReport::new(opts.path.clone(), format, opts.max_warnings);
        Core {
            lines: LineReader::new(inner, opts.max_line_bytes),
            report,
            opts,
            pending: std::collections::VecDeque::new(),
            done: false,
            leading_bad: 0,
            delivered: 0,
            last_t: [f64::NEG_INFINITY; 6],
            last_skipped_line: 0,
        }
    }

    /// Reads the next line; I/O failures and over-long lines are fatal.
    pub(crate) fn read_line(&mut self) -> Result<Next, Error> {
        match self.lines.next_line() {
            Ok(Line::Got) => {
                self.report.lines += 1;
                if std::str::from_utf8(self.lines.bytes()).is_ok() {
                    Ok(Next::Line)
                } else {
                    let detail = String::from_utf8_lossy(self.lines.bytes()).into_owned();
                    self.skip(SkipReason::InvalidUtf8, &detail);
                    Ok(Next::Skipped)
                }
            }
            Ok(Line::Eof) => Ok(Next::Eof),
            Ok(Line::TooLong) => Err(Error::LineTooLong {
                path: self.opts.path.clone(),
                line: self.lines.line_no(),
                limit: self.opts.max_line_bytes,
            }),
            Err(source) => Err(Error::Io {
                path: self.opts.path.clone(),
                source,
            }),
        }
    }

    /// Runs `f` on the current line (valid UTF-8 after [`Next::Line`], else empty)
    /// with mutable access to the reader, without copying the line.
    pub(crate) fn with_line<S, T>(
        state: &mut S,
        core: impl Fn(&mut S) -> &mut Self,
        f: impl FnOnce(&mut S, &str) -> T,
    ) -> T {
        let buf = core(state).lines.take_buf();
        let text = std::str::from_utf8(&buf).unwrap_or("");
        let out = f(state, text);
        core(state).lines.restore_buf(buf);
        out
    }

    pub(crate) fn skip(&mut self, reason: SkipReason, detail: &str) {
        let line = self.lines.line_no();
        self.last_skipped_line = line;
        self.report.skip(line, reason, detail);
    }

    /// At the end of input: a last line that was skipped and had no line break is
    /// noted as the file's cut-off end ([`ReadReport::cut_last_line`]).
    pub(crate) fn note_cut_last_line(&mut self) {
        let line = self.lines.line_no();
        if line > 0 && self.lines.unterminated() && self.last_skipped_line == line {
            self.report.cut_last_line = Some(line);
        }
    }

    /// Queues a record for delivery, counting it and noting time going backwards.
    pub(crate) fn emit(&mut self, r: Record) {
        let k = r.kind();
        let t = r.t_s();
        if t < self.last_t[k as usize] {
            self.report.time_backwards.add(k);
        }
        self.last_t[k as usize] = t;
        self.report.records.add(k);
        self.pending.push_back(r);
    }

    /// Checks a value triple; `false` (and a warning) when it holds NaN/inf and those
    /// are not allowed.
    pub(crate) fn finite_ok(&mut self, v: &[f64]) -> bool {
        if self.opts.allow_non_finite || v.iter().all(|x| x.is_finite()) {
            true
        } else {
            let detail = format!("{v:?}");
            self.skip(SkipReason::NonFinite, &detail);
            false
        }
    }

    /// Called after each data line: fails when the first many data lines of the file
    /// gave nothing (wrong format flag, binary garbage).
    pub(crate) fn check_leading(&mut self, produced: bool) -> Result<(), Error> {
        if produced || self.report.records.total() > 0 {
            self.leading_bad = 0;
            return Ok(());
        }
        self.leading_bad += 1;
        if self.leading_bad >= self.opts.max_leading_bad_lines {
            return Err(self.wrong_format(format!(
                "the first {} data lines hold no record",
                self.leading_bad
            )));
        }
        Ok(())
    }

    pub(crate) fn wrong_format(&self, reason: String) -> Error {
        let format = self.report.format;
        let detected = Format::detect(self.lines.head());
        Error::WrongFormat {
            path: self.opts.path.clone(),
            line: self.lines.line_no(),
            format,
            detected,
            reason,
            hint: crate::error::format_hint(format, detected),
        }
    }

    /// The error for a file read to its end without a sensor record, if that is the case.
    pub(crate) fn end_check(&self) -> Result<(), Error> {
        if self.report.records.sensor_total() > 0 {
            return Ok(());
        }
        let path = self.opts.path.clone();
        if self.report.lines == 0
            || (self.report.lines > 0 && self.lines.head().iter().all(|b| b.is_ascii_whitespace()))
        {
            return Err(Error::Empty { path });
        }
        let format = self.report.format;
        let detected = Format::detect(self.lines.head());
        Err(Error::NoSensorRecords {
            path,
            lines: self.report.lines,
            positions: self.report.records.get(crate::RecordKind::Waypoint)
                + self.report.records.get(crate::RecordKind::Truth),
            skipped: self.report.skipped(),
            hint: crate::error::format_hint(format, detected),
        })
    }

    /// Hands out the next queued record, or `None`.
    pub(crate) fn pop(&mut self) -> Option<Result<Record, Error>> {
        let r = self.pending.pop_front()?;
        self.delivered += 1;
        Some(Ok(r))
    }

    /// Ends the reader with an error.
    pub(crate) fn fail(&mut self, e: Error) -> Option<Result<Record, Error>> {
        self.done = true;
        self.pending.clear();
        Some(Err(e))
    }
}

/// Parses a float field (surrounding spaces allowed).
pub(crate) fn parse_f64(s: &str) -> Option<f64> {
    s.trim().parse::<f64>().ok()
}

/// Splits `s` at `sep` into `out`, returning the number of fields; fields beyond
/// `out.len()` are counted but not stored.
pub(crate) fn split_into<'a>(s: &'a str, sep: char, out: &mut [&'a str]) -> usize {
    let mut n = 0;
    for f in s.split(sep) {
        if n < out.len() {
            out[n] = f;
        }
        n += 1;
    }
    n
}

/// Three numbers from three fields.
pub(crate) fn parse3(f: &[&str]) -> Option<[f64; 3]> {
    Some([parse_f64(f[0])?, parse_f64(f[1])?, parse_f64(f[2])?])
}

/// What one line-based format adds to [`Core`]: how it treats a line. The header scan
/// ([`read_header`]), the line loop ([`step`]) and the record iterator ([`next_record`])
/// are shared by every reader.
pub(crate) trait LineFormat<R: BufRead> {
    /// First character of a header line: metadata (`#`, ILC and CSV) or comment (`%`,
    /// GSD).
    const HEADER_PREFIX: char;
    /// The shared reader state.
    fn core(&mut self) -> &mut Core<R>;
    /// Whether the header scan left a data line unread (set by [`read_header`], cleared
    /// by [`step`]).
    fn line_pending(&mut self) -> &mut bool;
    /// Takes what it needs from a line starting with [`Self::HEADER_PREFIX`].
    fn header_line(&mut self, text: &str);
    /// Parses a data line; returns whether it produced a record.
    fn data_line(&mut self, text: &str) -> bool;
    /// A blank line or a header line (handled by [`Self::header_line`]): `true`;
    /// otherwise `false`, the line untouched.
    fn blank_or_header(&mut self, text: &str) -> bool {
        if text.trim().is_empty() {
            true
        } else if text.starts_with(Self::HEADER_PREFIX) {
            self.header_line(text);
            true
        } else {
            false
        }
    }
    /// Handles one line of text after the header: `Some(produced)` for a data line
    /// (whether it yielded a record), `None` for a blank or header line. Default: header
    /// lines are read anywhere in the file (ILC `#\tendTime` at the end).
    fn handle_line(&mut self, text: &str) -> Option<bool> {
        if self.blank_or_header(text) {
            None
        } else {
            Some(self.data_line(text))
        }
    }
    /// Called once at the end of input, before the final checks.
    fn at_eof(&mut self) {}
}

/// Reads the blank and header lines at the top, up to the first data line, which is
/// left for [`step`]; at the end of input (no data line), the end-of-input checks.
pub(crate) fn read_header<R: BufRead, F: LineFormat<R>>(r: &mut F) -> Result<(), Error> {
    loop {
        match r.core().read_line()? {
            Next::Eof => return r.core().end_check(),
            Next::Skipped => continue,
            Next::Line => {}
        }
        let header = Core::with_line(r, |r: &mut F| r.core(), |r, text| r.blank_or_header(text));
        if !header {
            *r.line_pending() = true;
            return Ok(());
        }
    }
}

/// Reads and handles one line; `Ok(false)` at the end of input.
pub(crate) fn step<R: BufRead, F: LineFormat<R>>(r: &mut F) -> Result<bool, Error> {
    if !std::mem::take(r.line_pending()) {
        match r.core().read_line()? {
            Next::Eof => {
                r.core().note_cut_last_line();
                r.at_eof();
                return Ok(false);
            }
            Next::Skipped => {
                r.core().check_leading(false)?;
                return Ok(true);
            }
            Next::Line => {}
        }
    }
    let produced = Core::with_line(r, |r: &mut F| r.core(), |r, text| r.handle_line(text));
    if let Some(produced) = produced {
        r.core().check_leading(produced)?;
    }
    Ok(true)
}

/// The next record of a reader, for its `Iterator::next`.
pub(crate) fn next_record<R: BufRead, F: LineFormat<R>>(
    r: &mut F,
) -> Option<Result<Record, Error>> {
    loop {
        if let Some(rec) = r.core().pop() {
            return Some(rec);
        }
        if r.core().done {
            return None;
        }
        match step(r) {
            Ok(true) => {}
            Ok(false) => {
                r.core().done = true;
                if let Err(e) = r.core().end_check() {
                    return r.core().fail(e);
                }
                // Records resolved at the end of input (GSD landmarks).
                return r.core().pop();
            }
            Err(e) => return r.core().fail(e),
        }
    }
}
