//! The SSGC's ship interfaces: NMEA 0183 (IEC 61162-1) and gpsd.
//!
//! | module | holds |
//! |---|---|
//! | [`sentence`] | framing, checksum, a fixed-buffer sentence writer |
//! | [`parse`] | GGA/RMC/VTG/ZDA/GST/HDT/THS/HDG → checked values, rejection reasons |
//! | [`aiding`] | checked values → `AidingSample`s (epochs, dates, counters) |
//! | [`encode`] | attitude → HDT/THS/ROT/PHTRO; aiding → GGA/RMC/VTG/ZDA/GST/HDT/HDG |
//! | [`gpsd`] | gpsd JSON (TPV, ATT) → the same values |
//! | [`link`] | sources and destinations: `udp:`, `tcp:`, `serial:`, `file:`, `gpsd:`, `-` |

pub mod aiding;
pub mod encode;
pub mod gpsd;
pub mod link;
pub mod parse;
pub mod sentence;
