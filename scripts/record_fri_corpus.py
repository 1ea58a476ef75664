#!/usr/bin/env python3
"""Record the fuzz seeds of the FRI core: real fri-sim sessions of every FRI version.

For each protocol (fri1, fri2.5, fri2.7) it runs ``fri-sim --lockstep``
through a small UDP relay to the compiled core (which answers every message
with a zero command), so the session passes through MONITORING_WAIT/READY,
COMMANDING_WAIT, COMMANDING_ACTIVE and its end, and writes the robot's
datagrams to ``tests/data/fri_corpus/<protocol>.bin`` as
``[u32 LE length][datagram]`` records (the start, every state change, then one
in ``--every``).  ``src/fri_core/fuzz.cpp`` mutates these.

    python scripts/record_fri_corpus.py
"""

import argparse
import select
import socket
import struct
import subprocess
import sys
from pathlib import Path

from drake_energy_ctrl.stations.fri.codec import make_codec
from drake_energy_ctrl.stations.fri.config import FriConfig
from drake_energy_ctrl.stations.fri.core import FriCore

PROTOCOLS = ("fri1", "fri2.5", "fri2.7")


def record(protocol: str, seconds: float, every: int) -> list:
    core = FriCore(FriConfig(port=0, protocol=protocol))
    core.start()
    relay = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    relay.bind(("127.0.0.1", 0))
    core_address = ("127.0.0.1", core.local_port)
    robot = subprocess.Popen([
        sys.executable, "-m", "drake_energy_ctrl.fri_sim", "--client-port", str(relay.getsockname()[1]),
        "--protocol", protocol, "--lockstep", "--active-duration", str(seconds), "--command-delay", "0.05",
        "--wait-duration", "0.02", "--log-level", "WARNING", "--q0", "0,0.5,0,-1,0,1,0"])
    codec = make_codec(protocol)
    kept, last_state, robot_address, n = [], None, None, 0
    try:
        while True:
            ready, _, _ = select.select([relay], [], [], 0.5)
            if not ready:
                if robot.poll() is not None:
                    break
                continue
            data, source = relay.recvfrom(4096)
            if source == core_address:
                if robot_address is not None:
                    relay.sendto(data, robot_address)
                continue
            robot_address = source
            state = codec.decode_monitoring(data).session_state
            if n < 20 or state != last_state or n % every == 0:
                kept.append(data)
            last_state, n = state, n + 1
            relay.sendto(data, core_address)
    finally:
        if robot.poll() is None:
            robot.kill()
        robot.wait()
        relay.close()
        core.stop(0.0)
        core.close()
    return kept


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=0.5, help="commanding time per session, s")
    parser.add_argument("--every", type=int, default=5, help="keep one datagram in this many")
    parser.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "tests/data/fri_corpus"))
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for protocol in PROTOCOLS:
        kept = record(protocol, args.seconds, args.every)
        (out / f"{protocol}.bin").write_bytes(b"".join(struct.pack("<I", len(d)) + d for d in kept))
        print(f"{protocol}: {len(kept)} datagrams -> {out / (protocol + '.bin')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
