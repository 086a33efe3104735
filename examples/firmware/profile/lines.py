import sys, subprocess, collections, re
agg_file, elf = sys.argv[1], sys.argv[2]
rows = [l.split() for l in open(agg_file)]
addrs = sorted(set(r[1] for r in rows))
p = subprocess.run(['llvm-addr2line', '-f', '-i', '-C', '-e', elf] + ['0x' + a for a in addrs], capture_output=True, text=True)
# output: per address, pairs of (func, file:line) lines, inlined frames innermost first; blank-separated? use --output-style? parse by re-running per address is slow; use addresses delimiter
frames = {}
out = subprocess.run(['llvm-addr2line', '-f', '-i', '-C', '-a', '-e', elf] + ['0x' + a for a in addrs], capture_output=True, text=True).stdout.split('\n')
cur = None; buf = []
for l in out:
    if re.match(r'^0x[0-9a-f]+$', l):
        if cur: frames[cur] = buf
        cur = l[2:].lstrip('0') or '0'; buf = []
    elif l:
        buf.append(l)
if cur: frames[cur] = buf
def key(a, depth):
    f = frames.get(a.lstrip('0'), [])
    pairs = [(f[i], f[i+1]) for i in range(0, len(f) - 1, 2)]
    # innermost wsnav frame (file in wsnav-core), plus `depth` outer ones
    ws = [(fn, loc) for fn, loc in pairs if 'wsnav-core' in loc or 'wsnav_core' in fn]
    if not ws: return pairs[0][1].split('/')[-1] if pairs else '?'
    sel = ws[:1 + depth] if depth >= 0 else ws[::-1][:-depth]
    if depth == 99: sel = ws
    return ' < '.join(re.sub(r'^.*/src/', '', loc) + ' ' + re.sub(r'<.*?>', '', fn).split('::')[-1] for fn, loc in sel)
depth = int(sys.argv[3]) if len(sys.argv) > 3 else 0
kind = sys.argv[4] if len(sys.argv) > 4 else None
agg = collections.defaultdict(collections.Counter)
for k, a, n in rows:
    if kind and k != kind: continue
    agg[k][key(a, depth)] += int(n)
for k in agg:
    print(k, sum(agg[k].values()) / 50)
    for name, c in agg[k].most_common(int(sys.argv[5]) if len(sys.argv) > 5 else 40):
        print(f'  {c/50:8.1f} {name[:200]}')
