//! Bad input: ≥ 10⁶ fuzzed lines (random bytes, truncations, flipped checksums, overlong lines,
//! out-of-range fields with a correct checksum, times going back) through the parser and the
//! assembler: no panic, every line counted once, nothing invalid out, times strictly increasing.

use bus_schema::AidingSample;
use ssgc_nmea::aiding::{Assembler, Config};
use ssgc_nmea::encode::aiding_sentences;
use ssgc_nmea::parse::{Reject, NS_PER_DAY};
use ssgc_nmea::sentence::checksum;

/// xorshift64*: deterministic, no dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// The sentences of epoch `k` (1 Hz, a ship turning slowly).
fn epoch(k: u64) -> Vec<Vec<u8>> {
    let s = AidingSample {
        t_ns: 20_532 * NS_PER_DAY + k * 1_000_000_000,
        lat_rad: (59.9 + 1e-5 * k as f64).to_radians(),
        lon_rad: (30.3 - 1e-5 * k as f64).to_radians(),
        height_m: 12.0,
        position_sigma_m: 3.0,
        velocity_north_mps: 5.0,
        velocity_east_mps: -1.0,
        ref_heading_rad: (k as f64 * 0.01) % core::f64::consts::TAU,
        ref_heading_sigma_rad: 1e-3,
        flags: AidingSample::POSITION_VALID
            | AidingSample::VELOCITY_VALID
            | if k.is_multiple_of(2) {
                AidingSample::REF_HEADING_VALID
            } else {
                AidingSample::COARSE_HEADING_VALID
            },
        ..AidingSample::default()
    };
    aiding_sentences(&s)
        .into_iter()
        .map(|mut l| l.finish().expect("fits").to_vec())
        .collect()
}

/// `line` with its checksum recomputed (so that only the field is wrong).
fn resum(mut line: Vec<u8>) -> Vec<u8> {
    while matches!(line.last(), Some(b'\r' | b'\n')) {
        line.pop();
    }
    if let Some(star) = line.iter().rposition(|b| *b == b'*') {
        line.truncate(star);
    }
    let sum = checksum(line.get(1..).unwrap_or(&[]));
    line.extend_from_slice(format!("*{sum:02X}\r\n").as_bytes());
    line
}

fn mutate(rng: &mut Rng, good: &[u8], old: &[Vec<u8>]) -> Vec<u8> {
    let mut line = good.to_vec();
    match rng.below(10) {
        0 => {
            // Random bytes.
            let n = rng.below(100);
            (0..n).map(|_| rng.next() as u8).collect()
        }
        1 => {
            // Truncated.
            line.truncate(rng.below(line.len()));
            line
        }
        2 => {
            // A flipped bit in the body.
            let i = 1 + rng.below(line.len().saturating_sub(6).max(1));
            line[i] ^= 1 << rng.below(7);
            line
        }
        3 => {
            // A wrong checksum digit.
            if let Some(star) = line.iter().rposition(|b| *b == b'*') {
                line[star + 1] = if line[star + 1] == b'F' { b'0' } else { b'F' };
            }
            line
        }
        4 => {
            // Overlong.
            let extra = 80 + rng.below(200);
            line.splice(7..7, std::iter::repeat_n(b'9', extra));
            resum(line)
        }
        5 => {
            // An out-of-range or odd field with a correct checksum.
            let text = String::from_utf8_lossy(&line).into_owned();
            let mut fields: Vec<String> = text.split(',').map(str::to_owned).collect();
            let i = 1 + rng.below(fields.len().saturating_sub(1).max(1));
            let values = [
                "9999.9",
                "-1",
                "360.0",
                "999999.99",
                "",
                "NaN",
                "inf",
                "1e9",
                "61",
                "X",
                "-0",
                "9100.0000",
                "18100.0000",
                "246060",
                "320299",
                "00",
                "6060.5",
            ];
            if i < fields.len() {
                fields[i] = values[rng.below(values.len())].to_owned();
            }
            resum(fields.join(",").into_bytes())
        }
        6 => {
            // A time going back: a line of an earlier epoch.
            if old.is_empty() {
                line
            } else {
                old[rng.below(old.len())].clone()
            }
        }
        7 => {
            // Random printable garbage with a correct checksum.
            let n = 5 + rng.below(60);
            let mut l = vec![b'$'];
            l.extend((0..n).map(|_| 0x20 + (rng.next() % 95) as u8));
            resum(l)
        }
        _ => line, // unchanged
    }
}

#[test]
fn a_million_fuzzed_lines_are_counted_and_nothing_invalid_gets_out() {
    let mut rng = Rng(0x5eed_1234_abcd_0001);
    let mut a = Assembler::new(Config::default());
    let mut fed = 0u64;
    let mut out = 0u64;
    let mut last_t = 0u64;
    let mut old: Vec<Vec<u8>> = Vec::new();
    let check = |s: AidingSample, last_t: &mut u64| {
        assert!(s.validate().is_ok(), "{s:?}");
        assert!(s.t_ns > *last_t, "{} after {}", s.t_ns, *last_t);
        *last_t = s.t_ns;
    };
    let mut k = 0u64;
    while fed < 1_000_000 {
        let lines = epoch(k);
        for good in &lines {
            let line = mutate(&mut rng, good, &old);
            if let Some(s) = a.line(&line, 0) {
                check(s, &mut last_t);
                out += 1;
            }
            fed += 1;
        }
        if old.len() < 256 {
            old.extend(lines);
        } else {
            let i = rng.below(old.len());
            old[i] = lines[rng.below(lines.len())].clone();
        }
        k += 1;
    }
    if let Some(s) = a.flush() {
        check(s, &mut last_t);
        out += 1;
    }
    let c = *a.counters();
    assert_eq!(c.lines, fed);
    assert_eq!(
        c.lines,
        c.accepted + c.ignored + c.rejected_total(),
        "{}",
        c.summary()
    );
    assert_eq!(c.published, out);
    for r in [
        Reject::BadChecksum,
        Reject::Malformed,
        Reject::Overlong,
        Reject::OutOfRange,
        Reject::TimeBackwards,
    ] {
        assert!(c.rejected[r.index()] > 1000, "{:?}: {}", r, c.summary());
    }
    // Most epochs keep enough good lines to be published.
    assert!(out > k / 2, "{out} of {k}: {}", c.summary());
    println!("{fed} lines, {k} epochs: {}", c.summary());
}
