//! `ssgc-import --esg FILE.csv --aiding FILE.csv --out FILE.mcap` (or `--csv DIR` for
//! `DIR/esg.csv` and `DIR/aiding.csv`): an instrument log in the CSV layout of
//! `docs/recording.md` into a recording that `ssgc-replay` publishes.
//!
//! Exit codes: 0 written; 1 the output cannot be written; 2 usage error or a malformed input
//! (one line naming the file, line and column).

use std::path::PathBuf;
use std::process::ExitCode;

use ssgc_recorder::import::{merge, parse_aiding, parse_esg, ImportError};
use ssgc_recorder::{Compression, Kind, RecordingWriter};

const USAGE: &str =
    "usage: ssgc-import (--esg FILE.csv --aiding FILE.csv | --csv DIR) --out FILE.mcap";

struct Cli {
    esg: PathBuf,
    aiding: PathBuf,
    out: PathBuf,
}

fn parse_args() -> Result<Option<Cli>, String> {
    let mut args = std::env::args().skip(1);
    let (mut esg, mut aiding, mut out, mut dir) = (None, None, None, None::<PathBuf>);
    while let Some(arg) = args.next() {
        let mut value = |name: &str| {
            args.next()
                .map(PathBuf::from)
                .ok_or(format!("{name} needs a value"))
        };
        match arg.as_str() {
            "--esg" => esg = Some(value("--esg")?),
            "--aiding" => aiding = Some(value("--aiding")?),
            "--csv" => dir = Some(value("--csv")?),
            "--out" => out = Some(value("--out")?),
            "-h" | "--help" => return Ok(None),
            other => return Err(format!("unknown option {other:?}")),
        }
    }
    if let Some(dir) = dir {
        esg.get_or_insert(dir.join("esg.csv"));
        aiding.get_or_insert(dir.join("aiding.csv"));
    }
    Ok(Some(Cli {
        esg: esg.ok_or("--esg FILE.csv (or --csv DIR) is required")?,
        aiding: aiding.ok_or("--aiding FILE.csv (or --csv DIR) is required")?,
        out: out.ok_or("--out FILE.mcap is required")?,
    }))
}

fn open(path: &PathBuf) -> Result<std::fs::File, ImportError> {
    std::fs::File::open(path).map_err(|e| ImportError::Read {
        file: path.display().to_string(),
        detail: e.to_string(),
    })
}

fn main() -> ExitCode {
    let cli = match parse_args() {
        Ok(Some(cli)) => cli,
        Ok(None) => {
            println!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("ssgc-import: {e}\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    let parsed = open(&cli.esg)
        .and_then(|f| parse_esg(&cli.esg.display().to_string(), f))
        .and_then(|esg| {
            let aiding = open(&cli.aiding)
                .and_then(|f| parse_aiding(&cli.aiding.display().to_string(), f))?;
            Ok((esg, aiding))
        });
    let (esg, aiding) = match parsed {
        Ok(v) => v,
        Err(e) => {
            eprintln!("ssgc-import: {e}");
            return ExitCode::from(2);
        }
    };
    let written = (|| {
        let mut w = RecordingWriter::create(&cli.out, Compression::Zstd, "ssgc-import")?;
        w.add(Kind::Esg)?;
        w.add(Kind::Aiding)?;
        for sample in merge(&esg, &aiding) {
            // No receive time in a log: the time of validity stands for it.
            w.write(&sample, sample.t_ns())?;
        }
        w.finish()
    })();
    match written {
        Ok(bytes) => {
            println!(
                "imported {} esg and {} aiding samples into {} ({bytes} bytes)",
                esg.len(),
                aiding.len(),
                cli.out.display()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("ssgc-import: {e}");
            ExitCode::from(1)
        }
    }
}
