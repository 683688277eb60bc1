#!/usr/bin/env python3
"""What a batch step of the fixed-step kernel executes, and a model of how the
core runs it (docs/benchmarks.md, seventh session). Development tool, x86-64
only; needs valgrind, objdump and Python 3.

  step_model.py trace BINARY OUT [LAW SIMS]   callgrind one profile_steps run
                                              (20,000 batch steps) and write the
                                              hot path of one step to OUT
  step_model.py memory TRACE                  its loads and stores by kind
  step_model.py simulate TRACE                cycles a step in the model
  step_model.py reschedule TRACE              the same for a list schedule of
                                              the step, longest chains first
  step_model.py chain TRACE                   the dependent chain from one step
                                              to the next (register and
                                              store-to-load dependences, no
                                              limit on the window) and the
                                              instructions on it
  step_model.py forwarding TRACE              loads that read what two stores
                                              wrote, or part of a wider store
                                              from another address (the store
                                              queue may not forward them)

SIMS `single` traces the single-run copy of the kernel (simulation 1 alone)
instead of a batch. FMA_LAT and MUL_LAT set the multiply-add and multiply
latencies of `chain` (default 5 and 4, the first machine's Zen 1; 4 and 3 on
a Zen 3).

BINARY is target/release/examples/profile_steps (built with debug info, as the
release profile does). The trace follows, from the most executed instruction
of the batch copy of run_lanes_fma, the branch directions that were taken more
often; it is one typical step, not an average. The model (simulate): in-order
dispatch of DISP macro-ops a cycle into a window of ROB, at most FPW
floating-point entries waiting to issue, out-of-order issue to two multiply
(and multiply-add) pipes, two add pipes, four for logic, two 128-bit loads
and one 128-bit store a cycle, with the latencies machine_costs measures
(multiply-add 5, multiply 4, add 3, load 7, store read back 9) and 13 and 20
cycles assumed for the division and the square root. Environment variables
ROB, FPW and DISP change the window (192, 60, 6).
"""
import collections
import heapq
import os
import re
import subprocess
import sys

STEPS = 20000


def trace(binary, out, law='paper', sims='1,2,3,4'):
    cg = out + '.callgrind'
    env = dict(os.environ, GEARDYN_PROFILE_STEPS=str(STEPS))
    single = sims == 'single'
    args = [law, '1'] if single else [law, sims, 'batch']
    subprocess.run(['valgrind', '--tool=callgrind', '--dump-instr=yes',
                    "--toggle-collect=*run_lanes_fma*", f'--callgrind-out-file={cg}',
                    binary, *args], env=env, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    counts = collections.Counter()
    instr = line = 0
    in_calls = False
    for raw in open(cg):
        s = raw.strip()
        if not s or s[0].isalpha() or s.startswith('#'):
            in_calls = s.startswith('calls=')
            continue
        parts = s.split()
        if len(parts) < 3:
            continue

        def upd(tok, cur):
            if tok == '*':
                return cur
            if tok[0] in '+-':
                v = int(tok[1:], 16) if tok[1:].startswith('0x') else int(tok[1:])
                return cur + v * (1 if tok[0] == '+' else -1)
            return int(tok, 0)
        instr = upd(parts[0], instr)
        line = upd(parts[1], line)
        if in_calls:
            in_calls = False
            continue
        counts[instr] += int(parts[2])
    # The batch copy is the larger of the run_lanes_fma symbols, the single
    # copy the smaller.
    syms = [l.split() for l in subprocess.run(['nm', '-S', binary], capture_output=True,
                                               text=True).stdout.splitlines()]
    pick = min if single else max
    lo, size = pick(((int(s[0], 16), int(s[1], 16)) for s in syms
                     if len(s) == 4 and 'run_lanes_fma' in s[3]), key=lambda x: x[1])
    dis = subprocess.run(['objdump', '-d', '--no-show-raw-insn', f'--start-address={lo}',
                          f'--stop-address={lo + size}', binary],
                         capture_output=True, text=True).stdout
    rows = {}
    for l in dis.splitlines():
        m = re.match(r'\s+([0-9a-f]+):\s+(.*)', l)
        if m:
            a = int(m.group(1), 16)
            rows[a] = [counts.get(a, 0) / STEPS, m.group(2).strip()]
    addrs = sorted(rows)
    nxt = {addrs[i]: addrs[i + 1] for i in range(len(addrs) - 1)}
    # Start at the first instruction executed once a step.
    start = next(a for a in addrs if 0.99 <= rows[a][0] <= 1.01)
    rem = {a: rows[a][0] for a in rows}
    a, path = start, []
    for _ in range(5000):
        c, ins = rows[a]
        rem[a] -= 1
        op = ins.split()[0]
        if op.startswith('j'):
            tgt = int(re.search(r'\s([0-9a-f]+)\s<', ins).group(1), 16)
            fall = nxt.get(a)
            if op == 'jmp':
                a = tgt
            else:
                a = tgt if (rem.get(tgt, 0), rows.get(tgt, [0])[0]) > \
                    (rem.get(fall, 0), rows.get(fall, [0])[0]) else fall
        else:
            if not op.startswith(('nop', 'call')):
                path.append(f'{a:x} ' + re.sub(r'#.*', '', ins).strip())
            a = nxt[a]
        if a == start:
            break
    open(out, 'w').write('\n'.join(path) + '\n')
    print(f'{len(path)} instructions in one step, written to {out}')


def read_trace(path):
    return [l.split(None, 1)[1].strip() for l in open(path) if l.strip()]


def operands(args):
    return [x.strip() for x in re.split(r',(?![^(]*\))', args)] if args else []


def memory(path):
    lines = read_trace(path)
    stored = set()
    for l in lines:
        op, _, args = l.partition(' ')
        ops = operands(args.strip())
        if ops and '(' in ops[-1] and op.startswith(('vmov', 'mov')) and 'rsp' in ops[-1]:
            stored.add(ops[-1])
    cost, cnt = collections.Counter(), collections.Counter()
    for l in lines:
        op, _, args = l.partition(' ')
        args = args.strip()
        if op.startswith('lea') or '(' not in args:
            continue
        ops = operands(args)
        mem = [x for x in ops if '(' in x][0]
        store = '(' in ops[-1] and op.startswith(('vmov', 'mov'))
        y = 'ymm' in args
        c = (2 if y else 1) if store else (0.5 if (op.startswith('vbroadcast') or not y) else 1)
        if 'rip' in mem:
            k = 'literal constant'
        elif 'rsp' in mem:
            k = 'spill or scratch' if mem in stored else 'constant of the lanes'
        else:
            k = 'state and tables'
        k = ('store ' if store else 'load  ') + k
        cost[k] += c
        cnt[k] += 1
    for k in sorted(cost):
        print(f'{k:32s} {cnt[k]:4d}  {cost[k]:6.1f} unit cycles')
    ld = sum(v for k, v in cost.items() if k.startswith('load'))
    st = sum(cnt[k] for k in cnt if k.startswith('store'))
    print(f'{st} stores take {2 * st} cycles of the store unit, a load goes beside each: '
          f'at least {max(2 * st, st + ld):.0f} cycles of loads and stores')


def lat(op):
    if re.match(r'vf(n)?m(add|sub)', op):
        return 5
    if op.startswith('vmul'):
        return 4
    if op.startswith(('vadd', 'vsub', 'vhadd', 'vcvt')):
        return 3
    if op.startswith('vdiv'):
        return 13
    if op.startswith('vsqrt'):
        return 20
    if op.startswith(('vround', 'vmovmsk')):
        return 4 if op.startswith('vround') else 3
    if op.startswith(('vextract', 'vinsert', 'vperm', 'vbroadcast', 'vmovddup', 'vshuf',
                      'vunpck', 'vpunpck')):
        return 2
    return 1


def regs(s):
    out = []
    for x in re.findall(r'%([xyz]mm\d+|r\w+|e\w+)', s):
        if 'mm' in x:
            out.append('v' + x[3:])
        else:
            m = {'eax': 'rax', 'ecx': 'rcx', 'edx': 'rdx', 'esi': 'rsi', 'edi': 'rdi',
                 'ebx': 'rbx', 'ebp': 'rbp'}.get(x, x)
            out.append(re.sub(r'^r(\d+)[dwb]$', r'r\1', m))
    return out


def parse(lines):
    prog = []
    for l in lines:
        op, _, args = l.partition(' ')
        args = args.strip()
        ops = operands(args)
        y = 'ymm' in args
        v = y or 'xmm' in args
        memops = [o for o in ops if '(' in o] if not op.startswith(('lea', 'nop')) else []
        store = bool(memops) and '(' in ops[-1] and op.startswith(('vmov', 'mov'))
        if op.startswith(('j', 'nop', 'call')):
            prog.append(dict(op=op, src=[], dst=[], mem=None, store=False, load=False, y=False,
                             lat=1, cls='int', mops=1, fp=False))
            continue
        if op.startswith(('cmp', 'test')):
            src, dst = [r for o in ops for r in regs(o)], []
        elif store:
            src, dst = regs(ops[0]) + regs(ops[-1]), []
        else:
            dst = regs(ops[-1]) if ops and '(' not in ops[-1] else []
            src = [r for o in ops[:-1] for r in regs(o)]
            if re.match(r'vf', op):
                src += dst
        src = [r for r in src if r not in ('rsp', 'rip')]
        load = bool(memops) and not store
        pure_load = load and op.startswith(('vmov', 'mov', 'vbroadcast', 'vmovddup'))
        if store or pure_load:
            cls = 'none'
        elif not v:
            cls = 'int'
        elif re.match(r'vf(n)?m', op) or op.startswith('vmul'):
            cls = 'fma'
        elif op.startswith(('vadd', 'vsub')):
            cls = 'add'
        elif op.startswith(('vdiv', 'vsqrt')):
            cls = 'div'
        else:
            cls = 'fplog'
        mem = memops[0].replace('(%r12)', '(buf)').replace('(%rax)', '(buf)') if memops else None
        prog.append(dict(op=op, src=src, dst=dst, mem=mem, store=store, load=load, y=y,
                         lat=lat(op), cls=cls, mops=2 if y else 1,
                         fp=cls in ('fma', 'add', 'fplog', 'div') or (v and (store or pure_load))))
    return prog


CAP = {'fma': 2, 'add': 2, 'fplog': 4, 'div': 2, 'ld': 2, 'st': 1, 'int': 4}


def run(prog, iters=8):
    """Cycles between the ends of successive steps (the program repeated)."""
    rob_size = int(os.environ.get('ROB', '192'))
    fp_window = int(os.environ.get('FPW', '60'))
    disp = int(os.environ.get('DISP', '6'))
    prod, memprod = {}, {}
    rob, waiting = collections.deque(), []
    cyc = n = robn = fpw = 0
    total = len(prog) * iters
    ends = {}
    div_busy = st_busy = 0
    while n < total or rob:
        r = 0
        while rob and rob[0]['fin'] is not None and rob[0]['fin'] <= cyc and r < 8:
            x = rob.popleft()
            robn -= x['i']['mops']
            r += 1
            if x['last']:
                ends[x['it']] = cyc
        d = 0
        while n < total and d < disp:
            ins = prog[n % len(prog)]
            if robn + ins['mops'] > rob_size or (ins['fp'] and fpw + ins['mops'] > fp_window):
                break
            rec = dict(i=ins, fin=None, deps=[prod[s] for s in ins['src'] if s in prod],
                       mdep=memprod.get(ins['mem']) if ins['load'] else None,
                       last=(n % len(prog)) == len(prog) - 1, it=n // len(prog))
            for s in ins['dst']:
                prod[s] = rec
            if ins['store']:
                memprod[ins['mem']] = rec
            rob.append(rec)
            waiting.append(rec)
            robn += ins['mops']
            if ins['fp']:
                fpw += ins['mops']
            n += 1
            d += ins['mops']
        used = collections.Counter()
        keep = []
        for w in waiting:
            ins = w['i']
            ok = all(p['fin'] is not None and p['fin'] <= cyc for p in w['deps'])
            if ok and w['mdep'] is not None:
                md = w['mdep']
                ok = md['fin'] is not None and md['fin'] + 9 - 7 <= cyc
            if not ok or (ins['cls'] == 'div' and div_busy > cyc) or \
                    (ins['store'] and st_busy > cyc):
                keep.append(w)
                continue
            k = 2 if ins['y'] else 1
            res = []
            if ins['load']:
                res.append(('ld', k))
            if ins['store']:
                res.append(('st', k))
            if ins['cls'] in CAP and ins['cls'] != 'div':
                res.append((ins['cls'], k if ins['cls'] != 'int' else 1))
            if not all(used[c] + q <= CAP[c] or c == 'st' for c, q in res):
                keep.append(w)
                continue
            for c, q in res:
                used[c] += q
            w['fin'] = cyc + (1 if ins['store'] else ins['lat'] + (7 if ins['load'] else 0))
            if ins['cls'] == 'div':
                div_busy = cyc + (8 if ins['y'] else 4)
            if ins['store']:
                st_busy = cyc + (2 if ins['y'] else 1)
            if ins['fp']:
                fpw -= ins['mops']
        waiting = keep
        cyc += 1
    ks = sorted(ends)
    d = [ends[ks[i]] - ends[ks[i - 1]] for i in range(1, len(ks))]
    return sum(d[-4:]) / 4


def renamed(prog, order):
    """The program in `order` with every register renamed to its producer (only
    true dependences left; loop-carried ones to the step's last writer)."""
    last_w = {}
    for i, ins in enumerate(prog):
        for d in ins['dst']:
            last_w[d] = i
    cur, out = {}, []
    for i, ins in enumerate(prog):
        src = [f'{s}_{cur[s]}' if s in cur else f'{s}_{last_w[s]}'
               for s in ins['src'] if s in cur or s in last_w]
        q = dict(ins)
        q['src'] = src
        q['dst'] = [f'{d}_{i}' for d in ins['dst']]
        for d in ins['dst']:
            cur[d] = i
        out.append(q)
    return [out[i] for i in order]


def reschedule(prog):
    n = len(prog)
    last_w, mem_w, mem_r = {}, {}, collections.defaultdict(list)
    deps = [set() for _ in prog]
    for i, ins in enumerate(prog):
        deps[i].update(last_w[s] for s in ins['src'] if s in last_w)
        if ins['mem']:
            if ins['load'] and ins['mem'] in mem_w:
                deps[i].add(mem_w[ins['mem']])
            if ins['store']:
                if ins['mem'] in mem_w:
                    deps[i].add(mem_w[ins['mem']])
                deps[i].update(mem_r[ins['mem']])
        for d in ins['dst']:
            last_w[d] = i
        if ins['store']:
            mem_w[ins['mem']] = i
            mem_r[ins['mem']] = []
        elif ins['load']:
            mem_r[ins['mem']].append(i)
    succ = [[] for _ in prog]
    for i, d in enumerate(deps):
        for j in d:
            succ[j].append(i)
    prio = [0] * n
    for i in range(n - 1, -1, -1):
        own = prog[i]['lat'] + (7 if prog[i]['load'] else 0)
        prio[i] = own + max((prio[s] for s in succ[i]), default=0)
    indeg = [len(d) for d in deps]
    heap = [(-prio[i], i) for i in range(n) if indeg[i] == 0]
    heapq.heapify(heap)
    order = []
    while heap:
        _, i = heapq.heappop(heap)
        order.append(i)
        for s in succ[i]:
            indeg[s] -= 1
            if indeg[s] == 0:
                heapq.heappush(heap, (-prio[s], s))
    print(f'longest chain within one step: {max(prio)} cycles')
    print(f'the traced order, registers renamed: {run(renamed(prog, list(range(n)))):.0f} cycles')
    print(f'list schedule, longest chains first: {run(renamed(prog, order)):.0f} cycles')


ZERO_IDIOMS = ('vxorpd', 'vxorps', 'vpxor', 'xor')


def chain_lat(op):
    """Latency for `chain`: lat(), with FMA_LAT and MUL_LAT from the environment."""
    if re.match(r'vf(n)?m(add|sub)', op):
        return int(os.environ.get('FMA_LAT', '5'))
    if op.startswith('vmul'):
        return int(os.environ.get('MUL_LAT', '4'))
    return lat(op)


def chain(path, steps=6):
    """The loop-carried dependent chain of a traced step: the program repeated
    `steps` times with each instruction finishing as soon as its register
    sources are ready (a store read back 7 cycles after its data, another load
    after 5), no limit on the window or the units. Prints the cycles between
    the ends of successive steps and the chain through the second-last step."""
    lines = read_trace(path)
    prog = parse(lines)
    fin, why = {}, {}
    reg, mem = {}, {}
    ends = []
    for it in range(steps):
        for i, ins in enumerate(prog):
            srcs = ins['src']
            if ins['op'] in ZERO_IDIOMS and len(srcs) >= 2 and len(set(srcs)) == 1:
                srcs = []
            t, by = 0, None
            for r in srcs:
                if r in reg and fin[reg[r]] > t:
                    t, by = fin[reg[r]], reg[r]
            own = 0 if ins['store'] else chain_lat(ins['op'])
            if ins['load']:
                if ins['mem'] in mem and fin[mem[ins['mem']]] + 7 > t:
                    t, by = fin[mem[ins['mem']]] + 7, mem[ins['mem']]
                else:
                    own += 5
            fin[(it, i)] = t + own
            why[(it, i)] = by
            for d in ins['dst']:
                reg[d] = (it, i)
            if ins['store']:
                mem[ins['mem']] = (it, i)
        ends.append(max(fin[(it, i)] for i in range(len(prog))))
    d = [ends[i] - ends[i - 1] for i in range(1, steps)]
    print(f'{len(prog)} instructions a step; cycles between the ends of successive steps: {d}')
    k = max(((steps - 1, i) for i in range(len(prog))), key=lambda k: fin[k])
    on = []
    while k is not None:
        on.append(k)
        k = why[k]
    for k in reversed(on):
        if k[0] == steps - 2:
            print(f'{fin[k]:5d}  {lines[k[1]]}')


def width(op, args):
    """Bytes an instruction reads or writes in memory (x86-64, AT&T syntax)."""
    if 'ymm' in args:
        return 32
    if re.match(r'v?(mov|broadcast)(sd|q|ddup)$', op) or op.endswith('sd') or \
            op.startswith('vbroadcastsd'):
        return 8
    if op.endswith('ss') or op in ('movl', 'vmovd', 'movd'):
        return 4
    if 'xmm' in args:
        return 16
    if op.startswith('movzb') or op.startswith('movsb') or \
            re.search(r'%(\w+l|[a-d]l|r\d+b)\b', args):
        return 1
    if re.search(r'%e\w\w\b|%r\d+d\b', args):
        return 4
    return 8


def forwarding(path):
    """Loads of a step (the trace run twice, so that a load sees the stores of
    the step before) that read bytes of more than one store, or a part of one
    wider store that starts elsewhere."""
    lines = read_trace(path)
    owner = {}
    found = 0
    for rep in range(2):
        for idx, l in enumerate(lines):
            op, _, args = l.partition(' ')
            args = args.strip()
            m = re.search(r'(-?0x[0-9a-f]+|-?\d+)?\((%\w+)((?:,%\w+)?(?:,\d)?)\)', args)
            if not m or op.startswith(('lea', 'nop', 'prefetch')):
                continue
            off = int(m.group(1), 0) if m.group(1) else 0
            base = m.group(2) + m.group(3)
            w = width(op, args)
            ops = operands(args)
            if op.startswith(('vmov', 'mov')) and '(' in ops[-1]:
                for b in range(off, off + w):
                    owner[(base, b)] = (idx, off, w)
                continue
            src = {owner[(base, b)] for b in range(off, off + w) if (base, b) in owner}
            if rep == 1 and src and (len(src) > 1 or any(o != off for _, o, _ in src)):
                found += 1
                print(f'{l}\n    reads what {len(src)} store(s) wrote: ' +
                      '; '.join(lines[i] for i, _, _ in sorted(src)))
    print(f'{found} loads the store queue may not forward')


if __name__ == '__main__':
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    cmd = sys.argv[1]
    if cmd == 'trace':
        trace(*sys.argv[2:])
    elif cmd == 'memory':
        memory(sys.argv[2])
    elif cmd == 'simulate':
        print(f'{run(parse(read_trace(sys.argv[2]))):.0f} cycles a step')
    elif cmd == 'reschedule':
        reschedule(parse(read_trace(sys.argv[2])))
    elif cmd == 'chain':
        chain(sys.argv[2])
    elif cmd == 'forwarding':
        forwarding(sys.argv[2])
    else:
        sys.exit(__doc__)
