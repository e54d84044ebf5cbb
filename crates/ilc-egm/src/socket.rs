//! The PC side of the EGM link: a UDP server that the controller sends to first.

use crate::codec::{self, DecodeError, RECV_BUFFER};
use crate::proto::egm::{EgmRobot, EgmSensor};
use std::io::{self, ErrorKind};
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::time::{Duration, Instant};

/// One valid message from the controller.
#[derive(Debug, Clone)]
pub struct Received {
    /// The message.
    pub robot: EgmRobot,
    /// When it was read.
    pub at: Instant,
    /// Who sent it (replies go there).
    pub from: SocketAddr,
}

impl Received {
    /// Its header sequence number (validated present by the decoder).
    pub fn seqno(&self) -> u32 {
        self.robot.header.as_ref().and_then(|h| h.seqno).unwrap_or(0)
    }
}

/// A bound UDP socket speaking EGM: receives `EgmRobot`, replies `EgmSensor` to the sender.
/// Rejected datagrams are counted and skipped, never fatal.
#[derive(Debug)]
pub struct EgmSocket {
    socket: UdpSocket,
    buf: Vec<u8>,
    rejected: usize,
    last_rejection: Option<DecodeError>,
    peer: Option<Peer>,
    foreign: usize,
    last_foreign: Option<SocketAddr>,
}

/// Who may send: one host (any port) or one address.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Peer {
    /// Any port of this host.
    Host(std::net::IpAddr),
    /// This address only.
    Addr(SocketAddr),
}

impl Peer {
    /// Parses `IP` or `IP:PORT`.
    pub fn parse(s: &str) -> Option<Self> {
        s.parse().map(Self::Addr).or_else(|_| s.parse().map(Self::Host)).ok()
    }

    /// `from` is this peer.
    pub fn admits(&self, from: SocketAddr) -> bool {
        match self {
            Self::Host(ip) => from.ip() == *ip,
            Self::Addr(a) => from == *a,
        }
    }
}

impl EgmSocket {
    /// Binds `addr` (e.g. `127.0.0.1:6510`; the port the controller's UCdevice names).
    pub fn bind(addr: impl ToSocketAddrs) -> io::Result<Self> {
        Ok(Self {
            socket: UdpSocket::bind(addr)?,
            buf: vec![0; RECV_BUFFER],
            rejected: 0,
            last_rejection: None,
            peer: None,
            foreign: 0,
            last_foreign: None,
        })
    }

    /// Accepts messages from `peer` only; others are counted ([`EgmSocket::foreign`]) and
    /// skipped, so a stray sender can neither start nor join a session.
    pub fn accept_only(mut self, peer: Peer) -> Self {
        self.peer = Some(peer);
        self
    }

    /// Valid messages from other senders skipped so far, and the last such sender.
    pub fn foreign(&self) -> (usize, Option<SocketAddr>) {
        (self.foreign, self.last_foreign)
    }

    /// The bound address.
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// Datagrams rejected so far (malformed, oversized, wrong message).
    pub fn rejected(&self) -> usize {
        self.rejected
    }

    /// Why the last datagram was rejected.
    pub fn last_rejection(&self) -> Option<&DecodeError> {
        self.last_rejection.as_ref()
    }

    /// Waits until `deadline` for the next valid `EgmRobot`; `None` when none came in time.
    pub fn recv_until(&mut self, deadline: Instant) -> io::Result<Option<Received>> {
        loop {
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            // A zero timeout means "block forever" to std: keep at least a microsecond.
            self.socket
                .set_read_timeout(Some((deadline - now).max(Duration::from_micros(1))))?;
            match self.socket.recv_from(&mut self.buf) {
                Ok((_, from)) if self.peer.is_some_and(|p| !p.admits(from)) => {
                    self.foreign += 1;
                    self.last_foreign = Some(from);
                }
                Ok((len, from)) => match codec::decode_robot(&self.buf[..len]) {
                    Ok(robot) => {
                        return Ok(Some(Received {
                            robot,
                            at: Instant::now(),
                            from,
                        }));
                    }
                    Err(e) => {
                        self.rejected += 1;
                        self.last_rejection = Some(e);
                    }
                },
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => return Ok(None),
                // A previous reply's ICMP "port unreachable" surfaces here on some systems.
                Err(e) if e.kind() == ErrorKind::ConnectionRefused => continue,
                Err(e) => return Err(e),
            }
        }
    }

    /// The next valid `EgmRobot` if one is already queued, without waiting.
    pub fn try_recv(&mut self) -> io::Result<Option<Received>> {
        self.socket.set_nonblocking(true)?;
        let out = self.recv_until(Instant::now() + Duration::from_secs(1));
        self.socket.set_nonblocking(false)?;
        out
    }

    /// Discards every queued datagram (stale messages from before a trial); returns how many.
    pub fn drain(&mut self) -> io::Result<usize> {
        self.socket.set_nonblocking(true)?;
        let mut n = 0;
        let out = loop {
            match self.socket.recv_from(&mut self.buf) {
                Ok(_) => n += 1,
                Err(e) if e.kind() == ErrorKind::WouldBlock => break Ok(n),
                Err(e) if e.kind() == ErrorKind::ConnectionRefused => continue,
                Err(e) => break Err(e),
            }
        };
        self.socket.set_nonblocking(false)?;
        out
    }

    /// Sends one reply to `to`.
    pub fn reply(&self, to: SocketAddr, msg: &EgmSensor) -> io::Result<()> {
        self.socket.send_to(&codec::encode(msg), to).map(|_| ())
    }
}
