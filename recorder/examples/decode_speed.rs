//! Decode throughput of a recording: `cargo run --release -p ssgc-recorder --example decode_speed
//! -- FILE.mcap [rounds] [decode]`. Times the replay's two passes over the inputs (the structure
//! check of `headers_of`, the typed decode of `entries_of`) and a full pass over every topic;
//! with `decode`, the typed decode alone (for callgrind). `decode_speed FILE.mcap rewrite OUT.mcap
//! protobuf|json zstd|lz4|none` writes the same messages (log and publish times kept) in
//! another encoding and compression, for the size table of `docs/recording.md`.

use std::time::Instant;

use ssgc_recorder::{Compression, Encoding, Kind, Recording, RecordingWriter};

/// Copies every message of `recording` into `out`, in file order, with the outputs' chunks
/// apart as the recorder writes them.
fn rewrite(
    recording: &Recording,
    mut args: impl Iterator<Item = String>,
) -> Result<(), Box<dyn std::error::Error>> {
    let usage = "rewrite OUT.mcap protobuf|json zstd|lz4|none";
    let out = args.next().ok_or(usage)?;
    let encoding = args
        .next()
        .as_deref()
        .and_then(Encoding::parse)
        .ok_or(usage)?;
    let compression = args
        .next()
        .as_deref()
        .and_then(Compression::parse)
        .ok_or(usage)?;
    let mut w =
        RecordingWriter::create_encoded(out.as_ref(), compression, encoding, "decode_speed")?;
    for entry in recording.entries() {
        let entry = entry?;
        w.write(&entry.sample, entry.log_time_ns)?;
    }
    let bytes = w.finish()?;
    println!("{out}: {bytes} bytes");
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .ok_or("usage: decode_speed FILE.mcap [rounds]")?;
    let recording_path = path.clone();
    let first = args.next();
    if first.as_deref() == Some("rewrite") {
        return rewrite(&Recording::open(recording_path.as_ref())?, args);
    }
    let rounds: usize = first.map_or(Ok(3), |r| r.parse())?;
    let decode_only = args.next().as_deref() == Some("decode");
    let recording = Recording::open(path.as_ref())?;
    if decode_only {
        let t = Instant::now();
        let inputs = recording.entries_of(&Kind::INPUTS).count();
        println!(
            "entries_of(inputs) {inputs} in {:.3} s",
            t.elapsed().as_secs_f64()
        );
        return Ok(());
    }
    println!("{path}: indexed {}", recording.is_indexed());
    for round in 0..rounds {
        let t = Instant::now();
        let headers = recording.headers_of(&Kind::INPUTS).count();
        let scan = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let inputs = recording.entries_of(&Kind::INPUTS).count();
        let decode = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let all = recording.headers().count();
        let every = t.elapsed().as_secs_f64();
        println!(
            "round {round}: headers_of(inputs) {headers} in {scan:.3} s, entries_of(inputs) \
             {inputs} in {decode:.3} s, headers() {all} in {every:.3} s"
        );
    }
    Ok(())
}
