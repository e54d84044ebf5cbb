//! What the adapter's trial loop reads and writes, behind one interface: the live UDP sockets,
//! the same with every datagram recorded, or a recording replayed as the controller.
//!
//! # Recording format (`.egmrec`, version 1)
//! The 8 bytes `ILCEGMR1`, then records, each `kind: u8, time: u64 LE (ns since the recording
//! started), length: u32 LE, payload`:
//!
//! | kind | payload |
//! |---|---|
//! | `H` | JSON: `{"format": 1, "config": EgmConfig, "motor_reference": Signals or null, "seqno": u32}` |
//! | `T` | JSON: the `TrialCommand` of the trial that starts |
//! | `R` | a controller datagram read: `how: u8` (0 waited, 1 already queued, 2 drained as stale), the sender (below), the datagram |
//! | `O` | a read that found nothing: `how: u8` (0 waited until the deadline, 1 nothing queued, 2 drain done, 3 sensor queue empty) |
//! | `S` | a reply sent: the receiver (below), the datagram |
//! | `E` | an external sensor datagram read |
//!
//! An address is `4, ip[4], port: u16 LE` or `6, ip[16], port: u16 LE`. A recording cut short
//! (a crash) ends at its last whole record and replays up to there.
//!
//! A replay returns the recorded datagrams in the order the adapter read them, with their
//! receive times, and compares every reply the adapter makes with the recorded one: the same
//! adapter makes the same decisions (replies, aborts, link statistics), bit for bit.

use ilc_core::TrialCommand;
use std::fs::File;
use std::io::{self, BufWriter, ErrorKind, Write};
use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The recording's first bytes.
pub const MAGIC: &[u8; 8] = b"ILCEGMR1";

/// How a datagram was read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum How {
    /// Waited for it (up to a deadline).
    Wait = 0,
    /// Already queued (checked without waiting).
    Queued = 1,
    /// Discarded as stale before a trial.
    Drain = 2,
    /// The sensor stream.
    Sensor = 3,
}

impl How {
    fn from_u8(b: u8) -> Option<Self> {
        [Self::Wait, Self::Queued, Self::Drain, Self::Sensor]
            .into_iter()
            .find(|h| *h as u8 == b)
    }
}

/// A datagram read into the caller's buffer.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Incoming {
    pub len: usize,
    pub at: Duration,
    pub from: SocketAddr,
}

/// Where the trial loop's datagrams come from and go to.
pub(crate) trait Transport: Send {
    /// Time since the link's epoch.
    fn now(&mut self) -> Duration;
    /// The next controller datagram, read `how` (waiting until `deadline`, or only if queued).
    fn recv(&mut self, buf: &mut [u8], how: How, deadline: Duration) -> io::Result<Option<Incoming>>;
    /// Sends a reply; returns when it left.
    fn send(&mut self, to: SocketAddr, bytes: &[u8]) -> io::Result<Duration>;
    /// The next queued sensor datagram.
    fn sensor(&mut self, buf: &mut [u8]) -> io::Result<Option<usize>>;
    /// A trial starts (recorded as its command, JSON).
    fn begin_trial(&mut self, command: &TrialCommand) -> io::Result<()>;
    /// The trial is over: persist what was recorded.
    fn end_trial(&mut self) -> io::Result<()>;
    /// Waits (nothing to wait for in a replay).
    fn sleep(&mut self, d: Duration);
    /// The EGM socket's address (none in a replay).
    fn local_addr(&self) -> Option<SocketAddr> {
        None
    }
    /// The sensor socket's address, if any.
    fn sensor_addr(&self) -> Option<SocketAddr> {
        None
    }
    /// The replay behind this transport, if it is one.
    fn as_replay(&mut self) -> Option<&mut Replay> {
        None
    }
}

/// The live sockets.
pub(crate) struct Udp {
    pub egm: UdpSocket,
    pub sensor: Option<UdpSocket>,
    epoch: Instant,
}

impl Udp {
    pub fn new(egm: UdpSocket, sensor: Option<UdpSocket>) -> io::Result<Self> {
        if let Some(s) = &sensor {
            s.set_nonblocking(true)?;
        }
        Ok(Self {
            egm,
            sensor,
            epoch: Instant::now(),
        })
    }
}

impl Transport for Udp {
    fn now(&mut self) -> Duration {
        self.epoch.elapsed()
    }

    fn recv(&mut self, buf: &mut [u8], how: How, deadline: Duration) -> io::Result<Option<Incoming>> {
        let queued_only = how != How::Wait;
        loop {
            if queued_only {
                self.egm.set_nonblocking(true)?;
            } else {
                let now = self.epoch.elapsed();
                if now >= deadline {
                    return Ok(None);
                }
                // A zero timeout means "block forever" to std: keep at least a microsecond.
                self.egm
                    .set_read_timeout(Some(deadline.saturating_sub(now).max(Duration::from_micros(1))))?;
            }
            let r = self.egm.recv_from(buf);
            if queued_only {
                self.egm.set_nonblocking(false)?;
            }
            match r {
                Ok((len, from)) => {
                    return Ok(Some(Incoming {
                        len,
                        at: self.epoch.elapsed(),
                        from,
                    }));
                }
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => return Ok(None),
                // A previous reply's ICMP "port unreachable" surfaces here on some systems.
                Err(e) if e.kind() == ErrorKind::ConnectionRefused => continue,
                Err(e) => return Err(e),
            }
        }
    }

    fn send(&mut self, to: SocketAddr, bytes: &[u8]) -> io::Result<Duration> {
        self.egm.send_to(bytes, to)?;
        Ok(self.epoch.elapsed())
    }

    fn sensor(&mut self, buf: &mut [u8]) -> io::Result<Option<usize>> {
        let Some(s) = &self.sensor else { return Ok(None) };
        loop {
            match s.recv_from(buf) {
                Ok((len, _)) => return Ok(Some(len)),
                Err(e) if e.kind() == ErrorKind::WouldBlock => return Ok(None),
                Err(e) if e.kind() == ErrorKind::ConnectionRefused => continue,
                Err(e) => return Err(e),
            }
        }
    }

    fn begin_trial(&mut self, _: &TrialCommand) -> io::Result<()> {
        Ok(())
    }

    fn end_trial(&mut self) -> io::Result<()> {
        Ok(())
    }

    fn sleep(&mut self, d: Duration) {
        std::thread::sleep(d);
    }

    fn local_addr(&self) -> Option<SocketAddr> {
        self.egm.local_addr().ok()
    }

    fn sensor_addr(&self) -> Option<SocketAddr> {
        self.sensor.as_ref().and_then(|s| s.local_addr().ok())
    }
}

fn put_addr(out: &mut impl Write, a: SocketAddr) -> io::Result<()> {
    match a.ip() {
        IpAddr::V4(ip) => {
            out.write_all(&[4])?;
            out.write_all(&ip.octets())?;
        }
        IpAddr::V6(ip) => {
            out.write_all(&[6])?;
            out.write_all(&ip.octets())?;
        }
    }
    out.write_all(&a.port().to_le_bytes())
}

fn addr_len(a: SocketAddr) -> usize {
    if a.is_ipv4() { 1 + 4 + 2 } else { 1 + 16 + 2 }
}

/// Any transport, with every datagram written to a recording.
pub(crate) struct Recorder {
    inner: Box<dyn Transport>,
    out: BufWriter<File>,
    path: PathBuf,
    /// The first write error: reported when the trial ends, never mid-motion.
    failed: Option<io::Error>,
}

impl Recorder {
    /// Starts a new recording at `path` (never overwrites a file) with its header.
    pub fn create(inner: Box<dyn Transport>, path: &Path, header_json: &[u8]) -> io::Result<Self> {
        let file = File::options().write(true).create_new(true).open(path)?;
        let mut r = Self {
            inner,
            out: BufWriter::with_capacity(1 << 16, file),
            path: path.to_path_buf(),
            failed: None,
        };
        r.out.write_all(MAGIC)?;
        let t = r.inner.now();
        r.record(b'H', t, header_json.len(), |w| w.write_all(header_json));
        r.out.flush()?;
        Ok(r)
    }

    fn record(&mut self, kind: u8, t: Duration, len: usize, body: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>) {
        if self.failed.is_some() {
            return;
        }
        let ns = u64::try_from(t.as_nanos()).unwrap_or(u64::MAX);
        let r = (|| {
            self.out.write_all(&[kind])?;
            self.out.write_all(&ns.to_le_bytes())?;
            self.out.write_all(&(len as u32).to_le_bytes())?;
            body(&mut self.out)
        })();
        if let Err(e) = r {
            self.failed = Some(e);
        }
    }
}

impl Transport for Recorder {
    fn now(&mut self) -> Duration {
        self.inner.now()
    }

    fn recv(&mut self, buf: &mut [u8], how: How, deadline: Duration) -> io::Result<Option<Incoming>> {
        let got = self.inner.recv(buf, how, deadline)?;
        match got {
            Some(m) => self.record(b'R', m.at, 1 + addr_len(m.from) + m.len, |w| {
                w.write_all(&[how as u8])?;
                put_addr(w, m.from)?;
                w.write_all(&buf[..m.len])
            }),
            None => {
                let t = self.inner.now();
                self.record(b'O', t, 1, |w| w.write_all(&[how as u8]));
            }
        }
        Ok(got)
    }

    fn send(&mut self, to: SocketAddr, bytes: &[u8]) -> io::Result<Duration> {
        let t = self.inner.send(to, bytes)?;
        self.record(b'S', t, addr_len(to) + bytes.len(), |w| {
            put_addr(w, to)?;
            w.write_all(bytes)
        });
        Ok(t)
    }

    fn sensor(&mut self, buf: &mut [u8]) -> io::Result<Option<usize>> {
        let got = self.inner.sensor(buf)?;
        let t = self.inner.now();
        match got {
            Some(len) => self.record(b'E', t, len, |w| w.write_all(&buf[..len])),
            None => self.record(b'O', t, 1, |w| w.write_all(&[How::Sensor as u8])),
        }
        Ok(got)
    }

    fn begin_trial(&mut self, command: &TrialCommand) -> io::Result<()> {
        let command_json = serde_json::to_vec(command).map_err(io::Error::other)?;
        let t = self.inner.now();
        self.record(b'T', t, command_json.len(), |w| w.write_all(&command_json));
        Ok(())
    }

    fn end_trial(&mut self) -> io::Result<()> {
        if self.failed.is_none()
            && let Err(e) = self.out.flush()
        {
            self.failed = Some(e);
        }
        match self.failed.take() {
            Some(e) => Err(io::Error::new(
                e.kind(),
                format!("recording to {} failed: {e}", self.path.display()),
            )),
            None => Ok(()),
        }
    }

    fn sleep(&mut self, d: Duration) {
        self.inner.sleep(d);
    }

    fn local_addr(&self) -> Option<SocketAddr> {
        self.inner.local_addr()
    }

    fn sensor_addr(&self) -> Option<SocketAddr> {
        self.inner.sensor_addr()
    }
}

/// One record of a recording.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Event {
    Header(Vec<u8>),
    Trial(Vec<u8>),
    Read { how: How, from: SocketAddr, bytes: Vec<u8> },
    Nothing(How),
    Sent { to: SocketAddr, bytes: Vec<u8> },
    Sensor(Vec<u8>),
}

fn get_addr(b: &[u8]) -> Option<(SocketAddr, &[u8])> {
    let (&family, rest) = b.split_first()?;
    let n = match family {
        4 => 4,
        6 => 16,
        _ => return None,
    };
    if rest.len() < n + 2 {
        return None;
    }
    let ip = match family {
        4 => IpAddr::V4(Ipv4Addr::from(<[u8; 4]>::try_from(&rest[..4]).ok()?)),
        _ => IpAddr::V6(Ipv6Addr::from(<[u8; 16]>::try_from(&rest[..16]).ok()?)),
    };
    let port = u16::from_le_bytes([rest[n], rest[n + 1]]);
    Some((SocketAddr::new(ip, port), &rest[n + 2..]))
}

/// Reads a recording: its events with their times. A truncated last record is dropped (the
/// recording of a crashed run); anything else malformed is an error naming the byte offset.
pub(crate) fn read_recording(path: &Path) -> Result<Vec<(Duration, Event)>, String> {
    let data = ilc_core::config::read_limited(path, ilc_core::config::MAX_DATA_BYTES)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    if data.len() < MAGIC.len() || &data[..MAGIC.len()] != MAGIC {
        return Err(format!(
            "{}: not an ilc EGM recording (no ILCEGMR1 magic)",
            path.display()
        ));
    }
    let mut events = Vec::new();
    let mut at = MAGIC.len();
    let mut last_t = 0u64;
    while data.len() - at >= 13 {
        let kind = data[at];
        let t = u64::from_le_bytes(data[at + 1..at + 9].try_into().unwrap_or([0; 8]));
        // A recording is written in time order; one that goes back was edited or damaged.
        if t < last_t {
            return Err(format!(
                "{}: event {} at byte {at}: its time stamp ({t} ns) is before the previous one ({last_t} ns): a corrupt recording",
                path.display(),
                events.len() + 1
            ));
        }
        last_t = t;
        let len = u32::from_le_bytes(data[at + 9..at + 13].try_into().unwrap_or([0; 4])) as usize;
        if data.len() - at - 13 < len {
            break;
        }
        let body = &data[at + 13..at + 13 + len];
        let bad = || format!("{}: malformed record `{}` at byte {at}", path.display(), kind as char);
        let ev = match kind {
            b'H' => Event::Header(body.to_vec()),
            b'T' => Event::Trial(body.to_vec()),
            b'R' => {
                let (&how, rest) = body.split_first().ok_or_else(bad)?;
                let how = How::from_u8(how).ok_or_else(bad)?;
                let (from, bytes) = get_addr(rest).ok_or_else(bad)?;
                Event::Read {
                    how,
                    from,
                    bytes: bytes.to_vec(),
                }
            }
            b'O' => Event::Nothing(body.first().copied().and_then(How::from_u8).ok_or_else(bad)?),
            b'S' => {
                let (to, bytes) = get_addr(body).ok_or_else(bad)?;
                Event::Sent {
                    to,
                    bytes: bytes.to_vec(),
                }
            }
            b'E' => Event::Sensor(body.to_vec()),
            _ => return Err(bad()),
        };
        events.push((Duration::from_nanos(t), ev));
        at += 13 + len;
    }
    Ok(events)
}

/// Where a replay left the recording, and what differed from it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Divergence {
    /// Replies that differed from the recorded ones (or had none to compare with).
    pub replies: usize,
    /// Reads whose kind differed from the recording's at that point.
    pub reads: usize,
    /// The first difference, described.
    pub first: Option<String>,
}

/// A recording replayed as the controller (module docs).
pub struct Replay {
    events: Vec<(Duration, Event)>,
    next: usize,
    now: Duration,
    pub divergence: Divergence,
}

impl Replay {
    pub fn new(events: Vec<(Duration, Event)>) -> Self {
        Self {
            events,
            next: 0,
            now: Duration::ZERO,
            divergence: Divergence::default(),
        }
    }

    /// The next event to hand out.
    fn peek(&self) -> Option<&(Duration, Event)> {
        self.events.get(self.next)
    }

    fn diverged(&mut self, what: String) {
        if self.divergence.first.is_none() {
            self.divergence.first = Some(what);
        }
    }

    /// Moves to the next trial: its command (JSON), or `None` at the end of the recording.
    pub fn next_trial(&mut self) -> Option<Vec<u8>> {
        while let Some((t, ev)) = self.events.get(self.next) {
            self.next += 1;
            if let Event::Trial(json) = ev {
                self.now = *t;
                return Some(json.clone());
            }
        }
        None
    }

    fn read_mismatch(&mut self, how: How) {
        self.divergence.reads += 1;
        let at = self.next;
        self.diverged(format!(
            "record {at}: the adapter read ({how:?}) where the recording has {:?}",
            self.peek().map(|e| &e.1)
        ));
    }
}

impl Transport for Replay {
    fn now(&mut self) -> Duration {
        self.now
    }

    fn recv(&mut self, buf: &mut [u8], how: How, _deadline: Duration) -> io::Result<Option<Incoming>> {
        match self.peek() {
            Some((t, Event::Read { how: h, from, bytes })) if *h == how => {
                let (t, from, len) = (*t, *from, bytes.len().min(buf.len()));
                buf[..len].copy_from_slice(&bytes[..len]);
                self.now = t;
                self.next += 1;
                Ok(Some(Incoming { len, at: t, from }))
            }
            Some((t, Event::Nothing(h))) if *h == how => {
                self.now = *t;
                self.next += 1;
                Ok(None)
            }
            _ => {
                self.read_mismatch(how);
                Err(io::Error::other(format!(
                    "the replay left the recording: {}",
                    self.divergence.first.clone().unwrap_or_default()
                )))
            }
        }
    }

    fn send(&mut self, to: SocketAddr, bytes: &[u8]) -> io::Result<Duration> {
        match self.peek() {
            Some((t, Event::Sent { to: rto, bytes: rb })) => {
                let t = *t;
                if *rto != to || rb.as_slice() != bytes {
                    self.divergence.replies += 1;
                    let at = self.next;
                    self.diverged(format!("record {at}: the reply differs from the recorded one"));
                }
                self.now = t;
                self.next += 1;
                Ok(t)
            }
            _ => {
                self.divergence.replies += 1;
                let at = self.next;
                self.diverged(format!("record {at}: the adapter replied where the recording did not"));
                Ok(self.now)
            }
        }
    }

    fn sensor(&mut self, buf: &mut [u8]) -> io::Result<Option<usize>> {
        match self.peek() {
            Some((t, Event::Sensor(bytes))) => {
                let (t, len) = (*t, bytes.len().min(buf.len()));
                buf[..len].copy_from_slice(&bytes[..len]);
                self.now = self.now.max(t);
                self.next += 1;
                Ok(Some(len))
            }
            Some((_, Event::Nothing(How::Sensor))) => {
                self.next += 1;
                Ok(None)
            }
            _ => {
                self.read_mismatch(How::Sensor);
                Err(io::Error::other(format!(
                    "the replay left the recording: {}",
                    self.divergence.first.clone().unwrap_or_default()
                )))
            }
        }
    }

    fn begin_trial(&mut self, _: &TrialCommand) -> io::Result<()> {
        Ok(())
    }

    fn end_trial(&mut self) -> io::Result<()> {
        Ok(())
    }

    fn sleep(&mut self, _: Duration) {}

    fn as_replay(&mut self) -> Option<&mut Replay> {
        Some(self)
    }
}
