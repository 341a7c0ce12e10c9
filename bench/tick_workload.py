"""The flight controller's tick under its flight workload, timed where it runs:
CPython, the unix port, or an emulated board (bench/bench_target.py stages this
file there as .mpy; on a board run with ``-icount shift=0`` a board microsecond
is 1000 instructions, so every ``*_us`` figure below is then in kinstr).

Workload per tick (docs/firmware.md, the board's steady state in flight): one
IMU sample, a fresh valid SPI DOWN frame (the companion alive, not in control:
decoded and counted, not flown), a radio command every 8th tick (50 Hz), a
range every 20th (20 Hz), a telemetry packet after every 5th command.  The
inputs are built into preallocated buffers outside the timed call, heap-free,
as the board's drivers and DMA would hand them over; only
``FlightController.step`` is timed.  After each tick the loop does what the board loop does
(fc_firmware/board/mcu.py): collect when less than params.GC_MARGIN_BYTES is
free.  A period is the tick plus that collection.

``figures(n)`` returns a dict (bench_target.py adds the board's name to each key):
  tick_us          median tick                      tick_max_us   worst tick
  period_max_us    worst tick + collection          ticks         n
  gc_us            mean collection                  collections   count
  collections_inside_tick   ticks whose allocation count went down (an
                   automatic collection ran inside the step)
  alloc_per_tick_bytes      mean heap allocated by one step (ticks without a
                   collection inside)
  heap_live_bytes  heap after a collection, flying, beyond what it was before
                   the firmware was imported: the firmware's modules (their globals;
                   frozen bytecode stays in flash), its objects and this workload's
                   few buffers
  heap_fc_objects_bytes     of which the FlightController's objects (what a
                   collection after deleting it frees)
  heap_live_total_bytes     everything on the heap, this harness included
  state            supervisor state at the end (must be "flying")
Streaming statistics only (a 2048-bin histogram): 100,000 ticks fit the
100 kB heap of the M4F board.
"""
import gc
import sys

try:
    from time import ticks_us, ticks_diff
except ImportError:  # CPython
    import time as _time

    def ticks_us():
        return int(_time.perf_counter() * 1e6)

    def ticks_diff(a, b):
        return a - b

_BINS = 2048


# The qemu port's clock read race: ports/qemu builds ticks_us from a millisecond
# counter and the SysTick count (mcu/arm/ticks.c); read in the instant of a reload,
# with the millisecond already counted and the SysTick at 0, it returns a value one
# millisecond too high (seen: a few ticks of 1148 "kinstr" in 20 000, whose end
# read ...999).  Each end of a timed interval gets one extra read just outside it
# (before the start, after the end): a start more than half a millisecond after
# the read before it, or an end more than half a millisecond after the read that
# follows it, is that glitch and the neighbouring read is used.  Nothing is added
# inside the interval.
_GLITCH_US = 500


def _interval_us(p, t0, t1, q):
    """ticks_diff(t1, t0) with each end replaced by its outside neighbour read
    (p before t0, q after t1) when it is the clock glitch above."""
    if ticks_diff(t0, p) > _GLITCH_US:
        t0 = p
    if ticks_diff(t1, q) > _GLITCH_US:
        t1 = q
    return ticks_diff(t1, t0)


def flying_rig():
    """The flight workload's starting point (both tick benches): a testkit rig
    armed, climbed into the supervisor's flying state, then sticks centred, a
    small tilt (acc y 0.2 m/s^2) and roll rate (0.01 rad/s) in its IMU sample."""
    from testkit.fc_rig import Rig
    from fc_firmware import supervisor_states
    r = Rig()
    r.settle_bias()
    r.arm()
    r.range_m = 0.5
    r.cmd.alt_rate = 0.3
    for _ in range(3000):
        r.tick()
        if r.fc.sup.state == supervisor_states.S_FLYING:
            break
    r.cmd.alt_rate = 0.0
    r.imu[3] = 0.01
    r.imu[1] = 0.2
    return r


class FlightWorkload:
    """A flying FlightController and the inputs of its next tick."""

    def __init__(self):
        from protocol import radio
        from protocol import spi
        r = flying_rig()
        self.SPI = spi
        self.fc = r.fc
        self.now = r.now
        self.imu = (0.0, 0.2, 9.81, 0.01, 0.0, 0.0)
        self.cmd = bytearray(radio.append_status(radio.encode_command(r.cmd), -60.0, 10))
        self.seq = r.cmd.seq
        self.pkts = [self.cmd]
        self.empty = []
        self.down = spi.DownMsg()
        self.down.wants_control = False
        self.down_buf = bytearray(spi.XFER_LEN)
        spi.encode_down(self.down, self.down_buf)
        from protocol import crc
        self._crc = crc.crc_ccitt_fast
        self.down_seq = 0
        self.k = 0
        self.rx = self.empty
        self.rng = None
        del r

    def prepare(self):
        """This tick's radio packets, range and SPI frame (not timed)."""
        k = self.k
        self.rx = self.empty
        if k % 8 == 0:
            self.seq = (self.seq + 1) & 0xFF
            # the CC1101 checked the CRC in hardware: CRC_OK in the status byte is what
            # the FC checks, so the new sequence number needs no new CRC
            self.cmd[3] = self.seq
            self.rx = self.pkts
        self.rng = 0.5 if k % 20 == 0 else None
        self.next_down()

    def next_down(self):
        """The companion's next DOWN frame in ``down_buf``."""
        # a new sequence number and its CRC, in place
        # (heap-free, as the SPI DMA would leave it; docs/protocol.md: seq is byte 2,
        # the CRC-16 the last two bytes of the DOWN frame)
        self.down_seq = (self.down_seq + 1) & 0xFF
        b = self.down_buf
        b[2] = self.down_seq
        n = self.SPI.DOWN_LEN
        c = self._crc(b, 0, n - 2)
        b[n - 2] = c >> 8
        b[n - 1] = c & 0xFF

    def step(self):
        i = self.imu
        self.fc.step(self.now, i[0], i[1], i[2], i[3], i[4], i[5], True, self.rng, self.rx,
                     self.down_buf, 11.1, 1.5)
        self.now = (self.now + 2500) & 0x3FFFFFFF
        self.k += 1


def _median(hist, n):
    c = 0
    half = (n + 1) // 2
    for i in range(len(hist)):
        c += hist[i]
        if c >= half:
            return i
    return len(hist) - 1


def figures(n=100000):
    """Fly n ticks; the figures of the module docstring."""
    from array import array
    gc.collect()
    mem_alloc = getattr(gc, "mem_alloc", None)
    mem_free = getattr(gc, "mem_free", None)
    base = mem_alloc() if mem_alloc else 0
    from fc_firmware import params
    from fc_firmware import supervisor
    w = FlightWorkload()
    margin = params.GC_MARGIN_BYTES
    hist = array("I", bytes(4 * _BINS))      # 2048 zero counts
    for _ in range(400):            # settle (and let the first collections happen)
        w.prepare()
        w.step()
    gc.collect()
    tick_max = 0
    period_max = 0
    n_gc = 0
    gc_sum = 0
    inside = 0
    alloc_sum = 0
    alloc_n = 0
    for _ in range(n):
        w.prepare()
        a0 = mem_alloc() if mem_alloc else 0
        p = ticks_us()
        t0 = ticks_us()
        w.step()
        t1 = ticks_us()
        q = ticks_us()
        a1 = mem_alloc() if mem_alloc else 0
        dt = _interval_us(p, t0, t1, q)
        g = 0
        if mem_free is not None and mem_free() < margin:
            p = ticks_us()
            g0 = ticks_us()
            gc.collect()
            g1 = ticks_us()
            q = ticks_us()
            g = _interval_us(p, g0, g1, q)
            n_gc += 1
            gc_sum += g
        hist[dt if dt < _BINS else _BINS - 1] += 1
        if dt > tick_max:
            tick_max = dt
        if dt + g > period_max:
            period_max = dt + g
        if a1 < a0:
            inside += 1
        else:
            alloc_sum += a1 - a0
            alloc_n += 1
    gc.collect()
    live_total = mem_alloc() if mem_alloc else 0
    state = supervisor.STATE_NAMES[w.fc.sup.state]
    del w
    gc.collect()
    harness = mem_alloc() if mem_alloc else 0     # the rig's modules stay imported
    out = {
        "tick_us": _median(hist, n),
        "tick_max_us": tick_max,
        "period_max_us": period_max,
        "ticks": n,
        "collections": n_gc,
        "gc_us": (gc_sum / n_gc) if n_gc else 0.0,
        "collections_inside_tick": inside,
        "alloc_per_tick_bytes": (alloc_sum / alloc_n) if alloc_n else 0.0,
        "heap_live_bytes": (live_total - base) if mem_alloc else None,
        "heap_fc_objects_bytes": (live_total - harness) if mem_alloc else None,
        "heap_live_total_bytes": live_total if mem_alloc else None,
        "state": state,
    }
    return out


def main(n=100000):
    """Print the figures as one line of key=value pairs (the board's REPL output)."""
    f = figures(n)
    print("TICK_FIGURES " + " ".join("%s=%s" % (k, f[k]) for k in sorted(f)))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20000)
