"""Shared by the ipin_*.py diagnostics: the IPIN 2023 logs' landmarks and gyro, and the
`walk_diag` example's track CSV (`OUT.track.csv`); angles in degrees also by the
turn-around diagnostics `crates/ins-pdr/examples/turn_split.py` and
`crates/magloc/examples/turn_closed.py`."""
import bisect, csv, math, os

IPIN_DIR = os.environ.get("IPIN_DIR", "../shared/data/ipin2023-floor0")


def wrap_deg(a):
    return (a + 180.0) % 360.0 - 180.0


def circ_mean_deg(ds):
    """Circular mean of angles in degrees, degrees."""
    c = sum(math.cos(math.radians(d)) for d in ds)
    s = sum(math.sin(math.radians(d)) for d in ds)
    return math.degrees(math.atan2(s, c))


def landmarks(log):
    """POSI lines of a log: (app time s, (lat, lon) strings)."""
    out = []
    for l in open(os.path.join(IPIN_DIR, log)):
        if l.startswith("POSI;"):
            p = l.split(";")
            out.append((float(p[1]), (p[3], p[4])))
    return out


def stand_index(posi):
    """Index k of the stand: landmarks k and k+1 at the same place more than 10 s apart."""
    for k in range(len(posi) - 1):
        if posi[k][1] == posi[k + 1][1] and posi[k + 1][0] - posi[k][0] > 10.0:
            return k
    return None


def p75(xs):
    """75th percentile, interpolated linearly between order statistics (numpy's default)."""
    s = sorted(xs)
    if not s:
        return float("nan")
    r = 0.75 * (len(s) - 1)
    lo = int(math.floor(r))
    hi = min(lo + 1, len(s) - 1)
    return s[lo] * (1 - (r - lo)) + s[hi] * (r - lo)


def truth_distance_m(rows):
    """Cumulative truth distance (`tx`, `ty`) along `walk_diag` track rows, metres."""
    cum, last = [0.0], None
    for r in rows:
        p = (float(r["tx"]), float(r["ty"]))
        if last is not None:
            cum.append(cum[-1] + math.hypot(p[0] - last[0], p[1] - last[1]))
        last = p
    return cum[: len(rows)]


def tracks(path):
    """`walk_diag` track rows grouped by log."""
    rows = {}
    for r in csv.DictReader(open(path)):
        rows.setdefault(r["log"], []).append(r)
    return rows


class Track:
    """One walk's rows; app time of the log's landmarks mapped onto the track's time
    (the track starts at the first landmark)."""

    def __init__(self, rows, posi):
        self.rows = rows
        self.t = [float(r["t_s"]) for r in rows]
        self.offset_s = self.t[0] - posi[0][0]

    def at(self, app_t, kx, ky):
        i = min(bisect.bisect_left(self.t, app_t + self.offset_s), len(self.rows) - 1)
        r = self.rows[i]
        return float(r[kx]), float(r[ky])

    def value(self, app_t, k):
        i = min(bisect.bisect_left(self.t, app_t + self.offset_s), len(self.rows) - 1)
        return float(self.rows[i][k])

    def direction_deg(self, a, b, kx, ky):
        p, q = self.at(a, kx, ky), self.at(b, kx, ky)
        return math.degrees(math.atan2(q[1] - p[1], q[0] - p[0])), math.hypot(q[0] - p[0], q[1] - p[1])


def vertical_rotation(log):
    """Cumulative raw gyro rotation about the vertical (the accelerometer's mean over
    ±0.5 s as up), deg, at each GYRO app time: (times, cumulative)."""
    g, acc = [], []
    for l in open(os.path.join(IPIN_DIR, log)):
        if l.startswith("GYRO;"):
            p = l.split(";")
            g.append((float(p[1]), float(p[3]), float(p[4]), float(p[5])))
        elif l.startswith("ACCE;"):
            p = l.split(";")
            acc.append((float(p[1]), float(p[3]), float(p[4]), float(p[5])))
    at = [a[0] for a in acc]
    px, py, pz = [0.0], [0.0], [0.0]
    for a in acc:
        px.append(px[-1] + a[1]); py.append(py[-1] + a[2]); pz.append(pz[-1] + a[3])
    ts, cs, tot = [g[0][0]], [0.0], 0.0
    for k in range(1, len(g)):
        t, x, y, z = g[k]
        j0 = bisect.bisect_left(at, t - 0.5)
        j1 = max(bisect.bisect_left(at, t + 0.5), j0 + 1)
        sx, sy, sz = px[j1] - px[j0], py[j1] - py[j0], pz[j1] - pz[j0]
        n = math.sqrt(sx * sx + sy * sy + sz * sz) or 1.0
        tot += (x * sx + y * sy + z * sz) / n * (t - g[k - 1][0])
        ts.append(t); cs.append(math.degrees(tot))
    return ts, cs
