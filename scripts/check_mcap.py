#!/usr/bin/env python3
"""An independent reader of SSGC recordings: PyPI's `mcap` package (pip install mcap).

Reads every message of FILE.mcap in file order, decodes its JSON, checks that `publish_time`
is the sample's `t_ns` and that each channel's schema is a JSON Schema, and prints one line per
channel:

    ssgc/esg count=18000 first_t_ns=1774051200000000000 last_t_ns=1774051379990000000

Exit codes: 0 read to the end; 1 a check failed; 2 the file cannot be read.
"""

import json
import sys

from mcap.reader import make_reader


def main(path):
    counts = {}
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                if schema is None or schema.encoding != "jsonschema":
                    print(f"{channel.topic}: schema is not a JSON Schema", file=sys.stderr)
                    return 1
                sample = json.loads(message.data)
                t_ns = sample["t_ns"]
                if t_ns != message.publish_time:
                    print(
                        f"{channel.topic} message {message.sequence}: publish_time "
                        f"{message.publish_time} != t_ns {t_ns}",
                        file=sys.stderr,
                    )
                    return 1
                c = counts.setdefault(channel.topic, [0, t_ns, t_ns])
                c[0] += 1
                c[2] = t_ns
    except Exception as e:  # the mcap package raises its own types; one line either way
        print(f"{path}: {type(e).__name__}: {e}", file=sys.stderr)
        return 2
    for topic in sorted(counts):
        n, first, last = counts[topic]
        print(f"{topic} count={n} first_t_ns={first} last_t_ns={last}")
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print("usage: check_mcap.py FILE.mcap", file=sys.stderr)
        sys.exit(2)
    sys.exit(main(sys.argv[1]))
