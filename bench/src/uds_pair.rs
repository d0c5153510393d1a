//! Baseline (c): the same pipeline shape over a Unix domain stream socket with bincode
//! framing (`u32` little-endian length, then the payload in bincode's fixed-int encoding: 120
//! bytes for the ESG sample, 104 for the attitude, as on the bus). The relay
//! (`ssgc-bench relay-uds`) blocks in `read`, decodes, builds the reply, encodes and writes
//! it back; the bench writes a whole frame with one `write` and busy-polls a non-blocking
//! `read` for the reply, as it polls the other pipelines.

use std::io::{ErrorKind, Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::Path;
use std::time::{Duration, Instant};

use bincode::{Decode, Encode};
use bus_schema::{monotonic_ns, EsgSample};

use crate::error::BenchError;
use crate::peer::Peer;
use crate::samples::Step;
use crate::transport::{Reply, Transport};

/// `EsgSample` on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Encode, Decode)]
pub struct WireEsg {
    pub seq: u64,
    pub t_ns: u64,
    pub publish_mono_ns: u64,
    pub h1_pickoff: [f64; 3],
    pub case_angle_rad: f64,
    pub mount_azimuth_rad: f64,
    pub mount_tilt_rad: f64,
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub specific_force_mps2: [f64; 3],
    pub flags: u32,
    pub reserved: u32,
}

impl From<&EsgSample> for WireEsg {
    fn from(s: &EsgSample) -> Self {
        WireEsg {
            seq: s.seq,
            t_ns: s.t_ns,
            publish_mono_ns: s.publish_mono_ns,
            h1_pickoff: s.h1_pickoff,
            case_angle_rad: s.case_angle_rad,
            mount_azimuth_rad: s.mount_azimuth_rad,
            mount_tilt_rad: s.mount_tilt_rad,
            roll_rad: s.roll_rad,
            pitch_rad: s.pitch_rad,
            specific_force_mps2: s.specific_force_mps2,
            flags: s.flags,
            reserved: s.reserved,
        }
    }
}

/// `AttitudeSolution` on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Encode, Decode)]
pub struct WireAttitude {
    pub seq: u64,
    pub t_ns: u64,
    pub publish_mono_ns: u64,
    pub heading_rad: f64,
    pub heading_sigma_rad: f64,
    pub pitch_rad: f64,
    pub roll_rad: f64,
    pub mode: u32,
    pub flags: u32,
    pub source_seq: u64,
    pub source_publish_mono_ns: u64,
    pub heading_rate_rad_s: f64,
    pub roll_sigma_rad: f64,
    pub pitch_sigma_rad: f64,
}

/// The bincode configuration of the frames.
fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_fixed_int_encoding()
}

/// Largest frame body.
const MAX_FRAME: usize = 256;

/// Encodes `value` as one frame into `buf`; returns the frame's length.
pub fn encode_frame<T: Encode>(
    value: &T,
    buf: &mut [u8; MAX_FRAME + 4],
) -> Result<usize, BenchError> {
    let n = bincode::encode_into_slice(value, &mut buf[4..], config())
        .map_err(|e| BenchError::Bus(format!("bincode encode: {e}")))?;
    buf[..4].copy_from_slice(&(n as u32).to_le_bytes());
    Ok(n + 4)
}

/// Decodes the first frame of `bytes`: `(value, frame length)`, or `None` if incomplete.
pub fn decode_frame<T: Decode<()>>(bytes: &[u8]) -> Result<Option<(T, usize)>, BenchError> {
    let Some(header) = bytes.get(..4) else {
        return Ok(None);
    };
    let n = u32::from_le_bytes(header.try_into().expect("4 bytes")) as usize;
    if n > MAX_FRAME {
        return Err(BenchError::Bus(format!("frame of {n} bytes")));
    }
    let Some(body) = bytes.get(4..4 + n) else {
        return Ok(None);
    };
    let (value, _) = bincode::decode_from_slice(body, config())
        .map_err(|e| BenchError::Bus(format!("bincode decode: {e}")))?;
    Ok(Some((value, 4 + n)))
}

fn write_all_spinning(stream: &mut UnixStream, mut bytes: &[u8]) -> Result<(), BenchError> {
    while !bytes.is_empty() {
        match stream.write(bytes) {
            Ok(n) => bytes = &bytes[n..],
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::Interrupted) => {}
            Err(e) => return Err(BenchError::io("write to the socket")(e)),
        }
    }
    Ok(())
}

/// The bench's side of the socket pipeline.
pub struct UdsPair {
    stream: UnixStream,
    rx: Vec<u8>,
    tx: [u8; MAX_FRAME + 4],
    relay: Option<Peer>,
}

impl UdsPair {
    /// Binds a socket in `dir`, starts the relay and accepts its connection.
    pub fn start(bench_bin: &Path, dir: &Path) -> Result<UdsPair, BenchError> {
        let path = dir.join("relay.sock");
        let _ = std::fs::remove_file(&path);
        let listener = UnixListener::bind(&path)
            .map_err(BenchError::io(format!("cannot bind {}", path.display())))?;
        listener
            .set_nonblocking(true)
            .map_err(BenchError::io("set_nonblocking"))?;
        let socket = path.display().to_string();
        let mut relay = Peer::spawn(
            "relay (uds)",
            bench_bin,
            &["relay-uds", "--socket", &socket],
            &dir.join("relay-uds.log"),
        )?;
        let start = Instant::now();
        let stream = loop {
            match listener.accept() {
                Ok((stream, _)) => break stream,
                Err(e) if e.kind() == ErrorKind::WouldBlock => {
                    relay.check_alive()?;
                    if start.elapsed() > Duration::from_secs(10) {
                        return Err(BenchError::Peer("the UDS relay did not connect".into()));
                    }
                    std::thread::sleep(Duration::from_millis(5));
                }
                Err(e) => return Err(BenchError::io("accept")(e)),
            }
        };
        let _ = std::fs::remove_file(&path);
        stream
            .set_nonblocking(true)
            .map_err(BenchError::io("set_nonblocking"))?;
        Ok(UdsPair {
            stream,
            rx: Vec::with_capacity(4096),
            tx: [0; MAX_FRAME + 4],
            relay: Some(relay),
        })
    }

    /// Closes the socket (the relay exits on end of file) and waits for the relay.
    pub fn stop(&mut self) {
        let _ = self.stream.shutdown(std::net::Shutdown::Both);
        if let Some(relay) = self.relay.take() {
            relay.stop();
        }
    }
}

impl Drop for UdsPair {
    fn drop(&mut self) {
        self.stop();
    }
}

impl Transport for UdsPair {
    fn send(&mut self, step: &Step) -> Result<(), BenchError> {
        let mut esg = WireEsg::from(&step.esg);
        esg.publish_mono_ns = monotonic_ns();
        let n = encode_frame(&esg, &mut self.tx)?;
        let frame = self.tx;
        write_all_spinning(&mut self.stream, &frame[..n])
    }

    fn poll(&mut self) -> Result<Option<Reply>, BenchError> {
        if let Some((a, used)) = decode_frame::<WireAttitude>(&self.rx)? {
            self.rx.drain(..used);
            return Ok(Some(Reply {
                source_seq: a.source_seq,
                source_publish_mono_ns: a.source_publish_mono_ns,
            }));
        }
        let mut buf = [0u8; 1024];
        match self.stream.read(&mut buf) {
            Ok(0) => Err(BenchError::Peer("the UDS relay closed the socket".into())),
            Ok(n) => {
                self.rx.extend_from_slice(&buf[..n]);
                match decode_frame::<WireAttitude>(&self.rx)? {
                    Some((a, used)) => {
                        self.rx.drain(..used);
                        Ok(Some(Reply {
                            source_seq: a.source_seq,
                            source_publish_mono_ns: a.source_publish_mono_ns,
                        }))
                    }
                    None => Ok(None),
                }
            }
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::Interrupted) => {
                Ok(None)
            }
            Err(e) => Err(BenchError::io("read from the socket")(e)),
        }
    }

    fn peer_pid(&self) -> u32 {
        self.relay.as_ref().map_or(0, Peer::pid)
    }
}

/// The relay process: blocking read, decode, reply, encode, write, until end of file.
pub fn relay(socket: &Path) -> Result<(), BenchError> {
    let mut stream = UnixStream::connect(socket).map_err(BenchError::io(format!(
        "cannot connect to {}",
        socket.display()
    )))?;
    let mut body = [0u8; MAX_FRAME + 4];
    let mut out = [0u8; MAX_FRAME + 4];
    let mut answered = 0u64;
    loop {
        match stream.read_exact(&mut body[..4]) {
            Ok(()) => {}
            Err(e) if e.kind() == ErrorKind::UnexpectedEof => return Ok(()),
            Err(e) => return Err(BenchError::io("read from the socket")(e)),
        }
        let n = u32::from_le_bytes([body[0], body[1], body[2], body[3]]) as usize;
        if n > MAX_FRAME {
            return Err(BenchError::Bus(format!("frame of {n} bytes")));
        }
        stream
            .read_exact(&mut body[4..4 + n])
            .map_err(BenchError::io("read from the socket"))?;
        let (s, _) = decode_frame::<WireEsg>(&body[..4 + n])?
            .ok_or_else(|| BenchError::Bus("short frame".into()))?;
        let answer = WireAttitude {
            seq: answered,
            t_ns: s.t_ns,
            publish_mono_ns: monotonic_ns(),
            heading_rad: 0.0,
            heading_sigma_rad: 0.0,
            pitch_rad: s.pitch_rad,
            roll_rad: s.roll_rad,
            mode: 0,
            flags: 1,
            source_seq: s.seq,
            source_publish_mono_ns: s.publish_mono_ns,
            heading_rate_rad_s: 0.0,
            roll_sigma_rad: 0.0,
            pitch_sigma_rad: 0.0,
        };
        let len = encode_frame(&answer, &mut out)?;
        stream
            .write_all(&out[..len])
            .map_err(BenchError::io("write to the socket"))?;
        answered += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_have_the_bus_payload_sizes_and_round_trip() {
        let mut buf = [0u8; MAX_FRAME + 4];
        let esg = WireEsg::from(&EsgSample {
            seq: 7,
            publish_mono_ns: 42,
            h1_pickoff: [0.0, 0.0, 1.0],
            ..EsgSample::default()
        });
        let n = encode_frame(&esg, &mut buf).unwrap();
        assert_eq!(n - 4, core::mem::size_of::<EsgSample>());
        assert_eq!(decode_frame::<WireEsg>(&buf[..n]).unwrap(), Some((esg, n)));
        assert_eq!(decode_frame::<WireEsg>(&buf[..n - 1]).unwrap(), None);
        let a = WireAttitude {
            seq: 1,
            t_ns: 2,
            publish_mono_ns: 3,
            heading_rad: 0.5,
            heading_sigma_rad: 0.1,
            pitch_rad: 0.0,
            roll_rad: 0.0,
            mode: 2,
            flags: 1,
            source_seq: 7,
            source_publish_mono_ns: 42,
            heading_rate_rad_s: 0.0,
            roll_sigma_rad: 0.0,
            pitch_sigma_rad: 0.0,
        };
        let n = encode_frame(&a, &mut buf).unwrap();
        assert_eq!(n - 4, core::mem::size_of::<bus_schema::AttitudeSolution>());
    }
}
