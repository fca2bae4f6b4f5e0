"""
A user-space Ethernet hub that drops a share of the frames: packet loss without netem.

Usage: lossy_hub.py OUTPUT_JSON LOSS_PERCENT SEED INTERFACE... Forwards every frame that
arrives on one interface to all the others. Loss is off until SIGUSR1; from then on each frame is
dropped with probability LOSS_PERCENT / 100. Until SIGINT or SIGTERM; then writes what it saw,
as sniff.py does, plus {"forwarded": n, "dropped": n} counted since SIGUSR1. Needs root
(packet sockets); run it in the namespace that owns the interfaces.
"""

import json
import random
import select
import signal
import socket
import sys

from sniff import count_frame, ETH_P_ALL, ETH_P_IP

PACKET_OUTGOING = 4
UDP = 17


def clear_udp_checksum(frame):
    """
    Return the frame with its UDP checksum set to 0 (none), when it is an IPv4 UDP datagram.

    A datagram sent on a veth carries only a partial checksum (the offload is never done on a
    virtual link); forwarded from a packet socket it would arrive invalid and be dropped.
    """
    if int.from_bytes(frame[12:14], 'big') != ETH_P_IP or frame[23] != UDP:
        return frame
    if int.from_bytes(frame[20:22], 'big') & 0x1fff:
        return frame   # a later fragment: no UDP header in it
    header_length = (frame[14] & 0x0f) * 4
    checksum_at = 14 + header_length + 6
    return frame[:checksum_at] + b'\x00\x00' + frame[checksum_at + 2:]


def main(output_path, loss_percent, seed, interfaces):
    stopped, lossy = [], []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stopped.append(True))
    signal.signal(signal.SIGUSR1, lambda *_: lossy.append(True))
    generator = random.Random(seed)
    ports = {}
    for interface in interfaces:
        sock = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
        sock.bind((interface, 0))
        ports[sock] = interface
    ipv4, other = {}, {}
    forwarded = dropped = 0
    print('forwarding', flush=True)
    while not stopped:
        try:
            ready, _, _ = select.select(list(ports), [], [], 0.2)
        except InterruptedError:
            continue
        for sock in ready:
            frame, address = sock.recvfrom(65535)
            if address[2] == PACKET_OUTGOING:
                continue   # what this hub sent out itself
            count_frame(frame, ipv4, other)
            if lossy and generator.random() * 100.0 < loss_percent:
                dropped += 1
                continue
            frame = clear_udp_checksum(frame)
            for port in ports:
                if port is not sock:
                    port.send(frame)
            forwarded += bool(lossy)
    with open(output_path, 'w') as output:
        json.dump({'ipv4': ipv4, 'other': other, 'forwarded': forwarded, 'dropped': dropped},
                  output)


if __name__ == '__main__':
    if len(sys.argv) < 6:
        sys.exit(__doc__)
    main(sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), sys.argv[4:])
