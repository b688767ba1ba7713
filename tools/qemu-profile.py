#!/usr/bin/env python3
"""A sampling profile of a bare-metal program under QEMU.

Starts QEMU halted with its gdb stub, then interrupts the guest at a fixed
host interval, reads pc and lr over the GDB remote protocol, and resumes.
Prints, per function of the ELF's symbol table, the share of samples whose
pc lies in it ("self") and, for samples in the software floating-point
routines and libm (leaf functions, so lr is their caller), the share
charged to the calling function ("with callees' soft float").

Usage: qemu-profile.py ELF [--machine M] [--interval S] [--top N]
        [--] [extra qemu arguments]

Samples are taken in host time, so they weigh instructions by QEMU's cost of
emulating them; with the instruction counts of `make embedded` they say
where the instructions go, not how many there are. Needs qemu-system-arm and
binutils' nm and addr2line (which read ARM ELF files too), both installed by
tools/setup.sh.
"""

import argparse
import bisect
import socket
import subprocess
import sys
import time
from collections import Counter

SOFT = ("__aeabi_", "__adddf3", "__subdf3", "__muldf3", "__divdf3",
        "__eqdf2", "__ledf2", "__gedf2", "__ltdf2", "__gtdf2", "__nedf2",
        "__unorddf2", "__floatsidf", "__floatunsidf", "__floatdidf",
        "__fixdfsi", "__fixunsdfsi", "__extendsfdf2", "__truncdfsf2",
        "compiler_builtins", "libm")


STACK_WORDS = 24


def symbols(elf):
    out = subprocess.run(["nm", "--defined-only", "-n", "-C", "-S", elf],
                         check=True, capture_output=True, text=True).stdout
    table = []
    for line in out.splitlines():
        parts = line.split(maxsplit=3)
        if len(parts) == 4 and parts[2] in "tTwW":
            table.append((int(parts[0], 16) & ~1, int(parts[1], 16), parts[3]))
    table.sort()
    return table


def lookup(table, starts, addr):
    i = bisect.bisect_right(starts, addr) - 1
    if i >= 0 and addr < table[i][0] + max(table[i][1], 2):
        return table[i][2]
    return "?"


class Stub:
    def __init__(self, port):
        for _ in range(100):
            try:
                self.s = socket.create_connection(("127.0.0.1", port))
                self.s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                break
            except OSError:
                time.sleep(0.05)
        else:
            sys.exit("qemu-profile: no gdb stub")
        self.buf = b""

    def send(self, data):
        cs = sum(data.encode()) % 256
        self.s.sendall(f"${data}#{cs:02x}".encode())

    def packet(self):
        while True:
            while b"#" not in self.buf or len(self.buf) < self.buf.index(b"#") + 3:
                chunk = self.s.recv(65536)
                if not chunk:
                    return None
                self.buf += chunk
            start = self.buf.find(b"$")
            end = self.buf.index(b"#", start)
            data = self.buf[start + 1:end].decode()
            self.buf = self.buf[end + 3:]
            self.s.sendall(b"+")
            return data

    def ask(self, data):
        self.send(data)
        return self.packet()


def word(hexs, i):
    return int.from_bytes(bytes.fromhex(hexs[8 * i:8 * i + 8]), "little")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("elf")
    ap.add_argument("--machine", default="mps2-an386")
    ap.add_argument("--interval", type=float, default=0.005)
    ap.add_argument("--top", type=int, default=30)
    ap.add_argument("--port", type=int, default=12345)
    ap.add_argument("--lines", metavar="PATH_PART",
                    help="also by source line (the ELF needs line tables): "
                    "the innermost inlined frame whose file contains PATH_PART")
    ap.add_argument("qemu", nargs="*")
    a = ap.parse_args()
    table = symbols(a.elf)
    starts = [t[0] for t in table]
    qemu = subprocess.Popen(
        ["qemu-system-arm", "-M", a.machine, "-nographic", "-monitor", "none",
         "-serial", "none", "-chardev", "null,id=out",
         "-semihosting-config", "enable=on,target=native,chardev=out",
         "-gdb", f"tcp::{a.port}", "-S", "-kernel", a.elf] + a.qemu,
        stdout=subprocess.DEVNULL)
    stub = Stub(a.port)
    stub.s.sendall(b"+")
    own, charged, sites = Counter(), Counter(), Counter()
    samples = 0
    stub.send("c")
    try:
        while True:
            time.sleep(a.interval)
            stub.s.sendall(b"\x03")
            reply = stub.packet()
            if reply is None or reply.startswith(("W", "X")):
                break
            regs = stub.ask("g")
            if regs is None or len(regs) < 128:
                break
            pc, lr, sp = word(regs, 15), word(regs, 14), word(regs, 13)
            f = lookup(table, starts, pc)
            own[f] += 1
            caller = f
            if f.startswith(SOFT):
                # The first Thumb return address into other code: lr, or
                # one the routine pushed (its own code may reuse lr).
                stack = stub.ask(f"m{sp:x},{4 * STACK_WORDS:x}") or ""
                words = [lr] + [word(stack, i) for i in range(len(stack) // 8)]
                caller, site = "?", None
                for w in words:
                    g = lookup(table, starts, w & ~1) if w & 1 else "?"
                    if g != "?" and not g.startswith(SOFT):
                        caller, site = g, (w & ~1) - 2
                        break
            else:
                site = pc
            charged[caller] += 1
            if site is not None:
                sites[site] += 1
            samples += 1
            stub.send("c")
    except (ConnectionError, OSError):
        pass
    qemu.kill()
    print(f"{samples} samples")
    print("self %  function")
    for f, n in own.most_common(a.top):
        print(f"{100 * n / samples:6.2f}  {f}")
    print("\nwith callees' soft float %  function")
    for f, n in charged.most_common(a.top):
        print(f"{100 * n / samples:6.2f}  {f}")
    if a.lines:
        by_line = source_lines(a.elf, sites, a.lines)
        print("\nby source line (with callees' soft float) %  line")
        for f, n in by_line.most_common(a.top):
            print(f"{100 * n / samples:6.2f}  {f}")


def source_lines(elf, sites, part):
    """Sample counts per source line: each address's innermost inlined frame
    in a file whose path contains `part`."""
    addrs = list(sites)
    out = subprocess.run(["addr2line", "-e", elf, "-i", "-a"],
                         input="\n".join(f"0x{x:x}" for x in addrs),
                         check=True, capture_output=True, text=True).stdout
    by_line, current, chosen = Counter(), None, {}
    for line in out.splitlines():
        if line.startswith("0x"):
            current = int(line, 16)
        elif current is not None and current not in chosen and part in line:
            chosen[current] = line[line.index(part):]
    for x, n in sites.items():
        by_line[chosen.get(x, "?")] += n
    return by_line


if __name__ == "__main__":
    main()
