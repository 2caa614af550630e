"""Reads an nncomp MCAP recording with the `mcap` and `mcap-ros2-support`
packages from PyPI (a reader that shares no code with nncomp) and prints
one JSON object: per topic the message count, whether the log times
increase, and a few decoded fields (of the standard `/joint_states` and
`/wrench` too, which the ROS 2 decoder reads through their nested
`std_msgs/Header`); plus the recording's metadata.

    python3 tests/python/read_mcap.py FILE
"""

import json
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def stamp_ns(header):
    """A std_msgs/Header's stamp in ns since the epoch."""
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def main(path):
    topics = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            t = topics.setdefault(
                channel.topic,
                {"schema": schema.name, "count": 0, "increasing": True, "last": None, "fields": {}},
            )
            if t["last"] is not None and message.log_time <= t["last"]:
                t["increasing"] = False
            t["last"] = message.log_time
            t["count"] += 1
            if channel.topic == "/telemetry":
                t["fields"].setdefault("time_s", []).append(decoded.time_s)
                t["fields"].setdefault("u_nm", []).append(list(decoded.u_nm))
                t["fields"].setdefault("lambda_n", []).append(decoded.lambda_n)
            elif channel.topic == "/joint_state":
                t["fields"].setdefault("sequence", []).append(decoded.sequence)
                t["fields"].setdefault("q_rad", []).append(list(decoded.q_rad))
            elif channel.topic == "/torque_command":
                t["fields"].setdefault("torque_nm", []).append(list(decoded.torque_nm))
            elif channel.topic == "/timing":
                t["fields"].setdefault("cycles", []).append(decoded.cycles)
            elif channel.topic == "/joint_states":
                f = t["fields"]
                f.setdefault("name", []).append(list(decoded.name))
                f.setdefault("position", []).append(list(decoded.position))
                f.setdefault("effort", []).append(list(decoded.effort))
                f.setdefault("stamp_ns", []).append(stamp_ns(decoded.header))
            elif channel.topic == "/wrench":
                f = t["fields"]
                w = decoded.wrench
                f.setdefault("frame_id", []).append(decoded.header.frame_id)
                f.setdefault("force", []).append([w.force.x, w.force.y, w.force.z])
                f.setdefault("torque", []).append([w.torque.x, w.torque.y, w.torque.z])
                f.setdefault("stamp_ns", []).append(stamp_ns(decoded.header))
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    for t in topics.values():
        del t["last"]
    print(json.dumps({"topics": topics, "metadata": metadata}))


if __name__ == "__main__":
    main(sys.argv[1])
