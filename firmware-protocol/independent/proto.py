# Independent implementation of fapstream wire protocol v1 from PROTOCOL.md only.
import struct, math, hmac, hashlib

# ---- CRC-32C (§3)
_T = []
for i in range(256):
    c = i
    for _ in range(8):
        c = (c >> 1) ^ 0x82F63B78 if c & 1 else c >> 1
    _T.append(c)
def crc32c(data):
    c = 0xFFFFFFFF
    for b in data:
        c = _T[(c ^ b) & 0xFF] ^ (c >> 8)
    return c ^ 0xFFFFFFFF
assert crc32c(b"123456789") == 0xE3069283

class ProtoError(Exception):
    def __init__(self, name):
        super().__init__(name); self.name = name

def E(n): raise ProtoError(n)

KEY_FRAME, FROM_DEVICE, SIGNED = 1, 2, 4
HELLO, HEARTBEAT, TSREQ, TSREP, FAPFRAME, CHTARGETS, COMMAND, ACK, TELEMETRY = 1,2,3,4,0x10,0x11,0x20,0x21,0x30
TYPES = {HELLO, HEARTBEAT, TSREQ, TSREP, FAPFRAME, CHTARGETS, COMMAND, ACK, TELEMETRY}
DEV_ONLY = {TSREQ, ACK, TELEMETRY}
HOST_ONLY = {FAPFRAME, CHTARGETS, COMMAND, TSREP}

def u16(b, o): return b[o] | b[o+1] << 8
def u32(b, o): return struct.unpack_from('<I', b, o)[0]
def f32(b, o): return struct.unpack_from('<f', b, o)[0]

# ---- bit packing (§5.3)
class BitReader:
    def __init__(self, data): self.d = data; self.pos = 0
    def read(self, n):
        v = 0
        for i in range(n):
            byte = self.pos >> 3
            if byte >= len(self.d): E('BadLength')
            v |= ((self.d[byte] >> (self.pos & 7)) & 1) << i
            self.pos += 1
        return v

class BitWriter:
    def __init__(self): self.bits = []
    def write(self, v, n):
        for i in range(n): self.bits.append((v >> i) & 1)
    def bytes(self):
        out = bytearray((len(self.bits) + 7) // 8)
        for i, b in enumerate(self.bits):
            out[i >> 3] |= b << (i & 7)
        return bytes(out)

def zz(v): return ((v << 1) ^ (v >> 31)) & 0xFFFFFFFF
def unzz(z):
    v = (z >> 1) ^ (-(z & 1) & 0xFFFFFFFF)
    return v - (1 << 32) if v & 0x80000000 else v

def pack_values(vals):
    w = BitWriter()
    for i in range(0, len(vals), 8):
        codes = [zz(v) for v in vals[i:i+8]]
        width = max(c.bit_length() for c in codes)
        w.write(width, 6)
        for c in codes: w.write(c, width)
    return w.bytes()

def mask_faps(m): return [n for n in range(1, 69) if m >> (n-1) & 1]

# ---- message decode (§4, §5)
def check_lengths(msg):
    if len(msg) < 16: E('Truncated')
    bl = u16(msg, 10)
    if bl > 285: E('BadLength')
    want = 16 + bl + (13 if msg[2] & SIGNED else 0)
    if len(msg) < want: E('Truncated')
    if len(msg) > want: E('BadLength')
    if crc32c(msg[:12+bl]) != u32(msg, 12+bl): E('BadCrc')
    return bl

def decode(msg):
    """Returns a dict; raises ProtoError with §4 error names."""
    msg = bytes(msg)
    bl = check_lengths(msg)
    ver, typ, flags, head = msg[0], msg[1], msg[2], msg[3]
    if ver != 1: E(f'UnsupportedVersion({ver})')
    if flags & 0xF8: E(f'UnsupportedFlags({flags & 0xF8})')  # GUESS: value = offending bits
    if typ not in TYPES: E(f'UnknownType({typ})')
    fd = bool(flags & FROM_DEVICE)
    if typ in DEV_ONLY and not fd: E('InvalidField("flags.from_device")')
    if typ in HOST_ONLY and fd: E('InvalidField("flags.from_device")')
    if fd and head == 255: E('InvalidField("head_id")')
    if flags & KEY_FRAME and typ != FAPFRAME: E(f'UnsupportedFlags({KEY_FRAME})')
    body = msg[12:12+bl]
    m = dict(type=typ, flags=flags, head_id=head, seq=u16(msg, 4), ts=u32(msg, 6),
             from_device=fd, key_frame=bool(flags & KEY_FRAME), signed=bool(flags & SIGNED))
    if flags & SIGNED: m['trailer'] = msg[16+bl:]
    m['body'] = decode_body(typ, body, fd)
    return m

def need(body, n):
    if len(body) != n: E('BadLength')

def finite(x, name):
    if not math.isfinite(x): E(f'InvalidField("{name}")')

def decode_body(typ, b, fd):
    d = {}
    if typ == HELLO:
        if len(b) < 2: E('BadLength')
        d['min_version'], d['max_version'] = b[0], b[1]
        if d['max_version'] > 1:
            if len(b) < 52: E('BadLength')
        else:
            need(b, 52)
        d['channel_count'] = b[2]; d['max_rate_hz'] = u16(b, 3); d['capabilities'] = u16(b, 5)
        d['faps'] = int.from_bytes(b[7:16], 'little')
        d['session'] = u32(b, 16); d['vendor_id'] = u16(b, 20); d['model_id'] = u16(b, 22)
        d['firmware'] = bytes(b[24:27]); d['unique_id'] = int.from_bytes(b[27:35], 'little')
        d['links'] = b[35]; d['hb'] = u16(b, 36); d['tel'] = u16(b, 38); d['playout'] = u16(b, 40)
        d['stop_id'] = u32(b, 42); d['replay_floor'] = int.from_bytes(b[46:52], 'little')
        d['extra'] = bytes(b[52:])
        # 7c in offset order
        if d['min_version'] < 1: E('InvalidField("hello.min_version")')
        if d['max_version'] < d['min_version']: E('InvalidField("hello.max_version")')
        if d['faps'] >> 68: E('InvalidField("fap mask bits 68..71")')
        if not fd and d['session'] == 0: E('InvalidField("hello.session")')
        if d['max_version'] == 1 and d['links'] & 0xF0: E('InvalidField("hello.links")')
    elif typ == HEARTBEAT:
        need(b, 5)
        d['state'] = b[0]; d['uptime'] = u32(b, 1)
        if d['state'] > 4: E('InvalidField("heartbeat.state")')
    elif typ == TSREQ:
        need(b, 8); d['t1'] = struct.unpack_from('<Q', b, 0)[0]
    elif typ == TSREP:
        need(b, 16); d['t1'] = struct.unpack_from('<Q', b, 0)[0]; d['t2'] = u32(b, 8); d['t3'] = u32(b, 12)
        if (d['t3'] - d['t2']) % 2**32 > 1_000_000: E('InvalidField("host_send_us")')
    elif typ == FAPFRAME:
        if len(b) < 9: E('BadLength')
        mask = int.from_bytes(b[:9], 'little')
        if mask >> 68: E('InvalidField("fap mask bits 68..71")')
        d['mask'] = mask
        o = 9
        if mask & 1:
            if len(b) < o + 2: E('BadLength')
            d['viseme'] = bytes(b[o:o+2]); o += 2
        if mask & 2:
            if len(b) < o + 3: E('BadLength')
            d['expr'] = bytes(b[o:o+3]); o += 3
        low = [n for n in mask_faps(mask) if n >= 3]
        r = BitReader(b[o:])
        vals = []
        for i in range(0, len(low), 8):
            w = r.read(6)
            if w > 32: E('InvalidField("fap value block width")')
            for _ in range(min(8, len(low) - i)):
                vals.append(unzz(r.read(w)))
        nbytes = (r.pos + 7) // 8
        if o + nbytes != len(b): E('BadLength')
        if 'viseme' in d:
            v = d['viseme']
            if (v[0] & 15) > 14: E('InvalidField("viseme.select1")')
            if (v[0] >> 4) > 14: E('InvalidField("viseme.select2")')
            if v[1] & 0x40: E('InvalidField("viseme reserved bit")')
        if 'expr' in d:
            x = d['expr']
            if (x[0] & 7) > 6: E('InvalidField("expression.select1")')
            if (x[0] >> 3 & 7) > 6: E('InvalidField("expression.select2")')
            if x[1] > 63: E('InvalidField("expression.intensity1")')
            if x[2] > 63: E('InvalidField("expression.intensity2")')
        if r.pos & 7:
            if b[-1] >> (r.pos & 7): E('InvalidField("fap value padding")')
        d['values'] = dict(zip(low, vals))
    elif typ == CHTARGETS:
        if len(b) < 2: E('BadLength')
        first, n = b[0], b[1]
        if not 1 <= n <= 32 or first + n > 256: E('InvalidField("channel_targets.count")')
        need(b, 2 + 4*n)
        d['first'] = first; d['targets'] = [f32(b, 2+4*i) for i in range(n)]
        for t in d['targets']: finite(t, 'channel_targets.targets')
    elif typ == COMMAND:
        need(b, 9)
        d['code'] = b[0]; d['session'] = u32(b, 1); d['argument'] = u32(b, 5)
        if not 1 <= d['code'] <= 4: E('InvalidField("command.code")')
        if d['code'] in (1, 2) and d['argument'] != 0: E('InvalidField("command.argument")')
    elif typ == ACK:
        need(b, 18)
        d['code'], d['result'], d['mode'], d['res'] = b[0], b[1], b[2], b[3]
        d['command_seq'] = u16(b, 4); d['session'] = u32(b, 6); d['wd'] = u32(b, 10); d['stop_id'] = u32(b, 14)
        if not 1 <= d['code'] <= 4: E('InvalidField("command_ack.code")')
        if d['result'] > 6: E('InvalidField("command_ack.result")')
        if d['mode'] > 4: E('InvalidField("command_ack.mode")')
        if d['res']: E('InvalidField("command_ack.reserved")')
    elif typ == TELEMETRY:
        if len(b) < 83: E('BadLength')
        cc, first, n = b[80], b[81], b[82]
        if n > 32 or first + n > cc: E('InvalidField("telemetry.count")')
        need(b, 83 + 4*n)
        d['mode'], d['status'], d['last_seq'], d['stop_id'] = b[0], b[1], u16(b, 2), u32(b, 4)
        d['counters'] = [u32(b, 8 + 4*i) for i in range(18)]
        d['cc'], d['first'] = cc, first
        d['positions'] = [f32(b, 83+4*i) for i in range(n)]
        if d['mode'] > 4: E('InvalidField("telemetry.mode")')
        if d['status'] & 0xFE: E('InvalidField("telemetry.status")')
        if not d['status'] & 1 and d['last_seq']: E('InvalidField("telemetry.last_applied_seq")')
        for p in d['positions']: finite(p, 'telemetry.positions')
    return d

def encode_body(typ, d):
    if typ == HELLO:
        return (bytes([d['min_version'], d['max_version'], d['channel_count']]) +
                struct.pack('<HH', d['max_rate_hz'], d['capabilities']) + d['faps'].to_bytes(9, 'little') +
                struct.pack('<IHH', d['session'], d['vendor_id'], d['model_id']) + d['firmware'] +
                d['unique_id'].to_bytes(8, 'little') + bytes([d['links']]) +
                struct.pack('<HHHI', d['hb'], d['tel'], d['playout'], d['stop_id']) +
                d['replay_floor'].to_bytes(6, 'little') + d['extra'])
    if typ == HEARTBEAT: return struct.pack('<BI', d['state'], d['uptime'])
    if typ == TSREQ: return struct.pack('<Q', d['t1'])
    if typ == TSREP: return struct.pack('<QII', d['t1'], d['t2'], d['t3'])
    if typ == FAPFRAME:
        out = d['mask'].to_bytes(9, 'little') + d.get('viseme', b'') + d.get('expr', b'')
        return out + pack_values([d['values'][n] for n in sorted(d['values'])])
    if typ == CHTARGETS:
        return bytes([d['first'], len(d['targets'])]) + b''.join(struct.pack('<f', t) for t in d['targets'])
    if typ == COMMAND: return struct.pack('<BII', d['code'], d['session'], d['argument'])
    if typ == ACK:
        return struct.pack('<BBBBHIII', d['code'], d['result'], d['mode'], 0, d['command_seq'], d['session'], d['wd'], d['stop_id'])
    if typ == TELEMETRY:
        return (struct.pack('<BBHI', d['mode'], d['status'], d['last_seq'], d['stop_id']) +
                b''.join(struct.pack('<I', c) for c in d['counters']) +
                bytes([d['cc'], d['first'], len(d['positions'])]) +
                b''.join(struct.pack('<f', p) for p in d['positions']))
    raise ValueError(typ)

def encode(m):
    body = encode_body(m['type'], m['body'])
    hdr = struct.pack('<BBBBHIH', 1, m['type'], m['flags'], m['head_id'], m['seq'], m['ts'], len(body))
    out = hdr + body
    out += struct.pack('<I', crc32c(out))
    if m['flags'] & SIGNED: out += m['trailer']
    return out

# ---- COBS (§6.1)
def cobs_encode(data):
    return _cobs_enc2(data)

def _cobs_enc2(data):
    out = bytearray(); i = 0; n = len(data)
    runs = data.split(b'\x00') if data else [b'']
    for k, run in enumerate(runs):
        last = (k == len(runs) - 1)
        j = 0
        while True:
            chunk = run[j:j+254]
            if len(chunk) == 254:
                out.append(0xFF); out += chunk; j += 254
                if j == len(run) and last:
                    break  # no empty block after final 0xFF
                if j == len(run):
                    # zero follows this run: need a block encoding the zero
                    out.append(1); break
                continue
            out.append(len(chunk) + 1); out += chunk
            break
    return bytes(out)

def cobs_decode(enc):
    out = bytearray(); i = 0
    while i < len(enc):
        code = enc[i]
        if code == 0: E('Cobs')
        if i + code > len(enc): E('Cobs')
        out += enc[i+1:i+code]
        i += code
        if code != 0xFF and i < len(enc): out.append(0)
    return bytes(out)

# ---- CAN (§7)
def priority(m):
    t = m['type']
    if t == COMMAND: return 0 if m['body']['code'] == 2 else 1
    if t == ACK: return 1
    if t in (FAPFRAME, CHTARGETS): return 3
    if t in (HEARTBEAT, TSREQ, TSREP): return 5
    return 6

def can_id(msg, prio, host_node=0):
    return prio << 26 | msg[1] << 18 | msg[3] << 10 | ((msg[2] >> 1) & 1) << 9 | host_node << 2

FD_LENS = [0,1,2,3,4,5,6,7,8,12,16,20,24,32,48,64]
def segment(msg, fd):
    per = 63 if fd else 7
    tid = u16(msg, 4) & 31
    chunks = [msg[i:i+per] for i in range(0, len(msg), per)]
    frames = []
    for i, c in enumerate(chunks):
        tail = tid | (0x20 if i % 2 == 0 else 0)
        if i == 0: tail |= 0x80
        if i == len(chunks) - 1:
            tail |= 0x40
            if fd:
                L = next(x for x in FD_LENS if x >= len(c) + 1)
                c = c + bytes(L - 1 - len(c))
        frames.append(bytes(c) + bytes([tail]))
    return frames

def reassemble(cid, frames, fd_link):
    """One transfer on one identifier; returns message bytes or raises."""
    if cid & 3: E('BadId')
    buf = None; toggle = None; tid = None; classic = None
    for k, f in enumerate(frames):
        if len(f) == 0: E('Empty')
        if len(f) not in (FD_LENS if fd_link else range(9)): E('BadFrameLength')
        tail = f[-1]; sot, eot, tog, t = tail & 0x80, tail & 0x40, tail & 0x20, tail & 31
        if sot:
            if not tog: E('BadToggle')
            if not eot and len(f) not in (8, 64): E('ShortFrame')
            buf = bytearray(); toggle = 1; tid = t; classic = (len(f) == 8 and not eot) or not fd_link
            if len(f) == 8 and eot: classic = not fd_link or True  # single short frame: either
        else:
            if buf is None: E('NoStart')
            toggle ^= 1
            if (1 if tog else 0) != toggle: E('BadToggle')
            if t != tid: E('BadTransferId')
            if classic and len(f) > 8: E('BadFrameLength')
        full = 8 if classic else 64
        if not eot and len(f) != full: E('ShortFrame')
        buf += f[:-1]
        if len(buf) > 378: E('TooLong')
        if eot:
            if len(buf) < 12: E('BadLength' if classic else 'BadPadding')
            need_len = 16 + u16(buf, 10) + (13 if buf[2] & SIGNED else 0)
            if classic:
                if len(buf) != need_len: E('BadLength')
            else:
                if len(buf) < need_len: E('BadPadding')
                last_data = len(f) - 1
                # padding only within the last frame, and the minimal valid length
                pad = buf[need_len:]
                if any(pad): E('BadPadding')
                start_last = len(buf) - last_data
                rem = need_len - start_last
                if rem < 0 or next(x for x in FD_LENS if x >= rem + 1) != len(f): E('BadPadding')
            msg = bytes(buf[:need_len])
            decode(msg)
            if (cid >> 18 & 0xFF) != msg[1] or (cid >> 10 & 0xFF) != msg[3] or (cid >> 9 & 1) != (msg[2] >> 1 & 1):
                E('IdMismatch')
            if tid != (u16(msg, 4) & 31): E('BadTransferId')
            if k != len(frames) - 1: raise ValueError('frames after end')
            return msg
    E('incomplete')

# ---- signing (§10)
MAX_JUMP = 9_467_280_000_000
def sign(msg, key, key_id, identity, ts):
    bl = u16(msg, 10)
    core = bytearray(msg[:12+bl]); core[2] |= SIGNED
    core += struct.pack('<I', crc32c(core))
    core += bytes([key_id]) + ts.to_bytes(6, 'little')
    tag = hmac.new(key, identity.to_bytes(8, 'little') + bytes(core), hashlib.sha256).digest()[:6]
    return bytes(core) + tag

def verify(frame, key, key_id, identity, floor, required):
    """Returns new floor, raises with AuthError names."""
    try:
        bl = check_lengths(frame)
    except ProtoError as e:
        E(f'Message({e.name})')
    if not frame[2] & SIGNED:
        if required: E('Unsigned')
        return floor
    kid = frame[16+bl]; ts = int.from_bytes(frame[17+bl:23+bl], 'little')
    if kid != key_id: E(f'UnknownKey({kid})')
    if ts <= floor: E('Replayed')
    if floor != 0 and ts - floor > MAX_JUMP: E('TooFarAhead')
    tag = hmac.new(key, identity.to_bytes(8, 'little') + frame[:23+bl], hashlib.sha256).digest()[:6]
    if not hmac.compare_digest(tag, frame[23+bl:29+bl]): E('BadTag')
    return ts

# ---- time sync (§11)
def exchange(t1, t2, t3, t4, max_rtt=250_000):
    hold = (t3 - t2) % 2**32
    if t4 < t1: E('Inconsistent')
    # max_skew 500 ppm (RECOMMENDED), ceil(hold * 500e-6) computed exactly
    if hold > (t4 - t1) + -(-hold * 500 // 10**6) + 1: E('Inconsistent')
    rtt = (t4 - t1) - hold
    if rtt < 0: rtt = 0
    if rtt > max_rtt: E('RoundTripTooLong')
    theta = (((t1 % 2**32) - t2) % 2**32 + rtt // 2) % 2**32
    ref = t1 + (t4 - t1) // 2
    return rtt, theta, ref

def rnd(x):
    # round half away from zero, x a Fraction
    from fractions import Fraction
    s = -1 if x < 0 else 1
    a = abs(x)
    f = int(a)
    if a - f >= Fraction(1, 2): f += 1
    return s * f

def theta_at(ref, off, skew_ppb, T):
    from fractions import Fraction
    dt = max(-2**32, min(2**32, T - ref))
    return (off + rnd(Fraction(skew_ppb * dt, 10**9))) % 2**32

def s32(x):
    x %= 2**32
    return x - 2**32 if x & 0x80000000 else x

def map_host(ref, off, skew, h, now):
    low = (h + theta_at(ref, off, skew, now)) % 2**32
    T1 = now + s32(low - now % 2**32)
    low2 = (h + theta_at(ref, off, skew, T1)) % 2**32
    return now + s32(low2 - now % 2**32)
