#!/usr/bin/env python3
"""Reads prism-topomap's MCAP output with third-party readers (not part of `cargo test`).

    pip install rosbags mcap mcap-ros2-support zstandard
    prism-topomap convert LOG intel.mcap
    prism-topomap map LOG --out out --mcap-out run.mcap
    python3 scripts/check_mcap.py intel.mcap run.mcap

A ROS 2 bag (profile ros2) is read with rosbags (every message deserialized) and with
mcap-ros2-support; a Foxglove file (JSON messages) with the mcap reader, every message parsed
as JSON. Prints the topics with their schemas and counts; exits non-zero on any failure.
"""
import json
import sys
from collections import Counter
from pathlib import Path

from mcap.reader import make_reader


def check_ros2(path):
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        counts = Counter()
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            counts[(connection.topic, connection.msgtype)] += 1
    print(f"{path} (rosbags):")
    for (topic, msgtype), count in sorted(counts.items()):
        print(f"  {topic:15} {msgtype:30} {count}")
    with open(path, "rb") as stream:
        decoded = sum(1 for _ in make_reader(stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    print(f"{path} (mcap-ros2-support): {decoded} messages decoded")
    assert decoded == sum(counts.values())


def check_json(path):
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        counts = Counter()
        for schema, channel, message in reader.iter_messages():
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            json.loads(message.data)
            counts[(channel.topic, schema.name)] += 1
    print(f"{path} (mcap, {len(summary.chunk_indexes)} chunks, {summary.chunk_indexes[0].compression or 'stored'}):")
    for (topic, schema), count in sorted(counts.items()):
        print(f"  {topic:15} {schema:25} {count}")
        assert summary.statistics.channel_message_counts[
            next(i for i, c in summary.channels.items() if c.topic == topic)
        ] == count


def main():
    for name in sys.argv[1:]:
        path = Path(name)
        with open(path, "rb") as stream:
            profile = make_reader(stream).get_header().profile
        if profile == "ros2":
            check_ros2(path)
        else:
            check_json(path)


if __name__ == "__main__":
    main()
