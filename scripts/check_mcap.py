#!/usr/bin/env python3
"""An independent reader of SSGC recordings: PyPI's `mcap` package, with `mcap-protobuf-support`
(Google's protobuf runtime) for protobuf channels (pip install mcap mcap-protobuf-support).

Reads every message of FILE.mcap in file order and decodes it from its channel's schema alone:
protobuf messages through the schema's FileDescriptorSet, JSON messages as JSON. Checks that
`publish_time` is the sample's `t_ns` and prints one line per channel:

    ssgc/esg count=18000 first_t_ns=1774051200000000000 last_t_ns=1774051379990000000

Exit codes: 0 read to the end; 1 a check failed; 2 the file cannot be read.
"""

import json
import sys

from mcap.decoder import DecoderFactory
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory


class JsonDecoderFactory(DecoderFactory):
    """JSON messages with a JSON Schema, as dicts."""

    def decoder_for(self, message_encoding, schema):
        if message_encoding == "json" and schema is not None and schema.encoding == "jsonschema":
            return json.loads
        return None


def t_ns_of(channel, decoded):
    """The sample's t_ns."""
    if channel.message_encoding == "json":
        return decoded["t_ns"]
    return decoded.t_ns


def main(path):
    counts = {}
    try:
        with open(path, "rb") as f:
            factories = [ProtobufDecoderFactory(), JsonDecoderFactory()]
            reader = make_reader(f, decoder_factories=factories)
            for schema, channel, message, decoded in reader.iter_decoded_messages(
                log_time_order=False
            ):
                if schema is None:
                    print(f"{channel.topic}: no schema", file=sys.stderr)
                    return 1
                t_ns = t_ns_of(channel, decoded)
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
    except Exception as e:  # the mcap and protobuf packages raise their own types; one line either way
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
