#!/usr/bin/env python3
"""Charge a QEMU `-d in_asm,exec,nochain -icount shift=0` log's instructions to the firmware
trace's pushes, and within GNSS pushes to code addresses (README.md). A block that reads
SysTick is rewound at the read (`cpu_io_recompile: rewound execution of TB to X`): its
instructions before X ran, and each such line is one read; the replay's last 2 x pushes reads
bracket the pushes in the order of the trace's `trace FILTER KIND N` lines."""
import re, sys, collections, bisect
log, dis, out = sys.argv[1], sys.argv[2], sys.argv[3]
reads = set(); cur = None
for line in open(dis):
    m = re.match(r'^([0-9a-f]+) <(.*)>:', line)
    if m: cur = m.group(2); continue
    m = re.match(r'^\s+([0-9a-f]+):\s+(\S+)\s+(.*)', line)
    if m and cur and 'main' in cur and re.match(r'ldr(\.w)?$', m.group(2)) and m.group(3).endswith('[r9]'):
        reads.add(int(m.group(1), 16))
syms = []
for line in open(dis):
    m = re.match(r'^([0-9a-f]+) <(.*)>:', line)
    if m and not m.group(2).startswith('$'): syms.append((int(m.group(1), 16), m.group(2)))
syms.sort(); st = [s for s, _ in syms]
LIB = re.compile(r'compiler_builtins|__aeabi|libm|^f(max|min)|^(sin|cos|sqrt|atan|hypot|fmod|mem)')
islib = {}
def lib(a):
    i = bisect.bisect_right(st, a) - 1
    if i not in islib: islib[i] = bool(LIB.search(syms[i][1]))
    return islib[i]
caller = [0]
kinds = [l.split()[2] for l in open(out) if l.startswith('trace ')]
tb = {}; counts = collections.Counter(); nreads = 0
last = None  # (pc, block) of the last Trace, not yet committed
def commit(b):
    global nreads
    for a in b:
        if lib(a):
            counts[(nreads, caller[0])] += 1
        else:
            caller[0] = a
            counts[(nreads, a)] += 1
with open(log) as f:
    block = None; pend = None
    for line in f:
        if line.startswith('cpu_io_recompile: rewound execution of TB to '):
            x = int(line.rsplit(' ', 1)[1], 16)
            if last is not None:
                b = last[1]; commit(b[:b.index(x)] if x in b else b); last = None
            nreads += 1
            continue
        if line.startswith('IN:'):
            block = []; continue
        if block is not None:
            m = re.match(r'^0x([0-9a-f]+):', line)
            if m: block.append(int(m.group(1), 16)); continue
            if line.strip() == '':
                pend = block; block = None
                continue
        if line.startswith('Trace'):
            host = line.split()[2]; pc = int(line.split('/')[1], 16)
            if pend is not None: tb[host] = pend; pend = None
            if last is not None: commit(last[1])
            last = (pc, tb[host])
    if last is not None: commit(last[1])
print('reads', nreads, 'pushes', len(kinds), file=sys.stderr)
base = nreads - 2 * len(kinds)
agg = collections.Counter(); per_kind = collections.Counter()
for (r, a), n in counts.items():
    i = r - base - 1
    if i < 0 or i % 2 == 1 or i // 2 >= len(kinds): continue
    k = kinds[i // 2]; per_kind[k] += n
    if k in ('fix', 'velocity'): agg[(k, a)] += n
nk = collections.Counter(kinds)
for k, n in per_kind.items(): print(k, n, 'per push', n / nk[k], file=sys.stderr)
with open(sys.argv[4] if len(sys.argv) > 4 else '/tmp/fw8-agg.txt', 'w') as f:
    for (k, a), n in sorted(agg.items()): f.write(f'{k} {a:x} {n}\n')
