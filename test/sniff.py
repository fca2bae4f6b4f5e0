"""
Count the IPv4 destinations of every frame on one interface until SIGINT or SIGTERM.

Usage: sniff.py INTERFACE OUTPUT_JSON. Writes {"ipv4": {"destination protocol": frames},
"other": {ethertype: frames}}. Needs root (a packet socket); run it inside the namespace that
owns the interface.
"""

import json
import signal
import socket
import sys

ETH_P_ALL = 0x0003
ETH_P_IP = 0x0800
PROTOCOLS = {1: 'icmp', 2: 'igmp', 6: 'tcp', 17: 'udp'}


def count_frame(frame, ipv4, other):
    """Count an Ethernet frame: by IPv4 destination and protocol, or else by ethertype."""
    ethertype = int.from_bytes(frame[12:14], 'big')
    if ethertype == ETH_P_IP and len(frame) >= 34:
        key = f'{socket.inet_ntoa(frame[30:34])} {PROTOCOLS.get(frame[23], frame[23])}'
        ipv4[key] = ipv4.get(key, 0) + 1
    else:
        other[hex(ethertype)] = other.get(hex(ethertype), 0) + 1


def main(interface, output_path):
    stopped = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stopped.append(True))
    sock = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
    sock.bind((interface, 0))
    sock.settimeout(0.2)
    ipv4, other = {}, {}
    print('sniffing', flush=True)
    while not stopped:
        try:
            frame = sock.recv(65535)
        except (socket.timeout, InterruptedError):
            continue
        count_frame(frame, ipv4, other)
    with open(output_path, 'w') as output:
        json.dump({'ipv4': ipv4, 'other': other}, output)


if __name__ == '__main__':
    main(sys.argv[1], sys.argv[2])
