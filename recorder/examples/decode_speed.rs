//! Decode throughput of a recording: `cargo run --release -p ssgc-recorder --example decode_speed
//! -- FILE.mcap [rounds] [decode]`. Times the replay's two passes over the inputs (the structure
//! check of `headers_of`, the typed decode of `entries_of`) and a full pass over every topic;
//! with `decode`, the typed decode alone (for callgrind).

use std::time::Instant;

use ssgc_recorder::{Kind, Recording};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .ok_or("usage: decode_speed FILE.mcap [rounds]")?;
    let rounds: usize = args.next().map_or(Ok(3), |r| r.parse())?;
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
