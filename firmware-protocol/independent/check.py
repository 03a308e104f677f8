#!/usr/bin/env python3
# A second implementation's check of every vector file (PROTOCOL.md §12): proto.py beside it
# was written from PROTOCOL.md alone (no Rust source read), on 2026-12-23, as issue #17 asks.
# Run: python3 firmware-protocol/independent/check.py (exit 0 when every vector passes);
# `cargo test -p fapstream-protocol --test vectors independent` runs it.
import sys, re, os, struct
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from proto import *

V = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'vectors') + os.sep
results = {}
def rec(f, name, ok, why=''):
    results.setdefault(f, []).append((name, ok, why))

def hx(s): return bytes.fromhex(s.replace(' ', ''))
def kv(line):
    return dict(re.findall(r'(\w+)=(\S+)', line))

# ---------- messages.txt
msgs = {}
desc = None
for line in open(V + 'messages.txt'):
    line = line.rstrip('\n')
    if line.startswith('# head_id='):
        desc = line[2:]; continue
    if not line or line.startswith('#'): continue
    name, rest = line.split(' ', 1)
    raw = hx(rest); msgs[name] = raw
    try:
        m = decode(raw)
        re_ = encode(m)
        ok = re_ == raw
        why = '' if ok else f're-encode differs: {re_.hex()}'
        # check header fields against description
        if ok and desc:
            h = kv(desc)
            for k, mk in (('head_id', 'head_id'), ('seq', 'seq'), ('timestamp_us', 'ts')):
                if int(h[k]) != m[mk]: ok = False; why += f' {k} mismatch'
            if (h['from_device'] == 'true') != m['from_device']: ok = False; why += ' from_device mismatch'
            if 'faps:' in desc:
                want = dict((int(a), int(b)) for a, b in re.findall(r'(\d+)=(-?\d+)', desc.split('faps:')[1]))
                if want != m['body']['values']: ok = False; why += ' fap values mismatch'
                if ('key_frame=true' in desc) != m['key_frame']: ok = False; why += ' key_frame'
            if 'viseme=' in desc:
                v = m['body']['viseme']; x = m['body']['expr']
                got = f"select1: {v[0]&15}, select2: {v[0]>>4}, blend: {v[1]&63}, def: {str(bool(v[1]&128)).lower()}"
                if got not in desc: ok = False; why += ' viseme ' + got
                got = (f"select1: {x[0]&7}, intensity1: {x[1]}, select2: {x[0]>>3&7}, intensity2: {x[2]}, "
                       f"init_face: {str(bool(x[0]&64)).lower()}, def: {str(bool(x[0]&128)).lower()}")
                if got not in desc: ok = False; why += ' expr ' + got
            b = m['body']
            if m['type'] == HELLO:
                for k, mk in (('min_version','min_version'),('max_version','max_version'),('channel_count','channel_count'),('max_rate_hz','max_rate_hz')):
                    if int(h[k]) != b[mk]: ok = False; why += f' {k}'
                if int(h['capabilities'], 16) != b['capabilities'] or int(h['faps_supported'], 16) != b['faps']: ok = False; why += ' caps/faps'
            if m['type'] == COMMAND:
                if f"session: {b['session']}" not in desc: ok = False; why += ' session'
                kind = {1: 'GoNeutral', 2: 'EmergencyStop', 3: f"Resume {{ stop_id: {b['argument']} }}", 4: f"SetWatchdogTimeout {{ ms: {b['argument']} }}"}[b['code']]
                if f'kind: {kind},' not in desc: ok = False; why += ' kind'
            if m['type'] == ACK:
                res = ['Accepted','Duplicate','Stale','NotPermitted','WrongSession','Unauthenticated','WrongStop'][b['result']]
                got = (f"code: {b['code']}, result: {res}, mode: {b['mode']}, command_seq: {b['command_seq']}, session: {b['session']}, "
                       f"watchdog_timeout_ms: {b['wd']}, stop_id: {b['stop_id']}")
                if got not in desc: ok = False; why += ' ack ' + got
            if m['type'] == HEARTBEAT:
                if f"state: {b['state']}, uptime_ms: {b['uptime']}" not in desc: ok = False; why += ' hb'
            if m['type'] == CHTARGETS:
                got = f"first_channel: {b['first']}, targets: [{', '.join(repr(t) for t in b['targets'])}]"
                if got not in desc: ok = False; why += ' ct ' + got
            if m['type'] == TELEMETRY:
                names = 'frames_received frames_applied stale_dropped duplicates_dropped out_of_order frames_missed crc_errors watchdog_trips ignored_estop ignored_parked link_dropped auth_rejected foreign_source stale_hellos wrong_session stale_commands wrong_stop not_permitted'.split()
                got = ', '.join(f'{n}: {c}' for n, c in zip(names, b['counters']))
                if got not in desc: ok = False; why += ' counters'
                las = f"Some({b['last_seq']})" if b['status'] & 1 else 'None'
                if f"mode: {b['mode']}, last_applied_seq: {las}, stop_id: {b['stop_id']}" not in desc: ok = False; why += ' tel hdr'
                got = f"channel_count: {b['cc']}, first_channel: {b['first']}, positions: [{', '.join(repr(p) for p in b['positions'])}]"
                if got not in desc: ok = False; why += ' positions'
        rec('messages.txt', name, ok, why)
    except ProtoError as e:
        rec('messages.txt', name, False, 'rejected: ' + e.name)
    desc = None

# ---------- negative.txt
for line in open(V + 'negative.txt'):
    if line.startswith('#') or not line.strip(): continue
    m = re.match(r'(\S+) error=(.*?) ((?:[0-9a-f]{2} ?)+)$', line.strip())
    name, err, raw = m.group(1), m.group(2), hx(m.group(3))
    try:
        decode(raw); rec('negative.txt', name, False, 'accepted')
    except ProtoError as e:
        rec('negative.txt', name, e.name == err, f'got {e.name}, want {err}')

# ---------- cobs.txt
for line in open(V + 'cobs.txt'):
    if line.startswith('#') or not line.strip(): continue
    left, right = line.rstrip('\n').split('|')
    parts = left.split(' ', 1)
    name = parts[0]; inp = hx(parts[1]) if len(parts) > 1 else b''
    enc = hx(right)
    got = cobs_encode(inp)
    ok = got == enc and 0 not in got
    try: dec = cobs_decode(enc)
    except ProtoError as e: dec = None
    ok = ok and dec == inp
    rec('cobs.txt', name, ok, '' if ok else f'enc {got.hex()} dec {dec}')

# ---------- serial.txt
for line in open(V + 'serial.txt'):
    if line.startswith('#') or not line.strip(): continue
    name, rest = line.split(' ', 1)
    fr = hx(rest)
    want = cobs_encode(msgs[name]) + b'\x00'
    ok = fr == want
    try:
        assert fr[-1] == 0 and 0 not in fr[:-1]
        dec = cobs_decode(fr[:-1]); decode(dec); ok = ok and dec == msgs[name]
    except (ProtoError, AssertionError) as e:
        ok = False
    rec('serial.txt', name, ok)

# ---------- signing.txt
for line in open(V + 'signing.txt'):
    if line.startswith('#') or not line.strip(): continue
    kind, name = line.split()[:2]
    a = kv(line)
    key = hx(a['key']); kid = int(a['key_id']); ident = int(a['identity'], 16)
    if kind == 'sign':
        got = sign(hx(a['message']), key, kid, ident, int(a['timestamp']))
        ok = got == hx(a['signed'])
        # the signed message must also decode and verify
        if ok:
            try:
                decode(got); verify(got, key, kid, ident, 0, True)
            except ProtoError as e: ok = False
        rec('signing.txt', 'sign ' + name, ok, '' if ok else got.hex())
    else:
        fr = hx(a['frame'])
        try:
            nf = verify(fr, key, kid, ident, int(a['floor']), a['policy'] == 'required')
            if kind == 'accept':
                decode(fr)
                # replay must then fail
                try: verify(fr, key, kid, ident, nf, True) if fr[2] & 4 else None; ok = not (fr[2] & 4)
                except ProtoError as e: ok = e.name == 'Replayed'
                rec('signing.txt', 'accept ' + name, ok)
            else:
                rec('signing.txt', 'reject ' + name, False, 'accepted')
        except ProtoError as e:
            if kind == 'accept': rec('signing.txt', 'accept ' + name, False, e.name)
            else: rec('signing.txt', 'reject ' + name, e.name == a['error'], f"got {e.name} want {a['error']}")

# ---------- CAN
def can_file(fname, fd):
    groups = {}
    order = []
    for line in open(V + fname):
        if line.startswith('#') or not line.strip(): continue
        m = re.match(r'(?:(classic|fd) )?(\S+)\[(\d+)\] id=([0-9a-f]+) data=(.*)$', line.strip())
        fr, name, i, cid, data = m.groups()
        key = (fr or ('fd' if fd else 'classic'), name)
        if key not in groups: groups[key] = []; order.append(key)
        groups[key].append((int(i), int(cid, 16), hx(data)))
    return groups, order

signed_msgs = {}
for line in open(V + 'signing.txt'):
    if line.startswith('sign '):
        a = kv(line); signed_msgs[line.split()[1]] = hx(a['signed'])

for fname, fd in (('can-classic.txt', False), ('can-fd.txt', True), ('can-signed.txt', None)):
    groups, order = can_file(fname, fd)
    for key in order:
        framing, name = key
        isfd = framing == 'fd'
        frames = groups[key]
        if fname == 'can-signed.txt':
            base = name
            msg = signed_msgs.get(name) or next((v for k, v in signed_msgs.items() if k.startswith(name) or name.startswith(k)), None)
        else:
            msg = msgs[name]
        ok = True; why = ''
        if msg is None:
            rec(fname, f'{framing} {name}', False, 'no source message'); continue
        dm = decode(msg)
        cid = can_id(msg, priority(dm))
        mine = segment(msg, isfd)
        if [f[2] for f in frames] != mine: ok = False; why += ' segmentation differs'
        if any(f[1] != cid for f in frames): ok = False; why += f' id differs (mine {cid:08x})'
        if [f[0] for f in frames] != list(range(len(frames))): ok = False; why += ' index'
        try:
            got = reassemble(frames[0][1], [f[2] for f in frames], isfd)
            if got != msg: ok = False; why += ' reassembly differs'
            if fname == 'can-signed.txt':
                sl = next(l for l in open(V + 'signing.txt') if l.startswith('sign ' + name + ' '))
                a2 = kv(sl)
                verify(got, hx(a2['key']), int(a2['key_id']), int(a2['identity'], 16), 0, True)
        except ProtoError as e:
            ok = False; why += ' reassembly error ' + e.name
        # an FD link must also accept the classic transfer
        if framing == 'classic':
            try:
                if reassemble(frames[0][1], [f[2] for f in frames], True) != msg: ok = False; why += ' fd-link reassembly'
            except ProtoError as e: ok = False; why += ' fd-link ' + e.name
        rec(fname, f'{framing} {name}', ok, why)

# ---------- time-sync.txt
for line in open(V + 'time-sync.txt'):
    if line.startswith('#') or not line.strip(): continue
    kind, rest = line.split(' ', 1)
    a = kv(line)
    if kind == 'request':
        body = hx(a['body']); d = decode_body(TSREQ, body, True)
        ok = d['t1'] == int(a['t1']) and encode_body(TSREQ, d) == body
        rec('time-sync.txt', 'request', ok)
    elif kind == 'reply':
        body = hx(a['body']); d = decode_body(TSREP, body, False)
        ok = (d['t1'], d['t2'], d['t3']) == (int(a['t1']), int(a['t2']), int(a['t3'])) and encode_body(TSREP, d) == body
        rec('time-sync.txt', 'reply', ok)
    elif kind == 'reject':
        name = rest.split()[0]; body = hx(a['body'])
        typ = TSREQ if name.startswith('request') else TSREP
        try: decode_body(typ, body, typ == TSREQ); rec('time-sync.txt', 'reject ' + name, False, 'accepted')
        except ProtoError as e:
            err = re.search(r'error=(.*)$', line.strip()).group(1)
            rec('time-sync.txt', 'reject ' + name, e.name == err, f'got {e.name} want {err}')
    elif kind == 'exchange':
        name = rest.split()[0]
        rtt, th, ref = exchange(int(a['t1']), int(a['t2']), int(a['t3']), int(a['t4']))
        ok = (rtt, th, ref) == (int(a['rtt']), int(a['offset']), int(a['reference']))
        rec('time-sync.txt', 'exchange ' + name, ok, f'got {rtt} {th} {ref}')
    elif kind == 'map':
        name = rest.split()[0]
        got = map_host(int(a['reference']), int(a['offset']), int(a['skew_ppb']), int(a['host']), int(a['now']))
        rec('time-sync.txt', 'map ' + name, got == int(a['device']), f'got {got}')

# ---------- link-budget.md (table of §8)
import math as _m
def stuff(k): return (k - 1) // 4
def budget():
    rows = {}
    for key in ('fap_frame_full', 'fap_frame_smile'):
        msg = msgs[key]
        r = {}
        r['udp'] = (len(msg), 1, '-')
        ser = len(cobs_encode(msg)) + 1
        r['serial'] = (ser, 1, str(int(115200 // (10 * ser))))
        cl = segment(msg, False)
        bits = sum(67 + 8*len(f) + stuff(54 + 8*len(f)) for f in cl)
        r['classic'] = (sum(map(len, cl)), len(cl), str(int(10**6 // bits)))
        fdf = segment(msg, True)
        for rate, tag in ((2*10**6, 'fd2'), (5*10**6, 'fd5')):
            from fractions import Fraction
            t = Fraction(0)
            for f in fdf:
                n = len(f); d = 5 + 8*n; c = 17 if n <= 16 else 21; ff = 4 + c
                t += Fraction(57, 10**6) + Fraction(d + stuff(d) + ff + -(-ff // 4), rate)
            r[tag] = (sum(map(len, fdf)), len(fdf), str(int(1 / t)))
        rows[key] = r
    return rows
b = budget()
lines = [l for l in open(V + 'link-budget.md') if l.startswith('|') and not l.startswith('|---') and not l.startswith('| link')]
labels = ['udp', 'serial', 'classic', 'fd2', 'fd5']
for lab, l in zip(labels, lines):
    cells = [c.strip() for c in l.strip().strip('|').split('|')]
    want = cells[1:]
    f, s_ = b['fap_frame_full'][lab], b['fap_frame_smile'][lab]
    got = [str(f[0]), str(f[1]), f[2], str(s_[0]), str(s_[1]), s_[2]]
    rec('link-budget.md', cells[0], got == want, f'got {got} want {want}')

# ---------- report
tot = 0; fails = 0
for f, rs in results.items():
    n = len(rs); p = sum(1 for r in rs if r[1])
    print(f'{f}: {p}/{n} pass')
    for name, ok, why in rs:
        if not ok: print(f'   FAIL {name}: {why}')
    tot += n; fails += n - p
print(f'TOTAL {tot - fails}/{tot}')
sys.exit(1 if fails else 0)
