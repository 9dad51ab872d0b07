#!/usr/bin/python3
"""A tandem log into plain Python lists (no numpy): per channel the logger's time and the
message fields, with the installed types (`tandem`, lcm-gen -p) and reader (tandem_lcmlog).

    load_log.py LOG                 # per channel: count, time span, and x, y where it has them
    load_log.py LOG --csv EKF_STATE # t_s,x,y of one channel as CSV on stdout

As a module: load(LOG) -> {channel: {"t": [s since the first event], "msg": [messages]}};
xy(messages) -> ([x...], [y...]) for the position channels.
"""

import sys

import tandem
import tandem_lcmlog


def load(path):
    """{channel: {"t": [seconds after the log's first event], "msg": [decoded messages]}}.

    Events of a type not in the tandem package are kept with msg None."""
    channels = {}
    t0 = None
    with tandem_lcmlog.LogReader(path) as log:
        for ev in log:
            if t0 is None:
                t0 = ev.timestamp
            try:
                msg = tandem_lcmlog.decode(ev)
            except tandem_lcmlog.DecodeError:
                msg = None
            ch = channels.setdefault(ev.channel, {"t": [], "msg": []})
            ch["t"].append((ev.timestamp - t0) * 1e-6)
            ch["msg"].append(msg)
        stats = log.stats
    return channels, stats


def position_of(msg):
    """x, y of a message that carries a position (m, in U), else None; also None where the
    position means nothing: no detection, the EKF calibrating, ROBOT_POSITION from NONE."""
    if isinstance(msg, tandem.marker_detection_t) and not msg.detected:
        return None
    if isinstance(msg, tandem.robot_position_t) and msg.source == tandem.robot_position_t.NONE:
        return None
    if isinstance(msg, tandem.ekf_state_t):  # state: x, y, vx, vy
        if msg.status == tandem.ekf_state_t.CALIBRATING:
            return None
        return msg.state[0], msg.state[1]
    if isinstance(msg, (tandem.pose_t, tandem.position_fix_t, tandem.robot_position_t, tandem.marker_detection_t)):
        return msg.position[0], msg.position[1]
    return None


def xy(messages):
    """([x...], [y...]) of the messages that carry a position."""
    pts = [p for p in map(position_of, messages) if p is not None]
    return [p[0] for p in pts], [p[1] for p in pts]


def main(argv):
    if not argv or argv[0] in ("-h", "--help") or len(argv) not in (1, 3) or (len(argv) == 3 and argv[1] != "--csv"):
        print("usage:\n" + __doc__.strip().split("\n\n")[1], file=sys.stdout if argv[:1] in (["-h"], ["--help"]) else sys.stderr)
        return 0 if argv[:1] in (["-h"], ["--help"]) else 2
    try:
        channels, stats = load(argv[0])
    except (OSError, tandem_lcmlog.NotALogError) as e:
        print(f"load_log: {e}", file=sys.stderr)
        return 1
    if len(argv) == 3:
        name = argv[2]
        if name not in channels:
            print(f"load_log: no channel {name} in {argv[0]} (has {', '.join(sorted(channels))})", file=sys.stderr)
            return 1
        print("t_s,x,y")
        for t, msg in zip(channels[name]["t"], channels[name]["msg"]):
            p = position_of(msg)
            if p is not None:
                print(f"{t:.6f},{p[0]:.6f},{p[1]:.6f}")
        return 0
    print(f"{argv[0]}: {stats.events} events, {'complete' if stats.complete else 'DAMAGED'}")
    for name in sorted(channels):
        t, msgs = channels[name]["t"], channels[name]["msg"]
        line = f"{name:<18} {len(t):>7} events  {t[0]:8.3f} .. {t[-1]:8.3f} s"
        xs, ys = xy(msgs)
        if xs:
            line += f"  x {min(xs):+.3f} .. {max(xs):+.3f} m  y {min(ys):+.3f} .. {max(ys):+.3f} m"
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
