//! Who may talk to the adapter.

use std::net::SocketAddr;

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
