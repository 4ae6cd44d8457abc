#!/usr/bin/env python3
"""Watch a live Skywriter run: print every step's true satellite states.

Subscribes to the world's truth service `<run id>/truth` (pub/sub, one sample per
control step) and to its event service of the same name (EV_DATA per sample, EV_END at
the end of the run) with iceoryx2's own Python binding (`pip install iceoryx2==0.10.0`,
the version the Rust side uses). The wire layout, the service names and the event ids
are documented once, in docs/ipc.md.

    python3 examples/python/observe_truth.py runs/demo       # the run writing runs/demo
    python3 examples/python/observe_truth.py                 # the one live run
    python3 examples/python/observe_truth.py --run-id skyw-1234-0a1b2c3d --sats
    python3 examples/python/observe_truth.py runs/demo --csv truth_live.csv --plot alt.png

With a run directory it waits (--wait) for the run's `pids.json` and takes the run id
from it, so it can be started before `skywriter run … --out DIR`.

Exit status: 0 the run ended (EV_END), or --timeout passed after data arrived; 1 the
world vanished without its end event; 2 no run, bad arguments or an incompatible
service; 3 --timeout passed before any step arrived; 130 interrupted.
"""

import argparse
import ctypes
import json
import math
import os
import sys
import time

try:
    import iceoryx2 as iox2
except ImportError:
    sys.exit(
        "observe_truth.py: the iceoryx2 Python binding is missing: "
        "python3 -m pip install iceoryx2==0.10.0"
    )

# --- The wire contract (docs/ipc.md; Rust: msgs/src/ipc.rs) ---------------------------

#: Every run id starts with this; every file of a run starts with "<run id>_".
FILE_PREFIX_ROOT = "skyw"
#: msgs::ipc::PROTOCOL_VERSION
PROTOCOL_VERSION = 5
#: Event ids msgs::ipc::EV_DATA and EV_END.
EV_DATA = 1
EV_END = 3
#: The runs' iceoryx2 root path (global.root-path; msgs::files::IOX_ROOT): in memory,
#: not iceoryx2's default /tmp/iceoryx2.
IOX_ROOT = "/dev/shm/iceoryx2"
#: The scenarios' default earth.radius_m (the thesis's spherical Earth); only for the
#: altitude column (--earth-radius-km).
EARTH_RADIUS_M = 6.4e6


class StepHeader(ctypes.Structure):
    """User header of every truth sample: Rust `msgs::ipc::StepHeader`, 32 bytes."""

    _fields_ = [
        ("step", ctypes.c_uint64),  # offset 0: control step k
        ("t", ctypes.c_double),  # offset 8: s since the scenario's epoch
        ("t_send_ns", ctypes.c_uint64),  # offset 16: CLOCK_MONOTONIC at send, ns
        ("n", ctypes.c_uint32),  # offset 24: satellites N (the slice's length)
        ("version", ctypes.c_uint32),  # offset 28: PROTOCOL_VERSION
    ]

    @staticmethod
    def type_name() -> str:
        """The name iceoryx2 compares: the Rust side's #[type_name(...)]."""
        return "skyw::StepHeader"


class TruthState(ctypes.Structure):
    """One satellite's true state: Rust `msgs::ipc::TruthState`, 56 bytes."""

    _fields_ = [
        ("sat", ctypes.c_uint32),  # offset 0
        ("separated", ctypes.c_uint32),  # offset 4: 1 once separated (state valid)
        ("r", ctypes.c_double * 3),  # offset 8: position, ECI, m
        ("v", ctypes.c_double * 3),  # offset 32: velocity, ECI, m/s
    ]

    @staticmethod
    def type_name() -> str:
        """The name iceoryx2 compares: the Rust side's #[type_name(...)]."""
        return "skyw::TruthState"


LAYOUT = {
    StepHeader: (32, 8, {"step": 0, "t": 8, "t_send_ns": 16, "n": 24, "version": 28}),
    TruthState: (56, 8, {"sat": 0, "separated": 4, "r": 8, "v": 32}),
}


def check_layout() -> None:
    """The ctypes structures have docs/ipc.md's sizes, alignments and offsets."""
    for cls, (size, align, offsets) in LAYOUT.items():
        got = {name: getattr(cls, name).offset for name, _ in cls._fields_}
        if (ctypes.sizeof(cls), ctypes.alignment(cls), got) != (size, align, offsets):
            raise SystemExit(f"observe_truth.py: ctypes layout of {cls.__name__} is wrong")


def fail(msg: str, status: int = 2) -> int:
    print(f"observe_truth.py: {msg}", file=sys.stderr)
    return status


# --- Finding the run --------------------------------------------------------------------


def pid_alive(pid: int) -> bool:
    """Like msgs::ipc::pid_alive: the process exists and is not a zombie."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as f:
            state = f.read().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


def launcher_pid(run_id: str):
    """The launcher pid in a run id `skyw-<pid>-<id>`, or None."""
    parts = run_id.split("-")
    return int(parts[1]) if len(parts) >= 3 and parts[1].isdigit() else None


def valid_run_id(run_id: str) -> bool:
    """msgs::ipc::RunId::new's rule."""
    return (
        run_id.startswith(FILE_PREFIX_ROOT)
        and len(run_id) <= 44
        and all(c.isascii() and (c.isalnum() or c == "-") for c in run_id)
    )


def live_runs(root: str) -> list:
    """Run ids with a service file under <root>/services and a live launcher."""
    try:
        names = os.listdir(os.path.join(root, "services"))
    except OSError:
        return []
    runs = {n.split("_", 1)[0] for n in names if n.startswith(FILE_PREFIX_ROOT) and "_" in n}
    return sorted(r for r in runs if (p := launcher_pid(r)) is not None and pid_alive(p))


def run_of_dir(run_dir: str, give_up_at: float):
    """The run id of the run writing `run_dir`, from its pids.json (written by the
    launcher as soon as its processes are started), waiting for it; None (after a
    message) if it does not appear or the run has ended."""
    path = os.path.join(run_dir, "pids.json")
    print(f"waiting for {path}", file=sys.stderr, flush=True)
    while True:
        try:
            with open(path, encoding="utf-8") as f:
                pids = json.load(f)
            if not pids.get("running", False):
                fail(f"the run in {run_dir} is not running (it has ended)")
                return None
            if pids.get("run_id"):
                return pids["run_id"]
        except (OSError, ValueError):
            pass  # not there yet, or being replaced
        if time.monotonic() >= give_up_at:
            fail(f"no running Skywriter run in {run_dir} ({path} did not appear)")
            return None
        time.sleep(0.05)


def find_run(root: str, give_up_at: float):
    """The one live run, waiting for one to start; None (after a message) if none."""
    while True:
        runs = live_runs(root)
        if len(runs) == 1:
            return runs[0]
        if len(runs) > 1:
            fail(f"several live runs, pick one with --run-id: {' '.join(runs)}")
            return None
        if time.monotonic() >= give_up_at:
            fail(f"no live Skywriter run under {root}")
            return None
        time.sleep(0.05)


# --- iceoryx2 ---------------------------------------------------------------------------


def run_config(run_id: str, root: str):
    """The iceoryx2 config for a run's services. What matters is the file prefix
    `<run id>_`: every file of the run carries it, and with another prefix the services
    do not exist for us (and the root path, the runs' own). The dead-node
    scans are off as in the run's own config (msgs::ipc::config). Service limits come
    from the services: the world creates them, we only open them."""
    cfg = iox2.config.default()
    cfg.global_cfg.prefix = iox2.FileName.new(run_id + "_")
    cfg.global_cfg.root_path = iox2.Path.new(root.rstrip("/") + "/")
    cfg.global_cfg.node.cleanup_dead_nodes_on_creation = False
    cfg.global_cfg.node.cleanup_dead_nodes_on_destruction = False
    cfg.global_cfg.service.cleanup_dead_nodes_on_open = False
    return cfg


def wait_for_truth(cfg, name, give_up_at: float, launcher_gone) -> bool:
    """Waits until the world has created both truth services. Creates no node (and so
    no file) meanwhile."""
    patterns = (iox2.MessagingPattern.PublishSubscribe, iox2.MessagingPattern.Event)
    while True:
        if all(iox2.Service.does_exist(name, cfg, p, iox2.ServiceType.Ipc) for p in patterns):
            return True
        if time.monotonic() >= give_up_at or launcher_gone():
            return False
        time.sleep(0.01)


def open_truth(node, name):
    """Opens (never creates) the truth services; retries transient states of a world
    that is still creating them. Raises on an incompatible service."""
    for attempt in range(50):
        try:
            pubsub = (
                node.service_builder(name)
                .publish_subscribe(iox2.Slice[TruthState])
                .user_header(StepHeader)
                .open()
            )
            return pubsub, node.service_builder(name).event().open()
        except (iox2.PublishSubscribeOpenError, iox2.EventOpenError) as e:
            if "Incompatible" in str(e) or attempt == 49:
                raise
        time.sleep(0.01)
    raise AssertionError("unreachable")


# --- Output -----------------------------------------------------------------------------


def norm(x) -> float:
    return math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])


def step_line(h, states, show_sats: bool, earth_radius_m: float) -> str:
    sep = [s for s in states if s.separated]
    line = f"step {h.step:6d}  t {h.t:10.1f} s  separated {len(sep):3d}/{h.n}"
    if sep:
        radii = [norm(s.r) / 1e3 for s in sep]
        mean = sum(radii) / len(radii)
        line += (
            f"  |r| km min {min(radii):9.3f} mean {mean:9.3f} max {max(radii):9.3f}"
            f"  alt km {mean - earth_radius_m / 1e3:7.2f}"
        )
    if show_sats:
        for s in states:
            line += f"\n    sat {s.sat:3d}  "
            if s.separated:
                r = " ".join(f"{x / 1e3:11.3f}" for x in s.r)
                v = " ".join(f"{x:9.3f}" for x in s.v)
                line += f"r km {r}  v m/s {v}"
            else:
                line += "(not separated yet)"
    return line


def csv_rows(h, states) -> str:
    """Exact (repr) values: the same numbers as the run's truth.csv."""
    return "".join(
        f"{h.step},{h.t!r},{s.sat},{s.separated},"
        + ",".join(repr(x) for x in (*s.r, *s.v))
        + "\n"
        for s in states
    )


def plot(path: str, series: dict, earth_radius_m: float) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        fail("matplotlib is not installed; no plot")
        return
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for sat, (ts, alts) in sorted(series.items()):
        ax.plot([t / 3600 for t in ts], alts, lw=0.8, label=f"sat {sat}")
    ax.set_xlabel("simulated time, h")
    ax.set_ylabel(f"|r| - {earth_radius_m / 1e3:g} km, km")
    ax.set_title("Skywriter truth, observed live")
    if len(series) <= 12:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"plot written to {path}", file=sys.stderr)


# --- Main -------------------------------------------------------------------------------


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    arg = ap.add_argument
    arg(
        "run_dir",
        nargs="?",
        help="the run directory (skywriter run --out DIR); its pids.json names the run",
    )
    arg("--run-id", help="the run, skyw-<pid>-<id> (default: the one live run)")
    arg("--root", default=IOX_ROOT, help="iceoryx2 root path (default %(default)s)")
    arg("--wait", type=float, default=60.0, help="seconds to wait for the run (default 60)")
    arg("--timeout", type=float, default=0.0, help="stop after this many seconds (0: never)")
    arg("--every", type=int, default=1, help="print every K-th received step")
    arg("--sats", action="store_true", help="print every satellite's state too")
    arg("--quiet", action="store_true", help="print only the final line")
    arg("--csv", help="write step,t_s,sat,separated,x_m,...,vz_mps rows to this file")
    arg("--plot", help="at the end, save a PNG of the altitudes (needs matplotlib)")
    arg(
        "--earth-radius-km",
        type=float,
        default=EARTH_RADIUS_M / 1e3,
        help="for the altitude column (default %(default)g, the scenarios' earth.radius_m)",
    )
    return ap.parse_args(argv)


def main(argv=None) -> int:
    a = parse_args(argv)
    check_layout()
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    t0 = time.monotonic()
    deadline = t0 + a.timeout if a.timeout > 0 else math.inf
    give_up_at = min(t0 + a.wait, deadline)
    try:
        if a.run_dir and a.run_id:
            return fail("give a run directory or --run-id, not both")
        if a.run_dir:
            run_id = run_of_dir(a.run_dir, give_up_at)
        else:
            run_id = a.run_id or find_run(a.root, give_up_at)
        if run_id is None:
            return 2
        if not valid_run_id(run_id):
            return fail(f"{run_id!r} is not a run id (skyw-<pid>-<id>)")
        lpid = launcher_pid(run_id)

        def launcher_gone() -> bool:
            return lpid is not None and not pid_alive(lpid)

        cfg = run_config(run_id, a.root)
        name = iox2.ServiceName.new(f"{run_id}/truth")
        print(f"waiting for {run_id}/truth", file=sys.stderr, flush=True)
        if not wait_for_truth(cfg, name, give_up_at, launcher_gone):
            return fail(f"service {run_id}/truth did not appear")
    except KeyboardInterrupt:
        return fail("interrupted", 130)
    # From here on iceoryx2 handles SIGINT/SIGTERM: Node.wait reports them.
    node = (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new("observer-py"))
        .config(cfg)
        .signal_handling_mode(iox2.SignalHandlingMode.HandleTerminationRequests)
        .create(iox2.ServiceType.Ipc)
    )
    try:
        pubsub, event = open_truth(node, name)
    except (iox2.PublishSubscribeOpenError, iox2.EventOpenError) as e:
        return fail(f"cannot open {run_id}/truth: {e} (this script's layout: docs/ipc.md)")
    return observe(a, run_id, node, pubsub, event, launcher_gone, deadline)


def observe(a, run_id, node, pubsub, event, launcher_gone, deadline) -> int:
    subscriber = pubsub.subscriber_builder().create()
    listener = event.listener_builder().create()
    print(f"observing {run_id}/truth", file=sys.stderr, flush=True)
    radius = a.earth_radius_km * 1e3
    csv = open(a.csv, "w", encoding="ascii") if a.csv else None
    if csv:
        csv.write("step,t_s,sat,separated,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps\n")
    series = {}
    received, first, last = 0, None, None
    seen_publisher = False
    status, why = None, ""
    tick = iox2.Duration.from_millis(100)
    try:
        while status is None:
            ended = False
            try:
                ended = any(e.id.as_value == EV_END for e in listener.timed_wait(tick))
            except iox2.ListenerWaitError:
                pass  # a signal: node.wait below tells whether to stop
            while (sample := subscriber.receive()) is not None:
                h = StepHeader.from_buffer_copy(sample.user_header().contents)
                # The entry count is iceoryx2's own sample header's: in 0.10.0 the
                # Python Slice of a received sample reports its length in bytes.
                n = sample.header.number_of_elements
                states = (TruthState * n)()
                ctypes.memmove(states, sample.payload_ptr, n * ctypes.sizeof(TruthState))
                sample.delete()  # at most 2 samples may be borrowed
                if h.version != PROTOCOL_VERSION or n != h.n:
                    return fail(f"step {h.step}: version {h.version}, {n} entries, n {h.n}")
                received += 1
                first = h.step if first is None else first
                last = h.step
                if not a.quiet and (received - 1) % max(a.every, 1) == 0:
                    print(step_line(h, states, a.sats, radius))
                if csv:
                    csv.write(csv_rows(h, states))
                if a.plot:
                    for s in states:
                        if s.separated:
                            ts, alts = series.setdefault(s.sat, ([], []))
                            ts.append(h.t)
                            alts.append((norm(s.r) - radius) / 1e3)
            sys.stdout.flush()
            if ended:
                status, why = 0, "the run ended"
                break
            try:
                node.wait(iox2.Duration.from_secs(0))
            except iox2.NodeWaitFailure:
                status, why = 130, "interrupted"
                break
            publishers = pubsub.dynamic_config.number_of_publishers
            seen_publisher = seen_publisher or publishers > 0
            if (seen_publisher and publishers == 0) or launcher_gone():
                status, why = 1, "the world is gone without its end event"
            elif time.monotonic() >= deadline:
                status = 0 if received else 3
                why = f"timeout after {a.timeout:g} s"
    finally:
        if csv:
            csv.close()
        listener.delete()
        subscriber.delete()
    span = f", steps {first}..{last}" if received else ""
    print(f"{why}: {received} steps received{span}", file=sys.stderr)
    if a.plot and series:
        plot(a.plot, series, a.earth_radius_km * 1e3)
    return status


if __name__ == "__main__":
    sys.exit(main())
