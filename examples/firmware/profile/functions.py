import re, bisect, collections, subprocess, sys
dis, aggf = sys.argv[1], sys.argv[2]
syms=[]
for line in open(dis):
    m = re.match(r'^([0-9a-f]+) <(.*)>:', line)
    if m and not m.group(2).startswith('$'): syms.append((int(m.group(1),16), m.group(2)))
syms.sort(); st=[s for s,_ in syms]
def sym(a):
    i=bisect.bisect_right(st,a)-1; return syms[i][1]
agg=collections.defaultdict(collections.Counter)
for line in open(aggf):
    k,a,n=line.split(); agg[k][sym(int(a,16))]+=int(n)
allnames = list(set(n for k in agg for n in agg[k]))
out = subprocess.run(['llvm-cxxfilt'], input='\n'.join(allnames), capture_output=True, text=True).stdout.split('\n')
dem={n: re.sub(r'::h[0-9a-f]{16}$','',d) for n,d in zip(allnames,out)}
for k in agg:
    tot=sum(agg[k].values()); print(k, tot/50)
    for n,c in agg[k].most_common(25): print(f'  {c/50:8.1f} {dem[n][:160]}')
