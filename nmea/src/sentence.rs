//! IEC 61162-1 framing: `$` + address, comma-separated fields, `*hh`, CR LF, at most
//! [`MAX_LEN`] characters; `hh` is the XOR of the characters between `$` and `*`.
//!
//! [`Line`] builds one sentence in a fixed buffer (no allocation); [`frame`] checks one received
//! line and splits it into its address and fields.
//!
//! ```
//! use core::fmt::Write;
//! use ssgc_nmea::sentence::{frame, Line};
//!
//! let mut line = Line::start(b"HE", "HDT");
//! write!(line, ",{:.1},T", 123.4).unwrap();
//! let text = line.finish().unwrap();
//! assert_eq!(text, b"$HEHDT,123.4,T*2B\r\n");
//! let f = frame(text).unwrap();
//! assert_eq!((f.talker, f.kind), (*b"HE", *b"HDT"));
//! ```

use core::fmt;

/// Longest sentence, `$` to LF included.
pub const MAX_LEN: usize = 82;

/// XOR of `body` (the characters between `$` and `*`).
pub fn checksum(body: &[u8]) -> u8 {
    body.iter().fold(0, |c, b| c ^ b)
}

/// One sentence being written into a fixed buffer.
#[derive(Clone)]
pub struct Line {
    buf: [u8; MAX_LEN],
    len: usize,
    overflow: bool,
}

impl Line {
    /// `$` + `talker` + `kind` (`kind` may be longer for proprietary sentences: talker `b"P"`).
    pub fn start(talker: &[u8], kind: &str) -> Line {
        let mut line = Line {
            buf: [0; MAX_LEN],
            len: 0,
            overflow: false,
        };
        line.push(b"$");
        line.push(talker);
        line.push(kind.as_bytes());
        line
    }

    fn push(&mut self, bytes: &[u8]) {
        // Room is kept for `*hh\r\n`.
        if self.len + bytes.len() + 5 > MAX_LEN {
            self.overflow = true;
            return;
        }
        self.buf[self.len..self.len + bytes.len()].copy_from_slice(bytes);
        self.len += bytes.len();
    }

    /// Appends `*hh\r\n`; the whole sentence, or `None` if it would exceed [`MAX_LEN`].
    pub fn finish(&mut self) -> Option<&[u8]> {
        if self.overflow {
            return None;
        }
        let sum = checksum(&self.buf[1..self.len]);
        const HEX: &[u8; 16] = b"0123456789ABCDEF";
        let tail = [
            b'*',
            HEX[usize::from(sum >> 4)],
            HEX[usize::from(sum & 15)],
            b'\r',
            b'\n',
        ];
        self.buf[self.len..self.len + 5].copy_from_slice(&tail);
        self.len += 5;
        Some(&self.buf[..self.len])
    }
}

impl fmt::Write for Line {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        self.push(s.as_bytes());
        if self.overflow {
            Err(fmt::Error)
        } else {
            Ok(())
        }
    }
}

/// Why a received line is not a well-formed sentence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// More than [`MAX_LEN`] characters.
    Overlong,
    /// No `$`, a non-printable character, no `*hh`, or an address too short.
    Malformed,
    /// `hh` is not the XOR of the body.
    BadChecksum,
}

/// A framed sentence: its address and its fields (after the address's comma).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame<'a> {
    /// Talker (`GP`, `HE`), or `P` + the first letter of the maker code for a proprietary one.
    pub talker: [u8; 2],
    /// Sentence formatter (`GGA`), or the rest of a proprietary address.
    pub kind: [u8; 3],
    /// The fields, comma-separated, without the address and the checksum.
    pub fields: &'a str,
}

/// Checks one line (with or without its CR LF) and splits it.
pub fn frame(line: &[u8]) -> Result<Frame<'_>, FrameError> {
    let line = line.strip_suffix(b"\n").unwrap_or(line);
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    if line.len() + 2 > MAX_LEN {
        return Err(FrameError::Overlong);
    }
    if line.first() != Some(&b'$') || !line.iter().all(|b| (0x20..0x7f).contains(b)) {
        return Err(FrameError::Malformed);
    }
    let star = line.len().checked_sub(3).ok_or(FrameError::Malformed)?;
    if line[star] != b'*' {
        return Err(FrameError::Malformed);
    }
    let body = &line[1..star];
    let sum = core::str::from_utf8(&line[star + 1..])
        .ok()
        .filter(|h| h.bytes().all(|b| b.is_ascii_hexdigit()))
        .and_then(|h| u8::from_str_radix(h, 16).ok())
        .ok_or(FrameError::Malformed)?;
    if sum != checksum(body) {
        return Err(FrameError::BadChecksum);
    }
    if body.len() < 5 || body[..5].iter().any(|b| !b.is_ascii_alphanumeric()) {
        return Err(FrameError::Malformed);
    }
    let fields = match body.get(5) {
        None => "",
        Some(b',') => core::str::from_utf8(&body[6..]).map_err(|_| FrameError::Malformed)?,
        Some(_) => return Err(FrameError::Malformed),
    };
    if fields.contains('*') || fields.contains('$') {
        return Err(FrameError::Malformed);
    }
    Ok(Frame {
        talker: [body[0], body[1]],
        kind: [body[2], body[3], body[4]],
        fields,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::fmt::Write;

    #[test]
    fn known_sentences_check() {
        let gga = b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\r\n";
        let f = frame(gga).unwrap();
        assert_eq!(&f.kind, b"GGA");
        assert!(f.fields.starts_with("123519,"));
        let mut bad = gga.to_vec();
        bad[10] = b'6';
        assert_eq!(frame(&bad), Err(FrameError::BadChecksum));
        assert_eq!(frame(b"GPGGA*00"), Err(FrameError::Malformed));
        assert_eq!(frame(b"$GPGGA,1"), Err(FrameError::Malformed));
        let long = [b'$'; 90];
        assert_eq!(frame(&long), Err(FrameError::Overlong));
    }

    #[test]
    fn a_line_never_exceeds_82_characters() {
        let mut line = Line::start(b"HE", "HDT");
        let too_long = "1".repeat(80);
        assert!(write!(line, ",{too_long}").is_err());
        assert!(line.finish().is_none());
        let mut line = Line::start(b"HE", "HDT");
        write!(line, ",{}", "1".repeat(70)).unwrap();
        assert_eq!(line.finish().unwrap().len(), 82);
    }
}
