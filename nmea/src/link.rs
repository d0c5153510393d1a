//! Where sentences go and where they come from.
//!
//! | text | destination (`out`) | source (`in`) |
//! |---|---|---|
//! | `-` | stdout | stdin |
//! | `udp:HOST:PORT` | datagrams (unicast, broadcast, multicast by address) | listen on it |
//! | `tcp:ADDR:PORT` | a server; every connected client gets every sentence | connect, reconnect with back-off |
//! | `serial:DEVICE:BAUD` | a serial line (8N1) | a serial line |
//! | `file:PATH` | — | a recorded log, at its sentence times or `--speed max` |
//! | `gpsd:HOST:PORT` | — | gpsd's JSON after `?WATCH` |

use std::io::{self, BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, ToSocketAddrs, UdpSocket};
use std::sync::mpsc::Sender;
use std::time::Duration;

/// Longest line a source passes on; longer ones are counted as overlong.
pub const MAX_LINE: usize = 1024;

/// A parsed `DEST` or `SRC`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    /// `-`.
    Std,
    /// `udp:HOST:PORT`.
    Udp(SocketAddr),
    /// `tcp:HOST:PORT`.
    Tcp(SocketAddr),
    /// `serial:DEVICE:BAUD`.
    Serial {
        /// Device path.
        device: String,
        /// Baud rate.
        baud: u32,
    },
    /// `file:PATH`.
    File(String),
    /// `gpsd:HOST:PORT`.
    Gpsd(SocketAddr),
}

fn socket(text: &str, rest: &str) -> Result<SocketAddr, String> {
    rest.to_socket_addrs()
        .map_err(|e| format!("{text:?}: {e}"))?
        .next()
        .ok_or_else(|| format!("{text:?}: no address"))
}

impl Endpoint {
    /// Parses `-`, `udp:`, `tcp:`, `serial:`, `file:`, `gpsd:`.
    pub fn parse(text: &str) -> Result<Endpoint, String> {
        if text == "-" {
            return Ok(Endpoint::Std);
        }
        let (kind, rest) = text
            .split_once(':')
            .ok_or_else(|| format!("{text:?}: expected -, udp:, tcp:, serial:, file: or gpsd:"))?;
        match kind {
            "udp" => socket(text, rest).map(Endpoint::Udp),
            "tcp" => socket(text, rest).map(Endpoint::Tcp),
            "gpsd" => socket(text, rest).map(Endpoint::Gpsd),
            "file" if !rest.is_empty() => Ok(Endpoint::File(rest.to_owned())),
            "serial" => {
                let (device, baud) = rest
                    .rsplit_once(':')
                    .ok_or_else(|| format!("{text:?}: expected serial:DEVICE:BAUD"))?;
                let baud: u32 = baud
                    .parse()
                    .ok()
                    .filter(|b| *b >= 300)
                    .ok_or_else(|| format!("{text:?}: bad baud rate {baud:?}"))?;
                Ok(Endpoint::Serial {
                    device: device.to_owned(),
                    baud,
                })
            }
            _ => Err(format!(
                "{text:?}: expected -, udp:, tcp:, serial:, file: or gpsd:"
            )),
        }
    }
}

/// An open destination.
pub enum Destination {
    /// stdout.
    Stdout(io::Stdout),
    /// A UDP socket and its peer.
    Udp(UdpSocket, SocketAddr),
    /// A listening server and its clients.
    Tcp(TcpListener, Vec<TcpStream>),
    /// A serial line.
    Serial(Box<dyn serialport::SerialPort>),
}

impl Destination {
    /// Opens `e` (`file:` and `gpsd:` are not destinations).
    pub fn open(e: &Endpoint, multicast_ttl: u32) -> Result<Destination, String> {
        match e {
            Endpoint::Std => Ok(Destination::Stdout(io::stdout())),
            Endpoint::Udp(addr) => {
                let bind: SocketAddr = if addr.is_ipv4() {
                    "0.0.0.0:0".parse().expect("literal")
                } else {
                    "[::]:0".parse().expect("literal")
                };
                let s = UdpSocket::bind(bind).map_err(|e| format!("udp:{addr}: {e}"))?;
                if let SocketAddr::V4(v4) = addr {
                    if v4.ip().is_multicast() {
                        s.set_multicast_ttl_v4(multicast_ttl)
                            .map_err(|e| format!("udp:{addr}: {e}"))?;
                    } else {
                        s.set_broadcast(true)
                            .map_err(|e| format!("udp:{addr}: {e}"))?;
                    }
                }
                s.set_nonblocking(true)
                    .map_err(|e| format!("udp:{addr}: {e}"))?;
                Ok(Destination::Udp(s, *addr))
            }
            Endpoint::Tcp(addr) => {
                let l = TcpListener::bind(addr).map_err(|e| format!("tcp:{addr}: {e}"))?;
                l.set_nonblocking(true)
                    .map_err(|e| format!("tcp:{addr}: {e}"))?;
                Ok(Destination::Tcp(l, Vec::with_capacity(16)))
            }
            Endpoint::Serial { device, baud } => serialport::new(device, *baud)
                .timeout(Duration::from_millis(100))
                .open()
                .map(Destination::Serial)
                .map_err(|e| format!("serial:{device}:{baud}: {e}")),
            Endpoint::File(_) | Endpoint::Gpsd(_) => Err("file: and gpsd: are sources only".into()),
        }
    }

    /// Sends one sentence; a TCP client that cannot take it whole is dropped (a slow reader
    /// never delays the others).
    pub fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        match self {
            Destination::Stdout(out) => {
                let mut lock = out.lock();
                lock.write_all(bytes)?;
                lock.flush()
            }
            Destination::Udp(s, addr) => match s.send_to(bytes, *addr) {
                Ok(_) => Ok(()),
                // No listener yet (ICMP port unreachable) or a full buffer: the next one goes.
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::ConnectionRefused | io::ErrorKind::WouldBlock
                    ) =>
                {
                    Ok(())
                }
                Err(e) => Err(e),
            },
            Destination::Tcp(listener, clients) => {
                while let Ok((stream, _)) = listener.accept() {
                    if stream.set_nonblocking(true).is_ok() && clients.len() < clients.capacity() {
                        let _ = stream.set_nodelay(true);
                        clients.push(stream);
                    }
                }
                clients.retain_mut(|c| matches!(c.write(bytes), Ok(n) if n == bytes.len()));
                Ok(())
            }
            Destination::Serial(port) => port.write_all(bytes),
        }
    }
}

/// What a source thread hands to the bridge.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Input {
    /// One NMEA line (without CR LF).
    Line(Vec<u8>),
    /// One gpsd JSON line.
    Json(String),
    /// A line longer than [`MAX_LINE`] (dropped).
    Overlong,
    /// A finite source (file, stdin) ended.
    End,
    /// A datagram ended (`--epoch-per-datagram`): its epoch is complete.
    DatagramEnd,
}

/// Reads lines from `r` into `tx` until EOF or an error; false if the receiver is gone.
pub fn read_lines(r: impl Read, tx: &Sender<Input>, json: bool) -> bool {
    let mut reader = BufReader::with_capacity(4096, r);
    let mut line = Vec::with_capacity(MAX_LINE);
    loop {
        line.clear();
        let n = match (&mut reader)
            .take(MAX_LINE as u64 + 1)
            .read_until(b'\n', &mut line)
        {
            Ok(0) => return true,
            Ok(n) => n,
            Err(e) if e.kind() == io::ErrorKind::TimedOut => continue,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(_) => return true,
        };
        let input = if line.last() != Some(&b'\n') && n > MAX_LINE {
            // Skip the rest of the overlong line.
            let mut rest = Vec::new();
            let _ = reader.read_until(b'\n', &mut rest);
            Input::Overlong
        } else {
            while matches!(line.last(), Some(b'\n' | b'\r')) {
                line.pop();
            }
            if line.is_empty() {
                continue;
            }
            if json {
                Input::Json(String::from_utf8_lossy(&line).into_owned())
            } else {
                Input::Line(line.clone())
            }
        };
        if tx.send(input).is_err() {
            return false;
        }
    }
}

/// Splits one datagram into lines.
pub fn datagram_lines(datagram: &[u8], tx: &Sender<Input>) -> bool {
    for line in datagram.split(|b| *b == b'\n') {
        let line = line.strip_suffix(b"\r").unwrap_or(line);
        if line.is_empty() {
            continue;
        }
        let input = if line.len() > MAX_LINE {
            Input::Overlong
        } else {
            Input::Line(line.to_vec())
        };
        if tx.send(input).is_err() {
            return false;
        }
    }
    true
}

/// Receive buffer asked for on a `udp:` source: a few seconds of a fast sender's datagrams, kept
/// while the reader is descheduled instead of dropped by the kernel.
pub const UDP_RECEIVE_BUFFER_BYTES: usize = 4 << 20;

/// Asks for a receive buffer of `bytes` on `socket` (Linux caps it at `net.core.rmem_max`);
/// returns the size the kernel reports, None if it refused.
pub fn enlarge_receive_buffer(socket: &UdpSocket, bytes: usize) -> Option<usize> {
    use std::os::fd::AsRawFd as _;
    let fd = socket.as_raw_fd();
    let asked = libc::c_int::try_from(bytes).unwrap_or(libc::c_int::MAX);
    let size = std::mem::size_of::<libc::c_int>() as libc::socklen_t;
    // SAFETY: `fd` is an open socket for the duration of the call; the option value is a
    // c_int of the length passed.
    let set = unsafe {
        libc::setsockopt(
            fd,
            libc::SOL_SOCKET,
            libc::SO_RCVBUF,
            (&asked as *const libc::c_int).cast(),
            size,
        )
    };
    let mut granted: libc::c_int = 0;
    let mut len = size;
    // SAFETY: as above; `granted` and `len` are valid for writes of their sizes.
    let got = unsafe {
        libc::getsockopt(
            fd,
            libc::SOL_SOCKET,
            libc::SO_RCVBUF,
            (&mut granted as *mut libc::c_int).cast(),
            &mut len,
        )
    };
    (set == 0 && got == 0).then_some(granted as usize)
}

/// Connects to `addr` again and again (back-off 0.5 s doubling to 8 s), running `session` on
/// each connection; returns when `session` says the receiver is gone.
pub fn reconnecting(addr: SocketAddr, mut session: impl FnMut(TcpStream) -> bool) {
    let mut backoff = Duration::from_millis(500);
    let mut logged = false;
    loop {
        match TcpStream::connect_timeout(&addr, Duration::from_secs(2)) {
            Ok(stream) => {
                tracing::info!("connected to {addr}");
                logged = false;
                backoff = Duration::from_millis(500);
                if !session(stream) {
                    return;
                }
                tracing::warn!("{addr} closed the connection: reconnecting");
            }
            Err(e) => {
                if !logged {
                    tracing::warn!("cannot connect to {addr}: {e} (retrying with back-off)");
                    logged = true;
                }
            }
        }
        std::thread::sleep(backoff);
        backoff = (backoff * 2).min(Duration::from_secs(8));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_parse() {
        assert_eq!(Endpoint::parse("-"), Ok(Endpoint::Std));
        assert_eq!(
            Endpoint::parse("udp:127.0.0.1:10110"),
            Ok(Endpoint::Udp("127.0.0.1:10110".parse().unwrap()))
        );
        assert_eq!(
            Endpoint::parse("serial:/dev/ttyUSB0:4800"),
            Ok(Endpoint::Serial {
                device: "/dev/ttyUSB0".into(),
                baud: 4800
            })
        );
        assert!(Endpoint::parse("serial:/dev/ttyUSB0:fast").is_err());
        assert!(Endpoint::parse("smtp:x").is_err());
        assert!(Endpoint::parse("udp:nohost").is_err());
    }

    #[test]
    fn a_udp_receive_buffer_can_be_enlarged() {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        let before = enlarge_receive_buffer(&socket, 0).unwrap();
        let after = enlarge_receive_buffer(&socket, 1 << 20).unwrap();
        assert!(after > before, "{before} -> {after}");
    }

    #[test]
    fn overlong_lines_are_reported_and_skipped() {
        let (tx, rx) = std::sync::mpsc::channel();
        let mut text = vec![b'$'; 3000];
        text.extend_from_slice(b"\r\n$GPHDT,1.0,T*00\r\n");
        assert!(read_lines(&text[..], &tx, false));
        drop(tx);
        let got: Vec<Input> = rx.iter().collect();
        assert_eq!(
            got,
            vec![Input::Overlong, Input::Line(b"$GPHDT,1.0,T*00".to_vec())]
        );
    }
}
